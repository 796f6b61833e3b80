//! `qzs tune` against independent references: dense grids over the gains of a closed-form
//! linear quarter car written here (hand-built matrices, not the tool's linearisation), dense
//! grids of harmonic-balance solutions, FMU time simulation, and the model's eigenvalues
//! computed here.

use nalgebra::{Complex, DMatrix, DVector};
use qzs_controller::config::Config;
use qzs_controller::progress::Progress;
use qzs_controller::tune::samples::{Perf, Sampler};
use qzs_controller::tune::{self, Gain, Limit, Objective, TuneSpec};
use qzs_reference::LinearCar;
use std::process::Command;

/// The packed FMU, built once for every test of this file (parallel builds of the same
/// package would race).
fn packed_fmu() -> std::path::PathBuf {
    static FMU: std::sync::OnceLock<std::path::PathBuf> = std::sync::OnceLock::new();
    FMU.get_or_init(|| qzs_model_description::build_fmu().unwrap())
        .clone()
}

/// The paper's §VI car with the sensor at β = 0 (λ0 = 0.3): the shared closed-form reference.
fn linear_car(alpha: f64, delta: f64) -> LinearCar {
    LinearCar::paper(0.0, alpha, delta)
}

/// Complex amplitudes [wheel, body, sensor] per metre of road at ω of the linear car with
/// g = α·y + δ·ẏ, y = x2 − x3 (β = 0).
fn car(alpha: f64, delta: f64, w: f64) -> DVector<Complex<f64>> {
    linear_car(alpha, delta).response(w, 1.0)
}

/// Whether the hand-built linear car is stable at (α, δ) (the structural zero at β = 0 aside).
fn linear_stable(alpha: f64, delta: f64) -> bool {
    let (m, c, k) = linear_car(alpha, delta).matrices();
    let mi = m.try_inverse().unwrap();
    let mut a = DMatrix::zeros(6, 6);
    a.view_mut((0, 3), (3, 3)).fill_with_identity();
    a.view_mut((3, 0), (3, 3)).copy_from(&(-&mi * &k));
    a.view_mut((3, 3), (3, 3)).copy_from(&(-&mi * &c));
    a.complex_eigenvalues()
        .iter()
        .filter(|l| l.norm() > 1e-9)
        .all(|l| l.re < 0.0)
}

/// Dense log grid of ω over [1, 40] rad/s.
fn dense_omegas() -> Vec<f64> {
    (0..3000).map(|i| 40f64.powf(i as f64 / 2999.0)).collect()
}

/// Peak body transmissibility and peak actuator force [N] at z0 over the dense grid.
fn linear_truth(alpha: f64, delta: f64, z0: f64, omegas: &[f64]) -> (f64, f64) {
    omegas.iter().fold((0.0, 0.0), |(p, f), &w| {
        let x = car(alpha, delta, w);
        let g = Complex::new(alpha, w * delta) * (x[1] - x[2]) * z0;
        (p.max(x[1].norm()), f.max(g.norm()))
    })
}

/// The best grid point of `f` over α ∈ [lo, hi] (and δ ∈ [0, d_hi] when `d_hi > 0`), refined
/// once around the best coarse point; returns (objective, α, δ, evaluations).
fn grid_optimum(
    f: impl Fn(f64, f64) -> Option<f64> + Sync,
    (lo, hi): (f64, f64),
    d_hi: f64,
    n: usize,
) -> (f64, f64, f64, usize) {
    let mut evals = 0;
    let mut search = |(a0, a1): (f64, f64), (d0, d1): (f64, f64)| {
        let nd = if d_hi > 0.0 { n } else { 1 };
        use rayon::prelude::*;
        let points: Vec<(f64, f64)> = (0..n)
            .flat_map(|i| {
                (0..nd).map(move |j| {
                    let a = a0 + (a1 - a0) * i as f64 / (n - 1) as f64;
                    let d = if nd > 1 {
                        d0 + (d1 - d0) * j as f64 / (nd - 1) as f64
                    } else {
                        0.0
                    };
                    (a, d)
                })
            })
            .collect();
        evals += points.len();
        points
            .par_iter()
            .filter_map(|&(a, d)| f(a, d).map(|v| (v, a, d)))
            .min_by(|x, y| x.0.total_cmp(&y.0))
            .unwrap_or((f64::INFINITY, 0.0, 0.0))
    };
    let coarse = search((lo, hi), (0.0, d_hi));
    let (sa, sd) = ((hi - lo) / (n - 1) as f64, d_hi / (n - 1).max(1) as f64);
    let fine = search(
        ((coarse.1 - sa).max(lo), (coarse.1 + sa).min(hi)),
        ((coarse.2 - sd).max(0.0), (coarse.2 + sd).min(d_hi)),
    );
    (fine.0, fine.1, fine.2, evals)
}

