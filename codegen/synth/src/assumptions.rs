//! The integral-augmented plant (2.4) and the checks of Assumption 1 / 1' before any synthesis.
//! A failing assumption is an error that names it with the numbers that show it.

use nalgebra::{Complex, DMatrix};

use hac_dsl::spec::Subsystem;

use crate::error::{fmt_num, SynthError};
use crate::numeric::{self, NumericError};

type Mat = DMatrix<f64>;

/// The plant in the form the synthesis works on: (2.4) for the inner loop, (3.1) and (1.4) for
/// the outer loop.
#[derive(Debug, Clone)]
pub struct Augmented {
    /// `[A_p 0; -C_pz 0]`, n x n.
    pub a: Mat,
    /// `[B_p; -D_pz]`, n x m.
    pub b: Mat,
    /// `[0; I]`, n x n_e.
    pub b_cmd: Mat,
    /// `[C_p 0; 0 I]`, p x n.
    pub c: Mat,
    /// `[C_pz 0]`, n_e x n.
    pub c_z: Mat,
    /// Outer loop: `B_d = [B_gd; 0]` (n x n_g), `B_g = [B_gp 0]` (n_g x n), `A_g`, `C_g`, `C_gz`.
    pub outer: Option<AugmentedOuter>,
}

#[derive(Debug, Clone)]
pub struct AugmentedOuter {
    pub b_d: Mat,
    pub b_g: Mat,
    pub a_g: Mat,
    pub c_g: Mat,
    pub c_gz: Mat,
}

pub fn augment(sub: &Subsystem) -> Augmented {
    let pl = &sub.plant;
    let d = sub.dims();
    let (n_p, m, l, n_e, n) = (d.n_p, d.m, d.l, d.n_e, d.n);
    let mut a = Mat::zeros(n, n);
    a.view_mut((0, 0), (n_p, n_p)).copy_from(&pl.a_p);
    a.view_mut((n_p, 0), (n_e, n_p)).copy_from(&(-&pl.c_pz));
    let mut b = Mat::zeros(n, m);
    b.view_mut((0, 0), (n_p, m)).copy_from(&pl.b_p);
    b.view_mut((n_p, 0), (n_e, m)).copy_from(&(-&pl.d_pz));
    let mut b_cmd = Mat::zeros(n, n_e);
    b_cmd
        .view_mut((n_p, 0), (n_e, n_e))
        .copy_from(&Mat::identity(n_e, n_e));
    let mut c = Mat::zeros(l + n_e, n);
    c.view_mut((0, 0), (l, n_p)).copy_from(&pl.c_p);
    c.view_mut((l, n_p), (n_e, n_e))
        .copy_from(&Mat::identity(n_e, n_e));
    let mut c_z = Mat::zeros(n_e, n);
    c_z.view_mut((0, 0), (n_e, n_p)).copy_from(&pl.c_pz);
    let outer = pl.outer.as_ref().map(|o| {
        let n_g = o.a_g.nrows();
        let mut b_d = Mat::zeros(n, n_g);
        b_d.view_mut((0, 0), (n_p, n_g)).copy_from(&o.b_gd);
        let mut b_g = Mat::zeros(n_g, n);
        b_g.view_mut((0, 0), (n_g, n_p)).copy_from(&o.b_gp);
        AugmentedOuter {
            b_d,
            b_g,
            a_g: o.a_g.clone(),
            c_g: o.c_g.clone(),
            c_gz: o.c_gz.clone(),
        }
    });
    Augmented {
        a,
        b,
        b_cmd,
        c,
        c_z,
        outer,
    }
}

/// What a square plant's design is, in the words the report, the JSON and the docs use.
pub const SQUARE_ROUTE: &str = "With as many measurements as inputs, C B is square and \
invertible, so every measured output is an input channel: the block N_1 of the annihilator N and \
with it X11 and X12 are empty, and X is X22 alone (n - p square). P_x = (S_1 C)^T (S_1 C B)^-T \
S_1 C + N^T X22 N and the LMI (2.20) are as for tall plants; (2.43) asks only that A32, whose \
eigenvalues are the transmission zeros, be Hurwitz with He(A32^T X22) + M^T Q_x M < 0. This is \
the square case the thesis delegates to Reference [50]. An outer loop needs every state measured \
(n = p) on a square plant: otherwise M^T P_x B_cmd = M^T N^T X22 N B_cmd vanishes (N_2 B_cmd = \
0, Lemma 1) and S_g (3.35) does not exist.";

