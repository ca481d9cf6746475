"""`command_delay` = 1 (docs/model.md 13): the controller for a Jacobi master, which hands the
plant the command read before the point's measurements were set, so the command reaches the
plant one step late. With the delay the controller makes the command of t_k at the step into
t_k, from y_(k-1) and the state predicted with the command already sent: the command then no
longer depends on the point's inputs, and a Jacobi master and one in docs/interface.md's order
drive the same loop, bit for bit.

The Jacobi coupling here is armsim's emulation (`coupling="jacobi"`); tests/test_engines.py runs
the engines that couple so. Errors are max |q - q_ref| over the joints; the reference is the
default scenario's (thesis Table 5 set 4)."""

import numpy as np
import pytest
from support import CONTROLLER, Slave, vec
from test_closed_loop import FULL_STATE, THESIS_X_HAT0

from armsim.cosim import closed_loop
from armsim.run import tracking_error


def run(params, coupling, step=1e-3, mode="motor"):
    return closed_loop(None, params, mode=mode, step=step, coupling=coupling, abort_error=1.0)


@pytest.mark.parametrize(
    ("case", "params"),
    [("full state", FULL_STATE), ("observer", THESIS_X_HAT0), ("continuous", {**FULL_STATE, "design": 1})],
)
def test_with_the_delay_a_jacobi_master_drives_the_same_loop(case, params):
    delayed = {**params, "command_delay": 1}
    jacobi, sequential = run(delayed, "jacobi"), run(delayed, "sequential")
    for name in [*vec("q"), *vec("V_applied"), "ctrl.V[1]", "ctrl.q_hat[2]"]:
        assert np.array_equal(jacobi[name], sequential[name]), f"{case}: {name}"


# (case, controller parameters, step, bound on the max error, bound on the final error) in a
# Jacobi master with the delay; without it the same runs end far off (the second test).
JACOBI_ROWS = [
    ("full state, 1 ms", FULL_STATE, 1e-3, 5e-5, 1e-9),
    ("full state, 10 ms", FULL_STATE, 1e-2, 5e-4, 1e-9),
    ("continuous design, 1 ms", {**FULL_STATE, "design": 1}, 1e-3, 5e-5, 1e-9),
    ("observer, 1 ms", THESIS_X_HAT0, 1e-3, 2.5e-2, 1e-9),
]


@pytest.mark.parametrize(("case", "params", "step", "max_bound", "final_bound"), JACOBI_ROWS)
def test_a_jacobi_master_tracks_with_the_delay(case, params, step, max_bound, final_bound):
    err = tracking_error(run({**params, "command_delay": 1}, "jacobi", step))
    undelayed = tracking_error(run(params, "jacobi", step))
    late = int(round(0.5 / step))
    print(
        f"{case}: with the delay max {err.max():.3e} final {err[-1]:.1e} after 0.5 s {err[late:].max():.2e};"
        f" without it max {undelayed.max():.3e} final {undelayed[-1]:.1e} after 0.5 s"
        f" {undelayed[late:].max():.2e} rad"
    )
    assert len(err) == round(3.0 / step) + 1, "the run diverged"
    assert err.max() <= max_bound
    assert err[-1] <= final_bound
    if case != "full state, 1 ms":  # the sampled design at 1 ms is robust to the lag (1.7e-5)
        assert undelayed[late:].max() > 5 * err[late:].max(), "without the delay the lag costs more"


def test_the_observer_case_keeps_its_figures():
    # The delay costs the default scenario little in docs/interface.md's own order either.
    plain = tracking_error(run(THESIS_X_HAT0, "sequential"))
    delayed = tracking_error(run({**THESIS_X_HAT0, "command_delay": 1}, "sequential"))
    print(
        f"observer: max {plain.max():.3e} -> {delayed.max():.3e}, final {plain[-1]:.1e} -> {delayed[-1]:.1e}"
    )
    assert delayed.max() <= 1.15 * plain.max()
    assert delayed[-1] <= 1e-9


def test_the_delayed_command_does_not_follow_the_points_inputs():
    s = Slave(CONTROLLER, "delayed").initialize({**FULL_STATE, "command_delay": 1})
    first = s.get(vec("V"))
    s.set({"q_meas[1]": 0.2})
    assert s.get(vec("V")) != first, "the first point's command is made from its inputs"
    s.step(1e-3)
    command = s.get(vec("V"))
    for value in (0.3, -0.1):
        s.set({"q_meas[1]": value, "qd_meas[2]": value})
        assert s.get(vec("V")) == command
    s.free()
