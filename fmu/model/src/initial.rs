//! The model in Initialization Mode: the simulation the current values describe, the values of
//! its initial unknowns, and their directional derivatives with respect to the initial knowns
//! (FMI 2.0.5 §2.2.8, `ModelStructure/InitialUnknowns`).
//!
//! The initial unknowns are the continuous states (set from `*.x0`, `*.v0`), the state
//! derivatives, the outputs and the calculated parameters; the knowns are every Real parameter
//! (`initial = "exact"`), the inputs and the start time. The parameters enter the model as plain
//! numbers, so the exact dual numbers of the other modes do not reach them: here the derivative
//! along a seed is a central difference of the whole initialisation, `(u(k + h·s) − u(k − h·s))/2h`
//! with each seeded known moved by at most [`RELATIVE_STEP`] of its size (its value, its start
//! value or 1e-3, the largest), one-sided where one side leaves the valid parameters. Its
//! error is the rounding, about `2e-10·|u|` over the seeded known's size, and for the central
//! difference a truncation of order `(1e-6)²` relative.

use super::state::State;
use super::variables::{self, Causality, Kind, Local, ParamError, Values, Var, Variable};
use super::{Inputs, Outputs, Simulation};

/// Largest move of a seeded known in a difference, relative to its size.
pub const RELATIVE_STEP: f64 = 1e-6;

/// The simulation `values` describe, starting at `start_time` [s], with the inputs' values;
/// an error names the first invalid parameter.
pub fn simulation(values: &Values, start_time: f64) -> Result<Simulation, ParamError> {
    let params = variables::parameters(values)?;
    let mut sim = Simulation::new(params, start_time);
    sim.inputs = Inputs {
        z_in: values.r(Var::RoadZIn),
        f_ext: values.r(Var::ActuatorFExt),
        t_ref: start_time,
        ..sim.inputs
    };
    Ok(sim)
}

/// Whether `var` is a known of Initialization Mode: a Real parameter, an input or time.
pub fn is_known(var: &Variable) -> bool {
    let real = matches!(var.kind, Kind::Real { .. });
    real && matches!(
        var.causality,
        Causality::Parameter | Causality::Input | Causality::Independent
    )
}

/// The computed values of one simulation at its current time and state: the state
/// derivatives and the outputs, each computed once, when first asked for (a call that reads
/// several of them evaluates the model once).
#[derive(Default)]
pub struct Computed {
    rates: Option<State<f64>>,
    outputs: Option<Outputs<f64>>,
}

impl Computed {
    /// The value of initial unknown `var` (a state, a state derivative, an output or a
    /// calculated parameter) for `sim`, built from `values`; `None` for a variable that is not
    /// one. Every call on one `Computed` must pass the same `sim`, unchanged.
    pub fn value(&mut self, sim: &Simulation, values: &Values, var: &Variable) -> Option<f64> {
        match var.causality {
            Causality::Local(Local::State(i)) => Some(sim.state[i]),
            Causality::Local(Local::Derivative(i)) => Some(
                self.rates
                    .get_or_insert_with(|| sim.rhs(sim.time, &sim.state))[i],
            ),
            Causality::Output => {
                variables::output_value(self.outputs.get_or_insert_with(|| sim.outputs()), var.id)
            }
            Causality::CalculatedParameter => values.calculated(var.id),
            _ => None,
        }
    }
}

/// A direction in the initial knowns: per seeded Real variable (parameter or input) its
/// component, and that of the start time [s].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Seed {
    /// `(variable, component)`; a variable given twice adds up.
    pub values: Vec<(Var, f64)>,
    /// The start time's component.
    pub time: f64,
}

