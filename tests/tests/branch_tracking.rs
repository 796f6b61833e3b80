//! Branch tracking against the FMU's time simulation (through the `fmi` crate) and analytic
//! properties, one test per behaviour: folds told apart from bifurcations, no duplicate
//! branches, sweeps that land where the motion settles, branch switching independent of the
//! range, values solved at the requested frequency, the check in H, bistable sensors, jump
//! notes for every output, and the stroke validity limit.

use qzs_controller::analysis::accuracy::errors_of;
use qzs_controller::analysis::freq::{
    compute_curve, describe, stable_peak, stable_states_at, sweep_state, Curve, Direction, Event,
    FreqSpec,
};
use qzs_controller::analysis::run::first_harmonic;
use qzs_controller::config::Config;
use qzs_controller::plants::{Param, PlantSystem};
use qzs_hb::bifurcation::Kind;
use qzs_hb::continuation::Family;
use qzs_hb::sweep::Jump;
use qzs_hb::{amplitude_phase, HarmonicBalance, HbSolution, Oscillator};
use qzs_integration_tests::{load, set_initial_state};
use qzs_model::variables::Var;
use std::f64::consts::PI;

const PLATFORM: [&str; 6] = [
    "plant=1",
    "sensor.m=1.44",
    "sensor.c_rel=0",
    "sensor.c_abs=1",
    "road.z0=0.003",
    "sensor.lambda0=0.3",
];

fn config(sets: &[&str]) -> Config {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Config::from_sources(None, &sets).unwrap()
}

fn spec(from: f64, to: f64, harmonics: Option<usize>) -> FreqSpec {
    FreqSpec::over(Param::Omega, from, to).with_harmonics(harmonics)
}

fn curve(sets: &[&str], from: f64, to: f64, harmonics: Option<usize>) -> Curve {
    compute_curve(
        "test".into(),
        config(sets).system().unwrap(),
        &spec(from, to, harmonics),
    )
    .unwrap()
}

/// An FMU steady state: first harmonics of body.x and sensor.u, the mean and the largest
/// |sensor.u|.
#[derive(Debug)]
struct Steady {
    body: (f64, f64),
    sensor: (f64, f64),
    mean_u: f64,
    max_u: f64,
}

/// Runs the FMU with `sets` at road frequency `omega` from `start` (dof positions and
/// velocities; rest when `None`) for `settle` periods, then measures over 10 periods.
fn fmu_steady(
    sets: &[&str],
    omega: f64,
    start: Option<(Vec<f64>, Vec<f64>)>,
    settle: f64,
) -> Steady {
    let mut all: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    all.push(format!("road.omega={omega}"));
    let cfg = Config::from_sources(None, &all).unwrap();
    let sys = cfg.system().unwrap();
    let fmu = load();
    let mut s = fmu.instantiate("branch-tracking").unwrap();
    let (reals, ints) = cfg.assignments();
    s.set_integers(&ints).unwrap();
    s.set_reals(&reals).unwrap();
    if let Some((x0, v0)) = start {
        assert_eq!(x0.len(), sys.dofs());
        set_initial_state(&mut s, &x0, &v0);
    }
    s.initialize(0.0, None).unwrap();
    let period = 2.0 * PI / omega;
    let h = period / 128.0;
    s.record(&[], settle * period, h).unwrap();
    let rows = s
        .record(&["body.x", "sensor.u"], (settle + 10.0) * period, h)
        .unwrap();
    let rows = &rows[..rows.len() - 1];
    let t: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    let col = |k: usize| rows.iter().map(|r| r[k]).collect::<Vec<f64>>();
    let (x, u) = (col(1), col(2));
    let (a, b) = first_harmonic(&t, &x, omega);
    let (c, d) = first_harmonic(&t, &u, omega);
    Steady {
        body: amplitude_phase(a, b),
        sensor: amplitude_phase(c, d),
        mean_u: u.iter().sum::<f64>() / u.len() as f64,
        max_u: u.iter().fold(0.0f64, |m, v| m.max(v.abs())),
    }
}

/// Asserts `|tool − fmu| < rel·|reference|`, naming what is compared.
fn assert_close(what: &str, tool: f64, fmu: f64, rel: f64, reference: f64) {
    assert!(
        (tool - fmu).abs() < rel * reference.abs(),
        "{what}: tool {tool} vs FMU {fmu}"
    );
}

fn amp(c: &Curve, sol: &HbSolution, out: Var) -> f64 {
    c.first_harmonic_of(sol, out).0
}

