//! The scenario engine: certified controllers flying a [`Plant`] at their sample rate.
//!
//! Each controller sample `t_k = k dt`: apply the events due (time within half a sample), form
//! every subsystem's measurements from the plant's design states, step every controller, log,
//! then integrate the plant over the sample by RK4 (`substeps` steps) with every `u` held
//! (zero-order hold, as the controller's own discretisation assumes). A run stops as diverged,
//! with its time and reason, when a bounded design state leaves its bound, when any state or
//! input is no longer finite, or when a controller's state would overflow: never a NaN flood.

use nalgebra::{DMatrix, DVector};

use super::plant::{Integration, Plant, PlantError, PlantEvent};
use crate::controller::{Controller, Output, StepError};
use hac_signal::Signal;

/// Without a bound of its own, a design state beyond this magnitude (base units) counts as
/// diverged: far beyond any linear model's validity, far below overflow.
pub const DEFAULT_BOUND: f64 = 1e6;

/// What computes each loop's control in a run. The engine's own is the certified [`Controller`]
/// ([`Native`]); another implementation of the same law (a lower precision, a generated target)
/// can stand in for it and be flown through the very same engine: the same plant, events,
/// switches, bounds and log, so that the two runs differ only by the law's arithmetic.
///
/// The engine keeps every loop's [`Controller`] and sets its switches (adaptation, limiter,
/// robust additions, outer loop) as the scenario has them; a stand-in reads them from it at
/// each step. Only [`Native`] steps the controller itself.
pub trait LoopLaw {
    /// The start of a run, after the engine has reset loop `index`'s controller and set its
    /// switches: a stand-in resets its own state.
    fn start(&mut self, index: usize, controller: &Controller) {
        let _ = (index, controller);
    }
    /// Loop `index`'s step at this sample.
    fn step(
        &mut self,
        index: usize,
        controller: &mut Controller,
        input: &StepInput,
    ) -> Result<Output, StepError>;
    /// The reference model's state `xbar_m` (`n_bar` entries) before the step, as logged.
    fn reference(&self, index: usize, controller: &Controller, out: &mut Vec<f64>) {
        let _ = index;
        let n_bar = controller.data().dims().n_bar();
        out.extend_from_slice(&controller.state().as_slice()[..n_bar]);
    }
}

/// A loop's inputs at a sample: the arguments of [`Controller::step`].
#[derive(Clone, Copy, Debug)]
pub struct StepInput<'a> {
    /// Inner measured outputs (l).
    pub y_p: &'a [f64],
    /// Inner regulated outputs (n_e).
    pub z_p: &'a [f64],
    /// Outer measured outputs (p_g).
    pub y_g: &'a [f64],
    /// The commands of the current mode ([`Controller::command_len`]).
    pub command: &'a [f64],
}

/// The engine's own law: each loop's certified [`Controller`].
#[derive(Clone, Copy, Debug, Default)]
pub struct Native;

impl LoopLaw for Native {
    fn step(
        &mut self,
        _: usize,
        controller: &mut Controller,
        i: &StepInput,
    ) -> Result<Output, StepError> {
        controller.step(i.y_p, i.z_p, i.y_g, i.command)
    }
}

/// One subsystem's controller and its measurement map, as a scenario flies it.
#[derive(Clone, Debug)]
pub struct Loop {
    /// Subsystem name.
    pub name: String,
    /// The certified controller (its adaptation / limiter / outer-loop switches are set from the
    /// fields below at the start of the run).
    pub controller: Controller,
    /// y_p = C_p x_p (l x n_p).
    pub c_p: DMatrix<f64>,
    /// z_p = C_pz x_p + D_pz u (n_e x n_p, n_e x m).
    pub c_pz: DMatrix<f64>,
    /// Feedthrough of the regulated output.
    pub d_pz: DMatrix<f64>,
    /// y_g = C_g x_g (p_g x n_g; 0 rows when the controller has no outer loop, still n_g
    /// columns so that x_g is read and bounded).
    pub c_g: DMatrix<f64>,
    /// z_g = C_gz x_g (n_eg x n_g; 0 rows without the outer loop): logged, not fed back.
    pub c_gz: DMatrix<f64>,
    /// Outer loop closed (commands are z'_g,cmd) or open (commands are z_p,cmd).
    pub outer_closed: bool,
    /// The command of each slot (`Controller::command_len()` of them); `None` holds zero (trim).
    pub commands: Vec<Option<Signal>>,
    /// Adaptation at t = 0.
    pub adaptation: bool,
    /// Limiter at t = 0.
    pub limiter: bool,
    /// The robust additions to the adaptation (hedging, freezing, projection) on; off flies the
    /// thesis's law on the same limited actuator (`Controller::set_robust`).
    pub robust: bool,
}

