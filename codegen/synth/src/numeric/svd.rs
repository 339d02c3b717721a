//! Singular value decomposition: faer's (bidiagonalisation, then divide and conquer or QR on the
//! bidiagonal), behind the crate's own small interface.
//!
//! History, because it explains the tests: nalgebra 0.34's bidiagonal SVD sometimes returned
//! factors that did not reproduce exactly rank-deficient matrices (the normal case here: every
//! annihilator, `ker C`, the zero recursion; reconstruction errors of 1e-3 on 8 of 2000 random
//! products of rank-k factors), so the crate used a hand-written one-sided (Hestenes) Jacobi SVD,
//! and faer was out of reach because its releases then needed a newer compiler. faer 0.24 builds
//! with the workspace's `rust-version`, reconstructs the same 2000 products to a few eps, and is
//! `O(n^3)` with a small constant where Jacobi's sweeps cost several times more: singular values,
//! ranks, range bases, the Riccati solver's least squares and the PBH tests' complex SVD use
//! faer's.
//!
//! The Jacobi code stays ([`jacobi`]) for three reasons. It is the SVD of the inverses
//! ([`super::inverses`]), whose callers need its columnwise relative accuracy, which faer's
//! normwise-stable SVD does not have (the module docs there give the certificate that fails
//! otherwise). It is the SVD of the annihilators, whose bases (not only their subspaces) are an
//! interface: a spec's given `X` is written in them (see [`super::subspace`]). And it is the
//! tests' oracle: they compare both on rank-deficient products, on
//! matrices of condition 1e12 and on the shipped specs' matrices (singular values relative to
//! `sigma_max`, reconstructions, angles between null spaces; never raw vectors, whose signs and
//! rotations within clusters legitimately differ).
//!
//! The input is scaled to unit largest entry before the decomposition (as the Jacobi code did),
//! so that neither crate's internal norms can overflow or underflow. A faer failure to converge
//! is reported as [`NumericError::DecompositionFailed`], never as unconverged numbers.

use nalgebra::{Complex, DMatrix, DVector};

use super::error::{NumResult, NumericError};
use super::faer_bridge::{from_faer, to_faer, to_faer_complex};

/// Thin SVD `M = U diag(s) V^T` with `s` descending, `U` `r x k`, `V` `c x k`, `k = min(r, c)`.
/// The columns of `U` and `V` are orthonormal (those of zero singular values included, which
/// callers must not rely on beyond that: use [`full_v`] when a full basis of the domain is
/// needed).
#[derive(Debug, Clone)]
pub(crate) struct Svd {
    pub u: DMatrix<f64>,
    pub s: DVector<f64>,
    pub v: DMatrix<f64>,
}

fn failed(what: &'static str, rows: usize, cols: usize) -> NumericError {
    NumericError::DecompositionFailed { what, rows, cols }
}

/// Thin SVD of any finite matrix (an empty matrix gives empty factors).
pub(crate) fn svd(m: &DMatrix<f64>) -> NumResult<Svd> {
    let (r, c) = m.shape();
    let k = r.min(c);
    if k == 0 {
        return Ok(Svd {
            u: DMatrix::zeros(r, 0),
            s: DVector::zeros(0),
            v: DMatrix::zeros(c, 0),
        });
    }
    let amax = m.amax();
    if amax == 0.0 {
        return Ok(Svd {
            u: DMatrix::identity(r, k),
            s: DVector::zeros(k),
            v: DMatrix::identity(c, k),
        });
    }
    let d = to_faer(&(m / amax))
        .thin_svd()
        .map_err(|_| failed("SVD (faer)", r, c))?;
    let s = DVector::from_iterator(k, d.S().column_vector().iter().map(|x| x * amax));
    let (u, v) = (from_faer(d.U()), from_faer(d.V()));
    if !s
        .iter()
        .chain(u.iter())
        .chain(v.iter())
        .all(|x| x.is_finite())
    {
        return Err(failed("SVD (faer, non-finite factors)", r, c));
    }
    Ok(Svd { u, s, v })
}

/// Singular values (length `c`, descending, zero-padded for wide matrices) and a full orthogonal
/// `V` (`c x c`). For a wide matrix the last `c - r` columns of `V` lie in the kernel, exactly as
/// for the matrix padded with zero rows to square. Test-only: the annihilators take Jacobi's
/// (see [`super::subspace`]); the tests compare the kernels of both.
#[cfg(test)]
pub(crate) fn full_v(m: &DMatrix<f64>) -> NumResult<(DVector<f64>, DMatrix<f64>)> {
    let (r, c) = m.shape();
    if c == 0 {
        return Ok((DVector::zeros(0), DMatrix::zeros(0, 0)));
    }
    let amax = m.amax();
    if r == 0 || amax == 0.0 {
        return Ok((DVector::zeros(c), DMatrix::identity(c, c)));
    }
    let f = to_faer(&(m / amax));
    // Tall: the thin V is already c x c. Wide: the full SVD's V (its U is only r x r).
    let d = if r >= c { f.thin_svd() } else { f.svd() }
        .map_err(|_| failed("SVD (faer, full V)", r, c))?;
    let mut s = DVector::zeros(c);
    for (i, x) in d.S().column_vector().iter().enumerate() {
        s[i] = x * amax;
    }
    let v = from_faer(d.V());
    if !s.iter().chain(v.iter()).all(|x| x.is_finite()) {
        return Err(failed("SVD (faer, non-finite factors)", r, c));
    }
    Ok((s, v))
}

