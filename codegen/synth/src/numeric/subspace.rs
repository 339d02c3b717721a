//! Rank decisions and orthonormal bases of ranges and kernels (the annihilators of the thesis).
//!
//! Every rank decision here is an SVD with a tolerance relative to the largest singular value:
//! the default `max(rows, cols) * eps * sigma_max` is LAPACK/MATLAB's `rank` default, which
//! accepts exactly the rounding an SVD itself commits. Callers that know their data are noisier
//! (printed plant data, products of computed bases) pass an explicit tolerance.
//!
//! # Annihilators and the thesis's notation (Appendix B)
//! The thesis writes `B^perp` for an orthonormal basis of the orthogonal complement of `im B`
//! (`B^perp^T B = 0`, `B^perp` is `n x (n - m)`) and `C^{T perp}` for an orthonormal basis of
//! `ker C` (`C C^{T perp} = 0`). In this module
//! - [`left_annihilator`]`(B)` returns `B^perp^T` (rows orthonormal, `B^perp^T B = 0`), and
//! - [`right_annihilator`]`(C)` returns `C^{T perp}` (columns orthonormal, `C C^{T perp} = 0`).
//!
//! Singular values, ranks and [`range_basis`] come from faer's SVD ([`super::svd`], which also says
//! why nalgebra's is not used: it is unreliable on rank-deficient input).
//!
//! The annihilators stay on the hand-written one-sided Jacobi SVD ([`super::svd::jacobi`]), on
//! purpose: their *bases*, not only the subspaces, are an interface. A spec's given `X` is
//! written in the coordinates of `B^perp^T` and `C^{T perp}` ([`crate::inner::BASES`]; the
//! thesis's printed X of the GHV, `[1, 1; 1, 318660]`, is one), so another orthonormal basis of
//! the same kernel, equally valid (faer's flips signs and rotates within the kernel), changes what
//! that `X` means and with it the design: with faer's bases the GHV flights leave their golden
//! traces. Jacobi starts from `V = I` and never rotates columns that are already orthogonal, so
//! for the structured `B` and `C` of the specs (`C = [C_p 0; 0 I]`) the kernel basis is made of
//! the coordinate vectors the thesis writes `X` in. A full orthonormal complement comes from the
//! full `V` of a square problem: a wide matrix is padded with zero rows to `c x c`, which changes
//! neither its right singular vectors nor its nonzero singular values. The tests compare faer's
//! kernels with these (angles between the subspaces, `svd::faer_vs_jacobi`).

use nalgebra::{DMatrix, DVector};

use super::error::{InputFault, NumResult};
use super::svd;
use super::validate;

/// Default rank tolerance for an `rows x cols` matrix with largest singular value `sigma_max`.
pub fn default_rank_tol(rows: usize, cols: usize, sigma_max: f64) -> f64 {
    rows.max(cols) as f64 * f64::EPSILON * sigma_max
}

/// A rank decision together with the numbers behind it.
#[derive(Debug, Clone, PartialEq)]
pub struct RankReport {
    /// Number of singular values strictly above `tol`.
    pub rank: usize,
    /// The tolerance used.
    pub tol: f64,
    /// All `min(rows, cols)` singular values, descending.
    pub singular_values: DVector<f64>,
}

impl RankReport {
    /// Smallest singular value counted in the rank (`None` for rank 0).
    pub fn smallest_kept(&self) -> Option<f64> {
        self.rank.checked_sub(1).map(|i| self.singular_values[i])
    }

    /// Largest singular value *not* counted (`None` for full rank).
    pub fn largest_dropped(&self) -> Option<f64> {
        self.singular_values.get(self.rank).copied()
    }
}

/// Singular values, descending. Empty for an empty matrix.
pub fn singular_values(m: &DMatrix<f64>) -> NumResult<DVector<f64>> {
    validate::finite("matrix for SVD", m)?;
    if m.is_empty() {
        return Ok(DVector::zeros(0));
    }
    Ok(svd::svd(m)?.s)
}

/// Rank with the default tolerance (`tol = None`) or an explicit absolute one.
pub fn rank_report(m: &DMatrix<f64>, tol: Option<f64>) -> NumResult<RankReport> {
    let singular_values = singular_values(m)?;
    let sigma_max = singular_values.get(0).copied().unwrap_or(0.0);
    let tol = resolve_tol(m, sigma_max, tol)?;
    let rank = singular_values.iter().filter(|&&s| s > tol).count();
    Ok(RankReport {
        rank,
        tol,
        singular_values,
    })
}

