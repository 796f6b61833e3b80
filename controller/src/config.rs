//! Parameter sets: the FMU's variables (same names, units and ranges, from its variable table)
//! read from TOML files and `--set name=value` overrides. Dotted names and TOML tables are the
//! same thing: `[sensor] lambda0 = 0.28` sets `sensor.lambda0`. The table `[numerics]` holds
//! the numerical settings of the harmonic-balance analyses ([`NumericalSettings`]).

use crate::plants::PlantSystem;
use crate::settings::NumericalSettings;
use qzs_hb::SettingError;
use qzs_model::excitation::HarmonicRoad;
use qzs_model::variables::{self, Causality, Kind, ParamError, Values, Var};
use qzs_model::Parameters;
use std::path::Path;

/// What is wrong with a parameter set, a config file or a `--set`; the message names the
/// place (file, option) and the parameter.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file cannot be read.
    #[error("reading config {path}: {error}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        error: std::io::Error,
    },
    /// Not TOML.
    #[error("{origin}: not valid TOML: {message}")]
    Toml {
        /// The file.
        origin: String,
        /// The parser's message.
        message: String,
    },
    /// The `[numerics]` table does not fit the settings.
    #[error("{origin}: [numerics]: {message}")]
    Numerics {
        /// The file.
        origin: String,
        /// The deserialiser's message.
        message: String,
    },
    /// A numerical setting out of its range.
    #[error("{origin}: {error}")]
    Setting {
        /// The file.
        origin: String,
        /// The setting and its range.
        error: SettingError,
    },
    /// A field that is not a number.
    #[error("{origin}: field {name} must be a number, got {value}")]
    NotANumber {
        /// The file.
        origin: String,
        /// The field.
        name: String,
        /// What it holds.
        value: String,
    },
    /// An error of one entry, with where the entry came from (`in FILE`, `in --set A=B`).
    #[error("in {place}: {error}")]
    In {
        /// Where.
        place: String,
        /// The entry's error.
        error: Box<ConfigError>,
    },
    /// `--set` without `=`.
    #[error("--set {0:?}: expected name=value, e.g. sensor.lambda0=0.28")]
    Assignment(String),
    /// A value that is neither a number nor an item of the parameter's enumeration.
    #[error("--set {name}: {message}")]
    Item {
        /// The parameter.
        name: String,
        /// What is wrong.
        message: String,
    },
    /// No FMU parameter of that name.
    #[error("unknown parameter {name:?}{}", if .close.is_empty() { String::new() } else { format!(" (did you mean {}?)", .close.join(", ")) })]
    Unknown {
        /// The name given.
        name: String,
        /// Parameters of similar names.
        close: Vec<&'static str>,
    },
    /// A variable that is not a parameter.
    #[error("{name} is not a parameter (it is {} {what}) and cannot be configured", if .what.starts_with(['a', 'e', 'i', 'o', 'u']) { "an" } else { "a" })]
    NotAParameter {
        /// The variable.
        name: String,
        /// Its causality.
        what: &'static str,
    },
    /// A fraction for an Integer parameter.
    #[error("{name} is an integer parameter, got {value}")]
    NotAnInteger {
        /// The parameter.
        name: String,
        /// The value given.
        value: f64,
    },
    /// A value out of the parameter's range.
    #[error("{0}")]
    Range(ParamError),
    /// Parameters that do not fit together.
    #[error("invalid parameter set: {0}")]
    Invalid(ParamError),
    /// A forced response without a road.
    #[error("road.z0 = {0} m: a frequency response needs a road amplitude > 0 m (under a road of zero amplitude every steady state is rest)")]
    NoRoad(f64),
    /// A scenario file that is not an array of tables of numbers.
    #[error("{origin}: {message}")]
    Scenario {
        /// The file.
        origin: String,
        /// What is wrong.
        message: String,
    },
}

/// A result with a [`ConfigError`].
pub type Result<T> = std::result::Result<T, ConfigError>;

/// Explicitly set values split by type: Reals and Integers, by FMU name.
pub type Assignments = (Vec<(&'static str, f64)>, Vec<(&'static str, i32)>);

