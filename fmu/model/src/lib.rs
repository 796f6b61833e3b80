//! # qzs-model
//!
//! The quasi-zero-stiffness (QZS) vibration sensor of Zhao et al. (IEEE TIE 2014) and its host
//! plants: the physics, pure safe Rust, no FFI. Parameters, the plants, the road
//! excitations, the integrator and the outputs the FMU reports, and [`variables`], the variable
//! table that the FMI layer (the `qzs-fmu` crate) and the XML generator both read.
//!
//! Each plant is one file: [`platform`] (paper §III–IV) and [`quarter_car`] (paper §VI), each
//! declaring its parameters (struct fields and FMU variables at once) and implementing
//! [`plant::Plant`]; `plants!` below is the one place that lists the plants, and [`host`],
//! the `plant` enumeration and the variable table are generated from that list;
//! [`Parameters::plant`] holds the one a parameter set names (built by
//! [`variables::parameters`]). The sensor is in [`sensor`], its spring law in [`spring`]. All
//! quantities are SI.

#![forbid(unsafe_code)]

/// The host plants, each registered once, with the codes 1, 2, 3, … in list order (checked at
/// compile time): `module::Type = FMU code, enumeration item, description, rows;`, `Type` being
/// the name in the plant's `parameters!` header. It stays above the modules below, which use it
/// by textual scope. The module is the plant's
/// file; its modules, [`host::PlantKind`], [`host::Host`], the `plant` enumeration and the
/// variable table's plant parameters are generated from this list: `plants!(then, args…)`
/// calls the macro `then!` with `args…` and then the list in brackets. `rows` places the
/// plant's parameter rows in the variable table: `inserted` where the first two plants' have
/// always been, `appended` at its end for any plant added since (value references are only
/// ever appended).
macro_rules! plants {
    ($then:ident $(, $arg:tt)*) => {
        $then! { $($arg,)* [
            platform::Platform = 1, "platform", "2-DOF platform (paper §III–IV)", inserted;
            quarter_car::QuarterCar = 2, "quarterCar", "quarter car with sensor feedback (paper §VI)", inserted;
        ] }
    };
}

/// Declares the registered plants' modules.
macro_rules! plant_modules {
    ([$($module:ident::$plant:ident = $code:literal, $item:literal, $description:literal, $rows:ident;)*]) => {
        $(pub mod $module;)*
    };
}

pub mod excitation;
pub mod host;
pub mod initial;
pub mod integrator;
pub mod linear;
pub mod plant;
plants!(plant_modules);
pub mod road_grid;
pub mod sensor;
pub mod spring;
pub mod state;
pub mod trig;
pub mod variables;

/// The FMU's model identifier: the shared library is `binaries/<platform>/QzsSensor.so`.
pub const MODEL_IDENTIFIER: &str = "QzsSensor";

/// Largest displacement [m] or velocity [m/s] of any state entry after a step; beyond it the
/// step is discarded (the motion diverges). The FMI layer, its serialised FMU states and the
/// model share this one bound.
pub const MAX_STATE: f64 = 1e6;

use excitation::{Cosine, CosineSum, RoadTime};
use host::Host;
use integrator::{Dopri5, IntegrationError, Tolerances};
use nalgebra::{Complex, DMatrix};
use num_dual::{Dual64, DualNum};
use plant::Plant;
use road_grid::GriddedSum;
use sensor::{Feedback, Sensor};
use state::{Forcing, State, BODY_V, BODY_X, N_STATES, SENSOR_X};

pub use host::PlantKind;

/// Where the road displacement comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum RoadSource {
    /// The FMU input `road.z_in`, linearly interpolated with its input derivative.
    Input,
    /// A short sum of cosines (harmonic, multi-sine), summed at every evaluation.
    Cosines(CosineSum),
    /// A long sum of cosines (random, ISO 8608), sampled on a grid and interpolated.
    Gridded(Box<GriddedSum>),
}

impl RoadSource {
    /// The cosine sum of a built-in source (`None` for the input).
    pub fn cosines(&self) -> Option<&CosineSum> {
        match self {
            RoadSource::Input => None,
            RoadSource::Cosines(sum) => Some(sum),
            RoadSource::Gridded(grid) => Some(grid.sum()),
        }
    }