/// Singular values of a complex matrix (faer's complex SVD): `min(r, c)` values, descending.
pub(crate) fn complex_singular_values(m: &DMatrix<Complex<f64>>) -> NumResult<DVector<f64>> {
    let (r, c) = m.shape();
    let k = r.min(c);
    if k == 0 {
        return Ok(DVector::zeros(0));
    }
    let amax = m
        .iter()
        .fold(0.0_f64, |a, z| a.max(z.re.abs()).max(z.im.abs()));
    if amax == 0.0 {
        return Ok(DVector::zeros(k));
    }
    let s = to_faer_complex(&m.map(|z| z / amax))
        .singular_values()
        .map_err(|_| failed("complex SVD (faer)", r, c))?;
    let s = DVector::from_iterator(k, s.into_iter().map(|x| x * amax));
    if !s.iter().all(|x| x.is_finite()) {
        return Err(failed("complex SVD (faer, non-finite)", r, c));
    }
    Ok(s)
}

/// The crate's former SVD, one-sided (Hestenes) Jacobi, unchanged: the SVD of the inverses and
/// the tests' independent oracle (see the module docs). Short, converges for any real matrix,
/// singular vectors orthonormal to rounding, columnwise backward stable, small singular values to
/// high relative accuracy; several times slower than faer's at a few dozen states.
pub(crate) mod jacobi {
    use super::Svd;
    #[cfg(test)]
    use nalgebra::Complex;
    use nalgebra::{DMatrix, DVector};

    use crate::numeric::error::{NumResult, NumericError};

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

    #[cfg(test)]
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

/// faer against the former Jacobi SVD (issue 15): rank-deficient products, condition 1e12, and
/// the shipped specs' matrices (those are in `super::faer_compare`).
#[cfg(test)]
pub(crate) mod faer_vs_jacobi {
    use super::*;
    use crate::numeric::test_util::Rng;

    /// Largest principal-angle sine between the column spaces of two orthonormal bases of equal
    /// dimension: `||(I - X X^T) Y||_2`.
    pub(crate) fn subspace_sine(x: &DMatrix<f64>, y: &DMatrix<f64>) -> f64 {
        assert_eq!(x.shape(), y.shape());
        if x.ncols() == 0 {
            return 0.0;
        }
        let r = y - x * (x.transpose() * y);
        jacobi::svd(&r).unwrap().s[0]
    }

    /// Compare the two SVDs of `m`: reconstruction, singular values relative to `sigma_max`, and
    /// (for a rank decision at `tol`) the rank and the angle between the two null spaces and the
    /// two ranges. Returns the largest singular-value difference relative to `sigma_max`.
    pub(crate) fn compare(m: &DMatrix<f64>, tol: f64, angle_tol: f64) -> f64 {
        let (r, c) = m.shape();
        let f = svd(m).unwrap();
        let j = jacobi::svd(m).unwrap();
        let scale = m.norm().max(f64::MIN_POSITIVE);
        let rec = &f.u * DMatrix::from_diagonal(&f.s) * f.v.transpose();
        assert!(
            (rec - m).norm() <= 1e-14 * scale,
            "faer reconstruction of {r}x{c}"
        );
        let smax = j.s[0].max(f64::MIN_POSITIVE);
        let mut worst = 0.0f64;
        for i in 0..f.s.len() {
            assert!(
                i == 0 || f.s[i] <= f.s[i - 1],
                "faer singular values not sorted"
            );
            worst = worst.max((f.s[i] - j.s[i]).abs() / smax);
        }
        let rank_f = f.s.iter().filter(|&&x| x > tol).count();
        let rank_j = j.s.iter().filter(|&&x| x > tol).count();
        assert_eq!(
            rank_f, rank_j,
            "rank of {r}x{c} at tol {tol:e}: {} vs {}",
            f.s, j.s
        );
        let (_, vf) = full_v(m).unwrap();
        let (_, vj) = jacobi::full_v(m).unwrap();
        assert!((vf.transpose() * &vf - DMatrix::identity(c, c)).norm() < 1e-14 * c as f64);
        let nf = vf.columns(rank_f, c - rank_f).into_owned();
        let nj = vj.columns(rank_j, c - rank_j).into_owned();
        let sine = subspace_sine(&nf, &nj);
        assert!(
            sine <= angle_tol,
            "null spaces of {r}x{c} differ by sin {sine:e}"
        );
        let sine = subspace_sine(
            &f.u.columns(0, rank_f).into_owned(),
            &j.u.columns(0, rank_j).into_owned(),
        );
        assert!(
            sine <= angle_tol,
            "ranges of {r}x{c} differ by sin {sine:e}"
        );
        worst
    }

