//! Every figure of the paper (3–15, without the drawings 1, 2 and 14) regenerated as CSV and
//! SVG into a folder, with an `index.html` that sets, per figure, what the paper states beside
//! what this tool computes. One function per figure ([`platform`]: Figs 3–13 on the §IV
//! platform, [`quarter_car`]: Fig 15); [`REGISTRY`] lists them and drives the progress bar;
//! the index page is rendered from their typed [`Figure`] results.

pub mod error;
pub mod platform;
pub mod quarter_car;

use crate::analysis::freq::{check_harmonics, Curve, FreqSpec};
use crate::analysis::simulate::TimeSeries;
use crate::config::Config;
use crate::file::FileError;
use crate::fmu::Fmu;
use crate::plants::Param;
use crate::progress::Progress;
use crate::settings::NumericalSettings;
use crate::table::Table;
use error::{FigureError, Result};
use quick_xml::escape::escape;
use qzs_model::spring::ForceLaw;
use qzs_model::variables::{lookup, Var};
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// What every figure function gets.
pub struct Context<'a> {
    /// The FMU, for the time series.
    pub fmu: &'a Fmu,
    /// Output folder.
    pub out: &'a Path,
    /// Number of harmonics of the harmonic-balance figures (`None`: chosen per curve by the
    /// convergence check).
    pub harmonics: Option<usize>,
    /// Numerical settings of the harmonic-balance figures.
    pub numerics: NumericalSettings,
}

/// One figure's result: what the paper states and what was computed, with its files.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// Figure number as printed, e.g. `"6"`.
    pub number: &'static str,
    /// Title.
    pub title: String,
    /// What the paper states.
    pub paper: &'static str,
    /// What this tool finds, as sentences written from the computed numbers.
    pub findings: Vec<String>,
    /// Files written (CSV and SVG), relative to the output folder.
    pub files: Vec<String>,
}

/// A figure function: one or more figures (pairs such as 4–5 share their computation).
pub type MakeFigures = fn(&Context) -> Result<Vec<Figure>>;

/// Every figure, in order: a label for the progress bar and the function.
pub const REGISTRY: [(&str, MakeFigures); 9] = [
    ("Fig 3", platform::fig03),
    ("Figs 4–5", platform::figs04_05),
    ("Figs 6–7", platform::figs06_07),
    ("Fig 8", platform::fig08),
    ("Fig 9", platform::fig09),
    ("Fig 10", platform::fig10),
    ("Figs 11–12", platform::figs11_12),
    ("Fig 13", platform::fig13),
    ("Fig 15", quarter_car::fig15),
];

/// The paper's §IV platform (`configs/paper-sec4-platform.toml`, built into the binary).
pub fn paper_platform() -> Result<Config> {
    let mut c = Config::default();
    c.load_toml(
        include_str!("../../../configs/paper-sec4-platform.toml"),
        "configs/paper-sec4-platform.toml",
    )?;
    Ok(c)
}

/// `cfg` with the Real or Integer parameter `var` set to `value` (checked).
pub fn with(mut cfg: Config, settings: &[(Var, f64)]) -> Result<Config> {
    for &(var, value) in settings {
        cfg.set_value(lookup(var as u32).expect("a table variable").name, value)?;
    }
    Ok(cfg)
}

/// A frequency sweep over `[from, to]` rad/s with stability, reporting body and sensor.
pub fn omega_spec(ctx: &Context, from: f64, to: f64) -> FreqSpec {
    FreqSpec::over(Param::Omega, from, to)
        .with_harmonics(ctx.harmonics)
        .with_numerics(ctx.numerics)
}

/// Writes `t` as CSV to `name` in the output folder; returns the name.
pub fn write_csv(ctx: &Context, name: &str, t: &Table) -> Result<String> {
    std::fs::write(ctx.out.join(name), t.csv())
        .map_err(FileError::of("writing", Path::new(name)))?;
    Ok(name.to_string())
}

/// The method of `curves` as a finding: the force laws, the numbers of harmonics and the
/// largest change the convergence check found.
pub fn method(curves: &[Curve]) -> String {
    let mut laws: Vec<&str> = vec![];
    let mut hs: Vec<usize> = vec![];
    let (mut change, mut converged) = (0.0f64, true);
    for c in curves {
        let law = match c.family.base.params.sensor.spring.law {
            ForceLaw::Exact => "exact force law (eq 11)",
            ForceLaw::Taylor => "cubic Taylor force law (eq 12)",
        };
        if !laws.contains(&law) {
            laws.push(law);
        }
        if !hs.contains(&c.branch.harmonics) {
            hs.push(c.branch.harmonics);
        }
        if let Some(k) = c.convergence() {
            change = change.max(k.change);
            converged &= k.converged;
        }
    }
    hs.sort_unstable();
    let hs: Vec<String> = hs.iter().map(|h| h.to_string()).collect();
    format!(
        "Harmonic balance with the {}, H = {} ({} curve(s)); with two more harmonics no first-harmonic amplitude changes by more than {change:.0e} of its largest value{}.",
        laws.join(" and "),
        hs.join(", "),
        curves.len(),
        if converged { "" } else { " (NOT converged: see the warnings)" }
    )
}

