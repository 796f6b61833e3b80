//! `qzs montecarlo`: the robustness of a tuned design over parameter spread, on the threads
//! or the Dask back-end (options, spec, run, output).

use super::units::{force, frequency, length, svg_file};
use super::Common;
use anyhow::{bail, Context, Result};
use clap::Args;
use qzs_controller::analysis::montecarlo::{self, draws, MonteCarloSpec, Spread};
use qzs_controller::experiments::Backend;
use qzs_controller::fmu;
use qzs_controller::progress::Progress;
use qzs_controller::table::Format;
use qzs_controller::tune::road::{self, IsoRoad};
use qzs_controller::tune::view::ObjectiveKind;
use qzs_controller::tune::Limit;
use qzs_controller::views;
use std::path::PathBuf;

/// Options of `qzs montecarlo`.
#[derive(Args)]
pub(crate) struct MonteCarloArgs {
    #[command(flatten)]
    common: Common,
    /// The spread: TOML with a `[spread."NAME"]` table per FMU parameter (`dist = "normal"`
    /// with mean, sd; `"uniform"` with lo, hi; `"relative"` with fraction), and optional
    /// `[[correlation]]` tables (`pair = ["A", "B"]`, `rho`; docs/dask.md).
    #[arg(long, value_name = "FILE")]
    spread: PathBuf,
    /// Number of draws.
    #[arg(long)]
    draws: usize,
    /// Seed of the draws (draw k is the same for any back-end, worker count or resume).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Band `ω_min,ω_max` of the steady-state runs [rad/s, or with a unit] (with `rms`: the
    /// angular frequencies the ISO road covers at the speed).
    #[arg(long, value_delimiter = ',', num_args = 1, allow_hyphen_values = true, value_parser = frequency, default_values_t = [1.0, 40.0])]
    band: Vec<f64>,
    /// What each draw measures: `peak` (steady-state runs on the harmonic road at the band's
    /// frequencies: the largest |X2|/z0, force, travel and tyre load) or `rms` (one run per
    /// variant on the draw's own ISO 8608 road realisation, road.seed + the draw's index: the
    /// RMS body acceleration and the 3σ force, travel and tyre load, as `qzs tune --objective
    /// rms` measures them).
    #[arg(long, value_enum, default_value = "peak")]
    objective: ObjectiveKind,
    /// ISO 8608 road class of `rms` (1 = A … 8 = H; default 3).
    #[arg(long, allow_negative_numbers = true)]
    road_class: Option<i32>,
    /// Vehicle speed of `rms` [m/s] (default 20).
    #[arg(long, allow_negative_numbers = true)]
    speed: Option<f64>,
    /// Number of band frequencies (log-spaced, both ends included; default 16; `peak` only).
    #[arg(long)]
    points: Option<usize>,
    /// Settling time of each run before measuring [s] (default 100; with `rms` 60, as the
    /// tuner's road runs).
    #[arg(long, allow_negative_numbers = true)]
    settle: Option<f64>,
    /// Periods measured in each run (default 8; `peak` only).
    #[arg(long)]
    periods: Option<usize>,
    /// Actuator force limit whose probability of being broken is reported [N].
    #[arg(long, value_parser = force, allow_negative_numbers = true)]
    max_force: Option<f64>,
    /// Suspension travel limit [m].
    #[arg(long, value_parser = length, allow_negative_numbers = true)]
    max_travel: Option<f64>,
    /// Dynamic tyre load limit [× static wheel load].
    #[arg(long, allow_negative_numbers = true)]
    max_tyre_load: Option<f64>,
    /// Run on Dask: `local` (a LocalCluster, a worker process per core), `local:N`, or a
    /// scheduler address `tcp://HOST:8786`; without a value `$QZS_DASK`, else `local`.
    #[arg(long, num_args = 0..=1, default_missing_value = "")]
    dask: Option<String>,
    /// The draws file (CSV), written as draws complete.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Continue the run of `--out`: draws already there are not run again.
    #[arg(long)]
    resume: bool,
    /// Write the distribution (ECDF) of the peak |X2|/z0 (with `rms`: of the RMS body
    /// acceleration), design against passive, as SVG.
    #[arg(long, value_name = "FILE.svg", value_parser = svg_file)]
    plot: Option<PathBuf>,
    /// The FMU (default: found as the other commands find it).
    #[arg(long)]
    fmu: Option<PathBuf>,
}

