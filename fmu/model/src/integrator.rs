//! Dormand–Prince 5(4) embedded Runge–Kutta pair with FSAL and a PI step-size controller
//! (Hairer, Nørsett & Wanner, "Solving ODEs I", §II.4 and §IV.2).
//!
//! Written here rather than taken from a crate because the FMU needs to stop exactly at every
//! communication point, keep its step-size proposal across `fmi2DoStep` calls and store it in
//! a serialised FMU state, so that a restored state continues bit for bit.

/// Error-control settings: a step is accepted when the RMS over components of
/// `err_i / (atol + rtol·max(|y_i|, |y_new_i|))` is ≤ 1; and the work budget of one call.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerances {
    /// Relative tolerance [-].
    pub rtol: f64,
    /// Absolute tolerance [state units: m and m/s].
    pub atol: f64,
    /// Largest number of internal steps (accepted or rejected, six right-hand-side evaluations
    /// each) in one call to [`Dopri5::advance_from`].
    pub max_steps: usize,
}

impl Tolerances {
    /// `rtol` and `atol` with the default work budget [`MAX_STEPS_PER_CALL`].
    pub fn new(rtol: f64, atol: f64) -> Self {
        Tolerances {
            rtol,
            atol,
            max_steps: MAX_STEPS_PER_CALL,
        }
    }
}

/// Why an integration stopped early.
#[derive(Clone, Debug, PartialEq)]
pub enum IntegrationError {
    /// The step size fell below the floating-point resolution of time at `t` [s].
    StepSizeUnderflow {
        /// Where [s].
        t: f64,
    },
    /// The state or its derivative became NaN or infinite at `t` [s].
    NonFinite {
        /// Where [s].
        t: f64,
    },
    /// More than the allowed number of steps in one call, which started at `t0` [s].
    TooManySteps {
        /// The call's start [s].
        t0: f64,
        /// Where the budget ran out [s].
        t: f64,
        /// The budget [steps].
        steps: usize,
    },
    /// The step size has been held at the pair's stability limit (`h·|λ| ≈ 3.3`) by a fast mode
    /// `|λ|` [1/s], at step size `h` [s], and the call's remaining span [s] would need more
    /// steps than the work budget has left: the model is stiff here.
    Stiff {
        /// Where [s].
        t: f64,
        /// The step size held there [s].
        h: f64,
        /// The fast mode's rate |λ| [1/s].
        lambda: f64,
        /// The call's span still to go [s].
        remaining: f64,
        /// The steps the work budget has left.
        steps: usize,
    },
}

impl std::fmt::Display for IntegrationError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            IntegrationError::StepSizeUnderflow { t } => write!(f, "step size underflow at t = {t} s (stiff or singular dynamics)"),
            IntegrationError::NonFinite { t } => write!(f, "state became NaN or infinite at t = {t} s (the motion diverged)"),
            IntegrationError::Stiff { t, h, lambda, remaining, steps } => write!(f, "the model is stiff at t = {t} s: a mode with |λ| ≈ {lambda:.3e} 1/s holds the explicit Dormand–Prince pair at its stability limit (step {h:.3e} s), so the remaining {remaining:.3e} s of the step would need about {:.1e} internal steps, more than the {steps} left in the work budget (solver.max_steps); stopped early. Look for a very large damping or stiffness against a small mass (e.g. sensor.c_abs, sensor.c_rel, tyre.k), or take shorter communication steps", remaining / h),
            IntegrationError::TooManySteps { t0, t, steps } => write!(f, "the work budget of {steps} internal steps (solver.max_steps) ran out at t = {t} s, {:.3e} s into the step (average internal step {:.3e} s): the communication step is too long for the model's fastest dynamics, or the model is stiff there (the explicit Dormand–Prince pair needs tiny steps); take shorter communication steps or raise solver.max_steps", t - t0, (t - t0) / *steps as f64),
        }
    }
}

/// Counters of the work done, for benchmarks and diagnostics.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Statistics {
    /// Accepted steps.
    pub accepted: u64,
    /// Rejected steps.
    pub rejected: u64,
}

