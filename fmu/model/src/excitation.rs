//! Road (base) excitations `z(t)` [m] and their rates `ż(t)` [m/s].
//!
//! Every built-in source is a sum of cosines `z(t) = Σ Aᵢ·cos(ωᵢ·t + φᵢ)`:
//! - harmonic: one term `z0·cos(ω·t)` (paper §IV-A, §VI);
//! - multi-sine: up to four terms with the user's amplitudes, frequencies and phases
//!   (paper §IV-B uses zero phases);
//! - band-limited random: `N` terms of equal amplitude `rms·√(2/N)`, one in each of `N` equal
//!   bins of `[ω_min, ω_max]` at a uniformly drawn frequency inside the bin, with uniformly
//!   drawn phases (a random-phase multi-sine: zero mean, RMS `rms`, no energy outside the band;
//!   paper §IV-C);
//! - ISO 8608 road: the standard's displacement PSD `Gd(n) = Gd(n0)·(n/n0)⁻²`, `n0 = 0.1`
//!   cycles/m, `Gd(n0) = 16·4^(class−1)·10⁻⁶ m³` (class A = 1 … H = 8), by harmonic
//!   superposition over `[n_min, n_max]`, driven at vehicle speed `V`: `ωᵢ = 2π·nᵢ·V`,
//!   `Aᵢ = √(2·Gd(nᵢ)·Δn)`.
//!
//! The random and road sources are reproducible: the same seed gives the same signal. The FMU
//! evaluates them through [`super::road_grid`] (sampled and interpolated, O(1) per call).
//! The external-input source is handled by the simulation (it interpolates the FMU input).

use num_dual::{Dual64, DualNum};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;
use std::f64::consts::PI;

/// A time at which a road is evaluated: `f64` (every right-hand side of a simulation) through
/// the table of [`crate::trig`], dual numbers (exact derivatives) by their own trigonometric
/// functions.
pub trait RoadTime: DualNum<Primitive = f64> + Copy {
    /// `(cos self, sin self)`.
    fn cos_sin(self) -> (Self, Self);
}

impl RoadTime for f64 {
    #[inline]
    fn cos_sin(self) -> (f64, f64) {
        crate::trig::cos_sin(self)
    }
}

impl RoadTime for Dual64 {
    fn cos_sin(self) -> (Dual64, Dual64) {
        let (s, c) = self.sin_cos();
        (c, s)
    }
}

/// One cosine term `amplitude·cos(omega·t + phase)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cosine {
    /// Amplitude [m].
    pub amplitude: f64,
    /// Angular frequency [rad/s].
    pub omega: f64,
    /// Phase [rad].
    pub phase: f64,
}

/// ISO 8608 reference spatial frequency n0 [cycles/m].
pub const ISO8608_N0: f64 = 0.1;

/// ISO 8608 geometric-mean displacement PSD `Gd(n0)` [m³] of a road class (1 = A … 8 = H).
pub fn iso8608_gd_n0(class: i32) -> f64 {
    16e-6 * 4f64.powi(class - 1)
}

/// The harmonic road `z = z0·cos(ω·t)`: the excitation of the paper's frequency responses,
/// carried as one value from the CLI through harmonic balance to the FMU.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HarmonicRoad {
    /// Amplitude z0 [m].
    pub z0: f64,
    /// Angular frequency ω [rad/s].
    pub omega: f64,
}

impl HarmonicRoad {
    /// Road displacement and velocity `(z, ż)` [m, m/s] at time `t` [s].
    pub fn eval<T: RoadTime>(&self, t: T) -> (T, T) {
        let (cos, sin) = (t * self.omega).cos_sin();
        self.at_phase(cos, sin)
    }

    /// Road displacement and velocity `(z, ż)` [m, m/s] where the phase `ω·t` has cosine
    /// `cos` and sine `sin` (for a caller that holds them, e.g. on a grid of one period).
    pub fn at_phase<T: RoadTime>(&self, cos: T, sin: T) -> (T, T) {
        (cos * self.z0, -sin * (self.z0 * self.omega))
    }

    /// The same road as a one-term [`CosineSum`] (the FMU's form).
    pub fn cosines(&self) -> CosineSum {
        CosineSum::harmonic(self.z0, self.omega)
    }

    /// Period `2π/ω` [s].
    pub fn period(&self) -> f64 {
        2.0 * PI / self.omega
    }
}

/// A sum of cosines, the form every built-in road source takes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CosineSum {
    /// The terms.
    pub terms: Vec<Cosine>,
}

impl CosineSum {
    /// `z0·cos(ω·t)`.
    pub fn harmonic(z0: f64, omega: f64) -> Self {
        CosineSum {
            terms: vec![Cosine {
                amplitude: z0,
                omega,
                phase: 0.0,
            }],
        }
    }

    /// The given terms; terms of zero amplitude are dropped.
    pub fn multisine(terms: &[Cosine]) -> Self {
        CosineSum {
            terms: terms
                .iter()
                .copied()
                .filter(|c| c.amplitude != 0.0)
                .collect(),
        }
    }

