//! The FMI 3.0 C functions, generic over the model: [`export_fmi3!`](crate::export_fmi3) emits one
//! `#[no_mangle] extern "C"` shim per function that calls the function of the same name here.
//!
//! The rules are those of the FMI 2.0 front end ([`crate::fmi2::api`]): every call checks its
//! instance, its state (the masks below, from the state tables of FMI 3.0 §3 to §5) and its
//! pointers, runs inside `catch_unwind`, and a refused call returns fmi3Error with a message and
//! changes nothing. The table's vectors are FMI 3.0 arrays: one value reference each, their
//! elements flattened in `values[]` ([`crate::variables::Addressing::Arrays`]).
//!
//! Only Float64, Int32 and Boolean variables exist (the table's kinds) and one optional input
//! Clock, the sample clock of a sampled model ([`Model::SAMPLE_PERIOD`]). Functions the FMU does
//! not provide (directional derivatives, configuration mode, clock fractions, …) are exported
//! and refuse with a message that names the capability flag, as the standard asks.
#![allow(clippy::missing_safety_doc, clippy::too_many_arguments)]

use super::ffi::*;
use crate::capi::{self, c_str, call, require, slice, slice_mut};
use crate::instance::{Edition, Instance, Interface, Mode};
use crate::logger::Logger;
use crate::model::Model;
use crate::refuse;
use crate::status::{FmiResult, Status};
use crate::variables::{Addressing, Kind};
use std::ffi::{c_char, CStr};
use std::panic::catch_unwind;
use std::path::PathBuf;
use std::ptr;

/// Which states each call is allowed in (FMI 3.0 §3.2.1, §4.2.1, §5.2.1).
mod masks {
    use crate::instance::Mode::*;
    const fn bits(modes: &[crate::instance::Mode]) -> u32 {
        let mut m = 0;
        let mut i = 0;
        while i < modes.len() {
            m |= modes[i] as u32;
            i += 1;
        }
        m
    }
    pub const ANY: u32 = u32::MAX;
    pub const INSTANTIATED: u32 = Instantiated as u32;
    pub const INITIALIZATION: u32 = InitializationMode as u32;
    pub const EVENT: u32 = EventMode as u32;
    pub const CONTINUOUS_TIME: u32 = ContinuousTimeMode as u32;
    pub const STEP: u32 = StepComplete as u32;
    pub const CLOCK_ACTIVATION: u32 = ClockActivationMode as u32;
    pub const ENTER_EVENT: u32 = bits(&[ContinuousTimeMode, StepComplete]);
    pub const TERMINATE: u32 = bits(&[
        EventMode,
        ContinuousTimeMode,
        StepComplete,
        StepFailed,
        ClockActivationMode,
    ]);
    pub const GET: u32 = bits(&[
        Instantiated,
        InitializationMode,
        EventMode,
        ContinuousTimeMode,
        StepComplete,
        StepFailed,
        ClockActivationMode,
        Terminated,
        Error,
    ]);
    pub const SET: u32 = bits(&[
        Instantiated,
        InitializationMode,
        EventMode,
        ContinuousTimeMode,
        StepComplete,
        ClockActivationMode,
    ]);
    pub const DERIVATIVES: u32 = bits(&[
        InitializationMode,
        EventMode,
        ContinuousTimeMode,
        StepComplete,
        Terminated,
    ]);
    pub const ENTER_CONFIGURATION: u32 =
        bits(&[Instantiated, EventMode, StepComplete, ClockActivationMode]);
    pub const INTERVAL: u32 = bits(&[
        InitializationMode,
        EventMode,
        StepComplete,
        ClockActivationMode,
    ]);
    pub const SET_TIME: u32 = bits(&[EventMode, ContinuousTimeMode]);
    pub const GET_STATES: u32 = bits(&[
        InitializationMode,
        EventMode,
        ContinuousTimeMode,
        Terminated,
        Error,
    ]);
    pub const NOMINALS: u32 = bits(&[
        Instantiated,
        InitializationMode,
        EventMode,
        ContinuousTimeMode,
        Terminated,
        Error,
    ]);
    pub const OUTPUT_DERIVATIVES: u32 = bits(&[StepComplete, StepFailed, Terminated, Error]);
}

