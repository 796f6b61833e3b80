//! The FMU's plants as harmonic-balance oscillators: the same model code the FMU runs
//! (`qzs_model`, through its [`Plant`] trait) under one [`HarmonicRoad`]; the model
//! linearised at rest by dual numbers; and every FMU output as harmonic coefficients, from the
//! FMU's own output function evaluated at the time samples of a solution.

use nalgebra::{Complex, DMatrix, DVector};
use num_dual::{Dual64, DualNum};
use qzs_hb::continuation::Family;
use qzs_hb::{HarmonicBalance, HbError, HbSolution, Oscillator};
use qzs_model::excitation::HarmonicRoad;
use qzs_model::integrator::Tolerances;
use qzs_model::plant::{Dof, DofRole, Plant};
use qzs_model::state::{Forcing, State, N_STATES};
use qzs_model::variables::{self, Causality, Var};
use qzs_model::{Parameters, RoadSource, Simulation};
use std::f64::consts::PI;

/// A plant under the harmonic road `z = z0·cos ωt` and, optionally, an added actuator force
/// `f_ext = f0·cos ωt` at the same frequency (for identifying the loop at an operating point).
#[derive(Clone, Debug, PartialEq)]
pub struct PlantSystem {
    /// Model parameters (the road source in them is not used: the road is `road`).
    pub params: Parameters,
    /// The harmonic road.
    pub road: HarmonicRoad,
    /// Amplitude f0 [N] of the added actuator force `f0·cos ωt` (0: none).
    pub actuator: f64,
}

/// Half the peak-to-peak of outputs over a measured stretch of a time simulation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Extremes {
    /// Body displacement `body.x` [m].
    pub body: f64,
    /// Actuator force `actuator.g` [N].
    pub force: f64,
    /// Suspension travel `suspension.travel` [m].
    pub travel: f64,
}

/// The model linearised at rest (`x = v = 0`, `z = 0`, the spring's tangent β): accelerations
/// `a = −S·x − D·v + b_z·z + b_ż·ż + b_f·f_ext`, per degree of freedom.
#[derive(Clone, Debug, PartialEq)]
pub struct LinearModel {
    /// `S = −∂a/∂x` (M⁻¹K with feedback) [1/s²].
    pub stiffness: DMatrix<f64>,
    /// `D = −∂a/∂v` (M⁻¹C) [1/s].
    pub damping: DMatrix<f64>,
    /// `∂a/∂z` [1/s²].
    pub road: DVector<f64>,
    /// `∂a/∂ż` [1/s].
    pub road_rate: DVector<f64>,
    /// `∂a/∂f_ext` [1/kg].
    pub force: DVector<f64>,
    /// Every FMU output linearised at rest: row `k` for the `k`-th output of [`hb_outputs`],
    /// columns `[∂/∂x (n), ∂/∂v (n), ∂/∂z, ∂/∂ż, ∂/∂f_ext]` (from the FMU's output function).
    pub outputs: DMatrix<f64>,
}

impl LinearModel {
    /// Complex amplitudes `X` of every dof, `x(t) = Re(X·e^{iωt})`, for the road `z0·cos ωt`
    /// plus the actuator force `f0·cos ωt` [N]; `None` at a resonance of the undamped model.
    pub fn response(&self, omega: f64, z0: f64, f0: f64) -> Option<DVector<Complex<f64>>> {
        let n = self.stiffness.nrows();
        let a = DMatrix::from_fn(n, n, |i, j| {
            let diagonal = if i == j { omega * omega } else { 0.0 };
            Complex::new(
                self.stiffness[(i, j)] - diagonal,
                omega * self.damping[(i, j)],
            )
        });
        let b = DVector::from_fn(n, |i, _| {
            Complex::new(self.road[i], omega * self.road_rate[i]) * z0
                + Complex::new(self.force[i] * f0, 0.0)
        });
        a.lu().solve(&b)
    }

