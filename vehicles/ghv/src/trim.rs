//! Steady level flight: anchoring the deck to the spec's trim, and the trim solver.
//!
//! Steady level flight over the rotating sphere means: V, alpha, beta and the body rates are
//! constant, the attitude is constant relative to the vehicle-carried frame (the absolute rates are
//! the transport rate plus the Earth's, [`GhvModel::steady_rates`]) and the altitude is constant.
//! The navigation states (latitude, longitude) move; that is what cruise is.
//!
//! * [`anchor`] is the inverse problem, solved once when the model is built: with the spec's trim
//!   state and trim surfaces, find the deck's zero-order lift `Z_0`, pitching moment `M_0` and
//!   the throttle such that V', alpha', q' vanish. These are not spec data because they are not
//!   free: they are whatever makes Table 4.5 an equilibrium (the lift balances weight less the
//!   centrifugal relief V^2 / R, the thrust balances the drag `X_0`).
//! * [`solve`] is the forward problem: Newton on `[alpha, beta, theta, u_th, u_elv, u_ail, u_rud]`
//!   for `[V', alpha', beta', p', q', r', h'] = 0` at given V, h, bank, heading and position.

use nalgebra::{DMatrix, DVector};

use super::data::{col, row, VehicleData};
use super::model::{state, GhvModel};

/// Why trimming failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TrimError {
    /// Newton's Jacobian is singular: the unknowns cannot balance the residuals (e.g. a deck
    /// with no elevator or no lift-curve slope).
    #[error("{what}: singular Jacobian (the unknowns do not control the residuals)")]
    Singular {
        /// Which problem.
        what: &'static str,
    },
    /// No convergence within the iteration budget.
    #[error("{what}: no convergence in {iterations} iterations (scaled residual {residual:e})")]
    NoConvergence {
        /// Which problem.
        what: &'static str,
        /// Iterations spent.
        iterations: usize,
        /// Largest scaled residual at the end.
        residual: f64,
    },
    /// The solution exceeds a limit of the vehicle.
    #[error("trim: {0}")]
    Infeasible(String),
}

/// A starting point for [`solve`]: the fixed part of the condition and a guess of the unknowns.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrimGuess {
    /// 12 states; V, h, phi, psi, latitude, longitude are held, alpha, beta, theta are guesses,
    /// the rates are recomputed.
    pub state: [f64; state::N],
    /// U guess.
    pub input: [f64; 4],
}

impl TrimGuess {
    /// The spec's trim condition, with the given throttle.
    pub fn from_data(d: &VehicleData, throttle: f64) -> TrimGuess {
        let t = &d.trim;
        let mut x = [0.0; state::N];
        x[state::V] = t.v;
        x[state::ALPHA] = t.alpha;
        x[state::THETA] = t.theta;
        x[state::H] = t.h;
        x[state::BETA] = t.beta;
        x[state::PHI] = t.phi;
        x[state::PSI] = t.psi;
        x[state::LAT] = t.latitude;
        x[state::LON] = t.longitude;
        TrimGuess {
            state: x,
            input: [throttle, t.surfaces[0], t.surfaces[1], t.surfaces[2]],
        }
    }
}

/// A trimmed condition.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrimSolution {
    /// 12 states.
    pub state: [f64; state::N],
    /// U.
    pub input: [f64; 4],
    /// Newton iterations used.
    pub iterations: usize,
    /// Largest scaled residual at the end (see [`residual_scales`]).
    pub residual: f64,
}

/// Scales of the residuals `[V', alpha', beta', p', q', r', h']`: the size of the terms that
/// cancel in each at trim, so that "converged" means "balanced to a fraction of its terms".
/// V': gravity g (the thrust and drag are of that order); alpha', beta': g / V (lift over m V);
/// p', q', r': the rate the deck's largest zero-order moment term would give, taken as
/// `g / V` per second (a rotation at the flight-path rate); h': V (the climb rate sin(gamma) V).
pub fn residual_scales(m: &GhvModel) -> [f64; 7] {
    let g = m.data.earth.gravity;
    let v = m.data.trim.v;
    [g, g / v, g / v, g / v, g / v, g / v, v]
}

