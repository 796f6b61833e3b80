//! Plant 2, "quarter car": wheel, body and QZS sensor with sensor feedback (paper §VI,
//! eqs 17–19; `docs/model.md`).
//!
//! ```text
//! m1·ẍ1 = −K1(x1−z) − C1(ẋ1−ż) − K2(x1−x2) − C2(ẋ1−ẋ2) + g
//! m2·ẍ2 = −K2(x2−x1) − C2(ẋ2−ẋ1) + f(u) + c_rel·u̇ − g
//! m3·ẍ3 = −f(u) − c_rel·u̇ − c_abs·ẋ3
//! u = x3 − x2,   g = α·(x2 − x3) + δ·(ẋ2 − ẋ3) + f_ext
//! ```
//! Wheel `x1`, body `x2`, sensor `x3`, road `z`. The sign convention of α is that of eqs 17–19
//! (the paper's eqs 20–22 print the opposite sign): positive α pushes the body back toward its
//! inertial position. The spring law `f` is exact or Taylor (the paper prints Taylor, eq 18–19).

use super::plant::{parameter_struct, ClosedForm, Dof, DofRole, FrameOutputs, Plant, RoadContact};
use super::sensor::{Feedback, Sensor};
use super::state::{
    Forcing, Jacobian, State, BODY_V, BODY_X, N_STATES, SENSOR_V, SENSOR_X, WHEEL_V, WHEEL_X,
};
use num_dual::DualNum;

/// This plant's section of the FMU's documentation page: its equations (HTML).
pub const DOC_HTML: &str = r#"<h2>Plant 2: quarter car with sensor feedback (paper §VI)</h2>
<pre>
m1·ẍ1 = −K1(x1−z) − C1(ẋ1−ż) − K2(x1−x2) − C2(ẋ1−ẋ2) + g
m2·ẍ2 = −K2(x2−x1) − C2(ẋ2−ẋ1) + f(u) + c_rel·u̇ − g
m3·ẍ3 = −f(u) − c_rel·u̇ − c_abs·ẋ3          u = x3 − x2
</pre>
"#;

