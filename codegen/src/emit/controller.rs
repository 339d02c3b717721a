//! One subsystem's Rust module, rendered from its [`Law`]: the constants as `pub const`s and a
//! `step` that performs the law's ops in order (each op's rendering below names the op; the op
//! names the runtime statement it mirrors).

use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::{format_ident, quote};

use hac_dsl::spec::Subsystem;
use hac_synth::SubsystemDesign;

use super::c::Real;
use super::EmitError;
use crate::law::{self, Dim, Input, Law, MatRef, Op, Shape, Sizes, Slice, Src, Update};

pub(super) use hac_emit_kit::{idx, lit};

/// A literal of the module's scalar: [`lit`] for `f64`, the value rounded to `f32` otherwise.
fn lit_in(real: Real, v: f64) -> TokenStream {
    match real {
        Real::F64 => lit(v),
        Real::F32 => hac_emit_kit::lit_f32(v as f32),
    }
}

/// The text of [`lit`] for `f64` (for the round-trip test).
#[cfg(test)]
pub(super) fn lit_text(v: f64) -> String {
    lit(v).to_string()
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

pub(super) use crate::law::camel;

/// An array type or a scalar of `scalar` (`Real`, or `f64` for a constant kept wide) for a
/// constant's shape.
fn shape_type(shape: Shape, scalar: TokenStream) -> TokenStream {
    let dim = |d: Dim| match d {
        Dim::Named(n, _) => {
            let n = format_ident!("{}", n);
            quote!(#n)
        }
        Dim::Lit(v) => {
            let v = idx(v);
            quote!(#v)
        }
    };
    match shape {
        Shape::Scalar => scalar,
        Shape::Vector(d) => {
            let d = dim(d);
            quote!([#scalar; #d])
        }
        Shape::Matrix(r, c) => {
            let (r, c) = (dim(r), dim(c));
            quote!([[#scalar; #c]; #r])
        }
    }
}

/// A constant's value as a literal of its shape (row-major nested arrays).
fn const_value(c: &law::Const, real: Real) -> TokenStream {
    match c.shape {
        Shape::Scalar => lit_in(real, c.data[0]),
        Shape::Vector(_) => {
            let v = c.data.iter().map(|x| lit_in(real, *x));
            quote!([#(#v),*])
        }
        Shape::Matrix(_, cols) => {
            let cols = cols.value();
            let rows = (0..c.data.len().checked_div(cols).unwrap_or(0)).map(|i| {
                let row = c.data[i * cols..(i + 1) * cols]
                    .iter()
                    .map(|x| lit_in(real, *x));
                quote!([#(#row),*])
            });
            quote!([#(#rows),*])
        }
    }
}

/// Every constant of the law, in its order; those the law keeps wide ([`Law::is_wide`]) in
/// `f64` whatever the module's scalar.
fn law_consts(law: &Law, real: Real) -> TokenStream {
    let mut out = TokenStream::new();
    for c in &law.consts {
        let name = format_ident!("{}", c.name);
        let (ty, value) = if law.is_wide(&c.name) {
            (shape_type(c.shape, quote!(f64)), const_value(c, Real::F64))
        } else {
            (shape_type(c.shape, quote!(Real)), const_value(c, real))
        };
        let doc = format!(" {}", c.doc);
        out.extend(quote! { #[doc = #doc] pub const #name: #ty = #value; });
    }
    out
}

/// The constant matrices a step multiplies by (an op's [`MatRef::Const`], Gamma, each
/// limiter's K_lim and k_r), in the law's order.
fn product_matrices(law: &Law) -> Vec<&law::Const> {
    let mut names: Vec<&str> = vec!["GAMMA"];
    fn walk<'a>(ops: &'a [Op], names: &mut Vec<&'a str>) {
        for op in ops {
            match op {
                Op::MatVec {
                    a: MatRef::Const(n),
                    ..
                } => names.push(n),
                Op::Adaptation(inner) => walk(inner, names),
                _ => {}
            }
        }
    }
    walk(&law.step, &mut names);
    for l in &law.limiters {
        names.extend([l.k_lim.as_str(), l.k_r.as_str()]);
    }
    law.consts
        .iter()
        .filter(|c| names.contains(&c.name.as_str()) && matches!(c.shape, Shape::Matrix(..)))
        .collect()
}

/// The name of the product with constant matrix `name` ([`const_products`]).
fn product_fn(name: &str) -> Ident {
    format_ident!("mul_{}", name.to_lowercase())
}

/// `fn mul_NAME(x) -> NAME x` for every constant a step multiplies by: the rows summed from
/// `0.0` in column order like `hf::mat_vec`, with the terms whose entry is zero in the
/// module's precision left out. Bit for bit `hf::mat_vec` on finite `x`: `acc + (+-0)` is `acc`
/// for every `acc` but `-0`, and a sum from `+0` is never `-0` in round-to-nearest. The
/// products read the state, the checked inputs and values computed from them (`x_avg`, the
/// limiter's `v`); where one of those overflows to infinity, `0 * inf = NaN` is left out here
/// but not in the runtime, and both refuse the step alike (the next state is then not finite,
/// `StateNonFinite`). The error map (42 of 48 zero on the GHV's lateral loop), Gamma (diagonal)
/// and the limiters' gains lose most of their terms.
fn const_products(law: &Law, real: Real) -> TokenStream {
    let mut out = TokenStream::new();
    for c in product_matrices(law) {
        let Shape::Matrix(r, cols) = c.shape else {
            continue;
        };
        let (rows, ncols) = (r.value(), cols.value());
        let name = format_ident!("{}", c.name);
        let row_sums = (0..rows).map(|i| {
            let terms = (0..ncols)
                .filter(|&j| !real.is_zero(c.data[i * ncols + j]))
                .map(|j| {
                    let (ii, jj) = (idx(i), idx(j));
                    quote!(+ #name[#ii][#jj] * x[#jj])
                });
            quote!(0.0 #(#terms)*)
        });
        let f = product_fn(&c.name);
        let (r, cl) = (idx(rows), idx(ncols));
        let doc = format!(" `{} x` without its zero terms.", c.name);
        out.extend(quote! {
            #[doc = #doc]
            #[inline(always)]
            fn #f(x: &[Real; #cl]) -> [Real; #r] {
                [#(#row_sums),*]
            }
        });
    }
    out
}

/// A subsystem's module, and in `f32` the check's largest relative deviation of `u`
/// (`precision`).
pub(super) fn module(
    sub: &Subsystem,
    d: &SubsystemDesign,
    doc: &str,
    shown: &str,
    hash: u64,
    real: Real,
) -> Result<(TokenStream, Option<super::precision::Checked>), EmitError> {
    let law = law::read(sub, d)?;
    if real == Real::F32 {
        // The single-precision realisation (docs/c-target.md), the C f32 target's, checked.
        let (law, worst) = super::f32_law(law, "rust-f32", sub, d)?;
        return Ok((render(&law, doc, shown, hash, real)?, Some(worst)));
    }
    Ok((render(&law, doc, shown, hash, real)?, None))
}

/// The module of a law.
pub(super) fn render(
    law: &Law,
    doc: &str,
    shown: &str,
    hash: u64,
    real: Real,
) -> Result<TokenStream, EmitError> {
    let modname = ident("subsystem", &law.subsystem)?;
    let mut variants = Vec::new();
    for l in &law.limiters {
        variants.push(ident("limiter", &l.camel)?);
    }
    let sz = &law.sizes;
    let identity = identity_consts(shown, hash, law.has_outer, law.dt, real);
    let dims = dims_consts(sz);
    let consts = law_consts(law, real);
    let products = const_products(law, real);
    let limiter_enum = limiter_enum(law, &variants);
    let state = state_struct(law.carry);
    let switches = mode_switches(law.carry);
    let accessors = accessors(sz);
    let step = step_method(law, &variants, real);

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
            clippy::identity_op,
            non_snake_case,
            unused_variables,
            unused_mut,
            dead_code
        )]
        pub mod #modname {
            use ::hac_runtime::fixed as hf;

            #identity
            #dims
            #consts
            #products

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
fn identity_consts(shown: &str, hash: u64, has_outer: bool, dt: f64, scalar: Real) -> TokenStream {
    let (real, output) = match scalar {
        Real::F64 => (quote!(f64), quote!(hf::Output<M, NE, NF, P>)),
        Real::F32 => (quote!(f32), quote!(hf::Output<M, NE, NF, P, f32>)),
    };
    let real_name = real.to_string();
    let real_doc = format!(" The scalar of this controller (`{real_name}`).");
    let hash_l = Literal::u64_suffixed(hash);
    let has_outer_l = has_outer;
    let dt_l = lit_in(scalar, dt);
    quote! {
        #[doc = #real_doc]
        pub type Real = #real;
        /// Signals at the sample instant.
        pub type Output = #output;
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
    let mut out = TokenStream::new();
    for (name, value, doc) in sz.named() {
        let (name, value, doc) = (format_ident!("{}", name), idx(value), format!(" {doc}"));
        out.extend(quote! { #[doc = #doc] pub const #name: usize = #value; });
    }
    out
}

/// The `Limiter` enum, one variant per spec `limiter` (Sec. 3.6), the type `set_limiter`
/// takes: the spec construct that is switched at run time. A subsystem without limiters still
/// gets the (empty) type, so that every module has the same API.
fn limiter_enum(law: &Law, variant_ids: &[Ident]) -> TokenStream {
    let limiters = &law.limiters;
    let mut variants = TokenStream::new();
    for (ld, v) in limiters.iter().zip(variant_ids) {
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
fn state_struct(carry: bool) -> TokenStream {
    let z_lo = carry.then(|| {
        quote! {
            /// The rounding error of z's last update (the compensated delta form).
            z_lo: [Real; NS],
            /// The rounding error of Theta's last update.
            theta_lo: [[Real; M]; N],
        }
    });
    quote! {
        /// The sampled-data hierarchical adaptive controller: fixed-size state, no heap.
        #[derive(Clone, Debug, PartialEq)]
        pub struct Controller {
            z: [Real; NS],
            #z_lo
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
fn mode_switches(carry: bool) -> TokenStream {
    let (new_lo, reset_lo) = if carry {
        (
            quote!(z_lo: [0.0; NS], theta_lo: [[0.0; M]; N],),
            quote!(self.z_lo = [0.0; NS]; self.theta_lo = [[0.0; M]; N];),
        )
    } else {
        (TokenStream::new(), TokenStream::new())
    };
    quote! {
        /// All states and Theta zero; adaptation on, outer loop closed (where present),
        /// no limiter selected.
        pub const fn new() -> Self {
            Controller {
                z: [0.0; NS],
                #new_lo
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
            #reset_lo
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

/// `step`: the law's ops in order, each rendered by [`op`].
fn step_method(law: &Law, variants: &[Ident], real: Real) -> TokenStream {
    let sz = &law.sizes;
    let u_cmd_doc = format!(
        " `command`: z'_g,cmd in its first {} entries with the outer loop closed, z_p,cmd in \
         its first {} entries otherwise (NC = {}).",
        sz.n_f, sz.n_e, sz.nc
    );
    let body = ops(law, variants, &law.step, real);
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
            #body
        }
    }
}

fn ops(law: &Law, variants: &[Ident], list: &[Op], real: Real) -> TokenStream {
    let mut out = TokenStream::new();
    for o in list {
        out.extend(op(law, variants, o, real));
    }
    out
}

/// A vector operand: the state, an argument (already a reference) or a local.
fn operand(s: Src) -> TokenStream {
    match s {
        Src::State => quote!(&self.z),
        Src::Input(i) => {
            let i = format_ident!("{}", i.name());
            quote!(#i)
        }
        Src::Local(n) => {
            let n = format_ident!("{}", n);
            quote!(&#n)
        }
    }
}

/// Entry `i` of a vector source.
fn entry(s: Src, i: usize) -> TokenStream {
    let i = idx(i);
    match s {
        Src::State => quote!(self.z[#i]),
        Src::Input(inp) => {
            let n = format_ident!("{}", inp.name());
            quote!(#n[#i])
        }
        Src::Local(n) => {
            let n = format_ident!("{}", n);
            quote!(#n[#i])
        }
    }
}

fn matrix(a: &MatRef) -> TokenStream {
    match a {
        MatRef::Const(n) => {
            let n = format_ident!("{}", n);
            quote!(&#n)
        }
        MatRef::Mode(base) => {
            let n = format_ident!("{}", base.to_lowercase());
            quote!(#n)
        }
    }
}

/// The rows of a matrix operand (a mode's matrices share their shape: `Law::check`).
fn mat_rows(law: &Law, a: &MatRef) -> usize {
    let name = match a {
        MatRef::Const(n) => n.clone(),
        MatRef::Mode(b) => format!("{b}_OPEN"),
    };
    match law.constant(&name).map(|c| c.shape) {
        Some(Shape::Matrix(r, _)) => r.value(),
        _ => 0,
    }
}

fn op(law: &Law, variants: &[Ident], o: &Op, real: Real) -> TokenStream {
    let sz = &law.sizes;
    match o {
        Op::CheckInputs => step_input_checks(law),
        Op::InitCommands => {
            let c_r = if law.has_outer {
                quote! { let mut c_r: [Real; NE] = [0.0; NE]; }
            } else {
                let open_cr = (0..sz.n_e).map(|i| entry(Src::Input(Input::Command), i));
                quote! { let c_r: [Real; NE] = [#(#open_cr),*]; }
            };
            quote! {
                let mut gamma: Real = 0.0;
                let mut c_g: [Real; NF] = [0.0; NF];
                #c_r
            }
        }
        Op::OuterCommands => step_commands(law, variants, real),
        Op::ControlLaw => quote! {
            let x_m: [Real; N] = self.x_m();
            // u_cmd = (K_x + Theta)^T x_m
            let mut u_cmd: [Real; M] = [0.0; M];
            for ((krow, trow), xj) in K_X.iter().zip(self.theta.iter()).zip(x_m.iter()) {
                for ((ui, kij), tij) in u_cmd.iter_mut().zip(krow.iter()).zip(trow.iter()) {
                    *ui += (*kij + *tij) * *xj;
                }
            }
        },
        Op::OutputLimit => {
            if law.output_limit {
                quote! {
                    let mut u: [Real; M] = [0.0; M];
                    for j in 0..M {
                        u[j] = hf::limit_input(u_cmd[j], self.u_prev[j], U_MIN[j], U_MAX[j], U_RATE_STEP[j]);
                    }
                }
            } else {
                quote! { let u: [Real; M] = u_cmd; }
            }
        }
        Op::Hedge => {
            let e = (0..sz.n_h).map(|j| {
                let j = idx(j);
                quote!(u_cmd[#j] - u[#j])
            });
            let n = idx(sz.n_h);
            quote! {
                let hedge: [Real; #n] = if self.robust { [#(#e),*] } else { [0.0; #n] };
            }
        }
        Op::Gather { dst, parts } => {
            let len: usize = parts.iter().map(|p| p.len).sum();
            let e = parts.iter().flat_map(|p: &Slice| {
                (p.start..p.start + p.len).map(move |i| {
                    let x = entry(p.src, i);
                    if p.times_dt {
                        quote!(#x * DT)
                    } else {
                        x
                    }
                })
            });
            let (dst, len) = (format_ident!("{}", dst), idx(len));
            quote! { let #dst: [Real; #len] = [#(#e),*]; }
        }
        Op::SelectMode => {
            let bases = law.mode_matrices();
            let names: Vec<Ident> = bases
                .iter()
                .map(|b| format_ident!("{}", b.to_lowercase()))
                .collect();
            let open: Vec<Ident> = bases.iter().map(|b| format_ident!("{}_OPEN", b)).collect();
            if law.has_outer {
                let closed: Vec<Ident> = bases
                    .iter()
                    .map(|b| format_ident!("{}_CLOSED", b))
                    .collect();
                quote! {
                    let (#(#names),*) = if closed {
                        (#(&#closed),*)
                    } else {
                        (#(&#open),*)
                    };
                }
            } else {
                quote! { let (#(#names),*) = (#(&#open),*); }
            }
        }
        Op::MatVec {
            dst,
            a: MatRef::Const(n),
            x,
        } => {
            let (dst, f, x) = (format_ident!("{}", dst), product_fn(n), operand(*x));
            quote! { let #dst = #f(#x); }
        }
        Op::MatVec { dst, a, x } => {
            let (dst, a, x) = (format_ident!("{}", dst), matrix(a), operand(*x));
            quote! { let #dst = hf::mat_vec(#a, #x); }
        }
        Op::Add {
            dst,
            a: Src::State,
            b,
            len,
            compensated: true,
        } => {
            let (dst, b, n) = (format_ident!("{}", dst), operand(*b), idx(*len));
            quote! {
                // Kahan: the sum's rounding error is carried into the next sample.
                let mut z_lo_next: [Real; #n] = [0.0; #n];
                let mut #dst: [Real; #n] = [0.0; #n];
                for i in 0..#n {
                    z_lo_next[i] = self.z_lo[i];
                    #dst[i] = hf::kahan_add(self.z[i], (#b)[i], &mut z_lo_next[i]);
                }
            }
        }
        Op::Add {
            compensated: true, ..
        } => quote! {
            compile_error!("a compensated sum is over the state");
        },
        Op::Add { dst, a, b, len, .. } => {
            let n = *len;
            let e = (0..n).map(|i| {
                let (x, y) = (entry(*a, i), entry(*b, i));
                quote!(#x + #y)
            });
            let (dst, n) = (format_ident!("{}", dst), idx(n));
            quote! { let #dst: [Real; #n] = [#(#e),*]; }
        }
        Op::MatVec2 {
            dst,
            a,
            x,
            b,
            y,
            wide,
        } => {
            let (x_src, y_src, rows) = (*x, *y, idx(mat_rows(law, a)));
            let (dst, a, x, b, y) = (
                format_ident!("{}", dst),
                matrix(a),
                operand(*x),
                matrix(b),
                operand(*y),
            );
            if *wide {
                // The state is read with its carry (`z + z_lo`), the compensated sum's value.
                let widen = |s: Src, op: &TokenStream| match s {
                    Src::State if law.carry => quote!(&hf::widen_carried(&self.z, &self.z_lo)),
                    _ => quote!(&hf::widen(#op)),
                };
                let (wx, wy) = (widen(x_src, &x), widen(y_src, &y));
                quote! { let #dst: [Real; #rows] = hf::mat_vec2_wide(#a, #wx, #b, #wy); }
            } else {
                quote! { let #dst = hf::mat_vec2(#a, #x, #b, #y); }
            }
        }
        Op::OuterCommandOut => quote! {
            let z_g_cmd = if closed { Some(c_g) } else { None };
        },
        Op::Adaptation(inner) => {
            let body = ops(law, variants, inner, real);
            let lo = law
                .carry
                .then(|| quote! { let mut theta_lo_next = self.theta_lo; });
            quote! {
                let mut theta_next = self.theta;
                #lo
                if self.adaptation {
                    #body
                }
            }
        }
        Op::Trapezoid => {
            let x_avg = (0..sz.n).map(|i| {
                let (a, b) = (idx(i), idx(sz.xm + i));
                quote!((x_m[#a] + z_next[#b]) * 0.5)
            });
            quote! { let x_avg: [Real; N] = [#(#x_avg),*]; }
        }
        Op::SignLambda => {
            let s_sign = (0..sz.m).map(|i| {
                let i = idx(i);
                quote!(s[#i] * SIGN_LAMBDA[#i])
            });
            quote! { let s: [Real; M] = [#(#s_sign),*]; }
        }
        Op::ThetaUpdate => match law.update {
            Update::Plain => theta_update(false, false, law.carry),
            Update::Columns { freeze, projection } => theta_update(freeze, projection, law.carry),
        },
        Op::Commit => step_commit(law.carry),
    }
}

/// The runtime's input checks (non-finite first, then beyond the range limit, in argument
/// order, then the sensor ranges), before anything is computed: a refused step must leave the
/// state untouched. The array types make the runtime's length checks unnecessary.
fn step_input_checks(law: &Law) -> TokenStream {
    let mut sensor_checks = TokenStream::new();
    for s in &law.sensors {
        let name = s.input.name();
        let input = format_ident!("{}", name);
        let (min_id, max_id) = (format_ident!("{}", s.min), format_ident!("{}", s.max));
        sensor_checks.extend(quote! {
            if let Some(index) = hf::first_outside(#input, &#min_id, &#max_id) {
                return Err(hf::StepError::Sensor { name: #name, index });
            }
        });
    }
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

/// [`Op::OuterCommands`]: with the outer loop closed, c_g = (1 - gamma) z'_g,cmd + v of
/// (3.94)-(3.96) and c_r = k_r v of (3.91) from the selected limiter; open, c_r = z_p,cmd =
/// command.
fn step_commands(law: &Law, variants: &[Ident], real: Real) -> TokenStream {
    let sz = &law.sizes;
    let open_cr = (0..sz.n_e).map(|i| entry(Src::Input(Input::Command), i));
    let xbar = (0..sz.nbar).map(|i| entry(Src::State, i));
    let cg = (0..sz.n_f).map(|i| {
        let i = idx(i);
        quote!((1.0 - gamma) * command[#i] + match vlim { Some(v) => v[#i], None => 0.0 })
    });
    let lim_match = if law.limiters.is_empty() {
        quote! { let _ = xbar; }
    } else {
        let lim_arms = limiter_arms(law, variants, real);
        quote! {
            match self.limiter {
                #lim_arms
                None => {}
            }
        }
    };
    quote! {
        if closed {
            let xbar: [Real; NBAR] = [#(#xbar),*];
            let mut vlim: Option<[Real; NE]> = None;
            #lim_match
            c_g = [#(#cg),*];
        } else {
            c_r = [#(#open_cr),*];
        }
    }
}

/// One `match` arm per limiter: the modulation gamma(xbar_m) as the maximum of the ramps
/// (Sec. 3.6), v = (K_lim xbar_m) gamma and c_r = k_r v (3.91). Each limiter's ramps are
/// unrolled with its own indices and bounds, hence an arm each.
fn limiter_arms(law: &Law, variants: &[Ident], real: Real) -> TokenStream {
    let mut lim_arms = TokenStream::new();
    for (ld, v) in law.limiters.iter().zip(variants) {
        let ik = product_fn(&ld.k_lim);
        let ikr = product_fn(&ld.k_r);
        let ramps = ld.limits.iter().map(|lm| {
            let (i, a, b) = (
                idx(lm.index),
                lit_in(real, lm.inside),
                lit_in(real, lm.outside),
            );
            quote! { gamma = hf::max(gamma, hf::ramp(self.z[#i], #a, #b)); }
        });
        let scale = (0..law.sizes.n_e).map(|i| {
            let i = idx(i);
            quote!(kx[#i] * gamma)
        });
        lim_arms.extend(quote! {
            Some(Limiter::#v) => {
                // gamma = max_i ramp(|xbar_m[idx_i]|), folded from 0 in the limits' order.
                #(#ramps)*
                // v = (K_lim xbar_m) gamma;  c_r = k_r v
                let kx = #ik(&xbar);
                let v: [Real; NE] = [#(#scale),*];
                c_r = #ikr(&v);
                vlim = Some(v);
            }
        });
    }
    lim_arms
}

/// Theta_{k+1} = Theta_k - (Gamma x_avg) s^T of (2.57), or, with freezing or projection, the
/// runtime's column-by-column form (freeze a column whose input is limited, smooth
/// projection, ball safeguard) behind the robust switch. Only the additions the spec asks for
/// are emitted, so that the thesis's law stays the plain update. With the law's `carry` (the
/// single-precision form) each entry is the compensated sum `hf::kahan_add` with its error in
/// `theta_lo_next`, and a column the safeguard moved carries nothing.
fn theta_update(freeze: bool, projection: bool, carry: bool) -> TokenStream {
    let add = |dst: TokenStream, theta: TokenStream, delta: TokenStream, lo: TokenStream| {
        if carry {
            quote! { #dst = hf::kahan_add(#theta, #delta, &mut #lo); }
        } else {
            quote! { #dst = #theta + #delta; }
        }
    };
    let plain_update = if carry {
        quote! {
            // Theta - (Gamma x_avg) s^T, compensated
            let gx = mul_gamma(&x_avg);
            for i in 0..N {
                for j in 0..M {
                    theta_next[i][j] =
                        hf::kahan_add(theta_next[i][j], -(gx[i] * s[j]), &mut theta_lo_next[i][j]);
                }
            }
        }
    } else {
        quote! {
            // Theta - (Gamma x_avg) s^T
            let gx = mul_gamma(&x_avg);
            for (trow, gi) in theta_next.iter_mut().zip(gx.iter()) {
                for (tij, sj) in trow.iter_mut().zip(s.iter()) {
                    *tij -= *gi * *sj;
                }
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
        let sum = add(
            quote!(col[i]),
            quote!(theta_j[i]),
            quote!(delta[i]),
            quote!(theta_lo_next[i][j]),
        );
        let safeguard = if carry {
            quote! {
                let moved =
                    hf::ball_projection(&mut col, radius, &GAMMA_BASIS, &GAMMA_EIGENVALUES, &mut phi);
                for i in 0..N {
                    if moved {
                        theta_lo_next[i][j] = 0.0;
                    }
                    theta_next[i][j] = col[i];
                }
            }
        } else {
            quote! {
                hf::ball_projection(&mut col, radius, &GAMMA_BASIS, &GAMMA_EIGENVALUES, &mut phi);
                for i in 0..N {
                    theta_next[i][j] = col[i];
                }
            }
        };
        quote! {
            let gt = mul_gamma(&theta_j);
            let radius = PROJECTION_RADIUS[j];
            hf::smooth_projection(&theta_j, &mut delta, &gt, radius, PROJECTION_TOLERANCE);
            let mut col: [Real; N] = [0.0; N];
            for i in 0..N {
                #sum
            }
            let mut phi: [Real; N] = [0.0; N];
            #safeguard
        }
    } else {
        let sum = add(
            quote!(theta_next[i][j]),
            quote!(theta_j[i]),
            quote!(delta[i]),
            quote!(theta_lo_next[i][j]),
        );
        quote! {
            for i in 0..N {
                #sum
            }
        }
    };
    quote! {
        if !self.robust {
            #plain_update
        } else {
        // Column by column (runtime: freeze, smooth projection, safeguard).
        let gx = mul_gamma(&x_avg);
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
fn step_commit(carry: bool) -> TokenStream {
    let (check_lo, store_lo) = if carry {
        (
            quote!(|| !hf::all_within(&z_lo_next)),
            quote!(self.z_lo = z_lo_next; self.theta_lo = theta_lo_next;),
        )
    } else {
        (TokenStream::new(), TokenStream::new())
    };
    quote! {
        // Refused, not committed, beyond the limit: one outlier must not leave a state
        // that every later step overflows on.
        let theta_within = theta_next.iter().all(hf::all_within);
        if !hf::all_within(&z_next)
            || !theta_within
            || !hf::all_finite(&u)
            || !hf::all_finite(&u_cmd)
            #check_lo
        {
            return Err(hf::StepError::StateNonFinite);
        }
        self.z = z_next;
        #store_lo
        self.theta = theta_next;
        self.u_prev = u;
        Ok(hf::Output { u, u_cmd, r, z_p_cmd, z_g_cmd, gamma, e_y })
    }
}
