//! Controllability, observability, stabilisability and detectability.
//!
//! The Popov-Belevitch-Hautus test looks at each eigenvalue `lambda` of `A` and asks whether
//! `[A - lambda I, B]` keeps full row rank; unlike the rank of the Kalman matrix it names the
//! offending mode and measures how close it is to being lost (`sigma_min`), which is what a
//! designer needs to see. Ranks are decided relative to `sigma_max` of the matrix tested.
//!
//! Default relative tolerance [`DEFAULT_STRUCTURE_TOL`] = 1e-10: rounding in the eigenvalue and
//! the SVD leaves `sigma_min / sigma_max` near 1e-15 for an exactly uncontrollable simple mode,
//! while the weakest genuine coupling in the thesis's plants (GHV lateral, a 2e-4 entry of B next
//! to a 1336.7 entry of A) gives about 1e-7. Defective eigenvalues are computed with errors near
//! `sqrt(eps) ||A||`; for those pass an explicit, looser tolerance.

use nalgebra::{Complex, DMatrix};

use super::eig;
use super::error::{InputFault, NumResult};
use super::subspace;
use super::validate;

/// Default relative rank tolerance for structural tests (see the module docs).
pub const DEFAULT_STRUCTURE_TOL: f64 = 1e-10;

/// PBH data for one eigenvalue.
#[derive(Debug, Clone, PartialEq)]
pub struct PbhMode {
    pub eigenvalue: Complex<f64>,
    /// Smallest singular value of `[A - lambda I, B]` (or of `[A - lambda I; C]`).
    pub sigma_min: f64,
    /// Largest singular value of the same matrix.
    pub sigma_max: f64,
    /// `sigma_min <= tol * sigma_max`.
    pub rank_deficient: bool,
}

/// Outcome of a PBH test.
#[derive(Debug, Clone, PartialEq)]
pub struct PbhReport {
    /// The property holds (no tested mode is rank deficient).
    pub holds: bool,
    /// Relative tolerance used.
    pub tol: f64,
    /// Every tested eigenvalue (one of each conjugate pair), in [`eig::eigenvalues`] order.
    pub modes: Vec<PbhMode>,
}

impl PbhReport {
    /// The tested mode with the smallest `sigma_min / sigma_max` (the closest to losing rank).
    pub fn weakest(&self) -> Option<&PbhMode> {
        self.modes.iter().min_by(|x, y| {
            let rx = x.sigma_min / x.sigma_max.max(f64::MIN_POSITIVE);
            let ry = y.sigma_min / y.sigma_max.max(f64::MIN_POSITIVE);
            rx.total_cmp(&ry)
        })
    }

    /// Modes that fail the test.
    pub fn failing(&self) -> impl Iterator<Item = &PbhMode> {
        self.modes.iter().filter(|m| m.rank_deficient)
    }
}

/// Which eigenvalues a PBH test inspects.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Modes {
    All,
    /// Closed right half-plane (with a rounding allowance): stabilisability/detectability.
    Unstable,
}

fn check_tol(tol: f64) -> NumResult<f64> {
    if tol.is_finite() && tol >= 0.0 {
        Ok(tol)
    } else {
        Err(InputFault::NonFinite {
            what: "structure tolerance (must be finite and >= 0)",
            row: 0,
            col: 0,
            value: tol,
        }
        .into())
    }
}

/// A mode counts as "not stable" for stabilisability if `Re lambda >= -1e-10 (1 + |lambda|)`: an
/// integrator computed at -1e-17 must be tested, a slow but clearly stable mode must not.
fn counts_as_unstable(l: &Complex<f64>) -> bool {
    l.re >= -1e-10 * (1.0 + l.norm())
}

