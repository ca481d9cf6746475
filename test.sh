#!/usr/bin/env bash
# Every check: formatting, lints, the Rust unit tests, a smoke run of the benchmark command, then
# the fmpy tests of the packaged FMUs.
set -euo pipefail
cd "$(dirname "$0")"
# Debian's rustc-web (the Windows cross build, README Platforms) puts a second cargo without
# rustfmt and clippy in /usr/bin: the workspace builds with rustup's where there is one.
if [ -x "$HOME/.cargo/bin/cargo" ]; then PATH="$HOME/.cargo/bin:$PATH"; fi
# Each phase's start with the time since the start: what each suite costs (CI's budget is 20 min).
phase() { echo "== [$((SECONDS / 60))m$((SECONDS % 60))s] $1" >&2; }
phase "Python and system packages"
scripts/setup-python.sh
scripts/install-system-packages.sh
phase "cargo fmt / clippy"
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --quiet -- -D warnings
phase "Rust tests"
cargo test --workspace --quiet
phase "packaging the FMUs (linux64 and win64)"
ARM_FMU_WIN64=require cargo run --quiet -p fmu-pack
.venv/bin/python -m armsim ssp
cargo build --release --quiet -p fmu-master
# The chain model's terms for tests/test_chain_reference.py (against Pinocchio), and its momentum
# regressors for `armsim identify` on a chain (arm-regressor).
cargo build --release --quiet -p arm-model --example chain_terms --bin arm-regressor
phase "benchmark smoke run (bench/run.sh --quick: the scripts work; no timing is asserted)"
mkdir -p target/bench
bench/run.sh --quick --out target/bench/BENCHMARKS-quick.md > target/bench/quick.log 2>&1 \
    || { tail -30 target/bench/quick.log; echo "bench/run.sh --quick failed (log: target/bench/quick.log)" >&2; exit 1; }
phase "the worked example's foreign plant (scenarios/own-plant.toml)"
scripts/example-plant.sh > /dev/null
phase "Python tests (fmpy)"
.venv/bin/ruff check tests armsim bench scripts
.venv/bin/ruff format --check tests armsim bench scripts
.venv/bin/python -m pytest tests "$@"
phase "done"
