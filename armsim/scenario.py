"""Scenario files: one TOML file per experiment (format 1, documented in scenarios/README.md).

A scenario sets the loop (closed or open), the actuator mode, the communication step and stop
time, the reference, any ArmPlant and SdreController parameter by its FMI name, the plot panels,
the figures of merit and the defaults of a Monte-Carlo sweep. Every field is checked when the
file is loaded, against the schema below and against the two FMUs' modelDescription.xml; a wrong
field is an error that names the file, the table and the field.
"""

from __future__ import annotations

import ast
import math
import operator
import tomllib
from dataclasses import dataclass, field, make_dataclass
from pathlib import Path

from armsim import urdf
from armsim.coupling import COUPLINGS
from armsim.coupling import table as coupling_table
from armsim.fmu import description
from armsim.paths import CONTROLLER, PLANT
from armsim.plant import DEFAULT_REL_TOL, INTERFACES, PlantError, PlantSpec, closest, interface_of, resolve

FORMAT = 1


class ScenarioError(ValueError):
    """A scenario file that cannot be run; the message names the file and the field."""


# --- numbers: a number, or a string with an arithmetic expression over numbers, pi and deg ---

_OPERATORS = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.Pow: operator.pow,
    ast.USub: operator.neg,
    ast.UAdd: operator.pos,
}
_CONSTANTS = {"pi": math.pi, "deg": math.pi / 180}


def _evaluate(node):
    if isinstance(node, ast.Constant) and type(node.value) in (int, float):
        return node.value
    if isinstance(node, ast.Name) and node.id in _CONSTANTS:
        return _CONSTANTS[node.id]
    if isinstance(node, ast.BinOp) and type(node.op) in _OPERATORS:
        left, right = _evaluate(node.left), _evaluate(node.right)
        if isinstance(node.op, ast.Pow) and abs(right) > 64:
            raise ValueError  # no 9**9**9: exponents stay small
        return _OPERATORS[type(node.op)](left, right)
    if isinstance(node, ast.UnaryOp) and type(node.op) in _OPERATORS:
        return _OPERATORS[type(node.op)](_evaluate(node.operand))
    raise ValueError


def number(value) -> float:
    """A finite TOML number, or an expression string such as "pi/6" or "10*deg"."""
    if isinstance(value, bool):
        raise ValueError("a boolean is not a number")
    if isinstance(value, int | float):
        result = float(value)
    elif isinstance(value, str):
        try:
            result = float(_evaluate(ast.parse(value, mode="eval").body))
        except (SyntaxError, ValueError, ZeroDivisionError, OverflowError, TypeError):
            raise ValueError(f"{value!r} is not a number or an expression over numbers, pi and deg") from None
    else:
        raise ValueError(f"{value!r} is not a number")
    if not math.isfinite(result):
        raise ValueError(f"{value!r} is not a finite number")
    return result


# --- the schema of the fixed tables ---


@dataclass(frozen=True)
class Field:
    kind: str  # "str", "number", "int", "bool", "vec3", "choice", "list", "names"
    default: object = None
    doc: str = ""
    choices: tuple = ()
    required: bool = False
    min: float | None = None  # inclusive bounds of numbers and integers
    max: float | None = None


# The Python type of each kind's value.
PYTHON_TYPES = {
    "str": str,
    "number": float,
    "int": int,
    "bool": bool,
    "vec3": tuple,
    "choice": str,
    "list": tuple,
    "names": tuple,
}

