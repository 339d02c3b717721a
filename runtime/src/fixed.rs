//! The `no_std` support that generated (fixed-size) controllers name as `::hac_runtime::fixed`.
//!
//! Always compiled, with or without `std`: a downstream `#![no_std]` crate depending on
//! `hac-runtime` with `default-features = false` gets exactly this module. Nothing here
//! allocates, panics or uses `unsafe`; every loop runs over fixed-size arrays through iterators,
//! so there is no index that could be out of bounds.
//!
//! The arithmetic helpers reproduce the operation order of the generic runtime controller
//! (nalgebra's dynamic `gemv`: `y_i = ((a_i0 x_0 + a_i1 x_1) + a_i2 x_2) + ...`, column after
//! column, no fused multiply-add), so generated code fed the runtime's matrices computes the same
//! numbers. The only difference is the start of each sum: nalgebra starts from `a_i0 x_0`, these
//! from `0 + a_i0 x_0`, which is the same value except that a sum of `-0.0` terms becomes `+0.0`.

use core::fmt;
use core::ops::{Add, AddAssign, Div, DivAssign, Mul, Neg, Sub, SubAssign};

/// The scalar a generated controller computes in: `f64` (the runtime's arithmetic, bit for
/// bit) or `f32` (the C and Rust single-precision targets). Every helper below is generic over
/// it and performs the same operations in the same order for both.
pub trait Real:
    Copy
    + PartialOrd
    + fmt::Debug
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + DivAssign
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// 0.5.
    const HALF: Self;
    /// Positive infinity.
    const INFINITY: Self;
    /// Neither NaN nor infinite.
    fn is_finite(self) -> bool;
    /// The nearest value of this type (`f64`: itself).
    fn from_f64(v: f64) -> Self;
    /// The same number as an `f64` (exact for `f32`).
    fn to_f64(self) -> f64;
    /// Within [`MAGNITUDE_LIMIT`] in magnitude (false for NaN); for `f32`, whose largest
    /// finite value is below it, finite.
    fn within_limit(self) -> bool;
}

