//! The validated spec: what lowering produces and everything downstream reads. Every name is
//! resolved, every number is in base units, and every matrix has the shape its role demands.

use nalgebra::DMatrix;

use crate::ast::Span;
use crate::units::{Dim, UnitSystem};

pub type Mat = DMatrix<f64>;

#[derive(Debug, Clone)]
pub struct Spec {
    pub title: Option<String>,
    pub units: UnitSystem,
    /// `param` values at top level, in order (`const`s are left out: they are intermediates).
    pub params: Vec<(String, Mat)>,
    pub subsystems: Vec<Subsystem>,
    pub scenarios: Vec<Scenario>,
    pub vehicle: Option<Vehicle>,
    /// `campaign` blocks: a scenario flown over a set of its uncertainties (docs/campaigns.md).
    pub campaigns: Vec<Campaign>,
}

impl Spec {
    pub fn subsystem(&self, name: &str) -> Option<&Subsystem> {
        self.subsystems.iter().find(|s| s.name == name)
    }
    pub fn scenario(&self, name: &str) -> Option<&Scenario> {
        self.scenarios.iter().find(|s| s.name == name)
    }

    /// The scenarios whose curves the report overlays on scenario `i`'s, as the thesis argues
    /// its results (an adaptive run beside its baseline): those `compare = [...]` names, else,
    /// for an adaptive scenario, its baseline twin ([`Scenario::baseline_twin_of`]), the first
    /// in the spec's order.
    pub fn comparisons(&self, i: usize) -> Vec<usize> {
        let sc = &self.scenarios[i];
        match &sc.compare {
            Some(names) => names
                .iter()
                .filter_map(|n| self.scenarios.iter().position(|s| &s.name == n))
                .collect(),
            None => self
                .scenarios
                .iter()
                .position(|b| b.baseline_twin_of(sc))
                .into_iter()
                .collect(),
        }
    }
}

/// A named signal (state, input or output) with the unit it is displayed in.
#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    pub name: String,
    pub display: Option<DisplayUnit>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct DisplayUnit {
    /// As written, e.g. `deg/s`.
    pub text: String,
    /// Its dimension (angles are dimensionless: `deg/s` is a frequency).
    pub dim: Dim,
    /// Base value times `per_base` is the displayed value.
    pub per_base: f64,
}

/// How the plant was written, kept for the summary.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlantForm {
    Partition,
    Whole,
}

#[derive(Debug, Clone)]
pub struct Subsystem {
    pub name: String,
    /// The whole block, and its name (where errors about the subsystem as a whole point).
    pub span: Span,
    pub name_span: Span,
    pub inner_states: Vec<Signal>,
    pub outer_states: Vec<Signal>,
    pub inputs: Vec<Signal>,
    /// Names of y_p, z_p, y_g, z_g in order.
    pub measured: Vec<String>,
    pub regulated: Vec<String>,
    pub outer_measured: Vec<String>,
    pub outer_regulated: Vec<String>,
    pub form: PlantForm,
    pub plant: Plant,
    pub design: Design,
    pub limiters: Vec<Limiter>,
    /// One per input, in input order: position and rate limits and the actuator model
    /// ([`Actuator::unlimited`] for an input the spec declares no `actuator` for).
    pub actuators: Vec<Actuator>,
    /// The measurement ranges (`sensor NAME { min max }`), at most one per output name.
    pub sensors: Vec<Sensor>,
    /// Which matrices and knobs were written (as opposed to defaulted or `auto`), for `hac check`.
    pub given: Vec<String>,
}

/// A measurement's valid range (`sensor NAME { min = ...  max = ... }`), in base units and in the
/// design's deviation coordinates (about the trim, as the controller receives it). A controller
/// refuses a step whose measurement lies outside it: a sensor fault must not reach the adaptive
/// law.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensor {
    /// A name of `measure` or `regulate` (an inner or outer measured output, or an inner
    /// regulated one: what the controller's step reads).
    pub output: String,
    pub span: Span,
    /// `-inf` when not given.
    pub min: f64,
    /// `+inf` when not given.
    pub max: f64,
}

