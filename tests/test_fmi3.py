"""The FMI 3.0 editions (target/fmu/fmi3/): the same binaries and models as the FMI 2.0 ones, so
the same loop must come out of them bit for bit, through fmpy's FMI 3.0 API; their arrays,
clock, FMU states and refusals, each checked against the FMI 2.0 edition or the standard."""

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from support import CONTROLLER, CONTROLLER3, PLANT, PLANT3, require, vec

from armsim import masters
from armsim.cosim import clocked_loop, closed_loop
from armsim.fmu import Fmu, Fmu3
from armsim.paths import NATIVE_MASTER

EDITIONS = {2: (PLANT, CONTROLLER), 3: (PLANT3, CONTROLLER3)}


@pytest.fixture(scope="module")
def fmi2_loop():
    """The default loop (3 s at 1 ms, motor mode, observer) of the FMI 2.0 pair."""
    return closed_loop(plant_fmu=require(PLANT), controller_fmu=require(CONTROLLER))


def same(a: dict, b: dict) -> float:
    assert a.keys() == b.keys()
    return max(float(np.max(np.abs(a[k] - b[k]))) for k in a)


@pytest.mark.parametrize("fmu", [PLANT3, CONTROLLER3], ids=["ArmPlant", "SdreController"])
def test_fmpy_validates_the_fmi3_editions(fmu):
    assert validate_fmu(str(require(fmu))) == []


@pytest.mark.parametrize(
    "plant, controller",
    [(PLANT3, CONTROLLER3), (PLANT, CONTROLLER3), (PLANT3, CONTROLLER)],
    ids=["fmi3-pair", "fmi3-controller-fmi2-plant", "fmi2-controller-fmi3-plant"],
)
def test_the_fmi3_and_mixed_loops_are_the_fmi2_loop_bit_for_bit(fmi2_loop, plant, controller):
    r = closed_loop(plant_fmu=require(plant), controller_fmu=require(controller))
    assert same(fmi2_loop, r) == 0.0
    assert np.abs(r["q[1]"] - r["q[1]"][0]).max() > 0.1, "the arm must move"


@pytest.mark.parametrize("interface", ["ScheduledExecution", "CoSimulation"])
def test_the_clocked_controller_runs_the_same_loop(fmi2_loop, interface):
    """Our own clock-aware master (armsim.cosim.clocked_loop): no engine installable here runs
    FMI 3.0 clocks (fmpy's simulate_fmu sets no clock, libcosim has no FMI 3.0, Ecos no clocks)."""
    r = clocked_loop(plant_fmu=require(PLANT3), controller_fmu=require(CONTROLLER3), interface=interface)
    assert same(fmi2_loop, r) == 0.0


@pytest.mark.parametrize("interface", ["ScheduledExecution", "CoSimulation"])
def test_a_multi_rate_loop_holds_the_command_between_ticks(interface):
    """Plant at 1 ms, controller at its own 5 ms: on the 5 ms grid the FMI 2.0 loop at 5 ms
    (the plant integrates the same held voltage in one step instead of five)."""
    slow = closed_loop(plant_fmu=require(PLANT), controller_fmu=require(CONTROLLER), step=5e-3)
    r = clocked_loop(
        plant_fmu=require(PLANT3), controller_fmu=require(CONTROLLER3), interface=interface, sample_time=5e-3
    )
    assert len(r["time"]) == 3001
    v = np.column_stack([r[n] for n in vec("ctrl.V")])
    held = v[:-1].reshape(-1, 5, 3)  # the commands of the points of each 5 ms sample
    assert np.all(held == held[:, :1, :]), "the command changes only at the ticks"
    q = np.column_stack([r[n] for n in vec("q")])[::5]
    q_slow = np.column_stack([slow[n] for n in vec("q")])
    print(f"{interface}: max |q - q_5ms| = {np.abs(q - q_slow).max():.2e} rad")
    assert np.abs(q - q_slow).max() < 1e-9


