//! The nominal loops as they are flown: sampled at the spec's rate. The theorems the certificate
//! checks are continuous-time, but the controller runs at `rate` with its measurements held over
//! each sample and its output held too (the runtime's exact zero-order hold of the law, DESIGN.md
//! section 3). A loop whose continuous modes are faster than the rate resolves is certified by
//! every continuous condition and still diverges when flown (a 747 outer loop with modes at
//! 478 rad/s, certified, diverged in 10 s at 120 Hz, whose Nyquist frequency is 377 rad/s).
//!
//! The sampled loop is exact for that hold: with the loop's state split into the plant's
//! (`x_p`, `x_g`: continuous between samples, input held) and the controller's (`x_e` and the
//! reference models: integrated exactly with the measurements held),
//! ```text
//! x_P,k+1 = e^{M_PP dt} x_P,k + int_0^dt e^{M_PP s} ds M_PC x_C,k
//! x_C,k+1 = e^{M_CC dt} x_C,k + int_0^dt e^{M_CC s} ds M_CP x_P,k
//! ```
//! and it is stable when the spectral radius of that map is below one.

use nalgebra::{Complex, DMatrix};

use crate::assumptions::Augmented;
use crate::inner::InnerDesign;
use crate::numeric::{self, NumResult};

type Mat = DMatrix<f64>;

/// What the sampled check found.
#[derive(Debug, Clone, PartialEq)]
pub struct Sampled {
    /// Spectral radius of the sampled loop.
    pub radius: f64,
    /// The fastest mode of the continuous loop, |lambda| in rad/s, against `pi * rate`.
    pub fastest: f64,
    pub nyquist: f64,
}

/// The closed outer loop in the state `[x; x_g; x_m; x_gm; x_fm]` (`x` of `n` states whose first
/// `n_p` are the plant's `x_p`, `x_g` of `n_g`) sampled every `dt`: its plant states are `x_p` and
/// `x_g`, everything else the controller's.
pub fn outer_loop(m: &Mat, n_p: usize, n: usize, n_g: usize, dt: f64) -> NumResult<Sampled> {
    let plant: Vec<usize> = (0..n_p).chain(n..n + n_g).collect();
    sampled(m, &plant, dt)
}

/// The loop `m` (continuous, states in any order) sampled every `dt` with the states `plant`
/// held-input plant states and every other state the controller's.
pub fn sampled(m: &Mat, plant: &[usize], dt: f64) -> NumResult<Sampled> {
    let n = m.nrows();
    let controller: Vec<usize> = (0..n).filter(|i| !plant.contains(i)).collect();
    let block = |rows: &[usize], cols: &[usize]| {
        Mat::from_fn(rows.len(), cols.len(), |i, j| m[(rows[i], cols[j])])
    };
    let (np, nc) = (plant.len(), controller.len());
    let (phi_p, gam_p) = numeric::zoh(&block(plant, plant), &block(plant, &controller), dt)?;
    let (phi_c, gam_c) = numeric::zoh(
        &block(&controller, &controller),
        &block(&controller, plant),
        dt,
    )?;
    let mut d = Mat::zeros(n, n);
    d.view_mut((0, 0), (np, np)).copy_from(&phi_p);
    d.view_mut((0, np), (np, nc)).copy_from(&gam_p);
    d.view_mut((np, 0), (nc, np)).copy_from(&gam_c);
    d.view_mut((np, np), (nc, nc)).copy_from(&phi_c);
    let radius = numeric::eigenvalues(&d)?
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max);
    let fastest = numeric::eigenvalues(m)?
        .iter()
        .map(|z: &Complex<f64>| z.norm())
        .fold(0.0, f64::max);
    Ok(Sampled {
        radius,
        fastest,
        nyquist: std::f64::consts::PI / dt,
    })
}

/// The nominal inner loop, `u = K_x^T x_m` and the CRM `x_m' = A_m x_m - L C (x - x_m)`, in the
/// state `[x; x_g; x_m]`. With `kinematics` (and an outer loop in the subsystem), `B_gd` and the
/// outer kinematics are put back with the outer loop open: the certificate's coupled check and
/// the import's whole-model loop. Without, `x_g` is absent and this is Theorem 2's loop (Remark
/// 6's), `[x; x_m]`. Its plant states are `x_p` (the first `n_p`) and `x_g`.
pub fn inner_loop(pl: &Augmented, d: &InnerDesign, kinematics: bool) -> Mat {
    let n = pl.a.nrows();
    let outer = pl.outer.as_ref().filter(|_| kinematics);
    let ng = outer.map_or(0, |o| o.a_g.nrows());
    let lc = &d.l * &pl.c;
    let mut m = Mat::zeros(2 * n + ng, 2 * n + ng);
    m.view_mut((0, 0), (n, n)).copy_from(&pl.a);
    m.view_mut((0, n + ng), (n, n))
        .copy_from(&(&pl.b * d.k_x.transpose()));
    if let Some(o) = outer {
        m.view_mut((0, n), (n, ng)).copy_from(&o.b_d);
        m.view_mut((n, 0), (ng, n)).copy_from(&o.b_g);
        m.view_mut((n, n), (ng, ng)).copy_from(&o.a_g);
    }
    m.view_mut((n + ng, 0), (n, n)).copy_from(&(-&lc));
    m.view_mut((n + ng, n + ng), (n, n))
        .copy_from(&(&d.a_m + &lc));
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scalar plant `x' = a x + c` and an integrating controller `c' = -(k/dt) x`: with `x`
    /// held, `c_{k+1} = c_k - k x_k` exactly, and `x_{k+1} = e^{a dt} x_k + (e^{a dt} - 1)/a c_k`.
    /// The check must give that map's spectral radius, on both sides of stability.
    #[test]
    fn a_held_scalar_loop_matches_its_closed_form() {
        let (a, dt) = (-1.0_f64, 0.1);
        for k in [0.5, 2.0, 4.0, 8.0] {
            let m = Mat::from_row_slice(2, 2, &[a, 1.0, -k / dt, 0.0]);
            let s = sampled(&m, &[0], dt).unwrap();
            let e = (a * dt).exp();
            let g = (e - 1.0) / a;
            let d = Mat::from_row_slice(2, 2, &[e, g, -k, 1.0]);
            let want = numeric::eigenvalues(&d)
                .unwrap()
                .iter()
                .map(|z| z.norm())
                .fold(0.0, f64::max);
            assert!(
                (s.radius - want).abs() <= 1e-12 * want,
                "k {k}: {} vs {want}",
                s.radius
            );
        }
    }

    /// The same loop is stable when sampled fast and unstable when sampled slowly, as its
    /// continuous modes pass the Nyquist frequency.
    #[test]
    fn a_loop_faster_than_the_rate_is_unstable_when_sampled() {
        // Plant x' = u, controller c' = -w^2 x - 2 zeta w c (a PD-like compensator): continuous
        // modes at |lambda| = w.
        let w = 400.0;
        let m = Mat::from_row_slice(2, 2, &[0.0, 1.0, -w * w, -2.0 * 0.3 * w]);
        let fast = sampled(&m, &[0], 1e-3).unwrap();
        let slow = sampled(&m, &[0], 1.0 / 120.0).unwrap();
        assert!(fast.radius < 1.0, "1 kHz: {fast:?}");
        assert!(slow.radius > 1.0, "120 Hz: {slow:?}");
        assert!((slow.fastest - w).abs() < 1e-9 * w);
    }
}