/// What an event does.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// Adaptation on/off for one loop (`Some(index)`) or all.
    Adaptation {
        /// Loop index, or every loop.
        target: Option<usize>,
        /// On or off.
        on: bool,
    },
    /// Limiter on/off for one loop or all.
    Limiter {
        /// Loop index, or every loop.
        target: Option<usize>,
        /// On or off.
        on: bool,
    },
    /// A change of the plant.
    Plant(PlantEvent),
}

/// An action at a time.
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    /// When (s).
    pub time: f64,
    /// What.
    pub action: Action,
    /// How to mark it in traces and plots.
    pub label: String,
}

/// A bound on one design state: beyond it the run stops as diverged.
#[derive(Clone, Debug, PartialEq)]
pub struct Bound {
    /// Loop index.
    pub subsystem: usize,
    /// Outer state (x_g) or inner (x_p).
    pub outer: bool,
    /// Index in x_p or x_g.
    pub index: usize,
    /// Bound on the magnitude (base units).
    pub limit: f64,
    /// State name, for the report.
    pub name: String,
}

/// A scenario ready to fly.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// Name.
    pub name: String,
    /// Length of the run (s).
    pub duration: f64,
    /// RK4 steps per controller sample.
    pub substeps: usize,
    /// The controllers, in spec order (their inputs are concatenated in this order).
    pub loops: Vec<Loop>,
    /// Events (any order).
    pub events: Vec<Event>,
    /// Explicit bounds; every other design state has [`DEFAULT_BOUND`].
    pub bounds: Vec<Bound>,
    /// Initial design-state perturbations: (loop, outer, index, value).
    pub initial: Vec<(usize, bool, usize, f64)>,
}

/// Everything at one controller sample, handed to the logger.
#[derive(Debug)]
pub struct Sample<'a> {
    /// Time (s).
    pub t: f64,
    /// Plant state.
    pub x: &'a [f64],
    /// All inputs, concatenated (held until the next sample).
    pub u: &'a [f64],
    /// What the plant makes of `u` at this sample ([`Plant::achieved_inputs`]), like `u`.
    pub achieved: &'a [f64],
    /// Per loop: the external commands at this sample.
    pub commands: &'a [Vec<f64>],
    /// Per loop: the controller's signals.
    pub outputs: &'a [Output],
    /// Per loop: the regulated outputs `[z_p; z_g]` at this sample (z_g empty without the
    /// outer loop).
    pub regulated: &'a [Vec<f64>],
    /// Per loop: the reference model's state `xbar_m = [x_m; x_gm; x_fm]` at this sample,
    /// before the controller's step: the `xbar_m(t_k)` a limiter's gamma is computed from
    /// (Sec. 3.6), as opposed to the plant, which follows it with the tracking error.
    pub references: &'a [Vec<f64>],
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// Ran for the whole duration.
    pub completed: bool,
    /// Time of divergence, if any.
    pub diverged_at: Option<f64>,
    /// Why it was declared diverged.
    pub reason: Option<String>,
    /// Controller samples taken.
    pub samples: usize,
}

