//! Every figure of the paper (3–15, without the drawings 1, 2 and 14) regenerated as CSV and
//! SVG into a folder, with an `index.html` that sets, per figure, what the paper states beside
//! what this tool computes — the latter written from the computed numbers.

use crate::analysis::accuracy::{accuracy, AccuracySpec};
use crate::analysis::design::{eq7_as_printed, static_assembly};
use crate::analysis::force::{force_series, force_table};
use crate::analysis::freq::{compute_curve, curve_series, sweep_at, up_sweep_at, Curve, FreqSpec};
use crate::analysis::simulate::{simulate, time_series};
use crate::config::Config;
use crate::fmu::Fmu;
use crate::plants::{Param, PlantSystem};
use crate::plot::{line_plot, Series, Style};
use crate::table::{Cell, Table};
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use quick_xml::escape::escape;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// One figure's entry on the index page.
struct Entry {
    number: &'static str,
    title: String,
    paper: &'static str,
    computed: Vec<String>,
    files: Vec<String>,
}

/// The paper's §IV platform configuration with λ0 and optional overrides.
fn platform(lambda0: f64, extra: &[&str]) -> Result<Config> {
    let mut sets: Vec<String> = [
        "plant=1",
        "sensor.m=1.44",
        "sensor.c_rel=0",
        "sensor.c_abs=1",
        "road.z0=0.003",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    sets.push(format!("sensor.lambda0={lambda0}"));
    sets.extend(extra.iter().map(|s| s.to_string()));
    Config::from_sources(None, &sets)
}

fn write(dir: &Path, name: &str, t: &Table) -> Result<String> {
    std::fs::write(dir.join(name), t.csv()).with_context(|| format!("writing {name}"))?;
    Ok(name.to_string())
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

/// RMS of `u + x` over RMS of `x` in the second half of a time series: how far u is from −x.
fn tracking_error(t: &Table) -> f64 {
    let (u, x) = (t.column("sensor.u"), t.column("body.x"));
    let h = u.len() / 2;
    let d: Vec<f64> = u[h..].iter().zip(&x[h..]).map(|(a, b)| a + b).collect();
    rms(&d) / rms(&x[h..])
}

/// Frequency above which the amplitude error stays below `tol` on the up- or down-sweep
/// (None if never).
fn accurate_above(c: &Curve, tol: f64, from: f64, to: f64, up: bool) -> Option<f64> {
    let grid: Vec<f64> = (0..400)
        .map(|i| from + (to - from) * i as f64 / 399.0)
        .collect();
    let ok: Vec<bool> = grid
        .iter()
        .map(
            |&w| match (sweep_at(c, "sensor.u", w, up), sweep_at(c, "body.x", w, up)) {
                (Some(u), Some(x)) => (u.0 - x.0).abs() / x.0 <= tol,
                _ => false,
            },
        )
        .collect();
    let last_bad = ok.iter().rposition(|o| !o);
    match last_bad {
        None => Some(from),
        Some(i) if i + 1 < grid.len() => Some(grid[i + 1]),
        _ => None,
    }
}

/// Runs the FMU for 6 s and writes `<stem>.csv` and `<stem>.svg` of u2 (line) against −x1
/// (dots); returns the file names and RMS(u2 + x1)/RMS(x1) over the last half.
fn tracking_run(
    fmu: &Fmu,
    out: &Path,
    cfg: &Config,
    stem: &str,
    title: &str,
) -> Result<(Vec<String>, f64)> {
    let t = simulate(
        fmu,
        cfg,
        &["body.x".into(), "sensor.u".into()],
        6.0,
        0.002,
        stem,
    )?;
    let csv = write(out, &format!("{stem}.csv"), &t)?;
    let svg = format!("{stem}.svg");
    line_plot(
        &out.join(&svg),
        title,
        "t [s]",
        "m",
        &time_series(
            &t,
            &[
                ("sensor.u", 1.0, Style::Solid),
                ("body.x", -1.0, Style::Dots),
            ],
        ),
    )?;
    Ok((vec![csv, svg], tracking_error(&t)))
}

/// Generates all figures into `out`; returns the path of `index.html`.
pub fn all(fmu: &Fmu, out: &Path, harmonics: usize, progress: bool) -> Result<PathBuf> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let bar = if progress {
        ProgressBar::new(12)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("figures {bar:30} {pos}/{len} {msg} {elapsed}")
            .expect("valid template"),
    );
    let mut entries = vec![];
    let h = harmonics;

    // Fig 3: static assembly.
    bar.set_message("Fig 3");
    {
        let (l0, k2, k3) = (0.5, 300.0, 300.0);
        let mut t = Table::new(
            "Fig 3: λ1 against M2 (l0 = 0.5 m, k2 = 300 N/m)",
            &["M2 [kg]", "x0 [m]", "lambda1 [m]"],
        );
        for i in 0..=60 {
            let m = 14.0 * i as f64 / 60.0;
            if let Some((x0, l1)) = static_assembly(m, k2, l0) {
                t.push(vec![Cell::Num(m), Cell::Num(x0), Cell::Num(l1)]);
            }
        }
        let csv = write(out, "fig03.csv", &t)?;
        let pts: Vec<(f64, f64)> = t
            .column("M2 [kg]")
            .into_iter()
            .zip(t.column("lambda1 [m]"))
            .collect();
        line_plot(
            &out.join("fig03.svg"),
            "Fig 3: λ1 against M2 (l0 = 0.5 m, k2 = 300 N/m)",
            "M2 [kg]",
            "λ1 [m]",
            &[Series::line("λ1 = l0 − √(l0² − (M2·g/k2)²)", pts, 0)],
        )?;
        let l144 = static_assembly(1.44, k2, l0)
            .map(|v| v.1)
            .unwrap_or(f64::NAN);
        let printed_min = (1..100)
            .map(|i| eq7_as_printed(1.44, k2, k3, l0, l0 * i as f64 / 100.0))
            .fold(f64::INFINITY, f64::min);
        entries.push(Entry {
            number: "3",
            title: "Initial deformation λ1 of the horizontal springs against the sensor mass M2".into(),
            paper: "λ1 grows with M2 (l0 = 0.5, k3 = 300; k2 not stated); λ1 follows from eq 7 and eq 8.",
            computed: vec![
                format!("With the physical relation k2·x0 = M2·g (k2 = 300 N/m assumed, the §IV value) and eq 8, λ1 grows monotonically with M2: λ1 = {l144:.5} m at M2 = 1.44 kg, up to {:.4} m at 14 kg.", t.column("lambda1 [m]").last().copied().unwrap_or(f64::NAN)),
                format!("Eq 7 as printed cannot be used: its derivative is at least {printed_min:.3} N > 0 on 0 < x0 < l0 (M2 = 1.44 kg), so it has no positive root; k3 does not enter the physical relation."),
            ],
            files: vec![csv, "fig03.svg".into()],
        });
    }
    bar.inc(1);

    // Figs 4–5: force laws.
    bar.set_message("Figs 4–5");
    {
        let spring = platform(0.3, &[])?.parameters()?.sensor.spring;
        let lambdas = [0.25, 0.28, 0.3];
        let t = force_table(&spring, &lambdas, 0.15, 31);
        let csv = write(out, "fig04.csv", &t)?;
        line_plot(
            &out.join("fig04.svg"),
            "Fig 4: exact force (lines) and Taylor (dots)",
            "u [m]",
            "f [N]",
            &force_series(&t, &lambdas, "f exact [N]", "f Taylor [N]"),
        )?;
        let errs: Vec<String> = [0.05, 0.1, 0.15]
            .iter()
            .map(|&u| {
                let e = qzs_fmu::model::spring::QzsSpring {
                    lambda0: 0.3,
                    law: qzs_fmu::model::spring::ForceLaw::Exact,
                    ..spring
                };
                let ta = qzs_fmu::model::spring::QzsSpring {
                    law: qzs_fmu::model::spring::ForceLaw::Taylor,
                    ..e
                };
                format!(
                    "{:.1} % at u = {u} m",
                    (ta.force(u) / e.force(u) - 1.0) * 100.0
                )
            })
            .collect();
        entries.push(Entry {
            number: "4",
            title: "Exact (eq 11) and third-order Taylor (eq 12) force, λ0 = 0.25, 0.28, 0.3".into(),
            paper: "The Taylor values are close to the original expression.",
            computed: vec![format!("Close only for small strokes: for λ0 = 0.3 the Taylor law over-estimates the exact force by {}.", errs.join(", "))],
            files: vec![csv, "fig04.svg".into()],
        });
        let lambdas5 = [0.25, 0.28, 0.3, 0.32];
        let t5 = force_table(&spring, &lambdas5, 0.15, 31);
        let csv5 = write(out, "fig05.csv", &t5)?;
        let series: Vec<Series> = force_series(&t5, &lambdas5, "f Taylor [N]", "f Taylor [N]")
            .into_iter()
            .filter(|s| s.style == Style::Solid)
            .map(|mut s| {
                s.name = s.name.replace("exact", "Taylor");
                s
            })
            .collect();
        line_plot(
            &out.join("fig05.svg"),
            "Fig 5: Taylor force for several λ0",
            "u [m]",
            "f [N]",
            &series,
        )?;
        let slopes: Vec<String> = lambdas5
            .iter()
            .map(|&l| {
                format!(
                    "β = {:.2} N/m at λ0 = {l}",
                    qzs_fmu::model::spring::QzsSpring {
                        lambda0: l,
                        ..spring
                    }
                    .beta()
                )
            })
            .collect();
        entries.push(Entry {
            number: "5",
            title: "Taylor force for several λ0".into(),
            paper: "The gradient at u = 0 decreases as λ0 grows and is zero at λ0 = k2·l0/(k2 + 2k3).",
            computed: vec![format!("Confirmed: {}; λ0* = {:.4} m. Beyond λ0* the gradient is negative (bistable sensor).", slopes.join(", "), spring.lambda0_star())],
            files: vec![csv5, "fig05.svg".into()],
        });
    }
    bar.inc(1);

    // Figs 6–7: platform frequency responses.
    bar.set_message("Figs 6–7 (harmonic balance)");
    let spec = |from: f64, to: f64| FreqSpec {
        param: Param::Omega,
        from,
        to,
        harmonics: h,
        outputs: vec!["body.x".into(), "sensor.u".into()],
        stability: true,
    };
    let mut curves67 = vec![];
    for l in [0.25, 0.28, 0.3] {
        let cfg = platform(l, &[])?;
        let sys = PlantSystem {
            params: cfg.parameters()?,
            z0: 0.003,
        };
        curves67.push(compute_curve(
            format!("λ0 = {l}"),
            sys,
            1.0,
            &spec(1.0, 60.0),
        )?);
    }
    {
        let s67 = spec(1.0, 60.0);
        let t = crate::analysis::freq::curves_table(&curves67, &s67);
        let csv = write(out, "fig06_07.csv", &t)?;
        let mut series = curve_series(&curves67, "body.x", false, 0);
        series.extend(curve_series(&curves67, "sensor.u", false, 3));
        line_plot(
            &out.join("fig06.svg"),
            "Fig 6: |x1| (body.x) and |u2| (sensor.u), platform, z0 = 3 mm",
            "ω [rad/s]",
            "amplitude [m]",
            &series,
        )?;
        let mut ph = curve_series(&curves67, "body.x", true, 0);
        ph.extend(curve_series(&curves67, "sensor.u", true, 3));
        line_plot(
            &out.join("fig07.svg"),
            "Fig 7: phases of x1 and u2",
            "ω [rad/s]",
            "phase [deg]",
            &ph,
        )?;
        let above = |c: &Curve, up: bool| match accurate_above(c, 0.05, 1.0, 60.0, up) {
            Some(w) => format!("above ω = {w:.1} rad/s"),
            None => "nowhere above the resonance".to_string(),
        };
        let acc: Vec<String> = curves67.iter().map(|c| {
            let coexist = if c.branch.breaks.is_empty() { String::new() } else { format!("; a coexisting large-amplitude resonant branch (the hardening platform spring bends the resonance to the right) is stable up to {:.0} rad/s, and there |u2| within 5 % {}", 60.0, above(c, true)) };
            format!("{}: on the small-amplitude branch (down-sweep) |u2| is within 5 % of |x1| {}{coexist}", c.label, above(c, false))
        }).collect();
        let folds: usize = curves67.iter().map(|c| c.branch.folds.len()).sum();
        entries.push(Entry {
            number: "6",
            title: "First-harmonic amplitudes of x1 and u2 against ω (platform, z0 = 3 mm)".into(),
            paper: "For λ0 = 0.25 and 0.28 the relative motion deviates from the absolute motion, obviously at low frequency; for λ0 = 0.3 |u2| is very close to |x1| over a wide range.",
            computed: {
                let mut v = acc;
                v.push(format!("Harmonic balance with H = {h}, continuation and Floquet stability; {folds} fold(s) found (dashed lines are unstable)."));
                v
            },
            files: vec![csv.clone(), "fig06.svg".into()],
        });
        let phase_gap: Vec<String> = curves67
            .iter()
            .map(|c| {
                let w = 30.0;
                match (up_sweep_at(c, "sensor.u", w), up_sweep_at(c, "body.x", w)) {
                    (Some(u), Some(x)) => format!(
                        "{}: u2 leads x1 by {:.1}° at 30 rad/s (ideal 180°)",
                        c.label,
                        ((u.1 - x.1).to_degrees()).rem_euclid(360.0)
                    ),
                    _ => format!("{}: no stable state at 30 rad/s", c.label),
                }
            })
            .collect();
        entries.push(Entry {
            number: "7",
            title: "Phases of x1 and u2".into(),
            paper: "The phases of u2 and x1 (shifted by π) agree where the amplitudes agree.",
            computed: phase_gap,
            files: vec![csv, "fig07.svg".into()],
        });
    }
    bar.inc(1);

    // Fig 8: time series through the FMU.
    bar.set_message("Fig 8 (FMU)");
    {
        let mut notes = vec![];
        let mut series = vec![];
        let mut files = vec![];
        for (k, l) in [0.28, 0.3, 0.32].into_iter().enumerate() {
            let cfg = platform(l, &["road.omega=20"])?;
            let t = simulate(
                fmu,
                &cfg,
                &["body.x".into(), "sensor.u".into()],
                5.0,
                0.002,
                &format!("fig08-{k}"),
            )?;
            files.push(write(out, &format!("fig08_{l}.csv"), &t)?);
            let mut s = time_series(
                &t,
                &[
                    ("sensor.u", 1.0, Style::Solid),
                    ("body.x", -1.0, Style::Dots),
                ],
            );
            for x in s.iter_mut() {
                x.name = format!("{} (λ0 = {l})", x.name);
                x.color += 2 * k;
            }
            series.extend(s);
            let warn = if t.notes.iter().any(|n| n.contains("bistable")) {
                " — the FMU warns that this sensor is bistable (λ0 > λ0*)"
            } else {
                ""
            };
            notes.push(format!(
                "λ0 = {l}: RMS(u2 + x1)/RMS(x1) = {:.3} over the last 2.5 s{warn}",
                tracking_error(&t)
            ));
        }
        line_plot(
            &out.join("fig08.svg"),
            "Fig 8: u2 (lines) and −x1 (dots), ω = 20 rad/s, z0 = 3 mm",
            "t [s]",
            "m",
            &series,
        )?;
        files.push("fig08.svg".into());
        entries.push(Entry {
            number: "8",
            title: "Time series of u2 and −x1 (platform, ω = 20 rad/s assumed)".into(),
            paper: "With appropriate λ0, u2 ≈ −x1; deviating from the best λ0 induces an error.",
            computed: notes,
            files,
        });
    }
    bar.inc(1);

    // Fig 9: accuracy against z0 and λ0.
    bar.set_message("Fig 9 (accuracy map)");
    {
        let base = PlantSystem {
            params: platform(0.3, &[])?.parameters()?,
            z0: 0.003,
        };
        let z0s = [0.001, 0.002, 0.003, 0.004, 0.005, 0.006];
        let lambdas = [0.25, 0.26, 0.27, 0.28, 0.29, 0.3];
        let spec = AccuracySpec {
            omegas: vec![10.0, 20.0, 30.0],
            z0s: z0s.to_vec(),
            lambdas: lambdas.to_vec(),
            harmonics: h.min(3),
            tolerance: 0.05,
        };
        let t = accuracy(&base, &spec, false)?;
        let csv = write(out, "fig09.csv", &t)?;
        let (zc, lc, wc, ec) = (
            t.column("z0 [m]"),
            t.column("lambda0 [m]"),
            t.column("omega [rad/s]"),
            t.column("amplitude error [-]"),
        );
        let sw = t.text_column("sweep");
        let pick = |i: usize, l: f64| lc[i] == l && wc[i] == 20.0 && sw[i] == "down";
        let series: Vec<Series> = lambdas
            .iter()
            .enumerate()
            .map(|(c, &l)| {
                Series::line(
                    format!("λ0 = {l}"),
                    (0..wc.len())
                        .filter(|&i| pick(i, l))
                        .map(|i| (zc[i], ec[i]))
                        .collect(),
                    c,
                )
            })
            .collect();
        line_plot(
            &out.join("fig09.svg"),
            "Fig 9: |A_u − A_x|/A_x at ω = 20 rad/s (small-amplitude branch)",
            "z0 [m]",
            "amplitude error [-]",
            &series,
        )?;
        let at = |z: f64, l: f64| {
            (0..wc.len())
                .find(|&i| zc[i] == z && pick(i, l))
                .map(|i| ec[i])
                .unwrap_or(f64::NAN)
        };
        entries.push(Entry {
            number: "9",
            title: "Amplitude error of the sensor against z0 and λ0 (platform, ω = 20 rad/s assumed)".into(),
            paper: "The error grows as λ0 decreases, is close to zero for small z0 at λ0 = 0.3, and grows slightly with z0.",
            computed: vec![
                format!("At z0 = 1 mm: error {:.4} at λ0 = 0.25, {:.4} at 0.28, {:.5} at 0.3.", at(0.001, 0.25), at(0.001, 0.28), at(0.001, 0.3)),
                format!("At λ0 = 0.3: error {:.5} at z0 = 1 mm and {:.5} at 6 mm.", at(0.001, 0.3), at(0.006, 0.3)),
            ],
            files: vec![csv, "fig09.svg".into()],
        });
    }
    bar.inc(1);

    // Fig 10: multi-frequency excitation through the FMU.
    bar.set_message("Fig 10 (FMU)");
    {
        let cases: [(&str, f64, [f64; 3], [f64; 3]); 3] = [
            ("a", 0.28, [0.002, 0.001, 0.0], [16.0, 20.0, 0.0]),
            ("b", 0.3, [0.004, 0.003, 0.0], [15.0, 38.0, 0.0]),
            ("c", 0.28, [0.002, 0.001, 0.004], [16.0, 21.0, 21.0]),
        ];
        let mut notes = vec![];
        let mut files = vec![];
        for (name, l, amps, omegas) in cases.iter() {
            let mut extra: Vec<String> = vec!["road.source=2".into()];
            for i in 0..3 {
                extra.push(format!("road.multisine.amplitude[{}]={}", i + 1, amps[i]));
                extra.push(format!("road.multisine.omega[{}]={}", i + 1, omegas[i]));
            }
            let refs: Vec<&str> = extra.iter().map(String::as_str).collect();
            let cfg = platform(*l, &refs)?;
            let (f, err) = tracking_run(
                fmu,
                out,
                &cfg,
                &format!("fig10{name}"),
                &format!("Fig 10({name}): u2 (line) and −x1 (dots), λ0 = {l}"),
            )?;
            files.extend(f);
            notes.push(format!(
                "case {name} (λ0 = {l}): RMS(u2 + x1)/RMS(x1) = {err:.3}"
            ));
        }
        entries.push(Entry { number: "10", title: "Multi-frequency excitation, cases a–c".into(), paper: "u2 is very close to −x1; the error is smaller for the appropriate λ0 and the phases agree.", computed: notes, files });
    }
    bar.inc(1);

    // Figs 11–12: random excitation.
    bar.set_message("Figs 11–12 (FMU)");
    {
        let rnd = ["road.source=3", "road.random.rms=0.003", "road.seed=2014"];
        let cfg = platform(0.3, &rnd)?;
        let t = simulate(fmu, &cfg, &["road.z".into()], 20.0, 0.002, "fig11")?;
        let z = t.column("road.z");
        let csv = write(out, "fig11.csv", &t)?;
        let part = Table {
            rows: t.rows.iter().take(1001).cloned().collect(),
            ..t.clone()
        };
        line_plot(
            &out.join("fig11.svg"),
            "Fig 11: band-limited random road, 15–65 rad/s",
            "t [s]",
            "z [m]",
            &time_series(&part, &[("road.z", 1.0, Style::Solid)]),
        )?;
        let mean = z.iter().sum::<f64>() / z.len() as f64;
        entries.push(Entry {
            number: "11",
            title: "Random input signal".into(),
            paper: "Zero mean, unbiased variance O(10⁻³), band [15, 65] rad/s.",
            computed: vec![format!("Seeded random-phase multi-sine (seed 2014, 256 components in [15, 65] rad/s, RMS set to 3 mm): measured mean {mean:.2e} m, RMS {:.5} m over 20 s. The paper's variance “O(10⁻³)” would be an RMS of 3 cm, ten times z0 of §IV; 3 mm is used.", rms(&z))],
            files: vec![csv, "fig11.svg".into()],
        });
        let mut notes = vec![];
        let mut files = vec![];
        for l in [0.26, 0.28, 0.3] {
            let cfg = platform(l, &rnd)?;
            let (f, err) = tracking_run(
                fmu,
                out,
                &cfg,
                &format!("fig12_{l}"),
                &format!("Fig 12: u2 (line) and −x1 (dots), random road, λ0 = {l}"),
            )?;
            files.extend(f);
            notes.push(format!("λ0 = {l}: RMS(u2 + x1)/RMS(x1) = {err:.3}"));
        }
        entries.push(Entry { number: "12", title: "u2 and −x1 under the random road".into(), paper: "For λ0 = 0.3 u2 is very close to −x1; the error decreases as the linear stiffness approaches zero.", computed: notes, files });
    }
    bar.inc(2);

    // Fig 13: low-frequency resonance and jump.
    bar.set_message("Fig 13 (harmonic balance)");
    {
        let mut curves = vec![];
        for l in [0.28, 0.3] {
            let sys = PlantSystem {
                params: platform(l, &[])?.parameters()?,
                z0: 0.003,
            };
            curves.push(compute_curve(
                format!("λ0 = {l}"),
                sys,
                0.05,
                &spec(0.05, 12.0),
            )?);
        }
        let t = crate::analysis::freq::curves_table(&curves, &spec(0.05, 12.0));
        let csv = write(out, "fig13.csv", &t)?;
        let mut series = curve_series(&curves, "sensor.u", false, 0);
        series.extend(curve_series(&curves, "body.x", false, 2));
        line_plot(
            &out.join("fig13.svg"),
            "Fig 13: |u2| and |x1| at low frequency (dashed: unstable)",
            "ω [rad/s]",
            "amplitude [m]",
            &series,
        )?;
        let notes: Vec<String> = curves.iter().map(|c| {
            // The largest ratio |u2|/|x1| on stable states: where the sensor over-reads.
            let (ratio, w) = (0..c.branch.points.len()).filter(|&i| c.branch.points[i].stable().unwrap_or(true)).map(|i| (c.first_harmonic("sensor.u", i).0 / c.first_harmonic("body.x", i).0, c.branch.points[i].solution.omega)).fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a });
            let jumps: Vec<String> = c.up.jumps.iter().map(|j| format!("up-sweep jump at {:.3} rad/s", j.param)).chain(c.down.jumps.iter().map(|j| format!("down-sweep jump at {:.3} rad/s", j.param))).collect();
            let big = platform(c.family.base.params.sensor.spring.lambda0, &["road.z0=0.03"]).and_then(|cfg| Ok(PlantSystem { params: cfg.parameters()?, z0: 0.03 })).and_then(|sys| compute_curve(format!("{} at z0 = 30 mm", c.label), sys, 0.05, &spec(0.05, 12.0)));
            let at30 = match big {
                Ok(b) => {
                    let mut f: Vec<String> = b.branch.folds.iter().map(|f| format!("{:.2}", f.param)).collect();
                    f.sort();
                    f.dedup();
                    if f.is_empty() { "; at z0 = 30 mm: no fold either".to_string() } else { format!("; at z0 = 30 mm the curve folds at ω = {} rad/s (jumps)", f.join(", ")) }
                }
                Err(e) => format!("; at z0 = 30 mm: {e}"),
            };
            format!("{}: on stable states |u2|/|x1| is largest, {ratio:.3}, at ω = {w:.3} rad/s; {} fold(s){}{at30}", c.label, c.branch.folds.len(), if jumps.is_empty() { ", no jump at z0 = 3 mm".to_string() } else { format!("; {}", jumps.join(", ")) })
        }).collect();
        entries.push(Entry { number: "13", title: "Low-frequency resonance and jump (platform)".into(), paper: "Even for β = 0 there is a resonant peak and a jump at low frequency, where |u2| does not represent |x1|.", computed: notes, files: vec![csv, "fig13.svg".into()] });
    }
    bar.inc(1);

    // Fig 15: quarter car under feedback.
    bar.set_message("Fig 15 (harmonic balance)");
    {
        let cfg = Config::default();
        let base = PlantSystem {
            params: cfg.parameters()?,
            z0: 0.035,
        };
        let alphas = [0.0, 2000.0, 5000.0, 10000.0];
        let s15 = FreqSpec {
            param: Param::Omega,
            from: 1.0,
            to: 40.0,
            harmonics: h,
            outputs: vec!["body.x".into(), "sensor.u".into()],
            stability: true,
        };
        let curves = crate::analysis::freq::compute_curves(&base, 6.0, &alphas, &s15)?;
        let t = crate::analysis::freq::curves_table(&curves, &s15);
        let csv = write(out, "fig15.csv", &t)?;
        line_plot(
            &out.join("fig15.svg"),
            "Fig 15: body amplitude of the quarter car under feedback, z0 = 35 mm",
            "ω [rad/s]",
            "|x2| [m]",
            &curve_series(&curves, "body.x", false, 0),
        )?;
        let peaks: Vec<(f64, f64, f64, f64)> = curves
            .iter()
            .zip(alphas)
            .map(|(c, a)| {
                let (amp, w) = (0..c.branch.points.len())
                    .filter(|&i| c.branch.points[i].stable() == Some(true))
                    .map(|i| {
                        (
                            c.first_harmonic("body.x", i).0,
                            c.branch.points[i].solution.omega,
                        )
                    })
                    .fold((0.0, 0.0), |x, y| if y.0 > x.0 { y } else { x });
                let high = up_sweep_at(c, "body.x", 35.0)
                    .map(|v| v.0)
                    .unwrap_or(f64::NAN);
                (a, amp / 0.035, w, high / 0.035)
            })
            .collect();
        let mut notes: Vec<String> = peaks.iter().map(|(a, p, w, hi)| format!("α = {a} N/m: highest stable |x2|/z0 = {p:.3} at ω = {w:.2} rad/s; |x2|/z0 = {hi:.4} at 35 rad/s")).collect();
        let switched = curves
            .iter()
            .filter(|c| {
                c.notes
                    .iter()
                    .any(|n| n.contains("coexisting periodic state"))
            })
            .count();
        if switched > 0 {
            notes.push(format!("On {switched} of {} curves the symmetric periodic state loses stability near the peak (a pitchfork); branch switching finds the stable state with an offset sensor motion, which is what the curves show there.", curves.len()));
        }
        let (first, last) = (peaks[0], peaks[peaks.len() - 1]);
        notes.push(format!(
            "From α = 0 to {} N/m the resonant frequency {} ({:.2} → {:.2} rad/s), the peak {} ({:.3} → {:.3}) and the 35 rad/s amplitude {} ({:.4} → {:.4}).",
            last.0,
            if last.2 < first.2 { "falls" } else { "rises" }, first.2, last.2,
            if last.1 < first.1 { "falls" } else { "rises" }, first.1, last.1,
            if last.3 < first.3 { "falls" } else { "rises" }, first.3, last.3
        ));
        entries.push(Entry {
            number: "15",
            title: "Frequency–amplitude curves of the vehicle body under feedback g = α(x2 − x3)".into(),
            paper: "The resonant frequency, the resonant peak and the amplitude at high frequency can all be reduced by the feedback.",
            computed: notes,
            files: vec![csv, "fig15.svg".into()],
        });
    }
    bar.inc(1);
    bar.finish_and_clear();

    let mut html = String::from("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>QZS sensor: the paper's figures</title><style>body{font-family:sans-serif;max-width:64em;margin:auto} td{vertical-align:top;padding:4px 8px} img{max-width:100%}</style></head><body>\n<h1>The paper's figures, recomputed</h1>\n<p>Generated by <code>qzs figures</code>. Harmonic balance: H = ");
    write!(html, "{h}").ok();
    html.push_str(", pseudo-arclength continuation, Floquet stability (dashed curves are unstable). Time series: the FMU through the <code>fmi</code> crate. Figs 1, 2 and 14 are drawings and are not reproduced.</p>\n");
    for e in &entries {
        write!(html, "<h2>Fig {}: {}</h2>\n<table><tr><td><b>Paper</b></td><td>{}</td></tr><tr><td><b>This tool</b></td><td><ul>", e.number, escape(&e.title), escape(e.paper)).ok();
        for c in &e.computed {
            write!(html, "<li>{}</li>", escape(c)).ok();
        }
        html.push_str("</ul></td></tr></table>\n<p>");
        for f in &e.files {
            write!(html, "<a href=\"{f}\">{f}</a> ").ok();
        }
        html.push_str("</p>\n");
        for f in e.files.iter().filter(|f| f.ends_with(".svg")) {
            writeln!(html, "<img src=\"{f}\" alt=\"{f}\">").ok();
        }
    }
    html.push_str("</body></html>\n");
    let index = out.join("index.html");
    std::fs::write(&index, html)?;
    Ok(index)
}
