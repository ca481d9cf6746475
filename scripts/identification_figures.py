"""The identification's figures for README "Your own plant": on ArmPlant with the ±20 % draws of
seeds 1..N (torque and motor mode), the default loop's max |q − q_ref| told only the lengths, told
every parameter, and told the identified model (armsim identify's defaults). Run:
.venv/bin/python scripts/identification_figures.py [N] [--noise 1e-4]"""

import argparse
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from armsim.cosim import joint_matrix, open_loop  # noqa: E402
from armsim.identify import identify  # noqa: E402
from armsim.run import simulate, tracking_error  # noqa: E402
from armsim.scenario import load  # noqa: E402

LINK = ("m", "l", "cm", "I")
MOTOR = ("b_v", "J_m", "K_m", "K_g", "R_a", "L_a")


def drawn(plant: dict, mode: str) -> dict:
    """The plant's parameters in use (its *_actual outputs); the motors' as their mean (the
    controller's model has one motor type)."""
    r = open_loop(plant, mode=mode, step=1e-3, stop_time=1e-3)
    out = {name: [float(v) for v in joint_matrix(r, f"{name}_actual")[0]] for name in LINK}
    if mode == "motor":
        out.update({name: float(joint_matrix(r, f"{name}_actual")[0].mean()) for name in MOTOR})
    return out


def scenario_file(folder: Path, mode: str, seed: int, lengths: list) -> Path:
    path = folder / f"seed{seed}-{mode}.toml"
    path.write_text(
        f'format = 1\ntitle = "seed {seed}"\n[simulation]\nmode = "{mode}"\n'
        '[reference]\nq_goal = ["pi/6", "pi/6", "pi/6"]\n'
        f"[plant]\nuncertainty = 0.2\nuncertainty_seed = {seed}\n[controller]\nl = {lengths}\n"
    )
    return path


def loop_error(s) -> float:
    return float(tracking_error(simulate(s, backend="fmpy")).max())


def told(s, values: dict):
    expanded = {}
    for name, value in values.items():
        if isinstance(value, list):
            expanded.update({f"{name}[{k + 1}]": v for k, v in enumerate(value)})
        else:
            expanded[name] = value
    return replace(s, controller={**s.controller, **expanded})


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("seeds", type=int, nargs="?", default=5)
    parser.add_argument("--modes", nargs="*", default=["torque", "motor"])
    parser.add_argument(
        "--noise", type=float, default=0.0, help="angle noise [rad] in the identification runs"
    )
    args = parser.parse_args()
    print(
        "| mode | seed | told only l | told every parameter | identified | identified / told | fit residual |"
    )
    print("|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for mode in args.modes:
            for seed in range(1, args.seeds + 1):
                truth = drawn({"uncertainty": 0.2, "uncertainty_seed": seed}, mode)
                s = load(scenario_file(Path(tmp), mode, seed, truth["l"]))
                plant = {**s.plant, "noise_q_std": args.noise, "noise_seed": seed} if args.noise else s.plant
                signals = "measured" if args.noise else "state"
                ident = identify(replace(s, plant=plant), signals=signals)
                lengths, everything = loop_error(s), loop_error(told(s, truth))
                identified = loop_error(told(s, ident.parameters))
                print(
                    f"| {mode} | {seed} | {lengths:.3e} | {everything:.3e} | {identified:.3e} |"
                    f" {identified / everything:.3f} | {ident.mechanical.residual:.1e} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
