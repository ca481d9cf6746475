"""Batches of seeds on a cluster (armsim.sweep.cluster), streamed: a bounded number of tasks
in flight, each batch's rows handed on as it arrives, a lost task's seeds run alone to find the
seed that kills its worker (fault isolation), and SIGINT turned into `Interrupted` after the
last complete batch."""

from __future__ import annotations

import signal
import threading
import time
from collections import deque
from pathlib import Path

import numpy as np

from armsim.progress import ProgressLine
from armsim.scenario import Scenario
from armsim.sweep.cluster import ALLOWED_FAILURES, connect, disconnect, run_batch
from armsim.sweep.envelope import Envelope

# --- the client: batches in flight, rows streamed to a callback ---

# A task's target run time: Dask's few milliseconds a task stay below 1 % of it.
TASK_SECONDS = 1.0
# Tasks in flight per worker: one running, one queued, so a worker never waits for the client.
IN_FLIGHT_PER_WORKER = 2


class Interrupted(Exception):
    """SIGINT stopped the sweep: the rows given to on_rows are complete, the rest not run."""


class Guard:
    """SIGINT raises KeyboardInterrupt at once, except inside `with guard:` (a batch's rows being
    written and merged), where it is raised at the end of the block."""

    def __init__(self):
        self.inside = self.pending = False

    def handler(self, signum, frame):
        self.pending = True
        if not self.inside:
            raise KeyboardInterrupt

    def __enter__(self):
        self.inside = True

    def __exit__(self, *exc):
        self.inside = False
        if self.pending and exc[0] is None:
            raise KeyboardInterrupt


def batch_size(per_run: float | None, remaining: int, workers: int) -> int:
    """Seeds per task: one until a run's time is known, then TASK_SECONDS of runs, but no more than
    an even share of what remains over the tasks in flight (so that the last tasks end together)."""
    if per_run is None:
        return 1
    share = -(-remaining // (IN_FLIGHT_PER_WORKER * workers))
    return max(1, min(int(TASK_SECONDS / max(per_run, 1e-6)), share))


def failed_row(seed: int, e: BaseException) -> dict:
    from distributed import KilledWorker

    if isinstance(e, KilledWorker):
        why = f"the run killed its worker process {ALLOWED_FAILURES + 1} times (KilledWorker: {e})"
    else:
        why = f"{type(e).__name__}: {e}"
    return {"seed": seed, "status": "failed", "message": why, "wall_time": float("nan")}


def stream(
    client,
    s: Scenario,
    seeds: list[int],
    noise: bool,
    keys: dict[str, str],
    on_rows,
    envelope: Envelope,
    progress: bool = True,
) -> dict:
    """Runs the seeds on the client's cluster in batches, a bounded number of tasks in flight;
    calls on_rows(rows) as each batch arrives and merges its envelope into `envelope`.

    Faults: Dask reruns a task whose worker died, and gives it up (KilledWorker) when workers
    died twice while holding it. A given-up task's seeds become suspects, run alone: no new
    batch is sent until the tasks in flight are done, then the suspects one at a time, the only
    task on the cluster, so that a death is the suspect's own; a suspect given up again is a
    failed row (an innocent seed, given up because it waited on a worker another run killed,
    runs then). SIGINT cancels the tasks in flight and raises Interrupted after the last
    complete batch. Returns the wall time and the throughput."""
    from dask.distributed import as_completed

    todo, suspects = deque(seeds), deque()
    tasks: dict = {}  # future -> (seeds, run alone)
    done_ = as_completed()
    per_run = None
    rows_done, bad = 0, 0
    line, text = ProgressLine(), ""
    guard = Guard()
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, guard.handler) if main_thread else None
    started = time.monotonic()

    def send(batch: list[int], alone: bool):
        future = client.submit(run_batch, s, batch, noise, keys, pure=False)
        tasks[future] = (batch, alone)
        done_.add(future)

    def submit():
        if suspects:
            if not tasks:
                send([suspects.popleft()], alone=True)
            return
        workers = max(1, sum(client.nthreads().values()))  # worker threads: one run each
        while len(tasks) < IN_FLIGHT_PER_WORKER * workers and todo:
            n = batch_size(per_run, len(todo), workers)
            send([todo.popleft() for _ in range(min(n, len(todo)))], alone=False)

    try:
        submit()
        while tasks:
            future = next(done_)
            batch, alone = tasks.pop(future)
            try:
                out = future.result()
            except Exception as e:  # noqa: BLE001 - a lost task: its seeds run alone, or a failed row
                if not alone:
                    suspects.extend(batch)
                    submit()
                    continue
                row = failed_row(batch[0], e)
                part = Envelope(envelope.times)
                part.add(row)
                out = {"rows": [row], "envelope": part}
            with guard:  # the envelope first: on_rows may checkpoint it with the rows written
                envelope.merge(out["envelope"])
                on_rows(out["rows"])
            walls = [r["wall_time"] for r in out["rows"] if np.isfinite(r["wall_time"])]
            if walls:
                per_run = float(np.mean(walls))
            rows_done += len(out["rows"])
            bad += sum(r["status"] != "ok" for r in out["rows"])
            submit()
            if progress:
                rate = rows_done / (time.monotonic() - started)
                text = f"  {rows_done}/{len(seeds)} runs, {bad} not ok, {rate:.2f} runs/s"
                line.show(rows_done / len(seeds), text)
    except KeyboardInterrupt:
        client.cancel(list(tasks))
        raise Interrupted(f"{rows_done} of {len(seeds)} runs done") from None
    finally:
        if main_thread:
            signal.signal(signal.SIGINT, previous)
    elapsed = time.monotonic() - started
    if progress:
        line.finish(text)
    return {
        "runs": rows_done,
        "wall_time": elapsed,
        "runs_per_s": rows_done / elapsed if elapsed > 0 else float("nan"),
    }


class ClusterUnavailable(OSError):
    """The cluster could not be started or reached (its message is Dask's)."""


def run_seeds(
    s: Scenario,
    seeds: list[int],
    noise: bool,
    files: dict[str, Path],
    workers: int,
    scheduler: str | None,
    on_rows,
    envelope: Envelope,
    progress: bool = True,
) -> dict:
    """The seeds on a cluster holding `files` (a local one of `workers` processes, or the
    `scheduler`'s), streamed as `stream` does, the cluster closed after: stream's summary with
    the number of workers. ClusterUnavailable when the cluster cannot be had, Interrupted on
    SIGINT (also while the cluster starts)."""
    try:
        client, cluster, keys = connect(workers, scheduler, files)
    except (OSError, TimeoutError) as e:
        raise ClusterUnavailable(str(e)) from e
    except KeyboardInterrupt:
        raise Interrupted("while the cluster started, no run done") from None
    try:
        n_workers = len(client.scheduler_info()["workers"])
        return {**stream(client, s, seeds, noise, keys, on_rows, envelope, progress), "workers": n_workers}
    finally:
        disconnect(client, cluster)
