//! What a host plant is: its degrees of freedom (with names and roles), its equations of
//! motion, the outputs that depend on its frame (wheel, suspension travel, tyre deflection) and
//! the energy of its own masses and springs. Each plant implements [`Plant`] once, in its own
//! file ([`crate::platform`], [`crate::quarter_car`]), and declares its parameters there: a
//! `parameters!` macro whose rows are at once the plant struct's fields (made by
//! `parameter_struct!`) and the variable table's rows (spliced in by [`crate::variables`]).
//! The crate root's `plants!` is the one place that lists the plants.

use super::sensor::{Feedback, Sensor};
use super::state::{Forcing, Jacobian, State};
use num_dual::DualNum;

/// The plant struct of a plant's `parameters!` rows: one `f64` field per row, with the row's
/// documentation. A row reads
/// `/// doc` `field: VarId = constructor("fmu.name", unit, start, description) as Role;`,
/// where the constructor is one of the variable table's fixed Real parameters (`positive`,
/// `non_negative`, `any`, `bounded`, `unitless`, with their own arguments after the id) and
/// `as Mass` / `as Stiffness` / `as Damping` says what the parameter is ([`ParameterRole`]:
/// mark every one: an absurd acceleration names the smallest mass or the largest stiffness, and
/// the model's energy test removes the dampers). The struct
/// derives `Clone, Copy, Debug, PartialEq` and has no other fields.
macro_rules! parameter_struct {
    ({ $(#[$attr:meta])* $name:ident } [$(
        $(#[$doc:meta])* $field:ident: $id:ident = $ctor:ident($($arg:tt)*) $(as $role:ident)?;
    )*]) => {
        $(#[$attr])*
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub struct $name {
            $($(#[$doc])* pub $field: f64,)*
        }
    };
}
pub(crate) use parameter_struct;

/// What a plant parameter is: the check of an absurd acceleration names the smallest mass or
/// the largest stiffness relative to its default, and the model's tests remove the dampers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParameterRole {
    /// A mass.
    Mass,
    /// A stiffness.
    Stiffness,
    /// A damping coefficient.
    Damping,
}

/// What a degree of freedom is in the host/sensor system.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DofRole {
    /// The wheel (unsprung mass) of the quarter car.
    Wheel,
    /// The body the sensor measures: the car body or the platform.
    Body,
    /// The sensor's seismic mass.
    Sensor,
}

/// A degree of freedom: its role, its name and its displacement and velocity slots in
/// [`State`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dof {
    /// Role.
    pub role: DofRole,
    /// Name for reports, e.g. `"wheel"`.
    pub name: &'static str,
    /// Index of the absolute displacement [m] in the state vector.
    pub x: usize,
    /// Index of the absolute velocity [m/s] in the state vector.
    pub v: usize,
}

/// The outputs whose definition depends on the plant's frame.
#[derive(Clone, Copy, Debug)]
pub struct FrameOutputs<T> {
    /// Wheel displacement [m] (the base displacement z for the platform).
    pub wheel_x: T,
    /// Suspension travel [m]: body relative to what supports it.
    pub suspension_travel: T,
    /// Tyre deflection `x_wheel − z` [m] (0 for the platform).
    pub tyre_deflection: T,
}

/// A closed-form design quantity of a plant, for comparison with the model's linearisation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClosedForm {
    /// What it is, e.g. `"wheel hop (no sensor)"`.
    pub quantity: &'static str,
    /// Its value.
    pub value: f64,
    /// Its unit, e.g. `"rad/s"`.
    pub unit: &'static str,
    /// The formula or the assumptions behind it (may be empty).
    pub note: &'static str,
}

/// A host plant carrying the QZS sensor. Generic over dual numbers so that exact derivatives
/// (output rates, Jacobians, linearisations) come from the same code.
pub trait Plant {
    /// What the plant is, for reports, e.g. `"quarter car (paper §VI)"`.
    fn name(&self) -> &'static str;

    /// The degrees of freedom the plant uses, host first, sensor last. State entries outside
    /// them stay zero.
    fn dofs(&self) -> &'static [Dof];

    /// State derivative for state `x`, sensor `sensor`, the sensor-feedback controller
    /// `feedback` (+g on the wheel or base, −g on the body) and forcing `f`.
    fn derivatives<T: DualNum<Primitive = f64> + Copy>(
        &self,
        sensor: &Sensor,
        feedback: &Feedback,
        x: &State<T>,
        f: &Forcing<T>,
    ) -> State<T>;

    /// The Jacobian `∂ẋ/∂x` of [`Plant::derivatives`] at `x` under `f`, written out (the
    /// Floquet multipliers evaluate it at every stage of every step; a test holds it to the
    /// dual numbers of `derivatives`).
    fn jacobian(
        &self,
        sensor: &Sensor,
        feedback: &Feedback,
        x: &State<f64>,
        f: &Forcing<f64>,
    ) -> Jacobian;

    /// Wheel displacement, suspension travel and tyre deflection at state `x` under `f`.
    fn frame<T: DualNum<Primitive = f64> + Copy>(
        &self,
        x: &State<T>,
        f: &Forcing<T>,
    ) -> FrameOutputs<T>;

    /// Kinetic and potential energy [J] of the plant's own masses and springs (the sensor's
    /// not included), the road held at `z` [m].
    fn energy(&self, x: &State<f64>, z: f64) -> f64;

    /// The plant's closed-form design quantities with sensor `sensor` (the paper's formulas),
    /// which `qzs design` lists beside the natural frequencies of the linearised model.
    fn closed_forms(&self, sensor: &Sensor) -> Vec<ClosedForm>;

    /// The element that carries the plant on the road (see [`RoadContact`]).
    fn road_contact(&self) -> RoadContact;
}

/// The element between the road and the plant — the quarter car's tyre, the platform's
/// support — as the tuner's tyre-load limit and the size of its identifying force read it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoadContact {
    /// Its linear stiffness [N/m].
    pub stiffness: f64,
    /// Its damping [N·s/m].
    pub damping: f64,
    /// The plant's mass it carries statically, the sensor's not included [kg].
    pub carried_mass: f64,
}

/// Roots `λ_lo ≤ λ_hi` of `λ² − sum·λ + p1·p2 = 0` with real roots (a symmetric stiffness
/// matrix per unit mass), without cancellation or intermediate overflow:
/// `λ_hi = (sum/2)·(1 + √(1 − (p1/(sum/2))·(p2/(sum/2))))` (the radicand clipped at 0, a
/// double root) and `λ_lo = p1·(p2/λ_hi)`.
pub fn symmetric_pair_roots(sum: f64, p1: f64, p2: f64) -> [f64; 2] {
    let half = 0.5 * sum;
    if half <= 0.0 {
        return [0.0, 0.0];
    }
    let hi = half * (1.0 + (1.0 - (p1 / half) * (p2 / half)).max(0.0).sqrt());
    [p1 * (p2 / hi), hi]
}
