//! Inner-loop synthesis (thesis Sec. 2.2) on the shipped specs and on plants built to break each
//! assumption. Golden numbers are the thesis's where it prints reproducible ones (GHV velocity K_x,
//! the rule behind the printed X22); elsewhere the theorem's conditions are asserted.

use hac_dsl::Spec;
use hac_synth::{self as synth, SynthError};

fn load(name: &str) -> Spec {
    hac_dsl::load(format!(
        "{}/../../specs/{name}.spec",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap_or_else(|e| panic!("{e}"))
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
}

#[test]
fn ghv_velocity_kx_matches_appendix_a() {
    let spec = load("ghv");
    let d = synth::synthesize_subsystem(spec.subsystem("velocity").unwrap()).unwrap();
    // Appendix A.1.2 prints 4-5 significant digits: 1e-3 relative is what the print supports.
    assert!(rel(d.inner.k_x[(0, 0)], -1.0184) < 1e-3, "{}", d.inner.k_x);
    assert!(rel(d.inner.k_x[(1, 0)], 0.3162) < 1e-3, "{}", d.inner.k_x);
    assert!(d.certificate.holds());
}

/// Every shipped subsystem's inner certificate holds, and the procedure's identities hold on the
/// final matrices (checked here independently of the certificate code).
#[test]
fn inner_certificates_hold_for_all_thesis_examples() {
    for (spec, sub) in [
        ("pendulum", "cart"),
        ("b747", "longitudinal"),
        ("ghv", "longitudinal"),
        ("ghv", "lateral"),
        ("ghv", "velocity"),
    ] {
        let s = load(spec);
        let d = synth::synthesize_subsystem(s.subsystem(sub).unwrap())
            .unwrap_or_else(|e| panic!("{spec}/{sub}: {e}"));
        assert!(
            d.certificate.holds(),
            "{spec}/{sub}: {:?}",
            d.certificate.failed_hard()
        );
        let (a, b, c) = (&d.plant.a, &d.plant.b, &d.plant.c);
        let i = &d.inner;
        // (2.16): P_x B = (S_1 C)^T, the KYP equality that makes the update law work.
        let kyp = (&i.p_x * b - (&i.s1 * c).transpose()).norm() / (&i.s1 * c).norm();
        assert!(kyp < 1e-9, "{spec}/{sub}: {kyp}");
        // (2.20) with the certified Q_x, recomputed here.
        let acl = a + &i.l * c;
        let lmi = &i.p_x * &acl + acl.transpose() * &i.p_x + &i.q_x * i.q_x_scale;
        let lmax = lmi.symmetric_eigenvalues().max();
        assert!(lmax < 0.0, "{spec}/{sub}: LMI max eig {lmax}");
        // A_m Hurwitz, P_x > 0.
        assert!(i.p_x.symmetric_eigenvalues().min() > 0.0);
        assert!(d.modes.reference_model.iter().all(|z| z.re < 0.0));
    }
}

/// THESIS-NOTES B: in every example H = 0, U = 0 and A32 is the transmission zero; the printed X22
/// follows X22 = M^T Q_x M / (2 |A32|). Reproducing it checks S_1, M, N_2 and A32 against the thesis.
#[test]
fn a32_is_the_transmission_zero_and_the_printed_x22_follows_the_rule() {
    for (spec, sub, zero, x22_printed) in [
        ("pendulum", "cart", -1.0, 10.0),
        ("b747", "longitudinal", -0.37278, 2199.0),
        ("ghv", "longitudinal", -0.24226, f64::NAN),
        ("ghv", "lateral", -0.07232, f64::NAN),
    ] {
        let s = load(spec);
        let d = synth::synthesize_subsystem(s.subsystem(sub).unwrap()).unwrap();
        let st = &d.inner.steps;
        assert!(
            st.h.norm() <= 1e-9 * st.g.norm().max(1.0),
            "{spec}/{sub}: H = {}",
            st.h
        );
        assert_eq!(st.u.norm(), 0.0, "{spec}/{sub}");
        // Printed zeros have 5 digits.
        assert!(
            rel(st.a32[(0, 0)], zero) < 1e-4,
            "{spec}/{sub}: A32 = {} vs {zero}",
            st.a32
        );
        let q = d.inner.q_x[(0, 0)]; // 2 Psi_max ||S_1 C||
        let rule = q / (2.0 * st.a32[(0, 0)].abs());
        if x22_printed.is_finite() {
            // The thesis rounds X22 to 4-5 digits (2198.8 is printed as 2199).
            assert!(
                rel(rule, x22_printed) < 1e-3,
                "{spec}/{sub}: rule {rule} vs printed {x22_printed}"
            );
        }
    }
}

/// The printed X lies exactly on the boundary of (2.43) (THESIS-NOTES B): the design backs off Q_x
/// by 0.1 % and says so.
#[test]
fn printed_x_on_the_boundary_is_backed_off_and_reported() {
    let s = load("pendulum");
    let d = synth::synthesize_subsystem(s.subsystem("cart").unwrap()).unwrap();
    assert!(
        d.inner.q_x_scale < 1.0 && d.inner.q_x_scale > 0.99,
        "{}",
        d.inner.q_x_scale
    );
    assert!(d
        .certificate
        .checks
        .iter()
        .any(|c| c.name.contains("requested Q_x") && !c.hard));
}

fn bad(body: &str) -> SynthError {
    bad_with(body, "[1]")
}

fn bad_with(body: &str, signs: &str) -> SynthError {
    let src = format!(
        "subsystem s {{\n{body}\n  design {{ rate = 100 Hz  uncertainty {{ sign_Lambda = {signs}  Psi_max = 1 }}\n    inner {{ Q = 1  R = 1  Gamma = 1 }} }}\n}}\n"
    );
    let spec = hac_dsl::compile("bad.spec", &src).unwrap_or_else(|e| panic!("{e}"));
    match synth::synthesize_subsystem(&spec.subsystems[0]) {
        Ok(_) => panic!("accepted:\n{src}"),
        Err(e) => e,
    }
}

fn assumption(e: &SynthError) -> &'static str {
    match e {
        SynthError::Assumption { id, .. } => id,
        other => panic!("not an assumption failure: {other}"),
    }
}

#[test]
fn uncontrollable_plant_is_rejected_as_1a() {
    let e = bad("  states inner [a, b]  inputs [u]\n  A_p = [-1, 0; 0, -2]  B_p = [1; 0]\n  measure a, b  regulate a");
    assert_eq!(assumption(&e), "1'A", "{e}");
    assert!(e.to_string().contains("-2"), "{e}");
}

#[test]
fn unobservable_plant_is_rejected_as_1b() {
    let e = bad("  states inner [a, b]  inputs [u]\n  A_p = [-1, 0; 1, -2]  B_p = [1; 0]\n  measure a  regulate a");
    assert_eq!(assumption(&e), "1'B", "{e}");
}

#[test]
fn cb_rank_deficient_plant_is_rejected_as_1c() {
    let e = bad("  states inner [x1, x2]  inputs [u]\n  A_p = [0, 1; -1, -1]  B_p = [0; 1]\n  measure x1  regulate x1");
    assert_eq!(assumption(&e), "1'C", "{e}");
    assert!(e.to_string().contains("CB has rank 0 < m = 1"), "{e}");
}

#[test]
fn unstable_transmission_zero_is_rejected_as_1d() {
    // G(s) = (s - 1) / ((s + 1)(s + 2)) in controllable canonical form.
    let e = bad("  states inner [x1, x2]  inputs [u]\n  A_p = [0, 1; -2, -3]  B_p = [0; 1]  C_p = [-1, 1]  C_pz = [-1, 1]");
    assert_eq!(assumption(&e), "1'D", "{e}");
    assert!(e.to_string().contains("transmission zero at +1.0"), "{e}");
}

#[test]
fn wide_plant_is_rejected_as_unsupported() {
    let e = bad_with("  states inner [x1]  inputs [u1, u2, u3]\n  A_p = -1  B_p = [1, 1, 1]\n  measure x1  regulate x1", "[1, 1, 1]");
    assert!(matches!(e, SynthError::Unsupported { .. }), "{e}");
    assert!(e.to_string().contains("wide"), "{e}");
}

/// The pendulum's printed X with a hundredfold Psi_max: (2.43) only admits Psi_max up to about 10,
/// so the LMI (2.20) with Q_x of (2.55) is infeasible.
#[test]
fn too_large_psi_max_makes_the_lmi_infeasible() {
    let path = format!("{}/../../specs/pendulum.spec", env!("CARGO_MANIFEST_DIR"));
    let src = std::fs::read_to_string(path)
        .unwrap()
        .replace("Psi_max = 10 }", "Psi_max = 1000 }");
    let spec = hac_dsl::compile("pendulum.spec", &src).unwrap();
    let e = synth::synthesize_subsystem(&spec.subsystems[0]).expect_err("must be rejected");
    let msg = e.to_string();
    assert!(msg.contains("Psi_max") && msg.contains("(2.43)"), "{msg}");
}

/// Each step of the 10-step procedure (Sec. 2.2.2) satisfies its defining property on the four
/// thesis examples. Identities the construction makes exact are held to 1e-9 relative.
#[test]
fn every_step_of_the_procedure_on_the_thesis_examples() {
    let close = |x: f64, what: &str, case: &str| assert!(x < 1e-9, "{case}: {what} = {x:e}");
    for (spec, sub) in [
        ("pendulum", "cart"),
        ("b747", "longitudinal"),
        ("ghv", "longitudinal"),
        ("ghv", "lateral"),
    ] {
        let case = format!("{spec}/{sub}");
        let s = load(spec);
        let d = synth::synthesize_subsystem(s.subsystem(sub).unwrap()).unwrap();
        let (a, b, c, bc) = (&d.plant.a, &d.plant.b, &d.plant.c, &d.plant.b_cmd);
        let (n, m, p) = (d.dims.n, d.dims.m, d.dims.p);
        let st = &d.inner.steps;
        let eye = |k: usize| nalgebra::DMatrix::<f64>::identity(k, k);
        let r = |x: nalgebra::DMatrix<f64>, y: f64| x.norm() / y.max(1e-300);
        // 1. S_1 is a left inverse of CB (2.17).
        close(r(&d.inner.s1 * c * b - eye(m), 1.0), "S_1 C B - I", &case);
        // 2. Annihilators: B^perp^T B = 0, C M = 0, both orthonormal.
        close(r(&st.b_perp_t * b, b.norm()), "B^perp^T B", &case);
        close(r(c * &st.m, c.norm()), "C M", &case);
        close(
            r(&st.b_perp_t * st.b_perp_t.transpose() - eye(n - m), 1.0),
            "B^perp^T orthonormal",
            &case,
        );
        close(
            r(st.m.transpose() * &st.m - eye(n - p), 1.0),
            "M orthonormal",
            &case,
        );
        // 3. G and H (2.53)-(2.54), A32 = G + U H Hurwitz.
        let t = &st.b_perp_t * &st.m;
        let bam = &st.b_perp_t * a * &st.m;
        let tp = t.clone().pseudo_inverse(1e-12).unwrap();
        close(
            r(&st.g - &tp * &bam, st.g.norm()),
            "G - T^+ B^perp^T A M",
            &case,
        );
        close(
            r(&st.h - (eye(n - m) - &t * &tp) * &bam, bam.norm()),
            "H - (I - J) B^perp^T A M",
            &case,
        );
        close(
            r(&st.a32 - (&st.g + &st.u * &st.h), st.a32.norm()),
            "A32 - (G + U H)",
            &case,
        );
        // 4. K is a left inverse of T (2.48); F lies in null(B^T) and range(C^T); N_2 = K B^perp^T.
        close(r(&st.k * &t - eye(n - p), 1.0), "K T - I", &case);
        close(
            r(b.transpose() * &st.f, b.norm() * st.f.norm()),
            "B^T F",
            &case,
        );
        close(
            r(st.m.transpose() * &st.f, st.f.norm()),
            "M^T F (F in range(C^T))",
            &case,
        );
        close(
            r(&st.n2 - &st.k * &st.b_perp_t, st.n2.norm()),
            "N_2 - K B^perp^T",
            &case,
        );
        // 5. Xi^-1 B = [I; 0] and C Xi = [Cbar 0] (2.27); N = N_0 Xi^-1 annihilates B.
        let xi_inv = st.xi.clone().try_inverse().unwrap();
        let mut ib = nalgebra::DMatrix::zeros(n, m);
        ib.view_mut((0, 0), (m, m)).copy_from(&eye(m));
        close(r(&xi_inv * b - ib, 1.0), "Xi^-1 B - [I; 0]", &case);
        close(
            r((c * &st.xi).columns(p, n - p).into_owned(), c.norm()),
            "C Xi right block",
            &case,
        );
        close(r(&st.n * b, b.norm()), "N B", &case);
        // 6. X12^T N_1 B_cmd has full rank (Remark 4).
        let t6 = st.x12.transpose() * &st.n1 * bc;
        assert!(
            t6.clone().svd(false, false).singular_values.min() > 1e-12,
            "{case}: X12^T N_1 B_cmd = {t6}"
        );
        // 7-8. X > 0 and (2.43) holds strictly with the certified Q_x.
        assert!(d.inner.x.symmetric_eigenvalues().min() > 0.0, "{case}");
        assert!(d.inner.x_condition < 0.0, "{case}: {}", d.inner.x_condition);
        // 9. P_x of (2.24) is positive definite and satisfies (2.16).
        let cs = &d.inner.s1 * c;
        close(
            r(&d.inner.p_x * b - cs.transpose(), cs.norm()),
            "P_x B - (S_1 C)^T",
            &case,
        );
        // 10. The LMI holds (checked in `inner_certificates_hold_for_all_thesis_examples`).
        assert!(d.inner.lmi.max_eig < 0.0, "{case}");
    }
}

/// A square plant (p = m; possible only with feedthrough D_pz, since C B = [C_p B_p; -D_pz]) takes
/// Reference [50]'s route: no X11 block, and the design certifies.
#[test]
fn square_plant_is_designed_and_certified() {
    let src = "subsystem sq {\n  states inner [x1]  inputs [u1, u2]\n  A_p = -1  B_p = [1, 0]  C_p = 1  C_pz = 1  D_pz = [0, 1]\n  design { rate = 100 Hz  uncertainty { sign_Lambda = [1, 1]  Psi_max = 1 }  inner { Q = 1  R = 1  Gamma = 1 } }\n}\n";
    let spec = hac_dsl::compile("square.spec", src).unwrap();
    let d = synth::synthesize_subsystem(&spec.subsystems[0]).unwrap();
    assert!(d.assumptions.square);
    assert_eq!(d.inner.x.nrows(), 0);
    assert!(d.certificate.holds(), "{:?}", d.certificate.failed_hard());
}

/// `objective = min_spectral_norm` minimises the largest singular value of L instead of its
/// Frobenius norm: its L has a spectral norm no larger than the `min_norm` design's.
#[test]
fn spectral_norm_objective_gives_a_smaller_spectral_norm() {
    let path = format!("{}/../../specs/pendulum.spec", env!("CARGO_MANIFEST_DIR"));
    let src = std::fs::read_to_string(path).unwrap();
    let spec_n = |s: &str| hac_dsl::compile("pendulum.spec", s).unwrap();
    let fro = synth::synthesize_subsystem(&spec_n(&src).subsystems[0]).unwrap();
    let alt = src.replacen("objective = min_norm", "objective = min_spectral_norm", 1);
    assert_ne!(alt, src);
    let spe = synth::synthesize_subsystem(&spec_n(&alt).subsystems[0]).unwrap();
    assert!(spe.certificate.holds());
    let s2 = |m: &nalgebra::DMatrix<f64>| m.clone().svd(false, false).singular_values.max();
    // The solver's tolerance is 1e-9 relative; 1e-6 leaves room for it.
    assert!(
        s2(&spe.inner.l) <= s2(&fro.inner.l) * (1.0 + 1e-6),
        "{} vs {}",
        s2(&spe.inner.l),
        s2(&fro.inner.l)
    );
    assert!(fro.inner.l.norm() <= spe.inner.l.norm() * (1.0 + 1e-6));
}
