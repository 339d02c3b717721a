//! Matrix exponential and zero-order-hold discretisation.
//!
//! The reference models here carry gains near 5e4 (thesis Appendix A), so the controller is
//! discretised exactly once and the generated and generic code share the result. The exponential
//! is the runtime's (`hac_runtime::controller::expm`, Padé(13) scaling and squaring after Higham
//! 2005), not a second copy: this module adds the validation and the typed errors synthesis
//! needs. nalgebra's `exp()` is not used: it forms `A^2` before scaling (overflow for large
//! norms) and unwraps its LU solve. Its accuracy is compared with nalgebra's and with closed
//! forms below.

use nalgebra::DMatrix;

use super::error::{InputFault, NumResult, NumericError};
use super::validate;

fn one_norm(m: &DMatrix<f64>) -> f64 {
    m.column_iter()
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// `e^A` for a square, finite `A`.
pub fn expm(a: &DMatrix<f64>) -> NumResult<DMatrix<f64>> {
    validate::square("matrix for the exponential", a)?;
    validate::finite("matrix for the exponential", a)?;
    let norm = one_norm(a);
    if !norm.is_finite() {
        return Err(InputFault::NonFinite {
            what: "1-norm of the matrix for the exponential (overflow)",
            row: 0,
            col: 0,
            value: norm,
        }
        .into());
    }
    hac_runtime::controller::expm::expm(a).ok_or_else(|| NumericError::Singular {
        what: "matrix exponential (singular Padé denominator or overflow)",
        detail: format!("1-norm of A {norm:e}"),
    })
}

/// Zero-order-hold discretisation of `x' = A x + B u` over `dt`: `Ad = e^{A dt}`,
/// `Bd = int_0^dt e^{A s} ds B`, both read off `exp([[A, B], [0, 0]] dt)` (Van Loan), which
/// needs no inverse of `A` (integrators are singular) and is exact to the exponential's accuracy.
pub fn zoh(a: &DMatrix<f64>, b: &DMatrix<f64>, dt: f64) -> NumResult<(DMatrix<f64>, DMatrix<f64>)> {
    let n = validate::square("A (ZOH)", a)?;
    validate::rows("B (ZOH)", b, n)?;
    if !(dt.is_finite() && dt >= 0.0) {
        return Err(InputFault::NonFinite {
            what: "ZOH sample time (must be finite and >= 0)",
            row: 0,
            col: 0,
            value: dt,
        }
        .into());
    }
    let m = b.ncols();
    let mut big = DMatrix::zeros(n + m, n + m);
    big.view_mut((0, 0), (n, n)).copy_from(&(a * dt));
    big.view_mut((0, n), (n, m)).copy_from(&(b * dt));
    let e = expm(&big)?;
    Ok((
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, m)).into_owned(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::numeric::test_util::Rng;

    fn rel(x: &DMatrix<f64>, y: &DMatrix<f64>) -> f64 {
        (x - y).norm() / y.norm()
    }

    #[test]
    fn scalar_exponentials() {
        // Every Padé degree and the squaring branch; exp's condition number is |a|, so allow
        // a small multiple of (1 + |a|) eps relative error (each squaring doubles the rounding).
        for &a in &[0.0, 1e-8, 0.01, 0.2, 0.9, 2.0, 5.0, -7.5, 30.0, -50.0] {
            let got = expm(&DMatrix::from_element(1, 1, a)).unwrap()[(0, 0)];
            let want = f64::exp(a);
            assert!(
                (got - want).abs() <= 10.0 * (1.0 + a.abs()) * f64::EPSILON * want,
                "{a}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn rotation_generator() {
        for &t in &[0.1f64, 1.0, 3.0, 20.0, 100.0] {
            let a = DMatrix::from_row_slice(2, 2, &[0.0, -t, t, 0.0]);
            let want = DMatrix::from_row_slice(2, 2, &[t.cos(), -t.sin(), t.sin(), t.cos()]);
            let got = expm(&a).unwrap();
            // Condition ~ t: each squaring doubles the rounding, log2(t / theta13) of them.
            assert!(
                rel(&got, &want) <= 1e-15 * (1.0 + t) * 10.0,
                "t = {t}: {}",
                rel(&got, &want)
            );
        }
    }

    #[test]
    fn nilpotent_is_a_finite_series() {
        let mut n = DMatrix::zeros(4, 4);
        n[(0, 1)] = 2.0;
        n[(1, 2)] = -3.0;
        n[(2, 3)] = 5.0;
        n[(0, 3)] = 7.0;
        let n2 = &n * &n;
        let n3 = &n2 * &n;
        let want = DMatrix::identity(4, 4) + &n + &n2 / 2.0 + &n3 / 6.0;
        let got = expm(&n).unwrap();
        assert!(rel(&got, &want) < 1e-14, "{}", rel(&got, &want));
    }

    #[test]
    fn stiff_reference_model_at_1khz() {
        // Eigenvalues -5e4, -3e4, -2, -0.5 under a non-orthogonal similarity, dt = 1e-3:
        // ||A dt|| ~ 50 takes the squaring branch. Reference via the eigen-decomposition with
        // expm1 for the ZOH input matrix.
        let mut rng = Rng::new(41);
        let lam = [-5e4, -3e4, -2.0, -0.5];
        let s = DMatrix::identity(4, 4) + rng.matrix(4, 4) * 0.3;
        let si = s.clone().try_inverse().unwrap();
        let a = &s * DMatrix::from_diagonal(&nalgebra::DVector::from_vec(lam.to_vec())) * &si;
        let b = rng.matrix(4, 2) * 5e4;
        let dt = 1e-3;
        let ed = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
            4,
            lam.iter().map(|l| (l * dt).exp()),
        ));
        let phi = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
            4,
            lam.iter().map(|l| (l * dt).exp_m1() / l),
        ));
        let ad_ref = &s * ed * &si;
        let bd_ref = &s * phi * &si * &b;
        let (ad, bd) = zoh(&a, &b, dt).unwrap();
        // The reference itself carries cond(S) eps ~ 1e-15 * few; the exponential of a matrix
        // with ||A dt|| ~ 50 loses ~log2(50) squarings of rounding: 1e-12 covers both.
        assert!(rel(&ad, &ad_ref) < 1e-12, "Ad error {}", rel(&ad, &ad_ref));
        assert!(rel(&bd, &bd_ref) < 1e-12, "Bd error {}", rel(&bd, &bd_ref));
        // The fast modes are gone after one step: e^{-50} ~ 2e-22.
        assert!(ad.norm() < 2.0);
    }

    #[test]
    fn scalar_zoh_and_integrator() {
        let (a, b, dt) = (-3.0, 2.0, 0.01);
        let (ad, bd) = zoh(
            &DMatrix::from_element(1, 1, a),
            &DMatrix::from_element(1, 1, b),
            dt,
        )
        .unwrap();
        // One unit in the last place (1.1e-16 at 0.97): the Padé(13) approximant is accurate to
        // rounding at every norm, not correctly rounded.
        assert!((ad[(0, 0)] - (a * dt).exp()).abs() <= f64::EPSILON * (a * dt).exp());
        assert!((bd[(0, 0)] - (a * dt).exp_m1() / a * b).abs() < 1e-17);
        // Double integrator: Ad = [1 dt; 0 1], Bd = [dt^2/2; dt].
        let a2 = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b2 = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let (ad, bd) = zoh(&a2, &b2, 0.1).unwrap();
        assert!((ad - DMatrix::from_row_slice(2, 2, &[1.0, 0.1, 0.0, 1.0])).norm() < 1e-16);
        assert!((bd - DMatrix::from_row_slice(2, 1, &[0.005, 0.1])).norm() < 1e-17);
    }

    #[test]
    fn agrees_with_nalgebra_on_random_matrices() {
        let mut rng = Rng::new(42);
        for _ in 0..50 {
            let n = rng.int(1, 10);
            let scale = 10f64.powf(2.0 * rng.uniform());
            let a = rng.matrix(n, n) * scale;
            let ours = expm(&a).unwrap();
            let theirs = a.exp();
            // Both are backward stable to ~eps ||A||; the forward difference is bounded by the
            // condition number, ~||A|| here: allow 1e-13 (1 + ||A||).
            let tol = 1e-13 * (1.0 + a.norm());
            assert!(
                rel(&ours, &theirs) < tol,
                "n={n} scale={scale}: {}",
                rel(&ours, &theirs)
            );
            // e^A e^-A = I.
            let inv = expm(&(-&a)).unwrap();
            let prod = &ours * inv;
            let err = (prod - DMatrix::identity(n, n)).norm();
            assert!(err < 1e-12 * (a.norm() * 2.0).exp(), "{err}");
        }
    }

    #[test]
    fn bad_inputs_are_errors() {
        let mut a = DMatrix::<f64>::identity(2, 2);
        a[(0, 1)] = f64::NAN;
        assert!(matches!(
            expm(&a),
            Err(NumericError::Input(InputFault::NonFinite { .. }))
        ));
        assert!(matches!(
            expm(&DMatrix::zeros(2, 3)),
            Err(NumericError::NotSquare { .. })
        ));
        let b = DMatrix::zeros(2, 1);
        let i = DMatrix::<f64>::identity(2, 2);
        assert!(zoh(&i, &b, -1.0).is_err());
        assert!(zoh(&i, &b, f64::NAN).is_err());
        assert!(matches!(
            zoh(&i, &DMatrix::zeros(3, 1), 0.1),
            Err(NumericError::Input(InputFault::DimensionMismatch { .. }))
        ));
        // Overflow is reported, not returned as inf.
        assert!(expm(&DMatrix::from_element(1, 1, 1000.0)).is_err());
        assert!(expm(&DMatrix::from_element(2, 2, 1e300)).is_err());
        // A huge but stable matrix underflows to zero without panicking.
        let z = expm(&(DMatrix::identity(2, 2) * -1e300)).unwrap();
        assert_eq!(z, DMatrix::zeros(2, 2));
    }
}