    /// Complex amplitudes of every FMU output (in [`hb_outputs`] order) for the road
    /// `z0·cos ωt` plus the actuator force `f0·cos ωt`, from one solve; `None` at an undamped
    /// resonance.
    pub fn output_responses(
        &self,
        omega: f64,
        z0: f64,
        f0: f64,
    ) -> Option<Vec<(Var, Complex<f64>)>> {
        let x = self.response(omega, z0, f0)?;
        let n = x.len();
        let jw = Complex::new(0.0, omega);
        let value = |k: usize| {
            let row = self.outputs.row(k);
            let state: Complex<f64> = (0..n).map(|d| x[d] * (row[d] + jw * row[n + d])).sum();
            state + (jw * row[2 * n + 1] + row[2 * n]) * z0 + Complex::new(row[2 * n + 2] * f0, 0.0)
        };
        Some(
            hb_outputs()
                .enumerate()
                .map(|(k, v)| (v.id, value(k)))
                .collect(),
        )
    }
}

/// The FMU outputs harmonic balance reports: every output variable of the FMU.
pub fn hb_outputs() -> impl Iterator<Item = &'static variables::Variable> {
    variables::VARIABLES
        .iter()
        .filter(|v| v.causality == Causality::Output)
}

/// The unit of a Real variable (empty for none).
pub fn unit_of(v: Var) -> &'static str {
    match variables::lookup(v as u32).map(|x| x.kind) {
        Some(variables::Kind::Real { unit: Some(u), .. }) => u,
        _ => "",
    }
}

/// A name that is not one of the FMU's outputs.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{name:?} is not available: it is not an output of the FMU (choose from {})", .outputs.join(", "))]
pub struct UnknownOutput {
    /// The name given.
    pub name: String,
    /// The outputs there are.
    pub outputs: Vec<&'static str>,
}

/// The output variable named `name`, or an error listing the outputs.
pub fn output_named(name: &str) -> Result<Var, UnknownOutput> {
    hb_outputs()
        .find(|v| v.name == name)
        .map(|v| v.id)
        .ok_or_else(|| UnknownOutput {
            name: name.into(),
            outputs: hb_outputs().map(|v| v.name).collect(),
        })
}

/// Drift between two successive periods (relative to the largest state entry) at which
/// [`PlantSystem::settle`] polishes the sampled period by Newton once, before the settle
/// tolerance is reached: the result is returned if the orbit is stable (Floquet) and Newton
/// moved it by at most ten times this — the attractor the motion is converging to, found
/// without simulating the rest of the transient. Otherwise the simulation goes on.
const EARLY_POLISH: f64 = 1e-4;

/// The integrator's tolerances for motion without a periodic state, measured by its extremes
/// ([`PlantSystem::extremes`], and the FMU's runs in the tuner's verification): those agree
/// with the extremes at rtol 1e-8 to 7e-6 relative (α = 10 050 N/m at ω = 6.5–7.6 rad/s and
/// α = −10 000 N/m at 3.5–5 rad/s, quasi-periodic motion), far below the spread between
/// measured stretches (5e-4); rtol 1e-5 takes 0.6× the time of 1e-6 and 0.3× that of 1e-8.
pub const WINDOW_TOLERANCES: Tolerances = Tolerances {
    rtol: 1e-5,
    atol: 1e-8,
    max_steps: qzs_model::integrator::MAX_STEPS_PER_CALL,
};

/// Periods per window of [`not_converging`]. With 20 instead of 50, a motion that does not
/// settle is recognised after 60 periods instead of 150; `qzs tune` (α, and α+δ, at 1500 N)
/// and nine `qzs freq` cases (gains, harmonics, z0 and α continuation) print the same output.
const PLATEAU_WINDOW: usize = 20;

