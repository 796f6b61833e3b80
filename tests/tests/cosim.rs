//! Co-simulation runs of the packed FMU through the `fmi` crate, checked against closed-form
//! references and against themselves under different communication schedules.

use fmi::traits::FmiStatus;
use nalgebra::Complex;
use qzs_controller::fmu::Session;
use qzs_integration_tests::load;

const OUT: [&str; 4] = ["body.x", "wheel.x", "sensor.x", "sensor.u"];

/// Runs a started session for `t_end` seconds at step `h` and returns rows [t, OUT…].
fn run(s: &mut Session, t_end: f64, h: f64) -> Vec<Vec<f64>> {
    s.record(&OUT, t_end, h).expect("simulation runs")
}

/// Checks every recorded row against `expected(t)` (one value per `OUT`) to 1e-6 of `amp`.
fn assert_follows(rows: &[Vec<f64>], amp: f64, label: &str, expected: impl Fn(f64) -> [f64; 4]) {
    for row in rows {
        let t = row[0];
        let want = expected(t);
        for (j, name) in OUT.iter().enumerate() {
            let err = (row[j + 1] - want[j]).abs() / amp;
            assert!(
                err < 1e-6,
                "{label}{name} at t = {t}: {} vs {} (relative {err:.2e})",
                row[j + 1],
                want[j]
            );
        }
    }
}

#[test]
fn quarter_car_small_amplitude_follows_the_closed_form_linear_response() {
    // λ0 = 0.25 (β = 100 N/m), feedback on (α and δ); z0 = 5 µm keeps the cubic sensor terms ~1e-7 of
    // the linear ones. Started on the analytic steady state, the FMU must stay on it.
    let (m1, m2, m3) = (100.0, 1000.0, 1.0);
    let (k1, c1, k2, c2) = (101.1e3, 20.0, 42.7e3, 1095.0);
    let (kk2, k3, l0, lambda0, c3) = (300.0, 100.0, 0.5, 0.25, 2.0);
    let beta: f64 = kk2 + 2.0 * k3 - 2.0 * k3 * l0 / (l0 - lambda0);
    // g = α·y + δ·ẏ with y = x2 − x3: +g on the wheel, −g on the body.
    let (alpha, delta, z0, w) = (300.0, 150.0, 5e-6, 6.0);
    let car = qzs_reference::LinearCar {
        masses: [m1, m2, m3],
        tyre: (k1, c1),
        suspension: (k2, c2),
        sensor: (beta, c3),
        gains: (alpha, delta),
    };
    let x = car.response(w, z0);
    for law in [1, 2] {
        let fmu = load();
        let mut s = fmu.instantiate(&format!("linear-qc-{law}")).unwrap();
        s.set_integers(&[("plant", 2), ("sensor.force_law", law)])
            .unwrap();
        s.set_reals(&[
            ("sensor.lambda0", lambda0),
            ("controller.alpha", alpha),
            ("controller.delta", delta),
            ("road.z0", z0),
            ("road.omega", w),
            ("wheel.x0", x[0].re),
            ("wheel.v0", -w * x[0].im),
            ("body.x0", x[1].re),
            ("body.v0", -w * x[1].im),
            ("sensor.x0", x[2].re),
            ("sensor.v0", -w * x[2].im),
        ])
        .unwrap();
        s.initialize(0.0, None).unwrap();
        let amp = x.iter().map(|v| v.norm()).fold(0.0, f64::max);
        let e = |v: Complex<f64>, t: f64| (v * Complex::new(0.0, w * t).exp()).re;
        assert_follows(&run(&mut s, 5.0, 1e-3), amp, &format!("law {law}, "), |t| {
            [e(x[1], t), e(x[0], t), e(x[2], t), e(x[2] - x[1], t)]
        });
    }
}

#[test]
fn platform_small_amplitude_follows_the_closed_form_linear_response() {
    // Paper §IV platform with a linear support (k_cubic = 0), λ0 = 0.25 (β = 100 N/m), sensor
    // damped to the inertial frame, near the platform resonance.
    let (mm1, mm2, kl, c1, c2) = (15.0, 1.44, 5000.0, 2.0, 1.0);
    let beta = 100.0;
    let (alpha, z0, w) = (150.0, 1e-5, 20.0);
    let x = qzs_reference::LinearPlatform {
        masses: [mm1, mm2],
        support: (kl, c1),
        sensor: (beta, c2),
        alpha,
    }
    .response(w, z0);
    let fmu = load();
    let mut s = fmu.instantiate("linear-platform").unwrap();
    s.set_integers(&[("plant", 1)]).unwrap();
    s.set_reals(&[
        ("sensor.m", mm2),
        ("sensor.c_rel", 0.0),
        ("sensor.c_abs", c2),
        ("sensor.lambda0", 0.25),
        ("platform.k_cubic", 0.0),
        ("controller.alpha", alpha),
        ("road.z0", z0),
        ("road.omega", w),
        ("body.x0", x[0].re),
        ("body.v0", -w * x[0].im),
        ("sensor.x0", x[1].re),
        ("sensor.v0", -w * x[1].im),
    ])
    .unwrap();
    s.initialize(0.0, None).unwrap();
    let amp = x.iter().map(|v| v.norm()).fold(0.0, f64::max);
    let e = |v: Complex<f64>, t: f64| (v * Complex::new(0.0, w * t).exp()).re;
    assert_follows(&run(&mut s, 5.0, 1e-3), amp, "", |t| {
        [
            e(x[0], t),
            z0 * (w * t).cos(),
            e(x[1], t),
            e(x[1] - x[0], t),
        ]
    });
}

