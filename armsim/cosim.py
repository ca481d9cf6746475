"""A co-simulation master for ArmPlant and SdreController, following docs/interface.md's order.

At each communication point t_k: read the plant's measurements, set them on the controller, read
the controller's command (computed from them: direct feedthrough), set it on the plant, then
fmi2DoStep(t_k, h) on both. Every output of both FMUs is recorded at every communication point.

The Jacobi coupling (`coupling="jacobi"`) is that of masters that exchange all values at once
(libcosim, Ecos): every connected output of both FMUs is read, then every input set, so the
command reaches the plant computed from the measurements of the point before.

`closed_loop` runs a loop here (armsim.masters' FmpyMaster; arm-master, the native master, is
armsim.native's), `open_loop` the plant alone.
"""

from __future__ import annotations

import time as wallclock
from pathlib import Path

import numpy as np

from armsim import isolated
from armsim.coupling import COUPLINGS, mode_parameters, table, wiring
from armsim.fmu import Fmu, edition, open_fmu, vec
from armsim.paths import CONTROLLER, CONTROLLER3, PLANT, PLANT3
from armsim.plant import DEFAULT_REL_TOL, PlantSpec, open_plant
from armsim.progress import ProgressLine

# The record's prefix of the controller's outputs (coupling.toml's [record]).
CONTROLLER_PREFIX = table().controller


