//! Helpers for the FMU crates' own tests.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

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

/// The tests every FMU crate pins its interface with: the GUID must change with the variable
/// table (pin both, and give INFO.guid a new value when the fingerprint changes), and
/// modelDescription.xml must be generated without problems.
#[macro_export]
macro_rules! pin_interface {
    ($model:ty, $guid:expr, $fingerprint:expr) => {
        #[cfg(test)]
        mod pinned_interface {
            use super::*;

            #[test]
            fn guid_matches_the_variable_table() {
                let info = &<$model as $crate::Model>::INFO;
                assert_eq!(
                    (info.guid, $crate::variables::fingerprint(info.variables)),
                    ($guid, $fingerprint),
                    "the variable table changed: give INFO.guid a new value and pin both"
                );
            }

            #[test]
            fn model_description_is_generated_without_problems() {
                $crate::xml::model_description::<$model>().unwrap();
            }
        }
    };
}
