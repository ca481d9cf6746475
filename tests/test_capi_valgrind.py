"""Memory checking under valgrind: a C master (tests/capi/driver.c) loads each FMU's shared
object, runs 1000 instantiate/initialize/step/free cycles, 150 failed instantiations and 2000
random calls in legal and illegal orders with good and bad arguments. valgrind must report no
invalid read or write and no memory definitely lost."""

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from support import CONTROLLER, PLANT, description, require, unzipped

DRIVER = Path(__file__).parent / "capi" / "driver.c"
CASES = {PLANT: ("V[1]", "q[1]"), CONTROLLER: ("q_meas[1]", "V[1]")}


@pytest.fixture(scope="module")
def driver(tmp_path_factory):
    if shutil.which("valgrind") is None:
        if os.environ.get("CI"):
            pytest.fail("valgrind is not installed (.ci/run installs it)")
        pytest.skip("valgrind is not installed (apt-get install valgrind)")
    exe = tmp_path_factory.mktemp("driver") / "driver"
    subprocess.run(["gcc", "-O1", "-g", "-Wall", "-o", str(exe), str(DRIVER), "-ldl"], check=True)
    return exe


@pytest.mark.parametrize("fmu", [PLANT, CONTROLLER], ids=["ArmPlant", "SdreController"])
def test_no_invalid_access_and_no_leak(driver, fmu):
    md = description(require(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    so = Path(unzipped(fmu)) / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    inp, out = CASES[fmu]
    run = subprocess.run(
        ["valgrind", "--error-exitcode=99", "--leak-check=full", "--errors-for-leak-kinds=definite",
         str(driver), str(so), md.guid, str(vr[inp]), str(vr[out]), "1000", "2000"],
        capture_output=True, text=True,
    )  # fmt: skip
    report = run.stderr
    summary = re.search(r"ERROR SUMMARY: (\d+) errors", report)
    print(run.stdout.strip(), "|", summary.group(0) if summary else "no summary")
    assert run.returncode == 0, report[-3000:]
    assert summary and summary.group(1) == "0", report[-3000:]
    assert "definitely lost: 0 bytes" in report or "no leaks are possible" in report, report[-3000:]
    assert "1000 cycles, 2000 random calls done" in run.stdout
