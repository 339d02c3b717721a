//! Syntax tree to validated [`Spec`]: names resolved, expressions evaluated in base units, every
//! matrix checked against the declared states, inputs and outputs. Errors are collected rather
//! than returned at the first, so one run reports everything that is wrong.

use std::collections::HashMap;

use nalgebra::DMatrix;

use crate::ast::{self, Expr, ExprKind, Setting, Span, Value};
use crate::diag::{suggest, SpecError};
use crate::eval::{shape, Env, Evaluator, NameHint, Val};
use crate::spec::*;
use crate::units::{Dim, UnitSystem};

type Errs = Vec<SpecError>;

fn e(code: &'static str, span: Span, msg: impl Into<String>) -> SpecError {
    SpecError::new(code, span, msg)
}

const PLANT_KEYS: &[&str] = &[
    "A_p", "B_p", "B_gd", "A_g", "B_gp", "C_p", "C_pz", "D_pz", "C_g", "C_gz", "A_w", "B_w", "C_w",
];
const PARTITION_KEYS: &[&str] = &[
    "A_p", "B_p", "B_gd", "A_g", "B_gp", "C_p", "C_pz", "D_pz", "C_g", "C_gz",
];
const WHOLE_KEYS: &[&str] = &["A_w", "B_w", "C_w"];

/// Most plant integration steps (`duration * rate * substeps`) one scenario may take: 1e8 is
/// about a day of flight at 1 kHz, minutes of computing on the GHV model. `duration = 1e9 s` used
/// to run for good with memory growing by 14 MB/s.
pub const MAX_PLANT_STEPS: f64 = 1e8;

pub fn lower(file: &ast::File, src: &str) -> Result<Spec, Errs> {
    let mut l = Lowerer {
        errors: Vec::new(),
        given_keys: Vec::new(),
        misspelt_key: false,
        pending_trim: Vec::new(),
        vehicle_failed: Vec::new(),
        units: UnitSystem::Si,
        env: Env::new(),
        src,
    };
    let spec = l.file(file);
    if l.errors.is_empty() {
        Ok(spec)
    } else {
        l.errors.sort_by_key(|e| e.span.start);
        Err(l.errors)
    }
}

struct Lowerer<'s> {
    errors: Errs,
    /// Plant keys written in the subsystem being lowered, so that a matrix that failed to
    /// evaluate is not also reported missing.
    given_keys: Vec<&'static str>,
    misspelt_key: bool,
    /// `absolute = true` actuator ranges, waiting for the vehicle's trim (the `vehicle` block
    /// may come after the subsystem).
    pending_trim: Vec<PendingTrim>,
    /// Vehicle keys whose value failed to evaluate (already reported), so that a missing trim
    /// value is not reported again.
    vehicle_failed: Vec<String>,
    units: UnitSystem,
    env: Env,
    src: &'s str,
}

/// The settings of an `actuator` block.
const ACTUATOR_KEYS: &[&str] = &["min", "max", "rate", "bandwidth", "damping", "absolute"];

/// An actuator range given in absolute values, to be moved about the trim once the vehicle is
/// known.
struct PendingTrim {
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

/// `key = value` without the whitespace the grammar leaves after it.
fn tight(s: &Setting) -> Span {
    s.key.span.join(s.value.span())
}

/// `unit/s`, bracketed when the unit is itself a quotient.
fn per_second(unit: &str) -> String {
    if unit.contains('/') {
        format!("({unit})/s")
    } else {
        format!("{unit}/s")
    }
}

/// A setting whose key was accepted, with its value still to interpret.
struct Given<'a> {
    key: &'static str,
    setting: &'a Setting,
}

impl<'s> Lowerer<'s> {
    fn push(&mut self, err: SpecError) {
        self.errors.push(err);
    }

