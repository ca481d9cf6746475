"""SdreController driving ArmPlant: quintic tracking within the motors' limits (issue bounds)."""

import math

import numpy as np
import pytest

from armsim.cosim import closed_loop, joint_matrix, vec
from armsim.run import estimation_error, settling_time, tracking_error

PI6 = math.pi / 6
FULL_STATE = {"use_observer": False, **{f"measured[{k}]": True for k in range(1, 7)}}
X_HAT0 = [0.1, 0.05, 0.1, 0.05, 0.1, 0.05]
THESIS_X_HAT0 = {f"x_hat0[{k + 1}]": v for k, v in enumerate(X_HAT0)}


@pytest.mark.parametrize("table5_set", [1, 2, 3, 4])
def test_torque_mode_table5(table5_set):
    goal = [PI6 if table5_set in (4, k) else 0.0 for k in (1, 2, 3)]
    r = closed_loop(
        controller_params={**FULL_STATE, **dict(zip(vec("q_goal"), goal, strict=True))},
        mode="torque",
        step=1e-4,
        stop_time=3.0,
    )
    err = tracking_error(r)
    print(f"set {table5_set}: max |q - q_ref| = {err.max():.3e} rad, at 3 s {err[-1]:.3e} rad")
    assert np.abs(joint_matrix(r, "q")[-1] - goal).max() < 1e-6
    assert err.max() <= 1e-5
    assert err[-1] <= 1e-6
    assert r["ctrl.riccati_residual"].max() <= 1e-10


def test_motor_mode_set4_full_state_within_the_motor_limits():
    r = closed_loop(controller_params=FULL_STATE, mode="motor", step=1e-3, stop_time=3.0)
    err = tracking_error(r)
    v_max = np.abs(joint_matrix(r, "V_applied")).max()
    v_cmd = np.abs(joint_matrix(r, "ctrl.V")).max()
    i_max = np.abs(joint_matrix(r, "i")).max()
    print(f"motor set 4: max error {err.max():.3e} rad, |V| {v_max:.2f} V, |i| {i_max:.3f} A")
    assert err.max() <= 2e-4
    assert v_cmd <= 12.0 and v_max <= 12.0
    assert i_max <= 1.44


MASKS = {
    "positions only": [1, 0, 1, 0, 1, 0],
    "all but theta1'": [1, 0, 1, 1, 1, 1],
    "all but theta2'": [1, 1, 1, 0, 1, 1],
    "all but theta1' and theta2'": [1, 0, 1, 0, 1, 1],
}


@pytest.mark.parametrize("design", [0, 1], ids=["sampled", "continuous"])
@pytest.mark.parametrize("mask", MASKS.values(), ids=MASKS.keys())
def test_motor_mode_with_the_observer(mask, design):
    # The thesis's observer test: without the disturbance estimate (docs/model.md 12).
    params = {
        **THESIS_X_HAT0,
        **{f"measured[{k + 1}]": bool(m) for k, m in enumerate(mask)},
        "design": design,
        "estimate_disturbance": False,
    }
    r = closed_loop(controller_params=params, mode="motor", step=1e-3, stop_time=3.0)
    t = r["time"]
    est = estimation_error(r)
    settle = settling_time(t, est, 1e-3)
    late = tracking_error(r)[t >= 0.5].max()
    print(
        f"mask {mask}, design {design}: estimate within 1e-3 from {settle:.3f} s, after 0.5 s {late:.3e} rad"
    )
    if design == 1:
        assert est[0] == pytest.approx(0.1)
    else:
        # The sampled design has already corrected the estimate with the first sample: the
        # angles' error is smaller (and the speeds' has jumped, as the steady-state gain reads
        # part of the angle error as a speed error).
        q_err = np.abs(joint_matrix(r, "q") - joint_matrix(r, "ctrl.q_hat"))[0].max()
        assert 0.0 < q_err < 0.1
    assert settle <= 0.25
    assert late <= 1e-3
    assert np.abs(joint_matrix(r, "ctrl.V")).max() <= 12.0


def uncertainty_sweep(controller_params):
    """Worst max and final tracking error over seeds 1..20 (motor mode, observer on, set 4)."""
    peaks, finals = [], []
    for seed in range(1, 21):
        r = closed_loop(
            plant_params={"uncertainty": 0.2, "uncertainty_seed": seed},
            controller_params=controller_params,
            mode="motor",
            step=1e-3,
            stop_time=3.0,
        )
        err = tracking_error(r)
        assert np.all(np.isfinite(err)) and err.max() < 0.1, f"seed {seed} diverged"
        assert np.abs(joint_matrix(r, "V_applied")).max() <= 12.0
        assert np.abs(joint_matrix(r, "ctrl.V")).max() <= 12.0
        peaks.append(err.max())
        finals.append(err[-1])
    return max(peaks), max(finals), float(np.median(peaks))


