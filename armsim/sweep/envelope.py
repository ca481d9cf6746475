"""The tracking-error envelope of a sweep: streaming statistics on a fixed time grid, a
histogram per point in fixed log-spaced bins, so that the workers' envelopes merge by addition
in any order (a pure kernel: numpy only)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from armsim.scenario import Scenario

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
