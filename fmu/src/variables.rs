//! The variable table: every FMU variable defined once, with its value reference, name, type,
//! causality, variability, unit, start value, range and description.
//!
//! The FMI layer ([`crate::fmi2`]) dispatches get/set through it and the `modelDescription.xml`
//! generator (crate `qzs-model-description`) writes ModelVariables, ModelStructure and
//! UnitDefinitions from it. Value references are the discriminants of [`Var`]: stable, and only
//! ever appended to. This module also binds the table to the model: [`parameters`] builds the
//! model's [`Parameters`] from stored values, [`output_value`] picks one output from [`Outputs`].

use crate::model::excitation::CosineSum;
use crate::model::integrator::Tolerances;
use crate::model::platform::Platform;
use crate::model::quarter_car::QuarterCar;
use crate::model::sensor::Sensor;
use crate::model::spring::{ForceLaw, QzsSpring};
use crate::model::{multisine_terms, Outputs, Parameters, PlantKind, RoadSource};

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
        unit: Option<&'static str>,
        start: Option<f64>,
        min: f64,
        max: f64,
        min_exclusive: bool,
    },
    /// `fmi2Integer` with an inclusive range.
    Integer { start: i32, min: i32, max: i32 },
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
    /// Value reference.
    pub fn vr(&self) -> u32 {
        self.id as u32
    }

    /// Whether the value lies in the variable's declared range; an error says why not.
    pub fn check_real(&self, v: f64) -> Result<(), String> {
        if !v.is_finite() {
            return Err(format!("{} = {v} is not a finite number", self.name));
        }
        if let Kind::Real {
            min,
            max,
            min_exclusive,
            unit,
            ..
        } = self.kind
        {
            let u = unit.map(|u| format!(" {u}")).unwrap_or_default();
            if (min_exclusive && v <= min) || v < min {
                let rel = if min_exclusive { ">" } else { "≥" };
                return Err(format!(
                    "{} = {v}{u} is out of range: it must be {rel} {min}{u}",
                    self.name
                ));
            }
            if v > max {
                return Err(format!(
                    "{} = {v}{u} is out of range: it must be ≤ {max}{u}",
                    self.name
                ));
            }
        }
        Ok(())
    }

    /// Whether the integer lies in the declared range; an error says why not.
    pub fn check_integer(&self, v: i32) -> Result<(), String> {
        if let Kind::Integer { min, max, .. } = self.kind {
            if v < min || v > max {
                return Err(format!(
                    "{} = {v} is out of range: it must be in [{min}, {max}]",
                    self.name
                ));
            }
        }
        Ok(())
    }
}

macro_rules! define_vars {
    ($($id:ident),* $(,)?) => {
        /// Every variable, by value reference (the discriminant).
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        #[repr(u32)]
        #[allow(missing_docs)]
        pub enum Var { $($id),* }
    };
}

define_vars!(
    Time,
    Plant,
    SensorForceLaw,
    RoadSourceCode,
    RoadSeed,
    RandomComponents,
    IsoClass,
    PlatformM,
    PlatformKLin,
    PlatformKCubic,
    PlatformC,
    WheelM,
    BodyM,
    TyreK,
    TyreC,
    SuspensionK,
    SuspensionC,
    SensorM,
    SensorK2,
    SensorK3,
    SensorL0,
    SensorLambda0,
    SensorCRel,
    SensorCAbs,
    Alpha,
    RoadZ0,
    RoadOmega,
    MsAmp1,
    MsAmp2,
    MsAmp3,
    MsAmp4,
    MsOmega1,
    MsOmega2,
    MsOmega3,
    MsOmega4,
    MsPhase1,
    MsPhase2,
    MsPhase3,
    MsPhase4,
    RandomRms,
    RandomOmegaMin,
    RandomOmegaMax,
    IsoSpeed,
    IsoNMin,
    IsoNMax,
    WheelX0,
    WheelV0,
    BodyX0,
    BodyV0,
    SensorX0,
    SensorV0,
    SolverRtol,
    SolverAtol,
    SensorBeta,
    SensorGamma,
    SensorLambda0Star,
    RoadZIn,
    ActuatorFExt,
    BodyX,
    BodyV,
    BodyA,
    WheelX,
    SensorX,
    SensorU,
    SensorF,
    SensorXEst,
    SensorError,
    ActuatorG,
    SuspensionTravel,
    TyreDeflection,
    RoadZ,
);

const INF: f64 = f64::INFINITY;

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
        kind: Kind::Integer { start, min, max },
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

