"""arm-master with a plant of another make: ArmPlant repackaged as a Model Exchange-only FMU (the
master integrates it between communication points), and with other variable names and units
(bound to the coupling's by --plant-name). The plants are made here from target/fmu/ArmPlant.fmu:
only modelDescription.xml changes, so the binary computes what ArmPlant computes."""

import math
import subprocess
import time
import xml.etree.ElementTree as ET

import foreign
import numpy as np
import pytest
from support import CONTROLLER, PLANT, PLANT3, ROOT, require, vec

MASTER = ROOT / "target" / "release" / "arm-master"
# The default scenario's controller (scenarios/default.toml): the observer from the thesis's wrong
# estimate; torque mode as tests/test_native_master.py runs it.
X_HAT0 = [0.1, 0.05, 0.1, 0.05, 0.1, 0.05]
MOTOR = {f"x_hat0[{k + 1}]": v for k, v in enumerate(X_HAT0)}
TORQUE = {"use_observer": 0, **{f"measured[{k}]": 1 for k in range(1, 7)}}
# The renamed plant's names of the coupling's (a vector: its elements 1..3).
RENAMES = {
    "q_meas": "arm.sensor{k}.phi",
    "qd_meas": "arm.sensor{k}.omega",
    "i": "arm.motor{k}.current",
    "V": "arm.motor{k}.voltage",
    "tau": "arm.joint{k}.torque",
    "q": "arm.joint{k}.angle",
    "qd": "arm.joint{k}.speed",
}
MODE_SWITCH = "arm.drive_select"
DEG = 180 / math.pi  # a plant value in deg per coupling value in rad


def element_names(key):
    return [RENAMES[key].format(k=k) for k in (1, 2, 3)]


def repackage(source, target, edit):
    """`source` with its modelDescription.xml changed by `edit(root)` (tests/foreign.py)."""
    return foreign.repackage(require(source), target, edit=edit)


def variables(root):
    return {v.get("name"): v for v in root.iter("ScalarVariable")}


def drop(tag):
    def edit(root):
        root.remove(root.find(tag))

    return edit


# The units the foreign plants declare, defined in UnitDefinitions as FMI 2.0 asks.
UNITS = {
    "deg": {"rad": "1", "factor": repr(math.pi / 180)},
    "deg/s": {"rad": "1", "s": "-1", "factor": repr(math.pi / 180)},
    "mV": {"kg": "1", "m": "2", "s": "-3", "A": "-1", "factor": "0.001"},
    "Nm": {"kg": "1", "m": "2", "s": "-2"},
}


def define(root, units):
    definitions = root.find("UnitDefinitions")
    for unit in sorted(set(units)):
        ET.SubElement(ET.SubElement(definitions, "Unit", name=unit), "BaseUnit", UNITS[unit])


def rename(units=None):
    """Renames the coupling's variables (RENAMES, and actuator_mode) and declares `units` (key ->
    unit) on the renamed ones."""

    def edit(root):
        by_name = variables(root)
        for key, pattern in RENAMES.items():
            for k in (1, 2, 3):
                v = by_name[f"{key}[{k}]"]
                v.set("name", pattern.format(k=k))
                if units and key in units:
                    v.find("Real").set("unit", units[key])
        by_name["actuator_mode"].set("name", MODE_SWITCH)
        define(root, (units or {}).values())

    return edit


def declare(units):
    """Declares units (name -> unit) on variables that keep their names."""

    def edit(root):
        by_name = variables(root)
        for name, unit in units.items():
            by_name[name].find("Real").set("unit", unit)
        define(root, units.values())

    return edit