fn pbh(a: &DMatrix<f64>, b: &DMatrix<f64>, tol: f64, which: Modes) -> NumResult<PbhReport> {
    let n = validate::square("A (PBH)", a)?;
    validate::rows("B (PBH)", b, n)?;
    let tol = check_tol(tol)?;
    let m = b.ncols();
    let mut modes = Vec::new();
    for l in eig::eigenvalues(a)? {
        if l.im < 0.0 || (which == Modes::Unstable && !counts_as_unstable(&l)) {
            continue;
        }
        let mut w = DMatrix::<Complex<f64>>::zeros(n, n + m);
        for i in 0..n {
            for j in 0..n {
                w[(i, j)] = Complex::new(a[(i, j)], 0.0);
            }
            w[(i, i)] -= l;
            for j in 0..m {
                w[(i, n + j)] = Complex::new(b[(i, j)], 0.0);
            }
        }
        let s = super::svd::complex_singular_values(&w)?;
        let sigma_max = s[0];
        let sigma_min = s[n - 1];
        modes.push(PbhMode {
            eigenvalue: l,
            sigma_min,
            sigma_max,
            rank_deficient: sigma_min <= tol * sigma_max,
        });
    }
    Ok(PbhReport {
        holds: !modes.iter().any(|m| m.rank_deficient),
        tol,
        modes,
    })
}

/// PBH controllability of `(A, B)` with [`DEFAULT_STRUCTURE_TOL`].
pub fn controllability_pbh(a: &DMatrix<f64>, b: &DMatrix<f64>) -> NumResult<PbhReport> {
    pbh(a, b, DEFAULT_STRUCTURE_TOL, Modes::All)
}

/// PBH controllability with an explicit relative tolerance.
pub fn controllability_pbh_with_tol(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    tol: f64,
) -> NumResult<PbhReport> {
    pbh(a, b, tol, Modes::All)
}

/// PBH stabilisability of `(A, B)`: only modes with `Re lambda >= 0` (to rounding) are tested.
pub fn stabilisability_pbh(a: &DMatrix<f64>, b: &DMatrix<f64>) -> NumResult<PbhReport> {
    pbh(a, b, DEFAULT_STRUCTURE_TOL, Modes::Unstable)
}

/// PBH stabilisability with an explicit relative tolerance.
pub fn stabilisability_pbh_with_tol(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    tol: f64,
) -> NumResult<PbhReport> {
    pbh(a, b, tol, Modes::Unstable)
}

/// PBH observability of `(C, A)` (tests `[A - lambda I; C]` through the dual `(A^T, C^T)`).
pub fn observability_pbh(a: &DMatrix<f64>, c: &DMatrix<f64>) -> NumResult<PbhReport> {
    observability_pbh_with_tol(a, c, DEFAULT_STRUCTURE_TOL)
}

/// PBH observability with an explicit relative tolerance.
pub fn observability_pbh_with_tol(
    a: &DMatrix<f64>,
    c: &DMatrix<f64>,
    tol: f64,
) -> NumResult<PbhReport> {
    let n = validate::square("A (PBH)", a)?;
    validate::cols("C (PBH)", c, n)?;
    pbh(&a.transpose(), &c.transpose(), tol, Modes::All)
}

/// PBH detectability of `(C, A)`.
pub fn detectability_pbh(a: &DMatrix<f64>, c: &DMatrix<f64>) -> NumResult<PbhReport> {
    detectability_pbh_with_tol(a, c, DEFAULT_STRUCTURE_TOL)
}

/// PBH detectability with an explicit relative tolerance.
pub fn detectability_pbh_with_tol(
    a: &DMatrix<f64>,
    c: &DMatrix<f64>,
    tol: f64,
) -> NumResult<PbhReport> {
    let n = validate::square("A (PBH)", a)?;
    validate::cols("C (PBH)", c, n)?;
    pbh(&a.transpose(), &c.transpose(), tol, Modes::Unstable)
}

/// Dimension of the controllable subspace of `(A, B)` with [`DEFAULT_STRUCTURE_TOL`].
///
/// Computed as an orthonormal Krylov sequence `im B + A im B + ...` with re-orthogonalisation and
/// an SVD rank decision at each step, never as the rank of `[B, AB, ..., A^{n-1} B]`, whose columns
/// grow like `||A||^k` and drown the small directions in rounding.
pub fn controllability_rank(a: &DMatrix<f64>, b: &DMatrix<f64>) -> NumResult<usize> {
    controllability_rank_with_tol(a, b, DEFAULT_STRUCTURE_TOL)
}