fn folds(c: &Curve) -> Vec<f64> {
    c.bifurcations
        .iter()
        .filter(|b| b.kind == Kind::Fold)
        .map(|b| b.param)
        .collect()
}

fn jumps(c: &Curve) -> Vec<(Direction, Jump)> {
    c.events
        .iter()
        .filter_map(|e| match e {
            Event::Jump { direction, jump } => Some((*direction, jump.clone())),
            _ => None,
        })
        .collect()
}

/// Whether a harmonic-balance solution exists within 5 % of `near` at `omega` (Newton from it).
fn solution_near(c: &Curve, near: &HbSolution, omega: f64) -> bool {
    let sys: PlantSystem = c.family.system(omega);
    let hb = HarmonicBalance::new(near.harmonics);
    hb.solve(&sys, &near.coeffs)
        .is_ok_and(|(x, _)| (&x - &near.coeffs).amax() < 0.05 * near.coeffs.amax())
}

#[test]
fn folds_are_classified_as_folds_and_located_at_the_turning_point() {
    // The turning points the old nearest-point logic called "secondary bifurcations".
    // (settings, range, a fold, the number of folds: the ends of the offset branches where
    // they meet the symmetric one are branch points, not folds).
    let cases: [(&[&str], f64, f64, f64, usize); 4] = [
        (&PLATFORM, 1.0, 40.0, 19.1923, 1),
        (&["controller.alpha=2000"], 1.0, 40.0, 8.0489, 2),
        (&["sensor.force_law=2"], 1.0, 40.0, 8.2722, 2),
        (&["sensor.force_law=2"], 1.0, 40.0, 7.3708, 2),
    ];
    for (sets, from, to, expected, count) in cases {
        let c = curve(sets, from, to, None);
        assert_eq!(folds(&c).len(), count, "{sets:?}: {:?}", folds(&c));
        let fold = c
            .bifurcations
            .iter()
            .find(|b| (b.param - expected).abs() < 2e-3)
            .unwrap_or_else(|| panic!("{sets:?}: no event at {expected}: {:?}", folds(&c)));
        assert_eq!(fold.kind, Kind::Fold, "{sets:?} at {expected}");
        assert!(
            !c.bifurcations
                .iter()
                .any(|b| b.kind != Kind::Fold && (b.param - fold.param).abs() < 0.05),
            "{sets:?}: a bifurcation reported next to the fold at {}",
            fold.param
        );
        // A turning point: the branch's points either side of it lie on one side of the
        // located value, which is their extremum, and beyond it Newton finds no solution near
        // the fold's state.
        let (a, b) = fold.between;
        let near: Vec<f64> = (a.saturating_sub(4)..=b + 4)
            .filter(|&k| k < c.branch.points.len() && c.branch_of(k) == c.branch_of(a))
            .map(|k| c.branch.points[k].solution.param)
            .collect();
        let right = near.iter().all(|&p| p <= fold.param + 1e-9);
        let left = near.iter().all(|&p| p >= fold.param - 1e-9);
        assert!(
            right || left,
            "{sets:?}: {near:?} around the fold at {}",
            fold.param
        );
        let beyond = if right { 1.0 } else { -1.0 } * 1e-3 * fold.param;
        assert!(
            !solution_near(&c, &fold.solution, fold.param + beyond),
            "{sets:?}: a solution beyond the fold at {}",
            fold.param
        );
    }
}

#[test]
fn the_fold_jump_lands_where_the_fmu_settles_and_reports_every_output() {
    // α = 2000: the up-sweep leaves the resonance branch at the fold near 8.05 rad/s; the FMU
    // started from the fold's state just beyond it settles on the state the sweep lands on.
    let sets = ["controller.alpha=2000"];
    let c = curve(&sets, 1.0, 40.0, None);
    let (_, jump) = jumps(&c)
        .into_iter()
        .find(|(d, j)| *d == Direction::Up && (j.param - 8.049).abs() < 0.01)
        .expect("an up-sweep jump at the 8.05 rad/s fold");
    assert_eq!(jump.cause, Kind::Fold);
    let fold = c
        .bifurcations
        .iter()
        .find(|b| b.param == jump.param)
        .unwrap();
    let beyond = jump.param + 0.08;
    let (x0, v0) = fold.solution.initial_state(3);
    let fmu = fmu_steady(&sets, beyond, Some((x0, v0)), 400.0);
    let landed = stable_states_at(&c, beyond);
    let closest = landed
        .iter()
        .min_by(|a, b| {
            (amp(&c, a, Var::SensorU) - fmu.sensor.0)
                .abs()
                .total_cmp(&(amp(&c, b, Var::SensorU) - fmu.sensor.0).abs())
        })
        .unwrap();
    let tool = amp(&c, closest, Var::SensorU);
    assert_close(
        "sensor amplitude past the fold",
        tool,
        fmu.sensor.0,
        1e-3,
        fmu.sensor.0,
    );
    let landing = &c.branch.points[jump.to].solution;
    assert!(
        (amp(&c, landing, Var::SensorU) - fmu.sensor.0).abs() < 0.05 * fmu.sensor.0,
        "the sweep lands on the state the FMU settles on: {} vs {}",
        amp(&c, landing, Var::SensorU),
        fmu.sensor.0
    );
    // The sensor's jump (0.12 → 0.03 m) is in the note with the body's.
    let note = c
        .events
        .iter()
        .find(|e| matches!(e, Event::Jump { jump: j, .. } if *j == jump))
        .map(|e| describe(&c, e, Param::Omega, &[Var::BodyX, Var::SensorU]))
        .unwrap();
    assert!(
        note.contains("|body.x|") && note.contains("|sensor.u|"),
        "{note}"
    );
}

