//! A subsystem's `actuator` blocks: position and rate limits of each input and its actuator model
//! (ideal, first or second order), and the `absolute = true` ranges that wait for the vehicle's
//! trim before they are moved about it.

use std::collections::HashMap;

use crate::ast::{self, Expr, Setting, Span};
use crate::eval::shape;
use crate::spec::*;
use crate::units::Dim;

use super::{e, suggest_or, tight, Given, Lowerer};

/// The settings of an `actuator` block.
const ACTUATOR_KEYS: &[&str] = &["min", "max", "rate", "bandwidth", "damping", "absolute"];

/// An actuator range given in absolute values, to be moved about the trim once the vehicle is
/// known.
pub(super) struct PendingTrim {
    subsystem: String,
    input: usize,
    name: String,
    /// The `absolute = true` setting.
    absolute: Span,
    min: Option<(f64, Span)>,
    max: Option<(f64, Span)>,
    display: Option<DisplayUnit>,
}

/// A number for a message, in the input's display unit when it has one (rounded to 12
/// significant digits, so that `30 deg` does not come back as 30.000000000000004).
fn show(v: f64, display: Option<&DisplayUnit>) -> String {
    if !v.is_finite() {
        return crate::diag::num(v);
    }
    match display {
        Some(d) => format!("{} {}", crate::diag::num(round_sig(v * d.per_base)), d.text),
        None => crate::diag::num(round_sig(v)),
    }
}

/// A rate for a message, in the input's display unit per second when it has one.
fn show_rate(v: f64, display: Option<&DisplayUnit>) -> String {
    match display {
        Some(d) if v.is_finite() => format!(
            "{} {}",
            crate::diag::num(round_sig(v * d.per_base)),
            per_second(&d.text)
        ),
        _ => show(v, None),
    }
}

fn round_sig(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    format!("{v:.11e}").parse().unwrap_or(v)
}

/// `unit/s`, bracketed when the unit is itself a quotient.
fn per_second(unit: &str) -> String {
    if unit.contains('/') {
        format!("({unit})/s")
    } else {
        format!("{unit}/s")
    }
}

/// The position limits `min`, `max` of an actuator (each its value and the span of its setting),
/// the dimension positions are in, and the limit that set it (`None` when it is the input's
/// declared unit, or when no limit has a unit).
struct Positions {
    bounds: [Option<(f64, Span)>; 2],
    dim: Option<Dim>,
    from: Option<&'static str>,
}

impl<'s> Lowerer<'s> {
    /// One [`Actuator`] per input, in input order, from the subsystem's `actuator` blocks.
    pub(super) fn actuators(
        &mut self,
        s: &ast::Subsystem,
        decl: &[ast::Signal],
        inputs: &[Signal],
        here: &str,
    ) -> Vec<Actuator> {
        let mut out: Vec<Actuator> = decl
            .iter()
            .map(|d| Actuator::unlimited(&d.name.name, d.name.span))
            .collect();
        let mut seen: HashMap<usize, Span> = HashMap::new();
        for it in &s.items {
            let ast::SubItem::Actuator(b) = it else {
                continue;
            };
            let Some(k) = decl.iter().position(|d| d.name.name == b.input.name) else {
                let names: Vec<&str> = decl.iter().map(|d| d.name.name.as_str()).collect();
                let mut err = e(
                    "hac::unknown-name",
                    b.input.span,
                    format!("`{}` is not an input of {here}", b.input.name),
                )
                .label("unknown input");
                err = err.help(suggest_or(&b.input.name, &names, "inputs are"));
                self.push(err);
                continue;
            };
            if let Some(prev) = seen.insert(k, b.input.span) {
                let (line, _) = crate::diag::line_col(self.src, prev.start);
                self.push(
                    e(
                        "hac::duplicate",
                        b.input.span,
                        format!("input `{}` has two `actuator` blocks", b.input.name),
                    )
                    .label(format!("first on line {line}"))
                    .help("give each input's limits and dynamics in one `actuator` block"),
                );
                continue;
            }
            if let Some(a) = self.actuator(b, &decl[k], &inputs[k], k, &s.name.name) {
                out[k] = a;
            }
        }
        out
    }

