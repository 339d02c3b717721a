//! The generic (dynamic-size) sampled-data controller: the complete law of thesis Sec. 3.5.3 and
//! 3.6.3, the reference implementation that generated code is tested against.
//!
//! # Signals and conventions
//! Integral-augmented inner loop (2.4): `x = [x_p; x_e]` (n), `u` (m), `y = C x = [y_p; x_e]`
//! (p = l + n_e), `B_cmd = [0; I]`. `C` must have the (2.4) structure (its last `n_e` rows are
//! `[0 I]`, selecting the last `n_e` states) and so must `B_cmd`; [`ControllerData::new`] checks it.
//! The integrator `x_e' = z_p,cmd - z_p` is a controller state (it is software, not plant):
//! [`Controller::step`] takes the measured `y_p` (l) and the regulated `z_p` (n_e) separately and
//! integrates `x_e` itself, exactly over the hold, together with the reference models.
//! Outer loop (optional): `x_gm` (n_g), `y_g` (p_g), `z_g` (n_eg), forward-loop integrator
//! `x_fm` (n_f = n_eg). `xbar_m = [x_m; x_gm; x_fm]`.
//!
//! # Continuous law (with outer loop closed)
//! ```text
//! e_y     = y - C x_m = [y_p; x_e] - C x_m          e_gy = y_g - C_g x_gm
//! r       = Kbar^T xbar_m - r_lim,   r_lim = -k_r gamma K_lim xbar_m        (3.16), (3.90)-(3.91)
//! z_g,cmd = (1 - gamma) z'_g,cmd + gamma K_lim xbar_m                       (3.94)-(3.96)
//! z_p,cmd = r + S_g e_gy                                                    (3.19)-(3.20)
//! x_m'    = A_m x_m + B_cmd r - L e_y + B_d x_gm,   A_m = A + B K_x^T       (3.2)
//! x_gm'   = B_g x_m + A_g x_gm - L_y e_y - L_g e_gy                         (3.4)
//! x_fm'   = z_g,cmd - C_gz x_gm        (3.7) with B_f1 = I, B_f2 = -C_gz (THESIS-NOTES C)
//! x_e'    = z_p,cmd - z_p                                                   (2.1)
//! u       = (K_x + Theta)^T x_m                                             (2.9)
//! Theta'  = -Gamma x_m (S_1 e_y)^T sgn(Lambda)                              (2.57)
//! ```
//! Inner loop only, or outer loop switched open ([`Controller::set_outer_loop`]): the Sec. 2 law
//! alone, `r = z_p,cmd = command`, `x_m' = A_m x_m + B_cmd r - L e_y` (no `B_d x_gm`), `x_gm` and
//! `x_fm` frozen (no wind-up; they resume where they were when the loop is closed again, which
//! is not bumpless: the plant's `x_g` has moved meanwhile), no limiter.
//! `gamma = max_i ramp(|xbar_m[idx_i]|)`, ramp 0 for `|x| <= inside`, 1 for `|x| >= outside`,
//! linear between; `gamma = 0` when the limiter is absent or switched off.
//!
//! # Sampled data (DESIGN.md section 3)
//! Over each sample `[t_k, t_k + dt)` the inputs are held. Write the controller state
//! `z = [x_m; x_gm; x_fm; x_e]` (N) and the held input
//! `w = [y_p; z_p; y_g; c_g; c_r]` with `c_g` (n_f) and `c_r` (n_e):
//! closed outer loop: `c_g = (1 - gamma_k) z'_g,cmd + v_k`, `c_r = k_r v_k`, `v_k = gamma_k K_lim
//! xbar_m(t_k)`, so `r = Kbar^T xbar_m + c_r` and `x_fm' = c_g - C_gz x_gm`; open / inner only:
//! `c_g = 0`, `c_r = command`, `r = c_r`. Then the law above is exactly one linear system
//! ```text
//! z' = A_ref z + B_ref w        (one (A_ref, B_ref) per mode: outer loop closed / open)
//! ```
//! whose rows are those of the continuous law with `e_y`, `e_gy`, `r`, `z_p,cmd` substituted.
//! The limiter's gamma-dependent terms are the only nonlinearity: gamma and `v_k` are evaluated at
//! `t_k` and held over the sample like the measurements (a zero-order hold on the limiter's
//! contribution), which keeps `A_ref` constant. At construction, for each mode,
//! ```text
//! expm([[F, I], [0, 0]] dt) = [[e^{F dt}, int_0^dt e^{F s} ds], [0, I]],  F = [[A_ref, B_ref], [0, 0]]
//! z_{k+1}           = Phi z_k + G w_k                  (Phi, G: blocks of e^{F dt}; exact ZOH)
//! int_0^dt z(s) ds  = W_z z_k + W_w w_k                (blocks of the integral; exact)
//! ```
//! computed by a Padé(13) scaling-and-squaring exponential (`expm.rs`), accurate for the stiff CRM
//! gains (eigenvalues near -5e4 at dt = 1e-3; tested against a fine RK4).
//! The adaptive law is integrated with the same hold: the integral of `e_y` over the sample is
//! exact for the held model (`int e_y = [y_p dt; int x_e] - C int x_m`), applied as one map formed
//! at construction, `int e_y = E_z W_z z_k + (E_z W_w + E_w dt) w_k` with `e_y = E_z z + E_w w`
//! (the cancellation of `y` against `C x_m` then happens once, in the map's entries), and `x_m` is
//! taken at the trapezoid mean of its two ends:
//! ```text
//! Theta_{k+1} = Theta_k - Gamma (x_m,k + x_m,k+1)/2 (S_1 int_0^dt e_y ds)^T sgn(Lambda)
//! ```
//! (with stiff L, `e_y` decays within the sample in the model, so a trapezoid on `e_y` itself
//! would over-weight `e_y(t_k)` by a large factor; the error of the form above is of second order
//! in the change of `x_m` over a sample). `u_k = (K_x + Theta_k)^T x_m,k` is applied over the
//! sample. All outputs are those at `t_k`.

//!
//! # The robust additions (issue 16, docs/robust-adaptation.md)
//! Set with [`ControllerData::with_robust`]; [`Robust::none`] (the default) is the law above, bit
//! for bit. With input limits the output is `u_k = clamp(u_k-1 + clamp(u_cmd,k - u_k-1, +-rate
//! dt), min, max)` ([`crate::fixed::limit_input`]), `u_cmd,k = (K_x + Theta_k)^T x_m,k`, and
//! `u_k-1` is a state. `Saturation::Hedge` appends `h = u_cmd - u` (m) to the held input `w`, with
//! `-B` in the `x_m` rows of `B_ref` (pseudo-control hedging, exact over the hold);
//! `Saturation::Freeze` holds column j of Theta in a sample where input j is limited. A
//! [`Projection`] replaces the update of each column by its smooth Gamma-projection and the
//! `Gamma^-1`-norm safeguard onto `|theta_j| <= radius_j` ([`crate::fixed::smooth_projection`],
//! [`crate::fixed::ball_projection`]), in that order, with Gamma's eigenbasis computed once, by `with_robust`.

pub mod expm;

#[cfg(test)]
mod tests;

use nalgebra::{DMatrix, DVector};

