#!/usr/bin/env bash
# Runs the Rust benchmarks and the Python baselines in one go and regenerates BENCHMARKS.md.
# bench/run.sh --quick: a fast smoke run of the scripts (its numbers are not measurements: the
# benchmarks are built in the dev profile, opt-level 1).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-python.sh
.venv/bin/python -m pip install --quiet --disable-pip-version-check control==0.10.2 slycot==0.7.1 \
    || echo "python-control/slycot unavailable: the SLICOT baseline is left out" >&2
cargo run --quiet -p fmu-pack
cargo build --release --quiet -p fmu-master
quick=()
profile=()
if [ "${1:-}" = "--quick" ]; then
    quick=(-- --warm-up-time 0.2 --measurement-time 0.5)
    # The dev profile: it reuses the tests' build, where the release profile's fat LTO would
    # take minutes to link the five bench binaries (the FMUs the in-process loop loads are the
    # release ones either way).
    profile=(--profile dev)
fi
cargo bench --quiet "${profile[@]}" -p sdre-control -p fmu-plant -p fmu-controller -p fmu-master \
    --bench riccati --bench rust_loop --bench do_step --bench controller_step --bench closed_loop "${quick[@]}"
.venv/bin/python bench/baselines.py "$@"
