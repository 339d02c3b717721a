//! The `hac` command line.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "hac",
    version,
    about = "Hierarchical adaptive flight controllers from a declarative spec"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum CampaignCommand {
    /// Combine the shards of one campaign (`--shard k/K` runs, every k once) into its
    /// `samples.csv` and `summary.json`, the same bytes one process writes.
    Merge {
        /// The shards' output directories.
        #[arg(required = true)]
        dirs: Vec<std::path::PathBuf>,
        /// Output directory (default `out/NAME/`).
        #[arg(long)]
        out: Option<std::path::PathBuf>,
    },
}

#[derive(Subcommand)]
enum Command {
    /// Parse and validate specs; print what was understood (exit 1 on any error).
    Check {
        /// Spec files.
        #[arg(required = true)]
        specs: Vec<std::path::PathBuf>,
        /// Print JSON instead of text: one object for one spec, an array for several.
        #[arg(long)]
        json: bool,
    },
    /// Synthesise and certify every subsystem: a readable report, or JSON (exit 1 on any failure).
    Synth {
        spec: std::path::PathBuf,
        /// Print the design as JSON (docs/design-json.md).
        #[arg(long)]
        json: bool,
    },
    /// Spec to verdict: check, synthesise and certify, fly every scenario, and write the design
    /// JSON, CSVs, figures and `report.html` (exit 1 when a certificate fails or a scenario does
    /// not behave as the spec expects).
    Run {
        spec: std::path::PathBuf,
        /// Output directory (default `out/<spec-stem>/`).
        #[arg(long)]
        out: Option<std::path::PathBuf>,
        /// Keep every k-th controller sample in the CSV files (metrics use all, figures all
        /// within 4002 points per curve, peaks kept).
        #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..))]
        every: u32,
    },
    /// The nonlinear vehicle model of a spec: trim, linearisation against the spec's subsystems,
    /// modes (eigenvalues, sensitivity, classification) and the uncertainty cases.
    Analyze { spec: std::path::PathBuf },
    /// Record a spec's certified design in `NAME.offline.json` next to it (the spec's hash and the
    /// answer of every SDP): `controller!` and the `Builder` replay it and build without an SDP
    /// solver or a system BLAS (docs/offline-designs.md).
    Design {
        spec: std::path::PathBuf,
        /// Where to write it (default: next to the spec, `NAME.offline.json`).
        #[arg(long)]
        out: Option<std::path::PathBuf>,
        /// Write nothing: replay the existing file without solving, exit 1 if it is missing,
        /// stale or no longer certifies (for CI).
        #[arg(long)]
        check: bool,
    },
    /// Generate a spec's controllers: fixed-size `no_std` Rust (what `controller!` and the
    /// build.rs `Builder` emit; printed, or `DIR/NAME.rs` with `--out`) or C99 (`DIR/PREFIX.h`
    /// and `DIR/PREFIX.c`); exit 1 on a spec error, a failing certificate or a design the target
    /// cannot express.
    Gen {
        spec: std::path::PathBuf,
        /// The language to render the law in.
        #[arg(long, value_enum, default_value_t = Target::Rust)]
        target: Target,
        /// Write the files here (C: default `out/<spec-stem>/c/`, FMU: `out/<spec-stem>/fmu/`;
        /// Rust: default stdout).
        #[arg(long)]
        out: Option<std::path::PathBuf>,
        /// Prefix of every C name (default: the spec's stem, e.g. `b747`).
        #[arg(long)]
        prefix: Option<String>,
        /// Print the specialised simulation instead (Rust only: the nonlinear vehicle model with
        /// the spec's constants folded in, the controllers, a runner per nonlinear scenario).
        #[arg(long)]
        simulation: bool,
    },
    /// Write a spec from an outside model: `hac import jsbsim` trims and linearises a JSBSim
    /// aircraft and writes its longitudinal partition with default scenarios (docs/jsbsim.md).
    Import {
        #[command(subcommand)]
        from: ImportFrom,
    },
    /// Fly a spec's `campaign`: its scenario over every sample of its uncertainty, on every
    /// core; `samples.csv` (a row per sample) and `summary.json` in `out/NAME/` (exit 1 only
    /// when it cannot run: failed samples are its result). `hac campaign merge DIR...` combines
    /// shards (docs/campaigns.md).
    #[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
    Campaign {
        #[command(subcommand)]
        merge: Option<CampaignCommand>,
        /// The spec.
        #[arg(required = true)]
        spec: Option<std::path::PathBuf>,
        /// The campaign's name.
        #[arg(required = true)]
        name: Option<String>,
        /// Fly only the k-th of K slices (0-based: `0/4` to `3/4`), for a cluster's array job;
        /// `hac campaign merge` combines them.
        #[arg(long)]
        shard: Option<hac::campaign::Shard>,
        /// Output directory (default `out/NAME/`, a shard `out/NAME/shard-k-of-K/`).
        #[arg(long)]
        out: Option<std::path::PathBuf>,
        /// Threads (default: every core). The rows do not depend on it.
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
        threads: Option<u32>,
    },
    /// Fly scenarios: write `DIR/NAME.csv` per scenario (exit 1 when one does not behave as the
    /// spec expects).
    Sim {
        spec: std::path::PathBuf,
        /// Scenario to fly (repeatable).
        #[arg(long = "scenario", short = 's')]
        scenarios: Vec<String>,
        /// Fly every scenario of the spec.
        #[arg(long, conflicts_with = "scenarios")]
        all: bool,
        /// Output directory (default `out/<spec-stem>/`).
        #[arg(long)]
        out: Option<std::path::PathBuf>,
        /// Keep every k-th controller sample in the CSV.
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
        every: u32,
        /// Print one JSON summary per scenario instead of text.
        #[arg(long)]
        json: bool,
        /// Also draw each scenario as `DIR/NAME.png` and `DIR/NAME.svg`.
        #[arg(long)]
        plot: bool,
    },
}

