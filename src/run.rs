//! `hac run`: spec to verdict. Check, synthesise and certify, fly every scenario, and write the
//! design JSON, every CSV and figure, and `report.html` to one directory.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use hac_dsl::spec::Spec;
use hac_synth::Design;

use crate::report::{self, ScenarioEntry};
use crate::sim::{self, Flown, FlyError};

/// What a run produced.
#[derive(Debug)]
pub struct RunOutcome {
    /// Where everything was written.
    pub dir: PathBuf,
    /// Every certificate holds (always true here: a failing one stops before flying).
    pub certified: bool,
    /// Per scenario: name and whether it behaved as the spec expects (false when not flown).
    pub scenarios: Vec<(String, bool)>,
    /// Why the run counts as failed, one line each (empty: exit 0).
    pub reasons: Vec<String>,
}

/// Progress to a terminal bar, or plain lines for logs.
enum Progress {
    Bar(indicatif::ProgressBar),
    Lines { total: usize, done: usize },
}

impl Progress {
    fn new(total: usize) -> Self {
        if std::io::stderr().is_terminal() {
            let bar = indicatif::ProgressBar::new(total as u64);
            if let Ok(style) = indicatif::ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} {msg}",
            ) {
                bar.set_style(style);
            }
            Progress::Bar(bar)
        } else {
            Progress::Lines { total, done: 0 }
        }
    }
    fn start(&mut self, what: &str) {
        if let Progress::Bar(b) = self {
            b.set_message(what.to_string());
        }
    }
    fn done(&mut self, line: &str) {
        match self {
            Progress::Bar(b) => {
                b.println(line);
                b.inc(1);
            }
            Progress::Lines { total, done } => {
                *done += 1;
                eprintln!("[{done}/{total}] {line}");
            }
        }
    }
    fn finish(&self) {
        if let Progress::Bar(b) = self {
            b.finish_and_clear();
        }
    }
}

/// Fly every scenario of a certified design and write the outputs. `every` decimates the CSV
/// files; the metrics use every sample, the figures at most 4002 points per curve with every
/// peak ([`crate::figure`]). Each scenario is streamed ([`sim::fly_streamed`]): its CSV is
/// written, its metrics folded and its figure gathered as it flies, and no sample is kept, so
/// the memory of a run does not grow with its scenarios' duration or rate.
///
/// Every file is written whole or not at all ([`crate::atomic`]). `report.html`, which describes
/// the whole directory, is removed first and written last, so that a run that fails part-way
/// never leaves a new `design.json` next to an old report; the error then lists what this run
/// did write (any other file in the directory is from an earlier run).
pub fn run(
    spec_path: &Path,
    spec: &Spec,
    design: &Design,
    dir: &Path,
    every: usize,
) -> std::io::Result<RunOutcome> {
    let mut written = Vec::new();
    run_writing(spec_path, spec, design, dir, every, &mut written).map_err(|e| {
        let list = if written.is_empty() {
            "nothing".to_string()
        } else {
            written.join(", ")
        };
        std::io::Error::new(
            e.kind(),
            format!(
                "{e}; this run wrote {list} in {}; report.html was not written, and any other \
                 file there is from an earlier run",
                dir.display()
            ),
        )
    })
}

/// The spec's campaigns, which `hac run` does not fly: how to fly each, and a link to its page
/// where a campaign flown to its default directory (`out/NAME/`, beside `out/<spec>/`) has one.
fn campaigns_section(spec: &Spec, spec_path: &Path, dir: &Path) -> Option<String> {
    use std::fmt::Write as _;
    if spec.campaigns.is_empty() {
        return None;
    }
    let mut s = String::from(
        "<h2>Campaigns</h2><p class=\"small\">Robustness over the uncertainty set \
         (docs/campaigns.md); not flown by <code>hac run</code>.</p><table><tr><th>campaign</th>\
         <th>scenario</th><th>samples</th><th>varies</th><th>flown</th></tr>",
    );
    for c in &spec.campaigns {
        let page = dir.parent().map(|p| p.join(&c.name).join("report.html"));
        let flown = match page.filter(|p| p.exists()) {
            Some(_) => format!(
                "<a href=\"../{}/report.html\">its report</a>",
                report::esc(&c.name)
            ),
            None => format!(
                "<code>hac campaign {} {}</code>",
                report::esc(&spec_path.display().to_string()),
                report::esc(&c.name)
            ),
        };
        let vary: Vec<&str> = c.vary.iter().map(|v| v.name.as_str()).collect();
        let _ = write!(
            s,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{flown}</td></tr>",
            report::esc(&c.name),
            report::esc(&spec.scenarios[c.scenario].name),
            c.samples,
            report::esc(&vary.join(", "))
        );
    }
    s.push_str("</table>");
    Some(s)
}

