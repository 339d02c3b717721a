//! The parametrisation of Sec. 3.2: `P` (3.46)-(3.48) from `P_Lambda`, `Pbar = P A_g^T P^{-1}`
//! (3.60), `X_D12` (3.53), and the choice of the free blocks of `X_D` (3.72).
//!
//! # `X_D` chosen automatically
//! With `B_d != 0` the block `X_D12 = P_A Pi_C P_B^T` is fixed by the coupling, and the other
//! blocks must dominate it for `X_D > 0`. The free blocks `X_D11`, `X_D22`, `X_D33` (with
//! `X_D13 = X_D23 = 0`, (3.72)) are chosen by two small SDPs in `P_g(X_D) = P^{-1} X_D P^{-T}`
//! (3.50), which is affine in them:
//!
//! ```text
//!   stage 1:  kappa* = min kappa  s.t.  I <= P^{-1} (Y + t X12) P^{-T} <= kappa I,  t >= 0,
//!   stage 2:  min nu              s.t.  mu I <= P_g(X_D) <= nu I,  nu <= 2 kappa* mu,
//! ```
//!
//! both with the (3.71) constraint below (homogenised by `t` in stage 1). Stage 1 is the
//! smallest condition number `P_g` can have (`t = 1/mu` removes the scale; `t -> 0` is the limit
//! `X_D -> infinity`, which is where the infimum often lies). Stage 2 then takes the smallest
//! `P_g` (in `lambda_max`) whose condition number is within a factor [`COND_SLACK`] = 2 of it:
//! the scale of `P_g` is not free in practice, since `S_g` (3.35) grows with it. The
//! (3.71) constraint, in terms of the `Pbar` blocks, is
//! - Case i (`Pbar_22` Hurwitz, spectral abscissa `alpha < 0`): `He((Pbar_22 + w I) X22) +
//!   He(Pbar_21 X12) <= 0` with `w = |alpha| / 2`, which makes (3.42) hold with the decay rate `w`
//!   relative to `P_g` (`Pi_B^T He(P_g A_g) Pi_B <= -2 w Pi_B^T P_g Pi_B`);
//! - Case ii (`Pbar_22` not Hurwitz, (3.81) negative): `He(Pbar_22 X22 + Pbar_21 X12) <= -d I` with
//!   `d` half of `|lambda_max(He(Pbar_21 X12))|`;
//! - the non-strict case: `<= 0` when the left side depends on `X22`, nothing when it is
//!   identically zero (pendulum: `A_g = 0`).
//!
//! With `B_d = 0` (`X12 = 0`) nothing anchors the scale or the units of `P_g` here (THESIS-NOTES
//! A), so `X_D = auto` there takes the direct route of `direct.rs` instead (balanced by the outer
//! states' magnitudes, scaled by the forward loop's gains); a user's `X_D` is always kept.

use nalgebra::{Complex, DMatrix, SymmetricEigen};

use super::sdp::{self, MatrixIneq, Sdp};
use super::{num, OuterError};
use crate::numeric;

type Mat = DMatrix<f64>;

pub(super) fn he(z: &Mat) -> Mat {
    z + z.transpose()
}

pub(super) use crate::numeric::{spectral_norm as norm2, symmetric_part as sym};

/// `S^{-1/2}` of a symmetric positive definite matrix.
pub(super) fn inv_sqrt_spd(s: &Mat) -> Option<Mat> {
    let k = s.nrows();
    if k == 0 {
        return Some(Mat::zeros(0, 0));
    }
    let e = SymmetricEigen::try_new(sym(s), f64::EPSILON, 1000 + 100 * k)?;
    let lmax = e.eigenvalues.iter().copied().fold(0.0, f64::max);
    if e.eigenvalues
        .iter()
        .any(|&l| l <= 1e-14 * lmax || !l.is_finite())
    {
        return None;
    }
    let d = Mat::from_diagonal(&e.eigenvalues.map(|l| 1.0 / l.sqrt()));
    Some(&e.eigenvectors * d * e.eigenvectors.transpose())
}

/// The blocks of `P_Lambda` (3.47).
#[derive(Debug, Clone)]
pub(super) struct PLambda {
    pub p_a: Mat,
    pub p_b: Mat,
    pub p_n: Mat,
}

