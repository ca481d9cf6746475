"""A seeded random call-sequence fuzzer for the FMI 2.0 C API of both FMUs.

It keeps its own model of each instance's state (the FMI 2.0 §4.2.4 table, as in
tests/test_capi_states.py) and checks every returned status against it: a call the state does not
allow must return fmi2Error with an "illegal call" message and change nothing; an allowed call
with bad arguments must return fmi2Error and change nothing; an allowed call with good arguments
must succeed (doStep may also return fmi2Discard, or fmi2Error for a model failure, which move
the instance to StepFailed or Error). A crash ends the process, and so the test.

Usage: .venv/bin/python -m capi.fuzz --calls 1000000 --seed 7   (from tests/)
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

from capi.fmi2 import DISCARD, ERROR, LAST_SUCCESSFUL_TIME, OK, TERMINATED, Library, ints, reals, vrs  # noqa: E402

ERROR_STATE_ALLOWED = {
    "fmi2SetDebugLogging", "fmi2Reset", "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString",
    "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate", "fmi2GetDirectionalDerivative",
    "fmi2GetRealOutputDerivatives",
}  # fmt: skip
BAD_VALUES = [math.nan, math.inf, -math.inf]


def allowed(name, mode):
    return name in ERROR_STATE_ALLOWED if mode == "Error" else mode in ALLOWED[name]


class Instance:
    """The fuzzer's model of one instance."""

    def __init__(self, c):
        self.c = c
        self.mode = "Instantiated"
        self.time = 0.0
        self.bad_params: set[str] = set()

    def snapshot(self) -> tuple:
        """What an FMU state taken now holds, in the model."""
        return (self.mode, self.time, frozenset(self.bad_params))

    def restore(self, snap: tuple):
        self.mode, self.time, bad = snap
        self.bad_params = set(bad)

    def has_mode(self, mode: str) -> bool:
        """Whether this instance's interface has the state (every FMI 2.0 one is Co-Simulation)."""
        return True


class Fuzzer:
    """The FMI 2.0 fuzzer of one FMU; `step` makes one random call and checks it."""

    allowed = staticmethod(allowed)
    # The FMU-state functions and fmi2FreeInstance, by role.
    STATE = {
        "get": "fmi2GetFMUstate", "set": "fmi2SetFMUstate", "free": "fmi2FreeFMUstate",
        "size": "fmi2SerializedFMUstateSize", "serialize": "fmi2SerializeFMUstate",
        "deserialize": "fmi2DeSerializeFMUstate", "free instance": "fmi2FreeInstance",
    }  # fmt: skip

    def __init__(self, lib: Library, rng: random.Random, params: dict):
        self.lib, self.rng = lib, rng
        self.instances: list[Instance] = []
        self.states: list[tuple[C.c_void_p, str, float, frozenset]] = []
        self.vars = {v.name: v for v in lib.md.modelVariables}
        self.by_vr = {v.valueReference: v for v in lib.md.modelVariables}
        self.params = params  # name -> (good values, bad values)
        self.counts: Counter = Counter()

    def expect(self, name, status, ok_status, inst, bad_args=False):
        """Checks a call's status; returns True if the call took effect."""
        self.counts[name] += 1
        msg = self.lib.last_message()
        if not self.allowed(name, inst.mode):
            assert status == ERROR, f"{name} in {inst.mode}: status {status}"
            assert "illegal call" in msg, msg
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
        names = [n for n, v in self.vars.items() if v.type == kind]
        out, bad = [], False
        for _ in range(self.rng.randint(0, 4)):
            r = self.rng.random()
            if r < 0.85 and names:
                out.append(self.vars[self.rng.choice(names)].valueReference)
            elif r < 0.95:
                other = [v.valueReference for v in self.vars.values() if v.type != kind]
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

    # --- operations ---------------------------------------------------------------------------
    def op_instantiate(self):
        lib, rng = self.lib, self.rng
        if len(self.instances) >= 4:
            return self.op_free()
        flaw = rng.choice([None] * 6 + ["guid", "type", "name", "callbacks"])
        c = lib.instantiate(
            name=b"" if flaw == "name" else b"fuzz",
            kind=5 if flaw == "type" else 1,  # 5 is no fmi2Type
            guid=b"{bogus}" if flaw == "guid" else None,
            callbacks=flaw != "callbacks",
        )
        self.counts["fmi2Instantiate"] += 1
        if flaw:
            assert not c, f"instantiate with a bad {flaw} must return NULL"
        else:
            assert c
            self.instances.append(Instance(c))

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
            inst.time = start

    def op_enter(self, inst):
        if self.expect("fmi2EnterInitializationMode", self.lib.fmi2EnterInitializationMode(inst.c), OK, inst):
            inst.mode = "InitializationMode"

    def op_exit(self, inst):
        status = self.lib.fmi2ExitInitializationMode(inst.c)
        if self.expect("fmi2ExitInitializationMode", status, OK, inst, bad_args=bool(inst.bad_params)):
            inst.mode = "StepComplete"

    def op_terminate(self, inst):
        if self.expect("fmi2Terminate", self.lib.fmi2Terminate(inst.c), OK, inst):
            inst.mode = "Terminated"

    def op_reset(self, inst):
        if self.expect("fmi2Reset", self.lib.fmi2Reset(inst.c), OK, inst):
            inst.mode, inst.time, inst.bad_params = "Instantiated", 0.0, set()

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
        wants_output = any(self.by_vr[v].causality == "output" for v in refs if v in self.by_vr)
        # In Initialization Mode outputs are computed from the parameters, so invalid ones fail.
        uncomputable = wants_output and inst.mode == "InitializationMode" and bool(inst.bad_params)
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
        if not self.allowed("fmi2DoStep", inst.mode) or bad:
            assert status == ERROR, f"doStep(t={t}, h={h}) in {inst.mode}: {status}"
            return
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
            self.expect(name, lib.fmi2GetRealStatus(inst.c, LAST_SUCCESSFUL_TIME, C.byref(out)), OK, inst)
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

    PARAMS = {
        "ArmPlant": {"m[1]": ([0.275, 0.3], [-1.0, 0.0]), "actuator_mode": ([0, 1], [3, -1])},
        "SdreController": {"R[1]": ([0.05, 0.1], [0.0, -1.0]), "output_mode": ([0, 1], [2])},
    }

    OPS = ["op_get"] * 6 + ["op_set"] * 6 + ["op_step"] * 6 + [
        "op_setup", "op_enter", "op_enter", "op_exit", "op_exit", "op_terminate", "op_reset",
        "op_state", "op_state", "op_misc",
    ]  # fmt: skip

    def step(self):
        if not self.instances or self.rng.random() < 0.01:
            return self.op_instantiate()
        if self.rng.random() < 0.003:
            return self.op_free()
        inst = self.pick()
        self.lib.messages.clear()
        getattr(self, self.rng.choice(self.OPS))(inst)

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
