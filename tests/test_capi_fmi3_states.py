"""Every FMI 3.0 function called in every reachable state of each interface's state machine,
through the raw C API, against the state tables of FMI 3.0 (§3.2, §4.2, §5.2; the rules per
state as the standard words them, not the FMU's own masks)."""

import ctypes as C

import pytest
from capi.fmi3 import DISCARD, ERROR, OK, SIGNATURES, TYPES, Library, reals, vrs
from support import CONTROLLER3, PLANT3, require

ALL = {
    "Instantiated",
    "InitializationMode",
    "EventMode",
    "ContinuousTimeMode",
    "StepMode",
    "StepDiscarded",
    "ClockActivationMode",
    "Terminated",
}
GET = ALL
RUNNING = {"EventMode", "ContinuousTimeMode", "StepMode", "StepDiscarded", "ClockActivationMode"}
SET = {"Instantiated", "InitializationMode", *RUNNING} - {"StepDiscarded"}
DERIVATIVES = {"InitializationMode", "EventMode", "ContinuousTimeMode", "StepMode", "Terminated"}
FORMS = ("Decimal", "Fraction")
CLOCK_QUERY = {"InitializationMode", "EventMode", "StepMode", "ClockActivationMode"}
STATES_OF_ME = {"InitializationMode", "EventMode", "ContinuousTimeMode", "Terminated"}
ALLOWED = {
    "fmi3SetDebugLogging": ALL,
    "fmi3EnterInitializationMode": {"Instantiated"},
    "fmi3ExitInitializationMode": {"InitializationMode"},
    "fmi3EnterEventMode": {"ContinuousTimeMode", "StepMode"},
    "fmi3Terminate": RUNNING,
    "fmi3Reset": ALL,
    **{f"fmi3Get{t}": GET for t in [*TYPES, "Binary"]},
    **{f"fmi3Set{t}": SET for t in [*TYPES, "Binary"]},
    "fmi3GetClock": {"EventMode"},
    "fmi3SetClock": {"EventMode"},
    "fmi3GetNumberOfVariableDependencies": ALL,
    "fmi3GetVariableDependencies": ALL,
    **{
        f"fmi3{n}": ALL
        for n in [
            "GetFMUState",
            "SetFMUState",
            "FreeFMUState",
            "SerializedFMUStateSize",
            "SerializeFMUState",
            "DeserializeFMUState",
        ]
    },
    "fmi3GetDirectionalDerivative": DERIVATIVES,
    "fmi3GetAdjointDerivative": DERIVATIVES,
    "fmi3EnterConfigurationMode": {"Instantiated", "EventMode", "StepMode", "ClockActivationMode"},
    "fmi3ExitConfigurationMode": set(),  # Configuration Mode is never entered: no structural parameters
    **{f"fmi3{v}{w}{x}": CLOCK_QUERY for v in ("Get", "Set") for w in ("Interval", "Shift") for x in FORMS},
    "fmi3EvaluateDiscreteStates": {"EventMode"},
    "fmi3UpdateDiscreteStates": {"EventMode"},
    "fmi3EnterContinuousTimeMode": {"EventMode"},
    "fmi3CompletedIntegratorStep": {"ContinuousTimeMode"},
    "fmi3SetTime": {"EventMode", "ContinuousTimeMode"},
    "fmi3SetContinuousStates": {"ContinuousTimeMode"},
    "fmi3GetContinuousStateDerivatives": STATES_OF_ME,
    "fmi3GetEventIndicators": STATES_OF_ME,
    "fmi3GetContinuousStates": STATES_OF_ME,
    "fmi3GetNominalsOfContinuousStates": {"Instantiated", *STATES_OF_ME},
    "fmi3GetNumberOfEventIndicators": ALL,
    "fmi3GetNumberOfContinuousStates": ALL,
    "fmi3EnterStepMode": {"EventMode"},
    "fmi3GetOutputDerivatives": {"StepMode", "StepDiscarded", "Terminated"},
    "fmi3DoStep": {"StepMode"},
    "fmi3ActivateModelPartition": {"ClockActivationMode"},
}
ME_ONLY = {
    "fmi3EnterContinuousTimeMode",
    "fmi3SetTime",
    "fmi3GetContinuousStateDerivatives",
    "fmi3GetEventIndicators",
    "fmi3GetContinuousStates",
    "fmi3GetNominalsOfContinuousStates",
}


