use std::panic::{catch_unwind, AssertUnwindSafe};

use super::fixture::{self, m, Example};
use super::*;

fn print(name: &str, d: &OuterDesign) {
    eprintln!(
        "== {name}: case {:?}, Theorem 5 {:?} via {:?} ((3.76) = {:e}, (3.81) = {:e})",
        d.case, d.theorem5.strictness, d.theorem5.route, d.theorem5.cond_376, d.theorem5.cond_381
    );
    eprintln!(
        "   X_D = {:?} ({:?})\n   P_g = {:?}, cond {:e}\n   S_g = {:?}\n   L_g = {:?}\n   L_y = {:?}",
        d.x_d.as_slice(),
        d.x_d_source,
        d.p_g.as_slice(),
        d.p_g_cond,
        d.s_g.as_slice(),
        d.l_g.as_slice(),
        d.l_y.as_slice()
    );
    eprintln!(
        "   Abar_m abscissa {:e}, closed loop abscissa {:e}, cross-term residual {:e}, rates {:?}",
        d.forward.spectral_abscissa,
        d.closed_loop.spectral_abscissa,
        d.cross_term_residual,
        d.outer_rates
    );
    for c in &d.checks {
        eprintln!(
            "   [{}{}] {} = {:e} {} {:e}",
            if c.holds { "ok" } else { "FAIL" },
            if c.hard { "" } else { ", soft" },
            c.name,
            c.value,
            c.relation,
            c.bound
        );
    }
    for n in &d.notes {
        eprintln!("   note: {n}");
    }
}

fn design(name: &str, ex: &Example) -> OuterDesign {
    match design_outer(&ex.input()) {
        Ok(d) => {
            print(name, &d);
            d
        }
        Err(e) => panic!("{name}: {e}"),
    }
}

fn assert_certified(d: &OuterDesign) {
    assert!(d.failed_hard().is_empty(), "{:?}", d.failed_hard());
    assert!(d.cross_term_residual <= 1e-9, "{:e}", d.cross_term_residual);
    assert!(d.closed_loop.spectral_abscissa < 0.0);
    assert!(d.forward.spectral_abscissa < 0.0);
    let (lo, _) = numeric::symmetric_min_max(&d.p_g).unwrap();
    assert!(lo > 0.0);
}

fn eig_sorted(m: &Mat) -> Vec<Complex<f64>> {
    let mut e = numeric::eigenvalues(m).unwrap();
    e.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
    e
}

/// The closed loop's spectrum is that of Abar_m and of the error dynamics (3.83) together (the
/// loop is block triangular in the coordinates [e_x; e_g; xbar_m]): an independent check of the
/// assembly of the closed-loop matrix.
fn assert_spectrum_splits(ex: &Example, d: &OuterDesign) {
    let inp = ex.input();
    let n = d.dims.n;
    let ng = d.dims.n_g;
    let mut ae = Mat::zeros(n + ng, n + ng);
    ae.view_mut((0, 0), (n, n))
        .copy_from(&(inp.a + inp.l * inp.c));
    ae.view_mut((0, n), (n, ng))
        .copy_from(&(inp.b_cmd * &d.s_g * inp.c_g + inp.b_d));
    ae.view_mut((n, 0), (ng, n))
        .copy_from(&(inp.b_g + &d.l_y * inp.c));
    ae.view_mut((n, n), (ng, ng))
        .copy_from(&(inp.a_g + &d.l_g * inp.c_g));
    let mut want: Vec<Complex<f64>> = eig_sorted(&ae);
    want.extend(eig_sorted(&d.forward.a_bar_m));
    want.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
    let got = eig_sorted(&d.closed_loop.a);
    assert_eq!(got.len(), want.len());
    // Greedy matching (eigenvalues of the whole matrix are perturbed by its conditioning).
    let scale = d.closed_loop.a.norm().max(1.0);
    let mut used = vec![false; want.len()];
    for z in &got {
        let (j, dist) = want
            .iter()
            .enumerate()
            .filter(|(j, _)| !used[*j])
            .map(|(j, w)| (j, (z - w).norm()))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        used[j] = true;
        assert!(
            dist <= 1e-6 * scale,
            "eigenvalue {z} unmatched (distance {dist:e})"
        );
    }
}

