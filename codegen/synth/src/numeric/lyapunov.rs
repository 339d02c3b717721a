//! Lyapunov and Sylvester equations.
//!
//! Method: the Kronecker form `(I_m (x) A + B^T (x) I_n) vec X = vec C` solved by faer's LU with
//! partial pivoting plus one step of iterative refinement. For the sizes in this project (inner loops of
//! order <= 12, so at most 144 unknowns; full closed loops of a few dozen states for a one-off
//! certificate) this is a few milliseconds, it has no 2x2-block bookkeeping to get wrong, and LU's
//! backward error gives relative residuals near 1e-15 (checked below). Bartels-Stewart on a real
//! Schur form would be O(n^3) instead of O(n^6) and is the method to switch to if sizes ever grow
//! past [`MAX_UNKNOWNS`], which is enforced so that a mistaken call on a large model fails loudly
//! instead of stalling. It is not used yet because faer 0.24, where the crate's dense
//! decompositions come from, keeps its real Schur form crate-private (only the Hessenberg
//! reduction is public), and a Bartels-Stewart on a Hessenberg form alone does not decouple; the
//! LU is faer's, which makes the largest admitted system (1600 unknowns) a fraction of a second.
//!
//! Conventions:
//! - [`lyapunov`] solves `A^T P + P A + Q = 0` (the form of (B.5), of the thesis's `P_x`, and of
//!   Newton-Kleinman steps for the Riccati equation; `P` is the observability-type solution).
//! - [`lyapunov_dual`] solves `A X + X A^T + Q = 0` (controllability-Gramian form).
//! - [`sylvester`] solves `A X + X B = C`.

use faer::linalg::solvers::Solve;
use nalgebra::DMatrix;

use super::eig;
use super::error::{NumResult, NumericError};
use super::validate;

/// Largest `n * m` the dense Kronecker solve accepts (an LU of 1600 x 1600 takes about a second).
pub const MAX_UNKNOWNS: usize = 1600;

/// Solution of `A X + X B = C`.
#[derive(Debug, Clone, PartialEq)]
pub struct SylvesterSolution {
    pub x: DMatrix<f64>,
    /// `||A X + X B - C||_F / (||A X||_F + ||X B||_F + ||C||_F)` (0 when everything is 0).
    pub residual: f64,
}

/// Solution of a Lyapunov equation (symmetric by construction).
#[derive(Debug, Clone, PartialEq)]
pub struct LyapunovSolution {
    pub p: DMatrix<f64>,
    /// `||A^T P + P A + Q||_F / (||A^T P||_F + ||P A||_F + ||Q||_F)` for [`lyapunov`], and the
    /// analogous quantity for [`lyapunov_dual`].
    pub residual: f64,
}

fn rel(num: f64, den: f64) -> f64 {
    if den == 0.0 {
        if num == 0.0 {
            0.0
        } else {
            f64::INFINITY
        }
    } else {
        num / den
    }
}

/// Relative residual of `A X + X B = C`.
pub fn sylvester_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    x: &DMatrix<f64>,
) -> f64 {
    let ax = a * x;
    let xb = x * b;
    rel((&ax + &xb - c).norm(), ax.norm() + xb.norm() + c.norm())
}

/// Relative residual of `A^T P + P A + Q = 0`.
pub fn lyapunov_residual(a: &DMatrix<f64>, q: &DMatrix<f64>, p: &DMatrix<f64>) -> f64 {
    let atp = a.transpose() * p;
    let pa = p * a;
    rel((&atp + &pa + q).norm(), atp.norm() + pa.norm() + q.norm())
}

/// Solve `A X + X B = C` (`A` n x n, `B` m x m, `C` n x m).
pub fn sylvester(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
) -> NumResult<SylvesterSolution> {
    let n = validate::square("A (Sylvester)", a)?;
    let m = validate::square("B (Sylvester)", b)?;
    validate::shape("C (Sylvester)", c, n, m)?;
    let x = kronecker_solve("Sylvester equation A X + X B = C", a, b, c)?;
    let residual = sylvester_residual(a, b, c, &x);
    Ok(SylvesterSolution { x, residual })
}