def refusal(name, fmu, interface, state):
    """What an allowed call with valid arguments says when it does not succeed: a capability the
    FMU declares it lacks, or a call of another interface (None: it succeeds)."""
    clocked = fmu == CONTROLLER3
    if name[7:] in (*TYPES, "Binary") and name[7:] not in ("Float64", "Int32", "Boolean"):
        return "variables)"  # "... (this FMU has no Float32 variables)"
    if name in ("fmi3GetNumberOfVariableDependencies", "fmi3GetVariableDependencies"):
        return "not provided"
    if name in ("fmi3GetDirectionalDerivative", "fmi3GetAdjointDerivative", "fmi3EvaluateDiscreteStates"):
        return "not provided"
    if name == "fmi3EnterConfigurationMode":
        return "no structural parameters"
    if name.endswith("Fraction"):
        return "supportsFraction = false"
    if name in ("fmi3SetIntervalDecimal", "fmi3SetShiftDecimal"):
        return "set sample_time instead" if clocked else "no clocks"
    if name in ("fmi3GetClock", "fmi3SetClock", "fmi3GetIntervalDecimal", "fmi3GetShiftDecimal"):
        return None if clocked else "is not a Clock"
    if name == "fmi3GetOutputDerivatives":
        return "maxOutputDerivativeOrder = 0"
    if name == "fmi3EnterEventMode" and interface == "CoSimulation":
        return "eventModeUsed = false"
    if name in ME_ONLY and interface != "ModelExchange":
        return "ModelExchange function"
    if name == "fmi3EnterStepMode" and interface != "CoSimulation":
        return "CoSimulation function"
    return None


# (FMU, interface, Event Mode used, state): every state each interface reaches.
CASES = [
    *[(PLANT3, "CoSimulation", False, s) for s in ("Instantiated", "InitializationMode", "StepMode")],
    *[(PLANT3, "CoSimulation", False, s) for s in ("StepDiscarded", "Terminated")],
    (PLANT3, "CoSimulation", True, "EventMode"),
    *[(PLANT3, "ModelExchange", False, s) for s in ("Instantiated", "InitializationMode", "EventMode")],
    *[(PLANT3, "ModelExchange", False, s) for s in ("ContinuousTimeMode", "Terminated")],
    *[(CONTROLLER3, "CoSimulation", False, s) for s in ("Instantiated", "InitializationMode", "StepMode")],
    (CONTROLLER3, "CoSimulation", False, "Terminated"),
    (CONTROLLER3, "CoSimulation", True, "EventMode"),
    *[(CONTROLLER3, "ScheduledExecution", False, s) for s in ("Instantiated", "InitializationMode")],
    *[(CONTROLLER3, "ScheduledExecution", False, s) for s in ("ClockActivationMode", "Terminated")],
]


_discarded = {}


def enter(lib, interface, events, state):
    c = lib.instantiate(interface, event_mode_used=events)
    assert c, lib.messages
    if state == "Instantiated":
        return c
    if state == "StepDiscarded" and id(lib) in _discarded:
        # Reaching it takes seconds of integration; restore a snapshot of it instead.
        assert lib.fmi3SetFMUState(c, _discarded[id(lib)]) == OK
        return c
    if state == "StepDiscarded":
        # Away from rest, so that a 1e9 s step exhausts the integrator's step budget.
        assert lib.fmi3SetFloat64(c, vrs([lib.vr["q0"]]), 1, reals([0.5, 0, 0]), 3) == OK
    assert lib.fmi3EnterInitializationMode(c, False, 0.0, 0.0, False, 0.0) == OK
    if state == "InitializationMode":
        return c
    assert lib.fmi3ExitInitializationMode(c) == OK
    flags = [C.c_bool() for _ in range(4)]
    if state == "ContinuousTimeMode":
        assert lib.fmi3EnterContinuousTimeMode(c) == OK
    elif state == "StepDiscarded":
        assert lib.fmi3DoStep(c, 0.0, 1e9, True, *map(C.byref, flags[:3]), C.byref(C.c_double())) == DISCARD
        snapshot = C.c_void_p()
        assert lib.fmi3GetFMUState(c, C.byref(snapshot)) == OK
        _discarded[id(lib)] = snapshot
    elif state == "Terminated":
        assert lib.fmi3Terminate(c) == OK
    return c


