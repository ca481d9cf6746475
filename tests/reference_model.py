"""An independent model of the arm and motors, derived with sympy from docs/model.md's energies.

It shares no code with the Rust physics: positions of the centres of mass, the kinetic and
potential energies and the Rayleigh function are written from docs/model.md sections 1-3, and the
equations of motion come from Lagrange's equations by symbolic differentiation.
"""

from __future__ import annotations

import functools

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

DEFAULTS = dict(
    m=(0.275,) * 3,
    l=(0.157,) * 3,
    cm=(0.5,) * 3,
    I=(5.6487e-4,) * 3,
    mu=(0.15,) * 3,
    g=9.81,
    b_v=7.6e-7,
    J_m=2.8e-6,
    K_m=3.95e-2,
    K_g=3.95e-2,
    R_a=8.33,
    L_a=6.17e-3,
    N=40.0,
    V_max=12.0,
)


@functools.cache
def _symbolic(motors: bool):
    """M(q), the rest of Lagrange's equations, and T + V, as sympy expressions."""
    q = sp.symbols("q1:4")
    qd = sp.symbols("qd1:4")
    m = sp.symbols("m1:4", positive=True)
    length = sp.symbols("l1:4", positive=True)
    cm = sp.symbols("cm1:4", positive=True)
    inertia = sp.symbols("I1:4", positive=True)
    mu = sp.symbols("mu1:4", nonnegative=True)
    g, jm, bv, n = sp.symbols("g J_m b_v N", nonnegative=True)
    phi = [q[0], q[0] + q[1], q[0] + q[1] + q[2]]
    u = [sp.Matrix([sp.sin(f), -sp.cos(f)]) for f in phi]
    joint = [sp.zeros(2, 1), length[0] * u[0], length[0] * u[0] + length[1] * u[1]]
    centre = [joint[k] + cm[k] * length[k] * u[k] for k in range(3)]
    qd_vec = sp.Matrix(qd)
    phid = [sum(qd[: k + 1]) for k in range(3)]
    kinetic = 0
    potential = 0
    for k in range(3):
        v = centre[k].jacobian(q) * qd_vec
        kinetic += sp.Rational(1, 2) * m[k] * (v.T * v)[0] + sp.Rational(1, 2) * inertia[k] * phid[k] ** 2
        potential += m[k] * g * centre[k][1]
    rayleigh = sum(sp.Rational(1, 2) * mu[k] * phid[k] ** 2 for k in range(3))
    if motors:
        kinetic += sum(sp.Rational(1, 2) * n**2 * jm * qd[k] ** 2 for k in range(3))
        rayleigh += sum(sp.Rational(1, 2) * n**2 * bv * qd[k] ** 2 for k in range(3))
    mass = sp.hessian(kinetic, qd)
    dt_dqd = [sp.diff(kinetic, w) for w in qd]
    # d/dt(∂T/∂q̇) = M q̈ + Σ_j ∂(∂T/∂q̇)/∂q_j q̇_j; the rest of Lagrange's equation:
    bias = sp.Matrix(
        [
            sum(sp.diff(dt_dqd[i], q[j]) * qd[j] for j in range(3))
            - sp.diff(kinetic, q[i])
            + sp.diff(potential, q[i])
            + sp.diff(rayleigh, qd[i])
            for i in range(3)
        ]
    )
    params = (*m, *length, *cm, *inertia, *mu, g, jm, bv, n)
    return (q, qd, params), mass, bias, kinetic + potential


@functools.cache
def _equations(motors: bool):
    args, mass, bias, energy = _symbolic(motors)
    return tuple(sp.lambdify(args, e, "numpy") for e in (mass, bias, energy))


class ReferenceArm:
    """x = [q1..3, qd1..3] (torque mode) or [q, qd, i1..3] (motor mode)."""

    def __init__(self, motors: bool, **overrides):
        self.p = {**DEFAULTS, **overrides}
        self.motors = motors
        p = self.p
        self.params = (
            *p["m"], *p["l"], *p["cm"], *p["I"], *p["mu"], p["g"], p["J_m"], p["b_v"], p["N"],
        )  # fmt: skip
        self._mass, self._bias, self._energy = _equations(motors)

    def rhs(self, _t, x, u):
        q, qd = x[0:3], x[3:6]
        p = self.p
        if self.motors:
            current = x[6:9]
            tau = p["N"] * p["K_m"] * current
            v = np.clip(u, -p["V_max"], p["V_max"])
            di = (v - p["R_a"] * current - p["K_g"] * p["N"] * qd) / p["L_a"]
        else:
            tau = np.asarray(u, dtype=float)
        mass = np.asarray(self._mass(q, qd, self.params), dtype=float)
        bias = np.asarray(self._bias(q, qd, self.params), dtype=float).ravel()
        qdd = np.linalg.solve(mass, tau - bias)
        return np.concatenate([qd, qdd, di]) if self.motors else np.concatenate([qd, qdd])

    def energy(self, x):
        return float(self._energy(x[0:3], x[3:6], self.params))

    def simulate(self, x0, inputs, h, rtol=1e-11, atol=1e-12):
        """Integrates with the input inputs[j] held over [j h, (j+1) h]; returns the states at the
        communication points (len(inputs) + 1 rows)."""
        x = np.asarray(x0, dtype=float)
        out = [x]
        for j, u in enumerate(inputs):
            sol = solve_ivp(
                self.rhs, (j * h, (j + 1) * h), x, method="DOP853", rtol=rtol, atol=atol, args=(u,)
            )
            x = sol.y[:, -1]
            out.append(x)
        return np.array(out)


