//! The harmonic-balance crate against analytic results on the Duffing oscillator
//! `ẍ + c·ẋ + k·x + γ·x³ = F·cos ωt`: the single-harmonic curve, its folds and backbone, the
//! stability and sweeps that jump at the folds, and fold location.

use nalgebra::{DMatrix, DVector};
use num_dual::DualNum;
use qzs_hb::bifurcation::{classify, Kind, Scope};
use qzs_hb::continuation::{continue_branch, Family, Settings};
use qzs_hb::stability::critical_multiplier;
use qzs_hb::sweep::{sweep, Landing, SweepSettings};
use qzs_hb::HbSolution;
use qzs_hb::{HarmonicBalance, Oscillator};

/// ẍ + c·ẋ + k·x + γ·x³ = F·cos ωt.
#[derive(Clone)]
struct Duffing {
    c: f64,
    k: f64,
    gamma: f64,
    f: f64,
    omega: f64,
}

impl Oscillator for Duffing {
    fn dofs(&self) -> usize {
        1
    }
    fn omega(&self) -> f64 {
        self.omega
    }
    fn accelerations<T: DualNum<Primitive = f64> + Copy>(
        &self,
        x: &[T],
        v: &[T],
        t: f64,
        out: &mut [T],
    ) {
        out[0] = -(v[0] * self.c) - x[0] * self.k - x[0] * x[0] * x[0] * self.gamma
            + (self.omega * t).cos() * self.f;
    }
}

struct OmegaFamily(Duffing);
impl Family for OmegaFamily {
    type Sys = Duffing;
    fn system(&self, omega: f64) -> Duffing {
        Duffing {
            omega,
            ..self.0.clone()
        }
    }
}

const DUFFING: Duffing = Duffing {
    c: 0.05,
    k: 1.0,
    gamma: 0.5,
    f: 0.1,
    omega: 1.0,
};

/// First-order (single-harmonic) frequency–amplitude relation, solved for ω on the outer
/// side (`+`) of the peak: [(k + ¾γA² − ω²)² + (cω)²]·A² = F².
fn omega_outer(d: &Duffing, a: f64) -> Option<f64> {
    let kk = d.k + 0.75 * d.gamma * a * a;
    let b = 2.0 * kk - d.c * d.c;
    let disc = b * b - 4.0 * (kk * kk - d.f * d.f / (a * a));
    (disc >= 0.0).then(|| ((b + disc.sqrt()) / 2.0).sqrt())
}

/// Local extrema of ω_outer(A): the analytic fold frequencies (golden-section refined).
fn analytic_folds(d: &Duffing) -> Vec<f64> {
    let grid: Vec<f64> = (1..20000).map(|i| i as f64 * 1e-4).collect();
    let w: Vec<Option<f64>> = grid.iter().map(|&a| omega_outer(d, a)).collect();
    let mut folds = vec![];
    for i in 1..grid.len() - 1 {
        if let (Some(a), Some(b), Some(c)) = (w[i - 1], w[i], w[i + 1]) {
            if (b - a) * (c - b) < 0.0 {
                let sign = if b > a { -1.0 } else { 1.0 };
                let (mut lo, mut hi) = (grid[i - 1], grid[i + 1]);
                let g = |x: f64| sign * omega_outer(d, x).unwrap();
                for _ in 0..100 {
                    let (m1, m2) = (lo + (hi - lo) * 0.382, lo + (hi - lo) * 0.618);
                    if g(m1) < g(m2) {
                        hi = m2
                    } else {
                        lo = m1
                    }
                }
                folds.push(omega_outer(d, 0.5 * (lo + hi)).unwrap());
            }
        }
    }
    folds
}