fn spec(free: Vec<Gain>, sampler: Sampler, limits: Vec<(Limit, f64)>) -> TuneSpec {
    TuneSpec {
        bounds: [(0.0, 60_000.0), (0.0, 10_000.0)],
        limits,
        sampler,
        max_iterations: 60,
        scan: 11,
        ..TuneSpec::new(free)
    }
}

/// The stop reason is `converged` only when no ±1 % probe is feasible and better.
fn assert_probes_back_the_stop(t: &tune::Tuned) {
    assert!(!t.optimality.is_empty(), "no optimality probes");
    if t.stop == tune::StopReason::Converged {
        for p in t.optimality.iter().filter(|p| p.near) {
            assert!(
                !(p.feasible && p.objective < t.best.objective * (1.0 - 1e-4)),
                "converged, yet the probe {} at {:?} is better: {} < {}",
                p.step,
                p.gains,
                p.objective,
                t.best.objective
            );
        }
    }
}

fn check_linear(free: Vec<Gain>, limits: Vec<(Limit, f64)>) {
    let cfg = Config::default();
    let mut s = spec(free.clone(), Sampler::Linear, limits.clone());
    if free == [Gain::Alpha] {
        // Wide enough that no bound binds.
        s.bounds[0] = (-50_000.0, 300_000.0);
    }
    let t = tune::tune(&s, &cfg, Progress::Hidden).unwrap();
    let omegas = dense_omegas();
    let z0 = 0.035;
    let max_force = limits
        .iter()
        .find(|l| l.0 == Limit::MaxForce)
        .map_or(f64::INFINITY, |l| l.1);
    let truth = |a: f64, d: f64| {
        let (p, f) = linear_truth(a, d, z0, &omegas);
        (f <= max_force && linear_stable(a, d)).then_some(p)
    };
    let d_hi = if free.contains(&Gain::Delta) {
        10_000.0
    } else {
        0.0
    };
    let n = if d_hi > 0.0 { 41 } else { 301 };
    let (best, a, d, evals) = grid_optimum(truth, s.bounds[0], d_hi, n);
    let (got, force) = linear_truth(t.gains()[0], t.gains()[1], z0, &omegas);
    assert!(
        force <= max_force * 1.005,
        "force {force} over the limit {max_force}"
    );
    assert!(
        got <= best * 1.005,
        "tuned peak {got} at {:?} vs grid optimum {best} at α = {a}, δ = {d}",
        t.gains()
    );
    if limits.is_empty() && free == [Gain::Alpha] {
        assert!(
            (t.gains()[0] - a).abs() <= 0.01 * a.abs(),
            "α = {} vs the dense grid's {a}",
            t.gains()[0]
        );
    }
    assert_probes_back_the_stop(&t);
    let grid_evals = evals * omegas.len();
    assert!(
        t.responses * 10 <= grid_evals,
        "{} responses vs the grid's {grid_evals}",
        t.responses
    );
}

#[test]
fn linear_alpha_reaches_the_dense_grid_optimum() {
    check_linear(vec![Gain::Alpha], vec![]);
}

#[test]
fn linear_alpha_with_a_force_limit_reaches_the_dense_grid_optimum() {
    check_linear(vec![Gain::Alpha], vec![(Limit::MaxForce, 300.0)]);
}

#[test]
fn linear_alpha_and_delta_reach_the_dense_grid_optimum() {
    check_linear(vec![Gain::Alpha, Gain::Delta], vec![]);
    check_linear(
        vec![Gain::Alpha, Gain::Delta],
        vec![(Limit::MaxForce, 300.0)],
    );
}