def call(lib, name, c, foreign_state):
    """Calls `name` on `c` with valid arguments."""
    f = lib.f[name]
    b = [C.c_bool() for _ in range(5)]
    d, n = C.c_double(), C.c_size_t()
    clock = vrs(lib.clocks or [1])
    if name == "fmi3SetDebugLogging":
        return f(c, True, 0, None)
    if name == "fmi3EnterInitializationMode":
        return f(c, False, 0.0, 0.0, False, 0.0)
    if SIGNATURES[name][1] == [C.c_void_p]:
        return f(c)
    if name in ("fmi3GetFloat64", "fmi3SetFloat64"):
        # An input both FMUs have in every mode: q_meas of the controller, V of the plant.
        var = "V" if "V" in lib.vr and lib.md.modelName == "ArmPlant" else "q_meas"
        return f(c, vrs([lib.vr[var]]), 1, reals([0.1, 0.2, 0.3]), 3)
    if name in ("fmi3GetInt32", "fmi3SetInt32", "fmi3GetBoolean", "fmi3SetBoolean"):
        return f(c, None, 0, None, 0)
    if name.startswith(("fmi3Get", "fmi3Set")) and name[7:] in [*TYPES, "Binary"]:
        first = vrs([lib.vr["time"] + 1])
        return f(c, first, 1, None, None, 1) if name.endswith("Binary") else f(c, first, 1, None, 1)
    if name in ("fmi3GetClock", "fmi3SetClock"):
        return f(c, clock, 1, C.byref(C.c_bool(True)))
    if name == "fmi3GetNumberOfVariableDependencies":
        return f(c, 1, C.byref(n))
    if name == "fmi3GetVariableDependencies":
        return f(c, 1, None, None, None, None, 0)
    if name == "fmi3GetFMUState":
        s = C.c_void_p()
        status = f(c, C.byref(s))
        if status == OK:
            lib.fmi3FreeFMUState(c, C.byref(s))
        return status
    if name == "fmi3SetFMUState":
        return f(c, foreign_state)
    if name == "fmi3FreeFMUState":
        s = C.c_void_p()
        assert lib.fmi3DeserializeFMUState(c, *serialized(lib, c, foreign_state), C.byref(s)) == OK
        return f(c, C.byref(s))
    if name == "fmi3SerializedFMUStateSize":
        return f(c, foreign_state, C.byref(n))
    if name == "fmi3SerializeFMUState":
        _, size = serialized(lib, c, foreign_state)
        return f(c, foreign_state, C.create_string_buffer(size), size)
    if name == "fmi3DeserializeFMUState":
        s = C.c_void_p()
        status = f(c, *serialized(lib, c, foreign_state), C.byref(s))
        if status == OK:
            lib.fmi3FreeFMUState(c, C.byref(s))
        return status
    if name in ("fmi3GetDirectionalDerivative", "fmi3GetAdjointDerivative"):
        return f(c, vrs([1]), 1, vrs([2]), 1, reals([1.0]), 1, reals([0.0]), 1)
    if name == "fmi3GetIntervalDecimal":
        return f(c, clock, 1, C.byref(d), C.byref(C.c_int()))
    if name in ("fmi3GetShiftDecimal", "fmi3SetIntervalDecimal", "fmi3SetShiftDecimal"):
        return f(c, clock, 1, C.byref(d))
    if name.endswith("Fraction"):
        u = [C.c_uint64(1), C.c_uint64(1)]
        extra = [C.byref(C.c_int())] if name == "fmi3GetIntervalFraction" else []
        return f(c, clock, 1, *map(C.byref, u), *extra)
    if name == "fmi3UpdateDiscreteStates":
        return f(c, *map(C.byref, b), C.byref(d))
    if name == "fmi3CompletedIntegratorStep":
        return f(c, True, C.byref(b[0]), C.byref(b[1]))
    if name == "fmi3SetTime":
        return f(c, 0.0)
    states = (C.c_double * 9)()
    if name in ("fmi3SetContinuousStates", "fmi3GetContinuousStateDerivatives", "fmi3GetContinuousStates"):
        return f(c, states, 9)
    if name == "fmi3GetNominalsOfContinuousStates":
        return f(c, states, 9)
    if name == "fmi3GetEventIndicators":
        return f(c, None, 0)
    if name in ("fmi3GetNumberOfEventIndicators", "fmi3GetNumberOfContinuousStates"):
        return f(c, C.byref(n))
    if name == "fmi3GetOutputDerivatives":
        return f(c, vrs([1]), 1, (C.c_int * 1)(1), reals([0.0]), 1)
    if name == "fmi3DoStep":
        return f(c, 0.0, 1e-3, True, *map(C.byref, b[:3]), C.byref(d))
    if name == "fmi3ActivateModelPartition":
        return f(c, clock[0], 0.0)
    raise AssertionError(name)


