//! Benchmark (not a test): a 500-point harmonic-balance continuation curve (H = 5) for each
//! plant, against the same curve by steady-state time simulation at equal accuracy (first
//! harmonic settled to 1e-4), timed in one run. Run with `cargo bench -p qzs-controller`.

use qzs_controller::analysis::run::first_harmonic;
use qzs_controller::config::Config;
use qzs_controller::plants::{Param, PlantFamily, PlantSystem};
use qzs_hb::continuation::{continue_branch, Family, Settings};
use qzs_hb::HarmonicBalance;
use qzs_model::excitation::CosineSum;
use qzs_model::{RoadSource, Simulation};
use std::f64::consts::PI;
use std::time::Instant;

/// A continuation curve over ω ∈ [from, to] with about `points` points; returns (points, seconds).
fn hb_curve(sys: &PlantSystem, from: f64, to: f64, target: usize) -> (usize, f64, Vec<f64>) {
    let hb = HarmonicBalance::new(5);
    let family = PlantFamily {
        base: sys.clone(),
        param: Param::Omega,
    };
    let guess = family.system(from).solve(&hb).unwrap().coeffs;
    // Calibrate the step so the curve has about `target` points, then time a fresh run.
    let mut s = Settings::new(from, to);
    let n0 = continue_branch(&hb, &family, &guess, s)
        .unwrap()
        .points
        .len();
    s.control.max_step *= n0 as f64 / target as f64;
    s.control.step = s.control.max_step.min(s.control.step);
    let mut best = f64::INFINITY;
    let mut result = (0, vec![]);
    for _ in 0..5 {
        let start = Instant::now();
        let b = continue_branch(&hb, &family, &guess, s).unwrap();
        best = best.min(start.elapsed().as_secs_f64());
        result = (
            b.points.len(),
            b.points.iter().map(|p| p.solution.omega).collect(),
        );
    }
    (result.0, best, result.1)
}

/// Steady-state first-harmonic amplitude of the body at ω by time simulation from rest,
/// settled when two successive 10-period windows agree to 1e-4.
fn time_domain_point(base: &qzs_model::Parameters, z0: f64, omega: f64) -> (f64, usize) {
    let mut p = base.clone();
    p.road = RoadSource::Cosines(CosineSum::harmonic(z0, omega));
    let mut sim = Simulation::new(p, 0.0);
    let period = 2.0 * PI / omega;
    let n = 32;
    let mut prev = f64::NAN;
    for window in 1..=400 {
        let (mut t, mut y) = (Vec::with_capacity(10 * n), Vec::with_capacity(10 * n));
        for k in 0..10 * n {
            let tk = ((window - 1) * 10 * n + k) as f64 * period / n as f64;
            sim.advance_to(tk).unwrap();
            t.push(tk);
            y.push(sim.state[2]);
        }
        let (a, b) = first_harmonic(&t, &y, omega);
        let amp = a.hypot(b);
        if (amp - prev).abs() <= 1e-4 * amp {
            return (amp, window * 10);
        }
        prev = amp;
    }
    (prev, 4000)
}

fn main() {
    let qc = Config::default();
    let pl = Config::from_sources(
        None,
        &[
            "plant=1".into(),
            "sensor.m=1.44".into(),
            "sensor.c_rel=0".into(),
            "sensor.c_abs=1".into(),
            "road.z0=0.003".into(),
            "sensor.lambda0=0.28".into(),
        ],
    )
    .unwrap();
    println!(
        "{:<34} {:>7} {:>10} {:>10} {:>14} {:>8}",
        "plant (ω range)", "points", "HB ms", "µs/point", "time-domain ms", "ratio"
    );
    for (name, cfg, from, to) in [
        ("quarter car §VI (1–40 rad/s)", qc, 1.0, 40.0),
        ("platform §IV λ0 = 0.28 (1–60 rad/s)", pl, 1.0, 60.0),
    ] {
        let sys: PlantSystem = cfg.system().unwrap();
        let (params, z0) = (sys.params.clone(), sys.road.z0);
        let (points, hb_s, omegas) = hb_curve(&sys, from, to, 500);
        let start = Instant::now();
        let mut periods = 0;
        for &w in &omegas {
            periods += time_domain_point(&params, z0, w).1;
        }
        let td_s = start.elapsed().as_secs_f64();
        println!(
            "{:<34} {:>7} {:>10.2} {:>10.1} {:>14.0} {:>8.0}   ({} periods simulated)",
            name,
            points,
            hb_s * 1e3,
            hb_s / points as f64 * 1e6,
            td_s * 1e3,
            td_s / hb_s,
            periods
        );
    }
}