/// The force law of the FMU runs of `cfg`, as a finding.
pub fn fmu_method(cfg: &Config) -> Result<String> {
    let law = match cfg.parameters()?.sensor.spring.law {
        ForceLaw::Exact => "exact force law (eq 11)",
        ForceLaw::Taylor => "cubic Taylor force law (eq 12)",
    };
    Ok(format!("Time simulation of the FMU with the {law}."))
}

/// The warnings of `curves` (stroke, bistability, early stops) as findings.
pub fn warnings(curves: &[Curve]) -> Vec<String> {
    curves
        .iter()
        .flat_map(|c| c.events.iter().map(move |e| (c, e)))
        .filter(|(_, e)| e.is_warning())
        .map(|(c, e)| {
            crate::analysis::freq::describe(c, e, Param::Omega, &[Var::BodyX, Var::SensorU])
        })
        .collect()
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

/// RMS of `u + x` over RMS of `x` in the second half of a time series: how far u is from −x.
pub fn tracking_error(ts: &TimeSeries) -> Result<f64> {
    let (u, x) = (
        ts.output(Var::SensorU.name())?,
        ts.output(Var::BodyX.name())?,
    );
    let h = u.len() / 2;
    let d: Vec<f64> = u[h..].iter().zip(&x[h..]).map(|(a, b)| a + b).collect();
    Ok(rms(&d) / rms(&x[h..]))
}

/// Generates every figure into `out`; returns the path of `index.html`.
pub fn all(
    fmu: &Fmu,
    out: &Path,
    harmonics: Option<usize>,
    numerics: NumericalSettings,
    progress: Progress,
) -> Result<PathBuf> {
    if let Some(h) = harmonics {
        check_harmonics(h)?;
    }
    numerics.validate()?;
    std::fs::create_dir_all(out).map_err(FileError::of("creating", out))?;
    let ctx = Context {
        fmu,
        out,
        harmonics,
        numerics,
    };
    let bar = progress.bar("figures", REGISTRY.len(), "steps");
    let mut figures = vec![];
    for (label, make) in REGISTRY {
        bar.set_message(label);
        figures.extend(make(&ctx).map_err(|e| FigureError::Figure {
            figure: label.to_string(),
            source: Box::new(e),
        })?);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let index = out.join("index.html");
    std::fs::write(&index, index_html(&figures, harmonics, &numerics))
        .map_err(FileError::of("writing", &index))?;
    Ok(index)
}

/// The index page from the figures' results.
pub fn index_html(
    figures: &[Figure],
    harmonics: Option<usize>,
    numerics: &NumericalSettings,
) -> String {
    let v = numerics.validity;
    let h = harmonics.map_or(
        "H chosen per curve from 5 up until two more harmonics change no amplitude by more than 0.1 % (each figure states its H)".to_string(),
        |h| format!("H = {h}"),
    );
    let mut html = String::from("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>QZS sensor: the paper's figures</title><style>body{font-family:sans-serif;max-width:64em;margin:auto} td{vertical-align:top;padding:4px 8px} img{max-width:100%}</style></head><body>\n<h1>The paper's figures, recomputed</h1>\n");
    writeln!(html, "<p>Generated by <code>qzs figures</code>. Harmonic balance: {h}, pseudo-arclength continuation, Floquet stability (dashed curves are unstable); a sweep leaves a branch only at a located fold or loss of stability and lands where a time simulation from there settles. Points whose sensor stroke exceeds the validity limit ({} × (l0 − λ0) for the exact law, a {} % force error for the Taylor law; <code>[numerics.validity]</code>) are solutions of the equations, not motions of the device, and are listed as warnings. Time series: the FMU through the <code>fmi</code> crate. Figs 1, 2 and 14 are drawings and are not reproduced.</p>", v.geometry_fraction, v.taylor_tolerance * 100.0).ok();
    for f in figures {
        write!(html, "<h2>Fig {}: {}</h2>\n<table><tr><td><b>Paper</b></td><td>{}</td></tr><tr><td><b>This tool</b></td><td><ul>", f.number, escape(&f.title), escape(f.paper)).ok();
        for c in &f.findings {
            write!(html, "<li>{}</li>", escape(c)).ok();
        }
        html.push_str("</ul></td></tr></table>\n<p>");
        for file in &f.files {
            write!(html, "<a href=\"{file}\">{file}</a> ").ok();
        }
        html.push_str("</p>\n");
        for file in f.files.iter().filter(|f| f.ends_with(".svg")) {
            writeln!(html, "<img src=\"{file}\" alt=\"{file}\">").ok();
        }
    }
    html.push_str("</body></html>\n");
    html
}