/// The verified objective the user sees, computed here from the library's continuation (not
/// through the tuner): at gains (α, δ), harmonic balance over the band with stability and the
/// sweeps, the highest |X2|/z0 and force of every stable state, and the motion inside each
/// sweep's window without a periodic state measured by time simulation (half the
/// peak-to-peak after 400 periods). `None` when the loop is unstable at rest.
fn verified_truth(cfg: &Config, band: (f64, f64), alpha: f64, delta: f64) -> Option<(f64, f64)> {
    verified_truth_with_travel(cfg, band, alpha, delta).map(|(p, f, _)| (p, f))
}

/// [`verified_truth`] with the highest stable suspension travel amplitude [m] as well.
fn verified_truth_with_travel(
    cfg: &Config,
    band: (f64, f64),
    alpha: f64,
    delta: f64,
) -> Option<(f64, f64, f64)> {
    use qzs_controller::analysis::freq::{compute_curve, FreqSpec};
    use qzs_controller::plants::Param;
    use qzs_hb::continuation::Family;
    use qzs_hb::sweep::SweepEnd;
    use qzs_hb::Oscillator;
    use qzs_model::variables::Var;
    if !linear_stable(alpha, delta) {
        return None;
    }
    let mut sys = cfg.system().unwrap();
    sys.params.feedback.alpha = alpha;
    sys.params.feedback.delta = delta;
    let z0 = sys.road.z0;
    let fs = FreqSpec::over(Param::Omega, band.0, band.1)
        .with_harmonics(Some(5))
        .unchecked()
        .with_numerics(tune::evaluate::tuner_numerics(cfg.numerics));
    let c = compute_curve("truth".into(), sys, &fs).ok()?;
    let (mut peak, mut force, mut travel) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..c.branch.points.len() {
        if c.branch.points[i].stable() == Some(true) {
            peak = peak.max(c.first_harmonic(Var::BodyX, i).0 / z0);
            force = force.max(c.first_harmonic(Var::ActuatorG, i).0);
            travel = travel.max(c.first_harmonic(Var::SuspensionTravel, i).0);
        }
    }
    for (s, up) in [(&c.up, true), (&c.down, false)] {
        let mut windows: Vec<(f64, f64)> = s.gaps.iter().map(|g| (g.from, g.to)).collect();
        if let SweepEnd::NotPeriodic { param } | SweepEnd::NotRepresented { param } = s.end {
            windows.push((param, if up { band.1 } else { band.0 }));
        }
        for (from, to) in windows {
            let near = |i: &usize| (c.branch.points[*i].solution.param - from).abs();
            let start = s.path.iter().min_by(|a, b| near(a).total_cmp(&near(b)))?;
            let sol = &c.branch.points[*start].solution;
            let share = (to / from).ln().abs() / (band.1 / band.0).ln();
            let n = 4usize.max((16.0 * share).ceil() as usize);
            for k in 1..=n {
                let w = from * (to / from).powf(k as f64 / (n + 1) as f64);
                let sys = c.family.system(w);
                let (mut x0, v0) = sol.initial_state(sys.dofs());
                x0[sys.sensor()] += 1e-3 * sol.coeffs.amax().max(1e-6);
                let e = sys.extremes(&x0, &v0, 400, 40)?;
                peak = peak.max(e.body / z0);
                force = force.max(e.force);
                travel = travel.max(e.travel);
            }
        }
    }
    (peak > 0.0).then_some((peak, force, travel))
}

