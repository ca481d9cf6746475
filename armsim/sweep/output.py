"""A sweep's files and report: sweep.json (what the sweep is; resume identity), sweep.csv (the
rows, streamed), envelope.npz (checkpoints), the envelope's figure and the printed report."""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from armsim.masters import LoopFiles
from armsim.scenario import Scenario
from armsim.sweep.envelope import KEEP_DIVERGED, STATUSES, Envelope
from armsim.sweep.rows import PERCENTILE_FIELDS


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
    # Where the controller's URDF was read from is not a setting: its chain is in `controller`;
    # nor is [tune], which only `armsim tune` reads.
    skip = ("path", "title", "description", "thesis", "panels", "controller_urdf", "tune")
    keep = {k: v for k, v in asdict(s).items() if k not in skip}
    return json.loads(json.dumps(keep, default=str))


def describe(s: Scenario, options: dict, files: LoopFiles) -> dict:
    """sweep.json's identity of a sweep: the scenario (its path, its content's hash and the
    settings loaded from it), the files' hashes and the options."""
    return {
        "scenario": str(Path(s.path).resolve()),
        "scenario_sha256": file_sha256(s.path),
        "settings_sha256": hashlib.sha256(json.dumps(settings_of(s), sort_keys=True).encode()).hexdigest(),
        "files": {
            role: {"path": str(Path(p).resolve()), "sha256": file_sha256(p)}
            for role, p in files.roles().items()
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
            data = data[~np.isnan(data)]  # a figure a run has none of (late_from after its end)
            if not len(data):
                continue
            cells = ", ".join(f"p{q} {np.percentile(data, q):.4g}" for q in (50, 90, 99))
            lines.append(f"  {label}: {cells}, worst {data.max():.4g} {unit}")
    lines += bad
    not_ok = sum(counts.values()) - counts["ok"]
    if not_ok > len(bad):
        lines.append(f"  ... and {not_ok - len(bad)} more not ok (sweep.csv)")
    return counts, lines
