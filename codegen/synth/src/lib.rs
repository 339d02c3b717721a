//! Synthesis: from a validated spec to a certified design (thesis ch. 2-3).
//!
//! [`numeric`] is the dense linear-algebra core every synthesis step is built on (LQR, Lyapunov
//! and Riccati solvers, subspaces, zeros, the matrix exponential).
//!
//! Per subsystem: the integral-augmented plant (2.4), the checks of Assumption 1' (a failure is
//! an error naming the assumption), the inner-loop procedure of Sec. 2.2.2, and the certificate
//! that re-checks every condition of Theorem 2 on the final matrices. A design whose hard checks
//! fail is an error, never a design.

pub mod assumptions;
#[cfg(feature = "solve")]
mod blas;
pub mod certificate;
pub mod conic;
pub mod error;
pub mod inner;
pub mod limiter;
pub mod lmi;
pub mod margins;
pub mod numeric;
pub mod offline;
pub mod outer;
pub mod remark6;
pub mod robust;
pub mod sampled;

use nalgebra::{Complex, DMatrix};

use hac_dsl::spec::{Dims, Spec, Subsystem};

use crate::numeric::symmetric_part as sym;
pub use assumptions::{AssumptionReport, Augmented};
pub use certificate::{Certificate, Check};
pub use error::SynthError;
pub use inner::InnerDesign;

type Mat = DMatrix<f64>;

/// Proof that a design went through certification: only this module can make one, so a
/// [`SubsystemDesign`] cannot be assembled by hand with uncertified gains.
#[derive(Debug, Clone)]
pub struct Certified(());

#[derive(Debug, Clone)]
pub struct SubsystemDesign {
    pub name: String,
    pub dims: Dims,
    pub plant: Augmented,
    pub assumptions: AssumptionReport,
    pub inner: InnerDesign,
    pub margins: Margins,
    /// The outer loop (thesis ch. 3), when the subsystem has one.
    pub outer: Option<outer::OuterDesign>,
    /// Each limiter of the spec, by name (Sec. 3.6).
    pub limiters: Vec<(String, limiter::LimiterDesign)>,
    /// The output limiter, saturation handling and projection of Theta (issue 16).
    pub robust: robust::RobustDesign,
    /// Eigenvalues of the nominal loops, for the report.
    pub modes: Modes,
    pub certificate: Certificate,
    pub certified: Certified,
}

/// Loop-at-input margins (THESIS-NOTES E) of the baseline: the state-feedback loop
/// u = K_x^T x, and the output-feedback compensator formed by the CRM as an observer.
#[derive(Debug, Clone)]
pub struct Margins {
    pub state_feedback: Vec<margins::InputMargin>,
    pub output_feedback: Vec<margins::InputMargin>,
    /// The whole hierarchical loop, outer loop closed ([`margins::hierarchical_loop`]); empty
    /// without an outer loop.
    pub hierarchical: Vec<margins::InputMargin>,
}

impl Margins {
    pub fn compute(pl: &Augmented, d: &InnerDesign) -> Result<Margins, margins::MarginError> {
        let sf = margins::state_feedback_loop(&pl.a, &pl.b, &d.k_x);
        let of = margins::output_feedback_loop(&pl.a, &pl.b, &pl.c, &d.k_x, &d.l)?;
        Ok(Margins {
            state_feedback: margins::input_margins(&sf)?,
            output_feedback: margins::input_margins(&of)?,
            hierarchical: Vec::new(),
        })
    }
}

#[derive(Debug, Clone, Default)]
pub struct Modes {
    /// A_m = A + B K_x^T.
    pub reference_model: Vec<Complex<f64>>,
    /// A + L C (the error dynamics (2.12) with no uncertainty).
    pub error_dynamics: Vec<Complex<f64>>,
    /// A + L C + B K_x^T (Remark 6).
    pub remark6: Vec<Complex<f64>>,
    /// Plant with B_gd and the kinematics, inner loop and its reference model closed.
    pub coupled: Option<Vec<Complex<f64>>>,
}

#[derive(Debug, Clone)]
pub struct Design {
    pub subsystems: Vec<SubsystemDesign>,
}