/// Inner-loop data (2.4), (2.8), (2.9), (2.57).
#[derive(Clone, Debug, PartialEq)]
pub struct InnerLoop {
    /// Augmented A (n x n).
    pub a: DMatrix<f64>,
    /// Augmented B (n x m).
    pub b: DMatrix<f64>,
    /// Augmented C (p x n), last n_e rows `[0 I]`.
    pub c: DMatrix<f64>,
    /// B_cmd (n x n_e) = `[0; I]`.
    pub b_cmd: DMatrix<f64>,
    /// Baseline gain K_x (n x m), `u = K_x^T x`.
    pub k_x: DMatrix<f64>,
    /// CRM gain L (n x p).
    pub l: DMatrix<f64>,
    /// S_1 (m x p).
    pub s1: DMatrix<f64>,
    /// Adaptation rate Gamma (n x n).
    pub gamma: DMatrix<f64>,
    /// Diagonal of sgn(Lambda) (m), entries +1 or -1.
    pub sign_lambda: DVector<f64>,
}

/// Outer-loop data (3.2), (3.4), (3.16)-(3.20).
#[derive(Clone, Debug, PartialEq)]
pub struct OuterLoop {
    /// B_d = [B_gd; 0] (n x n_g).
    pub b_d: DMatrix<f64>,
    /// B_g (n_g x n).
    pub b_g: DMatrix<f64>,
    /// A_g (n_g x n_g).
    pub a_g: DMatrix<f64>,
    /// C_g (p_g x n_g).
    pub c_g: DMatrix<f64>,
    /// C_gz (n_eg x n_g).
    pub c_gz: DMatrix<f64>,
    /// L_g (n_g x p_g).
    pub l_g: DMatrix<f64>,
    /// L_y (n_g x p).
    pub l_y: DMatrix<f64>,
    /// S_g (n_e x p_g).
    pub s_g: DMatrix<f64>,
    /// Forward-loop gain Kbar (3.17) ((n + n_g + n_eg) x n_e), `r_cmd = Kbar^T xbar_m`.
    pub k_bar: DMatrix<f64>,
}

/// One limit of the modulation function.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limit {
    /// Index into `xbar_m = [x_m; x_gm; x_fm]`.
    pub index: usize,
    /// `|x| <= inside`: this limit contributes 0.
    pub inside: f64,
    /// `|x| >= outside`: this limit contributes 1.
    pub outside: f64,
}

impl Limit {
    /// Linear ramp from 0 at `|x| <= inside` to 1 at `|x| >= outside`.
    pub fn ramp(&self, x: f64) -> f64 {
        let a = x.abs();
        if a <= self.inside {
            0.0
        } else if a >= self.outside {
            1.0
        } else {
            (a - self.inside) / (self.outside - self.inside)
        }
    }
}

/// State limiter data (3.90)-(3.96). Requires an outer loop with n_eg = n_e.
#[derive(Clone, Debug, PartialEq)]
pub struct Limiter {
    /// K_lim (n_e x (n + n_g + n_f)).
    pub k_lim: DMatrix<f64>,
    /// k_r (n_e x n_e).
    pub k_r: DMatrix<f64>,
    /// Limits; gamma is the maximum of their ramps.
    pub limits: Vec<Limit>,
}

/// Position and rate limits of one input, in the design's coordinates (deviation from trim).
/// Unlimited sides are infinite.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InputLimit {
    /// Lower position limit (< 0: the trim lies inside).
    pub min: f64,
    /// Upper position limit (> 0).
    pub max: f64,
    /// Rate limit (> 0, per second).
    pub rate: f64,
}

/// What the adaptation does while the output limiter changes the law's command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Saturation {
    /// The thesis's law: Theta adapts on the error the limits cause.
    Ignore,
    /// Column j of Theta is held while input j is limited.
    Freeze,
    /// Pseudo-control hedging: the reference model is driven by the achieved input,
    /// `x_m' = ... - B (u_cmd - u)`.
    Hedge,
}

/// Projection of each column of Theta onto `|theta_j| <= radius_j` (see
/// [`crate::fixed::smooth_projection`] and [`crate::fixed::ball_projection`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Projection {
    /// Per column (input): the radius Theta never leaves (m entries, finite, > 0).
    pub radius: DVector<f64>,
    /// epsilon of the smooth projection (0 < eps <= 10): it starts acting at
    /// `radius / sqrt(1 + eps)`.
    pub tolerance: f64,
}

/// The robust additions to the law (issue 16): the output limiter, the saturation handling and
/// the projection. [`Robust::none`] is the thesis's law.
#[derive(Clone, Debug, PartialEq)]
pub struct Robust {
    /// One per input, or empty for no output limiter.
    pub limits: Vec<InputLimit>,
    /// What the adaptation does when the limiter acts.
    pub saturation: Saturation,
    /// Projection of Theta, if any.
    pub projection: Option<Projection>,
    /// Back-calculation of the integrators from the withheld command, if any.
    pub anti_windup: Option<AntiWindup>,
}

/// Back-calculation anti-windup of the controller's integrators (K. J. Astrom and L. Rundqwist,
/// *Integrator windup and how to avoid it*, ACC 1989; Astrom and Hagglund, *Advanced PID
/// Control*, 2006, sec. 3.5): the withheld command `h = u_cmd - u` drives the integrators back,
/// `x_e' += -inner h` and the same on `x_em` (so `e_y`, and with it the adaptation, never sees
/// it), `x_fm' += -outer h`. Hedging keeps the reference model's dynamic states consistent with
/// the limited input; the integrators are not states of the plant, and this keeps them from
/// integrating a command the actuators cannot follow.
#[derive(Clone, Debug, PartialEq)]
pub struct AntiWindup {
    /// n_e x m.
    pub inner: DMatrix<f64>,
    /// n_f x m (0 x m without an outer loop).
    pub outer: DMatrix<f64>,
}

impl Robust {
    /// The thesis's law: no limits, no projection.
    pub fn none() -> Robust {
        Robust {
            limits: Vec::new(),
            saturation: Saturation::Ignore,
            projection: None,
            anti_windup: None,
        }
    }
    /// Hedged: the reference model is driven by the achieved input.
    pub fn hedged(&self) -> bool {
        self.saturation == Saturation::Hedge && !self.limits.is_empty()
    }
    /// The held input carries the withheld command `u_cmd - u`: for hedging, for the
    /// anti-windup, or both.
    pub fn carries_withheld(&self) -> bool {
        !self.limits.is_empty() && (self.hedged() || self.anti_windup.is_some())
    }
}

/// Dimensions of a validated [`ControllerData`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dims {
    /// Augmented inner state.
    pub n: usize,
    /// Inputs.
    pub m: usize,
    /// Inner measured outputs incl. x_e.
    pub p: usize,
    /// Measured plant outputs y_p (p - n_e).
    pub l: usize,
    /// Inner regulated outputs (integrators).
    pub n_e: usize,
    /// Outer states (0 without outer loop).
    pub n_g: usize,
    /// Outer measured outputs.
    pub p_g: usize,
    /// Outer regulated outputs = forward-loop integrators.
    pub n_f: usize,
    /// Entries of the hedge block of the held input (m when hedging, else 0).
    pub n_h: usize,
}

impl Dims {
    /// Length of `xbar_m = [x_m; x_gm; x_fm]`.
    pub fn n_bar(&self) -> usize {
        self.n + self.n_g + self.n_f
    }
    fn n_state(&self) -> usize {
        self.n_bar() + self.n_e
    }
    fn n_input(&self) -> usize {
        self.l + self.n_e + self.p_g + self.n_f + self.n_e + self.n_h
    }
}

