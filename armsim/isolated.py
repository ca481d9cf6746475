"""A loop whose plant needs an execution tool, run in a Python process of its own.

pythonfmu 0.7's fmi2Instantiate drops a reference to the plant module's globals that it does not
own (its findClass releases the borrowed dictionary of PyModule_GetDict), so in one process the
second instance of a plant whose module holds few references fails ("Failed to instantiate
model" with tests/third_party/misfit_arm.py) or, as users reported, crashes the process with a
segmentation fault that no `except` catches: identify's validation run, a sweep's second seed.
An FMU that declares `needsExecutionTool` (pythonfmu's all do) is therefore instantiated only in
a fresh child process, once: `call` runs a module-level function there and brings back its value
or its exception; a child that dies (a signal, an exit) is an error that says so and names the
plant. One process a loop costs the interpreter's start, about 0.35 s, against a pythonfmu
loop's seconds. (One kept instance reset between runs would avoid the start: pythonfmu's
fmi2Reset builds a new object of the class without the faulty lookup. But a kept instance
cannot serve two threads of a worker, and two plant files of one module name would still share
the first file's module.)

`python -m armsim.isolated REQUEST ANSWER` is the child's side: it unpickles (function, args,
kwargs) from REQUEST and pickles (True, value) or (False, exception) to ANSWER.
"""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import armsim
from armsim.plant import needs_execution_tool


class PlantProcessDied(RuntimeError):
    """The child process of a loop ended without an answer (the plant crashed it)."""


def _how(returncode: int) -> str:
    if returncode < 0:
        try:
            return f"killed by signal {-returncode} ({signal.Signals(-returncode).name})"
        except ValueError:
            return f"killed by signal {-returncode}"
    return f"exit status {returncode}"


def call(function, /, *args, what: str = "the loop", **kwargs):
    """function(*args, **kwargs) in a fresh Python process: its value, or its exception raised
    here. `function` must be importable by name (a module-level function); `what` names the run
    in the error of a child that died."""
    package_root = str(Path(armsim.__file__).resolve().parent.parent)  # a checkout, site or zip
    path = [package_root, *filter(None, os.environ.get("PYTHONPATH", "").split(os.pathsep))]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(path)}
    with tempfile.TemporaryDirectory(prefix="armsim-isolated-") as tmp:
        request, answer = Path(tmp) / "request.pickle", Path(tmp) / "answer.pickle"
        request.write_bytes(pickle.dumps((function, args, kwargs)))
        child = subprocess.run(
            [sys.executable, "-m", "armsim.isolated", str(request), str(answer)],
            stdin=subprocess.DEVNULL,
            env=env,
            check=False,
        )
        if not answer.exists():
            raise PlantProcessDied(
                f"{what} ran in a process of its own (its plant needs an execution tool, and "
                f"pythonfmu's cannot be instantiated twice in one process), which ended without an "
                f"answer: {_how(child.returncode)}. The plant's FMU crashed it; its messages are above"
            )
        ok, value = pickle.loads(answer.read_bytes())
    if ok:
        return value
    raise value


def for_plant(spec, function, /, *args, **kwargs):
    """function(*args, **kwargs): in a process of its own when the plant of `spec` (a PlantSpec)
    needs an execution tool, else here."""
    if needs_execution_tool(spec):
        return call(function, *args, what=f"the loop of {Path(spec.fmu).name}", **kwargs)
    return function(*args, **kwargs)


def _answer(request: Path, answer: Path):
    function, args, kwargs = pickle.loads(request.read_bytes())
    try:
        result = (True, function(*args, **kwargs))
    except Exception as e:  # noqa: BLE001 - every error goes back to the caller, as in-process
        result = (False, e)
    try:
        data = pickle.dumps(result)
    except Exception:  # noqa: BLE001 - an exception that does not pickle: its type and text
        error = result[1]
        data = pickle.dumps((False, RuntimeError(f"{type(error).__name__}: {error}")))
    partial = answer.with_suffix(".partial")
    partial.write_bytes(data)
    partial.replace(answer)  # whole or absent


if __name__ == "__main__":
    _answer(Path(sys.argv[1]), Path(sys.argv[2]))
