//! The LMIs of the closed-loop-reference-model (CRM) gains: given `A` (n x n), `C` (p x n),
//! `P = P^T > 0` and `Q = Q^T`, find `L` (n x p) with
//!
//! ```text
//!     W(L) = He(P (A + L C)) + Q < 0,        He(Z) = Z + Z^T
//! ```
//!
//! This is (2.20) of the thesis for the inner loop (`A, C, P_x, Q_x`) and (3.26) for the outer loop
//! (`A_g, C_g, P_g, Q_g`). With `P` fixed the inequality is affine in `L`.
//!
//! # Existence (elimination lemma, thesis Lemma 4 / (2.23))
//! With `M` an orthonormal basis of `ker C`, an `L` exists iff `M^T (A^T P + P A + Q) M < 0`
//! ([`elimination_condition`]); `M^T W(L) M` does not depend on `L`. When `C` has full column rank
//! `M` is empty and every symmetric matrix is reachable ([`elimination_condition`] returns
//! `-inf`).
//!
//! # Formulation
//! - **Balancing.** Everything is solved in the coordinates `x_b = Delta^{1/2} x`,
//!   `Delta = diag(P_11, .., P_nn)` (a diagonal congruence, so definiteness is unchanged):
//!   `W_b = Delta^{-1/2} W Delta^{-1/2} = He(P_b (A_b + L_b C_b)) + Q_b` with `P_b` of unit
//!   diagonal, `A_b = Delta^{1/2} A Delta^{-1/2}`, `C_b = C Delta^{-1/2}`, `L_b = Delta^{1/2} L`.
//!   The rows of `C_b` are normalised by a diagonal `E` (`L' = L_b E^{-1}`), the whole inequality is
//!   divided by the scale `sigma = max(||He(P_b A_b)||_2, ||Q_b||_2)` (or `||P_b||_2` if both are
//!   zero), and the unknown is divided by a magnitude estimate taken from an explicit feasible
//!   point (the Finsler/Schur-complement construction `L' = -(rho/2) P_b^{-1} C'^+`), so that
//!   the data and the solution the interior-point method sees are all of order one even when the
//!   plant entries span 1e-12 .. 6e3 and the gain entries reach 1e4 .. 1e5.
//! - **Margin.** The strict inequality is imposed as `W_b <= -margin * sigma * I`
//!   ([`LmiOptions::margin`] is relative; [`CrmGain::margin_used`] is `margin * sigma`). Measuring
//!   the decay in balanced coordinates makes it invariant under a rescaling of the states; a margin
//!   on `W` itself would be meaningless when the diagonal of `P` spans many decades. The margin
//!   version of the elimination test (`lambda_max(M_b^T W_b M_b) < -margin * sigma`) is checked
//!   before solving, and a failure is [`LmiError::Infeasible`] with the numbers.
//! - **Cones** (clarabel: `min 1/2 x'Px + q'x  s.t.  A x + s = b, s in K`): the LMI is one
//!   `PSDTriangleConeT` (upper triangle, column-major, off-diagonal entries times `sqrt(2)`, as in
//!   clarabel's SDP example and its `svec` convention). The objective is the epigraph variable
//!   `t` of the norm of `L` in the original units: a `SecondOrderConeT` `(t, vec L)` for
//!   [`Objective::MinFrobenius`], a `PSDTriangleConeT` `[[t I, L], [L^T, t I]] >= 0` for
//!   [`Objective::MinSpectral`].
//! - **Verification.** The returned `L` is un-scaled, `W = He(P (A + L C)) + Q` is recomputed from
//!   the caller's matrices and its eigenvalues are taken afresh: `-W` must have a Cholesky factor
//!   `R` (`lambda_max(W) = -sigma_min(R)^2 < 0`, accurate for graded `W`, see
//!   [`CrmGain::max_eig`]) and `lambda_max(W_b) <= -margin_used / 2` (symmetric eigen-solver on
//!   the balanced recomputed matrix), else [`LmiError::VerificationFailed`]. Half the margin is
//!   the allowance for the interior-point method's feasibility tolerance, which
//!   [`LmiOptions::solver_tol`] keeps about two orders below the default margin.
//!
//! # The non-strict case (thesis Remarks 12, 13 and 16)
//! When the elimination condition holds only with equality in some directions of `ker C` (the
//! outer loop of the pendulum, the 747 and GHV longitudinal, THESIS-NOTES C), no `L` makes `W`
//! negative definite. What the stability argument needs then is `W <= 0` with `W < 0` off those
//! directions (`V' <= -c |C_g e_g|^2`, so `e_gy -> 0` but not `e_g -> 0`, Remark 16). For a
//! negative semidefinite `W` a direction `v` with `v^T W v = 0` must satisfy `W v = 0`, so with
//! `T = [T_1 T_2]` orthonormal and `T_2` spanning the vanishing directions (inside `ker C`) this is
//! exactly
//!
//! ```text
//!     T^T W T = [[S11, 0], [0, 0]],   S11 <= -margin * sigma * I     (in balanced coordinates)
//! ```
//!
//! [`solve_crm_gain_partial`] solves it: the equality `W T_2 = 0` (solvable iff
//! `M^T (A^T P + P A + Q) T_2 = 0`) is eliminated exactly by a particular solution plus a
//! null-space parametrisation of `L`, and the LMI is imposed on the complement of `T_2`.
//! [`vanishing_directions`] finds `T_2` from the data.

