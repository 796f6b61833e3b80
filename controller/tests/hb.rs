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