    /// A scalar of an `actuator` block, with its dimension (`None`: written without a unit).
    pub(super) fn actuator_scalar(&mut self, x: &Expr, what: &str) -> Option<(f64, Option<Dim>)> {
        // `0.5 /s` reads as 0.5 divided by a parameter `s`: say how a per-second rate is written.
        let hint = |n: &str| -> Option<String> {
            crate::units::lookup(n).map(|_| {
                format!(
                    "`{n}` is a unit only right after a number (`-20 N`, `100 deg/s`); \
                     a rate of an input without a unit is written `0.5 s^-1`"
                )
            })
        };
        let env = std::mem::take(&mut self.env);
        let v = self.eval_with(x, &env, Some(&hint));
        self.env = env;
        let v = v?;
        if !v.is_scalar() {
            self.push(
                e(
                    "hac::shape",
                    x.span,
                    format!("{what} must be a scalar, found a {} matrix", v.shape()),
                )
                .label("not a scalar"),
            );
            return None;
        }
        Some((v.m[(0, 0)], v.dim))
    }

    /// Checks the dimension `found` of an actuator value against `want` (no check when either
    /// is unknown); `desc` says what is wanted ("in deg/s, ...").
    pub(super) fn actuator_dim(
        &mut self,
        x: &Expr,
        what: &str,
        found: Option<Dim>,
        want: Option<Dim>,
        desc: &str,
    ) -> bool {
        match (found, want) {
            (Some(f), Some(w)) if f != w => {
                self.push(
                    e(
                        "hac::unit",
                        x.span,
                        format!("{what} must be {desc}, found a quantity of dimension {f}"),
                    )
                    .label("wrong unit"),
                );
                false
            }
            _ => true,
        }
    }

    /// A positive scalar setting `key` of actuator `name` in dimension `dim`, or a located error.
    fn actuator_positive(
        &mut self,
        st: &Setting,
        key: &str,
        name: &str,
        dim: Dim,
        dim_text: &str,
        help: Option<&str>,
    ) -> Option<f64> {
        let x = self.expr_of(st)?;
        let what = format!("`{key}` of actuator `{name}`");
        let (v, got) = self.actuator_scalar(x, &what)?;
        if !self.actuator_dim(x, &what, got, Some(dim), dim_text) {
            return None;
        }
        if v > 0.0 {
            return Some(v);
        }
        let mut err = e(
            "hac::range",
            x.span,
            format!("{what} must be positive, found {}", show(v, None)),
        )
        .label("not > 0");
        if let Some(h) = help {
            err = err.help(h);
        }
        self.push(err);
        None
    }

    /// `actuator NAME { min max rate bandwidth damping absolute }` for input `k`: the steps
    /// below, then the range about the trim, checked now (0) or once the vehicle is known
    /// (`absolute = true`). `None` when any step failed.
    fn actuator(
        &mut self,
        b: &ast::ActuatorBlock,
        decl: &ast::Signal,
        sig: &Signal,
        k: usize,
        subsystem: &str,
    ) -> Option<Actuator> {
        let name = b.input.name.as_str();
        let before = self.errors.len();
        let gs = self.keyed(&b.settings, ACTUATOR_KEYS, &format!("actuator `{name}`"));
        let get = |key: &str| gs.iter().find(|g| g.key == key).map(|g| g.setting);
        let display = sig.display.as_ref();
        let unit = display.map(|d| d.text.as_str());
        let Positions {
            bounds,
            dim: pos_dim,
            from: pos_from,
        } = self.position_limits(&gs, decl, name, unit);
        let [min, max] = bounds;
        let rate = match get("rate") {
            Some(st) => self.rate_limit(st, name, display, pos_dim, pos_from),
            None => f64::INFINITY,
        };
        let model = self.actuator_model(&gs, name);
        let mut absolute = None;
        if let Some(st) = get("absolute") {
            if let Some(w) = self.word(st, &["true", "false"]) {
                absolute = (w == "true").then_some(tight(st));
            }
        }
        if let (Some((lo, lo_sp)), Some((hi, hi_sp))) = (min, max) {
            if lo >= hi {
                self.push(
                    e(
                        "hac::range",
                        lo_sp.join(hi_sp),
                        format!(
                            "actuator `{name}`: `min` ({}) must be smaller than `max` ({})",
                            show(lo, display),
                            show(hi, display)
                        ),
                    )
                    .label("empty range"),
                );
            }
        }
        if self.errors.len() > before {
            return None;
        }
        match absolute {
            Some(sp) => self.pending_trim.push(PendingTrim {
                subsystem: subsystem.to_string(),
                input: k,
                name: name.to_string(),
                absolute: sp,
                min,
                max,
                display: sig.display.clone(),
            }),
            None => {
                self.contains_trim(
                    name,
                    min,
                    max,
                    0.0,
                    display,
                    "without `absolute = true`, `min` and `max` are deviations from the trim \
                     (the design model's coordinates), where the trim is 0",
                );
            }
        }
        Some(Actuator {
            input: name.to_string(),
            span: b.span,
            min: min.map_or(f64::NEG_INFINITY, |m| m.0),
            max: max.map_or(f64::INFINITY, |m| m.0),
            rate,
            model,
        })
    }

