//! The C99 target (issue 18 item 2): a spec's controllers as one header and one source file,
//! rendered from each subsystem's [`Law`] op by op, as the Rust module is.
//!
//! What the files promise a flight-software engineer: plain ISO C99 (`-std=c99 -pedantic`
//! clean with `-Wall -Wextra -Werror`), no heap, no recursion, no global mutable state (all
//! state lives in a `PFX_SUB_controller` struct the caller owns; the data are `static const`),
//! every external name prefixed, and `int` status codes: a refused step leaves the state
//! untouched, as in the runtime.
//!
//! The arithmetic is the runtime's, in its order (`hac_runtime::fixed`): every sum starts from
//! `0.0` and runs in index order, products are never fused. ISO C allows a compiler to contract
//! `a * b + c` into a fused multiply-add (`FP_CONTRACT`); GCC does not in `-std=c99` mode, Clang
//! is told not to by a pragma in the file, and with either the output equals the runtime's bit
//! for bit (tested: `codegen/macros/tests/equivalence.rs` and `robust_equivalence.rs`, through
//! the driver in `tests/c_driver/`). Literals are the shortest decimal that round-trips an
//! `f64` (`{:?}`), which GCC and Clang convert correctly rounded; in a `float` file the
//! constants the law keeps in `double` are exact hexadecimal literals ([`c_hex`]).
//!
//! With [`Real::F32`] the same renderer writes `float` (the law in its delta form,
//! `Law::delta_form`; docs/c-target.md).

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::Path;

use hac_dsl::spec::Subsystem;
use hac_synth::SubsystemDesign;

use super::EmitError;
use crate::law::{self, Input, Law, MatRef, Op, Shape, Slice, Src, Update};

/// The flags the C target's files (and the FMU's sources) compile clean with, every warning an
/// error: ISO C99, pedantic, a shadowed name, an implicit conversion, a `float` promoted to
/// `double`, a missing prototype. The tests compile every shipped spec's files with them.
pub const STRICT_CFLAGS: [&str; 10] = [
    "-std=c99",
    "-Wall",
    "-Wextra",
    "-Werror",
    "-pedantic",
    "-Wshadow",
    "-Wconversion",
    "-Wdouble-promotion",
    "-Wmissing-prototypes",
    "-Wstrict-prototypes",
];

/// The C compiler the C and FMU targets' builds and tests use: `$CC`, else `cc`.
pub fn c_compiler() -> String {
    std::env::var("CC").unwrap_or_else(|_| "cc".into())
}

/// The two files of the C target.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CFiles {
    /// The prefix of every external name (`b747` gives `b747_longitudinal_step`).
    pub prefix: String,
    /// `PREFIX.h`: the API, sizes, status codes and the header comment.
    pub header: String,
    /// `PREFIX.c`: the data and the steps.
    pub source: String,
}

impl CFiles {
    /// `PREFIX.h` and `PREFIX.c`.
    pub fn file_names(&self) -> (String, String) {
        (format!("{}.h", self.prefix), format!("{}.c", self.prefix))
    }
}

/// The scalar the C target computes in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Real {
    /// `double`: the runtime's arithmetic, bit for bit.
    F64,
    /// `float`, for single-precision FPUs (Cortex-M4F/M7 class): the law's delta form, the
    /// constants rounded to the nearest `float`; an input or state is refused when it is not
    /// finite in `float` (1e150 is beyond its range).
    F32,
}

impl Real {
    /// A literal of this scalar for `v` (infinities as `INFINITY`).
    pub fn lit(self, v: f64) -> String {
        match self {
            Real::F64 => c_lit(v),
            Real::F32 if v.is_infinite() => c_lit(v),
            Real::F32 => format!("{:?}", v as f32),
        }
    }
    /// `v` is zero in this scalar (an `f64` below `float`'s range rounds to zero in `F32`): its
    /// term can be left out of a product.
    pub fn is_zero(self, v: f64) -> bool {
        match self {
            Real::F64 => v == 0.0,
            Real::F32 => v as f32 == 0.0,
        }
    }
}

/// The default prefix of a spec file: its stem with every character that cannot be in a C
/// identifier replaced by `_`, lower case, `hac_` in front when it would not start with a
/// letter (`747-jsbsim.spec` gives `hac_747_jsbsim`).
pub fn default_prefix(spec_path: &Path) -> String {
    let stem = spec_path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut p: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c.to_ascii_lowercase()
            } else {
                '_'
            }
        })
        .collect();
    if !p.starts_with(|c: char| c.is_ascii_alphabetic()) {
        p.insert_str(0, "hac_");
    }
    p
}

/// A prefix the user chose must be a C identifier that is not reserved (no leading `_`).
pub fn check_prefix(prefix: &str) -> Result<(), EmitError> {
    let ok = prefix.starts_with(|c: char| c.is_ascii_alphabetic())
        && prefix
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_');
    if ok {
        Ok(())
    } else {
        Err(EmitError::Name {
            what: "C prefix",
            name: prefix.to_string(),
            reason: "it must start with an ASCII letter and hold only ASCII letters, digits and \
                     `_`"
            .into(),
        })
    }
}

/// A spec's controllers as C99 files: every subsystem of the spec, each certified design's law
/// rendered under `prefix`. `header_comment` is the emitter's `// ...` header (spec path, hash
/// and every certificate check).
pub(super) fn render(
    prefix: &str,
    header_comment: &str,
    hash: u64,
    laws: &[Law],
    real: Real,
) -> Result<CFiles, EmitError> {
    check_prefix(prefix)?;
    let mut names = Names::default();
    let up = prefix.to_uppercase();
    let mut h = String::new();
    let guard = format!("{up}_H");
    let _ = write!(
        h,
        "{header_comment}//\n\
         // C99 controllers (hac's C target): no heap, no recursion, no global mutable state.\n\
         // Compile in ISO mode (-std=c99 or later) or with -ffp-contract=off so that no\n\
         // multiply-add is fused: the arithmetic then equals hac's runtime bit for bit.\n\
         #ifndef {guard}\n#define {guard}\n\n#include <stdint.h>\n\n\
         #ifdef __cplusplus\nextern \"C\" {{\n#endif\n\n"
    );
    names.add(&guard)?;
    let _ = writeln!(
        h,
        "/* FNV-1a 64 of the spec's bytes, as in the header comment. */\n#define {up}_SPEC_HASH \
         UINT64_C({hash:#018x})\n"
    );
    names.add(&format!("{up}_SPEC_HASH"))?;
    h.push_str("/* Status of a step or a setter. */\n");
    for (name, value, doc) in STATUS {
        let _ = writeln!(h, "#define {up}_{name} {value} /* {doc} */");
        names.add(&format!("{up}_{name}"))?;
    }
    h.push_str("\n/* The input a refused step names (pfx_output.error_input). */\n");
    for (i, input) in [Input::YP, Input::ZP, Input::YG, Input::Command]
        .iter()
        .enumerate()
    {
        let n = format!("{up}_INPUT_{}", input.name().to_uppercase());
        let _ = writeln!(h, "#define {n} {i}");
        names.add(&n)?;
    }
    let _ = writeln!(
        h,
        "\n/* A sentence for a status code (a string literal; never NULL). */\n\
         const char *{prefix}_status_text(int status);\n"
    );
    names.add(&format!("{prefix}_status_text"))?;

    let mut c = String::new();
    let _ = write!(
        c,
        "{header_comment}\n#include \"{prefix}.h\"\n\n#include <math.h>\n#include <stddef.h>\n\n\
         /* No fused multiply-add: the runtime's arithmetic (GCC in ISO mode contracts nothing). */\n\
         #if defined(__clang__)\n#pragma STDC FP_CONTRACT OFF\n#endif\n\n"
    );
    let mut helpers = BTreeSet::new();
    let mut bodies = String::new();
    for law in laws {
        let sub = Sub::new(prefix, law, real);
        sub.declare(&mut h, &mut names)?;
        sub.define(&mut bodies, &mut helpers)?;
    }
    c.push_str(&helper_text(prefix, &helpers, real));
    let _ = writeln!(
        c,
        "const char *{prefix}_status_text(int status)\n{{\n    switch (status) {{"
    );
    for (name, _, doc) in STATUS {
        let _ = writeln!(c, "    case {up}_{name}: return \"{doc}\";");
    }
    c.push_str("    default: return \"unknown status\";\n    }\n}\n\n");
    c.push_str(&bodies);
    let _ = write!(
        h,
        "#ifdef __cplusplus\n}}\n#endif\n\n#endif /* {guard} */\n"
    );
    if real == Real::F32 {
        // The same text in `float`: every type, literal and `fabs` spelled for it (the data
        // were printed rounded to `float` already).
        let note =
            "// Single precision (float): the constants are the runtime's rounded to float, but\n\
             // those read only by the double-accumulated products, kept double (exact, in hex).\n";
        h = format!("{note}{}", to_f32(&h));
        c = format!("{note}{}", to_f32(&c));
    }
    Ok(CFiles {
        prefix: prefix.to_string(),
        header: h,
        source: c,
    })
}