/// Type 1 (Corollary 2): the DC gain from z_g,cmd to the plant's z_g = C_gz x_g is I.
fn assert_dc_gain(d: &OuterDesign) {
    let cl = &d.closed_loop;
    let n = d.dims.n;
    let ng = d.dims.n_g;
    let tot = cl.a.nrows();
    let mut cz = Mat::zeros(d.dims.n_eg, tot);
    cz.view_mut((0, n), (d.dims.n_eg, ng)).copy_from(&d.c_gz);
    let x = numeric::inverse(&cl.a).unwrap() * &cl.b;
    let g = -(cz * x);
    let err = (&g - Mat::identity(d.dims.n_eg, d.dims.n_eg)).norm();
    assert!(err < 1e-6, "DC gain {g}");
}

#[test]
fn pendulum_corrected_formulas_certify() {
    let ex = fixture::from_spec("pendulum.spec", "cart");
    let d = design("pendulum", &ex);
    assert_certified(&d);
    assert_eq!(d.case, OuterCase::I);
    // A_g = 0: (3.76) and (3.81) are exactly zero (THESIS-NOTES C), Remark 16.
    assert_eq!(d.theorem5.strictness, Strictness::NonStrict);
    assert_eq!(d.vanishing.ncols(), 1);
    assert!(matches!(d.l_g_solve, LgSolve::Partial(_)));
    assert!(matches!(d.x_d_source, XdSource::AutoSdp { .. }));
    assert!(d.p_g_cond < 100.0, "cond(P_g) {}", d.p_g_cond);
    assert!(d.notes.iter().any(|n| n.contains("e_gy -> 0")));
    assert_spectrum_splits(&ex, &d);
    assert_dc_gain(&d);
}

#[test]
fn pendulum_printed_formulas_fail_the_cross_term_certificate() {
    let ex = fixture::from_spec("pendulum.spec", "cart");
    match design_outer_printed(&ex.input()) {
        Err(OuterError::CertificateFailed { failed, design }) => {
            let ct = failed
                .iter()
                .find(|c| c.name.starts_with("cross-term"))
                .expect("the cross-term check is among the failures");
            eprintln!("printed: cross-term residual {:e}", ct.value);
            assert!(ct.value > 1e-2, "{:e}", ct.value);
            assert_eq!(design.formulas, Formulas::Printed);
            // The printed X_D12 = 0.0086621 (Sec. 3.7.1, P_Lambda = 0.025 I) is exactly what the
            // uncorrected (3.53) gives: Pi_A, Pi_B, P and X_D12 follow the thesis.
            let x12 = design.x_d[(0, 1)].abs();
            assert!((x12 - 0.0086621).abs() < 1e-6, "X_D12 = {x12}");
        }
        other => panic!("expected a failed certificate, got {other:?}"),
    }
    // With the thesis's own X_D and P_Lambda (Sec. 3.7.1) the printed formulas leave the ~10 %
    // residual of THESIS-NOTES A.
    let mut thesis = ex.clone();
    thesis.knobs.x_d = Some(m(2, 2, &[1.0001, 0.0086621, 0.0086621, 1.0]));
    match design_outer_printed(&thesis.input()) {
        Err(OuterError::CertificateFailed { design, .. }) => {
            let r = (&design.b_g + &design.l_y * &thesis.plant.c).transpose() * &design.p_g
                + &thesis.inner.p_x
                    * (&thesis.plant.b_cmd * &design.s_g * &design.c_g + &design.b_d);
            let vs_coupling = r.norm() / (&thesis.inner.p_x * &design.b_d).norm();
            eprintln!(
                "printed, thesis X_D: residual {:e} (relative to ||P_x B_d||: {vs_coupling:e})",
                design.cross_term_residual
            );
            assert!(design.cross_term_residual > 1e-3);
        }
        other => panic!("{:?}", other.map(|d| d.cross_term_residual)),
    }
    // The corrected X_D12 is different (it carries P_x).
    let d = design_outer(&ex.input()).unwrap();
    assert!((d.x_d[(0, 1)].abs() - 0.0086621).abs() > 1e-3);
}

