//! Model Exchange on the same instance type: the importer owns time and the continuous state;
//! the FMU evaluates derivatives and outputs from the same model as the Co-Simulation side. The
//! excitations are smooth functions of time, so there are no event indicators and no time
//! events; event mode only passes through. Also the directional derivatives of both interfaces.

use super::instance::{road_time_message, Instance, Status};
use super::states::Fmi2Function;
use super::types::*;
use qzs_model::initial;
use qzs_model::state::N_STATES;
use qzs_model::variables::{self, Causality, Local, Var};
use qzs_model::Seeds;
use qzs_model::MAX_STATE;
use Fmi2Function as F;

impl Instance {
    /// An error unless `n` is the number of continuous states.
    fn check_states(&self, func: Fmi2Function, n: usize) -> Result<(), Status> {
        if n == N_STATES {
            Ok(())
        } else {
            Err(self.fail(func, format_args!("nx = {n}: the model has {N_STATES} continuous states (modelDescription.xml, Derivatives)")))
        }
    }

    /// `fmi2SetTime`.
    pub fn set_time(&mut self, t: f64) -> Status {
        if !t.is_finite() {
            return self.fail(F::SetTime, format_args!("time = {t} is not finite"));
        }
        let limit = self
            .sim
            .as_ref()
            .expect("a simulation exists in the ME modes")
            .params
            .road
            .accurate_until();
        if t.abs() > limit {
            return self.fail(F::SetTime, road_time_message(t, limit));
        }
        let sim = self
            .sim
            .as_mut()
            .expect("a simulation exists in the ME modes");
        sim.time = t;
        Status::Ok
    }

    /// `fmi2SetContinuousStates`: all values checked before any is applied.
    pub fn set_continuous_states(&mut self, x: &[f64]) -> Status {
        let func = F::SetContinuousStates;
        tri!(self.check_states(func, x.len()));
        if let Some(k) = x.iter().position(|v| !v.is_finite()) {
            return self.fail(func, format_args!("x[{k}] = {} is not finite", x[k]));
        }
        let sim = self
            .sim
            .as_mut()
            .expect("a simulation exists in the ME modes");
        sim.state.copy_from_slice(x);
        Status::Ok
    }

    /// `fmi2GetContinuousStates`.
    pub fn get_continuous_states(&self, out: &mut [f64]) -> Status {
        let func = F::GetContinuousStates;
        tri!(self.check_states(func, out.len()));
        let mut pending = None;
        out.copy_from_slice(&tri!(self.running(func, "", &mut pending)).state);
        Status::Ok
    }

    /// `fmi2GetDerivatives`: `fmi2Discard` (the importer should retry with a smaller step)
    /// where the state is beyond [`MAX_STATE`] or the derivatives are not finite.
    pub fn get_derivatives(&self, out: &mut [f64]) -> Status {
        let func = F::GetDerivatives;
        tri!(self.check_states(func, out.len()));
        let mut pending = None;
        let sim = tri!(self.running(func, "", &mut pending));
        if let Some(k) = sim.state.iter().position(|x| x.abs() > MAX_STATE) {
            return self.discard(
                func,
                format_args!(
                    "state entry {k} = {:e} is beyond the bound {MAX_STATE:e}: the motion diverges",
                    sim.state[k]
                ),
            );
        }
        let d = sim.rhs(sim.time, &sim.state);
        if let Some(k) = d.iter().position(|v| !v.is_finite()) {
            return self.discard(
                func,
                format_args!("derivative {k} is {} at t = {} s", d[k], sim.time),
            );
        }
        out.copy_from_slice(&d);
        Status::Ok
    }

    /// `fmi2GetNominalsOfContinuousStates`: [`qzs_model::state::NOMINALS`] (fixed: the
    /// nominals never change).
    pub fn get_nominals(&self, out: &mut [f64]) -> Status {
        tri!(self.check_states(F::GetNominalsOfContinuousStates, out.len()));
        out.copy_from_slice(&qzs_model::state::NOMINALS);
        Status::Ok
    }

    /// `fmi2GetEventIndicators`: the model has none.
    pub fn get_event_indicators(&self, n: usize) -> Status {
        if n == 0 {
            Status::Ok
        } else {
            self.fail(
                F::GetEventIndicators,
                format_args!(
                    "ni = {n}: the model has no event indicators (numberOfEventIndicators = 0)"
                ),
            )
        }
    }

    /// `fmi2EnterEventMode`.
    pub fn enter_event_mode(&mut self) -> Status {
        self.phase = super::states::Phase::EventMode;
        Status::Ok
    }

    /// `fmi2NewDiscreteStates`: nothing discrete, no time events.
    pub fn new_discrete_states(&mut self) -> fmi2EventInfo {
        fmi2EventInfo::default()
    }

    /// `fmi2EnterContinuousTimeMode`.
    pub fn enter_continuous_time_mode(&mut self) -> Status {
        self.phase = super::states::Phase::ContinuousTimeMode;
        Status::Ok
    }