/// Why controller data was rejected.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DataError {
    /// A matrix has the wrong shape.
    #[error("`{name}` is {got_rows}x{got_cols}, expected {want_rows}x{want_cols}")]
    Shape {
        /// Field name.
        name: &'static str,
        /// Actual rows.
        got_rows: usize,
        /// Actual columns.
        got_cols: usize,
        /// Expected rows.
        want_rows: usize,
        /// Expected columns.
        want_cols: usize,
    },
    /// A matrix has a NaN or infinite entry.
    #[error("`{name}` has a non-finite entry at ({row}, {col})")]
    NonFinite {
        /// Field name.
        name: &'static str,
        /// Row.
        row: usize,
        /// Column.
        col: usize,
    },
    /// The sample period is not finite and positive.
    #[error("sample period dt = {0} must be finite and positive")]
    SamplePeriod(f64),
    /// A sign(Lambda) entry is not +-1.
    #[error("sign(Lambda) entry {index} is {value}, expected +1 or -1")]
    Sign {
        /// Entry.
        index: usize,
        /// Value.
        value: f64,
    },
    /// A structural requirement fails.
    #[error("{0}")]
    Structure(&'static str),
    /// A limit is malformed.
    #[error("limit {which}: index {index} (xbar_m has {n_bar} entries), inside {inside}, outside {outside}: need index < n_bar and 0 <= inside < outside, finite")]
    Limit {
        /// Position in the list.
        which: usize,
        /// Its index.
        index: usize,
        /// Length of xbar_m.
        n_bar: usize,
        /// Inside bound.
        inside: f64,
        /// Outside bound.
        outside: f64,
    },
    /// The robust additions are malformed.
    #[error("robust law: {0}")]
    Robust(String),
    /// The measurement ranges are malformed.
    #[error("measurement ranges: {0}")]
    Ranges(String),
    /// The matrix exponential failed (non-finite result).
    #[error(
        "discretisation failed: matrix exponential of the reference-model dynamics is not finite"
    )]
    Discretisation,
}

/// Why a step was rejected (the controller state is left untouched).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum StepError {
    /// An input slice has the wrong length.
    #[error("input `{name}` has {got} entries, expected {want}")]
    Length {
        /// Input name.
        name: &'static str,
        /// Actual length.
        got: usize,
        /// Expected length.
        want: usize,
    },
    /// An input entry is NaN or infinite.
    #[error("input `{name}`[{index}] is not finite")]
    NonFinite {
        /// Input name.
        name: &'static str,
        /// Entry.
        index: usize,
    },
    /// An input entry is finite but beyond [`crate::fixed::MAGNITUDE_LIMIT`] in magnitude.
    #[error("input `{name}`[{index}] exceeds 1e150 in magnitude")]
    OutOfRange {
        /// Input name.
        name: &'static str,
        /// Entry.
        index: usize,
    },
    /// A measurement lies outside its sensor range ([`ControllerData::with_ranges`]).
    #[error("input `{name}`[{index}] is outside its sensor range")]
    Sensor {
        /// Input name (`y_p`, `z_p`, `y_g`).
        name: &'static str,
        /// Entry.
        index: usize,
    },
    /// The updated state would not be finite or would exceed
    /// [`crate::fixed::MAGNITUDE_LIMIT`] (e.g. Theta overflow); it is not committed, so later
    /// steps start from the last good state.
    #[error(
        "controller state would become non-finite or exceed 1e150 in magnitude (not committed)"
    )]
    StateNonFinite,
}

fn check(name: &'static str, m: &DMatrix<f64>, rows: usize, cols: usize) -> Result<(), DataError> {
    if m.nrows() != rows || m.ncols() != cols {
        return Err(DataError::Shape {
            name,
            got_rows: m.nrows(),
            got_cols: m.ncols(),
            want_rows: rows,
            want_cols: cols,
        });
    }
    for j in 0..cols {
        for i in 0..rows {
            if !m[(i, j)].is_finite() {
                return Err(DataError::NonFinite {
                    name,
                    row: i,
                    col: j,
                });
            }
        }
    }
    Ok(())
}

/// Everything the law needs for one subsystem. Construct with [`ControllerData::new`], which
/// validates shapes, finiteness and structure.
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerData {
    dt: f64,
    inner: InnerLoop,
    outer: Option<OuterLoop>,
    limiter: Option<Limiter>,
    robust: Robust,
    ranges: Option<Ranges>,
    /// Gamma's eigenbasis (row-major) and eigenvalues, when the robust law projects.
    basis: Option<(Vec<f64>, Vec<f64>)>,
    dims: Dims,
}

