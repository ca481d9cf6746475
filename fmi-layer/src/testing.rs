//! Helpers for the FMU crates' own tests.

use crate::fmi2::api;
use crate::fmi2::ffi::fmi2Component;
use crate::instance::{Instance, Interface};
use crate::logger::Logger;
use crate::{Model, Var};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// A Co-Simulation instance of `M` through the layer's C functions, without a logger, with the
/// given Integer parameters set and initialized at t = 0. Free it with `api::free_instance`.
///
/// # Safety
/// The returned pointer is an FMI component; use it only with `api` functions for `M`.
pub unsafe fn initialized_instance<M: Model>(integers: &[(Var, i32)]) -> fmi2Component {
    let logger = Logger::new(None, std::ptr::null_mut(), "test", false);
    let c = Box::into_raw(Box::new(Instance::<M>::new(
        logger,
        None,
        Interface::CoSimulation,
    ))) as fmi2Component;
    assert_eq!(api::setup_experiment::<M>(c, 0, 0.0, 0.0, 0, 0.0), 0);
    for (var, value) in integers {
        assert_eq!(api::set_integer::<M>(c, &var.vr, 1, value), 0);
    }
    assert_eq!(api::enter_initialization_mode::<M>(c), 0);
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

/// The communication-point hot path, `steps` times on the initialized instance `c`: set
/// `inputs` to `input(t)`, read `outputs`, fmi2DoStep(t, h), each through the C functions and
/// each asserted to return fmi2OK. Returns the allocations made (see [`allocations_during`]) and
/// the last outputs read.
///
/// # Safety
/// `c` must be a live instance of `M` in Step Mode (e.g. from [`initialized_instance`]).
pub unsafe fn count_step_allocations<M: Model, const I: usize, const O: usize>(
    c: fmi2Component,
    inputs: [u32; I],
    outputs: [u32; O],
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
            assert_eq!(api::set_real::<M>(c, inputs.as_ptr(), I, u.as_ptr()), 0);
            assert_eq!(
                api::get_real::<M>(c, outputs.as_ptr(), O, y.as_mut_ptr()),
                0
            );
            assert_eq!(api::do_step::<M>(c, t, h, 1), 0, "step {k}");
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