#[test]
fn duffing_single_harmonic_matches_the_analytic_first_order_curve_folds_and_backbone() {
    let d = DUFFING;
    let hb = HarmonicBalance::new(1);
    let guess = DVector::from_vec(vec![0.0, d.f / (d.k - 0.25), 0.0]);
    let branch = continue_branch(
        &hb,
        &OmegaFamily(d.clone()),
        &guess,
        Settings::new(0.5, 2.0),
    )
    .unwrap();
    assert!(branch.stopped.is_empty(), "{:?}", branch.stopped);
    // Every point satisfies the first-order relation.
    for p in &branch.points {
        let (a, w) = (
            p.solution.coeffs[1].hypot(p.solution.coeffs[2]),
            p.solution.omega,
        );
        let lhs = ((d.k + 0.75 * d.gamma * a * a - w * w).powi(2) + (d.c * w).powi(2)) * a * a;
        assert!(
            (lhs - d.f * d.f).abs() < 1e-10 * d.f * d.f,
            "ω = {w}: relation off by {}",
            lhs - d.f * d.f
        );
        assert!(
            p.solution.coeffs[0].abs() < 1e-12,
            "no constant term for a symmetric system"
        );
    }
    // Two folds, at the analytic frequencies.
    let analytic = analytic_folds(&d);
    assert_eq!(analytic.len(), 2, "{analytic:?}");
    assert_eq!(branch.folds.len(), 2, "{:?}", branch.folds);
    let mut found: Vec<f64> = branch.folds.iter().map(|f| f.param).collect();
    found.sort_by(f64::total_cmp);
    let mut expected = analytic.clone();
    expected.sort_by(f64::total_cmp);
    for (f, e) in found.iter().zip(&expected) {
        assert!((f - e).abs() < 1e-4 * e, "fold at {f} vs analytic {e}");
    }
    // Backbone: at the peak amplitude, ω² = k + ¾γA² − c²/2.
    let peak = branch
        .points
        .iter()
        .map(|p| {
            (
                p.solution.coeffs[1].hypot(p.solution.coeffs[2]),
                p.solution.omega,
            )
        })
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .unwrap();
    let backbone = (d.k + 0.75 * d.gamma * peak.0 * peak.0 - d.c * d.c / 2.0).sqrt();
    assert!(
        (peak.1 - backbone).abs() < 2e-3 * backbone,
        "peak at ω = {} vs backbone {backbone}",
        peak.1
    );
}

/// The Duffing curve over 0.5–2 (H = 3) with every point's critical multiplier.
fn stable_branch(hb: &HarmonicBalance) -> qzs_hb::continuation::Branch {
    let d = DUFFING;
    let guess = DVector::from_vec(vec![0.0, d.f / (d.k - 0.25), 0.0, 0.0, 0.0, 0.0, 0.0]);
    let family = OmegaFamily(d.clone());
    let mut branch = continue_branch(hb, &family, &guess, Settings::new(0.5, 2.0)).unwrap();
    for p in branch.points.iter_mut() {
        let sys = family.system(p.solution.param);
        p.multiplier = Some(critical_multiplier(&sys, &p.solution));
    }
    branch
}

/// The located events of `branch` (see [`classify`]).
fn events_of(
    hb: &HarmonicBalance,
    branch: &qzs_hb::continuation::Branch,
) -> Vec<qzs_hb::bifurcation::Bifurcation> {
    let family = OmegaFamily(DUFFING);
    classify(
        hb,
        &family,
        branch,
        |s| critical_multiplier(&family.system(s.param), s),
        Scope {
            from: 0,
            join_tolerance: 2e-2,
        },
    )
}

