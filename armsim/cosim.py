"""A co-simulation master for ArmPlant and SdreController, following INTERFACE.md's order.

At each communication point t_k: read the plant's measurements, set them on the controller, read
the controller's command (computed from them: direct feedthrough), set it on the plant, then
fmi2DoStep(t_k, h) on both.
"""

from __future__ import annotations

import sys
import time as wallclock
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

ROOT = Path(__file__).resolve().parents[1]
PLANT = ROOT / "target" / "fmu" / "ArmPlant.fmu"
CONTROLLER = ROOT / "target" / "fmu" / "SdreController.fmu"

MODES = {"motor": (0, 0, "V"), "torque": (1, 1, "tau")}


def vec(name: str, n: int = 3) -> list[str]:
    return [f"{name}[{k}]" for k in range(1, n + 1)]


PLANT_RECORD = (
    vec("q")
    + vec("qd")
    + vec("i")
    + vec("V_applied")
    + vec("tau_motor")
    + ["tip_x", "tip_y", "tip_phi", "energy"]
)
CONTROLLER_RECORD = (
    vec("V") + vec("tau") + vec("q_hat") + vec("qd_hat") + vec("q_ref") + vec("qd_ref") + ["riccati_residual"]
)


class Instance:
    """An instantiated FMU with name-based access."""

    def __init__(self, path: Path, name: str):
        if not path.exists():
            raise FileNotFoundError(f"{path} not found: build the FMUs with `cargo run -p fmu-pack`")
        self.md = read_model_description(str(path))
        self.dir = extract(str(path))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=self.dir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.fmu.instantiate()

    def vrs(self, names):
        missing = [n for n in names if n not in self.vars]
        if missing:
            raise KeyError(f"{self.md.modelName} has no variable(s) {missing}")
        return [self.vars[n].valueReference for n in names]

    def set(self, values: dict):
        for name, value in values.items():
            kind = self.vars[name].type if name in self.vars else None
            if kind is None:
                raise KeyError(f"{self.md.modelName} has no variable {name!r}")
            getattr(self.fmu, f"set{kind}")(self.vrs([name]), [value])

    def initialize(self, params: dict, start_time: float = 0.0):
        self.fmu.setupExperiment(startTime=start_time)
        self.set(params)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def free(self):
        try:
            self.fmu.terminate()
        finally:
            self.fmu.freeInstance()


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
) -> dict[str, np.ndarray]:
    """Runs the loop and returns {"time": …, name: values…} for the variables of PLANT_RECORD the
    plant has (a third-party plant needs only the INTERFACE.md names) and CONTROLLER_RECORD
    (prefixed "ctrl."), sampled at every communication point (the command is the one applied
    over [t_k, t_k + h]). `actuator_mode` is set on plants that have it."""
    actuator_mode, output_mode, command = MODES[mode]
    plant = Instance(plant_fmu, "plant")
    ctrl = Instance(controller_fmu, "controller")
    try:
        mode_param = {"actuator_mode": actuator_mode} if "actuator_mode" in plant.vars else {}
        plant.initialize({**mode_param, **(plant_params or {})})
        ctrl.initialize({"output_mode": output_mode, **(controller_params or {})})
        meas_out = plant.vrs(vec("q_meas") + vec("qd_meas"))
        meas_in = ctrl.vrs(vec("q_meas") + vec("qd_meas"))
        cmd_out = ctrl.vrs(vec(command))
        cmd_in = plant.vrs(vec(command))
        plant_record = [n for n in PLANT_RECORD if n in plant.vars]
        rec_plant = plant.vrs(plant_record)
        rec_ctrl = ctrl.vrs(CONTROLLER_RECORD)
        n = int(round(stop_time / step))
        times = np.arange(n + 1) * step
        rows_p = np.empty((n + 1, len(rec_plant)))
        rows_c = np.empty((n + 1, len(rec_ctrl)))
        started = wallclock.monotonic()
        for k in range(n + 1):
            t = times[k]
            ctrl.fmu.setReal(meas_in, plant.fmu.getReal(meas_out))
            plant.fmu.setReal(cmd_in, ctrl.fmu.getReal(cmd_out))
            rows_p[k] = plant.fmu.getReal(rec_plant)
            rows_c[k] = ctrl.fmu.getReal(rec_ctrl)
            if k == n:
                break
            plant.fmu.doStep(t, step)
            ctrl.fmu.doStep(t, step)
            if progress and k % max(1, n // 20) == 0:
                print(f"\r  t = {t:6.3f} s  ({100 * k / n:3.0f} %)", end="", file=sys.stderr, flush=True)
        if progress:
            print(
                f"\r  t = {stop_time:6.3f} s  (100 %) in {wallclock.monotonic() - started:.1f} s",
                file=sys.stderr,
            )
    finally:
        plant.free()
        ctrl.free()
    out = {"time": times}
    out.update({name: rows_p[:, j] for j, name in enumerate(plant_record)})
    out.update({"ctrl." + name: rows_c[:, j] for j, name in enumerate(CONTROLLER_RECORD)})
    return out


def joint_matrix(result: dict, name: str) -> np.ndarray:
    """Columns name[1..3] as an (n, 3) array."""
    return np.column_stack([result[n] for n in vec(name)])
