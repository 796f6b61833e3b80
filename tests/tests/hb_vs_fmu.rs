//! Harmonic balance against the FMU: on stable branches, first-harmonic amplitudes and phases
//! from the `freq` machinery agree with steady states of the FMU's time simulation (through
//! the `fmi` crate, started on the branch) to 1e-4 relative.

use qzs_controller::analysis::run::first_harmonic;
use qzs_controller::config::Config;
use qzs_controller::plants::{output_named, PlantSystem};
use qzs_hb::stability::max_multiplier;
use qzs_hb::{amplitude_phase, HarmonicBalance, Oscillator};
use qzs_integration_tests::{load, set_initial_state};
use std::f64::consts::PI;

fn check(sets: &[&str], omega: f64, name: &str) {
    let sets: Vec<String> = sets
        .iter()
        .map(|s| s.to_string())
        .chain([format!("road.omega={omega}")])
        .collect();
    let cfg = Config::from_sources(None, &sets).unwrap();
    let sys: PlantSystem = cfg.system().unwrap();
    let hb = HarmonicBalance::new(9);
    let sol = sys.solve(&hb).unwrap();
    assert!(
        max_multiplier(&sys, &sol) < 1.0,
        "{name}: the point must be on a stable branch"
    );
    // Start the FMU on the branch, let it settle, measure.
    let fmu = load();
    let mut s = fmu.instantiate(name).unwrap();
    let (reals, ints) = cfg.assignments();
    s.set_integers(&ints).unwrap();
    s.set_reals(&reals).unwrap();
    let (x0, v0) = sol.initial_state(sys.dofs());
    set_initial_state(&mut s, &x0, &v0);
    s.initialize(0.0, None).unwrap();
    let period = 2.0 * PI / omega;
    let h = period / 128.0;
    s.record(&[], 40.0 * period, h).unwrap();
    // Every output the FMU defines: harmonic balance projects the FMU's own output function.
    let outputs = [
        "body.x",
        "sensor.u",
        "wheel.x",
        "sensor.error",
        "suspension.travel",
        "actuator.g",
        "body.a",
        "body.v",
        "sensor.F",
    ];
    let rows = s.record(&outputs, 50.0 * period, h).unwrap();
    let rows = &rows[..rows.len() - 1];
    let t: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    for (k, out) in outputs.iter().enumerate() {
        let y: Vec<f64> = rows.iter().map(|r| r[k + 1]).collect();
        let (a, b) = first_harmonic(&t, &y, omega);
        let (amp_fmu, ph_fmu) = amplitude_phase(a, b);
        let c = sys.output_coeffs(&sol, output_named(out).unwrap());
        let (amp_hb, ph_hb) = amplitude_phase(c[1], c[2]);
        assert!(
            (amp_fmu - amp_hb).abs() <= 1e-4 * amp_hb,
            "{name} {out}: amplitude FMU {amp_fmu} vs HB {amp_hb}"
        );
        if amp_hb == 0.0 {
            continue; // no feedback: actuator.g vanishes in both, its phase is undefined
        }
        let dphi = ((ph_fmu - ph_hb + PI).rem_euclid(2.0 * PI) - PI).abs();
        assert!(
            dphi < 1e-4,
            "{name} {out}: phase FMU {ph_fmu} vs HB {ph_hb}"
        );
    }
}

#[test]
fn quarter_car_branches_match_fmu_steady_states() {
    // The paper's §VI car at z0 = 35 mm (strongly nonlinear sensor), with and without feedback.
    check(&[], 3.0, "hb-qc-3");
    check(&[], 12.0, "hb-qc-12");
    check(
        &["controller.alpha=2000", "sensor.force_law=2"],
        30.0,
        "hb-qc-30",
    );
}

