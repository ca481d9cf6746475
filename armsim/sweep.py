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

import atexit
import csv
import hashlib
import io
import json
import os
import shlex
import shutil
import signal
import sys
import tempfile
import threading
import time
import zipfile
from collections import deque
from dataclasses import asdict, fields, replace
from pathlib import Path

import numpy as np
from distributed.diagnostics.plugin import WorkerPlugin

from armsim.cosim import CONTROLLER, NATIVE_MASTER, ROOT
from armsim.coupling import TABLE as COUPLING_TABLE
from armsim.fmu import start_values
from armsim.progress import ProgressLine
from armsim.run import ACTUAL, Merit, abort_error, lost_the_arm, perturbed, resolve_backend
from armsim.scenario import Scenario

_fmu_cache: dict[str, Path] = {}
_cache_dir: list[Path] = []  # one folder per worker process, removed when the process exits


def _fmu_file(name: str, blob: bytes) -> Path:
    """The file's bytes (an FMU, or the native master) as a file, written once per process."""
    key = hashlib.sha256(blob).hexdigest()
    if key not in _fmu_cache:
        if not _cache_dir:
            _cache_dir.append(Path(tempfile.mkdtemp(prefix="armsim-fmu-")))
            atexit.register(shutil.rmtree, _cache_dir[0], True)
        path = _cache_dir[0] / key[:16] / name
        path.parent.mkdir()
        path.write_bytes(blob)
        _fmu_cache[key] = path
    return _fmu_cache[key]


def draws_itself(s: Scenario) -> bool:
    """Whether the plant draws its uncertainty itself (ArmPlant's `uncertainty_seed`)."""
    return "uncertainty_seed" in start_values(s.plant_spec.fmu)


def master_draw(s: Scenario, seed: int) -> dict:
    """The master's draw for a plant that does not draw itself: each element of the [sweep]
    perturb parameters (the plant's own names) as nominal · (1 − u + 2u·α), α ~ U(0, 1) from a
    numpy PCG64 stream seeded with the seed (docs/model.md §5's rule); the nominal is the
    scenario's value or the plant's start value."""
    starts = start_values(s.plant_spec.fmu)
    rng = np.random.default_rng(seed)
    u = s.sweep.uncertainty
    out = {}
    for base in s.sweep.perturb:
        for name in [n for n in starts if n == base or n.startswith(f"{base}[")]:
            nominal = float(s.plant.get(name, starts[name]))
            out[name] = nominal * (1 - u + 2 * u * rng.random())
    return out


def drawn_column(name: str) -> str:
    """The sweep table's column of a parameter the master drew: `m[2]` -> `m_actual[2]`."""
    base, bracket, index = name.partition("[")
    return f"{base}{ACTUAL}{bracket}{index}"


def has_noise(s: Scenario) -> bool:
    """Whether the plant draws measurement noise itself (ArmPlant's `noise_seed`)."""
    return "noise_seed" in start_values(s.plant_spec.fmu)


def plant_overrides(s: Scenario, seed: int, noise: bool) -> dict:
    sw = s.sweep
    if draws_itself(s):
        out = {
            "uncertainty": sw.uncertainty,
            "uncertainty_mode": 0 if sw.uncertainty_mode == "once" else 1,
            "uncertainty_seed": seed,
        }
    else:
        out = master_draw(s, seed)
    if noise:
        out.update({"noise_q_std": sw.noise_q_std, "noise_qd_std": sw.noise_qd_std, "noise_seed": seed})
    return out