    /// `min` and `max` of an actuator, with the dimension positions are in and where it came
    /// from: the input's declared unit, or else the first of `min`, `max` written with a unit.
    /// Separate because the rate limit's unit follows from it (positions per second).
    fn position_limits(
        &mut self,
        gs: &[Given],
        decl: &ast::Signal,
        name: &str,
        unit: Option<&str>,
    ) -> Positions {
        let get = |key: &str| gs.iter().find(|g| g.key == key).map(|g| g.setting);
        // Positions: in the input's declared unit, or else as the first of `min`, `max` written
        // with a unit.
        let mut pos_dim: Option<Dim> = decl.display_unit.map(|(u, _)| u.dim);
        let mut pos_from: Option<&str> = None;
        let mut bounds: [Option<(f64, Span)>; 2] = [None, None];
        for (i, key) in ["min", "max"].into_iter().enumerate() {
            let Some(st) = get(key) else { continue };
            let Some(x) = self.expr_of(st) else { continue };
            let what = format!("`{key}` of actuator `{name}`");
            let Some((v, dim)) = self.actuator_scalar(x, &what) else {
                continue;
            };
            let desc = match (unit, pos_from) {
                (Some(u), _) => format!("in {u}, the unit of input `{name}`"),
                (None, Some(other)) => format!(
                    "of the dimension of `{other}` ({})",
                    pos_dim.unwrap_or(Dim::NONE)
                ),
                (None, None) => String::new(),
            };
            if !self.actuator_dim(x, &what, dim, pos_dim, &desc) {
                continue;
            }
            if pos_dim.is_none() && dim.is_some() {
                pos_dim = dim;
                pos_from = Some(key);
            }
            bounds[i] = Some((v, tight(st)));
        }
        Positions {
            bounds,
            dim: pos_dim,
            from: pos_from,
        }
    }

    /// `rate`, the rate limit of an actuator: positive and finite, in the positions' unit per
    /// second; infinite (no limit) where it failed (already reported). Separate because its
    /// unit is derived from the position limits'.
    fn rate_limit(
        &mut self,
        st: &Setting,
        name: &str,
        display: Option<&DisplayUnit>,
        pos_dim: Option<Dim>,
        pos_from: Option<&str>,
    ) -> f64 {
        let unit = display.map(|d| d.text.as_str());
        let mut rate = f64::INFINITY;
        if let Some(x) = self.expr_of(st) {
            let what = format!("`rate` of actuator `{name}`");
            if let Some((v, dim)) = self.actuator_scalar(x, &what) {
                let want = pos_dim.map(|d| d.times(Dim::FREQUENCY));
                let desc = match (unit, pos_dim) {
                    (Some(u), _) => format!(
                        "in {}, the unit of input `{name}` per second",
                        per_second(u)
                    ),
                    (None, Some(d)) => format!(
                        "of dimension {} (that of `{}` per second)",
                        d.times(Dim::FREQUENCY),
                        pos_from.unwrap_or("min")
                    ),
                    (None, None) => String::new(),
                };
                if self.actuator_dim(x, &what, dim, want, &desc) {
                    if v > 0.0 && v.is_finite() {
                        rate = v;
                    } else {
                        self.push(
                            e(
                                "hac::range",
                                x.span,
                                format!(
                                    "a rate limit of zero or less would hold `{name}` still: \
                                     `rate` must be positive, found {}",
                                    show_rate(v, display)
                                ),
                            )
                            .label("not > 0")
                            .help("leave `rate` out for an input without a rate limit"),
                        );
                    }
                }
            }
        }
        rate
    }

