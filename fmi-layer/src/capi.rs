//! What the C functions of both editions share: the instance handle check, the call wrapper
//! (state mask, `catch_unwind`, logging), pointer arguments, and the FMU-state functions, whose
//! six C functions (fmi2GetFMUstate … fmi2DeSerializeFMUstate, fmi3GetFMUState …) behave alike.
//!
//! # Safety
//! All functions are `unsafe`: the caller (an FMI master) must pass pointers that are either
//! NULL or valid for the lengths given, as the FMI standards require. Invalid non-NULL pointers
//! cannot be detected.
#![allow(clippy::missing_safety_doc)]

use crate::fmu_state::{decode, encode, Snapshot, SNAPSHOT_MAGIC};
use crate::instance::{Instance, Interface, Mode, INSTANCE_MAGIC};
use crate::model::Model;
use crate::refuse;
use crate::status::{Failure, FmiResult, Status};
use std::ffi::{c_char, c_int, c_void, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::ptr;

/// An instance or FMU-state handle as both editions pass it (`fmi2Component`, `fmi3Instance`,
/// `fmi2FMUstate`, `fmi3FMUState`).
pub type Handle = *mut c_void;

/// The FMU-state functions are allowed in every state but Fatal, in both editions (the call
/// wrapper refuses Fatal before any mask is looked at).
const ANY_STATE: u32 = u32::MAX;

pub unsafe fn instance<'a, M: Model>(c: Handle) -> Option<&'a mut Instance<M>> {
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
pub unsafe fn call<M: Model>(
    c: Handle,
    function: &str,
    mask: u32,
    body: impl FnOnce(&mut Instance<M>) -> FmiResult,
) -> c_int {
    let Some(inst) = instance::<M>(c) else {
        return Status::Error.code();
    };
    let mode = inst.mode();
    if mode == Mode::Fatal || mode as u32 & mask == 0 {
        let status = if mode == Mode::Fatal {
            Status::Fatal
        } else {
            Status::Error
        };
        inst.logger.log(
            status,
            &format!(
                "{function}: illegal call in state {}",
                mode.name(inst.edition)
            ),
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

/// Refuses a call that belongs to another interface than the instance's.
pub fn require<M: Model>(inst: &Instance<M>, interface: Interface) -> FmiResult<()> {
    if inst.interface != interface {
        refuse!(
            "this is a {:?} function, but the instance was made for {:?}",
            interface,
            inst.interface
        );
    }
    Ok(())
}

pub unsafe fn slice<'a, T>(p: *const T, n: usize, what: &str) -> FmiResult<&'a [T]> {
    if n == 0 {
        Ok(&[])
    } else if p.is_null() {
        refuse!("{what} is NULL but its length is {n}")
    } else {
        Ok(std::slice::from_raw_parts(p, n))
    }
}

pub unsafe fn slice_mut<'a, T>(p: *mut T, n: usize, what: &str) -> FmiResult<&'a mut [T]> {
    if n == 0 {
        Ok(&mut [])
    } else if p.is_null() {
        refuse!("{what} is NULL but its length is {n}")
    } else {
        Ok(std::slice::from_raw_parts_mut(p, n))
    }
}

pub unsafe fn c_str<'a>(p: *const c_char, what: &str) -> Result<&'a str, String> {
    if p.is_null() {
        return Err(format!("{what} is NULL"));
    }
    CStr::from_ptr(p)
        .to_str()
        .map_err(|_| format!("{what} is not valid UTF-8"))
}

unsafe fn snapshot<'a, M: Model>(state: Handle) -> FmiResult<&'a mut Snapshot<M>> {
    if state.is_null() {
        refuse!("the FMU state is NULL");
    }
    if *(state as *const u64) != SNAPSHOT_MAGIC {
        refuse!("the FMU state was not made by this FMU (or was freed)");
    }
    Ok(&mut *(state as *mut Snapshot<M>))
}

/// Stores `core` in `*state`, reusing a state this FMU made before.
unsafe fn store<M: Model>(state: *mut Handle, core: crate::instance::Core<M>) -> FmiResult {
    if state.is_null() {
        refuse!("the FMU state pointer is NULL");
    }
    if (*state).is_null() {
        *state = Box::into_raw(Box::new(Snapshot {
            magic: SNAPSHOT_MAGIC,
            core,
        })) as Handle;
    } else {
        snapshot::<M>(*state)?.core = core;
    }
    Ok(Status::Ok)
}

pub unsafe fn get_fmu_state<M: Model>(c: Handle, function: &str, state: *mut Handle) -> c_int {
    call::<M>(c, function, ANY_STATE, |inst| {
        store(state, inst.core.clone())
    })
}

pub unsafe fn set_fmu_state<M: Model>(c: Handle, function: &str, state: Handle) -> c_int {
    call::<M>(c, function, ANY_STATE, |inst| {
        let snap = snapshot::<M>(state)?;
        inst.restore(&snap.core)
    })
}

pub unsafe fn free_fmu_state<M: Model>(c: Handle, function: &str, state: *mut Handle) -> c_int {
    call::<M>(c, function, ANY_STATE, |_| {
        if state.is_null() {
            refuse!("the FMU state pointer is NULL");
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
    c: Handle,
    function: &str,
    state: Handle,
    size: *mut usize,
) -> c_int {
    call::<M>(c, function, ANY_STATE, |inst| {
        if size.is_null() {
            refuse!("size is NULL");
        }
        *size = encode(&snapshot::<M>(state)?.core, inst.token())
            .map_err(Failure::error)?
            .len();
        Ok(Status::Ok)
    })
}

pub unsafe fn serialize_fmu_state<M: Model>(
    c: Handle,
    function: &str,
    state: Handle,
    bytes: *mut u8,
    size: usize,
) -> c_int {
    call::<M>(c, function, ANY_STATE, |inst| {
        let data = encode(&snapshot::<M>(state)?.core, inst.token()).map_err(Failure::error)?;
        if size < data.len() {
            refuse!(
                "the buffer holds {size} bytes but the state needs {}",
                data.len()
            );
        }
        let out = slice_mut(bytes, data.len(), "serializedState")?;
        out.copy_from_slice(&data);
        Ok(Status::Ok)
    })
}

pub unsafe fn deserialize_fmu_state<M: Model>(
    c: Handle,
    function: &str,
    bytes: *const u8,
    size: usize,
    state: *mut Handle,
) -> c_int {
    call::<M>(c, function, ANY_STATE, |inst| {
        let data = slice(bytes, size, "serializedState")?;
        let core = decode::<M>(data, inst.token()).map_err(Failure::error)?;
        if !inst.layout.fits(&core.values) {
            refuse!("the serialized FMU state does not fit this FMU's variables");
        }
        store(state, core)
    })
}

pub unsafe fn free_instance<M: Model>(c: Handle) {
    if instance::<M>(c).is_some() {
        let _ = catch_unwind(|| {
            let mut inst = Box::from_raw(c as *mut Instance<M>);
            inst.magic = 0;
            drop(inst);
        });
    }
}

pub unsafe fn set_debug_logging<M: Model>(
    c: Handle,
    function: &str,
    logging_on: bool,
    n: usize,
    categories: *const *const c_char,
) -> c_int {
    call::<M>(c, function, ANY_STATE, |inst| {
        let cats = slice(categories, n, "categories")?
            .iter()
            .map(|&p| c_str(p, "a category").map(str::to_string))
            .collect::<Result<Vec<_>, _>>()
            .map_err(Failure::error)?;
        inst.logger
            .configure(logging_on, &cats)
            .map_err(Failure::error)?;
        Ok(Status::Ok)
    })
}