/// The targets `hac gen` renders the law in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum Target {
    /// Fixed-size `no_std` Rust, f64 (bit-identical to the runtime).
    Rust,
    /// The same in single precision (`f32`): the delta form with a compensated state update.
    #[value(name = "rust-f32")]
    RustF32,
    /// C99: one header and one source file, no heap, the state in a caller-owned struct.
    C,
    /// C99 in single precision (`float`), for single-precision FPUs: the delta form with a
    /// compensated state update (docs/c-target.md).
    #[value(name = "c-f32")]
    CF32,
    /// FMI 2.0 co-simulation FMUs, one per subsystem (the C target compiled for this platform,
    /// its sources and modelDescription.xml).
    Fmu,
}

#[derive(Subcommand)]
enum ImportFrom {
    /// Trim and linearise a JSBSim aircraft (the official `jsbsim` Python package, set up by
    /// `./hac.sh setup`) and write the thesis's longitudinal partition as a spec; then design it,
    /// close the designed inner loop on JSBSim's whole linear model and print its modes (exit 1
    /// when the design does not certify or that loop is unstable; the spec is written anyway).
    Jsbsim {
        /// JSBSim's aircraft directory name (B747, c172p, 737, ...).
        #[arg(long)]
        aircraft: String,
        /// Altitude above sea level: `20000ft` (ft when no unit is given).
        #[arg(long, value_parser = parse_feet)]
        altitude: f64,
        /// Calibrated airspeed, JSBSim's `ic/vc-kts`: `300kt` (kt when no unit is given).
        #[arg(long, value_parser = parse_knots, required_unless_present = "mach", conflicts_with = "mach")]
        speed: Option<f64>,
        /// Mach number instead of `--speed`.
        #[arg(long)]
        mach: Option<f64>,
        /// Which axis to partition: `longitudinal` (alpha, q; theta, h; elevator) or `lateral`
        /// (beta, p, r; phi, psi; aileron, rudder).
        #[arg(long, default_value = "longitudinal", value_parser = ["longitudinal", "lateral"])]
        axis: String,
        /// The controller's sample rate in Hz. The default knobs give the 747's closed outer
        /// loop modes near 480 rad/s, beyond what 120 Hz resolves (the certificate's sampled
        /// check refuses it), hence 1 kHz, the rate of the shipped specs.
        #[arg(long, default_value_t = 1000.0)]
        rate: f64,
        /// Where to write the spec.
        #[arg(long)]
        out: std::path::PathBuf,
    },
}