/// `P_Lambda` from the user's `n_g x n_g` matrix (block diagonal, each block nonsingular) or, by
/// default, `P_A = (Pi_A Pi_A^T)^{-1/2}`, `P_B = I`, `P_N = I`: every row block of `P` (3.48)
/// then has orthonormal rows (`Pi_B` and the annihilator of (3.46) are orthonormal already).
pub(super) fn p_lambda(
    given: Option<&Mat>,
    pi_a: &Mat,
    a: usize,
    b: usize,
    c: usize,
) -> Result<PLambda, OuterError> {
    match given {
        None => {
            let g = pi_a * pi_a.transpose();
            let p_a = inv_sqrt_spd(&g).ok_or_else(|| OuterError::PLambda {
                reason: "Pi_A Pi_A^T is singular, so P_A = (Pi_A Pi_A^T)^{-1/2} does not exist"
                    .to_string(),
            })?;
            Ok(PLambda {
                p_a,
                p_b: Mat::identity(b, b),
                p_n: Mat::identity(c, c),
            })
        }
        Some(pl) => {
            let k = a + b + c;
            let off = |r0: usize, rn: usize, c0: usize, cn: usize| -> f64 {
                pl.view((r0, c0), (rn, cn))
                    .iter()
                    .map(|v| v.abs())
                    .fold(0.0, f64::max)
            };
            let scale = pl.iter().map(|v| v.abs()).fold(0.0, f64::max);
            let mut worst: f64 = 0.0;
            let starts = [(0, a), (a, b), (a + b, c)];
            for (i, &(r0, rn)) in starts.iter().enumerate() {
                for (j, &(c0, cn)) in starts.iter().enumerate() {
                    if i != j && rn > 0 && cn > 0 {
                        worst = worst.max(off(r0, rn, c0, cn));
                    }
                }
            }
            if worst > 1e-12 * scale {
                return Err(OuterError::PLambda {
                    reason: format!(
                        "P_Lambda must be block diagonal with blocks of sizes n - p = {a}, \
                         n_g - p_g = {b}, p - n + p_g = {c} (3.47); the largest off-block entry \
                         is {worst:e}"
                    ),
                });
            }
            debug_assert_eq!(pl.nrows(), k);
            let p_a = pl.view((0, 0), (a, a)).into_owned();
            let p_b = pl.view((a, a), (b, b)).into_owned();
            let p_n = pl.view((a + b, a + b), (c, c)).into_owned();
            for (name, blk) in [("P_A", &p_a), ("P_B", &p_b), ("P_N", &p_n)] {
                if blk.nrows() > 0 {
                    let r = numeric::rank(blk).map_err(num("rank of a P_Lambda block"))?;
                    if r < blk.nrows() {
                        return Err(OuterError::PLambda {
                            reason: format!(
                                "{name} ({}x{}) has rank {r}: the blocks of P_Lambda must be \
                                 full rank (3.47)",
                                blk.nrows(),
                                blk.ncols()
                            ),
                        });
                    }
                }
            }
            Ok(PLambda { p_a, p_b, p_n })
        }
    }
}

/// `P` of (3.48): rows `P_A Pi_A`, `P_B Pi_B^T`, `P_N [Pi_A^T Pi_B]^{perp T}`.
pub(super) fn assemble_p(pl: &PLambda, pi_a: &Mat, pi_b: &Mat, n_perp_t: &Mat) -> Mat {
    let ng = pi_b.nrows();
    let (a, b, c) = (pl.p_a.nrows(), pl.p_b.nrows(), pl.p_n.nrows());
    let mut p = Mat::zeros(a + b + c, ng);
    p.view_mut((0, 0), (a, ng)).copy_from(&(&pl.p_a * pi_a));
    p.view_mut((a, 0), (b, ng))
        .copy_from(&(&pl.p_b * pi_b.transpose()));
    p.view_mut((a + b, 0), (c, ng))
        .copy_from(&(&pl.p_n * n_perp_t));
    p
}

/// `X_D` from its blocks, (3.52).
pub(super) fn assemble_xd(x11: &Mat, x12: &Mat, x22: &Mat, x33: &Mat) -> Mat {
    let (a, b, c) = (x11.nrows(), x22.nrows(), x33.nrows());
    let k = a + b + c;
    let mut x = Mat::zeros(k, k);
    x.view_mut((0, 0), (a, a)).copy_from(x11);
    x.view_mut((0, a), (a, b)).copy_from(x12);
    x.view_mut((a, 0), (b, a)).copy_from(&x12.transpose());
    x.view_mut((a, a), (b, b)).copy_from(x22);
    x.view_mut((a + b, a + b), (c, c)).copy_from(x33);
    x
}