/// Synthesises and certifies every subsystem; returns all failures, not just the first.
pub fn synthesize(spec: &Spec) -> Result<Design, Vec<SynthError>> {
    let mut out = Vec::new();
    let mut errs = Vec::new();
    for sub in &spec.subsystems {
        match synthesize_subsystem(sub) {
            Ok(d) => out.push(d),
            Err(e) => errs.push(e),
        }
    }
    if errs.is_empty() {
        Ok(Design { subsystems: out })
    } else {
        Err(errs)
    }
}

/// Largest augmented inner order `n = n_p + n_e`: the loop-at-input margins analyse the
/// output-feedback loop of `2 n` states, at most [`margins::MAX_STATES`].
pub const MAX_INNER_ORDER: usize = margins::MAX_STATES / 2;

/// Largest outer reference-model order `n + n_g + n_eg`: its Lyapunov equation is solved densely
/// with at most [`crate::numeric::lyapunov::MAX_UNKNOWNS`] unknowns.
pub const MAX_OUTER_ORDER: usize = 40;

/// The size limits, checked before any work: a 200-state plant used to spend ten minutes in
/// O(n^4) controllability checks before the margins refused it.
fn check_size(sub: &Subsystem) -> Result<(), SynthError> {
    let d = sub.dims();
    let outer = d.n + d.n_g.unwrap_or(0) + d.n_eg.unwrap_or(0);
    let message = if d.n > MAX_INNER_ORDER {
        format!(
            "the augmented inner loop has n = n_p + n_e = {} states, more than the {MAX_INNER_ORDER} \
             hac designs for (its margins analyse a loop of 2n states)",
            d.n
        )
    } else if d.n_g.is_some() && outer > MAX_OUTER_ORDER {
        format!(
            "the outer reference model has n + n_g + n_eg = {outer} states, more than the \
             {MAX_OUTER_ORDER} hac designs for"
        )
    } else {
        return Ok(());
    };
    Err(SynthError::Knob {
        subsystem: sub.name.clone(),
        span: sub.name_span,
        message,
    })
}

pub fn synthesize_subsystem(sub: &Subsystem) -> Result<SubsystemDesign, SynthError> {
    check_size(sub)?;
    let plant = assumptions::augment(sub);
    let report = assumptions::check(sub, &plant)?;
    let inner = inner::design(sub, &plant)?;
    let (mut certificate, modes) = certify_inner(sub, &plant, &inner);
    let mut robust = robust::design(sub, &inner, &mut certificate)?;
    let fail = |failed: Vec<Check>| SynthError::Certificate {
        subsystem: sub.name.clone(),
        span: sub.name_span,
        failed,
    };
    let failed = certificate.failed_hard();
    if !failed.is_empty() {
        return Err(fail(failed));
    }
    let mut margins = Margins::compute(&plant, &inner).map_err(|source| SynthError::Knob {
        subsystem: sub.name.clone(),
        span: sub.name_span,
        message: format!("stability margins: {source}"),
    })?;
    let outer = match outer_input(sub, &plant, &inner) {
        Some(input) => {
            let od = sub.design.outer.as_ref();
            let opts = outer::OuterOptions {
                forward_gain: od.and_then(|od| od.forward_gain.clone()),
                lmi: lmi::LmiOptions {
                    objective: od.map_or(lmi::Objective::MinFrobenius, |od| {
                        inner::lmi_objective(od.objective)
                    }),
                    ..Default::default()
                },
                sample_rate_hz: Some(sub.design.rate_hz),
                ..Default::default()
            };
            let o =
                outer::design_outer_with(&input, &opts).map_err(|source| SynthError::Outer {
                    subsystem: sub.name.clone(),
                    span: sub.name_span,
                    source: Box::new(source),
                })?;
            for c in &o.checks {
                certificate.push(Check {
                    name: format!("outer: {}", c.name),
                    ..c.clone()
                });
            }
            sampled_outer_check(&mut certificate, sub, &o);
            Some(o)
        }
        None => None,
    };
    if let Some(o) = &outer {
        margins.hierarchical = o
            .whole_loop_margins
            .clone()
            .map_err(|source| SynthError::Knob {
                subsystem: sub.name.clone(),
                span: sub.name_span,
                message: format!("stability margins of the whole loop: {source}"),
            })?;
    }
    robust::gain_margin_checks(sub, &margins, &mut certificate);
    robust.anti_windup = robust::anti_windup(
        sub,
        &inner,
        &modes.reference_model,
        outer.as_ref().map(|o| &o.forward.k_bar),
        !robust.limits.is_empty(),
    )?;
    let mut limiters = Vec::new();
    if let Some(o) = &outer {
        let n = plant.a.nrows();
        let n_bar = o.dims.n_bar();
        for lim in &sub.limiters {
            let err = |source: limiter::LimiterError| SynthError::Limiter {
                subsystem: sub.name.clone(),
                span: sub.name_span,
                limiter: lim.name.clone(),
                source: Box::new(source),
            };
            let mut limits = Vec::new();
            for ls in &lim.limits {
                // Reference-model state xbar_m = [x_m; x_gm; x_fm]; x_m starts with the inner states.
                let index = match ls.index {
                    hac_dsl::spec::StateRef::Inner(i) => i,
                    hac_dsl::spec::StateRef::Outer(i) => n + i,
                };
                limits.push(
                    limiter::Limit::state(&ls.state, index, n_bar, ls.inside, ls.outside)
                        .map_err(err)?,
                );
            }
            let d = limiter::design_limiter_for(
                o,
                &inner.l,
                &plant.c,
                &inner.p_x,
                lim.q_bar.given(),
                &lim.k_r,
                &lim.r_lim,
                &limits,
            )
            .map_err(err)?;
            for c in &d.checks {
                certificate.push(Check {
                    name: format!("limiter {}: {}", lim.name, c.name),
                    ..c.clone()
                });
            }
            limiters.push((lim.name.clone(), d));
        }
    }
    let failed = certificate.failed_hard();
    if !failed.is_empty() {
        return Err(fail(failed));
    }
    Ok(SubsystemDesign {
        name: sub.name.clone(),
        dims: sub.dims(),
        plant,
        assumptions: report,
        inner,
        margins,
        outer,
        limiters,
        robust,
        modes,
        certificate,
        certified: Certified(()),
    })
}

