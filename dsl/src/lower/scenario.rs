//! `scenario` blocks: the run's settings (`duration`, `model`, `substeps`, `adaptation`, `robust`,
//! `limiter`), the `command`s to regulated outputs, the timed events and their actions, the
//! expectation, bounds and initial values.

use nalgebra::DMatrix;

use crate::ast::{self, Expr, ExprKind, Setting, Span, Value};
use crate::spec::*;
use crate::units::Dim;

use super::{e, list, suggest_or, Lowerer, MAX_PLANT_STEPS};

/// A scenario's settings as read, with the defaults of those not set.
struct RunSettings<'a> {
    duration: Option<f64>,
    /// Where a run too long for its cost is reported: the `duration` value, else the name.
    duration_span: Span,
    model: Model,
    substeps: usize,
    adaptation: bool,
    robust: bool,
    /// `limiter = ...`, the limiter the run starts with.
    limiter_setting: Option<&'a Setting>,
}

/// Values given per state (`bound`, `initial`), each with its state.
type PerState = Vec<(Target, f64)>;

impl<'s> Lowerer<'s> {
    /// A `scenario` block, its params in a scope of their own.
    pub(super) fn scenario(&mut self, s: &ast::Scenario, spec: &Spec) -> Option<Scenario> {
        self.env.push();
        let r = self.scenario_inner(s, spec);
        self.env.pop();
        r
    }

    /// The subsystem and index of the state `id` names, or a located error.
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
        err = err.help(suggest_or(&id.name, &cands, "states are"));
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

