//! The communication-point hot path of the controller — set the measurements, read the command
//! (which runs both SDRE gain updates: two Riccati solves, the rank tests, the observer's sampled
//! gain), fmi2DoStep (the observer's integration) — allocates nothing: a counting global
//! allocator must see zero allocations over 500 steps in each output mode and design, through
//! either edition's functions.

use fmi_layer::fmi2::api;
use fmi_layer::instance::Edition;
use fmi_layer::testing::{count_step_allocations, initialized_instance, CountingAllocator};
use fmi_layer::variables::array_vr;
use fmu_controller::variables::{DESIGN, OUTPUT_MODE, QD_MEAS, Q_HAT, Q_MEAS, TAU, V};
use fmu_controller::SdreControllerFmu as Ctrl;

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn stepping_allocates_nothing() {
    // The sampled design (0) at its default sample_time, 1 ms, in both modes; the continuous
    // design (1) where it is stable: torque mode needs the 0.1 ms step (docs/model.md 7).
    for (mode, design, h) in [(0, 0, 1e-3), (1, 0, 1e-3), (0, 1, 1e-3), (1, 1, 1e-4)] {
        unsafe {
            let params = [(OUTPUT_MODE, mode), (DESIGN, design)];
            let c = initialized_instance::<Ctrl>(Edition::Fmi2, &params);
            let command = if mode == 0 { V } else { TAU };
            let inputs = [Q_MEAS.vr, Q_MEAS.vr + 1, QD_MEAS.vr + 2];
            let outputs = [
                command.vr,
                command.vr + 1,
                command.vr + 2,
                Q_HAT.vr,
                Q_HAT.vr + 2,
            ];
            let (allocated, y) = count_step_allocations::<Ctrl, 3, 5>(
                c,
                Edition::Fmi2,
                &inputs,
                &outputs,
                h,
                500,
                |t| [0.01 * t, 0.005 * t, 0.0],
            );
            api::free_instance::<Ctrl>(c);
            assert_eq!(
                allocated, 0,
                "mode {mode}, design {design}: {allocated} allocations in 500 steps"
            );
            assert!(y[0] != 0.0);
        }
    }
}

#[test]
fn stepping_allocates_nothing_through_fmi3() {
    for (mode, design, h) in [(0, 0, 1e-3), (1, 0, 1e-3)] {
        unsafe {
            let params = [(OUTPUT_MODE, mode), (DESIGN, design)];
            let c = initialized_instance::<Ctrl>(Edition::Fmi3, &params);
            let command = if mode == 0 { V } else { TAU };
            // Arrays: q_meas is three values; the command and q_hat six.
            let outputs = [array_vr(command), array_vr(Q_HAT)];
            let (allocated, y) = count_step_allocations::<Ctrl, 3, 6>(
                c,
                Edition::Fmi3,
                &[array_vr(Q_MEAS)],
                &outputs,
                h,
                500,
                |t| [0.01 * t, 0.005 * t, 0.0],
            );
            api::free_instance::<Ctrl>(c);
            assert_eq!(allocated, 0, "mode {mode}: {allocated} allocations");
            assert!(y[0] != 0.0);
        }
    }
}
