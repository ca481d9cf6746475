"""A plant that does not fit the controller's model is told so (armsim.identify's verdict,
armsim.run.lost_the_arm), and a pythonfmu plant cannot crash armsim (armsim.isolated).

The plants: tests/third_party/misfit_arm.py, a pythonfmu arm of the controller's structure or
another (joint-rate friction, a base yaw), whose module holds few references, so that a second
instance of it in one process fails (pythonfmu 0.7). Its runs are short (1 ms steps, 2 s + 1 s
of excitation) to keep the suite's cost to about a minute."""

import math
import operator
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from foreign import build_python_plant
from support import ROOT
from test_own_plant import OTHER_ARM, scenario

from armsim.__main__ import main as armsim
from armsim.masters import Limits
from armsim.run import abort_error, lost_the_arm, merit, nominal_constants, simulate, tracking_error
from armsim.scenario import load

LENGTHS = {"l": [0.157] * 3}
# The identification's runs on the pythonfmu arm: about 1 ms of wall time a step.
SHORT = ["--step", "1e-3", "--duration", "2", "--validation", "1", "--quiet"]


@pytest.fixture(scope="module")
def misfit_arm(tmp_path_factory) -> Path:
    return build_python_plant("misfit_arm.py", tmp_path_factory.mktemp("misfit"), uses="serial_chain.py")


def arm(tmp_path: Path, fmu: Path, name: str, **plant) -> Path:
    return scenario(tmp_path, name, "torque", {"fmu": str(fmu), **plant}, LENGTHS)


def residuals(report: str) -> tuple[float, float]:
    fit = float(report.split("relative residual ")[1].split(",")[0])
    validation = float(report.split("relative prediction residual ")[1].split()[0])
    return fit, validation


def test_the_test_plant_is_the_controller_s_model_in_its_planar_layout():
    """The plant's Newton–Euler against tests/third_party/arm_python_plant.py's Lagrangian in
    absolute angles (an independent derivation), and energy kept in the spatial layout."""
    sys.path.insert(0, str(ROOT / "tests" / "third_party"))
    from arm_python_plant import dynamics
    from serial_chain import frames, inverse_dynamics, mass_matrix

    m, length, cm, inertia = [0.3, 0.25, 0.2], [0.157] * 3, [0.5, 0.45, 0.4], [6e-4, 5e-4, 4e-4]
    rng = np.random.default_rng(3)
    for axis1 in ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0)):
        chain = {"axes": [axis1, (0.0, 0.0, 1.0), (0.0, 0.0, 1.0)], "m": m, "cm": cm, "inertia": inertia}
        chain["offsets"] = [(0.0, -x, 0.0) for x in length]
        for _ in range(5):
            q, qd = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3)
            at = frames(chain, q)
            mass = np.array(mass_matrix(chain, at))
            assert np.allclose(mass, mass.T, rtol=0, atol=1e-15) and np.all(np.linalg.eigvalsh(mass) > 0)
            bias = np.array(inverse_dynamics(chain, at, qd, (0.0,) * 3))
            if axis1[2] == 1.0:  # planar: the controller's model (no dissipation)
                tau = rng.normal(size=3)
                ours = np.linalg.solve(mass, tau - bias)
                theirs = dynamics(
                    q, qd, tau, np.array(m), np.array(length), np.array(cm) * length, inertia, 0 * q
                )
                assert np.allclose(ours, theirs, rtol=1e-12, atol=1e-12)
            else:  # spatial: q̇ᵀ(τ_bias − G) = ½ q̇ᵀ Ṁ q̇ (Ṁ − 2C skew), Ṁ by central differences
                h = 1e-6
                m_dot = (np.array(mass_matrix(chain, frames(chain, q + h * qd)))
                         - np.array(mass_matrix(chain, frames(chain, q - h * qd)))) / (2 * h)  # fmt: skip
                gravity = np.array(inverse_dynamics(chain, at, (0.0,) * 3, (0.0,) * 3))
                assert qd @ (bias - gravity) == pytest.approx(0.5 * qd @ m_dot @ qd, rel=1e-6)


