"""The SSP 1.0 file of a scenario: the packaged FMUs wired by arm-interface/coupling.toml, with the
scenario's parameters (`python -m armsim ssp`; the default scenario's is target/fmu/ArmLoop.ssp).

An SSP is loaded by masters of every kind, and most exchange all values at once (libcosim, Ecos,
fmpy's `simulate_ssp`). So the file sets the controller's `command_delay` = 1 (docs/model.md §13):
its command then does not depend on the point's inputs, and a Jacobi master and one that follows
ModelStructure (OMSimulator) run the same loop. The measured currents are not wired (the Jacobi
coupling of the table): the current limit works from the estimated speed.

Every component's parameters form one ParameterSet named `default`, so a tool that applies sets
by name (Ecos: `init(parameter_set="default")`) gets the whole scenario in one go; a tool that
applies each component's first set (libcosim) gets it too. The step is given in libcosim's
fixed-step annotation and OMSimulator's simulation information, which the SSP standard allows.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from armsim.coupling import Wiring, mode_parameters, wiring
from armsim.fmu import description
from armsim.paths import CONTROLLER
from armsim.plant import Binding, resolve
from armsim.scenario import Scenario

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
}
PARAMETER_SET = "default"
# The coupling of the table whose connections the file makes, and the controller's delay.
COUPLING, COMMAND_DELAY = "jacobi", 1

for prefix, uri in NS.items():
    ET.register_namespace(prefix, uri)


def _tag(name: str) -> str:
    prefix, local = name.split(":")
    return f"{{{NS[prefix]}}}{local}"


def _el(parent, tag: str, /, **attributes) -> ET.Element:
    return ET.SubElement(parent, _tag(tag), {k: str(v) for k, v in attributes.items()})


def _value(kind: str, value) -> str:
    if kind == "Boolean":
        return "true" if value else "false"
    return repr(float(value)) if kind == "Real" else str(int(value))


def _wiring(s: Scenario) -> Wiring:
    return wiring(s.mode, COUPLING, controller_params={"command_delay": COMMAND_DELAY})


def _bindings(s: Scenario) -> dict[str, Binding]:
    """The plant's names (and unit factors) of the coupling's: the scenario's [plant.names]."""
    return resolve(s.plant_spec, s.mode, COUPLING)


def parameters(s: Scenario) -> dict[str, dict]:
    """{"plant": {...}, "controller": {...}}: the start values the file gives each FMU, the
    plant's by its own names (its mode parameters where it has them)."""
    wires = _wiring(s)
    modes = mode_parameters(s.mode)
    bindings = _bindings(s)
    plant_modes = {bindings[k].plant_name: v for k, v in modes["plant"].items() if k in bindings}
    controller = {**modes["controller"], "sample_time": s.step, "command_delay": COMMAND_DELAY}
    controller.update(wires.controller_sets)
    return {
        "plant": {**plant_modes, **s.plant},
        "controller": {**controller, **s.controller_parameters()},
    }