/// How the free blocks of `X_D` were chosen.
#[derive(Debug, Clone, PartialEq)]
pub enum XdSource {
    /// The user's `X_D`, with `X_D12` replaced by (3.53) (the equality `Pi_A P_g Pi_B = Pi_C`
    /// leaves no choice there). `user_x12` is what the user wrote, for the report.
    Given { user_x12: Mat },
    /// The two SDPs of the module docs (`B_d != 0`).
    AutoSdp {
        /// The smallest condition number of `P_g` over the admissible set (stage 1).
        min_cond: f64,
        /// The bound imposed in stage 2, `COND_SLACK * min_cond`.
        cond_bound: f64,
        status: String,
        iterations: u32,
    },
    /// No `X_D`: `P_g` solved from (3.41)-(3.42) directly (direct.rs), when (3.44) is rank
    /// deficient or, with `B_d = 0`, for `X_D = auto`.
    Direct {
        /// The magnitudes the outer states were balanced by (D^-1).
        balancing: Vec<f64>,
        /// cond(D P_g D) before scaling.
        min_cond: f64,
        /// Decay imposed on (3.42), and the largest it admits (1/s).
        decay: f64,
        max_decay: f64,
        /// How the scale of P_g was set.
        scale: String,
        status: String,
    },
}

/// What the (3.71) constraint of the SDP is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum F371 {
    /// Nothing to impose (no `X22` block, or the left side is identically zero).
    None,
    /// Case i: `He((Pbar_22 + w I) X22) + He(Pbar_21 X12) <= 0`.
    Shifted { w: f64 },
    /// Case ii: `He(Pbar_22 X22 + Pbar_21 X12) <= -d I`.
    Margin { d: f64 },
    /// Non-strict: `He(Pbar_22 X22 + Pbar_21 X12) <= 0`.
    NonStrict,
}

/// Basis of the symmetric `k x k` matrices: `E_ii`, and `E_ij + E_ji` for `i < j`.
pub(super) fn sym_basis(k: usize) -> Vec<Mat> {
    let mut out = Vec::new();
    for j in 0..k {
        for i in 0..=j {
            let mut e = Mat::zeros(k, k);
            e[(i, j)] = 1.0;
            e[(j, i)] = 1.0;
            out.push(e);
        }
    }
    out
}

fn embed(k: usize, off: usize, blk: &Mat) -> Mat {
    let mut x = Mat::zeros(k, k);
    x.view_mut((off, off), blk.shape()).copy_from(blk);
    x
}

pub(super) struct AutoXd {
    pub x_d: Mat,
    pub source: XdSource,
}

/// Factor by which the automatic `X_D` may exceed the smallest condition number of `P_g` in
/// exchange for the smallest scale (see the module docs).
pub(super) const COND_SLACK: f64 = 2.0;

/// The two SDPs of the module docs.
#[allow(clippy::too_many_arguments)]
pub(super) fn auto_xd_sdp(
    pinv: &Mat,
    x12: &Mat,
    a: usize,
    b: usize,
    c: usize,
    p_bar22: &Mat,
    p_bar21: &Mat,
    f371: F371,
    tol: f64,
    max_iter: u32,
) -> Result<AutoXd, OuterError> {
    let pr = XdProblem::new(pinv, x12, (a, b, c), p_bar22, p_bar21, f371);
    let kappa_star = pr.min_cond(tol, max_iter)?;
    pr.smallest_scale(kappa_star, tol, max_iter)
}

/// The data both SDPs share: `P_g` affine in the free blocks of `X_D`, everything in units of
/// the fixed part's size `s0` (so that clarabel sees a problem of order one whatever the units
/// of the coupling), and the coefficients of the (3.71) constraint.
struct XdProblem {
    /// `n_g` and the size `b` of the block `X_D22` of (3.52).
    k: usize,
    b: usize,
    /// `X_D` with only `X_D12` (3.53) filled in, and its `P_g` in units of `s0`.
    x_fixed: Mat,
    pg0s: Mat,
    s0: f64,
    /// `X12 = 0`: nothing fixes the scale, which stage 2 then anchors at `lambda_min(P_g) >= 1`.
    anchored: bool,
    /// The free entries of `X_D` (offset, symmetric basis element) and their `P_g`.
    blocks: Vec<(usize, Mat)>,
    pg_basis: Vec<Mat>,
    /// (3.71): its coefficients, its constant term and its scale, and whether it is imposed.
    f_coeffs: Vec<Mat>,
    c0: Mat,
    fscale: f64,
    use_f: bool,
}