#[test]
fn b747_printed_and_corrected_coincide_with_b_d_zero() {
    let ex = fixture::from_spec("b747.spec", "longitudinal");
    let d = design("b747", &ex);
    assert_certified(&d);
    assert_eq!(d.theorem5.strictness, Strictness::NonStrict);
    assert!(matches!(d.x_d_source, XdSource::Given { .. }));
    assert_eq!(d.x_d, m(2, 2, &[100.0, 0.0, 0.0, 100.0]));
    let p = design_outer_printed(&ex.input()).unwrap();
    assert!((&p.s_g - &d.s_g).norm() <= 1e-12 * d.s_g.norm());
    assert!((&p.l_y - &d.l_y).norm() <= 1e-12 * d.l_y.norm());
    assert_spectrum_splits(&ex, &d);
    assert_dc_gain(&d);
}

#[test]
fn ghv_longitudinal_certifies() {
    let ex = fixture::from_spec("ghv.spec", "longitudinal");
    let d = design("ghv longitudinal", &ex);
    assert_certified(&d);
    assert_eq!(d.theorem5.strictness, Strictness::NonStrict);
    assert_spectrum_splits(&ex, &d);
    assert_dc_gain(&d);
}

#[test]
fn ghv_lateral_is_strict_and_well_conditioned() {
    let ex = fixture::from_spec("ghv.spec", "lateral");
    let d = design("ghv lateral", &ex);
    assert_certified(&d);
    // THESIS-NOTES C: (3.76) = -9.7e-7, holds barely.
    assert_eq!(d.theorem5.route, Theorem5Route::StablePbar22);
    assert!(
        (d.theorem5.cond_376 + 9.7e-7).abs() < 0.02e-6,
        "{}",
        d.theorem5.cond_376
    );
    assert_eq!(d.vanishing.ncols(), 0);
    assert!(matches!(d.l_g_solve, LgSolve::Strict(_)));
    // THESIS-NOTES A: the printed X_D gives cond ~1e22 with the corrected formula.
    // The SDP's optimum is 2 (to 7e-5 with the spec's current lateral weights).
    assert!(d.p_g_cond <= 2.0 * (1.0 + 1e-3), "cond(P_g) {}", d.p_g_cond);
    assert_spectrum_splits(&ex, &d);
    assert_dc_gain(&d);
    // The printed formula does not cancel the cross term (B_d != 0 here too).
    match design_outer_printed(&ex.input()) {
        Err(OuterError::CertificateFailed { failed, .. }) => {
            assert!(failed.iter().any(|c| c.name.starts_with("cross-term")));
        }
        other => panic!(
            "expected a failed certificate, got {:?}",
            other.map(|d| d.cross_term_residual)
        ),
    }
}

#[test]
fn the_printed_ghv_lateral_x_d_is_kept_but_its_x12_replaced() {
    // A.3.2's X_D with P_Lambda = diag(1000, 1): X_D12 is replaced by (3.53), which leaves it
    // indefinite (THESIS-NOTES A's cond ~1e22 is this matrix on the edge of definiteness).
    let mut ex = fixture::from_spec("ghv.spec", "lateral");
    ex.knobs.x_d = Some(m(2, 2, &[10.408, -6.3861, -6.3861, 100.0]));
    match design_outer(&ex.input()) {
        Err(OuterError::XdNotPositiveDefinite { min_eig, x12, .. }) => {
            assert!(min_eig < 0.0 && x12 > 6.3861);
        }
        Err(OuterError::PgConditioning { cond, .. }) => assert!(cond > 1e12),
        other => panic!("unexpected {:?}", other.map(|d| d.p_g_cond)),
    }
}

/// Case I with a non-empty P_N block (p - n + p_g = 1), B_d != 0, and a stable unmeasured outer
/// state: Theorem 5 holds strictly through Pbar_22 (Case i).
fn case_i_with_p_n(a_g11: f64, b_gd: Mat) -> Example {
    p_n_plant(
        m(3, 3, &[a_g11, 0.0, 0.0, 0.2, -1.0, 0.0, 0.0, 0.0, 0.0]),
        b_gd,
    )
}

fn p_n_plant(a_g: Mat, b_gd: Mat) -> Example {
    fixture::custom(
        m(2, 2, &[-1.0, 1.0, 1.0, -2.0]),
        m(2, 1, &[0.0, 1.0]),
        m(1, 2, &[0.0, 1.0]),
        m(1, 2, &[0.0, 1.0]),
        a_g,
        m(3, 2, &[1.0, 0.0, 0.0, 1.0, 1.0, 1.0]),
        b_gd,
        m(2, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0]),
        m(1, 3, &[0.0, 0.0, 1.0]),
        1.0,
    )
}

