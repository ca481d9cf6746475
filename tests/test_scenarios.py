"""Scenario files, the runner CLI, Monte-Carlo sweeps on Dask and the comparison page (issue 6)."""

import csv
import json
import math
import os
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from support import CONTROLLER, PLANT, armsim, description

from armsim import scenario as sc
from armsim.paths import NATIVE_MASTER
from armsim.run import merit, nominal_constants, simulate
from armsim.sweep import run_one

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))
MINIMAL = 'format = 1\ntitle = "t"\n'


def write(tmp_path, text, name="case.toml"):
    path = tmp_path / name
    path.write_text(MINIMAL + text)
    return path


# --- the files and the format ---


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_every_scenario_file_loads(path):
    s = sc.load(path)
    assert s.title
    if s.plant_spec.is_default:  # the thesis's experiments, on the comparison page
        assert s.thesis["section"] and s.thesis["reports"], "the comparison page needs these"


def test_every_thesis_experiment_has_a_scenario():
    figures = " ".join(sc.load(p).thesis["figures"] for p in SCENARIOS)
    for wanted in ("17", "18-19", "21-24", "25-26", "27-28", "29-30", "34", "35", "36", "37-38"):
        assert f"Figure {wanted}" in figures or f"Figures {wanted}" in figures, wanted
    for wanted in ("39", "40", "41", "42", "43", "44", "46-47", "48-49", "50-51"):
        assert f"Figure {wanted}" in figures or f"Figures {wanted}" in figures, wanted
    names = {p.stem for p in SCENARIOS}
    assert {"default", "table4-fixed-point-r0.1", "table4-fixed-point-r1e-3"} <= names


def test_the_format_documentation_lists_every_field():
    doc = (ROOT / "scenarios" / "README.md").read_text()
    for table in (sc.TOP, *sc.TABLES.values()):
        for name in table:
            assert f"`{name}`" in doc, name


def test_fields_become_fmi_start_values():
    s = sc.load(ROOT / "scenarios" / "table7-control4.toml")
    assert s.controller["Q[2]"] == 1e3 and s.controller["R[3]"] == 0.5
    assert s.controller["measured[2]"] is False and s.controller["x_hat0[6]"] == 0.0
    assert s.reference["q_goal[1]"] == pytest.approx(math.radians(10))
    assert s.reference["reference_mode"] == 0 and s.step == 5e-5
    fixed = sc.load(ROOT / "scenarios" / "table4-fixed-point-r0.1.toml").reference
    assert fixed["reference_mode"] == 1 and fixed["q_ref_in[3]"] == pytest.approx(math.pi / 3)


def test_numbers_may_be_expressions_but_nothing_else():
    assert sc.number("pi/6") == math.pi / 6
    assert sc.number("10*deg") == pytest.approx(math.radians(10))
    assert sc.number("-2*pi/3 + 1e-3") == pytest.approx(-2 * math.pi / 3 + 1e-3)
    for bad in ("__import__('os')", "pi.real", "open", "1/0", "[1]", True):
        with pytest.raises(ValueError):
            sc.number(bad)