impl XdProblem {
    /// The fixed part `X_D12` (3.53) sets the unit `s0`; with `X12 = 0` there is none and the
    /// problem is `anchored` instead. The (3.71) rows are scaled by `fscale` for the solver.
    fn new(
        pinv: &Mat,
        x12: &Mat,
        (a, b, c): (usize, usize, usize),
        p_bar22: &Mat,
        p_bar21: &Mat,
        f371: F371,
    ) -> XdProblem {
        let k = a + b + c;
        let z = |r: usize, cc: usize| Mat::zeros(r, cc);
        let x_fixed = assemble_xd(&z(a, a), x12, &z(b, b), &z(c, c));
        let pg0 = sym(&(pinv * &x_fixed * pinv.transpose()));
        let s0_raw = norm2(&pg0);
        let anchored = !(s0_raw > 0.0 && s0_raw.is_finite());
        let s0 = if anchored { 1.0 } else { s0_raw };
        // Everything in units of s0: P_g / s0, X_D / s0.
        let pg0s = &pg0 / s0;
        let x12s = x12 / s0;
        let mut blocks: Vec<(usize, Mat)> = Vec::new();
        for (off, size) in [(0, a), (a, b), (a + b, c)] {
            for e in sym_basis(size) {
                blocks.push((off, e));
            }
        }
        let pg_basis: Vec<Mat> = blocks
            .iter()
            .map(|(off, e)| sym(&(pinv * embed(k, *off, e) * pinv.transpose())))
            .collect();
        let zb = Mat::zeros(b, b);

        // (3.71): -(He(A22 X22) + t He(Pbar_21 X12s) + t m I) >= 0, t = 1 (stage 2) or the
        // homogenising variable (stage 1, index nx).
        let (shift, margin) = match f371 {
            F371::None => (0.0, 0.0),
            F371::Shifted { w } => (w, 0.0),
            F371::Margin { d } => (0.0, d / s0),
            F371::NonStrict => (0.0, 0.0),
        };
        let a22 = p_bar22 + Mat::identity(b, b) * shift;
        let c0 = he(&(p_bar21 * &x12s)) + Mat::identity(b, b) * margin;
        let fscale = (norm2(&a22) + norm2(&c0)).max(f64::MIN_POSITIVE);
        let use_f = b > 0 && f371 != F371::None;
        let f_coeffs: Vec<Mat> = blocks
            .iter()
            .map(|(off, e)| {
                if *off == a && e.nrows() == b {
                    -he(&(&a22 * e)) / fscale
                } else {
                    zb.clone()
                }
            })
            .collect();
        XdProblem {
            k,
            b,
            x_fixed,
            pg0s,
            s0,
            anchored,
            blocks,
            pg_basis,
            f_coeffs,
            c0,
            fscale,
            use_f,
        }
    }

    /// Unknowns: the free entries of `X_D`, then two scalars (`t`, `kappa` in stage 1; `mu`,
    /// `nu` in stage 2).
    fn nvar(&self) -> (usize, usize) {
        let nx = self.blocks.len();
        (nx, nx + 2)
    }

    /// Stage 1: `kappa* = inf cond(P_g) = min kappa` s.t. `I <= Pinv (Y + t X12s) Pinv^T <=
    /// kappa I`, `t >= 0`, homogenised so that the limit `X_D -> infinity` (`t -> 0`), where the
    /// infimum often lies, is included.
    fn min_cond(&self, tol: f64, max_iter: u32) -> Result<f64, OuterError> {
        let (nx, nvar) = self.nvar();
        let ng = self.pg0s.nrows();
        let eye = Mat::identity(ng, ng);
        let (zb, zg) = (Mat::zeros(self.b, self.b), Mat::zeros(ng, ng));
        let mut lo_fi = self.pg_basis.clone();
        lo_fi.push(self.pg0s.clone());
        lo_fi.push(zg.clone());
        let mut hi_fi: Vec<Mat> = self.pg_basis.iter().map(|m| -m).collect();
        hi_fi.push(-&self.pg0s);
        hi_fi.push(eye.clone());
        let mut lmis = vec![
            MatrixIneq {
                f0: -&eye,
                fi: lo_fi,
            },
            MatrixIneq {
                f0: zg.clone(),
                fi: hi_fi,
            },
        ];
        if self.use_f {
            let mut fi = self.f_coeffs.clone();
            fi.push(-&self.c0 / self.fscale);
            fi.push(zb.clone());
            lmis.push(MatrixIneq { f0: zb.clone(), fi });
        }
        let mut cvec = vec![0.0; nvar];
        cvec[nx + 1] = 1.0;
        let mut t_nonneg = vec![0.0; nvar];
        t_nonneg[nx] = -1.0;
        // Loose bounds like kappa <= 1e14 upset clarabel's scaling (InsufficientProgress); t is
        // capped instead, at a value far beyond any optimum (t large lets the fixed coupling
        // dominate P_g, which only worsens its conditioning).
        let mut t_up = vec![0.0; nvar];
        t_up[nx] = 1.0;
        let mut scalar = vec![(t_up, 1e6)];
        if self.anchored {
            // X12 = 0: t plays no role; pin it.
            let mut t_up = vec![0.0; nvar];
            t_up[nx] = 1.0;
            scalar.push((t_up, 0.0));
        }
        scalar.push((t_nonneg, 0.0));
        let stage1 = sdp::solve(
            &Sdp {
                nvar,
                c: cvec,
                lmis,
                scalar,
            },
            tol,
            max_iter,
        );
        match stage1 {
            Ok(sol) => Ok(sol.x[nx + 1].max(1.0)),
            Err(f) => Err(OuterError::XdAuto {
                status: format!("stage 1 (smallest condition number): {}", f.status),
                iterations: f.iterations,
                lower_bound: self.s0,
            }),
        }
    }

