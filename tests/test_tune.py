"""`armsim tune` (docs/model.md §17): the [tune] table's checks, the trials' scores, Bryson's
rule, the new figures of merit against the motors' energy balance, and small studies on a local
Dask cluster: the first trial is the scenario's own, the tuned table is what the study found and
loads with --controller, Ctrl-C and --resume lose no trial, two objectives give a Pareto front."""

from __future__ import annotations

import math
import re
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
from support import ROOT, armsim

from armsim import run as run_module
from armsim.masters import loop_files
from armsim.paths import CONTROLLER
from armsim.scenario import ScenarioError, load
from armsim.tune import spec as spec_module
from armsim.tune import study as study_module

EXAMPLE = ROOT / "scenarios" / "tune-default.toml"
# The example's tables before [tune]: the tests write their own [tune] after them.
BASE = EXAMPLE.read_text().split("\n[tune]\n")[0] + "\n"
SMALL_TUNE = """
[tune]
objective = "max_tracking_error"
seeds = 2
held_out = 2
noise = true
trials = {trials}

[tune.space]
Q = [1e-2, 1e6]
R = [1e-4, 1e2]
Q_obs = [1e-2, 1e8]

[tune.constraints]
peak_i = 1.4544
"""


def scenario_file(
    tmp_path: Path, tune: str, base: str = BASE, stop_time: float = 0.3, name: str = "tune-case"
) -> Path:
    """A scenario of the example's loop, `stop_time` long (the observer's start transient, which
    the max tracking error is about, is over by 0.1 s), with the given [tune] tables."""
    path = tmp_path / f"{name}.toml"
    path.write_text(base.replace("stop_time = 3.0", f"stop_time = {stop_time}") + tune)
    return path


def read_case(tmp_path: Path, tune: str, **kw):
    s = load(scenario_file(tmp_path, tune, **kw))
    return s, spec_module.read(s, CONTROLLER)


def study_of(journal: Path):
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    storage = JournalStorage(JournalFileBackend(str(journal)))
    return optuna.load_study(study_name="armsim-tune", storage=storage)


# --- the [tune] table ---

BAD = [
    ('objective = "max_trackng_error"', "[tune] objective", "did you mean 'max_tracking_error'"),
    ('objective = "saturated_fraction"\n[tune.space]\nR = [1e-3, 1]', None, None),  # motor mode: fine
    ('objective = "set_point_settling_time"', "[tune] objective", "fixed point"),
    (
        'objective = "late_tracking_error"\n[merit]\nlate_from = 4.0',
        "[tune] objective",
        "after the run's end",
    ),
    ('objective = "max_tracking_error"\nover_seeds = "p150"', "[tune] over_seeds", "a quantile"),
    ('objective = "max_tracking_error"\nover_seeds = "q90"', "[tune] over_seeds", "a quantile"),
    ('objective = "max_tracking_error"\nheld_out_first_seed = 3', "[tune] held_out_first_seed", "overlap"),
    ('objective = "max_tracking_error"\nseedz = 3', "[tune] seedz", "did you mean 'seeds'"),
    ('objective = "max_tracking_error"\nsampler = "nsga2"', "[tune] sampler", "two objectives"),
    ('objectives = ["max_tracking_error", "max_tracking_error"]', "[tune] objectives", "two different"),
    ('objective = "max_tracking_error"\n[tune.space]\nQx = [1, 2]', "[tune] space Qx", "no parameter 'Qx'"),
    ('objective = "max_tracking_error"\n[tune.space]\nR = [0, 1]', "[tune] space R", "must be > 0"),
    ('objective = "max_tracking_error"\n[tune.space]\nR = [-1, 1]', "[tune] space R", "must be > 0"),
    ('objective = "max_tracking_error"\n[tune.space]\nR = [1, 0.5]', "[tune] space R", "low < high"),
    (
        'objective = "max_tracking_error"\n[tune.space]\nR = [1, 2]',
        "[tune] space R",
        "own R[1] = 0.05 is outside",
    ),
    (
        'objective = "max_tracking_error"\n[tune.space]\nuse_observer = [1, 2]',
        "[tune] space use_observer",
        "real",
    ),
    (
        'objective = "max_tracking_error"\n[tune.space]\nt_start = [0.1, 1]',
        "[tune] space t_start",
        "set by the runner",
    ),
    (
        'objective = "max_tracking_error"\n[tune.space]\nt_final = [1, 5]',
        "[tune] space t_final",
        "within the run",
    ),
    (
        'objective = "max_tracking_error"\n[tune.space]\n"R_obs[2]" = [1e-9, 1]',
        "[tune] space R_obs[2]",
        "unmeasured",
    ),
    ('objective = "max_tracking_error"\n[tune.space]\n"Q[7]" = [1, 2]', "[tune] space Q[7]", "Q[1] to Q[6]"),
    (
        'objective = "max_tracking_error"\n[tune.constraints]\npeak_I = 1.5',
        "[tune] constraints peak_I",
        "peak_i",
    ),
    (
        'objective = "max_tracking_error"\n[tune.constraints]\npeak_i = "1.5"',
        "[tune] constraints peak_i",
        "finite",
    ),
    ('objective = "energy"', "[tune] objective", "did you mean 'electrical_energy'"),
    (
        'objective = "max_tracking_error"\n[tune.space]\n"t_final[1]" = [1, 2.5]',
        "[tune] space t_final[1]",
        "one number",
    ),
    (
        'objective = "max_tracking_error"\n[tune.space]\nR = [1e-3, 1]\n"R[2]" = [1e-2, 1]',
        "[tune] space R[2]",
        "twice",
    ),
]


