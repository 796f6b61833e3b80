//! Stability of periodic solutions by Floquet multipliers: the variational equations are
//! integrated over one period (classical RK4, fixed steps) from the harmonic-balance initial
//! state, and the eigenvalues of the monodromy matrix are computed.

use super::{HbSolution, Oscillator};
use nalgebra::{Complex, DMatrix};
use std::f64::consts::PI;

/// A solution counts as stable when its largest multiplier modulus is below `1 + MARGIN`
/// (a quasi-zero-stiffness sensor has a multiplier close to 1 at small amplitude).
pub const MARGIN: f64 = 1e-6;

/// The variational equations' workspace for a system of `n` dofs (`m = 2n` first-order
/// states): the right-hand side `[v, a(x, v, t)]` and the product of its Jacobian
/// `J = [[0, I], [∂a/∂x, ∂a/∂v]]` with an `m × m` matrix, all row-major and allocation-free per
/// step.
struct Variational {
    n: usize,
    /// `∂a/∂y`, row-major `n × 2n`.
    lin: Vec<f64>,
    acc: Vec<f64>,
}

impl Variational {
    fn new(n: usize) -> Self {
        Variational {
            n,
            lin: vec![0.0; 2 * n * n],
            acc: vec![0.0; n],
        }
    }

    /// `f = [v, a]` at `(y, t)` with the excitation's phase `(cos ωt, sin ωt)` there,
    /// keeping the Jacobian for [`Variational::apply`].
    fn rhs<O: Oscillator>(&mut self, sys: &O, y: &[f64], t: f64, phase: (f64, f64), f: &mut [f64]) {
        let n = self.n;
        sys.linearised_at_phase(&y[..n], &y[n..], t, phase, &mut self.acc, &mut self.lin);
        f[..n].copy_from_slice(&y[n..]);
        f[n..].copy_from_slice(&self.acc);
    }

    /// `out = J·mat` for the Jacobian of the last [`Variational::rhs`] (`m × m`, row-major).
    fn apply(&self, mat: &[f64], out: &mut [f64]) {
        // The same operations in the same order; with the sizes known the compiler unrolls.
        match self.n {
            2 => self.apply_sized::<2, 4>(mat, out),
            3 => self.apply_sized::<3, 6>(mat, out),
            _ => self.apply_any(mat, out),
        }
    }

    /// [`Variational::apply`] for `N` dofs (`M = 2N` states).
    fn apply_sized<const N: usize, const M: usize>(&self, mat: &[f64], out: &mut [f64]) {
        out[..N * M].copy_from_slice(&mat[N * M..M * M]);
        for d in 0..N {
            let row: &mut [f64; M] = (&mut out[(N + d) * M..(N + d + 1) * M])
                .try_into()
                .expect("a row of M states");
            *row = [0.0; M];
            for e in 0..M {
                let g = self.lin[d * M + e];
                let col: &[f64; M] = mat[e * M..(e + 1) * M]
                    .try_into()
                    .expect("a row of M states");
                for (r, v) in row.iter_mut().zip(col) {
                    *r += g * v;
                }
            }
        }
    }

    /// [`Variational::apply`] for any number of dofs.
    fn apply_any(&self, mat: &[f64], out: &mut [f64]) {
        let (n, m) = (self.n, 2 * self.n);
        out[..n * m].copy_from_slice(&mat[n * m..]);
        for d in 0..n {
            let row = &mut out[(n + d) * m..(n + d + 1) * m];
            row.fill(0.0);
            for e in 0..m {
                let g = self.lin[d * m + e];
                for (r, v) in row.iter_mut().zip(&mat[e * m..(e + 1) * m]) {
                    *r += g * v;
                }
            }
        }
    }
}

/// `out = a + c·k`, elementwise.
fn add_scaled(a: &[f64], k: &[f64], c: f64, out: &mut [f64]) {
    for ((o, a), k) in out.iter_mut().zip(a).zip(k) {
        *o = a + c * k;
    }
}