/// The outer-loop problem of a subsystem with its inner design, when it has an outer loop.
pub fn outer_input<'a>(
    sub: &'a Subsystem,
    plant: &'a Augmented,
    inner: &'a InnerDesign,
) -> Option<outer::OuterInput<'a>> {
    let (po, od) = (plant.outer.as_ref()?, sub.design.outer.as_ref()?);
    Some(outer::OuterInput {
        a: &plant.a,
        b: &plant.b,
        b_cmd: &plant.b_cmd,
        c: &plant.c,
        k_x: &inner.k_x,
        s1: &inner.s1,
        p_x: &inner.p_x,
        l: &inner.l,
        n: &inner.steps.n,
        m: &inner.steps.m,
        x: &inner.x,
        b_d: &po.b_d,
        b_g: &po.b_g,
        a_g: &po.a_g,
        c_g: &po.c_g,
        c_gz: &po.c_gz,
        q_f: &od.q,
        r_f: &od.r,
        x_d: od.x_d.given(),
        p_lambda: od.p_lambda.given(),
        q_g: od.q_g.given(),
    })
}

fn eigs(m: &Mat) -> Vec<Complex<f64>> {
    numeric::eigenvalues(m).unwrap_or_default()
}

fn abscissa(e: &[Complex<f64>]) -> f64 {
    e.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max)
}

fn fro(m: &Mat) -> f64 {
    m.norm()
}

/// Largest eigenvalue of the symmetric part; -inf for an empty matrix.
pub(crate) fn max_eig(m: &Mat) -> f64 {
    if m.is_empty() {
        return f64::NEG_INFINITY;
    }
    numeric::symmetric_max_eigenvalue(&sym(m)).unwrap_or(f64::NAN)
}

fn min_eig(m: &Mat) -> f64 {
    if m.is_empty() {
        return f64::INFINITY;
    }
    numeric::symmetric_min_eigenvalue(&sym(m)).unwrap_or(f64::NAN)
}

