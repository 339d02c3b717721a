//! The GHV's share of a generated simulation (`hac gen --simulation`, `hac_macros::simulation!`):
//! the model with every vehicle constant folded in, rendered behind the emitter's seam
//! ([`hac_emit_kit::SimulatedVehicle`]).
//!
//! Nothing is re-derived here. The plant is the one [`crate::spec::ghv_plant`] builds (anchored
//! deck, trim, allocation and its right inverse, input and design-state maps). The emitted code
//! repeats `GhvPlant::derivative`, `GhvModel::{derivative, loads, air}`, the actuators and the
//! atmosphere operation for operation, in the same order (nalgebra's static products are
//! `((a0 b0 + a1 b1) + a2 b2)`, which the emitted sums are too), with constants that are the
//! runtime's own `f64`s printed with `{:?}` (which round-trips). Products of two constants that
//! the runtime forms left to right (`w * w`, `2 zeta w`, `mass * X_throttle`, `R_air T_b`, the
//! layers' exponents) are folded to their value, which is the same number. Terms with a zero
//! coefficient are dropped only where their factor is known finite (the right inverse applied
//! to finite controller outputs): there dropping changes at most the sign of a zero sum. In
//! everything the plant integrates (state-dependent products) every term is kept, so NaN and
//! infinity propagate as in the runtime and a run diverges at the same sample for the same
//! reason.
//!
//! The atmosphere below 86 km (geometric) is emitted with its layer bases folded; above it (far
//! outside any GHV flight, reached only by a run whose altitude has already run away) the code
//! calls [`crate::atmosphere::air`], this crate's own integration, so a generated GHV
//! simulation depends on `hac-ghv`.

use hac_dsl::spec::Spec;
use hac_emit_kit::{idx, lin, lit, PlantCode, SimulatedVehicle};
use hac_runtime::sim::Plant;
use proc_macro2::{Literal, TokenStream};
use quote::quote;

use crate::atmosphere::{self, MAX_ALTITUDE_M};
use crate::data::{col, row};
use crate::plant::{STATE_LEN, SURFACE_POS, SURFACE_RATE, THROTTLE};
use crate::{state, GhvPlant, Uncertainty};

/// The GHV kind's generated simulation, registered with the emitter.
pub struct Ghv;

impl SimulatedVehicle for Ghv {
    fn kind(&self) -> &'static str {
        "ghv"
    }

    fn build(&self, spec: &Spec) -> Result<Box<dyn PlantCode>, String> {
        let plant = crate::spec::ghv_plant(spec).map_err(|e| e.to_string())?;
        if plant.initial_state().len() != STATE_LEN {
            return Err(format!(
                "the plant state has {} entries, the GHV's layout {STATE_LEN}",
                plant.initial_state().len()
            ));
        }
        Ok(Box::new(plant))
    }
}

impl PlantCode for GhvPlant {
    fn plant(&self) -> &dyn Plant {
        self
    }

    fn about(&self) -> String {
        "The GHV-like nonlinear model of the spec (`hac_ghv::GhvPlant`) with every constant \
         folded in: 12 rigid-body states, four surface positions and rates, the throttle."
            .into()
    }

    fn items(&self) -> TokenStream {
        let consts = plant_consts(self);
        let density = density_fn(self);
        let helpers = rotation_helpers();
        let rigid = rigid_fn(self);
        let surface = surface_fn(self);
        let derivative = derivative_fn(self);
        quote! {
            #consts

            #density

            #helpers

            #rigid

            #surface

            #derivative
        }
    }

