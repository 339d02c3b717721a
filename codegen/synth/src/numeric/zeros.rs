//! Finite transmission zeros of `(A, B, C, 0)` for square and tall systems (`p >= m`) with `C B`
//! of full column rank, the setting of Assumption 1' in the thesis.
//!
//! Method: the maximal output-nulling `(A, B)`-invariant subspace
//! `V* = lim V_k`, `V_0 = ker C`, `V_{k+1} = { x in V_k : A x in V_k + im B }`, each step with
//! orthonormal bases and SVD rank decisions. Full column rank of `C B` gives
//! `im B ∩ ker C = 0`, so the system is left invertible, `V*` contains no controllability
//! subspace, the friend `F` with `(A + B F) V* ⊆ V*` is unique on `V*`, and the zeros are exactly
//! the eigenvalues of `A + B F` restricted to `V*`. This avoids a QZ algorithm (the Rosenbrock
//! pencil is non-square for tall systems anyway) and uses only SVDs and one small eigenproblem.

use nalgebra::{Complex, DMatrix};

use super::eig;
use super::error::{InputFault, NumResult, NumericError};
use super::inverses;
use super::subspace;
use super::validate;

/// Default rank tolerance of the subspace recursion relative to `||A||_2` (and to `||C||_2` for
/// `ker C`). The products `L A V` are formed from orthonormal `L`, `V`, so rounding in them is
/// ~`n eps ||A||`; 1e-10 is far above that and far below the couplings in the thesis's plants.
pub const DEFAULT_ZERO_TOL: f64 = 1e-10;

/// Transmission zeros and the objects that define them.
#[derive(Debug, Clone, PartialEq)]
pub struct ZerosReport {
    /// The finite transmission zeros, sorted by real part then imaginary part.
    pub zeros: Vec<Complex<f64>>,
    /// Orthonormal basis of `V*` (`n x d`, `d` = number of zeros).
    pub v_star: DMatrix<f64>,
    /// The friend `F` (`m x n`, minimum norm: `F = G V*^T`) with `(A + B F) V* ⊆ V*`.
    pub friend: DMatrix<f64>,
    /// `V*^T (A + B F) V*`, whose eigenvalues are the zeros.
    pub restricted: DMatrix<f64>,
    /// `||(I - V* V*^T)(A + B F) V*||_F / ||A||_F`: how invariant `V*` came out.
    pub invariance_residual: f64,
    /// Number of recursion steps until `V_k` stopped shrinking.
    pub iterations: usize,
}

/// Transmission zeros with [`DEFAULT_ZERO_TOL`].
pub fn transmission_zeros(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
) -> NumResult<ZerosReport> {
    transmission_zeros_with_tol(a, b, c, DEFAULT_ZERO_TOL)
}

