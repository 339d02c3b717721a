//! Inverses of Appendix B: left inverse `(B^T B)^{-1} B^T` (B.2) for full column rank, right
//! inverse `B^T (B B^T)^{-1}` (B.4) for full row rank, and the Moore-Penrose pseudo-inverse.
//!
//! All three are formed from one SVD, `V Sigma^{-1} U^T`, which equals (B.2)/(B.4) exactly in
//! exact arithmetic when the rank is full but never squares the condition number as the normal
//! equations would (the GHV's `B` columns differ by five orders of magnitude).
//!
//! # Why this SVD stays the hand-written one-sided Jacobi ([`svd::jacobi`])
//! Everything else in the numerics takes faer's SVD; the inverses do not, because the synthesis
//! depends on an accuracy faer's SVD does not give. One-sided Jacobi is *columnwise* backward
//! stable (Demmel-Veselic: its error in each column is relative to that column's own norm) and
//! never rotates a pair of columns that are already orthogonal to rounding. The inner-loop
//! procedure inverts `Xi = [B, F, M]` (2.26), whose blocks are orthogonal by construction and
//! whose column scales differ (the GHV longitudinal `B` has norm 10.6 next to unit columns), and
//! its certificate (2.16) checks `P_x B = (S_1 C)^T`, in which the rows `N` of `Xi^{-1}` must
//! annihilate `B` and are then multiplied by `X` (norm 3e5 there). With Jacobi `||N B||` is
//! 9e-19 and the check reads 2.4e-12; with faer's bidiagonalising SVD, backward stable only in
//! norm, `||N B||` is the normwise `eps ||N|| ||B||` = 3.4e-15 and the check reads 1.1e-8,
//! above its 1e-9 bound. faer 0.24 has no one-sided Jacobi SVD, so this one stays.

use nalgebra::DMatrix;

use super::error::{InputFault, NumResult, NumericError};
use super::subspace::default_rank_tol;
use super::svd;
use super::validate;

fn svd_inverse(
    what: &'static str,
    m: &DMatrix<f64>,
    tol: Option<f64>,
    required: Option<usize>,
) -> NumResult<DMatrix<f64>> {
    validate::finite(what, m)?;
    let (r, c) = m.shape();
    if r == 0 || c == 0 {
        if let Some(req) = required {
            if req > 0 {
                return Err(NumericError::Empty {
                    what,
                    rows: r,
                    cols: c,
                });
            }
        }
        return Ok(DMatrix::zeros(c, r));
    }
    let s = svd::jacobi::svd(m)?;
    let sigma = &s.s;
    let tol = match tol {
        None => default_rank_tol(r, c, sigma[0]),
        Some(t) if t.is_finite() && t >= 0.0 => t,
        Some(t) => {
            return Err(InputFault::NonFinite {
                what: "pseudo-inverse tolerance (must be finite and >= 0)",
                row: 0,
                col: 0,
                value: t,
            }
            .into())
        }
    };
    let rank = sigma.iter().filter(|&&x| x > tol).count();
    if let Some(req) = required {
        if rank < req {
            return Err(NumericError::RankDeficient {
                what,
                rows: r,
                cols: c,
                rank,
                required: req,
                sigma: sigma[req - 1],
                tol,
            });
        }
    }
    let mut out = DMatrix::zeros(c, r);
    for i in 0..rank {
        out += s.v.column(i) * s.u.column(i).transpose() / sigma[i];
    }
    Ok(out)
}

/// `B^{-1 left}` with `B^{-1 left} B = I_m`, for `B` (`n x m`, `n >= m`) of full column rank.
pub fn left_inverse(b: &DMatrix<f64>) -> NumResult<DMatrix<f64>> {
    let (r, c) = b.shape();
    if r < c {
        return Err(NumericError::RankDeficient {
            what: "matrix for a left inverse (wide, cannot have full column rank)",
            rows: r,
            cols: c,
            rank: r,
            required: c,
            sigma: 0.0,
            tol: 0.0,
        });
    }
    svd_inverse("matrix for a left inverse", b, None, Some(c))
}