/// A parameter set: stored values of every FMU parameter, starting from the FMU's defaults.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Config {
    /// The values, indexed by value reference.
    pub values: Values,
    /// Names explicitly set, in order (for reports and for passing on to the FMU).
    pub set: Vec<String>,
    /// Numerical settings (the `[numerics]` table).
    pub numerics: NumericalSettings,
}

fn flatten(prefix: &str, table: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
    for (k, v) in table {
        let name = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) => flatten(&name, t, out),
            other => out.push((name, other.clone())),
        }
    }
}

impl Config {
    /// Reads a TOML file on top of the current values.
    pub fn load_file(&mut self, path: &Path) -> Result<()> {
        let text = std::fs::read_to_string(path).map_err(|error| ConfigError::Read {
            path: path.display().to_string(),
            error,
        })?;
        self.load_toml(&text, &path.display().to_string())
    }

    /// Reads TOML text on top of the current values; `origin` names it in errors.
    pub fn load_toml(&mut self, text: &str, origin: &str) -> Result<()> {
        let origin = origin.to_string();
        let mut table: toml::Table = text.parse().map_err(|e| ConfigError::Toml {
            origin: origin.clone(),
            message: format!("{e}"),
        })?;
        if let Some(numerics) = table.remove("numerics") {
            self.numerics = numerics.try_into().map_err(|e| ConfigError::Numerics {
                origin: origin.clone(),
                message: format!("{e}"),
            })?;
            self.numerics
                .validate()
                .map_err(|error| ConfigError::Setting {
                    origin: origin.clone(),
                    error,
                })?;
        }
        let mut entries = Vec::new();
        flatten("", &table, &mut entries);
        for (name, value) in entries {
            let v = match &value {
                toml::Value::Integer(i) => *i as f64,
                toml::Value::Float(f) => *f,
                other => {
                    return Err(ConfigError::NotANumber {
                        origin,
                        name,
                        value: other.to_string(),
                    })
                }
            };
            self.set_value(&name, v).map_err(|e| ConfigError::In {
                place: origin.clone(),
                error: Box::new(e),
            })?;
        }
        Ok(())
    }

    /// Applies `name=value`.
    pub fn apply_assignment(&mut self, assignment: &str) -> Result<()> {
        let (name, value) = assignment
            .split_once('=')
            .ok_or_else(|| ConfigError::Assignment(assignment.into()))?;
        let (name, value) = (name.trim(), value.trim());
        let v = match value.parse::<f64>() {
            Ok(v) => v,
            Err(_) => enumeration_value(name, value)?,
        };
        self.set_value(name, v).map_err(|e| ConfigError::In {
            place: format!("--set {assignment}"),
            error: Box::new(e),
        })
    }

    /// Sets one parameter by its FMU name, checking name, type and range (an Integer parameter
    /// takes any whole number, `1` or `1.0`).
    pub fn set_value(&mut self, name: &str, v: f64) -> Result<()> {
        let var = variables::by_name(name).ok_or_else(|| {
            let mut close: Vec<(usize, &str)> = variables::VARIABLES
                .iter()
                .filter(|w| w.causality == Causality::Parameter)
                .map(|w| (strsim::levenshtein(w.name, name), w.name))
                .filter(|(d, _)| *d <= 3)
                .collect();
            close.sort();
            ConfigError::Unknown {
                name: name.into(),
                close: close.iter().take(3).map(|(_, n)| *n).collect(),
            }
        })?;
        if var.causality != Causality::Parameter {
            return Err(ConfigError::NotAParameter {
                name: name.into(),
                what: var.causality.as_str(),
            });
        }
        match var.kind {
            Kind::Real { .. } => {
                var.check_real(v).map_err(ConfigError::Range)?;
                self.values.real[var.vr() as usize] = v;
            }
            Kind::Integer { .. } => {
                if v.fract() != 0.0 || v.abs() > i32::MAX as f64 {
                    return Err(ConfigError::NotAnInteger {
                        name: name.into(),
                        value: v,
                    });
                }
                var.check_integer(v as i32).map_err(ConfigError::Range)?;
                self.values.int[var.vr() as usize] = v as i32;
            }
        }
        if !self.set.iter().any(|s| s == name) {
            self.set.push(name.to_string());
        }
        Ok(())
    }

