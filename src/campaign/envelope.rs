//! The envelope of a campaign's trajectories: per signal (the tracked outputs and the inputs),
//! per time bin, the lowest and highest value any sample that did not diverge took, and the
//! nominal flight's. Minima and maxima combine in any order to the same numbers, so threads,
//! shards and resumed runs agree exactly (a negative zero is written as zero, the one value
//! whose sign `min` leaves to the order).
//!
//! Each sample's values come from its figure data ([`crate::figure`]): every peak of each
//! bucket kept, its time within a bucket (at most 1/2000 of the run), so a bin's extremes are
//! exact to that time resolution.

use serde::{Deserialize, Serialize};

use crate::figure::Figure;

/// Time bins over the scenario's duration.
pub const BINS: usize = 300;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Envelope {
    pub duration: f64,
    /// Per signal: its column name and display unit.
    pub signals: Vec<(String, String)>,
    /// Samples included (the nominal flight is not one).
    pub samples: usize,
    /// Per signal, per bin: the lowest and highest value (NaN, `null` in the file: no sample
    /// reached the bin).
    #[serde(with = "nan_as_null")]
    pub lo: Vec<Vec<f64>>,
    #[serde(with = "nan_as_null")]
    pub hi: Vec<Vec<f64>>,
}

/// NaN as JSON `null` and back (serde_json writes NaN as `null` but cannot read it as a number).
mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &[Vec<f64>], s: S) -> Result<S::Ok, S::Error> {
        let o: Vec<Vec<Option<f64>>> = v
            .iter()
            .map(|r| r.iter().map(|x| x.is_finite().then_some(*x)).collect())
            .collect();
        o.serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Vec<f64>>, D::Error> {
        let o: Vec<Vec<Option<f64>>> = Vec::deserialize(d)?;
        Ok(o.into_iter()
            .map(|r| r.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
            .collect())
    }
}

impl Envelope {
    /// An empty envelope of `signals` over `duration`.
    pub fn new(duration: f64, signals: Vec<(String, String)>) -> Self {
        let n = signals.len();
        Self {
            duration,
            signals,
            samples: 0,
            lo: vec![vec![f64::NAN; BINS]; n],
            hi: vec![vec![f64::NAN; BINS]; n],
        }
    }

    /// The signals a campaign's envelope shows: the tracked outputs and the commanded inputs.
    pub fn signals_of(fig: &Figure) -> Vec<(String, String)> {
        let h = &fig.header;
        (h.columns.iter())
            .filter(|c| c.name.starts_with("u_") || h.tracks.iter().any(|(_, o)| *o == c.name))
            .map(|c| (c.name.clone(), c.unit.clone().unwrap_or_default()))
            .collect()
    }

    /// One flight's envelope (its figure's points binned).
    pub fn of(duration: f64, signals: &[(String, String)], fig: &Figure) -> Self {
        let mut e = Self::new(duration, signals.to_vec());
        e.samples = 1;
        for (k, (name, _)) in signals.iter().enumerate() {
            let Some(j) = fig.header.columns.iter().position(|c| &c.name == name) else {
                continue;
            };
            for (t, v) in fig.curve(j) {
                if !v.is_finite() || !(0.0..=duration).contains(&t) {
                    continue;
                }
                let b = ((t / duration * BINS as f64) as usize).min(BINS - 1);
                e.lo[k][b] = e.lo[k][b].min(v);
                e.hi[k][b] = e.hi[k][b].max(v);
            }
        }
        e
    }

    /// Fold `o` in (same signals and duration).
    pub fn combine(&mut self, o: &Envelope) {
        self.samples += o.samples;
        for (a, b) in self.lo.iter_mut().zip(&o.lo) {
            for (x, y) in a.iter_mut().zip(b) {
                *x = x.min(*y);
            }
        }
        for (a, b) in self.hi.iter_mut().zip(&o.hi) {
            for (x, y) in a.iter_mut().zip(b) {
                *x = x.max(*y);
            }
        }
    }

    /// The envelope as written: negative zeros as zeros.
    pub fn normalised(mut self) -> Self {
        for v in self.lo.iter_mut().chain(self.hi.iter_mut()).flatten() {
            *v += 0.0;
        }
        self
    }

    /// The centre of bin `b` (s).
    pub fn time(&self, b: usize) -> f64 {
        (b as f64 + 0.5) * self.duration / BINS as f64
    }
}

/// What a campaign's `envelope.json` holds: the samples' envelope and the nominal flight's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Envelopes {
    pub samples: Envelope,
    /// `None` in the shards that did not fly it.
    pub nominal: Option<Envelope>,
}

impl Envelopes {
    /// Both as written ([`Envelope::normalised`]).
    pub fn normalised(self) -> Self {
        Self {
            samples: self.samples.normalised(),
            nominal: self.nominal.map(Envelope::normalised),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Combining is order-free, to the bit: the envelope of three flights folded in any order
    /// is the same, zeros of either sign included.
    #[test]
    fn envelopes_combine_in_any_order() {
        let sig = vec![("x".to_string(), String::new())];
        let mk = |vals: [f64; 3]| {
            let mut e = Envelope::new(1.0, sig.clone());
            e.samples = 1;
            for (b, v) in vals.into_iter().enumerate() {
                e.lo[0][b] = v;
                e.hi[0][b] = v;
            }
            e
        };
        let (a, b, c) = (
            mk([0.0, 1.0, f64::NAN]),
            mk([-0.0, -1.0, 2.0]),
            mk([3.0, 0.5, 1.0]),
        );
        let fold = |xs: [&Envelope; 3]| {
            let mut e = Envelope::new(1.0, sig.clone());
            for x in xs {
                e.combine(x);
            }
            serde_json::to_string(&e.normalised()).unwrap()
        };
        let want = fold([&a, &b, &c]);
        for order in [[&c, &b, &a], [&b, &a, &c], [&a, &c, &b]] {
            assert_eq!(fold(order), want);
        }
        let e: Envelope = serde_json::from_str(&want).unwrap();
        assert_eq!((e.lo[0][0], e.hi[0][0], e.lo[0][2]), (0.0, 3.0, 1.0));
        assert_eq!(e.samples, 3);
    }
}
