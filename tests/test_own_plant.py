"""Your own plant (armsim.plant, armsim.identify; README "Your own plant"): foreign plants made
here (ArmPlant's files with other names or as Model Exchange only, and the pythonfmu arm of
tests/third_party with its own names, degrees and link parameters) through `run`, `identify`,
`sweep` and `ssp`, and the errors for wrong names, units and interfaces."""

import math
import shutil
import subprocess
import sys
import types
import zipfile
from pathlib import Path

import numpy as np
import pytest
from foreign import DEGREES, RENAMED, build_python_plant, names_of, repackage
from support import CONTROLLER3, PLANT, PLANT3, ROOT, require

from armsim import masters
from armsim.__main__ import main as armsim
from armsim.cosim import closed_loop, joint_matrix
from armsim.identify import identify, torque_scales
from armsim.paths import NATIVE_MASTER
from armsim.plant import Binding, Mapped, ModelExchangeFmu, PlantError, PlantSpec, interface_of, resolve
from armsim.run import simulate, tracking_error
from armsim.scenario import ScenarioError, load

FOREIGN_NAMES = {
    "q_meas": [f"arm.joint{k}.phi" for k in (1, 2, 3)],
    "qd_meas": [f"arm.joint{k}.w" for k in (1, 2, 3)],
    "tau": [f"drive{k}.tau" for k in (1, 2, 3)],
}
# The foreign arm's true link parameters (tests/third_party/foreign_arm.py), as the controller's.
FOREIGN_TRUTH = {
    "m": [0.34, 0.26, 0.19],
    "l": [0.16, 0.15, 0.13],
    "cm": [0.46, 0.53, 0.41],
    "I": [7.1e-4, 4.6e-4, 2.9e-4],
    "mu": [0.13, 0.11, 0.09],
}
# ArmPlant with other link parameters.
OTHER_ARM = {
    "m": [0.35, 0.25, 0.2],
    "cm": [0.45, 0.55, 0.4],
    "I": [7.0e-4, 4.5e-4, 3.0e-4],
    "mu": [0.12, 0.1, 0.08],
}
# The identification's runs, short for the suite (the command's defaults are 12 s + 6 s at 0.2 ms).
QUICK = {"step": 5e-4, "duration": 4.0, "validation": 2.0}


def toml_value(value) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(float(value) if isinstance(value, float) else value)


def scenario(tmp_path: Path, name: str, mode: str, plant: dict, controller: dict, names=None, **sim) -> Path:
    """A scenario file: the quintic to pi/6 in 2 s, 3 s at 1 ms, the default observer."""
    lines = ["format = 1", f'title = "{name}"', "[simulation]", f'mode = "{mode}"']
    lines += [f"{k} = {toml_value(v)}" for k, v in sim.items()]
    lines += ["[reference]", 'q_goal = ["pi/6", "pi/6", "pi/6"]', "[plant]"]
    lines += [f"{k} = {toml_value(v)}" for k, v in plant.items()]
    if names:
        lines += ["[plant.names]", *(f"{k} = {toml_value(v)}" for k, v in names.items())]
    lines += ["[controller]", *(f"{k} = {toml_value(v)}" for k, v in controller.items())]
    path = tmp_path / f"{name}.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def foreign(tmp_path_factory) -> Path:
    """The pythonfmu arm with its own names, in degrees."""
    return build_python_plant("foreign_arm.py", tmp_path_factory.mktemp("foreign"), units=DEGREES)


@pytest.fixture(scope="module")
def renamed(tmp_path_factory) -> Path:
    return repackage(require(PLANT), tmp_path_factory.mktemp("renamed") / "Renamed.fmu", rename=RENAMED)


@pytest.fixture(scope="module")
def me_only(tmp_path_factory) -> Path:
    return repackage(
        require(PLANT), tmp_path_factory.mktemp("me") / "ArmPlantME.fmu", model_exchange_only=True
    )


def test_a_renamed_plant_runs_the_same_loop_bit_for_bit(renamed):
    ours = closed_loop(stop_time=0.3)
    theirs = closed_loop(stop_time=0.3, plant_fmu=renamed, plant_names=names_of(RENAMED))
    # The plant's outputs by its own names, and the mapped ones by the coupling's as well.
    assert "arm.sensor1.phi" in theirs and "q_meas[1]" in theirs and "drive1.i" in theirs
    assert all(np.array_equal(ours[k], theirs[k]) for k in ours)
    assert np.array_equal(theirs["arm.joint2.phi"], ours["q[2]"])


