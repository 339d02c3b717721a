//! The state limiter of thesis Sec. 3.6: the limited reference model (3.97)-(3.98), its gains
//! `Pbar` (3.93) and `K_lim` (3.92), the modulation function `gamma(xbar_m)`, the ingredients of
//! the bound (3.107) and Corollary 3's largest command `z'_g,cmd,max` (3.108).
//!
//! # The limited reference model
//! With `xbar_m = [x_m; x_gm; x_fm]` and `G = Bbar_m + Bbar k_r`,
//!
//! ```text
//!   Abar_m^T Pbar + Pbar Abar_m = -Qbar                                   (3.93)
//!   K_lim = -R_lim G^T Pbar                                               (3.92)
//!   r = r_cmd - r_lim,        r_lim = -k_r gamma K_lim xbar_m             (3.90), (3.91)
//!   z_g,cmd = (1 - gamma) z'_g,cmd - z_g,lim,   z_g,lim = -gamma K_lim xbar_m    (3.94)-(3.96)
//!   xbar_m' = (Abar_m + gamma G K_lim) xbar_m + (1 - gamma) Bbar_m z'_g,cmd - Lbar_y e_y - Lbar_g e_gy
//! ```
//!
//! so `He(Pbar (Abar_m + gamma G K_lim)) = -Qbar - 2 gamma Pbar G R_lim G^T Pbar` (3.104)-(3.105):
//! `V = xbar_m^T Pbar xbar_m` decreases for every `gamma(t)` in `[0, 1]` when `R_lim >= 0`. The
//! thesis takes `k_r` as `n_ep x n_ep` (its examples have `n_ep = n_eg = 1`); here `k_r` is
//! `n_ep x n_eg` and `R_lim` is `n_eg x n_eg`, which is what makes `G` and `K_lim` well formed
//! for any sizes.
//!
//! # `Qbar` chosen automatically
//! `Qbar = q I` with `q` such that `lambda_max(Pbar) = 1`: the scale of `Qbar` only rescales
//! `Pbar` and `K_lim` (and `Qbar_lim` quadratically), so fixing it leaves the limiter's strength
//! to `R_lim` and `k_r`, the knobs the thesis names.
//!
//! # Modulation function
//! Each [`Limit`] is a row `c` on `xbar_m` (a named state, or any combination) with an inner and
//! an outer level: `gamma_i = 0` for `|c xbar_m| <= inside`, `1` for `>= outside`, linear between;
//! `gamma = max_i gamma_i` (continuous, in `[0, 1]`). A non-finite state gives `gamma = 1`.
//!
//! # Corollary 3
//! The thesis's `xbar_m,max = max over Omega_delta of ||xbar_m||` is infinite when the sets
//! constrain only some states (always, in practice). The componentwise reading is used: for each
//! limit, `|c xbar_m(t)| <= ||c h_m||_1 ||z'||_inf` with `h_m(t) = e^{Abar_m t} Bbar_m` the impulse
//! response of the nominal reference model (gamma = 0, `Lbar_y = Lbar_g = 0`), so the limiter
//! stays inactive for `||z'||_inf <= inside / ||c h_m||_1`; `z'_g,cmd,max` is the smallest of
//! these. `||h||_1 = int_0^inf ||h(t)||_2 dt` is integrated numerically (see [`L1Accuracy`]):
//! composite Simpson with a Richardson correction on panels of four steps of the exact
//! transition matrix `e^{Abar_m dt}` (so there is no ODE error, only quadrature error), the step
//! halved or doubled so that each panel's error estimate `|S_fine - S_coarse| / 15` stays below
//! `1e-8` of the panel (or of `1e-3` of the integral so far, whichever is larger; the kinks of
//! `|.|` at sign changes are resolved by halving down to `2^-24` of the base step), and the
//! horizon extended until the tail beyond it is provably below `1e-10` of the integral, with the
//! Lyapunov bound
//! `||e^{A s} x|| <= sqrt(cond(Pbar)) e^{-beta s / 2} ||x||`, `beta = lambda_min(Qbar) /
//! lambda_max(Pbar)`.

#[cfg(test)]
mod tests;

use nalgebra::{Complex, DMatrix};
use thiserror::Error;

use crate::numeric::validate;
use crate::numeric::{
    self, spectral_norm as norm2, symmetric_part as sym, InputFault, NumericError,
};
use crate::outer::{Check, OuterDesign};

type Mat = DMatrix<f64>;

