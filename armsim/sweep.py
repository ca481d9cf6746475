"""Monte-Carlo sweeps of a scenario on Dask: N runs with the parametric uncertainty (and optionally
measurement noise) drawn from N seeds.

A local cluster (two single-threaded worker processes by default, one per core here) runs the
sweep unless a scheduler address is given. The workers need no checkout: the scenario travels
as an object, the two FMUs (and the native master, when it runs the loops) as bytes, scattered
once to every worker and cached per worker process, and, on a remote cluster, the armsim
package as an uploaded zip. Every run yields a row, "ok", "diverged" or "failed" (with the
error), never dropped: a run is stopped once its tracking error exceeds 100 times
[sweep] divergence, or after [sweep] time_limit seconds.
"""

from __future__ import annotations

import atexit
import csv
import hashlib
import os
import shutil
import sys
import tempfile
import time
import zipfile
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from armsim.cosim import CONTROLLER, NATIVE_MASTER, ROOT, joint_matrix
from armsim.coupling import TABLE as COUPLING_TABLE
from armsim.fmu import start_values
from armsim.progress import ProgressLine
from armsim.run import ACTUAL, perturbed, resolve_backend
from armsim.scenario import Scenario

ENVELOPE_POINTS = 400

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


def run_one(
    s: Scenario,
    seed: int,
    noise: bool,
    plant_blob: bytes,
    controller_blob: bytes,
    master_blob: bytes | None = None,
) -> dict:
    """One run of the sweep (executes on a worker). Never raises: failures become rows. With
    `master_blob` (the arm-master executable) the run uses the native master."""
    from armsim.run import merit, nominal_constants, simulate, tracking_error

    row = {"seed": seed, "status": "ok", "message": ""}
    started = time.monotonic()
    try:
        fmus = {
            "plant_fmu": _fmu_file(s.plant_spec.fmu.name, plant_blob),
            "controller_fmu": _fmu_file("SdreController.fmu", controller_blob),
        }
        # The plant is this worker's copy (a remote worker has no checkout).
        s = replace(s, plant_spec=replace(s.plant_spec, fmu=fmus["plant_fmu"]))
        overrides = plant_overrides(s, seed, noise)
        if draws_itself(s):
            row.update(overrides)
        else:
            row.update({drawn_column(name): value for name, value in overrides.items()})
        backend = "fmpy"
        if master_blob is not None:
            fmus["master"] = _fmu_file("arm-master", master_blob)
            fmus["master"].chmod(0o755)
            backend = "native"
        # Stop a diverging run early: its tracking error only grows, and the plant's adaptive
        # integrator slows down on an exploding trajectory.
        limits = {"abort_error": 100 * s.sweep.divergence, "time_limit": s.sweep.time_limit}
        r = simulate(s, plant_params=overrides, backend=backend, limits=limits, **fmus)
        m = merit(s, r, nominal_constants(s, fmus["plant_fmu"], fmus["controller_fmu"]))
        row.update({k: v for k, v in asdict(m).items() if k != "finite"})
        # once: the draw; every step: the mean over the run of the values in use
        # The plant's parameters in use (its `*_actual` outputs), in the table for every run.
        for name in (f"{base}{ACTUAL}" for base in perturbed(str(fmus["plant_fmu"]))):
            for k, value in enumerate(joint_matrix(r, name).mean(axis=0)):
                row[f"{name}[{k + 1}]"] = float(value)
        track = tracking_error(r)
        # After the start's transient: the figure the offset-free control is judged by.
        row["late_tracking_error"] = float(track[r["time"] >= LATE_FROM].max(initial=0.0))
        tail = track[int(0.9 * len(track)) :]
        if not m.finite or not np.all(np.isfinite(track)):
            row.update(status="diverged", message="non-finite angles")
        elif r["time"][-1] < s.stop_time * (1 - 1e-12):
            t_end = r["time"][-1]
            row.update(
                status="diverged", message=f"tracking error {track[-1]:.3g} rad at t = {t_end:g} s: stopped"
            )
        elif tail.max() > s.sweep.divergence:
            row.update(status="diverged", message=f"tracking error {tail.max():.3g} rad at the end")
        grid = np.linspace(0, len(track) - 1, min(ENVELOPE_POINTS, len(track))).round().astype(int)
        row["_time"], row["_track"] = r["time"][grid], track[grid]
    except Exception as e:  # noqa: BLE001 - a failed run is a result, recorded with its error
        row.update(status="failed", message=f"{type(e).__name__}: {e}")
    row["wall_time"] = time.monotonic() - started
    return row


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


