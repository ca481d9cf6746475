"""The sampled-data design (docs/model.md 10, the default `design` = 0): both FMUs in one loop at
the communication steps tools use, against the bounds of the issue that asked for it, and the
continuous design (`design` = 1) where the two are compared.

Max errors are max |q - q_ref| over the joints and 3 s; "settle" is the time from which the
estimation error (max over the six states) stays below 1e-3, "late" the max tracking error after
0.5 s. The reference is thesis Table 5 set 4 (all joints to pi/6 along a 2 s quintic)."""

import math

import numpy as np
import pytest
from support import CONTROLLER, PLANT, Slave, vec
from test_closed_loop import FULL_STATE, THESIS_X_HAT0

from armsim.cosim import closed_loop, joint_matrix
from armsim.run import estimation_error, settling_time, tracking_error

CONTINUOUS = {"design": 1}


# The design itself, without the disturbance estimate (its figures are tests/test_disturbance.py's).
PLAIN = {"estimate_disturbance": False}


def run(mode, step, observer, design=0, stop_time=3.0, plant=None, extra=None):
    params = {**(THESIS_X_HAT0 if observer else FULL_STATE), "design": design, **PLAIN, **(extra or {})}
    return closed_loop(plant, params, mode=mode, step=step, stop_time=stop_time, abort_error=1.0)


# (mode, step, bound on the max error) with every state measured, no observer.
FULL_STATE_ROWS = [("torque", 1e-3, 2e-5), ("torque", 1e-2, 1e-3), ("motor", 1e-2, 5e-4)]


@pytest.mark.parametrize(("mode", "step", "bound"), FULL_STATE_ROWS)
def test_full_state_tracking_at_a_tools_step(mode, step, bound):
    r = run(mode, step, observer=False)
    err = tracking_error(r)
    print(
        f"{mode} {step * 1e3:g} ms, full state: max error {err.max():.3e} rad (bound {bound:g}),"
        f" final {err[-1]:.1e}"
    )
    assert r["time"][-1] == pytest.approx(3.0), "the run diverged"
    assert err.max() <= bound
    assert err[-1] <= 1e-9
    assert r["ctrl.riccati_residual"].max() <= 1e-10
    assert r["ctrl.gain_fallbacks"][-1] == 0


# (mode, step, bound on the settling time, bound on the tracking error after 0.5 s): the observer
# on with positions only, started from the thesis's wrong estimate.
OBSERVER_ROWS = [
    ("motor", 1e-3, 0.2, 1e-4),
    ("motor", 1e-2, 0.2, 1e-3),
    ("torque", 1e-3, 0.2, 2e-4),
    ("torque", 1e-2, 0.2, 1e-3),
]


@pytest.mark.parametrize(("mode", "step", "settle_bound", "late_bound"), OBSERVER_ROWS)
def test_observer_positions_only_at_a_tools_step(mode, step, settle_bound, late_bound):
    r = run(mode, step, observer=True)
    t = r["time"]
    settle = settling_time(t, estimation_error(r), 1e-3)
    late = tracking_error(r)[t >= 0.5].max()
    print(
        f"{mode} {step * 1e3:g} ms, observer: estimate within 1e-3 from {settle:.3f} s,"
        f" after 0.5 s {late:.3e} rad"
    )
    assert t[-1] == pytest.approx(3.0), "the run diverged"
    assert settle <= settle_bound
    assert late <= late_bound
    assert tracking_error(r)[-1] <= 1e-9
    assert r["ctrl.gain_fallbacks"][-1] == 0 and r["ctrl.observable"].all()


@pytest.mark.parametrize(("mode", "step"), [("torque", 1e-3), ("torque", 1e-2), ("motor", 1e-2)])
def test_the_continuous_design_does_not_track_there(mode, step):
    """The reason for the sampled design: the thesis's continuous design held over these steps
    diverges in torque mode and loses the path in motor mode."""
    err = tracking_error(run(mode, step, observer=False, design=1))
    print(f"{mode} {step * 1e3:g} ms, continuous design: max error {np.nanmax(err):.3e} rad")
    assert not np.all(np.isfinite(err)) or err.max() > 1e-2


def test_at_a_fine_step_the_sampled_design_is_as_good_as_the_continuous():
    """At 0.1 ms, torque mode, full state, the sampled design is no worse than the continuous
    design it tends to (within 5 %); its mean feed-forward over the step makes it better."""
    sampled = tracking_error(run("torque", 1e-4, observer=False)).max()
    continuous = tracking_error(run("torque", 1e-4, observer=False, design=1)).max()
    print(f"0.1 ms: sampled {sampled:.3e} rad, continuous {continuous:.3e} rad")
    assert sampled <= 1.05 * continuous


OTHER_ARM = {
    **dict(zip(vec("m"), (0.35, 0.30, 0.20), strict=True)),
    **dict(zip(vec("l"), (0.20, 0.15, 0.10), strict=True)),
    **dict(zip(vec("cm"), (0.45, 0.5, 0.55), strict=True)),
    **dict(zip(vec("I"), (1.2e-3, 6e-4, 1.9e-4), strict=True)),
}


