//! The samplers: at each sample frequency ω, the loop broken at the actuator, identified at
//! the current gains. Every sampler measures closed-loop responses (to the road and to a small
//! added actuator force `f_ext`) and recovers the open loop from them, so that the closed loop
//! at any other gains follows in closed form:
//!
//! ```text
//! open loop:  y = P_yz·z + P_yf·g,   o = P_oz·z + P_of·g,   g = K·y + f_ext,   K = α + jωδ
//! closed:     D = 1 − K·P_yf,   o/z = [P_oz + K·(P_of·P_yz − P_oz·P_yf)] / D,   g/z = K·P_yz / D
//! ```
//! Complex amplitudes follow `x(t) = Re(X·e^{jωt})`; `y = x_body − x_sensor = −sensor.u`.

use super::error::{Result, TuneError, While};
use super::Gains;
use crate::config::Config;
use crate::experiments::{Experiment, Measurement, Outcome, Reduce};
use crate::plants::PlantSystem;
use crate::progress::Progress;
use nalgebra::Complex;
use qzs_hb::{HarmonicBalance, HbSolution};
use qzs_model::excitation::HarmonicRoad;
use qzs_model::plant::Plant;
use qzs_model::sensor::Feedback;
use qzs_model::variables::{self, Var};
use rayon::prelude::*;
use serde::Serialize;
use std::path::PathBuf;

/// A complex amplitude.
pub type C = Complex<f64>;

/// The performance outputs the tuner reports and constrains (`--output` of the RMS objective:
/// `body` or `accel`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Perf {
    /// Body displacement `body.x` [m] (transmissibility after dividing by z0).
    Body,
    /// Body acceleration `body.a` [m/s²].
    Accel,
    /// Suspension travel `suspension.travel` [m].
    #[value(skip)]
    Travel,
    /// Tyre deflection `tyre.deflection` [m].
    #[value(skip)]
    Tyre,
}

impl Perf {
    /// Every performance output, in sample order (the declaration order: `p as usize` is its
    /// position here).
    pub const ALL: [Perf; 4] = [Perf::Body, Perf::Accel, Perf::Travel, Perf::Tyre];

    /// The FMU output of this FMU.
    pub fn var(self) -> Var {
        match self {
            Perf::Body => Var::BodyX,
            Perf::Accel => Var::BodyA,
            Perf::Travel => Var::SuspensionTravel,
            Perf::Tyre => Var::TyreDeflection,
        }
    }
}

/// `c0 + α·ca + δ·cd`: a closed-loop numerator or denominator, affine in the gains.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Affine {
    /// Constant part.
    pub c0: C,
    /// Coefficient of α.
    pub ca: C,
    /// Coefficient of δ.
    pub cd: C,
}

impl Affine {
    /// The value at gains `g`.
    pub fn at(&self, g: &Gains) -> C {
        self.c0 + self.ca * g[0] + self.cd * g[1]
    }
}

/// What turns a sample's per-metre-of-road responses into its limits' units: the road
/// amplitude and the tyre of its operating point (each scenario of a robust tuning has its own).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scale {
    /// Road amplitude z0 [m].
    pub z0: f64,
    /// Static wheel load `(m1 + m2 + m3)·g` [N].
    pub wheel_load: f64,
    /// Tyre stiffness K1 [N/m] and damping C1 [N·s/m].
    pub tyre: (f64, f64),
}

impl Scale {
    /// The scale of the plant `sys` under its road: the plant's road contact (its tyre)
    /// carrying the plant and the sensor (standard gravity 9.80665 m/s²).
    pub fn of(sys: &PlantSystem) -> Scale {
        Scale::of_parameters(&sys.params, sys.road.z0)
    }

    /// The scale of the model `p` under the road amplitude `z0` (see [`Scale::of`]).
    pub fn of_parameters(p: &qzs_model::Parameters, z0: f64) -> Scale {
        let contact = p.host().road_contact();
        Scale {
            z0,
            wheel_load: (contact.carried_mass + p.sensor.mass) * 9.80665,
            tyre: (contact.stiffness, contact.damping),
        }
    }

