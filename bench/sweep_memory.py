"""The sweep client's peak memory against the number of runs (issue 23's bound: at most 250 MB for
20 000 runs, not growing with N). Runs `armsim sweep` in this process and prints its peak RSS
(getrusage of this process alone: the client, with the local cluster's scheduler and nannies,
which live in it; the workers are other processes).

    PYTHONPATH=. .venv/bin/python bench/sweep_memory.py RUNS [--backend fmpy] [--out DIR]
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from armsim.__main__ import main  # noqa: E402


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # kB on Linux


def measure(runs: int, backend: str = "fmpy", out: Path | None = None, workers: int = 2) -> float:
    """Runs a sweep of `runs` seeds of bench/sweep-50-steps.toml; returns the peak RSS [MB]."""
    with tempfile.TemporaryDirectory(prefix="armsim-memory-") as tmp:
        folder = out or Path(tmp) / "sweep"
        args = ["sweep", str(ROOT / "bench" / "sweep-50-steps.toml"), "--runs", str(runs)]
        args += ["--workers", str(workers), "--backend", backend, "--out", str(folder)]
        status = main(args)
        if status != 0:
            raise SystemExit(f"armsim sweep exited with {status}")
    return peak_rss_mb()


if __name__ == "__main__":
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("runs", type=int)
    parser.add_argument("--backend", default="fmpy")
    parser.add_argument("--out", type=Path)
    a = parser.parse_args()
    print(f"peak RSS of the client: {measure(a.runs, a.backend, a.out):.1f} MB after {a.runs} runs")
