"""The seeded random call-sequence fuzzers (tests/capi/fuzz.py for FMI 2.0 in Co-Simulation and Model
Exchange, tests/capi/fuzz3.py for FMI 3.0 in all its interfaces) across both FMUs, and concurrency:
instances stepped on parallel threads give the same bits as one after another. A longer fuzz run:
cd tests && PYTHONPATH=.. ../.venv/bin/python -m capi.fuzz --calls 10000000 --seed 42 (or capi.fuzz3)"""

import ctypes as C
import threading

import pytest
from capi import fuzz, fuzz3
from capi.fmi2 import OK, Library, reals, vrs
from support import CONTROLLER, CONTROLLER3, PLANT, PLANT3, require


@pytest.mark.parametrize("seed", [1, 2])
def test_random_call_sequences(seed):
    counts = fuzz.run([require(PLANT), require(CONTROLLER)], calls=100_000, seed=seed)
    total = sum(v for k, v in counts.items() if k.startswith("fmi2"))
    print(
        f"seed {seed}: {total} calls, {counts['successful steps']} successful steps, "
        f"{counts['ME instances']} Model Exchange instances ({counts['ME derivatives checked']} "
        f"derivatives, {counts['ME states checked']} states checked), no inconsistency"
    )
    assert total >= 100_000
    assert counts["successful steps"] > 1000 and counts["fmi2DeSerializeFMUstate"] > 100
    # Model Exchange (the plant's): instances, and the calls that succeeded with their values checked.
    assert counts["ME instances"] > 50 and counts["fmi2GetDerivatives"] > 1000
    assert counts["ME derivatives checked"] > 200 and counts["ME states checked"] > 150
    assert counts["ME times read back"] > 5


@pytest.mark.parametrize("seed", [1, 2])
def test_random_fmi3_call_sequences(seed):
    counts = fuzz3.run([require(PLANT3), require(CONTROLLER3)], calls=200_000, seed=seed)
    total = sum(v for k, v in counts.items() if k.startswith("fmi3"))
    print(
        f"seed {seed}: {total} calls, {counts['successful steps']} successful steps, "
        f"{counts['samples']} clock samples, no inconsistency"
    )
    assert total >= 200_000
    assert counts["successful steps"] > 500 and counts["samples"] > 50
    assert counts["fmi3DeserializeFMUState"] > 1000 and counts["fmi3InstantiateScheduledExecution"] > 20


def run_instance(lib, index, steps, out):
    c = lib.instantiate(name=f"thread{index}".encode())
    assert c
    q0 = lib.vr["q0[1]"]
    assert lib.fmi2SetReal(c, vrs([q0]), 1, reals([0.1 * (index + 1)])) == OK
    assert lib.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == OK
    assert lib.fmi2EnterInitializationMode(c) == OK
    assert lib.fmi2ExitInitializationMode(c) == OK
    v_in = vrs([lib.vr[f"V[{k}]"] for k in (1, 2, 3)])
    q_out = vrs([lib.vr[f"q[{k}]"] for k in (1, 2, 3)])
    q = (C.c_double * 3)()
    rows = []
    for j in range(steps):
        assert lib.fmi2SetReal(c, v_in, 3, reals([3.0, -2.0 + 0.01 * j, 1.0])) == OK
        assert lib.fmi2DoStep(c, j * 1e-3, 1e-3, 1) == OK
        assert lib.fmi2GetReal(c, q_out, 3, q) == OK
        rows.append(tuple(q))
    lib.fmi2FreeInstance(c)
    out[index] = rows


def test_eight_threads_match_sequential_runs():
    lib = Library(require(PLANT))
    sequential, parallel = {}, {}
    for i in range(8):
        run_instance(lib, i, 500, sequential)
    threads = [threading.Thread(target=run_instance, args=(lib, i, 500, parallel)) for i in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(parallel) == 8
    for i in range(8):
        assert parallel[i] == sequential[i], f"instance {i} differs"
    assert sequential[0] != sequential[1]
