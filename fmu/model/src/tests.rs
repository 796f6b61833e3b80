//! Tests of the model against analytic facts and independent integrations.

use super::excitation::CosineSum;
use super::host::Host;
use super::integrator::Tolerances;
use super::platform::Platform;
use super::quarter_car::QuarterCar;
use super::spring::{ForceLaw, QzsSpring};
use super::*;

fn paper_sensor(law: ForceLaw) -> Sensor {
    Sensor {
        mass: 1.0,
        spring: QzsSpring {
            k2: 300.0,
            k3: 100.0,
            l0: 0.5,
            lambda0: 0.3,
            law,
        },
        c_rel: 2.0,
        c_abs: 0.0,
    }
}

fn paper_quarter_car(law: ForceLaw) -> Parameters {
    Parameters {
        plant: Host::QuarterCar(QuarterCar {
            wheel_mass: 100.0,
            body_mass: 1000.0,
            tyre_k: 101.1e3,
            tyre_c: 20.0,
            suspension_k: 42.7e3,
            suspension_c: 1095.0,
        }),
        sensor: paper_sensor(law),
        feedback: Default::default(),
        road: RoadSource::Cosines(CosineSum::harmonic(0.035, 6.0)),
        initial_state: [0.0; 6],
        tolerances: Tolerances::new(1e-10, 1e-13),
    }
}

/// The plant of `kind` at the variable table's defaults (the paper's quarter car and
/// platform), with the parameters of role `zeroed` (if any) set to 0.
fn default_plant(kind: PlantKind, zeroed: Option<crate::plant::ParameterRole>) -> Host {
    use crate::variables::{self, Values};
    let mut v = Values::default();
    v.int[variables::Var::Plant as usize] = kind.code();
    for &(var, role) in variables::plant_roles(kind) {
        if Some(role) == zeroed {
            v.real[var as usize] = 0.0;
        }
    }
    variables::parameters(&v).unwrap().plant
}

/// `p` with the plant of `kind` at the variable table's defaults.
fn with_plant(mut p: Parameters, kind: PlantKind) -> Parameters {
    p.plant = default_plant(kind, None);
    p
}

/// `p` without the dampers of its plant (every row its `parameters!` marks `as Damping`, at
/// the table's defaults otherwise) and sensor, and without road excitation.
fn undamped(mut p: Parameters) -> Parameters {
    p.plant = default_plant(p.plant.kind(), Some(crate::plant::ParameterRole::Damping));
    p.sensor.c_rel = 0.0;
    p.sensor.c_abs = 0.0;
    p.road = RoadSource::Cosines(CosineSum::default());
    p
}

