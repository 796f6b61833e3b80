//! The plants there are, generated from the one list in the crate root (`plants!`):
//! [`Host`] holds the plant a parameter set names with its own parameters, [`PlantKind`] names
//! it by its FMU code, and `with_plant!` dispatches a [`Plant`] call to it. Nothing here
//! changes when a plant is added.

use super::plant::{ClosedForm, Dof, DofRole, FrameOutputs, Plant, RoadContact};
use super::sensor::{Feedback, Sensor};
use super::state::{Forcing, Jacobian, State};
use num_dual::DualNum;

/// [`PlantKind`] and [`Host`] from the list of plants.
macro_rules! host_types {
    ([$($module:ident::$plant:ident = $code:literal, $item:literal, $description:literal, $rows:ident;)*]) => {
        /// Which host plant carries the sensor.
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        pub enum PlantKind {
            $(#[doc = $description] $plant,)*
        }

        impl PlantKind {
            /// Every plant, in the order of their codes.
            pub const ALL: [PlantKind; [$($code),*].len()] = [$(PlantKind::$plant),*];

            /// The items of the FMU's `plant` enumeration: name and description, by code.
            pub const ITEMS: [(&'static str, &'static str); [$($code),*].len()] =
                [$(($item, $description)),*];

            /// The FMU's `plant` code.
            pub const fn code(self) -> i32 {
                match self {
                    $(PlantKind::$plant => $code,)*
                }
            }

            /// The plant's section of the FMU's documentation page (its equations), from its
            /// file.
            pub fn doc_html(self) -> &'static str {
                match self {
                    $(PlantKind::$plant => super::$module::DOC_HTML,)*
                }
            }
        }

        /// The plant a parameter set names, with its own parameters (and only its own).
        #[derive(Clone, Debug, PartialEq)]
        pub enum Host {
            $(#[doc = $description] $plant(super::$module::$plant),)*
        }

        impl Host {
            /// Which plant this is.
            pub fn kind(&self) -> PlantKind {
                match self {
                    $(Host::$plant(_) => PlantKind::$plant,)*
                }
            }
        }
    };
}

plants!(host_types);

// The `plant` enumeration is positional (its items are numbered from 1 in list order): the
// codes in `plants!` must be 1, 2, 3, … in that order.
const _: () = {
    let mut i = 0;
    while i < PlantKind::ALL.len() {
        assert!(
            PlantKind::ALL[i].code() == i as i32 + 1,
            "the plant codes in plants! must be 1, 2, 3, … in list order"
        );
        i += 1;
    }
};

/// The description of the FMU's `plant` parameter: each plant's code and description.
macro_rules! plant_description {
    ([$first_module:ident::$first:ident = $first_code:literal, $first_item:literal, $first_description:literal, $first_rows:ident;
      $($module:ident::$plant:ident = $code:literal, $item:literal, $description:literal, $rows:ident;)*]) => {
        concat!("Host plant: ", $first_code, " = ", $first_description $(, ", ", $code, " = ", $description)*)
    };
}

impl PlantKind {
    /// The description of the FMU's `plant` parameter, e.g. `Host plant: 1 = …, 2 = …`.
    pub const DESCRIPTION: &'static str = plants!(plant_description);

    /// The plant selected by the FMU's `plant` code.
    pub fn from_code(code: i32) -> Option<Self> {
        PlantKind::ALL.into_iter().find(|k| k.code() == code)
    }
}

/// Calls `$body` with `$p` bound to the plant inside `$host` (a [`Host`]).
macro_rules! with_plant {
    ($host:expr, $p:ident => $body:expr) => {
        plants!(plant_match, ($host), $p, ($body))
    };
}

/// The `match` of `with_plant!` over the list of plants.
macro_rules! plant_match {
    (($host:expr), $p:ident, ($body:expr), [$($module:ident::$plant:ident = $code:literal, $item:literal, $description:literal, $rows:ident;)*]) => {
        match $host {
            $(Host::$plant($p) => $body,)*
        }
    };
}

impl Host {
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

    fn jacobian(
        &self,
        sensor: &Sensor,
        feedback: &Feedback,
        x: &State<f64>,
        f: &Forcing<f64>,
    ) -> Jacobian {
        with_plant!(self, p => p.jacobian(sensor, feedback, x, f))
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