def test_an_arm_with_other_parameters_tracks_at_1_ms():
    """A user's own arm (the controller's nominal model set to match), torque mode, quintic to
    (0.3, -0.2, 0.4) over 0.8 s: the continuous design diverges even at 0.1 ms."""
    goal = {**dict(zip(vec("q_goal"), (0.3, -0.2, 0.4), strict=True)), "t_final": 0.8}
    r = run("torque", 1e-3, observer=False, plant=OTHER_ARM, extra={**OTHER_ARM, **goal})
    err = tracking_error(r)
    print(f"other arm, 1 ms: max error {err.max():.3e} rad, final {err[-1]:.1e}")
    assert err.max() <= 1e-4 and err[-1] <= 1e-9


def loop(steps, controller_params, mode="torque", logging_on=False):
    """docs/interface.md's loop with a step that changes: `steps` is a list of (h, count)."""
    plant = Slave(PLANT, "plant").initialize({"actuator_mode": 1 if mode == "torque" else 0})
    ctrl = Slave(CONTROLLER, "controller", logging_on=logging_on)
    ctrl.initialize({"output_mode": 1 if mode == "torque" else 0, **controller_params})
    meas = vec("q_meas") + vec("qd_meas")
    command = vec("tau") if mode == "torque" else vec("V")
    errors = []
    for h, count in steps:
        for _ in range(count):
            ctrl.set(dict(zip(meas, plant.get(meas), strict=True)))
            plant.set(dict(zip(command, ctrl.get(command), strict=True)))
            q, q_ref = np.array(plant.get(vec("q"))), np.array(ctrl.get(vec("q_ref")))
            errors.append(np.abs(q - q_ref).max())
            plant.step(h)
            ctrl.step(h)
    return np.array(errors), plant, ctrl


@pytest.mark.parametrize("observer", [False, True], ids=["full state", "observer"])
def test_a_step_that_changes_during_the_run_stays_stable(observer):
    """1 ms for 1 s, then 5 ms to 3 s: the design follows the master's step; the first 5 ms step
    is taken with the gain designed for 1 ms. (Once the estimate has converged the two runs give
    the same figures.) The bound is the 10 ms rows' tighter one."""
    params = {**(THESIS_X_HAT0 if observer else FULL_STATE), **PLAIN}
    err, plant, ctrl = loop([(1e-3, 1000), (5e-3, 400)], params, logging_on=True)
    print(
        f"1 ms then 5 ms, {'observer' if observer else 'full state'}:"
        f" max error after 0.5 s {err[500:].max():.3e} rad, final {err[-1]:.1e}"
    )
    assert np.all(np.isfinite(err))
    assert err[500:].max() <= 2e-4
    assert err[-1] <= 1e-9
    # The master's step differs from sample_time (1 ms) from 1 s on: said once.
    said = [m for _, cat, m in ctrl.messages if "differs from sample_time" in m]
    assert len(said) == 1 and "0.005" in said[0]
    assert all(cat == "logEvents" for _, cat, m in ctrl.messages if "differs" in m)
    plant.free()
    ctrl.free()


def test_a_master_at_its_sample_time_is_not_told_anything():
    _, plant, ctrl = loop([(1e-3, 50)], FULL_STATE, logging_on=True)
    assert not [m for _, _, m in ctrl.messages if "sample_time" in m]
    plant.free()
    ctrl.free()


@pytest.mark.parametrize("design", [0, 1], ids=["sampled", "continuous"])
def test_the_command_uses_the_measurement_of_its_own_point(design):
    """With the observer on, the sampled design corrects the estimate with y_k before the
    command of t_k; the continuous design uses y_k only from the next step on."""
    # The observers alone (the disturbance estimate also reads y_k), in torque mode, whose
    # command does not saturate here.
    params = {"output_mode": 1, "design": design, **THESIS_X_HAT0, **PLAIN}
    ctrl = Slave(CONTROLLER, "controller").initialize(params)
    for _ in range(5):
        ctrl.step(1e-3)
    before = ctrl.get(vec("tau"))
    ctrl.set({"q_meas[1]": 0.05})
    after = ctrl.get(vec("tau"))
    moved = max(abs(a - b) for a, b in zip(before, after, strict=True))
    print(f"design {design}: a 0.05 rad measurement moves the command by {moved:.3e} N.m at its own point")
    if design == 0:
        assert moved > 0.1
    else:
        assert moved == 0.0
    ctrl.free()


@pytest.mark.parametrize(
    ("params", "expected"),
    [
        ({"design": 2}, "design = 2"),
        ({"sample_time": 0.0}, "sample_time"),
        ({"sample_time": -1e-3}, "sample_time"),
    ],
)
def test_a_bad_design_or_sample_time_is_refused_with_its_name(params, expected):
    ctrl = Slave(CONTROLLER, "controller")
    ctrl.fmu.setupExperiment(startTime=0.0)
    ctrl.set(params)
    ctrl.fmu.enterInitializationMode()
    with pytest.raises(Exception):  # noqa: B017, PT011 - fmpy raises its FMICallException
        ctrl.fmu.exitInitializationMode()
    assert any(expected in m for m in ctrl.errors()), ctrl.errors()
    ctrl.free()


def test_the_sampled_motor_loop_keeps_within_the_voltage_limit():
    r = run("motor", 1e-2, observer=False)
    assert np.abs(joint_matrix(r, "ctrl.V")).max() <= 12.0
    assert math.isfinite(r["energy"][-1])
