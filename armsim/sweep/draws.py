"""The draws of a sweep's seed (docs/model.md §5): what the plant draws itself (ArmPlant's
`uncertainty_seed`, `noise_seed`), or what the master draws of a plant of another make
(`[sweep] perturb`), and the parameters a run sets for it."""

from __future__ import annotations

import numpy as np

from armsim.fmu import start_values
from armsim.run import ACTUAL
from armsim.scenario import Scenario


def draws_itself(s: Scenario) -> bool:
    """Whether the plant draws its uncertainty itself (ArmPlant's `uncertainty_seed`)."""
    return "uncertainty_seed" in start_values(s.plant_spec.fmu)


def master_draw(s: Scenario, seed: int) -> dict:
    """The master's draw for a plant that does not draw itself: each element of the [sweep]
    perturb parameters (the plant's own names) as nominal · (1 − u + 2u·α), α ~ U(0, 1) from a
    numpy PCG64 stream seeded with the seed (docs/model.md §5's rule); the nominal is the
    scenario's value or the plant's start value."""
    starts = start_values(s.plant_spec.fmu)
    rng = np.random.default_rng(seed)
    u = s.sweep.uncertainty
    out = {}
    for base in s.sweep.perturb:
        for name in [n for n in starts if n == base or n.startswith(f"{base}[")]:
            nominal = float(s.plant.get(name, starts[name]))
            out[name] = nominal * (1 - u + 2 * u * rng.random())
    return out


def drawn_column(name: str) -> str:
    """The sweep table's column of a parameter the master drew: `m[2]` -> `m_actual[2]`."""
    base, bracket, index = name.partition("[")
    return f"{base}{ACTUAL}{bracket}{index}"


def has_noise(s: Scenario) -> bool:
    """Whether the plant draws measurement noise itself (ArmPlant's `noise_seed`)."""
    return "noise_seed" in start_values(s.plant_spec.fmu)


def plant_overrides(s: Scenario, seed: int, noise: bool) -> dict:
    sw = s.sweep
    if draws_itself(s):
        out = {
            "uncertainty": sw.uncertainty,
            "uncertainty_mode": 0 if sw.uncertainty_mode == "once" else 1,
            "uncertainty_seed": seed,
        }
    else:
        out = master_draw(s, seed)
    if noise:
        out.update({"noise_q_std": sw.noise_q_std, "noise_qd_std": sw.noise_qd_std, "noise_seed": seed})
    return out