/// Tunes `free` on the nonlinear car under a force limit and compares with a dense grid of
/// verified objectives computed here: within 0.5 %, the force within the limit.
fn check_nonlinear(
    free: Vec<Gain>,
    limit: f64,
    band: (f64, f64),
    grid: (usize, f64),
) -> tune::Tuned {
    let cfg = Config::default();
    let mut s = spec(free.clone(), Sampler::Hb, vec![(Limit::MaxForce, limit)]);
    s.band = band;
    s.bounds = [(0.0, 30_000.0), (-1_000.0, 4_000.0)];
    s.scan = if free.len() == 1 { 11 } else { 5 };
    s.max_iterations = 100;
    let t = tune::tune(&s, &cfg, Progress::Hidden).unwrap();
    let g = t.gains();
    let (got, force) = verified_truth(&cfg, band, g[0], g[1]).unwrap();
    assert!(
        force <= limit * 1.005,
        "force {force} N over {limit} N at {g:?}"
    );
    assert!(
        (t.best.objective - got).abs() <= 5e-3 * got,
        "the tuner's objective {} vs the verified {got} at {g:?}",
        t.best.objective
    );
    let truth = |a: f64, d: f64| {
        let (p, f) = verified_truth(&cfg, band, a, d)?;
        (f <= limit).then_some(p)
    };
    // A dense grid around the result (it is the independent search), and the coarse box.
    let (n, half) = grid;
    let d_hi = if free.contains(&Gain::Delta) {
        1.0
    } else {
        0.0
    };
    let local = |a: f64, d: f64| {
        let delta = if d_hi > 0.0 {
            g[1] + half * 0.4 * (2.0 * d - 1.0)
        } else {
            g[1]
        };
        truth(g[0] + half * (2.0 * a - 1.0), delta)
    };
    let (best, a, d, _) = grid_optimum(local, (0.0, 1.0), d_hi, n);
    let (wide, wa, wd, _) = grid_optimum(
        truth,
        (0.0, 30_000.0),
        if d_hi > 0.0 { 4_000.0 } else { 0.0 },
        7,
    );
    assert!(
        got <= best.min(wide) * 1.005,
        "tuned {got} at {g:?} vs the grid's {best} near it (at {a}, {d}) and {wide} at α = {wa}, δ = {wd}"
    );
    assert_probes_back_the_stop(&t);
    assert_cut_points_are_infeasible(&t, &cfg, band, limit);
    t
}

/// Every scan point the search measured only until a limit broke is infeasible when measured
/// in full here, and its objective there is at least the lower bound the scan reported.
fn assert_cut_points_are_infeasible(t: &tune::Tuned, cfg: &Config, band: (f64, f64), limit: f64) {
    for p in t.scan.iter().filter(|p| p.windows_skipped) {
        assert!(
            !p.feasible,
            "a cut-short scan point reported feasible: {p:?}"
        );
        let Some((peak, force)) = verified_truth(cfg, band, p.gains[0], p.gains[1]) else {
            continue;
        };
        assert!(
            force > limit * (1.0 + tune::LIMIT_SLACK),
            "the scan cut {p:?} short, but in full its force is {force} N against {limit} N"
        );
        assert!(
            peak >= p.objective * (1.0 - 1e-6),
            "the scan's lower bound {} exceeds the full objective {peak} at {:?}",
            p.objective,
            p.gains
        );
    }
}

#[test]
fn nonlinear_alpha_with_a_force_limit_reaches_the_dense_verified_grid_optimum() {
    let t = check_nonlinear(vec![Gain::Alpha], 1500.0, (1.0, 40.0), (21, 1500.0));
    assert_eq!(t.stop, tune::StopReason::Converged);
}

#[test]
fn nonlinear_alpha_and_delta_with_a_force_limit_reach_the_dense_verified_grid_optimum() {
    check_nonlinear(
        vec![Gain::Alpha, Gain::Delta],
        1500.0,
        (3.0, 12.0),
        (7, 1500.0),
    );
}

#[test]
fn a_limit_no_scanned_point_meets_is_reached_when_the_box_holds_feasible_gains() {
    // With a travel limit of 0.15 m beside the 1500 N force limit no point of the 5 × 5 scan is
    // feasible, yet the force-limited optimum (travel about 0.14 m) meets both: the search
    // walks from the scan's least violating points into the feasible region and ends where
    // the force limit alone ends (the travel limit does not bind there), within 0.5 %.
    let cfg = Config::default();
    let band = (3.0, 12.0);
    let tuned = |limits: Vec<(Limit, f64)>| {
        let mut s = spec(vec![Gain::Alpha, Gain::Delta], Sampler::Hb, limits);
        s.band = band;
        s.bounds = [(0.0, 30_000.0), (-1_000.0, 4_000.0)];
        s.scan = 5;
        s.max_iterations = 100;
        tune::tune(&s, &cfg, Progress::Hidden).unwrap()
    };
    let both = tuned(vec![(Limit::MaxForce, 1500.0), (Limit::MaxTravel, 0.15)]);
    assert!(
        both.scan.iter().all(|p| !p.feasible),
        "a scanned point is feasible: the case no longer tests a search from infeasible starts"
    );
    let alone = tuned(vec![(Limit::MaxForce, 1500.0)]);
    let g = both.gains();
    let (peak, force, travel) = verified_truth_with_travel(&cfg, band, g[0], g[1]).unwrap();
    assert!(force <= 1500.0 * 1.005, "force {force} N at {g:?}");
    assert!(travel <= 0.15 * 1.005, "travel {travel} m at {g:?}");
    assert!(
        (peak - alone.best.objective).abs() <= 5e-3 * alone.best.objective,
        "with the travel limit {peak} at {g:?}, without it {} at {:?}",
        alone.best.objective,
        alone.gains()
    );
}

