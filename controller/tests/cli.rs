//! The `qzs` command line: analyses in every format, and bad input rejected with a message that
//! names the field.

use std::process::{Command, Output};

fn qzs(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_qzs"))
        .args(args)
        .env_remove("RUST_BACKTRACE")
        .output()
        .expect("qzs runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn bad_parameters_are_rejected_naming_the_field_and_range() {
    let o = qzs(&["design", "--set", "sensor.m=-1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("sensor.m = -1 kg is out of range: it must be ≥ 1e-6 kg"),
        "{}",
        stderr(&o)
    );
    let o = qzs(&["freq", "--set", "sensor.lamda0=0.2"]);
    assert!(
        stderr(&o).contains("did you mean sensor.lambda0?"),
        "{}",
        stderr(&o)
    );
    let o = qzs(&["design", "--set", "sensor.lambda0=0.6"]);
    assert!(
        stderr(&o).contains("sensor.lambda0 = 0.6 m must be smaller than sensor.l0 = 0.5 m"),
        "{}",
        stderr(&o)
    );
    let dir = std::env::temp_dir().join(format!("qzs-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("bad.toml");
    std::fs::write(&f, "[tyre]\nc = -5.0\n").unwrap();
    let o = qzs(&["design", "--config", f.to_str().unwrap()]);
    assert!(
        stderr(&o).contains("tyre.c = -5 N.s/m is out of range: it must be ≥ 0 N.s/m"),
        "{}",
        stderr(&o)
    );
    let o = qzs(&["freq", "--param", "mass"]);
    assert!(
        stderr(&o).contains("invalid value 'mass' for '--param <PARAM>'")
            && stderr(&o).contains("[possible values: omega, z0, lambda0, alpha]"),
        "{}",
        stderr(&o)
    );
    let o = qzs(&["freq", "--outputs", "body.q"]);
    assert!(
        stderr(&o).contains("--outputs: \"body.q\" is not available"),
        "{}",
        stderr(&o)
    );
    let o = qzs(&["accuracy", "--omega", "5,1,3"]);
    assert!(
        stderr(&o).contains("--omega: expected from,to,count"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn force_csv_matches_eq_11_and_eq_12() {
    let o = qzs(&[
        "force",
        "--format",
        "csv",
        "--lambda0",
        "0.28",
        "--points",
        "7",
        "--u-max",
        "0.1",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8(o.stdout).unwrap();
    let mut rows = 0;
    for line in text.lines().skip(1).filter(|l| !l.starts_with('#')) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        let (u, fe, ft) = (v[1], v[2], v[3]);
        let a: f64 = 0.5 - 0.28;
        let s = (a * a + u * u).sqrt();
        let exact = 300.0 * u - 2.0 * 100.0 * u * (0.5 - s) / s;
        let taylor = (300.0 + 200.0 - 200.0 * 0.5 / a) * u + 100.0 * 0.5 / a.powi(3) * u.powi(3);
        assert!(
            (fe - exact).abs() < 1e-12 && (ft - taylor).abs() < 1e-12,
            "{line}"
        );
        rows += 1;
    }
    assert_eq!(rows, 7);
}

#[test]
fn freq_json_reports_branches_stability_and_the_linear_limit() {
    // Small road amplitude: harmonic balance equals the closed-form linear response.
    let o = qzs(&[
        "freq",
        "--format",
        "json",
        "--from",
        "2",
        "--to",
        "20",
        "--harmonics",
        "3",
        "--set",
        "road.z0=1e-6",
        "--set",
        "sensor.lambda0=0.25",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let cols: Vec<&str> = j["columns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect();
    let amp = cols.iter().position(|c| *c == "|body.x| [m]").unwrap();
    let lin = cols.iter().position(|c| *c == "linear |body.x|").unwrap();
    let stable = cols.iter().position(|c| *c == "stable").unwrap();
    let rows = j["rows"].as_array().unwrap();
    assert!(rows.len() > 20);
    for r in rows {
        let (a, l) = (r[amp].as_f64().unwrap(), r[lin].as_f64().unwrap());
        assert!((a - l).abs() < 1e-6 * l, "HB {a} vs linear {l}");
        assert_eq!(r[stable], "yes");
    }
}

#[test]
fn design_reports_the_qzs_condition_and_corrected_resonances() {
    let o = qzs(&[
        "design",
        "--format",
        "csv",
        "--set",
        "sensor.lambda0=0.25",
        "--config",
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../configs/paper-sec4-platform.toml"
        ),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8(o.stdout).unwrap();
    let value = |q: &str| -> f64 {
        text.lines()
            .find(|l| l.starts_with(&format!("{q},")))
            .unwrap_or_else(|| panic!("{q} missing"))
            .split(',')
            .nth(1)
            .unwrap()
            .parse()
            .unwrap()
    };
    assert!((value("lambda0*") - 0.3).abs() < 1e-12);
    assert!((value("beta") - 100.0).abs() < 1e-9);
    // Corrected eq 15 roots satisfy the 2-DOF characteristic equation (M1 = 15, M2 = 1.44, k = 5000, β = 100).
    for q in ["corrected eq 15: Ω1", "corrected eq 15: Ω2", "Ω1", "Ω2"] {
        let w2 = value(q).powi(2);
        let det = (5000.0 + 100.0 - 15.0 * w2) * (100.0 - 1.44 * w2) - 100.0 * 100.0;
        assert!(det.abs() < 1e-6 * 5000.0 * 100.0, "{q}: {det}");
    }
    assert!((value("static deflection x0") - 1.44 * 9.80665 / 300.0).abs() < 1e-12);
}

#[test]
fn figures_regenerates_every_figure_with_an_index() {
    let fmu = qzs_model_description::build_fmu().expect("FMU builds");
    let dir = std::env::temp_dir().join(format!("qzs-figures-{}", std::process::id()));
    let o = qzs(&[
        "figures",
        "--out",
        dir.to_str().unwrap(),
        "--fmu",
        fmu.to_str().unwrap(),
        "--harmonics",
        "3",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let index = std::fs::read_to_string(dir.join("index.html")).unwrap();
    for n in [
        "3", "4", "5", "6", "7", "8", "9", "10", "11", "12", "13", "15",
    ] {
        assert!(
            index.contains(&format!("<h2>Fig {n}:")),
            "Fig {n} missing from the index"
        );
    }
    for f in [
        "fig03.svg",
        "fig06.svg",
        "fig06_07.csv",
        "fig09.csv",
        "fig10b.svg",
        "fig13.svg",
        "fig15.svg",
        "fig15.csv",
    ] {
        let meta = std::fs::metadata(dir.join(f)).unwrap_or_else(|_| panic!("{f} missing"));
        assert!(meta.len() > 200, "{f} is empty");
    }
    // The CSV of Fig 15 holds one curve per gain, each with stability.
    let csv = std::fs::read_to_string(dir.join("fig15.csv")).unwrap();
    for a in ["α = 0", "α = 2000", "α = 5000", "α = 10000"] {
        assert!(
            csv.lines().any(|l| l.starts_with(&format!("{a},"))),
            "{a} missing"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn negative_values_reach_the_range_checks_and_the_readme_spelling_parses() {
    for (args, field) in [
        (
            &["simulate", "--stop", "-1"][..],
            "--stop: must be a finite time > 0 s, got -1",
        ),
        (
            &["simulate", "--step", "-0.01"][..],
            "--step: must be > 0 s",
        ),
    ] {
        let o = qzs(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(field), "{args:?}: {}", stderr(&o));
    }
    // `--fmu-measured -sensor.u` as docs/tuning.md writes it: parsed, so the next check speaks.
    let o = qzs(&[
        "tune",
        "--samples",
        "fmu",
        "--fmu-measured",
        "-sensor.u",
        "--tolerance",
        "0",
    ]);
    assert!(
        stderr(&o).contains("--tolerance: must be in (0, 0.1), got 0"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn a_plot_that_is_not_svg_and_a_negative_band_are_refused_before_any_run() {
    // Every --plot writes SVG: another extension is refused at parsing (nothing has run yet).
    for args in [
        &[
            "montecarlo",
            "--spread",
            "configs/spread.toml",
            "--draws",
            "2",
            "--plot",
            "x.png",
        ][..],
        &["tune", "--plot", "t.pdf"][..],
        &["freq", "--plot", "f.png"][..],
    ] {
        let o = qzs(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("ending in .svg"),
            "{args:?}: {}",
            stderr(&o)
        );
    }
    // A negative band edge reaches the band's own check (not clap's "unexpected argument").
    for (args, says) in [
        (
            &[
                "montecarlo",
                "--spread",
                concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/spread.toml"),
                "--draws",
                "2",
                "--band",
                "-1,5",
            ][..],
            "--band -1,5: give 0 < ω_min < ω_max",
        ),
        (
            &["tune", "--band", "-1,5"][..],
            "--band: need 0 < ω_min < ω_max",
        ),
    ] {
        let o = qzs(args);
        assert!(stderr(&o).contains(says), "{args:?}: {}", stderr(&o));
    }
}
