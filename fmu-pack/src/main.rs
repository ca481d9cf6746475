//! `cargo run -p fmu-pack`: builds the FMUs' shared objects in release mode and packages each one
//! into `target/fmu/<modelIdentifier>.fmu`, with `binaries/linux64` and, where the Windows cross
//! toolchain is installed, `binaries/win64` (README.md, Platforms). (The pair's SSP,
//! `target/fmu/ArmLoop.ssp`, is written from the default scenario by `python -m armsim ssp`,
//! which reads the scenario files.)
//!
//! A plain `cargo run -p fmu-plant` is not enough: cargo then builds the library only as the
//! rlib its packaging binary links, not as the cdylib that goes into the FMU.
//!
//! `ARM_FMU_WIN64=require` makes a missing Windows toolchain an error (test.sh and CI set it),
//! `ARM_FMU_WIN64=skip` leaves the Windows binaries out; otherwise they are built when the
//! toolchain is there, and its absence is reported.

use std::path::{Path, PathBuf};
use std::process::{exit, Command};

/// Each FMU crate and its packaging binary (of the same name).
const FMU_CRATES: &[&str] = &["fmu-plant", "fmu-controller"];

/// The Windows build: Debian's rustc-web (it builds the standard library for the win7 target
/// from rust-web-src, which rustup cannot give here) and the mingw-w64 linker. The win7 target
/// avoids the newer Windows APIs that wine 8 lacks; its binaries run on Windows 10 and 11 too.
const WIN_TARGET: &str = "x86_64-win7-windows-gnu";
const WIN_RUSTC: &str = "/usr/bin/rustc";
const WIN_CARGO: &str = "/usr/bin/cargo";
const WIN_LINKER: &str = "x86_64-w64-mingw32-gcc";
const WIN_PACKAGES: &str = "rustc-web cargo-web rust-web-src gcc-mingw-w64-x86-64";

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

/// The output of `program args`, if it runs and succeeds.
fn output(program: &str, args: &[&str]) -> Option<String> {
    let out = Command::new(program)
        .args(args)
        .env_remove("LD_LIBRARY_PATH")
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).into_owned())
}

/// What is missing for the Windows build, if anything.
fn windows_toolchain_missing() -> Option<String> {
    let Some(targets) = output(WIN_RUSTC, &["--print", "target-list"]) else {
        return Some(format!("{WIN_RUSTC} (Debian's rustc-web)"));
    };
    if !targets.lines().any(|t| t == WIN_TARGET) {
        return Some(format!("the {WIN_TARGET} target in {WIN_RUSTC}"));
    }
    let sysroot = output(WIN_RUSTC, &["--print", "sysroot"]).unwrap_or_default();
    let library = Path::new(sysroot.trim()).join("lib/rustlib/src/rust/library");
    if !library.is_dir() {
        return Some(format!("{} (Debian's rust-web-src)", library.display()));
    }
    if !Path::new(WIN_CARGO).exists() {
        return Some(format!("{WIN_CARGO} (Debian's cargo-web)"));
    }
    output(WIN_LINKER, &["--version"])
        .is_none()
        .then(|| format!("{WIN_LINKER} (Debian's gcc-mingw-w64-x86-64)"))
}

/// Builds the FMU crates' Windows DLLs; returns the folder they are in.
fn build_windows(workspace: &Path, target: &Path) -> PathBuf {
    let dir = target.join("win64");
    let mut build = Command::new(WIN_CARGO);
    build
        .current_dir(workspace)
        .env_remove("LD_LIBRARY_PATH")
        .env("RUSTC", WIN_RUSTC)
        // build-std is unstable; Debian's rustc is a stable release that allows it this way.
        .env("RUSTC_BOOTSTRAP", "1")
        .env("CARGO_TARGET_X86_64_WIN7_WINDOWS_GNU_LINKER", WIN_LINKER)
        // The DLLs carry no symbol tables (the Linux objects keep theirs, as before).
        .env("CARGO_PROFILE_RELEASE_STRIP", "symbols")
        .args(["build", "--release", "--lib", "--target", WIN_TARGET])
        .args(["-Z", "build-std=std,panic_abort", "--target-dir"])
        .arg(&dir);
    for c in FMU_CRATES {
        build.args(["-p", c]);
    }
    eprintln!("building the FMUs' Windows DLLs ({WIN_TARGET}, {WIN_RUSTC})…");
    run(&mut build);
    dir.join(WIN_TARGET).join("release")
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
    let wanted = std::env::var("ARM_FMU_WIN64").unwrap_or_default();
    let windows = match (wanted.as_str(), windows_toolchain_missing()) {
        ("skip", _) => None,
        (_, None) => Some(build_windows(&workspace, &target)),
        ("require", Some(missing)) => {
            eprintln!("error: ARM_FMU_WIN64=require, but the Windows toolchain lacks {missing}: apt-get install {WIN_PACKAGES}");
            exit(1);
        }
        (_, Some(missing)) => {
            eprintln!("note: the FMUs get no Windows binaries: {missing} is missing (apt-get install {WIN_PACKAGES}; README.md, Platforms)");
            None
        }
    };
    for c in FMU_CRATES {
        let mut package = Command::new(target.join("release").join(c));
        if let Some(dir) = &windows {
            package.arg(dir.join(format!("{}.dll", c.replace('-', "_"))));
        }
        run(&mut package);
    }
}