# `late_tracking_error`: the largest tracking error from this time on [s].
LATE_FROM = 0.5
# The figures `armsim sweep` prints the percentiles of: (row field, label, unit).
PERCENTILE_FIELDS = (
    ("final_tracking_error", "final offset |q - q_ref|", "rad"),
    ("late_tracking_error", "max |q - q_ref| after 0.5 s", "rad"),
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
    return [*dict.fromkeys([*columns, "late_tracking_error", "wall_time"])]


def _run(s: Scenario, seed: int, noise: bool, fmus: dict) -> dict:
    """One run with the files in `fmus` (plant_fmu, controller_fmu and, for the native master,
    master). Never raises: failures become rows."""
    from armsim.run import merit, nominal_constants, simulate, tracking_error

    row = {"seed": seed, "status": "ok", "message": ""}
    started = time.monotonic()
    try:
        # The plant is this worker's copy (a remote worker has no checkout).
        s = replace(s, plant_spec=replace(s.plant_spec, fmu=fmus["plant_fmu"]))
        overrides = plant_overrides(s, seed, noise)
        if draws_itself(s):
            row.update(overrides)
        else:
            row.update({drawn_column(name): value for name, value in overrides.items()})
        backend = "native" if "master" in fmus else "fmpy"
        limits = {"abort_error": abort_error(s), "time_limit": s.sweep.time_limit}
        r = simulate(s, plant_params=overrides, backend=backend, limits=limits, **fmus)
        m = merit(s, r, nominal_constants(s, fmus["plant_fmu"], fmus["controller_fmu"]))
        row.update({k: v for k, v in asdict(m).items() if k != "finite"})
        # once: the draw; every step: the mean over the run of the values in use
        # The plant's parameters in use (its `*_actual` outputs), in the table for every run.
        columns = [f"{base}{ACTUAL}[{k}]" for base in perturbed(str(fmus["plant_fmu"])) for k in range(1, 4)]
        if columns:  # (one stack and one mean: column by column cost a sweep ~1 ms a run)
            row.update(zip(columns, np.stack([r[c] for c in columns]).mean(axis=1).tolist(), strict=True))
        track = tracking_error(r)
        # After the start's transient: the figure the offset-free control is judged by.
        row["late_tracking_error"] = float(track[r["time"] >= LATE_FROM].max(initial=0.0))
        if (why := lost_the_arm(s, r, m, track)) is not None:
            row.update(status="diverged", message=why)
        grid = grid_points(len(track))
        row["_time"], row["_track"] = r["time"][grid], track[grid]
    except Exception as e:  # noqa: BLE001 - a failed run is a result, recorded with its error
        row.update(status="failed", message=f"{type(e).__name__}: {e}")
    row["wall_time"] = time.monotonic() - started
    return row


def _files(plant_blob: bytes, controller_blob: bytes, master_blob: bytes | None, plant_name: str) -> dict:
    fmus = {
        "plant_fmu": _fmu_file(plant_name, plant_blob),
        "controller_fmu": _fmu_file("SdreController.fmu", controller_blob),
    }
    if master_blob is not None:
        fmus["master"] = _fmu_file("arm-master", master_blob)
        fmus["master"].chmod(0o755)
    return fmus


def run_one(
    s: Scenario,
    seed: int,
    noise: bool,
    plant_blob: bytes,
    controller_blob: bytes,
    master_blob: bytes | None = None,
) -> dict:
    """One run of the sweep from the files' bytes. Never raises: failures become rows. With
    `master_blob` (the arm-master executable) the run uses the native master. The row has the
    tracking error on the envelope's grid as `_time`, `_track` (not in the table)."""
    row = {"seed": seed, "status": "ok", "message": ""}
    try:
        fmus = _files(plant_blob, controller_blob, master_blob, s.plant_spec.fmu.name)
    except Exception as e:  # noqa: BLE001 - as in _run
        return {**row, "status": "failed", "message": f"{type(e).__name__}: {e}", "wall_time": 0.0}
    return _run(s, seed, noise, fmus)


# --- the envelope: streaming statistics of the tracking error on a fixed time grid ---

ENVELOPE_POINTS = 400
# Fixed log-spaced bins of the tracking error [rad], the same on every worker, so that histograms
# merge by addition: 40 a decade (each 5.9 % wide) from 1e-16 (values below land in the first) to
# 1e2 (above: in the last; the exact min and max are kept beside).
LOG_LOW, LOG_HIGH, BINS_PER_DECADE = -16, 2, 40
BINS = (LOG_HIGH - LOG_LOW) * BINS_PER_DECADE
# The diverged runs whose traces the figure draws: the lowest seeds, whatever the order of arrival.
KEEP_DIVERGED = 20
STATUSES = ("ok", "diverged", "failed")


def grid_points(n: int) -> np.ndarray:
    """The indices of a trace of n points that the envelope keeps (at most ENVELOPE_POINTS)."""
    return np.linspace(0, n - 1, min(ENVELOPE_POINTS, n)).round().astype(int)


class Envelope:
    """The tracking error over the ok runs at each point of the grid: a histogram per point in
    fixed log-spaced bins (exact counts, so merging is addition and the result does not depend
    on the order), the exact min and max, the number of rows of each status, and the traces of
    the KEEP_DIVERGED lowest diverged seeds. Pickled sparse (Dask sends a batch's few bins)."""

    def __init__(self, times: np.ndarray):
        self.times = np.asarray(times, dtype=float)
        n = len(self.times)
        self.counts = np.zeros((n, BINS), dtype=np.int64)
        self.low = np.full(n, np.inf)
        self.high = np.full(n, -np.inf)
        self.status = dict.fromkeys(STATUSES, 0)
        self.diverged: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    @classmethod
    def for_scenario(cls, s: Scenario) -> Envelope:
        n = int(round(s.stop_time / s.step)) + 1
        return cls((np.arange(n) * s.step)[grid_points(n)])

    @property
    def runs(self) -> int:
        return sum(self.status.values())

    def add(self, row: dict):
        """One run's row (with its `_track` on the grid)."""
        status = row["status"]
        self.status[status] = self.status.get(status, 0) + 1
        track = row.get("_track")
        if track is None:
            return
        if status == "diverged":
            self.diverged[row["seed"]] = (np.asarray(row["_time"]), np.asarray(track))
            self._trim()
        elif status == "ok" and len(track) == len(self.times):
            floored = np.maximum(track, 10.0**LOG_LOW)
            self.counts[np.arange(len(track)), _bin(floored)] += 1
            self.low = np.minimum(self.low, floored)
            self.high = np.maximum(self.high, floored)

    def merge(self, other: Envelope):
        if len(other.times) != len(self.times):
            raise ValueError(f"envelopes of {len(other.times)} and {len(self.times)} points")
        self.counts += other.counts
        self.low = np.minimum(self.low, other.low)
        self.high = np.maximum(self.high, other.high)
        for status, n in other.status.items():
            self.status[status] = self.status.get(status, 0) + n
        self.diverged.update(other.diverged)
        self._trim()

    def _trim(self):
        for seed in sorted(self.diverged)[KEEP_DIVERGED:]:
            del self.diverged[seed]

    def percentiles(self, qs) -> np.ndarray:
        """The q-th percentiles (np.percentile's linear rule on the ranks) at every point, each
        within its bin (log-interpolated), clipped to the exact min and max; NaN without runs."""
        n = self.counts.sum(axis=1)
        cum = np.cumsum(self.counts, axis=1)
        out = np.full((len(qs), len(self.times)), np.nan)
        for i, q in enumerate(qs):
            rank = q / 100 * (n - 1)
            b = np.minimum((cum <= rank[:, None]).sum(axis=1), BINS - 1)
            rows = np.arange(len(self.times))
            before = np.where(b > 0, cum[rows, np.maximum(b - 1, 0)], 0)
            inside = np.maximum(self.counts[rows, b], 1)
            fraction = np.clip((rank - before + 0.5) / inside, 0, 1)
            value = 10.0 ** (LOG_LOW + (b + fraction) / BINS_PER_DECADE)
            out[i] = np.where(n > 0, np.clip(value, self.low, self.high), np.nan)
        return out

    def __getstate__(self):
        flat = np.flatnonzero(self.counts)
        state = {k: v for k, v in self.__dict__.items() if k != "counts"}
        return {**state, "_at": flat, "_n": self.counts.flat[flat]}

    def __setstate__(self, state):
        at, n = state.pop("_at"), state.pop("_n")
        self.__dict__.update(state)
        self.counts = np.zeros((len(self.times), BINS), dtype=np.int64)
        self.counts.flat[at] = n

    def save(self, path: Path, **extra):
        """Writes the state atomically (a temporary file renamed over `path`), with `extra` values."""
        seeds = sorted(self.diverged)
        state = self.__getstate__()
        arrays = {
            "times": self.times,
            "at": state["_at"],
            "n": state["_n"],
            "low": self.low,
            "high": self.high,
            "status": np.array([self.status.get(k, 0) for k in STATUSES]),
            "diverged_seeds": np.array(seeds, dtype=np.int64),
            "diverged_lengths": np.array([len(self.diverged[k][0]) for k in seeds], dtype=np.int64),
            "diverged_times": np.concatenate([self.diverged[k][0] for k in seeds] or [np.zeros(0)]),
            "diverged_tracks": np.concatenate([self.diverged[k][1] for k in seeds] or [np.zeros(0)]),
            **{k: np.asarray(v) for k, v in extra.items()},
        }
        tmp = path.with_name(path.name + ".tmp")
        with tmp.open("wb") as f:
            np.savez(f, **arrays)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: Path) -> tuple[Envelope, dict]:
        """The state `save` wrote, and its extra values."""
        with np.load(path) as z:
            data = {k: z[k] for k in z.files}
        env = cls(data.pop("times"))
        env.counts.flat[data.pop("at")] = data.pop("n")
        env.low, env.high = data.pop("low"), data.pop("high")
        env.status = dict(zip(STATUSES, map(int, data.pop("status")), strict=True))
        ends = np.cumsum(data.pop("diverged_lengths"))
        times, tracks = data.pop("diverged_times"), data.pop("diverged_tracks")
        for seed, end, length in zip(data.pop("diverged_seeds"), ends, np.diff(ends, prepend=0), strict=True):
            env.diverged[int(seed)] = (times[end - length : end], tracks[end - length : end])
        return env, {k: v.item() for k, v in data.items()}


