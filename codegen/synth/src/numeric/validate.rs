//! Input checks shared by every routine. They run before any decomposition because nalgebra
//! asserts (panics) on shape errors and silently propagates NaN; callers get a typed error naming
//! the operand instead.

use nalgebra::DMatrix;

use super::error::{InputFault, NumResult, NumericError};

/// Exactly `rows x cols` (finiteness is not checked here).
pub(crate) fn check_dims(
    what: &'static str,
    m: &DMatrix<f64>,
    rows: usize,
    cols: usize,
) -> Result<(), InputFault> {
    if m.shape() != (rows, cols) {
        return Err(InputFault::DimensionMismatch {
            what,
            expected: (rows, cols),
            found: m.shape(),
        });
    }
    Ok(())
}

/// No NaN or infinity; the first offending entry (column-major order) is reported.
pub(crate) fn check_finite(what: &'static str, m: &DMatrix<f64>) -> Result<(), InputFault> {
    for c in 0..m.ncols() {
        for r in 0..m.nrows() {
            let v = m[(r, c)];
            if !v.is_finite() {
                return Err(InputFault::NonFinite {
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

/// Symmetric to a relative `tol` (a zero matrix is symmetric; a non-finite one is left to
/// [`check_finite`]); the fault quotes `tol`.
pub(crate) fn check_symmetric(
    what: &'static str,
    m: &DMatrix<f64>,
    tol: f64,
) -> Result<(), InputFault> {
    symmetric_within(what, m, tol, Some(tol))
}

/// [`check_symmetric`] for the callers whose fault does not quote their fixed tolerance (see
/// [`InputFault::NotSymmetric`]).
pub(crate) fn check_symmetric_unquoted(
    what: &'static str,
    m: &DMatrix<f64>,
    tol: f64,
) -> Result<(), InputFault> {
    symmetric_within(what, m, tol, None)
}

fn symmetric_within(
    what: &'static str,
    m: &DMatrix<f64>,
    tol: f64,
    quoted: Option<f64>,
) -> Result<(), InputFault> {
    let norm = m.norm();
    if norm == 0.0 {
        return Ok(());
    }
    let asymmetry = (m - m.transpose()).norm() / norm;
    if asymmetry > tol {
        return Err(InputFault::NotSymmetric {
            what,
            asymmetry,
            tol: quoted,
        });
    }
    Ok(())
}

/// Reject NaN and infinities, reporting the first offending entry.
pub(crate) fn finite(what: &'static str, m: &DMatrix<f64>) -> NumResult<()> {
    Ok(check_finite(what, m)?)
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
    check_dims(what, m, rows, cols)?;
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
    Ok(check_symmetric(what, m, tol)?)
}

/// `(M + M^T) / 2`.
pub(crate) fn symmetrise(m: &DMatrix<f64>) -> DMatrix<f64> {
    (m + m.transpose()) * 0.5
}
