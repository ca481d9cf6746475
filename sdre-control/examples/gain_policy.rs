//! The gain policy's measurement (docs/model.md §16): the default scenario's loop without FMI
//! at several `gain_tolerance`s, against the gains recomputed at every point; and the two
//! measures of the controller's kept gain (the drift, the default, and the Riccati residual)
//! compared on the same scenario with every state measured and no observer, where the
//! controller's gain is the only one the policy keeps.
//!
//! `cargo run --release -p sdre-control --example gain_policy`

#[path = "../tests/support/mod.rs"]
mod support;

use sdre_control::gain_policy::GainMeasure;
use sdre_control::regulator::Config;
use std::time::Instant;

const STEP: f64 = 1e-3;
const STEPS: usize = 3000;

/// One run: its loop time (the fastest of three: a shared machine), the angles at every point,
/// the gain updates made and the largest tracking error.
fn run(config: &Config) -> (f64, Vec<nalgebra::Vector3<f64>>, u32, f64) {
    let mut q = Vec::with_capacity(STEPS);
    let (mut updates, mut tracking, mut time) = (0, 0.0_f64, f64::INFINITY);
    for _ in 0..3 {
        q.clear();
        let start = Instant::now();
        support::run(config, STEP, STEPS, |p| {
            q.push(p.q);
            updates = p.command.gain_updates;
            tracking = tracking.max((p.q - p.command.reference.q).amax());
        });
        time = time.min(start.elapsed().as_secs_f64());
    }
    (time, q, updates, tracking)
}

/// The table of `cases` (measure, tolerance, every) on `base`, deviations against the gains
/// recomputed at every point.
fn table(title: &str, base: Config, cases: &[(GainMeasure, f64, u64)]) {
    let with = |measure, tolerance, every| Config {
        gain_measure: measure,
        gain_tolerance: tolerance,
        gain_update_every: every,
        ..base
    };
    let (_, reference, _, _) = run(&with(GainMeasure::Drift, 0.0, 1));
    println!("\n{title}\n");
    println!("| controller's measure | gain_tolerance | every | gain updates | loop time | max deviation from every point | max tracking error |");
    println!("|---|---|---|---|---|---|---|");
    for &(measure, tolerance, every) in cases {
        let (time, q, updates, tracking) = run(&with(measure, tolerance, every));
        let deviation = q
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).amax())
            .fold(0.0, f64::max);
        println!(
            "| {measure:?} | {tolerance:e} | {every} | {updates} | {:.1} ms | {deviation:.1e} rad | {tracking:.2e} rad |",
            time * 1e3
        );
    }
}

fn main() {
    use GainMeasure::{Drift, Residual};
    let default = support::default_scenario();
    let mut cases = vec![(Drift, 0.0, 1), (Drift, 0.0, 10)];
    cases.extend([1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3].map(|t| (Drift, t, 1)));
    table(
        "The default scenario (both gains, 6000 updates at every point)",
        default,
        &cases,
    );
    let full_state = Config {
        use_observer: false,
        measured: [true; 6],
        ..default
    };
    let mut cases = vec![(Drift, 0.0, 1)];
    cases.extend([1e-9, 1e-8, 1e-7, 1e-6, 1e-5].map(|t| (Drift, t, 1)));
    cases.extend([1e-11, 1e-10, 1e-9, 1e-8, 1e-7, 1e-6, 1e-5].map(|t| (Residual, t, 1)));
    table("Every state measured, no observer (the controller's gain alone, 3000 updates at every point)", full_state, &cases);
}
