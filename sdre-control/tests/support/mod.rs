//! The closed loop without FMI: arm-model's plant (the ArmPlant FMU's physics and its default
//! integrator, docs/model.md §15, at rel_tol 1e-9) driven by the regulator, as a master in
//! docs/interface.md's order would run the two FMUs. Shared by the regulator's tests, its
//! criterion bench and the gain policy's measurement (examples/gain_policy.rs).

#![allow(dead_code)]

use arm_model::armature::PlantIntegrator;
use arm_model::ode::Tolerance;
use arm_model::params::PlantParams;
use arm_model::plant::{self, Actuation, Plant, PlantState};
use nalgebra::Vector3;
use sdre_control::regulator::{Command, Config, Measurement, ReferenceSource, Regulator};
use sdre_control::trajectory::{Quintic, Reference};

/// scenarios/default.toml: the motors, the observer from the thesis's wrong estimate (6.18),
/// a 2 s quintic from rest at 0 to π/6 on every joint, 1 ms steps.
pub fn default_scenario() -> Config {
    let goal = [std::f64::consts::FRAC_PI_6; 3];
    let reference = ReferenceSource::Quintic(Quintic::rest_to_rest(0.0, 2.0, [0.0; 3], goal));
    let mut config = Config::new(PlantParams::default(), reference);
    config.x_hat0 = [0.1, 0.05, 0.1, 0.05, 0.1, 0.05];
    config
}

/// One point of a run.
pub struct Point {
    pub t: f64,
    pub q: Vector3<f64>,
    pub qd: Vector3<f64>,
    pub current: Vector3<f64>,
    pub command: Command,
}

/// Runs `config` against the nominal plant (in its drive mode, ArmPlant's default integrator)
/// for `steps` steps of `h`, calling `record` at every point.
pub fn run(config: &Config, h: f64, steps: usize, record: impl FnMut(&Point)) {
    run_with(config, PlantIntegrator::split(), h, steps, record)
}

/// [`run`] with the plant's `integrator` given.
pub fn run_with(
    config: &Config,
    mut integrator: PlantIntegrator,
    h: f64,
    steps: usize,
    mut record: impl FnMut(&Point),
) {
    let actuation = if config.drive_motors {
        Actuation::Motors
    } else {
        Actuation::Torques
    };
    let plant = Plant::new(config.plant, actuation).expect("valid parameters");
    let tolerance = Tolerance {
        rel: 1e-9,
        abs: 1e-9,
        max_steps: 1_000_000,
    };
    let mut regulator = Regulator::new(config, 0.0).expect("valid configuration");
    let mut x: PlantState = plant::initial_state(&Vector3::zeros(), &Vector3::zeros());
    let zero = Vector3::zeros();
    // As the ArmPlant FMU keeps it (arm-model's KnownRate).
    let mut known = None;
    for k in 0..steps {
        let t = k as f64 * h;
        let measurement = Measurement {
            q: plant::theta(&x),
            qd: plant::omega(&x),
            current: plant::current(&x),
            reference: Reference {
                q: zero,
                qd: zero,
                qdd: zero,
            },
        };
        let command = regulator.command(&measurement);
        record(&Point {
            t,
            q: plant::theta(&x),
            qd: plant::omega(&x),
            current: plant::current(&x),
            command,
        });
        let u = if config.drive_motors {
            command.volts
        } else {
            command.tau
        };
        integrator
            .integrate(&plant, &u, t, &mut x, t + h, &tolerance, &mut known)
            .expect("the plant integrates");
        regulator.advance(t, h).expect("the regulator advances");
    }
}