def system_structure(s: Scenario, name: str, controller_fmu: Path = CONTROLLER) -> bytes:
    """SystemStructure.ssd of the scenario `s`."""
    if s.loop != "closed":
        raise ValueError(f"{s.name} is an open-loop scenario: an SSP holds the closed loop")
    wires = _wiring(s)
    sources = {"plant": s.plant_spec.fmu, "controller": controller_fmu}
    bindings = _bindings(s)
    variables = {fmu: {v.name: v for v in description(p).modelVariables} for fmu, p in sources.items()}
    values = parameters(s)
    root = ET.Element(_tag("ssd:SystemStructureDescription"), {"version": "1.0", "name": name})
    system = _el(
        root,
        "ssd:System",
        name=name,
        description=f"{s.title} (command_delay = 1: the same loop in a Jacobi master and in one that follows"
        " ModelStructure; docs/interface.md section 2)",
    )
    elements = _el(system, "ssd:Elements")
    for fmu, path in sources.items():
        component = _el(
            elements,
            "ssd:Component",
            name=fmu,
            source=f"resources/{path.name}",
            type="application/x-fmu-sharedlibrary",
        )
        connectors = _el(component, "ssd:Connectors")
        for c in wires.connections:
            if fmu not in (c.source, c.target):
                continue
            for output, input_ in c.pairs():
                own, kind_ = (output, "output") if fmu == c.source else (input_, "input")
                unit = c.unit
                if fmu == "plant":
                    unit = _plant_unit(variables["plant"][bindings[own].plant_name], c.unit, bindings[own])
                    own = bindings[own].plant_name
                _el(_el(connectors, "ssd:Connector", name=own, kind=kind_), "ssc:Real", unit=unit)
        parameter_set = _el(
            _el(_el(_el(component, "ssd:ParameterBindings"), "ssd:ParameterBinding"), "ssd:ParameterValues"),
            "ssv:ParameterSet",
            version="1.0",
            name=PARAMETER_SET,
        )
        listed = _el(parameter_set, "ssv:Parameters")
        for parameter, value in values[fmu].items():
            v = variables[fmu].get(parameter)
            if v is None or v.causality != "parameter":
                raise ValueError(f"{path.name} has no parameter {parameter!r}")
            _el(_el(listed, "ssv:Parameter", name=parameter), f"ssv:{v.type}", value=_value(v.type, value))
    connections = _el(system, "ssd:Connections")
    for c in wires.connections:
        for output, input_ in c.pairs():
            plant_end = bindings[output if c.source == "plant" else input_]
            connection = _el(
                connections,
                "ssd:Connection",
                startElement=c.source,
                startConnector=plant_end.plant_name if c.source == "plant" else output,
                endElement=c.target,
                endConnector=plant_end.plant_name if c.target == "plant" else input_,
            )
            if plant_end.factor != 1.0:  # deg on the plant: converted on the connection (SSP 1.0 §5.3.3)
                factor = 1 / plant_end.factor if c.source == "plant" else plant_end.factor
                _el(connection, "ssc:LinearTransformation", factor=repr(factor), offset="0")
    experiment = _el(root, "ssd:DefaultExperiment", startTime=0, stopTime=repr(s.stop_time))
    rel_tol = variables["plant"].get("rel_tol")
    default = rel_tol.start if rel_tol is not None else s.plant_spec.rel_tol
    tolerance = float(values["plant"].get("rel_tol", default))
    _annotations(system, experiment, s, tolerance)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def _annotations(system: ET.Element, experiment: ET.Element, s: Scenario, tolerance: float):
    """The step for the tools that read it from their own annotations: OMSimulator's fixed-step
    master on the system (its importer needs one to load the file), with the plant's tolerance
    (a tolerance given to fmi2SetupExperiment replaces the plant's `rel_tol`), and libcosim's
    fixed-step algorithm on the experiment."""
    oms = _el(_el(system, "ssd:Annotations"), "ssc:Annotation", type="org.openmodelica")
    info = _el(_el(oms, "oms:Annotations"), "oms:SimulationInformation")
    _el(
        info,
        "oms:FixedStepMaster",
        description="oms-ma",
        stepSize=repr(s.step),
        relativeTolerance=repr(tolerance),
    )
    osp = _el(_el(experiment, "ssd:Annotations"), "ssc:Annotation", type="com.opensimulationplatform")
    _el(_el(osp, "osp:Algorithm"), "osp:FixedStepAlgorithm", baseStepSize=repr(s.step))


def _plant_unit(variable, coupling_unit: str, binding: Binding) -> str:
    """The unit of the plant's end of a connection: its declared one where the master converts."""
    if binding.factor == 1.0:
        return coupling_unit
    return variable.unit or variable.declaredType.unit


def write(s: Scenario, out_dir: Path, name: str, controller_fmu: Path = CONTROLLER) -> Path:
    """Writes `<name>.ssp` into `out_dir` and returns its path."""
    for path in (s.plant_spec.fmu, controller_fmu):
        if not path.exists():
            raise FileNotFoundError(f"{path} not found: build the FMUs with `cargo run -p fmu-pack`")
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{name}.ssp"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("SystemStructure.ssd", system_structure(s, name, controller_fmu), zipfile.ZIP_DEFLATED)
        for fmu in (s.plant_spec.fmu, controller_fmu):  # already compressed
            z.write(fmu, f"resources/{fmu.name}", zipfile.ZIP_STORED)
    return path
