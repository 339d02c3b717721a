//! `hac check`: what the tool understood of a spec, as a one-screen summary or as JSON.

use hac_dsl::diag::{num, num_prec};
use std::fmt::Write as _;

use hac_dsl::spec::{
    Actuator, ActuatorModel, AntiWindupChoice, Choice, Design, EventAction, Expect, Model,
    PlantForm, ProjectionChoice, Scenario, Sensor, Signal, Spec, Subsystem, XChoice,
};
use serde_json::{json, Value};

/// JSON summary of a spec: `subsystems[].dims` has the keys `n_p, m, l, n_e, n, p, n_g, p_g`
/// (and `n_eg`), null where the subsystem has no outer loop.
pub fn summary_json(path: &str, spec: &Spec) -> Value {
    json!({
        "spec": path,
        "ok": true,
        "title": spec.title,
        "units": spec.units,
        "params": spec.params.iter().map(|(n, v)| json!({"name": n, "value": matrix_json(v)})).collect::<Vec<_>>(),
        "subsystems": spec.subsystems.iter().map(subsystem_json).collect::<Vec<_>>(),
        "scenarios": spec.scenarios.iter().map(|s| scenario_json(spec, s)).collect::<Vec<_>>(),
        "campaigns": spec.campaigns.iter().map(|c| json!({
            "name": c.name,
            "scenario": spec.scenarios[c.scenario].name,
            "samples": c.samples,
            "seed": c.seed,
            "sampling": sampling(c.sampling),
            "vary": c.vary.iter().map(|v| v.name.clone()).collect::<Vec<_>>(),
            "fail": c.fail.iter().map(|f| format!("{} {} > {}", f.metric.name(), f.signal, num(f.limit))).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
        "vehicle": spec.vehicle.as_ref().map(|v| json!({
            "name": v.name,
            "keys": v.values.iter().map(|(k, _)| k.clone()).collect::<Vec<_>>(),
            "texts": v.texts.iter().map(|(k, t, _)| json!({"key": k, "value": t})).collect::<Vec<_>>(),
        })),
    })
}

/// A matrix as an array of rows; a scalar as a number.
pub fn matrix_json(m: &hac_dsl::spec::Mat) -> Value {
    if m.nrows() == 1 && m.ncols() == 1 {
        return json!(m[(0, 0)]);
    }
    Value::Array(
        (0..m.nrows())
            .map(|i| json!(m.row(i).iter().copied().collect::<Vec<_>>()))
            .collect(),
    )
}

fn names(v: &[hac_dsl::spec::Signal]) -> Vec<&str> {
    v.iter().map(|s| s.name.as_str()).collect()
}

fn subsystem_json(s: &Subsystem) -> Value {
    let d = s.dims();
    let pl = &s.plant;
    let mut plant = json!({
        "form": match s.form { PlantForm::Whole => "whole", PlantForm::Partition => "partition" },
        "A_p": matrix_json(&pl.a_p), "B_p": matrix_json(&pl.b_p), "C_p": matrix_json(&pl.c_p),
        "C_pz": matrix_json(&pl.c_pz), "D_pz": matrix_json(&pl.d_pz),
    });
    if let Some(o) = &pl.outer {
        for (k, m) in [
            ("A_g", &o.a_g),
            ("B_gp", &o.b_gp),
            ("B_gd", &o.b_gd),
            ("C_g", &o.c_g),
            ("C_gz", &o.c_gz),
        ] {
            plant[k] = matrix_json(m);
        }
    }
    json!({
        "name": s.name,
        "dims": {
            "n_p": d.n_p, "m": d.m, "l": d.l, "n_e": d.n_e, "n": d.n, "p": d.p,
            "n_g": d.n_g, "p_g": d.p_g, "n_eg": d.n_eg,
        },
        "states": {"inner": names(&s.inner_states), "outer": names(&s.outer_states)},
        "inputs": names(&s.inputs),
        "measured": {"inner": s.measured, "outer": s.outer_measured},
        "regulated": {"inner": s.regulated, "outer": s.outer_regulated},
        "plant": plant,
        "rate_hz": s.design.rate_hz,
        "given": s.given,
        "actuators": s.actuators.iter().map(actuator_json).collect::<Vec<_>>(),
        "sensors": s.sensors.iter().map(|x| json!({
            "output": x.output,
            "min": x.min.is_finite().then_some(x.min),
            "max": x.max.is_finite().then_some(x.max),
        })).collect::<Vec<_>>(),
        "lambda_range": s.design.lambda_range.map(|(lo, hi)| json!([lo, hi])),
        "projection": match &s.design.inner.projection {
            ProjectionChoice::Off => json!("off"),
            ProjectionChoice::Auto => json!("auto"),
            ProjectionChoice::Given(b) => json!(b),
        },
        "projection_tolerance": s.design.inner.projection_tolerance,
        "saturation": s.design.inner.saturation.word(),
        "anti_windup": match s.design.inner.anti_windup {
            AntiWindupChoice::Off => json!("off"),
            AntiWindupChoice::Auto => json!("auto"),
            AntiWindupChoice::Time(t) => json!(t),
        },
        "limiters": s.limiters.iter().map(|l| json!({
            "name": l.name,
            "limits": l.limits.iter().map(|x| json!({"state": x.state, "inside": x.inside, "outside": x.outside})).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    })
}

/// An actuator in base units about trim; an absent limit is `null`.
fn actuator_json(a: &Actuator) -> Value {
    let (model, bandwidth, damping) = match a.model {
        ActuatorModel::Ideal => ("ideal", None, None),
        ActuatorModel::FirstOrder { bandwidth } => ("first_order", Some(bandwidth), None),
        ActuatorModel::SecondOrder { bandwidth, damping } => {
            ("second_order", Some(bandwidth), Some(damping))
        }
    };
    json!({
        "input": a.input, "min": a.min, "max": a.max, "rate": a.rate,
        "model": model, "bandwidth": bandwidth, "damping": damping,
    })
}

/// A value of an input in its display unit (6 significant digits), or in base units.
fn in_unit(v: f64, sig: Option<&Signal>) -> String {
    let six = |x: f64| {
        if x.is_finite() {
            num(format!("{x:.5e}").parse().unwrap_or(x))
        } else {
            num(x)
        }
    };
    match sig.and_then(|s| s.display.as_ref()) {
        Some(d) => six(v * d.per_base),
        None => six(v),
    }
}

/// `q [-100, 100] deg/s about trim`, in the unit of the state it names, if it names one.
fn sensor_text(s: &Subsystem, x: &Sensor) -> String {
    let sig = s
        .inner_states
        .iter()
        .chain(&s.outer_states)
        .find(|i| i.name == x.output);
    let unit = sig
        .and_then(|s| s.display.as_ref())
        .map(|d| format!(" {}", d.text))
        .unwrap_or_default();
    format!(
        "{} [{}, {}]{unit} about trim",
        x.output,
        in_unit(x.min, sig),
        in_unit(x.max, sig)
    )
}

/// `elevator [-30, 30] deg about trim, rate 100 deg/s, second order 150 rad/s damping 0.7`.
fn actuator_text(a: &Actuator, sig: Option<&Signal>) -> String {
    let unit = sig
        .and_then(|s| s.display.as_ref())
        .map(|d| d.text.as_str());
    let mut parts = Vec::new();
    if a.min.is_finite() || a.max.is_finite() {
        parts.push(format!(
            "[{}, {}]{} about trim",
            in_unit(a.min, sig),
            in_unit(a.max, sig),
            unit.map(|u| format!(" {u}")).unwrap_or_default()
        ));
    }
    if a.rate.is_finite() {
        let per = match unit {
            Some(u) if u.contains('/') => format!(" ({u})/s"),
            Some(u) => format!(" {u}/s"),
            None => " /s".to_string(),
        };
        parts.push(format!("rate {}{per}", in_unit(a.rate, sig)));
    }
    parts.push(match a.model {
        ActuatorModel::Ideal => "ideal".to_string(),
        ActuatorModel::FirstOrder { bandwidth } => {
            format!("first order {} rad/s", num(bandwidth))
        }
        ActuatorModel::SecondOrder { bandwidth, damping } => format!(
            "second order {} rad/s damping {}",
            num(bandwidth),
            num(damping)
        ),
    });
    format!("{} {}", a.input, parts.join(", "))
}

/// `projection auto (tolerance 0.1), saturation freeze, Lambda in [0.2, 1.5]`.
fn robust_text(d: &Design) -> String {
    let i = &d.inner;
    let tol = format!(" (tolerance {})", num(i.projection_tolerance));
    let projection = match &i.projection {
        ProjectionChoice::Off => "off".to_string(),
        ProjectionChoice::Auto => format!("auto{tol}"),
        ProjectionChoice::Given(b) => {
            let b: Vec<String> = b.iter().map(|x| num(*x)).collect();
            format!("[{}]{tol}", b.join(", "))
        }
    };
    let lambda = d
        .lambda_range
        .map(|(lo, hi)| format!(", |Lambda_ii| in [{}, {}]", num(lo), num(hi)))
        .unwrap_or_default();
    let anti_windup = match i.anti_windup {
        AntiWindupChoice::Off => String::new(),
        AntiWindupChoice::Auto => ", anti-windup auto".to_string(),
        AntiWindupChoice::Time(t) => format!(", anti-windup {} s", num(t)),
    };
    format!(
        "projection {projection}, saturation {}{anti_windup}{lambda}",
        i.saturation.word()
    )
}

fn scenario_json(spec: &Spec, s: &Scenario) -> Value {
    json!({
        "name": s.name,
        "description": s.description,
        "duration": s.duration,
        "model": match s.model { Model::Linear => "linear", Model::Uncoupled => "uncoupled", Model::Nonlinear => "nonlinear" },
        "commands": s.commands.iter().map(|c| json!({
            "output": c.name, "subsystem": spec.subsystems[c.subsystem].name,
            "loop": match c.loop_ { hac_dsl::spec::Loop::Inner => "inner", hac_dsl::spec::Loop::Outer => "outer" },
        })).collect::<Vec<_>>(),
        "events": s.events.len(),
        "expect": match s.expect { Expect::Completes => json!("completes"), Expect::Diverges { before } => json!({"diverges_before": before}) },
    })
}

fn fmt_choice(c: &Choice<hac_dsl::spec::Mat>) -> &'static str {
    match c {
        Choice::Auto => "auto",
        Choice::Given(_) => "given",
    }
}

/// The human-readable summary.
pub fn summary_text(path: &str, spec: &Spec) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "{path}: ok{}",
        spec.title
            .as_ref()
            .map(|t| format!(" — {t}"))
            .unwrap_or_default()
    );
    let _ = writeln!(o, "  units {}", spec.units.describe());
    for s in &spec.subsystems {
        let d = s.dims();
        let opt = |v: Option<usize>| v.map_or("-".to_string(), |x| x.to_string());
        let _ = writeln!(
            o,
            "\n  subsystem {} ({} plant)",
            s.name,
            match s.form {
                PlantForm::Whole => "whole",
                PlantForm::Partition => "partitioned",
            }
        );
        let _ = writeln!(
            o,
            "    dims      n_p {}  m {}  l {}  n_e {}  n {}  p {}  n_g {}  p_g {}",
            d.n_p,
            d.m,
            d.l,
            d.n_e,
            d.n,
            d.p,
            opt(d.n_g),
            opt(d.p_g)
        );
        let _ = writeln!(
            o,
            "    states    inner [{}]  outer [{}]",
            names(&s.inner_states).join(", "),
            names(&s.outer_states).join(", ")
        );
        let _ = writeln!(o, "    inputs    [{}]", names(&s.inputs).join(", "));
        let _ = writeln!(
            o,
            "    measured  inner [{}]  outer [{}]",
            s.measured.join(", "),
            s.outer_measured.join(", ")
        );
        let _ = writeln!(
            o,
            "    regulated inner [{}]  outer [{}]",
            s.regulated.join(", "),
            s.outer_regulated.join(", ")
        );
        let ds = &s.design;
        let x = match &ds.inner.x {
            XChoice::Auto => "auto".to_string(),
            XChoice::Full(_) => "given".to_string(),
            XChoice::Blocks { x22, .. } => format!("by blocks, X22 {}", fmt_choice(x22)),
        };
        let _ = writeln!(
            o,
            "    design    rate {} Hz, sign(Lambda) {:?}, Psi_max {}, X {}",
            num(ds.rate_hz),
            ds.sign_lambda,
            num(ds.psi_max),
            x
        );
        if let Some(od) = &ds.outer {
            let _ = writeln!(
                o,
                "    outer     X_D {}, P_Lambda {}, Q_g {}",
                fmt_choice(&od.x_d),
                fmt_choice(&od.p_lambda),
                fmt_choice(&od.q_g)
            );
        }
        let _ = writeln!(o, "    robust    {}", robust_text(ds));
        for a in &s.actuators {
            if a.is_limited() || a.model != ActuatorModel::Ideal {
                let sig = s.inputs.iter().find(|i| i.name == a.input);
                let _ = writeln!(o, "    actuator  {}", actuator_text(a, sig));
            }
        }
        for x in &s.sensors {
            let _ = writeln!(o, "    sensor    {}", sensor_text(s, x));
        }
        let _ = writeln!(o, "    given     {}", s.given.join(", "));
        for l in &s.limiters {
            let sets: Vec<String> = l
                .limits
                .iter()
                .map(|x| {
                    format!(
                        "{} in [{}, {}]",
                        x.state,
                        num_prec(x.inside, 4),
                        num_prec(x.outside, 4)
                    )
                })
                .collect();
            let _ = writeln!(o, "    limiter   {}: {}", l.name, sets.join(", "));
        }
    }
    if let Some(v) = &spec.vehicle {
        let _ = writeln!(
            o,
            "\n  vehicle {} ({} values, {} strings)",
            v.name,
            v.values.len(),
            v.texts.len()
        );
    }
    if !spec.scenarios.is_empty() {
        let _ = writeln!(o, "\n  scenarios");
    }
    for s in &spec.scenarios {
        let cmds: Vec<&str> = s.commands.iter().map(|c| c.name.as_str()).collect();
        let uncertain = s.events.iter().any(|e| {
            matches!(
                e.action,
                EventAction::LinearUncertainty { .. } | EventAction::PhysicalUncertainty(_)
            )
        });
        let _ = writeln!(
            o,
            "    {:<26} {:>6} s  {:<9} commands [{}]{}{}{}",
            s.name,
            num(s.duration),
            match s.model {
                Model::Linear => "linear",
                Model::Uncoupled => "uncoupled",
                Model::Nonlinear => "nonlinear",
            },
            cmds.join(", "),
            if uncertain { ", uncertainty" } else { "" },
            if s.robust { "" } else { ", robust law off" },
            match s.expect {
                Expect::Completes => "",
                Expect::Diverges { .. } => ", expected to diverge",
            },
        );
    }
    if !spec.campaigns.is_empty() {
        let _ = writeln!(o, "\n  campaigns");
    }
    for c in &spec.campaigns {
        let vary: Vec<&str> = c.vary.iter().map(|v| v.name.as_str()).collect();
        let _ = writeln!(
            o,
            "    {:<26} {} samples of `{}`, {} (seed {}), varies {}",
            c.name,
            c.samples,
            spec.scenarios[c.scenario].name,
            sampling(c.sampling),
            c.seed,
            vary.join(", ")
        );
    }
    o
}

fn sampling(s: hac_dsl::spec::Sampling) -> String {
    match s {
        hac_dsl::spec::Sampling::Random => "random".into(),
        hac_dsl::spec::Sampling::Latin => "latin hypercube".into(),
        hac_dsl::spec::Sampling::Grid { levels } => format!("grid of {levels} levels"),
    }
}
