//! Packages target/fmu/ArmPlant.fmu from the shared object built beside this executable.
fn main() {
    fmi_layer::package::main::<fmu_plant::ArmPlant>("libfmu_plant.so");
}