@pytest.mark.parametrize(("table", "where", "why"), BAD)
def test_a_bad_tune_table_names_its_key(tmp_path, table, where, why):
    if "[tune.space]" not in table:
        table += "\n[tune.space]\nQ = [1e-2, 1e6]"
    tune = "\n[tune]\n" + table + "\n"
    if where is None:
        read_case(tmp_path, tune)
        return
    with pytest.raises(ScenarioError) as e:
        read_case(tmp_path, tune, stop_time=3.0)
    assert where in str(e.value) and why in str(e.value), str(e.value)


def test_a_space_the_scenario_fixes_for_its_mode_is_refused(tmp_path):
    """The observer's weights without the observer, the quintic's end with a fixed point, a
    motor's constant in torque mode, the current limit's peak with the limit off."""
    tune = '\n[tune]\nobjective = "max_tracking_error"\n[tune.space]\nQ_obs = [1e-2, 1e8]\n'
    without = BASE.replace("use_observer = true", "use_observer = false").replace(
        'panels = ["angles", "speeds", "tracking_error", "estimation"]', 'panels = ["angles"]'
    )
    with pytest.raises(ScenarioError, match=r"\[tune\] space Q_obs: the scenario runs without the observer"):
        read_case(tmp_path, tune, base=without)
    quintic = '[reference]\nkind = "quintic"\nq_goal = ["pi/6", "pi/6", "pi/6"]\nt_final = 2.0\n'
    assert quintic in BASE
    fixed = BASE.replace(quintic, '[reference]\nkind = "fixed_point"\ngoal = [0.5, 0.5, 0.5]\n')
    tune = '\n[tune]\nobjective = "max_tracking_error"\n[tune.space]\nt_final = [0.5, 0.9]\n'
    with pytest.raises(ScenarioError, match=r"\[tune\] space t_final: a fixed point has no quintic"):
        read_case(tmp_path, tune, base=fixed)
    tune = '\n[tune]\nobjective = "max_tracking_error"\n[tune.space]\nR_a = [1, 10]\n'
    with pytest.raises(ScenarioError, match=r"\[tune\] space R_a: in torque mode .* R_a does nothing"):
        read_case(tmp_path, tune, base=BASE.replace('mode = "motor"', 'mode = "torque"'))
    tune = '\n[tune]\nobjective = "max_tracking_error"\n[tune.space]\ni_peak = [1, 2]\n'
    unlimited = BASE.replace("use_observer = true", "use_observer = true\nlimit_current = false")
    with pytest.raises(ScenarioError, match=r"\[tune\] space i_peak: the scenario turns limit_current off"):
        read_case(tmp_path, tune, base=unlimited)


