//! The specialised GHV simulation (issue 7 item 3): the nonlinear model with every vehicle
//! constant folded in, the spec's controllers, and one scenario runner per nonlinear scenario,
//! all in fixed-size arrays.
//!
//! Nothing is re-derived here. The set-up is the generic engine's own: the scenario as
//! `scenario::scenario` builds it (loops, which outer loops are closed, command slots,
//! limiters, events, bounds) and the plant as `vehicle::ghv_plant` builds it (anchored deck,
//! trim, allocation and its right inverse, input and design-state maps). The emitted code then
//! repeats `hac_runtime::sim::Scenario::run`, `GhvPlant::derivative`, `GhvModel::{derivative,
//! loads, air}`, the actuators and the atmosphere operation for operation, in the same order
//! (nalgebra's static products are `((a0 b0 + a1 b1) + a2 b2)`, which the emitted sums are too),
//! with constants that are the runtime's own `f64`s printed with `{:?}` (which round-trips).
//! Products of two constants that the runtime forms left to right (`w * w`, `2 zeta w`,
//! `mass * X_throttle`, `R_air T_b`, the layers' exponents) are folded to their value, which is
//! the same number. Terms with a zero coefficient are dropped only where their factor is known
//! finite (measurement maps of bounded design states, the right inverse applied to finite
//! controller outputs): there dropping changes at most the sign of a zero sum. In everything the
//! plant integrates (state-dependent products) every term is kept, so NaN and infinity
//! propagate as in the runtime and a run diverges at the same sample for the same reason.
//!
//! The atmosphere below 86 km (geometric) is emitted with its layer bases folded; above it (far
//! outside any GHV flight, reached only by a run whose altitude has already run away) the code
//! calls `hac_ghv::atmosphere::air`, the GHV crate's own integration, so the simulation
//! needs `hac-ghv` and `hac-runtime` with `std` (the controllers it contains do not).

use proc_macro2::{Ident, Literal, TokenStream};
use quote::{format_ident, quote};

use super::controller::{camel, ident, idx, lit};
use super::EmitError;

use hac_dsl::spec::{Model, Spec, Subsystem};
use hac_ghv::atmosphere::{self, MAX_ALTITUDE_M};
use hac_ghv::data::{col, row};
use hac_ghv::plant::{STATE_LEN, SURFACE_POS, SURFACE_RATE, THROTTLE};
use hac_ghv::{state, GhvPlant};
use hac_runtime::sim::scenario::DEFAULT_BOUND;
use hac_runtime::sim::{Action, Loop, Plant, PlantEvent, Scenario as SimScenario, Signal};
use nalgebra::DMatrix;

use crate::bridge::scenario;
use hac_synth::SubsystemDesign;

