"""Bad calls, bad arguments and bad parameters: a clear error, and nothing lost."""

import math
from ctypes import byref, c_double, c_int, c_void_p
from pathlib import Path

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    fmi2CallbackFunctions,
    fmi2CoSimulation,
    fmi2LastSuccessfulTime,
    fmi2ModelExchange,
    fmi2Terminated,
)
from support import FMI_DISCARD, FMI_ERROR, PLANT, Slave, unzipped, vec


def raises_error(call, *args, status=FMI_ERROR):
    with pytest.raises(FMICallException) as e:
        call(*args)
    assert e.value.status == status, e.value


def last_error(slave: Slave) -> str:
    assert slave.errors(), "no error reached the logger"
    return slave.errors()[-1]


def test_illegal_call_sequences_are_refused_with_a_message():
    s = Slave()
    raises_error(s.fmu.doStep, 0.0, 1e-3)
    assert "fmi2DoStep: illegal call in state Instantiated" in last_error(s)
    raises_error(s.fmu.getReal, s.vr(["q[1]"]))
    assert "fmi2GetReal" in last_error(s)
    raises_error(s.fmu.exitInitializationMode)
    raises_error(s.fmu.terminate)
    s.initialize()
    raises_error(s.fmu.setupExperiment, None, 0.0)
    raises_error(s.fmu.enterInitializationMode)
    assert "in state StepComplete" in last_error(s)
    raises_error(s.fmu.fmi2CancelStep, s.fmu.component)
    # None of that hurt the instance.
    s.step(1e-3)
    s.fmu.terminate()
    raises_error(s.fmu.doStep, s.time, 1e-3)
    assert s.get1("q[1]") == 0.0  # outputs stay readable after termination
    s.fmu.freeInstance()


def test_instantiate_checks_guid_type_and_callbacks():
    good = Slave()
    fmu = good.fmu
    args = (b"x", fmi2CoSimulation, good.md.guid.encode(), b"", byref(good.callbacks), 0, 0)
    # A wrong GUID, with printf directives in it: delivered verbatim, not interpreted.
    bad_guid = b"{not-%s-the-%n-guid}"
    assert fmu.fmi2Instantiate(b"x", fmi2CoSimulation, bad_guid, *args[3:]) is None
    msg = last_error(good)
    assert "{not-%s-the-%n-guid}" in msg and good.md.guid in msg
    assert fmu.fmi2Instantiate(b"x", 7, *args[2:]) is None  # no such fmi2Type
    assert "fmuType 7 is not supported" in last_error(good)
    me = fmu.fmi2Instantiate(b"x", fmi2ModelExchange, *args[2:])
    assert me is not None, "ArmPlant is also a Model Exchange FMU"
    fmu.fmi2FreeInstance(me)
    assert fmu.fmi2Instantiate(b"", *args[1:]) is None
    assert "instanceName" in last_error(good)
    assert fmu.fmi2Instantiate(None, *args[1:]) is None
    assert fmu.fmi2Instantiate(*args[:4], None, 0, 0) is None  # no callbacks at all
    no_logger = fmi2CallbackFunctions()
    no_logger.allocateMemory = good.callbacks.allocateMemory
    no_logger.freeMemory = good.callbacks.freeMemory
    assert fmu.fmi2Instantiate(*args[:4], byref(no_logger), 0, 0) is None  # a NULL logger
    good.free()


@pytest.mark.parametrize(
    "location",
    [
        "file:///{dir}/resources",
        "file:/{dir}/resources",
        "file://localhost/{dir}/resources",
        "{dir}",
        "",
        None,
    ],
)
def test_resource_locations_masters_pass(location):
    s = Slave()
    d = Path(unzipped(PLANT)).as_posix().lstrip("/")
    loc = None if location is None else location.format(dir=d if location.startswith("file") else "/" + d)
    c = s.fmu.fmi2Instantiate(
        b"r",
        fmi2CoSimulation,
        s.md.guid.encode(),
        None if loc is None else loc.encode(),
        byref(s.callbacks),
        0,
        0,
    )
    assert c is not None, (loc, s.errors())
    s.fmu.fmi2FreeInstance(c)
    assert (
        s.fmu.fmi2Instantiate(
            b"r", fmi2CoSimulation, s.md.guid.encode(), b"http://host/r", byref(s.callbacks), 0, 0
        )
        is None
    )
    s.free()


@pytest.mark.parametrize(
    "name, value",
    [
        ("m[1]", -0.1), ("l[2]", 0.0), ("I[3]", 0.0), ("L_a[1]", 0.0), ("R_a[3]", -8.0), ("N_gear[2]", 0.0),
        ("J_m[1]", 0.0), ("cm[1]", 1.5), ("cm[2]", 0.0), ("g", math.nan), ("mu[1]", math.inf),
        ("q0[2]", math.nan),
    ],
)  # fmt: skip
def test_non_physical_parameters_are_refused_by_name_and_can_be_corrected(name, value):
    s = Slave()
    s.fmu.setupExperiment(startTime=0.0)
    s.set({name: value})
    s.fmu.enterInitializationMode()
    raises_error(s.fmu.exitInitializationMode)
    msg = last_error(s)
    assert f"{name} = " in msg, msg
    # Nothing is lost: still in Initialization Mode, the value can be corrected.
    default = s.variables[name].start
    s.set({name: float(default)})
    s.fmu.exitInitializationMode()
    s.step(1e-3)
    s.free()


