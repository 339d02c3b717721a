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
//!
//! # Cost: one Hessenberg form, not one SVD per eigenvalue
//! A dense SVD of `[A - lambda I, B]` per eigenvalue is `O(n^3)` each and `O(n^4)` in all (with
//! the former Jacobi SVD a 200-state plant spent minutes here). Instead:
//! 1. once, faer's orthogonal Hessenberg form `A = Q H Q^T` and `B~ = Q^T B` (`O(n^3)`); since
//!    `Q^T [A - lambda I, B] diag(Q, I) = [H - lambda I, B~]`, the singular values are the same
//!    for every `lambda`;
//! 2. per eigenvalue, `n - 1` Givens rotations from the right make `H - lambda I` upper
//!    triangular (an RQ step on a Hessenberg matrix, `O(n^2)`), and `n` more per column of `B~`
//!    fold `B~` into it (`O(n^2 m)`): `[H - lambda I, B~] Z = [R, 0]` with `Z` unitary, so
//!    `sigma(R) = sigma([A - lambda I, B])` to rounding (every step is orthogonal);
//! 3. `sigma_max(R)` and `sigma_min(R) = 1 / sigma_max(R^{-1})` by Lanczos on `R^* R` and on
//!    `R^{-1} R^{-*}` (matrix-vector products and triangular solves, `O(n^2)` a step, full
//!    reorthogonalisation), each stopped on the Ritz value's own residual bound (relative
//!    `1e-13`, below anything a report prints or a tolerance decides); a Lanczos run that has not
//!    met it in [`LANCZOS_MAX_STEPS`] steps hands over to faer's dense SVD of `R`. Below
//!    [`LANCZOS_MIN_ORDER`] states the dense SVD of `R` is used directly: it is cheap there, and
//!    the thesis's plants keep bit-for-bit the decomposition they were designed with.
//!
//! The former per-eigenvalue SVD is kept as a test-only oracle, and the tests compare the two.

use nalgebra::{Complex, DMatrix};

use super::eig;
use super::error::{InputFault, NumResult};
use super::faer_bridge;
use super::subspace;
use super::svd;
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
    pbh_with(a, b, tol, which, LANCZOS_MIN_ORDER)
}

/// Orders from which the per-eigenvalue singular values come from Lanczos rather than from a
/// dense SVD of the reduced triangle (see the module docs).
pub const LANCZOS_MIN_ORDER: usize = 32;

/// Lanczos steps before the dense SVD of the reduced triangle takes over.
pub const LANCZOS_MAX_STEPS: usize = 60;