impl Seed {
    /// The difference step `h`: each seeded known moves by at most [`RELATIVE_STEP`] of its
    /// size, `max(|value|, |start value|, 1e-3)` (time: `max(|t₀|, 1 s)`); `None` for a zero
    /// seed.
    fn step(&self, values: &Values, start_time: f64) -> Option<f64> {
        let time = (self.time != 0.0).then(|| start_time.abs().max(1.0) / self.time.abs());
        let size = |v: Var| {
            let start = variables::VARIABLES[v as usize].start_real().unwrap_or(0.0);
            values.r(v).abs().max(start.abs()).max(1e-3)
        };
        self.values
            .iter()
            .filter(|(_, s)| *s != 0.0)
            .map(|&(v, s)| size(v) / s.abs())
            .chain(time)
            .reduce(f64::min)
            .map(|h| RELATIVE_STEP * h)
    }

    /// The values and start time moved by `h` along the seed.
    fn moved(&self, values: &Values, start_time: f64, h: f64) -> (Values, f64) {
        let mut v = values.clone();
        for &(var, s) in &self.values {
            v.real[var as usize] += h * s;
        }
        (v, start_time + h * self.time)
    }
}

/// The initial unknowns `unknowns` at the knowns moved by `h` along `seed`.
fn unknowns_at(
    values: &Values,
    start_time: f64,
    seed: &Seed,
    h: f64,
    unknowns: &[&Variable],
) -> Result<Vec<f64>, ParamError> {
    let (v, t) = seed.moved(values, start_time, h);
    let sim = simulation(&v, t)?;
    let mut computed = Computed::default();
    Ok(unknowns
        .iter()
        .map(|u| computed.value(&sim, &v, u).unwrap_or(f64::NAN))
        .collect())
}

