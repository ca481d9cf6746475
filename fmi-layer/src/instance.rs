//! One FMU instance and the state machines of FMI 2.0 and FMI 3.0, in safe Rust.
//!
//! The C entry points of both editions ([`crate::fmi2::api`], [`crate::fmi3::api`]) turn raw
//! pointers into slices and call these methods.
//! Two kinds of failure are kept apart, so that bad input loses nothing:
//! - a *refused call* (illegal in the current state, bad arguments, NaN input, non-physical
//!   parameters at fmi2ExitInitializationMode) returns fmi2Error with a message and leaves the
//!   instance exactly as it was, so the master can correct the call and go on;
//! - a *failed computation* (the model cannot complete a step) moves the instance to
//!   StepFailed (fmi2Discard: the state is valid at the last successful time) or Error.
//!
//! States StepInProgress and StepCanceled never occur: fmi2DoStep is synchronous. FMI 3.0's
//! Step Mode is [`Mode::StepComplete`].

use crate::logger::Logger;
use crate::model::{Experiment, Model, StepFailure};
use crate::refuse;
use crate::status::{Failure, FmiResult, Status};
use crate::variables::{Addressing, Causality, Kind, Layout, Phase, Target, Values, Var};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// States of the FMI 2.0 state machines, Co-Simulation (§4.2.4) and Model Exchange (§3.2.3), and
/// of FMI 3.0 (Step Mode is StepComplete, StepDiscarded StepFailed: [`Mode::name`]),
/// as bits for the call masks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Mode {
    Instantiated = 1,
    InitializationMode = 2,
    StepComplete = 4,
    StepFailed = 8,
    Terminated = 16,
    Error = 32,
    Fatal = 64,
    EventMode = 128,
    ContinuousTimeMode = 256,
    /// FMI 3.0 Scheduled Execution between activations of model partitions.
    ClockActivationMode = 512,
}

impl Mode {
    /// The state's name in the edition's standard (FMI 3.0 calls StepComplete Step Mode and
    /// StepFailed StepDiscarded), for messages.
    pub fn name(self, edition: Edition) -> String {
        match (edition, self) {
            (Edition::Fmi3, Mode::StepComplete) => "StepMode".into(),
            (Edition::Fmi3, Mode::StepFailed) => "StepDiscarded".into(),
            _ => format!("{self:?}"),
        }
    }
}

/// The interface an instance was created for (fmi2Instantiate's fmuType, or which of the FMI 3.0
/// fmi3InstantiateXXX functions made it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interface {
    ModelExchange,
    CoSimulation,
    ScheduledExecution,
}

/// The edition of the standard whose C API made an instance: it decides how value references
/// address the table and which instantiation token FMU states carry.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Edition {
    Fmi2,
    Fmi3,
}

/// Which states each call is allowed in (the tables of FMI 2.0 §3.2.3 and §4.2.4). A call of one
/// interface in a state both share (Instantiated, Initialization Mode, Terminated, Error) is
/// refused for an instance of the other by [`crate::capi::require`].
pub mod masks {
    use super::Mode::*;
    const ME: u32 = EventMode as u32 | ContinuousTimeMode as u32;
    pub const ALL_BUT_FATAL: u32 = Instantiated as u32
        | InitializationMode as u32
        | StepComplete as u32
        | StepFailed as u32
        | Terminated as u32
        | Error as u32
        | ME;
    pub const SETUP: u32 = Instantiated as u32;
    pub const EXIT_INIT: u32 = InitializationMode as u32;
    pub const TERMINATE: u32 = StepComplete as u32 | StepFailed as u32 | ME;
    pub const GET: u32 = InitializationMode as u32
        | StepComplete as u32
        | StepFailed as u32
        | Terminated as u32
        | Error as u32
        | ME;
    pub const SET: u32 = Instantiated as u32 | InitializationMode as u32 | StepComplete as u32 | ME;
    /// fmi2SetInteger, fmi2SetBoolean, fmi2SetString: discrete variables, which Model Exchange
    /// sets in Event Mode at the latest (not in Continuous-Time Mode).
    pub const SET_DISCRETE: u32 =
        Instantiated as u32 | InitializationMode as u32 | StepComplete as u32 | EventMode as u32;
    pub const OUTPUT_DERIVATIVES: u32 =
        StepComplete as u32 | StepFailed as u32 | Terminated as u32 | Error as u32;
    pub const DO_STEP: u32 = StepComplete as u32;
    /// StepInProgress only, which this synchronous layer never enters.
    pub const CANCEL_STEP: u32 = 0;
    pub const STATUS: u32 = StepComplete as u32 | StepFailed as u32 | Terminated as u32;
    // Model Exchange.
    pub const SET_TIME: u32 = ME;
    pub const SET_STATES: u32 = ContinuousTimeMode as u32;
    pub const GET_DERIVATIVES: u32 = ME | Terminated as u32 | Error as u32;
    pub const GET_STATES: u32 = InitializationMode as u32 | ME | Terminated as u32 | Error as u32;
    pub const GET_NOMINALS: u32 = Instantiated as u32 | ME | Terminated as u32 | Error as u32;
    pub const ENTER_EVENT_MODE: u32 = ME;
    pub const EVENT_MODE: u32 = EventMode as u32;
    pub const CONTINUOUS_TIME_MODE: u32 = ContinuousTimeMode as u32;
}

