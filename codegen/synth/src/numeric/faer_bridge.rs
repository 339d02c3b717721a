//! The one place where nalgebra and faer meet.
//!
//! The numerics keep `nalgebra::DMatrix<f64>` at every module boundary (the synthesis, the
//! certificates and the runtime speak nalgebra); the dense decompositions themselves come from
//! faer: the SVD ([`super::svd`]: singular values, ranks, range bases, least squares, complex
//! singular values), the orthogonal Hessenberg form of the PBH tests ([`super::structure`]) and
//! the LU of the Kronecker systems ([`super::lyapunov`]). The conversions copy (the matrices are small next to the
//! decompositions' own cost) and every faer call runs sequentially ([`PAR`]): the sizes here are
//! tens to a few hundred, and the machines the designs are built on share their cores.
//!
//! Both crates use `num_complex::Complex<f64>` as their complex scalar, so complex matrices
//! convert entry by entry without any reinterpretation.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::{Mat, MatRef, Par};
use nalgebra::{Complex, DMatrix};

/// Parallelism of every faer call in the crate.
pub(crate) const PAR: Par = Par::Seq;

/// nalgebra -> faer (real).
pub(crate) fn to_faer(m: &DMatrix<f64>) -> Mat<f64> {
    Mat::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)])
}

/// faer -> nalgebra (real).
pub(crate) fn from_faer(m: MatRef<'_, f64>) -> DMatrix<f64> {
    DMatrix::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)])
}

/// nalgebra -> faer (complex).
pub(crate) fn to_faer_complex(m: &DMatrix<Complex<f64>>) -> Mat<Complex<f64>> {
    Mat::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)])
}

/// faer -> nalgebra (complex).
#[cfg(test)]
pub(crate) fn from_faer_complex(m: MatRef<'_, Complex<f64>>) -> DMatrix<Complex<f64>> {
    DMatrix::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)])
}

/// Orthogonal Hessenberg form `A = Q H Q^T` (faer's blocked Householder reduction): returns
/// `(H, Q)` with `H` upper Hessenberg (entries below the subdiagonal exactly zero) and `Q`
/// orthogonal. Backward stable: `Q H Q^T = A + E` with `||E|| ~ n eps ||A||`.
pub(crate) fn hessenberg(a: &DMatrix<f64>) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = a.nrows();
    assert_eq!(n, a.ncols(), "hessenberg: square input");
    if n <= 2 {
        return (a.clone(), DMatrix::identity(n, n));
    }
    let mut h = to_faer(a);
    let bs = faer::linalg::qr::no_pivoting::factor::recommended_block_size::<f64>(n - 1, n - 1);
    let mut householder = Mat::<f64>::zeros(bs, n - 1);
    {
        let mut mem = MemBuffer::new(
            faer::linalg::evd::hessenberg::hessenberg_in_place_scratch::<f64>(
                n,
                bs,
                PAR,
                Default::default(),
            ),
        );
        faer::linalg::evd::hessenberg::hessenberg_in_place(
            h.as_mut(),
            householder.as_mut(),
            PAR,
            MemStack::new(&mut mem),
            Default::default(),
        );
    }
    // Q = diag(1, Q_hat), Q_hat the Householder sequence whose essential parts are stored below
    // the subdiagonal of `h` (as faer's own eigensolver forms it).
    let mut q = Mat::<f64>::identity(n, n);
    {
        let mut mem = MemBuffer::new(
            faer::linalg::householder::apply_block_householder_sequence_on_the_right_in_place_scratch::<f64>(
                n - 1,
                bs,
                n - 1,
            ),
        );
        faer::linalg::householder::apply_block_householder_sequence_on_the_right_in_place_with_conj(
            h.as_ref().submatrix(1, 0, n - 1, n - 1),
            householder.as_ref(),
            faer::Conj::No,
            q.as_mut().submatrix_mut(1, 1, n - 1, n - 1),
            PAR,
            MemStack::new(&mut mem),
        );
    }
    let mut hn = from_faer(h.as_ref());
    for j in 0..n {
        for i in (j + 2)..n {
            hn[(i, j)] = 0.0;
        }
    }
    (hn, from_faer(q.as_ref()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::numeric::test_util::Rng;

    #[test]
    fn conversions_round_trip() {
        let mut rng = Rng::new(41);
        let m = rng.matrix(3, 5);
        assert_eq!(from_faer(to_faer(&m).as_ref()), m);
        let c = DMatrix::from_fn(2, 3, |i, j| Complex::new(m[(i, j)], m[(i + 1, j + 2)]));
        assert_eq!(from_faer_complex(to_faer_complex(&c).as_ref()), c);
    }

    #[test]
    fn hessenberg_form_reconstructs() {
        let mut rng = Rng::new(42);
        for n in [0, 1, 2, 3, 5, 12, 40, 90] {
            let a = rng.matrix(n, n) * 3.0;
            let (h, q) = hessenberg(&a);
            for j in 0..n {
                for i in (j + 2)..n {
                    assert_eq!(h[(i, j)], 0.0);
                }
            }
            let scale = a.norm().max(1.0);
            assert!(
                (q.transpose() * &q - DMatrix::identity(n, n)).norm() < 1e-13 * n.max(1) as f64
            );
            assert!((&q * &h * q.transpose() - &a).norm() < 1e-14 * n.max(1) as f64 * scale);
        }
    }
}