/// One limit set on the reference-model state.
#[derive(Debug, Clone, PartialEq)]
pub struct Limit {
    pub name: String,
    /// The row `c` (length `n + n_g + n_f`): the limited quantity is `c xbar_m`.
    pub c: Vec<f64>,
    pub inside: f64,
    pub outside: f64,
}

impl Limit {
    /// A limit on the state `xbar_m[index]` (`index` in `[x_m; x_gm; x_fm]`).
    pub fn state(
        name: impl Into<String>,
        index: usize,
        n_bar: usize,
        inside: f64,
        outside: f64,
    ) -> Result<Limit, LimiterError> {
        let name = name.into();
        if index >= n_bar {
            return Err(LimiterError::InvalidLimit {
                name,
                reason: format!("state index {index} outside the reference model's {n_bar} states"),
            });
        }
        let mut c = vec![0.0; n_bar];
        c[index] = 1.0;
        Limit::output(name, c, inside, outside)
    }

    /// A limit on `c xbar_m`.
    pub fn output(
        name: impl Into<String>,
        c: Vec<f64>,
        inside: f64,
        outside: f64,
    ) -> Result<Limit, LimiterError> {
        let name = name.into();
        if !(inside.is_finite() && outside.is_finite() && inside >= 0.0 && outside > inside) {
            return Err(LimiterError::InvalidLimit {
                name,
                reason: format!(
                    "needs 0 <= inside < outside, both finite (inside {inside}, outside {outside})"
                ),
            });
        }
        if c.iter().any(|v| !v.is_finite()) || c.iter().all(|&v| v == 0.0) {
            return Err(LimiterError::InvalidLimit {
                name,
                reason: "the limited combination must be finite and nonzero".to_string(),
            });
        }
        Ok(Limit {
            name,
            c,
            inside,
            outside,
        })
    }

    /// `c xbar_m` (NaN on a length mismatch).
    pub fn value(&self, x: &[f64]) -> f64 {
        if x.len() != self.c.len() {
            return f64::NAN;
        }
        self.c.iter().zip(x).map(|(a, b)| a * b).sum()
    }

    /// This limit's modulation in `[0, 1]`; `1` for a non-finite value.
    pub fn gamma(&self, x: &[f64]) -> f64 {
        let v = self.value(x).abs();
        if !v.is_finite() {
            1.0
        } else if v <= self.inside {
            0.0
        } else if v >= self.outside {
            1.0
        } else {
            ((v - self.inside) / (self.outside - self.inside)).clamp(0.0, 1.0)
        }
    }
}

/// The modulation function: the largest of the limits' (0 when there is none).
pub fn modulation(limits: &[Limit], x: &[f64]) -> f64 {
    limits.iter().map(|l| l.gamma(x)).fold(0.0, f64::max)
}

/// Inputs of the limiter design.
#[derive(Debug, Clone, Copy)]
pub struct LimiterInput<'a> {
    /// `Abar_m` (3.14), `Bbar = [B_cmd; 0; 0]`, `Bbar_m = [0; 0; I]`.
    pub a_bar_m: &'a Mat,
    pub b_bar: &'a Mat,
    pub b_bar_m: &'a Mat,
    /// `Lbar_y = [L; L_y; 0]`, `Lbar_g = [0; L_g; 0]` (3.11), for (3.107).
    pub l_bar_y: &'a Mat,
    pub l_bar_g: &'a Mat,
    /// For the error bounds (3.100): `||C|| / sqrt(lambda_min(P_x))`, `||C_g|| /
    /// sqrt(lambda_min(P_g))`.
    pub c: &'a Mat,
    pub p_x: &'a Mat,
    pub c_g: &'a Mat,
    pub p_g: &'a Mat,
    /// `None`: see "`Qbar` chosen automatically".
    pub q_bar: Option<&'a Mat>,
    /// `n_ep x n_eg` and `n_eg x n_eg`.
    pub k_r: &'a Mat,
    pub r_lim: &'a Mat,
    pub limits: &'a [Limit],
}