/// A number with an optional unit suffix (`20000ft`, `20000 ft`, `20000`).
fn parse_with_unit(s: &str, unit: &str) -> Result<f64, String> {
    let t = s.trim();
    let t = t.strip_suffix(unit).unwrap_or(t).trim();
    match t.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!(
            "expected a positive number in {unit}, like `300{unit}`; got `{s}`"
        )),
    }
}

fn parse_feet(s: &str) -> Result<f64, String> {
    parse_with_unit(s, "ft")
}

fn parse_knots(s: &str) -> Result<f64, String> {
    parse_with_unit(s, "kt")
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Check { specs, json } => check(&specs, json),
        Command::Synth { spec, json } => synth(&spec, json),
        Command::Gen {
            spec,
            target,
            out,
            prefix,
            simulation,
        } => gen(&spec, target, out.as_deref(), prefix.as_deref(), simulation),
        Command::Design { spec, out, check } => design(&spec, out.as_deref(), check),
        Command::Analyze { spec } => analyze(&spec),
        Command::Import {
            from:
                ImportFrom::Jsbsim {
                    aircraft,
                    altitude,
                    speed,
                    mach,
                    axis,
                    rate,
                    out,
                },
        } => {
            let speed = match (speed, mach) {
                (_, Some(m)) => hac::jsbsim::Speed::Mach(m),
                (Some(v), None) => hac::jsbsim::Speed::CalibratedKts(v),
                (None, None) => unreachable!("clap requires --speed or --mach"),
            };
            let req = hac::import::Request {
                aircraft,
                condition: hac::jsbsim::Condition {
                    altitude_ft: altitude,
                    speed,
                },
                rate_hz: rate,
                axis: hac::import::Axis::parse(&axis).expect("clap checks the axis"),
            };
            import_jsbsim(&req, &out)
        }
        Command::Run { spec, out, every } => run(&spec, out.as_deref(), every as usize),
        Command::Campaign {
            merge: Some(CampaignCommand::Merge { dirs, out }),
            ..
        } => campaign_merge(&dirs, out.as_deref()),
        Command::Campaign {
            spec,
            name,
            shard,
            out,
            threads,
            ..
        } => match (spec, name) {
            (Some(spec), Some(name)) => campaign(
                &spec,
                &name,
                shard,
                out.as_deref(),
                threads.map(|t| t as usize),
            ),
            _ => unreachable!("clap requires SPEC and NAME without `merge`"),
        },
        Command::Sim {
            spec,
            scenarios,
            all,
            out,
            every,
            json,
            plot,
        } => sim(
            &spec,
            &scenarios,
            all,
            out.as_deref(),
            every as usize,
            json,
            plot,
        ),
    }
}

/// Load a spec and check its vehicle block as the model reads it: a key the model does not know,
/// a missing or misshapen one is a located spec error (file:line:col of the key, or of the
/// vehicle's name for a missing key), as for any other mistake in the spec.
fn load(path: &std::path::Path) -> Result<hac_dsl::spec::Spec, hac_dsl::LoadError> {
    let spec = hac_dsl::load(path)?;
    let src = std::fs::read_to_string(path).unwrap_or_default();
    hac::vehicle::check_located(&spec, &path.display().to_string(), &src)?;
    Ok(spec)
}

