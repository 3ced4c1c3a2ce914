"""Tight-tolerance reference solutions of the simulator's own equations (a test helper).

The physics step (:func:`crane_env.physics.integrator.step`, linearly implicit BDF2)
integrates ``dx/dt = f(t, x)`` with ``f`` = :func:`crane_env.physics.integrator.derivatives`.
This module integrates the *same* right-hand side with scipy's ``solve_ivp`` (Radau IIA, order
5, ``rtol = 1e-9`` and a small absolute tolerance per component, :func:`default_atol`), so a
test can measure the step's error against a solution whose own error is orders of magnitude
smaller.

What is integrated: Q, V (the mechanics), Z (the LuGre bristles) and S (the soil settlement),
53 components (``IDX``). With the *hydraulic* drive (drive[DRIVE_MODE] == 2) also the
hydraulic states (``IDX_HYD``, 74 components): XSP (spools), PCH (chamber pressures), QP (pump
flow), LD and LDD (winch drum) and the energy integrals EN. The pump-line pressures PS are
algebraic, not integrated: ``derivatives`` solves them inside (Newton, starting from the value
in its x argument, into which it writes the solution; their rate is 0). The reference starts
that Newton solve from the P_s of the last Jacobian evaluation (so the finite differences of one
Jacobian all start alike), and every output -- P_s included -- comes from a fresh
:func:`~crane_env.physics.integrator.evaluate` of the interpolated state; the ``state`` rows hold
that fresh P_s.

The failure times TF and the payload are constants of this ODE (``derivatives`` treats them
so: a TF of +inf stays +inf), the time x[T] is the integration variable itself; both are copied
from the simulator at call time. The drive is the ideal PD servo, passive, or hydraulic; it is
constant over one ``solve_ivp`` call. Piecewise-constant commands (valve voltages held between
changes, as the step sees them) are ``drive_changes`` of :func:`reference_trajectory`: the
integration restarts at each change with the new drive array (:func:`valve_schedule` builds
them from voltage segments). :meth:`ReferenceODE.check` verifies at the start that
``derivatives`` leaves every non-integrated component constant.

The Radau Jacobian is a forward finite difference of the compiled right-hand side (one extra
call per integrated component, about 15 us each). Nothing is cached on disk.

Outputs of a reference state are computed by the package's own compiled functions
(:func:`~crane_env.physics.integrator.evaluate`, :func:`~crane_env.physics.measures.tilt_angle`,
:func:`~crane_env.physics.measures.base_rpy`,
:func:`~crane_env.physics.integrator.mechanical_energy`) after the quaternions (base and rope) have been
renormalised, exactly as :class:`~crane_env.physics.Simulator` computes them after a step.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.integrate import solve_ivp
from scipy.integrate._ivp.common import OdeSolution

from crane_env.physics import state as L
from crane_env.physics.dynamics import make_work
from crane_env.physics.integrator import derivatives, evaluate, mechanical_energy
from crane_env.physics.measures import base_rpy, tilt_angle

#: indices of the integrated components of the flat state: Q, V, Z, S
IDX = np.r_[L.Q, L.V, L.Z, L.S]
NY = IDX.size
#: with the hydraulic drive: the above and XSP, PCH, QP, LD, LDD, EN
IDX_HYD = np.r_[IDX, L.XSP, L.PCH, L.QP, L.LD, L.LDD, L.EN, L.VV]
NY_HYD = IDX_HYD.size


def _selector(idx: np.ndarray):
    """A plain slice where the components are contiguous (faster), else the index array."""
    if np.array_equal(idx, np.arange(idx[0], idx[0] + idx.size)):
        return slice(int(idx[0]), int(idx[0]) + idx.size)
    return idx


_SEL = _selector(IDX)
#: default relative tolerance of the reference
RTOL = 1.0e-9


def is_hydraulic(drive) -> bool:
    return float(drive[L.DRIVE_MODE]) == L.DRIVE_HYDRAULIC


def integrated_indices(hydraulic: bool = False) -> np.ndarray:
    """Indices into the flat state of the integrated components (``IDX`` or ``IDX_HYD``)."""
    return (IDX_HYD if hydraulic else IDX).copy()


def default_atol(hydraulic: bool = False) -> np.ndarray:
    """Absolute tolerance per integrated component (SI units), shape (NY,) or (NY_HYD,).

    Positions 1e-9 m (1e-9 m of deflection is 0.02 N on a 2e7 N/m outrigger), quaternions (base
    and rope) 1e-10 (about 1e-10 rad), joints 1e-9 rad or m, velocities 1e-7 m/s or rad/s (0.25 N on a
    2.55e6 N s/m damper), bristle deflections (scale mu_s / sigma_0 = 2e-2 m) and settlements
    1e-10 m. Against a run with rtol 1e-11 and atol / 100 this reference is within 1e-7 deg of
    tilt, 1e-5 of the peak support force and 1e-8 s of a tip-over time in the scenarios of
    tests/test_integrator.py: far below the step's errors.

    Hydraulic states (``hydraulic``): spools 1e-9 (normalised stroke), chamber pressures 1 Pa
    (pressures are 1e6..3e7 Pa: rtol 1e-9 dominates above 1 MPa), pump flow 1e-12 m^3/s
    (4e-10 of full flow), drum 1e-9 m and 1e-7 m/s (as the joints), energies 1e-3 J.
    """
    atol = np.empty(L.NX)
    atol[L.Q_POS] = 1e-9
    atol[L.Q_QUAT] = 1e-10
    atol[L.Q_ARM] = 1e-9
    atol[L.Q_ROPE] = 1e-10
    atol[L.Q_HOIST] = 1e-9
    atol[L.V] = 1e-7
    atol[L.Z] = 1e-10
    atol[L.S] = 1e-10
    atol[L.XSP] = 1e-9
    atol[L.PCH] = 1.0
    atol[L.QP] = 1e-12
    atol[L.LD] = 1e-9
    atol[L.LDD] = 1e-7
    atol[L.EN] = 1e-3
    atol[L.VV] = 1e-12
    return atol[IDX_HYD if hydraulic else IDX]


class ReferenceODE:
    """``derivatives`` on the integrated components, with a finite-difference Jacobian.

    Holds private copies of params, cfg, drive and the constant part of the state, so the
    simulator it was built from can go on being stepped meanwhile. ``idx`` / ``ny``: the
    integrated components (``IDX``, or ``IDX_HYD`` with the hydraulic drive).
    """

    def __init__(self, params, cfg, drive, x0):
        self.params = params  # the packed arrays are read-only: sharing them is safe
        self.cfg = np.array(cfg, dtype=float, copy=True)
        self.drive = np.array(drive, dtype=float, copy=True)
        mode = self.drive[L.DRIVE_MODE]
        if mode not in (L.DRIVE_PASSIVE, L.DRIVE_IDEAL, L.DRIVE_HYDRAULIC):
            raise ValueError(f"reference: drive mode {mode} is neither passive, ideal nor hydraulic")
        self.hydraulic = mode == L.DRIVE_HYDRAULIC
        self.idx = integrated_indices(self.hydraulic)
        self.ny = self.idx.size
        self._sel = _selector(self.idx)
        self.x = np.array(x0, dtype=float, copy=True)
        self.w = make_work()
        self.out = np.zeros(L.NOUT)
        self.xdot = np.zeros(L.NX)
        self.nfev = 0
        self.njev = 0
        # start value of the pump-line pressure solve (see the module docstring)
        self._ps_start = self.x[L.PS].copy()
        # floor of the finite-difference step per component (m, rad, m/s, ...)
        floor = np.empty(L.NX)
        floor[L.Q] = 1e-3
        floor[L.V] = 1e-2
        floor[L.Z] = 1e-4
        floor[L.S] = 1e-4
        floor[L.XSP] = 1e-3
        floor[L.PCH] = 1e8  # h = 1.5 Pa: well above the P_s solve's residual, far below P_LAMINAR
        floor[L.QP] = 1e-3
        floor[L.LD] = 1e-3
        floor[L.LDD] = 1e-2
        floor[L.EN] = 1e3
        floor[L.VV] = 1e-6
        self._hfloor = floor[self.idx]

    @classmethod
    def from_simulator(cls, sim) -> ReferenceODE:
        return cls(sim.params, sim.cfg, sim.drive, sim.x.copy())

    def set_drive(self, drive) -> None:
        """Replace the (constant) drive command, e.g. new valve voltages; the mode must stay."""
        drive = np.asarray(drive, dtype=float)
        if drive.shape != (L.ND,) or drive[L.DRIVE_MODE] != self.drive[L.DRIVE_MODE]:
            raise ValueError(f"reference: a drive change must keep shape ({L.ND},) and mode {self.drive[0]}")
        self.drive[:] = drive

    def full_state(self, t: float, y: np.ndarray, normalise: bool = True) -> np.ndarray:
        """The flat state (NX,) of the integrated components y at time t (a new array)."""
        x = self.x.copy()
        x[self.idx] = y
        x[L.T] = t
        if normalise:
            for sl in (L.Q_QUAT, L.Q_ROPE):  # the base's and the rope's unit quaternions
                q = x[sl]
                x[sl] = q / np.linalg.norm(q)
        return x

    def _xdot(self, t, y) -> np.ndarray:
        x = self.x
        x[self._sel] = y
        x[L.T] = t
        if self.hydraulic:  # the P_s solve starts from a fixed value, not the last call's
            x[L.PS] = self._ps_start
        # derivatives() must not read its own earlier result: an early version passed the
        # stale w.dv (the last accelerations) to rnea as qdd; zero it so f depends on (t, x) only
        self.w.dv.fill(0.0)
        derivatives(self.params, self.cfg, x, self.drive, self.w, self.out, self.xdot)
        self.nfev += 1
        return self.xdot

    def fun(self, t, y):
        return self._xdot(t, y)[self._sel].copy()

    def check(self, t: float) -> None:
        """Raise unless f is finite and leaves every non-integrated component but T constant."""
        xd = self._xdot(t, self.x[self.idx].copy()).copy()
        if self.hydraulic:
            self._ps_start[:] = self.x[L.PS]
        if not np.all(np.isfinite(xd[self.idx])):
            raise FloatingPointError(f"reference: derivatives() is not finite at t = {t}: {xd[self.idx]}")
        rest = np.ones(L.NX, dtype=bool)
        rest[self.idx] = False
        rest[L.T] = False
        if np.any(xd[rest] != 0.0):
            raise ValueError(f"reference: derivatives() changes components {np.nonzero(xd * rest)[0]}")

    def jac(self, t, y):
        """Forward-difference Jacobian (ny, ny)."""
        self.njev += 1
        f0 = self.fun(t, y)
        if self.hydraulic:  # the perturbed calls start the P_s solve from the solution at y
            self._ps_start[:] = self.x[L.PS]
            f0 = self.fun(t, y)
        ny = self.ny
        J = np.empty((ny, ny))
        h = np.sqrt(np.finfo(float).eps) * np.maximum(np.abs(y), self._hfloor)
        yp = np.array(y, dtype=float, copy=True)
        for j in range(ny):
            yj = yp[j]
            yp[j] = yj + h[j]
            J[:, j] = (self.fun(t, yp) - f0) / (yp[j] - yj)
            yp[j] = yj
        return J

    def outputs(self, x: np.ndarray) -> dict:
        """tilt (rad), base rpy (rad), support forces (8,) N, load force N, energy J of state x.

        With the hydraulic drive also (fresh evaluation; x[PS] receives the solved P_s):
        ``P_s`` (4,) Pa, ``chamber_pressures`` (8,) Pa (P_1, P_2 per function), ``X`` (4,) and
        ``X_dot`` (4,) actuator displacements and rates (m or motor rad), ``Q_i``, ``Q_o``,
        ``Q_e`` (4,) m^3/s, ``spool`` (4,), ``pump_flow`` m^3/s, ``drum`` L_d m, ``rope_tension`` N.
        """
        evaluate(self.params, self.cfg, x, self.drive, self.w, self.out)
        R = self.w.R[0]
        res = {
            "tilt": float(tilt_angle(R)),
            "rpy": np.array(base_rpy(R)),
            "support_forces": self.out[L.FN][: L.NS].copy(),
            "load_force": float(self.out[L.FN][L.IC_LOAD]),
        }
        if self.hydraulic:
            o = self.out
            res.update(
                P_s=o[L.H_PS].copy(),
                chamber_pressures=x[L.PCH].copy(),
                X=o[L.H_X].copy(),
                X_dot=o[L.H_XD].copy(),
                Q_i=o[L.H_QI].copy(),
                Q_o=o[L.H_QO].copy(),
                Q_e=o[L.H_QE].copy(),
                spool=x[L.XSP].copy(),
                pump_flow=float(o[L.H_PUMPQ]),
                drum=float(x[L.LD]),
                rope_tension=float(o[L.ROPE_TENSION]),
                hook=self.w.p[7].copy(),
                swing_axis=(self.w.p[0].copy(), self.w.R[0][:, 2].copy()),
            )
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
#: extra outputs of a hydraulic reference (shape per output time)
_HYD_KEYS = {
    "P_s": (4,),
    "chamber_pressures": (8,),
    "X": (4,),
    "X_dot": (4,),
    "Q_i": (4,),
    "Q_o": (4,),
    "Q_e": (4,),
    "spool": (4,),
    "pump_flow": (),
    "drum": (),
    "rope_tension": (),
    "load_radius": (),
}


def valve_schedule(sim, segments) -> tuple[list, float]:
    """Drive changes for :func:`reference_trajectory` from valve-voltage segments.

    ``segments``: ``[(voltages (4,) V, duration s), ...]`` applied one after the other from
    ``sim.t`` on, each held for its duration (as ``sim.command_valves(v); sim.advance(d)``).
    Returns (``drive_changes`` [(t_start, drive (ND,)), ...], end time). Voltages are saturated
    at +-10 V as ``Simulator.command_valves`` does.
    """
    if not is_hydraulic(sim.drive):
        raise ValueError("valve_schedule needs the hydraulic drive")
    t = float(sim.t)
    changes = []
    for u, dur in segments:
        u = np.asarray(u, dtype=float)
        if u.shape != (4,) or not np.all(np.isfinite(u)) or not dur > 0:
            raise ValueError(f"valve_schedule: bad segment ({u!r}, {dur!r})")
        d = np.array(sim.drive, dtype=float, copy=True)
        d[L.DRIVE_VOLTAGE] = np.clip(u, -10.0, 10.0)
        changes.append((t, d))
        t += float(dur)
    return changes, t


def reference_trajectory(
    sim,
    t_eval,
    rtol: float = RTOL,
    atol: np.ndarray | float | None = None,
    events=None,
    max_step: float = np.inf,
    drive_changes=None,
) -> dict:
    """Integrate the simulator's ODE with Radau from sim's present state to ``t_eval[-1]``.

    sim's state, cfg, drive and params are copied at call time; sim itself is not changed.
    ``t_eval``: increasing absolute simulated times (s) from ``sim.t`` on. ``drive_changes``:
    optional ``[(t_k, drive_k (ND,)), ...]`` with increasing t_k >= sim.t: from t_k on the
    drive array is drive_k (before the first change sim.drive); the integration is restarted
    at each change (piecewise-constant commands, as the fixed step sees them when the command
    changes between ``advance`` calls). An output time on a change is evaluated with the drive
    before it. Returns a dict with
    ``t`` (n,), ``tilt`` (n,) rad, ``rpy`` (n, 3) rad, ``support_forces`` (n, 8) N,
    ``load_force`` (n,) N, ``energy`` (n,) J (kinetic + gravity + contact springs, as
    ``Simulator.energy``), ``state`` (n, NX) with renormalised quaternions (rows after a solver
    failure are NaN), ``t_events`` (list of arrays, with ``events``), ``nfev``, ``njev``,
    ``nsteps`` (accepted Radau steps), ``cpu_s``, ``success``, ``message``, ``sol`` (the
    OdeResult; with drive changes the list of one per constant-drive segment), ``dense``
    (an OdeSolution over the whole span, over the integrated components ``ode.idx``) and
    ``ode`` (the ReferenceODE). With the hydraulic drive also the keys of ``_HYD_KEYS``
    (:meth:`ReferenceODE.outputs`; ``load_radius``: the hook's distance from the swing axis, m).
    """
    ode = ReferenceODE.from_simulator(sim)
    t0 = float(sim.t)
    t_eval = np.asarray(t_eval, dtype=float)
    if t_eval.ndim != 1 or t_eval.size == 0 or t_eval[0] < t0 - 1e-12 or np.any(np.diff(t_eval) <= 0):
        raise ValueError("reference: t_eval must be increasing times from sim.t on")
    t_end = float(t_eval[-1])
    # constant-drive segments [(t_start, t_stop, drive)]
    segs = []
    t_a, d_a = t0, ode.drive.copy()
    for t_k, d_k in drive_changes or ():
        t_k = float(t_k)
        if t_k < t_a - 1e-12:
            raise ValueError("reference: drive_changes must be increasing times from sim.t on")
        if t_k >= t_end:
            break
        if t_k > t_a + 1e-12:
            segs.append((t_a, t_k, d_a))
        t_a, d_a = max(t_k, t_a), np.array(d_k, dtype=float, copy=True)
    segs.append((t_a, t_end, d_a))
    ode.set_drive(segs[0][2])
    ode.check(t0)
    if atol is None:
        atol = default_atol(ode.hydraulic)
    y0 = ode.x[ode.idx].copy()
    tic = time.process_time()
    sols = []
    y = y0
    for t_a, t_b, d in segs:
        ode.set_drive(d)
        sol = solve_ivp(
            ode.fun,
            (t_a, t_b),
            y,
            method="Radau",
            rtol=rtol,
            atol=atol,
            jac=ode.jac,
            dense_output=True,
            events=events,
            max_step=max_step,
        )
        sols.append(sol)
        if not sol.success or sol.status == 1:  # failed, or a terminal event
            break
        y = sol.y[:, -1].copy()
    cpu = time.process_time() - tic
    # one dense solution over all segments
    ts = [sols[0].sol.ts]
    interps = list(sols[0].sol.interpolants)
    for s in sols[1:]:
        ts.append(s.sol.ts[1:])
        interps.extend(s.sol.interpolants)
    dense = OdeSolution(np.concatenate(ts), interps)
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
    if ode.hydraulic:
        for k, shape in _HYD_KEYS.items():
            res[k] = np.full((n, *shape), np.nan)
    tmax = float(sols[-1].t[-1])
    k_seg = 0
    for i, t in enumerate(t_eval):
        if t > tmax + 1e-12:
            break
        while k_seg < len(sols) - 1 and t > sols[k_seg].t[-1]:
            k_seg += 1
        ode.set_drive(segs[k_seg][2])
        y = y0 if t <= t0 else sols[k_seg].sol(min(float(t), float(sols[k_seg].t[-1])))
        x = ode.full_state(float(t), y)
        o = ode.outputs(x)  # also writes the freshly solved P_s into x
        res["state"][i] = x
        for k in _KEYS:
            res[k][i] = o[k]
        if ode.hydraulic:
            for k in _HYD_KEYS:
                if k in o:
                    res[k][i] = o[k]
            p0, axis = o["swing_axis"]
            r = o["hook"] - p0
            res["load_radius"][i] = float(np.linalg.norm(r - (r @ axis) * axis))
    t_events = sols[0].t_events
    if t_events is not None:
        t_events = [np.concatenate([s.t_events[e] for s in sols]) for e in range(len(t_events))]
    res.update(
        t_events=t_events,
        nfev=ode.nfev,
        njev=ode.njev,
        nsteps=sum(s.t.size - 1 for s in sols),
        cpu_s=cpu,
        success=all(s.success for s in sols),
        message="; ".join(dict.fromkeys(s.message for s in sols)),
        sol=sols[0] if drive_changes is None else sols,
        dense=dense,
        ode=ode,
    )
    return res
