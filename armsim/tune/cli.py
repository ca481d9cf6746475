"""`python -m armsim tune SCENARIO --out FILE.toml`: the study on the sweep's Dask cluster, its
journal beside FILE.toml (resumable), then the tuned weights, the scenario's own and Bryson's
rule on the tuning and the held-out seeds, the report and the plots."""

from __future__ import annotations

import json
import shlex
import sys
from dataclasses import asdict, replace
from pathlib import Path

from armsim.arguments import controller_fmu_of, scenario_of
from armsim.masters import choose, loop_files
from armsim.paths import CONTROLLER
from armsim.scenario import load
from armsim.sweep.batches import ClusterUnavailable, Interrupted
from armsim.sweep.cluster import connect, disconnect
from armsim.sweep.draws import draws_itself, has_noise
from armsim.sweep.output import describe, differences
from armsim.tune import report
from armsim.tune.spec import TuneSpec, bryson, read
from armsim.tune.study import (
    best,
    counted,
    evaluate,
    feasible,
    give_up_unfinished,
    least_violating,
    run_study,
    sampler_of,
)

STUDY = "armsim-tune"
# What a study's trials depend on beyond the scenario and the files: a resumed study must agree
# on all of these (the budget `trials` may grow).
IDENTITY_SKIP = ("trials", "held_out")  # the held-out seeds are the report's, not the trials'


def _error(message: str) -> int:
    print(f"error: {message}", file=sys.stderr)
    return 2


def journal_of(out: Path) -> Path:
    """The study's file: FILE.optuna.log beside FILE.toml (an Optuna journal, appended)."""
    return out.with_name(f"{out.stem}.optuna.log")


def open_study(spec: TuneSpec, journal: Path, identity: dict, resume: bool):
    """The study in `journal`: new (its first trial the scenario's own values), or resumed when
    the identity agrees; with the function that writes its waiting operations to the file
    (armsim.tune.journal). ValueError with what to do otherwise."""
    import optuna
    from optuna.storages import JournalStorage

    from armsim.tune.journal import TrialJournal

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = sampler_of(spec)  # before the file is opened: it takes a second (cmaes's import)
    held = journal.exists() and journal.stat().st_size > 0  # (an empty file: a start cut short)
    if held and not resume:
        raise ValueError(
            f"{journal} holds a study: --resume continues it; remove it (or give another --out) to start anew"
        )
    if resume and not held:
        raise ValueError(f"--resume: there is no study to continue ({journal} does not exist or is empty)")
    backend = TrialJournal(journal)
    storage = JournalStorage(backend)
    directions = ["minimize"] * len(spec.objectives)
    if resume:
        try:
            study = optuna.load_study(study_name=STUDY, storage=storage, sampler=sampler)
        except KeyError:
            raise ValueError(f"--resume: {journal} holds no study of armsim tune") from None
        changed = differences(study.user_attrs.get("identity", {}), identity)
        if changed:
            raise ValueError(f"--resume: {journal} is a study of other settings: {'; '.join(changed)}")
        give_up_unfinished(study)  # left running by a client that was killed
    else:
        study = optuna.create_study(study_name=STUDY, storage=storage, sampler=sampler, directions=directions)
        study.set_user_attr("identity", identity)
    trials = study.get_trials(deepcopy=False)
    has_own = any(
        t.user_attrs.get("role") == "own" and (counted(t) or t.state.name == "WAITING") for t in trials
    )
    if not has_own:
        study.enqueue_trial(spec.own(), user_attrs={"role": "own"})
    backend.flush()
    return study, backend.flush


def identity_of(s, spec: TuneSpec, backend: str, files) -> dict:
    """What the study's trials depend on, as JSON: the sweep's identity of the loaded scenario
    and the files (armsim.sweep.output.describe) with the [tune] table's options but its budget.
    The scenario file's text is not part of it (its settings are): a file whose [tune] trials
    grew, or whose comments changed, still resumes."""
    keep = {k: v for k, v in asdict(spec).items() if k not in IDENTITY_SKIP}
    identity = json.loads(json.dumps(describe(s, {**keep, "backend": backend}, files)))
    identity["scenario_sha256"] = identity["settings_sha256"]
    return identity