/// Floquet multipliers' moduli (descending) of the periodic solution `sol` of `sys`, from
/// `steps_per_period` RK4 steps.
pub fn floquet_multipliers<O: Oscillator>(
    sys: &O,
    sol: &HbSolution,
    steps_per_period: usize,
) -> Vec<f64> {
    floquet_eigenvalues(sys, sol, steps_per_period)
        .iter()
        .map(|c| c.norm())
        .collect()
}

/// Floquet multipliers (descending modulus) of the periodic solution `sol` of `sys`, from
/// `steps_per_period` RK4 steps; `[∞]` or `[NaN]` where the monodromy matrix is not finite or
/// its eigenvalues do not converge.
pub fn floquet_eigenvalues<O: Oscillator>(
    sys: &O,
    sol: &HbSolution,
    steps_per_period: usize,
) -> Vec<Complex<f64>> {
    let (x0, v0) = sol.initial_state(sys.dofs());
    let y: Vec<f64> = x0.into_iter().chain(v0).collect();
    eigenvalues_from_state(sys, &y, steps_per_period)
}

/// Floquet multipliers' moduli (descending) along the trajectory from state `y0 = [x, v]` at
/// `t = 0` over one period of the system's excitation.
pub fn floquet_from_state<O: Oscillator>(sys: &O, y0: &[f64], steps_per_period: usize) -> Vec<f64> {
    eigenvalues_from_state(sys, y0, steps_per_period)
        .iter()
        .map(|c| c.norm())
        .collect()
}

/// Eigenvalues of the monodromy matrix from `y0`, by descending modulus.
fn eigenvalues_from_state<O: Oscillator>(
    sys: &O,
    y0: &[f64],
    steps_per_period: usize,
) -> Vec<Complex<f64>> {
    let Some(phi) = monodromy(sys, y0, steps_per_period) else {
        return vec![Complex::new(f64::INFINITY, 0.0)];
    };
    let Some(schur) = nalgebra::linalg::Schur::try_new(phi, f64::EPSILON, 10_000) else {
        return vec![Complex::new(f64::NAN, 0.0)];
    };
    let mut eig: Vec<Complex<f64>> = schur.complex_eigenvalues().iter().copied().collect();
    eig.sort_by(|a, b| b.norm().total_cmp(&a.norm()));
    eig
}

/// The monodromy matrix over one excitation period from `y0` (RK4, fixed steps); `None` when
/// it is not finite.
fn monodromy<O: Oscillator>(sys: &O, y0: &[f64], steps_per_period: usize) -> Option<DMatrix<f64>> {
    let n = sys.dofs();
    let m = 2 * n;
    let h = 2.0 * PI / sys.omega() / steps_per_period as f64;
    let mut var = Variational::new(n);
    let mut y = y0.to_vec();
    let mut phi = DMatrix::<f64>::identity(m, m).as_slice().to_vec();
    let (mut yt, mut mt) = (vec![0.0; m], vec![0.0; m * m]);
    let mut k = [vec![0.0; m], vec![0.0; m], vec![0.0; m], vec![0.0; m]];
    let mut p = [(); 4].map(|_| vec![0.0; m * m]);
    // Stage s starts from the previous stage's slope scaled by `c[s]`, at time offset `c[s]·h`,
    // where the excitation's phase is entry `2·step + 2·c[s]` of the half-step grid.
    let c = [0.0, 0.5, 0.5, 1.0];
    let grid = [0, 1, 1, 2];
    let phases = half_step_phases(steps_per_period);
    for step in 0..steps_per_period {
        let t = step as f64 * h;
        for s in 0..4 {
            let (done, rest) = k.split_at_mut(s);
            let (pd, pr) = p.split_at_mut(s);
            if s == 0 {
                yt.copy_from_slice(&y);
                mt.copy_from_slice(&phi);
            } else {
                add_scaled(&y, &done[s - 1], c[s] * h, &mut yt);
                add_scaled(&phi, &pd[s - 1], c[s] * h, &mut mt);
            }
            let phase = phases[2 * step + grid[s]];
            var.rhs(sys, &yt, t + c[s] * h, phase, &mut rest[0]);
            var.apply(&mt, &mut pr[0]);
        }
        for i in 0..m {
            y[i] += h / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
        }
        for i in 0..m * m {
            phi[i] += h / 6.0 * (p[0][i] + 2.0 * p[1][i] + 2.0 * p[2][i] + p[3][i]);
        }
    }
    // `phi` is the row-major transpose of what nalgebra's column-major slice means.
    let phi = DMatrix::from_row_slice(m, m, &phi);
    phi.iter().all(|v| v.is_finite()).then_some(phi)
}

