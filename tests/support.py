"""Helpers for driving the packaged FMUs through fmpy, by variable name."""

from __future__ import annotations

import functools
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy import extract, read_model_description

from armsim.fmu import FMI_DISCARD, FMI_ERROR, FMI_FATAL, FMI_OK, FMI_WARNING, Fmu, vec

__all__ = ["FMI_DISCARD", "FMI_ERROR", "FMI_FATAL", "FMI_OK", "FMI_WARNING", "vec"]

ROOT = Path(__file__).resolve().parents[1]
FMU_DIR = ROOT / "target" / "fmu"
PLANT = FMU_DIR / "ArmPlant.fmu"
CONTROLLER = FMU_DIR / "SdreController.fmu"
SSP = FMU_DIR / "ArmLoop.ssp"
# The FMI 3.0 editions (the same binaries, FMI 3.0 descriptions).
PLANT3 = FMU_DIR / "fmi3" / "ArmPlant.fmu"
CONTROLLER3 = FMU_DIR / "fmi3" / "SdreController.fmu"


# Both FMUs' motor constants, one per joint (docs/interface.md).
MOTOR_NAMES = ("b_v", "J_m", "K_m", "K_g", "R_a", "L_a", "N_gear", "V_max", "i_peak", "tau_peak")
MOTOR_PARAMETERS = [e for n in MOTOR_NAMES for e in vec(n)]


def armsim(*args, cwd=ROOT, **kw) -> subprocess.CompletedProcess:
    """`python -m armsim ARGS` (the CLI as a user runs it), its output captured as text."""
    return subprocess.run(
        [sys.executable, "-m", "armsim", *map(str, args)],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=600,
        **kw,
    )


def require(path: Path) -> Path:
    if not path.exists():
        pytest.fail(f"{path} is missing: build it with `cargo run -p fmu-pack` (./test.sh does)")
    return path


@functools.cache
def unzipped(path: Path) -> str:
    """Extracts an FMU once per test session."""
    return extract(str(require(path)))


@functools.cache
def description(path: Path):
    return read_model_description(str(require(path)))


def cleanup():
    for d in {unzipped(p) for p in (PLANT, CONTROLLER, PLANT3, CONTROLLER3) if p.exists()}:
        shutil.rmtree(d, ignore_errors=True)


class Slave(Fmu):
    """armsim's by-name wrapper with the tests' defaults: the plant, the session's one extraction
    of the FMU, and messages kept (not printed)."""

    def __init__(self, path: Path = PLANT, name: str = "instance", logging_on: bool = False, guid=None):
        super().__init__(path, name, logging_on=logging_on, guid=guid, unzip_dir=unzipped(path))

    def free(self):
        """Terminates when that is allowed (also after a test's own initialization calls), then
        frees the instance."""
        self.initialized = True
        super().free()