/// One assumption, as checked.
#[derive(Debug, Clone, PartialEq)]
pub struct AssumptionItem {
    pub id: &'static str,
    pub statement: &'static str,
    pub detail: String,
}

#[derive(Debug, Clone, PartialEq)]
pub struct AssumptionReport {
    /// All hold (a failure is an error, not an entry).
    pub items: Vec<AssumptionItem>,
    /// Finite transmission zeros of (A, B, C, 0).
    pub zeros: Vec<Complex<f64>>,
    /// Square plant (p = m): Reference [50]'s route, no X11 block.
    pub square: bool,
}

fn fmt_c(z: &Complex<f64>) -> String {
    if z.im.abs() <= 1e-12 * z.re.abs().max(1.0) {
        format!("{:+.6}", z.re)
    } else {
        format!("{:+.6}{:+.6}j", z.re, z.im)
    }
}

/// The subsystem the assumptions are checked for, for the errors of every check.
struct Ctx<'a> {
    name: &'a str,
    span: hac_dsl::ast::Span,
}

impl Ctx<'_> {
    fn fail(&self, id: &'static str, message: String) -> SynthError {
        SynthError::Assumption {
            subsystem: self.name.to_string(),
            span: self.span,
            id,
            message,
        }
    }
    fn num(&self, step: &'static str) -> impl Fn(NumericError) -> SynthError + '_ {
        move |source: NumericError| SynthError::Numeric {
            subsystem: self.name.to_string(),
            span: self.span,
            step,
            source: Box::new(source),
        }
    }
}

/// Checks Assumption 1'A-F (and 1D's rank condition) on the augmented plant.
pub fn check(sub: &Subsystem, aug: &Augmented) -> Result<AssumptionReport, SynthError> {
    let cx = Ctx {
        name: &sub.name,
        span: sub.name_span,
    };
    let d = sub.dims();
    let mut items = Vec::new();
    // F first: the rest of the procedure is for tall (or square) plants.
    let (square, shape) = tall_or_square(&cx, d.m, d.p)?;
    items.push(shape);
    items.push(full_ranks(&cx, aug, d.m, d.p)?);
    integral_action(&cx, sub)?;
    items.extend(controllable_observable(&cx, aug)?);
    let (zeros, zeros_item) = stable_zeros(&cx, aug)?;
    items.push(zeros_item);
    items.push(AssumptionItem {
        id: "1'E",
        statement: "sign of diagonal Lambda known; ||Psi||_2 < Psi_max known",
        detail: format!(
            "sign(Lambda) = {:?}, Psi_max = {}",
            sub.design.sign_lambda,
            fmt_num(sub.design.psi_max)
        ),
    });
    Ok(AssumptionReport {
        items,
        zeros,
        square,
    })
}

/// Assumption 1'F: the procedure of Sec. 2.2 is for tall plants (and square ones by Reference
/// [50]'s route); a wide plant is refused as unsupported, since the thesis covers it only by
/// duality. Returns whether the plant is square, and the item.
fn tall_or_square(cx: &Ctx, m: usize, p: usize) -> Result<(bool, AssumptionItem), SynthError> {
    if p < m {
        return Err(SynthError::Unsupported {
            subsystem: cx.name.to_string(),
            span: cx.span,
            message: format!(
                "the augmented plant is wide (p = {p} measured outputs < m = {m} inputs; Assumption 1'F asks p > m); the thesis covers wide plants by duality, which hac does not implement: measure more outputs"
            ),
        });
    }
    let square = p == m;
    let item = AssumptionItem {
        id: "1'F",
        statement: "(A, B, C, 0) is tall (p > m) or square (p = m, the route of Reference [50])",
        detail: if square {
            format!("p = m = {m}: square. {SQUARE_ROUTE}")
        } else {
            format!("p = {p} > m = {m}: tall")
        },
    };
    Ok((square, item))
}

