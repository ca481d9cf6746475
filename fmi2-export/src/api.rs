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

use crate::ffi::*;
use crate::fmu_state::{decode, encode, Snapshot, SNAPSHOT_MAGIC};
use crate::instance::{masks, Instance, Interface, Mode, INSTANCE_MAGIC};
use crate::logger::Logger;
use crate::model::Model;
use crate::refuse;
use crate::resource::resource_dir;
use crate::status::{Failure, FmiResult, Status};
use crate::variables::Kind;
use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::ptr;

static VERSION: &CStr = c"2.0";
static TYPES_PLATFORM: &CStr = c"default";

pub fn get_version() -> *const c_char {
    VERSION.as_ptr()
}

pub fn get_types_platform() -> *const c_char {
    TYPES_PLATFORM.as_ptr()
}

unsafe fn instance<'a, M: Model>(c: fmi2Component) -> Option<&'a mut Instance<M>> {
    if c.is_null() || *(c as *const u64) != INSTANCE_MAGIC {
        return None;
    }
    Some(&mut *(c as *mut Instance<M>))
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Runs `body` on the instance if `function` is allowed in its state; logs any failure.
unsafe fn call<M: Model>(
    c: fmi2Component,
    function: &str,
    mask: u32,
    body: impl FnOnce(&mut Instance<M>) -> FmiResult,
) -> fmi2Status {
    let Some(inst) = instance::<M>(c) else {
        return Status::Error.code();
    };
    let mode = inst.mode();
    if mode as u32 & mask == 0 {
        let status = if mode == Mode::Fatal {
            Status::Fatal
        } else {
            Status::Error
        };
        inst.logger.log(
            status,
            &format!("{function}: illegal call in state {mode:?}"),
        );
        return status.code();
    }
    let inst_ptr: *mut Instance<M> = inst;
    match catch_unwind(AssertUnwindSafe(|| body(&mut *inst_ptr))) {
        Ok(Ok(status)) => status.code(),
        Ok(Err(Failure { status, message })) => {
            (*inst_ptr)
                .logger
                .log(status, &format!("{function}: {message}"));
            status.code()
        }
        Err(payload) => {
            let inst = &mut *inst_ptr;
            inst.core.mode = Mode::Fatal;
            inst.logger.log(
                Status::Fatal,
                &format!(
                    "{function}: internal error (panic: {}); the instance can only be freed",
                    panic_message(&*payload)
                ),
            );
            Status::Fatal.code()
        }
    }
}

unsafe fn slice<'a, T>(p: *const T, n: usize, what: &str) -> FmiResult<&'a [T]> {
    if n == 0 {
        Ok(&[])
    } else if p.is_null() {
        refuse!("{what} is NULL but its length is {n}")
    } else {
        Ok(std::slice::from_raw_parts(p, n))
    }
}

unsafe fn slice_mut<'a, T>(p: *mut T, n: usize, what: &str) -> FmiResult<&'a mut [T]> {
    if n == 0 {
        Ok(&mut [])
    } else if p.is_null() {
        refuse!("{what} is NULL but its length is {n}")
    } else {
        Ok(std::slice::from_raw_parts_mut(p, n))
    }
}

unsafe fn c_str<'a>(p: fmi2String, what: &str) -> Result<&'a str, String> {
    if p.is_null() {
        return Err(format!("{what} is NULL"));
    }
    CStr::from_ptr(p)
        .to_str()
        .map_err(|_| format!("{what} is not valid UTF-8"))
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
    if instance::<M>(c).is_some() {
        let _ = catch_unwind(|| {
            let mut inst = Box::from_raw(c as *mut Instance<M>);
            inst.magic = 0;
            drop(inst);
        });
    }
}

pub unsafe fn set_debug_logging<M: Model>(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    call::<M>(c, "fmi2SetDebugLogging", masks::ALL_BUT_FATAL, |inst| {
        let cats = slice(categories, n, "categories")?
            .iter()
            .map(|&p| c_str(p, "a category").map(str::to_string))
            .collect::<Result<Vec<_>, _>>()
            .map_err(Failure::error)?;
        inst.logger
            .configure(logging_on != 0, &cats)
            .map_err(Failure::error)?;
        Ok(Status::Ok)
    })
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
        inst.get(
            Kind::Real,
            slice(vr, n, "vr[]")?,
            slice_mut(value, n, "value[]")?,
            |x| x,
        )
    })
}

pub unsafe fn get_integer<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    call::<M>(c, "fmi2GetInteger", masks::GET, |inst| {
        inst.get(
            Kind::Integer,
            slice(vr, n, "vr[]")?,
            slice_mut(value, n, "value[]")?,
            |x| x as fmi2Integer,
        )
    })
}

pub unsafe fn get_boolean<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    call::<M>(c, "fmi2GetBoolean", masks::GET, |inst| {
        inst.get(
            Kind::Boolean,
            slice(vr, n, "vr[]")?,
            slice_mut(value, n, "value[]")?,
            |x| x as fmi2Boolean,
        )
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
        inst.set(
            Kind::Real,
            slice(vr, n, "vr[]")?,
            slice(value, n, "value[]")?,
        )
    })
}

pub unsafe fn set_integer<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    call::<M>(c, "fmi2SetInteger", masks::SET, |inst| {
        let v: Vec<f64> = slice(value, n, "value[]")?
            .iter()
            .map(|&x| x as f64)
            .collect();
        inst.set(Kind::Integer, slice(vr, n, "vr[]")?, &v)
    })
}

