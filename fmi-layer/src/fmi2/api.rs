//! The FMI 2.0 C functions, generic over the model. [`export_fmi2!`](crate::export_fmi2) emits
//! one `#[no_mangle] extern "C"` shim per function that calls the function of the same name here.
//!
//! Every function checks its instance pointer, that it is allowed in the current state, and
//! its pointer arguments; it runs inside `catch_unwind`, so a panic becomes fmi2Fatal with a
//! logged message and never unwinds into the host (which, since Rust 1.81, would abort it).
//!
//! # Safety
//! All functions are `unsafe`: the caller (an FMI master) must pass pointers that are either
//! NULL or valid for the lengths given, as FMI 2.0 requires. Invalid non-NULL pointers cannot be
//! detected.
#![allow(clippy::missing_safety_doc, non_upper_case_globals)]

use crate::capi::{self, c_str, call, require, slice, slice_mut};
use crate::fmi2::ffi::*;
use crate::instance::{masks, Instance, Interface, Mode};
use crate::logger::Logger;
use crate::model::Model;
use crate::refuse;
use crate::resource::resource_dir;
use crate::status::{Failure, Status};
use crate::variables::Kind;
use std::ffi::{c_char, CStr};
use std::panic::catch_unwind;
use std::ptr;

static VERSION: &CStr = c"2.0";
static TYPES_PLATFORM: &CStr = c"default";

pub fn get_version() -> *const c_char {
    VERSION.as_ptr()
}

pub fn get_types_platform() -> *const c_char {
    TYPES_PLATFORM.as_ptr()
}

pub unsafe fn instantiate<M: Model>(
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    let result = catch_unwind(|| {
        if functions.is_null() || (*functions).logger.is_none() {
            return ptr::null_mut();
        }
        let f = &*functions;
        let name = c_str(instance_name, "instanceName").unwrap_or("");
        let logger = Logger::new(f.logger, f.componentEnvironment, name, logging_on != 0);
        let refuse = |msg: String| {
            logger.log(Status::Error, &format!("fmi2Instantiate: {msg}"));
            ptr::null_mut()
        };
        if name.is_empty() {
            return refuse("instanceName must be a non-empty string".into());
        }
        let interface = match fmu_type {
            fmi2CoSimulation => Interface::CoSimulation,
            fmi2ModelExchange if M::CONTINUOUS_STATES > 0 => Interface::ModelExchange,
            _ => {
                return refuse(format!(
                    "fmuType {fmu_type} is not supported: {} is a {} FMU (fmi2CoSimulation = 1{})",
                    M::INFO.model_identifier,
                    if M::CONTINUOUS_STATES > 0 {
                        "Model Exchange and Co-Simulation"
                    } else {
                        "Co-Simulation"
                    },
                    if M::CONTINUOUS_STATES > 0 {
                        ", fmi2ModelExchange = 0"
                    } else {
                        ""
                    }
                ))
            }
        };
        match c_str(guid, "fmuGUID") {
            Ok(g) if g == M::INFO.guid => {}
            Ok(g) => {
                return refuse(format!(
                    "fmuGUID '{g}' does not match this binary's {}: the modelDescription.xml belongs to another build",
                    M::INFO.guid
                ))
            }
            Err(e) => return refuse(e),
        }
        let location = if resource_location.is_null() {
            None
        } else {
            match c_str(resource_location, "fmuResourceLocation") {
                Ok(s) => Some(s),
                Err(e) => return refuse(e),
            }
        };
        let dir = match location.map(resource_dir).transpose() {
            Ok(d) => d.flatten(),
            Err(e) => return refuse(e),
        };
        let inst = Box::new(Instance::<M>::new(logger, dir, interface));
        inst.logger.log(
            Status::Ok,
            &format!(
                "instantiated {} ({}), resources: {}",
                M::INFO.model_identifier,
                M::INFO.guid,
                inst.resource_dir
                    .as_ref()
                    .map_or("none".into(), |d| d.display().to_string())
            ),
        );
        Box::into_raw(inst) as fmi2Component
    });
    result.unwrap_or(ptr::null_mut())
}

pub unsafe fn free_instance<M: Model>(c: fmi2Component) {
    capi::free_instance::<M>(c)
}

pub unsafe fn set_debug_logging<M: Model>(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    capi::set_debug_logging::<M>(c, "fmi2SetDebugLogging", logging_on != 0, n, categories)
}

pub unsafe fn setup_experiment<M: Model>(
    c: fmi2Component,
    tolerance_defined: fmi2Boolean,
    tolerance: fmi2Real,
    start_time: fmi2Real,
    stop_time_defined: fmi2Boolean,
    stop_time: fmi2Real,
) -> fmi2Status {
    call::<M>(c, "fmi2SetupExperiment", masks::SETUP, |inst| {
        inst.setup_experiment(
            (tolerance_defined != 0).then_some(tolerance),
            start_time,
            (stop_time_defined != 0).then_some(stop_time),
        )
    })
}