impl Real for f64 {
    const ZERO: f64 = 0.0;
    const ONE: f64 = 1.0;
    const HALF: f64 = 0.5;
    const INFINITY: f64 = f64::INFINITY;
    #[inline(always)]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    #[inline(always)]
    fn within_limit(self) -> bool {
        abs(self) <= MAGNITUDE_LIMIT
    }
    #[inline(always)]
    fn from_f64(v: f64) -> f64 {
        v
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
}

impl Real for f32 {
    const ZERO: f32 = 0.0;
    const ONE: f32 = 1.0;
    const HALF: f32 = 0.5;
    const INFINITY: f32 = f32::INFINITY;
    #[inline(always)]
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
    #[inline(always)]
    fn within_limit(self) -> bool {
        f32::is_finite(self)
    }
    #[inline(always)]
    fn from_f64(v: f64) -> f32 {
        v as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
}

/// `|x|`, written out because `f64::abs` is not in `core` on every supported toolchain.
/// (`-0.0` stays `-0.0`; only comparisons follow, for which the sign of zero does not matter.)
#[inline(always)]
pub fn abs<T: Real>(x: T) -> T {
    if x < T::ZERO {
        -x
    } else {
        x
    }
}

/// The larger of two numbers that are not NaN (the runtime's `fold(0.0, f64::max)`).
#[inline(always)]
pub fn max<T: Real>(a: T, b: T) -> T {
    if b > a {
        b
    } else {
        a
    }
}

/// The limiter's ramp (runtime `Limit::ramp`): 0 for `|x| <= inside`, 1 for `|x| >= outside`,
/// linear between, in the same operations.
#[inline(always)]
pub fn ramp<T: Real>(x: T, inside: T, outside: T) -> T {
    let a = abs(x);
    if a <= inside {
        T::ZERO
    } else if a >= outside {
        T::ONE
    } else {
        (a - inside) / (outside - inside)
    }
}

/// `y = A x` for a row-major `A` (R x C), each entry summed over `j = 0..C` in order.
#[inline(always)]
pub fn mat_vec<T: Real, const R: usize, const C: usize>(a: &[[T; C]; R], x: &[T; C]) -> [T; R] {
    let mut y = [T::ZERO; R];
    for (yi, row) in y.iter_mut().zip(a.iter()) {
        let mut acc = T::ZERO;
        for (aij, xj) in row.iter().zip(x.iter()) {
            acc += *aij * *xj;
        }
        *yi = acc;
    }
    y
}

/// `A x + B w` (the runtime's `&phi * &z + &g * &w`: two products, then the sum).
#[inline(always)]
pub fn mat_vec2<T: Real, const R: usize, const C: usize, const D: usize>(
    a: &[[T; C]; R],
    x: &[T; C],
    b: &[[T; D]; R],
    w: &[T; D],
) -> [T; R] {
    let mut y = mat_vec(a, x);
    let bw = mat_vec(b, w);
    for (yi, bi) in y.iter_mut().zip(bw.iter()) {
        *yi += *bi;
    }
    y
}

/// `A x + B w` on `f64` matrices and operands, accumulated in `f64` and rounded to `T` once
/// per entry: the single-precision law's products whose terms cancel
/// (`hac_codegen::law::Law::delta_form`), the state increment `(Phi - I) z + G w` (a reference
/// model tracking its measurement: `L C z` against `L y`) and the adaptation's error integral.
/// In `f32` sums, or with the matrices rounded to `f32` entry by entry, only the rounding of the
/// large terms would be left of them. The operands come from [`widen`] or [`widen_carried`].
/// The products and sums round in a fixed order, so every target computes the same bits
/// (without contraction into fused multiply-adds).
#[inline(always)]
pub fn mat_vec2_wide<T: Real, const R: usize, const C: usize, const D: usize>(
    a: &[[f64; C]; R],
    x: &[f64; C],
    b: &[[f64; D]; R],
    w: &[f64; D],
) -> [T; R] {
    let (p, q) = (mat_vec(a, x), mat_vec(b, w));
    let mut y = [T::ZERO; R];
    for ((yi, pi), qi) in y.iter_mut().zip(p.iter()).zip(q.iter()) {
        *yi = T::from_f64(pi + qi);
    }
    y
}

/// `v` in `f64` (exact), an operand of [`mat_vec2_wide`].
#[inline(always)]
pub fn widen<T: Real, const N: usize>(v: &[T; N]) -> [f64; N] {
    let mut out = [0.0; N];
    for (o, x) in out.iter_mut().zip(v.iter()) {
        *o = x.to_f64();
    }
    out
}

/// A compensated state's value `hi + lo` in `f64` ([`kahan_add`]'s pair), an operand of
/// [`mat_vec2_wide`]: the product then sees the digits the carry keeps.
#[inline(always)]
pub fn widen_carried<T: Real, const N: usize>(hi: &[T; N], lo: &[T; N]) -> [f64; N] {
    let mut out = [0.0; N];
    for ((o, h), l) in out.iter_mut().zip(hi.iter()).zip(lo.iter()) {
        *o = h.to_f64() + l.to_f64();
    }
    out
}

/// `a + b` compensated (Kahan): the sum, with the rounding error of the last sum carried in
/// `lo` and added to the next increment, so that a state updated by increments far below its
/// own unit in the last place keeps them (single precision's Theta and z). Every target
/// spells it `d = b + lo; s = a + d; lo = d - (s - a)`.
#[inline(always)]
pub fn kahan_add<T: Real>(a: T, b: T, lo: &mut T) -> T {
    let d = b + *lo;
    let s = a + d;
    *lo = d - (s - a);
    s
}

/// Iterations of the bisection in [`ball_projection`]: from an upper end at most
/// `||v||^2 / radius^2` times the root, 128 halvings leave a relative error far below one ulp.
pub const BALL_BISECTIONS: usize = 128;

/// `sum_i a_i b_i`, summed in index order from `0.0`.
#[inline(always)]
pub fn dot<T: Real>(a: &[T], b: &[T]) -> T {
    let mut acc = T::ZERO;
    for (x, y) in a.iter().zip(b.iter()) {
        acc += *x * *y;
    }
    acc
}

/// The controller's output limiter for one input (deviation from trim): the step from the last
/// output is held to `rate_step = rate * dt`, then the position to `[min, max]`; a command within
/// both passes bit for bit. NaN passes through (the caller
/// refuses it).
#[inline(always)]
pub fn limit_input<T: Real>(u_cmd: T, u_prev: T, min: T, max: T, rate_step: T) -> T {
    // Within the rate limit the command passes unchanged (`u_prev + (u_cmd - u_prev)` can
    // differ from `u_cmd` in the last bit, which a long run amplifies).
    let mut v = u_cmd;
    let d = u_cmd - u_prev;
    if d > rate_step {
        v = u_prev + rate_step;
    } else if d < -rate_step {
        v = u_prev - rate_step;
    }
    if v > max {
        max
    } else if v < min {
        min
    } else {
        v
    }
}

/// The smooth Gamma-projection of Lavretsky and Wise (*Robust and Adaptive Control*, 2013,
/// ch. 11, the operator `Proj_Gamma(theta, Gamma y, f)` with the convex function
/// `f(theta) = ((1 + eps) |theta|^2 - R^2) / (eps R^2)`), applied to one column's increment
/// `delta = Gamma y dt` over a sample. Where `f > 0` and `delta` points outwards
/// (`grad f . delta > 0`), the part along `Gamma grad f` is removed in proportion to
/// `min(f, 1)`: nothing at `|theta| = R / sqrt(1 + eps)`, all of it at `R`. `gamma_theta` is
/// `Gamma theta` (`grad f` is parallel to `theta`, its scale cancels). In the discrete step this
/// never moves `theta + delta` further from any `theta*` with `f(theta*) <= 0` in the
/// `Gamma^-1` norm than the unprojected step would (docs/robust-adaptation.md).
#[inline(always)]
pub fn smooth_projection<T: Real>(
    theta: &[T],
    delta: &mut [T],
    gamma_theta: &[T],
    radius: T,
    tolerance: T,
) {
    let r2 = radius * radius;
    let f = ((T::ONE + tolerance) * dot(theta, theta) - r2) / (tolerance * r2);
    if f > T::ZERO {
        let td = dot(theta, delta);
        if td > T::ZERO {
            let tgt = dot(theta, gamma_theta);
            if tgt > T::ZERO {
                let c = (if f < T::ONE { f } else { T::ONE }) * td / tgt;
                for (di, gi) in delta.iter_mut().zip(gamma_theta.iter()) {
                    *di -= c * *gi;
                }
            }
        }
    }
}

/// The safeguard after [`smooth_projection`]: a discrete step can still end outside
/// `|v| <= radius`, and then `v` is replaced by its projection onto that ball in the `Gamma^-1`
/// norm (the norm of the Lyapunov function's parameter term), which is non-expansive towards
/// every point of the ball. With `Gamma = V diag(d) V^T` (`basis` = V row-major, `d > 0`) the
/// projection is `V diag(1 / (1 + mu d)) V^T v` with `mu >= 0` the root of
/// `sum_i (phi_i / (1 + mu d_i))^2 = radius^2`, `phi = V^T v`, found by bisection (fixed
/// [`BALL_BISECTIONS`], keeping the feasible end). `phi` is scratch of `v.len()` entries.
/// Returns whether `v` was outside (and so changed).
pub fn ball_projection<T: Real>(
    v: &mut [T],
    radius: T,
    basis: &[T],
    d: &[T],
    phi: &mut [T],
) -> bool {
    let n = v.len();
    let r2 = radius * radius;
    let n2 = dot(v, v);
    // Inside (or NaN): unchanged.
    if n == 0 || n2.partial_cmp(&r2) != Some(core::cmp::Ordering::Greater) {
        return false;
    }
    for p in phi.iter_mut() {
        *p = T::ZERO;
    }
    for (row, vk) in basis.chunks_exact(n).zip(v.iter()) {
        for (p, b) in phi.iter_mut().zip(row.iter()) {
            *p += *b * *vk;
        }
    }
    let mut d_min = T::INFINITY;
    for di in d.iter() {
        if *di < d_min {
            d_min = *di;
        }
    }
    // sum (phi_i / (1 + mu d_i))^2 <= n2 / (1 + mu d_min)^2 <= r2 once 1 + mu d_min >= n2 / r2
    // (>= sqrt(n2 / r2), as n2 > r2): a feasible upper end without a square root.
    let mut lo = T::ZERO;
    let mut hi = (n2 / r2 - T::ONE) / d_min;
    for _ in 0..BALL_BISECTIONS {
        let mid = T::HALF * (lo + hi);
        let mut g = T::ZERO;
        for (p, di) in phi.iter().zip(d.iter()) {
            let q = *p / (T::ONE + mid * *di);
            g += q * q;
        }
        if g > r2 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    for (p, di) in phi.iter_mut().zip(d.iter()) {
        *p /= T::ONE + hi * *di;
    }
    for (vk, row) in v.iter_mut().zip(basis.chunks_exact(n)) {
        *vk = dot(row, phi);
    }
    true
}

/// Largest magnitude a controller accepts in an input or keeps in its state (the runtime's and
/// every generated controller's). One outlier (`f64::MAX` in `y_p`, finite) used to be accepted
/// and leave a state that overflowed on every later step until `reset()`; with inputs and state
/// at most 1e150, one step's products (entries of Phi, G, Gamma far below 1e150) stay finite.
pub const MAGNITUDE_LIMIT: f64 = 1e150;

/// Is `x` within [`MAGNITUDE_LIMIT`] in magnitude (false for NaN)?
#[inline(always)]
pub fn within_limit<T: Real>(x: T) -> bool {
    x.within_limit()
}

/// Position of the first entry beyond [`MAGNITUDE_LIMIT`] in magnitude (NaN included).
#[inline(always)]
pub fn first_out_of_range<T: Real, const N: usize>(v: &[T; N]) -> Option<usize> {
    v.iter().position(|x| !x.within_limit())
}

/// Are all entries within [`MAGNITUDE_LIMIT`] in magnitude (and so finite)?
#[inline(always)]
pub fn all_within<T: Real, const N: usize>(v: &[T; N]) -> bool {
    v.iter().all(|x| x.within_limit())
}

/// Position of the first NaN or infinite entry.
#[inline(always)]
pub fn first_non_finite<T: Real, const N: usize>(v: &[T; N]) -> Option<usize> {
    v.iter().position(|x| !x.is_finite())
}

/// Are all entries finite?
#[inline(always)]
pub fn all_finite<T: Real, const N: usize>(v: &[T; N]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Why a step of a generated controller was rejected; its state is left untouched.
/// (The runtime's `StepError` without the length variant: sizes are fixed at compile time.)
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepError {
    /// An input entry is NaN or infinite.
    NonFinite {
        /// Input name (`y_p`, `z_p`, `y_g`, `command`).
        name: &'static str,
        /// Entry.
        index: usize,
    },
    /// An input entry is finite but beyond [`MAGNITUDE_LIMIT`] in magnitude.
    OutOfRange {
        /// Input name (`y_p`, `z_p`, `y_g`, `command`).
        name: &'static str,
        /// Entry.
        index: usize,
    },
    /// A measurement lies outside its sensor range (the spec's `sensor` blocks).
    Sensor {
        /// Input name (`y_p`, `z_p`, `y_g`).
        name: &'static str,
        /// Entry.
        index: usize,
    },
    /// The updated state would not be finite or would exceed [`MAGNITUDE_LIMIT`] (e.g. Theta
    /// overflow); it is not committed, so later steps start from the last good state.
    StateNonFinite,
}

/// Position of the first entry of `v` outside `[min[i], max[i]]` (the spec's sensor ranges;
/// NaN is caught before, by the finiteness check).
#[inline(always)]
pub fn first_outside<T: Real>(v: &[T], min: &[T], max: &[T]) -> Option<usize> {
    v.iter()
        .zip(min.iter().zip(max))
        .position(|(x, (lo, hi))| *x < *lo || *x > *hi)
}

impl fmt::Display for StepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StepError::NonFinite { name, index } => {
                write!(f, "input `{name}`[{index}] is not finite")
            }
            StepError::OutOfRange { name, index } => {
                write!(f, "input `{name}`[{index}] exceeds {MAGNITUDE_LIMIT:e} in magnitude")
            }
            StepError::Sensor { name, index } => {
                write!(f, "input `{name}`[{index}] is outside its sensor range")
            }
            StepError::StateNonFinite => f.write_str(
                "controller state would become non-finite or exceed 1e150 in magnitude (not committed)",
            ),
        }
    }
}

/// Signals at the sample instant of a generated controller (the runtime's `Output` with fixed
/// sizes): `M` inputs, `NE` inner regulated outputs, `NF` outer regulated outputs, `P` inner
/// measured outputs incl. the integrators.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Output<const M: usize, const NE: usize, const NF: usize, const P: usize, T = f64> {
    /// Control to hold over the sample: `u_cmd` after the output limiter (equal to it without
    /// actuator limits).
    pub u: [T; M],
    /// The law's command `u_cmd = (K_x + Theta)^T x_m`, before the output limiter.
    pub u_cmd: [T; M],
    /// Inner reference-model command r.
    pub r: [T; NE],
    /// Plant command z_p,cmd = r + S_g e_gy.
    pub z_p_cmd: [T; NE],
    /// Outer command z_g,cmd after the limiter; `None` when the outer loop is absent or open
    /// (the runtime's empty vector).
    pub z_g_cmd: Option<[T; NF]>,
    /// Limiter modulation gamma in [0, 1] (0 when inactive).
    pub gamma: T,
    /// Inner measured error e_y = y - C x_m.
    pub e_y: [T; P],
}

