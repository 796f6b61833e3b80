//! The variable table: every FMU variable defined once, with its value reference, name, type,
//! causality, variability, unit, start value, range and description.
//!
//! The FMI layer (the `qzs-fmu` crate) dispatches get/set through it and the `modelDescription.xml`
//! generator (crate `qzs-model-description`) writes ModelVariables, ModelStructure and
//! UnitDefinitions from it. Value references are the discriminants of [`Var`]: stable, and only
//! ever appended to.
//!
//! The table is the `plants!(table_with_plant_rows, {…}, {…}, {…})` invocation below: its rows,
//! then the `inserted` plants' rows (the platform's and the quarter car's) in the middle, then
//! the second block, then every `appended` plant's rows, then the third block. Value references
//! are positions in that order, so a row is only ever added at the end of the last block, and
//! a plant added later is `appended` (its rows then come after every row of the first two
//! blocks); a new parameter of an existing plant would move every later reference, so it is a
//! row of the last block, read by the plant from the table, and not a row of its `parameters!`.
//!
//! One row declares a variable completely: identifier, name,
//! causality, variability, type, unit, start, range, description and, for an output, how it is
//! read from the model's [`Outputs`] and which inputs it depends on directly; [`Var`],
//! [`VARIABLES`], [`output_value`] and [`output_dependencies`] are generated from it. A plant's
//! parameters are not rows here: each plant declares them in its own file (its `parameters!`,
//! whose rows are at once the plant struct's fields and the table's rows), and the table splices
//! them in from the list of plants (`plants!` in the crate root), which also builds the plant
//! from the stored values. A new parameter of the sensor, the road, the controller or the
//! solver is a row at the end of the last block and its line in [`parameters`], which builds the model's nested
//! [`Parameters`] (the road source and the initial state combine several variables).

use crate::excitation::CosineSum;
use crate::host::Host;
use crate::integrator::Tolerances;
use crate::plant::{DofRole, ParameterRole};
use crate::road_grid::GriddedSum;
use crate::sensor::{Feedback, Sensor};
use crate::spring::{ForceLaw, QzsSpring};
use crate::state::{Forcing, State};
use crate::{multisine_terms, Outputs, Parameters, PlantKind, RoadSource};
use std::fmt;

/// Log categories declared in `modelDescription.xml`, with their descriptions (the FMI layer
/// logs under these names).
pub const LOG_CATEGORIES: [(&str, &str); 4] = [
    (
        "logStatusWarning",
        "Warnings: parameter sets that are valid but suspect (for example a bistable sensor)",
    ),
    (
        "logStatusError",
        "Errors: invalid calls, invalid values, failed steps",
    ),
    ("logStatusFatal", "Internal errors"),
    ("logCalls", "Trace of the FMI calls made on the instance"),
];

/// The initial-condition parameters `(x0, v0)` of the degree of freedom with role `role`.
pub fn initial_condition(role: DofRole) -> (Var, Var) {
    match role {
        DofRole::Wheel => (Var::WheelX0, Var::WheelV0),
        DofRole::Body => (Var::BodyX0, Var::BodyV0),
        DofRole::Sensor => (Var::SensorX0, Var::SensorV0),
    }
}

/// FMI causality.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    /// The independent variable (time).
    Independent,
    /// A parameter the user sets.
    Parameter,
    /// A parameter computed from others.
    CalculatedParameter,
    /// An input.
    Input,
    /// An output.
    Output,
    /// A local variable: an entry of the continuous state or its derivative (Model Exchange).
    Local(Local),
}

/// What a local variable is: entry `i` of the state vector `[x_wheel, v_wheel, x_body, v_body,
/// x_sensor, v_sensor]`, or its time derivative.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Local {
    /// State entry `i`.
    State(usize),
    /// Time derivative of state entry `i`.
    Derivative(usize),
}

impl Causality {
    /// The attribute value in `modelDescription.xml`.
    pub fn as_str(self) -> &'static str {
        match self {
            Causality::Independent => "independent",
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local(_) => "local",
        }
    }
}

/// FMI variability.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    /// Set before initialisation only.
    Fixed,
    /// May also change between communication steps.
    Tunable,
    /// Changes continuously in time.
    Continuous,
}

impl Variability {
    /// The attribute value in `modelDescription.xml`.
    pub fn as_str(self) -> &'static str {
        match self {
            Variability::Fixed => "fixed",
            Variability::Tunable => "tunable",
            Variability::Continuous => "continuous",
        }
    }
}

/// Type, start value and range of a variable.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    /// `fmi2Real`. `start` is `None` for calculated values. A value must be ≥ `min` (or > `min`
    /// when `min_exclusive`) and ≤ `max`.
    Real {
        /// The unit, e.g. `"m"`; `None` for dimensionless values.
        unit: Option<&'static str>,
        /// Start value; `None` for calculated values.
        start: Option<f64>,
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
        /// Whether the lower bound itself is excluded.
        min_exclusive: bool,
    },
    /// `fmi2Integer` with an inclusive range; an enumeration when `items` is given (set and
    /// read as an Integer, declared as an Enumeration type with named items `min..=max`).
    Integer {
        /// Start value.
        start: i32,
        /// Lower bound (inclusive).
        min: i32,
        /// Upper bound (inclusive).
        max: i32,
        /// The named items of an enumeration.
        items: Option<&'static Enumeration>,
    },
}

/// An enumeration type: its name in `modelDescription.xml` and its items `(name, description)`
/// for the values `min, min + 1, …` of the variable.
#[derive(Debug, PartialEq)]
pub struct Enumeration {
    /// The type name, e.g. `"Plant"`.
    pub type_name: &'static str,
    /// Item names and descriptions in value order.
    pub items: &'static [(&'static str, &'static str)],
}

/// One FMU variable.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Variable {
    /// Identity; its discriminant is the value reference.
    pub id: Var,
    /// Structured name, e.g. `sensor.lambda0`.
    pub name: &'static str,
    /// Causality.
    pub causality: Causality,
    /// Variability.
    pub variability: Variability,
    /// Type, start and range.
    pub kind: Kind,
    /// What it is, with its sign convention.
    pub description: &'static str,
}

impl Variable {
    /// The start value of a Real variable.
    pub fn start_real(&self) -> Option<f64> {
        match self.kind {
            Kind::Real { start, .. } => start,
            Kind::Integer { .. } => None,
        }
    }

    /// Value reference.
    pub fn vr(&self) -> u32 {
        self.id as u32
    }

    /// Whether the value lies in the variable's declared range; an error says why not.
    pub fn check_real(&self, v: f64) -> Result<(), ParamError> {
        let fail = |problem| {
            Err(ParamError {
                var: self.id,
                problem,
            })
        };
        if !v.is_finite() {
            return fail(Problem::NotFinite(v));
        }
        if let Kind::Real {
            min,
            max,
            min_exclusive,
            ..
        } = self.kind
        {
            if (min_exclusive && v <= min) || v < min {
                return fail(Problem::BelowMin {
                    value: v,
                    min,
                    exclusive: min_exclusive,
                });
            }
            if v > max {
                return fail(Problem::AboveMax { value: v, max });
            }
        }
        Ok(())
    }

    /// Whether the integer lies in the declared range; an error says why not.
    pub fn check_integer(&self, v: i32) -> Result<(), ParamError> {
        if let Kind::Integer { min, max, .. } = self.kind {
            if v < min || v > max {
                let problem = Problem::IntegerOutOfRange { value: v, min, max };
                return Err(ParamError {
                    var: self.id,
                    problem,
                });
            }
        }
        Ok(())
    }

