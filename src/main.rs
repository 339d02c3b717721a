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
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Check { specs, json } => check(&specs, json),
        Command::Synth { spec, json } => synth(&spec, json),
    }
}

fn check(paths: &[std::path::PathBuf], json: bool) -> ExitCode {
    let mut ok = true;
    let mut out = Vec::new();
    for p in paths {
        let shown = p.display().to_string();
        match hac_dsl::load(p) {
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

fn synth(path: &std::path::Path, json: bool) -> ExitCode {
    let shown = path.display().to_string();
    let spec = match hac_dsl::load(path) {
        Ok(s) => s,
        Err(e) => {
            report(&e);
            return ExitCode::FAILURE;
        }
    };
    match hac_codegen::synth::synthesize(&spec) {
        Ok(design) => {
            if json {
                let v = hac::synth_report::design_json(&shown, &spec, &design);
                println!("{}", serde_json::to_string_pretty(&v).unwrap_or_default());
            } else {
                print!("{}", hac::synth_report::design_text(&shown, &spec, &design));
            }
            ExitCode::SUCCESS
        }
        Err(errors) => {
            let src = std::fs::read_to_string(path).unwrap_or_default();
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
            ExitCode::FAILURE
        }
    }
}
