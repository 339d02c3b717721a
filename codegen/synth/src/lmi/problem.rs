//! Validation, balancing, the a-priori feasibility tests, the explicit feasible point that sets the
//! scale of the unknown, the elimination of the equality of the partial problem, and the final
//! verification. The SDP itself is assembled in [`super::sdp`].

use nalgebra::{DMatrix, DVector, SymmetricEigen};

use super::sdp::{self, SdpInput};
use super::{
    LmiError, LmiOptions, LmiResult, Objective, SolverReport, PD_TOL, SYMMETRY_TOL, VERIFY_FRACTION,
};
use crate::numeric;
use crate::numeric::validate;

/// Relative tolerance of "the vanishing directions lie in ker C" (`||C_b T_2b||_F / ||C_b||_F`).
/// The directions come from an SVD or an eigen-decomposition of computed data, so they are in the
/// kernel to rounding (1e-15 .. 1e-12); 1e-8 accepts that and rejects a wrong basis.
const KERNEL_TOL: f64 = 1e-8;

/// Safety factor of the rounding allowance in the verification of `W T_2 = 0`: forming
/// `P (A + L C)` commits about `n eps` relative errors per entry (a standard dot-product bound);
/// 32 covers the symmetrisation, the balancing and the norms used in the bound.
const ROUNDING_FACTOR: f64 = 32.0;

/// The caller's data, checked and symmetrised.
pub(super) struct Validated {
    pub n: usize,
    pub p_out: usize,
    pub a: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub p: DMatrix<f64>,
    pub q: DMatrix<f64>,
}

pub(super) fn check_finite(what: &'static str, m: &DMatrix<f64>) -> LmiResult<()> {
    Ok(validate::check_finite(what, m)?)
}

fn check_shape(what: &'static str, m: &DMatrix<f64>, rows: usize, cols: usize) -> LmiResult<()> {
    Ok(validate::check_dims(what, m, rows, cols)?)
}

fn check_symmetric(what: &'static str, m: &DMatrix<f64>) -> LmiResult<DMatrix<f64>> {
    validate::check_symmetric(what, m, SYMMETRY_TOL)?;
    Ok(sym(m))
}

impl Validated {
    pub fn new(lmi: &super::CrmLmi) -> LmiResult<Self> {
        let n = lmi.a.nrows();
        check_shape("A", lmi.a, n, n)?;
        if n == 0 {
            return Err(LmiError::Empty);
        }
        let p_out = lmi.c.nrows();
        check_shape("C", lmi.c, p_out, n)?;
        check_shape("P", lmi.p, n, n)?;
        check_shape("Q", lmi.q, n, n)?;
        check_finite("A", lmi.a)?;
        check_finite("C", lmi.c)?;
        check_finite("P", lmi.p)?;
        check_finite("Q", lmi.q)?;
        let p = check_symmetric("P", lmi.p)?;
        let q = check_symmetric("Q", lmi.q)?;
        // Positive definiteness, decided on the unit-diagonal P_b so that a P whose diagonal spans
        // many decades (GHV) is not rejected for its scaling, only for its conditioning.
        let min_eigenvalue = numeric::symmetric_min_eigenvalue(&p)?;
        let balanced_ratio = if (0..n).all(|i| p[(i, i)] > 0.0) {
            let dh = DVector::from_fn(n, |i, _| 1.0 / p[(i, i)].sqrt());
            let pb = congruence_diag(&p, &dh);
            let (lo, hi) = numeric::symmetric_min_max(&pb)?;
            lo / hi
        } else {
            f64::NEG_INFINITY
        };
        if balanced_ratio.is_nan() || balanced_ratio <= PD_TOL {
            return Err(LmiError::NotPositiveDefinite {
                min_eigenvalue,
                balanced_ratio,
                tol: PD_TOL,
            });
        }
        Ok(Validated {
            n,
            p_out,
            a: lmi.a.clone(),
            c: lmi.c.clone(),
            p,
            q,
        })
    }
}

/// `(M + M^T) / 2`.
pub(super) fn sym(m: &DMatrix<f64>) -> DMatrix<f64> {
    (m + m.transpose()) * 0.5
}