#[test]
fn platform_branches_match_fmu_steady_states() {
    let platform = [
        "plant=1",
        "sensor.m=1.44",
        "sensor.c_rel=0",
        "sensor.c_abs=1",
        "road.z0=0.003",
    ];
    let mut a: Vec<&str> = platform.to_vec();
    a.push("sensor.lambda0=0.28");
    check(&a, 15.0, "hb-pl-15");
    let mut b: Vec<&str> = platform.to_vec();
    b.push("sensor.lambda0=0.3");
    check(&b, 25.0, "hb-pl-25");
}

#[test]
fn branch_switching_finds_the_symmetry_broken_state_the_fmu_settles_on() {
    // Near the body resonance of the §VI car the symmetric periodic state is unstable (a
    // pitchfork); the FMU, started from rest, settles on a state with a sensor offset. The
    // continuation's branch switching must find that state as a stable coexisting branch.
    use qzs_controller::analysis::freq::{compute_curve, FreqSpec};
    use qzs_controller::plants::Param;
    use qzs_model::variables::Var;
    let mut base = Config::default().system().unwrap();
    assert_eq!(base.road.z0, 0.035);
    let spec = FreqSpec::over(Param::Omega, 4.5, 6.5).with_harmonics(Some(7));
    let curve = compute_curve("switch".into(), base.clone(), &spec).unwrap();
    let w = 5.4;
    // The stable, offset states the branches hold near ω = 5.4.
    let hb = HarmonicBalance::new(7);
    let offset = |i: usize| curve.coeffs(Var::SensorU, i)[0];
    let near: Vec<usize> = (0..curve.branch.points.len())
        .filter(|&i| {
            (curve.branch.points[i].solution.omega - w).abs() < 0.05
                && curve.branch.points[i].stable() == Some(true)
                && offset(i).abs() > 1e-4
        })
        .collect();
    assert!(
        !near.is_empty(),
        "no stable symmetry-broken state near ω = {w}: {:?}",
        curve.events
    );
    // FMU from rest.
    let fmu = load();
    let mut s = fmu.instantiate("switch-fmu").unwrap();
    s.set_reals(&[("road.omega", w)]).unwrap();
    s.initialize(0.0, None).unwrap();
    let period = 2.0 * PI / w;
    let h = period / 128.0;
    s.record(&[], 300.0 * period, h).unwrap();
    let rows = s
        .record(&["body.x", "sensor.u"], 310.0 * period, h)
        .unwrap();
    let rows = &rows[..rows.len() - 1];
    let t: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    let u: Vec<f64> = rows.iter().map(|r| r[2]).collect();
    let mean_u = u.iter().sum::<f64>() / u.len() as f64;
    let (a, b) = first_harmonic(&t, &rows.iter().map(|r| r[1]).collect::<Vec<f64>>(), w);
    // Polish the nearest broken-branch state with the same offset sign at exactly ω = 5.4.
    let i = *near
        .iter()
        .min_by(|&&i, &&j| ((offset(i) - mean_u).abs()).total_cmp(&(offset(j) - mean_u).abs()))
        .unwrap();
    base.road.omega = w;
    let (c, _) = hb
        .solve(&base, &curve.branch.points[i].solution.coeffs)
        .unwrap();
    let sol = qzs_hb::HbSolution {
        omega: w,
        param: w,
        coeffs: c,
        harmonics: 7,
    };
    let cu = base.output_coeffs(&sol, Var::SensorU);
    let cx = base.output_coeffs(&sol, Var::BodyX);
    assert!(
        (cu[0] - mean_u).abs() < 1e-3 * mean_u.abs().max(1e-6) + 1e-6,
        "sensor offset: HB {} vs FMU {mean_u}",
        cu[0]
    );
    let (amp_hb, amp_fmu) = (cx[1].hypot(cx[2]), a.hypot(b));
    assert!(
        (amp_hb - amp_fmu).abs() < 1e-4 * amp_fmu,
        "body amplitude: HB {amp_hb} vs FMU {amp_fmu}"
    );
}