    /// `" unit"`, or nothing for a variable without unit.
    fn unit_suffix(&self) -> String {
        match self.kind {
            Kind::Real { unit: Some(u), .. } => format!(" {u}"),
            _ => String::new(),
        }
    }
}

/// What is wrong with a parameter value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Problem {
    /// The value is NaN or infinite.
    NotFinite(f64),
    /// The value is below `min` (or equal to it when `exclusive`).
    BelowMin {
        /// The value.
        value: f64,
        /// The bound.
        min: f64,
        /// Whether the value must be greater than `min` rather than at least `min`.
        exclusive: bool,
    },
    /// The value is above `max`.
    AboveMax {
        /// The value.
        value: f64,
        /// The bound.
        max: f64,
    },
    /// An Integer outside `[min, max]`.
    IntegerOutOfRange {
        /// The value.
        value: i32,
        /// Lower bound.
        min: i32,
        /// Upper bound.
        max: i32,
    },
    /// A cross-parameter condition: the value must be smaller than parameter `other`'s.
    NotSmallerThan {
        /// The value.
        value: f64,
        /// The parameter it must stay below.
        other: Var,
        /// That parameter's value.
        other_value: f64,
        /// Why, if it is not obvious.
        reason: Option<&'static str>,
    },
    /// A quantity derived from this and other parameters is out of what the FMU can integrate.
    Derived {
        /// The value.
        value: f64,
        /// What the derived quantity is and its limit.
        what: &'static str,
        /// Its value.
        derived: f64,
    },
}

/// An invalid parameter value: the variable and what is wrong with it. `Display` gives the
/// message the FMU logs, e.g. `sensor.m = -2 kg is out of range: it must be ≥ 1e-6 kg`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamError {
    /// The offending variable (for a cross-parameter condition, the first one named).
    pub var: Var,
    /// What is wrong.
    pub problem: Problem,
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let var = &VARIABLES[self.var as usize];
        let (name, u) = (var.name, var.unit_suffix());
        match self.problem {
            Problem::NotFinite(v) => write!(f, "{name} = {v} is not a finite number"),
            Problem::BelowMin {
                value,
                min,
                exclusive,
            } => {
                let rel = if exclusive { ">" } else { "≥" };
                write!(
                    f,
                    "{name} = {}{u} is out of range: it must be {rel} {}{u}",
                    readable(value),
                    readable(min)
                )
            }
            Problem::AboveMax { value, max } => {
                write!(
                    f,
                    "{name} = {}{u} is out of range: it must be ≤ {}{u}",
                    readable(value),
                    readable(max)
                )
            }
            Problem::IntegerOutOfRange { value, min, max } => {
                write!(
                    f,
                    "{name} = {value} is out of range: it must be in [{min}, {max}]"
                )
            }
            Problem::Derived {
                value,
                what,
                derived,
            } => write!(
                f,
                "{name} = {}{u} gives {what} = {derived:e}, which the FMU refuses (check this parameter against the others)",
                readable(value)
            ),
            Problem::NotSmallerThan {
                value,
                other,
                other_value,
                reason,
            } => {
                let other = &VARIABLES[other as usize];
                let (other_name, other_u) = (other.name, other.unit_suffix());
                write!(
                    f,
                    "{name} = {}{u} must be smaller than {other_name} = {}{other_u}",
                    readable(value),
                    readable(other_value)
                )?;
                match reason {
                    Some(r) => write!(f, " ({r})"),
                    None => Ok(()),
                }
            }
        }
    }
}

/// Numbers in messages: as written for ordinary sizes, in scientific notation (shortest
/// round-trip mantissa) below 1e-4 or from 1e6 on.
fn readable(v: f64) -> String {
    if v != 0.0 && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

impl std::error::Error for ParamError {}

/// Defines the variable table from one list: per variable its [`Var`] identifier (the
/// discriminant is the value reference, so rows are only ever appended), a constructor call
/// with name, unit, start, range and description, and for outputs how the value is read from
/// [`Outputs`], for calculated parameters how it follows from the spring, and the inputs an
/// output depends on directly.
macro_rules! variables {
    ($(
        $id:ident = $ctor:ident($name:literal $(, $arg:expr)* $(,)?)
            $(, output = $output:expr)?
            $(, value = $value:expr)?
            $(, feedthrough = [$($dep:ident),*])?;
    )*) => {
        /// Every variable, by value reference (the discriminant).
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        #[repr(u32)]
        pub enum Var {
            $(
                #[doc = concat!("`", $name, "`")]
                $id,
            )*
        }

        /// The table, in value-reference order.
        pub static VARIABLES: [Variable; [$(Var::$id),*].len()] = [
            $($ctor(Var::$id, $name $(, $arg)*),)*
        ];

        /// The value of output `id` in `o`, or `None` if `id` is not an output.
        pub fn output_value(o: &Outputs<f64>, id: Var) -> Option<f64> {
            match id {
                $($(Var::$id => Some(read(o, $output)),)?)*
                _ => None,
            }
        }

        /// The value of calculated parameter `id` for the spring `s`, or `None` if `id` is not
        /// a calculated parameter.
        fn calculated_value(s: &QzsSpring, id: Var) -> Option<f64> {
            match id {
                $($(Var::$id => Some(read(s, $value)),)?)*
                _ => None,
            }
        }

        /// Inputs an output depends on directly (direct feedthrough), for ModelStructure.
        pub fn output_dependencies(id: Var) -> &'static [Var] {
            match id {
                $($(Var::$id => &[$(Var::$dep),*],)?)*
                _ => &[],
            }
        }
    };
}

/// The variable table with every registered plant's parameter rows: those `inserted` between
/// `pre` and `post`, those `appended` after `post` (in the order of the plants' codes, so the
/// value references stay where they are).
macro_rules! table_with_plant_rows {
    ({ $($pre:tt)* }, { $($post:tt)* }, { $($later:tt)* },
     [$($module:ident::$plant:ident = $code:literal, $item:literal, $description:literal, $rows:ident;)*]) => {
        splice_plant_rows! { { $($pre)* } { $($post)* } { $($later)* } [$($module $rows)*] }
    };
}

/// One step of [`table_with_plant_rows`]: the next plant's rows (from its `parameters!`), or
/// the table once none is left.
macro_rules! splice_plant_rows {
    ({ $($rows:tt)* } { $($post:tt)* } { $($later:tt)* } []) => {
        variables! { $($rows)* $($post)* $($later)* }
    };
    ({ $($rows:tt)* } { $($post:tt)* } $later:tt [$module:ident $place:ident $($more:ident $more_place:ident)*]) => {
        crate::$module::parameters!(append_plant_rows, $place, $module, { $($rows)* }, { $($post)* }, $later, [$($more $more_place)*]);
    };
}

