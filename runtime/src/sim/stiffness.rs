//! RK4 substeps from the plant's fastest mode.
//!
//! The engine integrates the plant by classical RK4 with `substeps` steps per controller sample.
//! RK4 is stable for a mode `lambda` at step `h` only where `|R(lambda h)| <= 1`,
//! `R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24` (on the negative real axis up to `|z| = 2.785`). A
//! surface actuator of 3000 rad/s at 1 kHz is outside: the elevator rate reached twice its limit
//! and the run still reported "completed; as expected". Before a run the plant is linearised at
//! its initial state and the smallest number of substeps that keeps every stable mode inside
//! RK4's region is chosen.

use nalgebra::{Complex, DMatrix, Schur};

use super::Plant;

/// Most substeps chosen automatically; a plant stiffer than this at the controller's rate is
/// refused (it would need an implicit integrator).
pub const MAX_AUTO_SUBSTEPS: usize = 10_000;

/// Margin on RK4's region: `|R(z)| <= 1` is required at `z = STABILITY_MARGIN * lambda h`, so
/// that no mode is integrated right at the edge of stability.
pub const STABILITY_MARGIN: f64 = 1.1;

/// The plant's Jacobian `df/dx` at `(x, u)` by central differences.
pub fn jacobian(plant: &dyn Plant, x: &[f64], u: &[f64]) -> DMatrix<f64> {
    let n = x.len();
    let mut j = DMatrix::zeros(n, n);
    let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
    let mut xp = x.to_vec();
    for c in 0..n {
        let h = 1e-6 * x[c].abs().max(1.0);
        xp[c] = x[c] + h;
        plant.derivative(&xp, u, &mut fp);
        xp[c] = x[c] - h;
        plant.derivative(&xp, u, &mut fm);
        xp[c] = x[c];
        for r in 0..n {
            j[(r, c)] = (fp[r] - fm[r]) / (2.0 * h);
        }
    }
    j
}

fn rk4_amplification(z: Complex<f64>) -> f64 {
    let z2 = z * z;
    (Complex::new(1.0, 0.0) + z + z2 / 2.0 + z2 * z / 6.0 + z2 * z2 / 24.0).norm()
}

/// Why no substep count was found.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum StiffnessError {
    /// The Jacobian's eigenvalues could not be computed.
    #[error("the plant's linearisation at its initial state has no computable eigenvalues ({0})")]
    Eigenvalues(String),
    /// Even [`MAX_AUTO_SUBSTEPS`] do not keep the fastest mode stable.
    #[error(
        "the plant's fastest mode ({mode:.4e} 1/s) needs more than {MAX_AUTO_SUBSTEPS} RK4 \
         substeps per controller sample of {dt:e} s"
    )]
    TooStiff {
        /// The mode.
        mode: f64,
        /// Controller sample.
        dt: f64,
    },
}

/// What [`substeps_for`] found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stiffness {
    /// Smallest substep count that keeps every stable mode inside RK4's region.
    pub substeps: usize,
    /// Largest `|lambda|` among the stable modes (1/s).
    pub fastest: f64,
}

/// The substeps per sample `dt` that RK4 needs on `plant` linearised at `(x, u)`. Modes with
/// a non-negative real part are the plant's own instabilities (no step size makes them decay) and
/// are not counted.
pub fn substeps_for(
    plant: &dyn Plant,
    x: &[f64],
    u: &[f64],
    dt: f64,
) -> Result<Stiffness, StiffnessError> {
    let mut j = jacobian(plant, x, u);
    if j.iter().any(|v| !v.is_finite()) {
        return Err(StiffnessError::Eigenvalues("non-finite Jacobian".into()));
    }
    let n = j.nrows();
    if n == 0 {
        return Ok(Stiffness {
            substeps: 1,
            fastest: 0.0,
        });
    }
    crate::balance::balance(&mut j).map_err(|e| StiffnessError::Eigenvalues(e.to_string()))?;
    let schur = Schur::try_new(j, f64::EPSILON, 1000 + 100 * n)
        .ok_or_else(|| StiffnessError::Eigenvalues("Schur iteration did not converge".into()))?;
    let stable: Vec<Complex<f64>> = schur
        .complex_eigenvalues()
        .iter()
        .copied()
        .filter(|z| z.re < 0.0)
        .collect();
    let fastest = stable.iter().map(|z| z.norm()).fold(0.0, f64::max);
    let ok = |s: usize| {
        let h = dt / s as f64 * STABILITY_MARGIN;
        stable.iter().all(|z| rk4_amplification(z * h) <= 1.0)
    };
    // The amplification is not monotone in h in general, but for each mode the stable h form
    // an interval from 0: the smallest s that works for all is found by doubling, then
    // bisection.
    if ok(1) {
        return Ok(Stiffness {
            substeps: 1,
            fastest,
        });
    }
    let mut hi = 2;
    while !ok(hi) {
        hi *= 2;
        if hi > MAX_AUTO_SUBSTEPS {
            if ok(MAX_AUTO_SUBSTEPS) {
                hi = MAX_AUTO_SUBSTEPS;
                break;
            }
            return Err(StiffnessError::TooStiff { mode: fastest, dt });
        }
    }
    let mut lo = hi / 2;
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if ok(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok(Stiffness {
        substeps: hi,
        fastest,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{PlantError, PlantEvent};

    /// `x' = -k x`, one state.
    struct Decay(f64);
    impl Plant for Decay {
        fn state_len(&self) -> usize {
            1
        }
        fn state_names(&self) -> Vec<String> {
            vec!["x".into()]
        }
        fn initial_state(&self) -> Vec<f64> {
            vec![1.0]
        }
        fn input_len(&self) -> usize {
            0
        }
        fn derivative(&self, x: &[f64], _u: &[f64], dx: &mut [f64]) {
            dx[0] = -self.0 * x[0];
        }
        fn design_states(&self, _: &[f64], _: usize, _: &mut [f64], _: &mut [f64]) {}
        fn apply(&mut self, _: &PlantEvent) -> Result<(), PlantError> {
            Ok(())
        }
    }

    #[test]
    fn substeps_follow_the_fastest_mode() {
        // RK4's real-axis limit is |lambda h| = 2.785; with the 1.1 margin, 2.53.
        let s = |k: f64| substeps_for(&Decay(k), &[1.0], &[], 1e-3).unwrap();
        assert_eq!(s(100.0).substeps, 1);
        assert_eq!(s(2500.0).substeps, 1);
        assert_eq!(s(3000.0).substeps, 2);
        assert_eq!(s(30_000.0).substeps, 12);
        assert!((s(3000.0).fastest - 3000.0).abs() < 1e-3);
        // With the chosen substeps RK4 decays (with the margin); with one fewer it does not.
        for k in [3000.0, 30_000.0] {
            let n = s(k).substeps;
            let z = |m: usize| Complex::new(-k * 1e-3 / m as f64 * STABILITY_MARGIN, 0.0);
            assert!(rk4_amplification(z(n)) <= 1.0);
            assert!(rk4_amplification(z(n - 1)) > 1.0);
        }
        assert!(matches!(
            substeps_for(&Decay(1e9), &[1.0], &[], 1e-3),
            Err(StiffnessError::TooStiff { .. })
        ));
    }
}
