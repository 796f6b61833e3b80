//! Plant 1, "platform": the paper's 2-DOF system of §III–IV (eqs 1–5, with eq 4's duplicated
//! `k2` term removed; `docs/model.md`).
//!
//! ```text
//! M1·ẍ1 = −k_lin·(x1−z) − k_cubic·(x1−z)³ − c·(ẋ1−ż) + f(u) + c_rel·u̇ − g
//! M2·ẍ2 = −f(u) − c_rel·u̇ − c_abs·ẋ2
//! u = x2 − x1,   g = α·(x1 − x2) + δ·(ẋ1 − ẋ2) + f_ext = −α·u − δ·u̇ + f_ext
//! ```
//! `x1` is the platform (the FMU's `body.*`), `x2` the sensor mass, `z` the base. The actuator
//! force `g` acts between base and platform (−g on the platform), in the same convention as the
//! quarter car's; with the defaults α = 0 and f_ext = 0 it vanishes and the paper's model is
//! recovered. The paper (§IV) damps the sensor to the inertial frame (`c_abs`).

use super::plant::{parameter_struct, ClosedForm, Dof, DofRole, FrameOutputs, Plant, RoadContact};
use super::sensor::{Feedback, Sensor};
use super::state::{Forcing, Jacobian, State, BODY_V, BODY_X, N_STATES, SENSOR_V, SENSOR_X};
use num_dual::DualNum;

/// This plant's section of the FMU's documentation page: its equations (HTML).
pub const DOC_HTML: &str = r#"<h2>Plant 1: platform (paper §III–IV)</h2>
<pre>
M1·ẍ1 = −k_lin·(x1−z) − k_cubic·(x1−z)³ − c·(ẋ1−ż) + f(u) + c_rel·u̇ − g
M2·ẍ2 = −f(u) − c_rel·u̇ − c_abs·ẋ2          u = x2 − x1
</pre>
<p>The paper's eq 4 prints the term −k2(x2−x1) twice; it appears once.</p>

"#;

/// The platform's degrees of freedom: the platform (the FMU's `body.*`) and the sensor mass.
const DOFS: [Dof; 2] = [
    Dof {
        role: DofRole::Body,
        name: "platform",
        x: BODY_X,
        v: BODY_V,
    },
    Dof {
        role: DofRole::Sensor,
        name: "sensor",
        x: SENSOR_X,
        v: SENSOR_V,
    },
];

/// The platform's parameters, each declared once: a field of [`Platform`] and its FMU
/// variable, a row of the variable table (see `parameter_struct!` in [`super::plant`]).
macro_rules! parameters {
    ($then:ident $(, $arg:tt)*) => {
        $then! { $($arg,)* {
            /// Platform parameters (SI units), defaults from the paper's §IV.
            Platform
        } [
            /// Platform mass M1 [kg].
            mass: PlatformM = positive("platform.M", "kg", 15.0, "Platform mass M1 (plant 1)") as Mass;
            /// Linear support stiffness k1l [N/m].
            k_lin: PlatformKLin = non_negative("platform.k_lin", "N/m", 5000.0, "Linear support stiffness k1l of the platform (plant 1)") as Stiffness;
            /// Cubic support stiffness k1n [N/m³].
            k_cubic: PlatformKCubic = non_negative("platform.k_cubic", "N/m3", 1e5, "Cubic support stiffness k1n of the platform (plant 1)") as Stiffness;
            /// Support damping c1 [N·s/m].
            c: PlatformC = non_negative("platform.c", "N.s/m", 2.0, "Support damping c1 of the platform (plant 1)") as Damping;
        ] }
    };
}
pub(crate) use parameters;

parameters!(parameter_struct);