pub unsafe fn enter_initialization_mode<M: Model>(c: fmi2Component) -> fmi2Status {
    call::<M>(c, "fmi2EnterInitializationMode", masks::SETUP, |i| {
        i.enter_initialization()
    })
}

pub unsafe fn exit_initialization_mode<M: Model>(c: fmi2Component) -> fmi2Status {
    call::<M>(c, "fmi2ExitInitializationMode", masks::EXIT_INIT, |i| {
        i.exit_initialization()
    })
}

pub unsafe fn terminate<M: Model>(c: fmi2Component) -> fmi2Status {
    call::<M>(c, "fmi2Terminate", masks::TERMINATE, |i| i.terminate())
}

pub unsafe fn reset<M: Model>(c: fmi2Component) -> fmi2Status {
    call::<M>(c, "fmi2Reset", masks::ALL_BUT_FATAL, |i| i.reset())
}

pub unsafe fn get_real<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    call::<M>(c, "fmi2GetReal", masks::GET, |inst| {
        let out = slice_mut(value, n, "value[]")?;
        inst.get(Kind::Real, slice(vr, n, "vr[]")?, n, |i, x| out[i] = x)
    })
}

pub unsafe fn get_integer<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    call::<M>(c, "fmi2GetInteger", masks::GET, |inst| {
        let out = slice_mut(value, n, "value[]")?;
        inst.get(Kind::Integer, slice(vr, n, "vr[]")?, n, |i, x| {
            out[i] = x as fmi2Integer
        })
    })
}

pub unsafe fn get_boolean<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    call::<M>(c, "fmi2GetBoolean", masks::GET, |inst| {
        let out = slice_mut(value, n, "value[]")?;
        inst.get(Kind::Boolean, slice(vr, n, "vr[]")?, n, |i, x| {
            out[i] = x as fmi2Boolean
        })
    })
}

/// The variable table has no String kind, so no model of this layer has String variables: every
/// reference is refused, after the usual checks.
pub unsafe fn get_string<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    call::<M>(c, "fmi2GetString", masks::GET, |_| {
        let vrs = slice(vr, n, "vr[]")?;
        slice_mut(value, n, "value[]")?;
        match vrs.first() {
            Some(vr) => {
                refuse!("value reference {vr} is not a String variable (this FMU has none)")
            }
            None => Ok(Status::Ok),
        }
    })
}

pub unsafe fn set_real<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    call::<M>(c, "fmi2SetReal", masks::SET, |inst| {
        let v = slice(value, n, "value[]")?;
        inst.set(Kind::Real, slice(vr, n, "vr[]")?, n, |i| v[i])
    })
}

pub unsafe fn set_integer<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    call::<M>(c, "fmi2SetInteger", masks::SET_DISCRETE, |inst| {
        let v = slice(value, n, "value[]")?;
        inst.set(Kind::Integer, slice(vr, n, "vr[]")?, n, |i| v[i] as f64)
    })
}

pub unsafe fn set_boolean<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    call::<M>(c, "fmi2SetBoolean", masks::SET_DISCRETE, |inst| {
        let v = slice(value, n, "value[]")?;
        inst.set(Kind::Boolean, slice(vr, n, "vr[]")?, n, |i| {
            (v[i] != 0) as u8 as f64
        })
    })
}

pub unsafe fn set_string<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2String,
) -> fmi2Status {
    call::<M>(c, "fmi2SetString", masks::SET_DISCRETE, |_| {
        let vrs = slice(vr, n, "vr[]")?;
        slice(value, n, "value[]")?;
        match vrs.first() {
            Some(vr) => {
                refuse!("value reference {vr} is not a String variable (this FMU has none)")
            }
            None => Ok(Status::Ok),
        }
    })
}

pub unsafe fn get_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    capi::get_fmu_state::<M>(c, "fmi2GetFMUstate", state)
}

pub unsafe fn set_fmu_state<M: Model>(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    capi::set_fmu_state::<M>(c, "fmi2SetFMUstate", state)
}

pub unsafe fn free_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    capi::free_fmu_state::<M>(c, "fmi2FreeFMUstate", state)
}

pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    capi::serialized_fmu_state_size::<M>(c, "fmi2SerializedFMUstateSize", state, size)
}

pub unsafe fn serialize_fmu_state<M: Model>(
    c: fmi2Component,
    state: fmi2FMUstate,
    bytes: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    capi::serialize_fmu_state::<M>(c, "fmi2SerializeFMUstate", state, bytes as *mut u8, size)
}

