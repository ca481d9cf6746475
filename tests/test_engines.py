"""The pair in FMI engines that share no code with fmpy, installed from PyPI like the rest of the
tests (requirements.txt pins them; Ecos needs Debian's libtbb12, which
scripts/install-system-packages.sh installs): libcosim (libcosimpy), Ecos (ecospy) and
fmu-manipulation-toolbox (fmutool, fmucontainer).

Each engine runs the default scenario on the packaged files and is compared with armsim's fmpy
master running the same coupling: max |q_engine − q_fmpy| over the run within 1e-9 rad, and its
final and max tracking error printed beside fmpy's. libcosim and Ecos exchange all values at once
after stepping every FMU (the Jacobi coupling, armsim's `coupling="jacobi"`): the command reaches
the plant one step late, which `command_delay` = 1 plans for (docs/model.md §13). An engine that
cannot be imported fails its tests with the reason: none is skipped."""

from __future__ import annotations

import importlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import fmpy
import numpy as np
import pytest
from support import CONTROLLER, PLANT, SSP, require, vec
from test_closed_loop import FULL_STATE

from armsim.cosim import closed_loop
from armsim.coupling import mode_parameters, wiring
from armsim.fmu import Fmu
from armsim.scenario import load

ROOT = Path(__file__).resolve().parents[1]
STEP, STOP_TIME = 1e-3, 3.0
N = round(STOP_TIME / STEP)
SAME = 1e-9  # rad: the same loop
DEFAULT = load(ROOT / "scenarios" / "default.toml")
# The controller's parameters of the default scenario, and the full-state case of the issue.
CASES = {
    "observer": DEFAULT.controller_parameters(),
    "full state": {**DEFAULT.controller_parameters(), **FULL_STATE},
}


def engine(module: str, needs: str = ""):
    """The engine's module, or a failed test that says why it cannot be used."""
    try:
        return importlib.import_module(module)
    except Exception as e:  # noqa: BLE001 - any failure to load is the reason to report
        pytest.fail(f"{module} cannot be used: {e}. ./test.sh installs it (requirements.txt{needs}).")