#[test]
fn case_i_with_a_p_n_block_is_strict() {
    let ex = case_i_with_p_n(-0.5, m(2, 3, &[0.5, 0.0, 0.0, 0.0, 0.2, 0.1]));
    let d = design("case I, P_N", &ex);
    assert_certified(&d);
    assert_eq!(d.case, OuterCase::I);
    assert_eq!(d.p_n.shape(), (1, 1));
    assert_eq!(d.theorem5.route, Theorem5Route::StablePbar22);
    assert!(d.theorem5.cond_376 < 0.0);
    assert_eq!(d.vanishing.ncols(), 0);
    // (3.42) strictly, with the decay rate imposed in the SDP.
    assert!(d.outer_rates.iter().all(|&r| r < 0.0));
    assert!(d.closed_loop.error_spectral_abscissa < 0.0);
    // With A_g + L_g C_g Hurwitz, e_g -> 0 (Theorem 6), not only e_gy.
    let (ab, _) = xd::abscissa(&(&d.a_g + &d.l_g * &d.c_g)).unwrap();
    assert!(ab < 0.0);
    assert_spectrum_splits(&ex, &d);
    assert_dc_gain(&d);
    // The P_N block is arbitrary (Sec. 3.2.4): a user P_Lambda with P_N = 7 certifies too.
    let mut ex2 = ex.clone();
    let mut pl = Mat::identity(3, 3);
    pl[(2, 2)] = 7.0;
    ex2.knobs.p_lambda = Some(pl);
    let d2 = design_outer(&ex2.input()).unwrap();
    assert_eq!(d2.p_n, m(1, 1, &[7.0]));
    assert!(d2.cross_term_residual <= 1e-9);
}

#[test]
fn case_ii_with_a_p_n_block_certifies() {
    // n_p = 3, two measured and two regulated inner outputs: n - p = 1 < n_ep = 2 (Case II,
    // right inverse in (3.38)); n_g = 3, p_g = 2: P_N is 1x1.
    let ex = fixture::custom(
        m(3, 3, &[-1.0, 0.5, 0.2, 0.3, -2.0, 0.1, 0.4, 0.2, -1.5]),
        m(3, 2, &[0.0, 0.0, 1.0, 0.0, 0.0, 1.0]),
        m(2, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0]),
        m(2, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0]),
        m(3, 3, &[-0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        m(3, 3, &[1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0]),
        m(3, 3, &[0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0]),
        m(2, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0]),
        m(2, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0]),
        1.0,
    );
    let d = design("case II, P_N", &ex);
    assert_certified(&d);
    assert_eq!(d.case, OuterCase::II);
    assert_eq!(d.dims.n - d.dims.p, 1);
    assert_eq!(d.dims.n_ep, 2);
    assert_eq!(d.p_n.shape(), (1, 1));
    assert_eq!(d.s_g.shape(), (2, 2));
    assert_spectrum_splits(&ex, &d);
    assert_dc_gain(&d);
}

#[test]
fn an_unstable_unmeasured_outer_state_fails_theorem_5_by_name() {
    // A_g11 = +0.5 on the unmeasured direction and B_d = 0 (so X_D12 = 0 and (3.81) = 0):
    // Pbar_22 is unstable and Case ii cannot help.
    let ex = case_i_with_p_n(0.5, Mat::zeros(2, 3));
    match design_outer(&ex.input()) {
        Err(
            e @ OuterError::Theorem5 {
                cond_376, cond_381, ..
            },
        ) => {
            let msg = e.to_string();
            assert!(msg.contains("Theorem 5") && msg.contains("(3.76)") && msg.contains("(3.81)"));
            assert!((cond_376 - 0.5).abs() < 1e-9, "{cond_376}");
            assert!(cond_381.abs() < 1e-12);
        }
        other => panic!(
            "expected Theorem 5 to fail, got {:?}",
            other.map(|d| d.theorem5)
        ),
    }
}