impl Subsystem {
    /// The valid range of each of `names` (`(-inf, inf)` where no sensor is declared).
    pub fn ranges(&self, names: &[String]) -> Vec<(f64, f64)> {
        names
            .iter()
            .map(|n| {
                self.sensors
                    .iter()
                    .find(|s| &s.output == n)
                    .map_or((f64::NEG_INFINITY, f64::INFINITY), |s| (s.min, s.max))
            })
            .collect()
    }
}

/// The partition (1.2): inner dynamics, and kinematics when there is an outer loop.
#[derive(Debug, Clone)]
pub struct Plant {
    pub a_p: Mat,
    pub b_p: Mat,
    pub c_p: Mat,
    pub c_pz: Mat,
    pub d_pz: Mat,
    pub outer: Option<OuterPlant>,
}

#[derive(Debug, Clone)]
pub struct OuterPlant {
    pub a_g: Mat,
    pub b_gp: Mat,
    pub b_gd: Mat,
    pub c_g: Mat,
    pub c_gz: Mat,
}

/// Dimensions in the thesis's symbols: (1.2) and the integral augmentation (2.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dims {
    pub n_p: usize,
    pub m: usize,
    pub l: usize,
    pub n_e: usize,
    pub n: usize,
    pub p: usize,
    pub n_g: Option<usize>,
    pub p_g: Option<usize>,
    pub n_eg: Option<usize>,
}

impl Subsystem {
    pub fn dims(&self) -> Dims {
        let pl = &self.plant;
        let (n_p, m) = (pl.b_p.nrows(), pl.b_p.ncols());
        let (l, n_e) = (pl.c_p.nrows(), pl.c_pz.nrows());
        let o = pl.outer.as_ref();
        Dims {
            n_p,
            m,
            l,
            n_e,
            n: n_p + n_e,
            p: l + n_e,
            n_g: o.map(|o| o.a_g.nrows()),
            p_g: o.map(|o| o.c_g.nrows()),
            n_eg: o.map(|o| o.c_gz.nrows()),
        }
    }

    /// Index of a state by name: inner states first, then outer.
    pub fn state_index(&self, name: &str) -> Option<StateRef> {
        if let Some(i) = self.inner_states.iter().position(|s| s.name == name) {
            return Some(StateRef::Inner(i));
        }
        self.outer_states
            .iter()
            .position(|s| s.name == name)
            .map(StateRef::Outer)
    }

    pub fn limiter(&self, name: &str) -> Option<&Limiter> {
        self.limiters.iter().find(|l| l.name == name)
    }
}

/// An input's actuator (`actuator NAME { ... }`), in the design's deviation coordinates: every
/// position is relative to the trim value of the input (an `absolute` range has had the vehicle's
/// trim subtracted), so `min < 0 < max` (the trim lies inside the range).
#[derive(Debug, Clone, PartialEq)]
pub struct Actuator {
    pub input: String,
    /// Where the block is written (the input's declaration when there is no block).
    pub span: Span,
    /// Lower position limit (base units, about trim); `-inf` when not given.
    pub min: f64,
    /// Upper position limit (base units, about trim); `+inf` when not given.
    pub max: f64,
    /// Rate limit (base units per second, > 0); `+inf` when not given.
    pub rate: f64,
    pub model: ActuatorModel,
}

impl Actuator {
    /// An input without limits or dynamics.
    pub fn unlimited(input: &str, span: Span) -> Actuator {
        Actuator {
            input: input.to_string(),
            span,
            min: f64::NEG_INFINITY,
            max: f64::INFINITY,
            rate: f64::INFINITY,
            model: ActuatorModel::Ideal,
        }
    }

    /// Does the actuator limit position or rate at all?
    pub fn is_limited(&self) -> bool {
        self.min.is_finite() || self.max.is_finite() || self.rate.is_finite()
    }
}

/// Dynamics between the commanded and the achieved input, in simulation of the linear model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ActuatorModel {
    /// The position follows the command at once (within the limits).
    Ideal,
    /// `bandwidth / (s + bandwidth)` (rad/s).
    FirstOrder { bandwidth: f64 },
    /// `bandwidth^2 / (s^2 + 2 damping bandwidth s + bandwidth^2)`.
    SecondOrder { bandwidth: f64, damping: f64 },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StateRef {
    Inner(usize),
    Outer(usize),
}

