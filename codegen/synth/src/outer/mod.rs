//! The outer loop of thesis ch. 3: the forward-loop reference model (3.16)-(3.18), the assembled
//! reference model (3.13)-(3.14), and the outer-loop gains `S_g`, `L_g`, `L_y` of Sec. 3.1-3.5,
//! with a certificate that re-checks the stability argument (3.83)-(3.88) on the final matrices.
//!
//! The entry points take plain matrices ([`OuterInput`]): the augmented inner plant (2.4), the
//! inner design (`K_x`, `S_1`, `P_x`, `L` and the `N`, `M`, `X` of Sec. 2.2.2) and the
//! kinematics (1.4) with the coupling `B_d = [B_gd; 0]` of (3.1).
//!
//! # Corrected formulas (THESIS-NOTES A)
//! The proof needs the cross term of (3.87) to vanish:
//!
//! ```text
//!     (B_g + L_y C)^T P_g + P_x (B_cmd S_g C_g + B_d) = 0.
//! ```
//!
//! The printed (3.23)/(3.25), (3.27), (3.34)/(3.40), (3.35) and (3.82) drop the `P_x` in front of
//! `B_d`. Left-multiplying the equation by `M^T` (`C M = 0`, `M^T P_x = M^T N^T X N` by (2.24))
//! and right-multiplying by `Pi_B = C_g^{T perp}` gives what is implemented:
//!
//! ```text
//!   Pi_A = M^T B_g^T,  Pi_B = C_g^{T perp},  Pi_C = -M^T P_x B_d Pi_B                 (3.40)
//!   S_g  = -(M^T P_x B_cmd)^{-1 | -1 right} M^T (B_g^T P_g + P_x B_d) C_g^{-1 right}  (3.35), (3.38)
//!   L_y  = -(B_g + P_g^{-1} (B_cmd S_g C_g + B_d)^T P_x) C^{-1 right}                  (3.82)
//! ```
//!
//! (`M^T P_x B_cmd` is the thesis's `M^T N^T X N B_cmd` when `P_x` is (2.24); the certificate
//! reports the difference.) [`Formulas::Printed`] gives the printed forms, so that a test can show
//! that they fail the cross-term certificate when `B_d != 0` (pendulum).
//!
//! # The non-strict case (Remarks 12, 13, 16; THESIS-NOTES C)
//! When (3.76)/(3.81) hold only with equality (pendulum, 747, GHV longitudinal), some directions
//! of `ker C_g` have `e^T He(P_g A_g) e = 0` whatever `L_g` is. There `Q_g` must vanish too, and
//! `L_g` is found by the partial LMI (`synth::lmi::solve_crm_gain_partial`): `W T_2 = 0` on those
//! directions `T_2`, `W < 0` on their complement, with `W = He(P_g (A_g + L_g C_g)) + Q_g`. The
//! Lyapunov argument then gives `e_gy -> 0`, not `e_g -> 0` (Remark 16); the design says so in its
//! notes.
//!
//! # `X_D` chosen automatically
//! `X_D12 = P_A Pi_C P_B^T` (3.53) is fixed; a user's `X_D` is kept with that block replaced.
//! With `B_d = 0`, or when (3.44) is rank deficient (no `P`, no `X_D`), `P_g` is solved from
//! (3.41)-(3.42) directly (`direct.rs`): balanced by the outer states' magnitudes in the
//! reference model (so the choice does not depend on the spec's units), least condition number,
//! half the largest decay (3.42) admits, and with `B_d = 0` (where the scale is free and `S_g` is
//! linear in it) scaled so that `||S_g C_g D^-1|| = ||D_f2 D^-1||`: the outer-error feedback as
//! large as the reference model's own feedback of the outer states, which the forward-loop
//! weights set. Otherwise, with `B_d != 0`, the free blocks of (3.72) come from two small SDPs on
//! `P_g = P^{-1} X_D P^{-T}` (clarabel): stage 1 finds the smallest condition number `kappa*` any
//! admissible `P_g` has (homogenised, so the limit `X_D -> infinity` is included), stage 2 the
//! smallest `P_g` (in `lambda_max`) with `cond(P_g) <= 2 kappa*`, both subject to (3.71) (Case i
//! with a decay rate of half the spectral abscissa of `Pbar_22`; Case ii with half the margin of
//! (3.81)). The scale matters because `S_g` grows with `P_g`.
//!
//! # `Q_g` chosen automatically
//! The directions are classified by the generalised eigenvalues `rho_i` of
//! `(Pi_B^T He(P_g A_g) Pi_B, Pi_B^T P_g Pi_B)` (decay rates of `e_g^T P_g e_g` on `ker C_g`, in
//! 1/s, independent of the units of the states): `rho_i >= -tol` vanish, and `T_2` is their span.
//! With `G = Pi_B^T P_g Pi_B`, `V` the `G`-orthonormal eigenvectors and
//! `D = G V diag(w_i) V^T G`,
//!
//! ```text
//!     Q_g = w P_g - P_g Pi_B G^{-1} (w G - D) G^{-1} Pi_B^T P_g,
//!     w = |alpha(Abar_m)|,   w_i = 0 (vanishing),  min(w, |rho_i| / 2) (strict).
//! ```
//!
//! So `Pi_B^T Q_g Pi_B = D`: on `ker C_g` the required decay is at most half of what `A_g` offers
//! there (and zero on `T_2`, so `Q_g T_2 = 0`), off it the slowest reference-model rate `w`, which
//! `L_g` provides. `Q_g >= 0` (a `P_g`-weighted projection plus `D`); with no vanishing direction
//! and `w_i = w` it is `w P_g`.
//!
//! # The nominal closed loop
//! State `[x; x_g; x_m; x_gm; x_fm]` (plant (3.1) with `Lambda = I`, `Psi = 0`, kinematics (1.4),
//! inner reference model (3.2), outer reference model (3.4), forward loop (3.16)), with
//! `u = K_x^T x_m`, `z_p,cmd = r + S_g e_gy` (3.19), `r = Kbar^T xbar_m` (3.16) and the command
//! `z_g,cmd` as input. In the error coordinates `(e_x, e_g)` it is block triangular with
//! (3.83) and `Abar_m`, so its spectrum is theirs together; the matrix is assembled in plant
//! coordinates and its eigenvalues taken directly.

mod direct;
pub(crate) mod sdp;
mod xd;

#[cfg(test)]
pub(crate) mod fixture;
#[cfg(test)]
mod tests;

use nalgebra::{Complex, DMatrix};
use thiserror::Error;

use crate::lmi::{self, CrmGain, CrmLmi, LmiError, LmiOptions, PartialCrmGain};
use crate::numeric::validate;
use crate::numeric::{self, InputFault, NumericError};

pub use xd::XdSource;
use xd::{abscissa, he, norm2, sym, F371};

/// Dense matrix type of the synthesis.
pub type Mat = DMatrix<f64>;

/// Everything the outer-loop design needs, as plain matrices. Shapes (thesis symbols): `A` n x n,
/// `B` n x m, `B_cmd` n x n_ep, `C` p x n, `K_x` n x m, `S_1` m x p, `P_x` n x n, `L` n x p,
/// `N` (n - m) x n, `M` n x (n - p), `X` (n - m) x (n - m), `B_d` n x n_g, `B_g` n_g x n,
/// `A_g` n_g x n_g, `C_g` p_g x n_g, `C_gz` n_eg x n_g, `Q_f` (n + n_g + n_eg) square,
/// `R_f` n_ep x n_ep, `X_D`, `P_Lambda`, `Q_g` n_g x n_g.
#[derive(Debug, Clone, Copy)]
pub struct OuterInput<'a> {
    pub a: &'a Mat,
    pub b: &'a Mat,
    pub b_cmd: &'a Mat,
    pub c: &'a Mat,
    pub k_x: &'a Mat,
    pub s1: &'a Mat,
    pub p_x: &'a Mat,
    pub l: &'a Mat,
    pub n: &'a Mat,
    pub m: &'a Mat,
    pub x: &'a Mat,
    pub b_d: &'a Mat,
    pub b_g: &'a Mat,
    pub a_g: &'a Mat,
    pub c_g: &'a Mat,
    pub c_gz: &'a Mat,
    pub q_f: &'a Mat,
    pub r_f: &'a Mat,
    /// `None`: see "`X_D` chosen automatically" above.
    pub x_d: Option<&'a Mat>,
    /// `None`: `P_A = (Pi_A Pi_A^T)^{-1/2}`, `P_B = I`, `P_N = I`.
    pub p_lambda: Option<&'a Mat>,
    /// `None`: see "`Q_g` chosen automatically" above.
    pub q_g: Option<&'a Mat>,
}

/// Which formulas for `Pi_C`, `S_g`, `L_y`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Formulas {
    /// With the `P_x` in front of `B_d` (THESIS-NOTES A). The default.
    #[default]
    Corrected,
    /// As printed: (3.40) `Pi_C = -M^T B_d Pi_B`, (3.35) with `M^T N^T X N B_cmd` and
    /// `M^T (B_g^T P_g + B_d)`, (3.82) with `P_g^{-1} B_d^T`. Coincides with the corrected forms
    /// when `B_d = 0`.
    Printed,
}

/// Options of the outer-loop design.
#[derive(Debug, Clone)]
pub struct OuterOptions {
    pub formulas: Formulas,
    /// Options of the `L_g` LMI (3.26).
    pub lmi: LmiOptions,
    /// A user-given forward-loop gain `Kbar` ((n + n_g + n_eg) x n_ep, (3.17)) instead of the LQR.
    pub forward_gain: Option<Mat>,
    /// Relative tolerance of the strict / non-strict decisions (Theorem 5, the vanishing
    /// directions of (3.42)). Default 1e-9.
    pub strict_tol: f64,
    /// Bound of the relative cross-term residual. Default 1e-9.
    pub cross_term_tol: f64,
    /// Largest accepted `cond(P_g)` (the LMI solver refuses worse). Default 1e12.
    pub max_cond_p_g: f64,
    /// The controller's sample rate, when known: a larger automatic `X_D` ([`robust_scale`]) is
    /// taken only if the loop it gives still samples stably at it (the caller's sampled-data
    /// check would refuse it otherwise).
    pub sample_rate_hz: Option<f64>,
}

impl Default for OuterOptions {
    fn default() -> Self {
        OuterOptions {
            formulas: Formulas::Corrected,
            lmi: LmiOptions::default(),
            forward_gain: None,
            strict_tol: 1e-9,
            cross_term_tol: 1e-9,
            max_cond_p_g: 1e12,
            sample_rate_hz: None,
        }
    }
}

/// Dimensions in the thesis's symbols.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OuterDims {
    pub n: usize,
    pub m: usize,
    pub p: usize,
    pub n_ep: usize,
    pub n_g: usize,
    pub p_g: usize,
    pub n_eg: usize,
    /// `n_f = n_eg` (3.16).
    pub n_f: usize,
}

impl OuterDims {
    /// Size of the reference-model state `xbar_m = [x_m; x_gm; x_fm]`.
    pub fn n_bar(&self) -> usize {
        self.n + self.n_g + self.n_f
    }
}

/// The size cases of Sec. 3.1.3.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OuterCase {
    /// `n - p = n_ep`: `M^T P_x B_cmd` square, (3.35).
    I,
    /// `n - p < n_ep`: `M^T P_x B_cmd` wide, right inverse, (3.38).
    II,
}

/// Strictness of a condition.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Strictness {
    Strict,
    NonStrict,
    Failing,
}

/// Which route of Sec. 3.2.4 makes (3.42) hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Theorem5Route {
    /// `n_g = p_g`: `C_g` has full column rank, (3.42) is empty.
    Vacuous,
    /// Case i: `Pbar_22` Hurwitz, (3.76) strict.
    StablePbar22,
    /// Case ii: `Pbar_22` not Hurwitz, (3.81) strict.
    CrossTerm381,
    /// (3.76) and (3.81) hold with equality (Remarks 12, 13, 16).
    NonStrict,
    /// (3.44) is rank deficient, so (3.76)/(3.81) are not defined: `P_g` satisfies (3.41)-(3.42)
    /// directly (the strictness follows from its rates on `ker C_g`).
    Direct,
}

