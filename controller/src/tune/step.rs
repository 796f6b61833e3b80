//! One convex step of the convex–concave iteration, as second-order cone programs (Clarabel).
//!
//! At the iterate `ρ_k` each sample's denominator `D_i(ρ)` is bounded below by the affine
//! `L_i(ρ) = Re{conj(D_i(ρ_k))·D_i(ρ)}/|D_i(ρ_k)| ≤ |D_i(ρ)|`, exact at `ρ_k`. So
//! `|N_i(ρ)| ≤ γ·L_i(ρ)` is a cone constraint that implies `|N_i/D_i| ≤ γ`: every feasible
//! step really meets the bound. `L_i(ρ) > 0` at every sample keeps the Nyquist winding of the
//! (stable) start. The peak objective is minimised by bisection on γ (each a feasibility SOCP,
//! the step closest to `ρ_k`); the RMS objective `Σ w_i·|N_i|²/|D_i|²` by one SOCP with the
//! rotated cones `|N_i|² ≤ s_i·L_i`. Limits are cones `|N_lim,i| ≤ limit·L_i`; a violated limit
//! is first reduced (the same bisection on the limits' common scale).

use super::error::Result;
use super::samples::{Affine, LoopSample, Perf, C};
use super::{Gain, Gains, Limit, Objective, TuneSpec};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

/// Limits enter the convex step tightened by this factor, so that a step that sits on a limit
/// on the current samples still meets it when resampled on a grid refined around the new peak.
const BACK_OFF: f64 = 0.998;

/// A real affine form in the SOCP's variables `[α, δ, extra…]`: `c0 + Σ c_j·x_j`.
#[derive(Clone, Debug, PartialEq)]
struct Lin {
    c0: f64,
    c: Vec<f64>,
}

impl Lin {
    fn new(c0: f64, n: usize) -> Lin {
        Lin {
            c0,
            c: vec![0.0; n],
        }
    }
    fn scaled(&self, k: f64) -> Lin {
        Lin {
            c0: self.c0 * k,
            c: self.c.iter().map(|v| v * k).collect(),
        }
    }
    fn plus(&self, o: &Lin) -> Lin {
        Lin {
            c0: self.c0 + o.c0,
            c: self.c.iter().zip(&o.c).map(|(a, b)| a + b).collect(),
        }
    }
}

/// The SOCP's gain variables, centred and scaled: `ρ_j = g_j + span_j·x_j` (span: the
/// gain's interval), so that `x = 0` is the iterate and every variable is of order one.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Frame {
    g: Gains,
    span: [f64; 2],
}

impl Frame {
    fn new(spec: &TuneSpec, g: &Gains) -> Frame {
        Frame {
            g: *g,
            span: spec.bounds.map(|(lo, hi)| hi - lo),
        }
    }

    /// The gains at the variables `x`.
    fn at(&self, x: &[f64]) -> Gains {
        [
            self.g[0] + self.span[0] * x[0],
            self.g[1] + self.span[1] * x[1],
        ]
    }
}

/// Real and imaginary parts of a complex affine form in (α, δ), times `scale`, in the frame's
/// variables, padded to `n` variables.
fn parts(a: &Affine, scale: C, n: usize, f: &Frame) -> (Lin, Lin) {
    let (c0, ca, cd) = (
        a.at(&f.g) * scale,
        a.ca * scale * f.span[0],
        a.cd * scale * f.span[1],
    );
    let mut re = Lin::new(c0.re, n);
    let mut im = Lin::new(c0.im, n);
    re.c[0] = ca.re;
    re.c[1] = cd.re;
    im.c[0] = ca.im;
    im.c[1] = cd.im;
    (re, im)
}

/// The lower bound `L_i(ρ)` of `|D_i(ρ)|` at the iterate `g`.
fn lower_bound(s: &LoopSample, f: &Frame, n: usize) -> Lin {
    let dk = s.den().at(&f.g);
    parts(&s.den(), dk.conj() / dk.norm(), n, f).0
}

