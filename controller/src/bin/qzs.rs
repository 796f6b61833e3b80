//! `qzs`: the command-line front end. `qzs run` builds the FMU and runs the paper's quarter
//! car through it, printing a report.

use anyhow::Result;
use clap::{Parser, Subcommand};
use qzs_controller::fmu::{Fmu, MessageLog};
use qzs_controller::report;
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "qzs",
    version,
    about = "QZS vibration sensor: FMU, analysis and controller design"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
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
}

fn main() -> Result<()> {
    let cli = Cli::parse();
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
                anyhow::bail!(
                    "--omega: every frequency must be a finite number > 0 rad/s, got {w}"
                );
            }
            if !(z0.is_finite() && z0 >= 0.0) {
                anyhow::bail!("--z0: the road amplitude must be a finite number ≥ 0 m, got {z0}");
            }
            if let Some(a) = alpha.iter().find(|a| !a.is_finite()) {
                anyhow::bail!("--alpha: every gain must be a finite number, got {a}");
            }
            let path = match fmu {
                Some(p) => p,
                None => qzs_model_description::build_fmu()?,
            };
            println!("FMU: {}", path.display());
            let fmu = Fmu::load(&path)?;
            print!("{}", report::quarter_car_report(&fmu, z0, &alpha, &omega)?);
        }
    }
    Ok(())
}