    /// The index of the subsystem `id` names, or a located error.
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
        err = err.help(suggest_or(&id.name, &cands, "subsystems are"));
        self.push(err);
        None
    }

    /// The steps of a `scenario` block, in the order their errors were always found: the
    /// settings and the run's cost, the limiter at t = 0, the commands, the events, the
    /// expectations. Every step runs even after an error, so one run reports them all; the
    /// scenario is `None` if any was found.
    fn scenario_inner(&mut self, s: &ast::Scenario, spec: &Spec) -> Option<Scenario> {
        use ast::ScenItem as I;
        let before = self.errors.len();
        let here = format!("scenario `{}`", s.name.name);
        for it in &s.items {
            if let I::Param(p) = it {
                self.param(p);
            }
        }
        let RunSettings {
            duration,
            duration_span,
            model,
            substeps,
            adaptation,
            robust,
            limiter_setting,
        } = self.run_settings(s, spec, &here);
        self.run_cost(spec, duration, duration_span, substeps, &here);
        let duration_v = duration.unwrap_or(f64::INFINITY);
        let single = (spec.subsystems.len() == 1).then_some(0usize);
        let limiter = self.initial_limiter(limiter_setting, spec, &here);
        let commands = self.commands(s, spec);
        self.limiter_loop_open(&limiter, limiter_setting, &commands, spec);
        let events = self.events(s, spec, model, single, duration_v, &here);
        let (expect, bounds, initial) = self.expectations(s, spec, duration_v, &here);
        let compare = self.compare(s);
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
            compare,
        })
    }

    /// `compare = [...]`, once per scenario, each name once. Whether the names are scenarios is
    /// checked once every scenario is known ([`Self::compare_names`]): a scenario may compare
    /// with one defined after it.
    fn compare(&mut self, s: &ast::Scenario) -> Option<Vec<String>> {
        let mut out: Option<Vec<String>> = None;
        for it in &s.items {
            let ast::ScenItem::Compare { names, span } = it else {
                continue;
            };
            if out.is_some() {
                self.push(
                    e(
                        "hac::duplicate",
                        *span,
                        format!("`compare` is set twice in scenario `{}`", s.name.name),
                    )
                    .label("given again"),
                );
                continue;
            }
            let mut list: Vec<String> = Vec::new();
            for n in names {
                if list.contains(&n.name) {
                    self.push(
                        e(
                            "hac::duplicate",
                            n.span,
                            format!("`{}` is listed twice in `compare`", n.name),
                        )
                        .label("listed again"),
                    );
                } else {
                    list.push(n.name.clone());
                }
            }
            out = Some(list);
        }
        out
    }

    /// The names of every `compare = [...]` are scenarios of the spec, other than the one that
    /// lists them.
    pub(super) fn compare_names(&mut self, scenarios: &[&ast::Scenario]) {
        let all: Vec<&str> = scenarios.iter().map(|s| s.name.name.as_str()).collect();
        for s in scenarios {
            for it in &s.items {
                let ast::ScenItem::Compare { names, .. } = it else {
                    continue;
                };
                for n in names {
                    if n.name == s.name.name {
                        self.push(
                            e(
                                "hac::compare",
                                n.span,
                                format!("scenario `{}` cannot compare with itself", n.name),
                            )
                            .label("this scenario")
                            .help("name the scenarios to overlay on this one's figure"),
                        );
                    } else if !all.contains(&n.name.as_str()) {
                        let mut err = e(
                            "hac::unknown-name",
                            n.span,
                            format!("no scenario named `{}` to compare with", n.name),
                        )
                        .label("unknown scenario");
                        err = err.help(suggest_or(&n.name, &all, "scenarios are"));
                        self.push(err);
                    }
                }
            }
        }
    }

    /// The scenario's settings (`duration`, `model`, `integrator`, `substeps`, `adaptation`,
    /// `robust`, `limiter`), each once and known; `duration` is required. Separate because the
    /// later steps read them: events must lie within the duration, actions depend on the model.
    fn run_settings<'a>(
        &mut self,
        s: &'a ast::Scenario,
        spec: &Spec,
        here: &str,
    ) -> RunSettings<'a> {
        use ast::ScenItem as I;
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
                "compare",
            ],
            here,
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
                // `compare = [a, b]` is its own statement; here it was written without brackets.
                "compare" => self.push(
                    e(
                        "hac::compare",
                        g.setting.value.span(),
                        "`compare` takes a list of scenario names in brackets".to_string(),
                    )
                    .label("not a list")
                    .help("write `compare = [other_scenario]`"),
                ),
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
        RunSettings {
            duration,
            duration_span,
            model,
            substeps,
            adaptation,
            robust,
            limiter_setting,
        }
    }

    /// The cost of a run, known before it starts: plant steps = duration * rate * substeps (at
    /// the fastest subsystem's rate), at most [`MAX_PLANT_STEPS`]. Separate because it is a limit
    /// of the tool, not a rule of the spec.
    fn run_cost(
        &mut self,
        spec: &Spec,
        duration: Option<f64>,
        duration_span: Span,
        substeps: usize,
        here: &str,
    ) {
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
    }

    /// `limiter = off | on | NAME`: the limiter selected at t = 0, as (subsystem, name). Separate
    /// because `on` must find exactly one limiter in the spec, and a name exactly one subsystem
    /// with it.
    fn initial_limiter(
        &mut self,
        limiter_setting: Option<&Setting>,
        spec: &Spec,
        here: &str,
    ) -> Option<(usize, String)> {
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
                            err = err.help(suggest_or(name, &names, "use one of"));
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
        limiter
    }

    /// `command OUTPUT = GENERATOR`: each a regulated output of one subsystem, commanded once,
    /// and not an inner and an outer output of the same subsystem (an inner command opens its
    /// outer loop). Separate because the limiter check after reads the commands.
    fn commands(&mut self, s: &ast::Scenario, spec: &Spec) -> Vec<Command> {
        use ast::ScenItem as I;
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
                    err = err.help(suggest_or(&target.name, &cands, "regulated outputs are"));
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
        commands
    }

    /// A limiter needs its subsystem's outer loop, which an inner command opens. Separate
    /// because it relates two steps: the limiter at t = 0 and the commands.
    fn limiter_loop_open(
        &mut self,
        limiter: &Option<(usize, String)>,
        limiter_setting: Option<&Setting>,
        commands: &[Command],
        spec: &Spec,
    ) {
        if let (Some((k, name)), Some(ls)) = (limiter, limiter_setting) {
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
    }

    /// `at TIME: ACTION, ...`: events within the run, sorted by time. Separate because each
    /// action is lowered against the model the scenario flies.
    fn events(
        &mut self,
        s: &ast::Scenario,
        spec: &Spec,
        model: Model,
        single: Option<usize>,
        duration_v: f64,
        here: &str,
    ) -> Vec<Event> {
        use ast::ScenItem as I;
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
                if let Some(act) = self.action(a, spec, model, single, here) {
                    events.push(Event {
                        time: t,
                        action: act,
                        span: a.span(),
                    });
                }
            }
        }
        events.sort_by(|a, b| a.time.total_cmp(&b.time));
        events
    }

    /// `expect diverges [before T]` or `expect completes` (once), `bound STATE = B` and
    /// `initial STATE = X` (once per state). Separate because these are what a run is checked
    /// against and started from, not what it does.
    fn expectations(
        &mut self,
        s: &ast::Scenario,
        spec: &Spec,
        duration_v: f64,
        here: &str,
    ) -> (Expect, PerState, PerState) {
        use ast::ScenItem as I;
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
        (expect, bounds, initial)
    }

    /// One action of an event: a switch (`adaptation on`, `limiter off for NAME`) or an
    /// `uncertainty { ... }`.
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
            } => self.switch_action(*what, *on, subsystem.as_ref(), *span, spec, here),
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
                // A vehicle takes either the matched uncertainty (1.6) at its command input, in
                // the linear models' form (a block that sets `Lambda` or `Psi_p`), or physical
                // changes (any other block). Which of either it can represent is the vehicle
                // kind's check, as is an unknown kind.
                let linear_form = settings
                    .iter()
                    .any(|s| matches!(s.key.name.as_str(), "Lambda" | "Psi_p"));
                match model {
                    Model::Nonlinear if !linear_form => {
                        self.physical_uncertainty(subsystem.as_ref(), settings)
                    }
                    _ => self.linear_uncertainty(subsystem.as_ref(), settings, *span, spec, single),
                }
            }
        }
    }

    /// `adaptation on|off [for NAME]` and `limiter on|off [for NAME]`. Separate because a
    /// limiter switch needs a limiter in the subsystem named, or in the spec.
    fn switch_action(
        &mut self,
        what: ast::SwitchKind,
        on: bool,
        subsystem: Option<&ast::Ident>,
        span: Span,
        spec: &Spec,
        here: &str,
    ) -> Option<EventAction> {
        let k = match subsystem {
            Some(id) => Some(self.find_subsystem(id, spec)?),
            None => None,
        };
        match what {
            ast::SwitchKind::Adaptation => Some(EventAction::Adaptation { on, subsystem: k }),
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
                            span,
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
                Some(EventAction::Limiter { on, subsystem: k })
            }
        }
    }

    /// An `uncertainty { ... }` of a scenario flown on the nonlinear model that changes the
    /// vehicle itself: any `key = scalar`, each key once. Which keys the vehicle has, their
    /// dimensions and ranges, are the vehicle kind's check (`hac::vehicle`), not the DSL's: the
    /// DSL knows no vehicle.
    fn physical_uncertainty(
        &mut self,
        subsystem: Option<&ast::Ident>,
        settings: &[Setting],
    ) -> Option<EventAction> {
        if let Some(id) = subsystem {
            self.push(
                e(
                    "hac::conflict",
                    id.span,
                    "nonlinear-model uncertainty is physical and applies to the whole vehicle",
                )
                .label("remove the subsystem name"),
            );
            return None;
        }
        let mut out: Vec<PhysicalSetting> = Vec::new();
        for s in settings {
            let key = &s.key.name;
            if let Some(first) = out.iter().find(|p| &p.key == key) {
                let (line, _) = crate::diag::line_col(self.src, first.key_span.start);
                self.push(
                    e(
                        "hac::duplicate",
                        s.key.span,
                        format!("`{key}` is set twice in this `uncertainty`"),
                    )
                    .label(format!("first set on line {line}")),
                );
                continue;
            }
            let Some(x) = self.expr_of(s) else {
                continue;
            };
            let Some(v) = self.eval(x) else {
                continue;
            };
            if !v.is_scalar() {
                self.push(
                    e(
                        "hac::shape",
                        x.span,
                        format!("`{key}` must be a scalar, found a {} matrix", v.shape()),
                    )
                    .label("not a scalar"),
                );
                continue;
            }
            out.push(PhysicalSetting {
                key: key.clone(),
                value: v.m[(0, 0)],
                dim: v.dim,
                key_span: s.key.span,
                value_span: x.span,
            });
        }
        Some(EventAction::PhysicalUncertainty(out))
    }

    /// An `uncertainty [NAME] { Lambda = ...  Psi_p = ... }` of a scenario flown on a linear
    /// model: the matched uncertainty of (1.6) in one subsystem (named, or the only one).
    /// Separate because its sizes are those of that subsystem.
    fn linear_uncertainty(
        &mut self,
        subsystem: Option<&ast::Ident>,
        settings: &[Setting],
        span: Span,
        spec: &Spec,
        single: Option<usize>,
    ) -> Option<EventAction> {
        let k = match subsystem {
            Some(id) => self.find_subsystem(id, spec)?,
            None => match single {
                Some(k) => k,
                None => {
                    self.push(
                        e(
                            "hac::ambiguous",
                            span,
                            "which subsystem does this uncertainty act on?",
                        )
                        .label("no subsystem named")
                        .help(format!(
                            "write `uncertainty NAME {{ ... }}` with one of: {}",
                            list(
                                &spec
                                    .subsystems
                                    .iter()
                                    .map(|s| s.name.as_str())
                                    .collect::<Vec<_>>()
                            )
                        )),
                    );
                    return None;
                }
            },
        };
        let sub = &spec.subsystems[k];
        let (n_p, m) = (sub.plant.b_p.nrows(), sub.plant.b_p.ncols());
        let gs = self.keyed(
            settings,
            &["Lambda", "Psi_p"],
            "a linear-model `uncertainty`",
        );
        let (mut lambda, mut psi) = (Some(DMatrix::identity(m, m)), Some(DMatrix::zeros(n_p, m)));
        for g in &gs {
            let Some(x) = self.expr_of(g.setting) else {
                continue;
            };
            if g.key == "Lambda" {
                lambda = self.sized(x, "Lambda", m, m, "one row and column per input", true);
            } else {
                psi = self.sized(x, "Psi_p", n_p, m, "inner states by inputs, (1.6)", false);
            }
        }
        Some(EventAction::LinearUncertainty {
            subsystem: k,
            lambda: lambda?,
            psi_p: psi?,
        })
    }
}
