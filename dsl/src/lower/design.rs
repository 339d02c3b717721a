//! A subsystem's `design` block: the sample `rate`, the `uncertainty` bounds (Assumption 1E), the
//! `inner` knobs (LQR weights of (2.7), `X` of (2.40), `Gamma` of (2.57), `remark6`, the robust
//! law's `projection`, `projection_tolerance` and `saturation`) and the `outer` knobs (the
//! forward-loop LQR of (3.16) or its gain `Kbar` (3.17), `X_D`, `P_Lambda`, `Q_g`).

use std::collections::HashMap;

use nalgebra::DMatrix;

use crate::ast::{self, Expr, ExprKind, Setting, Value};
use crate::diag::suggest;
use crate::eval::shape;
use crate::spec::*;
use crate::units::Dim;

use super::{e, list, tight, Lowerer};

impl<'s> Lowerer<'s> {
    pub(super) fn design(
        &mut self,
        d: &ast::DesignBlock,
        sub: &Subsystem,
        here: &str,
    ) -> Option<(Design, Vec<String>)> {
        let dims = sub.dims();
        let (n, m, p) = (dims.n, dims.m, dims.p);
        let mut given = Vec::new();
        let top = self.keyed(&d.settings, &["rate"], &format!("the design of {here}"));
        let mut rate = None;
        for g in &top {
            if let Some(x) = self.expr_of(g.setting) {
                rate = self.positive(x, "`rate`", Some(Dim::FREQUENCY));
            }
        }
        let rate = match (rate, top.is_empty()) {
            (Some(r), _) => Some(r),
            (None, true) => {
                self.push(
                    e(
                        "hac::missing",
                        d.span,
                        format!("the design of {here} has no sample `rate`"),
                    )
                    .label("design block")
                    .help("add `rate = 1 kHz`"),
                );
                None
            }
            (None, false) => None,
        };
        let mut blocks: HashMap<&str, &ast::Block> = HashMap::new();
        let known = if sub.plant.outer.is_some() {
            vec!["uncertainty", "inner", "outer"]
        } else {
            vec!["uncertainty", "inner"]
        };
        for b in &d.blocks {
            let k = b.name.name.as_str();
            if k == "outer" && sub.plant.outer.is_none() {
                self.push(
                    e(
                        "hac::partition",
                        b.name.span,
                        format!("`outer` design knobs are given but {here} has no outer loop"),
                    )
                    .label("no outer states"),
                );
                continue;
            }
            if !known.contains(&k) {
                let mut err = e(
                    "hac::unknown-key",
                    b.name.span,
                    format!("unknown design block `{k}`"),
                )
                .label("not a design block");
                err = err.help(
                    suggest(k, known.iter().copied())
                        .unwrap_or_else(|| format!("design blocks are: {}", list(&known))),
                );
                self.push(err);
                continue;
            }
            if blocks.insert(k, b).is_some() {
                self.push(
                    e(
                        "hac::duplicate",
                        b.name.span,
                        format!("design block `{k}` appears twice"),
                    )
                    .label("second block"),
                );
            }
        }
        let need = |l: &mut Self, k: &str, help: &str| {
            l.push(
                e(
                    "hac::missing",
                    d.span,
                    format!("the design of {here} has no `{k}` block"),
                )
                .label("design block")
                .help(help.to_string()),
            );
        };
        // Uncertainty bounds (Assumption 1E).
        let (mut sign_lambda, mut psi_max) = (None, None);
        let mut lambda_range = None;
        let mut lambda_min_given = false;
        match blocks.get("uncertainty") {
            Some(b) => {
                let gs = self.keyed(
                    &b.settings,
                    &["sign_Lambda", "Psi_max", "Lambda_min", "Lambda_max"],
                    "the `uncertainty` block",
                );
                let (mut lambda_min, mut lambda_max) = (None, None);
                for g in &gs {
                    let Some(x) = self.expr_of(g.setting) else {
                        continue;
                    };
                    match g.key {
                        "sign_Lambda" => {
                            if let Some(v) = self.eval(x) {
                                if v.m.len() != m || (v.m.nrows() != 1 && v.m.ncols() != 1) {
                                    self.push(e("hac::shape", x.span, format!("`sign_Lambda` needs {m} entries (one per input), found {}", shape(&v.m))).label(format!("this is {}", shape(&v.m))));
                                } else if let Some(bad) =
                                    v.m.iter().find(|s| **s != 1.0 && **s != -1.0)
                                {
                                    self.push(e("hac::range", x.span, format!("`sign_Lambda` entries must be 1 or -1, found {bad}")).label("not a sign"));
                                } else {
                                    sign_lambda = Some(v.m.iter().copied().collect::<Vec<_>>());
                                }
                            }
                        }
                        "Psi_max" => psi_max = self.positive(x, "`Psi_max`", Some(Dim::NONE)),
                        "Lambda_min" => {
                            lambda_min = self.positive(x, "`Lambda_min`", Some(Dim::NONE))
                        }
                        _ => lambda_max = self.positive(x, "`Lambda_max`", Some(Dim::NONE)),
                    }
                }
                let setting = |k: &str| gs.iter().find(|g| g.key == k).map(|g| g.setting);
                let (min_set, max_set) = (setting("Lambda_min"), setting("Lambda_max"));
                for st in [min_set, max_set].into_iter().flatten() {
                    given.push(format!("uncertainty.{}", st.key.name));
                }
                lambda_min_given = min_set.is_some();
                match (min_set, max_set) {
                    (None, Some(mx)) => self.push(
                        e(
                            "hac::missing",
                            mx.key.span,
                            "`Lambda_max` is given without `Lambda_min`",
                        )
                        .label("no Lambda_min")
                        .help(
                            "`Lambda_min` and `Lambda_max` bound |Lambda_ii| (`Lambda_max` \
                             defaults to 1): add `Lambda_min = ...`",
                        ),
                    ),
                    (Some(mn), _) => {
                        let hi = match max_set {
                            Some(_) => lambda_max,
                            None => Some(1.0),
                        };
                        if let (Some(lo), Some(hi)) = (lambda_min, hi) {
                            if lo > hi {
                                let sp = max_set.map_or(tight(mn), |mx| tight(mn).join(tight(mx)));
                                self.push(
                                    e(
                                        "hac::range",
                                        sp,
                                        format!(
                                            "`Lambda_min` ({}) must not exceed `Lambda_max` ({}{})",
                                            crate::diag::num(lo),
                                            crate::diag::num(hi),
                                            if max_set.is_none() {
                                                ", the default"
                                            } else {
                                                ""
                                            }
                                        ),
                                    )
                                    .label("empty range"),
                                );
                            } else {
                                lambda_range = Some((lo, hi));
                            }
                        }
                    }
                    (None, None) => {}
                }
                for (k, v) in [
                    ("sign_Lambda", sign_lambda.is_some()),
                    ("Psi_max", psi_max.is_some()),
                ] {
                    if !v && !gs.iter().any(|g| g.key == k) {
                        self.push(
                            e(
                                "hac::missing",
                                b.span,
                                format!("the `uncertainty` block of {here} has no `{k}`"),
                            )
                            .label("uncertainty bounds")
                            .help("both `sign_Lambda` and `Psi_max` are required (Assumption 1E)"),
                        );
                    }
                }
            }
            None => need(
                self,
                "uncertainty",
                "add `uncertainty { sign_Lambda = [1]  Psi_max = 10 }` (Assumption 1E)",
            ),
        }
        // Inner loop.
        let aug = format!(
            "the integral-augmented state of {n}: inner states and {} integrator(s)",
            dims.n_e
        );
        let mut inner = None;
        match blocks.get("inner") {
            Some(b) => {
                let gs = self.keyed(
                    &b.settings,
                    &[
                        "Q",
                        "R",
                        "X",
                        "X11",
                        "X12",
                        "X22",
                        "objective",
                        "remark6",
                        "Gamma",
                        "projection",
                        "projection_tolerance",
                        "saturation",
                    ],
                    "the `inner` design block",
                );
                let mut projection = Some(ProjectionChoice::Off);
                let mut projection_tolerance = Some(0.1);
                let mut saturation = Some(Saturation::Ignore);
                let (mut q, mut r, mut gamma, mut objective) =
                    (None, None, None, Some(Objective::MinNorm));
                let mut remark6 = Some(Remark6::Report);
                let (mut x, mut x11, mut x12, mut x22): (
                    Option<XChoice>,
                    Option<Mat>,
                    Option<Mat>,
                    Option<Choice<Mat>>,
                ) = (None, None, None, None);
                let (pm, np) = (p.saturating_sub(m), n.saturating_sub(p));
                for g in &gs {
                    given.push(format!(
                        "inner.{}{}",
                        g.key,
                        if matches!(g.setting.value, Value::Auto(_)) {
                            " (auto)"
                        } else {
                            ""
                        }
                    ));
                    match g.key {
                        "objective" => {
                            objective = self
                                .word(g.setting, Objective::WORDS)
                                .map(Objective::from_word)
                        }
                        "remark6" => remark6 = self.remark6(g.setting),
                        "projection" => {
                            projection = self.projection(g.setting, m);
                            if projection == Some(ProjectionChoice::Auto) && !lambda_min_given {
                                self.push(
                                    e(
                                        "hac::missing",
                                        g.setting.value.span(),
                                        "`projection = auto` bounds ||Theta*|| with Psi_max and \
                                         Lambda_min: add `Lambda_min = ...` to `uncertainty`",
                                    )
                                    .label("needs Lambda_min")
                                    .help(
                                        "or give the bounds: `projection = 10` (all inputs) or \
                                         one per input",
                                    ),
                                );
                                projection = None;
                            }
                        }
                        "projection_tolerance" => {
                            projection_tolerance = self.expr_of(g.setting).and_then(|ex| {
                                let v =
                                    self.positive(ex, "`projection_tolerance`", Some(Dim::NONE))?;
                                if v <= 10.0 {
                                    return Some(v);
                                }
                                self.push(
                                    e(
                                        "hac::range",
                                        ex.span,
                                        format!(
                                            "`projection_tolerance` must be at most 10, found {}",
                                            crate::diag::num(v)
                                        ),
                                    )
                                    .label("too large")
                                    .help(
                                        "Theta may leave its bound by the factor sqrt(1 + epsilon)",
                                    ),
                                );
                                None
                            })
                        }
                        "saturation" => {
                            saturation = self
                                .word(g.setting, Saturation::WORDS)
                                .and_then(Saturation::from_word)
                        }
                        "X" | "X22" if matches!(g.setting.value, Value::Auto(_)) => {
                            if g.key == "X" {
                                x = Some(XChoice::Auto)
                            } else {
                                x22 = Some(Choice::Auto)
                            }
                        }
                        _ => {
                            let Some(ex) = self.expr_of(g.setting) else {
                                continue;
                            };
                            match g.key {
                                "Q" => {
                                    let v = self.sized(ex, "Q", n, n, &aug, true);
                                    q = self.definite(v, ex, "Q", true)
                                }
                                "R" => {
                                    let v = self.sized(
                                        ex,
                                        "R",
                                        m,
                                        m,
                                        "one row and column per input",
                                        true,
                                    );
                                    r = self.definite(v, ex, "R", false)
                                }
                                "Gamma" => {
                                    let v = self.sized(ex, "Gamma", n, n, &aug, true);
                                    gamma = self.definite(v, ex, "Gamma", false)
                                }
                                "X" => {
                                    x = self
                                        .sized(
                                            ex,
                                            "X",
                                            n - m,
                                            n - m,
                                            "(2.40): (n-m) square, X11 of p-m and X22 of n-p",
                                            true,
                                        )
                                        .map(XChoice::Full)
                                }
                                "X11" => {
                                    x11 = self.sized(ex, "X11", pm, pm, "(2.40): p-m square", true)
                                }
                                "X12" => {
                                    x12 = self.sized(ex, "X12", pm, np, "(2.40): p-m by n-p", false)
                                }
                                _ => {
                                    x22 = self
                                        .sized(ex, "X22", np, np, "(2.40): n-p square", true)
                                        .map(Choice::Given)
                                }
                            }
                        }
                    }
                }
                let has_blocks = gs.iter().any(|g| matches!(g.key, "X11" | "X12" | "X22"));
                let has_x = gs.iter().any(|g| g.key == "X");
                if has_x && has_blocks {
                    let sp = gs
                        .iter()
                        .find(|g| matches!(g.key, "X11" | "X12" | "X22"))
                        .map_or(b.span, |g| g.setting.span);
                    self.push(
                        e(
                            "hac::duplicate",
                            sp,
                            "give `X` whole or by its blocks, not both",
                        )
                        .label("X block"),
                    );
                }
                let x = if has_blocks {
                    match (x11, x12, x22) {
                        (Some(a), Some(b2), Some(c)) => Some(XChoice::Blocks {
                            x11: a,
                            x12: b2,
                            x22: c,
                        }),
                        _ => {
                            if !self.errors.iter().any(|er| {
                                er.span.start >= b.span.start && er.span.end <= b.span.end
                            }) {
                                self.push(e("hac::missing", b.span, "`X` by blocks needs `X11`, `X12` and `X22` (which may be `auto`)").label("incomplete X"));
                            }
                            None
                        }
                    }
                } else {
                    Some(x.unwrap_or(XChoice::Auto))
                };
                for (k, present) in [
                    ("Q", q.is_some()),
                    ("R", r.is_some()),
                    ("Gamma", gamma.is_some()),
                ] {
                    if !present && !gs.iter().any(|g| g.key == k) {
                        let help = match k {
                            "Gamma" => "add `Gamma = ...`: the adaptation gain of (2.57), a scalar or n x n".to_string(),
                            _ => format!("add `{k} = ...`: the LQR weight of (2.7)"),
                        };
                        self.push(
                            e(
                                "hac::missing",
                                b.span,
                                format!("the `inner` design block of {here} has no `{k}`"),
                            )
                            .label("inner design")
                            .help(help),
                        );
                    }
                }
                if let (
                    Some(q),
                    Some(r),
                    Some(x),
                    Some(gamma),
                    Some(objective),
                    Some(remark6),
                    Some(projection),
                    Some(projection_tolerance),
                    Some(saturation),
                ) = (
                    q,
                    r,
                    x,
                    gamma,
                    objective,
                    remark6,
                    projection,
                    projection_tolerance,
                    saturation,
                ) {
                    inner = Some(InnerDesign {
                        q,
                        r,
                        x,
                        objective,
                        remark6,
                        gamma,
                        projection,
                        projection_tolerance,
                        saturation,
                    });
                }
            }
            None => need(
                self,
                "inner",
                "add `inner { Q = ...  R = ...  Gamma = ... }`",
            ),
        }
        // Outer loop.
        let mut outer = None;
        if let (Some(_), Some(n_g), Some(n_eg)) = (&sub.plant.outer, dims.n_g, dims.n_eg) {
            let nbar = n + n_g + n_eg;
            match blocks.get("outer") {
                Some(b) => {
                    let gs = self.keyed(&b.settings, &["Q", "R", "Kbar", "X_D", "P_Lambda", "Q_g", "objective"], "the `outer` design block");
                    let mut k_bar: Option<Mat> = None;
                    let (mut q, mut r, mut objective) = (None, None, Some(Objective::MinNorm));
                    let (mut x_d, mut p_l, mut q_g) = (Some(Choice::Auto), Some(Choice::Auto), Some(Choice::Auto));
                    let fwd = format!("the reference-model state of (3.13): {n} inner, {n_g} outer, {n_eg} forward-loop integrator(s)");
                    for g in &gs {
                        given.push(format!("outer.{}{}", g.key, if matches!(g.setting.value, Value::Auto(_)) { " (auto)" } else { "" }));
                        if g.key == "objective" {
                            objective = self.word(g.setting, Objective::WORDS).map(Objective::from_word);
                            continue;
                        }
                        if matches!(g.setting.value, Value::Auto(_)) && matches!(g.key, "X_D" | "P_Lambda" | "Q_g") {
                            continue;
                        }
                        let Some(ex) = self.expr_of(g.setting) else { continue };
                        let outer_sq = format!("{n_g} outer states");
                        match g.key {
                            "Q" => {
                                let v = self.sized(ex, "Q", nbar, nbar, &fwd, true);
                                q = self.definite(v, ex, "Q", true)
                            }
                            "Kbar" => k_bar = self.sized(ex, "Kbar", nbar, dims.n_e, "(3.17): the reference-model state by the inner regulated outputs", false),
                            "R" => {
                                let v = self.sized(ex, "R", dims.n_e, dims.n_e, "one row and column per inner regulated output", true);
                                r = self.definite(v, ex, "R", false)
                            }
                            "X_D" => x_d = self.sized(ex, "X_D", n_g, n_g, &outer_sq, true).map(Choice::Given),
                            "P_Lambda" => p_l = self.sized(ex, "P_Lambda", n_g, n_g, &outer_sq, true).map(Choice::Given),
                            _ => q_g = self.sized(ex, "Q_g", n_g, n_g, &outer_sq, true).map(Choice::Given),
                        }
                    }
                    let has_kbar = gs.iter().any(|g| g.key == "Kbar");
                    if has_kbar {
                        if let Some(g) = gs.iter().find(|g| g.key == "Q" || g.key == "R") {
                            self.push(
                                e("hac::conflict", g.setting.key.span, "`Kbar` gives the forward loop: its LQR weights `Q` and `R` would be ignored")
                                    .label("not used with Kbar")
                                    .help("give either `Kbar` or `Q` and `R`"),
                            );
                        }
                        q = q.or_else(|| Some(DMatrix::zeros(nbar, nbar)));
                        r = r.or_else(|| Some(DMatrix::identity(dims.n_e, dims.n_e)));
                    }
                    for (k, present) in [("Q", q.is_some()), ("R", r.is_some())] {
                        if !present && !gs.iter().any(|g| g.key == k) {
                            self.push(e("hac::missing", b.span, format!("the `outer` design block of {here} has no `{k}`")).label("outer design").help(format!("add `{k} = ...`: the forward-loop LQR weight of (3.16), or give the forward-loop gain `Kbar` (3.17)")));
                        }
                    }
                    let kbar_ok = !has_kbar || k_bar.is_some();
                    if let (Some(q), Some(r), Some(x_d), Some(p_lambda), Some(q_g), Some(objective), true) = (q, r, x_d, p_l, q_g, objective, kbar_ok) {
                        outer = Some(OuterDesign { q, r, forward_gain: k_bar, x_d, p_lambda, q_g, objective });
                    }
                }
                None => need(self, "outer", "the subsystem has outer states: add `outer { Q = ...  R = ... }` (forward-loop LQR of (3.16))"),
            }
        }
        let design = Design {
            rate_hz: rate?,
            sign_lambda: sign_lambda?,
            psi_max: psi_max?,
            lambda_range,
            inner: inner?,
            outer: if sub.plant.outer.is_some() {
                Some(outer?)
            } else {
                None
            },
        };
        Some((design, given))
    }

