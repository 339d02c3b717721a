//! Tests of the CRM LMI solver. Every solve is re-verified here from the test's own matrices with
//! nalgebra's symmetric eigen-decomposition (independent of the solver's verification path), and
//! compared with an explicit feasible gain built in the test (the Finsler construction
//! `L = -(rho/2) P^{-1} C^+`, whose feasibility is also checked), so a wrong or non-minimal gain
//! fails.

use nalgebra::{DMatrix, SymmetricEigen};

use super::*;
use crate::numeric::{lyapunov, pseudo_inverse, right_annihilator};

/// SplitMix64, as in the numeric core's test utilities (which are private to that module).
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0xD1B5_4A32_D192_ED03)
    }
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
    fn int(&mut self, lo: usize, hi: usize) -> usize {
        lo + (self.next_u64() % (hi - lo + 1) as u64) as usize
    }
    fn matrix(&mut self, r: usize, c: usize) -> DMatrix<f64> {
        DMatrix::from_fn(r, c, |_, _| self.uniform())
    }
    /// Symmetric positive definite with eigenvalues >= `floor`.
    fn spd(&mut self, n: usize, floor: f64) -> DMatrix<f64> {
        let r = self.matrix(n, n);
        &r * r.transpose() + DMatrix::identity(n, n) * floor
    }
}

fn sym_eigs(m: &DMatrix<f64>) -> Vec<f64> {
    let s = (m + m.transpose()) * 0.5;
    let mut v: Vec<f64> = SymmetricEigen::new(s).eigenvalues.iter().copied().collect();
    v.sort_by(f64::total_cmp);
    v
}

fn max_eig(m: &DMatrix<f64>) -> f64 {
    *sym_eigs(m).last().unwrap()
}

/// `He(P (A + L C)) + Q`, computed here independently of the module.
fn w_of(
    a: &DMatrix<f64>,
    c: &DMatrix<f64>,
    p: &DMatrix<f64>,
    q: &DMatrix<f64>,
    l: &DMatrix<f64>,
) -> DMatrix<f64> {
    let z = p * a + p * l * c;
    &z + z.transpose() + q
}

/// Balanced version `Delta^{-1/2} W Delta^{-1/2}`, `Delta = diag(P)`.
fn balanced(w: &DMatrix<f64>, p: &DMatrix<f64>) -> DMatrix<f64> {
    DMatrix::from_fn(w.nrows(), w.ncols(), |i, j| {
        w[(i, j)] / (p[(i, i)] * p[(j, j)]).sqrt()
    })
}

/// Check a returned gain from scratch; returns the recomputed `lambda_max(W)`.
///
/// Negative definiteness is certified by a Cholesky factorisation of `-W` (invariant under the
/// diagonal scaling that makes GHV-like data graded; a plain eigen-solver cannot resolve
/// `lambda_max ~ -1e-11` next to `||W|| ~ 1e5`). The reported `max_eig` is compared with an
/// independent accurate value, `-1 / lambda_max((-W)^{-1})`: the largest eigenvalue of the
/// inverse is well conditioned relative to its own norm. Both have relative error
/// `~ n eps cond(W_b)`, and `cond(W_b) <= ||W_b|| / margin_used ~ 1e6` here, so 1e-7 relative
/// is a bound with headroom that still catches a wrong value.
fn check_gain(
    a: &DMatrix<f64>,
    c: &DMatrix<f64>,
    p: &DMatrix<f64>,
    q: &DMatrix<f64>,
    g: &CrmGain,
) -> f64 {
    let w = w_of(a, c, p, q, &g.l);
    let neg = -(&w + w.transpose()) * 0.5;
    let ch = neg
        .clone()
        .cholesky()
        .expect("-W must have a Cholesky factor");
    let inv = ch.inverse();
    let me = -1.0 / max_eig(&inv);
    assert!(me < 0.0);
    assert!(
        (me - g.max_eig).abs() <= 1e-7 * me.abs(),
        "reported max eig {:e} vs recomputed {me:e}",
        g.max_eig
    );
    // Where the plain eigen-solver can resolve it (error ~ n eps ||W||), it agrees.
    let plain = max_eig(&w);
    assert!(
        (plain - me).abs() <= 1e-13 * w.norm(),
        "plain {plain:e} vs {me:e}"
    );
    let bme = max_eig(&balanced(&w, p));
    assert!(
        bme <= -VERIFY_FRACTION * g.margin_used,
        "balanced max eig {bme:e} above -margin/2 = {:e}",
        -VERIFY_FRACTION * g.margin_used
    );
    assert!((bme - g.balanced_max_eig).abs() <= 1e-12 * balanced(&w, p).norm());
    me
}

/// The Finsler feasible gain in the test's own coordinates: `L = -(rho/2) P^{-1} C^+` makes
/// `W = W0 - rho Pi` (`Pi` the projector onto `im C^T`); negative definite for `rho` above the
/// Schur complement bound. `rho` is doubled until the recomputed `W` is negative definite in the
/// balanced sense with `slack` to spare, so the returned gain is certified feasible here.
fn finsler_gain(
    a: &DMatrix<f64>,
    c: &DMatrix<f64>,
    p: &DMatrix<f64>,
    q: &DMatrix<f64>,
    slack: f64,
) -> DMatrix<f64> {
    let pinv = p.clone().try_inverse().unwrap();
    let base = -(pinv * pseudo_inverse(c).unwrap()) * 0.5;
    let mut rho = 1e-3;
    for _ in 0..200 {
        let l = &base * rho;
        let wb = balanced(&w_of(a, c, p, q, &l), p);
        if max_eig(&wb) < -slack {
            return l;
        }
        rho *= 1.5;
    }
    panic!("no Finsler gain found: the test problem is not feasible");
}