fn check(paths: &[std::path::PathBuf], json: bool) -> ExitCode {
    let mut ok = true;
    let mut out = Vec::new();
    for p in paths {
        let shown = p.display().to_string();
        match load(p) {
            Ok(spec) => {
                if json {
                    out.push(hac::check::summary_json(&shown, &spec));
                } else {
                    print!("{}", hac::check::summary_text(&shown, &spec));
                }
            }
            Err(e) => {
                ok = false;
                if json {
                    out.push(error_json(&shown, &e));
                } else {
                    report(&e);
                }
            }
        }
    }
    if json {
        let v = if out.len() == 1 {
            out.pop().unwrap_or_default()
        } else {
            serde_json::Value::Array(out)
        };
        println!("{}", serde_json::to_string_pretty(&v).unwrap_or_default());
    }
    if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

fn error_json(path: &str, e: &hac_dsl::LoadError) -> serde_json::Value {
    use serde_json::json;
    match e {
        hac_dsl::LoadError::Io { .. } => {
            json!({"spec": path, "ok": false, "errors": [{"message": e.to_string()}]})
        }
        hac_dsl::LoadError::Spec(se) => {
            let errors: Vec<_> = se
                .errors
                .iter()
                .map(|x| {
                    let (line, col) = hac_dsl::diag::line_col(&se.source, x.span.start);
                    json!({"location": se.location(x), "line": line, "col": col, "code": x.code, "message": x.message, "help": x.help})
                })
                .collect();
            json!({"spec": path, "ok": false, "errors": errors})
        }
    }
}

/// Renders errors on stderr: with snippets and carets on a terminal, as one plain
/// `file:line:col: error: message` line each otherwise (logs, CI, editors' problem matchers).
fn report(e: &hac_dsl::LoadError) {
    match e {
        hac_dsl::LoadError::Io { .. } => eprintln!("error: {e}"),
        hac_dsl::LoadError::Spec(se) => report_spec_errors(se),
    }
}

fn report_spec_errors(se: &hac_dsl::SpecErrors) {
    use std::io::IsTerminal;
    if std::io::stderr().is_terminal() {
        for d in se.diagnostics() {
            eprintln!("{:?}", miette::Report::new(d));
        }
    } else {
        eprint!("{}", se.plain());
    }
    let n = se.errors.len();
    eprintln!("{}: {n} error{}", se.path, if n == 1 { "" } else { "s" });
}

/// Load and synthesise; on failure, report (as text or JSON) and give the exit code.
fn designed(
    path: &std::path::Path,
    json: bool,
) -> Result<(hac_dsl::spec::Spec, hac_synth::Design), ExitCode> {
    designed_by(path, json, |spec, _| hac_synth::synthesize(spec))
}

/// Load and design with `synthesize` (given the spec and its text); on failure, report (as text
/// or JSON) and give the exit code.
fn designed_by<T>(
    path: &std::path::Path,
    json: bool,
    synthesize: impl FnOnce(&hac_dsl::spec::Spec, &str) -> Result<T, Vec<hac_synth::SynthError>>,
) -> Result<(hac_dsl::spec::Spec, T), ExitCode> {
    let shown = path.display().to_string();
    let spec = match load(path) {
        Ok(s) => s,
        Err(e) => {
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&error_json(&shown, &e)).unwrap_or_default()
                );
            } else {
                report(&e);
            }
            return Err(ExitCode::FAILURE);
        }
    };
    let src = std::fs::read_to_string(path).unwrap_or_default();
    match synthesize(&spec, &src) {
        Ok(design) => Ok((spec, design)),
        Err(errors) => {
            let located: Vec<hac_dsl::SpecError> = errors
                .iter()
                .map(|e| {
                    hac_dsl::SpecError::new(e.code(), e.span(), e.to_string())
                        .label("this subsystem")
                })
                .collect();
            let n = located.len();
            let se = hac_dsl::SpecErrors::new(&shown, &src, located);
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&error_json(
                        &shown,
                        &hac_dsl::LoadError::Spec(se)
                    ))
                    .unwrap_or_default()
                );
            } else {
                report_spec_errors(&se);
                eprintln!(
                    "{shown}: {n} subsystem{} could not be designed",
                    if n == 1 { "" } else { "s" }
                );
            }
            Err(ExitCode::FAILURE)
        }
    }
}