/// The lowest verified objective along a force limit's boundary over `alphas`: at each α,
/// bisection on δ between a feasible δ and an infeasible (or unstable) one, twelve halvings,
/// keeping the feasible end. An upper bound on the constrained optimum (the boundary may
/// cross more than once), independent of the tuner.
fn boundary_profile(
    cfg: &Config,
    limit: f64,
    alphas: &[f64],
    (feasible, infeasible): (f64, f64),
) -> (f64, f64, f64) {
    use rayon::prelude::*;
    let at =
        |a: f64, d: f64| verified_truth(cfg, tune::DEFAULT_BAND, a, d).filter(|v| v.1 <= limit);
    alphas
        .par_iter()
        .filter_map(|&a| {
            let mut ok = (feasible, at(a, feasible)?.0);
            let mut bad = infeasible;
            if at(a, bad).is_some() {
                return Some((at(a, bad)?.0, a, bad));
            }
            for _ in 0..12 {
                let mid = 0.5 * (ok.0 + bad);
                match at(a, mid) {
                    Some((p, _)) => ok = (mid, p),
                    None => bad = mid,
                }
            }
            Some((ok.1, a, ok.0))
        })
        .min_by(|x, y| x.0.total_cmp(&y.0))
        .unwrap()
}

#[test]
fn alpha_and_delta_follow_a_jumping_force_boundary_to_its_best_point() {
    // At 1000 N with the default bounds and scan only α = δ = 0 of the 7 × 7 grid is
    // feasible; the feasible set is a thin band at δ < 0 whose force boundary jumps where
    // windows without a periodic state open and close, and the objective falls along it from
    // α ≈ 800 (where the local search stopped before the walk along a limit) to α ≈ 4400.
    let cfg = Config::default();
    let limit = 1000.0;
    let s = TuneSpec::new(vec![Gain::Alpha, Gain::Delta]).with_limit(Limit::MaxForce, limit);
    let t = tune::tune(&s, &cfg, Progress::Hidden).unwrap();
    let g = t.gains();
    let (got, force) = verified_truth(&cfg, tune::DEFAULT_BAND, g[0], g[1]).unwrap();
    assert!(
        force <= limit * 1.005,
        "force {force} N over {limit} N at {g:?}"
    );
    let alphas: Vec<f64> = (0..=8).map(|i| 1000.0 * i as f64).collect();
    let (best, a, d) = boundary_profile(&cfg, limit, &alphas, (-300.0, -1500.0));
    assert!(
        got <= best * 1.005,
        "tuned {got} at {g:?} vs {best} on the force boundary at α = {a}, δ = {d}"
    );
    assert_probes_back_the_stop(&t);
}

#[test]
fn far_starts_reach_the_same_result() {
    // The linear car without a limit, from α = 0 and from the upper bound, with and without
    // the global scan.
    let mut results = vec![];
    for (start, scan) in [(0.0, 11), (300_000.0, 11), (0.0, 0), (300_000.0, 0)] {
        let mut cfg = Config::default();
        cfg.set_value("controller.alpha", start).unwrap();
        let mut s = spec(vec![Gain::Alpha], Sampler::Linear, vec![]);
        s.bounds[0] = (-50_000.0, 300_000.0);
        s.scan = scan;
        s.max_iterations = 200;
        let t = tune::tune(&s, &cfg, Progress::Hidden).unwrap();
        results.push((start, scan, t.gains()[0], t.best.objective));
    }
    let best = results.iter().map(|r| r.3).fold(f64::INFINITY, f64::min);
    for r in &results {
        assert!(
            r.3 <= best * 1.001,
            "start {} scan {}: objective {} at α = {} vs {best}",
            r.0,
            r.1,
            r.3,
            r.2
        );
    }
}

