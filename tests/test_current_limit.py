"""The current limit (docs/model.md 11, `limit_current`, on by default): the voltage command keeps
the motors' armature currents within i_peak = 1.44 A (bound: +1 %), measured on the plant's own
output `i` at every communication point and, in a loop whose plant steps at 0.1 ms, between them.
With the plant's currents wired to `i_meas` (the masters do it) the window learns the back EMF
from them; without, it works from the estimated speed."""

from pathlib import Path

import numpy as np
import pytest
from support import CONTROLLER, PLANT, Slave, vec
from test_closed_loop import FULL_STATE, THESIS_X_HAT0

from armsim.cosim import closed_loop, joint_matrix
from armsim.run import estimation_error, settling_time, simulate, tracking_error
from armsim.scenario import load

I_PEAK = 1.44
BOUND = 1.01 * I_PEAK
ROOT = Path(__file__).resolve().parents[1]


def peak_current(r) -> float:
    return float(np.abs(joint_matrix(r, "i")).max())


def test_the_default_scenario_stays_within_the_peak_current():
    r = closed_loop(None, THESIS_X_HAT0, mode="motor", step=1e-3, stop_time=3.0)
    without = closed_loop(
        None, {**THESIS_X_HAT0, "limit_current": False}, mode="motor", step=1e-3, stop_time=3.0
    )
    err, t = tracking_error(r), r["time"]
    settle = settling_time(t, estimation_error(r), 1e-3)
    print(
        f"default: peak |i| {peak_current(r):.4f} A (limit off: {peak_current(without):.4f} A),"
        f" final error {err[-1]:.2e} rad, estimate settled at {settle:.3f} s"
    )
    assert peak_current(without) > 1.5, "without the limit the braking transient goes past i_peak"
    assert peak_current(r) <= BOUND
    assert err[-1] <= 1e-9 and settle <= 0.25
    assert np.abs(joint_matrix(r, "ctrl.V")).max() <= 12.0


def multirate_peak(controller_params, plant_params=None, stop_time=0.4, substeps=10):
    """INTERFACE.md's loop at 1 ms, the plant stepped in `substeps` steps of 0.1 ms with the
    command held, its current read after each: the peak |i| between communication points."""
    plant = Slave(PLANT, "plant").initialize({"actuator_mode": 0, **(plant_params or {})})
    ctrl = Slave(CONTROLLER, "controller")
    ctrl.initialize({"output_mode": 0, "current_measured": True, **controller_params})
    meas = vec("q_meas") + vec("qd_meas") + vec("i")
    meas_in = vec("q_meas") + vec("qd_meas") + vec("i_meas")
    peak = 0.0
    for _ in range(int(round(stop_time / 1e-3))):
        ctrl.set(dict(zip(meas_in, plant.get(meas), strict=True)))
        plant.set(dict(zip(vec("V"), ctrl.get(vec("V")), strict=True)))
        for _ in range(substeps):
            plant.step(1e-3 / substeps)
            peak = max(peak, max(abs(x) for x in plant.get(vec("i"))))
        ctrl.step(1e-3)
    plant.free()
    ctrl.free()
    return peak


@pytest.mark.parametrize("seed", [0, 10, 17], ids=["nominal", "seed 10", "seed 17"])
def test_between_communication_points_too(seed):
    plant = {"uncertainty": 0.2, "uncertainty_seed": seed} if seed else {}
    peak = multirate_peak(THESIS_X_HAT0, plant)
    print(f"seed {seed}: peak |i| at 0.1 ms within the 1 ms steps {peak:.4f} A")
    assert peak <= BOUND


def test_twenty_plants_with_twenty_percent_uncertainty():
    peaks, finals = [], []
    for seed in range(1, 21):
        r = closed_loop(
            {"uncertainty": 0.2, "uncertainty_seed": seed},
            THESIS_X_HAT0,
            mode="motor",
            step=1e-3,
            stop_time=3.0,
        )
        err = tracking_error(r)
        assert np.all(np.isfinite(err)) and err.max() < 0.1, f"seed {seed} diverged"
        peaks.append(peak_current(r))
        finals.append(err[-1])
    print(f"20 seeds: peak |i| worst {max(peaks):.4f} A, median {np.median(peaks):.4f} A")
    assert max(peaks) <= BOUND


MOTOR_SCENARIOS = [p for p in sorted((ROOT / "scenarios").glob("*.toml")) if load(p).mode == "motor"]


@pytest.mark.parametrize("path", MOTOR_SCENARIOS, ids=[p.stem for p in MOTOR_SCENARIOS])
def test_every_motor_mode_scenario_stays_within_the_peak_current(path):
    s = load(path)
    if s.loop != "closed":
        pytest.skip("open loop")
    r = simulate(s, backend="native")
    print(f"{path.stem}: peak |i| {peak_current(r):.4f} A")
    assert peak_current(r) <= BOUND


def test_a_joint_braking_hard_from_full_speed():
    """Joint 1 spinning at 8 rad/s, the reference at rest where it is: the controller brakes at
    the supply limit, where back EMF and supply add up in the current."""
    plant = {"qd0[1]": 8.0}
    ctrl = {**FULL_STATE, "reference_mode": 1}
    r = closed_loop(plant, ctrl, mode="motor", step=1e-3, stop_time=1.0)
    free = closed_loop(plant, {**ctrl, "limit_current": False}, mode="motor", step=1e-3, stop_time=1.0)
    print(f"braking from 8 rad/s: peak |i| {peak_current(r):.4f} A (limit off: {peak_current(free):.4f} A)")
    assert peak_current(free) > 2.0
    assert peak_current(r) <= BOUND
    assert abs(r["qd[1]"][-1]) < 1e-3, "and it still brakes to rest"


def test_without_a_measured_current_the_window_uses_the_speed():
    """A plant without a current output (the controller's `current_measured` false): the
    window comes from the estimated speed and the angles' difference quotient, with worst-case
    margins for the motor constants; it holds through the observer's start transient too."""
    r = closed_loop(None, {**FULL_STATE, "current_measured": False}, mode="motor", step=1e-3, stop_time=3.0)
    print(f"no i_meas, full state: peak |i| {peak_current(r):.4f} A, final error {tracking_error(r)[-1]:.1e}")
    assert peak_current(r) <= BOUND
    assert tracking_error(r)[-1] <= 1e-9
    peaks = []
    for seed in range(1, 21):
        plant = {"uncertainty": 0.2, "uncertainty_seed": seed}
        params = {**THESIS_X_HAT0, "current_measured": False}
        peaks.append(peak_current(closed_loop(plant, params, mode="motor", step=1e-3, stop_time=1.0)))
    print(f"no i_meas, observer, 20 seeds: worst peak |i| {max(peaks):.4f} A")
    assert max(peaks) <= BOUND