/// The ingredients of (3.107): `Edelta` has radius
/// `2 lambda_max(Pbar) (||Bbar_m|| (1 - gamma) z'_max + ||Lbar_y|| e_y,max + ||Lbar_g|| e_gy,max)
/// / lambda_min(Qbar + Qbar_lim(gamma))`, with `e_y,max = ||C|| sqrt(V(0) / lambda_min(P_x))`
/// and `e_gy,max = ||C_g|| sqrt(V(0) / lambda_min(P_g))` (3.100).
#[derive(Debug, Clone, PartialEq)]
pub struct Bound107 {
    pub lambda_max_p_bar: f64,
    /// `lambda_min(Qbar + Qbar_lim(gamma))` at `gamma = 0` and `gamma = 1` (nondecreasing in
    /// `gamma`).
    pub lambda_min_q0: f64,
    pub lambda_min_q1: f64,
    pub norm_b_bar_m: f64,
    pub norm_l_bar_y: f64,
    pub norm_l_bar_g: f64,
    /// `||C|| / sqrt(lambda_min(P_x))` and `||C_g|| / sqrt(lambda_min(P_g))`.
    pub e_y_factor: f64,
    pub e_gy_factor: f64,
    /// `2 Pbar G R_lim G^T Pbar` (3.105) at `gamma = 1`.
    pub q_bar_lim: Mat,
    pub q_bar: Mat,
}

impl Bound107 {
    /// `lambda_min(Qbar + gamma Qbar_lim(1))`.
    pub fn lambda_min_q(&self, gamma: f64) -> f64 {
        let g = if gamma.is_finite() {
            gamma.clamp(0.0, 1.0)
        } else {
            1.0
        };
        let m = &self.q_bar + &self.q_bar_lim * g;
        numeric::symmetric_min_eigenvalue(&((&m + m.transpose()) * 0.5)).unwrap_or(f64::NAN)
    }

    /// The radius of `Edelta` (3.107) for a modulation `gamma`, a command bound `z'_max` and
    /// the initial value `V(0)` of the Lyapunov function (3.84).
    pub fn radius(&self, gamma: f64, z_max: f64, v0: f64) -> f64 {
        let g = if gamma.is_finite() {
            gamma.clamp(0.0, 1.0)
        } else {
            1.0
        };
        let v = v0.max(0.0).sqrt();
        2.0 * self.lambda_max_p_bar
            * (self.norm_b_bar_m * (1.0 - g) * z_max
                + self.norm_l_bar_y * self.e_y_factor * v
                + self.norm_l_bar_g * self.e_gy_factor * v)
            / self.lambda_min_q(g)
    }
}

/// How accurate the impulse-response L1 norms are.
#[derive(Debug, Clone, PartialEq)]
pub struct L1Accuracy {
    /// Integration horizon (s), number of panels, smallest and largest step (s).
    pub horizon: f64,
    pub panels: usize,
    pub min_step: f64,
    pub max_step: f64,
    /// Sum over the panels of the Richardson error estimates, relative to the integral (largest
    /// over the integrands): a conservative estimate of the quadrature error.
    pub discretisation: f64,
    /// Proven bound on the neglected tail beyond the horizon, relative to the integral (largest
    /// over the integrands whose integral is not negligible).
    pub tail: f64,
    /// The tail target (1e-10) was met within the panel budget.
    pub converged: bool,
}

/// The limiter design.
#[derive(Debug, Clone, PartialEq)]
pub struct LimiterDesign {
    pub p_bar: Mat,
    pub q_bar: Mat,
    pub q_bar_auto: bool,
    pub k_r: Mat,
    pub r_lim: Mat,
    /// `G = Bbar_m + Bbar k_r`.
    pub g: Mat,
    /// (3.92), `n_eg x (n + n_g + n_f)`.
    pub k_lim: Mat,
    /// `Abar_m + G K_lim` (gamma = 1) and its eigenvalues.
    pub limited: Mat,
    pub limited_eigenvalues: Vec<Complex<f64>>,
    pub limited_abscissa: f64,
    pub limits: Vec<Limit>,
    pub bound: Bound107,
    /// `||h_m||_1` and `||c_i h_m||_1` per limit.
    pub h_m_l1: f64,
    pub limit_l1: Vec<f64>,
    /// `inside_i / ||c_i h_m||_1` per limit, and their minimum (3.108).
    pub zg_cmd_max_by_limit: Vec<f64>,
    pub zg_cmd_max: f64,
    pub l1_accuracy: L1Accuracy,
    pub checks: Vec<Check>,
}

impl LimiterDesign {
    /// `gamma`, `r_lim` (3.91) and `z_g,cmd` (3.94) for the state `xbar_m` and the desired
    /// command `z'`. Non-finite or mis-sized inputs give `gamma = 1` and zero corrections.
    pub fn commands(&self, x: &[f64], z_prime: &[f64]) -> (f64, Vec<f64>, Vec<f64>) {
        let gamma = modulation(&self.limits, x);
        let n_eg = self.k_lim.nrows();
        let nb = self.k_lim.ncols();
        if x.len() != nb || z_prime.len() != n_eg || x.iter().any(|v| !v.is_finite()) {
            return (1.0, vec![0.0; self.k_r.nrows()], vec![0.0; n_eg]);
        }
        let xv = nalgebra::DVector::from_column_slice(x);
        let kx = &self.k_lim * xv; // n_eg
        let r_lim = -(&self.k_r * &kx) * gamma;
        let z: Vec<f64> = (0..n_eg)
            .map(|i| (1.0 - gamma) * z_prime[i] + gamma * kx[i])
            .collect();
        (gamma, r_lim.iter().copied().collect(), z)
    }
}