    /// Band-limited zero-mean random signal with the given RMS [m] in `[omega_min, omega_max]`
    /// [rad/s], from `components` jittered random-phase cosines drawn from `seed`.
    pub fn band_limited_random(
        rms: f64,
        omega_min: f64,
        omega_max: f64,
        components: usize,
        seed: u64,
    ) -> Self {
        let n = components.max(1);
        let amplitude = rms * (2.0 / n as f64).sqrt();
        let bin = (omega_max - omega_min) / n as f64;
        let mut rng = Pcg64::seed_from_u64(seed);
        let terms = (0..n)
            .map(|i| {
                let omega = omega_min + (i as f64 + rng.random::<f64>()) * bin;
                let phase = 2.0 * PI * rng.random::<f64>();
                Cosine {
                    amplitude,
                    omega,
                    phase,
                }
            })
            .collect();
        CosineSum { terms }
    }

    /// ISO 8608 road of `class` (1 = A … 8 = H) over spatial frequencies `[n_min, n_max]`
    /// [cycles/m], driven at `speed` [m/s], from `components` jittered cosines drawn from `seed`.
    pub fn iso8608(
        class: i32,
        speed: f64,
        n_min: f64,
        n_max: f64,
        components: usize,
        seed: u64,
    ) -> Self {
        let n = components.max(1);
        let dn = (n_max - n_min) / n as f64;
        let gd0 = iso8608_gd_n0(class);
        let mut rng = Pcg64::seed_from_u64(seed);
        let terms = (0..n)
            .map(|i| {
                let ni = n_min + (i as f64 + rng.random::<f64>()) * dn;
                let phase = 2.0 * PI * rng.random::<f64>();
                let gd = gd0 * (ni / ISO8608_N0).powi(-2);
                Cosine {
                    amplitude: (2.0 * gd * dn).sqrt(),
                    omega: 2.0 * PI * ni * speed,
                    phase,
                }
            })
            .collect();
        CosineSum { terms }
    }

    /// `(z(t), ż(t))`. Generic so that dual numbers give `z̈` as well.
    pub fn eval<T: RoadTime>(&self, t: T) -> (T, T) {
        let mut z = T::from(0.0);
        let mut zdot = T::from(0.0);
        for c in &self.terms {
            let (cos, sin) = (t * c.omega + c.phase).cos_sin();
            z += cos * c.amplitude;
            zdot -= sin * (c.amplitude * c.omega);
        }
        (z, zdot)
    }

    /// Mean-square value over a long time, `Σ Aᵢ²/2` [m²] (distinct frequencies).
    pub fn mean_square(&self) -> f64 {
        self.terms
            .iter()
            .map(|c| 0.5 * c.amplitude * c.amplitude)
            .sum()
    }

    /// Highest angular frequency in the sum [rad/s] (0 for an empty sum).
    pub fn max_omega(&self) -> f64 {
        self.terms.iter().map(|c| c.omega.abs()).fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_dual::Dual64;

    #[test]
    fn harmonic_and_its_derivatives() {
        let h = CosineSum::harmonic(0.035, 6.0);
        let t = 0.37;
        let (z, zd) = h.eval(t);
        assert!((z - 0.035 * (6.0f64 * t).cos()).abs() < 2e-17);
        assert!((zd + 0.035 * 6.0 * (6.0f64 * t).sin()).abs() < 1e-16);
        let (_, zd_dual) = h.eval(Dual64::new(t, 1.0));
        assert!((zd_dual.eps + 0.035 * 36.0 * (6.0f64 * t).cos()).abs() < 1e-14);
    }

    #[test]
    fn random_signal_is_reproducible_band_limited_and_has_the_rms() {
        let a = CosineSum::band_limited_random(0.003, 15.0, 65.0, 256, 7);
        let b = CosineSum::band_limited_random(0.003, 15.0, 65.0, 256, 7);
        let c = CosineSum::band_limited_random(0.003, 15.0, 65.0, 256, 8);
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert!(a.terms.iter().all(|t| (15.0..=65.0).contains(&t.omega)));
        assert!((a.mean_square().sqrt() - 0.003).abs() < 1e-15);
        // Time average over 400 s, sampled far above the band: mean ≈ 0, RMS ≈ 0.003.
        let n = 400_000;
        let (mut s, mut s2) = (0.0, 0.0);
        for i in 0..n {
            let z = a.eval(i as f64 * 1e-3).0;
            s += z;
            s2 += z * z;
        }
        let mean = s / n as f64;
        let rms = (s2 / n as f64).sqrt();
        assert!(mean.abs() < 2e-5, "mean {mean}");
        assert!((rms / 0.003 - 1.0).abs() < 0.03, "rms {rms}");
    }

    #[test]
    fn iso_road_psd_integrates_to_the_standard_variance() {
        // Variance of a class-C road between n1 and n2: ∫ Gd(n0)·(n/n0)⁻² dn = Gd(n0)·n0²·(1/n1 − 1/n2).
        let (n1, n2) = (0.011, 2.83);
        let road = CosineSum::iso8608(3, 20.0, n1, n2, 4000, 1);
        let expected = 256e-6 * 0.01 * (1.0 / n1 - 1.0 / n2);
        let rel = road.mean_square() / expected - 1.0;
        assert!(rel.abs() < 0.05, "relative variance error {rel}");
        let top = 2.0 * PI * n2 * 20.0;
        assert!(road.max_omega() <= top + 1e-9);
    }
}
