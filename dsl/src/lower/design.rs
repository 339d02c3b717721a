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

use super::{e, suggest_or, tight, Given, Lowerer};

/// The uncertainty bounds of Assumption 1E as read from an `uncertainty` block, each `None`
/// where it failed or is missing (already reported).
#[derive(Default)]
struct Bounds {
    sign_lambda: Option<Vec<f64>>,
    psi_max: Option<f64>,
    lambda_range: Option<(f64, f64)>,
    /// `Lambda_min` is written (even if it failed): `projection = auto` needs it.
    lambda_min_given: bool,
}

/// The `inner` knobs as read so far, each `None` where it failed (already reported); a knob the
/// block does not set keeps the default it starts with.
struct InnerKnobs {
    q: Option<Mat>,
    r: Option<Mat>,
    gamma: Option<Mat>,
    objective: Option<Objective>,
    remark6: Option<Remark6>,
    projection: Option<ProjectionChoice>,
    projection_tolerance: Option<f64>,
    saturation: Option<Saturation>,
    anti_windup: Option<AntiWindupChoice>,
    x: Option<XChoice>,
    x11: Option<Mat>,
    x12: Option<Mat>,
    x22: Option<Choice<Mat>>,
}

impl<'s> Lowerer<'s> {
    /// The one `design` block a subsystem must have, lowered into `sub`. Separate from
    /// [`Self::design`] because a second block and a missing one are errors of the subsystem,
    /// not of its knobs; `None` when the design failed (the subsystem fails with it).
    pub(super) fn design_of(
        &mut self,
        s: &ast::Subsystem,
        sub: &mut Subsystem,
        here: &str,
    ) -> Option<()> {
        use ast::SubItem as I;
        let designs: Vec<&ast::DesignBlock> = s
            .items
            .iter()
            .filter_map(|i| if let I::Design(d) = i { Some(d) } else { None })
            .collect();
        for extra in designs.iter().skip(1) {
            self.push(
                e(
                    "hac::duplicate",
                    extra.span,
                    format!("{here} has two `design` blocks"),
                )
                .label("second design block"),
            );
        }
        match designs.first() {
            Some(d) => {
                let design = self.design(d, sub, here)?;
                sub.design = design.0;
                sub.given.extend(design.1);
            }
            None => {
                self.push(
                    e("hac::missing", s.name.span, format!("{here} has no `design` block"))
                        .label("no design knobs")
                        .help("add `design { rate = 1 kHz  uncertainty { ... }  inner { Q = ...  R = ... } }`"),
                );
                return None;
            }
        }
        Some(())
    }

    /// The steps of a `design` block, in the order their errors were always found: the rate,
    /// the blocks, then each block's knobs. Every block is read even when an earlier one failed,
    /// so that one run reports every wrong knob.
    fn design(
        &mut self,
        d: &ast::DesignBlock,
        sub: &Subsystem,
        here: &str,
    ) -> Option<(Design, Vec<String>)> {
        let dims = sub.dims();
        let n = dims.n;
        let mut given = Vec::new();
        let rate = self.design_rate(d, here);
        let blocks = self.design_blocks(d, sub, here);
        // Uncertainty bounds (Assumption 1E).
        let bounds = match blocks.get("uncertainty") {
            Some(b) => self.uncertainty(b, dims.m, here, &mut given),
            None => {
                self.missing_block(
                    d,
                    here,
                    "uncertainty",
                    "add `uncertainty { sign_Lambda = [1]  Psi_max = 10 }` (Assumption 1E)",
                );
                Bounds::default()
            }
        };
        // Inner loop.
        let inner = match blocks.get("inner") {
            Some(b) => self.inner_design(b, dims, bounds.lambda_min_given, here, &mut given),
            None => {
                self.missing_block(
                    d,
                    here,
                    "inner",
                    "add `inner { Q = ...  R = ...  Gamma = ... }`",
                );
                None
            }
        };
        // Outer loop.
        let mut outer = None;
        if let (Some(_), Some(n_g), Some(n_eg)) = (&sub.plant.outer, dims.n_g, dims.n_eg) {
            let nbar = n + n_g + n_eg;
            match blocks.get("outer") {
                Some(b) => outer = self.outer_design(b, dims, nbar, here, &mut given),
                None => self.missing_block(d, here, "outer", "the subsystem has outer states: add `outer { Q = ...  R = ... }` (forward-loop LQR of (3.16))"),
            }
        }
        let Bounds {
            sign_lambda,
            psi_max,
            lambda_range,
            ..
        } = bounds;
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

    /// The design's sample `rate` (positive, a frequency), required. Separate because it is the
    /// only setting of the `design` block itself; everything else is in its blocks.
    fn design_rate(&mut self, d: &ast::DesignBlock, here: &str) -> Option<f64> {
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
        rate
    }

    /// The blocks of a `design` block by name: `uncertainty`, `inner` and, with an outer loop,
    /// `outer`, each once. Separate because an unknown or repeated block is an error of the
    /// design, not of any knob.
    fn design_blocks<'a>(
        &mut self,
        d: &'a ast::DesignBlock,
        sub: &Subsystem,
        here: &str,
    ) -> HashMap<&'a str, &'a ast::Block> {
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
                err = err.help(suggest_or(k, &known, "design blocks are"));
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
        blocks
    }