def _bin(values: np.ndarray) -> np.ndarray:
    return np.clip(np.floor((np.log10(values) - LOG_LOW) * BINS_PER_DECADE), 0, BINS - 1).astype(int)


# --- the workers ---

# Test-only: a worker that reaches this seed ends its process at once (os._exit), as a run that
# crashes the worker would (tests/test_sweeps.py). Never set it otherwise.
CRASH_SEED = "ARMSIM_TEST_CRASH_SEED"


class FmuFiles(WorkerPlugin):
    """The sweep's files (the FMUs, the native master), written once into every worker process,
    also into one the nanny restarts after a crash: the scheduler keeps the plugin and sets up
    each worker that joins. A local worker also ignores SIGINT (the client stops the sweep)."""

    def __init__(self, blobs: dict[str, tuple[str, bytes]], ignore_sigint: bool):
        self.blobs, self.ignore_sigint = blobs, ignore_sigint
        self.keys = {role: hashlib.sha256(blob).hexdigest() for role, (_, blob) in blobs.items()}
        self.name = "armsim-files-" + hashlib.sha256("".join(sorted(self.keys.values())).encode()).hexdigest()

    def setup(self, worker=None):
        for name, blob in self.blobs.values():
            path = _fmu_file(name, blob)
            if name == "arm-master":
                path.chmod(0o755)
        if self.ignore_sigint:
            try:
                signal.signal(signal.SIGINT, signal.SIG_IGN)
            except ValueError:  # not the main thread: Ctrl-C may then stop the worker too
                pass