/// Why no limiter could be designed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LimiterError {
    /// An operand of the wrong shape, with NaN or an infinity, or not symmetric.
    #[error(transparent)]
    Input(#[from] InputFault),

    #[error("R_lim must be positive semidefinite (3.92); its smallest eigenvalue is {min_eig:e}")]
    RLimNotPsd { min_eig: f64 },

    #[error("Qbar must be positive definite (3.93); its smallest eigenvalue is {min_eig:e}")]
    QBarNotPd { min_eig: f64 },

    #[error("Abar_m must be Hurwitz for (3.93); its spectral abscissa is {abscissa:e}")]
    NotHurwitz { abscissa: f64 },

    #[error("limit {name}: {reason}")]
    InvalidLimit { name: String, reason: String },

    #[error("{step}: {source}")]
    Numeric {
        step: &'static str,
        #[source]
        source: NumericError,
    },

    #[error(
        "the limiter certificate fails: {}",
        failed.iter().map(|c| format!("{} = {:e} (needs {} {:e})", c.name, c.value, c.relation, c.bound)).collect::<Vec<_>>().join("; ")
    )]
    CertificateFailed {
        failed: Vec<Check>,
        design: Box<LimiterDesign>,
    },
}

fn num(step: &'static str) -> impl Fn(NumericError) -> LimiterError {
    move |source| LimiterError::Numeric { step, source }
}

fn shape(what: &'static str, m: &Mat, r: usize, c: usize) -> Result<(), LimiterError> {
    validate::check_dims(what, m, r, c)?;
    Ok(validate::check_finite(what, m)?)
}

/// Symmetric to a relative 1e-8 (the fault does not quote it), then symmetrised.
fn symmetric(what: &'static str, m: &Mat) -> Result<Mat, LimiterError> {
    validate::check_symmetric_unquoted(what, m, 1e-8)?;
    Ok(sym(m))
}

fn min_max(m: &Mat) -> Result<(f64, f64), LimiterError> {
    if m.nrows() == 0 {
        return Ok((f64::INFINITY, f64::NEG_INFINITY));
    }
    numeric::symmetric_min_max(&sym(m)).map_err(num("symmetric eigenvalues"))
}

/// [`design_limiter`] with the matrices taken from an outer-loop design.
#[allow(clippy::too_many_arguments)]
pub fn design_limiter_for(
    outer: &OuterDesign,
    l: &Mat,
    c: &Mat,
    p_x: &Mat,
    q_bar: Option<&Mat>,
    k_r: &Mat,
    r_lim: &Mat,
    limits: &[Limit],
) -> Result<LimiterDesign, LimiterError> {
    let l_bar_y = outer.l_bar_y(l);
    let l_bar_g = outer.l_bar_g();
    design_limiter(&LimiterInput {
        a_bar_m: &outer.forward.a_bar_m,
        b_bar: &outer.forward.b_bar,
        b_bar_m: &outer.forward.b_bar_m,
        l_bar_y: &l_bar_y,
        l_bar_g: &l_bar_g,
        c,
        p_x,
        c_g: &outer.c_g,
        p_g: &outer.p_g,
        q_bar,
        k_r,
        r_lim,
        limits,
    })
}

