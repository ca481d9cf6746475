"""Foreign plants for the tests of "your own plant" (armsim.plant, armsim.identify): ArmPlant's
files repackaged with other names or as Model Exchange only, and the pythonfmu arm of
tests/third_party with its own names, units (degrees) and parameters."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

THIRD_PARTY = Path(__file__).parent / "third_party"
# ArmPlant's coupling variables under the names a Modelica export might give them.
RENAMED = {
    **{f"q_meas[{k}]": f"arm.sensor{k}.phi" for k in (1, 2, 3)},
    **{f"qd_meas[{k}]": f"arm.sensor{k}.w" for k in (1, 2, 3)},
    **{f"q[{k}]": f"arm.joint{k}.phi" for k in (1, 2, 3)},
    **{f"qd[{k}]": f"arm.joint{k}.w" for k in (1, 2, 3)},
    **{f"tau[{k}]": f"drive{k}.tau" for k in (1, 2, 3)},
    **{f"V[{k}]": f"drive{k}.v" for k in (1, 2, 3)},
    **{f"i[{k}]": f"drive{k}.i" for k in (1, 2, 3)},
    "actuator_mode": "drive.mode",
}


def names_of(renamed: dict) -> dict:
    """The [plant.names] table of a renaming: coupling name -> list of three (or a string)."""
    out: dict = {}
    for old, new in renamed.items():
        base, _, index = old.partition("[")
        if index:
            out.setdefault(base, [None] * 3)[int(index[0]) - 1] = new
        else:
            out[base] = new
    return out


def repackage(
    source: Path,
    target: Path,
    rename: dict | None = None,
    model_exchange_only: bool = False,
    units: dict | None = None,
    edit=None,
) -> Path:
    """A copy of the FMU `source` whose modelDescription.xml renames variables (old -> new),
    drops <CoSimulation>, declares `units` (name -> unit) on variables, or is changed by
    `edit(root)`; the binaries are the same, so only what the description says changes."""
    with zipfile.ZipFile(source) as z:
        files = {name: z.read(name) for name in z.namelist()}
    root = ET.fromstring(files["modelDescription.xml"])
    if model_exchange_only:
        root.remove(root.find("CoSimulation"))
    for v in root.iter("ScalarVariable"):
        name = v.get("name")
        if units and name in units:
            v.find("Real").set("unit", units[name])
            v.find("Real").attrib.pop("declaredType", None)
        if rename and name in rename:
            v.set("name", rename[name])
    if units:  # a unit must be defined among the UnitDefinitions
        definitions = root.find("UnitDefinitions")
        if definitions is None:  # right after the interfaces (the schema's order)
            definitions = ET.Element("UnitDefinitions")
            interfaces = [e for e in root if e.tag in ("ModelExchange", "CoSimulation")]
            root.insert(list(root).index(interfaces[-1]) + 1, definitions)
        known = {u.get("name") for u in definitions}
        for unit in set(units.values()) - known:
            ET.SubElement(definitions, "Unit", name=unit)
    if edit is not None:
        edit(root)
    files["modelDescription.xml"] = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in files.items():
            z.writestr(name, data)
    return target


def build_python_plant(
    script: str, out: Path, units: dict | None = None, uses: str = "arm_python_plant.py"
) -> Path:
    """Builds tests/third_party/<script> with pythonfmu (with `uses`, the module of its dynamics)
    and declares `units` on its variables; returns the .fmu."""
    out = out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pythonfmu",
            "build",
            "-f",
            str(THIRD_PARTY / script),
            str(THIRD_PARTY / uses),
            "-d",
            str(out),
        ],
        check=True,
        capture_output=True,
        cwd=out,
    )
    (fmu,) = out.glob("*.fmu")
    if units:
        repackage(fmu, fmu.with_suffix(".tmp"), units=units).replace(fmu)
    return fmu


# The foreign arm's angles and speeds are in degrees (tests/third_party/foreign_arm.py).
DEGREES = {
    **{f"arm.joint{k}.phi": "deg" for k in (1, 2, 3)},
    **{f"arm.joint{k}.w": "deg/s" for k in (1, 2, 3)},
}


if __name__ == "__main__":  # scripts/example-plant.sh: the worked example's plant
    folder = Path(sys.argv[1])
    for old in folder.glob("*.fmu"):
        old.unlink()
    print(f"wrote {build_python_plant('foreign_arm.py', folder, units=DEGREES)}")
    # scenarios/own-spatial-plant.toml's arm, in a folder of its own (one FMU a folder).
    print(f"wrote {build_python_plant('misfit_arm.py', folder / 'spatial', uses='serial_chain.py')}")
