//! The inner-loop adaptive output-feedback design of thesis Sec. 2.2: the LQR baseline, S_1, the
//! annihilator construction of the 10-step procedure (Sec. 2.2.2), X, P_x, Q_x and the CRM gain L
//! from the LMI (2.20).

use nalgebra::DMatrix;

use hac_dsl::spec::{Choice, Remark6, Subsystem, XChoice};

use crate::assumptions::Augmented;
use crate::error::{fmt_num, SynthError};
use crate::lmi::{self, CrmLmi, LmiOptions};
use crate::max_eig;
use crate::numeric::{self, NumericError};
use crate::numeric::{spectral_norm as norm2, symmetric_part as sym};
use crate::remark6;

type Mat = DMatrix<f64>;

/// The bases X of (2.40) is written in, in the words design.json carries (`steps.bases`): a
/// given X is only meaningful in these coordinates.
pub const BASES: &str = "X acts on N x. B_perp_T: orthonormal rows spanning the left null space \
of B (left singular vectors of B's zero singular values). M: orthonormal columns spanning ker C \
(right singular vectors of C's zero singular values). F = B_perp K_perp (2.47), Xi = [B F M] \
(2.26), N = rows m..n of Xi^-1; N_1 = its first p - m rows (X11), N_2 = the last n - p (X22). \
Another orthonormal choice of M (M Q, Q orthogonal) turns X12 into X12 Q and X22 into Q^T X22 Q.";

/// How X was obtained, for the report.
#[derive(Debug, Clone, PartialEq)]
pub enum XSource {
    /// Given whole in the spec.
    Given,
    /// X11 and X12 given, X22 from (2.44).
    Blocks { x22_from_lyapunov: bool },
    /// Chosen by hac: X12 along N_1 B_cmd, X22 from (2.44), X11 = I + X12 X22^-1 X12^T.
    Auto,
}

/// Every intermediate of the procedure, kept so the report and the tests can show each step.
#[derive(Debug, Clone)]
pub struct InnerSteps {
    /// Step 1: S_1 = ((CB)^T CB)^-1 (CB)^T (2.17), m x p.
    pub s1: Mat,
    /// Step 2: B^{perp T} ((n-m) x n, orthonormal rows) and M = C^{T perp} (n x (n-p)).
    pub b_perp_t: Mat,
    pub m: Mat,
    /// Step 3: G (2.53), H (2.54), U with A32 = G + U H Hurwitz.
    pub g: Mat,
    pub h: Mat,
    pub u: Mat,
    /// Why U was chosen as it was.
    pub u_note: String,
    /// Step 4: K (2.50), F (2.47), N_2 (2.46).
    pub k: Mat,
    pub f: Mat,
    pub n2: Mat,
    /// Step 5: Xi (2.26) and N = N_0 Xi^-1 (2.36); N_1 its first p - m rows.
    pub xi: Mat,
    pub n: Mat,
    pub n1: Mat,
    /// Blocks of Xi^-1 A Xi used by (2.43): A22 = N_1 A M, A32 = N_2 A M.
    pub a22: Mat,
    pub a32: Mat,
    /// Steps 6-8.
    pub x12: Mat,
    pub x22: Mat,
    pub x11: Mat,
    /// Qbar_x of (2.44)-(2.45), when X22 was computed.
    pub qbar_x: Option<Mat>,
}

/// A certified-to-be inner-loop design (the certificate is built by the caller).
#[derive(Debug, Clone)]
pub struct InnerDesign {
    /// LQR baseline (2.7): u = K_x^T x, n x m.
    pub k_x: Mat,
    /// Its Riccati solution and relative residual.
    pub p_lqr: Mat,
    pub lqr_residual: f64,
    /// A_m = A + B K_x^T.
    pub a_m: Mat,
    pub s1: Mat,
    pub x: Mat,
    pub x_source: XSource,
    pub p_x: Mat,
    /// Q_x of (2.55) with the requested Psi_max.
    pub q_x: Mat,
    /// The Q_x the LMI was solved with: `q_x_scale * q_x` (below 1 only when a given X lies on
    /// the boundary of (2.43); THESIS-NOTES B).
    pub q_x_scale: f64,
    /// The uncertainty bound the design certifies: `q_x_scale * Psi_max`.
    pub psi_max_certified: f64,
    /// Max eigenvalue of the left side of (2.43) with the Q_x used (negative: X admissible).
    pub x_condition: f64,
    /// CRM gain, n x p.
    pub l: Mat,
    pub lmi: lmi::CrmGain,
    /// Adaptation gain, n x n.
    pub gamma: Mat,
    /// How Remark 6 was met when the spec enforces it.
    pub remark6_note: Option<String>,
    pub steps: InnerSteps,
}