const fn positive(
    id: Var,
    name: &'static str,
    unit: &'static str,
    start: f64,
    description: &'static str,
) -> Variable {
    par(id, name, unit, start, 0.0, true, description)
}

const fn non_negative(
    id: Var,
    name: &'static str,
    unit: &'static str,
    start: f64,
    description: &'static str,
) -> Variable {
    par(id, name, unit, start, 0.0, false, description)
}

const fn any(
    id: Var,
    name: &'static str,
    unit: &'static str,
    start: f64,
    description: &'static str,
) -> Variable {
    par(id, name, unit, start, -INF, false, description)
}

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
        kind: Kind::Real {
            unit: Some(unit),
            start: None,
            min: -INF,
            max: INF,
            min_exclusive: false,
        },
        description,
    }
}

const fn input(
    id: Var,
    name: &'static str,
    unit: &'static str,
    description: &'static str,
) -> Variable {
    Variable {
        id,
        name,
        causality: Causality::Input,
        variability: Variability::Continuous,
        kind: Kind::Real {
            unit: Some(unit),
            start: Some(0.0),
            min: -INF,
            max: INF,
            min_exclusive: false,
        },
        description,
    }
}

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
        kind: Kind::Real {
            unit: Some(unit),
            start: None,
            min: -INF,
            max: INF,
            min_exclusive: false,
        },
        description,
    }
}

use Var::*;