/// Adds a plant's parameter rows to the table's rows (`inserted`) or after them (`appended`),
/// and builds the plant's struct from the stored values ([`PlantFromValues`]) with its
/// parameters' roles.
macro_rules! append_plant_rows {
    ($place:ident, $module:ident, { $($rows:tt)* }, { $($post:tt)* }, $later:tt, [$($more:tt)*],
     { $(#[$attr:meta])* $name:ident }
     [$($(#[$doc:meta])* $field:ident: $id:ident = $ctor:ident($($arg:tt)*) $(as $role:ident)?;)*]) => {
        impl PlantFromValues for crate::$module::$name {
            #[allow(unused_variables)]
            fn from_values(v: &Values) -> Self {
                crate::$module::$name {
                    $($field: v.r(Var::$id),)*
                }
            }

            const ROLES: &'static [(Var, ParameterRole)] = &[$($((Var::$id, ParameterRole::$role),)?)*];

            const PARAMETERS: &'static [Var] = &[$(Var::$id),*];
        }

        place_plant_rows! { $place { $($rows)* } { $($post)* } $later [$($more)*] { $($id = $ctor($($arg)*);)* } }
    };
}

/// Places a plant's rows (see [`append_plant_rows`]) and goes on with the next plant.
macro_rules! place_plant_rows {
    (inserted { $($rows:tt)* } { $($post:tt)* } $later:tt [$($more:tt)*] { $($plant_rows:tt)* }) => {
        splice_plant_rows! { { $($rows)* $($plant_rows)* } { $($post)* } $later [$($more)*] }
    };
    (appended { $($rows:tt)* } { $($post:tt)* } $later:tt [$($more:tt)*] { $($plant_rows:tt)* }) => {
        splice_plant_rows! { { $($rows)* } { $($post)* $($plant_rows)* } $later [$($more)*] }
    };
}

/// A plant struct built from the variable table (generated from the plant's `parameters!`).
trait PlantFromValues {
    /// The plant's parameters from stored values (already range-checked).
    fn from_values(v: &Values) -> Self;

    /// What the plant's parameters are (those its rows mark).
    const ROLES: &'static [(Var, ParameterRole)];

    /// The plant's parameters, in row order.
    const PARAMETERS: &'static [Var];
}

/// The plant of kind `kind` from stored values (see [`PlantFromValues`]).
macro_rules! plant_from_values {
    (($kind:expr), ($v:expr), [$($module:ident::$plant:ident = $code:literal, $item:literal, $description:literal, $rows:ident;)*]) => {
        match $kind {
            $(PlantKind::$plant => Host::$plant(crate::$module::$plant::from_values($v)),)*
        }
    };
}

/// The list `$list` (`ROLES` or `PARAMETERS`, see [`PlantFromValues`]) of plant `kind`.
macro_rules! plant_list {
    (($kind:expr), $list:ident, [$($module:ident::$plant:ident = $code:literal, $item:literal, $description:literal, $rows:ident;)*]) => {
        match $kind {
            $(PlantKind::$plant => <crate::$module::$plant as PlantFromValues>::$list,)*
        }
    };
}

impl Var {
    /// The variable's FMU name.
    pub fn name(self) -> &'static str {
        VARIABLES[self as usize].name
    }
}

/// Applies a row's accessor (gives the closure its argument type).
fn read<T>(from: &T, f: impl Fn(&T) -> f64) -> f64 {
    f(from)
}

const INF: f64 = f64::INFINITY;

/// A fixed Integer parameter in `[min, max]`.
const fn int(
    id: Var,
    name: &'static str,
    start: i32,
    min: i32,
    max: i32,
    description: &'static str,
) -> Variable {
    Variable {
        id,
        name,
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        kind: Kind::Integer {
            start,
            min,
            max,
            items: None,
        },
        description,
    }
}

/// A fixed enumeration parameter with values `min ..= min + items − 1`.
const fn enumerated(
    id: Var,
    name: &'static str,
    start: i32,
    min: i32,
    items: &'static Enumeration,
    description: &'static str,
) -> Variable {
    let max = min + items.items.len() as i32 - 1;
    let mut v = int(id, name, start, min, max, description);
    v.kind = Kind::Integer {
        start,
        min,
        max,
        items: Some(items),
    };
    v
}

/// The host plant (`plant`).
pub static PLANT_TYPE: Enumeration = Enumeration {
    type_name: "Plant",
    items: &PlantKind::ITEMS,
};

/// The sensor's spring law (`sensor.force_law`).
pub static FORCE_LAW_TYPE: Enumeration = Enumeration {
    type_name: "ForceLaw",
    items: &[
        ("exact", "exact geometric law (eq 11)"),
        ("taylor", "cubic Taylor law (eq 12)"),
    ],
};

/// The road excitation (`road.source`).
pub static ROAD_SOURCE_TYPE: Enumeration = Enumeration {
    type_name: "RoadSource",
    items: &[
        ("input", "the input road.z_in"),
        ("harmonic", "z0·cos(ωt)"),
        ("multisine", "four cosines"),
        ("random", "band-limited random multi-sine"),
        ("iso8608", "ISO 8608 road"),
    ],
};

/// The ISO 8608 road class (`road.iso.class`).
pub static ISO_CLASS_TYPE: Enumeration = Enumeration {
    type_name: "Iso8608Class",
    items: &[
        ("A", "very good"),
        ("B", "good"),
        ("C", "average"),
        ("D", "poor"),
        ("E", "very poor"),
        ("F", "F"),
        ("G", "G"),
        ("H", "H (worst)"),
    ],
};

/// A Real with unit `unit`, start value `start` and no bounds.
const fn unbounded(unit: &'static str, start: Option<f64>) -> Kind {
    Kind::Real {
        unit: Some(unit),
        start,
        min: -INF,
        max: INF,
        min_exclusive: false,
    }
}

/// The independent variable.
const fn independent(
    id: Var,
    name: &'static str,
    unit: &'static str,
    description: &'static str,
) -> Variable {
    Variable {
        id,
        name,
        causality: Causality::Independent,
        variability: Variability::Continuous,
        kind: unbounded(unit, None),
        description,
    }
}

/// A fixed Real parameter with `min ≤ v` (or `min < v` when `min_exclusive`).
const fn par(
    id: Var,
    name: &'static str,
    unit: &'static str,
    start: f64,
    min: f64,
    min_exclusive: bool,
    description: &'static str,
) -> Variable {
    Variable {
        id,
        name,
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        kind: Kind::Real {
            unit: Some(unit),
            start: Some(start),
            min,
            max: INF,
            min_exclusive,
        },
        description,
    }
}

/// A fixed Real parameter in `[min, max]`.
const fn within(
    id: Var,
    name: &'static str,
    unit: &'static str,
    start: f64,
    (min, max): (f64, f64),
    description: &'static str,
) -> Variable {
    let mut v = par(id, name, unit, start, min, false, description);
    if let Kind::Real { max: ref mut m, .. } = v.kind {
        *m = max;
    }
    v
}

/// A fixed Real parameter in `[−MAX_STATE, MAX_STATE]`, start 0: an initial condition, bounded
/// as every state entry is after a step (so that the FMU can serialise any state it starts from).
const fn initial(
    id: Var,
    name: &'static str,
    unit: &'static str,
    description: &'static str,
) -> Variable {
    let bound = crate::MAX_STATE;
    within(id, name, unit, 0.0, (-bound, bound), description)
}

/// The lower bound of every strictly positive physical parameter, in its SI unit (1 mg, 1 µm,
/// 1 µN/m, 1 µrad/s, …): far below any device the model describes, and a normal number that
/// every importer parses as such (a bound of "just above 0" would be the subnormal 5e-324, which
/// float32 and Java read as 0 and strtod flags as an underflow).
pub const POSITIVE_FLOOR: f64 = 1e-6;

/// A fixed Real parameter `≥` [`POSITIVE_FLOOR`]: a physical quantity that must be positive.
const fn positive(
    id: Var,
    name: &'static str,
    unit: &'static str,
    start: f64,
    description: &'static str,
) -> Variable {
    par(id, name, unit, start, POSITIVE_FLOOR, false, description)
}

/// A fixed Real parameter `≥ 0`.
const fn non_negative(
    id: Var,
    name: &'static str,
    unit: &'static str,
    start: f64,
    description: &'static str,
) -> Variable {
    par(id, name, unit, start, 0.0, false, description)
}

/// A fixed Real parameter without bounds.
const fn any(
    id: Var,
    name: &'static str,
    unit: &'static str,
    start: f64,
    description: &'static str,
) -> Variable {
    par(id, name, unit, start, -INF, false, description)
}

/// A fixed Real parameter without unit in `[min, max]`.
const fn unitless(
    id: Var,
    name: &'static str,
    start: f64,
    min: f64,
    max: f64,
    description: &'static str,
) -> Variable {
    Variable {
        id,
        name,
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        kind: Kind::Real {
            unit: None,
            start: Some(start),
            min,
            max,
            min_exclusive: false,
        },
        description,
    }
}

/// A tunable Real parameter without bounds.
const fn tunable(
    id: Var,
    name: &'static str,
    unit: &'static str,
    start: f64,
    description: &'static str,
) -> Variable {
    Variable {
        id,
        name,
        causality: Causality::Parameter,
        variability: Variability::Tunable,
        kind: unbounded(unit, Some(start)),
        description,
    }
}

/// A calculated parameter (its value follows from the spring).
const fn calculated(
    id: Var,
    name: &'static str,
    unit: &'static str,
    description: &'static str,
) -> Variable {
    Variable {
        id,
        name,
        causality: Causality::CalculatedParameter,
        variability: Variability::Fixed,
        kind: unbounded(unit, None),
        description,
    }
}

/// A continuous Real input starting at 0, in `[−bound, bound]`.
const fn input(
    id: Var,
    name: &'static str,
    unit: &'static str,
    bound: f64,
    description: &'static str,
) -> Variable {
    let mut kind = unbounded(unit, Some(0.0));
    if let Kind::Real {
        ref mut min,
        ref mut max,
        ..
    } = kind
    {
        (*min, *max) = (-bound, bound);
    }
    Variable {
        id,
        name,
        causality: Causality::Input,
        variability: Variability::Continuous,
        kind,
        description,
    }
}

/// The range of `actuator.f_ext` [N] (and of its rate, per second): far beyond any actuator,
/// small enough that no force the model computes from it overflows.
pub const MAX_INPUT_FORCE: f64 = 1e9;

/// A continuous Real output.
const fn out(
    id: Var,
    name: &'static str,
    unit: &'static str,
    description: &'static str,
) -> Variable {
    Variable {
        id,
        name,
        causality: Causality::Output,
        variability: Variability::Continuous,
        kind: unbounded(unit, None),
        description,
    }
}

/// A continuous local Real: a state entry or a state derivative.
const fn local(
    id: Var,
    name: &'static str,
    unit: &'static str,
    local: Local,
    description: &'static str,
) -> Variable {
    Variable {
        id,
        name,
        causality: Causality::Local(local),
        variability: Variability::Continuous,
        kind: unbounded(unit, None),
        description,
    }
}

/// State entry `index` of the continuous state (a Model Exchange state).
const fn state(
    id: Var,
    name: &'static str,
    unit: &'static str,
    index: usize,
    description: &'static str,
) -> Variable {
    local(id, name, unit, Local::State(index), description)
}

/// The time derivative of state entry `index`.
const fn derivative(
    id: Var,
    name: &'static str,
    unit: &'static str,
    index: usize,
    description: &'static str,
) -> Variable {
    local(id, name, unit, Local::Derivative(index), description)
}

plants!(
    table_with_plant_rows,
    {
        Time = independent("time", "s", "Simulation time");
        Plant = enumerated("plant", 2, 1, &PLANT_TYPE, PlantKind::DESCRIPTION);
        SensorForceLaw = enumerated("sensor.force_law", 1, 1, &FORCE_LAW_TYPE, "Sensor spring law: 1 = exact geometric (eq 11), 2 = cubic Taylor (eq 12)");
        RoadSourceCode = enumerated("road.source", 1, 0, &ROAD_SOURCE_TYPE, "Road excitation: 0 = input road.z_in, 1 = harmonic z0·cos(ωt), 2 = multi-sine, 3 = band-limited random, 4 = ISO 8608 road");
        RoadSeed = int("road.seed", 1, 0, i32::MAX, "Seed of the random and ISO 8608 road signals (same seed, same signal)");
        RandomComponents = int("road.random.components", 256, 1, 20000, "Number of cosine components of the random and ISO 8608 road signals");
        IsoClass = enumerated("road.iso.class", 3, 1, &ISO_CLASS_TYPE, "ISO 8608 road class: 1 = A (best) … 8 = H (worst)");
    },
    {
        SensorM = positive("sensor.m", "kg", 1.0, "Sensor mass (m3 in §VI; the paper's §IV uses M2 = 1.44)");
        SensorK2 = positive("sensor.k2", "N/m", 300.0, "Vertical spring stiffness k2");
        SensorK3 = positive("sensor.k3", "N/m", 100.0, "Stiffness k3 of each horizontal spring");
        SensorL0 = positive("sensor.l0", "m", 0.5, "Free length l0 of the horizontal springs");
        SensorLambda0 = positive("sensor.lambda0", "m", 0.3, "Pre-compression λ0 of the horizontal springs, 0 < λ0 < l0; λ0 > λ0* makes the sensor bistable");
        SensorCRel = non_negative("sensor.c_rel", "N.s/m", 2.0, "Sensor damping relative to its frame (C3 of §VI; a real device)");
        SensorCAbs = non_negative("sensor.c_abs", "N.s/m", 0.0, "Sensor damping to the inertial frame (c2 of §IV, eq 3; the paper's §IV uses 1)");
        Alpha = tunable("controller.alpha", "N/m", 0.0, "Feedback gain α of g = α·(x_body − x_sensor), +g on wheel, −g on body; α > 0 pushes the body toward its inertial position. Tunable between steps");
        RoadZ0 = non_negative("road.z0", "m", 0.035, "Amplitude z0 of the harmonic road z0·cos(ωt)");
        RoadOmega = non_negative("road.omega", "rad/s", 6.0, "Angular frequency ω of the harmonic road");
        MsAmp1 = non_negative("road.multisine.amplitude[1]", "m", 0.004, "Amplitude of multi-sine component 1");
        MsAmp2 = non_negative("road.multisine.amplitude[2]", "m", 0.003, "Amplitude of multi-sine component 2");
        MsAmp3 = non_negative("road.multisine.amplitude[3]", "m", 0.0, "Amplitude of multi-sine component 3");
        MsAmp4 = non_negative("road.multisine.amplitude[4]", "m", 0.0, "Amplitude of multi-sine component 4");
        MsOmega1 = non_negative("road.multisine.omega[1]", "rad/s", 15.0, "Angular frequency of multi-sine component 1");
        MsOmega2 = non_negative("road.multisine.omega[2]", "rad/s", 38.0, "Angular frequency of multi-sine component 2");
        MsOmega3 = non_negative("road.multisine.omega[3]", "rad/s", 0.0, "Angular frequency of multi-sine component 3");
        MsOmega4 = non_negative("road.multisine.omega[4]", "rad/s", 0.0, "Angular frequency of multi-sine component 4");
        MsPhase1 = any("road.multisine.phase[1]", "rad", 0.0, "Phase of multi-sine component 1");
        MsPhase2 = any("road.multisine.phase[2]", "rad", 0.0, "Phase of multi-sine component 2");
        MsPhase3 = any("road.multisine.phase[3]", "rad", 0.0, "Phase of multi-sine component 3");
        MsPhase4 = any("road.multisine.phase[4]", "rad", 0.0, "Phase of multi-sine component 4");
        RandomRms = non_negative("road.random.rms", "m", 0.003, "RMS of the band-limited random road");
        RandomOmegaMin = positive("road.random.omega_min", "rad/s", 15.0, "Lower band edge of the random road");
        RandomOmegaMax = positive("road.random.omega_max", "rad/s", 65.0, "Upper band edge of the random road");
        IsoSpeed = positive("road.iso.speed", "m/s", 20.0, "Vehicle speed over the ISO 8608 road");
        IsoNMin = positive("road.iso.n_min", "1/m", 0.011, "Lowest spatial frequency of the ISO 8608 road [cycles/m]");
        IsoNMax = positive("road.iso.n_max", "1/m", 2.83, "Highest spatial frequency of the ISO 8608 road [cycles/m]");
        WheelX0 = initial("wheel.x0", "m", "Initial wheel displacement (plant 2)");
        WheelV0 = initial("wheel.v0", "m/s", "Initial wheel velocity (plant 2)");
        BodyX0 = initial("body.x0", "m", "Initial body (platform) displacement");
        BodyV0 = initial("body.v0", "m/s", "Initial body (platform) velocity");
        SensorX0 = initial("sensor.x0", "m", "Initial sensor-mass displacement (absolute)");
        SensorV0 = initial("sensor.v0", "m/s", "Initial sensor-mass velocity (absolute)");
        SolverRtol = unitless("solver.rtol", 1e-9, 1e-14, 0.1, "Relative tolerance of the error-controlled Dormand–Prince 5(4) integrator");
        SolverAtol = within("solver.atol", "m", 1e-12, (1e-20, 1e-3), "Absolute tolerance of the integrator (applies to displacements [m] and velocities [m/s]); at most 1 mm, so that error control stays on");
        SensorBeta = calculated("sensor.beta", "N/m", "Linear sensor stiffness β = k2 + 2k3 − 2k3·l0/(l0 − λ0) (eq 12); β < 0 means bistable"), value = |s| s.beta();
        SensorGamma = calculated("sensor.gamma", "N/m3", "Cubic sensor stiffness γ = k3·l0/(l0 − λ0)³ (eq 12)"), value = |s| s.gamma();
        SensorLambda0Star = calculated("sensor.lambda0_star", "m", "Pre-compression for zero linear stiffness, λ0* = k2·l0/(k2 + 2k3)"), value = |s| s.lambda0_star();
        RoadZIn = input("road.z_in", "m", crate::MAX_STATE, "Road displacement input, used when road.source = 0. Co-Simulation: within a step z_in + ż·(t − t_step), ż from fmi2SetRealInputDerivatives or road.z_in_rate, else 0; Model Exchange: the value set, the road velocity 0");
        ActuatorFExt = input("actuator.f_ext", "N", MAX_INPUT_FORCE, "External actuator force added to g (+ on wheel or base, − on body)");
        BodyX = out("body.x", "m", "Absolute displacement of the body (plant 2) or platform M1 (plant 1)"), output = |o| o.body_x;
        BodyV = out("body.v", "m/s", "Absolute velocity of the body or platform"), output = |o| o.body_v;
        BodyA = out("body.a", "m/s2", "Absolute acceleration of the body or platform"), output = |o| o.body_a, feedthrough = [RoadZIn, ActuatorFExt];
        WheelX = out("wheel.x", "m", "Wheel displacement (plant 2); the base displacement z (plant 1)"), output = |o| o.wheel_x, feedthrough = [RoadZIn];
        SensorX = out("sensor.x", "m", "Absolute displacement of the sensor mass"), output = |o| o.sensor_x;
        SensorU = out("sensor.u", "m", "Sensor displacement relative to its frame, u = x_sensor − x_body"), output = |o| o.sensor_u;
        SensorF = out("sensor.F", "N", "Measured force in the vertical spring, F = k2·u (eq 6)"), output = |o| o.sensor_f;
        SensorXEst = out("sensor.x_est", "m", "Sensor's estimate of the body displacement, −F/k2 = −u"), output = |o| o.sensor_x_est;
        SensorError = out("sensor.error", "m", "Estimation error sensor.x_est − body.x"), output = |o| o.sensor_error;
        ActuatorG = out("actuator.g", "N", "Total actuator force α·y + δ·ẏ + f_ext, y = x_body − x_sensor (+ on wheel or base, − on body)"), output = |o| o.actuator_g, feedthrough = [ActuatorFExt];
        SuspensionTravel = out("suspension.travel", "m", "x_body − x_wheel (plant 2); x_platform − z (plant 1)"), output = |o| o.suspension_travel, feedthrough = [RoadZIn];
        TyreDeflection = out("tyre.deflection", "m", "x_wheel − z (plant 2); 0 (plant 1)"), output = |o| o.tyre_deflection, feedthrough = [RoadZIn];
        RoadZ = out("road.z", "m", "Road (base) displacement z"), output = |o| o.road_z, feedthrough = [RoadZIn];
        Delta = tunable("controller.delta", "N.s/m", 0.0, "Feedback gain δ on the rate ẏ of the sensor signal y = x_body − x_sensor: g = α·y + δ·ẏ + f_ext; δ > 0 is a sky-hook damper, δ = 0 the paper's controller. Tunable between steps");
        SolverMaxSteps = int("solver.max_steps", 1_000_000, 1, 100_000_000, "Work budget of one fmi2DoStep: the largest number of internal integrator steps (six right-hand-side evaluations each); beyond it the step returns fmi2Discard and the FMU stays at the step's start");
        RoadZInRate = int("road.z_in_rate", 0, 0, 1, "Rate of road.z_in within a step when the importer gives no derivative (fmi2SetRealInputDerivatives): 0 = none, the road is held and its velocity is 0; 1 = estimated from the last two communication points (z and ż extrapolated linearly)");
        StateXWheel = state("state.x_wheel", "m", 0, "Continuous state: wheel displacement (plant 2; 0 in plant 1)");
        StateVWheel = state("state.v_wheel", "m/s", 1, "Continuous state: wheel velocity (plant 2; 0 in plant 1)");
        StateXBody = state("state.x_body", "m", 2, "Continuous state: body (platform) displacement");
        StateVBody = state("state.v_body", "m/s", 3, "Continuous state: body (platform) velocity");
        StateXSensor = state("state.x_sensor", "m", 4, "Continuous state: sensor-mass displacement (absolute)");
        StateVSensor = state("state.v_sensor", "m/s", 5, "Continuous state: sensor-mass velocity (absolute)");
        DerXWheel = derivative("der(state.x_wheel)", "m/s", 0, "Time derivative of state.x_wheel");
        DerVWheel = derivative("der(state.v_wheel)", "m/s2", 1, "Time derivative of state.v_wheel");
        DerXBody = derivative("der(state.x_body)", "m/s", 2, "Time derivative of state.x_body");
        DerVBody = derivative("der(state.v_body)", "m/s2", 3, "Time derivative of state.v_body");
        DerXSensor = derivative("der(state.x_sensor)", "m/s", 4, "Time derivative of state.x_sensor");
        DerVSensor = derivative("der(state.v_sensor)", "m/s2", 5, "Time derivative of state.v_sensor");
    },
    // Variables added after the first `appended` plant: after its rows, so that none moves.
    {}
);

use Var::*;

/// The variable with value reference `vr`, if any.
pub fn lookup(vr: u32) -> Option<&'static Variable> {
    VARIABLES.get(vr as usize)
}

/// The local variable for state entry `i` (`Local::State`) or its derivative.
pub fn local_variable(local: Local) -> Option<&'static Variable> {
    VARIABLES
        .iter()
        .find(|v| v.causality == Causality::Local(local))
}

/// The variable named `name`, if any.
pub fn by_name(name: &str) -> Option<&'static Variable> {
    VARIABLES.iter().find(|v| v.name == name)
}

/// Stored values of all Real and Integer variables, indexed by value reference (entries of the
/// other type are unused).
#[derive(Clone, Debug, PartialEq)]
pub struct Values {
    /// Real values.
    pub real: Vec<f64>,
    /// Integer values.
    pub int: Vec<i32>,
}

impl Default for Values {
    /// The start values.
    fn default() -> Self {
        let mut v = Values {
            real: vec![0.0; VARIABLES.len()],
            int: vec![0; VARIABLES.len()],
        };
        for var in &VARIABLES {
            match var.kind {
                Kind::Real { start, .. } => v.real[var.vr() as usize] = start.unwrap_or(0.0),
                Kind::Integer { start, .. } => v.int[var.vr() as usize] = start,
            }
        }
        v
    }
}

impl Values {
    /// A Real value.
    pub fn r(&self, id: Var) -> f64 {
        self.real[id as usize]
    }

    /// An Integer value.
    pub fn i(&self, id: Var) -> i32 {
        self.int[id as usize]
    }

    /// The sensor spring described by the stored values.
    pub fn spring(&self) -> QzsSpring {
        QzsSpring {
            k2: self.r(SensorK2),
            k3: self.r(SensorK3),
            l0: self.r(SensorL0),
            lambda0: self.r(SensorLambda0),
            law: ForceLaw::from_code(self.i(SensorForceLaw)).unwrap_or(ForceLaw::Exact),
        }
    }

    /// A calculated parameter's value.
    pub fn calculated(&self, id: Var) -> Option<f64> {
        calculated_value(&self.spring(), id)
    }
}

/// `Ok` if parameter `a` is smaller than parameter `b`, else the error naming both.
fn smaller(v: &Values, a: Var, b: Var, reason: Option<&'static str>) -> Result<(), ParamError> {
    let (value, other_value) = (v.r(a), v.r(b));
    if value < other_value {
        return Ok(());
    }
    let problem = Problem::NotSmallerThan {
        value,
        other: b,
        other_value,
        reason,
    };
    Err(ParamError { var: a, problem })
}

/// The road excitation selected by `road.source`, with its band-edge conditions.
fn road(v: &Values) -> Result<RoadSource, ParamError> {
    let seed = v.i(RoadSeed) as u64;
    let components = v.i(RandomComponents) as usize;
    let cosines = match v.i(RoadSourceCode) {
        0 => return Ok(RoadSource::Input),
        1 => CosineSum::harmonic(v.r(RoadZ0), v.r(RoadOmega)),
        2 => {
            let amps = [v.r(MsAmp1), v.r(MsAmp2), v.r(MsAmp3), v.r(MsAmp4)];
            let omegas = [v.r(MsOmega1), v.r(MsOmega2), v.r(MsOmega3), v.r(MsOmega4)];
            let phases = [v.r(MsPhase1), v.r(MsPhase2), v.r(MsPhase3), v.r(MsPhase4)];
            CosineSum::multisine(&multisine_terms(&amps, &omegas, &phases))
        }
        3 => {
            smaller(v, RandomOmegaMin, RandomOmegaMax, None)?;
            let (lo, hi) = (v.r(RandomOmegaMin), v.r(RandomOmegaMax));
            let sum = CosineSum::band_limited_random(v.r(RandomRms), lo, hi, components, seed);
            return Ok(RoadSource::Gridded(Box::new(GriddedSum::new(sum))));
        }
        _ => {
            smaller(v, IsoNMin, IsoNMax, None)?;
            let (lo, hi) = (v.r(IsoNMin), v.r(IsoNMax));
            let sum = CosineSum::iso8608(v.i(IsoClass), v.r(IsoSpeed), lo, hi, components, seed);
            return Ok(RoadSource::Gridded(Box::new(GriddedSum::new(sum))));
        }
    };
    Ok(RoadSource::Cosines(cosines))
}

/// Every plant's parameters, by plant (in the order of their codes).
pub fn plant_parameters() -> Vec<&'static [Var]> {
    PlantKind::ALL
        .iter()
        .map(|&kind| plants!(plant_list, (kind), PARAMETERS))
        .collect()
}

