//! The GHV's report behind the vehicle seam (`hac analyze`, the report's vehicle section): the
//! GHV-like evaluation model of a spec's `vehicle` block (GHV-like, NOT the AFRL model) at its
//! trim: the trim, the linearisation against the spec's subsystem matrices (Appendix A for
//! `specs/ghv.spec`), and the modal analysis of thesis Sec. 4.3.2 (eigenvalues,
//! sensitivity matrix, mode classification), nominal and with the Sec. 4.6 uncertainty.

use std::fmt::Write as _;

use crate::data::{col, row};
use crate::spec::{self as vehicle, VehicleError};
use crate::{state, GhvModel, Uncertainty, INPUT_NAMES, MODAL_STATES};
use hac_dsl::spec::Spec;
use nalgebra::DMatrix;

/// Worst relative error over the entries of `want` of magnitude >= 1e-3 (the rule of the GHV
/// tests), with its position.
fn worst(got: &DMatrix<f64>, want: &DMatrix<f64>) -> Option<(f64, usize, usize)> {
    let mut w: Option<(f64, usize, usize)> = None;
    for i in 0..want.nrows().min(got.nrows()) {
        for j in 0..want.ncols().min(got.ncols()) {
            if want[(i, j)].abs() < 1e-3 {
                continue;
            }
            let e = (got[(i, j)] - want[(i, j)]).abs() / want[(i, j)].abs();
            if w.is_none_or(|x| e > x.0) {
                w = Some((e, i, j));
            }
        }
    }
    w
}

fn rows(m: &DMatrix<f64>) -> String {
    (0..m.nrows())
        .map(|i| {
            (0..m.ncols())
                .map(|j| format!("{:>12.5e}", m[(i, j)]))
                .collect::<Vec<_>>()
                .join(" ")
        })
        .collect::<Vec<_>>()
        .join("\n      ")
}

fn index_of(names: &[String], table: &[&str]) -> Option<Vec<usize>> {
    names
        .iter()
        .map(|n| table.iter().position(|t| t == n))
        .collect()
}

