//! `qzs tune`: its options, the spec built from them, the front and the scenarios, the report.

use super::units::{force, frequency, length, svg_file};
use super::Common;
use anyhow::{anyhow, bail, Context, Result};
use clap::Args;
use qzs_controller::config::Config;
use qzs_controller::fmu;
use qzs_controller::progress::Progress;
use qzs_controller::table::{Format, Table};
use qzs_controller::tune;
use qzs_controller::tune::samples::FmuNames;
use std::path::PathBuf;

#[derive(Args)]
#[command(allow_negative_numbers = true)]
pub(crate) struct TuneArgs {
    #[command(flatten)]
    common: Common,
    /// Gains to tune: `alpha` (the paper's controller) or `alpha,delta` (also as the FMU names
    /// controller.alpha, controller.delta).
    #[arg(long, value_enum, value_delimiter = ',', num_args = 1.., default_values = ["alpha"])]
    gains: Vec<tune::Gain>,
    /// Search interval of a gain, `name=lo:hi` (repeatable; `alpha`, `delta` or the FMU names).
    #[arg(long, value_name = "NAME=LO:HI")]
    bounds: Vec<String>,
    /// Band of the objective `ω_min,ω_max` [rad/s, or with a unit].
    #[arg(long, value_delimiter = ',', num_args = 1, allow_hyphen_values = true, value_parser = frequency, default_values_t = [tune::DEFAULT_BAND.0, tune::DEFAULT_BAND.1])]
    band: Vec<f64>,
    /// Objective: `peak` (largest body transmissibility) or `rms` (measured on an ISO 8608
    /// road over the band, in time: docs/tuning.md).
    #[arg(long, value_enum, default_value = "peak")]
    objective: tune::view::ObjectiveKind,
    /// Output of the RMS objective: `accel` (body acceleration) or `body` (displacement).
    #[arg(long, value_enum, default_value = "accel")]
    output: tune::samples::Perf,
    /// ISO 8608 road class of the RMS objective (1 = A … 8 = H).
    #[arg(long, default_value_t = 3)]
    road_class: i32,
    /// Vehicle speed of the RMS objective [m/s].
    #[arg(long, default_value_t = 20.0)]
    speed: f64,
    /// Limit on the actuator force amplitude [N, or 1.5kN] (with `rms`: 3σ on the road).
    #[arg(long, value_parser = force)]
    max_force: Option<f64>,
    /// Limit on the suspension travel amplitude [m, or 100mm] (with `rms`: 3σ on the road).
    #[arg(long, value_parser = length)]
    max_travel: Option<f64>,
    /// Limit on the dynamic tyre load amplitude, as a fraction of the static wheel load
    /// (with `rms`: 3σ on the road).
    #[arg(long)]
    max_tyre_load: Option<f64>,
    /// Sampler: `hb` (harmonic balance of the nonlinear model), `linear` or `fmu` (black box).
    #[arg(long, value_enum, default_value = "hb")]
    samples: tune::samples::SamplerKind,
    /// Number of sample frequencies (200 to 5000).
    #[arg(long, default_value_t = tune::MIN_SAMPLES)]
    points: usize,
    /// Number of harmonics (harmonic-balance sampler and verification).
    #[arg(long, default_value_t = qzs_controller::analysis::freq::DEFAULT_HARMONICS)]
    harmonics: usize,
    /// Stop when the objective changes by less than this, relative.
    #[arg(long, default_value_t = tune::DEFAULT_TOLERANCE)]
    tolerance: f64,
    /// Largest number of iterations.
    #[arg(long, default_value_t = tune::DEFAULT_MAX_ITERATIONS)]
    max_iterations: usize,
    /// The .fmu (sampled with `--samples fmu`, and always used for the verification).
    #[arg(long)]
    fmu: Option<PathBuf>,
    /// FMU sampler: the gain parameters `alpha,delta`.
    #[arg(long, value_delimiter = ',', default_values_t = FmuNames::default().gains)]
    fmu_gains: Vec<String>,
    /// FMU sampler: road amplitude and frequency parameters `z0,omega`.
    #[arg(long, value_delimiter = ',', default_values_t = { let n = FmuNames::default(); [n.road_z0, n.road_omega] })]
    fmu_road: Vec<String>,
    /// FMU sampler: the actuator force input.
    #[arg(long, default_value_t = FmuNames::default().force_input)]
    fmu_force_input: String,
    /// FMU sampler: the measured output y (a leading `-` negates it).
    #[arg(long, default_value_t = measured_default(), allow_hyphen_values = true)]
    fmu_measured: String,
    /// FMU sampler: body displacement, body acceleration, suspension travel, tyre deflection.
    #[arg(long, value_delimiter = ',', default_values_t = FmuNames::default().perf)]
    fmu_outputs: Vec<String>,
    /// FMU sampler: settling time per run [s].
    #[arg(long, default_value_t = 40.0)]
    settle: f64,
    /// FMU sampler: run its FMU runs and the verification's on Dask: `local` (a LocalCluster),
    /// `local:N`, or a scheduler address `tcp://HOST:8786`; without a value `$QZS_DASK`, else
    /// `local` (docs/dask.md).
    #[arg(long, num_args = 0..=1, default_missing_value = "")]
    dask: Option<String>,
    /// Also write an SVG plot (transmissibility before/after, the limits' use) to this file.
    #[arg(long, value_name = "FILE.svg", value_parser = svg_file)]
    plot: Option<PathBuf>,
    /// Write the configuration with the tuned gains to this TOML file.
    #[arg(long)]
    write_config: Option<PathBuf>,
    /// Points per tuned gain of the global scan (0: none; default 11 for one gain, 7 for two).
    #[arg(long)]
    scan: Option<usize>,
    /// Tune over states within the sensor's validity limit only (`numerics.validity`).
    #[arg(long)]
    within_validity: bool,
    /// Accept a linear- or FMU-sampler design that is worse than the start on the nonlinear
    /// loop (otherwise that is an error).
    #[arg(long)]
    accept_model_design: bool,
    /// Write every note (scan, iterations, probes, verification details) to this file; the
    /// output then counts them.
    #[arg(long)]
    notes: Option<PathBuf>,
    /// Robust tuning: an operating-point parameter and its values, `name=v1,v2,…`
    /// (repeatable; every combination is a scenario; the worst case is minimised and every
    /// limit held in each), e.g. `--vary road.z0=0.015,0.035 --vary body.m=800,1300`.
    #[arg(long, value_name = "NAME=V1,V2,…")]
    vary: Vec<String>,
    /// Robust tuning over the scenarios of a TOML file: `[[scenario]]` tables of parameter
    /// values (FMU names), for sets that are not a grid.
    #[arg(long)]
    scenarios: Option<PathBuf>,
    /// Also write the JSON report (the `--format json` output) to this file.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Trade-off front: tune at each value of a limit, `max-force=300:3000:10` (limit = lo:hi:
    /// number of values, evenly spaced), and report the optimal objective against it.
    #[arg(long, value_name = "LIMIT=LO:HI:N")]
    sweep: Option<String>,
}