/// A knob the user may leave to the synthesis.
#[derive(Debug, Clone, PartialEq)]
pub enum Choice<T> {
    Auto,
    Given(T),
}

impl<T> Choice<T> {
    pub fn given(&self) -> Option<&T> {
        match self {
            Choice::Given(t) => Some(t),
            Choice::Auto => None,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Objective {
    /// `min_norm`: minimise the Frobenius norm of the CRM gain subject to the LMI.
    MinNorm,
    /// `min_spectral_norm`: minimise its largest singular value instead.
    MinSpectralNorm,
}

impl Objective {
    pub const WORDS: &'static [&'static str] = &["min_norm", "min_spectral_norm"];

    pub fn from_word(w: &str) -> Objective {
        if w == "min_spectral_norm" {
            Objective::MinSpectralNorm
        } else {
            Objective::MinNorm
        }
    }
}

#[derive(Debug, Clone)]
pub struct Design {
    pub rate_hz: f64,
    /// Signs of the diagonal of Lambda (Assumption 1E), each +1 or -1.
    pub sign_lambda: Vec<f64>,
    pub psi_max: f64,
    /// The range of |Lambda_ii| the design must cover (`Lambda_min`, `Lambda_max` of the
    /// `uncertainty` block; `None` when `Lambda_min` is not given, `Lambda_max` defaults to 1).
    /// Needed to bound ||Theta*|| for `projection = auto`.
    pub lambda_range: Option<(f64, f64)>,
    pub inner: InnerDesign,
    pub outer: Option<OuterDesign>,
}

/// (2.40): X whole, by blocks (X22 possibly from (2.44)), or chosen by synthesis.
#[derive(Debug, Clone, PartialEq)]
pub enum XChoice {
    Auto,
    Full(Mat),
    Blocks {
        x11: Mat,
        x12: Mat,
        x22: Choice<Mat>,
    },
}

/// Remark 6 (`A + L C + B K_x^T` Hurwitz), which the thesis recommends but does not require.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Remark6 {
    /// `remark6 = off` (the default): checked and reported, not imposed.
    Report,
    /// `remark6 = on` (decay 0) or `remark6 = RATE`: imposed on the LMI (2.20) with the decay
    /// rate `RATE` (1/s), `He(P_x (A + L C + B K_x^T)) + 2 RATE P_x < 0`.
    Enforce { decay: f64 },
}

#[derive(Debug, Clone)]
pub struct InnerDesign {
    pub q: Mat,
    pub r: Mat,
    pub x: XChoice,
    pub objective: Objective,
    pub remark6: Remark6,
    /// n x n.
    pub gamma: Mat,
    /// Projection of the adaptive parameters (`projection = off | auto | BOUND`).
    pub projection: ProjectionChoice,
    /// The projection's tolerance epsilon (`projection_tolerance`, default 0.1): the set
    /// ||theta_j|| <= bound that Theta* must lie in grows to bound sqrt(1 + epsilon), the bound
    /// that Theta never leaves.
    pub projection_tolerance: f64,
    /// What the adaptation does when an actuator limits the commanded input (`saturation`).
    pub saturation: Saturation,
    /// Back-calculation of the controller's integrators from the withheld command
    /// (`anti_windup`).
    pub anti_windup: AntiWindupChoice,
}

/// `anti_windup` of the inner design: the integrators `x_e`, `x_em` and `x_fm` are driven back
/// by the command the output limiter withheld, with the tracking time constant `T`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AntiWindupChoice {
    /// `off` (the default): the integrators integrate whatever the actuators can follow.
    Off,
    /// `auto`: `T` from the design (the baseline loop's slowest time constant).
    Auto,
    /// `anti_windup = T` (a time, s).
    Time(f64),
}

/// `projection` of the inner design.
#[derive(Debug, Clone, PartialEq)]
pub enum ProjectionChoice {
    /// No projection (the thesis's law (2.57)).
    Off,
    /// Each column's bound from the uncertainty set: ||theta*_j|| <= ||k_j|| max|1/lambda - 1|
    /// + Psi_max / Lambda_min.
    Auto,
    /// A bound per column of Theta (one per input; a scalar applies to all).
    Given(Vec<f64>),
}

