"""One run of a sweep as its row: the draws, the figures of merit, the parameters in use, the
late tracking error and the status ("ok", "diverged" by `armsim.run.lost_the_arm`, or "failed"
with its error, never raised)."""

from __future__ import annotations

import time
from dataclasses import asdict, fields, replace
from pathlib import Path

import numpy as np

from armsim.masters import Limits, LoopFiles
from armsim.run import ACTUAL, Merit, abort_error, lost_the_arm, perturbed
from armsim.scenario import Scenario
from armsim.sweep.draws import drawn_column, draws_itself, plant_overrides
from armsim.sweep.envelope import grid_points

# The figures `armsim sweep` prints the percentiles of: (row field, label, unit).
PERCENTILE_FIELDS = (
    ("final_tracking_error", "final offset |q - q_ref|", "rad"),
    ("late_tracking_error", "max |q - q_ref| from [merit] late_from", "rad"),
    ("peak_i", "peak current |i|", "A"),
)


def row_columns(s: Scenario, noise: bool, plant_fmu: Path | None = None) -> list[str]:
    """The sweep table's columns, fixed before the first run (the keys of an ok row of `run_one`,
    in its order): a row's other fields are left out, and a failed row leaves cells empty."""
    plant_fmu = Path(plant_fmu or s.plant_spec.fmu)
    s = replace(s, plant_spec=replace(s.plant_spec, fmu=plant_fmu))
    columns = ["seed", "status", "message"]
    drawn = plant_overrides(s, 0, noise)
    columns += list(drawn) if draws_itself(s) else [drawn_column(name) for name in drawn]
    columns += [f.name for f in fields(Merit) if f.name != "finite"]
    for name in (f"{base}{ACTUAL}" for base in perturbed(str(plant_fmu))):
        columns += [f"{name}[{k}]" for k in range(1, 4)]
    return [*columns, "wall_time"]


def run_row(s: Scenario, seed: int, noise: bool, files: LoopFiles) -> dict:
    """One run with `files` (this worker's copies; their master runs it). Never raises: failures
    become rows."""
    from armsim.run import merit, nominal_constants, simulate, tracking_error

    row = {"seed": seed, "status": "ok", "message": ""}
    started = time.monotonic()
    try:
        # The plant is this worker's copy (a remote worker has no checkout).
        s = replace(s, plant_spec=replace(s.plant_spec, fmu=files.plant_fmu))
        overrides = plant_overrides(s, seed, noise)
        if draws_itself(s):
            row.update(overrides)
        else:
            row.update({drawn_column(name): value for name, value in overrides.items()})
        limits = Limits(abort_error(s), s.sweep.time_limit)
        r = simulate(s, plant_params=overrides, limits=limits, files=files)
        m = merit(s, r, nominal_constants(s, files.plant_fmu, files.controller_fmu))
        row.update({k: v for k, v in asdict(m).items() if k != "finite"})
        # once: the draw; every step: the mean over the run of the values in use
        # The plant's parameters in use (its `*_actual` outputs), in the table for every run.
        columns = [f"{base}{ACTUAL}[{k}]" for base in perturbed(str(files.plant_fmu)) for k in range(1, 4)]
        if columns:  # (one stack and one mean: column by column cost a sweep ~1 ms a run)
            row.update(zip(columns, np.stack([r[c] for c in columns]).mean(axis=1).tolist(), strict=True))
        track = tracking_error(r)
        if (why := lost_the_arm(s, r, m, track)) is not None:
            row.update(status="diverged", message=why)
        grid = grid_points(len(track))
        row["_time"], row["_track"] = r["time"][grid], track[grid]
    except Exception as e:  # noqa: BLE001 - a failed run is a result, recorded with its error
        row.update(status="failed", message=f"{type(e).__name__}: {e}")
    row["wall_time"] = time.monotonic() - started
    return row
