//! `P_g` found directly from (3.41)-(3.42), without the parametrisation `P_g = P^{-1} X_D P^{-T}`
//! of Sec. 3.2.
//!
//! The parametrisation needs `P` (3.48), which exists only when `[Pi_A; Pi_B^T]` (3.44) has full
//! row rank. But the proof of the outer-loop theorem (3.83)-(3.88) uses only what `P_g` must
//! satisfy: `P_g > 0`, `Pi_A P_g Pi_B = Pi_C` (3.41), and `Pi_B^T He(P_g A_g) Pi_B <= 0` (3.42),
//! strictly or on the vanishing directions of Remarks 12/13/16. When (3.44) is rank deficient,
//! for instance because every outer state is measured (`Pi_B` empty) or because the unmeasured
//! inner states do not enter the kinematics (`Pi_A = 0`), those conditions can still hold, and
//! any `P_g` that meets them certifies. Here they are solved as an SDP in `P_g` itself:
//!
//! - (3.41) is eliminated: `P_g = t P_0 + sum_j z_j N_j` with `P_0` the least-norm symmetric
//!   solution and `N_j` a basis of the symmetric solutions of the homogeneous equation. If no
//!   symmetric `P_g` solves (3.41), that is the failing condition and its residual is reported.
//! - Conditioning is measured in balanced coordinates `D P_g D`, `D` the typical magnitudes of
//!   the outer states (see [`super::balancing`]), so that the choice does not depend on the units
//!   the spec uses: `min kappa  s.t.  I <= D P_g D <= kappa I`.
//! - (3.42) is imposed with the largest decay rate it admits, halved (found by bisection): `Pi_B^T
//!   (He(P_g A_g) + 2 w P_g) Pi_B <= 0`. When that rate is zero the case is non-strict and the
//!   caller's vanishing-direction machinery takes over, as in the parametrised route.
//!
//! The scale of `P_g` is left to the caller when (3.41) is homogeneous (`Pi_C = 0`): there it is
//! free in the conditions above, and it sets the size of `S_g`.

use nalgebra::DMatrix;

use super::sdp::{self, MatrixIneq, Sdp};
use super::xd::{he, norm2, sym, sym_basis};
use super::OuterError;
use crate::numeric;

type Mat = DMatrix<f64>;

/// What the direct route found.
#[derive(Debug, Clone)]
pub(super) struct DirectPg {
    pub p_g: Mat,
    /// Smallest `cond(D P_g D)` found (with the decay imposed).
    pub min_cond: f64,
    /// The decay rate imposed on (3.42), 1/s (0: non-strict).
    pub decay: f64,
    /// The largest decay rate (3.42) admits, 1/s.
    pub max_decay: f64,
    /// Whether (3.41) is homogeneous (`Pi_C = 0`), so that the scale of `P_g` is free.
    pub homogeneous: bool,
    pub status: String,
}

/// Relative residual above which (3.41) counts as having no symmetric solution.
const EQUALITY_TOL: f64 = 1e-9;
/// Largest `t` of the homogenised stage (far beyond any optimum; see `xd.rs`).
const T_MAX: f64 = 1e6;

struct Param {
    p0: Mat,
    basis: Vec<Mat>,
    homogeneous: bool,
}

/// `P_g = t P_0 + sum_j z_j N_j` with (3.41) eliminated.
fn parametrise(pi_a: &Mat, pi_b: &Mat, pi_c: &Mat) -> Result<Param, OuterError> {
    let ng = pi_a.ncols();
    let (a, b) = (pi_a.nrows(), pi_b.ncols());
    let es = sym_basis(ng);
    let rows = a * b;
    let mut g = Mat::zeros(rows, es.len());
    for (k, e) in es.iter().enumerate() {
        let f = pi_a * e * pi_b;
        g.column_mut(k).copy_from_slice(f.as_slice());
    }
    let rhs = nalgebra::DVector::from_column_slice(pi_c.as_slice());
    let (coef, null) = if rows == 0 {
        (
            nalgebra::DVector::zeros(es.len()),
            Mat::identity(es.len(), es.len()),
        )
    } else {
        let coef =
            numeric::pseudo_inverse(&g).map_err(super::num("(3.41) as a linear system"))? * &rhs;
        let residual = (&g * &coef - &rhs).norm();
        let scale = rhs.norm().max(norm2(&g) * coef.norm());
        if residual > EQUALITY_TOL * scale.max(f64::MIN_POSITIVE) && residual > 0.0 {
            return Err(OuterError::Equation341 {
                residual: residual / scale.max(f64::MIN_POSITIVE),
            });
        }
        let null = numeric::right_annihilator(&g).map_err(super::num("kernel of (3.41)"))?;
        (coef, null)
    };
    let combine = |c: &[f64]| {
        let mut m = Mat::zeros(ng, ng);
        for (ck, e) in c.iter().zip(&es) {
            m += e * *ck;
        }
        sym(&m)
    };
    let p0 = combine(coef.as_slice());
    let basis = (0..null.ncols())
        .map(|j| combine(null.column(j).as_slice()))
        .collect();
    let homogeneous = p0.norm() <= EQUALITY_TOL * (1.0 + p0.norm());
    Ok(Param {
        p0: if homogeneous { Mat::zeros(ng, ng) } else { p0 },
        basis,
        homogeneous,
    })
}