pub unsafe fn deserialize_fmu_state<M: Model>(
    c: fmi2Component,
    bytes: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    capi::deserialize_fmu_state::<M>(
        c,
        "fmi2DeSerializeFMUstate",
        bytes as *const u8,
        size,
        state,
    )
}

pub unsafe fn get_directional_derivative<M: Model>(c: fmi2Component) -> fmi2Status {
    call::<M>(c, "fmi2GetDirectionalDerivative", masks::GET, |_| {
        refuse!("not provided (providesDirectionalDerivative = false)")
    })
}

pub unsafe fn set_real_input_derivatives<M: Model>(c: fmi2Component) -> fmi2Status {
    call::<M>(c, "fmi2SetRealInputDerivatives", masks::SET, |_| {
        refuse!("not supported (canInterpolateInputs = false): inputs are held over a step")
    })
}

pub unsafe fn get_real_output_derivatives<M: Model>(c: fmi2Component) -> fmi2Status {
    call::<M>(
        c,
        "fmi2GetRealOutputDerivatives",
        masks::OUTPUT_DERIVATIVES,
        |_| refuse!("not supported (maxOutputDerivativeOrder = 0)"),
    )
}

pub unsafe fn do_step<M: Model>(
    c: fmi2Component,
    t: fmi2Real,
    h: fmi2Real,
    _no_set_prior: fmi2Boolean,
) -> fmi2Status {
    call::<M>(c, "fmi2DoStep", masks::DO_STEP, |inst| inst.do_step(t, h))
}

pub unsafe fn cancel_step<M: Model>(c: fmi2Component) -> fmi2Status {
    call::<M>(c, "fmi2CancelStep", masks::CANCEL_STEP, |_| Ok(Status::Ok))
}

pub unsafe fn get_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Status,
) -> fmi2Status {
    call::<M>(c, "fmi2GetStatus", masks::STATUS, |inst| {
        require(inst, Interface::CoSimulation)?;
        if value.is_null() {
            refuse!("value is NULL");
        }
        match kind {
            fmi2DoStepStatus => refuse!("fmi2DoStepStatus: no asynchronous step is pending (fmi2DoStep never returns fmi2Pending)"),
            fmi2PendingStatus | fmi2LastSuccessfulTime | fmi2Terminated => Err(Failure::discard(format!("status kind {kind} is not an fmi2Status"))),
            _ => refuse!("unknown status kind {kind}"),
        }
    })
}

pub unsafe fn get_real_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    call::<M>(c, "fmi2GetRealStatus", masks::STATUS, |inst| {
        require(inst, Interface::CoSimulation)?;
        if value.is_null() {
            refuse!("value is NULL");
        }
        match kind {
            fmi2LastSuccessfulTime => {
                *value = inst.core.time;
                Ok(Status::Ok)
            }
            fmi2DoStepStatus | fmi2PendingStatus | fmi2Terminated => Err(Failure::discard(
                format!("status kind {kind} is not a Real status"),
            )),
            _ => refuse!("unknown status kind {kind}"),
        }
    })
}

pub unsafe fn get_integer_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Integer,
) -> fmi2Status {
    call::<M>(c, "fmi2GetIntegerStatus", masks::STATUS, |inst| {
        require(inst, Interface::CoSimulation)?;
        if value.is_null() {
            refuse!("value is NULL");
        }
        match kind {
            fmi2DoStepStatus..=fmi2Terminated => Err(Failure::discard(format!(
                "status kind {kind} is not an Integer status"
            ))),
            _ => refuse!("unknown status kind {kind}"),
        }
    })
}

pub unsafe fn get_boolean_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    call::<M>(c, "fmi2GetBooleanStatus", masks::STATUS, |inst| {
        require(inst, Interface::CoSimulation)?;
        if value.is_null() {
            refuse!("value is NULL");
        }
        match kind {
            // The FMU never asks the master to stop.
            fmi2Terminated => {
                *value = fmi2False;
                Ok(Status::Ok)
            }
            fmi2DoStepStatus | fmi2PendingStatus | fmi2LastSuccessfulTime => Err(Failure::discard(
                format!("status kind {kind} is not a Boolean status"),
            )),
            _ => refuse!("unknown status kind {kind}"),
        }
    })
}

pub unsafe fn get_string_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2String,
) -> fmi2Status {
    call::<M>(c, "fmi2GetStringStatus", masks::STATUS, |inst| {
        require(inst, Interface::CoSimulation)?;
        if value.is_null() {
            refuse!("value is NULL");
        }
        match kind {
            fmi2DoStepStatus..=fmi2Terminated => Err(Failure::discard(format!(
                "status kind {kind}: no string status (no asynchronous step)"
            ))),
            _ => refuse!("unknown status kind {kind}"),
        }
    })
}