/// [`controllability_rank`] with an explicit relative tolerance: a new direction counts when its
/// singular value exceeds `tol * ||A||_2` (and `tol * ||B||_2` for the directions of `im B`).
pub fn controllability_rank_with_tol(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    tol: f64,
) -> NumResult<usize> {
    let n = validate::square("A (controllability)", a)?;
    validate::rows("B (controllability)", b, n)?;
    let tol = check_tol(tol)?;
    if n == 0 || b.ncols() == 0 {
        return Ok(0);
    }
    let b_norm = subspace::singular_values(b)?[0];
    if b_norm == 0.0 {
        return Ok(0);
    }
    let a_norm = subspace::singular_values(a)?[0];
    let mut v = subspace::range_basis_with_tol(b, tol * b_norm)?;
    let mut frontier = v.clone();
    while v.ncols() < n && frontier.ncols() > 0 && a_norm > 0.0 {
        let mut z = a * &frontier;
        for _ in 0..2 {
            z -= &v * (v.transpose() * &z);
        }
        let y = subspace::range_basis_with_tol(&z, tol * a_norm)?;
        if y.ncols() == 0 {
            break;
        }
        // y is orthonormal and (to rounding) orthogonal to v; clean once more and re-orthonormalise.
        let y = y.clone() - &v * (v.transpose() * &y);
        let y = subspace::range_basis(&y)?;
        let k = v.ncols();
        let add = y.ncols().min(n - k);
        let mut nv = DMatrix::zeros(n, k + add);
        nv.columns_mut(0, k).copy_from(&v);
        nv.columns_mut(k, add).copy_from(&y.columns(0, add));
        v = nv;
        frontier = y.columns(0, add).into_owned();
    }
    Ok(v.ncols())
}

/// Dimension of the observable subspace of `(C, A)` (dual of [`controllability_rank`]).
pub fn observability_rank(a: &DMatrix<f64>, c: &DMatrix<f64>) -> NumResult<usize> {
    observability_rank_with_tol(a, c, DEFAULT_STRUCTURE_TOL)
}

