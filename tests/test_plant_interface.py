"""ArmPlant's modelDescription.xml, documentation and binary, as an importer sees them."""

import re
import subprocess
import zipfile

from fmpy.validation import validate_fmu
from support import MOTOR_PARAMETERS, PLANT, description, require, unzipped, vec

INPUTS = vec("V") + vec("tau")
OUTPUTS = (
    vec("q") + vec("qd") + vec("q_meas") + vec("qd_meas") + vec("i") + vec("tau_motor") + vec("V_applied")
) + ["tip_x", "tip_y", "tip_z", "tip_phi", "energy"]
# Added beyond docs/interface.md: the parameters in use (the uncertainty's draw).
DRAWN = [
    f"{name}_actual[{k}]"
    for name in ("m", "l", "cm", "I", "b_v", "J_m", "K_m", "K_g", "R_a", "L_a")
    for k in (1, 2, 3)
]
PARAMETERS = (
    ["actuator_mode"]
    + vec("m") + vec("l") + vec("cm") + vec("I") + vec("mu")
    + ["g"] + MOTOR_PARAMETERS
    + vec("q0") + vec("qd0")
    + ["uncertainty", "uncertainty_seed", "uncertainty_mode", "noise_q_std", "noise_qd_std", "noise_seed"]
)  # fmt: skip
DEFAULTS = {
    "m[1]": 0.275, "l[2]": 0.157, "cm[3]": 0.5, "I[1]": 5.6487e-4, "mu[2]": 0.15, "g": 9.81,
    "b_v[1]": 7.6e-7, "J_m[2]": 2.8e-6, "K_m[3]": 3.95e-2, "K_g[1]": 3.95e-2, "R_a[2]": 8.33,
    "L_a[3]": 6.17e-3, "N_gear[1]": 40.0, "V_max[2]": 12.0, "i_peak[3]": 1.44, "tau_peak[1]": 2.3,
}  # fmt: skip


def test_fmpy_validation_is_clean():
    assert validate_fmu(str(require(PLANT))) == []


def test_interface_names_causality_and_defaults():
    md = description(PLANT)
    by_name = {v.name: v for v in md.modelVariables}
    for name in INPUTS:
        assert by_name[name].causality == "input" and by_name[name].variability == "continuous"
    for name in OUTPUTS:
        assert by_name[name].causality == "output", name
    for name in PARAMETERS:
        assert by_name[name].causality == "parameter", name
        assert by_name[name].variability == "fixed", name
    for name, value in DEFAULTS.items():
        assert float(by_name[name].start) == value, name
    assert by_name["actuator_mode"].type == "Integer"
    assert all(v.description for v in md.modelVariables)
    vrs = [v.valueReference for v in md.modelVariables]
    assert len(set(vrs)) == len(vrs)


def test_units_are_declared_in_si_base_units():
    md = description(PLANT)
    units = {u.name: u for u in md.unitDefinitions}
    for v in md.modelVariables:
        if v.unit:
            assert v.unit in units, v.name
    by_name = {v.name: v for v in md.modelVariables}
    assert by_name["V[1]"].unit == "V" and by_name["tau[2]"].unit == "N.m"
    volt = units["V"].baseUnit
    assert (volt.kg, volt.m, volt.s, volt.A) == (1, 2, -3, -1)
    assert units["rad"].baseUnit.rad == 1


def test_model_structure_states_true_dependencies():
    md = description(PLANT)
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    assert [u.variable for u in md.outputs] == outputs
    deps = {u.variable.name: [d.name for d in u.dependencies] for u in md.outputs}
    # Knowns are the inputs and (Model Exchange) the continuous states q, qd, i.
    for k in (1, 2, 3):
        assert deps[f"q[{k}]"] == [f"q[{k}]"] and deps[f"q_meas[{k}]"] == [f"q[{k}]"]
        assert deps[f"V_applied[{k}]"] == [f"V[{k}]"]
        assert deps[f"tau_motor[{k}]"] == [f"tau[{k}]", f"i[{k}]"]
    derivatives = {u.variable.name: [d.name for d in u.dependencies] for u in md.derivatives}
    assert list(derivatives) == vec("qd") + vec("qdd") + vec("di")
    assert derivatives["qd[2]"] == ["qd[2]"]
    assert derivatives["di[3]"] == ["V[3]", "qd[3]", "i[3]"]
    assert set(derivatives["qdd[1]"]) == set(vec("q") + vec("qd") + vec("i") + vec("tau"))
    initial = {u.variable.name: u.dependencies for u in md.initialUnknowns}
    assert set(initial) == set(OUTPUTS + DRAWN + vec("qdd") + vec("di"))
    assert all(deps[name] == [] for name in DRAWN), "the draw depends on no input or state"
    assert initial["qdd[1]"] is None, "no dependencies attribute: depends on all knowns"
    initial = {name: [d.name for d in deps or []] for name, deps in initial.items()}
    assert initial["q[2]"] == ["q0[2]"]
    assert initial["i[1]"] == []


def test_experiment_and_capabilities():
    md = description(PLANT)
    assert md.defaultExperiment.stopTime == "3" and md.defaultExperiment.stepSize == "0.001"
    cs = md.coSimulation
    assert cs.modelIdentifier == "ArmPlant"
    assert md.modelExchange.modelIdentifier == "ArmPlant" and md.numberOfEventIndicators == 0
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert cs.canHandleVariableCommunicationStepSize
    assert not cs.canInterpolateInputs and not cs.providesDirectionalDerivative
    assert {c.name for c in md.logCategories} >= {"logEvents", "logStatusError"}


def test_archive_layout_and_documentation():
    with zipfile.ZipFile(require(PLANT)) as z:
        names = set(z.namelist())
        assert {"modelDescription.xml", "binaries/linux64/ArmPlant.so", "documentation/index.html"} <= names
        html = z.read("documentation/index.html").decode()
    for name in ["V", "tau", "q", "energy", "m", "R_a", "L_a", "N_gear", "uncertainty_seed", "noise_q_std"]:
        assert f"<code>{name}" in html, name
    assert "thesis Table 1" in html and "Dormand" in html


def test_shared_object_is_self_contained():
    so = f"{unzipped(PLANT)}/binaries/linux64/ArmPlant.so"
    out = subprocess.run(["ldd", so], capture_output=True, text=True, check=True).stdout
    print(out)
    libs = {re.split(r"[\s=]", line.strip())[0] for line in out.splitlines() if line.strip()}
    allowed = re.compile(r"^(linux-vdso|libc|libm|libgcc_s|libdl|libpthread|/lib64/ld-linux|ld-linux)")
    assert libs and all(allowed.match(lib) for lib in libs), libs