def test_a_second_instance_in_one_process_fails_without_isolation(misfit_arm):
    """The trap armsim.isolated avoids: two instances of this plant, one after the other, in one
    process (pythonfmu 0.7's reference bug). In a child, so that a crash is its own."""
    code = (
        "import sys; from armsim.fmu import Fmu\n"
        "for n in range(2):\n"
        f"    f = Fmu({str(misfit_arm)!r}, 'plant'); f.initialize(); f.step(1e-3); f.free()\n"
        "    print('instance', n + 1, 'ok', flush=True)\n"
    )
    child = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert "instance 1 ok" in child.stdout
    assert child.returncode != 0 and "instance 2 ok" not in child.stdout, child.stdout


def test_identify_run_and_sweep_complete_on_a_plant_of_few_globals(misfit_arm, tmp_path, capsys):
    """The same plant in the controller's structure: identify (a fit and a validation run), run,
    and a sweep of two seeds on one worker, each instance in a process of its own."""
    path = arm(tmp_path, misfit_arm, "fits")
    table = tmp_path / "identified.toml"
    assert armsim(["identify", str(path), "--out", str(table), *SHORT]) == 0
    report = capsys.readouterr().out
    assert "does not fit" not in report and table.exists()
    fit, validation = residuals(report)
    print(f"the planar test arm, told its lengths: fit residual {fit:.2e}, validation {validation:.2e}")
    assert fit < 1e-4 and validation < 1e-4
    assert (
        armsim(["run", str(path), "--controller", str(table), "--out", str(tmp_path / "run"), "--quiet"]) == 0
    )
    path.write_text(path.read_text() + '[sweep]\nperturb = ["m"]\n')
    sweep = ["sweep", str(path), "--controller", str(table), "--runs", "2", "--workers", "1"]
    assert armsim([*sweep, "--out", str(tmp_path / "sweep"), "--backend", "fmpy"]) == 0
    rows = (tmp_path / "sweep" / "sweep.csv").read_text().splitlines()
    assert len(rows) == 3 and all(",ok," in row for row in rows[1:]), rows


def test_joint_rate_friction_is_a_misfit_with_its_evidence(misfit_arm, tmp_path, capsys):
    path = arm(tmp_path, misfit_arm, "joint-friction", friction=1)
    table = tmp_path / "identified.toml"
    assert armsim(["identify", str(path), "--out", str(table), *SHORT]) == 1
    out, err = capsys.readouterr()
    fit, validation = residuals(out)
    print(f"joint-rate friction: fit residual {fit:.2e}, validation {validation:.2e}")
    assert fit > 5e-2 and not table.exists()
    # The report comes first, then the verdict, its evidence and the causes in their order.
    assert out.index("condition number") < out.index("the plant does not fit the controller's model")
    assert "a rigid arm of this structure with viscous friction" in out and "above 5e-02" in out
    causes = ["the arm's layout", "the friction's form", "flexibility or backlash", "wrong stated lengths"]
    assert [out.index(c) for c in causes] == sorted(out.index(c) for c in causes)
    assert "np.float64" not in out + err
    assert "no table" in err


def test_accept_misfit_writes_the_table_and_says_so(tmp_path, capsys):
    """A misfit with a physical realization, made by a stricter threshold on ArmPlant (whose fit's
    residual is about 2e-6): refused by default, written with --accept-misfit."""
    path = scenario(tmp_path, "strict", "torque", OTHER_ARM, LENGTHS)
    table = tmp_path / "identified.toml"
    quick = ["--step", "5e-4", "--duration", "2", "--validation", "1", "--quiet", "--max-residual", "1e-9"]
    assert armsim(["identify", str(path), "--out", str(table), *quick]) == 1
    assert "--accept-misfit writes it anyway" in capsys.readouterr().err and not table.exists()
    assert armsim(["identify", str(path), "--out", str(table), *quick, "--accept-misfit"]) == 0
    assert "despite the misfit" in capsys.readouterr().err
    text = table.read_text()
    assert "WRITTEN DESPITE A MISFIT (--accept-misfit)" in text and "is above 1e-09" in text
    assert load(path, controller_file=table).controller["m[1]"] > 0


