"""Runs a scenario: the co-simulation, its figures of merit, the CSV and the plots."""

from __future__ import annotations

import csv
import functools
import math
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from armsim.cosim import angles, joint_matrix, open_loop, speeds
from armsim.fmu import description, start_values, vec
from armsim.masters import Limits, Loop, LoopFiles, loop_files, master_of
from armsim.paths import CONTROLLER, PLANT
from armsim.scenario import Scenario

# The motor constants the limits and the torque-mode equivalents need (docs/model.md §3).
MOTOR_CONSTANTS = ("V_max", "i_peak", "tau_peak", "N_gear", "K_m", "K_g", "R_a")


class SimulationError(RuntimeError):
    """An FMU or the native master refused or failed the run (the FMU's logger says why)."""


def simulate(
    s: Scenario,
    plant_params: dict | None = None,
    progress: bool = False,
    backend: str = "fmpy",
    limits: Limits | None = None,
    files: LoopFiles | None = None,
) -> dict:
    """The scenario's co-simulation; `plant_params` override the scenario's (used by sweeps).
    `files`: the loop's files and master (armsim.masters); by default the scenario's, on the
    master that `backend` ("fmpy", "native" or "auto") chooses. `limits`: when a closed loop's
    run ends early."""
    plant = {**s.plant, **(plant_params or {})}
    files = files or loop_files(s, backend)
    try:
        if s.loop == "open":
            spec = s.plant_spec
            common = {"mode": s.mode, "step": s.step, "stop_time": s.stop_time, "progress": progress}
            common.update(plant_names=spec.names, plant_interface=spec.interface, plant_rel_tol=spec.rel_tol)
            return open_loop(plant, **common, plant_fmu=files.plant_fmu)
        loop = Loop.of(s, files, limits or Limits())
        return master_of(files).run(loop, plant, s.controller_parameters(), progress)
    except (FileNotFoundError, TimeoutError):
        raise
    except Exception as e:  # noqa: BLE001 - fmpy's and the master's errors, all of them the FMUs'
        raise SimulationError(str(e)) from e


# ArmPlant reports each constant its uncertainty perturbs (docs/model.md 5) as an output
# `<name>_actual`: the list is read from there, not restated.
ACTUAL = "_actual"


@functools.cache
def perturbed(plant_fmu: str = str(PLANT)) -> tuple[str, ...]:
    """The base names of the constants the plant's uncertainty perturbs (its `*_actual`
    outputs), in the plant's order; none for a plant without them."""
    outputs = (v.name.split("[")[0] for v in description(plant_fmu).modelVariables if v.causality == "output")
    return tuple(dict.fromkeys(n.removesuffix(ACTUAL) for n in outputs if n.endswith(ACTUAL)))


def nominal_constants(s: Scenario, plant_fmu: Path | None = None, controller_fmu: Path = CONTROLLER) -> dict:
    """The scenario's nominal plant constants by FMI name (the modelDescription's defaults unless
    the scenario sets them): the motor constants of the limits and the perturbed parameters. A
    plant without the motor constants (a foreign arm) is held against the controller's. A motor
    constant is an array of its three joints' values."""
    plant_fmu = plant_fmu or s.plant_spec.fmu
    starts = {name: float(text) for name, text in start_values(plant_fmu).items() if _is_number(text)}
    drawn = perturbed(str(plant_fmu))
    names = [*(n for n in starts if n.split("[")[0] in drawn)]
    out = {name: float(s.plant.get(name, starts[name])) for name in dict.fromkeys(names)}
    elements = {name: vec(name) for name in MOTOR_CONSTANTS}
    missing = [e for names in elements.values() for e in names if e not in s.plant and e not in starts]
    told = {**start_values(controller_fmu), **s.controller} if missing else {}
    # Each joint's motor (docs/interface.md: one value per joint), as a row against (n, 3) signals.
    for name, names in elements.items():
        out[name] = np.array([float(s.plant.get(e, starts[e] if e in starts else told[e])) for e in names])
    return out


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def over_joints(ufunc, per_joint: np.ndarray) -> np.ndarray:
    """`ufunc` (np.maximum, np.logical_or) over the joints, the columns of an (n, 3) array, at
    every point: the same values as per_joint.max(axis=1) (.any(axis=1)), whose reduction along
    a row of three costs a sweep's run several times more (235 against 21 µs at 3001 points)."""
    return functools.reduce(ufunc, per_joint.T)