    /// The scale of configuration `cfg` (see [`Scale::of`]).
    pub fn of_config(cfg: &Config) -> Result<Scale> {
        Ok(Scale::of(&cfg.plant_at_rest()?))
    }

    /// The dynamic tyre load `|K1 + jωC1|·|deflection|` over the static wheel load for a tyre
    /// deflection of complex amplitude `deflection` [m] at `omega` [rad/s].
    pub fn tyre_load(&self, omega: f64, deflection: C) -> f64 {
        (C::new(self.tyre.0, omega * self.tyre.1) * deflection).norm() / self.wheel_load
    }
}

/// The open loop at one frequency.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopSample {
    /// Frequency ω [rad/s].
    pub omega: f64,
    /// The operating point's scale.
    pub scale: Scale,
    /// `P_yz` (per m of road) and `P_yf` (per N of actuator force) of the measured signal y.
    pub y: (C, C),
    /// `P_oz`, `P_of` of each [`Perf`] output, in [`Perf::ALL`] order.
    pub perf: [(C, C); 4],
}

impl LoopSample {
    /// `c0 + K·ck` as an affine form in (α, δ), `K = α + jωδ`.
    fn affine(&self, c0: C, ck: C) -> Affine {
        Affine {
            c0,
            ca: ck,
            cd: ck * C::new(0.0, self.omega),
        }
    }

    /// `D = 1 − K·P_yf`.
    pub fn den(&self) -> Affine {
        self.affine(C::new(1.0, 0.0), -self.y.1)
    }

    /// The numerator of output `o` per unit road.
    pub fn num(&self, o: Perf) -> Affine {
        let (pz, pf) = self.perf[o as usize];
        self.affine(pz, pf * self.y.0 - pz * self.y.1)
    }

    /// The numerator of the actuator force per unit road, `K·P_yz`.
    pub fn force_num(&self) -> Affine {
        self.affine(C::new(0.0, 0.0), self.y.0)
    }

    /// The numerator of the measured signal y per unit road, `P_yz`.
    pub fn y_num(&self) -> Affine {
        self.affine(self.y.0, C::new(0.0, 0.0))
    }

    /// Closed-loop response of output `o` per unit road at gains `g`.
    pub fn closed(&self, o: Perf, g: &Gains) -> C {
        self.num(o).at(g) / self.den().at(g)
    }

    /// Closed-loop actuator force per unit road at gains `g` [N/m].
    pub fn force(&self, g: &Gains) -> C {
        self.force_num().at(g) / self.den().at(g)
    }

    /// The open loop from closed-loop responses measured at gains `g`: `t_y = (T_yz, T_ye)`
    /// and `t_o[k] = (T_oz, T_oe)` (per m of road, per N of added actuator force).
    pub fn from_closed(
        omega: f64,
        g: &Gains,
        t_y: (C, C),
        t_o: [(C, C); 4],
        scale: Scale,
    ) -> LoopSample {
        let k = C::new(g[0], omega * g[1]);
        let den = C::new(1.0, 0.0) + k * t_y.1;
        let y = (t_y.0 / den, t_y.1 / den);
        let perf = t_o.map(|(tz, te)| {
            let pf = te / den;
            (tz - pf * k * t_y.0, pf)
        });
        LoopSample {
            omega,
            scale,
            y,
            perf,
        }
    }
}

/// The closed loop's response at one frequency, per unit road, at the gains it was measured
/// at: what an evaluation's objective and limits are read from (a [`LoopSample`] is the model
/// around it, for other gains).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Response {
    /// Frequency ω [rad/s].
    pub omega: f64,
    /// The operating point's scale.
    pub scale: Scale,
    /// The measured signal y [per m of road].
    pub y: C,
    /// Each [`Perf`] output [its unit per m of road], in [`Perf::ALL`] order.
    pub perf: [C; 4],
    /// The actuator force [N per m of road].
    pub force: C,
}