mod problem;
pub(crate) mod sdp;

#[cfg(test)]
mod tests;

use nalgebra::DMatrix;
use thiserror::Error;

use crate::numeric::{InputFault, NumericError};

/// The data of one CRM LMI `He(P (A + L C)) + Q < 0`.
#[derive(Debug, Clone, Copy)]
pub struct CrmLmi<'a> {
    /// `A` (n x n): the inner-loop `A` of (2.20) or the outer-loop `A_g` of (3.26).
    pub a: &'a DMatrix<f64>,
    /// `C` (p x n): the measured-output matrix.
    pub c: &'a DMatrix<f64>,
    /// `P = P^T > 0` (n x n), fixed beforehand ((2.24) or (3.50)).
    pub p: &'a DMatrix<f64>,
    /// `Q = Q^T` (n x n), usually `>= 0`; any symmetric `Q` is accepted.
    pub q: &'a DMatrix<f64>,
}

/// What to minimise among the gains that satisfy the LMI.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Objective {
    /// Minimum Frobenius norm `||L||_F` (in the caller's units); a second-order cone.
    #[default]
    MinFrobenius,
    /// Minimum spectral norm `||L||_2` (in the caller's units); a PSD cone of order `n + p`.
    MinSpectral,
}

/// Options of the LMI solve.
#[derive(Debug, Clone, PartialEq)]
pub struct LmiOptions {
    /// Required decay, relative: `W_b <= -margin * sigma * I` in balanced coordinates (see the
    /// module docs). Must be positive, and well above [`LmiOptions::solver_tol`] (about 100x):
    /// the verification requires half of it to survive the solver's feasibility tolerance.
    /// Default `1e-6`.
    pub margin: f64,
    /// Objective. Default [`Objective::MinFrobenius`].
    pub objective: Objective,
    /// Partial problem only: how far from zero the forced equality `W T_2 = 0` may be, relative
    /// to `sigma` in balanced coordinates (`||W_b T_2b||_F / sigma`). The data condition
    /// `M^T (A^T P + P A + Q) T_2 = 0` comes out of other computations with rounding, so it can
    /// only hold to such a tolerance. Default `1e-8`.
    pub equality_tol: f64,
    /// Clarabel's gap and feasibility tolerances (`tol_gap_abs`, `tol_gap_rel`, `tol_feas`).
    /// Default `1e-9`, two orders below the default margin, which is what makes the verification
    /// at half the margin pass for a solution on the margin's boundary.
    pub solver_tol: f64,
    /// Clarabel's iteration limit. Default 200.
    pub max_iter: u32,
}

impl Default for LmiOptions {
    fn default() -> Self {
        LmiOptions {
            margin: 1e-6,
            objective: Objective::MinFrobenius,
            equality_tol: 1e-8,
            solver_tol: 1e-9,
            max_iter: 200,
        }
    }
}