/// Relative convergence tolerance on the scaled residuals: far above the finite-difference and
/// rounding noise (about 1e-13 of the terms) and far below anything physical.
pub const TOLERANCE: f64 = 1e-11;

/// Newton with a central-difference Jacobian and a step-halving line search.
fn newton(
    what: &'static str,
    mut z: Vec<f64>,
    steps: &[f64],
    scales: &[f64],
    f: impl Fn(&[f64]) -> Vec<f64>,
) -> Result<(Vec<f64>, usize, f64), TrimError> {
    let n = z.len();
    let norm = |r: &[f64]| {
        r.iter()
            .zip(scales)
            .map(|(a, s)| (a / s).abs())
            .fold(0.0, f64::max)
    };
    let mut r = f(&z);
    let mut rn = norm(&r);
    for it in 0..50 {
        if rn <= TOLERANCE {
            return Ok((z, it, rn));
        }
        let mut jac = DMatrix::zeros(n, n);
        for j in 0..n {
            let mut zp = z.clone();
            let mut zm = z.clone();
            zp[j] += steps[j];
            zm[j] -= steps[j];
            let (rp, rm) = (f(&zp), f(&zm));
            for i in 0..n {
                jac[(i, j)] = (rp[i] - rm[i]) / (2.0 * steps[j] * scales[i]);
            }
        }
        let rhs = DVector::from_iterator(n, r.iter().zip(scales).map(|(a, s)| -a / s));
        let dz = jac.lu().solve(&rhs).ok_or(TrimError::Singular { what })?;
        let mut lambda = 1.0;
        loop {
            let zt: Vec<f64> = z
                .iter()
                .zip(dz.iter())
                .map(|(a, b)| a + lambda * b)
                .collect();
            let rt = f(&zt);
            let rtn = norm(&rt);
            if rtn.is_finite() && (rtn < rn || lambda < 1e-3) {
                z = zt;
                r = rt;
                rn = rtn;
                break;
            }
            lambda *= 0.5;
        }
    }
    if rn <= TOLERANCE {
        return Ok((z, 50, rn));
    }
    Err(TrimError::NoConvergence {
        what,
        iterations: 50,
        residual: rn,
    })
}

/// The state with the steady rates of its attitude filled in.
fn with_steady_rates(m: &GhvModel, mut x: [f64; state::N]) -> [f64; state::N] {
    let w = m.steady_rates(&x);
    x[state::P] = w.x;
    x[state::Q] = w.y;
    x[state::R] = w.z;
    x
}

/// Anchor the deck: set `Z_0` and `M_0` (and return the throttle) so that the spec's trim state
/// and trim surfaces are an equilibrium of V', alpha', q'. The residuals are affine in the three
/// unknowns, so Newton takes one step (two to confirm).
pub fn anchor(m: &mut GhvModel) -> Result<f64, TrimError> {
    let guess = TrimGuess::from_data(&m.data, 0.0);
    let x = with_steady_rates(m, guess.state);
    let sc = residual_scales(m);
    let base = m.clone();
    let eval = |z: &[f64]| {
        let mut mm = base.clone();
        mm.data.deck.coef[row::Z][col::ZERO] = z[0];
        mm.data.deck.coef[row::M][col::ZERO] = z[1];
        let u = [z[2], guess.input[1], guess.input[2], guess.input[3]];
        let dx = mm.derivative(&x, &u);
        vec![dx[state::V], dx[state::ALPHA], dx[state::Q]]
    };
    let g = m.data.earth.gravity;
    let (z, _, _) = newton(
        "anchoring the deck to the trim",
        vec![-g, 0.0, 0.0],
        &[1e-3 * g, 1e-6, 1e-6],
        &[sc[0], sc[1], sc[4]],
        eval,
    )?;
    m.data.deck.coef[row::Z][col::ZERO] = z[0];
    m.data.deck.coef[row::M][col::ZERO] = z[1];
    Ok(z[2])
}

/// Largest flight-path angle (rad) of the spec's trim attitude that still counts as level.
/// 1e-4 rad (0.006 deg) is far below any climb the spec could mean and far above the rounding
/// of attitudes written in degrees.
pub const LEVEL_TOLERANCE: f64 = 1e-4;

