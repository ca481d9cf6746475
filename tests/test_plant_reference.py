"""ArmPlant against an independent sympy/scipy model, and independence from the step size."""

import math

import numpy as np
import pytest
from reference_model import ReferenceArm
from support import Slave, vec

H = 0.01
STEPS = 200  # 2 s


def torque_inputs():
    return [
        [0.4 * math.sin(2.0 * t), -0.3 * math.cos(3.0 * t), 0.2 * math.sin(5.0 * t + 1.0)]
        for t in (j * H for j in range(STEPS))
    ]


def voltage_inputs():
    # Amplitude 15 V: every motor spends part of the run saturated at ±12 V.
    return [[15.0 * math.sin(3.0 * t + k) for k in range(3)] for t in (j * H for j in range(STEPS))]


def run_fmu(params, inputs, h=H, hold=1):
    """Runs ArmPlant with inputs[j] held for `hold` steps of size h; returns q at each input change."""
    plant = Slave().initialize(params)
    name = "V" if params.get("actuator_mode", 0) == 0 else "tau"
    q = [plant.get(vec("q"))]
    for u in inputs:
        plant.set(dict(zip(vec(name), u, strict=True)))
        for _ in range(hold):
            plant.step(h)
        q.append(plant.get(vec("q")))
    plant.free()
    return np.array(q)


@pytest.mark.parametrize(
    "mode, inputs",
    [(1, torque_inputs()), (0, voltage_inputs())],
    ids=["torque", "motor-with-saturation"],
)
def test_agrees_with_independent_model(mode, inputs):
    q0 = [0.3, -0.5, 0.8]
    qd0 = [0.0, 1.0, -0.5]
    params = {"actuator_mode": mode, **dict(zip(vec("q0"), q0, strict=True))}
    params.update(dict(zip(vec("qd0"), qd0, strict=True)))
    fmu_q = run_fmu(params, inputs)
    ref = ReferenceArm(motors=(mode == 0))
    x0 = q0 + qd0 + ([0.0] * 3 if mode == 0 else [])
    ref_q = ref.simulate(x0, inputs, H)[:, 0:3]
    err = np.abs(fmu_q - ref_q).max()
    print(f"max |q_fmu - q_ref| over 2 s ({'motor' if mode == 0 else 'torque'} mode): {err:.3e} rad")
    assert err <= 1e-6
    if mode == 0:
        assert np.abs(np.array(inputs)).max() > 12.0, "the test must exercise the saturation"


def test_result_does_not_depend_on_the_communication_step():
    params = {"actuator_mode": 0, "q0[1]": 0.4, "q0[3]": -0.6}
    inputs = voltage_inputs()
    coarse = run_fmu(params, inputs, h=0.01)
    fine = run_fmu(params, inputs, h=0.001, hold=10)
    diff = np.abs(coarse - fine).max()
    print(f"max |q(10 ms steps) - q(1 ms steps)| over 2 s: {diff:.3e} rad")
    assert diff <= 1e-7
    assert np.abs(coarse).max() > 0.1, "the arm must actually move"