fn hurwitz(rng: &mut Rng, n: usize, abscissa: f64) -> DMatrix<f64> {
    let a = rng.matrix(n, n) * 2.0;
    let alpha = crate::numeric::spectral_abscissa(&a).unwrap();
    a - DMatrix::identity(n, n) * (alpha + abscissa)
}

/// A random problem whose elimination condition holds with `lambda_max(M^T W0 M) <= -gamma`,
/// where `L = 0` is typically infeasible (A is not stable).
fn random_feasible(
    rng: &mut Rng,
    n: usize,
    p: usize,
) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let c = rng.matrix(p, n);
    let pm = rng.spd(n, 0.3);
    let q = rng.spd(n, 0.0) * 0.1;
    let mut a = rng.matrix(n, n) * 2.0;
    let m = right_annihilator(&c).unwrap();
    let mpm = m.transpose() * &pm * &m;
    let lmin = sym_eigs(&mpm)[0];
    let gamma = 0.1 * mpm.norm();
    let e = max_eig(&(m.transpose() * (&pm * &a + a.transpose() * &pm + &q) * &m));
    // Shifting A by -alpha I adds -2 alpha M^T P M <= -2 alpha lmin.
    let alpha = ((e + gamma) / (2.0 * lmin)).max(0.0);
    a -= DMatrix::identity(n, n) * alpha;
    (a, c, pm, q)
}

// ------------------------------------------------------------------------------------------------
// Random feasible problems
// ------------------------------------------------------------------------------------------------

#[test]
fn stable_a_with_lyapunov_p_gives_zero_gain() {
    let mut rng = Rng::new(1);
    for case in 0..25 {
        let n = rng.int(2, 8);
        let p = rng.int(1, n - 1);
        let a = hurwitz(&mut rng, n, 0.5);
        let c = rng.matrix(p, n);
        let q0 = rng.spd(n, 0.2);
        let pm = lyapunov(&a, &q0).unwrap().p;
        let q = &q0 * 0.5; // He(PA) + Q = -Q0/2 < 0: L = 0 is strictly feasible.
        let lmi = CrmLmi {
            a: &a,
            c: &c,
            p: &pm,
            q: &q,
        };
        let g = solve_crm_gain(&lmi, &LmiOptions::default()).unwrap();
        check_gain(&a, &c, &pm, &q, &g);
        // The minimum-norm gain is exactly 0; the solver works on an unknown normalised by the
        // size of the Finsler gain, with gap tolerance 1e-9, so the result is ~1e-9 of that
        // size. 1e-6 leaves three orders of headroom and still fails any solver that does not
        // minimise.
        let lf = finsler_gain(&a, &c, &pm, &q, 1e-9);
        assert!(
            g.l.norm() <= 1e-6 * lf.norm(),
            "case {case}: ||L|| = {:e} should be ~0 (Finsler {:e})",
            g.l.norm(),
            lf.norm()
        );
        assert!(elimination_condition(&lmi).unwrap() < 0.0);
    }
}