#[test]
fn duffing_stability_changes_at_the_folds() {
    let hb = HarmonicBalance::new(3);
    let branch = stable_branch(&hb);
    assert_eq!(branch.folds.len(), 2);
    let (f1, f2) = (branch.folds[0].index, branch.folds[1].index);
    let (w1, w2) = (branch.folds[0].param, branch.folds[1].param);
    // Stable outside the folds, unstable between them (the middle branch); points within 0.2 %
    // of a fold frequency are left out (the multiplier crosses 1 there).
    for (i, p) in branch.points.iter().enumerate() {
        let w = p.solution.omega;
        if (w - w1).abs() < 2e-3 * w1 || (w - w2).abs() < 2e-3 * w2 {
            continue;
        }
        let expected = !(i > f1 && i < f2);
        assert_eq!(
            p.stable(),
            Some(expected),
            "point {i} at ω = {w}: max multiplier {:?}",
            p.max_multiplier()
        );
    }
    assert_eq!(
        events_of(&hb, &branch)
            .iter()
            .map(|e| e.kind)
            .collect::<Vec<_>>(),
        vec![Kind::Fold, Kind::Fold],
        "the stability changes at the folds are the folds"
    );
}

#[test]
fn duffing_sweeps_jump_at_the_folds() {
    let hb = HarmonicBalance::new(3);
    let branch = stable_branch(&hb);
    let events = events_of(&hb, &branch);
    let family = OmegaFamily(DUFFING);
    let amp =
        |i: usize| branch.points[i].solution.coeffs[1].hypot(branch.points[i].solution.coeffs[2]);
    let land = |start: &HbSolution, beyond: f64| settle_duffing(&hb, &family.system(beyond), start);
    let settings = |up: bool| SweepSettings {
        up,
        match_tolerance: 2e-2,
        beyond: 2e-3,
        retry: 1e-2,
        range: (0.5, 2.0),
        scale: 1.5,
    };
    let up = sweep(&branch, &events, &settings(true), amp, land);
    let down = sweep(&branch, &events, &settings(false), amp, land);
    assert_eq!(up.jumps.len(), 1);
    assert_eq!(down.jumps.len(), 1);
    assert!(up
        .jumps
        .iter()
        .chain(&down.jumps)
        .all(|j| j.cause == Kind::Fold));
    let (upper_fold, lower_fold) = (
        branch.folds[0].param.max(branch.folds[1].param),
        branch.folds[0].param.min(branch.folds[1].param),
    );
    assert!(
        (up.jumps[0].param - upper_fold).abs() < 0.02,
        "up-sweep jumps down at {} (fold {upper_fold})",
        up.jumps[0].param
    );
    assert!(
        (down.jumps[0].param - lower_fold).abs() < 0.02,
        "down-sweep jumps up at {} (fold {lower_fold})",
        down.jumps[0].param
    );
    assert!(
        amp(up.jumps[0].to) < amp(up.jumps[0].from),
        "the up-sweep drops"
    );
    assert!(
        amp(down.jumps[0].to) > amp(down.jumps[0].from),
        "the down-sweep jumps up"
    );
}

/// Where the Duffing oscillator settles from `start`'s initial state: classical RK4 (200 steps
/// per period) over 400 periods, then harmonic balance from one sampled period.
fn settle_duffing(hb: &HarmonicBalance, sys: &Duffing, start: &HbSolution) -> Landing {
    let (x0, v0) = start.initial_state(1);
    let (mut x, mut v) = (x0[0], v0[0]);
    let period = 2.0 * std::f64::consts::PI / sys.omega;
    let steps = 200;
    let h = period / steps as f64;
    let acc = |x: f64, v: f64, t: f64| {
        let mut out = [0.0];
        sys.accelerations(&[x], &[v], t, &mut out);
        out[0]
    };
    let mut samples = vec![];
    for n in 0..400 * steps {
        let t = n as f64 * h;
        if n >= 399 * steps {
            samples.push(x);
        }
        let (k1x, k1v) = (v, acc(x, v, t));
        let (k2x, k2v) = (
            v + 0.5 * h * k1v,
            acc(x + 0.5 * h * k1x, v + 0.5 * h * k1v, t + 0.5 * h),
        );
        let (k3x, k3v) = (
            v + 0.5 * h * k2v,
            acc(x + 0.5 * h * k2x, v + 0.5 * h * k2v, t + 0.5 * h),
        );
        let (k4x, k4v) = (v + h * k3v, acc(x + h * k3x, v + h * k3v, t + h));
        x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    }
    let m = hb.per_dof();
    let mut guess = DVector::zeros(m);
    for (j, xj) in samples.iter().enumerate() {
        let th = 2.0 * std::f64::consts::PI * j as f64 / steps as f64;
        guess[0] += xj / steps as f64;
        for k in 1..=hb.harmonics {
            guess[2 * k - 1] += 2.0 * xj * (k as f64 * th).cos() / steps as f64;
            guess[2 * k] += 2.0 * xj * (k as f64 * th).sin() / steps as f64;
        }
    }
    let (coeffs, _) = hb.solve(sys, &guess).unwrap();
    Landing::Settled(HbSolution {
        omega: sys.omega,
        param: sys.omega,
        coeffs,
        harmonics: hb.harmonics,
    })
}

