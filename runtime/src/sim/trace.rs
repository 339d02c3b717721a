//! Traces: one row per controller sample (or every k-th), in display units, written as CSV with
//! the columns users look for: `t`, every plant state by name, `u_<input>`, then
//! `<subsystem>.<input>.actual` (what the plant's actuators made of `u`) for a loop whose
//! actuators act at all, `<name>` for a commanded output that is no state, `cmd_<name>` for each
//! external command, `r_<name>` and `zpcmd_<name>` for the inner-loop command signals, `gamma`
//! for a limiter and `ref_<state>` for the reference model's value of each limited state. The
//! values are recorded in base units and scaled on output, so the trace also serves numeric
//! checks.

use std::io::{self, Write};

use super::scenario::Sample;

/// A column and how it is displayed.
#[derive(Clone, Debug, PartialEq)]
pub struct Column {
    /// Header name.
    pub name: String,
    /// Display unit, as the spec wrote it (e.g. `deg/s`); `None`: base unit.
    pub unit: Option<String>,
    /// Display value = base value * `per_base`.
    pub per_base: f64,
}

/// A limiter set to shade in plots: the state's column and its annulus (base units) about the
/// state's operating point (the limiter acts on perturbations; a nonlinear plant's columns are
/// absolute).
#[derive(Clone, Debug, PartialEq)]
pub struct Band {
    /// Column of the limited state.
    pub column: String,
    /// Operating point of that state (0 for the linear model).
    pub centre: f64,
    /// gamma = 0 inside.
    pub inside: f64,
    /// gamma = 1 outside.
    pub outside: f64,
}

/// The names a trace needs for one loop.
#[derive(Clone, Debug, PartialEq)]
pub struct LoopNames {
    /// Subsystem name (names the gamma column when several loops have a limiter).
    pub subsystem: String,
    /// Inputs u, in order.
    pub inputs: Vec<String>,
    /// Log the achieved inputs ([`Sample::achieved`]) as `<subsystem>.<input>.actual`: set it
    /// only where actuators limit or lag the inputs, so that the traces of a design flown as
    /// certified keep their columns.
    pub achieved: bool,
    /// Inner regulated outputs z_p, in order (for `r_` and `zpcmd_`).
    pub regulated: Vec<String>,
    /// Per command slot: the commanded output's name when the scenario commands it.
    pub commands: Vec<Option<String>>,
    /// Offset of the command slots in the loop's `[z_p; z_g]`: 0 when the slots are z_p (outer
    /// loop open or absent), n_e when they are z_g.
    pub slot_offset: usize,
    /// Log the law's command before the output limiter ([`Output::u_cmd`]) as `ucmd_<input>`:
    /// set it where the controller limits its output (actuator limits in the spec), so that a
    /// reader sees how far the command went beyond what was applied (`u_<input>`); elsewhere the
    /// two are equal and the traces keep their columns.
    ///
    /// [`Output::u_cmd`]: crate::controller::Output::u_cmd
    pub commanded: bool,
    /// Log gamma (the scenario flies this loop with a limiter).
    pub limiter: bool,
    /// The limiter's states, as (index in the reference model's `xbar_m`, state name): logged
    /// as `ref_<name>`, the reference model's value. The limiter acts on that value (gamma is
    /// its ramp), not on the plant's, so a reader needs both to see which one leaves the set.
    pub limited: Vec<(usize, String)>,
}

/// What is logged of one loop.
#[derive(Clone, Debug)]
struct LoopLayout {
    /// Command slots, with the operating point of the commanded state added to each.
    slots: Vec<(usize, f64)>,
    /// Log `u_cmd`.
    commanded: bool,
    /// Log gamma.
    gamma: bool,
    /// Limited states: index in `xbar_m`, operating point.
    limited: Vec<(usize, f64)>,
}

/// What is recorded where, derived once from the names.
#[derive(Clone, Debug)]
struct Layout {
    /// Per loop, in the order of the loops.
    loops: Vec<LoopLayout>,
    /// Achieved inputs logged: (offset in `u`, count), per loop that logs them.
    achieved: Vec<(usize, usize)>,
    /// Commanded outputs that are not plant states, logged under their own name:
    /// (loop, index in `[z_p; z_g]`).
    outputs: Vec<(usize, usize)>,
}

