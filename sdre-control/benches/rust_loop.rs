//! The 3 s default closed loop without FMI (tests/support/mod.rs: arm-model's plant driven by
//! the regulator): the floor under the FMUs' loop, with the defaults and with the gains
//! recomputed at every point (`gain_tolerance` = 0).
//!
//! `cargo bench -p sdre-control --bench rust_loop`

#[path = "../tests/support/mod.rs"]
mod support;

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    for (name, tolerance) in [
        ("Rust loop without FMI, 3 s default scenario", None),
        (
            "Rust loop without FMI, 3 s default scenario, gain_tolerance 0",
            Some(0.0),
        ),
    ] {
        let mut config = support::default_scenario();
        if let Some(t) = tolerance {
            config.gain_tolerance = t;
        }
        c.bench_function(name, |b| {
            b.iter(|| {
                let mut last = 0.0;
                support::run(&config, 1e-3, 3000, |p| last = p.q[0]);
                black_box(last)
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