/// How far (rad) the trim may move alpha, beta and theta from the spec's values: it only picks
/// up the Earth's-rotation terms (of order 1e-6 rad on the GHV). Beyond this it has found another
/// equilibrium, not the requested condition.
pub const TRIM_SHIFT_TOLERANCE: f64 = 1e-3;

/// The spec's trim must be steady level flight: the flight-path angle of its attitude,
/// `sin(gamma) = cos(a) cos(b) sin(th) - (sin(ph) sin(b) + cos(ph) sin(a) cos(b)) cos(th)`, must be
/// zero. A `theta = 90 deg` trim was re-trimmed to theta = 178 deg and reported as level flight.
pub fn check_level(t: &super::data::TrimData) -> Result<(), TrimError> {
    let (a, b, th, ph) = (t.alpha, t.beta, t.theta, t.phi);
    let sin_gamma = a.cos() * b.cos() * th.sin()
        - (ph.sin() * b.sin() + ph.cos() * a.sin() * b.cos()) * th.cos();
    let gamma = sin_gamma.clamp(-1.0, 1.0).asin();
    if gamma.abs() > LEVEL_TOLERANCE {
        return Err(TrimError::Infeasible(format!(
            "the trim must be steady level flight, but trim.alpha = {:.4} deg, trim.beta = {:.4} \
             deg, trim.theta = {:.4} deg and trim.phi = {:.4} deg give a flight-path angle of \
             {:.4} deg (at most {LEVEL_TOLERANCE} rad); for wings-level flight theta = alpha",
            a.to_degrees(),
            b.to_degrees(),
            th.to_degrees(),
            ph.to_degrees(),
            gamma.to_degrees()
        )));
    }
    Ok(())
}

/// The trimmed attitude must be the requested one (to [`TRIM_SHIFT_TOLERANCE`]).
pub fn check_near_request(t: &super::data::TrimData, x: &[f64; state::N]) -> Result<(), TrimError> {
    for (name, want, got) in [
        ("alpha", t.alpha, x[state::ALPHA]),
        ("beta", t.beta, x[state::BETA]),
        ("theta", t.theta, x[state::THETA]),
    ] {
        let near = (got - want).abs() <= TRIM_SHIFT_TOLERANCE;
        if !near {
            return Err(TrimError::Infeasible(format!(
                "the trim found {name} = {:.4} deg, not the requested {:.4} deg: that is another \
                 equilibrium, not the spec's flight condition",
                got.to_degrees(),
                want.to_degrees()
            )));
        }
    }
    Ok(())
}

/// Trim for steady level flight from `guess` (see the module documentation).
pub fn solve(m: &GhvModel, guess: &TrimGuess) -> Result<TrimSolution, TrimError> {
    let build = |z: &[f64]| {
        let mut x = guess.state;
        x[state::ALPHA] = z[0];
        x[state::BETA] = z[1];
        x[state::THETA] = z[2];
        (with_steady_rates(m, x), [z[3], z[4], z[5], z[6]])
    };
    let eval = |z: &[f64]| {
        let (x, u) = build(z);
        let dx = m.derivative(&x, &u);
        vec![
            dx[state::V],
            dx[state::ALPHA],
            dx[state::BETA],
            dx[state::P],
            dx[state::Q],
            dx[state::R],
            dx[state::H],
        ]
    };
    let g0 = guess;
    let z0 = vec![
        g0.state[state::ALPHA],
        g0.state[state::BETA],
        g0.state[state::THETA],
        g0.input[0],
        g0.input[1],
        g0.input[2],
        g0.input[3],
    ];
    let steps = [1e-7, 1e-7, 1e-7, 1e-6, 1e-6, 1e-6, 1e-6];
    let (z, iterations, residual) = newton("trim", z0, &steps, &residual_scales(m), eval)?;
    let (x, u) = build(&z);
    let lim = m.data.actuators.deflection_limit;
    if u[1..].iter().any(|s| s.abs() > lim) {
        return Err(TrimError::Infeasible(format!(
            "surfaces {:?} rad exceed the deflection limit {lim} rad",
            &u[1..]
        )));
    }
    Ok(TrimSolution {
        state: x,
        input: u,
        iterations,
        residual,
    })
}
