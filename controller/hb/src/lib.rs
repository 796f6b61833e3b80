//! # qzs-hb
//!
//! Multi-harmonic balance for periodically forced mechanical systems `ẍ = a(x, ẋ, t)`, in
//! stages, as HarmonicBalance.jl separates them:
//!
//! 1. **the system**: an [`Oscillator`] (its accelerations, generic over dual numbers);
//! 2. **the method**: [`HarmonicBalance`] (AFT with analytic Jacobians, Newton);
//! 3. **branches and curves**: [`continuation`] (pseudo-arclength over a [`continuation::Family`]
//!    of systems), [`branches`] (the set of branches over a range: from both ends and from
//!    further states, each cut where it meets a known one) and [`sweep`] (up and down sweeps
//!    that jump where a branch ends, landing by time simulation);
//! 4. **classification**: [`stability`] (Floquet multipliers) and [`bifurcation`] (fold,
//!    period doubling, Neimark–Sacker; located by regula falsi).
//!
//! The crate knows nothing of the QZS sensor: the plants are adapted in `qzs-controller`.
//!
//! Each degree of freedom is `x(t) = c0 + Σ_{k=1..H} (a_k·cos kωt + b_k·sin kωt)`; the constant
//! term and even harmonics are kept. The nonlinear accelerations are evaluated by alternating
//! frequency–time (AFT): on `N = 4H + 4` samples of one period, projected back with a real FFT
//! (`realfft`). The Jacobian is analytic: the model's accelerations are differentiated with dual
//! numbers at every sample, and each block is assembled from the Fourier coefficients of those
//! sensitivities (product-to-sum identities: `O(H²)` a block after one FFT, not a product of
//! `(2H+1) × N` and `N × (2H+1)` matrices). Newton's method with a backtracking line search
//! solves the residual `R(X) = D²X − AFT(a) = 0`.
//!
//! Coefficient layout: dof-major, each dof `[c0, a1, b1, a2, b2, …]` (length `2H + 1`).

pub mod bifurcation;
pub mod branches;
pub mod continuation;
pub mod stability;
pub mod sweep;

use nalgebra::{DMatrix, DVector};
use num_dual::{Dual64, DualNum};
use realfft::{RealFftPlanner, RealToComplex};
use std::f64::consts::PI;
use std::sync::Arc;

/// A periodically forced mechanical system with `dofs()` degrees of freedom.
pub trait Oscillator: Sync {
    /// Number of degrees of freedom.
    fn dofs(&self) -> usize;
    /// Angular frequency ω [rad/s] of the excitation (the solution's fundamental).
    fn omega(&self) -> f64;
    /// Accelerations `out = a(x, v, t)` [m/s²] at positions `x` [m], velocities `v` [m/s] and time
    /// `t` [s]. Generic over dual numbers so that the Jacobian is exact.
    fn accelerations<T: DualNum<Primitive = f64> + Copy>(
        &self,
        x: &[T],
        v: &[T],
        t: f64,
        out: &mut [T],
    );

    /// Accelerations `a` [m/s²] and their Jacobian at one state: `jac[d·2n + e] = ∂a_d/∂y_e`
    /// (row-major `n × 2n`, `y = [x, v]`: `e < n` positions, `e ≥ n` velocities). The default
    /// takes `2n` dual-number evaluations of [`Oscillator::accelerations`]; a system may
    /// override it with one pass of vector dual numbers.
    fn linearised(&self, x: &[f64], v: &[f64], t: f64, a: &mut [f64], jac: &mut [f64]) {
        let n = self.dofs();
        let mut xd = vec![Dual64::from(0.0); n];
        let mut vd = vec![Dual64::from(0.0); n];
        let mut out = vec![Dual64::from(0.0); n];
        for e in 0..2 * n {
            for d in 0..n {
                xd[d] = Dual64::new(x[d], if e == d { 1.0 } else { 0.0 });
                vd[d] = Dual64::new(v[d], if e == n + d { 1.0 } else { 0.0 });
            }
            self.accelerations(&xd, &vd, t, &mut out);
            for (d, o) in out.iter().enumerate() {
                jac[d * 2 * n + e] = o.eps;
                a[d] = o.re;
            }
        }
    }