static VERSION: &CStr = c"3.0";

pub fn get_version() -> *const c_char {
    VERSION.as_ptr()
}

/// Writes `value` through an out-pointer, refusing NULL.
unsafe fn put<T>(p: *mut T, value: T, what: &str) -> FmiResult<()> {
    if p.is_null() {
        refuse!("{what} is NULL");
    }
    *p = value;
    Ok(())
}

/// The common part of the three fmi3InstantiateXXX functions.
unsafe fn instantiate<M: Model>(
    function: &str,
    interface: Interface,
    instance_name: fmi3String,
    token: fmi3String,
    resource_path: fmi3String,
    logging_on: fmi3Boolean,
    environment: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
    event_mode_used: bool,
) -> fmi3Instance {
    let result = catch_unwind(|| {
        let name = c_str(instance_name, "instanceName").unwrap_or("");
        let logger = Logger::fmi3(log_message, environment, name, logging_on);
        let refuse = |msg: String| {
            logger.log(Status::Error, &format!("{function}: {msg}"));
            ptr::null_mut()
        };
        if name.is_empty() {
            return refuse("instanceName must be a non-empty string".into());
        }
        if interface == Interface::ModelExchange && M::CONTINUOUS_STATES == 0 {
            return refuse(format!(
                "{} has no Model Exchange interface (it has no continuous states): use fmi3InstantiateCoSimulation",
                M::INFO.model_identifier
            ));
        }
        if interface == Interface::ScheduledExecution && M::SAMPLE_PERIOD.is_none() {
            return refuse(format!(
                "{} has no Scheduled Execution interface (it has no clock): use fmi3InstantiateCoSimulation",
                M::INFO.model_identifier
            ));
        }
        match c_str(token, "instantiationToken") {
            Ok(t) if t == M::INFO.instantiation_token => {}
            Ok(t) => {
                return refuse(format!(
                    "instantiationToken '{t}' does not match this binary's {}: the modelDescription.xml belongs to another build (or to the FMI 2.0 edition)",
                    M::INFO.instantiation_token
                ))
            }
            Err(e) => return refuse(e),
        }
        // FMI 3.0 passes the resources folder as a path, not as a URI.
        let dir = if resource_path.is_null() {
            None
        } else {
            match c_str(resource_path, "resourcePath") {
                Ok("") => None,
                Ok(p) => Some(PathBuf::from(p)),
                Err(e) => return refuse(e),
            }
        };
        let mut inst = Box::new(Instance::<M>::new(logger, dir, interface));
        inst.edition = Edition::Fmi3;
        inst.event_mode_used = event_mode_used;
        inst.logger.log(
            Status::Ok,
            &format!(
                "instantiated {} ({}) for {interface:?}{}, resources: {}",
                M::INFO.model_identifier,
                M::INFO.instantiation_token,
                if event_mode_used {
                    " with Event Mode"
                } else {
                    ""
                },
                inst.resource_dir
                    .as_ref()
                    .map_or("none".into(), |d| d.display().to_string())
            ),
        );
        Box::into_raw(inst) as fmi3Instance
    });
    result.unwrap_or(ptr::null_mut())
}

pub unsafe fn instantiate_model_exchange<M: Model>(
    instance_name: fmi3String,
    token: fmi3String,
    resource_path: fmi3String,
    _visible: fmi3Boolean,
    logging_on: fmi3Boolean,
    environment: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
) -> fmi3Instance {
    instantiate::<M>(
        "fmi3InstantiateModelExchange",
        Interface::ModelExchange,
        instance_name,
        token,
        resource_path,
        logging_on,
        environment,
        log_message,
        false,
    )
}