/// The subsystem an inner design is for: every step's error names it and points at it in the
/// spec, so the steps take it rather than the whole subsystem.
pub(crate) struct Ctx<'a> {
    name: &'a str,
    span: hac_dsl::ast::Span,
}

impl<'a> Ctx<'a> {
    pub(crate) fn new(name: &'a str, span: hac_dsl::ast::Span) -> Self {
        Ctx { name, span }
    }
    fn num(&self, step: &'static str) -> impl Fn(NumericError) -> SynthError + '_ {
        move |source| SynthError::Numeric {
            subsystem: self.name.to_string(),
            span: self.span,
            step,
            source: Box::new(source),
        }
    }
    fn knob(&self, message: String) -> SynthError {
        SynthError::Knob {
            subsystem: self.name.to_string(),
            span: self.span,
            message,
        }
    }
}

/// The augmented plant (2.4) the procedure works on: `A`, `B`, `C` and `B_cmd`.
#[derive(Clone, Copy)]
pub(crate) struct Plant<'a> {
    pub a: &'a Mat,
    pub b: &'a Mat,
    pub c: &'a Mat,
    pub b_cmd: &'a Mat,
}

/// The spec's knobs of the inner loop: its `inner` block and `Psi_max` of (2.55).
#[derive(Clone, Copy)]
pub(crate) struct Knobs<'a> {
    /// LQR weights of the baseline (2.7).
    pub q: &'a Mat,
    pub r: &'a Mat,
    pub x: &'a XChoice,
    pub objective: hac_dsl::spec::Objective,
    pub remark6: Remark6,
    pub psi_max: f64,
    /// Passed through to the design (the adaptation gain of (2.57)).
    pub gamma: &'a Mat,
}

/// Runs the 10-step procedure of Sec. 2.2.2 on the augmented plant.
pub fn design(sub: &Subsystem, aug: &Augmented) -> Result<InnerDesign, SynthError> {
    let kn = &sub.design.inner;
    procedure(
        &Ctx::new(&sub.name, sub.name_span),
        &Plant {
            a: &aug.a,
            b: &aug.b,
            c: &aug.c,
            b_cmd: &aug.b_cmd,
        },
        &Knobs {
            q: &kn.q,
            r: &kn.r,
            x: &kn.x,
            objective: kn.objective,
            remark6: kn.remark6,
            psi_max: sub.design.psi_max,
            gamma: &kn.gamma,
        },
    )
}

/// [`design`] on plain matrices: the outer loop's tests design their inner loops with it, so
/// that they exercise the procedure the synthesis runs and not a copy of it.
pub(crate) fn procedure(cx: &Ctx, pl: &Plant, kn: &Knobs) -> Result<InnerDesign, SynthError> {
    // Baseline LQR (2.7).
    let lq = numeric::lqr(pl.a, pl.b, kn.q, kn.r).map_err(cx.num("LQR baseline (2.7)"))?;
    let a_m = pl.a + pl.b * lq.k_x.transpose();
    let st = Structure::new(cx, pl)?;
    let qx = QxWeight::new(&st, pl.c, kn.psi_max);
    let xb = choose_x(cx, kn.x, &st, pl.b_cmd, &qx.mtqm)?;
    let (q_x_scale, x_condition) = back_off(cx, &st, &xb, &qx)?;
    let x = assemble_x(&xb.x11, &xb.x12, &xb.x22);
    let p_x = p_x_of(cx, &st, &qx.cs, &x)?;
    let q_used = &qx.q_x * q_x_scale;
    let (gain, remark6_note) = crm_gain(cx, pl, kn, &lq.k_x, &p_x, &q_used)?;
    Ok(InnerDesign {
        k_x: lq.k_x.clone(),
        p_lqr: lq.p.clone(),
        lqr_residual: lq.residual,
        a_m,
        s1: st.s1.clone(),
        x,
        x_source: xb.source.clone(),
        p_x,
        q_x: qx.q_x,
        q_x_scale,
        psi_max_certified: kn.psi_max * q_x_scale,
        x_condition,
        l: gain.l.clone(),
        lmi: gain,
        gamma: kn.gamma.clone(),
        remark6_note,
        steps: st.into_steps(xb),
    })
}

/// The sizes of the inner loop: `n` states, `m` inputs, `p` measurements.
#[derive(Clone, Copy)]
struct Dims3 {
    n: usize,
    m: usize,
    p: usize,
}

impl Dims3 {
    /// Read off the plant's matrices, as the rest of the procedure indexes them.
    fn of(pl: &Plant) -> Dims3 {
        Dims3 {
            n: pl.a.nrows(),
            m: pl.b.ncols(),
            p: pl.c.nrows(),
        }
    }

