//! The gain policy's measurement (docs/model.md §16): the default scenario's loop without FMI
//! at several `gain_tolerance`s, against the gains recomputed at every point.
//!
//! `cargo run --release -p sdre-control --example gain_policy`

#[path = "../tests/support/mod.rs"]
mod support;

use std::time::Instant;

fn main() {
    let (h, steps) = (1e-3, 3000);
    let mut config = support::default_scenario();
    let mut run = |tolerance: f64, every: u64| {
        config.gain_tolerance = tolerance;
        config.gain_update_every = every;
        let mut q = Vec::with_capacity(steps);
        let mut updates = 0;
        let mut tracking: f64 = 0.0;
        let start = Instant::now();
        support::run(&config, h, steps, |p| {
            q.push(p.q);
            updates = p.command.gain_updates;
            tracking = tracking.max((p.q - p.command.reference.q).amax());
        });
        (start.elapsed().as_secs_f64(), q, updates, tracking)
    };
    let (_, reference, _, _) = run(0.0, 1);
    println!("| gain_tolerance | every | updates (both gains) | loop time | max deviation from every point | max tracking error |");
    println!("|---|---|---|---|---|---|");
    for (tolerance, every) in [
        (0.0, 1),
        (0.0, 10),
        (1e-9, 1),
        (1e-8, 1),
        (1e-7, 1),
        (1e-6, 1),
        (1e-5, 1),
        (1e-4, 1),
        (1e-3, 1),
    ] {
        let (time, q, updates, tracking) = run(tolerance, every);
        let deviation = q
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).amax())
            .fold(0.0, f64::max);
        println!(
            "| {tolerance:e} | {every} | {updates} | {:.1} ms | {deviation:.1e} rad | {tracking:.2e} rad |",
            time * 1e3
        );
    }
}
