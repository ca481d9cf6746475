"""A seeded random call-sequence fuzzer for the FMI 2.0 C API of both FMUs, in both interfaces:
Co-Simulation, and Model Exchange for an FMU whose modelDescription.xml has <ModelExchange> (the
plant), its instances mixed.

It keeps its own model of each instance's state (the tables of FMI 2.0 §4.2.4 for Co-Simulation, as
in tests/test_capi_states.py, and §3.2.3 for Model Exchange) and checks every returned status
against it: a call the state does not allow must return fmi2Error with an "illegal call" message
and change nothing (a function of the other interface is allowed in no state); an allowed call
with bad arguments must return fmi2Error and change nothing; an allowed call with good arguments
must succeed (doStep may also return fmi2Discard, or fmi2Error for a model failure, which move
the instance to StepFailed or Error). Model Exchange's values are checked too: the continuous
states read are those set (or restored with an FMU state), agree with the state variables and
with the derivatives of those that are states themselves, the derivatives are finite and agree
with the derivative variables, and a time set is the time an FMU state of it carries. A crash
ends the process, and so the test.

Usage: PYTHONPATH=.. ../.venv/bin/python -m capi.fuzz --calls 1000000 --seed 7   (from tests/)
"""

from __future__ import annotations

import argparse
import ctypes as C
import math
import random
import sys
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from test_capi_states import ALLOWED  # noqa: E402

from capi.fmi2 import (  # noqa: E402
    CS,
    DISCARD,
    ERROR,
    LAST_SUCCESSFUL_TIME,
    ME,
    OK,
    TERMINATED,
    Library,
    ints,
    reals,
    vrs,
)

ERROR_STATE_ALLOWED = {
    "fmi2SetDebugLogging", "fmi2Reset", "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString",
    "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate", "fmi2GetDirectionalDerivative",
    "fmi2GetRealOutputDerivatives",
}  # fmt: skip
BAD_VALUES = [math.nan, math.inf, -math.inf]

# FMI 2.0 §3.2.3, Model Exchange: the states in which each function may be called. A function not
# listed, one of Co-Simulation's own (fmi2SetRealInputDerivatives, fmi2GetRealOutputDerivatives,
# fmi2DoStep, fmi2CancelStep, the status functions), is allowed in none; nor is one of Model
# Exchange's own in any state of a Co-Simulation instance.
_ME_ALL = {"Instantiated", "InitializationMode", "EventMode", "ContinuousTimeMode", "Terminated"}
_ME_GET = {"InitializationMode", "EventMode", "ContinuousTimeMode", "Terminated"}
_ME_RUNNING = {"EventMode", "ContinuousTimeMode"}
ME_ALLOWED = {
    "fmi2SetDebugLogging": _ME_ALL,
    "fmi2SetupExperiment": {"Instantiated"},
    "fmi2EnterInitializationMode": {"Instantiated"},
    "fmi2ExitInitializationMode": {"InitializationMode"},
    "fmi2Terminate": _ME_RUNNING,
    "fmi2Reset": _ME_ALL,
    **dict.fromkeys(["fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString"], _ME_GET),
    # Real inputs are continuous (footnote 5: only those in Continuous-Time Mode); the others are
    # discrete, set in Event Mode at the latest.
    "fmi2SetReal": {"Instantiated", "InitializationMode", *_ME_RUNNING},
    **dict.fromkeys(
        ["fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString"],
        {"Instantiated", "InitializationMode", "EventMode"},
    ),
    **dict.fromkeys(
        ["fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize",
         "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate"],
        _ME_ALL,
    ),
    "fmi2GetDirectionalDerivative": _ME_GET,
    "fmi2EnterEventMode": _ME_RUNNING,
    "fmi2NewDiscreteStates": {"EventMode"},
    "fmi2EnterContinuousTimeMode": {"EventMode"},
    "fmi2CompletedIntegratorStep": {"ContinuousTimeMode"},
    "fmi2SetTime": _ME_RUNNING,
    "fmi2SetContinuousStates": {"ContinuousTimeMode"},
    "fmi2GetEventIndicators": _ME_GET,
    "fmi2GetContinuousStates": _ME_GET,
    "fmi2GetDerivatives": {*_ME_RUNNING, "Terminated"},
    "fmi2GetNominalsOfContinuousStates": {"Instantiated", *_ME_RUNNING, "Terminated"},
}  # fmt: skip
# The Error state of Model Exchange (footnote 7: the values are for debugging only).
ME_ERROR_STATE_ALLOWED = (ERROR_STATE_ALLOWED - {"fmi2GetRealOutputDerivatives"}) | {
    "fmi2GetEventIndicators", "fmi2GetContinuousStates", "fmi2GetDerivatives",
    "fmi2GetNominalsOfContinuousStates",
}  # fmt: skip
ME_ONLY = set(ME_ALLOWED) - set(ALLOWED)
# The Model Exchange states in which the fuzzer keeps track of the continuous states (in
# Initialization Mode they follow from the parameters).
TRACKED = {"EventMode", "ContinuousTimeMode", "Terminated"}


