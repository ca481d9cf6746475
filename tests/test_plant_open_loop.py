"""The thesis's open-loop case (Figure 17) through fmpy.simulate_fmu."""

import math

import numpy as np
import pytest
from fmpy import simulate_fmu
from support import PLANT, require, vec

# Static potential energy of the hanging arm: -g Σ_j (m_j a_j + l_j Σ_{k>j} m_k).
M, L = 0.275, 0.157
REST_ENERGY = -9.81 * (M * L / 2 + 2 * L * M + M * L / 2 + L * M + M * L / 2)


@pytest.mark.parametrize("mode", [1, 0], ids=["torque", "motor-shorted"])
def test_damped_swing_back_to_rest(mode):
    result = simulate_fmu(
        str(require(PLANT)),
        start_values={"q0[3]": math.pi / 6, "actuator_mode": mode},
        output=vec("q") + vec("qd") + ["energy"],
        stop_time=20.0,
        output_interval=2e-3,
    )
    q = np.column_stack([result[n] for n in vec("q")])
    qd = np.column_stack([result[n] for n in vec("qd")])
    energy = result["energy"]
    assert q[0, 2] == pytest.approx(math.pi / 6)
    # Joint 3 falls back (with mu = 0.15 N.m.s/rad the swing is overdamped) and drags the other
    # joints along through the coupling.
    assert q[:, 2].min() < 1e-3
    assert np.abs(q[:, 0]).max() > 1e-3 and np.abs(q[:, 1]).max() > 1e-3
    # It never gains energy, and it ends at rest, hanging down.
    rises = np.diff(energy)
    assert rises.max() <= 1e-12, f"energy rose by {rises.max():.3e} J"
    assert np.abs(q[-1]).max() < 1e-3 and np.abs(qd[-1]).max() < 1e-3
    assert energy[-1] == pytest.approx(REST_ENERGY, abs=1e-4)
    print(
        f"mode {mode}: final |q| {np.abs(q[-1]).max():.2e} rad,"
        f" E(0) - E(end) = {energy[0] - energy[-1]:.4f} J"
    )