impl Response {
    /// The closed loop of sample `s` at gains `g`.
    pub fn of_sample(s: &LoopSample, g: &Gains) -> Response {
        Response {
            omega: s.omega,
            scale: s.scale,
            y: s.y_num().at(g) / s.den().at(g),
            perf: Perf::ALL.map(|o| s.closed(o, g)),
            force: s.force(g),
        }
    }

    /// |X2|/z0, the body's response per unit road.
    pub fn body(&self) -> f64 {
        self.perf[Perf::Body as usize].norm()
    }

    /// The amplitude of limit `l`'s quantity at the road amplitude (force [N], travel [m],
    /// dynamic tyre load [× static wheel load]).
    pub fn limit_value(&self, l: super::Limit) -> f64 {
        let sc = self.scale;
        match l {
            super::Limit::MaxForce => (self.force * sc.z0).norm(),
            super::Limit::MaxTravel => (self.perf[Perf::Travel as usize] * sc.z0).norm(),
            super::Limit::MaxTyreLoad => {
                sc.tyre_load(self.omega, self.perf[Perf::Tyre as usize] * sc.z0)
            }
        }
    }

    /// Whether every value is finite.
    pub fn is_finite(&self) -> bool {
        let all = [self.y, self.force].into_iter().chain(self.perf);
        all.into_iter()
            .all(|c| c.re.is_finite() && c.im.is_finite())
    }
}

/// The largest body response of `responses` and its frequency (0 and NaN for none).
pub fn peak(responses: &[Response]) -> (f64, f64) {
    responses
        .iter()
        .map(|r| (r.body(), r.omega))
        .fold((0.0, f64::NAN), |a, b| if b.0 > a.0 { b } else { a })
}

/// The largest value of limit `l`'s quantity over `responses` (0 for none).
pub fn limit_peak(responses: &[Response], l: super::Limit) -> f64 {
    responses
        .iter()
        .map(|r| r.limit_value(l))
        .fold(0.0, f64::max)
}

/// The names a black-box FMU is driven by (defaults: this project's FMU).
#[derive(Clone, Debug, PartialEq)]
pub struct FmuNames {
    /// Gain parameters `[α, δ]`.
    pub gains: [String; 2],
    /// Road amplitude parameter [m].
    pub road_z0: String,
    /// Road frequency parameter [rad/s].
    pub road_omega: String,
    /// Actuator force input [N] (added to the feedback force).
    pub force_input: String,
    /// Measured output and its sign: y = sign·output.
    pub measured: (String, f64),
    /// Performance outputs, in [`Perf::ALL`] order.
    pub perf: [String; 4],
}

impl Default for FmuNames {
    fn default() -> Self {
        let name = |v: Var| v.name().to_string();
        FmuNames {
            gains: [name(Var::Alpha), name(Var::Delta)],
            road_z0: name(Var::RoadZ0),
            road_omega: name(Var::RoadOmega),
            force_input: name(Var::ActuatorFExt),
            measured: (name(Var::SensorU), -1.0),
            perf: [
                Var::BodyX,
                Var::BodyA,
                Var::SuspensionTravel,
                Var::TyreDeflection,
            ]
            .map(name),
        }
    }
}

/// Where the responses come from.
#[derive(Clone, Debug, PartialEq)]
pub enum Sampler {
    /// The model linearised at rest (closed form; independent of the gains and the amplitude).
    Linear,
    /// Harmonic balance of the nonlinear model at the current gains and road amplitude.
    Hb,
    /// Steady-state runs of an FMU through the `fmi` crate.
    Fmu(Box<FmuSampler>),
}

/// Which sampler, as `--samples` names it ([`Sampler`] without its FMU settings).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SamplerKind {
    /// Harmonic balance of the nonlinear model.
    Hb,
    /// The model linearised at rest.
    Linear,
    /// Steady-state runs of an FMU (black box).
    Fmu,
}