    /// The largest |t| [s] at which the road is accurate: where the highest frequency's phase
    /// `ω_max·t` reaches [`MAX_ROAD_PHASE`] (its rounding error then about 2e-7 rad); infinite
    /// for the input, which the importer gives.
    pub fn accurate_until(&self) -> f64 {
        // O(1) for the gridded roads (checked at every step): their highest frequency is kept.
        let w = match self {
            RoadSource::Input => 0.0,
            RoadSource::Cosines(sum) => sum.max_omega(),
            RoadSource::Gridded(grid) => grid.max_omega(),
        };
        if w > 0.0 {
            MAX_ROAD_PHASE / w
        } else {
            f64::INFINITY
        }
    }
}

/// Largest phase [rad] of a built-in road's fastest component the FMU evaluates (see
/// [`RoadSource::accurate_until`]): beyond it `cos(ω·t)` has lost the digits that make the road
/// the function of time it is meant to be (at t = 5e14 s the ISO road read 16 m).
pub const MAX_ROAD_PHASE: f64 = 1e9;

/// Everything that defines a simulation run (SI units).
#[derive(Clone, Debug, PartialEq)]
pub struct Parameters {
    /// The host plant and its parameters.
    pub plant: Host,
    /// The sensor.
    pub sensor: Sensor,
    /// The sensor-feedback controller `g = α·y + δ·ẏ + f_ext`, `y = x_body − x_sensor`.
    pub feedback: Feedback,
    /// Road excitation.
    pub road: RoadSource,
    /// Initial state `[x_wheel, v_wheel, x_body, v_body, x_sensor, v_sensor]` [m, m/s].
    pub initial_state: State<f64>,
    /// Integrator tolerances.
    pub tolerances: Tolerances,
}

/// A warning about a parameter set that is valid but probably not what the user wants.
#[derive(Clone, Debug, PartialEq)]
pub struct Warning(pub String);

impl Parameters {
    /// The host plant these parameters select.
    pub fn host(&self) -> &Host {
        &self.plant
    }

    /// State derivative at state `x` under forcing `f`.
    pub fn derivatives<T: DualNum<Primitive = f64> + Copy>(
        &self,
        x: &State<T>,
        f: &Forcing<T>,
    ) -> State<T> {
        self.host().derivatives(&self.sensor, &self.feedback, x, f)
    }

    /// The Jacobian `∂ẋ/∂x` of [`Self::derivatives`] at state `x` under forcing `f`, written
    /// out by the plant ([`Plant::jacobian`]).
    pub fn jacobian(&self, x: &State<f64>, f: &Forcing<f64>) -> state::Jacobian {
        self.host().jacobian(&self.sensor, &self.feedback, x, f)
    }

    /// Every output the FMU reports, at state `x` under forcing `f` (the FMU's output function;
    /// harmonic balance evaluates the same function at its time samples).
    pub fn outputs<T: DualNum<Primitive = f64> + Copy>(
        &self,
        x: &State<T>,
        f: &Forcing<T>,
    ) -> Outputs<T> {
        let d = self.derivatives(x, f);
        let frame = self.host().frame(x, f);
        let u = x[SENSOR_X] - x[BODY_X];
        Outputs {
            body_x: x[BODY_X],
            body_v: x[BODY_V],
            body_a: d[BODY_V],
            wheel_x: frame.wheel_x,
            sensor_x: x[SENSOR_X],
            sensor_u: u,
            sensor_f: u * self.sensor.spring.k2,
            sensor_x_est: -u,
            sensor_error: -u - x[BODY_X],
            actuator_g: self.feedback.force(x, f),
            suspension_travel: frame.suspension_travel,
            tyre_deflection: frame.tyre_deflection,
            road_z: f.z,
        }
    }

    /// Warnings about a valid parameter set that is probably not what the user wants (the
    /// conditions that make a set invalid are checked where values are read:
    /// `variables::parameters`).
    pub fn warnings(&self) -> Vec<Warning> {
        let s = &self.sensor.spring;
        let beta = s.beta();
        let mut warnings = Vec::new();
        if beta < 0.0 {
            warnings.push(Warning(format!(
                "sensor.lambda0 = {} m exceeds lambda0* = {:.6} m: the linear stiffness beta = {:.6} N/m is negative, the centre u = 0 is unstable and the sensor is bistable; it cannot measure absolute motion",
                s.lambda0,
                s.lambda0_star(),
                beta
            )));
        } else if let Some(l) = self.growing_mode() {
            warnings.push(Warning(format!(
                "the closed loop linearised at rest is unstable: {} until the nonlinearity or the state bound stops them; check the signs and sizes of controller.alpha = {} N/m and controller.delta = {} N·s/m (g = α·y + δ·ẏ with y = x_body − x_sensor)",
                linear::growth_text(l),
                self.feedback.alpha,
                self.feedback.delta
            )));
        }
        warnings
    }

