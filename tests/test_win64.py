"""The FMUs' Windows binaries (binaries/win64, cross-built by fmu-pack) under wine. A C master,
tests/capi/driver.c, cross-compiled with mingw-w64, loads each DLL with LoadLibrary as a Windows
master does; the same master built natively runs the linux64 binaries, and the two must agree.
./test.sh installs the toolchain and wine (scripts/install-system-packages.sh) and requires the
DLLs (ARM_FMU_WIN64=require), so nothing here is skipped: a missing piece fails with what to
install."""

from __future__ import annotations

import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from capi.fmi3 import SIGNATURES
from fmpy import supported_platforms
from fmpy.validation import validate_fmu
from support import CONTROLLER, CONTROLLER3, PLANT, PLANT3, description, require, unzipped, vec

from armsim.cosim import closed_loop as armsim_loop
from armsim.coupling import mode_parameters, wiring
from armsim.scenario import load

ROOT = Path(__file__).resolve().parents[1]
DRIVER = Path(__file__).parent / "capi" / "driver.c"
FMUS = {"ArmPlant": PLANT, "SdreController": CONTROLLER}
FMUS3 = {"ArmPlant": PLANT3, "SdreController": CONTROLLER3}
# (a Real input, a Real output) the memory cycles drive
CYCLE_VARIABLES = {"ArmPlant": ("V[1]", "q[1]"), "SdreController": ("q_meas[1]", "V[1]")}
# What the DLLs may import: Windows' own libraries (no MinGW runtime, no Rust runtime DLL).
SYSTEM_DLLS = {"KERNEL32.dll", "ADVAPI32.dll", "msvcrt.dll", "ntdll.dll", "USERENV.dll", "WS2_32.dll"}
INSTALL = "apt-get install rustc-web cargo-web rust-web-src gcc-mingw-w64-x86-64 wine64 (./test.sh does)"
MSRV = (1, 87)  # Cargo.toml's rust-version


def tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        pytest.fail(f"{name} is not installed: {INSTALL}")
    return path


def version(command: list[str]) -> str:
    return subprocess.run(command, capture_output=True, text=True, check=True).stdout.splitlines()[0]


@pytest.fixture(scope="module")
def wine(tmp_path_factory):
    """The wine command and its environment: a prefix of this test run, quiet, without the Mono
    and Gecko installers (which would wait for a click)."""
    prefix = tmp_path_factory.mktemp("wineprefix")
    env = {
        "PATH": "/usr/bin:/bin",
        "HOME": str(prefix),
        "WINEPREFIX": str(prefix),
        "WINEDEBUG": "-all",
        "WINEDLLOVERRIDES": "mscoree=;mshtml=",
        "LANG": "C.UTF-8",  # wine reads the arguments as UTF-8
    }
    return tool("wine"), env, prefix


@pytest.fixture(scope="module")
def drivers(tmp_path_factory):
    """(native driver, Windows driver.exe)."""
    out = tmp_path_factory.mktemp("drivers")
    native, exe = out / "driver", out / "driver.exe"
    subprocess.run([tool("gcc"), "-O1", "-Wall", "-o", str(native), str(DRIVER), "-ldl"], check=True)
    mingw = [tool("x86_64-w64-mingw32-gcc"), "-O1", "-Wall", "-o", str(exe), str(DRIVER), "-lshell32"]
    subprocess.run(mingw, check=True)
    return native, exe


def windows_path(path: Path) -> str:
    """wine's name of a POSIX path (its Z: drive is /)."""
    return "Z:" + str(path).replace("/", "\\")


def library(fmu: Path, platform: str) -> Path:
    md = description(require(fmu))
    name = md.coSimulation.modelIdentifier + (".dll" if platform == "win64" else ".so")
    path = Path(unzipped(fmu)) / "binaries" / platform / name
    if not path.exists():
        pytest.fail(
            f"{fmu.name} has no {path.name}: build it with ARM_FMU_WIN64=require cargo run -p fmu-pack"
        )
    return path


