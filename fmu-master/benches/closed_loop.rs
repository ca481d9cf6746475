//! The whole 3 s closed loop in process: both FMUs loaded from target/fmu as a master loads
//! them, and 3000 communication steps of 1 ms through their FMI C API in docs/interface.md's
//! calling order (motor mode, observer on, the FMUs' defaults, and the configuration the defaults replaced). Each iteration starts from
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
    let old = |k: &str, v: &str| vec![(k.to_string(), v.to_string())];
    for (name, edition, exchange, controller_params, plant_params) in [
        (
            "3 s closed loop in process (both FMUs, 3000 steps of 1 ms)",
            "",
            Exchange::Sequential,
            vec![],
            vec![],
        ),
        (
            // What the defaults replaced (issue 22's baseline): the gains at every point
            // (docs/model.md §16) and the plant on plain Dormand–Prince at 1e-9 (§15).
            "3 s closed loop in process, gain_tolerance 0 and integrator 1 (the configuration before)",
            "",
            Exchange::Sequential,
            old("gain_tolerance", "0"),
            old("integrator", "1"),
        ),
        (
            "3 s closed loop in process, FMI 3.0 editions",
            "fmi3",
            Exchange::Sequential,
            vec![],
            vec![],
        ),
        (
            "3 s closed loop in process, continuous design",
            "",
            Exchange::Sequential,
            old("design", "1"),
            vec![],
        ),
        (
            "3 s closed loop in process, Jacobi with command_delay = 1",
            "",
            Exchange::Jacobi,
            old("command_delay", "1"),
            vec![],
        ),
    ] {
        let setup = Setup {
            mode: "motor".into(),
            exchange,
            step: Some(STEP),
            controller_params,
            plant_params,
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