#[test]
fn random_feasible_problems_give_verified_minimum_norm_gains() {
    let mut rng = Rng::new(2);
    let mut worst_opt = 0.0f64;
    for case in 0..30 {
        let n = rng.int(2, 8);
        let p = rng.int(1, n - 1);
        let (a, c, pm, q) = random_feasible(&mut rng, n, p);
        let lmi = CrmLmi {
            a: &a,
            c: &c,
            p: &pm,
            q: &q,
        };
        let e = elimination_condition(&lmi).unwrap();
        assert!(
            e < 0.0,
            "case {case}: constructed to be feasible, elimination {e:e}"
        );
        let g = solve_crm_gain(&lmi, &LmiOptions::default()).unwrap();
        check_gain(&a, &c, &pm, &q, &g);
        assert_eq!(g.l.shape(), (n, p));
        assert!((g.norm - g.l.norm()).abs() <= 1e-12 * g.l.norm());

        // Known feasible gains: the Finsler gain and larger multiples of it (more negative W).
        let lf = finsler_gain(&a, &c, &pm, &q, 1e-6 * g.scale);
        for s in [1.0, 2.0] {
            let ls = &lf * s;
            assert!(max_eig(&balanced(&w_of(&a, &c, &pm, &q, &ls), &pm)) < -g.margin_used);
            // No larger than a known feasible gain (the solver's optimum is within its gap
            // tolerance, 1e-9 relative, of the true minimum; 1e-7 is headroom).
            assert!(
                g.norm <= ls.norm() * (1.0 + 1e-7),
                "case {case}: ||L*|| = {:e} > feasible {:e}",
                g.norm,
                ls.norm()
            );
            // Optimality of the projection of 0 onto the convex feasible set:
            // <L, L*> >= ||L*||^2 for every feasible L. The solver's L* is the true optimum plus
            // an error of ~1e-9 of the unknown's normalisation (the Finsler gain, ~||L||), so the
            // violation is at most ~1e-9 ||L||^2 (measured worst: 2e-13); 1e-8 is headroom (a
            // non-optimal L* typically violates it at order one).
            let ip = ls.dot(&g.l);
            let unit = (pm.clone().try_inverse().unwrap() * pseudo_inverse(&c).unwrap()) * 0.5;
            let viol = (g.norm * g.norm - ip) / ls.norm_squared().max(unit.norm_squared());
            worst_opt = worst_opt.max(viol);
            assert!(
                viol <= 1e-8,
                "case {case}: projection inequality violated by {viol:e}"
            );
        }

        // Minimum spectral norm: no larger than the spectral norm of the Frobenius optimum.
        let opts = LmiOptions {
            objective: Objective::MinSpectral,
            ..LmiOptions::default()
        };
        let gs = solve_crm_gain(&lmi, &opts).unwrap();
        check_gain(&a, &c, &pm, &q, &gs);
        let s_of = |l: &DMatrix<f64>| l.clone().svd(false, false).singular_values[0];
        assert!((gs.norm - s_of(&gs.l)).abs() <= 1e-12 * gs.norm);
        // Relative 1e-6 for the gap tolerance, plus a floor for the case where the minimum is ~0
        // (L = 0 feasible) and both solutions are solver noise: there the spectral epigraph
        // [[tI, L], [L^T, tI]] is driven to the zero matrix, a fully degenerate optimum, where an
        // interior-point method's primal accuracy degrades to about sqrt(tolerance) ~ 3e-5 of
        // the unknown's normalisation (at least the unit Finsler gain -(1/2) P^{-1} C^+).
        let unit = (pm.clone().try_inverse().unwrap() * pseudo_inverse(&c).unwrap()) * 0.5;
        let floor = 3e-5 * s_of(&lf).max(s_of(&unit));
        assert!(
            gs.norm <= s_of(&g.l) * (1.0 + 1e-6) + floor,
            "case {case}: min spectral {:e} > spectral norm of min-Frobenius gain {:e}",
            gs.norm,
            s_of(&g.l)
        );
        assert!(gs.norm <= s_of(&lf) * (1.0 + 1e-6) + floor);
    }
    eprintln!("worst relative violation of the projection inequality: {worst_opt:e}");
}

#[test]
fn full_column_rank_c_is_always_feasible() {
    let mut rng = Rng::new(3);
    let n = 4;
    let a = rng.matrix(n, n) * 3.0 + DMatrix::identity(n, n) * 2.0; // unstable
    let c = rng.matrix(n, n);
    let pm = rng.spd(n, 0.5);
    let q = DMatrix::identity(n, n);
    let lmi = CrmLmi {
        a: &a,
        c: &c,
        p: &pm,
        q: &q,
    };
    assert_eq!(elimination_condition(&lmi).unwrap(), f64::NEG_INFINITY);
    let g = solve_crm_gain(&lmi, &LmiOptions::default()).unwrap();
    check_gain(&a, &c, &pm, &q, &g);
    let lf = finsler_gain(&a, &c, &pm, &q, 1e-6 * g.scale);
    assert!(g.norm <= lf.norm() * (1.0 + 1e-7));
}

// ------------------------------------------------------------------------------------------------
// The thesis pendulum inner loop (A, C of Sec. 4; Q_x = 2 Psi_max ||S_1 C|| I = 20 I)
// ------------------------------------------------------------------------------------------------