@pytest.fixture(scope="module")
def plants(tmp_path_factory):
    d = tmp_path_factory.mktemp("foreign-plants")
    return {
        "me_only": repackage(PLANT, d / "ArmPlantME.fmu", drop("CoSimulation")),
        "cs_only": repackage(PLANT, d / "ArmPlantCS.fmu", drop("ModelExchange")),
        "renamed": repackage(PLANT, d / "ArmPlantRenamed.fmu", rename()),
        "degrees": repackage(
            PLANT, d / "ArmPlantDeg.fmu", rename({"q_meas": "deg", "qd_meas": "deg/s", "q": "deg"})
        ),
        "millivolts": repackage(PLANT, d / "ArmPlantmV.fmu", declare({f"V[{k}]": "mV" for k in (1, 2, 3)})),
        "indicators": repackage(PLANT, d / "ArmPlantEvents.fmu", with_event_indicators),
        "newton_metres": repackage(
            PLANT, d / "ArmPlantNm.fmu", declare({f"tau[{k}]": "Nm" for k in (1, 2, 3)})
        ),
    }


def with_event_indicators(root):
    """ME only, and declaring event indicators (the binary has none: the master refuses the
    plant from its description, before any call)."""
    drop("CoSimulation")(root)
    root.set("numberOfEventIndicators", "2")


def mapping(keys=(*RENAMES, "actuator_mode")):
    flags = []
    for key in keys:
        names = MODE_SWITCH if key == "actuator_mode" else ",".join(element_names(key))
        flags += ["--plant-name", f"{key}={names}"]
    return flags


def master(tmp_path, plant, *flags, mode="motor", step=1e-3, stop_time=3.0, params=None, check=True):
    """Runs arm-master with its binary record; returns (the record by column, stderr, wall s)."""
    if not MASTER.exists():
        pytest.fail(f"{MASTER} is missing: cargo build --release -p fmu-master (./test.sh does)")
    out = tmp_path / f"run-{len(list(tmp_path.iterdir()))}.f64"
    cmd = [str(MASTER), "--plant", str(plant), "--controller", str(require(CONTROLLER)), "--mode", mode]
    cmd += ["--step", repr(step), "--stop-time", repr(stop_time), "--out", str(out), "--binary", *flags]
    for name, value in (params or {}).items():
        cmd += ["--controller-param", f"{name}={value!r}"]
    started = time.perf_counter()
    run = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - started
    if not check:
        return None, run.stderr, wall
    assert run.returncode == 0, run.stderr
    with out.open("rb") as f:
        names = f.readline().decode().strip().split(",")
        data = np.fromfile(f, dtype="<f8").reshape(-1, len(names))
    return {name: data[:, j] for j, name in enumerate(names)}, run.stderr, wall


def refused(tmp_path, plant, *flags, mode="motor"):
    _, stderr, _ = master(tmp_path, plant, *flags, mode=mode, stop_time=0.01, check=False)
    assert stderr.startswith("error: "), stderr
    return stderr


def angles(data, base="q"):
    return np.column_stack([data[n] for n in vec(base)])


@pytest.mark.parametrize(
    "mode, step, stop_time, params",
    [("motor", 1e-3, 3.0, MOTOR), ("torque", 1e-4, 1.0, TORQUE)],
    ids=["motor", "torque"],
)
def test_model_exchange_plant_matches_its_co_simulation(tmp_path, plants, mode, step, stop_time, params):
    """The ME-only plant, integrated by arm-master (the interface chosen by default), against
    ArmPlant's own fmi2DoStep: the same Dormand-Prince at the same tolerance, so within 1e-8 rad
    (in practice the same numbers)."""
    kw = dict(mode=mode, step=step, stop_time=stop_time, params=params)
    cs, _, cs_wall = master(tmp_path, require(PLANT), **kw)
    me, _, me_wall = master(tmp_path, plants["me_only"], **kw)
    assert list(me) == list(cs), "the same record"
    diff = np.abs(angles(me) - angles(cs)).max()
    cmd = "V" if mode == "motor" else "tau"
    u_diff = np.abs(angles(me, f"ctrl.{cmd}") - angles(cs, f"ctrl.{cmd}")).max()
    print(f"{mode}: max |q_ME - q_CS| = {diff:.1e} rad, command {u_diff:.1e}")
    print(f"{mode}: wall time of the whole process: ME {me_wall:.2f} s, CS {cs_wall:.2f} s")
    assert diff <= 1e-8
    assert np.abs(angles(cs)).max() > 0.1, "the arm must move"


