//! The command generators a scenario's `command` uses: `step`, `doublet`, `square`, `ramp` and
//! `table`.

use std::collections::HashMap;

use crate::ast::{self, Expr, ExprKind};
use crate::diag::suggest;
use crate::spec::*;
use crate::units::Dim;

use super::{e, suggest_or, Lowerer};

/// A generator's named arguments, by name.
type NamedArgs<'a> = HashMap<&'a str, &'a Expr>;

impl<'s> Lowerer<'s> {
    /// `command OUTPUT = GENERATOR(...)`: the generator, known by name, with its arguments
    /// checked, then lowered by its kind: a `table` or a waveform.
    pub(super) fn generator(&mut self, x: &Expr) -> Option<SignalGen> {
        let ExprKind::Call(name, args) = &x.kind else {
            self.push(
                e(
                    "hac::command",
                    x.span,
                    "a command must be a generator such as `step(1 deg)`",
                )
                .label("not a generator")
                .help("generators are: step, doublet, square, ramp, table"),
            );
            return None;
        };
        let known: &[(&str, &[&str])] = &[
            ("step", &["at"]),
            ("doublet", &["at", "width"]),
            ("square", &["period", "at", "offset"]),
            ("ramp", &["at", "until"]),
            ("table", &["times", "values"]),
        ];
        let Some((gname, named)) = known.iter().find(|(n, _)| *n == name.name) else {
            let mut err = e(
                "hac::command",
                name.span,
                format!("unknown command generator `{}`", name.name),
            )
            .label("not a generator");
            err = err.help(
                suggest(&name.name, known.iter().map(|k| k.0))
                    .unwrap_or_else(|| "generators are: step, doublet, square, ramp, table".into()),
            );
            self.push(err);
            return None;
        };
        let (positional, named_args) = self.generator_args(x, gname, named, args)?;
        match *gname {
            "table" => self.table(x, &named_args),
            g => self.waveform(x, g, &positional, &named_args),
        }
    }

    /// The arguments of generator `gname`: how many unnamed (the amplitude; none for `table`),
    /// and its named arguments (`named`), each once. Separate because every generator's
    /// arguments follow the same rules.
    fn generator_args<'a>(
        &mut self,
        x: &Expr,
        gname: &str,
        named: &[&str],
        args: &'a [ast::Arg],
    ) -> Option<(Vec<&'a ast::Arg>, NamedArgs<'a>)> {
        let positional: Vec<&ast::Arg> = args.iter().filter(|a| a.name.is_none()).collect();
        let mut named_args: NamedArgs = HashMap::new();
        for a in args.iter().filter(|a| a.name.is_some()) {
            let n = a.name.as_ref().expect("filtered");
            if !named.contains(&n.name.as_str()) {
                let mut err = e(
                    "hac::command",
                    n.span,
                    format!("`{gname}` has no argument `{}`", n.name),
                )
                .label("unknown argument");
                err = err.help(suggest_or(&n.name, named, "its named arguments are"));
                self.push(err);
                return None;
            }
            if named_args.insert(n.name.as_str(), &a.value).is_some() {
                self.push(
                    e(
                        "hac::duplicate",
                        n.span,
                        format!("argument `{}` is given twice", n.name),
                    )
                    .label("again"),
                );
                return None;
            }
        }
        let want_pos = if gname == "table" { 0 } else { 1 };
        if positional.len() != want_pos {
            let msg = if want_pos == 1 {
                format!(
                    "`{gname}` takes one unnamed argument (the amplitude), found {}",
                    positional.len()
                )
            } else {
                format!("`table` takes only named arguments (`times = [...]`, `values = [...]`), found {} unnamed", positional.len())
            };
            self.push(e("hac::command", x.span, msg).label("arguments"));
            return None;
        }
        Some((positional, named_args))
    }

    /// `table(times = [...], values = [...])`: a piecewise-linear command through the points,
    /// times strictly increasing. Separate because it has no amplitude and no `at`.
    fn table(&mut self, x: &Expr, named_args: &NamedArgs) -> Option<SignalGen> {
        let (Some(tx), Some(vx)) = (named_args.get("times"), named_args.get("values")) else {
            self.push(
                e(
                    "hac::command",
                    x.span,
                    "`table` needs `times = [...]` and `values = [...]`",
                )
                .label("incomplete table"),
            );
            return None;
        };
        let (tv, vv) = (self.eval(tx)?, self.eval(vx)?);
        let (times, values): (Vec<f64>, Vec<f64>) = (
            tv.m.iter().copied().collect(),
            vv.m.iter().copied().collect(),
        );
        if times.len() != values.len() || times.is_empty() {
            self.push(
                e(
                    "hac::command",
                    x.span,
                    format!(
                        "`table` has {} times and {} values",
                        times.len(),
                        values.len()
                    ),
                )
                .label("lengths differ"),
            );
            return None;
        }
        if times.windows(2).any(|w| w[1] <= w[0]) {
            self.push(
                e(
                    "hac::command",
                    tx.span,
                    "`times` must be strictly increasing",
                )
                .label("not increasing"),
            );
            return None;
        }
        if tv.dim.is_some_and(|d| d != Dim::TIME) {
            self.push(e("hac::unit", tx.span, "`times` must be times").label("wrong unit"));
            return None;
        }
        Some(SignalGen::Table { times, values })
    }

    /// `step`, `doublet`, `square` and `ramp`: the amplitude (or slope) and its times `at`,
    /// `width`, `period`, `offset`, `until`. Separate from `table` because these share the
    /// amplitude and the start time.
    fn waveform(
        &mut self,
        x: &Expr,
        g: &str,
        positional: &[&ast::Arg],
        named_args: &NamedArgs,
    ) -> Option<SignalGen> {
        let time = |l: &mut Self, k: &str, default: Option<f64>| -> Option<Option<f64>> {
            match named_args.get(k) {
                Some(ex) => l
                    .scalar_of(ex, &format!("`{k}`"), Some(Dim::TIME))
                    .map(Some),
                None => Some(default),
            }
        };
        let amp = self.scalar_of(&positional[0].value, "the amplitude", None)?;
        let at = time(self, "at", Some(0.0))?.unwrap_or(0.0);
        match g {
            "step" => Some(SignalGen::Step { amplitude: amp, at }),
            "doublet" => {
                let width = time(self, "width", Some(1.0))?.unwrap_or(1.0);
                if width <= 0.0 {
                    self.push(e("hac::range", x.span, "`width` must be positive").label("width"));
                    return None;
                }
                Some(SignalGen::Doublet {
                    amplitude: amp,
                    at,
                    width,
                })
            }
            "square" => {
                let Some(period) = time(self, "period", None)? else {
                    self.push(
                        e("hac::command", x.span, "`square` needs `period = ...`")
                            .label("no period"),
                    );
                    return None;
                };
                if period <= 0.0 {
                    self.push(e("hac::range", x.span, "`period` must be positive").label("period"));
                    return None;
                }
                let offset = match named_args.get("offset") {
                    Some(ex) => self.scalar_of(ex, "`offset`", None)?,
                    None => 0.0,
                };
                Some(SignalGen::Square {
                    amplitude: amp,
                    period,
                    at,
                    offset,
                })
            }
            _ => {
                let until = time(self, "until", None)?;
                if until.is_some_and(|u| u <= at) {
                    self.push(
                        e("hac::range", x.span, "`until` must be after `at`").label("empty ramp"),
                    );
                    return None;
                }
                Some(SignalGen::Ramp {
                    slope: amp,
                    at,
                    until,
                })
            }
        }
    }
}
