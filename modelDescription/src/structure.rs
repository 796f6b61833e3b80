//! ModelStructure's dependencies and their kinds, found from the model's own equations: the
//! exact Jacobian (dual numbers, [`Simulation::directional`]) of every state derivative and
//! output with respect to every known (time, the six continuous states and the two inputs), for
//! both plants, both force laws and the road from the input or built in, at two points (time,
//! state, inputs) and three parameter sets.
//!
//! - an entry that is zero everywhere is no dependency;
//! - `dependent`: it changes with the state or the inputs (the equations are nonlinear there);
//! - `tunable`: it changes with a tunable parameter (α, δ) but not with the state;
//! - `fixed`: it changes only with fixed parameters (including the plant, the force law and the
//!   road source: `road.z = z_in` only when `road.source = input`);
//! - `constant`: it never changes (for example `der(x) = v`).

use qzs_model::state::State;
use qzs_model::variables::{self, Causality, Kind, Local, Values, Var, Variability, VARIABLES};
use qzs_model::{Inputs, Seeds, Simulation};
use std::collections::HashMap;
use std::sync::OnceLock;

/// FMI 2.0 `dependenciesKind` values, most specific first.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum DependencyKind {
    /// The partial derivative is a constant.
    Constant,
    /// It depends only on fixed parameters.
    Fixed,
    /// It depends on tunable parameters too.
    Tunable,
    /// It depends on the state or the inputs.
    Dependent,
}

impl DependencyKind {
    /// The attribute value.
    pub fn as_str(self) -> &'static str {
        match self {
            DependencyKind::Constant => "constant",
            DependencyKind::Fixed => "fixed",
            DependencyKind::Tunable => "tunable",
            DependencyKind::Dependent => "dependent",
        }
    }
}

/// The knowns: time, the continuous states and the inputs, in value-reference order.
pub fn knowns() -> Vec<Var> {
    let mut k: Vec<Var> = VARIABLES
        .iter()
        .filter(|v| {
            matches!(
                v.causality,
                Causality::Local(Local::State(_)) | Causality::Input | Causality::Independent
            )
        })
        .map(|v| v.id)
        .collect();
    k.sort_by_key(|&v| v as u32);
    k
}

/// One parameter set, as stored values: the plant, the force law, the road source and the
/// variation.
fn probe_values((plant, law, source): Structure, variation: Variation) -> Values {
    let mut v = Values::default();
    v.int[Var::Plant as usize] = plant;
    v.int[Var::SensorForceLaw as usize] = law;
    v.int[Var::RoadSourceCode as usize] = source;
    let set = |v: &mut Values, id: Var, x: f64| v.real[id as usize] = x;
    // Away from the QZS point and with every damper and gain non-zero, so that no entry
    // vanishes by accident.
    set(&mut v, Var::SensorLambda0, 0.27);
    set(&mut v, Var::SensorCAbs, 0.7);
    set(&mut v, Var::Alpha, 170.0);
    set(&mut v, Var::Delta, 13.0);
    match variation {
        Variation::Base => {}
        Variation::Tunable => {
            set(&mut v, Var::Alpha, 410.0);
            set(&mut v, Var::Delta, 29.0);
        }
        Variation::Fixed => {
            for var in VARIABLES.iter().filter(|x| {
                x.causality == Causality::Parameter && x.variability == Variability::Fixed
            }) {
                if let Kind::Real { .. } = var.kind {
                    // A different factor per parameter, so that no ratio of two stays put.
                    let factor = 1.0 + 0.037 * f64::from((var.vr() * 7) % 11 + 1);
                    v.real[var.vr() as usize] *= factor;
                }
            }
        }
    }
    v
}

/// Which parameters differ from the base set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Variation {
    Base,
    Tunable,
    Fixed,
}

/// The codes of plant, force law and road source (input, harmonic) of a probe.
type Structure = (i32, i32, i32);

/// Every structure probed: each plant with each force law (1 exact, 2 Taylor), with the road
/// from the input (0) and built in (harmonic, 1).
fn structures() -> Vec<Structure> {
    let mut out = vec![];
    for source in [0, 1] {
        for plant in qzs_model::PlantKind::ALL {
            for law in [1, 2] {
                out.push((plant.code(), law, source));
            }
        }
    }
    out
}

/// A probe point: state, `road.z_in`, `actuator.f_ext`, time.
type Probe = (State<f64>, f64, f64, f64);

/// The two probe points.
const PROBES: [Probe; 2] = [
    ([1e-3, -2e-3, 3e-3, 1e-3, -1e-3, 2e-3], 4e-4, 0.3, 0.3),
    ([-2.7e-3, 5e-3, -8e-3, 2e-3, 6e-3, -4e-3], -7e-4, -1.1, 1.7),
];

/// `∂unknown/∂known` for every unknown (state derivatives and outputs, by value reference)
/// at one parameter set and probe point.
fn jacobian(values: &Values, probe: Probe) -> Vec<(Var, Var, f64)> {
    let params = variables::parameters(values).expect("the probe parameter sets are valid");
    let mut sim = Simulation::new(params, probe.3);
    sim.state = probe.0;
    sim.inputs = Inputs {
        z_in: probe.1,
        f_ext: probe.2,
        ..sim.inputs
    };
    let mut out = Vec::new();
    for known in knowns() {
        let mut seeds = Seeds::default();
        match VARIABLES[known as usize].causality {
            Causality::Local(Local::State(i)) => seeds.state[i] = 1.0,
            Causality::Independent => seeds.time = 1.0,
            _ if known == Var::RoadZIn => seeds.z_in = 1.0,
            _ => seeds.f_ext = 1.0,
        }
        let (d, o) = sim.directional(&seeds);
        for var in &VARIABLES {
            let value = match var.causality {
                Causality::Local(Local::Derivative(i)) => d[i],
                Causality::Output => variables::output_value(&o, var.id).unwrap_or(f64::NAN),
                _ => continue,
            };
            out.push((var.id, known, value));
        }
    }
    out
}