/// Which of the two SDPs (as in `xd.rs`'s automatic `X_D`).
#[derive(Clone, Copy)]
enum Stage {
    /// `min kappa  s.t.  I <= D P D <= kappa I` with `P = t P_0 + sum z_j N_j` homogenised
    /// (`t` in `[0, T_MAX]`, or 0 when (3.41) is homogeneous).
    Conditioning,
    /// `t = 1`: `min nu  s.t.  mu I <= D P D <= nu I,  nu <= bound mu`: the smallest `P_g` whose
    /// condition number is within `bound` (only for an inhomogeneous (3.41)).
    Scale { bound: f64 },
}

/// One SDP with the decay `w` imposed on (3.42): the balanced `P_g` and the objective's value.
fn solve_for(
    par: &Param,
    a_g: &Mat,
    pi_b: &Mat,
    d: &Mat,
    w: f64,
    stage: Stage,
) -> Result<(Mat, f64, String), String> {
    let ng = a_g.nrows();
    let b = pi_b.ncols();
    let nz = par.basis.len();
    // Variables: z (nz), then s1, s2: (t, kappa) in the conditioning stage, (mu, nu) in the
    // scale stage.
    let (i1, i2) = (nz, nz + 1);
    let nvar = nz + 2;
    let eye = Mat::identity(ng, ng);
    let zg = Mat::zeros(ng, ng);
    let bal = |m: &Mat| sym(&(d * m * d));
    let (p_const, p0_var) = match stage {
        Stage::Conditioning => (Mat::zeros(ng, ng), bal(&par.p0)),
        Stage::Scale { .. } => (bal(&par.p0), zg.clone()),
    };
    let mut lo: Vec<Mat> = par.basis.iter().map(&bal).collect();
    let mut hi: Vec<Mat> = par.basis.iter().map(|n| -bal(n)).collect();
    match stage {
        Stage::Conditioning => {
            lo.extend([p0_var.clone(), zg.clone()]);
            hi.extend([-&p0_var, eye.clone()]);
        }
        Stage::Scale { .. } => {
            lo.extend([-&eye, zg.clone()]);
            hi.extend([zg.clone(), eye.clone()]);
        }
    }
    let lo_f0 = match stage {
        Stage::Conditioning => -&eye,
        Stage::Scale { .. } => p_const.clone(),
    };
    let mut lmis = vec![
        MatrixIneq { f0: lo_f0, fi: lo },
        MatrixIneq {
            f0: -&p_const,
            fi: hi,
        },
    ];
    if b > 0 {
        // -Pi_B^T (He(P A_g) + 2 w P) Pi_B >= 0 for P = D^-1 (balanced) D^-1, scaled to unit size.
        let d_inv = Mat::from_diagonal(&d.diagonal().map(|v| 1.0 / v));
        let term = |pb: &Mat| {
            let p = &d_inv * pb * &d_inv;
            -(pi_b.transpose() * (he(&(&p * a_g)) + &p * (2.0 * w)) * pi_b)
        };
        let mut fi: Vec<Mat> = par.basis.iter().map(|n| term(&bal(n))).collect();
        let (f0, extra) = match stage {
            Stage::Conditioning => (Mat::zeros(b, b), [term(&p0_var), Mat::zeros(b, b)]),
            Stage::Scale { .. } => (term(&p_const), [Mat::zeros(b, b), Mat::zeros(b, b)]),
        };
        fi.extend(extra);
        let s = fi
            .iter()
            .chain(std::iter::once(&f0))
            .map(norm2)
            .fold(0.0, f64::max);
        let s = if s > 0.0 { s } else { 1.0 };
        lmis.push(MatrixIneq {
            f0: sym(&(f0 / s)),
            fi: fi.iter().map(|f| sym(&(f / s))).collect(),
        });
    }
    let unit = |k: usize, v: f64| {
        let mut a = vec![0.0; nvar];
        a[k] = v;
        a
    };
    let scalar = match stage {
        Stage::Conditioning => vec![
            (unit(i1, -1.0), 0.0),
            (unit(i1, 1.0), if par.homogeneous { 0.0 } else { T_MAX }),
        ],
        Stage::Scale { bound } => {
            let mut ratio = vec![0.0; nvar];
            ratio[i1] = -bound;
            ratio[i2] = 1.0;
            vec![(unit(i1, -1.0), 0.0), (ratio, 0.0)]
        }
    };
    let sol = sdp::solve(
        &Sdp {
            nvar,
            c: unit(i2, 1.0),
            lmis,
            scalar,
        },
        1e-9,
        200,
    )
    .map_err(|f| f.status)?;
    let mut p = p_const.clone();
    if matches!(stage, Stage::Conditioning) {
        p += &p0_var * sol.x[i1];
    }
    for (j, n) in par.basis.iter().enumerate() {
        p += bal(n) * sol.x[j];
    }
    Ok((sym(&p), sol.x[i2], sol.status))
}

