"""What `armsim tune` writes: the tuned [controller] table (with [reference] t_final where
searched), the Markdown report, the convergence plot and, for two objectives, a table per front
point and the front's plot."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from armsim.run import Merit
from armsim.scenario import ParameterTable, Scenario
from armsim.tables import toml_value
from armsim.tune.spec import TIMING, TuneSpec, own_value
from armsim.tune.study import score


def table_text(
    s: Scenario, spec: TuneSpec, params: dict[str, float], controller_fmu, header: str, told: tuple = ()
) -> str:
    """The parameters as a table `--controller FILE.toml` merges: each searched vector whole (its
    other elements as the scenario has them), t_final under [reference]; `told`: the parameters
    (base names) a --controller table gave the tuned loop, its model, written whole after them,
    since --controller takes one table."""
    table = ParameterTable(controller_fmu)
    lines = [f"# {line}" for line in header.splitlines()]
    lines.append("[controller]")
    searched = list(dict.fromkeys(d.key.partition("[")[0] for d in spec.space if not d.reference))
    for k, base in enumerate([*searched, *(b for b in dict.fromkeys(told) if b not in searched)]):
        if k == len(searched):
            lines.append("# the --controller table's parameters, which the weights were tuned with")
        names = [v.name for v in table.arrays[base]]
        values = [params.get(n, own_value(s, table, n)) for n in names]
        lines.append(f"{base} = {toml_value(values if len(names) > 1 else values[0])}")
    if TIMING in params:
        lines += ["", "[reference]", f"{TIMING} = {toml_value(params[TIMING])}"]
    return "\n".join(lines) + "\n"


def _unit(name: str) -> str:
    return Merit.LABELS.get(name, ("", ""))[1]


def _cell(value: float) -> str:
    return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.4g}"


def figures(spec: TuneSpec, rows: list[dict]) -> dict:
    """A configuration's figures on a set of seeds: the aggregated objectives, each constrained
    figure's largest value, whether every run kept the constraints, and the runs not ok."""
    result = score(spec, rows)
    bad = sum(r["status"] != "ok" for r in rows)
    ok = [r for r in rows if r["status"] == "ok"]
    objectives = result.objectives
    if bad and ok:  # the figures of the runs that finished, beside the count of those that did not
        objectives = tuple(spec.aggregate([r[name] for r in ok]) for name in spec.objectives)
    constraints = {
        name: float(np.max([r[name] for r in ok])) if ok else math.nan for name in spec.constraints
    }
    return {"objectives": objectives, "constraints": constraints, "feasible": result.feasible, "not_ok": bad}


def ratio(own: float, tuned: float) -> float:
    return own / tuned if tuned > 0 else math.inf


