//! Figs 3–13: static assembly, force laws and the §IV platform (harmonic balance and FMU time
//! series). Each function computes its figures' data, writes CSV and SVG, and returns the
//! findings written from the computed numbers.

use super::error::Result;
use super::{
    fmu_method, method, omega_spec, paper_platform, tracking_error, warnings, with, write_csv,
    Context, Figure,
};
use crate::analysis::accuracy::{errors_of, Errors};
use crate::analysis::design::{eq7_as_printed, static_assembly};
use crate::analysis::force::force_points;
use crate::analysis::freq::{compute_curve, sweep_state, Curve, Direction, Event};
use crate::analysis::simulate::{simulate, SimulateSpec, TimeSeries};
use crate::config::Config;
use crate::plot::{line_plot, plot, PlotSpec, Series, Style};
use crate::table::{Cell, Table};
use crate::views::force::{force_series, force_table, ForceCurves};
use crate::views::freq::{curve_series, curves_table};
use crate::views::simulate::{series_table, time_series};
use qzs_model::spring::{ForceLaw, QzsSpring, StrokeProblem};
use qzs_model::variables::Var;

/// The §IV platform with pre-compression `lambda0` [m].
fn platform(lambda0: f64) -> Result<Config> {
    with(paper_platform()?, &[(Var::SensorLambda0, lambda0)])
}

/// Fig 3: λ1 against the sensor mass.
pub fn fig03(ctx: &Context) -> Result<Vec<Figure>> {
    let (l0, k2, k3) = (0.5, 300.0, 300.0);
    let title = format!("Fig 3: λ1 against M2 (l0 = {l0} m, k2 = {k2} N/m)");
    let title = title.as_str();
    let pts: Vec<(f64, f64, f64)> = (0..=60)
        .map(|i| 14.0 * i as f64 / 60.0)
        .filter_map(|m| static_assembly(m, k2, l0).map(|(x0, l1)| (m, x0, l1)))
        .collect();
    let mut t = Table::new(title, &["M2 [kg]", "x0 [m]", "lambda1 [m]"]);
    t.rows = pts
        .iter()
        .map(|&(m, x, l)| vec![Cell::Num(m), Cell::Num(x), Cell::Num(l)])
        .collect();
    let csv = write_csv(ctx, "fig03.csv", &t)?;
    let line = pts.iter().map(|&(m, _, l)| (m, l)).collect();
    line_plot(
        &ctx.out.join("fig03.svg"),
        title,
        "M2 [kg]",
        "λ1 [m]",
        &[Series::line("λ1 = l0 − √(l0² − (M2·g/k2)²)", line, 0)],
    )?;
    let l144 = static_assembly(1.44, k2, l0).map_or(f64::NAN, |v| v.1);
    let printed_min = (1..100)
        .map(|i| eq7_as_printed(1.44, k2, k3, l0, l0 * i as f64 / 100.0))
        .fold(f64::INFINITY, f64::min);
    let top = pts.last().map_or(f64::NAN, |p| p.2);
    Ok(vec![Figure {
        number: "3",
        title: "Initial deformation λ1 of the horizontal springs against the sensor mass M2".into(),
        paper: "λ1 grows with M2 (l0 = 0.5, k3 = 300; k2 not stated); λ1 follows from eq 7 and eq 8.",
        findings: vec![
            format!("With the physical relation k2·x0 = M2·g (k2 = {k2} N/m assumed, the §IV value) and eq 8, λ1 grows monotonically with M2: λ1 = {l144:.5} m at M2 = 1.44 kg, up to {top:.4} m at 14 kg."),
            format!("Eq 7 as printed cannot be used: its derivative is at least {printed_min:.3} N > 0 on 0 < x0 < l0 (M2 = 1.44 kg), so it has no positive root; k3 does not enter the physical relation."),
        ],
        files: vec![csv, "fig03.svg".into()],
    }])
}