/// Theorem 5's conditions with the numbers that decided them.
#[derive(Debug, Clone, PartialEq)]
pub struct Theorem5 {
    pub n_minus_p: usize,
    pub n_ep: usize,
    pub n_g: usize,
    pub p_g: usize,
    /// Rank of `[Pi_A; Pi_B^T]` (3.44) and its shape; full means `rank = rows <= cols`.
    pub rank_344: usize,
    pub shape_344: (usize, usize),
    /// Smallest singular value of (3.44) relative to the largest.
    pub sigma_344: f64,
    /// (3.76): spectral abscissa of `Pbar_22` (3.74) (1/s; `Pbar` is similar to `A_g^T`), and
    /// the eigenvalues.
    pub cond_376: f64,
    pub eig_376: Vec<Complex<f64>>,
    /// (3.81): `lambda_max(He(Pbar_21 X_D12))` (3.77) with this design's `P_A`, `P_B` (its sign is
    /// independent of them, Lemma 7).
    pub cond_381: f64,
    /// Tolerances the two were compared with.
    pub tol_376: f64,
    pub tol_381: f64,
    pub strictness: Strictness,
    pub route: Theorem5Route,
}

/// The forward loop (3.16)-(3.18) and the assembled reference model (3.13)-(3.14).
#[derive(Debug, Clone, PartialEq)]
pub struct ForwardLoop {
    /// `Kbar = [D_f3 D_f2 C_fm]^T` (3.17), `(n + n_g + n_f) x n_ep`.
    pub k_bar: Mat,
    /// `Abar` of (3.11) with `A_fm = 0`, `B_f2 = -C_gz`, `B_f3 = 0` (THESIS-NOTES C).
    pub a_bar: Mat,
    /// `Bbar = [B_cmd; 0; 0]`.
    pub b_bar: Mat,
    /// `Bbar_m = Bbar_cmd = [0; 0; I]` (`B_f1 = I`, `D_f1 = 0`).
    pub b_bar_m: Mat,
    /// `Abar_m = Abar + Bbar Kbar^T` (3.14).
    pub a_bar_m: Mat,
    pub eigenvalues: Vec<Complex<f64>>,
    pub spectral_abscissa: f64,
    /// Relative Riccati residual of the LQR; `None` for a user-given `Kbar`.
    pub lqr_residual: Option<f64>,
}

impl ForwardLoop {
    /// `D_f3` (n_ep x n), `D_f2` (n_ep x n_g), `C_fm` (n_ep x n_f) of (3.17).
    pub fn blocks(&self, d: &OuterDims) -> (Mat, Mat, Mat) {
        let kt = self.k_bar.transpose();
        (
            kt.columns(0, d.n).into_owned(),
            kt.columns(d.n, d.n_g).into_owned(),
            kt.columns(d.n + d.n_g, d.n_f).into_owned(),
        )
    }
}

/// How `L_g` was obtained.
#[derive(Debug, Clone, PartialEq)]
pub enum LgSolve {
    /// The strict LMI (3.26).
    Strict(CrmGain),
    /// The partial LMI of the non-strict case.
    Partial(PartialCrmGain),
}

/// The nominal closed loop (see the module docs for the state).
#[derive(Debug, Clone, PartialEq)]
pub struct ClosedLoop {
    /// Blocks of the state vector in order, with their sizes.
    pub layout: Vec<(&'static str, usize)>,
    pub a: Mat,
    /// Input matrix of `z_g,cmd`.
    pub b: Mat,
    pub eigenvalues: Vec<Complex<f64>>,
    pub spectral_abscissa: f64,
    /// The error dynamics (3.83) with `Psi = 0`.
    pub error_eigenvalues: Vec<Complex<f64>>,
    pub error_spectral_abscissa: f64,
}

/// One certificate entry: a condition with its measured value and bound.
pub use crate::certificate::Check;

#[derive(Debug, Clone, PartialEq)]
pub struct OuterDesign {
    pub dims: OuterDims,
    pub formulas: Formulas,
    pub forward: ForwardLoop,
    pub case: OuterCase,
    pub theorem5: Theorem5,
    /// (3.40) (`Pi_C` as selected by [`Formulas`]).
    pub pi_a: Mat,
    pub pi_b: Mat,
    pub pi_c: Mat,
    /// Blocks of `P_Lambda` (3.47) and whether they were given.
    pub p_a: Mat,
    pub p_b: Mat,
    pub p_n: Mat,
    pub p_lambda_given: bool,
    /// `P` (3.48) and `Pbar = P A_g^T P^{-1}` (3.60).
    pub p: Mat,
    pub p_bar: Mat,
    /// `X_D` (3.72) with `X_D12` from (3.53).
    pub x_d: Mat,
    pub x_d_source: XdSource,
    /// `P_g` (3.50) and its condition number.
    pub p_g: Mat,
    pub p_g_cond: f64,
    /// Generalised eigenvalues of `(Pi_B^T He(P_g A_g) Pi_B, Pi_B^T P_g Pi_B)`, ascending (1/s).
    pub outer_rates: Vec<f64>,
    /// `T_2` (n_g x k): directions of `ker C_g` where (3.42) is not strict; empty when strict.
    pub vanishing: Mat,
    pub q_g: Mat,
    pub q_g_given: bool,
    /// (3.35)/(3.38).
    pub s_g: Mat,
    /// From (3.26).
    pub l_g: Mat,
    pub l_g_solve: LgSolve,
    /// (3.82).
    pub l_y: Mat,
    pub a_g_lg_eigenvalues: Vec<Complex<f64>>,
    /// The plant matrices of the outer loop, kept for the report and the runtime.
    pub b_d: Mat,
    pub b_g: Mat,
    pub a_g: Mat,
    pub c_g: Mat,
    pub c_gz: Mat,
    pub closed_loop: ClosedLoop,
    /// Loop-at-input margins of `closed_loop` broken at the plant inputs
    /// ([`crate::margins::hierarchical_loop`]): what [`robust_scale`] judges each candidate by and
    /// what the design reports, computed once per design.
    pub whole_loop_margins: Result<Vec<crate::margins::InputMargin>, crate::margins::MarginError>,
    /// Relative cross-term residual (the number behind the certificate's first check).
    pub cross_term_residual: f64,
    pub checks: Vec<Check>,
    pub notes: Vec<String>,
}

impl OuterDesign {
    /// `Lbar_y = [L; L_y; 0]` of (3.11), for the limiter's bound (3.107).
    pub fn l_bar_y(&self, l: &Mat) -> Mat {
        let d = &self.dims;
        let mut out = Mat::zeros(d.n_bar(), l.ncols());
        if l.nrows() == d.n && self.l_y.ncols() == l.ncols() {
            out.view_mut((0, 0), (d.n, l.ncols())).copy_from(l);
            out.view_mut((d.n, 0), (d.n_g, l.ncols()))
                .copy_from(&self.l_y);
        }
        out
    }

    /// `Lbar_g = [0; L_g; 0]` of (3.11).
    pub fn l_bar_g(&self) -> Mat {
        let d = &self.dims;
        let mut out = Mat::zeros(d.n_bar(), d.p_g);
        out.view_mut((d.n, 0), (d.n_g, d.p_g)).copy_from(&self.l_g);
        out
    }

    /// The failing hard checks.
    pub fn failed_hard(&self) -> Vec<Check> {
        self.checks
            .iter()
            .filter(|c| c.hard && !c.holds)
            .cloned()
            .collect()
    }
}

/// Why no certified outer loop could be designed. Every variant carries the numbers.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum OuterError {
    /// An operand of the wrong shape, with NaN or an infinity, or not symmetric.
    #[error(transparent)]
    Input(#[from] InputFault),

    #[error(
        "M must be an orthonormal basis of ker C (M = C^T perp of Sec. 2.2.1): relative ||C M|| \
         = {c_m:e}, ||M^T M - I|| = {orthonormality:e}"
    )]
    NotAnnihilator { c_m: f64, orthonormality: f64 },

    #[error("{what} ({rows}x{cols}) must have full row rank, its rank is {rank}")]
    RankDeficient {
        what: &'static str,
        rows: usize,
        cols: usize,
        rank: usize,
    },

    #[error(
        "Case III of Sec. 3.1.3 (n - p = {n_minus_p} > n_ep = {n_ep}): M^T N^T X N B_cmd is tall, \
         S_g has not the degrees of freedom to satisfy (3.30); Theorem 5 needs n - p <= n_ep \
         (regulate more inner outputs or measure more inner states)"
    )]
    CaseIII { n_minus_p: usize, n_ep: usize },

    #[error(
        "n - p = {n_minus_p} >= n_g = {n_g}: this is the case of Appendix C (Lemma 5, Remark 14), \
         which is not implemented; Theorem 5 as implemented needs n - p < n_g"
    )]
    AppendixC { n_minus_p: usize, n_g: usize },

    #[error(
        "the rank condition (3.44) fails: [Pi_A; Pi_B^T] = [M^T B_g^T; C_g^T perp T] is \
         {rows}x{cols} with rank {rank} (needs full row rank {rows} <= n_g = {cols}); relative \
         smallest singular value {sigma:e}. The outer measurements must carry information beyond \
         integrals of the inner ones (Sec. 3.2.1)"
    )]
    RankCondition344 {
        rows: usize,
        cols: usize,
        rank: usize,
        sigma: f64,
    },

    #[error(
        "M^T P_x B_cmd ({rows}x{cols}, = M^T N^T X N B_cmd) must have full row rank (Lemma 1, \
         Remark 4: X12^T N_1 B_cmd full rank); its rank is {rank}, relative smallest singular \
         value {sigma:e}{hint}"
    )]
    Lemma1 {
        rows: usize,
        cols: usize,
        rank: usize,
        sigma: f64,
        /// Why, where the plant's shape says it (a square plant), else empty.
        hint: &'static str,
    },

    #[error(
        "Theorem 5 fails: (3.76) the spectral abscissa of Pbar_22 is {cond_376:e} (must be < 0, \
         or = 0 within {tol_376:e} for the non-strict case), and (3.81) lambda_max(He(Pbar_21 \
         X_D12)) is {cond_381:e} (must be < 0 when Pbar_22 is not Hurwitz, tolerance \
         {tol_381:e}): no P_g satisfies (3.41)-(3.42)"
    )]
    Theorem5 {
        cond_376: f64,
        cond_381: f64,
        tol_376: f64,
        tol_381: f64,
    },

    #[error(
        "(3.41) has no symmetric solution: Pi_A P_g Pi_B = Pi_C (Pi_A = M^T B_g^T, Pi_B = C_g^T \
         perp, Pi_C = -M^T P_x B_d Pi_B) leaves a relative residual {residual:e} for every \
         symmetric P_g. (3.44) is rank deficient, and the coupling B_d reaches directions of \
         ker C_g that no P_g can cancel: measure those outer states, or measure the inner states \
         that drive the kinematics"
    )]
    Equation341 { residual: f64 },

    #[error(
        "no P_g > 0 satisfies (3.41)-(3.42) (Theorem 5): the SDP that solves them directly \
         ((3.44) is rank deficient) reports {status}"
    )]
    DirectInfeasible { status: String },

    #[error("P_Lambda (3.47): {reason}")]
    PLambda { reason: String },

    #[error(
        "X_D with X_D12 from (3.53) is not positive definite: lambda_min(X_D) = {min_eig:e} \
         (user X_D12 {user_x12:e} replaced by {x12:e}); enlarge X_D11/X_D22 or use X_D = auto"
    )]
    XdNotPositiveDefinite {
        min_eig: f64,
        user_x12: f64,
        x12: f64,
    },

    #[error(
        "the automatic choice of X_D (SDP, lower bound {lower_bound:e} on lambda_min(P_g)) \
         failed: solver status {status} after {iterations} iterations"
    )]
    XdAuto {
        status: String,
        iterations: u32,
        lower_bound: f64,
    },

    #[error(
        "P_g (3.50) is not usable: lambda_min = {min_eig:e}, cond = {cond:e} (must be > 0 and \
         <= {max_cond:e})"
    )]
    PgConditioning {
        min_eig: f64,
        cond: f64,
        max_cond: f64,
    },

    #[error(
        "(3.42) fails for the chosen P_g: the largest rate of Pi_B^T He(P_g A_g) Pi_B relative to \
         P_g is {rate:e} 1/s (must be <= {tol:e})"
    )]
    Condition342 { rate: f64, tol: f64 },

    #[error("{step}: {source}")]
    Lmi {
        step: &'static str,
        #[source]
        source: LmiError,
    },

    #[error("{step}: {source}")]
    Numeric {
        step: &'static str,
        #[source]
        source: NumericError,
    },

    #[error(
        "the outer-loop certificate fails: {}",
        failed.iter().map(|c| format!("{} = {:e} (needs {} {:e})", c.name, c.value, c.relation, c.bound)).collect::<Vec<_>>().join("; ")
    )]
    CertificateFailed {
        failed: Vec<Check>,
        /// The uncertified design, for inspection.
        design: Box<OuterDesign>,
    },
}

