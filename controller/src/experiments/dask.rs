//! The Dask back-end: the `qzs_dask` Python client on a subprocess, spoken to over the line
//! protocol of docs/dask.md (JSON lines: the run's settings and one experiment per line on its
//! stdin, one result per line on its stdout as each batch finishes).

use super::{python, Experiment, ExperimentError, Outcome};
use crate::analysis::run::{Harmonic, Measured};
use crate::fmu::StepFailure;
use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Read, Write};
use std::path::Path;
use std::process::{Command, Stdio};

/// Environment variable naming the scheduler `--dask` uses when it is given without a value.
pub const DASK_ENV: &str = "QZS_DASK";

/// Experiments per Dask task (the per-task overhead is spread over them).
pub const BATCH: usize = 16;

/// Where the cluster is.
#[derive(Clone, Debug, PartialEq)]
pub enum DaskTarget {
    /// A `LocalCluster` on this machine with this many worker processes (`None`: one per core).
    Local(Option<usize>),
    /// An existing scheduler's address (`tcp://HOST:8786`).
    Scheduler(String),
}

impl DaskTarget {
    /// Parses `local`, `local:N` or a scheduler address.
    pub fn parse(s: &str) -> Result<DaskTarget, String> {
        match s {
            "local" => Ok(DaskTarget::Local(None)),
            _ if s.starts_with("local:") => match s["local:".len()..].parse::<usize>() {
                Ok(n) if (1..=256).contains(&n) => Ok(DaskTarget::Local(Some(n))),
                _ => Err(format!("--dask {s}: the worker count after local: must be 1 to 256")),
            },
            _ if s.contains("://") => Ok(DaskTarget::Scheduler(s.to_string())),
            _ => Err(format!(
                "--dask {s}: give local, local:N (N worker processes) or a scheduler address such as tcp://HOST:8786"
            )),
        }
    }

    /// Its name in reports.
    pub fn name(&self) -> String {
        match self {
            DaskTarget::Local(None) => "dask-local".into(),
            DaskTarget::Local(Some(n)) => format!("dask-local:{n}"),
            DaskTarget::Scheduler(a) => format!("dask {a}"),
        }
    }
}

/// Runs `experiments` through the client; see [`super::run_all`].
pub fn run(
    fmu: &Path,
    experiments: &[Experiment],
    target: &DaskTarget,
    on_result: &mut dyn FnMut(usize, Outcome),
) -> Result<(), ExperimentError> {
    let fail = |m: String| ExperimentError::Dask(m);
    let py = python();
    let mut child = Command::new(&py)
        .args(["-m", "qzs_dask"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| fail(format!("cannot start {} -m qzs_dask: {e} (run scripts/setup.sh, or set QZS_PYTHON to a Python with the qzs-dask package)", py.display())))?;
    let request = request_lines(fmu, experiments, target)?;
    let mut stdin = child.stdin.take().expect("piped stdin");
    let writer = std::thread::spawn(move || stdin.write_all(request.as_bytes()));
    let mut stderr = child.stderr.take().expect("piped stderr");
    let errors = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = stderr.read_to_string(&mut s);
        s
    });
    let stdout = BufReader::new(child.stdout.take().expect("piped stdout"));
    let read = read_results(stdout, experiments.len(), on_result);
    let _ = writer.join();
    let status = child.wait().map_err(|e| fail(e.to_string()))?;
    let stderr = errors.join().unwrap_or_default();
    // The client's own errors (exit status 3) say everything; otherwise its stderr tells why.
    let said = |m: String| match tail(&stderr) {
        t if t.is_empty() || status.code() == Some(3) => fail(m),
        t => fail(format!("{m} ({status}: {t})")),
    };
    match read {
        Err(m) => Err(said(m)),
        Ok(()) if status.success() => Ok(()),
        Ok(()) => Err(said("the client did not end cleanly".into())),
    }
}