def markdown(
    s: Scenario,
    spec: TuneSpec,
    results: dict[str, dict[str, dict]],
    params: dict[str, float],
    summary: dict,
    pictures: list[Path],
    notes: list[str],
) -> str:
    """The report: `results[label][seed set]` = `figures(...)`, labels "tuned" (or a front
    point), "scenario's own", "Bryson's rule"; seed sets "tuning", "held-out"."""
    objective = spec.objectives[0]
    unit = _unit(objective)
    sets = [name for name in ("tuning", "held-out") if any(name in r for r in results.values())]
    seeds = {"tuning": spec.seeds, "held-out": spec.held_out}
    lines = [
        f"# Tuning {s.name}: {', '.join(spec.objectives)} ({spec.over_seeds} over the seeds)",
        "",
        f"- scenario: `{s.path}` ({s.mode} mode, {s.stop_time:g} s at {s.step:g} s)",
        f"- sampler: {spec.sampler} (Optuna, seed {spec.sampler_seed}); {summary['trials_total']} trials",
    ]
    for name in sets:
        first, last = seeds[name][0], seeds[name][-1]
        lines.append(f"- {name} seeds: {first}..{last} ({len(seeds[name])})")
    lines.append(
        f"- uncertainty ±{100 * s.sweep.uncertainty:g} % ({s.sweep.uncertainty_mode})"
        + (
            f", encoder noise σ_q {s.sweep.noise_q_std:g} rad, σ_qd {s.sweep.noise_qd_std:g} rad/s"
            if spec.noise
            else ""
        )
    )
    if spec.constraints:
        bounds = ", ".join(f"{k} ≤ {v:g} {_unit(k)}".rstrip() for k, v in spec.constraints.items())
        lines.append(f"- constraints, on every seed: {bounds}")
    lines += ["", "## Result", ""]
    head = ["weights"]
    for name in sets:
        head += [f"{o} [{_unit(o)}], {name}" for o in spec.objectives]
        head += [f"max {c}, {name}" for c in spec.constraints]
        head += [f"runs not ok, {name}"]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label, by_set in results.items():
        cells = [label]
        for name in sets:
            f = by_set.get(name)
            cells += [_cell(v) for v in f["objectives"]]
            cells += [
                _cell(f["constraints"][c]) + (" ✗" if f["constraints"][c] > spec.constraints[c] else "")
                for c in spec.constraints
            ]
            cells += [str(f["not_ok"])]
        lines.append("| " + " | ".join(cells) + " |")
    tuned = next(iter(results))
    if "held-out" in sets and len(spec.objectives) == 1:
        lines.append("")
        t = results[tuned]["held-out"]["objectives"][0]
        for other in list(results)[1:]:
            o = results[other]["held-out"]["objectives"][0]
            r = ratio(o, t)
            how = f"{r:.3g}× lower" if r >= 1 else f"{1 / r:.3g}× higher"
            lines.append(
                f"On the held-out seeds the {tuned} weights' {objective} is {_cell(t)} {unit} against "
                f"{_cell(o)} {unit} with {other}: {how}."
            )
        kept = results[tuned]["held-out"]["feasible"]
        lines.append(
            f"The {tuned} weights keep every constraint on every held-out seed: {'yes' if kept else 'no'}."
        )
    lines += [
        "",
        "## Parameters found",
        "",
        "| parameter | scenario's own | tuned | searched in |",
        "|---|---|---|---|",
    ]
    for d in spec.space:
        scale = "log-uniform" if d.log else "uniform"
        lines.append(
            f"| `{d.name}` | {d.own:.4g} | {params[d.name]:.4g} | [{d.low:g}, {d.high:g}], {scale} |"
        )
    lines += ["", "## The study", ""]
    lines.append(
        f"{summary['trials']} trials ran in this session, {summary['runs']} runs in"
        f" {summary['wall_time']:.1f} s on {summary['workers']} workers: {summary['runs_per_s']:.1f} runs/s."
        if summary["trials"]
        else "No trial ran in this session (the study had its budget)."
    )
    lines += ["", *notes, "", *[f"![{p.stem}]({p.name})" for p in pictures], ""]
    return "\n".join(lines)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _finish(plt, fig, ax, title: str, path: Path):
    """A plot's title, grid and legend, written to `path`."""
    ax.set_title(title, fontsize=9)
    ax.grid(True, which="both", alpha=0.4)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_convergence(study, spec: TuneSpec, own: float, path: Path, title: str):
    """The best feasible objective by trial (the line), each feasible trial (dots) and the
    scenario's own weights (the dashed line)."""
    from armsim.tune.study import feasible, objective_series, scored_in_order

    plt = _plt()
    trials = scored_in_order(study)
    best_series = objective_series(trials)
    fig, ax = plt.subplots(figsize=(8, 4))
    dots = [(i, t.user_attrs["objectives"][0]) for i, t in enumerate(trials, 1) if feasible(t)]
    if dots:
        ax.plot(*zip(*dots, strict=True), ".", color="0.6", ms=4, label="a feasible trial")
    ax.step(np.arange(1, len(best_series) + 1), best_series, where="post", color="C0", label="best so far")
    ax.axhline(own, color="C3", ls="--", lw=1, label="the scenario's own weights")
    ax.set_yscale("log")
    ax.set_xlabel("trial (in the order scored)")
    objective = spec.objectives[0]
    ax.set_ylabel(f"{objective} [{_unit(objective)}], {spec.over_seeds} over {len(spec.seeds)} seeds")
    _finish(plt, fig, ax, title, path)


def plot_front(spec: TuneSpec, feasible: list, front: list, own: tuple, path: Path, title: str):
    """Two objectives: every feasible trial, the Pareto front and the scenario's own weights."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 5))
    if feasible:
        ax.plot(*zip(*feasible, strict=True), ".", color="0.7", ms=4, label="a feasible trial")
    points = sorted(front)
    if points:
        ax.plot(*zip(*points, strict=True), "o-", color="C0", ms=5, label="the Pareto front")
    ax.plot(*own, "*", color="C3", ms=14, label="the scenario's own weights")
    a, b = spec.objectives
    ax.set_xlabel(f"{a} [{_unit(a)}]")
    ax.set_ylabel(f"{b} [{_unit(b)}]")
    ax.set_xscale("log")
    ax.xaxis.set_minor_formatter(plt.NullFormatter())  # the decades' labels only: no overlaps
    _finish(plt, fig, ax, title, path)
