//! A subsystem's `sensor` blocks: the range each measurement must lie in before the controller
//! uses it (issue 14 item 7). The controller refuses a step with a measurement outside its range
//! and keeps its state, so that one faulty sample never reaches the adaptive law.

use std::collections::HashMap;

use crate::ast::{self, Span};
use crate::diag::suggest;
use crate::spec::*;
use crate::units::Dim;

use super::{e, list, tight, Lowerer};

/// The settings of a `sensor` block.
const SENSOR_KEYS: &[&str] = &["min", "max"];

impl<'s> Lowerer<'s> {
    /// The subsystem's [`Sensor`]s, one per `sensor` block, each naming an output the
    /// controller's step reads (`measure` or `regulate`).
    pub(super) fn sensors(
        &mut self,
        s: &ast::Subsystem,
        sub: &Subsystem,
        here: &str,
    ) -> Vec<Sensor> {
        let mut names: Vec<&str> = Vec::new();
        for n in sub
            .measured
            .iter()
            .chain(&sub.regulated)
            .chain(&sub.outer_measured)
        {
            if !names.contains(&n.as_str()) {
                names.push(n);
            }
        }
        let mut out = Vec::new();
        let mut seen: HashMap<String, Span> = HashMap::new();
        for it in &s.items {
            let ast::SubItem::Sensor(b) = it else {
                continue;
            };
            let name = b.output.name.as_str();
            if !names.contains(&name) {
                let err = e(
                    "hac::unknown-name",
                    b.output.span,
                    format!("`{name}` is not a measured or regulated output of {here}"),
                )
                .label("not an output the controller reads")
                .help(suggest(name, names.iter().copied()).unwrap_or_else(|| {
                    format!(
                        "a sensor range is for an output the controller reads (`measure` or \
                         `regulate`): {}",
                        list(&names)
                    )
                }));
                self.push(err);
                continue;
            }
            if let Some(prev) = seen.insert(name.to_string(), b.output.span) {
                let (line, _) = crate::diag::line_col(self.src, prev.start);
                self.push(
                    e(
                        "hac::duplicate",
                        b.output.span,
                        format!("output `{name}` has two `sensor` blocks"),
                    )
                    .label(format!("first on line {line}"))
                    .help("give each output's range in one `sensor` block"),
                );
                continue;
            }
            if let Some(sensor) = self.sensor(b, state_unit(s, name), sub_display(sub, name)) {
                out.push(sensor);
            }
        }
        out
    }

    /// `sensor NAME { min max }`: both bounds in the output's unit (a state's declared one),
    /// about the trim, with `min < 0 < max` (the trim is a valid measurement).
    fn sensor(
        &mut self,
        b: &ast::SensorBlock,
        want: Option<Dim>,
        display: Option<&DisplayUnit>,
    ) -> Option<Sensor> {
        let name = b.output.name.as_str();
        let before = self.errors.len();
        let gs = self.keyed(&b.settings, SENSOR_KEYS, &format!("sensor `{name}`"));
        if b.settings.is_empty() {
            self.push(
                e(
                    "hac::missing",
                    b.output.span,
                    format!("sensor `{name}` gives no range"),
                )
                .label("no `min` or `max`")
                .help("write `sensor NAME { min = ...  max = ... }` (either may be left out)"),
            );
            return None;
        }
        let mut bounds: [Option<(f64, Span)>; 2] = [None, None];
        for (i, key) in ["min", "max"].into_iter().enumerate() {
            let Some(st) = gs.iter().find(|g| g.key == key).map(|g| g.setting) else {
                continue;
            };
            let Some(x) = self.expr_of(st) else { continue };
            let what = format!("`{key}` of sensor `{name}`");
            let Some((v, dim)) = self.actuator_scalar(x, &what) else {
                continue;
            };
            let desc = display.map_or_else(String::new, |d| {
                format!("in {}, the unit of `{name}`", d.text)
            });
            if !self.actuator_dim(x, &what, dim, want, &desc) {
                continue;
            }
            bounds[i] = Some((v, tight(st)));
        }
        if self.errors.len() > before {
            return None;
        }
        let [min, max] = bounds;
        if !self.contains_trim(
            name,
            min,
            max,
            0.0,
            display,
            "`min` and `max` are deviations from the trim (what the controller receives), where \
             the measurement is 0",
        ) {
            return None;
        }
        Some(Sensor {
            output: name.to_string(),
            span: b.span,
            min: min.map_or(f64::NEG_INFINITY, |m| m.0),
            max: max.map_or(f64::INFINITY, |m| m.0),
        })
    }
}

/// The dimension of the declared unit of state `name` (None: not a state, or no unit given).
fn state_unit(s: &ast::Subsystem, name: &str) -> Option<Dim> {
    s.items.iter().find_map(|it| match it {
        ast::SubItem::States(sd) => sd
            .order
            .iter()
            .flatten()
            .chain(&sd.inner)
            .chain(sd.outer.iter().flatten())
            .find(|sig| sig.name.name == name)
            .and_then(|sig| sig.display_unit.map(|(u, _)| u.dim)),
        _ => None,
    })
}

/// The display unit of state `name`, for messages.
fn sub_display<'a>(sub: &'a Subsystem, name: &str) -> Option<&'a DisplayUnit> {
    sub.inner_states
        .iter()
        .chain(&sub.outer_states)
        .find(|sig| sig.name == name)
        .and_then(|sig| sig.display.as_ref())
}