/// The request: the header line, one line per experiment, the end line.
fn request_lines(
    fmu: &Path,
    experiments: &[Experiment],
    target: &DaskTarget,
) -> Result<String, ExperimentError> {
    let fmu = fmu
        .canonicalize()
        .map_err(|e| ExperimentError::Dask(format!("{}: {e}", fmu.display())))?;
    let (scheduler, workers) = match target {
        DaskTarget::Local(n) => ("local".to_string(), *n),
        DaskTarget::Scheduler(a) => (a.clone(), None),
    };
    let header = json!({"protocol": 1, "fmu": fmu, "scheduler": scheduler, "workers": workers,
        "batch": BATCH, "timeout": 30, "retries": 3});
    let mut out = format!("{header}\n");
    for (i, e) in experiments.iter().enumerate() {
        let line = json!({"id": i, "reals": e.reals, "integers": e.integers, "omega": e.omega,
            "settle": e.settle, "periods": e.periods});
        out.push_str(&format!("{line}\n"));
    }
    out.push_str("{\"end\":true}\n");
    Ok(out)
}

/// Reads result lines until `done`, passing each to `on_result`; an `error` line, a result
/// twice, a missing one or a line that is not the protocol's is an error.
fn read_results(
    stdout: impl BufRead,
    n: usize,
    on_result: &mut dyn FnMut(usize, Outcome),
) -> Result<(), String> {
    let mut seen = vec![false; n];
    for line in stdout.lines() {
        let line = line.map_err(|e| e.to_string())?;
        let v: Value = serde_json::from_str(&line)
            .map_err(|e| format!("not a protocol line ({e}): {}", tail(&line)))?;
        if let Some(m) = v.get("error") {
            return Err(m.as_str().unwrap_or("unknown error").to_string());
        }
        if v.get("ready").is_some() {
            continue;
        }
        if v.get("done").is_some() {
            let missing = seen.iter().filter(|s| !**s).count();
            return match missing {
                0 => Ok(()),
                m => Err(format!("the run ended with {m} of {n} results missing")),
            };
        }
        let (i, outcome) = parse_result(&v)
            .ok_or_else(|| format!("a result line the protocol does not know: {}", tail(&line)))?;
        match seen.get_mut(i) {
            Some(s) if !*s => *s = true,
            Some(_) => return Err(format!("experiment {i}'s result arrived twice")),
            None => return Err(format!("a result for experiment {i} of {n}")),
        }
        on_result(i, outcome);
    }
    Err("the client ended without its done line".into())
}

/// One result line as `(index, outcome)`.
fn parse_result(v: &Value) -> Option<(usize, Outcome)> {
    let i = v.get("id")?.as_u64()? as usize;
    if !v.get("ok")?.as_bool()? {
        if let Some(s) = v.get("stopped") {
            let failure = StepFailure {
                time: s.get("time")?.as_f64()?,
                h: s.get("h")?.as_f64()?,
                status: s.get("status")?.as_str()?.to_string(),
                reason: s.get("reason").and_then(Value::as_str).map(String::from),
            };
            return Some((i, Outcome::Stopped(failure)));
        }
        let m = v.get("message").and_then(Value::as_str).unwrap_or("failed");
        return Some((i, Outcome::Failed(m.to_string())));
    }
    let m = v.get("measured")?;
    let h = |k: &str| -> Option<Harmonic> {
        let a = m.get(k)?.as_array()?;
        Some(Harmonic {
            amplitude: a.first()?.as_f64()?,
            phase: a.get(1)?.as_f64()?,
        })
    };
    let measured = Measured {
        body: h("body")?,
        sensor: h("sensor")?,
        sensor_error: h("sensor_error")?,
        travel: h("travel")?,
        tyre: h("tyre")?,
        force: h("force")?,
        stroke: m.get("stroke")?.as_f64()?,
        change: m.get("change")?.as_f64()?,
    };
    let warnings = v
        .get("warnings")
        .and_then(Value::as_array)
        .map(|w| {
            w.iter()
                .filter_map(|m| m.as_str().map(String::from))
                .collect()
        })
        .unwrap_or_default();
    Some((i, Outcome::Measured(measured, warnings)))
}

/// The last lines of a long message.
fn tail(s: &str) -> String {
    let lines: Vec<&str> = s.trim_end().lines().collect();
    lines[lines.len().saturating_sub(5)..].join(" | ")
}