/// `saturation` of the inner design.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Saturation {
    /// `none`: the adaptation sees the error the limits cause (the thesis's law).
    Ignore,
    /// `freeze`: the column of Theta of a limited input is held while it is limited.
    Freeze,
    /// `hedge`: pseudo-control hedging; the reference model is driven by the achieved input.
    Hedge,
}

impl Saturation {
    pub const WORDS: &'static [&'static str] = &["none", "freeze", "hedge"];

    pub fn from_word(w: &str) -> Option<Saturation> {
        match w {
            "none" => Some(Saturation::Ignore),
            "freeze" => Some(Saturation::Freeze),
            "hedge" => Some(Saturation::Hedge),
            _ => None,
        }
    }

    pub fn word(self) -> &'static str {
        match self {
            Saturation::Ignore => "none",
            Saturation::Freeze => "freeze",
            Saturation::Hedge => "hedge",
        }
    }
}

#[derive(Debug, Clone)]
pub struct OuterDesign {
    /// Forward-loop LQR weights (3.16): (n + n_g + n_eg) square and n_e x n_e. When
    /// `forward_gain` is given they are not used (and are 0 and I when the spec omits them).
    pub q: Mat,
    pub r: Mat,
    /// A user-given forward-loop gain Kbar of (3.17), (n + n_g + n_eg) x n_e, instead of the LQR.
    pub forward_gain: Option<Mat>,
    pub x_d: Choice<Mat>,
    pub p_lambda: Choice<Mat>,
    pub q_g: Choice<Mat>,
    pub objective: Objective,
}

#[derive(Debug, Clone)]
pub struct Limiter {
    /// `default` when the spec did not name it.
    pub name: String,
    pub q_bar: Choice<Mat>,
    pub k_r: Mat,
    pub r_lim: Mat,
    pub limits: Vec<LimitSet>,
}

/// gamma = 0 while |state| <= inside, 1 beyond outside, linear between.
#[derive(Debug, Clone, PartialEq)]
pub struct LimitSet {
    pub state: String,
    pub index: StateRef,
    pub inside: f64,
    pub outside: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Model {
    /// The linear design model (1.6), B_gd coupling included.
    Linear,
    /// (1.6) without the coupling B_gd x_g: the inner-loop design model (2.1), on which the
    /// inner-loop theorem is stated.
    Uncoupled,
    Nonlinear,
}

#[derive(Debug, Clone)]
pub struct Scenario {
    pub name: String,
    pub description: Option<String>,
    pub span: Span,
    pub duration: f64,
    pub model: Model,
    pub substeps: usize,
    pub adaptation: bool,
    /// The robust additions to the adaptation on (`robust = on`, the default) or off: off flies
    /// the thesis's law on the same limited actuators, for comparisons.
    pub robust: bool,
    /// (subsystem index, limiter name) active at t = 0.
    pub limiter: Option<(usize, String)>,
    pub commands: Vec<Command>,
    pub events: Vec<Event>,
    pub expect: Expect,
    pub bounds: Vec<(Target, f64)>,
    pub initial: Vec<(Target, f64)>,
    /// `compare = [...]`: the scenarios the report overlays on this one's figure, by name
    /// (checked to exist); `None` when the spec does not say, and the report then overlays the
    /// baseline twin of an adaptive scenario ([`Spec::comparisons`]).
    pub compare: Option<Vec<String>>,
}

impl Scenario {
    /// Adaptation is on at the start or switched on by an event.
    pub fn adaptive(&self) -> bool {
        self.adaptation
            || self
                .events
                .iter()
                .any(|e| matches!(e.action, EventAction::Adaptation { on: true, .. }))
    }

