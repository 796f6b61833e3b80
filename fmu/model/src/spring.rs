//! The QZS element: one vertical spring `k2` and two pre-compressed horizontal springs `k3`
//! (paper §II–III, eqs 11–12; `docs/model.md`).
//!
//! Convention: `u` is the displacement of the sensor mass relative to its frame [m]. The springs
//! push the sensor mass with `−f(u)` and the frame with `+f(u)`; `f` is odd in `u`.

use num_dual::DualNum;

/// Which restoring-force law the sensor uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ForceLaw {
    /// Exact geometric law, eq 11: `f = k2·u − 2·k3·u·(l0 − s)/s`, `s = √(a² + u²)`.
    Exact,
    /// Cubic Taylor law, eq 12: `f = β·u + γ·u³`.
    Taylor,
}

impl ForceLaw {
    /// The law selected by the FMU's `sensor.force_law` code (1 exact, 2 Taylor).
    pub fn from_code(code: i32) -> Option<Self> {
        match code {
            1 => Some(ForceLaw::Exact),
            2 => Some(ForceLaw::Taylor),
            _ => None,
        }
    }
}

/// Geometry and stiffness of the QZS element (SI units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QzsSpring {
    /// Vertical spring stiffness k2 [N/m].
    pub k2: f64,
    /// Stiffness of each horizontal spring k3 [N/m].
    pub k3: f64,
    /// Free length of the horizontal springs l0 [m].
    pub l0: f64,
    /// Pre-compression of the horizontal springs λ0 [m]; their length at the centre is `l0 − λ0`.
    pub lambda0: f64,
    /// Force law in use.
    pub law: ForceLaw,
}

impl QzsSpring {
    /// Length of a horizontal spring at `u = 0`: `a = l0 − λ0` [m].
    pub fn centre_length(&self) -> f64 {
        self.l0 - self.lambda0
    }

    /// Linear stiffness at the centre, `β = k2 + 2k3 − 2k3·l0/a` [N/m] (eq 12).
    pub fn beta(&self) -> f64 {
        self.k2 + 2.0 * self.k3 - 2.0 * self.k3 * self.l0 / self.centre_length()
    }

    /// Cubic coefficient of the Taylor law, `γ = k3·l0/a³` [N/m³] (eq 12).
    pub fn gamma(&self) -> f64 {
        self.k3 * self.l0 / self.centre_length().powi(3)
    }

    /// Pre-compression that makes β = 0: `λ0* = k2·l0/(k2 + 2k3)` [m].
    pub fn lambda0_star(&self) -> f64 {
        self.k2 * self.l0 / (self.k2 + 2.0 * self.k3)
    }

    /// Restoring force `f(u)` [N] for a relative displacement `u` [m], in any dual number type
    /// (plain `f64` for simulation, dual numbers for exact time derivatives).
    pub fn force<T: DualNum<Primitive = f64> + Copy>(&self, u: T) -> T {
        match self.law {
            ForceLaw::Exact => {
                let a = self.centre_length();
                let s = (u * u + a * a).sqrt();
                // k2·u − 2k3·u·(l0 − s)/s  =  (k2 + 2k3)·u − 2k3·l0·u/s
                u * (self.k2 + 2.0 * self.k3) - u / s * (2.0 * self.k3 * self.l0)
            }
            ForceLaw::Taylor => u * self.beta() + u * u * u * self.gamma(),
        }
    }

    /// Tangent stiffness `df/du` [N/m] at `u` [m].
    pub fn stiffness(&self, u: f64) -> f64 {
        match self.law {
            ForceLaw::Exact => {
                let a = self.centre_length();
                let s = (u * u + a * a).sqrt();
                self.k2 + 2.0 * self.k3 - 2.0 * self.k3 * self.l0 * a * a / (s * s * s)
            }
            ForceLaw::Taylor => self.beta() + 3.0 * self.gamma() * u * u,
        }
    }

    /// Potential energy stored in the element at `u` [J], zero at `u = 0`.
    pub fn energy(&self, u: f64) -> f64 {
        match self.law {
            ForceLaw::Exact => {
                let a = self.centre_length();
                let s = (u * u + a * a).sqrt();
                // V = ½k2u² + k3·[(l0 − s)² − (l0 − a)²] for the two horizontal springs together.
                0.5 * self.k2 * u * u + self.k3 * ((self.l0 - s).powi(2) - (self.l0 - a).powi(2))
            }
            ForceLaw::Taylor => 0.5 * self.beta() * u * u + 0.25 * self.gamma() * u.powi(4),
        }
    }
}

/// Why a sensor stroke is physically questionable for the device.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StrokeProblem {
    /// `|u|` exceeds the horizontal springs' centre length `a = l0 − λ0`: they would turn
    /// beyond 45°, far outside a real QZS mechanism's travel.
    BeyondGeometry {
        /// The stroke [m].
        stroke: f64,
        /// The limit, a fraction of `l0 − λ0` [m].
        limit: f64,
    },
    /// The cubic Taylor law is in use and departs from the exact law by more than 5 % there.
    BeyondTaylor {
        /// The stroke [m].
        stroke: f64,
        /// Relative force error of the Taylor law at that stroke.
        error: f64,
    },
}

/// Relative Taylor-law error above which a stroke is flagged by default.
pub const TAYLOR_TOLERANCE: f64 = 0.05;

/// Where a sensor stroke stops being a motion the device can make: the validity limit that
/// analyses mark points against.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StrokeLimits {
    /// Largest stroke as a fraction of the centre length `a = l0 − λ0` (1: the springs at 45°).
    pub geometry_fraction: f64,
    /// Largest relative force error of the cubic Taylor law against the exact law.
    pub taylor_tolerance: f64,
}

