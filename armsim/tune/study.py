"""The tuning study (docs/model.md §17): Optuna's sampler asks for parameters, a trial runs its
tuning seeds as one batch on a warm Dask worker (armsim.sweep.cluster.run_batch, the sweep's own
task), its rows become the objective and the constraints' violations, and the study is kept in
an Optuna journal file, so that a finished trial survives a killed worker, Ctrl-C or a killed
client and `--resume` continues the study."""

from __future__ import annotations

import math
import signal
import threading
import time
import warnings
from dataclasses import dataclass, replace

import numpy as np

from armsim.progress import ProgressLine
from armsim.scenario import Scenario
from armsim.sweep.batches import IN_FLIGHT_PER_WORKER, ClusterUnavailable, Guard, Interrupted, failed_row
from armsim.sweep.cluster import run_batch
from armsim.tune.spec import TIMING, TuneSpec

# The values a single-objective study gives a trial that breaks a constraint: from INFEASIBLE,
# above every feasible objective, to 2 INFEASIBLE, rising with its total relative violation v as
# INFEASIBLE (1 + v/(1 + v)) (an infinite v at the top; at 1e12 a float resolves v to about 1e-12).
# CMA-ES ranks the values of a generation, so an infeasible trial ranks behind every feasible one
# and among the infeasible by how far they are.
INFEASIBLE = 1e12
# The value of a trial whose run failed or lost the arm on some seed: behind every infeasible one.
FAILED = 1e13
# The user attributes a scored trial keeps in the study.
ATTRS = ("objectives", "constraints", "violation", "message", "runs")


@dataclass(frozen=True)
class Score:
    """A trial's outcome over its seeds: each objective aggregated (`over_seeds`), each
    constrained figure's largest value, the total relative violation (0: feasible) and, where a
    run failed or lost the arm, why."""

    objectives: tuple[float, ...]
    constraints: dict[str, float]
    violation: float
    message: str
    runs: int

    @property
    def failed(self) -> bool:
        return bool(self.message)

    @property
    def feasible(self) -> bool:
        return not self.failed and self.violation == 0

    def values(self, spec: TuneSpec) -> list[float]:
        """The study's values: a single objective carries the penalties (INFEASIBLE, FAILED);
        two objectives carry the figures, and the violation goes to NSGA-II as a constraint."""
        if self.failed:
            return [FAILED] * len(spec.objectives)
        if len(spec.objectives) == 1 and self.violation > 0:
            share = 1.0 if math.isinf(self.violation) else self.violation / (1 + self.violation)
            return [INFEASIBLE * (1 + share)]
        return list(self.objectives)

    def attrs(self) -> dict:
        return {name: getattr(self, name) for name in ATTRS}


def violation(value: float, bound: float) -> float:
    """How far a figure is beyond its upper bound, relative to the bound (absolute at 0)."""
    excess = value - bound
    return max(0.0, excess / abs(bound) if bound != 0 else excess)


def score(spec: TuneSpec, rows: list[dict]) -> Score:
    """A trial's rows (one per tuning seed) as its Score."""
    bad = [r for r in rows if r["status"] != "ok"]
    nan = tuple(math.nan for _ in spec.objectives)
    if bad:
        first = min(bad, key=lambda r: r["seed"])
        why = f"seed {first['seed']}: {first['status']}: {first['message']}"
        return Score(nan, {}, math.inf, f"{len(bad)} of {len(rows)} runs not ok; {why}", len(rows))
    objectives = tuple(spec.aggregate([r[name] for r in rows]) for name in spec.objectives)
    # np.max: a NaN on any seed is the figure's value (Python's max would skip it by its place).
    constraints = {name: float(np.max([r[name] for r in rows])) for name in spec.constraints}
    undefined = [
        name
        for name, v in (*zip(spec.objectives, objectives, strict=True), *constraints.items())
        if math.isnan(v)
    ]
    if undefined:
        return Score(nan, {}, math.inf, f"{', '.join(undefined)} is NaN on these runs", len(rows))
    total = sum(violation(constraints[name], bound) for name, bound in spec.constraints.items())
    return Score(objectives, constraints, total, "", len(rows))


def variant(s: Scenario, params: dict[str, float]) -> Scenario:
    """The scenario with a trial's parameters: the controller's start values, and the quintic's
    t_final in the reference where searched."""
    controller = {**s.controller, **{k: v for k, v in params.items() if k != TIMING}}
    reference = {**s.reference, TIMING: params[TIMING]} if TIMING in params else s.reference
    return replace(s, controller=controller, reference=reference)


