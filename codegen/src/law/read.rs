//! A subsystem's [`Law`] read off the generic runtime controller built from its certified
//! design: both modes' matrices, every limiter's gains, the robust additions and the sensor
//! ranges, so that every target prints the runtime's own numbers.

use nalgebra::DMatrix;

use hac_dsl::spec::Subsystem;
use hac_runtime::controller::{Controller, ControllerData, Saturation};
use hac_synth::SubsystemDesign;

use super::{Const, Dim, Input, Law, LimiterLaw, SensorLaw, Shape, Sizes, Update};
use crate::bridge::controller::controller_data;
use crate::emit::EmitError;

/// One mode's matrices, as the runtime holds them.
#[derive(PartialEq)]
struct ModeMats {
    phi: DMatrix<f64>,
    g: DMatrix<f64>,
    eyz: DMatrix<f64>,
    eyw: DMatrix<f64>,
    r: DMatrix<f64>,
    zc: DMatrix<f64>,
}

fn mode_mats(c: &mut Controller, closed: bool) -> ModeMats {
    c.set_outer_loop(closed);
    let (phi, g) = c.discrete_model();
    let (eyz, eyw) = c.error_integral_maps();
    let (r, zc) = c.command_maps();
    ModeMats {
        phi: phi.clone(),
        g: g.clone(),
        eyz: eyz.clone(),
        eyw: eyw.clone(),
        r: r.clone(),
        zc: zc.clone(),
    }
}

/// The bridge's controller data of `sub`, with limiter `limiter` or none; the one place its
/// error is given the subsystem's name.
fn bridge(
    sub: &Subsystem,
    d: &SubsystemDesign,
    limiter: Option<&str>,
) -> Result<ControllerData, EmitError> {
    controller_data(sub, d, limiter).map_err(|source| EmitError::Bridge {
        subsystem: sub.name.clone(),
        source,
    })
}

fn runtime(sub: &Subsystem, data: ControllerData) -> Result<Controller, EmitError> {
    Controller::new(data).map_err(|source| EmitError::Data {
        subsystem: sub.name.clone(),
        source,
    })
}

/// `roll` -> `Roll`, `max_beta` -> `MaxBeta`.
pub fn camel(name: &str) -> String {
    let mut out = String::new();
    let mut up = true;
    for ch in name.chars() {
        if ch == '_' {
            up = true;
        } else if up {
            out.extend(ch.to_uppercase());
            up = false;
        } else {
            out.push(ch);
        }
    }
    out
}

/// The constants' builder: names, docs and shapes in one place.
struct Consts<'a> {
    sz: &'a Sizes,
    out: Vec<Const>,
}

impl Consts<'_> {
    fn dim(&self, name: &'static str) -> Dim {
        let v = self
            .sz
            .named()
            .iter()
            .find(|(n, _, _)| *n == name)
            .map(|(_, v, _)| *v)
            .expect("a dimension name of Sizes::named");
        Dim::Named(name, v)
    }
    fn matrix(
        &mut self,
        name: String,
        doc: String,
        rows: &'static str,
        cols: &'static str,
        m: &DMatrix<f64>,
    ) {
        let (r, c) = (self.dim(rows), self.dim(cols));
        let data = (0..m.nrows())
            .flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)]))
            .collect();
        self.push(name, doc, Shape::Matrix(r, c), data);
    }
    fn vector(&mut self, name: String, doc: String, len: Dim, data: Vec<f64>) {
        self.push(name, doc, Shape::Vector(len), data);
    }
    fn push(&mut self, name: String, doc: String, shape: Shape, data: Vec<f64>) {
        self.out.push(Const {
            name,
            doc,
            shape,
            data,
        });
    }
}