fn pendulum_ac() -> (DMatrix<f64>, DMatrix<f64>) {
    let a = DMatrix::from_row_slice(3, 3, &[-2.0, -1.0, 0.0, -1.0, -1.0, 0.0, 0.0, -1.0, 0.0]);
    let c = DMatrix::from_row_slice(2, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
    (a, c)
}

/// `ker C = span(e1)`, so the elimination value is `2 (P A)_11 + Q_11 = -4 P11 - 2 P12 + Q11`:
/// the condition solved backwards for `P`.
fn pendulum_p(p11: f64) -> DMatrix<f64> {
    DMatrix::from_row_slice(3, 3, &[p11, -2.0, 0.0, -2.0, 3.0, 0.5, 0.0, 0.5, 2.0])
}

#[test]
fn pendulum_inner_loop_feasible_p() {
    let (a, c) = pendulum_ac();
    // S_1 C = [0 1 0], ||S_1 C||_2 = 1, Psi_max = 10: Q_x = 20 I by (2.55).
    let q = DMatrix::identity(3, 3) * 20.0;
    let pm = pendulum_p(6.5); // elimination -4*6.5 + 4 + 20 = -2
    assert!(sym_eigs(&pm)[0] > 0.0);
    let lmi = CrmLmi {
        a: &a,
        c: &c,
        p: &pm,
        q: &q,
    };
    let e = elimination_condition(&lmi).unwrap();
    // Exact data, 1x1 projection: the value is -2 up to a few eps.
    assert!((e + 2.0).abs() < 1e-12, "elimination {e}");
    let g = solve_crm_gain(&lmi, &LmiOptions::default()).unwrap();
    let me = check_gain(&a, &c, &pm, &q, &g);
    let lf = finsler_gain(&a, &c, &pm, &q, 1e-6 * g.scale);
    assert!(g.norm <= lf.norm() * (1.0 + 1e-7));
    eprintln!(
        "pendulum P11=6.5: L = {:?}, ||L||_F = {:.6}, max eig {me:e}, balanced {:e}, \
         iterations {}, {:.2} ms",
        g.l.as_slice(),
        g.norm,
        g.balanced_max_eig,
        g.solver.iterations,
        g.solver.solve_time * 1e3
    );
}

#[test]
fn pendulum_inner_loop_on_the_boundary_is_infeasible() {
    let (a, c) = pendulum_ac();
    let q = DMatrix::identity(3, 3) * 20.0;
    let pm = pendulum_p(6.0); // elimination -24 + 4 + 20 = 0: the thesis's situation (notes B)
    let lmi = CrmLmi {
        a: &a,
        c: &c,
        p: &pm,
        q: &q,
    };
    let e = elimination_condition(&lmi).unwrap();
    assert!(e.abs() < 1e-12, "elimination {e}");
    match solve_crm_gain(&lmi, &LmiOptions::default()) {
        Err(LmiError::Infeasible {
            elimination_max_eig,
            balanced_max_eig,
            required_below,
        }) => {
            assert_eq!(elimination_max_eig, e);
            assert!(balanced_max_eig >= required_below);
            assert!(required_below < 0.0);
        }
        other => panic!("expected Infeasible, got {other:?}"),
    }
    // Backing Q_x off by 0.1 % (THESIS-NOTES B) makes it feasible, with a large gain.
    let q_back = &q * 0.999;
    let lmi = CrmLmi {
        a: &a,
        c: &c,
        p: &pm,
        q: &q_back,
    };
    let e = elimination_condition(&lmi).unwrap();
    assert!((e + 0.02).abs() < 1e-12);
    let g = solve_crm_gain(&lmi, &LmiOptions::default()).unwrap();
    check_gain(&a, &c, &pm, &q_back, &g);
    let lf = finsler_gain(&a, &c, &pm, &q_back, 1e-6 * g.scale);
    assert!(g.norm <= lf.norm() * (1.0 + 1e-7));
    // (The gain is not large: L can cancel the cross block between ker C and im C^T directly, so
    // it does not need to grow like 1/gap as the Finsler gain does.)
    eprintln!(
        "pendulum boundary P, Q backed off 0.1 %: ||L||_F = {:.4e}, L = {:?}, balanced max eig \
         {:e}, iterations {}",
        g.norm,
        g.l.as_slice(),
        g.balanced_max_eig,
        g.solver.iterations
    );
}

/// The thesis's own `P_x` for the pendulum, from (2.24) with the printed `X = [1.1 1; 1 10]`:
/// `B = [1; 1; 0]` (so `C B = [1; 0]`, `S_1 = [1 0]`), `C^perp = e1`, and `F` spans
/// `null(B^T) ∩ im(C^T) = span(e3)`, so `Xi = [B F C^perp]` has inverse rows `R = [0 1 0]`,
/// `N_1 = [0 0 1]`, `N_2 = [1 -1 0]` and `N = [N_1; N_2]` (steps 4-5 with `U = 0`, THESIS-NOTES
/// B). `P_x = (S_1 C)^T (S_1 C B)^{-T} S_1 C + N^T X N`.
fn thesis_pendulum_px() -> DMatrix<f64> {
    let s1c = DMatrix::from_row_slice(1, 3, &[0.0, 1.0, 0.0]);
    let b = DMatrix::from_row_slice(3, 1, &[1.0, 1.0, 0.0]);
    let n = DMatrix::from_row_slice(2, 3, &[0.0, 0.0, 1.0, 1.0, -1.0, 0.0]);
    let x = DMatrix::from_row_slice(2, 2, &[1.1, 1.0, 1.0, 10.0]);
    assert!((&n * &b).norm() == 0.0);
    let s1cb = (&s1c * &b)[(0, 0)];
    s1c.transpose() * &s1c / s1cb + n.transpose() * x * n
}

#[test]
fn thesis_pendulum_px_is_on_the_boundary() {
    let (a, c) = pendulum_ac();
    let q = DMatrix::identity(3, 3) * 20.0;
    let px = thesis_pendulum_px();
    // P_x B = (S_1 C)^T, (2.16).
    let pb = &px * DMatrix::from_row_slice(3, 1, &[1.0, 1.0, 0.0]);
    assert!((pb - DMatrix::from_row_slice(3, 1, &[0.0, 1.0, 0.0])).norm() < 1e-15);
    let lmi = CrmLmi {
        a: &a,
        c: &c,
        p: &px,
        q: &q,
    };
    // -4 P11 - 2 P12 + Q11 = -40 + 20 + 20 = 0: exactly on the boundary, as THESIS-NOTES B says.
    let e = elimination_condition(&lmi).unwrap();
    assert!(e.abs() < 1e-12, "elimination {e}");
    assert!(matches!(
        solve_crm_gain(&lmi, &LmiOptions::default()),
        Err(LmiError::Infeasible { .. })
    ));
    // Q_x reduced by 0.1 %: feasible.
    let q_back = &q * 0.999;
    let lmi = CrmLmi {
        a: &a,
        c: &c,
        p: &px,
        q: &q_back,
    };
    let g = solve_crm_gain(&lmi, &LmiOptions::default()).unwrap();
    check_gain(&a, &c, &px, &q_back, &g);
    let lf = finsler_gain(&a, &c, &px, &q_back, 1e-6 * g.scale);
    assert!(g.norm <= lf.norm() * (1.0 + 1e-7));
    eprintln!(
        "thesis pendulum P_x, Q_x backed off 0.1 %: L = {:?}, ||L||_F = {:.4}, max eig {:e}, \
         balanced {:e}, iterations {}, {:.2} ms",
        g.l.as_slice(),
        g.norm,
        g.max_eig,
        g.balanced_max_eig,
        g.solver.iterations,
        g.solver.solve_time * 1e3
    );
    // Or keep Q_x and solve the non-strict problem (W e1 = 0).
    let lmi = CrmLmi {
        a: &a,
        c: &c,
        p: &px,
        q: &q,
    };
    let t2 = vanishing_directions(&lmi, 1e-9).unwrap();
    assert_eq!(t2.ncols(), 1);
    let gp = solve_crm_gain_partial(&lmi, &t2, &LmiOptions::default()).unwrap();
    check_partial(&a, &c, &px, &q, &t2, &gp);
    eprintln!(
        "thesis pendulum P_x, partial: L = {:?}, strict block max eig {:e}, full {:e}, \
         equality residual {:e}",
        gp.l.as_slice(),
        gp.strict_max_eig,
        gp.full_max_eig,
        gp.equality_residual
    );
}

#[test]
fn pendulum_boundary_solved_as_partial_problem() {
    // On the boundary (ker C = e1 with M^T W0 M = 0) the non-strict problem is feasible: W e1 = 0
    // and W < 0 on span(e2, e3).
    let (a, c) = pendulum_ac();
    let q = DMatrix::identity(3, 3) * 20.0;
    let pm = pendulum_p(6.0);
    let lmi = CrmLmi {
        a: &a,
        c: &c,
        p: &pm,
        q: &q,
    };
    let t2 = vanishing_directions(&lmi, 1e-9).unwrap();
    assert_eq!(t2.ncols(), 1);
    assert!((t2[(0, 0)].abs() - 1.0).abs() < 1e-12, "T_2 = {t2}");
    let g = solve_crm_gain_partial(&lmi, &t2, &LmiOptions::default()).unwrap();
    check_partial(&a, &c, &pm, &q, &t2, &g);
}

// ------------------------------------------------------------------------------------------------
// Badly scaled problems
// ------------------------------------------------------------------------------------------------

/// Transform a well-scaled problem by states `x = T x_bad`, outputs `y_bad = Y y`:
/// `P_bad = T P T`, `A_bad = T^{-1} A T`, `C_bad = Y C T`, `Q_bad = T Q T`; then
/// `W_bad(L_bad) = T W(L) T` with `L_bad = T^{-1} L Y^{-1}`.
#[allow(clippy::type_complexity)]
fn rescale(
    a: &DMatrix<f64>,
    c: &DMatrix<f64>,
    p: &DMatrix<f64>,
    q: &DMatrix<f64>,
    t: &[f64],
    y: &[f64],
) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let n = a.nrows();
    let tm = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(t));
    let ti = DMatrix::from_diagonal(&nalgebra::DVector::from_fn(n, |i, _| 1.0 / t[i]));
    let ym = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(y));
    (&ti * a * &tm, ym * c * &tm, &tm * p * &tm, &tm * q * &tm)
}

