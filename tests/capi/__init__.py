"""ctypes access to the packaged FMUs' C API, as a master has it (fmi2.py, fmi3.py)."""

from __future__ import annotations

import ctypes as C
from pathlib import Path

from fmpy import extract, read_model_description


class SharedObject:
    """An FMU's shared object from binaries/<platform>/ of its extraction, with every function of
    `SIGNATURES` (name: (restype, argtypes)) looked up by name, and its modelDescription.xml."""

    SIGNATURES: dict = {}
    PLATFORM = ""

    def __init__(self, fmu: Path, unzip_dir: str | None = None):
        self.md = read_model_description(str(fmu))
        self.dir = unzip_dir or extract(str(fmu))
        name = f"{self.md.coSimulation.modelIdentifier}.so"
        self.lib = C.CDLL(str(Path(self.dir) / "binaries" / self.PLATFORM / name))
        self.f = {}
        for function, (restype, argtypes) in self.SIGNATURES.items():
            fn = getattr(self.lib, function)
            fn.restype, fn.argtypes = restype, argtypes
            self.f[function] = fn
        self.messages: list[tuple[int, str, str]] = []
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}

    def __getattr__(self, name):
        return self.f[name]

    def last_message(self) -> str:
        return self.messages[-1][2] if self.messages else ""
