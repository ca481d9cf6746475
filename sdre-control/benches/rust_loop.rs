//! The 3 s default closed loop without FMI (tests/support/mod.rs: arm-model's plant driven by
//! the regulator): the floor under the FMUs' loop, with the defaults and with the gains
//! recomputed at every point (`gain_tolerance` = 0), and with that and the plant on plain
//! Dormand–Prince (the configuration the defaults replaced); and one regulator point (command and
//! advance) where the gain policy must update both gains (the observer's start transient, at
//! 5 ms) and where it keeps them (the quintic at 1 s), with either setting.
//!
//! `cargo bench -p sdre-control --bench rust_loop`

#[path = "../tests/support/mod.rs"]
mod support;

use arm_model::armature::PlantIntegrator;
use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use sdre_control::regulator::{Config, Measurement, Regulator};
use sdre_control::trajectory::Reference;
use std::hint::black_box;

const H: f64 = 1e-3;

fn config(tolerance: Option<f64>) -> Config {
    let mut config = support::default_scenario();
    if let Some(t) = tolerance {
        config.gain_tolerance = t;
    }
    config
}

/// The regulator of the default loop just before point `k`, and that point's measurement.
fn regulator_at(config: &Config, k: usize) -> (Regulator, Measurement) {
    let mut points = Vec::new();
    support::run(config, H, k + 1, |p| points.push((p.q, p.qd)));
    let mut regulator = Regulator::new(config, 0.0).unwrap();
    let zero = nalgebra::Vector3::zeros();
    let measurement = |(q, qd)| Measurement {
        q,
        qd,
        current: zero,
        reference: Reference {
            q: zero,
            qd: zero,
            qdd: zero,
        },
    };
    for (j, point) in points.iter().take(k).enumerate() {
        regulator.command(&measurement(*point));
        regulator.advance(j as f64 * H, H).unwrap();
    }
    (regulator, measurement(points[k]))
}

fn bench(c: &mut Criterion) {
    for (name, tolerance, integrator) in [
        (
            "Rust loop without FMI, 3 s default scenario",
            None,
            PlantIntegrator::split(),
        ),
        (
            "Rust loop without FMI, 3 s default scenario, gain_tolerance 0",
            Some(0.0),
            PlantIntegrator::split(),
        ),
        (
            "Rust loop without FMI, 3 s default scenario, gain_tolerance 0, Dormand-Prince",
            Some(0.0),
            PlantIntegrator::dormand_prince(),
        ),
    ] {
        // The FMUs' defaults (the estimate starts right: the in-process FMI loop's case), and
        // scenarios/default.toml (from the thesis's wrong estimate).
        for (case, x_hat0) in [(" (the FMUs' defaults)", Some([0.0; 6])), ("", None)] {
            let mut config = config(tolerance);
            if let Some(x) = x_hat0 {
                config.x_hat0 = x;
            }
            c.bench_function(&format!("{name}{case}"), |b| {
                b.iter(|| {
                    let mut last = 0.0;
                    support::run_with(&config, integrator, H, 3000, |p| last = p.q[0]);
                    black_box(last)
                })
            });
        }
    }
    for (point, k) in [("start transient, 5 ms", 5), ("quintic, 1 s", 1000)] {
        for (setting, tolerance) in [("defaults", None), ("gain_tolerance 0", Some(0.0))] {
            let config = config(tolerance);
            let (regulator, measurement) = regulator_at(&config, k);
            c.bench_function(&format!("regulator point ({point}, {setting})"), |b| {
                b.iter_batched(
                    || regulator.clone(),
                    |mut r| {
                        black_box(r.command(&measurement));
                        r.advance(k as f64 * H, H).unwrap();
                        r
                    },
                    BatchSize::SmallInput,
                )
            });
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