def tracking_error(r: dict) -> np.ndarray:
    """max over the joints of |q − q_ref| at every communication point (q_meas on a plant that
    offers no q)."""
    return over_joints(np.maximum, np.abs(joint_matrix(r, angles(r)) - joint_matrix(r, "ctrl.q_ref")))


def estimation_error(r: dict) -> np.ndarray:
    """max over the six states of |x − x̂|."""
    q_err = np.abs(joint_matrix(r, angles(r)) - joint_matrix(r, "ctrl.q_hat"))
    qd_err = np.abs(joint_matrix(r, speeds(r)) - joint_matrix(r, "ctrl.qd_hat"))
    return over_joints(np.maximum, np.maximum(q_err, qd_err))


def settling_time(t: np.ndarray, err: np.ndarray, bound: float) -> float:
    """The first time after which err stays below bound (inf if it never does)."""
    above = np.nonzero(~(err < bound))[0]
    if len(above) == 0:
        return float(t[0])
    return float(t[above[-1] + 1]) if above[-1] + 1 < len(t) else math.inf


def set_point_settling_time(r: dict) -> float:
    """The time from which every joint stays within 1 % of its own step to the set point; a
    joint held where it starts is measured against the largest step (NaN if nothing moves)."""
    q, goal = joint_matrix(r, angles(r)), joint_matrix(r, "ctrl.q_ref")
    steps = np.abs(goal[0] - q[0])
    if steps.max() == 0:
        return float("nan")
    scale = np.where(steps > 0, steps, steps.max())
    return settling_time(r["time"], over_joints(np.maximum, np.abs(q - goal) / scale), 0.01)


def actuator_signals(s: Scenario, r: dict, motors: dict) -> dict[str, np.ndarray]:
    """Voltage, current and torque per joint. In motor mode what the plant applied; in torque
    mode what DC motors would need to deliver the torque (steady state: i = τ/(N K_m),
    V = R_a i + K_g N q̇), to hold against the motors' limits."""
    if s.mode == "motor":
        # A foreign plant need not report what it applied: then the command and its current.
        volts = joint_matrix(r, "V_applied" if "V_applied[1]" in r else "ctrl.V")
        current = joint_matrix(r, "i") if "i[1]" in r else np.full_like(volts, np.nan)
        tau = (
            joint_matrix(r, "tau_motor")
            if "tau_motor[1]" in r
            else motors["N_gear"] * motors["K_m"] * current
        )
        return {"V": volts, "i": current, "tau": tau}
    tau = joint_matrix(r, "tau_motor" if "tau_motor[1]" in r else "ctrl.tau")
    current = tau / (motors["N_gear"] * motors["K_m"])
    volts = motors["R_a"] * current + motors["K_g"] * motors["N_gear"] * joint_matrix(r, speeds(r))
    return {"V": volts, "i": current, "tau": tau}


@dataclass
class Merit:
    """The figures of merit of one run (NaN where a figure does not apply)."""

    max_tracking_error: float
    final_tracking_error: float
    rms_tracking_error: float
    late_tracking_error: float
    set_point_settling_time: float
    estimation_settling_time: float
    peak_V: float
    peak_i: float
    peak_tau: float
    electrical_energy: float
    saturated_fraction: float
    beyond_peak_fraction: float
    fallbacks: float
    max_riccati_residual: float
    energy_dissipated: float
    max_energy_rise: float
    finite: bool

    LABELS = {
        "max_tracking_error": ("max tracking error |q - q_ref|", "rad"),
        "final_tracking_error": ("final tracking error", "rad"),
        "rms_tracking_error": ("RMS tracking error over the run", "rad"),
        "late_tracking_error": ("max tracking error from late_from", "rad"),
        "set_point_settling_time": ("within 1 % of the set-point step from", "s"),
        "estimation_settling_time": ("estimation error below the bound from", "s"),
        "peak_V": ("peak |V|", "V"),
        "peak_i": ("peak |i|", "A"),
        "peak_tau": ("peak |tau|", "N.m"),
        "electrical_energy": ("electrical energy, integral of V.i", "J"),
        "saturated_fraction": ("time with a voltage at V_max", "fraction"),
        "beyond_peak_fraction": ("time with the command beyond the peak", "fraction"),
        "fallbacks": ("gain fallbacks", ""),
        "max_riccati_residual": ("max Riccati residual", ""),
        "energy_dissipated": ("energy dissipated", "J"),
        "max_energy_rise": ("largest energy rise over one step", "J"),
    }

    def rows(self) -> list[tuple[str, str]]:
        out = []
        for key, (label, unit) in self.LABELS.items():
            value = getattr(self, key)
            if isinstance(value, float) and math.isnan(value):
                continue
            text = (
                f"{value}"
                if isinstance(value, int)
                else f"{value:.3e}"
                if key.endswith("error")
                else f"{value:.4g}"
            )
            out.append((label, f"{text} {unit}".strip()))
        return out


