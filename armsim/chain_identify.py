"""Identification of a chain's nominal model (`python -m armsim identify` on a controller told a
chain, structure = 1; docs/model.md §14.2).

The runs are the planar identification's (armsim.identify: the same excitations, closed loop,
design range and verdict). What differs is the model: the URDF's kinematics are kept as stated,
and each link's ten standard inertial parameters π, the symmetric damping matrix D and, in motor
mode, each rotor's reflected inertia N² J_m enter the momentum form linearly:
Δ(P(q, q̇) π) + ∫ F(q, q̇) π dt + D Δq = ∫ τ dt, with the regressors P, F of arm-model
(`ChainModel::momentum_regressor`, through the arm-regressor binary). The base parameters, the
combinations that any motion determines, come from a QR with column pivoting of the regressors at
random states (Gautier's method); a least-squares fit gives them, and a physically consistent
model (each link's pseudo-inertia positive definite, Rucker and Wensing's log-Cholesky
parameters) that reproduces them is chosen nearest to what the controller was told.
"""

from __future__ import annotations

import json
import math
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from armsim import identify as planar
from armsim.identify import Fit, IdentificationError, Misfit, Record, least_squares
from armsim.paths import CONTROLLER, REGRESSOR
from armsim.scenario import Scenario

# Each link's standard parameters, in arm-model's (and Pinocchio's) order: mass, first moment,
# inertia tensor about the link frame's origin.
STANDARD = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
# The six of a symmetric 3x3 matrix in the FMUs' order ([xx, xy, xz, yy, yz, zz], `damping`).
SIX = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
# The tensor's six among the standard parameters (Pinocchio's order: xx, xy, yy, xz, yz, zz).
STANDARD_TENSOR = ((0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2))
DAMPING = tuple(f"D{r + 1}{c + 1}" for r, c in SIX)
ARMATURE = ("N2_J_m1", "N2_J_m2", "N2_J_m3")
# The random states of the base parameters' QR, and the relative size of a pivot below which a
# column is a combination of the others (rounding leaves 1e-15; a real one is above 1e-6).
BASE_STATES = 120
RANK_TOLERANCE = 1e-10
# The pull of the told model on the realization, against the base parameters' relative
# prediction error: it only chooses among the models that give the same base parameters.
PRIOR_WEIGHT = 1e-6
# A realization that changes the prediction by more than this relative (or than the fit's own
# residual, with noisy data) has not reproduced the fit: no rigid links give its base parameters.
REALIZATION_TOLERANCE = 1e-3
REALIZATION_EVALUATIONS = 2000
CAUSES = (
    "the stated kinematics: joint placements or axes of the controller's URDF other than the arm's "
    "(identification keeps them as stated)",
    "the friction's form: Coulomb friction or any friction that is not viscous",
    "flexibility or backlash in the joints, gears or links",
    "more moving joints than three, or a base that moves",
)


def column_names(motor: bool) -> tuple[str, ...]:
    links = tuple(f"{p}{k}" for k in (1, 2, 3) for p in STANDARD)
    return links + DAMPING + (ARMATURE if motor else ())


def told_chain(s: Scenario, controller_fmu: Path = CONTROLLER) -> dict:
    """The chain the controller is told (its parameters as the scenario states them, else its
    defaults), as arm-model's `Chain` takes it."""

    def values(name: str, n: int) -> list[float]:
        return [float(x) for x in planar.stated(s, name, n, controller_fmu)]

    return {
        "joints": [
            {
                "xyz": values(f"joint{k}_xyz", 3),
                "rpy": values(f"joint{k}_rpy", 3),
                "axis": values(f"joint{k}_axis", 3),
            }
            for k in (1, 2, 3)
        ],
        "links": [
            {
                "mass": planar.stated(s, f"link{k}_mass", controller_fmu=controller_fmu),
                "xyz": values(f"link{k}_com", 3),
                "rpy": values(f"link{k}_rpy", 3),
                "inertia": values(f"link{k}_inertia", 6),
            }
            for k in (1, 2, 3)
        ],
        "gravity": values("gravity", 3),
    }


