#!/usr/bin/env bash
# Builds the worked examples' foreign arms: scenarios/own-plant.toml's tests/third_party/foreign_arm.py
# packaged with pythonfmu into target/fmu/examples/ForeignArm.fmu, its angles declared in degrees,
# and scenarios/own-spatial-plant.toml's tests/third_party/misfit_arm.py into
# target/fmu/examples/spatial/MisfitArm.fmu.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-python.sh
.venv/bin/python tests/foreign.py target/fmu/examples