def tracking(q: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    return np.abs(q - q_ref).max(axis=1)


def fmpy_run(params: dict, coupling: str) -> tuple[np.ndarray, np.ndarray]:
    """armsim's fmpy master on the same files: (q, q_ref) at every point."""
    r = closed_loop(None, {"sample_time": STEP, **params}, step=STEP, stop_time=STOP_TIME, coupling=coupling)
    return (
        np.column_stack([r[n] for n in vec("q")]),
        np.column_stack([r[f"ctrl.{n}"] for n in vec("q_ref")]),
    )


def report(engine_name: str, case: str, got, reference, coupling: str, first: int = 0):
    """Prints the figures beside fmpy's and asserts the same trajectory from point `first` on."""
    (q, q_ref), (q_f, q_ref_f) = got, reference
    e, e_f = tracking(q, q_ref), tracking(q_f[first:], q_ref_f[first:])
    diff = np.abs(q - q_f[first:]).max()
    print(
        f"{engine_name}, {case}: final {e[-1]:.3e} max {e.max():.3e} rad;"
        f" fmpy ({coupling}) final {e_f[-1]:.3e} max {e_f.max():.3e}; |q - q_fmpy| {diff:.1e}"
    )
    assert len(q) == len(q_f) - first
    assert diff <= SAME


def controller_values(params: dict) -> dict:
    """The controller's start values an engine sets: the mode's, the step and the case's."""
    return {**mode_parameters("motor")["controller"], "sample_time": STEP, **params}


# ---------------------------------------------------------------- libcosim


def libcosim_run(params: dict, ssp: Path | None = None):
    """(q, q_ref) at the points t_1 .. t_N (libcosim initializes at its first step, so t_0 is not
    observable): the FMUs connected by name through the execution API, or loaded from `ssp`."""
    engine("libcosimpy")
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    step_ns = round(STEP * 1e9)  # libcosim's times are integer nanoseconds
    if ssp is None:
        ex = CosimExecution.from_step_size(step_size=step_ns)
        index = {
            name: ex.add_local_slave(CosimLocalSlave(fmu_path=str(require(path)), instance_name=name))
            for name, path in (("plant", PLANT), ("controller", CONTROLLER))
        }
    else:
        ex = CosimExecution.from_ssp_file(str(require(ssp)), step_size=step_ns)
        index = {name: ex.slave_index_from_instance_name(name) for name in ("plant", "controller")}
    refs = {
        name: {v.name.decode(): (v.reference, CosimVariableType(v.type)) for v in ex.slave_variables(i)}
        for name, i in index.items()
    }
    if ssp is None:
        wires = wiring("motor", "jacobi", controller_params=params)
        for source, target, pairs in (
            ("plant", "controller", wires.to_controller),
            ("controller", "plant", wires.to_plant),
        ):
            for out, in_ in pairs:
                assert (
                    ex.connect_real_variables(
                        index[source], refs[source][out][0], index[target], refs[target][in_][0]
                    )
                    == 0
                ), (out, in_)
        setters = {
            CosimVariableType.REAL: ex.real_initial_value,
            CosimVariableType.INTEGER: ex.integer_initial_value,
            CosimVariableType.BOOLEAN: ex.boolean_initial_value,
        }
        for name, value in controller_values(params).items():
            vr, kind = refs["controller"][name]
            assert setters[kind](index["controller"], vr, value), name
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer)
    q_vr = [refs["plant"][n][0] for n in vec("q")]
    ref_vr = [refs["controller"][n][0] for n in vec("q_ref")]
    q, q_ref = [], []
    for _ in range(N):
        assert ex.step(), "libcosim's step failed"
        q.append(observer.last_real_values(index["plant"], q_vr))
        q_ref.append(observer.last_real_values(index["controller"], ref_vr))
    return np.array(q), np.array(q_ref)


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("delay", [0, 1])
def test_libcosim_runs_the_pair_wired_by_name(case, delay):
    params = {**CASES[case], "command_delay": delay}
    # With the delay the loop is the one of docs/interface.md's order (test_command_delay.py).
    coupling = "jacobi" if delay == 0 else "sequential"
    report(
        f"libcosim, command_delay = {delay}",
        case,
        libcosim_run(params),
        fmpy_run(params, coupling),
        coupling,
        1,
    )


def test_libcosim_runs_the_ssp():
    got = libcosim_run({}, ssp=SSP)
    report(
        "libcosim, ArmLoop.ssp", "observer", got, fmpy_run(ssp_controller(), "sequential"), "sequential", 1
    )


def test_with_the_delay_libcosim_meets_the_issues_bounds():
    q, q_ref = libcosim_run({**CASES["full state"], "command_delay": 1})
    e = tracking(q, q_ref)
    assert e[-1] <= 1e-9 and e.max() <= 5e-5, (e[-1], e.max())


# ---------------------------------------------------------------- Ecos


def ecos_loop(sim) -> tuple[np.ndarray, np.ndarray]:
    q, q_ref = [], []
    for k in range(N + 1):
        q.append([sim.get_real(f"plant::{n}") for n in vec("q")])
        q_ref.append([sim.get_real(f"controller::{n}") for n in vec("q_ref")])
        if k < N:
            sim.step(1)
    return np.array(q), np.array(q_ref)


def ecos():
    return engine("ecospy", needs=", and Debian's libtbb12")


