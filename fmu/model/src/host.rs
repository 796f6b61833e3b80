//! The plants there are: [`Host`] lists each plant of its own file once, [`PlantKind`] names it
//! by its FMU code, and [`with_plant!`] dispatches a [`Plant`] call to the one a parameter set
//! names. A new plant is one variant of each enum here, one arm of the macro, of
//! [`Host::kind`] and of [`PlantKind::code`] and [`PlantKind::doc_html`].

use super::plant::{ClosedForm, Dof, DofRole, FrameOutputs, Plant, RoadContact};
use super::platform::Platform;
use super::quarter_car::QuarterCar;
use super::sensor::{Feedback, Sensor};
use super::state::{Forcing, State};
use num_dual::DualNum;

/// Which host plant carries the sensor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlantKind {
    /// The 2-DOF platform of §III–IV.
    Platform,
    /// The quarter car with sensor feedback of §VI.
    QuarterCar,
}

impl PlantKind {
    /// Every plant, in the order of their codes.
    pub const ALL: [PlantKind; 2] = [PlantKind::Platform, PlantKind::QuarterCar];

    /// The FMU's `plant` code (1 platform, 2 quarter car).
    pub fn code(self) -> i32 {
        match self {
            PlantKind::Platform => 1,
            PlantKind::QuarterCar => 2,
        }
    }

    /// The plant selected by the FMU's `plant` code.
    pub fn from_code(code: i32) -> Option<Self> {
        PlantKind::ALL.into_iter().find(|k| k.code() == code)
    }

    /// The plant's section of the FMU's documentation page (its equations), from its file.
    pub fn doc_html(self) -> &'static str {
        match self {
            PlantKind::Platform => super::platform::DOC_HTML,
            PlantKind::QuarterCar => super::quarter_car::DOC_HTML,
        }
    }
}

/// The plant a parameter set names, with its own parameters (and only its own).
#[derive(Clone, Debug, PartialEq)]
pub enum Host {
    /// The 2-DOF platform of §III–IV.
    Platform(Platform),
    /// The quarter car of §VI.
    QuarterCar(QuarterCar),
}

/// Calls `$body` with `$p` bound to the plant inside `$host`.
macro_rules! with_plant {
    ($host:expr, $p:ident => $body:expr) => {
        match $host {
            Host::Platform($p) => $body,
            Host::QuarterCar($p) => $body,
        }
    };
}

impl Host {
    /// Which plant this is.
    pub fn kind(&self) -> PlantKind {
        match self {
            Host::Platform(_) => PlantKind::Platform,
            Host::QuarterCar(_) => PlantKind::QuarterCar,
        }
    }

    /// The degree of freedom with role `role`, if the plant has one.
    pub fn dof(&self, role: DofRole) -> Option<Dof> {
        self.dofs().iter().copied().find(|d| d.role == role)
    }

    /// `x` with every entry outside the plant's degrees of freedom set to zero.
    pub fn restrict(&self, x: &State<f64>) -> State<f64> {
        let mut out = [0.0; super::state::N_STATES];
        for d in self.dofs() {
            out[d.x] = x[d.x];
            out[d.v] = x[d.v];
        }
        out
    }
}

impl Plant for Host {
    fn name(&self) -> &'static str {
        with_plant!(self, p => p.name())
    }

    fn dofs(&self) -> &'static [Dof] {
        with_plant!(self, p => p.dofs())
    }

    fn derivatives<T: DualNum<Primitive = f64> + Copy>(
        &self,
        sensor: &Sensor,
        feedback: &Feedback,
        x: &State<T>,
        f: &Forcing<T>,
    ) -> State<T> {
        with_plant!(self, p => p.derivatives(sensor, feedback, x, f))
    }

    fn frame<T: DualNum<Primitive = f64> + Copy>(
        &self,
        x: &State<T>,
        f: &Forcing<T>,
    ) -> FrameOutputs<T> {
        with_plant!(self, p => p.frame(x, f))
    }

    fn energy(&self, x: &State<f64>, z: f64) -> f64 {
        with_plant!(self, p => p.energy(x, z))
    }

    fn closed_forms(&self, sensor: &Sensor) -> Vec<ClosedForm> {
        with_plant!(self, p => p.closed_forms(sensor))
    }

    fn road_contact(&self) -> RoadContact {
        with_plant!(self, p => p.road_contact())
    }
}