/// The table, in value-reference order.
pub static VARIABLES: [Variable; 71] = [
    Variable {
        id: Time,
        name: "time",
        causality: Causality::Independent,
        variability: Variability::Continuous,
        kind: Kind::Real { unit: Some("s"), start: None, min: -INF, max: INF, min_exclusive: false },
        description: "Simulation time",
    },
    int(Plant, "plant", 2, 1, 2, "Host plant: 1 = 2-DOF platform (paper §III–IV), 2 = quarter car with sensor feedback (paper §VI)"),
    int(SensorForceLaw, "sensor.force_law", 1, 1, 2, "Sensor spring law: 1 = exact geometric (eq 11), 2 = cubic Taylor (eq 12)"),
    int(RoadSourceCode, "road.source", 1, 0, 4, "Road excitation: 0 = input road.z_in, 1 = harmonic z0·cos(ωt), 2 = multi-sine, 3 = band-limited random, 4 = ISO 8608 road"),
    int(RoadSeed, "road.seed", 1, 0, i32::MAX, "Seed of the random and ISO 8608 road signals (same seed, same signal)"),
    int(RandomComponents, "road.random.components", 256, 1, 20000, "Number of cosine components of the random and ISO 8608 road signals"),
    int(IsoClass, "road.iso.class", 3, 1, 8, "ISO 8608 road class: 1 = A (best) … 8 = H (worst)"),
    positive(PlatformM, "platform.M", "kg", 15.0, "Platform mass M1 (plant 1)"),
    non_negative(PlatformKLin, "platform.k_lin", "N/m", 5000.0, "Linear support stiffness k1l of the platform (plant 1)"),
    non_negative(PlatformKCubic, "platform.k_cubic", "N/m3", 1e5, "Cubic support stiffness k1n of the platform (plant 1)"),
    non_negative(PlatformC, "platform.c", "N.s/m", 2.0, "Support damping c1 of the platform (plant 1)"),
    positive(WheelM, "wheel.m", "kg", 100.0, "Wheel (unsprung) mass m1 (plant 2)"),
    positive(BodyM, "body.m", "kg", 1000.0, "Body (sprung) mass m2 (plant 2)"),
    positive(TyreK, "tyre.k", "N/m", 101.1e3, "Tyre stiffness K1 (plant 2)"),
    non_negative(TyreC, "tyre.c", "N.s/m", 20.0, "Tyre damping C1 (plant 2)"),
    positive(SuspensionK, "suspension.k", "N/m", 42.7e3, "Suspension stiffness K2 (plant 2)"),
    non_negative(SuspensionC, "suspension.c", "N.s/m", 1095.0, "Suspension damping C2 (plant 2)"),
    positive(SensorM, "sensor.m", "kg", 1.0, "Sensor mass (m3 in §VI; the paper's §IV uses M2 = 1.44)"),
    positive(SensorK2, "sensor.k2", "N/m", 300.0, "Vertical spring stiffness k2"),
    positive(SensorK3, "sensor.k3", "N/m", 100.0, "Stiffness k3 of each horizontal spring"),
    positive(SensorL0, "sensor.l0", "m", 0.5, "Free length l0 of the horizontal springs"),
    positive(SensorLambda0, "sensor.lambda0", "m", 0.3, "Pre-compression λ0 of the horizontal springs, 0 < λ0 < l0; λ0 > λ0* makes the sensor bistable"),
    non_negative(SensorCRel, "sensor.c_rel", "N.s/m", 2.0, "Sensor damping relative to its frame (C3 of §VI; a real device)"),
    non_negative(SensorCAbs, "sensor.c_abs", "N.s/m", 0.0, "Sensor damping to the inertial frame (c2 of §IV, eq 3; the paper's §IV uses 1)"),
    Variable {
        id: Alpha,
        name: "controller.alpha",
        causality: Causality::Parameter,
        variability: Variability::Tunable,
        kind: Kind::Real { unit: Some("N/m"), start: Some(0.0), min: -INF, max: INF, min_exclusive: false },
        description: "Feedback gain α of g = α·(x_body − x_sensor), +g on wheel, −g on body; α > 0 pushes the body toward its inertial position. Tunable between steps",
    },
    non_negative(RoadZ0, "road.z0", "m", 0.035, "Amplitude z0 of the harmonic road z0·cos(ωt)"),
    non_negative(RoadOmega, "road.omega", "rad/s", 6.0, "Angular frequency ω of the harmonic road"),
    non_negative(MsAmp1, "road.multisine.amplitude[1]", "m", 0.004, "Amplitude of multi-sine component 1"),
    non_negative(MsAmp2, "road.multisine.amplitude[2]", "m", 0.003, "Amplitude of multi-sine component 2"),
    non_negative(MsAmp3, "road.multisine.amplitude[3]", "m", 0.0, "Amplitude of multi-sine component 3"),
    non_negative(MsAmp4, "road.multisine.amplitude[4]", "m", 0.0, "Amplitude of multi-sine component 4"),
    non_negative(MsOmega1, "road.multisine.omega[1]", "rad/s", 15.0, "Angular frequency of multi-sine component 1"),
    non_negative(MsOmega2, "road.multisine.omega[2]", "rad/s", 38.0, "Angular frequency of multi-sine component 2"),
    non_negative(MsOmega3, "road.multisine.omega[3]", "rad/s", 0.0, "Angular frequency of multi-sine component 3"),
    non_negative(MsOmega4, "road.multisine.omega[4]", "rad/s", 0.0, "Angular frequency of multi-sine component 4"),
    any(MsPhase1, "road.multisine.phase[1]", "rad", 0.0, "Phase of multi-sine component 1"),
    any(MsPhase2, "road.multisine.phase[2]", "rad", 0.0, "Phase of multi-sine component 2"),
    any(MsPhase3, "road.multisine.phase[3]", "rad", 0.0, "Phase of multi-sine component 3"),
    any(MsPhase4, "road.multisine.phase[4]", "rad", 0.0, "Phase of multi-sine component 4"),
    non_negative(RandomRms, "road.random.rms", "m", 0.003, "RMS of the band-limited random road"),
    positive(RandomOmegaMin, "road.random.omega_min", "rad/s", 15.0, "Lower band edge of the random road"),
    positive(RandomOmegaMax, "road.random.omega_max", "rad/s", 65.0, "Upper band edge of the random road"),
    positive(IsoSpeed, "road.iso.speed", "m/s", 20.0, "Vehicle speed over the ISO 8608 road"),
    positive(IsoNMin, "road.iso.n_min", "1/m", 0.011, "Lowest spatial frequency of the ISO 8608 road [cycles/m]"),
    positive(IsoNMax, "road.iso.n_max", "1/m", 2.83, "Highest spatial frequency of the ISO 8608 road [cycles/m]"),
    any(WheelX0, "wheel.x0", "m", 0.0, "Initial wheel displacement (plant 2)"),
    any(WheelV0, "wheel.v0", "m/s", 0.0, "Initial wheel velocity (plant 2)"),
    any(BodyX0, "body.x0", "m", 0.0, "Initial body (platform) displacement"),
    any(BodyV0, "body.v0", "m/s", 0.0, "Initial body (platform) velocity"),
    any(SensorX0, "sensor.x0", "m", 0.0, "Initial sensor-mass displacement (absolute)"),
    any(SensorV0, "sensor.v0", "m/s", 0.0, "Initial sensor-mass velocity (absolute)"),
    Variable {
        id: SolverRtol,
        name: "solver.rtol",
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        kind: Kind::Real { unit: None, start: Some(1e-9), min: 1e-14, max: 0.1, min_exclusive: false },
        description: "Relative tolerance of the error-controlled Dormand–Prince 5(4) integrator",
    },
    positive(SolverAtol, "solver.atol", "m", 1e-12, "Absolute tolerance of the integrator (applies to displacements [m] and velocities [m/s])"),
    calculated(SensorBeta, "sensor.beta", "N/m", "Linear sensor stiffness β = k2 + 2k3 − 2k3·l0/(l0 − λ0) (eq 12); β < 0 means bistable"),
    calculated(SensorGamma, "sensor.gamma", "N/m3", "Cubic sensor stiffness γ = k3·l0/(l0 − λ0)³ (eq 12)"),
    calculated(SensorLambda0Star, "sensor.lambda0_star", "m", "Pre-compression for zero linear stiffness, λ0* = k2·l0/(k2 + 2k3)"),
    input(RoadZIn, "road.z_in", "m", "Road displacement input, used when road.source = 0 (interpolated with its first derivative)"),
    input(ActuatorFExt, "actuator.f_ext", "N", "External actuator force added to g (+ on wheel or base, − on body)"),
    out(BodyX, "body.x", "m", "Absolute displacement of the body (plant 2) or platform M1 (plant 1)"),
    out(BodyV, "body.v", "m/s", "Absolute velocity of the body or platform"),
    out(BodyA, "body.a", "m/s2", "Absolute acceleration of the body or platform"),
    out(WheelX, "wheel.x", "m", "Wheel displacement (plant 2); the base displacement z (plant 1)"),
    out(SensorX, "sensor.x", "m", "Absolute displacement of the sensor mass"),
    out(SensorU, "sensor.u", "m", "Sensor displacement relative to its frame, u = x_sensor − x_body"),
    out(SensorF, "sensor.F", "N", "Measured force in the vertical spring, F = k2·u (eq 6)"),
    out(SensorXEst, "sensor.x_est", "m", "Sensor's estimate of the body displacement, −F/k2 = −u"),
    out(SensorError, "sensor.error", "m", "Estimation error sensor.x_est − body.x"),
    out(ActuatorG, "actuator.g", "N", "Total actuator force α·(x_body − x_sensor) + f_ext (+ on wheel or base, − on body)"),
    out(SuspensionTravel, "suspension.travel", "m", "x_body − x_wheel (plant 2); x_platform − z (plant 1)"),
    out(TyreDeflection, "tyre.deflection", "m", "x_wheel − z (plant 2); 0 (plant 1)"),
    out(RoadZ, "road.z", "m", "Road (base) displacement z"),
];

