//! The closed loop linearised at rest: the Jacobian of the state derivative at `x = 0` with the
//! road and the external force at zero (exact, by dual numbers), and its eigenvalues. Used to
//! warn at initialisation when the loop is unstable there.

use super::plant::Plant;
use super::state::{Forcing, N_STATES};
use super::Parameters;
use nalgebra::{Complex, DMatrix, Schur};
use num_dual::Dual64;

/// The eigenvalue of the linearised loop with the largest real part [1/s], if it grows:
/// real part above `1e-9·max |λ|` (so that an undamped plant, whose eigenvalues sit on the
/// imaginary axis up to round-off, is not called unstable).
pub fn growing_mode(p: &Parameters) -> Option<Complex<f64>> {
    let eigen = eigenvalues_at_rest(p);
    let scale = eigen.iter().map(|l| l.norm()).fold(0.0, f64::max);
    eigen
        .into_iter()
        .filter(|l| l.re > 1e-9 * scale.max(1.0))
        .max_by(|a, b| a.re.total_cmp(&b.re))
}

/// How a growing mode `l` [1/s] shows: `eigenvalue 0.4022 - 31.0153i 1/s, so small motions
/// grow e-fold every 2.486e0 s`.
pub fn growth_text(l: Complex<f64>) -> String {
    format!(
        "eigenvalue {:.4} {} {:.4}i 1/s, so small motions grow e-fold every {:.3e} s",
        l.re,
        if l.im < 0.0 { '-' } else { '+' },
        l.im.abs(),
        1.0 / l.re
    )
}

/// The Jacobian of the state derivative at rest over the plant's own states (host first,
/// sensor last) [1/s, 1/s²].
pub fn jacobian_at_rest(p: &Parameters) -> DMatrix<f64> {
    let host = p.host();
    let active: Vec<usize> = host.dofs().iter().flat_map(|d| [d.x, d.v]).collect();
    let zero = Forcing {
        z: Dual64::from(0.0),
        zdot: Dual64::from(0.0),
        f_ext: Dual64::from(0.0),
    };
    let n = active.len();
    let mut jacobian = DMatrix::<f64>::zeros(n, n);
    for (col, &j) in active.iter().enumerate() {
        let mut x = [Dual64::from(0.0); N_STATES];
        x[j] = Dual64::new(0.0, 1.0);
        let d = p.derivatives(&x, &zero);
        for (row, &i) in active.iter().enumerate() {
            jacobian[(row, col)] = d[i].eps;
        }
    }
    jacobian
}

/// Eigenvalues [1/s] of [`jacobian_at_rest`]; empty when the Jacobian is not finite or the
/// Schur iteration does not converge in [`MAX_SCHUR_ITERATIONS`] (it would otherwise loop for
/// ever).
pub fn eigenvalues_at_rest(p: &Parameters) -> Vec<Complex<f64>> {
    let jacobian = jacobian_at_rest(p);
    if jacobian.iter().any(|v| !v.is_finite()) {
        return Vec::new();
    }
    Schur::try_new(jacobian, f64::EPSILON, MAX_SCHUR_ITERATIONS)
        .map(|s| s.complex_eigenvalues().iter().copied().collect())
        .unwrap_or_default()
}

/// Iteration limit of the Schur decomposition (a 6×6 matrix needs a few dozen).
pub const MAX_SCHUR_ITERATIONS: usize = 10_000;