/// Transmission zeros with an explicit relative rank tolerance.
pub fn transmission_zeros_with_tol(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    tol: f64,
) -> NumResult<ZerosReport> {
    let n = validate::square_nonempty("A (zeros)", a)?;
    validate::rows("B (zeros)", b, n)?;
    validate::cols("C (zeros)", c, n)?;
    let (m, p) = (b.ncols(), c.nrows());
    if m == 0 {
        return Err(NumericError::Empty {
            what: "B (zeros)",
            rows: n,
            cols: 0,
        });
    }
    if !(tol.is_finite() && tol >= 0.0) {
        return Err(InputFault::NonFinite {
            what: "zero tolerance (must be finite and >= 0)",
            row: 0,
            col: 0,
            value: tol,
        }
        .into());
    }
    if p < m {
        return Err(NumericError::RankDeficient {
            what: "C B (zeros need p >= m: a wide system has no left inverse)",
            rows: p,
            cols: m,
            rank: p,
            required: m,
            sigma: 0.0,
            tol: 0.0,
        });
    }
    let cb = c * b;
    let cb_rep = subspace::rank_report(&cb, None)?;
    if cb_rep.rank < m {
        return Err(NumericError::RankDeficient {
            what: "C B (zeros need full column rank)",
            rows: p,
            cols: m,
            rank: cb_rep.rank,
            required: m,
            sigma: cb_rep.singular_values[m - 1],
            tol: cb_rep.tol,
        });
    }

    let a_norm = subspace::singular_values(a)?[0];
    let c_norm = subspace::singular_values(c)?[0];
    let a_tol = tol * a_norm.max(f64::MIN_POSITIVE);
    let b_norm = subspace::singular_values(b)?[0];

    // V_0 = ker C.
    let mut v = subspace::right_annihilator_with_tol(c, tol * c_norm)?;
    let mut iterations = 0;
    while v.ncols() > 0 {
        iterations += 1;
        // L: orthonormal rows spanning the complement of V_k + im B. A x in V_k + im B iff
        // L A x = 0, so V_{k+1} = V_k ker(L A V_k).
        let mut vb = DMatrix::zeros(n, v.ncols() + m);
        vb.columns_mut(0, v.ncols()).copy_from(&v);
        vb.columns_mut(v.ncols(), m).copy_from(b);
        // [V, B] mixes an orthonormal block and B: decide its rank relative to B's own scale so
        // that a small but genuine input direction is not discarded.
        let w = subspace::range_basis_with_tol(&vb, tol * b_norm.min(1.0))?;
        let l = subspace::left_annihilator(&w)?;
        if l.nrows() == 0 {
            break;
        }
        let lav = &l * a * &v;
        let xi = subspace::right_annihilator_with_tol(&lav, a_tol)?;
        if xi.ncols() == v.ncols() {
            break;
        }
        v = &v * xi;
        // Products of orthonormal matrices drift from orthonormality only by rounding, but
        // restore it so the next rank decisions start clean.
        if v.ncols() > 0 {
            v = subspace::range_basis(&v)?;
        }
    }

    let d = v.ncols();
    if d == 0 {
        return Ok(ZerosReport {
            zeros: Vec::new(),
            v_star: v,
            friend: DMatrix::zeros(m, n),
            restricted: DMatrix::zeros(0, 0),
            invariance_residual: 0.0,
            iterations,
        });
    }
    // (A + B F) V* ⊆ V*  <=>  L (A V* + B G) = 0 with G = F V*, L the left annihilator of V*.
    let l = subspace::left_annihilator(&v)?;
    let lb = &l * b;
    let g = -inverses::left_inverse(&lb)? * (&l * a * &v);
    let friend = &g * v.transpose();
    let acl_v = a * &v + b * &g;
    let restricted = v.transpose() * &acl_v;
    let leak = &acl_v - &v * &restricted;
    let invariance_residual = leak.norm() / a.norm().max(f64::MIN_POSITIVE);
    let zeros = eig::eigenvalues(&restricted)?;
    Ok(ZerosReport {
        zeros,
        v_star: v,
        friend,
        restricted,
        invariance_residual,
        iterations,
    })
}

