//! Stability of periodic solutions by Floquet multipliers: the variational equations are
//! integrated over one period (classical RK4, fixed steps) from the harmonic-balance initial
//! state, and the eigenvalues of the monodromy matrix are computed.

use super::{sensitivities, HbSolution, Oscillator};
use nalgebra::{Complex, DMatrix};
use std::f64::consts::PI;

/// A solution counts as stable when its largest multiplier modulus is below `1 + MARGIN`
/// (a quasi-zero-stiffness sensor has a multiplier close to 1 at small amplitude).
pub const MARGIN: f64 = 1e-6;

/// First-order right-hand side `[v, a(x, v, t)]` and its Jacobian.
fn rhs_and_jacobian<O: Oscillator>(sys: &O, y: &[f64], t: f64) -> (Vec<f64>, DMatrix<f64>) {
    let n = sys.dofs();
    let mut f = vec![0.0; 2 * n];
    let mut jac = DMatrix::zeros(2 * n, 2 * n);
    sensitivities(sys, &y[..n], &y[n..], t, |d, e, da, a| {
        jac[(n + d, e)] = da;
        f[n + d] = a;
    });
    for d in 0..n {
        f[d] = y[n + d];
        jac[(d, n + d)] = 1.0;
    }
    (f, jac)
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
    let omega = sys.omega();
    let n = sys.dofs();
    let m = 2 * n;
    let mut y = y0.to_vec();
    let mut phi = DMatrix::<f64>::identity(m, m);
    let period = 2.0 * PI / omega;
    let h = period / steps_per_period as f64;
    let add = |a: &[f64], k: &[f64], c: f64| {
        a.iter()
            .zip(k)
            .map(|(a, k)| a + c * k)
            .collect::<Vec<f64>>()
    };
    for s in 0..steps_per_period {
        let t = s as f64 * h;
        let (k1, j1) = rhs_and_jacobian(sys, &y, t);
        let p1 = &j1 * &phi;
        let y2 = add(&y, &k1, h / 2.0);
        let (k2, j2) = rhs_and_jacobian(sys, &y2, t + h / 2.0);
        let p2 = &j2 * (&phi + &p1 * (h / 2.0));
        let y3 = add(&y, &k2, h / 2.0);
        let (k3, j3) = rhs_and_jacobian(sys, &y3, t + h / 2.0);
        let p3 = &j3 * (&phi + &p2 * (h / 2.0));
        let y4 = add(&y, &k3, h);
        let (k4, j4) = rhs_and_jacobian(sys, &y4, t + h);
        let p4 = &j4 * (&phi + &p3 * h);
        for i in 0..m {
            y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        phi += (p1 + p2 * 2.0 + p3 * 2.0 + p4) * (h / 6.0);
    }
    phi.iter().all(|v| v.is_finite()).then_some(phi)
}

/// Estimate of the fastest rate [1/s] of the linearised dynamics at `sol`'s initial state:
/// `√(max row sum |∂a/∂x|) + max row sum |∂a/∂v|` (a Gershgorin-type bound).
fn fastest_rate<O: Oscillator>(sys: &O, sol: &HbSolution) -> f64 {
    let n = sys.dofs();
    let (x0, v0) = sol.initial_state(n);
    let y: Vec<f64> = x0.into_iter().chain(v0).collect();
    let (_, jac) = rhs_and_jacobian(sys, &y, 0.0);
    let row = |d: usize, off: usize| (0..n).map(|e| jac[(n + d, off + e)].abs()).sum::<f64>();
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

/// Largest Floquet multiplier modulus (see [`critical_multiplier`]).
pub fn max_multiplier<O: Oscillator>(sys: &O, sol: &HbSolution) -> f64 {
    critical_multiplier(sys, sol).norm()
}
