//! The uncertain partitioned LTI plant (1.6) of one or several subsystems, each on its own:
//! ```text
//! x_p' = A_p x_p + B_p (Lambda u + Psi_p^T x_p) + B_gd x_g
//! x_g' = A_g x_g + B_gp x_p
//! ```
//! Nominal: Lambda = I, Psi_p = 0; [`PlantEvent::LinearUncertainty`] changes them in flight.
//!
//! `u` is the controllers' command; B_p sees what each input's [`Actuator`] makes of it (the
//! command itself when the actuator is ideal and unlimited, the default).
//!
//! The integrated state is `[x_p; x_g]` of every subsystem in spec order, then the states of
//! every actuator with dynamics (subsystem by subsystem, input by input: position, then rate).
//! The actuators come last so that the design states are the leading plant states themselves,
//! at the offsets a plant without actuators has, and a plant without actuator dynamics has
//! exactly the states (and trace columns) it always had.

use nalgebra::{DMatrix, DVector};

use super::actuator::Actuator;
use super::plant::{Plant, PlantError, PlantEvent};

/// One subsystem's partition (1.2) with its state and input names.
#[derive(Clone, Debug)]
pub struct LinearSubsystem {
    /// Subsystem name (for messages).
    pub name: String,
    /// Inner states x_p, in spec order.
    pub inner_states: Vec<String>,
    /// Outer states x_g (empty without an outer loop).
    pub outer_states: Vec<String>,
    /// Inner dynamics A_p (n_p x n_p).
    pub a_p: DMatrix<f64>,
    /// Input matrix B_p (n_p x m).
    pub b_p: DMatrix<f64>,
    /// Outer dynamics A_g (n_g x n_g).
    pub a_g: DMatrix<f64>,
    /// Inner-to-outer coupling B_gp (n_g x n_p).
    pub b_gp: DMatrix<f64>,
    /// Outer-to-inner coupling B_gd (n_p x n_g).
    pub b_gd: DMatrix<f64>,
    /// Input names, in order: they name the actuator states (`<name>.<input>.position`). Empty:
    /// the inputs are named `u0`, `u1`, ...
    pub inputs: Vec<String>,
    /// One actuator per input, in order. Empty: every input ideal and unlimited, so that a
    /// caller flying the design model as certified need not spell m unlimited actuators.
    pub actuators: Vec<Actuator>,
}

impl LinearSubsystem {
    /// Name of input `j` (for actuator state names).
    fn input_name(&self, j: usize) -> String {
        self.inputs
            .get(j)
            .cloned()
            .unwrap_or_else(|| format!("u{j}"))
    }
}

#[derive(Clone, Debug)]
struct Part {
    sys: LinearSubsystem,
    lambda: DMatrix<f64>,
    psi: DMatrix<f64>,
    x0: usize,
    u0: usize,
    /// Offset of this subsystem's first actuator state in the plant state.
    a0: usize,
}

/// The linear design model (1.6) of every subsystem of a spec.
#[derive(Clone, Debug)]
pub struct LinearPlant {
    parts: Vec<Part>,
    n: usize,
    m: usize,
}

impl LinearPlant {
    /// The nominal plant. Shapes are checked: a mismatch is an error naming the matrix.
    pub fn new(subsystems: Vec<LinearSubsystem>) -> Result<Self, PlantError> {
        let (mut n, mut m) = (0, 0);
        let mut parts = Vec::new();
        for sys in subsystems {
            let (np, ng, mi) = (sys.a_p.nrows(), sys.a_g.nrows(), sys.b_p.ncols());
            let want = [
                ("A_p", &sys.a_p, np, np),
                ("B_p", &sys.b_p, np, mi),
                ("A_g", &sys.a_g, ng, ng),
                ("B_gp", &sys.b_gp, ng, np),
                ("B_gd", &sys.b_gd, np, ng),
            ];
            for (what, mat, r, c) in want {
                if mat.shape() != (r, c) {
                    return Err(PlantError(format!(
                        "subsystem `{}`: {what} is {}x{}, expected {r}x{c}",
                        sys.name,
                        mat.nrows(),
                        mat.ncols()
                    )));
                }
            }
            if sys.inner_states.len() != np || sys.outer_states.len() != ng {
                return Err(PlantError(format!(
                    "subsystem `{}`: {} inner and {} outer state names for n_p = {np}, n_g = {ng}",
                    sys.name,
                    sys.inner_states.len(),
                    sys.outer_states.len()
                )));
            }
            if !sys.inputs.is_empty() && sys.inputs.len() != mi {
                return Err(PlantError(format!(
                    "subsystem `{}`: {} input names for m = {mi}",
                    sys.name,
                    sys.inputs.len()
                )));
            }
            if !sys.actuators.is_empty() && sys.actuators.len() != mi {
                return Err(PlantError(format!(
                    "subsystem `{}`: {} actuators for m = {mi} (give one per input, or none)",
                    sys.name,
                    sys.actuators.len()
                )));
            }
            for (j, a) in sys.actuators.iter().enumerate() {
                a.check().map_err(|e| {
                    PlantError(format!(
                        "subsystem `{}`, input `{}`: {e}",
                        sys.name,
                        sys.input_name(j)
                    ))
                })?;
            }
            parts.push(Part {
                lambda: DMatrix::identity(mi, mi),
                psi: DMatrix::zeros(np, mi),
                x0: n,
                u0: m,
                a0: 0,
                sys,
            });
            n += np + ng;
            m += mi;
        }
        for p in &mut parts {
            p.a0 = n;
            n += p
                .sys
                .actuators
                .iter()
                .map(Actuator::state_len)
                .sum::<usize>();
        }
        Ok(Self { parts, n, m })
    }

