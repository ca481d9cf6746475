"""Helpers for driving the packaged FMUs through fmpy, by variable name."""

from __future__ import annotations

import functools
import shutil
from ctypes import byref
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    defaultCallbacks,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.logging import addLoggerProxy

ROOT = Path(__file__).resolve().parents[1]
FMU_DIR = ROOT / "target" / "fmu"
PLANT = FMU_DIR / "ArmPlant.fmu"
CONTROLLER = FMU_DIR / "SdreController.fmu"
SSP = FMU_DIR / "ArmLoop.ssp"

FMI_OK, FMI_WARNING, FMI_DISCARD, FMI_ERROR, FMI_FATAL = range(5)
# fmpy's native logger proxy forwards every FMU's messages that use its default callbacks to the
# logger registered last, one for the whole process: a Slave's logger must outlive the Slave, or
# the next FMU that logs through the proxy calls freed memory (seen: a segmentation fault in an
# fmu-manipulation-toolbox container run after a Slave was freed).
_LOGGERS: list = []


def vec(name: str, n: int = 3) -> list[str]:
    """The structured names name[1] .. name[n]."""
    return [f"{name}[{k}]" for k in range(1, n + 1)]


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
    for d in {unzipped(p) for p in (PLANT, CONTROLLER) if p.exists()}:
        shutil.rmtree(d, ignore_errors=True)


class Slave:
    """One instance of a Co-Simulation FMU, addressed by variable names.

    Every message the FMU sends to its logger is kept in `messages` as
    (status, category, text), formatted by fmpy's native proxy exactly as a C master would.
    """

    def __init__(self, path: Path = PLANT, name: str = "instance", logging_on: bool = False, guid=None):
        self.md = description(path)
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.messages: list[tuple[int, str, str]] = []
        self._logger = fmi2CallbackLoggerTYPE(self._log)
        _LOGGERS.append(self._logger)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = defaultCallbacks.allocateMemory
        self.callbacks.freeMemory = defaultCallbacks.freeMemory
        addLoggerProxy(byref(self.callbacks))
        self.fmu = FMU2Slave(
            guid=guid or self.md.guid,
            unzipDirectory=unzipped(path),
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=logging_on)
        self.time = 0.0

    def _log(self, _env, _name, status, category, message):
        self.messages.append((status, category.decode(), message.decode()))

    def errors(self) -> list[str]:
        return [m for s, _, m in self.messages if s >= FMI_ERROR]

    def vr(self, names):
        return [self.variables[n].valueReference for n in names]

    def set(self, values: dict):
        by_type: dict[str, tuple[list, list]] = {}
        for name, value in values.items():
            vrs, vals = by_type.setdefault(self.variables[name].type, ([], []))
            vrs.append(self.variables[name].valueReference)
            vals.append(value)
        for kind, (vrs, vals) in by_type.items():
            getattr(self.fmu, f"set{kind}")(vrs, vals)

    def get(self, names: list[str]) -> list:
        kinds = {self.variables[n].type for n in names}
        assert len(kinds) == 1, "get() takes variables of one type"
        return list(getattr(self.fmu, f"get{kinds.pop()}")(self.vr(names)))

    def get1(self, name: str):
        return self.get([name])[0]

    def initialize(self, params: dict | None = None, start_time: float = 0.0, tolerance=None):
        self.fmu.setupExperiment(tolerance=tolerance, startTime=start_time)
        if params:
            self.set(params)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.time = start_time
        return self

    def step(self, h: float):
        self.fmu.doStep(self.time, h)
        self.time += h

    def free(self):
        """Terminates when that is allowed, then frees the instance."""
        try:
            self.fmu.terminate()
        except Exception:  # noqa: BLE001 - not allowed in every state; freeing always is
            pass
        self.fmu.freeInstance()