def test_armsim_tune_and_check_exit_2_on_a_bad_table_before_any_run(tmp_path):
    path = scenario_file(tmp_path, '\n[tune]\nobjective = "max_tracking_error"\n[tune.space]\nR = [0, 1]\n')
    started = time.monotonic()
    p = armsim("tune", path, "--out", tmp_path / "t.toml")
    assert p.returncode == 2 and "[tune] space R" in p.stderr and "must be > 0" in p.stderr, p.stderr
    assert time.monotonic() - started < 30 and not (tmp_path / "t.optuna.log").exists()
    p = armsim("check", path)
    assert p.returncode == 2 and "[tune] space R" in p.stderr, p.stderr
    assert armsim("check", EXAMPLE).returncode == 0


def test_the_format_documentation_lists_every_tune_key():
    doc = (ROOT / "scenarios" / "README.md").read_text().split("## `[tune]`")[1].split("\n## ")[0]
    for key in spec_module.KEYS:
        name = f"[tune.{key}]" if key in ("space", "constraints") else key
        assert f"| `{name}` |" in doc, key


def test_the_example_searches_every_weight_and_rObs_only_where_measured():
    s = load(EXAMPLE)
    spec = spec_module.read(s, CONTROLLER)
    names = [d.name for d in spec.space]
    assert names[:9] == [*(f"Q[{k}]" for k in range(1, 7)), *(f"R[{k}]" for k in range(1, 4))]
    assert [n for n in names if n.startswith("R_obs")] == ["R_obs[1]", "R_obs[3]", "R_obs[5]"]
    assert spec.own()["Q[1]"] == 2000 and spec.own()["Q_obs[2]"] == 1e5  # the scenario's, the FMU's
    assert spec.seeds == tuple(range(1, 9)) and spec.held_out == tuple(range(9, 29)) and spec.noise


# --- a trial's score ---


def rows(*values, status="ok"):
    return [
        {
            "seed": k,
            "status": status,
            "message": "" if status == "ok" else "why",
            "max_tracking_error": v,
            "peak_i": p,
        }
        for k, (v, p) in enumerate(values, 1)
    ]


def test_scores_aggregate_the_seeds_and_rank_feasible_infeasible_failed(tmp_path):
    _, spec = read_case(tmp_path, SMALL_TUNE.format(trials=4))
    ok = study_module.score(spec, rows((1e-3, 1.40), (3e-3, 1.45)))
    assert ok.feasible and ok.objectives == (3e-3,) and ok.values(spec) == [3e-3]
    over = study_module.score(spec, rows((1e-4, 1.40), (2e-4, 1.60)))
    assert not over.feasible and over.violation == pytest.approx((1.60 - 1.4544) / 1.4544)
    failed = study_module.score(spec, [*rows((1e-4, 1.4)), *rows((1, 1), status="diverged")])
    assert failed.failed and "1 of 2 runs not ok" in failed.message
    assert ok.values(spec)[0] < over.values(spec)[0] < failed.values(spec)[0]
    # The infeasible rank by violation, however small or large, and stay before the failed.
    slight, slighter = (study_module.score(spec, rows((1e-4, 1.4544 * (1 + v)))) for v in (5e-5, 1e-5))
    endless = study_module.score(spec, rows((1e-4, math.inf)))
    assert slighter.values(spec) < slight.values(spec) < over.values(spec) < endless.values(spec)
    assert endless.values(spec) < failed.values(spec) and not endless.feasible
    # A NaN figure on any seed, wherever it is, is no value (Python's max would skip it).
    for values in (((1e-4, math.nan), (1e-4, 1.0)), ((1e-4, 1.0), (1e-4, math.nan))):
        assert "peak_i is NaN" in study_module.score(spec, rows(*values)).message
    values = [1.0, 2.0, 3.0, 4.0, 10.0]
    for over_seeds, expected in (("max", 10.0), ("mean", 4.0), ("p50", 3.0), ("p100", 10.0), ("p0", 1.0)):
        assert (
            spec_module.TuneSpec(**{**spec.__dict__, "over_seeds": over_seeds}).aggregate(values) == expected
        )


