"""Every FMI 2.0 function called in every reachable state of the Co-Simulation state machine,
through the raw C API, against the state table of FMI 2.0 §4.2.4."""

import ctypes as C

import pytest
from capi.fmi2 import (
    DISCARD,
    DO_STEP_STATUS,
    ERROR,
    LAST_SUCCESSFUL_TIME,
    OK,
    PENDING_STATUS,
    TERMINATED,
    Library,
    ints,
    reals,
    vrs,
)
from support import CONTROLLER, PLANT, require

# FMI 2.0 §4.2.4, Co-Simulation: the states in which each function may be called.
ALL = {"Instantiated", "InitializationMode", "StepComplete", "StepFailed", "Terminated"}
GET = {"InitializationMode", "StepComplete", "StepFailed", "Terminated"}
SET = {"Instantiated", "InitializationMode", "StepComplete"}
ALLOWED = {
    "fmi2SetDebugLogging": ALL,
    "fmi2SetupExperiment": {"Instantiated"},
    "fmi2EnterInitializationMode": {"Instantiated"},
    "fmi2ExitInitializationMode": {"InitializationMode"},
    "fmi2Terminate": {"StepComplete", "StepFailed"},
    "fmi2Reset": ALL,
    "fmi2GetReal": GET,
    "fmi2GetInteger": GET,
    "fmi2GetBoolean": GET,
    "fmi2GetString": GET,
    "fmi2SetReal": SET,
    "fmi2SetInteger": SET,
    "fmi2SetBoolean": SET,
    "fmi2SetString": SET,
    "fmi2GetFMUstate": ALL,
    "fmi2SetFMUstate": ALL,
    "fmi2FreeFMUstate": ALL,
    "fmi2SerializedFMUstateSize": ALL,
    "fmi2SerializeFMUstate": ALL,
    "fmi2DeSerializeFMUstate": ALL,
    "fmi2GetDirectionalDerivative": GET,
    "fmi2SetRealInputDerivatives": SET,
    "fmi2GetRealOutputDerivatives": {"StepComplete", "StepFailed", "Terminated"},
    "fmi2DoStep": {"StepComplete"},
    "fmi2CancelStep": set(),  # StepInProgress only, never entered: fmi2DoStep is synchronous
    "fmi2GetStatus": {"StepComplete", "StepFailed", "Terminated"},
    "fmi2GetRealStatus": {"StepComplete", "StepFailed", "Terminated"},
    "fmi2GetIntegerStatus": {"StepComplete", "StepFailed", "Terminated"},
    "fmi2GetBooleanStatus": {"StepComplete", "StepFailed", "Terminated"},
    "fmi2GetStringStatus": {"StepComplete", "StepFailed", "Terminated"},
}
# What an allowed call with valid arguments returns when it is not fmi2OK, and why.
NOT_OK_WHEN_ALLOWED = {
    "fmi2GetDirectionalDerivative": (ERROR, "not provided"),
    "fmi2SetRealInputDerivatives": (ERROR, "not supported"),
    "fmi2GetRealOutputDerivatives": (ERROR, "not supported"),
    "fmi2GetStatus": (ERROR, "no asynchronous step"),
    "fmi2GetIntegerStatus": (DISCARD, "not an Integer status"),
    "fmi2GetStringStatus": (DISCARD, "no string status"),
}
# Variables to use: (real output or input to read, real input to set, integer parameter, boolean output)
NAMES = {
    PLANT: ("q[1]", "V[1]", "actuator_mode", None),
    CONTROLLER: ("V[1]", "q_meas[1]", "output_mode", "controllable"),
}


_failed_snapshots = {}


def enter(lib, state):
    c = lib.instantiate()
    assert c
    if state == "Instantiated":
        return c
    if state == "StepFailed" and id(lib) in _failed_snapshots:
        # Reaching StepFailed takes a second of integration; restore a snapshot of it instead.
        assert lib.fmi2SetFMUstate(c, _failed_snapshots[id(lib)]) == OK
        return c
    assert lib.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == OK
    if state == "StepFailed":
        # Away from rest, so that a 1e9 s step exhausts the integrator's step budget.
        assert lib.fmi2SetReal(c, vrs([lib.vr["q0[1]"]]), 1, reals([0.5])) == OK
    assert lib.fmi2EnterInitializationMode(c) == OK
    if state == "InitializationMode":
        return c
    assert lib.fmi2ExitInitializationMode(c) == OK
    if state == "StepFailed":
        assert lib.fmi2DoStep(c, 0.0, 1e9, 1) == DISCARD
        snapshot = C.c_void_p()
        assert lib.fmi2GetFMUstate(c, C.byref(snapshot)) == OK
        _failed_snapshots[id(lib)] = snapshot
    elif state == "Terminated":
        assert lib.fmi2Terminate(c) == OK
    return c


