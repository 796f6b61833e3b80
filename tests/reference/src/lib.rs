//! Independent references for the tests, written here from the paper's equations (§IV, §VI,
//! docs/model.md) and not from the model's code: the linear quarter car and the linear
//! platform with the QZS sensor and the sensor-feedback force, as mass, damping and stiffness
//! matrices, and their closed-form steady states under a harmonic road.
//!
//! Conventions: dofs `[wheel x1, body x2, sensor x3]` [m]; the sensor spring acts on
//! `u = x3 − x2` with stiffness β (the linearised QZS spring, `β = k2 + 2k3 − 2k3·l0/(l0 − λ0)`);
//! the controller `g = α·y + δ·ẏ` with `y = x2 − x3` pushes +g on the wheel and −g on the body;
//! the road `z = z0·cos ωt` enters through the tyre (k1, c1). Complex amplitudes are per the
//! `e^{jωt}` convention (`x(t) = Re(X·e^{jωt})`).

use nalgebra::{Complex, DMatrix, DVector};

/// The linear quarter car with the sensor and its feedback.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearCar {
    /// Wheel, body and sensor masses m1, m2, m3 [kg].
    pub masses: [f64; 3],
    /// Tyre stiffness k1 [N/m] and damping c1 [N·s/m].
    pub tyre: (f64, f64),
    /// Suspension stiffness k2 [N/m] and damping c2 [N·s/m].
    pub suspension: (f64, f64),
    /// Sensor spring stiffness β [N/m] and relative damping c3 [N·s/m].
    pub sensor: (f64, f64),
    /// Feedback gains α [N/m] and δ [N·s/m].
    pub gains: (f64, f64),
}

impl LinearCar {
    /// The paper's §VI car (m1 = 100 kg, m2 = 1000 kg, m3 = 1 kg, k1 = 101.1 kN/m,
    /// c1 = 20 N·s/m, k2 = 42.7 kN/m, c2 = 1095 N·s/m, c3 = 2 N·s/m) with sensor stiffness `beta`
    /// and gains `alpha`, `delta`.
    pub fn paper(beta: f64, alpha: f64, delta: f64) -> LinearCar {
        LinearCar {
            masses: [100.0, 1000.0, 1.0],
            tyre: (101.1e3, 20.0),
            suspension: (42.7e3, 1095.0),
            sensor: (beta, 2.0),
            gains: (alpha, delta),
        }
    }

    /// Mass, damping and stiffness matrices `(M, C, K)`.
    pub fn matrices(&self) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        let [m1, m2, m3] = self.masses;
        let ((k1, c1), (k2, c2), (beta, c3), (alpha, delta)) =
            (self.tyre, self.suspension, self.sensor, self.gains);
        let m = DMatrix::from_row_slice(3, 3, &[m1, 0.0, 0.0, 0.0, m2, 0.0, 0.0, 0.0, m3]);
        let c = DMatrix::from_row_slice(
            3,
            3,
            &[
                c1 + c2,
                -c2 - delta,
                delta,
                -c2,
                c2 + c3 + delta,
                -c3 - delta,
                0.0,
                -c3,
                c3,
            ],
        );
        let k = DMatrix::from_row_slice(
            3,
            3,
            &[
                k1 + k2,
                -k2 - alpha,
                alpha,
                -k2,
                k2 + beta + alpha,
                -beta - alpha,
                0.0,
                -beta,
                beta,
            ],
        );
        (m, c, k)
    }

    /// The force amplitudes of the road `z0·cos ωt` on the dofs (through the tyre) [N].
    pub fn road_force(&self, omega: f64, z0: f64) -> DVector<Complex<f64>> {
        let (k1, c1) = self.tyre;
        DVector::from_vec(vec![
            Complex::new(k1, omega * c1) * z0,
            Complex::new(0.0, 0.0),
            Complex::new(0.0, 0.0),
        ])
    }

    /// Complex amplitudes `[wheel, body, sensor]` [m] of the steady state under the road
    /// `z0·cos ωt`.
    pub fn response(&self, omega: f64, z0: f64) -> DVector<Complex<f64>> {
        let (m, c, k) = self.matrices();
        linear_response(&m, &c, &k, &self.road_force(omega, z0), omega)
    }
}