def test_brysons_rule_uses_the_quintics_excursion_and_peak_speed():
    s = load(EXAMPLE)
    weights, how = spec_module.bryson(s, CONTROLLER)
    # The quintic from rest to rest, sampled: its peak speed, independently of the 15/8 rule.
    t = np.linspace(0, 1, 100001)
    excursion, duration = math.pi / 6, 2.0
    peak = (excursion / duration * (30 * t**2 - 60 * t**3 + 30 * t**4)).max()
    assert weights["Q[1]"] == pytest.approx(1 / excursion**2, rel=1e-12)
    assert weights["Q[2]"] == pytest.approx(1 / peak**2, rel=1e-8)
    assert weights["R[3]"] == pytest.approx(1 / 2.3**2) and "tau_peak" in how


def test_a_searched_t_final_goes_to_the_reference_of_the_table_and_back(tmp_path):
    from armsim.tune import report

    tune = SMALL_TUNE.format(trials=2).replace("Q_obs = [1e-2, 1e8]", "t_final = [1.5, 2.5]")
    path = scenario_file(tmp_path, tune, stop_time=3.0)
    s, spec = read_case(tmp_path, tune, stop_time=3.0)
    params = {**spec.own(), "t_final": 2.25, "R[2]": 0.125}
    table = tmp_path / "t.toml"
    table.write_text(report.table_text(s, spec, params, CONTROLLER, "a test"))
    tuned = load(path, controller_file=table)
    assert tuned.reference["t_final"] == 2.25 and tuned.controller["R[2]"] == 0.125
    assert tuned.controller["Q[1]"] == 2000 and s.reference["t_final"] == 2.0
    assert study_module.variant(s, params).reference["t_final"] == 2.25


def test_the_table_carries_the_model_a_controller_table_told(tmp_path):
    """Tuned with --controller FILE (identify's model, say), the tuned table holds that model
    too: --controller takes one table."""
    from armsim.tune import report

    path = scenario_file(tmp_path, SMALL_TUNE.format(trials=2))
    model = tmp_path / "model.toml"
    model.write_text("[controller]\nm = [0.3, 0.28, 0.25]\n")
    s = load(path, controller_file=model)
    spec = spec_module.read(s, CONTROLLER)
    table = tmp_path / "t.toml"
    table.write_text(report.table_text(s, spec, {**spec.own(), "R[1]": 0.5}, CONTROLLER, "test", ("m",)))
    tuned = load(path, controller_file=table)
    assert [tuned.controller[f"m[{k}]"] for k in (1, 2, 3)] == [0.3, 0.28, 0.25]
    assert tuned.controller["R[1]"] == 0.5


def test_the_study_file_has_one_writer_and_an_empty_one_is_no_study(tmp_path):
    from armsim.tune.cli import identity_of, open_study
    from armsim.tune.journal import TrialJournal

    s, spec = read_case(tmp_path, SMALL_TUNE.format(trials=2))
    journal = tmp_path / "t.optuna.log"
    journal.touch()  # a start cut short before its first write
    study, commit = open_study(spec, journal, {"scenario": "x"}, resume=False)
    with pytest.raises(ValueError, match="another armsim tune is running this study"):
        TrialJournal(journal)
    (first,) = study.trials  # the scenario's own values, waiting to be asked first
    assert first.state.name == "WAITING" and first.system_attrs["fixed_params"] == spec.own()
    assert identity_of(s, spec, "fmpy", loop_files(s, "fmpy"))["options"]["seeds"] == [1, 2]


# --- the figures of merit tuning adds ---


