//! One description of a subsystem's control law, from which every target is rendered (issue 18).
//!
//! A [`Law`] holds what a generated controller is made of, decided once and independent of the
//! language it is written in:
//! - its sizes and the layout of the discrete state `z = [x_m; x_gm; x_fm; x_e]` and of the held
//!   input `w = [y_p; z_p; y_g; c_g; c_r; h]` ([`Sizes`]),
//! - every constant as named, shaped data ([`Const`]): gains, both modes' discretised matrices,
//!   limiter gains and ramps, the robust additions' bounds and the sensor ranges, read from the
//!   generic runtime controller built from the same certified design (so they are the runtime's
//!   own numbers, not recomputed),
//! - the operations of one step, in the runtime's order ([`Op`]): linear-algebra kernels on
//!   named vectors (`Gather`, `MatVec`, `MatVec2`) and the law's few non-linear operations
//!   (the limiter's modulation, the output limiter, the update law's column form), each with
//!   the runtime statement it mirrors.
//!
//! The renderers (Rust in `emit::controller`, C99 in `emit::c`) translate a `Law` operation by
//! operation and decide nothing about the law; the runtime stays the independent oracle every
//! rendering is tested against. A renderer may only differ in how it spells an operation, never
//! in its arithmetic: each kernel's summation order is stated on the op and is the runtime's
//! (nalgebra's `gemv` order, see `hac_runtime::fixed`).

pub mod eval;
mod read;
pub mod stand_in;
mod step;

pub use read::{camel, read};
pub use step::{MatRef, Op, Slice, Src, MODE_MATRICES};

use hac_runtime::controller::Limit;

/// The sizes of (2.4) and (3.1)-(3.20), and where each block lies in `z` and `w`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sizes {
    /// Augmented inner state x = [x_p; x_e].
    pub n: usize,
    /// Inputs u.
    pub m: usize,
    /// Inner measured outputs incl. the integrators, y = [y_p; x_e].
    pub pp: usize,
    /// Measured plant outputs y_p.
    pub l: usize,
    /// Inner regulated outputs z_p.
    pub n_e: usize,
    /// Outer states x_g.
    pub n_g: usize,
    /// Outer measured outputs y_g.
    pub p_g: usize,
    /// Outer regulated outputs (forward-loop integrators x_fm).
    pub n_f: usize,
    /// Withheld command h = u_cmd - u carried by `w` (0 or M).
    pub n_h: usize,
    /// Length of xbar_m = [x_m; x_gm; x_fm].
    pub nbar: usize,
    /// Length of z.
    pub ns: usize,
    /// Length of w.
    pub nq: usize,
    /// Length of zeta = [z; w].
    pub nt: usize,
    /// Length of the `command` argument: max(n_f, n_e).
    pub nc: usize,
    /// Offsets of x_m, x_gm, x_fm and x_e in z.
    pub xm: usize,
    pub xgm: usize,
    pub xfm: usize,
    pub xe: usize,
}

impl Sizes {
    /// The runtime's `Layout` of `z` and `w`, stated once for every target.
    pub fn of(dims: hac_runtime::controller::Dims) -> Sizes {
        let hac_runtime::controller::Dims {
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
            nt: ns + nq,
            nc: n_f.max(n_e),
            xm: 0,
            xgm: n,
            xfm: n + n_g,
            xe: n + n_g + n_f,
        }
    }

