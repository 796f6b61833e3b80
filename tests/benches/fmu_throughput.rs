//! Benchmark (not a test): simulated seconds per wall-clock second of the paper's quarter car at
//! a 1 ms communication step through the `fmi` crate, and the time per `fmi2DoStep`.
//! The last column is each case's throughput over the first case's (the harmonic road), measured
//! in the same run: the random and ISO roads are sampled on a grid made by a non-uniform FFT,
//! so their cost should not grow with the number of components (target: within 2× of the
//! harmonic road, at 256 and at 20 000 components).
//! The last line sets the harmonic road's step against an in-process classical RK4 (4 fixed
//! 1 ms stages per step, no error control) of the same right-hand side, `Simulation::rhs`: a
//! floor for what the FFI, the error control and the bookkeeping cost. The line before it times
//! 0.1 s communication steps, where the integrator takes many error-controlled steps inside
//! each (the speed issue's goal: ≤ 12 µs on the 2-core machine).
//! Run with `cargo bench -p qzs-integration-tests`.

use qzs_integration_tests::load;
use std::time::Instant;

/// A benchmark case: name, Integer settings, Real settings.
type Case = (
    &'static str,
    &'static [(&'static str, i32)],
    &'static [(&'static str, f64)],
);

/// The benchmark's cases: the harmonic road (first: the reference), the random and ISO roads at
/// 256 and 20 000 components, and the platform.
fn cases() -> [Case; 7] {
    [
        ("quarter car, harmonic road, α = 0", &[], &[]),
        (
            "quarter car, harmonic road, α = 2000 N/m",
            &[],
            &[("controller.alpha", 2000.0)],
        ),
        (
            "quarter car, random road (256 components)",
            &[("road.source", 3)],
            &[("road.random.rms", 0.01)],
        ),
        (
            "quarter car, random road (20 000 components)",
            &[("road.source", 3), ("road.random.components", 20000)],
            &[("road.random.rms", 0.01)],
        ),
        (
            "quarter car, ISO 8608 class C (256 comp.)",
            &[("road.source", 4)],
            &[],
        ),
        (
            "quarter car, ISO 8608 class C (20 000 comp.)",
            &[("road.source", 4), ("road.random.components", 20000)],
            &[],
        ),
        (
            "platform (§IV), harmonic road",
            &[("plant", 1)],
            &[
                ("sensor.m", 1.44),
                ("sensor.c_rel", 0.0),
                ("sensor.c_abs", 1.0),
                ("road.z0", 0.003),
                ("road.omega", 20.0),
            ],
        ),
    ]
}

fn main() {
    let fmu = load();
    let cases = cases();
    let (h, sim_seconds) = (1e-3, 60.0);
    println!(
        "{:<46} {:>14} {:>14} {:>12} {:>11}",
        "case (1 ms communication step, 60 s)",
        "sim s / wall s",
        "µs per DoStep",
        "DoSteps",
        "÷ harmonic"
    );
    let mut reference = None;
    for case in &cases {
        let n = (sim_seconds / h) as usize;
        let best = seconds_per_step(&fmu, case, h, n);
        let throughput = h / best;
        let harmonic = *reference.get_or_insert(throughput);
        println!(
            "{:<46} {:>14.0} {:>14.2} {:>12} {:>11.2}",
            case.0,
            throughput,
            best * 1e6,
            n,
            harmonic / throughput
        );
    }
    // The harmonic road (the first case) at 0.1 s steps over 600 s.
    let long = seconds_per_step(&fmu, &cases[0], 0.1, 6000);
    println!(
        "quarter car, harmonic road, 0.1 s communication steps (error control, rtol 1e-9), 600 s: {:.2} µs per DoStep, {:.2}× the 1 ms steps' cost per simulated second",
        long * 1e6,
        long / 0.1 * reference.unwrap_or(f64::NAN)
    );
    let floor = rk4_floor(h, sim_seconds);
    let harmonic_step = reference.map_or(f64::NAN, |r| h / r * 1e6);
    println!(
        "in-process RK4 of the same right-hand side: {:.3} µs per 1 ms step; the FMU's harmonic-road DoStep is {:.2}× that",
        floor * 1e6,
        harmonic_step / (floor * 1e6)
    );
}

/// Seconds per `fmi2DoStep` of `h` for `case`, over `n` steps from t = 0 (the integrator's own
/// error control within each step): best of three runs.
fn seconds_per_step(fmu: &qzs_controller::fmu::Fmu, case: &Case, h: f64, n: usize) -> f64 {
    let (_, ints, reals) = case;
    let mut best = f64::INFINITY;
    for rep in 0..3 {
        let mut s = fmu.instantiate(&format!("bench-{rep}")).unwrap();
        s.set_integers(ints).unwrap();
        s.set_reals(reals).unwrap();
        s.initialize(0.0, None).unwrap();
        let start = Instant::now();
        for k in 0..n {
            let t = k as f64 * h;
            s.time = t;
            s.step(((k + 1) as f64 * h) - t).unwrap();
        }
        best = best.min(start.elapsed().as_secs_f64());
    }
    best / n as f64
}

/// Seconds per step of a classical RK4 at step `h` over `seconds` of the default quarter car's
/// right-hand side (harmonic road), in process: best of three.
fn rk4_floor(h: f64, seconds: f64) -> f64 {
    let sim = qzs_model::initial::simulation(&qzs_model::variables::Values::default(), 0.0)
        .expect("the defaults are valid");
    let n = (seconds / h) as usize;
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let mut x = sim.state;
        let start = Instant::now();
        for k in 0..n {
            let t = k as f64 * h;
            let k1 = sim.rhs(t, &x);
            let k2 = sim.rhs(
                t + 0.5 * h,
                &std::array::from_fn(|i| x[i] + 0.5 * h * k1[i]),
            );
            let k3 = sim.rhs(
                t + 0.5 * h,
                &std::array::from_fn(|i| x[i] + 0.5 * h * k2[i]),
            );
            let k4 = sim.rhs(t + h, &std::array::from_fn(|i| x[i] + h * k3[i]));
            x = std::array::from_fn(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]));
        }
        best = best.min(start.elapsed().as_secs_f64());
        std::hint::black_box(x);
    }
    best / n as f64
}
