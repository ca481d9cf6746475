"""ArmPlant as a Model Exchange FMU, integrated by fmpy's CVode, against its own Co-Simulation
result, in both input modes (motor mode with a saturated voltage)."""

import numpy as np
import pytest
from fmpy import simulate_fmu
from support import PLANT, require, vec

CASES = {
    "torque": {"actuator_mode": 1, "tau[1]": 0.3, "tau[2]": -0.2, "tau[3]": 0.05},
    "motor-saturated": {"actuator_mode": 0, "V[1]": 14.0, "V[2]": -5.0, "V[3]": 3.0},
}


@pytest.mark.parametrize("case", CASES.values(), ids=CASES.keys())
def test_model_exchange_agrees_with_co_simulation(case):
    common = dict(
        start_values={"q0[3]": 0.5, "qd0[1]": 0.3, **case},
        output=vec("q") + vec("qd") + vec("i"),
        stop_time=2.0,
        output_interval=0.01,
    )
    me = simulate_fmu(str(require(PLANT)), fmi_type="ModelExchange", relative_tolerance=1e-10, **common)
    cs = simulate_fmu(str(require(PLANT)), fmi_type="CoSimulation", **common)
    assert len(me) == len(cs) == 201
    diff = max(np.abs(me[n] - cs[n]).max() for n in vec("q"))
    print(f"{case}: max |q_ME - q_CS| = {diff:.2e} rad")
    assert diff <= 1e-7
    assert np.abs(me["q[1]"]).max() > 0.01, "the arm must move"
    if case["actuator_mode"] == 0:
        assert me["i[1]"][-1] == pytest.approx(cs["i[1]"][-1], abs=1e-6)