/// Cones and rows of one SOCP (`s = b − A·x ∈ K`).
#[derive(Default)]
struct Program {
    rows: Vec<Lin>,
    cones: Vec<SupportedConeT<f64>>,
}

impl Program {
    fn zero(&mut self, l: Lin) {
        self.rows.push(l);
        self.cones.push(SupportedConeT::ZeroConeT(1));
    }
    fn nonneg(&mut self, l: Lin) {
        self.rows.push(l);
        self.cones.push(SupportedConeT::NonnegativeConeT(1));
    }
    fn soc(&mut self, ls: Vec<Lin>) {
        self.cones.push(SupportedConeT::SecondOrderConeT(ls.len()));
        self.rows.extend(ls);
    }

    /// Minimises `½xᵀPx + qᵀx` (P diagonal); `None` unless solved.
    fn solve(&self, p_diag: &[f64], q: &[f64]) -> Option<Vec<f64>> {
        let n = q.len();
        let p: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| if i == j { p_diag[i] } else { 0.0 })
                    .collect()
            })
            .collect();
        let a: Vec<Vec<f64>> = self
            .rows
            .iter()
            .map(|r| r.c.iter().map(|v| -v).collect())
            .collect();
        let b: Vec<f64> = self.rows.iter().map(|r| r.c0).collect();
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(200)
            .tol_gap_abs(1e-7)
            .tol_gap_rel(1e-7)
            .tol_feas(1e-7)
            .build()
            .ok()?;
        let mut solver = DefaultSolver::new(
            &CscMatrix::from(&p),
            q,
            &CscMatrix::from(&a),
            &b,
            &self.cones,
            settings,
        )
        .ok()?;
        solver.solve();
        if std::env::var_os("QZS_DEBUG_SOCP").is_some() {
            eprintln!(
                "socp: {:?} after {} iterations",
                solver.solution.status, solver.solution.iterations
            );
        }
        matches!(
            solver.solution.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        )
        .then(|| solver.solution.x.clone())
    }
}

/// The numerator a limit bounds, per unit road, its factor to the limit's unit, and the
/// limit in the same unit (the sample's own scale: road amplitude, tyre, wheel load).
fn limit_form(s: &LoopSample, l: Limit, value: f64) -> (Affine, C, f64) {
    let sc = s.scale;
    let z0 = C::new(sc.z0, 0.0);
    match l {
        Limit::MaxForce => (s.force_num(), z0, value),
        Limit::MaxTravel => (s.num(Perf::Travel), z0, value),
        Limit::MaxTyreLoad => (
            s.num(Perf::Tyre),
            C::new(sc.tyre.0, s.omega * sc.tyre.1) * sc.z0,
            value * sc.wheel_load,
        ),
    }
}

/// Value of a limit's quantity at gains `g` over all samples (its largest amplitude).
pub fn limit_value(samples: &[LoopSample], l: Limit, g: &Gains) -> f64 {
    samples
        .iter()
        .map(|s| {
            let (num, scale, unit) = limit_form(s, l, 1.0);
            (num.at(g) * scale / s.den().at(g)).norm() / unit
        })
        .fold(0.0, f64::max)
}

/// The base program: fixed gains, box bounds, trust region, `L_i ≥ ε`, and the limits, each
/// scaled by `scale_limits` (1: as given).
fn base(
    spec: &TuneSpec,
    samples: &[LoopSample],
    g: &Gains,
    radius: f64,
    n: usize,
    scale_limits: f64,
) -> Program {
    let f = Frame::new(spec, g);
    let mut p = Program::default();
    for gain in Gain::ALL {
        let i = gain.index();
        let mut x = Lin::new(0.0, n);
        x.c[i] = 1.0;
        if !spec.free.contains(&gain) {
            p.zero(x);
            continue;
        }
        let (lo, hi) = spec.bounds[i];
        let up = ((hi - g[i]) / f.span[i]).min(radius).max(0.0);
        let down = ((g[i] - lo) / f.span[i]).min(radius).max(0.0);
        p.nonneg(x.scaled(-1.0).plus(&Lin::new(up, n)));
        p.nonneg(x.plus(&Lin::new(down, n)));
    }
    for s in samples {
        let l = lower_bound(s, &f, n);
        p.nonneg(l.plus(&Lin::new(-1e-9, n)));
        for &(lim, value) in &spec.limits {
            let (num, scale, limit) = limit_form(s, lim, value);
            let (re, im) = parts(&num, scale, n, &f);
            p.soc(vec![l.scaled(limit * scale_limits * BACK_OFF), re, im]);
        }
    }
    p
}