/// What the parameters of plant `kind` are (see [`PlantFromValues::ROLES`]).
pub fn plant_roles(kind: PlantKind) -> &'static [(Var, ParameterRole)] {
    plants!(plant_list, (kind), ROLES)
}

/// Builds the model's parameters from stored values, checking every range and the
/// cross-parameter conditions. The error names the variable.
pub fn parameters(v: &Values) -> Result<Parameters, ParamError> {
    for var in &VARIABLES {
        if var.causality != Causality::Parameter {
            continue;
        }
        match var.kind {
            Kind::Real { .. } => var.check_real(v.r(var.id))?,
            Kind::Integer { .. } => var.check_integer(v.i(var.id))?,
        }
    }
    let Some(kind) = PlantKind::from_code(v.i(Plant)) else {
        // The range check above admits only the codes of the plants.
        return Err(ParamError {
            var: Plant,
            problem: Problem::IntegerOutOfRange {
                value: v.i(Plant),
                min: 1,
                max: PlantKind::ALL.len() as i32,
            },
        });
    };
    let plant = plants!(plant_from_values, (kind), (v));
    let road = road(v)?;
    smaller(
        v,
        SensorLambda0,
        SensorL0,
        Some("the horizontal springs cannot be compressed beyond their free length"),
    )?;
    let p = Parameters {
        plant,
        sensor: Sensor {
            mass: v.r(SensorM),
            spring: v.spring(),
            c_rel: v.r(SensorCRel),
            c_abs: v.r(SensorCAbs),
        },
        feedback: Feedback {
            alpha: v.r(Alpha),
            delta: v.r(Delta),
        },
        road,
        // All six given; the simulation keeps the entries of the plant's own dofs.
        initial_state: [
            v.r(WheelX0),
            v.r(WheelV0),
            v.r(BodyX0),
            v.r(BodyV0),
            v.r(SensorX0),
            v.r(SensorV0),
        ],
        tolerances: Tolerances {
            rtol: v.r(SolverRtol),
            atol: v.r(SolverAtol),
            max_steps: v.i(SolverMaxSteps) as usize,
        },
    };
    check_derived(v, &p)?;
    check_initial_state(v, &p)?;
    Ok(p)
}

