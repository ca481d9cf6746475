"""The closed loop's connections and mode parameters, from arm-interface/coupling.toml (the one
table docs/interface.md §2 describes, which arm-master reads too)."""

from __future__ import annotations

import functools
import pkgutil
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

TABLE = Path(__file__).resolve().parents[1] / "arm-interface" / "coupling.toml"
FMUS = ("plant", "controller")
COUPLINGS = ("sequential", "jacobi")


@dataclass(frozen=True)
class Connection:
    """`source`'s output `output[k]` to `target`'s input `input[k]`, k = 1..3."""

    source: str
    output: str
    target: str
    input: str
    unit: str
    modes: tuple[str, ...]
    couplings: tuple[str, ...] = COUPLINGS
    optional: bool = False
    unless: dict = field(default_factory=dict)
    sets: dict = field(default_factory=dict)

    def pairs(self) -> list[tuple[str, str]]:
        return [(f"{self.output}[{k}]", f"{self.input}[{k}]") for k in (1, 2, 3)]


@dataclass(frozen=True)
class Units:
    """What a master converts between the coupling's units and a plant's: (coupling unit, plant
    unit) → plant value per coupling value, and each coupling unit's other spellings."""

    conversions: dict[tuple[str, str], float]
    aliases: dict[str, tuple[str, ...]]


@dataclass(frozen=True)
class Table:
    modes: dict[str, dict[str, dict]]
    connections: tuple[Connection, ...]
    units: Units
    # The record's prefixes: of a plant output a translated coupling output shadows, of the
    # controller's outputs; the plant's true state (not connected) by name, with its units.
    shadowed: str
    controller: str
    true_state: dict[str, str]


def _end(where: str) -> tuple[str, str]:
    fmu, _, name = where.partition(".")
    if fmu not in FMUS or not name:
        raise ValueError(f"{TABLE}: {where!r} is not plant.<name> or controller.<name>")
    return fmu, name


def _text() -> str:
    """The table's text: from the checkout, or, on a sweep's remote worker, from the armsim
    package it was sent (armsim.sweep puts the table in it)."""
    try:
        return TABLE.read_text()
    except OSError:  # not found, or armsim runs from a zip: NotADirectoryError
        data = pkgutil.get_data("armsim", TABLE.name)
        if data is None:
            raise
        return data.decode()


@functools.cache
def table() -> Table:
    data = tomllib.loads(_text())
    connections = []
    for c in data["connection"]:
        (source, output), (target, input_) = _end(c["from"]), _end(c["to"])
        connections.append(
            Connection(
                source,
                output,
                target,
                input_,
                c["unit"],
                tuple(c["modes"]),
                tuple(c.get("couplings", COUPLINGS)),
                c.get("optional", False),
                c.get("unless", {}),
                c.get("sets", {}),
            )
        )
    units = Units(
        {(c["coupling"], c["plant"]): float(c["factor"]) for c in data["units"]["conversions"]},
        {unit: tuple(spellings) for unit, spellings in data["units"]["aliases"].items()},
    )
    record = data["record"]
    return Table(
        data["modes"],
        tuple(connections),
        units,
        record["shadowed"],
        record["controller"],
        record["true_state"],
    )


@dataclass
class Wiring:
    """The connections made in one run, by direction, and what they set on the controller."""

    to_controller: list[tuple[str, str]]
    to_plant: list[tuple[str, str]]
    controller_sets: dict
    connections: list[Connection]


def mode_parameters(mode: str) -> dict[str, dict]:
    """{"plant": {...}, "controller": {...}}: the mode's parameters of each FMU."""
    modes = table().modes
    if mode not in modes:
        raise ValueError(f"mode = {mode!r}: choose one of {', '.join(modes)}")
    return modes[mode]


def wiring(
    mode: str,
    coupling: str = "sequential",
    plant_vars=None,
    controller_vars=None,
    controller_params=None,
) -> Wiring:
    """The connections of `mode` in `coupling`. Optional ones are made where both FMUs have the
    variables (all are, when the variable sets are not given) and the controller's parameters do
    not set what they name in `unless`."""
    mode_parameters(mode)
    if coupling not in COUPLINGS:
        raise ValueError(f"coupling = {coupling!r}: choose one of {', '.join(COUPLINGS)}")
    params = controller_params or {}
    vars_of = {"plant": plant_vars, "controller": controller_vars}
    made, to_controller, to_plant, sets = [], [], [], {}
    for c in table().connections:
        if mode not in c.modes or coupling not in c.couplings:
            continue
        if c.optional:
            first_out, first_in = c.pairs()[0]
            offered = all(
                names is None or name in names
                for names, name in ((vars_of[c.source], first_out), (vars_of[c.target], first_in))
            )
            excluded = any(params.get(name) == value for name, value in c.unless.items())
            if not offered or excluded:
                continue
        made.append(c)
        (to_controller if c.target == "controller" else to_plant).extend(c.pairs())
        sets.update(c.sets)
    return Wiring(to_controller, to_plant, sets, made)