/// Assumption 1'C: `B`, `C` and `C B` of full rank. `S_1` (2.17) is the left inverse of `C B`,
/// and a redundant measurement or an input the outputs do not see at relative degree one has no
/// such inverse; the singular values say which.
fn full_ranks(cx: &Ctx, aug: &Augmented, m: usize, p: usize) -> Result<AssumptionItem, SynthError> {
    let rank_b = numeric::rank_report(&aug.b, None).map_err(cx.num("rank of B"))?;
    if rank_b.rank < m {
        return Err(cx.fail(
            "1'C",
            format!(
                "B has rank {} < m = {m} (singular values {})",
                rank_b.rank,
                sv_list(&rank_b.singular_values)
            ),
        ));
    }
    let rank_c = numeric::rank_report(&aug.c, None).map_err(cx.num("rank of C"))?;
    if rank_c.rank < p {
        return Err(cx.fail(
            "1'C",
            format!(
                "C has rank {} < p = {p}: two measurements are redundant (singular values {})",
                rank_c.rank,
                sv_list(&rank_c.singular_values)
            ),
        ));
    }
    let cb = &aug.c * &aug.b;
    let rank_cb = numeric::rank_report(&cb, None).map_err(cx.num("rank of CB"))?;
    if rank_cb.rank < m {
        return Err(cx.fail(
            "1'C",
            format!(
                "CB has rank {} < m = {m} (singular values {}): the measured outputs do not see every input at relative degree one",
                rank_cb.rank,
                sv_list(&rank_cb.singular_values)
            ),
        ));
    }
    Ok(AssumptionItem {
        id: "1'C",
        statement: "B, C and CB have full rank",
        detail: format!(
            "rank B = {m}, rank C = {p}, rank CB = {m} (smallest singular value of CB {})",
            fmt_num(
                rank_cb
                    .singular_values
                    .iter()
                    .copied()
                    .fold(f64::INFINITY, f64::min)
            )
        ),
    })
}

/// 1D: rank `[A_p B_p; C_pz D_pz] = n_p + n_e` (integral action is possible). Checked before
/// 1'A: a plant that fails it has a zero at s = 0 between inputs and regulated outputs, which
/// makes the integrators' mode at s = 0 uncontrollable, so 1'A would fail too and hide the
/// specific cause.
fn integral_action(cx: &Ctx, sub: &Subsystem) -> Result<(), SynthError> {
    let pl = &sub.plant;
    let d = sub.dims();
    let (n_p, n_e, m) = (d.n_p, d.n_e, d.m);
    let mut rose = Mat::zeros(n_p + n_e, n_p + m);
    rose.view_mut((0, 0), (n_p, n_p)).copy_from(&pl.a_p);
    rose.view_mut((0, n_p), (n_p, m)).copy_from(&pl.b_p);
    rose.view_mut((n_p, 0), (n_e, n_p)).copy_from(&pl.c_pz);
    rose.view_mut((n_p, n_p), (n_e, m)).copy_from(&pl.d_pz);
    let rr = numeric::rank_report(&rose, None).map_err(cx.num("rank of [A_p B_p; C_pz D_pz]"))?;
    if rr.rank < n_p + n_e {
        let cause = if n_e > m {
            format!("there are more regulated outputs (n_e = {n_e}) than inputs (m = {m})")
        } else {
            "the plant has a transmission zero at s = 0 from the inputs to the regulated outputs (a regulated output that the inputs can only move transiently, e.g. a rate whose integral is not regulated)".to_string()
        };
        return Err(cx.fail(
            "1D",
            format!(
                "rank [A_p B_p; C_pz D_pz] = {} < n_p + n_e = {}: {cause}, so the regulated outputs cannot all be held at a constant command and the integrators' mode at s = 0 is uncontrollable (singular values {})",
                rr.rank,
                n_p + n_e,
                sv_list(&rr.singular_values)
            ),
        ));
    }
    Ok(())
}

