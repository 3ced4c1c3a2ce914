"""Statics of the crane: the settled start (static equilibrium on the supports), the drives
holding it (ideal servo feed-forward, blocked hydraulic chambers), and the static tipping
payload of a pose.

Each function works on a :class:`~crane_env.physics.Simulator` (its model, parameters and
state arrays) and is called by it; none is on the hot path. SI units, rad.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from crane_env.physics import hydraulics as H
from crane_env.physics import state as L
from crane_env.physics.dynamics import crba, kinematics, rnea
from crane_env.physics.integrator import evaluate
from crane_env.physics.measures import center_of_mass
from crane_env.physics.model import N_SUPPORTS, ROPE_CHART_ROTATION
from crane_env.physics.rotations import axis_angle, rot_to_quat, rot_x

if TYPE_CHECKING:  # pragma: no cover
    from crane_env.physics.simulator import Simulator

#: lower chamber pressure of a blocked actuator at a settled start, Pa [assumed]
HOLD_BASE_PRESSURE = 1.0e6


def hang_rope(sim: Simulator) -> None:
    """Set q10, q11 so the rope (z12) points along gravity (plumb), q12 = 0.

    In the joint-10 parent frame (frame 9 turned by Rx(ROPE_CHART_ROTATION)), z12 =
    (cos q10 sin q11, sin q10 sin q11, cos q11): polar angle q11 from the luff axis,
    azimuth q10 in the luffing plane.

    During a reset (``sim._rope_out``: the pose's rope, m) the hook may reach the ground: see
    :func:`rest_load`.
    """
    w = sim.work
    kinematics(sim.params, sim.x[L.Q], w)
    g = sim.params.gravity
    down = g / np.linalg.norm(g) if np.linalg.norm(g) > 0 else np.array([0.0, 0.0, -1.0])
    d = (w.R[3] @ rot_x(ROPE_CHART_ROTATION)).T @ down
    sim.x[7 + 3] = math.atan2(d[1], d[0])
    sim.x[7 + 4] = math.acos(max(-1.0, min(1.0, d[2])))
    sim.x[7 + 5] = 0.0
    rope = getattr(sim, "_rope_out", None)
    if rope is not None:
        rest_load(sim, rope, w.p[3, 2], down)


def rest_load(sim: Simulator, rope: float, tip_height: float, down: np.ndarray) -> bool:
    """The load on the ground at a start whose plumb rope ``rope`` (m, paid out) from the boom
    tip (``tip_height`` m above the ground, rope along the unit vector ``down``) reaches it.

    The load contact is then a support: the hook stands on the ground at its static sink
    delta = (m_hook + payload) |g_z| / k_load, q13 the plumb distance to that point (shorter
    than ``rope``: the rope is slack and the load contact carries hook and payload, so the
    hook loads neither the crane nor the settling of the base), or, for a rope that reaches
    less deep, q13 = ``rope`` and the contact carries part, the rope the rest. The contact's
    bristles are set to hold its share of a site slope (z = g_h / (sigma_0 |g_z|): a
    friction force g_h / |g_z| times the normal force). Returns whether the hook touches the
    ground (the bristles are zeroed otherwise)."""
    x = sim.x
    prm = sim.params
    g = prm.gravity
    gz = abs(float(g[2]))
    ic = L.IC_LOAD
    if not (down[2] < 0.0 and gz > 0.0):
        return False
    weight = (prm.body_mass[L.IB_HOOK] + x[L.PAYLOAD]) * gz  # normal force of the resting load
    rest = (tip_height + weight / prm.sup_kc[ic, 0]) / -down[2]
    x[7 + 6] = min(rope, rest)
    touches = tip_height + x[7 + 6] * down[2] < 0.0
    for a in range(2):
        s0 = prm.lugre[ic, a, 2]
        x[L.IZ + 2 * ic + a] = g[a] / (s0 * gz) if touches and s0 > 0.0 else 0.0
    return bool(touches)


def base_wrench(sim: Simulator) -> np.ndarray:
    """Generalized force imbalance Qc - b at zero velocity (13,) with no drive."""
    w = sim.work
    x = sim.x
    saved = sim.drive.copy()
    sim.drive[:] = 0.0
    evaluate(sim.params, sim.cfg, x, sim.drive, w, sim.out)
    sim.drive[:] = saved
    crba(w)
    rnea(sim.params, x[L.V], np.zeros(L.NV), True, w, w.b)
    return w.Qc - w.b


def world_residual(sim: Simulator) -> np.ndarray:
    """(F_x, F_y, F_z, M_x, M_y) unbalanced on the base, world axes (moments about A)."""
    r = base_wrench(sim)
    R = sim.work.R[0]
    f = R @ r[0:3]
    n = R @ r[3:6]
    return np.array([f[0], f[1], f[2], n[0], n[1]])


def settle(sim: Simulator) -> bool:
    """Static equilibrium of the base on its supports (Newton on height, two tilts); returns
    whether it converged.

    Friction holds any horizontal load (site slope): the bristles are set to the common
    deflection z = H / (sigma_0 sum F_n) that carries it.
    """
    x = sim.x
    kinematics(sim.params, x[L.Q], sim.work)
    R_nom = sim.work.R[0].copy()
    p_nom = x[L.Q_POS].copy()
    u = np.zeros(3)  # dz, rot about world x, rot about world y
    k_active = float(np.sum(sim.params.sup_kc[:N_SUPPORTS, 0] * sim.cfg[:N_SUPPORTS]))

    def apply(u):
        x[L.Q_POS] = p_nom + np.array([0.0, 0.0, u[0]])
        Rr = axis_angle(np.array([1.0, 0, 0]), u[1]) @ axis_angle(np.array([0, 1.0, 0]), u[2])
        x[L.Q_QUAT] = rot_to_quat(Rr @ R_nom)
        hang_rope(sim)

    mg = (sim.model.total_mass_empty + x[L.PAYLOAD]) * np.linalg.norm(sim.params.gravity)
    scale = np.array([mg, mg * 3.0, mg * 3.0])
    u[0] = -1.5 * mg / k_active  # start with every support compressed
    converged = False
    lg = sim.params.lugre
    for _outer in range(6):
        converged = False
        for _ in range(40):
            apply(u)
            r = world_residual(sim)[2:]
            if np.all(np.abs(r) < 1e-9 * scale):
                converged = True
                break
            Jm = np.zeros((3, 3))
            h = np.array([1e-6, 1e-7, 1e-7])
            for j in range(3):
                du = np.zeros(3)
                du[j] = h[j]
                apply(u + du)
                Jm[:, j] = (world_residual(sim)[2:] - r) / h[j]
            step = np.linalg.lstsq(Jm, -r, rcond=None)[0]
            # damp large steps (contacts switching on/off): backtrack on |r / scale|
            lim = np.array([0.02, 0.01, 0.01])
            step = np.clip(step, -lim, lim)
            r0 = np.linalg.norm(r / scale)
            for _ls in range(20):
                apply(u + step)
                if np.linalg.norm(world_residual(sim)[2:] / scale) < r0:
                    break
                step *= 0.5
            u = u + step
        apply(u)
        # horizontal load left for friction: raise the common bristle deflection by it
        Hh = world_residual(sim)[0:2]
        fn = sim.out[L.FN][:N_SUPPORTS]
        tot = float(np.sum(fn))
        if tot <= 0:
            raise RuntimeError("settle: the crane touches no support")
        if np.all(np.abs(Hh) < 1e-9 * mg):
            break
        z = x[L.Z].reshape(L.NC, 2)
        for i in range(N_SUPPORTS):
            if fn[i] > 0:
                z[i] += Hh / (lg[i, :, 2] * tot)
                if np.any(np.abs(z[i]) > lg[i, :, 0] / lg[i, :, 2]):
                    raise ValueError(
                        "settle: the site slope needs more friction than mu_s can give "
                        f"(bristle {z[i]} m > mu_s / sigma_0); the crane would slide"
                    )
            else:
                z[i] = 0.0
    return converged


def hold_pose(sim: Simulator) -> None:
    """Ideal drive holding the current joints: feed-forward = static joint load."""
    r = base_wrench(sim)
    d = sim.drive
    d[L.DRIVE_MODE] = L.DRIVE_IDEAL
    d[L.DRIVE_T0] = sim.x[L.T]
    for m, k in enumerate(L.DRIVEN):
        d[L.DRIVE_QREF.start + m] = sim.x[7 + k]
        d[L.DRIVE_QDREF.start + m] = 0.0
        d[L.DRIVE_TAUFF.start + m] = -r[6 + k]
    if d[L.DRIVE_TAUFF.stop - 1] > 0.0:
        d[L.DRIVE_TAUFF.stop - 1] = 0.0


def hydraulic_hold(sim: Simulator) -> None:
    """Hydraulic drive holding the settled pose: neutral spools, blocked chambers at the
    pressures that carry the static joint loads (the lower side at HOLD_BASE_PRESSURE),
    pump at full flow, the drum holding the rope's tension."""
    hyd = sim.params.hyd
    x = sim.x
    tau = sim.drive[L.DRIVE_TAUFF].copy()  # holding forces on q7, q8, q9, q13
    tension = max(0.0, -tau[3])
    x[L.LD] = x[7 + 6] - tension / hyd[H.H_ROPE_K]
    x[L.LDD] = 0.0
    x[L.XSP] = 0.0
    x[L.QP] = hyd[H.H_QMAX]
    x[L.EN] = 0.0
    x[L.PS] = hyd[H.H_PE]
    loads = (tau[0], tau[1], tau[2], tension)  # generalized force the actuator must give
    for j in range(4):
        o = H.H_ACT + H.HA_N * j
        A1, A2 = hyd[o], hyd[o + 1]
        _, B = H.actuator_kinematics(hyd, x, j)
        F = loads[j] / B  # actuator force (N) or motor torque / n ... per eq. 16/20
        if j == 3:
            F = -tension / B  # drum: B D_m (P1 - P2) = -T
        pb = HOLD_BASE_PRESSURE
        if H.is_motor(hyd, j):
            dp = F / A1
            P1, P2 = (pb + dp, pb) if dp >= 0 else (pb, pb - dp)
        elif F >= 0:
            P1, P2 = (F + pb * A2) / A1, pb
        else:
            P1, P2 = pb, (pb * A1 - F) / A2
        x[L.PCH.start + 2 * j] = P1
        x[L.PCH.start + 2 * j + 1] = P2
    sim.drive[:] = 0.0
    sim.drive[L.DRIVE_MODE] = L.DRIVE_HYDRAULIC


def static_payload_limit(
    sim: Simulator, swing: float, elevation: float, telescope: float, rope: float = 5.0, mode: str = "outriggers"
) -> float:
    """Static tipping payload (kg) of a pose: the payload that puts the machine's centre of
    mass on the edge of the support polygon (outrigger pads or wheels) with the base upright
    and rigid and the rope plumb (a hand moment balance, as a load-moment limiter makes it).
    inf when the hook hangs inside the polygon. The simulator's state is left unchanged."""
    saved = sim._snapshot()
    try:
        sim.reset(
            swing=swing, elevation=elevation, telescope=telescope, rope=rope, payload=0.0, mode=mode, settle=False
        )
        kinematics(sim.params, sim.x[L.Q], sim.work)
        m0 = center_of_mass(sim.params, 0.0, sim.work, sim._com)
        c0 = sim._com[:2].copy()
        hook = sim.work.p[7, :2].copy()
        idx = range(4) if mode == "outriggers" else range(4, 8)
        R0, p0 = sim.work.R[0], sim.work.p[0]
        pts = np.array([(p0 + R0 @ np.array(sim.model.supports[i].position))[:2] for i in idx])
    finally:
        sim._restore(saved)
    # the four points are the corners of a rectangle: order them counter-clockwise
    ctr = pts.mean(axis=0)
    pts = pts[np.argsort(np.arctan2(pts[:, 1] - ctr[1], pts[:, 0] - ctr[0]))]
    d = hook - c0
    lam = math.inf
    for k in range(len(pts)):
        a, b = pts[k], pts[(k + 1) % len(pts)]
        e = b - a
        n = np.array([-e[1], e[0]])  # inward normal (ccw)
        den = n @ d
        if den < 0:  # moving outwards across this edge
            lam = min(lam, (n @ (a - c0)) / den)
    if not math.isfinite(lam) or lam >= 1.0:
        return math.inf
    return float(m0 * lam / (1.0 - lam)) if lam > 0 else 0.0
