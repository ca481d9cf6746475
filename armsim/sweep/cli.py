"""`python -m armsim sweep`: a sweep from the command line, streamed to its files, resumable."""

from __future__ import annotations

import shlex
import sys
from dataclasses import replace
from pathlib import Path

from armsim.arguments import controller_fmu_of, scenario_of
from armsim.masters import choose, loop_files
from armsim.paths import CONTROLLER, ROOT
from armsim.sweep.batches import ClusterUnavailable, Interrupted, run_seeds
from armsim.sweep.draws import draws_itself, has_noise
from armsim.sweep.envelope import Envelope
from armsim.sweep.output import ResumeError, SweepOutput, describe, plot_envelope, report
from armsim.sweep.rows import row_columns


def main(args) -> int:
    s = scenario_of(args.scenario, args)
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
    backend = choose(args.backend, s)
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
    controller = controller_fmu_of(args) or CONTROLLER
    files = loop_files(s, args.backend, None, controller)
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
            summary = run_seeds(
                s, todo, noise, files, args.workers, args.scheduler, output.append, output.envelope
            )
            n_workers = summary["workers"]
        except ClusterUnavailable as e:
            output.close(complete=False)
            print(
                f"error: Dask: {e} (is the scheduler running, and has a worker joined it?)", file=sys.stderr
            )
            return 1
        except Interrupted as e:
            return interrupted(str(e))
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
