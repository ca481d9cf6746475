//! Helpers for the FMU crates' own tests.

use crate::fmi2::api;
use crate::fmi2::ffi::fmi2Component;
use crate::fmi3::api as api3;
use crate::instance::{Edition, Instance, Interface};
use crate::logger::Logger;
use crate::model::{DefaultExperiment, ModelInfo};
use crate::{Kind, Model, Var, VarDef};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// The ModelInfo of a test model called `name` with the variable table `variables` (GUID and
/// token from the name, a 1 s default experiment of 0.1 s steps).
pub const fn test_model_info(
    name: &'static str,
    guid: &'static str,
    instantiation_token: &'static str,
    variables: &'static [VarDef],
) -> ModelInfo {
    ModelInfo {
        model_name: name,
        model_identifier: name,
        guid,
        instantiation_token,
        state_version: 1,
        description: "test model",
        version: "0",
        author: "tests",
        default_experiment: DefaultExperiment {
            start_time: 0.0,
            stop_time: 1.0,
            step_size: 0.1,
        },
        documentation: "",
        variables,
    }
}

/// A Co-Simulation instance of `M` (FMI 3.0: without Event Mode) through the layer's C
/// functions of `edition`, without a logger, with the given Integer parameters set and
/// initialized at t = 0. Free it with `api::free_instance`.
///
/// # Safety
/// The returned pointer is an FMI instance; use it only with the layer's functions for `M`.
pub unsafe fn initialized_instance<M: Model>(
    edition: Edition,
    integers: &[(Var, i32)],
) -> fmi2Component {
    let logger = Logger::new(None, std::ptr::null_mut(), "test", false);
    let mut instance = Instance::<M>::new(logger, None, Interface::CoSimulation);
    instance.edition = edition;
    let c = Box::into_raw(Box::new(instance)) as fmi2Component;
    match edition {
        Edition::Fmi2 => {
            assert_eq!(api::setup_experiment::<M>(c, 0, 0.0, 0.0, 0, 0.0), 0);
            for (var, value) in integers {
                assert_eq!(api::set_integer::<M>(c, &var.vr, 1, value), 0);
            }
            assert_eq!(api::enter_initialization_mode::<M>(c), 0);
        }
        Edition::Fmi3 => {
            for (var, value) in integers {
                let vr = crate::variables::array_vr(*var);
                let set = api3::set::<M, i32>;
                assert_eq!(
                    set(
                        c,
                        "fmi3SetInt32",
                        Kind::Integer,
                        &vr,
                        1,
                        value,
                        1,
                        f64::from
                    ),
                    0
                );
            }
            let enter = api3::enter_initialization_mode::<M>(c, false, 0.0, 0.0, false, 0.0);
            assert_eq!(enter, 0);
        }
    }
    assert_eq!(api::exit_initialization_mode::<M>(c), 0);
    c
}

/// A global allocator that counts the allocations of each thread (the test harness allocates
/// on its own threads). Declare it in a test binary:
/// `#[global_allocator] static A: CountingAllocator = CountingAllocator;`
pub struct CountingAllocator;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
        System.alloc(layout)
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
}

/// How many allocations the current thread made while `f` ran (with [`CountingAllocator`]
/// installed; always 0 otherwise).
pub fn allocations_during(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.with(Cell::get);
    f();
    ALLOCATIONS.with(Cell::get) - before
}

/// The communication-point hot path, `steps` times on the initialized instance `c` of
/// `edition`: set the `I` values of `inputs` to `input(t)`, read the `O` values of `outputs`,
/// fmi2DoStep or fmi3DoStep(t, h), each through the C functions and each asserted to return OK
/// (FMI 3.0 references are arrays: fewer references than values). Returns the allocations made
/// (see [`allocations_during`]) and the last outputs read.
///
/// # Safety
/// `c` must be a live instance of `M` in Step Mode (e.g. from [`initialized_instance`]).
pub unsafe fn count_step_allocations<M: Model, const I: usize, const O: usize>(
    c: fmi2Component,
    edition: Edition,
    inputs: &[u32],
    outputs: &[u32],
    h: f64,
    steps: usize,
    input: impl Fn(f64) -> [f64; I],
) -> (usize, [f64; O]) {
    // The counter is live (a [`CountingAllocator`] is installed): one allocation is seen as one.
    assert_eq!(
        allocations_during(|| drop(std::hint::black_box(vec![1u8]))),
        1,
        "install CountingAllocator as the test binary's #[global_allocator]"
    );
    let mut y = [0.0; O];
    let allocated = allocations_during(|| {
        for k in 0..steps {
            let t = k as f64 * h;
            let u = input(t);
            let (ni, no) = (inputs.len(), outputs.len());
            let (i, o) = (inputs.as_ptr(), outputs.as_ptr());
            match edition {
                Edition::Fmi2 => {
                    assert_eq!(api::set_real::<M>(c, i, ni, u.as_ptr()), 0);
                    assert_eq!(api::get_real::<M>(c, o, no, y.as_mut_ptr()), 0);
                    assert_eq!(api::do_step::<M>(c, t, h, 1), 0, "step {k}");
                }
                Edition::Fmi3 => {
                    let (set, get) = (api3::set::<M, f64>, api3::get::<M, f64>);
                    let real = |x| x;
                    assert_eq!(set(c, "set", Kind::Real, i, ni, u.as_ptr(), I, real), 0);
                    assert_eq!(get(c, "get", Kind::Real, o, no, y.as_mut_ptr(), O, real), 0);
                    let (mut event, mut stop, mut early, mut last) = (false, false, false, 0.0);
                    let step = api3::do_step::<M>(
                        c, t, h, true, &mut event, &mut stop, &mut early, &mut last,
                    );
                    assert_eq!(step, 0, "step {k}");
                }
            }
        }
    });
    (allocated, y)
}

/// The tests every FMU crate pins its interface with: the GUID is the one derived from the
/// variable table, the model identifier and the state version (so a change of the interface
/// cannot ship under the old GUID), and modelDescription.xml is generated without problems.
#[macro_export]
macro_rules! pin_interface {
    ($model:ty) => {
        #[cfg(test)]
        mod pinned_interface {
            use super::*;

            #[test]
            fn guid_is_derived_from_the_variable_table() {
                let info = &<$model as $crate::Model>::INFO;
                let derived = $crate::variables::guid_bytes(
                    info.model_identifier,
                    info.variables,
                    info.state_version,
                );
                assert_eq!(
                    info.guid.as_bytes(),
                    &derived[..],
                    "INFO.guid must be fmi_layer::guid!(model_identifier, TABLE, state_version)"
                );
            }

            #[test]
            fn instantiation_token_is_derived_and_differs_from_the_guid() {
                let info = &<$model as $crate::Model>::INFO;
                let derived = $crate::variables::instantiation_token_bytes(
                    info.model_identifier,
                    info.variables,
                    info.state_version,
                );
                assert_eq!(
                    info.instantiation_token.as_bytes(),
                    &derived[..],
                    "INFO.instantiation_token must be \
                     fmi_layer::instantiation_token!(model_identifier, TABLE, state_version)"
                );
                assert_ne!(info.instantiation_token, info.guid);
            }

            #[test]
            fn model_description_is_generated_without_problems() {
                $crate::fmi2::xml::model_description::<$model>().unwrap();
                $crate::fmi3::xml::model_description::<$model>().unwrap();
            }
        }
    };
}
