//! Harmonic balance on the quarter car against the closed-form linear response and in the
//! number of harmonics (the Duffing checks are the `qzs-hb` crate's own tests).

use nalgebra::Complex;
use qzs_controller::plants::PlantSystem;
use qzs_hb::{amplitude_phase, HarmonicBalance, Oscillator};
use qzs_model::excitation::HarmonicRoad;
use qzs_model::variables::Var;
use qzs_reference::LinearCar;

fn paper_quarter_car(lambda0: f64, alpha: f64, z0: f64) -> PlantSystem {
    // The FMU's defaults are the paper's §VI car.
    let sets = [
        format!("sensor.lambda0={lambda0}"),
        format!("controller.alpha={alpha}"),
    ];
    let cfg = qzs_controller::config::Config::from_sources(None, &sets).unwrap();
    PlantSystem {
        params: cfg.parameters().unwrap(),
        road: HarmonicRoad { z0, omega: 1.0 },
        actuator: 0.0,
    }
}

#[test]
fn small_amplitude_limit_equals_the_closed_form_linear_response() {
    // The independent matrices of the linearised quarter car (the shared reference, β for the
    // spring), against harmonic balance at z0 = 1 µm.
    let (lambda0, alpha, z0) = (0.25, 400.0, 1e-6);
    let beta: f64 = 300.0 + 200.0 - 200.0 * 0.5 / (0.5 - lambda0);
    let base = paper_quarter_car(lambda0, alpha, z0);
    let hb = HarmonicBalance::new(3);
    for w in [2.0, 5.5, 8.0, 30.0] {
        let sys = PlantSystem {
            road: HarmonicRoad { z0, omega: w },
            ..base.clone()
        };
        let x = LinearCar::paper(beta, alpha, 0.0).response(w, z0);
        let sol = sys.solve(&hb).unwrap();
        let lin = sys.linear_response(w);
        for d in 0..3 {
            let (a1, b1) = (sol.dof(d)[1], sol.dof(d)[2]);
            let hb_c = Complex::new(a1, -b1);
            assert!(
                (hb_c - x[d]).norm() < 1e-6 * x[d].norm(),
                "ω = {w}, dof {d}: HB {hb_c} vs closed form {}",
                x[d]
            );
            assert!(
                (lin[d] - x[d]).norm() < 1e-9 * x[d].norm(),
                "ω = {w}, dof {d}: linearised model {} vs matrices {}",
                lin[d],
                x[d]
            );
        }
    }
}

#[test]
fn harmonic_balance_converges_in_the_number_of_harmonics() {
    // The paper's quarter car at z0 = 35 mm (β = 0): the sensor strokes several centimetres
    // and its cubic spring makes higher harmonics matter.
    let mut sys = paper_quarter_car(0.3, 0.0, 0.035);
    sys.road.omega = 4.0;
    let amps: Vec<f64> = [1, 3, 5, 7, 9]
        .iter()
        .map(|&h| {
            let hb = HarmonicBalance::new(h);
            let sol = sys.solve(&hb).unwrap();
            let u = sys.output_coeffs(&sol, Var::SensorU);
            amplitude_phase(u[1], u[2]).0
        })
        .collect();
    let diffs: Vec<f64> = amps
        .windows(2)
        .map(|p| (p[1] - p[0]).abs() / amps[4])
        .collect();
    assert!(diffs[0] > 1e-6, "harmonics matter at this point: {diffs:?}");
    for k in 1..diffs.len() {
        assert!(
            diffs[k] < diffs[k - 1] * 0.5,
            "no convergence in H: {diffs:?}"
        );
    }
    assert!(diffs[3] < 1e-6, "H = 9 is converged to 1e-6: {diffs:?}");
}

#[test]
fn the_floquet_steps_phase_is_the_road_and_probe_at_that_time() {
    // `linearised_at_phase`, which the Floquet steps call with (cos ωt, sin ωt) from a grid,
    // against `linearised`, which evaluates the road and the probe force at t itself.
    let sys = PlantSystem {
        road: HarmonicRoad {
            z0: 0.035,
            omega: 6.3,
        },
        actuator: 120.0,
        ..paper_quarter_car(0.3, 8000.0, 0.035)
    };
    let n = sys.dofs();
    let (x, v) = (vec![0.02, -0.05, 0.01], vec![0.3, -0.2, 0.7]);
    for t in [0.0, 0.37, 1.9, 12.5] {
        let (mut a, mut jac) = (vec![0.0; n], vec![0.0; 2 * n * n]);
        let (mut a2, mut jac2) = (a.clone(), jac.clone());
        sys.linearised(&x, &v, t, &mut a, &mut jac);
        let (sin, cos) = (6.3 * t).sin_cos();
        sys.linearised_at_phase(&x, &v, t, (cos, sin), &mut a2, &mut jac2);
        for (p, q) in a.iter().chain(&jac).zip(a2.iter().chain(&jac2)) {
            assert!(
                (p - q).abs() <= 1e-12 * (1.0 + p.abs()),
                "{p} vs {q} at t = {t}"
            );
        }
        // The probe force `actuator·cos ωt` acts as the feedback force does: +g on the wheel
        // (100 kg), −g on the body (1000 kg), nothing on the sensor.
        let without = PlantSystem {
            actuator: 0.0,
            ..sys.clone()
        };
        let mut a0 = vec![0.0; n];
        without.linearised_at_phase(&x, &v, t, (cos, sin), &mut a0, &mut jac2);
        let probe = 120.0 * cos;
        let expected = [probe / 100.0, -probe / 1000.0, 0.0];
        for d in 0..n {
            let got = a2[d] - a0[d];
            assert!(
                (got - expected[d]).abs() <= 1e-9,
                "dof {d}: {got} vs {}",
                expected[d]
            );
        }
    }
}