def main(args) -> int:
    s = scenario_of(args.scenario, args)
    if s.tune is not None:  # the command line's budget and sampler over the table's
        given = {"trials": args.trials, "sampler": args.sampler, "sampler_seed": args.sampler_seed}
        s = replace(s, tune={**s.tune, **{k: v for k, v in given.items() if v is not None}})
    controller = controller_fmu_of(args) or CONTROLLER
    spec = read(s, controller)
    told = _told(args, s, controller)
    plant = s.plant_spec.fmu.name
    if spec.noise and not has_noise(s):
        return _error(f"[tune] noise: {plant} draws no measurement noise (it has no noise_seed)")
    if not draws_itself(s) and not s.sweep.perturb and not spec.noise:
        return _error(
            f"{plant} draws no uncertainty itself and [sweep] perturb names none of its parameters:"
            " every seed would be the same plant; list them in [sweep] perturb"
        )
    backend = choose(args.backend, s)
    files = loop_files(s, args.backend, None, controller)
    out = args.out
    out.parent.mkdir(parents=True, exist_ok=True)
    journal = journal_of(out)
    try:
        study, commit = open_study(spec, journal, identity_of(s, spec, backend, files), args.resume)
    except ValueError as e:
        return _error(str(e))
    where = f"scheduler {args.scheduler}" if args.scheduler else f"a local cluster of {args.workers} workers"
    constraints = ", ".join(f"{k} <= {v:g}" for k, v in spec.constraints.items()) or "none"
    print(
        f"{s.name}: tuning {len(spec.space)} parameters for {' and '.join(spec.objectives)}"
        f" ({spec.over_seeds} over seeds {spec.seeds[0]}..{spec.seeds[-1]}"
        f"{', with noise' if spec.noise else ''}),"
        f" constraints {constraints}; {spec.sampler}, {spec.trials} trials, {backend} master, on {where}"
    )
    print(f"  the study: {journal}")
    try:
        client, cluster, keys = connect(args.workers, args.scheduler, files)
    except (OSError, TimeoutError) as e:
        print(f"error: Dask: {ClusterUnavailable(str(e))} (is the scheduler running?)", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return _interrupted(args, out, "while the cluster started, no trial run")
    try:
        summary = run_study(study, s, spec, client, keys, commit, progress=not args.quiet)
        summary["workers"] = len(client.scheduler_info()["workers"])
        summary["trials_total"] = sum(counted(t) for t in study.get_trials(deepcopy=False))
        if len(spec.objectives) == 1:
            return _single(s, spec, study, client, keys, out, summary, (controller, told))
        return _front(s, spec, study, client, keys, out, summary, (controller, told))
    except Interrupted as e:
        return _interrupted(args, out, str(e))
    except KeyboardInterrupt:  # in the reference runs after the study: the study is whole
        return _interrupted(args, out, "during the runs of the report, the study complete")
    except ClusterUnavailable as e:
        print(f"error: Dask: {e}; {journal} holds every trial scored: --resume continues", file=sys.stderr)
        return 1
    finally:
        disconnect(client, cluster)


def _interrupted(args, out: Path, what: str) -> int:
    argv = list(getattr(args, "argv", sys.argv[1:]))
    argv += [] if "--resume" in argv else ["--resume"]
    print(f"\ninterrupted: {what}; {journal_of(out)} holds every trial scored.", file=sys.stderr)
    print(
        f"resume with (in {Path.cwd()}): {shlex.join([sys.executable, '-m', 'armsim', *argv])}",
        file=sys.stderr,
    )
    return 130


def _configurations(s, spec: TuneSpec, controller) -> tuple[dict, list[str]]:
    """The references a tuned result is held against: the scenario's own values and Bryson's rule
    (its Q and R over the own values), with the notes saying how Bryson's were made."""
    configs = {"the scenario's own": spec.own()}
    rule = bryson(s, controller)
    if rule is None:
        return configs, [
            "Bryson's rule is left out: the reference is not a quintic, so it gives no excursion."
        ]
    weights, how = rule
    configs["Bryson's rule"] = {**spec.own(), **weights}
    return configs, [
        f"Bryson's rule (Q_ii = 1/x_max², R_jj = 1/u_max², the observer's weights the scenario's): {how}."
    ]


def _evaluated(s, spec, client, keys, configs: dict) -> dict:
    """Every configuration's figures on the tuning and the held-out seeds."""
    results = {label: {} for label in configs}
    for name, seeds in (("tuning", spec.seeds), ("held-out", spec.held_out)):
        if not seeds:
            continue
        for label, rows in evaluate(client, keys, s, spec, configs, seeds).items():
            results[label][name] = report.figures(spec, rows)
    return results


def _header(s, spec: TuneSpec, what: str) -> str:
    seeds = f"seeds {spec.seeds[0]}..{spec.seeds[-1]}"
    return f"armsim tune {s.path}: {what}\n{', '.join(spec.objectives)}, {spec.over_seeds} over {seeds}"


def _told(args, s, controller) -> tuple[str, ...]:
    """The parameters (base names) the --controller table set beyond the scenario's own."""
    if not any(p.suffix != ".fmu" for p in getattr(args, "controller", [])):
        return ()
    plain = load(args.scenario, plant_fmu=getattr(args, "plant", None), controller_fmu=controller)
    return tuple(
        dict.fromkeys(k.split("[")[0] for k, v in s.controller.items() if plain.controller.get(k) != v)
    )


def _none_feasible(study, summary: dict) -> int:
    """No trial met the constraints: the least violating one, and exit status 1."""
    nearest = least_violating(study)
    print(f"error: no trial met the constraints in {summary['trials_total']} trials.", file=sys.stderr)
    if nearest is not None:
        attrs = nearest.user_attrs
        figures = ", ".join(f"{k} {v:.4g}" for k, v in attrs["constraints"].items())
        why = attrs["message"] or f"total relative violation {attrs['violation']:.3g} ({figures})"
        print(f"  the least violating: trial {nearest.number}: {why}", file=sys.stderr)
        params = ", ".join(f"{k} = {v:.4g}" for k, v in nearest.params.items())
        print(f"  its parameters: {params}", file=sys.stderr)
    print("  widen [tune.space] or loosen [tune.constraints]", file=sys.stderr)
    return 1


def _single(s, spec: TuneSpec, study, client, keys, out: Path, summary: dict, model: tuple) -> int:
    controller, told = model  # the controller's FMU, the parameters its --controller table set
    found = best(study, spec)
    if found is None:
        return _none_feasible(study, summary)
    references, notes = _configurations(s, spec, controller)
    configs = {"tuned": found.params, **references}
    results = _evaluated(s, spec, client, keys, configs)
    out.write_text(
        report.table_text(s, spec, found.params, controller, _header(s, spec, f"trial {found.number}"), told)
    )
    picture = out.with_name(f"{out.stem}-convergence.png")
    own = results["the scenario's own"]["tuning"]["objectives"][0]
    report.plot_convergence(study, spec, own, picture, f"{s.name}: {spec.sampler}")
    text = report.markdown(s, spec, results, found.params, summary, [picture], notes)
    written = _write_report(out, text, results, found.params, summary)
    print(f"  wrote {out} (run with --controller {out}), {', '.join(map(str, written))} and {picture}")
    return 0


def _write_report(out: Path, text: str, results: dict, params: dict, summary: dict) -> list[Path]:
    """The report as Markdown (printed too, without its pictures) and as JSON for scripts:
    FILE.md and FILE.json beside FILE.toml."""
    markdown, data = out.with_suffix(".md"), out.with_suffix(".json")
    markdown.write_text(text)
    data.write_text(
        json.dumps({"results": results, "parameters": params, "summary": summary}, indent=1) + "\n"
    )
    print("\n".join(line for line in text.splitlines() if not line.startswith("![")))
    return [markdown, data]


def _front(s, spec: TuneSpec, study, client, keys, out: Path, summary: dict, model: tuple) -> int:
    controller, told = model  # the controller's FMU, the parameters its --controller table set
    front = sorted(study.best_trials, key=lambda t: t.values[0])
    if not front:
        return _none_feasible(study, summary)
    references, notes = _configurations(s, spec, controller)
    configs = {f"front {k + 1}": t.params for k, t in enumerate(front)}
    results = _evaluated(s, spec, client, keys, {**configs, **references})
    written = []
    for k, t in enumerate(front):
        path = out.with_name(f"{out.stem}-front-{k + 1:02d}.toml")
        what = f"front point {k + 1} of {len(front)}, trial {t.number}: " + ", ".join(
            f"{v:.4g}" for v in t.values
        )
        path.write_text(report.table_text(s, spec, t.params, controller, _header(s, spec, what), told))
        written.append(path)
    out.write_text(
        report.table_text(
            s,
            spec,
            front[0].params,
            controller,
            _header(s, spec, "front point 1 (the lowest first objective)"),
            told,
        )
    )
    feasible_values = [tuple(t.values) for t in study.get_trials(deepcopy=False) if feasible(t)]
    own = tuple(results["the scenario's own"]["tuning"]["objectives"])
    picture = out.with_name(f"{out.stem}-pareto.png")
    report.plot_front(
        spec,
        feasible_values,
        [tuple(t.values) for t in front],
        own,
        picture,
        f"{s.name}: NSGA-II, tuning seeds",
    )
    notes = [
        *notes,
        f"The front's {len(front)} points: {', '.join(p.name for p in written)}; {out.name} is point 1.",
    ]
    text = report.markdown(s, spec, results, front[0].params, summary, [picture], notes)
    reports = _write_report(out, text, results, front[0].params, summary)
    print(f"  wrote {out}, {len(written)} front tables, {', '.join(map(str, reports))} and {picture}")
    return 0


def add_parser(sub, positive):
    """The `tune` command's options (armsim.__main__ adds the shared ones)."""
    p = sub.add_parser(
        "tune", help="tune the controller's and the observer's weights for the scenario's [tune] table"
    )
    p.add_argument("scenario", type=Path)
    p.add_argument(
        "--out",
        type=Path,
        required=True,
        help="the [controller] TOML to write; the study, report and plots beside it",
    )
    p.add_argument("--trials", type=positive, help="the study's budget of trials (default: [tune] trials)")
    p.add_argument("--sampler", help="cmaes, nsga2 or random (default: [tune] sampler, else cmaes or nsga2)")
    p.add_argument("--sampler-seed", type=int, help="the sampler's seed (default: [tune] sampler_seed, 1)")
    p.add_argument("--workers", type=positive, default=2, help="local cluster size (default 2)")
    p.add_argument("--scheduler", help="address of a running Dask scheduler (e.g. tcp://10.0.0.5:8786)")
    p.add_argument(
        "--resume", action="store_true", help="continue the study beside --out (same scenario and [tune])"
    )
    p.add_argument("--quiet", action="store_true", help="no progress line")
    return p
