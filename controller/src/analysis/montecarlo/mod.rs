//! `qzs montecarlo`: the robustness of one design over parameter spread. Each draw sets the
//! spread parameters (see [`spread`]) and runs the car with the design's gains and passive
//! (α = δ = 0) through the FMU. On the harmonic road (the default): at the band's sample
//! frequencies (steady-state runs, as `qzs run`), per draw and variant the largest |X2|/z0
//! (first harmonic of body.x over the road amplitude), actuator force, suspension travel and
//! dynamic tyre load over those frequencies. On an ISO 8608 road (`road`): one run per variant
//! on the draw's own road realisation (`road.seed` = the configured seed + the draw's index),
//! the RMS body acceleration and the 3σ force, travel and tyre load, as the tuner's RMS
//! objective measures them ([`crate::tune::road`]). Experiments run on the threads or the Dask back-end
//! ([`crate::experiments`]); draws are written to the draws file as they complete, and a
//! resumed run skips the draws the file holds.

pub mod draws;
pub mod spread;

use crate::analysis::error::{refuse, Result};
use crate::analysis::run::Measured;
use crate::config::Config;
use crate::experiments::{
    run_all, Assignments, Backend, Experiment, Measurement, Outcome, RoadOutput,
};
use crate::progress::Progress;
use crate::tune::road::{self, IsoRoad};
use crate::tune::samples::{Perf, Scale};
use crate::tune::Limit;
use nalgebra::Complex;
use qzs_model::variables::Var;
pub use spread::{Dist, Spread};
use std::path::PathBuf;

/// Largest number of draws accepted.
pub const MAX_DRAWS: usize = 1_000_000;
/// Parameters each run sets itself, which a spread must not draw.
pub const SET_BY_RUN: [Var; 3] = [Var::RoadOmega, Var::Alpha, Var::Delta];

/// Largest number of band frequencies.
pub const MAX_POINTS: usize = 200;

/// What to run.
#[derive(Clone, Debug)]
pub struct MonteCarloSpec {
    /// The parameters' distributions.
    pub spread: Spread,
    /// Number of draws.
    pub draws: usize,
    /// Seed of the draws.
    pub seed: u64,
    /// Road frequencies of the steady-state runs [rad/s].
    pub omegas: Vec<f64>,
    /// Settling time of each run [s].
    pub settle: f64,
    /// Periods measured.
    pub periods: usize,
    /// Limits whose probability of being broken is reported.
    pub limits: Vec<(Limit, f64)>,
    /// Where the experiments run.
    pub backend: Backend,
    /// The FMU.
    pub fmu: PathBuf,
    /// The ISO 8608 road of road runs (`None`: steady-state runs on the harmonic road at
    /// `omegas`).
    pub road: Option<IsoRoad>,
}

impl MonteCarloSpec {
    /// Refuses nonsense before anything runs.
    pub fn validate(&self) -> Result<()> {
        if self.draws == 0 || self.draws > MAX_DRAWS {
            refuse!("--draws {}: give 1 to {MAX_DRAWS}", self.draws);
        }
        if let Some(road) = &self.road {
            self.validate_road(road)?;
        } else if self.omegas.len() < 2 || self.omegas.len() > MAX_POINTS {
            refuse!(
                "--points {}: give 2 to {MAX_POINTS} band frequencies (both ends of --band are sampled)",
                self.omegas.len()
            );
        }
        if let Some((name, _)) = self
            .spread
            .entries
            .iter()
            .find(|(n, _)| SET_BY_RUN.iter().any(|v| v.name() == n))
        {
            refuse!("the spread draws {name}, which every run sets itself (road.omega is the band frequency; controller.alpha and controller.delta are the design's gains from --config or --set, and 0 for passive): leave it out of the spread");
        }
        // The band's ends (the frequencies between them lie within).
        let band: Vec<f64> = match &self.road {
            Some(r) => vec![r.band.0, r.band.1],
            None => self
                .omegas
                .first()
                .into_iter()
                .chain(self.omegas.last())
                .copied()
                .collect(),
        };
        if let Some(w) = band
            .iter()
            .find(|w| !(w.is_finite() && **w > 0.0 && **w <= crate::analysis::run::MAX_OMEGA))
        {
            refuse!(
                "--band: frequency {w} rad/s is outside (0, {}]",
                crate::analysis::run::MAX_OMEGA
            );
        }
        if !(self.settle.is_finite() && (1.0..=3600.0).contains(&self.settle)) {
            refuse!("--settle {}: give 1 to 3600 s", self.settle);
        }
        if !(1..=1000).contains(&self.periods) {
            refuse!("--periods {}: give 1 to 1000", self.periods);
        }
        if let Some((l, v)) = self
            .limits
            .iter()
            .find(|(_, v)| !(v.is_finite() && *v > 0.0))
        {
            refuse!(
                "--{}: {v} must be a positive number",
                l.name().replace('_', "-")
            );
        }
        Ok(())
    }

