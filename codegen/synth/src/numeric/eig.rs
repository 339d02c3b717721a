//! Eigenvalues of general and symmetric real matrices.
//!
//! Both stay on nalgebra, each for a reason of its own (issue 15 asked for faer wherever it has
//! the decomposition; these are the exceptions).
//!
//! Symmetric matrices: nalgebra's `SymmetricEigen`. faer's self-adjoint solver was tried and is
//! as accurate, but the shipped GHV designs are sensitive to the *rounding* of these eigenvalues
//! (the extreme eigenvalues decide the Q_x back-off scaling and enter the certificates): with
//! faer's, the GHV flights leave their golden traces by 1-8 times their tolerance (e.g. the
//! lateral doublet's V by 1.4e-8 against 1.1e-8), with everything else unchanged. The goldens
//! were not re-blessed; the solver stays until that sensitivity is understood.
//!
//! General matrices go through nalgebra's real Schur form after a Parlett-Reinsch balancing: the
//! plants here mix entries from 1e-4 to 1e3 (GHV lateral), and balancing by powers of two is an
//! exact similarity that makes the Schur iteration's backward error small relative to the
//! *balanced* norm, which is what keeps small eigenvalues (slow modes, zeros near the origin)
//! accurate. This one stays on nalgebra: faer 0.24 keeps its real Schur form crate-private, and
//! its public `eigenvalues` drops the QR iteration's convergence flag (`multishift_qr`'s `info`
//! is ignored in `evd_imp`), so a non-converged iteration would come back as numbers instead of
//! the [`NumericError::DecompositionFailed`] that callers rely on. nalgebra's `Schur::try_new`
//! with an explicit iteration budget keeps that contract.

use hac_runtime::balance::{balance, BalanceError, MAX_SUM_OF_SQUARES};
use nalgebra::{Complex, DMatrix, DVector, Schur, SymmetricEigen};

use super::error::{InputFault, NumResult, NumericError};
use super::validate;

/// Iteration budget handed to nalgebra's QR iterations: generous (LAPACK uses about 30 sweeps per
/// eigenvalue) but finite, so that a pathological input returns an error rather than spinning.
fn iteration_budget(n: usize) -> usize {
    1000 + 100 * n
}

/// The power of two `k` such that `a / 2^k` has a sum of squares within what the balancing
/// accepts (a sixteenth of it, for the QR iteration's own norms); 0 when `a` is already within.
fn scaling_exponent(a: &DMatrix<f64>) -> i32 {
    let largest = a.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let n = a.nrows() as f64;
    // The sum of squares is at most n^2 * largest^2; compare in logarithms, which cannot
    // overflow.
    let headroom = (MAX_SUM_OF_SQUARES / 16.0).log2() / 2.0;
    let need = largest.log2() + n.log2();
    if need <= headroom {
        0
    } else {
        (need - headroom).ceil() as i32
    }
}

