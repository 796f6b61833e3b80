//! The spread of a Monte Carlo run: per FMU parameter a distribution, read from a TOML table
//! `[spread."name"]`, optional correlated pairs (`[[correlation]]` tables: `pair = [A, B]`,
//! `rho`), and the draws, each a pure function of the seed and its index (so draw k is the
//! same whatever the back-end, the worker count or a resume).
//!
//! Correlation is a Gaussian copula: every parameter in a pair is drawn from a normal score
//! `z` (standard normal), the scores of the correlated parameters are mixed by the Cholesky
//! factor of their correlation matrix, and each score is mapped to its distribution (normal:
//! `mean + sd·z`; uniform and relative: through the normal CDF Φ(z)). `rho` is the scores'
//! correlation: the correlation of two normal parameters, and for two uniform ones a Pearson
//! correlation of (6/π)·asin(rho/2). Parameters in no pair are drawn as without correlations,
//! bit for bit.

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

/// The distributions, by FMU parameter name (sorted by name), and their correlations.
#[derive(Clone, Debug, PartialEq)]
pub struct Spread {
    /// `(name, distribution)`.
    pub entries: Vec<(String, Dist)>,
    /// Correlated pairs: `(index, index, rho)` into `entries`, the first index the smaller.
    pub correlations: Vec<(usize, usize, f64)>,
    /// The correlated entries (ascending) and the lower Cholesky factor of their scores'
    /// correlation matrix; empty without correlations.
    copula: (Vec<usize>, nalgebra::DMatrix<f64>),
}

impl Spread {
    /// Parses the `[spread."name"]` tables of `text`; `origin` names the file in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Spread> {
        let doc: toml::Table = match text.parse() {
            Ok(d) => d,
            Err(e) => refuse!("{origin}: not TOML: {e}"),
        };
        if let Some(key) = doc.keys().find(|k| *k != "spread" && *k != "correlation") {
            let hint = ["spread", "correlation"]
                .into_iter()
                .find(|known| strsim::levenshtein(known, key) <= 3)
                .map_or(String::new(), |known| format!(" (did you mean {known}?)"));
            refuse!("{origin}: unknown table or key {key}{hint}: a spread has [spread.\"NAME\"] tables and optional [[correlation]] tables");
        }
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
        let correlations = correlations_of(&doc, &entries, origin)?;
        let copula = copula_of(&correlations, &entries, origin)?;
        Ok(Spread {
            entries,
            correlations,
            copula,
        })
    }

    /// The parameter values of draw `k` under `seed`; `base(name)` is the configuration's
    /// value (for relative spreads).
    pub fn draw(&self, seed: u64, k: usize, base: impl Fn(&str) -> f64) -> Vec<f64> {
        let mut rng = SplitMix64::new(seed, k as u64);
        // Every parameter takes two uniforms, whatever its distribution, so adding a
        // distribution of another kind does not shift the others' draws.
        let uniforms: Vec<(f64, f64)> = self
            .entries
            .iter()
            .map(|_| (rng.uniform(), rng.uniform()))
            .collect();
        // Box–Muller: the radius and the cosine, multiplied in the order of the draws made
        // before correlations existed (the same bits).
        let polar = |(u1, u2): (f64, f64)| {
            (
                (-2.0 * (1.0 - u1).ln()).sqrt(),
                (2.0 * std::f64::consts::PI * u2).cos(),
            )
        };
        let score = |u: (f64, f64)| {
            let (r, c) = polar(u);
            r * c
        };
        let mut out: Vec<f64> = self
            .entries
            .iter()
            .zip(&uniforms)
            .map(|((name, d), &(u1, u2))| match *d {
                Dist::Normal { mean, sd } => {
                    let (r, c) = polar((u1, u2));
                    mean + sd * r * c
                }
                Dist::Uniform { lo, hi } => lo + (hi - lo) * u1,
                Dist::Relative { fraction } => base(name) * (1.0 + fraction * (2.0 * u1 - 1.0)),
            })
            .collect();
        let (members, l) = &self.copula;
        if !members.is_empty() {
            let z = nalgebra::DVector::from_iterator(
                members.len(),
                members.iter().map(|&i| score(uniforms[i])),
            );
            let x = l * z;
            for (j, &i) in members.iter().enumerate() {
                let (name, d) = &self.entries[i];
                let p = 0.5 * libm::erfc(-x[j] / std::f64::consts::SQRT_2);
                out[i] = match *d {
                    Dist::Normal { mean, sd } => mean + sd * x[j],
                    Dist::Uniform { lo, hi } => lo + (hi - lo) * p,
                    Dist::Relative { fraction } => base(name) * (1.0 + fraction * (2.0 * p - 1.0)),
                };
            }
        }
        out
    }

    /// The spread in one line (the draws file's settings, which a resume must match).
    pub fn describe(&self) -> String {
        let mut parts: Vec<String> = self
            .entries
            .iter()
            .map(|(n, d)| format!("{n}={d:?}"))
            .collect();
        for &(a, b, rho) in &self.correlations {
            parts.push(format!(
                "rho({}, {})={rho:?}",
                self.entries[a].0, self.entries[b].0
            ));
        }
        parts.join("; ")
    }
}