/// Whether the drifts between successive periods (relative, one per period so far) show a
/// motion that cannot settle within `max_periods` at the settle tolerance `settle_tol`:
/// checked at the end of each window of [`PLATEAU_WINDOW`] periods from the third on, with
/// the smallest drift of each of the last three windows `m0, m1, m2`. A motion whose drift
/// grows (`m2 ≥ m1`, or `m1 ≥ 1.5·m0` just before: escaping an unstable state, slowly near a
/// pitchfork) is left to run. Otherwise: the drift is still above [`EARLY_POLISH`] and, at the
/// last window's decay rate `(m2/m1)^(1/W)` per period, it would reach `settle_tol` only after
/// the period cap. A quasi-periodic motion's drift only fluctuates, so one of its windows
/// soon meets that.
fn not_converging(drift: &[f64], settle_tol: f64, max_periods: usize) -> bool {
    let w = PLATEAU_WINDOW;
    let k = drift.len();
    if k % w != 0 || k < 3 * w {
        return false;
    }
    let least = |i: usize| {
        drift[k - (i + 1) * w..k - i * w]
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
    };
    let (m0, m1, m2) = (least(2), least(1), least(0));
    if m2 <= EARLY_POLISH || m2 >= m1 || m1 >= 1.5 * m0 {
        return false;
    }
    let rate = (m2 / m1).powf(1.0 / w as f64);
    k as f64 + (settle_tol / m2).ln() / rate.ln() > max_periods as f64
}

