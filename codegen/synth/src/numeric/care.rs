//! Continuous algebraic Riccati equation `A^T P + P A - P B R^{-1} B^T P + Q = 0`.
//!
//! Method (chosen because it is short, has no eigenvalue reordering, and is accurate for the
//! orders here once refined):
//! 1. Hamiltonian `H = [A, -G; -Q, -A^T]`, `G = B R^{-1} B^T`, after the symplectic-diagonal
//!    similarity `diag(I, alpha I)` with `alpha = sqrt(||G|| / ||Q||)`, which balances the two
//!    off-diagonal blocks (the thesis's weights range from `R = 1e-6` to `R = 1e8`).
//! 2. Matrix-sign Newton iteration `Z <- (Z / c + c Z^{-1}) / 2` with determinant scaling
//!    `c = |det Z|^{1/2n}` (Byers 1987) until the quadratic phase; the Hamiltonian structure
//!    (`J Z` symmetric) is re-imposed each step so rounding cannot drift off it.
//! 3. `P` from the stable invariant subspace: `(sign H + I) [I; P] = 0`, solved in least squares
//!    (Gardiner-Laub).
//! 4. Newton-Kleinman refinement: `(A - G P_k)^T P_{k+1} + P_{k+1} (A - G P_k) + Q + P_k G P_k = 0`,
//!    kept only while it lowers the residual.
//! 5. Verification: relative residual, `P` symmetric positive semidefinite, `A - G P` Hurwitz.
//!
//! Before any of this, the two conditions for a stabilising solution are tested by PBH so that a
//! failure names its cause: `(A, B)` stabilisable, and no mode of `A` on the imaginary axis
//! unobservable through `Q` (such a mode is an imaginary-axis eigenvalue of `H`).

use nalgebra::{Complex, DMatrix};

use super::eig;
use super::error::{NumResult, NumericError};
use super::lyapunov;
use super::structure;
use super::validate;

/// Knobs of the Riccati solver. The defaults suit every example in the thesis.
#[derive(Debug, Clone, PartialEq)]
pub struct CareOptions {
    /// Cap on sign iterations (with determinant scaling, typical counts are 3-10).
    pub max_sign_iterations: usize,
    /// Newton-Kleinman refinement steps after the sign iteration (each one Lyapunov solve).
    pub newton_steps: usize,
    /// Largest relative residual accepted. 1e-8 means at least half the digits are right even
    /// for a badly conditioned problem; typical results are 1e-16..1e-13. A problem that cannot meet it
    /// is reported rather than silently returned.
    pub residual_tol: f64,
    /// Relative rank tolerance of the PBH pre-checks (see [`structure::DEFAULT_STRUCTURE_TOL`]).
    pub structure_tol: f64,
}

impl Default for CareOptions {
    fn default() -> Self {
        CareOptions {
            max_sign_iterations: 100,
            newton_steps: 2,
            residual_tol: 1e-8,
            structure_tol: structure::DEFAULT_STRUCTURE_TOL,
        }
    }
}

/// A verified stabilising solution.
#[derive(Debug, Clone, PartialEq)]
pub struct CareSolution {
    /// The stabilising solution, symmetric positive semidefinite.
    pub p: DMatrix<f64>,
    /// `||res||_F / (||A^T P|| + ||P A|| + ||P G P|| + ||Q||)` (Frobenius norms).
    pub residual: f64,
    /// `A - B R^{-1} B^T P`.
    pub closed_loop: DMatrix<f64>,
    /// Its eigenvalues, sorted as by [`eig::eigenvalues`].
    pub closed_loop_eigenvalues: Vec<Complex<f64>>,
    /// Largest real part of the closed-loop eigenvalues (negative).
    pub spectral_abscissa: f64,
    /// Smallest eigenvalue of `P` (>= 0 to rounding; > 0 when `(Q, A)` is observable).
    pub p_min_eigenvalue: f64,
    /// Sign iterations used.
    pub sign_iterations: usize,
    /// Newton-Kleinman steps that were accepted.
    pub newton_steps: usize,
}