/// FNV-1a (64 bit) of a byte string: the spec hash in a generated file's header, and the
/// `SPEC_HASH` constant of generated code, so a binary can say which spec it was built from.
pub const fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut i = 0;
    while i < bytes.len() {
        h ^= bytes[i] as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
        i += 1;
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a64_matches_the_reference_vectors() {
        // Published FNV-1a 64 test vectors.
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[cfg(feature = "std")]
    #[test]
    fn ramp_matches_the_runtime_limit() {
        let lm = crate::controller::Limit {
            index: 0,
            inside: 1.0,
            outside: 2.0,
        };
        for &x in &[-3.0, -1.5, -1.0, -0.2, 0.0, 0.5, 1.0, 1.2, 1.99, 2.0, 7.0] {
            assert_eq!(ramp(x, 1.0, 2.0), lm.ramp(x), "x = {x}");
        }
    }

    #[test]
    fn mat_vec_sums_in_column_order() {
        // 1e16 + 1 - 1e16 is 0 in this order and 1 in another: the order is the contract.
        let a = [[1e16, 1.0, -1e16]];
        assert_eq!(mat_vec(&a, &[1.0, 1.0, 1.0]), [0.0]);
        let b = [[1.0, 2.0], [3.0, 4.0]];
        assert_eq!(mat_vec2(&b, &[1.0, 1.0], &b, &[0.5, 0.0]), [3.5, 8.5]);
        assert_eq!(first_non_finite(&[1.0, f64::NAN, f64::INFINITY]), Some(1));
        assert!(all_finite(&[1.0, 2.0]));
    }
}

#[cfg(all(test, feature = "std"))]
mod projection_tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    /// A small deterministic generator (no dependency): uniform in [-1, 1).
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        }
        fn vec(&mut self, n: usize, scale: f64) -> DVector<f64> {
            DVector::from_fn(n, |_, _| scale * self.next())
        }
    }

    /// Symmetric positive definite, condition about 1e6.
    fn spd(rng: &mut Lcg, n: usize) -> DMatrix<f64> {
        let a = DMatrix::from_fn(n, n, |_, _| rng.next());
        let q = a.qr().q();
        let d = DVector::from_fn(n, |i, _| 10f64.powf(6.0 * i as f64 / (n - 1) as f64));
        &q * DMatrix::from_diagonal(&d) * q.transpose()
    }

    fn basis(g: &DMatrix<f64>) -> (Vec<f64>, Vec<f64>) {
        let e = nalgebra::SymmetricEigen::new(g.clone());
        let n = g.nrows();
        let v = (0..n * n).map(|k| e.eigenvectors[(k / n, k % n)]).collect();
        (v, e.eigenvalues.iter().copied().collect())
    }

    fn gnorm2(ginv: &DMatrix<f64>, v: &DVector<f64>) -> f64 {
        (v.transpose() * ginv * v)[(0, 0)]
    }

    #[test]
    fn limit_input_rate_then_position() {
        assert_eq!(limit_input(5.0, 0.0, -1.0, 2.0, 0.5), 0.5);
        assert_eq!(limit_input(5.0, 1.8, -1.0, 2.0, 0.5), 2.0);
        assert_eq!(limit_input(-5.0, 0.0, -1.0, 2.0, f64::INFINITY), -1.0);
        // Unlimited: the command itself, exactly.
        let x = 0.1 + 0.2;
        assert_eq!(
            limit_input(x, 7.0, f64::NEG_INFINITY, f64::INFINITY, f64::INFINITY).to_bits(),
            x.to_bits()
        );
        assert!(limit_input(f64::NAN, 0.0, -1.0, 1.0, 1.0).is_nan());
    }

    /// The ball projection is the Gamma^-1-norm projection: p on the sphere, and v - p = mu
    /// Gamma p (the KKT condition of min |v - p|_{Gamma^-1} s.t. |p| <= R) with mu >= 0; and it
    /// is non-expansive towards points of the ball in that norm.
    #[test]
    fn ball_projection_is_the_metric_projection() {
        let mut rng = Lcg(7);
        for trial in 0..200 {
            let n = 2 + trial % 5;
            let g = spd(&mut rng, n);
            let ginv = g.clone().try_inverse().unwrap();
            let (v_basis, d) = basis(&g);
            let r = 0.5 + rng.next().abs();
            let v = rng.vec(n, 10.0);
            let mut p = v.as_slice().to_vec();
            let mut phi = vec![0.0; n];
            let moved = ball_projection(&mut p, r, &v_basis, &d, &mut phi);
            let p = DVector::from_vec(p);
            if v.norm() <= r {
                assert!(!moved);
                continue;
            }
            assert!(moved);
            assert!(
                (p.norm() - r).abs() <= 1e-9 * r,
                "|p| = {} vs {r}",
                p.norm()
            );
            let resid = &v - &p;
            let gp = &g * &p;
            let mu = resid.dot(&gp) / gp.dot(&gp);
            assert!(mu >= 0.0);
            assert!(
                (&resid - &gp * mu).norm() <= 1e-7 * resid.norm().max(1e-300),
                "trial {trial}: KKT residual {:e}",
                (&resid - &gp * mu).norm() / resid.norm()
            );
            for _ in 0..5 {
                let mut q = rng.vec(n, 1.0);
                if q.norm() > r {
                    q *= r / q.norm() * 0.999;
                }
                assert!(gnorm2(&ginv, &(&p - &q)) <= gnorm2(&ginv, &(&v - &q)) * (1.0 + 1e-9));
            }
        }
    }

    /// The smooth projection never moves a step further from a theta* of the inner set in the
    /// Gamma^-1 norm, and leaves steps inside that set, and inward steps, alone.
    #[test]
    fn smooth_projection_keeps_the_lyapunov_inequality() {
        let mut rng = Lcg(11);
        let eps = 0.1;
        let mut acted = 0;
        for trial in 0..2000 {
            let n = 2 + trial % 4;
            let g = spd(&mut rng, n);
            let ginv = g.clone().try_inverse().unwrap();
            let r = 1.0;
            let theta = rng.vec(n, 1.2);
            let delta0 = &g * rng.vec(n, 1e-4);
            let gt = &g * &theta;
            let mut delta = delta0.as_slice().to_vec();
            smooth_projection(theta.as_slice(), &mut delta, gt.as_slice(), r, eps);
            let delta = DVector::from_vec(delta);
            let f = ((1.0 + eps) * theta.norm_squared() - r * r) / (eps * r * r);
            if f <= 0.0 || theta.dot(&delta0) <= 0.0 {
                assert_eq!(delta, delta0);
                continue;
            }
            acted += 1;
            for _ in 0..5 {
                let mut star = rng.vec(n, 1.0);
                let inner = r / (1.0 + eps).sqrt();
                if star.norm() > inner {
                    star *= inner / star.norm();
                }
                let with = gnorm2(&ginv, &(&theta + &delta - &star));
                let without = gnorm2(&ginv, &(&theta + &delta0 - &star));
                assert!(
                    with <= without * (1.0 + 1e-12),
                    "trial {trial}: {with} > {without}"
                );
            }
        }
        assert!(acted > 200, "the projection acted in {acted} trials");
    }
}
