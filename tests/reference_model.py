"""An independent model of the arm and motors, derived with sympy from MODEL.md's energies.

It shares no code with the Rust physics: positions of the centres of mass, the kinetic and
potential energies and the Rayleigh function are written from MODEL.md sections 1-3, and the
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
def _equations(motors: bool):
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
    args = (q, qd, params)
    return (
        sp.lambdify(args, mass, "numpy"),
        sp.lambdify(args, bias, "numpy"),
        sp.lambdify(args, kinetic + potential, "numpy"),
    )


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
