"""The plant of a loop, whichever FMU it is: ArmPlant, or a foreign arm with its own names, units and
interface (docs/interface.md §2, "Your own plant").

A `PlantSpec` says which file, how its variables map to the coupling's names (the plant-side names
of arm-interface/coupling.toml, plus `q` and `qd` for the figures), and whether it runs as
Co-Simulation or as Model Exchange integrated by the master. `open_plant` gives an instance that
every master addresses by the coupling's names, whatever the plant calls them: `Mapped` converts
the units (deg to rad and back), `ModelExchangeFmu` integrates an ME plant with fmpy's CVode
between communication points, its inputs held.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from armsim.coupling import mode_parameters, table, wiring
from armsim.fmu import Fmu, Fmu3, description, edition, open_fmu, vec
from armsim.paths import PLANT

INTERFACES = ("auto", "CoSimulation", "ModelExchange")
# The master's tolerance for a Model Exchange plant ([simulation] plant_rel_tol), ArmPlant's rel_tol.
DEFAULT_REL_TOL = 1e-9
# The plant-side signals the figures use beside the coupling's: the true state, where offered.
FIGURE_SIGNALS = table().true_state
# Units the master converts, (the coupling's unit, the plant's) -> plant value per coupling
# value, and the other spellings of the coupling's units: arm-interface/coupling.toml's [units].
CONVERSIONS = table().units.conversions
ALIASES = table().units.aliases


class PlantError(ValueError):
    """A plant that cannot be coupled as asked; the message says what to change."""


@dataclass(frozen=True)
class PlantSpec:
    """Which plant, by which names, through which interface. `names` maps a coupling name to the
    plant's: a list of three for a vector, a string for a scalar; an unmapped name is the plant's
    own (ArmPlant's names are the coupling's)."""

    fmu: Path = PLANT
    names: dict = field(default_factory=dict)
    interface: str = "auto"
    rel_tol: float = DEFAULT_REL_TOL

    @property
    def is_default(self) -> bool:
        return Path(self.fmu).resolve() == PLANT.resolve() and not self.names and self.interface == "auto"


def signals(mode: str, coupling: str = "sequential") -> dict[str, tuple[str, str, bool]]:
    """The plant-side names the loop of `mode` uses: name -> (unit, causality, required)."""
    out = {}
    for c in wiring(mode, coupling).connections:
        side, causality = (c.output, "output") if c.source == "plant" else (c.input, "input")
        out[side] = (c.unit, causality, not c.optional)
    for name in mode_parameters(mode)["plant"]:
        out[name] = ("", "parameter", False)
    for name, unit in FIGURE_SIGNALS.items():
        out[name] = (unit, "output", False)
    return out


def _same_unit(coupling_unit: str, unit: str) -> bool:
    return unit == coupling_unit or unit in ALIASES.get(coupling_unit, ())


def closest(name: str, candidates: list[str], n: int = 8) -> str:
    """The candidates closest to `name` first (difflib's ratio, then the order of the file)."""
    ranked = sorted(candidates, key=lambda c: -difflib.SequenceMatcher(None, name, c).ratio())
    shown = ", ".join(ranked[:n]) + (f", … ({len(candidates)} in all)" if len(candidates) > n else "")
    return shown or "none"


@dataclass(frozen=True)
class Binding:
    """A coupling name's element k (`q_meas[2]`) on the plant: its name and the factor from the
    coupling's unit to the plant's (plant value = factor · coupling value)."""

    plant_name: str
    factor: float = 1.0


def resolve(spec: PlantSpec, mode: str, coupling: str = "sequential", md=None) -> dict[str, Binding]:
    """The bindings of every coupling element the plant offers, checked: a mapped name must exist
    with the right causality and a unit the master converts, and what the mode requires must be
    there. Raises PlantError naming the key and listing the plant's close variables."""
    md = md or description(spec.fmu)
    variables = {}
    for v in md.modelVariables:
        if v.dimensions:  # an FMI 3.0 array: its elements
            variables.update({n: v for n in vec(v.name, int(v.dimensions[0].start))})
        variables[v.name] = v
    needed = signals(mode, coupling)
    where = f"{Path(spec.fmu).name} ([plant.names])"
    for key in spec.names:
        if key not in needed and key not in _all_signals():
            raise PlantError(f"{where} {key}: not a coupling name (known: {', '.join(_all_signals())})")
    out: dict[str, Binding] = {}
    for key, (unit, causality, required) in needed.items():
        scalar = causality == "parameter"
        coupling_names = [key] if scalar else vec(key)
        mapped = spec.names.get(key)
        if mapped is None:
            names = coupling_names  # the plant's own names are the coupling's (ArmPlant's are)
            # ... with the key's causality: a plant's measured `V` outputs are not voltage inputs.
            if not all(n in variables and variables[n].causality == causality for n in names):
                if required:
                    raise PlantError(
                        f"{where} {key}: the {mode} mode's coupling needs it and {md.modelName} has "
                        f'no {names[0]!r}: map it, e.g. {key} = ["a", "b", "c"] '
                        f"({_kind(causality)}, closest first: {closest(key, _of(md, causality))})"
                    )
                continue
        else:
            names = [mapped] if isinstance(mapped, str) else list(mapped) if isinstance(mapped, list) else []
            if len(names) != len(coupling_names) or not all(isinstance(n, str) for n in names):
                shape = "a string" if scalar else "a list of three names"
                raise PlantError(f"{where} {key}: expected {shape}, got {mapped!r}")
        for c, name in zip(coupling_names, names, strict=True):
            v = variables.get(name)
            if v is None or v.causality != causality:
                what = (
                    f"has no variable {name!r}"
                    if v is None
                    else f"has {name!r} as {_article(v.causality)}, not {_article(causality)}"
                )
                raise PlantError(
                    f"{where} {key}: {md.modelName} {what} "
                    f"({_kind(causality)}, closest first: {closest(name, _of(md, causality))})"
                )
            out[c] = Binding(name, _factor(where, key, unit, v))
    return out


def _all_signals() -> dict:
    return {**signals("motor"), **signals("torque")}


def _article(word: str) -> str:
    return f"{'an' if word[0] in 'aeiou' else 'a'} {word}"


def _kind(causality: str) -> str:
    return {"output": "outputs", "input": "inputs", "parameter": "parameters"}[causality]


def _of(md, causality: str) -> list[str]:
    return [v.name for v in md.modelVariables if v.causality == causality]


def _factor(where: str, key: str, unit: str, v) -> float:
    """The factor from the coupling's unit to the variable's declared one (1 without a unit)."""
    declared = getattr(v, "unit", None) or (v.declaredType.unit if v.declaredType is not None else None)
    if not declared or not unit or _same_unit(unit, declared):
        return 1.0
    if (unit, declared) in CONVERSIONS:
        return CONVERSIONS[(unit, declared)]
    convertible = [p for c, p in CONVERSIONS if c == unit]
    also = f" or {', '.join(convertible)}" if convertible else ""
    raise PlantError(f"{where} {key}: {v.name!r} is in {declared!r}; the coupling needs {unit!r}{also}")


def interface_of(spec: PlantSpec) -> str:
    """The interface the plant runs through: Co-Simulation where offered (unless the spec asks for
    Model Exchange), else Model Exchange; an interface the plant lacks is an error."""
    md = description(spec.fmu)
    kinds = (("CoSimulation", md.coSimulation), ("ModelExchange", md.modelExchange))
    offered = [name for name, it in kinds if it is not None]
    if spec.interface not in INTERFACES:
        raise PlantError(f"[plant] interface = {spec.interface!r}: choose CoSimulation or ModelExchange")
    if spec.interface == "auto":
        if not offered:
            raise PlantError(f"{spec.fmu}: offers neither Co-Simulation nor Model Exchange")
        return offered[0]
    if spec.interface not in offered:
        raise PlantError(
            f"{spec.fmu}: [plant] interface = {spec.interface!r}, "
            f"but the plant offers only {', '.join(offered)}"
        )
    return spec.interface


def needs_execution_tool(spec: PlantSpec) -> bool:
    """Whether the plant's interface declares `needsExecutionTool` (pythonfmu's plants: their
    binary needs the Python interpreter around it). Such a plant is never instantiated twice in
    one process (armsim.isolated)."""
    md = description(spec.fmu)
    interface = md.coSimulation if interface_of(spec) == "CoSimulation" else md.modelExchange
    return bool(getattr(interface, "needsExecutionTool", False))


def open_plant(spec: PlantSpec, mode: str, coupling: str = "sequential", echo: bool = True):
    """An instance of the plant addressed by the coupling's names (and its own, for parameters)."""
    interface = interface_of(spec)
    bindings = resolve(spec, mode, coupling)
    if interface == "ModelExchange":
        kind = ModelExchangeFmu3 if edition(spec.fmu) == 3 else ModelExchangeFmu
        instance = kind(spec.fmu, "plant", echo=echo, rel_tol=spec.rel_tol)
    else:
        instance = open_fmu(spec.fmu, "plant", echo=echo)
    if all(b.plant_name == c and b.factor == 1.0 for c, b in bindings.items()):
        return instance
    return Mapped(instance, bindings)


# The record's prefix for a plant output whose name the coupling gives to another value
# (coupling.toml's [record]).
RAW = table().shadowed


class Mapped:
    """An instance addressed by the coupling's names: `reader` and `writer` translate the names
    and convert the units; the plant's own names still work. Its record (`outputs`) is the plant's
    outputs under its own names, then every mapped output under the coupling's name."""

    def __init__(self, inner: Fmu, bindings: dict[str, Binding]):
        self.inner, self.bindings = inner, bindings
        self.variables = dict(inner.variables)
        for name, b in bindings.items():
            self.variables.setdefault(name, inner.variables[b.plant_name])
        self.md = inner.md

    def __getattr__(self, name):  # messages, errors, fmu, free, ...
        return getattr(self.inner, name)

    def _plant(self, names: list[str]) -> tuple[list[str], list[float]]:
        own = [self.bindings[n].plant_name if n in self.bindings else n for n in names]
        return own, [self.bindings[n].factor if n in self.bindings else 1.0 for n in names]

    def reader(self, names: list[str]) -> Callable[[], list]:
        own, factors = self._plant(names)
        read = self.inner.reader(own)
        if all(f == 1.0 for f in factors):
            return read
        return lambda: [value / f for value, f in zip(read(), factors, strict=True)]

    def writer(self, names: list[str]) -> Callable[[list], None]:
        own, factors = self._plant(names)
        write = self.inner.writer(own)
        if all(f == 1.0 for f in factors):
            return write
        return lambda values: write([value * f for value, f in zip(values, factors, strict=True)])

    def _translated(self) -> list[str]:
        """The coupling's outputs the plant offers under another name or in another unit."""
        return [
            c
            for c, b in self.bindings.items()
            if self.variables[c].causality == "output" and (b.plant_name != c or b.factor != 1.0)
        ]

    def outputs(self) -> list[str]:
        """The plant's outputs by its own names, then the translated coupling outputs by the
        coupling's; a plant output whose name a translated one takes (`q_meas[1]` in deg) is
        recorded as `plant.q_meas[1]`."""
        translated = self._translated()
        own = [RAW + n if n in translated else n for n in self.inner.outputs()]
        return own + translated

    def recorder(self, names: list[str]) -> Callable[[], list]:
        translated = set(self._translated())
        mapped = [n for n in names if n in translated]
        own = [n for n in names if n not in translated]
        raw = [n.removeprefix(RAW) if n.removeprefix(RAW) in translated else n for n in own]
        read_own, read_mapped = self.inner.recorder(raw), self.reader(mapped) if mapped else (lambda: [])
        at = {n: i for i, n in enumerate(names)}
        where_own, where_mapped = [at[n] for n in own], [at[n] for n in mapped]

        def read() -> list:
            row = [0.0] * len(names)
            for pos, value in zip(where_own, read_own(), strict=True):
                row[pos] = value
            for pos, value in zip(where_mapped, read_mapped(), strict=True):
                row[pos] = value
            return row

        return read

    def _to_plant(self, values: dict | None) -> dict:
        """Values by the coupling's names (or the plant's own) as the plant takes them."""
        own, factors = self._plant(list(values or {}))
        given = (values or {}).values()
        return {n: v * f if f != 1.0 else v for n, v, f in zip(own, given, factors, strict=True)}

    def set(self, values: dict):
        self.inner.set(self._to_plant(values))

    def initialize(self, params: dict | None = None, **kw):
        self.inner.initialize(self._to_plant(params), **kw)
        return self


class _NoInput:
    """fmpy's CVode applies an `input` in its root function; the master sets the inputs itself."""

    def apply(self, *args, **kwargs):
        pass


class ModelExchangeFmu(Fmu):
    """An FMI 2.0 Model Exchange FMU stepped like a Co-Simulation one: `do_step(t, h)` integrates
    from t to t + h with fmpy's CVode (BDF, relative tolerance `rel_tol`, absolute tolerance
    `rel_tol` · the states' nominals), the inputs held as the master set them. CVode restarts at
    every communication point, where the inputs jump. Time events, state events and step events
    are handled with the event iteration of the standard (FMI 2.0 §3.2.3). A plant with event
    indicators or discrete inputs is also given an event at every communication point: it waits
    in Event Mode for the point's inputs (discrete ones may only be set there) and iterates at the
    start of the step, so a relation the inputs' jump flips is updated; a plant with neither
    (ArmPlant) stays in Continuous-Time Mode."""

    def __init__(self, path: Path, name: str = "plant", *, rel_tol: float = DEFAULT_REL_TOL, **options):
        self.rel_tol = rel_tol
        super().__init__(path, name, **options)

    def _interface(self):
        from fmpy.fmi2 import FMU2Model

        return FMU2Model, self.md.modelExchange

    def initialize(self, params: dict | None = None, start_time: float = 0.0, tolerance=None):
        from fmpy.sundials import CVodeSolver

        super().initialize(params, start_time, tolerance or self.rel_tol)
        md = self.md
        self.events_at_points = self._needs_events_at_points()
        self._event_iteration()
        if not self.events_at_points:  # else in Event Mode until the step: the inputs come first
            self.fmu.enterContinuousTimeMode()
        self.solver = CVodeSolver(
            nx=md.numberOfContinuousStates,
            nz=md.numberOfEventIndicators,
            get_x=self.fmu.getContinuousStates,
            set_x=self.fmu.setContinuousStates,
            get_dx=self._derivatives(),
            get_z=self.fmu.getEventIndicators,
            get_nominals=self.fmu.getNominalsOfContinuousStates,
            set_time=self.fmu.setTime,
            input=_NoInput(),
            startTime=start_time,
            relativeTolerance=self.rel_tol,
            maxNumSteps=100_000,
        )
        return self

    def _needs_events_at_points(self) -> bool:
        """Whether the plant has event indicators or discrete inputs (class docstring)."""
        discrete = any(v.causality == "input" and v.variability == "discrete" for v in self.md.modelVariables)
        return self.md.numberOfEventIndicators > 0 or discrete

    def _derivatives(self):
        return self.fmu.getDerivatives

    def _discrete_states(self):
        """fmi2NewDiscreteStates' flags: (more, terminate, nominals, values, defined, next)."""
        return self.fmu.newDiscreteStates()

    def _event_iteration(self):
        more = True
        while more:
            more, terminate, _, _, defined, at = self._discrete_states()
            if terminate:
                raise RuntimeError(f"{self.md.modelName} asked to terminate at t = {self.time:g} s")
        self.next_event = at if defined else math.inf

    def do_step(self, t: float, h: float):
        """Integrates over [t, t + h] with the inputs as set (CVode restarted: they changed)."""
        end = t + h
        if self.events_at_points:  # the inputs of the point, set in Event Mode
            self._event_iteration()
            self.fmu.enterContinuousTimeMode()
        self.solver.reset(t)
        time = t
        while time < end and not math.isclose(time, end, rel_tol=1e-14, abs_tol=1e-14 * h):
            target = min(end, self.next_event)
            state_event, _, time = self.solver.step(time, target)
            self.fmu.setTime(time)
            step_event, terminate = self.fmu.completedIntegratorStep()
            if terminate:
                raise RuntimeError(f"{self.md.modelName} asked to terminate at t = {time:g} s")
            time_event = math.isclose(time, self.next_event, rel_tol=1e-14)
            if state_event or step_event or time_event:
                self.fmu.enterEventMode()
                self._event_iteration()
                self.fmu.enterContinuousTimeMode()
                self.solver.reset(time)
        self.fmu.setTime(end)
        self.time = end
        if self.events_at_points:
            self.fmu.enterEventMode()


class ModelExchangeFmu3(ModelExchangeFmu, Fmu3):
    """The same for an FMI 3.0 Model Exchange FMU (its arrays by element names, as Fmu3)."""

    def _instantiate(self, guid: str, name: str, logging_on: bool):
        return Fmu3._instantiate(self, guid, name, logging_on, interface="ModelExchange")

    def _derivatives(self):
        return self.fmu.getContinuousStateDerivatives

    def _discrete_states(self):
        return self.fmu.updateDiscreteStates()
