"""docs/interface.md against the packaged FMUs' modelDescription.xml: every variable is documented
with its type, causality, unit and default, and every name the variable lists give is a variable.

The variable lists' convention is the comment at the top of interface.md's section "1. Variables":
a "### " heading names the FMU(s), a "#### " heading the causality, and each table row is
| `name` or `name[1..n]` | type | unit | default | meaning |, backticks in the tables holding
variable names only.
"""

from __future__ import annotations

import functools
import math
import re
from dataclasses import dataclass

import pytest
from support import CONTROLLER, PLANT, ROOT, description

from armsim.coupling import table

DOC = ROOT / "docs" / "interface.md"
SECTION = "## 1. Variables"
FMUS = {"ArmPlant": PLANT, "SdreController": CONTROLLER}
CAUSALITIES = {
    "Inputs": "input",
    "Outputs": "output",
    "Local variables": "local",
    "Parameters": "parameter",
}
# `name`, `name[k]` or `name[1..n]`
NAME = re.compile(r"([A-Za-z_]\w*)(?:\[(?:(\d+)|1\.\.(\d+))\])?")
NONE = "–"


@dataclass(frozen=True)
class Variable:
    """One variable of an FMU: a scalar (size None) or an array name[1..size]."""

    type: str
    causality: str
    unit: str | None
    size: int | None
    starts: tuple


@dataclass(frozen=True)
class Row:
    line: int
    fmus: tuple[str, ...]
    causality: str
    name: str
    size: int | None
    type: str
    unit: str
    default: str
    refs: tuple[str, ...]

    def label(self) -> str:
        return self.name if self.size is None else f"{self.name}[1..{self.size}]"


def split(name: str) -> tuple[str, int | None]:
    """`q[2]` -> ("q", 2), `tip_x` -> ("tip_x", None)."""
    m = NAME.fullmatch(name)
    assert m and not m.group(3), f"unexpected variable name {name!r}"
    return m.group(1), None if m.group(2) is None else int(m.group(2))


@functools.cache
def variables(fmu: str) -> dict[str, Variable]:
    """The FMU's variables by name, array elements gathered under their base name."""
    elements: dict[str, list] = {}
    for v in description(FMUS[fmu]).modelVariables:
        base, index = split(v.name)
        elements.setdefault(base, []).append((index, v))
    out = {}
    for base, items in elements.items():
        items.sort(key=lambda item: item[0] or 0)
        indices = [i for i, _ in items]
        first = items[0][1]
        if indices == [None]:
            size = None
        else:
            assert indices == list(range(1, len(items) + 1)), f"{fmu}: {base} has the elements {indices}"
            size = len(items)
        out[base] = Variable(first.type, first.causality, first.unit, size, tuple(v.start for _, v in items))
    return out


def resolves(token: str) -> bool:
    """Whether a backticked `name`, `name[k]` or `name[1..n]` is a variable of one of the FMUs."""
    m = NAME.fullmatch(token)
    if not m:
        return False
    base, index, size = m.group(1), m.group(2), m.group(3)
    for fmu in FMUS:
        v = variables(fmu).get(base)
        if v is None:
            continue
        if index is None and size is None:
            return True
        if index is not None and v.size is not None and 1 <= int(index) <= v.size:
            return True
        if size is not None and v.size == int(size):
            return True
    return False


@functools.cache
def parse() -> tuple[tuple[Row, ...], tuple[str, ...]]:
    """The rows of the variable tables, and the lines that break the convention."""
    rows, errors = [], []
    in_section, fmus, causality = False, (), None
    for n, line in enumerate(DOC.read_text(encoding="utf-8").splitlines(), 1):
        if line.startswith("## "):
            in_section = line.strip() == SECTION
            continue
        if not in_section:
            continue
        if line.startswith("### "):
            fmus, causality = tuple(f for f in FMUS if f in line), None
            if not fmus:
                errors.append(f"line {n}: a ### heading names no FMU: {line!r}")
            continue
        if line.startswith("#### "):
            title = line[5:].strip()
            causality = next((c for h, c in CAUSALITIES.items() if title.startswith(h)), None)
            if causality is None:
                errors.append(f"line {n}: a #### heading that is no causality: {line!r}")
            continue
        if not line.startswith("|"):
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells[0] == "variable" or set(cells[0]) <= set("-: "):
            continue  # header or separator
        first = re.fullmatch(r"`([^`]+)`", cells[0])
        m = NAME.fullmatch(first.group(1)) if first else None
        if len(cells) != 5 or not m or m.group(2) or not fmus or causality is None:
            errors.append(f"line {n}: not a row | `name` or `name[1..n]` | type | unit | default | meaning |")
            continue
        refs = tuple(re.findall(r"`([^`]*)`", " ".join(cells[1:])))
        size = None if m.group(3) is None else int(m.group(3))
        rows.append(Row(n, fmus, causality, m.group(1), size, cells[1], cells[2], cells[3], refs))
    if not rows:
        errors.append(f"no variable rows under {SECTION!r}")
    return tuple(rows), tuple(errors)