    /// The value of the parameter `name` (an Integer one as a number); `None` for a name that
    /// is not a parameter.
    pub fn value(&self, name: &str) -> Option<f64> {
        let var = variables::by_name(name).filter(|v| v.causality == Causality::Parameter)?;
        Some(match var.kind {
            Kind::Real { .. } => self.values.real[var.vr() as usize],
            Kind::Integer { .. } => self.values.int[var.vr() as usize] as f64,
        })
    }

    /// A config from an optional file and `--set` assignments.
    pub fn from_sources(file: Option<&Path>, sets: &[String]) -> Result<Config> {
        let mut c = Config::default();
        if let Some(f) = file {
            c.load_file(f)?;
        }
        for s in sets {
            c.apply_assignment(s)?;
        }
        Ok(c)
    }

    /// The model parameters, with every cross-parameter check of the FMU.
    pub fn parameters(&self) -> Result<Parameters> {
        variables::parameters(&self.values).map_err(ConfigError::Invalid)
    }

    /// The harmonic road `road.z0·cos(road.omega·t)` of the configuration.
    pub fn harmonic_road(&self) -> HarmonicRoad {
        HarmonicRoad {
            z0: self.values.r(Var::RoadZ0),
            omega: self.values.r(Var::RoadOmega),
        }
    }

    /// The configured plant under its harmonic road, for harmonic balance: refused unless
    /// `road.z0 > 0` (every command that computes a forced response shares this check).
    pub fn system(&self) -> Result<PlantSystem> {
        let z0 = self.harmonic_road().z0;
        if z0 <= 0.0 {
            return Err(ConfigError::NoRoad(z0));
        }
        self.plant_at_rest()
    }

    /// The configured plant with its harmonic road as set (any `road.z0 ≥ 0`), for analyses
    /// that need no forced response (the static design).
    pub fn plant_at_rest(&self) -> Result<PlantSystem> {
        Ok(PlantSystem {
            params: self.parameters()?,
            road: self.harmonic_road(),
            actuator: 0.0,
        })
    }

    /// The explicitly set values as (name, value) pairs split by type, for an FMU instance.
    pub fn assignments(&self) -> Assignments {
        let (mut reals, mut ints) = (vec![], vec![]);
        for name in &self.set {
            let var = variables::by_name(name).expect("validated");
            match var.kind {
                Kind::Real { .. } => reals.push((var.name, self.values.real[var.vr() as usize])),
                Kind::Integer { .. } => ints.push((var.name, self.values.int[var.vr() as usize])),
            }
        }
        (reals, ints)
    }
}

/// The scenarios of a TOML file: an array of tables `[[scenario]]`, each of FMU parameter
/// values (dotted names or nested tables), in file order; `origin` names it in errors.
pub fn scenario_file(text: &str, origin: &str) -> Result<Vec<Vec<(String, f64)>>> {
    let fail = |message: String| ConfigError::Scenario {
        origin: origin.into(),
        message,
    };
    let table: toml::Table = text.parse().map_err(|e| ConfigError::Toml {
        origin: origin.into(),
        message: format!("{e}"),
    })?;
    let Some(toml::Value::Array(list)) = table.get("scenario") else {
        return Err(fail("expected an array of tables [[scenario]]".into()));
    };
    if list.is_empty() {
        return Err(fail("no [[scenario]] in it".into()));
    }
    list.iter()
        .enumerate()
        .map(|(k, s)| {
            let toml::Value::Table(t) = s else {
                return Err(fail(format!("scenario {} is not a table", k + 1)));
            };
            let mut entries = Vec::new();
            flatten("", t, &mut entries);
            entries
                .into_iter()
                .map(|(name, v)| match v {
                    toml::Value::Integer(i) => Ok((name, i as f64)),
                    toml::Value::Float(f) => Ok((name, f)),
                    other => Err(fail(format!(
                        "scenario {}: {name} must be a number, got {other}",
                        k + 1
                    ))),
                })
                .collect()
        })
        .collect()
}

