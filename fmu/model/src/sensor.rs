//! The QZS sensor as a body: mass, springs and damping, and the forces it exchanges with the
//! frame it sits on (the platform or the car body).

use super::spring::QzsSpring;
use super::state::{Forcing, State, BODY_V, BODY_X, N_STATES, SENSOR_V, SENSOR_X};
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

/// A force's partial derivatives with respect to the six states (the plants' written-out
/// Jacobians combine them as their accelerations combine the forces).
pub type Gradient = [f64; N_STATES];

/// The partial derivatives of [`SensorForces`] with respect to the state.
#[derive(Clone, Copy, Debug)]
pub struct SensorGradients {
    /// Of the force on the frame: `f′(u)` and `c_rel` on `u = x_s − x_f`, `u̇`.
    pub on_frame: Gradient,
    /// Of the inertial damping force: `−c_abs` on `ẋ_s`.
    pub inertial_damping: Gradient,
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

    /// The partial derivatives of [`Sensor::forces`] at state `x`, the sensor sitting on the
    /// body (`x_f = x[BODY_X]`), as both plants place it.
    pub fn gradients(&self, x: &State<f64>) -> SensorGradients {
        let k = self.spring.stiffness(x[SENSOR_X] - x[BODY_X]);
        let mut on_frame = [0.0; N_STATES];
        on_frame[SENSOR_X] = k;
        on_frame[BODY_X] = -k;
        on_frame[SENSOR_V] = self.c_rel;
        on_frame[BODY_V] = -self.c_rel;
        let mut inertial_damping = [0.0; N_STATES];
        inertial_damping[SENSOR_V] = -self.c_abs;
        SensorGradients {
            on_frame,
            inertial_damping,
        }
    }
}

impl Sensor {
    /// Kinetic energy of the sensor mass and potential energy of its springs [J].
    pub fn energy(&self, x: &State<f64>) -> f64 {
        0.5 * self.mass * x[SENSOR_V].powi(2) + self.spring.energy(x[SENSOR_X] - x[BODY_X])
    }
}

/// The sensor-feedback controller: the measured signal is the sensor's relative displacement
/// `y = x_body − x_sensor = −u` [m] (the force-sensor signal divided by k2), the control force
/// `g = α·y + δ·ẏ + f_ext` [N], +g on the wheel (or base), −g on the body (platform). Positive α
/// is a sky-hook spring (`x_sensor ≈ 0` gives `g ≈ α·x_body`), positive δ a sky-hook damper.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Feedback {
    /// Gain α on y [N/m] (the paper's controller).
    pub alpha: f64,
    /// Gain δ on ẏ [N·s/m] (0 in the paper).
    pub delta: f64,
}

impl Feedback {
    /// Total actuator force `g = α·y + δ·ẏ + f_ext` [N] at state `x` under forcing `f`.
    pub fn force<T: DualNum<Primitive = f64> + Copy>(&self, x: &State<T>, f: &Forcing<T>) -> T {
        (x[BODY_X] - x[SENSOR_X]) * self.alpha + (x[BODY_V] - x[SENSOR_V]) * self.delta + f.f_ext
    }

    /// The partial derivatives of [`Feedback::force`] with respect to the state.
    pub fn gradient(&self) -> Gradient {
        let mut g = [0.0; N_STATES];
        g[BODY_X] = self.alpha;
        g[SENSOR_X] = -self.alpha;
        g[BODY_V] = self.delta;
        g[SENSOR_V] = -self.delta;
        g
    }
}