def allowed(name, mode):
    """FMI 2.0 Co-Simulation (§4.2.4): whether `name` may be called in `mode`."""
    return name in ERROR_STATE_ALLOWED if mode == "Error" else mode in ALLOWED.get(name, ())


def me_allowed(name, mode):
    """FMI 2.0 Model Exchange (§3.2.3): whether `name` may be called in `mode`."""
    return name in ME_ERROR_STATE_ALLOWED if mode == "Error" else mode in ME_ALLOWED.get(name, ())


class Instance:
    """The fuzzer's model of one (Co-Simulation) instance."""

    interface = "CoSimulation"
    MODES = {"Instantiated", "InitializationMode", "StepComplete", "StepFailed", "Terminated", "Error"}
    AFTER_INIT = "StepComplete"

    def __init__(self, c):
        self.c = c
        self.reset()

    def reset(self):
        self.mode = "Instantiated"
        self.time = 0.0
        self.bad_params: set[str] = set()
        # The continuous states, where known (set, read, or restored: Model Exchange).
        self.x: tuple | None = None
        # Whether the time is one fmi2SetTime set (Model Exchange, or an FMU state of it).
        self.time_set = False

    def snapshot(self) -> tuple:
        """What an FMU state taken now holds, in the model (the state first)."""
        return (self.mode, self.time, frozenset(self.bad_params), self.x, self.time_set)

    def restore(self, snap: tuple):
        self.mode, self.time, bad, self.x, self.time_set = snap
        self.bad_params = set(bad)

    def has_mode(self, mode: str) -> bool:
        """Whether this instance's interface has the state (an FMU state of an instance of the
        other interface may be in a state this one never enters)."""
        return mode in self.MODES

    def permits(self, name: str, allowed) -> bool:
        """Whether the standard allows `name` in this instance's state, by the fuzzer's table
        `allowed(name, mode)`."""
        return allowed(name, self.mode)

    def owns(self, name: str) -> bool:
        """Whether `name` is a function of this instance's interface (one of the other is refused
        in every state, for that rather than for the state)."""
        return name not in ME_ONLY


class MeInstance(Instance):
    """The fuzzer's model of one Model Exchange instance (FMI 2.0 §3.2.3)."""

    interface = "ModelExchange"
    MODES = {"Instantiated", "InitializationMode", "EventMode", "ContinuousTimeMode", "Terminated", "Error"}
    AFTER_INIT = "EventMode"

    def permits(self, name, allowed):
        return me_allowed(name, self.mode)

    def owns(self, name):
        return name in ME_ALLOWED


class EventInfo(C.Structure):
    _fields_ = [
        ("newDiscreteStatesNeeded", C.c_int),
        ("terminateSimulation", C.c_int),
        ("nominalsOfContinuousStatesChanged", C.c_int),
        ("valuesOfContinuousStatesChanged", C.c_int),
        ("nextEventTimeDefined", C.c_int),
        ("nextEventTime", C.c_double),
    ]