/// Figs 4–5: exact and Taylor force laws.
pub fn figs04_05(ctx: &Context) -> Result<Vec<Figure>> {
    let spring = platform(0.3)?.parameters()?.sensor.spring;
    let lambdas = [0.25, 0.28, 0.3];
    let pts = force_points(&spring, &lambdas, 0.15, 31);
    let csv = write_csv(ctx, "fig04.csv", &force_table(&spring, &pts))?;
    line_plot(
        &ctx.out.join("fig04.svg"),
        "Fig 4: exact force (lines) and Taylor (dots)",
        "u [m]",
        "f [N]",
        &force_series(&pts, &lambdas, ForceCurves::Both),
    )?;
    let exact = QzsSpring {
        lambda0: 0.3,
        law: ForceLaw::Exact,
        ..spring
    };
    let taylor = QzsSpring {
        law: ForceLaw::Taylor,
        ..exact
    };
    let errs: Vec<String> = [0.05, 0.1, 0.15]
        .iter()
        .map(|&u| {
            format!(
                "{:.1} % at u = {u} m",
                (taylor.force(u) / exact.force(u) - 1.0) * 100.0
            )
        })
        .collect();
    let lambdas5 = [0.25, 0.28, 0.3, 0.32];
    let pts5 = force_points(&spring, &lambdas5, 0.15, 31);
    let csv5 = write_csv(ctx, "fig05.csv", &force_table(&spring, &pts5))?;
    line_plot(
        &ctx.out.join("fig05.svg"),
        "Fig 5: Taylor force for several λ0",
        "u [m]",
        "f [N]",
        &force_series(&pts5, &lambdas5, ForceCurves::Taylor),
    )?;
    let slopes: Vec<String> = lambdas5
        .iter()
        .map(|&l| {
            format!(
                "β = {:.2} N/m at λ0 = {l}",
                QzsSpring {
                    lambda0: l,
                    ..spring
                }
                .beta()
            )
        })
        .collect();
    Ok(vec![
        Figure {
            number: "4",
            title: "Exact (eq 11) and third-order Taylor (eq 12) force, λ0 = 0.25, 0.28, 0.3".into(),
            paper: "The Taylor values are close to the original expression.",
            findings: vec![format!("Close only for small strokes: for λ0 = 0.3 the Taylor law over-estimates the exact force by {}.", errs.join(", "))],
            files: vec![csv, "fig04.svg".into()],
        },
        Figure {
            number: "5",
            title: "Taylor force for several λ0".into(),
            paper: "The gradient at u = 0 decreases as λ0 grows and is zero at λ0 = k2·l0/(k2 + 2k3).",
            findings: vec![format!("Confirmed: {}; λ0* = {:.4} m. Beyond λ0* the gradient is negative (bistable sensor).", slopes.join(", "), spring.lambda0_star())],
            files: vec![csv5, "fig05.svg".into()],
        },
    ])
}

/// Frequency above which the amplitude ratio error stays below `tol` on a sweep (None if
/// never), on a 400-point grid of `[from, to]`.
fn accurate_above(c: &Curve, tol: f64, from: f64, to: f64, direction: Direction) -> Option<f64> {
    let grid: Vec<f64> = (0..400)
        .map(|i| from + (to - from) * i as f64 / 399.0)
        .collect();
    let ok = |w: f64| {
        sweep_state(c, w, direction).is_some_and(|s| errors_of(c, &s).amplitude_ratio <= tol)
    };
    match grid.iter().rposition(|&w| !ok(w)) {
        None => Some(from),
        Some(i) if i + 1 < grid.len() => Some(grid[i + 1]),
        _ => None,
    }
}

fn platform_curves(
    ctx: &Context,
    lambdas: &[f64],
    z0: f64,
    from: f64,
    to: f64,
) -> Result<Vec<Curve>> {
    lambdas
        .iter()
        .map(|&l| {
            let sys = with(platform(l)?, &[(Var::RoadZ0, z0)])?.system()?;
            Ok(compute_curve(
                format!("λ0 = {l}"),
                sys,
                &omega_spec(ctx, from, to),
            )?)
        })
        .collect()
}

/// Where the up-sweep leaves the large-amplitude branch (its first jump), or the end of the
/// range.
fn up_sweep_end(c: &Curve, to: f64) -> String {
    match c.up.jumps.first() {
        Some(j) => format!("up to its jump at ω = {:.2} rad/s", j.param),
        None => format!("to the end of the range, {to} rad/s"),
    }
}

/// The stroke warning of `c` in short: where stable states leave the validity limit.
fn beyond_validity(c: &Curve) -> String {
    c.events
        .iter()
        .find_map(|e| match e {
            Event::Stroke { from, problem, .. } => Some(format!(
                "; from ω = {from:.2} rad/s its stroke exceeds the validity limit ({}), so there it is a solution of the equations, not a motion of the device",
                stroke_of(problem)
            )),
            _ => None,
        })
        .unwrap_or_default()
}