def beyond_peak(s: Scenario, act: dict, motors: dict, saturated: np.ndarray) -> np.ndarray:
    """Per point and joint, whether the command is beyond what the actuator gives: in torque mode
    |τ| > tau_peak, in motor mode the voltage at ±V_max with |i| > i_peak."""
    if s.mode == "torque":
        return np.abs(act["tau"]) > motors["tau_peak"]
    return saturated & (np.abs(act["i"]) > motors["i_peak"])


# A loop whose tracking error passes this many times [merit] divergence is stopped there.
ABORT_FACTOR = 100
# The share of the run at its end over which the tracking error is held against divergence.
TAIL = 0.1


def abort_error(s: Scenario) -> float:
    """The tracking error at which a run is stopped: it has lost the arm, and the plant's adaptive
    integrator only slows down on an exploding trajectory."""
    return ABORT_FACTOR * s.divergence


def lost_the_arm(s: Scenario, r: dict, m: Merit, track: np.ndarray | None = None) -> str | None:
    """Why the closed loop lost the arm, or None when it did not (scenarios/README.md [merit]):
    non-finite angles; a run stopped at `abort_error`; a tracking error above [merit] divergence
    in the run's last tenth; the command beyond the actuator's peak (`beyond_peak`) for more than
    [merit] beyond_peak of the run. `run` fails on it and a sweep records the run as diverged.
    `track`: the tracking error at every point, where the caller has it."""
    track = tracking_error(r) if track is None else track
    if not m.finite or not np.all(np.isfinite(track)):
        return "non-finite angles"
    t_end = r["time"][-1]
    if t_end < s.stop_time * (1 - 1e-12):
        return f"tracking error {track[-1]:.3g} rad at t = {t_end:g} s: stopped"
    tail = track[int((1 - TAIL) * len(track)) :].max()
    if tail > s.divergence:
        return f"tracking error {tail:.3g} rad at the end"
    if m.beyond_peak_fraction > s.beyond_peak:
        what = "|tau| above tau_peak" if s.mode == "torque" else "V at V_max with |i| above i_peak"
        return (
            f"the command beyond the actuators' peak ({what}) for {100 * m.beyond_peak_fraction:.0f} % "
            f"of the run (peak |tau| {m.peak_tau:.3g} N.m, |i| {m.peak_i:.3g} A)"
        )
    return None


# What `run` tells a user whose loop lost the arm (`.format(scenario=path)`).
LOST_ADVICE = (
    "the controller's model likely does not describe this plant (its layout, its friction, its "
    "parameters): identify it (python -m armsim identify {scenario} --out FILE.toml, docs/model.md "
    "section 14) and run with --controller FILE.toml, or tell the controller more in [controller]; "
    'an arm of another layout or friction by its URDF ([controller] urdf = "arm.urdf")'
)


def rms(t: np.ndarray, err: np.ndarray) -> float:
    """The root mean square of err over the run, sqrt(∫ err² dt / T) by the trapezoidal rule
    (the communication points' mean where the run is one point)."""
    if len(t) < 2 or t[-1] == t[0]:
        return float(np.sqrt(np.mean(err**2)))
    return float(np.sqrt(np.trapezoid(err**2, t) / (t[-1] - t[0])))