impl ControllerData {
    /// Validate and bundle. Never panics.
    pub fn new(
        dt: f64,
        inner: InnerLoop,
        outer: Option<OuterLoop>,
        limiter: Option<Limiter>,
    ) -> Result<Self, DataError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(DataError::SamplePeriod(dt));
        }
        let n = inner.a.nrows();
        let m = inner.b.ncols();
        let p = inner.c.nrows();
        let n_e = inner.b_cmd.ncols();
        if n == 0 || m == 0 || n_e == 0 {
            return Err(DataError::Structure(
                "A, B and B_cmd must be non-empty (n, m, n_e >= 1)",
            ));
        }
        if n_e > p || n_e > n {
            return Err(DataError::Structure(
                "n_e (columns of B_cmd) exceeds the outputs p or the states n",
            ));
        }
        check("A", &inner.a, n, n)?;
        check("B", &inner.b, n, m)?;
        check("C", &inner.c, p, n)?;
        check("B_cmd", &inner.b_cmd, n, n_e)?;
        check("K_x", &inner.k_x, n, m)?;
        check("L", &inner.l, n, p)?;
        check("S_1", &inner.s1, m, p)?;
        check("Gamma", &inner.gamma, n, n)?;
        if inner.sign_lambda.len() != m {
            return Err(DataError::Shape {
                name: "sign_lambda",
                got_rows: inner.sign_lambda.len(),
                got_cols: 1,
                want_rows: m,
                want_cols: 1,
            });
        }
        for (i, &s) in inner.sign_lambda.iter().enumerate() {
            if s != 1.0 && s != -1.0 {
                return Err(DataError::Sign { index: i, value: s });
            }
        }
        let l = p - n_e;
        let np = n - n_e;
        for i in 0..n {
            for j in 0..n_e {
                let want = if i == np + j { 1.0 } else { 0.0 };
                if inner.b_cmd[(i, j)] != want {
                    return Err(DataError::Structure("B_cmd must be [0; I] as in (2.4)"));
                }
            }
        }
        for i in 0..n_e {
            for j in 0..n {
                let want = if j == np + i { 1.0 } else { 0.0 };
                if inner.c[(l + i, j)] != want {
                    return Err(DataError::Structure(
                        "the last n_e rows of C must be [0 I] (y = [y_p; x_e], (2.4))",
                    ));
                }
            }
        }
        let (n_g, p_g, n_f) = match &outer {
            None => (0, 0, 0),
            Some(o) => {
                let n_g = o.a_g.nrows();
                let p_g = o.c_g.nrows();
                let n_f = o.c_gz.nrows();
                if n_g == 0 || n_f == 0 {
                    return Err(DataError::Structure(
                        "outer loop needs n_g >= 1 and n_eg >= 1",
                    ));
                }
                check("B_d", &o.b_d, n, n_g)?;
                check("B_g", &o.b_g, n_g, n)?;
                check("A_g", &o.a_g, n_g, n_g)?;
                check("C_g", &o.c_g, p_g, n_g)?;
                check("C_gz", &o.c_gz, n_f, n_g)?;
                check("L_g", &o.l_g, n_g, p_g)?;
                check("L_y", &o.l_y, n_g, p)?;
                check("S_g", &o.s_g, n_e, p_g)?;
                check("Kbar", &o.k_bar, n + n_g + n_f, n_e)?;
                (n_g, p_g, n_f)
            }
        };
        let dims = Dims {
            n,
            m,
            p,
            l,
            n_e,
            n_g,
            p_g,
            n_f,
            n_h: 0,
        };
        if let Some(lim) = &limiter {
            if outer.is_none() {
                return Err(DataError::Structure("the limiter needs an outer loop"));
            }
            if n_f != n_e {
                return Err(DataError::Structure(
                    "the limiter (3.92) needs n_eg = n_ep (K_lim serves r_lim and z_g,lim)",
                ));
            }
            check("K_lim", &lim.k_lim, n_e, dims.n_bar())?;
            check("k_r", &lim.k_r, n_e, n_e)?;
            if lim.limits.is_empty() {
                return Err(DataError::Structure("the limiter needs at least one limit"));
            }
            for (which, lm) in lim.limits.iter().enumerate() {
                let ok = lm.index < dims.n_bar()
                    && lm.inside.is_finite()
                    && lm.outside.is_finite()
                    && lm.inside >= 0.0
                    && lm.inside < lm.outside;
                if !ok {
                    return Err(DataError::Limit {
                        which,
                        index: lm.index,
                        n_bar: dims.n_bar(),
                        inside: lm.inside,
                        outside: lm.outside,
                    });
                }
            }
        }
        Ok(Self {
            dt,
            inner,
            outer,
            limiter,
            robust: Robust::none(),
            ranges: None,
            basis: None,
            dims,
        })
    }

    /// The same data with the robust additions, validated: limits one per input (or none) with
    /// `min < 0 < max` and `rate > 0`; saturation handling only with limits; a projection
    /// radius per input, finite and positive, a tolerance in (0, 10], and Gamma symmetric
    /// positive definite (the projection's norm is Gamma's).
    pub fn with_robust(mut self, robust: Robust) -> Result<Self, DataError> {
        let m = self.dims.m;
        let bad = |s: String| Err(DataError::Robust(s));
        if !robust.limits.is_empty() && robust.limits.len() != m {
            return bad(format!(
                "{} input limits for {m} inputs",
                robust.limits.len()
            ));
        }
        for (j, lm) in robust.limits.iter().enumerate() {
            if lm.min.is_nan() || lm.max.is_nan() || !(lm.min < 0.0 && 0.0 < lm.max) {
                return bad(format!(
                    "input {j}: limits [{}, {}] do not contain the trim (0)",
                    lm.min, lm.max
                ));
            }
            if lm.rate.is_nan() || lm.rate <= 0.0 {
                return bad(format!(
                    "input {j}: rate limit {} must be positive",
                    lm.rate
                ));
            }
        }
        if robust.saturation != Saturation::Ignore && robust.limits.is_empty() {
            return bad("saturation handling (freeze, hedge) needs input limits".into());
        }
        if let Some(pj) = &robust.projection {
            if pj.radius.len() != m {
                return bad(format!(
                    "{} projection radii for {m} inputs",
                    pj.radius.len()
                ));
            }
            if let Some(r) = pj.radius.iter().find(|r| !(r.is_finite() && **r > 0.0)) {
                return bad(format!("projection radius {r} must be finite and positive"));
            }
            if !(pj.tolerance > 0.0 && pj.tolerance <= 10.0) {
                return bad(format!(
                    "projection tolerance {} must be in (0, 10]",
                    pj.tolerance
                ));
            }
        }
        self.basis = match robust.projection {
            Some(_) => Some(gamma_basis(&self.inner.gamma)?),
            None => None,
        };
        if let Some(aw) = &robust.anti_windup {
            if robust.limits.is_empty() {
                return bad(
                    "anti-windup acts on the withheld command and needs input limits".into(),
                );
            }
            let (n_e, n_f) = (self.dims.n_e, self.dims.n_f);
            if aw.inner.shape() != (n_e, m) || aw.outer.shape() != (n_f, m) {
                return bad(format!(
                    "anti-windup gains are {:?} and {:?}, want ({n_e}, {m}) and ({n_f}, {m})",
                    aw.inner.shape(),
                    aw.outer.shape()
                ));
            }
            if aw
                .inner
                .iter()
                .chain(aw.outer.iter())
                .any(|v| !v.is_finite())
            {
                return bad("anti-windup gains must be finite".into());
            }
        }
        self.dims.n_h = if robust.carries_withheld() { m } else { 0 };
        self.robust = robust;
        Ok(self)
    }

    /// Adds the valid range of each measurement (`sensor` blocks of the spec): a step with a
    /// measurement outside its range is refused ([`StepError::Sensor`]) and leaves the state as
    /// it was. Each range must contain the trim (0) and be ordered; NaN is refused.
    pub fn with_ranges(mut self, ranges: Ranges) -> Result<Self, DataError> {
        let d = self.dims;
        for (name, r, want) in [
            ("y_p", &ranges.y_p, d.l),
            ("z_p", &ranges.z_p, d.n_e),
            ("y_g", &ranges.y_g, d.p_g),
        ] {
            if r.min.len() != want || r.max.len() != want {
                return Err(DataError::Ranges(format!(
                    "{} and {} bounds for `{name}`, which has {want} entries",
                    r.min.len(),
                    r.max.len()
                )));
            }
            if let Some((i, (lo, hi))) = r
                .min
                .iter()
                .zip(&r.max)
                .enumerate()
                .find(|(_, (lo, hi))| lo.is_nan() || hi.is_nan() || !(**lo < 0.0 && 0.0 < **hi))
            {
                return Err(DataError::Ranges(format!(
                    "`{name}`[{i}]: [{lo}, {hi}] does not contain the trim (0)"
                )));
            }
        }
        self.ranges = ranges.limits_anything().then_some(ranges);
        Ok(self)
    }

    /// The measurement ranges, if any limits a measurement.
    pub fn ranges(&self) -> Option<&Ranges> {
        self.ranges.as_ref()
    }

    /// Sample period.
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// Inner-loop data.
    pub fn inner(&self) -> &InnerLoop {
        &self.inner
    }
    /// Outer-loop data, if any.
    pub fn outer(&self) -> Option<&OuterLoop> {
        self.outer.as_ref()
    }
    /// Limiter data, if any.
    pub fn limiter(&self) -> Option<&Limiter> {
        self.limiter.as_ref()
    }
    /// Dimensions.
    pub fn dims(&self) -> Dims {
        self.dims
    }
    /// The robust additions ([`Robust::none`] unless [`ControllerData::with_robust`] set them).
    pub fn robust(&self) -> &Robust {
        &self.robust
    }
}

/// The valid range of every entry of each measured input of a step, about the trim (`-inf`,
/// `+inf` for an entry without one).
#[derive(Clone, Debug, PartialEq)]
pub struct Ranges {
    /// Inner measured outputs (l).
    pub y_p: Bounds,
    /// Inner regulated outputs (n_e).
    pub z_p: Bounds,
    /// Outer measured outputs (p_g).
    pub y_g: Bounds,
}

/// Lower and upper bounds, one of each per entry.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Bounds {
    /// Smallest valid value of each entry.
    pub min: Vec<f64>,
    /// Largest valid value of each entry.
    pub max: Vec<f64>,
}