TOP = {
    "format": Field("int", required=True, doc="scenario format version, 1"),
    "title": Field("str", required=True, doc="one line: what the experiment is"),
    "description": Field("str", "", doc="a paragraph shown in the results page"),
}
SIMULATION = {
    "loop": Field("choice", "closed", choices=("closed", "open"), doc="closed: controller drives plant"),
    "mode": Field("choice", "motor", choices=tuple(coupling_table().modes), doc="motor: V drives DC motors"),
    "coupling": Field(
        "choice",
        "sequential",
        choices=COUPLINGS,
        doc="the master's order: sequential or jacobi (all values at once)",
    ),
    "step": Field("number", 1e-3, doc="communication step [s]", min=1e-9),
    "stop_time": Field("number", 3.0, doc="simulated time [s]", min=1e-9),
    "plant_rel_tol": Field(
        "number",
        DEFAULT_REL_TOL,
        doc="relative tolerance of the master's integrator for a Model Exchange plant ([plant] interface)",
        min=1e-14,
        max=1e-2,
    ),
}
REFERENCE_KINDS = ("quintic", "fixed_point", "cartesian")
REFERENCE = {
    "kind": Field("choice", "quintic", choices=REFERENCE_KINDS, doc="how the reference is made"),
    # quintic and cartesian
    "t_start": Field("number", None, doc="start time of the quintic [s]"),
    "t_final": Field("number", None, doc="end time of the quintic [s]"),
    "q_start": Field("vec3", None, doc="quintic start angles [rad]"),
    "qd_start": Field("vec3", None, doc="quintic start speeds [rad/s]"),
    "qdd_start": Field("vec3", None, doc="quintic start accelerations [rad/s2]"),
    "qd_goal": Field("vec3", None, doc="quintic goal speeds [rad/s]"),
    "qdd_goal": Field("vec3", None, doc="quintic goal accelerations [rad/s2]"),
    # quintic
    "q_goal": Field("vec3", None, doc="quintic goal angles [rad]"),
    # fixed_point
    "goal": Field("vec3", None, doc="fixed set point [rad] (a step: no path)"),
    # cartesian
    "tip_goal": Field(
        "vec3",
        None,
        doc="Cartesian goal (x [m], y [m], phi [rad]); of a chain (structure = 1), the tip's (x, y, z) [m]",
    ),
    "elbow": Field("int", None, doc="elbow branch, +1 or -1"),
}
# Which reference fields each kind accepts.
REFERENCE_FIELDS = {
    "quintic": {
        "kind",
        "t_start",
        "t_final",
        "q_start",
        "qd_start",
        "qdd_start",
        "q_goal",
        "qd_goal",
        "qdd_goal",
    },
    "fixed_point": {"kind", "goal"},
    "cartesian": {"kind", "t_start", "t_final", "q_start", "qd_start", "qdd_start", "qd_goal", "qdd_goal"}
    | {"tip_goal", "elbow"},
}
PANELS = (
    "angles",
    "speeds",
    "accelerations",
    "estimation",
    "tracking_error",
    "torque",
    "energy",
    "tip",
    "parameters",
)
PLOT = {
    "panels": Field("list", None, choices=PANELS, doc="panels of the main figure, top to bottom"),
}
MERIT = {
    "settle_bound": Field("number", 1e-3, doc="estimation error bound for the settling time", min=1e-300),
    # When a loop lost the arm (armsim.run.lost_the_arm): `run` fails, a sweep's row is diverged.
    "divergence": Field(
        "number",
        0.5,
        doc="tracking error [rad] over the run's last tenth above which the arm is lost",
        min=1e-300,
    ),
    "beyond_peak": Field(
        "number",
        0.5,
        doc="fraction of the run with the command beyond the actuator's peak above which the arm is lost",
        min=0,
        max=1,
    ),
    # After the start's transient: the figure the offset-free control is judged by.
    "late_from": Field("number", 0.5, doc="the late tracking error's start [s]", min=0),
}
# Fields that moved, and where to (a file that sets the old place is refused with the new).
MOVED = {("sweep", "divergence"): "[merit] divergence (run and sweep apply it alike)"}
SWEEP = {
    "runs": Field("int", 20, doc="number of runs (seeds first_seed, first_seed + 1, ...)", min=1),
    "first_seed": Field("int", 1, doc="seed of the first run", min=0),
    "uncertainty": Field("number", 0.2, doc="parametric uncertainty fraction (0.2 = +-20 %)", min=0, max=0.9),
    "uncertainty_mode": Field("choice", "once", choices=("once", "every_step"), doc="draw once or per step"),
    "noise_q_std": Field("number", 0.0, doc="angle measurement noise [rad] (seeded like the plant)", min=0),
    "noise_qd_std": Field("number", 0.0, doc="speed measurement noise [rad/s]", min=0),
    "time_limit": Field(
        "number", 300.0, doc="wall time [s] after which a run is stopped and failed", min=1e-3
    ),
    "perturb": Field(
        "names",
        (),
        doc="a foreign plant's [plant] parameters (its own names) the master draws with +-uncertainty",
    ),
}
# The [plant] keys that choose the plant rather than set its parameters.
PLANT_CHOICE = {
    "fmu": "the plant's FMU file, relative to the scenario file's folder (default: ArmPlant)",
    "interface": "CoSimulation or ModelExchange (default: Co-Simulation where the plant offers it)",
    "names": "[plant.names]: the coupling's names to the plant's (docs/interface.md section 2)",
}
THESIS = {
    "section": Field("str", "", doc="the thesis section and table"),
    "figures": Field("str", "", doc="the thesis figures this reproduces"),
    "reports": Field("str", "", doc="what the thesis reports, in words"),
    "comparison": Field("str", "", doc="how our result compares, and why it differs"),
}
TABLES = {
    "simulation": SIMULATION,
    "reference": REFERENCE,
    "plot": PLOT,
    "merit": MERIT,
    "sweep": SWEEP,
    "thesis": THESIS,
}
# Parameters the runner sets itself, and where a scenario sets them instead.
RESERVED = {
    "actuator_mode": "[simulation] mode",
    "output_mode": "[simulation] mode",
    "reference_mode": "[reference] kind",
    "target_space": "[reference] kind",
    **{name: "[reference]" for name in ("t_start", "t_final", "q_start", "qd_start", "qdd_start")},
    **{name: "[reference]" for name in ("q_goal", "qd_goal", "qdd_goal", "elbow")},
    **{name: "[reference] tip_goal" for name in ("tip_goal_x", "tip_goal_y", "tip_goal_phi")},
    **{name: "[reference] kind = 'fixed_point'" for name in ("q_ref_in", "qd_ref_in", "qdd_ref_in")},
}


