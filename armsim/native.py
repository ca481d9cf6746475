"""arm-master, the native master (fmu-master), as armsim's second master: a loop run as one
process (`native_loop`), or through an `arm-master --serve` process kept per loop for the next
run where armsim.fmu.keep_loaded is on (a sweep's worker; `servers`, `close_servers`). The same
calling order and record as armsim.cosim's fmpy master, bit for bit."""

from __future__ import annotations

import atexit
import os
import select
import shutil
import subprocess
import tempfile
import threading
from pathlib import Path

import numpy as np

from armsim.fmu import keeps_loaded
from armsim.plant import DEFAULT_REL_TOL, PlantSpec


def _master_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(float(value)) if isinstance(value, float) else str(value)


def native_loop(
    plant_params,
    controller_params,
    mode,
    step,
    stop_time,
    plant: PlantSpec,
    controller_fmu,
    progress,
    master,
    limits,
):
    """The loop in the native master (fmu-master's arm-master, on the rust-fmi importer). With
    armsim.fmu.keep_loaded on (a sweep's worker) through an `arm-master --serve` process kept
    for the next run of the same loop."""
    if not Path(master).exists():
        raise FileNotFoundError(f"{master} not found: build it with `cargo build --release -p fmu-master`")
    coupling = limits["coupling"]
    fixed = master_command(master, plant, controller_fmu, mode, coupling, step, stop_time, controller_params)
    if keeps_loaded() and not progress:
        return _server(fixed).run(plant_params or {}, limits)
    with tempfile.TemporaryDirectory(prefix="armsim-native-") as tmp:
        out = Path(tmp) / "run.f64"
        cmd = [*fixed, "--out", str(out)] + (["--progress"] if progress else [])
        if limits.get("abort_error") is not None:
            cmd += ["--abort-error", repr(limits["abort_error"])]
        for name, value in (plant_params or {}).items():
            cmd += ["--plant-param", f"{name}={_master_value(value)}"]
        try:
            run = subprocess.run(
                cmd,
                stdout=subprocess.DEVNULL,
                stderr=None if progress else subprocess.PIPE,
                text=True,
                timeout=limits.get("time_limit"),
            )
        except subprocess.TimeoutExpired:
            raise TimeoutError(
                f"arm-master: stopped after the time limit of {limits['time_limit']:g} s"
            ) from None
        if run.returncode != 0:
            detail = "\n".join((run.stderr or "").strip().splitlines()[-5:])
            raise RuntimeError(f"arm-master failed (exit status {run.returncode}): {detail or 'see above'}")
        return _read_binary(out)


def master_command(
    master, plant: PlantSpec, controller_fmu, mode, coupling, step, stop_time, controller_params
) -> list[str]:
    """arm-master's command for a loop (binary record, every step), without its output file and
    the plant's parameters (given per run)."""
    cmd = [str(master), "--plant", str(plant.fmu), "--controller", str(controller_fmu), "--mode", mode]
    cmd += native_plant_flags(plant) + ["--coupling", coupling, "--binary"]
    cmd += ["--step", repr(step), "--stop-time", repr(stop_time)]
    for name, value in (controller_params or {}).items():
        cmd += ["--controller-param", f"{name}={_master_value(value)}"]
    return cmd


def _read_binary(path: Path) -> dict[str, np.ndarray]:
    with path.open("rb") as f:  # a header line, then the rows as little-endian f64
        names = f.readline().decode().strip().split(",")
        data = np.fromfile(f, dtype="<f8").reshape(-1, len(names))
    return {name: data[:, j] for j, name in enumerate(names)}


class _Server:
    """An `arm-master --serve` process (fmu-master/src/main.rs: the FMUs loaded once, one run a
    line of its standard input, from fresh instances); its messages go to a log file, read back
    when a run fails."""

    def __init__(self, cmd: list[str]):
        self.folder = Path(tempfile.mkdtemp(prefix="armsim-serve-"))
        self.log = self.folder / "stderr.log"
        with self.log.open("ab") as log:
            self.process = subprocess.Popen(
                [*cmd, "--serve"], stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=log, text=True
            )

    def run(self, plant_params: dict, limits: dict) -> dict[str, np.ndarray]:
        out = self.folder / "run.f64"
        abort = limits.get("abort_error")
        fields = [str(out), "-" if abort is None else repr(abort)]
        fields += [f"{name}={_master_value(value)}" for name, value in plant_params.items()]
        os.truncate(self.log, 0)
        try:
            self.process.stdin.write("\t".join(fields) + "\n")
            self.process.stdin.flush()
        except OSError:
            pass  # it died: said below
        limit = limits.get("time_limit")
        ready, _, _ = select.select([self.process.stdout], [], [], limit)
        if not ready:
            self.close()
            raise TimeoutError(f"arm-master: stopped after the time limit of {limit:g} s")
        answer = self.process.stdout.readline().rstrip("\n")
        if not answer:
            self.close()
            detail = "\n".join(self.log.read_text(errors="replace").strip().splitlines()[-5:])
            raise RuntimeError(f"arm-master --serve ended (exit status {self.process.poll()}): {detail}")
        status, _, message = answer.partition("\t")
        if status != "ok":
            detail = "\n".join(self.log.read_text(errors="replace").strip().splitlines()[-5:])
            raise RuntimeError(f"arm-master failed: {message}" + (f" ({detail})" if detail else ""))
        self.loop_seconds = float(message)  # the run's loop by arm-master's clock (bench reads it)
        return _read_binary(out)

    def close(self):
        _SERVERS.pop(self.key, None)
        if self.process.poll() is None:
            self.process.kill()
        self.process.wait()
        shutil.rmtree(self.folder, ignore_errors=True)


# The arm-master --serve processes of this process by their fixed arguments (the newest few).
_SERVERS: dict[tuple, _Server] = {}


def servers() -> list[_Server]:
    """The `arm-master --serve` processes this process keeps (armsim.fmu.keep_loaded), oldest
    first; a server's `loop_seconds` is its last run's loop by arm-master's own clock."""
    return list(_SERVERS.values())


def close_servers():
    """Ends the kept `arm-master --serve` processes (the next kept-loaded run starts one)."""
    for server in servers():
        server.close()


def _server(cmd: list[str]) -> _Server:
    key = (threading.get_ident(), *cmd)  # one a thread: a server runs one loop at a time
    server = _SERVERS.get(key)
    if server is None or server.process.poll() is not None:
        if server is not None:
            server.close()
        while len(_SERVERS) >= 2:
            next(iter(_SERVERS.values())).close()
        server = _SERVERS[key] = _Server(cmd)
        server.key = key
        atexit.register(server.close)
    return server


def native_plant_flags(plant: PlantSpec) -> list[str]:
    """arm-master's flags for a plant of another make (none for ArmPlant as it is)."""
    flags = []
    if plant.interface != "auto":
        flags += ["--plant-interface", {"CoSimulation": "cs", "ModelExchange": "me"}[plant.interface]]
    if plant.rel_tol != DEFAULT_REL_TOL:  # (arm-master's default is the same)
        flags += ["--plant-rel-tol", repr(plant.rel_tol)]
    for key, names in plant.names.items():
        flags += ["--plant-name", f"{key}={names if isinstance(names, str) else ','.join(names)}"]
    return flags