BAD = [
    ('colour = "red"\n', "top level colour: unknown field"),
    ("[sweep]\ndivergence = 1\n", "[sweep] divergence: moved to [merit] divergence"),
    ("[merit]\nbeyond_peak = 2\n", "[merit] beyond_peak: 2 is outside [0, 1]"),
    ('[simulation]\nmode = "servo"\n', "[simulation] mode: expected one of 'motor', 'torque'"),
    ('[simulation]\nstep = "fast"\n', "[simulation] step: 'fast' is not a number"),
    ("[controller]\nQx = 1\n", "[controller] Qx: SdreController has no parameter or input 'Qx'"),
    ("[controller]\nq = 1\n", "(did you mean 'Q'?)"),
    ("[controller]\nQ = [1, 2, 3]\n", "[controller] Q: expected 6 values (or one for all), got 3"),
    ("[controller]\nuse_observer = 1\n", "[controller] use_observer: expected true or false, got 1"),
    ("[controller]\nelbow = 1.5\n", "[controller] elbow: set by the runner; use [reference]"),
    ("[controller]\noutput_mode = 1\n", "[controller] output_mode: set by the runner; use [simulation] mode"),
    ("[controller]\nq_meas = 0\n", "[controller] q_meas: 'q_meas' is an input of SdreController"),
    ("[plant]\nmass = 1\n", "[plant] mass: ArmPlant has no parameter or input 'mass'"),
    ("[plant]\nuncertainty_seed = 1.5\n", "[plant] uncertainty_seed: expected an integer"),
    ('[reference]\nkind = "fixed_point"\n', "[reference] goal: missing (required for kind = 'fixed_point')"),
    ("[reference]\ngoal = [1, 2, 3]\n", "[reference] goal: not a field of kind = 'quintic'"),
    ("[reference]\nq_goal = [1, 2]\n", "[reference] q_goal: expected a list of 3 numbers"),
    ('[plot]\npanels = ["angles", "colour"]\n', "[plot] panels: expected a list of"),
    ("[sweep]\nruns = 0\n", "[sweep] runs: 0 is outside [1, inf]"),
    ("[sweep]\nuncertainty = -0.5\n", "[sweep] uncertainty: -0.5 is outside [0, 0.9]"),
    ("[sweep]\nnoise_q_std = -1\n", "[sweep] noise_q_std: -1 is outside [0, inf]"),
    ("[merit]\nsettle_bound = 0\n", "[merit] settle_bound: 0 is outside"),
    (
        "[simulation]\nstep = 0.3\nstop_time = 1.0\n",
        "[simulation]: stop_time (1) is not a whole number of steps (0.3)",
    ),
    ("[simulation]\nstep = -1e-3\n", "[simulation] step: -0.001 is outside"),
    ('[simulation]\nstep = "10**400"\n', "[simulation] step: '10**400' is not a number"),
    ('[simulation]\nstep = "9**9**9"\n', "[simulation] step: '9**9**9' is not a number"),
    ("[simulation]\nstop_time = nan\n", "[simulation] stop_time: nan is not a finite number"),
    ("[plant]\nq0 = inf\n", "[plant] q0: inf is not a finite number"),
    (
        "[controller]\nq_ref_in = 0\n",
        "[controller] q_ref_in: set by the runner; use [reference] kind = 'fixed_point'",
    ),
    (
        '[controller]\nuse_observer = false\n[plot]\npanels = ["estimation"]\n',
        "[plot] panels: 'estimation' needs the observer",
    ),
    (
        '[simulation]\nloop = "open"\n[plot]\npanels = ["tracking_error"]\n',
        "'tracking_error' needs a closed loop",
    ),
    ("[plot]\npanels = []\n", "[plot] panels: empty"),
    ("[reference]\nt_start = 3.0\n", "[reference] t_final: must be later than t_start (2 <= 3)"),
    (
        '[simulation]\nloop = "open"\n[controller]\nQ = 1\n',
        "[controller]: an open-loop scenario has no controller",
    ),
    ("simulation = 3\n", "[simulation]: expected a table"),
]


@pytest.mark.parametrize("text, message", BAD, ids=[m.split(":")[0] for _, m in BAD])
def test_a_wrong_field_names_the_file_and_the_field(tmp_path, text, message):
    path = write(tmp_path, text)
    with pytest.raises(sc.ScenarioError) as e:
        sc.load(path)
    assert str(e.value).startswith(f"{path}: ")
    assert message in str(e.value)


def test_missing_format_bad_toml_and_another_version(tmp_path):
    for text, message in (
        ('title = "t"\n', "top level format: missing (required)"),
        ("format = 1\ntitle = \n", "not valid TOML"),
        ('format = 2\ntitle = "t"\n', "this armsim reads format 1, the file says 2"),
    ):
        path = tmp_path / "case.toml"
        path.write_text(text)
        with pytest.raises(sc.ScenarioError, match=r"case\.toml: .*") as e:
            sc.load(path)
        assert message in str(e.value)
    with pytest.raises(sc.ScenarioError, match="no such scenario file"):
        sc.load(tmp_path / "absent.toml")
    with pytest.raises(sc.ScenarioError, match=f"{tmp_path}: cannot read it"):
        sc.load(tmp_path)
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(sc.ScenarioError, match="binary.toml: not valid TOML"):
        sc.load(binary)


