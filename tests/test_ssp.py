"""ArmLoop.ssp (SSP 1.0, written by `python -m armsim ssp` from the default scenario and
arm-interface/coupling.toml): parsed and schema-validated by fmpy, every connector and parameter
checked against both modelDescription.xml files and the scenario, and run with fmpy's SSP
simulator. tests/test_engines.py runs it in libcosim and Ecos."""

import math
import zipfile
from xml.etree import ElementTree as ET

import numpy as np
from fmpy import read_model_description
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import Parameter, ParameterSet, find_components, get_connections, read_ssd
from support import ROOT, SSP, armsim, require, vec
from test_engines import DEFAULT, STEP, STOP_TIME, N, stepwise, tracking

from armsim import urdf
from armsim.coupling import wiring
from armsim.ssp import NS, PARAMETER_SET, parameters

# The text of an SSP value as its Python value.
VALUE = {"Real": float, "Integer": int, "Boolean": lambda text: text == "true"}


def bindings(ssd) -> dict[str, dict[str, Parameter]]:
    """Each component's parameters, their values converted from the file's text (fmpy's SSP
    simulator sets a Boolean to `value != 0.0`, which is true for the text "false")."""
    return {
        c.name: {
            p.name: Parameter(name=p.name, type=p.type, value=VALUE[p.type](p.value))
            for b in c.parameterBindings
            for p in b.parameterValues[0].parameters
        }
        for c in find_components(ssd.system)
    }


def test_connectors_and_parameters_are_the_tables(tmp_path):
    ssd = read_ssd(str(require(SSP)))  # validates against the SSP 1.0 XSD
    components = {c.name: c for c in find_components(ssd.system)}
    assert set(components) == {"plant", "controller"}
    with zipfile.ZipFile(SSP) as z:
        z.extractall(tmp_path)
    want = parameters(DEFAULT)
    for name, component in components.items():
        md = read_model_description(str(tmp_path / component.source))
        variables = {v.name: v for v in md.modelVariables}
        for connector in component.connectors:
            assert connector.name in variables, f"{name}.{connector.name}"
            assert variables[connector.name].causality == connector.kind, f"{name}.{connector.name}"
        # One set, of one name in every component, holding the scenario's values.
        assert {b.parameterValues[0].name for b in component.parameterBindings} == {PARAMETER_SET}
        given = bindings(ssd)[name]
        assert set(given) == set(want[name])
        for parameter in given.values():
            assert variables[parameter.name].causality == "parameter"
            assert parameter.type == variables[parameter.name].type
            assert parameter.value == want[name][parameter.name], parameter.name
    assert want["controller"]["command_delay"] == 1 and want["controller"]["x_hat0[1]"] == 0.1
    links = {(a.parent.name, a.name, b.parent.name, b.name) for a, b in get_connections(ssd.system)}
    tabled = {(c.source, o, c.target, i) for c in wiring("motor", "jacobi").connections for o, i in c.pairs()}
    assert links == tabled and len(links) == 9  # the measurements and the command; no currents


def test_the_step_is_annotated_for_omsimulator_and_libcosim():
    with zipfile.ZipFile(require(SSP)) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    oms = root.find(
        "ssd:System/ssd:Annotations/ssc:Annotation/oms:Annotations/oms:SimulationInformation/oms:FixedStepMaster",
        NS,
    )
    assert oms is not None and oms.get("description") == "oms-ma"
    assert float(oms.get("stepSize")) == STEP and float(oms.get("relativeTolerance")) == 1e-9
    osp = root.find(
        "ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation/osp:Algorithm/osp:FixedStepAlgorithm", NS
    )
    assert osp is not None and float(osp.get("baseStepSize")) == STEP


def test_fmpy_runs_the_ssp():
    ssd = read_ssd(str(require(SSP)))
    # fmpy's simulator takes the parameters as one set with component-prefixed names.
    given = [
        Parameter(name=f"{component}.{p.name}", type=p.type, value=p.value)
        for component, ps in bindings(ssd).items()
        for p in ps.values()
    ]
    r = simulate_ssp(
        str(SSP), stop_time=STOP_TIME, step_size=STEP, parameter_set=ParameterSet(parameters=given)
    )
    # A row holds the connectors after the step from its time; the last row is one step more
    # (fmpy adds up the time).
    q = np.column_stack([r[n] for n in (f"plant.{n}" for n in vec("q_meas"))])[:N]
    # fmpy steps each FMU with the values passed after the last step, 0 before the first: the
    # plant's first command is 0 (Jacobi masters pass the command of t_0).
    q_e, q_ref_e = stepwise(parameters(DEFAULT)["controller"], ("plant", "controller"), buffered=True)
    diff = np.abs(q - q_e[1:]).max()
    e = tracking(q_e, q_ref_e)
    print(
        f"fmpy SSP run: final |q - pi/6| {np.abs(q[-1] - math.pi / 6).max():.2e}; emulated: final {e[-1]:.3e}"
    )
    print(f"  max {e.max():.3e} rad; |q - q_emulated| {diff:.1e}")
    assert diff <= 1e-9
    assert np.abs(q[-1] - math.pi / 6).max() <= 1e-9


def test_a_urdf_arm_s_ssp_carries_its_chain(tmp_path):
    """`armsim ssp` of scenarios/anthropomorphic.toml: both components' ParameterSets hold the
    chain's parameters from its URDF (structure = 1 and the URDF's values), so any SSP master
    runs that arm."""
    out = armsim("ssp", ROOT / "scenarios" / "anthropomorphic.toml", "--out-dir", tmp_path)
    assert out.returncode == 0, out.stderr
    given = bindings(read_ssd(str(tmp_path / "anthropomorphic.ssp")))
    chain = urdf.read(ROOT / "scenarios" / "arms" / "anthropomorphic.urdf").parameters()
    for component in ("plant", "controller"):
        assert given[component]["structure"].value == 1
        assert given[component]["link3_mass"].value == chain["link3_mass"]
        assert [given[component][f"link3_inertia[{k}]"].value for k in range(1, 7)] == chain["link3_inertia"]
        assert [given[component][f"damping[{k}]"].value for k in range(1, 7)] == chain["damping"]
