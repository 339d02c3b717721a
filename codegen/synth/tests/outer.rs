//! Outer loop and limiter synthesis (thesis ch. 3) on the shipped specs, through the same path as
//! `hac synth`. The cross-term equation of the stability proof is checked with the corrected
//! formulas (THESIS-NOTES A), and the printed ones are shown to fail it on the pendulum.

use hac_dsl::Spec;
use hac_synth::{self as synth, outer};

fn load(name: &str) -> Spec {
    hac_dsl::load(format!(
        "{}/../../specs/{name}.spec",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn outer_loops_and_limiters_certify_on_every_thesis_example() {
    for (spec, sub, limiters) in [
        ("pendulum", "cart", 1),
        ("b747", "longitudinal", 1),
        ("ghv", "longitudinal", 0),
        ("ghv", "lateral", 2),
    ] {
        let s = load(spec);
        let d = synth::synthesize_subsystem(s.subsystem(sub).unwrap())
            .unwrap_or_else(|e| panic!("{spec}/{sub}: {e}"));
        assert!(
            d.certificate.holds(),
            "{spec}/{sub}: {:?}",
            d.certificate.failed_hard()
        );
        let o = d.outer.as_ref().expect("outer loop");
        // (3.87): the cross term vanishes; 1e-9 relative (the corrected formula gives ~1e-16).
        assert!(
            o.cross_term_residual <= 1e-9,
            "{spec}/{sub}: {}",
            o.cross_term_residual
        );
        assert!(o.forward.spectral_abscissa < 0.0, "{spec}/{sub}: Abar_m");
        assert!(
            o.closed_loop.spectral_abscissa < 0.0,
            "{spec}/{sub}: closed loop {}",
            o.closed_loop.spectral_abscissa
        );
        assert!(o.p_g.symmetric_eigenvalues().min() > 0.0);
        assert_eq!(d.limiters.len(), limiters, "{spec}/{sub}");
        for (name, l) in &d.limiters {
            assert!(
                l.limited_abscissa < 0.0,
                "{spec}/{sub}/{name}: gamma = 1 model"
            );
            assert!(
                l.zg_cmd_max > 0.0 && l.zg_cmd_max.is_finite(),
                "{spec}/{sub}/{name}"
            );
        }
    }
}

/// THESIS-NOTES A: the printed (3.35)/(3.82) drop the P_x in front of B_d. On the pendulum
/// (B_d != 0) that leaves the cross term of the stability proof far from zero; with B_d = 0
/// (747) both agree.
#[test]
fn the_printed_formula_fails_the_cross_term_check_on_the_pendulum() {
    let s = load("pendulum");
    let sub = s.subsystem("cart").unwrap();
    let d = synth::synthesize_subsystem(sub).unwrap();
    let input = synth::outer_input(sub, &d.plant, &d.inner).unwrap();
    let residual = match outer::design_outer_printed(&input) {
        Ok(o) => o.cross_term_residual,
        Err(outer::OuterError::CertificateFailed { design, .. }) => design.cross_term_residual,
        Err(e) => panic!("{e}"),
    };
    assert!(residual > 1e-3, "printed formula residual {residual}");
    assert!(d.outer.as_ref().unwrap().cross_term_residual < 1e-12);

    let s = load("b747");
    let sub = s.subsystem("longitudinal").unwrap();
    let d = synth::synthesize_subsystem(sub).unwrap();
    let input = synth::outer_input(sub, &d.plant, &d.inner).unwrap();
    let printed = outer::design_outer_printed(&input).unwrap();
    assert!(
        printed.cross_term_residual < 1e-12,
        "B_d = 0: {}",
        printed.cross_term_residual
    );
}

/// A forward loop given in the spec (`Kbar`) replaces the LQR of (3.16): giving the LQR's own gain
/// reproduces the same design.
#[test]
fn a_forward_gain_given_in_the_spec_replaces_the_lqr() {
    let path = format!("{}/../../specs/pendulum.spec", env!("CARGO_MANIFEST_DIR"));
    let src = std::fs::read_to_string(path).unwrap();
    let spec = hac_dsl::compile("pendulum.spec", &src).unwrap();
    let lqr = synth::synthesize_subsystem(&spec.subsystems[0]).unwrap();
    let k = &lqr.outer.as_ref().unwrap().forward.k_bar;
    let rows: Vec<String> = (0..k.nrows()).map(|i| format!("{:e}", k[(i, 0)])).collect();
    let given = src.replacen(
        "Q = diag(0, 0, 0, 0, 0, 1)  R = 0.01",
        &format!("Kbar = [{}]", rows.join("; ")),
        1,
    );
    assert_ne!(given, src);
    let spec = hac_dsl::compile("pendulum.spec", &given).unwrap();
    let d = synth::synthesize_subsystem(&spec.subsystems[0]).unwrap();
    let o = d.outer.as_ref().unwrap();
    assert!(o.forward.lqr_residual.is_none(), "the LQR ran");
    assert!((&o.forward.k_bar - k).norm() <= 1e-12 * k.norm());
    assert!(d.certificate.holds());
    // Kbar together with Q and R is refused: one of them would be ignored.
    let both = src.replacen(
        "R = 0.01",
        &format!("R = 0.01  Kbar = [{}]", rows.join("; ")),
        1,
    );
    let err = hac_dsl::compile("pendulum.spec", &both).unwrap_err();
    assert!(err.plain().contains("would be ignored"), "{}", err.plain());
}