/// The limiter of Sec. 3.6, certified: (3.93), (3.92), the ingredients of (3.107) and
/// Corollary 3's `z'_g,cmd,max` (3.108), then the checks that `V = xbar_m^T Pbar xbar_m`
/// decreases for every modulation.
pub fn design_limiter(inp: &LimiterInput) -> Result<LimiterDesign, LimiterError> {
    let nb = check_input(inp)?;
    let (r_lim, r_min, r_scale) = r_lim_psd(inp)?;
    let hc = numeric::is_hurwitz(inp.a_bar_m).map_err(num("eigenvalues of Abar_m"))?;
    if !hc.hurwitz {
        return Err(LimiterError::NotHurwitz {
            abscissa: hc.spectral_abscissa,
        });
    }
    let (q_bar, p_bar, q_bar_auto) = p_bar_393(inp, nb)?;
    let (pmin, pmax) = min_max(&p_bar)?;
    let lyap_res = numeric::lyapunov_residual(inp.a_bar_m, &q_bar, &p_bar);
    let k = KLim::new(inp, &r_lim, &p_bar)?;
    let bound = bound_107(inp, &q_bar, &k.q_bar_lim, pmax)?;
    let rows: Vec<Mat> = inp
        .limits
        .iter()
        .map(|l| Mat::from_row_slice(1, nb, &l.c))
        .collect();
    let beta = bound.lambda_min_q0 / pmax;
    let kappa = pmax / pmin;
    let l1 = impulse_l1(inp.a_bar_m, inp.b_bar_m, &rows, beta, kappa)?;
    let zg_by: Vec<f64> = inp
        .limits
        .iter()
        .zip(&l1.per_row)
        .map(|(l, &h)| if h > 0.0 { l.inside / h } else { f64::INFINITY })
        .collect();
    let zg_cmd_max = zg_by.iter().copied().fold(f64::INFINITY, f64::min);
    let checks = limiter_checks(
        inp,
        &Evidence {
            pmin,
            lyap_res,
            limited_abscissa: k.lc.spectral_abscissa,
            he1_max: k.he1_max,
            r_min,
            r_scale,
            accuracy: &l1.accuracy,
            zg_cmd_max,
        },
    );
    let design = LimiterDesign {
        p_bar,
        q_bar,
        q_bar_auto,
        k_r: inp.k_r.clone(),
        r_lim,
        g: k.g,
        k_lim: k.k_lim,
        limited: k.limited,
        limited_eigenvalues: k.lc.eigenvalues,
        limited_abscissa: k.lc.spectral_abscissa,
        limits: inp.limits.to_vec(),
        bound,
        h_m_l1: l1.full,
        limit_l1: l1.per_row,
        zg_cmd_max_by_limit: zg_by,
        zg_cmd_max,
        l1_accuracy: l1.accuracy,
        checks,
    };
    let failed: Vec<Check> = design
        .checks
        .iter()
        .filter(|c| c.hard && !c.holds)
        .cloned()
        .collect();
    if failed.is_empty() {
        Ok(design)
    } else {
        Err(LimiterError::CertificateFailed {
            failed,
            design: Box::new(design),
        })
    }
}

/// The shapes of every operand and the limits (whose fields are public, so they are validated
/// again here); the reference model must have states. Returns `n + n_g + n_f`.
fn check_input(inp: &LimiterInput) -> Result<usize, LimiterError> {
    let nb = inp.a_bar_m.nrows();
    shape("Abar_m", inp.a_bar_m, nb, nb)?;
    let n_ep = inp.b_bar.ncols();
    let n_eg = inp.b_bar_m.ncols();
    shape("Bbar", inp.b_bar, nb, n_ep)?;
    shape("Bbar_m", inp.b_bar_m, nb, n_eg)?;
    shape("k_r", inp.k_r, n_ep, n_eg)?;
    shape("R_lim", inp.r_lim, n_eg, n_eg)?;
    shape("Lbar_y", inp.l_bar_y, nb, inp.l_bar_y.ncols())?;
    shape("Lbar_g", inp.l_bar_g, nb, inp.l_bar_g.ncols())?;
    shape("C", inp.c, inp.c.nrows(), inp.c.ncols())?;
    shape("P_x", inp.p_x, inp.c.ncols(), inp.c.ncols())?;
    shape("C_g", inp.c_g, inp.c_g.nrows(), inp.c_g.ncols())?;
    shape("P_g", inp.p_g, inp.c_g.ncols(), inp.c_g.ncols())?;
    if nb == 0 {
        return Err(InputFault::DimensionMismatch {
            what: "Abar_m (the reference model has no states)",
            expected: (1, 1),
            found: (0, 0),
        }
        .into());
    }
    for l in inp.limits {
        if l.c.len() != nb {
            return Err(LimiterError::InvalidLimit {
                name: l.name.clone(),
                reason: format!(
                    "row of length {} for {nb} reference-model states",
                    l.c.len()
                ),
            });
        }
        // Re-validate (the fields are public).
        Limit::output(l.name.clone(), l.c.clone(), l.inside, l.outside)?;
    }
    Ok(nb)
}

