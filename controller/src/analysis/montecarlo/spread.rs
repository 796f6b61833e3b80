//! The spread of a Monte Carlo run: per FMU parameter a distribution, read from a TOML table
//! `[spread."name"]`, and the draws, each a pure function of the seed and its index (so draw
//! k is the same whatever the back-end, the worker count or a resume).

use crate::analysis::error::{refuse, Result};
use qzs_model::variables::{self, Causality};

/// A parameter's distribution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Dist {
    /// Normal with this mean and standard deviation.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation (≥ 0).
        sd: f64,
    },
    /// Uniform on [lo, hi].
    Uniform {
        /// Lower end.
        lo: f64,
        /// Upper end.
        hi: f64,
    },
    /// Uniform within ± this fraction of the configuration's value.
    Relative {
        /// Fraction (0 to 1).
        fraction: f64,
    },
}

/// The distributions, by FMU parameter name (sorted by name).
#[derive(Clone, Debug, PartialEq)]
pub struct Spread {
    /// `(name, distribution)`.
    pub entries: Vec<(String, Dist)>,
}

impl Spread {
    /// Parses the `[spread."name"]` tables of `text`; `origin` names the file in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Spread> {
        let doc: toml::Table = match text.parse() {
            Ok(d) => d,
            Err(e) => refuse!("{origin}: not TOML: {e}"),
        };
        let Some(toml::Value::Table(spread)) = doc.get("spread") else {
            refuse!("{origin}: no [spread.\"NAME\"] table (one per FMU parameter, e.g. [spread.\"body.m\"] dist = \"normal\", mean = 1000.0, sd = 100.0)");
        };
        let mut entries = vec![];
        for (name, v) in spread {
            let place = format!("{origin}: [spread.\"{name}\"]");
            check_parameter(name, &place)?;
            let Some(t) = v.as_table() else {
                refuse!("{place}: a table with dist = \"normal\" | \"uniform\" | \"relative\"");
            };
            entries.push((name.clone(), dist_of(t, &place)?));
        }
        if entries.is_empty() {
            refuse!("{origin}: [spread] names no parameter");
        }
        entries.sort_by(|a, b| a.0.cmp(&b.0));
        Ok(Spread { entries })
    }

    /// The parameter values of draw `k` under `seed`; `base(name)` is the configuration's
    /// value (for relative spreads).
    pub fn draw(&self, seed: u64, k: usize, base: impl Fn(&str) -> f64) -> Vec<f64> {
        let mut rng = SplitMix64::new(seed, k as u64);
        self.entries
            .iter()
            .map(|(name, d)| {
                // Every parameter takes two uniforms, whatever its distribution, so adding a
                // distribution of another kind does not shift the others' draws.
                let (u1, u2) = (rng.uniform(), rng.uniform());
                match *d {
                    Dist::Normal { mean, sd } => {
                        let r = (-2.0 * (1.0 - u1).ln()).sqrt();
                        mean + sd * r * (2.0 * std::f64::consts::PI * u2).cos()
                    }
                    Dist::Uniform { lo, hi } => lo + (hi - lo) * u1,
                    Dist::Relative { fraction } => base(name) * (1.0 + fraction * (2.0 * u1 - 1.0)),
                }
            })
            .collect()
    }
}

fn check_parameter(name: &str, place: &str) -> Result<()> {
    match variables::by_name(name) {
        Some(v) if v.causality == Causality::Parameter => Ok(()),
        Some(v) => refuse!(
            "{place}: {name} is {} of the FMU, not a parameter",
            v.causality.as_str()
        ),
        None => refuse!("{place}: the FMU has no parameter named {name}"),
    }
}