    /// The Jacobian of the state derivative at rest (`x = 0`, road and external force at zero;
    /// exact, by dual numbers) over the plant's own states (host first, sensor last)
    /// [1/s, 1/s²].
    pub fn jacobian_at_rest(&self) -> DMatrix<f64> {
        let active: Vec<usize> = self.host().dofs().iter().flat_map(|d| [d.x, d.v]).collect();
        let zero = Forcing {
            z: Dual64::from(0.0),
            zdot: Dual64::from(0.0),
            f_ext: Dual64::from(0.0),
        };
        let n = active.len();
        let mut jacobian = DMatrix::<f64>::zeros(n, n);
        for (col, &j) in active.iter().enumerate() {
            let mut x = [Dual64::from(0.0); N_STATES];
            x[j] = Dual64::new(0.0, 1.0);
            let d = self.derivatives(&x, &zero);
            for (row, &i) in active.iter().enumerate() {
                jacobian[(row, col)] = d[i].eps;
            }
        }
        jacobian
    }

    /// The growing mode of the loop linearised at rest, if there is one (see
    /// [`linear::growing`]).
    pub fn growing_mode(&self) -> Option<Complex<f64>> {
        linear::growing(linear::eigenvalues(self.jacobian_at_rest()))
    }
}

/// Everything the FMU reports at one instant. Generic so that dual numbers give exact time
/// derivatives of every output.
#[derive(Clone, Copy, Debug)]
pub struct Outputs<T> {
    /// Body (platform in plant 1) displacement [m].
    pub body_x: T,
    /// Body velocity [m/s].
    pub body_v: T,
    /// Body acceleration [m/s²].
    pub body_a: T,
    /// Wheel displacement [m]; in plant 1 the base displacement z.
    pub wheel_x: T,
    /// Sensor-mass absolute displacement [m].
    pub sensor_x: T,
    /// Sensor displacement relative to its frame, `u = x_sensor − x_body` [m].
    pub sensor_u: T,
    /// Measured force in the vertical spring, `F = k2·u` [N] (eq 6).
    pub sensor_f: T,
    /// The sensor's estimate of the body displacement, `x̂ = −F/k2 = −u` [m].
    pub sensor_x_est: T,
    /// Estimation error `x̂ − x_body` [m].
    pub sensor_error: T,
    /// Total actuator force `g = α·(x_body − x_sensor) + f_ext` [N].
    pub actuator_g: T,
    /// Suspension travel [m]: `x_body − x_wheel` (plant 2) or `x_body − z` (plant 1).
    pub suspension_travel: T,
    /// Tyre deflection `x_wheel − z` [m] (plant 2; 0 in plant 1).
    pub tyre_deflection: T,
    /// Road displacement z [m].
    pub road_z: T,
}

impl<T: Copy> Outputs<T> {
    /// Every output passed through `f` (e.g. the derivative parts of dual numbers).
    pub fn map<U>(&self, f: impl Fn(T) -> U) -> Outputs<U> {
        Outputs {
            body_x: f(self.body_x),
            body_v: f(self.body_v),
            body_a: f(self.body_a),
            wheel_x: f(self.wheel_x),
            sensor_x: f(self.sensor_x),
            sensor_u: f(self.sensor_u),
            sensor_f: f(self.sensor_f),
            sensor_x_est: f(self.sensor_x_est),
            sensor_error: f(self.sensor_error),
            actuator_g: f(self.actuator_g),
            suspension_travel: f(self.suspension_travel),
            tyre_deflection: f(self.tyre_deflection),
            road_z: f(self.road_z),
        }
    }
}

/// A direction in the knowns of [`Simulation::directional`]: the state and the two inputs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Seeds {
    /// Direction of the state [m, m/s].
    pub state: State<f64>,
    /// Direction of `road.z_in` [m].
    pub z_in: f64,
    /// Direction of `actuator.f_ext` [N].
    pub f_ext: f64,
    /// Direction of time [s] (the independent variable).
    pub time: f64,
}