/// `(cos θ, sin θ)` at the phases `θ = π·j/steps`, `j = 0 … 2·steps`, of the RK4 stages'
/// times over one period of `steps` steps (exact angles: the phase of a stage time `t` is
/// `ω·t` to rounding).
fn half_step_phases(steps: usize) -> Vec<(f64, f64)> {
    (0..=2 * steps)
        .map(|j| {
            let (sin, cos) = (PI * j as f64 / steps as f64).sin_cos();
            (cos, sin)
        })
        .collect()
}

/// Estimate of the fastest rate [1/s] of the linearised dynamics at `sol`'s initial state:
/// `√(max row sum |∂a/∂x|) + max row sum |∂a/∂v|` (a Gershgorin-type bound).
fn fastest_rate<O: Oscillator>(sys: &O, sol: &HbSolution) -> f64 {
    let n = sys.dofs();
    let (x0, v0) = sol.initial_state(n);
    let y: Vec<f64> = x0.into_iter().chain(v0).collect();
    let mut var = Variational::new(n);
    let mut f = vec![0.0; 2 * n];
    var.rhs(sys, &y, 0.0, (1.0, 0.0), &mut f);
    let row = |d: usize, off: usize| {
        (0..n)
            .map(|e| var.lin[d * 2 * n + off + e].abs())
            .sum::<f64>()
    };
    let kx = (0..n).map(|d| row(d, 0)).fold(0.0, f64::max);
    let cv = (0..n).map(|d| row(d, n)).fold(0.0, f64::max);
    kx.sqrt() + cv
}

/// The Floquet multiplier of largest modulus, with enough steps for the harmonics in use: its
/// position decides how stability is lost (through +1: fold or pitchfork; through −1: period
/// doubling; a complex pair: Neimark–Sacker).
pub fn critical_multiplier<O: Oscillator>(sys: &O, sol: &HbSolution) -> Complex<f64> {
    // Enough RK4 steps for the harmonics and for the fastest mode (h·rate ≤ 0.5).
    let period = 2.0 * PI / sol.omega;
    let steps = (64 * sol.harmonics)
        .max(400)
        .max((2.0 * period * fastest_rate(sys, sol)).ceil() as usize);
    floquet_eigenvalues(sys, sol, steps)[0]
}

/// The critical multiplier of [`critical_multiplier`], screened: first from a quarter of its
/// RK4 steps (at least 100) and h·rate ≤ 1 for the fastest mode (inside RK4's stability
/// region, which ends at 2.8); where that one's modulus lies more than `screen` from 1 it
/// stands (stability and the kind of crossing are then clear), else the full computation
/// decides. `screen = 0`: always the full computation. Measured on the quarter car (1–40
/// rad/s) over the 67 314 states of `qzs tune --max-force 1500` with `--gains alpha`, with
/// `--gains alpha,delta` and with `--gains alpha --vary road.z0=0.005,0.015,0.035`: wherever
/// the screened modulus lies more than 1e-3 from 1, its error is at most 5.3 % of that
/// distance (so no state is classified otherwise than by the full computation).
pub fn screened_multiplier<O: Oscillator>(sys: &O, sol: &HbSolution, screen: f64) -> Complex<f64> {
    if screen > 0.0 {
        let period = 2.0 * PI / sol.omega;
        let steps = (16 * sol.harmonics)
            .max(100)
            .max((period * fastest_rate(sys, sol)).ceil() as usize);
        let mu = floquet_eigenvalues(sys, sol, steps)[0];
        if (mu.norm() - 1.0).abs() > screen {
            return mu;
        }
    }
    critical_multiplier(sys, sol)
}

/// Largest Floquet multiplier modulus (see [`critical_multiplier`]).
pub fn max_multiplier<O: Oscillator>(sys: &O, sol: &HbSolution) -> f64 {
    critical_multiplier(sys, sol).norm()
}