/// The PBH test on the Hessenberg form, with the Lanczos threshold explicit (the tests lower it
/// to compare Lanczos with the dense SVD on small systems).
fn pbh_with(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    tol: f64,
    which: Modes,
    lanczos_from: usize,
) -> NumResult<PbhReport> {
    let n = validate::square("A (PBH)", a)?;
    validate::rows("B (PBH)", b, n)?;
    let tol = check_tol(tol)?;
    let mut modes = Vec::new();
    // The Hessenberg form, computed when the first mode is tested.
    let mut reduced: Option<(DMatrix<f64>, DMatrix<f64>)> = None;
    for l in eig::eigenvalues(a)? {
        if l.im < 0.0 || (which == Modes::Unstable && !counts_as_unstable(&l)) {
            continue;
        }
        if reduced.is_none() {
            validate::finite("B (PBH)", b)?;
            let (h, q) = faer_bridge::hessenberg(a);
            let bt = q.transpose() * b;
            reduced = Some((h, bt));
        }
        let Some((h, bt)) = reduced.as_ref() else {
            unreachable!("reduced above")
        };
        let r = reduce(h, bt, l);
        let (sigma_min, sigma_max) = extreme_singular_values(&r, n, n >= lanczos_from)?;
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

type C64 = Complex<f64>;

/// A 2x2 unitary `[[c, conj(s)], [-s, c]]` (`c` real) acting on a pair of columns `(p, q)`:
/// `p <- c p - s q`, `q <- conj(s) p + c q`.
#[derive(Clone, Copy)]
struct Givens {
    c: f64,
    s: C64,
}

impl Givens {
    /// The rotation that makes the row pair `[x, y]` into `[0, rho]`.
    fn zeroing_first(x: C64, y: C64) -> Givens {
        let (ax, ay) = (x.norm(), y.norm());
        if ax == 0.0 {
            return Givens {
                c: 1.0,
                s: C64::new(0.0, 0.0),
            };
        }
        let rho = ax.hypot(ay);
        if ay == 0.0 {
            return Givens { c: 0.0, s: x / ax };
        }
        // c x - s y = 0 with c = |y| / rho, s = c x / y.
        let c = ay / rho;
        Givens {
            c,
            s: x * y.conj() / (ay * rho),
        }
    }

    /// The rotation that makes the row pair `[x, y]` into `[rho, 0]` (roles swapped: applied as
    /// `apply(q, p)`, i.e. with `y` in the first slot).
    fn zeroing_second(x: C64, y: C64) -> Givens {
        Givens::zeroing_first(y, x)
    }

    /// Apply to rows `0..rows` of the column pair `(p, q)` of a column-major `n x *` buffer.
    fn apply(self, m: &mut [C64], n: usize, p: usize, q: usize, rows: usize) {
        for i in 0..rows {
            let (x, y) = (m[p * n + i], m[q * n + i]);
            m[p * n + i] = x * self.c - self.s * y;
            m[q * n + i] = self.s.conj() * x + y * self.c;
        }
    }
}

/// `[H - lambda I, B~] Z = [R, 0]` by Givens rotations: returns `R` (upper triangular, `n x n`,
/// column-major) whose singular values are those of `[A - lambda I, B]`.
fn reduce(h: &DMatrix<f64>, bt: &DMatrix<f64>, l: C64) -> Vec<C64> {
    let n = h.nrows();
    let m = bt.ncols();
    // n columns of H - lambda I, then m columns of B~.
    let mut w = vec![C64::new(0.0, 0.0); n * (n + m)];
    for j in 0..n {
        for i in 0..n.min(j + 2) {
            w[j * n + i] = C64::new(h[(i, j)], 0.0);
        }
        w[j * n + j] -= l;
    }
    for j in 0..m {
        for i in 0..n {
            w[(n + j) * n + i] = C64::new(bt[(i, j)], 0.0);
        }
    }
    // RQ of the Hessenberg block, bottom row first: rows below i are already zero in columns
    // i - 1 and i, so each rotation touches rows 0..=i only.
    for i in (1..n).rev() {
        let g = Givens::zeroing_first(w[(i - 1) * n + i], w[i * n + i]);
        g.apply(&mut w, n, i - 1, i, i + 1);
        w[(i - 1) * n + i] = C64::new(0.0, 0.0);
    }
    // Fold each column of B~ into the triangle, bottom entry first: column j of R and the folded
    // column are both zero below row j at that point.
    for k in 0..m {
        let col = n + k;
        for j in (0..n).rev() {
            let g = Givens::zeroing_second(w[j * n + j], w[col * n + j]);
            g.apply(&mut w, n, col, j, j + 1);
            w[col * n + j] = C64::new(0.0, 0.0);
        }
    }
    w.truncate(n * n);
    w
}

/// `(sigma_min, sigma_max)` of the upper triangular `R` (column-major, `n x n`).
fn extreme_singular_values(r: &[C64], n: usize, lanczos: bool) -> NumResult<(f64, f64)> {
    if n == 0 {
        return Ok((0.0, 0.0));
    }
    let amax = r.iter().fold(0.0f64, |a, z| a.max(z.norm()));
    if amax == 0.0 {
        return Ok((0.0, 0.0));
    }
    if lanczos {
        let rs: Vec<C64> = r.iter().map(|z| z / amax).collect();
        let top = lanczos_largest(
            n,
            |x, y| upper_mul(&rs, n, x, y),
            |x, y| upper_adj_mul(&rs, n, x, y),
        );
        // sigma_min <= min |r_ii|: an exactly zero pivot is an exactly singular R.
        let pivot = (0..n)
            .map(|i| rs[i * n + i].norm())
            .fold(f64::INFINITY, f64::min);
        let bottom = if pivot == 0.0 {
            Some(0.0)
        } else {
            lanczos_largest(
                n,
                |x, y| upper_solve(&rs, n, x, y),
                |x, y| upper_adj_solve(&rs, n, x, y),
            )
            .map(|inv| {
                if inv.is_finite() && inv > 0.0 {
                    1.0 / inv
                } else {
                    f64::NAN
                }
            })
            .filter(|s| s.is_finite())
        };
        if let (Some(top), Some(bottom)) = (top, bottom) {
            return Ok((bottom * amax, top * amax));
        }
    }
    let mut dense = DMatrix::<C64>::zeros(n, n);
    for j in 0..n {
        for i in 0..=j {
            dense[(i, j)] = r[j * n + i];
        }
    }
    let s = svd::complex_singular_values(&dense)?;
    Ok((s[n - 1], s[0]))
}

/// `y = R x`, `R` upper triangular column-major.
fn upper_mul(r: &[C64], n: usize, x: &[C64], y: &mut [C64]) {
    y.iter_mut().for_each(|v| *v = C64::new(0.0, 0.0));
    for j in 0..n {
        let xj = x[j];
        for i in 0..=j {
            y[i] += r[j * n + i] * xj;
        }
    }
}

/// `y = R^* x`.
fn upper_adj_mul(r: &[C64], n: usize, x: &[C64], y: &mut [C64]) {
    for j in 0..n {
        let mut acc = C64::new(0.0, 0.0);
        for i in 0..=j {
            acc += r[j * n + i].conj() * x[i];
        }
        y[j] = acc;
    }
}

/// `y = R^{-1} x` (back substitution, column oriented).
fn upper_solve(r: &[C64], n: usize, x: &[C64], y: &mut [C64]) {
    y.copy_from_slice(x);
    for j in (0..n).rev() {
        y[j] /= r[j * n + j];
        let yj = y[j];
        for i in 0..j {
            y[i] -= r[j * n + i] * yj;
        }
    }
}

/// `y = R^{-*} x` (forward substitution with the lower triangular `R^*`).
fn upper_adj_solve(r: &[C64], n: usize, x: &[C64], y: &mut [C64]) {
    for j in 0..n {
        let mut acc = x[j];
        for i in 0..j {
            acc -= r[j * n + i].conj() * y[i];
        }
        y[j] = acc / r[j * n + j].conj();
    }
}

fn dot(x: &[C64], y: &[C64]) -> C64 {
    x.iter().zip(y).map(|(a, b)| a.conj() * b).sum()
}

fn norm(x: &[C64]) -> f64 {
    x.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt()
}

/// Largest singular value of the operator `T` (`t(x, y)`: `y = T x`; `t_adj`: `y = T^* x`) by
/// Lanczos on `T^* T` with full reorthogonalisation. Returns `None` when the residual bound of
/// the top Ritz value has not reached `1e-13` relative within [`LANCZOS_MAX_STEPS`] steps, or on
/// non-finite arithmetic (the caller then uses a dense SVD).
fn lanczos_largest(
    n: usize,
    t: impl Fn(&[C64], &mut [C64]),
    t_adj: impl Fn(&[C64], &mut [C64]),
) -> Option<f64> {
    const REL: f64 = 1e-13;
    let steps = LANCZOS_MAX_STEPS.min(n);
    // A fixed start with every component nonzero and no structure (deterministic reports).
    let mut v: Vec<C64> = (0..n)
        .map(|i| {
            let x = ((i as f64 + 1.0) * 0.618_033_988_749_895).fract();
            C64::new(0.5 + x, 0.25 - 0.5 * x)
        })
        .collect();
    let nv = norm(&v);
    v.iter_mut().for_each(|z| *z /= nv);
    let mut basis: Vec<Vec<C64>> = Vec::with_capacity(steps + 1);
    let (mut alpha, mut beta) = (Vec::<f64>::new(), Vec::<f64>::new());
    let mut tmp = vec![C64::new(0.0, 0.0); n];
    let mut w = vec![C64::new(0.0, 0.0); n];
    for k in 0..steps {
        basis.push(v.clone());
        t(&v, &mut tmp);
        t_adj(&tmp, &mut w);
        let a = dot(&v, &w).re;
        if !a.is_finite() {
            return None;
        }
        alpha.push(a);
        // Full reorthogonalisation, twice (classical Gram-Schmidt with a second pass).
        for _ in 0..2 {
            for q in &basis {
                let c = dot(q, &w);
                w.iter_mut().zip(q).for_each(|(wi, qi)| *wi -= c * qi);
            }
        }
        let b = norm(&w);
        if !b.is_finite() {
            return None;
        }
        // Ritz values of the tridiagonal so far (every few steps, and at the end).
        let last = k + 1 == steps;
        let exhausted = b <= f64::EPSILON * alpha.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        if last || exhausted || (k + 1) % 4 == 0 {
            let dim = k + 1;
            let tri = DMatrix::from_fn(dim, dim, |i, j| {
                if i == j {
                    alpha[i]
                } else if i == j + 1 {
                    beta[j]
                } else if j == i + 1 {
                    beta[i]
                } else {
                    0.0
                }
            });
            let e = nalgebra::SymmetricEigen::try_new(tri, f64::EPSILON, 1000 + 100 * dim)?;
            let (imax, theta) = e
                .eigenvalues
                .iter()
                .copied()
                .enumerate()
                .max_by(|x, y| x.1.total_cmp(&y.1))?;
            let residual = b * e.eigenvectors[(dim - 1, imax)].abs();
            if theta > 0.0 && (exhausted || residual <= REL * theta) {
                return Some(theta.sqrt());
            }
            if theta <= 0.0 && exhausted {
                return Some(0.0);
            }
        }
        if exhausted {
            return None;
        }
        beta.push(b);
        v = w.iter().map(|z| z / b).collect();
    }
    None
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

/// The former PBH test, kept as the tests' oracle: one dense SVD of `[A - lambda I, B]` per
/// eigenvalue (with the former Jacobi SVD, through the real embedding of the complex matrix).
#[cfg(test)]
fn pbh_dense(a: &DMatrix<f64>, b: &DMatrix<f64>, tol: f64, all: bool) -> PbhReport {
    let n = a.nrows();
    let m = b.ncols();
    let mut modes = Vec::new();
    for l in eig::eigenvalues(a).unwrap() {
        if l.im < 0.0 || (!all && !counts_as_unstable(&l)) {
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
        let s = svd::jacobi::complex_singular_values(&w).unwrap();
        modes.push(PbhMode {
            eigenvalue: l,
            sigma_min: s[n - 1],
            sigma_max: s[0],
            rank_deficient: s[n - 1] <= tol * s[0],
        });
    }
    PbhReport {
        holds: !modes.iter().any(|m| m.rank_deficient),
        tol,
        modes,
    }
}

/// The Hessenberg/Lanczos PBH test against the dense oracle (used here and by the shipped-spec
/// comparisons): same modes, same decisions, `sigma_max` to 1e-12 relative and `sigma_min` to
/// 1e-12 relative or 1e-13 `sigma_max` absolute (rounding of an exactly lost mode).
#[cfg(test)]
pub(crate) fn check_pbh_against_dense(a: &DMatrix<f64>, b: &DMatrix<f64>) {
    for lanczos_from in [0, usize::MAX] {
        for all in [true, false] {
            let which = if all { Modes::All } else { Modes::Unstable };
            let fast = pbh_with(a, b, DEFAULT_STRUCTURE_TOL, which, lanczos_from).unwrap();
            let slow = pbh_dense(a, b, DEFAULT_STRUCTURE_TOL, all);
            assert_eq!(fast.modes.len(), slow.modes.len());
            assert_eq!(fast.holds, slow.holds, "{fast:?} vs {slow:?}");
            for (f, s) in fast.modes.iter().zip(&slow.modes) {
                assert_eq!(f.eigenvalue, s.eigenvalue);
                assert_eq!(f.rank_deficient, s.rank_deficient, "{f:?} vs {s:?}");
                assert!(
                    (f.sigma_max - s.sigma_max).abs() <= 1e-12 * s.sigma_max,
                    "sigma_max {f:?} vs {s:?}"
                );
                let err = (f.sigma_min - s.sigma_min).abs();
                assert!(
                    err <= 1e-12 * s.sigma_min || err <= 1e-13 * s.sigma_max,
                    "sigma_min {f:?} vs {s:?} (lanczos from {lanczos_from})"
                );
            }
        }
    }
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

    /// A random plant of order `n` with `nu` planted uncontrollable modes hidden by an orthogonal
    /// similarity, the controllable part scaled by `scale` (condition of A up to 1e12 when
    /// graded).
    fn planted(
        rng: &mut Rng,
        n: usize,
        nu: usize,
        m: usize,
        graded: bool,
    ) -> (DMatrix<f64>, DMatrix<f64>) {
        let nc = n - nu;
        let mut a = DMatrix::zeros(n, n);
        let mut ac = rng.matrix(nc, nc) * 2.0;
        if graded {
            // Rows and columns graded over six decades each way: the entries span 1e-6..1e6, the
            // condition number of A is near 1e12.
            for i in 0..nc {
                let g = 10f64.powf(6.0 * (2.0 * i as f64 / (nc.max(2) - 1) as f64 - 1.0));
                for j in 0..nc {
                    ac[(i, j)] *= g;
                    ac[(j, i)] /= g;
                }
            }
        }
        a.view_mut((0, 0), (nc, nc)).copy_from(&ac);
        a.view_mut((0, nc), (nc, nu)).copy_from(&rng.matrix(nc, nu));
        for i in 0..nu {
            a[(nc + i, nc + i)] = -3.0 - i as f64;
        }
        let mut b = DMatrix::zeros(n, m);
        b.view_mut((0, 0), (nc, m)).copy_from(&rng.matrix(nc, m));
        let t = rng.orthogonal(n);
        (t.transpose() * &a * &t, t.transpose() * &b)
    }

    #[test]
    fn hessenberg_pbh_matches_the_per_eigenvalue_svd() {
        // The reduced test against the former one (dense Jacobi SVD per eigenvalue), with the
        // Lanczos path forced on and off: plain, rank-deficient (planted uncontrollable modes)
        // and ill-conditioned (graded, condition ~1e12) plants up to 40 states.
        let mut rng = Rng::new(61);
        for trial in 0..40 {
            let n = if trial % 8 == 0 {
                rng.int(25, 40)
            } else {
                rng.int(1, 12)
            };
            let nu = rng.int(0, (n - 1).min(3));
            let m = rng.int(1, 3);
            let (a, b) = planted(&mut rng, n, nu, m, trial % 3 == 1);
            check_pbh_against_dense(&a, &b);
            check_pbh_against_dense(&a.transpose(), &rng.matrix(n, m));
            let r = controllability_pbh(&a, &b).unwrap();
            if trial % 3 != 1 {
                assert_eq!(r.failing().count(), nu, "{r:?}");
            }
        }
    }

    #[test]
    fn lanczos_matches_the_dense_svd_of_the_reduced_triangle_on_larger_plants() {
        // Beyond the oracle's comfortable sizes: Lanczos against faer's dense SVD of the same
        // reduced triangle, on plants of 60 to 120 states, some with lost modes.
        let mut rng = Rng::new(62);
        for trial in 0..4 {
            let n = 60 + 20 * trial;
            let nu = trial % 2 * 2;
            let (a, b) = planted(&mut rng, n, nu, 2, trial == 3);
            let fast = pbh_with(&a, &b, DEFAULT_STRUCTURE_TOL, Modes::All, 0).unwrap();
            let dense = pbh_with(&a, &b, DEFAULT_STRUCTURE_TOL, Modes::All, usize::MAX).unwrap();
            assert_eq!(fast.modes.len(), dense.modes.len());
            for (f, d) in fast.modes.iter().zip(&dense.modes) {
                assert_eq!(f.rank_deficient, d.rank_deficient);
                assert!((f.sigma_max - d.sigma_max).abs() <= 1e-12 * d.sigma_max);
                let err = (f.sigma_min - d.sigma_min).abs();
                assert!(
                    err <= 1e-12 * d.sigma_min || err <= 1e-13 * d.sigma_max,
                    "{f:?} vs {d:?}"
                );
            }
            if trial != 3 {
                assert_eq!(fast.failing().count(), nu);
            }
        }
    }

    #[test]
    fn reduction_preserves_singular_values() {
        // [A - lambda I, B] and the reduced triangle R have the same singular values (all of
        // them, not only the extremes).
        let mut rng = Rng::new(63);
        for _ in 0..30 {
            let n = rng.int(1, 15);
            let m = rng.int(0, 3);
            let a = rng.matrix(n, n);
            let b = rng.matrix(n, m);
            let l = Complex::new(rng.uniform(), rng.uniform());
            let (h, q) = faer_bridge::hessenberg(&a);
            let r = reduce(&h, &(q.transpose() * &b), l);
            let mut dense = DMatrix::<Complex<f64>>::zeros(n, n);
            for j in 0..n {
                for i in 0..n {
                    if i > j {
                        assert_eq!(r[j * n + i], Complex::new(0.0, 0.0));
                    }
                    dense[(i, j)] = r[j * n + i];
                }
            }
            let w = DMatrix::from_fn(n, n + m, |i, j| {
                if j < n {
                    Complex::new(a[(i, j)], 0.0) - if i == j { l } else { Complex::new(0.0, 0.0) }
                } else {
                    Complex::new(b[(i, j - n)], 0.0)
                }
            });
            let sr = svd::jacobi::complex_singular_values(&dense).unwrap();
            let sw = svd::jacobi::complex_singular_values(&w).unwrap();
            for i in 0..n {
                assert!(
                    (sr[i] - sw[i]).abs() <= 1e-14 * sw[0] * n as f64,
                    "{sr} vs {sw}"
                );
            }
        }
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
