"""SdreController on its own: interface, refused parameters, direct feedthrough, FMU states."""

import math

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from support import CONTROLLER, FMI_ERROR, MOTOR_PARAMETERS, Slave, description, require, vec

INPUTS = (
    vec("q_meas") + vec("qd_meas") + vec("q_ref_in") + vec("qd_ref_in") + vec("qdd_ref_in") + vec("i_meas")
)
OUTPUTS = (
    vec("V") + vec("tau") + vec("q_hat") + vec("qd_hat") + vec("q_ref") + vec("qd_ref") + vec("qdd_ref")
) + ["riccati_residual", "gain_fallbacks", "controllable", "observable"]
PARAMETERS = (
    ["output_mode", "use_observer", "reference_mode", "t_start", "t_final", "target_space"]
    + vec("Q", 6) + vec("R") + vec("measured", 6) + vec("Q_obs", 6) + vec("R_obs", 6) + vec("x_hat0", 6)
    + vec("q_start") + vec("q_goal") + vec("qd_start") + vec("qd_goal") + vec("qdd_start") + vec("qdd_goal")
    + ["tip_goal_x", "tip_goal_y", "tip_goal_phi", "elbow", "gain_update_every"]
    + ["design", "sample_time", "limit_current", "current_measured"]
    + vec("m") + vec("l") + vec("cm") + vec("I") + vec("mu")
    + ["g"] + MOTOR_PARAMETERS
)  # fmt: skip
FULL_STATE = {"use_observer": False, **{f"measured[{k}]": True for k in range(1, 7)}}


def controller(**params):
    s = Slave(CONTROLLER)
    s.fmu.setupExperiment(startTime=0.0)
    s.set(params)
    s.fmu.enterInitializationMode()
    return s


def test_validation_and_interface():
    assert validate_fmu(str(require(CONTROLLER))) == []
    md = description(CONTROLLER)
    by_name = {v.name: v for v in md.modelVariables}
    for name in INPUTS:
        assert by_name[name].causality == "input", name
    for name in OUTPUTS:
        assert by_name[name].causality == "output", name
    for name in PARAMETERS:
        assert by_name[name].causality == "parameter", name
    assert [float(by_name[n].start) for n in vec("Q", 6)] == [2000, 1, 315, 1, 215, 1]
    assert [by_name[n].start for n in vec("measured", 6)] == ["true", "false"] * 3
    assert by_name["gain_fallbacks"].type == "Integer" and by_name["observable"].type == "Boolean"
    deps = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
    assert deps["V[1]"] == set(INPUTS), "commands are direct feedthrough of the measurements"
    assert deps["tau[1]"] == set(INPUTS) - set(vec("i_meas")), "the currents limit the voltage only"
    assert deps["q_ref[2]"] == {"q_ref_in[2]"}


@pytest.mark.parametrize(
    "params, expected",
    [
        ({"R[2]": 0.0}, "R[2] = 0"),
        ({"Q[3]": -1.0}, "Q[3] = -1"),
        ({"R_obs[1]": 0.0}, "R_obs[1] = 0"),
        ({f"measured[{k}]": False for k in range(1, 7)}, "at least one measured state"),
        ({"use_observer": False}, "needs all six states measured"),
        ({"t_final": 0.0}, "t_final = 0 must be after t_start = 0"),
        ({"target_space": 1, "tip_goal_x": 0.6, "tip_goal_y": 0.0}, "out of reach"),
        ({"target_space": 1, "elbow": 0}, "elbow = 0"),
        # Each structure's goal has its own parameters (one way to set each quantity).
        ({"target_space": 1, "tip_goal_z": 0.1}, "tip_goal_z = 0.1 is set, but the goal of structure = 0"),
        (
            {"structure": 1, "target_space": 1, "tip_goal_phi": 1.0},
            "tip_goal_phi = 1 is set, but the goal of structure = 1",
        ),
        # The default chain (the thesis's arm in URDF's frame) is planar: no goal point for it.
        ({"structure": 1, "target_space": 1}, "target_space = 1 with a planar chain"),
        ({"m[1]": -1.0}, "m[1] = -1"),
        ({"L_a[2]": 0.0}, "L_a[2] = 0"),
        ({"gain_update_every": 0}, "gain_update_every = 0"),
        ({"command_delay": 2}, "command_delay = 2"),
        ({"command_delay": 1, "current_measured": True}, "set current_measured = false"),
        ({"x_hat0[2]": math.nan}, "x_hat0[2] = NaN"),
    ],
)
def test_inconsistent_parameters_are_refused_with_a_message(params, expected):
    s = controller(**params)
    with pytest.raises(FMICallException) as e:
        s.fmu.exitInitializationMode()
    assert e.value.status == FMI_ERROR
    assert any(expected in m for m in s.errors()), s.errors()
    s.free()