/// Weights `P`, `q` pulling the scaled gain variables toward the iterate (`x = 0`).
fn proximity(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut pd = vec![0.0; n];
    pd[0] = 2.0;
    pd[1] = 2.0;
    (pd, vec![0.0; n])
}

/// Bisection on the scale `t ∈ [0, hi]` of the cones `make(t)`: the smallest feasible `t` (to
/// a relative 1e-6) and the step closest to `g` there.
fn bisect(
    spec: &TuneSpec,
    g: &Gains,
    hi: f64,
    make: impl Fn(f64) -> Program,
) -> Option<(f64, Gains)> {
    let f = Frame::new(spec, g);
    let (pd, q) = proximity(2);
    // The iterate meets `hi` on the cones' boundary; where the solver cannot certify that,
    // a little more slack.
    let mut best = [1.0, 1.0 + 1e-4, 1.0 + 1e-2]
        .iter()
        .find_map(|k| make(hi * k).solve(&pd, &q).map(|x| (hi * k, f.at(&x))))?;
    // A convex step rarely halves the bound: bisect [top/2, top] first, [0, top/2] only if the
    // half is feasible; to 1e-5 relative (the outer loop stops at 1e-4).
    let mut top = best.0;
    let mut lo = 0.5 * top;
    if let Some(x) = make(lo).solve(&pd, &q) {
        best = (lo, f.at(&x));
        top = lo;
        lo = 0.0;
    }
    for _ in 0..40 {
        if top - lo <= 1e-5 * top {
            break;
        }
        let mid = 0.5 * (lo + top);
        match make(mid).solve(&pd, &q) {
            Some(x) => {
                best = (mid, f.at(&x));
                top = mid;
            }
            None => lo = mid,
        }
    }
    Some(best)
}

/// The largest ratio of a limit's quantity to its value at `g` (≤ 1: all limits hold).
pub fn limit_ratio(spec: &TuneSpec, samples: &[LoopSample], g: &Gains) -> (f64, Option<Limit>) {
    spec.limits
        .iter()
        .map(|&(l, v)| (limit_value(samples, l, g) / v, Some(l)))
        .fold((0.0, None), |a, b| if b.0 > a.0 { b } else { a })
}

/// The step from `g` within the trust region `radius` (relative to each interval): the gains
/// that minimise the convex bound. Where a limit is violated at `g`, the step reduces the
/// largest violation instead.
pub fn step(spec: &TuneSpec, samples: &[LoopSample], g: &Gains, radius: f64) -> Result<Gains> {
    let mut next = free_step(spec, samples, g, radius)?;
    // The fixed gains exactly as they were (the solver meets the equality to round-off).
    for gain in Gain::ALL {
        let i = gain.index();
        next[i] = if spec.free.contains(&gain) {
            // The solver meets the box to its tolerance: never a hair outside it.
            next[i].clamp(spec.bounds[i].0, spec.bounds[i].1)
        } else {
            g[i]
        };
    }
    Ok(next)
}

fn free_step(spec: &TuneSpec, samples: &[LoopSample], g: &Gains, radius: f64) -> Result<Gains> {
    let (ratio, _) = limit_ratio(spec, samples, g);
    if ratio > 1.0 {
        // At g every limit holds when scaled by `ratio`: find the smallest common scale.
        let phase1 = |t: f64| base(spec, samples, g, radius, 2, t);
        // No certified step: stay (the outer loop then shrinks its trust region).
        return Ok(bisect(spec, g, ratio * (1.0 + 1e-6), phase1).map_or(*g, |(_, next)| next));
    }
    match spec.objective {
        Objective::Peak => peak_step(spec, samples, g, radius),
        Objective::Rms {
            output,
            class,
            speed,
        } => rms_step(spec, samples, g, radius, output, class, speed),
    }
}