impl PlantSystem {
    /// The plant's degrees of freedom, in harmonic-balance order (host first, sensor last).
    pub fn dof_list(&self) -> &'static [Dof] {
        self.params.host().dofs()
    }

    fn index_of(&self, role: DofRole) -> usize {
        self.dof_list()
            .iter()
            .position(|d| d.role == role)
            .expect("every plant has a body and a sensor")
    }

    /// Index of the body (platform) dof.
    pub fn body(&self) -> usize {
        self.index_of(DofRole::Body)
    }

    /// Index of the sensor dof.
    pub fn sensor(&self) -> usize {
        self.index_of(DofRole::Sensor)
    }

    /// The model's state vector from dof positions `x` and velocities `v`.
    fn state<T: DualNum<Primitive = f64> + Copy>(&self, x: &[T], v: &[T]) -> State<T> {
        let mut state = [T::from(0.0); N_STATES];
        for (d, dof) in self.dof_list().iter().enumerate() {
            state[dof.x] = x[d];
            state[dof.v] = v[d];
        }
        state
    }

    fn forcing<T: DualNum<Primitive = f64> + Copy>(&self, t: f64) -> Forcing<T> {
        let (z, zdot) = self.road.eval(t);
        Forcing {
            z: T::from(z),
            zdot: T::from(zdot),
            // Without a probe force (most calls) its cosine is not needed.
            f_ext: T::from(if self.actuator == 0.0 {
                0.0
            } else {
                self.actuator * (self.road.omega * t).cos()
            }),
        }
    }

    /// The model linearised at rest, from the model's `derivatives` by dual numbers.
    pub fn linearise(&self) -> LinearModel {
        let n = self.dofs();
        let seeded = |k: usize, i: usize| Dual64::new(0.0, if k == i { 1.0 } else { 0.0 });
        // Seed k: 0..n positions, n..2n velocities, then z, ż, f_ext.
        let column = |k: usize| -> Vec<f64> {
            let x: Vec<Dual64> = (0..n).map(|d| seeded(k, d)).collect();
            let v: Vec<Dual64> = (0..n).map(|d| seeded(k, n + d)).collect();
            let f = Forcing {
                z: seeded(k, 2 * n),
                zdot: seeded(k, 2 * n + 1),
                f_ext: seeded(k, 2 * n + 2),
            };
            let state = self.state(&x, &v);
            let d = self.params.derivatives(&state, &f);
            let o = self.params.outputs(&state, &f);
            let accel = self.dof_list().iter().map(|dof| d[dof.v].eps);
            let outs = hb_outputs().map(|var| {
                variables::output_value(&o.map(|v| v.eps), var.id).expect("an output variable")
            });
            accel.chain(outs).collect()
        };
        let cols: Vec<Vec<f64>> = (0..2 * n + 3).map(column).collect();
        let n_out = hb_outputs().count();
        LinearModel {
            outputs: DMatrix::from_fn(n_out, 2 * n + 3, |k, j| cols[j][n + k]),
            stiffness: DMatrix::from_fn(n, n, |i, j| -cols[j][i]),
            damping: DMatrix::from_fn(n, n, |i, j| -cols[n + j][i]),
            road: DVector::from_fn(n, |i, _| cols[2 * n][i]),
            road_rate: DVector::from_fn(n, |i, _| cols[2 * n + 1][i]),
            force: DVector::from_fn(n, |i, _| cols[2 * n + 2][i]),
        }
    }

    /// Closed-form steady state of the model linearised at rest, under the road at `omega`:
    /// complex amplitudes of every dof (NaN at an undamped resonance).
    pub fn linear_response(&self, omega: f64) -> DVector<Complex<f64>> {
        self.linearise()
            .response(omega, self.road.z0, 0.0)
            .unwrap_or_else(|| DVector::from_element(self.dofs(), Complex::new(f64::NAN, f64::NAN)))
    }

    /// Harmonic-balance coefficients (H harmonics, first one set) of the linear response.
    pub fn linear_guess(&self, hb: &HarmonicBalance) -> DVector<f64> {
        let m = hb.per_dof();
        let x = self.linear_response(self.road.omega);
        let mut c = DVector::zeros(self.dofs() * m);
        for d in 0..self.dofs() {
            c[d * m + 1] = x[d].re;
            c[d * m + 2] = -x[d].im;
        }
        c
    }

    /// Harmonic coefficients `[c0, a1, b1, …]` of the FMU output `output` in solution `sol`:
    /// the FMU's output function evaluated at `4H + 4` samples of one period and projected
    /// (the road at the solution's frequency).
    pub fn output_coeffs(&self, sol: &HbSolution, output: Var) -> Vec<f64> {
        self.output_coeffs_of(sol, &[output]).remove(0)
    }

    /// [`PlantSystem::output_coeffs`] of each of `outputs`, from one evaluation of the
    /// model's outputs per sample (the same numbers as one call per output).
    pub fn output_coeffs_of(&self, sol: &HbSolution, outputs: &[Var]) -> Vec<Vec<f64>> {
        let at = PlantSystem {
            road: HarmonicRoad {
                omega: sol.omega,
                ..self.road
            },
            ..self.clone()
        };
        let h = sol.harmonics;
        let samples = 4 * h + 4;
        // sin and cos of k·θ_j = 2π·(k·j mod samples)/samples, tabulated once.
        let trig: Vec<(f64, f64)> = (0..samples)
            .map(|m| (2.0 * PI * m as f64 / samples as f64).sin_cos())
            .collect();
        let dofs = self.dofs();
        let mut cs = vec![vec![0.0; 2 * h + 1]; outputs.len()];
        let (mut x, mut v) = (vec![0.0; dofs], vec![0.0; dofs]);
        for j in 0..samples {
            let theta = 2.0 * PI * j as f64 / samples as f64;
            for (d, (xd, vd)) in x.iter_mut().zip(v.iter_mut()).enumerate() {
                let coeffs = sol.dof(d);
                *xd = coeffs[0];
                *vd = 0.0;
                for k in 1..=h {
                    let (s, co) = trig[k * j % samples];
                    *xd += coeffs[2 * k - 1] * co + coeffs[2 * k] * s;
                    *vd += sol.omega * k as f64 * (coeffs[2 * k] * co - coeffs[2 * k - 1] * s);
                }
            }
            let forcing = at.forcing::<f64>(theta / sol.omega);
            let values = at.params.outputs(&at.state(&x, &v), &forcing);
            for (c, &output) in cs.iter_mut().zip(outputs) {
                let y = variables::output_value(&values, output).expect("an output variable");
                c[0] += y / samples as f64;
                for k in 1..=h {
                    let (s, co) = trig[k * j % samples];
                    c[2 * k - 1] += 2.0 * y * co / samples as f64;
                    c[2 * k] += 2.0 * y * s / samples as f64;
                }
            }
        }
        cs
    }

    /// Integrates the model (the FMU's integrator, rtol 1e-7) from `x0, v0` at `t = 0`
    /// under the road for up to `max_periods` periods and, if the motion settles on a periodic
    /// orbit of the excitation period (two successive periods agree to `settle_tol` relative,
    /// or to [`EARLY_POLISH`] with a stable polished orbit close by),
    /// returns its harmonic-balance coefficients (64 samples of one period), polished by Newton,
    /// and how far Newton moved them (relative to the largest coefficient: large when `hb`'s
    /// harmonics cannot represent the orbit). `None` when the motion does not become periodic
    /// at that period (quasi-periodic, chaotic or subharmonic).
    pub fn settle(
        &self,
        hb: &HarmonicBalance,
        x0: &[f64],
        v0: &[f64],
        max_periods: usize,
        settle_tol: f64,
    ) -> Option<(HbSolution, f64)> {
        let mut p = self.params.clone();
        p.road = RoadSource::Cosines(self.road.cosines());
        // The settled period is polished by Newton, so the simulation only has to find the
        // attractor: at rtol 1e-7 the 319 landings of `qzs tune --gains alpha --max-force 1500`
        // end the same way as at 1e-8 (91 settled, 128 polished early, 100 not periodic) and
        // its output is the same, with 1.6× fewer steps; at 1e-6 some landings end otherwise.
        p.tolerances = Tolerances::new(1e-7, 1e-10);
        p.initial_state = self.state(x0, v0);
        let mut sim = Simulation::new(p, 0.0);
        let period = self.road.period();
        let mut prev = sim.state;
        let mut early = EARLY_POLISH > settle_tol;
        let mut drift = Vec::with_capacity(max_periods);
        for k in 1..=max_periods {
            sim.advance_to(k as f64 * period).ok()?;
            let scale = sim.state.iter().fold(1e-12f64, |m, v| m.max(v.abs()));
            let diff = sim
                .state
                .iter()
                .zip(&prev)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            prev = sim.state;
            drift.push(diff / scale);
            if not_converging(&drift, settle_tol, max_periods) {
                return None;
            }
            let settled = diff <= settle_tol * scale;
            if settled || (early && diff <= EARLY_POLISH * scale) {
                let coeffs = self.sample_period(hb, &mut sim, k as f64 * period)?;
                let polished = hb.solve(self, &coeffs).ok().map(|(c, _)| {
                    let moved = (&c - &coeffs).amax() / coeffs.amax().max(1e-300);
                    (self.solution(hb, c), moved)
                });
                if settled {
                    return polished;
                }
                // Early: the polished orbit stands for the motion only if it attracts it.
                early = false;
                if let Some((sol, moved)) = polished {
                    let stable = qzs_hb::stability::max_multiplier(self, &sol)
                        < 1.0 + qzs_hb::stability::MARGIN;
                    if stable && moved <= 10.0 * EARLY_POLISH {
                        return Some((sol, moved));
                    }
                }
            }
        }
        None
    }

    /// Integrates the model from `x0, v0` at `t = 0` for `settle` periods of the road, then
    /// measures `measure` periods (64 samples each) of a motion that need not be periodic:
    /// half the peak-to-peak of the body displacement, the actuator force and the suspension
    /// travel (for periodic motion close to the first-harmonic amplitude). `None` when the
    /// integration fails.
    pub fn extremes(
        &self,
        x0: &[f64],
        v0: &[f64],
        settle: usize,
        measure: usize,
    ) -> Option<Extremes> {
        let mut p = self.params.clone();
        p.road = RoadSource::Cosines(self.road.cosines());
        p.tolerances = WINDOW_TOLERANCES;
        p.initial_state = self.state(x0, v0);
        let mut sim = Simulation::new(p, 0.0);
        let period = self.road.period();
        sim.advance_to(settle as f64 * period).ok()?;
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for j in 1..=64 * measure {
            sim.advance_to((settle as f64 + j as f64 / 64.0) * period)
                .ok()?;
            let o = sim.outputs();
            for (k, v) in [o.body_x, o.actuator_g, o.suspension_travel]
                .into_iter()
                .enumerate()
            {
                lo[k] = lo[k].min(v);
                hi[k] = hi[k].max(v);
            }
        }
        let half = |k: usize| 0.5 * (hi[k] - lo[k]);
        Some(Extremes {
            body: half(0),
            force: half(1),
            travel: half(2),
        })
    }

    /// Projects one period of `sim`'s motion from `t0` onto the harmonics (64 samples).
    fn sample_period(
        &self,
        hb: &HarmonicBalance,
        sim: &mut Simulation,
        t0: f64,
    ) -> Option<DVector<f64>> {
        let n = 64;
        let m = hb.per_dof();
        let mut coeffs = DVector::zeros(self.dofs() * m);
        for j in 0..n {
            sim.advance_to(t0 + j as f64 * self.road.period() / n as f64)
                .ok()?;
            let th = 2.0 * PI * j as f64 / n as f64;
            for (d, dof) in self.dof_list().iter().enumerate() {
                let x = sim.state[dof.x];
                coeffs[d * m] += x / n as f64;
                for h in 1..=hb.harmonics {
                    let (sn, cs) = (h as f64 * th).sin_cos();
                    coeffs[d * m + 2 * h - 1] += 2.0 * x * cs / n as f64;
                    coeffs[d * m + 2 * h] += 2.0 * x * sn / n as f64;
                }
            }
        }
        Some(coeffs)
    }

    fn solution(&self, hb: &HarmonicBalance, coeffs: DVector<f64>) -> HbSolution {
        HbSolution {
            omega: self.road.omega,
            param: self.road.omega,
            coeffs,
            harmonics: hb.harmonics,
        }
    }

    /// Solves the harmonic balance from the linear response; where Newton fails from there, by
    /// continuation in z0 from a thousandth of it.
    pub fn solve(&self, hb: &HarmonicBalance) -> Result<HbSolution, HbError> {
        let coeffs = match hb.solve(self, &self.linear_guess(hb)) {
            Ok((c, _)) => c,
            Err(_) => {
                let family = PlantFamily {
                    base: self.clone(),
                    param: Param::Z0,
                };
                let small = family.system(self.road.z0 * 1e-3);
                let branch = qzs_hb::continuation::continue_branch(
                    hb,
                    &family,
                    &small.linear_guess(hb),
                    qzs_hb::continuation::Settings::new(small.road.z0, self.road.z0),
                )?;
                let last = branch.points.last().expect("a branch has its start point");
                hb.solve(self, &last.solution.coeffs)?.0
            }
        };
        Ok(self.solution(hb, coeffs))
    }
}

