//! The wrong or silent answers a new user met, each pinned by a test through the `qzs`
//! binary and named after the behaviour it pins.

use std::path::PathBuf;
use std::process::{Command, Output};
use std::sync::OnceLock;

fn qzs(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_qzs"))
        .args(args)
        .env_remove("RUST_BACKTRACE")
        .env_remove("QZS_FMU")
        .output()
        .expect("qzs runs")
}

fn out(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn err(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs `qzs`, asserting success, and returns stdout.
fn ok(args: &[&str]) -> String {
    let o = qzs(args);
    assert!(o.status.success(), "qzs {args:?} failed: {}", err(&o));
    out(&o)
}

/// Runs `qzs`, asserting failure with exit code 2 and a message containing `needle`.
fn refused(args: &[&str], needle: &str) {
    let o = qzs(args);
    assert_eq!(
        o.status.code(),
        Some(2),
        "qzs {args:?} should fail: {}",
        out(&o)
    );
    assert!(
        err(&o).contains(needle),
        "qzs {args:?}: {:?} lacks {needle:?}",
        err(&o)
    );
}

fn fmu() -> String {
    static P: OnceLock<PathBuf> = OnceLock::new();
    P.get_or_init(|| qzs_model_description::build_fmu().expect("FMU builds"))
        .to_str()
        .unwrap()
        .to_string()
}

/// An empty folder of this test process for files a command writes, named after `tag`.
fn scratch(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("qzs-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `qzs tune` of α alone with the fast linear sampler (its design accepted) under a force
/// limit of `max_force` N.
fn linear_tune<'a>(fmu: &'a str, max_force: &'a str) -> Vec<&'a str> {
    vec![
        "tune",
        "--fmu",
        fmu,
        "--samples",
        "linear",
        "--gains",
        "alpha",
        "--max-force",
        max_force,
        "--accept-model-design",
    ]
}

fn json(args: &[&str]) -> serde_json::Value {
    let mut a = args.to_vec();
    a.extend(["--format", "json"]);
    serde_json::from_str(&ok(&a)).expect("valid JSON")
}

fn column(j: &serde_json::Value, name: &str) -> Vec<serde_json::Value> {
    let cols = j["columns"].as_array().unwrap();
    let k = cols
        .iter()
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("no column {name}: {cols:?}"));
    j["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r[k].clone())
        .collect()
}

fn notes(j: &serde_json::Value) -> Vec<String> {
    j["notes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap().to_string())
        .collect()
}

#[test]
fn a_bistable_sensor_is_assessed_on_its_in_well_states_with_the_warning() {
    // λ0 = 0.32 > λ0*: the symmetric orbit is unstable everywhere; the stable states are in
    // the wells (found from the static off-centre equilibrium), and they are what is assessed.
    let j = json(&[
        "accuracy",
        "--lambda0",
        "0.32",
        "--omega",
        "10,20,2",
        "--z0",
        "0.003",
    ]);
    let n = notes(&j);
    assert!(n.iter().any(|s| s.contains("bistable")), "{n:?}");
    assert!(
        n.iter().any(|s| s.contains("in-well states")),
        "the in-well states are continued: {n:?}"
    );
    let rows = j["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 4);
    assert!(
        rows.iter().all(|r| r[4].is_number()),
        "a stable in-well state on every sweep and frequency: {rows:?}"
    );
}

#[test]
fn continuation_ranges_follow_the_parameter() {
    // λ0 defaults to [λ0*/2, λ0*] = [0.15, 0.3] m, inside (0, l0).
    let j = json(&[
        "freq",
        "--param",
        "lambda0",
        "--harmonics",
        "2",
        "--no-stability",
    ]);
    let l: Vec<f64> = column(&j, "lambda0 [m]")
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(
        l.iter().all(|&v| (0.15 - 1e-12..=0.3 + 1e-12).contains(&v)),
        "{l:?}"
    );
    assert!((l[0] - 0.15).abs() < 1e-12 && (l[l.len() - 1] - 0.3).abs() < 1e-9);
    refused(
        &[
            "freq", "--param", "lambda0", "--from", "0.45", "--to", "0.6",
        ],
        "lambda0 = 0.6 m is outside the range it may take, 0 < lambda0 < 0.5 m",
    );
    refused(
        &["freq", "--param", "z0", "--from=-0.1", "--to", "0.1"],
        "z0 = -0.1 m is outside the range it may take, z0 > 0 m",
    );
    refused(
        &["freq", "--param", "alpha", "--alpha", "0,2000"],
        "with --param alpha the gain is the continuation parameter",
    );
    // z0 defaults to [z0/10, 2·z0] of the configured road.
    let j = json(&[
        "freq",
        "--param",
        "z0",
        "--set",
        "road.z0=0.01",
        "--harmonics",
        "2",
        "--no-stability",
    ]);
    let z: Vec<f64> = column(&j, "z0 [m]")
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(
        (z[0] - 0.001).abs() < 1e-15 && (z[z.len() - 1] - 0.02).abs() < 1e-12,
        "{z:?}"
    );
}

/// The largest stable body amplitude of curve `label` in a curves table (CSV text or JSON).
fn stable_peak_csv(csv: &str, label: &str) -> f64 {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let (a, s) = (
        header.iter().position(|c| *c == "|body.x| [m]").unwrap(),
        header.iter().position(|c| *c == "stable").unwrap(),
    );
    lines
        .filter(|l| l.starts_with(&format!("{label},")))
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|f| f[s] == "yes")
        .map(|f| f[a].parse::<f64>().unwrap())
        .fold(0.0, f64::max)
}

#[test]
fn figures_validate_h_and_agree_with_freq_and_fig9_is_on_the_small_branch() {
    refused(
        &["figures", "--harmonics", "0", "--fmu", &fmu()],
        "--harmonics: must be in [1, 50], got 0",
    );
    refused(
        &["figures", "--harmonics", "100", "--fmu", &fmu()],
        "--harmonics: must be in [1, 50], got 100",
    );
    let dir = std::env::temp_dir().join(format!("qzs-new-user-figs-{}", std::process::id()));
    ok(&[
        "figures",
        "--out",
        dir.to_str().unwrap(),
        "--fmu",
        &fmu(),
        "--harmonics",
        "3",
    ]);
    // Fig 15's α = 2000 curve is the curve `freq` computes.
    let fig15 = std::fs::read_to_string(dir.join("fig15.csv")).unwrap();
    let freq = ok(&[
        "freq",
        "--alpha",
        "2000",
        "--harmonics",
        "3",
        "--format",
        "csv",
    ]);
    let (a, b) = (
        stable_peak_csv(&fig15, "α = 2000"),
        stable_peak_csv(&freq, "α = 2000"),
    );
    assert!(
        a > 0.1 && (a - b).abs() < 1e-12 * b,
        "Fig 15 peak {a} vs freq {b}"
    );
    // Fig 9 at z0 = 1 mm: the small-amplitude branch, against the closed-form linear platform.
    let fig09 = std::fs::read_to_string(dir.join("fig09.csv")).unwrap();
    for lambda0 in [0.25, 0.28, 0.29] {
        let row: Vec<f64> = fig09
            .lines()
            .skip(1)
            .map(|l| {
                l.split(',')
                    .map(|f| f.parse::<f64>().unwrap_or(f64::NAN))
                    .collect::<Vec<_>>()
            })
            .find(|f| f[0] == 0.001 && (f[1] - lambda0).abs() < 1e-12)
            .unwrap();
        // The small branch is the linear response bent by the hardening springs by a few per
        // cent near this resonance (the resonant branch is 20 times larger).
        let (au, ax) = linear_platform(lambda0, 20.0, 0.001);
        assert!(
            (row[3] - ax).abs() < 0.05 * ax,
            "λ0 = {lambda0}: A_x = {} vs small-branch (linear) {ax}",
            row[3]
        );
        let e = (au - ax).abs() / ax;
        assert!(
            (row[4] - e).abs() < 0.03,
            "λ0 = {lambda0}: error {} vs linear {e}",
            row[4]
        );
    }
    index_statements_match_fmu_runs(&std::fs::read_to_string(dir.join("index.html")).unwrap());
    std::fs::remove_dir_all(&dir).ok();
}

/// The numbers after `key` in `text` (up to the next letter).
fn number_after(text: &str, key: &str) -> f64 {
    let i = text
        .find(key)
        .unwrap_or_else(|| panic!("{key:?} not in the index"))
        + key.len();
    let tail: String = text[i..]
        .trim_start()
        .chars()
        .take_while(|c| c.is_ascii_digit() || *c == '.' || *c == '-')
        .collect();
    tail.parse()
        .unwrap_or_else(|_| panic!("no number after {key:?}: {tail:?}"))
}

/// Fig 15's and Fig 9's sentences hold the numbers the FMU's own steady states give (`qzs run`,
/// time simulation from rest through the `fmi` crate).
fn index_statements_match_fmu_runs(index: &str) {
    let runs = json(&[
        "run",
        "--fmu",
        &fmu(),
        "--omega",
        "12,35",
        "--alpha",
        "0,10000",
    ]);
    let t = column(&runs, "|X2|/z0");
    for (k, alpha) in ["0", "10000"].iter().enumerate() {
        let line = &index[index
            .find(&format!("α = {alpha} N/m: highest stable"))
            .unwrap()..];
        let at12 = number_after(&line[line.find("; |x2|/z0 = ").unwrap()..], "; |x2|/z0 = ");
        let at35 = number_after(
            &line[line.find(" at 12 rad/s and ").unwrap()..],
            " at 12 rad/s and ",
        );
        let (f12, f35) = (t[2 * k].as_f64().unwrap(), t[2 * k + 1].as_f64().unwrap());
        assert!(
            (at12 - f12).abs() < 2e-4 * f12,
            "α = {alpha}: index {at12} at 12 rad/s, FMU {f12}"
        );
        assert!(
            (at35 - f35).abs() < 2e-4 * f35,
            "α = {alpha}: index {at35} at 35 rad/s, FMU {f35}"
        );
    }
    let change = (t[3].as_f64().unwrap() - t[1].as_f64().unwrap()) / t[1].as_f64().unwrap();
    assert_eq!(
        index.contains("at 35 rad/s barely changes"),
        change.abs() < 0.01,
        "{change}"
    );
    // Fig 9 at z0 = 1 mm: the FMU from rest at 20 rad/s (the small-amplitude branch).
    let fig9 = &index[index.find("At z0 = 1 mm: error").unwrap()..];
    for (key, lambda0) in [
        ("error ", "0.25"),
        ("at λ0 = 0.25, ", "0.28"),
        ("at 0.28, ", "0.29"),
    ] {
        let stated = number_after(fig9, key);
        let set = format!("sensor.lambda0={lambda0}");
        let r = json(&[
            "run",
            "--fmu",
            &fmu(),
            "--config",
            "../configs/paper-sec4-platform.toml",
            "--set",
            &set,
            "--z0",
            "0.001",
            "--omega",
            "20",
            // The sensor's slow transient at 1 mm settles (to 1e-3 in its first harmonics)
            // after 100–200 s.
            "--settle",
            "300",
        ]);
        let e = column(&r, "amplitude ratio error")[0].as_f64().unwrap();
        assert!(
            (stated - e).abs() < 1e-3,
            "λ0 = {lambda0}: index {stated}, FMU {e}"
        );
    }
}

/// Closed-form linear steady state of the §IV platform (M1 = 15 kg, k = 5000 N/m, c = 2 N·s/m,
/// sensor 1.44 kg with β(λ0), c_abs = 1 N·s/m): amplitudes (|U|, |X1|) [m].
fn linear_platform(lambda0: f64, w: f64, z0: f64) -> (f64, f64) {
    let beta = 300.0 + 200.0 - 200.0 * 0.5 / (0.5 - lambda0);
    let x = qzs_reference::LinearPlatform::paper(beta, 0.0).response(w, z0);
    ((x[1] - x[0]).norm(), x[0].norm())
}

#[test]
fn run_refuses_nonsense_and_warns_on_impossible_strokes() {
    refused(
        &["run", "--fmu", &fmu(), "--z0", "0"],
        "--z0: the road amplitude must be a finite number > 0 m, got 0",
    );
    refused(
        &["run", "--fmu", &fmu(), "--omega", "1e6"],
        "--omega: every frequency must be in (0, 1000] rad/s",
    );
    let text = ok(&[
        "run",
        "--fmu",
        &fmu(),
        "--z0",
        "5",
        "--omega",
        "5.5",
        "--alpha",
        "0",
    ]);
    assert!(
        text.contains("warning") && text.contains("exceeds the geometric validity limit 0.2000 m"),
        "{text}"
    );
    // freq at a stroke beyond the Taylor law's validity (z0 = 35 mm, Taylor law).
    let j = json(&[
        "freq",
        "--set",
        "sensor.force_law=2",
        "--from",
        "3",
        "--to",
        "6",
        "--harmonics",
        "3",
        "--no-stability",
    ]);
    assert!(
        notes(&j)
            .iter()
            .any(|n| n.contains("beyond the cubic Taylor law's validity")),
        "{:?}",
        notes(&j)
    );
}

#[test]
fn simulate_ends_at_stop_and_takes_a_road_from_csv() {
    for step in ["0.3", "0.4"] {
        let j = json(&["simulate", "--fmu", &fmu(), "--stop", "1", "--step", step]);
        let t: Vec<f64> = column(&j, "time [s]")
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(*t.last().unwrap(), 1.0, "--step {step}: ends at {t:?}");
        assert!(t.windows(2).all(|w| w[1] > w[0]));
    }
    refused(
        &["simulate", "--fmu", &fmu(), "--set", "road.source=0"],
        "give it with --road-csv FILE",
    );
    // The harmonic road written to a CSV and fed through road.z_in gives the FMU's own harmonic
    // road response (platform, 20 rad/s, 3 mm). The input is held over each step, so its rate
    // is zero there: compare without support damping (platform.c = 0), where the rate does not
    // enter.
    let dir = scratch("road");
    let csv = dir.join("road.csv");
    let rows: String = (0..=2000)
        .map(|i| i as f64 * 1e-3)
        .map(|t| format!("{t},{}\n", 0.003 * (20.0 * t).cos()))
        .collect();
    std::fs::write(&csv, format!("time,z\n{rows}")).unwrap();
    let cfg = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../configs/paper-sec4-platform.toml"
    );
    let base = [
        "simulate",
        "--fmu",
        &fmu(),
        "--config",
        cfg,
        "--set",
        "platform.c=0",
        "--stop",
        "2",
        "--step",
        "0.001",
        "--outputs",
        "body.x",
    ];
    let harmonic = json(&base);
    let mut with_csv = base.to_vec();
    with_csv.extend([
        "--set",
        "road.source=0",
        "--road-csv",
        csv.to_str().unwrap(),
    ]);
    let from_csv = json(&with_csv);
    let (a, b) = (column(&harmonic, "body.x"), column(&from_csv, "body.x"));
    let scale = a
        .iter()
        .map(|v| v.as_f64().unwrap().abs())
        .fold(0.0, f64::max);
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x.as_f64().unwrap() - y.as_f64().unwrap()).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-4 * scale,
        "CSV road off by {worst} (scale {scale})"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn no_silent_options_and_both_list_spellings() {
    refused(
        &["design", "--plot", "x.svg"],
        "unexpected argument '--plot'",
    );
    // Negative values without `=`, and lists comma- or space-separated as the help shows.
    let a = json(&[
        "freq",
        "--param",
        "alpha",
        "--from",
        "-500",
        "--to",
        "500",
        "--harmonics",
        "1",
        "--no-stability",
    ]);
    assert!(column(&a, "alpha [N/m]")[0].as_f64().unwrap() == -500.0);
    let spaced = json(&["force", "--lambda0", "0.25", "0.3", "--points", "3"]);
    let commas = json(&["force", "--lambda0", "0.25,0.3", "--points", "3"]);
    assert_eq!(spaced["rows"], commas["rows"]);
    assert_eq!(spaced["rows"].as_array().unwrap().len(), 6);
}

#[test]
fn absurd_grid_sizes_are_refused() {
    refused(
        &["force", "--points", "100000000"],
        "--points must be in [2, 100000]",
    );
    refused(
        &["accuracy", "--omega", "10,20,100000"],
        "an integer count in [2, 20000]",
    );
    refused(
        &[
            "accuracy",
            "--omega",
            "10,20,1000",
            "--z0",
            "0.001,0.002,0.003",
            "--lambda0",
            "0.25,0.26,0.27,0.28,0.29,0.3,0.31",
        ],
        "the grid has 21000 points",
    );
    refused(
        &[
            "simulate",
            "--fmu",
            &fmu(),
            "--stop",
            "1e9",
            "--step",
            "0.001",
        ],
        "the limit is 10000000",
    );
}

#[test]
fn accuracy_plot_keeps_sweeps_apart_and_labels_units() {
    let dir = scratch("plot");
    let svg = dir.join("acc.svg");
    ok(&[
        "accuracy",
        "--omega",
        "10,30,3",
        "--z0",
        "0.003",
        "--lambda0",
        "0.3",
        "--plot",
        svg.to_str().unwrap(),
    ]);
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(
        text.contains("up-sweep") && text.contains("down-sweep"),
        "one series per sweep"
    );
    assert!(text.contains("ω [rad/s]") && text.contains("amplitude ratio error [-]"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_three_error_measures_are_named_and_consistent() {
    let j = json(&["run", "--fmu", &fmu(), "--omega", "12", "--alpha", "0"]);
    let get = |c: &str| column(&j, c)[0].as_f64().unwrap();
    let (au, ax) = (get("|sensor.u| [m]"), get("|body.x| [m]"));
    assert!((get("amplitude ratio error") - (au - ax).abs() / ax).abs() < 1e-12);
    // The complex error is bounded by the amplitude and phase errors (triangle inequality).
    let dphi = get("phase error [deg]").to_radians();
    let bound = (au - ax).abs() / ax + au / ax * 2.0 * (dphi / 2.0).sin().abs();
    assert!(get("complex error |U+X|/|X|") <= bound + 1e-12);
    assert!(notes(&j)
        .iter()
        .any(|n| n.contains("amplitude ratio error = |A_u − A_x|/A_x")));
}

#[test]
fn frequencies_in_hz() {
    let hz = json(&[
        "run",
        "--fmu",
        &fmu(),
        "--omega",
        "1Hz",
        "--alpha",
        "0",
        "--settle",
        "5",
        "--periods",
        "2",
    ]);
    assert!(
        (column(&hz, "omega [rad/s]")[0].as_f64().unwrap() - 2.0 * std::f64::consts::PI).abs()
            < 1e-12
    );
    let f = json(&[
        "freq",
        "--from",
        "0.5Hz",
        "--to",
        "2Hz",
        "--harmonics",
        "1",
        "--no-stability",
    ]);
    let w: Vec<f64> = column(&f, "omega [rad/s]")
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(
        (w[0] - std::f64::consts::PI).abs() < 1e-12
            && (w[w.len() - 1] - 4.0 * std::f64::consts::PI).abs() < 1e-9
    );
    refused(
        &["freq", "--param", "z0", "--from", "1Hz", "--to", "2"],
        "--from: \"1Hz\" is not a number",
    );
}

#[test]
fn small_ones_articles_integers_bistability_and_csv() {
    refused(&["design", "--set", "body.x=1"], "it is an output");
    refused(&["design", "--set", "road.z_in=1"], "it is an input");
    // 1.0 for an integer parameter.
    ok(&["design", "--set", "road.source=1.0"]);
    // λ0 > λ0*: design says unstable for the configured plant only, freq warns.
    let d = ok(&["design", "--set", "sensor.lambda0=0.32", "--format", "csv"]);
    assert!(d.lines().any(|l| l.starts_with("Ω1,unstable,")), "{d}");
    assert!(!d.contains("NaN"), "{d}");
    let j = json(&[
        "freq",
        "--set",
        "sensor.lambda0=0.32",
        "--from",
        "10",
        "--to",
        "12",
        "--harmonics",
        "1",
        "--no-stability",
    ]);
    assert!(notes(&j).iter().any(|n| n.contains("bistable")));
    // CSV: branch numbers as integers; every note a plain `# ` comment line, so that the
    // other lines are the records, each with the header's number of fields.
    let csv = ok(&[
        "freq",
        "--from",
        "4",
        "--to",
        "9",
        "--harmonics",
        "2",
        "--format",
        "csv",
    ]);
    let first = csv.lines().nth(1).unwrap();
    assert_eq!(first.split(',').nth(1), Some("1"), "{first}");
    let fields = |l: &str| {
        let mut quoted = false;
        1 + l
            .chars()
            .filter(|&c| {
                quoted ^= c == '"';
                c == ',' && !quoted
            })
            .count()
    };
    let header = fields(csv.lines().next().unwrap());
    let (comments, records): (Vec<&str>, Vec<&str>) = csv.lines().partition(|l| l.starts_with('#'));
    assert!(!comments.is_empty() && comments.iter().all(|l| l.starts_with("# ")));
    assert!(
        comments.iter().any(|l| l.contains(',')),
        "a note with a comma, unquoted"
    );
    assert!(records.iter().all(|l| fields(l) == header), "{records:?}");
    // One grid frequency over the tolerance reads "at … only", not "between 20 and 20".
    let a = json(&[
        "accuracy",
        "--config",
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../configs/paper-sec4-platform.toml"
        ),
        "--z0",
        "0.001",
        "--lambda0",
        "0.3",
        "--omega",
        "10,40,4",
    ]);
    assert!(
        !notes(&a).iter().any(|n| n.contains("between 20 and 20")),
        "{:?}",
        notes(&a)
    );
}

/// `qzs run` reports only settled periodic motion as a steady state: an unstable loop is refused
/// (or, with `--transient`, shown as not settled with no amplitude and no peak), a slow
/// transient is flagged until it has settled, and a period longer than the settling is refused.
#[test]
fn run_shows_no_unsettled_or_unstable_motion_as_a_steady_state() {
    for alpha in ["1e7", "-1e5"] {
        refused(
            &["run", "--fmu", &fmu(), "--omega", "5", "--alpha", alpha],
            "the closed loop linearised at rest is unstable",
        );
    }
    let transient = |settle: &str| {
        let args = [
            "run",
            "--fmu",
            &fmu(),
            "--omega",
            "5",
            "--alpha",
            "1e7",
            "--transient",
        ];
        json(&[&args[..], &["--settle", settle]].concat())
    };
    // Growing e-fold every 2.5 s: still growing after 20 s, beyond the FMU's state bound by 100 s.
    for (settle, motion) in [("20", "not settled"), ("100", "stopped by the FMU")] {
        let j = transient(settle);
        assert_eq!(column(&j, "motion")[0], motion);
        assert!(column(&j, "|X2|/z0")[0].is_null() && column(&j, "|actuator.g| [N]")[0].is_null());
        let n = notes(&j);
        assert!(
            n.iter()
                .any(|s| s.contains("no run settled to a periodic state")),
            "{n:?}"
        );
        assert!(!n
            .iter()
            .any(|s| s.contains("peak body transmissibility") || s.contains("stroke")));
        if motion == "stopped by the FMU" {
            assert!(
                n.iter().any(|s| s.contains("the state left its bound")),
                "{n:?}"
            );
        }
    }
    refused(
        &["run", "--fmu", &fmu(), "--omega", "1e-9"],
        "is longer than the settling time --settle 100 s",
    );
}

/// The §IV platform at z0 = 1 mm settles slowly (the sensor's light damping): `run` says it
/// has not settled after 100 s; after 300 s its sensor error is the one a longer settling gives.
#[test]
fn run_reports_a_slowly_settling_platform_as_not_settled_until_it_is() {
    let at = |settle: &str| {
        let args = [
            "run",
            "--fmu",
            &fmu(),
            "--config",
            "../configs/paper-sec4-platform.toml",
            "--set",
            "sensor.lambda0=0.25",
            "--z0",
            "0.001",
            "--omega",
            "20",
            "--alpha",
            "0",
            "--settle",
            settle,
        ];
        json(&args)
    };
    let early = at("100");
    assert_eq!(column(&early, "motion")[0], "not settled");
    assert!(column(&early, "amplitude ratio error")[0].is_null());
    assert!(notes(&early).iter().any(|s| s.contains("no run settled")));
    let (settled, long) = (at("300"), at("1000"));
    assert_eq!(column(&settled, "motion")[0], "periodic");
    let e = |j: &serde_json::Value| column(j, "complex error |U+X|/|X|")[0].as_f64().unwrap();
    assert!(
        (e(&settled) - e(&long)).abs() < 1e-5 * e(&long),
        "{} {}",
        e(&settled),
        e(&long)
    );
}

/// A step the FMU refuses ends `simulate` with the FMU's own reason and the time.
#[test]
fn the_fmus_reason_for_a_refused_step_is_shown() {
    let args = [
        "simulate",
        "--fmu",
        &fmu(),
        "--set",
        "controller.alpha=-1e6",
        "--stop",
        "5",
    ];
    refused(
        &args,
        "the FMU did not complete the step from t = 1.35 s (h = 0.01 s, status Discard): fmi2DoStep: the step from 1.35 s to 1.36 s cannot be completed: the state left its bound",
    );
}

/// A run the FMU stops (a diverging loop, asked for with `--transient`) is a row "stopped by
/// the FMU" with the FMU's own reason, not a failed command: the other frequencies still run.
#[test]
fn a_run_the_fmu_stops_is_reported_with_its_reason() {
    let text = ok(&[
        "run",
        "--fmu",
        &fmu(),
        "--set",
        "controller.alpha=-1e6",
        "--omega",
        "5",
        "--transient",
    ]);
    assert!(text.contains("stopped by the FMU"), "{text}");
    assert!(
        text.contains("status Discard") && text.contains("the state left its bound"),
        "{text}"
    );
}

/// The RMS objective with an FMU driven by other variable names is refused before any work
/// (its verification would run this FMU's own road): no NaN comparison after the tuning.
#[test]
fn the_rms_objective_refuses_other_fmu_names_up_front() {
    refused(
        &[
            "tune",
            "--fmu",
            &fmu(),
            "--objective",
            "rms",
            "--fmu-gains",
            "a,b",
        ],
        "an FMU driven by other variable names",
    );
}

/// An extreme but accepted parameter set gives numbers, not NaN: a body of 1e308 kg leaves the
/// wheel hop at √((k1 + k2)/m1) and the body mode at √(k1·k2/((k1 + k2)·m2)) (the limit of
/// the two-mass formula for m2 ≫ m1), and the refusal of an absurd one prints its value short.
#[test]
fn design_prints_no_nan_for_an_extreme_mass() {
    let (k1, k2, m1, m2): (f64, f64, f64, f64) = (2.0e5, 2.0e4, 40.0, 1e308);
    let sets = [
        format!("tyre.k={k1}"),
        format!("suspension.k={k2}"),
        format!("wheel.m={m1}"),
        format!("body.m={m2}"),
    ];
    let mut args = vec!["design"];
    for s in &sets {
        args.extend(["--set", s.as_str()]);
    }
    let text = ok(&args);
    assert!(!text.contains("NaN") && !text.contains("inf"), "{text}");
    let j = json(&args);
    let value = |q: &str| {
        let rows = j["rows"].as_array().unwrap();
        let row = rows.iter().find(|r| r[0] == q).unwrap();
        row[1].as_f64().unwrap()
    };
    let hop = ((k1 + k2) / m1).sqrt();
    let body = (k1 * k2 / (k1 + k2) / m2).sqrt();
    assert!((value("wheel hop (no sensor)") - hop).abs() < 1e-12 * hop);
    assert!((value("body mode (no sensor)") - body).abs() < 1e-9 * body);
    refused(
        &["design", "--set", "tyre.k=1e308"],
        "tyre.k = 1e308 N/m gives an acceleration",
    );
    // A sensor of 1e308 kg: its weight overflows; the design says so instead of printing inf.
    let heavy = ok(&["design", "--set", "sensor.m=1e308"]);
    assert!(!heavy.contains("NaN") && !heavy.contains("inf"), "{heavy}");
    assert!(heavy.contains("overflow (beyond 1.8e308)"), "{heavy}");
}

/// The same curve whatever outputs are asked for (H is chosen from every output the model
/// has), and the same jumps whatever the far end of the range (landings are offset by a
/// fraction of the parameter's default range, not of the range asked for).
#[test]
fn a_curve_depends_neither_on_the_outputs_shown_nor_on_the_far_end_of_the_range() {
    let base = ["freq", "--alpha", "0,2000,10000"];
    let default = json(&base);
    let asked = json(
        &[
            &base[..],
            &["--outputs", "body.x,actuator.g,suspension.travel"],
        ]
        .concat(),
    );
    let body = |j: &serde_json::Value| column(j, "|body.x| [m]");
    assert_eq!(body(&default), body(&asked), "the branch points differ");
    assert_eq!(
        column(&default, "omega [rad/s]"),
        column(&asked, "omega [rad/s]")
    );
    let jumps = |j: &serde_json::Value| -> Vec<String> {
        let n = notes(j);
        let jump = |s: &&String| s.starts_with("α = 0: ") && s.contains("-sweep jumps at");
        n.iter()
            .filter(jump)
            .map(|s| s[..s.find("; a time").unwrap()].to_string())
            .collect()
    };
    let wide = json(&["freq", "--alpha", "0", "--to", "900"]);
    let (near, far) = (jumps(&default), jumps(&wide));
    assert!(!near.is_empty());
    assert_eq!(near, far.into_iter().take(near.len()).collect::<Vec<_>>());
}

/// A range beyond the highest road frequency is refused naming the limit, and a zero road
/// amplitude is refused with the same message by every command that computes a response.
#[test]
fn frequency_limit_and_zero_amplitude_are_refused_alike_everywhere() {
    refused(
        &["freq", "--from", "1", "--to", "1e6"],
        "--from/--to: omega = 1000000 rad/s is outside the range it may take, 0 < omega < 1000 rad/s",
    );
    let message = "road.z0 = 0 m: a frequency response needs a road amplitude > 0 m";
    for command in [&["freq"][..], &["accuracy"], &["tune", "--gains", "alpha"]] {
        refused(&[command, &["--set", "road.z0=0"]].concat(), message);
    }
    ok(&["design", "--set", "road.z0=0"]);
}

/// The small ones: enumeration items by name, one option named per range error, limits with
/// units, a stroke range beyond the geometry warned about, an output refused as an input, and
/// rounded numbers in the accuracy summary.
#[test]
fn items_by_name_units_on_limits_and_precise_refusals() {
    let platform = json(&["design", "--set", "plant=platform"]);
    assert!(platform["title"]
        .as_str()
        .unwrap()
        .contains("2-DOF platform"));
    refused(
        &["design", "--set", "road.source=bumpy"],
        "--set road.source: \"bumpy\" is not one of its items: input (0), harmonic (1), multisine (2), random (3), iso8608 (4)",
    );
    // --max-force with a unit parses: the refusal is then about --tolerance alone.
    let tune = ["tune", "--gains", "alpha", "--max-force", "1.5kN"];
    refused(
        &[&tune[..], &["--tolerance", "0"]].concat(),
        "--tolerance: must be in (0, 0.1), got 0",
    );
    refused(
        &["tune", "--gains", "alpha", "--max-force", "300kg"],
        "\"300kg\" is not a force in N (a number, or with a unit: kN, N)",
    );
    let force = json(&["force", "--u-max", "0.3", "--points", "3"]);
    assert!(notes(&force)
        .iter()
        .any(|n| n.contains("warning")
            && n.contains("exceeds the geometric validity limit 0.2000 m")));
    let ok_force = json(&["force", "--u-max", "0.1", "--points", "3"]);
    assert!(notes(&ok_force).is_empty(), "{:?}", notes(&ok_force));
    refused(
        &[
            &tune[..],
            &[
                "--samples",
                "fmu",
                "--fmu",
                &fmu(),
                "--fmu-force-input",
                "body.x",
            ],
        ]
        .concat(),
        "body.x is an output of the FMU, not an input or a parameter: it cannot be set",
    );
    let accuracy = json(&[
        "accuracy",
        "--config",
        "../configs/paper-sec4-platform.toml",
        "--z0",
        "0.003",
        "--lambda0",
        "0.3",
        "--omega",
        "10,40,4",
    ]);
    let long = |n: &String| {
        let digits = n.split(|c: char| !c.is_ascii_digit() && c != '.');
        digits
            .into_iter()
            .any(|w| w.split_once('.').is_some_and(|(_, f)| f.len() > 9))
    };
    let summary: Vec<String> = notes(&accuracy)
        .into_iter()
        .filter(|n| n.contains("between"))
        .collect();
    assert!(
        !summary.is_empty() && !summary.iter().any(long),
        "{summary:?}"
    );
}

/// Under a 50 N limit the tyre load stays above the static wheel load: the wheel's lift-off
/// is warned about, at the start and at the result.
#[test]
fn wheel_lift_off_is_warned_at_the_start_and_at_the_result() {
    let lifted = json(&linear_tune(&fmu(), "50"));
    let warnings = lifted["warnings"].as_array().unwrap();
    assert!(lifted["after"]["max_tyre_load"].as_f64().unwrap() > 1.0);
    for which in ["at the result", "at the start"] {
        assert!(
            warnings.iter().any(|w| {
                let w = w.as_str().unwrap();
                w.starts_with(which) && w.contains("the wheel would lift off the road")
            }),
            "{which}: {warnings:?}"
        );
    }
}

/// The solid legend entries of an SVG written by `qzs`: (y, stroke colour) of each.
fn solid_legend_entries(svg: &str) -> Vec<(f64, String)> {
    svg.split("<polyline")
        .skip(1)
        .filter_map(|p| {
            let attr = |name: &str| {
                let at = p.find(&format!("{name}=\""))? + name.len() + 2;
                Some(p[at..at + p[at..].find('"')?].to_string())
            };
            let points = attr("points")?;
            let xy: Vec<(f64, f64)> = points
                .split_whitespace()
                .filter_map(|q| q.split_once(','))
                .map(|(x, y)| (x.parse().unwrap(), y.parse().unwrap()))
                .collect();
            // Solid legend lines run from x = 908 to 936, right of the 900 px charts.
            (xy.len() == 2 && xy[0].0 == 908.0 && xy[1].0 == 936.0)
                .then(|| (xy[0].1, attr("stroke").unwrap()))
        })
        .collect()
}

/// Plots put one unit on each y axis (a panel per unit) and give each series of a panel its
/// own colour; the tuner's plot marks the peak and draws the limit.
#[test]
fn plots_have_one_unit_per_axis_and_a_colour_per_series() {
    let dir = scratch("plots");
    let freq = dir.join("freq.svg");
    ok(&[
        "freq",
        "--alpha",
        "0,2000,10000",
        "--outputs",
        "body.x,actuator.g,suspension.travel",
        "--plot",
        freq.to_str().unwrap(),
    ]);
    let svg = std::fs::read_to_string(&freq).unwrap();
    for axis in [
        "first-harmonic amplitude [m]",
        "first-harmonic amplitude [N]",
    ] {
        assert_eq!(svg.matches(axis).count(), 1, "{axis}");
    }
    // Two panels of 360 px under a 40 px title: the m panel has 6 curves, the N panel 3.
    let entries = solid_legend_entries(&svg);
    for (panel, count) in [(0, 6), (1, 3)] {
        let range = 40.0 + 360.0 * panel as f64..40.0 + 360.0 * (panel + 1) as f64;
        let mut colours: Vec<&String> = entries
            .iter()
            .filter(|(y, _)| range.contains(y))
            .map(|(_, c)| c)
            .collect();
        assert_eq!(colours.len(), count, "panel {panel}: {entries:?}");
        colours.sort();
        colours.dedup();
        assert_eq!(
            colours.len(),
            count,
            "panel {panel} reuses a colour: {entries:?}"
        );
    }
    let sim = dir.join("sim.svg");
    let outputs = "body.x,actuator.g,body.a";
    let args = [
        "simulate",
        "--fmu",
        &fmu(),
        "--stop",
        "2",
        "--outputs",
        outputs,
    ];
    ok(&[&args[..], &["--plot", sim.to_str().unwrap()]].concat());
    let svg = std::fs::read_to_string(&sim).unwrap();
    for axis in ["value [m]", "value [N]", "value [m/s2]"] {
        assert_eq!(svg.matches(axis).count(), 1, "{axis}");
    }
    let tuned = dir.join("tune.svg");
    let fmu = fmu();
    ok(&[
        &linear_tune(&fmu, "1500")[..],
        &["--plot", tuned.to_str().unwrap()],
    ]
    .concat());
    let svg = std::fs::read_to_string(&tuned).unwrap();
    for text in [
        "|X2|/z0 [-]",
        "value / limit [-]",
        "peak after: ",
        "the limit",
    ] {
        assert!(svg.contains(text), "{text}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// The JSON shapes the help and the docs describe: a table object for every command but
/// `tune`, and for `tune` exactly the report keys docs/tuning.md lists.
#[test]
fn every_commands_json_has_the_documented_shape() {
    let tables = [
        json(&["design"]),
        json(&["force", "--points", "3"]),
        json(&["freq", "--from", "4", "--to", "6", "--harmonics", "1"]),
        json(&["run", "--fmu", &fmu(), "--omega", "12", "--alpha", "0"]),
        json(&["simulate", "--fmu", &fmu(), "--stop", "0.5"]),
    ];
    let allowed = ["title", "columns", "rows", "notes", "settings"];
    for j in &tables {
        let keys: Vec<&String> = j.as_object().unwrap().keys().collect();
        assert!(
            keys.iter().all(|k| allowed.contains(&k.as_str())),
            "{keys:?}"
        );
        let width = j["columns"].as_array().unwrap().len();
        let rows = j["rows"].as_array().unwrap();
        assert!(rows.iter().all(|r| r.as_array().unwrap().len() == width));
        assert!(j["title"].is_string() && j["notes"].is_array());
    }
    let report = json(&linear_tune(&fmu(), "1500"));
    let docs =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/tuning.md")).unwrap();
    let contract = &docs[docs.find("The JSON output is a contract").unwrap()..];
    let mut keys: Vec<&String> = report.as_object().unwrap().keys().collect();
    keys.sort();
    for k in &keys {
        assert!(
            contract.contains(&format!("`{k}`")),
            "{k} is not documented"
        );
    }
    let expected = [
        "after",
        "before",
        "constraints",
        "errors",
        "evaluations",
        "gain_names",
        "gains",
        "iterations",
        "objective",
        "optimality",
        "responses",
        "sampler",
        "scan",
        "scenarios",
        "stop",
        "stop_test",
        "verification",
        "warnings",
    ];
    assert_eq!(keys, expected.iter().collect::<Vec<_>>());
}