    /// `n - m`, the order of `X`.
    fn nm(self) -> usize {
        self.n - self.m
    }

    /// `p - m`, the order of `X11`.
    fn pm(self) -> usize {
        self.p - self.m
    }

    /// `n - p`, the order of `X22` and of `A32`.
    fn np_(self) -> usize {
        self.n - self.p
    }
}

/// Steps 1-5 of Sec. 2.2.2: `S_1`, the annihilators, `G`, `H`, `U`, `K`, `F`, `N_2`, `Xi` and
/// `N`. They depend on the plant alone, and fix the coordinates `N x` in which `X` is chosen.
struct Structure {
    dims: Dims3,
    /// `C B`, kept for `P_x` (2.24).
    cb: Mat,
    s1: Mat,
    b_perp_t: Mat,
    mm: Mat,
    step3: Step3,
    f: Mat,
    xi: Mat,
    nmat: Mat,
    n1: Mat,
    n2: Mat,
    a22: Mat,
    a32: Mat,
}

impl Structure {
    /// Steps 1 and 2 here: `S_1` (2.17) is the left inverse of `C B`, which Assumption 1'C makes
    /// full rank, and the annihilators are orthonormal (Appendix B) so that `X` is chosen in
    /// well-conditioned coordinates; steps 3-5 follow in their own steps.
    fn new(cx: &Ctx, pl: &Plant) -> Result<Structure, SynthError> {
        let (b, c) = (pl.b, pl.c);
        let dims = Dims3::of(pl);
        let (n, p) = (dims.n, dims.p);
        // Step 1: S_1 (2.17).
        let cb = c * b;
        let s1 = numeric::left_inverse(&cb).map_err(cx.num("S_1 (2.17)"))?;
        // Step 2: annihilators.
        let b_perp_t = numeric::left_annihilator(b).map_err(cx.num("B annihilator"))?; // (n-m) x n
        let mm = if p == n {
            Mat::zeros(n, 0)
        } else {
            numeric::right_annihilator(c).map_err(cx.num("C annihilator"))? // n x (n-p)
        };
        let step3 = Step3::new(cx, pl, &b_perp_t, &mm)?;
        let (f, n2_formula) = f_and_n2(cx, dims, &step3.k, &b_perp_t)?;
        let s5 = Step5::new(cx, pl, &f, &mm, &n2_formula)?;
        Ok(Structure {
            dims,
            cb,
            s1,
            b_perp_t,
            mm,
            step3,
            f,
            xi: s5.xi,
            nmat: s5.nmat,
            n1: s5.n1,
            n2: s5.n2,
            a22: s5.a22,
            a32: s5.a32,
        })
    }

    /// Every intermediate goes into the design, so that the report and the tests can show each
    /// step of the procedure.
    fn into_steps(self, xb: XBlocks) -> InnerSteps {
        InnerSteps {
            s1: self.s1,
            b_perp_t: self.b_perp_t,
            m: self.mm,
            g: self.step3.g,
            h: self.step3.h,
            u: self.step3.u,
            u_note: self.step3.u_note,
            k: self.step3.k,
            f: self.f,
            n2: self.n2,
            xi: self.xi,
            n: self.nmat,
            n1: self.n1,
            a22: self.a22,
            a32: self.a32,
            x12: xb.x12,
            x22: xb.x22,
            x11: xb.x11,
            qbar_x: xb.qbar_x,
        }
    }
}

/// Step 3 and the first part of step 4: `G` (2.53), `H` (2.54), a `U` that makes
/// `A32 = G + U H` (2.52) Hurwitz, and `K` (2.50).
struct Step3 {
    g: Mat,
    h: Mat,
    u: Mat,
    /// Why U was chosen as it was.
    u_note: String,
    k: Mat,
}