/// Writes the JSON report to `--report` and prints it, or `table`, in the `--format` asked.
pub(crate) fn emit_tune(a: &TuneArgs, json: &str, table: &Table) -> Result<()> {
    if let Some(p) = &a.report {
        std::fs::write(p, format!("{json}\n"))
            .with_context(|| format!("writing {}", p.display()))?;
    }
    match a.common.format {
        Format::Json => println!("{json}"),
        f => print!("{}", table.render(f)),
    }
    Ok(())
}

/// `limit=lo:hi:n` into a limit and its `n` evenly spaced values.
pub(crate) fn sweep_values(text: &str) -> Result<(tune::Limit, Vec<f64>)> {
    let bad = || anyhow!("--sweep {text:?}: expected limit=lo:hi:n, e.g. max-force=300:3000:10");
    let (name, range) = text.split_once('=').ok_or_else(bad)?;
    let limit = [
        tune::Limit::MaxForce,
        tune::Limit::MaxTravel,
        tune::Limit::MaxTyreLoad,
    ]
    .into_iter()
    .find(|l| l.name().replace('_', "-") == name.trim() || l.name() == name.trim())
    .ok_or_else(|| {
        anyhow!("--sweep: {name:?} is not a limit (max-force, max-travel, max-tyre-load)")
    })?;
    let parts: Vec<&str> = range.split(':').collect();
    let [lo, hi, n] = parts.as_slice() else {
        return Err(bad());
    };
    let (lo, hi): (f64, f64) = (
        lo.trim().parse().map_err(|_| bad())?,
        hi.trim().parse().map_err(|_| bad())?,
    );
    let n: usize = n.trim().parse().map_err(|_| bad())?;
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi > lo && (2..=50).contains(&n)) {
        bail!("--sweep {text:?}: need 0 < lo < hi and 2 ≤ n ≤ 50");
    }
    Ok((
        limit,
        (0..n)
            .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
            .collect(),
    ))
}

