"""Sweeps that scale (issue 23): the streaming envelope, warm workers, a worker killed mid-sweep, a
seed that kills its worker, SIGINT and --resume. Short runs: the 50-step case of
bench/sweep-50-steps.toml on the fmpy master, two workers."""

import csv
import math
import os
import pickle
import re
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from support import CONTROLLER, PLANT, armsim

from armsim import fmu, native
from armsim import scenario as sc
from armsim import sweep as sw
from armsim.masters import loop_files
from armsim.paths import NATIVE_MASTER
from armsim.sweep import batches, envelope, output, rows
from armsim.sweep import cluster as workers

ROOT = Path(__file__).resolve().parents[1]
SHORT = ROOT / "bench" / "sweep-50-steps.toml"


def blobs():
    return PLANT.read_bytes(), CONTROLLER.read_bytes()


def same(a, b) -> bool:
    """Equal values, NaN equal to NaN (a row's figures that do not apply)."""
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    return a == b


def table_values(row: dict) -> dict:
    """A row's values as sweep.csv holds them (text), without its wall time."""
    return {
        k: ("" if v is None else str(v)) for k, v in row.items() if k != "wall_time" and not k.startswith("_")
    }


def read_table(path: Path) -> dict[int, dict]:
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    seeds = [int(r["seed"]) for r in rows]
    assert len(seeds) == len(set(seeds)), "every seed exactly once"
    return {int(r["seed"]): {k: v for k, v in r.items() if k != "wall_time"} for r in rows}


def test_the_envelope_merges_in_any_order_and_its_percentiles_are_within_a_bin():
    rng = np.random.default_rng(3)
    times = np.linspace(0, 1, 5)
    values = 10.0 ** rng.normal(-4, 1.5, size=(600, len(times)))
    rows = [{"seed": k, "status": "ok", "_time": times, "_track": v} for k, v in enumerate(values)]
    rows += [
        {"seed": 1000 + k, "status": "diverged", "_time": times[:3], "_track": values[k, :3]}
        for k in range(30)
    ]
    whole, first, second = sw.Envelope(times), sw.Envelope(times), sw.Envelope(times)
    for row in rows:
        whole.add(row)
    for row in rows[::2]:
        second.add(row)
    for row in rows[1::2]:
        first.add(row)
    second.merge(pickle.loads(pickle.dumps(first)))  # as Dask sends a batch's (sparse) state
    assert np.array_equal(second.counts, whole.counts) and second.status == whole.status
    assert np.array_equal(second.low, values.min(axis=0)) and np.array_equal(second.high, values.max(axis=0))
    assert sorted(second.diverged) == list(range(1000, 1000 + envelope.KEEP_DIVERGED)), "the lowest seeds"
    width = 10 ** (1 / envelope.BINS_PER_DECADE)
    for q, got in zip((10, 50, 90), whole.percentiles([10, 50, 90]), strict=True):
        exact = np.percentile(values, q, axis=0)
        assert np.all(got / exact < width) and np.all(exact / got < width), q
    whole.save(Path(os.environ.get("TMPDIR", "/tmp")) / f"envelope-{os.getpid()}.npz", csv_bytes=7)
    again, extra = sw.Envelope.load(Path(os.environ.get("TMPDIR", "/tmp")) / f"envelope-{os.getpid()}.npz")
    assert extra == {"csv_bytes": 7} and np.array_equal(again.counts, whole.counts)
    assert again.status == whole.status and sorted(again.diverged) == sorted(whole.diverged)
    assert all(np.array_equal(again.diverged[k][1], whole.diverged[k][1]) for k in whole.diverged)