class Fuzzer:
    """The FMI 2.0 fuzzer of one FMU; `step` makes one random call and checks it."""

    allowed = staticmethod(allowed)
    # The FMU-state functions and fmi2FreeInstance, by role.
    STATE = {
        "get": "fmi2GetFMUstate", "set": "fmi2SetFMUstate", "free": "fmi2FreeFMUstate",
        "size": "fmi2SerializedFMUstateSize", "serialize": "fmi2SerializeFMUstate",
        "deserialize": "fmi2DeSerializeFMUstate", "free instance": "fmi2FreeInstance",
    }  # fmt: skip
    ME_SHARE = 0.4  # of the instances of an FMU with Model Exchange

    def __init__(self, lib: Library, rng: random.Random, params: dict):
        self.lib, self.rng = lib, rng
        self.instances: list[Instance] = []
        self.states: list[tuple[C.c_void_p, tuple]] = []
        self.vars = {v.name: v for v in lib.md.modelVariables}
        self.by_vr = {v.valueReference: v for v in lib.md.modelVariables}
        self.params = params  # name -> (good values, bad values)
        self.counts: Counter = Counter()
        self.vrs_of: dict[str, tuple[list[str], list[int]]] = {}
        md = lib.md
        self.has_me = md.modelExchange is not None
        self.nx, self.ni = md.numberOfContinuousStates, md.numberOfEventIndicators
        # ModelStructure/Derivatives: the k-th continuous state is the variable the k-th
        # derivative is the derivative of.
        derivatives = [d.variable for d in md.derivatives]
        self.derivative_vrs = [d.valueReference for d in derivatives]
        self.state_vrs = [
            getattr(getattr(d, "derivative", None), "valueReference", None) for d in derivatives
        ]
        self.state_index = {vr: k for k, vr in enumerate(self.state_vrs)}

    def expect(self, name, status, ok_status, inst, bad_args=False):
        """Checks a call's status; returns True if the call took effect."""
        self.counts[name] += 1
        msg = self.lib.last_message()
        if not inst.permits(name, self.allowed):
            where = f"{name} in {inst.mode} of a {inst.interface} instance"
            assert status == ERROR, f"{where}: status {status} ({msg})"
            if inst.owns(name):
                assert "illegal call" in msg, f"{where}: {msg}"
            else:  # a function of the other interface, refused for that whatever the state
                assert msg, f"{where}: refused without a message"
            return False
        if bad_args:
            assert status == ERROR, (
                f"{name} with bad arguments in {inst.mode}: status {status} ({msg}) {inst.bad_params}"
            )
            return False
        assert status == ok_status, f"{name} in {inst.mode}: status {status} ({msg})"
        return True

    def pick(self):
        return self.rng.choice(self.instances) if self.instances else None

    def random_vrs(self, kind):
        """A few value references: mostly of `kind`, sometimes wrong or unknown."""
        if kind not in self.vrs_of:  # the variables of `kind`, and the references of the others
            self.vrs_of[kind] = (
                [n for n, v in self.vars.items() if v.type == kind],
                [v.valueReference for v in self.vars.values() if v.type != kind],
            )
        names, other = self.vrs_of[kind]
        out, bad = [], False
        for _ in range(self.rng.randint(0, 4)):
            r = self.rng.random()
            if r < 0.85 and names:
                out.append(self.vars[self.rng.choice(names)].valueReference)
            elif r < 0.95:
                if other:
                    out.append(self.rng.choice(other))
                    bad = True
            else:
                out.append(self.rng.choice([len(self.vars) + 5, 2**31, 2**32 - 1]))
                bad = True
        if kind == "String" and out:
            bad = True
        return out, bad

    def settable(self, var, mode):
        if var.causality == "input":
            return True
        if var.causality == "parameter":
            return mode in ("Instantiated", "InitializationMode")
        return False

    def read_reals(self, inst, refs) -> list[float]:
        """The Real values of `refs`, read for a check (the state allows fmi2GetReal)."""
        out = (C.c_double * max(1, len(refs)))()
        status = self.lib.fmi2GetReal(inst.c, vrs(refs), len(refs), out)
        assert status == OK, f"fmi2GetReal in {inst.mode}: {status} ({self.lib.last_message()})"
        self.counts["fmi2GetReal"] += 1
        return list(out[: len(refs)])

    # --- operations ---------------------------------------------------------------------------
    def op_instantiate(self):
        lib, rng = self.lib, self.rng
        if len(self.instances) >= 4:
            return self.op_free()
        me = self.has_me and rng.random() < self.ME_SHARE
        flaw = rng.choice([None] * 6 + ["guid", "type", "name", "callbacks"])
        kind = ME if me else CS
        if flaw == "type":
            # 5 is no fmi2Type; fmi2ModelExchange is none of an FMU without <ModelExchange>.
            kind = 5 if self.has_me or rng.random() < 0.5 else ME
        c = lib.instantiate(
            name=b"" if flaw == "name" else b"fuzz",
            kind=kind,
            guid=b"{bogus}" if flaw == "guid" else None,
            callbacks=flaw != "callbacks",
        )
        self.counts["fmi2Instantiate"] += 1
        if flaw:
            assert not c, f"instantiate with a bad {flaw} (fmuType {kind}) must return NULL"
        else:
            assert c, lib.messages
            self.instances.append(MeInstance(c) if me else Instance(c))
            self.counts["ME instances" if me else "CS instances"] += 1

    def op_free(self):
        inst = self.pick()
        if inst:
            self.lib.fmi2FreeInstance(inst.c)
            self.instances.remove(inst)
            self.counts["fmi2FreeInstance"] += 1

    def op_setup(self, inst):
        start = self.rng.choice([0.0, 0.0, 1.5, math.nan])
        status = self.lib.fmi2SetupExperiment(inst.c, 0, 0.0, start, 0, 0.0)
        if self.expect("fmi2SetupExperiment", status, OK, inst, bad_args=math.isnan(start)):
            inst.time, inst.time_set = start, False

    def op_enter(self, inst):
        if self.expect("fmi2EnterInitializationMode", self.lib.fmi2EnterInitializationMode(inst.c), OK, inst):
            inst.mode = "InitializationMode"

    def op_exit(self, inst):
        status = self.lib.fmi2ExitInitializationMode(inst.c)
        if self.expect("fmi2ExitInitializationMode", status, OK, inst, bad_args=bool(inst.bad_params)):
            inst.mode, inst.x = inst.AFTER_INIT, None

    def op_terminate(self, inst):
        if self.expect("fmi2Terminate", self.lib.fmi2Terminate(inst.c), OK, inst):
            inst.mode = "Terminated"
            if inst.time_set:
                self.read_back_time(inst)

    def read_back_time(self, inst):
        """The time fmi2SetTime set, read where FMI 2.0 has it: fmi2LastSuccessfulTime of a
        Co-Simulation instance given this one's FMU state (taken in Terminated, a state of both
        interfaces)."""
        lib, others = self.lib, [i for i in self.instances if i.interface == "CoSimulation"]
        if not others:
            return
        other, s, t = self.rng.choice(others), C.c_void_p(), C.c_double()
        assert self.expect("fmi2GetFMUstate", lib.fmi2GetFMUstate(inst.c, C.byref(s)), OK, inst)
        self.states.append((s, inst.snapshot()))
        assert self.expect("fmi2SetFMUstate", lib.fmi2SetFMUstate(other.c, s), OK, other)
        other.restore(inst.snapshot())
        status = lib.fmi2GetRealStatus(other.c, LAST_SUCCESSFUL_TIME, C.byref(t))
        assert self.expect("fmi2GetRealStatus", status, OK, other)
        assert t.value == inst.time, f"time {inst.time} was set, the FMU state carries {t.value}"
        self.counts["ME times read back"] += 1

    def op_reset(self, inst):
        if self.expect("fmi2Reset", self.lib.fmi2Reset(inst.c), OK, inst):
            inst.reset()

    def op_get(self, inst):
        kind = self.rng.choice(["Real", "Integer", "Boolean", "String"])
        refs, bad = self.random_vrs(kind)
        if refs and self.rng.random() < 0.03:
            status, bad = self.lib.f[f"fmi2Get{kind}"](inst.c, None, len(refs), None), True
        else:
            buf = {"Real": C.c_double, "String": C.c_char_p}.get(kind, C.c_int) * max(1, len(refs))
            out = buf()
            status = self.lib.f[f"fmi2Get{kind}"](inst.c, vrs(refs), len(refs), out)
            if status == OK and kind == "Real":
                for vr, x in zip(refs, out[: len(refs)], strict=True):
                    assert self.by_vr[vr].causality != "output" or math.isfinite(x), (
                        f"output {self.by_vr[vr].name} = {x} in {inst.mode}"
                    )
                    # The state variables are the continuous states.
                    if inst.x is not None and inst.mode in TRACKED and vr in self.state_index:
                        k = self.state_index[vr]
                        assert x == inst.x[k], f"{self.by_vr[vr].name} = {x}, but x[{k}] = {inst.x[k]}"
                        self.counts["ME state variables checked"] += 1
        computed = [v for v in refs if v in self.by_vr and self.by_vr[v].causality in ("output", "local")]
        # In Initialization Mode the outputs (and the derivatives) are computed from the
        # parameters, so invalid ones fail.
        uncomputable = bool(computed) and inst.mode == "InitializationMode" and bool(inst.bad_params)
        self.expect(f"fmi2Get{kind}", status, OK, inst, bad_args=(bad and bool(refs)) or uncomputable)

    def op_set(self, inst):
        kind = self.rng.choice(["Real", "Real", "Integer", "Boolean"])
        refs, bad = self.random_vrs(kind)
        values, pending = [], {}
        for vr in refs:
            var = self.by_vr.get(vr)
            if var is None or var.type != kind:
                values.append(0)
                continue
            if not self.settable(var, inst.mode):
                bad = True
            if var.name in self.params:
                good, worse = self.params[var.name]
                value = self.rng.choice(good + worse)
                pending[var.name] = value in worse
            elif kind == "Real":
                value = self.rng.uniform(-2, 2) if var.causality == "input" else float(var.start or 0.0)
                if var.causality == "input" and self.rng.random() < 0.05:
                    value, bad = self.rng.choice(BAD_VALUES), True
                elif var.causality == "parameter":
                    value = float(var.start)
                    pending[var.name] = False
                    if self.rng.random() < 0.01:
                        value = math.nan
                        pending[var.name] = True
            elif kind == "Integer":
                value = int(var.start or 0)
            else:
                value = int(var.start == "true")
            values.append(value)
        arr = reals(values) if kind == "Real" else ints([int(v) for v in values])
        status = self.lib.f[f"fmi2Set{kind}"](inst.c, vrs(refs), len(refs), arr)
        if self.expect(f"fmi2Set{kind}", status, OK, inst, bad_args=bad and bool(refs)):
            for name, is_bad in pending.items():
                (inst.bad_params.add if is_bad else inst.bad_params.discard)(name)

    def op_step(self, inst):
        rng = self.rng
        h = rng.choice([1e-4, 1e-3, 1e-3, 1e-2, 0.1, 0.0, -1e-3, math.nan])
        t = inst.time if rng.random() < 0.9 else inst.time + 1.0
        bad = not (h > 0) or t != inst.time
        status = self.lib.fmi2DoStep(inst.c, t, h, 1)
        self.counts["fmi2DoStep"] += 1
        msg = self.lib.last_message()
        if not inst.permits("fmi2DoStep", self.allowed) or bad:
            assert status == ERROR, (
                f"doStep(t={t}, h={h}) in {inst.mode} of a {inst.interface} instance: {status}"
            )
            return
        inst.x, inst.time_set = None, False
        if status == OK:
            inst.time = t + h
            self.counts["successful steps"] += 1
        elif status == DISCARD:
            inst.mode = "StepFailed"
            got = C.c_double()
            assert self.lib.fmi2GetRealStatus(inst.c, LAST_SUCCESSFUL_TIME, C.byref(got)) == OK
            inst.time = got.value
        else:
            assert status == ERROR and "fmi2DoStep" in msg, (status, msg)
            inst.mode = "Error"

    def op_state(self, inst):
        """Takes, restores, serializes (intact or damaged) and frees FMU states."""
        lib, rng, f = self.lib, self.rng, self.STATE
        choice = rng.random()
        if choice < 0.4:
            s = C.c_void_p()
            if self.expect(f["get"], lib.f[f["get"]](inst.c, C.byref(s)), OK, inst):
                self.states.append((s, inst.snapshot()))
        elif choice < 0.7 and self.states:
            s, snap = rng.choice(self.states)
            bad = not inst.has_mode(snap[0])
            if self.expect(f["set"], lib.f[f["set"]](inst.c, s), OK, inst, bad_args=bad):
                inst.restore(snap)
        elif choice < 0.85 and self.states:
            s, snap = rng.choice(self.states)
            size = C.c_size_t()
            if not self.expect(f["size"], lib.f[f["size"]](inst.c, s, C.byref(size)), OK, inst):
                return
            buf = C.create_string_buffer(size.value)
            assert lib.f[f["serialize"]](inst.c, s, buf, size.value) == OK
            data = bytearray(buf.raw)
            damage = rng.choice([None, None, "flip", "cut"])
            if damage == "flip":
                data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
            elif damage == "cut":
                data = data[: rng.randrange(len(data))]
            out = C.c_void_p()
            status = lib.f[f["deserialize"]](inst.c, bytes(data), len(data), C.byref(out))
            self.counts[f["deserialize"]] += 1
            if damage:
                # A flipped bit in the payload is caught by the checksum; in the header by the checks.
                assert status == ERROR, f"damaged ({damage}) state accepted"
            else:
                assert status == OK
                self.states.append((out, snap))
        elif self.states:
            entry = rng.choice(self.states)
            if self.expect(f["free"], lib.f[f["free"]](inst.c, C.byref(entry[0])), OK, inst):
                self.states.remove(entry)

    def op_misc(self, inst):
        lib, rng = self.lib, self.rng
        name = rng.choice(
            ["fmi2GetRealStatus", "fmi2GetBooleanStatus", "fmi2CancelStep", "fmi2SetDebugLogging"]
        )
        if name == "fmi2GetRealStatus":
            out = C.c_double()
            status = lib.fmi2GetRealStatus(inst.c, LAST_SUCCESSFUL_TIME, C.byref(out))
            if self.expect(name, status, OK, inst):
                assert out.value == inst.time, f"fmi2LastSuccessfulTime {out.value}, not {inst.time}"
        elif name == "fmi2GetBooleanStatus":
            out = C.c_int()
            self.expect(name, lib.fmi2GetBooleanStatus(inst.c, TERMINATED, C.byref(out)), OK, inst)
        elif name == "fmi2CancelStep":
            self.expect(name, lib.fmi2CancelStep(inst.c), OK, inst)
        else:
            cats = rng.choice([[], [b"logEvents"], [b"noSuch"]])
            arr = (C.c_char_p * max(1, len(cats)))(*cats)
            status = lib.fmi2SetDebugLogging(inst.c, rng.randint(0, 1), len(cats), arr)
            self.expect(name, status, OK, inst, bad_args=cats == [b"noSuch"])

    # --- Model Exchange (FMI 2.0 §3.2) --------------------------------------------------------
    def random_states(self, n) -> list[float]:
        """`n` continuous states: mostly near the nominal 1, sometimes far from it."""
        scale = 2.0 if self.rng.random() < 0.9 else 100.0
        return [self.rng.uniform(-scale, scale) for _ in range(n)]

    def op_me_mode(self, inst):
        """Event Mode, Continuous-Time Mode, and the calls that go between them."""
        lib, rng = self.lib, self.rng
        name = rng.choice(
            ["fmi2EnterEventMode", "fmi2NewDiscreteStates"]
            + ["fmi2EnterContinuousTimeMode"] * 3
            + ["fmi2CompletedIntegratorStep"] * 2
        )
        if name == "fmi2EnterEventMode":
            if self.expect(name, lib.fmi2EnterEventMode(inst.c), OK, inst):
                inst.mode = "EventMode"
        elif name == "fmi2EnterContinuousTimeMode":
            if self.expect(name, lib.fmi2EnterContinuousTimeMode(inst.c), OK, inst):
                inst.mode = "ContinuousTimeMode"
        elif name == "fmi2NewDiscreteStates":
            info, null = EventInfo(), rng.random() < 0.05
            status = lib.fmi2NewDiscreteStates(inst.c, None if null else C.addressof(info))
            if self.expect(name, status, OK, inst, bad_args=null):
                # The FMU has no discrete states and no events: the iteration ends at once.
                assert not info.newDiscreteStatesNeeded and not info.terminateSimulation, "event iteration"
                if info.valuesOfContinuousStatesChanged:
                    inst.x = None
        else:
            enter, stop = C.c_int(7), C.c_int(7)
            null = rng.random() < 0.05
            pointers = (None, C.byref(stop)) if null else (C.byref(enter), C.byref(stop))
            status = lib.fmi2CompletedIntegratorStep(inst.c, 1, *pointers)
            if self.expect(name, status, OK, inst, bad_args=null):
                # No step events (numberOfEventIndicators = 0 and no time events).
                assert (enter.value, stop.value) == (0, 0), (enter.value, stop.value)

    def op_me_values(self, inst):
        """Time, continuous states, derivatives, event indicators and nominals, with the right
        or a wrong count (or NULL)."""
        lib, rng, nx = self.lib, self.rng, self.nx
        name = rng.choice(
            ["fmi2SetTime", "fmi2SetContinuousStates", "fmi2SetContinuousStates", "fmi2GetContinuousStates"]
            + ["fmi2GetContinuousStates", "fmi2GetDerivatives", "fmi2GetDerivatives"]
            + ["fmi2GetEventIndicators", "fmi2GetNominalsOfContinuousStates"]
        )
        right = self.ni if name == "fmi2GetEventIndicators" else nx
        n = right if rng.random() < 0.9 else max(0, right + rng.choice([-1, 1]))
        null = n > 0 and rng.random() < 0.02
        bad = n != right or null
        if name == "fmi2SetTime":
            t = rng.choice([inst.time, inst.time + 1e-3, inst.time + 0.25, math.nan, math.inf])
            if self.expect(name, lib.fmi2SetTime(inst.c, t), OK, inst, bad_args=not math.isfinite(t)):
                inst.time, inst.time_set = t, True
            return
        if name == "fmi2SetContinuousStates":
            x = self.random_states(n)
            if x and rng.random() < 0.05:
                x[rng.randrange(n)], bad = rng.choice(BAD_VALUES), True
            status = lib.fmi2SetContinuousStates(inst.c, None if null else reals(x), n)
            if self.expect(name, status, OK, inst, bad_args=bad):
                inst.x = tuple(x)
            return
        out = (C.c_double * max(1, n))()
        status = lib.f[name](inst.c, None if null else out, n)
        values = list(out[:n])
        # In Initialization Mode the states (and the indicators) follow from the parameters, so
        # invalid ones fail; with no indicators there is nothing to compute.
        uncomputable = inst.mode == "InitializationMode" and bool(inst.bad_params)
        uncomputable &= name == "fmi2GetContinuousStates" or (name == "fmi2GetEventIndicators" and n > 0)
        if not self.expect(name, status, OK, inst, bad_args=bad or uncomputable) or inst.mode == "Error":
            return  # in the Error state the values are for debugging only
        assert all(math.isfinite(v) for v in values), f"{name} in {inst.mode}: {values}"
        if name == "fmi2GetNominalsOfContinuousStates":
            assert all(v > 0 for v in values), values
        elif name == "fmi2GetContinuousStates":
            if inst.mode in TRACKED:
                if inst.x is not None:
                    assert tuple(values) == inst.x, f"states {values}, but {inst.x} were set (or restored)"
                    self.counts["ME states checked"] += 1
                inst.x = tuple(values)
            # The states are the values of the state variables.
            assert self.read_reals(inst, self.state_vrs) == values, "states and state variables differ"
        elif name == "fmi2GetDerivatives":
            self.counts["ME derivatives checked"] += 1
            if inst.x is not None:
                # A state that is the derivative of another: d/dt q = qd.
                for k, vr in enumerate(self.derivative_vrs):
                    if vr in self.state_index:
                        assert values[k] == inst.x[self.state_index[vr]], (k, values, inst.x)
            # The derivative variables that are not states themselves (the locals).
            local = [(k, vr) for k, vr in enumerate(self.derivative_vrs) if vr not in self.state_index]
            read = self.read_reals(inst, [vr for _, vr in local])
            assert read == [values[k] for k, _ in local], f"derivative variables {read}, derivatives {values}"

    PARAMS = {
        "ArmPlant": {"m[1]": ([0.275, 0.3], [-1.0, 0.0]), "actuator_mode": ([0, 1], [3, -1])},
        "SdreController": {"R[1]": ([0.05, 0.1], [0.0, -1.0]), "output_mode": ([0, 1], [2])},
    }

    OPS = ["op_get"] * 6 + ["op_set"] * 6 + ["op_step"] * 6 + [
        "op_setup", "op_enter", "op_enter", "op_exit", "op_exit", "op_terminate", "op_reset",
        "op_state", "op_state", "op_misc", "op_me_mode", "op_me_values",
    ]  # fmt: skip
    # A Model Exchange instance: the same with Model Exchange's calls instead of fmi2DoStep's.
    ME_OPS = ["op_get"] * 4 + ["op_set"] * 4 + ["op_me_values"] * 10 + ["op_me_mode"] * 6 + [
        "op_step", "op_setup", "op_enter", "op_enter", "op_enter", "op_exit", "op_exit", "op_exit",
        "op_terminate", "op_reset", "op_state", "op_state", "op_misc",
    ]  # fmt: skip

    def ops(self, inst) -> list[str]:
        return self.ME_OPS if isinstance(inst, MeInstance) else self.OPS

    def step(self):
        if not self.instances or self.rng.random() < 0.01:
            return self.op_instantiate()
        if self.rng.random() < 0.003:
            return self.op_free()
        inst = self.pick()
        self.lib.messages.clear()
        getattr(self, self.rng.choice(self.ops(inst)))(inst)

    def close(self):
        for s, _ in self.states:
            if self.instances:
                self.lib.f[self.STATE["free"]](self.instances[0].c, C.byref(s))
        for inst in self.instances:
            self.lib.f[self.STATE["free instance"]](inst.c)
        self.instances.clear()


def run(fmus: list[Path], calls: int, seed: int, kind=Fuzzer, library=Library) -> Counter:
    """`calls` random calls spread over the FMUs, by fuzzers of `kind` on `library`'s C API."""
    rng = random.Random(seed)
    fuzzers = []
    for fmu in fmus:
        lib = library(fmu)
        fuzzers.append(kind(lib, rng, kind.PARAMS[lib.md.modelName]))
    for _ in range(calls):
        rng.choice(fuzzers).step()
    total = Counter()
    for f in fuzzers:
        f.close()
        total.update(f.counts)
    return total


FMU_DIR = Path(__file__).resolve().parents[2] / "target" / "fmu"


def main(fmus: Path = FMU_DIR, run=run, description: str = __doc__):
    parser = argparse.ArgumentParser(
        description=description, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--calls", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    counts = run([fmus / "ArmPlant.fmu", fmus / "SdreController.fmu"], args.calls, args.seed)
    print(f"{sum(counts.values())} calls, no crash, every status consistent; by function: {dict(counts)}")


if __name__ == "__main__":
    main()
