//! `qzs`: the command-line front end. One function per subcommand; each builds its analysis'
//! spec type (whose `validate` holds the checks), runs it and renders the typed result.
//!
//! Every analysis takes `--config FILE` (TOML with the FMU's parameter names and a
//! `[numerics]` table), `--set name=value` and `--format table|csv|json`; the ones that draw take
//! `--plot FILE.svg`. Commands that run the FMU find it with `--fmu`, `$QZS_FMU`, beside the
//! executable or in `target/fmu/` (they never build it).

#![forbid(unsafe_code)]

mod analyses;
mod montecarlo;
mod tuning;
mod units;

use analyses::{
    cmd_accuracy, cmd_design, cmd_figures, cmd_force, cmd_freq, cmd_run, cmd_simulate, cmd_ssp,
    AccuracyArgs, DesignArgs, FiguresArgs, ForceArgs, FreqArgs, RunArgs, SimulateArgs, SspArgs,
};
use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use montecarlo::{cmd_montecarlo, MonteCarloArgs};
use qzs_controller::config::Config;
use qzs_controller::fmu::{self, Fmu, MessageLog};
use qzs_controller::table::{Format, Table};
use std::path::PathBuf;
use tuning::{cmd_tune, TuneArgs};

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
        Ok(Config::from_sources(self.config.as_deref(), &self.set)?)
    }

    fn emit(&self, table: &Table) {
        print!("{}", table.render(self.format));
    }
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
    /// Robustness of a design (gains from `tune --write-config`) against the passive car over
    /// parameter spread: steady-state FMU runs over a band per draw, on threads or Dask.
    Montecarlo(Box<MonteCarloArgs>),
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
        Command::Montecarlo(a) => cmd_montecarlo(*a),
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
    Ok(Fmu::load(&path)?)
}
