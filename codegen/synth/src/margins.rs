//! Loop-at-input stability margins (THESIS-NOTES E): the loop is broken at one plant input with
//! every other loop closed, and the gain margin (largest lower and smallest upper gain, in dB) and
//! the phase margin (degrees, with its crossover frequency) are reported per input.
//!
//! # Loop model and conventions
//! A [`LoopSystem`] is the open loop from plant inputs `u` (m) to controller outputs `v` (m),
//! `x' = A x + B u`, `v = C x + D u`, closed nominally by `u = v`. A gain `k` (or a phase change
//! `e^{-j phi}`) in loop `i` means `u_i = k v_i` with `u_j = v_j` for `j != i`, so the perturbed
//! closed loop is `A + B (I - K D)^{-1} K C` with `K = diag(1, .., k, .., 1)`. The SISO loop
//! transfer is `l_i(s) = -(u_i -> v_i with the others closed)`, so the nominal loop is
//! `1 + l_i = 0` and the perturbed one `1 + k l_i = 0`.
//!
//! # Method
//! Everything is computed from the *nominal* closed loop, which is Hurwitz, so nothing is ever
//! evaluated at an open-loop pole (integrators and undamped open-loop modes are harmless). With
//! `N = (I - D)^{-1}`, inject `w` at input `i` (`u = v + e_i w`): the nominal closed loop seen
//! from `w` to `v_i` is `H(s) = c0 (sI - A0)^{-1} b0 + d0` with `A0 = A + B N C`, `b0 = B N e_i`,
//! `c0 = e_i^T N C`, `d0 = (D N)_ii`. Then `l_i = -H / (1 + H)`, and a gain `k = 1 + delta` in
//! loop `i` gives the closed loop `A0 + nu b0 c0` with `nu = delta / (1 - delta d0)` (ill-posed
//! at `delta = 1 / d0`). Hence:
//! - a closed-loop pole sits at `j w` for a real gain iff `H(j w)` is real, with
//!   `k = 1 + 1 / H(j w)` (the phase crossovers of `l_i`: `l_i(j w)` real and negative iff
//!   `k > 0`), and `w = 0` is always such a point;
//! - `|l_i(j w)| = 1` iff `Re H(j w) = -1/2` (the gain crossovers).
//!
//! Candidates come from two independent sources:
//! 1. *Exact algebraic* ones. Critical gains: `A0 + nu b0 c0` has an imaginary-axis eigenvalue
//!    only if two of its eigenvalues sum to zero, i.e. the Lyapunov operator
//!    `X -> A(nu) X + X A(nu)^T` on symmetric matrices is singular (the Kronecker-sum "guardian
//!    map"). Its `nu`-dependent part only sees `c0 X`, so the singular `nu` are `-1 / w` for the
//!    eigenvalues `w` of an `n x n` matrix built from `n` solves with the nominal operator
//!    (factored once, shared by all inputs). Gain crossovers: the imaginary-axis eigenvalues of
//!    the Hamiltonian realising `H(s) + H(-s) + 1` (the zeros of `2 Re H + 1` on the axis).
//! 2. *Frequency sweep*: `H(j w)` on a log grid (60 points per decade, from `min(1e-4,
//!    |lambda|_min / 100)` to `max(1e5, 100 |lambda|_max)` over the spectra of `A_L` and `A0`),
//!    refined around every eigenvalue's imaginary part (offsets of `0.1 .. 16` times its real
//!    part: lightly damped modes) and around every exact candidate; sign changes of `Im H` and of
//!    `Re H + 1/2` are refined by bisection to machine precision.
//!
//! The *decision* is then made by eigenvalues of the perturbed closed loop formed directly from
//! `(A, B, C, D)` (not from the `H` parametrisation): candidate gains are visited in order from
//! `k = 1` outwards; the interval before each candidate is sampled, the candidate is a bound
//! when the closed loop is Hurwitz just inside and not just beyond (relative step `1e-6`), or
//! has an eigenvalue on the axis at the candidate itself (a touch), or the loop is ill-posed
//! there. A sample that is unexpectedly unstable is resolved by bisection on the Hurwitz test.
//! Finally probe gains (`k = 2, 10, .., 1e4` and `0.5, 0.1, .., 1e-4` inside the reported
//! interval) must be Hurwitz, otherwise [`MarginError::VerificationFailed`] is returned rather
//! than a number. The phase margin is the minimum over gain crossovers of `180 - |angle l_i|`;
//! it is verified the same way with the complex perturbation `e^{-j phi}` (its closed loop is
//! checked through the real `2n x 2n` embedding, which covers `+phi` and `-phi` at once).
//!
//! # Limits (documented, deliberate)
//! - Gains outside `[GAIN_FLOOR, GAIN_CEIL]` (`-200 dB .. +200 dB`) are not resolved: a loop
//!   stable from `k = 1` down to `GAIN_FLOOR` reports `-inf dB`, up to `GAIN_CEIL` `+inf dB`.
//!   At such gains the closed-loop eigenvalues themselves carry no digits in double precision.
//! - A pole that reaches the axis and returns at exactly the same gain without crossing (a
//!   non-transversal touch) is only reported if one of the candidates lands on it; this is a
//!   measure-zero situation that floating point cannot distinguish from a near miss.
//! - The exact candidate step forms a dense operator of order `n (n + 1) / 2`; loops with more
//!   than [`MAX_STATES`] states are refused ([`MarginError::TooLarge`]).

use nalgebra::{Complex, DMatrix, DVector, Dyn, LU};
use thiserror::Error;

use crate::numeric::validate;
use crate::numeric::{self, InputFault, NumericError};

/// Largest loop order accepted (the symmetric Lyapunov operator then has 1176 unknowns; its one
/// dense LU takes well under a second).
pub const MAX_STATES: usize = 48;

/// Smallest gain resolved as a lower gain-margin bound (-200 dB).
pub const GAIN_FLOOR: f64 = 1e-10;

/// Largest gain resolved as an upper gain-margin bound (+200 dB).
pub const GAIN_CEIL: f64 = 1e10;

/// Relative step used to verify that a bound separates stable from unstable.
const VERIFY_REL: f64 = 1e-6;

/// A frequency-response value is treated as zero when it is below this fraction of the sum of
/// the absolute values of the terms that produced it (rounding level with a wide safety factor).
const NOISE_REL: f64 = 1e-10;

/// Probe gains that must be stable when they lie inside the reported interval.
const PROBES_UP: [f64; 5] = [2.0, 10.0, 1e2, 1e3, 1e4];
const PROBES_DOWN: [f64; 5] = [0.5, 0.1, 1e-2, 1e-3, 1e-4];

/// The open loop from plant inputs `u` to controller outputs `v`, closed by `u = v`.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopSystem {
    /// `n x n`.
    pub a: DMatrix<f64>,
    /// `n x m`.
    pub b: DMatrix<f64>,
    /// `m x n`.
    pub c: DMatrix<f64>,
    /// `m x m`; `I - D` must be invertible (well-posed loop).
    pub d: DMatrix<f64>,
}

/// Margins of the loop broken at one plant input, the other loops closed.
#[derive(Debug, Clone, PartialEq)]
pub struct InputMargin {
    /// Index of the plant input.
    pub input: usize,
    /// `(20 log10 k_lo, 20 log10 k_hi)`: the closed loop is Hurwitz for every gain `k` in
    /// `(k_lo, k_hi)` in this loop. `-inf` / `+inf` when no bound exists within
    /// [`GAIN_FLOOR`] / [`GAIN_CEIL`].
    pub gm_db: (f64, f64),
    /// Smallest `|phi|` (degrees) such that `e^{-j phi}` in this loop puts a closed-loop pole on
    /// the imaginary axis: `min over gain crossovers of 180 - |angle l_i(j w_c)|`. `+inf` when
    /// `|l_i(j w)| = 1` nowhere.
    pub pm_deg: f64,
    /// Gain-crossover frequency (rad/s) achieving `pm_deg`.
    pub crossover_rad_s: Option<f64>,
    /// Frequencies (rad/s, ascending) where `l_i(j w)` is real and negative, i.e. where the
    /// positive gain `k = -1 / l_i(j w)` (within the resolved range) puts a pole at `j w`.
    /// `0.0` appears when `l_i(0)` is negative, `f64::INFINITY` when the high-frequency limit
    /// `l_i(inf)` (direct feedthrough) is negative: the gain at which the loop becomes ill-posed.
    pub phase_crossovers_rad_s: Vec<f64>,
}

/// Why margins could not be computed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MarginError {
    /// Operands do not fit together, or one contains NaN or an infinity.
    #[error(transparent)]
    Input(#[from] InputFault),

    /// The loop has no states: a static loop has no stability margins to speak of.
    #[error("the loop has no states (A is 0x0)")]
    NoStates,

    /// `I - D` is singular: the loop `u = v` is not well-posed.
    #[error("the loop is ill-posed: I - D has smallest singular value {sigma_min:e} <= {tol:e}")]
    IllPosed { sigma_min: f64, tol: f64 },

    /// The nominal closed loop is not Hurwitz, so margins are meaningless.
    #[error(
        "the nominal closed loop is not Hurwitz (spectral abscissa {spectral_abscissa:e}); \
         margins are meaningless"
    )]
    UnstableNominal { spectral_abscissa: f64 },

    /// The loop is larger than the dense exact-candidate step is meant for.
    #[error("the loop has {states} states, more than the {max} the margin computation accepts")]
    TooLarge { states: usize, max: usize },

    /// A computed margin failed its eigenvalue verification (reported instead of a number).
    #[error("input {input}: {what} failed verification at {value:e}: {detail}")]
    VerificationFailed {
        input: usize,
        what: &'static str,
        value: f64,
        detail: String,
    },

    /// A numeric-core routine failed.
    #[error(transparent)]
    Numeric(#[from] NumericError),
}

/// Result alias.
pub type MarginResult<T> = Result<T, MarginError>;

/// State-feedback loop of the thesis convention `u = K_x^T x`: plant `x' = A x + B u`,
/// controller output `v = K_x^T x`. Shapes are checked by [`input_margins`].
pub fn state_feedback_loop(a: &DMatrix<f64>, b: &DMatrix<f64>, k_x: &DMatrix<f64>) -> LoopSystem {
    let m = b.ncols();
    LoopSystem {
        a: a.clone(),
        b: b.clone(),
        c: k_x.transpose(),
        d: DMatrix::zeros(m, m),
    }
}