#[test]
fn destabilising_gains_are_never_returned_and_infeasible_limits_are_named() {
    // Negative α beyond about −K2 destabilises the car; the range allows it.
    let mut cfg = Config::default();
    cfg.set_value("controller.alpha", -1.0).unwrap();
    let mut s = spec(vec![Gain::Alpha], Sampler::Linear, vec![]);
    s.bounds[0] = (-200_000.0, 0.0);
    let t = tune::tune(&s, &cfg, Progress::Hidden).unwrap();
    let (al, de) = (t.gains()[0], t.gains()[1]);
    assert!(linear_stable(al, de), "α = {al} destabilises the car");
    // An impossible travel limit (1 mm under a 35 mm road): a clear error naming it and the
    // best value found, after the global scan.
    let s = spec(
        vec![Gain::Alpha],
        Sampler::Linear,
        vec![(Limit::MaxTravel, 1e-3)],
    );
    let e = format!(
        "{:#}",
        tune::tune(&s, &Config::default(), Progress::Hidden).unwrap_err()
    );
    assert!(
        e.contains("the limits cannot be met within the bounds (global scan and refinement): the binding one is --max-travel = 0.001 m"),
        "{e}"
    );
    assert!(e.contains("the smallest value found"), "{e}");
    // Out of steps: the best point is returned, marked as not converged.
    let mut s = spec(vec![Gain::Alpha], Sampler::Linear, vec![]);
    s.max_iterations = 1;
    let t = tune::tune(&s, &Config::default(), Progress::Hidden).unwrap();
    assert_eq!(t.stop, tune::StopReason::IterationLimit);
    assert!(t.best.objective <= t.start.objective);
    // An unstable start is refused.
    let mut cfg = Config::default();
    cfg.set_value("controller.alpha", -100_000.0).unwrap();
    let mut s = spec(vec![Gain::Alpha], Sampler::Linear, vec![]);
    s.bounds[0] = (-200_000.0, 0.0);
    let e = format!("{:#}", tune::tune(&s, &cfg, Progress::Hidden).unwrap_err());
    assert!(e.contains("the start gains must give a stable loop"), "{e}");
}

#[test]
fn fmu_sampler_agrees_with_the_hb_sampler_at_small_amplitude() {
    let path = packed_fmu();
    let mut cfg = Config::default();
    cfg.set_value("road.z0", 0.001).unwrap();
    let omegas: Vec<f64> = (0..12).map(|i| 3.0 + 0.5 * i as f64).collect();
    let g = [400.0, 0.0];
    let fmu = Sampler::Fmu(Box::new(tune::samples::FmuSampler {
        path: path.clone(),
        names: Default::default(),
        settle: 40.0,
        runner: qzs_controller::experiments::Runner::new(
            qzs_controller::experiments::Backend::Threads,
        ),
    }));
    let a = tune::samples::sample(&fmu, &cfg, &g, &omegas, 5, Progress::Hidden, None).unwrap();
    let b =
        tune::samples::sample(&Sampler::Hb, &cfg, &g, &omegas, 5, Progress::Hidden, None).unwrap();
    for (x, y) in a.iter().zip(&b) {
        // The closed loop at the gains sampled: the samples themselves.
        for h in [g] {
            for o in Perf::ALL {
                let (p, q) = (x.closed(o, &h), y.closed(o, &h));
                assert!(
                    (p - q).norm() <= 1e-3 * q.norm(),
                    "ω = {}: {o:?} at {h:?}: FMU {p} vs HB {q}",
                    x.omega
                );
            }
            let (p, q) = (x.force(&h), y.force(&h));
            assert!(
                (p - q).norm() <= 1e-3 * q.norm().max(1e-9),
                "ω = {}: force at {h:?}: FMU {p} vs HB {q}",
                x.omega
            );
        }
    }
    // Tuned through either sampler (no scan: the FMU sampler is slow), the gains agree to 1 %.
    let mut s = spec(vec![Gain::Alpha], Sampler::Hb, vec![(Limit::MaxForce, 5.0)]);
    s.band = (3.0, 9.0);
    s.bounds[0] = (0.0, 20_000.0);
    s.scan = 0;
    let hb = tune::tune(&s, &cfg, Progress::Hidden).unwrap();
    s.sampler = fmu;
    let fm = tune::tune(&s, &cfg, Progress::Hidden).unwrap();
    assert!(
        (hb.gains()[0] - fm.gains()[0]).abs() <= 0.01 * hb.gains()[0],
        "α: HB {} vs FMU {}",
        hb.gains()[0],
        fm.gains()[0]
    );
}