pub(crate) fn num(step: &'static str) -> impl Fn(NumericError) -> OuterError {
    move |source| OuterError::Numeric { step, source }
}

fn shape(what: &'static str, m: &Mat, r: usize, c: usize) -> Result<(), OuterError> {
    validate::check_dims(what, m, r, c)?;
    Ok(validate::check_finite(what, m)?)
}

/// Symmetric to a relative 1e-8 (the fault does not quote it), then symmetrised.
fn symmetric(what: &'static str, m: &Mat) -> Result<Mat, OuterError> {
    validate::check_symmetric_unquoted(what, m, 1e-8)?;
    Ok(sym(m))
}

fn rel(num: f64, den: f64) -> f64 {
    if den > 0.0 {
        num / den
    } else if num == 0.0 {
        0.0
    } else {
        f64::INFINITY
    }
}

/// Smallest singular value relative to the largest (the margin of a rank decision).
fn relative_smallest(r: &numeric::RankReport) -> f64 {
    let smax = r.singular_values.get(0).copied().unwrap_or(0.0);
    let smin = r
        .singular_values
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    rel(smin, smax)
}

/// `(lambda_min, lambda_max)`; `(inf, -inf)` for an empty matrix.
fn sym_min_max(m: &Mat) -> Result<(f64, f64), OuterError> {
    if m.nrows() == 0 {
        return Ok((f64::INFINITY, f64::NEG_INFINITY));
    }
    numeric::symmetric_min_max(&sym(m)).map_err(num("symmetric eigenvalues"))
}

fn validate(inp: &OuterInput) -> Result<OuterDims, OuterError> {
    let n = inp.a.nrows();
    let m = inp.b.ncols();
    let n_ep = inp.b_cmd.ncols();
    let p = inp.c.nrows();
    let n_g = inp.a_g.nrows();
    let p_g = inp.c_g.nrows();
    let n_eg = inp.c_gz.nrows();
    let d = OuterDims {
        n,
        m,
        p,
        n_ep,
        n_g,
        p_g,
        n_eg,
        n_f: n_eg,
    };
    shape("A", inp.a, n, n)?;
    shape("B", inp.b, n, m)?;
    shape("B_cmd", inp.b_cmd, n, n_ep)?;
    shape("C", inp.c, p, n)?;
    if p > n || m > n {
        return Err(InputFault::DimensionMismatch {
            what: "C and B (p <= n and m <= n are needed)",
            expected: (n, n),
            found: (p, m),
        }
        .into());
    }
    shape("K_x", inp.k_x, n, m)?;
    shape("S_1", inp.s1, m, p)?;
    shape("P_x", inp.p_x, n, n)?;
    shape("L", inp.l, n, p)?;
    shape("N", inp.n, n - m, n)?;
    shape("M", inp.m, n, n - p)?;
    shape("X", inp.x, n - m, n - m)?;
    shape("B_d", inp.b_d, n, n_g)?;
    shape("B_g", inp.b_g, n_g, n)?;
    shape("A_g", inp.a_g, n_g, n_g)?;
    shape("C_g", inp.c_g, p_g, n_g)?;
    shape("C_gz", inp.c_gz, n_eg, n_g)?;
    let nb = n + n_g + n_eg;
    shape("Q_f (forward-loop LQR weight)", inp.q_f, nb, nb)?;
    shape("R_f (forward-loop LQR weight)", inp.r_f, n_ep, n_ep)?;
    if let Some(x) = inp.x_d {
        shape("X_D", x, n_g, n_g)?;
    }
    if let Some(x) = inp.p_lambda {
        shape("P_Lambda", x, n_g, n_g)?;
    }
    if let Some(x) = inp.q_g {
        shape("Q_g", x, n_g, n_g)?;
    }
    if n_g == 0 || n_eg == 0 {
        return Err(InputFault::DimensionMismatch {
            what:
                "the outer loop needs n_g >= 1 states and n_eg >= 1 regulated outputs (A_g, C_gz)",
            expected: (1, 1),
            found: (n_g, n_eg),
        }
        .into());
    }
    Ok(d)
}

/// Design with the default options (corrected formulas).
pub fn design_outer(inp: &OuterInput) -> Result<OuterDesign, OuterError> {
    design_outer_with(inp, &OuterOptions::default())
}

/// The printed formulas (THESIS-NOTES A), for comparison: the same as [`design_outer_with`] with
/// [`Formulas::Printed`]. With `B_d != 0` this is expected to fail the cross-term certificate
/// ([`OuterError::CertificateFailed`] carries the design).
pub fn design_outer_printed(inp: &OuterInput) -> Result<OuterDesign, OuterError> {
    design_outer_with(
        inp,
        &OuterOptions {
            formulas: Formulas::Printed,
            ..OuterOptions::default()
        },
    )
}

/// The forward loop (3.16)-(3.18) and `Abar_m` (3.14). Shapes as validated by [`design_outer`].
pub(crate) fn forward_loop(
    inp: &OuterInput,
    d: &OuterDims,
    given: Option<&Mat>,
) -> Result<ForwardLoop, OuterError> {
    let (n, ng, nf) = (d.n, d.n_g, d.n_f);
    let nb = d.n_bar();
    let a_m = inp.a + inp.b * inp.k_x.transpose();
    let mut a_bar = Mat::zeros(nb, nb);
    a_bar.view_mut((0, 0), (n, n)).copy_from(&a_m);
    a_bar.view_mut((0, n), (n, ng)).copy_from(inp.b_d);
    a_bar.view_mut((n, 0), (ng, n)).copy_from(inp.b_g);
    a_bar.view_mut((n, n), (ng, ng)).copy_from(inp.a_g);
    // x_fm' = z_g,cmd - z_gm: B_f2 = -C_gz (THESIS-NOTES C), B_f3 = 0, A_fm = 0.
    a_bar
        .view_mut((n + ng, n), (nf, ng))
        .copy_from(&(-inp.c_gz));
    let mut b_bar = Mat::zeros(nb, d.n_ep);
    b_bar.view_mut((0, 0), (n, d.n_ep)).copy_from(inp.b_cmd);
    let mut b_bar_m = Mat::zeros(nb, nf);
    b_bar_m
        .view_mut((n + ng, 0), (nf, nf))
        .copy_from(&Mat::identity(nf, nf));
    let (k_bar, lqr_residual) = match given {
        Some(k) => {
            shape("Kbar (user-given forward-loop gain)", k, nb, d.n_ep)?;
            (k.clone(), None)
        }
        None => {
            let q = symmetric("Q_f", inp.q_f)?;
            let r = symmetric("R_f", inp.r_f)?;
            let s = numeric::lqr(&a_bar, &b_bar, &q, &r)
                .map_err(num("forward-loop LQR (3.16)-(3.18)"))?;
            (s.k_x, Some(s.residual))
        }
    };
    let a_bar_m = &a_bar + &b_bar * k_bar.transpose();
    let (spectral_abscissa, eigenvalues) = abscissa(&a_bar_m)?;
    Ok(ForwardLoop {
        k_bar,
        a_bar,
        b_bar,
        b_bar_m,
        a_bar_m,
        eigenvalues,
        spectral_abscissa,
        lqr_residual,
    })
}

#[derive(Clone)]
struct Classified {
    strictness: Strictness,
    route: Theorem5Route,
    cond_376: f64,
    eig_376: Vec<Complex<f64>>,
    cond_381: f64,
    tol_376: f64,
    tol_381: f64,
    f371: F371,
}

impl Classified {
    /// The direct route (direct.rs): no P, so (3.76) and (3.81) are not defined; strictness
    /// follows from the rates of the P_g found, which the caller classifies.
    fn direct(tol: f64) -> Self {
        Classified {
            strictness: Strictness::Strict,
            route: Theorem5Route::Direct,
            cond_376: f64::NAN,
            eig_376: Vec::new(),
            cond_381: f64::NAN,
            tol_376: tol,
            tol_381: 0.0,
            f371: F371::None,
        }
    }
}

/// The parametrisation of Sec. 3.2 when (3.44) has full row rank: `P` (3.48), `Pbar` (3.60),
/// `X_D12` (3.53) and Theorem 5's classification.
struct Parametrised {
    pl: xd::PLambda,
    p_mat: Mat,
    pinv: Mat,
    p_bar: Mat,
    p_bar22: Mat,
    p_bar21: Mat,
    x12: Mat,
    cl: Classified,
}

/// The parametrisation of Sec. 3.2 when (3.44) has full row rank: `P` (3.48), `Pbar` (3.60),
/// `X_D12` (3.53) and Theorem 5's classification, whose failure ends the design here.
fn parametrised(s: &Setup) -> Result<Parametrised, OuterError> {
    let (inp, st) = (s.inp, &s.st);
    let (pi_a, pi_b, pi_c) = (&st.pi_a, &st.pi_b, &st.pi_c);
    let (a, b, c_blk) = (st.a, st.b, st.c_blk);
    let n_g = pi_a.ncols();
    // (3.46)-(3.48).
    let n_perp_t = if c_blk > 0 {
        numeric::left_annihilator(&st.stack.transpose()).map_err(num("[Pi_A^T Pi_B]^perp"))?
    } else {
        Mat::zeros(0, n_g)
    };
    let pl = xd::p_lambda(inp.p_lambda, pi_a, a, b, c_blk)?;
    let p_mat = xd::assemble_p(&pl, pi_a, pi_b, &n_perp_t);
    let pinv = numeric::inverse(&p_mat).map_err(num("P of (3.48)"))?;
    let p_bar = &p_mat * inp.a_g.transpose() * &pinv;
    let p_bar22 = p_bar.view((a, a), (b, b)).into_owned();
    let p_bar21 = p_bar.view((a, 0), (b, a)).into_owned();
    // (3.53).
    let x12 = &pl.p_a * pi_c * pl.p_b.transpose();
    // Theorem 5's (3.76)/(3.81).
    let cl = classify(&p_bar22, &p_bar21, &x12, s.rate_scale, s.opts.strict_tol)?;
    if cl.strictness == Strictness::Failing {
        return Err(OuterError::Theorem5 {
            cond_376: cl.cond_376,
            cond_381: cl.cond_381,
            tol_376: cl.tol_376,
            tol_381: cl.tol_381,
        });
    }
    Ok(Parametrised {
        pl,
        p_mat,
        pinv,
        p_bar,
        p_bar22,
        p_bar21,
        x12,
        cl,
    })
}

