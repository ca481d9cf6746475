"""The disturbance estimate (docs/model.md 12, `estimate_disturbance`, on by default): a constant
joint torque the nominal model lacks is estimated from the state estimator's corrections and
subtracted, so the loop settles without offset under model error."""

import numpy as np
import pytest
from test_closed_loop import FULL_STATE, THESIS_X_HAT0

from armsim import masters
from armsim.cosim import closed_loop, joint_matrix
from armsim.paths import NATIVE_MASTER
from armsim.run import estimation_error, settling_time, tracking_error

GOAL = np.pi / 6
LOAD = [0.1, -0.05, 0.02]  # N.m on the three joints
CASES = {
    "motor, observer on the angles": ("motor", 1e-3, THESIS_X_HAT0),
    "motor, every state measured": ("motor", 1e-3, FULL_STATE),
    "torque, every state measured": ("torque", 1e-3, FULL_STATE),
    "torque, observer on the angles": ("torque", 1e-3, THESIS_X_HAT0),
}


@pytest.mark.parametrize(("mode", "step", "params"), CASES.values(), ids=CASES.keys())
def test_a_constant_load_torque_is_estimated_and_rejected(mode, step, params):
    load = dict(zip(["tau_load[1]", "tau_load[2]", "tau_load[3]"], LOAD, strict=True))
    r = closed_loop(load, params, mode=mode, step=step, stop_time=3.0)
    without = closed_loop(
        load, {**params, "estimate_disturbance": False}, mode=mode, step=step, stop_time=3.0
    )
    d_hat = joint_matrix(r, "ctrl.d_hat")[-1]
    offset = np.abs(joint_matrix(r, "q")[-1] - GOAL).max()
    offset_without = np.abs(joint_matrix(without, "q")[-1] - GOAL).max()
    print(
        f"d_hat {np.round(d_hat, 6)} for {LOAD}; offset {offset:.1e} rad"
        f" (without the estimate {offset_without:.1e})"
    )
    assert offset_without > 1e-4, "the load must leave an offset without the estimate"
    assert np.abs(d_hat - LOAD).max() <= 0.01 * np.abs(LOAD).max()
    assert offset <= 1e-6


def test_nominally_the_estimate_vanishes_and_the_default_scenario_keeps_its_figures():
    r = closed_loop(None, THESIS_X_HAT0, mode="motor", step=1e-3, stop_time=3.0)
    t, err = r["time"], tracking_error(r)
    settle = settling_time(t, estimation_error(r), 1e-3)
    print(f"nominal: final error {err[-1]:.1e} rad, estimate within 1e-3 from {settle:.3f} s")
    assert err[-1] <= 1e-9
    assert settle <= 0.25
    assert np.abs(joint_matrix(r, "ctrl.d_hat")[-1]).max() < 1e-6


def test_twenty_plants_with_twenty_percent_uncertainty_settle_without_offset():
    finals, lates, finals_without = [], [], []
    for seed in range(1, 21):
        plant = {"uncertainty": 0.2, "uncertainty_seed": seed}
        for estimate, out in ((True, finals), (False, finals_without)):
            params = {**THESIS_X_HAT0, "estimate_disturbance": estimate}
            r = masters.closed_loop(
                plant, params, mode="motor", step=1e-3, stop_time=3.0, master=NATIVE_MASTER
            )
            out.append(np.abs(joint_matrix(r, "q")[-1] - GOAL).max())
            if estimate:
                lates.append(tracking_error(r)[r["time"] >= 0.5].max())
    print(
        f"20 seeds: worst final offset {max(finals):.1e} rad"
        f" (without the estimate {max(finals_without):.1e}), worst max error after 0.5 s {max(lates):.2e} rad"
    )
    assert max(finals_without) > 1e-2, "the uncertainty must leave offsets without the estimate"
    assert max(finals) <= 1e-4
    assert max(lates) <= 3e-3


def test_with_both_features_off_the_current_input_is_ignored():
    """limit_current and estimate_disturbance off: the command ignores i_meas, and d_hat is 0."""
    off = {**THESIS_X_HAT0, "limit_current": False, "estimate_disturbance": False}
    wired = closed_loop(None, off, mode="motor", step=1e-3, stop_time=1.0)
    unwired = closed_loop(None, {**off, "current_measured": False}, mode="motor", step=1e-3, stop_time=1.0)
    for name in ("ctrl.V[1]", "ctrl.V[2]", "ctrl.q_hat[3]", "q[1]"):
        assert np.array_equal(wired[name], unwired[name]), name
    assert not np.any(joint_matrix(wired, "ctrl.d_hat"))
