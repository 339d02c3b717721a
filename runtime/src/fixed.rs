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

/// `|x|`, written out because `f64::abs` is not in `core` on every supported toolchain.
/// (`-0.0` stays `-0.0`; only comparisons follow, for which the sign of zero does not matter.)
#[inline(always)]
pub fn abs(x: f64) -> f64 {
    if x < 0.0 {
        -x
    } else {
        x
    }
}

/// The larger of two numbers that are not NaN (the runtime's `fold(0.0, f64::max)`).
#[inline(always)]
pub fn max(a: f64, b: f64) -> f64 {
    if b > a {
        b
    } else {
        a
    }
}

/// The limiter's ramp (runtime `Limit::ramp`): 0 for `|x| <= inside`, 1 for `|x| >= outside`,
/// linear between, in the same operations.
#[inline(always)]
pub fn ramp(x: f64, inside: f64, outside: f64) -> f64 {
    let a = abs(x);
    if a <= inside {
        0.0
    } else if a >= outside {
        1.0
    } else {
        (a - inside) / (outside - inside)
    }
}

/// `y = A x` for a row-major `A` (R x C), each entry summed over `j = 0..C` in order.
#[inline(always)]
pub fn mat_vec<const R: usize, const C: usize>(a: &[[f64; C]; R], x: &[f64; C]) -> [f64; R] {
    let mut y = [0.0; R];
    for (yi, row) in y.iter_mut().zip(a.iter()) {
        let mut acc = 0.0;
        for (aij, xj) in row.iter().zip(x.iter()) {
            acc += *aij * *xj;
        }
        *yi = acc;
    }
    y
}

/// `A x + B w` (the runtime's `&phi * &z + &g * &w`: two products, then the sum).
#[inline(always)]
pub fn mat_vec2<const R: usize, const C: usize, const D: usize>(
    a: &[[f64; C]; R],
    x: &[f64; C],
    b: &[[f64; D]; R],
    w: &[f64; D],
) -> [f64; R] {
    let mut y = mat_vec(a, x);
    let bw = mat_vec(b, w);
    for (yi, bi) in y.iter_mut().zip(bw.iter()) {
        *yi += *bi;
    }
    y
}

/// Largest magnitude a controller accepts in an input or keeps in its state (the runtime's and
/// every generated controller's). One outlier (`f64::MAX` in `y_p`, finite) used to be accepted
/// and leave a state that overflowed on every later step until `reset()`; with inputs and state
/// at most 1e150, one step's products (entries of Phi, G, Gamma far below 1e150) stay finite.
pub const MAGNITUDE_LIMIT: f64 = 1e150;

/// Is `x` within [`MAGNITUDE_LIMIT`] in magnitude (false for NaN)?
#[inline(always)]
pub fn within_limit(x: f64) -> bool {
    x.abs() <= MAGNITUDE_LIMIT
}

/// Position of the first entry beyond [`MAGNITUDE_LIMIT`] in magnitude (NaN included).
#[inline(always)]
pub fn first_out_of_range<const N: usize>(v: &[f64; N]) -> Option<usize> {
    v.iter().position(|x| !within_limit(*x))
}

/// Are all entries within [`MAGNITUDE_LIMIT`] in magnitude (and so finite)?
#[inline(always)]
pub fn all_within<const N: usize>(v: &[f64; N]) -> bool {
    v.iter().all(|x| within_limit(*x))
}

/// Position of the first NaN or infinite entry.
#[inline(always)]
pub fn first_non_finite<const N: usize>(v: &[f64; N]) -> Option<usize> {
    v.iter().position(|x| !x.is_finite())
}

/// Are all entries finite?
#[inline(always)]
pub fn all_finite<const N: usize>(v: &[f64; N]) -> bool {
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
    /// The updated state would not be finite or would exceed [`MAGNITUDE_LIMIT`] (e.g. Theta
    /// overflow); it is not committed, so later steps start from the last good state.
    StateNonFinite,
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
pub struct Output<const M: usize, const NE: usize, const NF: usize, const P: usize> {
    /// Control `u = (K_x + Theta)^T x_m`, to hold over the sample.
    pub u: [f64; M],
    /// Inner reference-model command r.
    pub r: [f64; NE],
    /// Plant command z_p,cmd = r + S_g e_gy.
    pub z_p_cmd: [f64; NE],
    /// Outer command z_g,cmd after the limiter; `None` when the outer loop is absent or open
    /// (the runtime's empty vector).
    pub z_g_cmd: Option<[f64; NF]>,
    /// Limiter modulation gamma in [0, 1] (0 when inactive).
    pub gamma: f64,
    /// Inner measured error e_y = y - C x_m.
    pub e_y: [f64; P],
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