    /// `self` is the baseline of the adaptive scenario `a`: never adaptive, and otherwise the
    /// same flight (model, substeps, limiter, commands, and every event but the adaptation
    /// switches, at the same times); the duration may differ (a diverging baseline is often
    /// flown shorter).
    pub fn baseline_twin_of(&self, a: &Scenario) -> bool {
        let events = |s: &Scenario| -> Vec<(f64, EventAction)> {
            s.events
                .iter()
                .filter(|e| !matches!(e.action, EventAction::Adaptation { .. }))
                .map(|e| (e.time, e.action.without_spans()))
                .collect()
        };
        a.adaptive()
            && !self.adaptive()
            && self.model == a.model
            && self.substeps == a.substeps
            && self.limiter == a.limiter
            && self.commands == a.commands
            && events(self) == events(a)
    }
}

/// `campaign NAME { ... }`: one scenario flown `samples` times, each with the varied quantities
/// drawn from their distributions, and the failures counted.
#[derive(Debug, Clone, PartialEq)]
pub struct Campaign {
    pub name: String,
    pub about: Option<String>,
    pub span: Span,
    /// Index of the scenario flown, in [`Spec::scenarios`].
    pub scenario: usize,
    pub samples: usize,
    pub seed: u64,
    pub sampling: Sampling,
    pub vary: Vec<Varied>,
    pub fail: Vec<FailRule>,
    /// Evaluations of the worst-case search after the sampling (0: none).
    pub search: usize,
}

/// How the samples are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sampling {
    /// Independent draws from a counter-based generator keyed by (seed, sample, parameter).
    Random,
    /// Latin hypercube: each parameter's range cut in `samples` equal-probability strata, each
    /// stratum used once, the strata paired at random (seeded).
    Latin,
    /// Every combination of `levels` evenly spaced values per parameter (ends included):
    /// `samples = levels ^ parameters`.
    Grid { levels: usize },
}

/// One varied quantity: what it changes in the scenario, and its distribution.
#[derive(Debug, Clone, PartialEq)]
pub struct Varied {
    /// As written (`uncertainty.Lambda[2]`): the column name in the outputs.
    pub name: String,
    pub target: VaryTarget,
    pub dist: Distribution,
    /// The dimension of the distribution's values as written (`None`: bare numbers).
    pub dim: Option<Dim>,
    pub span: Span,
}

/// What a varied quantity changes in the campaign's scenario.
#[derive(Debug, Clone, PartialEq)]
pub enum VaryTarget {
    /// A physical parameter of the vehicle, in the scenario's physical uncertainty event (the
    /// vehicle kind checks the name, as for a written event).
    Physical(String),
    /// Diagonal entry `i` (0-based) of Lambda in the scenario's (1.6) uncertainty event.
    Lambda(usize),
    /// Entry (i, j) (0-based) of Psi_p in the scenario's (1.6) uncertainty event.
    PsiP(usize, usize),
    /// The time of the scenario's uncertainty event.
    EventTime,
    /// A factor on the command of output `name` ([`SignalGen::scaled`]).
    CommandScale(String),
}

/// A distribution of a varied quantity (values in base units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Distribution {
    Uniform {
        lo: f64,
        hi: f64,
    },
    /// Normal, truncated to `mean +- 4 sd` (a sample beyond would be one in 16,000 and would
    /// mostly test the tails of the generator).
    Normal {
        mean: f64,
        sd: f64,
    },
}

impl Distribution {
    /// The value at probability `u` in [0, 1) (the inverse of the cumulative distribution).
    pub fn at(&self, u: f64) -> f64 {
        match *self {
            Distribution::Uniform { lo, hi } => lo + (hi - lo) * u,
            Distribution::Normal { mean, sd } => {
                // Truncated to +- 4 sd: u rescaled into the central part of the cdf, between
                // Phi(-4) and Phi(4).
                const PHI_MINUS_4: f64 = 3.167_124_183_311_992e-5;
                let p = PHI_MINUS_4 + (1.0 - 2.0 * PHI_MINUS_4) * u;
                mean + sd * inverse_normal(p)
            }
        }
    }

    /// The range a sample can take.
    pub fn range(&self) -> (f64, f64) {
        match *self {
            Distribution::Uniform { lo, hi } => (lo, hi),
            Distribution::Normal { mean, sd } => (mean - 4.0 * sd, mean + 4.0 * sd),
        }
    }
}