/// `text` with `double` spelled `float` (`wide_double` `double`), `fabs` `fabsf`, and an `f`
/// after every decimal floating literal outside comments and strings (hexadecimal literals,
/// integers and the wide data's exact floats, and identifiers untouched).
pub(super) fn to_f32(text: &str) -> String {
    let b: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len() + text.len() / 8);
    let mut i = 0;
    let copy_until = |out: &mut String, i: &mut usize, end: &str| {
        let e: Vec<char> = end.chars().collect();
        while *i < b.len() {
            if b[*i..].starts_with(&e) {
                out.extend(&e);
                *i += e.len();
                return;
            }
            out.push(b[*i]);
            *i += 1;
        }
    };
    while i < b.len() {
        let c = b[i];
        if b[i..].starts_with(&['/', '/']) {
            copy_until(&mut out, &mut i, "\n");
        } else if b[i..].starts_with(&['/', '*']) {
            out.push_str("/*");
            i += 2;
            copy_until(&mut out, &mut i, "*/");
        } else if c == '"' {
            out.push(c);
            i += 1;
            while i < b.len() && b[i] != '"' {
                if b[i] == '\\' {
                    out.push(b[i]);
                    i += 1;
                }
                if i < b.len() {
                    out.push(b[i]);
                    i += 1;
                }
            }
            if i < b.len() {
                out.push('"');
                i += 1;
            }
        } else if c.is_ascii_alphabetic() || c == '_' {
            let start = i;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == '_') {
                i += 1;
            }
            let word: String = b[start..i].iter().collect();
            out.push_str(match word.as_str() {
                "double" => "float",
                "wide_double" => "double",
                "fabs" => "fabsf",
                w => w,
            });
        } else if c.is_ascii_digit() {
            let start = i;
            while i < b.len()
                && (b[i].is_ascii_alphanumeric()
                    || b[i] == '.'
                    || ((b[i] == '-' || b[i] == '+') && matches!(b[i - 1], 'e' | 'E')))
            {
                i += 1;
            }
            let tok: String = b[start..i].iter().collect();
            let hex = tok.starts_with("0x") || tok.starts_with("0X");
            let float = !hex && tok.contains(['.', 'e', 'E']);
            out.push_str(&tok);
            if float && !tok.ends_with(['f', 'F']) {
                out.push('f');
            }
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

/// The laws of every subsystem of a spec, in its order.
pub(super) fn laws(subs: &[Subsystem], designs: &[SubsystemDesign]) -> Result<Vec<Law>, EmitError> {
    subs.iter()
        .zip(designs)
        .map(|(s, d)| law::read(s, d))
        .collect()
}

/// The status codes, their values and sentences (the runtime's `StepError` variants).
const STATUS: [(&str, i32, &str); 6] = [
    ("OK", 0, "step taken"),
    ("NON_FINITE", 1, "an input entry is not finite"),
    (
        "OUT_OF_RANGE",
        2,
        "an input entry exceeds 1e150 in magnitude",
    ),
    ("SENSOR", 3, "a measurement is outside its sensor range"),
    (
        "STATE_NON_FINITE",
        4,
        "the state would become non-finite or exceed 1e150 in magnitude (not committed)",
    ),
    (
        "INVALID_ARGUMENT",
        5,
        "a NULL pointer where an array was required, or a limiter that does not exist",
    ),
];

/// Every external name, once: two spellings that meet in C (`Cart` and `cart` as macros, a
/// subsystem named like another's function) are refused with the name, not left to the linker.
#[derive(Default)]
struct Names(BTreeSet<String>);

impl Names {
    fn add(&mut self, name: &str) -> Result<(), EmitError> {
        if self.0.insert(name.to_string()) {
            Ok(())
        } else {
            Err(EmitError::Name {
                what: "C name",
                name: name.to_string(),
                reason: "two parts of the spec give the same C identifier (rename a subsystem \
                         or a limiter, or choose another prefix)"
                    .into(),
            })
        }
    }
}

/// The static helpers a step may call: only those used are written (`-Wunused-function`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Helper {
    LimitInput,
    Ramp,
    Projection,
}

