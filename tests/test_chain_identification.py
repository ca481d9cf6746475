"""Identification of a chain (armsim/chain_identify.py, docs/model.md §14.2): the momentum
regressors and the base parameters against Pinocchio; a third party's spatial arm (pythonfmu's
Newton–Euler, tests/third_party/misfit_arm.py), on joint torques and on its own three motors,
identified from its URDF's kinematics alone with guessed inertials, tracks within 2x of the
controller told everything; wrong kinematics are a misfit."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from foreign import build_python_plant
from support import ROOT, armsim
from test_chain_reference import URDFS, configuration, pinocchio_model
from test_own_plant import scenario

from armsim import chain_identify, urdf
from armsim.masters import Limits
from armsim.run import abort_error, merit, nominal_constants, simulate
from armsim.scenario import load

THIRD_PARTY = Path(__file__).parent / "third_party"
MAKER = THIRD_PARTY / "misfit_arm_anthropomorphic.urdf"
ANTHROPOMORPHIC = ROOT / "scenarios" / "arms" / "anthropomorphic.urdf"
# The third party's arm has gravity along -y (serial_chain.py).
Y_DOWN = [0.0, -9.81, 0.0]


def pinocchio_parameters(model) -> np.ndarray:
    return np.concatenate([model.inertias[j].toDynamicParameters() for j in range(1, 4)])


@pytest.mark.parametrize("path", URDFS, ids=lambda p: p.stem)
def test_the_momentum_regressors_are_pinocchio_s_momentum_and_lagrangian_force(path):
    """P π = M q̇ (Pinocchio's CRBA) and F π = G − ∂T/∂q with ∂T/∂q = Cᵀ q̇ (Pinocchio's Christoffel
    C: Ṁ = C + Cᵀ), through the arm-regressor binary, to 1e-10 of the largest entry; π, the
    standard parameters the binary gives, Pinocchio's."""
    reference = pinocchio_model(path)
    data = reference.createData()
    pi = pinocchio_parameters(reference)
    rng = np.random.default_rng(11)
    q, qd = rng.uniform(-np.pi, np.pi, (30, 3)), rng.uniform(-4, 4, (30, 3))
    model = urdf.read(path).model()
    # The standard parameters of our merged bodies are Pinocchio's.
    assert np.abs(chain_identify.standard_parameters(model) - pi).max() <= 1e-12 * np.abs(pi).max()
    p, f = chain_identify.regressors(model, q, qd)
    for k in range(len(q)):
        config = configuration(reference, q[k])
        m = pin.crba(reference, data, config)
        m = np.triu(m) + np.triu(m, 1).T
        c = pin.computeCoriolisMatrix(reference, data, config, qd[k])
        g = pin.computeGeneralizedGravity(reference, data, config)
        for got, want in ((p[k] @ pi, m @ qd[k]), (f[k] @ pi, g - c.T @ qd[k])):
            assert np.abs(got - want).max() <= 1e-10 * max(np.abs(want).max(), 1.0), (path.name, got, want)


@pytest.mark.parametrize("path", URDFS, ids=lambda p: p.stem)
def test_the_base_parameters_are_those_of_pinocchio_s_regressor(path):
    """Gautier's numerical base from our regressors: as many link combinations as the rank of
    Pinocchio's joint torque regressor stacked at random states, and Pinocchio's regressor times
    any parameters equals its base columns times their base parameters (E π)."""
    reference = pinocchio_model(path)
    data = reference.createData()
    base = chain_identify.base_parameters(urdf.read(path).model(), motor=False)
    rng = np.random.default_rng(3)
    stacked = np.concatenate(
        [
            pin.computeJointTorqueRegressor(
                reference,
                data,
                configuration(reference, rng.uniform(-np.pi, np.pi, 3)),
                *rng.normal(0, 3, (2, 3)),
            )
            for _ in range(80)
        ]
    )
    links = [i for i in base.independent if i < 30]
    assert len(links) == np.linalg.matrix_rank(stacked, tol=1e-10 * np.abs(stacked).max())
    assert len(base.independent) == len(links) + len(chain_identify.DAMPING)  # D is always determined
    x = rng.normal(0, 1, len(base.names))
    beta = base.combination @ x
    rows = [k for k, i in enumerate(base.independent) if i < 30]
    got, want = stacked[:, links] @ beta[rows], stacked @ x[:30]
    assert np.abs(got - want).max() <= 1e-9 * np.abs(want).max()