fn synth(path: &std::path::Path, json: bool) -> ExitCode {
    let shown = path.display().to_string();
    let (spec, design) = match designed(path, json) {
        Ok(x) => x,
        Err(code) => return code,
    };
    if json {
        let v = hac::synth_report::design_json(&shown, &spec, &design);
        println!("{}", serde_json::to_string_pretty(&v).unwrap_or_default());
    } else {
        print!("{}", hac::synth_report::design_text(&shown, &spec, &design));
    }
    ExitCode::SUCCESS
}

fn sim(
    path: &std::path::Path,
    names: &[String],
    all: bool,
    out: Option<&std::path::Path>,
    every: usize,
    json: bool,
    plot: bool,
) -> ExitCode {
    use serde_json::json;
    let (spec, design) = match designed(path, json) {
        Ok(x) => x,
        Err(code) => return code,
    };
    let picked: Vec<&hac_dsl::spec::Scenario> = if all {
        spec.scenarios.iter().collect()
    } else if names.is_empty() {
        eprintln!("error: name a scenario with `--scenario NAME`, or fly them all with `--all`");
        list_scenarios(&spec);
        return ExitCode::from(2);
    } else {
        let mut v = Vec::new();
        for n in names {
            match spec.scenario(n) {
                Some(s) => v.push(s),
                None => {
                    let known: Vec<&str> = spec.scenarios.iter().map(|s| s.name.as_str()).collect();
                    eprintln!(
                        "error: {} has no scenario `{n}`{}",
                        path.display(),
                        hac_dsl::diag::suggest(n, known.iter().copied())
                            .map(|s| format!(" (did you mean `{s}`?)"))
                            .unwrap_or_default()
                    );
                    list_scenarios(&spec);
                    return ExitCode::from(2);
                }
            }
        }
        v
    };
    let dir = hac::sim::out_dir(path, out);
    let mut ok = true;
    // Every `every`-th sample is recorded, streamed to the CSV (and the figure) as it is made.
    let streams = hac::sim::Streams {
        every,
        csv: Some((&dir, 1)),
        metrics: false,
        figure: plot,
        quiet: false,
    };
    for sc in picked {
        match hac::sim::fly_streamed(&spec, &design, sc, &streams) {
            Err(hac::sim::FlyError::Csv(e)) => {
                eprintln!(
                    "error: cannot write the trace of `{}` to {}: {e}",
                    sc.name,
                    dir.display()
                );
                return ExitCode::FAILURE;
            }
            Ok(flight) => {
                let csv = flight.csv.as_ref().map(|c| c.0.clone()).unwrap_or_default();
                ok &= flight.as_expected();
                let mut figure = None;
                if let Some(fig) = &flight.figure {
                    let stem = dir.join(&flight.name);
                    let title = sc.description.as_deref().unwrap_or(&sc.name);
                    match hac::plot::write(fig, title, &stem) {
                        Ok(_) => figure = Some(stem.with_extension("png").display().to_string()),
                        Err(e) => {
                            eprintln!("error: cannot draw `{}`: {e}", sc.name);
                            ok = false;
                        }
                    }
                }
                if json {
                    let v = json!({
                        "scenario": flight.name,
                        "completed": flight.outcome.completed,
                        "diverged_at": flight.outcome.diverged_at,
                        "reason": flight.outcome.reason,
                        "as_expected": flight.as_expected(),
                        "csv": csv.display().to_string(),
                        "figure": figure,
                    });
                    println!("{}", serde_json::to_string(&v).unwrap_or_default());
                } else {
                    println!("{}: {} -> {}", flight.name, flight.verdict(), csv.display());
                }
            }
            Err(e) => {
                ok = false;
                if json {
                    let v = json!({"scenario": sc.name, "error": e.to_string()});
                    println!("{}", serde_json::to_string(&v).unwrap_or_default());
                } else {
                    eprintln!("error: {e}");
                }
            }
        }
    }
    if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

fn list_scenarios(spec: &hac_dsl::spec::Spec) {
    let names: Vec<&str> = spec.scenarios.iter().map(|s| s.name.as_str()).collect();
    eprintln!("scenarios: {}", names.join(", "));
}

fn run(path: &std::path::Path, out: Option<&std::path::Path>, every: usize) -> ExitCode {
    let (spec, design) = match designed(path, false) {
        Ok(x) => x,
        Err(code) => {
            eprintln!("hac run: no design, so nothing was flown");
            return code;
        }
    };
    let dir = hac::sim::out_dir(path, out);
    match hac::run::run(path, &spec, &design, &dir, every) {
        Ok(o) => {
            let good = o.scenarios.iter().filter(|(_, ok)| *ok).count();
            println!(
                "{}: design certified; {good}/{} scenarios as expected; report {}",
                path.display(),
                o.scenarios.len(),
                o.dir.join("report.html").display()
            );
            if o.reasons.is_empty() {
                ExitCode::SUCCESS
            } else {
                for r in &o.reasons {
                    eprintln!("hac run: {r}");
                }
                ExitCode::FAILURE
            }
        }
        Err(e) => {
            eprintln!("error: cannot write to {}: {e}", dir.display());
            ExitCode::FAILURE
        }
    }
}

fn campaign(
    path: &std::path::Path,
    name: &str,
    shard: Option<hac::campaign::Shard>,
    out: Option<&std::path::Path>,
    threads: Option<usize>,
) -> ExitCode {
    let (spec, design) = match designed(path, false) {
        Ok(x) => x,
        Err(code) => {
            eprintln!("hac campaign: no design, so nothing was flown");
            return code;
        }
    };
    let c = match hac::campaign::find(&spec, name) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {}: {e}", path.display());
            return ExitCode::FAILURE;
        }
    };
    let src = std::fs::read_to_string(path).unwrap_or_default();
    let dir = out.map(std::path::Path::to_path_buf).unwrap_or_else(|| {
        let base = std::path::Path::new("out").join(&c.name);
        match shard {
            Some(s) => base.join(format!("shard-{}-of-{}", s.k, s.of)),
            None => base,
        }
    });
    let opts = hac::campaign::Options {
        out: dir,
        shard,
        threads,
    };
    match hac::campaign::run(path, &src, &spec, &design, c, &opts) {
        Ok(o) => {
            print_campaign(path, &o);
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: campaign `{name}`: {e}");
            ExitCode::FAILURE
        }
    }
}

