"""One instance of a Co-Simulation FMU addressed by variable names (fmpy underneath): the wrapper
armsim's master and the tests share (tests/support.py's `Slave` adds the tests' own defaults).
`open_fmu` opens either edition: `Fmu` an FMI 2.0 FMU, `Fmu3` an FMI 3.0 one, whose vectors are
arrays but which is addressed by the same element names (`q[2]`), so a master and its record
are the same for both. The ctypes tests (tests/test_capi_*.py) call the C API directly
instead, as the independent check of what fmpy does."""

from __future__ import annotations

import functools
import os
import shutil
import sys
import threading
from collections.abc import Callable, Mapping
from ctypes import byref
from pathlib import Path
from types import MappingProxyType

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi3 import (
    FMU3Model,
    FMU3ScheduledExecution,
    FMU3Slave,
    fmi3Float64,
    fmi3IntervalQualifier,
    fmi3ValueReference,
)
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


def file_key(path) -> tuple[str, int, int, int, int]:
    """A file's identity for the per-process caches below: its path as given, device and inode
    (the same path from another folder is another file), modification time and size (a rebuilt
    FMU is read and loaded anew). One stat: a sweep asks several times a run, and resolving the
    path cost it ~0.2 ms each time."""
    stat = os.stat(path)
    return os.fspath(path), stat.st_dev, stat.st_ino, stat.st_mtime_ns, stat.st_size


def description(path) -> object:
    """fmpy's reading of an FMU's modelDescription.xml, parsed once per file (and again when the
    file changes): a sweep's runs and a loop's checks read the same file many times, ~9 ms each.
    Shared: read it, never change it."""
    return _description(*file_key(path))


@functools.lru_cache(maxsize=64)
def _description(path: str, *_identity: int):
    return read_model_description(path)


def edition(path: Path) -> int:
    """The FMI edition of an FMU file: 2 or 3."""
    return int(description(path).fmiVersion.split(".")[0])


def open_fmu(path: Path, name: str = "instance", **options) -> Fmu:
    """An instance of the FMU at `path`, of the class of its edition (`Fmu` or `Fmu3`)."""
    return (Fmu3 if edition(path) == 3 else Fmu)(path, name, **options)


def start_values(path: Path) -> Mapping[str, str]:
    """The start values of an FMU's variables by element name (`m[2]`), as the text of
    modelDescription.xml, for either edition (an FMI 3.0 array's start is a list). Made once per
    file (and again when it changes), as `description`: a sweep's runs ask for them several
    times each. Read-only (shared by every caller)."""
    return _start_values(*file_key(path))


@functools.lru_cache(maxsize=64)
def _start_values(path: str, *_identity: int) -> Mapping[str, str]:
    out = {}
    for v in description(path).modelVariables:
        if v.start is None:
            continue
        if not v.dimensions:
            out[v.name] = v.start
            continue
        texts = str(v.start).split()
        size = int(v.dimensions[0].start)
        texts = texts * size if len(texts) == 1 else texts
        out.update(zip(vec(v.name, size), texts, strict=True))
    return MappingProxyType(out)


# Warm FMUs (`keep_loaded`): per process, each FMU's extraction and loaded library, reused by
# the next instance of the same file (a fresh fmi2Instantiate from the loaded library): a sweep's
# worker extracts and loads each FMU once, not once a run.
_WARM: dict[tuple, _Warm] = {}
_KEEP_LOADED: list[bool] = [False]
_WARM_LOCK = threading.Lock()


class _Warm:
    """One FMU kept loaded: its folder, fmpy's object (the library), the callbacks and logger."""

    def __init__(self, folder, fmu, callbacks, logger, sink, logging_on):
        self.dir, self.fmu, self.callbacks, self.logger = folder, fmu, callbacks, logger
        self.sink, self.logging_on, self.busy = sink, logging_on, False