#[test]
fn no_branch_repeats_another() {
    let c = curve(&["controller.alpha=2000"], 1.0, 40.0, None);
    let f = folds(&c);
    for (i, a) in f.iter().enumerate() {
        for b in &f[i + 1..] {
            assert!((a - b).abs() > 1e-3, "fold listed twice: {a} and {b}");
        }
    }
    // No interior point of one branch lies on another (linear interpolation between the
    // other's bracketing points, 1 % of the largest coefficient).
    let pts = &c.branch.points;
    let branch_of = |i: usize| c.branch_of(i);
    for i in 0..pts.len() {
        let first_or_last = !c.branch.linked(i, i.wrapping_sub(1)) || !c.branch.linked(i, i + 1);
        if first_or_last {
            continue;
        }
        let s = &pts[i].solution;
        let on_other = (1..pts.len()).any(|k| {
            if branch_of(k) == branch_of(i) || !c.branch.linked(k - 1, k) {
                return false;
            }
            let (p, q) = (&pts[k - 1].solution, &pts[k].solution);
            if (p.param - s.param) * (q.param - s.param) > 0.0 || p.param == q.param {
                return false;
            }
            let t = (s.param - p.param) / (q.param - p.param);
            let mid = &p.coeffs + (&q.coeffs - &p.coeffs) * t;
            (&mid - &s.coeffs).amax() < 1e-2 * s.coeffs.amax()
        });
        assert!(
            !on_other,
            "point {i} (branch {}, ω = {}) repeats another branch",
            branch_of(i),
            s.param
        );
    }
}

#[test]
fn the_down_sweep_stays_on_the_small_branch_the_fmu_settles_on() {
    // Fig 9's case: platform, z0 = 1 mm, 20 rad/s. A slow down-sweep from 30 rad/s stays on
    // the small-amplitude branch; the FMU started from rest at 20 rad/s settles there too.
    for lambda0 in [0.25, 0.28, 0.29] {
        let l = format!("sensor.lambda0={lambda0}");
        let sets = [&PLATFORM[..5], &[l.as_str(), "road.z0=0.001"]].concat();
        let c = curve(&sets, 10.0, 30.0, Some(5));
        let s = sweep_state(&c, 20.0, Direction::Down).expect("the down-sweep reaches 20 rad/s");
        let tool = errors_of(&c, &s).amplitude_ratio;
        let fmu = fmu_steady(&sets, 20.0, None, 600.0);
        let sim = (fmu.sensor.0 - fmu.body.0).abs() / fmu.body.0;
        assert!(
            (tool - sim).abs() < 1e-3,
            "λ0 = {lambda0}: down-sweep error {tool} vs FMU {sim}"
        );
        // Its jumps are at located folds.
        let f = folds(&c);
        for (_, j) in jumps(&c) {
            if j.cause == Kind::Fold {
                assert!(
                    f.contains(&j.param),
                    "jump at {} is not a fold {f:?}",
                    j.param
                );
            }
        }
    }
}