/// A left-associated sum `t0 + t1 + ...` (`0.0` when empty), as nalgebra's gemv forms it (first
/// term without a leading zero).
fn sum(terms: Vec<TokenStream>) -> TokenStream {
    let mut it = terms.into_iter();
    match it.next() {
        None => quote!(0.0),
        Some(first) => it.fold(first, |acc, t| quote!(#acc + #t)),
    }
}

/// `sum_j c_j v_j` in the order of j. `drop_zero`: skip exact-zero coefficients (only where every
/// `v_j` is known finite, see the module docs); a coefficient 1 multiplies exactly and is kept
/// as the bare factor.
fn lin(coefs: &[f64], vars: &[TokenStream], drop_zero: bool) -> TokenStream {
    let terms = coefs
        .iter()
        .zip(vars)
        .filter(|(c, _)| !(drop_zero && **c == 0.0))
        .map(|(c, v)| {
            if *c == 1.0 {
                quote!(#v)
            } else {
                let c = lit(*c);
                quote!(#c * #v)
            }
        })
        .collect();
    sum(terms)
}

/// The rows of a dynamic matrix applied to `vars` (finite factors: zeros dropped).
fn mat_rows(m: &DMatrix<f64>, vars: &[TokenStream]) -> Vec<TokenStream> {
    (0..m.nrows())
        .map(|i| {
            let coefs: Vec<f64> = (0..m.ncols()).map(|j| m[(i, j)]).collect();
            lin(&coefs, vars, true)
        })
        .collect()
}

fn internal(message: String) -> EmitError {
    EmitError::Internal { message }
}

/// The emitted simulation of a spec: the plant module and the scenarios module (the controllers
/// are emitted by the caller, see `super::simulation_tokens`).
pub(super) struct SimParts {
    pub tokens: TokenStream,
    pub scenarios: Vec<String>,
}

/// Emit the plant and every nonlinear scenario of `spec`.
pub(super) fn emit(spec: &Spec, designs: &[SubsystemDesign]) -> Result<SimParts, EmitError> {
    let plant = hac_ghv::spec::ghv_plant(spec).map_err(|e| EmitError::Simulation {
        message: format!("the nonlinear model cannot be built: {e}"),
    })?;
    let nonlinear: Vec<_> = spec
        .scenarios
        .iter()
        .filter(|s| s.model == Model::Nonlinear)
        .collect();
    if nonlinear.is_empty() {
        return Err(EmitError::Simulation {
            message: "the spec has no scenario with `model = nonlinear` to simulate".into(),
        });
    }
    let plant_tokens = plant_module(&plant)?;
    let mut mods = Vec::new();
    let mut names = Vec::new();
    for sc in nonlinear {
        let (sim, _) =
            scenario::scenario(spec, designs, sc).map_err(|e| EmitError::Simulation {
                message: e.to_string(),
            })?;
        mods.push(scenario_module(spec, designs, &plant, &sim)?);
        names.push(sc.name.clone());
    }
    let outcome = quote! {
        /// How a run ended: the generic engine's type.
        pub use ::hac_runtime::sim::Outcome;

        /// One loop's signals at a controller sample: the external commands of its slots, the
        /// controller's output, the regulated outputs `[z_p; z_g]` (z_g empty without an outer
        /// loop) and the reference model's state.
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub struct LoopSample<
            const NS: usize,
            const M: usize,
            const NE: usize,
            const NF: usize,
            const P: usize,
            const NZ: usize,
            const NB: usize,
        > {
            /// Commands of the slots at this sample.
            pub command: [f64; NS],
            /// The controller's signals.
            pub output: ::hac_runtime::fixed::Output<M, NE, NF, P>,
            /// `[z_p; z_g]`.
            pub regulated: [f64; NZ],
            /// The reference model's state `xbar_m = [x_m; x_gm; x_fm]` before the step.
            pub reference: [f64; NB],
        }

        impl<
                const NS: usize,
                const M: usize,
                const NE: usize,
                const NF: usize,
                const P: usize,
                const NZ: usize,
                const NB: usize,
            > LoopSample<NS, M, NE, NF, P, NZ, NB>
        {
            const ZERO: Self = LoopSample {
                command: [0.0; NS],
                output: ::hac_runtime::fixed::Output {
                    u: [0.0; M],
                    u_cmd: [0.0; M],
                    r: [0.0; NE],
                    z_p_cmd: [0.0; NE],
                    z_g_cmd: None,
                    gamma: 0.0,
                    e_y: [0.0; P],
                },
                regulated: [0.0; NZ],
                reference: [0.0; NB],
            };
            /// Every signal as `(loop.name, values)`: command, u, u_cmd, r, z_p_cmd, z_g_cmd (empty when
            /// absent), gamma, e_y, regulated, reference.
            pub fn visit(&self, prefix: &str, f: &mut dyn FnMut(&str, &[f64])) {
                let name = |s: &str| format!("{prefix}.{s}");
                f(&name("command"), &self.command);
                f(&name("u"), &self.output.u);
                f(&name("u_cmd"), &self.output.u_cmd);
                f(&name("r"), &self.output.r);
                f(&name("z_p_cmd"), &self.output.z_p_cmd);
                match &self.output.z_g_cmd {
                    Some(z) => f(&name("z_g_cmd"), z),
                    None => f(&name("z_g_cmd"), &[]),
                }
                f(&name("gamma"), &[self.output.gamma]);
                f(&name("e_y"), &self.output.e_y);
                f(&name("regulated"), &self.regulated);
                f(&name("reference"), &self.reference);
            }
        }
    };
    Ok(SimParts {
        tokens: quote! {
            #plant_tokens
            /// One runner per nonlinear scenario of the spec.
            #[allow(clippy::all, unused_mut, unused_variables, unused_assignments, unused_parens, non_snake_case, dead_code)]
            pub mod scenarios {
                #outcome
                #(#mods)*
            }
        },
        scenarios: names,
    })
}

/// The plant: constants, the atmosphere, loads, rigid body, actuators, allocation and RK4, each
/// rendered by its own step below in the order the module lists them.
fn plant_module(plant: &GhvPlant) -> Result<TokenStream, EmitError> {
    let consts = plant_consts(plant)?;
    let density = density_fn(plant);
    let helpers = rotation_helpers();
    let rigid = rigid_fn(plant);
    let surface = surface_fn(plant);
    let derivative = derivative_fn(plant);
    let advance = advance_fn();
    Ok(quote! {
        /// The GHV-like nonlinear model of the spec (`hac_ghv::GhvPlant`) with every
        /// constant folded in: 12 rigid-body states, four surface positions and rates, the
        /// throttle.
        #[allow(clippy::all, unused_parens, non_snake_case, dead_code)]
        pub mod plant {
            #consts

            #density

            #helpers

            #rigid

            #surface

            #derivative

            #advance
        }
    })
}

/// The plant's sizes, state names, initial and trim states, the uncertainty type and `pert`
/// (the design states' perturbation about trim). Apart because it is the plant's interface to
/// the scenario runners, and the one step that checks the plant's state length.
fn plant_consts(plant: &GhvPlant) -> Result<TokenStream, EmitError> {
    let model = plant.model();
    let x0 = plant.initial_state();
    if x0.len() != STATE_LEN {
        return Err(internal(format!("plant state has {} entries", x0.len())));
    }
    let names = plant.state_names();
    let nu = plant.input_map().len();
    let x0_l = x0.iter().map(|v| lit(*v));
    let trim_x = model.trim_state.iter().map(|v| lit(*v));
    let name_l = names.iter();
    let nx = idx(STATE_LEN);
    let nu_l = idx(nu);
    let n_rigid = idx(state::N);
    Ok(quote! {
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
    })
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
/// them: V, alpha, q, theta, h, beta, p, r, phi, psi, lat, lon.
fn state_indices() -> [Literal; 12] {
    [
        state::V,
        state::ALPHA,
        state::Q,
        state::THETA,
        state::H,
        state::BETA,
        state::P,
        state::R,
        state::PHI,
        state::PSI,
        state::LAT,
        state::LON,
    ]
    .map(idx)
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

/// Classical RK4 over one controller sample with u held (runtime `Rk4::advance`), the
/// zero-order hold the controllers' discretisation assumes. Independent of the vehicle.
fn advance_fn() -> TokenStream {
    quote! {
        /// Classical RK4 over one controller sample with `u` held (runtime `Rk4::advance`).
        #[inline(always)]
        pub fn advance(x: &mut [f64; NX], u: &[f64; NU], unc: &Uncertainty, dt: f64, substeps: usize) {
            let h = dt / substeps as f64;
            let mut tmp = [0.0; NX];
            for _ in 0..substeps {
                let k1 = derivative(x, u, unc);
                for i in 0..NX {
                    tmp[i] = x[i] + 0.5 * h * k1[i];
                }
                let k2 = derivative(&tmp, u, unc);
                for i in 0..NX {
                    tmp[i] = x[i] + 0.5 * h * k2[i];
                }
                let k3 = derivative(&tmp, u, unc);
                for i in 0..NX {
                    tmp[i] = x[i] + h * k3[i];
                }
                let k4 = derivative(&tmp, u, unc);
                for i in 0..NX {
                    x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
                }
            }
        }
    }
}

/// The code of a command generator at time `t` (runtime `Signal::value`).
fn signal(s: &Signal) -> TokenStream {
    match s {
        Signal::Step { amplitude, at } => {
            let (a, at) = (lit(*amplitude), lit(*at));
            quote!(if t >= #at { #a } else { 0.0 })
        }
        Signal::Doublet {
            amplitude,
            at,
            width,
        } => {
            let (a, at, w) = (lit(*amplitude), lit(*at), lit(*width));
            let na = lit(-*amplitude);
            quote! {
                if t < #at || t >= #at + 2.0 * #w { 0.0 } else if t < #at + #w { #a } else { #na }
            }
        }
        Signal::Square {
            amplitude,
            period,
            at,
            offset,
        } => {
            let (a, p, at, o) = (lit(*amplitude), lit(*period), lit(*at), lit(*offset));
            quote! {
                if t < #at { 0.0 } else {
                    let phase = ((t - #at) / #p).fract();
                    if phase < 0.5 { #o + #a } else { #o - #a }
                }
            }
        }
        Signal::Ramp { slope, at, until } => {
            let (sl, at) = (lit(*slope), lit(*at));
            let end = match until {
                Some(u) => lit(*u),
                None => quote!(f64::INFINITY),
            };
            quote!(if t < #at { 0.0 } else { #sl * (t.min(#end) - #at) })
        }
        Signal::Table { times, values } => {
            let n = idx(times.len());
            if times.is_empty() {
                return quote!(0.0);
            }
            let (ts, vs) = (
                times.iter().map(|v| lit(*v)),
                values.iter().map(|v| lit(*v)),
            );
            quote! {{
                const TIMES: [f64; #n] = [#(#ts),*];
                const VALUES: [f64; #n] = [#(#vs),*];
                if t <= TIMES[0] { VALUES[0] }
                else if t >= TIMES[#n - 1] { VALUES[#n - 1] }
                else {
                    let k = TIMES.partition_point(|&x| x <= t);
                    let (t0, t1) = (TIMES[k - 1], TIMES[k]);
                    let (v0, v1) = (VALUES[k - 1], VALUES[k]);
                    v0 + (v1 - v0) * (t - t0) / (t1 - t0)
                }
            }}
        }
    }
}

/// A set-up error of scenario `name`, named after it.
fn scenario_err(name: &str, m: String) -> EmitError {
    EmitError::Simulation {
        message: format!("scenario `{name}`: {m}"),
    }
}

/// The run's timing as the engine fixes it before the first sample.
struct Timing {
    dt: f64,
    substeps: usize,
    steps: usize,
}

/// One scenario's runner module: the timing and the engine's set-up checks, then per loop its
/// code, the events, and the module around them, each rendered by its own step below.
fn scenario_module(
    spec: &Spec,
    designs: &[SubsystemDesign],
    plant: &GhvPlant,
    sim: &SimScenario,
) -> Result<TokenStream, EmitError> {
    let modname = ident("scenario", &sim.name)?;
    let timing = timing(plant, sim)?;
    let mut loops = LoopsCode::default();
    let mut u0 = 0usize;
    for (li, l) in sim.loops.iter().enumerate() {
        loops.push(loop_code(spec, designs, plant, sim, li, l, u0)?);
        u0 += l.controller.data().dims().m;
    }
    let (event_consts, event_loop) = events_code(sim)?;
    let header = scenario_consts(sim, &timing, event_consts, &loops.lim_consts);
    let sample = sample_struct(&loops.sample_fields, &loops.visits);
    let run = run_fn(&loops, &event_loop);
    let name = &sim.name;
    let doc = format!(
        " Scenario `{name}`: {} samples of {} s, RK4 with {} substeps.",
        timing.steps, timing.dt, timing.substeps
    );
    Ok(quote! {
        #[doc = #doc]
        pub mod #modname {
            use super::super::plant as pl;
            #header

            #sample

            fn diverged(t: f64, reason: String, k: usize) -> super::Outcome {
                super::Outcome {
                    completed: false,
                    diverged_at: Some(t),
                    reason: Some(reason),
                    samples: k,
                }
            }

            #run
        }
    })
}

/// The engine's set-up checks of `Scenario::run` (sample period, substeps, no initial design
/// state on this plant, the controllers' inputs against the plant's) and its timing: the RK4
/// substeps raised to what the plant's fastest mode needs, as the engine raises them. First
/// and apart because a generated run must take exactly the engine's steps.
fn timing(plant: &GhvPlant, sim: &SimScenario) -> Result<Timing, EmitError> {
    let err = |m: String| scenario_err(&sim.name, m);
    let dt = sim.dt().map_err(|e| err(e.to_string()))?;
    if sim.substeps == 0 {
        return Err(err("substeps must be at least 1".into()));
    }
    // The engine raises the RK4 substeps to what the plant's fastest mode needs (`hac sim`
    // prints a note); the generated run must take the same steps to stay identical to it.
    let zeros = vec![0.0; plant.input_len()];
    let substeps =
        hac_runtime::sim::stiffness::substeps_for(plant, &plant.initial_state(), &zeros, dt)
            .map_err(|e| err(format!("RK4 substeps from the plant's fastest mode: {e}")))?
            .substeps
            .max(sim.substeps);
    if !sim.initial.is_empty() {
        return Err(err(
            "the nonlinear plant cannot set a design state initially (`initial`)".into(),
        ));
    }
    let m_total: usize = sim.loops.iter().map(|l| l.controller.data().dims().m).sum();
    if m_total != plant.input_map().len() {
        return Err(err(format!(
            "the controllers have {m_total} inputs, the plant takes {}",
            plant.input_map().len()
        )));
    }
    let steps = (sim.duration / dt).round() as usize;
    Ok(Timing {
        dt,
        substeps,
        steps,
    })
}

/// One loop's share of each part of the runner, in the places the module puts them.
#[derive(Default)]
struct LoopsCode {
    lim_consts: Vec<TokenStream>,
    setup: TokenStream,
    sample_fields: TokenStream,
    sample_init: TokenStream,
    visits: TokenStream,
    bounds_code: TokenStream,
    loops_code: TokenStream,
}

impl LoopsCode {
    /// Append one loop's parts after the earlier loops' (spec order, as the engine steps them).
    fn push(&mut self, one: LoopsCode) {
        self.lim_consts.extend(one.lim_consts);
        self.setup.extend(one.setup);
        self.sample_fields.extend(one.sample_fields);
        self.sample_init.extend(one.sample_init);
        self.visits.extend(one.visits);
        self.bounds_code.extend(one.bounds_code);
        self.loops_code.extend(one.loops_code);
    }
}

/// Loop `li` of the scenario: its limiter constant and start-up switches, its field of the
/// sample, its bounds and its measurements and step. `u0`: where its inputs start in the
/// plant's. Errors come in the order the engine and the bridge would find them.
fn loop_code(
    spec: &Spec,
    designs: &[SubsystemDesign],
    plant: &GhvPlant,
    sim: &SimScenario,
    li: usize,
    l: &Loop,
    u0: usize,
) -> Result<LoopsCode, EmitError> {
    let err = |m: String| scenario_err(&sim.name, m);
    let sub = &spec.subsystems[li];
    let d = &designs[li];
    let sid = ident("subsystem", &sub.name)?;
    let cvar = format_ident!("c_{}", li);
    let dims = l.controller.data().dims();
    let has_outer = d.outer.is_some();
    let path = quote!(super::super::#sid);
    let lim_variant = loop_limiter(sub, d, l, sim)?;
    let lim_c = format_ident!("LIMITER_{}", li);
    let lim_v = match &lim_variant {
        Some(v) => quote!(Some(#path::Limiter::#v)),
        None => quote!(None),
    };
    let lim_consts = vec![quote! {
        const #lim_c: Option<#path::Limiter> = #lim_v;
    }];
    let outer_set = if !has_outer {
        TokenStream::new()
    } else {
        let oc = l.outer_closed;
        quote!(#cvar.set_outer_loop(#oc);)
    };
    let adapt = l.adaptation;
    let robust_on = l.robust;
    let lim_start = l.limiter;
    let setup = quote! {
        let mut #cvar = #path::Controller::new();
        #outer_set
        #cvar.set_adaptation(#adapt);
        #cvar.set_robust(#robust_on);
        #cvar.set_limiter(if #lim_start { #lim_c } else { None });
    };

    // Sample field.
    let n_slots = l.commands.len();
    let closed = l.outer_closed && has_outer;
    let want_slots = if closed { dims.n_f } else { dims.n_e };
    if n_slots != want_slots {
        return Err(err(format!(
            "subsystem `{}` has {n_slots} command slots, its controller takes {want_slots}",
            sub.name
        )));
    }
    let nz = l.c_pz.nrows() + l.c_gz.nrows();
    let (ns_l, m_l, ne_l, nf_l, p_l, nz_l, nb_l) = (
        idx(n_slots),
        idx(dims.m),
        idx(dims.n_e),
        idx(dims.n_f),
        idx(dims.p),
        idx(nz),
        idx(dims.n_bar()),
    );
    let sample_fields = quote! {
        pub #sid: super::LoopSample<#ns_l, #m_l, #ne_l, #nf_l, #p_l, #nz_l, #nb_l>,
    };
    let sample_init = quote!(#sid: super::LoopSample::ZERO,);
    let sname = sub.name.clone();
    let visits = quote!(self.#sid.visit(#sname, f););

    let bounds_code = loop_bounds(plant, sim, li, l, &sub.name)?;
    let loops_code = loop_step(l, li, u0, &sub.name, &sid)?;
    Ok(LoopsCode {
        lim_consts,
        setup,
        sample_fields,
        sample_init,
        visits,
        bounds_code,
        loops_code,
    })
}

/// Which generated `Limiter` variant the loop's limiter data is, found by comparing the data
/// of every spec limiter of the subsystem (the scenario carries the data, not the name). The
/// sets are compared too: two limiters with the same knobs share K_lim and k_r (the GHV's
/// `beta` and `roll`).
fn loop_limiter(
    sub: &Subsystem,
    d: &SubsystemDesign,
    l: &Loop,
    sim: &SimScenario,
) -> Result<Option<Ident>, EmitError> {
    let err = |m: String| scenario_err(&sim.name, m);
    let Some(ld) = l.controller.data().limiter() else {
        return Ok(None);
    };
    let mut found = None;
    for sl in &sub.limiters {
        let cand = crate::bridge::controller::controller_data(sub, d, Some(&sl.name))
            .map_err(|e| err(e.to_string()))?;
        if cand
            .limiter()
            .is_some_and(|c| c.k_lim == ld.k_lim && c.k_r == ld.k_r && c.limits == ld.limits)
        {
            found = Some(sl.name.clone());
            break;
        }
    }
    let name = found
        .ok_or_else(|| internal(format!("subsystem `{}`: limiter data not found", sub.name)))?;
    Ok(Some(ident("limiter", &camel(&name))?))
}

/// The loop's design states read from the plant state (runtime `GhvPlant::design_states`,
/// padded with zeros) and checked against their bounds (runtime `check_bounds`: inner then
/// outer, the first bound that matches, the runtime's message). Apart because the engine
/// checks every loop's bounds before it steps any controller.
fn loop_bounds(
    plant: &GhvPlant,
    sim: &SimScenario,
    li: usize,
    l: &Loop,
    sub_name: &str,
) -> Result<TokenStream, EmitError> {
    let (inner_idx, outer_idx) = plant
        .design_state_indices(li)
        .ok_or_else(|| internal(format!("plant has no subsystem {li}")))?;
    let (np, ng) = (l.c_p.ncols(), l.c_g.ncols());
    let pert = |k: Option<&usize>| match k {
        Some(&i) => {
            let il = idx(i);
            let wrap = i == state::PSI;
            quote!(super::super::plant::pert(&x, #il, #wrap))
        }
        None => quote!(0.0),
    };
    let xp: Vec<TokenStream> = (0..np).map(|k| pert(inner_idx.get(k))).collect();
    let xg: Vec<TokenStream> = (0..ng).map(|k| pert(outer_idx.get(k))).collect();
    let xpv = format_ident!("xp_{}", li);
    let xgv = format_ident!("xg_{}", li);
    let (np_l, ng_l) = (idx(np), idx(ng));
    let mut checks = TokenStream::new();
    for (outer, n) in [(false, np), (true, ng)] {
        for k in 0..n {
            let own = sim
                .bounds
                .iter()
                .find(|b| b.subsystem == li && b.outer == outer && b.index == k);
            let limit = own.map_or(DEFAULT_BOUND, |b| b.limit);
            let name = own.map_or_else(
                || format!("{} state {k}", if outer { "outer" } else { "inner" }),
                |b| b.name.clone(),
            );
            let arr = if outer { &xgv } else { &xpv };
            let (kl, ll) = (idx(k), lit(limit));
            let msg = format!(
                "subsystem `{sub_name}`: |{name}| = {{:.6e}} exceeds its bound {limit:.6e}"
            );
            checks.extend(quote! {
                let xi = #arr[#kl];
                if xi.is_nan() || xi.abs() > #ll {
                    return diverged(t, format!(#msg, xi.abs()), k);
                }
            });
        }
    }
    Ok(quote! {
        let #xpv: [f64; #np_l] = [#(#xp),*];
        let #xgv: [f64; #ng_l] = [#(#xg),*];
        #checks
    })
}

/// The loop's measurements y_p = C_p x_p, z_p = C_pz x_p + D_pz u_prev, y_g = C_g x_g,
/// z_g = C_gz x_g, its commands, and its controller step with the engine's handling of each
/// refusal; the loop's u lands at `u0` in the plant's inputs. Apart because it is the part
/// the engine repeats for each loop inside one sample.
fn loop_step(
    l: &Loop,
    li: usize,
    u0: usize,
    sub_name: &str,
    sid: &Ident,
) -> Result<TokenStream, EmitError> {
    let dims = l.controller.data().dims();
    let cvar = format_ident!("c_{}", li);
    let (np, ng) = (l.c_p.ncols(), l.c_g.ncols());
    let xpv = format_ident!("xp_{}", li);
    let xgv = format_ident!("xg_{}", li);
    let xpr: Vec<TokenStream> = (0..np).map(|k| quote!(#xpv[#k])).collect();
    let xgr: Vec<TokenStream> = (0..ng).map(|k| quote!(#xgv[#k])).collect();
    let upr: Vec<TokenStream> = (0..dims.m)
        .map(|k| {
            let j = u0 + k;
            quote!(u_prev[#j])
        })
        .collect();
    let y_p = mat_rows(&l.c_p, &xpr);
    let zp_x = mat_rows(&l.c_pz, &xpr);
    let zp_u = mat_rows(&l.d_pz, &upr);
    let z_p = zp_x.iter().zip(&zp_u).map(|(a, b)| quote!((#a) + (#b)));
    let y_g = mat_rows(&l.c_g, &xgr);
    let z_g = mat_rows(&l.c_gz, &xgr);
    if l.c_p.nrows() != dims.l || l.c_pz.nrows() != dims.n_e || l.c_g.nrows() != dims.p_g {
        return Err(internal(format!(
            "subsystem `{sub_name}`: measurement maps do not fit the controller"
        )));
    }
    let n_slots = l.commands.len();
    let cmds: Vec<TokenStream> = l
        .commands
        .iter()
        .map(|c| c.as_ref().map_or(quote!(0.0), signal))
        .collect();
    let nc = dims.n_f.max(dims.n_e);
    let pad = (n_slots..nc).map(|_| quote!(0.0));
    let cnames: Vec<TokenStream> = (0..n_slots).map(|k| quote!(cmd[#k])).collect();
    let overflow = format!("controller `{sub_name}`: state would overflow");
    let nonfin = format!("subsystem `{sub_name}`: {{}}[{{}}] is not finite");
    let oorange = format!("subsystem `{sub_name}`: {{}}[{{}}] exceeds 1e150");
    let sensor = format!("subsystem `{sub_name}`: {{}}[{{}}] = {{:e}} is outside its sensor range");
    let (u0_l, m_u) = (idx(u0), idx(dims.m));
    let zg_names = (0..z_g.len()).map(|k| quote!(z_g[#k]));
    let zp_names = (0..dims.n_e).map(|k| quote!(z_p[#k]));
    let (l_l, pg_l, ng_z, nc_l) = (idx(dims.l), idx(dims.p_g), idx(z_g.len()), idx(nc));
    let (ns_l, ne_l, nb_l) = (idx(n_slots), idx(dims.n_e), idx(dims.n_bar()));
    Ok(quote! {
        {
            let y_p: [f64; #l_l] = [#(#y_p),*];
            let z_p: [f64; #ne_l] = [#(#z_p),*];
            let y_g: [f64; #pg_l] = [#(#y_g),*];
            let z_g: [f64; #ng_z] = [#(#z_g),*];
            let cmd: [f64; #ns_l] = [#(#cmds),*];
            let full: [f64; #nc_l] = [#(#cnames,)* #(#pad),*];
            s.#sid.reference.copy_from_slice(&#cvar.state()[..#nb_l]);
            match #cvar.step(&y_p, &z_p, &y_g, &full) {
                Ok(out) => {
                    u[#u0_l..#u0_l + #m_u].copy_from_slice(&out.u);
                    s.#sid.output = out;
                }
                Err(::hac_runtime::fixed::StepError::StateNonFinite) => {
                    return diverged(t, #overflow.to_string(), k);
                }
                Err(::hac_runtime::fixed::StepError::NonFinite { name, index }) => {
                    return diverged(t, format!(#nonfin, name, index), k);
                }
                Err(::hac_runtime::fixed::StepError::OutOfRange { name, index }) => {
                    return diverged(t, format!(#oorange, name, index), k);
                }
                Err(::hac_runtime::fixed::StepError::Sensor { name, index }) => {
                    let v = match name {
                        "y_p" => y_p[index],
                        "z_p" => z_p[index],
                        _ => y_g[index],
                    };
                    return diverged(t, format!(#sensor, name, index, v), k);
                }
            }
            s.#sid.command = cmd;
            s.#sid.regulated = [#(#zp_names,)* #(#zg_names),*];
        }
    })
}

/// The scenario's events, sorted as the engine sorts them (stable, by time): their times as a
/// constant and the loop that applies the ones due at a sample (within half a sample), one
/// `match` arm per event. Apart because events are the scenario's only run-time switches.
fn events_code(sim: &SimScenario) -> Result<(TokenStream, TokenStream), EmitError> {
    let err = |m: String| scenario_err(&sim.name, m);
    let mut events: Vec<(f64, Action)> = sim
        .events
        .iter()
        .map(|e| (e.time, e.action.clone()))
        .collect();
    events.sort_by(|a, b| a.0.total_cmp(&b.0));
    let ev_t = events.iter().map(|(t, _)| lit(*t));
    let nev = idx(events.len());
    let mut arms = TokenStream::new();
    for (k, (_, a)) in events.iter().enumerate() {
        let kl = idx(k);
        let body = event_action(sim, a).map_err(err)?;
        arms.extend(quote!(#kl => { #body }));
    }
    let event_consts = quote! {
        const EVENT_TIMES: [f64; #nev] = [#(#ev_t),*];
    };
    let event_loop = if events.is_empty() {
        TokenStream::new()
    } else {
        quote! {
            while next_event < #nev && EVENT_TIMES[next_event] <= t + DT / 2.0 {
                match next_event {
                    #arms
                    _ => {}
                }
                next_event += 1;
            }
        }
    };
    Ok((event_consts, event_loop))
}

/// What one event does (runtime `Scenario::apply`): switch adaptation or the limiter of one
/// loop or all, or set the physical uncertainty cases of Sec. 4.6. The error (without the
/// scenario's name) for what this plant cannot do.
fn event_action(sim: &SimScenario, a: &Action) -> Result<TokenStream, String> {
    let pick = |target: &Option<usize>| {
        (0..sim.loops.len())
            .filter(|i| target.is_none_or(|t| t == *i))
            .collect::<Vec<_>>()
    };
    Ok(match a {
        Action::Adaptation { target, on } => {
            let cs = pick(target).into_iter().map(|i| format_ident!("c_{}", i));
            quote!(#(#cs.set_adaptation(#on);)*)
        }
        Action::Limiter { target, on } => {
            let sets = pick(target).into_iter().map(|i| {
                let c = format_ident!("c_{}", i);
                let lc = format_ident!("LIMITER_{}", i);
                quote!(#c.set_limiter(if #on { #lc } else { None });)
            });
            quote!(#(#sets)*)
        }
        Action::Plant(PlantEvent::Physical(changes)) => {
            let mut b = TokenStream::new();
            let mut probe = hac_ghv::model::Uncertainty::NOMINAL;
            for (name, v) in changes {
                // The name checked as the plant checks it (a field of `Uncertainty`), so that
                // the generated code and the runtime accept the same events.
                probe.set(name, *v)?;
                let f = format_ident!("{}", name);
                let l = lit(*v);
                b.extend(quote!(unc.#f = #l;));
            }
            b
        }
        Action::Plant(PlantEvent::LinearUncertainty { .. }) => {
            return Err(
                "the nonlinear GHV model takes physical uncertainty cases, not a linear \
                 Lambda / Psi_p"
                    .into(),
            )
        }
    })
}

/// The scenario's constants: name, duration, the timing the engine fixed, the event times and
/// each loop's limiter. Apart because they are what a caller reads without running.
fn scenario_consts(
    sim: &SimScenario,
    timing: &Timing,
    event_consts: TokenStream,
    lim_consts: &[TokenStream],
) -> TokenStream {
    let name = &sim.name;
    let (dur, dt_l, sub_l, steps_l) = (
        lit(sim.duration),
        lit(timing.dt),
        idx(timing.substeps),
        idx(timing.steps),
    );
    quote! {
        /// Scenario name.
        pub const NAME: &str = #name;
        /// Length of the run (s).
        pub const DURATION: f64 = #dur;
        /// Controller sample period (s).
        pub const DT: f64 = #dt_l;
        /// RK4 steps per controller sample.
        pub const SUBSTEPS: usize = #sub_l;
        /// Controller samples after t = 0.
        pub const STEPS: usize = #steps_l;
        #event_consts
        #(#lim_consts)*
    }
}

/// The logged `Sample` (the engine's `Sample` in fixed-size arrays, one `LoopSample` field per
/// loop) and its `visit`, which walks the signals in the engine's order so that traces of the
/// two can be compared column by column.
fn sample_struct(sample_fields: &TokenStream, visits: &TokenStream) -> TokenStream {
    quote! {
        /// Everything at one controller sample (the generic engine's `Sample`).
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub struct Sample {
            /// Time (s).
            pub t: f64,
            /// Plant state.
            pub x: [f64; pl::NX],
            /// All inputs, held until the next sample.
            pub u: [f64; pl::NU],
            #sample_fields
        }

        impl Sample {
            /// Every signal as `(name, values)`: `t`, `x`, `u`, then per loop (see
            /// `LoopSample::visit`).
            pub fn visit(&self, f: &mut dyn FnMut(&str, &[f64])) {
                f("t", &[self.t]);
                f("x", &self.x);
                f("u", &self.u);
                #visits
            }
        }
    }
}

/// `run`, the engine's `Scenario::run` loop: at each sample the events due, every loop's
/// bounds, every loop's step, the log, then RK4 over the sample with u held and the plant's
/// finiteness check. Composed from the loops' parts in the engine's order.
fn run_fn(loops: &LoopsCode, event_loop: &TokenStream) -> TokenStream {
    let LoopsCode {
        setup,
        sample_init,
        bounds_code,
        loops_code,
        ..
    } = loops;
    quote! {
        /// Fly the scenario, calling `log` at every controller sample.
        pub fn run(log: &mut dyn FnMut(&Sample)) -> super::Outcome {
            #setup
            let mut unc = pl::Uncertainty::NOMINAL;
            let mut x = pl::INITIAL;
            let mut u = [0.0; pl::NU];
            let mut u_prev = [0.0; pl::NU];
            let mut s = Sample { t: 0.0, x, u, #sample_init };
            let mut next_event = 0usize;
            for k in 0..=STEPS {
                let t = k as f64 * DT;
                #event_loop
                #bounds_code
                #loops_code
                s.t = t;
                s.x = x;
                s.u = u;
                log(&s);
                if k == STEPS {
                    break;
                }
                pl::advance(&mut x, &u, &unc, DT, SUBSTEPS);
                u_prev = u;
                if let Some(i) = x.iter().position(|v| !v.is_finite()) {
                    return diverged(
                        t + DT,
                        format!("plant state `{}` is not finite", pl::STATE_NAMES[i]),
                        k + 1,
                    );
                }
            }
            super::Outcome {
                completed: true,
                diverged_at: None,
                reason: None,
                samples: STEPS + 1,
            }
        }
    }
}