/// `R_lim >= 0` (3.92), to a rounding allowance relative to its norm: it is what makes the
/// limiter's term `-2 gamma Pbar G R_lim G^T Pbar` of (3.105) nonpositive. Returns the
/// symmetrised `R_lim`, its smallest eigenvalue and its norm.
fn r_lim_psd(inp: &LimiterInput) -> Result<(Mat, f64, f64), LimiterError> {
    let n_eg = inp.b_bar_m.ncols();
    let r_lim = symmetric("R_lim", inp.r_lim)?;
    let r_min = min_max(&r_lim)?.0;
    let r_scale = norm2(&r_lim);
    if n_eg > 0 && r_min < -1e-12 * r_scale.max(f64::MIN_POSITIVE) {
        return Err(LimiterError::RLimNotPsd { min_eig: r_min });
    }
    Ok((r_lim, r_min, r_scale))
}

/// `Pbar` from the Lyapunov equation (3.93) with the user's `Qbar > 0`, or with `Qbar = q I`
/// scaled to `lambda_max(Pbar) = 1` (module docs: the scale of `Qbar` only rescales the
/// limiter, whose strength is left to `R_lim` and `k_r`). Returns `(Qbar, Pbar, auto)`.
fn p_bar_393(inp: &LimiterInput, nb: usize) -> Result<(Mat, Mat, bool), LimiterError> {
    match inp.q_bar {
        Some(q) => {
            shape("Qbar", q, nb, nb)?;
            let q = symmetric("Qbar", q)?;
            let qmin = min_max(&q)?.0;
            if qmin <= 0.0 {
                return Err(LimiterError::QBarNotPd { min_eig: qmin });
            }
            let s = numeric::lyapunov(inp.a_bar_m, &q).map_err(num("Pbar from (3.93)"))?;
            Ok((q, sym(&s.p), false))
        }
        None => {
            let eye = Mat::identity(nb, nb);
            let s = numeric::lyapunov(inp.a_bar_m, &eye).map_err(num("Pbar from (3.93)"))?;
            let p1 = sym(&s.p);
            let pmax = min_max(&p1)?.1;
            if !(pmax > 0.0 && pmax.is_finite()) {
                return Err(LimiterError::QBarNotPd { min_eig: pmax });
            }
            Ok((eye / pmax, p1 / pmax, true))
        }
    }
}

/// `G = Bbar_m + Bbar k_r` and `K_lim = -R_lim G^T Pbar` (3.92), with the fully limited model
/// `Abar_m + G K_lim` (gamma = 1) and the two numbers that show `V` decreasing for every gamma:
/// `lambda_max(He(Pbar (Abar_m + G K_lim)))` (3.104)-(3.106) and `Qbar_lim` (3.105).
struct KLim {
    g: Mat,
    k_lim: Mat,
    limited: Mat,
    lc: numeric::HurwitzCheck,
    he1_max: f64,
    q_bar_lim: Mat,
}

impl KLim {
    /// The limited model is checked at `gamma = 1` because `He(Pbar (Abar_m + gamma G K_lim))`
    /// is affine in gamma and equals `-Qbar` at `gamma = 0`: both ends negative is every gamma.
    fn new(inp: &LimiterInput, r_lim: &Mat, p_bar: &Mat) -> Result<KLim, LimiterError> {
        let g = inp.b_bar_m + inp.b_bar * inp.k_r;
        let k_lim = -(r_lim * g.transpose() * p_bar);
        let limited = inp.a_bar_m + &g * &k_lim;
        let lc = numeric::is_hurwitz(&limited).map_err(num("eigenvalues of the limited model"))?;
        let he1 = sym(&(p_bar * &limited + limited.transpose() * p_bar));
        let he1_max = min_max(&he1)?.1;
        let q_bar_lim = sym(&(p_bar * &g * r_lim * g.transpose() * p_bar * 2.0));
        Ok(KLim {
            g,
            k_lim,
            limited,
            lc,
            he1_max,
            q_bar_lim,
        })
    }
}

/// The ingredients of the bound (3.107) on `Edelta`, with the error bounds (3.100) of the inner
/// and outer loops through `lambda_min(P_x)` and `lambda_min(P_g)`.
fn bound_107(
    inp: &LimiterInput,
    q_bar: &Mat,
    q_bar_lim: &Mat,
    pmax: f64,
) -> Result<Bound107, LimiterError> {
    let (q0, _) = min_max(q_bar)?;
    let (q1, _) = min_max(&(q_bar + q_bar_lim))?;
    let px_min = min_max(inp.p_x)?.0;
    let pg_min = min_max(inp.p_g)?.0;
    Ok(Bound107 {
        lambda_max_p_bar: pmax,
        lambda_min_q0: q0,
        lambda_min_q1: q1,
        norm_b_bar_m: norm2(inp.b_bar_m),
        norm_l_bar_y: norm2(inp.l_bar_y),
        norm_l_bar_g: norm2(inp.l_bar_g),
        e_y_factor: norm2(inp.c) / px_min.max(0.0).sqrt(),
        e_gy_factor: norm2(inp.c_g) / pg_min.max(0.0).sqrt(),
        q_bar_lim: q_bar_lim.clone(),
        q_bar: q_bar.clone(),
    })
}