/// The standard normal quantile (Acklam's rational approximation, relative error below 1.2e-9;
/// the coefficients as he published them).
#[allow(clippy::excessive_precision)]
fn inverse_normal(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e+01,
        2.209460984245205e+02,
        -2.759285104469687e+02,
        1.383577518672690e+02,
        -3.066479806614716e+01,
        2.506628277459239e+00,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e+01,
        1.615858368580409e+02,
        -1.556989798598866e+02,
        6.680131188771972e+01,
        -1.328068155288572e+01,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-03,
        -3.223964580411365e-01,
        -2.400758277161838e+00,
        -2.549732539343734e+00,
        4.374664141464968e+00,
        2.938163982698783e+00,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-03,
        3.224671290700398e-01,
        2.445134137142996e+00,
        3.754408661907416e+00,
    ];
    let lo = 0.02425;
    if p < lo {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if p <= 1.0 - lo {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -inverse_normal(1.0 - p)
    }
}

/// `fail METRIC OUTPUT > LIMIT`: a completed sample whose metric exceeds the limit fails.
#[derive(Debug, Clone, PartialEq)]
pub struct FailRule {
    pub metric: FailMetric,
    /// The tracked output (rms) or recorded signal (peak), by its trace column name.
    pub signal: String,
    /// In base units.
    pub limit: f64,
    pub span: Span,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FailMetric {
    /// Rms tracking error over the run.
    Rms,
    /// Rms tracking error over the last 20 % of the run.
    LateRms,
    /// Peak |value| of a recorded signal.
    Peak,
}

impl FailMetric {
    pub fn name(self) -> &'static str {
        match self {
            FailMetric::Rms => "rms",
            FailMetric::LateRms => "late_rms",
            FailMetric::Peak => "peak",
        }
    }
}

