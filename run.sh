#!/usr/bin/env bash
# The main job: build the FMUs and run the default simulation, writing results/ (CSV and PNG).
set -euo pipefail
cd "$(dirname "$0")"
scripts/setup-python.sh
cargo run --quiet -p fmu-pack
.venv/bin/python examples/closed_loop.py "$@"
