//! Packages target/fmu/SdreController.fmu from the shared object built beside this executable.
fn main() {
    fmi_layer::package::main::<fmu_controller::SdreControllerFmu>("libfmu_controller.so");
}