/// The external inputs and their first derivatives, referenced to the time they were set.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Inputs {
    /// `road.z_in` [m] at `t_ref`.
    pub z_in: f64,
    /// d`road.z_in`/dt [m/s].
    pub z_in_rate: f64,
    /// `actuator.f_ext` [N] at `t_ref`.
    pub f_ext: f64,
    /// d`actuator.f_ext`/dt [N/s].
    pub f_ext_rate: f64,
    /// Time the values refer to [s].
    pub t_ref: f64,
}

/// A running simulation: parameters, time, state, inputs and integrator memory.
#[derive(Clone, Debug, PartialEq)]
pub struct Simulation {
    /// The parameters in force.
    pub params: Parameters,
    /// Current time [s].
    pub time: f64,
    /// Current state.
    pub state: State<f64>,
    /// Current inputs.
    pub inputs: Inputs,
    /// Integrator memory.
    pub integrator: Dopri5,
    /// The state derivative at the end of the last integration (see [`RateCache`]).
    pub last_rate: RateCache,
}

/// The state derivative at the end of the last [`Simulation::advance_to`], with what it was
/// computed from: time, state, feedback gains (the only parameters that change during a
/// simulation: they are the FMU's tunable ones) and the input values the right-hand side reads
/// at that time. The next integration starts from it ("first same as last") where all of these
/// are bit for bit the same, so that the result is the same as computing it again. A cache, not
/// part of the simulation's state: it compares equal to any other and is not serialised.
#[derive(Clone, Copy, Debug, Default)]
pub struct RateCache(Option<RateAt>);

/// One entry of [`RateCache`].
#[derive(Clone, Copy, Debug)]
struct RateAt {
    time: f64,
    state: State<f64>,
    feedback: [f64; 2],
    inputs: [f64; 3],
    rate: State<f64>,
}

impl PartialEq for RateCache {
    fn eq(&self, _: &RateCache) -> bool {
        true
    }
}

impl RateCache {
    /// The key of a rate at `time` and `state` under `params` and `inputs`, as bit patterns.
    fn key(time: f64, state: &State<f64>, params: &Parameters, inputs: &Inputs) -> RateAt {
        RateAt {
            time,
            state: *state,
            feedback: [params.feedback.alpha, params.feedback.delta],
            inputs: Simulation::input_values(inputs, time),
            rate: [0.0; N_STATES],
        }
    }

    /// The cached rate, if it was computed for exactly `key`.
    fn get(&self, key: &RateAt) -> Option<State<f64>> {
        let same = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
        self.0
            .filter(|a| {
                same(&[a.time], &[key.time])
                    && same(&a.state, &key.state)
                    && same(&a.feedback, &key.feedback)
                    && same(&a.inputs, &key.inputs)
            })
            .map(|a| a.rate)
    }
}

/// What a failed step must put back: time, state, inputs and the integrator's memory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Checkpoint {
    time: f64,
    state: State<f64>,
    inputs: Inputs,
    integrator: Dopri5,
}

impl Simulation {
    /// The simulation's position now, to return to with [`Simulation::restore`].
    pub fn checkpoint(&self) -> Checkpoint {
        Checkpoint {
            time: self.time,
            state: self.state,
            inputs: self.inputs,
            integrator: self.integrator,
        }
    }

    /// Returns to `c` (taken from this simulation).
    pub fn restore(&mut self, c: Checkpoint) {
        self.time = c.time;
        self.state = c.state;
        self.inputs = c.inputs;
        self.integrator = c.integrator;
    }

    /// A simulation at `start_time` [s] in the parameters' initial state.
    pub fn new(params: Parameters, start_time: f64) -> Self {
        let state = params.host().restrict(&params.initial_state);
        Simulation {
            params,
            time: start_time,
            state,
            inputs: Inputs {
                t_ref: start_time,
                ..Default::default()
            },
            integrator: Dopri5::default(),
            last_rate: RateCache::default(),
        }
    }

    fn forcing<T: RoadTime>(params: &Parameters, inputs: &Inputs, t: T) -> Forcing<T> {
        let dt = t - inputs.t_ref;
        let f_ext = dt * inputs.f_ext_rate + inputs.f_ext;
        match &params.road {
            RoadSource::Input => Forcing {
                z: dt * inputs.z_in_rate + inputs.z_in,
                zdot: T::from(inputs.z_in_rate),
                f_ext,
            },
            RoadSource::Cosines(sum) => {
                let (z, zdot) = sum.eval(t);
                Forcing { z, zdot, f_ext }
            }
            RoadSource::Gridded(grid) => {
                let (z, zdot) = grid.eval(t);
                Forcing { z, zdot, f_ext }
            }
        }
    }