impl Oscillator for PlantSystem {
    fn dofs(&self) -> usize {
        self.dof_list().len()
    }

    fn omega(&self) -> f64 {
        self.road.omega
    }

    fn accelerations<T: DualNum<Primitive = f64> + Copy>(
        &self,
        x: &[T],
        v: &[T],
        t: f64,
        out: &mut [T],
    ) {
        let d = self.params.derivatives(&self.state(x, v), &self.forcing(t));
        for (o, dof) in out.iter_mut().zip(self.dof_list()) {
            *o = d[dof.v];
        }
    }

    /// The accelerations and the model's written-out Jacobian (`Parameters::jacobian`, held
    /// to its dual numbers by a test): on the quarter car's Floquet steps a fraction of the cost
    /// of one pass of vector dual numbers.
    fn linearised(&self, x: &[f64], v: &[f64], t: f64, a: &mut [f64], jac: &mut [f64]) {
        self.linearised_under(x, v, &self.forcing(t), a, jac);
    }

    /// The road is `z0·cos ωt` and the probe force `actuator·cos ωt`: both read the phase.
    fn linearised_at_phase(
        &self,
        x: &[f64],
        v: &[f64],
        _t: f64,
        (cos, sin): (f64, f64),
        a: &mut [f64],
        jac: &mut [f64],
    ) {
        let (z, zdot) = self.road.at_phase(cos, sin);
        let f = Forcing {
            z,
            zdot,
            f_ext: self.actuator * cos,
        };
        self.linearised_under(x, v, &f, a, jac);
    }
}