def test_the_electrical_energy_closes_the_motors_energy_balance(tmp_path):
    """∫ V·i dt = ∫ R_a i² dt + ∫ K_g N q̇ i dt + ½ L_a (i(T)² − i(0)²) (docs/model.md §3),
    from the recorded signals of a default run; the RMS and late errors from the trace."""
    s = load(ROOT / "scenarios" / "default.toml")
    r, m, _ = run_module.run(s, tmp_path, progress=False)
    t = r["time"]
    joint = lambda name: np.stack([r[f"{name}[{k}]"] for k in (1, 2, 3)], axis=1)  # noqa: E731
    i, qd = joint("i"), joint("qd")
    R_a, L_a, K_g, N = 8.33, 6.17e-3, 3.95e-2, 40.0  # docs/model.md §4
    balance = (
        np.trapezoid((R_a * i**2 + K_g * N * qd * i).sum(axis=1), t)
        + 0.5 * L_a * (i[-1] ** 2 - i[0] ** 2).sum()
    )
    assert m.electrical_energy == pytest.approx(balance, rel=5e-3)
    assert m.electrical_energy > 1.0
    track = run_module.tracking_error(r)
    assert m.rms_tracking_error == pytest.approx(np.sqrt(np.mean(track**2)), rel=2e-2)
    assert m.late_tracking_error == track[t >= 0.5].max() < m.max_tracking_error


# --- studies on a local cluster ---


def test_a_study_starts_from_the_own_weights_writes_what_it_found_and_resumes(tmp_path):
    path = scenario_file(tmp_path, SMALL_TUNE.format(trials=10))
    out = tmp_path / "tuned.toml"
    p = armsim("tune", path, "--out", out, "--workers", 2)
    assert p.returncode == 0, p.stdout + p.stderr
    for written in (
        out,
        out.with_suffix(".md"),
        tmp_path / "tuned-convergence.png",
        tmp_path / "tuned.optuna.log",
    ):
        assert written.exists(), written
    study = study_of(tmp_path / "tuned.optuna.log")
    trials = [t for t in study.trials if t.state.name == "COMPLETE"]
    s, spec = read_case(tmp_path, SMALL_TUNE.format(trials=10))
    assert len(trials) == 10 and trials[0].params == spec.own() and trials[0].user_attrs["role"] == "own"
    feasible = [t for t in trials if t.user_attrs["violation"] == 0 and not t.user_attrs["message"]]
    found = min(feasible, key=lambda t: t.user_attrs["objectives"][0])
    assert found.user_attrs["objectives"][0] <= trials[0].user_attrs["objectives"][0]
    # The table is the trial found, and loads with --controller over the scenario.
    tuned = load(path, controller_file=out)
    for name, value in found.params.items():
        assert tuned.controller[name] == value, name
    table = tomllib.loads(out.read_text())["controller"]
    assert len(table["Q"]) == 6 and "R_obs" not in table
    # The report's tuned row on the tuning seeds is the trial's objective, re-run on the cluster.
    report = out.with_suffix(".md").read_text()
    assert f"| tuned | {found.user_attrs['objectives'][0]:.4g} |" in report, report
    assert "Bryson's rule" in report and "held-out" in report
    # Without --resume the study is not overwritten; with other settings it is not resumed.
    p = armsim("tune", path, "--out", out)
    assert p.returncode == 2 and "--resume continues it" in p.stderr
    other = scenario_file(
        tmp_path, SMALL_TUNE.format(trials=10).replace("seeds = 2", "seeds = 3"), name="other"
    )
    p = armsim("tune", other, "--out", out, "--resume")
    assert p.returncode == 2 and "--seeds: [1, 2] then, [1, 2, 3] now" in p.stderr, p.stderr
    # A larger budget in the file itself resumes (the budget is not part of the study's identity).
    path.write_text(path.read_text().replace("trials = 10", "trials = 12"))
    p = armsim("tune", path, "--out", out, "--resume")
    assert p.returncode == 0 and "12 trials" in p.stdout, p.stdout + p.stderr
    p = armsim("tune", path, "--out", out, "--resume", "--trials", 14)
    assert p.returncode == 0, p.stdout + p.stderr
    again = [t for t in study_of(tmp_path / "tuned.optuna.log").trials if t.state.name == "COMPLETE"]
    assert len(again) == 14 and [t.params for t in again[:10]] == [t.params for t in trials]