def client_for(workers: int, scheduler: str | None):
    """A Dask client: to the given scheduler, or to a new local cluster of `workers` processes."""
    from dask.distributed import Client, LocalCluster

    if scheduler:
        client = Client(scheduler, timeout="20s")
        _upload_package(client)
        return client, None
    # Local workers import armsim from this checkout.
    os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
    cluster = LocalCluster(
        n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
    )
    return Client(cluster), cluster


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
) -> tuple[list[dict], dict]:
    """Runs the scenario once per seed on Dask. Returns the rows (ordered by seed) and a summary
    with the wall time and the throughput."""
    from dask.distributed import as_completed

    client, cluster = client_for(workers, scheduler)
    try:
        client.wait_for_workers(1, timeout=120)
        n_workers = len(client.scheduler_info()["workers"])
        files = [Path(plant_fmu or s.plant_spec.fmu), Path(controller_fmu)]
        if resolve_backend(backend, s) == "native":
            files.append(NATIVE_MASTER)
        blobs = client.scatter([f.read_bytes() for f in files], broadcast=True)
        started = time.monotonic()
        futures = [client.submit(run_one, s, seed, noise, *blobs, pure=False) for seed in seeds]
        rows, bad = [], 0
        line, text = ProgressLine(), ""
        seed_of = {future.key: seed for future, seed in zip(futures, seeds, strict=True)}
        for future in as_completed(futures):
            try:
                row = future.result()
            except Exception as e:  # noqa: BLE001 - a lost worker (a crash): the run is a failed row
                row = {"seed": seed_of[future.key], "status": "failed", "message": f"{type(e).__name__}: {e}"}
            rows.append(row)
            bad += row["status"] != "ok"
            if progress:
                rate = len(rows) / (time.monotonic() - started)
                text = f"  {len(rows)}/{len(seeds)} runs, {bad} not ok, {rate:.2f} runs/s"
                line.show(len(rows) / len(seeds), text)
        elapsed = time.monotonic() - started
        if progress:
            line.finish(text)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    rows.sort(key=lambda r: r["seed"])
    return rows, {
        "runs": len(rows),
        "workers": n_workers,
        "wall_time": elapsed,
        "runs_per_s": len(rows) / elapsed,
    }


def write_table(rows: list[dict], path: Path):
    columns = [c for c in rows[0] if not c.startswith("_")]
    for row in rows:
        columns += [c for c in row if c not in columns and not c.startswith("_")]
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, columns, restval="")
        w.writeheader()
        w.writerows([{c: row.get(c, "") for c in columns} for row in rows])


def plot_envelope(s: Scenario, rows: list[dict], path: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if "_track" in r and r["status"] == "ok"]
    fig, ax = plt.subplots(figsize=(8, 4))
    if ok:
        t = ok[0]["_time"]
        errors = np.array([np.maximum(r["_track"], 1e-16) for r in ok])
        ax.fill_between(t, errors.min(axis=0), errors.max(axis=0), color="C0", alpha=0.3, label="min-max")
        ax.fill_between(
            t, *np.percentile(errors, [10, 90], axis=0), color="C0", alpha=0.5, label="10-90 % of runs"
        )
        ax.plot(t, np.median(errors, axis=0), color="C0", label="median")
        ax.set_yscale("log")
        ax.set_ylim(bottom=errors.max() * 1e-5)
    for r in rows:
        if r["status"] == "diverged" and "_track" in r:
            ax.plot(r["_time"], np.maximum(r["_track"], 1e-16), color="r", lw=0.8)
    bad = sum(r["status"] != "ok" for r in rows)
    ax.set_title(
        f"{s.name}: tracking error max_k |q_k - q_ref,k| over {len(rows)} runs ({bad} not ok, red: diverged)",
        fontsize=9,
    )
    ax.set_xlabel("time [s]")
    ax.set_ylabel("tracking error [rad]")
    ax.grid(True)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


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
    seeds = list(range(first, first + runs))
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
    print(
        f"{s.name}: {runs} runs (seeds {seeds[0]}..{seeds[-1]}),"
        f" uncertainty +-{100 * s.sweep.uncertainty:g} %"
        f" ({s.sweep.uncertainty_mode}){', with noise' if noise else ''}, {backend} master, on {where}"
    )
    try:
        controller = {"controller_fmu": fmu} if (fmu := _controller_fmu(args)) else {}
        rows, summary = sweep(
            s, seeds, noise, args.workers, args.scheduler, backend=args.backend, **controller
        )
    except (OSError, TimeoutError) as e:
        print(f"error: Dask: {e} (is the scheduler running, and has a worker joined it?)", file=sys.stderr)
        return 1
    out = args.out or ROOT / "results" / f"sweep-{s.name}"
    out.mkdir(parents=True, exist_ok=True)
    table, figure = out / "sweep.csv", out / "envelope.png"
    write_table(rows, table)
    plot_envelope(s, rows, figure)
    counts = {status: sum(r["status"] == status for r in rows) for status in ("ok", "diverged", "failed")}
    print(f"  {counts['ok']} ok, {counts['diverged']} diverged, {counts['failed']} failed")
    ok = [r for r in rows if r["status"] == "ok"]
    if ok:
        worst_max = max(r["max_tracking_error"] for r in ok)
        print(f"  worst max tracking error {worst_max:.3e} rad")
        for field, label, unit in PERCENTILE_FIELDS:
            values = np.array([r[field] for r in ok])
            cells = ", ".join(f"p{q} {np.percentile(values, q):.4g}" for q in (50, 90, 99))
            print(f"  {label}: {cells}, worst {values.max():.4g} {unit}")
    for r in rows:
        if r["status"] != "ok":
            print(f"  seed {r['seed']}: {r['status']}: {r['message']}")
    print(
        f"  {summary['runs']} runs in {summary['wall_time']:.1f} s on {summary['workers']} workers:"
        f" {summary['runs_per_s']:.2f} runs/s"
    )
    print(f"  wrote {table} and {figure}")
    if counts["failed"] == len(rows):
        print("error: every run failed (see the messages above)", file=sys.stderr)
        return 1
    return 0
