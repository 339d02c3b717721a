//! The specialised simulation of a spec with a vehicle (issue 7 item 3): the vehicle's model
//! with every constant folded in, the spec's controllers, and one scenario runner per nonlinear
//! scenario, all in fixed-size arrays.
//!
//! Nothing is re-derived here. The set-up is the generic engine's own: the scenario as
//! `scenario::scenario` builds it (loops, which outer loops are closed, command slots,
//! limiters, events, bounds) and the plant as the vehicle kind builds it. The emitted code then
//! repeats `hac_runtime::sim::Scenario::run` and `Rk4::advance` operation for operation, in the
//! same order, with constants that are the runtime's own `f64`s printed with `{:?}` (which
//! round-trips). Terms with a zero coefficient are dropped only where their factor is known
//! finite (measurement maps of bounded design states): there dropping changes at most the sign
//! of a zero sum.
//!
//! The vehicle's model is not this module's: a kind renders it behind the seam of
//! [`hac_emit_kit::vehicle`] under the same rule (bit-identical to its runtime plant), and is
//! registered in [`super::vehicles`]. The simulation needs `hac-runtime` with `std` and the
//! vehicle's crate wherever its code names it (the controllers it contains need neither).

use proc_macro2::{Ident, TokenStream};
use quote::{format_ident, quote};

use super::controller::{camel, ident};
use super::EmitError;

use hac_dsl::spec::{Model, Spec, Subsystem};
use hac_emit_kit::{idx, lit, mat_rows, PlantCode, SimulatedVehicle};
use hac_runtime::sim::scenario::DEFAULT_BOUND;
use hac_runtime::sim::{Action, Integration, Loop, PlantEvent, Scenario as SimScenario, Signal};

use crate::bridge::scenario;
use hac_synth::SubsystemDesign;

fn internal(message: String) -> EmitError {
    EmitError::Internal { message }
}

/// The emitted simulation of a spec: the plant module and the scenarios module (the controllers
/// are emitted by the caller, see `super::simulation_tokens`).
pub(super) struct SimParts {
    pub tokens: TokenStream,
    pub scenarios: Vec<String>,
}

/// Emit the plant and every nonlinear scenario of `spec`, whose vehicle is `kind`'s
/// ([`super::vehicles::simulated`]).
pub(super) fn emit(
    spec: &Spec,
    kind: &dyn SimulatedVehicle,
    designs: &[SubsystemDesign],
) -> Result<SimParts, EmitError> {
    let plant = kind.build(spec).map_err(|e| EmitError::Simulation {
        message: format!("the nonlinear model cannot be built: {e}"),
    })?;
    if plant.plant().integration() != Integration::Rk4 {
        return Err(EmitError::Simulation {
            message: format!(
                "vehicle {} integrates itself (a co-simulation), so there is no model to generate",
                kind.kind()
            ),
        });
    }
    let plant = plant.as_ref();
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
    let plant_tokens = plant_module(plant);
    let mut mods = Vec::new();
    let mut names = Vec::new();
    for sc in nonlinear {
        let (sim, _) =
            scenario::scenario(spec, designs, sc).map_err(|e| EmitError::Simulation {
                message: e.to_string(),
            })?;
        mods.push(scenario_module(spec, designs, plant, &sim)?);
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

/// The `plant` module: the vehicle's items (its constants, model and `derivative`, see
/// [`PlantCode`]) and RK4, the engine's integration, which is the emitter's.
fn plant_module(plant: &dyn PlantCode) -> TokenStream {
    let about = format!(" {}", plant.about());
    let items = plant.items();
    let advance = advance_fn();
    quote! {
        #[doc = #about]
        #[allow(clippy::all, unused_parens, non_snake_case, dead_code)]
        pub mod plant {
            #items

            #advance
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
    plant: &dyn PlantCode,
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
    let (event_consts, event_loop) = events_code(sim, plant)?;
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
fn timing(code: &dyn PlantCode, sim: &SimScenario) -> Result<Timing, EmitError> {
    let err = |m: String| scenario_err(&sim.name, m);
    let plant = code.plant();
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
    if m_total != plant.input_len() {
        return Err(err(format!(
            "the controllers have {m_total} inputs, the plant takes {}",
            plant.input_len()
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
    plant: &dyn PlantCode,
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
/// sets are compared too: two limiters with the same knobs share K_lim and k_r (a lateral
/// loop's `beta` and `roll`, say).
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

/// The loop's design states read from the plant state (runtime `Plant::design_states`,
/// padded with zeros) and checked against their bounds (runtime `check_bounds`: inner then
/// outer, the first bound that matches, the runtime's message). Apart because the engine
/// checks every loop's bounds before it steps any controller.
fn loop_bounds(
    plant: &dyn PlantCode,
    sim: &SimScenario,
    li: usize,
    l: &Loop,
    sub_name: &str,
) -> Result<TokenStream, EmitError> {
    let (inner, outer) = plant
        .design_states(li)
        .ok_or_else(|| internal(format!("plant has no subsystem {li}")))?;
    let (np, ng) = (l.c_p.ncols(), l.c_g.ncols());
    let padded = |v: &[TokenStream], n: usize| -> Vec<TokenStream> {
        (0..n)
            .map(|k| v.get(k).cloned().unwrap_or_else(|| quote!(0.0)))
            .collect()
    };
    let (xp, xg) = (padded(&inner, np), padded(&outer, ng));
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
fn events_code(
    sim: &SimScenario,
    plant: &dyn PlantCode,
) -> Result<(TokenStream, TokenStream), EmitError> {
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
        let body = event_action(sim, plant, a).map_err(err)?;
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
fn event_action(
    sim: &SimScenario,
    plant: &dyn PlantCode,
    a: &Action,
) -> Result<TokenStream, String> {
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
            for (name, v) in changes {
                b.extend(plant.physical(name, *v)?);
            }
            b
        }
        Action::Plant(PlantEvent::LinearUncertainty { .. }) => {
            return Err(
                "the vehicle takes physical uncertainty cases, not a linear Lambda / Psi_p".into(),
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