fn stroke_of(p: &StrokeProblem) -> String {
    match p {
        StrokeProblem::BeyondGeometry { stroke, limit } => {
            format!("|u| up to {stroke:.3} m against {limit:.3} m")
        }
        StrokeProblem::BeyondTaylor { stroke, error } => {
            format!(
                "|u| up to {stroke:.3} m, Taylor law off by {:.0} %",
                error * 100.0
            )
        }
    }
}

fn fig06_findings(curves: &[Curve], to: f64) -> Vec<String> {
    let above = |c: &Curve, d: Direction| match accurate_above(c, 0.05, 1.0, to, d) {
        Some(w) => format!("above ω = {w:.1} rad/s"),
        None => "nowhere above the resonance".to_string(),
    };
    let mut v = vec![method(curves)];
    v.extend(curves.iter().map(|c| {
        let hysteresis = match c.down.jumps.first() {
            Some(j) => format!("; the down-sweep jumps up onto the large-amplitude branch at the fold ω = {:.2} rad/s; the up-sweep follows that branch (the hardening platform spring bends the resonance to the right) {}, and on it |u2| is within 5 % {}{}", j.param, up_sweep_end(c, to), above(c, Direction::Up), beyond_validity(c)),
            None => String::new(),
        };
        format!("{}: on the small-amplitude branch (down-sweep) |u2| is within 5 % of |x1| {}{hysteresis}", c.label, above(c, Direction::Down))
    }));
    let folds: usize = curves.iter().map(|c| c.branch.folds.len()).sum();
    v.push(format!(
        "{folds} fold(s) found (dashed lines are unstable)."
    ));
    v.extend(warnings(curves));
    v
}

/// Fig 7's finding for `c`: the phase gap at 30 rad/s on the small-amplitude branch (the
/// down-sweep, the state the paper discusses) and on the large one (the up-sweep).
fn fig07_finding(c: &Curve) -> String {
    let at = |d: Direction| {
        sweep_state(c, 30.0, d).map(|s| {
            let (u, x) = (
                c.first_harmonic_of(&s, Var::SensorU),
                c.first_harmonic_of(&s, Var::BodyX),
            );
            ((u.1 - x.1).to_degrees().rem_euclid(360.0), u.0 / x.0)
        })
    };
    let small = match at(Direction::Down) {
        Some((gap, r)) => format!("on the small-amplitude branch (down-sweep) u2 leads x1 by {gap:.2}° at 30 rad/s (ideal 180°), with |u2|/|x1| = {r:.4}"),
        None => "no stable state on the down-sweep at 30 rad/s".to_string(),
    };
    let large = match (at(Direction::Up), c.up.jumps.is_empty() || c.up.jumps[0].param > 30.0) {
        (Some((gap, r)), true) if c.down.jumps.first().is_some_and(|j| j.param < 30.0) => format!("; on the large-amplitude branch (up-sweep) the gap is {gap:.2}° but the amplitudes differ by {:.0} %", (r - 1.0).abs() * 100.0),
        _ => String::new(),
    };
    format!("{}: {small}{large}", c.label)
}