def test_model_exchange_matches_co_simulation_over_the_default_scenario(me_only):
    s = load(ROOT / "scenarios" / "default.toml")
    cs = simulate(s, backend="fmpy")
    me = simulate(load(ROOT / "scenarios" / "default.toml", plant_fmu=me_only), backend="fmpy")
    diff = np.abs(joint_matrix(cs, "q") - joint_matrix(me, "q")).max()
    print(f"default scenario, ArmPlant as Model Exchange (CVode, rtol 1e-9) vs its CS: {diff:.2e} rad")
    assert diff <= 1e-8
    assert tracking_error(me)[-1] < 1e-8, "the loop must reach its goal"
    # The FMI 3.0 edition, asked to run as Model Exchange (its arrays by element names).
    fmi3 = dict(stop_time=1.0, plant_fmu=PLANT3, controller_fmu=CONTROLLER3)
    cs3, me3 = closed_loop(**fmi3), closed_loop(**fmi3, plant_interface="ModelExchange")
    assert np.abs(joint_matrix(cs3, "q") - joint_matrix(me3, "q")).max() <= 1e-8
    # A plant offering both runs as Co-Simulation unless asked; one offering ME only, as ME.
    assert interface_of(load(ROOT / "scenarios" / "default.toml").plant_spec) == "CoSimulation"
    assert interface_of(PlantSpec(me_only)) == "ModelExchange"


def test_a_model_exchange_plant_with_events_at_the_points_runs_the_same_loop(me_only, monkeypatch):
    """The event handling a plant with event indicators or discrete inputs gets at every point
    (Event Mode for the inputs, the event iteration at the step's start), on ArmPlant, whose state
    machine refuses a call out of place: the same loop as without it."""
    plain = closed_loop(stop_time=0.5, plant_fmu=me_only)
    monkeypatch.setattr(ModelExchangeFmu, "_needs_events_at_points", lambda self: True)
    evented = closed_loop(stop_time=0.5, plant_fmu=me_only)
    assert np.abs(joint_matrix(plain, "q") - joint_matrix(evented, "q")).max() <= 1e-12


def test_degrees_are_converted_to_radians_and_the_record_keeps_both(foreign):
    r = closed_loop(
        controller_params={"l[1]": 0.16, "l[2]": 0.15, "l[3]": 0.13},
        mode="torque",
        stop_time=0.2,
        plant_fmu=foreign,
        plant_names=FOREIGN_NAMES,
    )
    assert np.allclose(r["arm.joint2.phi"], np.degrees(r["q_meas[2]"]), rtol=1e-14, atol=1e-14)
    assert np.allclose(r["arm.joint3.w"], np.degrees(r["qd_meas[3]"]), rtol=1e-14, atol=1e-14)
    # The controller saw radians: its estimate follows the plant's angle.
    assert np.abs(r["ctrl.q_hat[1]"][-1] - r["q_meas[1]"][-1]) < 1e-3


def test_a_plant_with_the_coupling_s_names_in_degrees_records_both(tmp_path):
    """ArmPlant's files declaring its angles in deg (the binary still computes rad, so this checks
    the arithmetic): the coupling's q_meas is the plant's value / (180/π), the plant's own is kept
    as plant.q_meas, and both masters record the same columns, bit for bit."""
    units = {f"q_meas[{k}]": "deg" for k in (1, 2, 3)}
    plant = repackage(require(PLANT), tmp_path / "Degrees.fmu", units=units)
    full_state = {"use_observer": False, **{f"measured[{k}]": True for k in range(1, 7)}}
    common = {"mode": "torque", "stop_time": 0.2, "plant_fmu": plant}
    r = closed_loop(controller_params=full_state, **common)
    assert np.array_equal(r["q_meas[2]"], r["plant.q_meas[2]"] / (180 / math.pi))
    assert np.array_equal(r["ctrl.q_hat[2]"], r["q_meas[2]"]), "the controller gets radians"
    native = masters.closed_loop(controller_params=full_state, master=NATIVE_MASTER, **common)
    assert set(native) == set(r)
    assert all(np.array_equal(native[k], r[k]) for k in r)


def test_a_value_set_on_a_plant_in_degrees_is_converted_from_radians():
    """The other direction (no input of this coupling is in degrees, so on a stand-in plant): what
    the master writes in the coupling's unit reaches the plant times the factor, and reads back."""

    class Plant:
        variables = {"phi": types.SimpleNamespace(causality="input")}
        md = None
        given: list = []

        def writer(self, names):
            return lambda values: self.given.extend(zip(names, values, strict=True))

        def reader(self, names):
            return lambda: [value for _, value in self.given[-len(names) :]]

    plant = Mapped(Plant(), {"q_meas[1]": Binding("phi", 180 / math.pi)})
    plant.writer(["q_meas[1]"])([math.pi / 6])
    assert plant.inner.given == [("phi", pytest.approx(30.0, rel=1e-15))]
    assert plant.reader(["q_meas[1]"])() == [pytest.approx(math.pi / 6, rel=1e-15)]