/// Eigenvalues of a square real matrix, complex pairs included, sorted by real part and then by
/// imaginary part so that reports and golden files are deterministic.
pub fn eigenvalues(a: &DMatrix<f64>) -> NumResult<Vec<Complex<f64>>> {
    let n = validate::square("matrix for eigenvalues", a)?;
    if n == 0 {
        return Ok(Vec::new());
    }
    // Entries whose squares overflow (above about 1.3e154) would overflow every norm the
    // balancing and the QR iteration form: scale by a power of two, which is exact, so the
    // eigenvalues of the scaled matrix times the same power are those of `a`. Matrices within
    // range are left untouched (bit-identical results).
    let exponent = scaling_exponent(a);
    let mut balanced = if exponent == 0 {
        a.clone()
    } else {
        a.map(|v| v * 2f64.powi(-exponent))
    };
    if balanced.iter().any(|&v| v != 0.0) {
        balance(&mut balanced).map_err(|e| match e {
            BalanceError::NoConvergence { sweeps, reduction } => NumericError::NoConvergence {
                what: "Parlett-Reinsch balancing",
                iterations: sweeps,
                change: reduction,
            },
            BalanceError::NonFinite { row, col, value } => InputFault::NonFinite {
                what: "matrix for eigenvalues",
                row,
                col,
                value,
            }
            .into(),
            BalanceError::TooLarge { n, .. } => NumericError::DecompositionFailed {
                what: "balancing (entries too large)",
                rows: n,
                cols: n,
            },
        })?;
    }
    let schur = Schur::try_new(balanced, f64::EPSILON, iteration_budget(n)).ok_or(
        NumericError::DecompositionFailed {
            what: "real Schur",
            rows: n,
            cols: n,
        },
    )?;
    let mut ev: Vec<Complex<f64>> = schur.complex_eigenvalues().iter().copied().collect();
    if exponent != 0 {
        let back = 2f64.powi(exponent);
        for z in &mut ev {
            *z *= back;
        }
    }
    if ev.iter().any(|z| !z.re.is_finite() || !z.im.is_finite()) {
        return Err(NumericError::DecompositionFailed {
            what: "real Schur (non-finite eigenvalue)",
            rows: n,
            cols: n,
        });
    }
    ev.sort_by(|x, y| x.re.total_cmp(&y.re).then(x.im.total_cmp(&y.im)));
    Ok(ev)
}

/// Outcome of a Hurwitz test.
#[derive(Debug, Clone, PartialEq)]
pub struct HurwitzCheck {
    /// Every eigenvalue has a strictly negative real part.
    pub hurwitz: bool,
    /// Largest real part (`-inf` for a 0x0 matrix).
    pub spectral_abscissa: f64,
    /// The eigenvalues, sorted as by [`eigenvalues`].
    pub eigenvalues: Vec<Complex<f64>>,
}

/// Largest real part of the eigenvalues.
pub fn spectral_abscissa(a: &DMatrix<f64>) -> NumResult<f64> {
    Ok(is_hurwitz(a)?.spectral_abscissa)
}

/// Hurwitz test with the spectral abscissa that decided it. Strict: an eigenvalue computed at
/// exactly zero or above fails. Callers that need a stability margin compare the abscissa
/// themselves.
pub fn is_hurwitz(a: &DMatrix<f64>) -> NumResult<HurwitzCheck> {
    let eigenvalues = eigenvalues(a)?;
    let spectral_abscissa = eigenvalues
        .iter()
        .map(|z| z.re)
        .fold(f64::NEG_INFINITY, f64::max);
    Ok(HurwitzCheck {
        hurwitz: spectral_abscissa < 0.0,
        spectral_abscissa,
        eigenvalues,
    })
}

/// Eigenvalues of a symmetric matrix in ascending order. Only the symmetric part `(A + A^T)/2` is
/// used; the input must be symmetric to a relative 1e-8 (rounding from products like `C^T C` is
/// fine, a genuinely nonsymmetric matrix is an error).
pub fn symmetric_eigenvalues(a: &DMatrix<f64>) -> NumResult<DVector<f64>> {
    let n = validate::square("symmetric matrix", a)?;
    validate::symmetric("symmetric matrix", a, 1e-8)?;
    if n == 0 {
        return Ok(DVector::zeros(0));
    }
    let s = validate::symmetrise(a);
    let eig = SymmetricEigen::try_new(s, f64::EPSILON, iteration_budget(n)).ok_or(
        NumericError::DecompositionFailed {
            what: "symmetric eigen",
            rows: n,
            cols: n,
        },
    )?;
    let mut v: Vec<f64> = eig.eigenvalues.iter().copied().collect();
    v.sort_by(f64::total_cmp);
    Ok(DVector::from_vec(v))
}

/// `(lambda_min, lambda_max)` of a symmetric, non-empty matrix.
pub fn symmetric_min_max(a: &DMatrix<f64>) -> NumResult<(f64, f64)> {
    let ev = symmetric_eigenvalues(a)?;
    if ev.is_empty() {
        return Err(NumericError::Empty {
            what: "symmetric matrix",
            rows: 0,
            cols: 0,
        });
    }
    Ok((ev[0], ev[ev.len() - 1]))
}

