//! The closed loop linearised at rest (its Jacobian, [`crate::Parameters::jacobian_at_rest`]):
//! its eigenvalues, the mode that grows, and how to say so. Used to warn at initialisation when
//! the loop is unstable there.

use nalgebra::{Complex, DMatrix, Schur};

/// The eigenvalue with the largest real part [1/s] among `eigen`, if it grows: real part
/// above `1e-9·max |λ|` (so that an undamped plant, whose eigenvalues sit on the imaginary axis
/// up to round-off, is not called unstable).
pub fn growing(eigen: Vec<Complex<f64>>) -> Option<Complex<f64>> {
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

/// Eigenvalues [1/s] of `jacobian`; empty when it is not finite or the Schur iteration does
/// not converge in [`MAX_SCHUR_ITERATIONS`] (it would otherwise loop for ever).
pub fn eigenvalues(jacobian: DMatrix<f64>) -> Vec<Complex<f64>> {
    if jacobian.iter().any(|v| !v.is_finite()) {
        return Vec::new();
    }
    Schur::try_new(jacobian, f64::EPSILON, MAX_SCHUR_ITERATIONS)
        .map(|s| s.complex_eigenvalues().iter().copied().collect())
        .unwrap_or_default()
}

/// Iteration limit of the Schur decomposition (a 6×6 matrix needs a few dozen).
pub const MAX_SCHUR_ITERATIONS: usize = 10_000;
