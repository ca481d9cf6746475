"""ArmPlant's *_actual outputs: the parameters the plant integrates with (docs/model.md 5)."""

import numpy as np

from armsim.cosim import joint_matrix, open_loop

NOMINAL = {"m": 0.275, "l": 0.157, "cm": 0.5, "I": 5.6487e-4, "b_v": 7.6e-7, "J_m": 2.8e-6}
NOMINAL.update({"K_m": 3.95e-2, "K_g": 3.95e-2, "R_a": 8.33, "L_a": 6.17e-3})


def actual(r, name):
    return joint_matrix(r, f"{name}_actual")


def test_without_uncertainty_the_nominal_parameters_are_in_use():
    r = open_loop({"m[2]": 0.3}, mode="motor", stop_time=0.01)
    assert actual(r, "m")[0].tolist() == [0.275, 0.3, 0.275]
    for name, value in NOMINAL.items():
        if name != "m":
            assert np.all(actual(r, name) == value), name


def test_a_draw_stays_within_the_band_and_the_inertia_follows_mass_and_length():
    draws = []
    for seed in (1, 2, 3):
        r = open_loop({"uncertainty": 0.2, "uncertainty_seed": seed}, mode="motor", stop_time=0.01)
        for name, value in NOMINAL.items():
            x = actual(r, name)
            assert np.all(x == x[0]), f"{name}: drawn once per run"
            if name != "I":
                assert np.all((x[0] >= 0.8 * value) & (x[0] <= 1.2 * value)), name
        m, l_, inertia = actual(r, "m")[0], actual(r, "l")[0], actual(r, "I")[0]
        np.testing.assert_allclose(inertia, NOMINAL["I"] * (m / 0.275) * (l_ / 0.157) ** 2, rtol=1e-14)
        draws.append(m)
    assert not np.allclose(draws[0], draws[1]), "different seeds, different plants"
    again = open_loop({"uncertainty": 0.2, "uncertainty_seed": 2}, mode="motor", stop_time=0.01)
    assert np.array_equal(actual(again, "m")[0], draws[1]), "same seed, same plant"


def test_every_step_mode_redraws_at_communication_points():
    r = open_loop({"uncertainty": 0.2, "uncertainty_mode": 1}, mode="motor", stop_time=0.02)
    m = actual(r, "m")
    assert len(np.unique(m[:, 0])) > 5, "a new draw (from the 100-value table) at every step"
    assert np.all((m >= 0.8 * 0.275) & (m <= 1.2 * 0.275))
