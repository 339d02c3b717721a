//! Input checks shared by every routine. They run before any decomposition because nalgebra
//! asserts (panics) on shape errors and silently propagates NaN; callers get a typed error naming
//! the operand instead.

use nalgebra::DMatrix;

use super::error::{NumResult, NumericError};

/// Reject NaN and infinities, reporting the first offending entry.
pub(crate) fn finite(what: &'static str, m: &DMatrix<f64>) -> NumResult<()> {
    for c in 0..m.ncols() {
        for r in 0..m.nrows() {
            let v = m[(r, c)];
            if !v.is_finite() {
                return Err(NumericError::NonFinite {
                    what,
                    row: r,
                    col: c,
                    value: v,
                });
            }
        }
    }
    Ok(())
}

/// Square and finite; returns the order.
pub(crate) fn square(what: &'static str, m: &DMatrix<f64>) -> NumResult<usize> {
    if m.nrows() != m.ncols() {
        return Err(NumericError::NotSquare {
            what,
            rows: m.nrows(),
            cols: m.ncols(),
        });
    }
    finite(what, m)?;
    Ok(m.nrows())
}

/// Square, finite and at least 1x1.
pub(crate) fn square_nonempty(what: &'static str, m: &DMatrix<f64>) -> NumResult<usize> {
    let n = square(what, m)?;
    if n == 0 {
        return Err(NumericError::Empty {
            what,
            rows: 0,
            cols: 0,
        });
    }
    Ok(n)
}

/// Exact shape check.
pub(crate) fn shape(
    what: &'static str,
    m: &DMatrix<f64>,
    rows: usize,
    cols: usize,
) -> NumResult<()> {
    if m.nrows() != rows || m.ncols() != cols {
        return Err(NumericError::DimensionMismatch {
            what,
            expected: (rows, cols),
            found: (m.nrows(), m.ncols()),
        });
    }
    finite(what, m)
}

/// Row-count check (the column count is free).
pub(crate) fn rows(what: &'static str, m: &DMatrix<f64>, rows: usize) -> NumResult<()> {
    shape(what, m, rows, m.ncols())
}

/// Column-count check (the row count is free).
pub(crate) fn cols(what: &'static str, m: &DMatrix<f64>, cols: usize) -> NumResult<()> {
    shape(what, m, m.nrows(), cols)
}

/// Symmetry to a relative tolerance. Weights and Riccati data arrive from a spec where `diag(..)`
/// is exactly symmetric, but products like `C^T C` computed elsewhere carry rounding, so a small
/// relative asymmetry is accepted and the caller symmetrises.
pub(crate) fn symmetric(what: &'static str, m: &DMatrix<f64>, tol: f64) -> NumResult<()> {
    let norm = m.norm();
    if norm == 0.0 {
        return Ok(());
    }
    let asymmetry = (m - m.transpose()).norm() / norm;
    if asymmetry > tol {
        return Err(NumericError::NotSymmetric {
            what,
            asymmetry,
            tol,
        });
    }
    Ok(())
}

/// `(M + M^T) / 2`.
pub(crate) fn symmetrise(m: &DMatrix<f64>) -> DMatrix<f64> {
    (m + m.transpose()) * 0.5
}