    fn text(&self, span: Span) -> &'s str {
        self.src.get(span.start..span.end).unwrap_or("")
    }

    fn eval_with(&mut self, x: &Expr, env: &Env, hint: Option<NameHint<'_>>) -> Option<Val> {
        let ev = Evaluator {
            env,
            units: self.units,
            unbound_hint: hint,
        };
        match ev.eval(x) {
            Ok(v) => Some(v),
            Err(err) => {
                self.push(err);
                None
            }
        }
    }

    fn eval(&mut self, x: &Expr) -> Option<Val> {
        let env = std::mem::take(&mut self.env);
        let v = self.eval_with(x, &env, None);
        self.env = env;
        v
    }

    fn param(&mut self, p: &ast::Param) -> Option<(String, Mat)> {
        let v = self.eval(&p.value)?;
        let m = v.m.clone();
        if !self.env.bind(&p.name.name, v) {
            self.push(
                e(
                    "hac::duplicate",
                    p.name.span,
                    format!("`{}` is defined twice in this scope", p.name.name),
                )
                .label("second definition"),
            );
            return None;
        }
        Some((p.name.name.clone(), m))
    }

    /// A value that must be an expression, not `auto`.
    fn expr_of<'a>(&mut self, s: &'a Setting) -> Option<&'a Expr> {
        match &s.value {
            Value::Expr(x) => Some(x),
            Value::Auto(sp) => {
                self.push(
                    e(
                        "hac::auto",
                        *sp,
                        format!("`{}` cannot be `auto`", s.key.name),
                    )
                    .label("give a value")
                    .help("only design knobs that synthesis can choose accept `auto`"),
                );
                None
            }
        }
    }

    /// A bare word such as `min_norm`, `linear` or `on`.
    fn word<'a>(&mut self, s: &'a Setting, allowed: &[&str]) -> Option<&'a str> {
        let bad = |l: &mut Self, span: Span, found: &str| {
            let mut err = e(
                "hac::word",
                span,
                format!(
                    "`{}` must be one of {}, found `{found}`",
                    s.key.name,
                    list(allowed)
                ),
            )
            .label("not allowed here");
            if let Some(h) = suggest(found, allowed.iter().copied()) {
                err = err.help(h);
            }
            l.push(err);
        };
        match &s.value {
            Value::Expr(Expr {
                kind: ExprKind::Name(n),
                span,
            }) => {
                if allowed.contains(&n.as_str()) {
                    Some(n.as_str())
                } else {
                    bad(self, *span, n);
                    None
                }
            }
            v => {
                let sp = v.span();
                let found = self.text(sp).to_string();
                bad(self, sp, &found);
                None
            }
        }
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

    fn scalar_of(&mut self, x: &Expr, what: &str, want: Option<Dim>) -> Option<f64> {
        let v = self.eval(x)?;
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
        if let (Some(w), Some(d)) = (want, v.dim) {
            if w != d {
                self.push(
                    e(
                        "hac::unit",
                        x.span,
                        format!(
                            "{what} must be {}, found a quantity of dimension {d}",
                            dim_name(w)
                        ),
                    )
                    .label("wrong unit"),
                );
                return None;
            }
        }
        Some(v.m[(0, 0)])
    }

    fn positive(&mut self, x: &Expr, what: &str, want: Option<Dim>) -> Option<f64> {
        let v = self.scalar_of(x, what, want)?;
        if v > 0.0 {
            Some(v)
        } else {
            self.push(
                e(
                    "hac::range",
                    x.span,
                    format!("{what} must be positive, found {}", crate::diag::num(v)),
                )
                .label("not > 0"),
            );
            None
        }
    }

    /// `m` (the value of `x`, already sized) must be symmetric and positive definite, or
    /// semidefinite when `semi`: a weight or a gain outside that domain is not a design at all
    /// (`Gamma = -100` was certified and the adaptive law diverged in flight). Symmetry is to a
    /// relative 1e-8; semidefinite allows eigenvalues down to -1e-12 times the largest.
    fn definite(&mut self, m: Option<Mat>, x: &Expr, key: &str, semi: bool) -> Option<Mat> {
        let m = m?;
        // An empty weight (its dimension is 0 after another error, e.g. no regulated output):
        // nothing to check, and nalgebra's symmetric eigensolver panics on it.
        if m.is_empty() {
            return Some(m);
        }
        let norm = m.norm();
        let asym = (&m - m.transpose()).norm();
        let kind = if semi {
            "positive semidefinite"
        } else {
            "positive definite"
        };
        if asym > 1e-8 * norm {
            self.push(
                e(
                    "hac::range",
                    x.span,
                    format!("`{key}` must be symmetric {kind}; it is not symmetric"),
                )
                .label("not symmetric"),
            );
            return None;
        }
        let sym = (&m + m.transpose()) * 0.5;
        let ev = nalgebra::SymmetricEigen::try_new(sym, f64::EPSILON, 1000 + 100 * m.nrows())
            .map(|e| e.eigenvalues);
        let (lo, hi) = match &ev {
            Some(v) if !v.is_empty() => (v.min(), v.max()),
            Some(_) => return Some(m),
            None => (f64::NAN, f64::NAN),
        };
        let ok = if semi {
            lo >= -1e-12 * hi.abs().max(f64::MIN_POSITIVE)
        } else {
            lo > 0.0
        };
        if ok {
            return Some(m);
        }
        self.push(
            e(
                "hac::range",
                x.span,
                format!("`{key}` must be symmetric {kind}; its smallest eigenvalue is {lo}"),
            )
            .label(if semi { "not >= 0" } else { "not > 0" }),
        );
        None
    }

    /// A matrix of a fixed shape. A scalar stands for a multiple of the identity and a vector for
    /// a diagonal matrix where `square_sugar` is set.
    fn sized(
        &mut self,
        x: &Expr,
        key: &str,
        rows: usize,
        cols: usize,
        role: &str,
        square_sugar: bool,
    ) -> Option<Mat> {
        let v = self.eval(x)?;
        let m = v.m;
        if m.nrows() == rows && m.ncols() == cols {
            return Some(m);
        }
        if square_sugar && rows == cols {
            if m.nrows() == 1 && m.ncols() == 1 {
                return Some(DMatrix::identity(rows, rows) * m[(0, 0)]);
            }
            if (m.nrows() == 1 || m.ncols() == 1) && m.len() == rows {
                return Some(DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
                    rows,
                    m.iter().copied(),
                )));
            }
        }
        self.push(
            e(
                "hac::shape",
                x.span,
                format!(
                    "`{key}` must be {rows}x{cols} ({role}), found {}",
                    shape(&m)
                ),
            )
            .label(format!("this is {}", shape(&m))),
        );
        None
    }

    /// Settings of one block, each key once and known.
    fn keyed<'a>(
        &mut self,
        settings: impl IntoIterator<Item = &'a Setting>,
        known: &[&'static str],
        place: &str,
    ) -> Vec<Given<'a>> {
        let mut seen: HashMap<&'static str, Span> = HashMap::new();
        let mut out = Vec::new();
        for s in settings {
            let k = s.key.name.as_str();
            let Some(&kk) = known.iter().find(|x| **x == k) else {
                let mut err = e(
                    "hac::unknown-key",
                    s.key.span,
                    format!("unknown setting `{k}` in {place}"),
                )
                .label("not a setting here");
                err = err.help(
                    suggest(k, known.iter().copied())
                        .unwrap_or_else(|| format!("settings here are: {}", list(known))),
                );
                self.push(err);
                continue;
            };
            if let Some(first) = seen.get(kk) {
                let (line, _) = crate::diag::line_col(self.src, first.start);
                self.push(
                    e(
                        "hac::duplicate",
                        s.key.span,
                        format!("`{k}` is set twice in {place}"),
                    )
                    .label(format!("first set on line {line}")),
                );
                continue;
            }
            seen.insert(kk, s.key.span);
            out.push(Given {
                key: kk,
                setting: s,
            });
        }
        out
    }

    fn file(&mut self, f: &ast::File) -> Spec {
        // The unit system must be known before any number is converted.
        let mut units_seen: Option<Span> = None;
        for it in &f.items {
            if let ast::TopItem::Units(id) = it {
                if units_seen.is_some() {
                    self.push(
                        e("hac::duplicate", id.span, "`units` is declared twice")
                            .label("second declaration"),
                    );
                    continue;
                }
                units_seen = Some(id.span);
                match UnitSystem::parse(&id.name) {
                    Some(u) => self.units = u,
                    None => self.push(
                        e(
                            "hac::word",
                            id.span,
                            format!("unknown unit system `{}`", id.name),
                        )
                        .label("expected `si` or `us`")
                        .help("`units si` is metre-kilogram-second, `units us` foot-slug-second"),
                    ),
                }
            }
        }
        let mut spec = Spec {
            title: None,
            units: self.units,
            params: Vec::new(),
            subsystems: Vec::new(),
            scenarios: Vec::new(),
            vehicle: None,
        };
        let mut state_owner: HashMap<String, String> = HashMap::new();
        let mut subsystem_spans: HashMap<String, Span> = HashMap::new();
        let mut scenario_asts = Vec::new();
        let mut vehicle_span: Option<Span> = None;
        for it in &f.items {
            match it {
                ast::TopItem::Title(t, sp) => {
                    if spec.title.is_some() {
                        self.push(
                            e("hac::duplicate", *sp, "`title` is given twice")
                                .label("second title"),
                        );
                    }
                    spec.title = Some(t.clone());
                }
                ast::TopItem::Units(_) => {}
                ast::TopItem::Param(p) => {
                    if let Some(v) = self.param(p) {
                        if !p.is_const {
                            spec.params.push(v);
                        }
                    }
                }
                ast::TopItem::Subsystem(s) => {
                    if let Some(prev) = subsystem_spans.insert(s.name.name.clone(), s.name.span) {
                        let (line, _) = crate::diag::line_col(self.src, prev.start);
                        self.push(
                            e(
                                "hac::duplicate",
                                s.name.span,
                                format!("subsystem `{}` is defined twice", s.name.name),
                            )
                            .label(format!("first defined on line {line}")),
                        );
                        continue;
                    }
                    if let Some(sub) = self.subsystem(s, &mut state_owner) {
                        spec.subsystems.push(sub);
                    }
                }
                ast::TopItem::Scenario(s) => scenario_asts.push(s),
                ast::TopItem::Vehicle(v) => {
                    if vehicle_span.is_some() {
                        self.push(
                            e(
                                "hac::duplicate",
                                v.name.span,
                                "a spec may describe one vehicle",
                            )
                            .label("second `vehicle` block"),
                        );
                        continue;
                    }
                    vehicle_span = Some(v.span);
                    spec.vehicle = Some(self.vehicle(v));
                }
            }
        }
        self.resolve_trims(&mut spec);
        if f.items
            .iter()
            .all(|i| !matches!(i, ast::TopItem::Subsystem(_)))
        {
            self.push(
                e(
                    "hac::missing",
                    Span::new(0, 0),
                    "the spec has no `subsystem`",
                )
                .label("expected a subsystem")
                .help("a spec needs at least one `subsystem NAME { states ... inputs ... }`"),
            );
        }
        // Scenarios refer to subsystems by their outputs, states and limiters; checking them
        // against a subsystem that failed to lower would only report consequences.
        let declared = f
            .items
            .iter()
            .filter(|i| matches!(i, ast::TopItem::Subsystem(_)))
            .count();
        if spec.subsystems.len() < declared {
            return spec;
        }
        let mut names: HashMap<String, Span> = HashMap::new();
        for s in scenario_asts {
            if let Some(prev) = names.insert(s.name.name.clone(), s.name.span) {
                let (line, _) = crate::diag::line_col(self.src, prev.start);
                self.push(
                    e(
                        "hac::duplicate",
                        s.name.span,
                        format!("scenario `{}` is defined twice", s.name.name),
                    )
                    .label(format!("first defined on line {line}")),
                );
                continue;
            }
            // Scenarios that refer to a subsystem that failed to lower would only repeat its
            // errors; skip them once there are errors.
            if let Some(sc) = self.scenario(s, &spec) {
                spec.scenarios.push(sc);
            }
        }
        spec
    }

    fn signals(&mut self, list: &[ast::Signal], seen: &mut HashMap<String, Span>) -> Vec<Signal> {
        let mut out = Vec::new();
        for s in list {
            if let Some(prev) = seen.insert(s.name.name.clone(), s.name.span) {
                let (line, _) = crate::diag::line_col(self.src, prev.start);
                self.push(
                    e(
                        "hac::duplicate",
                        s.name.span,
                        format!("`{}` is declared twice", s.name.name),
                    )
                    .label(format!("first declared on line {line}")),
                );
            }
            let display = s.display_unit.map(|(u, sp)| DisplayUnit {
                text: self.text(sp).to_string(),
                per_base: 1.0 / u.to_base(self.units),
            });
            out.push(Signal {
                name: s.name.name.clone(),
                display,
            });
        }
        out
    }

    fn subsystem(
        &mut self,
        s: &ast::Subsystem,
        state_owner: &mut HashMap<String, String>,
    ) -> Option<Subsystem> {
        let before = self.errors.len();
        self.env.push();
        let r = self.subsystem_inner(s, state_owner);
        self.env.pop();
        if self.errors.len() > before {
            return None;
        }
        r
    }

    fn subsystem_inner(
        &mut self,
        s: &ast::Subsystem,
        state_owner: &mut HashMap<String, String>,
    ) -> Option<Subsystem> {
        use ast::SubItem as I;
        let name = s.name.name.clone();
        let here = format!("subsystem `{name}`");
        for it in &s.items {
            if let I::Param(p) = it {
                self.param(p);
            }
        }
        // States and inputs.
        let states: Vec<&ast::StatesDecl> = s
            .items
            .iter()
            .filter_map(|i| if let I::States(d) = i { Some(d) } else { None })
            .collect();
        let inputs: Vec<(&Vec<ast::Signal>, Span)> = s
            .items
            .iter()
            .filter_map(|i| {
                if let I::Inputs(v, sp) = i {
                    Some((v, *sp))
                } else {
                    None
                }
            })
            .collect();
        for extra in states.iter().skip(1) {
            self.push(
                e(
                    "hac::duplicate",
                    extra.span,
                    format!("{here} declares its states twice"),
                )
                .label("second `states`"),
            );
        }
        for extra in inputs.iter().skip(1) {
            self.push(
                e(
                    "hac::duplicate",
                    extra.1,
                    format!("{here} declares its inputs twice"),
                )
                .label("second `inputs`"),
            );
        }
        let Some(st) = states.first() else {
            self.push(
                e(
                    "hac::missing",
                    s.name.span,
                    format!("{here} declares no states"),
                )
                .label("no `states` in this subsystem")
                .help("add `states inner [x1, x2] outer [x3]` (outer is optional)"),
            );
            return None;
        };
        let Some((inp, inp_span)) = inputs.first().copied() else {
            self.push(
                e(
                    "hac::missing",
                    s.name.span,
                    format!("{here} declares no inputs"),
                )
                .label("no `inputs` in this subsystem")
                .help("add `inputs [u1, u2]`"),
            );
            return None;
        };
        let mut seen = HashMap::new();
        let inner = self.signals(&st.inner, &mut seen);
        let outer = st
            .outer
            .as_deref()
            .map(|o| self.signals(o, &mut seen))
            .unwrap_or_default();
        let mut in_seen = HashMap::new();
        let inputs = self.signals(inp, &mut in_seen);
        if inner.is_empty() {
            self.push(
                e(
                    "hac::missing",
                    st.span,
                    format!("{here} has no inner states"),
                )
                .label("`inner [...]` is empty"),
            );
            return None;
        }
        if inputs.is_empty() {
            self.push(
                e("hac::missing", inp_span, format!("{here} has no inputs"))
                    .label("`inputs [...]` is empty"),
            );
            return None;
        }
        if st.outer.as_ref().is_some_and(|o| o.is_empty()) {
            self.push(
                e(
                    "hac::missing",
                    st.span,
                    format!("{here} has an empty `outer [...]`"),
                )
                .label("no outer states")
                .help("leave `outer` out for an inner-loop-only subsystem"),
            );
        }
        for sig in st.inner.iter().chain(st.outer.iter().flatten()) {
            if let Some(owner) = state_owner.get(&sig.name.name) {
                if *owner != name {
                    self.push(
                        e("hac::duplicate", sig.name.span, format!("state `{}` is already a state of subsystem `{owner}`", sig.name.name))
                            .label("name used twice")
                            .help("state names are unique across subsystems because scenarios refer to them by name"),
                    );
                }
            } else {
                state_owner.insert(sig.name.name.clone(), name.clone());
            }
        }
        if let Some(u) = inputs.iter().find(|u| seen.contains_key(&u.name)) {
            let sp = in_seen[&u.name];
            self.push(
                e(
                    "hac::duplicate",
                    sp,
                    format!("input `{}` has the name of a state", u.name),
                )
                .label("also a state"),
            );
        }
        let (n_p, n_g, m) = (inner.len(), outer.len(), inputs.len());
        let has_outer = n_g > 0;

        // Plant settings.
        let settings: Vec<&Setting> = s.items.iter().filter_map(I::setting).collect();
        let before_keys = self.errors.len();
        let given = self.keyed(settings.iter().copied(), PLANT_KEYS, &here);
        self.given_keys = given.iter().map(|g| g.key).collect();
        // After a misspelt key, "missing A_p" would only repeat the same mistake.
        self.misspelt_key = self.errors.len() > before_keys;
        let mut mats: HashMap<&str, (Mat, Span)> = HashMap::new();
        for g in &given {
            if let Some(x) = self.expr_of(g.setting) {
                if let Some(v) = self.eval(x) {
                    mats.insert(g.key, (v.m, x.span));
                }
            }
        }
        let whole_given: Vec<&Given> = given
            .iter()
            .filter(|g| WHOLE_KEYS.contains(&g.key))
            .collect();
        let part_given: Vec<&Given> = given
            .iter()
            .filter(|g| PARTITION_KEYS.contains(&g.key))
            .collect();
        if let (Some(w), Some(p)) = (whole_given.first(), part_given.first()) {
            self.push(
                e(
                    "hac::plant-form",
                    p.setting.key.span,
                    format!(
                        "{here} mixes the whole plant (`{}`) with the partition (`{}`)",
                        w.key, p.key
                    ),
                )
                .label("partition matrix")
                .help("give either A_w, B_w, C_w or the partition matrices A_p, B_p, ..."),
            );
            return None;
        }
        let form = if whole_given.is_empty() {
            PlantForm::Partition
        } else {
            PlantForm::Whole
        };
        let state_list = |v: &[Signal]| {
            v.iter()
                .map(|s| s.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        };
        let inner_desc = format!("inner states {}", state_list(&inner));
        let outer_desc = format!("outer states {}", state_list(&outer));
        let input_desc = format!("inputs {}", state_list(&inputs));

        // Output rows over the whole state [inner; outer], from `output`, `measure`, `regulate`.
        let nw = n_p + n_g;
        let mut out_rows: HashMap<String, (Mat, Span)> = HashMap::new();
        let full_env = {
            let mut env = self.env.clone();
            env.push();
            for (i, sname) in inner.iter().chain(outer.iter()).enumerate() {
                let mut row = DMatrix::zeros(1, nw);
                row[(0, i)] = 1.0;
                env.bind(&sname.name, Val { m: row, dim: None });
            }
            env
        };
        for it in &s.items {
            let I::Output(o) = it else { continue };
            if seen.contains_key(&o.name.name) {
                self.push(
                    e(
                        "hac::duplicate",
                        o.name.span,
                        format!("output `{}` has the name of a state", o.name.name),
                    )
                    .label("also a state"),
                );
                continue;
            }
            if out_rows.contains_key(&o.name.name) {
                self.push(
                    e(
                        "hac::duplicate",
                        o.name.span,
                        format!("output `{}` is defined twice", o.name.name),
                    )
                    .label("second definition"),
                );
                continue;
            }
            let row = match o.side {
                None => {
                    let Some(v) = self.eval_with(&o.value, &full_env, None) else {
                        continue;
                    };
                    if v.m.shape() != (1, nw) {
                        self.push(
                            e("hac::shape", o.value.span, format!("output `{}` must be a row over the states ({} entries), found {}", o.name.name, nw, shape(&v.m)))
                                .label("not a state row")
                                .help("write it from state names (`l*theta + x`), or use `output inner NAME = [...]` for a literal row"),
                        );
                        continue;
                    }
                    v.m
                }
                Some(side) => {
                    let (names, offset, len) = match side {
                        ast::Side::Inner => (&inner, 0, n_p),
                        ast::Side::Outer => (&outer, n_p, n_g),
                    };
                    let mut env = self.env.clone();
                    env.push();
                    for (i, sname) in names.iter().enumerate() {
                        let mut row = DMatrix::zeros(1, len);
                        row[(0, i)] = 1.0;
                        env.bind(&sname.name, Val { m: row, dim: None });
                    }
                    let other: Vec<String> = match side {
                        ast::Side::Inner => outer.iter().map(|s| s.name.clone()).collect(),
                        ast::Side::Outer => inner.iter().map(|s| s.name.clone()).collect(),
                    };
                    let sidew = if side == ast::Side::Inner {
                        "inner"
                    } else {
                        "outer"
                    };
                    let hint = move |n: &str| -> Option<String> {
                        other.iter().any(|o| o == n).then(|| format!("`{n}` is not an {sidew} state; an `output {sidew}` uses only {sidew} states"))
                    };
                    let Some(v) = self.eval_with(&o.value, &env, Some(&hint)) else {
                        continue;
                    };
                    if v.m.shape() != (1, len) {
                        self.push(
                            e("hac::shape", o.value.span, format!("output `{}` must be a 1x{len} row over the {sidew} states, found {}", o.name.name, shape(&v.m)))
                                .label(format!("this is {}", shape(&v.m))),
                        );
                        continue;
                    }
                    let mut row = DMatrix::zeros(1, nw);
                    row.view_mut((0, offset), (1, len)).copy_from(&v.m);
                    row
                }
            };
            out_rows.insert(o.name.name.clone(), (row, o.value.span));
        }
        let side_of = |row: &Mat| -> Option<Option<Loop>> {
            let in_nz = (0..n_p).any(|j| row[(0, j)] != 0.0);
            let out_nz = (n_p..nw).any(|j| row[(0, j)] != 0.0);
            match (in_nz, out_nz) {
                (true, false) => Some(Some(Loop::Inner)),
                (false, true) => Some(Some(Loop::Outer)),
                (false, false) => Some(None),
                (true, true) => None,
            }
        };
        // (names, rows) per loop for measure and regulate.
        let mut lists: [[Vec<(String, Mat, Span)>; 2]; 2] = Default::default(); // [measure|regulate][inner|outer]
        let before_outputs = self.errors.len();
        for it in &s.items {
            let (which, names) = match it {
                I::Measure(v, _) => (0, v),
                I::Regulate(v, _) => (1, v),
                _ => continue,
            };
            for id in names {
                let row = if let Some(i) = inner
                    .iter()
                    .chain(outer.iter())
                    .position(|x| x.name == id.name)
                {
                    let mut r = DMatrix::zeros(1, nw);
                    r[(0, i)] = 1.0;
                    r
                } else if let Some((r, _)) = out_rows.get(&id.name) {
                    r.clone()
                } else {
                    let cands: Vec<&str> = inner
                        .iter()
                        .chain(outer.iter())
                        .map(|x| x.name.as_str())
                        .chain(out_rows.keys().map(|k| k.as_str()))
                        .collect();
                    let mut err = e(
                        "hac::unknown-name",
                        id.span,
                        format!("`{}` is neither a state nor an output of {here}", id.name),
                    )
                    .label("unknown output");
                    err = err.help(suggest(&id.name, cands.iter().copied()).unwrap_or_else(|| {
                        "define it with `output NAME = ...` or name a state".into()
                    }));
                    self.push(err);
                    continue;
                };
                match side_of(&row) {
                    Some(Some(lp)) => {
                        let k = if lp == Loop::Inner { 0 } else { 1 };
                        if lists[which][k].iter().any(|(n, _, _)| *n == id.name) {
                            self.push(e("hac::duplicate", id.span, format!("`{}` is listed twice", id.name)).label("listed again"));
                            continue;
                        }
                        lists[which][k].push((id.name.clone(), row, id.span));
                    }
                    Some(None) => self.push(e("hac::shape", id.span, format!("output `{}` is identically zero", id.name)).label("zero row")),
                    None => self.push(
                        e("hac::partition", id.span, format!("output `{}` mixes inner and outer states", id.name))
                            .label("not of the form (1.2)")
                            .help("in the partition (1.2) inner outputs see only x_p and outer outputs only x_g"),
                    ),
                }
            }
        }

        // Assemble the partition.
        let (a_p, b_p);
        let (mut b_gd, mut a_g, mut b_gp) = (None, None, None);
        let mut c_w_rows: Vec<(Mat, Loop)> = Vec::new();
        match form {
            PlantForm::Whole => {
                // Permutation from the written order to inner ++ outer.
                let perm: Vec<usize> = match &st.order {
                    None => (0..nw).collect(),
                    Some(order) => {
                        let names: Vec<&str> = inner
                            .iter()
                            .chain(outer.iter())
                            .map(|s| s.name.as_str())
                            .collect();
                        let written: Vec<&str> =
                            order.iter().map(|s| s.name.name.as_str()).collect();
                        let mut ok = written.len() == names.len();
                        let mut perm = Vec::new();
                        for n in &names {
                            match written.iter().position(|w| w == n) {
                                Some(i) => perm.push(i),
                                None => ok = false,
                            }
                        }
                        if !ok {
                            self.push(
                                e(
                                    "hac::partition",
                                    st.span,
                                    "the state order must list exactly the inner and outer states",
                                )
                                .label("not a permutation of inner ++ outer"),
                            );
                            return None;
                        }
                        perm
                    }
                };
                let whole_desc = format!(
                    "all states {}",
                    state_list(
                        &inner
                            .iter()
                            .chain(outer.iter())
                            .cloned()
                            .collect::<Vec<_>>()
                    )
                );
                let aw = self.take_sized(&mats, "A_w", nw, nw, &whole_desc, &here, s.name.span);
                let bw = self.take_sized(
                    &mats,
                    "B_w",
                    nw,
                    m,
                    &format!("all states by {input_desc}"),
                    &here,
                    s.name.span,
                );
                let (Some(aw), Some(bw)) = (aw, bw) else {
                    return None;
                };
                let aw = DMatrix::from_fn(nw, nw, |i, j| aw[(perm[i], perm[j])]);
                let bw = DMatrix::from_fn(nw, m, |i, j| bw[(perm[i], j)]);
                let span_b = mats["B_w"].1;
                for i in n_p..nw {
                    for j in 0..m {
                        if bw[(i, j)] != 0.0 {
                            self.push(
                                e(
                                    "hac::partition",
                                    span_b,
                                    format!(
                                        "`B_w` drives outer state `{}` from input `{}` ({})",
                                        outer[i - n_p].name,
                                        inputs[j].name,
                                        bw[(i, j)]
                                    ),
                                )
                                .label("must be zero in the outer rows")
                                .help("in (1.2) inputs enter only the inner-loop dynamics"),
                            );
                        }
                    }
                }
                a_p = Some(aw.view((0, 0), (n_p, n_p)).into_owned());
                b_p = Some(bw.view((0, 0), (n_p, m)).into_owned());
                if has_outer {
                    b_gd = Some(aw.view((0, n_p), (n_p, n_g)).into_owned());
                    b_gp = Some(aw.view((n_p, 0), (n_g, n_p)).into_owned());
                    a_g = Some(aw.view((n_p, n_p), (n_g, n_g)).into_owned());
                }
                if let Some((cw, sp)) = mats.get("C_w") {
                    if cw.ncols() != nw {
                        self.push(
                            e(
                                "hac::shape",
                                *sp,
                                format!(
                                    "`C_w` must have {nw} columns ({whole_desc}), found {}",
                                    shape(cw)
                                ),
                            )
                            .label(format!("this is {}", shape(cw))),
                        );
                        return None;
                    }
                    for r in 0..cw.nrows() {
                        let row = DMatrix::from_fn(1, nw, |_, j| cw[(r, perm[j])]);
                        match side_of(&row) {
                            Some(Some(lp)) => c_w_rows.push((row, lp)),
                            Some(None) => self.push(
                                e("hac::shape", *sp, format!("row {} of `C_w` is zero", r + 1))
                                    .label("zero row"),
                            ),
                            None => self.push(
                                e(
                                    "hac::partition",
                                    *sp,
                                    format!("row {} of `C_w` mixes inner and outer states", r + 1),
                                )
                                .label("not of the form (1.2)"),
                            ),
                        }
                    }
                    if !lists[0][0].is_empty() || !lists[0][1].is_empty() {
                        self.push(
                            e(
                                "hac::duplicate",
                                *sp,
                                "measured outputs are given twice: by `C_w` and by `measure`",
                            )
                            .label("C_w")
                            .help("keep one of them"),
                        );
                    }
                }
            }
            PlantForm::Partition => {
                a_p = self.take_sized(&mats, "A_p", n_p, n_p, &inner_desc, &here, s.name.span);
                b_p = self.take_sized(
                    &mats,
                    "B_p",
                    n_p,
                    m,
                    &format!("{inner_desc} by {input_desc}"),
                    &here,
                    s.name.span,
                );
                if has_outer {
                    a_g = self.take_sized(&mats, "A_g", n_g, n_g, &outer_desc, &here, s.name.span);
                    b_gp = self.take_sized(
                        &mats,
                        "B_gp",
                        n_g,
                        n_p,
                        &format!("{outer_desc} by {inner_desc}"),
                        &here,
                        s.name.span,
                    );
                    b_gd = self.take_sized(
                        &mats,
                        "B_gd",
                        n_p,
                        n_g,
                        &format!("{inner_desc} by {outer_desc}"),
                        &here,
                        s.name.span,
                    );
                } else {
                    for k in ["A_g", "B_gp", "B_gd", "C_g", "C_gz"] {
                        if let Some((_, sp)) = mats.get(k) {
                            self.push(
                                e(
                                    "hac::partition",
                                    *sp,
                                    format!("`{k}` is given but {here} has no outer states"),
                                )
                                .label("outer-loop matrix")
                                .help("declare them with `states inner [...] outer [...]`"),
                            );
                        }
                    }
                }
            }
        }

        // Output matrices per loop: names and rows.
        let states_of = |lp: Loop| -> Vec<String> {
            let v = if lp == Loop::Inner { &inner } else { &outer };
            v.iter().map(|s| s.name.clone()).collect()
        };
        let outputs = |lp: Loop,
                       which: usize,
                       key: &str,
                       prefix: &str,
                       l: &mut Self|
         -> Option<(Vec<String>, Mat)> {
            let (k, off, len) = if lp == Loop::Inner {
                (0, 0, n_p)
            } else {
                (1, n_p, n_g)
            };
            let mut names = Vec::new();
            let mut rows: Vec<Mat> = Vec::new();
            for (n, r, _) in &lists[which][k] {
                names.push(n.clone());
                rows.push(r.view((0, off), (1, len)).into_owned());
            }
            if which == 0 {
                for (r, rl) in &c_w_rows {
                    if *rl == lp {
                        let row = r.view((0, off), (1, len)).into_owned();
                        names.push(row_name(&row, states_of(lp), prefix, names.len() + 1));
                        rows.push(row);
                    }
                }
            }
            if let Some((mat, sp)) = mats.get(key) {
                if !names.is_empty() {
                    l.push(
                        e(
                            "hac::duplicate",
                            *sp,
                            format!(
                                "`{key}` repeats outputs already given by `{}`",
                                if which == 0 { "measure" } else { "regulate" }
                            ),
                        )
                        .label("given twice")
                        .help("keep the matrix or the names, not both"),
                    );
                    return None;
                }
                if mat.ncols() != len || mat.nrows() == 0 {
                    let desc = if lp == Loop::Inner {
                        &inner_desc
                    } else {
                        &outer_desc
                    };
                    l.push(
                        e(
                            "hac::shape",
                            *sp,
                            format!(
                                "`{key}` must have {len} columns ({desc}), found {}",
                                shape(mat)
                            ),
                        )
                        .label(format!("this is {}", shape(mat))),
                    );
                    return None;
                }
                let names = (0..mat.nrows())
                    .map(|i| row_name(&mat.rows(i, 1).into_owned(), states_of(lp), prefix, i + 1))
                    .collect();
                return Some((names, mat.clone()));
            }
            let mut mat = DMatrix::zeros(rows.len(), len);
            for (i, r) in rows.iter().enumerate() {
                mat.row_mut(i).copy_from(&r.row(0));
            }
            Some((names, mat))
        };
        let yp = outputs(Loop::Inner, 0, "C_p", "y", self);
        let zp = outputs(Loop::Inner, 1, "C_pz", "z", self);
        let (yg, zg) = if has_outer {
            (
                outputs(Loop::Outer, 0, "C_g", "yg", self),
                outputs(Loop::Outer, 1, "C_gz", "zg", self),
            )
        } else {
            for list in &lists {
                if let Some((n, _, sp)) = list[1].first() {
                    self.push(
                        e(
                            "hac::partition",
                            *sp,
                            format!("`{n}` is an outer output but {here} has no outer states"),
                        )
                        .label("outer output"),
                    );
                }
            }
            (
                Some((vec![], DMatrix::zeros(0, 0))),
                Some((vec![], DMatrix::zeros(0, 0))),
            )
        };
        let (
            Some((y_names, c_p)),
            Some((z_names, c_pz)),
            Some((yg_names, c_g)),
            Some((zg_names, c_gz)),
        ) = (yp, zp, yg, zg)
        else {
            return None;
        };
        // A misspelt output name would otherwise also be reported as a missing output.
        let output_failed = self.errors.len() > before_outputs;
        let what_missing = |what: &str, how: &str| {
            e("hac::missing", s.name.span, format!("{here} has no {what}"))
                .label(format!("no {what}"))
                .help(how.to_string())
        };
        let missing = [
            (
                c_p.nrows() == 0,
                "inner measured output",
                "add `measure NAME` with an inner state or output, or `C_p`",
            ),
            (
                c_pz.nrows() == 0,
                "inner regulated output",
                "add `regulate NAME` with an inner state or output, or `C_pz`",
            ),
            (
                has_outer && c_g.nrows() == 0,
                "outer measured output",
                "add `measure NAME` with an outer state or output, or `C_g`",
            ),
            (
                has_outer && c_gz.nrows() == 0,
                "outer regulated output",
                "add `regulate NAME` with an outer state or output, or `C_gz`",
            ),
        ];
        for (absent, what, how) in missing {
            if absent && !output_failed {
                self.push(what_missing(what, how));
            }
        }
        let n_e = c_pz.nrows();
        if n_e > m {
            self.push(
                e(
                    "hac::shape",
                    s.name.span,
                    format!("{here} regulates {n_e} inner outputs with {m} inputs"),
                )
                .label("too many regulated outputs")
                .help("(1.2) requires n_ep <= m: no more regulated outputs than inputs"),
            );
        }
        let d_pz = match mats.get("D_pz") {
            Some((mat, sp)) => {
                if mat.shape() != (n_e, m) && !(mat.len() == 1 && mat[(0, 0)] == 0.0) {
                    self.push(e("hac::shape", *sp, format!("`D_pz` must be {n_e}x{m} (regulated inner outputs by {input_desc}), found {}", shape(mat))).label(format!("this is {}", shape(mat))));
                    return None;
                }
                if mat.shape() == (n_e, m) {
                    mat.clone()
                } else {
                    DMatrix::zeros(n_e, m)
                }
            }
            None => DMatrix::zeros(n_e, m),
        };
        let (Some(a_p), Some(b_p)) = (a_p, b_p) else {
            return None;
        };
        let outer_plant = if has_outer {
            let (Some(a_g), Some(b_gp), Some(b_gd)) = (a_g, b_gp, b_gd) else {
                return None;
            };
            Some(OuterPlant {
                a_g,
                b_gp,
                b_gd,
                c_g,
                c_gz,
            })
        } else {
            None
        };
        let plant = Plant {
            a_p,
            b_p,
            c_p,
            c_pz,
            d_pz,
            outer: outer_plant,
        };
        let actuators = self.actuators(s, inp, &inputs, &here);
        let mut sub = Subsystem {
            name: name.clone(),
            span: s.span,
            name_span: s.name.span,
            inner_states: inner,
            outer_states: outer,
            inputs,
            measured: y_names,
            regulated: z_names,
            outer_measured: yg_names,
            outer_regulated: zg_names,
            form,
            plant,
            design: Design {
                rate_hz: 0.0,
                sign_lambda: vec![],
                psi_max: 0.0,
                inner: InnerDesign {
                    q: DMatrix::zeros(0, 0),
                    r: DMatrix::zeros(0, 0),
                    x: XChoice::Auto,
                    objective: Objective::MinNorm,
                    remark6: Remark6::Report,
                    gamma: DMatrix::zeros(0, 0),
                    projection: ProjectionChoice::Off,
                    projection_tolerance: 0.1,
                    saturation: Saturation::Ignore,
                },
                outer: None,
                lambda_range: None,
            },
            limiters: Vec::new(),
            actuators,
            given: given.iter().map(|g| g.key.to_string()).collect(),
        };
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
                let design = self.design(d, &sub, &here)?;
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
        for it in &s.items {
            if let I::Limiter(lb) = it {
                if let Some(lim) = self.limiter(lb, &sub, &here) {
                    if sub.limiters.iter().any(|x| x.name == lim.name) {
                        let sp = lb.name.as_ref().map_or(lb.span, |n| n.span);
                        self.push(
                            e(
                                "hac::duplicate",
                                sp,
                                format!("{here} has two limiters named `{}`", lim.name),
                            )
                            .label("same name")
                            .help("name each limiter: `limiter beta { ... }`"),
                        );
                        continue;
                    }
                    sub.limiters.push(lim);
                }
            }
        }
        Some(sub)
    }

    #[allow(clippy::too_many_arguments)]
    fn take_sized(
        &mut self,
        mats: &HashMap<&str, (Mat, Span)>,
        key: &str,
        r: usize,
        c: usize,
        role: &str,
        here: &str,
        at: Span,
    ) -> Option<Mat> {
        match mats.get(key) {
            Some((m, sp)) => {
                if m.shape() == (r, c) {
                    Some(m.clone())
                } else {
                    self.push(
                        e(
                            "hac::shape",
                            *sp,
                            format!("`{key}` must be {r}x{c} ({role}), found {}", shape(m)),
                        )
                        .label(format!("this is {}", shape(m))),
                    );
                    None
                }
            }
            None if self.given_keys.contains(&key) || self.misspelt_key => None,
            None => {
                {
                    let help = if key == "B_gd" {
                        format!("write `B_gd = zeros({r}, {c})` if the kinematics truly do not couple into the dynamics (THESIS-NOTES B)")
                    } else {
                        format!("add `{key} = [...]` ({r}x{c})")
                    };
                    self.push(
                        e(
                            "hac::missing",
                            at,
                            format!("{here} is missing `{key}` ({r}x{c}, {role})"),
                        )
                        .label("required")
                        .help(help),
                    );
                }
                None
            }
        }
    }

    fn design(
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

    fn limiter(&mut self, lb: &ast::LimiterBlock, sub: &Subsystem, here: &str) -> Option<Limiter> {
        let name = lb
            .name
            .as_ref()
            .map_or("default".to_string(), |n| n.name.clone());
        let dims = sub.dims();
        let (Some(n_g), Some(n_eg)) = (dims.n_g, dims.n_eg) else {
            self.push(
                e(
                    "hac::partition",
                    lb.span,
                    format!("{here} has a limiter but no outer loop"),
                )
                .label("limiter")
                .help("the state limiter of Sec. 3.6 acts through the outer-loop reference model"),
            );
            return None;
        };
        let nbar = dims.n + n_g + n_eg;
        let gs = self.keyed(
            &lb.settings,
            &["Q_bar", "k_r", "R_lim"],
            "a `limiter` block",
        );
        let (mut q_bar, mut k_r, mut r_lim) = (Some(Choice::Auto), None, None);
        for g in &gs {
            if g.key == "Q_bar" && matches!(g.setting.value, Value::Auto(_)) {
                continue;
            }
            let Some(x) = self.expr_of(g.setting) else {
                continue;
            };
            let ne = dims.n_e;
            match g.key {
                "Q_bar" => {
                    q_bar = self
                        .sized(
                            x,
                            "Q_bar",
                            nbar,
                            nbar,
                            "the reference-model state of (3.13)",
                            true,
                        )
                        .map(Choice::Given)
                }
                "k_r" => {
                    // (3.91)-(3.92): B_bar k_r adds to B_bar_m, so k_r maps outer commands
                    // to inner ones (n_e x n_eg), and R_lim weights K_lim's n_eg rows.
                    k_r = self.sized(
                        x,
                        "k_r",
                        ne,
                        n_eg,
                        "inner regulated outputs by outer regulated outputs",
                        ne == n_eg,
                    )
                }
                _ => {
                    let v = self.sized(
                        x,
                        "R_lim",
                        n_eg,
                        n_eg,
                        "one row and column per outer regulated output",
                        true,
                    );
                    r_lim = self.definite(v, x, "R_lim", false)
                }
            }
        }
        for (k, present) in [("k_r", k_r.is_some()), ("R_lim", r_lim.is_some())] {
            if !present && !gs.iter().any(|g| g.key == k) {
                self.push(
                    e(
                        "hac::missing",
                        lb.span,
                        format!("limiter `{name}` of {here} has no `{k}`"),
                    )
                    .label("limiter")
                    .help(format!("add `{k} = ...` ((3.91)-(3.92))")),
                );
            }
        }
        let mut limits = Vec::new();
        for lm in &lb.limits {
            let Some(index) = sub.state_index(&lm.state.name) else {
                let cands: Vec<&str> = sub
                    .inner_states
                    .iter()
                    .chain(sub.outer_states.iter())
                    .map(|s| s.name.as_str())
                    .collect();
                let mut err = e(
                    "hac::unknown-name",
                    lm.state.span,
                    format!("`{}` is not a state of {here}", lm.state.name),
                )
                .label("unknown state");
                err = err.help(
                    suggest(&lm.state.name, cands.iter().copied())
                        .unwrap_or_else(|| format!("states are: {}", list(&cands))),
                );
                self.push(err);
                continue;
            };
            let (Some(a), Some(b)) = (
                self.positive(&lm.inside, "`inside`", None),
                self.positive(&lm.outside, "`outside`", None),
            ) else {
                continue;
            };
            if a >= b {
                self.push(
                    e(
                        "hac::range",
                        lm.span,
                        format!(
                            "limit on `{}`: `inside` ({a}) must be smaller than `outside` ({b})",
                            lm.state.name
                        ),
                    )
                    .label("empty annulus")
                    .help("gamma ramps from 0 at `inside` to 1 at `outside`"),
                );
                continue;
            }
            limits.push(LimitSet {
                state: lm.state.name.clone(),
                index,
                inside: a,
                outside: b,
            });
        }
        if lb.limits.is_empty() {
            self.push(
                e(
                    "hac::missing",
                    lb.span,
                    format!("limiter `{name}` of {here} limits nothing"),
                )
                .label("no `limit`")
                .help("add `limit STATE: inside A, outside B`"),
            );
        }
        Some(Limiter {
            name,
            q_bar: q_bar?,
            k_r: k_r?,
            r_lim: r_lim?,
            limits,
        })
    }

    /// One [`Actuator`] per input, in input order, from the subsystem's `actuator` blocks.
    fn actuators(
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
                err = err.help(
                    suggest(&b.input.name, names.iter().copied())
                        .unwrap_or_else(|| format!("inputs are: {}", list(&names))),
                );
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
    fn actuator_scalar(&mut self, x: &Expr, what: &str) -> Option<(f64, Option<Dim>)> {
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
    fn actuator_dim(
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

    /// `actuator NAME { min max rate bandwidth damping absolute }` for input `k`.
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
        let [min, max] = bounds;
        let mut rate = f64::INFINITY;
        if let Some(st) = get("rate") {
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
        }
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
        let model = match (bandwidth, damping) {
            (Some(bandwidth), Some(damping)) => ActuatorModel::SecondOrder { bandwidth, damping },
            (Some(bandwidth), None) => ActuatorModel::FirstOrder { bandwidth },
            _ => ActuatorModel::Ideal,
        };
        Some(Actuator {
            input: name.to_string(),
            span: b.span,
            min: min.map_or(f64::NEG_INFINITY, |m| m.0),
            max: max.map_or(f64::INFINITY, |m| m.0),
            rate,
            model,
        })
    }

    /// `min < trim < max` (strictly), or a located error at the bound that fails.
    fn contains_trim(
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
    fn resolve_trims(&mut self, spec: &mut Spec) {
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

    fn vehicle(&mut self, v: &ast::Vehicle) -> Vehicle {
        self.env.push();
        let mut values: Vec<(String, Mat)> = Vec::new();
        let mut key_spans: Vec<Span> = Vec::new();
        let mut seen: HashMap<String, Span> = HashMap::new();
        let mut put = |l: &mut Self, key: String, s: &Setting| {
            if let Some(prev) = seen.get(&key) {
                let (line, _) = crate::diag::line_col(l.src, prev.start);
                l.push(
                    e(
                        "hac::duplicate",
                        s.key.span,
                        format!("`{key}` is set twice"),
                    )
                    .label(format!("first set on line {line}")),
                );
                return;
            }
            seen.insert(key.clone(), s.key.span);
            match l.expr_of(s).and_then(|x| l.eval(x)) {
                Some(val) => {
                    values.push((key, val.m));
                    key_spans.push(s.key.span);
                }
                None => l.vehicle_failed.push(key),
            }
        };
        for it in &v.items {
            match it {
                ast::VehicleItem::Param(p) => {
                    self.param(p);
                }
                ast::VehicleItem::Setting(s) => put(self, s.key.name.clone(), s),
                ast::VehicleItem::Block(b) => {
                    for s in &b.settings {
                        put(self, format!("{}.{}", b.name.name, s.key.name), s);
                    }
                }
            }
        }
        self.env.pop();
        Vehicle {
            name: v.name.name.clone(),
            span: v.name.span,
            values,
            key_spans,
        }
    }

    fn scenario(&mut self, s: &ast::Scenario, spec: &Spec) -> Option<Scenario> {
        self.env.push();
        let r = self.scenario_inner(s, spec);
        self.env.pop();
        r
    }

    fn find_state(&mut self, id: &ast::Ident, spec: &Spec) -> Option<Target> {
        for (k, sub) in spec.subsystems.iter().enumerate() {
            if let Some(index) = sub.state_index(&id.name) {
                return Some(Target {
                    subsystem: k,
                    name: id.name.clone(),
                    index,
                });
            }
        }
        let cands: Vec<&str> = spec
            .subsystems
            .iter()
            .flat_map(|s| s.inner_states.iter().chain(s.outer_states.iter()))
            .map(|s| s.name.as_str())
            .collect();
        let mut err = e(
            "hac::unknown-name",
            id.span,
            format!("`{}` is not a state of any subsystem", id.name),
        )
        .label("unknown state");
        err = err.help(
            suggest(&id.name, cands.iter().copied())
                .unwrap_or_else(|| format!("states are: {}", list(&cands))),
        );
        self.push(err);
        None
    }

    /// Records a per-state scenario value (`bound`, `initial`), once per state.
    fn per_state(
        &mut self,
        list: &mut Vec<(Target, f64)>,
        state: &ast::Ident,
        value: Option<f64>,
        spec: &Spec,
        verb: &str,
    ) {
        let (Some(tg), Some(v)) = (self.find_state(state, spec), value) else {
            return;
        };
        if list.iter().any(|(t, _)| t.name == tg.name) {
            self.push(
                e(
                    "hac::duplicate",
                    state.span,
                    format!("`{}` is {verb} twice", state.name),
                )
                .label("given again"),
            );
        } else {
            list.push((tg, v));
        }
    }

    fn find_subsystem(&mut self, id: &ast::Ident, spec: &Spec) -> Option<usize> {
        if let Some(k) = spec.subsystems.iter().position(|s| s.name == id.name) {
            return Some(k);
        }
        let cands: Vec<&str> = spec.subsystems.iter().map(|s| s.name.as_str()).collect();
        let mut err = e(
            "hac::unknown-name",
            id.span,
            format!("no subsystem named `{}`", id.name),
        )
        .label("unknown subsystem");
        err = err.help(
            suggest(&id.name, cands.iter().copied())
                .unwrap_or_else(|| format!("subsystems are: {}", list(&cands))),
        );
        self.push(err);
        None
    }

    fn scenario_inner(&mut self, s: &ast::Scenario, spec: &Spec) -> Option<Scenario> {
        use ast::ScenItem as I;
        let before = self.errors.len();
        let here = format!("scenario `{}`", s.name.name);
        for it in &s.items {
            if let I::Param(p) = it {
                self.param(p);
            }
        }
        let settings: Vec<&Setting> = s.items.iter().filter_map(I::setting).collect();
        let gs = self.keyed(
            settings.iter().copied(),
            &[
                "duration",
                "model",
                "integrator",
                "substeps",
                "adaptation",
                "robust",
                "limiter",
            ],
            &here,
        );
        let (mut duration, mut model, mut substeps, mut adaptation) =
            (None, Model::Linear, 1usize, false);
        let mut robust = true;
        let mut limiter_setting: Option<&Setting> = None;
        let mut duration_span = s.name.span;
        for g in &gs {
            match g.key {
                "duration" => {
                    if let Some(x) = self.expr_of(g.setting) {
                        duration = self.positive(x, "`duration`", Some(Dim::TIME));
                        duration_span = x.span;
                    }
                }
                "model" => {
                    if let Some(w) = self.word(g.setting, &["linear", "uncoupled", "nonlinear"]) {
                        model = match w {
                            "linear" => Model::Linear,
                            "uncoupled" => Model::Uncoupled,
                            _ => Model::Nonlinear,
                        };
                        if model == Model::Nonlinear && spec.vehicle.is_none() {
                            self.push(
                                e("hac::missing", g.setting.value.span(), format!("{here} uses the nonlinear model but the spec has no `vehicle` block"))
                                    .label("no vehicle data")
                                    .help("add `vehicle NAME { ... }` with the evaluation model's data, or use `model = linear`"),
                            );
                        }
                    }
                }
                "integrator" => {
                    self.word(g.setting, &["rk4"]);
                }
                "substeps" => {
                    if let Some(x) = self.expr_of(g.setting) {
                        if let Some(v) = self.positive(x, "`substeps`", Some(Dim::NONE)) {
                            if v.fract() != 0.0 || v > 1e6 {
                                self.push(e("hac::range", x.span, format!("`substeps` must be a whole number from 1 to 1000000, found {}", crate::diag::num(v))).label("not a whole number"));
                            } else {
                                substeps = v as usize;
                            }
                        }
                    }
                }
                "adaptation" => adaptation = self.word(g.setting, &["on", "off"]) == Some("on"),
                "robust" => robust = self.word(g.setting, &["on", "off"]) != Some("off"),
                _ => limiter_setting = Some(g.setting),
            }
        }
        if duration.is_none() && !gs.iter().any(|g| g.key == "duration") {
            self.push(
                e(
                    "hac::missing",
                    s.name.span,
                    format!("{here} has no `duration`"),
                )
                .label("scenario")
                .help("add `duration = 30 s`"),
            );
        }
        // The cost of a run, known before it starts: plant steps = duration * rate * substeps.
        let rate = spec
            .subsystems
            .iter()
            .map(|sub| sub.design.rate_hz)
            .fold(0.0, f64::max);
        if let Some(d) = duration {
            let steps = d * rate * substeps as f64;
            if steps > MAX_PLANT_STEPS {
                self.push(
                    e(
                        "hac::cost",
                        duration_span,
                        format!(
                            "{here} would take {steps:.3e} plant steps ({d} s at {rate} Hz, \
                             {substeps} substep(s)), more than the limit of {MAX_PLANT_STEPS:e}"
                        ),
                    )
                    .label("too long for this rate")
                    .help("shorten the scenario or lower the rate or the substeps"),
                );
            }
        }
        let duration_v = duration.unwrap_or(f64::INFINITY);
        let single = (spec.subsystems.len() == 1).then_some(0usize);

        // The limiter selected at t = 0.
        let mut limiter: Option<(usize, String)> = None;
        if let Some(ls) = limiter_setting {
            let word = match &ls.value {
                Value::Expr(Expr {
                    kind: ExprKind::Name(n),
                    span,
                }) => Some((n.clone(), *span)),
                v => {
                    self.push(
                        e(
                            "hac::word",
                            v.span(),
                            "`limiter` must be `off`, `on` or a limiter's name",
                        )
                        .label("not a limiter"),
                    );
                    None
                }
            };
            if let Some((w, sp)) = word {
                let all: Vec<(usize, &str)> = spec
                    .subsystems
                    .iter()
                    .enumerate()
                    .flat_map(|(k, s)| s.limiters.iter().map(move |l| (k, l.name.as_str())))
                    .collect();
                match w.as_str() {
                    "off" => {}
                    "on" => match all.as_slice() {
                        [(k, n)] => limiter = Some((*k, n.to_string())),
                        [] => self.push(
                            e(
                                "hac::missing",
                                sp,
                                format!("{here} turns a limiter on but no subsystem has one"),
                            )
                            .label("no limiter")
                            .help("add `limiter { ... }` to a subsystem"),
                        ),
                        _ => self.push(
                            e(
                                "hac::ambiguous",
                                sp,
                                "`limiter = on` is ambiguous: the spec has several limiters",
                            )
                            .label("which one?")
                            .help(format!(
                                "name one: {}",
                                list(&all.iter().map(|x| x.1).collect::<Vec<_>>())
                            )),
                        ),
                    },
                    name => match all
                        .iter()
                        .filter(|x| x.1 == name)
                        .collect::<Vec<_>>()
                        .as_slice()
                    {
                        [(k, n)] => limiter = Some((*k, n.to_string())),
                        [] => {
                            let mut names: Vec<&str> = all.iter().map(|x| x.1).collect();
                            names.extend(["on", "off"]);
                            let mut err = e(
                                "hac::unknown-name",
                                sp,
                                format!("no limiter named `{name}`"),
                            )
                            .label("unknown limiter");
                            err = err.help(
                                suggest(name, names.iter().copied())
                                    .unwrap_or_else(|| format!("use one of: {}", list(&names))),
                            );
                            self.push(err);
                        }
                        _ => self.push(
                            e(
                                "hac::ambiguous",
                                sp,
                                format!("two subsystems have a limiter named `{name}`"),
                            )
                            .label("ambiguous"),
                        ),
                    },
                }
            }
        }

        // Commands.
        let mut commands: Vec<Command> = Vec::new();
        for it in &s.items {
            let I::Command {
                target,
                value,
                span,
            } = it
            else {
                continue;
            };
            let mut found = Vec::new();
            for (k, sub) in spec.subsystems.iter().enumerate() {
                if let Some(i) = sub.regulated.iter().position(|n| *n == target.name) {
                    found.push((k, Loop::Inner, i));
                }
                if let Some(i) = sub.outer_regulated.iter().position(|n| *n == target.name) {
                    found.push((k, Loop::Outer, i));
                }
            }
            let (k, lp, i) = match found.as_slice() {
                [one] => *one,
                [] => {
                    let cands: Vec<&str> = spec
                        .subsystems
                        .iter()
                        .flat_map(|s| s.regulated.iter().chain(s.outer_regulated.iter()))
                        .map(|s| s.as_str())
                        .collect();
                    let mut err = e(
                        "hac::unknown-name",
                        target.span,
                        format!("`{}` is not a regulated output", target.name),
                    )
                    .label("cannot be commanded");
                    err = err.help(
                        suggest(&target.name, cands.iter().copied())
                            .unwrap_or_else(|| format!("regulated outputs are: {}", list(&cands))),
                    );
                    self.push(err);
                    continue;
                }
                _ => {
                    self.push(
                        e(
                            "hac::ambiguous",
                            target.span,
                            format!(
                                "`{}` is a regulated output of several subsystems",
                                target.name
                            ),
                        )
                        .label("ambiguous"),
                    );
                    continue;
                }
            };
            if commands.iter().any(|c| c.name == target.name) {
                self.push(
                    e(
                        "hac::duplicate",
                        *span,
                        format!("`{}` is commanded twice", target.name),
                    )
                    .label("second command"),
                );
                continue;
            }
            if let Some(c) = commands.iter().find(|c| c.subsystem == k && c.loop_ != lp) {
                self.push(
                    e("hac::conflict", *span, format!("`{}` and `{}` of subsystem `{}` are both commanded", target.name, c.name, spec.subsystems[k].name))
                        .label("inner and outer commands")
                        .help("commanding an inner regulated output opens that subsystem's outer loop; command one loop"),
                );
                continue;
            }
            if let Some(signal) = self.generator(value) {
                commands.push(Command {
                    subsystem: k,
                    loop_: lp,
                    output: i,
                    name: target.name.clone(),
                    signal,
                });
            }
        }

        // A limiter needs its subsystem's outer loop, which an inner command opens.
        if let (Some((k, name)), Some(ls)) = (&limiter, limiter_setting) {
            if let Some(c) = commands
                .iter()
                .find(|c| c.subsystem == *k && c.loop_ == Loop::Inner)
            {
                self.push(
                    e(
                        "hac::conflict",
                        ls.value.span(),
                        format!(
                            "limiter `{name}` needs the outer loop of subsystem `{}`, but `{}` commands its inner loop, which opens it",
                            spec.subsystems[*k].name, c.name
                        ),
                    )
                    .label("limiter with the outer loop open")
                    .help("command an outer regulated output, or remove the limiter"),
                );
            }
        }

        // Events.
        let mut events = Vec::new();
        for it in &s.items {
            let I::Event { time, actions, .. } = it else {
                continue;
            };
            let Some(t) = self.scalar_of(time, "an event time", Some(Dim::TIME)) else {
                continue;
            };
            if t < 0.0 || t > duration_v {
                self.push(
                    e(
                        "hac::range",
                        time.span,
                        format!("event at {t} s lies outside the scenario (0 to {duration_v} s)"),
                    )
                    .label("outside the run"),
                );
                continue;
            }
            for a in actions {
                if let Some(act) = self.action(a, spec, model, single, &here) {
                    events.push(Event {
                        time: t,
                        action: act,
                    });
                }
            }
        }
        events.sort_by(|a, b| a.time.total_cmp(&b.time));

        // Expectations, bounds, initial conditions.
        let mut expect = Expect::Completes;
        let mut expect_seen = false;
        let mut bounds = Vec::new();
        let mut initial = Vec::new();
        for it in &s.items {
            match it {
                I::ExpectDiverges { span, .. } | I::ExpectCompletes(span) if expect_seen => {
                    self.push(
                        e(
                            "hac::duplicate",
                            *span,
                            format!("{here} states its expectation twice"),
                        )
                        .label("second `expect`"),
                    );
                }
                I::ExpectDiverges { before, .. } => {
                    expect_seen = true;
                    let b = match before {
                        Some(x) => match self.positive(x, "`before`", Some(Dim::TIME)) {
                            Some(v) if v <= duration_v => Some(v),
                            Some(v) => {
                                self.push(e("hac::range", x.span, format!("`before {v} s` is after the end of the scenario ({duration_v} s)")).label("after the end"));
                                None
                            }
                            None => None,
                        },
                        None => None,
                    };
                    expect = Expect::Diverges { before: b };
                }
                I::ExpectCompletes(_) => expect_seen = true,
                I::Bound { state, value, .. } => {
                    let v = self.positive(value, "a bound", None);
                    self.per_state(&mut bounds, state, v, spec, "bounded");
                }
                I::Initial { state, value, .. } => {
                    let v = self.scalar_of(value, "an initial value", None);
                    self.per_state(&mut initial, state, v, spec, "initialised");
                }
                _ => {}
            }
        }
        if self.errors.len() > before {
            return None;
        }
        Some(Scenario {
            name: s.name.name.clone(),
            description: s.description.clone(),
            span: s.span,
            duration: duration?,
            model,
            substeps,
            adaptation,
            robust,
            limiter,
            commands,
            events,
            expect,
            bounds,
            initial,
        })
    }

    fn action(
        &mut self,
        a: &ast::Action,
        spec: &Spec,
        model: Model,
        single: Option<usize>,
        here: &str,
    ) -> Option<EventAction> {
        match a {
            ast::Action::Switch {
                what,
                on,
                subsystem,
                span,
            } => {
                let k = match subsystem {
                    Some(id) => Some(self.find_subsystem(id, spec)?),
                    None => None,
                };
                match what {
                    ast::SwitchKind::Adaptation => Some(EventAction::Adaptation {
                        on: *on,
                        subsystem: k,
                    }),
                    ast::SwitchKind::Limiter => {
                        let has = |i: usize| !spec.subsystems[i].limiters.is_empty();
                        let ok = match k {
                            Some(i) => has(i),
                            None => (0..spec.subsystems.len()).any(has),
                        };
                        if !ok {
                            self.push(
                                e(
                                    "hac::missing",
                                    *span,
                                    format!(
                                        "{here} switches a limiter but {} no limiter",
                                        if k.is_some() {
                                            "that subsystem has"
                                        } else {
                                            "the spec has"
                                        }
                                    ),
                                )
                                .label("no limiter"),
                            );
                            return None;
                        }
                        Some(EventAction::Limiter {
                            on: *on,
                            subsystem: k,
                        })
                    }
                }
            }
            ast::Action::Uncertainty {
                subsystem,
                settings,
                span,
            } => {
                if settings.is_empty() {
                    self.push(
                        e("hac::missing", *span, "this `uncertainty` sets nothing")
                            .label("empty block"),
                    );
                    return None;
                }
                match model {
                    Model::Nonlinear => {
                        if let Some(id) = subsystem {
                            self.push(
                                e("hac::conflict", id.span, "nonlinear-model uncertainty is physical and applies to the whole vehicle")
                                    .label("remove the subsystem name"),
                            );
                            return None;
                        }
                        let gs = self.keyed(
                            settings,
                            &[
                                "surface_effectiveness",
                                "cg_shift_aft",
                                "roll_moment_scale",
                                "cl_beta_scale",
                            ],
                            "a nonlinear-model `uncertainty`",
                        );
                        let mut u = PhysicalUncertainty::default();
                        for g in &gs {
                            let Some(x) = self.expr_of(g.setting) else {
                                continue;
                            };
                            match g.key {
                                "cg_shift_aft" => {
                                    u.cg_shift_aft =
                                        self.scalar_of(x, "`cg_shift_aft`", Some(Dim::LENGTH))
                                }
                                k => {
                                    let v = self.positive(x, &format!("`{k}`"), Some(Dim::NONE));
                                    match k {
                                        "surface_effectiveness" => u.surface_effectiveness = v,
                                        "roll_moment_scale" => u.roll_moment_scale = v,
                                        _ => u.cl_beta_scale = v,
                                    }
                                }
                            }
                        }
                        Some(EventAction::PhysicalUncertainty(u))
                    }
                    Model::Linear | Model::Uncoupled => {
                        let k = match subsystem {
                            Some(id) => self.find_subsystem(id, spec)?,
                            None => {
                                match single {
                                    Some(k) => k,
                                    None => {
                                        self.push(
                                        e("hac::ambiguous", *span, "which subsystem does this uncertainty act on?")
                                            .label("no subsystem named")
                                            .help(format!("write `uncertainty NAME {{ ... }}` with one of: {}", list(&spec.subsystems.iter().map(|s| s.name.as_str()).collect::<Vec<_>>()))),
                                    );
                                        return None;
                                    }
                                }
                            }
                        };
                        let sub = &spec.subsystems[k];
                        let (n_p, m) = (sub.plant.b_p.nrows(), sub.plant.b_p.ncols());
                        let gs = self.keyed(
                            settings,
                            &["Lambda", "Psi_p"],
                            "a linear-model `uncertainty`",
                        );
                        let (mut lambda, mut psi) =
                            (Some(DMatrix::identity(m, m)), Some(DMatrix::zeros(n_p, m)));
                        for g in &gs {
                            let Some(x) = self.expr_of(g.setting) else {
                                continue;
                            };
                            if g.key == "Lambda" {
                                lambda = self.sized(
                                    x,
                                    "Lambda",
                                    m,
                                    m,
                                    "one row and column per input",
                                    true,
                                );
                            } else {
                                psi = self.sized(
                                    x,
                                    "Psi_p",
                                    n_p,
                                    m,
                                    "inner states by inputs, (1.6)",
                                    false,
                                );
                            }
                        }
                        Some(EventAction::LinearUncertainty {
                            subsystem: k,
                            lambda: lambda?,
                            psi_p: psi?,
                        })
                    }
                }
            }
        }
    }

    fn generator(&mut self, x: &Expr) -> Option<SignalGen> {
        let ExprKind::Call(name, args) = &x.kind else {
            self.push(
                e(
                    "hac::command",
                    x.span,
                    "a command must be a generator such as `step(1 deg)`",
                )
                .label("not a generator")
                .help("generators are: step, doublet, square, ramp, table"),
            );
            return None;
        };
        let known: &[(&str, &[&str])] = &[
            ("step", &["at"]),
            ("doublet", &["at", "width"]),
            ("square", &["period", "at", "offset"]),
            ("ramp", &["at", "until"]),
            ("table", &["times", "values"]),
        ];
        let Some((gname, named)) = known.iter().find(|(n, _)| *n == name.name) else {
            let mut err = e(
                "hac::command",
                name.span,
                format!("unknown command generator `{}`", name.name),
            )
            .label("not a generator");
            err = err.help(
                suggest(&name.name, known.iter().map(|k| k.0))
                    .unwrap_or_else(|| "generators are: step, doublet, square, ramp, table".into()),
            );
            self.push(err);
            return None;
        };
        let positional: Vec<&ast::Arg> = args.iter().filter(|a| a.name.is_none()).collect();
        let mut named_args: HashMap<&str, &Expr> = HashMap::new();
        for a in args.iter().filter(|a| a.name.is_some()) {
            let n = a.name.as_ref().expect("filtered");
            if !named.contains(&n.name.as_str()) {
                let mut err = e(
                    "hac::command",
                    n.span,
                    format!("`{gname}` has no argument `{}`", n.name),
                )
                .label("unknown argument");
                err = err.help(
                    suggest(&n.name, named.iter().copied())
                        .unwrap_or_else(|| format!("its named arguments are: {}", list(named))),
                );
                self.push(err);
                return None;
            }
            if named_args.insert(n.name.as_str(), &a.value).is_some() {
                self.push(
                    e(
                        "hac::duplicate",
                        n.span,
                        format!("argument `{}` is given twice", n.name),
                    )
                    .label("again"),
                );
                return None;
            }
        }
        let want_pos = if *gname == "table" { 0 } else { 1 };
        if positional.len() != want_pos {
            let msg = if want_pos == 1 {
                format!(
                    "`{gname}` takes one unnamed argument (the amplitude), found {}",
                    positional.len()
                )
            } else {
                format!("`table` takes only named arguments (`times = [...]`, `values = [...]`), found {} unnamed", positional.len())
            };
            self.push(e("hac::command", x.span, msg).label("arguments"));
            return None;
        }
        let time = |l: &mut Self, k: &str, default: Option<f64>| -> Option<Option<f64>> {
            match named_args.get(k) {
                Some(ex) => l
                    .scalar_of(ex, &format!("`{k}`"), Some(Dim::TIME))
                    .map(Some),
                None => Some(default),
            }
        };
        match *gname {
            "table" => {
                let (Some(tx), Some(vx)) = (named_args.get("times"), named_args.get("values"))
                else {
                    self.push(
                        e(
                            "hac::command",
                            x.span,
                            "`table` needs `times = [...]` and `values = [...]`",
                        )
                        .label("incomplete table"),
                    );
                    return None;
                };
                let (tv, vv) = (self.eval(tx)?, self.eval(vx)?);
                let (times, values): (Vec<f64>, Vec<f64>) = (
                    tv.m.iter().copied().collect(),
                    vv.m.iter().copied().collect(),
                );
                if times.len() != values.len() || times.is_empty() {
                    self.push(
                        e(
                            "hac::command",
                            x.span,
                            format!(
                                "`table` has {} times and {} values",
                                times.len(),
                                values.len()
                            ),
                        )
                        .label("lengths differ"),
                    );
                    return None;
                }
                if times.windows(2).any(|w| w[1] <= w[0]) {
                    self.push(
                        e(
                            "hac::command",
                            tx.span,
                            "`times` must be strictly increasing",
                        )
                        .label("not increasing"),
                    );
                    return None;
                }
                if tv.dim.is_some_and(|d| d != Dim::TIME) {
                    self.push(e("hac::unit", tx.span, "`times` must be times").label("wrong unit"));
                    return None;
                }
                Some(SignalGen::Table { times, values })
            }
            g => {
                let amp = self.scalar_of(&positional[0].value, "the amplitude", None)?;
                let at = time(self, "at", Some(0.0))?.unwrap_or(0.0);
                match g {
                    "step" => Some(SignalGen::Step { amplitude: amp, at }),
                    "doublet" => {
                        let width = time(self, "width", Some(1.0))?.unwrap_or(1.0);
                        if width <= 0.0 {
                            self.push(
                                e("hac::range", x.span, "`width` must be positive").label("width"),
                            );
                            return None;
                        }
                        Some(SignalGen::Doublet {
                            amplitude: amp,
                            at,
                            width,
                        })
                    }
                    "square" => {
                        let Some(period) = time(self, "period", None)? else {
                            self.push(
                                e("hac::command", x.span, "`square` needs `period = ...`")
                                    .label("no period"),
                            );
                            return None;
                        };
                        if period <= 0.0 {
                            self.push(
                                e("hac::range", x.span, "`period` must be positive")
                                    .label("period"),
                            );
                            return None;
                        }
                        let offset = match named_args.get("offset") {
                            Some(ex) => self.scalar_of(ex, "`offset`", None)?,
                            None => 0.0,
                        };
                        Some(SignalGen::Square {
                            amplitude: amp,
                            period,
                            at,
                            offset,
                        })
                    }
                    _ => {
                        let until = time(self, "until", None)?;
                        if until.is_some_and(|u| u <= at) {
                            self.push(
                                e("hac::range", x.span, "`until` must be after `at`")
                                    .label("empty ramp"),
                            );
                            return None;
                        }
                        Some(SignalGen::Ramp {
                            slope: amp,
                            at,
                            until,
                        })
                    }
                }
            }
        }
    }
}

/// A matrix-given output that picks out one state is named after it; others are numbered.
fn row_name(row: &Mat, states: Vec<String>, prefix: &str, k: usize) -> String {
    let nz: Vec<usize> = (0..row.ncols()).filter(|&j| row[(0, j)] != 0.0).collect();
    match nz.as_slice() {
        [j] if row[(0, *j)] == 1.0 => states[*j].clone(),
        _ => format!("{prefix}{k}"),
    }
}

fn list(items: &[&str]) -> String {
    items
        .iter()
        .map(|s| format!("`{s}`"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn dim_name(d: Dim) -> String {
    match d {
        Dim::TIME => "a time".into(),
        Dim::FREQUENCY => "a frequency".into(),
        Dim::LENGTH => "a length".into(),
        Dim::NONE => "dimensionless".into(),
        other => format!("of dimension {other}"),
    }
}