    /// Stage 2: the smallest `P_g` (`min nu` s.t. `mu I <= P_g <= nu I`) within [`COND_SLACK`]
    /// of the least condition number, with (3.71) at `t = 1`: the scale of `P_g` matters because
    /// `S_g` (3.35) grows with it.
    fn smallest_scale(
        &self,
        kappa_star: f64,
        tol: f64,
        max_iter: u32,
    ) -> Result<AutoXd, OuterError> {
        let (nx, nvar) = self.nvar();
        let ng = self.pg0s.nrows();
        let eye = Mat::identity(ng, ng);
        let (zb, zg) = (Mat::zeros(self.b, self.b), Mat::zeros(ng, ng));
        let kappa_2 = COND_SLACK * kappa_star;
        let mut lo_fi = self.pg_basis.clone();
        lo_fi.push(-&eye);
        lo_fi.push(zg.clone());
        let mut hi_fi: Vec<Mat> = self.pg_basis.iter().map(|m| -m).collect();
        hi_fi.push(zg.clone());
        hi_fi.push(eye.clone());
        let mut lmis = vec![
            MatrixIneq {
                f0: self.pg0s.clone(),
                fi: lo_fi,
            },
            MatrixIneq {
                f0: -&self.pg0s,
                fi: hi_fi,
            },
        ];
        if self.use_f {
            let mut fi = self.f_coeffs.clone();
            fi.push(zb.clone());
            fi.push(zb.clone());
            lmis.push(MatrixIneq {
                f0: -&self.c0 / self.fscale,
                fi,
            });
        }
        let mut cvec = vec![0.0; nvar];
        cvec[nx + 1] = 1.0;
        let mut ratio = vec![0.0; nvar];
        ratio[nx] = -kappa_2;
        ratio[nx + 1] = 1.0;
        let mut mu_lo = vec![0.0; nvar];
        mu_lo[nx] = -1.0;
        let scalar = vec![
            (ratio, 0.0),
            // X12 = 0: the scale is free, anchor lambda_min(P_g) >= 1.
            (mu_lo, if self.anchored { -1.0 } else { 0.0 }),
        ];
        match sdp::solve(
            &Sdp {
                nvar,
                c: cvec,
                lmis,
                scalar,
            },
            tol,
            max_iter,
        ) {
            Ok(sol) => {
                let mut xd = self.x_fixed.clone();
                for (i, (off, e)) in self.blocks.iter().enumerate() {
                    xd += embed(self.k, *off, e) * (sol.x[i] * self.s0);
                }
                Ok(AutoXd {
                    x_d: sym(&xd),
                    source: XdSource::AutoSdp {
                        min_cond: kappa_star,
                        cond_bound: kappa_2,
                        status: sol.status,
                        iterations: sol.iterations,
                    },
                })
            }
            Err(f) => Err(OuterError::XdAuto {
                status: format!("stage 2 (smallest scale): {}", f.status),
                iterations: f.iterations,
                lower_bound: self.s0,
            }),
        }
    }
}

/// Spectral abscissa and eigenvalues (`-inf` and none for an empty matrix).
pub(super) fn abscissa(m: &Mat) -> Result<(f64, Vec<Complex<f64>>), OuterError> {
    if m.nrows() == 0 {
        return Ok((f64::NEG_INFINITY, Vec::new()));
    }
    let h = numeric::is_hurwitz(m).map_err(num("eigenvalues"))?;
    Ok((h.spectral_abscissa, h.eigenvalues))
}
