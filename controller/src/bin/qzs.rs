//! `qzs`: the command-line front end.
//!
//! `qzs run` builds the FMU and runs the paper's quarter car through it; `design`, `force`,
//! `freq`, `accuracy`, `simulate` and `figures` are the analyses. Every analysis takes
//! `--config FILE` (TOML with the FMU's parameter names), `--set name=value` and
//! `--format table|csv|json`.

#![forbid(unsafe_code)]

use anyhow::{bail, Result};
use clap::{Args, Parser, Subcommand};
use qzs_controller::analysis::{accuracy, design, force, freq, simulate};
use qzs_controller::config::Config;
use qzs_controller::fmu::{Fmu, MessageLog};
use qzs_controller::plants::{Param, PlantSystem};
use qzs_controller::plot::{line_plot, Series, Style};
use qzs_controller::report;
use qzs_controller::table::Format;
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
    /// Parameter set (TOML, FMU variable names: `[sensor] lambda0 = 0.28`).
    #[arg(long, global = true)]
    config: Option<PathBuf>,
    /// Override one parameter, e.g. `--set sensor.lambda0=0.28` (repeatable).
    #[arg(long = "set", value_name = "NAME=VALUE", global = true)]
    set: Vec<String>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Table, global = true)]
    format: Format,
    /// Also write an SVG plot to this file.
    #[arg(long, global = true)]
    plot: Option<PathBuf>,
}

#[derive(Subcommand)]
enum Command {
    /// Build and pack the FMU (target/fmu/QzsSensor.fmu), then run the paper's quarter car
    /// through it and print a report.
    Run {
        /// Use this .fmu instead of building one.
        #[arg(long)]
        fmu: Option<PathBuf>,
        /// Feedback gains α [N/m] to compare (comma-separated).
        #[arg(long, value_delimiter = ',', default_values_t = [0.0, 2000.0])]
        alpha: Vec<f64>,
        /// Road frequencies ω [rad/s] (comma-separated).
        #[arg(long, value_delimiter = ',', default_values_t = [2.0, 4.0, 5.0, 5.5, 6.0, 7.0, 9.0, 12.0, 20.0, 35.0])]
        omega: Vec<f64>,
        /// Road amplitude z0 [m].
        #[arg(long, default_value_t = 0.035)]
        z0: f64,
    },
    /// Build and pack the FMU only; print its path.
    Pack,
    /// Static design: λ0*, β, γ, sensor stability, static assembly, coupled resonances.
    Design {
        #[command(flatten)]
        common: Common,
    },
    /// Exact vs Taylor sensor force and stiffness over the stroke u (Figs 4–5).
    Force {
        #[command(flatten)]
        common: Common,
        /// Pre-compressions λ0 [m] (default: the configured one).
        #[arg(long, value_delimiter = ',')]
        lambda0: Vec<f64>,
        /// Largest stroke [m].
        #[arg(long, default_value_t = 0.15)]
        u_max: f64,
        /// Points per curve.
        #[arg(long, default_value_t = 31)]
        points: usize,
    },
    /// Frequency response (or response over z0, λ0, α) by harmonic balance with continuation,
    /// stability, folds and sweep jumps (Figs 6, 7, 13, 15).
    Freq {
        #[command(flatten)]
        common: Common,
        /// Continuation parameter: omega, z0, lambda0 or alpha.
        #[arg(long, default_value = "omega")]
        param: String,
        /// Start value of the parameter.
        #[arg(long, default_value_t = 1.0)]
        from: f64,
        /// End value of the parameter.
        #[arg(long, default_value_t = 40.0)]
        to: f64,
        /// Number of harmonics H.
        #[arg(long, default_value_t = 5)]
        harmonics: usize,
        /// Outputs (FMU names).
        #[arg(long, value_delimiter = ',', default_values_t = ["body.x".to_string(), "sensor.u".to_string()])]
        outputs: Vec<String>,
        /// One curve per feedback gain α [N/m] (default: the configured α).
        #[arg(long, value_delimiter = ',')]
        alpha: Vec<f64>,
        /// Skip the Floquet stability (and the sweeps).
        #[arg(long)]
        no_stability: bool,
    },
    /// Sensor amplitude and phase error over ω × z0 × λ0 (Fig 9, extended).
    Accuracy {
        #[command(flatten)]
        common: Common,
        /// Frequency grid: from,to,count [rad/s].
        #[arg(long, value_delimiter = ',', default_values_t = [5.0, 60.0, 12.0])]
        omega: Vec<f64>,
        /// Road amplitudes z0 [m].
        #[arg(long, value_delimiter = ',', default_values_t = [0.001, 0.003, 0.005])]
        z0: Vec<f64>,
        /// Pre-compressions λ0 [m].
        #[arg(long, value_delimiter = ',', default_values_t = [0.25, 0.28, 0.3])]
        lambda0: Vec<f64>,
        /// Number of harmonics H.
        #[arg(long, default_value_t = 3)]
        harmonics: usize,
        /// Amplitude-error tolerance (fraction).
        #[arg(long, default_value_t = 0.05)]
        tolerance: f64,
    },
    /// Time series through the FMU for the configured excitation (Figs 8, 10–12).
    Simulate {
        #[command(flatten)]
        common: Common,
        /// Use this .fmu instead of building one.
        #[arg(long)]
        fmu: Option<PathBuf>,
        /// Stop time [s].
        #[arg(long, default_value_t = 10.0)]
        stop: f64,
        /// Communication step [s].
        #[arg(long, default_value_t = 0.01)]
        step: f64,
        /// Outputs (FMU names).
        #[arg(long, value_delimiter = ',', default_values_t = ["body.x".to_string(), "sensor.u".to_string(), "sensor.x_est".to_string(), "road.z".to_string()])]
        outputs: Vec<String>,
    },
    /// Regenerate every figure of the paper (3–15) as CSV and SVG with an index page.
    Figures {
        /// Output folder.
        #[arg(long, default_value = "target/figures")]
        out: PathBuf,
        /// Use this .fmu instead of building one.
        #[arg(long)]
        fmu: Option<PathBuf>,
        /// Number of harmonics H.
        #[arg(long, default_value_t = 5)]
        harmonics: usize,
    },
}