    #[test]
    fn random_rank_deficient_products_agree() {
        // Rank k < min(r, c) products of random factors, small (the annihilators' sizes) and
        // larger (a few dozen states). The gap below sigma_k is exact zero, so the null spaces
        // are well defined: their angle is rounding over sigma_k.
        let mut rng = Rng::new(51);
        let mut worst = 0.0f64;
        for trial in 0..600 {
            let big = trial % 10 == 0;
            let (r, c) = if big {
                (rng.int(10, 40), rng.int(10, 40))
            } else {
                (rng.int(2, 9), rng.int(2, 9))
            };
            let k = rng.int(0, r.min(c) - 1);
            let m = rng.matrix_of_rank(r, c, k) * 10f64.powi(rng.int(0, 8) as i32 - 4);
            let smax = jacobi::svd(&m).unwrap().s[0];
            let tol = super::super::subspace::default_rank_tol(r, c, smax);
            worst = worst.max(compare(&m, tol, 1e-10));
        }
        assert!(
            worst < 1e-14,
            "singular values differ by {worst:e} sigma_max"
        );
        eprintln!("rank-deficient products: worst |s_faer - s_jacobi| / sigma_max = {worst:e}");
    }

    #[test]
    fn condition_1e12_agrees() {
        // U diag(s) V^T with s log-spaced over twelve decades (condition 1e12), and the same
        // with a gap in the middle so that an explicit tolerance splits off a well-defined
        // small-singular-value subspace.
        let mut rng = Rng::new(52);
        let mut worst = 0.0f64;
        for trial in 0..60 {
            let n = rng.int(3, 24);
            let (r, c) = if trial % 2 == 0 {
                (n + rng.int(0, 6), n)
            } else {
                (n, n + rng.int(0, 6))
            };
            let k = r.min(c);
            let spread: Vec<f64> = (0..k)
                .map(|i| 10f64.powf(-12.0 * i as f64 / (k - 1) as f64))
                .collect();
            let (u, v) = (rng.orthogonal(r), rng.orthogonal(c));
            let mut sig = DMatrix::zeros(r, c);
            for (i, s) in spread.iter().enumerate() {
                sig[(i, i)] = *s;
            }
            let m = &u * &sig * v.transpose();
            // Full rank at the default tolerance; both must see every singular value, the
            // smallest (1e-12) to absolute accuracy ~eps sigma_max.
            let smax = spread[0];
            let tol = super::super::subspace::default_rank_tol(r, c, smax);
            worst = worst.max(compare(&m, tol, 1e-3));
            let f = svd(&m).unwrap();
            for (i, s) in spread.iter().enumerate() {
                assert!((f.s[i] - s).abs() <= 1e-14 * k as f64, "{} vs {s}", f.s[i]);
            }
            // Gapped: s = (1 .. 1e-3 over the first half, 1e-9 .. 1e-12 over the rest); a
            // tolerance of 1e-6 splits them, and both null spaces agree to eps / gap.
            let h = k / 2;
            let gapped: Vec<f64> = (0..k)
                .map(|i| {
                    if i < h.max(1) {
                        10f64.powf(-3.0 * i as f64 / h.max(1) as f64)
                    } else {
                        10f64.powf(-9.0 - 3.0 * (i - h) as f64 / (k - h).max(1) as f64)
                    }
                })
                .collect();
            let mut sig = DMatrix::zeros(r, c);
            for (i, s) in gapped.iter().enumerate() {
                sig[(i, i)] = *s;
            }
            let m = &u * &sig * v.transpose();
            worst = worst.max(compare(&m, 1e-6, 1e-11));
        }
        assert!(
            worst < 1e-14,
            "singular values differ by {worst:e} sigma_max"
        );
        eprintln!("condition 1e12: worst |s_faer - s_jacobi| / sigma_max = {worst:e}");
    }

    #[test]
    fn complex_singular_values_agree_with_the_real_embedding() {
        let mut rng = Rng::new(53);
        for _ in 0..100 {
            let (r, c) = (rng.int(1, 12), rng.int(1, 12));
            let k = rng.int(0, r.min(c));
            let re = rng.matrix_of_rank(r, c, k);
            let im = rng.matrix(r, c) * if k == 0 { 0.0 } else { 1e-3 };
            let m = DMatrix::from_fn(r, c, |i, j| Complex::new(re[(i, j)], im[(i, j)]));
            let f = complex_singular_values(&m).unwrap();
            let j = jacobi::complex_singular_values(&m).unwrap();
            let smax = j[0].max(f64::MIN_POSITIVE);
            for i in 0..f.len() {
                assert!((f[i] - j[i]).abs() <= 1e-14 * smax, "{f} vs {j}");
            }
        }
    }
}
