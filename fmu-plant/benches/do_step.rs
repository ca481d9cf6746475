//! One 1 ms ArmPlant communication step through the FMI layer's instance (everything but the
//! C shim), in motor and torque mode, against one evaluation of the plant's right-hand side
//! measured in the same run (the ratio is about the number of evaluations a step needs). Motor
//! mode runs with each `integrator` (docs/model.md §15): 0, the transient-split default, and 1,
//! plain Dormand–Prince.
//!
//! `cargo bench -p fmu-plant`

use arm_model::params::PlantParams;
use arm_model::plant::{initial_state, Actuation, Plant};
use arm_model::Vector3;
use criterion::{criterion_group, criterion_main, Criterion};
use fmi_layer::instance::{Instance, Interface};
use fmi_layer::logger::Logger;
use fmi_layer::Kind;
use fmu_plant::variables::{ACTUATOR_MODE, INTEGRATOR, Q0, TAU, V};
use fmu_plant::ArmPlant;
use std::hint::black_box;

fn stepping_instance(mode: i32, integrator: i32) -> Instance<ArmPlant> {
    let mut inst = Instance::<ArmPlant>::new(
        Logger::new(None, std::ptr::null_mut(), "bench", false),
        None,
        Interface::CoSimulation,
    );
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.set_values(
        Kind::Integer,
        &[ACTUATOR_MODE.vr, INTEGRATOR.vr],
        &[mode as f64, integrator as f64],
    )
    .unwrap();
    inst.set_values(Kind::Real, &[Q0.vr, Q0.vr + 2], &[0.4, 0.5])
        .unwrap();
    inst.enter_initialization().unwrap();
    inst.exit_initialization().unwrap();
    inst
}

fn bench(c: &mut Criterion) {
    let plant = Plant::new(PlantParams::default(), Actuation::Motors).unwrap();
    let x = initial_state(&Vector3::new(0.4, 0.0, 0.5), &Vector3::new(0.1, -0.2, 0.3));
    let v = Vector3::new(3.0, -2.0, 1.0);
    c.bench_function("baseline: plant derivative (motor mode)", |b| {
        b.iter(|| black_box(&plant).derivative(black_box(&x), black_box(&v)))
    });
    // Each mode is driven through its own input (in torque mode V is ignored: the arm would
    // swing freely, and the cost of a step would depend on how long the benchmark had run).
    for (label, mode, integrator, input, amplitude) in [
        ("motor mode", 0, 0, V.vr, 2.0),
        (
            "motor mode, integrator = 1: Dormand-Prince",
            0,
            1,
            V.vr,
            2.0,
        ),
        ("torque mode", 1, 0, TAU.vr, 0.5),
    ] {
        let mut inst = stepping_instance(mode, integrator);
        let mut t = 0.0;
        let h = 1e-3;
        c.bench_function(&format!("ArmPlant doStep 1 ms ({label})"), |b| {
            b.iter(|| {
                // A slowly varying command keeps the arm moving.
                let u = amplitude * (t * 3.0f64).sin();
                inst.set_values(
                    Kind::Real,
                    &[input, input + 1, input + 2],
                    &[u, -u, 0.5 * u],
                )
                .unwrap();
                inst.do_step(t, h).unwrap();
                t += h;
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