def rows_of(fmu: str) -> list[Row]:
    return [r for r in parse()[0] if fmu in r.fmus]


def value(text: str, kind: str):
    """A documented default: a number (π/n allowed), an integer or true/false."""
    text = text.replace("−", "-")
    if kind == "Boolean":
        assert text in ("true", "false"), text
        return text == "true"
    if kind == "Integer":
        return int(text)
    m = re.fullmatch(r"(-?[\d.e+-]*)π(?:/(\d+))?", text)
    if m:
        coefficient = {"": 1.0, "-": -1.0}.get(m.group(1)) or float(m.group(1))
        return coefficient * math.pi / int(m.group(2) or 1)
    return float(text)


def start(text: str | None, kind: str):
    """A start value as fmpy reads it from modelDescription.xml."""
    if text is None:
        return None
    if kind == "Boolean":
        return text in ("true", "1")
    return int(text) if kind == "Integer" else float(text)


def same(a, b) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        return a is not None and b is not None and math.isclose(a, b, rel_tol=1e-12)
    return a == b


def default_mismatch(row: Row, v: Variable) -> str | None:
    expected = [start(s, v.type) for s in v.starts]
    if row.default == NONE:
        return None if all(s is None for s in expected) else f"has a start value {v.starts}"
    items = row.default[1:-1].split(",") if row.default.startswith("(") else [row.default] * len(expected)
    try:
        documented = [value(i.strip(), v.type) for i in items]
    except (AssertionError, ValueError):
        return f"default {row.default!r} does not parse as {v.type}"
    if len(documented) != len(expected) or not all(map(same, documented, expected)):
        return f"default {row.default} but the start values are {v.starts}"
    return None


def test_the_variable_lists_follow_the_convention():
    rows, errors = parse()
    assert not errors, "docs/interface.md:\n" + "\n".join(errors)
    for fmu in FMUS:
        labels = [r.label() for r in rows_of(fmu)]
        twice = sorted({x for x in labels if labels.count(x) > 1})
        assert not twice, f"{fmu}: documented more than once: {twice}"
    bad = sorted({t for r in rows for t in r.refs if not NAME.fullmatch(t)})
    assert not bad, f"backticks in the variable tables are for variable names only: {bad}"


@pytest.mark.parametrize("fmu", FMUS)
def test_every_variable_is_documented(fmu):
    documented = {(r.name, r.size) for r in rows_of(fmu)}
    missing = []
    for v in description(FMUS[fmu]).modelVariables:
        base, index = split(v.name)
        if index is None and (base, None) in documented:
            continue
        if index is not None and any(n == base and s and index <= s for n, s in documented):
            continue
        missing.append(v.name)
    assert not missing, f"{fmu} variables that docs/interface.md does not document: {missing}"


def test_no_documented_name_is_stale():
    stale: dict[str, list[str]] = {}
    for r in parse()[0]:
        for fmu in r.fmus:
            v = variables(fmu).get(r.name)
            if v is None or v.size != r.size:
                stale.setdefault(r.label(), []).append(f"line {r.line}, listed for {fmu}")
        for t in r.refs:
            if NAME.fullmatch(t) and not resolves(t):
                stale.setdefault(t, []).append(f"line {r.line}, referred to")
    assert not stale, "docs/interface.md names variables no FMU has:\n" + "\n".join(
        f"{name} ({'; '.join(where)})" for name, where in sorted(stale.items())
    )


@pytest.mark.parametrize("fmu", FMUS)
def test_type_causality_unit_and_default_are_those_of_the_fmu(fmu):
    wrong = []
    for r in rows_of(fmu):
        v = variables(fmu).get(r.name)
        if v is None or v.size != r.size:
            continue  # reported by test_no_documented_name_is_stale
        unit = NONE if v.unit is None else v.unit
        problems = [
            r.type != v.type and f"type {r.type}, declared {v.type}",
            r.causality != v.causality and f"listed as {r.causality}, declared {v.causality}",
            r.unit != unit and f"unit {r.unit}, declared {unit}",
            default_mismatch(r, v),
        ]
        wrong += [f"{r.label()} (line {r.line}): {p}" for p in problems if p]
    assert not wrong, f"docs/interface.md differs from {fmu}'s modelDescription.xml:\n" + "\n".join(wrong)


COUPLING_SECTION = "## 2. Coupling and calling order"
# plant `q_meas[k]` → controller `q_meas[k]`
ARROW = re.compile(r"(plant|controller) `(\w+)\[k\]` → (plant|controller) `(\w+)\[k\]`")


def test_the_coupling_section_lists_the_coupling_table():
    """docs/interface.md §2 names each connection of arm-interface/coupling.toml (the table the
    masters and the SSP writer read), and no other."""
    text = DOC.read_text(encoding="utf-8")
    section = text[text.index(COUPLING_SECTION) :].split("\n## ", 1)[0]
    documented = set(ARROW.findall(" ".join(section.split())))
    tabled = {(c.source, c.output, c.target, c.input) for c in table().connections}
    assert documented == tabled, (
        f"only in the docs: {documented - tabled}; only in the table: {tabled - documented}"
    )