/// What clarabel reported.
#[derive(Debug, Clone, PartialEq)]
pub struct SolverReport {
    /// Clarabel's status (`Solved`, `AlmostSolved`, ...), or `NotRun` when the equality
    /// constraints of a partial problem leave no free variable.
    pub status: String,
    pub iterations: u32,
    /// Primal and dual objective, converted to the norm of `L` in the caller's units.
    pub primal_objective: f64,
    pub dual_objective: f64,
    /// Clarabel's primal and dual residuals (of the scaled problem).
    pub primal_residual: f64,
    pub dual_residual: f64,
    /// Wall-clock time of the solve, seconds.
    pub solve_time: f64,
    /// Number of free scalar unknowns the SDP had (`n p` for the strict problem).
    pub free_variables: usize,
}

/// A verified CRM gain.
#[derive(Debug, Clone, PartialEq)]
pub struct CrmGain {
    /// The gain `L` (n x p), in the caller's units.
    pub l: DMatrix<f64>,
    /// `lambda_max(He(P (A + L C)) + Q)`, recomputed from the caller's matrices after the solve.
    /// Negative. Taken as `-sigma_min(R)^2` from the Cholesky factor `-W = R^T R` (one-sided
    /// Jacobi SVD), which is accurate to relative precision when `W` is graded; a plain symmetric
    /// eigen-solver is only accurate to `eps ||W||`, more than `|lambda_max|` for GHV-like data.
    pub max_eig: f64,
    /// `lambda_max(Delta^{-1/2} W Delta^{-1/2})`, the same matrix in balanced coordinates, where
    /// the margin is measured. At most `-margin_used / 2`.
    pub balanced_max_eig: f64,
    /// The norm of the objective (`||L||_F` or `||L||_2`), recomputed from `l`.
    pub norm: f64,
    /// The decay imposed, `margin * sigma`: `Delta^{-1/2} W Delta^{-1/2} <= -margin_used * I`.
    pub margin_used: f64,
    /// `sigma`, the scale of the balanced problem (see the module docs).
    pub scale: f64,
    pub solver: SolverReport,
}

/// A verified gain of the non-strict (partial) problem.
#[derive(Debug, Clone, PartialEq)]
pub struct PartialCrmGain {
    /// The gain `L` (n x p), in the caller's units.
    pub l: DMatrix<f64>,
    /// `lambda_max(V^T W_b V)` with `V` an orthonormal basis of the balanced complement of
    /// `T_2`: the block that must be negative definite. At most `-margin_used / 2`.
    pub strict_max_eig: f64,
    /// `lambda_max(W)` of the whole recomputed `W`: zero up to rounding and the equality
    /// tolerance (reported, not required to be negative).
    pub full_max_eig: f64,
    /// `||W_b T_2b||_F / sigma`, the recomputed violation of the equality.
    pub equality_residual: f64,
    /// Number of vanishing directions (columns of `T_2` after orthonormalisation).
    pub vanishing_dim: usize,
    /// The norm of the objective, recomputed from `l`.
    pub norm: f64,
    /// `margin * sigma`, as for [`CrmGain::margin_used`].
    pub margin_used: f64,
    pub scale: f64,
    pub solver: SolverReport,
}