/// The variable with value reference `vr`, if any.
pub fn lookup(vr: u32) -> Option<&'static Variable> {
    VARIABLES.get(vr as usize)
}

/// The variable named `name`, if any.
pub fn by_name(name: &str) -> Option<&'static Variable> {
    VARIABLES.iter().find(|v| v.name == name)
}

/// Inputs an output depends on directly (direct feedthrough), for ModelStructure.
pub fn output_dependencies(id: Var) -> &'static [Var] {
    match id {
        RoadZ | WheelX | SuspensionTravel | TyreDeflection => &[RoadZIn],
        BodyA => &[RoadZIn, ActuatorFExt],
        ActuatorG => &[ActuatorFExt],
        _ => &[],
    }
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
        let s = self.spring();
        match id {
            SensorBeta => Some(s.beta()),
            SensorGamma => Some(s.gamma()),
            SensorLambda0Star => Some(s.lambda0_star()),
            _ => None,
        }
    }
}

/// Builds the model's parameters from stored values, checking every range and the
/// cross-parameter conditions. Errors name the variable.
pub fn parameters(v: &Values) -> Result<Parameters, String> {
    for var in &VARIABLES {
        if var.causality != Causality::Parameter {
            continue;
        }
        match var.kind {
            Kind::Real { .. } => var.check_real(v.r(var.id))?,
            Kind::Integer { .. } => var.check_integer(v.i(var.id))?,
        }
    }
    let plant = if v.i(Plant) == 1 {
        PlantKind::Platform
    } else {
        PlantKind::QuarterCar
    };
    let seed = v.i(RoadSeed) as u64;
    let components = v.i(RandomComponents) as usize;
    let road = match v.i(RoadSourceCode) {
        0 => RoadSource::Input,
        1 => RoadSource::Cosines(CosineSum::harmonic(v.r(RoadZ0), v.r(RoadOmega))),
        2 => {
            let amps = [v.r(MsAmp1), v.r(MsAmp2), v.r(MsAmp3), v.r(MsAmp4)];
            let omegas = [v.r(MsOmega1), v.r(MsOmega2), v.r(MsOmega3), v.r(MsOmega4)];
            let phases = [v.r(MsPhase1), v.r(MsPhase2), v.r(MsPhase3), v.r(MsPhase4)];
            RoadSource::Cosines(CosineSum::multisine(&multisine_terms(
                &amps, &omegas, &phases,
            )))
        }
        3 => {
            let (lo, hi) = (v.r(RandomOmegaMin), v.r(RandomOmegaMax));
            if lo >= hi {
                return Err(format!("road.random.omega_min = {lo} rad/s must be smaller than road.random.omega_max = {hi} rad/s"));
            }
            RoadSource::Cosines(CosineSum::band_limited_random(
                v.r(RandomRms),
                lo,
                hi,
                components,
                seed,
            ))
        }
        _ => {
            let (lo, hi) = (v.r(IsoNMin), v.r(IsoNMax));
            if lo >= hi {
                return Err(format!(
                    "road.iso.n_min = {lo} 1/m must be smaller than road.iso.n_max = {hi} 1/m"
                ));
            }
            RoadSource::Cosines(CosineSum::iso8608(
                v.i(IsoClass),
                v.r(IsoSpeed),
                lo,
                hi,
                components,
                seed,
            ))
        }
    };
    let p = Parameters {
        plant,
        platform: Platform {
            mass: v.r(PlatformM),
            k_lin: v.r(PlatformKLin),
            k_cubic: v.r(PlatformKCubic),
            c: v.r(PlatformC),
        },
        quarter_car: QuarterCar {
            wheel_mass: v.r(WheelM),
            body_mass: v.r(BodyM),
            tyre_k: v.r(TyreK),
            tyre_c: v.r(TyreC),
            suspension_k: v.r(SuspensionK),
            suspension_c: v.r(SuspensionC),
        },
        sensor: Sensor {
            mass: v.r(SensorM),
            spring: v.spring(),
            c_rel: v.r(SensorCRel),
            c_abs: v.r(SensorCAbs),
        },
        alpha: v.r(Alpha),
        road,
        initial_state: [
            if plant == PlantKind::QuarterCar {
                v.r(WheelX0)
            } else {
                0.0
            },
            if plant == PlantKind::QuarterCar {
                v.r(WheelV0)
            } else {
                0.0
            },
            v.r(BodyX0),
            v.r(BodyV0),
            v.r(SensorX0),
            v.r(SensorV0),
        ],
        tolerances: Tolerances {
            rtol: v.r(SolverRtol),
            atol: v.r(SolverAtol),
        },
    };
    p.check()?;
    Ok(p)
}

