"""Which master runs a loop, and with what: the one rule that picks between armsim's two masters
(`choose`: the `auto` rule, and why an explicit choice cannot run), the frozen descriptions of a
loop's files (`LoopFiles`) and of the loop itself (`Loop`, with its `Limits`), and the master
interface (`Master.run`) with its two implementations: `FmpyMaster` (armsim.cosim) and
`NativeMaster` (arm-master, armsim.native). `armsim.run.simulate`, the sweep's workers and every
command go through them."""

from __future__ import annotations

import inspect
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Protocol

from armsim import cosim, native
from armsim.coupling import COUPLINGS
from armsim.paths import CONTROLLER, NATIVE_MASTER
from armsim.plant import PlantSpec, needs_execution_tool
from armsim.scenario import Scenario

BACKENDS = ("auto", "fmpy", "native")


@dataclass(frozen=True)
class LoopFiles:
    """The plant's and the controller's FMUs of a loop, and arm-master's executable when the
    native master runs it (None: the fmpy master)."""

    plant_fmu: Path
    controller_fmu: Path = CONTROLLER
    master: Path | None = None

    @property
    def backend(self) -> str:
        return "fmpy" if self.master is None else "native"

    def roles(self) -> dict[str, Path]:
        """The files by role (plant_fmu, controller_fmu, and master where there is one)."""
        out = {"plant_fmu": Path(self.plant_fmu), "controller_fmu": Path(self.controller_fmu)}
        if self.master is not None:
            out["master"] = Path(self.master)
        return out


def native_cannot(s: Scenario, master: Path = NATIVE_MASTER) -> str | None:
    """Why the native master (the executable `master`) cannot run the scenario (None when it
    can)."""
    if s.loop == "open":
        return "the native master runs closed loops only"
    if not Path(master).exists():
        return f"{master} is not built (cargo build --release -p fmu-master)"
    if needs_execution_tool(s.plant_spec):
        # pythonfmu's plants, whose binary needs the Python interpreter around it.
        name = s.plant_spec.fmu.name
        return f"{name} needs an execution tool (needsExecutionTool), which arm-master is not"
    return None


def choose(backend: str, s: Scenario, master: Path = NATIVE_MASTER) -> str:
    """auto: the native master when it can run the scenario (built, a closed loop), else fmpy; an
    explicit native that cannot says why."""
    if backend == "auto":
        return "fmpy" if native_cannot(s, master) else "native"
    if backend == "native" and (why := native_cannot(s, master)):
        raise ValueError(f"{s.name}: --backend native: {why}; use --backend fmpy")
    return backend


def loop_files(
    s: Scenario,
    backend: str,
    plant_fmu: Path | None = None,
    controller_fmu: Path = CONTROLLER,
    master: Path = NATIVE_MASTER,
) -> LoopFiles:
    """The files of the scenario's loop (its plant unless `plant_fmu`) on the master `choose`
    picks for `backend`."""
    native = choose(backend, s, master) == "native"
    return LoopFiles(
        Path(plant_fmu or s.plant_spec.fmu), Path(controller_fmu), Path(master) if native else None
    )


@dataclass(frozen=True)
class Limits:
    """When a run of a loop ends early: once max_k |q_k − q_ref,k| exceeds `abort_error` or is not
    finite (the record stops there), or with TimeoutError after `time_limit` seconds of wall time."""

    abort_error: float | None = None
    time_limit: float | None = None


@dataclass(frozen=True)
class Loop:
    """A closed loop as a master runs it: the plant (its file, names, interface and tolerance,
    armsim.plant.PlantSpec), the controller's FMU, the mode, the coupling, the communication step,
    the stop time and the limits."""

    plant: PlantSpec
    controller_fmu: Path
    mode: str
    coupling: str
    step: float
    stop_time: float
    limits: Limits = Limits()

    def __post_init__(self):
        if self.coupling not in COUPLINGS:
            raise ValueError(f"coupling = {self.coupling!r}: choose one of {', '.join(COUPLINGS)}")

    @staticmethod
    def of(s: Scenario, files: LoopFiles, limits: Limits = Limits()) -> Loop:
        """The scenario's loop with `files` (a sweep worker's copies, another edition)."""
        plant = replace(s.plant_spec, fmu=Path(files.plant_fmu))
        return Loop(plant, Path(files.controller_fmu), s.mode, s.coupling, s.step, s.stop_time, limits)


class Master(Protocol):
    """A master of the closed loop: the same calling order (docs/interface.md) and the same
    record, {"time": …, name: values…}, from either implementation."""

    name: str

    def run(self, loop: Loop, plant_params: dict | None, controller_params: dict | None, progress: bool): ...


@dataclass(frozen=True)
class FmpyMaster:
    """armsim's own master on fmpy (armsim.cosim)."""

    name = "fmpy"

    def run(self, loop: Loop, plant_params, controller_params, progress: bool = False):
        return cosim.closed_loop(
            plant_params,
            controller_params,
            mode=loop.mode,
            step=loop.step,
            stop_time=loop.stop_time,
            plant_fmu=loop.plant.fmu,
            controller_fmu=loop.controller_fmu,
            progress=progress,
            abort_error=loop.limits.abort_error,
            time_limit=loop.limits.time_limit,
            coupling=loop.coupling,
            plant_names=loop.plant.names,
            plant_interface=loop.plant.interface,
            plant_rel_tol=loop.plant.rel_tol,
        )


@dataclass(frozen=True)
class NativeMaster:
    """arm-master, the native master (armsim.native), the executable `executable`."""

    executable: Path
    name = "native"

    def run(self, loop: Loop, plant_params, controller_params, progress: bool = False):
        limits = {"abort_error": loop.limits.abort_error, "time_limit": loop.limits.time_limit}
        limits["coupling"] = loop.coupling
        return native.native_loop(
            plant_params,
            controller_params,
            loop.mode,
            loop.step,
            loop.stop_time,
            loop.plant,
            loop.controller_fmu,
            progress,
            self.executable,
            limits,
        )


def master_of(files: LoopFiles) -> Master:
    """The master that runs a loop of these files: the native one where they name arm-master."""
    return FmpyMaster() if files.master is None else NativeMaster(Path(files.master))


def closed_loop(
    plant_params: dict | None = None, controller_params: dict | None = None, *, master=None, **options
):
    """armsim.cosim.closed_loop's loop, with its keywords and defaults, on either master:
    arm-master, the executable `master`, where given (reference_in and bounds are the fmpy
    master's only), else fmpy's."""
    if master is None:
        return cosim.closed_loop(plant_params, controller_params, **options)
    given = inspect.signature(cosim.closed_loop).bind(plant_params, controller_params, **options)
    given.apply_defaults()
    a = given.arguments
    if a["reference_in"] is not None or a["bounds"] is not None:
        raise ValueError("reference_in, bounds: the fmpy master only")
    plant = PlantSpec(
        Path(a["plant_fmu"]), dict(a["plant_names"] or {}), a["plant_interface"], a["plant_rel_tol"]
    )
    limits = Limits(a["abort_error"], a["time_limit"])
    loop = Loop(plant, Path(a["controller_fmu"]), a["mode"], a["coupling"], a["step"], a["stop_time"], limits)
    return NativeMaster(Path(master)).run(loop, plant_params, controller_params, a["progress"])
