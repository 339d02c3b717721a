//! One error type for the whole numeric core, so that synthesis can propagate any failure with `?`
//! and the CLI can render it without knowing which routine produced it. Every variant carries the
//! numbers that made the decision, because "not stabilisable" without the offending mode and the
//! margin is useless to someone tuning a spec.

use nalgebra::Complex;
use thiserror::Error;

/// Why a numeric routine refused its input or could not certify its output.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum NumericError {
    /// A wrong shape, a NaN or an infinity, an asymmetric operand: the faults every routine's
    /// input checks share with the LMI, the outer loop, the limiter and the margins.
    #[error(transparent)]
    Input(#[from] InputFault),

    /// A matrix that must be square is not.
    #[error("{what} must be square, but it is {rows}x{cols}")]
    NotSquare {
        what: &'static str,
        rows: usize,
        cols: usize,
    },

    /// An operand has no rows or no columns where the routine needs at least one.
    #[error("{what} is empty ({rows}x{cols})")]
    Empty {
        what: &'static str,
        rows: usize,
        cols: usize,
    },

    /// A matrix that must be positive definite is not.
    #[error("{what} must be positive definite; its smallest eigenvalue is {min_eigenvalue:e}")]
    NotPositiveDefinite {
        what: &'static str,
        min_eigenvalue: f64,
    },

    /// A matrix that must be positive semidefinite has a clearly negative eigenvalue.
    #[error(
        "{what} must be positive semidefinite; its smallest eigenvalue is {min_eigenvalue:e} \
         (allowed down to {tol:e})"
    )]
    NotPositiveSemidefinite {
        what: &'static str,
        min_eigenvalue: f64,
        tol: f64,
    },

    /// A rank condition fails (full column rank for a left inverse, and so on).
    #[error(
        "{what} ({rows}x{cols}) has rank {rank}, needs {required}; smallest relevant singular \
         value {sigma:e} against tolerance {tol:e}"
    )]
    RankDeficient {
        what: &'static str,
        rows: usize,
        cols: usize,
        rank: usize,
        required: usize,
        sigma: f64,
        tol: f64,
    },

    /// (A, B) has an uncontrollable mode in the closed right half-plane.
    #[error(
        "(A, B) is not stabilisable: the mode {eigenvalue} is uncontrollable (sigma_min of \
         [A - lambda I, B] is {sigma_min:e}, tolerance {tol:e})"
    )]
    NotStabilisable {
        eigenvalue: Complex<f64>,
        sigma_min: f64,
        tol: f64,
    },

    /// The Hamiltonian matrix of a Riccati equation has an eigenvalue on (or numerically at) the
    /// imaginary axis, so no stabilising solution exists (typically a mode on the imaginary axis
    /// that Q does not see).
    #[error(
        "the Hamiltonian has an eigenvalue {eigenvalue} on the imaginary axis (|Re| = {distance:e} \
         <= {tol:e}): {reason}"
    )]
    ImaginaryAxisEigenvalue {
        eigenvalue: Complex<f64>,
        distance: f64,
        tol: f64,
        reason: &'static str,
    },

    /// An iteration did not converge.
    #[error(
        "{what} did not converge in {iterations} iterations (last relative change {change:e})"
    )]
    NoConvergence {
        what: &'static str,
        iterations: usize,
        change: f64,
    },

    /// A matrix that must be inverted or factorised is singular to working precision.
    #[error("{what} is singular to working precision ({detail})")]
    Singular { what: &'static str, detail: String },

    /// A Sylvester/Lyapunov operator is singular: lambda_i(A) + mu_j(B) is (numerically) zero.
    #[error(
        "{what}: the operator is singular, lambda = {lambda} and mu = {mu} give |lambda + mu| = \
         {separation:e} <= {tol:e}"
    )]
    SingularOperator {
        what: &'static str,
        lambda: Complex<f64>,
        mu: Complex<f64>,
        separation: f64,
        tol: f64,
    },

    /// A computed result failed its own verification.
    #[error("{what} failed verification: {detail}")]
    VerificationFailed { what: &'static str, detail: String },

    /// A problem is larger than the method chosen for it is meant for.
    #[error("{what} has {size} unknowns, more than the {max} this dense method is meant for")]
    TooLarge {
        what: &'static str,
        size: usize,
        max: usize,
    },

    /// A library decomposition (Schur, SVD, symmetric eigen) did not converge.
    #[error("{what} decomposition of a {rows}x{cols} matrix did not converge")]
    DecompositionFailed {
        what: &'static str,
        rows: usize,
        cols: usize,
    },
}

/// The input faults every routine's checks report. The numerics, the LMI, the outer loop, the
/// limiter and the margins check the same things and name them the same way, so they share this
/// one type and wrap it once (`#[error(transparent)]`): the message is the same whichever routine
/// refused the operand, and a caller matches one fault, not five look-alikes.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum InputFault {
    /// Two operands do not fit together.
    #[error("{what}: expected {}x{}, found {}x{}", expected.0, expected.1, found.0, found.1)]
    DimensionMismatch {
        what: &'static str,
        expected: (usize, usize),
        found: (usize, usize),
    },

    /// An operand contains NaN or an infinity.
    #[error("{what} has a non-finite entry {value} at ({row}, {col})")]
    NonFinite {
        what: &'static str,
        row: usize,
        col: usize,
        value: f64,
    },

    /// A matrix that must be symmetric is not (relative asymmetry `||M - M^T||_F / ||M||_F`).
    /// `tol` is `None` where the caller checks at a fixed tolerance that its message has never
    /// quoted (the outer loop and the limiter, at 1e-8), so that their messages stay as they were.
    #[error(
        "{what} must be symmetric; relative asymmetry {asymmetry:e}{}",
        tol.map_or(String::new(), |t| format!(" exceeds {t:e}"))
    )]
    NotSymmetric {
        what: &'static str,
        asymmetry: f64,
        tol: Option<f64>,
    },
}

/// Result alias for the numeric core.
pub type NumResult<T> = Result<T, NumericError>;