# The [sweep] table's values, one field per SWEEP entry.
Sweep = make_dataclass("Sweep", [(name, PYTHON_TYPES[f.kind]) for name, f in SWEEP.items()], frozen=True)
Sweep.__module__ = __name__  # importable by name, as pickle (and so Dask) needs; Python 3.11 sets none


@dataclass(frozen=True)
class Scenario:
    path: Path
    title: str
    description: str
    loop: str
    mode: str
    coupling: str
    step: float
    stop_time: float
    reference: dict
    reference_kind: str | None = None
    uses_observer: bool = False
    plant: dict = field(default_factory=dict)
    controller: dict = field(default_factory=dict)
    panels: tuple = ()
    settle_bound: float = 1e-3
    divergence: float = 0.5
    beyond_peak: float = 0.5
    late_from: float = 0.5
    sweep: Sweep | None = None
    thesis: dict = field(default_factory=dict)
    # The plant: its file, names and interface ([plant] fmu, names, interface; armsim.plant).
    plant_spec: PlantSpec = field(default_factory=PlantSpec)
    # The URDF file and tip link the controller's chain was read from ([controller] urdf).
    controller_urdf: tuple[Path, str | None] | None = None
    # The [tune] table as written: armsim.tune.spec reads and checks it (it needs the figures of
    # merit, which armsim.run defines on top of this module).
    tune: dict | None = None

    @property
    def name(self) -> str:
        return self.path.stem

    def controller_parameters(self) -> dict:
        """The controller's start values: the [controller] table plus the reference's."""
        return {**self.controller, **self.reference}


class _Checker:
    def __init__(self, path: Path):
        self.path = path

    def fail(self, where: str, message: str):
        raise ScenarioError(f"{self.path}: {where}: {message}")

    def value(self, where: str, spec: Field, value):
        try:
            if spec.kind == "str":
                if not isinstance(value, str):
                    raise ValueError(f"expected a string, got {value!r}")
                return value
            if spec.kind in ("number", "int"):
                if spec.kind == "int" and (isinstance(value, bool) or not isinstance(value, int)):
                    raise ValueError(f"expected an integer, got {value!r}")
                x = value if spec.kind == "int" else number(value)
                if (spec.min is not None and x < spec.min) or (spec.max is not None and x > spec.max):
                    low = "-inf" if spec.min is None else f"{spec.min:g}"
                    high = "inf" if spec.max is None else f"{spec.max:g}"
                    raise ValueError(f"{x:g} is outside [{low}, {high}]")
                return x
            if spec.kind == "bool":
                if not isinstance(value, bool):
                    raise ValueError(f"expected true or false, got {value!r}")
                return value
            if spec.kind == "choice":
                if value not in spec.choices:
                    raise ValueError(f"expected one of {', '.join(map(repr, spec.choices))}, got {value!r}")
                return value
            if spec.kind == "vec3":
                if not isinstance(value, list) or len(value) != 3:
                    raise ValueError(f"expected a list of 3 numbers, got {value!r}")
                return [number(v) for v in value]
            if spec.kind == "names":
                if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
                    raise ValueError(f"expected a list of names, got {value!r}")
                return tuple(value)
            if spec.kind == "list":
                if not isinstance(value, list) or any(v not in spec.choices for v in value):
                    raise ValueError(
                        f"expected a list of {', '.join(map(repr, spec.choices))}, got {value!r}"
                    )
                return list(value)
        except ValueError as e:
            self.fail(where, str(e))
        raise AssertionError(spec.kind)

    def table(self, name: str, schema: dict, data) -> dict:
        where = f"[{name}]" if name else "top level"
        if not isinstance(data, dict):
            self.fail(where, "expected a table")
        for key in data:
            if key not in schema:
                known = (
                    ", ".join(schema)
                    if name
                    else ", ".join([*schema, *(f"[{t}]" for t in (*TABLES, "plant", "controller"))])
                )
                self.fail(f"{where} {key}", f"unknown field (known: {known})")
        out = {}
        for key, spec in schema.items():
            if key in data:
                out[key] = self.value(f"{where} {key}", spec, data[key])
            elif spec.required:
                self.fail(f"{where} {key}", "missing (required)")
            else:
                out[key] = spec.default
        return out