/// `qzs tune --sweep`: a tuning at each value of the limit, sharing every evaluation; each
/// result verified by harmonic balance with converged H.
pub(crate) fn tune_front(
    a: &TuneArgs,
    cfg: &Config,
    spec: &tune::TuneSpec,
    sweep: &str,
) -> Result<()> {
    let (limit, values) = sweep_values(sweep)?;
    let front = tune::front::front(spec, cfg, limit, &values, Progress::Shown)?;
    let bar = Progress::Shown.spinner("comparison curves: α alone, the linear model's prediction");
    let curves = tune::front::comparison(spec, cfg, limit, &values, &front)?;
    bar.finish_and_clear();
    let report = tune::view::FrontReport {
        limit: limit.name(),
        unit: limit.unit(),
        objective_unit: tune::view::objective_unit(spec),
        gains: spec
            .free
            .iter()
            .map(|g| tune::view::gain_name(spec, *g))
            .collect(),
        set: spec.free.clone(),
        front,
        curves,
    };
    emit_tune(
        a,
        &serde_json::to_string_pretty(&report)?,
        &tune::view::front_table(&report),
    )?;
    if let Some(p) = &a.plot {
        tune::view::plot_front(p, &report)?;
    }
    Ok(())
}

/// `name=v1,v2,…` into a parameter and its values.
pub(crate) fn vary_values(text: &str) -> Result<(String, Vec<f64>)> {
    let bad = || anyhow!("--vary {text:?}: expected name=v1,v2,…, e.g. road.z0=0.015,0.035");
    let (name, values) = text.split_once('=').ok_or_else(bad)?;
    let values: Vec<f64> = values
        .split(',')
        .map(|v| v.trim().parse::<f64>().map_err(|_| bad()))
        .collect::<Result<_>>()?;
    if values.is_empty() || values.iter().any(|v| !v.is_finite()) {
        return Err(bad());
    }
    Ok((name.trim().to_string(), values))
}

/// The scenarios of `--vary` (every combination) and `--scenarios` (a file's list).
pub(crate) fn scenarios(a: &TuneArgs) -> Result<Vec<Vec<(String, f64)>>> {
    let mut out: Vec<Vec<(String, f64)>> = vec![];
    if !a.vary.is_empty() {
        out.push(vec![]);
        for v in &a.vary {
            let (name, values) = vary_values(v)?;
            if out[0].iter().any(|(n, _)| *n == name) {
                bail!("--vary: {name} is named twice");
            }
            let mut next = vec![];
            for s in &out {
                for &x in &values {
                    let mut t = s.clone();
                    t.push((name.clone(), x));
                    next.push(t);
                }
            }
            out = next;
            if out.len() > tune::MAX_SCENARIOS {
                bail!(
                    "--vary: {} scenarios; at most {}",
                    out.len(),
                    tune::MAX_SCENARIOS
                );
            }
        }
    }
    if let Some(p) = &a.scenarios {
        let text = std::fs::read_to_string(p)
            .with_context(|| format!("reading --scenarios {}", p.display()))?;
        out.extend(qzs_controller::config::scenario_file(
            &text,
            &p.display().to_string(),
        )?);
    }
    Ok(out)
}

/// `name=lo:hi` into a gain and its interval.
pub(crate) fn gain_bounds(text: &str) -> Result<(tune::Gain, (f64, f64))> {
    let bad = || anyhow!("--bounds {text:?}: expected name=lo:hi, e.g. alpha=-5e4:3e5");
    let (name, range) = text.split_once('=').ok_or_else(bad)?;
    let gain = tune::Gain::parse(name.trim())
        .ok_or_else(|| anyhow!("--bounds: {name:?} is not a gain (alpha, delta)"))?;
    let (lo, hi) = range.split_once(':').ok_or_else(bad)?;
    Ok((
        gain,
        (
            lo.trim().parse().map_err(|_| bad())?,
            hi.trim().parse().map_err(|_| bad())?,
        ),
    ))
}

pub(crate) fn fmu_names(a: &TuneArgs) -> Result<tune::samples::FmuNames> {
    let pair = |v: &[String], what: &str| -> Result<[String; 2]> {
        <[String; 2]>::try_from(v.to_vec()).map_err(|_| anyhow!("--fmu-{what}: expected two names"))
    };
    let [z0, omega] = pair(&a.fmu_road, "road")?;
    let perf = <[String; 4]>::try_from(a.fmu_outputs.clone()).map_err(|_| {
        anyhow!("--fmu-outputs: expected four names (body, acceleration, travel, tyre deflection)")
    })?;
    let measured = match a.fmu_measured.strip_prefix('-') {
        Some(n) => (n.to_string(), -1.0),
        None => (a.fmu_measured.clone(), 1.0),
    };
    Ok(tune::samples::FmuNames {
        gains: pair(&a.fmu_gains, "gains")?,
        road_z0: z0,
        road_omega: omega,
        force_input: a.fmu_force_input.clone(),
        measured,
        perf,
    })
}