/// `sys` with the trait's default `linearised_at_phase`: the road evaluated at each stage's
/// time, not read from the phase grid.
struct AtTime(PlantSystem);

impl Oscillator for AtTime {
    fn dofs(&self) -> usize {
        self.0.dofs()
    }
    fn omega(&self) -> f64 {
        self.0.omega()
    }
    fn accelerations<T: num_dual::DualNum<Primitive = f64> + Copy>(
        &self,
        x: &[T],
        v: &[T],
        t: f64,
        out: &mut [T],
    ) {
        self.0.accelerations(x, v, t, out)
    }
    fn linearised(&self, x: &[f64], v: &[f64], t: f64, a: &mut [f64], jac: &mut [f64]) {
        self.0.linearised(x, v, t, a, jac)
    }
}

#[test]
fn floquet_multipliers_from_the_phase_grid_equal_those_evaluated_at_each_stage_time() {
    // The monodromy integration takes the road's phase at stage k of step j from its grid;
    // with the road evaluated at the stage's own time instead, the multipliers agree to
    // rounding (a wrong grid entry would move the orbit, and them, by far more).
    use qzs_hb::stability::floquet_multipliers;
    let base = paper_quarter_car(0.3, 6000.0, 0.035);
    let hb = HarmonicBalance::new(5);
    for w in [3.0, 5.5, 9.0, 30.0] {
        let sys = PlantSystem {
            road: HarmonicRoad {
                z0: 0.035,
                omega: w,
            },
            ..base.clone()
        };
        let sol = sys.solve(&hb).unwrap();
        let grid = floquet_multipliers(&sys, &sol, 400);
        let timed = floquet_multipliers(&AtTime(sys.clone()), &sol, 400);
        for (p, q) in grid.iter().zip(&timed) {
            assert!(
                (p - q).abs() <= 1e-10 * p.max(1e-3),
                "ω = {w}: {grid:?} vs {timed:?}"
            );
        }
    }
}

#[test]
fn the_automatic_choice_of_h_is_that_of_full_checks_at_each_h() {
    // The automatic choice stops a failing check at its first point beyond the tolerance; the
    // full check of each H, made separately, must lead to the same H, and the chosen curve's
    // check is the full one.
    use qzs_controller::analysis::freq::{compute_curve, Curve, FreqSpec};
    use qzs_controller::plants::Param;
    let base = paper_quarter_car(0.3, 0.0, 0.035);
    let auto = FreqSpec::over(Param::Omega, 1.0, 40.0);
    let full_check = |h: usize| -> Curve {
        let spec = FreqSpec {
            harmonics: h,
            auto_harmonics: false,
            ..auto.clone()
        };
        compute_curve("full".into(), base.clone(), &spec).unwrap()
    };
    let chosen = compute_curve("auto".into(), base.clone(), &auto).unwrap();
    let h = chosen.branch.harmonics;
    let step = auto.numerics.convergence.extra_harmonics;
    assert!(
        h > auto.harmonics,
        "the default car needs more than H = {}",
        auto.harmonics
    );
    for below in (auto.harmonics..h).step_by(step) {
        let k = full_check(below).convergence().unwrap();
        assert!(!k.converged, "H = {below} passes its full check: {k:?}");
    }
    let at_h = full_check(h).convergence().unwrap();
    let mine = chosen.convergence().unwrap();
    assert!(at_h.converged);
    assert_eq!((mine.change, mine.param), (at_h.change, at_h.param));
}

/// Positions and velocities at t = 0 of harmonic-balance solution `sol` (`[c0, a1, b1, …]`,
/// x = c0 + Σ a_k cos kωt + b_k sin kωt).
fn state_at_zero(sol: &qzs_hb::HbSolution, dofs: usize) -> (Vec<f64>, Vec<f64>) {
    let h = sol.harmonics;
    let x = (0..dofs)
        .map(|d| sol.dof(d)[0] + (1..=h).map(|k| sol.dof(d)[2 * k - 1]).sum::<f64>())
        .collect();
    let v = (0..dofs)
        .map(|d| {
            (1..=h)
                .map(|k| k as f64 * sol.omega * sol.dof(d)[2 * k])
                .sum()
        })
        .collect();
    (x, v)
}

