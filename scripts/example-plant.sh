#!/usr/bin/env bash
# Builds the worked example's foreign arm (scenarios/own-plant.toml): tests/third_party/foreign_arm.py
# packaged with pythonfmu into target/fmu/examples/ForeignArm.fmu, its angles declared in degrees.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-python.sh
.venv/bin/python tests/foreign.py target/fmu/examples