def run_batch(s: Scenario, seeds: list[int], noise: bool, keys: dict[str, str]) -> dict:
    """Runs the seeds in this worker process (its FMUs kept loaded from run to run) and returns
    their rows (without traces) and their Envelope. `keys`: each file's sha256, placed by
    FmuFiles."""
    from armsim.fmu import keep_loaded

    keep_loaded(True)
    missing = [role for role, key in keys.items() if key not in _fmu_cache]
    if missing:
        raise RuntimeError(f"this worker has no {', '.join(missing)}: the FmuFiles plugin did not set it up")
    fmus = {role: _fmu_cache[key] for role, key in keys.items()}
    envelope = Envelope.for_scenario(s)
    rows = []
    crash = os.environ.get(CRASH_SEED)
    for seed in seeds:
        if crash is not None and int(crash) == seed:
            os._exit(70)
        row = _run(s, seed, noise, fmus)
        envelope.add(row)
        rows.append({k: v for k, v in row.items() if not k.startswith("_")})
    return {"rows": rows, "envelope": envelope}


def _upload_package(client):
    """armsim as a zip for the workers (remote workers import it from there), with the coupling
    table it reads."""
    with tempfile.TemporaryDirectory(prefix="armsim-pkg-") as tmp:
        path = Path(tmp) / "armsim.zip"
        with zipfile.ZipFile(path, "w") as z:
            for f in (ROOT / "armsim").glob("*.py"):
                z.write(f, f"armsim/{f.name}")
            z.write(COUPLING_TABLE, f"armsim/{COUPLING_TABLE.name}")
        client.upload_file(str(path))


# A run that kills its worker this many times is a failed row (the scheduler's allowed-failures:
# the deaths beyond the first retry). Set on a local cluster; a running scheduler keeps its own.
ALLOWED_FAILURES = 1


# glibc's malloc in the local workers. Dask sets MALLOC_TRIM_THRESHOLD_ to 64 kB, which also
# turns off glibc's adaptive mmap threshold: every run's few MB of record were then mapped,
# faulted in and unmapped anew (~2 ms of kernel time a run, a third of a worker's CPU). Records
# below 16 MB come from the heap, and up to 64 MB of it is kept between runs.
WORKER_MALLOC = {"MALLOC_MMAP_THRESHOLD_": 16 * 2**20, "MALLOC_TRIM_THRESHOLD_": 64 * 2**20}
# The settings of the local cluster that a remote one should share (README shows them as a Dask
# config file), by Dask's dotted keys:
CLUSTER_SETTINGS = {
    **{f"distributed.nanny.pre-spawn-environ.{k}": v for k, v in WORKER_MALLOC.items()},
    # Dask's statistical profiler samples every worker thread's stack every 10 ms for the
    # dashboard, which a sweep does not show: a quarter of a worker's Python CPU in a sweep.
    "distributed.worker.profile.enabled": False,
    # Periodic housekeeping, for dashboards and warnings a sweep does not show: an idle local
    # cluster of 2 workers took about 10 % of a core with Dask's defaults (the event loops' 20 ms
    # tick monitor, psutil reads every 500 ms, the nannies' memory polls every 100 ms, work
    # stealing's rebalancing every 100 ms: a sweep keeps two tasks a worker in flight), about 1 %
    # with these; in a 2-worker sweep the Python processes' CPU fell by about 0.6 ms a run.
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.scheduler.work-stealing": False,
}


