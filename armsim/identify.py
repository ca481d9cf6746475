"""Identification of the controller's nominal model from a plant (`python -m armsim identify`,
docs/model.md §14).

The scenario's plant is driven in closed loop by the scenario's controller (told only what the
scenario states, the link lengths at least) along an excitation it designs: per joint a sum of
four sinusoids about the start pose, faded in over the first second. The momentum form of the
arm's equations, integrated over short windows, is linear in the base parameters (docs/model.md
§14) and needs no differentiated speed: at the held commands the speeds have kinks, which a
trapezoid between the samples integrates exactly enough. A least-squares fit gives the base
parameters, a physical realization (m, cm, I per link with cm in (0, 1), I > 0) gives the
SdreController parameters, and a second run along another excitation checks the prediction.

In motor mode with the currents offered the motor constants are fitted too: the armature
circuit's equation gives L_a, R_a and K_g N, and K_m = K_g is assumed (an ideal DC motor in SI
units), which fixes the one scale the data leave open (the torque constant against the arm's
inertias and dissipation).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from armsim.cosim import angles, closed_loop, joint_matrix, speeds
from armsim.fmu import start_values, vec
from armsim.paths import CONTROLLER
from armsim.plant import resolve
from armsim.scenario import Scenario
from armsim.tables import toml_value

S = np.tril(np.ones((3, 3)))
# The base parameters of the fit (docs/model.md §14): h11, h22, h33, σ_k = γ_k/g (the first
# moments), μ_k; in motor mode the reflected rotor inertia N² J_m and friction N² b_v.
ARM_BASE = ("h11", "h22", "h33", "sigma1", "sigma2", "sigma3", "mu1", "mu2", "mu3")
# Per joint: joint 1's rotor acts on θ̇1 alone, as h11 and μ1 do, and merges into them.
ROTOR_BASE = ("N2_J_m2", "N2_J_m3", "N2_b_v2", "N2_b_v3")
# The unconstrained set, whose off-diagonal couplings h_ij determine l1 and l2 from the data.
FREE_BASE = ("h11", "h22", "h33", "h12", "h13", "h23", "gamma1", "gamma2", "gamma3", "mu1", "mu2", "mu3")
ELECTRICAL = ("L_a", "R_a", "K_g_N")
# Motor mode: K_m,k / K_g,k of motors 1 and 2 (motor 3's is 3 minus them: the mean is 1).
SCALES = ("c1", "c2")


# Each joint's excitation amplitude in all [rad] (identify's `amplitude` scales them).
AMPLITUDES = (0.8, 0.9, 1.0)
# The commands' peaks a lost excitation reports, by mode: (label, record name, unit).
PEAKS = {"torque": (("tau", "ctrl.tau", "N.m"),), "motor": (("V", "ctrl.V", "V"), ("i", "i", "A"))}


@dataclass(frozen=True)
class Excitation:
    """q_ref(t) = q_c + w(t) Σ_i A_ji sin(ω_ji t + ψ_ji) per joint j, w a quintic fade-in over
    `ramp` seconds; its speeds and accelerations in closed form."""

    centre: np.ndarray
    amplitude: np.ndarray  # (3, n)
    omega: np.ndarray  # (3, n) rad/s
    phase: np.ndarray  # (3, n)
    ramp: float = 1.0

    @staticmethod
    def design(centre, seed: int, amplitude=AMPLITUDES, base_hz=0.23, harmonics=(1, 2.3, 4.1, 6.7)):
        """Four incommensurate frequencies per joint, different for each joint (the columns of the
        regressor then decorrelate), amplitudes falling as 1/f^0.7 so that the accelerations stay
        moderate, phases drawn from `seed`."""
        rng = np.random.default_rng(seed)
        c = np.asarray(harmonics, float)
        omega = np.array([2 * math.pi * base_hz * (1 + 0.17 * j) * c for j in range(3)])
        shape = c**-0.7 / (c**-0.7).sum()
        amp = np.array([a * shape for a in amplitude])
        return Excitation(np.asarray(centre, float), amp, omega, rng.uniform(0, 2 * math.pi, omega.shape))

    def __call__(self, t: float) -> list[float]:
        u = min(max(t / self.ramp, 0.0), 1.0)
        w = u**3 * (10 - 15 * u + 6 * u**2)
        wd = 30 * u**2 * (1 - u) ** 2 / self.ramp if u < 1 else 0.0
        wdd = 60 * u * (1 - u) * (1 - 2 * u) / self.ramp**2 if u < 1 else 0.0
        arg = self.omega * t + self.phase
        e = (self.amplitude * np.sin(arg)).sum(axis=1)
        ed = (self.amplitude * self.omega * np.cos(arg)).sum(axis=1)
        edd = -(self.amplitude * self.omega**2 * np.sin(arg)).sum(axis=1)
        q = self.centre + w * e
        qd = wd * e + w * ed
        qdd = wdd * e + 2 * wd * ed + w * edd
        return [*q, *qd, *qdd]


@dataclass
class Fit:
    """A least-squares fit: the names, values, standard errors, the relative residual and the
    condition number of the column-scaled regressor."""

    names: tuple
    values: np.ndarray
    std: np.ndarray
    residual: float
    condition: float
    rows: int

    def value(self, name: str) -> float:
        return float(self.values[self.names.index(name)])


def least_squares(a: np.ndarray, b: np.ndarray, names: tuple) -> Fit:
    """min ||a x − b|| with the columns scaled to unit norm (the condition number is then that
    of the problem, not of the units); standard errors from σ² (AᵀA)⁻¹, σ² = ||r||²/(n − p)."""
    scale = np.linalg.norm(a, axis=0)
    scale[scale == 0] = 1.0
    scaled = a / scale
    x, *_ = np.linalg.lstsq(scaled, b, rcond=None)
    r = b - scaled @ x
    n, p = scaled.shape
    sigma2 = float(r @ r) / max(n - p, 1)
    cov = sigma2 * np.linalg.inv(scaled.T @ scaled)
    return Fit(
        names,
        x / scale,
        np.sqrt(np.diag(cov)) / scale,
        float(np.linalg.norm(r) / np.linalg.norm(b)),
        float(np.linalg.cond(scaled)),
        n,
    )


@dataclass
class Record:
    """What the fit reads from a run: the samples t_n, angles, speeds, and the joint torque or
    the motor's voltage and current held or measured at each point."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray | None = None  # the command held over [t_n, t_n+1] (torque mode)
    V: np.ndarray | None = None
    i: np.ndarray | None = None

    @property
    def h(self) -> float:
        return float(self.t[1] - self.t[0])


