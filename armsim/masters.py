"""Which master runs a loop, and with which files: the one rule that picks between armsim's two
masters (`choose`: fmpy's, armsim.cosim, or arm-master's, armsim.native; the `auto` rule, and why
an explicit choice cannot run), and the frozen description of the files a loop runs with
(`LoopFiles`), which `armsim.run.simulate`, the sweep's workers and every command pass on."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from armsim.paths import CONTROLLER, NATIVE_MASTER
from armsim.plant import needs_execution_tool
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
