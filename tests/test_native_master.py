"""The native Rust master (fmu-master, on the rust-fmi importer) against the fmpy master: the
same FMUs, parameters and calling order through two independent importers."""

import subprocess

import numpy as np
import pytest
from support import CONTROLLER, PLANT, ROOT, require

from armsim.cosim import closed_loop, joint_matrix, vec

MASTER = ROOT / "target" / "release" / "arm-master"
X_HAT0 = [0.1, 0.05, 0.1, 0.05, 0.1, 0.05]


def native(tmp_path, mode, step, stop_time, controller_params):
    if not MASTER.exists():
        pytest.fail(f"{MASTER} is missing: cargo build --release -p fmu-master (./test.sh does)")
    out = tmp_path / f"native-{mode}.csv"
    cmd = [str(MASTER), "--plant", str(require(PLANT)), "--controller", str(require(CONTROLLER))]
    cmd += ["--mode", mode, "--step", str(step), "--stop-time", str(stop_time), "--out", str(out)]
    for name, value in controller_params.items():
        cmd += ["--controller-param", f"{name}={value!r}"]
    run = subprocess.run(cmd, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    print(run.stderr.strip().splitlines()[-1])
    data = np.genfromtxt(out, delimiter=",", names=True, deletechars="")
    return data


@pytest.mark.parametrize("mode, step", [("motor", 1e-3), ("torque", 1e-4)])
def test_native_master_agrees_with_fmpy(tmp_path, mode, step):
    params = {f"x_hat0[{k + 1}]": v for k, v in enumerate(X_HAT0)} if mode == "motor" else {}
    if mode == "torque":
        params = {"use_observer": 0, **{f"measured[{k}]": 1 for k in range(1, 7)}}
    stop = 3.0 if mode == "motor" else 1.0
    data = native(tmp_path, mode, step, stop, params)
    fmpy_params = {k: (bool(v) if k.startswith(("use_", "measured")) else v) for k, v in params.items()}
    ref = closed_loop(controller_params=fmpy_params, mode=mode, step=step, stop_time=stop)
    q_native = np.column_stack([data[n] for n in vec("q")])
    q_fmpy = joint_matrix(ref, "q")
    assert q_native.shape == q_fmpy.shape
    diff = np.abs(q_native - q_fmpy).max()
    cmd = "V" if mode == "motor" else "tau"
    u_diff = np.abs(
        np.column_stack([data[f"ctrl.{n}"] for n in vec(cmd)]) - joint_matrix(ref, f"ctrl.{cmd}")
    ).max()
    print(f"{mode}: max |q_native - q_fmpy| = {diff:.1e} rad, max command difference {u_diff:.1e}")
    assert diff <= 1e-12
    assert np.abs(q_native).max() > 0.1, "the arm must move"