def test_ctrl_c_keeps_every_scored_trial_and_resume_finishes_the_budget(tmp_path):
    path = scenario_file(tmp_path, SMALL_TUNE.format(trials=30))
    out, journal = tmp_path / "tuned.toml", tmp_path / "tuned.optuna.log"
    command = [sys.executable, "-m", "armsim", "tune", str(path), "--out", str(out)]
    process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (
        journal.exists() and journal.read_text().count('"state":1') >= 4
    ):
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stdout + stderr
    assert "resume with" in stderr and not out.exists()
    before = study_of(journal).trials
    scored = [t for t in before if t.state.name == "COMPLETE"]
    assert 4 <= len(scored) < 30 and not [t for t in before if t.state.name == "RUNNING"]
    resume = re.search(r"resume with \(in .*\): (.*)", stderr).group(1)
    p = subprocess.run(resume, shell=True, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    after = [t for t in study_of(journal).trials if t.state.name == "COMPLETE"]
    assert len(after) == 30 and [t.params for t in after[: len(scored)]] == [t.params for t in scored]


def test_a_trial_that_kills_its_worker_is_infeasible_with_its_message(tmp_path, monkeypatch):
    from armsim.sweep import cluster

    path = scenario_file(tmp_path, SMALL_TUNE.format(trials=2))
    monkeypatch.setenv(cluster.CRASH_SEED, "2")  # a tuning seed: every trial's batch dies
    p = armsim("tune", path, "--out", tmp_path / "t.toml", "--workers", 1)
    assert p.returncode == 1, p.stdout + p.stderr
    assert "no trial met the constraints" in p.stderr and "KilledWorker" in p.stderr, p.stderr
    assert not (tmp_path / "t.toml").exists()


def test_a_study_where_no_trial_meets_the_constraints_reports_the_least_violating(tmp_path):
    path = scenario_file(tmp_path, SMALL_TUNE.format(trials=3).replace("peak_i = 1.4544", "peak_i = 0.5"))
    p = armsim("tune", path, "--out", tmp_path / "t.toml")
    assert p.returncode == 1 and "no trial met the constraints in 3 trials" in p.stderr, p.stderr
    found = re.search(
        r"the least violating: trial \d+: total relative violation ([\d.]+) \(peak_i ([\d.]+)\)", p.stderr
    )
    assert found, p.stderr
    violation, peak = map(float, found.groups())
    assert violation == pytest.approx((peak - 0.5) / 0.5, abs=1e-2) and violation > 0  # printed to 3 digits
    assert not (tmp_path / "t.toml").exists()


def test_two_objectives_give_the_pareto_front_of_the_feasible_trials(tmp_path):
    tune = SMALL_TUNE.format(trials=16).replace(
        'objective = "max_tracking_error"', 'objectives = ["max_tracking_error", "electrical_energy"]'
    )
    path = scenario_file(tmp_path, tune)
    out = tmp_path / "front.toml"
    p = armsim("tune", path, "--out", out)
    assert p.returncode == 0, p.stdout + p.stderr
    assert (tmp_path / "front-pareto.png").exists() and out.exists()
    trials = [t for t in study_of(tmp_path / "front.optuna.log").trials if t.state.name == "COMPLETE"]
    feasible = [t for t in trials if t.user_attrs["violation"] == 0 and not t.user_attrs["message"]]
    # The front, independently: the feasible trials no other feasible trial dominates.
    points = [tuple(t.user_attrs["objectives"]) for t in feasible]
    dominated = lambda a: any(b != a and all(x <= y for x, y in zip(b, a, strict=True)) for b in points)  # noqa: E731
    front = sorted({p for p in points if not dominated(p)})
    tables = sorted(tmp_path.glob("front-front-*.toml"))
    assert len(tables) == len(front) >= 1
    s = load(path)
    by_params = {tuple(sorted(t.params.items())): tuple(t.user_attrs["objectives"]) for t in feasible}
    found = []
    for table in tables:
        merged = load(path, controller_file=table)
        params = {name: merged.controller[name] for name in trials[0].params}
        found.append(by_params[tuple(sorted(params.items()))])
    assert sorted(found) == front and s.mode == "motor"
