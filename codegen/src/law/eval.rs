//! A [`Law`] executed directly, in any [`Real`]: the renderers' operations, op by op, on
//! vectors, through the same `hac_runtime::fixed` helpers. It exists so that `hac gen` can fly
//! a law in `f32` before it writes an `f32` target, and say by how much it deviates from the
//! `f64` runtime instead of emitting it silently (`emit::precision`). Tested to compute the generated
//! `f32` controller's numbers bit for bit (`codegen/macros/tests/equivalence.rs`).

use std::collections::HashMap;

use hac_runtime::fixed::{self as hf, Real};

use super::{Input, Law, MatRef, Op, Src, Update};

/// Why a step was refused (the generated controllers' `StepError`, without the names).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refused {
    NonFinite,
    OutOfRange,
    Sensor,
    StateNonFinite,
}

/// The signals of a step.
#[derive(Clone, Debug, PartialEq)]
pub struct Signals<T> {
    pub u: Vec<T>,
    pub u_cmd: Vec<T>,
    pub r: Vec<T>,
    pub z_p_cmd: Vec<T>,
    pub z_g_cmd: Option<Vec<T>>,
    pub gamma: T,
    pub e_y: Vec<T>,
}

/// A law's controller, executing its ops.
pub struct Eval<'a, T: Real> {
    law: &'a Law,
    consts: HashMap<&'a str, Vec<T>>,
    /// The constants kept in `f64` in every precision ([`Law::is_wide`]).
    wide: HashMap<&'a str, &'a [f64]>,
    pub z: Vec<T>,
    z_lo: Vec<T>,
    /// Theta, N x M row-major.
    pub theta: Vec<T>,
    theta_lo: Vec<T>,
    u_prev: Vec<T>,
    pub adaptation: bool,
    pub robust: bool,
    /// The index of the selected limiter in `law.limiters`.
    pub limiter: Option<usize>,
    pub outer_on: bool,
}

/// The step's working vectors, by name.
struct Frame<'s, T> {
    input: [&'s [T]; 4],
    locals: HashMap<&'static str, Vec<T>>,
    closed: bool,
    gamma: T,
}

impl<'a, T: Real> Eval<'a, T> {
    /// A zero controller of `law`, its constants rounded to `T`; adaptation and the robust
    /// additions on, the outer loop closed where present, no limiter (the generated
    /// controllers' `new`).
    pub fn new(law: &'a Law) -> Self {
        let wide = law
            .consts
            .iter()
            .filter(|c| law.is_wide(&c.name))
            .map(|c| (c.name.as_str(), c.data.as_slice()))
            .collect();
        let consts = law
            .consts
            .iter()
            .filter(|c| !law.is_wide(&c.name))
            .map(|c| {
                (
                    c.name.as_str(),
                    c.data.iter().map(|v| T::from_f64(*v)).collect(),
                )
            })
            .collect();
        let sz = &law.sizes;
        Eval {
            law,
            consts,
            wide,
            z: vec![T::ZERO; sz.ns],
            z_lo: vec![T::ZERO; sz.ns],
            theta: vec![T::ZERO; sz.n * sz.m],
            theta_lo: vec![T::ZERO; sz.n * sz.m],
            u_prev: vec![T::ZERO; sz.m],
            adaptation: true,
            robust: true,
            limiter: None,
            outer_on: law.has_outer,
        }
    }

    fn k(&self, name: &str) -> &[T] {
        &self.consts[name]
    }

