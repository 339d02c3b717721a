//! Test fixtures: the augmented plant (2.4) with its outer part (3.1), and an inner design by the
//! procedure of Sec. 2.2.2 as `synth::inner` runs it (U = 0 when G is Hurwitz, THESIS-NOTES B;
//! the LMI (2.20) with Q_x backed off when the given X lies on the boundary of (2.43)), so that
//! the outer loop can be tested on plain matrices, without a spec.

use nalgebra::DMatrix;

use hac_dsl::ast::Span;
use hac_dsl::spec::{Objective, Remark6, XChoice};

use super::{Mat, OuterInput};
use crate::inner;

/// The augmented plant with the outer loop.
#[derive(Debug, Clone)]
pub(crate) struct Plant {
    pub a: Mat,
    pub b: Mat,
    pub b_cmd: Mat,
    pub c: Mat,
    pub b_d: Mat,
    pub b_g: Mat,
    pub a_g: Mat,
    pub c_g: Mat,
    pub c_gz: Mat,
}

/// (2.4) and (3.1) from the partition (1.2) with `D_pz = 0`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn augment(
    a_p: &Mat,
    b_p: &Mat,
    c_p: &Mat,
    c_pz: &Mat,
    a_g: &Mat,
    b_gp: &Mat,
    b_gd: &Mat,
    c_g: &Mat,
    c_gz: &Mat,
) -> Plant {
    let (np, m) = b_p.shape();
    let l = c_p.nrows();
    let ne = c_pz.nrows();
    let ng = a_g.nrows();
    let n = np + ne;
    let mut a = Mat::zeros(n, n);
    a.view_mut((0, 0), (np, np)).copy_from(a_p);
    a.view_mut((np, 0), (ne, np)).copy_from(&(-c_pz));
    let mut b = Mat::zeros(n, m);
    b.view_mut((0, 0), (np, m)).copy_from(b_p);
    let mut b_cmd = Mat::zeros(n, ne);
    b_cmd
        .view_mut((np, 0), (ne, ne))
        .copy_from(&Mat::identity(ne, ne));
    let mut c = Mat::zeros(l + ne, n);
    c.view_mut((0, 0), (l, np)).copy_from(c_p);
    c.view_mut((l, np), (ne, ne))
        .copy_from(&Mat::identity(ne, ne));
    let mut b_d = Mat::zeros(n, ng);
    b_d.view_mut((0, 0), (np, ng)).copy_from(b_gd);
    let mut b_g = Mat::zeros(ng, n);
    b_g.view_mut((0, 0), (ng, np)).copy_from(b_gp);
    Plant {
        a,
        b,
        b_cmd,
        c,
        b_d,
        b_g,
        a_g: a_g.clone(),
        c_g: c_g.clone(),
        c_gz: c_gz.clone(),
    }
}

/// What the outer loop needs of the inner design.
#[derive(Debug, Clone)]
pub(crate) struct Inner {
    pub k_x: Mat,
    pub s1: Mat,
    pub p_x: Mat,
    pub l: Mat,
    pub n: Mat,
    pub m: Mat,
    pub x: Mat,
    /// The back-off of Q_x (THESIS-NOTES B), 1 when none was needed.
    #[allow(dead_code)]
    pub q_x_scale: f64,
}

/// Sec. 2.2.2, steps 1-10, by the synthesis's own procedure ([`crate::inner::procedure`]) with
/// the minimum-norm objective and Remark 6 reported, not enforced. `x = None`: `X = auto` (X12
/// along N_1 B_cmd, unit norm, X22 from (2.44) with Qbar_x 10 % above the bound (2.45),
/// X11 = I + X12 X22^-1 X12^T).
pub(crate) fn inner_design(pl: &Plant, q: &Mat, r: &Mat, x: Option<&Mat>, psi_max: f64) -> Inner {
    let x = match x {
        Some(x) => XChoice::Full(x.clone()),
        None => XChoice::Auto,
    };
    let n = pl.a.nrows();
    let d = inner::procedure(
        &inner::Ctx::new("fixture", Span::default()),
        &inner::Plant {
            a: &pl.a,
            b: &pl.b,
            c: &pl.c,
            b_cmd: &pl.b_cmd,
        },
        &inner::Knobs {
            q,
            r,
            x: &x,
            objective: Objective::MinNorm,
            remark6: Remark6::Report,
            psi_max,
            gamma: &Mat::identity(n, n),
        },
    )
    .unwrap_or_else(|e| panic!("inner design: {e}"));
    Inner {
        k_x: d.k_x,
        s1: d.s1,
        p_x: d.p_x,
        l: d.l,
        n: d.steps.n,
        m: d.steps.m,
        x: d.x,
        q_x_scale: d.q_x_scale,
    }
}