#[test]
fn results_do_not_depend_on_the_communication_step() {
    // The paper's nonlinear quarter car at z0 = 35 mm near the body resonance.
    let fmu = load();
    let mut reference = None;
    for (k, h) in [1e-3, 1e-2, 0.1, 0.5].into_iter().enumerate() {
        let mut s = fmu.instantiate(&format!("step-{k}")).unwrap();
        s.set_reals(&[("controller.alpha", 1000.0), ("road.omega", 5.5)])
            .unwrap();
        s.initialize(0.0, None).unwrap();
        let rows = run(&mut s, 4.0, h);
        let last = rows.last().unwrap().clone();
        assert!((last[0] - 4.0).abs() < 1e-12);
        match &reference {
            None => reference = Some(last),
            Some(r) => {
                for j in 1..last.len() {
                    let scale = r[1..].iter().fold(0.0f64, |m, v| m.max(v.abs()));
                    assert!(
                        (last[j] - r[j]).abs() < 1e-7 * scale,
                        "h = {h}: {} {} vs {}",
                        OUT[j - 1],
                        last[j],
                        r[j]
                    );
                }
            }
        }
    }
    // An irregular schedule lands on the same state too.
    let mut s = fmu.instantiate("step-irregular").unwrap();
    s.set_reals(&[("controller.alpha", 1000.0), ("road.omega", 5.5)])
        .unwrap();
    s.initialize(0.0, None).unwrap();
    for h in [0.3, 0.0007, 1.2, 0.4993, 0.25, 1.75] {
        s.step(h).unwrap();
    }
    let vrs: Vec<u32> = OUT.iter().map(|n| fmu.vr(n).unwrap()).collect();
    let v = s.get_reals(&vrs).unwrap();
    let r = reference.unwrap();
    for j in 0..v.len() {
        assert!(
            (v[j] - r[j + 1]).abs() < 1e-7 * r[1].abs().max(1e-3),
            "irregular schedule: {} {} vs {}",
            OUT[j],
            v[j],
            r[j + 1]
        );
    }
}

#[test]
fn fmu_states_and_serialized_states_reproduce_the_trajectory_exactly() {
    let fmu = load();
    let mut s = fmu.instantiate("state-a").unwrap();
    s.set_integers(&[("road.source", 3), ("road.seed", 42)])
        .unwrap();
    s.set_reals(&[("controller.alpha", 700.0), ("road.random.rms", 0.01)])
        .unwrap();
    s.initialize(0.0, None).unwrap();
    run(&mut s, 1.0, 1e-3);
    let saved = s.instance.get_fmu_state().unwrap();
    let bytes = s.instance.serialize_fmu_state(&saved).unwrap();
    let first = run(&mut s, 2.0, 1e-3);
    // Restore in the same instance.
    assert!(s.instance.set_fmu_state(&saved).ok().is_ok());
    s.time = 1.0;
    let again = run(&mut s, 2.0, 1e-3);
    assert_eq!(first, again, "restored state must replay bit for bit");
    // Deserialise into a fresh instance that was never initialised.
    let mut t = fmu.instantiate("state-b").unwrap();
    let restored = t.instance.deserialize_fmu_state(&bytes).unwrap();
    assert!(t.instance.set_fmu_state(&restored).ok().is_ok());
    t.time = 1.0;
    let third = run(&mut t, 2.0, 1e-3);
    assert_eq!(first, third, "deserialised state must replay bit for bit");
    // Damaged bytes are refused.
    let mut flipped = bytes.clone();
    flipped[200] ^= 0x40;
    assert!(t.instance.deserialize_fmu_state(&flipped).is_err());
    assert!(t
        .instance
        .deserialize_fmu_state(&bytes[..bytes.len() - 1])
        .is_err());
    let mut version = bytes.clone();
    version[8] = 9;
    assert!(t.instance.deserialize_fmu_state(&version).is_err());
    assert!(t.instance.deserialize_fmu_state(&[]).is_err());
    let messages: Vec<String> = t.messages().into_iter().map(|m| m.text).collect();
    assert!(
        messages.iter().any(|m| m.contains("checksum")),
        "{messages:?}"
    );
    assert!(
        messages.iter().any(|m| m.contains("format version 9")),
        "{messages:?}"
    );
}