/// The state the simulation starts from (the plant's own coordinates, e.g. the sensor's
/// relative displacement) within [`crate::MAX_STATE`], as every state after a step and every
/// serialised state must be, and the accelerations and outputs there finite (the road at rest).
/// The error names the initial condition of largest magnitude.
fn check_initial_state(v: &Values, p: &Parameters) -> Result<(), ParamError> {
    let conditions = [WheelX0, WheelV0, BodyX0, BodyV0, SensorX0, SensorV0];
    let largest = conditions
        .into_iter()
        .max_by(|a, b| v.r(*a).abs().total_cmp(&v.r(*b).abs()))
        .unwrap_or(BodyX0);
    let err = |what: &'static str, derived: f64| ParamError {
        var: largest,
        problem: Problem::Derived {
            value: v.r(largest),
            what,
            derived,
        },
    };
    let x = p.host().restrict(&p.initial_state);
    if let Some(&e) = x.iter().find(|e| e.is_nan() || e.abs() > crate::MAX_STATE) {
        return Err(err(
            "an initial state entry beyond the bound 1e6 (m or m/s)",
            e,
        ));
    }
    let rest = Forcing {
        z: 0.0,
        zdot: 0.0,
        f_ext: 0.0,
    };
    if let Some(&a) = p.derivatives(&x, &rest).iter().find(|a| !a.is_finite()) {
        return Err(err(
            "a state derivative at the initial state that is not finite",
            a,
        ));
    }
    let outputs = p.outputs(&x, &rest);
    let bad = VARIABLES
        .iter()
        .filter_map(|var| output_value(&outputs, var.id))
        .find(|y| !y.is_finite());
    if let Some(y) = bad {
        return Err(err("an output at the initial state that is not finite", y));
    }
    Ok(())
}