pub unsafe fn instantiate_co_simulation<M: Model>(
    instance_name: fmi3String,
    token: fmi3String,
    resource_path: fmi3String,
    _visible: fmi3Boolean,
    logging_on: fmi3Boolean,
    event_mode_used: fmi3Boolean,
    _early_return_allowed: fmi3Boolean,
    _required_intermediate: *const fmi3ValueReference,
    n_required_intermediate: usize,
    environment: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
    _intermediate_update: fmi3IntermediateUpdateCallback,
) -> fmi3Instance {
    if n_required_intermediate > 0 {
        let logger = Logger::fmi3(log_message, environment, "", true);
        logger.log(
            Status::Error,
            "fmi3InstantiateCoSimulation: this FMU has no intermediate variables (providesIntermediateUpdate = false)",
        );
        return ptr::null_mut();
    }
    instantiate::<M>(
        "fmi3InstantiateCoSimulation",
        Interface::CoSimulation,
        instance_name,
        token,
        resource_path,
        logging_on,
        environment,
        log_message,
        event_mode_used,
    )
}

pub unsafe fn instantiate_scheduled_execution<M: Model>(
    instance_name: fmi3String,
    token: fmi3String,
    resource_path: fmi3String,
    _visible: fmi3Boolean,
    logging_on: fmi3Boolean,
    environment: fmi3InstanceEnvironment,
    log_message: fmi3LogMessageCallback,
    _clock_update: fmi3ClockUpdateCallback,
    _lock_preemption: fmi3LockPreemptionCallback,
    _unlock_preemption: fmi3UnlockPreemptionCallback,
) -> fmi3Instance {
    instantiate::<M>(
        "fmi3InstantiateScheduledExecution",
        Interface::ScheduledExecution,
        instance_name,
        token,
        resource_path,
        logging_on,
        environment,
        log_message,
        false,
    )
}

pub unsafe fn free_instance<M: Model>(c: fmi3Instance) {
    crate::capi::free_instance::<M>(c)
}

pub unsafe fn set_debug_logging<M: Model>(
    c: fmi3Instance,
    logging_on: fmi3Boolean,
    n: usize,
    categories: *const fmi3String,
) -> fmi3Status {
    capi::set_debug_logging::<M>(c, "fmi3SetDebugLogging", logging_on, n, categories)
}

pub unsafe fn enter_initialization_mode<M: Model>(
    c: fmi3Instance,
    tolerance_defined: fmi3Boolean,
    tolerance: fmi3Float64,
    start_time: fmi3Float64,
    stop_time_defined: fmi3Boolean,
    stop_time: fmi3Float64,
) -> fmi3Status {
    call::<M>(
        c,
        "fmi3EnterInitializationMode",
        masks::INSTANTIATED,
        |inst| {
            inst.setup_experiment(
                tolerance_defined.then_some(tolerance),
                start_time,
                stop_time_defined.then_some(stop_time),
            )?;
            inst.enter_initialization()
        },
    )
}

pub unsafe fn exit_initialization_mode<M: Model>(c: fmi3Instance) -> fmi3Status {
    call::<M>(
        c,
        "fmi3ExitInitializationMode",
        masks::INITIALIZATION,
        |i| i.exit_initialization(),
    )
}

pub unsafe fn enter_event_mode<M: Model>(c: fmi3Instance) -> fmi3Status {
    call::<M>(c, "fmi3EnterEventMode", masks::ENTER_EVENT, |inst| {
        if inst.interface == Interface::CoSimulation && !inst.event_mode_used {
            refuse!("the instance was made with eventModeUsed = false");
        }
        inst.enter_mode(Mode::EventMode)
    })
}

pub unsafe fn terminate<M: Model>(c: fmi3Instance) -> fmi3Status {
    call::<M>(c, "fmi3Terminate", masks::TERMINATE, |i| i.terminate())
}

pub unsafe fn reset<M: Model>(c: fmi3Instance) -> fmi3Status {
    call::<M>(c, "fmi3Reset", masks::ANY, |i| i.reset())
}