impl Bounds {
    /// From `(min, max)` pairs.
    pub fn from_pairs(pairs: &[(f64, f64)]) -> Bounds {
        Bounds {
            min: pairs.iter().map(|p| p.0).collect(),
            max: pairs.iter().map(|p| p.1).collect(),
        }
    }
}

impl Ranges {
    /// Does any entry have a finite bound?
    pub fn limits_anything(&self) -> bool {
        [&self.y_p, &self.z_p, &self.y_g]
            .iter()
            .flat_map(|b| b.min.iter().chain(&b.max))
            .any(|v| v.is_finite())
    }
}

/// `Gamma = V diag(d) V^T` for the projection's norm: `V` row-major (n x n) and `d` (n, > 0).
/// An error when Gamma is not symmetric positive definite.
fn gamma_basis(gamma: &DMatrix<f64>) -> Result<(Vec<f64>, Vec<f64>), DataError> {
    let n = gamma.nrows();
    let asym = (gamma - gamma.transpose()).amax();
    if asym > 1e-12 * gamma.amax() {
        return Err(DataError::Robust(format!(
            "projection needs a symmetric Gamma (max |Gamma - Gamma^T| = {asym:e})"
        )));
    }
    let eig = nalgebra::SymmetricEigen::new(gamma.clone());
    if let Some(d) = eig
        .eigenvalues
        .iter()
        .find(|d| (**d).partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater))
    {
        return Err(DataError::Robust(format!(
            "projection needs a positive definite Gamma (eigenvalue {d:e})"
        )));
    }
    let mut basis = Vec::with_capacity(n * n);
    for i in 0..n {
        for k in 0..n {
            basis.push(eig.eigenvectors[(i, k)]);
        }
    }
    Ok((basis, eig.eigenvalues.iter().copied().collect()))
}

/// Offsets of the blocks of `zeta = [z; w]`.
#[derive(Clone, Copy, Debug)]
struct Layout {
    xm: usize,
    xgm: usize,
    xfm: usize,
    xe: usize,
    yp: usize,
    zp: usize,
    yg: usize,
    cg: usize,
    cr: usize,
    h: usize,
    total: usize,
}

impl Layout {
    fn new(d: &Dims) -> Self {
        let xm = 0;
        let xgm = xm + d.n;
        let xfm = xgm + d.n_g;
        let xe = xfm + d.n_f;
        let yp = xe + d.n_e;
        let zp = yp + d.l;
        let yg = zp + d.n_e;
        let cg = yg + d.p_g;
        let cr = cg + d.n_f;
        let h = cr + d.n_e;
        let total = h + d.n_h;
        Self {
            xm,
            xgm,
            xfm,
            xe,
            yp,
            zp,
            yg,
            cg,
            cr,
            h,
            total,
        }
    }
}

/// One mode's continuous and discrete model.
#[derive(Clone, Debug)]
struct Mode {
    /// `[A_ref | B_ref]`, N x (N + q).
    cont: DMatrix<f64>,
    phi: DMatrix<f64>,
    g: DMatrix<f64>,
    /// `int_0^dt z ds = W_z z_k + W_w w_k`: the step reads it only through the error integral's
    /// maps below; kept for the discretisation's test against a fine integration.
    #[cfg_attr(not(test), allow(dead_code))]
    wz: DMatrix<f64>,
    #[cfg_attr(not(test), allow(dead_code))]
    ww: DMatrix<f64>,
    /// The error integral's maps: `int_0^dt e_y ds = eyz z_k + eyw w_k`, `eyz = E_z W_z`,
    /// `eyw = E_z W_w + E_w dt` (`E_Y = [E_z E_w]`), formed once here in place of `int z` and
    /// `E_Y [int z; w dt]` every sample. `e_y = y - C x_m` is the small difference of large
    /// terms, and so is its integral; in the fused map the cancellation happens once, in the
    /// matrices' entries, not in every sample's sums (which matters most in single precision:
    /// docs/c-target.md), and it costs `p (N + q)` multiply-adds instead of `N (N + q) + p (N + q)`.
    eyz: DMatrix<f64>,
    eyw: DMatrix<f64>,
    /// r as a row map on zeta (n_e x (N + q)).
    r: DMatrix<f64>,
    /// z_p,cmd as a row map on zeta.
    zc: DMatrix<f64>,
}

fn set_block(dst: &mut DMatrix<f64>, r0: usize, c0: usize, src: &DMatrix<f64>, scale: f64) {
    for j in 0..src.ncols() {
        for i in 0..src.nrows() {
            dst[(r0 + i, c0 + j)] += scale * src[(i, j)];
        }
    }
}

fn build_mode(
    data: &ControllerData,
    lay: &Layout,
    ey: &DMatrix<f64>,
    eg: &DMatrix<f64>,
    closed: bool,
) -> Result<Mode, DataError> {
    let d = &data.dims;
    let inn = &data.inner;
    let nn = d.n_state();
    let q = d.n_input();
    let t = lay.total;
    let id_e = DMatrix::<f64>::identity(d.n_e, d.n_e);
    // r and z_p,cmd as maps on zeta
    let mut r = DMatrix::<f64>::zeros(d.n_e, t);
    set_block(&mut r, 0, lay.cr, &id_e, 1.0);
    let mut zc;
    if closed {
        let o = data
            .outer
            .as_ref()
            .ok_or(DataError::Structure("no outer loop"))?;
        set_block(&mut r, 0, 0, &o.k_bar.transpose(), 1.0);
        zc = r.clone();
        zc += &o.s_g * eg;
    } else {
        zc = r.clone();
    }
    let mut m = DMatrix::<f64>::zeros(nn, t);
    // x_m' = A_m x_m + B_cmd r - L e_y + B_d x_gm
    let a_m = &inn.a + &inn.b * inn.k_x.transpose();
    set_block(&mut m, lay.xm, lay.xm, &a_m, 1.0);
    set_block(&mut m, lay.xm, 0, &(&inn.b_cmd * &r), 1.0);
    set_block(&mut m, lay.xm, 0, &(&inn.l * ey), -1.0);
    // Hedging: - B (u_cmd - u), the part of the command the limiter withheld.
    if d.n_h > 0 && data.robust.hedged() {
        set_block(&mut m, lay.xm, lay.h, &inn.b, -1.0);
    }
    // Anti-windup: the same back-calculation on x_e and on x_em (the last n_e states of x_m),
    // so that e_y does not see it; x_fm's below.
    if let (true, Some(aw)) = (d.n_h > 0, &data.robust.anti_windup) {
        set_block(&mut m, lay.xm + d.n - d.n_e, lay.h, &aw.inner, -1.0);
        set_block(&mut m, lay.xe, lay.h, &aw.inner, -1.0);
    }
    // Open, the outer reference model is left out altogether (x_gm, x_fm frozen): B_d x_gm
    // would feed a coupling into x_m that the Sec. 2 law, the one certified for inner-loop
    // commands, does not have.
    if let Some(o) = data.outer.as_ref().filter(|_| closed) {
        set_block(&mut m, lay.xm, lay.xgm, &o.b_d, 1.0);
        // x_gm' = B_g x_m + A_g x_gm - L_y e_y - L_g e_gy
        set_block(&mut m, lay.xgm, lay.xm, &o.b_g, 1.0);
        set_block(&mut m, lay.xgm, lay.xgm, &o.a_g, 1.0);
        set_block(&mut m, lay.xgm, 0, &(&o.l_y * ey), -1.0);
        set_block(&mut m, lay.xgm, 0, &(&o.l_g * eg), -1.0);
        // x_fm' = c_g - C_gz x_gm
        set_block(&mut m, lay.xfm, lay.xgm, &o.c_gz, -1.0);
        set_block(
            &mut m,
            lay.xfm,
            lay.cg,
            &DMatrix::identity(d.n_f, d.n_f),
            1.0,
        );
        if let (true, Some(aw)) = (d.n_h > 0, &data.robust.anti_windup) {
            set_block(&mut m, lay.xfm, lay.h, &aw.outer, -1.0);
        }
    }
    // x_e' = z_p,cmd - z_p
    set_block(&mut m, lay.xe, 0, &zc, 1.0);
    set_block(&mut m, lay.xe, lay.zp, &id_e, -1.0);

    // Van Loan: expm([[F, I], [0, 0]] dt), F = [[A_ref, B_ref], [0, 0]]
    let h = data.dt;
    let mut big = DMatrix::<f64>::zeros(2 * t, 2 * t);
    set_block(&mut big, 0, 0, &m, h);
    set_block(&mut big, 0, t, &DMatrix::identity(t, t), h);
    let e = expm::expm(&big).ok_or(DataError::Discretisation)?;
    let phi = e.view((0, 0), (nn, nn)).into_owned();
    let g = e.view((0, nn), (nn, q)).into_owned();
    let wz = e.view((0, t), (nn, nn)).into_owned();
    let ww = e.view((0, t + nn), (nn, q)).into_owned();
    let (ey_z, ey_w) = (ey.columns(0, nn), ey.columns(nn, q));
    let eyz = ey_z * &wz;
    let eyw = ey_z * &ww + ey_w * h;
    Ok(Mode {
        cont: m,
        phi,
        g,
        wz,
        ww,
        eyz,
        eyw,
        r,
        zc,
    })
}