/// The quarter car's degrees of freedom: wheel, body and sensor mass.
const DOFS: [Dof; 3] = [
    Dof {
        role: DofRole::Wheel,
        name: "wheel",
        x: WHEEL_X,
        v: WHEEL_V,
    },
    Dof {
        role: DofRole::Body,
        name: "body",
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

/// The quarter car's parameters, each declared once: a field of [`QuarterCar`] and its FMU
/// variable, a row of the variable table (see `parameter_struct!` in [`super::plant`]).
macro_rules! parameters {
    ($then:ident $(, $arg:tt)*) => {
        $then! { $($arg,)* {
            /// Quarter-car parameters (SI units), defaults from the paper's §VI.
            QuarterCar
        } [
            /// Wheel (unsprung) mass m1 [kg].
            wheel_mass: WheelM = positive("wheel.m", "kg", 100.0, "Wheel (unsprung) mass m1 (plant 2)") as Mass;
            /// Body (sprung) mass m2 [kg].
            body_mass: BodyM = positive("body.m", "kg", 1000.0, "Body (sprung) mass m2 (plant 2)") as Mass;
            /// Tyre stiffness K1 [N/m].
            tyre_k: TyreK = positive("tyre.k", "N/m", 101.1e3, "Tyre stiffness K1 (plant 2)") as Stiffness;
            /// Tyre damping C1 [N·s/m].
            tyre_c: TyreC = non_negative("tyre.c", "N.s/m", 20.0, "Tyre damping C1 (plant 2)") as Damping;
            /// Suspension stiffness K2 [N/m].
            suspension_k: SuspensionK = positive("suspension.k", "N/m", 42.7e3, "Suspension stiffness K2 (plant 2)") as Stiffness;
            /// Suspension damping C2 [N·s/m].
            suspension_c: SuspensionC = non_negative("suspension.c", "N.s/m", 1095.0, "Suspension damping C2 (plant 2)") as Damping;
        ] }
    };
}
pub(crate) use parameters;

parameters!(parameter_struct);

impl Plant for QuarterCar {
    fn name(&self) -> &'static str {
        "quarter car (paper §VI)"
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
        let tyre = (x[WHEEL_X] - f.z) * self.tyre_k + (x[WHEEL_V] - f.zdot) * self.tyre_c;
        let suspension = (x[WHEEL_X] - x[BODY_X]) * self.suspension_k
            + (x[WHEEL_V] - x[BODY_V]) * self.suspension_c;
        let sf = sensor.forces(x[SENSOR_X], x[SENSOR_V], x[BODY_X], x[BODY_V]);
        let g = feedback.force(x, f);
        let a_wheel = (g - tyre - suspension) / self.wheel_mass;
        let a_body = (suspension + sf.on_frame - g) / self.body_mass;
        let a_sensor = (sf.inertial_damping - sf.on_frame) / sensor.mass;
        [
            x[WHEEL_V],
            a_wheel,
            x[BODY_V],
            a_body,
            x[SENSOR_V],
            a_sensor,
        ]
    }

    fn jacobian(
        &self,
        sensor: &Sensor,
        feedback: &Feedback,
        x: &State<f64>,
        _f: &Forcing<f64>,
    ) -> Jacobian {
        // The gradients of the forces `derivatives` combines, combined the same way.
        let mut tyre = [0.0; N_STATES];
        (tyre[WHEEL_X], tyre[WHEEL_V]) = (self.tyre_k, self.tyre_c);
        let mut suspension = [0.0; N_STATES];
        (suspension[WHEEL_X], suspension[WHEEL_V]) = (self.suspension_k, self.suspension_c);
        (suspension[BODY_X], suspension[BODY_V]) = (-self.suspension_k, -self.suspension_c);
        let sf = sensor.gradients(x);
        let g = feedback.gradient();
        let mut j = [[0.0; N_STATES]; N_STATES];
        for (pos, vel) in [(WHEEL_X, WHEEL_V), (BODY_X, BODY_V), (SENSOR_X, SENSOR_V)] {
            j[pos][vel] = 1.0;
        }
        for c in 0..N_STATES {
            j[WHEEL_V][c] = (g[c] - tyre[c] - suspension[c]) / self.wheel_mass;
            j[BODY_V][c] = (suspension[c] + sf.on_frame[c] - g[c]) / self.body_mass;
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
            wheel_x: x[WHEEL_X],
            suspension_travel: x[BODY_X] - x[WHEEL_X],
            tyre_deflection: x[WHEEL_X] - f.z,
        }
    }

    fn energy(&self, x: &State<f64>, z: f64) -> f64 {
        let tyre = x[WHEEL_X] - z;
        let susp = x[WHEEL_X] - x[BODY_X];
        0.5 * self.wheel_mass * x[WHEEL_V].powi(2)
            + 0.5 * self.body_mass * x[BODY_V].powi(2)
            + 0.5 * self.tyre_k * tyre * tyre
            + 0.5 * self.suspension_k * susp * susp
    }

    /// The tyre, carrying the wheel and the body.
    fn road_contact(&self) -> RoadContact {
        RoadContact {
            stiffness: self.tyre_k,
            damping: self.tyre_c,
            carried_mass: self.wheel_mass + self.body_mass,
        }
    }

    fn closed_forms(&self, _sensor: &Sensor) -> Vec<ClosedForm> {
        let [body, hop] = self.natural_frequencies();
        let rad = |quantity, value, note| ClosedForm {
            quantity,
            value,
            unit: "rad/s",
            note,
        };
        vec![
            rad("body mode (no sensor)", body, "passive 2-DOF quarter car"),
            rad("wheel hop (no sensor)", hop, ""),
        ]
    }
}

impl QuarterCar {
    /// Undamped natural frequencies [rad/s] of the passive quarter car without sensor
    /// (wheel-hop and body modes), ascending.
    pub fn natural_frequencies(&self) -> [f64; 2] {
        let (m1, m2, k1, k2) = (
            self.wheel_mass,
            self.body_mass,
            self.tyre_k,
            self.suspension_k,
        );
        // det([k1+k2 − m1Ω², −k2; −k2, k2 − m2Ω²]) = 0, as the eigenvalues of M⁻¹K written
        // per unit mass so that no product of masses or stiffnesses can overflow.
        let (w1, w2, c) = (k1 / m1, k2 / m2, k2 / m1);
        let [lo, hi] = super::plant::symmetric_pair_roots(w1 + c + w2, w1, w2);
        [lo.sqrt(), hi.sqrt()]
    }
}
