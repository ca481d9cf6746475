"""The Dask cluster of a sweep (and of any batch of runs on it): the local cluster's settings,
or a running scheduler's client with armsim uploaded; the files every worker holds (the FMUs,
the native master), written once per worker process into its file cache and found there by
their sha256 (`worker_files`); a batch of seeds run in a worker with its FMUs kept loaded."""

from __future__ import annotations

import atexit
import hashlib
import os
import shutil
import signal
import tempfile
import zipfile
from pathlib import Path

from distributed.diagnostics.plugin import WorkerPlugin

from armsim.coupling import TABLE as COUPLING_TABLE
from armsim.masters import LoopFiles
from armsim.paths import ROOT
from armsim.scenario import Scenario
from armsim.sweep.envelope import Envelope
from armsim.sweep.rows import run_row

_fmu_cache: dict[str, Path] = {}
_cache_dir: list[Path] = []  # one folder per worker process, removed when the process exits


# The native master's file name in the cache: written executable.
MASTER = "arm-master"


def worker_file(name: str, blob: bytes) -> Path:
    """The file's bytes (an FMU, or the native master) as a file, written once per process: the
    one writer of this process's file cache, keyed by the bytes' sha256 (`cached` reads it)."""
    key = hashlib.sha256(blob).hexdigest()
    if key not in _fmu_cache:
        if not _cache_dir:
            _cache_dir.append(Path(tempfile.mkdtemp(prefix="armsim-fmu-")))
            atexit.register(shutil.rmtree, _cache_dir[0], True)
        path = _cache_dir[0] / key[:16] / name
        path.parent.mkdir()
        path.write_bytes(blob)
        if name == MASTER:
            path.chmod(0o755)
        _fmu_cache[key] = path
    return _fmu_cache[key]


def cached(keys: dict[str, str]) -> LoopFiles:
    """The loop's files in the cache, of their sha256 `keys` by role (what FmuFiles placed)."""
    missing = [role for role, key in keys.items() if key not in _fmu_cache]
    if missing:
        raise RuntimeError(f"this worker has no {', '.join(missing)}: the FmuFiles plugin did not set it up")
    return LoopFiles(**{role: _fmu_cache[key] for role, key in keys.items()})


def worker_files(
    plant_blob: bytes, controller_blob: bytes, master_blob: bytes | None, plant_name: str
) -> LoopFiles:
    """This process's files of the bytes given, as a loop's files."""
    master = None if master_blob is None else worker_file(MASTER, master_blob)
    return LoopFiles(
        worker_file(plant_name, plant_blob), worker_file("SdreController.fmu", controller_blob), master
    )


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
        fmus = worker_files(plant_blob, controller_blob, master_blob, s.plant_spec.fmu.name)
    except Exception as e:  # noqa: BLE001 - as in run_row
        return {**row, "status": "failed", "message": f"{type(e).__name__}: {e}", "wall_time": 0.0}
    return run_row(s, seed, noise, fmus)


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
            worker_file(name, blob)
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
    fmus = cached(keys)
    envelope = Envelope.for_scenario(s)
    rows = []
    crash = os.environ.get(CRASH_SEED)
    for seed in seeds:
        if crash is not None and int(crash) == seed:
            os._exit(70)
        row = run_row(s, seed, noise, fmus)
        envelope.add(row)
        rows.append({k: v for k, v in row.items() if not k.startswith("_")})
    return {"rows": rows, "envelope": envelope}


def _upload_package(client):
    """armsim as a zip for the workers (remote workers import it from there), with the coupling
    table it reads."""
    with tempfile.TemporaryDirectory(prefix="armsim-pkg-") as tmp:
        path = Path(tmp) / "armsim.zip"
        with zipfile.ZipFile(path, "w") as z:
            for f in sorted((ROOT / "armsim").rglob("*.py")):
                z.write(f, f.relative_to(ROOT).as_posix())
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


def disconnect(client, cluster):
    """Closes the client, and the local cluster it started (None for a scheduler's)."""
    client.close()
    if cluster is not None:
        cluster.close()


def connect(workers: int, scheduler: str | None, files: LoopFiles):
    """A client (and its local cluster, or None) whose workers hold the files; returns the
    client, the cluster and the files' keys for run_batch."""
    client, cluster = client_for(workers, scheduler)
    try:
        client.wait_for_workers(1, timeout=120)
        names = {"plant_fmu": files.plant_fmu.name, "controller_fmu": "SdreController.fmu"}
        names["master"] = MASTER
        blobs = {role: (names[role], path.read_bytes()) for role, path in files.roles().items()}
        plugin = FmuFiles(blobs, ignore_sigint=scheduler is None)
        client.register_plugin(plugin)
    except BaseException:
        disconnect(client, cluster)
        raise
    return client, cluster, plugin.keys