/// Output-feedback loop: plant `x' = A x + B u`, `y = C x`; compensator the closed-loop
/// reference model used as an observer (thesis (2.8) with `r = 0`),
/// `x_m' = (A + B K_x^T + L C) x_m - L y`, `v = K_x^T x_m`. States `[x; x_m]`. Closed by `u = v`
/// its spectrum is `eig(A + B K_x^T) ∪ eig(A + L C)`.
pub fn output_feedback_loop(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    k_x: &DMatrix<f64>,
    l: &DMatrix<f64>,
) -> MarginResult<LoopSystem> {
    let n = a.nrows();
    shape("A (plant)", a, n, n)?;
    let m = b.ncols();
    shape("B (plant)", b, n, m)?;
    let p = c.nrows();
    shape("C (plant)", c, p, n)?;
    shape("K_x", k_x, n, m)?;
    shape("L", l, n, p)?;
    for (what, x) in [("A (plant)", a), ("B (plant)", b), ("C (plant)", c)] {
        finite(what, x)?;
    }
    finite("K_x", k_x)?;
    finite("L", l)?;
    let kt = k_x.transpose();
    let lc = l * c;
    let am = a + b * &kt + &lc;
    let mut al = DMatrix::zeros(2 * n, 2 * n);
    al.view_mut((0, 0), (n, n)).copy_from(a);
    al.view_mut((n, 0), (n, n)).copy_from(&(-&lc));
    al.view_mut((n, n), (n, n)).copy_from(&am);
    let mut bl = DMatrix::zeros(2 * n, m);
    bl.view_mut((0, 0), (n, m)).copy_from(b);
    let mut cl = DMatrix::zeros(m, 2 * n);
    cl.view_mut((0, n), (m, n)).copy_from(&kt);
    Ok(LoopSystem {
        a: al,
        b: bl,
        c: cl,
        d: DMatrix::zeros(m, m),
    })
}

/// The whole hierarchical loop (thesis ch. 3) broken at the plant inputs: the nominal closed loop
/// `a_cl` in the state `[x; x_g; x_m; x_gm; x_fm]` of `outer::closed_loop`, whose only physical
/// input path is `B K_x^T x_m` in the `x` rows (the `B_cmd r` terms feed the integrator `x_e`,
/// software inside the controller). The open loop takes that path out: `u` enters through `B`,
/// `v = K_x^T x_m`. This is the loop whose margins say how far the input gain may move (Lambda)
/// before the baseline with both loops closed goes unstable; the inner loop's margins alone do
/// not (the outer loop's observer gains can leave them intact and the whole loop fragile).
pub fn hierarchical_loop(
    a_cl: &DMatrix<f64>,
    b: &DMatrix<f64>,
    k_x: &DMatrix<f64>,
    x_m_at: usize,
) -> MarginResult<LoopSystem> {
    let n = b.nrows();
    let m = b.ncols();
    let tot = a_cl.nrows();
    shape("closed loop", a_cl, tot, tot)?;
    shape("K_x", k_x, n, m)?;
    finite("closed loop", a_cl)?;
    finite("K_x", k_x)?;
    if x_m_at < n || x_m_at + n > tot {
        // x_m (n states) must lie after x (n) and inside the loop's state.
        return Err(MarginError::Input(InputFault::DimensionMismatch {
            what: "closed loop (x and x_m blocks)",
            expected: (x_m_at.max(n) + n, x_m_at.max(n) + n),
            found: (tot, tot),
        }));
    }
    let kt = k_x.transpose();
    let mut a = a_cl.clone();
    let bk = b * &kt;
    let mut blk = a.view_mut((0, x_m_at), (n, n));
    blk -= &bk;
    let mut bl = DMatrix::zeros(tot, m);
    bl.view_mut((0, 0), (n, m)).copy_from(b);
    let mut cl = DMatrix::zeros(m, tot);
    cl.view_mut((0, x_m_at), (m, n)).copy_from(&kt);
    Ok(LoopSystem {
        a,
        b: bl,
        c: cl,
        d: DMatrix::zeros(m, m),
    })
}

/// Margins at every plant input. See the module documentation for the method and its limits.
pub fn input_margins(sys: &LoopSystem) -> MarginResult<Vec<InputMargin>> {
    let prep = Prepared::new(sys)?;
    (0..prep.m).map(|i| prep.input_margin(i)).collect()
}

// ---------------------------------------------------------------------------------------------
// Validation helpers

fn shape(what: &'static str, x: &DMatrix<f64>, rows: usize, cols: usize) -> MarginResult<()> {
    Ok(validate::check_dims(what, x, rows, cols)?)
}

fn finite(what: &'static str, x: &DMatrix<f64>) -> MarginResult<()> {
    Ok(validate::check_finite(what, x)?)
}

// ---------------------------------------------------------------------------------------------
// Perturbed closed loops, formed directly from (A, B, C, D)

/// `A + B (I - K D)^{-1} K C` with `K = diag(1, .., k, .., 1)`; `None` if ill-posed.
fn closed_loop_gain(sys: &LoopSystem, i: usize, k: f64) -> Option<DMatrix<f64>> {
    let m = sys.d.nrows();
    let mut kc = sys.c.clone();
    kc.row_mut(i).scale_mut(k);
    let x = if sys.d.iter().all(|&v| v == 0.0) {
        kc
    } else {
        let mut kd = sys.d.clone();
        kd.row_mut(i).scale_mut(k);
        let imkd = DMatrix::identity(m, m) - kd;
        imkd.lu().solve(&kc)?
    };
    let acl = &sys.a + &sys.b * x;
    acl.iter().all(|v| v.is_finite()).then_some(acl)
}

/// Real `2n x 2n` embedding of `A + B (I - K D)^{-1} K C` with `K_ii = e^{-j phi}`: its spectrum
/// is that of the `+phi` and the `-phi` closed loops together. `None` if ill-posed.
fn closed_loop_phase(sys: &LoopSystem, i: usize, phi: f64) -> Option<DMatrix<f64>> {
    let (n, m) = (sys.a.nrows(), sys.d.nrows());
    let g = Complex::from_polar(1.0, -phi);
    let cplx = |x: &DMatrix<f64>| x.map(|v| Complex::new(v, 0.0));
    let mut kc = cplx(&sys.c);
    for j in 0..n {
        kc[(i, j)] *= g;
    }
    let mut kd = cplx(&sys.d);
    for j in 0..m {
        kd[(i, j)] *= g;
    }
    let imkd = DMatrix::<Complex<f64>>::identity(m, m) - kd;
    let x = imkd.lu().solve(&kc)?;
    let acl = cplx(&sys.a) + cplx(&sys.b) * x;
    let mut e = DMatrix::zeros(2 * n, 2 * n);
    for r in 0..n {
        for c in 0..n {
            let z = acl[(r, c)];
            if !(z.re.is_finite() && z.im.is_finite()) {
                return None;
            }
            e[(r, c)] = z.re;
            e[(r, c + n)] = -z.im;
            e[(r + n, c)] = z.im;
            e[(r + n, c + n)] = z.re;
        }
    }
    Some(e)
}

/// [`numeric::eigenvalues`], retried on variants with the same spectrum when the Schur iteration
/// does not converge (nalgebra's QR iteration has no exceptional shifts and can stall on strongly
/// non-normal matrices such as fast-observer loops): the transpose, then orthogonal similarities
/// by fixed pseudo-random rotations, which add rounding of order `eps ||A||`, the order of the
/// Schur form's own backward error.
fn robust_eigenvalues(a: &DMatrix<f64>) -> MarginResult<Vec<Complex<f64>>> {
    let first = match numeric::eigenvalues(a) {
        Ok(ev) => return Ok(ev),
        Err(e @ NumericError::DecompositionFailed { .. }) => e,
        Err(e) => return Err(e.into()),
    };
    if let Ok(ev) = numeric::eigenvalues(&a.transpose()) {
        return Ok(ev);
    }
    let n = a.nrows();
    let mut state: u64 = 0x2545_F491_4F6C_DD1D;
    for _ in 0..4 {
        let r = DMatrix::from_fn(n, n, |_, _| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        });
        let q = r.qr().q();
        if let Ok(ev) = numeric::eigenvalues(&(q.transpose() * a * &q)) {
            return Ok(ev);
        }
    }
    Err(first.into())
}

/// Outcome of a Hurwitz test of a perturbed loop.
struct Stability {
    hurwitz: bool,
    /// An eigenvalue within rounding of the imaginary axis (or the loop is ill-posed).
    on_axis: bool,
    /// Imaginary part (absolute) of the eigenvalue with the largest real part.
    omega: f64,
}

fn stability_of(acl: Option<DMatrix<f64>>) -> MarginResult<Stability> {
    let Some(acl) = acl else {
        return Ok(Stability {
            hurwitz: false,
            on_axis: true,
            omega: f64::INFINITY,
        });
    };
    let eigenvalues = robust_eigenvalues(&acl)?;
    // Rounding of a backward-stable eigensolver: ~eps ||A|| absolutely, plus a relative part for
    // large eigenvalues; 1e3 eps and 1e-8 leave room for the eigenvalue's condition number.
    let scale = 1e3 * f64::EPSILON * acl.norm();
    let mut on_axis = false;
    let mut omega = 0.0;
    let mut best = f64::NEG_INFINITY;
    for z in &eigenvalues {
        if z.re >= -(scale + 1e-8 * z.norm()) {
            on_axis = true;
        }
        if z.re > best {
            best = z.re;
            omega = z.im.abs();
        }
    }
    Ok(Stability {
        hurwitz: best < 0.0,
        on_axis,
        omega,
    })
}

// ---------------------------------------------------------------------------------------------
// Shared preparation

struct Prepared<'s> {
    sys: &'s LoopSystem,
    n: usize,
    m: usize,
    a0: DMatrix<f64>,
    a0c: DMatrix<Complex<f64>>,
    bn: DMatrix<f64>,
    nc: DMatrix<f64>,
    dn: DMatrix<f64>,
    /// Spectra of `A_L` and `A0` (frequency scaling and refinement).
    spectrum: Vec<Complex<f64>>,
    lyap: SymLyapunov,
}