#[test]
fn single_harmonic_folds_are_located_at_the_analytic_fold_points() {
    // With one harmonic (and the AFT's 8 samples, exact for a cubic) harmonic balance is the
    // classical frequency-response equation G(a, ω) = a·[(k − ω² + ¾γa)² + c²ω²] − F² = 0,
    // a = A². Its folds solve G = 0 and ∂G/∂a = 0; Newton on both from each located fold.
    let d = DUFFING;
    let hb = HarmonicBalance::new(1);
    let guess = DVector::from_vec(vec![0.0, d.f / (d.k - 0.25), 0.0]);
    let family = OmegaFamily(d.clone());
    let branch = continue_branch(&hb, &family, &guess, Settings::new(0.5, 2.0)).unwrap();
    assert_eq!(branch.folds.len(), 2);
    let g = |a: f64, w: f64| {
        let s = d.k - w * w + 0.75 * d.gamma * a;
        [
            a * (s * s + d.c * d.c * w * w) - d.f * d.f,
            s * s + d.c * d.c * w * w + 1.5 * d.gamma * a * s,
        ]
    };
    for fold in &branch.folds {
        let c = &fold.solution.coeffs;
        let (mut a, mut w) = (c[1] * c[1] + c[2] * c[2], fold.param);
        for _ in 0..50 {
            let r = g(a, w);
            let e = 1e-7;
            let (ra, rw) = (g(a + e * a, w), g(a, w + e * w));
            let j = DMatrix::from_row_slice(
                2,
                2,
                &[
                    (ra[0] - r[0]) / (e * a),
                    (rw[0] - r[0]) / (e * w),
                    (ra[1] - r[1]) / (e * a),
                    (rw[1] - r[1]) / (e * w),
                ],
            );
            let step = j
                .lu()
                .solve(&DVector::from_vec(vec![-r[0], -r[1]]))
                .unwrap();
            a += step[0];
            w += step[1];
        }
        assert!(
            (fold.param - w).abs() < 1e-7 * w,
            "fold located at ω = {}, analytic {w}",
            fold.param
        );
    }
}

#[test]
fn linear_limit_matches_the_closed_form_response_and_floquet_multipliers() {
    // γ = 0: x = Re(F/(k − ω² + icω)·e^{iωt}); the monodromy matrix has the eigenvalues
    // e^{λT} with λ = −c/2 ± i√(k − c²/4), so both multipliers have modulus e^{−cT/2}.
    let sys = Duffing {
        gamma: 0.0,
        omega: 1.3,
        ..DUFFING
    };
    let hb = HarmonicBalance::new(3);
    let (coeffs, _) = hb.solve(&sys, &DVector::zeros(7)).unwrap();
    let denom = nalgebra::Complex::new(sys.k - sys.omega * sys.omega, sys.c * sys.omega);
    let exact = nalgebra::Complex::new(sys.f, 0.0) / denom;
    // x = a1·cos ωt + b1·sin ωt = Re((a1 − i·b1)·e^{iωt}).
    assert!(
        (coeffs[1] - exact.re).abs() < 1e-12,
        "a1 {} vs {}",
        coeffs[1],
        exact.re
    );
    assert!(
        (-coeffs[2] - exact.im).abs() < 1e-12,
        "b1 {} vs {}",
        coeffs[2],
        -exact.im
    );
    let sol = HbSolution {
        omega: sys.omega,
        param: sys.omega,
        coeffs,
        harmonics: 3,
    };
    let period = 2.0 * std::f64::consts::PI / sys.omega;
    let expected = (-0.5 * sys.c * period).exp();
    let mu = qzs_hb::stability::floquet_multipliers(&sys, &sol, 400);
    for m in &mu {
        assert!(
            (m - expected).abs() < 1e-9,
            "multiplier {m} vs e^(-cT/2) = {expected}"
        );
    }
    assert!((critical_multiplier(&sys, &sol).norm() - expected).abs() < 1e-9);
}