/// Figs 6–7: platform frequency responses, amplitudes and phases.
pub fn figs06_07(ctx: &Context) -> Result<Vec<Figure>> {
    let curves = platform_curves(ctx, &[0.25, 0.28, 0.3], 0.003, 1.0, 60.0)?;
    let csv = write_csv(
        ctx,
        "fig06_07.csv",
        &curves_table(&curves, &omega_spec(ctx, 1.0, 60.0)),
    )?;
    let mut series = curve_series(&curves, Var::BodyX, false, 0);
    series.extend(curve_series(&curves, Var::SensorU, false, 3));
    let spec = PlotSpec::new(
        "Fig 6: |x1| (body.x) and |u2| (sensor.u), platform, z0 = 3 mm",
        "ω [rad/s]",
        "first-harmonic amplitude [m]",
    )
    .log_y_if_wide(&series);
    plot(&ctx.out.join("fig06.svg"), &spec, &series)?;
    let mut ph = curve_series(&curves, Var::BodyX, true, 0);
    ph.extend(curve_series(&curves, Var::SensorU, true, 3));
    line_plot(
        &ctx.out.join("fig07.svg"),
        "Fig 7: phases of x1 and u2",
        "ω [rad/s]",
        "phase [deg]",
        &ph,
    )?;
    let phase_gap = std::iter::once(method(&curves))
        .chain(curves.iter().map(fig07_finding))
        .collect();
    Ok(vec![
        Figure { number: "6", title: "First-harmonic amplitudes of x1 and u2 against ω (platform, z0 = 3 mm)".into(), paper: "For λ0 = 0.25 and 0.28 the relative motion deviates from the absolute motion, obviously at low frequency; for λ0 = 0.3 |u2| is very close to |x1| over a wide range.", findings: fig06_findings(&curves, 60.0), files: vec![csv.clone(), "fig06.svg".into()] },
        Figure { number: "7", title: "Phases of x1 and u2".into(), paper: "The phases of u2 and x1 (shifted by π) agree where the amplitudes agree.", findings: phase_gap, files: vec![csv, "fig07.svg".into()] },
    ])
}

/// An FMU run of `cfg` for `stop` s at 2 ms, recording body.x and sensor.u.
fn run(ctx: &Context, cfg: &Config, stop: f64, name: &str) -> Result<TimeSeries> {
    let spec = SimulateSpec {
        outputs: vec![Var::BodyX.name().into(), Var::SensorU.name().into()],
        stop,
        step: 0.002,
        road: None,
    };
    Ok(simulate(ctx.fmu, cfg, &spec, name)?)
}

/// Fig 8: time series at 20 rad/s for three λ0.
pub fn fig08(ctx: &Context) -> Result<Vec<Figure>> {
    let (mut notes, mut series, mut files) = (vec![], vec![], vec![]);
    notes.push(fmu_method(&platform(0.3)?)?);
    for (k, l) in [0.28, 0.3, 0.32].into_iter().enumerate() {
        let cfg = with(platform(l)?, &[(Var::RoadOmega, 20.0)])?;
        let ts = run(ctx, &cfg, 5.0, &format!("fig08-{k}"))?;
        files.push(write_csv(
            ctx,
            &format!("fig08_{l}.csv"),
            &series_table(&ts, 0.002),
        )?);
        for mut s in time_series(
            &ts,
            &[
                (Var::SensorU.name(), 1.0, Style::Solid),
                (Var::BodyX.name(), -1.0, Style::Dots),
            ],
        )? {
            s.name = format!("{} (λ0 = {l})", s.name);
            s.color += 2 * k;
            series.push(s);
        }
        let bistable = cfg.parameters()?.sensor.spring.beta() < 0.0;
        let warn = if bistable {
            " — λ0 > λ0*: the sensor is bistable and cannot measure"
        } else {
            ""
        };
        notes.push(format!(
            "λ0 = {l}: RMS(u2 + x1)/RMS(x1) = {:.3} over the last 2.5 s{warn}",
            tracking_error(&ts)?
        ));
    }
    line_plot(
        &ctx.out.join("fig08.svg"),
        "Fig 8: u2 (lines) and −x1 (dots), ω = 20 rad/s, z0 = 3 mm",
        "t [s]",
        "displacement [m]",
        &series,
    )?;
    files.push("fig08.svg".into());
    Ok(vec![Figure {
        number: "8",
        title: "Time series of u2 and −x1 (platform, ω = 20 rad/s assumed)".into(),
        paper: "With appropriate λ0, u2 ≈ −x1; deviating from the best λ0 induces an error.",
        findings: notes,
        files,
    }])
}

/// The amplitude ratio error at ω = 20 rad/s on the small-amplitude branch: the state a slow
/// down-sweep from 30 rad/s is in there, solved at 20 rad/s; with the curve's method.
fn small_branch_error(ctx: &Context, z0: f64, l: f64) -> Result<(Option<Errors>, Curve)> {
    let sys = with(platform(l)?, &[(Var::RoadZ0, z0)])?.system()?;
    let c = compute_curve(
        format!("z0 = {z0}, λ0 = {l}"),
        sys,
        &omega_spec(ctx, 10.0, 30.0),
    )?;
    let e = sweep_state(&c, 20.0, Direction::Down).map(|s| errors_of(&c, &s));
    Ok((e, c))
}