    /// Does any input see something but its command (a finite limit or dynamics)?
    pub fn has_actuators(&self) -> bool {
        self.parts
            .iter()
            .any(|p| p.sys.actuators.iter().any(Actuator::acts))
    }

    /// The position B_p sees of every input (all subsystems, concatenated like `u`) at state `x`
    /// with command `u` held: what a trace logs as the achieved input.
    pub fn actuator_positions(&self, x: &[f64], u: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.m];
        self.positions_into(x, u, &mut out);
        out
    }

    fn positions_into(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
        for p in &self.parts {
            let mi = p.sys.b_p.ncols();
            let (ui, oi) = (&u[p.u0..p.u0 + mi], &mut out[p.u0..p.u0 + mi]);
            if p.sys.actuators.is_empty() {
                oi.copy_from_slice(ui);
                continue;
            }
            let mut s = p.a0;
            for ((a, &c), o) in p.sys.actuators.iter().zip(ui).zip(oi) {
                *o = a.position(&x[s..s + a.state_len()], c);
                s += a.state_len();
            }
        }
    }

    /// Current (Lambda, Psi_p) of subsystem `sub`.
    pub fn uncertainty(&self, sub: usize) -> Option<(&DMatrix<f64>, &DMatrix<f64>)> {
        self.parts.get(sub).map(|p| (&p.lambda, &p.psi))
    }
}