/// Smallest singular value of the Rosenbrock matrix `[A - z I, B; C, 0]` divided by its largest:
/// ~0 at a transmission zero. Independent of the subspace recursion, so it serves as a check.
pub fn rosenbrock_rank_gap(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    z: Complex<f64>,
) -> NumResult<f64> {
    let n = validate::square_nonempty("A (Rosenbrock)", a)?;
    validate::rows("B (Rosenbrock)", b, n)?;
    validate::cols("C (Rosenbrock)", c, n)?;
    let (m, p) = (b.ncols(), c.nrows());
    let mut r = DMatrix::<Complex<f64>>::zeros(n + p, n + m);
    for i in 0..n {
        for j in 0..n {
            r[(i, j)] = Complex::new(a[(i, j)], 0.0);
        }
        r[(i, i)] -= z;
        for j in 0..m {
            r[(i, n + j)] = Complex::new(b[(i, j)], 0.0);
        }
    }
    for i in 0..p {
        for j in 0..n {
            r[(n + i, j)] = Complex::new(c[(i, j)], 0.0);
        }
    }
    let (rows, cols) = r.shape();
    let s = super::svd::complex_singular_values(&r)?;
    let k = rows.min(cols);
    Ok(s[k - 1] / s[0])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::numeric::test_util::Rng;

    fn m(r: usize, c: usize, v: &[f64]) -> DMatrix<f64> {
        DMatrix::from_row_slice(r, c, v)
    }

    /// (2.4) with D_pz = 0: A = [A_p 0; -C_pz 0], B = [B_p; 0], C = [C_p 0; 0 I].
    fn augment(
        ap: &DMatrix<f64>,
        bp: &DMatrix<f64>,
        cp: &DMatrix<f64>,
        cpz: &DMatrix<f64>,
    ) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        let (np, ne, mm, l) = (ap.nrows(), cpz.nrows(), bp.ncols(), cp.nrows());
        let n = np + ne;
        let mut a = DMatrix::zeros(n, n);
        a.view_mut((0, 0), (np, np)).copy_from(ap);
        a.view_mut((np, 0), (ne, np)).copy_from(&(-cpz));
        let mut b = DMatrix::zeros(n, mm);
        b.view_mut((0, 0), (np, mm)).copy_from(bp);
        let mut c = DMatrix::zeros(l + ne, n);
        c.view_mut((0, 0), (l, np)).copy_from(cp);
        c.view_mut((l, np), (ne, ne))
            .copy_from(&DMatrix::identity(ne, ne));
        (a, b, c)
    }

    fn check(
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        c: &DMatrix<f64>,
        want: &[f64],
        rel: f64,
    ) -> Vec<Complex<f64>> {
        let rep = transmission_zeros(a, b, c).unwrap();
        assert_eq!(rep.zeros.len(), want.len(), "zeros {:?}", rep.zeros);
        for (z, w) in rep.zeros.iter().zip(want) {
            assert!(
                (z.re - w).abs() <= rel * w.abs() && z.im.abs() <= rel * w.abs(),
                "{z} vs {w}"
            );
            // Independent check: the Rosenbrock matrix loses rank there.
            assert!(rosenbrock_rank_gap(a, b, c, *z).unwrap() < 1e-12);
        }
        assert!(rep.invariance_residual < 1e-13);
        rep.zeros
    }

    #[test]
    fn pendulum_inner_loop_zero_is_minus_one() {
        let (a, b, c) = augment(
            &m(2, 2, &[-2.0, -1.0, -1.0, -1.0]),
            &m(2, 1, &[1.0, 1.0]),
            &m(1, 2, &[0.0, 1.0]),
            &m(1, 2, &[0.0, 1.0]),
        );
        let z = check(&a, &b, &c, &[-1.0], 1e-13);
        eprintln!("pendulum zero: {:?}", z);
    }

    #[test]
    fn b747_inner_loop_zero() {
        let v = 871.0;
        let (za, ma, mad, mq, mde, zde) = (-349.0, -1.65, -0.139, -0.401, -1.22, -18.6);
        let ap = m(2, 2, &[za / v, 1.0, ma + mad * za / v, mq + mad]);
        let bp = m(2, 1, &[zde / v, mde]);
        let cp = m(1, 2, &[0.0, 1.0]);
        let (a, b, c) = augment(&ap, &bp, &cp, &cp);
        // With C_p = C_pz = q, V* = span(alpha) and the zero is the alpha-equation's own pole
        // after cancelling q: z = A_p11 - A_p21 B_p1 / B_p2... in closed form
        // z = Z_a/v - (M_a + M_ad Z_a/v) (Z_de/v) / M_de.
        let closed = za / v - (ma + mad * za / v) * (zde / v) / mde;
        let zs = check(&a, &b, &c, &[closed], 1e-12);
        eprintln!("747 zero: {:?} (closed form {closed})", zs);
        assert!((zs[0].re + 0.37278).abs() < 5e-6);
    }

    #[test]
    fn ghv_longitudinal_zero() {
        let ap = m(2, 2, &[-0.2398, 1.0, 4.5689, -0.1189]);
        let bp = m(2, 1, &[-0.0001, -0.1856]);
        let cp = m(1, 2, &[0.0, 1.0]);
        let (a, b, c) = augment(&ap, &bp, &cp, &cp);
        let closed = -0.2398 - 4.5689 * (-0.0001) / (-0.1856);
        let zs = check(&a, &b, &c, &[closed], 1e-12);
        eprintln!("GHV longitudinal zero: {:?} (closed form {closed})", zs);
        assert!((zs[0].re + 0.24226).abs() < 5e-6);
    }

    #[test]
    fn ghv_lateral_zero() {
        let ap = m(
            3,
            3,
            &[
                -0.0697, -0.0104, -1.0, -1336.7, -2.026, -0.0075, 2.0689, -0.0015, -0.0531,
            ],
        );
        let bp = m(3, 2, &[0.0, 0.0002, -8.0424, 10.325, 0.0317, -0.2848]);
        let cp = m(2, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
        let cpz = m(1, 3, &[0.0, 0.0, 1.0]);
        let (a, b, c) = augment(&ap, &bp, &cp, &cpz);
        // Square 2x2 inner block on (p, r): V* = span(beta); the zero is
        // A_11 - A_1[2,3] B_[2,3]^{-1} B_1 (states beta, p, r; outputs p, r).
        let b23 = m(2, 2, &[-8.0424, 10.325, 0.0317, -0.2848]);
        let b1 = m(1, 2, &[0.0, 0.0002]);
        let closed = -0.0697 - (b1 * b23.try_inverse().unwrap()).dot(&m(1, 2, &[-1336.7, 2.0689]));
        let zs = check(&a, &b, &c, &[closed], 1e-10);
        eprintln!("GHV lateral zero: {:?} (closed form {closed})", zs);
        assert!((zs[0].re + 0.07232).abs() < 5e-6);
    }

    #[test]
    fn siso_zero_by_hand_and_an_unstable_zero() {
        // G(s) = (s + 3) / ((s + 1)(s + 2)) in controllable form: zero at -3.
        let a = m(2, 2, &[0.0, 1.0, -2.0, -3.0]);
        let b = m(2, 1, &[0.0, 1.0]);
        check(&a, &b, &m(1, 2, &[3.0, 1.0]), &[-3.0], 1e-14);
        // (s - 3) / ((s + 1)(s + 2)): non-minimum phase zero at +3.
        check(&a, &b, &m(1, 2, &[-3.0, 1.0]), &[3.0], 1e-14);
        // Relative degree 1 with a complex pair of zeros: (s^2 + 2s + 5)/((s+1)(s+2)(s+3)).
        let a3 = m(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -6.0, -11.0, -6.0]);
        let b3 = m(3, 1, &[0.0, 0.0, 1.0]);
        let rep = transmission_zeros(&a3, &b3, &m(1, 3, &[5.0, 2.0, 1.0])).unwrap();
        assert_eq!(rep.zeros.len(), 2);
        for (z, w) in rep
            .zeros
            .iter()
            .zip([Complex::new(-1.0, -2.0), Complex::new(-1.0, 2.0)])
        {
            assert!((z - w).norm() < 1e-13, "{z} vs {w}");
        }
    }

    #[test]
    fn tall_systems_with_planted_zeros() {
        // A generic square system has n - m zeros. Appending an output that is a combination of
        // the existing ones leaves them unchanged (a tall system with zeros); appending an
        // independent output generically removes them all. Every zero found is confirmed by the
        // Rosenbrock rank test, which does not share code with the subspace recursion.
        let mut rng = Rng::new(31);
        for _ in 0..30 {
            let n = rng.int(2, 7);
            let mm = rng.int(1, n.min(3));
            let a = rng.matrix(n, n) * 2.0;
            let b = rng.matrix(n, mm);
            let c = rng.matrix(mm, n);
            let sq = transmission_zeros(&a, &b, &c).unwrap();
            assert_eq!(
                sq.zeros.len(),
                n - mm,
                "square generic system has n - m zeros"
            );
            for z in &sq.zeros {
                assert!(
                    rosenbrock_rank_gap(&a, &b, &c, *z).unwrap() < 1e-9,
                    "zero {z}"
                );
            }
            // Redundant output: same zeros.
            let mix = rng.matrix(1, mm);
            let mut c2 = DMatrix::zeros(mm + 1, n);
            c2.rows_mut(0, mm).copy_from(&c);
            c2.rows_mut(mm, 1).copy_from(&(&mix * &c));
            let tall = transmission_zeros(&a, &b, &c2).unwrap();
            assert_eq!(tall.zeros.len(), sq.zeros.len());
            for (x, y) in tall.zeros.iter().zip(&sq.zeros) {
                assert!((x - y).norm() <= 1e-8 * (1.0 + y.norm()), "{x} vs {y}");
            }
            // Independent extra output: generically no zeros left.
            let mut c3 = c2.clone();
            c3.rows_mut(mm, 1).copy_from(&rng.matrix(1, n));
            let none = transmission_zeros(&a, &b, &c3).unwrap();
            assert!(none.zeros.is_empty(), "unexpected zeros {:?}", none.zeros);
            assert_eq!(none.v_star.ncols(), 0);
        }
    }

    #[test]
    fn cb_rank_deficiency_is_an_error() {
        // Relative degree 2: C B = 0.
        let a = m(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = m(2, 1, &[0.0, 1.0]);
        let c = m(1, 2, &[1.0, 0.0]);
        assert!(matches!(
            transmission_zeros(&a, &b, &c),
            Err(NumericError::RankDeficient {
                rank: 0,
                required: 1,
                ..
            })
        ));
        // Wide system.
        let b2 = m(2, 2, &[1.0, 0.0, 0.0, 1.0]);
        assert!(matches!(
            transmission_zeros(&a, &b2, &c),
            Err(NumericError::RankDeficient { .. })
        ));
        let mut an = a.clone();
        an[(0, 0)] = f64::NAN;
        assert!(matches!(
            transmission_zeros(&an, &b, &c),
            Err(NumericError::Input(InputFault::NonFinite { .. }))
        ));
        assert!(matches!(
            transmission_zeros(&a, &b, &m(1, 3, &[1.0, 0.0, 0.0])),
            Err(NumericError::Input(InputFault::DimensionMismatch { .. }))
        ));
    }
}
