//! Numerical settings of the harmonic-balance analyses, with defaults and validation: Newton,
//! continuation (steps, corrector, point limit), the time simulation that settles branch
//! switching and lands sweeps, the tolerances that match solutions to known branches, the
//! sensor stroke's validity limit, the search for detached branches and the check of the
//! number of harmonics. A config file sets
//! them in its `[numerics]` table (`[numerics.continuation] max_points = 2000`); the JSON
//! output of every harmonic-balance command reports them.

use qzs_hb::branches::DetachedSearch;
use qzs_hb::continuation::StepControl;
use qzs_hb::{NewtonSettings, Range, SettingError};
use qzs_model::spring::StrokeLimits;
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
    /// A state found by branch switching lies on an already known branch, or a new branch
    /// runs onto a known one (where it is cut off).
    pub known_branch: f64,
    /// Where a sweep leaves a branch at a fold or a loss of stability, the time simulation
    /// that finds where it lands runs this fraction of the parameter's reference span (its
    /// default range, or the range swept where that is narrower) beyond the event.
    pub landing_offset: f64,
    /// Where the motion is not periodic there, the landing simulation is tried again this
    /// fraction of the same span further on.
    pub retry_step: f64,
}

impl Default for MatchSettings {
    fn default() -> Self {
        MatchSettings {
            same_end: 1e-6,
            known_branch: 2e-2,
            landing_offset: 2e-3,
            retry_step: 1e-2,
        }
    }
}

/// The validity limit of the sensor stroke: points beyond it are solutions of the equations
/// but not motions of the device, and are marked.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ValiditySettings {
    /// Largest stroke |u| as a fraction of the springs' centre length `l0 − λ0` (exact law;
    /// 1: the springs turned to 45°).
    pub geometry_fraction: f64,
    /// Largest relative force error of the cubic Taylor law against the exact law.
    pub taylor_tolerance: f64,
}

impl Default for ValiditySettings {
    fn default() -> Self {
        let d = StrokeLimits::default();
        ValiditySettings {
            geometry_fraction: d.geometry_fraction,
            taylor_tolerance: d.taylor_tolerance,
        }
    }
}

impl ValiditySettings {
    /// The limits in the model's terms.
    pub fn limits(&self) -> StrokeLimits {
        StrokeLimits {
            geometry_fraction: self.geometry_fraction,
            taylor_tolerance: self.taylor_tolerance,
        }
    }
}

/// The search for detached branches (isolas): Newton from known states with their
/// oscillating harmonics amplified, at probe values over the range (see
/// [`qzs_hb::branches::detached_states`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetachedSettings {
    /// Parameter values probed (0: no search).
    pub probes: usize,
    /// Amplification factors of the starting guesses.
    pub scales: [f64; 2],
}

impl Default for DetachedSettings {
    fn default() -> Self {
        DetachedSettings {
            probes: 16,
            scales: [5.0, 20.0],
        }
    }
}

impl DetachedSettings {
    /// The search in the harmonic-balance crate's terms.
    pub fn search(&self) -> DetachedSearch {
        DetachedSearch {
            probes: self.probes,
            scales: self.scales,
        }
    }
}

/// The check that the number of harmonics H is enough: points re-solved with more harmonics.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ConvergenceSettings {
    /// Harmonics added for the check.
    pub extra_harmonics: usize,
    /// Converged when every output's first-harmonic amplitude changes by less than this,
    /// relative to the largest amplitude on the curve.
    pub tolerance: f64,
    /// Largest H the automatic choice goes to.
    pub max_harmonics: usize,
}

impl Default for ConvergenceSettings {
    fn default() -> Self {
        ConvergenceSettings {
            extra_harmonics: 2,
            tolerance: 1e-3,
            max_harmonics: 15,
        }
    }
}

/// The Floquet multipliers that classify each point's stability.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StabilitySettings {
    /// Screening margin (0: off): a point's multiplier is first computed with a quarter of the
    /// RK4 steps and stands where its modulus lies more than this from 1 (see
    /// [`qzs_hb::stability::screened_multiplier`]); `qzs tune` screens at
    /// [`TUNER_SCREEN`].
    pub screen: f64,
}