/// `He(Z) = Z + Z^T`.
pub(super) fn he(z: &DMatrix<f64>) -> DMatrix<f64> {
    z + z.transpose()
}

/// `D M D` for `D = diag(d)`.
pub(super) fn congruence_diag(m: &DMatrix<f64>, d: &DVector<f64>) -> DMatrix<f64> {
    DMatrix::from_fn(m.nrows(), m.ncols(), |i, j| d[i] * m[(i, j)] * d[j])
}

/// `lambda_max` of the symmetric part; `-inf` for a 0x0 matrix.
pub(super) fn sym_max_eig(m: &DMatrix<f64>) -> LmiResult<f64> {
    if m.nrows() == 0 {
        return Ok(f64::NEG_INFINITY);
    }
    Ok(numeric::symmetric_max_eigenvalue(&sym(m))?)
}

/// Orthonormal basis of `ker M` (columns); the identity for a matrix with no rows.
pub(super) fn kernel(m: &DMatrix<f64>) -> LmiResult<DMatrix<f64>> {
    if m.nrows() == 0 {
        return Ok(DMatrix::identity(m.ncols(), m.ncols()));
    }
    if m.ncols() == 0 {
        return Ok(DMatrix::zeros(0, 0));
    }
    Ok(numeric::right_annihilator(m)?)
}

/// Orthonormal basis of `im M` (columns).
fn range(m: &DMatrix<f64>) -> LmiResult<DMatrix<f64>> {
    Ok(numeric::range_basis(m)?)
}

/// `He(P (A + L C)) + Q` from the caller's (symmetrised) data.
pub(super) fn crm_matrix(d: &Validated, l: &DMatrix<f64>) -> DMatrix<f64> {
    let z = &d.p * (&d.a + l * &d.c);
    he(&z) + &d.q
}

/// The problem in balanced coordinates (see the module docs of [`super`]).
pub(super) struct Balanced {
    n: usize,
    p_out: usize,
    /// `Delta^{-1/2}` and `Delta^{1/2}` as vectors.
    dh: DVector<f64>,
    dsq: DVector<f64>,
    /// Row normalisation of `C_b`: `C' = diag(e) C_b`.
    e: DVector<f64>,
    pb: DMatrix<f64>,
    ab: DMatrix<f64>,
    qb: DMatrix<f64>,
    cb: DMatrix<f64>,
    cp: DMatrix<f64>,
    /// `W_b0 / sigma`, `W_b0 = He(P_b A_b) + Q_b`.
    g0: DMatrix<f64>,
    sigma: f64,
    /// Orthonormal bases of `ker C'` and of its complement `im C'^T`.
    kc: DMatrix<f64>,
    u1: DMatrix<f64>,
}

fn spectral_norm_sym(m: &DMatrix<f64>) -> LmiResult<f64> {
    if m.nrows() == 0 {
        return Ok(0.0);
    }
    let (lo, hi) = numeric::symmetric_min_max(&sym(m))?;
    Ok(lo.abs().max(hi.abs()))
}

impl Balanced {
    pub fn new(d: &Validated) -> LmiResult<Self> {
        let n = d.n;
        let dsq = DVector::from_fn(n, |i, _| d.p[(i, i)].sqrt());
        let dh = dsq.map(|x| 1.0 / x);
        let pb = congruence_diag(&d.p, &dh);
        let ab = DMatrix::from_fn(n, n, |i, j| dsq[i] * d.a[(i, j)] * dh[j]);
        let qb = congruence_diag(&d.q, &dh);
        let cb = DMatrix::from_fn(d.p_out, n, |k, j| d.c[(k, j)] * dh[j]);
        let e = DVector::from_fn(d.p_out, |k, _| {
            let r = cb.row(k).norm();
            if r > 0.0 {
                1.0 / r
            } else {
                1.0
            }
        });
        let cp = DMatrix::from_fn(d.p_out, n, |k, j| e[k] * cb[(k, j)]);
        let hpa = he(&(&pb * &ab));
        let mut sigma = spectral_norm_sym(&hpa)?.max(spectral_norm_sym(&qb)?);
        if sigma <= 0.0 {
            sigma = spectral_norm_sym(&pb)?;
        }
        let g0 = (&hpa + &qb) / sigma;
        let kc = kernel(&cp)?;
        let u1 = kernel(&kc.transpose())?;
        // kernel() of a matrix with no rows is the identity: with ker C' = R^n (C' = 0 or p = 0)
        // the complement must be empty instead.
        let u1 = if kc.ncols() == n {
            DMatrix::zeros(n, 0)
        } else {
            u1
        };
        Ok(Balanced {
            n,
            p_out: d.p_out,
            dh,
            dsq,
            e,
            pb,
            ab,
            qb,
            cb,
            cp,
            g0,
            sigma,
            kc,
            u1,
        })
    }