impl<'s> Prepared<'s> {
    fn new(sys: &'s LoopSystem) -> MarginResult<Self> {
        let n = sys.a.nrows();
        shape("A_L", &sys.a, n, n)?;
        let m = sys.b.ncols();
        shape("B_L", &sys.b, n, m)?;
        shape("C_L", &sys.c, m, n)?;
        shape("D_L", &sys.d, m, m)?;
        finite("A_L", &sys.a)?;
        finite("B_L", &sys.b)?;
        finite("C_L", &sys.c)?;
        finite("D_L", &sys.d)?;
        if n == 0 {
            return Err(MarginError::NoStates);
        }
        if n > MAX_STATES {
            return Err(MarginError::TooLarge {
                states: n,
                max: MAX_STATES,
            });
        }
        let imd = DMatrix::identity(m, m) - &sys.d;
        let nmat = if m == 0 {
            DMatrix::zeros(0, 0)
        } else {
            let sv = numeric::singular_values(&imd)?;
            let tol = 1e-12 * sv[0].max(1.0);
            let sigma_min = sv[m - 1];
            if sigma_min <= tol {
                return Err(MarginError::IllPosed { sigma_min, tol });
            }
            imd.lu().try_inverse().ok_or(MarginError::IllPosed {
                sigma_min,
                tol: 1e-12,
            })?
        };
        let bn = &sys.b * &nmat;
        let nc = &nmat * &sys.c;
        let dn = &sys.d * &nmat;
        let a0 = &sys.a + &sys.b * &nc;
        finite("nominal closed loop A + B (I - D)^-1 C", &a0)?;
        let mut spectrum = robust_eigenvalues(&a0)?;
        let abscissa = spectrum
            .iter()
            .map(|z| z.re)
            .fold(f64::NEG_INFINITY, f64::max);
        if abscissa >= 0.0 {
            return Err(MarginError::UnstableNominal {
                spectral_abscissa: abscissa,
            });
        }
        spectrum.extend(robust_eigenvalues(&sys.a)?);
        let lyap = SymLyapunov::new(&a0)?;
        let a0c = a0.map(|v| Complex::new(v, 0.0));
        Ok(Prepared {
            sys,
            n,
            m,
            a0,
            a0c,
            bn,
            nc,
            dn,
            spectrum,
            lyap,
        })
    }

    fn siso(&self, i: usize) -> Siso<'_> {
        Siso {
            a0c: &self.a0c,
            b0: self.bn.column(i).into_owned(),
            c0: self.nc.row(i).transpose(),
            d0: self.dn[(i, i)],
        }
    }

    fn stable_gain(&self, i: usize, k: f64) -> MarginResult<Stability> {
        stability_of(closed_loop_gain(self.sys, i, k))
    }

    fn stable_phase(&self, i: usize, phi: f64) -> MarginResult<Stability> {
        stability_of(closed_loop_phase(self.sys, i, phi))
    }

    fn input_margin(&self, i: usize) -> MarginResult<InputMargin> {
        let siso = self.siso(i);

        // Exact candidates.
        let nus = self.lyap.critical_nus(&siso)?;
        let mut kron_gains = Vec::new();
        let mut seeds = Vec::new();
        for &nu in &nus {
            let den = 1.0 + nu * siso.d0;
            if den != 0.0 {
                let k = 1.0 + nu / den;
                if k.is_finite() && k > 0.0 {
                    kron_gains.push(k);
                }
            }
            // The axis eigenvalue of A0 + nu b0 c0 gives the frequency to refine around.
            let anu = &self.a0 + (&siso.b0 * siso.c0.transpose()) * nu;
            if let Ok(ev) = robust_eigenvalues(&anu) {
                let closest = ev.iter().min_by(|x, y| {
                    (x.re.abs() / (x.norm() + f64::MIN_POSITIVE))
                        .total_cmp(&(y.re.abs() / (y.norm() + f64::MIN_POSITIVE)))
                });
                if let Some(z) = closest {
                    if z.im != 0.0 {
                        seeds.push(z.im.abs());
                    }
                }
            }
        }
        seeds.extend(siso.hamiltonian_seeds(self.n)?);

        let grid = frequency_grid(&self.spectrum, &seeds);
        let evals: Vec<(f64, Eval)> = grid
            .iter()
            .filter_map(|&w| siso.eval(w).map(|e| (w, e)))
            .collect();

        // Phase crossovers: roots of Im H (w > 0), plus w = 0 and w = inf.
        let mut cands: Vec<Candidate> = Vec::new();
        let mut phase_crossovers = Vec::new();
        // `H = 0` is `k = inf`; `H = -1` is `k = 0`, a pole of `l` on the axis (an integrator at
        // w = 0, an undamped open-loop mode otherwise), where `k` is rounding: skip both.
        let significant = |e: &Eval| {
            e.h.re.abs() > NOISE_REL * e.scale && (1.0 + e.h.re).abs() > 1e-9 * e.scale.max(1.0)
        };
        for w in roots(&siso, &evals, Part::Imag) {
            if let Some(e) = siso.eval(w) {
                if significant(&e) {
                    let k = 1.0 + 1.0 / e.h.re;
                    if (GAIN_FLOOR..=GAIN_CEIL).contains(&k) {
                        phase_crossovers.push(w);
                        cands.push(Candidate::plain(k));
                    }
                }
            }
        }
        if let Some(e) = siso.eval(0.0) {
            if significant(&e) {
                let k = 1.0 + 1.0 / e.h.re;
                if (GAIN_FLOOR..=GAIN_CEIL).contains(&k) {
                    phase_crossovers.push(0.0);
                    cands.push(Candidate::plain(k));
                }
            }
        }
        if siso.d0 != 0.0 {
            let k = 1.0 + 1.0 / siso.d0;
            if (GAIN_FLOOR..=GAIN_CEIL).contains(&k) {
                phase_crossovers.push(f64::INFINITY);
                cands.push(Candidate { k, ill_posed: true });
            }
        }
        cands.extend(
            kron_gains
                .into_iter()
                .filter(|k| (GAIN_FLOOR..=GAIN_CEIL).contains(k))
                .map(Candidate::plain),
        );
        phase_crossovers.sort_by(f64::total_cmp);
        phase_crossovers.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * b.abs());

        let k_hi = self.gain_bound(i, &cands, Direction::Up)?;
        let k_lo = self.gain_bound(i, &cands, Direction::Down)?;

        // Gain crossovers and the phase margin.
        let mut best: Option<(f64, f64)> = None;
        for w in roots(&siso, &evals, Part::GainCrossover) {
            if let Some(e) = siso.eval(w) {
                let l = -e.h / (e.h + 1.0);
                let pm = 180.0 - l.arg().to_degrees().abs();
                if best.is_none_or(|(p, _)| pm < p) {
                    best = Some((pm, w));
                }
            }
        }
        let (pm_deg, crossover_rad_s) = self.verify_phase(i, best)?;

        Ok(InputMargin {
            input: i,
            gm_db: (20.0 * k_lo.log10(), 20.0 * k_hi.log10()),
            pm_deg,
            crossover_rad_s,
            phase_crossovers_rad_s: phase_crossovers,
        })
    }

    /// Walk the candidates from `k = 1` outwards and return the first gain at which the closed
    /// loop stops being Hurwitz (`+inf` / `0` if none within the resolved range).
    fn gain_bound(&self, i: usize, cands: &[Candidate], dir: Direction) -> MarginResult<f64> {
        let mut list: Vec<Candidate> = cands
            .iter()
            .copied()
            .filter(|c| match dir {
                Direction::Up => c.k > 1.0,
                Direction::Down => c.k < 1.0,
            })
            .collect();
        list.sort_by(|x, y| match dir {
            Direction::Up => x.k.total_cmp(&y.k),
            Direction::Down => y.k.total_cmp(&x.k),
        });
        // The sweep and the algebraic step usually find the same critical gain to ~1e-14: merge
        // candidates within 1e-9 relative (keeping the one nearer the nominal), otherwise the
        // verification step would have to shrink to the rounding level between them.
        list.dedup_by(|a, b| {
            if (a.k - b.k).abs() <= 1e-9 * b.k.abs() {
                b.ill_posed |= a.ill_posed;
                true
            } else {
                false
            }
        });
        let what = match dir {
            Direction::Up => "upper gain margin",
            Direction::Down => "lower gain margin",
        };
        let fail = |value: f64, detail: String| MarginError::VerificationFailed {
            input: i,
            what,
            value,
            detail,
        };

        // `p` is the last gain known to be stable; the nominal one to start with.
        let mut p = 1.0;
        let mut bound = None;
        for (j, c) in list.iter().enumerate() {
            // The interval between the last stable point and this candidate.
            let mid = mean(p, c.k);
            if !self.stable_gain(i, mid)?.hurwitz {
                bound = Some(self.bisect_gain(i, p, mid)?);
                break;
            }
            p = mid;
            let next = list.get(j + 1).map(|x| x.k);
            let mut step = VERIFY_REL * c.k;
            step = step.min((c.k - p).abs() / 2.0);
            if let Some(nx) = next {
                step = step.min((nx - c.k).abs() / 2.0);
            }
            let (k_in, k_out) = match dir {
                Direction::Up => (c.k - step, c.k + step),
                Direction::Down => (c.k + step, c.k - step),
            };
            if !self.stable_gain(i, k_in)?.hurwitz {
                bound = Some(self.bisect_gain(i, p, k_in)?);
                break;
            }
            p = k_in;
            if c.ill_posed {
                bound = Some(c.k);
                break;
            }
            if !self.stable_gain(i, k_out)?.hurwitz || self.stable_gain(i, c.k)?.on_axis {
                bound = Some(c.k);
                break;
            }
            p = k_out;
        }
        if bound.is_none() {
            // Beyond the last candidate: one sample decides the rest of the range.
            let last = match dir {
                Direction::Up => (p * 2.0).clamp(2.0, GAIN_CEIL),
                Direction::Down => (p / 2.0).clamp(GAIN_FLOOR, 0.5),
            };
            if !self.stable_gain(i, last)?.hurwitz {
                bound = Some(self.bisect_gain(i, p, last)?);
            }
        }
        let result = bound.unwrap_or(match dir {
            Direction::Up => f64::INFINITY,
            Direction::Down => 0.0,
        });

        // Independent probes inside the claimed interval.
        let probes: &[f64] = match dir {
            Direction::Up => &PROBES_UP,
            Direction::Down => &PROBES_DOWN,
        };
        for &pk in probes {
            let inside = match dir {
                Direction::Up => pk < result * (1.0 - VERIFY_REL),
                Direction::Down => pk > result * (1.0 + VERIFY_REL),
            };
            if inside && !self.stable_gain(i, pk)?.hurwitz {
                return Err(fail(
                    pk,
                    format!(
                        "probe gain {pk:e} inside the claimed stable interval (bound {result:e}) \
                         is not Hurwitz: a critical gain was missed"
                    ),
                ));
            }
        }
        Ok(result)
    }

    /// Bisection on the Hurwitz test between a stable and an unstable gain; returns the gain on
    /// the unstable side of the final bracket (relative width ~1e-13).
    fn bisect_gain(&self, i: usize, stable: f64, unstable: f64) -> MarginResult<f64> {
        let (mut s, mut u) = (stable, unstable);
        for _ in 0..200 {
            if (u - s).abs() <= 1e-13 * u.abs().max(s.abs()) {
                break;
            }
            let mid = mean(s, u);
            if mid == s || mid == u {
                break;
            }
            if self.stable_gain(i, mid)?.hurwitz {
                s = mid;
            } else {
                u = mid;
            }
        }
        Ok(u)
    }

    /// Verify the phase margin from the crossover analysis with the complex perturbation.
    fn verify_phase(&self, i: usize, best: Option<(f64, f64)>) -> MarginResult<(f64, Option<f64>)> {
        let fail = |value: f64, detail: String| MarginError::VerificationFailed {
            input: i,
            what: "phase margin",
            value,
            detail,
        };
        let Some((pm, w)) = best else {
            // No gain crossover: no phase change can move a pole onto the axis.
            for j in 1..=8 {
                let phi = (22.5 * j as f64).to_radians();
                let s = self.stable_phase(i, phi)?;
                // phi = 180 deg is ill-posed exactly when |l(inf)| = 1; skip that single point.
                let ill_posed = s.omega.is_infinite();
                if !s.hurwitz && !ill_posed {
                    return Err(fail(
                        22.5 * j as f64,
                        "no gain crossover was found, but this phase change destabilises".into(),
                    ));
                }
            }
            return Ok((f64::INFINITY, None));
        };
        let rad = pm.to_radians();
        for j in 1..8 {
            let phi = rad * j as f64 / 8.0;
            if !self.stable_phase(i, phi)?.hurwitz {
                return Err(fail(
                    phi.to_degrees(),
                    format!(
                        "phase change inside the claimed margin {pm} deg is not Hurwitz: a gain \
                         crossover was missed"
                    ),
                ));
            }
        }
        let inner = rad * 7.0 / 8.0;
        let phi_in = (rad * (1.0 - VERIFY_REL)).max(inner);
        if !self.stable_phase(i, phi_in)?.hurwitz {
            // The crossover is misplaced by more than the verification step: bisect.
            let (mut s, mut u) = (inner, phi_in);
            for _ in 0..200 {
                if u - s <= 1e-13 * u {
                    break;
                }
                let mid = 0.5 * (s + u);
                if self.stable_phase(i, mid)?.hurwitz {
                    s = mid;
                } else {
                    u = mid;
                }
            }
            let st = self.stable_phase(i, u)?;
            return Ok((u.to_degrees(), Some(st.omega)));
        }
        let beyond = self.stable_phase(i, rad * (1.0 + VERIFY_REL))?;
        if beyond.hurwitz && !self.stable_phase(i, rad)?.on_axis {
            return Err(fail(
                pm,
                "closed loop is Hurwitz on both sides of the phase margin and has no eigenvalue on \
                 the axis at it"
                    .into(),
            ));
        }
        Ok((pm, Some(w)))
    }
}