def merit(s: Scenario, r: dict, motors: dict) -> Merit:
    """The run's figures of merit (scenarios/README.md [merit]): the tracking error over the
    joints' max (its max, final value, RMS over time and max from [merit] late_from, NaN for a
    run that ends before), the actuators' peaks and the electrical energy ∫ Σ_j V_j i_j dt (in
    torque mode of the steady-state motor equivalents of `actuator_signals`), the observer's
    settling, the gains' health."""
    t = r["time"]
    nan = float("nan")
    finite = bool(np.all(np.isfinite(joint_matrix(r, angles(r)))))
    closed = s.loop == "closed"
    if not closed:
        figures = {f.name: nan for f in fields(Merit) if f.name != "finite"}
        figures.update(
            energy_dissipated=float(r["energy"][0] - r["energy"][-1]) if "energy" in r else nan,
            max_energy_rise=float(np.diff(r["energy"]).max()) if "energy" in r else nan,
        )
        return Merit(**figures, finite=finite)
    act = actuator_signals(s, r, motors)
    track = tracking_error(r)
    if s.uses_observer:
        settle = settling_time(t, estimation_error(r), s.settle_bound)
    else:
        settle = nan
    saturated = np.abs(act["V"]) >= motors["V_max"] * (1 - 1e-12)
    beyond = beyond_peak(s, act, motors, saturated)
    return Merit(
        max_tracking_error=float(track.max()),
        final_tracking_error=float(track[-1]),
        rms_tracking_error=rms(t, track),
        late_tracking_error=float(late.max()) if (late := track[t >= s.late_from]).size else nan,
        set_point_settling_time=set_point_settling_time(r) if s.reference_kind == "fixed_point" else nan,
        estimation_settling_time=settle,
        peak_V=float(np.abs(act["V"]).max()),
        peak_i=float(np.abs(act["i"]).max()),
        peak_tau=float(np.abs(act["tau"]).max()),
        electrical_energy=float(np.trapezoid((act["V"] * act["i"]).sum(axis=1), t)),
        saturated_fraction=float(over_joints(np.logical_or, saturated).mean()) if s.mode == "motor" else nan,
        beyond_peak_fraction=float(over_joints(np.logical_or, beyond).mean()),
        fallbacks=float(r["ctrl.gain_fallbacks"][-1]),
        max_riccati_residual=float(r["ctrl.riccati_residual"].max()),
        energy_dissipated=nan,
        max_energy_rise=nan,
        finite=finite,
    )


def write_csv(r: dict, path: Path):
    names = list(r)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names)
        w.writerows(np.column_stack([r[n] for n in names]).tolist())


# --- plots ---


def _joints(ax, t, data, label, style="-", **kw):
    for k in range(3):
        ax.plot(t, data[:, k], style, color=f"C{k}", label=f"{label}{k + 1}" if label else None, **kw)


def _error(r: dict, actual: str, other: str) -> np.ndarray:
    """|actual − other| per joint, floored for a log axis."""
    return np.maximum(np.abs(joint_matrix(r, actual) - joint_matrix(r, other)), 1e-16)


def _panel(ax, name: str, s: Scenario, r: dict, constants: dict):
    t = r["time"]
    closed = s.loop == "closed"
    if name in ("angles", "speeds"):
        base, unit = ("q", "rad") if name == "angles" else ("qd", "rad/s")
        _joints(ax, t, joint_matrix(r, angles(r) if base == "q" else speeds(r)), "θ" if base == "q" else "θ'")
        if closed:
            _joints(ax, t, joint_matrix(r, f"ctrl.{base}_ref"), "", "--", lw=0.8)
            if s.uses_observer:
                _joints(ax, t, joint_matrix(r, f"ctrl.{base}_hat"), "", ":", lw=1.2)
        key = "reference dashed" + (", estimate dotted" if s.uses_observer else "") if closed else ""
        ax.set_title(f"Joint {name}" + (f" ({key})" if key else ""), fontsize=9)
        ax.set_ylabel(f"{base} [{unit}]")
    elif name == "accelerations":
        _joints(ax, t, np.gradient(joint_matrix(r, speeds(r)), t, axis=0), "θ''")
        ax.set_ylabel("qdd [rad/s2]")
        ax.set_title("Joint accelerations (differentiated from the recorded speeds)", fontsize=9)
    elif name == "tracking_error":
        _joints(ax, t, _error(r, angles(r), "ctrl.q_ref"), "joint ")
        ax.set_yscale("log")
        ax.set_ylabel("|q - q_ref| [rad]")
        ax.set_title("Tracking error per joint", fontsize=9)
    elif name == "estimation":
        _joints(ax, t, _error(r, angles(r), "ctrl.q_hat"), "θ")
        _joints(ax, t, _error(r, speeds(r), "ctrl.qd_hat"), "θ'", "--")
        ax.set_yscale("log")
        ax.axhline(s.settle_bound, color="r", lw=0.8)
        ax.set_ylabel("|x - x_hat|")
        ax.set_title("Estimation error (solid: angles, dashed: speeds; red: bound)", fontsize=9)
    elif name == "torque":
        _joints(ax, t, joint_matrix(r, "tau_motor"), "τ")
        ax.set_ylabel("tau [N.m]")
        ax.set_title("Joint torques", fontsize=9)
    elif name == "energy":
        ax.plot(t, r["energy"][0] - r["energy"], color="k")
        ax.set_ylabel("E(0) - E(t) [J]")
        ax.set_title("Energy dissipated", fontsize=9)
    elif name == "parameters":
        drawn = [name.removesuffix(f"{ACTUAL}[1]") for name in r if name.endswith(f"{ACTUAL}[1]")]
        chain = s.plant.get("structure") == 1
        if chain:  # a chain's link figures (docs/interface.md): its nominal mass only is at hand
            constants = {**constants, "m[1]": s.plant.get("link1_mass", constants.get("m[1]"))}
            drawn = [base for base in drawn if base not in ("l", "cm", "I")]
        for c, base in enumerate(drawn):
            ref = constants.get(f"{base}[1]", constants.get(base))
            ax.plot(t, r[f"{base}_actual[1]"] / ref, color=f"C{c}", lw=0.8, label=base)
        ax.set_ylabel("in use / nominal")
        ax.set_title("Parameters of link and motor 1 in use (the uncertainty's draw)", fontsize=9)
    elif name == "tip":
        ax.plot(t, r["tip_x"], label="x")
        ax.plot(t, r["tip_y"], label="y")
        if "tip_z" in r and np.any(r["tip_z"]):  # a spatial chain's
            ax.plot(t, r["tip_z"], label="z")
        ax.set_ylabel("tip [m]")
        ax.set_title("End-effector position", fontsize=9)
    ax.grid(True)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="best")