/// Why no verified gain could be returned.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LmiError {
    /// An operand of the wrong shape, with NaN or an infinity, or (`P`, `Q`) not symmetric.
    #[error(transparent)]
    Input(#[from] InputFault),

    /// The problem has no states.
    #[error("the LMI has no states (A is 0x0)")]
    Empty,

    /// `P` is not (numerically) positive definite. The balanced test is the one that decides:
    /// `lambda_min(P_b) > tol * lambda_max(P_b)` with `P_b` of unit diagonal.
    #[error(
        "P must be positive definite: lambda_min(P) = {min_eigenvalue:e}, balanced \
         lambda_min/lambda_max = {balanced_ratio:e} (needs > {tol:e})"
    )]
    NotPositiveDefinite {
        min_eigenvalue: f64,
        balanced_ratio: f64,
        tol: f64,
    },

    /// An option is out of range.
    #[error("option {what} = {value} is out of range ({expected})")]
    InvalidOption {
        what: &'static str,
        value: f64,
        expected: &'static str,
    },

    /// The elimination condition fails: no `L` exists (with the margin).
    #[error(
        "no L satisfies He(P(A + L C)) + Q < 0 with the margin: the elimination condition \
         lambda_max(M^T (A^T P + P A + Q) M) is {elimination_max_eig:e} (balanced: \
         {balanced_max_eig:e}, must be below {required_below:e})"
    )]
    Infeasible {
        /// [`elimination_condition`]: `lambda_max(M^T (A^T P + P A + Q) M)`, orthonormal
        /// `M = C^perp`, original coordinates (for the partial problem: on the complement of the
        /// vanishing directions inside `ker C`).
        elimination_max_eig: f64,
        /// The same in balanced coordinates, the number compared with `required_below`.
        balanced_max_eig: f64,
        /// `-margin_used`.
        required_below: f64,
    },

    /// Partial problem: a column of `T_2` is not in `ker C` (`||C_b T_2b||_F / ||C_b||_F`).
    #[error(
        "the vanishing directions must lie in ker C: relative ||C T_2|| = {residual:e} exceeds \
         {tol:e}"
    )]
    VanishingNotInKernel { residual: f64, tol: f64 },

    /// Partial problem: `T_2` does not have full column rank.
    #[error("the vanishing directions ({columns} columns) have rank {rank}")]
    VanishingRankDeficient { columns: usize, rank: usize },

    /// Partial problem: `W T_2 = 0` cannot hold for any `L`, because
    /// `M^T (A^T P + P A + Q) T_2 != 0` (`residual` = `||M_b^T W_b0 T_2b||_F / sigma`).
    #[error(
        "W T_2 = 0 has no solution L: ||M^T (A^T P + P A + Q) T_2|| relative to the scale is \
         {residual:e} > {tol:e}"
    )]
    EqualityInconsistent { residual: f64, tol: f64 },

    /// Clarabel did not return a solution although the problem is feasible by the elimination
    /// test.
    #[error(
        "the SDP solver stopped with status {status} after {iterations} iterations (primal \
         residual {primal_residual:e}, dual residual {dual_residual:e})"
    )]
    SolverFailed {
        status: String,
        iterations: u32,
        primal_residual: f64,
        dual_residual: f64,
    },

    /// The recomputed inequality does not hold for the returned `L`.
    #[error(
        "the solver's L fails verification: lambda_max(He(P(A + L C)) + Q) = {max_eig:e}, \
         balanced {balanced_max_eig:e} (must be < 0 and <= {required_below:e})"
    )]
    VerificationFailed {
        max_eig: f64,
        balanced_max_eig: f64,
        required_below: f64,
    },

    /// Partial problem: the recomputed equality `W T_2 = 0` does not hold for the returned `L`.
    #[error(
        "the solver's L fails verification of W T_2 = 0: relative residual {residual:e} > {tol:e}"
    )]
    EqualityVerificationFailed { residual: f64, tol: f64 },

    /// A decomposition of the numeric core failed.
    #[error(transparent)]
    Numeric(#[from] NumericError),
}

/// Result alias of this module.
pub type LmiResult<T> = Result<T, LmiError>;

/// Tolerance of the symmetry checks on `P` and `Q` (relative, as in the numeric core: rounding
/// from products computed elsewhere passes, a genuinely nonsymmetric matrix does not).
pub const SYMMETRY_TOL: f64 = 1e-8;

/// `P` counts as positive definite when `lambda_min(P_b) > PD_TOL * lambda_max(P_b)` for the
/// unit-diagonal `P_b`: below that ratio (condition number above 1e12 after balancing) the LMI is
/// not numerically meaningful in double precision.
pub const PD_TOL: f64 = 1e-12;

/// Verification threshold: the balanced max eigenvalue must be at most `-VERIFY_FRACTION *
/// margin_used`. The other half of the margin absorbs the solver's feasibility tolerance.
pub const VERIFY_FRACTION: f64 = 0.5;