@pytest.mark.parametrize("case", CASES)
def test_ecos_runs_the_pair_through_its_structure_api(case):
    ecospy = ecos()
    params = {**CASES[case], "command_delay": 1}
    structure = ecospy.EcosSimulationStructure()
    structure.add_model("plant", str(require(PLANT)))
    structure.add_model("controller", str(require(CONTROLLER)))
    wires = wiring("motor", "jacobi", controller_params=params)
    for source, target, pairs in (
        ("plant", "controller", wires.to_controller),
        ("controller", "plant", wires.to_plant),
    ):
        for out, in_ in pairs:
            structure.make_real_connection(f"{source}::{out}", f"{target}::{in_}")
    # The Python type chooses the FMI type: Integer parameters must be ints, Booleans bools.
    structure.add_parameter_set(
        "scenario", {f"controller::{k}": v for k, v in controller_values(params).items()}
    )
    sim = ecospy.EcosSimulation(structure=structure, step_size=STEP)
    assert sim.init(parameter_set="scenario")
    got = ecos_loop(sim)
    sim.terminate()
    sim.free()
    report("Ecos", case, got, fmpy_run(params, "sequential"), "sequential")


def test_ecos_runs_the_ssp_with_one_parameter_set():
    ecospy = ecos()
    sim = ecospy.EcosSimulation(ssp_path=str(require(SSP)), step_size=STEP)
    assert sim.init(parameter_set="default")
    assert sim.get_real("controller::x_hat0[1]") == 0.1, "the parameter set was not applied"
    got = ecos_loop(sim)
    sim.terminate()
    sim.free()
    report("Ecos, ArmLoop.ssp", "observer", got, fmpy_run(ssp_controller(), "sequential"), "sequential")


def ssp_controller() -> dict:
    """The controller parameters ArmLoop.ssp gives (armsim/ssp.py)."""
    from armsim.ssp import parameters

    return parameters(DEFAULT)["controller"]


# ---------------------------------------------------------------- fmu-manipulation-toolbox


def toolbox_command(name: str) -> str:
    engine("fmu_manipulation_toolbox")
    path = Path(sys.executable).parent / name
    if not path.exists():
        pytest.fail(f"{path} is missing: ./test.sh installs fmu-manipulation-toolbox (requirements.txt)")
    return str(path)


