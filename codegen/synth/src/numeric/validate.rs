//! Input checks shared by every routine. They run before any decomposition because nalgebra
//! asserts (panics) on shape errors and silently propagates NaN; callers get a typed error naming
//! the operand instead.

use nalgebra::DMatrix;

use super::error::{NumResult, NumericError};

/// The input faults every routine's checks report, each in its caller's own error type: the
/// numerics, the LMI, the outer loop, the limiter and the margins check the same things and
/// name them the same way, through the checks below.
pub(crate) trait InputFault {
    /// Wrong shape.
    fn dimension(what: &'static str, expected: (usize, usize), found: (usize, usize)) -> Self;
    /// NaN or an infinity at (row, col).
    fn non_finite(what: &'static str, row: usize, col: usize, value: f64) -> Self;
}

/// The fault of a routine that takes symmetric operands.
pub(crate) trait SymmetryFault: InputFault {
    /// Relative asymmetry beyond `tol`.
    fn asymmetric(what: &'static str, asymmetry: f64, tol: f64) -> Self;
}

impl InputFault for NumericError {
    fn dimension(what: &'static str, expected: (usize, usize), found: (usize, usize)) -> Self {
        NumericError::DimensionMismatch {
            what,
            expected,
            found,
        }
    }
    fn non_finite(what: &'static str, row: usize, col: usize, value: f64) -> Self {
        NumericError::NonFinite {
            what,
            row,
            col,
            value,
        }
    }
}

impl SymmetryFault for NumericError {
    fn asymmetric(what: &'static str, asymmetry: f64, tol: f64) -> Self {
        NumericError::NotSymmetric {
            what,
            asymmetry,
            tol,
        }
    }
}

/// Exactly `rows x cols` (finiteness is not checked here).
pub(crate) fn check_dims<E: InputFault>(
    what: &'static str,
    m: &DMatrix<f64>,
    rows: usize,
    cols: usize,
) -> Result<(), E> {
    if m.shape() != (rows, cols) {
        return Err(E::dimension(what, (rows, cols), m.shape()));
    }
    Ok(())
}

/// No NaN or infinity; the first offending entry (column-major order) is reported.
pub(crate) fn check_finite<E: InputFault>(what: &'static str, m: &DMatrix<f64>) -> Result<(), E> {
    for c in 0..m.ncols() {
        for r in 0..m.nrows() {
            let v = m[(r, c)];
            if !v.is_finite() {
                return Err(E::non_finite(what, r, c, v));
            }
        }
    }
    Ok(())
}

/// Symmetric to a relative `tol` (a zero matrix is symmetric; a non-finite one is left to
/// [`check_finite`]).
pub(crate) fn check_symmetric<E: SymmetryFault>(
    what: &'static str,
    m: &DMatrix<f64>,
    tol: f64,
) -> Result<(), E> {
    let norm = m.norm();
    if norm == 0.0 {
        return Ok(());
    }
    let asymmetry = (m - m.transpose()).norm() / norm;
    if asymmetry > tol {
        return Err(E::asymmetric(what, asymmetry, tol));
    }
    Ok(())
}

/// Reject NaN and infinities, reporting the first offending entry.
pub(crate) fn finite(what: &'static str, m: &DMatrix<f64>) -> NumResult<()> {
    check_finite(what, m)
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
    check_symmetric(what, m, tol)
}

/// `(M + M^T) / 2`.
pub(crate) fn symmetrise(m: &DMatrix<f64>) -> DMatrix<f64> {
    (m + m.transpose()) * 0.5
}