def test_sweep_uncertainty_defaults_to_the_plant_table(tmp_path):
    s = sc.load(write(tmp_path, "[plant]\nuncertainty = 0.1\nuncertainty_mode = 1\n"))
    assert s.sweep.uncertainty == 0.1 and s.sweep.uncertainty_mode == "every_step"
    s = sc.load(
        write(tmp_path, '[plant]\nuncertainty = 0.1\n[sweep]\nuncertainty = 0.3\nuncertainty_mode = "once"\n')
    )
    assert s.sweep.uncertainty == 0.3 and s.sweep.uncertainty_mode == "once"


def test_check_reports_every_bad_file_and_run_checks_overrides(tmp_path):
    bad = [write(tmp_path, "[controller]\nQx = 1\n", "a.toml"), write(tmp_path, "colour = 1\n", "b.toml")]
    p = armsim("check", bad[0], "scenarios/default.toml", bad[1])
    assert p.returncode == 2
    assert "a.toml: [controller] Qx" in p.stderr and "b.toml: top level colour" in p.stderr
    assert "default.toml: ok" in p.stdout
    p = armsim("run", "scenarios/default.toml", "--step", "3e-4", "--stop-time", "1")
    assert p.returncode == 2 and "not a whole number of steps" in p.stderr
    p = armsim("sweep", "scenarios/open-loop.toml", "--runs", 2)
    assert p.returncode == 2 and "a sweep needs a closed loop" in p.stderr
    p = armsim("sweep", "scenarios/default.toml", "--workers", 0)
    assert p.returncode == 2 and "0 is not at least 1" in p.stderr


def test_the_cli_reports_a_wrong_field_and_exits_2(tmp_path):
    path = write(tmp_path, "[controller]\nQ = [1, 2]\n")
    p = armsim("run", path)
    assert p.returncode == 2
    assert f"error: {path}: [controller] Q: expected 6 values" in p.stderr


# --- running ---


def test_a_parameter_the_fmu_refuses_is_a_clear_error_in_both_loops(tmp_path):
    for loop in ("open", "closed"):
        path = write(tmp_path, f'[simulation]\nloop = "{loop}"\n[plant]\nm = [0.275, -1, 0.275]\n')
        p = armsim("run", path, "--quiet", "--out", tmp_path / loop)
        assert p.returncode == 1, (loop, p.stderr)
        assert "m[2] = -1 is outside its range" in p.stdout + p.stderr
        assert "the simulation failed" in p.stderr and "Traceback" not in p.stderr
        assert "illegal call" not in p.stdout + p.stderr, "no fmi2Terminate on an uninitialized instance"


def test_run_writes_every_output_plots_and_the_figures_of_merit(tmp_path):
    p = armsim("run", "scenarios/default.toml", "--out", tmp_path, "--stop-time", 2.5)
    assert p.returncode == 0, p.stderr
    assert "(100 %)" in p.stderr, "progress is shown"
    with (tmp_path / "default.csv").open() as f:
        rows = list(csv.reader(f))
    header = rows[0]
    for md, prefix in ((description(PLANT), ""), (description(CONTROLLER), "ctrl.")):
        outputs = [prefix + v.name for v in md.modelVariables if v.causality == "output"]
        assert set(outputs) <= set(header)
    assert len(rows) == 1 + 2501, "--stop-time overrides the scenario's 3 s"
    data = {name: np.array([float(r[j]) for r in rows[1:]]) for j, name in enumerate(header)}
    assert abs(data["q[1]"][-1] - math.pi / 6) < 1e-6
    assert np.abs(data["ctrl.V[2]"]).max() <= 12.0
    for png in ("default.png", "default-actuators.png"):
        blob = (tmp_path / png).read_bytes()
        assert blob[:8] == b"\x89PNG\r\n\x1a\n" and len(blob) > 20_000
    out = p.stdout
    for label in ("max tracking error", "final tracking error", "estimation error below the bound from"):
        assert label in out
    for label in ("peak |V|", "peak |i|", "peak |tau|", "gain fallbacks", "max Riccati residual"):
        assert label in out
    settle = float(out.split("estimation error below the bound from")[1].split()[0])
    assert 0.05 <= settle <= 0.25, "docs/model.md 8 and 12: about 0.08 s with the default weights"