def names_error(fmu, names, mode="torque") -> str:
    with pytest.raises(PlantError) as e:
        resolve(PlantSpec(fmu, names), mode)
    return str(e.value)


def test_wrong_names_units_and_modes_are_refused_with_the_closest_names(foreign, tmp_path):
    wrong = {**FOREIGN_NAMES, "q_meas": ["arm.joint1.ph", "arm.joint2.phi", "arm.joint3.phi"]}
    message = names_error(foreign, wrong)
    assert "q_meas" in message and "'arm.joint1.ph'" in message
    assert message.index("arm.joint1.phi") < message.index("arm.joint3.w"), "closest first"
    message = names_error(foreign, {k: v for k, v in FOREIGN_NAMES.items() if k != "tau"})
    assert "tau" in message and "needs it" in message and "drive1.tau" in message
    # An output where an input belongs.
    message = names_error(foreign, {**FOREIGN_NAMES, "tau": FOREIGN_NAMES["q_meas"]})
    assert "as an output, not an input" in message
    # Motor mode on a plant without voltage inputs: the mode's variable is missing.
    message = names_error(foreign, FOREIGN_NAMES, mode="motor")
    assert "V" in message and "motor mode's coupling needs it" in message
    # A unit the master does not convert.
    meters = repackage(foreign, tmp_path / "Meters.fmu", units={"arm.joint1.phi": "m"})
    message = names_error(meters, FOREIGN_NAMES)
    assert "'arm.joint1.phi' is in 'm'" in message and "'rad'" in message and "deg" in message
    # Through a scenario file: the error names the file and the table.
    path = scenario(tmp_path, "bad", "torque", {"fmu": str(foreign)}, {}, names=wrong)
    with pytest.raises(ScenarioError, match=r"bad\.toml: \[plant\]"):
        load(path)
    # Model Exchange asked of a Co-Simulation-only plant, and an unknown coupling name.
    path = scenario(tmp_path, "me", "torque", {"fmu": str(foreign), "interface": "ModelExchange"}, {})
    with pytest.raises(ScenarioError, match="offers only CoSimulation"):
        load(path)
    assert "not a coupling name" in names_error(foreign, {**FOREIGN_NAMES, "angles": "x"})
    assert "expected a list of three names" in names_error(foreign, {**FOREIGN_NAMES, "q_meas": 5})
    # The plant's own `V` are the voltages it applied (outputs): not the inputs the coupling needs.
    swap = {
        **{f"V[{k}]": f"drive{k}.v" for k in (1, 2, 3)},
        **{f"V_applied[{k}]": f"V[{k}]" for k in (1, 2, 3)},
    }
    measured = repackage(require(PLANT), tmp_path / "MeasuredV.fmu", rename=swap)
    message = names_error(measured, {}, mode="motor")
    assert "has no 'V[1]'" in message and "drive1.v" in message


def test_sweep_settings_a_foreign_plant_cannot_take_are_refused(foreign, tmp_path, capsys):
    plain = scenario(tmp_path, "plain", "torque", {"fmu": str(foreign)}, {}, names=FOREIGN_NAMES)
    # Nothing would vary between the runs: no perturb list, and the plant draws no noise.
    assert armsim(["sweep", str(plain), "--runs", "2"]) == 2
    assert "every run would be the same" in capsys.readouterr().err
    assert armsim(["sweep", str(plain), "--runs", "2", "--noise-q-std", "1e-4"]) == 2
    assert "draws no measurement noise" in capsys.readouterr().err
    # ArmPlant draws its own uncertainty: perturb is for plants that do not.
    path = scenario(tmp_path, "ours", "torque", {}, {})
    path.write_text(path.read_text() + '[sweep]\nperturb = ["m"]\n')
    with pytest.raises(ScenarioError, match="draws its own uncertainty"):
        load(path)