    fn design_states(&self, subsystem: usize) -> Option<(Vec<TokenStream>, Vec<TokenStream>)> {
        let (inner, outer) = self.design_state_indices(subsystem)?;
        let pert = |&i: &usize| {
            let il = idx(i);
            let wrap = i == state::PSI;
            quote!(pl::pert(&x, #il, #wrap))
        };
        Some((
            inner.iter().map(pert).collect(),
            outer.iter().map(pert).collect(),
        ))
    }

    fn physical(&self, name: &str, value: f64) -> Result<TokenStream, String> {
        // The name and value checked as the plant checks them (a field of `Uncertainty`), so
        // that the generated code and the runtime accept the same events.
        let mut probe = Uncertainty::NOMINAL;
        probe.set(name, value)?;
        let f = proc_macro2::Ident::new(name, proc_macro2::Span::call_site());
        let l = lit(value);
        Ok(quote!(unc.#f = #l;))
    }
}

/// The plant's sizes, state names, initial and trim states, the uncertainty type and `pert`
/// (the design states' perturbation about trim). Apart because it is the plant's interface to
/// the scenario runners.
fn plant_consts(plant: &GhvPlant) -> TokenStream {
    let model = plant.model();
    let x0 = plant.initial_state();
    let names = plant.state_names();
    let nu = plant.input_map().len();
    let x0_l = x0.iter().map(|v| lit(*v));
    let trim_x = model.trim_state.iter().map(|v| lit(*v));
    let name_l = names.iter();
    let nx = idx(STATE_LEN);
    let nu_l = idx(nu);
    let n_rigid = idx(state::N);
    quote! {
        /// Integrated states.
        pub const NX: usize = #nx;
        /// Plant inputs (the subsystems' u in spec order).
        pub const NU: usize = #nu_l;
        /// Names of the states, as the generic plant gives them.
        pub const STATE_NAMES: [&str; NX] = [#(#name_l),*];
        /// The state at t = 0: trim, and the actuators at the trim U.
        pub const INITIAL: [f64; NX] = [#(#x0_l),*];
        /// Rigid-body trim state.
        pub const TRIM_STATE: [f64; #n_rigid] = [#(#trim_x),*];

        /// The physical uncertainty cases in effect (Sec. 4.6): the runtime's type, so that
        /// events and the model read the same fields.
        pub use ::hac_ghv::model::Uncertainty;

        /// Perturbation of rigid-body state `i` about trim (heading wrapped to (-pi, pi]).
        #[inline(always)]
        pub fn pert(x: &[f64; NX], i: usize, wrap: bool) -> f64 {
            let d = x[i] - TRIM_STATE[i];
            if wrap {
                let t = ::core::f64::consts::TAU;
                let w = d - t * (d / t).round();
                if w <= -::core::f64::consts::PI { w + t } else { w }
            } else {
                d
            }
        }
    }
}

/// The density of the standard atmosphere (runtime `GhvModel::air` and `atmosphere::air`),
/// with the seven layers below 86 km unrolled into an `if` chain with their bases folded; above
/// them the runtime's own integration is called. Apart because it is the only part of the
/// model that is not the aircraft's.
fn density_fn(plant: &GhvPlant) -> TokenStream {
    let model = plant.model();
    let d = &model.data;
    let ac = atmosphere::layer_constants();
    let l_m = d.units.length_m;
    let mass_kg = d.units.mass_kg;
    let max_h = MAX_ALTITUDE_M / d.units.length_m;
    let l3 = l_m.powi(3);
    let (r0, neg_g0, r_air) = (lit(ac.r0), lit(-ac.g0), lit(ac.r_air));
    // Layer i (selected as `rposition(h >= base)`, layer 0 otherwise).
    let layer = |i: usize| {
        let (hb, lapse, tb, pb) = ac.layers[i];
        let (hb_l, tb_l, pb_l) = (lit(hb), lit(tb), lit(pb));
        if lapse == 0.0 {
            let rt = lit(ac.r_air * tb);
            quote! {{
                let dh = h_geo - #hb_l;
                (#tb_l, #pb_l * (#neg_g0 * dh / #rt).exp())
            }}
        } else {
            let lapse_l = lit(lapse);
            let ex = lit(-ac.g0 / (ac.r_air * lapse));
            quote! {{
                let dh = h_geo - #hb_l;
                let t1 = #tb_l + #lapse_l * dh;
                (t1, #pb_l * (t1 / #tb_l).powf(#ex))
            }}
        }
    };
    let mut chain = layer(0);
    for i in 1..7 {
        let hb = lit(ac.layers[i].0);
        let this = layer(i);
        chain = quote!(if h_geo >= #hb { #this } else { #chain });
    }
    let (z_top, max_h_l, l_m_l, l3_l, mass_kg_l) =
        (lit(ac.z_top), lit(max_h), lit(l_m), lit(l3), lit(mass_kg));
    let max_z = lit(MAX_ALTITUDE_M);
    let rho_trim = lit(model.rho_trim);
    let (us_l, um_l) = (lit(d.units.length_m), lit(d.units.mass_kg));
    quote! {
        /// Air density at altitude `h` (runtime `GhvModel::air`).
        #[inline(always)]
        fn density(h: f64) -> f64 {
            let hc = if h.is_finite() { h.clamp(0.0, #max_h_l) } else { 0.0 };
            let z = hc * #l_m_l;
            if !z.is_finite() || !(0.0..=#max_z).contains(&z) {
                return #rho_trim;
            }
            if z <= #z_top {
                let h_geo = #r0 * z / (#r0 + z);
                let (t, p) = #chain;
                let rho = p / (#r_air * t);
                rho * #l3_l / #mass_kg_l
            } else {
                ::hac_ghv::atmosphere::air(
                    hc,
                    ::hac_ghv::Units { length_m: #us_l, mass_kg: #um_l },
                )
                .map_or(#rho_trim, |a| a.density)
            }
        }
    }
}

/// The 3x3 products, the cross product and the body-from-vehicle-carried rotation the rigid
/// body uses, written out term by term in nalgebra's order (which is what keeps the sums
/// bit-identical). Independent of the vehicle.
fn rotation_helpers() -> TokenStream {
    quote! {
        #[inline(always)]
        fn mv3(m: &[[f64; 3]; 3], v: &[f64; 3]) -> [f64; 3] {
            [
                m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
                m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
                m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
            ]
        }
        #[inline(always)]
        fn mtv3(m: &[[f64; 3]; 3], v: &[f64; 3]) -> [f64; 3] {
            [
                m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
                m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
                m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2],
            ]
        }
        #[inline(always)]
        fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
            [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ]
        }

        /// Body-from-vehicle-carried rotation R_BV (rows).
        #[inline(always)]
        fn r_bv(phi: f64, theta: f64, psi: f64) -> [[f64; 3]; 3] {
            let (sf, cf) = phi.sin_cos();
            let (st, ct) = theta.sin_cos();
            let (sp, cp) = psi.sin_cos();
            [
                [ct * cp, ct * sp, -st],
                [sf * st * cp - cf * sp, sf * st * sp + cf * cp, sf * ct],
                [cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct],
            ]
        }
    }
}

/// The rigid-body state indices as literals, in the order [`rigid_fn`] and [`loads`] use
/// them: the truncated state (4.10) of the modal analysis (V, alpha, q, theta, h, beta, p, r,
/// phi), then heading and position (psi, lat, lon).
fn state_indices() -> [Literal; 12] {
    let mut order = [0; 12];
    order[..9].copy_from_slice(&crate::MODAL_STATES);
    order[9..].copy_from_slice(&[state::PSI, state::LAT, state::LON]);
    order.map(idx)
}

/// The rigid-body derivative (runtime `GhvModel::derivative`): kinematics, then the loads
/// (see [`loads`]), then the force (4.1), moment (4.3) and orientation (4.5) equations and the
/// wind-axis variables. Apart from the loads because these equations hold the vehicle's
/// inertia and the Earth only, not its aerodynamic deck.
fn rigid_fn(plant: &GhvPlant) -> TokenStream {
    let d = &plant.model().data;
    let loads = loads(plant);
    let mass = lit(d.mass);
    let i = &d.inertia;
    let (ixx, iyy, izz, ixz) = (lit(i.ixx), lit(i.iyy), lit(i.izz), lit(i.ixz));
    let det = lit(i.ixx * i.izz - i.ixz * i.ixz);
    let e = &d.earth;
    let (we, neg_we, re, g0e) = (
        lit(e.rotation_rate),
        lit(-e.rotation_rate),
        lit(e.radius),
        lit(e.gravity),
    );
    let jm = [
        [i.ixx, 0.0, -i.ixz],
        [0.0, i.iyy, 0.0],
        [-i.ixz, 0.0, i.izz],
    ];
    let wv = [quote!(w_b[0]), quote!(w_b[1]), quote!(w_b[2])];
    let jw = jm.iter().map(|r| lin(r, &wv, false));
    let n_rigid = idx(state::N);
    let [sv, sal, sq, sth, sh, sbe, spp, srr, sph, sps, sla, slo] = state_indices();
    quote! {
        /// Rigid-body derivative (runtime `GhvModel::derivative` with `loads`).
        #[inline(always)]
        fn rigid(x: &[f64; NX], u: &[f64; 4], unc: &Uncertainty) -> [f64; #n_rigid] {
            let (v, beta) = (x[#sv], x[#sbe]);
            let (phi, theta, psi) = (x[#sph], x[#sth], x[#sps]);
            let lat = x[#sla];
            let rbv = r_bv(phi, theta, psi);
            let (al, be) = (x[#sal], x[#sbe]);
            let vb = [v * al.cos() * be.cos(), v * be.sin(), v * al.sin() * be.cos()];
            let radius = #re + x[#sh];
            let vned = mtv3(&rbv, &vb);
            let lat_dot = vned[0] / radius;
            let lon_dot = vned[1] / (radius * lat.cos());
            let h_dot = -vned[2];
            let g = #g0e * (#re / radius).powi(2);
            let g_b = mv3(&rbv, &[0.0, 0.0, g]);
            let w_b = [x[#spp], x[#sq], x[#srr]];
            let we_b = mv3(&rbv, &[#we * lat.cos(), 0.0, #neg_we * lat.sin()]);
            #loads
            // Forces (4.1).
            let wsum = [w_b[0] + we_b[0], w_b[1] + we_b[1], w_b[2] + we_b[2]];
            let cw = cross(&wsum, &vb);
            let vb_dot = [
                force[0] / #mass + g_b[0] - cw[0],
                force[1] / #mass + g_b[1] - cw[1],
                force[2] / #mass + g_b[2] - cw[2],
            ];
            // Moments (4.3).
            let jw = [#(#jw),*];
            let cjw = cross(&w_b, &jw);
            let rhs = [moment[0] - cjw[0], moment[1] - cjw[1], moment[2] - cjw[2]];
            let w_dot = [
                (#izz * rhs[0] + #ixz * rhs[2]) / #det,
                rhs[1] / #iyy,
                (#ixz * rhs[0] + #ixx * rhs[2]) / #det,
            ];
            // Orientation (4.5).
            let w_vi = [
                (#we + lon_dot) * lat.cos(),
                -lat_dot,
                -(#we + lon_dot) * lat.sin(),
            ];
            let rw = mv3(&rbv, &w_vi);
            let wv = [w_b[0] - rw[0], w_b[1] - rw[1], w_b[2] - rw[2]];
            let (sf, cf) = phi.sin_cos();
            let phi_dot = wv[0] + theta.tan() * (wv[1] * sf + wv[2] * cf);
            let theta_dot = wv[1] * cf - wv[2] * sf;
            let psi_dot = (wv[1] * sf + wv[2] * cf) / theta.cos();
            // Wind-axis variables.
            let v_dot = (vb[0] * vb_dot[0] + vb[1] * vb_dot[1] + vb[2] * vb_dot[2]) / v;
            let uw2 = vb[0] * vb[0] + vb[2] * vb[2];
            let alpha_dot = (vb[0] * vb_dot[2] - vb[2] * vb_dot[0]) / uw2;
            let beta_dot = (v * vb_dot[1] - vb[1] * v_dot) / (v * v * beta.cos());
            let mut dx = [0.0; #n_rigid];
            dx[#sv] = v_dot;
            dx[#sal] = alpha_dot;
            dx[#sq] = w_dot[1];
            dx[#sth] = theta_dot;
            dx[#sh] = h_dot;
            dx[#sbe] = beta_dot;
            dx[#spp] = w_dot[0];
            dx[#srr] = w_dot[2];
            dx[#sph] = phi_dot;
            dx[#sps] = psi_dot;
            dx[#sla] = lat_dot;
            dx[#slo] = lon_dot;
            dx
        }
    }
}

/// The aerodynamic and propulsive loads (runtime `GhvModel::loads`): the deck's six rows
/// applied to the nine scaled variables, the uncertainty cases of Sec. 4.6 where the runtime
/// applies them, thrust, and the force and moment the rigid body integrates. Statements in
/// the middle of `rigid`, apart because they are the part that holds the vehicle's deck.
fn loads(plant: &GhvPlant) -> TokenStream {
    let model = plant.model();
    let d = &model.data;
    let t = &d.trim;
    let coef = &d.deck.coef;
    let acc = (0..6).map(|k| {
        let terms = (0..9).map(|j| {
            let c = lit(coef[k][j]);
            let v = idx(j);
            if k == row::L && j == col::BETA {
                quote!((#c * unc.cl_beta_scale) * vars[#v])
            } else {
                quote!(#c * vars[#v])
            }
        });
        quote!(0.0 #(+ #terms)*)
    });
    let mass_xth = lit(d.mass * d.deck.x_throttle);
    let mass = lit(d.mass);
    let q_bar_trim = lit(model.q_bar_trim);
    let rho_trim = lit(model.rho_trim);
    let (tv, talpha) = (lit(t.v), lit(t.alpha));
    let i = &d.inertia;
    let (ixx, iyy, izz) = (lit(i.ixx), lit(i.iyy), lit(i.izz));
    let tf = model.trim_force;
    let (tfy, tfz) = (lit(tf.y), lit(tf.z));
    let [_, sal, _, _, sh, sbe, ..] = state_indices();
    let (rx, ry, rz, rl, rm, rn) = (
        idx(row::X),
        idx(row::Y),
        idx(row::Z),
        idx(row::L),
        idx(row::M),
        idx(row::N),
    );
    quote! {
        // Loads.
        let rho = density(x[#sh]);
        let w_rel = [w_b[0] - we_b[0], w_b[1] - we_b[1], w_b[2] - we_b[2]];
        let s = 0.5 * rho * v * v / #q_bar_trim;
        let sr = s * #tv / v;
        let se = s * unc.surface_effectiveness;
        let vars = [
            s,
            (x[#sal] - #talpha) * s,
            x[#sbe] * s,
            w_rel[0] * sr,
            w_rel[1] * sr,
            w_rel[2] * sr,
            u[1] * se,
            u[2] * se,
            u[3] * se,
        ];
        let acc: [f64; 6] = [#(#acc),*];
        let thrust = #mass_xth * u[0] * rho / #rho_trim;
        let force = [
            #mass * acc[#rx] + thrust,
            #mass * acc[#ry],
            #mass * acc[#rz],
        ];
        let dxcg = unc.cg_shift_aft;
        let moment = [
            #ixx * acc[#rl] * unc.roll_moment_scale,
            #iyy * acc[#rm] - dxcg * (force[2] - #tfz),
            #izz * acc[#rn] + dxcg * (force[1] - #tfy),
        ];
    }
}

/// One control surface's second-order actuator with position and rate limits (runtime
/// `surface_derivative`); the four surfaces share it, hence a function of its own.
fn surface_fn(plant: &GhvPlant) -> TokenStream {
    let a = &plant.model().data.actuators;
    let (p_lim, r_lim) = (lit(a.deflection_limit), lit(a.rate_limit));
    let (neg_p_lim, neg_r_lim) = (lit(-a.deflection_limit), lit(-a.rate_limit));
    let w2 = lit(a.omega_n * a.omega_n);
    let two_zeta_w = lit(2.0 * a.zeta * a.omega_n);
    quote! {
        /// One surface's `[position', rate']` (runtime `surface_derivative`).
        #[inline(always)]
        fn surface(pos: f64, rate: f64, cmd: f64) -> [f64; 2] {
            let c = cmd.clamp(#neg_p_lim, #p_lim);
            let r_out = rate.clamp(#neg_r_lim, #r_lim);
            let mut accel = #w2 * (c - pos) - #two_zeta_w * r_out;
            if (rate >= #r_lim && accel > 0.0) || (rate <= #neg_r_lim && accel < 0.0) {
                accel = 0.0;
            }
            let mut pos_dot = r_out;
            if (pos >= #p_lim && pos_dot > 0.0) || (pos <= #neg_p_lim && pos_dot < 0.0) {
                pos_dot = 0.0;
            }
            [pos_dot, accel]
        }
    }
}

/// The whole plant's `dx = f(x, u)` (runtime `GhvPlant::derivative`): the controllers' inputs
/// at their slots on top of the trim U, the right inverse of the allocation to the five
/// effectors, throttle and surface dynamics, the achieved effectors mapped back through the
/// allocation, then the rigid body. Apart because it is where the spec's input map and the
/// allocation enter.
fn derivative_fn(plant: &GhvPlant) -> TokenStream {
    let model = plant.model();
    let d = &model.data;
    let (alloc, rinv) = plant.allocation_matrices();
    let a = &d.actuators;
    let (p_lim, neg_p_lim) = (lit(a.deflection_limit), lit(-a.deflection_limit));
    let th_omega = lit(d.throttle_omega);
    let trim_u = model.trim_input;
    // uc = trim U plus the plant inputs at their slots (runtime `commanded_u`).
    let uc = (0..4).map(|k| {
        let base = lit(trim_u[k]);
        let adds = plant
            .input_map()
            .iter()
            .enumerate()
            .filter(|(_, &m)| m == k)
            .map(|(j, _)| {
                let j = idx(j);
                quote!(+ u[#j])
            });
        quote!(#base #(#adds)*)
    });
    let ucv: Vec<TokenStream> = (0..4usize).map(|k| quote!(uc[#k])).collect();
    let u5 = (0..5).map(|r| {
        let coefs: Vec<f64> = (0..4).map(|c| rinv[(r, c)]).collect();
        lin(&coefs, &ucv, true)
    });
    let u5v: Vec<TokenStream> = (0..5usize).map(|k| quote!(u5e[#k])).collect();
    let ue = (0..4).map(|r| {
        let coefs: Vec<f64> = (0..5).map(|c| alloc[(r, c)]).collect();
        lin(&coefs, &u5v, false)
    });
    let (sp, sr, th) = (idx(SURFACE_POS), idx(SURFACE_RATE), idx(THROTTLE));
    let n_rigid = idx(state::N);
    quote! {
        /// `dx = f(x, u)` (runtime `GhvPlant::derivative`).
        #[inline(always)]
        pub fn derivative(x: &[f64; NX], u: &[f64; NU], unc: &Uncertainty) -> [f64; NX] {
            let mut dx = [0.0; NX];
            let uc: [f64; 4] = [#(#uc),*];
            let u5: [f64; 5] = [#(#u5),*];
            dx[#th] = #th_omega * (u5[0] - x[#th]);
            for i in 0..4 {
                let [dp, dr] = surface(x[#sp + i], x[#sr + i], u5[1 + i]);
                dx[#sp + i] = dp;
                dx[#sr + i] = dr;
            }
            let mut u5e = [0.0; 5];
            u5e[0] = x[#th];
            for i in 0..4 {
                u5e[1 + i] = x[#sp + i].clamp(#neg_p_lim, #p_lim);
            }
            let ue: [f64; 4] = [#(#ue),*];
            let r = rigid(x, &ue, unc);
            dx[..#n_rigid].copy_from_slice(&r);
            dx
        }
    }
}