/// The helpers' text: `hac_runtime::fixed`'s functions, statement for statement.
fn helper_text(p: &str, used: &BTreeSet<Helper>, real: Real) -> String {
    let mut s = String::new();
    let within = match real {
        Real::F64 => {
            "/* |x| <= 1e150 (false for NaN): the runtime's MAGNITUDE_LIMIT. */\n\
                      static int PFX_within(double x)\n{\n    return fabs(x) <= 1e150;\n}\n\n"
        }
        Real::F32 => {
            "/* Finite: every finite float is within the runtime's 1e150. */\n\
                      static int PFX_within(double x)\n{\n    return isfinite(x);\n}\n\n"
        }
    };
    s.push_str(&within.replace("PFX", p));
    let _ = write!(
        s,
        "\
         /* A refused step: the input and entry, the state untouched. */\n\
         static int {p}_refuse(int status, int input, int index, int *error_input, int *error_index)\n\
         {{\n    *error_input = input;\n    *error_index = index;\n    return status;\n}}\n\n"
    );
    if used.contains(&Helper::LimitInput) {
        let _ = write!(
            s,
            "/* The output limiter of one input: the rate step, then the position. */\n\
             static double {p}_limit_input(double u_cmd, double u_prev, double min, double max, double rate_step)\n\
             {{\n    double v = u_cmd;\n    double d = u_cmd - u_prev;\n\
             \x20   if (d > rate_step) {{\n        v = u_prev + rate_step;\n\
             \x20   }} else if (d < -rate_step) {{\n        v = u_prev - rate_step;\n    }}\n\
             \x20   if (v > max) {{\n        return max;\n    }} else if (v < min) {{\n        return min;\n\
             \x20   }}\n    return v;\n}}\n\n"
        );
    }
    if used.contains(&Helper::Ramp) {
        let _ = write!(
            s,
            "/* The larger of two numbers that are not NaN. */\n\
             static double {p}_max(double a, double b)\n{{\n    return b > a ? b : a;\n}}\n\n\
             /* The limiter's ramp: 0 for |x| <= inside, 1 for |x| >= outside, linear between. */\n\
             static double {p}_ramp(double x, double inside, double outside)\n{{\n\
             \x20   double a = x < 0.0 ? -x : x;\n    if (a <= inside) {{\n        return 0.0;\n\
             \x20   }} else if (a >= outside) {{\n        return 1.0;\n    }}\n\
             \x20   return (a - inside) / (outside - inside);\n}}\n\n"
        );
    }
    if used.contains(&Helper::Projection) {
        let _ = write!(
            s,
            "/* sum_i a_i b_i, from 0.0 in index order. */\n\
             static double {p}_dot(const double *a, const double *b, int n)\n{{\n\
             \x20   double acc = 0.0;\n    for (int i = 0; i < n; ++i) {{\n        acc += a[i] * b[i];\n\
             \x20   }}\n    return acc;\n}}\n\n\
             /* The smooth Gamma-projection of Lavretsky and Wise (2013, ch. 11) of one column's\n\
             \x20* increment delta at theta (gamma_theta = Gamma theta); docs/robust-adaptation.md. */\n\
             static void {p}_smooth_projection(const double *theta, double *delta, const double *gamma_theta,\n\
             \x20   double radius, double tolerance, int n)\n{{\n\
             \x20   double r2 = radius * radius;\n\
             \x20   double f = ((1.0 + tolerance) * {p}_dot(theta, theta, n) - r2) / (tolerance * r2);\n\
             \x20   if (f > 0.0) {{\n        double td = {p}_dot(theta, delta, n);\n\
             \x20       if (td > 0.0) {{\n            double tgt = {p}_dot(theta, gamma_theta, n);\n\
             \x20           if (tgt > 0.0) {{\n\
             \x20               double c = (f < 1.0 ? f : 1.0) * td / tgt;\n\
             \x20               for (int i = 0; i < n; ++i) {{\n                    delta[i] -= c * gamma_theta[i];\n\
             \x20               }}\n            }}\n        }}\n    }}\n}}\n\n\
             /* The safeguard: v onto the ball |v| <= radius in the Gamma^-1 norm, Gamma = V diag(d) V^T\n\
             \x20* (basis = V row-major), by 128 bisections on the multiplier; phi is scratch of n. */\n\
             static int {p}_ball_projection(double *v, double radius, const double *basis, const double *d,\n\
             \x20   double *phi, int n)\n{{\n\
             \x20   double r2 = radius * radius;\n    double n2 = {p}_dot(v, v, n);\n\
             \x20   if (n == 0 || !(n2 > r2)) {{\n        return 0;\n    }}\n\
             \x20   for (int i = 0; i < n; ++i) {{\n        phi[i] = 0.0;\n    }}\n\
             \x20   for (int k = 0; k < n; ++k) {{\n        for (int i = 0; i < n; ++i) {{\n\
             \x20           phi[i] += basis[k * n + i] * v[k];\n        }}\n    }}\n\
             \x20   double d_min = INFINITY;\n    for (int i = 0; i < n; ++i) {{\n\
             \x20       if (d[i] < d_min) {{\n            d_min = d[i];\n        }}\n    }}\n\
             \x20   double lo = 0.0;\n    double hi = (n2 / r2 - 1.0) / d_min;\n\
             \x20   for (int it = 0; it < 128; ++it) {{\n        double mid = 0.5 * (lo + hi);\n\
             \x20       double g = 0.0;\n        for (int i = 0; i < n; ++i) {{\n\
             \x20           double q = phi[i] / (1.0 + mid * d[i]);\n            g += q * q;\n\
             \x20       }}\n        if (g > r2) {{\n            lo = mid;\n        }} else {{\n\
             \x20           hi = mid;\n        }}\n    }}\n\
             \x20   for (int i = 0; i < n; ++i) {{\n        phi[i] /= 1.0 + hi * d[i];\n    }}\n\
             \x20   for (int k = 0; k < n; ++k) {{\n        v[k] = {p}_dot(&basis[k * n], phi, n);\n    }}\n    return 1;\n}}\n\n"
        );
    }
    s
}

/// A finite `f64` as a C literal that converts back to it (`{:?}`); infinities as `INFINITY`.
pub(super) fn c_lit(v: f64) -> String {
    if v.is_infinite() {
        return if v > 0.0 { "INFINITY" } else { "-INFINITY" }.into();
    }
    format!("{v:?}")
}

/// `v` as a C99 hexadecimal floating literal: exact whatever the compiler's decimal
/// conversion, and a `double` that [`to_f32`] leaves alone. Not finite: [`c_lit`].
pub(super) fn c_hex(v: f64) -> String {
    if !v.is_finite() {
        return c_lit(v);
    }
    let bits = v.to_bits();
    let sign = if bits >> 63 == 1 { "-" } else { "" };
    let exp = ((bits >> 52) & 0x7ff) as i64;
    let man = bits & ((1u64 << 52) - 1);
    if exp == 0 && man == 0 {
        return format!("{sign}0x0p+0");
    }
    let (lead, e) = if exp == 0 {
        (0, -1022)
    } else {
        (1, exp - 1023)
    };
    let digits = format!("{man:013x}");
    let digits = digits.trim_end_matches('0');
    let dot = if digits.is_empty() { "" } else { "." };
    format!("{sign}0x{lead}{dot}{digits}p{e:+}")
}

/// A comment's text with `*/` broken, so no spec text can end the comment.
fn comment(s: &str) -> String {
    s.replace("*/", "* /")
}

/// Length of a C array holding `n` entries (C has no empty arrays; the entry is never read).
fn alloc(n: usize) -> usize {
    n.max(1)
}

/// One subsystem's names and law.
struct Sub<'a> {
    /// `prefix_sub`, the functions' and types' stem.
    stem: String,
    /// `PREFIX_SUB`, the macros' and constants' stem.
    up: String,
    /// `PREFIX`, the status codes' stem.
    status: String,
    p: &'a str,
    law: &'a Law,
    real: Real,
}