def call(lib, fmu, name, c, foreign_state):
    """Calls `name` on `c` with valid arguments."""
    read, write, integer, boolean = NAMES[fmu]
    real_out, int_out = (C.c_double * 1)(), (C.c_int * 1)()
    f = lib.f[name]
    if name == "fmi2SetDebugLogging":
        return f(c, 1, 0, None)
    if name == "fmi2SetupExperiment":
        return f(c, 0, 0.0, 0.0, 0, 0.0)
    if name in ("fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset"):
        return f(c)
    if name == "fmi2GetReal":
        return f(c, vrs([lib.vr[read]]), 1, real_out)
    if name == "fmi2GetInteger":
        return f(c, vrs([lib.vr[integer]]), 1, int_out)
    if name == "fmi2GetBoolean":
        return f(c, vrs([lib.vr[boolean]]), 1, int_out) if boolean else f(c, None, 0, None)
    if name in ("fmi2GetString", "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString"):
        return f(c, None, 0, None)
    if name == "fmi2SetReal":
        return f(c, vrs([lib.vr[write]]), 1, reals([0.5]))
    if name == "fmi2GetFMUstate":
        s = C.c_void_p()
        status = f(c, C.byref(s))
        if status == OK:
            lib.fmi2FreeFMUstate(c, C.byref(s))
        return status
    if name == "fmi2SetFMUstate":
        return f(c, foreign_state)
    if name == "fmi2FreeFMUstate":
        s = C.c_void_p()
        lib.fmi2DeSerializeFMUstate(c, *serialized(lib, foreign_state), C.byref(s))
        return f(c, C.byref(s))
    if name == "fmi2SerializedFMUstateSize":
        return f(c, foreign_state, C.byref(C.c_size_t()))
    if name == "fmi2SerializeFMUstate":
        buf, size = serialized(lib, foreign_state)
        return f(c, foreign_state, C.create_string_buffer(size), size)
    if name == "fmi2DeSerializeFMUstate":
        s = C.c_void_p()
        status = f(c, *serialized(lib, foreign_state), C.byref(s))
        if status == OK:
            lib.fmi2FreeFMUstate(c, C.byref(s))
        return status
    if name == "fmi2GetDirectionalDerivative":
        v = vrs([lib.vr[read]])
        return f(c, v, 1, vrs([lib.vr[write]]), 1, reals([1.0]), real_out)
    if name == "fmi2SetRealInputDerivatives":
        return f(c, vrs([lib.vr[write]]), 1, ints([1]), reals([1.0]))
    if name == "fmi2GetRealOutputDerivatives":
        return f(c, vrs([lib.vr[read]]), 1, ints([1]), real_out)
    if name == "fmi2DoStep":
        return f(c, 0.0, 1e-3, 1)
    if name == "fmi2CancelStep":
        return f(c)
    if name == "fmi2GetStatus":
        return f(c, DO_STEP_STATUS, int_out)
    if name == "fmi2GetRealStatus":
        return f(c, LAST_SUCCESSFUL_TIME, real_out)
    if name == "fmi2GetIntegerStatus":
        return f(c, PENDING_STATUS, int_out)
    if name == "fmi2GetBooleanStatus":
        return f(c, TERMINATED, int_out)
    if name == "fmi2GetStringStatus":
        return f(c, PENDING_STATUS, (C.c_char_p * 1)())
    raise AssertionError(name)


_serialized_cache = {}


def serialized(lib, state):
    key = (id(lib), state.value)
    if key not in _serialized_cache:
        helper = lib.instantiate()
        size = C.c_size_t()
        assert lib.fmi2SerializedFMUstateSize(helper, state, C.byref(size)) == OK
        buf = C.create_string_buffer(size.value)
        assert lib.fmi2SerializeFMUstate(helper, state, buf, size.value) == OK
        lib.fmi2FreeInstance(helper)
        _serialized_cache[key] = (buf, size.value)
    return _serialized_cache[key]


@pytest.fixture(scope="module", params=[PLANT, CONTROLLER], ids=["ArmPlant", "SdreController"])
def library(request):
    lib = Library(require(request.param))
    donor = enter(lib, "StepComplete")
    state = C.c_void_p()
    assert lib.fmi2GetFMUstate(donor, C.byref(state)) == OK
    yield request.param, lib, state
    lib.fmi2FreeFMUstate(donor, C.byref(state))
    lib.fmi2FreeInstance(donor)


STATES = ["Instantiated", "InitializationMode", "StepComplete", "StepFailed", "Terminated"]


@pytest.mark.parametrize("state", STATES)
def test_every_function_in_every_state(library, state):
    fmu, lib, foreign_state = library
    if state == "StepFailed" and fmu == CONTROLLER:
        pytest.skip("no argument drives the controller into StepFailed (its step does not fail)")
    checked = 0
    for name, allowed in ALLOWED.items():
        c = enter(lib, state)
        lib.messages.clear()
        status = call(lib, fmu, name, c, foreign_state)
        if state in allowed:
            expected, why = NOT_OK_WHEN_ALLOWED.get(name, (OK, None))
            assert status == expected, f"{name} in {state}: {status} ({lib.last_message()})"
            if why:
                assert why in lib.last_message() or status == DISCARD, f"{name}: {lib.last_message()}"
        else:
            assert status == ERROR, f"{name} in {state} must be refused, got {status}"
            assert f"{name}: illegal call in state {state}" in lib.last_message(), lib.messages
        lib.fmi2FreeInstance(c)
        checked += 1
    assert checked == len(ALLOWED)


@pytest.mark.parametrize("state", STATES)
def test_free_instance_in_every_state(library, state):
    fmu, lib, _ = library
    if state == "StepFailed" and fmu == CONTROLLER:
        pytest.skip("not reachable for the controller")
    c = enter(lib, state)
    lib.fmi2FreeInstance(c)  # must not crash or leak (the valgrind test counts leaks)


def test_class_functions(library):
    _, lib, _ = library
    assert lib.fmi2GetVersion() == b"2.0"
    assert lib.fmi2GetTypesPlatform() == b"default"
