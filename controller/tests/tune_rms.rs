//! `qzs tune --objective rms` against a dense grid of road runs made here: the nonlinear model
//! (the FMU's model, in process) driven over the ISO 8608 road that the FMU draws with
//! `road.source = 4`, sampled and reduced to RMS and peak force by this file's own loop.

use qzs_controller::config::Config;
use qzs_controller::progress::Progress;
use qzs_controller::tune::samples::Perf;
use qzs_controller::tune::{self, Gain, Limit, Objective, TuneSpec};
use qzs_model::sensor::Feedback;
use qzs_model::Simulation;
use rayon::prelude::*;
use std::f64::consts::PI;

/// The tuner's band [rad/s], road class (C) and speed [m/s].
const BAND: (f64, f64) = (1.0, 40.0);
const CLASS: i32 = 3;
const SPEED: f64 = 20.0;

/// The window every run is measured over: settle 60 s, then 240 s.
const SETTLE: f64 = 60.0;
const MEASURE: f64 = 240.0;

/// RMS body acceleration about its mean [m/s²] and three times the RMS actuator force [N] at
/// (α, δ) on the class-C road limited to the band, sampled 16 times per period of 40 rad/s.
fn road_truth(alpha: f64, delta: f64) -> Option<(f64, f64)> {
    let mut cfg = Config::default();
    let k = 1.0 / (2.0 * PI * SPEED);
    for (name, v) in [
        ("road.source", 4.0),
        ("road.iso.class", CLASS as f64),
        ("road.iso.speed", SPEED),
        ("road.iso.n_min", BAND.0 * k),
        ("road.iso.n_max", BAND.1 * k),
    ] {
        cfg.set_value(name, v).unwrap();
    }
    let mut p = cfg.parameters().unwrap();
    p.feedback = Feedback { alpha, delta };
    let mut sim = Simulation::new(p, 0.0);
    let h = 2.0 * PI / (16.0 * BAND.1);
    let n = (MEASURE / h).round() as usize + 1;
    let (mut sum, mut sum2, mut force2) = (0.0, 0.0, 0.0);
    for i in 0..n {
        sim.advance_to(SETTLE + i as f64 * h).ok()?;
        let o = sim.outputs();
        sum += o.body_a;
        sum2 += o.body_a * o.body_a;
        force2 += o.actuator_g * o.actuator_g;
    }
    let mean = sum / n as f64;
    let rms = (sum2 / n as f64 - mean * mean).max(0.0).sqrt();
    Some((rms, 3.0 * (force2 / n as f64).sqrt()))
}

fn rms_spec(free: Vec<Gain>, limit: f64) -> TuneSpec {
    TuneSpec {
        bounds: [(-10_000.0, 50_000.0), (-10_000.0, 10_000.0)],
        band: BAND,
        objective: Objective::Rms {
            output: Perf::Accel,
            class: CLASS,
            speed: SPEED,
        },
        max_iterations: 60,
        scan: 11,
        ..TuneSpec::new(free).with_limit(Limit::MaxForce, limit)
    }
}

#[test]
fn rms_alpha_with_a_force_limit_reaches_the_dense_grid_of_road_runs() {
    let t = tune::tune(
        &rms_spec(vec![Gain::Alpha], 1500.0),
        &Config::default(),
        Progress::Hidden,
    )
    .unwrap();
    let alpha = t.gains()[0];
    // The tuner measures what this file measures, at its result.
    let (rms, force) = road_truth(alpha, 0.0).expect("the tuned loop runs");
    assert!(
        (rms - t.best.objective).abs() <= 1e-6 * rms,
        "tuned objective {} vs the road run here {rms}",
        t.best.objective
    );
    assert!(
        force <= 1500.0 * (1.0 + 1e-4),
        "force {force} N over the limit"
    );
    // Dense grid over the stable part of the bounds (500 N/m apart).
    let grid: Vec<(f64, f64, f64)> = (0..=120)
        .into_par_iter()
        .filter_map(|i| {
            let a = i as f64 * 500.0 - 10_000.0;
            tune::linear_stability(&Config::default(), &[a, 0.0]).ok()?;
            road_truth(a, 0.0).map(|(r, f)| (a, r, f))
        })
        .collect();
    let best = grid
        .iter()
        .filter(|p| p.2 <= 1500.0)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .expect("a feasible grid point");
    assert!(
        rms <= best.1 * 1.005,
        "tuned RMS {rms} m/s² at α = {alpha} vs grid {} at α = {}",
        best.1,
        best.0
    );
    // Converged only when no ±1 % probe is feasible and better.
    if t.stop == tune::StopReason::Converged {
        for p in t.optimality.iter().filter(|p| p.near) {
            assert!(!(p.feasible && p.objective < t.best.objective * (1.0 - 1e-4)));
        }
    }
}

#[test]
fn rms_alpha_and_delta_beat_every_alpha_alone_and_hold_the_limit() {
    let t = tune::tune(
        &rms_spec(vec![Gain::Alpha, Gain::Delta], 1500.0),
        &Config::default(),
        Progress::Hidden,
    )
    .unwrap();
    let g = t.gains();
    let (rms, force) = road_truth(g[0], g[1]).expect("the tuned loop runs");
    assert!((rms - t.best.objective).abs() <= 1e-6 * rms);
    assert!(
        force <= 1500.0 * (1.0 + 1e-4),
        "force {force} N over the limit"
    );
    // A second gain can only help: no better than the α-alone grid would be a failure.
    let alone: f64 = (0..=60)
        .into_par_iter()
        .filter_map(|i| {
            let a = i as f64 * 1000.0 - 10_000.0;
            tune::linear_stability(&Config::default(), &[a, 0.0]).ok()?;
            road_truth(a, 0.0).filter(|p| p.1 <= 1500.0).map(|p| p.0)
        })
        .reduce(|| f64::INFINITY, f64::min);
    assert!(rms < alone, "α+δ {rms} vs α alone {alone}");
    // A grid around the result (±20 % of each gain, 9 × 9): none feasible and better by
    // more than 0.5 %.
    let near: Vec<(f64, f64, f64, f64)> = (0..81)
        .into_par_iter()
        .filter_map(|k| {
            let (i, j) = ((k / 9) as f64 - 4.0, (k % 9) as f64 - 4.0);
            let (a, d) = (g[0] * (1.0 + 0.05 * i), g[1] * (1.0 + 0.05 * j));
            tune::linear_stability(&Config::default(), &[a, d]).ok()?;
            road_truth(a, d).map(|(r, f)| (a, d, r, f))
        })
        .collect();
    for p in near.iter().filter(|p| p.3 <= 1500.0) {
        assert!(
            p.2 >= rms * (1.0 - 0.005),
            "({}, {}) reaches {} < tuned {rms} under the limit",
            p.0,
            p.1,
            p.2
        );
    }
}
