//! `qzs`: the command-line front end. One function per subcommand; each builds its analysis'
//! spec type (whose `validate` holds the checks), runs it and renders the typed result.
//!
//! Every analysis takes `--config FILE` (TOML with the FMU's parameter names and a
//! `[numerics]` table), `--set name=value` and `--format table|csv|json`; the ones that draw take
//! `--plot FILE.svg`. Commands that run the FMU find it with `--fmu`, `$QZS_FMU`, beside the
//! executable or in `target/fmu/` (they never build it).

#![forbid(unsafe_code)]

use anyhow::{anyhow, bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use qzs_controller::analysis::{accuracy, design, force, freq, run, simulate};
use qzs_controller::config::Config;
use qzs_controller::fmu::{self, Fmu, MessageLog};
use qzs_controller::plants::{output_named, Param, PlantSystem};
use qzs_controller::plot::{line_plot, panels_by_unit, plot, plot_panels, PlotSpec, Style};
use qzs_controller::progress::Progress;
use qzs_controller::table::{Format, Table};
use qzs_controller::tune;
use qzs_controller::views;
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "qzs",
    version,
    about = "QZS vibration sensor: FMU, harmonic balance and design tools"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Options every analysis takes.
#[derive(Args, Clone)]
struct Common {
    /// Parameter set (TOML, FMU variable names: `[sensor] lambda0 = 0.28`; `[numerics]` for
    /// the numerical settings).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Override one parameter, e.g. `--set sensor.lambda0=0.28` (repeatable).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    set: Vec<String>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Table)]
    format: Format,
}

impl Common {
    fn config(&self) -> Result<Config> {
        Config::from_sources(self.config.as_deref(), &self.set)
    }

    fn emit(&self, table: &Table) {
        print!("{}", table.render(self.format));
    }
}

/// A frequency: a number in rad/s, or with a unit, `5.5rad/s` or `0.9Hz`.
fn frequency(s: &str) -> Result<f64, String> {
    let t = s.trim();
    let (number, factor) = if let Some(v) = t.strip_suffix("Hz").or_else(|| t.strip_suffix("hz")) {
        (v, 2.0 * std::f64::consts::PI)
    } else {
        (t.strip_suffix("rad/s").unwrap_or(t), 1.0)
    };
    number
        .trim()
        .parse::<f64>()
        .map(|v| v * factor)
        .map_err(|_| {
            format!("{s:?} is not a frequency (a number in rad/s, or with a unit: 5.5rad/s, 0.9Hz)")
        })
}

/// A number with an optional unit from `units` (suffix, factor to the base unit), the longest
/// suffix tried first.
fn with_unit(s: &str, units: &[(&str, f64)], what: &str) -> Result<f64, String> {
    let t = s.trim();
    let (number, factor) = units
        .iter()
        .find_map(|(u, f)| t.strip_suffix(u).map(|n| (n, *f)))
        .unwrap_or((t, 1.0));
    let names: Vec<&str> = units.iter().map(|(u, _)| *u).collect();
    number
        .trim()
        .parse::<f64>()
        .map(|v| v * factor)
        .map_err(|_| {
            format!(
                "{s:?} is not {what} (a number, or with a unit: {})",
                names.join(", ")
            )
        })
}

/// A force [N], or with a unit: `300N`, `1.5kN`.
fn force(s: &str) -> Result<f64, String> {
    with_unit(s, &[("kN", 1e3), ("N", 1.0)], "a force in N")
}

/// A length [m], or with a unit: `0.1m`, `100mm`, `10cm`.
fn length(s: &str) -> Result<f64, String> {
    with_unit(
        s,
        &[("mm", 1e-3), ("cm", 1e-2), ("m", 1.0)],
        "a length in m",
    )
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
struct RunArgs {
    #[command(flatten)]
    common: Common,
    /// The .fmu to run (default: `$QZS_FMU`, beside the executable, or target/fmu/).
    #[arg(long)]
    fmu: Option<PathBuf>,
    /// Feedback gains α [N/m] (comma- or space-separated; default: the configured
    /// controller.alpha when the config sets it, else 0 and 2000).
    #[arg(long, value_delimiter = ',', num_args = 1..)]
    alpha: Vec<f64>,
    /// Road frequencies [rad/s, or with a unit: 0.9Hz] (comma- or space-separated).
    #[arg(long, value_delimiter = ',', num_args = 1.., value_parser = frequency, default_values_t = [2.0, 4.0, 5.0, 5.5, 6.0, 7.0, 9.0, 12.0, 20.0, 35.0])]
    omega: Vec<f64>,
    /// Road amplitude z0 [m] (default: the configured road.z0).
    #[arg(long)]
    z0: Option<f64>,
    /// Settling time before measuring [s].
    #[arg(long, default_value_t = 100.0)]
    settle: f64,
    /// Periods measured.
    #[arg(long, default_value_t = 8)]
    periods: usize,
    /// Also run gains whose loop is unstable at rest (refused otherwise): the motion is
    /// reported as not settled unless it settles on a periodic state.
    #[arg(long)]
    transient: bool,
}

#[derive(Args)]
struct DesignArgs {
    #[command(flatten)]
    common: Common,
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
struct ForceArgs {
    #[command(flatten)]
    common: Common,
    /// Pre-compressions λ0 [m] (default: the configured one).
    #[arg(long, value_delimiter = ',', num_args = 1..)]
    lambda0: Vec<f64>,
    /// Largest stroke [m].
    #[arg(long, default_value_t = 0.15)]
    u_max: f64,
    /// Points per curve.
    #[arg(long, default_value_t = 31)]
    points: usize,
    /// Also write an SVG plot to this file.
    #[arg(long)]
    plot: Option<PathBuf>,
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
struct FreqArgs {
    #[command(flatten)]
    common: Common,
    /// Continuation parameter.
    #[arg(long, value_enum, default_value_t = Param::Omega)]
    param: Param,
    /// Start value (default: 1 rad/s for omega, z0/10 for z0, λ0*/2 for lambda0, 0 for alpha;
    /// frequencies also as 0.5Hz).
    #[arg(long)]
    from: Option<String>,
    /// End value (default: 40 rad/s, 2·z0, λ0*, 10000 N/m).
    #[arg(long)]
    to: Option<String>,
    /// Number of harmonics H (default: chosen automatically from 5 up until the check with
    /// two more harmonics changes no amplitude by more than 0.1 %)
    #[arg(long)]
    harmonics: Option<usize>,
    /// Outputs (FMU names; the first measures the sweeps).
    #[arg(long, value_delimiter = ',', num_args = 1.., default_values_t = ["body.x".to_string(), "sensor.u".to_string()])]
    outputs: Vec<String>,
    /// One curve per feedback gain α [N/m] (default: the configured α).
    #[arg(long, value_delimiter = ',', num_args = 1..)]
    alpha: Vec<f64>,
    /// Skip the Floquet stability (and the sweeps).
    #[arg(long)]
    no_stability: bool,
    /// Also write an SVG plot to this file.
    #[arg(long)]
    plot: Option<PathBuf>,
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
struct AccuracyArgs {
    #[command(flatten)]
    common: Common,
    /// Frequency grid: from,to,count [rad/s, or with a unit: 1Hz].
    #[arg(long, value_delimiter = ',', num_args = 1.., default_values = ["5", "60", "12"])]
    omega: Vec<String>,
    /// Road amplitudes z0 [m].
    #[arg(long, value_delimiter = ',', num_args = 1.., default_values_t = [0.001, 0.003, 0.005])]
    z0: Vec<f64>,
    /// Pre-compressions λ0 [m].
    #[arg(long, value_delimiter = ',', num_args = 1.., default_values_t = [0.25, 0.28, 0.3])]
    lambda0: Vec<f64>,
    /// Number of harmonics H (default: chosen per (z0, λ0) from 5 up by the convergence check).
    #[arg(long)]
    harmonics: Option<usize>,
    /// Amplitude ratio error tolerance (fraction).
    #[arg(long, default_value_t = 0.05)]
    tolerance: f64,
    /// Also write an SVG plot to this file.
    #[arg(long)]
    plot: Option<PathBuf>,
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
struct SimulateArgs {
    #[command(flatten)]
    common: Common,
    /// The .fmu to run (default: `$QZS_FMU`, beside the executable, or target/fmu/).
    #[arg(long)]
    fmu: Option<PathBuf>,
    /// Stop time [s].
    #[arg(long, default_value_t = 10.0)]
    stop: f64,
    /// Communication step [s] (the last step is shortened to end at --stop).
    #[arg(long, default_value_t = 0.01)]
    step: f64,
    /// Outputs (FMU names).
    #[arg(long, value_delimiter = ',', num_args = 1.., default_values_t = ["body.x".to_string(), "sensor.u".to_string(), "sensor.x_est".to_string(), "road.z".to_string()])]
    outputs: Vec<String>,
    /// Road profile for road.source = 0: CSV with columns time [s], z [m], interpolated linearly
    /// and held over each communication step at its mid-step value (within a step the road's
    /// rate is zero, so damping to the road sees no road velocity).
    #[arg(long)]
    road_csv: Option<PathBuf>,
    /// Also write an SVG plot to this file.
    #[arg(long)]
    plot: Option<PathBuf>,
}

#[derive(Args)]
struct FiguresArgs {
    /// Output folder.
    #[arg(long, default_value = "target/figures")]
    out: PathBuf,
    /// The .fmu to run (default: `$QZS_FMU`, beside the executable, or target/fmu/).
    #[arg(long)]
    fmu: Option<PathBuf>,
    /// Number of harmonics H (default: chosen per curve from 5 up by the convergence check).
    #[arg(long)]
    harmonics: Option<usize>,
    /// Config file whose `[numerics]` table sets the numerical settings.
    #[arg(long)]
    config: Option<PathBuf>,
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
struct TuneArgs {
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
    #[arg(long, value_delimiter = ',', num_args = 1.., value_parser = frequency, default_values = ["1", "40"])]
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
    #[arg(long, default_value_t = 200)]
    points: usize,
    /// Number of harmonics (harmonic-balance sampler and verification).
    #[arg(long, default_value_t = 5)]
    harmonics: usize,
    /// Stop when the objective changes by less than this, relative.
    #[arg(long, default_value_t = 1e-4)]
    tolerance: f64,
    /// Largest number of iterations.
    #[arg(long, default_value_t = 100)]
    max_iterations: usize,
    /// The .fmu (sampled with `--samples fmu`, and always used for the verification).
    #[arg(long)]
    fmu: Option<PathBuf>,
    /// FMU sampler: the gain parameters `alpha,delta`.
    #[arg(long, value_delimiter = ',', default_values = ["controller.alpha", "controller.delta"])]
    fmu_gains: Vec<String>,
    /// FMU sampler: road amplitude and frequency parameters `z0,omega`.
    #[arg(long, value_delimiter = ',', default_values = ["road.z0", "road.omega"])]
    fmu_road: Vec<String>,
    /// FMU sampler: the actuator force input.
    #[arg(long, default_value = "actuator.f_ext")]
    fmu_force_input: String,
    /// FMU sampler: the measured output y (a leading `-` negates it).
    #[arg(long, default_value = "-sensor.u", allow_hyphen_values = true)]
    fmu_measured: String,
    /// FMU sampler: body displacement, body acceleration, suspension travel, tyre deflection.
    #[arg(long, value_delimiter = ',', default_values = ["body.x", "body.a", "suspension.travel", "tyre.deflection"])]
    fmu_outputs: Vec<String>,
    /// FMU sampler: settling time per run [s].
    #[arg(long, default_value_t = 40.0)]
    settle: f64,
    /// Also write an SVG plot (transmissibility before/after, the limits' use) to this file.
    #[arg(long)]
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
fn emit_tune(a: &TuneArgs, json: &str, table: &Table) -> Result<()> {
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
fn sweep_values(text: &str) -> Result<(tune::Limit, Vec<f64>)> {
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
fn tune_front(a: &TuneArgs, cfg: &Config, spec: &tune::TuneSpec, sweep: &str) -> Result<()> {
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
fn vary_values(text: &str) -> Result<(String, Vec<f64>)> {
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
fn scenarios(a: &TuneArgs) -> Result<Vec<Vec<(String, f64)>>> {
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

#[derive(Args)]
struct SspArgs {
    /// The package to write.
    #[arg(long, default_value = "target/fmu/QzsPaper.ssp")]
    out: PathBuf,
    /// The .fmu to put in it (default: `$QZS_FMU`, beside the executable, or target/fmu/).
    #[arg(long)]
    fmu: Option<PathBuf>,
    /// Parameter sets (TOML configs); the first is the system's default binding.
    #[arg(long = "config", default_values = ["configs/paper-sec6-quarter-car.toml", "configs/paper-sec4-platform.toml"])]
    configs: Vec<PathBuf>,
}

#[derive(Subcommand)]
enum Command {
    /// Tune the sensor-feedback gains (α, optionally δ) by convex optimisation over sampled
    /// closed-loop responses, then verify them on the nonlinear model and the FMU.
    Tune(Box<TuneArgs>),
    /// Run the configured plant (default: the paper's quarter car) through the FMU at a list of
    /// road frequencies and gains and report steady-state first harmonics.
    Run(RunArgs),
    /// Static design: λ0*, β, γ, sensor stability, static assembly, linearised resonances.
    Design(DesignArgs),
    /// Exact vs Taylor sensor force and stiffness over the stroke u (Figs 4–5).
    Force(ForceArgs),
    /// Frequency response (or response over z0, λ0, α) by harmonic balance with continuation,
    /// stability, folds and sweep jumps (Figs 6, 7, 13, 15).
    Freq(FreqArgs),
    /// Sensor amplitude and phase error over ω × z0 × λ0 (Fig 9, extended).
    Accuracy(AccuracyArgs),
    /// Time series through the FMU for the configured excitation (Figs 8, 10–12).
    Simulate(SimulateArgs),
    /// Regenerate every figure of the paper (3–15) as CSV and SVG with an index page.
    Figures(FiguresArgs),
    /// Write an SSP 1.0 package: the FMU with the parameter sets of configs/ as SSV files.
    Ssp(SspArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    MessageLog::global().set_echo(true);
    let result = match cli.command {
        Command::Tune(a) => cmd_tune(*a),
        Command::Run(a) => cmd_run(a),
        Command::Design(a) => cmd_design(a),
        Command::Force(a) => cmd_force(a),
        Command::Freq(a) => cmd_freq(a),
        Command::Accuracy(a) => cmd_accuracy(a),
        Command::Simulate(a) => cmd_simulate(a),
        Command::Figures(a) => cmd_figures(a),
        Command::Ssp(a) => cmd_ssp(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("qzs: error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}

fn load_fmu(path: Option<PathBuf>) -> Result<Fmu> {
    let path = fmu::locate(path.as_deref())?;
    eprintln!("FMU: {}", path.display());
    Fmu::load(&path)
}

fn cmd_run(a: RunArgs) -> Result<()> {
    let cfg = a.common.config()?;
    let alphas = match (
        a.alpha.is_empty(),
        cfg.set.iter().any(|n| n == "controller.alpha"),
    ) {
        (false, _) => a.alpha,
        (true, true) => vec![tune::start_gains(&cfg)[0]],
        (true, false) => vec![0.0, 2000.0],
    };
    let spec = run::RunSpec {
        alphas,
        omegas: a.omega,
        z0: a.z0.unwrap_or(cfg.harmonic_road().z0),
        settle: a.settle,
        periods: a.periods,
        transient: a.transient,
    };
    spec.validate()?;
    let fmu = load_fmu(a.fmu)?;
    let points = run::run(&fmu, &cfg, &spec, Progress::Shown)?;
    a.common.emit(&views::run::run_table(&points, &cfg, &spec)?);
    Ok(())
}

fn cmd_design(a: DesignArgs) -> Result<()> {
    let sys = a.common.config()?.plant_at_rest()?;
    use qzs_model::plant::Plant;
    let plant = sys.params.host().name();
    a.common
        .emit(&views::design::design_table(&design::design(&sys), plant));
    Ok(())
}

fn cmd_force(a: ForceArgs) -> Result<()> {
    let cfg = a.common.config()?;
    let spring = cfg.parameters()?.sensor.spring;
    let lambdas = if a.lambda0.is_empty() {
        vec![spring.lambda0]
    } else {
        a.lambda0
    };
    force::check_grid(&spring, &lambdas, a.u_max, a.points)?;
    let points = force::force_points(&spring, &lambdas, a.u_max, a.points);
    let mut table = views::force::force_table(&spring, &points);
    let limits = cfg.numerics.validity.limits();
    table.notes = force::stroke_notes(&spring, &lambdas, a.u_max, &limits);
    a.common.emit(&table);
    if let Some(path) = &a.plot {
        line_plot(
            path,
            "QZS force: exact (lines) and Taylor (dots)",
            "u [m]",
            "f [N]",
            &views::force::force_series(&points, &lambdas, views::force::ForceCurves::Both),
        )?;
    }
    Ok(())
}

/// A `--from`/`--to` value of `param`: a number, or for ω a frequency with a unit.
fn param_value(param: Param, text: &str, option: &str) -> Result<f64> {
    if param == Param::Omega {
        return frequency(text).map_err(|e| anyhow!("{option}: {e}"));
    }
    text.trim().parse().map_err(|_| {
        anyhow!(
            "{option}: {text:?} is not a number ({} in {})",
            param.name(),
            param.unit()
        )
    })
}

fn freq_spec(a: &FreqArgs, cfg: &Config, base: &PlantSystem) -> Result<freq::FreqSpec> {
    let param = a.param;
    if param == Param::Alpha && !a.alpha.is_empty() {
        bail!("--alpha sets one curve per gain; with --param alpha the gain is the continuation parameter: use --from/--to instead");
    }
    if let Some(g) = a.alpha.iter().find(|g| !g.is_finite()) {
        bail!("--alpha: every gain must be finite, got {g}");
    }
    let (lo, hi) = param.default_range(base);
    let from = a
        .from
        .as_deref()
        .map_or(Ok(lo), |t| param_value(param, t, "--from"))?;
    let to =
        a.to.as_deref()
            .map_or(Ok(hi), |t| param_value(param, t, "--to"))?;
    let outputs = a
        .outputs
        .iter()
        .map(|o| output_named(o).map_err(|e| anyhow!("--outputs: {e}")))
        .collect::<Result<Vec<_>>>()?;
    let spec = freq::FreqSpec {
        param,
        from,
        to,
        harmonics: a.harmonics.unwrap_or(5),
        auto_harmonics: a.harmonics.is_none(),
        convergence_check: true,
        outputs,
        stability: !a.no_stability,
        numerics: cfg.numerics,
    };
    spec.validate(base)?;
    Ok(spec)
}

fn cmd_freq(a: FreqArgs) -> Result<()> {
    let cfg = a.common.config()?;
    let base = cfg.system()?;
    let spec = freq_spec(&a, &cfg, &base)?;
    let bar = Progress::Shown.spinner(&format!("harmonic balance in {}", spec.param.name()));
    let curves = freq::compute_curves(&base, &a.alpha, &spec);
    bar.finish_and_clear();
    let curves = curves?;
    a.common.emit(&views::freq::curves_table(&curves, &spec));
    if let Some(path) = &a.plot {
        // One panel per unit, each output's curves in it.
        let mut series = vec![];
        for (k, &o) in spec.outputs.iter().enumerate() {
            let unit = qzs_controller::plants::unit_of(o).to_string();
            let curves = views::freq::curve_series(&curves, o, false, k * curves.len());
            series.extend(curves.into_iter().map(|s| (unit.clone(), s)));
        }
        let hs: Vec<String> = curves
            .iter()
            .map(|c| c.branch.harmonics.to_string())
            .collect();
        let title = format!("Harmonic balance, H = {} (dashed: unstable)", hs.join(", "));
        let panels = panels_by_unit(series, "first-harmonic amplitude");
        plot_panels(path, &title, spec.param.label(), &panels)?;
    }
    Ok(())
}

/// The accuracy grid `from,to,count`.
fn omega_grid(words: &[String]) -> Result<Vec<f64>> {
    let bad = || {
        anyhow!("--omega: expected from,to,count with 0 < from < to and an integer count in [2, {}], got {words:?}", accuracy::MAX_GRID)
    };
    if words.len() != 3 {
        return Err(bad());
    }
    let (lo, hi) = (
        frequency(&words[0]).map_err(|_| bad())?,
        frequency(&words[1]).map_err(|_| bad())?,
    );
    let n: usize = words[2].trim().parse().map_err(|_| bad())?;
    if !(lo > 0.0 && hi > lo && (2..=accuracy::MAX_GRID).contains(&n)) {
        return Err(bad());
    }
    Ok((0..n)
        .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
        .collect())
}

fn cmd_accuracy(a: AccuracyArgs) -> Result<()> {
    let cfg = a.common.config()?;
    let base = cfg.system()?;
    let spec = accuracy::AccuracySpec {
        omegas: omega_grid(&a.omega)?,
        z0s: a.z0,
        lambdas: a.lambda0,
        harmonics: a.harmonics.unwrap_or(5),
        auto_harmonics: a.harmonics.is_none(),
        tolerance: a.tolerance,
        numerics: cfg.numerics,
    };
    spec.validate(&base)?;
    let map = accuracy::accuracy(&base, &spec, Progress::Shown)?;
    a.common.emit(&views::accuracy::accuracy_table(&map, &spec));
    if let Some(path) = &a.plot {
        let series = views::accuracy::accuracy_series(&map);
        let ps = PlotSpec::new(
            "Sensor amplitude ratio error |A_u − A_x|/A_x (lines: up-sweep, dots: down-sweep)",
            "ω [rad/s]",
            "amplitude ratio error [-]",
        )
        .log_y_if_wide(&series);
        plot(path, &ps, &series)?;
    }
    Ok(())
}

fn cmd_simulate(a: SimulateArgs) -> Result<()> {
    let cfg = a.common.config()?;
    let road = a
        .road_csv
        .as_deref()
        .map(simulate::RoadProfile::read)
        .transpose()?;
    let spec = simulate::SimulateSpec {
        outputs: a.outputs,
        stop: a.stop,
        step: a.step,
        road,
    };
    spec.validate(&cfg)?;
    cfg.parameters()?;
    let fmu = load_fmu(a.fmu)?;
    for o in &spec.outputs {
        fmu.vr(o)?;
    }
    let bar = Progress::Shown.spinner("simulating through the FMU");
    let ts = simulate::simulate(&fmu, &cfg, &spec, "qzs-simulate");
    bar.finish_and_clear();
    let ts = ts?;
    a.common
        .emit(&views::simulate::series_table(&ts, spec.step));
    if let Some(path) = &a.plot {
        let cols: Vec<(&str, f64, Style)> = spec
            .outputs
            .iter()
            .map(|o| (o.as_str(), 1.0, Style::Solid))
            .collect();
        let unit = |name: &str| {
            let var = qzs_model::variables::by_name(name);
            match var.map_or("", |v| qzs_controller::plants::unit_of(v.id)) {
                "" => "-".to_string(),
                u => u.to_string(),
            }
        };
        let series = views::simulate::time_series(&ts, &cols)?;
        let tagged = spec.outputs.iter().map(|o| unit(o)).zip(series).collect();
        let panels = panels_by_unit(tagged, "value");
        plot_panels(path, "FMU time series", "t [s]", &panels)?;
    }
    Ok(())
}

fn cmd_figures(a: FiguresArgs) -> Result<()> {
    if let Some(h) = a.harmonics {
        freq::check_harmonics(h)?;
    }
    let cfg = Config::from_sources(a.config.as_deref(), &[])?;
    let fmu = load_fmu(a.fmu)?;
    let index =
        qzs_controller::figures::all(&fmu, &a.out, a.harmonics, cfg.numerics, Progress::Shown)?;
    println!("{}", index.display());
    Ok(())
}

fn cmd_ssp(a: SspArgs) -> Result<()> {
    let fmu = fmu::locate(a.fmu.as_deref())?;
    let sets = a
        .configs
        .iter()
        .map(|c| qzs_controller::ssp::ParameterSet::from_file(c))
        .collect::<Result<Vec<_>>>()?;
    qzs_controller::ssp::write(&fmu, &sets, &a.out)?;
    println!("{}", a.out.display());
    Ok(())
}

/// `name=lo:hi` into a gain and its interval.
fn gain_bounds(text: &str) -> Result<(tune::Gain, (f64, f64))> {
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

fn fmu_names(a: &TuneArgs) -> Result<tune::samples::FmuNames> {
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

fn tune_spec(a: &TuneArgs, fmu_path: &std::path::Path) -> Result<tune::TuneSpec> {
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
            tune::samples::Sampler::Fmu(Box::new(tune::samples::FmuSampler {
                path: fmu_path.to_path_buf(),
                names: fmu_names(a)?,
                settle: a.settle,
            }))
        }
    };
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

fn cmd_tune(a: TuneArgs) -> Result<()> {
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
    let target = tune::samples::FmuSampler {
        path,
        names: fmu_names(&a)?,
        settle: a.settle.max(60.0),
    };
    let ours = target.names == tune::samples::FmuNames::default();
    let (hb, hb_eval) = if ours {
        let (c, e) = tune::verify::hb_check(&spec, &cfg, &tuned.gains())?;
        (c, Some(e))
    } else {
        (tune::verify::Check { objective: f64::NAN, peak_omega: f64::NAN, max_force: f64::NAN, max_travel: f64::NAN, max_tyre_load: f64::NAN, points: 0, runs: vec![], notes: vec!["skipped: harmonic balance verifies this project's model, and the FMU is driven by other variable names".into()] }, None)
    };
    let hb_before = match (&spec.sampler, ours) {
        (tune::samples::Sampler::Hb, _) => tuned.start.objective,
        (_, true) => {
            tune::verify::hb_check(&spec, &cfg, &tuned.start.gains)?
                .0
                .objective
        }
        (_, false) => tuned.start.objective,
    };
    let fmu_check =
        tune::verify::fmu_check(&target, &spec, &cfg, &tuned.gains(), hb_eval.as_ref())?;
    bar.finish_and_clear();
    let report = tune::view::report(
        &spec,
        &tuned,
        tune::verify::Verification { hb, fmu: fmu_check },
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
