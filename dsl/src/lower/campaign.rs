//! `campaign NAME { ... }`: which scenario is flown, how many samples, how they are drawn, what
//! varies (each target checked against that scenario: its uncertainty event, its commands) and
//! what counts as a failure. The physical parameters' names are the vehicle's to check
//! (`hac::vehicle`), as in a written event.

use crate::ast::{self, CampaignItem, Expr, ExprKind, Span};
use crate::spec::*;
use crate::units::Dim;

use super::{e, Lowerer};

/// Most samples a campaign may ask for: beyond, a typo (`1e9`) rather than a plan.
const MAX_SAMPLES: f64 = 1e7;

/// The targets a `vary` may name, for the error about an unknown one.
const TARGETS: &str = "`uncertainty.NAME` (a physical parameter of the vehicle), \
                       `uncertainty.Lambda[i]`, `uncertainty.Psi_p[i, j]`, `uncertainty.at` (the \
                       event's time), `command.OUTPUT` (a factor on that command)";

impl<'s> Lowerer<'s> {
    pub(super) fn campaign(&mut self, c: &ast::Campaign, spec: &Spec) -> Option<Campaign> {
        let here = format!("campaign `{}`", c.name.name);
        let settings: Vec<&ast::Setting> = (c.items.iter())
            .filter_map(|i| match i {
                CampaignItem::Setting(s) => Some(s),
                _ => None,
            })
            .collect();
        let gs = self.keyed(
            settings.iter().copied(),
            &[
                "scenario", "samples", "seed", "sampling", "levels", "search",
            ],
            &here,
        );
        let names: Vec<&str> = spec.scenarios.iter().map(|s| s.name.as_str()).collect();
        let (mut scenario, mut samples, mut seed, mut sampling, mut levels, mut search) =
            (None, None, 1u64, "random", None, 0usize);
        let mut samples_span = c.name.span;
        for g in &gs {
            match g.key {
                "scenario" => scenario = self.word(g.setting, &names),
                "sampling" => {
                    if let Some(w) = self.word(g.setting, &["random", "latin", "grid"]) {
                        sampling = w;
                    }
                }
                k => {
                    let Some(x) = self.expr_of(g.setting) else {
                        continue;
                    };
                    let (lo, hi) = match k {
                        "samples" | "levels" => (1.0, MAX_SAMPLES),
                        "search" => (0.0, 1e5),
                        _ => (0.0, 2f64.powi(53)),
                    };
                    let Some(v) = self.whole(x, k, lo, hi) else {
                        continue;
                    };
                    match k {
                        "samples" => {
                            samples = Some(v as usize);
                            samples_span = x.span;
                        }
                        "levels" => levels = Some((v as usize, x.span)),
                        "search" => search = v as usize,
                        _ => seed = v as u64,
                    }
                }
            }
        }
        let Some(scenario_name) = scenario else {
            if !gs.iter().any(|g| g.key == "scenario") {
                self.push(
                    e(
                        "hac::missing",
                        c.name.span,
                        format!("{here} does not say which scenario it flies"),
                    )
                    .label("no `scenario = NAME`"),
                );
            }
            return None;
        };
        let k = names.iter().position(|n| *n == scenario_name)?;
        let sc = &spec.scenarios[k];
        let mut vary = Vec::new();
        let mut fail = Vec::new();
        for it in &c.items {
            match it {
                CampaignItem::Setting(_) => {}
                CampaignItem::Vary {
                    path,
                    index,
                    path_span,
                    dist,
                    span,
                } => {
                    if let Some(v) = self.varied(path, index, *path_span, dist, *span, sc) {
                        if let Some(first) = vary.iter().find(|w: &&Varied| w.target == v.target) {
                            let (line, _) = crate::diag::line_col(self.src, first.span.start);
                            self.push(
                                e(
                                    "hac::duplicate",
                                    *path_span,
                                    format!("`{}` is varied twice in {here}", v.name),
                                )
                                .label(format!("first varied on line {line}")),
                            );
                            continue;
                        }
                        vary.push(v);
                    }
                }
                CampaignItem::Fail {
                    metric,
                    signal,
                    limit,
                    span,
                } => {
                    if let Some(f) = self.fail_rule(metric, signal, limit, *span, sc) {
                        fail.push(f);
                    }
                }
            }
        }
        let wrote_vary = c
            .items
            .iter()
            .any(|i| matches!(i, CampaignItem::Vary { .. }));
        if vary.is_empty() {
            if wrote_vary {
                // Each `vary` that failed said why.
                return None;
            }
            self.push(
                e(
                    "hac::missing",
                    c.name.span,
                    format!("{here} varies nothing"),
                )
                .label("no `vary`")
                .help(format!(
                    "write `vary TARGET = uniform(LO, HI)`; targets: {TARGETS}"
                )),
            );
            return None;
        }
        let sampling = match sampling {
            "random" => Sampling::Random,
            "latin" => Sampling::Latin,
            _ => {
                let Some((levels, lspan)) = levels else {
                    self.push(
                        e(
                            "hac::missing",
                            c.name.span,
                            format!("{here} samples a grid but does not say its `levels`"),
                        )
                        .label("no `levels = N`"),
                    );
                    return None;
                };
                if let Some(v) = vary
                    .iter()
                    .find(|v| !matches!(v.dist, Distribution::Uniform { .. }))
                {
                    self.push(
                        e(
                            "hac::conflict",
                            v.span,
                            "a grid spans ranges: every `vary` of a grid must be `uniform`",
                        )
                        .label("not uniform"),
                    );
                    return None;
                }
                let n = (levels as f64).powi(vary.len() as i32);
                if n > MAX_SAMPLES || levels < 2 {
                    self.push(
                        e(
                            "hac::range",
                            lspan,
                            format!(
                                "a grid of {levels} levels over {} parameters has {n:.0} samples; \
                                 levels must be at least 2 and the grid at most {MAX_SAMPLES:.0}",
                                vary.len()
                            ),
                        )
                        .label("levels"),
                    );
                    return None;
                }
                if let Some(s) = samples.filter(|s| *s as f64 != n) {
                    self.push(
                        e(
                            "hac::conflict",
                            samples_span,
                            format!(
                                "`samples = {s}` but a grid of {levels} levels over {} \
                                 parameters has {n:.0}",
                                vary.len()
                            ),
                        )
                        .label("remove `samples` or make it match"),
                    );
                    return None;
                }
                samples = Some(n as usize);
                Sampling::Grid { levels }
            }
        };
        if let (Some((_, lspan)), false) = (levels, matches!(sampling, Sampling::Grid { .. })) {
            self.push(
                e(
                    "hac::conflict",
                    lspan,
                    "`levels` is the grid's; this campaign does not sample a grid",
                )
                .label("write `sampling = grid` or remove it"),
            );
            return None;
        }
        let Some(samples) = samples else {
            if gs.iter().any(|g| g.key == "samples") {
                return None;
            }
            self.push(
                e(
                    "hac::missing",
                    c.name.span,
                    format!("{here} does not say how many `samples` it flies"),
                )
                .label("no `samples = N`"),
            );
            return None;
        };
        Some(Campaign {
            name: c.name.name.clone(),
            about: c.about.clone(),
            span: c.span,
            scenario: k,
            samples,
            seed,
            sampling,
            vary,
            fail,
            search,
        })
    }