/// A recorded run.
#[derive(Clone, Debug)]
pub struct Trace {
    /// Columns, `t` first.
    pub columns: Vec<Column>,
    /// Row-major values in base units.
    pub data: Vec<f64>,
    /// Events to mark: (time, label).
    pub events: Vec<(f64, String)>,
    /// Limiter sets to shade.
    pub bands: Vec<Band>,
    /// (command column, column of the output it commands) pairs, for dashed overlays.
    pub tracks: Vec<(String, String)>,
    /// (`ref_` column, column of the limited state) pairs: the reference model's value of a
    /// limited state, for dashed overlays (not a command: no tracking metric).
    pub references: Vec<(String, String)>,
    /// The columns holding a limiter's gamma (one per loop flown with a limiter).
    pub gamma_columns: Vec<String>,
    /// The controller's signals (`cmd_`, `r_`, `zpcmd_`, gamma and `ref_` columns), as opposed
    /// to plant states, inputs and outputs: named here so that no reader has to guess from a
    /// prefix.
    pub derived: Vec<String>,
    /// Columns to draw (empty: every state and input). A nonlinear plant has more states
    /// (actuators, position) than a reader wants in a figure.
    pub plot: Vec<String>,
    every: usize,
    seen: usize,
    layout: Layout,
}

/// Two columns with the same name.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("two trace columns are named `{0}`: rename a state, input or output in the spec")]
pub struct DuplicateColumn(pub String);

impl Trace {
    /// An empty trace for a plant with `states` (and their operating point `x0`: commands are
    /// perturbations, states absolute, so a command is logged about the operating point of the
    /// state it commands) and loops named by `loops`, recording every `every`-th sample (at least
    /// 1). `unit` gives the display unit of a state or output name.
    pub fn new(
        states: &[String],
        x0: &[f64],
        loops: &[LoopNames],
        every: usize,
        unit: &dyn Fn(&str) -> Option<(String, f64)>,
    ) -> Result<Self, DuplicateColumn> {
        let col = |name: String, of: &str| {
            let (unit, per_base) = unit(of).map_or((None, 1.0), |(u, s)| (Some(u), s));
            Column {
                name,
                unit,
                per_base,
            }
        };
        let mut columns = vec![Column {
            name: "t".into(),
            unit: Some("s".into()),
            per_base: 1.0,
        }];
        columns.extend(states.iter().map(|s| col(s.clone(), s)));
        for l in loops {
            columns.extend(l.inputs.iter().map(|i| col(format!("u_{i}"), i)));
        }
        let mut layout = Layout {
            loops: Vec::new(),
            achieved: Vec::new(),
            outputs: Vec::new(),
        };
        let mut u0 = 0;
        for l in loops {
            if l.achieved {
                columns.extend(
                    l.inputs
                        .iter()
                        .map(|i| col(format!("{}.{i}.actual", l.subsystem), i)),
                );
                layout.achieved.push((u0, l.inputs.len()));
            }
            u0 += l.inputs.len();
        }
        let mut tracks = Vec::new();
        let mut references = Vec::new();
        let mut gamma_columns = Vec::new();
        for (li, l) in loops.iter().enumerate() {
            for (k, c) in l.commands.iter().enumerate() {
                if let Some(name) = c {
                    if !states.contains(name) {
                        columns.push(col(name.clone(), name));
                        layout.outputs.push((li, l.slot_offset + k));
                    }
                }
            }
        }
        let with_limiter = loops.iter().filter(|l| l.limiter).count();
        // Everything from here on is the controller's.
        let first_derived = columns.len();
        let operating_point = |name: &str| {
            states
                .iter()
                .position(|s| s == name)
                .and_then(|i| x0.get(i).copied())
                .unwrap_or(0.0)
        };
        for l in loops {
            let mut slots = Vec::new();
            for (k, c) in l.commands.iter().enumerate() {
                if let Some(name) = c {
                    columns.push(col(format!("cmd_{name}"), name));
                    tracks.push((format!("cmd_{name}"), name.clone()));
                    slots.push((k, operating_point(name)));
                }
            }
            for z in &l.regulated {
                columns.push(col(format!("r_{z}"), z));
            }
            for z in &l.regulated {
                columns.push(col(format!("zpcmd_{z}"), z));
            }
            if l.commanded {
                columns.extend(l.inputs.iter().map(|i| col(format!("ucmd_{i}"), i)));
            }
            if l.limiter {
                let mut name = if with_limiter > 1 {
                    format!("gamma_{}", l.subsystem)
                } else {
                    "gamma".to_string()
                };
                // `gamma` is also a common state name (flight-path angle): the modulation
                // yields the name rather than the user's state.
                if columns.iter().any(|c| c.name == name) {
                    name = format!("{name}_limiter");
                }
                gamma_columns.push(name.clone());
                columns.push(col(name, ""));
            }
            let mut limited = Vec::new();
            if l.limiter {
                for (index, name) in &l.limited {
                    columns.push(col(format!("ref_{name}"), name));
                    references.push((format!("ref_{name}"), name.clone()));
                    limited.push((*index, operating_point(name)));
                }
            }
            layout.loops.push(LoopLayout {
                slots,
                commanded: l.commanded,
                gamma: l.limiter,
                limited,
            });
        }
        for (i, c) in columns.iter().enumerate() {
            if columns[..i].iter().any(|d| d.name == c.name) {
                return Err(DuplicateColumn(c.name.clone()));
            }
        }
        let derived = columns
            .iter()
            .skip(first_derived)
            .map(|c| c.name.clone())
            .collect();
        Ok(Self {
            gamma_columns,
            derived,
            columns,
            data: Vec::new(),
            events: Vec::new(),
            bands: Vec::new(),
            tracks,
            references,
            plot: Vec::new(),
            every: every.max(1),
            seen: 0,
            layout,
        })
    }