impl Parametrised {
    /// X_D (3.72): the user's with X_D12 from (3.53), or the automatic SDP of xd.rs (B_d != 0;
    /// with B_d = 0 the caller takes the direct route).
    #[allow(clippy::too_many_arguments)]
    fn choose_x_d(
        &self,
        inp: &OuterInput,
        a: usize,
        b: usize,
        c_blk: usize,
        cl: &Classified,
        notes: &mut Vec<String>,
    ) -> Result<(Mat, XdSource), OuterError> {
        let x12 = &self.x12;
        match inp.x_d {
            Some(user) => {
                let user = symmetric("X_D", user)?;
                let user_x12 = user.view((0, a), (a, b)).into_owned();
                let mut xd_m = user.clone();
                xd_m.view_mut((0, a), (a, b)).copy_from(x12);
                xd_m.view_mut((a, 0), (b, a)).copy_from(&x12.transpose());
                let dx = norm2(&(&user_x12 - x12));
                if dx > 1e-12 * norm2(x12).max(norm2(&user_x12)).max(f64::MIN_POSITIVE) {
                    notes.push(format!(
                        "X_D12 = {} of the given X_D replaced by (3.53): {}",
                        fmt_mat(&user_x12),
                        fmt_mat(x12)
                    ));
                }
                let min_eig = sym_min_max(&xd_m)?.0;
                if min_eig <= 0.0 {
                    return Err(OuterError::XdNotPositiveDefinite {
                        min_eig,
                        user_x12: norm2(&user_x12),
                        x12: norm2(x12),
                    });
                }
                Ok((xd_m, XdSource::Given { user_x12 }))
            }
            None => {
                let r = xd::auto_xd_sdp(
                    &self.pinv,
                    x12,
                    a,
                    b,
                    c_blk,
                    &self.p_bar22,
                    &self.p_bar21,
                    cl.f371,
                    1e-9,
                    200,
                )?;
                Ok((r.x_d, r.source))
            }
        }
    }
}

fn classify(
    p_bar22: &Mat,
    p_bar21: &Mat,
    x12: &Mat,
    rate_scale: f64,
    rel_tol: f64,
) -> Result<Classified, OuterError> {
    let b = p_bar22.nrows();
    let tol_376 = rel_tol * rate_scale;
    if b == 0 {
        return Ok(Classified {
            strictness: Strictness::Strict,
            route: Theorem5Route::Vacuous,
            cond_376: f64::NEG_INFINITY,
            eig_376: Vec::new(),
            cond_381: f64::NEG_INFINITY,
            tol_376,
            tol_381: 0.0,
            f371: F371::None,
        });
    }
    let (cond_376, eig_376) = abscissa(p_bar22)?;
    let c381 = he(&(p_bar21 * x12));
    let cond_381 = sym_min_max(&c381)?.1;
    // Relative to the size of the product; exactly 0 when a factor vanishes (then so does the
    // quantity, and a tolerance made of `f64::MIN_POSITIVE` would print as nonsense).
    let tol_381 = rel_tol * 2.0 * norm2(p_bar21) * norm2(x12);
    let hurwitz22 = cond_376 < -tol_376;
    let zero_f = norm2(p_bar22) <= tol_376 && cond_381.abs() <= tol_381 && norm2(&c381) <= tol_381;
    let (strictness, route, f371) = if hurwitz22 {
        (
            Strictness::Strict,
            Theorem5Route::StablePbar22,
            F371::Shifted {
                w: 0.5 * cond_376.abs(),
            },
        )
    } else if cond_381 < -tol_381 {
        (
            Strictness::Strict,
            Theorem5Route::CrossTerm381,
            F371::Margin {
                d: 0.5 * cond_381.abs(),
            },
        )
    } else if cond_376 <= tol_376 && cond_381 <= tol_381 {
        (
            Strictness::NonStrict,
            Theorem5Route::NonStrict,
            if zero_f { F371::None } else { F371::NonStrict },
        )
    } else {
        (Strictness::Failing, Theorem5Route::NonStrict, F371::None)
    };
    Ok(Classified {
        strictness,
        route,
        cond_376,
        eig_376,
        cond_381,
        tol_376,
        tol_381,
        f371,
    })
}

/// Generalised eigen-decomposition of `(E, G)` with `G > 0`: ascending rates and the
/// `G`-orthonormal eigenvectors as columns.
fn generalised_rates(e: &Mat, g: &Mat) -> Result<(Vec<f64>, Mat), OuterError> {
    let k = g.nrows();
    if k == 0 {
        return Ok((Vec::new(), Mat::zeros(0, 0)));
    }
    let chol = nalgebra::Cholesky::new(sym(g)).ok_or(OuterError::PgConditioning {
        min_eig: sym_min_max(g)?.0,
        cond: f64::INFINITY,
        max_cond: f64::INFINITY,
    })?;
    let l = chol.l();
    let linv = l
        .clone()
        .solve_lower_triangular(&Mat::identity(k, k))
        .ok_or(OuterError::PgConditioning {
            min_eig: 0.0,
            cond: f64::INFINITY,
            max_cond: f64::INFINITY,
        })?;
    let h = sym(&(&linv * e * linv.transpose()));
    let eig = nalgebra::SymmetricEigen::try_new(h, f64::EPSILON, 1000 + 100 * k).ok_or(
        OuterError::Numeric {
            step: "generalised eigenvalues of (3.42)",
            source: NumericError::DecompositionFailed {
                what: "symmetric eigen",
                rows: k,
                cols: k,
            },
        },
    )?;
    let mut idx: Vec<usize> = (0..k).collect();
    idx.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
    let rates: Vec<f64> = idx.iter().map(|&i| eig.eigenvalues[i]).collect();
    let mut v = Mat::zeros(k, k);
    for (c, &i) in idx.iter().enumerate() {
        v.set_column(c, &(linv.transpose() * eig.eigenvectors.column(i)));
    }
    Ok((rates, v))
}

/// The full design: Sec. 3.5.1's procedure, each step below in the order the proof needs its
/// results, then the certificate, which recomputes the conditions of Theorems 5 and 6 from the
/// final matrices.
pub fn design_outer_with(inp: &OuterInput, opts: &OuterOptions) -> Result<OuterDesign, OuterError> {
    let s = Setup::new(inp, opts)?;
    let mut notes: Vec<String> = s.deficient_note().into_iter().collect();
    let param = if s.st.deficient_344 {
        None
    } else {
        Some(parametrised(&s)?)
    };
    let cl = match &param {
        Some(pr) => pr.cl.clone(),
        None => Classified::direct(s.rate_scale * opts.strict_tol),
    };
    let theorem5 = s.theorem5(&cl);
    let sgm = SgMap::new(&s)?;
    let (x_d, x_d_source, p_g) = s.choose_p_g(param.as_ref(), &cl, &sgm, &mut notes)?;
    let auto_sdp = matches!(x_d_source, XdSource::AutoSdp { .. });
    let base_notes = notes.clone();
    let first = complete(
        &s,
        param.as_ref(),
        &cl,
        &sgm,
        theorem5.clone(),
        (x_d, x_d_source, p_g),
        notes,
    )?;
    // The printed formulas (THESIS-NOTES A) are reproduced as printed, without hac's scaling.
    let design = match (&param, auto_sdp, opts.formulas) {
        (Some(pr), true, Formulas::Corrected) => {
            robust_scale(&s, pr, (&cl, &sgm, &theorem5), &base_notes, first)?
        }
        _ => first,
    };
    let failed = design.failed_hard();
    if failed.is_empty() {
        Ok(design)
    } else {
        Err(OuterError::CertificateFailed {
            failed,
            design: Box::new(design),
        })
    }
}

/// The smaller side of the whole loop's gain margin (dB) over the inputs, `-inf` when the margins
/// could not be computed (an unstable nominal loop among them).
fn whole_loop_margin_db(o: &OuterDesign) -> f64 {
    match &o.whole_loop_margins {
        Ok(ms) => ms
            .iter()
            .map(|m| (-m.gm_db.0).min(m.gm_db.1))
            .fold(f64::INFINITY, f64::min),
        Err(_) => f64::NEG_INFINITY,
    }
}

/// The nominal closed loop sampled at the spec's rate with its inputs held has spectral radius
/// below one (true when the rate is not known).
fn samples_stably(s: &Setup, cl: &ClosedLoop) -> bool {
    let Some(rate) = s.opts.sample_rate_hz else {
        return true;
    };
    let (n, ng, n_p) = (s.d.n, s.d.n_g, s.d.n - s.d.n_ep);
    crate::sampled::outer_loop(&cl.a, n_p, n, ng, 1.0 / rate).is_ok_and(|x| x.radius < 1.0)
}

/// Scale factors of the free blocks of an automatic `X_D` that [`robust_scale`] tries, in
/// increasing order: half decades up to 1e12.
const SCALES: usize = 24;

/// `X_D = auto` beyond the two SDPs of xd.rs: the smallest `P_g` they choose keeps `S_g` small
/// but makes `L_y` (3.87) large (it goes with `P_g^-1`), and the whole loop can then lose its
/// robustness to the input gain altogether (measured: the JSBSim 747 import, 0.09 dB, unstable
/// at Lambda = 0.9, against 12.5 dB at the thesis's `X_D = 100 I`). When the whole loop's gain
/// margin is below the guideline ([`crate::robust::GUIDELINE_GAIN_MARGIN_DB`]), the free blocks
/// `X_D11`, `X_D22`, `X_D33` are scaled up by half decades (`X_D12` (3.53) is fixed) and the
/// smallest scale whose design passes every hard check, samples stably and meets the guideline
/// is taken; when none does, the first design is kept (a scale that gains a little margin at the
/// price of other conditions near their bounds is no better) and its note says so. Every
/// candidate is a complete design with its own certificate, so a scale at which (3.71) or any
/// other condition fails is never taken.
fn robust_scale(
    s: &Setup,
    pr: &Parametrised,
    (cl, sgm, theorem5): (&Classified, &SgMap, &Theorem5),
    base_notes: &[String],
    first: OuterDesign,
) -> Result<OuterDesign, OuterError> {
    let guideline = crate::robust::GUIDELINE_GAIN_MARGIN_DB;
    let gm0 = whole_loop_margin_db(&first);
    if gm0 >= guideline {
        return Ok(first);
    }
    let (a, b) = (s.st.a, s.st.b);
    let mut fixed = Mat::zeros(first.x_d.nrows(), first.x_d.ncols());
    fixed.view_mut((0, a), (a, b)).copy_from(&pr.x12);
    fixed
        .view_mut((a, 0), (b, a))
        .copy_from(&pr.x12.transpose());
    let free = &first.x_d - &fixed;
    let mut best = f64::NEG_INFINITY;
    for k in 1..=SCALES {
        let f = 10f64.powf(0.5 * k as f64);
        let x_d = &fixed + &free * f;
        let p_g = sym(&(&pr.pinv * &x_d * pr.pinv.transpose()));
        let Ok(mut cand) = complete(
            s,
            Some(pr),
            cl,
            sgm,
            theorem5.clone(),
            (x_d, first.x_d_source.clone(), p_g),
            base_notes.to_vec(),
        ) else {
            continue;
        };
        if !cand.failed_hard().is_empty() || !samples_stably(s, &cand.closed_loop) {
            continue;
        }
        let gm = whole_loop_margin_db(&cand);
        best = best.max(gm);
        if gm >= guideline {
            cand.notes.push(format!(
                "X_D = auto: the smallest P_g left the whole loop a gain margin of {} dB, below \
                 the {guideline} dB guideline; the free blocks of X_D scaled by {} give {} dB",
                fmt_num(gm0),
                fmt_num(f),
                fmt_num(gm)
            ));
            return Ok(cand);
        }
    }
    let mut first = first;
    first.notes.push(format!(
        "X_D = auto: the whole loop's gain margin is {} dB, below the {guideline} dB guideline, \
         and no larger X_D (free blocks scaled by up to 1e12, each a certified design sampling \
         stably) reaches it (best {} dB); the smallest P_g is kept",
        fmt_num(gm0),
        if best.is_finite() {
            fmt_num(best)
        } else {
            "none".into()
        }
    ));
    Ok(first)
}