/// The directional derivatives of `unknowns` (initial unknowns) along `seed` at `values` and
/// `start_time` (see the module documentation); an error when neither side of the
/// difference gives valid parameters.
pub fn directional(
    values: &Values,
    start_time: f64,
    seed: &Seed,
    unknowns: &[&Variable],
) -> Result<Vec<f64>, ParamError> {
    let Some(h) = seed.step(values, start_time) else {
        return Ok(vec![0.0; unknowns.len()]);
    };
    let at = |k: f64| unknowns_at(values, start_time, seed, k * h, unknowns);
    let (ahead, behind) = (at(1.0), at(-1.0));
    let (a, b, width) = match (ahead, behind) {
        (Ok(a), Ok(b)) => (a, b, 2.0 * h),
        (Ok(a), Err(_)) => (a, at(0.0)?, h),
        (Err(_), Ok(b)) => (at(0.0)?, b, h),
        (Err(e), Err(_)) => return Err(e),
    };
    Ok(a.iter().zip(&b).map(|(x, y)| (x - y) / width).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::variables::VARIABLES;

    fn var(id: Var) -> &'static Variable {
        &VARIABLES[id as usize]
    }

    fn along(values: Vec<(Var, f64)>, time: f64) -> Seed {
        Seed { values, time }
    }

    #[test]
    fn derivatives_match_the_analytic_ones() {
        // Off rest, so that the body's acceleration is not 0.
        let mut v = Values::default();
        v.real[Var::WheelX0 as usize] = 0.004;
        v.real[Var::BodyX0 as usize] = 0.01;
        let sim = simulation(&v, 0.0).unwrap();
        let p = &sim.params;
        let wheel_m = v.r(Var::WheelM);
        let a_body = sim.rhs(0.0, &sim.state)[crate::state::BODY_V];
        assert!(a_body.abs() > 1e-3, "{a_body}");
        let (k2, k3, l0, lambda0) = (
            v.r(Var::SensorK2),
            v.r(Var::SensorK3),
            v.r(Var::SensorL0),
            v.r(Var::SensorLambda0),
        );
        let a = l0 - lambda0;
        // (unknown, seed, analytic derivative)
        let road = p
            .road
            .cosines()
            .expect("the default road is harmonic")
            .terms[0];
        let cases: Vec<(Var, Seed, f64)> = vec![
            (Var::StateXBody, along(vec![(Var::BodyX0, 1.0)], 0.0), 1.0),
            (Var::StateXBody, along(vec![(Var::WheelX0, 1.0)], 0.0), 0.0),
            // β = k2 + 2k3 − 2k3·l0/a
            (Var::SensorBeta, along(vec![(Var::SensorK2, 1.0)], 0.0), 1.0),
            (
                Var::SensorBeta,
                along(vec![(Var::SensorK3, 1.0)], 0.0),
                2.0 - 2.0 * l0 / a,
            ),
            (
                Var::SensorBeta,
                along(vec![(Var::SensorLambda0, 1.0)], 0.0),
                -2.0 * k3 * l0 / (a * a),
            ),
            // a_body = F/m2 with F independent of m2.
            (
                Var::DerVBody,
                along(vec![(Var::BodyM, 1.0)], 0.0),
                -a_body / v.r(Var::BodyM),
            ),
            // The wheel's tyre term −K1(x1 − z(t)) − C1(v1 − ż(t)): ∂/∂t at t = 0, where
            // z = z0·cos(ωt): (K1·ż + C1·z̈)/m1 = −C1·z0·ω²/m1.
            (
                Var::DerVWheel,
                along(vec![], 1.0),
                -v.r(Var::TyreC) * road.amplitude * road.omega.powi(2) / wheel_m,
            ),
        ];
        for (unknown, seed, exact) in cases {
            let got = directional(&v, 0.0, &seed, &[var(unknown)]).unwrap()[0];
            let scale = exact.abs().max(1.0);
            assert!(
                (got - exact).abs() < 1e-8 * scale,
                "{}: {got} vs {exact} (seed {seed:?}, β k2 = {k2})",
                var(unknown).name
            );
        }
    }

    #[test]
    fn seeds_add_up_and_scale() {
        let v = Values::default();
        let unknowns = [var(Var::DerVBody), var(Var::BodyA), var(Var::SensorU)];
        let d = |s: Seed| directional(&v, 0.0, &s, &unknowns).unwrap();
        let a = d(along(vec![(Var::SuspensionK, 1.0)], 0.0));
        let b = d(along(vec![(Var::BodyX0, 1.0)], 0.0));
        let both = d(along(
            vec![(Var::SuspensionK, 2.0), (Var::BodyX0, -3.0)],
            0.0,
        ));
        for k in 0..unknowns.len() {
            let sum = 2.0 * a[k] - 3.0 * b[k];
            assert!(
                (both[k] - sum).abs() < 1e-7 * sum.abs().max(1e-6),
                "{}: {} vs {sum}",
                unknowns[k].name,
                both[k]
            );
        }
        assert_eq!(d(Seed::default()), vec![0.0; 3]);
    }

    #[test]
    fn a_known_at_its_bound_gets_a_one_sided_difference() {
        // tyre.c = 0 is its lower bound: the step below it is invalid.
        let mut v = Values::default();
        v.real[Var::TyreC as usize] = 0.0;
        v.real[Var::WheelV0 as usize] = 0.1;
        let seed = along(vec![(Var::TyreC, 1.0)], 0.0);
        assert!(unknowns_at(&v, 0.0, &seed, -1e-9, &[var(Var::BodyA)]).is_err());
        // ∂a_wheel/∂C1 at t = 0 (ż(0) = 0): −(v1 − ż)/m1.
        let got = directional(&v, 0.0, &seed, &[var(Var::DerVWheel)]).unwrap()[0];
        let exact = -0.1 / v.r(Var::WheelM);
        // One-sided: rounding of about ε·|a_wheel|/h (35 m/s² over h = 2e-5 N·s/m: 4e-10).
        assert!((got - exact).abs() < 1e-6 * exact.abs(), "{got} vs {exact}");
    }

    #[test]
    fn knowns_are_real_parameters_inputs_and_time() {
        assert!(is_known(var(Var::BodyM)));
        assert!(is_known(var(Var::RoadZIn)));
        assert!(is_known(var(Var::Time)));
        assert!(!is_known(var(Var::StateXBody)));
        assert!(!is_known(var(Var::Plant)));
        assert!(!is_known(var(Var::SensorBeta)));
    }
}
