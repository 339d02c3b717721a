//! Dense numerical core of the synthesis: Riccati and LQR, Lyapunov and Sylvester equations,
//! SVD-based ranks, annihilators and inverses, structural tests, transmission zeros, the matrix
//! exponential and eigenvalue helpers, all on `nalgebra::DMatrix<f64>`.
//!
//! Every routine validates its input (shape, finiteness, symmetry where required) and returns a
//! [`NumericError`] instead of panicking; every solver returns the residual it achieved so that
//! certificates can quote it. Conventions follow the thesis (Wiese 2016): `u = K_x^T x`,
//! orthonormal annihilators as in its Appendix B, `A^T P + P A + Q = 0` for Lyapunov.

pub mod care;
pub mod eig;
pub mod error;
pub mod expm;
pub(crate) mod faer_bridge;
pub mod inverses;
pub mod lqr;
pub mod lyapunov;
pub mod marginal;
pub mod structure;
pub mod subspace;
mod svd;

#[cfg(test)]
mod faer_compare;
pub mod zeros;

pub(crate) mod validate;

#[cfg(test)]
mod test_util;

pub use care::{care, care_residual, care_with, CareOptions, CareSolution};
pub use eig::{
    eigenvalues, is_hurwitz, spectral_abscissa, spectral_norm, symmetric_eigenvalues,
    symmetric_max_eigenvalue, symmetric_min_eigenvalue, symmetric_min_max, symmetric_part,
    HurwitzCheck,
};
pub use error::{InputFault, NumResult, NumericError};
pub use expm::{expm, zoh};
pub use inverses::{inverse, left_inverse, pseudo_inverse, pseudo_inverse_with_tol, right_inverse};
pub use lqr::{lqr, lqr_with, LqrSolution};
pub use lyapunov::{
    lyapunov, lyapunov_dual, lyapunov_residual, sylvester, sylvester_residual, LyapunovSolution,
    SylvesterSolution,
};
pub use marginal::{marginal_tolerance, zero_eigenvalue_index};
pub use structure::{
    controllability_pbh, controllability_pbh_with_tol, controllability_rank,
    controllability_rank_with_tol, detectability_pbh, detectability_pbh_with_tol,
    observability_pbh, observability_pbh_with_tol, observability_rank, observability_rank_with_tol,
    stabilisability_pbh, stabilisability_pbh_with_tol, PbhMode, PbhReport, DEFAULT_STRUCTURE_TOL,
};
pub use subspace::{
    default_rank_tol, left_annihilator, left_annihilator_with_tol, range_basis,
    range_basis_with_tol, rank, rank_report, rank_with_tol, right_annihilator,
    right_annihilator_with_tol, singular_values, RankReport,
};
pub use zeros::{
    rosenbrock_rank_gap, transmission_zeros, transmission_zeros_with_tol, ZerosReport,
};