/// `points` log-spaced frequencies from `lo` to `hi`.
fn log_band(lo: f64, hi: f64, points: usize) -> Vec<f64> {
    match points {
        0 => vec![],
        1 => vec![(lo * hi).sqrt()],
        n => (0..n)
            .map(|k| lo * (hi / lo).powf(k as f64 / (n - 1) as f64))
            .collect(),
    }
}

fn spec_of(a: &MonteCarloArgs) -> Result<MonteCarloSpec> {
    let text = std::fs::read_to_string(&a.spread)
        .with_context(|| format!("--spread {}", a.spread.display()))?;
    let spread = Spread::parse(&text, &a.spread.display().to_string())?;
    let &[lo, hi] = a.band.as_slice() else {
        bail!("--band: expected ω_min,ω_max");
    };
    if !(lo > 0.0 && hi > lo) {
        bail!("--band {lo},{hi}: give 0 < ω_min < ω_max");
    }
    if a.resume && a.out.is_none() {
        bail!("--resume continues the draws file of --out: give --out FILE");
    }
    if let Some(out) = a.out.as_ref().filter(|o| o.exists() && !a.resume) {
        bail!(
            "--out {}: the file exists; give --resume to continue its run, or remove it",
            out.display()
        );
    }
    if a.out.is_some() && a.out == a.plot {
        bail!("--out and --plot name the same file");
    }
    let limits = [
        (Limit::MaxForce, a.max_force),
        (Limit::MaxTravel, a.max_travel),
        (Limit::MaxTyreLoad, a.max_tyre_load),
    ];
    let rms = a.objective == ObjectiveKind::Rms;
    // (option, given, whether it belongs to --objective rms)
    let options = [
        ("--road-class", a.road_class.is_some(), true),
        ("--speed", a.speed.is_some(), true),
        ("--points", a.points.is_some(), false),
        ("--periods", a.periods.is_some(), false),
    ];
    if let Some((name, _, of_rms)) = options.iter().find(|(_, given, of)| *given && *of != rms) {
        bail!(
            "{name} has no effect with --objective {}: it belongs to --objective {}",
            if rms { "rms" } else { "peak" },
            if *of_rms { "rms" } else { "peak" }
        );
    }
    let road = rms.then(|| IsoRoad {
        class: a.road_class.unwrap_or(3),
        speed: a.speed.unwrap_or(20.0),
        band: (lo, hi),
    });
    let settle = a.settle.unwrap_or(if rms { road::SETTLE } else { 100.0 });
    let spec = MonteCarloSpec {
        spread,
        draws: a.draws,
        seed: a.seed,
        omegas: if rms {
            vec![]
        } else {
            log_band(lo, hi, a.points.unwrap_or(16))
        },
        settle,
        periods: a.periods.unwrap_or(8),
        limits: limits
            .into_iter()
            .filter_map(|(l, v)| v.map(|v| (l, v)))
            .collect(),
        backend: Backend::from_option(a.dask.as_deref()).map_err(anyhow::Error::msg)?,
        fmu: fmu::locate(a.fmu.as_deref())?,
        road,
    };
    spec.validate()?;
    Ok(spec)
}