    /// [`Oscillator::linearised`] at time `t`, where the caller also gives the excitation's
    /// phase there, `phase = (cos ωt, sin ωt)` (to rounding: from a grid of one period, say).
    /// The default ignores it; a system whose excitation is a function of `ωt` alone may read
    /// it instead of evaluating trigonometric functions.
    fn linearised_at_phase(
        &self,
        x: &[f64],
        v: &[f64],
        t: f64,
        phase: (f64, f64),
        a: &mut [f64],
        jac: &mut [f64],
    ) {
        let _ = phase;
        self.linearised(x, v, t, a, jac)
    }
}

/// The interval a numerical setting may take.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Range {
    /// `lo < v < hi`.
    Open(f64, f64),
    /// `lo ≤ v ≤ hi`.
    Closed(f64, f64),
    /// `lo ≤ v < hi`.
    ClosedOpen(f64, f64),
}

impl Range {
    /// The whole numbers `lo..=hi` (a count setting's range).
    pub fn whole(lo: usize, hi: usize) -> Range {
        Range::Closed(lo as f64, hi as f64)
    }

    /// Whether `v` lies in the interval.
    pub fn contains(self, v: f64) -> bool {
        match self {
            Range::Open(lo, hi) => v > lo && v < hi,
            Range::Closed(lo, hi) => v >= lo && v <= hi,
            Range::ClosedOpen(lo, hi) => v >= lo && v < hi,
        }
    }
}

impl std::fmt::Display for Range {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Range::Open(lo, hi) => write!(f, "({lo}, {hi})"),
            Range::Closed(lo, hi) => write!(f, "[{lo}, {hi}]"),
            Range::ClosedOpen(lo, hi) => write!(f, "[{lo}, {hi})"),
        }
    }
}

/// A numerical setting outside the interval it may take; `field` is its dotted name, e.g.
/// `newton.tolerance` (a caller that nests the settings prefixes its own table's name).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{field} = {value} must be in {range}")]
pub struct SettingError {
    /// The setting's dotted name.
    pub field: String,
    /// Its value.
    pub value: f64,
    /// Where it must lie.
    pub range: Range,
}

impl SettingError {
    /// `Ok` when `value` lies in `range`, else the error for `field`.
    pub fn check(field: &str, value: f64, range: Range) -> Result<(), SettingError> {
        if range.contains(value) {
            Ok(())
        } else {
            Err(SettingError {
                field: field.into(),
                value,
                range,
            })
        }
    }

    /// The same error with `prefix.` before the field's name.
    pub fn within(self, prefix: &str) -> SettingError {
        SettingError {
            field: format!("{prefix}.{}", self.field),
            ..self
        }
    }
}

/// Newton's method settings of a harmonic-balance solve.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NewtonSettings {
    /// Converged when the step is below `tolerance·(1 + |X|)`.
    pub tolerance: f64,
    /// Largest number of iterations.
    pub max_iterations: usize,
}

impl Default for NewtonSettings {
    fn default() -> Self {
        NewtonSettings {
            tolerance: 1e-11,
            max_iterations: 50,
        }
    }
}

impl NewtonSettings {
    /// Checks the values; the error names the field.
    pub fn validate(&self) -> Result<(), SettingError> {
        SettingError::check("newton.tolerance", self.tolerance, Range::Open(0.0, 1e-2))?;
        SettingError::check(
            "newton.max_iterations",
            self.max_iterations as f64,
            Range::whole(1, 1000),
        )
    }
}