def sampler_of(spec: TuneSpec):
    """Optuna's sampler for the spec: CMA-ES (one objective; its mean at the scenario's own values),
    NSGA-II (two objectives, with the constraints), or plain random search (the comparison)."""
    import optuna

    if spec.sampler == "random":
        return optuna.samplers.RandomSampler(seed=spec.sampler_seed)
    if spec.sampler == "nsga2":
        population = max(8, min(50, spec.trials // 5))
        return optuna.samplers.NSGAIISampler(population_size=population, seed=spec.sampler_seed)
    # Optuna imports cmaes at the first CMA-ES trial (about 1.3 s here): now, before the first
    # submission, as part of the start rather than of the first trials' time.
    import cmaes  # noqa: F401

    with warnings.catch_warnings():
        # x0 is deprecated from Optuna 4.9 for removal in 6.0 (requirements.txt pins 5.1): it is
        # how the "CMA-ES's mean at the scenario's own weights" is said to Optuna today.
        warnings.filterwarnings("ignore", message=".*x0.*", category=FutureWarning)
        return optuna.samplers.CmaEsSampler(x0=spec.own(), seed=spec.sampler_seed)


def distributions(spec: TuneSpec) -> dict:
    import optuna

    return {d.name: optuna.distributions.FloatDistribution(d.low, d.high, log=d.log) for d in spec.space}


def counted(trial) -> bool:
    """Whether a trial counts towards the budget: scored (not interrupted, not left running)."""
    return trial.state.name == "COMPLETE"


def feasible(trial) -> bool:
    """Whether a trial is scored, its runs all ok and within every constraint."""
    return counted(trial) and trial.user_attrs["violation"] == 0 and not trial.user_attrs["message"]


def scored_in_order(study) -> list:
    """The scored trials in the order they were scored."""
    return sorted(
        (t for t in study.get_trials(deepcopy=False) if counted(t)), key=lambda t: t.datetime_complete
    )


def best(study, spec: TuneSpec):
    """The best feasible trial of a single-objective study (lowest objective), else None."""
    trials = [t for t in study.get_trials(deepcopy=False) if feasible(t)]
    return min(trials, key=lambda t: t.user_attrs["objectives"][0], default=None)


def least_violating(study):
    """The scored trial nearest to feasible (smallest total violation; runs that failed last)."""
    scored = [t for t in study.get_trials(deepcopy=False) if counted(t)]
    return min(scored, key=lambda t: (bool(t.user_attrs["message"]), t.user_attrs["violation"]), default=None)


def give_up_unfinished(study):
    """Marks the trials left running (by a killed client, or cancelled at Ctrl-C) as failed: they
    are not counted, and the study asks anew."""
    import optuna

    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        study.tell(t.number, state=optuna.trial.TrialState.FAIL)


def run_study(
    study, s: Scenario, spec: TuneSpec, client, keys: dict[str, str], commit, progress: bool = True
) -> dict:
    """Runs trials on the client's cluster until the study holds `spec.trials` scored ones, a
    bounded number in flight (a worker never waits for the client); `commit()` writes the study's
    file after each trial is told. SIGINT cancels the trials in flight (marked failed, not
    counted) and raises Interrupted after the last scored trial. Returns the trials and runs done
    now, their wall time and rates."""
    from dask.distributed import as_completed

    dists = distributions(spec)
    done = sum(counted(t) for t in study.get_trials(deepcopy=False))
    tasks: dict = {}  # future -> Optuna trial
    queue = as_completed()
    line, text = ProgressLine(), ""
    guard = Guard()
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, guard.handler) if main_thread else None
    started, trials_now, runs_now = time.monotonic(), 0, 0
    # The progress line's best: the study's so far (a resumed one's too), then each trial's.
    found = best(study, spec) if len(spec.objectives) == 1 else None
    best_value = found.user_attrs["objectives"][0] if found else math.inf
    n_feasible = sum(feasible(t) for t in study.get_trials(deepcopy=False))
    best_text = "none feasible yet" if found is None else f"best {spec.objectives[0]} {best_value:.4g}"

    def submit():
        # The first trial (the scenario's own values) alone until it is told: CMA-ES learns its
        # search space from the trials told, so the others are its draws around x0, not the
        # independent sampler's random ones.
        workers = max(1, sum(client.nthreads().values()))
        while len(tasks) < IN_FLIGHT_PER_WORKER * workers and done + len(tasks) < spec.trials:
            if done == 0 and tasks:
                break
            trial = study.ask(dists)
            trial_scenario = variant(s, trial.params)
            future = client.submit(run_batch, trial_scenario, list(spec.seeds), spec.noise, keys, pure=False)
            tasks[future] = trial
            queue.add(future)

    try:
        submit()
        while tasks:
            future = next(queue)
            rows = _rows_of(future, spec.seeds)  # ClusterUnavailable: the trial stays in tasks
            trial = tasks.pop(future)
            result = score(spec, rows)
            with guard:  # a trial is told whole, or not at all
                for name, value in result.attrs().items():
                    trial.set_user_attr(name, value)
                if len(spec.objectives) == 2:
                    trial.set_constraint("limits", result.violation if not result.failed else 1e300)
                study.tell(trial, result.values(spec))
                commit()
                done, trials_now, runs_now = done + 1, trials_now + 1, runs_now + len(rows)
            submit()
            if result.feasible:
                n_feasible += 1
                if len(spec.objectives) == 1 and result.objectives[0] < best_value:
                    best_value = result.objectives[0]
                    best_text = f"best {spec.objectives[0]} {best_value:.4g} (trial {trial.number})"
                elif len(spec.objectives) == 2:
                    best_text = f"{n_feasible} feasible"
            if progress:
                rate = trials_now / (time.monotonic() - started)
                text = f"  {done}/{spec.trials} trials, {best_text}, {rate:.2f} trials/s"
                line.show(done / spec.trials, text)
    except (KeyboardInterrupt, ClusterUnavailable) as e:
        client.cancel(list(tasks))
        lost = isinstance(e, ClusterUnavailable)
        why = f"the cluster failed before its runs finished: {e}" if lost else "interrupted (Ctrl-C)"
        for trial in tasks.values():
            trial.set_user_attr("message", why)
        give_up_unfinished(study)
        commit()
        if lost:
            raise
        raise Interrupted(f"{done} of {spec.trials} trials done") from None
    finally:
        if main_thread:
            signal.signal(signal.SIGINT, previous)
    elapsed = time.monotonic() - started
    if progress and trials_now:
        line.finish(text)
    return {
        "trials": trials_now,
        "runs": runs_now,
        "wall_time": elapsed,
        "runs_per_s": runs_now / elapsed if elapsed > 0 and runs_now else math.nan,
    }


def _rows_of(future, seeds) -> list[dict]:
    """A batch's rows. A task the scheduler gave up because its workers died while running it
    (KilledWorker: a run that crashes its process) is its runs' own failure: failed rows with
    Dask's error. Any other error is the cluster's (a lost scheduler, a cancelled task), not the
    trial's: ClusterUnavailable."""
    from distributed import KilledWorker

    try:
        return future.result()["rows"]
    except KilledWorker as e:
        return [failed_row(seed, e) for seed in seeds]
    except Exception as e:  # noqa: BLE001 - Dask's and the connection's errors, all of them
        raise ClusterUnavailable(f"{type(e).__name__}: {e}") from e


def evaluate(client, keys, s: Scenario, spec: TuneSpec, configs: dict[str, dict], seeds) -> dict[str, list]:
    """Each configuration (label -> parameters) on `seeds`, in batches of a few seeds on the
    cluster: the rows by label, ordered by seed."""
    seeds = list(seeds)
    chunk = max(1, math.ceil(len(seeds) / (2 * max(1, sum(client.nthreads().values())))))
    futures = {}
    for label, params in configs.items():
        for i in range(0, len(seeds), chunk):
            batch = seeds[i : i + chunk]
            task = client.submit(run_batch, variant(s, params), batch, spec.noise, keys, pure=False)
            futures[task] = (label, batch)
    out: dict[str, list] = {label: [] for label in configs}
    for future, (label, batch) in futures.items():
        out[label].extend(_rows_of(future, batch))
    return {label: sorted(rows, key=lambda r: r["seed"]) for label, rows in out.items()}


def objective_series(trials: list) -> np.ndarray:
    """The best feasible objective after each of the scored `trials` (NaN before the first
    feasible one): the convergence plot's curve."""
    best_so_far, out = math.inf, []
    for t in trials:
        if feasible(t):
            best_so_far = min(best_so_far, t.user_attrs["objectives"][0])
        out.append(best_so_far if math.isfinite(best_so_far) else math.nan)
    return np.array(out)