/// A black-box FMU to sample.
#[derive(Clone, Debug, PartialEq)]
pub struct FmuSampler {
    /// The `.fmu`.
    pub path: PathBuf,
    /// Its variable names.
    pub names: FmuNames,
    /// Settling time per run [s].
    pub settle: f64,
    /// Where its runs go (threads, or a Dask cluster kept up over the tuning).
    pub runner: crate::experiments::Runner,
}

impl Sampler {
    /// `linear`, `hb` or `fmu`.
    pub fn name(&self) -> &'static str {
        match self {
            Sampler::Linear => "linear",
            Sampler::Hb => "hb",
            Sampler::Fmu(_) => "fmu",
        }
    }
}

/// The size of the identifying actuator force on the plant `sys`: 1e-4 of the force its road
/// contact (the tyre) takes under the road amplitude [N].
pub fn probe_force(sys: &PlantSystem) -> f64 {
    1e-4 * sys.params.host().road_contact().stiffness * sys.road.z0
}

/// Harmonic-balance solutions of the last sampling, by frequency: the starting guesses of the
/// next one (nearby gains), so that Newton converges in a few iterations on the same branch.
#[derive(Debug, Default)]
pub struct Warm(std::sync::Mutex<Vec<(f64, nalgebra::DVector<f64>)>>);

impl Warm {
    /// The stored solution at the frequency nearest `w`, within 3 %.
    fn near(&self, w: f64) -> Option<nalgebra::DVector<f64>> {
        let v = self.0.lock().unwrap_or_else(|e| e.into_inner());
        v.iter()
            .min_by(|a, b| (a.0 - w).abs().total_cmp(&(b.0 - w).abs()))
            .filter(|(x, _)| (x - w).abs() <= 0.03 * w)
            .map(|(_, c)| c.clone())
    }

    /// A copy of the stored solutions, to start from without changing these.
    pub fn snapshot(&self) -> Warm {
        Warm(std::sync::Mutex::new(
            self.0.lock().unwrap_or_else(|e| e.into_inner()).clone(),
        ))
    }

    fn replace(&self, solutions: Vec<(f64, nalgebra::DVector<f64>)>) {
        *self.0.lock().unwrap_or_else(|e| e.into_inner()) = solutions;
    }
}

/// Samples the loop at gains `g` at every frequency of `omegas`; the harmonic-balance sampler
/// starts from (and then keeps) `warm` when given.
#[allow(clippy::too_many_arguments)]
pub fn sample(
    sampler: &Sampler,
    cfg: &Config,
    g: &Gains,
    omegas: &[f64],
    harmonics: usize,
    progress: Progress,
    warm: Option<&Warm>,
) -> Result<Vec<LoopSample>> {
    match sampler {
        Sampler::Linear => linear(cfg, omegas),
        Sampler::Hb => hb(cfg, g, omegas, harmonics, progress, warm),
        Sampler::Fmu(f) => fmu(f, cfg, g, omegas, progress),
    }
}

/// The open loop of the model linearised at rest (gains zero), in closed form.
fn linear(cfg: &Config, omegas: &[f64]) -> Result<Vec<LoopSample>> {
    let mut sys = cfg.system()?;
    sys.params.feedback = Feedback::default();
    let lin = sys.linearise();
    let scale = Scale::of(&sys);
    omegas
        .iter()
        .map(|&w| {
            // One solve per experiment (road, actuator force) gives every output.
            let singular = || {
                TuneError::Refused(format!(
                    "the linearised open loop is singular at ω = {w} rad/s"
                ))
            };
            let road = lin.output_responses(w, 1.0, 0.0).ok_or_else(singular)?;
            let force = lin.output_responses(w, 0.0, 1.0).ok_or_else(singular)?;
            let pick =
                |rs: &[(Var, C)], o: Var| rs.iter().find(|(v, _)| *v == o).expect("an output").1;
            let pair = |o: Var| (pick(&road, o), pick(&force, o));
            let (yz, yf) = pair(Var::SensorU);
            Ok(LoopSample {
                omega: w,
                scale,
                y: (-yz, -yf),
                perf: Perf::ALL.map(|o| pair(o.var())),
            })
        })
        .collect()
}