/// The rest of the outer design once `P_g` is chosen: `Q_g`, `S_g`, `L_g`, `L_y`, the nominal
/// closed loop and the certificate, not yet judged (the caller refuses a failing one). Apart so
/// that [`robust_scale`] can complete the design for other `X_D` as well.
fn complete(
    s: &Setup,
    param: Option<&Parametrised>,
    cl: &Classified,
    sgm: &SgMap,
    mut theorem5: Theorem5,
    (x_d, x_d_source, p_g): (Mat, XdSource, Mat),
    mut notes: Vec<String>,
) -> Result<OuterDesign, OuterError> {
    let (inp, opts) = (s.inp, s.opts);
    let (pg_min, p_g_cond) = p_g_usable(&p_g, opts)?;
    let r342 = s.rates_342(&p_g)?;
    let (q_g, vanishing) = s.choose_q_g(&p_g, &r342, &mut notes)?;
    if theorem5.route == Theorem5Route::Direct && vanishing.ncols() > 0 {
        theorem5.strictness = Strictness::NonStrict;
    }
    if vanishing.ncols() > 0 {
        notes.push(format!(
            "non-strict case (Remarks 12, 13, 16): (3.26) holds with equality on {} direction(s) \
             of ker C_g, so e_gy -> 0 is guaranteed but e_g -> 0 is not",
            vanishing.ncols()
        ));
    }
    let s_g = s.s_g(&p_g, sgm);
    let l_g_solve = s.solve_l_g(&p_g, &q_g, &vanishing)?;
    let l_g = match &l_g_solve {
        LgSolve::Strict(g) => g.l.clone(),
        LgSolve::Partial(g) => g.l.clone(),
    };
    let l_y = s.l_y(&p_g, &s_g, pg_min, p_g_cond)?;

    // The nominal closed loop.
    let closed_loop = closed_loop(inp, &s.d, &s.forward, &s_g, &l_g, &l_y)?;
    let whole_loop_margins =
        crate::margins::hierarchical_loop(&closed_loop.a, inp.b, inp.k_x, s.d.n + s.d.n_g)
            .and_then(|lp| crate::margins::input_margins(&lp));
    let (ag_abs, a_g_lg_eigenvalues) = abscissa(&(inp.a_g + &l_g * inp.c_g))?;

    let (checks, cross_term_residual) = certificate(
        s,
        &Outcome {
            p_g: &p_g,
            pg_min,
            p_g_cond,
            rates: &r342.rates,
            rate_tol: r342.rate_tol,
            vanishing: vanishing.ncols(),
            l_g_solve: &l_g_solve,
            ag_abs,
            closed_loop: &closed_loop,
            cl,
            mx_sigma: sgm.mx_sigma,
            s_g: &s_g,
            l_y: &l_y,
        },
    );
    let empty = || Mat::zeros(0, 0);
    let (p_mat, p_bar, p_a, p_b, p_n) = match param {
        Some(pr) => (
            pr.p_mat.clone(),
            pr.p_bar.clone(),
            pr.pl.p_a.clone(),
            pr.pl.p_b.clone(),
            pr.pl.p_n.clone(),
        ),
        None => (empty(), empty(), empty(), empty(), empty()),
    };
    let st = &s.st;
    Ok(OuterDesign {
        dims: s.d,
        formulas: opts.formulas,
        forward: s.forward.clone(),
        case: st.case,
        theorem5,
        pi_a: st.pi_a.clone(),
        pi_b: st.pi_b.clone(),
        pi_c: st.pi_c.clone(),
        p_a,
        p_b,
        p_n,
        p_lambda_given: inp.p_lambda.is_some(),
        p: p_mat,
        p_bar,
        x_d,
        x_d_source,
        p_g,
        p_g_cond,
        outer_rates: r342.rates,
        vanishing,
        q_g,
        q_g_given: inp.q_g.is_some(),
        s_g,
        l_g,
        l_g_solve,
        l_y,
        a_g_lg_eigenvalues,
        b_d: inp.b_d.clone(),
        b_g: inp.b_g.clone(),
        a_g: inp.a_g.clone(),
        c_g: inp.c_g.clone(),
        c_gz: inp.c_gz.clone(),
        closed_loop,
        whole_loop_margins,
        cross_term_residual,
        checks,
        notes,
    })
}

/// The sizes, ranks and matrices of Sec. 3.1-3.2 that every later step uses: the case of
/// Sec. 3.1.3, `Pi_A`, `Pi_B`, `Pi_C` (3.40) and the stack `[Pi_A; Pi_B^T]` of (3.44).
struct Structure {
    /// `n - p` (rows of `Pi_A`), `n_g - p_g` (columns of `Pi_B`) and the remaining
    /// `n_g - (n - p) - (n_g - p_g)` rows of `P` (3.48).
    a: usize,
    b: usize,
    c_blk: usize,
    case: OuterCase,
    /// `n - p >= n_g`: the case of Appendix C (Lemma 5, Remark 14).
    appendix_c: bool,
    /// `P_x`, symmetrised, and `M^T`.
    p_x: Mat,
    mt: Mat,
    pi_a: Mat,
    pi_b: Mat,
    pi_c: Mat,
    stack: Mat,
    rank_344: usize,
    sigma_344: f64,
    /// No full row rank of (3.44): no `P` (3.48) and no `X_D`.
    deficient_344: bool,
}

impl Structure {
    /// The inner design must be the one the outer loop's algebra assumes (`M` an orthonormal
    /// basis of `ker C`, `P_x` symmetric), and the sizes must fall in a case Theorem 5 covers,
    /// before any matrix of the outer loop is formed; the checks run in that order.
    fn new(inp: &OuterInput, d: &OuterDims, opts: &OuterOptions) -> Result<Structure, OuterError> {
        let a = d.n - d.p;
        check_annihilator(inp, a)?;
        let p_x = symmetric("P_x", inp.p_x)?;
        let (case, appendix_c) = size_case(inp, d)?;
        check_ranks(inp, d)?;
        // (3.40).
        let mt = inp.m.transpose();
        let pi_a = &mt * inp.b_g.transpose();
        let pi_b = numeric::right_annihilator(inp.c_g).map_err(num("C_g^T perp"))?;
        let b = pi_b.ncols();
        let pi_c = match opts.formulas {
            Formulas::Corrected => -(&mt * &p_x * inp.b_d * &pi_b),
            Formulas::Printed => -(&mt * inp.b_d * &pi_b),
        };
        let (stack, rank_344, sigma_344, deficient_344) = rank_344(inp, &pi_a, &pi_b)?;
        Ok(Structure {
            a,
            b,
            c_blk: d.n_g.saturating_sub(a + b),
            case,
            appendix_c,
            p_x,
            mt,
            pi_a,
            pi_b,
            pi_c,
            stack,
            rank_344,
            sigma_344,
            deficient_344,
        })
    }
}

/// `M` must span `ker C` with orthonormal columns: (3.28)-(3.40) use `C M = 0` and `M^T M = I`
/// to eliminate the inner loop's terms, so a stale or foreign `M` would give a wrong `S_g`.
fn check_annihilator(inp: &OuterInput, a: usize) -> Result<(), OuterError> {
    let cm = rel((inp.c * inp.m).norm(), inp.c.norm() * inp.m.norm().max(1.0));
    let orth = (inp.m.transpose() * inp.m - Mat::identity(a, a)).norm();
    if cm > 1e-9 || orth > 1e-9 {
        return Err(OuterError::NotAnnihilator {
            c_m: cm,
            orthonormality: orth,
        });
    }
    Ok(())
}

/// The size cases of Sec. 3.1.3: Case III (`n - p > n_ep`) leaves `S_g` too few degrees of
/// freedom for (3.30), and a given `X_D` cannot be used in the case of Appendix C, which has no
/// `P` (3.48).
fn size_case(inp: &OuterInput, d: &OuterDims) -> Result<(OuterCase, bool), OuterError> {
    let (a, n_ep, n_g) = (d.n - d.p, d.n_ep, d.n_g);
    if a > n_ep {
        return Err(OuterError::CaseIII { n_minus_p: a, n_ep });
    }
    let case = if a == n_ep {
        OuterCase::I
    } else {
        OuterCase::II
    };
    let appendix_c = a >= n_g;
    if appendix_c && inp.x_d.is_some() {
        return Err(OuterError::AppendixC { n_minus_p: a, n_g });
    }
    Ok((case, appendix_c))
}

/// `C_g` and `C` must have full row rank: their right inverses appear in `S_g` (3.35)/(3.38)
/// and `L_y` (3.82).
fn check_ranks(inp: &OuterInput, d: &OuterDims) -> Result<(), OuterError> {
    let rank_cg = numeric::rank(inp.c_g).map_err(num("rank of C_g"))?;
    if rank_cg < d.p_g {
        return Err(OuterError::RankDeficient {
            what: "C_g",
            rows: d.p_g,
            cols: d.n_g,
            rank: rank_cg,
        });
    }
    let rank_c = numeric::rank(inp.c).map_err(num("rank of C"))?;
    if rank_c < d.p {
        return Err(OuterError::RankDeficient {
            what: "C",
            rows: d.p,
            cols: d.n,
            rank: rank_c,
        });
    }
    Ok(())
}

/// The rank condition (3.44) on `[Pi_A; Pi_B^T]`: `(stack, rank, relative smallest singular
/// value, deficient)`. Without full row rank there is no `P` (3.48) and no `X_D`; the conditions
/// the proof uses, (3.41)-(3.42) with `P_g > 0`, are then solved for `P_g` directly (direct.rs),
/// which a given `X_D` cannot take part in.
fn rank_344(
    inp: &OuterInput,
    pi_a: &Mat,
    pi_b: &Mat,
) -> Result<(Mat, usize, f64, bool), OuterError> {
    let (a, b, n_g) = (pi_a.nrows(), pi_b.ncols(), pi_a.ncols());
    let mut stack = Mat::zeros(a + b, n_g);
    stack.view_mut((0, 0), (a, n_g)).copy_from(pi_a);
    stack
        .view_mut((a, 0), (b, n_g))
        .copy_from(&pi_b.transpose());
    let rr = numeric::rank_report(&stack, None).map_err(num("rank of (3.44)"))?;
    let sigma_344 = if a + b == 0 {
        1.0
    } else {
        relative_smallest(&rr)
    };
    let deficient_344 = a + b > n_g || rr.rank < a + b;
    if deficient_344 && inp.x_d.is_some() {
        return Err(OuterError::RankCondition344 {
            rows: a + b,
            cols: n_g,
            rank: rr.rank,
            sigma: sigma_344,
        });
    }
    Ok((stack, rr.rank, sigma_344, deficient_344))
}

/// What the steps after the structure share: the input, the options, the structure, the forward
/// loop (3.16)-(3.18) and the scales that the tolerances and the direct route are relative to.
struct Setup<'a> {
    inp: &'a OuterInput<'a>,
    opts: &'a OuterOptions,
    d: OuterDims,
    st: Structure,
    forward: ForwardLoop,
    /// The largest rate of the problem (`||A_g||`, `|lambda(Abar_m)|`): what the strictness
    /// tolerances are relative to, so that they do not depend on the spec's time unit.
    rate_scale: f64,
    /// The outer states' magnitudes in the reference model (direct.rs), so that the direct
    /// route's choice does not depend on the spec's units.
    balance: Mat,
    bd_zero: bool,
}