/// A state of one subsystem, addressed by name in a scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    pub subsystem: usize,
    pub name: String,
    pub index: StateRef,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Loop {
    Inner,
    Outer,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Command {
    pub subsystem: usize,
    pub loop_: Loop,
    /// Index among the regulated outputs of that loop.
    pub output: usize,
    pub name: String,
    pub signal: SignalGen,
}

/// Command generators live in the runtime (the simulation evaluates them); the spec names them.
pub use hac_signal::Signal as SignalGen;

#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    pub time: f64,
    pub action: EventAction,
    /// Where the action is written, for a vehicle's check of what it can represent.
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub enum EventAction {
    /// Linear model: (1.6) uncertainty of one subsystem.
    LinearUncertainty {
        subsystem: usize,
        lambda: Mat,
        psi_p: Mat,
    },
    /// Nonlinear model: changes of the vehicle itself, by the names its kind declares (the
    /// GHV's are the cases of thesis Sec. 4.6). The DSL does not know the names; the vehicle's
    /// check does (`hac::vehicle`), against [`PhysicalParameter`]s.
    PhysicalUncertainty(Vec<PhysicalSetting>),
    Adaptation {
        on: bool,
        subsystem: Option<usize>,
    },
    Limiter {
        on: bool,
        subsystem: Option<usize>,
    },
}

/// One `key = value` of a physical uncertainty: the value in base units, the dimension it was
/// written with (`None`: a bare number, which fits any), and where, so that the vehicle's
/// check of the key and the value is a located error.
impl EventAction {
    /// The action with its source locations cleared: what it does, for comparing two
    /// scenarios' flights (the same uncertainty written in two places is the same).
    pub fn without_spans(&self) -> EventAction {
        let mut a = self.clone();
        if let EventAction::PhysicalUncertainty(settings) = &mut a {
            for s in settings {
                s.key_span = Span::default();
                s.value_span = Span::default();
            }
        }
        a
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct PhysicalSetting {
    pub key: String,
    pub value: f64,
    pub dim: Option<Dim>,
    pub key_span: Span,
    pub value_span: Span,
}

/// A physical parameter a vehicle kind lets a scenario's `uncertainty` change: its name, its
/// dimension, what values make a vehicle (a scale factor must be positive), and what it does,
/// for the error that lists them. Declared by the vehicle, checked on the spec.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhysicalParameter {
    pub name: &'static str,
    pub dim: Dim,
    pub positive: bool,
    pub about: &'static str,
}

impl PhysicalParameter {
    /// Why `s` is not a value of this parameter, or `None`.
    pub fn refuse(&self, s: &PhysicalSetting) -> Option<String> {
        if let Some(d) = s.dim.filter(|d| *d != self.dim) {
            return Some(format!(
                "`{}` must be {}, found a quantity of dimension {d}",
                self.name,
                self.dim.describe()
            ));
        }
        if !s.value.is_finite() {
            return Some(format!("`{}` = {} is not finite", self.name, s.value));
        }
        if self.positive && s.value <= 0.0 {
            return Some(format!(
                "`{}` must be positive ({}), found {}",
                self.name, self.about, s.value
            ));
        }
        None
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Expect {
    Completes,
    Diverges { before: Option<f64> },
}

/// Data of a nonlinear evaluation model, by dotted key (`inertia.Ixx`), in base units.
#[derive(Debug, Clone)]
pub struct Vehicle {
    pub name: String,
    /// Where the block's name is, for errors about the vehicle as a whole.
    pub span: Span,
    pub values: Vec<(String, Mat)>,
    /// Where each key of `values` is written (same order), so that the model's checks of its
    /// keys are located errors.
    pub key_spans: Vec<Span>,
    /// The keys set to a string (`aircraft = "B747"`, property paths): each with its text and
    /// where the key is written. A key is in `values` or here, never both.
    pub texts: Vec<(String, String, Span)>,
    /// Line and column (1-based) of every key, for errors found after lowering, where the
    /// source is gone (a property JSBSim does not have).
    pub line_cols: Vec<(String, usize, usize)>,
}

impl Vehicle {
    /// The string a key is set to.
    pub fn text(&self, key: &str) -> Option<&str> {
        self.texts
            .iter()
            .find(|(k, ..)| k == key)
            .map(|(_, t, _)| t.as_str())
    }

    /// Line and column (1-based) where `key` is written.
    pub fn line_col(&self, key: &str) -> Option<(usize, usize)> {
        self.line_cols
            .iter()
            .find(|(k, ..)| k == key)
            .map(|(_, l, c)| (*l, *c))
    }

    /// Every key, numeric and string, with where it is written (spec order within each kind).
    pub fn keys(&self) -> impl Iterator<Item = (&str, Span)> {
        self.values
            .iter()
            .zip(&self.key_spans)
            .map(|((k, _), s)| (k.as_str(), *s))
            .chain(self.texts.iter().map(|(k, _, s)| (k.as_str(), *s)))
    }

    pub fn get(&self, key: &str) -> Option<&Mat> {
        self.values.iter().find(|(k, _)| k == key).map(|(_, v)| v)
    }

    /// Where `key` is written, or the block's name when it is not (a missing key).
    pub fn span_of(&self, key: &str) -> Span {
        self.keys()
            .find(|(k, _)| *k == key)
            .map_or(self.span, |(_, s)| s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generators() {
        let d = SignalGen::Doublet {
            amplitude: 2.0,
            at: 1.0,
            width: 2.0,
        };
        assert_eq!(
            [0.5, 1.0, 2.9, 3.0, 4.9, 5.0].map(|t| d.value(t)),
            [0.0, 2.0, 2.0, -2.0, -2.0, 0.0]
        );
        let s = SignalGen::Square {
            amplitude: 1.0,
            period: 20.0,
            at: 0.0,
            offset: 0.0,
        };
        assert_eq!(
            [0.0, 9.9, 10.0, 19.9, 20.0].map(|t| s.value(t)),
            [1.0, 1.0, -1.0, -1.0, 1.0]
        );
        let r = SignalGen::Ramp {
            slope: 2.0,
            at: 1.0,
            until: Some(3.0),
        };
        assert_eq!([0.0, 2.0, 5.0].map(|t| r.value(t)), [0.0, 2.0, 4.0]);
        let tb = SignalGen::Table {
            times: vec![0.0, 10.0],
            values: vec![0.0, 5.0],
        };
        assert_eq!([-1.0, 5.0, 11.0].map(|t| tb.value(t)), [0.0, 2.5, 5.0]);
    }
}