/// Signals at the sample instant, for actuation and logging.
#[derive(Clone, Debug, PartialEq)]
pub struct Output {
    /// Control to hold over the sample (m): `u_cmd` after the output limiter (equal to it
    /// without input limits).
    pub u: DVector<f64>,
    /// The law's command `u_cmd = (K_x + Theta)^T x_m` (m), before the output limiter.
    pub u_cmd: DVector<f64>,
    /// Inner reference-model command r (n_e).
    pub r: DVector<f64>,
    /// Plant command z_p,cmd = r + S_g e_gy (n_e).
    pub z_p_cmd: DVector<f64>,
    /// Outer command z_g,cmd after the limiter (n_eg; empty when the outer loop is absent/open).
    pub z_g_cmd: DVector<f64>,
    /// Limiter modulation gamma in [0, 1] (0 when inactive).
    pub gamma: f64,
    /// Inner measured error e_y = y - C x_m (p).
    pub e_y: DVector<f64>,
}

/// The sampled-data hierarchical adaptive controller.
#[derive(Clone, Debug)]
pub struct Controller {
    data: ControllerData,
    lay: Layout,
    ey: DMatrix<f64>,
    closed: Option<Mode>,
    open: Mode,
    z: DVector<f64>,
    theta: DMatrix<f64>,
    /// The last output (the rate limiter's reference), zero (trim) after a reset.
    u_prev: DVector<f64>,
    adaptation: bool,
    limiter_on: bool,
    outer_on: bool,
    robust_on: bool,
}

impl Controller {
    /// Discretise and initialise (all states and Theta zero; adaptation, limiter and outer loop on
    /// where present).
    pub fn new(data: ControllerData) -> Result<Self, DataError> {
        let d = data.dims;
        let lay = Layout::new(&d);
        let t = lay.total;
        let mut ey = DMatrix::<f64>::zeros(d.p, t);
        set_block(&mut ey, 0, lay.xm, &data.inner.c, -1.0);
        set_block(&mut ey, 0, lay.yp, &DMatrix::identity(d.l, d.l), 1.0);
        set_block(&mut ey, d.l, lay.xe, &DMatrix::identity(d.n_e, d.n_e), 1.0);
        let mut eg = DMatrix::<f64>::zeros(d.p_g, t);
        if let Some(o) = &data.outer {
            set_block(&mut eg, 0, lay.xgm, &o.c_g, -1.0);
            set_block(&mut eg, 0, lay.yg, &DMatrix::identity(d.p_g, d.p_g), 1.0);
        }
        let open = build_mode(&data, &lay, &ey, &eg, false)?;
        let closed = if data.outer.is_some() {
            Some(build_mode(&data, &lay, &ey, &eg, true)?)
        } else {
            None
        };
        Ok(Self {
            lay,
            ey,
            closed,
            open,
            z: DVector::zeros(d.n_state()),
            theta: DMatrix::zeros(d.n, d.m),
            u_prev: DVector::zeros(d.m),
            adaptation: true,
            limiter_on: data.limiter.is_some(),
            outer_on: data.outer.is_some(),
            robust_on: true,
            data,
        })
    }

    /// The data this controller was built from.
    pub fn data(&self) -> &ControllerData {
        &self.data
    }
    /// Adaptation on (Theta integrated) or off (Theta frozen: the baseline controller when zero).
    pub fn set_adaptation(&mut self, on: bool) {
        self.adaptation = on;
    }
    /// Is adaptation on?
    pub fn adaptation(&self) -> bool {
        self.adaptation
    }
    /// The robust additions to the adaptation on (the default) or off: off, the law is the
    /// thesis's (no hedging, no freezing, no projection) while the output limiter, which stands
    /// for the actuator, still limits `u`. For comparisons (a scenario's `robust = off`).
    pub fn set_robust(&mut self, on: bool) {
        self.robust_on = on;
    }
    /// Are the robust additions on?
    pub fn robust(&self) -> bool {
        self.robust_on
    }
    /// Limiter on/off (no effect without limiter data or with the outer loop open).
    pub fn set_limiter(&mut self, on: bool) {
        self.limiter_on = on;
    }
    /// Is the limiter switched on (it acts only with limiter data and the outer loop closed)?
    pub fn limiter_on(&self) -> bool {
        self.limiter_on
    }
    /// Outer loop closed/open (no effect without outer-loop data). Open: the inner-loop law of
    /// Sec. 2 alone, `r = z_p,cmd = command`, with `x_gm` and `x_fm` frozen until it is closed.
    pub fn set_outer_loop(&mut self, closed: bool) {
        self.outer_on = closed;
    }
    /// Is the outer loop closed (present and switched on)?
    pub fn outer_loop_closed(&self) -> bool {
        self.outer_on && self.closed.is_some()
    }
    /// Expected length of the `command` argument of [`Controller::step`] in the current mode.
    pub fn command_len(&self) -> usize {
        if self.outer_loop_closed() {
            self.data.dims.n_f
        } else {
            self.data.dims.n_e
        }
    }
    /// Zero all states, Theta and the output limiter's last output.
    pub fn reset(&mut self) {
        self.z.fill(0.0);
        self.theta.fill(0.0);
        self.u_prev.fill(0.0);
    }
    /// The last output `u` (the rate limiter's reference).
    pub fn u_prev(&self) -> &DVector<f64> {
        &self.u_prev
    }
    /// Gamma's eigenbasis (V row-major, n x n) and eigenvalues, with the projection (read-only,
    /// for code generation).
    pub fn projection_basis(&self) -> Option<(&[f64], &[f64])> {
        self.data
            .basis
            .as_ref()
            .map(|(v, d)| (v.as_slice(), d.as_slice()))
    }
    /// Inner reference-model state x_m.
    pub fn x_m(&self) -> DVector<f64> {
        self.z.rows(self.lay.xm, self.data.dims.n).into_owned()
    }
    /// Outer reference-model state x_gm.
    pub fn x_gm(&self) -> DVector<f64> {
        self.z.rows(self.lay.xgm, self.data.dims.n_g).into_owned()
    }
    /// Forward-loop state x_fm.
    pub fn x_fm(&self) -> DVector<f64> {
        self.z.rows(self.lay.xfm, self.data.dims.n_f).into_owned()
    }
    /// The controller's integrator x_e (of z_p,cmd - z_p).
    pub fn x_e(&self) -> DVector<f64> {
        self.z.rows(self.lay.xe, self.data.dims.n_e).into_owned()
    }
    /// Adaptive parameter Theta (n x m).
    pub fn theta(&self) -> &DMatrix<f64> {
        &self.theta
    }
    /// Whole state `z = [x_m; x_gm; x_fm; x_e]`.
    pub fn state(&self) -> &DVector<f64> {
        &self.z
    }