/// Validated Riccati data with `G = B R^{-1} B^T` formed through a Cholesky factor of `R`.
pub(crate) struct Data {
    pub n: usize,
    pub q: DMatrix<f64>,
    pub g: DMatrix<f64>,
    /// Cholesky factor `L` of `R = L L^T` (`m x m`).
    pub r_chol: nalgebra::Cholesky<f64, nalgebra::Dyn>,
}

pub(crate) fn prepare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> NumResult<Data> {
    let n = validate::square_nonempty("A (Riccati)", a)?;
    validate::rows("B (Riccati)", b, n)?;
    let m = b.ncols();
    if m == 0 {
        return Err(NumericError::Empty {
            what: "B (Riccati)",
            rows: n,
            cols: 0,
        });
    }
    validate::shape("Q (Riccati)", q, n, n)?;
    validate::shape("R (Riccati)", r, m, m)?;
    validate::symmetric("Q (Riccati)", q, 1e-8)?;
    validate::symmetric("R (Riccati)", r, 1e-8)?;
    let q = validate::symmetrise(q);
    let r = validate::symmetrise(r);

    // Q >= 0 to rounding: eigenvalue errors of a symmetric solver are ~ n eps ||Q||.
    let (q_min, q_max) = eig::symmetric_min_max(&q)?;
    let q_tol = 100.0 * n as f64 * f64::EPSILON * q_max.abs().max(q_min.abs());
    if q_min < -q_tol {
        return Err(NumericError::NotPositiveSemidefinite {
            what: "Q (Riccati)",
            min_eigenvalue: q_min,
            tol: -q_tol,
        });
    }
    // R > 0 with a condition number below 1/(m eps), else R^{-1} is meaningless.
    let (r_min, r_max) = eig::symmetric_min_max(&r)?;
    if r_min <= m as f64 * f64::EPSILON * r_max.abs() {
        return Err(NumericError::NotPositiveDefinite {
            what: "R (Riccati)",
            min_eigenvalue: r_min,
        });
    }
    let r_chol = nalgebra::Cholesky::new(r).ok_or(NumericError::NotPositiveDefinite {
        what: "R (Riccati)",
        min_eigenvalue: r_min,
    })?;
    // G = B R^{-1} B^T = W^T W with W = L^{-1} B^T: symmetric PSD by construction.
    let w = r_chol
        .l()
        .solve_lower_triangular(&b.transpose())
        .ok_or_else(|| NumericError::Singular {
            what: "Cholesky factor of R",
            detail: format!("smallest eigenvalue of R {r_min:e}"),
        })?;
    let g = w.transpose() * &w;
    Ok(Data { n, q, g, r_chol })
}

