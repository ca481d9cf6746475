"""A seeded random call-sequence fuzzer for the FMI 3.0 C API of both FMUs, in every interface
(Co-Simulation with and without Event Mode, Model Exchange for the plant, Scheduled Execution for
the controller), as tests/capi/fuzz.py is for FMI 2.0.

It keeps its own model of each instance (state, time, the sample clock's ticks, invalid
parameters) from the standard's per-state rules (tests/test_capi_fmi3_states.py) and checks
every returned status against it: a call the state does not allow must return fmi3Error with an
"illegal call" message and change nothing; an allowed call with bad arguments must return
fmi3Error and change nothing; an allowed call with good arguments must succeed (fmi3DoStep may
also return fmi3Discard or fail the model). A crash ends the process, and so the test.

Usage: .venv/bin/python -m capi.fuzz3 --calls 1000000 --seed 7   (from tests/)
"""

from __future__ import annotations

import ctypes as C
import math
import random
import sys
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from test_capi_fmi3_states import ALLOWED  # noqa: E402

from capi import fuzz  # noqa: E402
from capi.fmi3 import DISCARD, ERROR, OK, Library, vrs  # noqa: E402

# What the FMU allows in its Error state (after a failed step): reading, FMU states, reset.
ERROR_STATE_ALLOWED = {
    "fmi3SetDebugLogging", "fmi3Reset", "fmi3GetFloat64", "fmi3GetInt32", "fmi3GetBoolean",
    "fmi3GetFMUState", "fmi3SetFMUState", "fmi3FreeFMUState", "fmi3SerializedFMUStateSize",
    "fmi3SerializeFMUState", "fmi3DeserializeFMUState",
}  # fmt: skip
PERIOD = 1e-3  # the controller's default sample_time, which the fuzzer leaves as it is
INTERFACES = {
    "ArmPlant": [("CoSimulation", False), ("CoSimulation", True), ("ModelExchange", False)],
    "SdreController": [("CoSimulation", False), ("CoSimulation", True), ("ScheduledExecution", False)],
}
AFTER_INIT = {
    "CoSimulation": "StepMode",
    "ModelExchange": "EventMode",
    "ScheduledExecution": "ClockActivationMode",
}
STATES = 9  # the plant's continuous states


def allowed(name, mode):
    return name in ERROR_STATE_ALLOWED if mode == "Error" else mode in ALLOWED[name]


def at_time(a, b):
    return abs(a - b) <= 1e-9 * max(abs(a), 1.0)


class Instance(fuzz.Instance):
    def __init__(self, c, interface, events):
        self.c, self.interface, self.events = c, interface, events
        self.reset()

    def reset(self):
        self.mode, self.time, self.start, self.ticks = "Instantiated", 0.0, 0.0, 0
        self.clock_active = False
        self.bad_params: set[str] = set()

    def snapshot(self):
        return (self.mode, self.time, self.start, self.ticks, self.clock_active, frozenset(self.bad_params))

    def restore(self, snap):
        self.mode, self.time, self.start, self.ticks, self.clock_active, bad = snap
        self.bad_params = set(bad)

    def has_mode(self, mode):
        if mode in ("Instantiated", "InitializationMode", "Terminated", "Error"):
            return True
        running = {
            "CoSimulation": {"StepMode", "StepDiscarded", *(["EventMode"] if self.events else [])},
            "ModelExchange": {"EventMode", "ContinuousTimeMode"},
            "ScheduledExecution": {"ClockActivationMode"},
        }
        return mode in running[self.interface]