const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const B1: f64 = 35.0 / 384.0;
const B3: f64 = 500.0 / 1113.0;
const B4: f64 = 125.0 / 192.0;
const B5: f64 = -2187.0 / 6784.0;
const B6: f64 = 11.0 / 84.0;
// Error coefficients: 5th-order minus embedded 4th-order weights.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;

/// Safety factor of the step-size controller (Hairer's DOPRI5 constants).
const SAFETY: f64 = 0.9;

/// Default work budget: the largest number of steps one call to [`Dopri5::advance_from`] may take.
pub const MAX_STEPS_PER_CALL: usize = 1_000_000;

/// Integrator state kept between calls: the step-size proposal and the controller's memory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dopri5 {
    /// Step size to try next [s]; 0 means "choose one".
    pub h: f64,
    /// Error norm of the last accepted step (PI controller memory).
    pub err_prev: f64,
    /// Work counters.
    pub stats: Statistics,
}

impl Default for Dopri5 {
    fn default() -> Self {
        Dopri5 {
            h: 0.0,
            err_prev: 1e-4,
            stats: Statistics::default(),
        }
    }
}

fn axpy<const N: usize>(y: &[f64; N], h: f64, terms: &[(f64, &[f64; N])]) -> [f64; N] {
    let mut out = *y;
    for (c, k) in terms {
        for i in 0..N {
            out[i] += h * c * k[i];
        }
    }
    out
}

/// The outcome of one trial step.
struct Trial<const N: usize> {
    /// The new state and its derivative (the next first stage).
    y: [f64; N],
    k7: [f64; N],
    /// RMS error norm scaled by the tolerances.
    err: f64,
    /// Hairer's estimate of `h·|λ|` for the dominant eigenvalue, from the last two stages.
    h_lambda: f64,
}

/// One Dormand–Prince 5(4) step of `h` from `(t, y)` with first stage `k1`, ending at `t_new`.
fn trial_step<const N: usize, F>(
    rhs: &F,
    t: f64,
    y: &[f64; N],
    k1: &[f64; N],
    h: f64,
    t_new: f64,
    tol: Tolerances,
) -> Trial<N>
where
    F: Fn(f64, &[f64; N]) -> [f64; N],
{
    let y2 = axpy(y, h, &[(A21, k1)]);
    let k2 = rhs(t + C2 * h, &y2);
    let y3 = axpy(y, h, &[(A31, k1), (A32, &k2)]);
    let k3 = rhs(t + C3 * h, &y3);
    let y4 = axpy(y, h, &[(A41, k1), (A42, &k2), (A43, &k3)]);
    let k4 = rhs(t + C4 * h, &y4);
    let y5 = axpy(y, h, &[(A51, k1), (A52, &k2), (A53, &k3), (A54, &k4)]);
    let k5 = rhs(t + C5 * h, &y5);
    let y6 = axpy(
        y,
        h,
        &[(A61, k1), (A62, &k2), (A63, &k3), (A64, &k4), (A65, &k5)],
    );
    let k6 = rhs(t + h, &y6);
    let y_new = axpy(
        y,
        h,
        &[(B1, k1), (B3, &k3), (B4, &k4), (B5, &k5), (B6, &k6)],
    );
    let k7 = rhs(t_new, &y_new);
    let (mut sum, mut dk, mut dy) = (0.0, 0.0, 0.0);
    for i in 0..N {
        let e = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
        let sc = tol.atol + tol.rtol * y[i].abs().max(y_new[i].abs());
        sum += (e / sc) * (e / sc);
        dk += (k7[i] - k6[i]) * (k7[i] - k6[i]);
        dy += (y_new[i] - y6[i]) * (y_new[i] - y6[i]);
    }
    Trial {
        y: y_new,
        k7,
        err: (sum / N as f64).sqrt(),
        h_lambda: if dy > 0.0 { h * (dk / dy).sqrt() } else { 0.0 },
    }
}

/// Hairer's stiffness test for DOPRI5: `h·|λ|` beyond [`STABILITY_EDGE`] on
/// [`STIFF_STEPS`] accepted steps, with no run of [`NONSTIFF_STEPS`] below it in between.
#[derive(Default)]
struct StiffnessTest {
    stiff: usize,
    nonstiff: usize,
}