    /// A whole number in `[lo, hi]`.
    fn whole(&mut self, x: &Expr, key: &str, lo: f64, hi: f64) -> Option<f64> {
        let v = self.scalar_of(x, &format!("`{key}`"), Some(Dim::NONE))?;
        if v.fract() != 0.0 || v < lo || v > hi {
            self.push(
                e(
                    "hac::range",
                    x.span,
                    format!(
                        "`{key}` must be a whole number from {lo} to {hi:.0}, found {}",
                        crate::diag::num(v)
                    ),
                )
                .label("out of range"),
            );
            return None;
        }
        Some(v)
    }

    /// `vary PATH[INDEX] = DIST`: the target checked against scenario `sc`, the distribution's
    /// values against the target.
    #[allow(clippy::too_many_arguments)]
    fn varied(
        &mut self,
        path: &[ast::Ident],
        index: &[(f64, Span)],
        path_span: Span,
        dist: &Expr,
        span: Span,
        sc: &Scenario,
    ) -> Option<Varied> {
        let unknown = |l: &mut Self, why: String| {
            l.push(
                e("hac::campaign", path_span, why)
                    .label("not a target")
                    .help(format!("targets are {TARGETS}")),
            );
        };
        let name = l_text(path, index);
        let uncertainty = || {
            let ev: Vec<&Event> = (sc.events.iter())
                .filter(|e| {
                    matches!(
                        e.action,
                        EventAction::LinearUncertainty { .. } | EventAction::PhysicalUncertainty(_)
                    )
                })
                .collect();
            ev
        };
        let (target, want): (VaryTarget, Dim) = match (path, index) {
            ([a, b], []) if a.name == "command" => {
                if !sc.commands.iter().any(|c| c.name == b.name) {
                    let cmds: Vec<&str> = sc.commands.iter().map(|c| c.name.as_str()).collect();
                    unknown(
                        self,
                        format!(
                            "scenario `{}` commands no output `{}`{}",
                            sc.name,
                            b.name,
                            if cmds.is_empty() {
                                String::new()
                            } else {
                                format!(" (it commands {})", super::list(&cmds))
                            }
                        ),
                    );
                    return None;
                }
                (VaryTarget::CommandScale(b.name.clone()), Dim::NONE)
            }
            ([a, b], idx) if a.name == "uncertainty" => {
                let ev = uncertainty();
                let Some(event) = ev.first().filter(|_| ev.len() == 1) else {
                    unknown(
                        self,
                        format!(
                            "`{name}` varies the uncertainty event of scenario `{}`, which has {}",
                            sc.name,
                            if ev.is_empty() {
                                "none (add `at T: uncertainty { ... }` to it)".to_string()
                            } else {
                                format!("{} (a campaign varies one)", ev.len())
                            }
                        ),
                    );
                    return None;
                };
                let linear = match &event.action {
                    EventAction::LinearUncertainty {
                        subsystem,
                        lambda,
                        psi_p,
                    } => Some((*subsystem, lambda.nrows(), psi_p.nrows())),
                    _ => None,
                };
                let at = |l: &mut Self, k: usize, n: usize| -> Option<usize> {
                    let (v, sp) = index[k];
                    if v.fract() != 0.0 || v < 1.0 || v > n as f64 {
                        l.push(
                            e(
                                "hac::range",
                                sp,
                                format!(
                                    "`{name}`: index {} is outside 1 to {n} (the uncertainty's \
                                     `{}` has {n} {})",
                                    crate::diag::num(v),
                                    b.name,
                                    if k == 0 { "rows" } else { "columns" }
                                ),
                            )
                            .label("indices count from 1"),
                        );
                        return None;
                    }
                    Some(v as usize - 1)
                };
                match (b.name.as_str(), idx.len(), linear) {
                    ("at", 0, _) => (VaryTarget::EventTime, Dim::TIME),
                    ("Lambda", 1, Some((_, m, _))) => {
                        (VaryTarget::Lambda(at(self, 0, m)?), Dim::NONE)
                    }
                    ("Psi_p", 2, Some((_, m, n_p))) => {
                        let i = at(self, 0, n_p)?;
                        (VaryTarget::PsiP(i, at(self, 1, m)?), Dim::NONE)
                    }
                    ("Lambda" | "Psi_p", _, Some(_)) => {
                        unknown(
                            self,
                            format!(
                                "`{name}`: Lambda takes one index (its diagonal entry), Psi_p \
                                 two"
                            ),
                        );
                        return None;
                    }
                    ("Lambda" | "Psi_p", _, None) => {
                        unknown(
                            self,
                            format!(
                                "`{name}`: the uncertainty of scenario `{}` is physical, not \
                                 `Lambda`, `Psi_p`",
                                sc.name
                            ),
                        );
                        return None;
                    }
                    (key, 0, None) => (VaryTarget::Physical(key.to_string()), Dim::NONE),
                    (_, 0, Some(_)) => {
                        unknown(
                            self,
                            format!(
                                "`{name}`: the uncertainty of scenario `{}` is (1.6), `Lambda` \
                                 and `Psi_p`, not a physical change",
                                sc.name
                            ),
                        );
                        return None;
                    }
                    _ => {
                        unknown(self, format!("`{name}` takes no index"));
                        return None;
                    }
                }
            }
            _ => {
                unknown(self, format!("unknown target `{name}`"));
                return None;
            }
        };
        let (d, dim) = self.distribution(dist)?;
        // A physical parameter's dimension is the vehicle's to check; the others' are known.
        if !matches!(target, VaryTarget::Physical(_)) {
            if let Some(found) = dim.filter(|d| *d != want) {
                self.push(
                    e(
                        "hac::unit",
                        dist.span,
                        format!(
                            "`{name}` is {}, found a quantity of dimension {found}",
                            want.describe()
                        ),
                    )
                    .label("wrong unit"),
                );
                return None;
            }
        }
        let (lo, hi) = d.range();
        let refuse = |l: &mut Self, why: String| {
            l.push(e("hac::range", dist.span, why).label("outside what the target takes"));
        };
        match target {
            VaryTarget::EventTime if lo < 0.0 || hi > sc.duration => {
                refuse(
                    self,
                    format!(
                        "`{name}` ranges over {} to {} s, outside scenario `{}` (0 to {} s)",
                        crate::diag::num(lo),
                        crate::diag::num(hi),
                        sc.name,
                        crate::diag::num(sc.duration)
                    ),
                );
                return None;
            }
            _ => {}
        }
        Some(Varied {
            name,
            target,
            dist: d,
            dim,
            span,
        })
    }

