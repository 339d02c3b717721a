//! The C target under test: a spec's controllers rendered by `hac_codegen::emit::c_files`,
//! compiled with the system C compiler (`$CC`, else `cc`) at `-std=c99 -pedantic` with every
//! warning an error, linked with `driver.c` (one subsystem per binary) and driven over a pipe,
//! one line per command (the protocol is in `driver.c`). Numbers cross the pipe as `{:?}` and
//! `%.17g`, both of which round-trip an `f64`, so what the tests compare is what C computed.

#![allow(dead_code)]

use std::collections::HashMap;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

pub use hac_codegen::emit::Real;

/// The flags the generated files promise to pass (`hac_codegen::emit::STRICT_CFLAGS`).
pub const CFLAGS: [&str; 10] = hac_codegen::emit::STRICT_CFLAGS;

/// The sizes the driver reports (its header's macros).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sizes {
    pub l: usize,
    pub ne: usize,
    pub pg: usize,
    pub nc: usize,
    pub m: usize,
    pub nf: usize,
    pub p: usize,
    pub ns: usize,
    pub n: usize,
    pub limiters: usize,
}

/// One step's reply.
#[derive(Clone, Debug, PartialEq)]
pub struct Reply {
    pub status: i32,
    pub error_input: i32,
    pub error_index: i32,
    /// u, u_cmd, r, z_p_cmd, z_g_cmd (when present), gamma, e_y: when the step was taken.
    pub signals: Option<Signals>,
    pub z: Vec<f64>,
    pub theta: Vec<f64>,
    pub u_prev: Vec<f64>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Signals {
    pub u: Vec<f64>,
    pub u_cmd: Vec<f64>,
    pub r: Vec<f64>,
    pub z_p_cmd: Vec<f64>,
    pub z_g_cmd: Option<Vec<f64>>,
    pub gamma: f64,
    pub e_y: Vec<f64>,
}

/// The runtime's text for a refused step (`StepError`'s Display), from the C status.
pub fn message(r: &Reply) -> String {
    let name = ["y_p", "z_p", "y_g", "command"]
        .get(r.error_input as usize)
        .copied()
        .unwrap_or("?");
    let index = r.error_index;
    match r.status {
        1 => format!("input `{name}`[{index}] is not finite"),
        2 => format!("input `{name}`[{index}] exceeds 1e150 in magnitude"),
        3 => format!("input `{name}`[{index}] is outside its sensor range"),
        4 => "controller state would become non-finite or exceed 1e150 in magnitude (not \
              committed)"
            .into(),
        s => format!("status {s}"),
    }
}

/// Runs a compiler command; its diagnostics are the failure.
pub fn compile(args: &[&str], what: &str) {
    let cc = hac_codegen::emit::c_compiler();
    let out = Command::new(&cc).args(args).output().unwrap_or_else(|e| {
        panic!(
            "cannot run the C compiler `{}`: {e}",
            hac_codegen::emit::c_compiler()
        )
    });
    assert!(
        out.status.success(),
        "{what} does not compile:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The generated files of `spec` (under `CARGO_MANIFEST_DIR`) with `prefix`, written into a
/// directory of their own.
pub fn generate(spec: &str, prefix: &str) -> (PathBuf, hac_codegen::emit::CFiles) {
    generate_in(spec, prefix, Real::F64)
}

/// As [`generate`], computing in `real`.
pub fn generate_in(spec: &str, prefix: &str, real: Real) -> (PathBuf, hac_codegen::emit::CFiles) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(spec);
    let files = hac_codegen::emit::c_files_in(&path, Some(prefix), real).unwrap();
    static RUN: AtomicUsize = AtomicUsize::new(0);
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("c-target")
        .join(format!(
            "{prefix}-{}-{}",
            std::process::id(),
            RUN.fetch_add(1, Ordering::Relaxed)
        ));
    std::fs::create_dir_all(&dir).unwrap();
    let (h, c) = files.file_names();
    std::fs::write(dir.join(h), &files.header).unwrap();
    std::fs::write(dir.join(c), &files.source).unwrap();
    (dir, files)
}

/// The generated source in `dir` compiled at `CFLAGS` and `opt` into `PREFIX.o`.
pub fn object(dir: &Path, files: &hac_codegen::emit::CFiles, opt: &str) -> PathBuf {
    let c = files.file_names().1;
    let obj = dir.join(format!("{}.o", files.prefix));
    let src = dir.join(&c);
    let args = [
        opt,
        "-c",
        src.to_str().unwrap(),
        "-o",
        obj.to_str().unwrap(),
    ];
    compile(&[&CFLAGS[..], &args[..]].concat(), &c);
    obj
}

/// The driver binary of one subsystem at optimisation `opt`, built once per test process.
fn driver(spec: &str, prefix: &str, sub: &str, opt: &str, real: Real) -> PathBuf {
    static BUILT: Mutex<Option<HashMap<String, PathBuf>>> = Mutex::new(None);
    let key = format!("{spec}/{prefix}/{sub}/{opt}/{real:?}");
    let mut built = BUILT.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(p) = built.get_or_insert_with(HashMap::new).get(&key) {
        return p.clone();
    }
    let (dir, files) = generate_in(spec, prefix, real);
    let h = files.file_names().0;
    let obj = object(&dir, &files, opt);
    let bin = dir.join(format!("driver-{sub}"));
    let drv = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/c_driver/driver.c");
    let (header, stem, upstem) = (
        format!("-DHAC_HEADER=\"{h}\""),
        format!("-DHAC_STEM={prefix}_{sub}_"),
        format!("-DHAC_UPSTEM={}_", format!("{prefix}_{sub}").to_uppercase()),
    );
    let include = format!("-I{}", dir.display());
    let scalar = match real {
        Real::F64 => "-DHAC_REAL=double",
        Real::F32 => "-DHAC_REAL=float",
    };
    compile(
        &[
            "-std=c99",
            "-Wall",
            "-Wextra",
            "-Werror",
            opt,
            &include,
            scalar,
            &header,
            &stem,
            &upstem,
            drv.to_str().unwrap(),
            obj.to_str().unwrap(),
            "-lm",
            "-o",
            bin.to_str().unwrap(),
        ],
        "the driver",
    );
    built.as_mut().unwrap().insert(key, bin.clone());
    bin
}

/// A running driver of one subsystem's C controller.
pub struct CController {
    child: Child,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
    pub sizes: Sizes,
    /// The state after the last step (zero before the first).
    pub last: Reply,
}

impl CController {
    /// The controller of `sub` in `spec` (a path under `CARGO_MANIFEST_DIR`), compiled with C
    /// names prefixed `prefix`.
    pub fn new(spec: &str, prefix: &str, sub: &str) -> CController {
        CController::with_opt(spec, prefix, sub, "-O2")
    }

    /// As [`CController::new`], compiled at `opt` (`-O2`, `-O3`, ...).
    pub fn with_opt(spec: &str, prefix: &str, sub: &str, opt: &str) -> CController {
        CController::with(spec, prefix, sub, opt, Real::F64)
    }

    /// As [`CController::new`], compiled at `opt` and computing in `real`.
    pub fn with(spec: &str, prefix: &str, sub: &str, opt: &str, real: Real) -> CController {
        let bin = driver(spec, prefix, sub, opt, real);
        let mut child = Command::new(&bin)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot run {}: {e}", bin.display()));
        let stdin = child.stdin.take().unwrap();
        let mut stdout = BufReader::new(child.stdout.take().unwrap());
        let mut line = String::new();
        stdout.read_line(&mut line).unwrap();
        let v: Vec<usize> = line
            .split_whitespace()
            .skip(1)
            .map(|x| x.parse().unwrap())
            .collect();
        let sizes = Sizes {
            l: v[0],
            ne: v[1],
            pg: v[2],
            nc: v[3],
            m: v[4],
            nf: v[5],
            p: v[6],
            ns: v[7],
            n: v[8],
            limiters: v[9],
        };
        let last = Reply {
            status: 0,
            error_input: -1,
            error_index: -1,
            signals: None,
            z: vec![0.0; sizes.ns],
            theta: vec![0.0; sizes.n * sizes.m],
            u_prev: vec![0.0; sizes.m],
        };
        CController {
            child,
            stdin,
            stdout,
            sizes,
            last,
        }
    }

    fn call(&mut self, line: &str) -> String {
        writeln!(self.stdin, "{line}").unwrap();
        self.stdin.flush().unwrap();
        let mut reply = String::new();
        self.stdout.read_line(&mut reply).unwrap();
        assert!(!reply.is_empty(), "the driver ended on `{line}`");
        reply
    }

    pub fn set_adaptation(&mut self, on: bool) {
        assert_eq!(self.call(&format!("a {}", on as i32)).trim(), "ok");
    }
    pub fn set_outer_loop(&mut self, on: bool) {
        assert_eq!(self.call(&format!("o {}", on as i32)).trim(), "ok");
    }
    pub fn set_robust(&mut self, on: bool) {
        assert_eq!(self.call(&format!("b {}", on as i32)).trim(), "ok");
    }
    /// `set_limiter`'s status.
    pub fn set_limiter(&mut self, index: i32) -> i32 {
        self.call(&format!("l {index}")).trim().parse().unwrap()
    }
    /// The status of a step with `y_p = NULL`.
    pub fn step_null(&mut self) -> i32 {
        self.call("n").trim().parse().unwrap()
    }

    /// One step; `command` may be shorter than NC (the rest is sent as 0).
    pub fn step(&mut self, yp: &[f64], zp: &[f64], yg: &[f64], command: &[f64]) -> Reply {
        let s = self.sizes;
        assert_eq!((yp.len(), zp.len(), yg.len()), (s.l, s.ne, s.pg));
        assert!(command.len() <= s.nc);
        let mut line = String::from("s");
        for x in yp
            .iter()
            .chain(zp)
            .chain(yg)
            .chain(command)
            .chain(std::iter::repeat_n(&0.0, s.nc - command.len()))
        {
            line.push_str(&format!(" {x:?}"));
        }
        let reply = self.call(&line);
        let mut it = reply.split_whitespace();
        let mut int = || -> i32 { it.next().unwrap().parse().unwrap() };
        let (status, error_input, error_index) = (int(), int(), int());
        let mut num = || -> f64 { it.next().unwrap().parse().unwrap() };
        let mut vec = |n: usize| -> Vec<f64> { (0..n).map(|_| num()).collect() };
        let signals = (status == 0).then(|| {
            let (u, u_cmd, r, z_p_cmd) = (vec(s.m), vec(s.m), vec(s.ne), vec(s.ne));
            let has = vec(1)[0] != 0.0;
            let z_g_cmd = vec(s.nf);
            let gamma = vec(1)[0];
            let e_y = vec(s.p);
            Signals {
                u,
                u_cmd,
                r,
                z_p_cmd,
                z_g_cmd: has.then_some(z_g_cmd),
                gamma,
                e_y,
            }
        });
        let reply = Reply {
            status,
            error_input,
            error_index,
            signals,
            z: vec(s.ns),
            theta: vec(s.n * s.m),
            u_prev: vec(s.m),
        };
        self.last = reply.clone();
        reply
    }
}

impl Drop for CController {
    fn drop(&mut self) {
        let _ = writeln!(self.stdin, "q");
        let _ = self.stdin.flush();
        let _ = self.child.wait();
    }
}
