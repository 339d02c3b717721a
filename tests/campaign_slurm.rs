//! A campaign through a real Slurm cluster: `examples/slurm/local-cluster.sh start` brings up a
//! single-node cluster on this machine (slurmctld, slurmd, munge), `sbatch --wait --array=0-2
//! examples/slurm/campaign.sbatch` flies pendulum's `outer_robustness` (cut to 12 samples) as
//! three shards, one per array task, and `hac campaign merge` of the three must give the same
//! bytes (samples.csv, summary.json, envelope.json) as the one-process `hac campaign`. It shows that the job
//! script's shard arithmetic (task index and array size) covers every sample once and that what a
//! cluster writes merges to what one machine writes.
//!
//! CI runs it from a clean clone after `./hac.sh test`'s setup, which installs slurm-wlm and munge
//! (`HAC_SLURM=1`); there, no `sbatch` is a failure. Elsewhere, without Slurm, it is skipped with
//! a note. It needs root (slurmd runs the jobs). The cluster is left running for the next run
//! (`examples/slurm/local-cluster.sh stop` stops it).

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn on_path(program: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(program).is_file()))
}

fn text(out: &Output) -> String {
    format!(
        "status {}\n--- stdout:\n{}--- stderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

fn hac(args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_hac"))
        .args(args)
        .current_dir(root())
        .env("OPENBLAS_NUM_THREADS", "1")
        .output()
        .unwrap();
    assert!(out.status.success(), "hac {args:?}: {}", text(&out));
}

/// Every log the array's tasks left (Slurm's own files and the script's per-task ones).
fn task_logs(out: &Path) -> String {
    let mut files: Vec<PathBuf> = [out.to_path_buf(), out.join("logs")]
        .iter()
        .filter_map(|d| std::fs::read_dir(d).ok())
        .flatten()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "out" || x == "log"))
        .collect();
    files.sort();
    let mut s = String::new();
    for f in files {
        s += &format!(
            "--- {}:\n{}\n",
            f.display(),
            std::fs::read_to_string(&f).unwrap_or_default()
        );
    }
    if s.is_empty() {
        s = format!("(no task logs under {})", out.display());
    }
    s
}

#[test]
fn a_campaign_as_a_slurm_job_array_merges_to_the_one_process_bytes() {
    if !on_path("sbatch") {
        if std::env::var_os("CI").is_some() {
            panic!("Slurm is not installed: run ./hac.sh setup");
        }
        eprintln!("campaign_slurm: skipped, no `sbatch` on PATH (./hac.sh setup installs Slurm)");
        return;
    }
    let started = Instant::now();
    let cluster = Command::new(root().join("examples/slurm/local-cluster.sh"))
        .arg("start")
        .output()
        .unwrap();
    assert!(
        cluster.status.success(),
        "local-cluster.sh start: {}",
        text(&cluster)
    );
    let state = std::env::var_os("HAC_SLURM_DIR").map_or("/tmp/hac-slurm".into(), PathBuf::from);
    let conf = state.join("slurm.conf");
    assert!(conf.is_file(), "{} missing after start", conf.display());
    eprintln!("campaign_slurm: cluster up in {:?}", started.elapsed());

    let tmp = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("campaign_slurm");
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).unwrap();
    let shipped = std::fs::read_to_string(root().join("specs/pendulum.spec")).unwrap();
    let small = shipped.replacen("samples = 200", "samples = 12", 1);
    assert_ne!(
        small, shipped,
        "specs/pendulum.spec has no `samples = 200` any more"
    );
    let spec = tmp.join("pendulum.spec");
    std::fs::write(&spec, small).unwrap();
    let out = tmp.join("out");
    std::fs::create_dir_all(&out).unwrap();

    // A name of this run's own, to cancel exactly its tasks if they never finish.
    let name = format!("hac-campaign-test-{}", std::process::id());
    let mut sbatch = Command::new("sbatch")
        .args(["--wait", "--array=0-2", "--job-name", &name, "--chdir"])
        .arg(root())
        // Slurm's own per-task files with the rest, not in the repository.
        .arg(format!("--output={}/slurm-%A_%a.out", out.display()))
        .arg(root().join("examples/slurm/campaign.sbatch"))
        .env("SLURM_CONF", &conf)
        .env("SPEC", &spec)
        .env("CAMPAIGN", "outer_robustness")
        .env("OUT", &out)
        .env("HAC", env!("CARGO_BIN_EXE_hac"))
        .env("OPENBLAS_NUM_THREADS", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    // Bounded: three 4-sample shards take a second or two each.
    let deadline = Duration::from_secs(120);
    while sbatch.try_wait().unwrap().is_none() {
        if t0.elapsed() > deadline {
            let _ = sbatch.kill();
            let queue = Command::new("squeue")
                .env("SLURM_CONF", &conf)
                .output()
                .map(|o| text(&o))
                .unwrap_or_default();
            let _ = Command::new("scancel")
                .args(["--name", &name])
                .env("SLURM_CONF", &conf)
                .status();
            panic!(
                "sbatch --wait did not return in {deadline:?}; squeue:\n{queue}\n{}",
                task_logs(&out)
            );
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let submitted = sbatch.wait_with_output().unwrap();
    assert!(
        submitted.status.success(),
        "sbatch --wait --array=0-2 campaign.sbatch: {}\n{}",
        text(&submitted),
        task_logs(&out)
    );
    eprintln!("campaign_slurm: the job array ran in {:?}", t0.elapsed());

    let shards: Vec<String> = (0..3)
        .map(|k| out.join(format!("shard-{k}")).display().to_string())
        .collect();
    for (k, dir) in shards.iter().enumerate() {
        let path = Path::new(dir).join("shard.json");
        let shard: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(&path)
                .unwrap_or_else(|e| panic!("{}: {e}\n{}", path.display(), task_logs(&out))),
        )
        .unwrap();
        assert_eq!(shard["shard"], k, "{}", path.display());
        assert_eq!(shard["shards"], 3, "{}", path.display());
    }
    let merged = out.join("merged");
    let one = out.join("one");
    let mut merge = vec!["campaign", "merge"];
    merge.extend(shards.iter().map(String::as_str));
    merge.extend(["--out", merged.to_str().unwrap()]);
    hac(&merge);
    hac(&[
        "campaign",
        spec.to_str().unwrap(),
        "outer_robustness",
        "--out",
        one.to_str().unwrap(),
        "--threads",
        "2",
    ]);
    for file in ["samples.csv", "summary.json", "envelope.json"] {
        let a = std::fs::read(merged.join(file)).unwrap();
        let b = std::fs::read(one.join(file)).unwrap();
        assert!(
            a == b,
            "{file}: the merged shards differ from the one-process run ({} vs {} bytes)",
            a.len(),
            b.len()
        );
    }
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(one.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["samples"], 12, "{summary}");
    assert_eq!(summary["manifest"]["samples"], 12);
    eprintln!("campaign_slurm: done in {:?}", started.elapsed());
}