    /// The actuator model: ideal, first order (`bandwidth`) or second order (`bandwidth` and
    /// `damping`). Separate because its settings are checked as a pair: `damping` needs
    /// `bandwidth`.
    fn actuator_model(&mut self, gs: &[Given], name: &str) -> ActuatorModel {
        let get = |key: &str| gs.iter().find(|g| g.key == key).map(|g| g.setting);
        let bandwidth = get("bandwidth").and_then(|st| {
            self.actuator_positive(
                st,
                "bandwidth",
                name,
                Dim::FREQUENCY,
                "a frequency (rad/s)",
                Some("leave `bandwidth` out for an actuator without dynamics"),
            )
        });
        let mut damping = None;
        if let Some(st) = get("damping") {
            damping = self.actuator_positive(st, "damping", name, Dim::NONE, "dimensionless", None);
            if get("bandwidth").is_none() {
                self.push(
                    e(
                        "hac::missing",
                        st.key.span,
                        format!("`damping` of actuator `{name}` is given without `bandwidth`"),
                    )
                    .label("no bandwidth")
                    .help("a second-order actuator needs `bandwidth` (rad/s) and `damping`"),
                );
            }
        }
        match (bandwidth, damping) {
            (Some(bandwidth), Some(damping)) => ActuatorModel::SecondOrder { bandwidth, damping },
            (Some(bandwidth), None) => ActuatorModel::FirstOrder { bandwidth },
            _ => ActuatorModel::Ideal,
        }
    }

    /// `min < trim < max` (strictly), or a located error at the bound that fails.
    pub(super) fn contains_trim(
        &mut self,
        name: &str,
        min: Option<(f64, Span)>,
        max: Option<(f64, Span)>,
        trim: f64,
        display: Option<&DisplayUnit>,
        help: &str,
    ) -> bool {
        let lo = min.map_or(f64::NEG_INFINITY, |m| m.0);
        let hi = max.map_or(f64::INFINITY, |m| m.0);
        if lo < trim && trim < hi {
            return true;
        }
        let span = match (min, max) {
            (Some((v, sp)), _) if v >= trim => sp,
            (_, Some((_, sp))) => sp,
            (Some((_, sp)), None) => sp,
            (None, None) => Span::default(),
        };
        self.push(
            e(
                "hac::range",
                span,
                format!(
                    "the limits [{}, {}] of `{name}` do not contain the trim value {}",
                    show(lo, display),
                    show(hi, display),
                    show(trim, display)
                ),
            )
            .label("the trim lies outside")
            .help(help.to_string()),
        );
        false
    }

    /// Moves `absolute = true` actuator ranges about the vehicle's trim.
    pub(super) fn resolve_trims(&mut self, spec: &mut Spec) {
        for p in std::mem::take(&mut self.pending_trim) {
            let Some(k) = spec.subsystems.iter().position(|s| s.name == p.subsystem) else {
                continue;
            };
            let key = format!("trim.{}", p.name);
            let Some(v) = &spec.vehicle else {
                self.push(
                    e(
                        "hac::missing",
                        p.absolute,
                        format!(
                            "`absolute = true` needs the trim value of `{}` (`{key}` of a \
                             `vehicle` block), but the spec has no `vehicle` block",
                            p.name
                        ),
                    )
                    .label("absolute limits")
                    .help(format!(
                        "add `vehicle NAME {{ trim {{ {} = ... }} }}`, or give `min` and `max` \
                         about the trim (without `absolute`)",
                        p.name
                    )),
                );
                continue;
            };
            let Some(t) = v.get(&key) else {
                if !self.vehicle_failed.contains(&key) {
                    self.push(
                        e(
                            "hac::missing",
                            p.absolute,
                            format!(
                                "`absolute = true` needs the trim value of `{}`, but vehicle `{}` \
                                 has no `{key}`",
                                p.name, v.name
                            ),
                        )
                        .label("absolute limits")
                        .help(format!(
                            "add `{} = ...` to the `trim {{ ... }}` block of vehicle `{}`",
                            p.name, v.name
                        )),
                    );
                }
                continue;
            };
            if t.shape() != (1, 1) {
                self.push(
                    e(
                        "hac::shape",
                        v.span_of(&key),
                        format!(
                            "`{key}` must be a scalar (the trim value of input `{}`), found {}",
                            p.name,
                            shape(t)
                        ),
                    )
                    .label(format!("this is {}", shape(t))),
                );
                continue;
            }
            let t = t[(0, 0)];
            let help = format!(
                "`absolute = true`: the trim value is `{key}` of vehicle `{}`",
                v.name
            );
            if self.contains_trim(&p.name, p.min, p.max, t, p.display.as_ref(), &help) {
                let a = &mut spec.subsystems[k].actuators[p.input];
                a.min = p.min.map_or(f64::NEG_INFINITY, |m| m.0 - t);
                a.max = p.max.map_or(f64::INFINITY, |m| m.0 - t);
            }
        }
    }
}