/// Classical RK4 of `sys` from `(x, v)` at t = 0 over `periods` road periods, 400 steps each;
/// returns the state at the end and the body's half peak-to-peak over the last 20 periods.
fn rk4_periods(
    sys: &PlantSystem,
    mut x: Vec<f64>,
    mut v: Vec<f64>,
    periods: usize,
) -> (Vec<f64>, f64) {
    let n = x.len();
    let steps = 400;
    let dt = 2.0 * std::f64::consts::PI / sys.road.omega / steps as f64;
    let acc = |x: &[f64], v: &[f64], t: f64| {
        let mut a = vec![0.0; n];
        sys.accelerations(x, v, t, &mut a);
        a
    };
    let axpy = |y: &[f64], k: &[f64], h: f64| -> Vec<f64> {
        y.iter().zip(k).map(|(y, k)| y + h * k).collect()
    };
    let body = sys.body();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in 0..periods * steps {
        let t = s as f64 * dt;
        let a1 = acc(&x, &v, t);
        let (x2, v2) = (axpy(&x, &v, dt / 2.0), axpy(&v, &a1, dt / 2.0));
        let a2 = acc(&x2, &v2, t + dt / 2.0);
        let (x3, v3) = (axpy(&x, &v2, dt / 2.0), axpy(&v, &a2, dt / 2.0));
        let a3 = acc(&x3, &v3, t + dt / 2.0);
        let (x4, v4) = (axpy(&x, &v3, dt), axpy(&v, &a3, dt));
        let a4 = acc(&x4, &v4, t + dt);
        for i in 0..n {
            x[i] += dt / 6.0 * (v[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
            v[i] += dt / 6.0 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]);
        }
        if s >= (periods - 20) * steps {
            lo = lo.min(x[body]);
            hi = hi.max(x[body]);
        }
    }
    (x.into_iter().chain(v).collect(), 0.5 * (hi - lo))
}

#[test]
fn a_detached_branch_no_end_reaches_is_found_and_is_a_stable_orbit() {
    // At α = 50 kN/m, δ = 4.3 kN·s/m the car has a large stable orbit near 2.5 rad/s on a
    // branch the continuation from the range's ends does not reach (found in a tuner run that
    // reported 1.02 z0 there). The search must find it; an RK4 run written here from a
    // perturbed state of it must return to it, and a run from rest must not reach it.
    use qzs_controller::analysis::freq::{compute_curve, Event, FreqSpec};
    use qzs_controller::plants::Param;
    let sets = [
        "controller.alpha=50000".to_string(),
        "controller.delta=4300".to_string(),
    ];
    let cfg = qzs_controller::config::Config::from_sources(None, &sets).unwrap();
    let base = cfg.system().unwrap();
    let spec = FreqSpec::over(Param::Omega, 1.0, 40.0);
    let curve = compute_curve("detached".into(), base.clone(), &spec).unwrap();
    assert!(
        curve
            .events
            .iter()
            .any(|e| matches!(e, Event::Detached { .. })),
        "no detached branch reported: {:?}",
        curve.events
    );
    let on_detached = |i: usize| {
        curve.branch_of(i) > 0
            && curve.branch.points[i]
                .multiplier
                .is_some_and(|m| m.norm() < 1.0)
    };
    let i = (0..curve.branch.points.len())
        .filter(|&i| on_detached(i))
        .min_by(|&a, &b| {
            let d = |i: usize| (curve.branch.points[i].solution.param - 2.5).abs();
            d(a).total_cmp(&d(b))
        })
        .expect("a stable state on the detached branch");
    let sol = &curve.branch.points[i].solution;
    let sys = curve.system(i);
    let (x, v) = state_at_zero(sol, sys.dofs());
    let (amp_hb, _) = curve.first_harmonic(Var::BodyX, i);
    assert!(
        amp_hb > 2.0 * base.road.z0,
        "the detached state is small: {amp_hb} m"
    );
    // Perturbed by 2 %, the orbit returns to the state at t = 0 after whole periods (to the
    // truncation of H harmonics, about 1e-3 here).
    let perturbed: Vec<f64> = x.iter().map(|c| c * 1.02).collect();
    let (end, amp_rk4) = rk4_periods(&sys, perturbed, v.clone(), 300);
    let start: Vec<f64> = x.iter().chain(&v).copied().collect();
    let scale = start.iter().fold(0.0f64, |m, c| m.max(c.abs()));
    let gap = end
        .iter()
        .zip(&start)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(
        gap < 5e-3 * scale,
        "RK4 ends {gap} from the HB state (scale {scale}) at ω = {}",
        sol.omega
    );
    assert!(
        (amp_rk4 - amp_hb).abs() < 0.05 * amp_hb,
        "RK4 half p-p {amp_rk4} vs HB first harmonic {amp_hb}"
    );
    // From rest the car settles far below it: the branch is detached.
    let zeros = vec![0.0; sys.dofs()];
    let (_, amp_rest) = rk4_periods(&sys, zeros.clone(), zeros, 300);
    assert!(
        amp_rest < 0.3 * amp_hb,
        "from rest {amp_rest} m, detached state {amp_hb} m"
    );
}
