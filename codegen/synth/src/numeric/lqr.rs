//! LQR in the thesis's sign and shape convention.
//!
//! The thesis writes the baseline law as `u = K_x^T x` with `K_x` of size `n x m` and requires
//! `A + B K_x^T` Hurwitz (eq. 2.7). MATLAB's `lqr` returns `K = R^{-1} B^T P` for `u = -K x`, so
//! `K_x = -K^T = -P B R^{-1}`. Returning the thesis's form directly removes the one place where a
//! sign or a transpose is easy to lose between the spec and the generated code.

use nalgebra::{Complex, DMatrix};

use super::care::{self, CareOptions};
use super::eig;
use super::error::{NumResult, NumericError};

/// A verified LQR design.
#[derive(Debug, Clone, PartialEq)]
pub struct LqrSolution {
    /// `n x m`, `u = K_x^T x`, `K_x = -P B R^{-1}`.
    pub k_x: DMatrix<f64>,
    /// Stabilising Riccati solution.
    pub p: DMatrix<f64>,
    /// Eigenvalues of `A + B K_x^T`, sorted by real part.
    pub closed_loop_eigenvalues: Vec<Complex<f64>>,
    /// Largest real part of those (negative).
    pub spectral_abscissa: f64,
    /// Relative Riccati residual (see [`care::CareSolution::residual`]).
    pub residual: f64,
}