@pytest.mark.parametrize("backend", ["fmpy", "native"])
def test_a_warm_worker_run_equals_a_cold_run_bit_for_bit(backend):
    """A sweep worker's runs (the FMUs kept loaded: fresh instances from the loaded libraries, or
    one arm-master --serve) give the rows of runs that load everything anew."""
    s = sc.load(SHORT)
    master = [NATIVE_MASTER.read_bytes()] if backend == "native" else []
    cold = [sw.run_one(s, seed, False, *blobs(), *master) for seed in (4, 5)]
    assert not fmu._WARM and not native.servers()
    fmus = workers.worker_files(*blobs(), *(master or [None]), PLANT.name)
    fmu.keep_loaded(True)
    try:
        warm = [rows.run_row(s, seed, False, fmus) for seed in (4, 5, 4)]
        if backend == "fmpy":
            assert len(fmu._WARM) == 2, "both FMUs kept loaded"
            assert not any(entry.busy for entry in fmu._WARM.values())
        else:
            assert len(native.servers()) == 1, "one arm-master served the three runs"
    finally:
        fmu.keep_loaded(False)
        for entry in fmu._WARM.values():
            entry.fmu.freeLibrary()
        fmu._WARM.clear()
        native.close_servers()
    for c, w in zip([*cold, cold[0]], warm, strict=True):
        assert c["status"] == w["status"] == "ok", (c["message"], w["message"])
        assert all(same(c[k], w[k]) for k in c if not k.startswith("_") and k != "wall_time"), (c, w)
        assert np.array_equal(c["_track"], w["_track"])
    assert [k for k in cold[0] if not k.startswith("_")] == rows.row_columns(s, False), "the table's columns"


def test_a_served_run_shorter_than_the_one_before_leaves_no_stale_rows():
    """arm-master --serve overwrites its output file in place: a run stopped early after a
    whole one reads back its own rows only, the rows of the same run made by a fresh process."""
    from armsim.masters import Limits
    from armsim.run import simulate

    s = sc.load(SHORT)
    fmus = workers.worker_files(*blobs(), NATIVE_MASTER.read_bytes(), PLANT.name)
    stop_early = Limits(abort_error=1e-30)  # the error is 0 at t = 0 only: stopped at the first step
    cold = simulate(s, backend="native", limits=stop_early, files=fmus)
    fmu.keep_loaded(True)
    try:
        whole = simulate(s, backend="native", files=fmus)
        warm = simulate(s, backend="native", limits=stop_early, files=fmus)
        assert len(native.servers()) == 1, "one arm-master served both runs"
    finally:
        fmu.keep_loaded(False)
        native.close_servers()
    assert len(whole["time"]) == 51 and len(cold["time"]) == 2
    assert warm.keys() == cold.keys() and all(np.array_equal(warm[k], cold[k]) for k in cold)