/// fmi3GetFloat64, fmi3GetInt32 and fmi3GetBoolean.
pub unsafe fn get<M: Model, T>(
    c: fmi3Instance,
    function: &str,
    kind: Kind,
    vr: *const fmi3ValueReference,
    n_vr: usize,
    values: *mut T,
    n_values: usize,
    convert: impl Fn(f64) -> T,
) -> fmi3Status {
    call::<M>(c, function, masks::GET, |inst| {
        let out = slice_mut(values, n_values, "values[]")?;
        inst.get(
            kind,
            slice(vr, n_vr, "valueReferences[]")?,
            n_values,
            |i, x| out[i] = convert(x),
        )
    })
}

/// fmi3SetFloat64, fmi3SetInt32 and fmi3SetBoolean.
pub unsafe fn set<M: Model, T: Copy>(
    c: fmi3Instance,
    function: &str,
    kind: Kind,
    vr: *const fmi3ValueReference,
    n_vr: usize,
    values: *const T,
    n_values: usize,
    convert: impl Fn(T) -> f64,
) -> fmi3Status {
    call::<M>(c, function, masks::SET, |inst| {
        let v = slice(values, n_values, "values[]")?;
        inst.set(kind, slice(vr, n_vr, "valueReferences[]")?, n_values, |i| {
            convert(v[i])
        })
    })
}

/// A getter or setter of a type the FMU has no variable of (Float32, Int8, …, String, Binary):
/// every reference is refused with what it is, after the usual checks.
pub unsafe fn no_such_type<M: Model>(
    c: fmi3Instance,
    function: &str,
    type_name: &str,
    setter: bool,
    vr: *const fmi3ValueReference,
    n_vr: usize,
) -> fmi3Status {
    let mask = if setter { masks::SET } else { masks::GET };
    call::<M>(c, function, mask, |inst| {
        let Some(&first) = slice(vr, n_vr, "valueReferences[]")?.first() else {
            return Ok(Status::Ok);
        };
        match inst.layout.describe(first, Addressing::Arrays) {
            Some((name, kind)) => refuse!(
                "value reference {first} ({name}) is a {kind} variable, not {type_name} (this FMU has no {type_name} variables)"
            ),
            None => refuse!("unknown value reference {first}"),
        }
    })
}

pub unsafe fn get_clock<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    n_vr: usize,
    values: *mut fmi3Clock,
) -> fmi3Status {
    call::<M>(c, "fmi3GetClock", masks::EVENT, |inst| {
        let vrs = slice(vr, n_vr, "valueReferences[]")?;
        let out = slice_mut(values, n_vr, "values[]")?;
        for (o, &vr) in out.iter_mut().zip(vrs) {
            *o = inst.clock_active(vr)?;
        }
        Ok(Status::Ok)
    })
}

pub unsafe fn set_clock<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    n_vr: usize,
    values: *const fmi3Clock,
) -> fmi3Status {
    call::<M>(c, "fmi3SetClock", masks::EVENT, |inst| {
        let vrs = slice(vr, n_vr, "valueReferences[]")?;
        let v = slice(values, n_vr, "values[]")?;
        for (&vr, &active) in vrs.iter().zip(v) {
            inst.set_clock(vr, active)?;
        }
        Ok(Status::Ok)
    })
}

pub unsafe fn get_number_of_variable_dependencies<M: Model>(
    c: fmi3Instance,
    _vr: fmi3ValueReference,
    _n: *mut usize,
) -> fmi3Status {
    call::<M>(c, "fmi3GetNumberOfVariableDependencies", masks::ANY, |_| {
        refuse!("not provided: the dependencies are in modelDescription.xml's ModelStructure")
    })
}

pub unsafe fn get_variable_dependencies<M: Model>(c: fmi3Instance) -> fmi3Status {
    call::<M>(c, "fmi3GetVariableDependencies", masks::ANY, |_| {
        refuse!("not provided: the dependencies are in modelDescription.xml's ModelStructure")
    })
}

pub unsafe fn get_fmu_state<M: Model>(c: fmi3Instance, state: *mut fmi3FMUState) -> fmi3Status {
    capi::get_fmu_state::<M>(c, "fmi3GetFMUState", state)
}

pub unsafe fn set_fmu_state<M: Model>(c: fmi3Instance, state: fmi3FMUState) -> fmi3Status {
    capi::set_fmu_state::<M>(c, "fmi3SetFMUState", state)
}