    /// `He(P_b X C')` for `X` (n x p) in the scaled unknown.
    fn h_of(&self, x: &DMatrix<f64>) -> DMatrix<f64> {
        he(&(&self.pb * x * &self.cp))
    }

    /// The balanced image of a caller's basis `T` (rows times `Delta^{1/2}`), orthonormalised.
    fn to_balanced_basis(&self, t: &DMatrix<f64>) -> DMatrix<f64> {
        DMatrix::from_fn(t.nrows(), t.ncols(), |i, j| self.dsq[i] * t[(i, j)])
    }

    /// `L = sigma Delta^{-1/2} X E` for the scaled unknown `X` (n x p).
    fn unscale(&self, x: &DMatrix<f64>) -> DMatrix<f64> {
        DMatrix::from_fn(self.n, self.p_out, |i, j| {
            self.sigma * self.dh[i] * x[(i, j)] * self.e[j]
        })
    }

    /// The balanced vanishing directions projected onto `ker C'` exactly, so that adding any
    /// multiple of the Finsler term `-rho Pi_{im C'^T}` leaves `W T_2` untouched; a direction
    /// lost in the projection (a rank drop) is refused.
    fn project_on_kernel(&self, yb: &DMatrix<f64>) -> LmiResult<DMatrix<f64>> {
        let proj = range(&(&self.kc * (self.kc.transpose() * yb)))?;
        if proj.ncols() < yb.ncols() {
            return Err(LmiError::VanishingRankDeficient {
                columns: yb.ncols(),
                rank: proj.ncols(),
            });
        }
        Ok(proj)
    }

    pub fn vanishing_directions(&self, rel_tol: f64) -> LmiResult<DMatrix<f64>> {
        let k = self.kc.ncols();
        if k == 0 {
            return Ok(DMatrix::zeros(self.n, 0));
        }
        let s = sym(&(self.kc.transpose() * &self.g0 * &self.kc));
        let eig = SymmetricEigen::try_new(s, f64::EPSILON, 1000 + 100 * k).ok_or(
            numeric::NumericError::DecompositionFailed {
                what: "symmetric eigen (vanishing directions)",
                rows: k,
                cols: k,
            },
        )?;
        let cols: Vec<usize> = (0..k).filter(|&i| eig.eigenvalues[i] >= -rel_tol).collect();
        if cols.is_empty() {
            return Ok(DMatrix::zeros(self.n, 0));
        }
        let vb = &self.kc * eig.eigenvectors.select_columns(cols.iter());
        let t2 = DMatrix::from_fn(self.n, vb.ncols(), |i, j| self.dh[i] * vb[(i, j)]);
        range(&t2)
    }
}

/// Everything a solve returns before it is dressed as `CrmGain` / `PartialCrmGain`.
pub(super) struct Solution {
    pub l: DMatrix<f64>,
    pub strict_max_eig: f64,
    pub full_max_eig: f64,
    pub equality_residual: f64,
    pub vanishing_dim: usize,
    pub norm: f64,
    pub margin_used: f64,
    pub scale: f64,
    pub solver: SolverReport,
}

