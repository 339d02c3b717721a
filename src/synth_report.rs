//! `hac synth`: the design as a readable report or as JSON (documented in docs/design-json.md).

use std::fmt::Write as _;

use hac_synth::margins::InputMargin;
use hac_synth::{Check, Design, SubsystemDesign};
use nalgebra::Complex;
use serde_json::{json, Value};

use crate::check::matrix_json;

fn complex_json(z: &[Complex<f64>]) -> Value {
    Value::Array(z.iter().map(|c| json!([c.re, c.im])).collect())
}

/// JSON numbers cannot be infinite: an unbounded margin is `null`.
fn finite(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

fn margins_json(ms: &[InputMargin], inputs: &[String]) -> Value {
    Value::Array(
        ms.iter()
            .map(|m| {
                json!({
                    "input": inputs.get(m.input).cloned().unwrap_or_else(|| m.input.to_string()),
                    "gm_db": [finite(m.gm_db.0), finite(m.gm_db.1)],
                    "pm_deg": finite(m.pm_deg),
                    "crossover_rad_s": m.crossover_rad_s,
                })
            })
            .collect(),
    )
}

fn check_json(c: &Check) -> Value {
    json!({
        "name": c.name,
        "source": c.source,
        "value": finite(c.value),
        "relation": c.relation,
        "bound": c.bound,
        "holds": c.holds,
        "hard": c.hard,
        "note": c.note,
    })
}

/// The law's data that the spec states and the synthesis carries through: sample rate, the
/// uncertainty set, and the robust additions (issue 16), as data.
fn law_json(d: &SubsystemDesign, sub: Option<&hac_dsl::spec::Subsystem>) -> Value {
    let r = &d.robust;
    let num = |v: f64| if v.is_finite() { json!(v) } else { Value::Null };
    let limits: Vec<Value> = r
        .limits
        .iter()
        .enumerate()
        .map(|(j, l)| {
            let a = sub.and_then(|s| s.actuators.get(j));
            json!({
                "input": a.map(|a| a.input.clone()),
                "min": num(l.min), "max": num(l.max), "rate": num(l.rate),
                "model": a.map(|a| match a.model {
                    hac_dsl::spec::ActuatorModel::Ideal => json!({"kind": "ideal"}),
                    hac_dsl::spec::ActuatorModel::FirstOrder { bandwidth } => json!({"kind": "first_order", "bandwidth": bandwidth}),
                    hac_dsl::spec::ActuatorModel::SecondOrder { bandwidth, damping } => json!({"kind": "second_order", "bandwidth": bandwidth, "damping": damping}),
                }),
            })
        })
        .collect();
    json!({
        "rate_hz": sub.map(|s| s.design.rate_hz),
        "dt": sub.map(|s| 1.0 / s.design.rate_hz),
        "sign_Lambda": sub.map(|s| s.design.sign_lambda.clone()),
        "Psi_max": sub.map(|s| s.design.psi_max),
        "Lambda_range": sub.and_then(|s| s.design.lambda_range).map(|(a, b)| json!([a, b])),
        "robust": {
            "limits": limits,
            "saturation": r.saturation.word(),
            "projection": r.projection.as_ref().map(|p| json!({
                "bound": p.bound, "radius": p.radius, "tolerance": p.tolerance,
                "theta_star_bound": p.theta_star, "derived": p.derived,
            })),
            "anti_windup": r.anti_windup.as_ref().map(|a| json!({
                "time": a.time, "derived": a.derived,
                "inner": matrix_json(&a.inner), "outer": matrix_json(&a.outer),
            })),
        },
    })
}

pub fn subsystem_json(
    d: &SubsystemDesign,
    inputs: &[String],
    sub: Option<&hac_dsl::spec::Subsystem>,
) -> Value {
    let i = &d.inner;
    let st = &i.steps;
    let dm = d.dims;
    json!({
        "name": d.name,
        "dims": {
            "n_p": dm.n_p, "m": dm.m, "l": dm.l, "n_e": dm.n_e, "n": dm.n, "p": dm.p,
            "n_g": dm.n_g, "p_g": dm.p_g, "n_eg": dm.n_eg,
        },
        "law": law_json(d, sub),
        "assumptions": d.assumptions.items.iter().map(|a| json!({"id": a.id, "statement": a.statement, "detail": a.detail})).collect::<Vec<_>>(),
        "transmission_zeros": complex_json(&d.assumptions.zeros),
        "inner": {
            "A": matrix_json(&d.plant.a), "B": matrix_json(&d.plant.b), "C": matrix_json(&d.plant.c),
            "B_cmd": matrix_json(&d.plant.b_cmd),
            "Kx": matrix_json(&i.k_x), "Am": matrix_json(&i.a_m),
            "S1": matrix_json(&i.s1), "X": matrix_json(&i.x), "Px": matrix_json(&i.p_x),
            "Qx": matrix_json(&i.q_x), "Qx_scale": i.q_x_scale, "Psi_max_certified": i.psi_max_certified,
            "L": matrix_json(&i.l), "Gamma": matrix_json(&i.gamma),
            // The LQR weights of (2.7), as the spec gives them: K_x = -P B R^{-1}.
            "Q": sub.map(|s| matrix_json(&s.design.inner.q)),
            "R": sub.map(|s| matrix_json(&s.design.inner.r)),
            "x_source": format!("{:?}", i.x_source),
            "lmi": {
                "max_eig": i.lmi.max_eig, "norm": i.lmi.norm, "margin": i.lmi.margin_used,
                // No wall-clock time: design.json must be byte-identical across runs.
                "solver": {
                    "status": i.lmi.solver.status, "iterations": i.lmi.solver.iterations,
                    "primal_objective": i.lmi.solver.primal_objective,
                    "dual_objective": i.lmi.solver.dual_objective,
                    "primal_residual": i.lmi.solver.primal_residual,
                    "dual_residual": i.lmi.solver.dual_residual,
                    "free_variables": i.lmi.solver.free_variables,
                },
            },
            "steps": {
                "B_perp_T": matrix_json(&st.b_perp_t), "M": matrix_json(&st.m),
                "G": matrix_json(&st.g), "H": matrix_json(&st.h), "U": matrix_json(&st.u), "U_note": st.u_note,
                "K": matrix_json(&st.k), "F": matrix_json(&st.f), "N2": matrix_json(&st.n2),
                "Xi": matrix_json(&st.xi), "N": matrix_json(&st.n),
                "A22": matrix_json(&st.a22), "A32": matrix_json(&st.a32),
                "X11": matrix_json(&st.x11), "X12": matrix_json(&st.x12), "X22": matrix_json(&st.x22),
                "Qbar_x": st.qbar_x.as_ref().map(matrix_json),
                "bases": hac_synth::inner::BASES,
            },
        },
        "modes": {
            "reference_model": complex_json(&d.modes.reference_model),
            "error_dynamics": complex_json(&d.modes.error_dynamics),
            "remark6": complex_json(&d.modes.remark6),
            "coupled": d.modes.coupled.as_deref().map(complex_json),
        },
        "outer": d.outer.as_ref().map(outer_json),
        "limiter": d.limiters.iter().map(|(name, l)| limiter_json(name, l)).collect::<Vec<_>>(),
        "margins": {
            "state_feedback": margins_json(&d.margins.state_feedback, inputs),
            "output_feedback": margins_json(&d.margins.output_feedback, inputs),
            "whole_loop": margins_json(&d.margins.hierarchical, inputs),
        },
        "certificate": {
            "holds": d.certificate.holds(),
            "checks": d.certificate.checks.iter().map(check_json).collect::<Vec<_>>(),
        },
    })
}

fn outer_json(o: &hac_synth::outer::OuterDesign) -> Value {
    json!({
        "case": format!("{:?}", o.case),
        "strict": o.theorem5.strictness == hac_synth::outer::Strictness::Strict,
        "theorem5": {
            "strictness": format!("{:?}", o.theorem5.strictness), "route": format!("{:?}", o.theorem5.route),
            "rank_344": o.theorem5.rank_344, "cond_376": finite(o.theorem5.cond_376), "cond_381": finite(o.theorem5.cond_381),
        },
        "Kbar": matrix_json(&o.forward.k_bar), "Abar_m": matrix_json(&o.forward.a_bar_m),
        "Abar_m_eigenvalues": complex_json(&o.forward.eigenvalues),
        "Pi_A": matrix_json(&o.pi_a), "Pi_B": matrix_json(&o.pi_b), "Pi_C": matrix_json(&o.pi_c),
        "P": matrix_json(&o.p), "P_A": matrix_json(&o.p_a), "P_B": matrix_json(&o.p_b), "P_N": matrix_json(&o.p_n),
        "XD": matrix_json(&o.x_d), "XD_source": format!("{:?}", o.x_d_source),
        "Pg": matrix_json(&o.p_g), "Pg_cond": o.p_g_cond, "Qg": matrix_json(&o.q_g),
        "Sg": matrix_json(&o.s_g), "Lg": matrix_json(&o.l_g), "Ly": matrix_json(&o.l_y),
        "Ag_LgCg_eigenvalues": complex_json(&o.a_g_lg_eigenvalues),
        "Bd": matrix_json(&o.b_d), "Bg": matrix_json(&o.b_g), "Ag": matrix_json(&o.a_g),
        "Cg": matrix_json(&o.c_g), "Cgz": matrix_json(&o.c_gz),
        "cross_term_residual": o.cross_term_residual,
        "closed_loop": {
            "layout": o.closed_loop.layout.iter().map(|(n, k)| json!([n, k])).collect::<Vec<_>>(),
            "eigenvalues": complex_json(&o.closed_loop.eigenvalues),
            "spectral_abscissa": o.closed_loop.spectral_abscissa,
        },
        "notes": o.notes,
    })
}

fn limiter_json(name: &str, l: &hac_synth::limiter::LimiterDesign) -> Value {
    json!({
        "name": name,
        "Pbar": matrix_json(&l.p_bar), "Qbar": matrix_json(&l.q_bar),
        "Klim": matrix_json(&l.k_lim), "kr": matrix_json(&l.k_r), "Rlim": matrix_json(&l.r_lim),
        "sets": l.limits.iter().map(|x| json!({
            "name": x.name, "c": x.c, "inside": x.inside, "outside": x.outside,
        })).collect::<Vec<_>>(),
        "limited_eigenvalues": complex_json(&l.limited_eigenvalues),
        "zg_cmd_max": finite(l.zg_cmd_max),
        "zg_cmd_max_by_limit": l.zg_cmd_max_by_limit.iter().map(|v| finite(*v)).collect::<Vec<_>>(),
    })
}

pub fn design_json(path: &str, spec: &hac_dsl::Spec, design: &Design) -> Value {
    json!({
        "spec": path,
        "subsystems": design.subsystems.iter().map(|d| {
            let inputs: Vec<String> = spec.subsystem(&d.name).map(|s| s.inputs.iter().map(|x| x.name.clone()).collect()).unwrap_or_default();
            subsystem_json(d, &inputs, spec.subsystem(&d.name))
        }).collect::<Vec<_>>(),
    })
}

fn fmt(v: f64) -> String {
    hac_synth::error::fmt_num(v)
}

fn mat_text(name: &str, m: &nalgebra::DMatrix<f64>, out: &mut String) {
    let rows: Vec<String> = (0..m.nrows())
        .map(|i| {
            m.row(i)
                .iter()
                .map(|v| format!("{:>12}", fmt(*v)))
                .collect::<Vec<_>>()
                .join(" ")
        })
        .collect();
    for (k, r) in rows.iter().enumerate() {
        let label = if k == 0 { name } else { "" };
        let _ = writeln!(out, "    {label:<6}[{r} ]");
    }
}

fn eig_text(z: &[Complex<f64>]) -> String {
    z.iter()
        .map(|c| {
            if c.im.abs() < 1e-12 * c.re.abs().max(1.0) {
                fmt(c.re)
            } else {
                format!(
                    "{}{}{}j",
                    fmt(c.re),
                    if c.im < 0.0 { "-" } else { "+" },
                    fmt(c.im.abs())
                )
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

fn db(v: f64) -> String {
    if v.is_infinite() {
        if v > 0.0 {
            "+inf".into()
        } else {
            "-inf".into()
        }
    } else {
        format!("{v:.1}")
    }
}

pub fn design_text(path: &str, spec: &hac_dsl::Spec, design: &Design) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "{path}: design certified");
    for d in &design.subsystems {
        let sub = spec.subsystem(&d.name);
        let inputs: Vec<String> = sub
            .map(|s| s.inputs.iter().map(|x| x.name.clone()).collect())
            .unwrap_or_default();
        let dm = d.dims;
        let _ = writeln!(
            o,
            "\nsubsystem {}  (n_p {} m {} l {} n_e {} n {} p {})",
            d.name, dm.n_p, dm.m, dm.l, dm.n_e, dm.n, dm.p
        );
        let _ = writeln!(o, "  assumptions");
        for a in &d.assumptions.items {
            let _ = writeln!(o, "    {:<4} {}: {}", a.id, a.statement, a.detail);
        }
        let i = &d.inner;
        let _ = writeln!(o, "  inner loop");
        mat_text("K_x", &i.k_x, &mut o);
        mat_text("S_1", &i.s1, &mut o);
        mat_text("X", &i.x, &mut o);
        mat_text("L", &i.l, &mut o);
        let _ = writeln!(o, "    X from {:?}; {}", i.x_source, i.steps.u_note);
        let _ = writeln!(
            o,
            "    Q_x = {} * 2 Psi_max ||S_1 C|| I; certifies ||Psi|| < {} (requested {})",
            fmt(i.q_x_scale),
            fmt(i.psi_max_certified),
            sub.map_or(f64::NAN, |s| s.design.psi_max)
        );
        let _ = writeln!(o, "  eigenvalues");
        let _ = writeln!(
            o,
            "    A_m           {}",
            eig_text(&d.modes.reference_model)
        );
        let _ = writeln!(o, "    A + LC        {}", eig_text(&d.modes.error_dynamics));
        let _ = writeln!(o, "    A + LC + BK^T {}", eig_text(&d.modes.remark6));
        if let Some(c) = &d.modes.coupled {
            let _ = writeln!(o, "    with B_gd     {}", eig_text(c));
        }
        if let Some(od) = &d.outer {
            let _ = writeln!(
                o,
                "  outer loop: case {:?}, Theorem 5 {:?} ({:?}), X_D {}",
                od.case,
                od.theorem5.strictness,
                od.theorem5.route,
                match &od.x_d_source {
                    hac_synth::outer::XdSource::Given { .. } => "given (X_D12 from (3.53))",
                    _ => "chosen by hac",
                }
            );
            mat_text("Kbar", &od.forward.k_bar.transpose(), &mut o);
            mat_text("X_D", &od.x_d, &mut o);
            mat_text("P_g", &od.p_g, &mut o);
            mat_text("S_g", &od.s_g, &mut o);
            mat_text("L_g", &od.l_g, &mut o);
            mat_text("L_y", &od.l_y, &mut o);
            let _ = writeln!(
                o,
                "    cond(P_g) {}, cross-term residual {}, Abar_m {}",
                fmt(od.p_g_cond),
                fmt(od.cross_term_residual),
                eig_text(&od.forward.eigenvalues)
            );
            let _ = writeln!(
                o,
                "    full closed loop {}",
                eig_text(&od.closed_loop.eigenvalues)
            );
            for note in &od.notes {
                let _ = writeln!(o, "    note: {note}");
            }
        }
        for (name, l) in &d.limiters {
            let _ = writeln!(
                o,
                "  limiter {name}: z'_g,cmd,max = {} (Corollary 3), gamma = 1 model {}",
                fmt(l.zg_cmd_max),
                eig_text(&l.limited_eigenvalues)
            );
            mat_text("K_lim", &l.k_lim, &mut o);
        }
        let r = &d.robust;
        if !r.limits.is_empty() {
            let projection = r.projection.as_ref().map_or("off".to_string(), |p| {
                let radii: Vec<String> = p.radius.iter().map(|v| fmt(*v)).collect();
                format!("radius [{}]", radii.join(", "))
            });
            let anti_windup = r.anti_windup.as_ref().map_or("off".to_string(), |a| {
                format!(
                    "T = {} s{}",
                    fmt(a.time),
                    if a.derived { " (auto)" } else { "" }
                )
            });
            let _ = writeln!(
                o,
                "  robust law: output limiter on {} input(s), saturation {}, projection {projection}, anti-windup {anti_windup}",
                r.limits.len(),
                r.saturation.word()
            );
        }
        let _ = writeln!(o, "  margins (loop broken at one input, others closed)");
        let _ = writeln!(
            o,
            "    {:<16} {:<10} {:>18} {:>10}",
            "loop", "input", "gain margin dB", "PM deg"
        );
        for (label, ms) in [
            ("state feedback", &d.margins.state_feedback),
            ("output feedback", &d.margins.output_feedback),
            ("whole loop", &d.margins.hierarchical),
        ] {
            for m in ms {
                let _ = writeln!(
                    o,
                    "    {:<16} {:<10} {:>8} .. {:<7} {:>10}",
                    label,
                    inputs.get(m.input).map_or("?", |s| s.as_str()),
                    db(m.gm_db.0),
                    db(m.gm_db.1),
                    if m.pm_deg.is_finite() {
                        format!("{:.1}", m.pm_deg)
                    } else {
                        "inf".into()
                    }
                );
            }
        }
        let _ = writeln!(
            o,
            "  certificate ({})",
            if d.certificate.holds() {
                "holds"
            } else {
                "FAILS"
            }
        );
        for c in &d.certificate.checks {
            let mark = match (c.holds, c.hard) {
                (true, _) => "ok  ",
                (false, true) => "FAIL",
                (false, false) => "warn",
            };
            let _ = writeln!(
                o,
                "    {mark} {:<68} {:>12} {} {:<10} {}",
                c.name,
                fmt(c.value),
                c.relation,
                fmt(c.bound),
                c.source
            );
            if let Some(n) = &c.note {
                let _ = writeln!(o, "         {n}");
            }
        }
    }
    o
}
