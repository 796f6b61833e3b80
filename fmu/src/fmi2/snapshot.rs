//! FMU states (`fmi2GetFMUstate` …) and their serialised byte format.
//!
//! Format version 3, all numbers little-endian:
//!
//! | bytes | content |
//! |---|---|
//! | 8 | magic `QZSSTATE` |
//! | 4 | format version (u32) = 3 |
//! | 38 | GUID of the model (ASCII), ties the state to this variable table |
//! | 4 | number of variables N (u32) |
//! | 1 | phase code (u8) |
//! | 1 | interface (u8): 0 Model Exchange, 1 Co-Simulation |
//! | 8 + 1 + 8 | start time (f64), stop time defined (u8), stop time (f64) |
//! | 16 | input rates (2 × f64) |
//! | 1 + 16 + 1 | `road.z_in` history present (u8), its time and value (2 × f64), rate given (u8) |
//! | 8·N + 4·N | Real values (f64) and Integer values (i32) by value reference |
//! | 1 | running simulation present (u8) |
//! | 8 + 48 + 40 + 16 + 16 | if present: time, state (6 × f64), inputs (5 × f64), step-size proposal and controller memory (2 × f64), accepted and rejected steps (2 × u64) |
//! | 4 | CRC-32 of everything before |
//!
//! Loading checks length, magic, version, GUID, checksum, the phase and every value's range;
//! any mismatch is an error, never a crash.

use super::states::{Interface, Phase};
use qzs_model::integrator::{Dopri5, Statistics};
use qzs_model::variables::{self, Values, VARIABLES};
use qzs_model::MAX_STATE;
use qzs_model::{Inputs, Simulation};

/// Everything that defines an instance's future.
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    /// FMI state.
    pub phase: Phase,
    /// The interface of the instance it was taken from: it is set only into one of the same.
    pub interface: Interface,
    /// Stored values.
    pub values: Values,
    /// Start time [s].
    pub start_time: f64,
    /// Stop time [s].
    pub stop_time: Option<f64>,
    /// Pending input rates.
    pub input_rates: [f64; 2],
    /// `road.z_in` history for its rate estimate.
    pub z_history: Option<(f64, f64)>,
    /// Whether a `road.z_in` derivative was given for the coming step.
    pub z_rate_set: bool,
    /// Running simulation.
    pub sim: Option<Simulation>,
}

const MAGIC: &[u8; 8] = b"QZSSTATE";
/// Current serialisation format version.
pub const FORMAT_VERSION: u32 = 3;

/// The phase codes of the format: a phase is stored as its index here. Never reorder; a phase
/// an instance never enters (`StepInProgress`) has no code.
const PHASES: [Phase; 9] = [
    Phase::Instantiated,
    Phase::InitializationMode,
    Phase::StepComplete,
    Phase::StepFailed,
    Phase::StepCanceled,
    Phase::Terminated,
    Phase::Error,
    Phase::EventMode,
    Phase::ContinuousTimeMode,
];

struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.data.len())
            .ok_or("serialised state is truncated")?;
        let s = &self.data[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    fn u8(&mut self) -> Result<u8, String> {
        Ok(self.take(1)?[0])
    }
    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().expect("4 bytes"),
        ))
    }
    fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    fn i32(&mut self) -> Result<i32, String> {
        Ok(i32::from_le_bytes(
            self.take(4)?.try_into().expect("4 bytes"),
        ))
    }
    fn f64(&mut self) -> Result<f64, String> {
        let v = f64::from_le_bytes(self.take(8)?.try_into().expect("8 bytes"));
        if v.is_finite() {
            Ok(v)
        } else {
            Err(format!(
                "serialised state holds a non-finite number at byte {}",
                self.pos - 8
            ))
        }
    }
}

/// Reads a running simulation with the parameters given by `values`.
fn read_simulation(r: &mut Reader, values: &Values) -> Result<Simulation, String> {
    let params = variables::parameters(values)
        .map_err(|e| format!("serialised state has invalid parameters: {e}"))?;
    let time = r.f64()?;
    let mut state = [0.0; 6];
    for x in state.iter_mut() {
        *x = r.f64()?;
    }
    let inputs = Inputs {
        z_in: r.f64()?,
        z_in_rate: r.f64()?,
        f_ext: r.f64()?,
        f_ext_rate: r.f64()?,
        t_ref: r.f64()?,
    };
    let (h, err_prev) = (r.f64()?, r.f64()?);
    let stats = Statistics {
        accepted: r.u64()?,
        rejected: r.u64()?,
    };
    // The content, not only the checksum: a step size the integrator can use at this time,
    // states within the bound a step keeps them in.
    let resolution = 4.0 * f64::EPSILON * time.abs().max(1.0);
    if !(h == 0.0 || h >= resolution) || err_prev <= 0.0 {
        return Err(format!(
            "serialised state has an invalid integrator step size {h:e} s at t = {time} s (0 or at least {resolution:e} s)"
        ));
    }
    if let Some(x) = state.iter().find(|x| x.abs() > MAX_STATE) {
        return Err(format!(
            "serialised state has a state entry {x:e} beyond the bound {MAX_STATE:e} the FMU keeps"
        ));
    }
    Ok(Simulation {
        params,
        time,
        state,
        inputs,
        integrator: Dopri5 { h, err_prev, stats },
    })
}

