//! The Dask back-end: the `qzs_dask` Python client on a subprocess, spoken to over the line
//! protocol of docs/dask.md (JSON lines: the run's settings and one experiment per line on its
//! stdin, one result per line on its stdout as each batch finishes).

use super::{python, Experiment, ExperimentError, Measurement, Outcome};
use crate::analysis::run::{Harmonic, Measured};
use crate::fmu::StepFailure;
use nalgebra::Complex;
use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Read, Write};
use std::path::Path;
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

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
    let mut session = Session::start(fmu, target)?;
    session.run(experiments, on_result)?;
    session.finish()
}

/// A client that stays up over several runs (the tuner's evaluations): one cluster, the FMU
/// sent to the workers once.
pub struct Session {
    child: Child,
    stdin: Option<ChildStdin>,
    stdout: BufReader<ChildStdout>,
    errors: Option<std::thread::JoinHandle<String>>,
}

impl Session {
    /// Starts the client and sends the header (the cluster starts on the first run).
    pub fn start(fmu: &Path, target: &DaskTarget) -> Result<Session, ExperimentError> {
        let py = python();
        let mut child = Command::new(&py)
            .args(["-m", "qzs_dask"])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| ExperimentError::Dask(format!("cannot start {} -m qzs_dask: {e} (run scripts/setup.sh, or set QZS_PYTHON to a Python with the qzs-dask package)", py.display())))?;
        let mut stderr = child.stderr.take().expect("piped stderr");
        let errors = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = stderr.read_to_string(&mut s);
            s
        });
        let mut session = Session {
            stdin: child.stdin.take(),
            stdout: BufReader::new(child.stdout.take().expect("piped stdout")),
            child,
            errors: Some(errors),
        };
        let header = header_line(fmu, target)?;
        session.send(&header)?;
        Ok(session)
    }

    /// Writes `text` to the client.
    fn send(&mut self, text: &str) -> Result<(), ExperimentError> {
        let gone =
            |e: std::io::Error| ExperimentError::Dask(format!("the client stopped reading: {e}"));
        let stdin = self
            .stdin
            .as_mut()
            .ok_or_else(|| ExperimentError::Dask("the session is closed".into()))?;
        stdin.write_all(text.as_bytes()).map_err(gone)?;
        stdin.flush().map_err(gone)
    }

    /// Runs one group of experiments; see [`super::run_all`].
    pub fn run(
        &mut self,
        experiments: &[Experiment],
        on_result: &mut dyn FnMut(usize, Outcome),
    ) -> Result<(), ExperimentError> {
        let mut group = String::new();
        for (i, e) in experiments.iter().enumerate() {
            group.push_str(&format!("{}\n", experiment_line(i, e)));
        }
        group.push_str("{\"end\":true}\n");
        // The client reads a whole group before it answers, so the write cannot block on it.
        let sent = self.send(&group);
        let read = read_results(&mut self.stdout, experiments.len(), on_result);
        let Err(m) = read else {
            return Ok(());
        };
        // The run failed: the client is done. Its exit adds why, unless its error line (exit
        // status 3) said it.
        let exit = self.close()?;
        let m = match sent {
            Err(ExperimentError::Dask(e)) => e,
            _ => m,
        };
        let why = exit
            .account()
            .filter(|_| exit.error.is_some() || exit.status.code() != Some(3));
        Err(ExperimentError::Dask(match why {
            Some(why) if why != m => format!("{m} ({why})"),
            _ => m,
        }))
    }

    /// Closes the client's input and waits for it; its exit status and stderr say whether it
    /// ended cleanly.
    pub fn finish(mut self) -> Result<(), ExperimentError> {
        match self.close()?.account() {
            None => Ok(()),
            Some(why) => Err(ExperimentError::Dask(why)),
        }
    }

    /// Closes the client's input and waits for it to end.
    fn close(&mut self) -> Result<ClientExit, ExperimentError> {
        drop(self.stdin.take());
        let status = self
            .child
            .wait()
            .map_err(|e| ExperimentError::Dask(e.to_string()))?;
        let stderr = self
            .errors
            .take()
            .and_then(|h| h.join().ok())
            .unwrap_or_default();
        // Whatever the client said last (an error line) is on stdout.
        let mut rest = String::new();
        let _ = self.stdout.read_to_string(&mut rest);
        let error = rest
            .lines()
            .filter_map(|l| serde_json::from_str::<Value>(l).ok())
            .find_map(|v| v.get("error").and_then(Value::as_str).map(String::from));
        Ok(ClientExit {
            status,
            error,
            stderr,
        })
    }
}