_serialized = {}


def serialized(lib, c, state):
    key = (id(lib), state.value)
    if key not in _serialized:
        size = C.c_size_t()
        assert lib.fmi3SerializedFMUStateSize(c, state, C.byref(size)) == OK
        buf = C.create_string_buffer(size.value)
        assert lib.fmi3SerializeFMUState(c, state, buf, size.value) == OK
        _serialized[key] = (buf, size.value)
    return _serialized[key]


@pytest.fixture(scope="module")
def libraries():
    """Each FMU's library, and a donor of a foreign FMU state per interface (taken in the state it
    runs in: a state of another interface's run is refused, tested below)."""
    out = {fmu: (Library(require(fmu)), {}) for fmu in (PLANT3, CONTROLLER3)}
    yield out
    for lib, donors in out.values():
        for donor, state in donors.values():
            lib.fmi3FreeFMUState(donor, C.byref(state))
            lib.fmi3FreeInstance(donor)


def foreign_state(libraries, fmu, interface, events):
    lib, donors = libraries[fmu]
    if (interface, events) not in donors:
        running = {"CoSimulation": "EventMode" if events else "StepMode", "ModelExchange": "EventMode"}
        donor = enter(lib, interface, events, running.get(interface, "ClockActivationMode"))
        state = C.c_void_p()
        assert lib.fmi3GetFMUState(donor, C.byref(state)) == OK
        donors[(interface, events)] = (donor, state)
    return lib, donors[(interface, events)][1]


@pytest.mark.parametrize(
    "fmu, interface, events, state",
    CASES,
    ids=[f"{f.stem}-{i}{'-events' if e else ''}-{s}" for f, i, e, s in CASES],
)
def test_every_function_in_every_state(libraries, fmu, interface, events, state):
    lib, foreign = foreign_state(libraries, fmu, interface, events)
    names = [n for n in SIGNATURES if n not in ("fmi3GetVersion", "fmi3FreeInstance") and "Instant" not in n]
    assert len(names) == 70 and set(names) == set(ALLOWED)
    for name in names:
        c = enter(lib, interface, events, state)
        lib.messages.clear()
        status = call(lib, name, c, foreign)
        if state in ALLOWED[name]:
            why = refusal(name, fmu, interface, state)
            expected = OK if why is None else ERROR
            assert status == expected, f"{name} in {state}: {status} ({lib.last_message()})"
            if why:
                assert why in lib.last_message(), f"{name} in {state}: {lib.last_message()}"
        else:
            assert status == ERROR, f"{name} in {state} must be refused, got {status}"
            assert f"{name}: illegal call in state {state}" in lib.last_message(), lib.messages
        lib.fmi3FreeInstance(c)


def test_a_state_of_another_interface_is_refused(libraries):
    lib, step_mode_state = foreign_state(libraries, PLANT3, "CoSimulation", False)
    c = lib.instantiate("ModelExchange")
    lib.messages.clear()
    assert lib.fmi3SetFMUState(c, step_mode_state) == ERROR
    assert "taken in StepMode, a state this ModelExchange instance does not have" in lib.last_message()
    lib.fmi3FreeInstance(c)


def test_class_function_and_instantiation_refusals(libraries):
    lib, _ = libraries[PLANT3]
    assert lib.fmi3GetVersion() == b"3.0"
    lib.messages.clear()
    assert not lib.instantiate("CoSimulation", token=b"{not-ours}")
    assert "does not match" in lib.last_message()
    assert not lib.instantiate("ScheduledExecution")
    assert "no Scheduled Execution interface" in lib.last_message()
    assert not lib.instantiate("CoSimulation", name=b"")
    assert "instanceName" in lib.last_message()
    ctrl, _ = libraries[CONTROLLER3]
    assert not ctrl.instantiate("ModelExchange")
    assert "no Model Exchange interface" in ctrl.last_message()
    lib.fmi3FreeInstance(None)  # must not crash
