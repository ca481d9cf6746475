"""The FMI 2.0 C API of a packaged FMU, loaded with ctypes exactly as a master loads it: the
shared object from binaries/linux64/ of the extracted archive, every function looked up by name,
raw status codes returned (nothing raises)."""

from __future__ import annotations

import ctypes as C
from pathlib import Path

from capi import SharedObject

OK, WARNING, DISCARD, ERROR, FATAL = range(5)
ME, CS = 0, 1
DO_STEP_STATUS, PENDING_STATUS, LAST_SUCCESSFUL_TIME, TERMINATED = range(4)

LOGGER = C.CFUNCTYPE(None, C.c_void_p, C.c_char_p, C.c_int, C.c_char_p, C.c_char_p)
ALLOC = C.CFUNCTYPE(C.c_void_p, C.c_size_t, C.c_size_t)
FREE = C.CFUNCTYPE(None, C.c_void_p)
STEP_FINISHED = C.CFUNCTYPE(None, C.c_void_p, C.c_int)


class Callbacks(C.Structure):
    _fields_ = [
        ("logger", LOGGER),
        ("allocateMemory", ALLOC),
        ("freeMemory", FREE),
        ("stepFinished", STEP_FINISHED),
        ("componentEnvironment", C.c_void_p),
    ]


P, VRS, SZ, INT, D, S = C.c_void_p, C.POINTER(C.c_uint), C.c_size_t, C.c_int, C.c_double, C.c_char_p
SIGNATURES = {
    "fmi2GetTypesPlatform": (S, []),
    "fmi2GetVersion": (S, []),
    "fmi2SetDebugLogging": (INT, [P, INT, SZ, C.POINTER(S)]),
    "fmi2Instantiate": (P, [S, INT, S, S, C.POINTER(Callbacks), INT, INT]),
    "fmi2FreeInstance": (None, [P]),
    "fmi2SetupExperiment": (INT, [P, INT, D, D, INT, D]),
    "fmi2EnterInitializationMode": (INT, [P]),
    "fmi2ExitInitializationMode": (INT, [P]),
    "fmi2Terminate": (INT, [P]),
    "fmi2Reset": (INT, [P]),
    "fmi2GetReal": (INT, [P, VRS, SZ, C.POINTER(D)]),
    "fmi2GetInteger": (INT, [P, VRS, SZ, C.POINTER(INT)]),
    "fmi2GetBoolean": (INT, [P, VRS, SZ, C.POINTER(INT)]),
    "fmi2GetString": (INT, [P, VRS, SZ, C.POINTER(S)]),
    "fmi2SetReal": (INT, [P, VRS, SZ, C.POINTER(D)]),
    "fmi2SetInteger": (INT, [P, VRS, SZ, C.POINTER(INT)]),
    "fmi2SetBoolean": (INT, [P, VRS, SZ, C.POINTER(INT)]),
    "fmi2SetString": (INT, [P, VRS, SZ, C.POINTER(S)]),
    "fmi2GetFMUstate": (INT, [P, C.POINTER(P)]),
    "fmi2SetFMUstate": (INT, [P, P]),
    "fmi2FreeFMUstate": (INT, [P, C.POINTER(P)]),
    "fmi2SerializedFMUstateSize": (INT, [P, P, C.POINTER(SZ)]),
    "fmi2SerializeFMUstate": (INT, [P, P, C.c_char_p, SZ]),
    "fmi2DeSerializeFMUstate": (INT, [P, C.c_char_p, SZ, C.POINTER(P)]),
    "fmi2GetDirectionalDerivative": (INT, [P, VRS, SZ, VRS, SZ, C.POINTER(D), C.POINTER(D)]),
    "fmi2SetRealInputDerivatives": (INT, [P, VRS, SZ, C.POINTER(INT), C.POINTER(D)]),
    "fmi2GetRealOutputDerivatives": (INT, [P, VRS, SZ, C.POINTER(INT), C.POINTER(D)]),
    "fmi2DoStep": (INT, [P, D, D, INT]),
    "fmi2CancelStep": (INT, [P]),
    "fmi2GetStatus": (INT, [P, INT, C.POINTER(INT)]),
    "fmi2GetRealStatus": (INT, [P, INT, C.POINTER(D)]),
    "fmi2GetIntegerStatus": (INT, [P, INT, C.POINTER(INT)]),
    "fmi2GetBooleanStatus": (INT, [P, INT, C.POINTER(INT)]),
    "fmi2GetStringStatus": (INT, [P, INT, C.POINTER(S)]),
    "fmi2SetTime": (INT, [P, D]),
    "fmi2SetContinuousStates": (INT, [P, C.POINTER(D), SZ]),
    "fmi2GetDerivatives": (INT, [P, C.POINTER(D), SZ]),
    "fmi2GetContinuousStates": (INT, [P, C.POINTER(D), SZ]),
    "fmi2GetNominalsOfContinuousStates": (INT, [P, C.POINTER(D), SZ]),
    "fmi2GetEventIndicators": (INT, [P, C.POINTER(D), SZ]),
    "fmi2EnterEventMode": (INT, [P]),
    "fmi2NewDiscreteStates": (INT, [P, C.c_void_p]),
    "fmi2EnterContinuousTimeMode": (INT, [P]),
    "fmi2CompletedIntegratorStep": (INT, [P, INT, C.POINTER(INT), C.POINTER(INT)]),
}


def reals(values):
    return (C.c_double * len(values))(*values)


def ints(values):
    return (C.c_int * len(values))(*values)


def vrs(values):
    return (C.c_uint * len(values))(*values)


class Library(SharedObject):
    """One FMU's shared object with all FMI 2.0 functions and a recording logger."""

    SIGNATURES = SIGNATURES
    PLATFORM = "linux64"

    def __init__(self, fmu: Path, unzip_dir: str | None = None):
        super().__init__(fmu, unzip_dir)
        self._logger = LOGGER(self._log)
        self.callbacks = Callbacks(self._logger, ALLOC(0), FREE(0), STEP_FINISHED(0), None)
        self.resources = Path(self.dir, "resources").as_uri().encode()

    def _log(self, _env, _name, status, category, message):
        self.messages.append((status, category.decode(), message.decode()))

    def instantiate(self, name=b"inst", kind=CS, guid=None, resources=None, callbacks=True):
        cb = C.byref(self.callbacks) if callbacks else None
        guid = self.md.guid.encode() if guid is None else guid
        return self.fmi2Instantiate(
            name, kind, guid, self.resources if resources is None else resources, cb, 0, 0
        )
