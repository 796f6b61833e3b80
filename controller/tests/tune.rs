//! `qzs tune` against independent references: dense grids over the gains of a closed-form
//! linear quarter car written here (hand-built matrices, not the tool's linearisation), dense
//! grids of harmonic-balance solutions, FMU time simulation, and the model's eigenvalues
//! computed here.

use nalgebra::{Complex, DMatrix, DVector};
use qzs_controller::config::Config;
use qzs_controller::progress::Progress;
use qzs_controller::tune::samples::{Perf, Sampler};
use qzs_controller::tune::{self, Gain, Limit, Objective, TuneSpec};
use std::process::Command;

/// The paper's §VI car (m1, m2, m3, K1, C1, K2, C2) and sensor (β = 0 at λ0 = 0.3, C3).
const CAR: [f64; 7] = [100.0, 1000.0, 1.0, 101.1e3, 20.0, 42.7e3, 1095.0];
const C3: f64 = 2.0;

/// Closed-form linear quarter car with g = α·y + δ·ẏ, y = x2 − x3 (β = 0): the complex
/// amplitudes [wheel, body, sensor] per metre of road at ω.
fn car(alpha: f64, delta: f64, w: f64) -> DVector<Complex<f64>> {
    let [_, _, _, k1, c1, ..] = CAR;
    let (m, c, k) = car_matrices(alpha, delta);
    let a = DMatrix::from_fn(3, 3, |i, j| {
        Complex::new(k[(i, j)] - w * w * m[(i, j)], w * c[(i, j)])
    });
    let f = DVector::from_vec(vec![
        Complex::new(k1, w * c1),
        Complex::new(0.0, 0.0),
        Complex::new(0.0, 0.0),
    ]);
    a.lu().solve(&f).expect("regular")
}

/// Mass, damping and stiffness matrices of the linear car with the controller (β = 0).
fn car_matrices(alpha: f64, delta: f64) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let [m1, m2, m3, k1, c1, k2, c2] = CAR;
    let m = DMatrix::from_row_slice(3, 3, &[m1, 0.0, 0.0, 0.0, m2, 0.0, 0.0, 0.0, m3]);
    let c = DMatrix::from_row_slice(
        3,
        3,
        &[
            c1 + c2,
            -c2 - delta,
            delta,
            -c2,
            c2 + C3 + delta,
            -C3 - delta,
            0.0,
            -C3,
            C3,
        ],
    );
    let k = DMatrix::from_row_slice(
        3,
        3,
        &[
            k1 + k2,
            -k2 - alpha,
            alpha,
            -k2,
            k2 + alpha,
            -alpha,
            0.0,
            0.0,
            0.0,
        ],
    );
    (m, c, k)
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
    f: impl Fn(f64, f64) -> Option<f64>,
    (lo, hi): (f64, f64),
    d_hi: f64,
    n: usize,
) -> (f64, f64, f64, usize) {
    let mut evals = 0;
    let mut search = |(a0, a1): (f64, f64), (d0, d1): (f64, f64)| {
        let nd = if d_hi > 0.0 { n } else { 1 };
        let mut best = (f64::INFINITY, 0.0, 0.0);
        for i in 0..n {
            for j in 0..nd {
                let a = a0 + (a1 - a0) * i as f64 / (n - 1) as f64;
                let d = if nd > 1 {
                    d0 + (d1 - d0) * j as f64 / (nd - 1) as f64
                } else {
                    0.0
                };
                evals += 1;
                if let Some(v) = f(a, d) {
                    if v < best.0 {
                        best = (v, a, d);
                    }
                }
            }
        }
        best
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
        free,
        bounds: [(0.0, 60_000.0), (0.0, 10_000.0)],
        band: (1.0, 40.0),
        samples: 200,
        objective: Objective::Peak,
        limits,
        sampler,
        harmonics: 5,
        tolerance: 1e-4,
        max_iterations: 60,
    }
}