    /// The law this controller executes.
    pub fn law(&self) -> &'a Law {
        self.law
    }

    /// Where a step refuses `input` (`[y_p, z_p, y_g, command]`), as the input's position in
    /// that list and the entry: the first entry not finite, else the first beyond the
    /// magnitude limit, else the first measurement outside its sensor range ([`Refused`]'s
    /// order of checks; the command is checked in full).
    pub fn refused_at(&self, input: [&[T]; 4]) -> Option<(usize, usize)> {
        let first = |bad: fn(T) -> bool| {
            input
                .iter()
                .enumerate()
                .find_map(|(i, v)| v.iter().position(|x| bad(*x)).map(|k| (i, k)))
        };
        first(|x| !x.is_finite())
            .or_else(|| first(|x| !x.within_limit()))
            .or_else(|| {
                self.law.sensors.iter().find_map(|s| {
                    let i = input_index(s.input);
                    hf::first_outside(input[i], self.k(&s.min), self.k(&s.max)).map(|k| (i, k))
                })
            })
    }

    /// One step; `command` has NC entries.
    pub fn step(
        &mut self,
        y_p: &[T],
        z_p: &[T],
        y_g: &[T],
        command: &[T],
    ) -> Result<Signals<T>, Refused> {
        let mut f = Frame {
            input: [y_p, z_p, y_g, command],
            locals: HashMap::new(),
            closed: self.law.has_outer && self.outer_on,
            gamma: T::ZERO,
        };
        let law = self.law;
        self.ops(&law.step, &mut f)
            .map(|s| s.expect("the step ends with Commit"))
    }

    fn src<'f>(&'f self, f: &'f Frame<T>, s: Src) -> &'f [T] {
        match s {
            Src::State => &self.z,
            Src::Input(i) => f.input[input_index(i)],
            Src::Local(n) => &f.locals[n],
        }
    }

    /// A vector as a wide product reads it, in `f64`: the state with its carry (`z + z_lo`,
    /// the compensated sum's value), anything else as it is.
    fn wide_src(&self, f: &Frame<T>, s: Src) -> Vec<f64> {
        match s {
            Src::State if self.law.carry => self
                .z
                .iter()
                .zip(&self.z_lo)
                .map(|(h, l)| h.to_f64() + l.to_f64())
                .collect(),
            _ => self.src(f, s).iter().map(|v| v.to_f64()).collect(),
        }
    }

    fn mat(&self, f: &Frame<T>, a: &MatRef) -> (&[T], usize) {
        let name = mat_name(f, a);
        (self.k(&name), self.cols(&name))
    }

    /// A matrix kept in `f64` ([`Law::is_wide`]).
    fn wide_mat(&self, f: &Frame<T>, a: &MatRef) -> (&[f64], usize) {
        let name = mat_name(f, a);
        (self.wide[name.as_str()], self.cols(&name))
    }

    fn cols(&self, name: &str) -> usize {
        match self.law.constant(name).map(|c| c.shape) {
            Some(super::Shape::Matrix(_, c)) => c.value(),
            _ => 0,
        }
    }

    fn ops(&mut self, list: &[Op], f: &mut Frame<T>) -> Result<Option<Signals<T>>, Refused> {
        let sz = self.law.sizes;
        for o in list {
            match o {
                Op::CheckInputs => self.check_inputs(f)?,
                Op::InitCommands => {
                    f.gamma = T::ZERO;
                    f.locals.insert("c_g", vec![T::ZERO; sz.n_f]);
                    let c_r = if self.law.has_outer {
                        vec![T::ZERO; sz.n_e]
                    } else {
                        f.input[3][..sz.n_e].to_vec()
                    };
                    f.locals.insert("c_r", c_r);
                }
                Op::OuterCommands => {
                    if f.closed {
                        let xbar = &self.z[..sz.nbar];
                        let mut v: Option<Vec<T>> = None;
                        if let Some(li) = self.limiter {
                            let l = &self.law.limiters[li];
                            let mut gamma = f.gamma;
                            for lm in &l.limits {
                                let (a, b) = (self.cast(lm.inside), self.cast(lm.outside));
                                gamma = hf::max(gamma, hf::ramp(self.z[lm.index], a, b));
                            }
                            f.gamma = gamma;
                            let kx = mat_vec(self.k(&l.k_lim), sz.nbar, xbar);
                            let vv: Vec<T> = kx.iter().map(|k| *k * gamma).collect();
                            f.locals.insert("c_r", mat_vec(self.k(&l.k_r), sz.n_e, &vv));
                            v = Some(vv);
                        }
                        let cmd = f.input[3];
                        let c_g = (0..sz.n_f)
                            .map(|i| {
                                (T::ONE - f.gamma) * cmd[i] + v.as_ref().map_or(T::ZERO, |v| v[i])
                            })
                            .collect();
                        f.locals.insert("c_g", c_g);
                    } else {
                        f.locals.insert("c_r", f.input[3][..sz.n_e].to_vec());
                    }
                }
                Op::ControlLaw => {
                    let x_m = self.z[sz.xm..sz.xm + sz.n].to_vec();
                    let kx = self.k("K_X");
                    let mut u_cmd = vec![T::ZERO; sz.m];
                    for (i, xi) in x_m.iter().enumerate() {
                        for (j, u) in u_cmd.iter_mut().enumerate() {
                            *u += (kx[i * sz.m + j] + self.theta[i * sz.m + j]) * *xi;
                        }
                    }
                    f.locals.insert("x_m", x_m);
                    f.locals.insert("u_cmd", u_cmd);
                }
                Op::OutputLimit => {
                    let u_cmd = &f.locals["u_cmd"];
                    let u = if self.law.output_limit {
                        let (lo, hi, rate) =
                            (self.k("U_MIN"), self.k("U_MAX"), self.k("U_RATE_STEP"));
                        (0..sz.m)
                            .map(|j| {
                                hf::limit_input(u_cmd[j], self.u_prev[j], lo[j], hi[j], rate[j])
                            })
                            .collect()
                    } else {
                        u_cmd.clone()
                    };
                    f.locals.insert("u", u);
                }
                Op::Hedge => {
                    let h = (0..sz.n_h)
                        .map(|j| {
                            if self.robust {
                                f.locals["u_cmd"][j] - f.locals["u"][j]
                            } else {
                                T::ZERO
                            }
                        })
                        .collect();
                    f.locals.insert("hedge", h);
                }
                Op::Gather { dst, parts } => {
                    let dt = self.cast(self.law.dt);
                    let mut v = Vec::new();
                    for p in parts {
                        let s = self.src(f, p.src);
                        for x in &s[p.start..p.start + p.len] {
                            v.push(if p.times_dt { *x * dt } else { *x });
                        }
                    }
                    f.locals.insert(dst, v);
                }
                Op::SelectMode | Op::OuterCommandOut => {}
                Op::MatVec { dst, a, x } => {
                    let (m, cols) = self.mat(f, a);
                    let y = mat_vec(m, cols, self.src(f, *x));
                    f.locals.insert(dst, y);
                }
                Op::MatVec2 {
                    dst,
                    a,
                    x,
                    b,
                    y,
                    wide: true,
                } => {
                    let (ma, ca) = self.wide_mat(f, a);
                    let (mb, cb) = self.wide_mat(f, b);
                    let (p, q) = (
                        wide_mat_vec(ma, ca, &self.wide_src(f, *x)),
                        wide_mat_vec(mb, cb, &self.wide_src(f, *y)),
                    );
                    let out = (0..p.len().max(q.len()))
                        .map(|i| T::from_f64(p.get(i).unwrap_or(&0.0) + q.get(i).unwrap_or(&0.0)))
                        .collect();
                    f.locals.insert(dst, out);
                }
                Op::MatVec2 {
                    dst, a, x, b, y, ..
                } => {
                    let (ma, ca) = self.mat(f, a);
                    let (mb, cb) = self.mat(f, b);
                    let mut out = mat_vec(ma, ca, self.src(f, *x));
                    let bw = mat_vec(mb, cb, self.src(f, *y));
                    for (o, b) in out.iter_mut().zip(&bw) {
                        *o += *b;
                    }
                    f.locals.insert(dst, out);
                }
                Op::Add {
                    dst,
                    a,
                    b,
                    len,
                    compensated,
                } => {
                    let (va, vb) = (self.src(f, *a).to_vec(), self.src(f, *b).to_vec());
                    if *compensated {
                        let mut lo = self.z_lo.clone();
                        let mut out = vec![T::ZERO; *len];
                        for i in 0..*len {
                            out[i] = hf::kahan_add(va[i], vb[i], &mut lo[i]);
                        }
                        f.locals.insert("z_lo_next", lo);
                        f.locals.insert(dst, out);
                    } else {
                        f.locals
                            .insert(dst, va.iter().zip(&vb).map(|(x, y)| *x + *y).collect());
                    }
                }
                Op::Adaptation(inner) => {
                    f.locals.insert("theta_next", self.theta.clone());
                    if self.adaptation {
                        self.ops(inner, f)?;
                    }
                }
                Op::Trapezoid => {
                    let (x_m, z_next) = (&f.locals["x_m"], &f.locals["z_next"]);
                    let x_avg = (0..sz.n)
                        .map(|i| (x_m[i] + z_next[sz.xm + i]) * T::HALF)
                        .collect();
                    f.locals.insert("x_avg", x_avg);
                }
                Op::SignLambda => {
                    let sign = self.k("SIGN_LAMBDA").to_vec();
                    let s = f.locals.get_mut("s").expect("s before its sign");
                    for (x, g) in s.iter_mut().zip(&sign) {
                        *x = *x * *g;
                    }
                }
                Op::ThetaUpdate => self.theta_update(f),
                Op::Commit => return self.commit(f).map(Some),
            }
        }
        Ok(None)
    }

    /// A literal of the law (ramps, dt), rounded as the constants are.
    fn cast(&self, v: f64) -> T {
        T::from_f64(v)
    }

    fn check_inputs(&self, f: &Frame<T>) -> Result<(), Refused> {
        let sz = self.law.sizes;
        let used = if f.closed { sz.n_f } else { sz.n_e };
        let lens = [sz.l, sz.n_e, sz.p_g, used];
        for (inp, n) in f.input.iter().zip(lens) {
            if inp[..n].iter().any(|x| !x.is_finite()) {
                return Err(Refused::NonFinite);
            }
        }
        for (inp, n) in f.input.iter().zip(lens) {
            if inp[..n].iter().any(|x| !x.within_limit()) {
                return Err(Refused::OutOfRange);
            }
        }
        for s in &self.law.sensors {
            let v = f.input[input_index(s.input)];
            if hf::first_outside(v, self.k(&s.min), self.k(&s.max)).is_some() {
                return Err(Refused::Sensor);
            }
        }
        Ok(())
    }

    /// Theta's update ([`Op::ThetaUpdate`]); with the law's carry each entry is the
    /// compensated sum of Theta and its increment ([`hf::kahan_add`], `theta_lo`), and a
    /// column the ball safeguard moved carries nothing.
    fn theta_update(&self, f: &mut Frame<T>) {
        let sz = self.law.sizes;
        let (n, m) = (sz.n, sz.m);
        let gamma = self.k("GAMMA");
        let gx = mat_vec(gamma, n, &f.locals["x_avg"]);
        let s = f.locals["s"].clone();
        let (u, u_cmd) = (f.locals["u"].clone(), f.locals["u_cmd"].clone());
        let carry = self.law.carry;
        let mut lo = self.theta_lo.clone();
        let mut tn = f.locals.remove("theta_next").expect("theta_next");
        let add = |th: T, delta: T, lo: &mut T| {
            if carry {
                hf::kahan_add(th, delta, lo)
            } else {
                th + delta
            }
        };
        let columns = match self.law.update {
            Update::Columns { freeze, projection } if self.robust => Some((freeze, projection)),
            _ => None,
        };
        match columns {
            None => {
                for (i, gi) in gx.iter().enumerate() {
                    for (j, sj) in s.iter().enumerate() {
                        let k = i * m + j;
                        tn[k] = add(tn[k], -(*gi * *sj), &mut lo[k]);
                    }
                }
            }
            Some((freeze, projection)) => {
                for j in 0..m {
                    if freeze && u[j] != u_cmd[j] {
                        continue;
                    }
                    let mut delta: Vec<T> = (0..n).map(|i| -(gx[i] * s[j])).collect();
                    let theta_j: Vec<T> = (0..n).map(|i| self.theta[i * m + j]).collect();
                    if projection {
                        let gt = mat_vec(gamma, n, &theta_j);
                        let radius = self.k("PROJECTION_RADIUS")[j];
                        let tol = self.k("PROJECTION_TOLERANCE")[0];
                        hf::smooth_projection(&theta_j, &mut delta, &gt, radius, tol);
                    }
                    let mut col: Vec<T> = (0..n)
                        .map(|i| add(theta_j[i], delta[i], &mut lo[i * m + j]))
                        .collect();
                    let moved = projection && {
                        let mut phi = vec![T::ZERO; n];
                        hf::ball_projection(
                            &mut col,
                            self.k("PROJECTION_RADIUS")[j],
                            self.k("GAMMA_BASIS"),
                            self.k("GAMMA_EIGENVALUES"),
                            &mut phi,
                        )
                    };
                    for i in 0..n {
                        if moved {
                            lo[i * m + j] = T::ZERO;
                        }
                        tn[i * m + j] = col[i];
                    }
                }
            }
        }
        f.locals.insert("theta_next", tn);
        if carry {
            f.locals.insert("theta_lo_next", lo);
        }
    }

    fn commit(&mut self, f: &mut Frame<T>) -> Result<Signals<T>, Refused> {
        let l = &mut f.locals;
        let within = |v: &[T]| v.iter().all(|x| x.within_limit());
        let finite = |v: &[T]| v.iter().all(|x| x.is_finite());
        let carry_ok = !self.law.carry || within(&l["z_lo_next"]);
        if !within(&l["z_next"])
            || !within(&l["theta_next"])
            || !finite(&l["u"])
            || !finite(&l["u_cmd"])
            || !carry_ok
        {
            return Err(Refused::StateNonFinite);
        }
        self.z = l.remove("z_next").unwrap_or_default();
        if self.law.carry {
            self.z_lo = l.remove("z_lo_next").unwrap_or_default();
        }
        self.theta = l.remove("theta_next").unwrap_or_default();
        if let Some(lo) = l.remove("theta_lo_next") {
            self.theta_lo = lo;
        }
        let u = l.remove("u").unwrap_or_default();
        self.u_prev = u.clone();
        Ok(Signals {
            u,
            u_cmd: l.remove("u_cmd").unwrap_or_default(),
            r: l.remove("r").unwrap_or_default(),
            z_p_cmd: l.remove("z_p_cmd").unwrap_or_default(),
            z_g_cmd: f.closed.then(|| l.remove("c_g").unwrap_or_default()),
            gamma: f.gamma,
            e_y: l.remove("e_y").unwrap_or_default(),
        })
    }
}