    /// `uniform(LO, HI)` (LO < HI) or `normal(MEAN, SD)` (SD > 0), and the dimension its values
    /// were written with.
    fn distribution(&mut self, x: &Expr) -> Option<(Distribution, Option<Dim>)> {
        let bad = |l: &mut Self, why: &str| {
            l.push(
                e("hac::campaign", x.span, why.to_string())
                    .label("not a distribution")
                    .help("distributions are `uniform(LO, HI)` and `normal(MEAN, SD)`"),
            );
        };
        let ExprKind::Call(f, args) = &x.kind else {
            bad(self, "a varied quantity takes a distribution");
            return None;
        };
        if !matches!(f.name.as_str(), "uniform" | "normal")
            || args.len() != 2
            || args.iter().any(|a| a.name.is_some())
        {
            bad(
                self,
                &format!(
                    "`{}` with {} argument(s) is not a distribution",
                    f.name,
                    args.len()
                ),
            );
            return None;
        }
        let mut vals = Vec::new();
        let mut dim: Option<Dim> = None;
        for a in args {
            let v = self.eval(&a.value)?;
            if !v.is_scalar() {
                bad(self, "a distribution's arguments are scalars");
                return None;
            }
            if let (Some(d0), Some(d1)) = (dim, v.dim) {
                if d0 != d1 {
                    self.push(
                        e(
                            "hac::unit",
                            a.value.span,
                            format!("this argument is of dimension {d1}, the first of {d0}"),
                        )
                        .label("units disagree"),
                    );
                    return None;
                }
            }
            dim = dim.or(v.dim);
            vals.push(v.m[(0, 0)]);
        }
        let (a, b) = (vals[0], vals[1]);
        let d = if f.name == "uniform" {
            if !a.is_finite() || !b.is_finite() || a >= b {
                bad(self, "`uniform(LO, HI)` needs LO < HI");
                return None;
            }
            Distribution::Uniform { lo: a, hi: b }
        } else {
            if !a.is_finite() || !b.is_finite() || b <= 0.0 {
                bad(self, "`normal(MEAN, SD)` needs SD > 0");
                return None;
            }
            Distribution::Normal { mean: a, sd: b }
        };
        Some((d, dim))
    }

