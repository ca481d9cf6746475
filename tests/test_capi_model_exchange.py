"""ArmPlant's Model Exchange interface through the raw C API: the functions of FMI 2.0 §3.2 in
every state of the ME state machine (table of §3.2.3), and a hand-written explicit-Euler master
that must follow the Co-Simulation result."""

import ctypes as C

import pytest
from capi.fmi2 import ERROR, ME, OK, Library, reals, vrs
from support import CONTROLLER, PLANT, require

NX = 9
ME_STATES = ["Instantiated", "InitializationMode", "EventMode", "ContinuousTimeMode", "Terminated"]
ALLOWED = {
    "fmi2SetTime": {"EventMode", "ContinuousTimeMode"},
    "fmi2SetContinuousStates": {"ContinuousTimeMode"},
    "fmi2GetDerivatives": {"EventMode", "ContinuousTimeMode", "Terminated"},
    "fmi2GetContinuousStates": {"InitializationMode", "EventMode", "ContinuousTimeMode", "Terminated"},
    "fmi2GetNominalsOfContinuousStates": {"Instantiated", "EventMode", "ContinuousTimeMode", "Terminated"},
    "fmi2GetEventIndicators": {"InitializationMode", "EventMode", "ContinuousTimeMode", "Terminated"},
    "fmi2EnterEventMode": {"EventMode", "ContinuousTimeMode"},
    "fmi2NewDiscreteStates": {"EventMode"},
    "fmi2EnterContinuousTimeMode": {"EventMode"},
    "fmi2CompletedIntegratorStep": {"ContinuousTimeMode"},
    "fmi2DoStep": set(),
    "fmi2Terminate": {"EventMode", "ContinuousTimeMode"},
}


def enter(lib, state):
    c = lib.instantiate(kind=ME)
    assert c
    steps = ["InitializationMode", "EventMode", "ContinuousTimeMode", "Terminated"]
    for s in steps[: steps.index(state) + 1] if state in steps else []:
        if s == "InitializationMode":
            assert lib.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == OK
            assert lib.fmi2EnterInitializationMode(c) == OK
        elif s == "EventMode":
            assert lib.fmi2ExitInitializationMode(c) == OK
        elif s == "ContinuousTimeMode":
            assert lib.fmi2EnterContinuousTimeMode(c) == OK
        else:
            assert lib.fmi2Terminate(c) == OK
    return c


def call(lib, name, c):
    x = (C.c_double * NX)()
    enter_event, terminate = C.c_int(), C.c_int()
    f = lib.f[name]
    if name == "fmi2SetTime":
        return f(c, 0.0)
    if name == "fmi2SetContinuousStates":
        return f(c, reals([0.1] * NX), NX)
    if name in ("fmi2GetDerivatives", "fmi2GetContinuousStates", "fmi2GetNominalsOfContinuousStates"):
        return f(c, x, NX)
    if name == "fmi2GetEventIndicators":
        return f(c, None, 0)
    if name == "fmi2NewDiscreteStates":
        return f(c, C.cast(C.create_string_buffer(64), C.c_void_p))
    if name == "fmi2CompletedIntegratorStep":
        return f(c, 1, C.byref(enter_event), C.byref(terminate))
    if name == "fmi2DoStep":
        return f(c, 0.0, 1e-3, 1)
    return f(c)


@pytest.mark.parametrize("state", ME_STATES)
def test_me_functions_in_every_me_state(state):
    lib = Library(require(PLANT))
    for name, allowed in ALLOWED.items():
        c = enter(lib, state)
        status = call(lib, name, c)
        if state in allowed:
            assert status == OK, f"{name} in {state}: {status} {lib.last_message()}"
        else:
            assert status == ERROR, f"{name} in {state} must be refused"
            assert "illegal call" in lib.last_message()
        lib.fmi2FreeInstance(c)


def test_bad_me_arguments_are_refused():
    lib = Library(require(PLANT))
    c = enter(lib, "ContinuousTimeMode")
    x = (C.c_double * NX)()
    assert lib.fmi2GetContinuousStates(c, x, NX) == OK
    before = list(x)
    assert lib.fmi2SetContinuousStates(c, reals([0.1] * 8 + [float("nan")]), NX) == ERROR
    assert "not finite" in lib.last_message()
    assert lib.fmi2SetContinuousStates(c, reals([0.1] * 4), 4) == ERROR
    assert "nx = 4" in lib.last_message()
    assert lib.fmi2GetEventIndicators(c, x, 2) == ERROR
    assert lib.fmi2GetDerivatives(c, None, NX) == ERROR
    assert lib.fmi2GetContinuousStates(c, x, NX) == OK and list(x) == before
    lib.fmi2FreeInstance(c)


def test_controller_is_co_simulation_only():
    lib = Library(require(CONTROLLER))
    assert not lib.instantiate(kind=ME)
    assert "is a Co-Simulation FMU" in lib.last_message()


def test_explicit_euler_master_follows_co_simulation():
    """A minimal ME master (explicit Euler, 1e-5 s) against the CS result at 0.2 s."""
    lib = Library(require(PLANT))
    tau = vrs([lib.vr["tau[1]"], lib.vr["actuator_mode"]])
    results = {}
    for kind in (ME, 1):
        c = lib.instantiate(kind=kind)
        assert lib.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == OK
        assert lib.fmi2SetInteger(c, vrs([lib.vr["actuator_mode"]]), 1, (C.c_int * 1)(1)) == OK
        assert lib.fmi2SetReal(c, tau, 1, reals([0.2])) == OK
        assert lib.fmi2EnterInitializationMode(c) == OK
        assert lib.fmi2ExitInitializationMode(c) == OK
        if kind == ME:
            assert lib.fmi2EnterContinuousTimeMode(c) == OK
            x, dx = (C.c_double * NX)(), (C.c_double * NX)()
            h = 1e-5
            assert lib.fmi2GetContinuousStates(c, x, NX) == OK
            for k in range(20000):
                assert lib.fmi2SetTime(c, k * h) == OK
                assert lib.fmi2GetDerivatives(c, dx, NX) == OK
                x = reals([x[i] + h * dx[i] for i in range(NX)])
                assert lib.fmi2SetContinuousStates(c, x, NX) == OK
        else:
            assert lib.fmi2DoStep(c, 0.0, 0.2, 1) == OK
        out = (C.c_double * 1)()
        assert lib.fmi2GetReal(c, vrs([lib.vr["q[1]"]]), 1, out) == OK
        results[kind] = out[0]
        lib.fmi2FreeInstance(c)
    print(f"q1(0.2 s): ME/Euler {results[ME]:.6f}, CS {results[1]:.6f}")
    assert results[ME] == pytest.approx(results[1], abs=1e-4)
    assert abs(results[1]) > 1e-3