/// A scenario that cannot be flown (set-up errors, not divergence).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The plant refused an event or an initial value.
    #[error("scenario `{scenario}`: {source}")]
    Plant {
        /// Scenario.
        scenario: String,
        /// Cause.
        source: PlantError,
    },
    /// Sizes of the loops and the plant disagree.
    #[error("scenario `{scenario}`: {message}")]
    Setup {
        /// Scenario.
        scenario: String,
        /// What disagrees.
        message: String,
    },
    /// A controller refused its inputs (sizes): a set-up error.
    #[error("scenario `{scenario}`, subsystem `{subsystem}`: {source}")]
    Step {
        /// Scenario.
        scenario: String,
        /// Subsystem.
        subsystem: String,
        /// Cause.
        source: StepError,
    },
}

impl Scenario {
    fn setup_err(&self, message: String) -> SimError {
        SimError::Setup {
            scenario: self.name.clone(),
            message,
        }
    }

    /// Controller sample period (all loops must share it).
    pub fn dt(&self) -> Result<f64, SimError> {
        let dt = self
            .loops
            .first()
            .map(|l| l.controller.data().dt())
            .ok_or_else(|| self.setup_err("no subsystem to fly".into()))?;
        for l in &self.loops {
            let d = l.controller.data().dt();
            if ((d - dt) / dt).abs() > 1e-12 {
                return Err(self.setup_err(format!(
                    "subsystems sampled at different rates ({} Hz and {} Hz) are not supported: \
                     give every subsystem the same `rate`",
                    1.0 / dt,
                    1.0 / d
                )));
            }
        }
        Ok(dt)
    }

    /// Controller samples a run that completes takes: `round(duration / dt) + 1`, at
    /// `t_k = k dt`. A recorder that folds samples as they come (the last 20 % of a run, a
    /// figure's buckets) needs to know where a completed run will end before it starts.
    pub fn samples(&self) -> Result<usize, SimError> {
        Ok(self.steps(self.dt()?) + 1)
    }

    /// The index of the last sample of a completed run.
    fn steps(&self, dt: f64) -> usize {
        (self.duration / dt).round() as usize
    }

    /// Fly the scenario on `plant`, calling `log` at every controller sample.
    ///
    /// The set-up (checks, the controllers' switches, the initial state, the events in time
    /// order, the buffers) comes first and once; then at each sample the events due, the
    /// bounds, every loop's step, the log, and RK4 over the sample with `u` held.
    pub fn run(
        &mut self,
        plant: &mut dyn Plant,
        log: &mut dyn FnMut(&Sample),
    ) -> Result<Outcome, SimError> {
        self.run_with(plant, log, &mut Native)
    }

    /// [`Scenario::run`] with `law` computing every loop's control (see [`LoopLaw`]).
    pub fn run_with(
        &mut self,
        plant: &mut dyn Plant,
        log: &mut dyn FnMut(&Sample),
        law: &mut dyn LoopLaw,
    ) -> Result<Outcome, SimError> {
        let (dt, m_total) = self.check_setup(plant)?;
        self.start_loops()?;
        for (li, l) in self.loops.iter().enumerate() {
            law.start(li, &l.controller);
        }
        let mut x = self.initial_state(plant)?;
        let mut events: Vec<(f64, Action)> = self
            .events
            .iter()
            .map(|e| (e.time, e.action.clone()))
            .collect();
        events.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut next_event = 0;
        let steps = self.steps(dt);
        let mut buf = Buffers::new(&self.loops, m_total);
        let mut rk = Rk4::new(plant.state_len());
        for k in 0..=steps {
            let t = k as f64 * dt;
            while next_event < events.len() && events[next_event].0 <= t + dt / 2.0 {
                self.apply(plant, &events[next_event].1)?;
                next_event += 1;
            }
            for (li, (xp, xg)) in buf.design.iter_mut().enumerate() {
                plant.design_states(&x, li, xp, xg);
            }
            if let Some(reason) = self.check_bounds(&buf.design) {
                return Ok(diverged(t, reason, k));
            }
            if let Some(out) = self.step_loops(&mut buf, t, k, law)? {
                return Ok(out);
            }
            plant.achieved_inputs(&x, &buf.u, &mut buf.achieved);
            log(&Sample {
                t,
                x: &x,
                u: &buf.u,
                achieved: &buf.achieved,
                commands: &buf.commands,
                outputs: &buf.outputs,
                regulated: &buf.regulated,
                references: &buf.references,
            });
            if k == steps {
                break;
            }
            match plant.integration() {
                Integration::Rk4 => rk.advance(plant, &mut x, &buf.u, dt, self.substeps),
                Integration::Own => {
                    plant
                        .advance(&mut x, &buf.u, dt)
                        .map_err(|source| SimError::Plant {
                            scenario: self.name.clone(),
                            source,
                        })?
                }
            }
            buf.u_prev.copy_from_slice(&buf.u);
            if let Some(i) = x.iter().position(|v| !v.is_finite()) {
                let names = plant.state_names();
                return Ok(diverged(
                    t + dt,
                    format!("plant state `{}` is not finite", names[i]),
                    k + 1,
                ));
            }
        }
        Ok(Outcome {
            completed: true,
            diverged_at: None,
            reason: None,
            samples: steps + 1,
        })
    }

