//! Singular value decomposition by one-sided (Hestenes) Jacobi rotations.
//!
//! Why not nalgebra's `SVD`: on exactly rank-deficient matrices (the normal case here: every
//! annihilator, `ker C`, the zero recursion) nalgebra 0.34's bidiagonal SVD sometimes returns
//! factors that do not reproduce the matrix (reconstruction errors of 1e-3 on 8 of 2000 random
//! products of rank-k factors, with the *unsorted* factors too, so it is not only the sorting).
//! One-sided Jacobi is short, converges for any real matrix, gives singular vectors orthonormal to
//! rounding and small singular values to high relative accuracy, and at the sizes of this project
//! (tens of rows) its cost is irrelevant. faer would be the alternative, but its current releases
//! need a newer compiler than the workspace's `rust-version`.

use nalgebra::{Complex, DMatrix, DVector};

use super::error::{NumResult, NumericError};

/// Thin SVD `M = U diag(s) V^T` with `s` descending, `U` `r x k`, `V` `c x k`, `k = min(r, c)`.
/// Columns of `U` belonging to zero singular values are zero vectors, not completed to an
/// orthonormal set: use [`full_v`] when a full basis is needed.
#[derive(Debug, Clone)]
pub(crate) struct Svd {
    pub u: DMatrix<f64>,
    pub s: DVector<f64>,
    pub v: DMatrix<f64>,
}

const MAX_SWEEPS: usize = 80;

/// Jacobi on a tall (`r >= c`) matrix: returns `(W, V)` with `W = M V` having orthogonal columns.
fn jacobi_tall(m: &DMatrix<f64>) -> NumResult<(DMatrix<f64>, DMatrix<f64>)> {
    let (r, c) = m.shape();
    let mut w = m.clone();
    let mut v = DMatrix::<f64>::identity(c, c);
    let tiny = f64::MIN_POSITIVE / f64::EPSILON;
    // Convergence threshold on the cosine of the angle between two columns. Rounding in the dot
    // products leaves cosines of a few eps, so a threshold of exactly eps can be unreachable
    // (one 4x4 matrix stalled at 2.7e-16 for 80 sweeps); sqrt(rows) eps, as LAPACK's dgesvj
    // uses, converges in a handful of sweeps with the same accuracy.
    let threshold = (r as f64).sqrt().max(2.0) * f64::EPSILON;
    for _sweep in 0..MAX_SWEEPS {
        let mut rotated = false;
        for p in 0..c {
            for q in (p + 1)..c {
                let (mut alpha, mut beta, mut gamma) = (0.0, 0.0, 0.0);
                for i in 0..r {
                    let (x, y) = (w[(i, p)], w[(i, q)]);
                    alpha += x * x;
                    beta += y * y;
                    gamma += x * y;
                }
                if alpha <= tiny || beta <= tiny {
                    continue;
                }
                if gamma.abs() <= threshold * (alpha * beta).sqrt() {
                    continue;
                }
                rotated = true;
                let zeta = (beta - alpha) / (2.0 * gamma);
                let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
                let cs = 1.0 / (1.0 + t * t).sqrt();
                let sn = cs * t;
                for i in 0..r {
                    let (x, y) = (w[(i, p)], w[(i, q)]);
                    w[(i, p)] = cs * x - sn * y;
                    w[(i, q)] = sn * x + cs * y;
                }
                for i in 0..c {
                    let (x, y) = (v[(i, p)], v[(i, q)]);
                    v[(i, p)] = cs * x - sn * y;
                    v[(i, q)] = sn * x + cs * y;
                }
            }
        }
        if !rotated {
            return Ok((w, v));
        }
    }
    Err(NumericError::DecompositionFailed {
        what: "one-sided Jacobi SVD",
        rows: r,
        cols: c,
    })
}

/// Sorted thin SVD of a tall matrix.
fn svd_tall(m: &DMatrix<f64>) -> NumResult<Svd> {
    let (r, c) = m.shape();
    // Scale to unit max entry so that squared column norms neither overflow nor underflow.
    let amax = m.amax();
    if amax == 0.0 {
        return Ok(Svd {
            u: DMatrix::zeros(r, c),
            s: DVector::zeros(c),
            v: DMatrix::identity(c, c),
        });
    }
    let (w, v) = jacobi_tall(&(m / amax))?;
    let norms: Vec<f64> = (0..c).map(|j| w.column(j).norm()).collect();
    let mut order: Vec<usize> = (0..c).collect();
    order.sort_by(|&i, &j| norms[j].total_cmp(&norms[i]));
    let mut u = DMatrix::zeros(r, c);
    let mut vs = DMatrix::zeros(c, c);
    let mut s = DVector::zeros(c);
    for (k, &j) in order.iter().enumerate() {
        s[k] = norms[j] * amax;
        if norms[j] > 0.0 {
            u.set_column(k, &(w.column(j) / norms[j]));
        }
        vs.set_column(k, &v.column(j));
    }
    Ok(Svd { u, s, v: vs })
}

/// Thin SVD of any finite matrix (an empty matrix gives empty factors).
pub(crate) fn svd(m: &DMatrix<f64>) -> NumResult<Svd> {
    let (r, c) = m.shape();
    if r == 0 || c == 0 {
        return Ok(Svd {
            u: DMatrix::zeros(r, 0),
            s: DVector::zeros(0),
            v: DMatrix::zeros(c, 0),
        });
    }
    if r >= c {
        svd_tall(m)
    } else {
        let t = svd_tall(&m.transpose())?;
        Ok(Svd {
            u: t.v,
            s: t.s,
            v: t.u,
        })
    }
}