impl Step3 {
    /// `U = 0` when `G` is Hurwitz already (THESIS-NOTES B: it keeps `F = [0; F_1]` (2.28) and
    /// `N_2 B_cmd = 0`, which Lemma 1 needs); else LQR on `(G^T, H^T)`, stabilisable by
    /// Assumption 1'D, whose failure (`H = 0` with `G` unstable) is reported as that assumption.
    fn new(cx: &Ctx, pl: &Plant, b_perp_t: &Mat, mm: &Mat) -> Result<Step3, SynthError> {
        let a = pl.a;
        let (nm, np_) = (Dims3::of(pl).nm(), Dims3::of(pl).np_());
        if np_ == 0 {
            return Ok(Step3 {
                g: Mat::zeros(0, 0),
                h: Mat::zeros(nm, 0),
                u: Mat::zeros(0, nm),
                u_note: "n = p (state feedback): no A32 block".to_string(),
                k: Mat::zeros(0, nm),
            });
        }
        let t = b_perp_t * mm; // (n-m) x (n-p), full column rank by 1'C
        let t_pinv = numeric::pseudo_inverse(&t).map_err(cx.num("(B^perp^T C^T^perp)^+ (2.50)"))?;
        let j = &t * &t_pinv;
        let bam = b_perp_t * a * mm;
        let g = &t_pinv * &bam;
        let i_j = Mat::identity(nm, nm) - &j;
        let h = &i_j * &bam;
        let g_check = numeric::is_hurwitz(&g).map_err(cx.num("eigenvalues of G"))?;
        let h_norm = norm2(&h);
        let scale = norm2(&bam).max(f64::MIN_POSITIVE);
        let (u, u_note) = if g_check.hurwitz {
            // THESIS-NOTES B: U = 0 keeps F = [0; F_1] (2.28) and N_2 B_cmd = 0 (Lemma 1).
            (
                Mat::zeros(np_, nm),
                format!(
                    "U = 0: G is Hurwitz (spectral abscissa {}), ||H|| = {}",
                    fmt_num(g_check.spectral_abscissa),
                    fmt_num(h_norm)
                ),
            )
        } else if h_norm <= 1e-12 * scale {
            return Err(SynthError::Assumption {
                subsystem: cx.name.to_string(),
                span: cx.span,
                id: "1'D",
                message: format!(
                    "A32 = G cannot be made Hurwitz (H = 0, eigenvalues of G: {}): the plant has an unstable transmission zero",
                    g_check.eigenvalues.iter().map(|z| format!("{:.6}{:+.6}j", z.re, z.im)).collect::<Vec<_>>().join(", ")
                ),
            });
        } else {
            // (G^T, H^T) is stabilisable by Assumption 1'D: LQR on the dual gives U.
            let sol = numeric::lqr(
                &g.transpose(),
                &h.transpose(),
                &Mat::identity(np_, np_),
                &Mat::identity(nm, nm),
            )
            .map_err(cx.num("U from (G^T, H^T) (2.52)"))?;
            (
                sol.k_x.clone(),
                format!(
                    "U by LQR on (G^T, H^T): G has spectral abscissa {}; U(I - J) != 0, so (2.28) and Lemma 1 need not hold (THESIS-NOTES B)",
                    fmt_num(g_check.spectral_abscissa)
                ),
            )
        };
        // Step 4 (first part): K (2.50).
        let k = &t_pinv + &u * &i_j;
        Ok(Step3 { g, h, u, u_note, k })
    }
}

/// Step 4: `F = B^perp K^perp` (2.47) and `N_2 = K B^{perp T}` (2.46). `F` must have the `p - m`
/// columns that complete `[B F M]` to a basis, which fails when `K` lost rank: a knob error
/// rather than a singular `Xi` later.
fn f_and_n2(cx: &Ctx, dims: Dims3, k: &Mat, b_perp_t: &Mat) -> Result<(Mat, Mat), SynthError> {
    let (nm, pm, np_) = (dims.nm(), dims.pm(), dims.np_());
    let k_perp = if k.nrows() == 0 {
        Mat::identity(nm, nm)
    } else {
        numeric::right_annihilator(k).map_err(cx.num("K annihilator (2.47)"))?
    };
    let f = b_perp_t.transpose() * &k_perp; // n x (p-m)
    if f.ncols() != pm {
        return Err(cx.knob(format!(
            "F of (2.47) has {} columns where p - m = {pm}: K has rank {} instead of n - p = {np_}",
            f.ncols(),
            nm - f.ncols()
        )));
    }
    Ok((f, k * b_perp_t))
}

/// Step 5: `Xi = [B F M]` (2.26), `N = N_0 Xi^-1` (2.36) with its blocks `N_1`, `N_2`, and the
/// blocks `A22 = N_1 A M`, `A32 = N_2 A M` of `Xi^-1 A Xi` that (2.43) is written in.
struct Step5 {
    xi: Mat,
    nmat: Mat,
    n1: Mat,
    n2: Mat,
    a22: Mat,
    a32: Mat,
}