def client_for(workers: int, scheduler: str | None):
    """A Dask client: to the given scheduler, or to a new local cluster of `workers` processes."""
    import dask
    from dask.distributed import Client, LocalCluster

    if scheduler:
        client = Client(scheduler, timeout="20s")
        _upload_package(client)
        return client, None
    # Local workers import armsim from this checkout.
    os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
    with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES, **CLUSTER_SETTINGS}):
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
        )
    return Client(cluster), cluster


# --- the client: batches in flight, rows streamed to a callback ---

# A task's target run time: Dask's few milliseconds a task stay below 1 % of it.
TASK_SECONDS = 1.0
# Tasks in flight per worker: one running, one queued, so a worker never waits for the client.
IN_FLIGHT_PER_WORKER = 2


class Interrupted(Exception):
    """SIGINT stopped the sweep: the rows given to on_rows are complete, the rest not run."""


class _Guard:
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
    guard = _Guard()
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


def disconnect(client, cluster):
    """Closes the client, and the local cluster it started (None for a scheduler's)."""
    client.close()
    if cluster is not None:
        cluster.close()


def sweep_files(s: Scenario, backend: str, plant_fmu: Path | None, controller_fmu: Path) -> dict[str, Path]:
    files = {"plant_fmu": Path(plant_fmu or s.plant_spec.fmu), "controller_fmu": Path(controller_fmu)}
    if resolve_backend(backend, s) == "native":
        files["master"] = NATIVE_MASTER
    return files


def connect(workers: int, scheduler: str | None, files: dict[str, Path]):
    """A client (and its local cluster, or None) whose workers hold the files; returns the
    client, the cluster and the files' keys for run_batch."""
    client, cluster = client_for(workers, scheduler)
    try:
        client.wait_for_workers(1, timeout=120)
        names = {"plant_fmu": files["plant_fmu"].name, "controller_fmu": "SdreController.fmu"}
        names["master"] = "arm-master"
        blobs = {role: (names[role], path.read_bytes()) for role, path in files.items()}
        plugin = FmuFiles(blobs, ignore_sigint=scheduler is None)
        client.register_plugin(plugin)
    except BaseException:
        disconnect(client, cluster)
        raise
    return client, cluster, plugin.keys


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
    files = sweep_files(s, backend, plant_fmu, controller_fmu)
    client, cluster, keys = connect(workers, scheduler, files)
    rows: list[dict] = []
    envelope = Envelope.for_scenario(s)

    def keep(batch):
        rows.extend(batch)
        if on_rows is not None:
            on_rows(batch)

    try:
        n_workers = len(client.scheduler_info()["workers"])
        summary = stream(client, s, seeds, noise, keys, keep, envelope, progress)
    finally:
        disconnect(client, cluster)
    rows.sort(key=lambda r: r["seed"])
    return rows, {**summary, "workers": n_workers, "envelope": envelope}


def plot_envelope(s: Scenario, envelope: Envelope, path: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4))
    t = envelope.times
    if envelope.status["ok"]:
        ax.fill_between(t, envelope.low, envelope.high, color="C0", alpha=0.3, label="min-max")
        p10, p50, p90 = envelope.percentiles([10, 50, 90])
        ax.fill_between(t, p10, p90, color="C0", alpha=0.5, label="10-90 % of runs")
        ax.plot(t, p50, color="C0", label="median")
        ax.set_yscale("log")
        ax.set_ylim(bottom=envelope.high.max() * 1e-5)
    for seed in sorted(envelope.diverged):
        times, track = envelope.diverged[seed]
        ax.plot(times, np.maximum(track, 1e-16), color="r", lw=0.8)
    runs, bad = envelope.runs, envelope.runs - envelope.status["ok"]
    some = f", the first {KEEP_DIVERGED} by seed" if envelope.status["diverged"] > KEEP_DIVERGED else ""
    ax.set_title(
        f"{s.name}: tracking error max_k |q_k - q_ref,k| over {runs} runs"
        f" ({bad} not ok, red: diverged{some})",
        fontsize=9,
    )
    ax.set_xlabel("time [s]")
    ax.set_ylabel("tracking error [rad]")
    ax.grid(True)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# --- the files of a sweep: sweep.json, sweep.csv (streamed), envelope.npz (checkpoints) ---