/// Singular values (length `c`, descending, zero-padded for wide matrices) and a full orthogonal
/// `V` (`c x c`). A wide matrix is padded with zero rows to square, which changes neither its
/// right singular vectors nor its nonzero singular values.
pub(crate) fn full_v(m: &DMatrix<f64>) -> NumResult<(DVector<f64>, DMatrix<f64>)> {
    let (r, c) = m.shape();
    if c == 0 {
        return Ok((DVector::zeros(0), DMatrix::zeros(0, 0)));
    }
    let work = if r < c {
        let mut p = DMatrix::zeros(c, c);
        p.view_mut((0, 0), (r, c)).copy_from(m);
        p
    } else {
        m.clone()
    };
    let s = svd_tall(&work)?;
    Ok((s.s, s.v))
}

/// Singular values of a complex matrix through its real embedding `[[Re, -Im], [Im, Re]]`, whose
/// singular values are those of the complex matrix, each twice. Returns `min(r, c)` values,
/// descending.
pub(crate) fn complex_singular_values(m: &DMatrix<Complex<f64>>) -> NumResult<DVector<f64>> {
    let (r, c) = m.shape();
    let mut e = DMatrix::zeros(2 * r, 2 * c);
    for i in 0..r {
        for j in 0..c {
            let z = m[(i, j)];
            e[(i, j)] = z.re;
            e[(i, c + j)] = -z.im;
            e[(r + i, j)] = z.im;
            e[(r + i, c + j)] = z.re;
        }
    }
    let s = svd(&e)?.s;
    let k = r.min(c);
    Ok(DVector::from_iterator(k, (0..k).map(|i| s[2 * i])))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::numeric::test_util::Rng;

    #[test]
    fn reconstructs_rank_deficient_matrices() {
        // The case that breaks nalgebra's SVD (see the module docs), 2000 times.
        let mut rng = Rng::new(1);
        for _ in 0..2000 {
            let (r, c) = (rng.int(1, 8), rng.int(1, 8));
            let k = rng.int(0, r.min(c));
            let m = rng.matrix_of_rank(r, c, k);
            let d = svd(&m).unwrap();
            let rec = &d.u * DMatrix::from_diagonal(&d.s) * d.v.transpose();
            // Backward stable to a few eps ||M||.
            assert!((rec - &m).norm() <= 1e-14 * m.norm().max(1e-300) + 1e-300);
            for i in 1..d.s.len() {
                assert!(d.s[i] <= d.s[i - 1]);
            }
            // Singular vectors of nonzero singular values are orthonormal (those of exact zeros
            // are returned as zero columns on the thin side).
            let kk = d.s.iter().filter(|&&x| x > 1e-13 * d.s[0]).count();
            let (uk, vk) = (d.u.columns(0, kk), d.v.columns(0, kk));
            assert!((uk.transpose() * uk - DMatrix::identity(kk, kk)).norm() < 1e-14);
            assert!((vk.transpose() * vk - DMatrix::identity(kk, kk)).norm() < 1e-14);
            let (_, v) = full_v(&m).unwrap();
            assert!((v.transpose() * &v - DMatrix::identity(c, c)).norm() < 1e-14);
        }
    }

    #[test]
    fn singular_values_of_a_known_matrix() {
        // diag(3, 2, 1e-12) rotated on both sides: relative accuracy even for the tiny one.
        let mut rng = Rng::new(2);
        let (u, v) = (rng.orthogonal(3), rng.orthogonal(3));
        let m =
            &u * DMatrix::from_diagonal(&DVector::from_vec(vec![3.0, 2.0, 1e-12])) * v.transpose();
        let s = svd(&m).unwrap().s;
        assert!((s[0] - 3.0).abs() < 1e-14 && (s[1] - 2.0).abs() < 1e-14);
        assert!((s[2] - 1e-12).abs() < 1e-14, "{}", s[2]);
    }

    #[test]
    fn complex_embedding() {
        // [[1, i], [0, 1]] has singular values (sqrt(5) +- 1) / 2.
        let m = DMatrix::from_row_slice(
            2,
            2,
            &[
                Complex::new(1.0, 0.0),
                Complex::new(0.0, 1.0),
                Complex::new(0.0, 0.0),
                Complex::new(1.0, 0.0),
            ],
        );
        let s = complex_singular_values(&m).unwrap();
        let r5 = 5f64.sqrt();
        assert!((s[0] - (r5 + 1.0) / 2.0).abs() < 1e-15);
        assert!((s[1] - (r5 - 1.0) / 2.0).abs() < 1e-15);
    }
}

#[cfg(test)]
mod convergence {
    use nalgebra::DMatrix;

    /// A symmetric negative definite 4x4 matrix on which the threshold `eps` never converged.
    #[test]
    fn stalled_matrix_converges() {
        let m = DMatrix::from_column_slice(
            4,
            4,
            &[
                -0.09225085636453917,
                -0.05844293326338035,
                0.002791987186171195,
                0.0011506318160511386,
                -0.05844293326338035,
                -0.10810311425500264,
                -0.007640494215369269,
                0.0012393055683959293,
                0.002791987186171195,
                -0.007640494215369269,
                -0.05296510426932062,
                -0.022087242744159772,
                0.0011506318160511386,
                0.0012393055683959293,
                -0.022087242744159772,
                -0.045033116152288714,
            ],
        );
        let s = crate::numeric::singular_values(&m).expect("converges");
        // Symmetric: singular values are |eigenvalues|, their sum of squares is ||M||_F^2.
        let ss: f64 = s.iter().map(|x| x * x).sum();
        assert!((ss - m.norm_squared()).abs() < 1e-14 * m.norm_squared());
        let inv = crate::numeric::inverse(&m).expect("invertible");
        assert!((&m * inv - DMatrix::identity(4, 4)).norm() < 1e-12);
    }
}
