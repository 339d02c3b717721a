//! The operations of one controller step, in the runtime's order (`Controller::step` in
//! `hac_runtime::controller`), and the check that they fit the law's constants.
//!
//! Vectors are named: `z` (the state), the step's inputs, and locals that an op defines before
//! any later op reads them (`zeta`, `w`, `e_y`, ...). Every local is written once. Matrices are
//! constants of the law, or a mode's matrix ([`MatRef::Mode`]) chosen by the last
//! [`Op::SelectMode`].

use super::{Input, Law, Sizes, Update};

/// Where a vector comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Src {
    /// The controller's state z (before the step).
    State,
    /// An argument of the step.
    Input(Input),
    /// A local defined by an earlier op.
    Local(&'static str),
}

/// `len` entries of `src` from `start`, each multiplied by the sample period when `times_dt`
/// (the exact integral of the held input over the sample, `w dt`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Slice {
    pub src: Src,
    pub start: usize,
    pub len: usize,
    pub times_dt: bool,
}

impl Slice {
    pub fn of(src: Src, start: usize, len: usize) -> Slice {
        Slice {
            src,
            start,
            len,
            times_dt: false,
        }
    }
}

/// A matrix operand.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum MatRef {
    /// A constant of the law.
    Const(String),
    /// The current mode's matrix: `PHI` is `PHI_CLOSED` with the outer loop closed and
    /// `PHI_OPEN` otherwise (only `PHI_OPEN` without an outer loop).
    Mode(&'static str),
}

/// The mode matrices, in the order [`Op::SelectMode`] binds those a law has
/// ([`Law::mode_matrices`]): `PHI_DELTA` (Phi - I) only in the delta form ([`Law::delta_form`]),
/// which has no `PHI`.
pub const MODE_MATRICES: [&str; 7] = [
    "PHI",
    "PHI_DELTA",
    "G",
    "EY_W_Z",
    "EY_W_W",
    "R_MAP",
    "ZC_MAP",
];

