"""The general chain model (arm-model/src/chain.rs, docs/model.md §2.1) against Pinocchio, the
reference of the field: on each shipped URDF and on a test URDF with nothing aligned (tilted
joints, oblique axes, full tensors, fixed joints to merge, a continuous joint), at random states,
M, C q̇, G and the forward dynamics agree to 1e-10 relative. The URDF reaches the Rust model
through armsim.urdf (yourdfpy, our own merging of fixed joints); Pinocchio parses it itself.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from support import ROOT

from armsim import urdf

TERMS = ROOT / "target" / "release" / "examples" / "chain_terms"
ARMS = ROOT / "scenarios" / "arms"
FIXTURES = Path(__file__).parent / "fixtures"
URDFS = [ARMS / "thesis.urdf", ARMS / "anthropomorphic.urdf", ARMS / "scara.urdf", FIXTURES / "oblique.urdf"]
TOLERANCE = 1e-10
BUILD = "cargo build --release -p arm-model --example chain_terms"


def terms(model: dict, states: list[dict]) -> list[dict] | dict:
    if not TERMS.exists():
        pytest.fail(f"{TERMS} is missing: {BUILD} (./test.sh does)")
    request = json.dumps({"chain": model, "states": states})
    out = subprocess.run([str(TERMS)], input=request, capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def matrix(values) -> np.ndarray:
    # nalgebra writes a matrix column by column.
    return np.asarray(values, dtype=float).reshape(3, 3).T


def pinocchio_model(path: Path):
    model = pin.buildModelFromUrdf(str(path))
    assert model.nv == 3, f"{path.name}: Pinocchio sees {model.nv} degrees of freedom"
    return model


def configuration(model, q: np.ndarray) -> np.ndarray:
    """Pinocchio's configuration of joint angles q: a continuous joint's is (cos, sin)."""
    config = []
    for joint, angle in zip(model.joints[1:], q, strict=True):
        config += [np.cos(angle), np.sin(angle)] if joint.nq == 2 else [angle]
    return np.array(config)


def close(a, b, what):
    scale = max(np.abs(b).max(), 1e-300)
    assert np.abs(np.asarray(a) - b).max() <= TOLERANCE * scale, f"{what}: {a} against Pinocchio's {b}"


@pytest.mark.parametrize("path", URDFS, ids=lambda p: p.stem)
def test_the_model_of_a_urdf_is_pinocchios(path):
    reference = pinocchio_model(path)
    data = reference.createData()
    rng = np.random.default_rng(7)
    draw = {"q": np.pi, "qd": 4.0, "tau": 1.0}
    states = [{k: list(rng.uniform(-bound, bound, 3)) for k, bound in draw.items()} for _ in range(25)]
    chain = urdf.read(path)
    for state, got in zip(states, terms(chain.model(), states), strict=True):
        q, qd, tau = (np.array(state[k]) for k in ("q", "qd", "tau"))
        config = configuration(reference, q)
        m = pin.crba(reference, data, config)
        m = np.triu(m) + np.triu(m, 1).T
        g = pin.computeGeneralizedGravity(reference, data, config)
        c_qd = pin.rnea(reference, data, config, qd, np.zeros(3)) - g
        close(matrix(got["mass_matrix"]), m, f"{path.name} M at {q}")
        close(np.asarray(got["gravity"]), g, f"{path.name} G at {q}")
        close(matrix(got["coriolis_matrix"]) @ qd, c_qd, f"{path.name} C q̇ at {q}, {qd}")
        close(np.asarray(got["acceleration"]), pin.aba(reference, data, config, qd, tau), f"{path.name} q̈")
        # Pinocchio's C (computeCoriolisMatrix) is also one with Ṁ − 2C skew; for a chain both are
        # the Christoffel form, so the matrices agree, not only C q̇.
        close(matrix(got["coriolis_matrix"]), pin.computeCoriolisMatrix(reference, data, config, qd), "C")
        g0 = pin.computeGeneralizedGravity(reference, data, configuration(reference, np.zeros(3)))
        close(g0 + matrix(got["gravity_secant"]) @ q, g, f"{path.name} G(0) + G̃ q")


@pytest.mark.parametrize("path", URDFS, ids=lambda p: p.stem)
def test_the_regressor_is_pinocchios(path):
    """ChainModel::regressor (the identification's model, docs/model.md §14) against Pinocchio's
    computeJointTorqueRegressor at random states: the same 3 × 30 matrix, the standard parameters
    in Pinocchio's order and frames, to 1e-10 of its largest entry."""
    reference = pinocchio_model(path)
    data = reference.createData()
    rng = np.random.default_rng(5)
    draw = {"q": np.pi, "qd": 4.0, "tau": 0.0, "qdd": 6.0}
    states = [{k: list(rng.uniform(-bound, bound, 3)) for k, bound in draw.items()} for _ in range(20)]
    for state, got in zip(states, terms(urdf.read(path).model(), states), strict=True):
        q, qd, qdd = (np.array(state[k]) for k in ("q", "qd", "qdd"))
        want = pin.computeJointTorqueRegressor(reference, data, configuration(reference, q), qd, qdd)
        ours = np.asarray(got["regressor"], dtype=float).reshape(30, 3).T
        close(ours, want, f"{path.name} regressor at {q}")


def test_the_thesis_urdf_is_the_thesis_arm():
    """scenarios/arms/thesis.urdf is docs/model.md §4's arm: its static gravity torque at
    θ = (π/2, 0, 0) is §2's (1.9060, 0.8471, 0.2118) N·m."""
    model = pinocchio_model(ARMS / "thesis.urdf")
    g = pin.computeGeneralizedGravity(model, model.createData(), np.array([np.pi / 2, 0, 0]))
    assert np.allclose(g, [1.9060, 0.8471, 0.2118], atol=5e-5), g


def test_fixed_joints_merge_as_pinocchio_merges_them():
    """The anthropomorphic arm's gripper, fixed to the forearm at a turned frame, is one body with
    it: mass, centre and inertia as Pinocchio's body of the forearm."""
    model = pinocchio_model(ARMS / "anthropomorphic.urdf")
    forearm = model.inertias[3]
    body = urdf.read(ARMS / "anthropomorphic.urdf").bodies[2]
    assert body.link == "forearm"
    assert body.mass == pytest.approx(forearm.mass, rel=1e-14)
    assert np.allclose(body.com, forearm.lever, rtol=0, atol=1e-15)
    six = forearm.inertia[np.triu_indices(3)]
    assert np.allclose(body.inertia, six, rtol=0, atol=1e-15 * np.abs(six).max())


@pytest.mark.parametrize(
    "rpy",
    [
        (0.3, -0.7, 2.1),
        (0.0, np.pi / 2, 0.4),
        (1.0, -np.pi / 2, -2.0),
        (-3.0, 0.2, 3.1),
        (0.7, 1.57079632679, -1.2),  # 5e-12 from gimbal lock, where roll and yaw nearly merge
        (-2.2, -np.pi / 2 + 1e-8, 0.9),
    ],
)
def test_rpy_round_trips(rpy):
    rotation = pin.rpy.rpyToMatrix(*rpy)
    assert np.abs(pin.rpy.rpyToMatrix(*urdf.rpy_of(rotation)) - rotation).max() < 1e-15


def _edited(tmp_path, old: str, new: str, source=ARMS / "anthropomorphic.urdf") -> Path:
    text = source.read_text()
    assert old in text
    path = tmp_path / "edited.urdf"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize(
    "old, new, message",
    [
        (
            'name="elbow_pitch" type="revolute"',
            'name="elbow_pitch" type="prismatic"',
            "joint 'elbow_pitch' is prismatic",
        ),
        ('name="wrist_mount" type="fixed"', 'name="wrist_mount" type="revolute"', "4 moving joints"),
        ('name="elbow_pitch" type="revolute"', 'name="elbow_pitch" type="fixed"', "2 moving joints"),
        (
            '<parent link="upper_arm"/>\n    <child link="forearm"/>',
            '<parent link="column"/>\n    <child link="forearm"/>',
            "joints 'shoulder_pitch' and 'elbow_pitch' both hang from link 'column'",
        ),
    ],
)
def test_a_urdf_the_model_cannot_take_is_refused_by_name(tmp_path, old, new, message):
    with pytest.raises(urdf.UrdfError, match=message):
        urdf.read(_edited(tmp_path, old, new))


def test_a_moving_link_without_inertial_is_refused_by_name(tmp_path):
    source = (ARMS / "scara.urdf").read_text()
    start = source.index("<inertial>", source.index('<link name="arm2">'))
    end = source.index("</inertial>", start) + len("</inertial>")
    path = tmp_path / "no-inertial.urdf"
    path.write_text(source[:start] + source[end:])
    with pytest.raises(urdf.UrdfError, match="link 'arm2', moved by joint 'elbow', has no <inertial>"):
        urdf.read(path)


def test_a_non_physical_inertia_is_refused_by_the_model_by_name():
    model = urdf.read(ARMS / "scara.urdf").model()
    model["links"][1]["inertia"] = [1e-4, 0, 0, 1e-4, 0, 5e-4]  # izz above ixx + iyy
    refused = terms(model, [])
    assert "link2_inertia" in refused["error"], refused