def test_figures_of_merit_against_the_recorded_signals():
    s = sc.load(ROOT / "scenarios" / "actuators-mask3-all-joints.toml")
    r = simulate(s)
    m = merit(s, r, nominal_constants(s))
    volts = np.column_stack([r[f"V_applied[{k}]"] for k in (1, 2, 3)])
    current = np.column_stack([r[f"i[{k}]"] for k in (1, 2, 3)])
    assert m.peak_V == np.abs(volts).max() == 12.0
    assert m.peak_i == np.abs(current).max()
    assert 0 < m.saturated_fraction < 0.5
    # 6.6.3: every joint moved with the observer on both speeds overruns the 1.44 A peak current
    assert m.peak_i > 1.44
    one = sc.load(ROOT / "scenarios" / "actuators-mask3.toml")
    m_one = merit(one, simulate(one), nominal_constants(one))
    assert m_one.peak_i < 1.44, "one joint moved (6.69): within the limit"
    assert m_one.final_tracking_error < 1e-6 and m_one.set_point_settling_time < 1.0


@pytest.mark.parametrize("name", ["default", "table7-control6", "default-jacobi"])
def test_the_native_master_records_the_same_run_bit_for_bit(name):
    s = replace(sc.load(ROOT / "scenarios" / f"{name}.toml"), stop_time=0.5)
    native, python = simulate(s, backend="native"), simulate(s, backend="fmpy")
    assert list(native) == list(python), "the same variables, in the same order"
    for column in python:
        assert np.array_equal(native[column], python[column]), column
    assert np.abs(python["q[1]"]).max() > 1e-3, "the arm moves"


def test_open_loop_scenario_only_dissipates():
    s = sc.load(ROOT / "scenarios" / "open-loop.toml")
    m = merit(s, simulate(s), nominal_constants(s))
    assert m.max_energy_rise <= 1e-12
    assert m.energy_dissipated == pytest.approx(0.0284, abs=5e-4)
    assert math.isnan(m.max_tracking_error) and math.isnan(m.peak_V)


# --- sweeps ---


def blobs():
    return PLANT.read_bytes(), CONTROLLER.read_bytes()


def test_noise_in_a_sweep_run_is_seeded_by_the_run():
    s = sc.load(ROOT / "scenarios" / "default.toml")
    s = replace(s, stop_time=0.5, sweep=replace(s.sweep, noise_q_std=1e-4))
    rows = [run_one(s, seed, True, *blobs()) for seed in (5, 5, 6)]
    assert all(
        r["status"] == "ok" and r["noise_q_std"] == 1e-4 and r["noise_seed"] == r["seed"] for r in rows
    )
    assert (
        rows[0]["final_tracking_error"] == rows[1]["final_tracking_error"] != rows[2]["final_tracking_error"]
    )
    quiet = run_one(s, 5, False, *blobs())
    assert "noise_q_std" not in quiet and quiet["final_tracking_error"] != rows[0]["final_tracking_error"]


def test_a_failing_run_is_recorded_not_dropped():
    s = sc.load(ROOT / "scenarios" / "default.toml")
    row = run_one(s, 3, False, b"not a zip file", CONTROLLER.read_bytes())
    assert row["seed"] == 3 and row["status"] == "failed" and row["message"]


def test_a_diverging_run_is_recorded_as_diverged():
    # Table 5 weights in torque mode at a 1 ms hold: unstable (docs/model.md 7: needs < 0.116 ms).
    s = sc.load(ROOT / "scenarios" / "table5-set4.toml")
    s = replace(s, step=1e-3, stop_time=1.0, sweep=replace(s.sweep, uncertainty=0.0))
    for master in ([], [NATIVE_MASTER.read_bytes()]):
        row = run_one(s, 1, False, *blobs(), *master)
        assert row["status"] == "diverged", row
        assert "stopped" in row["message"], "ended early, at 100 times [merit] divergence"
        assert row["wall_time"] < 30


def test_a_run_over_its_time_limit_is_recorded_as_failed():
    s = sc.load(ROOT / "scenarios" / "table5-set4.toml")
    s = replace(s, sweep=replace(s.sweep, time_limit=0.2))
    for master in ([], [NATIVE_MASTER.read_bytes()]):
        row = run_one(s, 1, False, *blobs(), *master)
        assert row["status"] == "failed" and "time limit of 0.2 s" in row["message"], row
        assert row["wall_time"] < 5


