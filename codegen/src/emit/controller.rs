//! One subsystem's module: constants read from the runtime controller, and a `step` that repeats
//! `hac_runtime::controller::Controller::step` operation for operation (see that function; each
//! block below names the runtime line it mirrors).

use nalgebra::DMatrix;
use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::{format_ident, quote};

use hac_dsl::spec::Subsystem;
use hac_runtime::controller::{Controller, Dims, InnerLoop, Limit, Robust, Saturation};

use super::EmitError;
use crate::bridge::controller::controller_data;
use hac_synth::SubsystemDesign;

/// A float literal that parses back to the same `f64` (`{:?}` is the shortest round-trip form).
pub(super) fn lit(v: f64) -> TokenStream {
    // An absent limit or sensor bound is infinite: a constant, not a literal.
    if v.is_infinite() {
        return if v > 0.0 {
            quote!(f64::INFINITY)
        } else {
            quote!(f64::NEG_INFINITY)
        };
    }
    let text = format!("{:?}", v.abs());
    // `{:?}` of a finite float always has a `.` or an exponent, so it is a float literal; the
    // data were checked finite by `ControllerData::new` and the discretisation.
    let l: Literal = text
        .parse()
        .unwrap_or_else(|_| Literal::f64_unsuffixed(v.abs()));
    if v.is_sign_negative() {
        quote!(-#l)
    } else {
        quote!(#l)
    }
}

/// The text of [`lit`] for `f64` (for the round-trip test).
#[cfg(test)]
pub(super) fn lit_text(v: f64) -> String {
    lit(v).to_string()
}

pub(super) fn idx(i: usize) -> Literal {
    Literal::usize_unsuffixed(i)
}

/// A row-major nested array literal.
fn mat(m: &DMatrix<f64>) -> TokenStream {
    let rows = (0..m.nrows()).map(|i| {
        let row = (0..m.ncols()).map(|j| lit(m[(i, j)]));
        quote!([#(#row),*])
    });
    quote!([#(#rows),*])
}

/// A Rust identifier for a spec name, raw when it is a keyword.
pub(super) fn ident(what: &'static str, name: &str) -> Result<Ident, EmitError> {
    if syn::parse_str::<Ident>(name).is_ok() {
        return Ok(Ident::new(name, Span::call_site()));
    }
    let raw = format!("r#{name}");
    if syn::parse_str::<Ident>(&raw).is_ok() {
        return Ok(Ident::new_raw(name, Span::call_site()));
    }
    Err(EmitError::Name {
        what,
        name: name.to_string(),
        reason: "it is not a Rust identifier and cannot be a raw one".into(),
    })
}

/// `roll` -> `Roll`, `max_beta` -> `MaxBeta`.
pub(super) fn camel(name: &str) -> String {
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

/// Matrices of one mode, as the runtime holds them.
struct ModeMats {
    phi: DMatrix<f64>,
    g: DMatrix<f64>,
    wz: DMatrix<f64>,
    ww: DMatrix<f64>,
    r: DMatrix<f64>,
    zc: DMatrix<f64>,
}

fn mode_mats(c: &mut Controller, closed: bool) -> ModeMats {
    c.set_outer_loop(closed);
    let (phi, g) = c.discrete_model();
    let (wz, ww) = c.integral_model();
    let (r, zc) = c.command_maps();
    ModeMats {
        phi: phi.clone(),
        g: g.clone(),
        wz: wz.clone(),
        ww: ww.clone(),
        r: r.clone(),
        zc: zc.clone(),
    }
}

struct LimiterData {
    variant: Ident,
    name: String,
    k_lim: DMatrix<f64>,
    k_r: DMatrix<f64>,
    limits: Vec<Limit>,
}

/// The sizes and offsets of the emitted module (the runtime's `Dims` and `Layout`), worked out
/// once: every step below indexes `z`, `zeta` and `w` with them and must agree on them.
#[derive(Clone, Copy)]
struct Sizes {
    n: usize,
    m: usize,
    pp: usize,
    l: usize,
    n_e: usize,
    n_g: usize,
    p_g: usize,
    n_f: usize,
    n_h: usize,
    nbar: usize,
    ns: usize,
    nq: usize,
    nt: usize,
    nc: usize,
    xm: usize,
    xgm: usize,
    xfm: usize,
    xe: usize,
}

impl Sizes {
    /// `z = [x_m; x_gm; x_fm; x_e]`, `w = [y_p; z_p; y_g; c_g; c_r; hedge]` as the runtime's
    /// `Layout` lays them out; apart so that the layout is stated once.
    fn of(dims: Dims) -> Sizes {
        let Dims {
            n,
            m,
            p: pp,
            l,
            n_e,
            n_g,
            p_g,
            n_f,
            n_h,
        } = dims;
        let nbar = n + n_g + n_f;
        let ns = nbar + n_e;
        let nq = l + n_e + p_g + n_f + n_e + n_h;
        let nt = ns + nq;
        let nc = n_f.max(n_e);
        let (xm, xgm, xfm, xe) = (0, n, n + n_g, n + n_g + n_f);
        Sizes {
            n,
            m,
            pp,
            l,
            n_e,
            n_g,
            p_g,
            n_f,
            n_h,
            nbar,
            ns,
            nq,
            nt,
            nc,
            xm,
            xgm,
            xfm,
            xe,
        }
    }
}

/// One subsystem as the runtime holds it: the controller built from the bridge's data, both
/// modes' matrices and every limiter's gains. Everything the emitted module prints comes from
/// here, so that it is the runtime's own numbers.
struct ModuleData {
    ctl: Controller,
    has_outer: bool,
    open: ModeMats,
    closed: Option<ModeMats>,
    ey: DMatrix<f64>,
    inner: InnerLoop,
    dt: f64,
    robust: Robust,
    limiters: Vec<LimiterData>,
}

impl ModuleData {
    /// Build the runtime controller of `sub` and read its matrices back. Apart from the
    /// rendering because it is the only part that can fail on the design (the bridge, the
    /// runtime's checks, the limiters' names).
    fn read(sub: &Subsystem, d: &SubsystemDesign) -> Result<ModuleData, EmitError> {
        let data = bridge(sub, d, None)?;
        let mut ctl = Controller::new(data).map_err(|source| EmitError::Data {
            subsystem: sub.name.clone(),
            source,
        })?;
        let has_outer = ctl.data().outer().is_some();
        let open = mode_mats(&mut ctl, false);
        let closed = if has_outer {
            Some(mode_mats(&mut ctl, true))
        } else {
            None
        };
        let ey = ctl.error_map().clone();
        let inner = ctl.data().inner().clone();
        let dt = ctl.data().dt();
        let mut limiters: Vec<LimiterData> = Vec::new();
        for l in &sub.limiters {
            let ld = read_limiter(sub, d, &l.name, &open, closed.as_ref(), &limiters)?;
            limiters.push(ld);
        }
        let robust = ctl.data().robust().clone();
        Ok(ModuleData {
            ctl,
            has_outer,
            open,
            closed,
            ey,
            inner,
            dt,
            robust,
            limiters,
        })
    }

    fn sizes(&self) -> Sizes {
        Sizes::of(self.ctl.data().dims())
    }

    /// Every matrix has the size its emitted `const` declares in terms of the layout of `z`,
    /// `w` and `zeta`: a mismatch would be a type error in the generated code, found here
    /// instead, with the matrix named.
    fn check_shapes(&self, sz: &Sizes) -> Result<(), EmitError> {
        let shape = |name: &str, mtx: &DMatrix<f64>, r: usize, c: usize| {
            if mtx.nrows() == r && mtx.ncols() == c {
                Ok(())
            } else {
                Err(EmitError::Internal {
                    message: format!(
                        "`{name}` is {}x{}, expected {r}x{c}",
                        mtx.nrows(),
                        mtx.ncols()
                    ),
                })
            }
        };
        let Sizes {
            pp,
            n_e,
            ns,
            nq,
            nt,
            ..
        } = *sz;
        shape("e_y map", &self.ey, pp, nt)?;
        for md in std::iter::once(&self.open).chain(self.closed.as_ref()) {
            shape("Phi", &md.phi, ns, ns)?;
            shape("G", &md.g, ns, nq)?;
            shape("W_z", &md.wz, ns, ns)?;
            shape("W_w", &md.ww, ns, nq)?;
            shape("r map", &md.r, n_e, nt)?;
            shape("z_p,cmd map", &md.zc, n_e, nt)?;
        }
        Ok(())
    }
}

/// The bridge's controller data of `sub`, with limiter `limiter` or none; the one place its
/// error is given the subsystem's name.
fn bridge(
    sub: &Subsystem,
    d: &SubsystemDesign,
    limiter: Option<&str>,
) -> Result<hac_runtime::controller::ControllerData, EmitError> {
    controller_data(sub, d, limiter).map_err(|source| EmitError::Bridge {
        subsystem: sub.name.clone(),
        source,
    })
}

/// Limiter `name` of `sub` (3.90)-(3.96): its enum variant, K_lim, k_r and ramps. A step of its
/// own because the runtime builds a limiter into a separate controller: the modes' matrices of
/// that controller must be the limiter-free ones (`open`, `closed`), since the emitted module
/// holds one set of mode matrices for all limiters. Checked rather than assumed.
fn read_limiter(
    sub: &Subsystem,
    d: &SubsystemDesign,
    name: &str,
    open: &ModeMats,
    closed: Option<&ModeMats>,
    earlier: &[LimiterData],
) -> Result<LimiterData, EmitError> {
    let ld = bridge(sub, d, Some(name))?;
    let Some(lim) = ld.limiter().cloned() else {
        return Err(EmitError::Internal {
            message: format!("limiter `{name}` missing from its controller data"),
        });
    };
    let variant = ident("limiter", &camel(name))?;
    if earlier.iter().any(|x| x.variant == variant) {
        return Err(EmitError::Name {
            what: "limiter",
            name: name.to_string(),
            reason: format!("another limiter is also `{variant}` in CamelCase"),
        });
    }
    // The limiter enters the step only through K_lim, k_r and the ramps; the modes'
    // matrices must not depend on which limiter the data carry (the runtime builds them
    // without it).
    let mut lc = Controller::new(ld).map_err(|source| EmitError::Data {
        subsystem: sub.name.clone(),
        source,
    })?;
    let lo = mode_mats(&mut lc, false);
    let lcl = closed.map(|_| mode_mats(&mut lc, true));
    if !same_mats(&lo, open) || lcl.zip(closed).is_some_and(|(a, b)| !same_mats(&a, b)) {
        return Err(EmitError::Internal {
            message: format!(
                "subsystem `{}`: the discretisation differs with limiter `{name}`",
                sub.name
            ),
        });
    }
    Ok(LimiterData {
        variant,
        name: name.to_string(),
        k_lim: lim.k_lim,
        k_r: lim.k_r,
        limits: lim.limits,
    })
}

fn same_mats(a: &ModeMats, b: &ModeMats) -> bool {
    a.phi == b.phi && a.g == b.g && a.wz == b.wz && a.ww == b.ww && a.r == b.r && a.zc == b.zc
}

pub(super) fn module(
    sub: &Subsystem,
    d: &SubsystemDesign,
    doc: &str,
    shown: &str,
    hash: u64,
) -> Result<TokenStream, EmitError> {
    let md = ModuleData::read(sub, d)?;
    let modname = ident("subsystem", &sub.name)?;
    let sz = md.sizes();
    md.check_shapes(&sz)?;

    let identity = identity_consts(shown, hash, md.has_outer, md.dt);
    let dims = dims_consts(&sz);
    let gains = gain_consts(&md.inner, &md.ey);
    let open_consts = mode_consts(&md.open, "OPEN");
    let closed_consts = md
        .closed
        .as_ref()
        .map(|c| mode_consts(c, "CLOSED"))
        .unwrap_or_default();
    let lim_consts = limiter_consts(&md.limiters);
    let robust_consts = robust_consts(&md, &sub.name, &sz)?;
    let (sensor_consts, sensor_checks) = sensors(&md);
    let limiter_enum = limiter_enum(&md.limiters);
    let state = state_struct();
    let switches = mode_switches();
    let accessors = accessors(&sz);
    let step = step_method(&md, &sz, sensor_checks);

    Ok(quote! {
        #[doc = #doc]
        #[allow(
            clippy::approx_constant,
            clippy::excessive_precision,
            clippy::unreadable_literal,
            clippy::too_many_lines,
            clippy::needless_late_init,
            clippy::type_complexity,
            clippy::let_unit_value,
            clippy::match_single_binding,
            clippy::needless_range_loop,
            non_snake_case,
            unused_mut,
            dead_code
        )]
        pub mod #modname {
            use ::hac_runtime::fixed as hf;

            #identity
            #dims
            #gains
            #open_consts
            #closed_consts
            #lim_consts
            #robust_consts
            #sensor_consts

            #limiter_enum

            #state

            impl Controller {
                #switches
                #accessors

                #step
            }
        }
    })
}

/// The module's scalar type, its signal types, what it was generated from (spec path and
/// hash, so that a binary can say which spec it was built from) and the sample period. Apart
/// because none of it depends on the control law.
fn identity_consts(shown: &str, hash: u64, has_outer: bool, dt: f64) -> TokenStream {
    let real = quote!(f64);
    let real_name = real.to_string();
    let real_doc = format!(" The scalar of this controller (`{real_name}`).");
    let hash_l = Literal::u64_suffixed(hash);
    let has_outer_l = has_outer;
    let dt_l = lit(dt);
    quote! {
        #[doc = #real_doc]
        pub type Real = #real;
        /// Signals at the sample instant.
        pub type Output = hf::Output<M, NE, NF, P>;
        /// Why a step was rejected.
        pub type StepError = hf::StepError;

        /// The spec path as written where the code was generated.
        pub const SPEC_PATH: &str = #shown;
        /// FNV-1a 64 of the spec's bytes (`::hac_runtime::fixed::fnv1a64`).
        pub const SPEC_HASH: u64 = #hash_l;
        /// Whether the subsystem has an outer loop.
        pub const HAS_OUTER_LOOP: bool = #has_outer_l;
        /// Sample period (s).
        pub const DT: Real = #dt_l;
    }
}

/// The dimensions of (2.4) and (3.1)-(3.20) and of the discrete state `z` and held input `w`:
/// every array type of the module is written in them, so they come first and once.
fn dims_consts(sz: &Sizes) -> TokenStream {
    let v = [
        sz.n, sz.m, sz.pp, sz.l, sz.n_e, sz.n_g, sz.p_g, sz.n_f, sz.nbar, sz.ns, sz.nq, sz.nt,
        sz.nc,
    ]
    .map(idx);
    let [vn, vm, vp, vl, vne, vng, vpg, vnf, vnbar, vns, vnq, vnt, vnc] = v;
    quote! {
        /// Augmented inner state x = [x_p; x_e].
        pub const N: usize = #vn;
        /// Inputs u.
        pub const M: usize = #vm;
        /// Inner measured outputs incl. the integrators, y = [y_p; x_e].
        pub const P: usize = #vp;
        /// Measured plant outputs y_p.
        pub const L: usize = #vl;
        /// Inner regulated outputs z_p (integrators x_e).
        pub const NE: usize = #vne;
        /// Outer states x_g (0 without outer loop).
        pub const NG: usize = #vng;
        /// Outer measured outputs y_g.
        pub const PG: usize = #vpg;
        /// Outer regulated outputs = forward-loop integrators x_fm.
        pub const NF: usize = #vnf;
        /// Length of xbar_m = [x_m; x_gm; x_fm].
        pub const NBAR: usize = #vnbar;
        /// Controller state z = [x_m; x_gm; x_fm; x_e].
        pub const NS: usize = #vns;
        /// Held input w = [y_p; z_p; y_g; c_g; c_r].
        pub const NQ: usize = #vnq;
        /// zeta = [z; w].
        pub const NT: usize = #vnt;
        /// Length of the `command` argument of `step`: max(NF, NE).
        pub const NC: usize = #vnc;
    }
}

/// The inner loop's gains: K_x of (2.7), S_1 of (2.17), Gamma and sgn(Lambda) of (2.57), and
/// the error map e_y. They are the same in both modes, unlike the matrices of
/// [`mode_consts`].
fn gain_consts(inner: &InnerLoop, ey: &DMatrix<f64>) -> TokenStream {
    let kx = mat(&inner.k_x);
    let s1 = mat(&inner.s1);
    let gam = mat(&inner.gamma);
    let sgn = {
        let v = inner.sign_lambda.iter().map(|&s| lit(s));
        quote!([#(#v),*])
    };
    let ey_t = mat(ey);
    quote! {
        /// Baseline gain K_x (N x M), u = K_x^T x.
        pub const K_X: [[Real; M]; N] = #kx;
        /// S_1 (M x P).
        pub const S_1: [[Real; P]; M] = #s1;
        /// Adaptation rate Gamma (N x N).
        pub const GAMMA: [[Real; N]; N] = #gam;
        /// Diagonal of sgn(Lambda).
        pub const SIGN_LAMBDA: [Real; M] = #sgn;
        /// e_y = y - C x_m as a row map on zeta = [z; w].
        pub const E_Y_MAP: [[Real; NT]; P] = #ey_t;
    }
}

/// One mode's discretised reference model (2.8) / (3.15) and command maps (3.19), (3.20),
/// suffixed `OPEN` or `CLOSED`: the outer loop switches between two sets of matrices, so the
/// set is rendered once per mode.
fn mode_consts(md: &ModeMats, suffix: &str) -> TokenStream {
    let id = |base: &str| format_ident!("{}_{}", base, suffix);
    let (iphi, ig, iwz, iww, ir, izc) = (
        id("PHI"),
        id("G"),
        id("W_Z"),
        id("W_W"),
        id("R_MAP"),
        id("ZC_MAP"),
    );
    let (phi, g, wz, ww, r, zc) = (
        mat(&md.phi),
        mat(&md.g),
        mat(&md.wz),
        mat(&md.ww),
        mat(&md.r),
        mat(&md.zc),
    );
    let which = suffix.to_lowercase();
    let d_phi = format!(" Phi = e^(A_ref dt), outer loop {which}.");
    let d_g = format!(" G = int_0^dt e^(A_ref s) ds B_ref, outer loop {which}.");
    let d_wz = format!(" W_z: int_0^dt z ds = W_z z_k + W_w w_k, outer loop {which}.");
    let d_ww = format!(" W_w, outer loop {which}.");
    let d_r = format!(" r as a row map on zeta, outer loop {which}.");
    let d_zc = format!(" z_p,cmd as a row map on zeta, outer loop {which}.");
    quote! {
        #[doc = #d_phi] pub const #iphi: [[Real; NS]; NS] = #phi;
        #[doc = #d_g] pub const #ig: [[Real; NQ]; NS] = #g;
        #[doc = #d_wz] pub const #iwz: [[Real; NS]; NS] = #wz;
        #[doc = #d_ww] pub const #iww: [[Real; NQ]; NS] = #ww;
        #[doc = #d_r] pub const #ir: [[Real; NT]; NE] = #r;
        #[doc = #d_zc] pub const #izc: [[Real; NT]; NE] = #zc;
    }
}

/// K_lim (3.92) and k_r (3.91) of every spec limiter, named after it: a limiter is selected
/// at run time, so each keeps its own gains.
fn limiter_consts(limiters: &[LimiterData]) -> TokenStream {
    let mut lim_consts = TokenStream::new();
    for ld in limiters {
        let up = ld.name.to_uppercase();
        let ik = format_ident!("K_LIM_{}", up);
        let ikr = format_ident!("K_R_{}", up);
        let (k, kr) = (mat(&ld.k_lim), mat(&ld.k_r));
        let dk = format!(" K_lim of limiter `{}` (3.92).", ld.name);
        let dkr = format!(" k_r of limiter `{}` (3.91).", ld.name);
        lim_consts.extend(quote! {
            #[doc = #dk] pub const #ik: [[Real; NBAR]; NE] = #k;
            #[doc = #dkr] pub const #ikr: [[Real; NE]; NE] = #kr;
        });
    }
    lim_consts
}

/// The robust additions' constants (the runtime's `Robust`): the output limiter's bounds and
/// the projection's radius and Gamma's eigenbasis. Only what the spec asks for is emitted, so
/// that a thesis-law controller carries none of it.
fn robust_consts(md: &ModuleData, sub_name: &str, sz: &Sizes) -> Result<TokenStream, EmitError> {
    let robust = &md.robust;
    let mut robust_consts = TokenStream::new();
    if !robust.limits.is_empty() {
        let mins = robust.limits.iter().map(|x| lit(x.min));
        let maxs = robust.limits.iter().map(|x| lit(x.max));
        // The runtime forms `rate * dt` at every step: the same product, folded.
        let steps = robust.limits.iter().map(|x| lit(x.rate * md.dt));
        robust_consts.extend(quote! {
            /// Lower output limits (about trim; -inf: none).
            pub const U_MIN: [Real; M] = [#(#mins),*];
            /// Upper output limits (about trim; inf: none).
            pub const U_MAX: [Real; M] = [#(#maxs),*];
            /// Largest change of the output per sample, rate limit * DT (inf: none).
            pub const U_RATE_STEP: [Real; M] = [#(#steps),*];
        });
    }
    if let Some(pj) = &robust.projection {
        let (basis, eig) = md
            .ctl
            .projection_basis()
            .ok_or_else(|| EmitError::Internal {
                message: format!("subsystem `{sub_name}`: projection without Gamma's basis"),
            })?;
        let radius = pj.radius.iter().map(|x| lit(*x));
        let tol = lit(pj.tolerance);
        let basis = basis.iter().map(|x| lit(*x));
        let eig = eig.iter().map(|x| lit(*x));
        let nn = idx(sz.n * sz.n);
        robust_consts.extend(quote! {
            /// Per input: the radius each column of Theta never leaves.
            pub const PROJECTION_RADIUS: [Real; M] = [#(#radius),*];
            /// epsilon of the smooth projection.
            pub const PROJECTION_TOLERANCE: Real = #tol;
            /// Gamma's eigenvectors, row-major (N x N), for the safeguard's norm.
            pub const GAMMA_BASIS: [Real; #nn] = [#(#basis),*];
            /// Gamma's eigenvalues.
            pub const GAMMA_EIGENVALUES: [Real; N] = [#(#eig),*];
        });
    }
    Ok(robust_consts)
}

/// The sensor ranges (the runtime's `Ranges`, from the spec's `sensor` blocks): constants and a
/// check for each measured input with a finite bound. The check comes after the finiteness and
/// magnitude checks, as in the runtime; an input whose bounds are all infinite is not checked,
/// which refuses nothing the runtime would accept.
fn sensors(md: &ModuleData) -> (TokenStream, TokenStream) {
    let (mut consts, mut checks) = (TokenStream::new(), TokenStream::new());
    let Some(r) = md.ctl.data().ranges() else {
        return (consts, checks);
    };
    for (name, b, len) in [
        ("y_p", &r.y_p, quote!(L)),
        ("z_p", &r.z_p, quote!(NE)),
        ("y_g", &r.y_g, quote!(PG)),
    ] {
        if !b.min.iter().chain(&b.max).any(|v| v.is_finite()) {
            continue;
        }
        let upper = name.to_uppercase();
        let min_id = format_ident!("{upper}_MIN");
        let max_id = format_ident!("{upper}_MAX");
        let mins = b.min.iter().map(|x| lit(*x));
        let maxs = b.max.iter().map(|x| lit(*x));
        let min_doc = format!("Sensor ranges of `{name}`: lower bounds (about trim; -inf: none).");
        let max_doc = format!("Sensor ranges of `{name}`: upper bounds (about trim; inf: none).");
        let input = format_ident!("{name}");
        consts.extend(quote! {
            #[doc = #min_doc]
            pub const #min_id: [Real; #len] = [#(#mins),*];
            #[doc = #max_doc]
            pub const #max_id: [Real; #len] = [#(#maxs),*];
        });
        checks.extend(quote! {
            if let Some(index) = hf::first_outside(#input, &#min_id, &#max_id) {
                return Err(hf::StepError::Sensor { name: #name, index });
            }
        });
    }
    (consts, checks)
}

/// The `Limiter` enum, one variant per spec `limiter` (Sec. 3.6), the type `set_limiter`
/// takes: the spec construct that is switched at run time. A subsystem without limiters still
/// gets the (empty) type, so that every module has the same API.
fn limiter_enum(limiters: &[LimiterData]) -> TokenStream {
    let mut variants = TokenStream::new();
    for ld in limiters {
        let v = &ld.variant;
        let doc = format!(" Limiter `{}` of the spec.", ld.name);
        variants.extend(quote! { #[doc = #doc] #v, });
    }
    let limiter_doc = if limiters.is_empty() {
        " This subsystem has no limiter (the enum has no variant).".to_string()
    } else {
        " The subsystem's limiters; `Controller::set_limiter` selects one.".to_string()
    };
    let limiter_derive = if limiters.is_empty() {
        quote!(#[derive(Clone, Copy, Debug, PartialEq, Eq)])
    } else {
        quote!(#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)])
    };
    quote! {
        #[doc = #limiter_doc]
        #limiter_derive
        pub enum Limiter { #variants }
    }
}

/// The controller's state (z, Theta, the last output, the switches) in fixed-size arrays, so
/// that the module needs no heap. Its text is the same for every subsystem: only the sizes
/// differ, and they are the module's constants.
fn state_struct() -> TokenStream {
    quote! {
        /// The sampled-data hierarchical adaptive controller: fixed-size state, no heap.
        #[derive(Clone, Debug, PartialEq)]
        pub struct Controller {
            z: [Real; NS],
            theta: [[Real; M]; N],
            u_prev: [Real; M],
            robust: bool,
            adaptation: bool,
            limiter: Option<Limiter>,
            outer_on: bool,
        }

        impl Default for Controller {
            fn default() -> Self {
                Self::new()
            }
        }
    }
}

/// `new`, the mode switches (adaptation, robust additions, limiter, outer loop) and `reset`:
/// the runtime's switches with the same meaning, apart from the law they switch.
fn mode_switches() -> TokenStream {
    quote! {
        /// All states and Theta zero; adaptation on, outer loop closed (where present),
        /// no limiter selected.
        pub const fn new() -> Self {
            Controller {
                z: [0.0; NS],
                theta: [[0.0; M]; N],
                u_prev: [0.0; M],
                robust: true,
                adaptation: true,
                limiter: None,
                outer_on: HAS_OUTER_LOOP,
            }
        }
        /// Adaptation on (Theta integrated) or off (Theta frozen).
        pub fn set_adaptation(&mut self, on: bool) {
            self.adaptation = on;
        }
        /// Is adaptation on?
        pub fn adaptation(&self) -> bool {
            self.adaptation
        }
        /// The robust additions (hedging, freezing, projection) on or off; off, the law
        /// is the thesis's while the output limiter still limits u (the runtime's
        /// `set_robust`).
        pub fn set_robust(&mut self, on: bool) {
            self.robust = on;
        }
        /// Are the robust additions on?
        pub fn robust(&self) -> bool {
            self.robust
        }
        /// Select a limiter, or none (no effect with the outer loop open).
        pub fn set_limiter(&mut self, limiter: Option<Limiter>) {
            self.limiter = limiter;
        }
        /// The selected limiter.
        pub fn limiter(&self) -> Option<Limiter> {
            self.limiter
        }
        /// Outer loop closed/open (no effect without an outer loop). Open: the
        /// inner-loop law of Sec. 2 alone, r = z_p,cmd = command, with x_gm and x_fm
        /// frozen until it is closed again.
        pub fn set_outer_loop(&mut self, closed: bool) {
            self.outer_on = closed;
        }
        /// Is the outer loop closed (present and switched on)?
        pub fn outer_loop_closed(&self) -> bool {
            HAS_OUTER_LOOP && self.outer_on
        }
        /// Entries of `command` that `step` reads in the current mode.
        pub fn command_len(&self) -> usize {
            if self.outer_loop_closed() { NF } else { NE }
        }
        /// Zero all states, Theta and the output limiter's last output.
        pub fn reset(&mut self) {
            self.z = [0.0; NS];
            self.theta = [[0.0; M]; N];
            self.u_prev = [0.0; M];
        }
    }
}

/// `[self.z[r.start], ..]`: a block of the state as an array literal.
fn z_at(r: std::ops::Range<usize>) -> TokenStream {
    let e = r.map(|i| {
        let i = idx(i);
        quote!(self.z[#i])
    });
    quote!([#(#e),*])
}

/// `arr[r.start], ..` (no brackets, empty for an empty range): entries of a local array, to be
/// concatenated into a larger literal.
fn pick(arr: &str, r: std::ops::Range<usize>) -> TokenStream {
    let a = format_ident!("{}", arr);
    let e = r.map(|i| {
        let i = idx(i);
        quote!(#a[#i])
    });
    quote!(#(#e),*)
}

/// The read-only accessors of the state: u_prev, z, Theta and the blocks x_m, x_gm, x_fm, x_e
/// of z. Apart because they are the only part of the `impl` that depends on the layout.
fn accessors(sz: &Sizes) -> TokenStream {
    let (get_xm, get_xgm, get_xfm, get_xe) = (
        z_at(sz.xm..sz.xm + sz.n),
        z_at(sz.xgm..sz.xgm + sz.n_g),
        z_at(sz.xfm..sz.xfm + sz.n_f),
        z_at(sz.xe..sz.xe + sz.n_e),
    );
    quote! {
        /// The last output u (the rate limiter's reference).
        pub fn u_prev(&self) -> &[Real; M] {
            &self.u_prev
        }
        /// Whole state z = [x_m; x_gm; x_fm; x_e].
        pub fn state(&self) -> &[Real; NS] {
            &self.z
        }
        /// Adaptive parameter Theta (N x M), row-major.
        pub fn theta(&self) -> &[[Real; M]; N] {
            &self.theta
        }
        /// Inner reference-model state x_m.
        pub fn x_m(&self) -> [Real; N] {
            #get_xm
        }
        /// Outer reference-model state x_gm.
        pub fn x_gm(&self) -> [Real; NG] {
            #get_xgm
        }
        /// Forward-loop state x_fm.
        pub fn x_fm(&self) -> [Real; NF] {
            #get_xfm
        }
        /// The controller's integrator x_e (of z_p,cmd - z_p).
        pub fn x_e(&self) -> [Real; NE] {
            #get_xe
        }
    }
}

/// `step`, the runtime's `Controller::step` operation for operation, composed of its stages in
/// the runtime's order: input checks, the commands (3.19)-(3.20) / (3.90)-(3.96), the control
/// law (2.9) with the output limiter, the reference model (2.8) / (3.15), the update law
/// (2.57), and the commit. Each stage is rendered by its own function so that it can be read
/// next to the runtime stage it mirrors.
fn step_method(md: &ModuleData, sz: &Sizes, sensor_checks: TokenStream) -> TokenStream {
    let u_cmd_doc = format!(
        " `command`: z'_g,cmd in its first {} entries with the outer loop closed, z_p,cmd in \
         its first {} entries otherwise (NC = {}).",
        sz.n_f, sz.n_e, sz.nc
    );
    let checks = step_input_checks(sensor_checks);
    let commands = step_commands(md, sz);
    let law = step_control_law(md, sz);
    let model = step_reference_model(md, sz);
    let adaptation = step_adaptation(md, sz);
    let commit = step_commit();
    quote! {
        /// One controller sample (the runtime's `Controller::step`): `y_p` measured inner
        /// outputs, `z_p` regulated inner outputs, `y_g` outer measured outputs.
        #[doc = #u_cmd_doc]
        /// Returns the signals at this instant (apply `u` over the sample) and advances the
        /// state by DT. Non-finite inputs, or a state that would become non-finite, are
        /// reported and leave the state untouched.
        pub fn step(
            &mut self,
            y_p: &[Real; L],
            z_p: &[Real; NE],
            y_g: &[Real; PG],
            command: &[Real; NC],
        ) -> Result<Output, StepError> {
            #checks
            #commands
            #law
            #model
            #adaptation
            #commit
        }
    }
}

/// The runtime's input checks (non-finite first, then beyond the range limit, in argument
/// order, then the sensor ranges), before anything is computed: a refused step must leave the
/// state untouched. The array types make the runtime's length checks unnecessary.
fn step_input_checks(sensor_checks: TokenStream) -> TokenStream {
    quote! {
        let closed = self.outer_loop_closed();
        let used = self.command_len();
        if let Some(index) = hf::first_non_finite(y_p) {
            return Err(hf::StepError::NonFinite { name: "y_p", index });
        }
        if let Some(index) = hf::first_non_finite(z_p) {
            return Err(hf::StepError::NonFinite { name: "z_p", index });
        }
        if let Some(index) = hf::first_non_finite(y_g) {
            return Err(hf::StepError::NonFinite { name: "y_g", index });
        }
        if let Some(index) = command.iter().take(used).position(|x| !x.is_finite()) {
            return Err(hf::StepError::NonFinite { name: "command", index });
        }
        if let Some(index) = hf::first_out_of_range(y_p) {
            return Err(hf::StepError::OutOfRange { name: "y_p", index });
        }
        if let Some(index) = hf::first_out_of_range(z_p) {
            return Err(hf::StepError::OutOfRange { name: "z_p", index });
        }
        if let Some(index) = hf::first_out_of_range(y_g) {
            return Err(hf::StepError::OutOfRange { name: "y_g", index });
        }
        if let Some(index) = command
            .iter()
            .take(used)
            .position(|x| !hf::within_limit(*x))
        {
            return Err(hf::StepError::OutOfRange { name: "command", index });
        }
        #sensor_checks
    }
}

/// The commands held over the sample (runtime: `if closed { ... }`): with the outer loop
/// closed, c_g = (1 - gamma) z'_g,cmd + v of (3.94)-(3.96) and c_r = k_r v of (3.91) from the
/// selected limiter; open, c_r = z_p,cmd = command. Apart because it is the only stage that
/// depends on the spec's limiters.
fn step_commands(md: &ModuleData, sz: &Sizes) -> TokenStream {
    let open_cr = pick("command", 0..sz.n_e);
    let c_r_decl = if md.has_outer {
        quote! { let mut c_r: [Real; NE] = [0.0; NE]; }
    } else {
        quote! { let c_r: [Real; NE] = [#open_cr]; }
    };
    let closed_block = if md.has_outer {
        let xbar = z_at(0..sz.nbar);
        let cg = (0..sz.n_f).map(|i| {
            let i = idx(i);
            quote!((1.0 - gamma) * command[#i] + match vlim { Some(v) => v[#i], None => 0.0 })
        });
        let lim_match = if md.limiters.is_empty() {
            quote! { let _ = xbar; }
        } else {
            let lim_arms = limiter_arms(&md.limiters, sz.n_e);
            quote! {
                match self.limiter {
                    #lim_arms
                    None => {}
                }
            }
        };
        quote! {
            if closed {
                let xbar: [Real; NBAR] = #xbar;
                let mut vlim: Option<[Real; NE]> = None;
                #lim_match
                c_g = [#(#cg),*];
            } else {
                c_r = [#open_cr];
            }
        }
    } else {
        TokenStream::new()
    };
    quote! {
        let mut gamma: Real = 0.0;
        let mut c_g: [Real; NF] = [0.0; NF];
        #c_r_decl
        #closed_block
    }
}

/// One `match` arm per limiter: the modulation gamma(xbar_m) as the maximum of the ramps
/// (Sec. 3.6), v = (K_lim xbar_m) gamma and c_r = k_r v (3.91). Each limiter's ramps are
/// unrolled with its own indices and bounds, hence an arm each.
fn limiter_arms(limiters: &[LimiterData], n_e: usize) -> TokenStream {
    let mut lim_arms = TokenStream::new();
    for ld in limiters {
        let up = ld.name.to_uppercase();
        let ik = format_ident!("K_LIM_{}", up);
        let ikr = format_ident!("K_R_{}", up);
        let ramps = ld.limits.iter().map(|lm| {
            let (i, a, b) = (idx(lm.index), lit(lm.inside), lit(lm.outside));
            quote! { gamma = hf::max(gamma, hf::ramp(self.z[#i], #a, #b)); }
        });
        let v = &ld.variant;
        let scale = (0..n_e).map(|i| {
            let i = idx(i);
            quote!(kx[#i] * gamma)
        });
        lim_arms.extend(quote! {
            Some(Limiter::#v) => {
                // gamma = max_i ramp(|xbar_m[idx_i]|), folded from 0 in the limits' order.
                #(#ramps)*
                // v = (K_lim xbar_m) gamma;  c_r = k_r v
                let kx = hf::mat_vec(&#ik, &xbar);
                let v: [Real; NE] = [#(#scale),*];
                c_r = hf::mat_vec(&#ikr, &v);
                vlim = Some(v);
            }
        });
    }
    lim_arms
}

/// The control law (2.9), u_cmd = (K_x + Theta)^T x_m, then the runtime's output limiter and,
/// when hedging, the hedge u_cmd - u that the held input carries. Apart because the robust
/// additions change only this stage and the update law.
fn step_control_law(md: &ModuleData, sz: &Sizes) -> TokenStream {
    let u_limit = if !md.robust.limits.is_empty() {
        quote! {
            let mut u: [Real; M] = [0.0; M];
            for j in 0..M {
                u[j] = hf::limit_input(u_cmd[j], self.u_prev[j], U_MIN[j], U_MAX[j], U_RATE_STEP[j]);
            }
        }
    } else {
        quote! { let u: [Real; M] = u_cmd; }
    };
    let hedge_decl = if sz.n_h > 0 {
        let e = (0..sz.n_h).map(|j| {
            let j = idx(j);
            quote!(u_cmd[#j] - u[#j])
        });
        quote! {
            let hedge: [Real; M] = if self.robust { [#(#e),*] } else { [0.0; M] };
        }
    } else {
        TokenStream::new()
    };
    quote! {
        let x_m: [Real; N] = self.x_m();
        // u_cmd = (K_x + Theta)^T x_m, then the output limiter
        let mut u_cmd: [Real; M] = [0.0; M];
        for ((krow, trow), xj) in K_X.iter().zip(self.theta.iter()).zip(x_m.iter()) {
            for ((ui, kij), tij) in u_cmd.iter_mut().zip(krow.iter()).zip(trow.iter()) {
                *ui += (*kij + *tij) * *xj;
            }
        }
        #u_limit
        #hedge_decl
    }
}

/// zeta = [z; w] assembled, the signals read off it (e_y, r, z_p,cmd) and the discretised
/// reference model (2.8) / (3.15), z_{k+1} = Phi z_k + G w_k, with the current mode's
/// matrices. Apart because it is where the layout of `w` meets the mode switch.
fn step_reference_model(md: &ModuleData, sz: &Sizes) -> TokenStream {
    // zeta = [z; y_p; z_p; y_g; c_g; c_r; hedge]
    let zeta = {
        let parts = [
            pick("z0", 0..sz.ns),
            pick("y_p", 0..sz.l),
            pick("z_p", 0..sz.n_e),
            pick("y_g", 0..sz.p_g),
            pick("c_g", 0..sz.n_f),
            pick("c_r", 0..sz.n_e),
            pick("hedge", 0..sz.n_h),
        ]
        .into_iter()
        .filter(|t| !t.is_empty());
        quote!([#(#parts),*])
    };
    let w = {
        let e = pick("zeta", sz.ns..sz.nt);
        quote!([#e])
    };
    let mode_select = if md.has_outer {
        quote! {
            let (phi, g, wz, ww, rmap, zcmap) = if closed {
                (&PHI_CLOSED, &G_CLOSED, &W_Z_CLOSED, &W_W_CLOSED, &R_MAP_CLOSED, &ZC_MAP_CLOSED)
            } else {
                (&PHI_OPEN, &G_OPEN, &W_Z_OPEN, &W_W_OPEN, &R_MAP_OPEN, &ZC_MAP_OPEN)
            };
        }
    } else {
        quote! {
            let (phi, g, wz, ww, rmap, zcmap) =
                (&PHI_OPEN, &G_OPEN, &W_Z_OPEN, &W_W_OPEN, &R_MAP_OPEN, &ZC_MAP_OPEN);
        }
    };
    quote! {
        let z0 = &self.z;
        let zeta: [Real; NT] = #zeta;
        #mode_select
        let e_y = hf::mat_vec(&E_Y_MAP, &zeta);
        let r = hf::mat_vec(rmap, &zeta);
        let z_p_cmd = hf::mat_vec(zcmap, &zeta);
        let z_g_cmd = if closed { Some(c_g) } else { None };
        let w: [Real; NQ] = #w;
        // z_{k+1} = Phi z_k + G w_k
        let z_next = hf::mat_vec2(phi, &self.z, g, &w);
    }
}

/// The update law (2.57) integrated over the sample: the exact integral of e_y, the
/// trapezoidal x_m, s = sgn(Lambda) S_1 int e_y, then Theta's increment. Apart because it runs
/// only with adaptation on and is the stage the robust additions reshape (see
/// [`theta_update`]).
fn step_adaptation(md: &ModuleData, sz: &Sizes) -> TokenStream {
    let int_zeta = {
        let a = pick("int_z", 0..sz.ns);
        let b = (0..sz.nq).map(|i| {
            let i = idx(i);
            quote!(w[#i] * DT)
        });
        let b = quote!(#(#b),*);
        let parts = [a, b].into_iter().filter(|t| !t.is_empty());
        quote!([#(#parts),*])
    };
    let x_avg = (0..sz.n).map(|i| {
        let (a, b) = (idx(i), idx(sz.xm + i));
        quote!((x_m[#a] + z_next[#b]) * 0.5)
    });
    let s_sign = (0..sz.m).map(|i| {
        let i = idx(i);
        quote!(s[#i] * SIGN_LAMBDA[#i])
    });
    let freeze = md.robust.saturation == Saturation::Freeze;
    let theta_update = theta_update(freeze, md.robust.projection.is_some());
    quote! {
        let mut theta_next = self.theta;
        if self.adaptation {
            // int e_y = E_Y [W_z z + W_w w; w dt]
            let int_z = hf::mat_vec2(wz, &self.z, ww, &w);
            let int_zeta: [Real; NT] = #int_zeta;
            let int_ey = hf::mat_vec(&E_Y_MAP, &int_zeta);
            let x_avg: [Real; N] = [#(#x_avg),*];
            let s = hf::mat_vec(&S_1, &int_ey);
            let s: [Real; M] = [#(#s_sign),*];
            #theta_update
        }
    }
}

/// Theta_{k+1} = Theta_k - (Gamma x_avg) s^T of (2.57), or, with freezing or projection, the
/// runtime's column-by-column form (freeze a column whose input is limited, smooth
/// projection, ball safeguard) behind the robust switch. Only the additions the spec asks for
/// are emitted, so that the thesis's law stays the plain update.
fn theta_update(freeze: bool, projection: bool) -> TokenStream {
    let plain_update = quote! {
        // Theta - (Gamma x_avg) s^T
        let gx = hf::mat_vec(&GAMMA, &x_avg);
        for (trow, gi) in theta_next.iter_mut().zip(gx.iter()) {
            for (tij, sj) in trow.iter_mut().zip(s.iter()) {
                *tij -= *gi * *sj;
            }
        }
    };
    if !projection && !freeze {
        return plain_update;
    }
    let skip = if freeze {
        quote! { if u[j] != u_cmd[j] { continue; } }
    } else {
        TokenStream::new()
    };
    let body = if projection {
        quote! {
            let gt = hf::mat_vec(&GAMMA, &theta_j);
            let radius = PROJECTION_RADIUS[j];
            hf::smooth_projection(&theta_j, &mut delta, &gt, radius, PROJECTION_TOLERANCE);
            let mut col: [Real; N] = [0.0; N];
            for i in 0..N {
                col[i] = theta_j[i] + delta[i];
            }
            let mut phi: [Real; N] = [0.0; N];
            hf::ball_projection(&mut col, radius, &GAMMA_BASIS, &GAMMA_EIGENVALUES, &mut phi);
            for i in 0..N {
                theta_next[i][j] = col[i];
            }
        }
    } else {
        quote! {
            for i in 0..N {
                theta_next[i][j] = theta_j[i] + delta[i];
            }
        }
    };
    quote! {
        if !self.robust {
            #plain_update
        } else {
        // Column by column (runtime: freeze, smooth projection, safeguard).
        let gx = hf::mat_vec(&GAMMA, &x_avg);
        for j in 0..M {
            #skip
            let mut delta: [Real; N] = [0.0; N];
            for i in 0..N {
                delta[i] = -(gx[i] * s[j]);
            }
            let mut theta_j: [Real; N] = [0.0; N];
            for i in 0..N {
                theta_j[i] = self.theta[i][j];
            }
            #body
        }
        }
    }
}

/// The commit: the next state and Theta are refused when beyond the range limit (and u when
/// not finite), else stored with u as the rate limiter's reference. Last and apart because
/// nothing before it may touch `self`.
fn step_commit() -> TokenStream {
    quote! {
        // Refused, not committed, beyond the limit: one outlier must not leave a state
        // that every later step overflows on.
        let theta_within = theta_next.iter().all(hf::all_within);
        if !hf::all_within(&z_next)
            || !theta_within
            || !hf::all_finite(&u)
            || !hf::all_finite(&u_cmd)
        {
            return Err(hf::StepError::StateNonFinite);
        }
        self.z = z_next;
        self.theta = theta_next;
        self.u_prev = u;
        Ok(hf::Output { u, u_cmd, r, z_p_cmd, z_g_cmd, gamma, e_y })
    }
}