class Progress:
    """A progress line on stderr, updated about every 5 % of the run (in place on a terminal, a
    few plain lines in a log: armsim.progress)."""

    def __init__(self, enabled: bool, n: int, stop_time: float):
        self.enabled, self.n, self.stop_time = enabled, n, stop_time
        self.every = max(1, n // 20)
        self.started = wallclock.monotonic()
        self.line = ProgressLine()

    def update(self, k: int, t: float):
        if self.enabled and k % self.every == 0:
            self.line.show(k / self.n, f"  t = {t:7.3f} s  ({100 * k / self.n:3.0f} %)")

    def done(self):
        if self.enabled:
            elapsed = wallclock.monotonic() - self.started
            self.line.finish(f"  t = {self.stop_time:7.3f} s  (100 %) in {elapsed:.1f} s")


def _table(times, names, rows, prefix=""):
    data = np.asarray(rows, dtype=float)
    out = {"time": times}
    out.update({prefix + name: data[:, j] for j, name in enumerate(names)})
    return out


class _Loop:
    """The connections of the closed loop between two instances (docs/interface.md §2, from
    `wires`), read and set in one call each, and the record of every output of both."""

    def __init__(self, plant: Fmu, ctrl: Fmu, wires):
        self.read_meas = plant.reader([out for out, _ in wires.to_controller])
        self.write_meas = ctrl.writer([in_ for _, in_ in wires.to_controller])
        self.read_cmd = ctrl.reader([out for out, _ in wires.to_plant])
        self.write_cmd = plant.writer([in_ for _, in_ in wires.to_plant])
        self.plant_names, self.ctrl_names = plant.outputs(), ctrl.outputs()
        self._read_plant, self._read_ctrl = plant.recorder(self.plant_names), ctrl.recorder(self.ctrl_names)
        self.rows_p: list[list] = []
        self.rows_c: list[list] = []

    def record(self):
        self.rows_p.append(self._read_plant())
        self.rows_c.append(self._read_ctrl())

    def table(self, times) -> dict[str, np.ndarray]:
        out = _table(times, self.plant_names, self.rows_p)
        out.update(_table(times, self.ctrl_names, self.rows_c, CONTROLLER_PREFIX))
        return out


def _open_pair(plant: PlantSpec, controller_fmu: Path, mode: str, coupling: str, **controller_options):
    """Both instances, messages echoed, the plant by the coupling's names (armsim.plant); the
    plant is freed if the controller cannot be made."""
    plant = open_plant(plant, mode, coupling)
    try:
        return plant, open_fmu(controller_fmu, "controller", echo=True, **controller_options)
    except BaseException:
        plant.free()
        raise


def _offered(instance: Fmu, params: dict) -> dict:
    """The mode parameters `instance` has (a third-party plant need not have them)."""
    return {name: value for name, value in params.items() if name in instance.variables}


def closed_loop(
    plant_params: dict | None = None,
    controller_params: dict | None = None,
    *,
    mode: str = "motor",
    step: float = 1e-3,
    stop_time: float = 3.0,
    plant_fmu: Path = PLANT,
    controller_fmu: Path = CONTROLLER,
    progress: bool = False,
    abort_error: float | None = None,
    time_limit: float | None = None,
    coupling: str = "sequential",
    plant_names: dict | None = None,
    plant_interface: str = "auto",
    plant_rel_tol: float = DEFAULT_REL_TOL,
    reference_in=None,
    bounds: dict | None = None,
) -> dict[str, np.ndarray]:
    """Runs the loop and returns {"time": …, name: values…} with every output of the plant and of
    the controller (prefixed "ctrl."), sampled at every communication point (the command is the
    one applied over [t_k, t_k + h]). `actuator_mode` is set on plants that have it. Integer and
    Boolean outputs are recorded as floats.

    A plant of another make (`plant_fmu`) is coupled by `plant_names` (armsim.plant.PlantSpec: the
    coupling's names to the plant's; its outputs are recorded under its own names, and the mapped
    ones under the coupling's too, in the coupling's units). `plant_interface` "ModelExchange" (or
    "auto" on a plant that offers only that) integrates it in the master at `plant_rel_tol`.

    `reference_in(t)`: the controller's external reference at t (its nine inputs `q_ref_in`,
    `qd_ref_in`, `qdd_ref_in`; set `reference_mode` = 1), set at every point before the command
    is read (armsim.identify's excitation); this master only.

    `bounds`: {recorded name: (low, high)}: end the run early (the record stops there) at the
    first point where one of them is outside its interval or not finite (armsim.identify's
    design range); this master only.

    armsim.masters.closed_loop runs the same loop (these keywords) in arm-master, the native
    master, too: same calling order, same record, bit for bit, faster.

    `abort_error`: end the run early (the record stops there) once max_k |q_k − q_ref,k| exceeds
    it or is not finite; `time_limit`: raise TimeoutError after that many seconds of wall time.
    Both keep a diverging run, which the plant's adaptive integrator makes very slow, short.

    `coupling`: "sequential" (docs/interface.md's order) or "jacobi" (module documentation; the
    controller's recorded outputs are then those after the point's measurements were set, the
    plant's `V_applied` or `tau_motor` what it was given)."""
    if coupling not in COUPLINGS:
        raise ValueError(f"coupling = {coupling!r}: choose one of {', '.join(COUPLINGS)}")
    spec = PlantSpec(Path(plant_fmu), dict(plant_names or {}), plant_interface, plant_rel_tol)
    loop = dict(mode=mode, step=step, stop_time=stop_time, controller_fmu=controller_fmu, progress=progress)
    loop.update(abort_error=abort_error, time_limit=time_limit, coupling=coupling, reference_in=reference_in)
    loop["bounds"] = bounds
    return isolated.for_plant(spec, _fmpy_closed_loop, plant_params, controller_params, spec, **loop)


def _fmpy_closed_loop(
    plant_params,
    controller_params,
    spec: PlantSpec,
    *,
    mode,
    step,
    stop_time,
    controller_fmu,
    progress,
    abort_error,
    time_limit,
    coupling,
    reference_in,
    bounds,
) -> dict[str, np.ndarray]:
    """`closed_loop` in this master, in this process."""
    modes = mode_parameters(mode)
    plant, ctrl = _open_pair(spec, controller_fmu, mode, coupling)
    try:
        plant.initialize({**_offered(plant, modes["plant"]), **(plant_params or {})})
        # The connections of arm-interface/coupling.toml (docs/interface.md §2).
        wires = wiring(mode, coupling, plant.variables, ctrl.variables, controller_params)
        # The controller's sampled design assumes `sample_time` until the first step: tell it ours.
        told = {"sample_time": step} if "sample_time" in ctrl.variables else {}
        told.update(wires.controller_sets)
        ctrl.initialize({**modes["controller"], **told, **(controller_params or {})})
        loop = _Loop(plant, ctrl, wires)
        if reference_in is not None:
            write_reference = ctrl.writer(vec("q_ref_in") + vec("qd_ref_in") + vec("qdd_ref_in"))
        q_at = [loop.plant_names.index(name) for name in vec(angles(loop.plant_names))]
        q_ref_at = [loop.ctrl_names.index(name) for name in vec("q_ref")]
        inside = _within(bounds or {}, loop)
        n = int(round(stop_time / step))
        times = np.arange(n + 1) * step
        bar = Progress(progress, n, stop_time)
        deadline = None if time_limit is None else wallclock.monotonic() + time_limit
        for k in range(n + 1):
            t = times[k]
            if reference_in is not None:
                write_reference(reference_in(t))
            if coupling == "jacobi":
                y, u = loop.read_meas(), loop.read_cmd()
                loop.write_meas(y)
                loop.write_cmd(u)
            else:
                loop.write_meas(loop.read_meas())
                loop.write_cmd(loop.read_cmd())
            loop.record()
            if abort_error is not None:
                p, c = loop.rows_p[-1], loop.rows_c[-1]
                errors = [abs(p[i] - c[j]) for i, j in zip(q_at, q_ref_at, strict=True)]
                if not all(e <= abort_error for e in errors):  # NaN fails the test too
                    times = times[: k + 1]
                    break
            if not inside():
                times = times[: k + 1]
                break
            if deadline is not None and k % 100 == 0 and wallclock.monotonic() > deadline:
                raise TimeoutError(f"stopped at t = {t:g} s after the time limit of {time_limit:g} s")
            if k == n:
                break
            plant.do_step(t, step)
            ctrl.fmu.doStep(t, step)
            bar.update(k, t)
        bar.done()
    finally:
        plant.free()
        ctrl.free()
    return loop.table(times)


def _within(bounds: dict, loop: _Loop):
    """A test of the loop's last recorded point against `bounds` (closed_loop's)."""
    where = {name: (0, j) for j, name in enumerate(loop.plant_names)}
    where.update({CONTROLLER_PREFIX + name: (1, j) for j, name in enumerate(loop.ctrl_names)})
    if unknown := sorted(set(bounds) - set(where)):
        raise ValueError(f"bounds: not recorded: {', '.join(unknown)}")
    tests = [(*where[name], low, high) for name, (low, high) in bounds.items()]

    def inside() -> bool:
        rows = (loop.rows_p[-1], loop.rows_c[-1])
        return all(low <= rows[side][j] <= high for side, j, low, high in tests)  # NaN fails too

    return inside


CLOCKED_INTERFACES = ("ScheduledExecution", "CoSimulation")


def clocked_loop(
    plant_params: dict | None = None,
    controller_params: dict | None = None,
    *,
    mode: str = "motor",
    step: float = 1e-3,
    sample_time: float | None = None,
    stop_time: float = 3.0,
    plant_fmu: Path = PLANT3,
    controller_fmu: Path = CONTROLLER3,
    interface: str = "ScheduledExecution",
) -> dict[str, np.ndarray]:
    """The loop with the FMI 3.0 controller run by its sample clock (docs/interface.md, FMI 3.0):
    the plant steps every `step`, the controller samples every `sample_time` (by default `step`;
    a whole multiple of it) and holds its command in between, a multi-rate loop. At a tick t_k the
    plant's measurements are set on the controller, the controller's partition is activated, and
    its command is set on the plant; docs/interface.md's sequential order otherwise.

    `interface`: "ScheduledExecution" (fmi3ActivateModelPartition at each tick) or "CoSimulation"
    (eventModeUsed: at each tick fmi3EnterEventMode, fmi3SetClock, the inputs, the command,
    fmi3UpdateDiscreteStates, fmi3EnterStepMode; its fmi3DoStep only advances its time).
    Returns the record of `closed_loop`, at every plant step."""
    if interface not in CLOCKED_INTERFACES:
        raise ValueError(f"interface = {interface!r}: choose one of {', '.join(CLOCKED_INTERFACES)}")
    sample_time = step if sample_time is None else sample_time
    ratio = int(round(sample_time / step))
    if ratio < 1 or abs(ratio * step - sample_time) > 1e-12 * sample_time:
        raise ValueError(f"sample_time = {sample_time} must be a whole multiple of step = {step}")
    modes = mode_parameters(mode)
    events = interface == "CoSimulation"
    if edition(controller_fmu) != 3:
        raise ValueError(f"{controller_fmu} is not an FMI 3.0 FMU: the clock is the FMI 3.0 edition's")
    spec = PlantSpec(Path(plant_fmu))
    plant, ctrl = _open_pair(
        spec, controller_fmu, mode, "sequential", interface=interface, event_mode_used=events
    )
    try:
        plant.initialize({**_offered(plant, modes["plant"]), **(plant_params or {})})
        wires = wiring(mode, "sequential", plant.variables, ctrl.variables, controller_params)
        told = {"sample_time": sample_time, **wires.controller_sets}
        (clock, clock_vr), *_ = ctrl.clocks().items()
        period = []
        ctrl.initialize(
            {**modes["controller"], **told, **(controller_params or {})},
            before_exit=lambda c: period.append(c.interval(clock)[0]),
        )
        if period != [sample_time]:
            raise RuntimeError(f"the controller's {clock} ticks every {period} s, not {sample_time} s")
        loop = _Loop(plant, ctrl, wires)
        n = int(round(stop_time / step))
        times = np.arange(n + 1) * step
        for k in range(n + 1):
            t = times[k]
            if k % ratio == 0:
                if events and k > 0:
                    ctrl.fmu.enterEventMode()
                loop.write_meas(loop.read_meas())
                if events:
                    ctrl.fmu.setClock([clock_vr], [True])
                    loop.write_cmd(loop.read_cmd())
                    ctrl.fmu.updateDiscreteStates()
                    ctrl.fmu.enterStepMode()
                else:
                    ctrl.fmu.activateModelPartition(clock_vr, t)
                    loop.write_cmd(loop.read_cmd())
            loop.record()
            if k == n:
                break
            plant.do_step(t, step)
            if events:
                ctrl.fmu.doStep(t, step)
    finally:
        plant.free()
        ctrl.free()
    return loop.table(times)


def angles(names) -> str:
    """The angles the figures use: the plant's `q` where it offers (or maps) them, else `q_meas`."""
    return "q" if all(n in names for n in vec("q")) else "q_meas"


def speeds(names) -> str:
    """The speeds the figures use: `qd` where the plant offers (or maps) them, else `qd_meas`."""
    return "qd" if all(n in names for n in vec("qd")) else "qd_meas"


def open_loop(
    plant_params: dict | None = None,
    *,
    mode: str = "torque",
    step: float = 1e-3,
    stop_time: float = 3.0,
    plant_fmu: Path = PLANT,
    progress: bool = False,
    plant_names: dict | None = None,
    plant_interface: str = "auto",
    plant_rel_tol: float = DEFAULT_REL_TOL,
) -> dict[str, np.ndarray]:
    """The plant alone with zero input (thesis Figure 17; in motor mode the motors are shorted,
    V = 0). Returns every plant output at every communication point, as `closed_loop` does (a
    plant of another make as there)."""
    spec = PlantSpec(Path(plant_fmu), dict(plant_names or {}), plant_interface, plant_rel_tol)
    loop = dict(mode=mode, step=step, stop_time=stop_time, progress=progress)
    return isolated.for_plant(spec, _fmpy_open_loop, plant_params, spec, **loop)


def _fmpy_open_loop(plant_params, spec: PlantSpec, *, mode, step, stop_time, progress):
    """`open_loop` in this process."""
    plant = open_plant(spec, mode)
    try:
        plant.initialize({**_offered(plant, mode_parameters(mode)["plant"]), **(plant_params or {})})
        names = plant.outputs()
        read = plant.recorder(names)
        n = int(round(stop_time / step))
        times = np.arange(n + 1) * step
        rows = []
        bar = Progress(progress, n, stop_time)
        for k in range(n + 1):
            rows.append(read())
            if k == n:
                break
            plant.do_step(times[k], step)
            bar.update(k, times[k])
        bar.done()
    finally:
        plant.free()
    return _table(times, names, rows)


def joint_matrix(result: dict, name: str) -> np.ndarray:
    """Columns name[1..3] as an (n, 3) array."""
    return np.column_stack([result[n] for n in vec(name)])