const STABILITY_EDGE: f64 = 3.25;
const STIFF_STEPS: usize = 15;
const NONSTIFF_STEPS: usize = 6;

impl StiffnessTest {
    /// Records an accepted step; true once the steps look stiff.
    fn stiff_after(&mut self, h_lambda: f64) -> bool {
        if h_lambda > STABILITY_EDGE {
            self.nonstiff = 0;
            self.stiff += 1;
        } else {
            self.nonstiff += 1;
            if self.nonstiff >= NONSTIFF_STEPS {
                self.stiff = 0;
            }
        }
        self.stiff >= STIFF_STEPS
    }
}

impl Dopri5 {
    /// Integrates `y' = rhs(t, y)` from `*t` to `t_end` (error-controlled), stopping exactly at
    /// `t_end`, with the first stage `k1 = rhs(t, y)` given where it is known (the last stage of
    /// the previous call, "first same as last"; the caller vouches that `rhs`, `t` and `y` are
    /// those it was computed for). Returns the last stage, `rhs(t_end, y)` at the end, when a
    /// step was taken or `k1` was given.
    pub fn advance_from<const N: usize, F>(
        &mut self,
        rhs: F,
        t: &mut f64,
        y: &mut [f64; N],
        t_end: f64,
        tol: Tolerances,
        k1: Option<[f64; N]>,
    ) -> Result<Option<[f64; N]>, IntegrationError>
    where
        F: Fn(f64, &[f64; N]) -> [f64; N],
    {
        let span = t_end - *t;
        if span <= 0.0 {
            return Ok(k1);
        }
        if !(self.h > 0.0 && self.h.is_finite()) {
            self.h = (1e-4f64).min(span);
        }
        let mut k1 = k1.unwrap_or_else(|| rhs(*t, y));
        let mut steps = 0usize;
        let mut stiffness = StiffnessTest::default();
        while *t < t_end {
            steps += 1;
            if steps > tol.max_steps {
                return Err(IntegrationError::TooManySteps {
                    t0: t_end - span,
                    t: *t,
                    steps: tol.max_steps,
                });
            }
            let (h, last) = self.next_step(t_end - *t);
            if h <= f64::EPSILON * t.abs().max(1.0) * 4.0 {
                return Err(IntegrationError::StepSizeUnderflow { t: *t });
            }
            let t_new = if last { t_end } else { *t + h };
            let Trial {
                y: y_new,
                k7,
                err,
                h_lambda,
            } = trial_step(&rhs, *t, y, &k1, h, t_new, tol);
            if !err.is_finite() || y_new.iter().chain(k7.iter()).any(|v| !v.is_finite()) {
                // Retry smaller; a genuinely diverging state is caught by the underflow check.
                if y.iter().any(|v| !v.is_finite()) {
                    return Err(IntegrationError::NonFinite { t: *t });
                }
                self.stats.rejected += 1;
                self.h = h * 0.1;
                continue;
            }
            if err <= 1.0 {
                self.accept(err, h, last);
                *t = t_new;
                *y = y_new;
                k1 = k7;
                let remaining = t_end - *t;
                let left = tol.max_steps.saturating_sub(steps);
                if stiffness.stiff_after(h_lambda) && remaining / h > left as f64 {
                    return Err(IntegrationError::Stiff {
                        t: *t,
                        h,
                        lambda: h_lambda / h,
                        remaining,
                        steps: left,
                    });
                }
            } else {
                self.stats.rejected += 1;
                self.h = h * (SAFETY * err.powf(-0.2)).clamp(0.2, 1.0);
            }
        }
        Ok(Some(k1))
    }

    /// The next step for `remaining` seconds to go, and whether it is the last: lands exactly
    /// on the end and avoids a sliver of a last step.
    fn next_step(&self, remaining: f64) -> (f64, bool) {
        if self.h >= remaining * (1.0 - 1e-12) {
            (remaining, true)
        } else if self.h > 0.5 * remaining {
            (0.5 * remaining, false)
        } else {
            (self.h, false)
        }
    }

