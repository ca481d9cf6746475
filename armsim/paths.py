"""Where the project's built files are: the packaged FMUs and the native master. In a checkout they
are under target/; an installed armsim (`pip install .`) finds the FMUs in $ARMSIM_FMUS (the
folder `cargo run -p fmu-pack` writes, target/fmu/) and writes results under the working folder."""

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
IN_CHECKOUT = (ROOT / "Cargo.toml").exists()
FMU_DIR = Path(os.environ.get("ARMSIM_FMUS", ROOT / "target" / "fmu"))
PLANT = FMU_DIR / "ArmPlant.fmu"
CONTROLLER = FMU_DIR / "SdreController.fmu"
# The FMI 3.0 editions (the same binaries with FMI 3.0 descriptions: fmi-layer's fmi3 front end).
PLANT3 = FMU_DIR / "fmi3" / "ArmPlant.fmu"
CONTROLLER3 = FMU_DIR / "fmi3" / "SdreController.fmu"
EDITIONS = {2: (PLANT, CONTROLLER), 3: (PLANT3, CONTROLLER3)}
NATIVE_MASTER = ROOT / "target" / "release" / "arm-master"
RESULTS = (ROOT if IN_CHECKOUT else Path.cwd()) / "results"
# The chain's momentum regressors for `armsim identify` (arm-model's arm-regressor binary).
REGRESSOR = ROOT / "target" / "release" / "arm-regressor"
