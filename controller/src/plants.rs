//! The FMU's plants as harmonic-balance oscillators: the same model code the FMU runs
//! (`qzs_fmu::model`), driven by the harmonic road `z = z0·cos ωt`, plus the closed-form
//! frequency response of the linearised model and the outputs as harmonic coefficients.

use crate::hb::continuation::Family;
use crate::hb::{HarmonicBalance, HbError, HbSolution, Oscillator};
use nalgebra::{Complex, DMatrix, DVector};
use num_dual::{Dual64, DualNum};
use qzs_fmu::model::state::{Forcing, BODY_V, BODY_X, SENSOR_V, SENSOR_X, WHEEL_V, WHEEL_X};
use qzs_fmu::model::{Parameters, PlantKind};

/// A plant under the harmonic road `z0·cos ωt` (ω is given per evaluation).
#[derive(Clone, Debug, PartialEq)]
pub struct PlantSystem {
    /// Model parameters (the road source in them is ignored).
    pub params: Parameters,
    /// Road amplitude z0 [m].
    pub z0: f64,
}

/// State-vector slots of each dof: platform `[body, sensor]`, quarter car `[wheel, body, sensor]`.
fn slots(kind: PlantKind) -> &'static [(usize, usize)] {
    match kind {
        PlantKind::Platform => &[(BODY_X, BODY_V), (SENSOR_X, SENSOR_V)],
        PlantKind::QuarterCar => &[(WHEEL_X, WHEEL_V), (BODY_X, BODY_V), (SENSOR_X, SENSOR_V)],
    }
}

impl PlantSystem {
    /// Index of the body (platform) dof.
    pub fn body(&self) -> usize {
        match self.params.plant {
            PlantKind::Platform => 0,
            PlantKind::QuarterCar => 1,
        }
    }

    /// Index of the sensor dof.
    pub fn sensor(&self) -> usize {
        self.body() + 1
    }

    fn accelerations_with<T: DualNum<Primitive = f64> + Copy>(
        &self,
        x: &[T],
        v: &[T],
        forcing: &Forcing<T>,
        out: &mut [T],
    ) {
        let mut state = [T::from(0.0); 6];
        for (d, &(ix, iv)) in slots(self.params.plant).iter().enumerate() {
            state[ix] = x[d];
            state[iv] = v[d];
        }
        let p = &self.params;
        let deriv = match p.plant {
            PlantKind::Platform => p.platform.derivatives(&p.sensor, p.alpha, &state, forcing),
            PlantKind::QuarterCar => p
                .quarter_car
                .derivatives(&p.sensor, p.alpha, &state, forcing),
        };
        for (d, &(_, iv)) in slots(p.plant).iter().enumerate() {
            out[d] = deriv[iv];
        }
    }

    /// Closed-form steady state of the model linearised at rest (spring stiffness β):
    /// complex amplitudes `X` of every dof, `x(t) = Re(X·e^{iωt})`, for `z = z0·cos ωt`.
    pub fn linear_response(&self, omega: f64) -> DVector<Complex<f64>> {
        let n = self.dofs();
        let zero = Dual64::from(0.0);
        // Columns of ∂a/∂[x, v, z, ż] at rest, by dual numbers.
        let column = |seed: usize| {
            let x: Vec<Dual64> = (0..n)
                .map(|d| {
                    if seed == d {
                        Dual64::new(0.0, 1.0)
                    } else {
                        zero
                    }
                })
                .collect();
            let v: Vec<Dual64> = (0..n)
                .map(|d| {
                    if seed == n + d {
                        Dual64::new(0.0, 1.0)
                    } else {
                        zero
                    }
                })
                .collect();
            let f = Forcing {
                z: if seed == 2 * n {
                    Dual64::new(0.0, 1.0)
                } else {
                    zero
                },
                zdot: if seed == 2 * n + 1 {
                    Dual64::new(0.0, 1.0)
                } else {
                    zero
                },
                f_ext: zero,
            };
            let mut out = vec![zero; n];
            self.accelerations_with(&x, &v, &f, &mut out);
            out.iter().map(|o| o.eps).collect::<Vec<f64>>()
        };
        let cols: Vec<Vec<f64>> = (0..2 * n + 2).map(column).collect();
        let a = DMatrix::from_fn(n, n, |i, j| {
            Complex::new(
                -omega * omega * if i == j { 1.0 } else { 0.0 } - cols[j][i],
                -omega * cols[n + j][i],
            )
        });
        let b = DVector::from_fn(n, |i, _| {
            Complex::new(cols[2 * n][i], omega * cols[2 * n + 1][i]) * self.z0
        });
        a.lu()
            .solve(&b)
            .unwrap_or_else(|| DVector::from_element(n, Complex::new(f64::NAN, f64::NAN)))
    }