#[test]
fn the_resonance_state_is_found_whatever_the_range() {
    // The default car (exact law): near the body resonance the symmetric state is unstable and
    // the motion settles on an offset state. Both ranges find the same stable peak, and the FMU
    // started from rest at that frequency settles on it.
    let a = curve(&[], 3.0, 8.0, None);
    let b = curve(&[], 4.0, 7.0, None);
    let (pa, wa) = stable_peak(&a, Var::BodyX).unwrap();
    let (pb, _) = stable_peak(&b, Var::BodyX).unwrap();
    assert!((pa - pb).abs() < 1e-4 * pa, "peaks {pa} and {pb}");
    let w = (wa * 100.0).round() / 100.0;
    let fmu = fmu_steady(&[], w, None, 400.0);
    let states = stable_states_at(&a, w);
    assert!(
        states
            .iter()
            .any(|s| (amp(&a, s, Var::BodyX) - fmu.body.0).abs() < 1e-3 * fmu.body.0),
        "FMU body amplitude {} at {w} rad/s is none of the stable states {:?}",
        fmu.body.0,
        states
            .iter()
            .map(|s| amp(&a, s, Var::BodyX))
            .collect::<Vec<_>>()
    );
    // The sweeps pass the pitchforks continuously (the offset state grows from zero there):
    // they jump only at folds.
    for c in [&a, &b] {
        assert!(
            jumps(c).iter().all(|(_, j)| j.cause == Kind::Fold),
            "{:?}",
            jumps(c)
        );
    }
    // A range where every continued point is unstable: the sweep's time simulation finds the
    // stable offset state, the one the FMU settles on.
    let narrow = curve(&[], 5.2, 5.6, None);
    assert!(
        stable_states_at(&narrow, w)
            .iter()
            .any(|s| (amp(&narrow, s, Var::BodyX) - fmu.body.0).abs() < 1e-3 * fmu.body.0),
        "5.2–5.6 rad/s: no stable state where the FMU settles ({})",
        fmu.body.0
    );
    // At H = 3 (too few) the result says so instead of claiming no stable state exists.
    let c = curve(&[], 3.0, 8.0, Some(3));
    assert!(
        c.events
            .iter()
            .any(|e| matches!(e, Event::NotRepresented { .. }))
            || c.convergence().is_some_and(|k| !k.converged),
        "{:?}",
        c.events
    );
}

#[test]
fn values_at_requested_frequencies_are_solved_not_interpolated() {
    let sets = [&PLATFORM[..5], &["sensor.lambda0=0.28"]].concat();
    let c = curve(&sets, 1.0, 40.0, Some(7));
    for w in [12.345, 33.3] {
        let s = sweep_state(&c, w, Direction::Down).unwrap();
        assert_eq!(s.param, w);
        let (x0, v0) = s.initial_state(2);
        let fmu = fmu_steady(&sets, w, Some((x0, v0)), 60.0);
        for (out, f) in [(Var::BodyX, fmu.body.0), (Var::SensorU, fmu.sensor.0)] {
            assert_close(&format!("{out:?} at {w}"), amp(&c, &s, out), f, 1e-5, f);
        }
    }
}

#[test]
fn too_few_harmonics_are_flagged_and_the_automatic_choice_converges() {
    let low = curve(&PLATFORM, 1.0, 40.0, Some(2));
    assert!(
        low.convergence().is_some_and(|k| !k.converged),
        "H = 2 must be flagged: {:?}",
        low.events
    );
    let auto = curve(&PLATFORM, 1.0, 40.0, None);
    let conv = auto.convergence().unwrap();
    assert!(conv.converged && conv.automatic, "{conv:?}");
    // The large branch at 23 rad/s is stable (H = 1–2 said otherwise): the FMU started on it
    // stays there.
    let large = stable_states_at(&auto, 23.0)
        .into_iter()
        .max_by(|a, b| amp(&auto, a, Var::BodyX).total_cmp(&amp(&auto, b, Var::BodyX)))
        .unwrap();
    let (x0, v0) = large.initial_state(2);
    let fmu = fmu_steady(&PLATFORM, 23.0, Some((x0, v0)), 200.0);
    let tool = amp(&auto, &large, Var::BodyX);
    assert_close("large branch at 23 rad/s", tool, fmu.body.0, 1e-3, tool);
}