/// The outer knobs of a spec.
#[derive(Debug, Clone)]
pub(crate) struct Knobs {
    pub q_f: Mat,
    pub r_f: Mat,
    pub x_d: Option<Mat>,
    pub p_lambda: Option<Mat>,
    pub q_g: Option<Mat>,
}

/// A complete example: plant, inner design, outer knobs.
#[derive(Debug, Clone)]
pub(crate) struct Example {
    pub plant: Plant,
    pub inner: Inner,
    pub knobs: Knobs,
    pub sub: Option<hac_dsl::spec::Subsystem>,
}

impl Example {
    pub fn input(&self) -> OuterInput<'_> {
        OuterInput {
            a: &self.plant.a,
            b: &self.plant.b,
            b_cmd: &self.plant.b_cmd,
            c: &self.plant.c,
            k_x: &self.inner.k_x,
            s1: &self.inner.s1,
            p_x: &self.inner.p_x,
            l: &self.inner.l,
            n: &self.inner.n,
            m: &self.inner.m,
            x: &self.inner.x,
            b_d: &self.plant.b_d,
            b_g: &self.plant.b_g,
            a_g: &self.plant.a_g,
            c_g: &self.plant.c_g,
            c_gz: &self.plant.c_gz,
            q_f: &self.knobs.q_f,
            r_f: &self.knobs.r_f,
            x_d: self.knobs.x_d.as_ref(),
            p_lambda: self.knobs.p_lambda.as_ref(),
            q_g: self.knobs.q_g.as_ref(),
        }
    }
}

/// A subsystem of a shipped spec, with the spec's knobs.
pub(crate) fn from_spec(file: &str, subsystem: &str) -> Example {
    let path = format!("{}/../../specs/{file}", env!("CARGO_MANIFEST_DIR"));
    let spec = hac_dsl::load(&path).unwrap_or_else(|e| panic!("{path}: {e:?}"));
    let sub = spec.subsystem(subsystem).expect("subsystem").clone();
    let pl = &sub.plant;
    let o = pl.outer.as_ref().expect("outer loop");
    let plant = augment(
        &pl.a_p, &pl.b_p, &pl.c_p, &pl.c_pz, &o.a_g, &o.b_gp, &o.b_gd, &o.c_g, &o.c_gz,
    );
    let kn = &sub.design.inner;
    let x = match &kn.x {
        hac_dsl::spec::XChoice::Full(x) => Some(x.clone()),
        hac_dsl::spec::XChoice::Auto => None,
        other => panic!("X form {other:?} not supported by the fixture"),
    };
    let inner = inner_design(&plant, &kn.q, &kn.r, x.as_ref(), sub.design.psi_max);
    let od = sub.design.outer.as_ref().expect("outer design");
    let knobs = Knobs {
        q_f: od.q.clone(),
        r_f: od.r.clone(),
        x_d: od.x_d.given().cloned(),
        p_lambda: od.p_lambda.given().cloned(),
        q_g: od.q_g.given().cloned(),
    };
    Example {
        plant,
        inner,
        knobs,
        sub: Some(sub),
    }
}

/// Row-major shorthand.
pub(crate) fn m(r: usize, c: usize, v: &[f64]) -> Mat {
    DMatrix::from_row_slice(r, c, v)
}

/// A plant given by its partition, designed with auto X and default knobs.
#[allow(clippy::too_many_arguments)]
pub(crate) fn custom(
    a_p: Mat,
    b_p: Mat,
    c_p: Mat,
    c_pz: Mat,
    a_g: Mat,
    b_gp: Mat,
    b_gd: Mat,
    c_g: Mat,
    c_gz: Mat,
    psi_max: f64,
) -> Example {
    let plant = augment(&a_p, &b_p, &c_p, &c_pz, &a_g, &b_gp, &b_gd, &c_g, &c_gz);
    let n = plant.a.nrows();
    let m = plant.b.ncols();
    let ne = c_pz.nrows();
    let np = a_p.nrows();
    let mut q = Mat::zeros(n, n);
    for i in np..n {
        q[(i, i)] = 1.0;
    }
    for i in 0..np {
        q[(i, i)] = 0.1;
    }
    let r = Mat::identity(m, m) * 0.01;
    let inner = inner_design(&plant, &q, &r, None, psi_max);
    let ng = plant.a_g.nrows();
    let neg = plant.c_gz.nrows();
    let nb = n + ng + neg;
    let mut q_f = Mat::identity(nb, nb) * 0.1;
    for i in n + ng..nb {
        q_f[(i, i)] = 1.0;
    }
    let knobs = Knobs {
        q_f,
        r_f: Mat::identity(ne, ne),
        x_d: None,
        p_lambda: None,
        q_g: None,
    };
    Example {
        plant,
        inner,
        knobs,
        sub: None,
    }
}