@functools.cache
def _christoffel(motors: bool):
    """M(q) and the Christoffel-symbol C(q, q̇), derived symbolically (an SDC of the arm)."""
    (q, qd, params), mass, _, _ = _symbolic(motors)
    c = sp.zeros(3, 3)
    for i in range(3):
        for j in range(3):
            c[i, j] = sum(
                sp.Rational(1, 2)
                * (sp.diff(mass[i, j], q[k]) + sp.diff(mass[i, k], q[j]) - sp.diff(mass[j, k], q[i]))
                * qd[k]
                for k in range(3)
            )
    return sp.lambdify((q, qd, params), c, "numpy")


def damping(ref: ReferenceArm) -> np.ndarray:
    s = np.tril(np.ones((3, 3)))
    d = s.T @ np.diag(ref.p["mu"]) @ s
    if ref.motors:
        d = d + ref.p["N"] ** 2 * ref.p["b_v"] * np.eye(3)
    return d


def gravity(ref: ReferenceArm, q) -> np.ndarray:
    """G(q) = ∂V/∂q by central differences of the symbolic potential (torque-free, at rest)."""
    eps = 1e-6
    out = np.zeros(3)
    for k in range(3):
        e = np.zeros(3)
        e[k] = eps
        zero = np.zeros(3)
        out[k] = (ref.energy(np.concatenate([q + e, zero])) - ref.energy(np.concatenate([q - e, zero]))) / (
            2 * eps
        )
    return out


def controller_sdc(ref: ReferenceArm, q, qd):
    """A, B of the tracking-error SDC (docs/model.md 7), state in thesis order [θ1, θ̇1, θ2, …]."""
    mass = np.asarray(ref._mass(q, qd, ref.params), dtype=float)
    c = np.asarray(_christoffel(ref.motors)(q, qd, ref.params), dtype=float)
    minv = np.linalg.inv(mass)
    a = np.zeros((6, 6))
    b = np.zeros((6, 3))
    a[0:3, 3:6] = np.eye(3)
    a[3:6, 3:6] = -minv @ (c + damping(ref))
    b[3:6, :] = minv
    return reorder(a, b)


def reorder(a, b):
    """From [q, q̇] blocks to the thesis order [θ1, θ̇1, θ2, θ̇2, θ3, θ̇3]."""
    perm = [0, 3, 1, 4, 2, 5]
    return a[np.ix_(perm, perm)], b[perm, :]


@functools.cache
def _gravity_jacobian(motors: bool):
    (q, qd, params), _, _, energy = _symbolic(motors)
    potential = energy.subs({w: 0 for w in qd})
    return sp.lambdify((q, params), sp.hessian(potential, q), "numpy")


def gravity_sdc(ref: ReferenceArm, q) -> np.ndarray:
    """G̃(q) = ∫₀¹ ∂G/∂q(s q) ds by 20-point Gauss-Legendre quadrature, so that G(q) = G̃(q) q."""
    nodes, weights = np.polynomial.legendre.leggauss(20)
    jac = _gravity_jacobian(ref.motors)
    q = np.asarray(q, dtype=float)
    return sum(
        w / 2 * np.asarray(jac((x + 1) / 2 * q, ref.params), dtype=float)
        for x, w in zip(nodes, weights, strict=True)
    )


def observer_sdc(ref: ReferenceArm, q, qd):
    """The observer's A(x̂) (docs/model.md 8): the plant's SDC with gravity, thesis order. In motor
    mode the quasi-static back-EMF damping N² K_m K_g / R_a is added to the velocity block."""
    mass = np.asarray(ref._mass(q, qd, ref.params), dtype=float)
    c = np.asarray(_christoffel(ref.motors)(q, qd, ref.params), dtype=float)
    d = damping(ref)
    if ref.motors:
        p = ref.p
        d = d + p["N"] ** 2 * p["K_m"] * p["K_g"] / p["R_a"] * np.eye(3)
    minv = np.linalg.inv(mass)
    a = np.zeros((6, 6))
    a[0:3, 3:6] = np.eye(3)
    a[3:6, 0:3] = -minv @ gravity_sdc(ref, q)
    a[3:6, 3:6] = -minv @ (c + d)
    return reorder(a, np.zeros((6, 0)))[0]
