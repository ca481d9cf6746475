"""Parameter tables as TOML text: the one writer of the tables armsim writes (`armsim identify`,
`armsim urdf`), which `armsim.scenario.load` reads back."""

from __future__ import annotations


def toml_value(value) -> str:
    """A parameter's value as TOML, as `load` reads it back: integers and booleans as such (an
    FMU's Integer and Boolean), every other number a float, lists element by element."""
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    return repr(float(value))