fn resolve_tol(m: &DMatrix<f64>, sigma_max: f64, tol: Option<f64>) -> NumResult<f64> {
    match tol {
        None => Ok(default_rank_tol(m.nrows(), m.ncols(), sigma_max)),
        Some(t) if t.is_finite() && t >= 0.0 => Ok(t),
        Some(t) => Err(InputFault::NonFinite {
            what: "rank tolerance (must be finite and >= 0)",
            row: 0,
            col: 0,
            value: t,
        }
        .into()),
    }
}

/// Numerical rank with the default tolerance.
pub fn rank(m: &DMatrix<f64>) -> NumResult<usize> {
    Ok(rank_report(m, None)?.rank)
}

/// Numerical rank: singular values strictly above the absolute tolerance `tol`.
pub fn rank_with_tol(m: &DMatrix<f64>, tol: f64) -> NumResult<usize> {
    Ok(rank_report(m, Some(tol))?.rank)
}

/// Orthonormal basis of `ker M` as columns (`M X = 0`, `X^T X = I`): the thesis's `M^{T perp}`.
/// `cols x (cols - rank)`; `cols x 0` when `M` has full column rank.
pub fn right_annihilator(m: &DMatrix<f64>) -> NumResult<DMatrix<f64>> {
    right_annihilator_impl(m, None)
}

/// [`right_annihilator`] with an explicit absolute rank tolerance.
pub fn right_annihilator_with_tol(m: &DMatrix<f64>, tol: f64) -> NumResult<DMatrix<f64>> {
    right_annihilator_impl(m, Some(tol))
}

fn right_annihilator_impl(m: &DMatrix<f64>, tol: Option<f64>) -> NumResult<DMatrix<f64>> {
    validate::finite("matrix to annihilate", m)?;
    let c = m.ncols();
    let (sv, v) = svd::jacobi::full_v(m)?;
    let sigma_max = sv.get(0).copied().unwrap_or(0.0);
    let tol = resolve_tol(m, sigma_max, tol)?;
    // Only the first min(r, c) singular values are real; the rest are the zeros of padding.
    let k = m.nrows().min(c);
    let rank = sv.iter().take(k).filter(|&&s| s > tol).count();
    Ok(v.columns(rank, c - rank).into_owned())
}

/// Orthonormal basis of the orthogonal complement of `im M` as rows (`X M = 0`, `X X^T = I`):
/// the thesis's `M^{perp T}`. `(rows - rank) x rows`.
pub fn left_annihilator(m: &DMatrix<f64>) -> NumResult<DMatrix<f64>> {
    Ok(right_annihilator(&m.transpose())?.transpose())
}

/// [`left_annihilator`] with an explicit absolute rank tolerance.
pub fn left_annihilator_with_tol(m: &DMatrix<f64>, tol: f64) -> NumResult<DMatrix<f64>> {
    Ok(right_annihilator_with_tol(&m.transpose(), tol)?.transpose())
}

/// Orthonormal basis of `im M` as columns (`rows x rank`).
pub fn range_basis(m: &DMatrix<f64>) -> NumResult<DMatrix<f64>> {
    range_basis_impl(m, None)
}

/// [`range_basis`] with an explicit absolute rank tolerance.
pub fn range_basis_with_tol(m: &DMatrix<f64>, tol: f64) -> NumResult<DMatrix<f64>> {
    range_basis_impl(m, Some(tol))
}