def _regressor(chain: dict, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """arm-regressor's output for `chain` at the states (q, q̇): the 30 standard parameters,
    then 180 numbers a state."""
    if not REGRESSOR.exists():
        raise IdentificationError(
            f"{REGRESSOR} is not built: cargo build --release -p arm-model --bin arm-regressor "
            "(./test.sh builds it)"
        )
    states = np.ascontiguousarray(np.column_stack([q, qd]).reshape(-1, 6), dtype="<f8")
    done = subprocess.run(
        [str(REGRESSOR)], input=json.dumps(chain).encode() + b"\n" + states.tobytes(), capture_output=True
    )
    if done.returncode != 0:
        raise IdentificationError(done.stderr.decode().strip())
    return np.frombuffer(done.stdout, dtype="<f8")


def standard_parameters(chain: dict) -> np.ndarray:
    """The chain's 30 standard parameters (arm-model's `ChainModel::standard_parameters`)."""
    return _regressor(chain, np.zeros((0, 3)), np.zeros((0, 3)))


def regressors(chain: dict, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The momentum and force regressors P, F (n, 3, 30) of `chain` at the states (q, q̇)."""
    y = _regressor(chain, q, qd)[30:].reshape(len(q), 2, 3, 30)
    return y[:, 0], y[:, 1]


def columns(chain: dict, q: np.ndarray, qd: np.ndarray, motor: bool) -> tuple[np.ndarray, np.ndarray]:
    """P and F over `column_names`: the links' standard parameters, D q̇ in the force, N² J_m,k q̇_k
    in joint k's momentum (motor mode)."""
    p, f = regressors(chain, q, qd)
    n = len(q)
    damping = np.zeros((n, 3, len(DAMPING)))
    for c, (r, k) in enumerate(SIX):
        damping[:, r, c] += qd[:, k]
        if r != k:
            damping[:, k, c] += qd[:, r]
    p, f = np.concatenate([p, np.zeros_like(damping)], axis=2), np.concatenate([f, damping], axis=2)
    if motor:
        rotor = np.zeros((n, 3, 3))
        for k in range(3):
            rotor[:, k, k] = qd[:, k]
        p, f = np.concatenate([p, rotor], axis=2), np.concatenate([f, np.zeros_like(rotor)], axis=2)
    return p, f


@dataclass(frozen=True)
class Base:
    """The base parameters β = E x of the full parameters x (`column_names`): `independent` are
    the columns kept, each β_i their x plus the combination of the others that no motion tells
    apart from it."""

    names: tuple
    independent: tuple
    combination: np.ndarray  # E, (len(independent), len(names))

    @property
    def base_names(self) -> tuple:
        return tuple(self.names[i] for i in self.independent)

    def describe(self, k: int) -> str:
        """β_k as its sum: `mcx2 + 0.157 m3` (coefficients of 1e-9 and below left out)."""
        terms = [self.names[self.independent[k]]]
        for j, c in enumerate(self.combination[k]):
            if j != self.independent[k] and abs(c) > 1e-9:
                terms.append(f"{'-' if c < 0 else '+'} {abs(c):.4g} {self.names[j]}")
        return " ".join(terms)


def base_parameters(chain: dict, motor: bool, seed: int = 0) -> Base:
    """The base parameters of `chain` (Gautier's numerical method): P and F at random states,
    their columns scaled to unit norm, a QR with column pivoting; the rank's leading columns are
    kept and every other column is their combination, E = [I K] reordered."""
    import scipy.linalg

    rng = np.random.default_rng(seed)
    q = rng.uniform(-math.pi, math.pi, (BASE_STATES, 3))
    qd = rng.normal(0.0, 2.0, (BASE_STATES, 3))
    p, f = columns(chain, q, qd, motor)
    w = np.concatenate([p.reshape(-1, p.shape[2]), f.reshape(-1, f.shape[2])])
    scale = np.linalg.norm(w, axis=0)
    names = column_names(motor)
    zero = scale <= RANK_TOLERANCE * scale.max()
    scale[zero] = 1.0
    _, r, pivot = scipy.linalg.qr(w / scale, mode="economic", pivoting=True)
    diagonal = np.abs(np.diag(r))
    rank = int((diagonal > RANK_TOLERANCE * diagonal[0]).sum())
    independent = tuple(sorted(int(i) for i in pivot[:rank]))
    k, *_ = np.linalg.lstsq(w[:, independent], w, rcond=None)
    k[np.abs(k) < 1e-12] = 0.0
    return Base(names, independent, k)


def pseudo_inertia(pi: np.ndarray) -> np.ndarray:
    """A link's 4x4 pseudo-inertia [[Σ, h], [hᵀ, m]] from its ten standard parameters, Σ = ½ tr(I)
    𝟙 − I the second moment of its mass: positive definite exactly when the link is a body."""
    m, h = pi[0], pi[1:4]
    tensor = np.zeros((3, 3))
    for value, (r, c) in zip(pi[4:], STANDARD_TENSOR, strict=True):
        tensor[r, c] = tensor[c, r] = value
    out = np.zeros((4, 4))
    out[:3, :3] = 0.5 * np.trace(tensor) * np.eye(3) - tensor
    out[:3, 3] = out[3, :3] = h
    out[3, 3] = m
    return out


def standard_of(j: np.ndarray) -> np.ndarray:
    """The ten standard parameters of a pseudo-inertia (the inverse of `pseudo_inertia`)."""
    sigma = j[:3, :3]
    tensor = np.trace(sigma) * np.eye(3) - sigma
    return np.array([j[3, 3], *j[:3, 3], *(tensor[r, c] for r, c in STANDARD_TENSOR)])


UPPER = np.triu_indices(4, 1)


def log_cholesky(theta: np.ndarray) -> np.ndarray:
    """The pseudo-inertia U Uᵀ of ten unconstrained numbers: U upper triangular with exp(θ_0..3)
    on its diagonal and θ_4..9 above it (Rucker and Wensing 2022): every θ is a body."""
    u = np.diag(np.exp(theta[:4]))
    u[UPPER] = theta[4:]
    return u @ u.T


def log_cholesky_of(j: np.ndarray) -> np.ndarray:
    """θ of a positive definite pseudo-inertia: U = F chol(F J F) F, F the order reversal."""
    flip = np.eye(4)[::-1]
    u = flip @ np.linalg.cholesky(flip @ j @ flip) @ flip
    return np.concatenate([np.log(np.diag(u)), u[UPPER]])


def realize(base: Base, beta: np.ndarray, weight: np.ndarray, told: np.ndarray, motor: bool):
    """Full parameters x that are physical (every link a body, each rotor's inertia positive)
    and give the base parameters `beta`: min |weight (E x − β)|² + PRIOR_WEIGHT² |θ − θ_told|²
    over the log-Cholesky θ of each link, log N² J_m of each rotor, and D free (it enters β
    alone). `weight` is the fit's R factor over |b|, so the first term is the relative change
    of the prediction. Returns x and that relative change."""
    from scipy.optimize import least_squares as solve

    n_links, n_damping = 30, len(DAMPING)

    def assemble(z: np.ndarray) -> np.ndarray:
        links = [standard_of(log_cholesky(z[10 * k : 10 * k + 10])) for k in range(3)]
        parts = [*links, z[30 : 30 + n_damping]]
        if motor:
            parts.append(np.exp(z[30 + n_damping :]))
        return np.concatenate(parts)

    def prior_of(x: np.ndarray) -> np.ndarray:
        links = []
        for k in range(3):
            j = pseudo_inertia(x[10 * k : 10 * k + 10])
            j += 1e-9 * np.trace(j) * np.eye(4)  # a thin rod's zero moment, made definite
            links.append(log_cholesky_of(j))
        rotors = [np.log(np.maximum(x[30 + n_damping :], 1e-12))] if motor else []
        return np.concatenate([*links, x[n_links : n_links + n_damping], *rotors])

    start = prior_of(told)
    free = np.ones_like(start, dtype=bool)
    free[n_links : n_links + n_damping] = False  # no pull on D

    def residual(z: np.ndarray) -> np.ndarray:
        return np.concatenate(
            [weight @ (base.combination @ assemble(z) - beta), PRIOR_WEIGHT * (z - start)[free]]
        )

    z = start.copy()
    z[n_links : n_links + n_damping] = told[n_links : n_links + n_damping]
    # A model that fits converges in a few dozen evaluations; one that cannot is given up at
    # REALIZATION_EVALUATIONS (about 5 s), its residual then the evidence.
    done = solve(
        residual, z, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=REALIZATION_EVALUATIONS
    )
    x = assemble(done.x)
    return x, float(np.linalg.norm(weight @ (base.combination @ x - beta)))


@dataclass
class ChainIdentification:
    """The identified chain: SdreController parameters, the fits and how well the data determine
    them."""

    parameters: dict | None
    base: Base
    mechanical: Fit
    electrical: list[Fit] | None
    validation_residual: float
    realization_residual: float
    notes: list = field(default_factory=list)
    excursion: list = field(default_factory=list)
    peaks: dict = field(default_factory=dict)
    misfit: list = field(default_factory=list)

    def report(self) -> list[str]:
        lines = [planar.excitation_line(self.excursion, self.peaks)]
        fit = self.mechanical
        lines.append(
            f"  arm fit: {fit.rows} equations, relative residual {fit.residual:.2e}, condition number "
            f"{fit.condition:.3g}; {len(self.base.independent)} base parameters of the "
            f"{len(self.base.names)} (the URDF's kinematics as stated)"
        )
        described = [self.base.describe(k) for k in range(len(self.base.independent))]
        described += list(fit.names[len(described) :])  # motor mode: the ratios K_m / K_g
        for value, std, what in zip(fit.values, fit.std, described, strict=True):
            relative = abs(std / value) if value else math.inf
            lines.append(f"    {value: .6e}  ± {std:.1e} ({relative:.1e} relative)  {what}")
        for label, extra in ((f"armature {k}", e) for k, e in enumerate(self.electrical or [], start=1)):
            lines.append(
                f"  {label} fit: relative residual {extra.residual:.2e}, "
                f"condition number {extra.condition:.3g}"
            )
            for name, value, std in zip(extra.names, extra.values, extra.std, strict=True):
                lines.append(f"    {name:<8} {value: .6e}  ± {std:.1e}")
        lines.append(
            "  validation run (another excitation): relative prediction residual "
            f"{self.validation_residual:.2e}"
        )
        lines.append(
            "  physical model (every link a body, nearest the told one among those of these base "
            f"parameters): it changes the fit's prediction by {self.realization_residual:.1e} relative"
        )
        lines.extend(f"  note: {n}" for n in self.notes)
        return lines

    def misfit_report(self, evidence: list[str]) -> list[str]:
        lines = [f"  {planar.MISFIT}:"]
        lines += [f"    - {e}" for e in evidence]
        lines.append("  likely causes, the likeliest first:")
        lines += [f"    {n}. {cause}" for n, cause in enumerate(CAUSES, start=1)]
        return lines

    def table(self, source: str) -> str:
        return planar.toml_table(self, source, "of a chain ", "the joints as stated")


def told_parameters(
    chain: dict, s: Scenario, motor: bool, gear: np.ndarray, controller_fmu: Path
) -> np.ndarray:
    """x of the told model: the chain's standard parameters, its damping and N² J_m."""
    parts = [standard_parameters(chain), planar.stated(s, "damping", 6, controller_fmu)]
    if motor:
        parts.append(gear**2 * planar.stated(s, "J_m", 3, controller_fmu))
    return np.concatenate(parts)


def link_parameters(x: np.ndarray) -> dict:
    """The FMUs' link parameters of the standard parameters x[:30]: mass, centre of mass and
    the tensor about it, in the link's frame (link{k}_rpy zero)."""
    out = {}
    for k in range(3):
        pi = x[10 * k : 10 * k + 10]
        m, c = float(pi[0]), pi[1:4] / pi[0]
        tensor = pseudo_inertia(pi)
        about_origin = np.trace(tensor[:3, :3]) * np.eye(3) - tensor[:3, :3]
        about_com = about_origin - m * (c @ c * np.eye(3) - np.outer(c, c))
        out[f"link{k + 1}_mass"] = m
        out[f"link{k + 1}_com"] = [float(v) for v in c]
        out[f"link{k + 1}_rpy"] = [0.0, 0.0, 0.0]
        out[f"link{k + 1}_inertia"] = [float(about_com[r, j]) for r, j in SIX]
    return out


def identify_chain(s: Scenario, **options) -> ChainIdentification:
    """Identifies the chain's nominal model from the scenario's plant (module docstring), with
    armsim.identify's Options and verdict: Misfit on a residual above `max_residual` or no
    physical model of the fitted base parameters, LostExcitation on a lost run."""
    o = planar.Options(**options)
    controller_fmu, window = o.controller_fmu, o.window
    motor = s.mode == "motor"
    chain = told_chain(s, controller_fmu)
    base = base_parameters(chain, motor)  # before the runs: a chain arm-model refuses stops here
    centre, (fit_run, check_run) = planar.excitation_runs(s, o)
    gear = planar.stated(s, "N_gear", 3, controller_fmu)
    notes, electrical, torque_constant, k_g = [], None, 1.0, None
    if motor:
        electrical, k_g = planar.armature_constants(fit_run, window, gear)
        torque_constant = gear * k_g

    def system(rec: Record):
        p, f = columns(chain, rec.q, rec.qd, motor)
        a, b = planar.momentum_rows(rec, p, f, window, torque_constant, electrical)
        return a[:, base.independent], b

    a, b = system(fit_run)
    names = base.base_names + (planar.SCALES if motor else ())
    mechanical = least_squares(*planar.with_scales(a, b, motor), names)
    scales = planar.torque_scales(mechanical) if motor else np.ones(3)
    beta = mechanical.values[: len(base.independent)]

    def residual(rows: np.ndarray, impulses: np.ndarray) -> float:
        impulses = planar.scaled(impulses, scales)
        return float(np.linalg.norm(rows @ beta - impulses) / np.linalg.norm(impulses))

    mechanical.residual = residual(a, b)
    validation_residual = residual(*system(check_run))
    evidence = planar.residual_evidence(mechanical.residual, validation_residual, o.max_residual)
    told = told_parameters(chain, s, motor, gear, controller_fmu)
    weight = np.linalg.qr(a, mode="r") / np.linalg.norm(planar.scaled(b, scales))
    x, realization_residual = realize(base, beta, weight, told, motor)
    parameters = None
    if realization_residual > max(REALIZATION_TOLERANCE, mechanical.residual):
        evidence.append(
            f"no rigid links give the fitted base parameters: the nearest physical model changes the "
            f"prediction by {realization_residual:.2e} relative"
        )
    else:
        parameters = _parameters(s, chain, x, motor, gear, electrical, k_g, scales, notes, controller_fmu)
    if motor:
        notes.append(planar.scales_note(scales))
    excursion, peaks = planar.excitation_peaks(fit_run, centre)
    result = ChainIdentification(
        parameters, base, mechanical, electrical, validation_residual, realization_residual, notes,
        excursion, peaks, evidence,
    )  # fmt: skip
    if evidence and (not o.accept_misfit or parameters is None):
        raise Misfit(result, evidence)
    return result


def _parameters(s, chain, x, motor, gear, electrical, k_g, scales, notes, controller_fmu) -> dict:
    """SdreController's parameters of the realized model x: the joints and gravity as told, the
    links, the damping (made positive semi-definite where the fit is not), the motors."""
    out: dict = {"structure": 1}
    for k, joint in enumerate(chain["joints"], start=1):
        out.update(
            {f"joint{k}_xyz": joint["xyz"], f"joint{k}_rpy": joint["rpy"], f"joint{k}_axis": joint["axis"]}
        )
    out.update(link_parameters(x))
    out["gravity"] = chain["gravity"]
    d = np.zeros((3, 3))
    for value, (r, c) in zip(x[30:36], SIX, strict=True):
        d[r, c] = d[c, r] = value
    if motor:
        # The rotors' viscous friction N² b_v,k adds to D_kk, and no motion tells them apart: b_v
        # is kept as told where D stays positive semi-definite without it.
        b_v = planar.stated(s, "b_v", 3, controller_fmu)
        rest = d - np.diag(gear**2 * b_v)
        if np.linalg.eigvalsh(rest).min() >= 0:
            d = rest
        else:
            b_v = np.zeros(3)
        notes.append(
            "each rotor's friction b_v merges with the joint's damping D_kk in the data: "
            + ("b_v is kept as told" if b_v.any() else "b_v = 0 and D holds all of it")
        )
        out.update(planar.motor_constants(electrical, k_g, scales))
        out["J_m"] = [float(v) for v in x[36:39] / gear**2]
        out["b_v"] = [float(v) for v in b_v]
    low = float(np.linalg.eigvalsh(d).min())
    if low < 0:
        notes.append(f"the fitted damping matrix has a negative eigenvalue ({low:.2e}): clipped to 0")
        values, vectors = np.linalg.eigh(d)
        d = vectors @ np.diag(np.maximum(values, 0.0)) @ vectors.T
    out["damping"] = [float(d[r, c]) for r, c in SIX]
    out["tip_xyz"] = [float(v) for v in planar.stated(s, "tip_xyz", 3, controller_fmu)]
    return out