/// One mode's discretised reference model (2.8) / (3.15) and command maps (3.19), (3.20),
/// suffixed `OPEN` or `CLOSED`.
fn mode_consts(k: &mut Consts, md: &ModeMats, suffix: &str) {
    let which = suffix.to_lowercase();
    let name = |base: &str| format!("{base}_{suffix}");
    k.matrix(
        name("PHI"),
        format!("Phi = e^(A_ref dt), outer loop {which}."),
        "NS",
        "NS",
        &md.phi,
    );
    k.matrix(
        name("G"),
        format!("G = int_0^dt e^(A_ref s) ds B_ref, outer loop {which}."),
        "NS",
        "NQ",
        &md.g,
    );
    k.matrix(
        name("EY_W_Z"),
        format!("int_0^dt e_y ds = EY_W_Z z_k + EY_W_W w_k, outer loop {which}."),
        "P",
        "NS",
        &md.eyz,
    );
    k.matrix(
        name("EY_W_W"),
        format!("EY_W_W, outer loop {which}."),
        "P",
        "NQ",
        &md.eyw,
    );
    k.matrix(
        name("R_MAP"),
        format!("r as a row map on zeta, outer loop {which}."),
        "NE",
        "NT",
        &md.r,
    );
    k.matrix(
        name("ZC_MAP"),
        format!("z_p,cmd as a row map on zeta, outer loop {which}."),
        "NE",
        "NT",
        &md.zc,
    );
}