/// Classical RK4 at a fixed step: an independent reference integrator.
fn rk4(sim: &Simulation, t_end: f64, h: f64) -> State<f64> {
    let (mut t, mut y) = (sim.time, sim.state);
    let n = ((t_end - t) / h).round() as usize;
    let add = |y: &State<f64>, k: &State<f64>, c: f64| {
        let mut o = *y;
        for i in 0..N_STATES {
            o[i] += c * k[i];
        }
        o
    };
    for _ in 0..n {
        let k1 = sim.rhs(t, &y);
        let k2 = sim.rhs(t + h / 2.0, &add(&y, &k1, h / 2.0));
        let k3 = sim.rhs(t + h / 2.0, &add(&y, &k2, h / 2.0));
        let k4 = sim.rhs(t + h, &add(&y, &k3, h));
        for i in 0..N_STATES {
            y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        t += h;
    }
    y
}

#[test]
fn corrected_coupled_resonance_equation() {
    let platform = Platform {
        mass: 15.0,
        k_lin: 5000.0,
        k_cubic: 0.0,
        c: 0.0,
    };
    // β = 0: Ω = 0 and √(k1l/M1), as the paper's text says.
    let [lo, hi] = platform.coupled_resonances(1.44, 0.0);
    assert_eq!(lo, 0.0);
    assert!((hi - (5000.0f64 / 15.0).sqrt()).abs() < 1e-12);
    // β > 0: each root makes det(K − Ω²M) vanish for K = [[k+β, −β], [−β, β]], M = diag(M1, M2).
    for beta in [10.0, 100.0, 2000.0] {
        for w in platform.coupled_resonances(1.44, beta) {
            let w2 = w * w;
            let det = (5000.0 + beta - 15.0 * w2) * (beta - 1.44 * w2) - beta * beta;
            assert!(
                det.abs() < 1e-6 * 5000.0 * beta,
                "beta={beta} w={w} det={det}"
            );
        }
    }
}

#[test]
fn linear_platform_mode_oscillates_at_its_coupled_resonance() {
    // Tiny k3 makes the sensor a linear spring β ≈ k2; k_cubic = 0; undamped. Started on a mode
    // shape, the exact solution is x(t) = v·cos(Ωt).
    let platform = Platform {
        mass: 15.0,
        k_lin: 5000.0,
        k_cubic: 0.0,
        c: 0.0,
    };
    let mut p = undamped(paper_quarter_car(ForceLaw::Exact));
    p.plant = Host::Platform(platform);
    p.sensor.mass = 1.44;
    p.sensor.spring = QzsSpring {
        k2: 300.0,
        k3: 1e-9,
        l0: 0.5,
        lambda0: 0.3,
        law: ForceLaw::Exact,
    };
    let beta = p.sensor.spring.beta();
    for w in platform.coupled_resonances(1.44, beta) {
        // Mode shape: (k + β − M1Ω²)·x1 = β·x2.
        let x1 = 0.01;
        let x2 = (5000.0 + beta - 15.0 * w * w) * x1 / beta;
        p.initial_state = [0.0, 0.0, x1, 0.0, x2, 0.0];
        let mut sim = Simulation::new(p.clone(), 0.0);
        let amp = x1.abs().max(x2.abs());
        for k in 1..=200 {
            let t = k as f64 * 0.01;
            sim.advance_to(t).unwrap();
            let c = (w * t).cos();
            assert!(
                (sim.state[BODY_X] - x1 * c).abs() < 1e-7 * amp,
                "Ω={w} t={t}"
            );
            assert!(
                (sim.state[SENSOR_X] - x2 * c).abs() < 1e-7 * amp,
                "Ω={w} t={t}"
            );
        }
    }
}

#[test]
fn quarter_car_natural_frequencies_make_the_determinant_vanish() {
    let Host::QuarterCar(q) = paper_quarter_car(ForceLaw::Exact).plant else {
        unreachable!("the paper's car is a quarter car")
    };
    let [body, hop] = q.natural_frequencies();
    assert!(body > 5.0 && body < 6.0, "body mode {body}");
    assert!(hop > 35.0 && hop < 40.0, "wheel hop {hop}");
    for w in [body, hop] {
        let w2 = w * w;
        let det = (q.tyre_k + q.suspension_k - q.wheel_mass * w2)
            * (q.suspension_k - q.body_mass * w2)
            - q.suspension_k.powi(2);
        assert!(det.abs() < 1e-6 * q.tyre_k * q.suspension_k);
    }
}

#[test]
fn energy_is_conserved_without_damping_excitation_and_feedback() {
    for plant in PlantKind::ALL {
        for law in [ForceLaw::Exact, ForceLaw::Taylor] {
            let mut p = undamped(with_plant(paper_quarter_car(law), plant));
            // The entries outside the plant's dofs are dropped by the simulation.
            p.initial_state = [0.02, 0.0, -0.03, 0.1, 0.05, 0.0];
            let mut sim = Simulation::new(p, 0.0);
            let e0 = sim.energy();
            for k in 1..=100 {
                sim.advance_to(k as f64 * 0.1).unwrap();
                let drift = (sim.energy() - e0).abs() / e0;
                assert!(
                    drift < 1e-8,
                    "{plant:?} {law:?}: drift {drift} at t = {}",
                    sim.time
                );
            }
        }
    }
}

#[test]
fn default_tolerances_match_an_independent_fine_rk4_solution() {
    // The FMU's defaults (rtol 1e-9, atol 1e-12) against RK4 at 20 µs, both plants, at the
    // paper's parameters with a harmonic road near the body resonance and feedback on.
    for plant in [PlantKind::Platform, PlantKind::QuarterCar] {
        let mut p = with_plant(paper_quarter_car(ForceLaw::Exact), plant);
        p.feedback.alpha = 500.0;
        p.tolerances = Tolerances::new(1e-9, 1e-12);
        if plant == PlantKind::Platform {
            p.sensor.mass = 1.44;
            p.sensor.c_rel = 0.0;
            p.sensor.c_abs = 1.0;
            p.feedback.alpha = 0.0;
            p.road = RoadSource::Cosines(CosineSum::harmonic(0.003, 20.0));
        }
        let reference = rk4(&Simulation::new(p.clone(), 0.0), 5.0, 2e-5);
        let mut sim = Simulation::new(p, 0.0);
        for k in 1..=5000 {
            sim.advance_to(k as f64 * 1e-3).unwrap();
        }
        let amp = sim
            .state
            .iter()
            .step_by(2)
            .fold(0.0f64, |m, v| m.max(v.abs()))
            .max(1e-3);
        for (i, (got, want)) in sim.state.iter().zip(&reference).enumerate() {
            let scale = if i % 2 == 0 { amp } else { amp * 40.0 };
            assert!(
                (got - want).abs() < 1e-6 * scale,
                "{plant:?} state {i}: {got} vs {want}"
            );
        }
    }
}

#[test]
fn output_rates_are_the_time_derivatives_of_the_outputs() {
    let mut p = paper_quarter_car(ForceLaw::Exact);
    p.feedback.alpha = 800.0;
    let mut sim = Simulation::new(p, 0.0);
    sim.advance_to(1.3).unwrap();
    let rates = sim.output_rates();
    let o = sim.outputs();
    // Central difference of the outputs along the trajectory (one RK4 step each way).
    let h = 1e-5;
    let at = |dt: f64| {
        let mut s = sim.clone();
        s.state = rk4(&sim, 1.3 + dt, dt);
        s.time = 1.3 + dt;
        s.outputs()
    };
    let (oa, ob) = (at(h), at(-h));
    let fd = |a: f64, b: f64| (a - b) / (2.0 * h);
    assert!((rates.body_x - o.body_v).abs() < 1e-15);
    assert!((rates.body_v - o.body_a).abs() < 1e-15);
    for (name, r, a, b) in [
        ("body.a", rates.body_a, oa.body_a, ob.body_a),
        ("sensor.u", rates.sensor_u, oa.sensor_u, ob.sensor_u),
        ("actuator.g", rates.actuator_g, oa.actuator_g, ob.actuator_g),
        ("road.z", rates.road_z, oa.road_z, ob.road_z),
        (
            "tyre.deflection",
            rates.tyre_deflection,
            oa.tyre_deflection,
            ob.tyre_deflection,
        ),
    ] {
        let d = fd(a, b);
        assert!(
            (r - d).abs() < 1e-5 * (1.0 + d.abs()),
            "{name}: dual {r} vs difference {d}"
        );
    }
}

#[test]
fn bistable_sensors_are_reported() {
    let mut p = paper_quarter_car(ForceLaw::Exact);
    assert_eq!(p.warnings(), vec![]);
    p.sensor.spring.lambda0 = 0.32;
    let w = p.warnings();
    assert_eq!(w.len(), 1);
    assert!(w[0].0.contains("bistable"));
}

#[test]
fn an_unstable_linearised_loop_is_reported_with_the_growth_the_motion_shows() {
    // λ0 = 0.28 (β > 0, no zero mode): α = 2000 N/m and −1000 N/m are stable, −3·10⁴ N/m
    // drives the body mode unstable. The warning's growth rate must be the one a simulation
    // from a 1 pm displacement shows (still far inside the linear range).
    let mut p = paper_quarter_car(ForceLaw::Exact);
    p.sensor.spring.lambda0 = 0.28;
    p.road = RoadSource::Cosines(CosineSum::default());
    for alpha in [2000.0, -1000.0] {
        p.feedback.alpha = alpha;
        assert_eq!(p.warnings(), vec![], "α = {alpha}");
    }
    p.feedback.alpha = -3e4;
    let growth = p
        .growing_mode()
        .expect("α = −3e4 N/m destabilises the loop")
        .re;
    let w = p.warnings();
    assert!(
        w.len() == 1 && w[0].0.contains("linearised at rest is unstable"),
        "{w:?}"
    );
    p.initial_state[BODY_X] = 1e-12;
    p.tolerances = Tolerances::new(1e-10, 1e-22);
    let mut sim = Simulation::new(p, 0.0);
    let mut window_max = |from: f64, to: f64| {
        let mut m: f64 = 0.0;
        let mut t = from;
        sim.advance_to(from).unwrap();
        while t < to {
            t += 1e-3;
            sim.advance_to(t).unwrap();
            m = m.max(sim.state[BODY_X].abs());
        }
        m
    };
    let early = window_max(3.0, 5.5);
    let late = window_max(8.0, 10.5);
    assert!(late < 1e-4, "still linear: {late} m");
    let simulated = (late / early).ln() / 5.0;
    assert!(
        (simulated / growth - 1.0).abs() < 0.03,
        "growth {simulated} 1/s simulated, {growth} 1/s from the eigenvalue"
    );
}

#[test]
fn the_road_contact_is_what_the_road_pushes_through_and_what_it_carries() {
    use crate::plant::Plant;
    use num_dual::Dual64;
    for kind in PlantKind::ALL {
        let p = with_plant(paper_quarter_car(ForceLaw::Exact), kind);
        let rest = [Dual64::from(0.0); 6];
        let dofs = p.plant.dofs();
        // The force the road exerts on the plant's masses per unit road displacement and rate
        // at rest: Σ m·∂a/∂z and Σ m·∂a/∂ż over the plant's own dofs (the sensor's is not
        // driven by the road directly).
        let pushed = |dz: f64, dzdot: f64| {
            let f = state::Forcing {
                z: Dual64::new(0.0, dz),
                zdot: Dual64::new(0.0, dzdot),
                f_ext: Dual64::from(0.0),
            };
            let d = p.derivatives(&rest, &f);
            dofs.iter()
                .filter(|dof| dof.role != plant::DofRole::Sensor)
                .map(|dof| d[dof.v].eps * mass_of(&p.plant, dof.role))
                .sum::<f64>()
        };
        let contact = p.plant.road_contact();
        assert!((pushed(1.0, 0.0) - contact.stiffness).abs() <= 1e-9 * contact.stiffness);
        assert!((pushed(0.0, 1.0) - contact.damping).abs() <= 1e-9 * contact.damping);
        let own: f64 = dofs
            .iter()
            .filter(|dof| dof.role != plant::DofRole::Sensor)
            .map(|dof| mass_of(&p.plant, dof.role))
            .sum();
        assert_eq!(contact.carried_mass, own, "{kind:?}");
    }
}

/// The mass of the plant's dof with role `role`, from its kinetic energy: twice the energy at
/// unit velocity of that dof alone, at rest otherwise (no spring loaded).
fn mass_of(host: &Host, role: plant::DofRole) -> f64 {
    use crate::plant::Plant;
    let dof = host.dof(role).expect("the plant has the dof");
    let mut x = [0.0; 6];
    x[dof.v] = 1.0;
    2.0 * host.energy(&x, 0.0)
}

/// Integrates `p` to 3 s in 1 ms calls, the feedback gain α changed at 1 s and the input force
/// set at 2 s; with `fresh`, the cached end-of-call rate is dropped before every call.
fn stepped_run(p: &Parameters, fresh: bool) -> (State<f64>, u64) {
    let mut sim = Simulation::new(p.clone(), 0.0);
    for k in 1..=3000 {
        if fresh {
            sim.last_rate = RateCache::default();
        }
        if k == 1001 {
            sim.params.feedback.alpha = 4000.0;
        }
        if k == 2001 {
            sim.inputs.f_ext = 50.0;
            sim.inputs.t_ref = sim.time;
        }
        sim.advance_to(k as f64 * 1e-3).expect("the step completes");
    }
    (sim.state, sim.integrator.stats.accepted)
}

#[test]
fn first_same_as_last_across_calls_changes_no_bit() {
    // Reusing the last stage of one call as the first of the next (FSAL across calls) must
    // give the same trajectory bit for bit as evaluating it again, also across a change of
    // a tunable gain and of an input, where the cached rate no longer applies.
    for law in [ForceLaw::Exact, ForceLaw::Taylor] {
        let p = paper_quarter_car(law);
        let (cached, steps) = stepped_run(&p, false);
        let (fresh, fresh_steps) = stepped_run(&p, true);
        assert_eq!(steps, fresh_steps);
        for (a, b) in cached.iter().zip(&fresh) {
            assert_eq!(a.to_bits(), b.to_bits(), "{cached:?} against {fresh:?}");
        }
    }
}

#[test]
fn the_cached_rate_is_not_used_after_a_gain_or_input_change() {
    // With the rate of the old gain or input used for the first stage of the next call, the
    // trajectory differs from the fresh one: the test above would then fail. Checked here by
    // hand on one call: a cache entry for the old gain is not returned for the new one.
    let p = paper_quarter_car(ForceLaw::Exact);
    let mut sim = Simulation::new(p, 0.0);
    sim.advance_to(0.01).expect("the step completes");
    let key = RateCache::key(sim.time, &sim.state, &sim.params, &sim.inputs);
    assert!(
        sim.last_rate.get(&key).is_some(),
        "a rate is cached after a call"
    );
    sim.params.feedback.delta = 10.0;
    let key = RateCache::key(sim.time, &sim.state, &sim.params, &sim.inputs);
    assert!(sim.last_rate.get(&key).is_none(), "not for another gain");
    sim.params.feedback.delta = 0.0;
    sim.inputs.z_in_rate = 0.1;
    let key = RateCache::key(sim.time, &sim.state, &sim.params, &sim.inputs);
    assert!(sim.last_rate.get(&key).is_none(), "not for another input");
}

#[test]
fn the_written_out_jacobian_is_the_dual_numbers_one() {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
    let mut uniform = |scale: f64| scale * (rng.random::<f64>() - 0.5);
    for law in [ForceLaw::Exact, ForceLaw::Taylor] {
        for kind in [PlantKind::Platform, PlantKind::QuarterCar] {
            let mut p = with_plant(paper_quarter_car(law), kind);
            p.sensor.c_abs = 0.7;
            p.feedback = sensor::Feedback {
                alpha: 2500.0,
                delta: -150.0,
            };
            for _ in 0..50 {
                let x: State<f64> =
                    std::array::from_fn(|i| uniform(if i % 2 == 0 { 0.2 } else { 2.0 }));
                let f = state::Forcing {
                    z: uniform(0.05),
                    zdot: uniform(0.5),
                    f_ext: uniform(100.0),
                };
                let written = p.jacobian(&x, &f);
                let lift = |v: f64| num_dual::Dual64::from(v);
                let fd = state::Forcing {
                    z: lift(f.z),
                    zdot: lift(f.zdot),
                    f_ext: lift(f.f_ext),
                };
                // Column j by forward-mode dual numbers seeded on x_j.
                for (j, _) in x.iter().enumerate() {
                    let xd: State<num_dual::Dual64> = std::array::from_fn(|i| {
                        num_dual::Dual64::new(x[i], if i == j { 1.0 } else { 0.0 })
                    });
                    let rates = p.derivatives(&xd, &fd);
                    let scale = rates.iter().fold(1.0, |m: f64, r| m.max(r.eps.abs()));
                    for (i, rate) in rates.iter().enumerate() {
                        assert!(
                            (written[i][j] - rate.eps).abs() <= 1e-13 * scale,
                            "{kind:?} {law:?}: ∂ẋ{i}/∂x{j} {} vs {} at {x:?}",
                            written[i][j],
                            rate.eps
                        );
                    }
                }
            }
        }
    }
}