    /// Record a sample (every `every`-th one).
    pub fn record(&mut self, s: &Sample) {
        let keep = self.seen % self.every == 0;
        self.seen += 1;
        if keep {
            push_row(&self.layout, s, &mut self.data);
        }
    }

    /// The row [`Self::record`] would append for `s`, written into `row` (cleared first), in
    /// base units and column order. A recorder that does not keep every row (it streams them to
    /// a file, or folds them into metrics) builds its rows here, so that they are the trace's
    /// exactly.
    pub fn row(&self, s: &Sample, row: &mut Vec<f64>) {
        row.clear();
        push_row(&self.layout, s, row);
    }

    /// Every `k`-th row of this trace (for golden files and plots of long runs).
    pub fn decimated(&self, k: usize) -> Trace {
        let w = self.columns.len();
        let mut t = self.clone();
        t.data = self
            .data
            .chunks_exact(w)
            .step_by(k.max(1))
            .flatten()
            .copied()
            .collect();
        t
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.data.len() / self.columns.len()
    }

    /// Index of a column.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c.name == name)
    }

    /// A column in base units.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let j = self.index(name)?;
        let w = self.columns.len();
        Some(self.data.chunks_exact(w).map(|r| r[j]).collect())
    }

    /// CSV in display units (the spec's, e.g. deg where a state is declared in deg): a header of
    /// plain names, so that pandas/MATLAB read it as is, then one row per recorded sample.
    /// Numbers are printed in the shortest form that reads back to the same f64, which keeps
    /// golden files exact.
    pub fn write_csv(&self, w: &mut dyn Write) -> io::Result<()> {
        self.write_csv_every(w, 1)
    }

    /// [`Self::write_csv`] of every `k`-th recorded row (the rows [`Self::decimated`] keeps),
    /// without copying the trace.
    pub fn write_csv_every(&self, w: &mut dyn Write, k: usize) -> io::Result<()> {
        self.write_csv_header(w)?;
        let mut line = String::new();
        for row in self.data.chunks_exact(self.columns.len()).step_by(k.max(1)) {
            self.write_csv_row(w, row, &mut line)?;
        }
        Ok(())
    }

    /// The CSV header line of [`Self::write_csv`]: the column names.
    pub fn write_csv_header(&self, w: &mut dyn Write) -> io::Result<()> {
        let names: Vec<&str> = self.columns.iter().map(|c| c.name.as_str()).collect();
        writeln!(w, "{}", names.join(","))
    }

    /// One CSV line of [`Self::write_csv`] for `row` (base units, one value per column), built in
    /// `line` (a buffer the caller keeps between rows). A recorder that streams its rows writes
    /// them here, so that its file is byte for byte the one [`Self::write_csv_every`] writes.
    pub fn write_csv_row(
        &self,
        w: &mut dyn Write,
        row: &[f64],
        line: &mut String,
    ) -> io::Result<()> {
        use std::fmt::Write as _;
        line.clear();
        for (j, (v, c)) in row.iter().zip(&self.columns).enumerate() {
            if j > 0 {
                line.push(',');
            }
            let d = v * c.per_base;
            let _ = write!(line, "{d:?}");
        }
        writeln!(w, "{line}")
    }
}