/// [`observability_rank`] with an explicit relative tolerance.
pub fn observability_rank_with_tol(
    a: &DMatrix<f64>,
    c: &DMatrix<f64>,
    tol: f64,
) -> NumResult<usize> {
    let n = validate::square("A (observability)", a)?;
    validate::cols("C (observability)", c, n)?;
    controllability_rank_with_tol(&a.transpose(), &c.transpose(), tol)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::numeric::test_util::Rng;
    use crate::numeric::NumericError;

    fn m(r: usize, c: usize, v: &[f64]) -> DMatrix<f64> {
        DMatrix::from_row_slice(r, c, v)
    }

    #[test]
    fn uncontrollable_mode_is_named_with_its_singular_value() {
        // Mode 2 is decoupled from the input.
        let a = m(2, 2, &[-1.0, 0.0, 0.0, 2.0]);
        let b = m(2, 1, &[1.0, 0.0]);
        let r = controllability_pbh(&a, &b).unwrap();
        assert!(!r.holds);
        let bad: Vec<_> = r.failing().collect();
        assert_eq!(bad.len(), 1);
        assert!((bad[0].eigenvalue.re - 2.0).abs() < 1e-14);
        assert!(bad[0].sigma_min < 1e-14);
        assert!(!stabilisability_pbh(&a, &b).unwrap().holds);
        assert_eq!(controllability_rank(&a, &b).unwrap(), 1);
        // The same with a stable uncontrollable mode: not controllable, but stabilisable.
        let a2 = m(2, 2, &[1.0, 0.0, 0.0, -2.0]);
        assert!(!controllability_pbh(&a2, &b).unwrap().holds);
        assert!(stabilisability_pbh(&a2, &b).unwrap().holds);
    }

    #[test]
    fn rotated_random_systems_keep_their_structure() {
        // Build (A, B) with a known uncontrollable block, hide it by a random orthogonal
        // similarity, and check that both the PBH test and the Krylov rank find it.
        let mut rng = Rng::new(21);
        for _ in 0..30 {
            let nc = rng.int(1, 6);
            let nu = rng.int(0, 3);
            let n = nc + nu;
            let mm = rng.int(1, 3);
            let mut a = DMatrix::zeros(n, n);
            a.view_mut((0, 0), (nc, nc)).copy_from(&rng.matrix(nc, nc));
            a.view_mut((0, nc), (nc, nu)).copy_from(&rng.matrix(nc, nu));
            // Distinct uncontrollable eigenvalues well away from the controllable ones.
            for i in 0..nu {
                a[(nc + i, nc + i)] = -3.0 - i as f64;
            }
            let mut b = DMatrix::zeros(n, mm);
            b.view_mut((0, 0), (nc, mm)).copy_from(&rng.matrix(nc, mm));
            let t = rng.orthogonal(n);
            let at = t.transpose() * &a * &t;
            let bt = t.transpose() * &b;
            assert_eq!(controllability_rank(&at, &bt).unwrap(), nc);
            let r = controllability_pbh(&at, &bt).unwrap();
            assert_eq!(r.failing().count(), nu);
            assert_eq!(r.holds, nu == 0);
            assert!(stabilisability_pbh(&at, &bt).unwrap().holds);
            // Duality.
            assert_eq!(
                observability_rank(&at.transpose(), &bt.transpose()).unwrap(),
                nc
            );
            assert!(
                detectability_pbh(&at.transpose(), &bt.transpose())
                    .unwrap()
                    .holds
            );
        }
    }

    #[test]
    fn ghv_lateral_is_controllable_despite_its_scaling() {
        let a = m(
            3,
            3,
            &[
                -0.0697, -0.0104, -1.0, -1336.7, -2.026, -0.0075, 2.0689, -0.0015, -0.0531,
            ],
        );
        let b = m(3, 2, &[0.0, 0.0002, -8.0424, 10.325, 0.0317, -0.2848]);
        let r = controllability_pbh(&a, &b).unwrap();
        assert!(r.holds, "{r:?}");
        assert_eq!(controllability_rank(&a, &b).unwrap(), 3);
        let c = m(2, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
        assert!(observability_pbh(&a, &c).unwrap().holds);
        assert_eq!(observability_rank(&a, &c).unwrap(), 3);
    }

    #[test]
    fn double_integrator_is_controllable_and_observable_from_position() {
        let a = m(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = m(2, 1, &[0.0, 1.0]);
        assert!(controllability_pbh(&a, &b).unwrap().holds);
        assert_eq!(controllability_rank(&a, &b).unwrap(), 2);
        let c_pos = m(1, 2, &[1.0, 0.0]);
        let c_vel = m(1, 2, &[0.0, 1.0]);
        assert!(observability_pbh(&a, &c_pos).unwrap().holds);
        assert_eq!(observability_rank(&a, &c_vel).unwrap(), 1);
        assert!(!detectability_pbh(&a, &c_vel).unwrap().holds);
    }

    #[test]
    fn bad_inputs_are_errors() {
        let a = DMatrix::<f64>::identity(2, 2);
        assert!(matches!(
            controllability_pbh(&a, &DMatrix::zeros(3, 1)),
            Err(NumericError::Input(InputFault::DimensionMismatch { .. }))
        ));
        assert!(matches!(
            controllability_pbh(&DMatrix::zeros(2, 1), &DMatrix::zeros(2, 1)),
            Err(NumericError::NotSquare { .. })
        ));
        let mut b = DMatrix::zeros(2, 1);
        b[(1, 0)] = f64::NAN;
        assert!(matches!(
            controllability_rank(&a, &b),
            Err(NumericError::Input(InputFault::NonFinite { .. }))
        ));
        assert!(controllability_pbh_with_tol(&a, &DMatrix::zeros(2, 1), -1.0).is_err());
    }
}