/// Solve `A^T P + P A + Q = 0` for symmetric `Q`. Unique iff no two eigenvalues of `A` sum to
/// zero (in particular when `A` is Hurwitz, and then `Q >= 0` gives `P >= 0`).
pub fn lyapunov(a: &DMatrix<f64>, q: &DMatrix<f64>) -> NumResult<LyapunovSolution> {
    let n = validate::square("A (Lyapunov)", a)?;
    validate::shape("Q (Lyapunov)", q, n, n)?;
    validate::symmetric("Q (Lyapunov)", q, 1e-8)?;
    let q = validate::symmetrise(q);
    let x = kronecker_solve(
        "Lyapunov equation A^T P + P A + Q = 0",
        &a.transpose(),
        a,
        &(-&q),
    )?;
    let p = validate::symmetrise(&x);
    let residual = lyapunov_residual(a, &q, &p);
    Ok(LyapunovSolution { p, residual })
}

/// Solve `A X + X A^T + Q = 0` for symmetric `Q`.
pub fn lyapunov_dual(a: &DMatrix<f64>, q: &DMatrix<f64>) -> NumResult<LyapunovSolution> {
    let at = a.transpose();
    let mut s = lyapunov(&at, q)?;
    s.residual = lyapunov_residual(&at, &validate::symmetrise(q), &s.p);
    Ok(s)
}