    /// Harmonic-balance coefficients of the linear response (first harmonic only).
    pub fn linear_guess(&self, hb: &HarmonicBalance, omega: f64) -> DVector<f64> {
        let m = hb.per_dof();
        let x = self.linear_response(omega);
        let mut c = DVector::zeros(self.dofs() * m);
        for d in 0..self.dofs() {
            c[d * m + 1] = x[d].re;
            c[d * m + 2] = -x[d].im;
        }
        c
    }

    /// Integrates the model (the FMU's integrator, tolerances 1e-10) from `x0, v0` at `t = 0`
    /// under the road at `omega` for up to `max_periods` periods and, if the motion settles on a
    /// periodic orbit of the excitation period (two successive periods agree to 1e-7), returns
    /// its harmonic-balance coefficients (64 samples of one period, H harmonics), polished by
    /// Newton. `None` when the motion does not become periodic at that period (quasi-periodic,
    /// chaotic or subharmonic).
    pub fn settle(
        &self,
        hb: &HarmonicBalance,
        omega: f64,
        x0: &[f64],
        v0: &[f64],
        max_periods: usize,
    ) -> Option<HbSolution> {
        use qzs_fmu::model::excitation::CosineSum;
        use qzs_fmu::model::integrator::Tolerances;
        use qzs_fmu::model::{RoadSource, Simulation};
        let mut p = self.params.clone();
        p.road = RoadSource::Cosines(CosineSum::harmonic(self.z0, omega));
        p.tolerances = Tolerances {
            rtol: 1e-10,
            atol: 1e-13,
        };
        let mut state = [0.0; 6];
        for (d, &(ix, iv)) in slots(p.plant).iter().enumerate() {
            state[ix] = x0[d];
            state[iv] = v0[d];
        }
        p.initial_state = state;
        let mut sim = Simulation::new(p, 0.0);
        let period = 2.0 * std::f64::consts::PI / omega;
        let n = 64;
        let mut prev = sim.state;
        for k in 1..=max_periods {
            sim.advance_to(k as f64 * period).ok()?;
            let scale = sim.state.iter().fold(1e-12f64, |m, v| m.max(v.abs()));
            let diff = sim
                .state
                .iter()
                .zip(&prev)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            prev = sim.state;
            if diff <= 1e-7 * scale {
                // Sample one period and project onto the harmonics.
                let dofs = self.dofs();
                let m = hb.per_dof();
                let mut coeffs = DVector::zeros(dofs * m);
                let t0 = k as f64 * period;
                for j in 0..n {
                    let tj = t0 + j as f64 * period / n as f64;
                    sim.advance_to(tj).ok()?;
                    let th = 2.0 * std::f64::consts::PI * j as f64 / n as f64;
                    for (d, &(ix, _)) in slots(self.params.plant).iter().enumerate() {
                        let x = sim.state[ix];
                        coeffs[d * m] += x / n as f64;
                        for h in 1..=hb.harmonics {
                            let (sn, cs) = (h as f64 * th).sin_cos();
                            coeffs[d * m + 2 * h - 1] += 2.0 * x * cs / n as f64;
                            coeffs[d * m + 2 * h] += 2.0 * x * sn / n as f64;
                        }
                    }
                }
                let (c, _) = hb.solve(self, &coeffs, omega).ok()?;
                return Some(HbSolution {
                    omega,
                    param: omega,
                    coeffs: c,
                    harmonics: hb.harmonics,
                });
            }
        }
        None
    }

    /// Solves the harmonic balance at `omega`, from the linear response; where Newton fails
    /// from there, by continuation in z0 from a thousandth of it.
    pub fn solve(&self, hb: &HarmonicBalance, omega: f64) -> Result<HbSolution, HbError> {
        let guess = self.linear_guess(hb, omega);
        let coeffs = match hb.solve(self, &guess, omega) {
            Ok((c, _)) => c,
            Err(_) => {
                let family = PlantFamily {
                    base: self.clone(),
                    omega,
                    param: Param::Z0,
                };
                let small = PlantSystem {
                    z0: self.z0 * 1e-3,
                    ..self.clone()
                };
                let branch = crate::hb::continuation::continue_branch(
                    hb,
                    &family,
                    &small.linear_guess(hb, omega),
                    crate::hb::continuation::Settings::new(small.z0, self.z0),
                )?;
                let last = branch.points.last().expect("a branch has its start point");
                hb.solve(self, &last.solution.coeffs, omega)?.0
            }
        };
        Ok(HbSolution {
            omega,
            param: omega,
            coeffs,
            harmonics: hb.harmonics,
        })
    }
}