class ParameterTable:
    """The parameters of one FMU, from its modelDescription.xml: array name → FMI names and type."""

    def __init__(self, fmu: Path):
        if not Path(fmu).exists():
            raise FileNotFoundError(f"{fmu} not found: build the FMUs with `cargo run -p fmu-pack`")
        md = description(fmu)
        self.model = md.modelName
        self.arrays: dict[str, list] = {}
        # Start values by FMI name, typed (the FMU's defaults for what a scenario leaves out).
        kinds = {"Real": float, "Integer": int, "Boolean": lambda text: text == "true"}
        self.starts = {v.name: kinds[v.type](v.start) for v in md.modelVariables if v.start is not None}
        for v in md.modelVariables:
            if v.causality in ("parameter", "input"):
                base = v.name.split("[")[0]
                self.arrays.setdefault(base, []).append(v)

    def expand(self, check: _Checker, table: str, data: dict) -> dict:
        """{"Q": [..6], "R": 0.05, "use_observer": false} → {"Q[1]": …, "R[1]": 0.05, …}."""
        if not isinstance(data, dict):
            check.fail(f"[{table}]", "expected a table")
        out = {}
        for key, value in data.items():
            where = f"[{table}] {key}"
            if key in RESERVED:
                check.fail(where, f"set by the runner; use {RESERVED[key]}")
            if key not in self.arrays:
                close = sorted(n for n in self.arrays if n.lower() == key.lower())
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                check.fail(where, f"{self.model} has no parameter or input {key!r}{hint}")
            variables = self.arrays[key]
            if variables[0].causality == "input" and not key.endswith("_in"):
                check.fail(where, f"{key!r} is an input of {self.model}, connected by the master")
            if key in urdf.VECTORS and not isinstance(value, list):
                check.fail(
                    where,
                    f"expected {len(variables)} values: {key} is a vector or tensor, so one value for "
                    "every element would be another one, not a scaled one (docs/interface.md)",
                )
            values = value if isinstance(value, list) else [value] * len(variables)
            if len(values) != len(variables):
                check.fail(where, f"expected {len(variables)} values (or one for all), got {len(values)}")
            for var, item in zip(variables, values, strict=True):
                out[var.name] = check.value(where, _FMI_KINDS[var.type], item)
        return out


_FMI_KINDS = {"Real": Field("number"), "Integer": Field("int"), "Boolean": Field("bool")}