#[test]
fn instances_are_independent() {
    let fmu = load();
    let solo = |alpha: f64, name: &str| {
        let mut s = fmu.instantiate(name).unwrap();
        s.set_reals(&[("controller.alpha", alpha)]).unwrap();
        s.initialize(0.0, None).unwrap();
        run(&mut s, 1.0, 1e-2)
    };
    let a_alone = solo(0.0, "solo-a");
    let b_alone = solo(3000.0, "solo-b");
    let mut a = fmu.instantiate("pair-a").unwrap();
    let mut b = fmu.instantiate("pair-b").unwrap();
    a.set_reals(&[("controller.alpha", 0.0)]).unwrap();
    b.set_reals(&[("controller.alpha", 3000.0)]).unwrap();
    a.initialize(0.0, None).unwrap();
    b.initialize(0.0, None).unwrap();
    let vrs: Vec<u32> = OUT.iter().map(|n| fmu.vr(n).unwrap()).collect();
    let row = |s: &mut Session| {
        let mut r = vec![s.time];
        r.extend(s.get_reals(&vrs).unwrap());
        r
    };
    let (mut ra, mut rb) = (vec![row(&mut a)], vec![row(&mut b)]);
    for k in 1..=100 {
        // The same communication points as Session::record uses.
        let target = k as f64 * 1e-2;
        for (s, rows) in [(&mut a, &mut ra), (&mut b, &mut rb)] {
            let h = target - s.time;
            s.step(h).unwrap();
            s.time = target;
            rows.push(row(s));
        }
    }
    assert_eq!(
        ra, a_alone,
        "instance a, interleaved with b, must match its solo run exactly"
    );
    assert_eq!(
        rb, b_alone,
        "instance b, interleaved with a, must match its solo run exactly"
    );
    assert_ne!(a_alone.last(), b_alone.last());
}

#[test]
fn random_and_iso_roads_are_reproducible_from_the_seed() {
    let fmu = load();
    let road = |source: i32, seed: i32, name: &str| {
        let mut s = fmu.instantiate(name).unwrap();
        s.set_integers(&[("road.source", source), ("road.seed", seed)])
            .unwrap();
        s.initialize(0.0, None).unwrap();
        s.record(&["road.z", "body.x"], 2.0, 1e-2).unwrap()
    };
    for source in [3, 4] {
        let a = road(source, 5, &format!("seed-{source}-a"));
        let b = road(source, 5, &format!("seed-{source}-b"));
        let c = road(source, 6, &format!("seed-{source}-c"));
        assert_eq!(a, b, "source {source}: same seed, same signal");
        assert_ne!(a, c, "source {source}: different seed, different signal");
        assert!(
            a.iter().any(|r| r[1].abs() > 1e-4),
            "source {source}: the road moves"
        );
    }
}

/// The random and ISO roads are sampled on a grid and interpolated (O(1) per evaluation):
/// the FMU's road is the seeded cosine sum, summed here term by term, to 1e-10 m under any
/// communication schedule, and the response does not depend on the schedule.
#[test]
fn gridded_roads_are_the_seeded_cosine_sums_under_any_schedule() {
    use qzs_model::excitation::CosineSum;
    let fmu = load();
    let random = CosineSum::band_limited_random(0.003, 15.0, 65.0, 256, 11);
    let iso = CosineSum::iso8608(3, 20.0, 0.011, 2.83, 2000, 11);
    for (source, sum) in [(3, random), (4, iso)] {
        let run = |h: f64| {
            let mut s = fmu.instantiate(&format!("grid-{source}-{h}")).unwrap();
            s.set_integers(&[
                ("road.source", source),
                ("road.seed", 11),
                ("road.random.components", sum.terms.len() as i32),
            ])
            .unwrap();
            s.initialize(0.0, None).unwrap();
            s.record(&["road.z", "body.x"], 3.0, h).unwrap()
        };
        let (coarse, fine) = (run(0.01), run(0.0025));
        for row in coarse.iter().chain(&fine) {
            let exact = sum.eval(row[0]).0;
            assert!(
                (row[1] - exact).abs() < 1e-10,
                "source {source}, t = {}: road.z {} against the sum {exact}",
                row[0],
                row[1]
            );
        }
        let scale = coarse.iter().map(|r| r[2].abs()).fold(0.0, f64::max);
        assert!(scale > 1e-4, "source {source}: the body moves");
        for (k, row) in coarse.iter().enumerate() {
            let other = &fine[4 * k];
            assert!((row[0] - other[0]).abs() < 1e-12);
            assert!(
                (row[2] - other[2]).abs() < 1e-6 * scale,
                "source {source}, t = {}: body.x {} at 10 ms steps, {} at 2.5 ms",
                row[0],
                row[2],
                other[2]
            );
        }
    }
}