impl PlantSystem {
    /// [`Oscillator::linearised`] under the forcing `f`.
    fn linearised_under(
        &self,
        x: &[f64],
        v: &[f64],
        f: &Forcing<f64>,
        a: &mut [f64],
        jac: &mut [f64],
    ) {
        let dofs = self.dof_list();
        let n = dofs.len();
        let state = self.state(x, v);
        let rates = self.params.derivatives(&state, f);
        let full = self.params.jacobian(&state, f);
        for (d, dof) in dofs.iter().enumerate() {
            a[d] = rates[dof.v];
            let row = &mut jac[d * 2 * n..(d + 1) * 2 * n];
            for (e, other) in dofs.iter().enumerate() {
                row[e] = full[dof.v][other.x];
                row[n + e] = full[dof.v][other.v];
            }
        }
    }
}

/// Highest road frequency [rad/s] any command accepts (about 160 Hz: far above the wheel hop,
/// at 38 rad/s on the paper's car, and the harmonics a response needs).
pub const MAX_OMEGA: f64 = 1000.0;

/// Parameters harmonic balance can be continued in (the `--param` of `qzs freq`).
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum,
)]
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

/// The values a continuation parameter may take: `lo < value < hi` (open bounds).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamLimits {
    /// Lower bound (excluded).
    pub lo: f64,
    /// Upper bound (excluded).
    pub hi: f64,
}