def keep_loaded(on: bool = True):
    """From now on in this process, FMI 2.0 FMUs stay extracted and loaded after `free` and the
    next instance of the same file reuses them (armsim.sweep's workers). A file that changes
    (mtime, size) is loaded anew."""
    _KEEP_LOADED[0] = on


def keeps_loaded() -> bool:
    return _KEEP_LOADED[0]


def _warm_key(path, kind, name, guid, logging_on, options) -> tuple | None:
    if not _KEEP_LOADED[0] or options or kind._instantiate is not Fmu._instantiate:
        return None  # FMI 3.0 instances are made anew each time
    return (*file_key(path), kind, name, guid, logging_on)


class Fmu:
    """An instantiated FMI 2.0 FMU. Every message it logs is kept in `messages` as (status, category,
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
        **options,
    ):
        if not Path(path).exists():
            raise FileNotFoundError(f"{path} not found: build the FMUs with `cargo run -p fmu-pack`")
        self.md = description(path)
        self.variables = self._variables()
        self.messages: list[tuple[int, str, str]] = []
        self._echo, self._name = echo, name
        self.initialized = False
        self.time = 0.0
        self._warm = None
        key = _warm_key(path, type(self), name, guid, logging_on, options) if unzip_dir is None else None
        with _WARM_LOCK:  # (a worker of several threads: one instance a loaded library at a time)
            entry = _WARM.get(key) if key is not None else None
            if entry is not None and not entry.busy:
                entry.busy = True
            else:
                entry = None
        if entry is not None:
            self._open_warm(entry)
            return
        self.dir = unzip_dir or extract(str(path))
        self._owns_dir = unzip_dir is None
        try:
            self.fmu = self._instantiate(guid or self.md.guid, name, logging_on, **options)
        except BaseException:
            self._remove_dir()
            raise
        with _WARM_LOCK:
            if key is not None and key not in _WARM:  # kept for the next instance of this process
                entry = _Warm(self.dir, self.fmu, self.callbacks, self._logger, self._sink, logging_on)
                _WARM[key] = entry
                self._owns_dir, self._warm, entry.busy = False, entry, True

    def _open_warm(self, entry: _Warm):
        """A fresh instance (fmi2Instantiate) from the library and extraction a previous instance of
        this process left loaded."""
        self.dir, self.fmu, self._owns_dir, self._warm = entry.dir, entry.fmu, False, entry
        self.callbacks, self._logger, self._sink = entry.callbacks, entry.logger, entry.sink
        entry.sink[0] = self._log
        # addLoggerProxy put its proxy in the struct: the logger again, then the proxy over it.
        self.callbacks.logger = self._logger
        addLoggerProxy(byref(self.callbacks))
        try:
            self.fmu.instantiate(callbacks=self.callbacks, loggingOn=entry.logging_on)
        except BaseException:
            entry.busy = False
            raise

    def _variables(self) -> dict:
        return {v.name: v for v in self.md.modelVariables}

    def _interface(self):
        """fmpy's class of the instance and the description of the interface it runs through."""
        return FMU2Slave, self.md.coSimulation

    def _instantiate(self, guid: str, name: str, logging_on: bool):
        """The fmpy instance, with a logger that keeps the messages (and stays alive)."""
        # Through `_sink`: a warm library's next instance takes over the same logger.
        self._sink = [self._log]
        self._logger = fmi2CallbackLoggerTYPE(lambda *a, sink=self._sink: sink[0](*a))
        _LOGGERS.append(self._logger)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = defaultCallbacks.allocateMemory
        self.callbacks.freeMemory = defaultCallbacks.freeMemory
        addLoggerProxy(byref(self.callbacks))
        kind, interface = self._interface()
        fmu = kind(
            guid=guid,
            unzipDirectory=self.dir,
            modelIdentifier=interface.modelIdentifier,
            instanceName=name,
        )
        fmu.instantiate(callbacks=self.callbacks, loggingOn=logging_on)
        return fmu

    def _keep(self, status: int, category: str, text: str, name: str):
        self.messages.append((status, category, text))
        if self._echo and status >= FMI_WARNING:
            print(f"[{name}] {STATUS[status]}: {text}", file=sys.stderr)

    def _log(self, _env, name, status, category, message):
        self._keep(status, category.decode(), message.decode(), name.decode())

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

    def _kind(self, names: list[str]) -> str:
        """The fmpy type of variables of one type (`getReal`'s "Real")."""
        kinds = {self.variables[n].type for n in names}
        if len(kinds) != 1:
            raise ValueError(f"{names}: variables of one type, please")
        kind = kinds.pop()
        return "Integer" if kind == "Enumeration" else kind

    def get(self, names: list[str]) -> list:
        """The values of variables of one type."""
        return list(self.reader(names)())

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

    def do_step(self, t: float, h: float):
        """One communication step from t (a master's call; `armsim.plant` integrates a Model
        Exchange plant here instead)."""
        self.fmu.doStep(t, h)

    def reader(self, names: list[str]) -> Callable[[], list]:
        """A function that reads the variables `names`, of one type, in one call: the master's
        hot path."""
        refs, get = self.vr(names), getattr(self.fmu, f"get{self._kind(names)}")
        return lambda: get(refs)

    def writer(self, names: list[str]) -> Callable[[list], None]:
        """A function that sets the variables `names`, of one type, in one call."""
        refs, put = self.vr(names), getattr(self.fmu, f"set{self._kind(names)}")
        return lambda values: put(refs, values)

    def outputs(self) -> list[str]:
        return [v.name for v in self.md.modelVariables if v.causality == "output"]

    def recorder(self, names: list[str]) -> Callable[[], list]:
        """A function that reads `names` (any mix of types) in that order, one call per type."""
        groups: dict[str, tuple[list, list]] = {}
        for pos, name in enumerate(names):
            members, positions = groups.setdefault(self._kind([name]), ([], []))
            members.append(name)
            positions.append(pos)
        readers = [(self.reader(members), positions) for members, positions in groups.values()]

        def read() -> list:
            row = [0.0] * len(names)
            for read_group, positions in readers:
                for pos, value in zip(positions, read_group(), strict=True):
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
        if self._warm is not None:  # the library stays loaded for the process's next instance
            self.fmu.fmi2FreeInstance(self.fmu.component)
            self._warm.busy = False
            self._warm = None
            return
        self.fmu.freeInstance()
        self._remove_dir()

    def _remove_dir(self):
        if self._owns_dir:
            shutil.rmtree(self.dir, ignore_errors=True)