    /// The sample period, the substeps and the loops' inputs against the plant's: set-up errors,
    /// found before anything runs. Returns `(dt, m_total)`.
    fn check_setup(&self, plant: &dyn Plant) -> Result<(f64, usize), SimError> {
        let dt = self.dt()?;
        if self.substeps == 0 {
            return Err(self.setup_err("substeps must be at least 1".into()));
        }
        let m_total: usize = self
            .loops
            .iter()
            .map(|l| l.controller.data().dims().m)
            .sum();
        if m_total != plant.input_len() {
            return Err(self.setup_err(format!(
                "the controllers have {m_total} inputs in all, the plant takes {}",
                plant.input_len()
            )));
        }
        Ok((dt, m_total))
    }

    /// Every controller reset and switched as its loop says at t = 0 (outer loop, adaptation,
    /// limiter, robust additions), and its command slots checked against the mode: a run starts
    /// from the same state however often the scenario is flown.
    fn start_loops(&mut self) -> Result<(), SimError> {
        for l in &mut self.loops {
            l.controller.reset();
            l.controller.set_outer_loop(l.outer_closed);
            l.controller.set_adaptation(l.adaptation);
            l.controller.set_limiter(l.limiter);
            l.controller.set_robust(l.robust);
            if l.commands.len() != l.controller.command_len() {
                return Err(SimError::Setup {
                    scenario: self.name.clone(),
                    message: format!(
                        "subsystem `{}` has {} command slots, its controller takes {}",
                        l.name,
                        l.commands.len(),
                        l.controller.command_len()
                    ),
                });
            }
        }
        Ok(())
    }

    /// The plant's initial state with the scenario's initial design-state perturbations set,
    /// which the plant may refuse.
    fn initial_state(&self, plant: &dyn Plant) -> Result<Vec<f64>, SimError> {
        let mut x = plant.initial_state();
        for &(sub, outer, index, value) in &self.initial {
            plant
                .set_design_state(&mut x, sub, outer, index, value)
                .map_err(|source| SimError::Plant {
                    scenario: self.name.clone(),
                    source,
                })?;
        }
        Ok(x)
    }