def test_a_worker_killed_mid_sweep_loses_no_run():
    s = sc.load(SHORT)
    seeds = list(range(1, 61))
    killed = []

    def on_rows(rows):
        from distributed import get_client

        if not killed:  # after the first batch, the other worker's tasks in flight die with it
            client = get_client()
            pid = next(pid for pid in client.run(os.getpid).values() if pid not in killed)
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    rows, summary = sw.sweep(s, seeds, workers=2, progress=False, backend="fmpy", on_rows=on_rows)
    assert len(killed) == 1
    assert [r["seed"] for r in rows] == seeds
    assert all(r["status"] == "ok" for r in rows), [r["message"] for r in rows if r["status"] != "ok"]
    for row in rows[:: len(seeds) // 8]:  # the same values as an undisturbed run of the seed
        alone = sw.run_one(s, row["seed"], False, *blobs())
        assert all(same(row[k], alone[k]) for k in row if k != "wall_time"), row["seed"]
    assert summary["envelope"].status == {"ok": len(seeds), "diverged": 0, "failed": 0}


def test_a_seed_that_kills_its_worker_is_a_failed_row_and_the_others_run(monkeypatch):
    monkeypatch.setenv(workers.CRASH_SEED, "20")  # the workers inherit it (test-only: run_batch's os._exit)
    s = sc.load(SHORT)
    seeds = list(range(1, 31))
    sizes = []
    rows, summary = sw.sweep(
        s, seeds, workers=2, progress=False, backend="fmpy", on_rows=lambda batch: sizes.append(len(batch))
    )
    assert [r["seed"] for r in rows] == seeds
    crashed = rows[19]
    assert crashed["status"] == "failed" and "killed its worker process 2 times" in crashed["message"]
    assert all(r["status"] == "ok" for r in rows if r["seed"] != 20)
    assert max(sizes) > 1, "batches of several seeds (the crashing one's was split)"
    assert summary["envelope"].status == {"ok": 29, "diverged": 0, "failed": 1}


def test_resume_with_other_settings_is_an_error_that_names_them(tmp_path):
    out = tmp_path / "sweep"
    common = ["sweep", SHORT, "--runs", 2, "--workers", 1, "--backend", "fmpy", "--out", out]
    assert armsim(*common).returncode == 0
    p = armsim(*common, "--uncertainty", 0.1, "--resume")
    assert p.returncode == 2 and "--uncertainty: 0.2 then, 0.1 now" in p.stderr, p.stderr
    p = armsim(*[c if c != 2 else 3 for c in common], "--resume")
    assert p.returncode == 2 and "--runs: 2 then, 3 now" in p.stderr, p.stderr
    other = tmp_path / "other.toml"
    other.write_text(SHORT.read_text().replace("stop_time = 0.05", "stop_time = 0.04"))
    p = armsim(*[other if c == SHORT else c for c in common], "--resume")
    assert p.returncode == 2 and "the scenario:" in p.stderr and "its content differs" in p.stderr, p.stderr
    p = armsim(*common, "--resume")  # the same settings: nothing left to run
    assert p.returncode == 0 and "2 done before, 0 to run" in p.stdout, p.stdout + p.stderr
    p = armsim(*common, "--resume", "--out", tmp_path / "nothing")
    assert p.returncode == 2 and "holds no sweep to resume" in p.stderr


def test_an_interrupted_sweep_resumes_to_the_rows_and_envelope_of_an_uninterrupted_one(tmp_path):
    runs = 150
    common = ["sweep", SHORT, "--runs", runs, "--workers", 2, "--backend", "fmpy"]
    whole = tmp_path / "whole"
    assert armsim(*common, "--out", whole).returncode == 0
    out = tmp_path / "parts"
    process = subprocess.Popen(
        [sys.executable, "-m", "armsim", *map(str, [*common, "--out", out])],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    table = out / "sweep.csv"
    deadline = time.monotonic() + 120
    while not (table.exists() and table.read_text().count("\n") > 11) and time.monotonic() < deadline:
        time.sleep(0.02)
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stdout + stderr
    done = read_table(table)
    assert 10 < len(done) < runs, "interrupted mid-sweep"
    command = re.search(r"resume with \(in .*\): (.*)", stderr).group(1)
    assert command.endswith("--resume") and f"--out {out}" in command
    # A hard stop after the last checkpoint: a whole row and half a row beyond what envelope.npz covers.
    lines = table.read_text().splitlines(keepends=True)
    with table.open("a") as f:
        f.write(lines[-1].replace(lines[-1].split(",")[0], "9999", 1) + lines[-1][:40])
    p = subprocess.run(command, shell=True, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    assert f"{len(done)} done before, {runs - len(done)} to run" in p.stdout
    resumed, reference = read_table(table), read_table(whole / "sweep.csv")
    assert sorted(resumed) == list(range(1, runs + 1)) and resumed == reference
    with np.load(whole / "envelope.npz") as a, np.load(out / "envelope.npz") as b:
        assert a.files == b.files
        for key in a.files:
            if key != "csv_bytes":
                assert np.array_equal(a[key], b[key]), key
    for key in ("final offset |q - q_ref|", "peak current |i|"):  # the printed percentiles
        assert re.search(rf"{re.escape(key)}.*", p.stdout).group(0) in armsim_out(whole, common), key


def armsim_out(folder: Path, common: list) -> str:
    """The report of the complete sweep in `folder` (a resume with nothing left to run)."""
    p = armsim(*common, "--out", folder, "--resume")
    assert p.returncode == 0, p.stderr
    return p.stdout


@pytest.fixture(autouse=True)
def _no_crash_seed_left(monkeypatch):
    monkeypatch.delenv(workers.CRASH_SEED, raising=False)


def test_a_warm_native_master_keeps_the_run_limits():
    """Through arm-master --serve: a diverging run is stopped early, a run over its time limit
    is a failed row (its server killed), and the next run gets a new server."""
    slow = sc.load(ROOT / "scenarios" / "table5-set4.toml")  # 0.1 ms steps: seconds of loop
    slow = replace(slow, sweep=replace(slow.sweep, time_limit=0.2))
    # Table 5's weights in torque mode at a 1 ms hold: unstable (docs/model.md 7).
    s = replace(slow, step=1e-3, stop_time=1.0, sweep=replace(slow.sweep, uncertainty=0.0))
    fmus = workers.worker_files(*blobs(), NATIVE_MASTER.read_bytes(), PLANT.name)
    fmu.keep_loaded(True)
    try:
        diverged = rows.run_row(s, 1, False, fmus)
        slow = rows.run_row(slow, 1, False, fmus)
        assert len(native.servers()) == 1, "the first run's server kept, the one over its time limit ended"
        after = rows.run_row(sc.load(SHORT), 2, False, fmus)
    finally:
        fmu.keep_loaded(False)
        native.close_servers()
    assert diverged["status"] == "diverged" and "stopped" in diverged["message"], diverged
    assert slow["status"] == "failed" and "time limit of 0.2 s" in slow["message"], slow
    assert after["status"] == "ok"


def test_a_row_with_an_unexpected_field_keeps_the_table_whole(tmp_path, capsys):
    out = output.SweepOutput(tmp_path)
    identity = {
        "scenario": "s.toml",
        "scenario_sha256": "0",
        "settings_sha256": "0",
        "files": {},
        "options": {},
    }
    assert (
        out.start(identity, ["seed", "status", "message", "x"], sw.Envelope(np.zeros(3)), resume=False)
        == set()
    )
    out.append([{"seed": 1, "status": "ok", "message": "", "x": 1.5, "surprise": 2}])
    out.append([{"seed": 2, "status": "failed", "message": "a, b"}])  # x missing: empty
    out.close(complete=True)
    assert "surprise" in capsys.readouterr().err
    with (tmp_path / "sweep.csv").open(newline="") as f:
        assert list(csv.reader(f)) == [
            ["seed", "status", "message", "x"],
            ["1", "ok", "", "1.5"],
            ["2", "failed", "a, b", ""],
        ]
    _, extra = sw.Envelope.load(tmp_path / "envelope.npz")
    assert extra["csv_bytes"] == (tmp_path / "sweep.csv").stat().st_size, "the checkpoint covers every row"


def test_every_checkpoint_of_the_envelope_covers_exactly_the_rows_written(tmp_path, monkeypatch):
    """What a resume after a hard stop relies on: envelope.npz, whenever written, counts the
    rows of sweep.csv up to the length it records, no more, no fewer."""
    monkeypatch.setattr(output, "CHECKPOINT_SECONDS", 0.0)  # a checkpoint at every batch
    s = sc.load(SHORT)
    files = loop_files(s, "fmpy", None, CONTROLLER)
    out = output.SweepOutput(tmp_path)
    identity = output.describe(s, {"runs": 16}, files)
    out.start(identity, rows.row_columns(s, False), sw.Envelope.for_scenario(s), resume=False)
    seen = []

    def append(rows):
        out.append(rows)
        envelope, extra = sw.Envelope.load(out.state)
        with out.table.open("rb") as f:
            written = f.read(int(extra["csv_bytes"])).decode().count("\n") - 1
        seen.append((envelope.runs, written))

    client, cluster, keys = workers.connect(1, None, files)
    try:
        batches.stream(client, s, list(range(1, 17)), False, keys, append, out.envelope, progress=False)
    finally:
        client.close()
        cluster.close()
    out.close(complete=True)
    assert len(seen) > 2 and all(runs == written for runs, written in seen), seen
    assert seen[-1] == (16, 16)


def test_local_workers_keep_their_records_in_the_heap_and_run_quiet():
    """The local cluster's workers start with glibc's mmap and trim thresholds above a run's
    record (Dask's own 64 kB trim threshold had every run map and fault its record in anew),
    without Dask's statistical profiler and with its housekeeping slowed; README's config file
    for a remote cluster is these settings."""
    import yaml

    environ_key = "distributed.nanny.pre-spawn-environ."
    config = {k: v for k, v in workers.CLUSTER_SETTINGS.items() if not k.startswith(environ_key)}

    def settings():
        import dask

        return {k: os.environ.get(k) for k in workers.WORKER_MALLOC}, {k: dask.config.get(k) for k in config}

    client, cluster = workers.client_for(1, None)
    try:
        ((environ, in_use),) = client.run(settings).values()
    finally:
        workers.disconnect(client, cluster)
    record = 3001 * 85 * 8  # the default scenario's 3 s at 1 ms, every output of both FMUs
    assert environ == {k: str(v) for k, v in workers.WORKER_MALLOC.items()}
    assert in_use == config
    assert in_use["distributed.worker.profile.enabled"] is False
    assert min(workers.WORKER_MALLOC.values()) > 4 * record
    readme = (ROOT / "README.md").read_text()
    (line,) = [x for x in readme.splitlines() if x.lstrip().startswith("`distributed: {")]
    shown = yaml.safe_load(line.strip().split("`")[1])
    nested: dict = {}
    for key, value in workers.CLUSTER_SETTINGS.items():
        *path, leaf = key.split(".")
        node = nested
        for part in path:
            node = node.setdefault(part, {})
        node[leaf] = value
    assert shown == nested
