"""FMU states: rollback bit for bit, and serialized states that restore in another process."""

import subprocess
import sys
import textwrap
from ctypes import byref

import pytest
from fmpy.fmi1 import FMICallException
from support import FMI_ERROR, Slave, vec

# Noise and per-step uncertainty on: the random streams are part of the state too.
PARAMS = {
    "actuator_mode": 0,
    "q0[1]": 0.3,
    "uncertainty": 0.2,
    "uncertainty_mode": 1,
    "uncertainty_seed": 11,
    "noise_q_std": 1e-3,
    "noise_qd_std": 1e-2,
}
OUTPUTS = vec("q") + vec("qd") + vec("q_meas") + vec("qd_meas") + vec("i") + ["energy"]


def drive(s: Slave, steps: int):
    rows = []
    for j in range(steps):
        s.set({"V[1]": 6.0, "V[2]": -4.0 + 0.1 * j, "V[3]": 2.0})
        s.step(1e-3)
        rows.append(s.get(OUTPUTS))
    return rows


def test_rollback_reproduces_the_outputs_bit_for_bit():
    s = Slave().initialize(PARAMS)
    drive(s, 5)
    t_saved = s.time
    state = s.fmu.getFMUstate()
    first = drive(s, 20)
    s.fmu.setFMUstate(state)
    s.time = t_saved
    assert drive(s, 20) == first  # exact equality of floats
    # A state object passed back to fmi2GetFMUstate is overwritten in place.
    t_later = s.time
    s.fmu.fmi2GetFMUstate(s.fmu.component, byref(state))
    later = drive(s, 3)
    s.fmu.setFMUstate(state)
    s.time = t_later
    assert drive(s, 3) == later
    s.fmu.freeFMUstate(state)
    s.free()


SUBPROCESS = textwrap.dedent(
    """
    import json, sys
    sys.path.insert(0, {tests!r})
    from test_plant_fmu_state import PARAMS, drive
    from support import Slave
    s = Slave().initialize(PARAMS)
    drive(s, 7)
    state = s.fmu.getFMUstate()
    sys.stdout.buffer.write(s.fmu.serializeFMUstate(state))
    with open({out!r}, "w") as f:
        json.dump([repr(x) for row in drive(s, 15) for x in row], f)
    """
)


def test_serialized_state_restores_in_another_process(tmp_path):
    out = tmp_path / "continued.json"
    script = SUBPROCESS.format(tests=str(__import__("pathlib").Path(__file__).parent), out=str(out))
    blob = subprocess.run([sys.executable, "-c", script], capture_output=True, check=True).stdout
    assert blob[:8] == b"RFMI2STA"
    s = Slave().initialize()  # a different instance, with different parameters, in this process
    state = s.fmu.deSerializeFMUstate(blob)
    s.fmu.setFMUstate(state)
    s.time = 7e-3
    here = [repr(x) for row in drive(s, 15) for x in row]
    there = __import__("json").loads(out.read_text())
    assert here == there
    s.fmu.freeFMUstate(state)
    s.free()


@pytest.mark.parametrize("damage", ["truncated", "corrupted", "foreign", "empty", "trailing"])
def test_damaged_serialized_states_are_refused(damage):
    s = Slave().initialize(PARAMS)
    drive(s, 3)
    blob = bytearray(s.fmu.serializeFMUstate(s.fmu.getFMUstate()))
    if damage == "truncated":
        blob = blob[: len(blob) // 2]
    elif damage == "corrupted":
        blob[len(blob) // 2] ^= 0x40
    elif damage == "foreign":
        guid = s.md.guid.encode()
        blob = blob.replace(guid, guid[:-2] + b"X}")
    elif damage == "empty":
        blob = bytearray()
    else:
        blob += b"\0"
    with pytest.raises(FMICallException) as e:
        s.fmu.deSerializeFMUstate(bytes(blob))
    assert e.value.status == FMI_ERROR
    expected = {
        "truncated": "truncated",
        "corrupted": "corrupted",
        "foreign": "another FMU",
        "empty": "truncated",
        "trailing": "unexpected bytes",
    }[damage]
    assert expected in s.errors()[-1], s.errors()[-1]
    # The instance is unharmed.
    drive(s, 1)
    s.free()