#[test]
fn a_bistable_sensor_has_stable_in_well_states_where_the_fmu_settles() {
    // λ0 = 0.4 > λ0* = 0.3. The exact law f(u) = k2·u + 2k3·u·(1 − l0/√(u² + a²)), a = l0 − λ0,
    // vanishes off centre where √(u² + a²) = l0/(1 + k2/(2k3)): the wells at ±u*.
    let (k2, k3, l0, a) = (300.0, 100.0, 0.5, 0.1);
    let r: f64 = l0 / (1.0 + k2 / (2.0 * k3));
    let well = (r * r - a * a).sqrt();
    let platform = [&PLATFORM[..5], &["sensor.lambda0=0.4"]].concat();
    let cases: [(&[&str], f64); 2] = [(&["sensor.lambda0=0.4"], 3.0), (&platform, 3.0)];
    for (sets, w) in cases {
        let c = curve(sets, 1.0, 40.0, None);
        let found = c.events.iter().find_map(|e| match e {
            Event::Bistable { well, .. } => *well,
            _ => None,
        });
        assert!(
            found.is_some_and(|u| (u - well).abs() < 1e-9),
            "{sets:?}: static well {found:?}, analytic {well}"
        );
        let states = stable_states_at(&c, w);
        let mean = |s: &HbSolution| c.family.system(w).output_coeffs(s, Var::SensorU)[0];
        let in_well = states
            .iter()
            .find(|s| (mean(s).abs() - well).abs() < 0.02)
            .unwrap_or_else(|| panic!("{sets:?}: no in-well state near ±{well} m at {w} rad/s"));
        // The FMU started at the static off-centre equilibrium settles on it.
        let n = c.family.system(w).dofs();
        let mut x0 = vec![0.0; n];
        x0[n - 1] = mean(in_well);
        let fmu = fmu_steady(sets, w, Some((x0, vec![0.0; n])), 600.0);
        let what = format!("{sets:?}");
        let (u, u_fmu) = (mean(in_well).abs(), fmu.mean_u.abs());
        assert_close(&format!("{what}: mean u"), u, u_fmu, 1e-3, well);
        let tool = amp(&c, in_well, Var::BodyX);
        assert_close(
            &format!("{what}: body amplitude"),
            tool,
            fmu.body.0,
            1e-3,
            tool,
        );
    }
}

#[test]
fn validity_marks_the_strokes_the_fmu_shows_beyond_the_limit() {
    // The platform's coexisting large branch at 30 rad/s: the FMU started there swings the
    // sensor beyond l0 − λ0 = 0.2 m, and the curve marks that point as outside validity.
    let c = curve(&PLATFORM, 1.0, 40.0, None);
    let large = (0..c.branch.points.len())
        .filter(|&i| c.branch.points[i].stable() == Some(true))
        .min_by(|&a, &b| {
            let d = |i: usize| {
                (c.branch.points[i].solution.param - 30.0).abs()
                    - 1e3 * c.first_harmonic(Var::BodyX, i).0
            };
            d(a).total_cmp(&d(b))
        })
        .unwrap();
    let s = &c.branch.points[large].solution;
    let (x0, v0) = s.initial_state(2);
    let fmu = fmu_steady(&PLATFORM, s.param, Some((x0, v0)), 50.0);
    assert!(fmu.max_u > 0.2, "FMU stroke {}", fmu.max_u);
    assert!(
        !c.valid[large],
        "a stroke of {} m is marked valid",
        fmu.max_u
    );
    assert!(c.events.iter().any(|e| matches!(e, Event::Stroke { .. })));
    // The small branch at the same frequency is within the limit.
    let small = (0..c.branch.points.len())
        .filter(|&i| (c.branch.points[i].solution.param - 30.0).abs() < 0.5)
        .min_by(|&a, &b| {
            c.first_harmonic(Var::BodyX, a)
                .0
                .total_cmp(&c.first_harmonic(Var::BodyX, b).0)
        })
        .unwrap();
    assert!(c.valid[small]);
}

#[test]
fn bistability_is_judged_over_the_range_and_the_h_check_is_finite() {
    let spec_l = |from: f64, to: f64| FreqSpec {
        param: Param::Lambda0,
        ..spec(from, to, Some(3))
    };
    let base = |sets: &[&str]| config(sets).system().unwrap();
    // λ0 continued below λ0* = 0.3 from a bistable base value: not bistable anywhere.
    let below = compute_curve(
        "below".into(),
        base(&["sensor.lambda0=0.4", "road.omega=3"]),
        &spec_l(0.15, 0.29),
    )
    .unwrap();
    assert!(!below
        .events
        .iter()
        .any(|e| matches!(e, Event::Bistable { .. })));
    // Continued into the bistable range: said, at its end.
    let into = compute_curve("into".into(), base(&["road.omega=3"]), &spec_l(0.25, 0.45)).unwrap();
    assert!(into
        .events
        .iter()
        .any(|e| matches!(e, Event::Bistable { at, .. } if *at == 0.45)));
    // H = 1 with a fold: the check skips the fold (singular at fixed ω) and stays finite.
    let c = curve(&[], 1.0, 40.0, Some(1));
    let k = c.convergence().unwrap();
    assert!(k.change.is_finite() && !k.converged, "{k:?}");
}