impl Plant for LinearPlant {
    fn state_len(&self) -> usize {
        self.n
    }
    fn state_names(&self) -> Vec<String> {
        let mut names: Vec<String> = self
            .parts
            .iter()
            .flat_map(|p| p.sys.inner_states.iter().chain(&p.sys.outer_states))
            .cloned()
            .collect();
        for p in &self.parts {
            for (j, a) in p.sys.actuators.iter().enumerate() {
                names.extend(a.state_names(&format!("{}.{}", p.sys.name, p.sys.input_name(j))));
            }
        }
        names
    }
    fn initial_state(&self) -> Vec<f64> {
        vec![0.0; self.n]
    }
    fn input_len(&self) -> usize {
        self.m
    }
    fn derivative(&self, x: &[f64], u: &[f64], dx: &mut [f64]) {
        for p in &self.parts {
            let (np, ng, mi) = (p.sys.a_p.nrows(), p.sys.a_g.nrows(), p.sys.b_p.ncols());
            let xp = DVector::from_column_slice(&x[p.x0..p.x0 + np]);
            let xg = DVector::from_column_slice(&x[p.x0 + np..p.x0 + np + ng]);
            let uc = &u[p.u0..p.u0 + mi];
            let ui = if p.sys.actuators.is_empty() {
                DVector::from_column_slice(uc)
            } else {
                // Each input's position, and its actuator's state derivative.
                let mut s = p.a0;
                DVector::from_iterator(
                    mi,
                    p.sys.actuators.iter().zip(uc).map(|(a, &c)| {
                        let k = a.state_len();
                        a.derivative(&x[s..s + k], c, &mut dx[s..s + k]);
                        let pos = a.position(&x[s..s + k], c);
                        s += k;
                        pos
                    }),
                )
            };
            let dp = &p.sys.a_p * &xp
                + &p.sys.b_p * (&p.lambda * ui + p.psi.transpose() * &xp)
                + &p.sys.b_gd * &xg;
            let dg = &p.sys.a_g * &xg + &p.sys.b_gp * &xp;
            dx[p.x0..p.x0 + np].copy_from_slice(dp.as_slice());
            dx[p.x0 + np..p.x0 + np + ng].copy_from_slice(dg.as_slice());
        }
    }
    fn achieved_inputs(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
        self.positions_into(x, u, out);
    }
    fn design_states(&self, x: &[f64], sub: usize, x_p: &mut [f64], x_g: &mut [f64]) {
        let p = &self.parts[sub];
        let np = p.sys.a_p.nrows();
        x_p.copy_from_slice(&x[p.x0..p.x0 + np]);
        x_g.copy_from_slice(&x[p.x0 + np..p.x0 + np + x_g.len()]);
    }
    fn set_design_state(
        &self,
        x: &mut [f64],
        sub: usize,
        outer: bool,
        index: usize,
        value: f64,
    ) -> Result<(), PlantError> {
        let p = self
            .parts
            .get(sub)
            .ok_or_else(|| PlantError(format!("no subsystem {sub}")))?;
        let (np, ng) = (p.sys.a_p.nrows(), p.sys.a_g.nrows());
        let (off, len) = if outer { (np, ng) } else { (0, np) };
        if index >= len {
            return Err(PlantError(format!(
                "subsystem `{}` has no {} state {index}",
                p.sys.name,
                if outer { "outer" } else { "inner" }
            )));
        }
        x[p.x0 + off + index] = value;
        Ok(())
    }
    fn apply(&mut self, event: &PlantEvent) -> Result<(), PlantError> {
        match event {
            PlantEvent::LinearUncertainty {
                subsystem,
                lambda,
                psi_p,
            } => {
                let p = self.parts.get_mut(*subsystem).ok_or_else(|| {
                    PlantError(format!(
                        "uncertainty for subsystem {subsystem}, which does not exist"
                    ))
                })?;
                if lambda.shape() != p.lambda.shape() || psi_p.shape() != p.psi.shape() {
                    return Err(PlantError(format!(
                        "subsystem `{}`: Lambda is {}x{} and Psi_p {}x{}, expected {}x{} and {}x{}",
                        p.sys.name,
                        lambda.nrows(),
                        lambda.ncols(),
                        psi_p.nrows(),
                        psi_p.ncols(),
                        p.lambda.nrows(),
                        p.lambda.ncols(),
                        p.psi.nrows(),
                        p.psi.ncols()
                    )));
                }
                p.lambda = lambda.clone();
                p.psi = psi_p.clone();
                Ok(())
            }
            PlantEvent::Physical { .. } => Err(PlantError(
                "a physical uncertainty (surface effectiveness, CG shift, rolling moment) needs \
                 the nonlinear model (`model = nonlinear`); the linear model takes `Lambda` and \
                 `Psi_p`"
                    .into(),
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::actuator::ActuatorModel;

    /// A small deterministic generator, so that the comparisons cover arbitrary numbers.
    fn numbers(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed;
        move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 20.0
        }
    }

    fn matrix(r: usize, c: usize, next: &mut impl FnMut() -> f64) -> DMatrix<f64> {
        DMatrix::from_fn(r, c, |_, _| next())
    }

    /// Two subsystems (one with an outer loop), arbitrary matrices, the given actuators.
    fn plant(actuators: [Vec<Actuator>; 2]) -> LinearPlant {
        let mut next = numbers(7);
        let [a1, a2] = actuators;
        let one = LinearSubsystem {
            name: "lon".into(),
            inner_states: vec!["q".into(), "w".into(), "v".into()],
            outer_states: vec!["theta".into(), "h".into()],
            a_p: matrix(3, 3, &mut next),
            b_p: matrix(3, 2, &mut next),
            a_g: matrix(2, 2, &mut next),
            b_gp: matrix(2, 3, &mut next),
            b_gd: matrix(3, 2, &mut next),
            inputs: vec!["elevator".into(), "throttle".into()],
            actuators: a1,
        };
        let two = LinearSubsystem {
            name: "lat".into(),
            inner_states: vec!["p".into(), "r".into()],
            outer_states: vec![],
            a_p: matrix(2, 2, &mut next),
            b_p: matrix(2, 2, &mut next),
            a_g: DMatrix::zeros(0, 0),
            b_gp: DMatrix::zeros(0, 2),
            b_gd: DMatrix::zeros(2, 0),
            inputs: vec![],
            actuators: a2,
        };
        LinearPlant::new(vec![one, two]).unwrap()
    }

    fn uncertain(p: &mut LinearPlant) {
        let mut next = numbers(11);
        for (sub, np) in [(0, 3), (1, 2)] {
            p.apply(&PlantEvent::LinearUncertainty {
                subsystem: sub,
                lambda: matrix(2, 2, &mut next),
                psi_p: matrix(np, 2, &mut next),
            })
            .unwrap();
        }
    }

    use crate::sim::actuator::tests::first;

    /// `x' = -x + B_p delta` with one input `f`: the scalar plant of the flight tests.
    fn scalar(actuators: Vec<Actuator>) -> LinearSubsystem {
        LinearSubsystem {
            name: "s".into(),
            inner_states: vec!["x".into()],
            outer_states: vec![],
            a_p: DMatrix::from_element(1, 1, -1.0),
            b_p: DMatrix::from_element(1, 1, 1.0),
            a_g: DMatrix::zeros(0, 0),
            b_gp: DMatrix::zeros(0, 1),
            b_gd: DMatrix::zeros(1, 0),
            inputs: vec!["f".into()],
            actuators,
        }
    }

    /// Unlimited ideal actuators, given or left out, and Lambda, Psi_p or not: the derivative is
    /// the same bits as the plant without actuators, so existing flights do not move.
    #[test]
    fn unlimited_ideal_actuators_are_the_plant_without_them() {
        let ideal = Actuator {
            rate: 3.0,
            ..Actuator::UNLIMITED
        };
        let mut bare = plant([vec![], vec![]]);
        let mut given = plant([
            vec![Actuator::UNLIMITED; 2],
            vec![ideal, Actuator::UNLIMITED],
        ]);
        assert_eq!(given.state_len(), bare.state_len());
        assert_eq!(given.state_names(), bare.state_names());
        assert!(!given.has_actuators());
        let mut next = numbers(3);
        for round in 0..2 {
            if round == 1 {
                uncertain(&mut bare);
                uncertain(&mut given);
            }
            for _ in 0..50 {
                let x: Vec<f64> = (0..bare.state_len()).map(|_| next()).collect();
                let u: Vec<f64> = (0..4).map(|_| next() * 1e3).collect();
                let (mut d0, mut d1) = (vec![0.0; x.len()], vec![0.0; x.len()]);
                bare.derivative(&x, &u, &mut d0);
                given.derivative(&x, &u, &mut d1);
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&d0), bits(&d1));
                assert_eq!(given.actuator_positions(&x, &u), u);
            }
        }
    }

    /// Actuator states come after every subsystem's [x_p; x_g]: the design states keep their
    /// offsets, the actuator states are named after their input, and B_p sees the clamped
    /// actuator position, not the command.
    #[test]
    fn actuator_states_follow_the_design_states() {
        let second = Actuator {
            min: -0.5,
            max: 2.0,
            rate: 4.0,
            model: ActuatorModel::SecondOrder {
                bandwidth: 30.0,
                damping: 0.7,
            },
        };
        let clamp_only = Actuator {
            min: -1.0,
            max: 1.0,
            ..Actuator::UNLIMITED
        };
        let bare = plant([vec![], vec![]]);
        let p = plant([
            vec![first(20.0, -0.5, 2.0, 5.0), Actuator::UNLIMITED],
            vec![second, clamp_only],
        ]);
        assert!(p.has_actuators());
        assert_eq!(p.state_len(), bare.state_len() + 3);
        let names = p.state_names();
        assert_eq!(names[..bare.state_len()], bare.state_names()[..]);
        assert_eq!(
            names[bare.state_len()..],
            ["lon.elevator.position", "lat.u0.position", "lat.u0.rate"].map(String::from)
        );
        let mut next = numbers(5);
        let mut x: Vec<f64> = (0..p.state_len()).map(|_| next()).collect();
        let n0 = bare.state_len();
        x[n0] = 3.0; // elevator past its upper limit (an RK4 stage may put it there)
        x[n0 + 1] = -0.2;
        let u = [7.0, -2.0, 0.3, -8.0];
        let (mut xp, mut xg) = ([0.0; 3], [0.0; 2]);
        p.design_states(&x, 0, &mut xp, &mut xg);
        assert_eq!((xp.as_slice(), xg.as_slice()), (&x[0..3], &x[3..5]));
        let pos = p.actuator_positions(&x, &u);
        assert_eq!(pos, vec![2.0, -2.0, -0.2, -1.0]);
        // B_p sees `pos`: the plant without actuators commanded with it has the same x_p', x_g'.
        let (mut d, mut d_bare) = (vec![0.0; p.state_len()], vec![0.0; n0]);
        p.derivative(&x, &u, &mut d);
        bare.derivative(&x[..n0], &pos, &mut d_bare);
        assert_eq!(d[..n0], d_bare[..]);
        // Elevator at 3 > max with the command clamped to 2: it moves back, at the rate limit.
        assert_eq!(d[n0], -5.0);
        assert_eq!(d[n0 + 1], x[n0 + 2].clamp(-4.0, 4.0));
    }

    #[test]
    fn bad_actuator_lists_are_refused() {
        let mk = |acts: Vec<Actuator>| LinearPlant::new(vec![scalar(acts)]);
        let e = mk(vec![Actuator::UNLIMITED; 2]).unwrap_err();
        assert!(e.0.contains("2 actuators for m = 1"), "{e}");
        let e = mk(vec![first(-1.0, -1.0, 1.0, 1.0)]).unwrap_err();
        assert!(e.0.contains("input `f`"), "{e}");
    }

    /// A plant of our own flown in closed loop where the actuator saturates: `x' = -x + delta`,
    /// `u = 10 (r - x)` at 100 Hz (held), the actuator first order (20 rad/s, 5/s) in
    /// [-0.5, 2]. r = 1.5 asks for u = 15 at once: the position ramps at 5/s to 2, then settles
    /// at x = 15/11 within its limits. r = -1 asks for u < -0.9 forever: the position rests on
    /// -0.5 and x goes to -0.5, which the unlimited loop (x = -10/11) would pass.
    #[test]
    fn a_flight_that_hits_the_limits() {
        let fly = |p: &LinearPlant| {
            let (dt, sub) = (0.01, 20);
            let h = dt / sub as f64;
            let mut x = p.initial_state();
            let mut rows = Vec::new();
            for k in 0..=1600 {
                let t = k as f64 * dt;
                let r = if t < 4.0 { 1.5 } else { -1.0 };
                let u = [10.0 * (r - x[0])];
                rows.push((t, x[0], u[0], p.actuator_positions(&x, &u)[0]));
                let n = x.len();
                let f = |x: &[f64]| {
                    let mut d = vec![0.0; n];
                    p.derivative(x, &u, &mut d);
                    d
                };
                for _ in 0..sub {
                    let k1 = f(&x);
                    let s: Vec<f64> = (0..n).map(|i| x[i] + 0.5 * h * k1[i]).collect();
                    let k2 = f(&s);
                    let s: Vec<f64> = (0..n).map(|i| x[i] + 0.5 * h * k2[i]).collect();
                    let k3 = f(&s);
                    let s: Vec<f64> = (0..n).map(|i| x[i] + h * k3[i]).collect();
                    let k4 = f(&s);
                    for i in 0..n {
                        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
                    }
                }
            }
            rows
        };
        let one = |acts| LinearPlant::new(vec![scalar(acts)]).unwrap();
        let limited = fly(&one(vec![first(20.0, -0.5, 2.0, 5.0)]));
        let free = fly(&one(vec![]));
        assert!(limited.iter().all(|r| (-0.5..=2.0).contains(&r.3)));
        assert!(limited.iter().any(|r| r.2 > 10.0) && limited.iter().any(|r| r.2 < -10.0));
        // The ramp: 5/s from trim, so 0.5 at 0.1 s.
        assert!((limited[10].3 - 0.5).abs() < 1e-12, "{}", limited[10].3);
        let max_rate = limited
            .windows(2)
            .map(|w| ((w[1].3 - w[0].3) / 0.01).abs())
            .fold(0.0, f64::max);
        assert!(max_rate <= 5.0 + 1e-9, "position rate {max_rate}");
        let at = |rows: &[(f64, f64, f64, f64)], t: f64| rows[(t / 0.01f64).round() as usize];
        assert!((at(&limited, 3.99).1 - 15.0 / 11.0).abs() < 1e-6);
        let end = at(&limited, 16.0);
        assert!(
            (end.1 + 0.5).abs() < 1e-4 && (end.3 + 0.5).abs() < 1e-12,
            "{end:?}"
        );
        assert!((at(&free, 16.0).1 + 10.0 / 11.0).abs() < 1e-6);
    }
}
