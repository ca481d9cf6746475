//! The communication-point hot path — set the inputs, read the outputs, fmi2DoStep — through the
//! FMI layer's C functions allocates nothing: a counting global allocator must see zero
//! allocations over 500 steps in each actuator mode, through either edition's functions.

use fmi_layer::fmi2::api;
use fmi_layer::instance::Edition;
use fmi_layer::testing::{count_step_allocations, initialized_instance, CountingAllocator};
use fmi_layer::variables::array_vr;
use fmu_plant::variables::{ACTUATOR_MODE, Q, QD_MEAS, Q_MEAS, TAU, V};
use fmu_plant::ArmPlant;

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn stepping_allocates_nothing() {
    for mode in [0, 1] {
        unsafe {
            let c = initialized_instance::<ArmPlant>(Edition::Fmi2, &[(ACTUATOR_MODE, mode)]);
            let command = if mode == 0 { V } else { TAU };
            let inputs = [command.vr, command.vr + 1, command.vr + 2];
            let outputs = [Q.vr, Q.vr + 1, Q.vr + 2, Q_MEAS.vr, QD_MEAS.vr + 2];
            let (allocated, y) = count_step_allocations::<ArmPlant, 3, 5>(
                c,
                Edition::Fmi2,
                &inputs,
                &outputs,
                1e-3,
                500,
                |t| [2.0 * t.sin(), -1.0, 0.5],
            );
            api::free_instance::<ArmPlant>(c);
            assert_eq!(
                allocated, 0,
                "mode {mode}: {allocated} allocations in 500 steps"
            );
            assert!(y[0] != 0.0);
        }
    }
}

#[test]
fn stepping_allocates_nothing_through_fmi3() {
    for mode in [0, 1] {
        unsafe {
            let c = initialized_instance::<ArmPlant>(Edition::Fmi3, &[(ACTUATOR_MODE, mode)]);
            let command = if mode == 0 { V } else { TAU };
            // Arrays: one reference each; q and qd_meas are six values.
            let outputs = [array_vr(Q), array_vr(QD_MEAS)];
            let (allocated, y) = count_step_allocations::<ArmPlant, 3, 6>(
                c,
                Edition::Fmi3,
                &[array_vr(command)],
                &outputs,
                1e-3,
                500,
                |t| [2.0 * t.sin(), -1.0, 0.5],
            );
            api::free_instance::<ArmPlant>(c);
            assert_eq!(allocated, 0, "mode {mode}: {allocated} allocations");
            assert!(y[0] != 0.0 && y[5] != 0.0);
        }
    }
}
