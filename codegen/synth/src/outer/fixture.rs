//! Test fixtures: the augmented plant (2.4) with its outer part (3.1), and an inner design by the
//! procedure of Sec. 2.2.2 (U = 0 when G is Hurwitz, THESIS-NOTES B; the LMI (2.20) with Q_x
//! backed off when the given X lies on the boundary of (2.43)), so that the outer loop can be
//! tested before and independently of `synth::inner`.

use nalgebra::DMatrix;

use super::{Mat, OuterInput};
use crate::lmi::{self, CrmLmi, LmiOptions};
use crate::numeric;

fn sym(m: &Mat) -> Mat {
    (m + m.transpose()) * 0.5
}

fn norm2(m: &Mat) -> f64 {
    if m.is_empty() {
        return 0.0;
    }
    numeric::singular_values(m).unwrap()[0]
}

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

/// Sec. 2.2.2, steps 1-10. `x = None`: X12 along N_1 B_cmd (unit norm), X22 from (2.44) with
/// Qbar_x 10 % above the bound (2.45), X11 = I + X12 X22^-1 X12^T.
pub(crate) fn inner_design(pl: &Plant, q: &Mat, r: &Mat, x: Option<&Mat>, psi_max: f64) -> Inner {
    let (a, b, c, b_cmd) = (&pl.a, &pl.b, &pl.c, &pl.b_cmd);
    let n = a.nrows();
    let m = b.ncols();
    let p = c.nrows();
    let lq = numeric::lqr(a, b, q, r).expect("inner LQR");
    let cb = c * b;
    let s1 = numeric::left_inverse(&cb).expect("S_1");
    let b_perp_t = numeric::left_annihilator(b).unwrap();
    let mm = numeric::right_annihilator(c).unwrap();
    let (nm, np_, pm) = (n - m, n - p, p - m);
    let t = &b_perp_t * &mm;
    let t_pinv = numeric::pseudo_inverse(&t).unwrap();
    let j = &t * &t_pinv;
    let bam = &b_perp_t * a * &mm;
    let g = &t_pinv * &bam;
    let i_j = Mat::identity(nm, nm) - &j;
    let h = &i_j * &bam;
    let u = if np_ == 0 || numeric::is_hurwitz(&g).unwrap().hurwitz {
        Mat::zeros(np_, nm)
    } else {
        numeric::lqr(
            &g.transpose(),
            &h.transpose(),
            &Mat::identity(np_, np_),
            &Mat::identity(nm, nm),
        )
        .unwrap()
        .k_x
    };
    let k = &t_pinv + &u * &i_j;
    let k_perp = if k.nrows() == 0 {
        Mat::identity(nm, nm)
    } else {
        numeric::right_annihilator(&k).unwrap()
    };
    let f = b_perp_t.transpose() * &k_perp;
    assert_eq!(f.ncols(), pm);
    let mut xi = Mat::zeros(n, n);
    xi.view_mut((0, 0), (n, m)).copy_from(b);
    xi.view_mut((0, m), (n, pm)).copy_from(&f);
    xi.view_mut((0, p), (n, np_)).copy_from(&mm);
    let xi_inv = numeric::inverse(&xi).unwrap();
    let nmat = xi_inv.rows(m, nm).into_owned();
    let n1 = xi_inv.rows(m, pm).into_owned();
    let n2 = xi_inv.rows(p, np_).into_owned();
    let a22 = &n1 * a * &mm;
    let a32 = &n2 * a * &mm;
    let cs = &s1 * c;
    let q_scalar = 2.0 * psi_max * norm2(&cs);
    let mtqm = Mat::identity(np_, np_) * q_scalar;
    let xm = match x {
        Some(x) => sym(x),
        None => {
            let nb = &n1 * b_cmd;
            let mut x12 = Mat::zeros(pm, np_);
            for jj in 0..np_.min(nb.ncols()) {
                x12.column_mut(jj).copy_from(&nb.column(jj));
            }
            let nrm = norm2(&x12);
            if nrm > 0.0 {
                x12 /= nrm;
            }
            let w = sym(&(&mtqm + a22.transpose() * &x12 + x12.transpose() * &a22));
            let (wmin, wmax) = numeric::symmetric_min_max(&w).unwrap();
            let delta = 0.1 * wmax.abs().max(wmin.abs());
            let shift = if wmin + delta > 0.0 {
                delta
            } else {
                delta - wmin
            };
            let qbar = &w + Mat::identity(np_, np_) * shift;
            let x22 = sym(&numeric::lyapunov(&a32, &qbar).unwrap().p);
            let x11 =
                Mat::identity(pm, pm) + &x12 * numeric::inverse(&x22).unwrap() * x12.transpose();
            let mut xx = Mat::zeros(nm, nm);
            xx.view_mut((0, 0), (pm, pm)).copy_from(&x11);
            xx.view_mut((0, pm), (pm, np_)).copy_from(&x12);
            xx.view_mut((pm, 0), (np_, pm)).copy_from(&x12.transpose());
            xx.view_mut((pm, pm), (np_, np_)).copy_from(&x22);
            xx
        }
    };
    // (2.43) and the back-off of THESIS-NOTES B.
    let x12 = xm.view((0, pm), (pm, np_)).into_owned();
    let x22 = xm.view((pm, pm), (np_, np_)).into_owned();
    let zz = a32.transpose() * &x22 + &x22 * &a32 + a22.transpose() * &x12 + x12.transpose() * &a22;
    let q_x_scale = if np_ == 0 {
        1.0
    } else {
        let lz = numeric::symmetric_max_eigenvalue(&sym(&zz)).unwrap();
        let full = numeric::symmetric_max_eigenvalue(&sym(&(&zz + &mtqm))).unwrap();
        if full < -1e-9 * q_scalar {
            1.0
        } else {
            assert!(lz < 0.0, "X not admissible for (2.43)");
            ((-lz / q_scalar) * (1.0 - 1e-3)).min(1.0)
        }
    };
    let scb = &s1 * &cb;
    let p_x = sym(
        &(cs.transpose() * numeric::inverse(&scb.transpose()).unwrap() * &cs
            + nmat.transpose() * &xm * &nmat),
    );
    let q_x = Mat::identity(n, n) * (q_scalar * q_x_scale);
    let problem = CrmLmi {
        a,
        c,
        p: &p_x,
        q: &q_x,
    };
    // As synth::inner: lower the margin once when the backed-off X leaves less than the default.
    let opts = LmiOptions::default();
    let gain = match lmi::solve_crm_gain(&problem, &opts) {
        Err(lmi::LmiError::Infeasible {
            balanced_max_eig,
            required_below,
            ..
        }) if balanced_max_eig < 0.0 && required_below < 0.0 => {
            let margin = opts.margin * 0.25 * (balanced_max_eig / required_below);
            lmi::solve_crm_gain(&problem, &LmiOptions { margin, ..opts })
        }
        other => other,
    }
    .expect("inner LMI (2.20)");
    Inner {
        k_x: lq.k_x,
        s1,
        p_x,
        l: gain.l,
        n: nmat,
        m: mm,
        x: xm,
        q_x_scale,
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