/// Largest acceleration [m/s²] the model may give at a 1 mm, 1 mm/s probe state: natural
/// frequencies up to about 10⁶ rad/s.
pub const MAX_PROBE_ACCELERATION: f64 = 1e9;

/// Largest excitation frequency [rad/s] of a road.
pub const MAX_ROAD_OMEGA: f64 = 1e6;

/// Quantities derived from several parameters, which a range per parameter cannot catch: the
/// spring's β and γ finite, the accelerations at a small probe state finite and bounded, the
/// road's frequencies bounded. The error names the parameter most likely at fault.
fn check_derived(v: &Values, p: &Parameters) -> Result<(), ParamError> {
    let err = |var: Var, what: &'static str, derived: f64| ParamError {
        var,
        problem: Problem::Derived {
            value: v.r(var),
            what,
            derived,
        },
    };
    let spring = p.sensor.spring;
    for (d, what) in [(spring.beta(), "β [N/m]"), (spring.gamma(), "γ [N/m³]")] {
        if !d.is_finite() {
            let var = if v.r(SensorK3).abs() > 1e12 {
                SensorK3
            } else {
                SensorL0
            };
            return Err(err(var, what, d));
        }
    }
    if let Some(c) = p.road.cosines() {
        if let Some(w) = c.terms.iter().map(|t| t.omega.abs()).reduce(f64::max) {
            if w.is_nan() || w > MAX_ROAD_OMEGA {
                let var = if v.i(RoadSourceCode) == 1 {
                    RoadOmega
                } else {
                    RandomOmegaMax
                };
                return Err(err(var, "a road frequency above 1e6 rad/s", w));
            }
        }
    }
    // Every dof displaced and moving differently, so that every spring and damper is loaded.
    let probe: State<f64> = [1e-3, -2e-3, 3e-3, 1e-3, -1e-3, 2e-3];
    let zero = Forcing {
        z: 0.0,
        zdot: 0.0,
        f_ext: 0.0,
    };
    let d = p.derivatives(&p.host().restrict(&probe), &zero);
    // The first acceleration that is not finite or beyond the bound.
    let bad = |a: &f64| a.is_nan() || *a > MAX_PROBE_ACCELERATION;
    if let Some(a) = d.iter().map(|a| a.abs()).find(bad) {
        return Err(err(
            heaviest_suspect(v, p),
            "an acceleration at 1 mm and 1 mm/s above 1e9 m/s²",
            a,
        ));
    }
    // The linearisation at rest (the unstable-loop warning reads its eigenvalues).
    let jacobian = p.jacobian_at_rest();
    if let Some(&j) = jacobian.iter().find(|j| !j.is_finite()) {
        let slope = spring.force(num_dual::Dual64::new(0.0, 1.0)).eps;
        let var = if slope.is_finite() {
            heaviest_suspect(v, p)
        } else {
            SensorL0
        };
        return Err(err(
            var,
            "a stiffness at rest (the Jacobian at x = 0) that is not finite",
            j,
        ));
    }
    Ok(())
}

