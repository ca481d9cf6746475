//! The regulator closing the loop on arm-model's plant without FMI (tests/support/mod.rs):
//! tracking, the gain policy against the gains of every point, and its state as an FMU state.

mod support;

use nalgebra::Vector3;
use sdre_control::regulator::{Measurement, Regulator};
use sdre_control::trajectory::Reference;

const H: f64 = 1e-3;
const STEPS: usize = 3000;

/// q at every point, the tracking error after the observer's start transient, the largest
/// current, and the gain updates after 20 ms and at the end.
fn run(tolerance: f64) -> (Vec<Vector3<f64>>, f64, f64, u32, u32) {
    let mut config = support::default_scenario();
    config.gain_tolerance = tolerance;
    let (mut q, mut tracking, mut current) = (Vec::new(), 0.0f64, 0.0f64);
    let (mut early, mut updates) = (0, 0);
    support::run(&config, H, STEPS, |p| {
        q.push(p.q);
        if p.t >= 0.5 {
            tracking = tracking.max((p.q - p.command.reference.q).amax());
        }
        current = current.max(p.current.amax());
        if (p.t - 0.02).abs() < H / 2.0 {
            early = p.command.gain_updates;
        }
        updates = p.command.gain_updates;
    });
    (q, tracking, current, early, updates)
}

#[test]
fn the_default_loop_tracks_within_the_current_limit() {
    let (q, tracking, current, _, _) = run(0.0);
    let goal = std::f64::consts::FRAC_PI_6;
    let i_peak = arm_model::params::MotorParams::default().i_peak;
    assert!(tracking < 2e-5, "tracking error {tracking:e} after 0.5 s");
    assert!((q[STEPS - 1] - Vector3::repeat(goal)).amax() < 1e-9);
    assert!(current <= i_peak * 1.001, "current {current} A");
}

#[test]
fn the_gain_policy_keeps_q_within_1e_9_rad_of_the_gains_of_every_point() {
    let (every, ..) = run(0.0);
    let (kept, _, _, early, updates) = run(sdre_control::regulator::defaults::GAIN_TOLERANCE);
    let deviation = every
        .iter()
        .zip(&kept)
        .map(|(a, b)| (a - b).amax())
        .fold(0.0, f64::max);
    assert!(deviation <= 1e-9, "max |q - q_every| = {deviation:e}");
    // Both gains at every point of the start transient (21 points to 20 ms), far fewer after.
    assert_eq!(early, 42);
    assert!(updates < (2 * STEPS / 4) as u32, "{updates} updates");
    // A looser tolerance keeps more and deviates more: the policy is what bounds it.
    let (loose, _, _, _, loose_updates) = run(1e-4);
    let loose_deviation = every
        .iter()
        .zip(&loose)
        .map(|(a, b)| (a - b).amax())
        .fold(0.0, f64::max);
    assert!(loose_updates < updates && loose_deviation > 10.0 * deviation);
}

#[test]
fn a_copied_state_continues_the_same_and_survives_serialization() {
    let config = support::default_scenario();
    let mut regulator = Regulator::new(&config, 0.0).unwrap();
    let measurement = |k: usize| Measurement {
        q: Vector3::repeat(1e-3 * k as f64),
        qd: Vector3::repeat(1e-2),
        current: Vector3::zeros(),
        reference: Reference {
            q: Vector3::zeros(),
            qd: Vector3::zeros(),
            qdd: Vector3::zeros(),
        },
    };
    for k in 0..50 {
        regulator.command(&measurement(k));
        regulator.advance(k as f64 * H, H).unwrap();
    }
    let bytes = postcard::to_stdvec(&regulator).unwrap();
    let mut restored: Regulator = postcard::from_bytes(&bytes).unwrap();
    let mut copy = regulator.clone();
    for k in 50..80 {
        let a = regulator.command(&measurement(k));
        // Reading a point twice changes nothing.
        assert_eq!(a, regulator.command(&measurement(k)));
        assert_eq!(a, copy.command(&measurement(k)));
        assert_eq!(a, restored.command(&measurement(k)));
        for r in [&mut regulator, &mut copy, &mut restored] {
            r.advance(k as f64 * H, H).unwrap();
        }
    }
}

#[test]
fn nonsense_is_refused_by_name() {
    let mut config = support::default_scenario();
    config.gain_tolerance = -1.0;
    let err = Regulator::new(&config, 0.0).unwrap_err();
    assert!(err.contains("gain_tolerance"), "{err}");
    let mut config = support::default_scenario();
    config.r_weight[1] = 0.0;
    assert!(Regulator::new(&config, 0.0).unwrap_err().contains("R[2]"));
}

#[test]
fn the_policy_updates_both_gains_in_the_start_transient_and_keeps_them_on_the_quintic() {
    // What the criterion bench's "must update" and "keeps" points rely on.
    let config = support::default_scenario();
    let mut updates = Vec::new();
    support::run(&config, H, 1002, |p| updates.push(p.command.gain_updates));
    assert_eq!(updates[6] - updates[5], 2, "both gains at 6 ms");
    assert_eq!(updates[1001] - updates[1000], 0, "both kept at 1 s");
}

#[test]
fn the_residual_measure_also_bounds_the_deviation_from_the_gains_of_every_point() {
    use sdre_control::gain_policy::GainMeasure;
    // Every state measured and no observer: the controller's gain is the only one kept.
    let mut config = support::default_scenario();
    (config.use_observer, config.measured) = (false, [true; 6]);
    let angles = |measure, tolerance| {
        let config = sdre_control::regulator::Config {
            gain_measure: measure,
            gain_tolerance: tolerance,
            ..config
        };
        let (mut q, mut updates) = (Vec::new(), 0);
        support::run(&config, H, STEPS, |p| {
            q.push(p.q);
            updates = p.command.gain_updates;
        });
        (q, updates)
    };
    let (every, all) = angles(GainMeasure::Drift, 0.0);
    assert_eq!(all, STEPS as u32);
    let deviation = |q: &[Vector3<f64>]| {
        q.iter()
            .zip(&every)
            .map(|(a, b)| (a - b).amax())
            .fold(0.0, f64::max)
    };
    let (tight, tight_updates) = angles(GainMeasure::Residual, 1e-8);
    let (loose, loose_updates) = angles(GainMeasure::Residual, 1e-5);
    assert!(deviation(&tight) < 1e-11, "{:e}", deviation(&tight));
    assert!(loose_updates < tight_updates && tight_updates < all);
    assert!(deviation(&tight) < deviation(&loose) && deviation(&loose) < 1e-8);
}