/// The `[[correlation]]` tables of `doc`: each `pair = [A, B]` of two spread parameters and
/// `rho` in (−1, 1), no pair twice.
fn correlations_of(
    doc: &toml::Table,
    entries: &[(String, Dist)],
    origin: &str,
) -> Result<Vec<(usize, usize, f64)>> {
    let Some(v) = doc.get("correlation") else {
        return Ok(vec![]);
    };
    let how = "[[correlation]] tables, each pair = [\"A\", \"B\"] (two spread parameters) and rho in (-1, 1)";
    let Some(tables) = v.as_array() else {
        refuse!("{origin}: correlation: give {how}");
    };
    let mut out: Vec<(usize, usize, f64)> = vec![];
    for (k, t) in tables.iter().enumerate() {
        let place = format!("{origin}: correlation {}", k + 1);
        let Some(t) = t.as_table() else {
            refuse!("{place}: give {how}");
        };
        if let Some(key) = t.keys().find(|k| *k != "pair" && *k != "rho") {
            refuse!("{place}: unknown key {key} (give pair and rho)");
        }
        let names: Vec<&str> = t
            .get("pair")
            .and_then(|p| p.as_array())
            .map(|a| a.iter().filter_map(|x| x.as_str()).collect())
            .unwrap_or_default();
        let [a, b] = names[..] else {
            refuse!("{place}: pair must name two parameters, pair = [\"A\", \"B\"]");
        };
        let index = |n: &str| -> Result<usize> {
            match entries.iter().position(|e| e.0 == n) {
                Some(i) => Ok(i),
                None => refuse!("{place}: {n} has no [spread.\"{n}\"] table, so it has no distribution to correlate"),
            }
        };
        let (i, j) = (index(a)?, index(b)?);
        if i == j {
            refuse!("{place}: pair names {a} twice");
        }
        let rho = match t.get("rho") {
            None => refuse!("{place}: needs rho = a number strictly between -1 and 1"),
            Some(v) => match v.as_float().or(v.as_integer().map(|i| i as f64)) {
                Some(r) => r,
                None => refuse!("{place}: rho = {v} is not a number"),
            },
        };
        if !(rho.is_finite() && rho.abs() < 1.0) {
            refuse!("{place}: rho = {rho} must be strictly between -1 and 1");
        }
        let (i, j) = (i.min(j), i.max(j));
        if out.iter().any(|c| (c.0, c.1) == (i, j)) {
            refuse!("{place}: the pair {a}, {b} is correlated twice");
        }
        out.push((i, j, rho));
    }
    Ok(out)
}

/// The copula of `correlations`: the correlated entries and the Cholesky factor of their
/// correlation matrix, refused where the matrix is not positive definite.
fn copula_of(
    correlations: &[(usize, usize, f64)],
    entries: &[(String, Dist)],
    origin: &str,
) -> Result<(Vec<usize>, nalgebra::DMatrix<f64>)> {
    let mut members: Vec<usize> = correlations.iter().flat_map(|c| [c.0, c.1]).collect();
    members.sort_unstable();
    members.dedup();
    let n = members.len();
    let at = |i: usize| members.iter().position(|&m| m == i).expect("a member");
    let mut r = nalgebra::DMatrix::<f64>::identity(n, n);
    for &(i, j, rho) in correlations {
        let (a, b) = (at(i), at(j));
        r[(a, b)] = rho;
        r[(b, a)] = rho;
    }
    match r.cholesky() {
        Some(c) => Ok((members, c.l())),
        None => {
            let pairs: Vec<String> = correlations
                .iter()
                .map(|&(i, j, rho)| format!("{}–{} {rho}", entries[i].0, entries[j].0))
                .collect();
            refuse!("{origin}: the correlations {} cannot hold together (their correlation matrix is not positive definite): lower some rho", pairs.join(", "))
        }
    }
}