/// `locate_between` brackets a sign change of its test value to the resolution asked: a
/// chosen frequency on a segment of the Duffing curve, by regula falsi and where the value is
/// NaN on one side (bisection); the point returned lies on the far side.
#[test]
fn locating_a_sign_change_reaches_the_resolution_on_the_far_side() {
    use qzs_hb::continuation::locate_between;
    let d = DUFFING;
    let hb = HarmonicBalance::new(1);
    let family = OmegaFamily(d.clone());
    let guess = DVector::from_vec(vec![0.0, d.f / (d.k - 0.25), 0.0]);
    let branch = continue_branch(&hb, &family, &guess, Settings::new(0.5, 0.9)).unwrap();
    let (a, b) = (&branch.points[3].solution, &branch.points[4].solution);
    let target = a.param + 0.3 * (b.param - a.param);
    let straight = |s: &HbSolution, _: f64| s.param - target;
    let nan_below = |s: &HbSolution, _: f64| {
        if s.param < target {
            f64::NAN
        } else {
            s.param - target
        }
    };
    for value in [&straight as &dyn Fn(&HbSolution, f64) -> f64, &nan_below] {
        let found = locate_between(&hb, &family, (a, b), value, 1e-10).expect("located");
        assert!(found.param >= target, "{} is not on b's side", found.param);
        assert!(
            found.param - target < 1e-9 * target,
            "{} is {} past {target}",
            found.param,
            found.param - target
        );
    }
    // No sign change: nothing located.
    assert!(locate_between(&hb, &family, (a, b), |s, _| s.param, 1e-10).is_none());
}

/// A first-harmonic solution of the Duffing oscillator at `omega`, by Newton from the linear
/// response (the lower branch above the resonance, the only one below it).
fn solved(hb: &HarmonicBalance, d: &Duffing, omega: f64) -> HbSolution {
    let sys = Duffing { omega, ..d.clone() };
    let guess = DVector::from_vec(vec![0.0, d.f / (d.k - omega * omega), 0.0]);
    let (coeffs, _) = hb.solve(&sys, &guess).unwrap();
    HbSolution {
        omega,
        param: omega,
        coeffs,
        harmonics: 1,
    }
}

