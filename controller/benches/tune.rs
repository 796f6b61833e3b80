//! Benchmark (not a test): `qzs tune`'s optimisation (α of the paper's car, peak objective,
//! 300 N force limit) with the linear and the harmonic-balance samplers, against a dense grid
//! over α evaluated with the same sampler on the same sample frequencies, refined until its best
//! point is as good as the tuner's (equal accuracy). Prints times and evaluations as ratios,
//! all measured in this one run.

use qzs_controller::config::Config;
use qzs_controller::progress::Progress;
use qzs_controller::tune::samples::{sample, Sampler};
use qzs_controller::tune::{self, step, Gain, Limit, Objective, TuneSpec};
use std::time::Instant;

fn spec(sampler: Sampler) -> TuneSpec {
    TuneSpec {
        free: vec![Gain::Alpha],
        bounds: [(0.0, 20_000.0), (0.0, 10_000.0)],
        band: (1.0, 40.0),
        samples: 200,
        objective: Objective::Peak,
        limits: vec![(Limit::MaxForce, 300.0)],
        sampler,
        harmonics: 5,
        tolerance: 1e-4,
        max_iterations: 60,
    }
}

/// The best feasible α on a grid of `n` points (objective, α), each point sampled afresh.
fn grid(s: &TuneSpec, cfg: &Config, omegas: &[f64], n: usize) -> (f64, f64) {
    let z0 = cfg.harmonic_road().z0;
    let (lo, hi) = s.bounds[0];
    (0..n)
        .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
        .filter_map(|a| {
            let g = [a, 0.0];
            let samples = sample(
                &s.sampler,
                cfg,
                &g,
                omegas,
                s.harmonics,
                Progress::Hidden,
                None,
            )
            .ok()?;
            let force = step::limit_value(&samples, Limit::MaxForce, z0, cfg, &g);
            (force <= 300.0).then(|| (step::peak(&samples, &g).0, a))
        })
        .fold(
            (f64::INFINITY, f64::NAN),
            |b, x| if x.0 < b.0 { x } else { b },
        )
}

fn main() {
    let cfg = Config::default();
    println!(
        "{:<10} {:>10} {:>8} {:>12} {:>12} {:>10} {:>12} {:>8} {:>8}",
        "sampler",
        "tune ms",
        "evals",
        "objective",
        "grid ms",
        "grid pts",
        "grid evals",
        "time ×",
        "evals ×"
    );
    for sampler in [Sampler::Linear, Sampler::Hb] {
        let s = spec(sampler);
        let mut best = f64::INFINITY;
        let mut t = None;
        for _ in 0..3 {
            let start = Instant::now();
            t = Some(tune::tune(&s, &cfg, Progress::Hidden).expect("tuning runs"));
            best = best.min(start.elapsed().as_secs_f64());
        }
        let t = t.expect("three runs");
        let omegas: Vec<f64> = t.after.iter().map(|x| x.omega).collect();
        let objective = step::peak(&t.after, &t.gains).0;
        // Refine the grid until its best point is within 0.1 % of the tuner's objective.
        let mut n = 11;
        let (grid_s, grid_n) = loop {
            let start = Instant::now();
            let (g, _) = grid(&s, &cfg, &omegas, n);
            let secs = start.elapsed().as_secs_f64();
            if g <= objective * (1.0 + 1e-3) || n > 20_000 {
                break (secs, n);
            }
            n = 2 * n - 1;
        };
        let grid_evals = grid_n * omegas.len();
        println!(
            "{:<10} {:>10.1} {:>8} {:>12.6} {:>12.1} {:>10} {:>12} {:>8.0} {:>8.0}",
            s.sampler.name(),
            best * 1e3,
            t.evaluations,
            objective,
            grid_s * 1e3,
            grid_n,
            grid_evals,
            grid_s / best,
            grid_evals as f64 / t.evaluations as f64
        );
    }
}
