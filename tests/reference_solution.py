"""Tight-tolerance reference solutions of the simulator's own equations (a test helper).

The default physics step (:func:`crane_env.physics.integrator.step`, linearly implicit Euler)
integrates ``dx/dt = f(t, x)`` with ``f`` = :func:`crane_env.physics.integrator.derivatives`.
This module integrates the *same* right-hand side with scipy's ``solve_ivp`` (Radau IIA, order
5, ``rtol = 1e-9`` and a small absolute tolerance per component, :func:`default_atol`), so a
test can measure the step's error against a solution whose own error is orders of magnitude
smaller.

What is integrated: Q, V (the mechanics), Z (the LuGre bristles) and S (the soil settlement),
53 components. The failure times TF and the payload are constants of this ODE (``derivatives``
treats them so: a TF of +inf stays +inf), the time x[T] is the integration variable itself;
both are copied from the simulator at call time. The drive must be the ideal PD servo or
passive (the reference covers the mechanical ODE only); :meth:`ReferenceODE.check` verifies at
the start that ``derivatives`` leaves every other component constant.

The Radau Jacobian is a forward finite difference of the compiled right-hand side (53 extra
calls of about 15 us each). Nothing is cached on disk.

Outputs of a reference state are computed by the package's own compiled functions
(:func:`~crane_env.physics.integrator.evaluate`, :func:`~crane_env.physics.outputs.tilt_angle`,
:func:`~crane_env.physics.outputs.base_rpy`,
:func:`~crane_env.physics.integrator.mechanical_energy`) after the quaternion x[3:7] has been
renormalised, exactly as :class:`~crane_env.physics.Simulator` computes them after a step.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.integrate import solve_ivp

from crane_env.physics import layout as L
from crane_env.physics.dynamics import make_work
from crane_env.physics.integrator import derivatives, evaluate, mechanical_energy
from crane_env.physics.outputs import base_rpy, tilt_angle

#: indices of the integrated components of the flat state: Q, V, Z, S
IDX = np.r_[L.Q, L.V, L.Z, L.S]
NY = IDX.size
# a plain slice where the components are contiguous (they are in layout.py): faster
_SEL = slice(int(IDX[0]), int(IDX[0]) + NY) if np.array_equal(IDX, np.arange(IDX[0], IDX[0] + NY)) else IDX
#: default relative tolerance of the reference
RTOL = 1.0e-9


def default_atol() -> np.ndarray:
    """Absolute tolerance per integrated component (SI units), shape (NY,).

    Positions 1e-9 m (1e-9 m of deflection is 0.02 N on a 2e7 N/m outrigger), quaternion 1e-10
    (about 1e-10 rad of tilt), joints 1e-9 rad or m, velocities 1e-7 m/s or rad/s (0.25 N on a
    2.55e6 N s/m damper), bristle deflections (scale mu_s / sigma_0 = 2e-2 m) and settlements
    1e-10 m. Against a run with rtol 1e-11 and atol / 100 this reference is within 1e-7 deg of
    tilt, 1e-5 of the peak support force and 1e-8 s of a tip-over time in the scenarios of
    tests/test_integrator.py: far below the step's errors.
    """
    atol = np.empty(L.NX)
    atol[L.Q_POS] = 1e-9
    atol[L.Q_QUAT] = 1e-10
    atol[L.Q_JOINTS] = 1e-9
    atol[L.V] = 1e-7
    atol[L.Z] = 1e-10
    atol[L.S] = 1e-10
    return atol[IDX]


class ReferenceODE:
    """``derivatives`` on the integrated components, with a finite-difference Jacobian.

    Holds private copies of params, cfg, drive and the constant part of the state, so the
    simulator it was built from can go on being stepped meanwhile.
    """

    def __init__(self, params, cfg, drive, x0):
        self.params = params  # the packed arrays are read-only: sharing them is safe
        self.cfg = np.array(cfg, dtype=float, copy=True)
        self.drive = np.array(drive, dtype=float, copy=True)
        if self.drive[L.DRIVE_MODE] not in (L.DRIVE_PASSIVE, L.DRIVE_IDEAL):
            raise ValueError(f"reference: drive mode {self.drive[L.DRIVE_MODE]} is neither passive nor ideal")
        self.x = np.array(x0, dtype=float, copy=True)
        self.w = make_work()
        self.out = np.zeros(L.NOUT)
        self.xdot = np.zeros(L.NX)
        self.nfev = 0
        self.njev = 0
        # floor of the finite-difference step per component (m, rad, m/s, ...)
        floor = np.empty(L.NX)
        floor[L.Q] = 1e-3
        floor[L.V] = 1e-2
        floor[L.Z] = 1e-4
        floor[L.S] = 1e-4
        self._hfloor = floor[IDX]

    @classmethod
    def from_simulator(cls, sim) -> ReferenceODE:
        return cls(sim.params, sim.cfg, sim.drive, sim.get_state())

    def full_state(self, t: float, y: np.ndarray, normalise: bool = True) -> np.ndarray:
        """The flat state (NX,) of the integrated components y at time t (a new array)."""
        x = self.x.copy()
        x[IDX] = y
        x[L.T] = t
        if normalise:
            q = x[L.Q_QUAT]
            x[L.Q_QUAT] = q / np.linalg.norm(q)
        return x

    def _xdot(self, t, y) -> np.ndarray:
        x = self.x
        x[_SEL] = y
        x[L.T] = t
        # derivatives() must not read its own earlier result: an early version passed the
        # stale w.dv (the last accelerations) to rnea as qdd; zero it so f depends on (t, x) only
        self.w.dv.fill(0.0)
        derivatives(self.params, self.cfg, x, self.drive, self.w, self.out, self.xdot)
        self.nfev += 1
        return self.xdot

    def fun(self, t, y):
        return self._xdot(t, y)[_SEL].copy()

    def check(self, t: float) -> None:
        """Raise unless f is finite and leaves every non-integrated component but T constant."""
        xd = self._xdot(t, self.x[IDX].copy()).copy()
        if not np.all(np.isfinite(xd[IDX])):
            raise FloatingPointError(f"reference: derivatives() is not finite at t = {t}: {xd[IDX]}")
        rest = np.ones(L.NX, dtype=bool)
        rest[IDX] = False
        rest[L.T] = False
        if np.any(xd[rest] != 0.0):
            raise ValueError(f"reference: derivatives() changes components {np.nonzero(xd * rest)[0]}")

    def jac(self, t, y):
        """Forward-difference Jacobian (NY, NY)."""
        self.njev += 1
        f0 = self.fun(t, y)
        J = np.empty((NY, NY))
        h = np.sqrt(np.finfo(float).eps) * np.maximum(np.abs(y), self._hfloor)
        yp = np.array(y, dtype=float, copy=True)
        for j in range(NY):
            yj = yp[j]
            yp[j] = yj + h[j]
            J[:, j] = (self.fun(t, yp) - f0) / (yp[j] - yj)
            yp[j] = yj
        return J

    def outputs(self, x: np.ndarray) -> dict:
        """tilt (rad), base rpy (rad), support forces (8,) N, load force N, energy J of state x."""
        evaluate(self.params, self.cfg, x, self.drive, self.w, self.out)
        R = self.w.R[0]
        res = {
            "tilt": float(tilt_angle(R)),
            "rpy": np.array(base_rpy(R)),
            "support_forces": self.out[L.FN][: L.NS].copy(),
            "load_force": float(self.out[L.FN][L.NC - 1]),
        }
        res["energy"] = float(mechanical_energy(self.params, self.cfg, x, self.w))
        return res


def tilt_event(angle: float, terminal: bool = False):
    """A solve_ivp event: zero when the tilt arccos(R[2, 2]) rises through ``angle`` (rad);
    with ``terminal`` the integration stops there."""
    c = math.cos(angle)

    def ev(t, y):
        qw, qx, qy, qz = y[3], y[4], y[5], y[6]  # IDX starts with Q: y[3:7] is the quaternion
        n2 = qw * qw + qx * qx + qy * qy + qz * qz
        return c - (1.0 - 2.0 * (qx * qx + qy * qy) / n2)  # cos(angle) - R[2, 2]

    ev.direction = 1.0
    ev.terminal = bool(terminal)
    return ev


_KEYS = ("tilt", "rpy", "support_forces", "load_force", "energy")


def reference_trajectory(
    sim,
    t_eval,
    rtol: float = RTOL,
    atol: np.ndarray | float | None = None,
    events=None,
    max_step: float = np.inf,
) -> dict:
    """Integrate the simulator's ODE with Radau from sim's present state to ``t_eval[-1]``.

    sim's state, cfg, drive and params are copied at call time; sim itself is not changed.
    ``t_eval``: increasing absolute simulated times (s) from ``sim.t`` on. Returns a dict with
    ``t`` (n,), ``tilt`` (n,) rad, ``rpy`` (n, 3) rad, ``support_forces`` (n, 8) N,
    ``load_force`` (n,) N, ``energy`` (n,) J (kinetic + gravity + contact springs, as
    ``Simulator.energy``), ``state`` (n, NX) with renormalised quaternions (rows after a solver
    failure are NaN), ``t_events`` (list of arrays, with ``events``), ``nfev``, ``njev``,
    ``nsteps`` (accepted Radau steps), ``cpu_s``, ``success``, ``message``, ``sol`` (the
    OdeSolution, over the integrated components ``IDX``) and ``ode`` (the ReferenceODE).
    """
    ode = ReferenceODE.from_simulator(sim)
    t0 = float(sim.t)
    t_eval = np.asarray(t_eval, dtype=float)
    if t_eval.ndim != 1 or t_eval.size == 0 or t_eval[0] < t0 - 1e-12 or np.any(np.diff(t_eval) <= 0):
        raise ValueError("reference: t_eval must be increasing times from sim.t on")
    ode.check(t0)
    if atol is None:
        atol = default_atol()
    y0 = ode.x[IDX].copy()
    tic = time.process_time()
    sol = solve_ivp(
        ode.fun,
        (t0, float(t_eval[-1])),
        y0,
        method="Radau",
        rtol=rtol,
        atol=atol,
        jac=ode.jac,
        dense_output=True,
        events=events,
        max_step=max_step,
    )
    cpu = time.process_time() - tic
    n = t_eval.size
    res = {
        "t": t_eval.copy(),
        "tilt": np.full(n, np.nan),
        "rpy": np.full((n, 3), np.nan),
        "support_forces": np.full((n, L.NS), np.nan),
        "load_force": np.full(n, np.nan),
        "energy": np.full(n, np.nan),
        "state": np.full((n, L.NX), np.nan),
    }
    tmax = float(sol.t[-1])
    for i, t in enumerate(t_eval):
        if t > tmax + 1e-12:
            break
        y = y0 if t <= t0 else sol.sol(min(float(t), tmax))
        x = ode.full_state(float(t), y)
        o = ode.outputs(x)
        res["state"][i] = x
        for k in _KEYS:
            res[k][i] = o[k]
    res.update(
        t_events=sol.t_events,
        nfev=ode.nfev,
        njev=ode.njev,
        nsteps=sol.t.size - 1,
        cpu_s=cpu,
        success=bool(sol.success),
        message=sol.message,
        sol=sol,
        ode=ode,
    )
    return res