# Observer speed weights that dominate more than docs/interface.md's default 1e4 (see the test below).
STIFF_SPEED_OBSERVER = {f"Q_obs[{k}]": 1e6 for k in (2, 4, 6)}


def test_parametric_uncertainty_twenty_seeds():
    """±20 % uncertainty, 20 seeds, motor mode, observer on (positions only), set 4.

    With the default observer weights Q_obs = (1, 1e4, …) the worst seed reaches 3.8e-2 rad:
    under model error d the observer's steady state has a speed bias (l1/l2)·d (l1/l2 ≈ 0.017 s
    for these weights), which the controller's speed gain turns into torque. With speed weights
    1e6 the bias is four times smaller and every seed stays within the 2e-2 bound."""
    # Without the disturbance estimate, the thesis's controller (docs/model.md 12 removes the offset).
    peak, final, median = uncertainty_sweep({**STIFF_SPEED_OBSERVER, "estimate_disturbance": False})
    print(f"Q_obs speeds 1e6: worst max error {peak:.3e} rad, worst final {final:.3e}, median {median:.3e}")
    assert peak <= 2e-2
    assert final > 1e-4, "a perturbed plant should leave a visible offset (no integral action)"
    peak, final, median = uncertainty_sweep({"estimate_disturbance": False})
    print(f"default Q_obs: worst max error {peak:.3e} rad, worst final {final:.3e}, median {median:.3e}")
    assert peak <= 5e-2  # regression guard for the default weights (measured 3.75e-2)


def test_table4_fixed_point_torque_mode():
    goal = [PI6, math.pi / 4, math.pi / 3]
    params = {
        **FULL_STATE,
        "reference_mode": 1,
        **dict(zip(vec("q_ref_in"), goal, strict=True)),
        **dict(zip(vec("Q", 6), [150, 1, 150, 1, 100, 1], strict=True)),
        **dict(zip(vec("R"), [0.1] * 3, strict=True)),
    }
    r = closed_loop(controller_params=params, mode="torque", step=1e-4, stop_time=1.5)
    t = r["time"]
    q = joint_matrix(r, "q")
    rel = (np.abs(q - goal) / np.abs(goal)).max(axis=1)
    settle = settling_time(t, rel, 0.01)
    peak_tau = np.abs(joint_matrix(r, "ctrl.tau")).max(axis=0)
    print(
        f"Table 4: settles within 1 % at {settle:.3f} s;"
        f" peak |tau| = {np.round(peak_tau, 2)} N.m (motor peak 2.3)"
    )
    assert settle <= 0.6
    assert peak_tau.max() > 2.3, "the thesis's point: a step demands far more than the motors give"


def test_cartesian_goal_through_the_inverse_kinematics():
    goal = np.array([0.4, -0.3, 0.2])  # joint angles whose tip pose becomes the goal (elbow -1)
    phi = np.cumsum(goal)
    x, y = 0.157 * np.sin(phi).sum(), -0.157 * np.cos(phi).sum()
    tip = {"target_space": 1, "tip_goal_x": x, "tip_goal_y": y, "tip_goal_phi": phi[-1]}
    for elbow in (-1, 1):
        r = closed_loop(controller_params={**FULL_STATE, **tip, "elbow": elbow}, step=1e-3, stop_time=2.5)
        end = {n: r[n][-1] for n in ("tip_x", "tip_y", "tip_phi")}
        miss = max(abs(end["tip_x"] - x), abs(end["tip_y"] - y), abs(end["tip_phi"] - phi[-1]))
        q_end = joint_matrix(r, "q")[-1]
        print(f"elbow {elbow:+d}: final joints {np.round(q_end, 4)}, tip pose off by {miss:.2e}")
        assert miss < 1e-6
        if elbow == -1:
            assert np.abs(q_end - goal).max() < 1e-6
        else:
            assert q_end[1] > 0, "the other elbow branch"


def test_one_controller_fmu_drives_both_actuator_modes():
    torque = closed_loop(controller_params=FULL_STATE, mode="torque", step=1e-4, stop_time=2.5)
    motor = closed_loop(controller_params=FULL_STATE, mode="motor", step=1e-3, stop_time=2.5)
    assert tracking_error(torque).max() <= 1e-5
    assert tracking_error(motor).max() <= 2e-4
    assert np.abs(motor["ctrl.V[1]"]).max() > 0.1 and np.all(torque["ctrl.V[1]"] == 0.0)