/// Everything an FMU state holds: explicit fields, encoded by [`crate::fmu_state`].
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "M: Model")]
pub struct Core<M: Model> {
    pub mode: Mode,
    pub time: f64,
    pub experiment: Experiment,
    pub values: Values,
    pub model: Option<M>,
    /// Inputs or parameters changed since the outputs were last computed.
    pub dirty: bool,
    /// FMI 3.0: the sample clock is active (set in Event Mode, until fmi3UpdateDiscreteStates).
    pub clock_active: bool,
    /// FMI 3.0: how many times the sample clock has ticked (tick n is at start + n·period).
    pub ticks: u64,
}

impl<M: Model> Core<M> {
    /// The state of a new (or reset) instance: start values, no model yet.
    fn instantiated(layout: &Layout) -> Self {
        Core {
            mode: Mode::Instantiated,
            time: 0.0,
            experiment: Experiment::default(),
            values: layout.start_values(),
            model: None,
            dirty: true,
            clock_active: false,
            ticks: 0,
        }
    }
}

pub(crate) const INSTANCE_MAGIC: u64 = 0x4652_4d32_494e_5354; // "FRM2INST"

#[repr(C)]
pub struct Instance<M: Model> {
    /// First field, so a pointer that is not one of ours is recognised before anything else.
    pub(crate) magic: u64,
    pub logger: Logger,
    pub layout: Layout,
    pub core: Core<M>,
    pub resource_dir: Option<PathBuf>,
    pub interface: Interface,
    pub edition: Edition,
    /// FMI 3.0 Co-Simulation: the master handles events (fmi3InstantiateCoSimulation's
    /// eventModeUsed), so Initialization Mode is left for Event Mode.
    pub event_mode_used: bool,
}

/// Relative tolerance of the time checks: a step's currentCommunicationPoint against the FMU's
/// time, and the sample clock's ticks.
const TIME_MATCH: f64 = 1e-9;

impl<M: Model> Instance<M> {
    pub fn new(logger: Logger, resource_dir: Option<PathBuf>, interface: Interface) -> Self {
        let layout = Layout::new(M::INFO.variables);
        Instance {
            magic: INSTANCE_MAGIC,
            logger,
            core: Core::instantiated(&layout),
            layout,
            resource_dir,
            interface,
            edition: Edition::Fmi2,
            event_mode_used: false,
        }
    }

