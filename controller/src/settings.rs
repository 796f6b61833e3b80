//! Numerical settings of the harmonic-balance analyses, with defaults and validation: Newton,
//! continuation (steps, corrector, point limit), the time simulation that settles branch
//! switching, and the tolerances that match solutions to known branches. A config file sets
//! them in its `[numerics]` table (`[numerics.continuation] max_points = 2000`); the JSON
//! output of every harmonic-balance command reports them.

use crate::hb::continuation::StepControl;
use crate::hb::NewtonSettings;
use serde::{Deserialize, Serialize};

/// The time simulation that looks for a periodic state at a loss of stability.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SettleSettings {
    /// Two successive periods agree to this, relative to the largest state entry.
    pub tolerance: f64,
    /// Periods simulated before giving up.
    pub max_periods: usize,
}

impl Default for SettleSettings {
    fn default() -> Self {
        SettleSettings {
            tolerance: 1e-7,
            max_periods: 2000,
        }
    }
}

/// Tolerances that decide whether two solutions are the same (relative to the largest
/// coefficient).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MatchSettings {
    /// The forward branch reaches the solution found at the end value.
    pub same_end: f64,
    /// A state found by branch switching lies on an already known branch.
    pub known_branch: f64,
}

impl Default for MatchSettings {
    fn default() -> Self {
        MatchSettings {
            same_end: 1e-6,
            known_branch: 2e-2,
        }
    }
}

/// Every numerical setting of the harmonic-balance analyses.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NumericalSettings {
    /// Newton's method of each harmonic-balance solve.
    pub newton: NewtonSettings,
    /// Continuation.
    pub continuation: StepControl,
    /// Branch switching by time simulation.
    pub settle: SettleSettings,
    /// Branch matching.
    pub matching: MatchSettings,
}

fn in_open(name: &str, v: f64, lo: f64, hi: f64) -> Result<(), String> {
    if v > lo && v < hi {
        Ok(())
    } else {
        Err(format!("numerics.{name} = {v} must be in ({lo}, {hi})"))
    }
}

fn in_whole(name: &str, v: usize, lo: usize, hi: usize) -> Result<(), String> {
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(format!("numerics.{name} = {v} must be in [{lo}, {hi}]"))
    }
}

impl NumericalSettings {
    /// Checks every field; the error names it and its range.
    pub fn validate(&self) -> Result<(), String> {
        self.newton
            .validate()
            .map_err(|e| format!("numerics.{e}"))?;
        self.continuation
            .validate()
            .map_err(|e| format!("numerics.{e}"))?;
        in_open("settle.tolerance", self.settle.tolerance, 0.0, 1e-2)?;
        in_whole("settle.max_periods", self.settle.max_periods, 10, 100_000)?;
        in_open("matching.same_end", self.matching.same_end, 0.0, 1.0)?;
        in_open(
            "matching.known_branch",
            self.matching.known_branch,
            0.0,
            1.0,
        )?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_bad_values_are_named() {
        NumericalSettings::default().validate().unwrap();
        let mut s = NumericalSettings::default();
        s.continuation.max_points = 3;
        assert!(s
            .validate()
            .unwrap_err()
            .contains("continuation.max_points = 3"));
        let mut s = NumericalSettings::default();
        s.newton.tolerance = -1.0;
        assert!(s.validate().unwrap_err().contains("newton.tolerance"));
        let mut s = NumericalSettings::default();
        s.settle.tolerance = 0.5;
        assert!(s.validate().unwrap_err().contains("settle.tolerance"));
    }
}