/// The mass or stiffness most likely behind an absurd acceleration: the smallest mass or the
/// largest stiffness relative to its default.
fn heaviest_suspect(v: &Values, p: &Parameters) -> Var {
    let roles = plant_roles(p.plant.kind());
    let of = |role: ParameterRole| roles.iter().filter(move |s| s.1 == role).map(|s| s.0);
    let masses: Vec<Var> = of(ParameterRole::Mass).chain([SensorM]).collect();
    let stiff: Vec<Var> = of(ParameterRole::Stiffness)
        .chain([SensorK2, SensorK3, Alpha, Delta])
        .collect();
    let ratio = |var: Var| {
        let d = VARIABLES[var as usize]
            .start_real()
            .unwrap_or(1.0)
            .abs()
            .max(1.0);
        v.r(var).abs() / d
    };
    let small = masses
        .iter()
        .copied()
        .min_by(|a, b| ratio(*a).total_cmp(&ratio(*b)));
    let large = stiff
        .iter()
        .copied()
        .max_by(|a, b| ratio(*a).total_cmp(&ratio(*b)));
    match (small, large) {
        (Some(m), Some(k)) if 1.0 / ratio(m).max(1e-300) >= ratio(k) => m,
        (_, Some(k)) => k,
        (Some(m), None) => m,
        _ => SensorM,
    }
}