fn emit(common: &Common, table: &qzs_controller::table::Table) {
    print!("{}", table.render(common.format));
}

fn load_fmu(path: Option<PathBuf>) -> Result<Fmu> {
    let path = match path {
        Some(p) => p,
        None => qzs_model_description::build_fmu()?,
    };
    Fmu::load(&path)
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("qzs: error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    MessageLog::global().set_echo(true);
    match cli.command {
        Command::Pack => println!("{}", qzs_model_description::build_fmu()?.display()),
        Command::Run {
            fmu,
            alpha,
            omega,
            z0,
        } => {
            if let Some(w) = omega.iter().find(|w| !(w.is_finite() && **w > 0.0)) {
                bail!("--omega: every frequency must be a finite number > 0 rad/s, got {w}");
            }
            if !(z0.is_finite() && z0 >= 0.0) {
                bail!("--z0: the road amplitude must be a finite number ≥ 0 m, got {z0}");
            }
            if let Some(a) = alpha.iter().find(|a| !a.is_finite()) {
                bail!("--alpha: every gain must be a finite number, got {a}");
            }
            let path = match fmu {
                Some(p) => p,
                None => qzs_model_description::build_fmu()?,
            };
            println!("FMU: {}", path.display());
            let fmu = Fmu::load(&path)?;
            print!("{}", report::quarter_car_report(&fmu, z0, &alpha, &omega)?);
        }
        Command::Design { common } => {
            let cfg = Config::from_sources(common.config.as_deref(), &common.set)?;
            emit(&common, &design::design(&cfg)?);
        }
        Command::Force {
            common,
            lambda0,
            u_max,
            points,
        } => {
            let cfg = Config::from_sources(common.config.as_deref(), &common.set)?;
            let p = cfg.parameters()?;
            let lambdas = if lambda0.is_empty() {
                vec![p.sensor.spring.lambda0]
            } else {
                lambda0
            };
            if let Some(l) = lambdas
                .iter()
                .find(|&&l| !(l > 0.0 && l < p.sensor.spring.l0))
            {
                bail!(
                    "--lambda0: every value must be in (0, sensor.l0 = {} m), got {l}",
                    p.sensor.spring.l0
                );
            }
            if !(u_max.is_finite() && u_max > 0.0) || points < 2 {
                bail!("--u-max must be > 0 m and --points ≥ 2");
            }
            let t = force::force_table(&p.sensor.spring, &lambdas, u_max, points);
            emit(&common, &t);
            if let Some(path) = &common.plot {
                line_plot(
                    path,
                    "QZS force: exact (lines) and Taylor (dots)",
                    "u [m]",
                    "f [N]",
                    &force::force_series(&t, &lambdas, "f exact [N]", "f Taylor [N]"),
                )?;
            }
        }
        Command::Freq {
            common,
            param,
            from,
            to,
            harmonics,
            outputs,
            alpha,
            no_stability,
        } => {
            let cfg = Config::from_sources(common.config.as_deref(), &common.set)?;
            let param = Param::parse(&param).ok_or_else(|| {
                anyhow::anyhow!("--param: {param:?} is not one of omega, z0, lambda0, alpha")
            })?;
            let spec = freq::FreqSpec {
                param,
                from,
                to,
                harmonics,
                outputs,
                stability: !no_stability,
            };
            spec.validate()?;
            if let Some(a) = alpha.iter().find(|a| !a.is_finite()) {
                bail!("--alpha: every gain must be finite, got {a}");
            }
            let base = PlantSystem {
                params: cfg.parameters()?,
                z0: cfg.real("road.z0"),
            };
            let curves = freq::compute_curves(&base, cfg.real("road.omega"), &alpha, &spec)?;
            emit(&common, &freq::curves_table(&curves, &spec));
            if let Some(path) = &common.plot {
                let mut series: Vec<Series> = vec![];
                for (k, o) in spec.outputs.iter().enumerate() {
                    series.extend(freq::curve_series(&curves, o, false, k * curves.len()));
                }
                line_plot(
                    path,
                    &format!("Harmonic balance, H = {harmonics} (dashed: unstable)"),
                    spec.param.label(),
                    "first-harmonic amplitude",
                    &series,
                )?;
            }
        }
        Command::Accuracy {
            common,
            omega,
            z0,
            lambda0,
            harmonics,
            tolerance,
        } => {
            let cfg = Config::from_sources(common.config.as_deref(), &common.set)?;
            if omega.len() != 3
                || !(omega[0] > 0.0
                    && omega[1] > omega[0]
                    && omega[2] >= 2.0
                    && omega[2].fract() == 0.0)
            {
                bail!("--omega: expected from,to,count with 0 < from < to and an integer count ≥ 2, got {omega:?}");
            }
            let base = PlantSystem {
                params: cfg.parameters()?,
                z0: cfg.real("road.z0"),
            };
            if let Some(l) = lambda0
                .iter()
                .find(|&&l| !(l > 0.0 && l < base.params.sensor.spring.l0))
            {
                bail!("--lambda0: every value must be in (0, sensor.l0), got {l}");
            }
            if let Some(z) = z0.iter().find(|&&z| !(z > 0.0 && z.is_finite())) {
                bail!("--z0: every amplitude must be > 0 m, got {z}");
            }
            if !(tolerance.is_finite() && tolerance > 0.0 && (1..=50).contains(&harmonics)) {
                bail!("--tolerance must be > 0 and --harmonics in [1, 50]");
            }
            let n = omega[2] as usize;
            let omegas: Vec<f64> = (0..n)
                .map(|i| omega[0] + (omega[1] - omega[0]) * i as f64 / (n - 1) as f64)
                .collect();
            let spec = accuracy::AccuracySpec {
                omegas,
                z0s: z0.clone(),
                lambdas: lambda0.clone(),
                harmonics,
                tolerance,
            };
            let t = accuracy::accuracy(&base, &spec, true)?;
            emit(&common, &t);
            if let Some(path) = &common.plot {
                let (zc, lc, wc, ec) = (
                    t.column("z0 [m]"),
                    t.column("lambda0 [m]"),
                    t.column("omega [rad/s]"),
                    t.column("amplitude error [-]"),
                );
                let series: Vec<Series> = z0
                    .iter()
                    .flat_map(|&z| lambda0.iter().map(move |&l| (z, l)))
                    .enumerate()
                    .map(|(c, (z, l))| {
                        Series::line(
                            format!("z0 = {z}, λ0 = {l}"),
                            (0..wc.len())
                                .filter(|&i| zc[i] == z && lc[i] == l)
                                .map(|i| (wc[i], ec[i]))
                                .collect(),
                            c,
                        )
                    })
                    .collect();
                line_plot(
                    path,
                    "Sensor amplitude error |A_u − A_x|/A_x",
                    "ω [rad/s]",
                    "error [-]",
                    &series,
                )?;
            }
        }
        Command::Simulate {
            common,
            fmu,
            stop,
            step,
            outputs,
        } => {
            let cfg = Config::from_sources(common.config.as_deref(), &common.set)?;
            cfg.parameters()?;
            let fmu = load_fmu(fmu)?;
            for o in &outputs {
                fmu.vr(o)?;
            }
            let t = simulate::simulate(&fmu, &cfg, &outputs, stop, step, "qzs-simulate")?;
            emit(&common, &t);
            if let Some(path) = &common.plot {
                let cols: Vec<(&str, f64, Style)> = outputs
                    .iter()
                    .map(|o| (o.as_str(), 1.0, Style::Solid))
                    .collect();
                line_plot(
                    path,
                    "FMU time series",
                    "t [s]",
                    "value",
                    &simulate::time_series(&t, &cols),
                )?;
            }
        }
        Command::Figures {
            out,
            fmu,
            harmonics,
        } => {
            let fmu = load_fmu(fmu)?;
            let index = qzs_controller::figures::all(&fmu, &out, harmonics, true)?;
            println!("{}", index.display());
        }
    }
    Ok(())
}