def test_integer_parameters_are_range_checked():
    s = Slave()
    s.set({"actuator_mode": 7})
    s.fmu.enterInitializationMode()
    raises_error(s.fmu.exitInitializationMode)
    assert "actuator_mode = 7" in last_error(s)
    s.free()


def test_nan_inputs_are_refused_and_leave_the_state_unchanged():
    ref = Slave().initialize({"actuator_mode": 1})
    s = Slave().initialize({"actuator_mode": 1})
    for slave in (ref, s):
        slave.set({"tau[1]": 0.2})
    for bad in (math.nan, math.inf, -math.inf):
        raises_error(s.fmu.setReal, s.vr(["tau[2]", "tau[1]"]), [0.5, bad])
        assert "tau[1]" in last_error(s) and "not finite" in last_error(s)
    assert s.get(vec("tau")) == [0.2, 0.0, 0.0], "a refused call must change nothing"
    for slave in (ref, s):
        for _ in range(20):
            slave.step(1e-3)
    assert s.get(vec("q")) == ref.get(vec("q"))
    ref.free()
    s.free()


def test_value_references_types_and_causality_are_enforced():
    s = Slave().initialize()
    raises_error(s.fmu.getReal, [99999])
    assert "unknown value reference 99999" in last_error(s)
    raises_error(s.fmu.getInteger, s.vr(["q[1]"]))
    assert "q[1]" in last_error(s) and "Real" in last_error(s)
    raises_error(s.fmu.setReal, s.vr(["q[1]"]), [1.0])
    assert "q[1]" in last_error(s) and "cannot be set" in last_error(s)
    raises_error(s.fmu.setReal, s.vr(["m[1]"]), [1.0])  # a fixed parameter after initialization
    raises_error(s.fmu.getString, [0])
    s.set({"V[1]": 1.0})  # inputs any time
    assert s.get1("V_applied[1]") == 1.0  # direct feedthrough, before the next step
    s.set({"V[1]": 50.0})
    assert s.get1("V_applied[1]") == 12.0  # saturated
    s.free()


def test_do_step_checks_time_and_step_size():
    s = Slave().initialize()
    raises_error(s.fmu.doStep, 0.5, 1e-3)
    assert "does not match" in last_error(s)
    for h in (0.0, -1e-3, math.nan):
        raises_error(s.fmu.doStep, 0.0, h)
    s.step(1e-3)
    t = c_double()
    s.fmu.fmi2GetRealStatus(s.fmu.component, fmi2LastSuccessfulTime, byref(t))
    assert t.value == pytest.approx(1e-3)
    terminated = c_int(1)
    s.fmu.fmi2GetBooleanStatus(s.fmu.component, fmi2Terminated, byref(terminated))
    assert terminated.value == 0
    s.free()


def test_an_enormous_step_is_discarded_and_can_be_rolled_back():
    s = Slave().initialize({"q0[1]": 0.5})
    state = s.fmu.getFMUstate()
    q_before = s.get(vec("q"))
    raises_error(s.fmu.doStep, 0.0, 1e9, status=FMI_DISCARD)
    t = c_double()
    s.fmu.fmi2GetRealStatus(s.fmu.component, fmi2LastSuccessfulTime, byref(t))
    assert 0.0 < t.value < 1e9
    raises_error(s.fmu.doStep, t.value, 1e-3)  # StepFailed: no more steps
    s.fmu.setFMUstate(state)
    assert s.get(vec("q")) == q_before
    s.step(1e-3)
    s.fmu.freeFMUstate(state)
    s.free()


def test_reset_returns_to_the_start_values():
    s = Slave().initialize({"q0[1]": 0.5, "actuator_mode": 1})
    for _ in range(10):
        s.step(1e-3)
    first = s.get(vec("q"))
    s.fmu.reset()
    assert s.variables["q0[1]"].start == "0"
    s.initialize({"q0[1]": 0.5, "actuator_mode": 1})
    for _ in range(10):
        s.step(1e-3)
    assert s.get(vec("q")) == first
    s.free()


def test_debug_logging_categories():
    s = Slave(logging_on=False)
    s.initialize()
    assert not [m for st, cat, m in s.messages if cat == "logEvents"]
    s.fmu.setDebugLogging(True, ["logEvents"])
    s.fmu.reset()
    s.initialize()
    assert any("initialized at t = 0" in m for _, cat, m in s.messages if cat == "logEvents")
    raises_error(s.fmu.setDebugLogging, True, ["noSuchCategory"])
    assert "noSuchCategory" in last_error(s)
    s.free()


def test_null_arrays_are_refused():
    s = Slave().initialize()
    get_real = s.fmu._functions["fmi2GetReal"]  # the raw C function, without fmpy's checks
    assert get_real(s.fmu.component, None, 2, None) == FMI_ERROR
    assert "NULL" in last_error(s)
    assert get_real(s.fmu.component, None, 0, None) == 0
    assert s.fmu._functions["fmi2DoStep"](c_void_p(None), 0.0, 1e-3, 1) == FMI_ERROR
    s.free()
