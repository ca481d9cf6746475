"""armsim: run the thesis's experiments from scenario files (see scenarios/README.md).

python -m armsim run scenarios/<name>.toml [--out DIR] [--fmi 3]
                                                           one scenario: CSV, PNG, figures of merit
                                                           (--fmi 3: the FMUs' FMI 3.0 editions)
python -m armsim check scenarios/*.toml                    check scenario files without running them
python -m armsim sweep scenarios/<name>.toml [--runs N] [--workers W | --scheduler ADDRESS]
                   [--out DIR] [--resume]                  Monte-Carlo uncertainty sweep on Dask, rows
                                                           streamed to DIR/sweep.csv; --resume continues
python -m armsim compare [--out docs]                      run every scenario, write docs/thesis-comparison.md
python -m armsim ssp [scenarios/<name>.toml] [--name N]    the scenario's SSP file (default: the
                                                           default scenario's, target/fmu/ArmLoop.ssp)
python -m armsim identify SCENARIO --out FILE.toml         the controller's model from the plant
python -m armsim tune SCENARIO --out FILE.toml [--trials N] [--workers W | --scheduler ADDRESS]
                   [--resume]                              weights for the scenario's [tune] table
                                                           (objective, seeds, limits), on Dask
run, sweep, ssp, identify and tune take --plant FILE.fmu (another plant; [plant.names] maps its names)
and --controller FILE.toml (a [controller] table merged over the scenario's) or FILE.fmu.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

from armsim.arguments import add_options, controller_fmu_of, scenario_of
from armsim.identify import MAX_RESIDUAL
from armsim.paths import CONTROLLER, EDITIONS, RESULTS, ROOT
from armsim.plant import interface_of
from armsim.scenario import ScenarioError, check_timing, load


def _run(args) -> int:
    from armsim.masters import choose
    from armsim.run import LOST_ADVICE, SimulationError, lost_the_arm, run

    for path in args.scenario:
        s = scenario_of(path, args)
        changes = {k: v for k, v in (("step", args.step), ("stop_time", args.stop_time)) if v is not None}
        s = replace(s, **changes)
        try:
            check_timing(s.step, s.stop_time)
        except ValueError as e:
            print(f"error: --step/--stop-time: {e}", file=sys.stderr)
            return 2
        out = args.out or RESULTS / s.name
        print(f"{s.name}: {s.title}")
        backend = choose(args.backend, s)
        plant, controller = EDITIONS[args.fmi]
        controller = controller_fmu_of(args) or controller
        if not s.plant_spec.is_default:  # a plant of another make: the file as it is
            plant = s.plant_spec.fmu
            print(f"  plant {_relative(plant)} ({interface_of(s.plant_spec)})")
        how = f"{backend} master, FMI {args.fmi}.0"
        print(f"  {s.loop} loop, {s.mode} mode, {s.stop_time} s at {s.step} s ({how})")
        fmus = {"plant_fmu": plant, "controller_fmu": controller}
        try:
            result, merit, written = run(s, out, progress=not args.quiet, backend=args.backend, **fmus)
        except SimulationError as e:
            print(f"error: {s.name}: the simulation failed: {e}", file=sys.stderr)
            return 1
        for label, value in merit.rows():
            print(f"  {label:<40} {value}")
        for p in written:
            print(f"  wrote {_relative(p)}")
        if s.loop == "open" and not merit.finite:
            print(f"error: {s.name}: the simulation produced non-finite angles", file=sys.stderr)
            return 1
        if s.loop == "closed" and (why := lost_the_arm(s, result, merit)) is not None:
            advice = LOST_ADVICE.format(scenario=path)
            print(f"error: {s.name}: the loop lost the arm: {why}; {advice}", file=sys.stderr)
            return 1
    return 0


def _check(args) -> int:
    """Checks every file given, reporting each; exit status 2 if any is wrong."""
    bad = 0
    for path in args.scenario:
        try:
            s = load(path)
        except ScenarioError as e:
            print(f"error: {e}", file=sys.stderr)
            bad += 1
            continue
        if s.tune is not None:  # the [tune] table, as `armsim tune` reads it
            from armsim.tune.spec import read

            try:
                read(s, CONTROLLER)
            except ScenarioError as e:
                print(f"error: {e}", file=sys.stderr)
                bad += 1
                continue
        print(f"{s.path}: ok ({s.title})")
    return 2 if bad else 0


def _sweep(args) -> int:
    from armsim.sweep.cli import main

    return main(args)


def _tune(args) -> int:
    from armsim.tune.cli import main

    return main(args)


def _compare(args) -> int:
    from armsim.compare import main

    return main(args)


def _identify(args) -> int:
    from armsim import urdf
    from armsim.chain_identify import identify_chain
    from armsim.identify import IdentificationError, Misfit, identify

    s = scenario_of(args.scenario, args)
    chain = s.controller.get("structure") == 1
    if args.out_urdf and s.controller_urdf is None:
        what = "its chain is set parameter by parameter" if chain else "it is told the planar arm"
        print(
            f"error: {s.name}: --out-urdf writes the controller's URDF ([controller] urdf) with the "
            f"identified inertials, and the controller has none: {what}; leave --out-urdf out (--out has "
            "the model)",
            file=sys.stderr,
        )
        return 2
    told = ", ".join(f"{k} = {v:g}" for k, v in s.controller.items() if isinstance(v, float)) or "nothing"
    print(f"{s.name}: identifying the controller's model from {_relative(s.plant_spec.fmu)}")
    print(f"  {s.mode} mode, {interface_of(s.plant_spec)}; the controller is told {told}")
    try:
        how = identify_chain if chain else identify
        result = how(
            s,
            step=args.step,
            duration=args.duration,
            validation=args.validation,
            seed=args.seed,
            signals=args.signals,
            amplitude=args.amplitude,
            controller_fmu=controller_fmu_of(args) or CONTROLLER,
            progress=not args.quiet,
            max_residual=args.max_residual,
            accept_misfit=args.accept_misfit,
        )
    except Misfit as e:  # the report first: it is the evidence
        print("\n".join([*e.identification.report(), *e.identification.misfit_report(e.evidence)]))
        why = (
            "no table written (--accept-misfit writes it anyway)"
            if e.writable
            else "no table can be written, even with --accept-misfit: no physical model has these parameters"
        )
        print(f"error: {s.name}: the plant does not fit the controller's model: {why}", file=sys.stderr)
        return 1
    except IdentificationError as e:
        print(f"error: {s.name}: {e}", file=sys.stderr)
        return 1
    print("\n".join(result.report()))
    if result.misfit:
        print("\n".join(result.misfit_report(result.misfit)))
        print(f"warning: {s.name}: writing the table despite the misfit (--accept-misfit)", file=sys.stderr)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(result.table(s.plant_spec.fmu.name))
    print(f"  wrote {_relative(args.out)}: run the scenario with --controller {_relative(args.out)}")
    if args.out_urdf:
        source, tip = s.controller_urdf
        args.out_urdf.parent.mkdir(parents=True, exist_ok=True)
        left_out = urdf.with_inertials(source, tip, result.parameters, args.out_urdf)
        print(f"  wrote {_relative(args.out_urdf)}: {source.name} with the identified inertials and damping")
        for note in left_out:
            print(f"  note: not in the URDF: {note}")
    return 0


def _ssp(args) -> int:
    from armsim.ssp import write

    s = scenario_of(args.scenario, args)
    name = args.name or ("ArmLoop" if s.name == "default" else s.name)
    print(f"wrote {_relative(write(s, args.out_dir, name, controller_fmu_of(args) or CONTROLLER))}")
    return 0


def _urdf(args) -> int:
    from armsim import urdf

    try:
        chain = urdf.read(args.urdf, tip=args.tip)
    except urdf.UrdfError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(urdf.parameter_tables(chain))
    print(f"{args.urdf}: joints {', '.join(j.name for j in chain.joints)}, tip {chain.tip}")
    print(f"wrote {_relative(args.out)} ([plant] and [controller]: both FMUs' parameters, structure = 1)")
    return 0


def _relative(p: Path) -> str:
    try:
        return str(p.resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(p)


def _positive(text: str) -> int:
    n = int(text)
    if n < 1:
        raise argparse.ArgumentTypeError(f"{n} is not at least 1")
    return n


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m armsim", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run", help="run scenarios, write CSV and plots, print the figures of merit")
    p.add_argument("scenario", nargs="+", type=Path)
    p.add_argument("--out", type=Path, help="output directory (default results/<name>/)")
    p.add_argument("--step", type=float, help="communication step [s] instead of the scenario's")
    p.add_argument("--stop-time", type=float, help="simulated time [s] instead of the scenario's")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.add_argument(
        "--fmi",
        type=int,
        choices=sorted(EDITIONS),
        default=2,
        help="the FMUs' edition: 2 (target/fmu/, the default) or 3 (target/fmu/fmi3/); the same figures",
    )
    add_options(p, "backend", "plant", "controller")
    p.set_defaults(func=_run)
    p = sub.add_parser("check", help="check scenario files without running them")
    p.add_argument("scenario", nargs="+", type=Path)
    p.set_defaults(func=_check)
    p = sub.add_parser("sweep", help="Monte-Carlo uncertainty sweep of a scenario on Dask")
    p.add_argument("scenario", type=Path)
    p.add_argument("--runs", type=int, help="number of runs (default: the scenario's [sweep] runs)")
    p.add_argument("--first-seed", type=int, help="seed of the first run (default: [sweep] first_seed)")
    p.add_argument("--uncertainty", type=float, help="uncertainty fraction (default: [sweep] uncertainty)")
    p.add_argument(
        "--noise", action="store_true", help="add the [sweep] measurement noise (or --noise-q-std)"
    )
    p.add_argument("--noise-q-std", type=float, help="angle noise [rad]; implies --noise")
    p.add_argument("--workers", type=_positive, default=2, help="local cluster size (default 2)")
    p.add_argument("--scheduler", help="address of a running Dask scheduler (e.g. tcp://10.0.0.5:8786)")
    p.add_argument("--out", type=Path, help="output directory (default results/sweep-<name>/)")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the unfinished sweep in --out (same scenario and options), skipping the seeds done",
    )
    add_options(p, "backend", "plant", "controller")
    p.set_defaults(func=_sweep)
    p = sub.add_parser("compare", help="run every thesis scenario and write docs/thesis-comparison.md")
    p.add_argument("--scenarios", type=Path, default=ROOT / "scenarios")
    p.add_argument("--out", type=Path, default=ROOT / "docs")
    p.add_argument("--only", nargs="*", help="scenario names to include (default all)")
    p.add_argument(
        "--sweep-runs",
        type=int,
        default=100,
        help="seeds of the default scenario's sweep on the page (0: none)",
    )
    add_options(p, "backend")
    p.set_defaults(func=_compare)
    p = sub.add_parser("ssp", help="write a scenario's SSP file for any master (armsim/ssp.py)")
    p.add_argument("scenario", type=Path, nargs="?", default=ROOT / "scenarios" / "default.toml")
    p.add_argument(
        "--name", help="the system's and the files' name (default ArmLoop for the default scenario)"
    )
    p.add_argument("--out-dir", type=Path, default=ROOT / "target" / "fmu")
    add_options(p, "plant", "controller")
    p.set_defaults(func=_ssp)
    p = sub.add_parser("urdf", help="write both FMUs' parameter tables for an arm's URDF (structure = 1)")
    p.add_argument("urdf", type=Path)
    p.add_argument(
        "--out", type=Path, required=True, help="the TOML file to write ([plant] and [controller])"
    )
    p.add_argument("--tip", help="the tip link (default: the end of the fixed links below joint 3's link)")
    p.set_defaults(func=_urdf)
    p = sub.add_parser("identify", help="identify the controller's model from the scenario's plant")
    p.add_argument("scenario", type=Path)
    p.add_argument("--out", type=Path, required=True, help="the TOML file to write ([controller] table)")
    p.add_argument(
        "--out-urdf",
        type=Path,
        help="a chain's ([controller] urdf): also write that URDF with the identified inertials and damping",
    )
    p.add_argument("--step", type=float, default=2e-4, help="the identification runs' step [s] (2e-4)")
    p.add_argument("--duration", type=float, default=12.0, help="the fit run's length [s] (12)")
    p.add_argument("--validation", type=float, default=6.0, help="the validation run's length [s] (6)")
    p.add_argument("--seed", type=int, default=1, help="the excitation's phases (1)")
    p.add_argument(
        "--amplitude",
        type=float,
        default=1.0,
        help="scales the excitation's amplitudes (docs/model.md 14) for joints or motors allowing less",
    )
    p.add_argument(
        "--signals",
        choices=("state", "measured"),
        default="state",
        help="fit to the plant's q, qd where offered (state) or to q_meas, qd_meas (measured)",
    )
    p.add_argument(
        "--max-residual",
        type=float,
        default=MAX_RESIDUAL,
        help=f"the relative residual above which the plant does not fit ({MAX_RESIDUAL:g}; docs/model.md 14)",
    )
    p.add_argument(
        "--accept-misfit",
        action="store_true",
        help="write the table of a plant that does not fit the controller's model anyway (it says so)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    add_options(p, "plant", "controller")
    p.set_defaults(func=_identify)
    from armsim.tune.cli import add_parser

    p = add_parser(sub, _positive)
    add_options(p, "backend", "plant", "controller")
    p.set_defaults(func=_tune)
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # what `sweep` prints to resume
    try:
        return args.func(args)
    except (ScenarioError, FileNotFoundError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