impl<'a> Setup<'a> {
    /// The forward loop is designed before `P_g` because the rates of `Abar_m` set the
    /// tolerances and the automatic `Q_g`, and its gains the scale of the direct `P_g`.
    fn new(inp: &'a OuterInput<'a>, opts: &'a OuterOptions) -> Result<Setup<'a>, OuterError> {
        let d = validate(inp)?;
        let st = Structure::new(inp, &d, opts)?;
        let forward = forward_loop(inp, &d, opts.forward_gain.as_ref())?;
        let rate_scale = norm2(inp.a_g)
            .max(
                forward
                    .eigenvalues
                    .iter()
                    .map(|z| z.norm())
                    .fold(0.0, f64::max),
            )
            .max(f64::MIN_POSITIVE);
        let balance = direct::balancing(&forward.a_bar_m, &forward.b_bar_m, d.n, d.n_g);
        let bd_zero = inp.b_d.iter().all(|&v| v == 0.0);
        Ok(Setup {
            inp,
            opts,
            d,
            st,
            forward,
            rate_scale,
            balance,
            bd_zero,
        })
    }

    /// The report says why a rank-deficient (3.44) takes the direct route, and when that is
    /// Appendix C's case.
    fn deficient_note(&self) -> Option<String> {
        let st = &self.st;
        if !st.deficient_344 {
            return None;
        }
        Some(format!(
            "(3.44) is rank deficient (rank {} of {}x{}{}), so P (3.48) and X_D do not exist; \
             P_g is found directly from (3.41)-(3.42), which is all the proof uses",
            st.rank_344,
            st.a + st.b,
            self.d.n_g,
            if st.appendix_c {
                "; n - p >= n_g, the case of Appendix C"
            } else {
                ""
            }
        ))
    }

    /// Theorem 5's conditions with the numbers that decided them, for the report.
    fn theorem5(&self, cl: &Classified) -> Theorem5 {
        let (d, st) = (&self.d, &self.st);
        Theorem5 {
            n_minus_p: st.a,
            n_ep: d.n_ep,
            n_g: d.n_g,
            p_g: d.p_g,
            rank_344: st.rank_344,
            shape_344: (st.a + st.b, d.n_g),
            sigma_344: st.sigma_344,
            cond_376: cl.cond_376,
            eig_376: cl.eig_376.clone(),
            cond_381: cl.cond_381,
            tol_376: cl.tol_376,
            tol_381: cl.tol_381,
            strictness: cl.strictness,
            route: cl.route,
        }
    }

    /// `X_D` (3.72) and `P_g` (3.50), or `P_g` directly from (3.41)-(3.42) (direct.rs) when
    /// (3.44) is rank deficient or, with `B_d = 0` and `X_D = auto`, nothing anchors `X_D`.
    /// Returns `(X_D, its source, P_g)`.
    fn choose_p_g(
        &self,
        param: Option<&Parametrised>,
        cl: &Classified,
        sgm: &SgMap,
        notes: &mut Vec<String>,
    ) -> Result<(Mat, XdSource, Mat), OuterError> {
        let use_direct = self.st.deficient_344 || (self.inp.x_d.is_none() && self.bd_zero);
        if use_direct {
            return self.direct_p_g(param, sgm, notes);
        }
        let st = &self.st;
        let pr = param.expect("parametrised route when (3.44) has full rank");
        let (x_d, src) = pr.choose_x_d(self.inp, st.a, st.b, st.c_blk, cl, notes)?;
        let p_g = sym(&(&pr.pinv * &x_d * pr.pinv.transpose()));
        Ok((x_d, src, p_g))
    }

    /// The direct route (direct.rs): `P_g` balanced by the outer states' magnitudes, of least
    /// condition number, scaled by [`Setup::direct_scale`]; `X_D` is reported as `P P_g P^T`
    /// where `P` exists.
    fn direct_p_g(
        &self,
        param: Option<&Parametrised>,
        sgm: &SgMap,
        notes: &mut Vec<String>,
    ) -> Result<(Mat, XdSource, Mat), OuterError> {
        let (inp, st, balance) = (self.inp, &self.st, &self.balance);
        let dp = direct::direct_p_g(
            &st.pi_a,
            &st.pi_b,
            &st.pi_c,
            inp.a_g,
            balance,
            self.rate_scale,
            self.opts.strict_tol,
        )?;
        if inp.p_lambda.is_some() {
            notes.push(
                "P_Lambda has no effect on this design: P_g is chosen directly, not through P \
                 (3.48) and X_D"
                    .to_string(),
            );
        }
        let (p_g, scale_rule) = self.direct_scale(&dp, sgm);
        let source = XdSource::Direct {
            balancing: balance.diagonal().iter().map(|v| 1.0 / v).collect(),
            min_cond: dp.min_cond,
            decay: dp.decay,
            max_decay: dp.max_decay,
            scale: scale_rule.clone(),
            status: dp.status.clone(),
        };
        let decay = if st.pi_b.ncols() == 0 {
            "(3.42) is empty (C_g has full column rank)".to_string()
        } else {
            format!(
                "(3.42) with decay {} 1/s (half the largest it admits, {})",
                fmt_num(dp.decay),
                fmt_num(dp.max_decay)
            )
        };
        notes.push(format!(
            "P_g chosen directly: balanced by the outer states' magnitudes {:?} (reference-model \
             response per unit command, in the spec's units), cond(D P_g D) = {} (the least \
             found), {decay}, scale {scale_rule}",
            balance
                .diagonal()
                .iter()
                .map(|v| fmt_num(1.0 / v))
                .collect::<Vec<_>>(),
            fmt_num(dp.min_cond),
        ));
        let x_d = match param {
            Some(pr) => sym(&(&pr.p_mat * &p_g * pr.p_mat.transpose())),
            None => Mat::zeros(0, 0),
        };
        Ok((x_d, source, sym(&p_g)))
    }

    /// The scale of the direct `P_g` and the rule that set it. The scale is free when (3.41) is
    /// homogeneous, and `S_g` grows with it: with `B_d = 0` `S_g` is linear in `P_g`, so it is
    /// chosen to give the outer-error feedback `S_g C_g` the size of the reference model's own
    /// feedback of the outer states, `D_f2` of `Kbar` (3.17), which the forward-loop weights set
    /// in the spec's units; both measured in balanced units.
    fn direct_scale(&self, dp: &direct::DirectPg, sgm: &SgMap) -> (Mat, String) {
        let inp = self.inp;
        let mut p_g = dp.p_g.clone();
        let mut scale_rule = if dp.homogeneous {
            "lambda_min(D P_g D) = 1".to_string()
        } else {
            "anchored by (3.41) (Pi_C != 0): the smallest P_g within twice the least condition \
             number"
                .to_string()
        };
        if dp.homogeneous && self.bd_zero {
            let (_, d_f2, _) = self.forward.blocks(&self.d);
            let d_inv = Mat::from_diagonal(&self.balance.diagonal().map(|v| 1.0 / v));
            let sg1 = -(&sgm.mx_inv * &self.st.mt * inp.b_g.transpose() * &p_g * &sgm.cg_r);
            let (num_, den) = (norm2(&(&d_f2 * &d_inv)), norm2(&(&sg1 * inp.c_g * &d_inv)));
            if num_ > 0.0 && den > 0.0 && (num_ / den).is_finite() {
                p_g *= num_ / den;
                scale_rule = format!(
                    "||S_g C_g D^-1|| = ||D_f2 D^-1|| = {} (the forward loop's feedback of the \
                     outer states)",
                    fmt_num(num_)
                );
            }
        }
        (p_g, scale_rule)
    }

    /// (3.42): the rates of `e^T P_g e` on `ker C_g`, the generalised eigenvalues of
    /// `(Pi_B^T He(P_g A_g) Pi_B, Pi_B^T P_g Pi_B)` (1/s, independent of the states' units). A
    /// positive rate beyond the tolerance fails (3.42) whatever `L_g` is; the rates at zero are
    /// the vanishing directions of the non-strict case.
    fn rates_342(&self, p_g: &Mat) -> Result<Rates342, OuterError> {
        let (pi_b, a_g) = (&self.st.pi_b, self.inp.a_g);
        let e342 = sym(&(pi_b.transpose() * he(&(p_g * a_g)) * pi_b));
        let g342 = sym(&(pi_b.transpose() * p_g * pi_b));
        let (rates, gvec) = generalised_rates(&e342, &g342)?;
        let rate_tol = self.opts.strict_tol * self.rate_scale;
        if let Some(&worst) = rates.last() {
            if worst > rate_tol {
                return Err(OuterError::Condition342 {
                    rate: worst,
                    tol: rate_tol,
                });
            }
        }
        let vanish_idx: Vec<usize> = (0..rates.len())
            .filter(|&i| rates[i] >= -rate_tol)
            .collect();
        Ok(Rates342 {
            g342,
            rates,
            gvec,
            rate_tol,
            vanish_idx,
        })
    }

    /// `Q_g` of (3.26) and the vanishing directions `T_2`: automatic (module docs, "`Q_g` chosen
    /// automatically"), or the user's with `T_2` read off the LMI's data, since a given `Q_g`
    /// decides itself where (3.26) can only hold with equality.
    fn choose_q_g(
        &self,
        p_g: &Mat,
        r342: &Rates342,
        notes: &mut Vec<String>,
    ) -> Result<(Mat, Mat), OuterError> {
        let inp = self.inp;
        match inp.q_g {
            None => self.auto_q_g(p_g, r342, notes),
            Some(q) => {
                let q = symmetric("Q_g", q)?;
                let lmi_data = CrmLmi {
                    a: inp.a_g,
                    c: inp.c_g,
                    p: p_g,
                    q: &q,
                };
                let t2 = lmi::vanishing_directions(&lmi_data, self.opts.strict_tol).map_err(
                    |source| OuterError::Lmi {
                        step: "vanishing directions of (3.26) with the given Q_g",
                        source,
                    },
                )?;
                Ok((q, t2))
            }
        }
    }

    /// The automatic `Q_g` (module docs): zero on the vanishing directions (where (3.26) can only
    /// hold with equality), at most half of what `A_g` offers elsewhere on `ker C_g`, and the
    /// slowest reference-model rate off it, which `L_g` provides.
    fn auto_q_g(
        &self,
        p_g: &Mat,
        r342: &Rates342,
        notes: &mut Vec<String>,
    ) -> Result<(Mat, Mat), OuterError> {
        let (pi_b, n_g, b) = (&self.st.pi_b, self.d.n_g, self.st.b);
        let (rates, rate_tol, g342) = (&r342.rates, r342.rate_tol, &r342.g342);
        let t2_raw = if r342.vanish_idx.is_empty() {
            Mat::zeros(n_g, 0)
        } else {
            let mut v = Mat::zeros(b, r342.vanish_idx.len());
            for (c, &i) in r342.vanish_idx.iter().enumerate() {
                v.set_column(c, &r342.gvec.column(i));
            }
            pi_b * v
        };
        let t2 = if t2_raw.ncols() > 0 {
            numeric::range_basis(&t2_raw).map_err(num("basis of the vanishing directions"))?
        } else {
            t2_raw
        };
        let mut w_ref = self.forward.spectral_abscissa.abs();
        if !(w_ref.is_finite() && w_ref > 0.0) {
            w_ref = self.rate_scale * 1e-3;
        }
        // Rates on ker C_g: 0 on the vanishing directions, min(w_ref, |rho_i| / 2) else.
        let w_ker: Vec<f64> = rates
            .iter()
            .map(|&r| {
                if r >= -rate_tol {
                    0.0
                } else {
                    w_ref.min(0.5 * r.abs())
                }
            })
            .collect();
        let q_g = if b == 0 {
            p_g * w_ref
        } else {
            // D = G V diag(w_ker) V^T G (V^T G V = I): the ker C_g block of Q_g.
            let gv = g342 * &r342.gvec;
            let dm = &gv
                * Mat::from_diagonal(&nalgebra::DVector::from_vec(w_ker.clone()))
                * gv.transpose();
            let g_inv = numeric::inverse(g342).map_err(num("Pi_B^T P_g Pi_B"))?;
            let pb = p_g * pi_b;
            let inner_blk = &g_inv * (g342 * w_ref - &dm) * &g_inv;
            sym(&(p_g * w_ref - &pb * inner_blk * pb.transpose()))
        };
        notes.push(format!(
            "Q_g auto: w_ref = {} 1/s (|spectral abscissa of Abar_m|) off ker C_g; on ker C_g \
             rates {:?} 1/s ({} vanishing direction(s))",
            fmt_num(w_ref),
            w_ker.iter().map(|w| fmt_num(*w)).collect::<Vec<_>>(),
            t2.ncols()
        ));
        Ok((q_g, t2))
    }

    /// `S_g` (3.35)/(3.38) in the corrected form of THESIS-NOTES A (with `P_x B_d`), or the
    /// printed one: what makes the cross term (3.87) vanish on `ker C`.
    fn s_g(&self, p_g: &Mat, sgm: &SgMap) -> Mat {
        let inp = self.inp;
        let inner_term = match self.opts.formulas {
            Formulas::Corrected => inp.b_g.transpose() * p_g + &self.st.p_x * inp.b_d,
            Formulas::Printed => inp.b_g.transpose() * p_g + inp.b_d,
        };
        -(&sgm.mx_inv * &self.st.mt * inner_term * &sgm.cg_r)
    }

    /// `L_g` from the LMI (3.26): strict, or, with vanishing directions, the partial problem of
    /// Remarks 12, 13 and 16 (`W T_2 = 0`, `W < 0` on the complement).
    fn solve_l_g(&self, p_g: &Mat, q_g: &Mat, vanishing: &Mat) -> Result<LgSolve, OuterError> {
        let (inp, opts) = (self.inp, self.opts);
        let lmi_data = CrmLmi {
            a: inp.a_g,
            c: inp.c_g,
            p: p_g,
            q: q_g,
        };
        Ok(if vanishing.ncols() == 0 {
            LgSolve::Strict(lmi::solve_crm_gain(&lmi_data, &opts.lmi).map_err(|source| {
                OuterError::Lmi {
                    step: "L_g from the LMI (3.26)",
                    source,
                }
            })?)
        } else {
            LgSolve::Partial(
                lmi::solve_crm_gain_partial(&lmi_data, vanishing, &opts.lmi).map_err(|source| {
                    OuterError::Lmi {
                        step: "L_g from the non-strict LMI (3.26) (Remarks 12, 13, 16)",
                        source,
                    }
                })?,
            )
        })
    }

    /// `L_y` (3.82), corrected (THESIS-NOTES A) or printed: the rest of the cross term (3.87),
    /// off `ker C`, cancelled through `C`'s right inverse.
    fn l_y(&self, p_g: &Mat, s_g: &Mat, pg_min: f64, p_g_cond: f64) -> Result<Mat, OuterError> {
        let (inp, p_x) = (self.inp, &self.st.p_x);
        let pg_chol = nalgebra::Cholesky::new(p_g.clone()).ok_or(OuterError::PgConditioning {
            min_eig: pg_min,
            cond: p_g_cond,
            max_cond: self.opts.max_cond_p_g,
        })?;
        let c_r = numeric::right_inverse(inp.c).map_err(num("C right inverse"))?;
        let coupling = inp.b_cmd * s_g * inp.c_g + inp.b_d; // n x n_g
        let l_y_c = match self.opts.formulas {
            Formulas::Corrected => -(inp.b_g + pg_chol.solve(&(coupling.transpose() * p_x))),
            Formulas::Printed => {
                -(pg_chol
                    .solve(&(inp.c_g.transpose() * s_g.transpose() * inp.b_cmd.transpose() * p_x))
                    + inp.b_g
                    + pg_chol.solve(&inp.b_d.transpose()))
            }
        };
        Ok(&l_y_c * &c_r)
    }
}

/// `(M^T P_x B_cmd)^{-1 | -1 right}` of (3.35)/(3.38) and `C_g^{-1 right}`: the maps `S_g` is
/// made of, needed also by the automatic scale of the direct `P_g`.
struct SgMap {
    mx_inv: Mat,
    cg_r: Mat,
    /// The relative smallest singular value of `M^T P_x B_cmd` (Lemma 1's margin).
    mx_sigma: f64,
}

impl SgMap {
    /// Lemma 1 (Remark 4) needs `M^T P_x B_cmd` of full row rank; on a square plant it is zero
    /// by construction, which the error explains, since the fix is in the inner loop's spec.
    fn new(s: &Setup) -> Result<SgMap, OuterError> {
        let (inp, d, st) = (s.inp, &s.d, &s.st);
        let (a, mt, p_x) = (st.a, &st.mt, &st.p_x);
        let mx = match s.opts.formulas {
            Formulas::Corrected => mt * p_x * inp.b_cmd,
            Formulas::Printed => mt * inp.n.transpose() * inp.x * inp.n * inp.b_cmd,
        };
        let mx_rep = numeric::rank_report(&mx, None).map_err(num("M^T P_x B_cmd"))?;
        let mx_sigma = if a == 0 {
            1.0
        } else {
            relative_smallest(&mx_rep)
        };
        if mx_rep.rank < a {
            return Err(OuterError::Lemma1 {
                rows: a,
                cols: d.n_ep,
                rank: mx_rep.rank,
                sigma: mx_sigma,
                hint: if d.p == d.m {
                    ". The plant is square (p = m): X12 is empty, so M^T P_x B_cmd = M^T N^T X22 \
                     N B_cmd = 0 (N_2 B_cmd = 0). On a square plant the outer loop needs every \
                     inner state measured (n = p); measure more inner states, or add an \
                     input-free measurement so that p > m"
                } else {
                    ""
                },
            });
        }
        let mx_inv = match st.case {
            OuterCase::I => numeric::inverse(&mx),
            OuterCase::II => numeric::right_inverse(&mx),
        }
        .map_err(num("(M^T N^T X N B_cmd)^-1 of (3.35)/(3.38)"))?;
        let cg_r = numeric::right_inverse(inp.c_g).map_err(num("C_g right inverse"))?;
        Ok(SgMap {
            mx_inv,
            cg_r,
            mx_sigma,
        })
    }
}

/// `P_g` (3.50) must be positive definite and not so ill-conditioned that the LMI (3.26), which
/// refuses worse, cannot use it. Returns `(lambda_min, cond)`.
fn p_g_usable(p_g: &Mat, opts: &OuterOptions) -> Result<(f64, f64), OuterError> {
    let (pg_min, pg_max) = sym_min_max(p_g)?;
    let p_g_cond = if pg_min > 0.0 {
        pg_max / pg_min
    } else {
        f64::INFINITY
    };
    if pg_min <= 0.0 || p_g_cond > opts.max_cond_p_g {
        return Err(OuterError::PgConditioning {
            min_eig: pg_min,
            cond: p_g_cond,
            max_cond: opts.max_cond_p_g,
        });
    }
    Ok((pg_min, p_g_cond))
}

/// The rates of (3.42) and what the automatic `Q_g` needs of their decomposition.
struct Rates342 {
    /// `G = Pi_B^T P_g Pi_B`.
    g342: Mat,
    /// Ascending (1/s), with their `G`-orthonormal eigenvectors as columns.
    rates: Vec<f64>,
    gvec: Mat,
    rate_tol: f64,
    /// The rates at zero within `rate_tol`: the vanishing directions.
    vanish_idx: Vec<usize>,
}

/// The quantities the certificate re-checks, as the steps produced them.
struct Outcome<'a> {
    p_g: &'a Mat,
    pg_min: f64,
    p_g_cond: f64,
    rates: &'a [f64],
    rate_tol: f64,
    /// The number of vanishing directions.
    vanishing: usize,
    l_g_solve: &'a LgSolve,
    /// Spectral abscissa of `A_g + L_g C_g`.
    ag_abs: f64,
    closed_loop: &'a ClosedLoop,
    cl: &'a Classified,
    mx_sigma: f64,
    s_g: &'a Mat,
    l_y: &'a Mat,
}