fn check_linear(free: Vec<Gain>, limits: Vec<(Limit, f64)>) {
    let cfg = Config::default();
    let s = spec(free.clone(), Sampler::Linear, limits.clone());
    let t = tune::tune(&s, &cfg, Progress::Hidden).unwrap();
    let omegas = dense_omegas();
    let z0 = 0.035;
    let max_force = limits
        .iter()
        .find(|l| l.0 == Limit::MaxForce)
        .map_or(f64::INFINITY, |l| l.1);
    let truth = |a: f64, d: f64| {
        let (p, f) = linear_truth(a, d, z0, &omegas);
        (f <= max_force).then_some(p)
    };
    let d_hi = if free.contains(&Gain::Delta) {
        10_000.0
    } else {
        0.0
    };
    let n = if d_hi > 0.0 { 41 } else { 301 };
    let (best, a, d, evals) = grid_optimum(truth, (0.0, 60_000.0), d_hi, n);
    let (got, force) = linear_truth(t.gains[0], t.gains[1], z0, &omegas);
    assert!(
        force <= max_force * 1.005,
        "force {force} over the limit {max_force}"
    );
    assert!(
        got <= best * 1.005,
        "tuned peak {got} at {:?} vs grid optimum {best} at α = {a}, δ = {d}",
        t.gains
    );
    let grid_evals = evals * omegas.len();
    assert!(
        t.evaluations * 10 <= grid_evals,
        "{} evaluations vs the grid's {grid_evals}",
        t.evaluations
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

/// Peak body transmissibility of the nonlinear model by harmonic balance at gain α, over the
/// tuner's own sample frequencies (solved here directly, not through the tuner).
fn hb_truth(cfg: &Config, alpha: f64, omegas: &[f64]) -> (f64, f64) {
    use qzs_controller::hb::HarmonicBalance;
    use qzs_fmu::variables::Var;
    let hb = HarmonicBalance::new(5);
    let mut sys = cfg.system().unwrap();
    sys.params.feedback.alpha = alpha;
    omegas.iter().fold((0.0, 0.0), |(p, f), &w| {
        sys.road.omega = w;
        let sol = sys.solve(&hb).unwrap();
        let amp = |v: Var| {
            let c = sys.output_coeffs(&sol, v);
            c[1].hypot(c[2])
        };
        (
            p.max(amp(Var::BodyX) / sys.road.z0),
            f.max(amp(Var::ActuatorG)),
        )
    })
}

#[test]
fn hb_sampler_reaches_the_dense_hb_grid_optimum_and_decreases_monotonically() {
    let cfg = Config::default();
    let s = spec(
        vec![Gain::Alpha],
        Sampler::Hb,
        vec![(Limit::MaxForce, 300.0)],
    );
    let t = tune::tune(&s, &cfg, Progress::Hidden).unwrap();
    let omegas: Vec<f64> = t.after.iter().map(|x| x.omega).collect();
    let accepted: Vec<f64> = t
        .iterations
        .iter()
        .filter(|i| i.accepted)
        .map(|i| i.objective)
        .collect();
    assert!(
        accepted.windows(2).all(|w| w[1] < w[0]),
        "not monotone: {accepted:?}"
    );
    let (best, a, _, _) = grid_optimum(
        |a, _| {
            let (p, f) = hb_truth(&cfg, a, &omegas);
            (f <= 300.0).then_some(p)
        },
        (0.0, 4000.0),
        0.0,
        21,
    );
    let (got, force) = hb_truth(&cfg, t.gains[0], &omegas);
    assert!(force <= 300.0 * 1.005, "force {force}");
    assert!(
        got <= best * 1.005,
        "tuned {got} at α = {} vs grid {best} at α = {a}",
        t.gains[0]
    );
}

#[test]
fn destabilising_gains_are_never_returned_and_infeasible_limits_are_named() {
    // Negative α beyond about −K2 destabilises the car; the range allows it.
    let mut cfg = Config::default();
    cfg.set_value("controller.alpha", -1.0).unwrap();
    let mut s = spec(vec![Gain::Alpha], Sampler::Linear, vec![]);
    s.bounds[0] = (-200_000.0, 0.0);
    let t = tune::tune(&s, &cfg, Progress::Hidden).unwrap();
    // Eigenvalues of the closed loop from the hand-built matrices (the structural zero at
    // β = 0 aside): all in the left half-plane.
    let (al, de) = (t.gains[0], t.gains[1]);
    let (m, c, k) = car_matrices(al, de);
    let mi = m.try_inverse().unwrap();
    let mut a = DMatrix::zeros(6, 6);
    a.view_mut((0, 3), (3, 3)).fill_with_identity();
    a.view_mut((3, 0), (3, 3)).copy_from(&(-&mi * &k));
    a.view_mut((3, 3), (3, 3)).copy_from(&(-&mi * &c));
    let worst = a
        .complex_eigenvalues()
        .iter()
        .filter(|l| l.norm() > 1e-9)
        .map(|l| l.re)
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(
        worst < 0.0,
        "α = {al} gives an eigenvalue with real part {worst}"
    );
    // An impossible travel limit (1 mm under a 35 mm road): a clear error naming it and the
    // best reachable value.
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
        e.contains("the limits cannot be met: the binding one is --max-travel = 0.001 m"),
        "{e}"
    );
    assert!(
        e.contains("the smallest value the iteration reached"),
        "{e}"
    );
    // Not converged within the iterations allowed: an error, never a gain.
    let mut s = spec(vec![Gain::Alpha], Sampler::Linear, vec![]);
    s.max_iterations = 1;
    let e = format!(
        "{:#}",
        tune::tune(&s, &Config::default(), Progress::Hidden).unwrap_err()
    );
    assert!(e.contains("did not converge in 1 iterations"), "{e}");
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
    let path = qzs_model_description::build_fmu().unwrap();
    let mut cfg = Config::default();
    cfg.set_value("road.z0", 0.001).unwrap();
    let omegas: Vec<f64> = (0..12).map(|i| 3.0 + 0.5 * i as f64).collect();
    let g = [400.0, 0.0];
    let fmu = Sampler::Fmu(Box::new(tune::samples::FmuSampler {
        path: path.clone(),
        names: Default::default(),
        settle: 40.0,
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
    // Tuned through either sampler, the gains agree to 1 %.
    let mut s = spec(vec![Gain::Alpha], Sampler::Hb, vec![(Limit::MaxForce, 5.0)]);
    s.band = (3.0, 9.0);
    s.bounds[0] = (0.0, 20_000.0);
    let hb = tune::tune(&s, &cfg, Progress::Hidden).unwrap();
    s.sampler = fmu;
    let fm = tune::tune(&s, &cfg, Progress::Hidden).unwrap();
    assert!(
        (hb.gains[0] - fm.gains[0]).abs() <= 0.01 * hb.gains[0],
        "α: HB {} vs FMU {}",
        hb.gains[0],
        fm.gains[0]
    );
}

#[test]
fn the_cli_contract_and_limits_checked_by_fmu_time_simulation() {
    let path = qzs_model_description::build_fmu().unwrap();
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
    assert!(j["gains"]["controller.delta"].as_f64().unwrap() == 0.0);
    assert!(j["objective"]["after"].as_f64().unwrap() < j["objective"]["before"].as_f64().unwrap());
    assert_eq!(j["constraints"][0]["name"], "max_force");
    assert!(
        j["evaluations"].as_u64().unwrap() >= 400
            && !j["iterations"].as_array().unwrap().is_empty()
    );
    for v in ["hb", "fmu"] {
        for k in ["objective", "max_force", "max_travel"] {
            assert!(
                j["verification"][v][k].as_f64().is_some(),
                "verification.{v}.{k}"
            );
        }
    }
    // The limit holds when checked by FMU time simulation around the force peak (1 %).
    let cfg = Config::from_sources(Some(&toml), &[]).unwrap();
    assert_eq!(cfg.values.r(qzs_fmu::variables::Var::Alpha), alpha);
    let fmu = qzs_controller::fmu::Fmu::load(&path).unwrap();
    let (reals, ints) = cfg.assignments();
    let mut worst: f64 = 0.0;
    for (i, w) in (0..15).map(|i| 4.0 + 0.25 * i as f64).enumerate() {
        let (amp, _, _) = qzs_controller::report::harmonic_point(
            &fmu,
            &format!("check-{i}"),
            &reals,
            &ints,
            w,
            60.0,
            8,
        )
        .unwrap();
        worst = worst.max(amp[5]);
    }
    assert!(worst <= 300.0 * 1.01, "FMU force {worst} N over the limit");
    std::fs::remove_dir_all(&dir).ok();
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
    let got = linear_rms(t.gains[0], &omegas);
    assert!(
        got <= best * 1.005,
        "tuned RMS {got} at α = {} vs grid {best} at α = {a}",
        t.gains[0]
    );
}
