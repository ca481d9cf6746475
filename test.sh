#!/usr/bin/env bash
# Every check: formatting, lints, the Rust unit tests, a smoke run of the benchmark command, then
# the fmpy tests of the packaged FMUs.
set -euo pipefail
cd "$(dirname "$0")"
# Debian's rustc-web (the Windows cross build, README Platforms) puts a second cargo without
# rustfmt and clippy in /usr/bin: the workspace builds with rustup's where there is one.
if [ -x "$HOME/.cargo/bin/cargo" ]; then PATH="$HOME/.cargo/bin:$PATH"; fi
scripts/setup-python.sh
scripts/install-system-packages.sh
echo "== cargo fmt / clippy" >&2
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --quiet -- -D warnings
echo "== Rust tests" >&2
cargo test --workspace --quiet
echo "== packaging the FMUs (linux64 and win64)" >&2
ARM_FMU_WIN64=require cargo run --quiet -p fmu-pack
.venv/bin/python -m armsim ssp
cargo build --release --quiet -p fmu-master
echo "== benchmark smoke run (bench/run.sh --quick: the scripts work; no timing is asserted)" >&2
mkdir -p target/bench
bench/run.sh --quick --out target/bench/BENCHMARKS-quick.md > target/bench/quick.log 2>&1 \
    || { tail -30 target/bench/quick.log; echo "bench/run.sh --quick failed (log: target/bench/quick.log)" >&2; exit 1; }
echo "== the worked example's foreign plant (scenarios/own-plant.toml)" >&2
scripts/example-plant.sh > /dev/null
echo "== Python tests (fmpy)" >&2
.venv/bin/ruff check tests armsim bench
.venv/bin/ruff format --check tests armsim bench
.venv/bin/python -m pytest tests "$@"