fn unscale_gain(l: &DMatrix<f64>, t: &[f64], y: &[f64]) -> DMatrix<f64> {
    DMatrix::from_fn(l.nrows(), l.ncols(), |i, j| l[(i, j)] / t[i] / y[j])
}

#[test]
fn badly_scaled_problems_are_verified() {
    // Pendulum near the boundary (large gain) in badly chosen units.
    let (a, c) = pendulum_ac();
    let q = DMatrix::identity(3, 3) * 19.98;
    let pm = pendulum_p(6.0);
    // Entries of the data from 6e-6 (P_11) to 2e5 (Q_33), L entries up to ~3e4.
    let t = [1e-3, 1.0, 1e2];
    let y = [1e-3, 1e-1];
    let (ab, cb, pb, qb) = rescale(&a, &c, &pm, &q, &t, &y);
    let lmi = CrmLmi {
        a: &ab,
        c: &cb,
        p: &pb,
        q: &qb,
    };
    let g = solve_crm_gain(&lmi, &LmiOptions::default()).unwrap();
    check_gain(&ab, &cb, &pb, &qb, &g);
    // A known feasible gain in the bad units: the well-scaled Finsler gain, transformed.
    let lf = unscale_gain(&finsler_gain(&a, &c, &pm, &q, 1e-5), &t, &y);
    assert!(max_eig(&w_of(&ab, &cb, &pb, &qb, &lf)) < 0.0);
    assert!(g.norm <= lf.norm() * (1.0 + 1e-7));
    let lmax = g.l.amax();
    eprintln!(
        "badly scaled pendulum: max |L_ij| = {lmax:.3e}, ||L|| = {:.3e}, max eig {:e}, \
         balanced {:e}, iterations {}",
        g.norm, g.max_eig, g.balanced_max_eig, g.solver.iterations
    );
    assert!(
        lmax > 1e4,
        "the test is meant to produce gains of order 1e4, got {lmax:e}"
    );
    // lambda_max(W) ~ -6e-11 next to ||W|| ~ 1e5: only the graded computation resolves it.
    assert!(g.max_eig > -1e-9 && g.max_eig < 0.0);

    // Random problems, states scaled over six decades (entries of P from ~1e-6 to ~1e5).
    let mut rng = Rng::new(4);
    for case in 0..10 {
        let n = rng.int(4, 7);
        let p = rng.int(1, n - 1);
        let (a, c, pm, q) = random_feasible(&mut rng, n, p);
        let t: Vec<f64> = (0..n)
            .map(|i| 10f64.powf(-3.0 + 5.5 * i as f64 / (n - 1) as f64))
            .collect();
        let y: Vec<f64> = (0..p).map(|j| 10f64.powi(2 * j as i32 - 2)).collect();
        let (ab, cb, pb, qb) = rescale(&a, &c, &pm, &q, &t, &y);
        let lmi = CrmLmi {
            a: &ab,
            c: &cb,
            p: &pb,
            q: &qb,
        };
        let g = solve_crm_gain(&lmi, &LmiOptions::default()).unwrap();
        check_gain(&ab, &cb, &pb, &qb, &g);
        let lf = unscale_gain(&finsler_gain(&a, &c, &pm, &q, 1e-5), &t, &y);
        assert!(max_eig(&balanced(&w_of(&ab, &cb, &pb, &qb, &lf), &pb)) < 0.0);
        assert!(
            g.norm <= lf.norm() * (1.0 + 1e-7),
            "case {case}: {:e} > {:e}",
            g.norm,
            lf.norm()
        );
    }
}