/// A GUID that changes whenever the variable table changes: an FNV-1a hash of every entry and
/// the crate version, formatted as a UUID. The binary checks it at `fmi2Instantiate` and the
/// XML generator writes it.
pub fn guid() -> String {
    let mut h: u128 = 0x6c62272e07bb014262b821756295c58d;
    let prime: u128 = 0x0000000001000000000000000000013B;
    let mut feed = |s: &str| {
        for b in s.bytes().chain(std::iter::once(0xff)) {
            h ^= b as u128;
            h = h.wrapping_mul(prime);
        }
    };
    feed(env!("CARGO_PKG_VERSION"));
    for v in &VARIABLES {
        feed(&format!("{:?}", v));
    }
    let x = h.to_be_bytes();
    format!(
        "{{{:02x}{:02x}{:02x}{:02x}-{:02x}{:02x}-{:02x}{:02x}-{:02x}{:02x}-{:02x}{:02x}{:02x}{:02x}{:02x}{:02x}}}",
        x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8], x[9], x[10], x[11], x[12], x[13], x[14], x[15]
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_references_are_table_positions_and_names_unique() {
        for (i, v) in VARIABLES.iter().enumerate() {
            assert_eq!(v.vr() as usize, i, "{} is out of place", v.name);
            assert_eq!(
                VARIABLES.iter().filter(|w| w.name == v.name).count(),
                1,
                "{} twice",
                v.name
            );
            assert!(!v.description.is_empty());
        }
    }

    #[test]
    fn plant_parameters_are_fixed_real_parameters_with_a_start() {
        // A plant struct reads its rows as Reals (`Values::r`) once, when it is built: an
        // Integer, tunable, calculated or input row would silently read 0 or ignore changes.
        let lists = plant_parameters();
        assert_eq!(lists.len(), PlantKind::ALL.len());
        for var in lists.into_iter().flatten() {
            let v = &VARIABLES[*var as usize];
            assert_eq!(v.causality, Causality::Parameter, "{}", v.name);
            assert_eq!(v.variability, Variability::Fixed, "{}", v.name);
            assert!(
                v.start_real().is_some(),
                "{} is not a Real with a start",
                v.name
            );
        }
    }

    #[test]
    fn defaults_are_valid_and_the_paper_quarter_car() {
        let p = parameters(&Values::default()).unwrap();
        let Host::QuarterCar(q) = &p.plant else {
            panic!("the default plant is not the quarter car: {:?}", p.plant)
        };
        assert_eq!(q.tyre_k, 101.1e3);
        assert!(p.sensor.spring.beta().abs() < 1e-12);
        for var in &VARIABLES {
            if let Kind::Real { start: Some(s), .. } = var.kind {
                assert!(var.check_real(s).is_ok(), "{}", var.name);
            }
        }
    }

    #[test]
    fn errors_name_the_parameter() {
        let mut v = Values::default();
        v.real[SensorM as usize] = 0.0;
        assert!(parameters(&v).unwrap_err().to_string().contains("sensor.m"));
        let mut v = Values::default();
        v.real[SensorLambda0 as usize] = 0.7;
        assert!(parameters(&v)
            .unwrap_err()
            .to_string()
            .contains("sensor.lambda0"));
        let mut v = Values::default();
        v.int[RoadSourceCode as usize] = 3;
        v.real[RandomOmegaMin as usize] = 70.0;
        assert!(parameters(&v)
            .unwrap_err()
            .to_string()
            .contains("road.random.omega_min"));
        let mut v = Values::default();
        v.real[TyreC as usize] = -1.0;
        assert!(parameters(&v).unwrap_err().to_string().contains("tyre.c"));
    }

    #[test]
    fn the_initial_state_is_checked_where_the_simulation_starts() {
        // The initial conditions' ranges keep every state entry of today's plants within the
        // bound; the check covers the state a plant builds from them (its own coordinates).
        let v = Values::default();
        let mut p = parameters(&v).expect("the defaults are valid");
        assert!(check_initial_state(&v, &p).is_ok());
        p.initial_state[2] = 2e6;
        let e = check_initial_state(&v, &p).unwrap_err().to_string();
        assert!(e.contains("beyond the bound"), "{e}");
        p.initial_state[2] = f64::NAN;
        let e = check_initial_state(&v, &p).unwrap_err().to_string();
        assert!(
            e.contains("beyond the bound"),
            "NaN is out of bounds too: {e}"
        );
        // At the bounds' edges (the sensor 2·10⁶ m from the body) the model stays finite.
        let mut v = Values::default();
        v.real[BodyX0 as usize] = crate::MAX_STATE;
        v.real[SensorX0 as usize] = -crate::MAX_STATE;
        v.real[BodyV0 as usize] = crate::MAX_STATE;
        assert!(parameters(&v).is_ok());
        v.real[BodyX0 as usize] = 1.0001 * crate::MAX_STATE;
        assert!(parameters(&v).unwrap_err().to_string().contains("body.x0"));
    }

    /// The error of `parameters` after setting the given Real and Integer values.
    fn error_with(reals: &[(Var, f64)], ints: &[(Var, i32)]) -> ParamError {
        let mut v = Values::default();
        for &(id, x) in reals {
            v.real[id as usize] = x;
        }
        for &(id, k) in ints {
            v.int[id as usize] = k;
        }
        parameters(&v).unwrap_err()
    }

    #[test]
    fn typed_errors_carry_the_variable_and_keep_their_messages() {
        let e = error_with(&[(SensorM, -2.0)], &[]);
        assert_eq!(e.var, SensorM);
        assert_eq!(
            e.problem,
            Problem::BelowMin {
                value: -2.0,
                min: POSITIVE_FLOOR,
                exclusive: false
            }
        );
        assert_eq!(
            e.to_string(),
            "sensor.m = -2 kg is out of range: it must be ≥ 1e-6 kg"
        );
        let e = error_with(&[(TyreC, -1.0)], &[]);
        assert_eq!(e.var, TyreC);
        assert_eq!(
            e.to_string(),
            "tyre.c = -1 N.s/m is out of range: it must be ≥ 0 N.s/m"
        );
        let e = error_with(&[(SolverRtol, 0.5)], &[]);
        assert_eq!(e.var, SolverRtol);
        assert_eq!(
            e.to_string(),
            "solver.rtol = 0.5 is out of range: it must be ≤ 0.1"
        );
        let e = error_with(&[(BodyX0, f64::NAN)], &[]);
        assert_eq!(
            (e.var, e.to_string()),
            (BodyX0, "body.x0 = NaN is not a finite number".into())
        );
        let e = error_with(&[], &[(RoadSourceCode, 7)]);
        assert_eq!(e.var, RoadSourceCode);
        assert_eq!(
            e.to_string(),
            "road.source = 7 is out of range: it must be in [0, 4]"
        );
        let e = error_with(&[(SensorLambda0, 0.55)], &[]);
        assert_eq!(e.var, SensorLambda0);
        assert!(matches!(
            e.problem,
            Problem::NotSmallerThan {
                other: SensorL0,
                ..
            }
        ));
        assert_eq!(
            e.to_string(),
            "sensor.lambda0 = 0.55 m must be smaller than sensor.l0 = 0.5 m (the horizontal springs cannot be compressed beyond their free length)"
        );
        let e = error_with(&[(RandomOmegaMin, 70.0)], &[(RoadSourceCode, 3)]);
        assert_eq!(e.var, RandomOmegaMin);
        assert_eq!(
            e.to_string(),
            "road.random.omega_min = 70 rad/s must be smaller than road.random.omega_max = 65 rad/s"
        );
        let e = error_with(&[(IsoNMax, 0.01)], &[(RoadSourceCode, 4)]);
        assert_eq!(e.var, IsoNMin);
        assert!(matches!(
            e.problem,
            Problem::NotSmallerThan { other: IsoNMax, .. }
        ));
        assert_eq!(
            e.to_string(),
            "road.iso.n_min = 0.011 1/m must be smaller than road.iso.n_max = 0.01 1/m"
        );
        let std_error: Box<dyn std::error::Error> = Box::new(e);
        assert!(std_error.to_string().starts_with("road.iso.n_min"));
    }

    #[test]
    fn outputs_and_calculated_parameters_have_values() {
        let sim = crate::Simulation::new(parameters(&Values::default()).unwrap(), 0.0);
        let outputs = sim.outputs();
        let v = Values::default();
        for var in &VARIABLES {
            let is_output = var.causality == Causality::Output;
            assert_eq!(
                output_value(&outputs, var.id).is_some(),
                is_output,
                "{}",
                var.name
            );
            let is_calculated = var.causality == Causality::CalculatedParameter;
            assert_eq!(
                v.calculated(var.id).is_some(),
                is_calculated,
                "{}",
                var.name
            );
            assert!(
                is_output || output_dependencies(var.id).is_empty(),
                "{}",
                var.name
            );
        }
        assert_eq!(output_value(&outputs, SensorU), Some(outputs.sensor_u));
        assert_eq!(output_dependencies(BodyA), &[RoadZIn, ActuatorFExt]);
    }

    #[test]
    fn guid_is_stable_and_well_formed() {
        let g = guid();
        assert_eq!(g, guid());
        assert_eq!(g.len(), 38);
        assert!(g.starts_with('{') && g.ends_with('}'));
    }
}