impl<'a> Sub<'a> {
    fn new(prefix: &'a str, law: &'a Law, real: Real) -> Sub<'a> {
        let stem = format!("{prefix}_{}", law.subsystem);
        Sub {
            up: stem.to_uppercase(),
            stem,
            status: prefix.to_uppercase(),
            p: prefix,
            law,
            real,
        }
    }

    /// The header's part: sizes, limiter numbers, the two structs and the functions.
    fn declare(&self, h: &mut String, names: &mut Names) -> Result<(), EmitError> {
        let (stem, up, law) = (&self.stem, &self.up, self.law);
        let sz = &law.sizes;
        let _ = writeln!(
            h,
            "/* ---- subsystem `{}` ---- */\n",
            comment(&law.subsystem)
        );
        for (name, value, doc) in sz.named() {
            let n = format!("{up}_{name}");
            let _ = writeln!(h, "#define {n} {value} /* {} */", comment(doc));
            names.add(&n)?;
        }
        for (n, v, doc) in [
            (
                format!("{up}_DT"),
                self.real.lit(law.dt),
                "Sample period (s).".to_string(),
            ),
            (
                format!("{up}_HAS_OUTER_LOOP"),
                (law.has_outer as i32).to_string(),
                "1 when the subsystem has an outer loop.".into(),
            ),
            (
                format!("{up}_LIMITERS"),
                law.limiters.len().to_string(),
                "Number of limiters (set_limiter takes 0 .. LIMITERS - 1, or -1 for none).".into(),
            ),
        ] {
            let _ = writeln!(h, "#define {n} {v} /* {doc} */");
            names.add(&n)?;
        }
        for (i, l) in law.limiters.iter().enumerate() {
            let n = format!("{up}_LIMITER_{}", l.name.to_uppercase());
            let _ = writeln!(h, "#define {n} {i} /* limiter `{}` */", comment(&l.name));
            names.add(&n)?;
        }
        let (ns, nm, m, ne, nf, pp) = (
            alloc(sz.ns),
            alloc(sz.n * sz.m),
            alloc(sz.m),
            alloc(sz.n_e),
            alloc(sz.n_f),
            alloc(sz.pp),
        );
        let _ = write!(
            h,
            "\n/* The controller's state, owned by the caller (array lengths are the sizes above, at\n\
             \x20* least 1). Set up with {stem}_init; change only through the functions below. */\n\
             typedef struct {{\n\
             \x20   double z[{ns}];      /* z = [x_m; x_gm; x_fm; x_e] (NS) */\n\
             \x20   double theta[{nm}];  /* Theta (N x M), row-major */\n\
             \x20   double u_prev[{m}];  /* the last output u (the rate limiter's reference) */\n\
             {carry}\
             \x20   int robust;          /* robust additions (hedging, freezing, projection) on */\n\
             \x20   int adaptation;      /* Theta integrated (1) or frozen (0) */\n\
             \x20   int limiter;         /* selected limiter, -1 for none */\n\
             \x20   int outer_on;        /* outer loop switched closed */\n\
             }} {stem}_controller;\n\n\
             /* Signals at the sample instant, written by a step that returns {st}_OK (on a refusal\n\
             \x20* only error_input and error_index are written). */\n\
             typedef struct {{\n\
             \x20   double u[{m}];        /* control to hold over the sample (after the output limiter) */\n\
             \x20   double u_cmd[{m}];    /* the law's command (K_x + Theta)^T x_m */\n\
             \x20   double r[{ne}];        /* inner reference-model command */\n\
             \x20   double z_p_cmd[{ne}];  /* plant command z_p,cmd */\n\
             \x20   double z_g_cmd[{nf}];  /* outer command after the limiter, when has_z_g_cmd */\n\
             \x20   int has_z_g_cmd;     /* 1 with the outer loop closed */\n\
             \x20   double gamma;        /* limiter modulation in [0, 1] */\n\
             \x20   double e_y[{pp}];      /* inner measured error y - C x_m (P) */\n\
             \x20   int error_input;     /* on a refusal: {st}_INPUT_*, or -1 for the state */\n\
             \x20   int error_index;     /* on a refusal: the entry, or -1 */\n\
             }} {stem}_output;\n\n\
             /* All states and Theta zero; adaptation and the robust additions on, the outer loop\n\
             \x20* closed (where present), no limiter. */\n\
             void {stem}_init({stem}_controller *c);\n\
             /* Zero all states, Theta and the last output; the switches stay. */\n\
             void {stem}_reset({stem}_controller *c);\n\
             /* Adaptation on (nonzero) or off. */\n\
             void {stem}_set_adaptation({stem}_controller *c, int on);\n\
             /* The robust additions on or off (off: the thesis's law; the output limiter still limits u). */\n\
             void {stem}_set_robust({stem}_controller *c, int on);\n\
             /* Select limiter `limiter` ({up}_LIMITER_*), or none with -1; else {st}_INVALID_ARGUMENT. */\n\
             int {stem}_set_limiter({stem}_controller *c, int limiter);\n\
             /* Outer loop closed (nonzero) or open (no effect without an outer loop). */\n\
             void {stem}_set_outer_loop({stem}_controller *c, int closed);\n\
             /* 1 when the outer loop is present and closed. */\n\
             int {stem}_outer_loop_closed(const {stem}_controller *c);\n\
             /* Entries of `command` the next step reads: NF with the outer loop closed, else NE. */\n\
             int {stem}_command_len(const {stem}_controller *c);\n\
             /* One sample: y_p (L), z_p (NE), y_g (PG), command (NC; the first command_len read).\n\
             \x20* Returns {st}_OK and the signals in *out, or a status with the state untouched. */\n\
             int {stem}_step({stem}_controller *c, const double *y_p, const double *z_p,\n\
             \x20   const double *y_g, const double *command, {stem}_output *out);\n\n",
            st = self.status,
            carry = if law.carry {
                format!(
                    "    double z_lo[{ns}];   /* the rounding error of z's last update (Kahan) */\n\
                     \x20   double theta_lo[{nm}]; /* the rounding error of Theta's last update (Kahan) */\n"
                )
            } else {
                String::new()
            },
        );
        for f in [
            "controller",
            "output",
            "init",
            "reset",
            "set_adaptation",
            "set_robust",
            "set_limiter",
            "set_outer_loop",
            "outer_loop_closed",
            "command_len",
            "step",
        ] {
            names.add(&format!("{stem}_{f}"))?;
        }
        for k in &law.consts {
            names.add(&format!("{up}_{}", k.name))?;
        }
        Ok(())
    }

    /// The source's part: the constants and the functions.
    fn define(&self, c: &mut String, helpers: &mut BTreeSet<Helper>) -> Result<(), EmitError> {
        let (stem, up, law) = (&self.stem, &self.up, self.law);
        let sz = &law.sizes;
        if !law.limiters.is_empty() && sz.n_f > sz.n_e {
            return Err(EmitError::Render {
                target: "c",
                message: format!(
                    "subsystem `{}`: a limiter's v has NE = {} entries, c_g NF = {}",
                    law.subsystem, sz.n_e, sz.n_f
                ),
            });
        }
        let _ = writeln!(
            c,
            "/* ---- subsystem `{}` ---- */\n",
            comment(&law.subsystem)
        );
        for k in &law.consts {
            // A constant the law keeps wide stays `double` in a `float` file, its entries
            // exact hexadecimal literals, which the `float` spelling leaves alone.
            let wide = self.real == Real::F32 && law.is_wide(&k.name);
            let _ = writeln!(
                c,
                "/* {} */\nstatic const {} {up}_{}[{}] = {{",
                comment(&k.doc),
                if wide { "wide_double" } else { "double" },
                k.name,
                alloc(k.shape.len())
            );
            let cols = match k.shape {
                Shape::Matrix(_, cols) => cols.value().max(1),
                _ => 8,
            };
            if k.data.is_empty() {
                c.push_str("    0.0\n");
            }
            for row in k.data.chunks(cols) {
                let cells: Vec<String> = row
                    .iter()
                    .map(|v| if wide { c_hex(*v) } else { self.real.lit(*v) })
                    .collect();
                let _ = writeln!(c, "    {},", cells.join(", "));
            }
            c.push_str("};\n");
        }
        let _ = write!(
            c,
            "\nvoid {stem}_init({stem}_controller *c)\n{{\n    if (c == NULL) {{\n        return;\n    }}\n\
             \x20   {stem}_reset(c);\n    c->robust = 1;\n    c->adaptation = 1;\n    c->limiter = -1;\n\
             \x20   c->outer_on = {up}_HAS_OUTER_LOOP;\n}}\n\n\
             void {stem}_reset({stem}_controller *c)\n{{\n    if (c == NULL) {{\n        return;\n    }}\n\
             \x20   for (int i = 0; i < {ns}; ++i) {{\n        c->z[i] = 0.0;\n    }}\n\
             \x20   for (int i = 0; i < {nm}; ++i) {{\n        c->theta[i] = 0.0;\n    }}\n\
             \x20   for (int i = 0; i < {m}; ++i) {{\n        c->u_prev[i] = 0.0;\n    }}\n{carry}}}\n\n\
             void {stem}_set_adaptation({stem}_controller *c, int on)\n{{\n    if (c != NULL) {{\n\
             \x20       c->adaptation = on != 0;\n    }}\n}}\n\n\
             void {stem}_set_robust({stem}_controller *c, int on)\n{{\n    if (c != NULL) {{\n\
             \x20       c->robust = on != 0;\n    }}\n}}\n\n\
             int {stem}_set_limiter({stem}_controller *c, int limiter)\n{{\n\
             \x20   if (c == NULL || limiter < -1 || limiter >= {up}_LIMITERS) {{\n\
             \x20       return {st}_INVALID_ARGUMENT;\n    }}\n    c->limiter = limiter;\n    return {st}_OK;\n}}\n\n\
             void {stem}_set_outer_loop({stem}_controller *c, int closed)\n{{\n    if (c != NULL) {{\n\
             \x20       c->outer_on = closed != 0;\n    }}\n}}\n\n\
             int {stem}_outer_loop_closed(const {stem}_controller *c)\n{{\n\
             \x20   return c != NULL && {up}_HAS_OUTER_LOOP && c->outer_on;\n}}\n\n\
             int {stem}_command_len(const {stem}_controller *c)\n{{\n\
             \x20   return {stem}_outer_loop_closed(c) ? {up}_NF : {up}_NE;\n}}\n\n",
            ns = alloc(sz.ns),
            nm = alloc(sz.n * sz.m),
            m = alloc(sz.m),
            st = self.status,
            carry = if law.carry {
                format!(
                    "    for (int i = 0; i < {}; ++i) {{\n        c->z_lo[i] = 0.0;\n    }}\n\
                     \x20   for (int i = 0; i < {}; ++i) {{\n        c->theta_lo[i] = 0.0;\n    }}\n",
                    alloc(sz.ns),
                    alloc(sz.n * sz.m)
                )
            } else {
                String::new()
            },
        );
        let _ = write!(
            c,
            "/* One sample of the law, the runtime's operations in its order. */\n\
             int {stem}_step({stem}_controller *c, const double *y_p, const double *z_p,\n\
             \x20   const double *y_g, const double *command, {stem}_output *out)\n{{\n"
        );
        let mut w = Body {
            out: String::new(),
            depth: 1,
        };
        for op in &law.step {
            self.op(&mut w, op, helpers);
        }
        c.push_str(&w.out);
        c.push_str("}\n\n");
        Ok(())
    }

    /// A constant's C name.
    fn k(&self, name: &str) -> String {
        format!("{}_{name}", self.up)
    }

    /// Which entries of constant `name` are not zero in this file's precision.
    fn nonzero(&self, name: &str) -> Vec<bool> {
        let data = self.law.constant(name).map_or(&[][..], |c| &c.data[..]);
        data.iter().map(|v| !self.real.is_zero(*v)).collect()
    }

    /// A matrix operand: a constant, or the selected mode's pointer.
    fn mat(&self, a: &MatRef) -> String {
        match a {
            MatRef::Const(n) => self.k(n),
            MatRef::Mode(base) => base.to_lowercase(),
        }
    }

    /// The name of a vector source (the state as `c->z`).
    fn src(s: Src) -> String {
        match s {
            Src::State => "c->z".into(),
            Src::Input(i) => i.name().into(),
            Src::Local(n) => n.into(),
        }
    }

    /// The length of a step argument.
    fn input_len(&self, i: Input) -> usize {
        let sz = &self.law.sizes;
        match i {
            Input::YP => sz.l,
            Input::ZP => sz.n_e,
            Input::YG => sz.p_g,
            Input::Command => sz.nc,
        }
    }

    /// The rows and columns of a matrix operand.
    fn shape(&self, a: &MatRef) -> (usize, usize) {
        let name = match a {
            MatRef::Const(n) => n.clone(),
            MatRef::Mode(base) => format!("{base}_OPEN"),
        };
        match self.law.constant(&name).map(|k| k.shape) {
            Some(Shape::Matrix(r, c)) => (r.value(), c.value()),
            _ => (0, 0),
        }
    }

    fn op(&self, w: &mut Body, o: &Op, helpers: &mut BTreeSet<Helper>) {
        let law = self.law;
        let sz = &law.sizes;
        let (up, st) = (&self.up, &self.status);
        match o {
            Op::CheckInputs => {
                w.line("(void)y_p;");
                w.line("(void)z_p;");
                w.line("(void)y_g;");
                w.line("(void)command;");
                w.line("if (c == NULL || out == NULL) {");
                w.line(&format!("    return {st}_INVALID_ARGUMENT;"));
                w.line("}");
                let inputs = [
                    (Input::YP, sz.l.to_string(), sz.l),
                    (Input::ZP, sz.n_e.to_string(), sz.n_e),
                    (Input::YG, sz.p_g.to_string(), sz.p_g),
                    (Input::Command, "used".to_string(), sz.nc),
                ];
                // Not through the exported functions: a shared library's calls to them could
                // be interposed, so the compiler would not inline them.
                w.line(&format!("int closed = {up}_HAS_OUTER_LOOP && c->outer_on;"));
                w.line(&format!("int used = closed ? {up}_NF : {up}_NE;"));
                w.line("(void)closed;");
                w.line("(void)used;");
                let nulls: Vec<String> = inputs
                    .iter()
                    .filter(|(_, _, n)| *n > 0)
                    .map(|(i, _, _)| format!("{} == NULL", i.name()))
                    .collect();
                if !nulls.is_empty() {
                    w.line(&format!("if ({}) {{", nulls.join(" || ")));
                    w.line(&format!(
                        "    return {}_refuse({st}_INVALID_ARGUMENT, -1, -1, &out->error_input, &out->error_index);",
                        self.p
                    ));
                    w.line("}");
                }
                for (status, test) in [
                    ("NON_FINITE", "!isfinite"),
                    ("OUT_OF_RANGE", &format!("!{}_within", self.p)),
                ] {
                    for (input, bound, n) in &inputs {
                        if *n == 0 {
                            continue;
                        }
                        let name = input.name();
                        w.line(&format!("for (int i = 0; i < {bound}; ++i) {{"));
                        w.line(&format!("    if ({test}({name}[i])) {{"));
                        w.line(&format!(
                            "        return {}_refuse({st}_{status}, {st}_INPUT_{}, i, &out->error_input, &out->error_index);",
                            self.p,
                            name.to_uppercase()
                        ));
                        w.line("    }");
                        w.line("}");
                    }
                }
                for s in &law.sensors {
                    let name = s.input.name();
                    let n = self.input_len(s.input);
                    let (lo, hi) = (self.k(&s.min), self.k(&s.max));
                    w.line(&format!("for (int i = 0; i < {n}; ++i) {{"));
                    w.line(&format!(
                        "    if ({name}[i] < {lo}[i] || {name}[i] > {hi}[i]) {{"
                    ));
                    w.line(&format!(
                        "        return {}_refuse({st}_SENSOR, {st}_INPUT_{}, i, &out->error_input, &out->error_index);",
                        self.p,
                        name.to_uppercase()
                    ));
                    w.line("    }");
                    w.line("}");
                }
            }
            Op::InitCommands => {
                w.line("double lim_gamma = 0.0;");
                w.decl("c_g", sz.n_f);
                w.fill("c_g", sz.n_f, "0.0");
                w.decl("c_r", sz.n_e);
                if law.has_outer {
                    w.fill("c_r", sz.n_e, "0.0");
                } else {
                    w.copy("c_r", 0, "command", 0, sz.n_e, "");
                }
            }
            Op::OuterCommands => {
                w.line("if (closed) {");
                w.depth += 1;
                if !law.limiters.is_empty() {
                    w.decl("xbar", sz.nbar);
                    w.copy("xbar", 0, "c->z", 0, sz.nbar, "");
                    w.decl("v", sz.n_e);
                    w.line("int have_v = 0;");
                    w.line("switch (c->limiter) {");
                    for l in &law.limiters {
                        w.line(&format!("case {up}_LIMITER_{}: {{", l.name.to_uppercase()));
                        w.depth += 1;
                        w.line("/* gamma = max_i ramp(|xbar_m[idx_i]|), from 0 in the limits' order */");
                        for lm in &l.limits {
                            helpers.insert(Helper::Ramp);
                            w.line(&format!(
                                "lim_gamma = {p}_max(lim_gamma, {p}_ramp(c->z[{}], {}, {}));",
                                lm.index,
                                self.real.lit(lm.inside),
                                self.real.lit(lm.outside),
                                p = self.p
                            ));
                        }
                        w.line("/* v = (K_lim xbar_m) gamma (3.92);  c_r = k_r v (3.91) */");
                        w.decl("kx", sz.n_e);
                        w.mat_vec(
                            &self.k(&l.k_lim),
                            sz.n_e,
                            sz.nbar,
                            "xbar",
                            "kx",
                            Some(&self.nonzero(&l.k_lim)),
                        );
                        w.line(&format!("for (int i = 0; i < {}; ++i) {{", sz.n_e));
                        w.line("    v[i] = kx[i] * lim_gamma;");
                        w.line("}");
                        w.mat_vec(
                            &self.k(&l.k_r),
                            sz.n_e,
                            sz.n_e,
                            "v",
                            "c_r",
                            Some(&self.nonzero(&l.k_r)),
                        );
                        w.line("have_v = 1;");
                        w.line("break;");
                        w.depth -= 1;
                        w.line("}");
                    }
                    w.line("default:");
                    w.line("    break;");
                    w.line("}");
                    w.line("/* c_g = (1 - gamma) z'_g,cmd + v (3.94)-(3.96) */");
                    w.line(&format!("for (int i = 0; i < {}; ++i) {{", sz.n_f));
                    w.line("    c_g[i] = (1.0 - lim_gamma) * command[i] + (have_v ? v[i] : 0.0);");
                    w.line("}");
                } else {
                    w.line(&format!("for (int i = 0; i < {}; ++i) {{", sz.n_f));
                    w.line("    c_g[i] = (1.0 - lim_gamma) * command[i] + 0.0;");
                    w.line("}");
                }
                w.depth -= 1;
                w.line("} else {");
                w.depth += 1;
                w.copy("c_r", 0, "command", 0, sz.n_e, "");
                w.depth -= 1;
                w.line("}");
            }
            Op::ControlLaw => {
                w.decl("x_m", sz.n);
                w.copy("x_m", 0, "c->z", sz.xm, sz.n, "");
                w.line("/* u_cmd = (K_x + Theta)^T x_m (2.9), summed over the rows in order */");
                w.decl("u_cmd", sz.m);
                w.fill("u_cmd", sz.m, "0.0");
                if sz.n > 0 && sz.m > 0 {
                    w.line(&format!("for (int i = 0; i < {}; ++i) {{", sz.n));
                    w.line(&format!("    for (int j = 0; j < {}; ++j) {{", sz.m));
                    w.line(&format!(
                        "        u_cmd[j] += ({}[i * {m} + j] + c->theta[i * {m} + j]) * x_m[i];",
                        self.k("K_X"),
                        m = sz.m
                    ));
                    w.line("    }");
                    w.line("}");
                }
            }
            Op::OutputLimit => {
                w.decl("u", sz.m);
                if law.output_limit {
                    helpers.insert(Helper::LimitInput);
                    w.line(&format!("for (int j = 0; j < {}; ++j) {{", sz.m));
                    w.line(&format!(
                        "    u[j] = {}_limit_input(u_cmd[j], c->u_prev[j], {}[j], {}[j], {}[j]);",
                        self.p,
                        self.k("U_MIN"),
                        self.k("U_MAX"),
                        self.k("U_RATE_STEP")
                    ));
                    w.line("}");
                } else {
                    w.copy("u", 0, "u_cmd", 0, sz.m, "");
                }
            }
            Op::Hedge => {
                w.line("/* h = u_cmd - u with the robust additions on */");
                w.decl("hedge", sz.n_h);
                w.line(&format!("for (int j = 0; j < {}; ++j) {{", sz.n_h));
                w.line("    hedge[j] = c->robust ? u_cmd[j] - u[j] : 0.0;");
                w.line("}");
            }
            Op::Gather { dst, parts } => {
                let len: usize = parts.iter().map(|p| p.len).sum();
                w.decl(dst, len);
                let mut at = 0;
                for p in parts {
                    let Slice {
                        src,
                        start,
                        len,
                        times_dt,
                    } = *p;
                    let scale = if times_dt {
                        format!(" * {}", self.real.lit(law.dt))
                    } else {
                        String::new()
                    };
                    w.copy(dst, at, &Self::src(src), start, len, &scale);
                    at += len;
                }
            }
            Op::SelectMode => {
                for base in law.mode_matrices() {
                    let open_name = format!("{base}_OPEN");
                    let (lower, open) = (base.to_lowercase(), self.k(&open_name));
                    let ty = match self.real {
                        Real::F32 if law.is_wide(&open_name) => "wide_double",
                        _ => "double",
                    };
                    if law.has_outer {
                        let closed = self.k(&format!("{base}_CLOSED"));
                        w.line(&format!(
                            "const {ty} *{lower} = closed ? {closed} : {open};"
                        ));
                    } else {
                        w.line(&format!("const {ty} *{lower} = {open};"));
                    }
                }
            }
            Op::Add {
                dst,
                a,
                b,
                len,
                compensated,
            } => {
                let n = *len;
                w.decl(dst, n);
                let (a, b) = (Self::src(*a), Self::src(*b));
                if *compensated {
                    w.line("/* Kahan: the sum's rounding error is carried into the next sample */");
                    w.decl("z_lo_next", n);
                    w.line(&format!("for (int i = 0; i < {n}; ++i) {{"));
                    w.line("    z_lo_next[i] = c->z_lo[i];");
                    w.depth += 1;
                    w.kahan(
                        &format!("{dst}[i]"),
                        &format!("{a}[i]"),
                        &format!("{b}[i]"),
                        "z_lo_next[i]",
                    );
                    w.depth -= 1;
                    w.line("}");
                } else {
                    w.line(&format!("for (int i = 0; i < {n}; ++i) {{"));
                    w.line(&format!("    {dst}[i] = {a}[i] + {b}[i];"));
                    w.line("}");
                }
            }
            Op::MatVec { dst, a, x } => {
                let (r, cols) = self.shape(a);
                w.decl(dst, r);
                let keep = match a {
                    MatRef::Const(n) => Some(self.nonzero(n)),
                    MatRef::Mode(_) => None,
                };
                w.mat_vec(&self.mat(a), r, cols, &Self::src(*x), dst, keep.as_deref());
            }
            Op::MatVec2 {
                dst,
                a,
                x,
                b,
                y,
                wide: true,
            } => {
                // Both products of double matrices (the law keeps them wide) accumulated in
                // double and their sum rounded once: `hac_runtime::fixed::mat_vec2_wide`.
                // `wide_double` survives the float spelling of a single-precision file as
                // `double`.
                let ((r, ca), (_, cb)) = (self.shape(a), self.shape(b));
                let (pa, pb) = (self.mat(a), self.mat(b));
                let wd = match self.real {
                    Real::F64 => "double",
                    Real::F32 => "wide_double",
                };
                // The state is read with its carry (`z + z_lo` in double), the compensated
                // sum's value.
                let wide = |s: Src| match s {
                    Src::State if law.carry => {
                        format!("(({wd})c->z[mc] + ({wd})c->z_lo[mc])")
                    }
                    s => format!("({wd}){}[mc]", Self::src(s)),
                };
                let (sx, sy) = (wide(*x), wide(*y));
                w.decl(dst, r);
                w.line(&format!("for (int mr = 0; mr < {r}; ++mr) {{"));
                w.line(&format!("    {wd} p = 0.0;"));
                w.line(&format!("    {wd} q = 0.0;"));
                if ca > 0 {
                    w.line(&format!("    for (int mc = 0; mc < {ca}; ++mc) {{"));
                    w.line(&format!("        p += {pa}[mr * {ca} + mc] * {sx};"));
                    w.line("    }");
                }
                if cb > 0 {
                    w.line(&format!("    for (int mc = 0; mc < {cb}; ++mc) {{"));
                    w.line(&format!("        q += {pb}[mr * {cb} + mc] * {sy};"));
                    w.line("    }");
                }
                w.line(&format!("    {dst}[mr] = (double)(p + q);"));
                w.line("}");
            }
            Op::MatVec2 {
                dst, a, x, b, y, ..
            } => {
                let ((r, ca), (_, cb)) = (self.shape(a), self.shape(b));
                let tmp = format!("{dst}_b");
                w.decl(dst, r);
                w.decl(&tmp, r);
                w.mat_vec(&self.mat(a), r, ca, &Self::src(*x), dst, None);
                w.mat_vec(&self.mat(b), r, cb, &Self::src(*y), &tmp, None);
                w.line(&format!("for (int i = 0; i < {r}; ++i) {{"));
                w.line(&format!("    {dst}[i] += {tmp}[i];"));
                w.line("}");
            }
            // The C output is written at the commit, from c_g (`closed` says whether).
            Op::OuterCommandOut => {}
            Op::Adaptation(inner) => {
                let nm = sz.n * sz.m;
                w.decl("theta_next", nm);
                w.copy("theta_next", 0, "c->theta", 0, nm, "");
                if law.carry {
                    w.decl("theta_lo_next", nm);
                    w.copy("theta_lo_next", 0, "c->theta_lo", 0, nm, "");
                }
                w.line("if (c->adaptation) {");
                w.depth += 1;
                for o in inner {
                    self.op(w, o, helpers);
                }
                w.depth -= 1;
                w.line("}");
            }
            Op::Trapezoid => {
                w.decl("x_avg", sz.n);
                w.line(&format!("for (int i = 0; i < {}; ++i) {{", sz.n));
                w.line(&format!(
                    "    x_avg[i] = (x_m[i] + z_next[{} + i]) * 0.5;",
                    sz.xm
                ));
                w.line("}");
            }
            Op::SignLambda => {
                w.line(&format!("for (int j = 0; j < {}; ++j) {{", sz.m));
                w.line(&format!("    s[j] = s[j] * {}[j];", self.k("SIGN_LAMBDA")));
                w.line("}");
            }
            Op::ThetaUpdate => self.theta_update(w, helpers),
            Op::Commit => {
                let nm = sz.n * sz.m;
                w.line("/* Refused, not committed, beyond the limit or not finite. */");
                for (v, n, test) in [
                    ("z_next", sz.ns, format!("!{}_within", self.p)),
                    ("theta_next", nm, format!("!{}_within", self.p)),
                    ("u", sz.m, "!isfinite".to_string()),
                    ("u_cmd", sz.m, "!isfinite".to_string()),
                ] {
                    if n == 0 {
                        continue;
                    }
                    w.line(&format!("for (int i = 0; i < {n}; ++i) {{"));
                    w.line(&format!("    if ({test}({v}[i])) {{"));
                    w.line(&format!(
                        "        return {}_refuse({st}_STATE_NON_FINITE, -1, -1, &out->error_input, &out->error_index);",
                        self.p
                    ));
                    w.line("    }");
                    w.line("}");
                }
                if law.carry {
                    w.line(&format!("for (int i = 0; i < {}; ++i) {{", sz.ns));
                    w.line(&format!("    if (!{}_within(z_lo_next[i])) {{", self.p));
                    w.line(&format!(
                        "        return {}_refuse({st}_STATE_NON_FINITE, -1, -1, &out->error_input, &out->error_index);",
                        self.p
                    ));
                    w.line("    }");
                    w.line("}");
                }
                w.copy("c->z", 0, "z_next", 0, sz.ns, "");
                if law.carry {
                    w.copy("c->z_lo", 0, "z_lo_next", 0, sz.ns, "");
                }
                w.copy("c->theta", 0, "theta_next", 0, nm, "");
                if law.carry {
                    w.copy("c->theta_lo", 0, "theta_lo_next", 0, nm, "");
                }
                w.copy("c->u_prev", 0, "u", 0, sz.m, "");
                w.copy("out->u", 0, "u", 0, sz.m, "");
                w.copy("out->u_cmd", 0, "u_cmd", 0, sz.m, "");
                w.copy("out->r", 0, "r", 0, sz.n_e, "");
                w.copy("out->z_p_cmd", 0, "z_p_cmd", 0, sz.n_e, "");
                if law.has_outer {
                    w.line("out->has_z_g_cmd = closed;");
                    w.line("if (closed) {");
                    w.depth += 1;
                    w.copy("out->z_g_cmd", 0, "c_g", 0, sz.n_f, "");
                    w.depth -= 1;
                    w.line("}");
                } else {
                    w.line("out->has_z_g_cmd = 0;");
                }
                w.line("out->gamma = lim_gamma;");
                w.copy("out->e_y", 0, "e_y", 0, sz.pp, "");
                w.line("out->error_input = -1;");
                w.line("out->error_index = -1;");
                w.line(&format!("return {st}_OK;"));
            }
        }
    }

    /// [`Op::ThetaUpdate`] as [`Law::update`] says (the Rust renderer's `theta_update`).
    fn theta_update(&self, w: &mut Body, helpers: &mut BTreeSet<Helper>) {
        let sz = &self.law.sizes;
        let (n, m) = (sz.n, sz.m);
        let gamma = self.k("GAMMA");
        let keep_gamma = self.nonzero("GAMMA");
        let carry = self.law.carry;
        // `dst = theta + delta`, compensated with the law's carry (`hac_runtime::fixed::kahan_add`:
        // `d = delta + lo; t = theta + d; lo = d - (t - theta)`).
        let add = |w: &mut Body, dst: &str, theta: &str, delta: &str, lo: &str| {
            if carry {
                w.kahan(dst, theta, delta, lo);
            } else {
                w.line(&format!("{dst} = {theta} + {delta};"));
            }
        };
        let plain = |w: &mut Body| {
            w.line("/* Theta - (Gamma x_avg) s^T (2.57) */");
            w.decl("gx", n);
            w.mat_vec(&gamma, n, n, "x_avg", "gx", Some(&keep_gamma));
            w.line(&format!("for (int i = 0; i < {n}; ++i) {{"));
            w.line(&format!("    for (int j = 0; j < {m}; ++j) {{"));
            w.depth += 2;
            let k = format!("theta_next[i * {m} + j]");
            add(
                w,
                &k,
                &k,
                "-(gx[i] * s[j])",
                &format!("theta_lo_next[i * {m} + j]"),
            );
            w.depth -= 2;
            w.line("    }");
            w.line("}");
        };
        let (freeze, projection) = match self.law.update {
            Update::Plain => {
                plain(w);
                return;
            }
            Update::Columns { freeze, projection } => (freeze, projection),
        };
        w.line("if (!c->robust) {");
        w.depth += 1;
        plain(w);
        w.depth -= 1;
        w.line("} else {");
        w.depth += 1;
        w.line("/* Column by column: freeze, smooth projection, safeguard */");
        w.decl("gx", n);
        w.mat_vec(&gamma, n, n, "x_avg", "gx", Some(&keep_gamma));
        w.line(&format!("for (int j = 0; j < {m}; ++j) {{"));
        w.depth += 1;
        if freeze {
            w.line("if (u[j] != u_cmd[j]) {");
            w.line("    continue;");
            w.line("}");
        }
        w.decl("delta", n);
        w.decl("theta_j", n);
        w.line(&format!("for (int i = 0; i < {n}; ++i) {{"));
        w.line("    delta[i] = -(gx[i] * s[j]);");
        w.line(&format!("    theta_j[i] = c->theta[i * {m} + j];"));
        w.line("}");
        if projection {
            helpers.insert(Helper::Projection);
            w.decl("gt", n);
            w.mat_vec(&gamma, n, n, "theta_j", "gt", Some(&keep_gamma));
            w.line(&format!(
                "double radius = {}[j];",
                self.k("PROJECTION_RADIUS")
            ));
            w.line(&format!(
                "{}_smooth_projection(theta_j, delta, gt, radius, {}[0], {n});",
                self.p,
                self.k("PROJECTION_TOLERANCE")
            ));
            w.decl("col", n);
            w.line(&format!("for (int i = 0; i < {n}; ++i) {{"));
            w.depth += 1;
            add(
                w,
                "col[i]",
                "theta_j[i]",
                "delta[i]",
                &format!("theta_lo_next[i * {m} + j]"),
            );
            w.depth -= 1;
            w.line("}");
            w.decl("phi_s", n);
            let call = format!(
                "{}_ball_projection(col, radius, {}, {}, phi_s, {n})",
                self.p,
                self.k("GAMMA_BASIS"),
                self.k("GAMMA_EIGENVALUES")
            );
            if carry {
                // A column the safeguard moved is its projection, and carries nothing.
                w.line(&format!("int moved = {call};"));
            } else {
                w.line(&format!("{call};"));
            }
            w.line(&format!("for (int i = 0; i < {n}; ++i) {{"));
            if carry {
                w.line("    if (moved) {");
                w.line(&format!("        theta_lo_next[i * {m} + j] = 0.0;"));
                w.line("    }");
            }
            w.line(&format!("    theta_next[i * {m} + j] = col[i];"));
            w.line("}");
        } else {
            w.line(&format!("for (int i = 0; i < {n}; ++i) {{"));
            w.depth += 1;
            add(
                w,
                &format!("theta_next[i * {m} + j]"),
                "theta_j[i]",
                "delta[i]",
                &format!("theta_lo_next[i * {m} + j]"),
            );
            w.depth -= 1;
            w.line("}");
        }
        w.depth -= 1;
        w.line("}");
        w.depth -= 1;
        w.line("}");
    }
}