/// The closed loop's responses to the road and to the probe force `f0` of the sensor signal
/// (`t_y`) and of each of [`Perf::ALL`] (`t_o`), each as (per unit road amplitude, per unit
/// force), from the state `road` of `sys` and the state `both` of `probed` (the same loop
/// with the probe force added).
pub(crate) fn responses(
    sys: &PlantSystem,
    road: &HbSolution,
    probed: &PlantSystem,
    both: &HbSolution,
    f0: f64,
) -> ((C, C), [(C, C); 4]) {
    let vars = [Var::SensorU].into_iter().chain(Perf::ALL.map(Perf::var));
    let vars: Vec<Var> = vars.collect();
    let (ra, rb) = (
        sys.output_coeffs_of(road, &vars),
        probed.output_coeffs_of(both, &vars),
    );
    let z0 = sys.road.z0;
    let pair = |k: usize, sign: f64| {
        let a = phasor(&ra[k]) * sign;
        let b = phasor(&rb[k]) * sign;
        (a / z0, (b - a) / f0)
    };
    (pair(0, -1.0), std::array::from_fn(|k| pair(k + 1, 1.0)))
}

/// The closed loop's response at the state `road` of `sys` (at gains `g`), per unit road: the
/// road parts of [`responses`], without the probed state.
pub(crate) fn road_response(
    sys: &PlantSystem,
    road: &HbSolution,
    g: &Gains,
    scale: Scale,
) -> Response {
    let vars = [Var::SensorU].into_iter().chain(Perf::ALL.map(Perf::var));
    let ra = sys.output_coeffs_of(road, &vars.collect::<Vec<Var>>());
    let z0 = sys.road.z0;
    let y = -phasor(&ra[0]) / z0;
    Response {
        omega: road.omega,
        scale,
        y,
        perf: std::array::from_fn(|k| phasor(&ra[k + 1]) / z0),
        force: C::new(g[0], road.omega * g[1]) * y,
    }
}

/// First harmonic `a·cos + b·sin` as the complex amplitude `a − jb`.
fn phasor(c: &[f64]) -> C {
    C::new(c[1], -c[2])
}

/// One harmonic-balance sample: a road solve and a road-plus-force solve at gains `g`.
fn hb_point(
    base: &PlantSystem,
    hb: &HarmonicBalance,
    g: &Gains,
    (w, f0): (f64, f64),
    guess: Option<nalgebra::DVector<f64>>,
    scale: Scale,
) -> Result<(LoopSample, nalgebra::DVector<f64>)> {
    let mut sys = base.clone();
    sys.params.feedback = Feedback {
        alpha: g[0],
        delta: g[1],
    };
    sys.road = HarmonicRoad {
        omega: w,
        ..sys.road
    };
    let warm = guess.and_then(|c| hb.solve(&sys, &c).ok());
    let road = match warm {
        Some((coeffs, _)) => qzs_hb::HbSolution {
            omega: w,
            param: w,
            coeffs,
            harmonics: hb.harmonics,
        },
        None => sys
            .solve(hb)
            .doing(|| format!("harmonic balance at ω = {w} rad/s"))?,
    };
    let probed = PlantSystem {
        actuator: f0,
        ..sys.clone()
    };
    let (c, _) = hb
        .solve(&probed, &road.coeffs)
        .doing(|| format!("harmonic balance with the probe force at ω = {w} rad/s"))?;
    let both = qzs_hb::HbSolution {
        coeffs: c,
        ..road.clone()
    };
    let (t_y, t_o) = responses(&sys, &road, &probed, &both, f0);
    Ok((LoopSample::from_closed(w, g, t_y, t_o, scale), road.coeffs))
}

