#!/usr/bin/env bash
# The main job: build the FMUs and run the default scenario (scenarios/default.toml), writing
# results/default/ (CSV of every variable, PNG plots) and printing the figures of merit.
# Options go to `armsim run`: ./run.sh --stop-time 5 --step 5e-4
set -euo pipefail
cd "$(dirname "$0")"
# Debian's rustc-web (the Windows cross build, README Platforms) puts a second cargo without
# rustfmt and clippy in /usr/bin: the workspace builds with rustup's where there is one.
if [ -x "$HOME/.cargo/bin/cargo" ]; then PATH="$HOME/.cargo/bin:$PATH"; fi
scripts/setup-python.sh
cargo run --quiet -p fmu-pack
# The chain's momentum regressors, for `armsim identify` on an arm told its URDF.
cargo build --release --quiet -p arm-model --bin arm-regressor
.venv/bin/python -m armsim ssp
.venv/bin/python -m armsim run scenarios/default.toml "$@"