impl Plant for Platform {
    fn name(&self) -> &'static str {
        "2-DOF platform (paper §III–IV)"
    }

    fn dofs(&self) -> &'static [Dof] {
        &DOFS
    }

    fn derivatives<T: DualNum<Primitive = f64> + Copy>(
        &self,
        sensor: &Sensor,
        feedback: &Feedback,
        x: &State<T>,
        f: &Forcing<T>,
    ) -> State<T> {
        let rel = x[BODY_X] - f.z;
        let sf = sensor.forces(x[SENSOR_X], x[SENSOR_V], x[BODY_X], x[BODY_V]);
        let g = feedback.force(x, f);
        let support =
            rel * self.k_lin + rel * rel * rel * self.k_cubic + (x[BODY_V] - f.zdot) * self.c;
        let a_body = (sf.on_frame - support - g) / self.mass;
        let a_sensor = (sf.inertial_damping - sf.on_frame) / sensor.mass;
        let mut d = [T::from(0.0); 6];
        d[BODY_X] = x[BODY_V];
        d[BODY_V] = a_body;
        d[SENSOR_X] = x[SENSOR_V];
        d[SENSOR_V] = a_sensor;
        d
    }

    fn jacobian(
        &self,
        sensor: &Sensor,
        feedback: &Feedback,
        x: &State<f64>,
        f: &Forcing<f64>,
    ) -> Jacobian {
        // The gradients of the forces `derivatives` combines, combined the same way.
        let rel = x[BODY_X] - f.z;
        let mut support = [0.0; N_STATES];
        support[BODY_X] = self.k_lin + 3.0 * self.k_cubic * rel * rel;
        support[BODY_V] = self.c;
        let sf = sensor.gradients(x);
        let g = feedback.gradient();
        let mut j = [[0.0; N_STATES]; N_STATES];
        j[BODY_X][BODY_V] = 1.0;
        j[SENSOR_X][SENSOR_V] = 1.0;
        for c in 0..N_STATES {
            j[BODY_V][c] = (sf.on_frame[c] - support[c] - g[c]) / self.mass;
            j[SENSOR_V][c] = (sf.inertial_damping[c] - sf.on_frame[c]) / sensor.mass;
        }
        j
    }

    fn frame<T: DualNum<Primitive = f64> + Copy>(
        &self,
        x: &State<T>,
        f: &Forcing<T>,
    ) -> FrameOutputs<T> {
        FrameOutputs {
            wheel_x: f.z,
            suspension_travel: x[BODY_X] - f.z,
            tyre_deflection: T::from(0.0),
        }
    }

    fn energy(&self, x: &State<f64>, z: f64) -> f64 {
        let r = x[BODY_X] - z;
        0.5 * self.mass * x[BODY_V].powi(2)
            + 0.5 * self.k_lin * r * r
            + 0.25 * self.k_cubic * r.powi(4)
    }

    /// The support (its linear stiffness), carrying the platform. Its deflection is not a
    /// tyre's: the frame outputs report no tyre deflection, so no tyre load.
    fn road_contact(&self) -> RoadContact {
        RoadContact {
            stiffness: self.k_lin,
            damping: self.c,
            carried_mass: self.mass,
        }
    }

    fn closed_forms(&self, sensor: &Sensor) -> Vec<ClosedForm> {
        let [o1, o2] = self.coupled_resonances(sensor.mass, sensor.spring.beta().max(0.0));
        let rad = |quantity, value, note| ClosedForm {
            quantity,
            value,
            unit: "rad/s",
            note,
        };
        vec![
            rad(
                "corrected eq 15: Ω1",
                o1,
                "M1·M2·Ω⁴ − (k1l·M2 + β(M1+M2))·Ω² + k1l·β = 0 (α = 0, β clipped at 0)",
            ),
            rad("corrected eq 15: Ω2", o2, ""),
            rad(
                "platform alone",
                (self.k_lin / self.mass).sqrt(),
                "√(k1l/M1)",
            ),
        ]
    }
}

impl Platform {
    /// Undamped coupled resonances [rad/s] of the linearised platform with sensor stiffness
    /// `beta` [N/m], from `M1·M2·Ω⁴ − (k_lin·M2 + β·(M1+M2))·Ω² + k_lin·β = 0` (the corrected
    /// eq 15 of the paper; `model.md` §4). Returned ascending; for β = 0 the first is 0.
    pub fn coupled_resonances(&self, sensor_mass: f64, beta: f64) -> [f64; 2] {
        let (m1, m2, k) = (self.mass, sensor_mass, self.k_lin);
        // Ω⁴ − (k/M1 + β/M1 + β/M2)·Ω² + (k/M1)·(β/M2) = 0, per unit mass so that no product
        // of masses or stiffnesses can overflow.
        let [lo, hi] =
            super::plant::symmetric_pair_roots(k / m1 + beta / m1 + beta / m2, k / m1, beta / m2);
        [lo.max(0.0).sqrt(), hi.sqrt()]
    }
}