/// Harmonic-balance discretisation: number of harmonics and the AFT machinery.
pub struct HarmonicBalance {
    /// Number of harmonics H.
    pub harmonics: usize,
    /// Newton settings of [`HarmonicBalance::solve`].
    pub newton: NewtonSettings,
    /// Number of time samples per period N.
    pub samples: usize,
    fft: Arc<dyn RealToComplex<f64>>,
    /// Coefficients → positions at the samples, `N × (2H+1)` (for unit ω).
    synth: DMatrix<f64>,
    /// Coefficients → velocities at the samples, `N × (2H+1)` (for unit ω).
    synth_rate: DMatrix<f64>,
}

/// Why a harmonic-balance solve failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum HbError {
    /// Newton's method did not converge.
    #[error("harmonic balance did not converge in {iterations} Newton iterations (residual {residual:.3e})")]
    NoConvergence {
        /// Iterations made.
        iterations: usize,
        /// Final residual norm.
        residual: f64,
    },
    /// The Jacobian is singular.
    #[error("harmonic-balance Jacobian is singular")]
    Singular,
}

impl HarmonicBalance {
    /// A discretisation with `harmonics` harmonics (≥ 1) and `N = 4H + 4` samples.
    pub fn new(harmonics: usize) -> Self {
        let h = harmonics.max(1);
        let n = 4 * h + 4;
        let m = 2 * h + 1;
        let fft = RealFftPlanner::<f64>::new().plan_fft_forward(n);
        let theta = |j: usize| 2.0 * PI * j as f64 / n as f64;
        let mut synth = DMatrix::zeros(n, m);
        let mut synth_rate = DMatrix::zeros(n, m);
        for j in 0..n {
            let th = theta(j);
            synth[(j, 0)] = 1.0;
            for k in 1..=h {
                let (s, c) = (k as f64 * th).sin_cos();
                synth[(j, 2 * k - 1)] = c;
                synth[(j, 2 * k)] = s;
                synth_rate[(j, 2 * k - 1)] = -(k as f64) * s;
                synth_rate[(j, 2 * k)] = k as f64 * c;
            }
        }
        HarmonicBalance {
            harmonics: h,
            newton: NewtonSettings::default(),
            samples: n,
            fft,
            synth,
            synth_rate,
        }
    }

    /// Coefficients per dof, `2H + 1`.
    pub fn per_dof(&self) -> usize {
        2 * self.harmonics + 1
    }

    /// Time of sample `j` [s] at frequency `omega`.
    pub fn sample_time(&self, j: usize, omega: f64) -> f64 {
        2.0 * PI * j as f64 / (self.samples as f64 * omega)
    }

    /// Positions and velocities at the samples: `(x[j][d], v[j][d])`.
    fn synthesize(
        &self,
        dofs: usize,
        coeffs: &DVector<f64>,
        omega: f64,
    ) -> (DMatrix<f64>, DMatrix<f64>) {
        let m = self.per_dof();
        let c = DMatrix::from_fn(m, dofs, |i, d| coeffs[d * m + i]);
        (&self.synth * &c, &self.synth_rate * &c * omega)
    }

    /// Residual `R(X) = D²X − AFT(a)` [m/s²] at the system's frequency.
    pub fn residual<O: Oscillator>(&self, sys: &O, coeffs: &DVector<f64>) -> DVector<f64> {
        let omega = sys.omega();
        let n = sys.dofs();
        let m = self.per_dof();
        let (xs, vs) = self.synthesize(n, coeffs, omega);
        // Accelerations at every sample, then one real FFT per dof.
        let mut acc = vec![vec![0.0; self.samples]; n];
        let mut out = vec![0.0; n];
        let (mut xj, mut vj) = (vec![0.0; n], vec![0.0; n]);
        for j in 0..self.samples {
            for d in 0..n {
                xj[d] = xs[(j, d)];
                vj[d] = vs[(j, d)];
            }
            sys.accelerations(&xj, &vj, self.sample_time(j, omega), &mut out);
            for d in 0..n {
                acc[d][j] = out[d];
            }
        }
        let mut r = DVector::zeros(n * m);
        let mut spectrum = self.fft.make_output_vec();
        let scale = 1.0 / self.samples as f64;
        for (d, a) in acc.iter_mut().enumerate() {
            self.fft
                .process(a, &mut spectrum)
                .expect("FFT buffer sizes match the plan");
            let base = d * m;
            r[base] = -spectrum[0].re * scale;
            for k in 1..=self.harmonics {
                let (ak, bk) = (2.0 * spectrum[k].re * scale, -2.0 * spectrum[k].im * scale);
                let w2 = (k as f64 * omega).powi(2);
                r[base + 2 * k - 1] = -w2 * coeffs[base + 2 * k - 1] - ak;
                r[base + 2 * k] = -w2 * coeffs[base + 2 * k] - bk;
            }
        }
        r
    }