/// Refuses a design the run cannot check as asked, and warns about one that is the passive car.
fn check_design(spec: &MonteCarloSpec, cfg: &qzs_controller::config::Config) -> Result<()> {
    if let Some(road) = &spec.road {
        if let Some(n) = road::set_by_options(cfg) {
            bail!("--objective rms: {n} is set by --road-class, --speed and --band (the ISO road over the band); set those instead");
        }
        // The road's parameters, refused before anything runs (not once per draw).
        road.config(cfg)?;
    }
    if qzs_controller::tune::start_gains(cfg) == [0.0, 0.0] {
        qzs_controller::progress::warn("warning: the design's gains are α = δ = 0, the passive car itself: give the tuned gains with --config tuned.toml (from qzs tune --write-config) or --set controller.alpha=…");
    }
    Ok(())
}

pub(crate) fn cmd_montecarlo(a: MonteCarloArgs) -> Result<()> {
    // The FMU's warnings (thousands of runs) are not echoed; a run it refuses or does not
    // complete carries its messages in the draw's result.
    fmu::MessageLog::global().set_echo(false);
    let cfg = a.common.config()?;
    let spec = spec_of(&a)?;
    check_design(&spec, &cfg)?;
    if let Some(p) = &a.plot {
        qzs_controller::tune::view::check_writable(p, "--plot")?;
    }
    let config_name = a
        .common
        .config
        .as_ref()
        .map_or("defaults".into(), |p| p.display().to_string());
    let settings = draws::settings_line(&spec, &format!("{config_name} {:?}", cfg.assignments()));
    let header = draws::header(&spec);
    let n_values = spec.spread.entries.len();
    let done = match (&a.out, a.resume) {
        (Some(path), true) => draws::read(path, &settings, &header, n_values)?,
        _ => vec![],
    };
    let mut appender = match &a.out {
        Some(path) => Some(draws::Appender::start(path, &settings, &header, &done)?),
        None => None,
    };
    let mc = montecarlo::run(&spec, &cfg, done, Progress::Shown, |d| {
        match appender.as_mut() {
            Some(w) => w.push(d),
            None => Ok(()),
        }
    })?;
    if let Some(path) = &a.out {
        draws::write_all(path, &settings, &header, &mc.draws)?;
    }
    if mc.successful().is_empty() {
        match a.common.format {
            Format::Json => print_json(&mc, &spec)?,
            _ => a.common.emit(&views::montecarlo::summary_table(&mc, &spec)),
        }
        bail!("no draw succeeded, so there is nothing to summarise (the draws' failures are above and in --out)");
    }
    if let Some(p) = &a.plot {
        plot_ecdf(p, &mc, &spec)?;
    }
    match a.common.format {
        Format::Json => print_json(&mc, &spec)?,
        Format::Csv => {
            // The draws' count (the table's title) as a comment line first: CSV has no title.
            let t = views::montecarlo::summary_table(&mc, &spec);
            println!("# {}", t.title);
            a.common.emit(&t);
        }
        _ => a.common.emit(&views::montecarlo::summary_table(&mc, &spec)),
    }
    Ok(())
}

/// The JSON contract on stdout.
fn print_json(mc: &montecarlo::MonteCarlo, spec: &MonteCarloSpec) -> Result<()> {
    let json = views::montecarlo::summary_json(mc, spec);
    println!("{}", serde_json::to_string_pretty(&json)?);
    Ok(())
}

/// The ECDF of the objective, design against passive, as SVG at `path`.
fn plot_ecdf(
    path: &std::path::Path,
    mc: &montecarlo::MonteCarlo,
    spec: &MonteCarloSpec,
) -> Result<()> {
    let quantity = match spec.road {
        Some(_) => "RMS body acceleration [m/s²]",
        None => "peak |X2|/z0",
    };
    let title = format!(
        "{quantity} over {} draws: design and passive",
        mc.successful().len()
    );
    let plot = qzs_controller::plot::PlotSpec::new(title, quantity, "fraction of draws");
    qzs_controller::plot::plot(path, &plot, &views::montecarlo::objective_ecdf(mc))?;
    Ok(())
}