/// The loop identified by harmonic balance of the nonlinear model at gains `g`.
fn hb(
    cfg: &Config,
    g: &Gains,
    omegas: &[f64],
    harmonics: usize,
    progress: Progress,
    warm: Option<&Warm>,
) -> Result<Vec<LoopSample>> {
    let base = cfg.system()?;
    let mut hb = HarmonicBalance::new(harmonics);
    hb.newton = cfg.numerics.newton;
    let (f0, scale) = (probe_force(&base), Scale::of(&base));
    let bar = progress.bar("harmonic balance samples", omegas.len(), "frequencies");
    let out: Result<Vec<(LoopSample, nalgebra::DVector<f64>)>> = omegas
        .par_iter()
        .map(|&w| {
            let s = hb_point(&base, &hb, g, (w, f0), warm.and_then(|c| c.near(w)), scale);
            bar.inc(1);
            s
        })
        .collect();
    bar.finish_and_clear();
    let out = out?;
    if let Some(c) = warm {
        c.replace(out.iter().map(|(s, c)| (s.omega, c.clone())).collect());
    }
    Ok(out.into_iter().map(|(s, _)| s).collect())
}

/// The first harmonics (complex amplitudes) one FMU run measured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct RunHarmonics {
    /// The measured signal y, as the FMU reports it (before the sign of `--fmu-measured`).
    pub measured: C,
    /// Each performance output, in [`Perf::ALL`] order (see [`RunHarmonics::perf`]).
    perf: [C; 4],
}

impl RunHarmonics {
    /// The first harmonic of performance output `p`.
    pub fn perf(&self, p: Perf) -> C {
        self.perf[p as usize]
    }
}

/// One FMU run's set-up beyond the gains: road frequency, added force amplitude, settling
/// time, periods measured, start state (dof positions and velocities at t = 0, this project's
/// FMU), and the integrator's tolerances where they are not the configuration's (this
/// project's FMU only).
pub(crate) struct FmuRun<'a> {
    pub w: f64,
    pub f0: f64,
    pub settle: f64,
    pub periods: usize,
    pub initial: Option<&'a (Vec<f64>, Vec<f64>)>,
    pub tolerances: Option<qzs_model::integrator::Tolerances>,
}

/// The experiment of one black-box run at gains `g`: the configuration's values, the start
/// state and tolerances of `run`, the gains, the road amplitude and frequency; the outputs
/// `outputs` reduced by `reduce`.
pub(crate) fn fmu_experiment(
    f: &FmuSampler,
    cfg: &Config,
    g: &Gains,
    run: &FmuRun<'_>,
    outputs: Vec<String>,
    reduce: Reduce,
) -> Result<Experiment> {
    let n = &f.names;
    let (mut reals, integers) = Experiment::assignments_of(cfg);
    if let Some((x0, v0)) = run.initial {
        // The start state is in the plant's dof order (harmonic balance's).
        let params = cfg.parameters()?;
        for (d, dof) in params.host().dofs().iter().enumerate() {
            let (xv, vv) = variables::initial_condition(dof.role);
            reals.extend([
                (xv.name().to_string(), x0[d]),
                (vv.name().to_string(), v0[d]),
            ]);
        }
    }
    if let Some(t) = run.tolerances {
        reals.extend([
            (Var::SolverRtol.name().to_string(), t.rtol),
            (Var::SolverAtol.name().to_string(), t.atol),
        ]);
    }
    reals.extend([
        (n.gains[0].clone(), g[0]),
        (n.gains[1].clone(), g[1]),
        (n.road_z0.clone(), cfg.harmonic_road().z0),
        (n.road_omega.clone(), run.w),
    ]);
    Ok(Experiment {
        reals,
        integers,
        omega: run.w,
        settle: run.settle,
        periods: run.periods,
        measurement: Measurement::Harmonics {
            input: n.force_input.clone(),
            amplitude: run.f0,
            outputs,
            reduce,
        },
    })
}