pub unsafe fn set_boolean<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    call::<M>(c, "fmi2SetBoolean", masks::SET, |inst| {
        let v: Vec<f64> = slice(value, n, "value[]")?
            .iter()
            .map(|&x| (x != 0) as u8 as f64)
            .collect();
        inst.set(Kind::Boolean, slice(vr, n, "vr[]")?, &v)
    })
}

pub unsafe fn set_string<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2String,
) -> fmi2Status {
    call::<M>(c, "fmi2SetString", masks::SET, |_| {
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

unsafe fn snapshot<'a, M: Model>(state: fmi2FMUstate) -> FmiResult<&'a mut Snapshot<M>> {
    if state.is_null() {
        refuse!("FMUstate is NULL");
    }
    if *(state as *const u64) != SNAPSHOT_MAGIC {
        refuse!("FMUstate was not made by this FMU (or was freed)");
    }
    Ok(&mut *(state as *mut Snapshot<M>))
}

/// Stores `core` in `*state`, reusing a state this FMU made before.
unsafe fn store<M: Model>(state: *mut fmi2FMUstate, core: crate::instance::Core<M>) -> FmiResult {
    if state.is_null() {
        refuse!("FMUstate* is NULL");
    }
    if (*state).is_null() {
        *state = Box::into_raw(Box::new(Snapshot {
            magic: SNAPSHOT_MAGIC,
            core,
        })) as fmi2FMUstate;
    } else {
        snapshot::<M>(*state)?.core = core;
    }
    Ok(Status::Ok)
}

pub unsafe fn get_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    call::<M>(c, "fmi2GetFMUstate", masks::ALL_BUT_FATAL, |inst| {
        store(state, inst.core.clone())
    })
}

pub unsafe fn set_fmu_state<M: Model>(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    call::<M>(c, "fmi2SetFMUstate", masks::ALL_BUT_FATAL, |inst| {
        let snap = snapshot::<M>(state)?;
        inst.restore(&snap.core)
    })
}

pub unsafe fn free_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    call::<M>(c, "fmi2FreeFMUstate", masks::ALL_BUT_FATAL, |_| {
        if state.is_null() {
            refuse!("FMUstate* is NULL");
        }
        if (*state).is_null() {
            return Ok(Status::Ok);
        }
        let snap = snapshot::<M>(*state)?;
        snap.magic = 0;
        drop(Box::from_raw(snap as *mut Snapshot<M>));
        *state = ptr::null_mut();
        Ok(Status::Ok)
    })
}

pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    call::<M>(
        c,
        "fmi2SerializedFMUstateSize",
        masks::ALL_BUT_FATAL,
        |_| {
            if size.is_null() {
                refuse!("size is NULL");
            }
            *size = encode(&snapshot::<M>(state)?.core)
                .map_err(Failure::error)?
                .len();
            Ok(Status::Ok)
        },
    )
}

pub unsafe fn serialize_fmu_state<M: Model>(
    c: fmi2Component,
    state: fmi2FMUstate,
    bytes: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    call::<M>(c, "fmi2SerializeFMUstate", masks::ALL_BUT_FATAL, |_| {
        let data = encode(&snapshot::<M>(state)?.core).map_err(Failure::error)?;
        if size < data.len() {
            refuse!(
                "the buffer holds {size} bytes but the state needs {}",
                data.len()
            );
        }
        let out = slice_mut(bytes as *mut u8, data.len(), "serializedState")?;
        out.copy_from_slice(&data);
        Ok(Status::Ok)
    })
}

pub unsafe fn deserialize_fmu_state<M: Model>(
    c: fmi2Component,
    bytes: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    call::<M>(c, "fmi2DeSerializeFMUstate", masks::ALL_BUT_FATAL, |inst| {
        let data = slice(bytes as *const u8, size, "serializedState")?;
        let core = decode::<M>(data).map_err(Failure::error)?;
        if !inst.layout.fits(&core.values) {
            refuse!("the serialized FMU state does not fit this FMU's variables");
        }
        store(state, core)
    })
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
    call::<M>(c, "fmi2GetStatus", masks::STATUS, |_| {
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
    call::<M>(c, "fmi2GetIntegerStatus", masks::STATUS, |_| {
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
    call::<M>(c, "fmi2GetBooleanStatus", masks::STATUS, |_| {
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
    call::<M>(c, "fmi2GetStringStatus", masks::STATUS, |_| {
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
// instantiation, so these are never in an allowed state for it.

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
        inst.derivatives(slice_mut(dx, nx, "derivatives[]")?)
    })
}

pub unsafe fn get_continuous_states<M: Model>(
    c: fmi2Component,
    x: *mut fmi2Real,
    nx: usize,
) -> fmi2Status {
    call::<M>(c, "fmi2GetContinuousStates", masks::GET_STATES, |inst| {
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
        |inst| inst.nominals(slice_mut(x, nx, "x_nominal[]")?),
    )
}

/// The model's `Model::EVENT_INDICATORS` event indicators; `ni` must be that number.
pub unsafe fn get_event_indicators<M: Model>(
    c: fmi2Component,
    z: *mut fmi2Real,
    ni: usize,
) -> fmi2Status {
    call::<M>(c, "fmi2GetEventIndicators", masks::GET_STATES, |inst| {
        if ni != M::EVENT_INDICATORS {
            refuse!(
                "ni = {ni}, but the model has {} event indicators",
                M::EVENT_INDICATORS
            );
        }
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