fn check_options(o: &LmiOptions) -> LmiResult<()> {
    if !(o.margin.is_finite() && o.margin > 0.0) {
        return Err(LmiError::InvalidOption {
            what: "margin",
            value: o.margin,
            expected: "finite and > 0",
        });
    }
    if !(o.equality_tol.is_finite() && o.equality_tol >= 0.0) {
        return Err(LmiError::InvalidOption {
            what: "equality_tol",
            value: o.equality_tol,
            expected: "finite and >= 0",
        });
    }
    if !(o.solver_tol.is_finite() && o.solver_tol > 0.0 && o.solver_tol <= 1e-3) {
        return Err(LmiError::InvalidOption {
            what: "solver_tol",
            value: o.solver_tol,
            expected: "in (0, 1e-3]",
        });
    }
    if o.max_iter == 0 {
        return Err(LmiError::InvalidOption {
            what: "max_iter",
            value: 0.0,
            expected: ">= 1",
        });
    }
    Ok(())
}

/// `vec` (column-major) of an n x p matrix and back.
fn vec_of(m: &DMatrix<f64>) -> DVector<f64> {
    DVector::from_column_slice(m.as_slice())
}

fn mat_of(v: &DVector<f64>, n: usize, p: usize) -> DMatrix<f64> {
    DMatrix::from_column_slice(n, p, v.as_slice())
}

/// The norm the objective minimises, of `L` in the caller's units.
fn objective_norm(objective: Objective, l: &DMatrix<f64>) -> LmiResult<f64> {
    Ok(match objective {
        Objective::MinFrobenius => l.norm(),
        Objective::MinSpectral => {
            if l.is_empty() {
                0.0
            } else {
                numeric::singular_values(l)?[0]
            }
        }
    })
}

/// `lambda_max(W)` of the recomputed `W`, accurate also when `W` is graded (`W = D W_b D` with a
/// well-conditioned `W_b` and `D` spanning many decades, as with the GHV's `P`): a symmetric QR
/// eigen-solver has absolute error `~ eps ||W||`, which can exceed `|lambda_max(W)|` there (a
/// `P_11` of 6e-6 next to a `P_33` of 2e4 makes `lambda_max ~ -1e-11` against `eps ||W|| ~ 1e-11`).
/// So for a negative definite `W` the eigenvalues are taken as `-sigma_i(R)^2` from the Cholesky
/// factor `-W = R^T R` and the one-sided Jacobi SVD of `R`: Cholesky is invariant under diagonal
/// scaling and one-sided Jacobi on a column-scaled matrix gives its singular values to relative
/// accuracy `~ eps cond(W_b)` (Demmel and Veselic 1992). Returns `(lambda_max, true)` then; if the
/// Cholesky factorisation of `-W` fails, `W` is not (numerically) negative definite and the plain
/// eigen-solver's `lambda_max` is returned with `false`.
///
/// Should the SVD fail, `lambda_max(W) = -1 / lambda_max((-W)^{-1})` with the inverse from the
/// same Cholesky factor is used instead (also accurate: the largest eigenvalue of the inverse is
/// well conditioned relative to the inverse's own norm).
pub(super) fn graded_max_eig(w: &DMatrix<f64>) -> LmiResult<(f64, bool)> {
    let neg = -sym(w);
    match neg.cholesky() {
        Some(ch) => {
            let r = ch.l().transpose();
            if let Ok(sv) = numeric::singular_values(&r) {
                let smin = sv[sv.len() - 1];
                if smin > 0.0 {
                    return Ok((-(smin * smin), true));
                }
            }
            let top = sym_max_eig(&ch.inverse())?;
            if top > 0.0 && top.is_finite() {
                Ok((-1.0 / top, true))
            } else {
                Ok((sym_max_eig(w)?, false))
            }
        }
        None => Ok((sym_max_eig(w)?, false)),
    }
}

/// Inverse of a symmetric positive definite matrix through its Cholesky factor.
fn spd_inverse(what: &'static str, m: &DMatrix<f64>) -> LmiResult<DMatrix<f64>> {
    match sym(m).cholesky() {
        Some(ch) => Ok(sym(&ch.inverse())),
        None => Err(numeric::NumericError::NotPositiveDefinite {
            what,
            min_eigenvalue: numeric::symmetric_min_eigenvalue(&sym(m))?,
        }
        .into()),
    }
}

