"""Monte-Carlo sweeps of a scenario on Dask: N runs with the parametric uncertainty (and optionally
measurement noise) drawn from N seeds.

A local cluster (two single-threaded worker processes by default, one per core here) runs the
sweep unless a scheduler address is given. The workers need no checkout: the scenario travels
as an object, the two FMUs (and the native master, when it runs the loops) as bytes in a worker
plugin (`FmuFiles`: every worker, also one restarted after a crash, writes them once), and, on a
remote cluster, the armsim package as an uploaded zip. Seeds go in batches (`run_batch`) of
about TASK_SECONDS of runs, a bounded number of tasks in flight (`stream`); each worker process
keeps its FMUs loaded from run to run. Every run yields a row, "ok", "diverged" or "failed"
(with the error), never dropped: `armsim.run.lost_the_arm` is the rule of "diverged" (a run is
stopped once its tracking error exceeds 100 times [merit] divergence), and a run is stopped
after [sweep] time_limit seconds. The client keeps no row: `armsim sweep`
appends them to sweep.csv as they arrive (`SweepOutput`, resumable), and the tracking-error
envelope is a mergeable histogram per point of the time grid (`Envelope`).
"""

from __future__ import annotations

from pathlib import Path

from armsim.masters import loop_files
from armsim.paths import CONTROLLER
from armsim.scenario import Scenario
from armsim.sweep.batches import run_seeds
from armsim.sweep.cluster import run_one
from armsim.sweep.envelope import Envelope
from armsim.sweep.output import plot_envelope

__all__ = ["Envelope", "plot_envelope", "run_one", "sweep"]


def sweep(
    s: Scenario,
    seeds: list[int],
    noise: bool = False,
    workers: int = 2,
    scheduler: str | None = None,
    progress: bool = True,
    backend: str = "auto",
    plant_fmu: Path | None = None,
    controller_fmu: Path = CONTROLLER,
    on_rows=None,
) -> tuple[list[dict], dict]:
    """Runs the scenario once per seed on Dask and keeps the rows (for a few thousand seeds: the
    CLI streams them to a file instead). Returns the rows (ordered by seed) and a summary: the
    wall time from the first submission, the throughput, the workers and the Envelope.
    `on_rows(rows)` is called with each batch's rows as they arrive."""
    files = loop_files(s, backend, plant_fmu, controller_fmu)
    rows: list[dict] = []
    envelope = Envelope.for_scenario(s)

    def keep(batch):
        rows.extend(batch)
        if on_rows is not None:
            on_rows(batch)

    summary = run_seeds(s, seeds, noise, files, workers, scheduler, keep, envelope, progress)
    rows.sort(key=lambda r: r["seed"])
    return rows, {**summary, "envelope": envelope}
