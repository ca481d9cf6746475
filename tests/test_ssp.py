"""ArmLoop.ssp (SSP 1.0): parsed and schema-validated by fmpy, every connector checked against
both modelDescription.xml files, and run with fmpy's SSP simulator."""

import math
import zipfile

import numpy as np
from fmpy import read_model_description
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import Parameter, ParameterSet, find_components, get_connections, read_ssd
from support import SSP, require


def test_connectors_match_the_model_descriptions(tmp_path):
    ssd = read_ssd(str(require(SSP)))  # validates against the SSP 1.0 XSD
    components = {c.name: c for c in find_components(ssd.system)}
    assert set(components) == {"plant", "controller"}
    with zipfile.ZipFile(SSP) as z:
        z.extractall(tmp_path)
    for name, component in components.items():
        md = read_model_description(str(tmp_path / component.source))
        variables = {v.name: v for v in md.modelVariables}
        for connector in component.connectors:
            assert connector.name in variables, f"{name}.{connector.name}"
            assert variables[connector.name].causality == connector.kind, f"{name}.{connector.name}"
        for binding in component.parameterBindings:
            for parameter in binding.parameterValues[0].parameters:
                assert variables[parameter.name].causality == "parameter"
    links = {(a.parent.name, a.name, b.parent.name, b.name) for a, b in get_connections(ssd.system)}
    for k in (1, 2, 3):
        assert ("plant", f"q_meas[{k}]", "controller", f"q_meas[{k}]") in links
        assert ("plant", f"qd_meas[{k}]", "controller", f"qd_meas[{k}]") in links
        assert ("controller", f"V[{k}]", "plant", f"V[{k}]") in links
    assert len(links) == 9


def test_fmpy_runs_the_ssp():
    ssd = read_ssd(str(require(SSP)))
    # fmpy's simulator takes the parameters as one set with component-prefixed names.
    parameters = [
        Parameter(name=f"{c.name}.{p.name}", type=p.type, value=p.value)
        for c in find_components(ssd.system)
        for b in c.parameterBindings
        for p in b.parameterValues[0].parameters
    ]
    r = simulate_ssp(
        str(SSP), stop_time=3.0, step_size=1e-3, parameter_set=ParameterSet(parameters=parameters)
    )
    q = np.column_stack([r[f"plant.q_meas[{k}]"] for k in (1, 2, 3)])
    volts = np.column_stack([r[f"controller.V[{k}]"] for k in (1, 2, 3)])
    # fmpy steps the components one after the other and passes values afterwards, so the command
    # lags one step behind docs/interface.md's order; the loop still settles on the goal.
    print(f"fmpy SSP run: final q {q[-1]}, |V| max {np.abs(volts).max():.2f}")
    assert np.abs(q[-1] - math.pi / 6).max() < 1e-4
    assert np.abs(volts).max() <= 12.0