fn dist_of(t: &toml::Table, place: &str) -> Result<Dist> {
    let num = |k: &str| -> Result<f64> {
        match t
            .get(k)
            .and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)))
        {
            Some(x) if x.is_finite() => Ok(x),
            _ => refuse!("{place}: needs a finite number {k}"),
        }
    };
    let known = |keys: &[&str]| -> Result<()> {
        match t
            .keys()
            .find(|k| k.as_str() != "dist" && !keys.contains(&k.as_str()))
        {
            Some(k) => refuse!(
                "{place}: unknown key {k} (this distribution takes {})",
                keys.join(", ")
            ),
            None => Ok(()),
        }
    };
    match t.get("dist").and_then(|d| d.as_str()) {
        Some("normal") => {
            known(&["mean", "sd"])?;
            let (mean, sd) = (num("mean")?, num("sd")?);
            if sd < 0.0 {
                refuse!("{place}: sd = {sd} must be ≥ 0");
            }
            Ok(Dist::Normal { mean, sd })
        }
        Some("uniform") => {
            known(&["lo", "hi"])?;
            let (lo, hi) = (num("lo")?, num("hi")?);
            if hi < lo {
                refuse!("{place}: lo = {lo} is above hi = {hi}");
            }
            Ok(Dist::Uniform { lo, hi })
        }
        Some("relative") => {
            known(&["fraction"])?;
            let fraction = num("fraction")?;
            if !(0.0..=1.0).contains(&fraction) {
                refuse!("{place}: fraction = {fraction} must be in [0, 1]");
            }
            Ok(Dist::Relative { fraction })
        }
        Some(other) => {
            refuse!("{place}: dist = {other:?}: give \"normal\", \"uniform\" or \"relative\"")
        }
        None => refuse!("{place}: needs dist = \"normal\" | \"uniform\" | \"relative\""),
    }
}

/// SplitMix64 (Steele, Lea and Flood 2014) started from the seed and the draw index: a
/// stream per draw.
struct SplitMix64(u64);

impl SplitMix64 {
    fn new(seed: u64, k: u64) -> Self {
        let mut s = SplitMix64(seed ^ 0x9E37_79B9_7F4A_7C15u64.wrapping_mul(k.wrapping_add(1)));
        s.next();
        s
    }

    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform on [0, 1) with 53 random bits.
    fn uniform(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_follow_their_distributions_and_depend_only_on_seed_and_index() {
        let s = Spread::parse(
            "[spread.\"body.m\"]\ndist = \"normal\"\nmean = 1000.0\nsd = 100.0\n[spread.\"tyre.k\"]\ndist = \"uniform\"\nlo = 1.0\nhi = 3.0\n",
            "t",
        )
        .unwrap();
        let n = 20_000;
        let draws: Vec<Vec<f64>> = (0..n).map(|k| s.draw(7, k, |_| 0.0)).collect();
        let mean = |j: usize| draws.iter().map(|d| d[j]).sum::<f64>() / n as f64;
        let var =
            |j: usize, m: f64| draws.iter().map(|d| (d[j] - m).powi(2)).sum::<f64>() / n as f64;
        let (m0, m1) = (mean(0), mean(1));
        // Standard errors: 100/√n = 0.71 for the mean; the uniform's mean 2, variance 1/3.
        assert!((m0 - 1000.0).abs() < 4.0, "normal mean {m0}");
        assert!((var(0, m0).sqrt() - 100.0).abs() < 2.0, "normal sd");
        assert!((m1 - 2.0).abs() < 0.02 && (var(1, m1) - 1.0 / 3.0).abs() < 0.01);
        assert!(draws.iter().all(|d| (1.0..3.0).contains(&d[1])));
        assert_eq!(s.draw(7, 123, |_| 0.0), draws[123]);
        assert_ne!(s.draw(8, 123, |_| 0.0), draws[123]);
    }

    #[test]
    fn bad_spreads_are_refused_with_the_place() {
        for (text, says) in [
            (
                "[spread.\"body.mass\"]\ndist = \"normal\"\nmean = 1.0\nsd = 1.0",
                "no parameter named body.mass",
            ),
            (
                "[spread.\"body.m\"]\ndist = \"normal\"\nmean = 1.0\nsd = -1.0",
                "sd = -1 must be ≥ 0",
            ),
            (
                "[spread.\"body.m\"]\ndist = \"uniform\"\nlo = 2.0\nhi = 1.0",
                "lo = 2 is above hi = 1",
            ),
            ("[spread.\"body.m\"]\ndist = \"beta\"", "dist = \"beta\""),
            (
                "[spread.\"body.x\"]\ndist = \"relative\"\nfraction = 0.1",
                "not a parameter",
            ),
            ("x = 1", "no [spread"),
        ] {
            let e = Spread::parse(text, "s.toml").unwrap_err().to_string();
            assert!(e.contains(says), "{text}: {e}");
        }
    }
}
