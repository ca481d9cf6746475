"""The FMI 3.0 C API of a packaged FMU, loaded with ctypes exactly as a master loads it: the shared
object from binaries/x86_64-linux/ of the extracted archive, every one of the standard's 75
functions looked up by name (fmi3Functions.h), raw status codes returned (nothing raises)."""

from __future__ import annotations

import ctypes as C
from pathlib import Path

from capi import SharedObject

OK, WARNING, DISCARD, ERROR, FATAL = range(5)

LOG = C.CFUNCTYPE(None, C.c_void_p, C.c_int, C.c_char_p, C.c_char_p)
P, SZ, INT, D, S, B = C.c_void_p, C.c_size_t, C.c_int, C.c_double, C.c_char_p, C.c_bool
VRS, VR, U64 = C.POINTER(C.c_uint32), C.c_uint32, C.c_uint64
PB, PD, PSZ, PU64, PINT = C.POINTER(B), C.POINTER(D), C.POINTER(SZ), C.POINTER(U64), C.POINTER(INT)
TYPES = {
    "Float32": C.c_float,
    "Float64": D,
    "Int8": C.c_int8,
    "UInt8": C.c_uint8,
    "Int16": C.c_int16,
    "UInt16": C.c_uint16,
    "Int32": C.c_int32,
    "UInt32": C.c_uint32,
    "Int64": C.c_int64,
    "UInt64": C.c_uint64,
    "Boolean": B,
    "String": S,
}
SIGNATURES = {
    "fmi3GetVersion": (S, []),
    "fmi3SetDebugLogging": (INT, [P, B, SZ, C.POINTER(S)]),
    "fmi3InstantiateModelExchange": (P, [S, S, S, B, B, P, LOG]),
    "fmi3InstantiateCoSimulation": (P, [S, S, S, B, B, B, B, VRS, SZ, P, LOG, P]),
    "fmi3InstantiateScheduledExecution": (P, [S, S, S, B, B, P, LOG, P, P, P]),
    "fmi3FreeInstance": (None, [P]),
    "fmi3EnterInitializationMode": (INT, [P, B, D, D, B, D]),
    "fmi3ExitInitializationMode": (INT, [P]),
    "fmi3EnterEventMode": (INT, [P]),
    "fmi3Terminate": (INT, [P]),
    "fmi3Reset": (INT, [P]),
    **{f"fmi3Get{t}": (INT, [P, VRS, SZ, C.POINTER(ct), SZ]) for t, ct in TYPES.items()},
    "fmi3GetBinary": (INT, [P, VRS, SZ, PSZ, C.POINTER(C.c_void_p), SZ]),
    "fmi3GetClock": (INT, [P, VRS, SZ, PB]),
    **{f"fmi3Set{t}": (INT, [P, VRS, SZ, C.POINTER(ct), SZ]) for t, ct in TYPES.items()},
    "fmi3SetBinary": (INT, [P, VRS, SZ, PSZ, C.POINTER(C.c_void_p), SZ]),
    "fmi3SetClock": (INT, [P, VRS, SZ, PB]),
    "fmi3GetNumberOfVariableDependencies": (INT, [P, VR, PSZ]),
    "fmi3GetVariableDependencies": (INT, [P, VR, PSZ, VRS, PSZ, PINT, SZ]),
    "fmi3GetFMUState": (INT, [P, C.POINTER(P)]),
    "fmi3SetFMUState": (INT, [P, P]),
    "fmi3FreeFMUState": (INT, [P, C.POINTER(P)]),
    "fmi3SerializedFMUStateSize": (INT, [P, P, PSZ]),
    "fmi3SerializeFMUState": (INT, [P, P, C.c_char_p, SZ]),
    "fmi3DeserializeFMUState": (INT, [P, C.c_char_p, SZ, C.POINTER(P)]),
    "fmi3GetDirectionalDerivative": (INT, [P, VRS, SZ, VRS, SZ, PD, SZ, PD, SZ]),
    "fmi3GetAdjointDerivative": (INT, [P, VRS, SZ, VRS, SZ, PD, SZ, PD, SZ]),
    "fmi3EnterConfigurationMode": (INT, [P]),
    "fmi3ExitConfigurationMode": (INT, [P]),
    "fmi3GetIntervalDecimal": (INT, [P, VRS, SZ, PD, PINT]),
    "fmi3GetIntervalFraction": (INT, [P, VRS, SZ, PU64, PU64, PINT]),
    "fmi3GetShiftDecimal": (INT, [P, VRS, SZ, PD]),
    "fmi3GetShiftFraction": (INT, [P, VRS, SZ, PU64, PU64]),
    "fmi3SetIntervalDecimal": (INT, [P, VRS, SZ, PD]),
    "fmi3SetIntervalFraction": (INT, [P, VRS, SZ, PU64, PU64]),
    "fmi3SetShiftDecimal": (INT, [P, VRS, SZ, PD]),
    "fmi3SetShiftFraction": (INT, [P, VRS, SZ, PU64, PU64]),
    "fmi3EvaluateDiscreteStates": (INT, [P]),
    "fmi3UpdateDiscreteStates": (INT, [P, PB, PB, PB, PB, PB, PD]),
    "fmi3EnterContinuousTimeMode": (INT, [P]),
    "fmi3CompletedIntegratorStep": (INT, [P, B, PB, PB]),
    "fmi3SetTime": (INT, [P, D]),
    "fmi3SetContinuousStates": (INT, [P, PD, SZ]),
    "fmi3GetContinuousStateDerivatives": (INT, [P, PD, SZ]),
    "fmi3GetEventIndicators": (INT, [P, PD, SZ]),
    "fmi3GetContinuousStates": (INT, [P, PD, SZ]),
    "fmi3GetNominalsOfContinuousStates": (INT, [P, PD, SZ]),
    "fmi3GetNumberOfEventIndicators": (INT, [P, PSZ]),
    "fmi3GetNumberOfContinuousStates": (INT, [P, PSZ]),
    "fmi3EnterStepMode": (INT, [P]),
    "fmi3GetOutputDerivatives": (INT, [P, VRS, SZ, PINT, PD, SZ]),
    "fmi3DoStep": (INT, [P, D, D, B, PB, PB, PB, PD]),
    "fmi3ActivateModelPartition": (INT, [P, VR, D]),
}
assert len(SIGNATURES) == 75