    /// Continuous `[A_ref | B_ref]` of the current mode (see the module docs for the layout).
    pub fn continuous_model(&self) -> &DMatrix<f64> {
        &self.mode().cont
    }
    /// Discrete `(Phi, G)` of the current mode.
    pub fn discrete_model(&self) -> (&DMatrix<f64>, &DMatrix<f64>) {
        let md = self.mode();
        (&md.phi, &md.g)
    }

    /// `e_y` as a row map on `zeta = [z; w]` (p x (N + q)), the same in both modes (read-only,
    /// for code generation, which must use the very matrices the runtime uses).
    pub fn error_map(&self) -> &DMatrix<f64> {
        &self.ey
    }
    /// The error integral's maps `(EY_W_Z, EY_W_W)` of the current mode, `int_0^dt e_y ds =
    /// EY_W_Z z_k + EY_W_W w_k` (read-only, for code generation).
    pub fn error_integral_maps(&self) -> (&DMatrix<f64>, &DMatrix<f64>) {
        let md = self.mode();
        (&md.eyz, &md.eyw)
    }
    /// `r` and `z_p,cmd` as row maps on `zeta` of the current mode (read-only, for code
    /// generation).
    pub fn command_maps(&self) -> (&DMatrix<f64>, &DMatrix<f64>) {
        let md = self.mode();
        (&md.r, &md.zc)
    }

    fn mode(&self) -> &Mode {
        match (&self.closed, self.outer_on) {
            (Some(c), true) => c,
            _ => &self.open,
        }
    }

    /// Limiter modulation for a given `xbar_m`.
    fn gamma_of(&self, xbar: &[f64]) -> f64 {
        match &self.data.limiter {
            Some(lim) => lim
                .limits
                .iter()
                .map(|lm| lm.ramp(xbar[lm.index]))
                .fold(0.0, f64::max),
            None => 0.0,
        }
    }

    /// One controller sample. `y_p`: measured inner outputs (l), `z_p`: regulated inner outputs
    /// (n_e), `y_g`: outer measured outputs (p_g; empty without outer loop), `command`:
    /// z'_g,cmd (n_eg) with the outer loop closed, z_p,cmd (n_e) otherwise. Returns the signals at
    /// this instant (apply `u` over the sample) and advances the state by `dt`. On error the state
    /// is untouched.
    ///
    /// The stages, in this order (the generated `step` repeats them operation for operation):
    /// the input checks, the held signals `zeta = [z; w]`, the commands (3.19)-(3.20) /
    /// (3.90)-(3.96), the control law (2.9) with the output limiter, the hedge, the discretised
    /// reference model, the update law (2.57), the commit.
    pub fn step(
        &mut self,
        y_p: &[f64],
        z_p: &[f64],
        y_g: &[f64],
        command: &[f64],
    ) -> Result<Output, StepError> {
        let d = self.data.dims;
        let closed = self.outer_loop_closed();
        self.check_inputs(y_p, z_p, y_g, command)?;
        let lay = self.lay;
        let nn = d.n_state();
        let mut zeta = self.measured_zeta(y_p, z_p, y_g);
        let gamma = self.held_commands(&mut zeta, command, closed);
        let x_m = self.z.rows(lay.xm, d.n).into_owned();
        let (u_cmd, u) = self.control_law(&x_m);
        if self.robust_on {
            for j in 0..d.n_h {
                zeta[lay.h + j] = u_cmd[j] - u[j];
            }
        }
        let md = self.mode();
        let e_y = &self.ey * &zeta;
        let r = &md.r * &zeta;
        let z_p_cmd = &md.zc * &zeta;
        let z_g_cmd = if closed {
            zeta.rows(lay.cg, d.n_f).into_owned()
        } else {
            DVector::zeros(0)
        };
        let w = zeta.rows(nn, lay.total - nn).into_owned();
        let z_next = &md.phi * &self.z + &md.g * &w;
        let theta_next = if self.adaptation {
            self.adapted_theta(&x_m, &z_next, &w, &u, &u_cmd)
        } else {
            self.theta.clone()
        };
        self.commit(z_next, theta_next, &u, &u_cmd)?;
        Ok(Output {
            u,
            u_cmd,
            r,
            z_p_cmd,
            z_g_cmd,
            gamma,
            e_y,
        })
    }

    /// The arguments' lengths, then finiteness, then the range limit, in argument order: before
    /// anything is computed, so that a refused sample leaves the state untouched and names the
    /// first offending entry.
    fn check_inputs(
        &self,
        y_p: &[f64],
        z_p: &[f64],
        y_g: &[f64],
        command: &[f64],
    ) -> Result<(), StepError> {
        let d = self.data.dims;
        let want_cmd = self.command_len();
        for (name, v, want) in [
            ("y_p", y_p, d.l),
            ("z_p", z_p, d.n_e),
            ("y_g", y_g, d.p_g),
            ("command", command, want_cmd),
        ] {
            if v.len() != want {
                return Err(StepError::Length {
                    name,
                    got: v.len(),
                    want,
                });
            }
            if let Some(index) = v.iter().position(|x| !x.is_finite()) {
                return Err(StepError::NonFinite { name, index });
            }
        }
        for (name, v) in [
            ("y_p", y_p),
            ("z_p", z_p),
            ("y_g", y_g),
            ("command", command),
        ] {
            if let Some(index) = v.iter().position(|x| !crate::fixed::within_limit(*x)) {
                return Err(StepError::OutOfRange { name, index });
            }
        }
        if let Some(r) = &self.data.ranges {
            for (name, v, b) in [
                ("y_p", y_p, &r.y_p),
                ("z_p", z_p, &r.z_p),
                ("y_g", y_g, &r.y_g),
            ] {
                if let Some(index) = crate::fixed::first_outside(v, &b.min, &b.max) {
                    return Err(StepError::Sensor { name, index });
                }
            }
        }
        Ok(())
    }