impl Snapshot {
    /// The serialised bytes.
    pub fn serialize(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(1400);
        b.extend_from_slice(MAGIC);
        b.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        b.extend_from_slice(variables::guid().as_bytes());
        b.extend_from_slice(&(VARIABLES.len() as u32).to_le_bytes());
        b.push(
            PHASES
                .iter()
                .position(|p| *p == self.phase)
                .expect("known phase") as u8,
        );
        b.push(match self.interface {
            Interface::ModelExchange => 0,
            Interface::CoSimulation => 1,
        });
        b.extend_from_slice(&self.start_time.to_le_bytes());
        b.push(self.stop_time.is_some() as u8);
        b.extend_from_slice(&self.stop_time.unwrap_or(0.0).to_le_bytes());
        for r in self.input_rates {
            b.extend_from_slice(&r.to_le_bytes());
        }
        b.push(self.z_history.is_some() as u8);
        let (zt, zv) = self.z_history.unwrap_or((0.0, 0.0));
        b.extend_from_slice(&zt.to_le_bytes());
        b.extend_from_slice(&zv.to_le_bytes());
        b.push(self.z_rate_set as u8);
        for v in &self.values.real {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for v in &self.values.int {
            b.extend_from_slice(&v.to_le_bytes());
        }
        match &self.sim {
            None => b.push(0),
            Some(s) => {
                b.push(1);
                let i = &s.inputs;
                let reals = [s.time].into_iter().chain(s.state).chain([
                    i.z_in,
                    i.z_in_rate,
                    i.f_ext,
                    i.f_ext_rate,
                    i.t_ref,
                    s.integrator.h,
                    s.integrator.err_prev,
                ]);
                for v in reals {
                    b.extend_from_slice(&v.to_le_bytes());
                }
                b.extend_from_slice(&s.integrator.stats.accepted.to_le_bytes());
                b.extend_from_slice(&s.integrator.stats.rejected.to_le_bytes());
            }
        }
        let crc = crc32fast::hash(&b);
        b.extend_from_slice(&crc.to_le_bytes());
        b
    }

    /// Parses and validates serialised bytes; the error says what is wrong.
    pub fn deserialize(data: &[u8]) -> Result<Snapshot, String> {
        if data.len() < MAGIC.len() + 8 {
            return Err(format!(
                "serialised state is {} bytes long, too short to be a state",
                data.len()
            ));
        }
        let (body, crc) = data.split_at(data.len() - 4);
        let mut r = Reader { data: body, pos: 0 };
        let (phase, interface) = read_header(&mut r, crc, body)?;
        let start_time = r.f64()?;
        let stop_defined = r.u8()?;
        let stop = r.f64()?;
        let input_rates = [r.f64()?, r.f64()?];
        let has_history = r.u8()?;
        let z_history = (r.f64()?, r.f64()?);
        let z_rate_set = r.u8()? != 0;
        let mut values = Values::default();
        for v in values.real.iter_mut() {
            *v = r.f64()?;
        }
        for v in values.int.iter_mut() {
            *v = r.i32()?;
        }
        let running = r.u8()?;
        let sim = match running {
            0 => None,
            1 => Some(read_simulation(&mut r, &values)?),
            _ => return Err("serialised state is corrupt (bad simulation flag)".into()),
        };
        if r.pos != body.len() {
            return Err(format!(
                "serialised state has {} bytes more than its content",
                body.len() - r.pos
            ));
        }
        let needs_sim = !matches!(phase, Phase::Instantiated | Phase::InitializationMode);
        if needs_sim != sim.is_some() {
            return Err(format!(
                "serialised state is inconsistent: state {phase:?} with{} a running simulation",
                if sim.is_some() { "" } else { "out" }
            ));
        }
        Ok(Snapshot {
            phase,
            interface,
            values,
            start_time,
            stop_time: (stop_defined != 0).then_some(stop),
            input_rates,
            z_history: (has_history != 0).then_some(z_history),
            z_rate_set,
            sim,
        })
    }
}

/// Checks magic, version, GUID, checksum and variable count; returns the phase and interface.
fn read_header(r: &mut Reader<'_>, crc: &[u8], body: &[u8]) -> Result<(Phase, Interface), String> {
    if r.take(8)? != MAGIC {
        return Err("not a serialised state of this FMU (wrong magic bytes)".into());
    }
    let version = r.u32()?;
    if version != FORMAT_VERSION {
        return Err(format!("serialised state has format version {version}, this FMU reads version {FORMAT_VERSION}"));
    }
    if r.take(38)? != variables::guid().as_bytes() {
        return Err("serialised state belongs to another model (GUID mismatch)".into());
    }
    if u32::from_le_bytes(crc.try_into().expect("4 bytes")) != crc32fast::hash(body) {
        return Err("serialised state is corrupt (checksum mismatch)".into());
    }
    let n = r.u32()? as usize;
    if n != VARIABLES.len() {
        return Err(format!(
            "serialised state has {n} variables, the model has {}",
            VARIABLES.len()
        ));
    }
    let phase = *PHASES
        .get(r.u8()? as usize)
        .ok_or("serialised state has an unknown FMI state code")?;
    let interface = match r.u8()? {
        0 => Interface::ModelExchange,
        1 => Interface::CoSimulation,
        _ => return Err("serialised state has an unknown interface code".into()),
    };
    if phase.interface().is_some_and(|i| i != interface) {
        return Err(format!(
            "serialised state is inconsistent: state {phase:?} in a {} instance",
            interface.name()
        ));
    }
    Ok((phase, interface))
}