impl Oscillator for PlantSystem {
    fn dofs(&self) -> usize {
        slots(self.params.plant).len()
    }

    fn accelerations<T: DualNum<Primitive = f64> + Copy>(
        &self,
        x: &[T],
        v: &[T],
        t: f64,
        omega: f64,
        out: &mut [T],
    ) {
        let (s, c) = (omega * t).sin_cos();
        let f = Forcing {
            z: T::from(self.z0 * c),
            zdot: T::from(-self.z0 * omega * s),
            f_ext: T::from(0.0),
        };
        self.accelerations_with(x, v, &f, out);
    }
}

/// Parameters harmonic balance can be continued in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Param {
    /// Road frequency ω [rad/s].
    Omega,
    /// Road amplitude z0 [m].
    Z0,
    /// Sensor pre-compression λ0 [m].
    Lambda0,
    /// Feedback gain α [N/m].
    Alpha,
}

impl Param {
    /// Parses `omega`, `z0`, `lambda0` or `alpha`.
    pub fn parse(s: &str) -> Option<Param> {
        Some(match s {
            "omega" => Param::Omega,
            "z0" => Param::Z0,
            "lambda0" => Param::Lambda0,
            "alpha" => Param::Alpha,
            _ => return None,
        })
    }

    /// Name and unit for tables.
    pub fn label(self) -> &'static str {
        match self {
            Param::Omega => "omega [rad/s]",
            Param::Z0 => "z0 [m]",
            Param::Lambda0 => "lambda0 [m]",
            Param::Alpha => "alpha [N/m]",
        }
    }
}

/// A plant with one parameter varied.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantFamily {
    /// The plant at its base parameters.
    pub base: PlantSystem,
    /// Road frequency when ω is not the varied parameter [rad/s].
    pub omega: f64,
    /// The varied parameter.
    pub param: Param,
}

impl Family for PlantFamily {
    type Sys = PlantSystem;
    fn system(&self, value: f64) -> PlantSystem {
        let mut s = self.base.clone();
        match self.param {
            Param::Omega => {}
            Param::Z0 => s.z0 = value,
            Param::Lambda0 => s.params.sensor.spring.lambda0 = value,
            Param::Alpha => s.params.alpha = value,
        }
        s
    }
    fn omega(&self, value: f64) -> f64 {
        if self.param == Param::Omega {
            value
        } else {
            self.omega
        }
    }
}

/// Outputs that harmonic balance reports, by their FMU names.
pub const HB_OUTPUTS: [&str; 10] = [
    "body.x",
    "sensor.u",
    "sensor.x",
    "sensor.error",
    "wheel.x",
    "suspension.travel",
    "tyre.deflection",
    "actuator.g",
    "body.a",
    "road.z",
];

/// Harmonic coefficients `[c0, a1, b1, …]` of output `name` of `sys` in solution `sol`.
pub fn output_coeffs(sys: &PlantSystem, sol: &HbSolution, name: &str) -> Option<Vec<f64>> {
    let m = 2 * sol.harmonics + 1;
    let body = sol.dof(sys.body()).to_vec();
    let sensor = sol.dof(sys.sensor()).to_vec();
    let mut road = vec![0.0; m];
    road[1] = sys.z0;
    let wheel = if sys.params.plant == PlantKind::QuarterCar {
        sol.dof(0).to_vec()
    } else {
        road.clone()
    };
    let lin = |terms: &[(f64, &Vec<f64>)]| {
        (0..m)
            .map(|i| terms.iter().map(|(c, v)| c * v[i]).sum())
            .collect::<Vec<f64>>()
    };
    Some(match name {
        "body.x" => body,
        "sensor.x" => sensor,
        "sensor.u" => lin(&[(1.0, &sensor), (-1.0, &body)]),
        "sensor.x_est" => lin(&[(-1.0, &sensor), (1.0, &body)]),
        "sensor.error" => lin(&[(-1.0, &sensor)]),
        "wheel.x" => wheel,
        "suspension.travel" => lin(&[(1.0, &body), (-1.0, &wheel)]),
        "tyre.deflection" if sys.params.plant == PlantKind::QuarterCar => {
            lin(&[(1.0, &wheel), (-1.0, &road)])
        }
        "tyre.deflection" => vec![0.0; m],
        "actuator.g" => lin(&[(sys.params.alpha, &body), (-sys.params.alpha, &sensor)]),
        "body.a" => {
            let mut a = vec![0.0; m];
            for k in 1..=sol.harmonics {
                let w2 = (k as f64 * sol.omega).powi(2);
                a[2 * k - 1] = -w2 * body[2 * k - 1];
                a[2 * k] = -w2 * body[2 * k];
            }
            a
        }
        "road.z" => road,
        _ => return None,
    })
}