def test_an_excitation_the_controller_loses_is_stopped_and_reported(misfit_arm, tmp_path, capsys):
    """The anthropomorphic arm: the controller, told only the lengths, holds joint 1 (a base yaw
    of little inertia) as the planar model's pendulum and commands past the stated tau_peak
    within 0.2 s, whatever the amplitude; the run stops there, with the figures."""
    path = arm(tmp_path, misfit_arm, "anthropomorphic", layout=1)
    for amplitude in ("1", "0.2"):
        assert (
            armsim(
                ["identify", str(path), "--out", str(tmp_path / "x.toml"), *SHORT, "--amplitude", amplitude]
            )
            == 1
        )
        err = capsys.readouterr().err
        assert "the controller lost the arm during the excitation (fit run)" in err
        assert (
            "beyond the stated tau_peak = 2.3 N.m" in err
            and f"try a smaller --amplitude (now {amplitude})" in err
        )
        stopped = float(err.split("stopped at t = ")[1].split()[0])
        print(f"anthropomorphic arm, amplitude {amplitude}: the excitation stopped at t = {stopped:g} s")
        assert stopped < 0.5 and "peaks until then: |q - start|" in err and "np.float64" not in err
    assert not (tmp_path / "x.toml").exists()


def test_run_fails_on_a_loop_that_lost_the_arm_and_still_writes_its_files(misfit_arm, tmp_path, capsys):
    path = arm(tmp_path, misfit_arm, "flails", layout=1)
    out = tmp_path / "run"
    assert armsim(["run", str(path), "--out", str(out), "--quiet"]) == 1
    text, err = capsys.readouterr()
    assert "error: flails: the loop lost the arm: tracking error" in err and "armsim identify" in err
    assert "time with the command beyond the peak" in text
    assert all((out / name).exists() for name in ("flails.csv", "flails.png", "flails-actuators.png"))


def test_told_its_urdf_the_controller_tracks_the_arm_it_lost(misfit_arm, tmp_path):
    """The anthropomorphic arm with joint-rate friction, which the planar model loses: the
    controller told its maker's URDF (tests/third_party/misfit_arm_anthropomorphic.urdf, gravity
    along -y beside it) tracks the quintic within the actuators' peak. The plant is pythonfmu's
    Newton-Euler (serial_chain.py), not arm-model's."""
    description = Path(__file__).parent / "third_party" / "misfit_arm_anthropomorphic.urdf"
    told = {"urdf": str(description), "gravity": [0.0, -9.81, 0.0]}
    path = scenario(
        tmp_path, "told-urdf", "torque", {"fmu": str(misfit_arm), "layout": 1, "friction": 1}, told
    )
    s = load(path)
    r = simulate(s, limits=Limits(abort_error(s)))
    m = merit(s, r, nominal_constants(s))
    print(f"the spatial arm told its URDF: max tracking error {m.max_tracking_error:.2e} rad, peak |tau| "
          f"{m.peak_tau:.3f} N.m")  # fmt: skip
    assert lost_the_arm(s, r, m) is None
    assert m.max_tracking_error < 1e-3
    assert m.peak_tau < 2.3


def test_the_command_beyond_the_peak_for_long_is_a_lost_arm(tmp_path):
    """observer-mask1 (torque mode, from the thesis's wrong estimate) commands past tau_peak for
    26 % of its run and tracks: kept at [merit] beyond_peak = 0.5, lost at 0.2."""
    s = load(ROOT / "scenarios" / "observer-mask1.toml")
    r = simulate(s, backend="auto")
    m = merit(s, r, nominal_constants(s))
    assert 0.2 < m.beyond_peak_fraction < 0.5
    assert lost_the_arm(s, r, m) is None
    why = lost_the_arm(replace(s, beyond_peak=0.2), r, m)
    assert why is not None and "beyond the actuators' peak (|tau| above tau_peak)" in why


def test_every_shipped_scenario_keeps_the_arm():
    for path in sorted((ROOT / "scenarios").glob("*.toml")):
        s = load(path)
        if s.loop != "closed" or not s.plant_spec.is_default:
            continue
        r = simulate(s, backend="auto", limits=Limits(abort_error(s)))
        m = merit(s, r, nominal_constants(s))
        assert lost_the_arm(s, r, m, tracking_error(r)) is None, path.name


def test_a_plant_process_that_dies_is_an_error_that_says_so():
    from armsim import isolated

    with pytest.raises(isolated.PlantProcessDied, match=r"killed by signal 6 \(SIGABRT\)"):
        isolated.call(os.abort, what="the test's loop")
    with pytest.raises(ValueError, match="math domain error"):
        isolated.call(math.sqrt, -1.0)
    assert isolated.call(operator.floordiv, 6, 3) == 2