/// The §IV platform with the sensor damped to the inertial frame, linear support:
/// dofs `[platform x1, sensor x2]` [m]; the sensor spring β acts on `x2 − x1`, the controller
/// `g = α·(x1 − x2)` pushes +g on the base and −g on the platform (so it adds α to the
/// coupling), the road `z0·cos ωt` enters through the support (k, c).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearPlatform {
    /// Platform and sensor masses [kg].
    pub masses: [f64; 2],
    /// Support stiffness [N/m] and damping [N·s/m].
    pub support: (f64, f64),
    /// Sensor spring stiffness β [N/m] and its damping to the inertial frame [N·s/m].
    pub sensor: (f64, f64),
    /// Feedback gain α [N/m].
    pub alpha: f64,
}

impl LinearPlatform {
    /// The paper's §IV platform (M1 = 15 kg, k = 5000 N/m, c = 2 N·s/m, sensor 1.44 kg damped
    /// by 1 N·s/m to the frame) with sensor stiffness `beta` and gain `alpha`.
    pub fn paper(beta: f64, alpha: f64) -> LinearPlatform {
        LinearPlatform {
            masses: [15.0, 1.44],
            support: (5000.0, 2.0),
            sensor: (beta, 1.0),
            alpha,
        }
    }

    /// Mass, damping and stiffness matrices `(M, C, K)`.
    pub fn matrices(&self) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        let ([m1, m2], (k, c), (beta, ca), alpha) =
            (self.masses, self.support, self.sensor, self.alpha);
        let m = DMatrix::from_row_slice(2, 2, &[m1, 0.0, 0.0, m2]);
        let damping = DMatrix::from_row_slice(2, 2, &[c, 0.0, 0.0, ca]);
        let stiffness =
            DMatrix::from_row_slice(2, 2, &[k + beta + alpha, -beta - alpha, -beta, beta]);
        (m, damping, stiffness)
    }

    /// Complex amplitudes `[platform, sensor]` [m] of the steady state under `z0·cos ωt`.
    pub fn response(&self, omega: f64, z0: f64) -> DVector<Complex<f64>> {
        let (m, c, k) = self.matrices();
        let (ks, cs) = self.support;
        let f = DVector::from_vec(vec![
            Complex::new(ks, omega * cs) * z0,
            Complex::new(0.0, 0.0),
        ]);
        linear_response(&m, &c, &k, &f, omega)
    }
}

/// The steady state `X` of `M·ẍ + C·ẋ + K·x = Re(F·e^{jωt})`: `(K − ω²M + jωC)·X = F`.
pub fn linear_response(
    m: &DMatrix<f64>,
    c: &DMatrix<f64>,
    k: &DMatrix<f64>,
    f: &DVector<Complex<f64>>,
    omega: f64,
) -> DVector<Complex<f64>> {
    let n = m.nrows();
    let a = DMatrix::from_fn(n, n, |i, j| {
        Complex::new(k[(i, j)] - omega * omega * m[(i, j)], omega * c[(i, j)])
    });
    a.lu().solve(f).expect("non-singular dynamic stiffness")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Without damping, road or feedback and with β = 0, the passive car's natural
    /// frequencies make `det(K − ω²M)` vanish: the 2-DOF formula, written independently.
    #[test]
    fn the_passive_car_resonates_at_the_two_mass_frequencies() {
        let car = LinearCar {
            tyre: (101.1e3, 0.0),
            suspension: (42.7e3, 0.0),
            sensor: (0.0, 0.0),
            ..LinearCar::paper(0.0, 0.0, 0.0)
        };
        let (m, _, k) = car.matrices();
        let (m1, m2, k1, k2): (f64, f64, f64, f64) = (100.0, 1000.0, 101.1e3, 42.7e3);
        let (b, c) = (k1 / m1 + k2 / m1 + k2 / m2, k1 * k2 / (m1 * m2));
        for w2 in [
            0.5 * (b - (b * b - 4.0 * c).sqrt()),
            0.5 * (b + (b * b - 4.0 * c).sqrt()),
        ] {
            let d = (&k - &m * w2).fixed_view::<2, 2>(0, 0).determinant();
            assert!(d.abs() < 1e-6 * k1 * k2, "det {d} at ω² = {w2}");
        }
    }
}