pub unsafe fn free_fmu_state<M: Model>(c: fmi3Instance, state: *mut fmi3FMUState) -> fmi3Status {
    capi::free_fmu_state::<M>(c, "fmi3FreeFMUState", state)
}

pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: fmi3Instance,
    state: fmi3FMUState,
    size: *mut usize,
) -> fmi3Status {
    capi::serialized_fmu_state_size::<M>(c, "fmi3SerializedFMUStateSize", state, size)
}

pub unsafe fn serialize_fmu_state<M: Model>(
    c: fmi3Instance,
    state: fmi3FMUState,
    bytes: *mut fmi3Byte,
    size: usize,
) -> fmi3Status {
    capi::serialize_fmu_state::<M>(c, "fmi3SerializeFMUState", state, bytes, size)
}

pub unsafe fn deserialize_fmu_state<M: Model>(
    c: fmi3Instance,
    bytes: *const fmi3Byte,
    size: usize,
    state: *mut fmi3FMUState,
) -> fmi3Status {
    capi::deserialize_fmu_state::<M>(c, "fmi3DeserializeFMUState", bytes, size, state)
}

/// fmi3GetDirectionalDerivative and fmi3GetAdjointDerivative.
pub unsafe fn partial_derivatives<M: Model>(c: fmi3Instance, function: &str) -> fmi3Status {
    call::<M>(c, function, masks::DERIVATIVES, |_| {
        refuse!("not provided (providesDirectionalDerivatives and providesAdjointDerivatives are false)")
    })
}

pub unsafe fn enter_configuration_mode<M: Model>(c: fmi3Instance) -> fmi3Status {
    call::<M>(
        c,
        "fmi3EnterConfigurationMode",
        masks::ENTER_CONFIGURATION,
        |_| refuse!("this FMU has no structural parameters, so no Configuration Mode"),
    )
}

/// Configuration Mode is never entered, so this is never in an allowed state.
pub unsafe fn exit_configuration_mode<M: Model>(c: fmi3Instance) -> fmi3Status {
    call::<M>(c, "fmi3ExitConfigurationMode", 0, |_| Ok(Status::Ok))
}

pub unsafe fn get_interval_decimal<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    n_vr: usize,
    intervals: *mut fmi3Float64,
    qualifiers: *mut fmi3IntervalQualifier,
) -> fmi3Status {
    call::<M>(c, "fmi3GetIntervalDecimal", masks::INTERVAL, |inst| {
        let vrs = slice(vr, n_vr, "valueReferences[]")?;
        let out = slice_mut(intervals, n_vr, "intervals[]")?;
        let q = slice_mut(qualifiers, n_vr, "qualifiers[]")?;
        for k in 0..vrs.len() {
            out[k] = inst.clock_interval(vrs[k])?;
            // A fixed clock's interval is known from Initialization Mode on and never changes.
            q[k] = if inst.mode() == Mode::InitializationMode {
                fmi3IntervalChanged
            } else {
                fmi3IntervalUnchanged
            };
        }
        Ok(Status::Ok)
    })
}

pub unsafe fn get_shift_decimal<M: Model>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    n_vr: usize,
    shifts: *mut fmi3Float64,
) -> fmi3Status {
    call::<M>(c, "fmi3GetShiftDecimal", masks::INTERVAL, |inst| {
        let vrs = slice(vr, n_vr, "valueReferences[]")?;
        let out = slice_mut(shifts, n_vr, "shifts[]")?;
        for (o, &vr) in out.iter_mut().zip(vrs) {
            inst.clock_interval(vr)?;
            *o = 0.0; // the first tick is at the start time
        }
        Ok(Status::Ok)
    })
}

/// fmi3SetIntervalDecimal and fmi3SetShiftDecimal.
pub unsafe fn set_interval_or_shift<M: Model>(c: fmi3Instance, function: &str) -> fmi3Status {
    call::<M>(c, function, masks::INTERVAL, |_| match M::SAMPLE_PERIOD {
        Some(v) => {
            let period = M::INFO.variables[v.index].name;
            refuse!("the sample clock is a fixed clock whose interval is the parameter {period} and whose shift is 0: set {period} instead")
        }
        None => refuse!("this FMU has no clocks"),
    })
}