def test_unreachable_goal_message_gives_the_reach():
    s = controller(target_space=1, tip_goal_x=0.6, tip_goal_y=0.0, tip_goal_phi=0.0)
    with pytest.raises(FMICallException):
        s.fmu.exitInitializationMode()
    assert "links 1 and 2 reach only 0.0000 m to 0.3140 m" in s.errors()[-1]
    s.free()


def test_commands_follow_the_measurements_without_a_step():
    s = controller(**FULL_STATE, output_mode=1)
    s.fmu.exitInitializationMode()
    tau0 = s.get(vec("tau"))
    s.set({"q_meas[1]": 0.2})
    tau1 = s.get(vec("tau"))
    assert tau1[0] < tau0[0] - 1.0, "a position error must produce a restoring torque at once"
    assert s.get(vec("q_hat")) == [0.2, 0.0, 0.0]
    assert s.get1("riccati_residual") < 1e-10 and s.get1("controllable")
    assert s.get1("gain_fallbacks") == 0
    s.free()


def test_rollback_reproduces_the_commands_bit_for_bit():
    s = controller(**{"x_hat0[1]": 0.1})
    s.fmu.exitInitializationMode()

    def run(steps):
        rows = []
        for j in range(steps):
            s.set({"q_meas[1]": 0.001 * j, "q_meas[3]": -0.002 * j})
            rows.append(s.get(vec("V") + vec("q_hat") + vec("qd_hat") + ["riccati_residual"]))
            s.step(1e-3)
        return rows

    run(3)
    t, state = s.time, s.fmu.getFMUstate()
    first = run(10)
    s.fmu.setFMUstate(state)
    s.time = t
    assert run(10) == first
    blob = s.fmu.serializeFMUstate(state)
    restored = s.fmu.deSerializeFMUstate(blob)
    s.fmu.setFMUstate(restored)
    s.time = t
    assert run(10) == first
    s.free()


@pytest.mark.parametrize("every", [1, 3])
def test_a_point_read_again_with_new_inputs_updates_the_gains_once(every):
    """Setting the measurements again at a point and reading again recomputes from the gains
    committed at the start of the point: the same bits as an instance that saw only the last
    measurements, at update points and between them; a rollback taken between the read and the
    step (the point's update made but not committed) continues bit for bit."""
    params = {"x_hat0[1]": 0.1, "gain_update_every": every}
    watched = vec("V") + vec("q_hat") + vec("qd_hat") + ["riccati_residual"]
    plain, retried = controller(**params), controller(**params)
    for s in (plain, retried):
        s.fmu.exitInitializationMode()

    def measurement(j):
        return {"q_meas[1]": 0.001 * j, "q_meas[2]": 0.0005 * j, "q_meas[3]": -0.002 * j}

    def point(s, j, decoy):
        if decoy:
            s.set({"q_meas[1]": 0.3, "q_meas[2]": -0.2, "q_meas[3]": 0.1})
            s.get(watched)
        s.set(measurement(j))
        return s.get(watched) + [s.get1("gain_fallbacks")]

    rows_plain, rows_retried = [], []
    snapshot = None
    for j in range(12):
        rows_plain.append(point(plain, j, decoy=False))
        rows_retried.append(point(retried, j, decoy=True))
        if j == 7:
            snapshot = (retried.time, retried.fmu.getFMUstate())
        plain.step(1e-3)
        retried.step(1e-3)
    assert rows_retried == rows_plain
    t, state = snapshot
    retried.fmu.setFMUstate(state)
    retried.time = t
    retried.step(1e-3)
    again = []
    for j in range(8, 12):
        again.append(point(retried, j, decoy=True))
        retried.step(1e-3)
    assert again == rows_plain[8:]
    plain.free()
    retried.free()