/// The outer-loop certificate: every condition of Theorem 5 and of the stability argument
/// (3.83)-(3.88), recomputed from the final matrices rather than trusted from the steps, in the
/// order the report lists them. Returns the checks and the relative cross-term residual.
fn certificate(s: &Setup, o: &Outcome) -> (Vec<Check>, f64) {
    let mut checks = size_checks(s);
    let cross_term_residual = coupling_checks(s, o, &mut checks);
    p_g_checks(s.opts, o, &mut checks);
    l_g_checks(s.opts, o, &mut checks);
    stability_checks(s, o, &mut checks);
    theorem5_checks(o.cl, &mut checks);
    inner_checks(s, o, &mut checks);
    (checks, cross_term_residual)
}

/// Theorem 5's size conditions (Sec. 3.1.3, Remark 14) and the rank (3.44), with the note that
/// a rank-deficient (3.44) is certified by the direct route's checks instead.
fn size_checks(s: &Setup) -> Vec<Check> {
    let (st, d) = (&s.st, &s.d);
    let (a, n_ep, n_g) = (st.a, d.n_ep, d.n_g);
    let (b, deficient_344) = (st.b, st.deficient_344);
    vec![
        Check::new(
            "Theorem 5: (n - p) - n_ep",
            "Theorem 5, Sec. 3.1.3",
            a as f64 - n_ep as f64,
            "<=",
            0.0,
            true,
        )
        .with_note(format!("{:?}", st.case)),
        Check::new(
            "Theorem 5: (n - p) - n_g",
            "Theorem 5, Remark 14",
            a as f64 - n_g as f64,
            "<",
            0.0,
            !deficient_344,
        )
        .with_note(if st.appendix_c {
            "Appendix C: P_g from (3.41)-(3.42) directly, certified by the checks below"
        } else {
            ""
        }),
        Check::new(
            "rank (3.44): relative smallest singular value of [Pi_A; Pi_B^T]",
            "(3.44)",
            st.sigma_344,
            ">",
            1e-12,
            !deficient_344,
        )
        .with_note(if deficient_344 {
            format!(
                "rank {} of {}x{}: needed only by the parametrisation (3.48); P_g from \
                 (3.41)-(3.42) directly",
                st.rank_344,
                a + b,
                n_g
            )
        } else {
            format!("rank {} of {}x{}", st.rank_344, a + b, n_g)
        }),
    ]
}

/// The cross term of (3.87), whose vanishing is the point of the corrected formulas
/// (THESIS-NOTES A), and the equality (3.41) `P_g` was chosen to satisfy. Returns the relative
/// cross-term residual.
fn coupling_checks(s: &Setup, o: &Outcome, checks: &mut Vec<Check>) -> f64 {
    let (inp, st) = (s.inp, &s.st);
    let (p_g, p_x) = (o.p_g, &st.p_x);
    let t1 = inp.b_g.transpose() * p_g;
    let t2 = inp.c.transpose() * o.l_y.transpose() * p_g;
    let t3 = p_x * inp.b_cmd * o.s_g * inp.c_g;
    let t4 = p_x * inp.b_d;
    let resid = (&t1 + &t2 + &t3 + &t4).norm();
    let cross_term_residual = rel(resid, t1.norm() + t2.norm() + t3.norm() + t4.norm());
    checks.push(
        Check::new(
            "cross-term residual ||(B_g + L_y C)^T P_g + P_x (B_cmd S_g C_g + B_d)|| (relative)",
            "(3.87), THESIS-NOTES A",
            cross_term_residual,
            "<=",
            s.opts.cross_term_tol,
            true,
        )
        .with_note("relative to the sum of the norms of the four terms"),
    );
    let (pi_a, pi_b, pi_c) = (&st.pi_a, &st.pi_b, &st.pi_c);
    let lhs = pi_a * p_g * pi_b;
    checks.push(Check::new(
        "Pi_A P_g Pi_B = Pi_C (relative residual)",
        "(3.41)",
        rel(
            (&lhs - pi_c).norm(),
            norm2(pi_a) * norm2(p_g) * norm2(pi_b) + pi_c.norm(),
        ),
        "<=",
        1e-9,
        true,
    ));
    cross_term_residual
}

/// `P_g > 0` and usable (3.50), and (3.42): strict, or non-strict within the tolerance with the
/// vanishing directions (Remark 12).
fn p_g_checks(opts: &OuterOptions, o: &Outcome, checks: &mut Vec<Check>) {
    checks.push(Check::new(
        "lambda_min(P_g)",
        "(3.50)",
        o.pg_min,
        ">",
        0.0,
        true,
    ));
    checks.push(Check::new(
        "cond(P_g)",
        "(3.50)",
        o.p_g_cond,
        "<=",
        opts.max_cond_p_g,
        true,
    ));
    let worst_rate = o.rates.last().copied().unwrap_or(f64::NEG_INFINITY);
    if o.vanishing == 0 {
        checks.push(
            Check::new(
                "largest rate of Pi_B^T He(P_g A_g) Pi_B relative to P_g",
                "(3.42)",
                worst_rate,
                "<",
                0.0,
                true,
            )
            .with_note("generalised eigenvalue, 1/s"),
        );
    } else {
        checks.push(
            Check::new(
                "largest rate of Pi_B^T He(P_g A_g) Pi_B relative to P_g (non-strict)",
                "(3.42), Remark 12",
                worst_rate,
                "<=",
                o.rate_tol,
                true,
            )
            .with_note("generalised eigenvalue, 1/s; zero on the vanishing directions"),
        );
    }
}