@pytest.mark.parametrize("fmu", [PLANT, CONTROLLER], ids=["ArmPlant", "SdreController"])
def test_fmutool_checks_both_fmus(fmu):
    run = subprocess.run(
        [toolbox_command("fmutool"), "-input", str(require(fmu)), "-check"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    out = run.stdout + run.stderr
    print(out)
    assert run.returncode == 0, out
    assert "This FMU seems to be compliant with FMI-2.0." in out
    assert "No semantic error against the FMI-2 standard." in out
    assert "ERROR" not in out


# The container's schedules: its JSON options, and how the pair's values flow in each.
SCHEDULES = {
    "parallel": {},  # the default: every FMU steps, then the values are passed (Jacobi)
    "multi-threaded": {"mt": True},  # the same in threads
    "sequential, plant first": {"sequential": True},
    "sequential, controller first": {"sequential": True, "order": "controller first"},
}


def container(tmp: Path, schedule: str, params: dict) -> Path:
    """A container FMU of the pair built by fmucontainer in `schedule`, its connections those of
    arm-interface/coupling.toml, the controller's parameters as its start values."""
    fmus = {"plant": PLANT.name, "controller": CONTROLLER.name}
    for path in (PLANT, CONTROLLER):
        shutil.copy(require(path), tmp)
    options = dict(SCHEDULES[schedule])
    order = ["controller", "plant"] if options.pop("order", None) else ["plant", "controller"]
    wires = wiring("motor", "jacobi", controller_params=params)
    links = [[fmus[c.source], out, fmus[c.target], in_] for c in wires.connections for out, in_ in c.pairs()]
    values = controller_values(params)
    kinds = {v.name: v.type for v in fmpy.read_model_description(str(CONTROLLER)).modelVariables}
    text = {"Boolean": lambda v: "true" if v else "false", "Real": repr, "Integer": str}
    description = {
        "name": "Pair.fmu",
        "step_size": STEP,
        "auto_link": False,
        "auto_input": False,
        "auto_output": False,
        "auto_parameter": False,
        "fmu": [fmus[name] for name in order],
        "link": links,
        "output": [[fmus["plant"], n, f"plant.{n}"] for n in vec("q")]
        + [[fmus["controller"], n, f"controller.{n}"] for n in vec("q_ref")],
        "start": [[fmus["controller"], k, text[kinds[k]](v)] for k, v in values.items()],
        **options,
    }
    (tmp / "Pair.json").write_text(json.dumps(description))
    run = subprocess.run(
        [toolbox_command("fmucontainer"), "-container", "Pair.json", "-fmu-directory", str(tmp)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 0 and (tmp / "Pair.fmu").exists(), run.stdout + run.stderr
    return tmp / "Pair.fmu"


def stepwise(params: dict, order: tuple[str, str], buffered: bool) -> tuple[np.ndarray, np.ndarray]:
    """A master that steps one FMU after the other in `order`, in fmpy: each sets its inputs from
    the other's present outputs, then steps (`buffered` false: fmu-manipulation-toolbox's
    sequential container), or from values passed only after both stepped, which start at 0
    (`buffered`: fmpy's simulate_ssp). Returns (q, q_ref) at every point."""
    wires = wiring("motor", "jacobi", controller_params=params)
    plant, ctrl = Fmu(PLANT, "plant"), Fmu(CONTROLLER, "controller")
    try:
        plant.initialize(mode_parameters("motor")["plant"])
        ctrl.initialize(controller_values(params))
        links = {  # target: (its instance, its inputs, the source's instance, the source's outputs)
            "plant": (
                plant,
                plant.vr([i for _, i in wires.to_plant]),
                ctrl,
                ctrl.vr([o for o, _ in wires.to_plant]),
            ),
            "controller": (
                ctrl,
                ctrl.vr([i for _, i in wires.to_controller]),
                plant,
                plant.vr([o for o, _ in wires.to_controller]),
            ),
        }
        passed = {name: [0.0] * len(links[name][1]) for name in order}
        q_vr, ref_vr = plant.vr(vec("q")), ctrl.vr(vec("q_ref"))
        q, q_ref = [], []
        for k in range(N + 1):
            q.append(plant.fmu.getReal(q_vr))
            q_ref.append(ctrl.fmu.getReal(ref_vr))
            if k == N:
                break
            for name in order:
                target, ins, source, outs = links[name]
                target.fmu.setReal(ins, passed[name] if buffered else source.fmu.getReal(outs))
                target.fmu.doStep(k * STEP, STEP)
            if buffered:
                passed = {name: links[name][2].fmu.getReal(links[name][3]) for name in order}
    finally:
        plant.free()
        ctrl.free()
    return np.array(q), np.array(q_ref)


def emulated(params: dict, schedule: str) -> tuple[np.ndarray, np.ndarray]:
    """The container's schedule in fmpy: Jacobi for the parallel ones (armsim's master)."""
    options = SCHEDULES[schedule]
    if not options.get("sequential"):
        return fmpy_run(params, "jacobi")
    order = ("controller", "plant") if options.get("order") else ("plant", "controller")
    return stepwise(params, order, buffered=False)


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("schedule", SCHEDULES)
@pytest.mark.parametrize("delay", [0, 1])
def test_a_container_of_the_pair_runs_in_fmpy(tmp_path, case, schedule, delay):
    params = {**CASES[case], "command_delay": delay}
    pair = container(tmp_path, schedule, params)
    outputs = [f"plant.{n}" for n in vec("q")] + [f"controller.{n}" for n in vec("q_ref")]
    messages = []
    r = fmpy.simulate_fmu(
        str(pair),
        stop_time=STOP_TIME,
        output_interval=STEP,
        output=outputs,
        logger=lambda *message: messages.append(message),  # its own, not fmpy's process-wide one
    )
    got = (np.column_stack([r[n] for n in outputs[:3]]), np.column_stack([r[n] for n in outputs[3:]]))
    name = f"fmucontainer ({schedule}), command_delay = {delay}"
    report(name, case, got, emulated(params, schedule), f"emulated {schedule}")