// ------------------------------------------------------------------------------------------------
// Infeasible problems and input errors
// ------------------------------------------------------------------------------------------------

#[test]
fn infeasible_problem_reports_the_elimination_value() {
    let mut rng = Rng::new(5);
    for _ in 0..10 {
        let n = rng.int(2, 7);
        let p = rng.int(1, n - 1);
        let (mut a, c, pm, q) = random_feasible(&mut rng, n, p);
        // Make the unmeasured subspace unstable: + alpha I adds 2 alpha M^T P M >= 2 alpha lmin,
        // which beats the current value e0 (<= 0) by at least 0.1 lmin.
        let m = right_annihilator(&c).unwrap();
        let mpm = m.transpose() * &pm * &m;
        let lmin = sym_eigs(&mpm)[0];
        let e0 = elimination_condition(&CrmLmi {
            a: &a,
            c: &c,
            p: &pm,
            q: &q,
        })
        .unwrap();
        a += DMatrix::identity(n, n) * ((-e0 + 0.1 * lmin) / (2.0 * lmin));
        let lmi = CrmLmi {
            a: &a,
            c: &c,
            p: &pm,
            q: &q,
        };
        let e = elimination_condition(&lmi).unwrap();
        assert!(e > 0.0);
        match solve_crm_gain(&lmi, &LmiOptions::default()) {
            Err(LmiError::Infeasible {
                elimination_max_eig,
                balanced_max_eig,
                ..
            }) => {
                assert_eq!(elimination_max_eig, e);
                assert!(balanced_max_eig > 0.0);
            }
            other => panic!("expected Infeasible, got {other:?}"),
        }
    }
}

#[test]
fn input_errors_are_typed() {
    let (a, c) = pendulum_ac();
    let q = DMatrix::identity(3, 3);
    let pm = pendulum_p(6.5);
    let opts = LmiOptions::default();
    let c_bad = DMatrix::zeros(2, 2);
    assert!(matches!(
        solve_crm_gain(
            &CrmLmi {
                a: &a,
                c: &c_bad,
                p: &pm,
                q: &q
            },
            &opts
        ),
        Err(LmiError::Input(InputFault::DimensionMismatch {
            what: "C",
            ..
        }))
    ));
    let mut a_nan = a.clone();
    a_nan[(1, 2)] = f64::NAN;
    assert!(matches!(
        solve_crm_gain(
            &CrmLmi {
                a: &a_nan,
                c: &c,
                p: &pm,
                q: &q
            },
            &opts
        ),
        Err(LmiError::Input(InputFault::NonFinite {
            what: "A",
            row: 1,
            col: 2,
            ..
        }))
    ));
    let mut p_asym = pm.clone();
    p_asym[(0, 1)] += 0.5;
    assert!(matches!(
        solve_crm_gain(
            &CrmLmi {
                a: &a,
                c: &c,
                p: &p_asym,
                q: &q
            },
            &opts
        ),
        Err(LmiError::Input(InputFault::NotSymmetric { what: "P", .. }))
    ));
    let p_indef = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&[1.0, -1.0, 1.0]));
    match solve_crm_gain(
        &CrmLmi {
            a: &a,
            c: &c,
            p: &p_indef,
            q: &q,
        },
        &opts,
    ) {
        Err(LmiError::NotPositiveDefinite { min_eigenvalue, .. }) => {
            assert_eq!(min_eigenvalue, -1.0)
        }
        other => panic!("expected NotPositiveDefinite, got {other:?}"),
    }
    // Semidefinite (singular) P: balanced ratio 0.
    let p_sing = DMatrix::from_row_slice(3, 3, &[1.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
    assert!(matches!(
        solve_crm_gain(
            &CrmLmi {
                a: &a,
                c: &c,
                p: &p_sing,
                q: &q
            },
            &opts
        ),
        Err(LmiError::NotPositiveDefinite { .. })
    ));
    let mut q_asym = q.clone();
    q_asym[(2, 0)] = 1.0;
    assert!(matches!(
        solve_crm_gain(
            &CrmLmi {
                a: &a,
                c: &c,
                p: &pm,
                q: &q_asym
            },
            &opts
        ),
        Err(LmiError::Input(InputFault::NotSymmetric { what: "Q", .. }))
    ));
    let empty = DMatrix::zeros(0, 0);
    assert!(matches!(
        solve_crm_gain(
            &CrmLmi {
                a: &empty,
                c: &DMatrix::zeros(0, 0),
                p: &empty,
                q: &empty
            },
            &opts
        ),
        Err(LmiError::Empty)
    ));
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let o = LmiOptions {
            margin: bad,
            ..LmiOptions::default()
        };
        assert!(matches!(
            solve_crm_gain(
                &CrmLmi {
                    a: &a,
                    c: &c,
                    p: &pm,
                    q: &q
                },
                &o
            ),
            Err(LmiError::InvalidOption { what: "margin", .. })
        ));
    }
    assert!(matches!(
        elimination_condition(&CrmLmi {
            a: &a,
            c: &c_bad,
            p: &pm,
            q: &q
        }),
        Err(LmiError::Input(InputFault::DimensionMismatch { .. }))
    ));
    // Errors render with their numbers.
    let msg = solve_crm_gain(
        &CrmLmi {
            a: &a,
            c: &c,
            p: &p_indef,
            q: &q,
        },
        &opts,
    )
    .unwrap_err()
    .to_string();
    assert!(msg.contains("-1e0"), "{msg}");
}