def guessed(source: Path, out: Path) -> Path:
    """`source` with its kinematics only: every mass 0.5 kg, every tensor 1e-3 kg.m2 isotropic,
    no damping (what a user who knows the drawings but not the inertials would write)."""
    text = re.sub(r'<mass value="[^"]*"\s*/>', '<mass value="0.5"/>', source.read_text())
    text = re.sub(
        r"<inertia [^>]*/>", '<inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/>', text
    )
    out.write_text(re.sub(r"<dynamics [^>]*/>", "", text))
    return out


def tracking(
    path: Path, controller_file: Path | None = None, plant_fmu: Path | None = None
) -> tuple[float, float]:
    s = load(path, plant_fmu=plant_fmu, controller_file=controller_file)
    r = simulate(s, limits=Limits(abort_error(s)))
    m = merit(s, r, nominal_constants(s))
    return m.max_tracking_error, m.peak_tau


@pytest.fixture(scope="module")
def misfit_arm(tmp_path_factory) -> Path:
    return build_python_plant("misfit_arm.py", tmp_path_factory.mktemp("misfit"), uses="serial_chain.py")


def test_the_spatial_worked_example_identified_from_its_kinematics_tracks_as_told_everything(
    misfit_arm, tmp_path
):
    """scenarios/own-spatial-plant.toml: the third party's anthropomorphic arm with joint-rate
    damping (pythonfmu's Newton–Euler, not arm-model's), which the planar model loses
    (tests/test_misfit.py), the controller told its kinematics with guessed inertials
    (scenarios/arms/own-spatial-plant.urdf). `armsim identify` (0.5 ms, 4 s + 2 s of excitation)
    gives a table and a URDF whose loops track within 2x of the controller told the maker's URDF."""
    example = ROOT / "scenarios" / "own-spatial-plant.toml"
    plant = {"fmu": str(misfit_arm), "layout": 1, "friction": 1}
    told = scenario(tmp_path, "told", "torque", plant, {"urdf": str(MAKER), "gravity": Y_DOWN})
    table, written = tmp_path / "identified.toml", tmp_path / "identified.urdf"
    options = ["--step", "5e-4", "--duration", "4", "--validation", "2", "--quiet"]
    out = armsim("identify", example, "--plant", misfit_arm, "--out", table, "--out-urdf", written, *options)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "21 base parameters of the 36" in out.stdout
    everything, _ = tracking(told)
    before, _ = tracking(example, plant_fmu=misfit_arm)
    after, peak = tracking(example, table, plant_fmu=misfit_arm)
    # The written URDF holds the same model: the table's links and the damping's diagonal.
    identified = tomllib.loads(table.read_text())["controller"]
    again = urdf.read(written).parameters()
    for k in (1, 2, 3):
        for name in (f"link{k}_mass", f"link{k}_com", f"link{k}_inertia"):
            assert np.allclose(again[name], identified[name], rtol=1e-12, atol=1e-15), name
    assert np.allclose(np.array(again["damping"])[[0, 3, 5]], np.array(identified["damping"])[[0, 3, 5]])
    from_urdf = scenario(tmp_path, "from-urdf", "torque", plant, {"urdf": str(written), "gravity": Y_DOWN})
    via_urdf, _ = tracking(from_urdf)
    print(
        f"the spatial worked example: told everything {everything:.2e} rad, told its kinematics "
        f"{before:.2e}, identified {after:.2e} (peak |tau| {peak:.3f} N.m), "
        f"from the written URDF {via_urdf:.2e}"
    )
    assert after <= 2 * everything
    assert via_urdf <= 2 * everything
    assert before >= 10 * after, "the guesses must matter"


# The third party's motors (tests/third_party/serial_chain.py) by the controller's names.
MAKER_MOTORS = {
    "R_a": [7.0, 8.0, 9.0],
    "L_a": [0.035, 0.04, 0.045],
    "K_m": [0.042, 0.038, 0.036],
    "K_g": [0.042, 0.038, 0.036],
    "N_gear": [40.0] * 3,
    "J_m": [3.2e-6, 2.5e-6, 2.9e-6],
    "b_v": [9e-7, 6e-7, 8e-7],
}


