//! The uncertain partitioned LTI plant (1.6) of one or several subsystems, each on its own:
//! ```text
//! x_p' = A_p x_p + B_p (Lambda u + Psi_p^T x_p) + B_gd x_g
//! x_g' = A_g x_g + B_gp x_p
//! ```
//! Nominal: Lambda = I, Psi_p = 0; [`PlantEvent::LinearUncertainty`] changes them in flight.
//! The integrated state is `[x_p; x_g]` of every subsystem in spec order, so the design states
//! are the plant states themselves.

use nalgebra::{DMatrix, DVector};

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
}

#[derive(Clone, Debug)]
struct Part {
    sys: LinearSubsystem,
    lambda: DMatrix<f64>,
    psi: DMatrix<f64>,
    x0: usize,
    u0: usize,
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
            parts.push(Part {
                lambda: DMatrix::identity(mi, mi),
                psi: DMatrix::zeros(np, mi),
                x0: n,
                u0: m,
                sys,
            });
            n += np + ng;
            m += mi;
        }
        Ok(Self { parts, n, m })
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
        self.parts
            .iter()
            .flat_map(|p| p.sys.inner_states.iter().chain(&p.sys.outer_states))
            .cloned()
            .collect()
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
            let ui = DVector::from_column_slice(&u[p.u0..p.u0 + mi]);
            let dp = &p.sys.a_p * &xp
                + &p.sys.b_p * (&p.lambda * ui + p.psi.transpose() * &xp)
                + &p.sys.b_gd * &xg;
            let dg = &p.sys.a_g * &xg + &p.sys.b_gp * &xp;
            dx[p.x0..p.x0 + np].copy_from_slice(dp.as_slice());
            dx[p.x0 + np..p.x0 + np + ng].copy_from_slice(dg.as_slice());
        }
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