def _reference(check: _Checker, data: dict, loop: str, chain: bool = False) -> dict:
    """The [reference] table as controller start values; `chain`: the controller is told a chain
    (`structure` = 1), whose Cartesian goal is the tip's point (x, y, z)."""
    if loop == "open":
        if data:
            check.fail("[reference]", "an open-loop scenario has no reference (remove the table)")
        return {}
    ref = check.table("reference", REFERENCE, data)
    kind = ref["kind"]
    for key in data:
        if key not in REFERENCE_FIELDS[kind]:
            check.fail(f"[reference] {key}", f"not a field of kind = {kind!r}")
    out = {}
    if kind == "fixed_point":
        if ref["goal"] is None:
            check.fail("[reference] goal", "missing (required for kind = 'fixed_point')")
        out["reference_mode"] = 1
        for k in range(3):
            out[f"q_ref_in[{k + 1}]"] = ref["goal"][k]
            out[f"qd_ref_in[{k + 1}]"] = 0.0
            out[f"qdd_ref_in[{k + 1}]"] = 0.0
        return out
    out["reference_mode"] = 0
    if kind == "cartesian":
        if ref["tip_goal"] is None:
            check.fail("[reference] tip_goal", "missing (required for kind = 'cartesian')")
        out["target_space"] = 1
        names = ("tip_goal_x", "tip_goal_y", "tip_goal_z" if chain else "tip_goal_phi")
        for name, value in zip(names, ref["tip_goal"], strict=True):
            out[name] = value
        if ref["elbow"] is not None:
            if ref["elbow"] not in (-1, 1):
                check.fail("[reference] elbow", f"expected +1 or -1, got {ref['elbow']}")
            out["elbow"] = ref["elbow"]
    for name in ("t_start", "t_final"):
        if ref[name] is not None:
            out[name] = ref[name]
    for name in ("q_start", "qd_start", "qdd_start", "q_goal", "qd_goal", "qdd_goal"):
        if ref[name] is not None:
            for k in range(3):
                out[f"{name}[{k + 1}]"] = ref[name][k]
    return out


def check_timing(step: float, stop_time: float):
    """The communication grid: positive, finite, and a whole number of steps."""
    if not (math.isfinite(step) and math.isfinite(stop_time) and step > 0 and stop_time > 0):
        raise ValueError(f"step ({step:g}) and stop_time ({stop_time:g}) must be positive and finite")
    if step > stop_time:
        raise ValueError(f"step ({step:g}) is longer than stop_time ({stop_time:g})")
    n = stop_time / step
    if abs(n - round(n)) > 1e-9 * max(1.0, n):
        raise ValueError(f"stop_time ({stop_time:g}) is not a whole number of steps ({step:g})")


def default_panels(loop: str, observer: bool) -> tuple:
    if loop == "open":
        return ("angles", "speeds", "energy")
    return ("angles", "speeds", "tracking_error") + (("estimation",) if observer else ())


def _plant_spec(check: _Checker, path: Path, data: dict, plant_fmu: Path | None, rel_tol: float) -> PlantSpec:
    """[plant] fmu, interface and names (removed from `data`, which keeps the parameters);
    `plant_fmu` (--plant) replaces the file's `fmu`."""
    fmu = data.pop("fmu", None)
    if fmu is not None and not isinstance(fmu, str):
        check.fail("[plant] fmu", f"expected a path, got {fmu!r}")
    interface = data.pop("interface", "auto")
    if interface not in INTERFACES[1:] and interface != "auto":
        check.fail("[plant] interface", f"expected 'CoSimulation' or 'ModelExchange', got {interface!r}")
    names = data.pop("names", {})
    if not isinstance(names, dict):
        check.fail("[plant.names]", "expected a table")
    if plant_fmu is not None:
        chosen = Path(plant_fmu)
    elif fmu is not None:
        chosen = (path.parent / fmu).resolve()
    else:
        chosen = PLANT
    if not chosen.exists():
        where = "--plant" if plant_fmu is not None else "[plant] fmu"
        built = (
            " (build it with `cargo run -p fmu-pack`)"
            if chosen == PLANT
            else " (the worked example's: build it with scripts/example-plant.sh)"
            if "examples" in chosen.parts
            else ""
        )
        check.fail(where, f"{chosen}: no such file{built}")
    return PlantSpec(chosen, names, interface, rel_tol)


def _check_perturb(check: _Checker, spec: PlantSpec, sweep: dict):
    """[sweep] perturb names Real parameters of a plant that does not draw its own uncertainty
    (ArmPlant does: `uncertainty`), and such a plant draws once per run."""
    if not sweep["perturb"]:
        return
    parameters = ParameterTable(spec.fmu).arrays
    if "uncertainty_seed" in parameters:
        check.fail("[sweep] perturb", f"{spec.fmu.name} draws its own uncertainty: set [sweep] uncertainty")
    if sweep["uncertainty_mode"] != "once":
        check.fail("[sweep] uncertainty_mode", "the master draws a foreign plant's parameters once per run")
    reals = [n for n, v in parameters.items() if v[0].causality == "parameter" and v[0].type == "Real"]
    for name in sweep["perturb"]:
        if name not in reals:
            check.fail(
                "[sweep] perturb",
                f"{spec.fmu.name} has no Real parameter {name!r} (closest first: {closest(name, reals)})",
            )