def test_the_native_backend_says_why_it_cannot(foreign, tmp_path):
    import armsim.masters

    s = load(scenario(tmp_path, "native", "torque", {"fmu": str(foreign)}, {}, names=FOREIGN_NAMES))
    # pythonfmu's plants need the Python interpreter around them (needsExecutionTool).
    with pytest.raises(ValueError, match="--backend native: ForeignArm.fmu needs an execution tool"):
        armsim.masters.choose("native", s)
    assert armsim.masters.choose("auto", s) == "fmpy"
    default, absent = load(ROOT / "scenarios" / "default.toml"), tmp_path / "absent"
    with pytest.raises(ValueError, match="--backend native: .*absent is not built"):
        armsim.masters.choose("native", default, absent)
    assert armsim.masters.choose("auto", default, absent) == "fmpy"


def told_and_identified(tmp_path, s: Path, truth: dict, **options) -> dict:
    """max |q − q_ref| told only the lengths, told everything, and told the identified model."""
    out = {}
    ident = identify(load(s), **options)
    for label, extra in (("lengths", {}), ("told", truth), ("identified", ident.parameters)):
        table = tmp_path / f"{label}.toml"
        table.write_text("[controller]\n" + "".join(f"{k} = {toml_value(v)}\n" for k, v in extra.items()))
        out[label] = float(tracking_error(simulate(load(s, controller_file=table), backend="fmpy")).max())
    print(
        ", ".join(f"{k} {v:.3e} rad" for k, v in out.items()),
        f"(fit residual {ident.mechanical.residual:.1e})",
    )
    return out | {"fit": ident}


def test_identification_of_armplant_with_other_parameters_tracks_as_told(tmp_path):
    s = scenario(tmp_path, "other", "torque", OTHER_ARM, {"l": [0.157] * 3})
    e = told_and_identified(tmp_path, s, OTHER_ARM, **QUICK)
    assert e["lengths"] > 100 * e["told"], "told only the lengths, the loop is much worse"
    assert e["identified"] <= 2 * e["told"]
    fit = e["fit"]
    assert fit.validation_residual < 1e-4
    for k, truth in enumerate(OTHER_ARM["mu"], start=1):
        assert fit.parameters["mu"][k - 1] == pytest.approx(truth, rel=1e-4)
    # σ3 = m3 cm3 l3: a base parameter the data fix, independent of the realization.
    assert fit.mechanical.value("sigma3") == pytest.approx(0.2 * 0.4 * 0.157, rel=1e-4)
    assert fit.fitted_lengths["l1"][0] == pytest.approx(0.157, rel=1e-4)
    p = fit.parameters
    assert all(m > 0 for m in p["m"]) and all(0 < c < 1 for c in p["cm"]) and all(i > 0 for i in p["I"])


def test_motor_mode_identification_fits_the_motor_constants(tmp_path):
    motors = {"K_m": 0.042, "K_g": 0.042, "R_a": 7.5, "L_a": 5.5e-3, "J_m": 3.3e-6, "b_v": 9e-7}
    s = scenario(tmp_path, "motor", "motor", {**OTHER_ARM, **motors}, {"l": [0.157] * 3})
    fit = identify(load(s), **QUICK)
    print("motor constants:", {k: [f"{x:.6g}" for x in fit.parameters[k]] for k in motors})
    # Each motor's own constants (here all alike).
    for name in ("K_m", "K_g", "R_a", "J_m", "b_v"):
        assert fit.parameters[name] == pytest.approx([motors[name]] * 3, rel=2e-4), name
    # L_a from the current's fast transient (L/R = 0.73 ms against the 0.5 ms step).
    assert fit.parameters["L_a"] == pytest.approx([motors["L_a"]] * 3, rel=2e-3)
    assert any("mean K_m / K_g = 1 is assumed" in n for n in fit.notes)
    # Each motor's K_m / K_g, fitted: 1 for these ideal motors.
    assert np.allclose(torque_scales(fit.mechanical), 1, atol=2e-4)


def test_motor_mode_without_currents_says_what_cannot_be_identified(renamed, tmp_path):
    from armsim.identify import IdentificationError

    # The renamed plant's currents are not mapped: the loop runs, the identification refuses.
    names = {k: v for k, v in names_of(RENAMED).items() if k != "i"}
    s = load(scenario(tmp_path, "no-currents", "motor", {"fmu": str(renamed)}, {}, names=names))
    with pytest.raises(IdentificationError, match="K_m, K_g, R_a, L_a cannot be identified"):
        identify(s, step=1e-3, duration=0.05, validation=0.05)