/// The elimination value in original coordinates on the part of `ker C` orthogonal to `t2`.
fn original_elimination(d: &Validated, t2: Option<&DMatrix<f64>>) -> LmiResult<f64> {
    let m = kernel(&d.c)?;
    let m = match t2 {
        Some(t2) if t2.ncols() > 0 && m.ncols() > 0 => {
            let inner = kernel(&(t2.transpose() * &m))?;
            &m * inner
        }
        _ => m,
    };
    if m.ncols() == 0 {
        return Ok(f64::NEG_INFINITY);
    }
    let w0 = he(&(&d.p * &d.a)) + &d.q;
    sym_max_eig(&(m.transpose() * w0 * &m))
}

/// The common solver of the strict (`vanishing = None` or empty) and partial problems: the
/// steps of the module docs of [`super`], each in balanced coordinates, then the verification
/// from the caller's matrices.
pub(super) fn solve(
    lmi: &super::CrmLmi,
    vanishing: Option<&DMatrix<f64>>,
    opts: &LmiOptions,
) -> LmiResult<Solution> {
    check_options(opts)?;
    let d = Validated::new(lmi)?;
    let b = Balanced::new(&d)?;
    let (n, p) = (d.n, d.p_out);
    let margin = opts.margin;
    let sigma = b.sigma;

    let given = balanced_vanishing(&b, vanishing)?;
    let (t2_user, y2_user) = match &given {
        Some(v) => (Some(&v.t2), Some(&v.yb)),
        None => (None, None),
    };
    let y2 = match y2_user {
        Some(yb) => b.project_on_kernel(yb)?,
        None => DMatrix::zeros(n, 0),
    };
    let q = y2.ncols();
    let k1 = a_priori(&d, &b, &y2, t2_user, opts)?;
    let (x0, null) = eliminate_equality(&b, &y2, opts)?;
    let x0m = mat_of(&x0, n, p);
    let g1 = &b.g0 + b.h_of(&x0m);
    let nu = feasible_scale(&b, &g1, &k1, &x0m, margin)?;

    // --- the SDP ------------------------------------------------------------------------------
    let v = if q > 0 {
        kernel(&y2.transpose())?
    } else {
        DMatrix::identity(n, n)
    };
    let omega_raw = DMatrix::from_fn(n, p, |i, j| b.dh[i] * b.e[j]);
    let wmax = omega_raw.max();
    let omega = if wmax > 0.0 {
        &omega_raw / wmax
    } else {
        omega_raw.clone()
    };
    // ||L|| = sigma * wmax * nu * t  (objective value of the scaled problem).
    let objective_unit = sigma * wmax.max(0.0) * nu;
    let input = SdpInput {
        n,
        p,
        omega: &omega,
        x0: &(&x0 / nu),
        null: &null,
        nu,
        v: &v,
        g1: &g1,
        pb: &b.pb,
        cp: &b.cp,
        margin,
        objective: opts.objective,
        opts,
    };
    let (zeta, mut report) = sdp::solve(&input)?;
    report.primal_objective *= objective_unit;
    report.dual_objective *= objective_unit;
    let x = &x0 + &null * zeta * nu;
    let l = b.unscale(&mat_of(&x, n, p));

    let (strict_max_eig, full_max_eig, equality_residual) = verify(&d, &b, &l, y2_user, opts)?;
    let norm = objective_norm(opts.objective, &l)?;
    Ok(Solution {
        l,
        strict_max_eig,
        full_max_eig,
        equality_residual,
        vanishing_dim: q,
        norm,
        margin_used: margin * sigma,
        scale: sigma,
        solver: report,
    })
}

/// The caller's vanishing directions `T_2`, orthonormalised, and their balanced image `Y_2b`.
struct GivenVanishing {
    t2: DMatrix<f64>,
    yb: DMatrix<f64>,
}