# What a table may set beside `urdf`: what a URDF cannot state in full.
BESIDE_URDF = ("gravity", "damping")


def _with_urdf(check: _Checker, table: str, base: Path, data: dict) -> dict:
    """`data` with its `urdf` key (a path relative to `base`) replaced by the chain's parameters
    (armsim.urdf, docs/interface.md `structure` = 1). A parameter the URDF gives may not be set
    beside it, so that each has one way to be set, except the two a URDF cannot state in full:
    `gravity` (it has none) and `damping` (only the diagonal: the thesis's dissipation is not)."""
    if "urdf" not in data:
        return data
    data = dict(data)
    given, tip = data.pop("urdf"), data.pop("tip", None)
    if not isinstance(given, str):
        check.fail(f"[{table}] urdf", f"expected a path, got {given!r}")
    if tip is not None and not isinstance(tip, str):
        check.fail(f"[{table}] tip", f"expected a link's name, got {tip!r}")
    try:
        chain = urdf.read(base / given, tip=tip)
    except urdf.UrdfError as e:
        check.fail(f"[{table}] urdf", str(e))
    parameters = chain.parameters()
    for key in data:
        if key in parameters and key not in BESIDE_URDF:
            check.fail(
                f"[{table}] {key}",
                f"given by [{table}] urdf ({given}): change it in the URDF, or leave urdf out and set "
                "every chain parameter here",
            )
    return {**parameters, **data}


def _controller_urdf(data: dict, base: Path, before: tuple | None) -> tuple | None:
    """The URDF file (and tip) a [controller] table names, else `before`."""
    if isinstance(data.get("urdf"), str):
        return base / data["urdf"], data.get("tip")
    return before


def _merged_controller(
    check: _Checker, data: dict, controller_file: Path | None
) -> tuple[dict, tuple | None, dict]:
    """The scenario's [controller] with the [controller] table of `controller_file` (--controller,
    e.g. `armsim identify`'s or `armsim tune`'s output) over it; a `urdf` in either is read
    relative to its file. Also the URDF (path, tip) the merged table's chain is from, the file's
    over the scenario's, and the scenario's [reference] with the file's `[reference] t_final`
    (what `armsim tune` writes where it searched the quintic's duration) over it."""
    given = data.get("controller", {})
    own = _with_urdf(check, "controller", check.path.parent, given)
    source = _controller_urdf(given, check.path.parent, None)
    reference = data.get("reference", {})
    if controller_file is None:
        return own, source, reference
    try:
        extra = tomllib.loads(Path(controller_file).read_text())
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ScenarioError(f"{controller_file}: cannot read it as TOML: {e}") from None
    # `armsim urdf`'s tables also hold the plant's: --controller reads the controller's only.
    timing = extra.get("reference", {})
    if (
        set(extra) - {"plant", "reference"} != {"controller"}
        or not isinstance(extra["controller"], dict)
        or not isinstance(timing, dict)
        or set(timing) - {"t_final"}
    ):
        raise ScenarioError(
            f"{controller_file}: expected one [controller] table of SdreController parameters"
            " (and at most a [reference] t_final)"
        )
    source = _controller_urdf(extra["controller"], Path(controller_file).parent, source)
    extra = _with_urdf(
        _Checker(Path(controller_file)), "controller", Path(controller_file).parent, extra["controller"]
    )
    return {**own, **extra}, source, {**reference, **timing}


