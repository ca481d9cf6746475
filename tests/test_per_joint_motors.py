"""A motor per joint (docs/interface.md: every motor constant one value per joint): on ±20 %
uncertainty seeds, whose three motors differ, the controller told each motor's constants tracks
in motor mode as well as in torque mode, and so does the one told the identified motors. Told
only the motors' mean (one motor type, as before) it tracks several times worse."""

from __future__ import annotations

import numpy as np
import pytest

from armsim import run, scenario
from armsim.identify import identify

BASE = """format = 1
title = "a motor per joint"
[simulation]
mode = "{mode}"
[plant]
uncertainty = 0.2
uncertainty_seed = {seed}
[reference]
q_goal = ["pi/6", "pi/6", "pi/6"]
t_final = 2.0
[controller]
use_observer = false
measured = [true, true, true, true, true, true]
{told}
"""
LINKS = ("m", "l", "cm", "I")
MOTORS = ("b_v", "J_m", "K_m", "K_g", "R_a", "L_a")


def loop(tmp_path, mode: str, seed: int, told: dict) -> tuple[float, dict]:
    """The loop's max tracking error and the plant's drawn parameters (its *_actual outputs)."""
    path = tmp_path / f"{mode}-{seed}.toml"
    path.write_text(BASE.format(mode=mode, seed=seed, told="\n".join(f"{k} = {v}" for k, v in told.items())))
    s = scenario.load(path)
    r = run.simulate(s, backend="auto")
    drawn = {n: [float(r[f"{n}_actual[{k}]"][0]) for k in (1, 2, 3)] for n in LINKS + MOTORS}
    return float(run.tracking_error(r).max()), drawn


@pytest.mark.parametrize("seed", [1, 4])
def test_told_each_motor_the_loop_tracks_as_in_torque_mode(tmp_path, seed):
    _, drawn = loop(tmp_path, "motor", seed, {})
    spread = max(np.ptp(drawn[n]) / np.mean(drawn[n]) for n in MOTORS)
    assert spread > 0.1, "the seed's motors must differ"
    arm = {n: drawn[n] for n in LINKS}
    torque, _ = loop(tmp_path, "torque", seed, arm)
    motor, _ = loop(tmp_path, "motor", seed, drawn)
    mean, _ = loop(tmp_path, "motor", seed, arm | {n: float(np.mean(drawn[n])) for n in MOTORS})
    print(f"seed {seed}: motors differ by up to {100 * spread:.0f} %; torque mode told {torque:.2e} rad,")
    print(f"  motor mode told each motor {motor:.2e}, told their mean {mean:.2e}")
    assert motor <= 2 * torque
    assert mean >= 3 * motor, "the motors' own constants must matter"


def test_the_identified_motors_track_as_the_told_ones(tmp_path):
    """identify fits each motor's constants (the lengths stated, as the seed drew them)."""
    _, drawn = loop(tmp_path, "motor", 1, {})
    path = tmp_path / "identify.toml"
    path.write_text(BASE.format(mode="motor", seed=1, told=f"l = {drawn['l']}"))
    fit = identify(scenario.load(path), step=5e-4, duration=4.0, validation=2.0)
    # The electrical constants of each motor; K_m only up to the scale the data leave open (the
    # motors' mean K_m / K_g is taken as 1, docs/model.md 14, and this seed's is not).
    for name in ("K_g", "R_a", "L_a"):
        assert fit.parameters[name] == pytest.approx(drawn[name], rel=5e-3), name
    torque, _ = loop(tmp_path, "torque", 1, {n: drawn[n] for n in LINKS})
    identified, _ = loop(tmp_path, "motor", 1, fit.parameters)
    print(
        f"seed 1: torque mode told {torque:.2e} rad, motor mode told the identified motors {identified:.2e}"
    )
    assert identified <= 2 * torque