/// Inputs with valid shapes but placeholder inner matrices, for the structural rejections that
/// come before any solve.
struct Dummy {
    a: Mat,
    b: Mat,
    b_cmd: Mat,
    c: Mat,
    k_x: Mat,
    s1: Mat,
    p_x: Mat,
    l: Mat,
    n: Mat,
    mm: Mat,
    x: Mat,
    b_d: Mat,
    b_g: Mat,
    a_g: Mat,
    c_g: Mat,
    c_gz: Mat,
    q_f: Mat,
    r_f: Mat,
}

impl Dummy {
    fn new(pl: fixture::Plant) -> Dummy {
        let n = pl.a.nrows();
        let mm = pl.b.ncols();
        let p = pl.c.nrows();
        let ng = pl.a_g.nrows();
        let neg = pl.c_gz.nrows();
        let ne = pl.b_cmd.ncols();
        Dummy {
            k_x: Mat::zeros(n, mm),
            s1: Mat::zeros(mm, p),
            p_x: Mat::identity(n, n),
            l: Mat::zeros(n, p),
            n: Mat::zeros(n - mm, n),
            mm: numeric::right_annihilator(&pl.c).unwrap(),
            x: Mat::identity(n - mm, n - mm),
            q_f: Mat::identity(n + ng + neg, n + ng + neg),
            r_f: Mat::identity(ne, ne),
            a: pl.a,
            b: pl.b,
            b_cmd: pl.b_cmd,
            c: pl.c,
            b_d: pl.b_d,
            b_g: pl.b_g,
            a_g: pl.a_g,
            c_g: pl.c_g,
            c_gz: pl.c_gz,
        }
    }
    fn input(&self) -> OuterInput<'_> {
        OuterInput {
            a: &self.a,
            b: &self.b,
            b_cmd: &self.b_cmd,
            c: &self.c,
            k_x: &self.k_x,
            s1: &self.s1,
            p_x: &self.p_x,
            l: &self.l,
            n: &self.n,
            m: &self.mm,
            x: &self.x,
            b_d: &self.b_d,
            b_g: &self.b_g,
            a_g: &self.a_g,
            c_g: &self.c_g,
            c_gz: &self.c_gz,
            q_f: &self.q_f,
            r_f: &self.r_f,
            x_d: None,
            p_lambda: None,
            q_g: None,
        }
    }
}

#[test]
fn case_iii_is_rejected_by_name() {
    // n_p = 3 with one measured state: n - p = 2 > n_ep = 1.
    let pl = fixture::augment(
        &m(3, 3, &[-1.0, 1.0, 0.0, 0.0, -1.0, 1.0, 0.0, 0.0, -1.0]),
        &m(3, 1, &[0.0, 0.0, 1.0]),
        &m(1, 3, &[0.0, 0.0, 1.0]),
        &m(1, 3, &[0.0, 0.0, 1.0]),
        &Mat::zeros(3, 3),
        &Mat::identity(3, 3),
        &Mat::zeros(3, 3),
        &m(1, 3, &[1.0, 0.0, 0.0]),
        &m(1, 3, &[1.0, 0.0, 0.0]),
    );
    let dm = Dummy::new(pl);
    let e = design_outer(&dm.input()).unwrap_err();
    assert_eq!(
        e,
        OuterError::CaseIII {
            n_minus_p: 2,
            n_ep: 1
        }
    );
    assert!(e.to_string().contains("Case III"));
}

/// With a given X_D the parametrisation of Sec. 3.2 is needed, and Appendix C's case has none;
/// with `X_D = auto` P_g is solved for directly (tests/synth_general.rs).
#[test]
fn appendix_c_case_with_a_given_x_d_is_rejected_by_name() {
    // The pendulum with a single outer state: n - p = 1 >= n_g = 1.
    let pl = fixture::augment(
        &m(2, 2, &[-2.0, -1.0, -1.0, -1.0]),
        &m(2, 1, &[1.0, 1.0]),
        &m(1, 2, &[0.0, 1.0]),
        &m(1, 2, &[0.0, 1.0]),
        &Mat::zeros(1, 1),
        &m(1, 2, &[0.0, 1.0]),
        &Mat::zeros(2, 1),
        &m(1, 1, &[1.0]),
        &m(1, 1, &[1.0]),
    );
    let dm = Dummy::new(pl);
    let x_d = Mat::identity(1, 1);
    let mut inp = dm.input();
    inp.x_d = Some(&x_d);
    let e = design_outer(&inp).unwrap_err();
    assert_eq!(
        e,
        OuterError::AppendixC {
            n_minus_p: 1,
            n_g: 1
        }
    );
    assert!(e.to_string().contains("Appendix C"));
}