    /// The checks of a run on the ISO road.
    fn validate_road(&self, road: &IsoRoad) -> Result<()> {
        let set: Vec<Var> = std::iter::once(Var::RoadSeed)
            .chain(road::SET_BY_OPTIONS)
            .collect();
        if let Some((name, _)) = self
            .spread
            .entries
            .iter()
            .find(|(n, _)| set.iter().any(|v| v.name() == n))
        {
            refuse!("the spread draws {name}, which --objective rms sets itself (the ISO road of --road-class, --speed and --band; road.seed is the configured seed plus the draw's index): leave it out of the spread");
        }
        if !(1..=8).contains(&road.class) {
            refuse!("--road-class {}: give 1 (A) to 8 (H)", road.class);
        }
        if !(road.speed.is_finite() && road.speed > 0.0 && road.speed <= 200.0) {
            refuse!("--speed must be in (0, 200] m/s, got {}", road.speed);
        }
        Ok(())
    }
}

/// The largest values of one variant over the band (on the ISO road: its RMS and 3σ values),
/// in one draw.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quantities {
    /// Largest |X2|/z0 [-] (on the ISO road: RMS body acceleration [m/s²]).
    pub objective: f64,
    /// Largest actuator force amplitude [N].
    pub force: f64,
    /// Largest suspension travel amplitude [m].
    pub travel: f64,
    /// Largest dynamic tyre load over the static wheel load [-].
    pub tyre_load: f64,
}

/// A reported quantity: name, unit, and how to read it.
pub type Quantity = (&'static str, &'static str, fn(&Quantities) -> f64);

/// The quantities in report order (harmonic road).
pub const QUANTITIES: [Quantity; 4] = [
    ("peak", "|X2|/z0", |q| q.objective),
    ("force", "N", |q| q.force),
    ("travel", "m", |q| q.travel),
    ("tyre_load", "× static", |q| q.tyre_load),
];

/// The quantities in report order on the ISO road (3σ: a Gaussian response exceeds it 0.27 %
/// of the time).
pub const ROAD_QUANTITIES: [Quantity; 4] = [
    ("rms_accel", "m/s2", |q| q.objective),
    ("force", "N (3σ)", |q| q.force),
    ("travel", "m (3σ)", |q| q.travel),
    ("tyre_load", "× static (3σ)", |q| q.tyre_load),
];

impl MonteCarloSpec {
    /// The quantities this run reports, in order.
    pub fn quantities(&self) -> &'static [Quantity; 4] {
        if self.road.is_some() {
            &ROAD_QUANTITIES
        } else {
            &QUANTITIES
        }
    }
}

impl Quantities {
    /// Its value of limit `l`.
    pub fn limit_value(&self, l: Limit) -> f64 {
        match l {
            Limit::MaxForce => self.force,
            Limit::MaxTravel => self.travel,
            Limit::MaxTyreLoad => self.tyre_load,
        }
    }
}

/// One draw's result.
#[derive(Clone, Debug, PartialEq)]
pub struct Draw {
    /// Its index.
    pub index: usize,
    /// The spread parameters' values, in [`Spread::entries`] order.
    pub values: Vec<f64>,
    /// Design and passive, or the first failure's message.
    pub outcome: std::result::Result<(Quantities, Quantities), String>,
    /// The first warning the FMU logged in the draw's runs (in run order), if any.
    pub warning: Option<String>,
}

/// Everything a run gave.
#[derive(Clone, Debug)]
pub struct MonteCarlo {
    /// Every draw, by index.
    pub draws: Vec<Draw>,
    /// Draws taken from the draws file of an earlier run (`--resume`).
    pub resumed: usize,
    /// The back-end's name.
    pub backend: String,
}

/// The experiments of draw `index` with `values` (spread parameters in order): design then
/// passive, each at every band frequency or (on the ISO road) one road run each.
fn experiments_of(
    spec: &MonteCarloSpec,
    cfg: &Config,
    assignments: &Assignments,
    (index, values): (usize, &[f64]),
) -> Vec<Experiment> {
    match &spec.road {
        Some(road) => road_experiments(spec, cfg, road, (index, values)),
        None => band_experiments(spec, assignments, values),
    }
}