/// `P_g` from (3.41)-(3.42) directly; `d` is the balancing of the outer states, `rate_scale`
/// the scale (1/s) the decay rates are compared with.
pub(super) fn direct_p_g(
    pi_a: &Mat,
    pi_b: &Mat,
    pi_c: &Mat,
    a_g: &Mat,
    d: &Mat,
    rate_scale: f64,
    rel_tol: f64,
) -> Result<DirectPg, OuterError> {
    let par = parametrise(pi_a, pi_b, pi_c)?;
    let infeasible = |status: String| OuterError::DirectInfeasible { status };
    let feasible = |w: f64| solve_for(&par, a_g, pi_b, d, w, Stage::Conditioning).is_ok();
    // The largest decay (3.42) admits: bisection on [0, rate_scale].
    let b = pi_b.ncols();
    let tol_w = rel_tol * rate_scale;
    let max_decay = if b == 0 {
        f64::INFINITY
    } else if !feasible(tol_w) {
        0.0
    } else {
        let (mut lo, mut hi) = (tol_w, rate_scale.max(tol_w));
        if feasible(hi) {
            lo = hi;
        } else {
            for _ in 0..40 {
                let mid = 0.5 * (lo + hi);
                if feasible(mid) {
                    lo = mid;
                } else {
                    hi = mid;
                }
                if hi - lo <= 1e-3 * lo {
                    break;
                }
            }
        }
        lo
    };
    let decay = if max_decay.is_finite() {
        0.5 * max_decay
    } else {
        0.0
    };
    let (balanced, min_cond, status) =
        solve_for(&par, a_g, pi_b, d, decay, Stage::Conditioning).map_err(infeasible)?;
    let d_inv = Mat::from_diagonal(&d.diagonal().map(|v| 1.0 / v));
    let (balanced, status) = if par.homogeneous {
        (balanced, status)
    } else {
        let (p, _, st) = solve_for(
            &par,
            a_g,
            pi_b,
            d,
            decay,
            Stage::Scale {
                bound: 2.0 * min_cond.max(1.0),
            },
        )
        .map_err(infeasible)?;
        (p, st)
    };
    Ok(DirectPg {
        p_g: sym(&(&d_inv * balanced * &d_inv)),
        min_cond,
        decay,
        max_decay,
        homogeneous: par.homogeneous,
        status,
    })
}

/// Typical magnitudes of the outer states: the square roots of the `x_gm` diagonal of the
/// controllability Gramian of the outer reference model `(Abar_m, Bbar_m)`, i.e. how far each
/// outer state moves per unit of command. Scaling a state's unit scales its entry alike, so
/// `D P_g D` with `D = diag(1 / magnitude)` does not depend on the units. States the commands do
/// not reach get the smallest nonzero magnitude (or 1 when none moves).
pub(super) fn balancing(a_bar_m: &Mat, b_bar_m: &Mat, n: usize, n_g: usize) -> Mat {
    let q = b_bar_m * b_bar_m.transpose();
    let w = numeric::lyapunov_dual(a_bar_m, &sym(&q)).map(|s| s.p).ok();
    let mags: Vec<f64> = (0..n_g)
        .map(|i| {
            w.as_ref()
                .map_or(0.0, |w| w[(n + i, n + i)].max(0.0).sqrt())
        })
        .collect();
    let top = mags.iter().copied().fold(0.0, f64::max);
    let floor = mags
        .iter()
        .copied()
        .filter(|&m| m > 1e-9 * top)
        .fold(f64::INFINITY, f64::min);
    let floor = if floor.is_finite() { floor } else { 1.0 };
    Mat::from_diagonal(&nalgebra::DVector::from_iterator(
        n_g,
        mags.iter()
            .map(|&m| 1.0 / if m > 1e-9 * top && m > 0.0 { m } else { floor }),
    ))
}
