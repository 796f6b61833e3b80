//! The QZS sensor as a body: mass, springs and damping, and the forces it exchanges with the
//! frame it sits on (the platform or the car body).

use super::spring::QzsSpring;
use super::state::{Forcing, State, BODY_X, SENSOR_V, SENSOR_X};
use num_dual::DualNum;

/// QZS sensor parameters (SI units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sensor {
    /// Sensor mass m_s [kg] (`M2` in §IV, `m3` in §VI).
    pub mass: f64,
    /// Spring element (k2, k3, l0, λ0 and the force law).
    pub spring: QzsSpring,
    /// Damping relative to the frame, force `c_rel·u̇` [N·s/m] (§VI's C3; a real device).
    pub c_rel: f64,
    /// Damping to the inertial frame, force `c_abs·ẋ_s` [N·s/m] (§IV's c2, eq 3).
    pub c_abs: f64,
}

/// Forces between sensor and frame at one instant.
#[derive(Clone, Copy, Debug)]
pub struct SensorForces<T> {
    /// Force on the frame [N]: `+f(u) + c_rel·u̇` (the sensor mass gets the opposite).
    pub on_frame: T,
    /// Inertial damping force on the sensor mass [N]: `−c_abs·ẋ_s`.
    pub inertial_damping: T,
}

impl Sensor {
    /// Forces for sensor displacement/velocity `x_s, v_s` and frame displacement/velocity
    /// `x_f, v_f` (absolute, [m] and [m/s]); `u = x_s − x_f`.
    pub fn forces<T: DualNum<Primitive = f64> + Copy>(
        &self,
        x_s: T,
        v_s: T,
        x_f: T,
        v_f: T,
    ) -> SensorForces<T> {
        let u = x_s - x_f;
        let udot = v_s - v_f;
        SensorForces {
            on_frame: self.spring.force(u) + udot * self.c_rel,
            inertial_damping: -(v_s * self.c_abs),
        }
    }
}

impl Sensor {
    /// Kinetic energy of the sensor mass and potential energy of its springs [J].
    pub fn energy(&self, x: &State<f64>) -> f64 {
        0.5 * self.mass * x[SENSOR_V].powi(2) + self.spring.energy(x[SENSOR_X] - x[BODY_X])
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