# The envelope's state is written at most this often (and at the end, and at SIGINT), with the
# length of sweep.csv it covers; a resume after a hard stop (SIGKILL, power) cuts sweep.csv back
# to that length and runs those seeds again, so that the envelope counts every row exactly once.
CHECKPOINT_SECONDS = 2.0


class ResumeError(ValueError):
    """--resume cannot continue the sweep in --out: what differs, and what to do."""


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with Path(path).open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def settings_of(s: Scenario) -> dict:
    """What a run depends on in the loaded scenario (with --plant and --controller applied)."""
    # Where the controller's URDF was read from is not a setting: its chain is in `controller`.
    skip = ("path", "title", "description", "thesis", "panels", "controller_urdf")
    keep = {k: v for k, v in asdict(s).items() if k not in skip}
    return json.loads(json.dumps(keep, default=str))


def describe(s: Scenario, options: dict, files: dict[str, Path]) -> dict:
    """sweep.json's identity of a sweep: the scenario (its path, its content's hash and the
    settings loaded from it), the files' hashes and the options."""
    return {
        "scenario": str(Path(s.path).resolve()),
        "scenario_sha256": file_sha256(s.path),
        "settings_sha256": hashlib.sha256(json.dumps(settings_of(s), sort_keys=True).encode()).hexdigest(),
        "files": {
            role: {"path": str(Path(p).resolve()), "sha256": file_sha256(p)} for role, p in files.items()
        },
        "options": options,
    }


def differences(before: dict, now: dict) -> list[str]:
    """What differs between two sweep.json identities, one phrase each."""
    out = []
    if before.get("scenario_sha256") != now["scenario_sha256"]:
        out.append(
            f"the scenario: {before.get('scenario')} then, {now['scenario']} now (its content differs)"
        )
    elif before.get("settings_sha256") != now["settings_sha256"]:
        out.append("the scenario's settings (--plant or --controller's table differ)")
    roles = sorted(set(before.get("files", {})) | set(now["files"]))
    for role in roles:
        a, b = before.get("files", {}).get(role), now["files"].get(role)
        if (a or {}).get("sha256") != (b or {}).get("sha256"):
            out.append(f"{role}: {(a or {}).get('path', 'none')} then, {(b or {}).get('path', 'none')} now")
    for key in sorted(set(before.get("options", {})) | set(now["options"])):
        a, b = before.get("options", {}).get(key), now["options"].get(key)
        if a != b:
            out.append(f"--{key.replace('_', '-')}: {a} then, {b} now")
    return out