/// The peak objective's value: the largest body transmissibility over the samples.
pub fn peak(samples: &[LoopSample], g: &Gains) -> (f64, f64) {
    samples
        .iter()
        .map(|s| (s.closed(Perf::Body, g).norm(), s.omega))
        .fold((0.0, f64::NAN), |a, b| if b.0 > a.0 { b } else { a })
}

fn peak_step(spec: &TuneSpec, samples: &[LoopSample], g: &Gains, radius: f64) -> Result<Gains> {
    let (now, _) = peak(samples, g);
    // Active set: the samples whose response or limit use is at least half its bound at g; the
    // others are checked at the step and added if they would be violated there.
    let uses = |s: &LoopSample, x: &Gains, gamma: f64| {
        let l = lower_bound_at(s, g, x);
        let body = s.num(Perf::Body).at(x).norm() / (gamma * l);
        let lims = spec.limits.iter().map(|&(lim, value)| {
            let (num, scale, limit) = limit_form(s, lim, value);
            (num.at(x) * scale).norm() / (limit * BACK_OFF * l)
        });
        if l <= 1e-9 {
            f64::INFINITY
        } else {
            lims.fold(body, f64::max)
        }
    };
    let mut active: Vec<LoopSample> = samples
        .iter()
        .filter(|s| uses(s, g, now) >= 0.5)
        .copied()
        .collect();
    loop {
        let make = |gamma: f64| {
            let mut p = base(spec, &active, g, radius, 2, 1.0);
            let f = Frame::new(spec, g);
            for s in &active {
                let (re, im) = parts(&s.num(Perf::Body), C::new(1.0, 0.0), 2, &f);
                p.soc(vec![lower_bound(s, &f, 2).scaled(gamma), re, im]);
            }
            p
        };
        // No certified step: stay (the outer loop then shrinks its trust region).
        let Some((gamma, next)) = bisect(spec, g, now * (1.0 + 1e-6), make) else {
            return Ok(*g);
        };
        let missing: Vec<LoopSample> = samples
            .iter()
            .filter(|s| !active.contains(s) && uses(s, &next, gamma) > 1.0 + 1e-9)
            .copied()
            .collect();
        if missing.is_empty() {
            return Ok(next);
        }
        active.extend(missing);
    }
}

/// `L_i` of the iterate `g`, evaluated at gains `x`.
fn lower_bound_at(s: &LoopSample, g: &Gains, x: &Gains) -> f64 {
    let dk = s.den().at(g);
    (dk.conj() * s.den().at(x)).re / dk.norm()
}

/// ISO 8608 road PSD in angular frequency [m²/(rad/s)] at `omega` for `class` and `speed`.
pub fn iso_psd(omega: f64, class: i32, speed: f64) -> f64 {
    use qzs_model::excitation::{iso8608_gd_n0, ISO8608_N0};
    let n = omega / (2.0 * std::f64::consts::PI * speed);
    iso8608_gd_n0(class) * (n / ISO8608_N0).powi(-2) / (2.0 * std::f64::consts::PI * speed)
}

/// Trapezoid weights `PSD(ω_i)·Δω_i` of the samples.
pub fn rms_weights(samples: &[LoopSample], class: i32, speed: f64) -> Vec<f64> {
    let w: Vec<f64> = samples.iter().map(|s| s.omega).collect();
    (0..w.len())
        .map(|i| {
            let lo = if i > 0 { 0.5 * (w[i] - w[i - 1]) } else { 0.0 };
            let hi = if i + 1 < w.len() {
                0.5 * (w[i + 1] - w[i])
            } else {
                0.0
            };
            iso_psd(w[i], class, speed) * (lo + hi)
        })
        .collect()
}

/// The RMS objective's value [unit of the output].
pub fn rms(samples: &[LoopSample], g: &Gains, output: Perf, class: i32, speed: f64) -> f64 {
    let w = rms_weights(samples, class, speed);
    samples
        .iter()
        .zip(&w)
        .map(|(s, w)| w * s.closed(output, g).norm_sqr())
        .sum::<f64>()
        .sqrt()
}