    /// Every loop's step at sample `k` (time `t`), in spec order: measurements from the design
    /// states in `buf`, the commands, the controller's step (its output lands in `buf.u` at the
    /// loop's offset), and the logged signals. `Some(outcome)` when a controller refuses the
    /// sample (divergence); a length error is a set-up error.
    fn step_loops(
        &mut self,
        buf: &mut Buffers,
        t: f64,
        k: usize,
        law: &mut dyn LoopLaw,
    ) -> Result<Option<Outcome>, SimError> {
        buf.outputs.clear();
        let mut u0 = 0;
        for (li, l) in self.loops.iter_mut().enumerate() {
            let d = l.controller.data().dims();
            let (xp, xg) = &buf.design[li];
            let xp = DVector::from_column_slice(xp);
            let y_p = &l.c_p * &xp;
            // D_pz u: the u of this sample is not known before the step, so the feedthrough
            // uses the held u of the previous sample (D_pz = 0 in every shipped spec).
            let up = DVector::from_column_slice(&buf.u_prev[u0..u0 + d.m]);
            let z_p = &l.c_pz * &xp + &l.d_pz * up;
            let xg = DVector::from_column_slice(xg);
            let y_g = &l.c_g * &xg;
            let z_g = &l.c_gz * &xg;
            let cmd: Vec<f64> = l
                .commands
                .iter()
                .map(|c| c.as_ref().map_or(0.0, |s| s.value(t)))
                .collect();
            buf.references[li].clear();
            law.reference(li, &l.controller, &mut buf.references[li]);
            let input = StepInput {
                y_p: y_p.as_slice(),
                z_p: z_p.as_slice(),
                y_g: y_g.as_slice(),
                command: &cmd,
            };
            match law.step(li, &mut l.controller, &input) {
                Ok(out) => {
                    buf.u[u0..u0 + d.m].copy_from_slice(out.u.as_slice());
                    buf.outputs.push(out);
                }
                Err(StepError::StateNonFinite) => {
                    return Ok(Some(diverged(
                        t,
                        format!("controller `{}`: state would overflow", l.name),
                        k,
                    )));
                }
                Err(StepError::NonFinite { name, index }) => {
                    return Ok(Some(diverged(
                        t,
                        format!("subsystem `{}`: {name}[{index}] is not finite", l.name),
                        k,
                    )));
                }
                Err(StepError::OutOfRange { name, index }) => {
                    return Ok(Some(diverged(
                        t,
                        format!("subsystem `{}`: {name}[{index}] exceeds 1e150", l.name),
                        k,
                    )));
                }
                Err(StepError::Sensor { name, index }) => {
                    // A measurement outside its sensor range: the controller refuses it, and a
                    // run cannot go on without a controller.
                    let v = match name {
                        "y_p" => y_p[index],
                        "z_p" => z_p[index],
                        _ => y_g[index],
                    };
                    return Ok(Some(diverged(
                        t,
                        format!(
                            "subsystem `{}`: {name}[{index}] = {v:e} is outside its sensor range",
                            l.name
                        ),
                        k,
                    )));
                }
                Err(source) => {
                    return Err(SimError::Step {
                        scenario: self.name.clone(),
                        subsystem: l.name.clone(),
                        source,
                    })
                }
            }
            buf.commands[li] = cmd;
            buf.regulated[li].clear();
            buf.regulated[li].extend(z_p.iter().chain(z_g.iter()));
            u0 += d.m;
        }
        Ok(None)
    }

    fn apply(&mut self, plant: &mut dyn Plant, action: &Action) -> Result<(), SimError> {
        let pick = |target: &Option<usize>, i: usize| target.is_none_or(|t| t == i);
        match action {
            Action::Adaptation { target, on } => {
                for (i, l) in self.loops.iter_mut().enumerate() {
                    if pick(target, i) {
                        l.controller.set_adaptation(*on);
                    }
                }
            }
            Action::Limiter { target, on } => {
                for (i, l) in self.loops.iter_mut().enumerate() {
                    if pick(target, i) {
                        l.controller.set_limiter(*on);
                    }
                }
            }
            Action::Plant(ev) => plant.apply(ev).map_err(|source| SimError::Plant {
                scenario: self.name.clone(),
                source,
            })?,
        }
        Ok(())
    }