/// One operation of the step.
#[derive(Clone, Debug, PartialEq)]
pub enum Op {
    /// Refuse the step, state untouched: the first non-finite entry of `y_p`, `z_p`, `y_g`,
    /// the used part of `command` (NF entries with the outer loop closed, else NE), in this
    /// order; then the first beyond `MAGNITUDE_LIMIT` (1e150) in the same order; then the first
    /// outside its sensor range ([`Law::sensors`]).
    CheckInputs,
    /// `gamma = 0`, `c_g = 0`, and `c_r = 0` with an outer loop, else `c_r = command[..NE]`.
    InitCommands,
    /// Outer loop closed (only emitted with an outer loop): `xbar = z[..NBAR]`; with a limiter
    /// selected, `gamma = max(0, ramp_1, ...)` over its ramps in order,
    /// `v = (K_lim xbar) * gamma` (3.92), `c_r = k_r v` (3.91); `c_g_i = (1 - gamma)
    /// command_i + v_i` (3.94)-(3.96), with `v = 0` without a limiter. Open: `c_r =
    /// command[..NE]`.
    OuterCommands,
    /// `x_m = z[XM..XM + N]`; `u_cmd_j = sum_i (K_x[i][j] + Theta[i][j]) x_m[i]`, summed over
    /// `i` in order from 0 (2.9).
    ControlLaw,
    /// `u_j = limit_input(u_cmd_j, u_prev_j, U_MIN_j, U_MAX_j, U_RATE_STEP_j)` with the output
    /// limiter ([`Law::output_limit`]), else `u = u_cmd`.
    OutputLimit,
    /// `h = u_cmd - u` with the robust switch on, else 0 (only with N_H > 0).
    Hedge,
    /// `dst = [parts...]`.
    Gather {
        dst: &'static str,
        parts: Vec<Slice>,
    },
    /// Bind the current mode's matrices ([`Law::mode_matrices`]).
    SelectMode,
    /// `dst_i = a_i + b_i` for `i < len` (the delta form's `z_next = z + dz`). With
    /// `compensated` (only `a` = the state), Kahan's: `d = b_i + z_lo_i`, `s = a_i + d`,
    /// `z_lo_next_i = d - (s - a_i)`, `dst_i = s`; `z_lo_next` is committed with the state.
    Add {
        dst: &'static str,
        a: Src,
        b: Src,
        len: usize,
        compensated: bool,
    },
    /// `dst = a x`, `dst_i = sum_j a_ij x_j` from 0 in `j` order.
    MatVec {
        dst: &'static str,
        a: MatRef,
        x: Src,
    },
    /// `dst = a x + b y`: both products as in [`Op::MatVec`], then their sum; `wide`: the
    /// matrices kept in `f64` ([`super::Law::is_wide`]), the operands widened (the state as
    /// `z + z_lo` with the law's carry), both products accumulated in `f64` and their sum
    /// rounded once (`hac_runtime::fixed::mat_vec2_wide`).
    MatVec2 {
        dst: &'static str,
        a: MatRef,
        x: Src,
        b: MatRef,
        y: Src,
        wide: bool,
    },
    /// The output `z_g,cmd`: `c_g` with the outer loop closed, absent otherwise.
    OuterCommandOut,
    /// `theta_next = Theta`; with adaptation on, these ops (which update `theta_next`).
    Adaptation(Vec<Op>),
    /// `x_avg_i = (x_m_i + z_next[XM + i]) * 0.5`, the trapezoidal x_m over the sample.
    Trapezoid,
    /// `s_j = s_j * SIGN_LAMBDA_j`.
    SignLambda,
    /// Theta's increment (2.57) as [`Law::update`] says: `gx = GAMMA x_avg`, then
    /// `theta_next[i][j] -= gx_i s_j` (plain), or per column `j` (robust switch on): skip it
    /// when frozen and `u_j != u_cmd_j`, `delta_i = -(gx_i s_j)`, the smooth projection of
    /// `delta` at `theta_j` with `Gamma theta_j`, `col = theta_j + delta`, the ball safeguard.
    /// With the law's carry every sum `theta + delta` is `hac_runtime::fixed::kahan_add` with
    /// the entry's `theta_lo` (`theta_lo_next`, committed with Theta), and a column the
    /// safeguard moved carries zero.
    ThetaUpdate,
    /// Refuse the step (`StateNonFinite`) when `z_next` or `theta_next` leaves the magnitude
    /// limit or `u`, `u_cmd` is not finite; else store them, `u_prev = u`, and return the
    /// outputs `u, u_cmd, r, z_p_cmd, z_g_cmd, gamma, e_y`.
    Commit,
}

