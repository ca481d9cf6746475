"""One instance of an FMI 2.0 Co-Simulation FMU addressed by variable names (fmpy underneath):
the wrapper armsim's master and the tests share (tests/support.py's `Slave` adds the tests' own
defaults). The ctypes tests (tests/test_capi_*.py) call the C API directly instead, as the
independent check of what fmpy does."""

from __future__ import annotations

import shutil
import sys
from collections.abc import Callable
from ctypes import byref
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.logging import addLoggerProxy

FMI_OK, FMI_WARNING, FMI_DISCARD, FMI_ERROR, FMI_FATAL = range(5)
STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
# fmpy's native logger proxy forwards the messages of every FMU that uses its default callbacks
# to the logger registered last, one for the whole process: a logger must outlive its instance,
# or the next FMU that logs through the proxy calls freed memory (seen: a segmentation fault in an
# fmu-manipulation-toolbox container run after an instance was freed).
_LOGGERS: list = []


def vec(name: str, n: int = 3) -> list[str]:
    """The structured names name[1] .. name[n] of an array variable."""
    return [f"{name}[{k}]" for k in range(1, n + 1)]


class Fmu:
    """An instantiated FMU. Every message it logs is kept in `messages` as (status, category,
    text), formatted by fmpy's native proxy exactly as a C master would; with `echo` the warnings
    and errors are printed to stderr as well. `unzip_dir`: an extraction to use (kept at
    `free`); without it the FMU is extracted for this instance and the copy removed at `free`."""

    def __init__(
        self,
        path: Path,
        name: str = "instance",
        *,
        logging_on: bool = False,
        guid: str | None = None,
        unzip_dir: str | None = None,
        echo: bool = False,
    ):
        if not Path(path).exists():
            raise FileNotFoundError(f"{path} not found: build the FMUs with `cargo run -p fmu-pack`")
        self.md = read_model_description(str(path))
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.dir = unzip_dir or extract(str(path))
        self._owns_dir = unzip_dir is None
        self.messages: list[tuple[int, str, str]] = []
        self._echo = echo
        self._logger = fmi2CallbackLoggerTYPE(self._log)
        _LOGGERS.append(self._logger)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = defaultCallbacks.allocateMemory
        self.callbacks.freeMemory = defaultCallbacks.freeMemory
        addLoggerProxy(byref(self.callbacks))
        self.fmu = FMU2Slave(
            guid=guid or self.md.guid,
            unzipDirectory=self.dir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        try:
            self.fmu.instantiate(callbacks=self.callbacks, loggingOn=logging_on)
        except BaseException:
            self._remove_dir()
            raise
        self.initialized = False
        self.time = 0.0

    def _log(self, _env, name, status, category, message):
        entry = (status, category.decode(), message.decode())
        self.messages.append(entry)
        if self._echo and status >= FMI_WARNING:
            print(f"[{name.decode()}] {STATUS[status]}: {entry[2]}", file=sys.stderr)

    def errors(self) -> list[str]:
        return [m for s, _, m in self.messages if s >= FMI_ERROR]

    def vr(self, names) -> list[int]:
        missing = [n for n in names if n not in self.variables]
        if missing:
            raise KeyError(f"{self.md.modelName} has no variable(s) {missing}")
        return [self.variables[n].valueReference for n in names]

    def set(self, values: dict):
        """Sets variables of any types by name, one call per type."""
        self.vr(list(values))  # every name first: a KeyError that names the unknown ones
        by_type: dict[str, tuple[list, list]] = {}
        for name, value in values.items():
            names, vals = by_type.setdefault(self.variables[name].type, ([], []))
            names.append(name)
            vals.append(value)
        for kind, (names, vals) in by_type.items():
            getattr(self.fmu, f"set{kind}")(self.vr(names), vals)

    def get(self, names: list[str]) -> list:
        """The values of variables of one type."""
        refs = self.vr(names)
        kinds = {self.variables[n].type for n in names}
        if len(kinds) != 1:
            raise ValueError("get() takes variables of one type")
        return list(getattr(self.fmu, f"get{kinds.pop()}")(refs))

    def get1(self, name: str):
        return self.get([name])[0]

    def initialize(self, params: dict | None = None, start_time: float = 0.0, tolerance=None):
        self.fmu.setupExperiment(tolerance=tolerance, startTime=start_time)
        if params:
            self.set(params)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.initialized = True
        self.time = start_time
        return self

    def step(self, h: float):
        self.fmu.doStep(self.time, h)
        self.time += h

    def outputs(self) -> list[str]:
        return [v.name for v in self.md.modelVariables if v.causality == "output"]

    def recorder(self, names: list[str]) -> Callable[[], list]:
        """A function that reads `names` (any mix of Real, Integer and Boolean) in that order."""
        groups = {}
        for pos, name in enumerate(names):
            kind = self.variables[name].type
            getter = getattr(self.fmu, f"get{'Integer' if kind == 'Enumeration' else kind}")
            groups.setdefault(kind, (getter, [], []))
            groups[kind][1].append(self.variables[name].valueReference)
            groups[kind][2].append(pos)

        def read() -> list:
            row = [0.0] * len(names)
            for getter, refs, positions in groups.values():
                for pos, value in zip(positions, getter(refs), strict=True):
                    row[pos] = value
            return row

        return read

    def free(self):
        """Terminates (when initialized and still able to) and frees; never masks an earlier
        error."""
        if self.initialized:
            try:
                self.fmu.terminate()
            except Exception:  # noqa: BLE001 - an instance in the Error state refuses fmi2Terminate
                pass
        self.fmu.freeInstance()
        self._remove_dir()

    def _remove_dir(self):
        if self._owns_dir:
            shutil.rmtree(self.dir, ignore_errors=True)