    /// Analytic Jacobian `∂R/∂X` at the system's frequency.
    pub fn jacobian<O: Oscillator>(&self, sys: &O, coeffs: &DVector<f64>) -> DMatrix<f64> {
        let omega = sys.omega();
        let n = sys.dofs();
        let m = self.per_dof();
        let (xs, vs) = self.synthesize(n, coeffs, omega);
        let mut jac = DMatrix::zeros(n * m, n * m);
        for d in 0..n {
            for k in 1..=self.harmonics {
                let w2 = (k as f64 * omega).powi(2);
                jac[(d * m + 2 * k - 1, d * m + 2 * k - 1)] = -w2;
                jac[(d * m + 2 * k, d * m + 2 * k)] = -w2;
            }
        }
        // ∂a_d/∂x_e and ω·∂a_d/∂v_e at every sample j, stored as [d][e] rows over j: the first
        // N columns for x, the next N for v.
        let ns = self.samples;
        let mut sens = vec![vec![vec![0.0; 2 * ns]; n]; n];
        let (mut xj, mut vj) = (vec![0.0; n], vec![0.0; n]);
        let (mut acc, mut lin) = (vec![0.0; n], vec![0.0; 2 * n * n]);
        for j in 0..ns {
            for d in 0..n {
                xj[d] = xs[(j, d)];
                vj[d] = vs[(j, d)];
            }
            sys.linearised(&xj, &vj, self.sample_time(j, omega), &mut acc, &mut lin);
            for d in 0..n {
                for e in 0..n {
                    sens[d][e][j] = lin[d * 2 * n + e];
                    sens[d][e][ns + j] = lin[d * 2 * n + n + e] * omega;
                }
            }
        }
        // Block (d, e) of the Jacobian: −[P·diag(∂a/∂x) | P·diag(ω∂a/∂v)]·[E; Ė], from the
        // sensitivities' Fourier coefficients (see [`HarmonicBalance::product_block`]).
        let mut samples = vec![0.0; ns];
        let mut spectrum = self.fft.make_output_vec();
        let (mut gx, mut gv) = (Spectrum::new(ns), Spectrum::new(ns));
        for (d, row) in sens.iter().enumerate() {
            for (e, g) in row.iter().enumerate() {
                if g.iter().all(|&v| v == 0.0) {
                    continue;
                }
                for (part, spec) in [(&g[..ns], &mut gx), (&g[ns..], &mut gv)] {
                    samples.copy_from_slice(part);
                    self.fft
                        .process(&mut samples, &mut spectrum)
                        .expect("FFT buffer sizes match the plan");
                    spec.set(&spectrum, ns);
                }
                let target = jac.view_mut((d * m, e * m), (m, m));
                self.product_block(&gx, &gv, target);
            }
        }
        jac
    }