/// The numbers the limiter's certificate checks, as the steps produced them.
struct Evidence<'a> {
    pmin: f64,
    lyap_res: f64,
    limited_abscissa: f64,
    he1_max: f64,
    r_min: f64,
    r_scale: f64,
    accuracy: &'a L1Accuracy,
    zg_cmd_max: f64,
}

/// The limiter's certificate: `Pbar > 0` solving (3.93), the fully limited model (3.98) stable,
/// `V` decreasing for every gamma (3.104)-(3.106), `R_lim >= 0` (3.92), and, as soft checks, the
/// accuracy of the L1 norms behind Corollary 3 (3.108) and its command bound.
fn limiter_checks(inp: &LimiterInput, e: &Evidence) -> Vec<Check> {
    let n_eg = inp.b_bar_m.ncols();
    let mut checks = vec![
        Check::new("lambda_min(Pbar)", "(3.93)", e.pmin, ">", 0.0, true),
        Check::new(
            "Lyapunov residual of (3.93) (relative)",
            "(3.93)",
            e.lyap_res,
            "<=",
            1e-9,
            true,
        ),
        Check::new(
            "spectral abscissa of the fully limited model Abar_m + Bbar k_r K_lim + Bbar_m K_lim",
            "(3.98), gamma = 1",
            e.limited_abscissa,
            "<",
            0.0,
            true,
        ),
        Check::new(
            "lambda_max(He(Pbar (Abar_m + G K_lim))) (decrease of V for every gamma in [0, 1])",
            "(3.104)-(3.106)",
            e.he1_max,
            "<",
            0.0,
            true,
        ),
        Check::new(
            "lambda_min(R_lim)",
            "(3.92)",
            if n_eg > 0 { e.r_min } else { 0.0 },
            ">=",
            -1e-12 * e.r_scale,
            true,
        ),
        Check::new(
            "impulse-response L1 norm: relative quadrature error estimate",
            "(3.108)",
            e.accuracy.discretisation,
            "<=",
            1e-6,
            false,
        ),
        Check::new(
            "impulse-response L1 norm: relative tail bound",
            "(3.108)",
            e.accuracy.tail,
            "<=",
            1e-6,
            false,
        ),
    ];
    if !inp.limits.is_empty() {
        checks.push(
            Check::new(
                "z'_g,cmd,max (Corollary 3)",
                "(3.108)",
                e.zg_cmd_max,
                ">",
                0.0,
                false,
            )
            .with_note("componentwise reading: min over the limits of inside / ||c h_m||_1"),
        );
    }
    checks
}

/// L1 norms of `h(t) = e^{A t} B` (spectral norm) and of `c_i h(t)`.
pub(crate) struct L1Norms {
    pub full: f64,
    pub per_row: Vec<f64>,
    pub accuracy: L1Accuracy,
}

const PANEL_TOL: f64 = 1e-8;
const TAIL_TOL: f64 = 1e-10;
/// Step levels: `0.05 / rho(Abar_m) * 2^k`, `k` from `-LEVELS_BELOW` (resolves the kinks of
/// `|c h(t)|` at its zeros) to `LEVELS_ABOVE`.
const LEVELS_BELOW: usize = 24;
const LEVELS_ABOVE: usize = 60;
const MAX_PANELS: usize = 2_000_000;

