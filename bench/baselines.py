"""Times what users would run instead of this project, on the identical matrices, and writes
BENCHMARKS.md with the Rust medians (from criterion, same run) and the ratios pair by pair.

Run through bench/run.sh (which runs the Rust benchmarks first). `--quick` shortens every timing
(a smoke test of the script, not a measurement).
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import time
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.linalg import solve_continuous_are, solve_discrete_are

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
from reference_model import ReferenceArm, _christoffel, controller_sdc, damping, gravity  # noqa: E402
from tune_bench import splice, tune_section  # noqa: E402

from armsim.cosim import closed_loop  # noqa: E402
from armsim.run import simulate  # noqa: E402
from armsim.scenario import load  # noqa: E402
from armsim.sweep import sweep  # noqa: E402

CRITERION = ROOT / "target" / "criterion"
PROBLEMS = ROOT / "target" / "bench" / "riccati-problems.json"
DARE_PROBLEMS = ROOT / "target" / "bench" / "dare-problems.json"
MASTER = ROOT / "target" / "release" / "arm-master"


def criterion_median(name: str) -> float:
    """Median in seconds of a criterion benchmark of this run, found by its full name (criterion
    shortens and rewrites the folder's: / and : become _, long names are cut and numbered)."""
    for meta in CRITERION.glob("*/new/benchmark.json"):
        if json.loads(meta.read_text())["full_id"] == name:
            data = json.loads((meta.parent / "estimates.json").read_text())
            return data["median"]["point_estimate"] * 1e-9
    raise FileNotFoundError(f"no criterion result for {name!r} under {CRITERION} (run bench/run.sh)")


def master_loop_time(cmd: list[str]) -> float:
    """Runs arm-master; its own clock of the loop alone (after loading), in seconds."""
    run = subprocess.run(cmd, check=True, capture_output=True, text=True)
    return float(run.stderr.split(" in ")[-1].split(" s wall")[0])


def median_time(fn, repeat: int, number: int = 1) -> float:
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        samples.append((time.perf_counter() - t0) / number)
    return float(np.median(samples))


def python_sdre_update(ref: ReferenceArm, q, qd, Q, R):
    """One complete SDRE gain update in Python: model, A(x), B(x), controllability, CARE, gain."""
    a, b = controller_sdc(ref, q, qd)
    ctrb = np.hstack([np.linalg.matrix_power(a, k) @ b for k in range(6)])
    if np.linalg.matrix_rank(ctrb) < 6:
        raise RuntimeError("not controllable")
    p = solve_continuous_are(a, b, Q, R)
    return np.linalg.solve(R, b.T @ p)


def python_closed_loop(stop_time: float, step: float = 1e-3) -> float:
    """The pure-Python alternative: the sympy/numpy arm with motors integrated by RK4 (0.1 ms
    substeps) and an SDRE tracking controller with a scipy CARE every 1 ms, full state. Returns
    the final tracking error (to show it works)."""
    ref = ReferenceArm(motors=True)
    p = ref.p
    Q, R = np.diag([2000.0, 1, 315, 1, 215, 1]), np.diag([0.05] * 3)
    perm = [0, 3, 1, 4, 2, 5]
    x = np.zeros(9)
    goal = np.pi / 6
    n = int(round(stop_time / step))
    for k in range(n):
        t = k * step
        s = min(t / 2.0, 1.0)
        qr = goal * (10 * s**3 - 15 * s**4 + 6 * s**5)
        qdr = goal * (30 * s**2 - 60 * s**3 + 30 * s**4) / 2.0 if t < 2.0 else 0.0
        qddr = goal * (60 * s - 180 * s**2 + 120 * s**3) / 4.0 if t < 2.0 else 0.0
        q, qd = x[0:3], x[3:6]
        gain = python_sdre_update(ref, q, qd, Q, R)
        mass = np.asarray(ref._mass(q, qd, ref.params), dtype=float)
        c = np.asarray(_christoffel(True)(q, qd, ref.params), dtype=float)
        e = np.concatenate([q - qr, qd - qdr])[perm]
        tau = mass @ np.full(3, qddr) + (c + damping(ref)) @ np.full(3, qdr) + gravity(ref, q) - gain @ e
        volts = np.clip(p["R_a"] * tau / (p["N"] * p["K_m"]) + p["K_g"] * p["N"] * qd, -12, 12)
        h = step / 10
        for _ in range(10):
            k1 = ref.rhs(0, x, volts)
            k2 = ref.rhs(0, x + h / 2 * k1, volts)
            k3 = ref.rhs(0, x + h / 2 * k2, volts)
            k4 = ref.rhs(0, x + h * k3, volts)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return float(np.abs(x[0:3] - goal).max())


def bounds_table(bounds: list[tuple]) -> list[str]:
    """The markdown table of (what, required, held, as measured) rows."""
    return ["| bound | required | measured | held |", "|---|---|---|---|"] + [
        f"| {what} | {req} | {shown} | {'yes' if ok else '**no**'} |" for what, req, ok, shown in bounds
    ]


def machine() -> str:
    model = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import os

    system = f"{platform.system()} {platform.release()}"
    return f"{model}, {os.cpu_count()} cores, {system}, Python {platform.python_version()}"


SHORT = ROOT / "bench" / "sweep-50-steps.toml"


def per_seed_sweep(s, seeds: list[int], backend: str, workers: int) -> float:
    """The sweep as it was before issue 23, reproduced for the ratio: one Dask task a seed, the
    files' bytes scattered, every run loading the FMUs anew (run_one: a fresh arm-master process,
    or fmpy extracting and loading both FMUs). Runs per second from the first submission."""
    from dask.distributed import as_completed

    from armsim.masters import loop_files
    from armsim.sweep import run_one
    from armsim.sweep.cluster import client_for, disconnect

    files = loop_files(s, backend, None, ROOT / "target" / "fmu" / "SdreController.fmu")
    client, cluster = client_for(workers, None)
    try:
        client.wait_for_workers(workers, timeout=120)
        blobs = client.scatter([p.read_bytes() for p in files.roles().values()], broadcast=True)
        started = time.monotonic()
        futures = [client.submit(run_one, s, seed, False, *blobs, pure=False) for seed in seeds]
        rows = [f.result() for f in as_completed(futures)]
        wall = time.monotonic() - started
    finally:
        disconnect(client, cluster)
    assert all(r["status"] == "ok" for r in rows), [r["message"] for r in rows if r["status"] != "ok"]
    return len(seeds) / wall


def scenario_loop_times(s, backend: str, repeat: int) -> list[float]:
    """`repeat` times one run's loop alone, seed 1 of the sweep's draw, run as a sweep's worker
    runs it (its FMUs kept loaded): for the native master arm-master's own clock of a loop in an
    `arm-master --serve` (every step recorded; a fresh process's first loop is slower, and made
    the share read above 100 % on a slow machine); for fmpy a whole warm run in this process (the
    loop and the instances' set-up, an upper bound of the loop)."""
    from armsim import fmu, native
    from armsim.sweep.draws import plant_overrides

    params = {**s.plant, **plant_overrides(s, 1, False)}
    fmu.keep_loaded(True)
    try:
        simulate(s, params, backend=backend)  # loads the FMUs (and starts the server)
        if backend == "native":
            (server,) = native.servers()
            loops = []
            for _ in range(repeat):
                simulate(s, params, backend=backend)
                loops.append(server.loop_seconds)
            return loops
        return [median_time(lambda: simulate(s, params, backend="fmpy"), 1) for _ in range(repeat)]
    finally:
        fmu.keep_loaded(False)
        native.close_servers()


def paired_default_sweep(s, backend: str, workers: int, rounds: int, per_round: int):
    """The default scenario's sweep in `rounds` slices on one cluster, each slice between two
    timings of one run's loop (3 just before, 3 just after): this machine's speed drifts by tens
    of percent within a minute, and a share from one sweep against loops timed around it once
    read 109 %. Returns the runs, their wall time, each slice's share of workers / loop time
    and the loop times."""
    from armsim.masters import loop_files
    from armsim.paths import CONTROLLER
    from armsim.sweep import Envelope
    from armsim.sweep.batches import stream
    from armsim.sweep.cluster import connect, disconnect

    client, cluster, keys = connect(workers, None, loop_files(s, backend, None, CONTROLLER))
    runs, wall, shares, loops = 0, 0.0, [], []
    try:
        client.wait_for_workers(workers, timeout=120)
        for k in range(rounds):
            seeds = list(range(1 + k * per_round, 1 + (k + 1) * per_round))
            rows: list[dict] = []
            around = scenario_loop_times(s, backend, 3)
            summary = stream(client, s, seeds, False, keys, rows.extend, Envelope.for_scenario(s), False)
            around += scenario_loop_times(s, backend, 3)
            assert all(r["status"] == "ok" for r in rows), [r["message"] for r in rows if r["status"] != "ok"]
            shares.append(summary["runs_per_s"] * float(np.median(around)) / workers)
            runs, wall, loops = runs + summary["runs"], wall + summary["wall_time"], loops + around
    finally:
        disconnect(client, cluster)
    return runs, wall, shares, loops


def sweep_section(quick: bool) -> tuple[list[str], list[tuple]]:
    """Issue 23's throughput: the 50-step case against the sweep before (one task a seed, the
    FMUs loaded every run), and the default scenario against the loop-limited rate (workers /
    one run's loop time), on a local cluster of 2 workers; with the 1 and 2 worker rows of the
    default scenario. Returns the section's lines and its bounds (what, required, held, shown)."""
    throughput = []  # (scenario, backend, workers, runs, wall [s], runs/s)
    default, short = load(ROOT / "scenarios" / "default.toml"), load(SHORT)
    backends = ("native", "fmpy") if MASTER.exists() else ("fmpy",)
    # (rounds, runs a round): about 6 s of sweep a native row
    slices = {"native": {1: (4, 40), 2: (4, 80)}, "fmpy": {1: (2, 6), 2: (2, 12)}}
    shares = {}  # (backend, workers) -> each slice's share of the loop-limited rate
    loops = {}  # (backend, workers) -> median loop time [s]
    for backend in backends:
        for workers in (2,) if quick else (1, 2):  # (the smoke run: each cluster's start costs ~2 s)
            rounds, per_round = (1, 4 * workers) if quick else slices[backend][workers]
            runs, wall, shares[backend, workers], samples = paired_default_sweep(
                default, backend, workers, rounds, per_round
            )
            loops[backend, workers] = float(np.median(samples))
            throughput.append(("default", backend, workers, runs, wall, runs / wall))
    n_short = 40 if quick else 600
    before, after = {}, {}
    for backend in backends:
        seeds = list(range(1, n_short + 1))
        before[backend] = per_seed_sweep(short, seeds[: n_short // 3], backend, 2)
        _, summary = sweep(short, seeds, workers=2, progress=False, backend=backend)
        after[backend] = summary["runs_per_s"]
        throughput.append(
            ("sweep-50-steps", backend, 2, n_short, summary["wall_time"], summary["runs_per_s"])
        )
    rate = {(b, w): r for name, b, w, _, _, r in throughput if name == "default"}
    lines = [
        "",
        "## Monte-Carlo sweep throughput (`armsim sweep`, Dask local cluster)",
        "",
        "`scenarios/default.toml` (3 s at 1 ms, motor mode, observer) and `bench/sweep-50-steps.toml`",
        "(its first 50 steps), ±20 % uncertainty: timed from the first submission to the last result",
        "(the cluster's start-up excluded). Seeds go in batches of about 1 s of runs, two tasks a",
        "worker in flight, each worker's FMUs loaded once (the native master: one `arm-master",
        "--serve` a worker). The loop-limited rate is workers / one run's loop time (native:",
        "arm-master's own clock of a loop in a warm `--serve`, every step recorded; fmpy: a whole warm",
        "run in process). A default row's sweep runs in slices on one cluster, one run's loop timed",
        "just before and after each slice; its share is the median of the slices' (their range in",
        "brackets).",
        "",
        "| scenario | master | workers | runs | wall time | runs per second | speed-up over 1 worker"
        " | share of the loop-limited rate |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, backend, workers, runs, wall, r in throughput:
        single = rate.get((backend, 1))
        share = "-"
        if name == "default":
            each = shares[backend, workers]
            share = f"{np.median(each):.0%} ({min(each):.0%}–{max(each):.0%})"
        speed_up = f"{r / single:.2f}×" if name == "default" and single else "-"
        lines.append(
            f"| {name} | {backend} | {workers} | {runs} | {wall:.2f} s | {r:.2f} | {speed_up} | {share} |"
        )
    lines += [
        "",
        "| the 50-step case, 2 workers | before issue 23 (a task a seed, FMUs loaded every run)"
        " | now | ratio |",
        "|---|---|---|---|",
    ]
    lines += [
        f"| {b} master | {before[b]:.1f} runs/s | {after[b]:.1f} runs/s | {after[b] / before[b]:.2f}× |"
        for b in backends
    ]
    lines += [
        "",
        "One run's loop, median of the timings around a default row's slices: "
        + ", ".join(f"{b} with {w} worker{'s' * (w > 1)} {t * 1e3:.1f} ms" for (b, w), t in loops.items())
        + ".",
    ]
    main_backend = backends[0]
    share = float(np.median(shares[main_backend, 2]))
    ratio = after[main_backend] / before[main_backend]
    bounds = [
        (f"the 50-step sweep, {main_backend} master (auto's), runs/s over the sweep before issue 23", "≥ 3×",
         ratio >= 3, f"{ratio:.2f}×"),
        (f"the default scenario's sweep, {main_backend} master, 2 workers, share of 2 / loop time", "≥ 90 %",
         share >= 0.9, f"{share:.0%}"),
    ]  # fmt: skip
    return lines, bounds


def tune_section_lines(lines: list[str], bounds: list[tuple]) -> list[str]:
    return [*lines, "", "## Issue 33's bounds (this run)", "", *bounds_table(bounds)]


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="short timings (smoke test)")
    parser.add_argument("--out", type=Path, default=ROOT / "BENCHMARKS.md")
    parser.add_argument(
        "--sweeps-only",
        action="store_true",
        help="only the sweep throughput section: printed, BENCHMARKS.md left as it is",
    )
    parser.add_argument(
        "--tune-only",
        action="store_true",
        help="only armsim tune's section (about 12 min): spliced into --out, the rest left as it is",
    )
    args = parser.parse_args()
    if args.tune_only:
        lines, bounds = tune_section(args.quick)
        splice(args.out, tune_section_lines(lines, bounds))
        print("\n".join(lines))
        return
    if args.sweeps_only:
        lines, bounds = sweep_section(args.quick)
        print("\n".join(lines))
        for what, req, ok, shown in bounds:
            print(f"bound: {what}: {req}, measured {shown}, {'held' if ok else 'NOT held'}")
        return
    rep = 5 if args.quick else 30
    loop_time = 0.3 if args.quick else 3.0
    rows = []  # (what, ours [s], baseline name, baseline [s])
    try:
        import control

        care, dare = control.care, control.dare
    except ImportError:  # python-control or slycot not installed
        care = dare = None
    # (problems file, criterion name, row name, scipy's solver, SLICOT's)
    equations = [
        (PROBLEMS, "CARE", "Riccati", solve_continuous_are, care),
        (DARE_PROBLEMS, "DARE 1 ms", "discrete Riccati (sampled design, 1 ms)", solve_discrete_are, dare),
    ]
    for path, bench, what, scipy_solver, slicot_solver in equations:
        for pr in json.loads(path.read_text()):
            label = pr["label"]
            a = np.array(pr["A"]).reshape(6, 6)
            b = np.array(pr["B"]).reshape(6, 3)
            Q, R = np.diag(pr["Q"]), np.diag(pr["R"])
            scipy_t = median_time(lambda a=a, b=b, Q=Q, R=R, f=scipy_solver: f(a, b, Q, R), rep, 10)
            warm = criterion_median(f"{bench} warm solve ({label})")
            cold = criterion_median(f"{bench} cold solve ({label})")
            scipy_name = f"scipy {scipy_solver.__name__}"
            rows.append((f"{what} warm solve, {label} mode", warm, scipy_name, scipy_t))
            rows.append((f"{what} cold solve, {label} mode", cold, scipy_name, scipy_t))
            if slicot_solver is not None:
                slicot_t = median_time(lambda a=a, b=b, Q=Q, R=R, f=slicot_solver: f(a, b, Q, R), rep, 10)
                slicot_name = f"python-control {slicot_solver.__name__} (SLICOT)"
                rows.append((f"{what} warm solve, {label} mode", warm, slicot_name, slicot_t))
    ref = ReferenceArm(motors=True)
    q0, qd0 = np.array([0.3, 0.25, 0.2]), np.array([0.2, 0.1, 0.05])
    Q, R = np.diag([2000.0, 1, 315, 1, 215, 1]), np.diag([0.05] * 3)
    py_update = median_time(lambda: python_sdre_update(ref, q0, qd0, Q, R), rep, 5)
    for design in ("continuous", "sampled"):
        rows.append(
            (f"controller gain update (motor mode, {design} design)",
             criterion_median(f"controller gain update (warm, motor mode, {design})"),
             "pure-Python SDRE update", py_update)
        )  # fmt: skip
    step_name = "SdreController step with both gain updates (1 ms, motor, observer, {})"
    ctrl_step = criterion_median(step_name.format("sampled"))
    ctrl_step_continuous = criterion_median(step_name.format("continuous"))
    rows.append(
        ("SdreController step incl. both gain updates (sampled design)", ctrl_step,
         "pure-Python SDRE update", py_update)
    )  # fmt: skip
    rows.append(
        ("SdreController step incl. both gain updates (sampled design)", ctrl_step,
         "the continuous design's step", ctrl_step_continuous)
    )  # fmt: skip
    # The gain policy (docs/model.md 16) at a point where it must update both gains, and where it
    # keeps them, against the gains of every point (gain_tolerance 0), same run.
    point = {
        (where, setting): criterion_median(f"regulator point ({where}, {setting})")
        for where in ("start transient, 5 ms", "quintic, 1 s")
        for setting in ("defaults", "gain_tolerance 0")
    }
    for where in ("start transient, 5 ms", "quintic, 1 s"):
        rows.append(
            (f"regulator point, {where} (defaults: the gain policy)", point[(where, "defaults")],
             "the same point with gain_tolerance 0", point[(where, "gain_tolerance 0")])
        )  # fmt: skip
    rust = "Rust loop without FMI, 3 s default scenario{} (the FMUs' defaults)"
    rust_loop = criterion_median(rust.format(""))
    rust_loop_every = criterion_median(rust.format(", gain_tolerance 0"))
    rust_loop_before = criterion_median(rust.format(", gain_tolerance 0, Dormand-Prince"))
    rust_wrong = criterion_median("Rust loop without FMI, 3 s default scenario")
    rust_wrong_before = criterion_median(
        "Rust loop without FMI, 3 s default scenario, gain_tolerance 0, Dormand-Prince"
    )
    rust_name = "3 s loop without FMI (regulator and arm-model's plant), the FMUs' defaults"
    rows.append((rust_name, rust_loop, "real time", 3.0))
    rows.append((rust_name, rust_loop, "the same with gain_tolerance 0", rust_loop_every))
    rows.append(
        (
            rust_name,
            rust_loop,
            "gain_tolerance 0, Dormand-Prince (the configuration before)",
            rust_loop_before,
        )
    )
    rows.append(
        ("3 s loop without FMI, scenarios/default.toml (the observer from the wrong estimate)", rust_wrong,
         "gain_tolerance 0, Dormand-Prince (the configuration before)", rust_wrong_before)
    )  # fmt: skip
    plant_step = criterion_median("ArmPlant doStep 1 ms (motor mode)")
    plant_step_dp5 = criterion_median("ArmPlant doStep 1 ms (motor mode, integrator = 1: Dormand-Prince)")
    rows.append(
        ("ArmPlant doStep 1 ms, motor mode (the split integrator, the default)", plant_step,
         "integrator 1 (Dormand-Prince)", plant_step_dp5)
    )  # fmt: skip
    rhs = criterion_median("baseline: plant derivative (motor mode)")

    x_hat0 = {f"x_hat0[{k + 1}]": v for k, v in enumerate([0.1, 0.05, 0.1, 0.05, 0.1, 0.05])}
    fmpy_loop = median_time(
        lambda: closed_loop(controller_params=x_hat0, stop_time=loop_time), 3 if not args.quick else 1
    )
    py_loop = median_time(lambda: python_closed_loop(loop_time), 1)
    rows.append(
        (f"{loop_time:g} s closed loop driven from fmpy", fmpy_loop, "pure-Python SDRE loop", py_loop)
    )
    in_process = criterion_median("3 s closed loop in process (both FMUs, 3000 steps of 1 ms)")
    in_process_before = criterion_median(
        "3 s closed loop in process, gain_tolerance 0 and integrator 1 (the configuration before)"
    )
    in_process_fmi3 = criterion_median("3 s closed loop in process, FMI 3.0 editions")
    in_process_continuous = criterion_median("3 s closed loop in process, continuous design")
    in_process_delayed = criterion_median("3 s closed loop in process, Jacobi with command_delay = 1")
    rows.append(("3 s closed loop in process, FMI C API (criterion)", in_process, "real time", 3.0))
    rows.append(
        ("3 s closed loop in process (the defaults)", in_process,
         "gain_tolerance 0, integrator 1 (the configuration before)", in_process_before)
    )  # fmt: skip
    rows.append(
        ("3 s closed loop in process (sampled design, the default)", in_process,
         "the same loop, continuous design", in_process_continuous)
    )  # fmt: skip
    rows.append(
        ("3 s closed loop in process, FMI 3.0 editions (arrays)", in_process_fmi3,
         "the same loop, FMI 2.0 editions", in_process)
    )  # fmt: skip
    rows.append(
        ("3 s closed loop in process, Jacobi with command_delay = 1", in_process_delayed,
         "the default loop", in_process)
    )  # fmt: skip
    native = None
    if MASTER.exists():
        cmd = [
            str(MASTER),
            "--stop-time",
            str(loop_time),
            "--record-every",
            "1000",
            "--out",
            str(ROOT / "target" / "bench" / "native.csv"),
        ]
        native = median_time(
            lambda: subprocess.run(cmd, check=True, capture_output=True), 5 if not args.quick else 1
        )
        rows.append(
            (f"{loop_time:g} s closed loop, native master (process incl.)", native, "real time", loop_time)
        )
        rows.append((f"{loop_time:g} s closed loop, native master", native, "fmpy-driven loop", fmpy_loop))

    scaling = []  # (stop time, step, design, loop wall [s], final error)
    if MASTER.exists():
        cases = [(1.0, 1e-3), (3.0, 1e-3), (10.0, 1e-3)] + [(3.0, h) for h in (1e-4, 3e-4, 3e-3, 1e-2)]
        cases = [(stop, h, "sampled") for stop, h in cases] + [
            (3.0, h, "continuous") for h in (1e-3, 3e-3, 1e-2)
        ]
        if args.quick:
            cases = [(0.3, 1e-3, "sampled"), (0.3, 1e-4, "sampled"), (0.3, 1e-2, "continuous")]
        out = ROOT / "target" / "bench" / "scaling.csv"
        for stop, h, design in cases:
            cmd = [str(MASTER), "--stop-time", str(stop), "--step", str(h), "--record-every", "100000000"]
            cmd += ["--controller-param", f"design={0 if design == 'sampled' else 1}"]
            walls = [master_loop_time(cmd + ["--out", str(out)]) for _ in range(1 if args.quick else 3)]
            last = np.genfromtxt(out, delimiter=",", names=True, deletechars="")[-1]
            error = max(abs(last[f"q[{k}]"] - np.pi / 6) for k in (1, 2, 3))
            scaling.append((stop, h, design, float(np.median(walls)), float(error)))

    # Speed against accuracy: the loop with a looser plant tolerance and sparser gain updates,
    # against the defaults (what reaching a higher multiple of real time would cost).
    tradeoff = []  # (label, loop wall [s], max |q - q_default| [rad], max tracking error [rad])
    if MASTER.exists():
        # (plant rel_tol, integrator, gain_tolerance, gain_update_every); the first is the one
        # the defaults replaced, the reference of the deviations; the second the defaults.
        configs = [
            (1e-9, 1, 0.0, 1),
            (1e-9, 0, 1e-7, 1),
            (1e-9, 0, 1e-6, 1),
            (1e-6, 0, 1e-7, 1),
            (1e-6, 0, 0.0, 10),
            (1e-4, 1, 0.0, 20),
        ]
        runs = ROOT / "target" / "bench"
        reference = None
        for rel_tol, integrator, gain_tolerance, every in configs:
            tol = f"{rel_tol:.0e}".replace("e-0", "e-")
            cmd = [str(MASTER), "--stop-time", str(loop_time), "--plant-param", f"rel_tol={tol}"]
            cmd += ["--plant-param", f"integrator={integrator}"]
            cmd += ["--controller-param", f"gain_tolerance={gain_tolerance:g}"]
            cmd += ["--controller-param", f"gain_update_every={every}"]
            timed = cmd + ["--record-every", "100000000", "--out", str(runs / "tradeoff.csv")]
            walls = [master_loop_time(timed) for _ in range(1 if args.quick else 5)]
            out = runs / "tradeoff-every-step.csv"
            subprocess.run(cmd + ["--out", str(out)], check=True, capture_output=True)
            rec = np.genfromtxt(out, delimiter=",", names=True, deletechars="")
            q = np.column_stack([rec[f"q[{k}]"] for k in (1, 2, 3)])
            q_ref = np.column_stack([rec[f"ctrl.q_ref[{k}]"] for k in (1, 2, 3)])
            reference = q if reference is None else reference
            deviation, tracking = np.abs(q - reference).max(), np.abs(q - q_ref).max()
            label = f"rel_tol {tol}, integrator {integrator}, gain_tolerance {gain_tolerance:g}"
            label += f", gain_update_every {every}" if every > 1 else ""
            tradeoff.append((label, float(np.median(walls)), float(deviation), float(tracking)))

    # Monte-Carlo sweep throughput and issue 23's bounds; armsim tune's and issue 33's.
    sweep_lines, sweep_bounds = sweep_section(args.quick)
    tune_lines, tune_bounds = tune_section(args.quick)

    # Issue 22's bounds, measured in this run: the loop's speed-up over the configuration the
    # defaults replaced, the deviation from it on every sampled scenario file, and a point where
    # the policy must update against the same point updating unconditionally.
    deviations = []  # (scenario, max |q - q_before| [rad], bound [rad])
    if MASTER.exists():
        for path in sorted((ROOT / "scenarios").glob("*.toml")):
            if "fmu" in tomllib.loads(path.read_text()).get("plant", {}):
                continue  # another plant (its FMU may not be built yet): the bounds are ArmPlant's
            s = load(path)
            if s.loop != "closed" or not s.plant_spec.is_default or s.controller.get("design", 0) != 0:
                continue
            if args.quick and path.stem != "default":
                continue
            before = replace(s, controller={**s.controller, "gain_tolerance": 0.0})
            r_new = simulate(s, backend="native")
            r_old = simulate(before, {"integrator": 1}, backend="native")
            dq = max(float(np.abs(r_new[f"q[{k}]"] - r_old[f"q[{k}]"]).max()) for k in (1, 2, 3))
            deviations.append((path.stem, dq, 1e-9 if path.stem == "default" else 1e-8))
    start = "start transient, 5 ms"
    transient = point[(start, "defaults")] / point[(start, "gain_tolerance 0")]
    speed_up = in_process_before / in_process
    # (what, required, held, as measured)
    bounds = [
        ("in-process 3 s default loop, speed-up over the configuration before", "≥ 4×",
         speed_up >= 4.0, f"{speed_up:.2f}×"),
        ("a point where the policy must update (start transient), time over gain_tolerance 0's",
         "≤ 1.05 (no slower, within noise)", transient <= 1.05, f"{transient:.3f}"),
    ] + [
        (f"max \\|q − q_before\\| over every step, scenarios/{name}.toml", f"≤ {bound:g} rad",
         dq <= bound, f"{dq:.2e} rad")
        for name, dq, bound in deviations
    ]  # fmt: skip

    def fmt(t):
        return f"{t * 1e6:.2f} µs" if t < 1e-3 else (f"{t * 1e3:.2f} ms" if t < 1 else f"{t:.2f} s")

    lines = [
        "# Benchmarks",
        "",
        "Generated by `bench/run.sh` (do not edit by hand). Medians; each ratio is the baseline's",
        "median over ours, both measured in the same run on the same matrices or scenario. Rust",
        "timings are criterion medians (`cargo bench`); Python timings are medians of repeated calls.",
        "",
        f"Machine: {machine()}." + (" **Quick mode: not a measurement.**" if args.quick else ""),
        "",
        "| what | ours | baseline | baseline time | ratio |",
        "|---|---|---|---|---|",
    ]
    for what, ours, base, base_t in rows:
        lines.append(f"| {what} | {fmt(ours)} | {base} | {fmt(base_t)} | {base_t / ours:.1f}× |")
    if scaling:
        lines += [
            "",
            "## Scaling of the native loop (both FMUs, motor mode, observer on)",
            "",
            "Loop time only (arm-master's own clock, after loading), median of 3; the last column shows",
            "where a longer communication step stops tracking (|q − π/6| at the end, goal reached at 2 s).",
            "",
            "| simulated time | step | design | steps | loop time | per step | × real time | final error |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for stop, h, design, wall, error in scaling:
            n = round(stop / h)
            cells = [f"{stop:g} s", f"{h * 1e3:g} ms", design, str(n), fmt(wall), fmt(wall / n)]
            cells += [f"{stop / wall:.0f}×", f"{error:.1e} rad"]
            lines.append("| " + " | ".join(cells) + " |")
    if tradeoff:
        lines += [
            "",
            "## Speed against accuracy (native loop, arm-master's default case)",
            "",
            "arm-master's built-in case: the FMUs' defaults (the estimate starts right, x_hat0 = 0), 3 s",
            "at 1 ms, motor mode; loop time only, median of 5. The first row is the configuration the",
            "defaults replaced (gains at every point, plain Dormand-Prince), the second the defaults;",
            "the deviation is the largest |q − q_first| over the run, every step recorded; the tracking",
            "error is the largest |q − q_ref|.",
            "",
            "| configuration | loop time | × real time | max deviation from the first row"
            " | max tracking error |",
            "|---|---|---|---|---|",
        ]
        for label, wall, deviation, tracking in tradeoff:
            cells = [
                label,
                fmt(wall),
                f"{loop_time / wall:.0f}×",
                f"{deviation:.1e} rad",
                f"{tracking:.2e} rad",
            ]
            lines.append("| " + " | ".join(cells) + " |")
    lines += sweep_lines
    lines += [
        "",
        "## Issue 22's bounds (this run)",
        "",
        "The configuration before: `gain_tolerance` = 0 (both gains at every point) and `integrator` = 1",
        "(plain Dormand-Prince at rel_tol 1e-9), set explicitly on today's FMUs, which then reproduce",
        "the earlier results bit for bit.",
        "",
    ]
    lines += bounds_table(bounds)
    lines += ["", "## Issue 23's bounds (this run)", ""]
    lines += bounds_table(sweep_bounds)
    bounds += sweep_bounds
    lines += tune_section_lines(tune_lines, tune_bounds)
    bounds += tune_bounds
    # Shares of the step of the configuration before (both gains at every point, plain
    # Dormand-Prince), where every part below runs at every point.
    budget = in_process_before / 3000
    controller_update = criterion_median("controller gain update (warm, motor mode, sampled)")
    observer_update = criterion_median("observer gain update (warm, positions only, sampled)")
    warm_motor = criterion_median("DARE 1 ms warm solve (motor)")
    parts = [
        ("ArmPlant doStep, integrator 1 (Dormand-Prince)", plant_step_dp5),
        ("SdreController doStep with its outputs (both gain updates)", ctrl_step),
        ("&nbsp;&nbsp;of which the controller gain update", controller_update),
        ("&nbsp;&nbsp;&nbsp;&nbsp;of which its warm Riccati solve", warm_motor),
        ("&nbsp;&nbsp;of which the observer gain update", observer_update),
        ("sum of the two FMUs' steps", plant_step_dp5 + ctrl_step),
        ("measured: the in-process loop of the configuration before, per step", budget),
        ("ArmPlant doStep, the split integrator (the default)", plant_step),
        ("measured: the defaults' in-process loop, per step", in_process / 3000),
    ]
    lines += [
        "",
        "## Where the time of a step goes (1 ms, motor mode, observer on, sampled design)",
        "",
        "Criterion medians of this run. Shares are of the step of the configuration before (both",
        "SDRE gains at every point, plain Dormand-Prince), where every part runs at every point: the",
        f"two updates take {fmt(controller_update + observer_update)} together. With the defaults the",
        "policy keeps most gains (docs/model.md 16) and the plant takes the split integrator (15).",
        "",
        "| part | time | share of the step before |",
        "|---|---|---|",
    ]
    lines += [f"| {what} | {fmt(t)} | {100 * t / budget:.0f} % |" for what, t in parts]
    lines += [
        "",
        f"ArmPlant, one 1 ms doStep in motor mode at rel_tol 1e-9 (the bench's 2 V sine command):"
        f" {fmt(plant_step)} with the split integrator, {fmt(plant_step_dp5)} with Dormand-Prince, the"
        f" time of {plant_step / rhs:.0f} and {plant_step_dp5 / rhs:.0f} evaluations of its right-hand"
        f" side ({fmt(rhs)} each, same run); the split evaluates it about 8 times, and its own work"
        " per call (the frozen fast mode, z at every stage) is the rest (docs/model.md 15).",
        "",
        "Notes:",
        "- Riccati problems: the arm's tracking-error SDC on the Table 5 set 4 quintic (torque and motor",
        "  mode, Table 5 weights); for the discrete ones its zero-order-hold pair at 1 ms with the",
        "  weights Q h, R h (docs/model.md 10). Cold solve and baselines: the problem at t = 1 s. Warm",
        "  solve: the mean per solve of the SDRE sequence every 1 ms from 1 s to 2 s (History::solve:",
        "  extrapolation from the last three solutions, chord steps with a kept factorization,",
        "  refactorizations and Newton fallbacks included).",
        "- The pure-Python SDRE update uses the sympy-derived model of tests/reference_model.py, a numpy",
        "  controllability rank test and scipy's CARE; the pure-Python loop integrates that model with RK4",
        "  (0.1 ms) and runs full-state SDRE every 1 ms.",
        "- In process: fmu-master's benchmark loads both FMUs from target/fmu as arm-master does and",
        "  times the 3000 steps through their FMI C API from fresh instances (loading and",
        "  initialization not timed). The native master's time includes starting the process and",
        "  loading both FMUs; it records every 1000th step (the scaling table records only the last).",
        "",
    ]
    args.out.write_text("\n".join(lines))
    print("\n".join(lines))
    failed = [what for what, _, ok, _ in bounds if not ok]
    if failed and not args.quick:
        sys.exit("bounds not held: " + "; ".join(failed))


if __name__ == "__main__":
    main()