def load(
    path: Path | str,
    plant_fmu: Path | None = None,
    controller_fmu: Path = CONTROLLER,
    controller_file: Path | None = None,
) -> Scenario:
    """Reads and checks a scenario file. Raises ScenarioError naming the file and the field.
    `plant_fmu` replaces the plant the file names (--plant); `controller_file`'s [controller]
    table is merged over the scenario's (--controller)."""
    path = Path(path)
    check = _Checker(path)
    try:
        with path.open("rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such scenario file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ScenarioError(f"{path}: not valid TOML: {e}") from None
    except OSError as e:
        raise ScenarioError(f"{path}: cannot read it: {e.strerror or e}") from None
    tables = (*TABLES, "plant", "controller", "tune")
    top = check.table("", TOP, {key: value for key, value in data.items() if key not in tables})
    for name in tables:
        if name in data and not isinstance(data[name], dict):
            check.fail(f"[{name}]", "expected a table")
    if top["format"] != FORMAT:
        check.fail("format", f"this armsim reads format {FORMAT}, the file says {top['format']}")
    sim = check.table("simulation", SIMULATION, data.get("simulation", {}))
    try:
        check_timing(sim["step"], sim["stop_time"])
    except ValueError as e:
        check.fail("[simulation]", str(e))
    given_plant = dict(data.get("plant", {}))
    spec = _plant_spec(check, path, given_plant, plant_fmu, sim["plant_rel_tol"])
    if "urdf" in given_plant and "structure" not in ParameterTable(spec.fmu).arrays:
        check.fail(
            "[plant] urdf",
            f"{spec.fmu.name} takes no chain parameters (structure): a URDF describes ArmPlant's arm, "
            "while a plant of another make is its own description",
        )
    given_plant = _with_urdf(check, "plant", path.parent, given_plant)
    try:
        interface_of(spec)
        resolve(spec, sim["mode"], sim["coupling"])
    except PlantError as e:
        check.fail("[plant]", str(e))
    plant = ParameterTable(spec.fmu).expand(check, "plant", given_plant)
    if sim["loop"] == "open":
        if "controller" in data:
            check.fail("[controller]", "an open-loop scenario has no controller (remove the table)")
        controller, defaults, controller_urdf = {}, {}, None
        given_reference = data.get("reference", {})
    else:
        table = ParameterTable(controller_fmu)
        merged, controller_urdf, given_reference = _merged_controller(check, data, controller_file)
        controller, defaults = table.expand(check, "controller", merged), table.starts
    reference = _reference(check, given_reference, sim["loop"], controller.get("structure") == 1)
    plot = check.table("plot", PLOT, data.get("plot", {}))
    for (table, key), now in MOVED.items():
        if isinstance(data.get(table), dict) and key in data[table]:
            check.fail(f"[{table}] {key}", f"moved to {now}")
    merit = check.table("merit", MERIT, data.get("merit", {}))
    sweep = check.table("sweep", SWEEP, data.get("sweep", {}))
    given = data.get("sweep", {})
    if "uncertainty" not in given and plant.get("uncertainty"):
        sweep["uncertainty"] = plant["uncertainty"]
    if "uncertainty_mode" not in given and "uncertainty_mode" in plant:
        sweep["uncertainty_mode"] = ("once", "every_step")[plant["uncertainty_mode"] != 0]
    thesis = check.table("thesis", THESIS, data.get("thesis", {}))
    _check_perturb(check, spec, sweep)
    observer = sim["loop"] == "closed" and controller.get("use_observer", defaults.get("use_observer"))
    if plot["panels"] is not None:
        if not plot["panels"]:
            check.fail("[plot] panels", "empty (leave it out for the default panels)")
        needs = {"tracking_error": "a closed loop", "estimation": "the observer (use_observer = true)"}
        for panel, need in needs.items():
            if panel in plot["panels"] and not (
                observer if panel == "estimation" else sim["loop"] == "closed"
            ):
                check.fail("[plot] panels", f"{panel!r} needs {need}")
    if reference.get("reference_mode") == 0:  # the quintic's times, or the controller's defaults
        t0, tf = (reference.get(name, defaults[name]) for name in ("t_start", "t_final"))
        if not t0 < tf:
            check.fail("[reference] t_final", f"must be later than t_start ({tf:g} <= {t0:g})")
    return Scenario(
        path=path,
        title=top["title"],
        description=top["description"],
        loop=sim["loop"],
        mode=sim["mode"],
        coupling=sim["coupling"],
        step=sim["step"],
        stop_time=sim["stop_time"],
        reference=reference,
        reference_kind=data.get("reference", {}).get("kind", "quintic") if sim["loop"] == "closed" else None,
        plant=plant,
        controller=controller,
        uses_observer=observer,
        panels=tuple(plot["panels"]) if plot["panels"] else default_panels(sim["loop"], observer),
        settle_bound=merit["settle_bound"],
        divergence=merit["divergence"],
        beyond_peak=merit["beyond_peak"],
        late_from=merit["late_from"],
        sweep=Sweep(**sweep),
        thesis=thesis,
        plant_spec=spec,
        controller_urdf=controller_urdf,
        tune=data.get("tune"),
    )
