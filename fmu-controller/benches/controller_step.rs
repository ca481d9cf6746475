//! One SdreController communication step through the FMI layer (set the measurements, read
//! the command — which runs the controller and observer gain updates — and fmi2DoStep), in
//! motor mode with the observer (the default scenario), and its parts: one controller gain
//! update, one observer gain update, the observer's sampled gain. Baseline in the same run: one
//! warm Riccati solve on the same state.
//!
//! `cargo bench -p fmu-controller`

use arm_model::arm::ArmDynamics;
use arm_model::params::PlantParams;
use criterion::{criterion_group, criterion_main, Criterion};
use fmi2_export::instance::{Instance, Interface};
use fmi2_export::logger::Logger;
use fmi2_export::Kind;
use fmu_controller::variables::{QD_MEAS, Q_MEAS, V};
use fmu_controller::SdreControllerFmu;
use sdre_control::controller::{GainState, SdreController};
use sdre_control::observer::{sampled_gain, Drive, ObserverGain, SdreObserver};
use sdre_control::sdc::Vector6;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let p = PlantParams::default();
    let dynamics = ArmDynamics::with_motors(&p.arm, &p.motors);
    let controller =
        SdreController::new(dynamics, [2000.0, 1.0, 315.0, 1.0, 215.0, 1.0], [0.05; 3]);
    let observer = SdreObserver::new(
        dynamics,
        Drive::Motors(p.motors),
        [true, false, true, false, true, false],
        [1.0, 1e4, 1.0, 1e4, 1.0, 1e4],
        [1e-4; 6],
    );
    let x = Vector6::new(0.3, 0.2, 0.25, 0.1, 0.2, 0.05);
    let x_next = x + Vector6::repeat(2e-4);
    let mut gains = GainState::default();
    controller.update_gain(&x, &mut gains).unwrap();
    let mut obs = ObserverGain::default();
    observer.update_gain(&x, &mut obs).unwrap();
    c.bench_function("controller gain update (warm, motor mode)", |b| {
        b.iter(|| {
            let mut g = gains;
            controller.update_gain(black_box(&x_next), &mut g)
        })
    });
    c.bench_function("observer gain update (warm, positions only)", |b| {
        b.iter(|| {
            let mut g = obs;
            observer.update_gain(black_box(&x_next), &mut g)
        })
    });
    let l = obs.gain.unwrap();
    c.bench_function("observer sampled gain Phi(hLC) L", |b| {
        b.iter(|| sampled_gain(black_box(&l), 1e-3))
    });

    let mut inst = Instance::<SdreControllerFmu>::new(
        Logger::new(None, std::ptr::null_mut(), "bench", false),
        None,
        Interface::CoSimulation,
    );
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization().unwrap();
    inst.exit_initialization().unwrap();
    let meas = [
        Q_MEAS.vr,
        Q_MEAS.vr + 1,
        Q_MEAS.vr + 2,
        QD_MEAS.vr,
        QD_MEAS.vr + 1,
        QD_MEAS.vr + 2,
    ];
    let cmd = [V.vr, V.vr + 1, V.vr + 2];
    let mut u = [0.0; 3];
    let mut t = 0.0f64;
    c.bench_function("SdreController step (1 ms, motor, observer)", |b| {
        b.iter(|| {
            // A smooth motion, as along a trajectory (the warm starts see nearby states).
            let (s, w) = (0.25 * (1.0 - (2.0 * t).cos()), 0.5 * (2.0 * t).sin());
            inst.set(Kind::Real, &meas, &[s, s, s, w, w, w]).unwrap();
            inst.get(Kind::Real, &cmd, &mut u, |v| v).unwrap();
            inst.do_step(t, 1e-3).unwrap();
            t += 1e-3;
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