/// `∂unknown/∂known` by `(unknown, known)`.
type Jacobian = HashMap<(Var, Var), f64>;

/// Per structure, the Jacobians of the base set at both probes, of the tunable variation and of
/// the fixed variation at the first probe: computed once for the whole model description.
fn samples() -> &'static [(Jacobian, Jacobian, Jacobian, Jacobian)] {
    static SAMPLES: OnceLock<Vec<(Jacobian, Jacobian, Jacobian, Jacobian)>> = OnceLock::new();
    SAMPLES.get_or_init(|| {
        let table = |values: &Values, p: usize| -> Jacobian {
            jacobian(values, PROBES[p])
                .into_iter()
                .map(|(u, k, v)| ((u, k), v))
                .collect()
        };
        structures()
            .into_iter()
            .map(|structure| {
                let base = probe_values(structure, Variation::Base);
                (
                    table(&base, 0),
                    table(&base, 1),
                    table(&probe_values(structure, Variation::Tunable), 0),
                    table(&probe_values(structure, Variation::Fixed), 0),
                )
            })
            .collect()
    })
}

/// The dependencies of `unknown` (a state derivative or an output) with their kinds, in
/// value-reference order of the knowns.
pub fn dependencies(unknown: Var) -> Vec<(Var, DependencyKind)> {
    let differ = |a: f64, b: f64| (a - b).abs() > 1e-12 * a.abs().max(b.abs());
    let mut deps = Vec::new();
    for known in knowns() {
        let mut kind: Option<DependencyKind> = None;
        let mut seen = Vec::new();
        for (base0, base1, tunable, fixed) in samples() {
            let at = |j: &Jacobian| j.get(&(unknown, known)).copied().unwrap_or(0.0);
            let (a, b, tunable, fixed) = (at(base0), at(base1), at(tunable), at(fixed));
            if [a, b, tunable, fixed].iter().all(|&v| v == 0.0) {
                continue;
            }
            let here = if differ(a, b) {
                DependencyKind::Dependent
            } else if differ(a, tunable) {
                DependencyKind::Tunable
            } else if differ(a, fixed) {
                DependencyKind::Fixed
            } else {
                DependencyKind::Constant
            };
            seen.push(a);
            kind = Some(kind.map_or(here, |k| k.max(here)));
        }
        // A constant coefficient that differs between structures depends on a fixed parameter
        // (`plant`, `sensor.force_law`, `road.source`), or vanishes in one of them.
        let varies = seen.windows(2).any(|w| differ(w[0], w[1]))
            || (seen.len() < samples().len() && !seen.is_empty());
        if let Some(mut k) = kind {
            if varies && k == DependencyKind::Constant {
                k = DependencyKind::Fixed;
            }
            deps.push((known, k));
        }
    }
    deps
}

#[cfg(test)]
mod tests {
    use super::*;
    use qzs_model::state::N_STATES;

    #[test]
    fn direct_feedthrough_declared_in_the_table_is_what_the_equations_give() {
        for v in VARIABLES
            .iter()
            .filter(|v| v.causality == Causality::Output)
        {
            let computed: Vec<Var> = dependencies(v.id)
                .into_iter()
                .map(|(k, _)| k)
                .filter(|&k| VARIABLES[k as usize].causality == Causality::Input)
                .collect();
            assert_eq!(computed, variables::output_dependencies(v.id), "{}", v.name);
        }
    }

    #[test]
    fn kinds_follow_the_equations() {
        let kind = |u: Var, k: Var| {
            dependencies(u)
                .into_iter()
                .find(|&(known, _)| known == k)
                .map(|(_, kind)| kind)
        };
        use DependencyKind::*;
        // road.z = z_in only when road.source = input: a fixed parameter decides.
        assert_eq!(kind(Var::RoadZ, Var::RoadZIn), Some(Fixed));
        // sensor.u = x_sensor − x_body in every structure.
        assert_eq!(kind(Var::SensorU, Var::StateXSensor), Some(Constant));
        // A built-in road makes the accelerations explicit functions of time.
        assert_eq!(kind(Var::DerVWheel, Var::Time), Some(Dependent));
        assert_eq!(kind(Var::DerXBody, Var::Time), None);
        // der(x_body) = v_body.
        assert_eq!(kind(Var::DerXBody, Var::StateVBody), Some(Constant));
        // body.a through the actuator force: −1/m_body, a fixed parameter.
        assert_eq!(kind(Var::BodyA, Var::ActuatorFExt), Some(Fixed));
        // actuator.g = α·(x_body − x_sensor) + …: tunable.
        assert_eq!(kind(Var::ActuatorG, Var::StateXBody), Some(Tunable));
        // The sensor's spring force is nonlinear in u.
        assert_eq!(kind(Var::DerVSensor, Var::StateXSensor), Some(Dependent));
        // The relative damping c_rel/m_s on the sensor: a ratio of fixed parameters.
        assert_eq!(kind(Var::DerVSensor, Var::StateVBody), Some(Fixed));
        // The sensor force does not depend on the road.
        assert_eq!(kind(Var::SensorF, Var::RoadZIn), None);
        assert_eq!(N_STATES, 6);
    }
}