/// [`experiments_of`] on the harmonic road.
fn band_experiments(
    spec: &MonteCarloSpec,
    (reals, integers): &Assignments,
    values: &[f64],
) -> Vec<Experiment> {
    let mut base = reals.clone();
    base.extend(
        spec.spread
            .entries
            .iter()
            .zip(values)
            .map(|((n, _), v)| (n.clone(), *v)),
    );
    let passive = [
        (Var::Alpha.name().to_string(), 0.0),
        (Var::Delta.name().to_string(), 0.0),
    ];
    [vec![], passive.to_vec()]
        .into_iter()
        .flat_map(|gains| {
            let reals: Vec<(String, f64)> = base.iter().cloned().chain(gains).collect();
            spec.omegas.iter().map(move |&omega| Experiment {
                reals: reals.clone(),
                integers: integers.clone(),
                omega,
                settle: spec.settle,
                periods: spec.periods,
                measurement: Measurement::Steady,
            })
        })
        .collect()
}

/// The road seed of draw `index`: the configured `road.seed` plus the index (wrapping within
/// the parameter's range), so that design and passive meet the same realisation and draw k
/// the same whatever the back-end or resume.
pub fn road_seed(cfg: &Config, index: usize) -> i32 {
    let base = cfg.value(Var::RoadSeed.name()).unwrap_or(1.0) as i64;
    ((base + index as i64) % i32::MAX as i64) as i32
}

/// [`experiments_of`] on the ISO road: the draw's configuration (its values set on `cfg`)
/// with the road's parameters and the draw's road seed, design then passive.
fn road_experiments(
    spec: &MonteCarloSpec,
    cfg: &Config,
    road: &IsoRoad,
    (index, values): (usize, &[f64]),
) -> Vec<Experiment> {
    let mut c = cfg.clone();
    for ((name, _), v) in spec.spread.entries.iter().zip(values) {
        // A value the model refuses is the FMU's to refuse: the run carries it as set.
        let _ = c.set_value(name, *v);
    }
    let _ = c.set_value(Var::RoadSeed.name(), road_seed(cfg, index) as f64);
    let c = road.config(&c).unwrap_or(c);
    let (mut reals, integers) = Experiment::assignments_of(&c);
    for ((name, _), v) in spec.spread.entries.iter().zip(values) {
        if !reals.iter().any(|(n, _)| n == name) && !integers.iter().any(|(n, _)| n == name) {
            reals.push((name.clone(), *v));
        }
    }
    // The tyre statistic's scale; a draw the model refuses fails through its runs.
    let scale = Scale::of_config(&c).unwrap_or(Scale {
        z0: 1.0,
        wheel_load: 1.0,
        tyre: (0.0, 0.0),
    });
    let outputs: Vec<RoadOutput> = road::statistics(Perf::Accel, &scale)
        .into_iter()
        .map(|(_, o)| o)
        .collect();
    let (step, samples) = road::sampling(road);
    let passive = [
        (Var::Alpha.name().to_string(), 0.0),
        (Var::Delta.name().to_string(), 0.0),
    ];
    [vec![], passive.to_vec()]
        .into_iter()
        .map(|gains| Experiment {
            reals: reals.iter().cloned().chain(gains).collect(),
            integers: integers.clone(),
            omega: 0.0,
            settle: spec.settle,
            periods: 0,
            measurement: Measurement::Road {
                outputs: outputs.clone(),
                step,
                measure: (samples - 1) as f64 * step,
            },
        })
        .collect()
}

/// The scale (road amplitude, static wheel load, tyre) of draw `values`, `None` where the
/// model refuses a value (the FMU's refusal is then the draw's result).
fn scale_of(spec: &MonteCarloSpec, cfg: &Config, values: &[f64]) -> Option<Scale> {
    let mut c = cfg.clone();
    for ((name, _), v) in spec.spread.entries.iter().zip(values) {
        c.set_value(name, *v).ok()?;
    }
    Scale::of_config(&c).ok()
}

/// The largest quantities over the band of one variant's measurements.
fn quantities(scale: &Scale, omegas: &[f64], m: &[Measured]) -> Quantities {
    let max = |f: &dyn Fn(&Measured, f64) -> f64| {
        m.iter()
            .zip(omegas)
            .map(|(m, &w)| f(m, w))
            .fold(0.0, f64::max)
    };
    Quantities {
        objective: max(&|m, _| m.body.amplitude / scale.z0),
        force: max(&|m, _| m.force.amplitude),
        travel: max(&|m, _| m.travel.amplitude),
        tyre_load: max(&|m, w| scale.tyre_load(w, Complex::new(m.tyre.amplitude, 0.0))),
    }
}