def test_a_four_run_sweep_on_a_local_dask_cluster(tmp_path):
    p = armsim("sweep", "scenarios/default.toml", "--runs", 4, "--workers", 2, "--out", tmp_path)
    assert p.returncode == 0, p.stderr
    assert "4/4 runs" in p.stderr
    assert "4 ok, 0 diverged, 0 failed" in p.stdout and "runs/s" in p.stdout
    assert "final offset |q - q_ref|: p50" in p.stdout and "peak current |i|: p50" in p.stdout
    with (tmp_path / "sweep.csv").open() as f:
        rows = sorted(csv.DictReader(f), key=lambda r: int(r["seed"]))  # in the order of arrival
    assert [int(r["seed"]) for r in rows] == [1, 2, 3, 4]
    masses = {r["m_actual[1]"] for r in rows}
    assert len(masses) == 4, "each seed draws its own plant"
    for r in rows:
        assert r["status"] == "ok" and float(r["uncertainty"]) == 0.2
        assert 0.8 * 0.275 <= float(r["m_actual[1]"]) <= 1.2 * 0.275
        assert float(r["max_tracking_error"]) < 0.1
        # The disturbance estimate (docs/model.md 12) removes the offset a perturbed plant leaves.
        assert float(r["final_tracking_error"]) < 1e-6
    # the same seed on the single-process path gives the same run
    s = sc.load(ROOT / "scenarios" / "default.toml")
    again = run_one(s, 2, False, *blobs())
    assert again["final_tracking_error"] == float(rows[1]["final_tracking_error"])
    assert (tmp_path / "envelope.png").read_bytes()[:4] == b"\x89PNG"


def test_a_sweep_on_a_running_scheduler_whose_worker_has_no_checkout(tmp_path):
    """The --scheduler path: a scheduler and a worker started apart (on loopback), the worker in
    an empty folder without armsim on its path; the FMUs, the native master and the armsim code
    reach it through Dask."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    dask = [str(Path(sys.executable).parent / "dask")]
    info = tmp_path / "scheduler.json"
    common = {"cwd": tmp_path, "env": env, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    scheduler = subprocess.Popen(
        [
            *dask,
            "scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            "0",
            "--no-dashboard",
            "--scheduler-file",
            info,
        ],
        **common,
    )
    worker = None
    try:
        for _ in range(200):
            if info.exists() and info.stat().st_size:
                break
            time.sleep(0.1)
        address = json.loads(info.read_text())["address"]
        worker = subprocess.Popen(
            [*dask, "worker", address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard"], **common
        )
        p = armsim("sweep", "scenarios/default.toml", "--runs", 2, "--scheduler", address, "--out", tmp_path)
        assert p.returncode == 0, p.stdout + p.stderr
        assert "2 ok, 0 diverged, 0 failed" in p.stdout and "on 1 workers" in p.stdout
    finally:
        for process in (worker, scheduler):
            if process is not None:
                process.terminate()
                process.wait(timeout=30)


# --- the results page ---


def test_compare_writes_the_page_with_both_columns(tmp_path):
    p = armsim("compare", "--only", "default", "open-loop", "--out", tmp_path, "--sweep-runs", 4)
    assert p.returncode == 0, p.stderr
    page = (tmp_path / "thesis-comparison.md").read_text()
    assert "| the thesis reports | we measure |" in page
    assert sc.load(ROOT / "scenarios" / "open-loop.toml").title in page
    assert "energy dissipated" in page and "max tracking error \\|q - q_ref\\|" in page, "| escaped in cells"
    assert page.index("## Default") < page.index("## Open loop"), "the default first, then thesis order"
    assert "| `open-loop` | Figure 17 | torque, 0.001 s | - |" in page
    for image in ("figures/default/default.png", "figures/default/default-actuators.png"):
        assert f"]({image})" in page and (tmp_path / image).exists()
    assert not list(tmp_path.rglob("*.csv"))
    assert "## Beyond the thesis: `default` over 4 plants" in page and "4 ok, 0 diverged, 0 failed" in page
    assert (tmp_path / "figures" / "sweep-default" / "envelope.png").exists()
    p = armsim("compare", "--only", "nonesuch", "--out", tmp_path)
    assert p.returncode == 2 and "no scenario named nonesuch" in p.stderr