@pytest.mark.parametrize("case", ["torque", "motor-saturated"])
def test_the_plant_in_model_exchange_agrees_with_its_co_simulation(case):
    inputs = {"torque": {"actuator_mode": 1, "tau": [0.3, -0.2, 0.05]}}.get(
        case, {"actuator_mode": 0, "V": [14.0, -5.0, 3.0]}
    )
    common = dict(
        start_values={"q0": [0.0, 0.0, 0.5], "qd0": [0.3, 0.0, 0.0], **inputs},
        output=["q", "qd", "i"],
        stop_time=2.0,
        output_interval=0.01,
    )
    me = simulate_fmu(str(require(PLANT3)), fmi_type="ModelExchange", relative_tolerance=1e-10, **common)
    cs = simulate_fmu(str(require(PLANT3)), fmi_type="CoSimulation", **common)
    assert len(me) == len(cs) == 201
    diff = np.abs(me["q"] - cs["q"]).max()
    print(f"{case}: max |q_ME - q_CS| = {diff:.2e} rad")
    assert diff <= 1e-6
    assert np.abs(me["q"][:, 0]).max() > 0.01, "the arm must move"


def test_arrays_are_one_value_reference_each():
    plant = Fmu3(require(PLANT3), "plant")
    try:
        plant.initialize({"q0[2]": 0.25})
        q = plant.variables["q"]
        assert [int(d.start) for d in q.dimensions] == [3]
        assert plant.fmu.getFloat64([q.valueReference], 3) == [0.0, 0.25, 0.0]
        with pytest.raises(FMICallException):
            plant.fmu.getFloat64([q.valueReference], 1)
        assert "nValues = 1, but the value references hold 3 values" in plant.errors()[-1]
        # vr 0 is time.
        assert plant.fmu.getFloat64([0]) == [0.0]
        with pytest.raises(FMICallException):
            plant.fmu.setFloat64([0], [1.0])
        assert "independent variable time" in plant.errors()[-1]
    finally:
        plant.free()


def test_types_the_fmu_has_not_are_refused_by_name():
    ctrl = Fmu3(require(CONTROLLER3), "controller")
    try:
        vr = ctrl.variables["output_mode"].valueReference
        with pytest.raises(FMICallException):
            ctrl.fmu.getFloat32([vr])
        assert ctrl.errors()[-1].endswith(
            f"value reference {vr} (output_mode) is a Int32 variable, not Float32"
            " (this FMU has no Float32 variables)"
        )
        with pytest.raises(FMICallException):
            ctrl.fmu.getFloat64([vr])
        assert "is a Int32 variable, not Float64" in ctrl.errors()[-1]
        assert ctrl.fmu.getInt32([vr]) == [0]
    finally:
        ctrl.free()


def test_the_fmi2_guid_is_not_the_fmi3_token():
    md2 = Fmu(require(PLANT), "p2")
    try:
        guid = md2.md.guid
    finally:
        md2.free()
    with pytest.raises(Exception, match="Failed to instantiate"):
        Fmu3(require(PLANT3), "p3", guid=guid)


def test_a_non_physical_parameter_is_refused_at_initialization_and_named():
    plant = Fmu3(require(PLANT3), "plant")
    try:
        plant.set({"m[2]": -1.0})
        plant.fmu.enterInitializationMode()
        with pytest.raises(FMICallException):
            plant.fmu.exitInitializationMode()
        assert "m[2] = -1 is outside its range" in plant.errors()[-1]
        # Nothing is lost: correct it and go on.
        plant.set({"m[2]": 0.5})
        plant.fmu.exitInitializationMode()
        plant.initialized = True
    finally:
        plant.free()


def test_fmu_states_restore_bit_for_bit_in_memory_and_serialized():
    def run(c, n=200):
        rows = []
        for _ in range(n):
            c.fmu.setFloat64([c.variables["q_meas"].valueReference], [0.01, -0.02, 0.03])
            rows.append(c.get(vec("V")))
            c.fmu.doStep(c.time, 1e-3)
            c.time += 1e-3
        return rows

    ctrl = Fmu3(require(CONTROLLER3), "controller")
    other = Fmu3(require(CONTROLLER3), "other")
    try:
        ctrl.initialize({"sample_time": 1e-3})
        run(ctrl, 50)
        state = ctrl.fmu.getFMUState()
        t = ctrl.time
        first = run(ctrl)
        ctrl.fmu.setFMUState(state)
        ctrl.time = t
        assert run(ctrl) == first
        blob = ctrl.fmu.serializeFMUState(state)
        other.initialize({"sample_time": 1e-3})
        other.fmu.setFMUState(other.fmu.deserializeFMUState(blob))
        other.time = t
        assert run(other) == first
        ctrl.fmu.freeFMUState(state)
    finally:
        ctrl.free()
        other.free()