impl Step5 {
    /// `N_2` read off `Xi^-1` must be the `K B^{perp T}` of (2.46), as (2.30) says; a mismatch
    /// means the annihilators are numerically inconsistent, and is refused before `X` is built
    /// on them.
    fn new(cx: &Ctx, pl: &Plant, f: &Mat, mm: &Mat, n2_formula: &Mat) -> Result<Step5, SynthError> {
        let (a, b) = (pl.a, pl.b);
        let Dims3 { n, m, p } = Dims3::of(pl);
        let (nm, pm, np_) = (n - m, p - m, n - p);
        let mut xi = Mat::zeros(n, n);
        xi.view_mut((0, 0), (n, m)).copy_from(b);
        xi.view_mut((0, m), (n, pm)).copy_from(f);
        xi.view_mut((0, p), (n, np_)).copy_from(mm);
        let xi_inv = numeric::inverse(&xi).map_err(cx.num("Xi of (2.26) is singular"))?;
        let nmat = xi_inv.rows(m, nm).into_owned();
        let n1 = xi_inv.rows(m, pm).into_owned();
        let n2 = xi_inv.rows(p, np_).into_owned();
        // N_2 from Xi^-1 must be the K B^{perp T} of (2.46): (2.30) says so.
        if np_ > 0 {
            let dn = norm2(&(&n2 - n2_formula)) / norm2(&n2).max(f64::MIN_POSITIVE);
            if dn > 1e-8 {
                return Err(cx.knob(format!(
                    "N_2 from Xi^-1 differs from K B^perp^T (2.46) by {} relative",
                    fmt_num(dn)
                )));
            }
        }
        let a22 = &n1 * a * mm;
        let a32 = &n2 * a * mm;
        Ok(Step5 {
            xi,
            nmat,
            n1,
            n2,
            a22,
            a32,
        })
    }
}

/// Step 7's `Q_x = 2 Psi_max ||S_1 C|| I` (2.55): the weight that makes the LMI (2.20) absorb
/// an uncertainty `||Psi||_2 < Psi_max` (Theorem 1); `M^T Q_x M` is the form (2.43)-(2.45) use.
struct QxWeight {
    psi: f64,
    /// `S_1 C`, kept for `P_x` (2.24).
    cs: Mat,
    /// `2 Psi_max ||S_1 C||`.
    q_scalar: f64,
    q_x: Mat,
    mtqm: Mat,
}

impl QxWeight {
    /// `Q_x` is a multiple of the identity, so `M^T Q_x M` is too for the orthonormal `M` of
    /// step 2; it is formed as the product all the same, which is what (2.43) is written in.
    fn new(st: &Structure, c: &Mat, psi: f64) -> QxWeight {
        let cs = &st.s1 * c;
        let cs_norm = norm2(&cs);
        let n = st.dims.n;
        let q_x = Mat::identity(n, n) * (2.0 * psi * cs_norm);
        let mtqm = st.mm.transpose() * &q_x * &st.mm; // (2.55) in the M basis: q I
        QxWeight {
            psi,
            cs,
            q_scalar: 2.0 * psi * cs_norm,
            q_x,
            mtqm,
        }
    }
}

/// (2.43) with the full `Q_x`, and the back-off of THESIS-NOTES B: a given `X` on the boundary
/// of (2.43) (the thesis's printed pendulum `X`) is kept with `Q_x` scaled by `s < 1`, 0.1 %
/// inside the largest admissible, and so certifies `s Psi_max` instead of `Psi_max`; a loss of
/// more than 1 %, or an `X` outside (2.43) even without `Q_x`, is a knob error. Returns `s` and
/// `lambda_max` of the left side of (2.43) with the `Q_x` used.
fn back_off(
    cx: &Ctx,
    st: &Structure,
    xb: &XBlocks,
    qx: &QxWeight,
) -> Result<(f64, f64), SynthError> {
    let np_ = st.dims.np_();
    let (a22, a32, x12, x22) = (&st.a22, &st.a32, &xb.x12, &xb.x22);
    let (psi, q_scalar) = (qx.psi, qx.q_scalar);
    if np_ == 0 {
        return Ok((1.0, f64::NEG_INFINITY));
    }
    let z = a32.transpose() * x22 + x22 * a32 + a22.transpose() * x12 + x12.transpose() * a22;
    let lz = max_eig(&z);
    let full = max_eig(&(&z + &qx.mtqm));
    if full < -1e-9 * q_scalar.max(f64::MIN_POSITIVE) {
        Ok((1.0, full))
    } else if lz < 0.0 && q_scalar > 0.0 {
        // Largest s with lambda_max(Z + s q I) < 0 is -lz / q; stay 0.1 % inside it.
        let s = ((-lz / q_scalar) * (1.0 - 1e-3)).min(1.0);
        if s < 0.99 {
            return Err(cx.knob(format!(
                "the given X satisfies (2.43) only for Psi_max < {} (requested {}): the LMI (2.20) with Q_x of (2.55) is infeasible; use `X = auto`, a larger X22, or a smaller Psi_max",
                fmt_num(psi * (-lz / q_scalar)),
                fmt_num(psi)
            )));
        }
        Ok((s, lz + s * q_scalar))
    } else {
        Err(cx.knob(format!(
            "X is not admissible: the left side of (2.43) has eigenvalue {} >= 0 even without Q_x (A32^T X22 + X22 A32 + A22^T X12 + X12^T A22 must be negative definite); use `X = auto` or a larger X22",
            fmt_num(lz)
        )))
    }
}