def _phi_columns(q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The momentum P and force F regressors in absolute angles (docs/model.md §14), shape
    (n, 3, 12) over FREE_BASE: P_k = Σ_j h_kj cos(φ_k − φ_j) φ̇_j,
    F_k = Σ_j h_kj sin(φ_k − φ_j) φ̇_k φ̇_j + γ_k sin φ_k + μ_k φ̇_k."""
    phi, phid = q @ S.T, qd @ S.T
    n = len(q)
    p = np.zeros((n, 3, 12))
    f = np.zeros((n, 3, 12))
    for k in range(3):
        p[:, k, k] = phid[:, k]  # h_kk
        f[:, k, 6 + k] = np.sin(phi[:, k])  # γ_k
        f[:, k, 9 + k] = phid[:, k]  # μ_k
    for col, (a, b) in zip((3, 4, 5), ((0, 1), (0, 2), (1, 2)), strict=True):  # h12, h13, h23
        c, s_ = np.cos(phi[:, a] - phi[:, b]), np.sin(phi[:, a] - phi[:, b])
        p[:, a, col] = c * phid[:, b]
        p[:, b, col] = c * phid[:, a]
        f[:, a, col] = s_ * phid[:, a] * phid[:, b]
        f[:, b, col] = -s_ * phid[:, a] * phid[:, b]
    return p, f


def _joint(x: np.ndarray) -> np.ndarray:
    """φ-space rows to joint rows: the joint equations are Sᵀ times the absolute-angle ones."""
    return np.einsum("jk,njc->nkc", S, x)


def cumulative_trapezoid(x: np.ndarray, h: float) -> np.ndarray:
    """C[n] = ∫_0^{t_n} by the trapezoid of the samples (C[0] = 0), along the first axis."""
    out = np.zeros_like(x)
    out[1:] = np.cumsum(0.5 * h * (x[1:] + x[:-1]), axis=0)
    return out


def cumulative_held(x: np.ndarray, h: float) -> np.ndarray:
    """C[n] = ∫_0^{t_n} of x held from each sample to the next: h Σ_{m<n} x_m."""
    out = np.zeros_like(x)
    out[1:] = h * np.cumsum(x[:-1], axis=0)
    return out


def windows(n_samples: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """The starts and ends of consecutive windows of `width` steps over the samples."""
    a = np.arange(0, n_samples - width, width)
    return a, a + width


def mechanical_system(rec: Record, width: int, rotors: bool, torque_constant=1.0, armature=None):
    """The rows A x = b over FREE_BASE (+ ROTOR_BASE) of the momentum form integrated over each
    window [t_a, t_b]: P(t_b) − P(t_a) + ∫ F dt = ∫ τ dt (three joint rows a window). τ is the held
    command in torque mode, N K_m,k ∫ i_k dt (`charge`, corrected with the motors' `armature`
    fits) in motor mode, `torque_constant` N K_m,k per joint."""
    p, f = _phi_columns(rec.q, rec.qd)
    p, f = _joint(p), _joint(f)
    if rotors:  # N² J_m,k θ̇_k in the momentum of joint k, N² b_v,k θ̇_k in its force (k = 2, 3)
        own = np.zeros((len(p), 3, 2))
        own[:, 1, 0], own[:, 2, 1] = rec.qd[:, 1], rec.qd[:, 2]
        zeros = np.zeros_like(own)
        p = np.concatenate([p, own, zeros], axis=2)
        f = np.concatenate([f, zeros, own], axis=2)
    return momentum_rows(rec, p, f, width, torque_constant, armature)


def momentum_rows(rec: Record, p: np.ndarray, f: np.ndarray, width: int, torque_constant, armature):
    """The momentum form over each window (docs/model.md §14) from the momentum and force
    regressors p, f at the samples (n, 3, columns): rows P(t_b) − P(t_a) + ∫ F dt, and the joint
    impulses ∫ τ dt (`mechanical_system` says how τ is had in each mode), joint by joint."""
    force = cumulative_trapezoid(f, rec.h)
    a, b = windows(len(rec.t), width)
    if rec.tau is not None:
        held = cumulative_held(rec.tau, rec.h)
        impulse = held[b] - held[a]
    else:
        impulse = torque_constant * charge(rec, a, b, armature)
    rows = p[b] - p[a] + force[b] - force[a]
    return rows.reshape(-1, rows.shape[2]), impulse.reshape(-1)


def constrained(a: np.ndarray, lengths: np.ndarray, g: float, rotors: bool) -> np.ndarray:
    """FREE_BASE's columns combined into ARM_BASE's (+ ROTOR_BASE) for stated lengths:
    h12 = l1 σ2, h13 = l1 σ3, h23 = l2 σ3 and γ_k = g σ_k (docs/model.md §14)."""
    col = {name: a[:, k] for k, name in enumerate(FREE_BASE)}
    out = [
        col["h11"],
        col["h22"],
        col["h33"],
        g * col["gamma1"],
        g * col["gamma2"] + lengths[0] * col["h12"],
        g * col["gamma3"] + lengths[0] * col["h13"] + lengths[1] * col["h23"],
        col["mu1"],
        col["mu2"],
        col["mu3"],
    ]
    extra = [a[:, 12 + k] for k in range(len(ROTOR_BASE))] if rotors else []
    return np.column_stack(out + extra)


def charge(rec: Record, a: np.ndarray, b: np.ndarray, armature: list[Fit] | None) -> np.ndarray:
    """∫_a^b i dt per window and motor: the trapezoid, corrected with the armatures' end
    slopes (docs/model.md §14) when their constants (a fit per motor) are known. Between two
    points the current is smooth and its slope jumps at each point with the held voltage; the
    trapezoid's error over a step, −h²/12 (i'(t_{n+1}⁻) − i'(t_n⁺)), with
    L i' = V_n − R i − K_g N θ̇, sums over a window to h²/(12 L) (R (i_b − i_a) + K_g N (θ̇_b − θ̇_a)):
    the fast armature transient (L/R = 0.74 ms by default) would otherwise cost percents of L_a
    at 0.2–0.5 ms."""
    q = cumulative_trapezoid(rec.i, rec.h)
    out = q[b] - q[a]
    if armature is not None:
        inductance, resistance, k_n = (np.array([fit.value(n) for fit in armature]) for n in ELECTRICAL)
        slope = resistance * (rec.i[b] - rec.i[a]) + k_n * (rec.qd[b] - rec.qd[a])
        out = out + rec.h**2 / (12 * inductance) * slope
    return out


def electrical_system(rec: Record, width: int, motor: int, armature: list[Fit] | None = None):
    """Rows over ELECTRICAL of motor `motor`'s armature circuit integrated over each window:
    L_a (i_b − i_a) + R_a ∫ i dt + K_g N (θ_b − θ_a) = ∫ V dt, V held; ∫ i dt corrected with the
    constants of `armature` (the previous fits) where given."""
    a, b = windows(len(rec.t), width)
    volt_seconds = cumulative_held(rec.V, rec.h)
    k = motor
    rows = np.column_stack(
        [rec.i[b, k] - rec.i[a, k], charge(rec, a, b, armature)[:, k], rec.q[b, k] - rec.q[a, k]]
    )
    return rows, volt_seconds[b, k] - volt_seconds[a, k]


def fit_armatures(rec: Record, width: int, iterations: int = 4) -> list[Fit]:
    """Each motor's armature constants: the trapezoid's fit, then refits with the end-slope
    correction of `charge` made from the previous fits (a fixed point; the correction is a few
    percent)."""
    fits = None
    for _ in range(iterations):
        fits = [least_squares(*electrical_system(rec, width, k, fits), ELECTRICAL) for k in range(3)]
    return fits


def armature_constants(rec: Record, width: int, gear: np.ndarray) -> tuple[list[Fit], np.ndarray]:
    """Each motor's armature fit (`fit_armatures`) and its K_g from the fitted K_g N."""
    electrical = fit_armatures(rec, width)
    return electrical, np.array([fit.value("K_g_N") for fit in electrical]) / gear


def motor_constants(electrical: list[Fit], k_g: np.ndarray, scales: np.ndarray) -> dict[str, list[float]]:
    """The identified L_a, R_a, K_g and K_m of each motor (K_m = its ratio times K_g)."""
    per_motor = {name: np.array([fit.value(name) for fit in electrical]) for name in ELECTRICAL}
    per_motor["K_g"], per_motor["K_m"] = k_g, scales * k_g
    return {name: [float(x) for x in per_motor[name]] for name in ("L_a", "R_a", "K_g", "K_m")}


def scales_note(scales: np.ndarray) -> str:
    return (
        "the motors' mean K_m / K_g = 1 is assumed (an ideal DC motor, SI units): currents, voltages "
        "and angles fix each motor's ratio to the mean "
        f"({', '.join(f'{c:.5f}' for c in scales)}) but not the mean's against the arm's inertias"
    )


def _joint_rows(b: np.ndarray, k: int) -> np.ndarray:
    """b on joint k's rows only (the rows go window by window, joints 1, 2, 3)."""
    out = np.zeros_like(b)
    out[k::3] = b[k::3]
    return out


def with_scales(a: np.ndarray, b: np.ndarray, motor: bool):
    """Motor mode: the joint torques are c_k N K_g,k ∫ i_k dt with unknown c_k = K_m,k / K_g,k;
    with their mean fixed at 1 (c3 = 3 − c1 − c2) the rows stay linear:
    A β − c1 (B1 − B3) − c2 (B2 − B3) = 3 B3, B_k the right-hand side on joint k's rows."""
    if not motor:
        return a, b
    b1, b2, b3 = (_joint_rows(b, k) for k in range(3))
    return np.column_stack([a, -(b1 - b3), -(b2 - b3)]), 3 * b3


def torque_scales(fit: Fit) -> np.ndarray:
    c1, c2 = fit.value("c1"), fit.value("c2")
    return np.array([c1, c2, 3 - c1 - c2])


def scaled(b: np.ndarray, scales: np.ndarray) -> np.ndarray:
    """The right-hand side with joint k's rows times scales[k]."""
    return sum(scales[k] * _joint_rows(b, k) for k in range(3))


class IdentificationError(ValueError):
    """The plant or the data cannot give the model; the message says what to change."""


class LostExcitation(IdentificationError):
    """The controller lost the arm during an excitation run: the run left its design range and
    was stopped there; the message gives the figures and what to try."""


class Misfit(IdentificationError):
    """The plant does not fit the controller's model: `identification` is the fit (its report is
    the evidence), `evidence` the findings, `writable` whether a table could be written anyway
    (a physical realization exists)."""

    def __init__(self, identification: Identification, evidence: list[str]):
        super().__init__(MISFIT + ": " + "; ".join(evidence))
        self.identification, self.evidence = identification, evidence

    @property
    def writable(self) -> bool:
        return self.identification.parameters is not None


# The verdict on a fit (docs/model.md §14). A relative residual, of the fit or of the validation
# run, above this is a misfit: arms of the controller's structure fit to 3e-7–2e-6 without
# noise (the trapezoid's error at the identification step), and measurement noise adds about
# 70 σ_q/rad to the fit's residual and 130 σ_q/rad to the validation's (6.9e-3 and 1.3e-2 at
# σ_q = 1e-4 rad, with σ_qd = 10 σ_q rad/s): 5e-2 passes encoders of up to about 4e-4 rad of
# noise (a 12-bit encoder's quantization), while joint-rate friction gives 3e-1 (tests/
# test_misfit.py; the spatial arm tried there loses its excitation before any fit).
MAX_RESIDUAL = 5e-2
# Lengths the data give more than this far from the stated ones (relative) are evidence too.
LENGTH_TOLERANCE = 0.05
MISFIT = "the plant does not fit the controller's model: a rigid arm of this structure with viscous friction"
# The likely causes of a misfit, the likeliest first.
CAUSES = (
    "the arm's layout: joint axes that are not all parallel and horizontal (a spatial arm, a base "
    "yaw), which the controller's planar model (docs/model.md section 1) cannot describe: give the "
    'controller its URDF instead ([controller] urdf = "arm.urdf", docs/model.md section 2.1)',
    "the friction's form: viscous friction on the joint rates rather than on the absolute link "
    "speeds (the model's Rayleigh function), or Coulomb friction",
    "flexibility or backlash in the joints, gears or links",
    "wrong stated lengths ([controller] l)",
)
# The excitation's design range: a joint farther from the start than this many times its
# amplitude stops the run (the controller lost the arm).
EXCURSION_FACTOR = 2.0


def _numbers(values) -> str:
    """A vector as plain numbers: [0.157, 0.157, 0.157]."""
    return "[" + ", ".join(f"{float(v):.6g}" for v in values) + "]"


def realize(base: dict, lengths: np.ndarray) -> dict[str, list[float]]:
    """Masses, centres of mass and centroidal inertias that give the base parameters exactly for
    the stated lengths (docs/model.md §14): the dynamics fix only h_kk, σ_k, so one mass per link
    is free. m3 is chosen on a grid to leave the widest margins to every bound (0 < cm < 1,
    I > 0, on each link), then m2 at the centre of its interval, then m1 at twice its bound."""
    s3, j3 = base["sigma3"], base["h33"]

    def link(s_k, j_k, l_k):
        """The lowest mass that keeps link k physical (cm < 1 and I > 0), or None."""
        if s_k <= 0 or j_k <= 0:
            return None
        return max(s_k / l_k, s_k**2 / j_k)

    def realization(m3):
        s2, j2 = base["sigma2"] - lengths[1] * m3, base["h22"] - lengths[1] ** 2 * m3
        low2 = link(s2, j2, lengths[1])
        high = min(base["sigma1"] / lengths[0], base["h11"] / lengths[0] ** 2) - m3  # m2 + m3 below it
        if low2 is None or low2 >= high:
            return None
        m2 = math.sqrt(low2 * high)
        s1, j1 = base["sigma1"] - lengths[0] * (m2 + m3), base["h11"] - lengths[0] ** 2 * (m2 + m3)
        low1 = link(s1, j1, lengths[0])
        if low1 is None:
            return None
        m1 = 2 * low1
        margin = min(math.log(m3 / low3), math.log(m2 / low2), math.log(high / m2))
        return margin, [(m1, s1, j1), (m2, s2, j2), (m3, s3, j3)]

    low3 = link(s3, j3, lengths[2])
    high3 = min(base["sigma2"] / lengths[1], base["h22"] / lengths[1] ** 2)
    if low3 is None or low3 >= high3:
        raise IdentificationError(
            "the base parameters have no physical realization with the stated lengths "
            f"l = {_numbers(lengths)} m (link 3: first moment {s3:.4g} kg.m, inertia about its joint "
            f"{j3:.4g} kg.m2): no rigid arm of this structure gives them"
        )
    best = None
    for m3 in np.geomspace(low3 * (1 + 1e-9), high3 * (1 - 1e-9), 400):
        candidate = realization(float(m3))
        if candidate is not None and (best is None or candidate[0] > best[0]):
            best = candidate
    if best is None:
        raise IdentificationError(
            "the base parameters have no physical realization with the stated lengths "
            f"l = {_numbers(lengths)} m (links 1 and 2 leave link 3 no mass within its bounds): "
            "no rigid arm of this structure gives them"
        )
    links = best[1]
    return {
        "m": [float(m) for m, _, _ in links],
        "cm": [float(s / (m * lk)) for (m, s, _), lk in zip(links, lengths, strict=True)],
        "I": [float(j - s**2 / m) for m, s, j in links],
    }


SIGNALS = ("state", "measured")


def stated(s: Scenario, name: str, n: int | None = None, controller_fmu: Path = CONTROLLER):
    """The controller's parameter as the scenario states it, else SdreController's default."""
    defaults = start_values(controller_fmu)
    if n is None:
        return float(s.controller.get(name, defaults[name]))
    return np.array([float(s.controller.get(e, defaults[e])) for e in vec(name, n)])


def design_bounds(s: Scenario, excitation: Excitation, controller_fmu: Path = CONTROLLER) -> dict:
    """The excitation run's design range, as closed_loop's `bounds`: each joint within
    EXCURSION_FACTOR times its amplitude of the start, and the command within the actuator's
    stated peak (torque mode: |τ| ≤ tau_peak; motor mode: |i| ≤ i_peak, the voltage being
    saturated at V_max by the controller itself)."""
    reach = EXCURSION_FACTOR * excitation.amplitude.sum(axis=1)
    bounds = {
        f"q_meas[{k + 1}]": (c - d, c + d)
        for k, (c, d) in enumerate(zip(excitation.centre, reach, strict=True))
    }
    name, limit = ("ctrl.tau", "tau_peak") if s.mode == "torque" else ("i", "i_peak")
    peak = stated(s, limit, 3, controller_fmu)
    bounds.update({f"{name}[{k + 1}]": (-p, p) for k, p in enumerate(peak)})
    return bounds


def lost_excitation(
    s: Scenario, r: dict, excitation: Excitation, bounds: dict, duration: float, label: str
) -> str:
    """The message of a run stopped outside its design range: where, the peaks, what to try."""
    found = []
    for name, (low, high) in bounds.items():
        value, k = r[name][-1], name[-2]
        if low <= value <= high:
            continue
        if name.startswith("q_meas"):
            found.append(
                f"joint {k} was {abs(value - (low + high) / 2):.3g} rad from the start (its design range "
                f"{(high - low) / 2:.3g} rad, {EXCURSION_FACTOR:g}x its amplitude)"
            )
        else:
            what, limit, unit = ("|tau|", "tau_peak", "N.m") if s.mode == "torque" else ("|i|", "i_peak", "A")
            beyond = f"beyond the stated {limit} = {high:.3g} {unit}"
            found.append(f"{what} of joint {k} was {abs(value):.3g} {unit}, {beyond}")
    excursion = np.abs(joint_matrix(r, "q_meas") - excitation.centre).max()
    peaks = [f"|q - start| {excursion:.3g} rad"]
    peaks += [
        f"|{n}| {np.abs(joint_matrix(r, key)).max():.3g} {u}"
        for n, key, u in PEAKS[s.mode]
        if f"{key}[1]" in r
    ]
    # identify's --amplitude: each joint's amplitudes sum to its AMPLITUDES entry times it.
    amplitude = float(excitation.amplitude.sum(axis=1).max() / max(AMPLITUDES))
    if s.controller.get("structure") == 1:  # a chain: its parameters are its URDF's
        told = "a chain (structure = 1)"
        more = "truer masses, centres of mass and inertias in its URDF ([controller] urdf)"
    else:
        told = ", ".join(sorted({k.split("[")[0] for k in s.controller})) or "nothing"
        more = "[controller] m, cm, I, mu, or its URDF for another layout"
    return (
        f"the controller lost the arm during the excitation ({label} run): stopped at "
        f"t = {r['time'][-1]:.4g} s of {duration:g} s, where "
        + " and ".join(found or ["an angle or a command was not finite"])
        + f"; peaks until then: {', '.join(peaks)}. The controller is told {told}: try a smaller "
        f"--amplitude (now {amplitude:g}), or tell it more of the arm ({more}; tau_peak or i_peak if "
        "the actuators allow more)"
    )


def experiment(
    s: Scenario,
    excitation: Excitation,
    duration: float,
    step: float,
    signals: str,
    progress: bool,
    controller_fmu: Path = CONTROLLER,
    label: str = "fit",
):
    """Runs the scenario's plant along the excitation, tracked by the scenario's controller, and
    returns what the fit reads; a run that leaves its design range (`design_bounds`) is stopped
    there and raises LostExcitation."""
    spec = s.plant_spec
    controller = {**s.controller, "reference_mode": 1}
    bounds = design_bounds(s, excitation, controller_fmu)
    r = closed_loop(
        s.plant,
        controller,
        mode=s.mode,
        step=step,
        stop_time=duration,
        plant_fmu=spec.fmu,
        plant_names=spec.names,
        plant_interface=spec.interface,
        plant_rel_tol=spec.rel_tol,
        reference_in=excitation,
        bounds=bounds,
        progress=progress,
        controller_fmu=controller_fmu,
    )
    if r["time"][-1] < duration * (1 - 1e-12):
        raise LostExcitation(lost_excitation(s, r, excitation, bounds, duration, label))
    q_name, qd_name = (angles(r), speeds(r)) if signals == "state" else ("q_meas", "qd_meas")
    rec = Record(r["time"], joint_matrix(r, q_name), joint_matrix(r, qd_name))
    if s.mode == "torque":
        return replace(rec, tau=joint_matrix(r, "ctrl.tau"))
    volts = joint_matrix(r, "V_applied" if "V_applied[1]" in r else "ctrl.V")
    return replace(rec, V=volts, i=joint_matrix(r, "i"))


def require_currents(s: Scenario):
    """Motor mode needs the plant's armature currents: refused before any run without them."""
    if s.mode == "motor" and "i[1]" not in resolve(s.plant_spec, s.mode):
        raise IdentificationError(
            f"{s.plant_spec.fmu.name} offers no armature currents (map them: [plant.names] i = [...]): in "
            "motor mode without currents the motor constants K_m, K_g, R_a, L_a cannot be identified, "
            "nor the arm's parameters apart from them (they enter only as N K_m / R_a); identify in "
            "torque mode instead if the plant has one"
        )


def excitation_runs(s: Scenario, o: Options) -> tuple[list[float], tuple[Record, Record]]:
    """The start pose and the two runs every identification reads: the fit run along one
    excitation (`seed`) and the validation run along another, slower one (`seed` + 1)."""
    if s.loop != "closed":
        raise IdentificationError(f"{s.name}: identification drives the plant in closed loop")
    if o.signals not in SIGNALS:
        raise IdentificationError(f"signals = {o.signals!r}: choose one of {', '.join(SIGNALS)}")
    require_currents(s)
    centre = [s.reference.get(f"q_start[{k}]", 0.0) for k in (1, 2, 3)]
    runs = []
    for n, (label, length, base_hz) in enumerate(
        (("fit", o.duration, 0.23), ("validation", o.validation, 0.19))
    ):
        if o.progress:
            print(f"  {label} run: {length:g} s at {o.step:g} s", file=sys.stderr)
        amplitudes = tuple(o.amplitude * a for a in AMPLITUDES)
        excitation = Excitation.design(centre, o.seed + n, amplitude=amplitudes, base_hz=base_hz)
        runs.append(experiment(s, excitation, length, o.step, o.signals, o.progress, o.controller_fmu, label))
    return centre, (runs[0], runs[1])


def excitation_line(excursion: list[float], peaks: dict) -> str:
    """The report's first line: the fit run's excursion and peak commands."""
    return (
        "  excitation: joints within "
        + ", ".join(f"{x:.3g}" for x in excursion)
        + " rad of the start; peak "
        + ", ".join(f"|{name}| {value:.3g} {unit}" for name, (value, unit) in peaks.items())
    )


def excitation_peaks(run: Record, centre) -> tuple[list[float], dict]:
    """The fit run's largest |q − start| per joint and its largest |τ|, |V|, |i| (what the mode
    offers), for the report."""
    excursion = [float(x) for x in np.abs(run.q - np.asarray(centre)).max(axis=0)]
    signals_used = {"tau": (run.tau, "N.m"), "V": (run.V, "V"), "i": (run.i, "A")}
    peaks = {k: (float(np.abs(v).max()), unit) for k, (v, unit) in signals_used.items() if v is not None}
    return excursion, peaks


@dataclass
class Identification:
    """The identified SdreController parameters and how well the data determine them."""

    parameters: dict | None  # SdreController parameters by FMI array name (None: no realization)
    mechanical: Fit
    free: Fit
    electrical: list[Fit] | None  # one per motor
    validation_residual: float
    fitted_lengths: dict  # l1, l2 from the unconstrained fit
    stated_lengths: list
    notes: list = field(default_factory=list)
    excursion: list = field(default_factory=list)  # the fit run's largest |q − start| per joint [rad]
    peaks: dict = field(default_factory=dict)  # its largest |τ|, |V|, |i| (what the mode offers)
    misfit: list = field(default_factory=list)  # the evidence that the plant does not fit (`verdict`)

    def report(self) -> list[str]:
        lines = [excitation_line(self.excursion, self.peaks)]
        armatures = [(f"armature {k}", fit) for k, fit in enumerate(self.electrical or [], start=1)]
        fits = [("arm", self.mechanical), *armatures]
        for label, fit in fits:
            lines.append(
                f"  {label} fit: {fit.rows} equations, relative residual {fit.residual:.2e}, "
                f"condition number {fit.condition:.3g}"
            )
            for name, value, std in zip(fit.names, fit.values, fit.std, strict=True):
                relative = abs(std / value) if value else math.inf
                lines.append(f"    {name:<8} {value: .6e}  ± {std:.1e} ({relative:.1e} relative)")
        lines.append(
            "  validation run (another excitation): relative prediction residual "
            f"{self.validation_residual:.2e}"
        )
        for k in (1, 2):
            fitted, std = self.fitted_lengths[f"l{k}"]
            lines.append(
                f"  l{k}: stated {self.stated_lengths[k - 1]:.6g} m, the data say {fitted:.6g} m ± {std:.1e}"
            )
        lines.append("  l3 is not in the dynamics: as stated")
        lines.extend(f"  note: {n}" for n in self.notes)
        return lines

    def misfit_report(self, evidence: list[str]) -> list[str]:
        return misfit_report(evidence, self.stated_lengths)

    def table(self, source: str) -> str:
        return toml_table(self, source)


def _ratio_std(num: float, num_std: float, den: float, den_std: float) -> float:
    """First-order standard error of num/den (independent errors)."""
    return abs(num / den) * math.hypot(num_std / num, den_std / den)


@dataclass(frozen=True)
class Options:
    """How an identification runs (`identify`, and a chain's `identify_chain`): the runs' step
    [s], the fit run's and the validation run's lengths [s], the windows' width [steps], the
    excitation's seed, which signals are fitted (SIGNALS), progress lines, the excitation's
    `amplitude` (a scale on AMPLITUDES, for an arm whose joints or motors allow less), the
    controller FMU, the verdict's `max_residual`, and `accept_misfit` (write a misfit's table)."""

    step: float = 2e-4
    duration: float = 12.0
    validation: float = 6.0
    window: int = 25
    seed: int = 1
    signals: str = "state"
    progress: bool = False
    amplitude: float = 1.0
    controller_fmu: Path = CONTROLLER
    max_residual: float = MAX_RESIDUAL
    accept_misfit: bool = False


def identify(s: Scenario, **options) -> Identification:
    """Identifies the controller's nominal model from the scenario's plant (module docstring),
    `options` those of Options. A plant that does not fit (`verdict`: a residual above
    `max_residual`, a non-physical base parameter) raises Misfit, which carries the
    identification and its evidence, unless `accept_misfit` (then `misfit` lists the evidence);
    a run that leaves its design range raises LostExcitation."""
    o = Options(**options)
    window, controller_fmu = o.window, o.controller_fmu
    if s.controller.get("structure") == 1:
        raise IdentificationError(
            "the controller is told a chain (structure = 1): its model is identified by "
            "armsim.chain_identify.identify_chain (python -m armsim identify chooses it)"
        )
    motor = s.mode == "motor"
    centre, (fit_run, check_run) = excitation_runs(s, o)
    lengths, g, gear = (
        stated(s, "l", 3, controller_fmu),
        stated(s, "g", controller_fmu=controller_fmu),
        stated(s, "N_gear", 3, controller_fmu),
    )
    notes = []
    electrical, torque_constant, scale_names = None, 1.0, ()
    if motor:
        electrical, k_g = armature_constants(fit_run, window, gear)
        torque_constant, scale_names = gear * k_g, SCALES
    base_names = ARM_BASE + (ROTOR_BASE if motor else ()) + scale_names
    a, b = mechanical_system(fit_run, window, motor, torque_constant, electrical)
    a_arm = constrained(a, lengths, g, motor)
    mechanical = least_squares(*with_scales(a_arm, b, motor), base_names)
    scales = torque_scales(mechanical) if motor else np.ones(3)
    arm_values = mechanical.values[: len(base_names) - len(scale_names)]

    def residual(rows: np.ndarray, impulses: np.ndarray) -> float:
        """|A β − b| / |b| against the joint impulses (scaled by the motors' ratios)."""
        impulses = scaled(impulses, scales)
        return float(np.linalg.norm(rows @ arm_values - impulses) / np.linalg.norm(impulses))

    if motor:  # as in torque mode, not against the scale fit's right-hand side 3 B3
        mechanical.residual = residual(a_arm, b)
    # The unconstrained fit, for the lengths the data determine: h13 = l1 σ3, h23 = l2 σ3.
    free = least_squares(a, scaled(b, scales), FREE_BASE + (ROTOR_BASE if motor else ()))
    sigma3, sigma3_std = free.value("gamma3") / g, free.std[FREE_BASE.index("gamma3")] / g
    fitted = {}
    for k, coupling in ((1, "h13"), (2, "h23")):
        h_value, h_std = free.value(coupling), free.std[FREE_BASE.index(coupling)]
        fitted[f"l{k}"] = (h_value / sigma3, _ratio_std(h_value, h_std, sigma3, sigma3_std))
    a_v, b_v = mechanical_system(check_run, window, motor, torque_constant, electrical)
    validation_residual = residual(constrained(a_v, lengths, g, motor), b_v)
    base = {name: mechanical.value(name) for name in ARM_BASE + (ROTOR_BASE if motor else ())}
    motors, evidence, rotors_physical = {}, [], True
    if motor:
        notes.append(scales_note(scales))
        # Each motor's own constants (the controller's model has one motor per joint). Joints 2
        # and 3's rotors are separate base parameters; joint 1's, merged into h11 and μ1, is
        # taken to be theirs on average (the data cannot tell it from link 1's inertia).
        j_m = np.array([base[f"N2_J_m{k}"] for k in (2, 3)]) / gear[1:] ** 2
        b_v = np.array([base[f"N2_b_v{k}"] for k in (2, 3)]) / gear[1:] ** 2
        j_m, b_v = np.concatenate([[j_m.mean()], j_m]), np.maximum(0.0, np.concatenate([[b_v.mean()], b_v]))
        rotors_physical = bool(j_m.min() > 0)
        if not rotors_physical:
            least = (gear**2 * j_m).min()
            evidence.append(f"a rotor's fitted inertia N² J_m = {least:.3g} kg.m2 is not positive")
        base.update(h11=base["h11"] - gear[0] ** 2 * j_m[0], mu1=base["mu1"] - gear[0] ** 2 * b_v[0])
        notes.append(
            "joint 1's rotor (J_m[1], b_v[1]) is merged with link 1 in the data: it is taken as the mean of "
            "joints 2 and 3's"
        )
        motors = motor_constants(electrical, k_g, scales)
        motors.update(J_m=[float(x) for x in j_m], b_v=[float(x) for x in b_v])
    evidence += verdict(mechanical, validation_residual, base, fitted, lengths, o.max_residual)
    try:
        parameters = realize(base, lengths) if rotors_physical else None
    except IdentificationError as e:
        parameters = None
        evidence.append(str(e))
    if parameters is not None:
        mu = [base[f"mu{k}"] for k in (1, 2, 3)]
        if min(mu) < 0:
            notes.append(f"a fitted dissipation is negative ({min(mu):.2e}): set to 0")
        parameters["mu"] = [max(0.0, float(m)) for m in mu]
        parameters["l"] = [float(x) for x in lengths]
        parameters.update(motors)
    excursion, peaks = excitation_peaks(fit_run, centre)
    result = Identification(
        parameters,
        mechanical,
        free,
        electrical,
        validation_residual,
        fitted,
        [float(x) for x in lengths],
        notes,
        excursion,
        peaks,
        evidence,
    )
    if evidence and (not o.accept_misfit or parameters is None):
        raise Misfit(result, evidence)
    return result


def verdict(
    mechanical: Fit, validation_residual: float, base: dict, fitted: dict, lengths, max_residual
) -> list:
    """The evidence that the plant does not fit the controller's model (docs/model.md §14): the
    fit's or the validation's residual above `max_residual`, a first moment or an inertia about
    a joint that no rigid link has, the lengths the data give far from the stated ones."""
    out = residual_evidence(mechanical.residual, validation_residual, max_residual)
    for k in (1, 2, 3):
        if base[f"sigma{k}"] <= 0:
            out.append(f"link {k}'s first moment sigma{k} = {base[f'sigma{k}']:.4g} kg.m is not positive")
        if base[f"h{k}{k}"] <= 0:
            out.append(
                f"the inertia about joint {k}, h{k}{k} = {base[f'h{k}{k}']:.4g} kg.m2, is not positive"
            )
    for k in (1, 2):
        value, std = fitted[f"l{k}"]
        if not abs(value / lengths[k - 1] - 1) <= LENGTH_TOLERANCE:
            out.append(
                f"the data give l{k} = {value:.4g} m ± {std:.1e}, the stated length is {lengths[k - 1]:.4g} m"
            )
    return out


def residual_evidence(fit_residual: float, validation_residual: float, max_residual: float) -> list[str]:
    """The residuals' part of the verdict: the fit's or the validation's above `max_residual`."""
    out = []
    for label, value in (("the fit's", fit_residual), ("the validation run's", validation_residual)):
        if not value <= max_residual:
            out.append(
                f"{label} relative residual {value:.2e} is above {max_residual:.0e}, more than measurement "
                "noise and the integration step explain"
            )
    return out


def misfit_report(evidence: list[str], stated_lengths) -> list[str]:
    """What the user is told of a misfit: the finding, the evidence, the likely causes in order."""
    lines = [f"  {MISFIT}:"]
    lines += [f"    - {e}" for e in evidence]
    lines.append("  likely causes, the likeliest first:")
    causes = [*CAUSES[:-1], f"{CAUSES[-1]}: l = {_numbers(stated_lengths)} m as stated"]
    lines += [f"    {n}. {cause}" for n, cause in enumerate(causes, start=1)]
    return lines


def toml_table(result, source: str, model: str = "", as_stated: str = "l as stated") -> str:
    """The [controller] table of SdreController parameters (FMI names) of an identification
    (planar, or a chain's: `model` and `as_stated` say which), for --controller."""

    lines = [
        f"# SdreController's nominal model {model}identified from {source} (python -m armsim identify).",
        f"# Merged into a scenario's [controller] by `armsim run --controller THIS_FILE`; {as_stated}.",
        f"# Fit: relative residual {result.mechanical.residual:.2e}, "
        f"validation {result.validation_residual:.2e}.",
    ]
    if result.misfit:
        lines.append(f"# WRITTEN DESPITE A MISFIT (--accept-misfit): {MISFIT}:")
        lines += [f"#   - {e}" for e in result.misfit]
    lines.append("[controller]")
    lines += [f"{name} = {toml_value(value)}" for name, value in result.parameters.items()]
    return "\n".join(lines) + "\n"