#[test]
fn branches_from_both_ends_and_from_a_seed_are_joined_once() {
    use qzs_hb::branches::{continue_both_ends, continue_seed, on_branch, Assembly};
    let d = DUFFING;
    let hb = HarmonicBalance::new(1);
    let family = OmegaFamily(d.clone());
    let folds = analytic_folds(&d);
    let (lo_fold, hi_fold) = (folds[0].min(folds[1]), folds[0].max(folds[1]));
    // Ending inside the fold region on the lower branch: the forward branch from 0.5 runs
    // over the upper branch and stops once past the end, so the end's own (lower) state is
    // on another branch, continued back from there and joined to the first.
    let end = 0.5 * (lo_fold + hi_fold);
    let a = Assembly {
        from: 0.5,
        to: end,
        control: Default::default(),
        // Points between two continuation steps lie this close to the chord (the
        // application's default).
        known_branch: 2e-2,
    };
    let first = solved(&hb, &d, 0.5);
    let last = solved(&hb, &d, end);
    let both = continue_both_ends(&hb, &family, &a, &first, Some(&last)).unwrap();
    let forward = qzs_hb::continuation::continue_branch(
        &hb,
        &family,
        &first.coeffs,
        a.control.run(a.from, a.to),
    )
    .unwrap();
    assert!(!on_branch(&forward, &last, a.known_branch));
    assert_eq!(
        both.breaks.len(),
        1,
        "two branches joined: {:?}",
        both.breaks
    );
    assert!(on_branch(&both, &last, a.known_branch));
    // Every point of the joined set satisfies the first-order relation (no stray points).
    for p in &both.points {
        let (amp, w) = (
            p.solution.coeffs[1].hypot(p.solution.coeffs[2]),
            p.solution.omega,
        );
        let lhs =
            ((d.k + 0.75 * d.gamma * amp * amp - w * w).powi(2) + (d.c * w).powi(2)) * amp * amp;
        assert!((lhs - d.f * d.f).abs() < 1e-9 * d.f * d.f, "ω = {w}");
    }
    // The end's state is known now: as a seed it is a duplicate.
    assert!(continue_seed(&hb, &family, &a, &last, &both).is_none());
    // Continued down from the end, that branch turns at the lower fold onto the middle one,
    // which leaves the range at its end.
    let back = continue_seed(&hb, &family, &a, &last, &forward).expect("a new branch");
    assert_eq!(back.folds.len(), 1, "{:?}", back.folds);
    assert!((back.folds[0].param - lo_fold).abs() < 1e-4 * lo_fold);
    let amp = |s: &HbSolution| s.coeffs[1].hypot(s.coeffs[2]);
    let exit = &back.points.last().unwrap().solution;
    let upper = &forward.points.last().unwrap().solution;
    assert!((exit.param - end).abs() < 1e-9 * end);
    assert!(
        amp(&last) < amp(exit) && amp(exit) < amp(upper),
        "the middle branch"
    );
}

#[test]
fn a_seeded_branch_is_cut_where_it_meets_a_known_one() {
    use qzs_hb::branches::{continue_seed, on_branch, Assembly};
    let d = DUFFING;
    let hb = HarmonicBalance::new(1);
    let family = OmegaFamily(d.clone());
    let folds = analytic_folds(&d);
    let hi_fold = folds[0].max(folds[1]);
    let first = solved(&hb, &d, 0.5);
    // Over the whole S-curve: a seed on the middle branch, with only the upper branch known,
    // gives the middle and lower branches, cut just past the upper fold where it meets it.
    let wide = Assembly {
        from: 0.5,
        to: 2.0,
        control: Default::default(),
        known_branch: 2e-2,
    };
    let full = continue_branch(&hb, &family, &first.coeffs, wide.control.run(0.5, 2.0)).unwrap();
    let (f_up, f_lo) = (full.folds[0].index, full.folds[1].index);
    assert!(
        (full.folds[0].param - hi_fold).abs() < 1e-4 * hi_fold,
        "the upper fold first"
    );
    let known = full.clone().truncated(f_up);
    let seed = &full.points[(f_up + f_lo) / 2].solution;
    let seeded = continue_seed(&hb, &family, &wide, seed, &known).expect("a new branch");
    let junction = &seeded.points.last().unwrap().solution;
    assert!(on_branch(&known, junction, wide.known_branch));
    assert!(
        (junction.param - hi_fold).abs() < 0.01 * hi_fold,
        "{}",
        junction.param
    );
    assert!(!on_branch(
        &known,
        &seeded.points[0].solution,
        wide.known_branch
    ));
    assert_eq!(seeded.folds.len(), 2, "both folds: {:?}", seeded.folds);
}