/// A given X_D needs P (3.48), which needs (3.44) at full rank. (With `X_D = auto` the same
/// plant fails (3.41) with P_g > 0 instead: tests/synth_general.rs.)
#[test]
fn outer_measurements_that_only_integrate_inner_ones_fail_the_rank_condition() {
    // Pendulum with x_g = [theta, x] measured through x only: Pi_A = M^T B_g^T = [1 0] (theta
    // integrates theta_dot), Pi_B^T = [1 0]: (3.44) has rank 1 < 2.
    let pl = fixture::augment(
        &m(2, 2, &[-2.0, -1.0, -1.0, -1.0]),
        &m(2, 1, &[1.0, 1.0]),
        &m(1, 2, &[0.0, 1.0]),
        &m(1, 2, &[0.0, 1.0]),
        &Mat::zeros(2, 2),
        &Mat::identity(2, 2),
        &Mat::zeros(2, 2),
        &m(1, 2, &[0.0, 1.0]),
        &m(1, 2, &[0.0, 1.0]),
    );
    let dm = Dummy::new(pl);
    let x_d = Mat::identity(2, 2);
    let mut inp = dm.input();
    inp.x_d = Some(&x_d);
    match design_outer(&inp) {
        Err(OuterError::RankCondition344 {
            rows, cols, rank, ..
        }) => {
            assert_eq!((rows, cols, rank), (2, 2, 1));
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_positive_definite_q_g_in_the_non_strict_case_is_refused() {
    let mut ex = fixture::from_spec("pendulum.spec", "cart");
    ex.knobs.q_g = Some(Mat::identity(2, 2));
    match design_outer(&ex.input()) {
        Err(OuterError::Lmi { source, .. }) => eprintln!("refused: {source}"),
        other => panic!("{:?}", other.map(|d| d.checks)),
    }
}

#[test]
fn a_user_q_g_vanishing_on_ker_c_g_is_accepted() {
    let mut ex = fixture::from_spec("pendulum.spec", "cart");
    // C_g = [1 1]: Q_g = C_g^T C_g vanishes on ker C_g.
    ex.knobs.q_g = Some(m(2, 2, &[1.0, 1.0, 1.0, 1.0]));
    let d = design_outer(&ex.input()).unwrap();
    assert!(d.q_g_given);
    assert_eq!(d.vanishing.ncols(), 1);
    assert!(d.cross_term_residual <= 1e-9);
}

#[test]
fn p_lambda_must_be_block_diagonal() {
    let mut ex = case_i_with_p_n(-0.5, m(2, 3, &[0.5, 0.0, 0.0, 0.0, 0.2, 0.1]));
    ex.knobs.p_lambda = Some(m(3, 3, &[1.0, 0.5, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]));
    assert!(matches!(
        design_outer(&ex.input()),
        Err(OuterError::PLambda { .. })
    ));
}

#[test]
fn a_user_forward_gain_replaces_the_lqr() {
    let ex = fixture::from_spec("pendulum.spec", "cart");
    let d = design_outer(&ex.input()).unwrap();
    let opts = OuterOptions {
        forward_gain: Some(&d.forward.k_bar * 1.0),
        ..OuterOptions::default()
    };
    let d2 = design_outer_with(&ex.input(), &opts).unwrap();
    assert_eq!(d2.forward.lqr_residual, None);
    assert_eq!(d2.forward.k_bar, d.forward.k_bar);
    let bad = OuterOptions {
        forward_gain: Some(Mat::zeros(2, 2)),
        ..OuterOptions::default()
    };
    assert!(matches!(
        design_outer_with(&ex.input(), &bad),
        Err(OuterError::Input(InputFault::DimensionMismatch { .. }))
    ));
}

#[test]
fn bad_inputs_are_errors() {
    let ex = fixture::from_spec("pendulum.spec", "cart");
    let mut bad = ex.clone();
    bad.plant.b_d[(0, 0)] = f64::NAN;
    assert!(matches!(
        design_outer(&bad.input()),
        Err(OuterError::Input(InputFault::NonFinite { what: "B_d", .. }))
    ));
    let mut bad = ex.clone();
    bad.plant.c_gz = Mat::zeros(1, 3);
    assert!(matches!(
        design_outer(&bad.input()),
        Err(OuterError::Input(InputFault::DimensionMismatch {
            what: "C_gz",
            ..
        }))
    ));
    let mut bad = ex.clone();
    bad.inner.m = Mat::identity(3, 1);
    bad.inner.m[(0, 0)] = 0.0;
    bad.inner.m[(1, 0)] = 1.0;
    assert!(matches!(
        design_outer(&bad.input()),
        Err(OuterError::NotAnnihilator { .. })
    ));
}

/// Deterministic pseudo-random numbers (xorshift).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
    fn mat(&mut self, r: usize, c: usize) -> Mat {
        Mat::from_fn(r, c, |_, _| {
            let v = self.next();
            if v.abs() < 0.2 {
                0.0
            } else {
                v * 3.0
            }
        })
    }
}

#[test]
fn random_inputs_never_panic() {
    let mut rng = Rng(0x9e3779b97f4a7c15);
    let base = fixture::from_spec("pendulum.spec", "cart");
    let mut ok = 0;
    for it in 0..60 {
        let mut ex = base.clone();
        // Perturb the outer data (keeps the shapes), sometimes wildly, sometimes with NaN/inf.
        ex.plant.a_g = rng.mat(2, 2);
        ex.plant.b_g = &ex.plant.b_g + rng.mat(2, 3) * 0.5;
        ex.plant.b_d = rng.mat(3, 2);
        ex.plant.c_g = rng.mat(1, 2);
        if it % 7 == 0 {
            ex.plant.c_g[(0, 0)] = f64::INFINITY;
        }
        if it % 5 == 0 {
            ex.knobs.x_d = Some(rng.mat(2, 2));
        }
        if it % 3 == 0 {
            ex.knobs.p_lambda = Some(rng.mat(2, 2));
        }
        let r = catch_unwind(AssertUnwindSafe(|| design_outer(&ex.input())));
        match r {
            Ok(Ok(d)) => {
                ok += 1;
                assert!(d.cross_term_residual <= 1e-9);
            }
            Ok(Err(_)) => {}
            Err(_) => panic!("panicked on iteration {it}"),
        }
    }
    eprintln!("{ok} of 60 random outer loops certified");
}

#[test]
fn case_ii_of_sec_3_2_4_cross_term_route() {
    // An unstable unmeasured outer state seen by the measured g3: here Pbar_22 = a11 - a31 =
    // 0.2 is not Hurwitz, so (3.42) can only hold through the coupling, (3.81) < 0 (Case ii,
    // X_D22 small). Its sign flips with B_d: one sign certifies by that route, the other fails
    // Theorem 5.
    let mut routes = Vec::new();
    for sign in [1.0, -1.0] {
        // g3' = 0.3 g1 + ...: the measured g3 sees the unmeasured g1, so Pbar_21 != 0.
        let ex = p_n_plant(
            m(3, 3, &[0.5, 0.0, 0.0, 0.2, -1.0, 0.0, 0.3, 0.0, 0.0]),
            m(2, 3, &[0.5 * sign, 0.0, 0.0, 0.0, 0.2, 0.1]),
        );
        match design_outer(&ex.input()) {
            Ok(d) => {
                print("case ii", &d);
                assert_certified(&d);
                assert_eq!(d.theorem5.route, Theorem5Route::CrossTerm381);
                assert!(d.theorem5.cond_381 < 0.0);
                assert!(
                    (d.theorem5.cond_376 - 0.2).abs() < 1e-9,
                    "{}",
                    d.theorem5.cond_376
                );
                assert!(d.outer_rates.iter().all(|&r| r < 0.0));
                assert_spectrum_splits(&ex, &d);
                routes.push("cross-term");
            }
            Err(OuterError::Theorem5 { cond_381, .. }) => {
                assert!(cond_381 > 0.0);
                routes.push("fails");
            }
            Err(e) => panic!("{e}"),
        }
    }
    routes.sort();
    assert_eq!(routes, vec!["cross-term", "fails"]);
}

#[test]
fn full_outer_measurement_makes_3_42_vacuous() {
    // C_g = I: Pi_B is empty, P = [P_A Pi_A; P_N (...)], L_g by the strict LMI.
    let ex = fixture::custom(
        m(2, 2, &[-1.0, 1.0, 1.0, -2.0]),
        m(2, 1, &[0.0, 1.0]),
        m(1, 2, &[0.0, 1.0]),
        m(1, 2, &[0.0, 1.0]),
        m(3, 3, &[0.0, 0.0, 0.0, 0.2, -1.0, 0.0, 0.0, 0.0, 0.0]),
        m(3, 2, &[1.0, 0.0, 0.0, 1.0, 1.0, 1.0]),
        m(2, 3, &[0.5, 0.0, 0.0, 0.0, 0.2, 0.1]),
        Mat::identity(3, 3),
        m(1, 3, &[0.0, 0.0, 1.0]),
        1.0,
    );
    let d = design("vacuous", &ex);
    assert_certified(&d);
    assert_eq!(d.theorem5.route, Theorem5Route::Vacuous);
    assert_eq!(d.pi_b.ncols(), 0);
    assert_eq!(d.p_n.shape(), (2, 2));
    assert!(matches!(d.l_g_solve, LgSolve::Strict(_)));
    assert_spectrum_splits(&ex, &d);
    assert_dc_gain(&d);
}

#[test]
fn summary_of_the_thesis_examples() {
    for (file, sub) in [
        ("pendulum.spec", "cart"),
        ("b747.spec", "longitudinal"),
        ("ghv.spec", "longitudinal"),
        ("ghv.spec", "lateral"),
    ] {
        let ex = fixture::from_spec(file, sub);
        let d = design_outer(&ex.input()).unwrap();
        let printed = match design_outer_printed(&ex.input()) {
            Ok(p) => p.cross_term_residual,
            Err(OuterError::CertificateFailed { design, .. }) => design.cross_term_residual,
            Err(e) => panic!("{e}"),
        };
        eprintln!(
            "SUMMARY {file}/{sub}: residual {:.2e} (printed {:.2e}), cond(P_g) {:.4e}, alpha(Abar_m) {:.6}, \
             S_g {:?}, L_g {:?}, alpha(closed loop) {:.6e}, (3.76) {:.4e}, {:?}",
            d.cross_term_residual,
            printed,
            d.p_g_cond,
            d.forward.spectral_abscissa,
            d.s_g.as_slice(),
            d.l_g.as_slice(),
            d.closed_loop.spectral_abscissa,
            d.theorem5.cond_376,
            d.theorem5.route
        );
    }
}

#[test]
fn state_feedback_inner_loop_has_empty_pi_a() {
    // p = n: M is n x 0, Pi_A and Pi_C are empty, S_g = 0 and L_y alone cancels the cross term.
    let plant = fixture::augment(
        &m(1, 1, &[-1.0]),
        &m(1, 1, &[1.0]),
        &m(1, 1, &[1.0]),
        &m(1, 1, &[1.0]),
        &m(2, 2, &[0.0, 0.0, 1.0, 0.0]),
        &m(2, 1, &[1.0, 0.0]),
        &m(1, 2, &[0.3, 0.0]),
        &m(1, 2, &[0.0, 1.0]),
        &m(1, 2, &[0.0, 1.0]),
    );
    let inner = fixture::inner_design(
        &plant,
        &Mat::from_diagonal(&nalgebra::DVector::from_vec(vec![1.0, 1.0])),
        &m(1, 1, &[0.1]),
        Some(&m(1, 1, &[1.0])),
        1.0,
    );
    let q_f = Mat::from_diagonal(&nalgebra::DVector::from_vec(vec![0.1, 0.1, 0.1, 0.1, 1.0]));
    let ex = Example {
        plant,
        inner,
        knobs: fixture::Knobs {
            q_f,
            r_f: m(1, 1, &[1.0]),
            x_d: None,
            p_lambda: None,
            q_g: None,
        },
        sub: None,
    };
    let d = design("n = p", &ex);
    assert_certified(&d);
    assert_eq!(d.pi_a.nrows(), 0);
    assert_eq!(d.case, OuterCase::II);
    assert_eq!(d.s_g.norm(), 0.0);
    assert_spectrum_splits(&ex, &d);
    assert_dc_gain(&d);
}