/// The value of output `id` in `o`, or `None` if `id` is not an output.
pub fn output_value(o: &Outputs<f64>, id: Var) -> Option<f64> {
    Some(match id {
        BodyX => o.body_x,
        BodyV => o.body_v,
        BodyA => o.body_a,
        WheelX => o.wheel_x,
        SensorX => o.sensor_x,
        SensorU => o.sensor_u,
        SensorF => o.sensor_f,
        SensorXEst => o.sensor_x_est,
        SensorError => o.sensor_error,
        ActuatorG => o.actuator_g,
        SuspensionTravel => o.suspension_travel,
        TyreDeflection => o.tyre_deflection,
        RoadZ => o.road_z,
        _ => return None,
    })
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
    fn defaults_are_valid_and_the_paper_quarter_car() {
        let p = parameters(&Values::default()).unwrap();
        assert_eq!(p.plant, PlantKind::QuarterCar);
        assert_eq!(p.quarter_car.tyre_k, 101.1e3);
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
        assert!(parameters(&v).unwrap_err().contains("sensor.m"));
        let mut v = Values::default();
        v.real[SensorLambda0 as usize] = 0.7;
        assert!(parameters(&v).unwrap_err().contains("sensor.lambda0"));
        let mut v = Values::default();
        v.int[RoadSourceCode as usize] = 3;
        v.real[RandomOmegaMin as usize] = 70.0;
        assert!(parameters(&v)
            .unwrap_err()
            .contains("road.random.omega_min"));
        let mut v = Values::default();
        v.real[TyreC as usize] = -1.0;
        assert!(parameters(&v).unwrap_err().contains("tyre.c"));
    }

    #[test]
    fn guid_is_stable_and_well_formed() {
        let g = guid();
        assert_eq!(g, guid());
        assert_eq!(g.len(), 38);
        assert!(g.starts_with('{') && g.ends_with('}'));
    }
}