def test_own_plant_scenario_runs_identify_run_sweep_and_ssp(foreign, tmp_path, capsys):
    """scenarios/own-plant.toml's three commands, on a copy of the example plant (a foreign arm with
    its own names, in degrees), and the identification's bound there: within 2x of told."""
    example = ROOT / "scenarios" / "own-plant.toml"
    identified = tmp_path / "identified.toml"
    quick = ["--step", "5e-4", "--duration", "4", "--validation", "2", "--quiet"]
    assert armsim(["identify", str(example), "--plant", str(foreign), "--out", str(identified), *quick]) == 0
    report = capsys.readouterr().out
    assert "condition number" in report
    # The data's own l1 and l2 (h13 g/γ3, h23 g/γ3) agree with the arm's.
    for k in (1, 2):
        fitted = float(report.split(f"l{k}: stated")[1].split("the data say")[1].split()[0])
        assert fitted == pytest.approx(FOREIGN_TRUTH["l"][k - 1], rel=1e-3)
    out = tmp_path / "run"
    assert (
        armsim(
            [
                "run",
                str(example),
                "--plant",
                str(foreign),
                "--controller",
                str(identified),
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    identified_error = float(text.split("max tracking error |q - q_ref|")[1].split()[0])
    # The bound: told only the lengths (the scenario), and told the arm's true parameters.
    told = tmp_path / "told.toml"
    told.write_text("[controller]\n" + "".join(f"{k} = {toml_value(v)}\n" for k, v in FOREIGN_TRUTH.items()))
    errors = {
        label: float(tracking_error(simulate(load(example, plant_fmu=foreign, controller_file=c))).max())
        for label, c in (("lengths", None), ("told", told))
    }
    print(
        f"own-plant.toml: lengths {errors['lengths']:.3e}, told {errors['told']:.3e},"
        f" identified {identified_error:.3e}"
    )
    assert errors["lengths"] > 100 * errors["told"]
    assert identified_error <= 2 * errors["told"]
    header = (out / "own-plant.csv").read_text().splitlines()[0].split(",")
    assert "arm.joint1.phi" in header and "q_meas[1]" in header
    # The sweep: the master draws the [sweep] perturb parameters, recorded as columns.
    sweep_out = tmp_path / "sweep"
    args = ["sweep", str(example), "--plant", str(foreign), "--controller", str(identified), "--runs", "2"]
    assert armsim([*args, "--workers", "1", "--out", str(sweep_out), "--backend", "fmpy"]) == 0
    rows = (sweep_out / "sweep.csv").read_text().splitlines()
    columns = rows[0].split(",")
    assert "link1.m_actual" in columns and len(rows) == 3
    drawn = [float(r.split(",")[columns.index("link1.m_actual")]) for r in rows[1:]]
    assert drawn[0] != drawn[1] and all(abs(d / 0.34 - 1) <= 0.2 for d in drawn)
    # The draws reached the plant: the two runs' loops differ.
    errors = [r.split(",")[columns.index("max_tracking_error")] for r in rows[1:]]
    assert errors[0] != errors[1]
    # The SSP: the plant's own names on the connections, degrees converted on them.
    assert (
        armsim(["ssp", str(example), "--plant", str(foreign), "--out-dir", str(tmp_path), "--name", "Own"])
        == 0
    )
    with zipfile.ZipFile(tmp_path / "Own.ssp") as z:
        ssd = z.read("SystemStructure.ssd").decode()
        assert f"resources/{foreign.name}" in z.namelist()
    assert 'startConnector="arm.joint1.phi"' in ssd and 'endConnector="drive1.tau"' in ssd
    assert f'factor="{1 / (180 / math.pi)!r}"' in ssd


def test_armsim_installs_as_a_package(tmp_path):
    """`pip install .` gives `import armsim` outside the checkout, with its subpackages and the
    coupling table, and the `armsim` console script (built from a copy: setuptools writes build/
    into its source)."""
    source, target = tmp_path / "source", tmp_path / "site"
    shutil.copytree(ROOT / "armsim", source / "armsim", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", source)
    pip = [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation"]
    subprocess.run([*pip, "--target", str(target), str(source)], check=True, cwd=tmp_path)
    table = (ROOT / "arm-interface" / "coupling.toml").read_text()
    assert (target / "armsim" / "coupling.toml").read_text() == table
    # The subpackages too: `armsim sweep` and `armsim tune` run from an installed armsim.
    for module in ("sweep/cli.py", "tune/cli.py"):
        assert (target / "armsim" / module).exists(), module
    check = "import armsim.coupling as c, armsim; print(armsim.__file__); print(len(c.table().connections))"
    env = {"PYTHONPATH": str(target)}
    run = subprocess.run([sys.executable, "-c", check], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert str(target) in run.stdout and run.stdout.split()[-1] == "5"
    assert "armsim.__main__" in (target / "bin" / "armsim").read_text()