#[test]
fn no_outputs_means_w0_must_already_be_negative() {
    // p = 0: L is n x 0, nothing to choose; the elimination value is lambda_max(W0).
    let mut rng = Rng::new(6);
    let n = 3;
    let a = hurwitz(&mut rng, n, 0.5);
    let q0 = rng.spd(n, 0.2);
    let pm = lyapunov(&a, &q0).unwrap().p;
    let q = &q0 * 0.5;
    let c = DMatrix::zeros(0, n);
    let lmi = CrmLmi {
        a: &a,
        c: &c,
        p: &pm,
        q: &q,
    };
    let e = elimination_condition(&lmi).unwrap();
    assert!((e - max_eig(&(&q0 * -0.5))).abs() < 1e-10 * q0.norm());
    let g = solve_crm_gain(&lmi, &LmiOptions::default()).unwrap();
    assert_eq!(g.l.shape(), (n, 0));
    assert!(g.max_eig < 0.0);
    let q_bad = &q0 * 2.0;
    assert!(matches!(
        solve_crm_gain(
            &CrmLmi {
                a: &a,
                c: &c,
                p: &pm,
                q: &q_bad
            },
            &LmiOptions::default()
        ),
        Err(LmiError::Infeasible { .. })
    ));
}

// ------------------------------------------------------------------------------------------------
// The partial (non-strict) problem
// ------------------------------------------------------------------------------------------------

/// Independent check of a partial gain: `W T_2 = 0` (relative to `||W0||`), `W < 0` on the
/// orthogonal complement of `T_2` (original coordinates: negative definiteness on a complement
/// does not depend on which complement once `W T_2 = 0`), and `W <= 0` up to rounding.
fn check_partial(
    a: &DMatrix<f64>,
    c: &DMatrix<f64>,
    p: &DMatrix<f64>,
    q: &DMatrix<f64>,
    t2: &DMatrix<f64>,
    g: &PartialCrmGain,
) {
    let w = w_of(a, c, p, q, &g.l);
    let w0 = w_of(a, c, p, q, &DMatrix::zeros(a.nrows(), c.nrows()));
    let scale = w0.norm() + (p * &g.l * c).norm();
    let t2o = t2.clone().qr().q();
    // Forming W with a gain of this size commits ~n eps * scale; 1e-8 is the equality tolerance
    // relative to the balanced scale, of the same order relative to ||W0|| for these data.
    let eq = (&w * &t2o).norm() / scale;
    assert!(eq < 1e-8, "||W T_2|| / scale = {eq:e}");
    let t1 = right_annihilator(&t2o.transpose()).unwrap();
    let s11 = t1.transpose() * &w * &t1;
    let m11 = max_eig(&s11);
    assert!(m11 < 0.0, "strict block max eig {m11:e}");
    assert!(g.strict_max_eig <= -VERIFY_FRACTION * g.margin_used);
    let full = max_eig(&w);
    assert!(full <= 1e-8 * scale, "full max eig {full:e}");
}

/// A random problem with `M^T W0 M = diag(-1, ..., -1, 0)` in a chosen orthonormal basis `M` of
/// `ker C`: the last direction of `ker C` is exactly on the boundary.
#[allow(clippy::type_complexity)]
fn random_boundary(
    rng: &mut Rng,
    n: usize,
    p: usize,
) -> (
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
) {
    let c = rng.matrix(p, n);
    let pm = rng.spd(n, 0.3);
    let q = rng.spd(n, 0.0) * 0.1;
    let a0 = rng.matrix(n, n);
    let m = right_annihilator(&c).unwrap();
    let k = m.ncols();
    let mut target = -DMatrix::identity(k, k);
    target[(k - 1, k - 1)] = 0.0;
    let cur = m.transpose() * (&pm * &a0 + a0.transpose() * &pm + &q) * &m;
    let kk = (target - cur) * 0.5;
    // He(P P^{-1} M K M^T) = M (K + K^T) M^T adds exactly 2K = target - cur on M^T (.) M.
    let a = &a0 + pm.clone().try_inverse().unwrap() * &m * kk * m.transpose();
    let t2 = m.columns(k - 1, 1).into_owned();
    (a, c, pm, q, t2)
}