/// How the client ended: its exit status, an error line it wrote after the last one read,
/// its stderr.
struct ClientExit {
    status: std::process::ExitStatus,
    error: Option<String>,
    stderr: String,
}

impl ClientExit {
    /// Why it did not end cleanly (`None` when it did): its error line, else its exit status
    /// with the end of its stderr (not for exit status 3, whose error line says everything).
    fn account(&self) -> Option<String> {
        if self.status.success() {
            return None;
        }
        if let Some(m) = &self.error {
            return Some(m.clone());
        }
        let status = self.status;
        Some(match tail(&self.stderr) {
            t if t.is_empty() || status.code() == Some(3) => {
                format!("the client did not end cleanly ({status})")
            }
            t => format!("the client did not end cleanly ({status}: {t})"),
        })
    }
}

impl Drop for Session {
    fn drop(&mut self) {
        if self.stdin.is_some() {
            let _ = self.close();
        }
    }
}

/// The header line: the FMU, the cluster, the batching.
fn header_line(fmu: &Path, target: &DaskTarget) -> Result<String, ExperimentError> {
    let fmu = fmu
        .canonicalize()
        .map_err(|e| ExperimentError::Dask(format!("{}: {e}", fmu.display())))?;
    let (scheduler, workers) = match target {
        DaskTarget::Local(n) => ("local".to_string(), *n),
        DaskTarget::Scheduler(a) => (a.clone(), None),
    };
    let header = json!({"protocol": 1, "fmu": fmu, "scheduler": scheduler, "workers": workers,
        "batch": BATCH, "timeout": 30, "retries": 3});
    Ok(format!("{header}\n"))
}

/// Experiment `i` as a protocol line.
fn experiment_line(i: usize, e: &Experiment) -> Value {
    let mut line = json!({"id": i, "reals": e.reals, "integers": e.integers, "omega": e.omega,
        "settle": e.settle, "periods": e.periods});
    if let Measurement::Harmonics {
        input,
        amplitude,
        outputs,
        reduce,
    } = &e.measurement
    {
        line["kind"] = json!("harmonics");
        line["input"] = json!(input);
        line["amplitude"] = json!(amplitude);
        line["outputs"] = json!(outputs);
        line["reduce"] = json!(reduce);
    }
    if let Measurement::Road {
        outputs,
        step,
        measure,
    } = &e.measurement
    {
        line["kind"] = json!("road");
        line["outputs"] = json!(outputs);
        line["step"] = json!(step);
        line["measure"] = json!(measure);
    }
    line
}

/// Reads result lines until `done`, passing each to `on_result`; an `error` line, a result
/// twice, a missing one or a line that is not the protocol's is an error.
fn read_results(
    stdout: &mut impl BufRead,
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
    let warnings = v
        .get("warnings")
        .and_then(Value::as_array)
        .map(|w| {
            w.iter()
                .filter_map(|m| m.as_str().map(String::from))
                .collect()
        })
        .unwrap_or_default();
    let m = v.get("measured")?;
    if let Some(hs) = m.get("harmonics") {
        let c = |x: &Value| -> Option<Complex<f64>> {
            let a = x.as_array()?;
            Some(Complex::new(a.first()?.as_f64()?, a.get(1)?.as_f64()?))
        };
        let hs = hs.as_array()?.iter().map(c).collect::<Option<Vec<_>>>()?;
        return Some((i, Outcome::Harmonics(hs, warnings)));
    }
    if let Some(rs) = m.get("road") {
        let rs = rs
            .as_array()?
            .iter()
            .map(Value::as_f64)
            .collect::<Option<Vec<_>>>()?;
        return Some((i, Outcome::Road(rs, warnings)));
    }
    if let Some(hs) = m.get("half_ranges") {
        let hs = hs
            .as_array()?
            .iter()
            .map(Value::as_f64)
            .collect::<Option<Vec<_>>>()?;
        return Some((i, Outcome::HalfRanges(hs, warnings)));
    }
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
    Some((i, Outcome::Measured(measured, warnings)))
}

/// The last lines of a long message.
fn tail(s: &str) -> String {
    let lines: Vec<&str> = s.trim_end().lines().collect();
    lines[lines.len().saturating_sub(5)..].join(" | ")
}