impl Default for StrokeLimits {
    fn default() -> Self {
        StrokeLimits {
            geometry_fraction: 1.0,
            taylor_tolerance: TAYLOR_TOLERANCE,
        }
    }
}

impl std::fmt::Display for StrokeProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StrokeProblem::BeyondGeometry { stroke, limit } => write!(
                f,
                "the sensor stroke |u| = {stroke:.4} m exceeds the geometric validity limit {limit:.4} m (l0 − λ0 = centre length of the horizontal springs, times numerics.validity.geometry_fraction): outside a real QZS mechanism's travel"
            ),
            StrokeProblem::BeyondTaylor { stroke, error } => write!(
                f,
                "the sensor stroke |u| = {stroke:.4} m is beyond the cubic Taylor law's validity (force off the exact law by {:.1} %)",
                error * 100.0
            ),
        }
    }
}

impl QzsSpring {
    /// Whether a stroke of amplitude `stroke` [m] is physically questionable for the device
    /// (the default [`StrokeLimits`]).
    pub fn check_stroke(&self, stroke: f64) -> Option<StrokeProblem> {
        self.check_stroke_within(stroke, &StrokeLimits::default())
    }

    /// Whether a stroke of amplitude `stroke` [m] exceeds `limits`.
    pub fn check_stroke_within(&self, stroke: f64, limits: &StrokeLimits) -> Option<StrokeProblem> {
        let stroke = stroke.abs();
        let limit = self.centre_length() * limits.geometry_fraction;
        if stroke > limit {
            return Some(StrokeProblem::BeyondGeometry { stroke, limit });
        }
        if self.law == ForceLaw::Taylor && stroke > 0.0 {
            let exact = QzsSpring {
                law: ForceLaw::Exact,
                ..*self
            };
            let error = (self.force(stroke) / exact.force(stroke) - 1.0).abs();
            if error > limits.taylor_tolerance {
                return Some(StrokeProblem::BeyondTaylor { stroke, error });
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper(law: ForceLaw, lambda0: f64) -> QzsSpring {
        QzsSpring {
            k2: 300.0,
            k3: 100.0,
            l0: 0.5,
            lambda0,
            law,
        }
    }

    #[test]
    fn qzs_condition_matches_closed_form() {
        let s = paper(ForceLaw::Exact, 0.3);
        assert!((s.lambda0_star() - 0.3).abs() < 1e-15);
        assert!(s.beta().abs() < 1e-12);
        // γ = k3·l0/a³ = 100·0.5/0.2³ = 6250 N/m³
        assert!((s.gamma() - 6250.0).abs() < 1e-9);
        // β for λ0 = 0.25: 300 + 200 − 200·0.5/0.25 = 100 N/m
        assert!((paper(ForceLaw::Exact, 0.25).beta() - 100.0).abs() < 1e-12);
    }

    #[test]
    fn taylor_overestimates_the_exact_force_by_the_known_margins() {
        // At λ0 = 0.3 m the Taylor law overestimates the exact force by 0.2 % at 1 cm, 4.7 % at
        // 5 cm, 18 % at 10 cm and 41 % at 15 cm.
        let exact = paper(ForceLaw::Exact, 0.3);
        let taylor = paper(ForceLaw::Taylor, 0.3);
        for (u, pct) in [(0.01f64, 0.2f64), (0.05, 4.7), (0.1, 18.0), (0.15, 41.0)] {
            let over = (taylor.force(u) / exact.force(u) - 1.0) * 100.0;
            assert!((over - pct).abs() < 0.5, "u={u}: {over} % vs {pct} %");
        }
    }

    #[test]
    fn exact_force_agrees_with_eq_11_as_printed() {
        let s = paper(ForceLaw::Exact, 0.27);
        for u in [-0.2, -0.03, 0.0, 0.004, 0.11] {
            let a: f64 = s.l0 - s.lambda0;
            let sl = (a * a + u * u).sqrt();
            let printed = s.k2 * u - 2.0 * s.k3 * u * (s.l0 - sl) / sl;
            assert!((s.force(u) - printed).abs() < 1e-12 * (1.0 + printed.abs()));
        }
    }

    #[test]
    fn strokes_beyond_the_geometry_or_the_taylor_law_are_flagged() {
        let exact = paper(ForceLaw::Exact, 0.3);
        assert_eq!(exact.check_stroke(0.19), None);
        assert!(matches!(
            exact.check_stroke(-0.25),
            Some(StrokeProblem::BeyondGeometry { limit, .. }) if (limit - 0.2).abs() < 1e-12
        ));
        // Taylor: 4.7 % at 5 cm (accepted), 18 % at 10 cm (flagged).
        let taylor = paper(ForceLaw::Taylor, 0.3);
        assert_eq!(taylor.check_stroke(0.05), None);
        assert!(matches!(
            taylor.check_stroke(0.1),
            Some(StrokeProblem::BeyondTaylor { error, .. }) if (error - 0.184).abs() < 0.01
        ));
    }

    #[test]
    fn stiffness_and_energy_are_consistent_with_force() {
        for law in [ForceLaw::Exact, ForceLaw::Taylor] {
            let s = paper(law, 0.28);
            for u in [-0.12, -0.01, 0.0, 0.02, 0.09] {
                let h = 1e-6;
                let dfdu = (s.force(u + h) - s.force(u - h)) / (2.0 * h);
                assert!((s.stiffness(u) - dfdu).abs() < 1e-5, "{law:?} u={u}");
                let dvdu = (s.energy(u + h) - s.energy(u - h)) / (2.0 * h);
                assert!((s.force(u) - dvdu).abs() < 1e-6, "{law:?} u={u}");
            }
            assert!((s.stiffness(0.0) - s.beta()).abs() < 1e-9);
        }
    }
}
