"""The default loop's speed settings against the configuration they replaced, set explicitly:
gains recomputed at every point (`gain_tolerance` = 0, docs/model.md 16) and the plant on plain
Dormand-Prince (`integrator` = 1, docs/model.md 15). Every closed-loop scenario file on the sampled
design, every step, through arm-master: max |q - q_old| <= 1e-9 rad on scenarios/default.toml and
<= 1e-8 rad on the others (issue 22's bounds)."""

import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from armsim import scenario as sc
from armsim.paths import NATIVE_MASTER
from armsim.run import simulate

ROOT = Path(__file__).resolve().parents[1]
OLD_CONTROLLER = {"gain_tolerance": 0.0}
OLD_PLANT = {"integrator": 1}


def sampled_closed_loops() -> list[Path]:
    paths = []
    for path in sorted((ROOT / "scenarios").glob("*.toml")):
        if "fmu" in tomllib.loads(path.read_text()).get("plant", {}):
            continue  # another plant: the bounds are ArmPlant's
        s = sc.load(path)
        if s.loop == "closed" and s.plant_spec.is_default and s.controller.get("design", 0) == 0:
            paths.append(path)
    return paths


def q(r: dict) -> np.ndarray:
    return np.column_stack([r[f"q[{k}]"] for k in (1, 2, 3)])


NOT_BUILT = "arm-master not built (cargo build --release -p fmu-master)"


@pytest.mark.skipif(not NATIVE_MASTER.exists(), reason=NOT_BUILT)
@pytest.mark.parametrize("path", sampled_closed_loops(), ids=lambda p: p.stem)
def test_the_fast_defaults_keep_every_step_within_the_bound(path):
    s = sc.load(path)
    fast = simulate(s, backend="native")
    old = simulate(replace(s, controller={**s.controller, **OLD_CONTROLLER}), OLD_PLANT, backend="native")
    assert len(fast["time"]) == len(old["time"]) > 1
    deviation = float(np.abs(q(fast) - q(old)).max())
    bound = 1e-9 if path.stem == "default" else 1e-8
    print(f"{path.stem}: max |q - q_old| = {deviation:.2e} rad")
    assert deviation <= bound, f"{path.stem}: max |q - q_old| = {deviation:.2e} rad > {bound:g}"
    # The policy recomputed fewer gains than the two per point of the old rule.
    updates = fast["ctrl.gain_updates"][-1]
    assert updates < old["ctrl.gain_updates"][-1], "the policy kept no gain"


def test_the_list_holds_the_default_and_the_thesis_cases():
    names = {p.stem for p in sampled_closed_loops()}
    assert {"default", "default-jacobi", "table5-set4-1ms"} <= names, names