    /// The first design state beyond its bound, as a message; `design` holds each loop's
    /// (x_p, x_g).
    fn check_bounds(&self, design: &[(Vec<f64>, Vec<f64>)]) -> Option<String> {
        for (li, (l, (xp, xg))) in self.loops.iter().zip(design).enumerate() {
            for (outer, v) in [(false, xp), (true, xg)] {
                for (i, &xi) in v.iter().enumerate() {
                    let own = self
                        .bounds
                        .iter()
                        .find(|b| b.subsystem == li && b.outer == outer && b.index == i);
                    let limit = own.map_or(DEFAULT_BOUND, |b| b.limit);
                    if xi.is_nan() || xi.abs() > limit {
                        let name = own.map_or_else(
                            || format!("{} state {i}", if outer { "outer" } else { "inner" }),
                            |b| b.name.clone(),
                        );
                        return Some(format!(
                            "subsystem `{}`: |{name}| = {:.6e} exceeds its bound {limit:.6e}",
                            l.name,
                            xi.abs()
                        ));
                    }
                }
            }
        }
        None
    }
}

/// A run that stopped at time `t` after `k` samples, for `reason`.
fn diverged(t: f64, reason: String, k: usize) -> Outcome {
    Outcome {
        completed: false,
        diverged_at: Some(t),
        reason: Some(reason),
        samples: k,
    }
}

/// What a run reuses from sample to sample, allocated once before the first: the inputs, the
/// logged signals per loop and the design states per loop.
struct Buffers {
    u: Vec<f64>,
    u_prev: Vec<f64>,
    achieved: Vec<f64>,
    commands: Vec<Vec<f64>>,
    regulated: Vec<Vec<f64>>,
    references: Vec<Vec<f64>>,
    outputs: Vec<Output>,
    /// Per loop, the design states (x_p, x_g) at this sample: read once, then bounded and
    /// measured.
    design: Vec<(Vec<f64>, Vec<f64>)>,
}

impl Buffers {
    fn new(loops: &[Loop], m_total: usize) -> Buffers {
        Buffers {
            u: vec![0.0; m_total],
            u_prev: vec![0.0; m_total],
            achieved: vec![0.0; m_total],
            commands: loops.iter().map(|_| Vec::new()).collect(),
            regulated: loops.iter().map(|_| Vec::new()).collect(),
            references: loops
                .iter()
                .map(|l| Vec::with_capacity(l.controller.data().dims().n_bar()))
                .collect(),
            outputs: Vec::with_capacity(loops.len()),
            design: loops
                .iter()
                .map(|l| (vec![0.0; l.c_p.ncols()], vec![0.0; l.c_g.ncols()]))
                .collect(),
        }
    }
}

/// Classical RK4 with scratch buffers, so a run allocates once. Public so that a loop outside
/// the engine (the Python package's) integrates a plant exactly as a scenario does.
pub struct Rk4 {
    k: [Vec<f64>; 4],
    tmp: Vec<f64>,
}

impl Rk4 {
    /// Scratch for a plant of `n` states.
    pub fn new(n: usize) -> Self {
        Self {
            k: std::array::from_fn(|_| vec![0.0; n]),
            tmp: vec![0.0; n],
        }
    }

    /// `x` over `dt` with `u` held, in `substeps` classical RK4 steps.
    pub fn advance(
        &mut self,
        plant: &dyn Plant,
        x: &mut [f64],
        u: &[f64],
        dt: f64,
        substeps: usize,
    ) {
        let h = dt / substeps as f64;
        for _ in 0..substeps {
            let [k1, k2, k3, k4] = &mut self.k;
            plant.derivative(x, u, k1);
            for (t, (xi, ki)) in self.tmp.iter_mut().zip(x.iter().zip(k1.iter())) {
                *t = xi + 0.5 * h * ki;
            }
            plant.derivative(&self.tmp, u, k2);
            for (t, (xi, ki)) in self.tmp.iter_mut().zip(x.iter().zip(k2.iter())) {
                *t = xi + 0.5 * h * ki;
            }
            plant.derivative(&self.tmp, u, k3);
            for (t, (xi, ki)) in self.tmp.iter_mut().zip(x.iter().zip(k3.iter())) {
                *t = xi + h * ki;
            }
            plant.derivative(&self.tmp, u, k4);
            for i in 0..x.len() {
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
    }
}