fn input_index(i: Input) -> usize {
    match i {
        Input::YP => 0,
        Input::ZP => 1,
        Input::YG => 2,
        Input::Command => 3,
    }
}

/// The constant a matrix operand names in the frame's mode.
fn mat_name<T>(f: &Frame<T>, a: &MatRef) -> String {
    match a {
        MatRef::Const(n) => n.clone(),
        MatRef::Mode(b) if f.closed => format!("{b}_CLOSED"),
        MatRef::Mode(b) => format!("{b}_OPEN"),
    }
}

/// `f64` `a` times `x` accumulated in `f64` (`hf::mat_vec2_wide`'s sums, not yet rounded).
fn wide_mat_vec(a: &[f64], cols: usize, x: &[f64]) -> Vec<f64> {
    if cols == 0 {
        return Vec::new();
    }
    a.chunks_exact(cols)
        .map(|row| row.iter().zip(x).fold(0.0, |s, (p, q)| s + p * q))
        .collect()
}

/// `y = A x`, `A` row-major with `cols` columns: each row's `hf::dot` with `x`, summed from 0
/// in column order (`hf::mat_vec`'s order, for slices).
fn mat_vec<T: Real>(a: &[T], cols: usize, x: &[T]) -> Vec<T> {
    if cols == 0 {
        return Vec::new();
    }
    a.chunks_exact(cols).map(|row| hf::dot(row, x)).collect()
}