def vrs(values):
    return (C.c_uint32 * len(values))(*values)


def reals(values):
    return (C.c_double * len(values))(*values)


class Library(SharedObject):
    """One FMU's shared object with all FMI 3.0 functions and a recording logger."""

    SIGNATURES = SIGNATURES
    PLATFORM = "x86_64-linux"

    def __init__(self, fmu: Path, unzip_dir: str | None = None):
        super().__init__(fmu, unzip_dir)
        self._log_callback = LOG(self._log)
        self.clocks = [v.valueReference for v in self.md.modelVariables if v.type == "Clock"]
        self.resources = (str(Path(self.dir, "resources")) + "/").encode()

    def _log(self, _env, status, category, message):
        self.messages.append((status, (category or b"").decode(), message.decode()))

    def instantiate(self, interface="CoSimulation", token=None, name=b"inst", event_mode_used=False):
        token = self.md.guid.encode() if token is None else token
        common = (name, token, self.resources, False, False)
        if interface == "ModelExchange":
            return self.fmi3InstantiateModelExchange(*common, None, self._log_callback)
        if interface == "ScheduledExecution":
            return self.fmi3InstantiateScheduledExecution(*common, None, self._log_callback, None, None, None)
        return self.fmi3InstantiateCoSimulation(
            *common, event_mode_used, False, None, 0, None, self._log_callback, None
        )