    /// `zeta = [z; y_p; z_p; y_g; c_g; c_r; h]` with the state and the measurements filled in and
    /// the commands and the hedge still zero: the vector every row map of the sample (e_y, r,
    /// z_p,cmd) is applied to, assembled once.
    fn measured_zeta(&self, y_p: &[f64], z_p: &[f64], y_g: &[f64]) -> DVector<f64> {
        let d = self.data.dims;
        let lay = self.lay;
        let nn = d.n_state();
        let mut zeta = DVector::<f64>::zeros(lay.total);
        zeta.rows_mut(0, nn).copy_from(&self.z);
        zeta.rows_mut(lay.yp, d.l).copy_from_slice(y_p);
        zeta.rows_mut(lay.zp, d.n_e).copy_from_slice(z_p);
        zeta.rows_mut(lay.yg, d.p_g).copy_from_slice(y_g);
        zeta
    }

    /// The commands held over the sample, written into `zeta`; returns the limiter's gamma.
    /// Outer loop closed: c_g = (1 - gamma) z'_g,cmd + v of (3.94)-(3.96) and c_r = k_r v of
    /// (3.91), with v = (K_lim xbar_m) gamma of the limiter when it is on; open: c_r = z_p,cmd =
    /// `command`. Apart because it is the only stage the limiter and the outer-loop switch reach.
    fn held_commands(&self, zeta: &mut DVector<f64>, command: &[f64], closed: bool) -> f64 {
        let d = self.data.dims;
        let lay = self.lay;
        let nbar = d.n_bar();
        let mut gamma = 0.0;
        if closed {
            let mut v = DVector::<f64>::zeros(d.n_e);
            let mut kr = None;
            if let (Some(lim), true) = (&self.data.limiter, self.limiter_on) {
                gamma = self.gamma_of(&self.z.as_slice()[..nbar]);
                v = &lim.k_lim * self.z.rows(0, nbar) * gamma;
                kr = Some(&lim.k_r);
            }
            for i in 0..d.n_f {
                let vi = if kr.is_some() { v[i] } else { 0.0 };
                zeta[lay.cg + i] = (1.0 - gamma) * command[i] + vi;
            }
            if let Some(k_r) = kr {
                let c_r = k_r * &v;
                zeta.rows_mut(lay.cr, d.n_e).copy_from(&c_r);
            }
        } else {
            zeta.rows_mut(lay.cr, d.n_e).copy_from_slice(command);
        }
        gamma
    }

    /// The control law (2.9), `u_cmd = (K_x + Theta)^T x_m`, and the output `u` after the output
    /// limiter (position and rate, the rate limit per sample `rate * dt`). Returns
    /// `(u_cmd, u)`: both are signals of the sample, and the robust additions compare them.
    fn control_law(&self, x_m: &DVector<f64>) -> (DVector<f64>, DVector<f64>) {
        let d = self.data.dims;
        let u_cmd = (&self.data.inner.k_x + &self.theta).transpose() * x_m;
        let robust = &self.data.robust;
        let u = if robust.limits.is_empty() {
            u_cmd.clone()
        } else {
            let dt = self.data.dt;
            DVector::from_iterator(
                d.m,
                robust.limits.iter().enumerate().map(|(j, lm)| {
                    crate::fixed::limit_input(
                        u_cmd[j],
                        self.u_prev[j],
                        lm.min,
                        lm.max,
                        lm.rate * dt,
                    )
                }),
            )
        };
        (u_cmd, u)
    }

    /// Theta after the sample by the update law (2.57): the exact integral of e_y over the sample
    /// from the discretisation's error-integral maps, x_m averaged over the sample, `s = sgn(Lambda)
    /// S_1 int e_y`, then `Theta - (Gamma x_avg) s^T`, or the column-by-column form of
    /// [`Controller::robust_theta`] when freezing or projection is on. Apart because it runs
    /// only with adaptation on.
    fn adapted_theta(
        &self,
        x_m: &DVector<f64>,
        z_next: &DVector<f64>,
        w: &DVector<f64>,
        u: &DVector<f64>,
        u_cmd: &DVector<f64>,
    ) -> DMatrix<f64> {
        let d = self.data.dims;
        let lay = self.lay;
        let md = self.mode();
        let robust = &self.data.robust;
        let int_ey = &md.eyz * &self.z + &md.eyw * w;
        let x_avg = (x_m + z_next.rows(lay.xm, d.n)) * 0.5;
        let mut s = &self.data.inner.s1 * int_ey;
        for (si, sg) in s.iter_mut().zip(self.data.inner.sign_lambda.iter()) {
            *si *= sg;
        }
        let freeze = self.robust_on && robust.saturation == Saturation::Freeze;
        let projection = robust.projection.as_ref().filter(|_| self.robust_on);
        match (projection, &self.data.basis) {
            (None, _) if !freeze => &self.theta - &self.data.inner.gamma * x_avg * s.transpose(),
            (pj, _) => self.robust_theta(x_avg, &s, u, u_cmd, freeze, pj),
        }
    }

    /// The robust form of the update, column by column: column j is held while input j is
    /// limited (`freeze`), and with a projection its increment is smoothly projected and the
    /// result kept inside the ball by the safeguard ([`crate::fixed::smooth_projection`],
    /// [`crate::fixed::ball_projection`]). Apart because the thesis's law never takes it.
    fn robust_theta(
        &self,
        x_avg: DVector<f64>,
        s: &DVector<f64>,
        u: &DVector<f64>,
        u_cmd: &DVector<f64>,
        freeze: bool,
        pj: Option<&Projection>,
    ) -> DMatrix<f64> {
        let d = self.data.dims;
        let basis = &self.data.basis;
        // Column by column: freeze, smooth projection, safeguard.
        let gx = &self.data.inner.gamma * x_avg;
        let mut next = self.theta.clone();
        let mut delta = vec![0.0; d.n];
        let mut phi = vec![0.0; d.n];
        for j in 0..d.m {
            if freeze && u[j] != u_cmd[j] {
                continue;
            }
            for (di, gi) in delta.iter_mut().zip(gx.iter()) {
                *di = -(*gi * s[j]);
            }
            let theta_j = self.theta.column(j).into_owned();
            if let (Some(pj), Some((v, ev))) = (pj, basis) {
                let gt = &self.data.inner.gamma * &theta_j;
                let radius = pj.radius[j];
                crate::fixed::smooth_projection(
                    theta_j.as_slice(),
                    &mut delta,
                    gt.as_slice(),
                    radius,
                    pj.tolerance,
                );
                let mut col: Vec<f64> = theta_j.iter().zip(&delta).map(|(t, di)| t + di).collect();
                crate::fixed::ball_projection(&mut col, radius, v, ev, &mut phi);
                next.column_mut(j).copy_from_slice(&col);
            } else {
                for (i, di) in delta.iter().enumerate() {
                    next[(i, j)] = theta_j[i] + di;
                }
            }
        }
        next
    }

    /// Store the next state, Theta and the output as the rate limiter's reference, unless the
    /// state or Theta is beyond the range limit or the output not finite: a state beyond the
    /// limit is refused, not committed, since one outlier must not leave a state that every
    /// later step overflows on.
    fn commit(
        &mut self,
        z_next: DVector<f64>,
        theta_next: DMatrix<f64>,
        u: &DVector<f64>,
        u_cmd: &DVector<f64>,
    ) -> Result<(), StepError> {
        if z_next
            .iter()
            .chain(theta_next.iter())
            .any(|v| !crate::fixed::within_limit(*v))
            || u.iter().chain(u_cmd.iter()).any(|v| !v.is_finite())
        {
            return Err(StepError::StateNonFinite);
        }
        self.z = z_next;
        self.theta = theta_next;
        self.u_prev.copy_from(u);
        Ok(())
    }
}