/// Step 9: `P_x = (S_1 C)^T (S_1 C B)^-T S_1 C + N^T X N` (2.24), the `P_x` of the KYP
/// conditions (2.16) for which the LMI (2.20) is feasible whenever `X` satisfies (2.43).
fn p_x_of(cx: &Ctx, st: &Structure, cs: &Mat, x: &Mat) -> Result<Mat, SynthError> {
    let scb = &st.s1 * &st.cb;
    let scb_inv_t = numeric::inverse(&scb.transpose()).map_err(cx.num("(S_1 C B)^-T in (2.24)"))?;
    Ok(sym(
        &(cs.transpose() * scb_inv_t * cs + st.nmat.transpose() * x * &st.nmat)
    ))
}

/// The LMI (2.20) of one design: `A`, `C` and `P_x` are fixed, `Q` is the certified `Q_x` or,
/// for Remark 6, that `Q_x` with the Remark 6 bound folded in.
struct Lmi220<'a> {
    cx: &'a Ctx<'a>,
    a: &'a Mat,
    c: &'a Mat,
    p_x: &'a Mat,
    objective: lmi::Objective,
}

impl Lmi220<'_> {
    /// One solve of (2.20) with the margin fallback of [`solve_with_achievable_margin`]; a
    /// failure names the step that asked for it.
    fn solve(&self, q: &Mat, step: &'static str) -> Result<lmi::CrmGain, SynthError> {
        let problem = CrmLmi {
            a: self.a,
            c: self.c,
            p: self.p_x,
            q,
        };
        solve_with_achievable_margin(&problem, self.objective).map_err(|source| SynthError::Lmi {
            subsystem: self.cx.name.to_string(),
            span: self.cx.span,
            step,
            source: Box::new(source),
        })
    }
}

/// Step 10: `L` from the LMI (2.20) with the `Q_x` the design certifies. With `remark6 = on` the
/// minimum-norm `L` is kept when it satisfies Remark 6 already; otherwise (2.20) is solved again
/// with Remark 6 folded into its `Q` ([`remark6_bound`]). Returns the gain and, under
/// `remark6 = on`, how Remark 6 was met.
fn crm_gain(
    cx: &Ctx,
    pl: &Plant,
    kn: &Knobs,
    k_x: &Mat,
    p_x: &Mat,
    q_used: &Mat,
) -> Result<(lmi::CrmGain, Option<String>), SynthError> {
    let lmi220 = Lmi220 {
        cx,
        a: pl.a,
        c: pl.c,
        p_x,
        objective: lmi_objective(kn.objective),
    };
    let gain = lmi220.solve(q_used, "CRM gain L from the LMI (2.20)")?;
    match kn.remark6 {
        Remark6::Report => Ok((gain, None)),
        Remark6::Enforce { decay } => enforce_remark6(&lmi220, pl.b, k_x, q_used, decay, gain),
    }
}

/// Remark 6 (`A + L C + B K_x^T` Hurwitz with the spec's decay) made to hold when the spec
/// enforces it: first by the `L` of (2.20) alone, then by (2.20) with [`remark6_bound`] folded
/// into its `Q` (sufficient, one solve), and last by the joint SDP of [`remark6::solve_joint`],
/// which is exact for this `P_x`; only when that fails too is Remark 6 a knob error.
fn enforce_remark6(
    lmi220: &Lmi220,
    b: &Mat,
    k_x: &Mat,
    q_used: &Mat,
    decay: f64,
    gain: lmi::CrmGain,
) -> Result<(lmi::CrmGain, Option<String>), SynthError> {
    let (cx, a, c, p_x) = (lmi220.cx, lmi220.a, lmi220.c, lmi220.p_x);
    let r6 = a + &gain.l * c + b * k_x.transpose();
    let held = numeric::spectral_abscissa(&r6).map_err(cx.num("Remark 6 eigenvalues"))?;
    if held < -decay {
        let note = format!(
            "Remark 6 holds for the L of the LMI (2.20) alone (spectral abscissa {})",
            fmt_num(held)
        );
        return Ok((gain, Some(note)));
    }
    let q6 = q_used + remark6_bound(p_x, q_used, b, k_x, decay);
    let folded = lmi220.solve(&q6, "Remark 6 folded into (2.20)");
    let (g, route) = match folded {
        Ok(g) => (
            g,
            "(2.20) solved again with Q_x + [He(P_x B K_x^T) + 2 decay P_x - Q_x]_+",
        ),
        Err(_) => {
            let g = remark6::solve_joint(a, b, c, k_x, p_x, q_used, decay).map_err(|f| {
                cx.knob(format!(
                    "Remark 6 cannot be enforced (remark6 = {}): no L satisfies both \
                     He(P_x (A + L C)) + Q_x < 0 (2.20) and He(P_x (A + L C + B \
                     K_x^T)) + 2 decay P_x < 0 with this P_x (the SDP reports {}{}); \
                     the L of (2.20) alone has spectral abscissa {} of A + L C + B \
                     K_x^T. Lower the decay rate, give (2.43) more room (a larger X22 \
                     or a smaller Psi_max), change the LQR weights, or set \
                     remark6 = off",
                    if decay == 0.0 {
                        "on".to_string()
                    } else {
                        format!("{decay} 1/s")
                    },
                    f.status,
                    f.max_eigs.map_or(String::new(), |(m1, m2)| format!(
                        ", max eigenvalues {} and {}",
                        fmt_num(m1),
                        fmt_num(m2)
                    )),
                    fmt_num(held)
                ))
            })?;
            (
                g,
                "one SDP with both inequalities (minimum spectral norm of L)",
            )
        }
    };
    let note = format!(
        "Remark 6 enforced: the L of the LMI (2.20) alone had spectral abscissa {} of A + \
         L C + B K_x^T; {route}",
        fmt_num(held)
    );
    Ok((g, Some(note)))
}

