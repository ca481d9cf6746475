//! One SdreController communication step through the FMI layer (set the measurements, read
//! the command — which runs the controller and observer gain updates — and fmi2DoStep), in
//! motor mode with the observer (the default scenario), with the sampled design (the default)
//! and the continuous one, and their parts: one controller gain update, one observer gain
//! update (each in both designs), the continuous observer's sampled gain.
//!
//! `cargo bench -p fmu-controller`

use arm_model::arm::ArmDynamics;
use arm_model::params::PlantParams;
use arm_model::Vector3;
use criterion::{criterion_group, criterion_main, Criterion};
use fmi_layer::instance::{Instance, Interface};
use fmi_layer::logger::Logger;
use fmi_layer::Kind;
use fmu_controller::variables::{DESIGN, GAIN_TOLERANCE, QD_MEAS, Q_MEAS, V};
use fmu_controller::SdreControllerFmu;
use sdre_control::controller::{Design, GainState, SdreController};
use sdre_control::observer::{sampled_gain, Drive, ObserverGain, SdreObserver};
use sdre_control::sampled::{exponential, tracking_error_pair};
use sdre_control::sdc::{split, Vector6};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let p = PlantParams::default();
    let dynamics = ArmDynamics::with_motors(&p.arm, &p.motors);
    let observer = SdreObserver::new(
        dynamics,
        Drive::Motors(p.motors),
        [true, false, true, false, true, false],
        [1.0, 1e4, 1.0, 1e4, 1.0, 1e4],
        [1e-4; 6],
    );
    let x = Vector6::new(0.3, 0.2, 0.25, 0.1, 0.2, 0.05);
    let x_next = x + Vector6::repeat(2e-4);
    for (design, label) in [
        (Design::Continuous, "continuous"),
        (Design::Sampled, "sampled"),
    ] {
        let controller = SdreController::new(
            dynamics,
            [2000.0, 1.0, 315.0, 1.0, 215.0, 1.0],
            [0.05; 3],
            design,
            Some(&p.motors),
        );
        let mut gains = GainState::default();
        controller.update_gain(&x, &mut gains, 1e-3).unwrap();
        c.bench_function(
            &format!("controller gain update (warm, motor mode, {label})"),
            |b| {
                b.iter(|| {
                    let mut g = gains;
                    controller.update_gain(black_box(&x_next), &mut g, 1e-3)
                })
            },
        );
    }
    let mut obs = ObserverGain::default();
    observer.update_gain(&x, &mut obs).unwrap();
    observer.update_gain_sampled(&x, &mut obs, 1e-3).unwrap();
    c.bench_function(
        "observer gain update (warm, positions only, continuous)",
        |b| {
            b.iter(|| {
                let mut g = obs;
                observer.update_gain(black_box(&x_next), &mut g)
            })
        },
    );
    c.bench_function(
        "observer gain update (warm, positions only, sampled)",
        |b| {
            b.iter(|| {
                let mut g = obs;
                observer.update_gain_sampled(black_box(&x_next), &mut g, 1e-3)
            })
        },
    );
    let a = observer.sdc(&x).unwrap();
    c.bench_function("observer pair: e^(A h), 6x6, 1 ms", |b| {
        b.iter(|| exponential(black_box(&a), 1e-3))
    });
    let (q, qd) = split(&x);
    let emf = Vector3::from_fn(|k, _| p.motors[k].back_emf_damping());
    c.bench_function("controller pair: hold integrals (A_d, B_d), 1 ms", |b| {
        b.iter(|| tracking_error_pair(&dynamics, Some(&emf), black_box(&q), &qd, 1e-3))
    });
    let mut continuous = ObserverGain::default();
    observer.update_gain(&x, &mut continuous).unwrap();
    let l = continuous.gain.unwrap();
    c.bench_function("observer sampled gain Phi(hLC) L", |b| {
        b.iter(|| sampled_gain(black_box(&l), 1e-3))
    });

    for (design, label) in [(1, "continuous"), (0, "sampled")] {
        step(c, design, label);
    }
}

/// The FMU's communication step with `design`, both gains updated at every point.
fn step(c: &mut Criterion, design: i32, label: &str) {
    let mut inst = Instance::<SdreControllerFmu>::new(
        Logger::new(None, std::ptr::null_mut(), "bench", false),
        None,
        Interface::CoSimulation,
    );
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.set_values(Kind::Integer, &[DESIGN.vr], &[f64::from(design)])
        .unwrap();
    // Both gains at every point (the step's cost with its updates; the gain policy's points
    // are timed in sdre-control's rust_loop bench).
    inst.set_values(Kind::Real, &[GAIN_TOLERANCE.vr], &[0.0])
        .unwrap();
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
    c.bench_function(
        &format!("SdreController step with both gain updates (1 ms, motor, observer, {label})"),
        |b| {
            b.iter(|| {
                // A smooth motion, as along a trajectory (the warm starts see nearby states).
                let (s, w) = (0.25 * (1.0 - (2.0 * t).cos()), 0.5 * (2.0 * t).sin());
                inst.set_values(Kind::Real, &meas, &[s, s, s, w, w, w])
                    .unwrap();
                inst.get_values(Kind::Real, &cmd, &mut u).unwrap();
                inst.do_step(t, 1e-3).unwrap();
                t += 1e-3;
            })
        },
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
