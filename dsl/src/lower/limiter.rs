//! A subsystem's `limiter` blocks: the state limiter of Sec. 3.6 (`Q_bar`, `k_r` and `R_lim` of
//! (3.91)-(3.92)) and its `limit STATE: inside A, outside B` annuli.

use crate::ast::{self, Value};
use crate::spec::*;

use super::{e, suggest_or, Lowerer};

impl<'s> Lowerer<'s> {
    /// The subsystem's `limiter` blocks, into `sub.limiters`, each name once. Separate from
    /// [`Self::limiter`] because a limiter's name is checked against the others of its
    /// subsystem, and a limiter reads the subsystem's design, so it comes after.
    pub(super) fn limiters_of(&mut self, s: &ast::Subsystem, sub: &mut Subsystem, here: &str) {
        use ast::SubItem as I;
        for it in &s.items {
            if let I::Limiter(lb) = it {
                if let Some(lim) = self.limiter(lb, sub, here) {
                    if sub.limiters.iter().any(|x| x.name == lim.name) {
                        let sp = lb.name.as_ref().map_or(lb.span, |n| n.span);
                        self.push(
                            e(
                                "hac::duplicate",
                                sp,
                                format!("{here} has two limiters named `{}`", lim.name),
                            )
                            .label("same name")
                            .help("name each limiter: `limiter beta { ... }`"),
                        );
                        continue;
                    }
                    sub.limiters.push(lim);
                }
            }
        }
    }

    /// A `limiter` block: the state limiter of Sec. 3.6 acting through the outer loop's
    /// reference model, its knobs `Q_bar`, `k_r`, `R_lim` of (3.91)-(3.92) and its limits, of
    /// which it needs at least one.
    fn limiter(&mut self, lb: &ast::LimiterBlock, sub: &Subsystem, here: &str) -> Option<Limiter> {
        let name = lb
            .name
            .as_ref()
            .map_or("default".to_string(), |n| n.name.clone());
        let dims = sub.dims();
        let (Some(n_g), Some(n_eg)) = (dims.n_g, dims.n_eg) else {
            self.push(
                e(
                    "hac::partition",
                    lb.span,
                    format!("{here} has a limiter but no outer loop"),
                )
                .label("limiter")
                .help("the state limiter of Sec. 3.6 acts through the outer-loop reference model"),
            );
            return None;
        };
        let nbar = dims.n + n_g + n_eg;
        let gs = self.keyed(
            &lb.settings,
            &["Q_bar", "k_r", "R_lim"],
            "a `limiter` block",
        );
        let (mut q_bar, mut k_r, mut r_lim) = (Some(Choice::Auto), None, None);
        for g in &gs {
            if g.key == "Q_bar" && matches!(g.setting.value, Value::Auto(_)) {
                continue;
            }
            let Some(x) = self.expr_of(g.setting) else {
                continue;
            };
            let ne = dims.n_e;
            match g.key {
                "Q_bar" => {
                    q_bar = self
                        .sized(
                            x,
                            "Q_bar",
                            nbar,
                            nbar,
                            "the reference-model state of (3.13)",
                            true,
                        )
                        .map(Choice::Given)
                }
                "k_r" => {
                    // (3.91)-(3.92): B_bar k_r adds to B_bar_m, so k_r maps outer commands
                    // to inner ones (n_e x n_eg), and R_lim weights K_lim's n_eg rows.
                    k_r = self.sized(
                        x,
                        "k_r",
                        ne,
                        n_eg,
                        "inner regulated outputs by outer regulated outputs",
                        ne == n_eg,
                    )
                }
                _ => {
                    let v = self.sized(
                        x,
                        "R_lim",
                        n_eg,
                        n_eg,
                        "one row and column per outer regulated output",
                        true,
                    );
                    r_lim = self.definite(v, x, "R_lim", false)
                }
            }
        }
        for (k, present) in [("k_r", k_r.is_some()), ("R_lim", r_lim.is_some())] {
            if !present && !gs.iter().any(|g| g.key == k) {
                self.push(
                    e(
                        "hac::missing",
                        lb.span,
                        format!("limiter `{name}` of {here} has no `{k}`"),
                    )
                    .label("limiter")
                    .help(format!("add `{k} = ...` ((3.91)-(3.92))")),
                );
            }
        }
        let limits = self.limit_sets(lb, sub, here);
        if lb.limits.is_empty() {
            self.push(
                e(
                    "hac::missing",
                    lb.span,
                    format!("limiter `{name}` of {here} limits nothing"),
                )
                .label("no `limit`")
                .help("add `limit STATE: inside A, outside B`"),
            );
        }
        Some(Limiter {
            name,
            q_bar: q_bar?,
            k_r: k_r?,
            r_lim: r_lim?,
            limits,
        })
    }

    /// The `limit STATE: inside A, outside B` lines of a limiter: each a state of the
    /// subsystem, with the annulus in which the limiter's gamma ramps from 0 to 1 not empty.
    /// Separate from the knobs because each limit is checked against the subsystem's states.
    fn limit_sets(&mut self, lb: &ast::LimiterBlock, sub: &Subsystem, here: &str) -> Vec<LimitSet> {
        let mut limits = Vec::new();
        for lm in &lb.limits {
            let Some(index) = sub.state_index(&lm.state.name) else {
                let cands: Vec<&str> = sub
                    .inner_states
                    .iter()
                    .chain(sub.outer_states.iter())
                    .map(|s| s.name.as_str())
                    .collect();
                let mut err = e(
                    "hac::unknown-name",
                    lm.state.span,
                    format!("`{}` is not a state of {here}", lm.state.name),
                )
                .label("unknown state");
                err = err.help(suggest_or(&lm.state.name, &cands, "states are"));
                self.push(err);
                continue;
            };
            let (Some(a), Some(b)) = (
                self.positive(&lm.inside, "`inside`", None),
                self.positive(&lm.outside, "`outside`", None),
            ) else {
                continue;
            };
            if a >= b {
                self.push(
                    e(
                        "hac::range",
                        lm.span,
                        format!(
                            "limit on `{}`: `inside` ({a}) must be smaller than `outside` ({b})",
                            lm.state.name
                        ),
                    )
                    .label("empty annulus")
                    .help("gamma ramps from 0 at `inside` to 1 at `outside`"),
                );
                continue;
            }
            limits.push(LimitSet {
                state: lm.state.name.clone(),
                index,
                inside: a,
                outside: b,
            });
        }
        limits
    }
}