/// LQR gain for `u = K_x^T x` minimising `int x^T Q x + u^T R u`.
pub fn lqr(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> NumResult<LqrSolution> {
    lqr_with(a, b, q, r, &CareOptions::default())
}

/// [`lqr`] with explicit Riccati options.
pub fn lqr_with(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    opts: &CareOptions,
) -> NumResult<LqrSolution> {
    let d = care::prepare(a, b, q, r)?;
    let sol = care::solve_prepared(a, b, &d, opts)?;
    // K_matlab = R^{-1} B^T P through the Cholesky factor already computed for G.
    let k_matlab = d.r_chol.solve(&(b.transpose() * &sol.p));
    let k_x = -k_matlab.transpose();
    let closed = a + b * k_x.transpose();
    let hc = eig::is_hurwitz(&closed)?;
    if !hc.hurwitz {
        // A - G P was Hurwitz; A + B K_x^T is the same matrix up to rounding, so this only
        // happens for a closed loop within rounding of the axis.
        return Err(NumericError::VerificationFailed {
            what: "LQR closed loop A + B K_x^T",
            detail: format!("spectral abscissa {:e}", hc.spectral_abscissa),
        });
    }
    Ok(LqrSolution {
        k_x,
        p: sol.p,
        closed_loop_eigenvalues: hc.eigenvalues,
        spectral_abscissa: hc.spectral_abscissa,
        residual: sol.residual,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(r: usize, c: usize, v: &[f64]) -> DMatrix<f64> {
        DMatrix::from_row_slice(r, c, v)
    }

    /// Integral augmentation of (2.4) for a plant with D_pz = 0.
    fn augment(
        ap: &DMatrix<f64>,
        bp: &DMatrix<f64>,
        cpz: &DMatrix<f64>,
    ) -> (DMatrix<f64>, DMatrix<f64>) {
        let (np, ne, mm) = (ap.nrows(), cpz.nrows(), bp.ncols());
        let n = np + ne;
        let mut a = DMatrix::zeros(n, n);
        a.view_mut((0, 0), (np, np)).copy_from(ap);
        a.view_mut((np, 0), (ne, np)).copy_from(&(-cpz));
        let mut b = DMatrix::zeros(n, mm);
        b.view_mut((0, 0), (np, mm)).copy_from(bp);
        (a, b)
    }

    #[test]
    fn ghv_velocity_matches_appendix_a1() {
        let (a, b) = augment(&m(1, 1, &[-0.0058]), &m(1, 1, &[16.7465]), &m(1, 1, &[1.0]));
        let q = m(2, 2, &[10.0, 0.0, 0.0, 1.0]);
        let r = m(1, 1, &[10.0]);
        let sol = lqr(&a, &b, &q, &r).unwrap();
        eprintln!("GHV velocity K_x = {:?}", sol.k_x.as_slice());
        // The thesis prints 4-5 significant digits: 1e-3 relative is below its rounding
        // (half a unit in the last printed digit is 5e-5 / 0.3162 = 1.6e-4 ... 5e-5 / 1.0184).
        let want = [-1.0184, 0.3162];
        for (k, w) in sol.k_x.iter().zip(want) {
            assert!((k - w).abs() <= 1e-3 * w.abs(), "{k} vs {w}");
        }
        // Integral weight alone fixes the integrator gain to sqrt(q_int / r) exactly.
        assert!((sol.k_x[(1, 0)] - (1.0f64 / 10.0).sqrt()).abs() < 1e-12);
        assert!(sol.residual < 1e-12);
    }

    #[test]
    fn sign_convention_is_the_thesis_one() {
        // Scalar unstable plant: MATLAB's K is positive, so K_x is negative, and a + b K_x < 0.
        let (a, b, q, r) = (2.0, 1.0, 1.0, 1.0);
        let sol = lqr(
            &m(1, 1, &[a]),
            &m(1, 1, &[b]),
            &m(1, 1, &[q]),
            &m(1, 1, &[r]),
        )
        .unwrap();
        let p = a + (a * a + 1.0f64).sqrt();
        assert!((sol.k_x[(0, 0)] + p).abs() < 1e-12);
        assert!((sol.closed_loop_eigenvalues[0].re + (a * a + 1.0f64).sqrt()).abs() < 1e-12);
        // Shape n x m for a MIMO plant.
        let a = m(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 2.0, 3.0]);
        let b = m(3, 2, &[1.0, 0.0, 0.0, 1.0, 1.0, 1.0]);
        let sol = lqr(&a, &b, &DMatrix::identity(3, 3), &DMatrix::identity(2, 2)).unwrap();
        assert_eq!(sol.k_x.shape(), (3, 2));
        assert!(
            eig::is_hurwitz(&(&a + &b * sol.k_x.transpose()))
                .unwrap()
                .hurwitz
        );
    }

    #[test]
    fn thesis_inner_loops_solve_and_verify() {
        // Pendulum (Q = diag(0,0,1), R = 1e-6), 747 (Q = diag(0,0,1000), R = 1), GHV longitudinal
        // (Q = diag(0,10,170), R = 1e-3) and GHV lateral (Q = diag(1000,0,0,1000), R = 0.01 I),
        // all integral-augmented per (2.4). Q is only PSD in every case.
        let v = 871.0;
        let (za, ma, mad, mq, mde, zde) = (-349.0, -1.65, -0.139, -0.401, -1.22, -18.6);
        type Case = (
            &'static str,
            DMatrix<f64>,
            DMatrix<f64>,
            DMatrix<f64>,
            DMatrix<f64>,
            DMatrix<f64>,
        );
        let cases: Vec<Case> = vec![
            (
                "pendulum",
                m(2, 2, &[-2.0, -1.0, -1.0, -1.0]),
                m(2, 1, &[1.0, 1.0]),
                m(1, 2, &[0.0, 1.0]),
                DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![0.0, 0.0, 1.0])),
                m(1, 1, &[1e-6]),
            ),
            (
                "747",
                m(2, 2, &[za / v, 1.0, ma + mad * za / v, mq + mad]),
                m(2, 1, &[zde / v, mde]),
                m(1, 2, &[0.0, 1.0]),
                DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![0.0, 0.0, 1000.0])),
                m(1, 1, &[1.0]),
            ),
            (
                "GHV longitudinal",
                m(2, 2, &[-0.2398, 1.0, 4.5689, -0.1189]),
                m(2, 1, &[-0.0001, -0.1856]),
                m(1, 2, &[0.0, 1.0]),
                DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![0.0, 10.0, 170.0])),
                m(1, 1, &[0.001]),
            ),
            (
                "GHV lateral",
                m(
                    3,
                    3,
                    &[
                        -0.0697, -0.0104, -1.0, -1336.7, -2.026, -0.0075, 2.0689, -0.0015, -0.0531,
                    ],
                ),
                m(3, 2, &[0.0, 0.0002, -8.0424, 10.325, 0.0317, -0.2848]),
                m(1, 3, &[0.0, 0.0, 1.0]),
                DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![
                    1000.0, 0.0, 0.0, 1000.0,
                ])),
                DMatrix::identity(2, 2) * 0.01,
            ),
        ];
        for (name, ap, bp, cpz, q, r) in cases {
            let (a, b) = augment(&ap, &bp, &cpz);
            let sol = lqr(&a, &b, &q, &r).unwrap_or_else(|e| panic!("{name}: {e}"));
            eprintln!(
                "{name}: K_x^T = {:?}, residual {:e}, abscissa {:e}",
                sol.k_x.transpose().as_slice(),
                sol.residual,
                sol.spectral_abscissa
            );
            assert!(sol.residual <= 1e-10, "{name}: residual {}", sol.residual);
            assert!(sol.spectral_abscissa < 0.0);
            if name == "GHV longitudinal" {
                // Not the printed [-3.3559 118.5 -412.31] (THESIS-NOTES D: the printed gains do
                // not reproduce from the printed plant); the independent re-implementation got
                // [25.276 120.67 -412.31], which this must match to its printed digits.
                for (k, w) in sol.k_x.iter().zip([25.276, 120.67, -412.31]) {
                    assert!((k - w).abs() <= 1e-4 * w.abs(), "{k} vs {w}");
                }
                // The integrator gain is fixed by q_int / r alone for a SISO loop with D_pz = 0.
                assert!((sol.k_x[(2, 0)] + (170.0f64 / 0.001).sqrt()).abs() < 1e-6 * 412.31);
            }
        }
    }
}
