//! The samples of a campaign: for sample `i`, the value of every varied quantity, a pure
//! function of (seed, i) and the campaign, so that any process, shard or thread count draws the
//! same numbers; and the scenario those values make.

use hac_dsl::spec::{
    Campaign, Distribution, EventAction, PhysicalSetting, Sampling, Scenario, Spec, VaryTarget,
};

/// SplitMix64's finaliser: a bijection of u64 with good avalanche, the mixing step of the
/// counter-based generator below.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A uniform number in [0, 1) keyed by (seed, stream, counter): no state, so sample `i` is
/// drawn without drawing the ones before it.
fn unit(seed: u64, stream: u64, counter: u64) -> f64 {
    let z = mix(mix(seed ^ mix(stream)) ^ counter);
    (z >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// The draws of one campaign: the Latin hypercube's permutations, made once.
pub struct Plan {
    seed: u64,
    samples: usize,
    sampling: Sampling,
    dists: Vec<Distribution>,
    /// Per parameter, the stratum of each sample (Latin hypercube only).
    strata: Vec<Vec<u32>>,
}

impl Plan {
    pub fn new(c: &Campaign) -> Self {
        let d = c.vary.len();
        let strata = match c.sampling {
            Sampling::Latin => (0..d)
                .map(|k| {
                    // Fisher-Yates keyed by (seed, parameter): the same permutation everywhere.
                    let mut p: Vec<u32> = (0..c.samples as u32).collect();
                    for i in (1..p.len()).rev() {
                        let u = unit(c.seed, 2 * k as u64 + 1, i as u64);
                        let j = ((u * (i + 1) as f64) as usize).min(i);
                        p.swap(i, j);
                    }
                    p
                })
                .collect(),
            _ => Vec::new(),
        };
        Self {
            seed: c.seed,
            samples: c.samples,
            sampling: c.sampling,
            dists: c.vary.iter().map(|v| v.dist).collect(),
            strata,
        }
    }

    /// The values (base units) of sample `i`, one per varied quantity in spec order.
    pub fn values(&self, i: usize) -> Vec<f64> {
        (self.dists.iter().enumerate())
            .map(|(k, d)| {
                let stream = 2 * k as u64;
                let u = match self.sampling {
                    Sampling::Random => unit(self.seed, stream, i as u64),
                    Sampling::Latin => {
                        let s = self.strata[k][i] as f64;
                        (s + unit(self.seed, stream, i as u64)) / self.samples as f64
                    }
                    Sampling::Grid { levels } => {
                        let digit = (i / levels.pow(k as u32)) % levels;
                        digit as f64 / (levels - 1) as f64
                    }
                };
                match (self.sampling, d) {
                    // The grid's ends exactly (lo + (hi - lo) * 1 may round past hi).
                    (Sampling::Grid { .. }, Distribution::Uniform { hi, .. }) if u == 1.0 => *hi,
                    _ => d.at(u),
                }
            })
            .collect()
    }
}

/// The campaign's scenario with the values of one sample in place.
pub fn scenario(spec: &Spec, c: &Campaign, values: &[f64]) -> Scenario {
    let mut sc = spec.scenarios[c.scenario].clone();
    let is_uncertainty = |a: &EventAction| {
        matches!(
            a,
            EventAction::LinearUncertainty { .. } | EventAction::PhysicalUncertainty(_)
        )
    };
    for (v, &x) in c.vary.iter().zip(values) {
        // The lowering checked that the scenario has exactly one uncertainty event where a
        // target needs it.
        let event = sc.events.iter_mut().find(|e| is_uncertainty(&e.action));
        match (&v.target, event) {
            (VaryTarget::CommandScale(name), _) => {
                for cmd in sc.commands.iter_mut().filter(|m| &m.name == name) {
                    cmd.signal = cmd.signal.scaled(x);
                }
            }
            (VaryTarget::EventTime, Some(e)) => e.time = x,
            (VaryTarget::Lambda(i), Some(e)) => {
                if let EventAction::LinearUncertainty { lambda, .. } = &mut e.action {
                    lambda[(*i, *i)] = x;
                }
            }
            (VaryTarget::PsiP(i, j), Some(e)) => {
                if let EventAction::LinearUncertainty { psi_p, .. } = &mut e.action {
                    psi_p[(*i, *j)] = x;
                }
            }
            (VaryTarget::Physical(key), Some(e)) => {
                if let EventAction::PhysicalUncertainty(settings) = &mut e.action {
                    match settings.iter_mut().find(|s| &s.key == key) {
                        Some(s) => {
                            s.value = x;
                            s.dim = v.dim;
                        }
                        None => settings.push(PhysicalSetting {
                            key: key.clone(),
                            value: x,
                            dim: v.dim,
                            key_span: v.span,
                            value_span: v.span,
                        }),
                    }
                }
            }
            (_, None) => {}
        }
    }
    // An event time moved: the engine takes events in time order.
    sc.events.sort_by(|a, b| a.time.total_cmp(&b.time));
    sc
}

/// Whether sample's scenario lies in the set the design is certified for: every (1.6)
/// uncertainty's `Lambda` with the signs of `sign_Lambda` (and, with `Lambda_min`, inside its
/// range) and `||Psi_p||_2 <= Psi_max`. `None`: the scenario's uncertainty is physical, which
/// the certificate does not describe.
pub fn certified(spec: &Spec, sc: &Scenario) -> Option<Result<(), String>> {
    let mut judged = false;
    for e in &sc.events {
        let EventAction::LinearUncertainty {
            subsystem,
            lambda,
            psi_p,
        } = &e.action
        else {
            if matches!(e.action, EventAction::PhysicalUncertainty(_)) {
                return None;
            }
            continue;
        };
        judged = true;
        let d = &spec.subsystems[*subsystem].design;
        for (j, &s) in d.sign_lambda.iter().enumerate() {
            let l = lambda[(j, j)];
            if l * s <= 0.0 {
                return Some(Err(format!(
                    "Lambda[{}] = {l} has not the sign of sign_Lambda ({s})",
                    j + 1
                )));
            }
            if let Some((lo, hi)) = d.lambda_range {
                if l.abs() < lo || l.abs() > hi {
                    return Some(Err(format!(
                        "|Lambda[{}]| = {} is outside [{lo}, {hi}]",
                        j + 1,
                        l.abs()
                    )));
                }
            }
        }
        let off = (0..lambda.nrows())
            .flat_map(|i| (0..lambda.ncols()).map(move |j| (i, j)))
            .any(|(i, j)| i != j && lambda[(i, j)] != 0.0);
        if off {
            return Some(Err("Lambda is not diagonal".into()));
        }
        let norm = psi_p.clone().svd(false, false).singular_values.max();
        if norm > d.psi_max {
            return Some(Err(format!(
                "||Psi_p|| = {norm} exceeds Psi_max = {}",
                d.psi_max
            )));
        }
    }
    judged.then_some(Ok(()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn campaign(sampling: Sampling, samples: usize, d: usize) -> Campaign {
        use hac_dsl::spec::Varied;
        Campaign {
            name: "c".into(),
            about: None,
            span: Default::default(),
            scenario: 0,
            samples,
            seed: 7,
            sampling,
            vary: (0..d)
                .map(|k| Varied {
                    name: format!("v{k}"),
                    target: VaryTarget::EventTime,
                    dist: Distribution::Uniform {
                        lo: k as f64,
                        hi: k as f64 + 2.0,
                    },
                    dim: None,
                    span: Default::default(),
                })
                .collect(),
            fail: Vec::new(),
            search: 0,
        }
    }

    /// A Latin hypercube puts exactly one sample in each of the `n` strata of every
    /// parameter, and its draws do not depend on which samples are asked for, or in what order.
    #[test]
    fn latin_hypercube_fills_every_stratum_once() {
        let n = 50;
        let c = campaign(Sampling::Latin, n, 3);
        let plan = Plan::new(&c);
        for k in 0..3 {
            let mut hit = vec![0; n];
            for i in 0..n {
                let u = (plan.values(i)[k] - k as f64) / 2.0;
                assert!((0.0..1.0).contains(&u));
                hit[(u * n as f64) as usize] += 1;
            }
            assert!(hit.iter().all(|&h| h == 1), "{hit:?}");
        }
        let again = Plan::new(&c);
        assert_eq!(plan.values(17), again.values(17));
        assert_ne!(plan.values(17), plan.values(18));
    }

    /// A grid takes every combination of the levels, ends included.
    #[test]
    fn grid_takes_every_combination_with_the_ends() {
        let c = campaign(Sampling::Grid { levels: 3 }, 9, 2);
        let plan = Plan::new(&c);
        let mut all: Vec<Vec<f64>> = (0..9).map(|i| plan.values(i)).collect();
        all.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let want: Vec<Vec<f64>> = [0.0, 1.0, 2.0]
            .iter()
            .flat_map(|&a| [1.0, 2.0, 3.0].map(|b| vec![a, b]))
            .collect();
        assert_eq!(all, want);
    }

    /// Random draws are uniform: the mean and variance of 20,000 draws on [0, 2) within four
    /// standard errors of 1 and 1/3.
    #[test]
    fn random_draws_have_the_distributions_moments() {
        let n = 20_000;
        let c = campaign(Sampling::Random, n, 1);
        let plan = Plan::new(&c);
        let xs: Vec<f64> = (0..n).map(|i| plan.values(i)[0]).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        let se = (1.0f64 / 3.0 / n as f64).sqrt();
        assert!((mean - 1.0).abs() < 4.0 * se, "mean {mean}");
        assert!((var - 1.0 / 3.0).abs() < 0.02, "variance {var}");
        // A normal's quantiles: the median at the mean, +- 1 sd at 15.87 % and 84.13 %.
        let d = Distribution::Normal { mean: 3.0, sd: 2.0 };
        assert!((d.at(0.5) - 3.0).abs() < 1e-9);
        assert!((d.at(0.841_344_746) - 5.0).abs() < 1e-3);
        assert!((d.at(0.158_655_254) - 1.0).abs() < 1e-3);
        let (lo, hi) = d.range();
        assert!(d.at(0.0) >= lo - 1e-9 && d.at(1.0 - 1e-16) <= hi + 1e-9);
    }
}