def run(command: list[str], env=None, expect=0) -> str:
    r = subprocess.run(command, capture_output=True, text=True, encoding="utf-8", env=env, timeout=600)
    assert r.returncode == expect, (
        f"{command[:3]}: exit {r.returncode}\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
    )
    return r.stdout


def on_wine(wine, exe: Path, args: list[str], expect=0) -> str:
    command, env, _ = wine
    return run([command, str(exe), *args], env=env, expect=expect)


@pytest.mark.parametrize("name", FMUS)
def test_each_fmu_carries_a_win64_dll_that_needs_only_windows(name):
    fmu = FMUS[name]
    assert validate_fmu(str(require(fmu))) == []
    assert supported_platforms(str(fmu)) == ["linux64", "win64"]
    with zipfile.ZipFile(fmu) as z:
        assert f"binaries/win64/{name}.dll" in z.namelist()
    dump = run([tool("x86_64-w64-mingw32-objdump"), "-p", str(library(fmu, "win64"))])
    imports = set(re.findall(r"DLL Name: (\S+)", dump))
    exports = set(re.findall(r"\] (fmi2\w+)", dump))
    print(f"{name}.dll imports {sorted(imports)}, exports {len(exports)} fmi2 functions")
    assert imports <= SYSTEM_DLLS, imports - SYSTEM_DLLS
    assert {"fmi2Instantiate", "fmi2DoStep", "fmi2SerializeFMUstate"} <= exports


@pytest.mark.parametrize("name", FMUS)
def test_the_fmi3_edition_carries_the_same_dll_with_every_fmi3_function(name):
    """The FMI 3.0 edition's binaries/x86_64-windows DLL is the FMI 2.0 edition's file, and it
    exports the 75 functions of FMI 3.0 (their behaviour is tested on linux64; under wine only the
    FMI 2.0 functions run)."""
    fmu3 = FMUS3[name]
    with zipfile.ZipFile(require(fmu3)) as z:
        binaries = sorted(n for n in z.namelist() if n.startswith("binaries/"))
        assert binaries == [f"binaries/x86_64-linux/{name}.so", f"binaries/x86_64-windows/{name}.dll"]
        dll = z.read(f"binaries/x86_64-windows/{name}.dll")
    assert dll == library(FMUS[name], "win64").read_bytes()
    path = Path(unzipped(fmu3)) / "binaries" / "x86_64-windows" / f"{name}.dll"
    exports = set(re.findall(r"\] (fmi3\w+)", run([tool("x86_64-w64-mingw32-objdump"), "-p", str(path)])))
    assert exports == set(SIGNATURES), set(SIGNATURES) ^ exports


def test_the_toolchain_is_the_one_the_recipe_was_checked_with():
    """The recipe rides on moving Debian packages: Debian's rustc must still reach the MSRV and
    have the win7 target, and the linker and wine must be there."""
    rustc = version(["/usr/bin/rustc", "--version"])
    major, minor = map(int, re.match(r"rustc (\d+)\.(\d+)", rustc).groups())
    targets = run(["/usr/bin/rustc", "--print", "target-list"]).split()
    gcc = version([tool("x86_64-w64-mingw32-gcc"), "--version"])
    wine = version([tool("wine"), "--version"])
    print(f"{rustc}; {gcc}; {wine}")
    assert (major, minor) >= MSRV
    assert "x86_64-win7-windows-gnu" in targets
    assert re.match(r"wine-(\d+)", wine) and int(re.match(r"wine-(\d+)", wine).group(1)) >= 8


@pytest.mark.parametrize("name", FMUS)
def test_instantiate_step_states_and_free_in_a_loop_under_wine(name, wine, drivers):
    md = description(FMUS[name])
    vr = {v.name: v.valueReference for v in md.modelVariables}
    inp, out = CYCLE_VARIABLES[name]
    args = [windows_path(library(FMUS[name], "win64")), md.guid, str(vr[inp]), str(vr[out]), "200", "2000"]
    assert "200 cycles, 2000 random calls done" in on_wine(wine, drivers[1], args)


