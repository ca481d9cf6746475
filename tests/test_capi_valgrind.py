"""Memory checking under valgrind: a C master (tests/capi/driver.c) loads each FMU's shared
object, runs 300 instantiate/initialize/step/free cycles, 150 failed instantiations and 2000
random calls in legal and illegal orders with good and bad arguments; tests/capi/driver3.c does
the same through the FMI 3.0 API in every interface (200 cycles, 3000 calls). valgrind must
report no invalid read or write and no memory definitely lost: one lost block in any cycle
fails, so more cycles only cost time (1000 took 14–18 s for the controller, 300 take 6 s)."""

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from support import CONTROLLER, CONTROLLER3, PLANT, PLANT3, description, require, unzipped

CAPI = Path(__file__).parent / "capi"
CASES = {PLANT: ("V[1]", "q[1]"), CONTROLLER: ("q_meas[1]", "V[1]")}
CASES3 = {PLANT3: ("V", "q", "me"), CONTROLLER3: ("q_meas", "V", "se")}


def compiled(tmp_path_factory, source: str):
    if shutil.which("valgrind") is None:
        if os.environ.get("CI"):
            pytest.fail("valgrind is not installed (.ci/run installs it)")
        pytest.skip("valgrind is not installed (apt-get install valgrind)")
    exe = tmp_path_factory.mktemp("driver") / Path(source).stem
    subprocess.run(["gcc", "-O1", "-g", "-Wall", "-o", str(exe), str(CAPI / source), "-ldl"], check=True)
    return exe


@pytest.fixture(scope="module")
def driver(tmp_path_factory):
    return compiled(tmp_path_factory, "driver.c")


@pytest.fixture(scope="module")
def driver3(tmp_path_factory):
    return compiled(tmp_path_factory, "driver3.c")


def check(run):
    report = run.stderr
    summary = re.search(r"ERROR SUMMARY: (\d+) errors", report)
    print(run.stdout.strip(), "|", summary.group(0) if summary else "no summary")
    assert run.returncode == 0, report[-3000:]
    assert summary and summary.group(1) == "0", report[-3000:]
    assert "definitely lost: 0 bytes" in report or "no leaks are possible" in report, report[-3000:]


@pytest.mark.parametrize("fmu", [PLANT, CONTROLLER], ids=["ArmPlant", "SdreController"])
def test_no_invalid_access_and_no_leak(driver, fmu):
    md = description(require(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    so = Path(unzipped(fmu)) / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    inp, out = CASES[fmu]
    run = subprocess.run(
        ["valgrind", "--error-exitcode=99", "--leak-check=full", "--errors-for-leak-kinds=definite",
         str(driver), str(so), md.guid, str(vr[inp]), str(vr[out]), "300", "2000"],
        capture_output=True, text=True,
    )  # fmt: skip
    check(run)
    assert "300 cycles, 2000 random calls done" in run.stdout


@pytest.mark.parametrize("fmu", [PLANT3, CONTROLLER3], ids=["ArmPlant-fmi3", "SdreController-fmi3"])
def test_no_invalid_access_and_no_leak_in_the_fmi3_api(driver3, fmu):
    md = description(require(fmu))
    variables = {v.name: v for v in md.modelVariables}
    so = Path(unzipped(fmu)) / "binaries" / "x86_64-linux" / f"{md.coSimulation.modelIdentifier}.so"
    inp, out, other = CASES3[fmu]
    size = int(variables[inp].dimensions[0].start)
    clock = next((v.valueReference for v in md.modelVariables if v.type == "Clock"), 0)
    run = subprocess.run(
        ["valgrind", "--error-exitcode=99", "--leak-check=full", "--errors-for-leak-kinds=definite",
         str(driver3), str(so), md.guid, str(variables[inp].valueReference), str(size),
         str(variables[out].valueReference), other, str(clock), "200", "3000"],
        capture_output=True, text=True,
    )  # fmt: skip
    check(run)
    assert "200 cycles, 3000 random calls done" in run.stdout