    /// `remark6 = off | on | RATE` (a decay rate in 1/s, >= 0).
    fn remark6(&mut self, s: &Setting) -> Option<Remark6> {
        if let Value::Expr(Expr {
            kind: ExprKind::Name(n),
            ..
        }) = &s.value
        {
            if n == "off" || n == "on" {
                return Some(if n == "on" {
                    Remark6::Enforce { decay: 0.0 }
                } else {
                    Remark6::Report
                });
            }
            // A misspelt word (`offf`) rather than a rate named by a param.
            if suggest(n, ["off", "on"]).is_some() {
                return self.word(s, &["off", "on"]).map(|_| Remark6::Report);
            }
        }
        let x = self.expr_of(s)?;
        let v = self.scalar_of(x, "`remark6` (a decay rate)", Some(Dim::FREQUENCY))?;
        if !(v.is_finite() && v >= 0.0) {
            self.push(
                e(
                    "hac::domain",
                    x.span,
                    format!("`remark6` must be `off`, `on` or a decay rate >= 0 in 1/s, found {v}"),
                )
                .label("not a decay rate"),
            );
            return None;
        }
        Some(Remark6::Enforce { decay: v })
    }

    /// `projection = off | auto | BOUND | [B1, B2, ...]` (one positive bound per input; a scalar
    /// applies to every input).
    fn projection(&mut self, s: &Setting, m: usize) -> Option<ProjectionChoice> {
        let x = match &s.value {
            Value::Auto(_) => return Some(ProjectionChoice::Auto),
            Value::Expr(x) => x,
        };
        if let ExprKind::Name(n) = &x.kind {
            if n == "off" {
                return Some(ProjectionChoice::Off);
            }
            // A word other than `off` (`none`, `of`) rather than a bound named by a param.
            if self.env.get(n).is_none() {
                let mut err = e(
                    "hac::word",
                    x.span,
                    format!(
                        "`projection` must be `off`, `auto`, a positive bound or one bound per \
                         input, found `{n}`"
                    ),
                )
                .label("not allowed here");
                if let Some(h) = suggest(n, ["off"]) {
                    err = err.help(h);
                }
                self.push(err);
                return None;
            }
        }
        let v = self.eval(x)?;
        if let Some(d) = v.dim.filter(|d| *d != Dim::NONE) {
            self.push(
                e(
                    "hac::unit",
                    x.span,
                    format!(
                        "`projection` bounds are dimensionless, found a quantity of dimension {d}"
                    ),
                )
                .label("wrong unit"),
            );
            return None;
        }
        let bounds: Vec<f64> = if v.is_scalar() {
            vec![v.m[(0, 0)]; m]
        } else if (v.m.nrows() == 1 || v.m.ncols() == 1) && v.m.len() == m {
            v.m.iter().copied().collect()
        } else {
            self.push(
                e(
                    "hac::shape",
                    x.span,
                    format!(
                        "`projection` needs one bound or {m} (one per input), found {}",
                        v.shape()
                    ),
                )
                .label(format!("this is {}", v.shape())),
            );
            return None;
        };
        if let Some(bad) = bounds.iter().find(|b| **b <= 0.0) {
            self.push(
                e(
                    "hac::range",
                    x.span,
                    format!(
                        "`projection` bounds must be positive, found {}",
                        crate::diag::num(*bad)
                    ),
                )
                .label("not > 0")
                .help("write `projection = off` for no projection"),
            );
            return None;
        }
        Some(ProjectionChoice::Given(bounds))
    }
}