/// The value of item `item` of the enumeration parameter `name` (`road.source=input` is 0),
/// or an error listing the items (or saying that the value must be a number).
fn enumeration_value(name: &str, item: &str) -> Result<f64> {
    let items = variables::by_name(name).and_then(|v| match v.kind {
        Kind::Integer {
            min,
            items: Some(e),
            ..
        } => Some((min, e.items)),
        _ => None,
    });
    let fail = |message: String| ConfigError::Item {
        name: name.into(),
        message,
    };
    let Some((min, items)) = items else {
        return Err(fail(format!("{item:?} is not a number")));
    };
    match items.iter().position(|(n, _)| n.eq_ignore_ascii_case(item)) {
        Some(k) => Ok((min + k as i32) as f64),
        None => {
            let list: Vec<String> = items
                .iter()
                .enumerate()
                .map(|(k, (n, _))| format!("{n} ({})", min + k as i32))
                .collect();
            Err(fail(format!(
                "{item:?} is not one of its items: {}",
                list.join(", ")
            )))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_configs_name_the_field_and_the_range() {
        let mut c = Config::default();
        let e = format!("{:#}", c.apply_assignment("sensor.m=-2").unwrap_err());
        assert!(
            e.contains("sensor.m = -2 kg is out of range: it must be ≥ 1e-6 kg"),
            "{e}"
        );
        let e = format!("{:#}", c.apply_assignment("sensor.lamda0=0.2").unwrap_err());
        assert!(
            e.contains("unknown parameter \"sensor.lamda0\" (did you mean sensor.lambda0?)"),
            "{e}"
        );
        let e = format!("{:#}", c.apply_assignment("plant=1.5").unwrap_err());
        assert!(e.contains("plant is an integer parameter"), "{e}");
        // A whole number written as 1.0 is an integer.
        c.apply_assignment("road.source=1.0").unwrap();
        assert_eq!(c.values.i(Var::RoadSourceCode), 1);
        let e = format!("{:#}", c.apply_assignment("body.x=1").unwrap_err());
        assert!(e.contains("not a parameter"), "{e}");
        c.apply_assignment("sensor.lambda0=0.55").unwrap();
        let e = format!("{:#}", c.parameters().unwrap_err());
        assert!(
            e.contains("sensor.lambda0 = 0.55 m must be smaller than sensor.l0 = 0.5 m"),
            "{e}"
        );
    }

    #[test]
    fn toml_tables_and_dotted_keys_set_fmu_parameters() {
        let dir = std::env::temp_dir().join(format!("qzs-config-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("c.toml");
        std::fs::write(
            &f,
            "plant = 1\nroad.z0 = 0.003\n[sensor]\nm = 1.44\nlambda0 = 0.28\n",
        )
        .unwrap();
        let c = Config::from_sources(Some(&f), &["controller.alpha=10".into()]).unwrap();
        assert_eq!(c.values.i(Var::Plant), 1);
        assert_eq!(c.values.r(Var::SensorM), 1.44);
        assert_eq!(c.values.r(Var::RoadZ0), 0.003);
        assert_eq!(c.values.r(Var::Alpha), 10.0);
        std::fs::write(&f, "[sensor]\nk2 = \"stiff\"\n").unwrap();
        let e = format!("{:#}", Config::from_sources(Some(&f), &[]).unwrap_err());
        assert!(e.contains("field sensor.k2 must be a number"), "{e}");
        std::fs::write(&f, "[numerics.continuation]\nmax_points = 2000\n").unwrap();
        let c = Config::from_sources(Some(&f), &[]).unwrap();
        assert_eq!(c.numerics.continuation.max_points, 2000);
        std::fs::write(&f, "[numerics.continuation]\nmax_points = 2\n").unwrap();
        let e = format!("{:#}", Config::from_sources(Some(&f), &[]).unwrap_err());
        assert!(e.contains("numerics.continuation.max_points = 2"), "{e}");
        std::fs::write(&f, "[numerics.newton]\ntolerence = 1e-9\n").unwrap();
        let e = format!("{:#}", Config::from_sources(Some(&f), &[]).unwrap_err());
        assert!(e.contains("unknown field"), "{e}");
    }

    #[test]
    fn shipped_paper_configs_are_valid() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs");
        for name in ["paper-sec4-platform.toml", "paper-sec6-quarter-car.toml"] {
            let c = Config::from_sources(Some(&root.join(name)), &[]).unwrap();
            c.parameters().unwrap();
        }
    }
}