/// Remark 6 as a bound on the LMI's Q: with `S = He(P_x B K_x^T) + 2 decay P_x`, the LMI (2.20)
/// solved with `Q_x + (S - Q_x)_+` (`(.)_+` the positive semidefinite part) in place of `Q_x`
/// implies both (2.20) (the added term is `>= 0`) and `He(P_x (A + L C + B K_x^T)) + 2 decay P_x
/// < 0` (as `Q_x + (S - Q_x)_+ >= S`): the same solver and verification give an `L` that
/// satisfies Remark 6 with the decay rate, with `V = e^T P_x e` as its Lyapunov function.
/// Sufficient, not necessary: where this is infeasible some `L` may still satisfy both with
/// another Lyapunov matrix. Returns the added term `(S - Q_x)_+`.
pub fn remark6_bound(p_x: &Mat, q_x: &Mat, b: &Mat, k_x: &Mat, decay: f64) -> Mat {
    let s = sym(&(p_x * b * k_x.transpose() * 2.0)) + p_x * (2.0 * decay) - q_x;
    let n = s.nrows();
    match nalgebra::SymmetricEigen::try_new(sym(&s), f64::EPSILON, 1000 + 100 * n) {
        Some(e) => {
            let d = Mat::from_diagonal(&e.eigenvalues.map(|l| l.max(0.0)));
            sym(&(&e.eigenvectors * d * e.eigenvectors.transpose()))
        }
        // Never for a finite symmetric matrix; the spectral-norm bound is then a safe S_+.
        None => Mat::identity(n, n) * norm2(&s),
    }
}

/// The LMI's default decay margin is relative to the whole problem's scale; when X sits close to
/// the boundary of (2.43) (a printed X backed off by 0.1 %) the elimination condition itself is
/// smaller than that margin. Then the margin is lowered to a quarter of what the elimination
/// condition allows, once: the result is still verified strictly by the solver's recomputation.
pub fn solve_with_achievable_margin(
    problem: &CrmLmi,
    objective: lmi::Objective,
) -> Result<lmi::CrmGain, lmi::LmiError> {
    let opts = LmiOptions {
        objective,
        ..LmiOptions::default()
    };
    match lmi::solve_crm_gain(problem, &opts) {
        Err(lmi::LmiError::Infeasible {
            balanced_max_eig,
            required_below,
            ..
        }) if balanced_max_eig < 0.0 && required_below < 0.0 => {
            let margin = opts.margin * 0.25 * (balanced_max_eig / required_below);
            lmi::solve_crm_gain(problem, &LmiOptions { margin, ..opts })
        }
        other => other,
    }
}

/// The spec's objective word to the LMI module's objective.
pub fn lmi_objective(o: hac_dsl::spec::Objective) -> lmi::Objective {
    match o {
        hac_dsl::spec::Objective::MinNorm => lmi::Objective::MinFrobenius,
        hac_dsl::spec::Objective::MinSpectralNorm => lmi::Objective::MinSpectral,
    }
}

