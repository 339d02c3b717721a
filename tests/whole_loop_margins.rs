//! The whole loop's margins (docs/robust-adaptation.md, "How far the input gain may move"): the
//! loop-at-input gain margins of both loops and both reference models closed, the soft checks
//! against the declared Lambda range or the 6 dB guideline, and `X_D = auto` scaling `X_D` up
//! where the smallest `P_g` leaves the whole loop fragile.
//!
//! Measured on `specs/b747-jsbsim.spec` before the scaling: 0.09 dB (unstable at Lambda = 0.9, a
//! mode at +3.5 +- 28j 1/s, with and without adaptation); after it 10.1 dB.

use hac::dsl::spec::Spec;
use hac::synth::{self, SubsystemDesign};
use nalgebra::DMatrix;

fn design(src: &str) -> (Spec, SubsystemDesign) {
    let spec = hac::dsl::compile("t.spec", src).unwrap_or_else(|e| panic!("{}", e.plain()));
    let d = synth::synthesize_subsystem(&spec.subsystems[0]).unwrap();
    (spec, d)
}

fn shipped(name: &str) -> String {
    std::fs::read_to_string(format!("{}/specs/{name}", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

/// The spectral abscissa of the nominal whole loop with the input gain `k` in loop `input`:
/// the physical path `B K_x^T x_m` of the `x` rows scaled, as the plant (1.6) with
/// `Lambda = diag(.., k, ..)` sees it.
fn abscissa_with_gain(d: &SubsystemDesign, input: usize, k: f64) -> f64 {
    let o = d.outer.as_ref().unwrap();
    let cl = &o.closed_loop;
    let n = d.plant.b.nrows();
    let at = n + o.dims.n_g;
    let mut lam = DMatrix::<f64>::identity(d.plant.b.ncols(), d.plant.b.ncols());
    lam[(input, input)] = k - 1.0;
    let mut a = cl.a.clone();
    let extra = &d.plant.b * lam * d.inner.k_x.transpose();
    let mut blk = a.view_mut((0, at), (n, n));
    blk += &extra;
    a.complex_eigenvalues()
        .iter()
        .map(|l| l.re)
        .fold(f64::NEG_INFINITY, f64::max)
}

#[test]
fn the_whole_loop_margins_are_where_the_closed_loop_goes_unstable() {
    // Each finite edge of the gain-margin interval is checked against the eigenvalues of the
    // closed loop with the input gain 2 % inside (stable) and 2 % outside (unstable): the margin
    // is the one of the loop that is flown, not of a different construction.
    for name in [
        "b747-jsbsim.spec",
        "pendulum-as-printed.spec",
        "pendulum.spec",
    ] {
        let (_, d) = design(&shipped(name));
        assert!(
            !d.margins.hierarchical.is_empty(),
            "{name}: no whole-loop margins"
        );
        for m in &d.margins.hierarchical {
            let mut edges = 0;
            for (db, inward) in [(m.gm_db.0, 1.02), (m.gm_db.1, 1.0 / 1.02)] {
                if !db.is_finite() {
                    continue;
                }
                edges += 1;
                let k = 10f64.powf(db / 20.0);
                let inside = abscissa_with_gain(&d, m.input, k * inward);
                let outside = abscissa_with_gain(&d, m.input, k / inward);
                eprintln!("{name}: edge {db:.3} dB (gain {k:.4}): abscissa inside {inside:.3e}, outside {outside:.3e}");
                assert!(inside < 0.0, "{name}: unstable inside the margin at {k}");
                assert!(outside > 0.0, "{name}: stable beyond the margin at {k}");
            }
            assert!(edges > 0, "{name}: no finite edge to check");
        }
    }
}

#[test]
fn auto_x_d_scales_up_a_fragile_whole_loop_and_keeps_a_robust_one() {
    // The JSBSim 747 import: the smallest P_g gave 0.09 dB; the scaled X_D meets the guideline,
    // with a note that says so, and the soft check holds.
    let (_, d) = design(&shipped("b747-jsbsim.spec"));
    let o = d.outer.as_ref().unwrap();
    let note = o
        .notes
        .iter()
        .find(|n| n.contains("X_D = auto"))
        .expect("no note on the automatic X_D");
    assert!(
        note.contains("scaled by") && note.contains("0.085"),
        "{note}"
    );
    let gm = &d.margins.hierarchical[0].gm_db;
    assert!(-gm.0 >= 6.0 && gm.1 >= 6.0, "{gm:?}");
    let check = d
        .certificate
        .checks
        .iter()
        .find(|c| c.name.contains("gain margin of the whole loop"))
        .unwrap();
    assert!(check.holds && !check.hard, "{check:?}");
    // The pendulum (6.1 dB already) keeps its smallest P_g: no note, the thesis's figures stand.
    let (_, p) = design(&shipped("pendulum.spec"));
    assert!(!p
        .outer
        .as_ref()
        .unwrap()
        .notes
        .iter()
        .any(|n| n.contains("X_D = auto")));
    // Where no certified scale reaches 6 dB the first design is kept and the check warns.
    let (_, pp) = design(&shipped("pendulum-as-printed.spec"));
    let note = pp
        .outer
        .as_ref()
        .unwrap()
        .notes
        .iter()
        .find(|n| n.contains("X_D = auto"))
        .unwrap();
    assert!(note.contains("smallest P_g is kept"), "{note}");
    let check = pp
        .certificate
        .checks
        .iter()
        .find(|c| c.name.contains("gain margin of the whole loop"))
        .unwrap();
    assert!(!check.holds && !check.hard, "{check:?}");
}

#[test]
fn a_declared_lambda_range_is_compared_with_the_margins() {
    // The GHV declares Lambda_min = 0.2 (-14 dB): its longitudinal loop covers it (-21.2 dB), its
    // lateral aileron loop does not (-11.9 dB); both are soft, so the design certifies and says so.
    let spec = hac::dsl::load(format!("{}/specs/ghv.spec", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let design = synth::synthesize(&spec).unwrap();
    let mut seen = Vec::new();
    for d in &design.subsystems {
        for c in &d.certificate.checks {
            if c.name.contains("below Lambda_min") {
                assert!(!c.hard);
                seen.push((d.name.clone(), c.name.clone(), c.holds, c.value));
            }
        }
    }
    eprintln!("{seen:#?}");
    assert!(seen
        .iter()
        .any(|(_, n, holds, _)| n.contains("`elevator`") && *holds));
    assert!(seen
        .iter()
        .any(|(_, n, holds, _)| n.contains("`aileron`") && !*holds));
}