    /// Subtracts `P·diag(gx)·E + P·diag(gv)·Ė` from `block` (`(2H+1)²`), with `gx` and `gv`
    /// given by their discrete Fourier coefficients on the `N` samples `θ_j = 2πj/N`: with
    /// `C_p = (1/N)·Σ_j g_j·cos pθ_j` and `S_p = (1/N)·Σ_j g_j·sin pθ_j` (`S_{−p} = −S_p`),
    /// product-to-sum identities give the entries exactly: `(c0, c0) = C0`, `(c0, a_l) = C_l`, `(c0, b_l) = S_l`, `(a_k, c0) =
    /// 2C_k`, `(b_k, c0) = 2S_k`, `(a_k, a_l) = C_{k−l} + C_{k+l}`, `(a_k, b_l) = S_{l+k} +
    /// S_{l−k}`, `(b_k, a_l) = S_{k+l} + S_{k−l}`, `(b_k, b_l) = C_{k−l} − C_{k+l}`; the rate
    /// columns are `Ė`'s `a_l → −l·sin lθ`, `b_l → l·cos lθ`. Indices stay below `2H + 1 < N/2`.
    fn product_block(
        &self,
        gx: &Spectrum,
        gv: &Spectrum,
        mut block: nalgebra::DMatrixViewMut<'_, f64>,
    ) {
        let h = self.harmonics;
        // Row `r` (0: c0, then a_k, b_k) of `P·diag(g)` against `cos lθ` and `sin lθ`.
        let against = |g: &Spectrum, r: usize, l: usize| -> (f64, f64) {
            if r == 0 {
                return (g.c(l), g.s(l as isize));
            }
            let k = r.div_ceil(2);
            if r % 2 == 1 {
                (
                    g.c(k.abs_diff(l)) + g.c(k + l),
                    g.s((l + k) as isize) + g.s(l as isize - k as isize),
                )
            } else {
                (
                    g.s((k + l) as isize) + g.s(k as isize - l as isize),
                    g.c(k.abs_diff(l)) - g.c(k + l),
                )
            }
        };
        for r in 0..=2 * h {
            let (c0, _) = against(gx, r, 0);
            block[(r, 0)] -= c0;
            for l in 1..=h {
                let (xc, xs) = against(gx, r, l);
                let (vc, vs) = against(gv, r, l);
                let lf = l as f64;
                block[(r, 2 * l - 1)] -= xc - lf * vs;
                block[(r, 2 * l)] -= xs + lf * vc;
            }
        }
    }

    /// Solves `R(X) = 0` from `guess` by Newton's method with a backtracking line search.
    pub fn solve<O: Oscillator>(
        &self,
        sys: &O,
        guess: &DVector<f64>,
    ) -> Result<(DVector<f64>, usize), HbError> {
        newton(
            |x| self.residual(sys, x),
            |x| self.jacobian(sys, x),
            guess,
            self.newton.tolerance,
            self.newton.max_iterations,
        )
    }
}

/// Newton's method with backtracking: converged when the step is below `tol` relative to the
/// solution (and the residual does not grow).
pub fn newton<R, J>(
    residual: R,
    jacobian: J,
    guess: &DVector<f64>,
    tol: f64,
    max_iter: usize,
) -> Result<(DVector<f64>, usize), HbError>
where
    R: Fn(&DVector<f64>) -> DVector<f64>,
    J: Fn(&DVector<f64>) -> DMatrix<f64>,
{
    let mut x = guess.clone();
    let mut r = residual(&x);
    let mut rn = r.norm();
    for it in 1..=max_iter {
        let jac = jacobian(&x);
        let dx = jac.lu().solve(&(-&r)).ok_or(HbError::Singular)?;
        if !dx.iter().all(|v| v.is_finite()) {
            return Err(HbError::Singular);
        }
        // A step below the tolerance: converged (no line search at round-off level).
        if dx.norm() <= tol * (1.0 + x.norm()) {
            return Ok((x + dx, it));
        }
        let mut lambda = 1.0;
        let mut accepted = false;
        for _ in 0..12 {
            let trial = &x + &dx * lambda;
            let rt = residual(&trial);
            let rtn = rt.norm();
            if rtn.is_finite()
                && (rtn <= rn * (1.0 - 1e-4 * lambda)
                    || rtn < 1e-300
                    || lambda == 1.0 && rtn <= rn * 1.0001)
            {
                x = trial;
                r = rt;
                rn = rtn;
                accepted = true;
                break;
            }
            lambda *= 0.5;
        }
        if !accepted {
            return Err(HbError::NoConvergence {
                iterations: it,
                residual: rn,
            });
        }
        if dx.norm() * lambda <= tol * (1.0 + x.norm()) {
            return Ok((x, it));
        }
    }
    Err(HbError::NoConvergence {
        iterations: max_iter,
        residual: rn,
    })
}