#[derive(Debug, Clone, Copy)]
enum Direction {
    Up,
    Down,
}

#[derive(Debug, Clone, Copy)]
struct Candidate {
    k: f64,
    ill_posed: bool,
}

impl Candidate {
    fn plain(k: f64) -> Self {
        Candidate {
            k,
            ill_posed: false,
        }
    }
}

/// Midpoint of two positive gains: geometric when they are far apart.
fn mean(a: f64, b: f64) -> f64 {
    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
    if lo > 0.0 && hi > 2.0 * lo {
        (lo * hi).sqrt()
    } else {
        0.5 * (lo + hi)
    }
}

// ---------------------------------------------------------------------------------------------
// The injected-input SISO transfer H(s) = c0 (sI - A0)^{-1} b0 + d0

struct Siso<'p> {
    a0c: &'p DMatrix<Complex<f64>>,
    b0: DVector<f64>,
    c0: DVector<f64>,
    d0: f64,
}

#[derive(Debug, Clone, Copy)]
struct Eval {
    h: Complex<f64>,
    /// Sum of the magnitudes of the terms of `c0 x + d0`: the rounding scale of `h`.
    scale: f64,
}

impl Siso<'_> {
    fn eval(&self, w: f64) -> Option<Eval> {
        if !w.is_finite() {
            return None;
        }
        let n = self.b0.len();
        let mut m = -self.a0c.clone();
        for j in 0..n {
            m[(j, j)] += Complex::new(0.0, w);
        }
        let rhs = self.b0.map(|v| Complex::new(v, 0.0));
        let x = m.lu().solve(&rhs)?;
        let mut h = Complex::new(self.d0, 0.0);
        let mut scale = self.d0.abs();
        for j in 0..n {
            let t = x[j] * self.c0[j];
            h += t;
            scale += t.norm();
        }
        (h.re.is_finite() && h.im.is_finite()).then_some(Eval { h, scale })
    }

    /// Imaginary parts of the near-axis eigenvalues of the Hamiltonian whose axis eigenvalues
    /// are the solutions of `Re H(j w) = -1/2`.
    fn hamiltonian_seeds(&self, n: usize) -> MarginResult<Vec<f64>> {
        // F(s) = H0(s) + H0(-s) - 2 rho with rho = -1/2 - d0, realised by
        // (diag(A0, -A0), [b0; b0], [c0, -c0], -2 rho); its zeros are the eigenvalues of
        // A_S - B_S D_S^{-1} C_S. The extra (uncontrollable/unobservable) eigenvalues are those
        // of A0 and -A0, never on the axis.
        let rho = -0.5 - self.d0;
        if rho.abs() < 1e-8 {
            return Ok(Vec::new());
        }
        let mut h = DMatrix::zeros(2 * n, 2 * n);
        for r in 0..n {
            for c in 0..n {
                let a = self.a0c[(r, c)].re;
                h[(r, c)] = a;
                h[(r + n, c + n)] = -a;
            }
        }
        let f = 1.0 / (2.0 * rho);
        for r in 0..n {
            for c in 0..n {
                let t = self.b0[r] * self.c0[c] * f;
                h[(r, c)] += t;
                h[(r, c + n)] -= t;
                h[(r + n, c)] += t;
                h[(r + n, c + n)] -= t;
            }
        }
        if h.iter().any(|v| !v.is_finite()) {
            return Ok(Vec::new());
        }
        // Seeds only refine the sweep, so a Schur failure here is not fatal.
        let Ok(ev) = robust_eigenvalues(&h) else {
            return Ok(Vec::new());
        };
        Ok(ev
            .iter()
            .filter(|z| z.im > 0.0 && z.re.abs() <= 1e-2 * z.norm())
            .map(|z| z.im)
            .collect())
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Part {
    /// `Im H`: phase crossovers.
    Imag,
    /// `Re H + 1/2`: gain crossovers.
    GainCrossover,
}

impl Part {
    /// Sign of the function with rounding-level values counted as zero.
    fn sign(self, e: &Eval) -> i8 {
        let tol = match self {
            Part::Imag => NOISE_REL * e.scale,
            Part::GainCrossover => NOISE_REL * e.scale.max(0.5),
        };
        let v = self.value(e);
        if v > tol {
            1
        } else if v < -tol {
            -1
        } else {
            0
        }
    }
}

impl Part {
    fn value(self, e: &Eval) -> f64 {
        match self {
            Part::Imag => e.h.im,
            Part::GainCrossover => e.h.re + 0.5,
        }
    }
}

/// Sign changes of `part` between consecutive significant samples, refined by bisection.
fn roots(siso: &Siso<'_>, evals: &[(f64, Eval)], part: Part) -> Vec<f64> {
    let mut pts: Vec<(f64, i8)> = evals
        .iter()
        .map(|(w, e)| (*w, part.sign(e)))
        .filter(|(_, s)| *s != 0)
        .collect();
    if part == Part::GainCrossover {
        // A crossover above the grid: compare with the limit Re H(inf) + 1/2 = d0 + 1/2 and
        // extend the grid by decades until the signs agree.
        let lim = siso.d0 + 0.5;
        let lim_sign = if lim > 1e-12 {
            1
        } else if lim < -1e-12 {
            -1
        } else {
            0
        };
        if let Some(&(mut w, mut s)) = pts.last() {
            let mut steps = 0;
            while lim_sign != 0 && s != lim_sign && steps < 40 {
                w *= 10.0;
                steps += 1;
                if let Some(e) = siso.eval(w) {
                    let sw = part.sign(&e);
                    if sw != 0 {
                        pts.push((w, sw));
                        s = sw;
                    }
                }
            }
        }
    }
    let mut out = Vec::new();
    for pair in pts.windows(2) {
        let ((wa, sa), (wb, sb)) = (pair[0], pair[1]);
        if sa != sb {
            if let Some(r) = bisect_frequency(siso, part, wa, sa, wb) {
                out.push(r);
            }
        }
    }
    out
}

fn bisect_frequency(
    siso: &Siso<'_>,
    part: Part,
    mut lo: f64,
    s_lo: i8,
    mut hi: f64,
) -> Option<f64> {
    for _ in 0..200 {
        let mid = mean(lo, hi);
        if mid <= lo || mid >= hi {
            break;
        }
        // The bracket ends are significant; inside it the raw sign is used, so that the root
        // is refined to rounding level and not only to the significance threshold.
        let v = part.value(&siso.eval(mid)?);
        if v == 0.0 {
            return Some(mid);
        }
        let s = if v > 0.0 { 1 } else { -1 };
        if s == s_lo {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

/// Frequency grid: 0, a log grid covering the spectrum, refinement around lightly damped
/// eigenvalues, and tight neighbourhoods of the exact candidate frequencies.
fn frequency_grid(spectrum: &[Complex<f64>], seeds: &[f64]) -> Vec<f64> {
    let (mut lo, mut hi) = (1e-4f64, 1e5f64);
    // Magnitudes are clamped so that absurd spectra cannot overflow the grid bounds.
    for z in spectrum {
        let r = z.norm().min(1e250);
        if r > 0.0 {
            lo = lo.min(1e-2 * r);
            hi = hi.max(1e2 * r);
        }
    }
    for &s in seeds {
        if s.is_finite() && s > 0.0 {
            let s = s.min(1e250);
            lo = lo.min(0.5 * s);
            hi = hi.max(2.0 * s);
        }
    }
    lo = lo.max(hi * 1e-18);
    let mut pts = vec![0.0];
    let (l0, l1) = (lo.log10(), hi.log10());
    let count = ((l1 - l0) * 60.0).ceil().max(1.0) as usize;
    for j in 0..=count {
        pts.push(10f64.powf(l0 + (l1 - l0) * j as f64 / count as f64));
    }
    const OFFSETS: [f64; 8] = [0.1, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0];
    for z in spectrum {
        if z.im > 0.0 && z.im.is_finite() {
            let sigma = z.re.abs().max(1e-9 * z.norm());
            pts.push(z.im);
            for t in OFFSETS {
                pts.push(z.im + t * sigma);
                pts.push(z.im - t * sigma);
            }
        }
    }
    for &s in seeds {
        if s.is_finite() && s > 0.0 {
            pts.push(s);
            for p in 1..=10 {
                let f = 10f64.powi(-p);
                pts.push(s * (1.0 + f));
                pts.push(s * (1.0 - f));
            }
        }
    }
    pts.retain(|w| w.is_finite() && *w >= 0.0);
    pts.sort_by(f64::total_cmp);
    pts.dedup();
    pts
}

// ---------------------------------------------------------------------------------------------
// Exact critical gains: the Lyapunov operator on symmetric matrices

/// LU of `X -> A0 X + X A0^T` on symmetric `X` (coordinates `X_ab`, `a <= b`).
struct SymLyapunov {
    n: usize,
    idx: Vec<usize>,
    lu: LU<f64, Dyn, Dyn>,
}

impl SymLyapunov {
    fn new(a0: &DMatrix<f64>) -> MarginResult<Self> {
        let n = a0.nrows();
        let size = n * (n + 1) / 2;
        let mut idx = vec![0usize; n * n];
        let mut next = 0;
        for a in 0..n {
            for b in a..n {
                idx[a * n + b] = next;
                idx[b * n + a] = next;
                next += 1;
            }
        }
        let mut op = DMatrix::zeros(size, size);
        for a in 0..n {
            for b in a..n {
                let r = idx[a * n + b];
                for c in 0..n {
                    op[(r, idx[c * n + b])] += a0[(a, c)];
                    op[(r, idx[a * n + c])] += a0[(b, c)];
                }
            }
        }
        Ok(SymLyapunov {
            n,
            idx,
            lu: op.lu(),
        })
    }

    /// Real `nu` at which `A0 + nu b0 c0` has two eigenvalues summing to zero (a superset of
    /// the gains with an imaginary-axis eigenvalue).
    fn critical_nus(&self, siso: &Siso<'_>) -> MarginResult<Vec<f64>> {
        let n = self.n;
        let size = n * (n + 1) / 2;
        let (b0, c0) = (&siso.b0, &siso.c0);
        // Right-hand sides b0 e_j^T + e_j b0^T, j = 0..n.
        let mut rhs = DMatrix::zeros(size, n);
        for j in 0..n {
            for a in 0..n {
                for b in a..n {
                    let mut v = 0.0;
                    if b == j {
                        v += b0[a];
                    }
                    if a == j {
                        v += b0[b];
                    }
                    rhs[(self.idx[a * n + b], j)] = v;
                }
            }
        }
        let sol = self.lu.solve(&rhs).ok_or(NumericError::Singular {
            what: "Lyapunov operator of the nominal closed loop",
            detail: "zero pivot although the nominal closed loop is Hurwitz".into(),
        })?;
        // W[:, j] = S_j c0^T.
        let mut w = DMatrix::zeros(n, n);
        let mut wscale: f64 = 0.0;
        for j in 0..n {
            for a in 0..n {
                let mut v = 0.0;
                let mut s = 0.0;
                for b in 0..n {
                    let t = sol[(self.idx[a * n + b], j)] * c0[b];
                    v += t;
                    s += t.abs();
                }
                w[(a, j)] = v;
                wscale = wscale.max(s);
            }
        }
        if w.iter().any(|v| !v.is_finite()) {
            return Err(NumericError::from(InputFault::NonFinite {
                what: "critical-gain matrix",
                row: 0,
                col: 0,
                value: f64::NAN,
            })
            .into());
        }
        let ev = robust_eigenvalues(&w)?;
        Ok(ev
            .iter()
            .filter(|z| z.norm() > NOISE_REL * wscale && z.im.abs() <= 1e-3 * z.norm())
            .map(|z| -1.0 / z.re)
            .filter(|nu| nu.is_finite())
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(r: usize, c: usize, v: &[f64]) -> DMatrix<f64> {
        DMatrix::from_row_slice(r, c, v)
    }

    fn db(k: f64) -> f64 {
        20.0 * k.log10()
    }

    /// SISO loop `l(s) = g P(s)` for a plant `P = (A, B, C, D)`: `u -> v` is `-g P`.
    fn siso_loop(a: DMatrix<f64>, b: DMatrix<f64>, c: DMatrix<f64>, d: f64, g: f64) -> LoopSystem {
        LoopSystem {
            a,
            b,
            c: c * (-g),
            d: m(1, 1, &[-g * d]),
        }
    }

    fn one(sys: &LoopSystem) -> InputMargin {
        let r = input_margins(sys).unwrap();
        assert_eq!(r.len(), 1);
        eprintln!("{r:?}");
        r.into_iter().next().unwrap()
    }

    fn close(x: f64, want: f64, rel: f64) -> bool {
        (x - want).abs() <= rel * want.abs()
    }

    // --- Independent brute-force references (nalgebra's own unbalanced Schur, explicit K) ----

    fn hurwitz_ref(a: &DMatrix<f64>) -> bool {
        // nalgebra's unbalanced Schur (independent of the crate's balanced one) with an
        // iteration cap: its unbounded version does not converge on some embedded phase loops.
        match nalgebra::Schur::try_new(a.clone(), f64::EPSILON, 100_000) {
            Some(s) => s.complex_eigenvalues().iter().all(|z| z.re < 0.0),
            None => numeric::is_hurwitz(a).unwrap().hurwitz,
        }
    }

    fn acl_gain_ref(sys: &LoopSystem, i: usize, k: f64) -> Option<DMatrix<f64>> {
        let mm = sys.d.nrows();
        let mut kk = DMatrix::<f64>::identity(mm, mm);
        kk[(i, i)] = k;
        let inv = (DMatrix::identity(mm, mm) - &kk * &sys.d).try_inverse()?;
        Some(&sys.a + &sys.b * inv * kk * &sys.c)
    }

    fn acl_phase_ref(sys: &LoopSystem, i: usize, phi_deg: f64) -> Option<DMatrix<f64>> {
        // Real embedding of the complex closed loop, written out independently.
        let (n, mm) = (sys.a.nrows(), sys.d.nrows());
        let cx = |x: &DMatrix<f64>| x.map(|v| Complex::new(v, 0.0));
        let mut kk = DMatrix::<Complex<f64>>::identity(mm, mm);
        kk[(i, i)] = Complex::from_polar(1.0, -phi_deg.to_radians());
        let inv = (DMatrix::<Complex<f64>>::identity(mm, mm) - &kk * cx(&sys.d)).try_inverse()?;
        let acl = cx(&sys.a) + cx(&sys.b) * inv * kk * cx(&sys.c);
        Some(DMatrix::from_fn(2 * n, 2 * n, |r, c| {
            let z = acl[(r % n, c % n)];
            match (r < n, c < n) {
                (true, true) | (false, false) => z.re,
                (true, false) => -z.im,
                (false, true) => z.im,
            }
        }))
    }

    /// Brackets of the gain-margin bounds from a scan of `k = 10^t`, `t` in steps of 1/1000
    /// decade over `[1e-4, 1e4]`: `(lo_unstable, lo_stable, hi_stable, hi_unstable)`, with
    /// `0` / `inf` when the scan stays stable to its end.
    fn scan_gain(sys: &LoopSystem, i: usize) -> (f64, f64, f64, f64) {
        let st = |k: f64| acl_gain_ref(sys, i, k).is_some_and(|a| hurwitz_ref(&a));
        assert!(st(1.0));
        let g = |j: i32| 10f64.powf(j as f64 / 1000.0);
        let (mut hs, mut hu) = (1.0, f64::INFINITY);
        for j in 1..=4000 {
            if !st(g(j)) {
                hu = g(j);
                break;
            }
            hs = g(j);
        }
        let (mut ls, mut lu) = (1.0, 0.0);
        for j in 1..=4000 {
            if !st(g(-j)) {
                lu = g(-j);
                break;
            }
            ls = g(-j);
        }
        (lu, ls, hs, hu)
    }

    /// Bracket of the phase margin from a scan of `phi` in steps of 0.02 deg over `(0, 180]`.
    fn scan_phase(sys: &LoopSystem, i: usize) -> (f64, f64) {
        let mut last = 0.0;
        for j in 1..=9000 {
            let phi = j as f64 * 0.02;
            let ok = acl_phase_ref(sys, i, phi).is_some_and(|a| hurwitz_ref(&a));
            if !ok {
                return (last, phi);
            }
            last = phi;
        }
        (180.0, f64::INFINITY)
    }

    /// Independent local check of every finite bound with the reference closed loop: Hurwitz 1%
    /// (of the distance from the nominal) inside the bound and not Hurwitz 1% beyond it; the
    /// same for the phase margin. This is what resolves margins far finer than the scans (the
    /// Doyle loops have bounds within 1e-5 dB and 0.01 deg of the nominal).
    fn check_bounds_locally(sys: &LoopSystem, r: &InputMargin) {
        let i = r.input;
        let st = |k: f64| acl_gain_ref(sys, i, k).is_some_and(|a| hurwitz_ref(&a));
        let (k_lo, k_hi) = (10f64.powf(r.gm_db.0 / 20.0), 10f64.powf(r.gm_db.1 / 20.0));
        if k_hi.is_finite() {
            let d = 0.01 * (k_hi - 1.0);
            assert!(st(k_hi - d), "not Hurwitz just inside k_hi = {k_hi}");
            assert!(!st(k_hi + d), "Hurwitz just beyond k_hi = {k_hi}");
        }
        if k_lo > 0.0 {
            let d = 0.01 * (1.0 - k_lo);
            assert!(st(k_lo + d), "not Hurwitz just inside k_lo = {k_lo}");
            assert!(!st(k_lo - d), "Hurwitz just beyond k_lo = {k_lo}");
        }
        if r.pm_deg.is_finite() {
            let sp = |p: f64| acl_phase_ref(sys, i, p).is_some_and(|a| hurwitz_ref(&a));
            assert!(
                sp(0.99 * r.pm_deg),
                "not Hurwitz just inside pm = {}",
                r.pm_deg
            );
            assert!(
                !sp(1.01 * r.pm_deg),
                "Hurwitz just beyond pm = {}",
                r.pm_deg
            );
        }
    }

    /// Check a computed margin against the scans. The scans resolve 1/1000 decade in gain and
    /// 0.02 deg in phase, so the computed value must lie in the bracket (with 1e-9 relative
    /// slack for a bound that falls on a grid point).
    fn check_against_scan(sys: &LoopSystem, r: &InputMargin) {
        check_bounds_locally(sys, r);
        let i = r.input;
        let (lu, ls, hs, hu) = scan_gain(sys, i);
        let (k_lo, k_hi) = (10f64.powf(r.gm_db.0 / 20.0), 10f64.powf(r.gm_db.1 / 20.0));
        eprintln!("input {i}: scan lo in [{lu}, {ls}], hi in [{hs}, {hu}]; got {k_lo}, {k_hi}");
        assert!(
            k_hi >= hs * (1.0 - 1e-9),
            "k_hi {k_hi} below stable scan point {hs}"
        );
        assert!(
            k_hi <= hu * (1.0 + 1e-9),
            "k_hi {k_hi} above unstable scan point {hu}"
        );
        assert!(
            k_lo <= ls * (1.0 + 1e-9),
            "k_lo {k_lo} above stable scan point {ls}"
        );
        assert!(
            k_lo >= lu * (1.0 - 1e-9),
            "k_lo {k_lo} below unstable scan point {lu}"
        );
        let (ps, pu) = scan_phase(sys, i);
        eprintln!("input {i}: scan pm in [{ps}, {pu}]; got {}", r.pm_deg);
        if pu.is_finite() {
            assert!(r.pm_deg >= ps - 1e-9 && r.pm_deg <= pu + 1e-9);
        } else {
            // Stable for every phase change in (0, 180]: no crossover at all, or only ones at
            // exactly 180 deg (l = +1), which the 0.02 deg scan cannot see past.
            assert!(r.pm_deg >= 180.0 - 1e-9 || r.pm_deg.is_infinite());
        }
    }

    // --- SISO closed forms ----------------------------------------------------------------

    fn triple_lag() -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        (
            m(3, 3, &[-1.0, 1.0, 0.0, 0.0, -1.0, 1.0, 0.0, 0.0, -1.0]),
            m(3, 1, &[0.0, 0.0, 1.0]),
            m(1, 3, &[1.0, 0.0, 0.0]),
        )
    }

    #[test]
    fn third_order_lag_closed_form() {
        // l = k / (s+1)^3: phase -180 deg at w = tan(60 deg) = sqrt 3 where |l| = k / 8, so the
        // upper bound is 8 / k; |l| = 1 at w_c = sqrt(k^(2/3) - 1), PM = 180 - 3 atan(w_c).
        // Bisection refines the crossings to ~eps relative in w; with the simple roots here the
        // margins inherit that, so 1e-9 relative (dB and deg) leaves a wide safety factor.
        let (a, b, c) = triple_lag();
        let k = 2.0;
        let r = one(&siso_loop(a.clone(), b.clone(), c.clone(), 0.0, k));
        assert_eq!(r.gm_db.0, f64::NEG_INFINITY);
        assert!(close(r.gm_db.1, db(8.0 / k), 1e-9), "{:?}", r.gm_db);
        let wc = (k.powf(2.0 / 3.0) - 1.0).sqrt();
        let pm = 180.0 - 3.0 * wc.atan().to_degrees();
        assert!(close(r.pm_deg, pm, 1e-9), "{} vs {pm}", r.pm_deg);
        assert!(close(r.crossover_rad_s.unwrap(), wc, 1e-9));
        assert_eq!(r.phase_crossovers_rad_s.len(), 1);
        assert!(close(r.phase_crossovers_rad_s[0], 3f64.sqrt(), 1e-9));
        check_against_scan(&siso_loop(a.clone(), b.clone(), c.clone(), 0.0, k), &r);

        // k = 0.5: |l| <= 0.5 everywhere, no gain crossover, upper bound 16 (24.08 dB).
        let r = one(&siso_loop(a, b, c, 0.0, 0.5));
        assert!(close(r.gm_db.1, db(16.0), 1e-9));
        assert_eq!(r.pm_deg, f64::INFINITY);
        assert_eq!(r.crossover_rad_s, None);
    }

    #[test]
    fn integrator_loop_has_infinite_gain_margin() {
        // l = k / (s (s + 1)): closed loop s^2 + s + k > 0 for every k > 0, so (-inf, +inf);
        // |l| = 1 at w_c^2 = (sqrt(1 + 4 k^2) - 1) / 2, PM = 90 - atan(w_c).
        let k = 3.0;
        let sys = siso_loop(
            m(2, 2, &[0.0, 1.0, 0.0, -1.0]),
            m(2, 1, &[0.0, 1.0]),
            m(1, 2, &[1.0, 0.0]),
            0.0,
            k,
        );
        let r = one(&sys);
        assert_eq!(r.gm_db, (f64::NEG_INFINITY, f64::INFINITY));
        let wc = (((1.0 + 4.0 * k * k).sqrt() - 1.0) / 2.0).sqrt();
        let pm = 90.0 - wc.atan().to_degrees();
        assert!(close(r.pm_deg, pm, 1e-9), "{} vs {pm}", r.pm_deg);
        assert!(close(r.crossover_rad_s.unwrap(), wc, 1e-9));
        // l(j w) is never real and negative at a finite w > 0 (phase in (-180, -90)), and the
        // w = 0 point is the integrator (k = 0), not a crossover.
        assert!(
            r.phase_crossovers_rad_s.is_empty(),
            "{:?}",
            r.phase_crossovers_rad_s
        );
        check_against_scan(&sys, &r);
    }

    #[test]
    fn conditionally_stable_triple_integrator() {
        // l = K (s+1)^2 / s^3, K = 2: closed loop s^3 + kK s^2 + 2kK s + kK, Routh: stable iff
        // kK > 1/2, so k_lo = 1/4 (-12.04 dB) and no upper bound; at k = 1/4 the closed loop is
        // (s^2 + 1)(s + 1/2): phase crossover at w = 1. |l| = 1 where w^3 - 2 w^2 - 2 = 0, and
        // angle l = 2 atan w - 270 deg, so PM = 2 atan(w_c) - 90 deg.
        let sys = siso_loop(
            m(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]),
            m(3, 1, &[0.0, 0.0, 1.0]),
            m(1, 3, &[1.0, 2.0, 1.0]),
            0.0,
            2.0,
        );
        let r = one(&sys);
        assert!(close(r.gm_db.0, db(0.25), 1e-9), "{:?}", r.gm_db);
        assert_eq!(r.gm_db.1, f64::INFINITY);
        assert_eq!(r.phase_crossovers_rad_s.len(), 1);
        assert!(close(r.phase_crossovers_rad_s[0], 1.0, 1e-9));
        // Newton on the cubic from w = 2.5 (the only real root; converges quadratically).
        let mut wc = 2.5f64;
        for _ in 0..50 {
            wc -= (wc.powi(3) - 2.0 * wc * wc - 2.0) / (3.0 * wc * wc - 4.0 * wc);
        }
        let pm = 2.0 * wc.atan().to_degrees() - 90.0;
        assert!(close(r.pm_deg, pm, 1e-9), "{} vs {pm}", r.pm_deg);
        assert!(close(r.crossover_rad_s.unwrap(), wc, 1e-9));
        check_against_scan(&sys, &r);
    }

    #[test]
    fn unstable_plant_has_finite_lower_margin() {
        // l = 2 / (s - 1): closed loop s - 1 + 2k, stable iff k > 1/2 (-6.02 dB), no upper
        // bound; the critical gain is at w = 0. |l| = 1 at w = sqrt 3, angle l = -120 deg, PM 60.
        let sys = siso_loop(m(1, 1, &[1.0]), m(1, 1, &[1.0]), m(1, 1, &[1.0]), 0.0, 2.0);
        let r = one(&sys);
        assert!(close(r.gm_db.0, db(0.5), 1e-9), "{:?}", r.gm_db);
        assert_eq!(r.gm_db.1, f64::INFINITY);
        assert!(close(r.pm_deg, 60.0, 1e-9));
        assert!(close(r.crossover_rad_s.unwrap(), 3f64.sqrt(), 1e-9));
        assert_eq!(r.phase_crossovers_rad_s, vec![0.0]);
        check_against_scan(&sys, &r);
    }

    #[test]
    fn feedthrough_loop_bound_is_the_ill_posed_gain() {
        // u -> v = 0.4 - 2.4 / (s + 1), so l = -0.4 (s - 5) / (s + 1), l(inf) = -0.4. Closed
        // loop (1 - 0.4 k) s + (1 + 2 k): stable for 0 < k < 2.5, where the pole escapes
        // through infinity (1 + k l(inf) = 0, ill-posed). |l| = 1 at w^2 = 3 / 0.84 with
        // angle l = -(atan(w / 5) + atan w).
        let sys = LoopSystem {
            a: m(1, 1, &[-1.0]),
            b: m(1, 1, &[1.0]),
            c: m(1, 1, &[-2.4]),
            d: m(1, 1, &[0.4]),
        };
        let r = one(&sys);
        assert_eq!(r.gm_db.0, f64::NEG_INFINITY);
        assert!(close(r.gm_db.1, db(2.5), 1e-9), "{:?}", r.gm_db);
        let wc = (3.0f64 / 0.84).sqrt();
        let pm = 180.0 - ((wc / 5.0).atan() + wc.atan()).to_degrees();
        assert!(close(r.pm_deg, pm, 1e-9), "{} vs {pm}", r.pm_deg);
        assert!(close(r.crossover_rad_s.unwrap(), wc, 1e-9));
        assert_eq!(r.phase_crossovers_rad_s, vec![f64::INFINITY]);
        check_against_scan(&sys, &r);
    }

    fn resonant(zeta: f64, g: f64) -> LoopSystem {
        // P = 1 / ((s + 1)(s^2 + 2 zeta s + 1)).
        siso_loop(
            m(
                3,
                3,
                &[-1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, -1.0, -2.0 * zeta],
            ),
            m(3, 1, &[1.0, 0.0, 0.0]),
            m(1, 3, &[0.0, 1.0, 0.0]),
            0.0,
            g,
        )
    }

    #[test]
    fn lightly_damped_mode() {
        // Closed loop s^3 + (1 + 2z) s^2 + (1 + 2z) s + 1 + kg: Routh gives
        // k_hi = (4 z + 4 z^2) / g exactly, at w = sqrt(1 + 2 z). The resonance is 2e-4 rad/s
        // wide: far below the 4% spacing of the log grid.
        let zeta = 1e-4;
        let g = 1e-4;
        let r = one(&resonant(zeta, g));
        let k_hi = (4.0 * zeta + 4.0 * zeta * zeta) / g;
        assert_eq!(r.gm_db.0, f64::NEG_INFINITY);
        assert!(
            close(r.gm_db.1, db(k_hi), 1e-9),
            "{:?} vs {}",
            r.gm_db,
            db(k_hi)
        );
        assert_eq!(r.phase_crossovers_rad_s.len(), 1);
        assert!(close(
            r.phase_crossovers_rad_s[0],
            (1.0 + 2.0 * zeta).sqrt(),
            1e-9
        ));
        // Peak |l| = g / (2 z sqrt 2) = 0.35 < 1: no crossover.
        assert_eq!(r.pm_deg, f64::INFINITY);

        // g = 3.5e-4: peak |l| = 1.24, two crossovers inside the resonance, nominal barely
        // stable (k_hi = 1.143). PM against the phase scan.
        let g = 3.5e-4;
        let sys = resonant(zeta, g);
        let r = one(&sys);
        let k_hi = (4.0 * zeta + 4.0 * zeta * zeta) / g;
        assert!(
            close(r.gm_db.1, db(k_hi), 1e-9),
            "{:?} vs {}",
            r.gm_db,
            db(k_hi)
        );
        assert!(r.pm_deg.is_finite());
        assert!((r.crossover_rad_s.unwrap() - 1.0).abs() < 5.0 * zeta);
        check_against_scan(&sys, &r);
    }

    #[test]
    fn algebraic_candidates_are_exact() {
        // The guardian-map gains and the Hamiltonian crossover frequencies on their own (the
        // sweep alone also finds these loops' margins, so this is what pins the exact step).
        let gains = |sys: &LoopSystem| {
            let prep = Prepared::new(sys).unwrap();
            let siso = prep.siso(0);
            let nus = prep.lyap.critical_nus(&siso).unwrap();
            let ks: Vec<f64> = nus
                .iter()
                .map(|nu| 1.0 + nu / (1.0 + nu * siso.d0))
                .collect();
            (ks, siso.hamiltonian_seeds(prep.n).unwrap())
        };
        let has = |v: &[f64], x: f64, rel: f64| v.iter().any(|y| (y - x).abs() <= rel * x.abs());
        // l = 2 / (s+1)^3: critical gains 4 (at w = sqrt 3) and -1/2 (w = 0, l(0) = 2); the
        // crossover w_c = sqrt(2^(2/3) - 1). Simple, well-separated eigenvalues of small
        // matrices: 1e-10 relative.
        let (a, b, c) = triple_lag();
        let (ks, ws) = gains(&siso_loop(a, b, c, 0.0, 2.0));
        assert!(has(&ks, 4.0, 1e-10) && has(&ks, -0.5, 1e-10), "{ks:?}");
        assert!(
            has(&ws, (2f64.powf(2.0 / 3.0) - 1.0).sqrt(), 1e-10),
            "{ws:?}"
        );
        // The 2e-4-wide resonance: k_hi = (4 z + 4 z^2) / g exactly; the two crossovers inside
        // the resonance are within 3 z of w = 1. The critical gain sits next to a closed-loop
        // pole pair with real part ~ -1e-5, so 1e-8 relative allows for its conditioning.
        let (zeta, g) = (1e-4, 3.5e-4);
        let (ks, ws) = gains(&resonant(zeta, g));
        assert!(
            has(&ks, (4.0 * zeta + 4.0 * zeta * zeta) / g, 1e-8),
            "{ks:?}"
        );
        assert_eq!(
            ws.iter().filter(|w| (*w - 1.0).abs() < 3.0 * zeta).count(),
            2,
            "{ws:?}"
        );
    }

    // --- LQR loops ----------------------------------------------------------------------------

    /// SplitMix64, uniform in [-1, 1).
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
        fn int(&mut self, lo: usize, hi: usize) -> usize {
            lo + (((self.next() + 1.0) / 2.0) * (hi - lo + 1) as f64) as usize % (hi - lo + 1)
        }
        fn matrix(&mut self, r: usize, c: usize) -> DMatrix<f64> {
            DMatrix::from_fn(r, c, |_, _| self.next())
        }
    }

    /// LQR with diagonal R: every loop broken at one input tolerates k in (1/2, inf) and phase
    /// changes below 60 deg (return-difference inequality). The computed bounds must respect
    /// that to within the bisection/rounding accuracy (1e-9 relative in k, 1e-7 deg).
    fn assert_lqr_guarantees(r: &InputMargin) {
        assert!(r.gm_db.0 <= db(0.5) + 1e-7, "lower {:?}", r.gm_db);
        assert_eq!(r.gm_db.1, f64::INFINITY, "upper {:?}", r.gm_db);
        assert!(r.pm_deg >= 60.0 - 1e-7, "pm {}", r.pm_deg);
    }

    #[test]
    fn lqr_loops_keep_their_guaranteed_margins() {
        let mut rng = Rng(42);
        let mut worst_pm = f64::INFINITY;
        for case in 0..40 {
            let n = rng.int(2, 6);
            let mm = rng.int(1, 3);
            let a = rng.matrix(n, n) * 2.0;
            let b = rng.matrix(n, mm);
            let q = DMatrix::identity(n, n);
            let r = DMatrix::from_diagonal(&DVector::from_fn(mm, |_, _| 10f64.powf(rng.next())));
            let sol = numeric::lqr(&a, &b, &q, &r).unwrap();
            let sys = state_feedback_loop(&a, &b, &sol.k_x);
            let res = input_margins(&sys).unwrap_or_else(|e| panic!("case {case}: {e}"));
            assert_eq!(res.len(), mm);
            for im in &res {
                assert_lqr_guarantees(im);
                worst_pm = worst_pm.min(im.pm_deg);
                if case < 8 {
                    check_against_scan(&sys, im);
                }
            }
        }
        eprintln!("smallest LQR phase margin over the random cases: {worst_pm} deg");
    }

    #[test]
    fn ghv_velocity_inner_loop() {
        // Appendix A.1 velocity loop, integral augmented: A = [-0.0058 0; -1 0], B = [16.7465; 0],
        // Q = diag(10, 1), R = 10. l = beta (-k1 s + k2) / (s (s + a)) with K_x = [k1; k2]:
        // closed loop s^2 + (a - k beta k1) s + k beta k2 has positive coefficients for every
        // k > 0 (k1 < 0 < k2), so GM = (-inf, +inf). |l| = 1 solves
        // W^2 + (a^2 - beta^2 k1^2) W - beta^2 k2^2 = 0 in W = w^2, and
        // PM = 180 + atan2(-k1 w, k2) - 90 - atan2(w, a) (degrees).
        let (a_, beta) = (0.0058, 16.7465);
        let a = m(2, 2, &[-a_, 0.0, -1.0, 0.0]);
        let b = m(2, 1, &[beta, 0.0]);
        let sol =
            numeric::lqr(&a, &b, &m(2, 2, &[10.0, 0.0, 0.0, 1.0]), &m(1, 1, &[10.0])).unwrap();
        let (k1, k2) = (sol.k_x[(0, 0)], sol.k_x[(1, 0)]);
        let sys = state_feedback_loop(&a, &b, &sol.k_x);
        let r = one(&sys);
        eprintln!("GHV velocity: K_x = [{k1}, {k2}], margins {r:?}");
        assert_eq!(r.gm_db, (f64::NEG_INFINITY, f64::INFINITY));
        let p = a_ * a_ - beta * beta * k1 * k1;
        let ww = (-p + (p * p + 4.0 * beta * beta * k2 * k2).sqrt()) / 2.0;
        let wc = ww.sqrt();
        let pm = 180.0 + (-k1 * wc).atan2(k2).to_degrees() - 90.0 - wc.atan2(a_).to_degrees();
        assert!(close(r.pm_deg, pm, 1e-9), "{} vs {pm}", r.pm_deg);
        assert!(close(r.crossover_rad_s.unwrap(), wc, 1e-9));
        assert_lqr_guarantees(&r);
        check_against_scan(&sys, &r);
    }

    // --- Output feedback ---------------------------------------------------------------------

    #[test]
    fn output_feedback_with_zero_observer_gain_is_open_loop() {
        // L = 0: the compensator ignores y, so u -> v is identically zero, l = 0, and every
        // gain and phase change leaves the spectrum eig(A) ∪ eig(A + B K_x^T) untouched.
        let a = m(2, 2, &[-1.0, 2.0, -3.0, -0.5]);
        let b = m(2, 1, &[0.0, 1.0]);
        let c = m(1, 2, &[1.0, 0.0]);
        let k = numeric::lqr(&a, &b, &DMatrix::identity(2, 2), &m(1, 1, &[0.1]))
            .unwrap()
            .k_x;
        let sys = output_feedback_loop(&a, &b, &c, &k, &DMatrix::zeros(2, 1)).unwrap();
        let r = one(&sys);
        assert_eq!(r.gm_db, (f64::NEG_INFINITY, f64::INFINITY));
        assert_eq!(r.pm_deg, f64::INFINITY);
        assert!(r.phase_crossovers_rad_s.is_empty());
        let (lu, _, _, hu) = scan_gain(&sys, 0);
        assert_eq!((lu, hu), (0.0, f64::INFINITY));
        check_against_scan(&sys, &r);
    }

    /// Observer gain from the dual LQR: `A + L C` Hurwitz.
    fn observer(
        a: &DMatrix<f64>,
        c: &DMatrix<f64>,
        q: &DMatrix<f64>,
        r: &DMatrix<f64>,
    ) -> DMatrix<f64> {
        numeric::lqr(&a.transpose(), &c.transpose(), q, r)
            .unwrap()
            .k_x
    }

    #[test]
    fn observer_loop_loses_the_lqr_margins() {
        // Doyle's example (1978): the LQR loop keeps its guarantees, the same gain behind an
        // observer does not.
        let a = m(2, 2, &[1.0, 1.0, 0.0, 1.0]);
        let b = m(2, 1, &[0.0, 1.0]);
        let c = m(1, 2, &[1.0, 0.0]);
        let w = m(2, 2, &[1.0, 1.0, 1.0, 1.0]);
        let k = numeric::lqr(&a, &b, &(&w * 60.0), &m(1, 1, &[1.0]))
            .unwrap()
            .k_x;
        let l = observer(&a, &c, &(&w * 60.0), &m(1, 1, &[1.0]));
        let sf = state_feedback_loop(&a, &b, &k);
        let of = output_feedback_loop(&a, &b, &c, &k, &l).unwrap();
        let rs = one(&sf);
        let ro = one(&of);
        assert_lqr_guarantees(&rs);
        check_against_scan(&of, &ro);
        // Strictly smaller on every count (the state-feedback upper bound is infinite).
        assert!(ro.gm_db.1 < rs.gm_db.1);
        assert!(ro.gm_db.0 > rs.gm_db.0);
        assert!(ro.pm_deg < rs.pm_deg - 1.0);
        assert!(ro.gm_db.1.is_finite() && ro.gm_db.1 < 6.0, "{:?}", ro.gm_db);
    }

    #[test]
    fn huge_observer_gains() {
        // CRM-sized gains: a fast observer (|L| ~ 1e4 .. 5e4) on the GHV velocity loop and on a
        // two-state plant. Margins must still verify and match the scans.
        let a = m(2, 2, &[-0.0058, 0.0, -1.0, 0.0]);
        let b = m(2, 1, &[16.7465, 0.0]);
        let c = DMatrix::identity(2, 2);
        let k = numeric::lqr(&a, &b, &m(2, 2, &[10.0, 0.0, 0.0, 1.0]), &m(1, 1, &[10.0]))
            .unwrap()
            .k_x;
        let l = observer(
            &a,
            &c,
            &DMatrix::identity(2, 2),
            &(DMatrix::identity(2, 2) * 1e-9),
        );
        eprintln!("L = {l}");
        assert!(l.amax() > 1e4);
        let of = output_feedback_loop(&a, &b, &c, &k, &l).unwrap();
        let r = one(&of);
        check_against_scan(&of, &r);

        let a = m(2, 2, &[-2.0, -1.0, -1.0, -1.0]);
        let b = m(2, 1, &[1.0, 1.0]);
        let c = m(1, 2, &[0.0, 1.0]);
        let k = numeric::lqr(&a, &b, &DMatrix::identity(2, 2), &m(1, 1, &[1e-6]))
            .unwrap()
            .k_x;
        let l = observer(&a, &c, &(DMatrix::identity(2, 2) * 1e3), &m(1, 1, &[1e-6]));
        eprintln!("K = {k}, L = {l}");
        let of = output_feedback_loop(&a, &b, &c, &k, &l).unwrap();
        let r = one(&of);
        check_against_scan(&of, &r);

        // Doyle's plant with a 5e4-sized observer gain: finite bounds on both sides.
        let a = m(2, 2, &[1.0, 1.0, 0.0, 1.0]);
        let b = m(2, 1, &[0.0, 1.0]);
        let c = m(1, 2, &[1.0, 0.0]);
        let w = m(2, 2, &[1.0, 1.0, 1.0, 1.0]);
        let k = numeric::lqr(&a, &b, &(&w * 60.0), &m(1, 1, &[1.0]))
            .unwrap()
            .k_x;
        let l = observer(&a, &c, &(&w * 2.5e9), &m(1, 1, &[1.0]));
        eprintln!("K = {k}, L = {l}");
        assert!(l.amax() > 4e4);
        let of = output_feedback_loop(&a, &b, &c, &k, &l).unwrap();
        let r = one(&of);
        check_against_scan(&of, &r);
    }

    #[test]
    fn larger_output_feedback_loop() {
        // 20-state plant, 3 inputs, 2 outputs: a 40-state loop (the symmetric Lyapunov operator
        // has 820 unknowns). Checked locally (the scans would be slow at this size) and against
        // the separation principle for the nominal loop.
        let mut rng = Rng(99);
        let (n, mm, p) = (20, 3, 2);
        let a = rng.matrix(n, n) * 1.5;
        let b = rng.matrix(n, mm);
        let c = rng.matrix(p, n);
        let k = numeric::lqr(&a, &b, &DMatrix::identity(n, n), &DMatrix::identity(mm, mm))
            .unwrap()
            .k_x;
        let l = observer(&a, &c, &DMatrix::identity(n, n), &DMatrix::identity(p, p));
        let sys = output_feedback_loop(&a, &b, &c, &k, &l).unwrap();
        let t = std::time::Instant::now();
        let res = input_margins(&sys).unwrap();
        eprintln!("40-state loop, 3 inputs: {:?}", t.elapsed());
        for r in &res {
            eprintln!("{r:?}");
            check_bounds_locally(&sys, r);
        }
    }

    // --- Random MIMO loops against the scans ---------------------------------------------------

    #[test]
    fn random_mimo_loops_match_eigenvalue_scans() {
        let mut rng = Rng(7);
        for case in 0..25 {
            let n = rng.int(2, 5);
            let mm = rng.int(1, 3);
            let b = rng.matrix(n, mm);
            let c = rng.matrix(mm, n) * 2.0;
            let d = if case % 2 == 0 {
                DMatrix::zeros(mm, mm)
            } else {
                rng.matrix(mm, mm) * 0.3
            };
            // Choose A so that the nominal closed loop is a given Hurwitz matrix.
            let t = rng.matrix(n, n) * 2.0;
            let alpha = numeric::spectral_abscissa(&t).unwrap();
            let target = t - DMatrix::identity(n, n) * (alpha + 0.2);
            let nmat = (DMatrix::identity(mm, mm) - &d).try_inverse().unwrap();
            let a = &target - &b * &nmat * &c;
            let sys = LoopSystem { a, b, c, d };
            let res = input_margins(&sys).unwrap_or_else(|e| panic!("case {case}: {e}"));
            for r in &res {
                eprintln!("case {case}: {r:?}");
                check_against_scan(&sys, r);
            }
        }
    }

    // --- Errors -------------------------------------------------------------------------------

    #[test]
    fn unstable_nominal_loop_is_an_error() {
        // l = 10 / (s + 1)^3 > 8: the nominal loop is beyond its upper bound. Closed loop
        // (s + 1)^3 + 10 has roots -1 - 10^(1/3) e^{j pi (2k+1)/3}: abscissa 10^(1/3)/2 - 1.
        let (a, b, c) = triple_lag();
        match input_margins(&siso_loop(a, b, c, 0.0, 10.0)) {
            Err(MarginError::UnstableNominal { spectral_abscissa }) => {
                let want = 10f64.powf(1.0 / 3.0) / 2.0 - 1.0;
                assert!(
                    (spectral_abscissa - want).abs() < 1e-12,
                    "{spectral_abscissa}"
                );
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn bad_inputs_are_errors_not_panics() {
        let ok = LoopSystem {
            a: m(1, 1, &[-1.0]),
            b: m(1, 1, &[1.0]),
            c: m(1, 1, &[0.5]),
            d: m(1, 1, &[0.0]),
        };
        assert!(input_margins(&ok).is_ok());
        let mut s = ok.clone();
        s.d = m(1, 1, &[1.0]);
        assert!(matches!(
            input_margins(&s),
            Err(MarginError::IllPosed { .. })
        ));
        let mut s = ok.clone();
        s.b[(0, 0)] = f64::NAN;
        assert!(matches!(
            input_margins(&s),
            Err(MarginError::Input(InputFault::NonFinite {
                what: "B_L",
                ..
            }))
        ));
        let mut s = ok.clone();
        s.c = m(1, 2, &[1.0, 2.0]);
        assert!(matches!(
            input_margins(&s),
            Err(MarginError::Input(InputFault::DimensionMismatch {
                what: "C_L",
                expected: (1, 1),
                found: (1, 2)
            }))
        ));
        let s = LoopSystem {
            a: DMatrix::zeros(0, 0),
            b: DMatrix::zeros(0, 1),
            c: DMatrix::zeros(1, 0),
            d: DMatrix::zeros(1, 1),
        };
        assert_eq!(input_margins(&s), Err(MarginError::NoStates));
        let big = MAX_STATES + 1;
        let s = LoopSystem {
            a: -DMatrix::identity(big, big),
            b: DMatrix::zeros(big, 1),
            c: DMatrix::zeros(1, big),
            d: DMatrix::zeros(1, 1),
        };
        assert!(matches!(
            input_margins(&s),
            Err(MarginError::TooLarge { .. })
        ));
        // No inputs: nothing to report, but the nominal loop is still checked.
        let s = LoopSystem {
            a: -DMatrix::identity(2, 2),
            b: DMatrix::zeros(2, 0),
            c: DMatrix::zeros(0, 2),
            d: DMatrix::zeros(0, 0),
        };
        assert_eq!(input_margins(&s), Ok(vec![]));
        let s = LoopSystem {
            a: DMatrix::identity(2, 2),
            ..s
        };
        assert!(matches!(
            input_margins(&s),
            Err(MarginError::UnstableNominal { .. })
        ));
        // Builders.
        assert!(matches!(
            output_feedback_loop(
                &ok.a,
                &ok.b,
                &m(1, 1, &[1.0]),
                &m(2, 1, &[1.0, 1.0]),
                &m(1, 1, &[0.0])
            ),
            Err(MarginError::Input(InputFault::DimensionMismatch {
                what: "K_x",
                ..
            }))
        ));
        let bad = state_feedback_loop(&ok.a, &ok.b, &m(2, 1, &[1.0, 1.0]));
        assert!(matches!(
            input_margins(&bad),
            Err(MarginError::Input(InputFault::DimensionMismatch { .. }))
        ));
    }

    #[test]
    fn output_feedback_spectrum_is_separated() {
        let a = m(2, 2, &[0.0, 1.0, 2.0, -1.0]);
        let b = m(2, 1, &[0.0, 1.0]);
        let c = m(1, 2, &[1.0, 0.0]);
        let k = numeric::lqr(&a, &b, &DMatrix::identity(2, 2), &m(1, 1, &[1.0]))
            .unwrap()
            .k_x;
        let l = observer(&a, &c, &DMatrix::identity(2, 2), &m(1, 1, &[1.0]));
        let sys = output_feedback_loop(&a, &b, &c, &k, &l).unwrap();
        let mut got: Vec<Complex<f64>> = numeric::eigenvalues(&(&sys.a + &sys.b * &sys.c)).unwrap();
        let mut want = numeric::eigenvalues(&(&a + &b * k.transpose())).unwrap();
        want.extend(numeric::eigenvalues(&(&a + &l * &c)).unwrap());
        let key = |z: &Complex<f64>| (z.re, z.im);
        got.sort_by(|x, y| key(x).partial_cmp(&key(y)).unwrap());
        want.sort_by(|x, y| key(x).partial_cmp(&key(y)).unwrap());
        for (g, w) in got.iter().zip(&want) {
            assert!((g - w).norm() < 1e-10 * (1.0 + w.norm()), "{g} vs {w}");
        }
    }
}