/// Append the row of sample `s` to `out` as `layout` says: `t`, the plant's states, the inputs,
/// the achieved inputs, the outputs that are no state, then each loop's controller signals
/// (commands, `r`, `z_p,cmd`, `u_cmd`, gamma, the limited states' references).
fn push_row(layout: &Layout, s: &Sample, out: &mut Vec<f64>) {
    out.push(s.t);
    out.extend_from_slice(s.x);
    out.extend_from_slice(s.u);
    for &(u0, m) in &layout.achieved {
        out.extend_from_slice(&s.achieved[u0..u0 + m]);
    }
    for &(li, k) in &layout.outputs {
        out.push(s.regulated[li][k]);
    }
    for (li, l) in layout.loops.iter().enumerate() {
        let (cmd, o) = (&s.commands[li], &s.outputs[li]);
        out.extend(l.slots.iter().map(|&(k, x0)| x0 + cmd[k]));
        out.extend(o.r.iter());
        out.extend(o.z_p_cmd.iter());
        if l.commanded {
            out.extend(o.u_cmd.iter());
        }
        if l.gamma {
            out.push(o.gamma);
        }
        let xbar = &s.references[li];
        out.extend(l.limited.iter().map(|&(i, x0)| x0 + xbar[i]));
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::DVector;

    use super::*;
    use crate::controller::Output;

    fn names(limiter: bool) -> LoopNames {
        LoopNames {
            subsystem: "lateral".into(),
            inputs: vec!["aileron".into()],
            achieved: false,
            regulated: vec!["r".into()],
            commands: vec![Some("psi".into())],
            slot_offset: 1,
            commanded: false,
            limiter,
            // phi is the first outer state: index n = 3 of xbar_m = [x_m (3); x_gm (2); x_fm].
            limited: vec![(3, "phi".into())],
        }
    }

    /// One loop's signals at a sample, with the limiter's `gamma`.
    fn one_output(gamma: f64) -> Output {
        Output {
            u: DVector::from_vec(vec![0.2]),
            u_cmd: DVector::from_vec(vec![0.2]),
            r: DVector::from_vec(vec![0.01]),
            z_p_cmd: DVector::from_vec(vec![0.02]),
            z_g_cmd: DVector::from_vec(vec![0.5]),
            gamma,
            e_y: DVector::from_vec(vec![0.0]),
        }
    }

    #[test]
    fn reference_of_a_limited_state_is_logged_about_its_operating_point() {
        let states: Vec<String> = ["r", "phi", "psi"].iter().map(|s| s.to_string()).collect();
        let x0 = [0.0, 0.3, 0.1];
        let mut tr = Trace::new(&states, &x0, &[names(true)], 1, &|_| None).unwrap();
        let out = one_output(0.25);
        let xbar = vec![0.0, 0.0, 0.0, 0.05, -0.02, 0.7];
        tr.record(&Sample {
            t: 0.5,
            x: &[0.01, 0.34, 0.12],
            u: &[0.2],
            achieved: &[0.2],
            commands: &[vec![0.4]],
            outputs: &[out],
            regulated: &[vec![0.01, 0.12]],
            references: &[xbar],
        });
        let col = |n: &str| tr.column(n).unwrap()[0];
        assert_eq!(col("ref_phi"), 0.3 + 0.05);
        assert_eq!(col("cmd_psi"), 0.1 + 0.4);
        assert_eq!(col("gamma"), 0.25);
        assert_eq!(
            tr.references,
            vec![("ref_phi".to_string(), "phi".to_string())]
        );
        assert!(tr.derived.contains(&"ref_phi".to_string()));
        // Without the limiter flying there is nothing to log.
        let tr = Trace::new(&states, &x0, &[names(false)], 1, &|_| None).unwrap();
        assert!(tr.index("ref_phi").is_none() && tr.references.is_empty());
    }

    /// A row built by [`Trace::row`] and written by [`Trace::write_csv_row`] is the kept trace's
    /// row and CSV line, byte for byte: a recorder that streams its rows writes the same file.
    #[test]
    fn streamed_rows_are_the_kept_rows() {
        let states: Vec<String> = ["r", "phi", "psi"].iter().map(|s| s.to_string()).collect();
        let unit = |n: &str| (n == "phi").then(|| ("deg".to_string(), 57.29577951308232));
        let mut kept = Trace::new(&states, &[0.0, 0.3, 0.1], &[names(true)], 2, &unit).unwrap();
        let header = kept.clone();
        let (mut streamed, mut row, mut line) = (Vec::new(), Vec::new(), String::new());
        header.write_csv_header(&mut streamed).unwrap();
        for k in 0..7 {
            let out = one_output(0.1 * k as f64);
            let x = [0.01 * k as f64, 0.3 - 1e-3 * k as f64, 1.0 / 3.0];
            let s = Sample {
                t: k as f64 * 0.01,
                x: &x,
                u: &[0.2],
                achieved: &[0.2],
                commands: &[vec![0.4]],
                outputs: &[out],
                regulated: &[vec![0.01, 0.12]],
                references: &[vec![0.0, 0.0, 0.0, 0.05, -0.02, 0.7]],
            };
            kept.record(&s);
            if k % 2 == 0 {
                header.row(&s, &mut row);
                header
                    .write_csv_row(&mut streamed, &row, &mut line)
                    .unwrap();
            }
        }
        let mut whole = Vec::new();
        kept.write_csv(&mut whole).unwrap();
        assert_eq!(kept.rows(), 4);
        assert_eq!(
            String::from_utf8(streamed).unwrap(),
            String::from_utf8(whole).unwrap()
        );
    }

    /// A loop whose actuators act logs what the plant got next to what was commanded, in the
    /// input's unit; one that does not keeps its columns.
    #[test]
    fn achieved_inputs_are_logged_only_where_asked() {
        let states: Vec<String> = ["r", "phi", "psi"].iter().map(|s| s.to_string()).collect();
        let unit = |n: &str| (n == "aileron").then(|| ("deg".to_string(), 57.0));
        let mut with = names(false);
        with.achieved = true;
        let mut tr = Trace::new(&states, &[0.0; 3], &[with], 1, &unit).unwrap();
        let out = one_output(0.0);
        tr.record(&Sample {
            t: 0.0,
            x: &[0.0; 3],
            u: &[0.2],
            achieved: &[0.1],
            commands: &[vec![0.4]],
            outputs: &[out],
            regulated: &[vec![0.0, 0.0]],
            references: &[vec![0.0; 6]],
        });
        let j = tr.index("lateral.aileron.actual").unwrap();
        assert_eq!(j, tr.index("u_aileron").unwrap() + 1);
        assert_eq!(tr.column("lateral.aileron.actual").unwrap(), vec![0.1]);
        assert_eq!(tr.columns[j].unit.as_deref(), Some("deg"));
        assert!(!tr.derived.contains(&"lateral.aileron.actual".to_string()));
        let tr = Trace::new(&states, &[0.0; 3], &[names(false)], 1, &unit).unwrap();
        assert!(tr.columns.iter().all(|c| !c.name.ends_with(".actual")));
    }

    /// `ucmd_` columns appear only where asked, after the loop's `zpcmd_` columns and before
    /// gamma, holding the law's command, not the limited output.
    #[test]
    fn the_law_command_is_logged_only_where_asked() {
        let plain = Trace::new(&["q".into()], &[0.0], &[names(true)], 1, &|_| None).unwrap();
        assert!(plain.index("ucmd_aileron").is_none());
        let mut with = names(true);
        with.commanded = true;
        let mut tr = Trace::new(&["q".into()], &[0.0], &[with], 1, &|_| None).unwrap();
        let j = tr.index("ucmd_aileron").unwrap();
        assert_eq!(j, tr.index("zpcmd_r").unwrap() + 1);
        assert_eq!(j + 1, tr.index("gamma").unwrap());
        let mut out = one_output(0.5);
        out.u_cmd = DVector::from_vec(vec![0.9]);
        tr.record(&Sample {
            t: 0.0,
            x: &[0.1],
            u: &[0.2],
            achieved: &[0.2],
            commands: &[vec![0.0]],
            outputs: &[out],
            regulated: &[vec![0.0, 0.0]],
            references: &[vec![0.0; 6]],
        });
        assert_eq!(tr.column("ucmd_aileron").unwrap(), vec![0.9]);
        assert_eq!(tr.column("u_aileron").unwrap(), vec![0.2]);
    }
}