/// Smallest eigenvalue of a symmetric, non-empty matrix.
pub fn symmetric_min_eigenvalue(a: &DMatrix<f64>) -> NumResult<f64> {
    Ok(symmetric_min_max(a)?.0)
}

/// Largest eigenvalue of a symmetric, non-empty matrix.
pub fn symmetric_max_eigenvalue(a: &DMatrix<f64>) -> NumResult<f64> {
    Ok(symmetric_min_max(a)?.1)
}

/// `(M + M^T) / 2`: the symmetric part, which the symmetric eigen-solvers expect.
pub fn symmetric_part(m: &DMatrix<f64>) -> DMatrix<f64> {
    (m + m.transpose()) * 0.5
}

/// Spectral norm (largest singular value); 0 for an empty matrix, NaN if the SVD fails.
pub fn spectral_norm(m: &DMatrix<f64>) -> f64 {
    if m.is_empty() {
        return 0.0;
    }
    super::subspace::singular_values(m)
        .map(|s| s.iter().copied().fold(0.0, f64::max))
        .unwrap_or(f64::NAN)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_generator_has_imaginary_pair() {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, -3.0, 3.0, 0.0]);
        let ev = eigenvalues(&a).unwrap();
        assert_eq!(ev.len(), 2);
        // Exact data, simple eigenvalues: backward-stable Schur gives errors ~ eps * ||A||.
        assert!(ev[0].re.abs() < 1e-14 && (ev[0].im + 3.0).abs() < 1e-14);
        assert!(ev[1].re.abs() < 1e-14 && (ev[1].im - 3.0).abs() < 1e-14);
        let h = is_hurwitz(&a).unwrap();
        assert!(!h.hurwitz);
    }

    #[test]
    fn triangular_matrix_eigenvalues_are_its_diagonal() {
        let a = DMatrix::from_row_slice(
            4,
            4,
            &[
                -1.0, 5.0, 7.0, 1e3, 0.0, -2.0, 3.0, 4.0, 0.0, 0.0, -3.0, 1e-3, 0.0, 0.0, 0.0,
                -4e-4,
            ],
        );
        let ev = eigenvalues(&a).unwrap();
        let want = [-3.0, -2.0, -1.0, -4e-4];
        for (z, w) in ev.iter().zip(want) {
            // Relative to each eigenvalue: balancing keeps the small one accurate too.
            assert!((z.re - w).abs() <= 1e-12 * w.abs(), "{z} vs {w}");
            assert!(z.im.abs() < 1e-12);
        }
        let h = is_hurwitz(&a).unwrap();
        assert!(h.hurwitz);
        assert!((h.spectral_abscissa + 4e-4).abs() < 1e-15);
    }

    #[test]
    fn badly_scaled_ghv_lateral_plant_eigenvalues_match_characteristic_polynomial() {
        // GHV lateral A_p (Appendix A.3): check that each computed eigenvalue is a root of
        // det(lambda I - A), evaluated through the 3x3 determinant in closed form.
        let a = DMatrix::from_row_slice(
            3,
            3,
            &[
                -0.0697, -0.0104, -1.0, -1336.7, -2.026, -0.0075, 2.0689, -0.0015, -0.0531,
            ],
        );
        let ev = eigenvalues(&a).unwrap();
        let tr = a.trace();
        let det = a.determinant();
        let m2 = a[(0, 0)] * a[(1, 1)] - a[(0, 1)] * a[(1, 0)] + a[(0, 0)] * a[(2, 2)]
            - a[(0, 2)] * a[(2, 0)]
            + a[(1, 1)] * a[(2, 2)]
            - a[(1, 2)] * a[(2, 1)];
        for z in &ev {
            let p = z * z * z - z * z * tr + z * m2 - Complex::new(det, 0.0);
            let scale =
                z.norm().powi(3) + z.norm().powi(2) * tr.abs() + z.norm() * m2.abs() + det.abs();
            assert!(p.norm() <= 1e-12 * scale, "residual {} at {z}", p.norm());
        }
    }

    #[test]
    fn random_eigenvalues_are_eigenvalues() {
        // Independent of the Schur code: A - lambda I must be singular (smallest singular value
        // ~ eps ||A|| times the eigenvalue's condition number, 1e-10 leaves room for the latter),
        // and the eigenvalues must sum to the trace.
        let mut rng = crate::numeric::test_util::Rng::new(17);
        for _ in 0..100 {
            let n = rng.int(1, 12);
            let a = rng.matrix(n, n) * 3.0;
            let ev = eigenvalues(&a).unwrap();
            assert_eq!(ev.len(), n);
            let sum: Complex<f64> = ev.iter().sum();
            assert!(
                (sum.re - a.trace()).abs() < 1e-12 * (1.0 + a.norm())
                    && sum.im.abs() < 1e-12 * (1.0 + a.norm())
            );
            for l in &ev {
                let m = DMatrix::from_fn(n, n, |i, j| {
                    Complex::new(a[(i, j)], 0.0) - if i == j { *l } else { Complex::new(0.0, 0.0) }
                });
                let s = crate::numeric::svd::complex_singular_values(&m).unwrap();
                assert!(
                    s[n - 1] <= 1e-10 * a.norm(),
                    "sigma_min {} at {l}",
                    s[n - 1]
                );
            }
            let sym = &a + a.transpose();
            let sev = symmetric_eigenvalues(&sym).unwrap();
            assert!((sev.sum() - sym.trace()).abs() < 1e-12 * (1.0 + sym.norm()));
            for &l in sev.iter() {
                let m = &sym - DMatrix::identity(n, n) * l;
                let s = crate::numeric::subspace::singular_values(&m).unwrap();
                assert!(
                    s[n - 1] <= 1e-12 * sym.norm(),
                    "symmetric sigma_min {}",
                    s[n - 1]
                );
            }
        }
    }

    #[test]
    fn symmetric_extremes() {
        let a = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 2.0]);
        let (lo, hi) = symmetric_min_max(&a).unwrap();
        assert!((lo - 1.0).abs() < 1e-14 && (hi - 3.0).abs() < 1e-14);
    }

    #[test]
    fn bad_inputs_are_errors() {
        let ns = DMatrix::<f64>::zeros(2, 3);
        assert!(matches!(
            eigenvalues(&ns),
            Err(NumericError::NotSquare { .. })
        ));
        let mut nan = DMatrix::<f64>::identity(2, 2);
        nan[(1, 0)] = f64::NAN;
        assert!(matches!(
            eigenvalues(&nan),
            Err(NumericError::Input(InputFault::NonFinite {
                row: 1,
                col: 0,
                ..
            }))
        ));
        let asym = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 0.0, 1.0]);
        assert!(matches!(
            symmetric_eigenvalues(&asym),
            Err(NumericError::Input(InputFault::NotSymmetric { .. }))
        ));
        assert!(eigenvalues(&DMatrix::<f64>::zeros(0, 0))
            .unwrap()
            .is_empty());
    }

    #[test]
    fn entries_whose_squares_overflow_still_give_eigenvalues() {
        // Issue 14, item 1: nalgebra's balancing looped forever on entries above ~1.3e154.
        // Scaling by a power of two is exact, so a triangular matrix keeps its diagonal.
        let a = DMatrix::from_row_slice(2, 2, &[-1e155, 1e300, 0.0, -3e200]);
        let ev = eigenvalues(&a).unwrap();
        assert_eq!(ev[0].re, -3e200);
        assert_eq!(ev[1].re, -1e155);
        assert!(ev.iter().all(|z| z.im == 0.0));
        let big = DMatrix::from_element(4, 4, f64::MAX / 2.0);
        // Rank one: eigenvalues 0 and 4 * MAX / 2, which is not representable: an error, in
        // finite time.
        assert!(matches!(
            eigenvalues(&big),
            Err(NumericError::DecompositionFailed { .. })
        ));
    }
}