    /// Reports a design block the subsystem needs (`k`) that its design does not have.
    fn missing_block(&mut self, d: &ast::DesignBlock, here: &str, k: &str, help: &str) {
        self.push(
            e(
                "hac::missing",
                d.span,
                format!("the design of {here} has no `{k}` block"),
            )
            .label("design block")
            .help(help.to_string()),
        );
    }

    /// The `uncertainty` block: `sign_Lambda` (one sign per input) and `Psi_max`, required
    /// (Assumption 1E), and the optional range `Lambda_min`..`Lambda_max` of |Lambda_ii|. The
    /// knobs it writes go to `given`. Separate because the bounds are the method's assumption
    /// about the plant, not a choice of the design.
    fn uncertainty(
        &mut self,
        b: &ast::Block,
        m: usize,
        here: &str,
        given: &mut Vec<String>,
    ) -> Bounds {
        let (mut sign_lambda, mut psi_max) = (None, None);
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
                            self.push(
                                e(
                                    "hac::shape",
                                    x.span,
                                    format!(
                                        "`sign_Lambda` needs {m} entries (one per input), found {}",
                                        shape(&v.m)
                                    ),
                                )
                                .label(format!("this is {}", shape(&v.m))),
                            );
                        } else if let Some(bad) = v.m.iter().find(|s| **s != 1.0 && **s != -1.0) {
                            self.push(
                                e(
                                    "hac::range",
                                    x.span,
                                    format!("`sign_Lambda` entries must be 1 or -1, found {bad}"),
                                )
                                .label("not a sign"),
                            );
                        } else {
                            sign_lambda = Some(v.m.iter().copied().collect::<Vec<_>>());
                        }
                    }
                }
                "Psi_max" => psi_max = self.positive(x, "`Psi_max`", Some(Dim::NONE)),
                "Lambda_min" => lambda_min = self.positive(x, "`Lambda_min`", Some(Dim::NONE)),
                _ => lambda_max = self.positive(x, "`Lambda_max`", Some(Dim::NONE)),
            }
        }
        let (lambda_range, lambda_min_given) =
            self.lambda_range(&gs, lambda_min, lambda_max, given);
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
        Bounds {
            sign_lambda,
            psi_max,
            lambda_range,
            lambda_min_given,
        }
    }

    /// `Lambda_min` and `Lambda_max` of the `uncertainty` block as a range (`Lambda_max`
    /// defaults to 1), and whether `Lambda_min` is written. Separate because the two are checked
    /// as a pair: `Lambda_max` needs `Lambda_min`, and the range must not be empty.
    fn lambda_range(
        &mut self,
        gs: &[Given],
        lambda_min: Option<f64>,
        lambda_max: Option<f64>,
        given: &mut Vec<String>,
    ) -> (Option<(f64, f64)>, bool) {
        let mut lambda_range = None;
        let setting = |k: &str| gs.iter().find(|g| g.key == k).map(|g| g.setting);
        let (min_set, max_set) = (setting("Lambda_min"), setting("Lambda_max"));
        for st in [min_set, max_set].into_iter().flatten() {
            given.push(format!("uncertainty.{}", st.key.name));
        }
        let lambda_min_given = min_set.is_some();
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
        (lambda_range, lambda_min_given)
    }

    /// The `inner` design block: the LQR weights `Q`, `R` of (2.7), the adaptation gain
    /// `Gamma` of (2.57), `X` of (2.40) whole or by blocks, `objective`, `remark6` and the robust
    /// law's knobs; the knobs it writes go to `given`. Separate from the outer loop's knobs,
    /// which have their own sizes and rules.
    fn inner_design(
        &mut self,
        b: &ast::Block,
        dims: Dims,
        lambda_min_given: bool,
        here: &str,
        given: &mut Vec<String>,
    ) -> Option<InnerDesign> {
        let n = dims.n;
        let aug = format!(
            "the integral-augmented state of {n}: inner states and {} integrator(s)",
            dims.n_e
        );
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
                "anti_windup",
            ],
            "the `inner` design block",
        );
        let mut knobs = InnerKnobs {
            q: None,
            r: None,
            gamma: None,
            objective: Some(Objective::MinNorm),
            remark6: Some(Remark6::Report),
            projection: Some(ProjectionChoice::Off),
            projection_tolerance: Some(0.1),
            saturation: Some(Saturation::Ignore),
            anti_windup: Some(AntiWindupChoice::Off),
            x: None,
            x11: None,
            x12: None,
            x22: None,
        };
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
            self.inner_knob(g, &mut knobs, dims, &aug, lambda_min_given);
        }
        let InnerKnobs {
            q,
            r,
            gamma,
            objective,
            remark6,
            projection,
            projection_tolerance,
            saturation,
            anti_windup,
            x,
            x11,
            x12,
            x22,
        } = knobs;
        let x = self.x_choice(&gs, b, x, (x11, x12, x22));
        let mut inner = None;
        for (k, present) in [
            ("Q", q.is_some()),
            ("R", r.is_some()),
            ("Gamma", gamma.is_some()),
        ] {
            if !present && !gs.iter().any(|g| g.key == k) {
                let help = match k {
                    "Gamma" => {
                        "add `Gamma = ...`: the adaptation gain of (2.57), a scalar or n x n"
                            .to_string()
                    }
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
            Some(anti_windup),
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
            anti_windup,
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
                anti_windup,
            });
        }
        inner
    }

    /// One setting of the `inner` block, into `knobs`. Separate from the loop over the block so
    /// that each knob's rule reads on its own; the matrices are in [`Self::inner_matrix`].
    fn inner_knob(
        &mut self,
        g: &Given,
        knobs: &mut InnerKnobs,
        dims: Dims,
        aug: &str,
        lambda_min_given: bool,
    ) {
        let m = dims.m;
        match g.key {
            "objective" => {
                knobs.objective = self
                    .word(g.setting, Objective::WORDS)
                    .map(Objective::from_word)
            }
            "remark6" => knobs.remark6 = self.remark6(g.setting),
            "projection" => {
                knobs.projection = self.projection(g.setting, m);
                if knobs.projection == Some(ProjectionChoice::Auto) && !lambda_min_given {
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
                    knobs.projection = None;
                }
            }
            "projection_tolerance" => {
                knobs.projection_tolerance = self.projection_tolerance(g.setting)
            }
            "saturation" => {
                knobs.saturation = self
                    .word(g.setting, Saturation::WORDS)
                    .and_then(Saturation::from_word)
            }
            "anti_windup" => knobs.anti_windup = self.anti_windup(g.setting),
            "X" | "X22" if matches!(g.setting.value, Value::Auto(_)) => {
                if g.key == "X" {
                    knobs.x = Some(XChoice::Auto)
                } else {
                    knobs.x22 = Some(Choice::Auto)
                }
            }
            _ => self.inner_matrix(g, knobs, dims, aug),
        }
    }

    /// A matrix knob of the `inner` block, into `knobs`: `Q` and `R` of (2.7), `Gamma` of (2.57)
    /// (each symmetric and definite) or `X`, `X11`, `X12`, `X22` of (2.40). Separate because
    /// each is checked against a size of the augmented system, where the words are not.
    fn inner_matrix(&mut self, g: &Given, knobs: &mut InnerKnobs, dims: Dims, aug: &str) {
        let (n, m, p) = (dims.n, dims.m, dims.p);
        let (pm, np) = (p.saturating_sub(m), n.saturating_sub(p));
        let Some(ex) = self.expr_of(g.setting) else {
            return;
        };
        match g.key {
            "Q" => {
                let v = self.sized(ex, "Q", n, n, aug, true);
                knobs.q = self.definite(v, ex, "Q", true)
            }
            "R" => {
                let v = self.sized(ex, "R", m, m, "one row and column per input", true);
                knobs.r = self.definite(v, ex, "R", false)
            }
            "Gamma" => {
                let v = self.sized(ex, "Gamma", n, n, aug, true);
                knobs.gamma = self.definite(v, ex, "Gamma", false)
            }
            "X" => {
                knobs.x = self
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
            "X11" => knobs.x11 = self.sized(ex, "X11", pm, pm, "(2.40): p-m square", true),
            "X12" => knobs.x12 = self.sized(ex, "X12", pm, np, "(2.40): p-m by n-p", false),
            _ => {
                knobs.x22 = self
                    .sized(ex, "X22", np, np, "(2.40): n-p square", true)
                    .map(Choice::Given)
            }
        }
    }

    /// `projection_tolerance = EPSILON` (positive, at most 10): Theta may leave its bound by
    /// the factor sqrt(1 + epsilon). Separate because it has its own range.
    fn projection_tolerance(&mut self, s: &Setting) -> Option<f64> {
        self.expr_of(s).and_then(|ex| {
            let v = self.positive(ex, "`projection_tolerance`", Some(Dim::NONE))?;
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
                .help("Theta may leave its bound by the factor sqrt(1 + epsilon)"),
            );
            None
        })
    }

    /// `X` of (2.40): given whole, by its blocks `X11`, `X12`, `X22` (all three), or left to
    /// synthesis (`auto`, also when not written). Separate because the choice is made from the
    /// settings present, after every setting was read.
    fn x_choice(
        &mut self,
        gs: &[Given],
        b: &ast::Block,
        x: Option<XChoice>,
        (x11, x12, x22): (Option<Mat>, Option<Mat>, Option<Choice<Mat>>),
    ) -> Option<XChoice> {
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
        if has_blocks {
            match (x11, x12, x22) {
                (Some(a), Some(b2), Some(c)) => Some(XChoice::Blocks {
                    x11: a,
                    x12: b2,
                    x22: c,
                }),
                _ => {
                    if !self
                        .errors
                        .iter()
                        .any(|er| er.span.start >= b.span.start && er.span.end <= b.span.end)
                    {
                        self.push(
                            e(
                                "hac::missing",
                                b.span,
                                "`X` by blocks needs `X11`, `X12` and `X22` (which may be `auto`)",
                            )
                            .label("incomplete X"),
                        );
                    }
                    None
                }
            }
        } else {
            Some(x.unwrap_or(XChoice::Auto))
        }
    }

    /// The `outer` design block: the forward-loop LQR weights `Q`, `R` of (3.16) or the
    /// forward-loop gain `Kbar` of (3.17) (not both), `X_D`, `P_Lambda`, `Q_g` and `objective`;
    /// the knobs it writes go to `given`. Separate because its sizes are those of the
    /// reference-model state of (3.13) (`nbar`), not of the inner loop.
    fn outer_design(
        &mut self,
        b: &ast::Block,
        dims: Dims,
        nbar: usize,
        here: &str,
        given: &mut Vec<String>,
    ) -> Option<OuterDesign> {
        // Only called with an outer loop, where both are known.
        let (n, n_g, n_eg) = (dims.n, dims.n_g?, dims.n_eg?);
        let mut outer = None;
        let gs = self.keyed(
            &b.settings,
            &["Q", "R", "Kbar", "X_D", "P_Lambda", "Q_g", "objective"],
            "the `outer` design block",
        );
        let mut k_bar: Option<Mat> = None;
        let (mut q, mut r, mut objective) = (None, None, Some(Objective::MinNorm));
        let (mut x_d, mut p_l, mut q_g) =
            (Some(Choice::Auto), Some(Choice::Auto), Some(Choice::Auto));
        let fwd = format!("the reference-model state of (3.13): {n} inner, {n_g} outer, {n_eg} forward-loop integrator(s)");
        for g in &gs {
            given.push(format!(
                "outer.{}{}",
                g.key,
                if matches!(g.setting.value, Value::Auto(_)) {
                    " (auto)"
                } else {
                    ""
                }
            ));
            if g.key == "objective" {
                objective = self
                    .word(g.setting, Objective::WORDS)
                    .map(Objective::from_word);
                continue;
            }
            if matches!(g.setting.value, Value::Auto(_))
                && matches!(g.key, "X_D" | "P_Lambda" | "Q_g")
            {
                continue;
            }
            let Some(ex) = self.expr_of(g.setting) else {
                continue;
            };
            let outer_sq = format!("{n_g} outer states");
            match g.key {
                "Q" => {
                    let v = self.sized(ex, "Q", nbar, nbar, &fwd, true);
                    q = self.definite(v, ex, "Q", true)
                }
                "Kbar" => {
                    k_bar = self.sized(
                        ex,
                        "Kbar",
                        nbar,
                        dims.n_e,
                        "(3.17): the reference-model state by the inner regulated outputs",
                        false,
                    )
                }
                "R" => {
                    let v = self.sized(
                        ex,
                        "R",
                        dims.n_e,
                        dims.n_e,
                        "one row and column per inner regulated output",
                        true,
                    );
                    r = self.definite(v, ex, "R", false)
                }
                "X_D" => {
                    x_d = self
                        .sized(ex, "X_D", n_g, n_g, &outer_sq, true)
                        .map(Choice::Given)
                }
                "P_Lambda" => {
                    p_l = self
                        .sized(ex, "P_Lambda", n_g, n_g, &outer_sq, true)
                        .map(Choice::Given)
                }
                _ => {
                    q_g = self
                        .sized(ex, "Q_g", n_g, n_g, &outer_sq, true)
                        .map(Choice::Given)
                }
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
        if let (Some(q), Some(r), Some(x_d), Some(p_lambda), Some(q_g), Some(objective), true) =
            (q, r, x_d, p_l, q_g, objective, kbar_ok)
        {
            outer = Some(OuterDesign {
                q,
                r,
                forward_gain: k_bar,
                x_d,
                p_lambda,
                q_g,
                objective,
            });
        }
        outer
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

    /// A knob that is `off`, `auto` or a value: the word, or the expression to evaluate. Another
    /// word that is no `param` (`none`, `of`) is a located error saying what the knob takes
    /// (`takes` continues "must be `off`, `auto`"), with a did-you-mean among `words`; a string is
    /// refused by [`Self::expr_of`].
    fn off_auto_or<'x>(
        &mut self,
        s: &'x Setting,
        knob: &str,
        takes: &str,
        words: &[&str],
    ) -> Option<OffAuto<'x>> {
        let x = match &s.value {
            Value::Auto(_) => return Some(OffAuto::Auto),
            Value::Text(..) => return self.expr_of(s).map(|_| OffAuto::Off),
            Value::Expr(x) => x,
        };
        if let ExprKind::Name(n) = &x.kind {
            if n == "off" {
                return Some(OffAuto::Off);
            }
            if self.env.get(n).is_none() {
                let mut err = e(
                    "hac::word",
                    x.span,
                    format!("`{knob}` must be `off`, `auto`{takes}, found `{n}`"),
                )
                .label("not allowed here");
                if let Some(h) = suggest(n, words.iter().copied()) {
                    err = err.help(h);
                }
                self.push(err);
                return None;
            }
        }
        Some(OffAuto::Value(x))
    }

    /// `anti_windup = off | auto | TIME` (the tracking time constant, a positive time).
    fn anti_windup(&mut self, s: &Setting) -> Option<AntiWindupChoice> {
        let takes = " or a tracking time constant (a time, e.g. `0.5 s`)";
        match self.off_auto_or(s, "anti_windup", takes, &["off", "auto"])? {
            OffAuto::Off => Some(AntiWindupChoice::Off),
            OffAuto::Auto => Some(AntiWindupChoice::Auto),
            OffAuto::Value(x) => self
                .positive(
                    x,
                    "`anti_windup` (a tracking time constant)",
                    Some(Dim::TIME),
                )
                .map(AntiWindupChoice::Time),
        }
    }

    /// `projection = off | auto | BOUND | [B1, B2, ...]` (one positive bound per input; a scalar
    /// applies to every input).
    fn projection(&mut self, s: &Setting, m: usize) -> Option<ProjectionChoice> {
        let takes = ", a positive bound or one bound per input";
        let x = match self.off_auto_or(s, "projection", takes, &["off"])? {
            OffAuto::Off => return Some(ProjectionChoice::Off),
            OffAuto::Auto => return Some(ProjectionChoice::Auto),
            OffAuto::Value(x) => x,
        };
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

/// What [`Lowerer::off_auto_or`] read.
enum OffAuto<'x> {
    Off,
    Auto,
    Value(&'x Expr),
}
