//! Benchmark (not a test): `qzs tune`'s search on the paper's car under a 1500 N force limit
//! (α alone and α + δ, harmonic-balance sampler, band 1–40 rad/s), against a dense grid over
//! α of the same verified objective, refined until its best point is as good as the tuner's
//! (equal optimum; at most 161 points, the last grid is printed either way). Prints times and
//! evaluations, and their ratios, all measured in this run.

use qzs_controller::config::Config;
use qzs_controller::progress::Progress;
use qzs_controller::tune::evaluate::Evaluator;
use qzs_controller::tune::samples::Sampler;
use qzs_controller::tune::{self, Gain, Limit, Objective, TuneSpec};
use std::time::Instant;

fn spec(free: Vec<Gain>) -> TuneSpec {
    let scan = tune::DEFAULT_SCAN[free.len() - 1];
    TuneSpec {
        free,
        bounds: [Gain::Alpha.default_bounds(), Gain::Delta.default_bounds()],
        band: (1.0, 40.0),
        samples: 200,
        objective: Objective::Peak,
        limits: vec![(Limit::MaxForce, 1500.0)],
        sampler: Sampler::Hb,
        harmonics: 5,
        tolerance: 1e-4,
        max_iterations: 100,
        scan,
        within_validity: false,
        scenarios: vec![],
    }
}

/// The best feasible α on a grid of `n` points over the bounds: (objective, α), each point
/// evaluated afresh.
fn grid(s: &TuneSpec, cfg: &Config, n: usize) -> (f64, f64) {
    let ev = Evaluator::new(s, cfg, Progress::Hidden).expect("the spec is valid");
    let (lo, hi) = s.bounds[0];
    let gains: Vec<[f64; 2]> = (0..n)
        .map(|i| [lo + (hi - lo) * i as f64 / (n - 1) as f64, 0.0])
        .collect();
    ev.evaluate_all(&gains)
        .expect("evaluations run")
        .iter()
        .filter(|e| e.feasible(s))
        .map(|e| (e.objective, e.gains[0]))
        .fold(
            (f64::INFINITY, f64::NAN),
            |b, x| if x.0 < b.0 { x } else { b },
        )
}

fn main() {
    let cfg = Config::default();
    println!(
        "{:<12} {:>9} {:>7} {:>11} {:>10} {:>9} {:>7} {:>8}",
        "gains", "tune s", "points", "objective", "grid s", "grid pts", "time ×", "points ×"
    );
    for free in [vec![Gain::Alpha], vec![Gain::Alpha, Gain::Delta]] {
        let s = spec(free.clone());
        let start = Instant::now();
        let t = tune::tune(&s, &cfg, Progress::Hidden).expect("tuning runs");
        let secs = start.elapsed().as_secs_f64();
        let objective = t.best.objective;
        let name = if free.len() == 1 {
            "alpha"
        } else {
            "alpha,delta"
        };
        if free.len() > 1 {
            println!(
                "{name:<12} {secs:>9.1} {:>7} {objective:>11.6} {:>10} {:>9} {:>7} {:>8}",
                t.evaluations, "-", "-", "-", "-"
            );
            continue;
        }
        // Refine the grid until its best point is within 0.1 % of the tuner's objective.
        let mut n = 11;
        let (grid_s, grid_n, grid_best) = loop {
            let start = Instant::now();
            let (g, _) = grid(&s, &cfg, n);
            let secs = start.elapsed().as_secs_f64();
            if g <= objective * (1.0 + 1e-3) || n >= 161 {
                break (secs, n, g);
            }
            n = 2 * n - 1;
        };
        println!("dense grid over α: best feasible {grid_best:.6} with {grid_n} points (the tuner: {objective:.6})");
        println!(
            "{name:<12} {secs:>9.1} {:>7} {objective:>11.6} {grid_s:>10.1} {grid_n:>9} {:>7.1} {:>8.1}",
            t.evaluations,
            grid_s / secs,
            grid_n as f64 / t.evaluations as f64
        );
    }
}