    /// The value of a named dimension (the names [`Dim::Named`] uses).
    pub fn named(&self) -> [(&'static str, usize, &'static str); 13] {
        [
            ("N", self.n, "Augmented inner state x = [x_p; x_e]."),
            ("M", self.m, "Inputs u."),
            (
                "P",
                self.pp,
                "Inner measured outputs incl. the integrators, y = [y_p; x_e].",
            ),
            ("L", self.l, "Measured plant outputs y_p."),
            (
                "NE",
                self.n_e,
                "Inner regulated outputs z_p (integrators x_e).",
            ),
            ("NG", self.n_g, "Outer states x_g (0 without outer loop)."),
            ("PG", self.p_g, "Outer measured outputs y_g."),
            (
                "NF",
                self.n_f,
                "Outer regulated outputs = forward-loop integrators x_fm.",
            ),
            ("NBAR", self.nbar, "Length of xbar_m = [x_m; x_gm; x_fm]."),
            (
                "NS",
                self.ns,
                "Controller state z = [x_m; x_gm; x_fm; x_e].",
            ),
            (
                "NQ",
                self.nq,
                "Held input w = [y_p; z_p; y_g; c_g; c_r; h].",
            ),
            ("NT", self.nt, "zeta = [z; w]."),
            (
                "NC",
                self.nc,
                "Length of the `command` argument of `step`: max(NF, NE).",
            ),
        ]
    }
}

/// One dimension of a constant: one of the module's named sizes, or a plain number.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dim {
    /// `N`, `NS`, ... with its value.
    Named(&'static str, usize),
    /// A size that has no name of its own (`N * N` for Gamma's flattened basis).
    Lit(usize),
}

impl Dim {
    pub fn value(self) -> usize {
        match self {
            Dim::Named(_, v) | Dim::Lit(v) => v,
        }
    }
}

/// How a constant is laid out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    Scalar,
    Vector(Dim),
    /// Rows x columns, stored row-major.
    Matrix(Dim, Dim),
}

impl Shape {
    pub fn len(self) -> usize {
        match self {
            Shape::Scalar => 1,
            Shape::Vector(d) => d.value(),
            Shape::Matrix(r, c) => r.value() * c.value(),
        }
    }
    pub fn is_empty(self) -> bool {
        self.len() == 0
    }
}

/// A named constant of the law, its data row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Const {
    /// Upper-case name, the same in every target (prefixed where a target needs it).
    pub name: String,
    /// What it is, with the thesis's equation (one sentence; rendered as a doc comment).
    pub doc: String,
    pub shape: Shape,
    pub data: Vec<f64>,
}

/// One spec limiter (Sec. 3.6): its gains' constant names and its ramps.
#[derive(Clone, Debug, PartialEq)]
pub struct LimiterLaw {
    /// The spec's name.
    pub name: String,
    /// The name in CamelCase (Rust's enum variant).
    pub camel: String,
    /// K_lim (NE x NBAR) and k_r (NE x NE).
    pub k_lim: String,
    pub k_r: String,
    /// The ramps `gamma_i(|z[index]|)`, folded with `max` in this order.
    pub limits: Vec<Limit>,
}

/// The measured inputs a step takes, in argument order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Input {
    YP,
    ZP,
    YG,
    Command,
}

impl Input {
    /// The name in error messages and signatures (`y_p`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Input::YP => "y_p",
            Input::ZP => "z_p",
            Input::YG => "y_g",
            Input::Command => "command",
        }
    }
    /// The measurements, which sensor ranges can bound.
    pub const MEASURED: [Input; 3] = [Input::YP, Input::ZP, Input::YG];
}

/// A sensor range on one measured input (the spec's `sensor` blocks).
#[derive(Clone, Debug, PartialEq)]
pub struct SensorLaw {
    pub input: Input,
    /// Constants with the lower and upper bounds.
    pub min: String,
    pub max: String,
}

/// How Theta is updated over a sample (2.57).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Update {
    /// Theta - (Gamma x_avg) s^T, all of it.
    Plain,
    /// Behind the robust switch, column by column: a column whose input is limited is frozen
    /// (`freeze`), the smooth projection and the ball safeguard keep it within its radius
    /// (`projection`); with the switch off, the plain update.
    Columns { freeze: bool, projection: bool },
}