fn residual_matrix(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    q: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> DMatrix<f64> {
    a.transpose() * p + p * a - p * g * p + q
}

fn residual_of(a: &DMatrix<f64>, g: &DMatrix<f64>, q: &DMatrix<f64>, p: &DMatrix<f64>) -> f64 {
    let atp = a.transpose() * p;
    let pa = p * a;
    let pgp = p * g * p;
    let res = &atp + &pa - &pgp + q;
    let den = atp.norm() + pa.norm() + pgp.norm() + q.norm();
    if den == 0.0 {
        if res.norm() == 0.0 {
            0.0
        } else {
            f64::INFINITY
        }
    } else {
        res.norm() / den
    }
}

/// Relative residual of a candidate `P` (for certificates that re-check a stored solution).
pub fn care_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> NumResult<f64> {
    let d = prepare(a, b, q, r)?;
    validate::shape("P (Riccati)", p, d.n, d.n)?;
    Ok(residual_of(a, &d.g, &d.q, p))
}

/// Stabilising solution with default options.
pub fn care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> NumResult<CareSolution> {
    care_with(a, b, q, r, &CareOptions::default())
}

/// Stabilising solution with explicit options.
pub fn care_with(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    opts: &CareOptions,
) -> NumResult<CareSolution> {
    let d = prepare(a, b, q, r)?;
    solve_prepared(a, b, &d, opts)
}

pub(crate) fn solve_prepared(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    d: &Data,
    opts: &CareOptions,
) -> NumResult<CareSolution> {
    let n = d.n;
    let (g, q) = (&d.g, &d.q);
    precheck(a, b, q, opts.structure_tol)?;

    // Step 1: balanced Hamiltonian.
    let (gn, qn) = (g.norm(), q.norm());
    let alpha = if gn > 0.0 && qn > 0.0 {
        (gn / qn).sqrt()
    } else {
        1.0
    };
    let mut h = DMatrix::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(a);
    h.view_mut((0, n), (n, n)).copy_from(&(-g / alpha));
    h.view_mut((n, 0), (n, n)).copy_from(&(-q * alpha));
    h.view_mut((n, n), (n, n)).copy_from(&(-a.transpose()));

    // Step 2: sign iteration.
    let (w, sign_iterations) = sign_iteration(&h, n, opts.max_sign_iterations)?;

    // Step 3: [W12; W22 + I] P = -[W11 + I; W21].
    let mut lhs = DMatrix::zeros(2 * n, n);
    lhs.view_mut((0, 0), (n, n))
        .copy_from(&w.view((0, n), (n, n)));
    lhs.view_mut((n, 0), (n, n))
        .copy_from(&(w.view((n, n), (n, n)) + DMatrix::identity(n, n)));
    let mut rhs = DMatrix::zeros(2 * n, n);
    rhs.view_mut((0, 0), (n, n))
        .copy_from(&(-(w.view((0, 0), (n, n)) + DMatrix::identity(n, n))));
    rhs.view_mut((n, 0), (n, n))
        .copy_from(&(-w.view((n, 0), (n, n))));
    let svd = super::svd::svd(&lhs)?;
    let s_max = svd.s[0];
    let s_min = svd.s[n - 1];
    if s_min <= 2.0 * n as f64 * f64::EPSILON * s_max {
        // The stable subspace is not a graph [I; P]: only possible without stabilisability,
        // which the pre-check rules out up to its tolerance.
        return Err(NumericError::Singular {
            what: "stable invariant subspace basis [W12; W22 + I]",
            detail: format!("sigma_min {s_min:e}, sigma_max {s_max:e}"),
        });
    }
    // Least squares through the SVD: P = V diag(1/s) U^T rhs.
    let mut p_s = DMatrix::zeros(n, n);
    for i in 0..n {
        p_s += svd.v.column(i) * (svd.u.column(i).transpose() * &rhs) / svd.s[i];
    }
    let mut p = validate::symmetrise(&p_s) / alpha;
    let mut residual = residual_of(a, g, q, &p);

    // Step 4: Newton-Kleinman refinement in correction form. With R(P) the Riccati residual,
    // `(A - G P)^T X + X (A - G P) + R(P) = 0`, `P <- P + X` is exactly a Newton-Kleinman step,
    // but the Lyapunov solve's rounding is then relative to the small correction X rather than to
    // P itself, which matters when ||P|| is large (weakly controllable unstable modes).
    let mut newton_steps = 0;
    for _ in 0..opts.newton_steps {
        let ak = a - g * &p;
        if !eig::is_hurwitz(&ak)?.hurwitz {
            break;
        }
        let res = validate::symmetrise(&residual_matrix(a, g, q, &p));
        let Ok(corr) = lyapunov::lyapunov(&ak, &res) else {
            break;
        };
        let next = validate::symmetrise(&(&p + &corr.p));
        let r_next = residual_of(a, g, q, &next);
        if r_next.is_finite() && r_next < residual {
            p = next;
            residual = r_next;
            newton_steps += 1;
        } else {
            break;
        }
    }

    // Step 5: verification.
    let closed_loop = a - g * &p;
    let hc = eig::is_hurwitz(&closed_loop)?;
    let (p_min, p_max) = eig::symmetric_min_max(&p)?;
    let mut problems = Vec::new();
    // Written so that a NaN residual also fails.
    if residual.is_nan() || residual > opts.residual_tol {
        problems.push(format!(
            "relative residual {residual:e} exceeds {:e}",
            opts.residual_tol
        ));
    }
    if !hc.hurwitz {
        problems.push(format!(
            "A - B R^-1 B^T P is not Hurwitz (spectral abscissa {:e})",
            hc.spectral_abscissa
        ));
    }
    // P's eigenvalues are accurate to about residual * ||P||; allow that below zero.
    let psd_tol = opts.residual_tol.max(1e3 * n as f64 * f64::EPSILON) * p_max.abs();
    if p_min < -psd_tol {
        problems.push(format!(
            "P is not positive semidefinite (smallest eigenvalue {p_min:e}, largest {p_max:e})"
        ));
    }
    if !problems.is_empty() {
        return Err(NumericError::VerificationFailed {
            what: "Riccati solution",
            detail: problems.join("; "),
        });
    }
    Ok(CareSolution {
        p,
        residual,
        closed_loop,
        closed_loop_eigenvalues: hc.eigenvalues,
        spectral_abscissa: hc.spectral_abscissa,
        p_min_eigenvalue: p_min,
        sign_iterations,
        newton_steps,
    })
}

fn precheck(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, tol: f64) -> NumResult<()> {
    let st = structure::stabilisability_pbh_with_tol(a, b, tol)?;
    if let Some(bad) = st.failing().next() {
        return Err(NumericError::NotStabilisable {
            eigenvalue: bad.eigenvalue,
            sigma_min: bad.sigma_min,
            tol: st.tol * bad.sigma_max,
        });
    }
    // Modes on the imaginary axis that Q does not see: rank [A - lambda I; Q] < n.
    let axis_tol = 1e-10;
    let ob = structure::observability_pbh_with_tol(a, q, tol)?;
    for mode in ob.failing() {
        let l = mode.eigenvalue;
        if l.re.abs() <= axis_tol * (1.0 + l.norm()) {
            return Err(NumericError::ImaginaryAxisEigenvalue {
                eigenvalue: l,
                distance: l.re.abs(),
                tol: axis_tol * (1.0 + l.norm()),
                reason: "a mode of A on the imaginary axis is unobservable through Q",
            });
        }
    }
    Ok(())
}

/// `J Z` must be symmetric for a Hamiltonian `Z`; project onto that set. With
/// `J = [0 I; -I 0]`, `J Z = [Z21 Z22; -Z11 -Z12]` and `Z = -J (J Z)`.
fn impose_hamiltonian(z: &DMatrix<f64>, n: usize) -> DMatrix<f64> {
    let mut jz = DMatrix::zeros(2 * n, 2 * n);
    jz.view_mut((0, 0), (n, 2 * n))
        .copy_from(&z.view((n, 0), (n, 2 * n)));
    jz.view_mut((n, 0), (n, 2 * n))
        .copy_from(&(-z.view((0, 0), (n, 2 * n))));
    let s = validate::symmetrise(&jz);
    // -J S = [-S21 -S22; S11 S12]
    let mut out = DMatrix::zeros(2 * n, 2 * n);
    out.view_mut((0, 0), (n, 2 * n))
        .copy_from(&(-s.view((n, 0), (n, 2 * n))));
    out.view_mut((n, 0), (n, 2 * n))
        .copy_from(&s.view((0, 0), (n, 2 * n)));
    out
}

fn one_norm(m: &DMatrix<f64>) -> f64 {
    m.column_iter()
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

fn sign_iteration(h: &DMatrix<f64>, n: usize, max_iter: usize) -> NumResult<(DMatrix<f64>, usize)> {
    let dim = 2 * n;
    let mut z = h.clone();
    let mut scale = true;
    let mut prev_change = f64::INFINITY;
    // Quadratic convergence takes the change from ~1e-8 to rounding in one step, so stopping at
    // 1e2 * dim * eps, or when the change stops decreasing once small, loses nothing.
    let stop = 1e2 * dim as f64 * f64::EPSILON;
    for k in 1..=max_iter {
        let lu = z.clone().lu();
        let u = lu.u();
        let mut logdet = 0.0;
        let mut u_min = f64::INFINITY;
        let mut u_max = 0.0f64;
        for i in 0..dim {
            let d = u[(i, i)].abs();
            u_min = u_min.min(d);
            u_max = u_max.max(d);
            logdet += d.ln();
        }
        let inv = if u_min > dim as f64 * f64::EPSILON * u_max {
            lu.try_inverse()
        } else {
            None
        };
        let Some(inv) = inv else {
            return Err(diagnose_axis(
                h,
                "the sign iteration met a singular iterate",
            ));
        };
        let c = if scale {
            (logdet / dim as f64).exp()
        } else {
            1.0
        };
        let next = if c.is_finite() && c > 0.0 {
            (&z / c + inv * c) * 0.5
        } else {
            (&z + inv) * 0.5
        };
        let next = impose_hamiltonian(&next, n);
        if next.iter().any(|v| !v.is_finite()) {
            return Err(diagnose_axis(h, "the sign iteration overflowed"));
        }
        let change = one_norm(&(&next - &z)) / one_norm(&next).max(f64::MIN_POSITIVE);
        z = next;
        if change < 1e-2 {
            scale = false;
        }
        if change <= stop || (change < 1e-8 && change >= prev_change) {
            return Ok((z, k));
        }
        prev_change = change;
    }
    let err = diagnose_axis(h, "the sign iteration did not converge");
    if let NumericError::ImaginaryAxisEigenvalue { .. } = err {
        return Err(err);
    }
    Err(NumericError::NoConvergence {
        what: "Hamiltonian matrix-sign iteration",
        iterations: max_iter,
        change: prev_change,
    })
}

/// Explain a sign-iteration failure by the Hamiltonian eigenvalue closest to the imaginary axis.
fn diagnose_axis(h: &DMatrix<f64>, reason: &'static str) -> NumericError {
    // A pair of Hamiltonian eigenvalues meeting on the axis forms a Jordan block whose computed
    // eigenvalues move by ~sqrt(eps) ||H||; that is the scale below which "on the axis" is
    // indistinguishable from "near it".
    let tol = f64::EPSILON.sqrt() * h.norm();
    match eig::eigenvalues(h) {
        Ok(ev) => {
            let closest = ev
                .iter()
                .copied()
                .min_by(|x, y| x.re.abs().total_cmp(&y.re.abs()));
            match closest {
                Some(l) if l.re.abs() <= tol => NumericError::ImaginaryAxisEigenvalue {
                    eigenvalue: l,
                    distance: l.re.abs(),
                    tol,
                    reason,
                },
                Some(l) => NumericError::Singular {
                    what: "Hamiltonian sign iteration",
                    detail: format!(
                        "{reason}; closest Hamiltonian eigenvalue to the imaginary axis {l} \
                         (|Re| = {:e})",
                        l.re.abs()
                    ),
                },
                None => NumericError::Empty {
                    what: "Hamiltonian",
                    rows: 0,
                    cols: 0,
                },
            }
        }
        Err(e) => e,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::numeric::test_util::Rng;
    use crate::numeric::InputFault;

    fn s(v: f64) -> DMatrix<f64> {
        DMatrix::from_element(1, 1, v)
    }

    /// p = (a r + sqrt(a^2 r^2 + b^2 q r)) / b^2, evaluated without cancellation: for a < 0 the
    /// numerator is rewritten as q r b^2 / (sqrt(..) - a r) (with r = 1e8 the naive form loses
    /// eight digits).
    fn scalar_p(a: f64, b: f64, q: f64, r: f64) -> f64 {
        let root = (a * a * r * r + b * b * q * r).sqrt();
        if a >= 0.0 {
            (a * r + root) / (b * b)
        } else {
            q * r / (root - a * r)
        }
    }

    #[test]
    fn scalar_closed_forms() {
        // (a, b, q, r): stable, unstable, q = 0 with unstable a (p = 2 a r / b^2), tiny and
        // huge r as in the thesis (1e-6, 1e8).
        for &(a, b, q, r) in &[
            (-1.0, 1.0, 1.0, 1.0),
            (2.0, 1.0, 1.0, 1.0),
            (3.0, 0.5, 0.0, 2.0),
            (-0.0058, 16.7465, 10.0, 10.0),
            (0.7, 2.0, 5.0, 1e-6),
            (-0.3, 1.0, 1.0, 1e8),
        ] {
            let sol = care(&s(a), &s(b), &s(q), &s(r)).unwrap();
            let want = scalar_p(a, b, q, r);
            // Closed form vs. iteration: both are accurate to a few eps relative to p.
            assert!(
                (sol.p[(0, 0)] - want).abs() <= 1e-12 * want.abs().max(1e-300),
                "a={a} b={b} q={q} r={r}: {} vs {want}",
                sol.p[(0, 0)]
            );
            assert!(sol.spectral_abscissa < 0.0);
            assert!(sol.residual < 1e-12);
        }
        // Stable a, q = 0: P = 0 is the stabilising solution (PSD, not PD).
        let sol = care(&s(-2.0), &s(1.0), &s(0.0), &s(1.0)).unwrap();
        assert!(sol.p[(0, 0)].abs() < 1e-14);
        assert!((sol.closed_loop[(0, 0)] + 2.0).abs() < 1e-14);
    }

    /// Random stabilisable systems: controllable generic part plus, sometimes, a stable
    /// uncontrollable part, hidden by a random orthogonal similarity.
    ///
    /// Tolerance. For a well-posed problem the refined solution's residual is 1e-16..1e-13 and
    /// 1e-10 is asserted: three or more orders of headroom, far below what a wrong root or a non-converged iteration
    /// gives (>= 1e-6). A few random draws have an unstable mode that is almost uncontrollable
    /// (PBH ratio sigma_min/sigma_max of [A - lambda I, B] below 1e-2, decided before solving).
    /// Those are intrinsically ill-conditioned: one draw here (n = 10, m = 1, ratio 4e-4) has
    /// ||P|| = 4e8, ||A - G P|| = 2e5 and a Newton-Kleinman Lyapunov operator of condition 4e13,
    /// and no refinement gets its residual below ~6e-9. Those draws are held to the solver's own
    /// acceptance threshold (1e-8), which it enforces: an `Err` fails the test.
    #[test]
    fn random_stabilisable_systems() {
        let mut rng = Rng::new(1);
        let (mut worst, mut worst_ill, mut ill) = (0.0f64, 0.0f64, 0);
        for trial in 0..200 {
            let n = rng.int(1, 10);
            let m = rng.int(1, 4);
            let nu = if n > 1 && trial % 3 == 0 {
                rng.int(1, n - 1)
            } else {
                0
            };
            let nc = n - nu;
            let mut a = rng.matrix(n, n) * 2.0;
            let mut b = rng.matrix(n, m);
            for i in nc..n {
                for j in 0..n {
                    a[(i, j)] = 0.0;
                }
                for j in 0..m {
                    b[(i, j)] = 0.0;
                }
            }
            if nu > 0 {
                let au = rng.hurwitz(nu, 0.2);
                a.view_mut((nc, nc), (nu, nu)).copy_from(&au);
            }
            let t = rng.orthogonal(n);
            let a = t.transpose() * &a * &t;
            let b = t.transpose() * &b;
            // Q = C^T C with C of p rows: observable generically when p >= 1.
            let p_rows = rng.int(1, n);
            let c = rng.matrix(p_rows, n);
            let q = c.transpose() * &c;
            let l = rng.matrix(m, m);
            let r = &l * l.transpose() + DMatrix::identity(m, m) * 0.1;
            let sol = care(&a, &b, &q, &r).unwrap_or_else(|e| panic!("trial {trial}: {e}"));
            let pbh = structure::stabilisability_pbh(&a, &b).unwrap();
            let ratio = pbh.weakest().map_or(1.0, |w| w.sigma_min / w.sigma_max);
            if ratio >= 1e-2 {
                worst = worst.max(sol.residual);
                assert!(
                    sol.residual <= 1e-10,
                    "trial {trial}: residual {}",
                    sol.residual
                );
            } else {
                ill += 1;
                worst_ill = worst_ill.max(sol.residual);
                assert!(sol.residual <= CareOptions::default().residual_tol);
            }
            assert!(sol.spectral_abscissa < 0.0);
            // Observable (Q, A) gives P > 0; compare with the scale of P.
            let pmax = eig::symmetric_max_eigenvalue(&sol.p).unwrap();
            assert!(
                sol.p_min_eigenvalue > 1e-12 * pmax,
                "trial {trial}: P min eigenvalue {} (max {pmax})",
                sol.p_min_eigenvalue
            );
            assert!((&sol.p - sol.p.transpose()).norm() == 0.0);
        }
        eprintln!(
            "worst random CARE relative residual: {worst:e} (well-posed), {worst_ill:e} over {ill} \
             nearly uncontrollable draws"
        );
        // The split must not swallow the test: at most 10 % of the draws may be ill posed.
        assert!(ill <= 20, "{ill} ill-posed draws");
    }

    #[test]
    fn psd_q_with_unobserved_stable_modes() {
        // Q = diag(0, 0, 1) as in the thesis: only the integrator state is weighted.
        let mut rng = Rng::new(2);
        let mut worst = 0.0f64;
        for _ in 0..50 {
            let n = rng.int(2, 8);
            let m = rng.int(1, 3);
            let a = rng.matrix(n, n) * 2.0;
            let b = rng.matrix(n, m);
            let mut q = DMatrix::zeros(n, n);
            q[(n - 1, n - 1)] = 1.0;
            let sol = care(&a, &b, &q, &DMatrix::identity(m, m)).unwrap();
            worst = worst.max(sol.residual);
            assert!(sol.residual <= 1e-10);
            assert!(sol.spectral_abscissa < 0.0);
            let pmax = eig::symmetric_max_eigenvalue(&sol.p).unwrap();
            assert!(sol.p_min_eigenvalue >= -1e-12 * pmax);
        }
        eprintln!("worst PSD-Q CARE relative residual: {worst:e}");
    }

    #[test]
    fn badly_scaled_states() {
        // Random systems under a diagonal change of units spanning 1e-3..1e3, as between the
        // GHV's radians and feet: the residual is scale-aware, so it must stay small.
        let mut rng = Rng::new(9);
        let mut worst = 0.0f64;
        for _ in 0..50 {
            let n = rng.int(2, 8);
            let m = rng.int(1, 3);
            let a0 = rng.matrix(n, n);
            let b0 = rng.matrix(n, m);
            let d = DMatrix::from_fn(n, n, |i, j| {
                if i == j {
                    10f64.powf(3.0 * rng_like(i))
                } else {
                    0.0
                }
            });
            let di = d.clone().try_inverse().unwrap();
            let a = &d * a0 * &di;
            let b = &d * b0;
            let q = &di * &di;
            let sol = care(&a, &b, &q, &DMatrix::identity(m, m)).unwrap();
            worst = worst.max(sol.residual);
            assert!(sol.residual <= 1e-10, "residual {}", sol.residual);
            assert!(sol.spectral_abscissa < 0.0);
        }
        eprintln!("worst badly scaled CARE relative residual: {worst:e}");

        fn rng_like(i: usize) -> f64 {
            // Deterministic spread in [-1, 1].
            ((i as f64 * 0.618_033_988_75).fract() * 2.0) - 1.0
        }
    }

    #[test]
    fn not_stabilisable_is_an_error() {
        // Mode +1 has no input.
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        match care(&a, &b, &DMatrix::identity(2, 2), &s(1.0)) {
            Err(NumericError::NotStabilisable {
                eigenvalue,
                sigma_min,
                ..
            }) => {
                assert!((eigenvalue.re - 1.0).abs() < 1e-14);
                assert!(sigma_min < 1e-14);
            }
            other => panic!("expected NotStabilisable, got {other:?}"),
        }
        // Rotated, so the uncontrollable mode is not visible in the sparsity pattern.
        let t = Rng::new(5).orthogonal(2);
        let r = care(
            &(t.transpose() * &a * &t),
            &(t.transpose() * &b),
            &DMatrix::identity(2, 2),
            &s(1.0),
        );
        assert!(
            matches!(r, Err(NumericError::NotStabilisable { .. })),
            "{r:?}"
        );
    }

    #[test]
    fn imaginary_axis_hamiltonian_is_an_error() {
        // Undamped oscillator that Q does not see: H has eigenvalues +-i.
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let r = care(&a, &b, &DMatrix::zeros(2, 2), &s(1.0));
        assert!(
            matches!(r, Err(NumericError::ImaginaryAxisEigenvalue { .. })),
            "{r:?}"
        );
        // Integrator with q = 0.
        let r = care(&s(0.0), &s(1.0), &s(0.0), &s(1.0));
        assert!(
            matches!(r, Err(NumericError::ImaginaryAxisEigenvalue { .. })),
            "{r:?}"
        );
    }

    #[test]
    fn bad_inputs_are_errors() {
        let a = DMatrix::<f64>::identity(2, 2);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let q = DMatrix::<f64>::identity(2, 2);
        assert!(matches!(
            care(&DMatrix::zeros(2, 3), &b, &q, &s(1.0)),
            Err(NumericError::NotSquare { .. })
        ));
        assert!(matches!(
            care(&a, &DMatrix::zeros(3, 1), &q, &s(1.0)),
            Err(NumericError::Input(InputFault::DimensionMismatch { .. }))
        ));
        let mut qn = q.clone();
        qn[(1, 1)] = f64::NAN;
        assert!(matches!(
            care(&a, &b, &qn, &s(1.0)),
            Err(NumericError::Input(InputFault::NonFinite { .. }))
        ));
        assert!(matches!(
            care(&a, &b, &q, &s(-1.0)),
            Err(NumericError::NotPositiveDefinite { .. })
        ));
        assert!(matches!(
            care(&a, &b, &(-&q), &s(1.0)),
            Err(NumericError::NotPositiveSemidefinite { .. })
        ));
        let qa = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 0.0, 1.0]);
        assert!(matches!(
            care(&a, &b, &qa, &s(1.0)),
            Err(NumericError::Input(InputFault::NotSymmetric { .. }))
        ));
        assert!(matches!(
            care(
                &DMatrix::zeros(0, 0),
                &DMatrix::zeros(0, 1),
                &DMatrix::zeros(0, 0),
                &s(1.0)
            ),
            Err(NumericError::Empty { .. })
        ));
    }

    #[test]
    fn residual_helper_rejects_a_wrong_root() {
        // The anti-stabilising root of the scalar CARE satisfies the equation too but is not the
        // solution: the residual is zero, and only the Hurwitz check distinguishes them.
        let (a, b, q, r) = (1.0f64, 1.0, 1.0, 1.0);
        let p_bad = (a * r - (a * a * r * r + b * b * q * r).sqrt()) / (b * b);
        assert!(care_residual(&s(a), &s(b), &s(q), &s(r), &s(p_bad)).unwrap() < 1e-15);
        let sol = care(&s(a), &s(b), &s(q), &s(r)).unwrap();
        assert!(sol.p[(0, 0)] > 0.0);
        assert!((sol.p[(0, 0)] - p_bad).abs() > 1.0);
    }
}