/// See the module docs. `beta` and `kappa` are the decay rate and condition number of a
/// Lyapunov function of `A` (`||e^{A s} x|| <= sqrt(kappa) e^{-beta s / 2} ||x||`).
pub(crate) fn impulse_l1(
    a: &Mat,
    b: &Mat,
    rows: &[Mat],
    beta: f64,
    kappa: f64,
) -> Result<L1Norms, LimiterError> {
    let nf = 1 + rows.len();
    let eval = |h: &Mat| -> Vec<f64> {
        let mut out = Vec::with_capacity(nf);
        out.push(norm2(h));
        for r in rows {
            out.push((r * h).norm());
        }
        out
    };
    let rho = numeric::eigenvalues(a)
        .map_err(num("eigenvalues of Abar_m"))?
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max)
        .max(a.norm() * 1e-6)
        .max(f64::MIN_POSITIVE);
    let dt0 = 0.05 / rho;
    // Transition matrices e^{A dt0 2^k} for k in [-LEVELS_BELOW, LEVELS_ABOVE], made on demand.
    let mut ladder: Vec<Option<Mat>> = vec![None; LEVELS_BELOW + LEVELS_ABOVE + 1];
    let mut phi = |k: i32| -> Result<Mat, LimiterError> {
        let idx = (k + LEVELS_BELOW as i32) as usize;
        if ladder[idx].is_none() {
            let dt = dt0 * 2f64.powi(k);
            ladder[idx] = Some(numeric::expm(&(a * dt)).map_err(num("e^{Abar_m dt}"))?);
        }
        Ok(ladder[idx].clone().unwrap_or_else(|| Mat::zeros(0, 0)))
    };
    let row_norms: Vec<f64> = rows.iter().map(|r| r.norm()).collect();
    let tail_factor = if beta > 0.0 && kappa.is_finite() {
        2.0 * kappa.max(1.0).sqrt() / beta
    } else {
        f64::INFINITY
    };
    let mut h = b.clone();
    let mut f0 = eval(&h);
    let mut integral = vec![0.0; nf];
    let mut err = vec![0.0; nf];
    let mut t = 0.0;
    let mut k: i32 = 0;
    let mut calm = 0usize;
    let (mut min_step, mut max_step) = (f64::INFINITY, 0.0f64);
    let mut panels = 0usize;
    let mut converged = false;
    let mut tail_rel = f64::INFINITY;
    while panels < MAX_PANELS {
        // A panel of four steps of length dt (ladder level k).
        let dt = dt0 * 2f64.powi(k);
        let p = phi(k)?;
        let h1 = &p * &h;
        let h2 = &p * &h1;
        let h3 = &p * &h2;
        let h4 = &p * &h3;
        let (f1, f2, f3, f4) = (eval(&h1), eval(&h2), eval(&h3), eval(&h4));
        let mut worst: f64 = 0.0;
        let mut value = vec![0.0; nf];
        let mut perr = vec![0.0; nf];
        for i in 0..nf {
            let coarse = 2.0 * dt / 3.0 * (f0[i] + 4.0 * f2[i] + f4[i]);
            let fine = dt / 3.0 * (f0[i] + 4.0 * f1[i] + 2.0 * f2[i] + 4.0 * f3[i] + f4[i]);
            // Richardson: fine + (fine - coarse) / 15, with |fine - coarse| / 15 its error
            // estimate (of the uncorrected fine value, so conservative).
            value[i] = fine + (fine - coarse) / 15.0;
            perr[i] = (fine - coarse).abs() / 15.0;
            // Relative to the panel, with a floor tied to the integral so far (a panel where the
            // integrand is negligible need not be resolved finely).
            let scale = fine.abs().max(1e-3 * integral[i]).max(f64::MIN_POSITIVE);
            worst = worst.max(perr[i] / scale);
        }
        if worst > PANEL_TOL && k > -(LEVELS_BELOW as i32) {
            k -= 1;
            calm = 0;
            continue;
        }
        for i in 0..nf {
            integral[i] += value[i];
            err[i] += perr[i];
        }
        panels += 1;
        t += 4.0 * dt;
        min_step = min_step.min(dt);
        max_step = max_step.max(dt);
        h = h4;
        f0 = f4;
        if worst < PANEL_TOL / 64.0 {
            calm += 1;
            if calm >= 2 && k < LEVELS_ABOVE as i32 {
                k += 1;
                calm = 0;
            }
        } else {
            calm = 0;
        }
        // The tail beyond t.
        let hn = norm2(&h);
        let full_tail = tail_factor * hn;
        let mut tr: f64 = if integral[0] > 0.0 {
            full_tail / integral[0]
        } else {
            0.0
        };
        for (i, rn) in row_norms.iter().enumerate() {
            let it = integral[i + 1];
            // Integrands that stay negligible next to the full norm are not held to the target.
            if it > 1e-9 * integral[0] * rn {
                tr = tr.max(rn * full_tail / it);
            }
        }
        tail_rel = tr;
        if tr <= TAIL_TOL && hn.is_finite() {
            converged = true;
            break;
        }
    }
    let discretisation = (0..nf)
        .filter(|&i| integral[i] > 0.0)
        .map(|i| err[i] / integral[i])
        .fold(0.0, f64::max);
    Ok(L1Norms {
        full: integral[0],
        per_row: integral[1..].to_vec(),
        accuracy: L1Accuracy {
            horizon: t,
            panels,
            min_step,
            max_step,
            discretisation,
            tail: tail_rel,
            converged,
        },
    })
}
