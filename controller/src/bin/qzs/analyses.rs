//! The analysis commands (`run`, `design`, `force`, `freq`, `accuracy`, `simulate`, `figures`,
//! `ssp`): one options struct and one function each.

use super::units::{frequency, svg_file};
use super::{load_fmu, Common};
use anyhow::{anyhow, bail, Result};
use clap::Args;
use qzs_controller::analysis::{accuracy, design, force, freq, run, simulate};
use qzs_controller::config::Config;
use qzs_controller::fmu;
use qzs_controller::plants::{output_named, Param, PlantSystem};
use qzs_controller::plot::{line_plot, panels_by_unit, plot, plot_panels, PlotSpec, Style};
use qzs_controller::progress::Progress;
use qzs_controller::tune;
use qzs_controller::views;
use qzs_model::variables::Var;
use std::path::PathBuf;

#[derive(Args)]
#[command(allow_negative_numbers = true)]
pub(crate) struct RunArgs {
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
    /// Run on Dask: `local` (a LocalCluster), `local:N`, or a scheduler address
    /// `tcp://HOST:8786`; without a value `$QZS_DASK`, else `local` (docs/dask.md).
    #[arg(long, num_args = 0..=1, default_missing_value = "")]
    dask: Option<String>,
}

#[derive(Args)]
pub(crate) struct DesignArgs {
    #[command(flatten)]
    common: Common,
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
pub(crate) struct ForceArgs {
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
    #[arg(long, value_name = "FILE.svg", value_parser = svg_file)]
    plot: Option<PathBuf>,
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
pub(crate) struct FreqArgs {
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
    #[arg(long, value_delimiter = ',', num_args = 1.., default_values_t = [Var::BodyX, Var::SensorU].map(|v| v.name().to_string()))]
    outputs: Vec<String>,
    /// One curve per feedback gain α [N/m] (default: the configured α).
    #[arg(long, value_delimiter = ',', num_args = 1..)]
    alpha: Vec<f64>,
    /// Skip the Floquet stability (and the sweeps).
    #[arg(long)]
    no_stability: bool,
    /// Also write an SVG plot to this file.
    #[arg(long, value_name = "FILE.svg", value_parser = svg_file)]
    plot: Option<PathBuf>,
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
pub(crate) struct AccuracyArgs {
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
    #[arg(long, value_name = "FILE.svg", value_parser = svg_file)]
    plot: Option<PathBuf>,
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
pub(crate) struct SimulateArgs {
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
    #[arg(long, value_delimiter = ',', num_args = 1.., default_values_t = [Var::BodyX, Var::SensorU, Var::SensorXEst, Var::RoadZ].map(|v| v.name().to_string()))]
    outputs: Vec<String>,
    /// Road profile for road.source = 0: CSV with columns time [s], z [m], interpolated linearly
    /// and held over each communication step at its mid-step value (within a step the road's
    /// rate is zero, so damping to the road sees no road velocity).
    #[arg(long)]
    road_csv: Option<PathBuf>,
    /// Also write an SVG plot to this file.
    #[arg(long, value_name = "FILE.svg", value_parser = svg_file)]
    plot: Option<PathBuf>,
}

#[derive(Args)]
pub(crate) struct FiguresArgs {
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
pub(crate) struct SspArgs {
    /// The package to write.
    #[arg(long, default_value = "target/fmu/QzsPaper.ssp")]
    out: PathBuf,
    /// The .fmu to put in it (default: `$QZS_FMU`, beside the executable, or target/fmu/).
    #[arg(long)]
    fmu: Option<PathBuf>,
    /// Parameter sets (TOML configs); each gets its own SSD, and the first is `SystemStructure.ssd`'s binding.
    #[arg(long = "config", default_values = ["configs/paper-sec6-quarter-car.toml", "configs/paper-sec4-platform.toml"])]
    configs: Vec<PathBuf>,
}

pub(crate) fn cmd_run(a: RunArgs) -> Result<()> {
    let cfg = a.common.config()?;
    let alphas = match (
        a.alpha.is_empty(),
        cfg.set.iter().any(|n| n == Var::Alpha.name()),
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
    let backend = qzs_controller::experiments::Backend::from_option(a.dask.as_deref())
        .map_err(anyhow::Error::msg)?;
    let fmu = fmu::locate(a.fmu.as_deref())?;
    eprintln!("FMU: {}", fmu.display());
    let points = run::run(&fmu, &cfg, &spec, &backend, Progress::Shown)?;
    a.common.emit(&views::run::run_table(&points, &cfg, &spec)?);
    Ok(())
}

pub(crate) fn cmd_design(a: DesignArgs) -> Result<()> {
    let sys = a.common.config()?.plant_at_rest()?;
    use qzs_model::plant::Plant;
    let plant = sys.params.host().name();
    a.common
        .emit(&views::design::design_table(&design::design(&sys), plant));
    Ok(())
}

pub(crate) fn cmd_force(a: ForceArgs) -> Result<()> {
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
pub(crate) fn param_value(param: Param, text: &str, option: &str) -> Result<f64> {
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

pub(crate) fn freq_spec(a: &FreqArgs, cfg: &Config, base: &PlantSystem) -> Result<freq::FreqSpec> {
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
    let spec = freq::FreqSpec::over(param, from, to)
        .with_harmonics(a.harmonics)
        .with_outputs(outputs)
        .with_stability(!a.no_stability)
        .with_numerics(cfg.numerics);
    spec.validate(base)?;
    Ok(spec)
}

pub(crate) fn cmd_freq(a: FreqArgs) -> Result<()> {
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
pub(crate) fn omega_grid(words: &[String]) -> Result<Vec<f64>> {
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

pub(crate) fn cmd_accuracy(a: AccuracyArgs) -> Result<()> {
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

pub(crate) fn cmd_simulate(a: SimulateArgs) -> Result<()> {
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

pub(crate) fn cmd_figures(a: FiguresArgs) -> Result<()> {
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

pub(crate) fn cmd_ssp(a: SspArgs) -> Result<()> {
    let fmu = fmu::locate(a.fmu.as_deref())?;
    let sets = a
        .configs
        .iter()
        .map(|c| qzs_controller::ssp::ParameterSet::from_file(c))
        .collect::<Result<Vec<_>, _>>()?;
    qzs_controller::ssp::write(&fmu, &sets, &a.out)?;
    println!("{}", a.out.display());
    Ok(())
}