def test_the_spatial_arm_on_its_own_motors_identified_in_motor_mode(misfit_arm, tmp_path):
    """The same third-party arm driven by its own three DC gearmotors (each its own constants,
    none the controller's defaults): told its kinematics with guessed inertials and the default
    motor, the identified model (each motor's constants fitted) tracks within 2x of the
    controller told everything, and the fitted armatures are the motors'."""
    example = ROOT / "scenarios" / "own-spatial-plant.toml"
    plant = {"fmu": str(misfit_arm), "layout": 1, "friction": 1}
    told = {"urdf": str(MAKER), "gravity": Y_DOWN, **MAKER_MOTORS}
    told = scenario(tmp_path, "told", "motor", plant, told)
    guess = {"urdf": str(example.parent / "arms" / "own-spatial-plant.urdf"), "gravity": Y_DOWN}
    path = scenario(tmp_path, "guessed", "motor", plant, guess)
    table = tmp_path / "identified.toml"
    options = ["--step", "5e-4", "--duration", "4", "--validation", "2", "--quiet"]
    out = armsim("identify", path, "--out", table, *options)
    assert out.returncode == 0, out.stdout + out.stderr
    identified = tomllib.loads(table.read_text())["controller"]
    for name in ("R_a", "L_a", "K_g", "K_m"):
        assert np.allclose(identified[name], MAKER_MOTORS[name], rtol=1e-3), (name, identified[name])
    everything, _ = tracking(told)
    before, _ = tracking(path)
    after, _ = tracking(path, table)
    print(
        f"the spatial arm on its own motors: told everything {everything:.2e} rad, told its kinematics "
        f"and the default motor {before:.2e}, identified {after:.2e}"
    )
    assert after <= 2 * everything
    assert before >= 10 * after


def identify_anthropomorphic(tmp_path: Path, told: Path, *options: str):
    """`armsim identify` at 1 ms on ArmPlant's anthropomorphic arm in torque mode, the controller
    told the URDF `told`, writing tmp_path/x.toml."""
    path = scenario(tmp_path, "told", "torque", {"urdf": str(ANTHROPOMORPHIC)}, {"urdf": str(told)})
    return armsim("identify", path, "--out", tmp_path / "x.toml", "--step", "1e-3", *options)


def test_kinematics_other_than_the_arm_s_are_a_misfit(tmp_path):
    """The controller told the anthropomorphic arm with its forearm joint 40 % farther out: no
    rigid links give the base parameters the motion fits, and identify says so with its evidence
    and writes nothing, even with --accept-misfit."""
    text = ANTHROPOMORPHIC.read_text()
    elbow = '<origin xyz="0.157 0 0" rpy="0 0 0"/>'
    assert elbow in text
    wrong = tmp_path / "wrong.urdf"
    wrong.write_text(text.replace(elbow, '<origin xyz="0.22 0 0" rpy="0 0 0"/>', 1))
    out = identify_anthropomorphic(tmp_path, wrong, "--duration", "4", "--validation", "2", "--accept-misfit")
    assert out.returncode == 1, out.stdout + out.stderr
    assert "no table can be written, even with --accept-misfit" in out.stderr
    assert "1. the stated kinematics" in out.stdout
    finding = (
        r"no rigid links give the fitted base parameters: the nearest physical model changes the prediction"
    )
    assert re.search(finding + r" by [0-9.e+-]+ relative", out.stdout), out.stdout
    assert not (tmp_path / "x.toml").exists()


def test_out_urdf_needs_a_controller_told_a_urdf(tmp_path):
    out = armsim(
        "identify",
        ROOT / "scenarios" / "default.toml",
        "--out",
        tmp_path / "x.toml",
        "--out-urdf",
        tmp_path / "x.urdf",
    )
    assert out.returncode == 2
    assert "--out-urdf writes the controller's URDF ([controller] urdf)" in out.stderr
    assert not (tmp_path / "x.toml").exists()


def test_an_excitation_lost_at_once_says_what_to_tell_a_chain(tmp_path):
    """Guessed inertials too heavy for the actuators (ArmPlant's anthropomorphic arm held straight
    out, every link 0.5 kg: joint 2 needs about 3.2 N.m against the stated tau_peak of 2.3 N.m)
    stop the excitation at its first point, and the message points at the URDF's inertials."""
    kinematics = guessed(ANTHROPOMORPHIC, tmp_path / "kinematics.urdf")
    out = identify_anthropomorphic(tmp_path, kinematics, "--duration", "1", "--validation", "1", "--quiet")
    assert out.returncode == 1, out.stdout + out.stderr
    assert "the controller lost the arm during the excitation (fit run)" in out.stderr
    assert "beyond the stated tau_peak = 2.3 N.m" in out.stderr
    assert "The controller is told a chain (structure = 1)" in out.stderr
    assert "truer masses, centres of mass and inertias in its URDF ([controller] urdf)" in out.stderr
    assert not (tmp_path / "x.toml").exists()