@pytest.mark.parametrize("edition", [2, 3])
def test_model_exchange_asked_for_on_a_plant_with_both_interfaces(tmp_path, edition):
    """--plant-interface me on ArmPlant itself (FMI 2.0 and the FMI 3.0 edition), a shorter run."""
    plant = require(PLANT if edition == 2 else PLANT3)
    kw = dict(stop_time=0.5, params=MOTOR)
    cs, _, _ = master(tmp_path, plant, **kw)
    me, _, _ = master(tmp_path, plant, "--plant-interface", "me", **kw)
    diff = np.abs(angles(me) - angles(cs)).max()
    print(f"FMI {edition}.0: max |q_ME - q_CS| = {diff:.1e} rad")
    assert diff <= 1e-8


def test_the_tolerance_of_the_integration(tmp_path, plants):
    """--plant-rel-tol: a looser tolerance moves the ME run off the CS one, but only a little."""
    cs, _, _ = master(tmp_path, require(PLANT), stop_time=0.5, params=MOTOR)
    loose, _, _ = master(tmp_path, plants["me_only"], "--plant-rel-tol", "1e-5", stop_time=0.5, params=MOTOR)
    diff = np.abs(angles(loose) - angles(cs)).max()
    print(f"rel_tol 1e-5: max |q_ME - q_CS| = {diff:.1e} rad")
    assert 0 < diff < 1e-3


@pytest.mark.parametrize("mode", ["motor", "torque"])
def test_a_renamed_plant_runs_bit_for_bit_like_the_original(tmp_path, plants, mode):
    """Every variable the coupling uses renamed, and mapped back with --plant-name: the same run
    bit for bit. The record has the plant's outputs under its own names, then the mapped
    coupling outputs under the coupling's names."""
    kw = dict(mode=mode, stop_time=0.5, params=MOTOR if mode == "motor" else {})
    original, _, _ = master(tmp_path, require(PLANT), **kw)
    renamed, _, _ = master(tmp_path, plants["renamed"], *mapping(), **kw)
    back = {pattern.format(k=k): f"{key}[{k}]" for key, pattern in RENAMES.items() for k in (1, 2, 3)}
    own = [n for n in renamed if not n.startswith("ctrl.")]
    keys = ["q_meas", "qd_meas", *(["i"] if mode == "motor" else []), "q", "qd"]
    mapped = [n for key in keys for n in vec(key)]
    plant_columns = [n for n in original if not n.startswith("ctrl.") and n != "time"]
    assert own == ["time", *[renamed_name(n) for n in plant_columns], *mapped]
    assert [n for n in renamed if n.startswith("ctrl.")] == [n for n in original if n.startswith("ctrl.")]
    for name in renamed:
        expected = original[back.get(name, name)]
        assert np.array_equal(renamed[name], expected), name
    assert np.abs(renamed["q_meas[1]"]).max() > 0.01, "the arm must move"


def renamed_name(name):
    """The renamed plant's name of one of ArmPlant's."""
    key, _, k = name.partition("[")
    return RENAMES[key].format(k=k.rstrip("]")) if key in RENAMES and k else name


def test_a_partial_mapping_uses_the_plant_s_own_names_for_the_rest(tmp_path, plants):
    """Only the required keys mapped (motor mode): i, q, qd and actuator_mode are not the
    plant's names any more, so the currents are not wired (the controller then limits from the
    estimated speed), nothing sets the mode switch (the plant's default, motor mode), and the
    record adds the measurements only."""
    data, _, _ = master(
        tmp_path, plants["renamed"], *mapping(["q_meas", "qd_meas", "V"]), stop_time=0.2, params=MOTOR
    )
    coupling_columns = [n for key in ("q_meas", "qd_meas", "i", "q", "qd") for n in vec(key)]
    assert [n for n in data if n in coupling_columns] == [*vec("q_meas"), *vec("qd_meas")]
    assert np.abs(data["q_meas[1]"]).max() > 0.01