/// A step's body being written, at an indentation depth.
struct Body {
    out: String,
    depth: usize,
}

impl Body {
    fn line(&mut self, s: &str) {
        for _ in 0..self.depth {
            self.out.push_str("    ");
        }
        self.out.push_str(s);
        self.out.push('\n');
    }
    /// `double name[n];` (at least one entry; an empty one is marked used, as nothing reads
    /// it).
    fn decl(&mut self, name: &str, n: usize) {
        self.line(&format!("double {name}[{}];", alloc(n)));
        if n == 0 {
            self.line(&format!("(void){name};"));
        }
    }
    fn fill(&mut self, name: &str, n: usize, v: &str) {
        if n > 0 {
            self.line(&format!("for (int i = 0; i < {n}; ++i) {{"));
            self.line(&format!("    {name}[i] = {v};"));
            self.line("}");
        }
    }
    /// `y = A x` for `A` row-major `rows x cols`, each entry summed from `0.0` in column order
    /// (`hac_runtime::fixed::mat_vec`), one expression per row (measured with the zero terms of
    /// constants left out: GHV lateral at `-O2` 261 -> 158 ns, one noisy run each).
    fn mat_vec(
        &mut self,
        a: &str,
        rows: usize,
        cols: usize,
        x: &str,
        y: &str,
        keep: Option<&[bool]>,
    ) {
        // Unrolled, so that `-O2` (which does not unroll) gets straight-line code; each row
        // summed from 0.0 in column order, the runtime's order. `keep` (a constant's entries
        // that are not zero, row-major) leaves out the zero terms: bit for bit the same on
        // finite operands, since `acc + (+-0)` is `acc` for every sum from `+0`
        // (`hac_codegen`'s Rust renderer does the same, `const_products`).
        for i in 0..rows {
            let mut line = format!("{y}[{i}] = 0.0");
            for j in 0..cols {
                if keep.is_none_or(|k| k[i * cols + j]) {
                    let _ = write!(line, " + {a}[{}] * {x}[{j}]", i * cols + j);
                }
            }
            line.push(';');
            self.line(&line);
        }
    }
    /// `dst = a + b` compensated, `lo` carrying the rounding error in and out
    /// (`hac_runtime::fixed::kahan_add`'s operations in its order), in a block of its own.
    fn kahan(&mut self, dst: &str, a: &str, b: &str, lo: &str) {
        self.line("{");
        self.line(&format!("    double kd = {b} + {lo};"));
        self.line(&format!("    double kt = {a} + kd;"));
        self.line(&format!("    {lo} = kd - (kt - {a});"));
        self.line(&format!("    {dst} = kt;"));
        self.line("}");
    }
    /// `dst[at + i] = src[start + i] scale` for `i < n`.
    fn copy(&mut self, dst: &str, at: usize, src: &str, start: usize, n: usize, scale: &str) {
        if n == 0 {
            return;
        }
        let off = |base: usize| {
            if base == 0 {
                "i".to_string()
            } else {
                format!("{base} + i")
            }
        };
        self.line(&format!("for (int i = 0; i < {n}; ++i) {{"));
        self.line(&format!(
            "    {dst}[{}] = {src}[{}]{scale};",
            off(at),
            off(start)
        ));
        self.line("}");
    }
}
