"""armsim tune's rows of BENCHMARKS.md (bench/baselines.py): a trial's runs against the same runs in a
sweep, side by side in slices on fresh local clusters of 2 workers, and the optimizer's quality on
the worked example (scenarios/tune-default.toml): CMA-ES against plain random search over the same
space at the same budget, 3 sampler seeds each, the medians compared.

bench/baselines.py writes the section (`--tune-only`: this section alone, spliced into BENCHMARKS.md).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from armsim.masters import loop_files  # noqa: E402
from armsim.paths import CONTROLLER  # noqa: E402
from armsim.scenario import load  # noqa: E402
from armsim.sweep import sweep  # noqa: E402
from armsim.sweep.cluster import connect, disconnect  # noqa: E402
from armsim.tune.cli import identity_of, open_study  # noqa: E402
from armsim.tune.spec import read  # noqa: E402
from armsim.tune.study import run_study  # noqa: E402

EXAMPLE = ROOT / "scenarios" / "tune-default.toml"
# The throughput case: the example's space, each of its 18 numbers narrowed to within 1e-9 of the
# scenario's own value, so that the sampler does all its work while a trial's 8 runs are the runs
# a sweep of the same scenario makes.
NARROW = 1e-9


def narrowed(s):
    space = {d.name: [d.own * (1 - NARROW), d.own * (1 + NARROW)] for d in read(s, CONTROLLER).space}
    return replace(s, tune={**s.tune, "space": space})


def trial_rate(s, spec, workers: int) -> float:
    """Runs per second of a study's trials (the cluster's start excluded, as in a sweep's)."""
    files = loop_files(s, "auto", None, CONTROLLER)
    with tempfile.TemporaryDirectory() as tmp:
        study, commit = open_study(
            spec, Path(tmp) / "t.optuna.log", identity_of(s, spec, "auto", files), False
        )
        client, cluster, keys = connect(workers, None, files)
        try:
            client.wait_for_workers(workers, timeout=120)
            summary = run_study(study, s, spec, client, keys, commit, progress=False)
        finally:
            disconnect(client, cluster)
    return summary["runs_per_s"]


def throughput(quick: bool) -> tuple[list[float], list[float]]:
    """Alternating slices: a study of `trials` trials × 8 seeds, then a sweep of as many runs."""
    s = narrowed(load(EXAMPLE))
    s = replace(s, tune={**s.tune, "trials": 5 if quick else 40})
    spec = read(s, CONTROLLER)
    tune_rates, sweep_rates = [], []
    for k in range(1 if quick else 3):
        tune_rates.append(trial_rate(s, spec, 2))
        runs = spec.trials * len(spec.seeds)
        seeds = list(range(1 + k * runs, 1 + (k + 1) * runs))
        _, summary = sweep(s, seeds, noise=True, workers=2, progress=False)
        sweep_rates.append(summary["runs_per_s"])
    return tune_rates, sweep_rates


def study_result(sampler: str, seed: int, folder: Path, trials: int | None) -> dict:
    """One study of the example through the command line, at the example's budget (or `trials`):
    the figures it writes in FILE.json and its wall time, cluster start and held-out runs
    included."""
    out = folder / f"{sampler}-{seed}.toml"
    command = [sys.executable, "-m", "armsim", "tune", str(EXAMPLE), "--out", str(out), "--quiet"]
    command += ["--sampler", sampler, "--sampler-seed", str(seed)]
    command += [] if trials is None else ["--trials", str(trials)]
    started = time.monotonic()
    p = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=3600)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(command)}: {p.stderr}")
    result = json.loads(out.with_suffix(".json").read_text())
    figures = result["results"]
    return {
        "tuning": figures["tuned"]["tuning"]["objectives"][0],
        "held_out": figures["tuned"]["held-out"]["objectives"][0],
        "held_out_feasible": figures["tuned"]["held-out"]["feasible"],
        "own": figures["the scenario's own"]["held-out"]["objectives"][0],
        "bryson": figures["Bryson's rule"]["held-out"]["objectives"][0],
        "wall": time.monotonic() - started,
    }


def quality(quick: bool) -> dict[str, list[dict]]:
    samplers = {"cmaes": [], "random": []}
    with tempfile.TemporaryDirectory() as tmp:
        for seed in (1,) if quick else (1, 2, 3):
            for sampler in samplers:
                print(f"tune bench: {sampler}, sampler seed {seed}", file=sys.stderr)
                samplers[sampler].append(study_result(sampler, seed, Path(tmp), 10 if quick else None))
    return samplers