    /// Takes an accepted step of `h` with error norm `err`: the PI controller's next proposal.
    fn accept(&mut self, err: f64, h: f64, last: bool) {
        const ALPHA: f64 = 0.2 - 0.04 * 0.75;
        const BETA: f64 = 0.04;
        self.stats.accepted += 1;
        // A last step clipped to the end keeps the controller's proposal, not the clipped size
        // (so the proposal's exp and logarithm are not taken: most 1 ms FMU steps end so).
        if !(last && h < self.h) {
            let fac = if err == 0.0 {
                5.0
            } else {
                // err^−α · err_prev^β by one exp of logarithms: half the cost of two powf.
                (SAFETY * (BETA * self.err_prev.ln() - ALPHA * err.ln()).exp()).clamp(0.2, 5.0)
            };
            self.h = h * fac;
        }
        self.err_prev = err.max(1e-4);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn harmonic_oscillator_to_tolerance_and_exact_endpoint() {
        // ẍ = −ω²x, x(0) = 1: x = cos ωt.
        let w = 7.0;
        let rhs = |_t: f64, y: &[f64; 2]| [y[1], -w * w * y[0]];
        let mut ig = Dopri5::default();
        let mut t = 0.0;
        let mut y = [1.0, 0.0];
        let tol = Tolerances::new(1e-10, 1e-12);
        for k in 1..=1000 {
            let t_end = k as f64 * 0.01;
            ig.advance_from(rhs, &mut t, &mut y, t_end, tol, None)
                .unwrap();
            assert_eq!(t, t_end);
        }
        let exact = (w * 10.0f64).cos();
        assert!((y[0] - exact).abs() < 1e-8, "{} vs {exact}", y[0]);
    }

    #[test]
    fn fifth_order_convergence_at_fixed_steps() {
        // With loose tolerances forcing no rejections, halving h cuts the error ~32×.
        let rhs = |t: f64, y: &[f64; 1]| [y[0] * t.cos()];
        let run = |h: f64| {
            let mut ig = Dopri5 {
                h,
                ..Default::default()
            };
            let (mut t, mut y) = (0.0, [1.0]);
            let tol = Tolerances::new(1e3, 1e3);
            let n = (2.0 / h).round() as usize;
            for k in 1..=n {
                ig.h = h;
                ig.advance_from(rhs, &mut t, &mut y, k as f64 * h, tol, None)
                    .unwrap();
            }
            (y[0] - (2.0f64).sin().exp()).abs()
        };
        let ratio = run(0.1) / run(0.05);
        assert!(ratio > 20.0 && ratio < 50.0, "ratio {ratio}");
    }

    #[test]
    fn divergence_is_reported_not_hidden() {
        // ẏ = y², y(0) = 1 blows up at t = 1.
        let rhs = |_t: f64, y: &[f64; 1]| [y[0] * y[0]];
        let mut ig = Dopri5::default();
        let (mut t, mut y) = (0.0, [1.0]);
        let r = ig.advance_from(rhs, &mut t, &mut y, 2.0, Tolerances::new(1e-8, 1e-10), None);
        assert!(r.is_err());
        assert!(t <= 1.0 + 1e-9, "stopped at {t}");
    }

    #[test]
    fn stiffness_is_detected_early_and_only_when_the_budget_cannot_finish() {
        // ẏ = −λ(y − cos t): the step is held at h·λ ≈ 3.3 once the transient has decayed.
        let run = |lambda: f64| {
            let rhs = move |t: f64, y: &[f64; 1]| [-lambda * (y[0] - t.cos())];
            let mut ig = Dopri5::default();
            let (mut t, mut y) = (0.0, [0.0]);
            let r = ig
                .advance_from(rhs, &mut t, &mut y, 1.0, Tolerances::new(1e-6, 1e-9), None)
                .map(|_| ());
            (r, ig.stats.accepted + ig.stats.rejected)
        };
        let (r, work) = run(1e9);
        match r {
            Err(IntegrationError::Stiff { lambda, .. }) => {
                assert!((lambda / 1e9 - 1.0).abs() < 0.2, "|λ| estimate {lambda:e}");
            }
            other => panic!("expected stiffness, got {other:?}"),
        }
        assert!(work < 1000, "detected after {work} steps");
        // Stiff too, but about 3·10³ steps finish the call within the budget.
        let (r, _) = run(1e4);
        assert_eq!(r, Ok(()));
    }
}