/// The samples of the RMS integral worth a cone: those that carry at least 1e-9 of it at `g`
/// (the others only spoil the conditioning).
fn rms_kept(samples: &[LoopSample], weights: &[f64], g: &Gains, output: Perf) -> Vec<usize> {
    let value =
        |s: &LoopSample| (s.num(output).at(g).norm_sqr() / s.den().at(g).norm_sqr()).max(1e-300);
    let total: f64 = samples
        .iter()
        .zip(weights)
        .map(|(s, w)| w * value(s))
        .sum::<f64>()
        .max(1e-300);
    (0..samples.len())
        .filter(|&i| weights[i] * value(&samples[i]) >= 1e-9 * total)
        .collect()
}

#[allow(clippy::too_many_arguments)]
fn rms_step(
    spec: &TuneSpec,
    samples: &[LoopSample],
    g: &Gains,
    radius: f64,
    output: Perf,
    class: i32,
    speed: f64,
) -> Result<Gains> {
    let weights_all = rms_weights(samples, class, speed);
    let kept = rms_kept(samples, &weights_all, g, output);
    let m = kept.len();
    let n = 2 + m;
    let widen = |l: Lin| Lin {
        c0: l.c0,
        c: l.c
            .iter()
            .copied()
            .chain(std::iter::repeat_n(0.0, m))
            .take(n)
            .collect(),
    };
    let b = base(spec, samples, g, radius, 2, 1.0);
    let mut p = Program {
        rows: b.rows.into_iter().map(widen).collect(),
        cones: b.cones,
    };
    let weights: Vec<f64> = kept.iter().map(|&i| weights_all[i]).collect();
    let chosen: Vec<LoopSample> = kept.iter().map(|&i| samples[i]).collect();
    let samples = &chosen[..];
    let f = Frame::new(spec, g);
    // |D|² is convex in the gains, so its tangent ℓ = 2·Re{conj(D_k)·D} − |D_k|² bounds it from
    // below and |N|²/ℓ (quad-over-lin, convex) bounds |N/D|² from above, tight at the iterate.
    // Each cone in units of its value there: N/c with c² = |N(g)|²/|D(g)|², so that ŝ_i = 1
    // and every variable is of order one; the objective Σ w_i·c_i²·ŝ_i.
    let scales: Vec<f64> = samples
        .iter()
        .map(|s| (s.num(output).at(g).norm_sqr() / s.den().at(g).norm_sqr()).max(1e-300))
        .collect();
    let total: f64 = weights
        .iter()
        .zip(&scales)
        .map(|(w, c)| w * c)
        .sum::<f64>()
        .max(1e-300);
    let mut q = vec![0.0; n];
    for (i, s) in samples.iter().enumerate() {
        let dk = s.den().at(g).norm();
        // ℓ/|D_k|² and N/|N_k|, both of order one at the iterate.
        let l = widen(lower_bound(s, &f, 2))
            .scaled(2.0 / dk)
            .plus(&Lin::new(-1.0, n));
        p.nonneg(l.plus(&Lin::new(-1e-12, n)));
        let nk = s.num(output).at(g).norm().max(1e-300);
        let (re, im) = parts(&s.num(output), C::new(1.0 / nk, 0.0), 2, &f);
        let mut si = Lin::new(0.0, n);
        si.c[2 + i] = 1.0;
        // |N|² ≤ s·ℓ  ⇔  ‖(2N, s − ℓ)‖ ≤ s + ℓ
        p.soc(vec![
            si.plus(&l),
            widen(re).scaled(2.0),
            widen(im).scaled(2.0),
            si.plus(&l.scaled(-1.0)),
        ]);
        q[2 + i] = weights[i] * scales[i] / total;
    }
    let pd = vec![0.0; n];
    // No certified step: stay (the outer loop then shrinks its trust region).
    Ok(p.solve(&pd, &q).map_or(*g, |x| f.at(&x)))
}