    /// `fmi2CompletedIntegratorStep`: no event is ever needed; asks to terminate (with a
    /// warning) when the state has left its bound.
    pub fn completed_integrator_step(&mut self) -> (Status, bool) {
        let sim = self
            .sim
            .as_ref()
            .expect("a simulation exists in the ME modes");
        match sim.state.iter().position(|x| x.abs() > MAX_STATE) {
            None => (Status::Ok, false),
            Some(k) => {
                let msg = format!("{}: state entry {k} = {:e} at t = {} s is beyond the bound {MAX_STATE:e}: the motion diverges; terminate the simulation", F::CompletedIntegratorStep, sim.state[k], sim.time);
                (self.warning(msg), true)
            }
        }
    }

    /// `fmi2GetDirectionalDerivative`: knowns are continuous states, inputs and time, unknowns
    /// are state derivatives, outputs and states (exact, dual numbers). In Initialization Mode
    /// see [`Self::initial_directional`].
    pub fn get_directional_derivative(
        &self,
        unknowns: &[u32],
        knowns: &[u32],
        dv_known: &[f64],
        out: &mut [f64],
    ) -> Status {
        let func = F::GetDirectionalDerivative;
        if self.phase == super::states::Phase::InitializationMode {
            return self.initial_directional(unknowns, knowns, dv_known, out);
        }
        let mut seeds = Seeds::default();
        for (&vr, &dv) in knowns.iter().zip(dv_known) {
            let var = tri!(self.lookup(func, vr));
            match (var.causality, var.id) {
                (Causality::Local(Local::State(i)), _) => seeds.state[i] += dv,
                (_, Var::RoadZIn) => seeds.z_in += dv,
                (_, Var::ActuatorFExt) => seeds.f_ext += dv,
                (Causality::Independent, _) => seeds.time += dv,
                _ => {
                    return self.fail(
                        func,
                        format_args!(
                        "{} is not a known (knowns are the continuous states, the inputs and time)",
                        var.name
                    ),
                    )
                }
            }
        }
        let mut pending = None;
        let sim = tri!(self.running(func, "", &mut pending));
        let (d, o) = sim.directional(&seeds);
        for (k, &vr) in unknowns.iter().enumerate() {
            let var = tri!(self.lookup(func, vr));
            out[k] = match var.causality {
                Causality::Local(Local::Derivative(i)) => d[i],
                Causality::Local(Local::State(i)) => seeds.state[i],
                Causality::Output => variables::output_value(&o, var.id).unwrap_or(f64::NAN),
                _ => {
                    return self.fail(
                        func,
                        format_args!(
                        "{} is not an unknown (unknowns are state derivatives, outputs and states)",
                        var.name
                    ),
                    )
                }
            };
            if !out[k].is_finite() {
                return self.not_finite(func, &format!("the derivative of {}", var.name), out[k]);
            }
        }
        Status::Ok
    }

    /// `fmi2GetDirectionalDerivative` in Initialization Mode (FMI 2.0.5 §2.2.8): the initial
    /// unknowns (states, state derivatives, outputs, calculated parameters) with respect to the
    /// initial knowns (Real parameters, inputs, time), by the model's central difference of the
    /// initialisation ([`qzs_model::initial::directional`]).
    fn initial_directional(
        &self,
        unknowns: &[u32],
        knowns: &[u32],
        dv_known: &[f64],
        out: &mut [f64],
    ) -> Status {
        let func = F::GetDirectionalDerivative;
        let mut seed = initial::Seed::default();
        for (&vr, &dv) in knowns.iter().zip(dv_known) {
            let var = tri!(self.lookup(func, vr));
            if !initial::is_known(var) {
                return self.fail(func, format_args!("{} is not a known in initialization mode (knowns are the Real parameters, the inputs and time)", var.name));
            }
            match var.causality {
                Causality::Independent => seed.time += dv,
                _ => seed.values.push((var.id, dv)),
            }
        }
        let mut vars = Vec::with_capacity(unknowns.len());
        for &vr in unknowns {
            let var = tri!(self.lookup(func, vr));
            let unknown = matches!(
                var.causality,
                Causality::Local(_) | Causality::Output | Causality::CalculatedParameter
            );
            if !unknown {
                return self.fail(func, format_args!("{} is not an initial unknown (those are the states, state derivatives, outputs and calculated parameters)", var.name));
            }
            vars.push(var);
        }
        let d = match initial::directional(&self.values, self.start_time, &seed, &vars) {
            Ok(d) => d,
            Err(e) => {
                return self.fail(func, format_args!("invalid parameters along the seed: {e}"))
            }
        };
        for (k, (&v, var)) in d.iter().zip(&vars).enumerate() {
            if !v.is_finite() {
                return self.not_finite(func, &format!("the derivative of {}", var.name), v);
            }
            out[k] = v;
        }
        Status::Ok
    }
}