    /// State derivative at time `t` [s] and state `x`.
    pub fn rhs(&self, t: f64, x: &State<f64>) -> State<f64> {
        let f = Self::forcing(&self.params, &self.inputs, t);
        self.params.derivatives(x, &f)
    }

    /// Integrates to `t_end` [s] (error-controlled), stopping exactly there.
    pub fn advance_to(&mut self, t_end: f64) -> Result<(), IntegrationError> {
        let params = &self.params;
        let inputs = self.inputs;
        let rhs = |t: f64, x: &State<f64>| {
            let f = Self::forcing(params, &inputs, t);
            params.derivatives(x, &f)
        };
        let first = self
            .last_rate
            .get(&RateCache::key(self.time, &self.state, params, &inputs));
        let last = self.integrator.advance_from(
            rhs,
            &mut self.time,
            &mut self.state,
            t_end,
            params.tolerances,
            first,
        );
        self.last_rate = RateCache(match last {
            Ok(Some(rate)) => Some(RateAt {
                rate,
                ..RateCache::key(self.time, &self.state, params, &inputs)
            }),
            _ => None,
        });
        last.map(|_| ())
    }

    /// The values the right-hand side reads from `inputs` at time `t`: `road.z_in`, its rate
    /// and `actuator.f_ext` (the same expressions as [`Simulation::forcing`]'s).
    fn input_values(inputs: &Inputs, t: f64) -> [f64; 3] {
        let dt = t - inputs.t_ref;
        [
            dt * inputs.z_in_rate + inputs.z_in,
            inputs.z_in_rate,
            dt * inputs.f_ext_rate + inputs.f_ext,
        ]
    }

    fn outputs_generic<T: RoadTime>(&self, t: T, x: &State<T>) -> Outputs<T> {
        let f = Self::forcing(&self.params, &self.inputs, t);
        self.params.outputs(x, &f)
    }

    /// The outputs now.
    pub fn outputs(&self) -> Outputs<f64> {
        self.outputs_generic(self.time, &self.state)
    }

    /// First time derivatives of the outputs now, exact (forward-mode dual numbers along the
    /// trajectory: the state is seeded with its derivative, time with 1).
    pub fn output_rates(&self) -> Outputs<f64> {
        let xdot = self.rhs(self.time, &self.state);
        let mut x = [Dual64::from(0.0); N_STATES];
        for i in 0..N_STATES {
            x[i] = Dual64::new(self.state[i], xdot[i]);
        }
        self.outputs_generic(Dual64::new(self.time, 1.0), &x)
            .map(|v| v.eps)
    }

    /// Directional derivatives of the state derivative and of every output now, along the
    /// direction `seeds` of the state, the inputs and time (exact, forward-mode dual numbers).
    pub fn directional(&self, seeds: &Seeds) -> (State<f64>, Outputs<f64>) {
        let x: State<Dual64> = std::array::from_fn(|i| Dual64::new(self.state[i], seeds.state[i]));
        let mut f = Self::forcing(
            &self.params,
            &self.inputs,
            Dual64::new(self.time, seeds.time),
        );
        if self.params.road == RoadSource::Input {
            f.z.eps += seeds.z_in;
        }
        f.f_ext.eps += seeds.f_ext;
        let d = self.params.derivatives(&x, &f);
        (d.map(|v| v.eps), self.params.outputs(&x, &f).map(|v| v.eps))
    }

    /// Total mechanical energy [J] (kinetic + springs, the road taken as fixed at z):
    /// conserved without damping, excitation and feedback.
    pub fn energy(&self) -> f64 {
        let f = Self::forcing(&self.params, &self.inputs, self.time);
        self.params.host().energy(&self.state, f.z) + self.params.sensor.energy(&self.state)
    }
}

/// A multi-sine term list from amplitude, frequency and phase arrays.
pub fn multisine_terms(amplitudes: &[f64], omegas: &[f64], phases: &[f64]) -> Vec<Cosine> {
    amplitudes
        .iter()
        .zip(omegas)
        .zip(phases)
        .map(|((&amplitude, &omega), &phase)| Cosine {
            amplitude,
            omega,
            phase,
        })
        .collect()
}

#[cfg(test)]
mod tests;