#[test]
fn partial_problem_on_random_boundary_cases() {
    let mut rng = Rng::new(7);
    for case in 0..15 {
        let n = rng.int(3, 8);
        let p = rng.int(1, n - 2);
        let (a, c, pm, q, t2) = random_boundary(&mut rng, n, p);
        let lmi = CrmLmi {
            a: &a,
            c: &c,
            p: &pm,
            q: &q,
        };
        let e = elimination_condition(&lmi).unwrap();
        // Exactly 0 in exact arithmetic; the construction commits ~1e-15.
        assert!(e.abs() < 1e-10, "case {case}: elimination {e:e}");
        assert!(matches!(
            solve_crm_gain(&lmi, &LmiOptions::default()),
            Err(LmiError::Infeasible { .. })
        ));
        // The data find the boundary direction themselves.
        let found = vanishing_directions(&lmi, 1e-9).unwrap();
        assert_eq!(found.ncols(), 1, "case {case}");
        let cos = (found.transpose() * &t2)[(0, 0)].abs();
        assert!((cos - 1.0).abs() < 1e-8, "case {case}: |cos| = {cos}");

        let g = solve_crm_gain_partial(&lmi, &t2, &LmiOptions::default()).unwrap();
        check_partial(&a, &c, &pm, &q, &t2, &g);
        assert_eq!(g.vanishing_dim, 1);

        // A known partial gain: the minimum-norm solution of the equality plus a Finsler term
        // (which does not disturb W T_2, since C^+ C T_2 = 0), rho grown until verified.
        let w0 = w_of(&a, &c, &pm, &q, &DMatrix::zeros(n, p));
        let gy = -(pseudo_inverse(&c.transpose()).unwrap() * &w0 * &t2); // L^T P T_2 = gy
        let pt2 = &pm * &t2;
        let l_eq = &pt2 * (pt2.transpose() * &pt2).try_inverse().unwrap() * gy.transpose();
        let fin = -(pm.clone().try_inverse().unwrap() * pseudo_inverse(&c).unwrap()) * 0.5;
        let t1 = right_annihilator(&t2.transpose()).unwrap();
        let mut rho = 1e-3;
        let known = loop {
            let l = &l_eq + &fin * rho;
            let w = w_of(&a, &c, &pm, &q, &l);
            if max_eig(&balanced(
                &(t1.transpose() * &w * &t1),
                &DMatrix::identity(n - 1, n - 1),
            )) < -1e-5 * g.scale * pm.norm()
            {
                break l;
            }
            rho *= 1.5;
            assert!(rho < 1e12, "case {case}: no known partial gain");
        };
        assert!(
            g.norm <= known.norm() * (1.0 + 1e-7),
            "case {case}: partial ||L|| = {:e} > known {:e}",
            g.norm,
            known.norm()
        );
    }
}

#[test]
fn partial_problem_errors() {
    let mut rng = Rng::new(8);
    let (n, p) = (5, 2);
    let (a, c, pm, q, t2) = random_boundary(&mut rng, n, p);
    let lmi = CrmLmi {
        a: &a,
        c: &c,
        p: &pm,
        q: &q,
    };
    // Not in ker C.
    let t_bad = DMatrix::from_fn(n, 1, |i, _| if i == 0 { 1.0 } else { 0.0 });
    assert!(matches!(
        solve_crm_gain_partial(&lmi, &t_bad, &LmiOptions::default()),
        Err(LmiError::VanishingNotInKernel { .. })
    ));
    // Rank deficient.
    let t_dup = DMatrix::from_fn(n, 2, |i, _| t2[(i, 0)]);
    assert!(matches!(
        solve_crm_gain_partial(&lmi, &t_dup, &LmiOptions::default()),
        Err(LmiError::VanishingRankDeficient {
            columns: 2,
            rank: 1
        })
    ));
    // Equality inconsistent: a direction of ker C where W0 is strictly negative.
    let m = right_annihilator(&c).unwrap();
    let t_neg = m.columns(0, 1).into_owned();
    match solve_crm_gain_partial(&lmi, &t_neg, &LmiOptions::default()) {
        Err(LmiError::EqualityInconsistent { residual, .. }) => assert!(residual > 1e-3),
        other => panic!("expected EqualityInconsistent, got {other:?}"),
    }
    // An empty vanishing set is the strict problem, infeasible here.
    assert!(matches!(
        solve_crm_gain_partial(&lmi, &DMatrix::zeros(n, 0), &LmiOptions::default()),
        Err(LmiError::Infeasible { .. })
    ));
}

#[test]
fn partial_with_empty_vanishing_set_matches_strict_solve() {
    let mut rng = Rng::new(9);
    let (a, c, pm, q) = random_feasible(&mut rng, 5, 2);
    let lmi = CrmLmi {
        a: &a,
        c: &c,
        p: &pm,
        q: &q,
    };
    let g = solve_crm_gain(&lmi, &LmiOptions::default()).unwrap();
    let gp = solve_crm_gain_partial(&lmi, &DMatrix::zeros(5, 0), &LmiOptions::default()).unwrap();
    // Same SDP: identical up to the solver's run (deterministic), so equal to rounding.
    assert!((&g.l - &gp.l).norm() <= 1e-12 * g.l.norm());
    assert_eq!(gp.vanishing_dim, 0);
    assert_eq!(gp.equality_residual, 0.0);
}