/// The caller's vanishing directions in both coordinates (`None` for the strict problem). Both
/// must be meaningful before anything is solved: `T_2` of full column rank (else `W T_2 =
/// 0` counts a direction twice) and inside `ker C` (the module docs: only there can `W` vanish
/// whatever `L` is), to [`KERNEL_TOL`].
fn balanced_vanishing(
    b: &Balanced,
    vanishing: Option<&DMatrix<f64>>,
) -> LmiResult<Option<GivenVanishing>> {
    let t = match vanishing {
        Some(t) => t,
        None => return Ok(None),
    };
    check_shape("vanishing directions T_2", t, b.n, t.ncols())?;
    if t.ncols() == 0 {
        return Ok(None);
    }
    check_finite("vanishing directions T_2", t)?;
    let yb = range(&b.to_balanced_basis(t))?;
    if yb.ncols() < t.ncols() {
        return Err(LmiError::VanishingRankDeficient {
            columns: t.ncols(),
            rank: yb.ncols(),
        });
    }
    let cnorm = b.cp.norm();
    let residual = if cnorm > 0.0 {
        (&b.cp * &yb).norm() / cnorm
    } else {
        0.0
    };
    if residual > KERNEL_TOL {
        return Err(LmiError::VanishingNotInKernel {
            residual,
            tol: KERNEL_TOL,
        });
    }
    Ok(Some(GivenVanishing { t2: range(t)?, yb }))
}

/// The a-priori tests of the module docs: the equality `W T_2 = 0` must be consistent
/// (`M^T W_0 T_2 = 0` does not depend on `L`), and the elimination condition (Lemma 4 / (2.23))
/// must hold with the margin on the rest of `ker C`, so that an infeasible problem is reported
/// with its numbers instead of as a solver failure. Returns `K_1`, that rest of `ker C'`.
fn a_priori(
    d: &Validated,
    b: &Balanced,
    y2: &DMatrix<f64>,
    t2_user: Option<&DMatrix<f64>>,
    opts: &LmiOptions,
) -> LmiResult<DMatrix<f64>> {
    let (q, margin, sigma) = (y2.ncols(), opts.margin, b.sigma);
    if q > 0 {
        let residual = (b.kc.transpose() * &b.g0 * y2).norm();
        if residual > opts.equality_tol {
            return Err(LmiError::EqualityInconsistent {
                residual,
                tol: opts.equality_tol,
            });
        }
    }
    // K1: the part of ker C' orthogonal to the vanishing directions.
    let k1 = if q > 0 {
        &b.kc * kernel(&(y2.transpose() * &b.kc))?
    } else {
        b.kc.clone()
    };
    let bal_elim = sym_max_eig(&(k1.transpose() * &b.g0 * &k1))?;
    if bal_elim >= -margin {
        return Err(LmiError::Infeasible {
            elimination_max_eig: original_elimination(d, t2_user)?,
            balanced_max_eig: bal_elim * sigma,
            required_below: -margin * sigma,
        });
    }
    Ok(k1)
}

/// The equality `W T_2 = 0` of the partial problem as `E vec(X) = f`, eliminated exactly: a
/// particular solution `x0` and a basis of `ker E`, so that the SDP's unknown cannot violate it.
/// The strict problem has `x0 = 0` and every direction free.
fn eliminate_equality(
    b: &Balanced,
    y2: &DMatrix<f64>,
    opts: &LmiOptions,
) -> LmiResult<(DVector<f64>, DMatrix<f64>)> {
    let (n, p, q) = (b.n, b.p_out, y2.ncols());
    let np = n * p;
    if q == 0 {
        return Ok((DVector::zeros(np), DMatrix::identity(np, np)));
    }
    // W'' Y2 = G0 Y2 + He(P_b X C') Y2 with C' Y2 = 0: the X-term is C'^T X^T P_b Y2.
    let pby = b.pb.transpose() * y2; // n x q, row i = P_b[:, i]^T Y2
    let mut e_mat = DMatrix::zeros(n * q, np);
    for j in 0..p {
        for i in 0..n {
            let col = b.cp.row(j).transpose() * pby.row(i); // n x q
            e_mat.column_mut(i + n * j).copy_from_slice(col.as_slice());
        }
    }
    let f = -vec_of(&(&b.g0 * y2));
    let x0 = numeric::pseudo_inverse(&e_mat)? * &f;
    let residual = (&e_mat * &x0 - &f).norm();
    if residual > opts.equality_tol {
        return Err(LmiError::EqualityInconsistent {
            residual,
            tol: opts.equality_tol,
        });
    }
    Ok((x0, kernel(&e_mat)?))
}

