//! Time series through the FMU (the `fmi` crate) for any excitation the FMU offers, or a road
//! read from a CSV file into the input `road.z_in` (the paper's Figs 8, 10–12).

use crate::analysis::error::{refuse, AnalysisError, Result};
use crate::config::Config;
use crate::fmu::Fmu;
use qzs_model::variables::Var;
use std::path::Path;

/// Largest number of communication steps accepted.
pub const MAX_STEPS: usize = 10_000_000;

/// A road profile `z(t)` [m] given at increasing times [s], interpolated linearly.
#[derive(Clone, Debug, PartialEq)]
pub struct RoadProfile {
    /// Times [s].
    pub time: Vec<f64>,
    /// Road displacement [m].
    pub z: Vec<f64>,
}

impl RoadProfile {
    /// Reads a CSV file with two numeric columns, time [s] and z [m] (a header line is
    /// skipped; `#` lines are comments).
    pub fn read(path: &Path) -> Result<RoadProfile> {
        let text = std::fs::read_to_string(path)
            .map_err(crate::file::FileError::of("reading road profile", path))?;
        let (mut time, mut z) = (vec![], vec![]);
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            let parsed: Option<Vec<f64>> = fields.iter().take(2).map(|f| f.parse().ok()).collect();
            match parsed {
                Some(v) if fields.len() >= 2 && v.iter().all(|x| x.is_finite()) => {
                    time.push(v[0]);
                    z.push(v[1]);
                }
                _ if time.is_empty() && n == 0 => continue,
                _ => refuse!(
                    "{}:{}: expected two numbers `time, z`, got {line:?}",
                    path.display(),
                    n + 1
                ),
            }
        }
        if time.len() < 2 || !time.windows(2).all(|w| w[1] > w[0]) {
            refuse!(
                "{}: need at least two rows with strictly increasing times",
                path.display()
            );
        }
        Ok(RoadProfile { time, z })
    }

    /// z at time `t` (held at the ends).
    pub fn at(&self, t: f64) -> f64 {
        let k = self.time.partition_point(|&ti| ti <= t);
        if k == 0 {
            return self.z[0];
        }
        if k == self.time.len() {
            return self.z[k - 1];
        }
        let s = (t - self.time[k - 1]) / (self.time[k] - self.time[k - 1]);
        self.z[k - 1] + s * (self.z[k] - self.z[k - 1])
    }
}

/// What to simulate.
#[derive(Clone, Debug, PartialEq)]
pub struct SimulateSpec {
    /// Outputs recorded (FMU names).
    pub outputs: Vec<String>,
    /// Stop time [s].
    pub stop: f64,
    /// Communication step [s]; the last step is shortened to end at `stop`.
    pub step: f64,
    /// Road profile fed into `road.z_in` (requires `road.source = 0`), held over each step at
    /// its mid-step value.
    pub road: Option<RoadProfile>,
}

impl SimulateSpec {
    /// Checks times and the road source; errors name the option.
    pub fn validate(&self, cfg: &Config) -> Result<()> {
        if !(self.stop.is_finite() && self.stop > 0.0) {
            refuse!("--stop: must be a finite time > 0 s, got {}", self.stop);
        }
        if !(self.step.is_finite() && self.step > 0.0 && self.step <= self.stop) {
            refuse!("--step: must be > 0 s and ≤ --stop, got {}", self.step);
        }
        if self.stop / self.step > MAX_STEPS as f64 {
            refuse!(
                "--stop/--step: {} steps requested; the limit is {MAX_STEPS}",
                (self.stop / self.step).ceil()
            );
        }
        let from_input = cfg.values.i(qzs_model::variables::Var::RoadSourceCode) == 0;
        match (&self.road, from_input) {
            (None, true) => refuse!("road.source = 0 takes the road from the FMU input road.z_in: give it with --road-csv FILE (columns time [s], z [m])"),
            (Some(_), false) => refuse!("--road-csv feeds the input road.z_in, which the FMU only uses with road.source = 0: add --set road.source=0"),
            _ => Ok(()),
        }
    }
}

/// A recorded time series.
#[derive(Clone, Debug, PartialEq)]
pub struct TimeSeries {
    /// Output names, in column order.
    pub names: Vec<String>,
    /// Communication times [s].
    pub time: Vec<f64>,
    /// `values[k][i]`: output `k` at time `i`.
    pub values: Vec<Vec<f64>>,
    /// Warnings the FMU logged.
    pub warnings: Vec<String>,
}

impl TimeSeries {
    /// The samples of output `name`.
    pub fn output(&self, name: &str) -> Result<&[f64]> {
        let k = self
            .names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| AnalysisError::Refused(format!("{name} was not recorded")))?;
        Ok(&self.values[k])
    }
}

/// Runs `fmu` with the configuration `cfg` as `spec` says; `name` names the instance.
pub fn simulate(fmu: &Fmu, cfg: &Config, spec: &SimulateSpec, name: &str) -> Result<TimeSeries> {
    spec.validate(cfg)?;
    cfg.parameters()?;
    let mut s = fmu.instantiate(name)?;
    let (reals, ints) = cfg.assignments();
    s.set_integers(&ints)?;
    s.set_reals(&reals)?;
    s.initialize(0.0, None)?;
    let names: Vec<&str> = spec.outputs.iter().map(String::as_str).collect();
    let road = spec.road.as_ref();
    let z_in = fmu.input(Var::RoadZIn.name())?;
    // The FMU holds road.z_in over a step (this importer sets no input derivatives): hold the
    // profile's mid-step value, which is second-order accurate in the step.
    let rows = s.record_with(&names, spec.stop, spec.step, |session, end| match road {
        Some(r) => session.set_real(&z_in, r.at(0.5 * (session.time + end))),
        None => Ok(()),
    })?;
    let time = rows.iter().map(|r| r[0]).collect();
    let values = (0..names.len())
        .map(|k| rows.iter().map(|r| r[k + 1]).collect())
        .collect();
    let warnings = s
        .messages()
        .into_iter()
        .filter(|m| m.level <= log::Level::Warn)
        .map(|m| format!("FMU {}: {}", m.level, m.text))
        .collect();
    Ok(TimeSeries {
        names: spec.outputs.clone(),
        time,
        values,
        warnings,
    })
}