def test_an_fmi2_state_is_refused_by_the_fmi3_edition():
    two = Fmu(require(CONTROLLER), "two")
    three = Fmu3(require(CONTROLLER3), "three")
    try:
        two.initialize()
        blob = two.fmu.serializeFMUState(two.fmu.getFMUState())
        three.initialize()
        with pytest.raises(FMICallException):
            three.fmu.deserializeFMUState(blob)
        assert "belongs to another FMU" in three.errors()[-1]
    finally:
        two.free()
        three.free()


def test_the_clock_interval_is_the_sample_time_and_ticks_are_enforced():
    ctrl = Fmu3(require(CONTROLLER3), "controller", interface="ScheduledExecution")
    try:
        seen = []
        ctrl.initialize({"sample_time": 2e-3}, before_exit=lambda c: seen.append(c.interval("sample_clock")))
        assert seen == [(2e-3, 2)]  # fmi3IntervalChanged: known from Initialization Mode on
        clock = ctrl.clocks()["sample_clock"]
        ctrl.fmu.activateModelPartition(clock, 0.0)
        with pytest.raises(FMICallException):
            ctrl.fmu.activateModelPartition(clock, 1e-3)
        assert "the sample clock ticks next at t = 0.002" in ctrl.errors()[-1]
        ctrl.fmu.activateModelPartition(clock, 2e-3)
        with pytest.raises(FMICallException):
            ctrl.fmu.enterEventMode()  # no Event Mode in Scheduled Execution
        assert "illegal call in state ClockActivationMode" in ctrl.errors()[-1]
    finally:
        ctrl.free()


def test_a_step_from_a_tick_that_was_not_set_says_so():
    ctrl = Fmu3(require(CONTROLLER3), "controller", event_mode_used=True)
    try:
        ctrl.initialize({"sample_time": 2e-3})
        ctrl.fmu.updateDiscreteStates()
        ctrl.fmu.enterStepMode()  # the tick at t = 0 left unset
        with pytest.raises(FMICallException):
            ctrl.fmu.doStep(0.0, 1e-3)
        assert "starts at the sample clock's tick at t = 0, which was not set" in ctrl.errors()[-1]
    finally:
        ctrl.free()


def test_a_clocked_co_simulation_step_must_stop_at_the_tick():
    ctrl = Fmu3(require(CONTROLLER3), "controller", event_mode_used=True)
    try:
        ctrl.initialize({"sample_time": 2e-3})
        clock = ctrl.clocks()["sample_clock"]
        ctrl.fmu.setClock([clock], [True])
        ctrl.fmu.updateDiscreteStates()
        ctrl.fmu.enterStepMode()
        ctrl.fmu.doStep(0.0, 1e-3)
        with pytest.raises(FMICallException):
            ctrl.fmu.doStep(1e-3, 2e-3)
        assert "passes the sample clock's tick at t = 0.002" in ctrl.errors()[-1]
        ctrl.fmu.doStep(1e-3, 1e-3)  # nothing was lost: the step to the tick
        ctrl.fmu.enterEventMode()
        with pytest.raises(FMICallException):
            ctrl.fmu.setClock([clock], [False])
        assert "cannot be deactivated" in ctrl.errors()[-1]
        ctrl.fmu.setClock([clock], [True])
        ctrl.fmu.updateDiscreteStates()
    finally:
        ctrl.free()


@pytest.mark.parametrize(
    "plant, controller", [(PLANT3, CONTROLLER3), (PLANT, CONTROLLER3)], ids=["fmi3-pair", "mixed"]
)
def test_the_native_master_runs_the_fmi3_edition_bit_for_bit(fmi2_loop, plant, controller):
    """arm-master on rust-fmi's FMI 3.0 importer: a second, independent FMI 3.0 master."""
    if not NATIVE_MASTER.exists():
        pytest.fail(f"{NATIVE_MASTER} is missing: cargo build --release -p fmu-master (./test.sh does)")
    r = masters.closed_loop(
        plant_fmu=require(plant), controller_fmu=require(controller), master=NATIVE_MASTER
    )
    assert same(fmi2_loop, r) == 0.0