/// The runtime's step as ops, for a law of these sizes.
pub(super) fn ops(sz: &Sizes, has_outer: bool) -> Vec<Op> {
    use Src::{Input as In, Local, State};
    let k = |name: &str| MatRef::Const(name.to_string());
    let mut out = vec![Op::CheckInputs, Op::InitCommands];
    if has_outer {
        out.push(Op::OuterCommands);
    }
    out.extend([Op::ControlLaw, Op::OutputLimit]);
    if sz.n_h > 0 {
        out.push(Op::Hedge);
    }
    // zeta = [z; y_p; z_p; y_g; c_g; c_r; h]
    let mut zeta = vec![
        Slice::of(State, 0, sz.ns),
        Slice::of(In(Input::YP), 0, sz.l),
        Slice::of(In(Input::ZP), 0, sz.n_e),
        Slice::of(In(Input::YG), 0, sz.p_g),
        Slice::of(Local("c_g"), 0, sz.n_f),
        Slice::of(Local("c_r"), 0, sz.n_e),
    ];
    if sz.n_h > 0 {
        zeta.push(Slice::of(Local("hedge"), 0, sz.n_h));
    }
    out.extend([
        Op::Gather {
            dst: "zeta",
            parts: zeta,
        },
        Op::SelectMode,
        Op::MatVec {
            dst: "e_y",
            a: k("E_Y_MAP"),
            x: Local("zeta"),
        },
        Op::MatVec {
            dst: "r",
            a: MatRef::Mode("R_MAP"),
            x: Local("zeta"),
        },
        Op::MatVec {
            dst: "z_p_cmd",
            a: MatRef::Mode("ZC_MAP"),
            x: Local("zeta"),
        },
        Op::OuterCommandOut,
        Op::Gather {
            dst: "w",
            parts: vec![Slice::of(Local("zeta"), sz.ns, sz.nq)],
        },
        // z_{k+1} = Phi z_k + G w_k
        Op::MatVec2 {
            dst: "z_next",
            a: MatRef::Mode("PHI"),
            x: State,
            b: MatRef::Mode("G"),
            y: Local("w"),
            wide: false,
        },
    ]);
    let adaptation = vec![
        // int e_y = EY_W_Z z + EY_W_W w (the runtime's fused error integral)
        Op::MatVec2 {
            dst: "int_ey",
            a: MatRef::Mode("EY_W_Z"),
            x: State,
            b: MatRef::Mode("EY_W_W"),
            y: Local("w"),
            wide: false,
        },
        Op::Trapezoid,
        Op::MatVec {
            dst: "s",
            a: k("S_1"),
            x: Local("int_ey"),
        },
        Op::SignLambda,
        Op::ThetaUpdate,
    ];
    out.extend([Op::Adaptation(adaptation), Op::Commit]);
    out
}

/// Locals the fixed ops define, with their lengths.
fn fixed_locals(op: &Op, sz: &Sizes) -> Vec<(&'static str, usize)> {
    match op {
        Op::InitCommands => vec![("c_g", sz.n_f), ("c_r", sz.n_e)],
        Op::ControlLaw => vec![("x_m", sz.n), ("u_cmd", sz.m)],
        Op::OutputLimit => vec![("u", sz.m)],
        Op::Hedge => vec![("hedge", sz.n_h)],
        Op::Trapezoid => vec![("x_avg", sz.n)],
        _ => vec![],
    }
}