fn print_campaign(path: &std::path::Path, o: &hac::campaign::Outcome) {
    let resumed = if o.resumed > 0 {
        format!(" ({} resumed from an interrupted run)", o.resumed)
    } else {
        String::new()
    };
    match o.failures {
        Some((failures, samples)) => println!(
            "{}: {failures} of {samples} samples failed; {} flown here{resumed}; {}",
            path.display(),
            o.flown,
            o.dir.join("summary.json").display()
        ),
        None => println!(
            "{}: shard of {} flights{resumed}; {}",
            path.display(),
            o.flown,
            o.dir.display()
        ),
    }
}

fn campaign_merge(dirs: &[std::path::PathBuf], out: Option<&std::path::Path>) -> ExitCode {
    match hac::campaign::merge(dirs, out) {
        Ok(o) => {
            if let Some((failures, samples)) = o.failures {
                println!(
                    "merged {} shards: {failures} of {samples} samples failed; {}",
                    dirs.len(),
                    o.dir.join("summary.json").display()
                );
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn gen(
    path: &std::path::Path,
    target: Target,
    out: Option<&std::path::Path>,
    prefix: Option<&str>,
    simulation: bool,
) -> ExitCode {
    use hac_codegen::emit;
    let fail = |e: &dyn std::fmt::Display| {
        // The error already reads `file:line:col: error: ...` where it has a place.
        eprintln!("{e}");
        ExitCode::FAILURE
    };
    if target != Target::Rust && simulation {
        return fail(&"error: `--simulation` is Rust only (f64; a generated simulation uses std)");
    }
    if matches!(target, Target::Rust | Target::RustF32) && prefix.is_some() {
        return fail(&"error: `--prefix` names C identifiers; it needs `--target c` or `fmu`");
    }
    let stem = path
        .file_stem()
        .map_or_else(|| "spec".into(), |s| s.to_string_lossy().into_owned());
    let files: Vec<(String, String)> = match target {
        Target::Rust | Target::RustF32 => {
            let code = if simulation {
                emit::simulation_formatted(path)
            } else if target == Target::RustF32 {
                emit::formatted_f32(path)
            } else {
                emit::formatted(path)
            };
            let code = match code {
                Ok(c) => c,
                Err(e) => return fail(&e),
            };
            let Some(_) = out else {
                print!("{code}");
                if target == Target::RustF32 && !simulation {
                    single_precision_notes(path);
                }
                return ExitCode::SUCCESS;
            };
            let name = if simulation {
                format!("{stem}_sim.rs")
            } else if target == Target::RustF32 {
                format!("{stem}_f32.rs")
            } else {
                format!("{stem}.rs")
            };
            vec![(name, code)]
        }
        Target::C | Target::CF32 => {
            let real = if target == Target::C {
                emit::Real::F64
            } else {
                emit::Real::F32
            };
            match emit::c_files_in(path, prefix, real) {
                Ok(f) => {
                    let (h, c) = f.file_names();
                    vec![(h, f.header), (c, f.source)]
                }
                Err(e) => return fail(&e),
            }
        }
        Target::Fmu => {
            let dir = out.map_or_else(
                || std::path::Path::new("out").join(&stem).join("fmu"),
                std::path::Path::to_path_buf,
            );
            return match hac::fmu::build(path, prefix, &dir) {
                Ok(files) => {
                    for f in files {
                        println!("wrote {}", f.display());
                    }
                    ExitCode::SUCCESS
                }
                Err(e) => fail(&e),
            };
        }
    };
    let dir = out.map_or_else(
        || {
            let sub = if target == Target::CF32 { "c-f32" } else { "c" };
            std::path::Path::new("out").join(&stem).join(sub)
        },
        std::path::Path::to_path_buf,
    );
    if let Err(e) = std::fs::create_dir_all(&dir) {
        return fail(&format!("error: cannot create `{}`: {e}", dir.display()));
    }
    for (name, text) in files {
        let p = dir.join(name);
        if let Err(e) = std::fs::write(&p, text) {
            return fail(&format!("error: cannot write `{}`: {e}", p.display()));
        }
        println!("wrote {}", p.display());
    }
    if matches!(target, Target::RustF32 | Target::CF32) && !simulation {
        single_precision_notes(path);
    }
    ExitCode::SUCCESS
}

/// The `f32` law flown on the spec's own scenarios (`hac::single`), as notes on stderr: the
/// header states the design-model check each subsystem passed; this says how the `f32`
/// controllers fly what the spec flies, and warns where they miss issue 18's 1e-3 of `u`'s
/// range or change a verdict. A co-simulated vehicle's scenarios (JSBSim) are not flown here.
fn single_precision_notes(path: &std::path::Path) {
    use hac_dsl::spec::Model;
    let loaded = hac_dsl::load(path)
        .map_err(|e| e.to_string())
        .and_then(|spec| {
            let design = hac_synth::synthesize(&spec).map_err(|e| {
                e.iter()
                    .map(ToString::to_string)
                    .collect::<Vec<_>>()
                    .join("; ")
            })?;
            let laws = hac::single::laws(&spec, &design)?;
            Ok((spec, design, laws))
        });
    let (spec, design, laws) = match loaded {
        Ok(l) => l,
        Err(e) => return eprintln!("note: single precision on the scenarios not flown: {e}"),
    };
    let kind = spec.vehicle.as_ref().map(|v| v.name.as_str());
    let in_process = hac_codegen::emit::vehicles::SIMULATED
        .iter()
        .any(|k| Some(k.kind()) == kind);
    let mut compared = Vec::new();
    for sc in &spec.scenarios {
        if sc.model == Model::Nonlinear && !in_process {
            eprintln!(
                "note: single precision: scenario `{}` not flown (vehicle {} is co-simulated)",
                sc.name,
                kind.unwrap_or("?")
            );
            continue;
        }
        match hac::single::compare(&spec, &design, &laws, sc) {
            Ok(c) => {
                let verdict = if c.same_verdict {
                    String::new()
                } else {
                    format!(
                        "; the verdict differs: f64 {} / f32 {}",
                        c.f64_verdict, c.f32_verdict
                    )
                };
                eprintln!(
                    "note: single precision, scenario `{}`: u within {:.2e} of its range of the \
                     f64 flight's (worst {}){verdict}",
                    c.scenario,
                    c.worst,
                    if c.column.is_empty() { "-" } else { &c.column }
                );
                compared.push(c);
            }
            Err(e) => eprintln!(
                "note: single precision, scenario `{}` not compared: {e}",
                sc.name
            ),
        }
    }
    if let Some(w) = hac::single::warning(&compared) {
        eprintln!("warning: {w}");
    }
}

fn design(path: &std::path::Path, out: Option<&std::path::Path>, check: bool) -> ExitCode {
    use hac_synth::offline;
    let shown = path.display().to_string();
    let target = out.map_or_else(|| offline::design_path(path), std::path::Path::to_path_buf);
    let target_shown = target.display().to_string();
    if check {
        let file = match offline::load(&target) {
            Ok(Some(f)) => f,
            Ok(None) => {
                eprintln!(
                    "error: no design file `{target_shown}`: make it with `hac design {shown}`"
                );
                return ExitCode::FAILURE;
            }
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::FAILURE;
            }
        };
        let mut stale = None;
        let replayed = designed_by(path, false, |spec, src| {
            match offline::replay(&file, &target_shown, src, spec) {
                Ok(r) => r,
                Err(e) => {
                    stale = Some(e);
                    Ok(hac_synth::Design { subsystems: vec![] })
                }
            }
        });
        return match (replayed, stale) {
            (Err(code), _) => code,
            (Ok(_), Some(e)) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
            (Ok((_, d)), None) => {
                println!(
                    "{target_shown}: current; {} subsystem{} replayed and certified without solving",
                    d.subsystems.len(),
                    if d.subsystems.len() == 1 { "" } else { "s" }
                );
                ExitCode::SUCCESS
            }
        };
    }
    let (_, (design, file)) =
        match designed_by(path, false, |spec, src| offline::record(&shown, src, spec)) {
            Ok(x) => x,
            Err(code) => return code,
        };
    if let Err(e) = hac::atomic::write(&target, offline::to_json(&file)) {
        eprintln!("error: {e}");
        return ExitCode::FAILURE;
    }
    println!(
        "wrote {target_shown}: {} subsystem{} certified, {} SDP{} recorded",
        design.subsystems.len(),
        if design.subsystems.len() == 1 {
            ""
        } else {
            "s"
        },
        file.solves.len(),
        if file.solves.len() == 1 { "" } else { "s" }
    );
    ExitCode::SUCCESS
}

fn analyze(path: &std::path::Path) -> ExitCode {
    let spec = match load(path) {
        Ok(s) => s,
        Err(e) => {
            report(&e);
            return ExitCode::FAILURE;
        }
    };
    match hac::vehicle::report(&spec, hac::vehicle::sample(&spec)) {
        Ok(text) => {
            print!("{text}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {}: {e}", path.display());
            ExitCode::FAILURE
        }
    }
}

fn import_jsbsim(req: &hac::import::Request, out: &std::path::Path) -> ExitCode {
    let imported = match hac::import::jsbsim(req) {
        Ok(i) => i,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    if let Err(e) = hac::atomic::write(out, imported.spec.as_bytes()) {
        eprintln!("error: {e}");
        return ExitCode::FAILURE;
    }
    println!("wrote {}", out.display());
    let (text, ok) = hac::import::assess(&imported, out);
    print!("{text}");
    if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
