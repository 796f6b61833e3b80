//! The harmonic-balance Jacobian (assembled from the sensitivities' Fourier coefficients)
//! against central finite differences of the residual, on a two-dof system whose every block
//! is nonzero and varies in time: quadratic and cubic stiffness (so the constant term and the
//! even harmonics are excited), damping that depends on the position, and a time-varying
//! coupling.

use nalgebra::DVector;
use num_dual::DualNum;
use qzs_hb::{HarmonicBalance, Oscillator};

struct Coupled {
    omega: f64,
}

impl Oscillator for Coupled {
    fn dofs(&self) -> usize {
        2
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
        let (s, c) = (self.omega * t).sin_cos();
        let coupling = x[1] - x[0];
        out[0] = -x[0] * 3.0 - x[0] * x[0] * 0.7 - x[0].powi(3) * 0.4 - v[0] * (x[0] * x[0] + 0.1)
            + coupling * (1.5 + 0.3 * s)
            + v[1] * x[0] * 0.2
            + 0.8 * c;
        out[1] = -x[1] * 2.0 - x[1].powi(3) * 0.5 - v[1] * 0.05 - coupling * (1.5 + 0.3 * s)
            + v[0] * v[1] * 0.1
            + 0.3 * s;
    }
}

#[test]
fn the_jacobian_matches_central_differences_of_the_residual() {
    for harmonics in [1, 3, 7] {
        let hb = HarmonicBalance::new(harmonics);
        let sys = Coupled { omega: 1.3 };
        let m = hb.per_dof();
        // A state with every coefficient nonzero, decaying with the harmonic.
        let x = DVector::from_fn(2 * m, |i, _| {
            let k = (i % m).div_ceil(2) as f64;
            (0.6 + 0.1 * i as f64).sin() / (1.0 + k * k)
        });
        let jac = hb.jacobian(&sys, &x);
        let scale = jac.amax();
        let mut worst: f64 = 0.0;
        for col in 0..2 * m {
            let h = 1e-6;
            let (mut up, mut down) = (x.clone(), x.clone());
            up[col] += h;
            down[col] -= h;
            let diff = (hb.residual(&sys, &up) - hb.residual(&sys, &down)) / (2.0 * h);
            for row in 0..2 * m {
                worst = worst.max((jac[(row, col)] - diff[row]).abs() / scale);
            }
        }
        assert!(
            worst < 1e-8,
            "H = {harmonics}: the Jacobian differs from central differences by {worst:.2e} of its largest entry"
        );
    }
}