    /// `fail METRIC OUTPUT > LIMIT`: the metric known, the output one the scenario commands
    /// (for the rms errors).
    fn fail_rule(
        &mut self,
        metric: &ast::Ident,
        signal: &ast::Ident,
        limit: &Expr,
        span: Span,
        sc: &Scenario,
    ) -> Option<FailRule> {
        let m = match metric.name.as_str() {
            "rms" => FailMetric::Rms,
            "late_rms" => FailMetric::LateRms,
            "peak" => FailMetric::Peak,
            other => {
                self.push(
                    e(
                        "hac::campaign",
                        metric.span,
                        format!("unknown failure metric `{other}`"),
                    )
                    .label("not a metric")
                    .help(super::suggest_or(
                        other,
                        &["rms", "late_rms", "peak"],
                        "metrics are",
                    )),
                );
                return None;
            }
        };
        if m != FailMetric::Peak && !sc.commands.iter().any(|c| c.name == signal.name) {
            let cmds: Vec<&str> = sc.commands.iter().map(|c| c.name.as_str()).collect();
            self.push(
                e(
                    "hac::campaign",
                    signal.span,
                    format!(
                        "scenario `{}` does not command `{}`: a tracking error needs a command",
                        sc.name, signal.name
                    ),
                )
                .label("not commanded")
                .help(super::suggest_or(&signal.name, &cmds, "it commands")),
            );
            return None;
        }
        let v = self.scalar_of(limit, "a failure limit", None)?;
        if !v.is_finite() || v <= 0.0 {
            self.push(
                e(
                    "hac::range",
                    limit.span,
                    format!(
                        "a failure limit must be positive, found {}",
                        crate::diag::num(v)
                    ),
                )
                .label("not > 0"),
            );
            return None;
        }
        Some(FailRule {
            metric: m,
            signal: signal.name.clone(),
            limit: v,
            span,
        })
    }
}

/// A path as written: `uncertainty.Lambda[2]`.
fn l_text(path: &[ast::Ident], index: &[(f64, Span)]) -> String {
    let mut s = path
        .iter()
        .map(|p| p.name.as_str())
        .collect::<Vec<_>>()
        .join(".");
    if !index.is_empty() {
        let ix: Vec<String> = index.iter().map(|(v, _)| crate::diag::num(*v)).collect();
        s.push_str(&format!("[{}]", ix.join(", ")));
    }
    s
}