/// The measured signal and the performance outputs (the outputs of a run whose first
/// harmonics [`RunHarmonics::of`] reads).
pub(crate) fn loop_outputs(n: &FmuNames) -> Vec<String> {
    std::iter::once(n.measured.0.clone())
        .chain(n.perf.iter().cloned())
        .collect()
}

impl RunHarmonics {
    /// The first harmonics of a run measuring [`loop_outputs`].
    pub(crate) fn of(h: &[C]) -> RunHarmonics {
        RunHarmonics {
            measured: h[0],
            perf: [h[1], h[2], h[3], h[4]],
        }
    }
}

/// The outputs of a window run: body displacement, actuator force, suspension travel (this
/// project's FMU).
pub(crate) fn window_outputs() -> Vec<String> {
    [Var::BodyX, Var::ActuatorG, Var::SuspensionTravel]
        .map(|v| v.name().to_string())
        .to_vec()
}

/// The outcomes of `experiments` through the sampler's runner, in order; `what` names them in
/// errors.
pub(crate) fn run_experiments(
    f: &FmuSampler,
    experiments: &[Experiment],
    what: &str,
    progress: Progress,
) -> Result<Vec<Outcome>> {
    let bar = progress.bar(what, experiments.len(), "runs");
    let mut got: Vec<Option<Outcome>> = vec![None; experiments.len()];
    f.runner
        .run(&f.path, experiments, |i, o| {
            got[i] = Some(o);
            bar.inc(1);
        })
        .map_err(|e| TuneError::Refused(format!("{what}: {e}")))?;
    bar.finish_and_clear();
    Ok(got
        .into_iter()
        .map(|o| o.expect("the runner gives every result"))
        .collect())
}

/// The failure of outcome `o` of a run at ω = `w` as an error.
pub(crate) fn run_failed(what: &str, w: f64, o: &Outcome) -> TuneError {
    TuneError::Refused(format!(
        "{what}: the FMU run at ω = {w} rad/s failed: {}",
        o.unexpected()
    ))
}

/// The loop identified from black-box FMU runs at gains `g` (two runs per frequency: the road
/// alone, and with the added force), through the sampler's runner.
fn fmu(
    f: &FmuSampler,
    cfg: &Config,
    g: &Gains,
    omegas: &[f64],
    progress: Progress,
) -> Result<Vec<LoopSample>> {
    let n = &f.names;
    let sys = cfg.plant_at_rest()?;
    let (z0, f0, scale) = (sys.road.z0, probe_force(&sys), Scale::of(&sys));
    let mut experiments = vec![];
    for &w in omegas {
        for amplitude in [0.0, f0] {
            let run = FmuRun {
                w,
                f0: amplitude,
                settle: f.settle,
                periods: 8,
                initial: None,
                tolerances: None,
            };
            experiments.push(fmu_experiment(
                f,
                cfg,
                g,
                &run,
                loop_outputs(n),
                Reduce::FirstHarmonic,
            )?);
        }
    }
    let what = "the FMU runs of --samples fmu";
    let outcomes = run_experiments(f, &experiments, what, progress)?;
    let harmonics = |k: usize| match &outcomes[k] {
        Outcome::Harmonics(h, _) => Ok(RunHarmonics::of(h)),
        o => Err(run_failed(what, omegas[k / 2], o)),
    };
    omegas
        .iter()
        .enumerate()
        .map(|(i, &w)| {
            let (road, probed) = (harmonics(2 * i)?, harmonics(2 * i + 1)?);
            let pair = |a: C, b: C, sign: f64| (a * sign / z0, (b - a) * sign / f0);
            let t_y = pair(road.measured, probed.measured, n.measured.1);
            let t_o = Perf::ALL.map(|p| pair(road.perf(p), probed.perf(p), 1.0));
            Ok(LoopSample::from_closed(w, g, t_y, t_o, scale))
        })
        .collect()
}