/// The size of an explicit feasible point (the Finsler/Schur-complement construction of the
/// module docs), at least 1: the unknown is divided by it so that the interior-point method sees
/// a solution of order one whatever the units of the gain.
fn feasible_scale(
    b: &Balanced,
    g1: &DMatrix<f64>,
    k1: &DMatrix<f64>,
    x0m: &DMatrix<f64>,
    margin: f64,
) -> LmiResult<f64> {
    let n = b.n;
    if b.u1.ncols() == 0 {
        return Ok(1.0);
    }
    let g1m = g1 + DMatrix::identity(n, n) * margin;
    let a11 = b.u1.transpose() * &g1m * &b.u1;
    let schur = if k1.ncols() > 0 {
        let a12 = b.u1.transpose() * &g1m * k1;
        let a22 = k1.transpose() * &g1m * k1;
        let a22_inv = spd_inverse("-K1^T G K1", &(-sym(&a22)))? * -1.0;
        &a11 - &a12 * a22_inv * a12.transpose()
    } else {
        a11
    };
    let lambda = sym_max_eig(&schur)?;
    let rho = 2.0 * lambda.max(0.0) + 1.0;
    let pb_inv = spd_inverse("balanced P", &b.pb)?;
    let cp_pinv = numeric::pseudo_inverse(&b.cp)?;
    let xf = x0m - pb_inv * cp_pinv * (rho / 2.0);
    Ok(xf.norm().max(1.0))
}

/// The verification of the module docs, from the caller's matrices and not the solver's: `-W`
/// negative definite by its Cholesky factor (strict problem), `lambda_max(W_b) <= -margin_used /
/// 2` on the complement of the vanishing directions, and, for the partial problem, `W T_2 = 0`
/// to the equality tolerance plus the rounding that forming `W` commits. Returns
/// `(strict_max_eig, full_max_eig, equality_residual)`.
fn verify(
    d: &Validated,
    b: &Balanced,
    l: &DMatrix<f64>,
    y2_user: Option<&DMatrix<f64>>,
    opts: &LmiOptions,
) -> LmiResult<(f64, f64, f64)> {
    let (n, p, sigma) = (d.n, d.p_out, b.sigma);
    let w = crm_matrix(d, l);
    let (full_max_eig, certified) = graded_max_eig(&w)?;
    let wb = congruence_diag(&w, &b.dh);
    let required_below = -VERIFY_FRACTION * opts.margin * sigma;
    let (strict_max_eig, equality_residual) = match y2_user {
        None => (sym_max_eig(&wb)?, 0.0),
        Some(yb) => {
            let vb = kernel(&yb.transpose())?;
            let strict = sym_max_eig(&(vb.transpose() * &wb * &vb))?;
            (strict, (&wb * yb).norm() / sigma)
        }
    };
    let strict_ok = strict_max_eig <= required_below;
    let full_ok = y2_user.is_some() || (certified && full_max_eig < 0.0);
    if !(strict_ok && full_ok) {
        return Err(LmiError::VerificationFailed {
            max_eig: if y2_user.is_some() {
                strict_max_eig
            } else {
                full_max_eig
            },
            balanced_max_eig: strict_max_eig,
            required_below,
        });
    }
    if y2_user.is_some() {
        let lb = DMatrix::from_fn(n, p, |i, j| b.dsq[i] * l[(i, j)]);
        let rounding = ROUNDING_FACTOR
            * n as f64
            * f64::EPSILON
            * (b.pb.norm() * (b.ab.norm() + lb.norm() * b.cb.norm()) + b.qb.norm())
            / sigma;
        let tol = opts.equality_tol + rounding;
        if equality_residual.is_nan() || equality_residual > tol {
            return Err(LmiError::EqualityVerificationFailed {
                residual: equality_residual,
                tol,
            });
        }
    }
    Ok((strict_max_eig, full_max_eig, equality_residual))
}