/// Assumptions 1'A and 1'B by the PBH tests, so that a failure names the offending mode and its
/// margin rather than only a rank.
fn controllable_observable(cx: &Ctx, aug: &Augmented) -> Result<[AssumptionItem; 2], SynthError> {
    let ctrb = numeric::controllability_pbh(&aug.a, &aug.b).map_err(cx.num("controllability"))?;
    if let Some(mode) = ctrb.failing().next() {
        return Err(cx.fail(
            "1'A",
            format!(
                "(A, B) is not controllable: the mode at {} has sigma_min([A - sI, B]) = {} (relative tolerance {})",
                fmt_c(&mode.eigenvalue),
                fmt_num(mode.sigma_min),
                fmt_num(ctrb.tol)
            ),
        ));
    }
    let controllable = AssumptionItem {
        id: "1'A",
        statement: "(A, B) is controllable",
        detail: weakest(&ctrb, "[A - sI, B]"),
    };
    let obsv = numeric::observability_pbh(&aug.a, &aug.c).map_err(cx.num("observability"))?;
    if let Some(mode) = obsv.failing().next() {
        return Err(cx.fail(
            "1'B",
            format!(
                "(A, C) is not observable: the mode at {} has sigma_min([A - sI; C]) = {} (relative tolerance {})",
                fmt_c(&mode.eigenvalue),
                fmt_num(mode.sigma_min),
                fmt_num(obsv.tol)
            ),
        ));
    }
    let observable = AssumptionItem {
        id: "1'B",
        statement: "(A, C) is observable",
        detail: weakest(&obsv, "[A - sI; C]"),
    };
    Ok([controllable, observable])
}

/// Assumption 1'D: the finite transmission zeros of `(A, B, C, 0)` strictly stable (they are the
/// eigenvalues of `A32`, which (2.43) needs Hurwitz), to a tolerance relative to `||A||`.
/// Returns the zeros and the item.
fn stable_zeros(
    cx: &Ctx,
    aug: &Augmented,
) -> Result<(Vec<Complex<f64>>, AssumptionItem), SynthError> {
    let zr = numeric::transmission_zeros(&aug.a, &aug.b, &aug.c)
        .map_err(cx.num("transmission zeros"))?;
    let scale = numeric::symmetric_max_eigenvalue(&(aug.a.transpose() * &aug.a))
        .map_err(cx.num("norm of A"))?
        .sqrt()
        .max(1.0);
    if let Some(z) = zr.zeros.iter().find(|z| z.re >= -1e-12 * scale) {
        return Err(cx.fail(
            "1'D",
            format!(
                "transmission zero at {} is not stable (zeros of (A, B, C, 0): {})",
                fmt_c(z),
                zr.zeros.iter().map(fmt_c).collect::<Vec<_>>().join(", ")
            ),
        ));
    }
    let item = AssumptionItem {
        id: "1'D",
        statement: "finite transmission zeros of (A, B, C, 0) strictly stable; rank [A_p B_p; C_pz D_pz] = n_p + n_e",
        detail: if zr.zeros.is_empty() {
            "no finite transmission zeros".into()
        } else {
            format!("zeros {}", zr.zeros.iter().map(fmt_c).collect::<Vec<_>>().join(", "))
        },
    };
    Ok((zr.zeros, item))
}

fn weakest(r: &numeric::PbhReport, what: &str) -> String {
    match r.weakest() {
        Some(w) => format!(
            "weakest mode {}: sigma_min({what}) / sigma_max = {}",
            fmt_c(&w.eigenvalue),
            fmt_num(w.sigma_min / w.sigma_max.max(f64::MIN_POSITIVE))
        ),
        None => "no modes".into(),
    }
}

fn sv_list(s: &nalgebra::DVector<f64>) -> String {
    format!(
        "[{}]",
        s.iter().map(|v| fmt_num(*v)).collect::<Vec<_>>().join(", ")
    )
}