/// The ops fit the constants: every matrix exists with the rows of its result and the columns
/// of its operand, every local is defined once before it is read, every slice lies within its
/// source, and what the fixed ops read is there.
pub(super) fn check(law: &Law) -> Result<(), String> {
    let sz = &law.sizes;
    let mut locals: Vec<(&'static str, usize)> = Vec::new();
    walk(law, &law.step, &mut locals)?;
    for (need, len) in [
        ("e_y", sz.pp),
        ("r", sz.n_e),
        ("z_p_cmd", sz.n_e),
        ("z_next", sz.ns),
    ] {
        if !locals.contains(&(need, len)) {
            return Err(format!("the step never defines `{need}` ({len} entries)"));
        }
    }
    if law.output_limit {
        for c in ["U_MIN", "U_MAX", "U_RATE_STEP"] {
            law.constant(c)
                .ok_or_else(|| format!("output limiter without `{c}`"))?;
        }
    }
    if let Update::Columns {
        projection: true, ..
    } = law.update
    {
        for c in [
            "PROJECTION_RADIUS",
            "PROJECTION_TOLERANCE",
            "GAMMA_BASIS",
            "GAMMA_EIGENVALUES",
        ] {
            law.constant(c)
                .ok_or_else(|| format!("projection without `{c}`"))?;
        }
    }
    Ok(())
}

fn walk(law: &Law, ops: &[Op], locals: &mut Vec<(&'static str, usize)>) -> Result<(), String> {
    let sz = &law.sizes;
    let len_of = |locals: &[(&'static str, usize)], s: Src| -> Result<usize, String> {
        Ok(match s {
            Src::State => sz.ns,
            Src::Input(Input::YP) => sz.l,
            Src::Input(Input::ZP) => sz.n_e,
            Src::Input(Input::YG) => sz.p_g,
            Src::Input(Input::Command) => sz.nc,
            Src::Local(name) => locals
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(_, l)| *l)
                .ok_or_else(|| format!("`{name}` is read before it is defined"))?,
        })
    };
    let mat = |a: &MatRef| -> Result<(usize, usize), String> {
        let names: Vec<String> = match a {
            MatRef::Const(n) => vec![n.clone()],
            MatRef::Mode(base) => {
                let mut v = vec![format!("{base}_OPEN")];
                if law.has_outer {
                    v.push(format!("{base}_CLOSED"));
                }
                v
            }
        };
        let mut shape = None;
        for n in names {
            let c = law
                .constant(&n)
                .ok_or_else(|| format!("matrix `{n}` is not a constant of the law"))?;
            let rc = match c.shape {
                super::Shape::Matrix(r, c) => (r.value(), c.value()),
                _ => return Err(format!("`{n}` is not a matrix")),
            };
            if shape.is_some_and(|s| s != rc) {
                return Err(format!("the modes' `{n}` differ in shape"));
            }
            shape = Some(rc);
        }
        shape.ok_or_else(|| "no matrix".to_string())
    };
    let define = |locals: &mut Vec<(&'static str, usize)>, name: &'static str, len| {
        if locals.iter().any(|(n, _)| *n == name) {
            return Err(format!("`{name}` is defined twice"));
        }
        locals.push((name, len));
        Ok(())
    };
    for op in ops {
        match op {
            Op::Gather { dst, parts } => {
                let mut len = 0;
                for p in parts {
                    let have = len_of(locals, p.src)?;
                    if p.start + p.len > have {
                        return Err(format!(
                            "`{dst}` reads {}..{} of a vector of {have}",
                            p.start,
                            p.start + p.len
                        ));
                    }
                    len += p.len;
                }
                define(locals, dst, len)?;
            }
            Op::MatVec { dst, a, x } => {
                let (r, c) = mat(a)?;
                let xl = len_of(locals, *x)?;
                if c != xl {
                    return Err(format!("`{dst}`: {a:?} has {c} columns, its operand {xl}"));
                }
                define(locals, dst, r)?;
            }
            Op::MatVec2 {
                dst, a, x, b, y, ..
            } => {
                let (ra, ca) = mat(a)?;
                let (rb, cb) = mat(b)?;
                let (xl, yl) = (len_of(locals, *x)?, len_of(locals, *y)?);
                if ca != xl || cb != yl || ra != rb {
                    return Err(format!(
                        "`{dst}`: {a:?} {ra}x{ca} times {xl}, {b:?} {rb}x{cb} times {yl}"
                    ));
                }
                define(locals, dst, ra)?;
            }
            Op::Adaptation(inner) => walk(law, inner, locals)?,
            Op::SelectMode => {
                for base in law.mode_matrices() {
                    mat(&MatRef::Mode(base))?;
                }
            }
            Op::Add {
                dst,
                a,
                b,
                len,
                compensated,
            } => {
                let (la, lb) = (len_of(locals, *a)?, len_of(locals, *b)?);
                if la != *len || lb != *len {
                    return Err(format!("`{dst}`: adds {la} entries to {lb}, not {len}"));
                }
                if *compensated && (*a != Src::State || !law.carry) {
                    return Err(format!(
                        "`{dst}`: a compensated sum needs the state's carry"
                    ));
                }
                define(locals, dst, *len)?;
                if *compensated {
                    define(locals, "z_lo_next", *len)?;
                }
            }
            other => {
                for (name, len) in fixed_locals(other, sz) {
                    define(locals, name, len)?;
                }
            }
        }
    }
    Ok(())
}