/// `lambda_max(M^T (A^T P + P A + Q) M)` with `M` an orthonormal basis of `ker C` (the numeric
/// core's [`crate::numeric::right_annihilator`], default rank tolerance). By the elimination
/// lemma an `L` with `He(P (A + L C)) + Q < 0` exists iff this is negative. `-inf` when `C` has full column
/// rank (`M` empty: every symmetric matrix is reachable through `L`).
///
/// The value depends on the (orthonormal) basis only through rotations, so it is well defined;
/// its magnitude is in the units of `P A`. The solver itself decides with the balanced version
/// (see [`LmiError::Infeasible`]).
pub fn elimination_condition(lmi: &CrmLmi) -> LmiResult<f64> {
    let data = problem::Validated::new(lmi)?;
    let m = problem::kernel(&data.c)?;
    if m.ncols() == 0 {
        return Ok(f64::NEG_INFINITY);
    }
    let w0 = problem::he(&(&data.p * &data.a)) + &data.q;
    problem::sym_max_eig(&(m.transpose() * w0 * &m))
}

/// Solve `He(P (A + L C)) + Q <= -margin` (in the balanced sense of the module docs) for `L`,
/// minimising the chosen norm, and verify the result from the caller's matrices.
pub fn solve_crm_gain(lmi: &CrmLmi, opts: &LmiOptions) -> LmiResult<CrmGain> {
    let sol = problem::solve(lmi, None, opts)?;
    Ok(CrmGain {
        l: sol.l,
        max_eig: sol.full_max_eig,
        balanced_max_eig: sol.strict_max_eig,
        norm: sol.norm,
        margin_used: sol.margin_used,
        scale: sol.scale,
        solver: sol.solver,
    })
}

/// The non-strict problem of thesis Remarks 12/13/16: find `L` with `W T_2 = 0` and `W`
/// negative definite (with the margin, balanced) on the complement of `T_2`, so that
/// `W <= 0` with kernel exactly `span(T_2)`. `vanishing` (n x k) spans the directions where the
/// elimination condition holds with equality; it must lie in `ker C` (its columns are
/// orthonormalised here; a `n x 0` matrix gives the strict problem). See
/// [`vanishing_directions`] to compute it.
pub fn solve_crm_gain_partial(
    lmi: &CrmLmi,
    vanishing: &DMatrix<f64>,
    opts: &LmiOptions,
) -> LmiResult<PartialCrmGain> {
    let sol = problem::solve(lmi, Some(vanishing), opts)?;
    Ok(PartialCrmGain {
        l: sol.l,
        strict_max_eig: sol.strict_max_eig,
        full_max_eig: sol.full_max_eig,
        equality_residual: sol.equality_residual,
        vanishing_dim: sol.vanishing_dim,
        norm: sol.norm,
        margin_used: sol.margin_used,
        scale: sol.scale,
        solver: sol.solver,
    })
}

/// The directions of `ker C` in which the elimination condition is (numerically) not strict:
/// with `M_b` an orthonormal basis of `ker C_b` in balanced coordinates, the eigenvectors of
/// `M_b^T W_b0 M_b / sigma` whose eigenvalue is `>= -rel_tol`, mapped back to the caller's
/// coordinates and orthonormalised (n x k, `k = 0` when the condition is strict). These are the
/// `T_2` of [`solve_crm_gain_partial`]. `rel_tol` is relative to the scale `sigma`, so pick it
/// between the rounding of the data and the margin (e.g. `1e-9`).
pub fn vanishing_directions(lmi: &CrmLmi, rel_tol: f64) -> LmiResult<DMatrix<f64>> {
    if !rel_tol.is_finite() || rel_tol < 0.0 {
        return Err(LmiError::InvalidOption {
            what: "rel_tol",
            value: rel_tol,
            expected: "finite and >= 0",
        });
    }
    let data = problem::Validated::new(lmi)?;
    let bal = problem::Balanced::new(&data)?;
    bal.vanishing_directions(rel_tol)
}

/// `lambda_max(He(P (A + L C)) + Q)` for a given `L`, computed the way the solver verifies its
/// own result (accurate for graded matrices, see [`CrmGain::max_eig`]), for callers that want to
/// re-check a stored gain.
pub fn crm_residual_max_eig(lmi: &CrmLmi, l: &DMatrix<f64>) -> LmiResult<f64> {
    let data = problem::Validated::new(lmi)?;
    if l.shape() != (data.n, data.p_out) {
        return Err(InputFault::DimensionMismatch {
            what: "L",
            expected: (data.n, data.p_out),
            found: l.shape(),
        }
        .into());
    }
    problem::check_finite("L", l)?;
    let w = problem::crm_matrix(&data, l);
    Ok(problem::graded_max_eig(&w)?.0)
}