/// Fig 9's plot: the amplitude ratio error against z0, one curve per λ0, from the grid of
/// `(z0, λ0, error)` (no point where there is no stable state).
fn plot_fig09(ctx: &Context, lambdas: &[f64], grid: &[(f64, f64, Option<f64>)]) -> Result<()> {
    let series: Vec<Series> = lambdas
        .iter()
        .enumerate()
        .map(|(c, &l)| {
            Series::line(
                format!("λ0 = {l}"),
                grid.iter()
                    .filter(|g| g.1 == l)
                    .filter_map(|g| g.2.map(|e| (g.0, e)))
                    .collect(),
                c,
            )
        })
        .collect();
    let spec = PlotSpec::new(
        "Fig 9: |A_u − A_x|/A_x at ω = 20 rad/s (small-amplitude branch)",
        "z0 [m]",
        "amplitude ratio error [-]",
    )
    .log_y_if_wide(&series);
    Ok(plot(&ctx.out.join("fig09.svg"), &spec, &series)?)
}

/// Fig 9: accuracy against z0 and λ0 on the small-amplitude branch.
pub fn fig09(ctx: &Context) -> Result<Vec<Figure>> {
    let z0s = [0.001, 0.002, 0.003, 0.004, 0.005, 0.006];
    let lambdas = [0.25, 0.26, 0.27, 0.28, 0.29, 0.3];
    let mut t = Table::new(
        "Fig 9: amplitude ratio error at ω = 20 rad/s on the small-amplitude branch",
        &[
            "z0 [m]",
            "lambda0 [m]",
            "A_u [m]",
            "A_x [m]",
            "amplitude ratio error",
            "phase error [deg]",
        ],
    );
    let (mut grid, mut curves) = (vec![], vec![]);
    for &l in &lambdas {
        for &z in &z0s {
            let (e, c) = small_branch_error(ctx, z, l)?;
            curves.push(c);
            let cells = match e {
                Some(e) => vec![
                    Cell::Num(e.a_u),
                    Cell::Num(e.a_x),
                    Cell::Num(e.amplitude_ratio),
                    Cell::Num(e.phase_deg),
                ],
                None => vec![
                    Cell::Empty,
                    Cell::Empty,
                    Cell::from("no stable state"),
                    Cell::Empty,
                ],
            };
            t.push([vec![Cell::Num(z), Cell::Num(l)], cells].concat());
            grid.push((z, l, e.map(|e| e.amplitude_ratio)));
        }
    }
    let csv = write_csv(ctx, "fig09.csv", &t)?;
    plot_fig09(ctx, &lambdas, &grid)?;
    let at = |z: f64, l: f64| {
        grid.iter()
            .find(|g| g.0 == z && g.1 == l)
            .and_then(|g| g.2)
            .map_or("none (no stable state)".to_string(), |e| format!("{e:.4}"))
    };
    Ok(vec![Figure {
        number: "9",
        title: "Amplitude error of the sensor against z0 and λ0 (platform, ω = 20 rad/s assumed, small-amplitude branch)".into(),
        paper: "The error grows as λ0 decreases, is close to zero for small z0 at λ0 = 0.3, and grows slightly with z0.",
        findings: [
            vec![
                "The state of a slow down-sweep from 30 rad/s (the small-amplitude branch), solved at 20 rad/s.".to_string(),
                format!("At z0 = 1 mm: error {} at λ0 = 0.25, {} at 0.28, {} at 0.29, {} at 0.3.", at(0.001, 0.25), at(0.001, 0.28), at(0.001, 0.29), at(0.001, 0.3)),
                format!("At λ0 = 0.3: error {} at z0 = 1 mm and {} at 6 mm.", at(0.001, 0.3), at(0.006, 0.3)),
            ],
            vec![method(&curves)],
            warnings(&curves),
        ]
        .concat(),
        files: vec![csv, "fig09.svg".into()],
    }])
}