fn check_parameter(name: &str, place: &str) -> Result<()> {
    match variables::by_name(name) {
        Some(v) if matches!(v.kind, variables::Kind::Integer { .. }) => refuse!(
            "{place}: {name} is an Integer parameter (a count, a seed or a choice); a spread draws Real parameters"
        ),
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
    fn correlated_pairs_have_their_correlation_and_keep_the_others_draws() {
        let base = "[spread.\"body.m\"]\ndist = \"normal\"\nmean = 1000.0\nsd = 100.0\n[spread.\"tyre.k\"]\ndist = \"uniform\"\nlo = 1.0\nhi = 3.0\n[spread.\"sensor.m\"]\ndist = \"normal\"\nmean = 5.0\nsd = 1.0\n";
        let plain = Spread::parse(base, "t").unwrap();
        let rho = 0.6;
        let s = Spread::parse(
            &format!("{base}[[correlation]]\npair = [\"body.m\", \"tyre.k\"]\nrho = {rho}\n"),
            "t",
        )
        .unwrap();
        let n = 40_000;
        let draws: Vec<Vec<f64>> = (0..n).map(|k| s.draw(3, k, |_| 0.0)).collect();
        // Entries sorted by name: body.m, sensor.m, tyre.k.
        let col = |j: usize| draws.iter().map(|d| d[j]).collect::<Vec<f64>>();
        let pearson = |x: &[f64], y: &[f64]| {
            let (mx, my) = (
                x.iter().sum::<f64>() / n as f64,
                y.iter().sum::<f64>() / n as f64,
            );
            let c: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
            let vx: f64 = x.iter().map(|a| (a - mx).powi(2)).sum();
            let vy: f64 = y.iter().map(|b| (b - my).powi(2)).sum();
            c / (vx * vy).sqrt()
        };
        let (m, sm, k) = (col(0), col(1), col(2));
        // A normal against a uniform through the Gaussian copula: the Pearson correlation is
        // rho·√(3/π) (standard error about 0.004 here).
        let expect = rho * (3.0 / std::f64::consts::PI).sqrt();
        assert!(
            (pearson(&m, &k) - expect).abs() < 0.02,
            "{} vs {expect}",
            pearson(&m, &k)
        );
        assert!(pearson(&m, &sm).abs() < 0.02);
        // The marginals stay: the normal's mean and sd, the uniform's range and mean.
        let mean = m.iter().sum::<f64>() / n as f64;
        assert!((mean - 1000.0).abs() < 3.0);
        assert!(k.iter().all(|v| (1.0..=3.0).contains(v)));
        assert!((k.iter().sum::<f64>() / n as f64 - 2.0).abs() < 0.02);
        // The parameter in no pair has the draws of the spread without correlations, bit for
        // bit, and the settings line names the pair.
        for i in [0, 17, 999] {
            assert_eq!(s.draw(3, i, |_| 0.0)[1], plain.draw(3, i, |_| 0.0)[1]);
        }
        assert!(s.describe().contains("rho(body.m, tyre.k)=0.6"));
        assert_eq!(plain.describe().matches("rho").count(), 0);
    }

    #[test]
    fn bad_correlations_are_refused_with_the_place() {
        let base = "[spread.\"body.m\"]\ndist = \"normal\"\nmean = 1.0\nsd = 1.0\n[spread.\"tyre.k\"]\ndist = \"normal\"\nmean = 1.0\nsd = 1.0\n[spread.\"sensor.m\"]\ndist = \"normal\"\nmean = 1.0\nsd = 1.0\n";
        let pair = |a: &str, b: &str, rho: f64| {
            format!("[[correlation]]\npair = [\"{a}\", \"{b}\"]\nrho = {rho}\n")
        };
        for (extra, says) in [
            (
                pair("body.m", "tyre.k", 1.0),
                "rho = 1 must be strictly between -1 and 1",
            ),
            (pair("body.m", "body.c", 0.5), "body.c has no [spread"),
            (pair("body.m", "body.m", 0.5), "names body.m twice"),
            (
                pair("body.m", "tyre.k", 0.5) + &pair("tyre.k", "body.m", 0.2),
                "correlated twice",
            ),
            (
                pair("body.m", "tyre.k", 0.9)
                    + &pair("tyre.k", "sensor.m", 0.9)
                    + &pair("body.m", "sensor.m", -0.9),
                "not positive definite",
            ),
            (
                "[[correlation]]\npair = [\"body.m\"]\nrho = 0.5\n".into(),
                "two parameters",
            ),
            (
                "[[correlation]]\npair = [\"body.m\", \"tyre.k\"]\n".into(),
                "needs rho = a number",
            ),
            (
                "[[correlation]]\npair = [\"body.m\", \"tyre.k\"]\nrho = \"0.3\"\n".into(),
                "rho = \"0.3\" is not a number",
            ),
            (
                "[[correlations]]\npair = [\"body.m\", \"tyre.k\"]\nrho = 0.3\n".into(),
                "unknown table or key correlations (did you mean correlation?)",
            ),
        ] {
            let e = Spread::parse(&format!("{base}{extra}"), "s.toml")
                .unwrap_err()
                .to_string();
            assert!(e.contains(says), "{extra}: {e}");
        }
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
            ("x = 1", "unknown table or key x"),
            (
                "[[correlation]]\npair = [\"body.m\", \"tyre.k\"]\nrho = 0.3",
                "no [spread",
            ),
        ] {
            let e = Spread::parse(text, "s.toml").unwrap_err().to_string();
            assert!(e.contains(says), "{text}: {e}");
        }
    }
}
