"""The unchanged SdreController FMU drives a plant FMU that shares no code with ours: the bare arm
written in numpy from docs/model.md and packaged with pythonfmu (tests/third_party/)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from armsim.cosim import closed_loop, joint_matrix

SCRIPT = Path(__file__).parent / "third_party" / "arm_python_plant.py"
FULL_STATE = {"use_observer": False, **{f"measured[{k}]": True for k in range(1, 7)}}


@pytest.fixture(scope="module")
def python_plant(tmp_path_factory):
    out = tmp_path_factory.mktemp("pythonfmu")
    subprocess.run(
        [sys.executable, "-m", "pythonfmu", "build", "-f", str(SCRIPT), "-d", str(out)],
        check=True,
        capture_output=True,
        cwd=out,
    )
    return out / "ArmPythonPlant.fmu"


def test_controller_tracks_a_quintic_on_a_third_party_plant(python_plant):
    r = closed_loop(
        controller_params=FULL_STATE, mode="torque", step=1e-4, stop_time=3.0, plant_fmu=python_plant
    )
    err = np.abs(joint_matrix(r, "q") - joint_matrix(r, "ctrl.q_ref")).max(axis=1)
    print(f"third-party plant: max |q - q_ref| {err.max():.3e} rad, at 3 s {err[-1]:.3e} rad")
    assert err.max() <= 1e-5
    assert err[-1] <= 1e-6
    assert np.abs(joint_matrix(r, "q")[-1] - np.pi / 6).max() < 1e-6