/// The screening margin `qzs tune` uses (where the configuration leaves it at 0): where the
/// screened modulus lies further than this from 1, its error on the quarter car is at most
/// 5.3 % of that distance (see [`qzs_hb::stability::screened_multiplier`]).
pub const TUNER_SCREEN: f64 = 1e-3;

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
    /// The sensor stroke's validity limit.
    pub validity: ValiditySettings,
    /// The convergence check in the number of harmonics.
    pub convergence: ConvergenceSettings,
    /// The Floquet multipliers.
    pub stability: StabilitySettings,
    /// The search for detached branches.
    pub detached: DetachedSettings,
}

impl NumericalSettings {
    /// Checks every field; the error names it (`numerics.…`) and its range.
    pub fn validate(&self) -> Result<(), SettingError> {
        self.check_fields().map_err(|e| e.within("numerics"))
    }

    fn check_fields(&self) -> Result<(), SettingError> {
        self.newton.validate()?;
        self.continuation.validate()?;
        let (c, m) = (&self.convergence, &self.matching);
        let checks = [
            (
                "settle.tolerance",
                self.settle.tolerance,
                Range::Open(0.0, 1e-2),
            ),
            (
                "settle.max_periods",
                self.settle.max_periods as f64,
                Range::whole(10, 100_000),
            ),
            ("matching.same_end", m.same_end, Range::Open(0.0, 1.0)),
            (
                "matching.known_branch",
                m.known_branch,
                Range::Open(0.0, 1.0),
            ),
            (
                "matching.landing_offset",
                m.landing_offset,
                Range::Open(0.0, 0.1),
            ),
            ("matching.retry_step", m.retry_step, Range::Open(0.0, 0.5)),
            (
                "validity.geometry_fraction",
                self.validity.geometry_fraction,
                Range::Open(0.0, 10.0),
            ),
            (
                "validity.taylor_tolerance",
                self.validity.taylor_tolerance,
                Range::Open(0.0, 1.0),
            ),
            (
                "convergence.extra_harmonics",
                c.extra_harmonics as f64,
                Range::whole(1, 20),
            ),
            ("convergence.tolerance", c.tolerance, Range::Open(0.0, 1.0)),
            (
                "convergence.max_harmonics",
                c.max_harmonics as f64,
                Range::whole(1, 50),
            ),
            (
                "stability.screen",
                self.stability.screen,
                Range::ClosedOpen(0.0, 0.5),
            ),
            (
                "detached.probes",
                self.detached.probes as f64,
                Range::whole(0, 1000),
            ),
            (
                "detached.scales[0]",
                self.detached.scales[0],
                Range::Open(1.0, 1000.0),
            ),
            (
                "detached.scales[1]",
                self.detached.scales[1],
                Range::Open(1.0, 1000.0),
            ),
        ];
        for (field, v, range) in checks {
            SettingError::check(field, v, range)?;
        }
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
        let e = s.validate().unwrap_err();
        assert_eq!(e.field, "numerics.continuation.max_points");
        assert_eq!(e.range, Range::Closed(10.0, 100_000.0));
        assert!(e
            .to_string()
            .contains("continuation.max_points = 3 must be in [10, 100000]"));
        let mut s = NumericalSettings::default();
        s.newton.tolerance = -1.0;
        assert_eq!(s.validate().unwrap_err().field, "numerics.newton.tolerance");
        let mut s = NumericalSettings::default();
        s.settle.tolerance = 0.5;
        assert_eq!(s.validate().unwrap_err().field, "numerics.settle.tolerance");
        let mut s = NumericalSettings::default();
        s.detached.scales[1] = 1.0;
        assert_eq!(
            s.validate().unwrap_err().field,
            "numerics.detached.scales[1]"
        );
        let mut s = NumericalSettings::default();
        s.stability.screen = 0.5;
        assert_eq!(
            s.validate().unwrap_err().to_string(),
            "numerics.stability.screen = 0.5 must be in [0, 0.5)"
        );
    }
}