class SweepOutput:
    """A sweep's folder: sweep.json (what the sweep is, whether it is complete), sweep.csv (one row
    per run, appended and flushed as each batch arrives, in the order of arrival) and
    envelope.npz (the Envelope with the length of sweep.csv it covers)."""

    def __init__(self, out: Path):
        self.out = Path(out)
        self.meta_path, self.table = self.out / "sweep.json", self.out / "sweep.csv"
        self.state = self.out / "envelope.npz"
        self.file = None
        self.unexpected: set[str] = set()

    def start(self, identity: dict, columns: list[str], envelope: Envelope, resume: bool) -> set[int]:
        """Opens the folder for writing; returns the seeds already done (on resume). A fresh
        start replaces a complete sweep; an unfinished one needs --resume (or another --out)."""
        self.columns, self.envelope, self.identity = columns, envelope, identity
        self.out.mkdir(parents=True, exist_ok=True)
        meta = json.loads(self.meta_path.read_text()) if self.meta_path.exists() else None
        if resume:
            return self._resume(meta)
        if meta is not None and not meta.get("complete"):
            raise ResumeError(
                f"{self.out} holds an unfinished sweep ({self.meta_path}): add --resume to continue it,"
                " or give another --out, or remove the folder to start over"
            )
        self._write_meta(complete=False)
        self.file = self.table.open("w", newline="")
        csv.writer(self.file).writerow(columns)
        self.file.flush()
        self.checkpoint()
        return set()

    def _resume(self, meta: dict | None) -> set[int]:
        if meta is None or not self.state.exists() or not self.table.exists():
            raise ResumeError(
                f"--resume: {self.out} holds no sweep to resume (no sweep.json): start without --resume"
            )
        diff = differences(meta, self.identity)
        if diff:
            raise ResumeError(
                f"--resume: the sweep in {self.out} was started with other settings: {'; '.join(diff)}."
                " Resume with the same ones, or give another --out"
            )
        with self.table.open(newline="") as f:
            header = next(csv.reader(f), None)
        if header != self.columns:
            raise ResumeError(f"--resume: {self.table}'s columns are not this sweep's: give another --out")
        self.envelope, extra = Envelope.load(self.state)
        size = int(extra["csv_bytes"])
        if self.table.stat().st_size > size:  # rows after the last checkpoint: run again
            with self.table.open("r+b") as f:
                f.truncate(size)
        seeds = set()
        with self.table.open(newline="") as f:
            reader = csv.reader(f)
            at = next(reader).index("seed")
            for row in reader:
                seeds.add(int(row[at]))
        self._write_meta(complete=False)
        self.file = self.table.open("a", newline="")
        self.last_checkpoint = time.monotonic()
        return seeds

    def _write_meta(self, complete: bool):
        meta = {**self.identity, "columns": self.columns, "complete": complete}
        tmp = self.meta_path.with_name("sweep.json.tmp")
        tmp.write_text(json.dumps(meta, indent=1) + "\n")
        os.replace(tmp, self.meta_path)

    def append(self, rows: list[dict]):
        """The rows at the end of sweep.csv, flushed; fields outside the columns are left out (said
        once on stderr), missing ones empty."""
        text = io.StringIO()
        w = csv.writer(text)
        for row in rows:
            extra = set(row) - set(self.columns) - self.unexpected
            if extra:
                self.unexpected |= extra
                print(
                    f"  note: row fields {', '.join(sorted(extra))} are not sweep.csv columns: left out",
                    file=sys.stderr,
                )
            w.writerow([row.get(c, "") for c in self.columns])
        self.file.write(text.getvalue())
        self.file.flush()
        if time.monotonic() - self.last_checkpoint >= CHECKPOINT_SECONDS:
            self.checkpoint()

    def checkpoint(self):
        """The envelope's state, covering every row written so far (sweep.csv synced first)."""
        self.file.flush()
        os.fsync(self.file.fileno())
        self.envelope.save(self.state, csv_bytes=self.file.tell())
        self.last_checkpoint = time.monotonic()

    def close(self, complete: bool):
        if self.file is not None:
            self.checkpoint()
            self.file.close()
            self.file = None
            self._write_meta(complete=complete)