/// The law of `sub` from its certified design `d`.
pub fn read(sub: &Subsystem, d: &SubsystemDesign) -> Result<Law, EmitError> {
    let mut ctl = runtime(sub, bridge(sub, d, None)?)?;
    let has_outer = ctl.data().outer().is_some();
    let open = mode_mats(&mut ctl, false);
    let closed = has_outer.then(|| mode_mats(&mut ctl, true));
    let sizes = Sizes::of(ctl.data().dims());
    let dt = ctl.data().dt();
    let mut k = Consts {
        sz: &sizes,
        out: Vec::new(),
    };

    // The inner loop's gains, the same in both modes: K_x (2.7), S_1 (2.17), Gamma and
    // sgn(Lambda) (2.57), and the error map e_y.
    let inner = ctl.data().inner().clone();
    k.matrix(
        "K_X".into(),
        "Baseline gain K_x (N x M), u = K_x^T x.".into(),
        "N",
        "M",
        &inner.k_x,
    );
    k.matrix("S_1".into(), "S_1 (M x P).".into(), "M", "P", &inner.s1);
    k.matrix(
        "GAMMA".into(),
        "Adaptation rate Gamma (N x N).".into(),
        "N",
        "N",
        &inner.gamma,
    );
    let m = k.dim("M");
    k.vector(
        "SIGN_LAMBDA".into(),
        "Diagonal of sgn(Lambda).".into(),
        m,
        inner.sign_lambda.iter().copied().collect(),
    );
    k.matrix(
        "E_Y_MAP".into(),
        "e_y = y - C x_m as a row map on zeta = [z; w].".into(),
        "P",
        "NT",
        ctl.error_map(),
    );
    mode_consts(&mut k, &open, "OPEN");
    if let Some(c) = &closed {
        mode_consts(&mut k, c, "CLOSED");
    }

    // Each limiter is built into a controller of its own by the runtime; it enters the step only
    // through K_lim, k_r and the ramps, so the modes' matrices must not depend on it (one set
    // of mode matrices serves all limiters). Checked rather than assumed.
    let mut limiters: Vec<LimiterLaw> = Vec::new();
    for l in &sub.limiters {
        let ld = bridge(sub, d, Some(&l.name))?;
        let Some(lim) = ld.limiter().cloned() else {
            return Err(EmitError::Internal {
                message: format!("limiter `{}` missing from its controller data", l.name),
            });
        };
        let cc = camel(&l.name);
        if limiters.iter().any(|x| x.camel == cc) {
            return Err(EmitError::Name {
                what: "limiter",
                name: l.name.clone(),
                reason: format!("another limiter is also `{cc}` in CamelCase"),
            });
        }
        let mut lc = runtime(sub, ld)?;
        let lo = mode_mats(&mut lc, false);
        let lcl = closed.as_ref().map(|_| mode_mats(&mut lc, true));
        if lo != open || lcl != closed {
            return Err(EmitError::Internal {
                message: format!(
                    "subsystem `{}`: the discretisation differs with limiter `{}`",
                    sub.name, l.name
                ),
            });
        }
        let up = l.name.to_uppercase();
        let (k_lim, k_r) = (format!("K_LIM_{up}"), format!("K_R_{up}"));
        k.matrix(
            k_lim.clone(),
            format!("K_lim of limiter `{}` (3.92).", l.name),
            "NE",
            "NBAR",
            &lim.k_lim,
        );
        k.matrix(
            k_r.clone(),
            format!("k_r of limiter `{}` (3.91).", l.name),
            "NE",
            "NE",
            &lim.k_r,
        );
        limiters.push(LimiterLaw {
            name: l.name.clone(),
            camel: cc,
            k_lim,
            k_r,
            limits: lim.limits,
        });
    }

    // The robust additions (the runtime's `Robust`): only what the spec asks for, so that a
    // thesis-law controller carries none of it.
    let robust = ctl.data().robust().clone();
    let output_limit = !robust.limits.is_empty();
    if output_limit {
        k.vector(
            "U_MIN".into(),
            "Lower output limits (about trim; -inf: none).".into(),
            m,
            robust.limits.iter().map(|x| x.min).collect(),
        );
        k.vector(
            "U_MAX".into(),
            "Upper output limits (about trim; inf: none).".into(),
            m,
            robust.limits.iter().map(|x| x.max).collect(),
        );
        // The runtime forms `rate * dt` at every step: the same product, folded.
        k.vector(
            "U_RATE_STEP".into(),
            "Largest change of the output per sample, rate limit * DT (inf: none).".into(),
            m,
            robust.limits.iter().map(|x| x.rate * dt).collect(),
        );
    }
    if let Some(pj) = &robust.projection {
        let (basis, eig) = ctl.projection_basis().ok_or_else(|| EmitError::Internal {
            message: format!("subsystem `{}`: projection without Gamma's basis", sub.name),
        })?;
        let (basis, eig) = (basis.to_vec(), eig.to_vec());
        k.vector(
            "PROJECTION_RADIUS".into(),
            "Per input: the radius each column of Theta never leaves.".into(),
            m,
            pj.radius.iter().copied().collect(),
        );
        k.push(
            "PROJECTION_TOLERANCE".into(),
            "epsilon of the smooth projection.".into(),
            Shape::Scalar,
            vec![pj.tolerance],
        );
        k.vector(
            "GAMMA_BASIS".into(),
            "Gamma's eigenvectors, row-major (N x N), for the safeguard's norm.".into(),
            Dim::Lit(sizes.n * sizes.n),
            basis,
        );
        let n = k.dim("N");
        k.vector(
            "GAMMA_EIGENVALUES".into(),
            "Gamma's eigenvalues.".into(),
            n,
            eig,
        );
    }
    let update = match (
        robust.saturation == Saturation::Freeze,
        robust.projection.is_some(),
    ) {
        (false, false) => Update::Plain,
        (freeze, projection) => Update::Columns { freeze, projection },
    };

    // The sensor ranges (the runtime's `Ranges`): an input whose bounds are all infinite is not
    // checked, which refuses nothing the runtime would accept.
    let mut sensors = Vec::new();
    if let Some(r) = ctl.data().ranges() {
        for (input, b, len) in [
            (Input::YP, &r.y_p, "L"),
            (Input::ZP, &r.z_p, "NE"),
            (Input::YG, &r.y_g, "PG"),
        ] {
            if !b.min.iter().chain(&b.max).any(|v| v.is_finite()) {
                continue;
            }
            let name = input.name();
            let upper = name.to_uppercase();
            let (min, max) = (format!("{upper}_MIN"), format!("{upper}_MAX"));
            let len = k.dim(len);
            k.vector(
                min.clone(),
                format!("Sensor ranges of `{name}`: lower bounds (about trim; -inf: none)."),
                len,
                b.min.to_vec(),
            );
            k.vector(
                max.clone(),
                format!("Sensor ranges of `{name}`: upper bounds (about trim; inf: none)."),
                len,
                b.max.to_vec(),
            );
            sensors.push(SensorLaw { input, min, max });
        }
    }

    let law = Law {
        subsystem: sub.name.clone(),
        sizes,
        dt,
        has_outer,
        step: super::step::ops(&sizes, has_outer),
        consts: k.out,
        limiters,
        sensors,
        output_limit,
        update,
        carry: false,
    };
    law.check().map_err(|message| EmitError::Internal {
        message: format!("subsystem `{}`: {message}", sub.name),
    })?;
    Ok(law)
}