/// A tracking run: the FMU for 6 s, `<stem>.csv` and `<stem>.svg` of u2 (line) against −x1
/// (dots); returns the files and RMS(u2 + x1)/RMS(x1) over the last half.
fn tracking_run(
    ctx: &Context,
    cfg: &Config,
    stem: &str,
    title: &str,
) -> Result<(Vec<String>, f64)> {
    let ts = run(ctx, cfg, 6.0, stem)?;
    let csv = write_csv(ctx, &format!("{stem}.csv"), &series_table(&ts, 0.002))?;
    let svg = format!("{stem}.svg");
    line_plot(
        &ctx.out.join(&svg),
        title,
        "t [s]",
        "displacement [m]",
        &time_series(
            &ts,
            &[
                (Var::SensorU.name(), 1.0, Style::Solid),
                (Var::BodyX.name(), -1.0, Style::Dots),
            ],
        )?,
    )?;
    Ok((vec![csv, svg], tracking_error(&ts)?))
}

/// Fig 10: multi-frequency excitation, cases a–c.
pub fn fig10(ctx: &Context) -> Result<Vec<Figure>> {
    let cases: [(&str, f64, [f64; 3], [f64; 3]); 3] = [
        ("a", 0.28, [0.002, 0.001, 0.0], [16.0, 20.0, 0.0]),
        ("b", 0.3, [0.004, 0.003, 0.0], [15.0, 38.0, 0.0]),
        ("c", 0.28, [0.002, 0.001, 0.004], [16.0, 21.0, 21.0]),
    ];
    let amp = [Var::MsAmp1, Var::MsAmp2, Var::MsAmp3];
    let om = [Var::MsOmega1, Var::MsOmega2, Var::MsOmega3];
    let (mut notes, mut files) = (vec![fmu_method(&platform(0.3)?)?], vec![]);
    for (name, l, amps, omegas) in cases {
        let mut set = vec![(Var::RoadSourceCode, 2.0)];
        for i in 0..3 {
            set.extend([(amp[i], amps[i]), (om[i], omegas[i])]);
        }
        let cfg = with(platform(l)?, &set)?;
        let (f, err) = tracking_run(
            ctx,
            &cfg,
            &format!("fig10{name}"),
            &format!("Fig 10({name}): u2 (line) and −x1 (dots), λ0 = {l}"),
        )?;
        files.extend(f);
        notes.push(format!(
            "case {name} (λ0 = {l}): RMS(u2 + x1)/RMS(x1) = {err:.3}"
        ));
    }
    Ok(vec![Figure { number: "10", title: "Multi-frequency excitation, cases a–c".into(), paper: "u2 is very close to −x1; the error is smaller for the appropriate λ0 and the phases agree.", findings: notes, files }])
}

/// Figs 11–12: the band-limited random road and the tracking under it.
pub fn figs11_12(ctx: &Context) -> Result<Vec<Figure>> {
    let rnd = [
        (Var::RoadSourceCode, 3.0),
        (Var::RandomRms, 0.003),
        (Var::RoadSeed, 2014.0),
    ];
    let cfg = with(platform(0.3)?, &rnd)?;
    let v = &cfg.values;
    let (seed, count) = (v.i(Var::RoadSeed), v.i(Var::RandomComponents));
    let (lo, hi, set_rms) = (
        v.r(Var::RandomOmegaMin),
        v.r(Var::RandomOmegaMax),
        v.r(Var::RandomRms),
    );
    let spec = SimulateSpec {
        outputs: vec![Var::RoadZ.name().into()],
        stop: 20.0,
        step: 0.002,
        road: None,
    };
    let ts = simulate(ctx.fmu, &cfg, &spec, "fig11")?;
    let csv = write_csv(ctx, "fig11.csv", &series_table(&ts, 0.002))?;
    let z = ts.output(Var::RoadZ.name())?;
    let first: Vec<(f64, f64)> = ts
        .time
        .iter()
        .zip(z)
        .take(1001)
        .map(|(&t, &z)| (t, z))
        .collect();
    line_plot(
        &ctx.out.join("fig11.svg"),
        "Fig 11: band-limited random road, 15–65 rad/s",
        "t [s]",
        "z [m]",
        &[Series::line(Var::RoadZ.name(), first, 0)],
    )?;
    let mean = z.iter().sum::<f64>() / z.len() as f64;
    let rms = (z.iter().map(|v| v * v).sum::<f64>() / z.len() as f64).sqrt();
    let (mut notes, mut files) = (vec![fmu_method(&cfg)?], vec![]);
    for l in [0.26, 0.28, 0.3] {
        let cfg = with(platform(l)?, &rnd)?;
        let (f, err) = tracking_run(
            ctx,
            &cfg,
            &format!("fig12_{l}"),
            &format!("Fig 12: u2 (line) and −x1 (dots), random road, λ0 = {l}"),
        )?;
        files.extend(f);
        notes.push(format!("λ0 = {l}: RMS(u2 + x1)/RMS(x1) = {err:.3}"));
    }
    Ok(vec![
        Figure { number: "11", title: "Random input signal".into(), paper: "Zero mean, unbiased variance O(10⁻³), band [15, 65] rad/s.", findings: vec![format!("Seeded random-phase multi-sine (seed {seed}, {count} components in [{lo}, {hi}] rad/s, RMS set to {:.0} mm): measured mean {mean:.2e} m, RMS {rms:.5} m over 20 s. The paper's variance “O(10⁻³)” would be an RMS of {:.0} cm, {:.0} times the RMS used, z0 of §IV.", set_rms * 1e3, 1e-3f64.sqrt() * 1e2, 1e-3f64.sqrt() / set_rms)], files: vec![csv, "fig11.svg".into()] },
        Figure { number: "12", title: "u2 and −x1 under the random road".into(), paper: "For λ0 = 0.3 u2 is very close to −x1; the error decreases as the linear stiffness approaches zero.", findings: notes, files },
    ])
}