pub(crate) fn tune_spec(a: &TuneArgs, fmu_path: &std::path::Path) -> Result<tune::TuneSpec> {
    let free = a.gains.clone();
    if free.iter().enumerate().any(|(i, g)| free[..i].contains(g)) {
        let names: Vec<_> = free.iter().map(|g| g.name()).collect();
        bail!("--gains: a gain is named twice in {}", names.join(","));
    }
    let mut bounds = tune::Gain::ALL.map(|g| g.default_bounds());
    for b in &a.bounds {
        let (g, r) = gain_bounds(b)?;
        if !free.contains(&g) {
            bail!(
                "--bounds {}: {} is not tuned (add it to --gains); it keeps its configured value",
                g.name(),
                g.name()
            );
        }
        bounds[g.index()] = r;
    }
    let objective = match a.objective {
        tune::view::ObjectiveKind::Peak => tune::Objective::Peak,
        tune::view::ObjectiveKind::Rms => tune::Objective::Rms {
            output: a.output,
            class: a.road_class,
            speed: a.speed,
        },
    };
    let sampler = match a.samples {
        tune::samples::SamplerKind::Hb => tune::samples::Sampler::Hb,
        tune::samples::SamplerKind::Linear => tune::samples::Sampler::Linear,
        tune::samples::SamplerKind::Fmu => {
            let backend = qzs_controller::experiments::Backend::from_option(a.dask.as_deref())
                .map_err(anyhow::Error::msg)?;
            tune::samples::Sampler::Fmu(Box::new(tune::samples::FmuSampler {
                path: fmu_path.to_path_buf(),
                names: fmu_names(a)?,
                settle: a.settle,
                runner: qzs_controller::experiments::Runner::new(backend),
            }))
        }
    };
    if a.dask.is_some() && a.samples != tune::samples::SamplerKind::Fmu {
        anyhow::bail!("--dask runs the FMU runs of --samples fmu; with --samples {} the tuning has none to send", sampler.name());
    }
    let limits = [
        (tune::Limit::MaxForce, a.max_force),
        (tune::Limit::MaxTravel, a.max_travel),
        (tune::Limit::MaxTyreLoad, a.max_tyre_load),
    ];
    let band = match a.band.as_slice() {
        [lo, hi] => (*lo, *hi),
        _ => bail!("--band: expected ω_min,ω_max"),
    };
    let scan = a
        .scan
        .unwrap_or(tune::DEFAULT_SCAN[(free.len().max(1) - 1).min(1)]);
    // The RMS objective is verified on this FMU's own ISO road (the model and the FMU alike).
    if matches!(objective, tune::Objective::Rms { .. })
        && fmu_names(a)? != tune::samples::FmuNames::default()
    {
        bail!("--objective rms runs and verifies on the ISO 8608 road of this project's FMU (road.source = 4); an FMU driven by other variable names (--fmu-gains, --fmu-road, --fmu-outputs, --fmu-measured, --fmu-force-input) has no such road: use --objective peak");
    }
    Ok(tune::TuneSpec {
        free,
        bounds,
        band,
        samples: a.points,
        objective,
        limits: limits
            .into_iter()
            .filter_map(|(l, v)| v.map(|v| (l, v)))
            .collect(),
        sampler,
        harmonics: a.harmonics,
        tolerance: a.tolerance,
        max_iterations: a.max_iterations,
        scan,
        within_validity: a.within_validity,
        scenarios: scenarios(a)?,
    })
}

/// The FMU the result is verified through: the tuned FMU with at least 60 s settling, on the
/// sampler's runner, so that with --dask the verification's runs go to the same cluster
/// through the same client.
fn verification_target(
    a: &TuneArgs,
    path: std::path::PathBuf,
    spec: &tune::TuneSpec,
) -> Result<tune::samples::FmuSampler> {
    Ok(tune::samples::FmuSampler {
        path,
        names: fmu_names(a)?,
        settle: a.settle.max(60.0),
        runner: match &spec.sampler {
            tune::samples::Sampler::Fmu(f) => f.runner.clone(),
            _ => qzs_controller::experiments::Runner::new(
                qzs_controller::experiments::Backend::Threads,
            ),
        },
    })
}