def plot(s: Scenario, r: dict, motors: dict, out: Path) -> list[Path]:
    """Writes <name>.png (the scenario's panels) and <name>-actuators.png (V, i, τ against the
    motors' limits)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    fig, axes = plt.subplots(
        len(s.panels), 1, sharex=True, figsize=(8, 2.3 * len(s.panels) + 0.6), squeeze=False
    )
    for ax, name in zip(axes[:, 0], s.panels, strict=True):
        _panel(ax, name, s, r, motors)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(s.title, fontsize=10)
    fig.tight_layout()
    paths.append(out / f"{s.name}.png")
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)
    if s.loop == "open":
        return paths

    act = actuator_signals(s, r, motors)
    needed = "" if s.mode == "motor" else " needed by the torque command (torque mode, steady-state motor)"
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 7.5))
    for ax, key, unit, limit in (
        (axes[0], "V", "V", motors["V_max"]),
        (axes[1], "i", "A", motors["i_peak"]),
        (axes[2], "tau", "N.m", motors["tau_peak"]),
    ):
        _joints(ax, r["time"], act[key], key)
        for value in np.unique(limit):  # one line where the joints' motors share the limit
            ax.axhline(value, color="r", lw=0.8)
            ax.axhline(-value, color="r", lw=0.8)
        ax.set_ylabel(f"{key} [{unit}]")
        ax.grid(True)
        ax.legend(fontsize=7, loc="best")
    axes[0].set_title(f"Motor voltage, current and torque{needed} (red: limits)", fontsize=9)
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    paths.append(out / f"{s.name}-actuators.png")
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)
    return paths


def run(
    s: Scenario,
    out: Path,
    progress: bool = True,
    backend: str = "auto",
    plant_fmu: Path | None = None,
    controller_fmu: Path = CONTROLLER,
):
    """Simulates, writes <out>/<name>.csv and the plots; returns (result, merit, written paths).
    `plant_fmu`: another file than the scenario's plant (the FMI 3.0 edition of ArmPlant)."""
    plant_fmu = plant_fmu or s.plant_spec.fmu
    files = loop_files(s, backend, plant_fmu, controller_fmu)
    limits = Limits(abort_error(s)) if s.loop == "closed" else Limits()
    r = simulate(s, progress=progress, limits=limits, files=files)
    motors = nominal_constants(s, plant_fmu, controller_fmu)
    m = merit(s, r, motors)
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / f"{s.name}.csv"
    write_csv(r, csv_path)
    return r, m, [csv_path, *plot(s, r, motors, out)]