class Fmu3(Fmu):
    """An instantiated FMI 3.0 FMU. `variables` holds the arrays by their names and each element
    by `name[k]` (mapped to its array); getting or setting elements reads or writes their whole
    arrays. `interface`: "CoSimulation" (by default without Event Mode: each fmi3DoStep a
    communication step, as in FMI 2.0; `event_mode_used` for a clock-aware master) or
    "ScheduledExecution"."""

    def _variables(self) -> dict:
        # Element name -> (array variable, index in it, array size); scalars have index None.
        self.elements: dict[str, tuple] = {}
        variables = {}
        for v in self.md.modelVariables:
            size = int(v.dimensions[0].start) if v.dimensions else 1
            variables[v.name] = v
            self.elements[v.name] = (v, None, size)
            for k, element in enumerate(vec(v.name, size) if v.dimensions else []):
                variables[element] = v
                self.elements[element] = (v, k, size)
        return variables

    def _instantiate(
        self, guid: str, name: str, logging_on: bool, interface="CoSimulation", event_mode_used=False
    ):
        kind = {
            "CoSimulation": FMU3Slave,
            "ScheduledExecution": FMU3ScheduledExecution,
            "ModelExchange": FMU3Model,
        }[interface]
        description = self.md.modelExchange if interface == "ModelExchange" else self.md.coSimulation
        fmu = kind(
            guid=guid,
            unzipDirectory=self.dir,
            modelIdentifier=description.modelIdentifier,
            instanceName=name,
        )
        options = {"eventModeUsed": True} if event_mode_used else {}
        fmu.instantiate(loggingOn=logging_on, logMessage=self._log3, **options)
        return fmu

    def _log3(self, _env, status, category, message):
        self._keep(status, (category or b"").decode(), message.decode(), self._name)

    def vr(self, names) -> list[int]:
        missing = [n for n in names if n not in self.elements]
        if missing:
            raise KeyError(f"{self.md.modelName} has no variable(s) {missing}")
        return [self.elements[n][0].valueReference for n in names]

    def _plan(self, names: list[str]):
        """The arrays that hold `names` (each once, in order of first use), their value count,
        and where each name's value is in the flattened values (None when it is all of them)."""
        self.vr(names)
        arrays, offsets, n = [], {}, 0
        for name in names:
            v, _, size = self.elements[name]
            if v.valueReference not in offsets:
                offsets[v.valueReference] = n
                arrays.append(v)
                n += size
        picks = []
        for m in names:
            v, k, size = self.elements[m]
            start = offsets[v.valueReference]
            picks += range(start, start + size) if k is None else [start + k]
        return [v.valueReference for v in arrays], n, (None if picks == list(range(n)) else picks)

    def set(self, values: dict):
        """Sets variables by name (elements or whole arrays), one call per array; elements of an
        array not given keep their values."""
        self.vr(list(values))
        for v in {self.elements[n][0].name: self.elements[n][0] for n in values}.values():
            size = self.elements[v.name][2]
            current = self.get([v.name]) if v.dimensions else [None]
            if v.name in values:
                given = values[v.name]
                current = list(given) if isinstance(given, list | tuple) else [given] * size
            for k, element in enumerate(vec(v.name, size) if v.dimensions else []):
                if element in values:
                    current[k] = values[element]
            getattr(self.fmu, f"set{v.type}")([v.valueReference], current)

    def reader(self, names: list[str]) -> Callable[[], list[float]]:
        refs, n, picks = self._plan(names)
        get = getattr(self.fmu, f"get{self._kind(names)}")
        if picks is None:
            return lambda: get(refs, n)

        def read() -> list:
            values = get(refs, n)
            return [values[i] for i in picks]

        return read

    def writer(self, names: list[str]) -> Callable[[list[float]], None]:
        refs, _, picks = self._plan(names)
        if picks is not None:
            raise ValueError(f"writer() needs whole arrays in order, not {names}")
        put = getattr(self.fmu, f"set{self._kind(names)}")
        return lambda values: put(refs, values)

    def clocks(self) -> dict[str, int]:
        """The FMU's Clock variables: name -> value reference."""
        return {v.name: v.valueReference for v in self.md.modelVariables if v.type == "Clock"}

    def interval(self, clock: str) -> tuple[float, int]:
        """fmi3GetIntervalDecimal of one clock: (interval, qualifier)."""
        intervals, qualifiers = (fmi3Float64 * 1)(), (fmi3IntervalQualifier * 1)()
        self.fmu.getIntervalDecimal((fmi3ValueReference * 1)(self.clocks()[clock]), intervals, qualifiers)
        return intervals[0], qualifiers[0]

    def outputs(self) -> list[str]:
        """The outputs by element name, in the order of modelDescription.xml."""
        out = []
        for v in self.md.modelVariables:
            if v.causality == "output":
                out += vec(v.name, self.elements[v.name][2]) if v.dimensions else [v.name]
        return out

    def initialize(self, params: dict | None = None, start_time=0.0, tolerance=None, before_exit=None):
        """Sets `params`, enters and leaves Initialization Mode (calling `before_exit(self)` in it,
        e.g. to read a clock's interval); a clock-aware instance is then in Event Mode."""
        if params:
            self.set(params)
        self.fmu.enterInitializationMode(tolerance=tolerance, startTime=start_time)
        if before_exit is not None:
            before_exit(self)
        self.fmu.exitInitializationMode()
        self.initialized = True
        self.time = start_time
        return self