def report(table: Path) -> tuple[dict, list[str]]:
    """The counts by status and the lines `armsim sweep` prints from sweep.csv at the end, read
    row by row: only the ok rows' few printed figures are kept (8 bytes each), and the messages
    of the first 20 rows not ok."""
    from array import array

    figures = ["max_tracking_error", *(f for f, _, _ in PERCENTILE_FIELDS)]
    values = {f: array("d") for f in figures}
    counts = dict.fromkeys(STATUSES, 0)
    bad: list[str] = []
    with table.open(newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        seed, status, message = (header.index(c) for c in ("seed", "status", "message"))
        at = {c: header.index(c) for c in figures}
        for row in reader:
            counts[row[status]] = counts.get(row[status], 0) + 1
            if row[status] == "ok":
                for c, i in at.items():
                    values[c].append(float(row[i]))
            elif len(bad) < 20:
                bad.append(f"  seed {row[seed]}: {row[status]}: {row[message]}")
    lines = [f"  {counts['ok']} ok, {counts['diverged']} diverged, {counts['failed']} failed"]
    if counts["ok"]:
        lines.append(f"  worst max tracking error {max(values['max_tracking_error']):.3e} rad")
        for field, label, unit in PERCENTILE_FIELDS:
            data = np.frombuffer(values[field], dtype=float)
            cells = ", ".join(f"p{q} {np.percentile(data, q):.4g}" for q in (50, 90, 99))
            lines.append(f"  {label}: {cells}, worst {data.max():.4g} {unit}")
    lines += bad
    not_ok = sum(counts.values()) - counts["ok"]
    if not_ok > len(bad):
        lines.append(f"  ... and {not_ok - len(bad)} more not ok (sweep.csv)")
    return counts, lines


def main(args) -> int:
    from armsim.__main__ import _controller_fmu, _load

    s = _load(args.scenario, args)
    if s.loop != "closed":
        print(f"error: {s.path}: a sweep needs a closed loop (this scenario is open)", file=sys.stderr)
        return 2
    sw = s.sweep
    changes = {}
    if args.uncertainty is not None:
        changes["uncertainty"] = args.uncertainty
    if args.noise_q_std is not None:
        changes["noise_q_std"] = args.noise_q_std
    if changes:
        s = replace(s, sweep=replace(sw, **changes))
    noise = args.noise or args.noise_q_std is not None
    if noise and s.sweep.noise_q_std == 0 and s.sweep.noise_qd_std == 0:
        print(
            f"error: --noise: {s.path} sets no noise; give --noise-q-std"
            " or [sweep] noise_q_std / noise_qd_std",
            file=sys.stderr,
        )
        return 2
    runs = args.runs if args.runs is not None else sw.runs
    first = args.first_seed if args.first_seed is not None else sw.first_seed
    if runs < 1:
        print("error: --runs must be at least 1", file=sys.stderr)
        return 2
    seeds = range(first, first + runs)
    where = f"scheduler {args.scheduler}" if args.scheduler else f"a local cluster of {args.workers} workers"
    backend = resolve_backend(args.backend, s)
    plant = s.plant_spec.fmu.name
    if noise and not has_noise(s):
        print(f"error: --noise: {plant} draws no measurement noise (it has no noise_seed)", file=sys.stderr)
        return 2
    if not draws_itself(s) and not s.sweep.perturb:
        if not noise:
            print(
                f"error: {plant} draws no uncertainty itself and [sweep] perturb names none of its"
                " parameters: every run would be the same; list them in [sweep] perturb",
                file=sys.stderr,
            )
            return 2
        print(
            f"  note: {plant} draws no uncertainty itself and [sweep] perturb is empty:"
            " only the noise seeds vary"
        )
    controller = _controller_fmu(args) or CONTROLLER
    files = sweep_files(s, args.backend, None, controller)
    options = {
        "runs": runs,
        "first_seed": first,
        "noise": noise,
        "uncertainty": s.sweep.uncertainty,
        "noise_q_std": s.sweep.noise_q_std if noise else None,
        "backend": backend,
    }
    out = args.out or ROOT / "results" / f"sweep-{s.name}"
    output = SweepOutput(out)
    envelope = Envelope.for_scenario(s)
    try:
        done = output.start(describe(s, options, files), row_columns(s, noise), envelope, args.resume)
    except ResumeError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    todo = [seed for seed in seeds if seed not in done]
    again = f" ({len(done)} done before, {len(todo)} to run)" if args.resume else ""
    print(
        f"{s.name}: {runs} runs (seeds {seeds[0]}..{seeds[-1]}){again},"
        f" uncertainty +-{100 * s.sweep.uncertainty:g} %"
        f" ({s.sweep.uncertainty_mode}){', with noise' if noise else ''}, {backend} master, on {where}"
    )
    summary = {"runs": 0, "wall_time": 0.0, "runs_per_s": float("nan")}
    n_workers = 0

    def interrupted(what: str) -> int:
        output.close(complete=False)
        argv = list(getattr(args, "argv", sys.argv[1:]))
        argv += [] if "--resume" in argv else ["--resume"]
        argv += [] if args.out else ["--out", str(out)]
        print(f"\ninterrupted: {what}; {output.table} holds the rows so far.", file=sys.stderr)
        command = shlex.join([sys.executable, "-m", "armsim", *argv])
        print(f"resume with (in {Path.cwd()}): {command}", file=sys.stderr)
        return 130

    if todo:
        try:
            client, cluster, keys = connect(args.workers, args.scheduler, files)
        except (OSError, TimeoutError) as e:
            output.close(complete=False)
            print(
                f"error: Dask: {e} (is the scheduler running, and has a worker joined it?)", file=sys.stderr
            )
            return 1
        except KeyboardInterrupt:
            return interrupted("while the cluster started, no run done")
        try:
            n_workers = len(client.scheduler_info()["workers"])
            summary = stream(client, s, todo, noise, keys, output.append, output.envelope, progress=True)
        except Interrupted as e:
            return interrupted(str(e))
        finally:
            disconnect(client, cluster)
    output.close(complete=True)
    figure = out / "envelope.png"
    plot_envelope(s, output.envelope, figure)
    counts, lines = report(output.table)
    print("\n".join(lines))
    if summary["runs"]:
        print(
            f"  {summary['runs']} runs in {summary['wall_time']:.1f} s on {n_workers} workers:"
            f" {summary['runs_per_s']:.2f} runs/s"
        )
    print(f"  wrote {output.table} and {figure}")
    if counts["failed"] == sum(counts.values()):
        print("error: every run failed (see the messages above)", file=sys.stderr)
        return 1
    return 0
