"""The default closed loop: SdreController driving ArmPlant through its DC motors.

Thesis Table 5 set 4 (all joints to pi/6 along a 2 s quintic), motor mode, SDRE observer on with
positions only measured, starting from the thesis's wrong initial estimate
x_hat(0) = [0.1, 0.05, 0.1, 0.05, 0.1, 0.05] while the arm is at rest at 0; 3 s at 1 ms.
Writes results/closed_loop.csv (every recorded variable) and results/closed_loop.png, and prints
the figures of merit.

Usage: .venv/bin/python examples/closed_loop.py [--stop-time S] [--step H] [--out DIR]
"""

import argparse
import csv
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from armsim.cosim import closed_loop, joint_matrix  # noqa: E402

X_HAT0 = [0.1, 0.05, 0.1, 0.05, 0.1, 0.05]
V_MAX, I_PEAK = 12.0, 1.44


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--stop-time", type=float, default=3.0, help="simulated time [s] (default 3)")
    parser.add_argument("--step", type=float, default=1e-3, help="communication step [s] (default 1e-3)")
    parser.add_argument("--out", type=Path, default=ROOT / "results", help="output directory")
    args = parser.parse_args()
    print(
        f"closed loop: Table 5 set 4, motor mode, observer (positions), {args.stop_time} s at {args.step} s"
    )
    try:
        r = closed_loop(
            controller_params={f"x_hat0[{k + 1}]": v for k, v in enumerate(X_HAT0)},
            mode="motor",
            step=args.step,
            stop_time=args.stop_time,
            progress=True,
        )
    except FileNotFoundError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    t = r["time"]
    q, q_ref = joint_matrix(r, "q"), joint_matrix(r, "ctrl.q_ref")
    q_hat, qd, qd_hat = joint_matrix(r, "ctrl.q_hat"), joint_matrix(r, "qd"), joint_matrix(r, "ctrl.qd_hat")
    volts, current = joint_matrix(r, "V_applied"), joint_matrix(r, "i")
    track = np.abs(q - q_ref).max(axis=1)
    est = np.maximum(np.abs(q - q_hat).max(axis=1), np.abs(qd - qd_hat).max(axis=1))
    above = np.nonzero(est >= 1e-3)[0]
    settle = (
        t[above[-1] + 1] if len(above) and above[-1] + 1 < len(t) else (t[0] if not len(above) else np.inf)
    )

    args.out.mkdir(parents=True, exist_ok=True)
    csv_path = args.out / "closed_loop.csv"
    names = list(r)
    with csv_path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names)
        w.writerows(np.column_stack([r[n] for n in names]).tolist())

    fig, axes = plt.subplots(4, 1, sharex=True, figsize=(9, 11))
    for k in range(3):
        axes[0].plot(t, q[:, k], label=f"θ{k + 1}")
        axes[0].plot(t, q_ref[:, k], "k--", lw=0.8)
    axes[0].set_ylabel("angle [rad]")
    axes[0].set_title("Joint angles (dashed: quintic reference)")
    axes[0].legend()
    for ax, data, name, unit, limit in (
        (axes[1], volts, "V", "V", V_MAX),
        (axes[2], current, "i", "A", I_PEAK),
    ):
        for k in range(3):
            ax.plot(t, data[:, k], label=f"{name}{k + 1}")
        ax.axhline(limit, color="r", lw=0.8)
        ax.axhline(-limit, color="r", lw=0.8)
        ax.set_ylabel(f"{name} [{unit}]")
        ax.legend()
    axes[3].semilogy(t, np.maximum(est, 1e-16), label="estimation error (max over states)")
    axes[3].semilogy(t, np.maximum(track, 1e-16), label="tracking error |q - q_ref|")
    axes[3].axhline(1e-3, color="r", lw=0.8)
    axes[3].set_ylabel("error")
    axes[3].set_xlabel("time [s]")
    axes[3].legend()
    for ax in axes:
        ax.grid(True)
    fig.tight_layout()
    png_path = args.out / "closed_loop.png"
    fig.savefig(png_path, dpi=110)

    late = track[t >= 0.5].max() if (t >= 0.5).any() else float("nan")
    print(f"max tracking error       {track.max():.3e} rad (after 0.5 s: {late:.3e} rad)")
    print(f"final tracking error     {track[-1]:.3e} rad")
    print(f"estimation error < 1e-3  from t = {settle:.3f} s")
    print(f"peak |V| {np.abs(volts).max():.2f} V (limit {V_MAX}), peak |i| {np.abs(current).max():.3f} A")
    print(f"wrote {csv_path.relative_to(ROOT)} and {png_path.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