/// One variant's quantities from its road run's statistics ([`road::statistics`] order).
fn road_quantities(stats: &[f64]) -> Quantities {
    let r = road::RoadRun::of_statistics(stats, f64::NAN);
    Quantities {
        objective: r.rms,
        force: r.max_force,
        travel: r.max_travel,
        tyre_load: r.max_tyre_load,
    }
}

/// A draw from its experiments' outcomes (design then passive, each over the band).
fn draw_of(
    spec: &MonteCarloSpec,
    cfg: &Config,
    index: usize,
    values: Vec<f64>,
    outcomes: Vec<Outcome>,
) -> Draw {
    let (mut measured, mut roads) = (vec![], vec![]);
    let (mut failure, mut warning) = (None, None);
    for o in outcomes {
        let warnings = match o {
            Outcome::Measured(m, warnings) if spec.road.is_none() => {
                measured.push(m);
                warnings
            }
            Outcome::Road(r, warnings) if spec.road.is_some() && r.len() == 4 => {
                roads.push(r);
                warnings
            }
            other => {
                failure = failure.or(Some(other.unexpected()));
                vec![]
            }
        };
        if warning.is_none() {
            warning = warnings.into_iter().next();
        }
    }
    let outcome = match (failure, scale_of(spec, cfg, &values)) {
        (Some(why), _) => Err(why),
        (None, None) => Err("the model refuses a drawn value".to_string()),
        (None, Some(_)) if spec.road.is_some() => {
            Ok((road_quantities(&roads[0]), road_quantities(&roads[1])))
        }
        (None, Some(scale)) => {
            let n = spec.omegas.len();
            Ok((
                quantities(&scale, &spec.omegas, &measured[..n]),
                quantities(&scale, &spec.omegas, &measured[n..]),
            ))
        }
    };
    Draw {
        index,
        values,
        outcome,
        warning,
    }
}

/// Runs the draws not in `done` (from an earlier run's draws file), calling `on_draw` with each
/// draw as it completes; returns every draw by index.
pub fn run(
    spec: &MonteCarloSpec,
    cfg: &Config,
    done: Vec<Draw>,
    progress: Progress,
    mut on_draw: impl FnMut(&Draw) -> Result<()>,
) -> Result<MonteCarlo> {
    spec.validate()?;
    let resumed = done.len();
    if let Some(d) = done
        .iter()
        .max_by_key(|d| d.index)
        .filter(|d| d.index >= spec.draws)
    {
        refuse!(
            "--resume: the draws file holds draw {}, beyond --draws {}: give --draws {} or more (nothing is dropped from the file)",
            d.index,
            spec.draws,
            d.index + 1
        );
    }
    let mut have: Vec<Option<Draw>> = vec![None; spec.draws];
    for d in done {
        let index = d.index;
        have[index] = Some(d);
    }
    let todo: Vec<usize> = (0..spec.draws).filter(|&k| have[k].is_none()).collect();
    let bar = progress.rate_bar("montecarlo", todo.len(), "draws");
    let mut write_error = None;
    // In chunks, so that memory does not grow with the number of draws.
    for chunk in todo.chunks(CHUNK) {
        run_chunk(spec, cfg, chunk, &mut |d| {
            if write_error.is_none() {
                write_error = on_draw(&d).err();
            }
            let index = d.index;
            have[index] = Some(d);
            bar.inc(1);
        })?;
    }
    bar.finish_and_clear();
    if let Some(e) = write_error {
        return Err(e);
    }
    Ok(MonteCarlo {
        draws: have.into_iter().flatten().collect(),
        resumed,
        backend: spec.backend.name(),
    })
}

/// Draws run in one call of the experiment runner (at most 32 000 experiments at 16 band
/// frequencies).
const CHUNK: usize = 1000;