// ---------------------------------------------------------------------------------------------
// Model Exchange (FMI 2.0 §3.2). A model with no continuous states refuses fmi2ModelExchange at
// instantiation; a Co-Simulation instance never enters Event or Continuous-Time Mode, and the
// functions allowed in a state it shares are refused for it by `require`.

pub unsafe fn set_time<M: Model>(c: fmi2Component, t: fmi2Real) -> fmi2Status {
    call::<M>(c, "fmi2SetTime", masks::SET_TIME, |inst| inst.set_time(t))
}

pub unsafe fn set_continuous_states<M: Model>(
    c: fmi2Component,
    x: *const fmi2Real,
    nx: usize,
) -> fmi2Status {
    call::<M>(c, "fmi2SetContinuousStates", masks::SET_STATES, |inst| {
        inst.set_continuous_states(slice(x, nx, "x[]")?)
    })
}

pub unsafe fn get_derivatives<M: Model>(
    c: fmi2Component,
    dx: *mut fmi2Real,
    nx: usize,
) -> fmi2Status {
    call::<M>(c, "fmi2GetDerivatives", masks::GET_DERIVATIVES, |inst| {
        require(inst, Interface::ModelExchange)?;
        inst.derivatives(slice_mut(dx, nx, "derivatives[]")?)
    })
}

pub unsafe fn get_continuous_states<M: Model>(
    c: fmi2Component,
    x: *mut fmi2Real,
    nx: usize,
) -> fmi2Status {
    call::<M>(c, "fmi2GetContinuousStates", masks::GET_STATES, |inst| {
        require(inst, Interface::ModelExchange)?;
        inst.continuous_states(slice_mut(x, nx, "x[]")?)
    })
}

pub unsafe fn get_nominals_of_continuous_states<M: Model>(
    c: fmi2Component,
    x: *mut fmi2Real,
    nx: usize,
) -> fmi2Status {
    call::<M>(
        c,
        "fmi2GetNominalsOfContinuousStates",
        masks::GET_NOMINALS,
        |inst| {
            require(inst, Interface::ModelExchange)?;
            inst.nominals(slice_mut(x, nx, "x_nominal[]")?)
        },
    )
}

/// The model's `Model::EVENT_INDICATORS` event indicators; `ni` must be that number.
pub unsafe fn get_event_indicators<M: Model>(
    c: fmi2Component,
    z: *mut fmi2Real,
    ni: usize,
) -> fmi2Status {
    call::<M>(c, "fmi2GetEventIndicators", masks::GET_STATES, |inst| {
        require(inst, Interface::ModelExchange)?;
        inst.event_indicators(slice_mut(z, ni, "eventIndicators[]")?)
    })
}

pub unsafe fn enter_event_mode<M: Model>(c: fmi2Component) -> fmi2Status {
    call::<M>(c, "fmi2EnterEventMode", masks::ENTER_EVENT_MODE, |inst| {
        inst.enter_mode(Mode::EventMode)
    })
}

pub unsafe fn new_discrete_states<M: Model>(
    c: fmi2Component,
    info: *mut fmi2EventInfo,
) -> fmi2Status {
    call::<M>(c, "fmi2NewDiscreteStates", masks::EVENT_MODE, |_| {
        if info.is_null() {
            refuse!("fmi2EventInfo* is NULL");
        }
        // No discrete states, no time events, nothing to iterate.
        *info = fmi2EventInfo {
            newDiscreteStatesNeeded: fmi2False,
            terminateSimulation: fmi2False,
            nominalsOfContinuousStatesChanged: fmi2False,
            valuesOfContinuousStatesChanged: fmi2False,
            nextEventTimeDefined: fmi2False,
            nextEventTime: 0.0,
        };
        Ok(Status::Ok)
    })
}

pub unsafe fn enter_continuous_time_mode<M: Model>(c: fmi2Component) -> fmi2Status {
    call::<M>(
        c,
        "fmi2EnterContinuousTimeMode",
        masks::EVENT_MODE,
        |inst| inst.enter_mode(Mode::ContinuousTimeMode),
    )
}

pub unsafe fn completed_integrator_step<M: Model>(
    c: fmi2Component,
    _no_set_prior: fmi2Boolean,
    enter_event_mode: *mut fmi2Boolean,
    terminate: *mut fmi2Boolean,
) -> fmi2Status {
    call::<M>(
        c,
        "fmi2CompletedIntegratorStep",
        masks::CONTINUOUS_TIME_MODE,
        |_| {
            if enter_event_mode.is_null() || terminate.is_null() {
                refuse!("enterEventMode* or terminateSimulation* is NULL");
            }
            *enter_event_mode = fmi2False;
            *terminate = fmi2False;
            Ok(Status::Ok)
        },
    )
}
