"""The command line's shared options and the one function that turns them into a Scenario:
`--plant FILE.fmu`, `--controller FILE.toml | FILE.fmu`, `--backend`. Every command that loads a
scenario (run, sweep, identify, ssp) calls `scenario_of`, so none imports another's."""

from __future__ import annotations

import argparse
from pathlib import Path

from armsim.masters import BACKENDS
from armsim.paths import CONTROLLER
from armsim.scenario import Scenario, load

# The shared options, by the name `add_options` takes: (flag, argparse's keywords).
OPTIONS = {
    "plant": (
        "--plant",
        {
            "type": Path,
            "help": "the plant's FMU instead of the scenario's ([plant] fmu; default ArmPlant); its names"
            " and interface come from the scenario's [plant.names] and [plant] interface",
        },
    ),
    "controller": (
        "--controller",
        {
            "type": Path,
            "action": "append",
            "default": [],
            "help": "FILE.toml: a [controller] table (armsim identify's output) merged over the scenario's;"
            " FILE.fmu: the controller's FMU instead of target/fmu/SdreController.fmu (may be given twice)",
        },
    ),
    "backend": (
        "--backend",
        {
            "choices": BACKENDS,
            "default": "auto",
            "help": "the master: fmpy, or the native arm-master (the same results bit for bit, faster;"
            " closed loops only); auto (default) = native when it is built",
        },
    ),
}


def add_options(p: argparse.ArgumentParser, *names: str):
    """Adds the shared options `names` (keys of OPTIONS) to a command's parser."""
    for name in names:
        flag, keywords = OPTIONS[name]
        p.add_argument(flag, **keywords)


def controller_fmu_of(args) -> Path | None:
    """The controller FMU that --controller names, if any."""
    fmus = [p for p in getattr(args, "controller", []) if p.suffix == ".fmu"]
    if len(fmus) > 1:
        raise ValueError(f"--controller: one FMU, please (got {', '.join(map(str, fmus))})")
    return fmus[0] if fmus else None


def scenario_of(path: Path, args) -> Scenario:
    """The scenario at `path` with --plant and --controller applied."""
    tables = [p for p in getattr(args, "controller", []) if p.suffix != ".fmu"]
    if len(tables) > 1:
        raise ValueError(f"--controller: one parameter file, please (got {', '.join(map(str, tables))})")
    return load(
        path,
        plant_fmu=getattr(args, "plant", None),
        controller_fmu=controller_fmu_of(args) or CONTROLLER,
        controller_file=tables[0] if tables else None,
    )