/// fmi3GetIntervalFraction, fmi3GetShiftFraction, fmi3SetIntervalFraction, fmi3SetShiftFraction.
pub unsafe fn clock_fraction<M: Model>(c: fmi3Instance, function: &str) -> fmi3Status {
    call::<M>(c, function, masks::INTERVAL, |_| {
        refuse!("not supported (supportsFraction = false): use the Decimal functions")
    })
}

pub unsafe fn evaluate_discrete_states<M: Model>(c: fmi3Instance) -> fmi3Status {
    call::<M>(c, "fmi3EvaluateDiscreteStates", masks::EVENT, |_| {
        refuse!("not provided (providesEvaluateDiscreteStates = false)")
    })
}

pub unsafe fn update_discrete_states<M: Model>(
    c: fmi3Instance,
    discrete_states_need_update: *mut fmi3Boolean,
    terminate_simulation: *mut fmi3Boolean,
    nominals_changed: *mut fmi3Boolean,
    values_changed: *mut fmi3Boolean,
    next_event_time_defined: *mut fmi3Boolean,
    next_event_time: *mut fmi3Float64,
) -> fmi3Status {
    call::<M>(c, "fmi3UpdateDiscreteStates", masks::EVENT, |inst| {
        let pointers = [
            discrete_states_need_update,
            terminate_simulation,
            nominals_changed,
            values_changed,
            next_event_time_defined,
        ];
        if pointers.iter().any(|p| p.is_null()) || next_event_time.is_null() {
            refuse!("an output argument is NULL");
        }
        let status = inst.update_discrete_states()?;
        for p in pointers {
            *p = false;
        }
        // The sample clock is an input clock: the master schedules its ticks itself.
        *next_event_time = 0.0;
        Ok(status)
    })
}

pub unsafe fn enter_continuous_time_mode<M: Model>(c: fmi3Instance) -> fmi3Status {
    call::<M>(c, "fmi3EnterContinuousTimeMode", masks::EVENT, |inst| {
        require(inst, Interface::ModelExchange)?;
        inst.enter_mode(Mode::ContinuousTimeMode)
    })
}

pub unsafe fn completed_integrator_step<M: Model>(
    c: fmi3Instance,
    _no_set_prior: fmi3Boolean,
    enter_event_mode: *mut fmi3Boolean,
    terminate_simulation: *mut fmi3Boolean,
) -> fmi3Status {
    call::<M>(
        c,
        "fmi3CompletedIntegratorStep",
        masks::CONTINUOUS_TIME,
        |_| {
            if enter_event_mode.is_null() {
                refuse!("enterEventMode is NULL");
            }
            put(terminate_simulation, false, "terminateSimulation")?;
            *enter_event_mode = false;
            Ok(Status::Ok)
        },
    )
}

pub unsafe fn set_time<M: Model>(c: fmi3Instance, t: fmi3Float64) -> fmi3Status {
    call::<M>(c, "fmi3SetTime", masks::SET_TIME, |inst| {
        require(inst, Interface::ModelExchange)?;
        inst.set_time(t)
    })
}

pub unsafe fn set_continuous_states<M: Model>(
    c: fmi3Instance,
    x: *const fmi3Float64,
    n: usize,
) -> fmi3Status {
    call::<M>(
        c,
        "fmi3SetContinuousStates",
        masks::CONTINUOUS_TIME,
        |inst| inst.set_continuous_states(slice(x, n, "continuousStates[]")?),
    )
}

pub unsafe fn get_continuous_state_derivatives<M: Model>(
    c: fmi3Instance,
    dx: *mut fmi3Float64,
    n: usize,
) -> fmi3Status {
    call::<M>(
        c,
        "fmi3GetContinuousStateDerivatives",
        masks::GET_STATES,
        |inst| {
            require(inst, Interface::ModelExchange)?;
            inst.derivatives(slice_mut(dx, n, "derivatives[]")?)
        },
    )
}

