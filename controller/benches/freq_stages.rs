//! Benchmark (not a test): `qzs freq` over its default band (1–40 rad/s, the default quarter
//! car), stage by stage, in one run and in process (no process start or output): the
//! continuation alone (H = 5), with the Floquet multipliers, with the folds, bifurcations and
//! sweeps (landing simulations included), and the full default with the convergence check in H
//! (where H = 5 fails it, that stage makes the whole curve again at the next H and checks it
//! too; the H chosen is printed). Each stage's time is the difference to the one before; shares
//! are of the full run. Best of three for each. Run with `cargo bench -p qzs-controller --bench freq_stages`.

use qzs_controller::analysis::freq::{complete_curve, compute_curve, periodic_curve, FreqSpec};
use qzs_controller::config::Config;
use qzs_controller::plants::Param;
use std::time::Instant;

/// Best of three wall times [s] of `f`, with its last result (the curve's point count and H).
fn best_of_three(f: impl Fn() -> (usize, usize)) -> (f64, (usize, usize)) {
    let mut best = f64::INFINITY;
    let mut points = (0, 0);
    for _ in 0..3 {
        let start = Instant::now();
        points = f();
        best = best.min(start.elapsed().as_secs_f64());
    }
    (best, points)
}

fn main() {
    let base = Config::default()
        .system()
        .expect("the default config is valid");
    let full = FreqSpec::over(Param::Omega, 1.0, 40.0);
    let at_h5 = full.clone().unchecked();
    let bare = at_h5.clone().with_stability(false);
    let label = || "bench".to_string();
    let points =
        |c: qzs_controller::analysis::freq::Curve| (c.branch.points.len(), c.branch.harmonics);
    let runs = [
        (
            "continuation (H = 5, no stability)",
            best_of_three(|| points(periodic_curve(label(), base.clone(), &bare).unwrap())),
        ),
        (
            "+ Floquet multipliers",
            best_of_three(|| points(periodic_curve(label(), base.clone(), &at_h5).unwrap())),
        ),
        (
            "+ bifurcations and sweeps",
            best_of_three(|| {
                let c = periodic_curve(label(), base.clone(), &at_h5).unwrap();
                points(complete_curve(c, &at_h5))
            }),
        ),
        (
            "+ convergence check in H (the default)",
            best_of_three(|| points(compute_curve(label(), base.clone(), &full).unwrap())),
        ),
    ];
    let (total, bare_secs, chosen) = (runs[3].1 .0, runs[0].1 .0, runs[3].1 .1 .1);
    println!(
        "{:<42} {:>10} {:>10} {:>8} {:>7}",
        "qzs freq, 1–40 rad/s, stage", "total ms", "stage ms", "share", "points"
    );
    let mut before = 0.0;
    for (name, (secs, (n, _))) in runs {
        println!(
            "{name:<42} {:>10.1} {:>10.1} {:>7.0}% {n:>7}",
            secs * 1e3,
            (secs - before) * 1e3,
            100.0 * (secs - before) / total
        );
        before = secs;
    }
    println!(
        "with every check against the continuation alone: ×{:.1}; H chosen by the check: {}",
        total / bare_secs,
        chosen
    );
}
