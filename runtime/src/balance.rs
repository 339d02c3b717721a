//! Parlett-Reinsch balancing with a finite budget.
//!
//! nalgebra's `balance_parlett_reinsch` loops until a sweep changes nothing and scales by powers
//! of two while a row norm exceeds twice the column norm. When a row or column norm overflows
//! (an entry above about 1.3e154 squares to infinity), `inf / 2 > x` holds forever and the call
//! never returns: `hac synth` hung and `controller!` hung rustc on `A_p = -1e155`. This is the
//! same algorithm, operation for operation (so balanced matrices, and every number derived from
//! them, are bit-identical to nalgebra's on inputs it handles), with two guards: the sum of
//! squares must be finite with headroom before it starts, and the sweeps are capped.

use core::ops::{DivAssign, MulAssign};

use nalgebra::DMatrix;

/// Sweeps allowed before balancing gives up. Each accepted scaling lowers the Frobenius norm
/// by at least 5 % of the pair it touches; on every matrix of the shipped specs balancing settles
/// in under 10 sweeps, so 1000 is generous and still cheap (one sweep is O(n^2)).
pub const MAX_SWEEPS: usize = 1000;

/// Largest sum of squares of the entries that balancing accepts: a quarter of `f64::MAX`, so
/// that no row or column norm it forms along the way (each at most the Frobenius norm, times 2
/// for the power-of-two steps) can overflow.
pub const MAX_SUM_OF_SQUARES: f64 = f64::MAX / 4.0;

/// Why a matrix could not be balanced.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BalanceError {
    /// The squares of the entries overflow (or come too close to overflowing).
    #[error(
        "balancing: the entries of the {n}x{n} matrix are too large (largest |entry| {largest:e} \
         at ({row}, {col}); their squares must sum below {MAX_SUM_OF_SQUARES:e})"
    )]
    TooLarge {
        /// Dimension.
        n: usize,
        /// Largest magnitude.
        largest: f64,
        /// Its row.
        row: usize,
        /// Its column.
        col: usize,
    },
    /// A non-finite entry.
    #[error("balancing: entry ({row}, {col}) is {value}")]
    NonFinite {
        /// Row.
        row: usize,
        /// Column.
        col: usize,
        /// The value.
        value: f64,
    },
    /// The sweeps did not settle within [`MAX_SWEEPS`].
    #[error(
        "balancing did not settle in {sweeps} sweeps (the last sweep still lowered the sum of \
         squares by a relative {reduction:e})"
    )]
    NoConvergence {
        /// Sweeps done.
        sweeps: usize,
        /// Relative reduction of the sum of squares in the last sweep: the residual reached.
        reduction: f64,
    },
}

/// Balances the square matrix `m` in place by a diagonal similarity of powers of two (exact), as
/// nalgebra's `balance_parlett_reinsch`, but returns an error instead of looping without end.
/// On error `m` may be partly balanced (still an exact similarity of the input).
pub fn balance(m: &mut DMatrix<f64>) -> Result<(), BalanceError> {
    assert!(m.is_square(), "balancing needs a square matrix");
    let n = m.nrows();
    let mut largest = (0.0_f64, 0, 0);
    for j in 0..n {
        for i in 0..n {
            let v = m[(i, j)];
            if !v.is_finite() {
                return Err(BalanceError::NonFinite {
                    row: i,
                    col: j,
                    value: v,
                });
            }
            if v.abs() > largest.0 {
                largest = (v.abs(), i, j);
            }
        }
    }
    let sum = m.norm_squared();
    let fits = sum <= MAX_SUM_OF_SQUARES;
    if !fits {
        return Err(BalanceError::TooLarge {
            n,
            largest: largest.0,
            row: largest.1,
            col: largest.2,
        });
    }
    let radix = 2.0_f64;
    let mut reduction = 0.0;
    for _ in 0..MAX_SWEEPS {
        let before = m.norm_squared();
        let mut converged = true;
        for i in 0..n {
            let mut n_col = m.column(i).norm_squared();
            let mut n_row = m.row(i).norm_squared();
            let mut f = 1.0_f64;
            let s = n_col + n_row;
            n_col = n_col.sqrt();
            n_row = n_row.sqrt();
            if n_col == 0.0 || n_row == 0.0 {
                continue;
            }
            while n_col < n_row / radix {
                n_col *= radix;
                n_row /= radix;
                f *= radix;
            }
            while n_col >= n_row * radix {
                n_col /= radix;
                n_row *= radix;
                f /= radix;
            }
            if n_col * n_col + n_row * n_row < 0.95 * s {
                converged = false;
                m.column_mut(i).mul_assign(f);
                m.row_mut(i).div_assign(f);
            }
        }
        if converged {
            return Ok(());
        }
        reduction = (before - m.norm_squared()) / before;
    }
    Err(BalanceError::NoConvergence {
        sweeps: MAX_SWEEPS,
        reduction,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::linalg::balancing::balance_parlett_reinsch;

    #[test]
    fn same_result_as_nalgebra_bit_for_bit() {
        // A badly scaled plant (GHV lateral, Appendix A.3) and a dense mixed-scale matrix.
        let cases = [
            DMatrix::from_row_slice(
                3,
                3,
                &[
                    -0.0697, -0.0104, -1.0, -1336.7, -2.026, -0.0075, 2.0689, -0.0015, -0.0531,
                ],
            ),
            DMatrix::from_fn(6, 6, |i, j| {
                ((i * 7 + j * 3) % 11) as f64 * 10f64.powi(i as i32 - j as i32)
            }),
        ];
        for a in cases {
            let mut ours = a.clone();
            let mut theirs = a.clone();
            balance(&mut ours).unwrap();
            balance_parlett_reinsch(&mut theirs);
            assert_eq!(ours, theirs);
        }
    }

    #[test]
    fn entries_whose_squares_overflow_are_refused_not_looped_on() {
        // nalgebra's balancing never returns on this matrix (issue 14, item 1).
        let mut a = DMatrix::from_row_slice(2, 2, &[-1e155, 1.0, 0.0, -1.0]);
        match balance(&mut a) {
            Err(BalanceError::TooLarge {
                largest, row, col, ..
            }) => {
                assert_eq!((largest, row, col), (1e155, 0, 0));
            }
            other => panic!("expected TooLarge, got {other:?}"),
        }
        let mut b = DMatrix::from_row_slice(2, 2, &[1.0, f64::NAN, 0.0, 1.0]);
        assert!(matches!(
            balance(&mut b),
            Err(BalanceError::NonFinite { row: 0, col: 1, .. })
        ));
    }
}