pub unsafe fn get_event_indicators<M: Model>(
    c: fmi3Instance,
    z: *mut fmi3Float64,
    n: usize,
) -> fmi3Status {
    call::<M>(c, "fmi3GetEventIndicators", masks::GET_STATES, |inst| {
        require(inst, Interface::ModelExchange)?;
        inst.event_indicators(slice_mut(z, n, "eventIndicators[]")?)
    })
}

pub unsafe fn get_continuous_states<M: Model>(
    c: fmi3Instance,
    x: *mut fmi3Float64,
    n: usize,
) -> fmi3Status {
    call::<M>(c, "fmi3GetContinuousStates", masks::GET_STATES, |inst| {
        require(inst, Interface::ModelExchange)?;
        inst.continuous_states(slice_mut(x, n, "continuousStates[]")?)
    })
}

pub unsafe fn get_nominals_of_continuous_states<M: Model>(
    c: fmi3Instance,
    x: *mut fmi3Float64,
    n: usize,
) -> fmi3Status {
    call::<M>(
        c,
        "fmi3GetNominalsOfContinuousStates",
        masks::NOMINALS,
        |inst| {
            require(inst, Interface::ModelExchange)?;
            inst.nominals(slice_mut(x, n, "nominals[]")?)
        },
    )
}

pub unsafe fn get_number_of_event_indicators<M: Model>(
    c: fmi3Instance,
    n: *mut usize,
) -> fmi3Status {
    call::<M>(c, "fmi3GetNumberOfEventIndicators", masks::ANY, |_| {
        put(n, M::EVENT_INDICATORS, "nEventIndicators")?;
        Ok(Status::Ok)
    })
}

pub unsafe fn get_number_of_continuous_states<M: Model>(
    c: fmi3Instance,
    n: *mut usize,
) -> fmi3Status {
    call::<M>(c, "fmi3GetNumberOfContinuousStates", masks::ANY, |_| {
        put(n, M::CONTINUOUS_STATES, "nContinuousStates")?;
        Ok(Status::Ok)
    })
}

pub unsafe fn enter_step_mode<M: Model>(c: fmi3Instance) -> fmi3Status {
    call::<M>(c, "fmi3EnterStepMode", masks::EVENT, |inst| {
        require(inst, Interface::CoSimulation)?;
        inst.enter_mode(Mode::StepComplete)
    })
}

pub unsafe fn get_output_derivatives<M: Model>(c: fmi3Instance) -> fmi3Status {
    call::<M>(
        c,
        "fmi3GetOutputDerivatives",
        masks::OUTPUT_DERIVATIVES,
        |_| refuse!("not supported (maxOutputDerivativeOrder = 0)"),
    )
}

pub unsafe fn do_step<M: Model>(
    c: fmi3Instance,
    t: fmi3Float64,
    h: fmi3Float64,
    _no_set_prior: fmi3Boolean,
    event_handling_needed: *mut fmi3Boolean,
    terminate_simulation: *mut fmi3Boolean,
    early_return: *mut fmi3Boolean,
    last_successful_time: *mut fmi3Float64,
) -> fmi3Status {
    call::<M>(c, "fmi3DoStep", masks::STEP, |inst| {
        if event_handling_needed.is_null()
            || terminate_simulation.is_null()
            || early_return.is_null()
            || last_successful_time.is_null()
        {
            refuse!("an output argument is NULL");
        }
        let result = inst.do_step(t, h);
        *event_handling_needed = false;
        *terminate_simulation = false;
        *early_return = false;
        *last_successful_time = inst.core.time;
        result
    })
}

pub unsafe fn activate_model_partition<M: Model>(
    c: fmi3Instance,
    clock: fmi3ValueReference,
    activation_time: fmi3Float64,
) -> fmi3Status {
    call::<M>(
        c,
        "fmi3ActivateModelPartition",
        masks::CLOCK_ACTIVATION,
        |inst| {
            inst.clock_interval(clock)?;
            inst.activate(activation_time)
        },
    )
}