impl Param {
    /// Every parameter, in CLI order.
    pub const ALL: [Param; 4] = [Param::Omega, Param::Z0, Param::Lambda0, Param::Alpha];

    /// The CLI name: `omega`, `z0`, `lambda0` or `alpha`.
    pub fn name(self) -> &'static str {
        match self {
            Param::Omega => "omega",
            Param::Z0 => "z0",
            Param::Lambda0 => "lambda0",
            Param::Alpha => "alpha",
        }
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

    /// Unit.
    pub fn unit(self) -> &'static str {
        match self {
            Param::Omega => "rad/s",
            Param::Z0 | Param::Lambda0 => "m",
            Param::Alpha => "N/m",
        }
    }

    /// The open interval the parameter must stay in for the plant `base`.
    pub fn limits(self, base: &PlantSystem) -> ParamLimits {
        match self {
            Param::Omega => ParamLimits {
                lo: 0.0,
                hi: MAX_OMEGA,
            },
            Param::Z0 => ParamLimits {
                lo: 0.0,
                hi: f64::INFINITY,
            },
            Param::Lambda0 => ParamLimits {
                lo: 0.0,
                hi: base.params.sensor.spring.l0,
            },
            Param::Alpha => ParamLimits {
                lo: f64::NEG_INFINITY,
                hi: f64::INFINITY,
            },
        }
    }

    /// The range continued when the user names none: ω from 1 to 40 rad/s, z0 from a tenth of
    /// the configured amplitude to twice it, λ0 from half of λ0* to λ0*, α from 0 to 10 kN/m.
    pub fn default_range(self, base: &PlantSystem) -> (f64, f64) {
        match self {
            Param::Omega => (1.0, 40.0),
            Param::Z0 => (0.1 * base.road.z0, 2.0 * base.road.z0),
            Param::Lambda0 => {
                let star = base.params.sensor.spring.lambda0_star();
                (0.5 * star, star)
            }
            Param::Alpha => (0.0, 10_000.0),
        }
    }
}

/// A plant with one parameter varied.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantFamily {
    /// The plant at its base parameters (its road frequency is used when ω is not varied).
    pub base: PlantSystem,
    /// The varied parameter.
    pub param: Param,
}

impl Family for PlantFamily {
    type Sys = PlantSystem;
    fn system(&self, value: f64) -> PlantSystem {
        let mut s = self.base.clone();
        match self.param {
            Param::Omega => s.road.omega = value,
            Param::Z0 => s.road.z0 = value,
            Param::Lambda0 => s.params.sensor.spring.lambda0 = value,
            Param::Alpha => s.params.feedback.alpha = value,
        }
        s
    }
}