/// The inner-loop certificate: every hypothesis of Theorem 2 and every identity the procedure
/// relies on, recomputed from the final matrices (not taken from the steps that produced them).
pub fn certify_inner(sub: &Subsystem, pl: &Augmented, d: &InnerDesign) -> (Certificate, Modes) {
    let mut c = Certificate::default();
    let reference_model = baseline_checks(&mut c, sub, pl, d);
    similarity_checks(&mut c, pl, d);
    p_x_checks(&mut c, pl, d);
    let acl = &pl.a + &d.l * &pl.c;
    lmi_checks(&mut c, sub, d, &acl);
    let (error_dynamics, remark6) = loop_checks(&mut c, sub, pl, d, &acl);
    let coupled = coupled_check(&mut c, pl, d);
    sampled_inner_check(&mut c, sub, pl, d);
    remark4_checks(&mut c, pl, d);
    let modes = Modes {
        reference_model,
        error_dynamics,
        remark6,
        coupled,
    };
    (c, modes)
}

/// The baseline (2.7): the LQR's Riccati residual and `A_m = A + B K_x^T` Hurwitz, which the
/// reference model (2.8) needs. Returns the eigenvalues of `A_m`.
fn baseline_checks(
    c: &mut Certificate,
    sub: &Subsystem,
    pl: &Augmented,
    d: &InnerDesign,
) -> Vec<Complex<f64>> {
    let (a, b) = (&pl.a, &pl.b);
    let lqr_res = numeric::care_residual(a, b, &sub.design.inner.q, &sub.design.inner.r, &d.p_lqr)
        .unwrap_or(f64::NAN);
    c.at_most(
        "LQR Riccati relative residual",
        "(2.7)",
        lqr_res,
        1e-9,
        true,
    );
    let am = eigs(&(a + b * d.k_x.transpose()));
    c.less(
        "A_m = A + B K_x^T Hurwitz (spectral abscissa)",
        "(2.7)",
        abscissa(&am),
        0.0,
        true,
    );
    am
}

/// The annihilators and the similarity transform of steps 2-5: `N B = 0`, `C M = 0` (2.19),
/// `N M = [0; I]` (2.38) and `A32` Hurwitz (2.49), on which (2.43) and `P_x` (2.24) rest.
fn similarity_checks(c: &mut Certificate, pl: &Augmented, d: &InnerDesign) {
    let (b, cm, st) = (&pl.b, &pl.c, &d.steps);
    let nb = fro(&(&st.n * b)) / fro(b).max(f64::MIN_POSITIVE);
    c.at_most("N B = 0 (relative)", "(2.19)", nb, 1e-10, true);
    if st.m.ncols() > 0 {
        let cmm = fro(&(cm * &st.m)) / fro(cm).max(f64::MIN_POSITIVE);
        c.at_most("C M = 0 (relative)", "(2.19)", cmm, 1e-10, true);
        let nm = &st.n * &st.m;
        let (pm, np_) = (st.x11.nrows(), st.x22.nrows());
        let mut want = Mat::zeros(pm + np_, np_);
        want.view_mut((pm, 0), (np_, np_))
            .copy_from(&Mat::identity(np_, np_));
        c.at_most("N M = [0; I]", "(2.38)", fro(&(nm - want)), 1e-9, true);
        let a32 = eigs(&st.a32);
        c.less(
            "A32 Hurwitz (spectral abscissa)",
            "(2.49)",
            abscissa(&a32),
            0.0,
            true,
        );
    }
}

/// `X > 0` (2.40) inside the set (2.43), and `P_x` (2.24) positive definite with the KYP
/// equality `P_x B = (S_1 C)^T` (2.16) that makes the error dynamics SPR.
fn p_x_checks(c: &mut Certificate, pl: &Augmented, d: &InnerDesign) {
    let (b, cm) = (&pl.b, &pl.c);
    if !d.x.is_empty() {
        c.greater("X > 0 (min eigenvalue)", "(2.40)", min_eig(&d.x), 0.0, true);
    }
    if d.steps.m.ncols() > 0 {
        c.less(
            "(2.43) with the certified Q_x (max eigenvalue)",
            "(2.43)",
            d.x_condition,
            0.0,
            true,
        );
    }
    let (pmin, pmax) = (min_eig(&d.p_x), max_eig(&d.p_x));
    c.greater("P_x > 0 (min eigenvalue)", "(2.24)", pmin, 0.0, true);
    c.note(format!(
        "max eigenvalue {pmax:.4e}, condition number {:.3e}",
        pmax / pmin
    ));
    let cs = &d.s1 * cm;
    let kyp = fro(&(&d.p_x * b - cs.transpose())) / fro(&cs).max(f64::MIN_POSITIVE);
    c.at_most("P_x B = (S_1 C)^T (relative)", "(2.16)", kyp, 1e-9, true);
    let scb = &d.s1 * cm * b;
    c.at_most(
        "S_1 C B symmetric (relative)",
        "(2.16) corollary",
        fro(&(&scb - scb.transpose())) / fro(&scb).max(f64::MIN_POSITIVE),
        1e-9,
        true,
    );
}