/// The verification of `tuned` by harmonic balance (this project's FMU only) and through
/// `target`; the start's objective by harmonic balance (the sampler's where harmonic balance
/// does not apply); the harmonic-balance evaluation of the result.
fn verify(
    target: &tune::samples::FmuSampler,
    spec: &tune::TuneSpec,
    cfg: &qzs_controller::config::Config,
    tuned: &tune::Tuned,
) -> Result<(
    tune::verify::Verification,
    f64,
    Option<tune::evaluate::Evaluation>,
)> {
    let ours = target.names == tune::samples::FmuNames::default();
    let (hb, hb_eval) = if ours {
        let (c, e) = tune::verify::hb_check(spec, cfg, &tuned.gains(), Some(&tuned.best))?;
        (c, Some(e))
    } else {
        (tune::verify::Check { objective: f64::NAN, peak_omega: f64::NAN, max_force: f64::NAN, max_travel: f64::NAN, max_tyre_load: f64::NAN, points: 0, runs: vec![], notes: vec!["skipped: harmonic balance verifies this project's model, and the FMU is driven by other variable names".into()], realisation: None }, None)
    };
    let hb_before = match (&spec.sampler, ours) {
        (tune::samples::Sampler::Hb, _) => tuned.start.objective,
        (_, true) => {
            tune::verify::hb_check(spec, cfg, &tuned.start.gains, None)?
                .0
                .objective
        }
        (_, false) => tuned.start.objective,
    };
    let fmu = tune::verify::fmu_check(target, spec, cfg, &tuned.gains(), hb_eval.as_ref())?;
    Ok((tune::verify::Verification { hb, fmu }, hb_before, hb_eval))
}

pub(crate) fn cmd_tune(a: TuneArgs) -> Result<()> {
    let cfg = a.common.config()?;
    let path = fmu::locate(a.fmu.as_deref())?;
    let spec = tune_spec(&a, &path)?;
    spec.validate(&cfg)?;
    for (p, option) in [
        (&a.plot, "--plot"),
        (&a.write_config, "--write-config"),
        (&a.notes, "--notes"),
    ] {
        if let Some(p) = p {
            tune::view::check_writable(p, option)?;
        }
    }
    if let Some(sweep) = &a.sweep {
        return tune_front(&a, &cfg, &spec, sweep);
    }
    let tuned = tune::tune(&spec, &cfg, Progress::Shown)?;
    let bar = Progress::Shown.spinner("verifying by harmonic balance and through the FMU");
    let target = verification_target(&a, path, &spec)?;
    let (verification, hb_before, hb_eval) = verify(&target, &spec, &cfg, &tuned)?;
    bar.finish_and_clear();
    let report = tune::view::report(
        &spec,
        &tuned,
        verification,
        hb_before,
        a.accept_model_design,
    );
    let mut table = tune::view::table(&report);
    if let Some(p) = &a.notes {
        let notes = tune::view::long_notes(&report);
        std::fs::write(p, notes.join("\n") + "\n")
            .with_context(|| format!("writing {}", p.display()))?;
        table.notes.push(format!(
            "{} notes (scan, steps, probes, verification details) written to {}",
            notes.len(),
            p.display()
        ));
    } else {
        table.notes.extend(tune::view::long_notes(&report));
    }
    emit_tune(&a, &serde_json::to_string_pretty(&report)?, &table)?;
    if let Some(p) = &a.plot {
        tune::view::plot_result(p, &spec, &cfg, &tuned, hb_eval.as_ref())?;
    }
    if let Some(p) = &a.write_config {
        tune::view::write_config(p, &cfg, &tuned.gains())?;
    }
    if tuned.stop == tune::StopReason::IterationLimit {
        bail!("the search did not converge in {} steps: the best verified point found is reported above (α = {:.3} N/m, δ = {:.3} N·s/m); raise --max-iterations or loosen --tolerance", spec.max_iterations, tuned.gains()[0], tuned.gains()[1]);
    }
    if !report.errors.is_empty() {
        bail!("the result is not valid:\n  {}", report.errors.join("\n  "));
    }
    Ok(())
}

/// `--fmu-measured`'s default: the sampler's default measured output with its sign.
fn measured_default() -> String {
    let (name, sign) = FmuNames::default().measured;
    if sign < 0.0 {
        format!("-{name}")
    } else {
        name
    }
}