fn kronecker_solve(
    what: &'static str,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
) -> NumResult<DMatrix<f64>> {
    let (n, m) = (a.nrows(), b.nrows());
    let size = n * m;
    if size == 0 {
        return Ok(DMatrix::zeros(n, m));
    }
    if size > MAX_UNKNOWNS {
        return Err(NumericError::TooLarge {
            what,
            size,
            max: MAX_UNKNOWNS,
        });
    }
    // The operator's eigenvalues are lambda_i(A) + mu_j(B). A pair summing to zero (to rounding
    // relative to the data) makes the equation singular; say which pair rather than returning the
    // garbage an LU with a tiny pivot would produce.
    let la = eig::eigenvalues(a)?;
    let lb = eig::eigenvalues(b)?;
    let scale = a.norm() + b.norm();
    let tol = 100.0 * (n + m) as f64 * f64::EPSILON * scale;
    let mut worst = (f64::INFINITY, 0, 0);
    for (i, l) in la.iter().enumerate() {
        for (j, mu) in lb.iter().enumerate() {
            let s = (l + mu).norm();
            if s < worst.0 {
                worst = (s, i, j);
            }
        }
    }
    {
        let (sep, i, j) = worst;
        if sep <= tol {
            return Err(NumericError::SingularOperator {
                what,
                lambda: la[i],
                mu: lb[j],
                separation: sep,
                tol,
            });
        }
    }

    let mut k = faer::Mat::<f64>::zeros(size, size);
    for j in 0..m {
        for i in 0..n {
            let row = i + j * n;
            for l in 0..n {
                k[(row, l + j * n)] += a[(i, l)];
            }
            for l in 0..m {
                k[(row, i + l * n)] += b[(l, j)];
            }
        }
    }
    let rhs = faer::Mat::<f64>::from_fn(size, 1, |i, _| c.as_slice()[i]);
    let lu = k.partial_piv_lu();
    let singular = || NumericError::Singular {
        what,
        detail: format!("zero pivot in the {size}x{size} Kronecker system"),
    };
    let mut x = lu.solve(&rhs);
    // One step of iterative refinement in working precision: it does not change the
    // backward-stability argument but removes most of the growth-factor noise.
    let r = &rhs - &k * &x;
    let dx = lu.solve(&r);
    if dx.col(0).iter().all(|v| v.is_finite()) {
        x += dx;
    }
    if x.col(0).iter().any(|v| !v.is_finite()) {
        return Err(singular());
    }
    Ok(DMatrix::from_fn(n, m, |i, j| x[(i + j * n, 0)]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::numeric::test_util::Rng;
    use crate::numeric::InputFault;

    #[test]
    fn scalar_lyapunov_closed_form() {
        // 2 a p + q = 0  ->  p = -q / (2 a).
        let a = DMatrix::from_element(1, 1, -0.5);
        let q = DMatrix::from_element(1, 1, 3.0);
        let s = lyapunov(&a, &q).unwrap();
        assert!((s.p[(0, 0)] - 3.0).abs() < 1e-15);
        assert!(s.residual < 1e-15);
    }

    #[test]
    fn random_hurwitz_lyapunov_residuals() {
        // A relative residual of 1e-10 leaves five orders of magnitude over LU's backward error
        // (~1e-15 here) and would still catch any indexing error in the Kronecker assembly (which
        // gives O(1) residuals).
        let mut rng = Rng::new(3);
        let mut worst = 0.0f64;
        for _ in 0..60 {
            let n = rng.int(1, 12);
            let margin = 0.1 + rng.uniform().abs();
            let a = rng.hurwitz(n, margin);
            let l = rng.matrix(n, n);
            let q = &l * l.transpose();
            let s = lyapunov(&a, &q).unwrap();
            worst = worst.max(s.residual);
            assert!(s.residual <= 1e-10, "residual {}", s.residual);
            // A Hurwitz and Q >= 0 give P >= 0; with Q generically definite, P > 0.
            let min = eig::symmetric_min_eigenvalue(&s.p).unwrap();
            assert!(min > 0.0, "P not positive definite: {min}");
            let d = lyapunov_dual(&a, &q).unwrap();
            assert!(d.residual <= 1e-10);
            let ax = &a * &d.p + &d.p * a.transpose() + &q;
            assert!(ax.norm() <= 1e-10 * (2.0 * a.norm() * d.p.norm() + q.norm()));
        }
        eprintln!("worst random Lyapunov relative residual: {worst:e}");
    }

    #[test]
    fn random_sylvester_residuals() {
        let mut rng = Rng::new(4);
        let mut worst = 0.0f64;
        for _ in 0..60 {
            let (n, m) = (rng.int(1, 10), rng.int(1, 10));
            let a = rng.hurwitz(n, 0.5);
            let b = rng.hurwitz(m, 0.5);
            let c = rng.matrix(n, m);
            let s = sylvester(&a, &b, &c).unwrap();
            worst = worst.max(s.residual);
            assert!(s.residual <= 1e-10, "residual {}", s.residual);
        }
        eprintln!("worst random Sylvester relative residual: {worst:e}");
    }

    #[test]
    fn sylvester_known_solution() {
        let mut rng = Rng::new(5);
        let a = rng.matrix(4, 4) + DMatrix::identity(4, 4) * 3.0;
        let b = rng.matrix(3, 3) + DMatrix::identity(3, 3) * 3.0;
        let x0 = rng.matrix(4, 3);
        let c = &a * &x0 + &x0 * &b;
        let s = sylvester(&a, &b, &c).unwrap();
        assert!((&s.x - &x0).norm() < 1e-12 * x0.norm());
    }

    #[test]
    fn singular_operator_is_reported() {
        // A = diag(1, -1): lambda = 1 and mu = -1 sum to zero.
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
        let q = DMatrix::identity(2, 2);
        assert!(matches!(
            lyapunov(&a, &q),
            Err(NumericError::SingularOperator { .. })
        ));
        // Integrator: A = 0 has lambda + lambda = 0.
        let z = DMatrix::zeros(1, 1);
        assert!(matches!(
            lyapunov(&z, &DMatrix::identity(1, 1)),
            Err(NumericError::SingularOperator { .. })
        ));
    }

    #[test]
    fn bad_inputs_are_errors() {
        let a = DMatrix::<f64>::identity(2, 2) * -1.0;
        assert!(matches!(
            lyapunov(&DMatrix::zeros(2, 3), &a),
            Err(NumericError::NotSquare { .. })
        ));
        assert!(matches!(
            lyapunov(&a, &DMatrix::identity(3, 3)),
            Err(NumericError::Input(InputFault::DimensionMismatch { .. }))
        ));
        let mut q = DMatrix::identity(2, 2);
        q[(0, 0)] = f64::NAN;
        assert!(matches!(
            lyapunov(&a, &q),
            Err(NumericError::Input(InputFault::NonFinite { .. }))
        ));
        let asym = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 0.0, 1.0]);
        assert!(matches!(
            lyapunov(&a, &asym),
            Err(NumericError::Input(InputFault::NotSymmetric { .. }))
        ));
        assert!(matches!(
            sylvester(&a, &a, &DMatrix::zeros(3, 2)),
            Err(NumericError::Input(InputFault::DimensionMismatch { .. }))
        ));
        let big = DMatrix::<f64>::identity(41, 41) * -1.0;
        assert!(matches!(
            lyapunov(&big, &DMatrix::identity(41, 41)),
            Err(NumericError::TooLarge { .. })
        ));
    }
}
