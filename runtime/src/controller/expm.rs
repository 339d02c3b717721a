//! Matrix exponential by Padé(13) scaling and squaring (Higham 2005, "The scaling and squaring
//! method for the matrix exponential revisited", Alg. 2.3 with the degree fixed at 13).
//!
//! The one matrix exponential of hac: the controller's discretisation here, and the synthesis's
//! `hac_synth::numeric::expm` (a validating wrapper) for the limiter bound and the ZOH, so that
//! the design and the runtime never disagree on `e^A`. Used once at construction to discretise
//! the reference-model dynamics. The scaling brings
//! `||A/2^s||_1 <= theta_13 = 5.37`, so stiff matrices (eigenvalues near -5e4 at `dt = 1e-3`,
//! `||A dt|| ~ 50`) only cost a few squarings; the Padé approximant is accurate to unit
//! round-off in that range. Returns `None` if the denominator is singular or the result is not
//! finite (never panics).

use nalgebra::DMatrix;

const B13: [f64; 14] = [
    64_764_752_532_480_000.0,
    32_382_376_266_240_000.0,
    7_771_770_303_897_600.0,
    1_187_353_796_428_800.0,
    129_060_195_264_000.0,
    10_559_470_521_600.0,
    670_442_572_800.0,
    33_522_128_640.0,
    1_323_241_920.0,
    40_840_800.0,
    960_960.0,
    16_380.0,
    182.0,
    1.0,
];
const THETA13: f64 = 5.371_920_351_148_152;

fn norm1(a: &DMatrix<f64>) -> f64 {
    a.column_iter()
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// `exp(a)` for a square matrix `a`.
pub fn expm(a: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = a.nrows();
    if n != a.ncols() || a.iter().any(|v| !v.is_finite()) {
        return None;
    }
    if n == 0 {
        return Some(DMatrix::zeros(0, 0));
    }
    let nrm = norm1(a);
    let s = if nrm > THETA13 {
        (nrm / THETA13).log2().ceil().max(0.0) as i32
    } else {
        0
    };
    if s > 1000 {
        return None;
    }
    let a = a * 2f64.powi(-s);
    let id = DMatrix::<f64>::identity(n, n);
    let a2 = &a * &a;
    let a4 = &a2 * &a2;
    let a6 = &a4 * &a2;
    let b = &B13;
    let u_inner = &a6 * (&a6 * b[13] + &a4 * b[11] + &a2 * b[9])
        + &a6 * b[7]
        + &a4 * b[5]
        + &a2 * b[3]
        + &id * b[1];
    let u = &a * u_inner;
    let v = &a6 * (&a6 * b[12] + &a4 * b[10] + &a2 * b[8])
        + &a6 * b[6]
        + &a4 * b[4]
        + &a2 * b[2]
        + &id * b[0];
    let p = &v + &u;
    let q = &v - &u;
    let mut r = q.lu().solve(&p)?;
    for _ in 0..s {
        r = &r * &r;
    }
    if r.iter().all(|v| v.is_finite()) {
        Some(r)
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scalar_and_diagonal() {
        let a = DMatrix::from_row_slice(2, 2, &[-50.0, 0.0, 0.0, 0.3]);
        let e = expm(&a).unwrap();
        assert!((e[(0, 0)] / (-50f64).exp() - 1.0).abs() < 1e-12);
        assert!((e[(1, 1)] / 0.3f64.exp() - 1.0).abs() < 1e-14);
        assert_eq!(e[(0, 1)], 0.0);
    }

    #[test]
    fn rotation() {
        let t = 7.0;
        let a = DMatrix::from_row_slice(2, 2, &[0.0, -t, t, 0.0]);
        let e = expm(&a).unwrap();
        let want = DMatrix::from_row_slice(2, 2, &[t.cos(), -t.sin(), t.sin(), t.cos()]);
        assert!((e - want).abs().max() < 1e-13);
    }

    #[test]
    fn jordan_block() {
        // exp([[l, 1], [0, l]]) = e^l [[1, 1], [0, 1]], stiff l
        let l = -50.0;
        let a = DMatrix::from_row_slice(2, 2, &[l, 1.0, 0.0, l]);
        let e = expm(&a).unwrap();
        let el = l.exp();
        assert!((e[(0, 0)] / el - 1.0).abs() < 1e-11);
        assert!((e[(0, 1)] / el - 1.0).abs() < 1e-11);
    }

    #[test]
    fn rejects_non_finite() {
        let a = DMatrix::from_row_slice(1, 1, &[f64::NAN]);
        assert!(expm(&a).is_none());
    }
}