fn assemble_x(x11: &Mat, x12: &Mat, x22: &Mat) -> Mat {
    let (pm, np_) = (x11.nrows(), x22.nrows());
    let mut x = Mat::zeros(pm + np_, pm + np_);
    x.view_mut((0, 0), (pm, pm)).copy_from(x11);
    x.view_mut((0, pm), (pm, np_)).copy_from(x12);
    x.view_mut((pm, 0), (np_, pm)).copy_from(&x12.transpose());
    x.view_mut((pm, pm), (np_, np_)).copy_from(x22);
    x
}

/// X22 from the Lyapunov equation (2.44) with Qbar_x 10 % above the bound (2.45) needs: this keeps
/// (2.43) strictly inside its set, by a tenth of Q_x, rather than on its boundary.
fn x22_from_lyapunov(
    cx: &Ctx,
    a22: &Mat,
    a32: &Mat,
    x12: &Mat,
    mtqm: &Mat,
) -> Result<(Mat, Mat), SynthError> {
    let np_ = a32.nrows();
    let w = mtqm + a22.transpose() * x12 + x12.transpose() * a22;
    let w = sym(&w);
    let (wmin, wmax) = numeric::symmetric_min_max(&w).map_err(cx.num("(2.45)"))?;
    let delta = 0.1 * wmax.abs().max(wmin.abs()).max(f64::MIN_POSITIVE);
    // Qbar_x > W and Qbar_x > 0.
    let shift = if wmin + delta > 0.0 {
        delta
    } else {
        delta - wmin
    };
    let qbar = &w + Mat::identity(np_, np_) * shift;
    let sol =
        numeric::lyapunov(a32, &qbar).map_err(cx.num("X22 from the Lyapunov equation (2.44)"))?;
    Ok((sym(&sol.p), qbar))
}

/// The blocks of `X` (2.40) and how they were obtained.
struct XBlocks {
    x11: Mat,
    x12: Mat,
    x22: Mat,
    /// Qbar_x of (2.44)-(2.45), when X22 was computed.
    qbar_x: Option<Mat>,
    source: XSource,
}

/// Steps 6-8: `X` as the spec gives it, by blocks with `X22` from (2.44), or chosen whole.
fn choose_x(
    cx: &Ctx,
    xc: &XChoice,
    st: &Structure,
    b_cmd: &Mat,
    mtqm: &Mat,
) -> Result<XBlocks, SynthError> {
    let (pm, np_) = (st.dims.pm(), st.dims.np_());
    let (n1, a22, a32) = (&st.n1, &st.a22, &st.a32);
    match xc {
        XChoice::Full(x) => {
            let x = sym(x);
            Ok(XBlocks {
                x11: x.view((0, 0), (pm, pm)).into_owned(),
                x12: x.view((0, pm), (pm, np_)).into_owned(),
                x22: x.view((pm, pm), (np_, np_)).into_owned(),
                qbar_x: None,
                source: XSource::Given,
            })
        }
        XChoice::Blocks { x11, x12, x22 } => {
            let (x22, qbar, from) = match x22 {
                Choice::Given(v) => (sym(v), None, false),
                Choice::Auto => {
                    let (v, q) = x22_from_lyapunov(cx, a22, a32, x12, mtqm)?;
                    (v, Some(q), true)
                }
            };
            Ok(XBlocks {
                x11: sym(x11),
                x12: x12.clone(),
                x22,
                qbar_x: qbar,
                source: XSource::Blocks {
                    x22_from_lyapunov: from,
                },
            })
        }
        XChoice::Auto => {
            // X12 along N_1 B_cmd so that X12^T N_1 B_cmd has full rank (step 6, Remark 4);
            // unit norm, as the thesis's X12 = 1.
            let nb = n1 * b_cmd; // (p-m) x n_e
            let mut x12 = Mat::zeros(pm, np_);
            for j in 0..np_.min(nb.ncols()) {
                x12.column_mut(j).copy_from(&nb.column(j));
            }
            let nrm = norm2(&x12);
            if nrm > 0.0 {
                x12 /= nrm;
            } else if pm > 0 && np_ > 0 {
                x12[(0, 0)] = 1.0;
            }
            let (x22, qbar) = if np_ > 0 {
                let (v, q) = x22_from_lyapunov(cx, a22, a32, &x12, mtqm)?;
                (v, Some(q))
            } else {
                (Mat::zeros(0, 0), None)
            };
            // X11 = I + X12 X22^-1 X12^T: Schur complement I (Proposition 1), as the thesis's rule.
            let x11 = if np_ > 0 {
                let x22_inv = numeric::inverse(&x22).map_err(cx.num("X22^-1"))?;
                Mat::identity(pm, pm) + &x12 * x22_inv * x12.transpose()
            } else {
                Mat::identity(pm, pm)
            };
            Ok(XBlocks {
                x11,
                x12,
                x22,
                qbar_x: qbar,
                source: XSource::Auto,
            })
        }
    }
}