class Fuzzer(fuzz.Fuzzer):
    """The FMI 3.0 fuzzer of one FMU: the FMI 2.0 fuzzer's checks (`expect`) and loop (`step`),
    FMI 3.0's calls and states."""

    allowed = staticmethod(allowed)
    STATE = {
        "get": "fmi3GetFMUState", "set": "fmi3SetFMUState", "free": "fmi3FreeFMUState",
        "size": "fmi3SerializedFMUStateSize", "serialize": "fmi3SerializeFMUState",
        "deserialize": "fmi3DeserializeFMUState", "free instance": "fmi3FreeInstance",
    }  # fmt: skip
    # name -> (good values, bad values): Float64 or Int32 parameters, arrays set whole.
    PARAMS = {
        "ArmPlant": {"m": ([0.275, 0.3], [-1.0, 0.0]), "actuator_mode": ([0, 1], [3, -1])},
        "SdreController": {"R": ([0.05, 0.1], [0.0, -1.0]), "output_mode": ([0, 1], [2])},
    }

    def __init__(self, lib: Library, rng: random.Random, params: dict):
        super().__init__(lib, rng, params)
        self.model = lib.md.modelName
        self.vars = {v.name: v for v in lib.md.modelVariables if v.type != "Clock"}
        self.size = {n: int(v.dimensions[0].start) if v.dimensions else 1 for n, v in self.vars.items()}
        self.clocked = self.model == "SdreController"

    def next_tick(self, inst):
        return inst.start + inst.ticks * PERIOD

    def clocked_instance(self, inst):
        return self.clocked and (inst.interface == "ScheduledExecution" or inst.events)

    # --- operations ---------------------------------------------------------------------------
    def op_instantiate(self):
        lib, rng = self.lib, self.rng
        if len(self.instances) >= 4:
            return self.op_free()
        interface, events = rng.choice(INTERFACES[self.model])
        flaw = rng.choice([None] * 6 + ["token", "name", "interface"])
        if flaw == "interface":
            interface, events = ("ScheduledExecution" if self.model == "ArmPlant" else "ModelExchange"), False
        c = lib.instantiate(
            interface,
            token=b"{bogus}" if flaw == "token" else None,
            name=b"" if flaw == "name" else b"fuzz",
            event_mode_used=events,
        )
        self.counts[f"fmi3Instantiate{interface}"] += 1
        if flaw:
            assert not c, f"instantiate with a bad {flaw} must return NULL"
        else:
            assert c, lib.messages
            self.instances.append(Instance(c, interface, events))

    def op_free(self):
        inst = self.pick()
        if inst:
            self.lib.fmi3FreeInstance(inst.c)
            self.instances.remove(inst)
            self.counts["fmi3FreeInstance"] += 1

    def op_enter(self, inst):
        start = self.rng.choice([0.0, 0.0, 1.5, math.nan])
        status = self.lib.fmi3EnterInitializationMode(inst.c, False, 0.0, start, False, 0.0)
        if self.expect("fmi3EnterInitializationMode", status, OK, inst, bad_args=math.isnan(start)):
            inst.mode, inst.time, inst.start = "InitializationMode", start, start

    def op_exit(self, inst):
        status = self.lib.fmi3ExitInitializationMode(inst.c)
        if self.expect("fmi3ExitInitializationMode", status, OK, inst, bad_args=bool(inst.bad_params)):
            inst.mode = "EventMode" if inst.events else AFTER_INIT[inst.interface]

    def op_terminate(self, inst):
        if self.expect("fmi3Terminate", self.lib.fmi3Terminate(inst.c), OK, inst):
            inst.mode = "Terminated"

    def op_reset(self, inst):
        if self.expect("fmi3Reset", self.lib.fmi3Reset(inst.c), OK, inst):
            inst.reset()

    def random_vrs(self, kind):
        """A few value references with their value count: mostly of `kind`, sometimes of another
        type, unknown, or with a wrong count."""
        names = [n for n, v in self.vars.items() if v.type == kind]
        refs, n, bad = [], 0, False
        for _ in range(self.rng.randint(0, 3)):
            r = self.rng.random()
            if r < 0.85 and names:
                name = self.rng.choice(names)
                refs.append(self.vars[name].valueReference)
                n += self.size[name]
            elif r < 0.95:
                other = [v for v in self.vars.values() if v.type != kind]
                refs.append(self.rng.choice(other).valueReference)
                n, bad = n + 1, True
            else:
                refs.append(self.rng.choice([len(self.vars) + 5, 2**31, 2**32 - 1]))
                n, bad = n + 1, True
        if refs and self.rng.random() < 0.05:
            n, bad = n + self.rng.choice([-1, 1]), True
        return refs, max(n, 0), bad

    def op_get(self, inst):
        kind = self.rng.choice(["Float64", "Float64", "Int32", "Boolean"])
        refs, n, bad = self.random_vrs(kind)
        ctype = {"Float64": C.c_double, "Int32": C.c_int32, "Boolean": C.c_bool}[kind]
        out = (ctype * max(1, n))()
        status = self.lib.f[f"fmi3Get{kind}"](inst.c, vrs(refs), len(refs), out, n)
        by_vr = {v.valueReference: v for v in self.vars.values()}
        # Locals (the derivatives) are computed with the outputs.
        wants_output = any(by_vr[v].causality in ("output", "local") for v in refs if v in by_vr)
        uncomputable = wants_output and inst.mode == "InitializationMode" and bool(inst.bad_params)
        if self.expect(f"fmi3Get{kind}", status, OK, inst, bad_args=(bad and bool(refs)) or uncomputable):
            if kind == "Float64":
                assert all(math.isfinite(x) for x in out[:n]), f"non-finite values in {inst.mode}"

    def settable(self, var, mode):
        if var.causality == "input":
            return True
        if var.causality == "parameter":
            return mode in ("Instantiated", "InitializationMode")
        return False

    def op_set(self, inst):
        """Sets one variable: a parameter with a good or a non-physical value, or an input (some
        non-finite), occasionally with a wrong value count."""
        rng = self.rng
        name = rng.choice([*self.params, *[n for n, v in self.vars.items() if v.causality == "input"]])
        base = name.split("[")[0]
        var = self.vars[base]
        kind = var.type
        size = self.size[base]
        bad = not self.settable(var, inst.mode)
        pending = {}
        if name in self.params:
            good, worse = self.params[name]
            value = rng.choice(good + worse)
            pending[name] = value in worse
            values = [value] * size if size > 1 else [value]
        else:
            values = [rng.uniform(-2, 2) for _ in range(size)]
            if rng.random() < 0.05:
                values[rng.randrange(size)] = rng.choice([math.nan, math.inf])
                bad = True
        n = len(values)
        if rng.random() < 0.05:
            n, bad = n - 1, True
        ctype = {"Float64": C.c_double, "Int32": C.c_int32, "Boolean": C.c_bool}[kind]
        arr = (ctype * len(values))(*values)
        status = self.lib.f[f"fmi3Set{kind}"](inst.c, vrs([var.valueReference]), 1, arr, n)
        if self.expect(f"fmi3Set{kind}", status, OK, inst, bad_args=bad):
            for p, is_bad in pending.items():
                # An array parameter set whole: every element of it takes the value.
                for element in [p] if size == 1 else [f"{base}[{k}]" for k in range(1, size + 1)]:
                    (inst.bad_params.add if is_bad else inst.bad_params.discard)(element)

    def op_step(self, inst):
        rng = self.rng
        h = rng.choice([1e-4, 5e-4, 1e-3, 1e-3, 1e-2, 0.0, -1e-3, math.nan])
        t = inst.time if rng.random() < 0.9 else inst.time + 1.0
        tick = self.next_tick(inst)
        if self.clocked_instance(inst) and tick > inst.time and rng.random() < 0.5:
            h = tick - inst.time  # to the tick
        bad = not (h > 0) or not at_time(t, inst.time)
        if not bad and self.clocked_instance(inst) and t + h > tick and not at_time(t + h, tick):
            bad = True
        flags = [C.c_bool() for _ in range(3)]
        last = C.c_double()
        status = self.lib.fmi3DoStep(inst.c, t, h, True, *map(C.byref, flags), C.byref(last))
        self.counts["fmi3DoStep"] += 1
        if not self.allowed("fmi3DoStep", inst.mode) or bad:
            why = self.lib.last_message()
            assert status == ERROR, f"doStep(t={t}, h={h}) in {inst.mode}: {status} ({why})"
            return
        if status == OK:
            clocked = self.clocked_instance(inst)
            inst.time = tick if clocked and at_time(t + h, tick) else t + h
            assert last.value == inst.time
            self.counts["successful steps"] += 1
        elif status == DISCARD:
            inst.mode, inst.time = "StepDiscarded", last.value
        else:
            assert status == ERROR and "fmi3DoStep" in self.lib.last_message()
            inst.mode = "Error"

    def op_event(self, inst):
        """Event Mode, the clock, and the way back to Step or Continuous-Time Mode."""
        lib, rng = self.lib, self.rng
        name = rng.choice(
            ["fmi3EnterEventMode", "fmi3SetClock", "fmi3UpdateDiscreteStates", "fmi3EnterStepMode"]
            + ["fmi3EnterContinuousTimeMode", "fmi3ActivateModelPartition"]
        )
        clock = vrs(lib.clocks or [len(self.vars) + 1])
        if name == "fmi3EnterEventMode":
            bad = inst.interface == "CoSimulation" and not inst.events
            if self.expect(name, lib.fmi3EnterEventMode(inst.c), OK, inst, bad_args=bad):
                inst.mode = "EventMode"
        elif name == "fmi3SetClock":
            active = rng.random() < 0.9
            at_tick = at_time(inst.time, self.next_tick(inst))
            bad = not self.clocked_instance(inst) or not active or not at_tick
            status = lib.fmi3SetClock(inst.c, clock, 1, C.byref(C.c_bool(active)))
            if self.expect(name, status, OK, inst, bad_args=bad):
                inst.clock_active = True
        elif name == "fmi3UpdateDiscreteStates":
            b = [C.c_bool() for _ in range(5)]
            status = lib.fmi3UpdateDiscreteStates(inst.c, *map(C.byref, b), C.byref(C.c_double()))
            if self.expect(name, status, OK, inst) and inst.clock_active:
                inst.ticks, inst.clock_active = inst.ticks + 1, False
                self.counts["samples"] += 1
        elif name == "fmi3EnterStepMode":
            bad = inst.interface != "CoSimulation"
            if self.expect(name, lib.fmi3EnterStepMode(inst.c), OK, inst, bad_args=bad):
                inst.mode = "StepMode"
        elif name == "fmi3EnterContinuousTimeMode":
            bad = inst.interface != "ModelExchange"
            if self.expect(name, lib.fmi3EnterContinuousTimeMode(inst.c), OK, inst, bad_args=bad):
                inst.mode = "ContinuousTimeMode"
        else:
            tick = self.next_tick(inst)
            t = tick if rng.random() < 0.8 else rng.choice([tick + PERIOD, tick - PERIOD, math.nan])
            bad = not self.clocked or not at_time(t, tick)
            if self.expect(name, lib.fmi3ActivateModelPartition(inst.c, clock[0], t), OK, inst, bad_args=bad):
                inst.time, inst.ticks = t, inst.ticks + 1
                self.counts["samples"] += 1

    def op_model_exchange(self, inst):
        lib, rng = self.lib, self.rng
        name = rng.choice(
            ["fmi3SetTime", "fmi3SetContinuousStates", "fmi3GetContinuousStateDerivatives"]
            + ["fmi3GetContinuousStates", "fmi3CompletedIntegratorStep"]
        )
        other = inst.interface != "ModelExchange"
        n = STATES if rng.random() < 0.9 else rng.choice([0, STATES - 1, STATES + 1])
        x = (C.c_double * max(n, 1))(*[rng.uniform(-0.5, 0.5) for _ in range(max(n, 1))])
        if name == "fmi3SetTime":
            t = rng.choice([inst.time, inst.time + 1e-3, math.nan])
            if self.expect(name, lib.fmi3SetTime(inst.c, t), OK, inst, bad_args=other or math.isnan(t)):
                inst.time = t
        elif name == "fmi3SetContinuousStates":
            if rng.random() < 0.05:
                x[0] = math.nan
                n = STATES if n == STATES else n
                bad = True
            else:
                bad = n != STATES
            self.expect(name, lib.fmi3SetContinuousStates(inst.c, x, n), OK, inst, bad_args=bad or other)
        elif name == "fmi3CompletedIntegratorStep":
            b = [C.c_bool(), C.c_bool()]
            self.expect(name, lib.fmi3CompletedIntegratorStep(inst.c, True, *map(C.byref, b)), OK, inst)
        else:
            status = lib.f[name](inst.c, x, n)
            # In Initialization Mode the states follow from the parameters, so invalid ones fail.
            uncomputable = inst.mode == "InitializationMode" and bool(inst.bad_params)
            if self.expect(name, status, OK, inst, bad_args=other or n != STATES or uncomputable):
                assert all(math.isfinite(v) for v in x[:n])

    OPS = ["op_get"] * 5 + ["op_set"] * 5 + ["op_step"] * 6 + ["op_event"] * 4 + ["op_model_exchange"] * 2 + [
        "op_enter", "op_enter", "op_exit", "op_exit", "op_terminate", "op_reset", "op_state", "op_state",
    ]  # fmt: skip


def run(fmus: list[Path], calls: int, seed: int) -> Counter:
    return fuzz.run(fmus, calls, seed, Fuzzer, Library)


if __name__ == "__main__":
    fuzz.main(fuzz.FMU_DIR / "fmi3", run, __doc__)
