//! Benchmark (not a test): `qzs tune` on the paper's car under a 1500 N force limit
//! (harmonic-balance sampler, band 1–40 rad/s): α alone and α + δ, α robust over three road
//! amplitudes, and a 10-point trade-off front of α over the force limit; each timed for the
//! search and for the verification (harmonic balance with H by the convergence check, then the
//! FMU) as `qzs tune` runs them. α alone is also set against a dense grid over α of the same
//! verified objective, refined until its best point is as good as the tuner's (equal optimum; at
//! most 161 points, the last grid is printed either way). Everything is measured in this run;
//! the targets of the tuner issue (2 s, 5 s, 15 s, 60 s including verification) are printed as
//! ratios.

use qzs_controller::config::Config;
use qzs_controller::progress::Progress;
use qzs_controller::tune::evaluate::Evaluator;
use qzs_controller::tune::samples::{FmuNames, FmuSampler};
use qzs_controller::tune::{self, verify, Gain, Gains, Limit, TuneSpec};
use std::time::Instant;

fn spec(free: Vec<Gain>) -> TuneSpec {
    TuneSpec::new(free).with_limit(Limit::MaxForce, 1500.0)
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

/// The verification `qzs tune` runs on a result: harmonic balance, then the FMU; seconds.
fn verification(s: &TuneSpec, cfg: &Config, t: &tune::Tuned) -> f64 {
    let start = Instant::now();
    let g = &t.gains();
    let (_, e) =
        verify::hb_check(s, cfg, g, Some(&t.best)).expect("the harmonic-balance check runs");
    let target = FmuSampler {
        path: qzs_controller::fmu::locate(Some(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../target/fmu/QzsSensor.fmu"
        ))))
        .expect("the FMU is built (cargo run --release -p qzs-model-description)"),
        names: FmuNames::default(),
        settle: 60.0,
        runner: qzs_controller::experiments::Runner::new(
            qzs_controller::experiments::Backend::Threads,
        ),
    };
    verify::fmu_check(&target, s, cfg, g, Some(&e)).expect("the FMU check runs");
    start.elapsed().as_secs_f64()
}

/// One timed tuning: (search s, verification s, evaluations, objective, gains).
fn timed(s: &TuneSpec, cfg: &Config) -> (f64, f64, usize, f64, Gains) {
    let start = Instant::now();
    let t = tune::tune(s, cfg, Progress::Hidden).expect("tuning runs");
    let search = start.elapsed().as_secs_f64();
    let check = verification(s, cfg, &t);
    (search, check, t.evaluations, t.best.objective, t.gains())
}

/// The row of one case against its target [s].
fn row(name: &str, (search, check, points, objective): (f64, f64, usize, f64), target: f64) {
    let total = search + check;
    println!(
        "{name:<22} {search:>8.1} {check:>8.1} {total:>8.1} {points:>7} {objective:>11.6} {target:>8.0} {:>8.1}",
        total / target
    );
}

fn main() {
    let cfg = Config::default();
    println!(
        "{:<22} {:>8} {:>8} {:>8} {:>7} {:>11} {:>8} {:>8}",
        "case", "search s", "verify s", "total s", "points", "objective", "target s", "× target"
    );
    let alpha = spec(vec![Gain::Alpha]);
    let (search, check, points, objective, _) = timed(&alpha, &cfg);
    row("alpha", (search, check, points, objective), 2.0);
    let both = spec(vec![Gain::Alpha, Gain::Delta]);
    let (s2, c2, p2, o2, _) = timed(&both, &cfg);
    row("alpha,delta", (s2, c2, p2, o2), 5.0);
    let mut robust = alpha.clone();
    robust.scenarios = [0.015, 0.025, 0.035]
        .iter()
        .map(|&z0| vec![("road.z0".to_string(), z0)])
        .collect();
    let (s3, c3, p3, o3, _) = timed(&robust, &cfg);
    row("alpha, 3 road levels", (s3, c3, p3, o3), 15.0);
    let values: Vec<f64> = (0..10).map(|k| 500.0 + 2000.0 * k as f64 / 9.0).collect();
    let start = Instant::now();
    let front = tune::front::front(&alpha, &cfg, Limit::MaxForce, &values, Progress::Hidden)
        .expect("the front runs");
    let front_s = start.elapsed().as_secs_f64();
    let last = front.last().map_or(f64::NAN, |p| p.objective.after);
    // The front verifies each point by harmonic balance as it goes: one total.
    row(
        "alpha front, 10 limits",
        (front_s, 0.0, values.len(), last),
        60.0,
    );
    dense_grid(&alpha, &cfg, search, points, objective);
}

/// α alone against a dense grid of the same verified objective at equal optimum.
fn dense_grid(s: &TuneSpec, cfg: &Config, secs: f64, points: usize, objective: f64) {
    // Refine the grid until its best point is within 0.1 % of the tuner's objective.
    let mut n = 11;
    let (grid_s, grid_n, grid_best) = loop {
        let start = Instant::now();
        let (g, _) = grid(s, cfg, n);
        let grid_secs = start.elapsed().as_secs_f64();
        if g <= objective * (1.0 + 1e-3) || n >= 161 {
            break (grid_secs, n, g);
        }
        n = 2 * n - 1;
    };
    println!(
        "dense grid over α: best feasible {grid_best:.6} with {grid_n} points in {grid_s:.1} s; \
         the tuner's search: {objective:.6} with {points} points in {secs:.1} s \
         (time ×{:.1}, points ×{:.1})",
        grid_s / secs,
        grid_n as f64 / points as f64
    );
}