# (an array input, an array output, the other interface) the FMI 3.0 driver drives
CYCLE_ARRAYS = {"ArmPlant": ("V", "q", "me"), "SdreController": ("q_meas", "V", "se")}


@pytest.mark.parametrize("name", FMUS)
def test_the_fmi3_functions_of_the_dll_in_every_interface_under_wine(name, wine, tmp_path_factory):
    """tests/capi/driver3.c cross-built: instantiate/initialize/step (or activate the clock, or
    integrate in Model Exchange)/FMU-state/free cycles and random calls with bad arguments through
    the FMI 3.0 functions of the Windows DLL, as the valgrind test does on linux64."""
    exe = tmp_path_factory.mktemp("driver3") / "driver3.exe"
    source = Path(__file__).parent / "capi" / "driver3.c"
    run([tool("x86_64-w64-mingw32-gcc"), "-O1", "-Wall", "-o", str(exe), str(source)])
    md = description(require(FMUS3[name]))
    variables = {v.name: v for v in md.modelVariables}
    inp, out, other = CYCLE_ARRAYS[name]
    clock = next((v.valueReference for v in md.modelVariables if v.type == "Clock"), 0)
    dll = Path(unzipped(FMUS3[name])) / "binaries" / "x86_64-windows" / f"{name}.dll"
    args = [windows_path(dll), md.guid, str(variables[inp].valueReference)]
    args += [str(int(variables[inp].dimensions[0].start)), str(variables[out].valueReference)]
    args += [other, str(clock), "150", "3000"]
    assert "150 cycles, 3000 random calls done" in on_wine(wine, exe, args)


def refusals(driver_output: str) -> dict[str, str]:
    return dict(line.split(": ", 1) for line in driver_output.splitlines() if ": " in line)


@pytest.mark.parametrize("name", FMUS)
def test_every_refused_call_says_the_same_on_both_platforms(name, wine, drivers):
    md = description(FMUS[name])
    vr = {v.name: v.valueReference for v in md.modelVariables}
    inp, out = (str(vr[n]) for n in CYCLE_VARIABLES[name])
    native = refusals(
        run(
            [
                str(drivers[0]),
                "refusals",
                str(library(FMUS[name], "linux64")),
                md.guid,
                inp,
                out,
                "file:///tmp/r",
            ]
        )
    )
    windows = refusals(
        on_wine(
            wine,
            drivers[1],
            ["refusals", windows_path(library(FMUS[name], "win64")), md.guid, inp, out, "file:///C:/r"],
        )
    )
    located = "instantiate from the given location"
    assert native.pop(located).endswith("resources: /tmp/r")
    assert windows.pop(located).endswith("resources: C:\\r")
    assert windows == native
    refused = [call for call, said in native.items() if said.startswith("status 3: ")]
    print(f"{name}: {len(refused)} calls refused alike, e.g. {native['doStep with a negative step']}")
    assert len(refused) == 9 and all(len(native[call]) > len("status 3: ") + 10 for call in refused)


# (resource location, what the FMU must make of it on Windows)
LOCATIONS = [
    ("file:///C:/arm%20fm%C3%BC/ArmPlant/resources", "C:\\arm fmü\\ArmPlant\\resources"),
    ("file:/C:/arm%20fm%C3%BC/ArmPlant/resources", "C:\\arm fmü\\ArmPlant\\resources"),
    ("file://localhost/C:/arm%20fm%C3%BC/ArmPlant/resources", "C:\\arm fmü\\ArmPlant\\resources"),
    ("file://server/share/arm%20fmu/resources", "\\\\server\\share\\arm fmu\\resources"),
]