/// A subsystem's control law, ready to be rendered.
#[derive(Clone, Debug)]
pub struct Law {
    pub subsystem: String,
    pub sizes: Sizes,
    /// Sample period (s).
    pub dt: f64,
    pub has_outer: bool,
    /// Every constant, in the order a target declares them.
    pub consts: Vec<Const>,
    pub limiters: Vec<LimiterLaw>,
    pub sensors: Vec<SensorLaw>,
    /// The output limiter is present (`U_MIN`, `U_MAX`, `U_RATE_STEP`).
    pub output_limit: bool,
    pub update: Update,
    /// The state and Theta carry the rounding error of their last update (`z_lo`, [`Op::Add`]
    /// with `compensated`; `theta_lo`, [`Op::ThetaUpdate`]), and wide products read the state
    /// as `z + z_lo`: the delta form for a lower precision.
    pub carry: bool,
    /// The operations of one step, in order.
    pub step: Vec<Op>,
}

impl Law {
    /// The constant named `name` (every name an op uses is one of them; see [`read`]).
    pub fn constant(&self, name: &str) -> Option<&Const> {
        self.consts.iter().find(|c| c.name == name)
    }

    /// The mode matrices this law has, in [`MODE_MATRICES`] order.
    pub fn mode_matrices(&self) -> Vec<&'static str> {
        MODE_MATRICES
            .into_iter()
            .filter(|b| self.constant(&format!("{b}_OPEN")).is_some())
            .collect()
    }

    /// The same law in delta form, for a lower precision: `z_next = z + ((Phi - I) z + G w)`
    /// instead of `Phi z + G w`. At 1 kHz, Phi is the identity to within 1e-3, and rounded to
    /// `f32` its diagonal keeps only about 4 significant digits of `Phi - I`: the reference
    /// model's poles move by up to 6e-8 / dt = 6e-5 1/s. `Phi - I` is formed in `f64`, where it
    /// is exact (Sterbenz: the diagonal lies in [0.5, 2]), and keeps all of its digits in
    /// `f32`. In `f64` the two forms differ only by rounding, so the `f64` targets keep the
    /// runtime's form (and its bits).
    ///
    /// The state's update is compensated (Kahan): `z + dz` rounds away the low digits of `dz`
    /// when `z` is much larger (an altitude reference of 1000 ft moving by 1e-3 ft per sample
    /// keeps 4 digits of its increment in `f32`), so the error of each sum is carried in `z_lo`
    /// and added to the next increment; the sum then keeps about twice the digits.
    ///
    /// The increment itself is accumulated in `f64` (`wide`) on `PHI_DELTA` and `G` kept in
    /// `f64`, reading the state with its carry: its terms cancel (the reference model's `L C z`
    /// against `L y`), and in `f32` sums the rounding of the large terms is all that is left of
    /// it. Measured on the GHV's 60 s climb (adaptation off, through the engine): `u` strays
    /// from the `f64` flight by 1.4e-2 of its range with `f32` sums, 7.9e-4 as shipped.
    ///
    /// Theta carries its rounding error too: with Gamma at 1e9-1e10 (the GHV) the adaptive
    /// turn follows the rounding of Theta's storage (the `f64` law with Theta rounded to `f32`
    /// after every step strays by 1.0e-3; with the carry the `f32` law by 3.6e-5). The
    /// adaptation's error integral is kept wide too (`widen_error_integral`).
    pub fn delta_form(mut self) -> Result<Law, String> {
        let ns = self.sizes.ns;
        for suffix in ["OPEN", "CLOSED"] {
            let name = format!("PHI_{suffix}");
            let Some(at) = self.consts.iter().position(|c| c.name == name) else {
                continue;
            };
            let phi = self.consts.remove(at);
            let mut data = phi.data.clone();
            for i in 0..ns {
                data[i * ns + i] -= 1.0;
            }
            self.consts.insert(
                at,
                Const {
                    name: format!("PHI_DELTA_{suffix}"),
                    doc: format!(
                        "Phi - I, outer loop {} (the delta form of Phi).",
                        suffix.to_lowercase()
                    ),
                    shape: phi.shape,
                    data,
                },
            );
        }
        let mut step = Vec::new();
        for op in self.step {
            match op {
                Op::MatVec2 {
                    dst: "z_next",
                    a: MatRef::Mode("PHI"),
                    x: Src::State,
                    b,
                    y,
                    ..
                } => {
                    step.push(Op::MatVec2 {
                        dst: "z_delta",
                        a: MatRef::Mode("PHI_DELTA"),
                        x: Src::State,
                        b,
                        y,
                        wide: true,
                    });
                    step.push(Op::Add {
                        dst: "z_next",
                        a: Src::State,
                        b: Src::Local("z_delta"),
                        len: ns,
                        compensated: true,
                    });
                }
                other => step.push(other),
            }
        }
        self.step = step;
        self.carry = true;
        self.widen_error_integral()?;
        self.check()?;
        Ok(self)
    }

    /// The adaptation's error integral `int e_y = EY_W_Z z + EY_W_W w` accumulated in `f64` on
    /// its maps kept in `f64`: `e_y = y - C x_m` is the small difference of large terms, and so
    /// is its integral. With the maps rounded to `f32` entry by entry, the rounding of the
    /// large terms (6e-8 of them) is no longer cancelled by the rounding of their partners, and
    /// the adaptation (Gamma up to 1e10 on the GHV) integrates the residue as if it were
    /// tracking error. Measured on the GHV's roll-limited turn (`f64` arithmetic, only the
    /// lateral loop's map on `w` rounded to `f32`, when it was still `W_w` before `E_Y`): the
    /// rudder strays by 0.22 of its range; the adaptive turn by 2.4e-3 with the map and its sums
    /// in `f32`. Costs `P (NS + NQ)` multiply-adds in `double`.
    fn widen_error_integral(&mut self) -> Result<(), String> {
        let mut found = false;
        for op in &mut self.step {
            let Op::Adaptation(inner) = op else { continue };
            for op in inner {
                if let Op::MatVec2 {
                    dst: "int_ey",
                    wide,
                    ..
                } = op
                {
                    *wide = true;
                    found = true;
                }
            }
        }
        if found {
            Ok(())
        } else {
            Err("the step has no error integral `int_ey`".into())
        }
    }

    /// Constant `name` is kept in `f64` in every precision: it is read only by products
    /// accumulated in `f64` ([`Op::MatVec2`] `wide`), whose accuracy it would otherwise bound
    /// (the state increment's `PHI_DELTA` and `G`, the error integral's `EY_W_Z` and `EY_W_W`).
    pub fn is_wide(&self, name: &str) -> bool {
        read_by(&self.step, true, name)
    }

    /// Every constant an op names exists with a shape the op can use: checked once here so a
    /// renderer may index without checking (a mismatch is a bug in the reader, reported with
    /// the names).
    pub fn check(&self) -> Result<(), String> {
        let mut names: Vec<&str> = self.consts.iter().map(|c| c.name.as_str()).collect();
        names.sort_unstable();
        if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
            return Err(format!("constant `{}` declared twice", w[0]));
        }
        for c in &self.consts {
            if c.shape.len() != c.data.len() {
                return Err(format!(
                    "constant `{}` has {} entries, its shape {}",
                    c.name,
                    c.data.len(),
                    c.shape.len()
                ));
            }
        }
        if let Some(c) = self
            .consts
            .iter()
            .find(|c| self.is_wide(&c.name) && read_by(&self.step, false, &c.name))
        {
            return Err(format!(
                "constant `{}` is read by products in both precisions",
                c.name
            ));
        }
        step::check(self)
    }
}

/// Some op of `ops` reads matrix `name` in a product accumulated in `f64` (`wide`) or in the
/// law's precision (not `wide`); a mode's matrix `B` is read as `B_OPEN` and `B_CLOSED`.
fn read_by(ops: &[Op], wide: bool, name: &str) -> bool {
    let names = |m: &MatRef| match m {
        MatRef::Const(n) => n == name,
        MatRef::Mode(b) => name
            .strip_prefix(b)
            .is_some_and(|rest| rest == "_OPEN" || rest == "_CLOSED"),
    };
    ops.iter().any(|op| match op {
        Op::MatVec2 { a, b, wide: w, .. } => *w == wide && (names(a) || names(b)),
        Op::MatVec { a, .. } => !wide && names(a),
        Op::Adaptation(inner) => read_by(inner, wide, name),
        _ => false,
    })
}