fn run_writing(
    spec_path: &Path,
    spec: &Spec,
    design: &Design,
    dir: &Path,
    every: usize,
    written: &mut Vec<String>,
) -> std::io::Result<RunOutcome> {
    std::fs::create_dir_all(dir).map_err(|e| crate::atomic::name_file(dir, e))?;
    let report_path = dir.join("report.html");
    match std::fs::remove_file(&report_path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(crate::atomic::name_file(&report_path, e))
        }
        _ => {}
    }
    let shown = spec_path.display().to_string();
    let design_json = crate::synth_report::design_json(&shown, spec, design);
    crate::atomic::write(
        &dir.join("design.json"),
        serde_json::to_string_pretty(&design_json).unwrap_or_default(),
    )?;
    written.push("design.json".to_string());
    let mut progress = Progress::new(spec.scenarios.len());
    let mut flights: Vec<(usize, Result<Flown, String>)> = Vec::new();
    let mut charts = Vec::new();
    // The scenarios the report overlays on each scenario's figure, by name.
    let compares: Vec<Vec<String>> = (0..spec.scenarios.len())
        .map(|i| {
            spec.comparisons(i)
                .into_iter()
                .map(|k| spec.scenarios[k].name.clone())
                .collect()
        })
        .collect();
    let mut reasons = Vec::new();
    let streams = sim::Streams {
        every: 1,
        csv: Some((dir, every)),
        metrics: true,
        figure: true,
        quiet: false,
    };
    for (i, sc) in spec.scenarios.iter().enumerate() {
        progress.start(&sc.name);
        let res = match sim::fly_streamed(spec, design, sc, &streams) {
            // A CSV that cannot be written stops the run; a scenario that cannot be flown does
            // not.
            Err(FlyError::Csv(e)) => return Err(e),
            res => res.map_err(|e| e.to_string()),
        };
        let line = match &res {
            Ok(f) => {
                let csv = f.csv.as_ref().map(|c| c.0.display().to_string());
                written.push(format!("{}.csv", sc.name));
                let title = sc.description.as_deref().unwrap_or(&sc.name);
                let stem = dir.join(&sc.name);
                let drawn = f
                    .figure
                    .as_ref()
                    .map(|fig| crate::plot::write(fig, title, &stem).map(|()| fig));
                match drawn {
                    Some(Ok(fig)) => charts.push(Some(crate::chart::script_json(
                        &crate::chart::data(fig, &sc.name, title, &compares[i]),
                    ))),
                    Some(Err(e)) => {
                        reasons.push(format!("scenario `{}`: figure: {e}", sc.name));
                        charts.push(None);
                    }
                    None => charts.push(None),
                }
                if !f.as_expected() {
                    reasons.push(format!("scenario `{}`: {}", sc.name, f.verdict()));
                }
                format!("{}: {} ({})", sc.name, f.verdict(), csv.unwrap_or_default())
            }
            Err(e) => {
                reasons.push(format!("scenario `{}` not flown: {e}", sc.name));
                charts.push(None);
                format!("{}: not flown: {e}", sc.name)
            }
        };
        progress.done(&line);
        // The figure is drawn: only the outcome and the metrics stay for the report.
        let res = res.map(|f| Flown { figure: None, ..f });
        flights.push((i, res));
    }
    progress.finish();
    let entries: Vec<ScenarioEntry> = flights
        .iter()
        .zip(charts)
        .map(|((i, res), chart)| {
            let sc = &spec.scenarios[*i];
            // The CSV exists for every flown scenario; the figures only where drawing worked.
            let exts: &[&str] = match (res, &chart) {
                (Ok(_), Some(_)) => &["csv", "png", "svg"],
                (Ok(_), None) => &["csv"],
                (Err(_), _) => &[],
            };
            let files = exts
                .iter()
                .map(|ext| format!("{}.{ext}", sc.name))
                .collect();
            ScenarioEntry {
                flight: res.as_ref().ok(),
                name: sc.name.clone(),
                description: sc.description.clone(),
                chart,
                compare: compares[*i].clone(),
                error: res.as_ref().err().cloned(),
                files,
            }
        })
        .collect();
    // A spec whose vehicle model cannot be analysed has already failed its nonlinear scenarios,
    // which say why; the report then shows the reason here too.
    let vehicle = spec.vehicle.as_ref().map(|_| {
        crate::vehicle::report(spec, crate::vehicle::sample(spec))
            .unwrap_or_else(|e| format!("vehicle model: {e}"))
    });
    let html = report::html(
        &shown,
        spec.title.as_deref(),
        &design_json,
        &entries,
        vehicle.as_deref(),
    );
    let html = match campaigns_section(spec, spec_path, dir) {
        Some(sec) => html.replacen("</body></html>", &format!("{sec}</body></html>"), 1),
        None => html,
    };
    crate::atomic::write(&report_path, html)?;
    Ok(RunOutcome {
        dir: dir.to_path_buf(),
        certified: true,
        scenarios: flights
            .iter()
            .map(|(i, r)| {
                (
                    spec.scenarios[*i].name.clone(),
                    r.as_ref().is_ok_and(|f| f.as_expected()),
                )
            })
            .collect(),
        reasons,
    })
}