def test_a_declared_deg_is_converted_before_the_controller(tmp_path, plants):
    """The renamed plant declaring its measured angles in deg (and speeds in deg/s): the values are
    ArmPlant's, in rad, so the master's conversion is checked on its arithmetic: the mapped
    columns are the plant's values divided by 180/pi, and the controller received exactly those
    (without the observer its q_hat, qd_hat are the measurements it was given)."""
    data, _, _ = master(tmp_path, plants["degrees"], *mapping(), mode="torque", stop_time=0.2, params=TORQUE)
    for key in ("q_meas", "qd_meas", "q"):
        for k, plant_name in enumerate(element_names(key), start=1):
            raw, converted = data[plant_name], data[f"{key}[{k}]"]
            assert np.array_equal(converted, raw / DEG), (key, k)
            if key != "q":
                received = data[f"ctrl.{key[:-5]}_hat[{k}]"]
                assert np.array_equal(received, converted), (key, k)
    assert np.abs(data["arm.sensor1.phi"]).max() > 0.01, "the arm must move"
    # q_dot is not declared in deg: its mapped column is the plant's value.
    assert np.array_equal(data["qd[1]"], data["arm.joint1.speed"])


def test_a_unit_alias_is_accepted(tmp_path, plants):
    data, _, _ = master(tmp_path, plants["newton_metres"], mode="torque", stop_time=0.05, params=TORQUE)
    assert len(data["time"]) == 51


def test_a_wrong_name_names_the_key_and_lists_close_names(tmp_path, plants):
    names = element_names("q_meas")
    names[1] = "arm.sensr2.phi"
    flags = [*mapping(["qd_meas", "V"]), "--plant-name", "q_meas=" + ",".join(names)]
    message = refused(tmp_path, plants["renamed"], *flags)
    assert "--plant-name q_meas" in message and "'arm.sensr2.phi'" in message, message
    assert "outputs, closest first: arm.sensor2.phi, " in message, message
    # Right name, wrong causality: an input where an output is needed.
    flags = [*mapping(["qd_meas", "V"]), "--plant-name", "q_meas=" + ",".join(element_names("V"))]
    message = refused(tmp_path, plants["renamed"], *flags)
    assert "'arm.motor1.voltage' is an input of plant ArmPlant, not an output" in message, message
    # The commands: the plant's inputs are listed.
    flags = [*mapping(["q_meas", "qd_meas"]), "--plant-name", "V=arm.motor1.volt,b,c"]
    message = refused(tmp_path, plants["renamed"], *flags)
    assert "inputs, closest first: arm.motor1.voltage, " in message, message


def test_a_missing_required_key_is_an_error(tmp_path, plants):
    message = refused(tmp_path, plants["renamed"], *mapping(["q_meas", "V"]))
    assert "needs as qd_meas" in message and "--plant-name qd_meas=NAME1,NAME2,NAME3" in message, message
    # The plant's outputs ranked by their distance to qd_meas[1] (the renamed ones are far).
    assert "(its outputs, closest first: " in message and "(56 in all)" in message, message
    # In torque mode tau is required, V is not.
    message = refused(tmp_path, plants["renamed"], *mapping(["q_meas", "qd_meas", "V"]), mode="torque")
    assert "needs as tau" in message, message


def test_bad_mappings_are_errors(tmp_path, plants):
    message = refused(tmp_path, plants["renamed"], "--plant-name", "angle=a,b,c")
    assert "--plant-name angle: not a name of the coupling (use one of q_meas, qd_meas, i, V" in message
    message = refused(tmp_path, plants["renamed"], "--plant-name", "q_meas=arm.sensor1.phi")
    assert "q_meas is a vector: give three names" in message, message
    message = refused(tmp_path, plants["renamed"], *mapping(), "--plant-name", "q_meas=a,b,c")
    assert "--plant-name q_meas is given twice" in message, message
    message = refused(
        tmp_path, plants["renamed"], *mapping(RENAMES), "--plant-name", "actuator_mode=arm.joint1.angle"
    )
    assert "'arm.joint1.angle' is an output of plant ArmPlant, not a parameter" in message, message


