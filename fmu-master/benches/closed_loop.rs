//! The whole 3 s closed loop in process: both FMUs loaded from target/fmu as a master loads
//! them, and 3000 communication steps of 1 ms through their FMI C API in docs/interface.md's
//! calling order (motor mode, observer on, the FMUs' defaults). Each iteration starts from
//! fresh instances; only the loop is timed. Build the FMUs first (`cargo run -p fmu-pack`;
//! bench/run.sh does).
//!
//! `cargo bench -p fmu-master`

use criterion::{criterion_group, criterion_main, Criterion};
use fmu_master::{Coupling, Exchange, Setup};
use std::path::PathBuf;
use std::time::{Duration, Instant};

const STEP: f64 = 1e-3;
const STEPS: u32 = 3000;

fn fmu_dir() -> PathBuf {
    let workspace = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace.join("target"))
        .join("fmu")
}

fn bench(c: &mut Criterion) {
    let dir = fmu_dir();
    // The defaults (the sampled design), the same loop on the FMI 3.0 editions, the continuous
    // design (the default before it), and a Jacobi master with the command a step ahead
    // (docs/model.md §13).
    for (name, edition, exchange, controller_params) in [
        (
            "3 s closed loop in process (both FMUs, 3000 steps of 1 ms)",
            "",
            Exchange::Sequential,
            vec![],
        ),
        (
            "3 s closed loop in process, FMI 3.0 editions",
            "fmi3",
            Exchange::Sequential,
            vec![],
        ),
        (
            "3 s closed loop in process, continuous design",
            "",
            Exchange::Sequential,
            vec![("design".to_string(), "1".to_string())],
        ),
        (
            "3 s closed loop in process, Jacobi with command_delay = 1",
            "",
            Exchange::Jacobi,
            vec![("command_delay".to_string(), "1".to_string())],
        ),
    ] {
        let setup = Setup {
            mode: "motor".into(),
            exchange,
            step: Some(STEP),
            controller_params,
            ..Setup::default()
        };
        let mut pair = Coupling::open(
            &dir.join(edition).join("ArmPlant.fmu"),
            &dir.join(edition).join("SdreController.fmu"),
            setup,
        )
        .unwrap_or_else(|e| panic!("{e} (build the FMUs first: cargo run -p fmu-pack)"));
        c.bench_function(name, |b| {
            b.iter_custom(|iterations| {
                let mut looped = Duration::ZERO;
                for _ in 0..iterations {
                    pair.restart().expect("restart");
                    let started = Instant::now();
                    for k in 0..STEPS {
                        pair.exchange().expect("exchange");
                        pair.step(f64::from(k) * STEP, STEP).expect("step");
                    }
                    looped += started.elapsed();
                }
                looped
            })
        });
    }
}

criterion_group! {
    name = benches;
    // An iteration takes about 20 ms.
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