    /// The instantiation token of the edition: checked at instantiation, carried by FMU states.
    pub fn token(&self) -> &'static str {
        match self.edition {
            Edition::Fmi2 => M::INFO.guid,
            Edition::Fmi3 => M::INFO.instantiation_token,
        }
    }

    fn addressing(&self) -> Addressing {
        match self.edition {
            Edition::Fmi2 => Addressing::Scalars,
            Edition::Fmi3 => Addressing::Arrays,
        }
    }

    pub fn mode(&self) -> Mode {
        self.core.mode
    }

    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> FmiResult {
        if !start.is_finite() {
            refuse!("startTime = {start} is not finite");
        }
        if let Some(stop) = stop {
            if stop.is_nan() || stop < start {
                refuse!("stopTime = {stop} is before startTime = {start}");
            }
        }
        if let Some(tol) = tolerance {
            if !(tol > 0.0 && tol.is_finite()) {
                refuse!("tolerance = {tol} must be finite and > 0");
            }
        }
        self.core.experiment = Experiment {
            start_time: start,
            tolerance,
            stop_time: stop,
        };
        self.core.time = start;
        Ok(Status::Ok)
    }

    pub fn enter_initialization(&mut self) -> FmiResult {
        self.core.mode = Mode::InitializationMode;
        self.core.dirty = true;
        Ok(Status::Ok)
    }

    /// Generic checks of the values before the model sees them: every Real finite, and every
    /// parameter within its declared min/max.
    fn check_values(&self) -> FmiResult<()> {
        let values = &self.core.values;
        for def in self.layout.table() {
            if def.causality == Causality::Output {
                continue;
            }
            for k in 0..def.var.len {
                let x = values.number(def, k);
                let name = def.element_name(k);
                if !x.is_finite() {
                    refuse!("{name} = {x} is not finite");
                }
                if def.min.is_some_and(|m| x < m) || def.max.is_some_and(|m| x > m) {
                    refuse!(
                        "{name} = {x} is outside its range [{}, {}]",
                        def.min.unwrap_or(f64::NEG_INFINITY),
                        def.max.unwrap_or(f64::INFINITY)
                    );
                }
            }
        }
        Ok(())
    }

    /// Whether the sample clock runs this instance: Scheduled Execution, or Co-Simulation with
    /// Event Mode, of a sampled model ([`Model::SAMPLE_PERIOD`]).
    fn clocked(&self) -> bool {
        M::SAMPLE_PERIOD.is_some()
            && match self.interface {
                Interface::ScheduledExecution => true,
                Interface::CoSimulation => self.event_mode_used,
                Interface::ModelExchange => false,
            }
    }

    /// Whether output `var` needs no update before it is read ([`Model::output_is_current`]).
    fn output_is_current(&self, var: Var) -> bool {
        self.core.mode == Mode::StepComplete
            && self
                .core
                .model
                .as_ref()
                .is_some_and(|m| m.output_is_current(var))
    }

    /// Brings the outputs up to date with the parameters and inputs set since the last update.
    /// A clocked instance computes them only at a tick (Initialization Mode, the active clock in
    /// Event Mode, or an activation); in between they hold the last tick's values.
    fn refresh_outputs(&mut self) -> FmiResult<()> {
        if !self.core.dirty {
            return Ok(());
        }
        let at_tick = self.core.mode == Mode::InitializationMode || self.core.clock_active;
        if self.clocked() && !at_tick {
            return Ok(());
        }
        match self.core.mode {
            Mode::InitializationMode => {
                self.check_values()?;
                let model =
                    M::initialize(&mut self.core.values, &self.core.experiment).map_err(|e| {
                        Failure::error(format!("cannot compute the initial outputs: {e}"))
                    })?;
                self.core.model = Some(model);
            }
            _ => {
                if let Some(model) = self.core.model.as_mut() {
                    model.update_outputs(&mut self.core.values);
                }
            }
        }
        self.core.dirty = false;
        Ok(())
    }

    pub fn exit_initialization(&mut self) -> FmiResult {
        self.core.dirty = true;
        self.refresh_outputs()?;
        self.core.mode = match self.interface {
            Interface::CoSimulation if self.event_mode_used => Mode::EventMode,
            Interface::CoSimulation => Mode::StepComplete,
            Interface::ModelExchange => Mode::EventMode,
            Interface::ScheduledExecution => Mode::ClockActivationMode,
        };
        self.core.time = self.core.experiment.start_time;
        self.logger.log(
            Status::Ok,
            &format!("initialized at t = {}", self.core.time),
        );
        Ok(Status::Ok)
    }

    pub fn terminate(&mut self) -> FmiResult {
        self.core.mode = Mode::Terminated;
        Ok(Status::Ok)
    }

    pub fn reset(&mut self) -> FmiResult {
        self.core = Core::instantiated(&self.layout);
        Ok(Status::Ok)
    }

    /// fmi2GetReal/Integer/Boolean and fmi3GetFloat64/Int32/Boolean: every reference, and that
    /// they hold `n_values` values, is checked before anything is written; `write(i, x)` stores
    /// the i-th value.
    pub fn get(
        &mut self,
        kind: Kind,
        vrs: &[u32],
        n_values: usize,
        mut write: impl FnMut(usize, f64),
    ) -> FmiResult {
        // Two passes over the references (check, then copy) so that nothing is allocated: this
        // runs at every communication point.
        let addressing = self.addressing();
        let mut wants_output = false;
        let mut total = 0;
        for &vr in vrs {
            let target = self
                .layout
                .resolve(vr, kind, addressing)
                .map_err(Failure::error)?;
            if let Target::Elements(def, elements) = &target {
                // Locals are computed with the outputs (the derivatives of Model Exchange).
                wants_output |= matches!(def.causality, Causality::Output | Causality::Local)
                    && !self.output_is_current(def.var);
                total += elements.len();
            } else {
                total += 1;
            }
        }
        if total != n_values {
            refuse!("nValues = {n_values}, but the value references hold {total} values");
        }
        // Outputs are computed on demand; reading parameters or inputs never needs that (so
        // they stay readable while another parameter is invalid). Terminated reads the solution
        // at the final time: the last step's or the last states set, not the ones before.
        let computing = matches!(
            self.core.mode,
            Mode::InitializationMode
                | Mode::StepComplete
                | Mode::EventMode
                | Mode::ContinuousTimeMode
                | Mode::ClockActivationMode
                | Mode::Terminated
        );
        if wants_output && computing {
            self.refresh_outputs()?;
        }
        let mut at = 0;
        for &vr in vrs {
            match self
                .layout
                .resolve(vr, kind, addressing)
                .map_err(Failure::error)?
            {
                Target::Time => {
                    write(at, self.core.time);
                    at += 1;
                }
                Target::Elements(def, elements) => {
                    for k in elements {
                        write(at, self.core.values.number(def, k));
                        at += 1;
                    }
                }
            }
        }
        Ok(Status::Ok)
    }

    /// fmi2SetReal/Integer/Boolean and fmi3SetFloat64/Int32/Boolean, with `value(i)` the i-th of
    /// `n_values` values as a number: every reference, its causality and variability and every
    /// value are checked first, so a refused call changes nothing.
    pub fn set(
        &mut self,
        kind: Kind,
        vrs: &[u32],
        n_values: usize,
        value: impl Fn(usize) -> f64,
    ) -> FmiResult {
        let phase = match self.core.mode {
            Mode::Instantiated => Phase::Instantiated,
            Mode::InitializationMode => Phase::Initialization,
            _ => Phase::Stepping,
        };
        let addressing = self.addressing();
        let mut at = 0;
        for &vr in vrs {
            let Target::Elements(def, elements) = self
                .layout
                .resolve(vr, kind, addressing)
                .map_err(Failure::error)?
            else {
                refuse!(
                    "value reference {vr} is the independent variable time, which cannot be set"
                );
            };
            for k in elements {
                if at >= n_values {
                    refuse!("nValues = {n_values} is fewer than the value references hold");
                }
                let x = value(at);
                at += 1;
                if !def.settable(phase) {
                    refuse!(
                        "{} ({:?}, {:?}) cannot be set in state {}",
                        def.element_name(k),
                        def.causality,
                        def.variability,
                        self.core.mode.name(self.edition)
                    );
                }
                if def.causality == Causality::Input && !x.is_finite() {
                    refuse!(
                        "input {} = {x} is not finite; the value was not set",
                        def.element_name(k)
                    );
                }
            }
        }
        if at != n_values {
            refuse!("nValues = {n_values}, but the value references hold {at} values");
        }
        let mut at = 0;
        for &vr in vrs {
            let Target::Elements(def, elements) = self
                .layout
                .resolve(vr, kind, addressing)
                .map_err(Failure::error)?
            else {
                continue;
            };
            for k in elements {
                let i = def.var.slot + k;
                let x = value(at);
                at += 1;
                let values = &mut self.core.values;
                match kind {
                    Kind::Real => values.real[i] = x,
                    Kind::Integer => values.integer[i] = x as i32,
                    Kind::Boolean => values.boolean[i] = x != 0.0,
                }
            }
        }
        if !vrs.is_empty() {
            self.core.dirty = true;
        }
        Ok(Status::Ok)
    }

    /// [`Self::set`] from a slice of numbers (for Rust callers: tests and benchmarks).
    pub fn set_values(&mut self, kind: Kind, vrs: &[u32], values: &[f64]) -> FmiResult {
        self.set(kind, vrs, values.len(), |i| values[i])
    }

    /// [`Self::get`] into a slice of numbers (for Rust callers: tests and benchmarks).
    pub fn get_values(&mut self, kind: Kind, vrs: &[u32], out: &mut [f64]) -> FmiResult {
        let n = out.len();
        self.get(kind, vrs, n, |i, x| out[i] = x)
    }

    pub fn do_step(&mut self, t: f64, h: f64) -> FmiResult {
        let now = self.core.time;
        if !t.is_finite() || !h.is_finite() {
            refuse!(
                "currentCommunicationPoint = {t} and communicationStepSize = {h} must be finite"
            );
        }
        if h <= 0.0 {
            refuse!("communicationStepSize = {h} must be > 0");
        }
        if !Self::at_time(now, t) {
            refuse!("currentCommunicationPoint = {t} does not match the FMU's time {now}");
        }
        if self.clocked() {
            return self.advance_between_ticks(t, h);
        }
        // Inputs set since the last read take effect now (direct feedthrough outputs included).
        if M::STEP_NEEDS_FRESH_OUTPUTS {
            self.refresh_outputs()?;
        }
        let Some(model) = self.core.model.as_mut() else {
            refuse!("no model: the instance was not initialized");
        };
        let result = model.do_step(&mut self.core.values, t, h);
        if result.is_ok() {
            self.core.time = t + h;
            // Outputs at t + h are brought up to date on the next read, with the inputs the
            // master sets in between (so a model computes them once per step).
            self.core.dirty = true;
        }
        self.step_result(result)
    }

    /// The sample clock's value reference (FMI 3.0): the one after the table's variables.
    pub fn sample_clock_vr() -> u32 {
        M::INFO.variables.len() as u32 + 1
    }

    /// The sample period, if `vr` is the sample clock.
    pub fn clock_interval(&self, vr: u32) -> FmiResult<f64> {
        match M::SAMPLE_PERIOD {
            Some(period) if vr == Self::sample_clock_vr() => Ok(self.core.values.real(period)),
            _ => refuse!("value reference {vr} is not a Clock"),
        }
    }

    /// fmi3GetClock: the sample clock is an input clock; reading it tells whether it is active.
    pub fn clock_active(&self, vr: u32) -> FmiResult<bool> {
        self.clock_interval(vr)?;
        Ok(self.core.clock_active)
    }

    /// When the sample clock ticks next: at the start time, then every period (computed from
    /// the count, so the ticks do not drift with rounding).
    fn next_tick(&self, period: f64) -> f64 {
        self.core.experiment.start_time + self.core.ticks as f64 * period
    }

    /// Whether `b` is the time `a`, to [`TIME_MATCH`].
    fn at_time(a: f64, b: f64) -> bool {
        (a - b).abs() <= TIME_MATCH * a.abs().max(1.0)
    }

    /// fmi3SetClock in Event Mode (Co-Simulation with eventModeUsed): the master activates the
    /// sample clock at its tick.
    pub fn set_clock(&mut self, vr: u32, active: bool) -> FmiResult {
        let period = self.clock_interval(vr)?;
        if !self.clocked() {
            refuse!("the sample clock is only used in Co-Simulation with eventModeUsed = true");
        }
        if !active {
            refuse!("the sample clock cannot be deactivated (canBeDeactivated = false)");
        }
        let tick = self.next_tick(period);
        if !Self::at_time(self.core.time, tick) {
            refuse!(
                "the sample clock ticks at t = {tick}, not at t = {} (interval {period} s from the start time)",
                self.core.time
            );
        }
        self.core.clock_active = true;
        // The outputs are the tick's, computed from the inputs set at it.
        self.core.dirty = true;
        Ok(Status::Ok)
    }

    /// One sample at the tick `t`: the outputs from the inputs set for it, then the model's step
    /// to the next tick. The outputs are held until then.
    fn sample(&mut self, t: f64, period: f64) -> FmiResult {
        self.core.time = t;
        self.core.clock_active = true;
        let refreshed = self.refresh_outputs();
        self.core.clock_active = false;
        refreshed?;
        let Some(model) = self.core.model.as_mut() else {
            refuse!("no model: the instance was not initialized");
        };
        let result = model.do_step(&mut self.core.values, t, period);
        self.core.ticks += 1;
        self.core.dirty = true;
        self.step_result(result)
    }

    /// fmi3UpdateDiscreteStates: with the sample clock active, the tick's sample.
    pub fn update_discrete_states(&mut self) -> FmiResult {
        if !self.core.clock_active {
            return Ok(Status::Ok);
        }
        let period = self.clock_interval(Self::sample_clock_vr())?;
        self.sample(self.next_tick(period), period)
    }

    /// fmi3ActivateModelPartition (Scheduled Execution) of the sample clock at `t`.
    pub fn activate(&mut self, t: f64) -> FmiResult {
        let period = self.clock_interval(Self::sample_clock_vr())?;
        let tick = self.next_tick(period);
        if !t.is_finite() || !Self::at_time(t, tick) {
            refuse!(
                "activationTime = {t}, but the sample clock ticks next at t = {tick} (interval {period} s from the start time)"
            );
        }
        self.sample(t, period)
    }

    /// fmi3DoStep of a clocked Co-Simulation instance: time advances, the outputs hold the
    /// last tick's values; a step must not pass the next tick unless it was activated.
    fn advance_between_ticks(&mut self, t: f64, h: f64) -> FmiResult {
        let period = self.clock_interval(Self::sample_clock_vr())?;
        let tick = self.next_tick(period);
        if t + h > tick && !Self::at_time(t + h, tick) {
            if Self::at_time(t, tick) {
                refuse!(
                    "the step from t = {t} to {} starts at the sample clock's tick at t = {tick}, which was not set: enter Event Mode and set the clock first",
                    t + h
                );
            }
            refuse!(
                "the step from t = {t} to {} passes the sample clock's tick at t = {tick}: stop there, enter Event Mode and set the clock",
                t + h
            );
        }
        // A step that ends at the tick ends exactly there.
        self.core.time = if Self::at_time(t + h, tick) {
            tick
        } else {
            t + h
        };
        Ok(Status::Ok)
    }

    /// The instance after a model's step: the message of an event, or the failure's state.
    fn step_result(&mut self, result: Result<(), StepFailure>) -> FmiResult {
        match result {
            Ok(()) => {
                if let Some(message) = self.core.model.as_mut().and_then(|m| m.take_event()) {
                    self.logger.log(Status::Ok, &message);
                }
                Ok(Status::Ok)
            }
            Err(StepFailure::Discard { reached, message }) => {
                self.core.time = reached;
                self.core.mode = Mode::StepFailed;
                Err(Failure::discard(message))
            }
            Err(StepFailure::Error(message)) => {
                self.core.mode = Mode::Error;
                Err(Failure::error(message))
            }
        }
    }

    fn model(&self) -> FmiResult<&M> {
        match self.core.model.as_ref() {
            Some(m) => Ok(m),
            None => refuse!("no model: the instance was not initialized"),
        }
    }

    fn check_state_count(n: usize) -> FmiResult<()> {
        if n != M::CONTINUOUS_STATES {
            refuse!(
                "nx = {n}, but the model has {} continuous states",
                M::CONTINUOUS_STATES
            );
        }
        Ok(())
    }

    /// fmi2SetTime (Model Exchange).
    pub fn set_time(&mut self, t: f64) -> FmiResult {
        if !t.is_finite() {
            refuse!("time = {t} is not finite");
        }
        self.core.time = t;
        self.core.dirty = true;
        Ok(Status::Ok)
    }

    /// fmi2SetContinuousStates: all values are checked first; non-finite ones are refused.
    pub fn set_continuous_states(&mut self, x: &[f64]) -> FmiResult {
        Self::check_state_count(x.len())?;
        if let Some(k) = x.iter().position(|v| !v.is_finite()) {
            refuse!("x[{k}] = {} is not finite; the states were not set", x[k]);
        }
        let Some(model) = self.core.model.as_mut() else {
            refuse!("no model: the instance was not initialized");
        };
        model.set_continuous_states(x);
        self.core.dirty = true;
        Ok(Status::Ok)
    }

    /// The model for Model Exchange's queries; in Initialization Mode built first from the
    /// parameters set so far (the initial states, derivatives and indicators follow from them).
    fn refresh_initial_model(&mut self) -> FmiResult<&M> {
        if self.core.mode == Mode::InitializationMode {
            self.refresh_outputs()?;
        }
        self.model()
    }

    pub fn continuous_states(&mut self, x: &mut [f64]) -> FmiResult {
        Self::check_state_count(x.len())?;
        self.refresh_initial_model()?.continuous_states(x);
        Ok(Status::Ok)
    }

    pub fn derivatives(&mut self, dx: &mut [f64]) -> FmiResult {
        Self::check_state_count(dx.len())?;
        self.refresh_initial_model()?;
        self.model()?.derivatives(&self.core.values, dx);
        Ok(Status::Ok)
    }

    /// The event indicators; `z` must hold `Model::EVENT_INDICATORS` of them.
    pub fn event_indicators(&mut self, z: &mut [f64]) -> FmiResult {
        if z.len() != M::EVENT_INDICATORS {
            refuse!(
                "ni = {}, but the model has {} event indicators",
                z.len(),
                M::EVENT_INDICATORS
            );
        }
        if z.is_empty() {
            return Ok(Status::Ok);
        }
        self.refresh_initial_model()?;
        self.model()?.event_indicators(&self.core.values, z);
        Ok(Status::Ok)
    }

    pub fn nominals(&self, x: &mut [f64]) -> FmiResult {
        Self::check_state_count(x.len())?;
        x.fill(1.0);
        Ok(Status::Ok)
    }

    pub fn enter_mode(&mut self, mode: Mode) -> FmiResult {
        self.core.mode = mode;
        Ok(Status::Ok)
    }

    /// Whether this instance's interface has the state `mode` (an FMU state taken by an instance
    /// of another interface may be in a state this one never enters).
    fn has_mode(&self, mode: Mode) -> bool {
        use Mode::*;
        match (self.interface, mode) {
            (_, Instantiated | InitializationMode | Terminated | Error) => true,
            (Interface::CoSimulation, StepComplete | StepFailed) => true,
            (Interface::CoSimulation, EventMode) => self.event_mode_used,
            (Interface::ModelExchange, EventMode | ContinuousTimeMode) => true,
            (Interface::ScheduledExecution, ClockActivationMode) => true,
            _ => false,
        }
    }

    /// fmi2SetFMUstate and fmi3SetFMUState: restores a state taken from an instance of the same
    /// FMU.
    pub fn restore(&mut self, core: &Core<M>) -> FmiResult {
        if !self.layout.fits(&core.values) {
            refuse!("the FMU state does not fit this FMU's variables");
        }
        if !self.has_mode(core.mode) {
            refuse!(
                "the FMU state was taken in {}, a state this {:?} instance does not have",
                core.mode.name(self.edition),
                self.interface
            );
        }
        self.core = core.clone();
        Ok(Status::Ok)
    }
}