/// A harmonic-balance solution at one parameter value.
#[derive(Clone, Debug, PartialEq)]
pub struct HbSolution {
    /// Excitation frequency ω [rad/s].
    pub omega: f64,
    /// Continuation parameter value (ω itself for frequency sweeps).
    pub param: f64,
    /// Coefficients (dof-major, `[c0, a1, b1, …]` per dof).
    pub coeffs: DVector<f64>,
    /// Number of harmonics.
    pub harmonics: usize,
}

impl HbSolution {
    /// Coefficients of dof `d`.
    pub fn dof(&self, d: usize) -> &[f64] {
        let m = 2 * self.harmonics + 1;
        &self.coeffs.as_slice()[d * m..(d + 1) * m]
    }

    /// Positions and velocities at `t = 0`: `x = c0 + Σ a_k`, `v = ω Σ k·b_k`.
    pub fn initial_state(&self, dofs: usize) -> (Vec<f64>, Vec<f64>) {
        (0..dofs)
            .map(|d| {
                let c = self.dof(d);
                let x = c[0] + (1..=self.harmonics).map(|k| c[2 * k - 1]).sum::<f64>();
                let v = self.omega
                    * (1..=self.harmonics)
                        .map(|k| k as f64 * c[2 * k])
                        .sum::<f64>();
                (x, v)
            })
            .unzip()
    }
}

/// Harmonic `k` of a signal given by coefficients `[c0, a1, b1, …]`: `(a_k, b_k)` (k ≥ 1) or
/// `(c0, 0)`.
pub fn harmonic(c: &[f64], k: usize) -> (f64, f64) {
    if k == 0 {
        (c[0], 0.0)
    } else {
        (c[2 * k - 1], c[2 * k])
    }
}

/// Amplitude `√(a² + b²)` and phase `atan2(−b, a)` [rad] of `a·cos ωt + b·sin ωt`
/// (so the signal is `A·cos(ωt + φ)`).
pub fn amplitude_phase(a: f64, b: f64) -> (f64, f64) {
    (a.hypot(b), (-b).atan2(a))
}

/// The discrete Fourier coefficients `C_p = (1/N)·Σ_j g_j·cos pθ_j` and `S_p = (1/N)·Σ_j
/// g_j·sin pθ_j` of `N` samples, `p = 0 … N/2`, for [`HarmonicBalance::product_block`].
struct Spectrum {
    cos: Vec<f64>,
    sin: Vec<f64>,
}

impl Spectrum {
    fn new(samples: usize) -> Self {
        Spectrum {
            cos: vec![0.0; samples / 2 + 1],
            sin: vec![0.0; samples / 2 + 1],
        }
    }

    /// From a forward real FFT `spectrum` of `samples` points.
    fn set(&mut self, spectrum: &[nalgebra::Complex<f64>], samples: usize) {
        let scale = 1.0 / samples as f64;
        for (p, z) in spectrum.iter().enumerate() {
            self.cos[p] = z.re * scale;
            self.sin[p] = -z.im * scale;
        }
    }

    fn c(&self, p: usize) -> f64 {
        self.cos[p]
    }

    fn s(&self, p: isize) -> f64 {
        if p < 0 {
            -self.sin[p.unsigned_abs()]
        } else {
            self.sin[p as usize]
        }
    }
}