fn fig13_finding(ctx: &Context, c: &Curve) -> Result<String> {
    let (ratio, w) = (0..c.branch.points.len())
        .filter(|&i| c.branch.points[i].stable() != Some(false))
        .map(|i| {
            (
                c.first_harmonic(Var::SensorU, i).0 / c.first_harmonic(Var::BodyX, i).0,
                c.branch.points[i].solution.omega,
            )
        })
        .fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a });
    let jumps: Vec<String> = [(Direction::Up, &c.up), (Direction::Down, &c.down)]
        .iter()
        .flat_map(|(d, s)| {
            s.jumps
                .iter()
                .map(move |j| format!("{} jump at {:.3} rad/s", d.name(), j.param))
        })
        .collect();
    let big = platform_curves(
        ctx,
        &[c.family.base.params.sensor.spring.lambda0],
        0.03,
        0.05,
        12.0,
    )?;
    let mut folds: Vec<String> = big[0]
        .branch
        .folds
        .iter()
        .map(|f| format!("{:.2}", f.param))
        .collect();
    folds.sort();
    folds.dedup();
    let at30 = if folds.is_empty() {
        "; at z0 = 30 mm: no fold either".to_string()
    } else {
        format!(
            "; at z0 = 30 mm the curve folds at ω = {} rad/s (jumps)",
            folds.join(", ")
        )
    };
    let jump_text = if jumps.is_empty() {
        ", no jump at z0 = 3 mm".to_string()
    } else {
        format!("; {}", jumps.join(", "))
    };
    Ok(format!("{}: on stable states |u2|/|x1| is largest, {ratio:.3}, at ω = {w:.3} rad/s; {} fold(s){jump_text}{at30}", c.label, c.branch.folds.len()))
}

/// Fig 13: the low-frequency resonance and jump.
pub fn fig13(ctx: &Context) -> Result<Vec<Figure>> {
    let curves = platform_curves(ctx, &[0.28, 0.3], 0.003, 0.05, 12.0)?;
    let csv = write_csv(
        ctx,
        "fig13.csv",
        &curves_table(&curves, &omega_spec(ctx, 0.05, 12.0)),
    )?;
    let mut series = curve_series(&curves, Var::SensorU, false, 0);
    series.extend(curve_series(&curves, Var::BodyX, false, 2));
    line_plot(
        &ctx.out.join("fig13.svg"),
        "Fig 13: |u2| and |x1| at low frequency (dashed: unstable)",
        "ω [rad/s]",
        "first-harmonic amplitude [m]",
        &series,
    )?;
    let mut notes = vec![method(&curves)];
    for c in &curves {
        notes.push(fig13_finding(ctx, c)?);
    }
    notes.extend(warnings(&curves));
    Ok(vec![Figure { number: "13", title: "Low-frequency resonance and jump (platform)".into(), paper: "Even for β = 0 there is a resonant peak and a jump at low frequency, where |u2| does not represent |x1|.", findings: notes, files: vec![csv, "fig13.svg".into()] }])
}