/// The LMI (3.26) as the solver verified it: strictly, or on the complement of the vanishing
/// directions with `W T_2 = 0` on them (Remark 16).
fn l_g_checks(opts: &OuterOptions, o: &Outcome, checks: &mut Vec<Check>) {
    match o.l_g_solve {
        LgSolve::Strict(g) => {
            checks.push(
                Check::new(
                    "lambda_max(He(P_g (A_g + L_g C_g)) + Q_g)",
                    "(3.26)",
                    g.max_eig,
                    "<",
                    0.0,
                    true,
                )
                .with_note(format!(
                    "balanced: {:e} (margin {:e})",
                    g.balanced_max_eig, g.margin_used
                )),
            );
        }
        LgSolve::Partial(g) => {
            checks.push(
                Check::new(
                    "lambda_max of (3.26) on the complement of the vanishing directions (balanced)",
                    "(3.26), Remark 16",
                    g.strict_max_eig,
                    "<",
                    0.0,
                    true,
                )
                .with_note(format!("margin {:e}", g.margin_used)),
            );
            checks.push(Check::new(
                "(3.26) W T_2 = 0 on the vanishing directions (relative)",
                "(3.26), Remark 16",
                g.equality_residual,
                "<=",
                opts.lmi.equality_tol,
                true,
            ));
            checks.push(
                Check::new(
                    "lambda_max(He(P_g (A_g + L_g C_g)) + Q_g), whole matrix",
                    "(3.26), Remark 12",
                    g.full_max_eig,
                    "<=",
                    opts.lmi.equality_tol * g.scale,
                    false,
                )
                .with_note("zero up to rounding in the non-strict case"),
            );
        }
    }
}

/// The spectra the stability argument ends in: `A_g + L_g C_g` (only `e_gy -> 0` in the
/// non-strict case, Remark 16), `Abar_m` (3.14), the nominal closed loop (3.15) and the error
/// dynamics (3.83).
fn stability_checks(s: &Setup, o: &Outcome, checks: &mut Vec<Check>) {
    if o.vanishing == 0 {
        checks.push(Check::new(
            "spectral abscissa of A_g + L_g C_g",
            "(3.26)",
            o.ag_abs,
            "<",
            0.0,
            true,
        ));
    } else {
        checks.push(
            Check::new(
                "spectral abscissa of A_g + L_g C_g",
                "(3.26), Remark 16",
                o.ag_abs,
                "<=",
                o.rate_tol,
                false,
            )
            .with_note("non-strict case: only e_gy -> 0 is guaranteed (Remark 16)"),
        );
    }
    checks.push(Check::new(
        "spectral abscissa of Abar_m",
        "(3.14)",
        s.forward.spectral_abscissa,
        "<",
        0.0,
        true,
    ));
    checks.push(
        Check::new(
            "spectral abscissa of the nominal closed loop [x; x_g; x_m; x_gm; x_fm]",
            "(3.15), (3.83)",
            o.closed_loop.spectral_abscissa,
            "<",
            0.0,
            true,
        )
        .with_note("plant with B_d, inner and outer loops, reference models; Lambda = I, Psi = 0"),
    );
    checks.push(Check::new(
        "spectral abscissa of the error dynamics (3.83), Psi = 0",
        "(3.83)",
        o.closed_loop.error_spectral_abscissa,
        "<",
        0.0,
        false,
    ));
}

/// Theorem 5's (3.76) and (3.81) as classified, with the case that decided (the direct route
/// has no `Pbar`, so neither is defined there).
fn theorem5_checks(cl: &Classified, checks: &mut Vec<Check>) {
    if cl.route != Theorem5Route::Direct {
        checks.push(
            Check::new(
                "Theorem 5 (3.76): spectral abscissa of Pbar_22",
                "(3.76)",
                cl.cond_376,
                match cl.route {
                    Theorem5Route::StablePbar22 | Theorem5Route::Vacuous => "<",
                    _ => "<=",
                },
                match cl.route {
                    Theorem5Route::StablePbar22 | Theorem5Route::Vacuous => 0.0,
                    _ => cl.tol_376,
                },
                cl.route != Theorem5Route::CrossTerm381,
            )
            .with_note(match cl.route {
                Theorem5Route::Vacuous => "C_g has full column rank: (3.42) is empty".to_string(),
                Theorem5Route::StablePbar22 => "Case i: Pbar_22 Hurwitz, strict".to_string(),
                Theorem5Route::CrossTerm381 => {
                    "Case ii: Pbar_22 not Hurwitz, so (3.81) decides (informative)".to_string()
                }
                Theorem5Route::NonStrict => {
                    "non-strict (Remarks 12, 13): e_gy -> 0 only (Remark 16)".to_string()
                }
                Theorem5Route::Direct => String::new(),
            }),
        );
    }
    match cl.route {
        Theorem5Route::CrossTerm381 => checks.push(
            Check::new(
                "Theorem 5 (3.81): lambda_max(He(Pbar_21 X_D12))",
                "(3.81)",
                cl.cond_381,
                "<",
                0.0,
                true,
            )
            .with_note("Case ii: Pbar_22 is not Hurwitz"),
        ),
        Theorem5Route::NonStrict => checks.push(
            Check::new(
                "Theorem 5 (3.81): lambda_max(He(Pbar_21 X_D12)) (non-strict)",
                "(3.81), Remark 13",
                cl.cond_381,
                "<=",
                cl.tol_381,
                true,
            )
            .with_note("Pbar_22 has an eigenvalue on the axis"),
        ),
        _ => {}
    }
}

/// What the outer loop assumed of the inner design: Lemma 1's rank, `P_x` of the form (2.24) on
/// `ker C` (which the corrected `S_g` relies on), and the forward loop's Riccati residual.
fn inner_checks(s: &Setup, o: &Outcome, checks: &mut Vec<Check>) {
    let (inp, st) = (s.inp, &s.st);
    checks.push(Check::new(
        "M^T P_x B_cmd full row rank (relative smallest singular value)",
        "Lemma 1, Remark 4",
        o.mx_sigma,
        ">",
        1e-12,
        true,
    ));
    if st.a > 0 {
        let mxn = &st.mt * inp.n.transpose() * inp.x * inp.n;
        let mpx = &st.mt * &st.p_x;
        checks.push(
            Check::new(
                "P_x of the form (2.24) on ker C: ||M^T (P_x - N^T X N)|| (relative)",
                "(2.24), (3.28)",
                rel((&mpx - &mxn).norm(), mpx.norm()),
                "<=",
                1e-9,
                false,
            )
            .with_note("the corrected S_g uses M^T P_x, which is what the cross term needs"),
        );
    }
    if let Some(res) = s.forward.lqr_residual {
        checks.push(Check::new(
            "forward-loop LQR Riccati residual (relative)",
            "(3.16)",
            res,
            "<=",
            1e-9,
            false,
        ));
    }
}

/// The nominal closed loop in the state `[x; x_g; x_m; x_gm; x_fm]` (module docs). Shapes as
/// validated by [`design_outer`].
pub(crate) fn closed_loop(
    inp: &OuterInput,
    d: &OuterDims,
    fw: &ForwardLoop,
    s_g: &Mat,
    l_g: &Mat,
    l_y: &Mat,
) -> Result<ClosedLoop, OuterError> {
    let (n, ng, nf) = (d.n, d.n_g, d.n_f);
    let nb = d.n_bar();
    let tot = n + ng + nb;
    let (ix, ig, im, igm, ifm) = (0, n, n + ng, 2 * n + ng, 2 * n + 2 * ng);
    let kt = fw.k_bar.transpose(); // n_ep x nb: r = Kbar^T xbar_m
    let bkt = inp.b_cmd * &kt; // n x nb
    let sgc = inp.b_cmd * s_g * inp.c_g; // n x ng
    let lc = inp.l * inp.c; // n x n
    let lyc = l_y * inp.c; // ng x n
    let lgc = l_g * inp.c_g; // ng x ng
    let a_m = inp.a + inp.b * inp.k_x.transpose();
    let mut a = Mat::zeros(tot, tot);
    // x' = A x + B K_x^T x_m + B_cmd (Kbar^T xbar_m + S_g C_g (x_g - x_gm)) + B_d x_g
    a.view_mut((ix, ix), (n, n)).copy_from(inp.a);
    a.view_mut((ix, ig), (n, ng)).copy_from(&(&sgc + inp.b_d));
    let mut xm_block = inp.b * inp.k_x.transpose();
    xm_block += bkt.columns(0, n);
    a.view_mut((ix, im), (n, n)).copy_from(&xm_block);
    a.view_mut((ix, igm), (n, ng))
        .copy_from(&(bkt.columns(n, ng) - &sgc));
    a.view_mut((ix, ifm), (n, nf))
        .copy_from(&bkt.columns(n + ng, nf));
    // x_g' = A_g x_g + B_g x
    a.view_mut((ig, ix), (ng, n)).copy_from(inp.b_g);
    a.view_mut((ig, ig), (ng, ng)).copy_from(inp.a_g);
    // x_m' = A_m x_m + B_cmd r - L C (x - x_m) + B_d x_gm
    a.view_mut((im, ix), (n, n)).copy_from(&(-&lc));
    a.view_mut((im, im), (n, n))
        .copy_from(&(&a_m + &lc + bkt.columns(0, n)));
    a.view_mut((im, igm), (n, ng))
        .copy_from(&(inp.b_d + bkt.columns(n, ng)));
    a.view_mut((im, ifm), (n, nf))
        .copy_from(&bkt.columns(n + ng, nf));
    // x_gm' = A_g x_gm + B_g x_m - L_y C (x - x_m) - L_g C_g (x_g - x_gm)
    a.view_mut((igm, ix), (ng, n)).copy_from(&(-&lyc));
    a.view_mut((igm, ig), (ng, ng)).copy_from(&(-&lgc));
    a.view_mut((igm, im), (ng, n)).copy_from(&(inp.b_g + &lyc));
    a.view_mut((igm, igm), (ng, ng))
        .copy_from(&(inp.a_g + &lgc));
    // x_fm' = z_g,cmd - C_gz x_gm
    a.view_mut((ifm, igm), (nf, ng)).copy_from(&(-inp.c_gz));
    let mut bz = Mat::zeros(tot, nf);
    bz.view_mut((ifm, 0), (nf, nf))
        .copy_from(&Mat::identity(nf, nf));
    let (spectral_abscissa, eigenvalues) = abscissa(&a)?;
    // (3.83) with Psi = 0.
    let mut ae = Mat::zeros(n + ng, n + ng);
    ae.view_mut((0, 0), (n, n)).copy_from(&(inp.a + &lc));
    ae.view_mut((0, n), (n, ng)).copy_from(&(&sgc + inp.b_d));
    ae.view_mut((n, 0), (ng, n)).copy_from(&(inp.b_g + &lyc));
    ae.view_mut((n, n), (ng, ng)).copy_from(&(inp.a_g + &lgc));
    let (error_spectral_abscissa, error_eigenvalues) = abscissa(&ae)?;
    Ok(ClosedLoop {
        layout: vec![
            ("x", n),
            ("x_g", ng),
            ("x_m", n),
            ("x_gm", ng),
            ("x_fm", nf),
        ],
        a,
        b: bz,
        eigenvalues,
        spectral_abscissa,
        error_eigenvalues,
        error_spectral_abscissa,
    })
}

fn fmt_num(v: f64) -> String {
    if v == 0.0 || (1e-3..1e5).contains(&v.abs()) {
        format!("{v:.6}")
    } else {
        format!("{v:.6e}")
    }
}

fn fmt_mat(m: &Mat) -> String {
    let rows: Vec<String> = m
        .row_iter()
        .map(|r| r.iter().map(|v| fmt_num(*v)).collect::<Vec<_>>().join(", "))
        .collect();
    format!("[{}]", rows.join("; "))
}