def test_a_wrong_unit_names_the_variable_and_both_units(tmp_path, plants):
    message = refused(tmp_path, plants["millivolts"])
    assert "'V[1]' is in 'mV'; the coupling's V is in 'V'" in message, message
    # Torque mode does not use V: the same plant runs.
    data, _, _ = master(tmp_path, plants["millivolts"], mode="torque", stop_time=0.05, params=TORQUE)
    assert len(data["time"]) == 51


def test_an_interface_the_plant_lacks_is_an_error(tmp_path, plants):
    message = refused(tmp_path, plants["me_only"], "--plant-interface", "cs")
    assert (
        "Co-Simulation asked for (--plant-interface cs), but ArmPlant offers only Model Exchange" in message
    )
    message = refused(tmp_path, plants["cs_only"], "--plant-interface", "me")
    assert (
        "Model Exchange asked for (--plant-interface me), but ArmPlant offers only Co-Simulation" in message
    )
    message = refused(tmp_path, plants["me_only"], "--plant-interface", "both")
    assert "--plant-interface both: use cs or me" in message


def test_a_model_exchange_plant_with_event_indicators_is_refused(tmp_path, plants):
    """State events are not located by arm-master's integration, so such a plant is refused."""
    message = refused(tmp_path, plants["indicators"])
    assert (
        "ArmPlant has 2 event indicators: arm-master's Model Exchange integration does not locate" in message
    )


@pytest.mark.parametrize(
    "keys", [(*RENAMES, "actuator_mode"), ("q_meas", "qd_meas", "i", "V")], ids=["q", "q_meas"]
)
def test_the_abort_check_uses_the_mapped_angles(tmp_path, plants, keys):
    """--abort-error on the renamed plant: with q mapped it checks q, without it q_meas (the same
    values here: no noise); either way the run stops where the original's does (the currents
    wired in both, as in the original's loop)."""
    kw = dict(stop_time=1.0, params=MOTOR)
    original, stderr, _ = master(tmp_path, require(PLANT), "--abort-error", "0.01", **kw)
    assert "stopped at t = " in stderr and len(original["time"]) < 1001, stderr
    renamed, stderr, _ = master(tmp_path, plants["renamed"], *mapping(keys), "--abort-error", "0.01", **kw)
    assert np.array_equal(renamed["time"], original["time"]), stderr


def discrete_commands(root):
    """ME only, its torque inputs declared discrete."""
    drop("CoSimulation")(root)
    for k in (1, 2, 3):
        variables(root)[f"tau[{k}]"].set("variability", "discrete")


def test_a_model_exchange_plant_with_discrete_command_inputs_is_refused(tmp_path):
    plant = repackage(PLANT, tmp_path / "Discrete.fmu", discrete_commands)
    assert "'tau[1]' is a discrete input" in refused(tmp_path, plant, mode="torque")


def test_a_name_given_twice_is_refused(tmp_path, plants):
    flags = ["--plant-name", "tau=tau[1],tau[1],tau[3]"]
    assert "'tau[1]' is given twice" in refused(tmp_path, plants["me_only"], *flags, mode="torque")


def measured_voltages(root):
    """The voltage inputs renamed drive<k>.v, and the applied voltages' outputs named V[k]: the
    plant's own V are outputs, not the inputs the coupling needs."""
    by_name = variables(root)
    for k in (1, 2, 3):
        by_name[f"V[{k}]"].set("name", f"drive{k}.v")
        by_name[f"V_applied[{k}]"].set("name", f"V[{k}]")


def test_the_plant_s_own_names_count_only_with_the_key_s_causality(tmp_path):
    plant = repackage(PLANT, tmp_path / "MeasuredV.fmu", measured_voltages)
    assert "has no 'V[1]'" in refused(tmp_path, plant, mode="motor")
    assert "drive1.v" in refused(tmp_path, plant, mode="motor"), "the inputs, closest first"
