//! `cargo run -p fmu-pack`: builds the FMUs' shared objects in release mode and packages each one
//! into `target/fmu/<modelIdentifier>.fmu`. (The pair's SSP, `target/fmu/ArmLoop.ssp`, is written
//! from the default scenario by `python -m armsim ssp`, which reads the scenario files.)
//!
//! A plain `cargo run -p fmu-plant` is not enough: cargo then builds the library only as the
//! rlib its packaging binary links, not as the cdylib that goes into the FMU.

use std::path::PathBuf;
use std::process::{exit, Command};

/// Each FMU crate and its packaging binary (of the same name).
const FMU_CRATES: &[&str] = &["fmu-plant", "fmu-controller"];

fn run(cmd: &mut Command) {
    match cmd.status() {
        Ok(s) if s.success() => {}
        Ok(s) => {
            eprintln!("error: {cmd:?} failed ({s})");
            exit(1);
        }
        Err(e) => {
            eprintln!("error: cannot run {cmd:?}: {e}");
            exit(1);
        }
    }
}

fn main() {
    let manifest = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let workspace = manifest.parent().map(PathBuf::from).unwrap_or(manifest);
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace.join("target"));
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut build = Command::new(cargo);
    build.current_dir(&workspace).args(["build", "--release"]);
    for c in FMU_CRATES {
        build.args(["-p", c]);
    }
    eprintln!("building the FMUs (release)…");
    run(&mut build);
    for c in FMU_CRATES {
        run(&mut Command::new(target.join("release").join(c)));
    }
}
