//! Syntax tree to validated [`Spec`]: names resolved, expressions evaluated in base units, every
//! matrix checked against the declared states, inputs and outputs. Errors are collected rather
//! than returned at the first, so one run reports everything that is wrong.
//!
//! This module holds the `Lowerer`, the top level of a file and the evaluation helpers every part
//! shares; each part of a spec is lowered in its own module: the subsystem's plant (`plant`) and
//! outputs (`outputs`), its `design` knobs, `limiter` and `actuator` blocks, the `vehicle`, and
//! the `scenario`s with their command generators (`generator`).

mod actuator;
mod campaign;
mod design;
mod generator;
mod limiter;
mod outputs;
mod plant;
mod scenario;
mod sensor;
mod vehicle;

use std::collections::HashMap;

use nalgebra::DMatrix;

use crate::ast::{self, Expr, ExprKind, Setting, Span, Value};
use crate::diag::{suggest, SpecError};
use crate::eval::{shape, Env, Evaluator, NameHint, Val};
use crate::spec::*;
use crate::units::{Dim, UnitSystem};

use actuator::PendingTrim;

type Errs = Vec<SpecError>;

fn e(code: &'static str, span: Span, msg: impl Into<String>) -> SpecError {
    SpecError::new(code, span, msg)
}

/// Most plant integration steps (`duration * rate * substeps`) one scenario may take: 1e8 is
/// about a day of flight at 1 kHz, minutes of computing on the GHV model. `duration = 1e9 s` used
/// to run for good with memory growing by 14 MB/s.
pub const MAX_PLANT_STEPS: f64 = 1e8;

/// Lowers a parsed spec; `src` is its text. Every error found, in the order of the text.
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

/// `key = value` without the whitespace the grammar leaves after it.
fn tight(s: &Setting) -> Span {
    s.key.span.join(s.value.span())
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
            Value::Text(_, sp) => {
                self.push(
                    e(
                        "hac::string",
                        *sp,
                        format!("`{}` takes a number, not a string", s.key.name),
                    )
                    .label("a string")
                    .help("strings are values only in a `vehicle` block (names, property paths)"),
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
                            w.describe()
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

    /// `id` names a `what` for the first time (else a located error naming the first).
    fn first_definition(
        &mut self,
        names: &mut HashMap<String, Span>,
        id: &ast::Ident,
        what: &str,
    ) -> bool {
        let Some(prev) = names.insert(id.name.clone(), id.span) else {
            return true;
        };
        let (line, _) = crate::diag::line_col(self.src, prev.start);
        self.push(
            e(
                "hac::duplicate",
                id.span,
                format!("{what} `{}` is defined twice", id.name),
            )
            .label(format!("first defined on line {line}")),
        );
        false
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
                err = err.help(suggest_or(k, known, "settings here are"));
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

    /// The top level of a spec: the unit system first (numbers are converted with it), then the
    /// items in order, the trims of `absolute = true` actuator ranges once the vehicle is known,
    /// and the scenarios last, only when every subsystem lowered.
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
            campaigns: Vec::new(),
        };
        let mut state_owner: HashMap<String, String> = HashMap::new();
        let mut subsystem_spans: HashMap<String, Span> = HashMap::new();
        let mut scenario_asts = Vec::new();
        let mut campaign_asts = Vec::new();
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
                ast::TopItem::Campaign(c) => campaign_asts.push(c),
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
        self.compare_names(&scenario_asts);
        let mut names: HashMap<String, Span> = HashMap::new();
        for s in scenario_asts {
            if !self.first_definition(&mut names, &s.name, "scenario") {
                continue;
            }
            // Scenarios that refer to a subsystem that failed to lower would only repeat its
            // errors; skip them once there are errors.
            if let Some(sc) = self.scenario(s, &spec) {
                spec.scenarios.push(sc);
            }
        }
        // A campaign flies a scenario; against one that failed to lower it would only report
        // that its name is unknown.
        if spec.scenarios.len() < names.len() {
            return spec;
        }
        let mut campaign_names: HashMap<String, Span> = HashMap::new();
        for c in campaign_asts {
            if !self.first_definition(&mut campaign_names, &c.name, "campaign") {
                continue;
            }
            if let Some(k) = self.campaign(c, &spec) {
                spec.campaigns.push(k);
            }
        }
        spec
    }
}

/// The help of an unknown name: the nearest of `cands` ("did you mean"), else `prefix: ` and
/// every candidate.
fn suggest_or(name: &str, cands: &[&str], prefix: &str) -> String {
    suggest(name, cands.iter().copied()).unwrap_or_else(|| format!("{prefix}: {}", list(cands)))
}

fn list(items: &[&str]) -> String {
    items
        .iter()
        .map(|s| format!("`{s}`"))
        .collect::<Vec<_>>()
        .join(", ")
}
