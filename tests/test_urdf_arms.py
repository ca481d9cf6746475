"""Arms from their URDF through both FMUs (`structure` = 1, docs/model.md §2.1): ArmPlant's
forward dynamics against Pinocchio's, the thesis's URDF against the planar default, and the
shipped spatial and SCARA-like scenarios tracking with the same controller FMU."""

from __future__ import annotations

import tomllib
from ctypes import c_double

import numpy as np
import pinocchio as pin
import pytest
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Model
from support import PLANT, ROOT, armsim, require, unzipped
from test_chain_reference import ARMS, URDFS, configuration, pinocchio_model

from armsim import run, scenario, tables, urdf
from armsim.masters import Limits

RAYLEIGH = [0.45, 0.3, 0.15, 0.3, 0.15, 0.15]  # the thesis's mu = 0.15 as S^T diag(mu) S


def fmi_values(parameters: dict) -> dict:
    """Array parameters by their FMI names: {"link1_com": [a, b, c]} → {"link1_com[1]": a, …}."""
    out = {}
    for name, value in parameters.items():
        if isinstance(value, list):
            out |= {f"{name}[{k}]": v for k, v in enumerate(value, start=1)}
        else:
            out[name] = value
    return out


class ModelExchangePlant:
    """ArmPlant in Model Exchange, torque mode, for its derivatives at chosen states."""

    def __init__(self, parameters: dict):
        md = read_model_description(str(require(PLANT)))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.fmu = FMU2Model(
            guid=md.guid,
            unzipDirectory=unzipped(PLANT),
            modelIdentifier=md.modelExchange.modelIdentifier,
            instanceName="urdf-plant",
        )
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        values = fmi_values({"actuator_mode": 1, **parameters})
        ints = {k: v for k, v in values.items() if isinstance(v, int)}
        reals = {k: float(v) for k, v in values.items() if k not in ints}
        self.fmu.setInteger([self.vr[k] for k in ints], list(ints.values()))
        self.fmu.setReal([self.vr[k] for k in reals], list(reals.values()))
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.fmu.enterContinuousTimeMode()

    def acceleration(self, q, qd, tau) -> np.ndarray:
        self.fmu.setReal([self.vr[f"tau[{k}]"] for k in (1, 2, 3)], list(tau))
        self.fmu.setContinuousStates((c_double * 9)(*q, *qd, 0.0, 0.0, 0.0), 9)
        dx = (c_double * 9)()
        self.fmu.getDerivatives(dx, 9)
        return np.asarray(dx[3:6])

    def free(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.mark.parametrize("path", URDFS, ids=lambda p: p.stem)
def test_armplant_from_a_urdf_moves_as_pinocchio_says(path):
    """ArmPlant's q̈ (Model Exchange derivatives) with the URDF's parameters is Pinocchio's
    forward dynamics with the URDF's joint damping, to 1e-10 relative, at random states."""
    chain = urdf.read(path)
    reference = pinocchio_model(path)
    data = reference.createData()
    damping = np.array([j.damping for j in chain.joints])
    plant = ModelExchangePlant(chain.parameters())
    rng = np.random.default_rng(11)
    worst = 0.0
    try:
        for _ in range(25):
            q, qd, tau = rng.uniform(-np.pi, np.pi, 3), rng.uniform(-4, 4, 3), rng.uniform(-1, 1, 3)
            want = pin.aba(reference, data, configuration(reference, q), qd, tau - damping * qd)
            got = plant.acceleration(q, qd, tau)
            worst = max(worst, np.abs(got - want).max() / np.abs(want).max())
    finally:
        plant.free()
    print(f"{path.name}: ArmPlant's q̈ against Pinocchio's, largest relative difference {worst:.1e}")
    assert worst <= 1e-10


def simulate(s: scenario.Scenario) -> tuple[dict, run.Merit]:
    r = run.simulate(s, backend="auto", limits=Limits(run.abort_error(s)))
    return r, run.merit(s, r, run.nominal_constants(s))


THESIS_BY_URDF = f"""
format = 1
title = "the default through the thesis's URDF"
[plant]
urdf = "{ARMS / "thesis.urdf"}"
damping = {RAYLEIGH}
[reference]
q_goal = ["pi/6", "pi/6", "pi/6"]
t_final = 2.0
[controller]
urdf = "{ARMS / "thesis.urdf"}"
damping = {RAYLEIGH}
use_observer = true
measured = [true, false, true, false, true, false]
x_hat0 = [0.1, 0.05, 0.1, 0.05, 0.1, 0.05]
"""


def test_the_thesis_urdf_runs_the_default_as_the_planar_arm(tmp_path):
    """The default scenario with both FMUs given scenarios/arms/thesis.urdf (the chain's code, the
    gravity's quadrature secant in the observer) instead of the planar closed form: the same run
    to 1e-12 rad (2.8e-15 measured)."""
    path = tmp_path / "thesis-urdf.toml"
    path.write_text(THESIS_BY_URDF)
    chain, _ = simulate(scenario.load(path))
    planar, _ = simulate(scenario.load(ROOT / "scenarios" / "default.toml"))
    diff = max(np.abs(np.asarray(chain[f"q[{k}]"]) - planar[f"q[{k}]"]).max() for k in (1, 2, 3))
    print(f"the default through the thesis's URDF: largest angle difference {diff:.1e} rad")
    assert diff <= 1e-12
    assert np.abs(planar["q[1]"]).max() > 0.4, "the arm must move"


@pytest.mark.parametrize(
    "name, bound", [("anthropomorphic", 1e-5), ("scara", 1e-5)], ids=["anthropomorphic", "scara"]
)
def test_the_shipped_urdf_arms_track_with_the_same_controller(name, bound):
    """scenarios/anthropomorphic.toml and scara.toml: the controller told the URDF tracks the
    quintic (3.7e-6 and 1.2e-6 rad measured) within the actuators' peak, the arm kept."""
    s = scenario.load(ROOT / "scenarios" / f"{name}.toml")
    r, merit = simulate(s)
    print(
        f"{name}: max tracking error {merit.max_tracking_error:.2e} rad, peak |tau| {merit.peak_tau:.3f} N.m"
    )
    assert merit.max_tracking_error <= bound
    assert merit.peak_tau <= 2.3
    assert run.lost_the_arm(s, r, merit) is None


@pytest.mark.parametrize(
    "name, bound", [("anthropomorphic", 1e-3), ("scara", 1e-5)], ids=["anthropomorphic", "scara"]
)
def test_the_shipped_urdf_arms_track_in_motor_mode(tmp_path, name, bound):
    """The same scenarios on the DC motors (3.2e-4 and 1.2e-6 rad measured), within V_max's
    saturation and the motors' peak."""
    shipped = ROOT / "scenarios" / f"{name}.toml"
    path = tmp_path / f"{name}-motor.toml"
    path.write_text(
        shipped.read_text().replace('mode = "torque"', 'mode = "motor"').replace('"arms/', f'"{ARMS}/')
    )
    s = scenario.load(path)
    r, merit = simulate(s)
    error, peak = merit.max_tracking_error, merit.peak_i
    print(f"{name}, motor mode: max tracking error {error:.2e} rad, peak |i| {peak:.3f} A")
    assert merit.max_tracking_error <= bound
    assert merit.peak_i <= 1.44 and merit.saturated_fraction == 0
    assert run.lost_the_arm(s, r, merit) is None


def test_armsim_urdf_writes_both_tables_and_the_controller_table_tells_the_controller(tmp_path):
    """`armsim urdf ARM.urdf --out T.toml`: [plant] and [controller] hold the chain's parameters;
    `--controller T.toml` tells the controller what `[controller] urdf` does, bit for bit."""
    table = tmp_path / "anthropomorphic-parameters.toml"
    out = armsim("urdf", ARMS / "anthropomorphic.urdf", "--out", table)
    assert out.returncode == 0, out.stderr
    written = tomllib.loads(table.read_text())
    assert written["plant"] == written["controller"] == urdf.read(ARMS / "anthropomorphic.urdf").parameters()
    shipped = ROOT / "scenarios" / "anthropomorphic.toml"
    text = shipped.read_text().replace('[controller]\nurdf = "arms/anthropomorphic.urdf"\n', "[controller]\n")
    assert text != shipped.read_text()
    told = tmp_path / "told-by-table.toml"
    told.write_text(text.replace('"arms/', f'"{ARMS}/'))
    by_table, _ = simulate(scenario.load(told, controller_file=table))
    by_urdf, _ = simulate(scenario.load(shipped))
    assert all(np.array_equal(by_table[f"q[{k}]"], by_urdf[f"q[{k}]"]) for k in (1, 2, 3))


def refused(tmp_path, plant: str, message: str):
    """A scenario whose [plant] table is `plant` does not load, with `message`."""
    path = tmp_path / "refused.toml"
    path.write_text(f'format = 1\ntitle = "x"\n[plant]\n{plant}\n')
    with pytest.raises(scenario.ScenarioError, match=message):
        scenario.load(path)


def test_a_chain_vector_given_one_value_is_refused(tmp_path):
    """damping = 0.02 would be a coupled matrix of 0.02s, gravity = -9.81 (-9.81, -9.81, -9.81)."""
    plant = f'urdf = "{ARMS / "scara.urdf"}"\ndamping = 0.02'
    refused(tmp_path, plant, r"\[plant\] damping: expected 6 values: damping is a vector")


def test_the_tip_is_the_line_of_fixed_links_or_the_one_named(tmp_path):
    """Two links fixed to link 3 (a camera and a tool): the tip must be named."""
    text = (
        (ARMS / "anthropomorphic.urdf")
        .read_text()
        .replace(
            "</robot>",
            '<joint name="camera_mount" type="fixed"><parent link="forearm"/><child link="camera"/>'
            '<origin xyz="0.05 0 0.03"/></joint><link name="camera"/></robot>',
        )
    )
    path = tmp_path / "two-tips.urdf"
    path.write_text(text)
    with pytest.raises(
        urdf.UrdfError, match=r"several links are fixed below link 'forearm' \(camera, gripper\)"
    ):
        urdf.read(path)
    assert urdf.read(path, tip="camera").tip_xyz == pytest.approx((0.05, 0.0, 0.03))
    assert urdf.read(path, tip="gripper").tip_xyz == urdf.read(ARMS / "anthropomorphic.urdf").tip_xyz
    with pytest.raises(urdf.UrdfError, match=r"tip = 'pedestal' is not link 'forearm' or a link fixed to it"):
        urdf.read(path, tip="pedestal")


def test_a_urdf_for_a_plant_of_another_make_is_refused(tmp_path):
    foreign = require(ROOT / "target" / "fmu" / "examples" / "ForeignArm.fmu")
    plant = f'fmu = "{foreign}"\nurdf = "{ARMS / "scara.urdf"}"'
    refused(tmp_path, plant, r"\[plant\] urdf: ForeignArm.fmu takes no chain parameters")


def test_a_parameter_beside_the_urdf_is_refused_by_name(tmp_path):
    plant = f'urdf = "{ARMS / "scara.urdf"}"\nlink2_mass = 0.5'
    refused(tmp_path, plant, r"\[plant\] link2_mass: given by \[plant\] urdf")


def test_a_urdf_the_model_cannot_take_names_the_table_and_the_joint(tmp_path):
    bad = tmp_path / "prismatic.urdf"
    bad.write_text(
        (ARMS / "scara.urdf")
        .read_text()
        .replace('name="elbow" type="revolute"', 'name="elbow" type="prismatic"')
    )
    path = tmp_path / "bad.toml"
    path.write_text(f'format = 1\ntitle = "x"\n[controller]\nurdf = "{bad.name}"\n')
    with pytest.raises(scenario.ScenarioError, match=r"\[controller\] urdf: .*joint 'elbow' is prismatic"):
        scenario.load(path)


def test_the_thesis_urdf_drawn_by_the_uncertainty_is_the_planar_arm_drawn(tmp_path):
    """A chain takes the uncertainty's 27 draws as the planar arm does (docs/model.md 5): the
    default scenario's plant at ±20 %, seed 3, given as scenarios/arms/thesis.urdf, runs as the
    planar plant of that seed (the controller told the nominal arm both times), and reports the
    same parameters in use."""
    text = THESIS_BY_URDF.replace(
        f"damping = {RAYLEIGH}\n[reference]",
        f"damping = {RAYLEIGH}\nuncertainty = 0.2\nuncertainty_seed = 3\n[reference]",
    )
    assert "uncertainty = 0.2" in text
    path = tmp_path / "thesis-urdf-drawn.toml"
    path.write_text(text)
    chain, _ = simulate(scenario.load(path))
    planar_text = (
        (ROOT / "scenarios" / "default.toml")
        .read_text()
        .replace("[controller]", "[plant]\nuncertainty = 0.2\nuncertainty_seed = 3\n\n[controller]")
    )
    (tmp_path / "default-drawn.toml").write_text(planar_text)
    planar, _ = simulate(scenario.load(tmp_path / "default-drawn.toml"))
    diff = max(np.abs(np.asarray(chain[f"q[{k}]"]) - planar[f"q[{k}]"]).max() for k in (1, 2, 3))
    print(
        f"the thesis's URDF drawn at seed 3 against the planar arm drawn: angles {diff:.1e} rad apart at most"
    )
    assert diff <= 1e-12
    for name in ("m", "l", "cm", "I", "R_a"):
        got, want = chain[f"{name}_actual[2]"][0], planar[f"{name}_actual[2]"][0]
        assert got == pytest.approx(want, rel=1e-14), name
    assert planar["m_actual[2]"][0] != pytest.approx(0.275, rel=1e-3), "the draw must move the mass"


def test_a_cartesian_goal_of_a_spatial_arm_is_reached(tmp_path):
    """[reference] kind = "cartesian" with the anthropomorphic arm: tip_goal is the gripper's
    point, Pinocchio's placement of the URDF's gripper frame at q = (0.4, 0.3, 0.5); the loop ends
    with ArmPlant's tip there, and Pinocchio puts the gripper there at the final angles."""
    path = ARMS / "anthropomorphic.urdf"
    model = pinocchio_model(path)
    data = model.createData()
    frame = model.getFrameId("gripper")

    def gripper(q) -> np.ndarray:
        pin.framesForwardKinematics(model, data, configuration(model, np.asarray(q)))
        return data.oMf[frame].translation.copy()

    goal = gripper([0.4, 0.3, 0.5])
    text = f"""format = 1
title = "a Cartesian goal"
[simulation]
mode = "torque"
[plant]
urdf = "{path}"
[reference]
kind = "cartesian"
tip_goal = {tables.toml_value([float(x) for x in goal])}
elbow = 1
t_final = 2.0
[controller]
urdf = "{path}"
"""
    (tmp_path / "cartesian.toml").write_text(text)
    r, merit = simulate(scenario.load(tmp_path / "cartesian.toml"))
    tip = np.array([r[f"tip_{c}"][-1] for c in "xyz"])
    final = [r[f"q[{k}]"][-1] for k in (1, 2, 3)]
    print(f"goal {goal}, ArmPlant's tip {tip}, Pinocchio's gripper {gripper(final)} at q = {final}")
    assert np.abs(tip - goal).max() < 1e-9
    assert np.abs(gripper(final) - goal).max() < 1e-9
    assert final[2] > 0, "elbow = +1: theta3 > 0"
    assert merit.max_tracking_error < 1e-4


def test_an_unreachable_cartesian_goal_of_a_chain_says_how_close(tmp_path):
    path = ARMS / "anthropomorphic.urdf"
    text = (
        f'format = 1\ntitle = "far"\n[simulation]\nmode = "torque"\n[plant]\nurdf = "{path}"\n'
        f'[reference]\nkind = "cartesian"\ntip_goal = [1.0, 0.0, 0.2]\n[controller]\nurdf = "{path}"\n'
    )
    (tmp_path / "far.toml").write_text(text)
    out = armsim("run", tmp_path / "far.toml", "--out", tmp_path / "out")
    assert out.returncode == 1, out.stdout + out.stderr
    assert (
        "(tip_goal_x, tip_goal_y, tip_goal_z) = (1, 0, 0.2): the goal is out of reach"
        in out.stderr + out.stdout
    )
