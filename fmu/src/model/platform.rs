//! Plant 1, "platform": the paper's 2-DOF system of §III–IV (eqs 1–5, with eq 4's duplicated
//! `k2` term removed; `shared/design/model.md` §2).
//!
//! ```text
//! M1·ẍ1 = −k_lin·(x1−z) − k_cubic·(x1−z)³ − c·(ẋ1−ż) + f(u) + c_rel·u̇ − g
//! M2·ẍ2 = −f(u) − c_rel·u̇ − c_abs·ẋ2
//! u = x2 − x1,   g = α·(x1 − x2) + f_ext = −α·u + f_ext
//! ```
//! `x1` is the platform (the FMU's `body.*`), `x2` the sensor mass, `z` the base. The actuator
//! force `g` acts between base and platform (−g on the platform), in the same convention as the
//! quarter car's; with the defaults α = 0 and f_ext = 0 it vanishes and the paper's model is
//! recovered. The paper (§IV) damps the sensor to the inertial frame (`c_abs`).

use super::sensor::Sensor;
use super::state::{Forcing, State, BODY_V, BODY_X, SENSOR_V, SENSOR_X, WHEEL_V, WHEEL_X};
use num_dual::DualNum;

/// Platform parameters (SI units), defaults from the paper's §IV.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Platform {
    /// Platform mass M1 [kg].
    pub mass: f64,
    /// Linear support stiffness k1l [N/m].
    pub k_lin: f64,
    /// Cubic support stiffness k1n [N/m³].
    pub k_cubic: f64,
    /// Support damping c1 [N·s/m].
    pub c: f64,
}

impl Platform {
    /// State derivative for state `x`, feedback gain `alpha` [N/m] and forcing `f`.
    pub fn derivatives<T: DualNum<Primitive = f64> + Copy>(
        &self,
        sensor: &Sensor,
        alpha: f64,
        x: &State<T>,
        f: &Forcing<T>,
    ) -> State<T> {
        let rel = x[BODY_X] - f.z;
        let sf = sensor.forces(x[SENSOR_X], x[SENSOR_V], x[BODY_X], x[BODY_V]);
        let g = actuator_force(alpha, x, f);
        let support =
            rel * self.k_lin + rel * rel * rel * self.k_cubic + (x[BODY_V] - f.zdot) * self.c;
        let a_body = (sf.on_frame - support - g) / self.mass;
        let a_sensor = (sf.inertial_damping - sf.on_frame) / sensor.mass;
        let zero = T::from(0.0);
        let mut d = [zero; 6];
        d[WHEEL_X] = zero;
        d[WHEEL_V] = zero;
        d[BODY_X] = x[BODY_V];
        d[BODY_V] = a_body;
        d[SENSOR_X] = x[SENSOR_V];
        d[SENSOR_V] = a_sensor;
        d
    }

    /// Undamped coupled resonances [rad/s] of the linearised platform with sensor stiffness
    /// `beta` [N/m], from `M1·M2·Ω⁴ − (k_lin·M2 + β·(M1+M2))·Ω² + k_lin·β = 0` (the corrected
    /// eq 15 of the paper; `model.md` §4). Returned ascending; for β = 0 the first is 0.
    pub fn coupled_resonances(&self, sensor_mass: f64, beta: f64) -> [f64; 2] {
        let (m1, m2, k) = (self.mass, sensor_mass, self.k_lin);
        let a = m1 * m2;
        let b = -(k * m2 + beta * (m1 + m2));
        let c = k * beta;
        let disc = (b * b - 4.0 * a * c).max(0.0).sqrt();
        let lo = ((-b - disc) / (2.0 * a)).max(0.0);
        let hi = (-b + disc) / (2.0 * a);
        [lo.sqrt(), hi.sqrt()]
    }
}

/// Total actuator force `g = α·(x_body − x_sensor) + f_ext` [N]: +g on the wheel (or base), −g
/// on the body (platform). Positive α is a sky-hook spring: `x_sensor ≈ 0` gives `g ≈ α·x_body`.
pub fn actuator_force<T: DualNum<Primitive = f64> + Copy>(
    alpha: f64,
    x: &State<T>,
    f: &Forcing<T>,
) -> T {
    (x[BODY_X] - x[SENSOR_X]) * alpha + f.f_ext
}