/// The text report for a spec with a `vehicle` block.
pub fn report(spec: &Spec) -> Result<String, VehicleError> {
    let m = vehicle::ghv_model(spec)?;
    let mut o = String::new();
    let v = spec.vehicle.as_ref().map(|v| v.name.as_str()).unwrap_or("");
    let _ = writeln!(
        o,
        "vehicle {v}: GHV-like nonlinear evaluation model (not the AFRL model), units {}",
        spec.units.describe()
    );
    trim_section(&mut o, &m);
    let lin = m.linearise_at_trim();
    let _ = writeln!(
        o,
        "\nlinearisation at trim vs the spec's subsystem matrices (entries >= 1e-3):"
    );
    for sub in &spec.subsystems {
        let sn: Vec<String> = sub.inner_states.iter().map(|s| s.name.clone()).collect();
        let un: Vec<String> = sub.inputs.iter().map(|s| s.name.clone()).collect();
        let (Some(xi), Some(ui)) = (index_of(&sn, &state::NAMES), index_of(&un, &INPUT_NAMES))
        else {
            let _ = writeln!(o, "  {}: states or inputs not in the model", sub.name);
            continue;
        };
        let mut pairs = vec![
            ("A_p", lin.a_block(&xi, &xi), sub.plant.a_p.clone()),
            ("B_p", lin.b_block(&xi, &ui), sub.plant.b_p.clone()),
        ];
        if let Some(og) = &sub.plant.outer {
            let gn: Vec<String> = sub.outer_states.iter().map(|s| s.name.clone()).collect();
            if let Some(xg) = index_of(&gn, &state::NAMES) {
                pairs.push(("A_g", lin.a_block(&xg, &xg), og.a_g.clone()));
                pairs.push(("B_gp", lin.a_block(&xg, &xi), og.b_gp.clone()));
                pairs.push(("B_gd", lin.a_block(&xi, &xg), og.b_gd.clone()));
            }
        }
        for (name, got, want) in pairs {
            let w = match worst(&got, &want) {
                Some((e, i, j)) => format!("worst {:.2e} at ({},{})", e, i + 1, j + 1),
                None => "no entry >= 1e-3".into(),
            };
            let _ = writeln!(o, "  {} {name}: {w}\n      {}", sub.name, rows(&got));
        }
    }
    let _ = writeln!(
        o,
        "\nmodal analysis (Sec. 4.3.2) on the truncated state (4.10), nominal:"
    );
    match m.modal_analysis() {
        Ok(ma) => o.push_str(&ma.report()),
        Err(e) => {
            let _ = writeln!(o, "  {e}");
        }
    }
    let _ = writeln!(
        o,
        "  Table 4.2 for comparison: short period -2.24, 1.89; roll -4.87; dutch roll 1.37 +- 0.76j; \
         phugoid 0 +- 0.12j; velocity -0.0039; spiral -0.0272"
    );
    let cases = [
        (
            "surfaces to 20 %",
            Uncertainty {
                surface_effectiveness: 0.2,
                ..Uncertainty::default()
            },
        ),
        (
            "CG 0.7 ft aft",
            Uncertainty {
                cg_shift_aft: 0.7 / m.data.units.length_m * 0.3048,
                ..Uncertainty::default()
            },
        ),
        (
            "rolling moment to 10 %",
            Uncertainty {
                roll_moment_scale: 0.1,
                ..Uncertainty::default()
            },
        ),
        (
            "all three (Sec. 4.6)",
            Uncertainty {
                surface_effectiveness: 0.2,
                cg_shift_aft: 0.7 / m.data.units.length_m * 0.3048,
                roll_moment_scale: 0.1,
                cl_beta_scale: 1.0,
            },
        ),
    ];
    let _ = writeln!(
        o,
        "\nSec. 4.6 uncertainty, switched on at the nominal trim (not re-trimmed):"
    );
    for (name, u) in cases {
        let mut mu = m.clone();
        mu.uncertainty = u;
        let l = mu.linearise(&m.trim_state, &m.trim_input);
        let a = l.a_block(&MODAL_STATES, &MODAL_STATES);
        let mut ev: Vec<_> = a.complex_eigenvalues().iter().copied().collect();
        ev.sort_by(|x, y| x.re.total_cmp(&y.re).then(x.im.total_cmp(&y.im)));
        let evs: Vec<String> = ev
            .iter()
            .map(|c| {
                if c.im.abs() < 1e-12 {
                    format!("{:.4}", c.re)
                } else {
                    format!("{:.4}{:+.4}j", c.re, c.im)
                }
            })
            .collect();
        let dx = mu.derivative(&m.trim_state, &m.trim_input);
        let _ = writeln!(
            o,
            "  {name}: q' at the old trim {:.4} rad/s^2, r' {:.4} rad/s^2; eigenvalues {}",
            dx[state::Q],
            dx[state::R],
            evs.join(", ")
        );
    }
    Ok(o)
}

fn trim_section(o: &mut String, m: &GhvModel) {
    let x = &m.trim_state;
    let _ = writeln!(
        o,
        "\ntrim (steady level flight): Mach {:.4}, q_bar {:.2}, rho {:.5e}",
        m.mach(x),
        m.dynamic_pressure(x),
        m.rho_trim
    );
    for (i, n) in state::NAMES.iter().enumerate() {
        let _ = writeln!(o, "  {n:>10} = {:.9e}", x[i]);
    }
    for (k, n) in INPUT_NAMES.iter().enumerate() {
        let _ = writeln!(o, "  {n:>10} = {:.9e}", m.trim_input[k]);
    }
    let d = &m.data.deck.coef;
    let _ = writeln!(
        o,
        "  anchored: Z_0 = {:.6} (lift per unit mass), M_0 = {:.6e} (per unit Iyy)",
        d[row::Z][col::ZERO],
        d[row::M][col::ZERO]
    );
}

#[cfg(test)]
mod tests {
    #[test]
    fn ghv_report_has_the_sections_and_the_modes() {
        // The shipped spec, two levels up from this crate.
        let spec =
            hac_dsl::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../../specs/ghv.spec")).unwrap();
        let r = super::report(&spec).unwrap();
        for s in [
            "GHV-like",
            "trim (steady level flight)",
            "velocity A_p: worst",
            "lateral B_gp",
            "short period",
            "dutch roll",
            "spiral",
            "all three (Sec. 4.6)",
        ] {
            assert!(r.contains(s), "missing `{s}` in\n{r}");
        }
        let b747 = hac_dsl::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../specs/b747.spec"
        ))
        .unwrap();
        assert!(super::report(&b747).is_err());
    }
}