def tune_section(quick: bool) -> tuple[list[str], list[tuple]]:
    """The section's lines and its bounds (what, required, held, shown)."""
    tune_rates, sweep_rates = throughput(quick)
    ratios = [a / b for a, b in zip(tune_rates, sweep_rates, strict=True)]
    lines = [
        "",
        "## Tuning (`armsim tune`, Optuna, Dask local cluster of 2 workers)",
        "",
        "Throughput: `scenarios/tune-default.toml` (the default loop with encoder noise), each of its 18",
        "searched numbers narrowed to within 1e-9 of the scenario's own value: CMA-ES does all its work,",
        "while a trial's 8 runs are the runs a sweep of the scenario makes. Slices alternate, a study of",
        "40 trials (320 runs) then a sweep of 320 runs, each on a fresh cluster whose start is not timed.",
        "",
        "| slice | trials' runs per second | sweep's runs per second | ratio |",
        "|---|---|---|---|",
    ]
    for k, (a, b, r) in enumerate(zip(tune_rates, sweep_rates, ratios, strict=True), 1):
        lines.append(f"| {k} | {a:.2f} | {b:.2f} | {100 * r:.0f} % |")
    ratio = float(np.median(ratios))
    samplers = quality(quick)
    lines += [
        "",
        "Optimizer quality on the worked example at its budget (300 trials, 8 tuning seeds, 20 held-out",
        "seeds, encoder noise 1e-4 rad, peak |i| ≤ 1.4544 A): the max tracking error of the best feasible",
        "trial, through `armsim tune --sampler S --sampler-seed K` (the wall time includes the cluster's",
        "start and the held-out runs).",
        "",
        "| sampler | sampler seed | tuning seeds | held-out seeds | within the constraints, held-out"
        " | wall time |",
        "|---|---|---|---|---|---|",
    ]
    for sampler, results in samplers.items():
        for k, r in enumerate(results, 1):
            kept = "yes" if r["held_out_feasible"] else "**no**"
            lines.append(
                f"| {sampler} | {k} | {r['tuning']:.3e} rad | {r['held_out']:.3e} rad | {kept}"
                f" | {r['wall']:.0f} s |"
            )
    median = {name: float(np.median([r["held_out"] for r in rs])) for name, rs in samplers.items()}
    median_tuning = {name: float(np.median([r["tuning"] for r in rs])) for name, rs in samplers.items()}
    cma = samplers["cmaes"]
    own, bryson = cma[0]["own"], cma[0]["bryson"]
    worst_gain = min(min(own, bryson) / r["held_out"] for r in cma)
    lines += [
        "",
        f"The scenario's own weights give {own:.3e} rad on the held-out seeds, Bryson's rule"
        f" {bryson:.3e} rad.",
    ]
    longest = max(r["wall"] for r in cma)
    bounds = [
        (
            "a trial's runs, runs/s over the same runs in a sweep (median of the slices)",
            "≥ 90 %",
            ratio >= 0.9,
            f"{100 * ratio:.0f} %",
        ),
        (
            "tuned over the better of the own weights and Bryson's rule, held-out seeds, every CMA-ES study",
            "≥ 2×",
            worst_gain >= 2,
            f"{worst_gain:.1f}×",
        ),
        (
            "every CMA-ES study's tuned weights within the constraints on every held-out seed",
            "yes",
            all(r["held_out_feasible"] for r in cma),
            "yes" if all(r["held_out_feasible"] for r in cma) else "no",
        ),
        (
            "a CMA-ES study's wall time with 2 local workers",
            "≤ 10 min",
            longest <= 600,
            f"{longest / 60:.1f} min",
        ),
        (
            "CMA-ES against random search: median over the study seeds, tuning seeds",
            "≤ 1×",
            median_tuning["cmaes"] <= median_tuning["random"],
            f"{median_tuning['cmaes'] / median_tuning['random']:.2f}×",
        ),
        (
            "CMA-ES against random search: median over the study seeds, held-out seeds",
            "≤ 1×",
            median["cmaes"] <= median["random"],
            f"{median['cmaes'] / median['random']:.2f}×",
        ),
    ]
    return lines, bounds


# Where the section goes in BENCHMARKS.md: from its heading to the next section after its bounds.
HEADING = "## Tuning (`armsim tune`"
AFTER = "## Where the time of a step goes"


def splice(benchmarks: Path, section: list[str]):
    """Replaces the tuning section of BENCHMARKS.md (or puts it before AFTER)."""
    text = benchmarks.read_text()
    start = text.find(HEADING)
    end = text.index(AFTER)
    start = end if start < 0 else start
    benchmarks.write_text(text[:start] + "\n".join(section).lstrip("\n") + "\n\n" + text[end:])