/// The LMI (2.20), recomputed with the returned `L` (`acl = A + L C`), and the uncertainty
/// bound it certifies (Theorem 1): with `Q_x` backed off (THESIS-NOTES B) the requested `Q_x`
/// is reported as a soft check and the certified `Psi_max` must stay within 1 % of the request.
fn lmi_checks(c: &mut Certificate, sub: &Subsystem, d: &InnerDesign, acl: &Mat) {
    let he = &d.p_x * acl + acl.transpose() * &d.p_x;
    let full = max_eig(&(&he + &d.q_x));
    let used = max_eig(&(&he + &d.q_x * d.q_x_scale));
    if d.q_x_scale < 1.0 {
        c.less(
            "LMI (2.20) with the requested Q_x (max eigenvalue)",
            "(2.20)",
            full,
            0.0,
            false,
        );
        c.note("X lies on the boundary of (2.43): the LMI is solved with Q_x backed off (THESIS-NOTES B)");
    }
    c.less(
        "LMI (2.20) with the certified Q_x (max eigenvalue)",
        "(2.20)",
        used,
        0.0,
        true,
    );
    c.note(format!("Q_x = {:.6} * 2 Psi_max ||S_1 C|| I", d.q_x_scale));
    c.at_least(
        "certified Psi_max / requested Psi_max",
        "Theorem 1 (2.55)",
        d.q_x_scale,
        0.99,
        true,
    );
    c.note(format!(
        "certifies ||Psi||_2 < {:.6} (requested {})",
        d.psi_max_certified, sub.design.psi_max
    ));
}

/// The error dynamics `A + L C` (2.12) Hurwitz, and Remark 6 (`A + L C + B K_x^T` Hurwitz):
/// reported when the spec leaves it (`remark6 = off`), a hard check with the decay when it
/// enforces it. Returns the two spectra.
fn loop_checks(
    c: &mut Certificate,
    sub: &Subsystem,
    pl: &Augmented,
    d: &InnerDesign,
    acl: &Mat,
) -> (Vec<Complex<f64>>, Vec<Complex<f64>>) {
    let err = eigs(acl);
    c.less(
        "A + L C Hurwitz (spectral abscissa)",
        "(2.12)",
        abscissa(&err),
        0.0,
        true,
    );
    let r6 = eigs(&(acl + &pl.b * d.k_x.transpose()));
    match sub.design.inner.remark6 {
        hac_dsl::spec::Remark6::Report => {
            c.less(
                "A + L C + B K_x^T Hurwitz (spectral abscissa)",
                "Remark 6",
                abscissa(&r6),
                0.0,
                false,
            );
            c.note("recommended, not required (remark6 = on enforces it); may conflict with the coupled loop (THESIS-NOTES B)");
        }
        hac_dsl::spec::Remark6::Enforce { decay } => {
            c.less(
                "A + L C + B K_x^T Hurwitz with the requested decay (spectral abscissa)",
                "Remark 6",
                abscissa(&r6),
                if decay == 0.0 { 0.0 } else { -decay },
                true,
            );
            c.note(format!(
                "enforced by the spec (remark6): decay rate {decay} 1/s. {}",
                d.remark6_note.as_deref().unwrap_or("")
            ));
        }
    }
    (err, r6)
}