fn range_basis_impl(m: &DMatrix<f64>, tol: Option<f64>) -> NumResult<DMatrix<f64>> {
    validate::finite("matrix for range basis", m)?;
    let (r, c) = m.shape();
    if r == 0 || c == 0 {
        return Ok(DMatrix::zeros(r, 0));
    }
    let s = svd::svd(m)?;
    let tol = resolve_tol(m, s.s[0], tol)?;
    let rank = s.s.iter().filter(|&&x| x > tol).count();
    Ok(s.u.columns(0, rank).into_owned())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::numeric::test_util::Rng;
    use crate::numeric::NumericError;

    /// Orthonormality and annihilation are backward errors of a single SVD, so they hold to a
    /// small multiple of eps times the matrix norm; 1e-13 leaves two orders of headroom for n <= 12.
    const TOL: f64 = 1e-13;

    fn check_right(m: &DMatrix<f64>, x: &DMatrix<f64>, dim: usize) {
        assert_eq!(x.ncols(), dim, "kernel dimension of {m}");
        assert_eq!(x.nrows(), m.ncols());
        let gram = x.transpose() * x;
        assert!((gram - DMatrix::identity(dim, dim)).norm() < TOL);
        assert!((m * x).norm() <= TOL * m.norm().max(1.0));
    }

    #[test]
    fn annihilators_of_random_rank_deficient_matrices() {
        let mut rng = Rng::new(7);
        for r in 1..=7 {
            for c in 1..=7 {
                for k in 0..=r.min(c) {
                    let m = rng.matrix_of_rank(r, c, k);
                    assert_eq!(rank(&m).unwrap(), k, "rank of a product of rank {k}");
                    check_right(&m, &right_annihilator(&m).unwrap(), c - k);
                    let l = left_annihilator(&m).unwrap();
                    assert_eq!(l.nrows(), r - k);
                    assert!((&l * l.transpose() - DMatrix::identity(r - k, r - k)).norm() < TOL);
                    assert!((&l * &m).norm() <= TOL * m.norm().max(1.0));
                    let u = range_basis(&m).unwrap();
                    assert_eq!(u.ncols(), k);
                    // [range basis, left annihilator^T] is a full orthogonal basis of R^r.
                    let mut full = DMatrix::zeros(r, r);
                    full.columns_mut(0, k).copy_from(&u);
                    full.columns_mut(k, r - k).copy_from(&l.transpose());
                    assert!((full.transpose() * &full - DMatrix::identity(r, r)).norm() < TOL);
                }
            }
        }
    }

    #[test]
    fn thesis_style_annihilators_of_b_and_c() {
        // Pendulum, eq. (2.4): B = [1; 1; 0], C = [0 1 0; 0 0 1].
        let b = DMatrix::from_row_slice(3, 1, &[1.0, 1.0, 0.0]);
        let c = DMatrix::from_row_slice(2, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
        let b_perp_t = left_annihilator(&b).unwrap();
        assert_eq!(b_perp_t.shape(), (2, 3));
        assert!((&b_perp_t * &b).norm() < TOL);
        let c_t_perp = right_annihilator(&c).unwrap();
        assert_eq!(c_t_perp.shape(), (3, 1));
        assert!((c_t_perp[(0, 0)].abs() - 1.0).abs() < TOL);
    }

    #[test]
    fn explicit_tolerance_changes_the_decision() {
        let m = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 1e-9]);
        assert_eq!(rank(&m).unwrap(), 2);
        assert_eq!(rank_with_tol(&m, 1e-8).unwrap(), 1);
        assert_eq!(right_annihilator_with_tol(&m, 1e-8).unwrap().ncols(), 1);
        let rep = rank_report(&m, Some(1e-8)).unwrap();
        assert_eq!(rep.smallest_kept(), Some(1.0));
        assert!((rep.largest_dropped().unwrap() - 1e-9).abs() < 1e-20);
    }

    #[test]
    fn empty_and_zero_matrices() {
        let z = DMatrix::<f64>::zeros(2, 3);
        assert_eq!(rank(&z).unwrap(), 0);
        check_right(&z, &right_annihilator(&z).unwrap(), 3);
        assert_eq!(left_annihilator(&z).unwrap().nrows(), 2);
        let e = DMatrix::<f64>::zeros(3, 0);
        assert_eq!(left_annihilator(&e).unwrap(), DMatrix::identity(3, 3));
        assert_eq!(right_annihilator(&e).unwrap().shape(), (0, 0));
    }

    #[test]
    fn bad_inputs_are_errors() {
        let mut m = DMatrix::<f64>::identity(2, 2);
        m[(0, 1)] = f64::INFINITY;
        assert!(matches!(
            rank(&m),
            Err(NumericError::Input(InputFault::NonFinite { .. }))
        ));
        assert!(matches!(
            right_annihilator(&m),
            Err(NumericError::Input(InputFault::NonFinite { .. }))
        ));
        assert!(rank_with_tol(&DMatrix::identity(2, 2), f64::NAN).is_err());
    }
}