/// `B^{-1 right}` with `B B^{-1 right} = I_n`, for `B` (`n x m`, `n <= m`) of full row rank.
pub fn right_inverse(b: &DMatrix<f64>) -> NumResult<DMatrix<f64>> {
    let (r, c) = b.shape();
    if r > c {
        return Err(NumericError::RankDeficient {
            what: "matrix for a right inverse (tall, cannot have full row rank)",
            rows: r,
            cols: c,
            rank: c,
            required: r,
            sigma: 0.0,
            tol: 0.0,
        });
    }
    svd_inverse("matrix for a right inverse", b, None, Some(r))
}

/// Inverse of a square matrix that is nonsingular by the default rank test.
pub fn inverse(m: &DMatrix<f64>) -> NumResult<DMatrix<f64>> {
    let n = validate::square("matrix to invert", m)?;
    svd_inverse("matrix to invert", m, None, Some(n))
}

/// Moore-Penrose pseudo-inverse with the default rank tolerance.
pub fn pseudo_inverse(m: &DMatrix<f64>) -> NumResult<DMatrix<f64>> {
    svd_inverse("matrix for a pseudo-inverse", m, None, None)
}

/// Moore-Penrose pseudo-inverse treating singular values `<= tol` as zero.
pub fn pseudo_inverse_with_tol(m: &DMatrix<f64>, tol: f64) -> NumResult<DMatrix<f64>> {
    svd_inverse("matrix for a pseudo-inverse", m, Some(tol), None)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::numeric::test_util::Rng;

    #[test]
    fn left_and_right_inverses_match_appendix_b_formulas() {
        let mut rng = Rng::new(11);
        for _ in 0..20 {
            let n = rng.int(2, 8);
            let m = rng.int(1, n);
            let b = rng.matrix(n, m);
            let li = left_inverse(&b).unwrap();
            // Well-conditioned random data: (B.1) holds to a few eps; compare with (B.2).
            assert!((&li * &b - DMatrix::identity(m, m)).norm() < 1e-12);
            let normal = (b.transpose() * &b).try_inverse().unwrap() * b.transpose();
            assert!((&li - normal).norm() <= 1e-10 * li.norm());
            let bt = b.transpose();
            let ri = right_inverse(&bt).unwrap();
            assert!((&bt * &ri - DMatrix::identity(m, m)).norm() < 1e-12);
        }
    }

    #[test]
    fn pseudo_inverse_satisfies_penrose_conditions() {
        let mut rng = Rng::new(12);
        for _ in 0..20 {
            let (r, c) = (rng.int(1, 7), rng.int(1, 7));
            let k = rng.int(0, r.min(c));
            let a = rng.matrix_of_rank(r, c, k);
            let x = pseudo_inverse(&a).unwrap();
            let s = a.norm().max(1.0) * x.norm().max(1.0);
            assert!((&a * &x * &a - &a).norm() < 1e-11 * s);
            assert!((&x * &a * &x - &x).norm() < 1e-11 * s * x.norm().max(1.0));
            let ax = &a * &x;
            let xa = &x * &a;
            assert!((&ax - ax.transpose()).norm() < 1e-11 * s);
            assert!((&xa - xa.transpose()).norm() < 1e-11 * s);
        }
    }

    #[test]
    fn rank_deficiency_is_an_error_naming_the_numbers() {
        let b = DMatrix::from_row_slice(3, 2, &[1.0, 2.0, 2.0, 4.0, 3.0, 6.0]);
        match left_inverse(&b) {
            Err(NumericError::RankDeficient { rank, required, .. }) => {
                assert_eq!((rank, required), (1, 2))
            }
            other => panic!("expected RankDeficient, got {other:?}"),
        }
        assert!(right_inverse(&b).is_err());
        assert!(inverse(&DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 1.0, 1.0])).is_err());
        assert!(matches!(
            inverse(&DMatrix::zeros(2, 3)),
            Err(NumericError::NotSquare { .. })
        ));
    }
}