/// The nominal loop with `B_gd` and the kinematics put back, the outer loop still open: outside
/// what the inner-loop theorem covers (it neglects `B_gd`), so a soft check, with the marginal
/// kinematic integrators allowed. Returns its spectrum when the subsystem has an outer loop.
fn coupled_check(
    c: &mut Certificate,
    pl: &Augmented,
    d: &InnerDesign,
) -> Option<Vec<Complex<f64>>> {
    pl.outer.as_ref().map(|_| {
        let m = sampled::inner_loop(pl, d, true);
        let e = eigs(&m);
        // Pure kinematic integrators (x_g with no feedback yet) sit at 0: marginal, not unstable.
        // A chain of them (a double integrator) is a Jordan block whose computed eigenvalues
        // split like sqrt(eps): the tolerance follows the block's size.
        let tol = numeric::marginal_tolerance(&m, 1e-9).unwrap_or(1e-9 * m.norm().max(1.0));
        c.at_most(
            "nominal loop with B_gd and kinematics, outer loop open (spectral abscissa)",
            "THESIS-NOTES B",
            abscissa(&e),
            tol,
            false,
        );
        c.note("the inner-loop theorem neglects B_gd; the outer-loop design closes this loop");
        e
    })
}

/// The closed outer loop (Theorem 5's nominal loop, `[x; x_g; x_m; x_gm; x_fm]`) sampled at
/// the spec's rate; its plant states are `x_p` (the first `n_p` of `x`) and `x_g`.
fn sampled_outer_check(c: &mut Certificate, sub: &Subsystem, o: &outer::OuterDesign) {
    let cl = &o.closed_loop;
    let (n, ng) = (cl.layout[0].1, cl.layout[1].1);
    let dt = 1.0 / sub.design.rate_hz;
    let s = sampled::outer_loop(&cl.a, sub.dims().n_p, n, ng, dt);
    sampled_check(c, "outer loop closed", s, sub.design.rate_hz);
}

/// Theorem 2's loop (Remark 6's, no `B_gd`) as it is flown, sampled at the spec's rate with
/// its inputs and output held ([`sampled`]): the continuous conditions above do not see the rate.
fn sampled_inner_check(c: &mut Certificate, sub: &Subsystem, pl: &Augmented, d: &InnerDesign) {
    let m = sampled::inner_loop(pl, d, false);
    let plant: Vec<usize> = (0..sub.dims().n_p).collect();
    let s = sampled::sampled(&m, &plant, 1.0 / sub.design.rate_hz);
    sampled_check(c, "inner loop", s, sub.design.rate_hz);
}

/// The sampled loop's spectral radius below one, a hard check, with the fastest continuous mode
/// against the Nyquist frequency as the note that says what to change.
fn sampled_check(
    c: &mut Certificate,
    what: &str,
    s: numeric::NumResult<sampled::Sampled>,
    rate_hz: f64,
) {
    let (radius, note) = match s {
        Ok(s) => (
            s.radius,
            format!(
                "fastest continuous mode {:.4} rad/s, Nyquist frequency {:.4} rad/s at {rate_hz} \
                 Hz; where this fails, raise the rate or slow the design",
                s.fastest, s.nyquist,
            ),
        ),
        Err(e) => (f64::NAN, format!("not computed: {e}")),
    };
    c.less(
        format!("nominal {what} sampled at the spec's rate, inputs held (spectral radius)"),
        "DESIGN.md section 3",
        radius,
        1.0,
        true,
    );
    c.note(note);
}

/// Remark 4 and Lemma 1, which the outer loop needs: `X12^T N_1 B_cmd` of full rank (else
/// `S_g` (3.35) does not exist) and `N_2 B_cmd = 0`.
fn remark4_checks(c: &mut Certificate, pl: &Augmented, d: &InnerDesign) {
    let st = &d.steps;
    if pl.outer.is_some() && st.x12.nrows() > 0 && st.x12.ncols() > 0 {
        let t = st.x12.transpose() * &st.n1 * &pl.b_cmd;
        let smin = numeric::singular_values(&t)
            .map(|s| s.iter().copied().fold(f64::INFINITY, f64::min))
            .unwrap_or(f64::NAN);
        c.greater(
            "X12^T N_1 B_cmd full rank (smallest singular value)",
            "Remark 4, Lemma 1",
            smin,
            0.0,
            true,
        );
        let n2b = fro(&(&st.n2 * &pl.b_cmd));
        c.at_most("N_2 B_cmd = 0", "Lemma 1", n2b, 1e-9, false);
    }
}