/// Runs the draws `indices`, passing each draw to `done` as its last experiment arrives.
fn run_chunk(
    spec: &MonteCarloSpec,
    cfg: &Config,
    indices: &[usize],
    done: &mut dyn FnMut(Draw),
) -> Result<()> {
    let base = |name: &str| cfg.value(name).unwrap_or(f64::NAN);
    let per_draw = if spec.road.is_some() {
        2
    } else {
        2 * spec.omegas.len()
    };
    let assignments = Experiment::assignments_of(cfg);
    let values: Vec<Vec<f64>> = indices
        .iter()
        .map(|&k| spec.spread.draw(spec.seed, k, base))
        .collect();
    let experiments: Vec<Experiment> = indices
        .iter()
        .zip(&values)
        .flat_map(|(&k, v)| experiments_of(spec, cfg, &assignments, (k, v)))
        .collect();
    let mut outcomes: Vec<Vec<Option<Outcome>>> = vec![vec![None; per_draw]; indices.len()];
    let mut remaining = vec![per_draw; indices.len()];
    run_all(&spec.fmu, &experiments, &spec.backend, |i, outcome| {
        let (slot, j) = (i / per_draw, i % per_draw);
        outcomes[slot][j] = Some(outcome);
        remaining[slot] -= 1;
        if remaining[slot] == 0 {
            let got = std::mem::take(&mut outcomes[slot])
                .into_iter()
                .flatten()
                .collect();
            done(draw_of(spec, cfg, indices[slot], values[slot].clone(), got));
        }
    })?;
    Ok(())
}

/// Percentiles and mean of one quantity over the successful draws.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Stats {
    /// 5th percentile.
    pub p5: f64,
    /// Median.
    pub p50: f64,
    /// 95th percentile.
    pub p95: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Mean.
    pub mean: f64,
}

impl Stats {
    /// Of `values` (not empty): percentiles by linear interpolation between order statistics.
    pub fn of(mut values: Vec<f64>) -> Stats {
        values.sort_by(f64::total_cmp);
        let q = |p: f64| {
            let x = p * (values.len() - 1) as f64;
            let (i, f) = (x.floor() as usize, x - x.floor());
            let next = values[(i + 1).min(values.len() - 1)];
            values[i] + f * (next - values[i])
        };
        Stats {
            p5: q(0.05),
            p50: q(0.5),
            p95: q(0.95),
            p99: q(0.99),
            mean: values.iter().sum::<f64>() / values.len() as f64,
        }
    }
}

impl MonteCarlo {
    /// The successful draws' quantities: design and passive.
    pub fn successful(&self) -> Vec<(Quantities, Quantities)> {
        self.draws
            .iter()
            .filter_map(|d| d.outcome.clone().ok())
            .collect()
    }

    /// Number of draws whose runs logged an FMU warning, and the first such draw.
    pub fn warned(&self) -> (usize, Option<&Draw>) {
        let w = self.draws.iter().filter(|d| d.warning.is_some());
        (w.clone().count(), w.clone().next())
    }

    /// Successful draws whose dynamic tyre load (largest amplitude, or 3σ on the ISO road)
    /// exceeds the static wheel load: (design, passive). The wheel would lift off there, which
    /// the linear tyre (it pulls on the road) does not represent.
    pub fn lifting_off(&self) -> (usize, usize) {
        let ok = self.successful();
        let count =
            |f: &dyn Fn(&(Quantities, Quantities)) -> f64| ok.iter().filter(|q| f(q) > 1.0).count();
        (count(&|q| q.0.tyre_load), count(&|q| q.1.tyre_load))
    }

    /// Number of failed draws.
    pub fn failed(&self) -> usize {
        self.draws.iter().filter(|d| d.outcome.is_err()).count()
    }

    /// Stats of each quantity for design (`design = true`) or passive; `None` without a
    /// successful draw.
    pub fn stats(&self, design: bool) -> Option<Vec<Stats>> {
        let ok = self.successful();
        if ok.is_empty() {
            return None;
        }
        let pick = |q: &(Quantities, Quantities)| if design { q.0 } else { q.1 };
        Some(
            QUANTITIES
                .iter()
                .map(|(_, _, f)| Stats::of(ok.iter().map(|q| f(&pick(q))).collect()))
                .collect(),
        )
    }

    /// The fraction of successful draws in which `l` above `limit` is broken: (design, passive).
    pub fn broken(&self, l: Limit, limit: f64) -> Option<(f64, f64)> {
        let ok = self.successful();
        if ok.is_empty() {
            return None;
        }
        let n = ok.len() as f64;
        let count = |f: &dyn Fn(&(Quantities, Quantities)) -> f64| {
            ok.iter().filter(|q| f(q) > limit).count() as f64 / n
        };
        Some((
            count(&|q| q.0.limit_value(l)),
            count(&|q| q.1.limit_value(l)),
        ))
    }
}