#[test]
fn the_cli_contract_and_limits_checked_by_fmu_time_simulation() {
    let path = packed_fmu();
    let dir = std::env::temp_dir().join(format!("qzs-tune-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let toml = dir.join("tuned.toml");
    let out = Command::new(env!("CARGO_BIN_EXE_qzs"))
        .args([
            "tune",
            "--max-force",
            "300",
            "--format",
            "json",
            "--fmu",
            path.to_str().unwrap(),
            "--write-config",
            toml.to_str().unwrap(),
            "--bounds",
            "alpha=0:20000",
            "--scan",
            "5",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let alpha = j["gains"]["controller.alpha"].as_f64().unwrap();
    assert_converged_report(&j);
    // The limit holds when checked by FMU time simulation around the force peak (1 %).
    let cfg = Config::from_sources(Some(&toml), &[]).unwrap();
    assert_eq!(cfg.values.r(qzs_model::variables::Var::Alpha), alpha);
    let fmu = qzs_controller::fmu::Fmu::load(&path).unwrap();
    let (reals, ints) = cfg.assignments();
    let mut worst: f64 = 0.0;
    for (i, w) in (0..40).map(|i| 40f64.powf(i as f64 / 39.0)).enumerate() {
        let amp = qzs_controller::analysis::run::harmonic_point(
            &fmu,
            &format!("check-{i}"),
            &reals,
            &ints,
            w,
            60.0,
            8,
        )
        .unwrap()
        .force
        .amplitude;
        worst = worst.max(amp);
    }
    assert!(worst <= 300.0 * 1.01, "FMU force {worst} N over the limit");
    std::fs::remove_dir_all(&dir).ok();
}

/// The JSON report of a converged α tuning under a force limit: δ untouched, the objective
/// improved, the limit named, no errors, the scan, the probes (none better) and both
/// verifications present.
fn assert_converged_report(j: &serde_json::Value) {
    assert!(j["gains"]["controller.delta"].as_f64().unwrap() == 0.0);
    assert!(j["objective"]["after"].as_f64().unwrap() < j["objective"]["before"].as_f64().unwrap());
    assert_eq!(j["constraints"][0]["name"], "max_force");
    assert_eq!(j["stop"], "converged");
    assert!(j["stop_test"].as_str().is_some());
    assert!(
        j["errors"].as_array().unwrap().is_empty(),
        "{}",
        j["errors"]
    );
    assert!(j["scan"].as_array().unwrap().len() >= 6);
    let probes = j["optimality"].as_array().unwrap();
    assert!(!probes.is_empty());
    for p in probes {
        assert!(
            p["better"] == false,
            "a better probe at a converged result: {p}"
        );
    }
    for v in ["hb", "fmu"] {
        for k in ["objective", "max_force", "max_travel", "max_tyre_load"] {
            assert!(
                j["verification"][v][k].as_f64().is_some(),
                "verification.{v}.{k}"
            );
        }
    }
}

/// RMS body acceleration [m/s²] of the linear car under the ISO 8608 class-C road at 20 m/s
/// over [1, 40] rad/s (trapezoid on the dense grid), from the standard's PSD written here.
fn linear_rms(alpha: f64, omegas: &[f64]) -> f64 {
    let v = 20.0;
    let gd_n0 = 16e-6 * 4f64.powi(2);
    let psd = |w: f64| {
        let n = w / (2.0 * std::f64::consts::PI * v);
        gd_n0 * (n / 0.1).powi(-2) / (2.0 * std::f64::consts::PI * v)
    };
    let f = |w: f64| (w * w * car(alpha, 0.0, w)[1].norm()).powi(2) * psd(w);
    omegas
        .windows(2)
        .map(|p| 0.5 * (f(p[0]) + f(p[1])) * (p[1] - p[0]))
        .sum::<f64>()
        .sqrt()
}

#[test]
fn linear_rms_acceleration_reaches_the_dense_grid_optimum() {
    let cfg = Config::default();
    let mut s = spec(vec![Gain::Alpha], Sampler::Linear, vec![]);
    s.objective = Objective::Rms {
        output: Perf::Accel,
        class: 3,
        speed: 20.0,
    };
    s.max_iterations = 200;
    let t = tune::tune(&s, &cfg, Progress::Hidden).unwrap();
    let omegas = dense_omegas();
    let (best, a, _, _) = grid_optimum(
        |a, _| Some(linear_rms(a, &omegas)),
        (0.0, 60_000.0),
        0.0,
        301,
    );
    let got = linear_rms(t.gains()[0], &omegas);
    assert!(
        got <= best * 1.005,
        "tuned RMS {got} at α = {} vs grid {best} at α = {a}",
        t.gains()[0]
    );
}

#[test]
fn robust_worst_case_is_no_worse_than_any_single_scenario_design() {
    // The linear sampler (exact, quick): two road amplitudes × two body masses under 300 N.
    let cfg = Config::default();
    let scenarios: Vec<Vec<(String, f64)>> = [0.015, 0.035]
        .into_iter()
        .flat_map(|z0| {
            [800.0, 1300.0]
                .into_iter()
                .map(move |m| vec![("road.z0".to_string(), z0), ("body.m".to_string(), m)])
        })
        .collect();
    let mut s = spec(
        vec![Gain::Alpha],
        Sampler::Linear,
        vec![(Limit::MaxForce, 300.0)],
    );
    s.scenarios = scenarios.clone();
    let robust = tune::tune(&s, &cfg, Progress::Hidden).unwrap();
    assert_eq!(robust.best.scenarios.len(), 4);
    // Each scenario's own design, evaluated over all scenarios: its worst case (or a broken
    // limit) is no better than the robust design's.
    let ev = tune::evaluate::Evaluator::new(&s, &cfg, Progress::Hidden).unwrap();
    for single in &scenarios {
        let mut one = s.clone();
        one.scenarios = vec![single.clone()];
        let t = tune::tune(&one, &cfg, Progress::Hidden).unwrap();
        let e = ev.evaluate(&t.gains()).unwrap();
        assert!(
            !e.feasible(&s) || e.objective >= robust.best.objective * (1.0 - 1e-3),
            "the design for {single:?} reaches {} over all scenarios, the robust one {}",
            e.objective,
            robust.best.objective
        );
    }
    assert!(robust.best.feasible(&s));
}

#[test]
fn the_front_is_monotone_and_each_point_equals_a_single_tuning() {
    let path = packed_fmu();
    let out = Command::new(env!("CARGO_BIN_EXE_qzs"))
        .args([
            "tune",
            "--samples",
            "linear",
            "--bounds",
            "alpha=0:60000",
            "--sweep",
            "max-force=100:700:4",
            "--format",
            "json",
            "--fmu",
            path.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let front = j["front"].as_array().unwrap();
    assert_eq!(front.len(), 4);
    let tuned: Vec<f64> = front
        .iter()
        .map(|p| p["objective"]["tuned"].as_f64().unwrap())
        .collect();
    assert!(
        tuned.windows(2).all(|w| w[1] <= w[0] * (1.0 + 1e-6)),
        "not monotone: {tuned:?}"
    );
    // On the linear sampler the linear prediction beside the front is the front itself.
    let curves = j["curves"].as_array().unwrap();
    assert_eq!(curves.len(), 1, "{curves:?}");
    assert_eq!(curves[0]["model"], "linear");
    let predicted: Vec<f64> = curves[0]["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p[1].as_f64().unwrap())
        .collect();
    assert_eq!(predicted, tuned);
    for p in front {
        let limit = p["limit"].as_f64().unwrap();
        let mut s = spec(
            vec![Gain::Alpha],
            Sampler::Linear,
            vec![(Limit::MaxForce, limit)],
        );
        s.bounds[0] = (0.0, 60_000.0);
        let t = tune::tune(&s, &Config::default(), Progress::Hidden).unwrap();
        let got = p["objective"]["tuned"].as_f64().unwrap();
        assert!(
            (got - t.best.objective).abs() <= 5e-3 * t.best.objective,
            "limit {limit}: front {got} vs single {}",
            t.best.objective
        );
    }
}