def test_an_fmu_unpacked_in_a_folder_with_a_space_and_an_umlaut_under_wine(wine, drivers):
    """The FMU as a Windows master unpacks it: into C:\\arm fmü\\ArmPlant, the DLL loaded from
    there and the resource location pointing there (and the other forms of FMI 2.0 §2.1.6)."""
    _, _, prefix = wine
    folder = prefix / "drive_c" / "arm fmü" / "ArmPlant"
    shutil.copytree(unzipped(PLANT), folder, dirs_exist_ok=True)
    (folder / "resources").mkdir(exist_ok=True)
    md = description(PLANT)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    dll = "C:\\arm fmü\\ArmPlant\\binaries\\win64\\ArmPlant.dll"
    for location, path in LOCATIONS:
        said = refusals(
            on_wine(wine, drivers[1], ["refusals", dll, md.guid, str(vr["V[1]"]), str(vr["q[1]"]), location])
        )
        assert said["instantiate from the given location"].endswith(f"resources: {path}"), location
    # A location with no drive or server has no Windows path: refused, with its reason.
    said = on_wine(wine, drivers[1], ["refusals", dll, md.guid, "0", "0", "file:///tmp/resources"], expect=3)
    assert "has no drive letter (file:///C:/...) or server" in said


def closed_loop(driver: list[str], platform: str) -> np.ndarray:
    """The default scenario in docs/interface.md's order through the driver: rows of q[1..3] and
    q_ref[1..3]."""
    s = load(ROOT / "scenarios" / "default.toml")
    plant, ctrl = description(PLANT), description(CONTROLLER)
    pv = {v.name: v.valueReference for v in plant.modelVariables}
    cv = {v.name: (v.valueReference, v.type) for v in ctrl.modelVariables}
    wires = wiring(s.mode, "sequential")
    params = {**mode_parameters(s.mode)["controller"], **wires.controller_sets, **s.controller_parameters()}
    params["sample_time"] = s.step
    reals = {n: v for n, v in params.items() if cv[n][1] == "Real"}
    flags = {n: v for n, v in params.items() if cv[n][1] == "Boolean"}
    assert set(reals) | set(flags) == set(params) - {"output_mode", "reference_mode"}  # both at default

    def refs(names, table):
        return ",".join(str(table[n] if table is pv else table[n][0]) for n in names) or "-"

    def values(d):
        return ",".join(repr(float(v)) for v in d.values()) or "-"

    lib = windows_path if platform == "win64" else str
    args = [
        "loop",
        lib(library(PLANT, platform)),
        plant.guid,
        lib(library(CONTROLLER, platform)),
        ctrl.guid,
        repr(s.step),
        str(round(s.stop_time / s.step)),
        refs([o for o, _ in wires.to_controller], pv),
        refs([i for _, i in wires.to_controller], cv),
        refs([o for o, _ in wires.to_plant], cv),
        refs([i for _, i in wires.to_plant], pv),
        refs(vec("q"), pv),
        refs(vec("q_ref"), cv),
        refs(reals, cv),
        values(reals),
        refs(flags, cv),
        values(flags),
    ]
    out = driver(args)
    return np.array([[float(x) for x in line.split()] for line in out.splitlines()])


def test_the_default_closed_loop_of_both_dlls_agrees_with_linux64(wine, drivers):
    native = closed_loop(lambda args: run([str(drivers[0]), *args]), "linux64")
    windows = closed_loop(lambda args: on_wine(wine, drivers[1], args), "win64")
    assert native.shape == windows.shape == (3001, 6)
    errors = {
        name: np.abs(rows[:, :3] - rows[:, 3:]).max(axis=1)
        for name, rows in (("linux64", native), ("win64", windows))
    }
    for name, e in errors.items():
        print(f"{name}: final {e[-1]:.6e} max {e.max():.6e} rad")
    diff = np.abs(native - windows).max()
    print(f"max |q_win64 - q_linux64| over the run {diff:.1e} rad")
    assert abs(errors["win64"][-1] - errors["linux64"][-1]) <= 1e-10
    assert abs(errors["win64"].max() - errors["linux64"].max()) <= 1e-10
    assert diff <= 1e-10
    assert errors["linux64"][-1] <= 1e-9
    # The native driver is the master of docs/interface.md: armsim's fmpy master agrees.
    r = armsim_loop(None, load(ROOT / "scenarios" / "default.toml").controller_parameters())
    fmpy_rows = np.column_stack([r[n] for n in [*vec("q"), *(f"ctrl.{n}" for n in vec("q_ref"))]])
    assert np.array_equal(fmpy_rows, native)
