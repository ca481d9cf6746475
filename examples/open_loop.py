"""The thesis's open-loop case (Figure 17): ArmPlant released from x(0) = [0, 0, 0, 0, pi/6, 0]
with no input. Writes results/open_loop.csv and results/open_loop.png.

Usage: .venv/bin/python examples/open_loop.py [--stop-time S] [--motors]
"""

import argparse
import csv
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from fmpy import simulate_fmu  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FMU = ROOT / "target" / "fmu" / "ArmPlant.fmu"
OUTPUTS = ["q[1]", "q[2]", "q[3]", "qd[1]", "qd[2]", "qd[3]", "tip_x", "tip_y", "energy"]


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--stop-time", type=float, default=3.0, help="simulated time [s] (default 3)")
    parser.add_argument(
        "--motors", action="store_true", help="motor mode (shorted motors) instead of torque mode"
    )
    parser.add_argument("--out", type=Path, default=ROOT / "results", help="output directory")
    args = parser.parse_args()
    if not FMU.exists():
        print(f"error: {FMU} not found; build it with: cargo run -p fmu-pack", file=sys.stderr)
        return 1
    mode = 0 if args.motors else 1
    print(f"simulating {FMU.name}: open loop, {'motor' if mode == 0 else 'torque'} mode, {args.stop_time} s")
    result = simulate_fmu(
        str(FMU),
        start_values={"q0[3]": math.pi / 6, "actuator_mode": mode},
        output=OUTPUTS,
        stop_time=args.stop_time,
        output_interval=1e-3,
    )
    args.out.mkdir(parents=True, exist_ok=True)
    csv_path = args.out / "open_loop.csv"
    with csv_path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time", *OUTPUTS])
        w.writerows(result.tolist())
    fig, (ax_q, ax_e) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    for k in (1, 2, 3):
        ax_q.plot(result["time"], result[f"q[{k}]"], label=f"θ{k}")
    ax_q.set_ylabel("joint angle [rad]")
    ax_q.set_title("Open loop, x(0) = [0, 0, 0, 0, π/6, 0] (thesis Figure 17)")
    ax_q.legend()
    ax_q.grid(True)
    ax_e.plot(result["time"], result["energy"], color="k")
    ax_e.set_ylabel("energy T + V [J]")
    ax_e.set_xlabel("time [s]")
    ax_e.grid(True)
    png_path = args.out / "open_loop.png"
    fig.tight_layout()
    fig.savefig(png_path, dpi=120)
    q = result[-1]
    print(f"final angles [rad]: {q['q[1]']:.3e} {q['q[2]']:.3e} {q['q[3]']:.3e}")
    print(f"energy dissipated: {result['energy'][0] - result['energy'][-1]:.4f} J")
    print(f"wrote {csv_path.relative_to(ROOT)} and {png_path.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
