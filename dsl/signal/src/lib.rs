//! Command generators of the spec language (`step`, `doublet`, `square`, `ramp`, `table`),
//! evaluated by the scenario engine at each controller sample. Values are in base units.
//!
//! A crate of its own so that the language (`hac-dsl`, which produces these) and the simulator
//! (`hac-runtime`, which evaluates them) share the type without the language depending on the
//! simulator.
#![warn(missing_docs)]

/// A command generator; [`Signal::value`] gives the command at a time.
#[derive(Debug, Clone, PartialEq)]
pub enum Signal {
    /// `amplitude` from `at` on.
    Step {
        /// Value after the step.
        amplitude: f64,
        /// Time of the step.
        at: f64,
    },
    /// `+amplitude` for `width`, then `-amplitude` for `width`, then 0.
    Doublet {
        /// Height of each half.
        amplitude: f64,
        /// Start.
        at: f64,
        /// Duration of each half.
        width: f64,
    },
    /// `offset + amplitude` for the first half of each period, `offset - amplitude` for the second.
    Square {
        /// Half the peak-to-peak value.
        amplitude: f64,
        /// Period.
        period: f64,
        /// Start (0 before).
        at: f64,
        /// Mean value.
        offset: f64,
    },
    /// `slope (t - at)` from `at`, held after `until`.
    Ramp {
        /// Rate of change.
        slope: f64,
        /// Start.
        at: f64,
        /// End of the ramp (held after), if any.
        until: Option<f64>,
    },
    /// Piecewise linear through the points, held outside them.
    Table {
        /// Increasing times.
        times: Vec<f64>,
        /// Values at those times.
        values: Vec<f64>,
    },
}

impl Signal {
    /// The same command with its values times `k` (a campaign's command amplitude): the
    /// amplitude of a step, doublet or square wave and a square wave's offset, a ramp's slope,
    /// a table's values; the times are unchanged.
    pub fn scaled(&self, k: f64) -> Signal {
        match self.clone() {
            Signal::Step { amplitude, at } => Signal::Step {
                amplitude: k * amplitude,
                at,
            },
            Signal::Doublet {
                amplitude,
                at,
                width,
            } => Signal::Doublet {
                amplitude: k * amplitude,
                at,
                width,
            },
            Signal::Square {
                amplitude,
                period,
                at,
                offset,
            } => Signal::Square {
                amplitude: k * amplitude,
                period,
                at,
                offset: k * offset,
            },
            Signal::Ramp { slope, at, until } => Signal::Ramp {
                slope: k * slope,
                at,
                until,
            },
            Signal::Table { times, values } => Signal::Table {
                times,
                values: values.iter().map(|v| k * v).collect(),
            },
        }
    }

    /// The command at time `t`.
    pub fn value(&self, t: f64) -> f64 {
        match *self {
            Signal::Step { amplitude, at } => {
                if t >= at {
                    amplitude
                } else {
                    0.0
                }
            }
            Signal::Doublet {
                amplitude,
                at,
                width,
            } => {
                if t < at || t >= at + 2.0 * width {
                    0.0
                } else if t < at + width {
                    amplitude
                } else {
                    -amplitude
                }
            }
            Signal::Square {
                amplitude,
                period,
                at,
                offset,
            } => {
                if t < at {
                    return 0.0;
                }
                let phase = ((t - at) / period).fract();
                if phase < 0.5 {
                    offset + amplitude
                } else {
                    offset - amplitude
                }
            }
            Signal::Ramp { slope, at, until } => {
                let end = until.unwrap_or(f64::INFINITY);
                if t < at {
                    0.0
                } else {
                    slope * (t.min(end) - at)
                }
            }
            Signal::Table {
                ref times,
                ref values,
            } => {
                let n = times.len();
                if n == 0 {
                    return 0.0;
                }
                if t <= times[0] {
                    return values[0];
                }
                if t >= times[n - 1] {
                    return values[n - 1];
                }
                let k = times.partition_point(|&x| x <= t);
                let (t0, t1) = (times[k - 1], times[k]);
                let (v0, v1) = (values[k - 1], values[k]);
                v0 + (v1 - v0) * (t - t0) / (t1 - t0)
            }
        }
    }
}
