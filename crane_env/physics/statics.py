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
from crane_env.physics.base_statics import (  # noqa: F401 - re-exported
    _GEO_SIZE,
    _SUP_COLS,
    BRANCH_STEP_TILT,
    LIMIT_CAP,
    LIMIT_RTOL,
    SOLVE_TOL,
    STABLE_MINOR,
    START_TILT,
    BaseStatics,
    _bs_branch,
    _bs_direction,
    _bs_dq_dpayload,
    _bs_evaluate,
    _bs_solve,
    _jacobi3,
    _positive,
    _solve3,
    stiffness_is_positive,
)
from crane_env.physics.dynamics import crba, kinematics, rnea, rope_quaternion
from crane_env.physics.integrator import evaluate
from crane_env.physics.measures import center_of_mass
from crane_env.physics.model import N_SUPPORTS, ROPE_CHART_ROTATION
from crane_env.physics.rotations import axis_angle, rot_to_quat, rot_x

if TYPE_CHECKING:  # pragma: no cover
    from crane_env.physics.simulator import Simulator


class SlidingSlope(ValueError):
    """No static equilibrium: the site slope needs more friction than the supports' mu_s gives
    (the crane would slide), raised by :func:`settle`."""


#: lower chamber pressure of a blocked actuator at a settled start, Pa [assumed]
HOLD_BASE_PRESSURE = 1.0e6


def hang_rope(sim: Simulator) -> None:
    """Set the rope's spherical joint so the rope (z12) points along gravity (plumb), with no
    spin: the quaternion of R_9^12 whose angles in the simulator's chart (``rope_chart`` with
    Rx(ROPE_CHART_ROTATION) on frame 9, where z12 = (cos q10 sin q11, sin q10 sin q11, cos q11):
    polar angle q11 from the luff axis, azimuth q10 in the luffing plane) have q12 = 0.

    During a reset (``sim._rope_out``: the pose's rope, m) the hook may reach the ground: see
    :func:`rest_load`.
    """
    w = sim.work
    kinematics(sim.params, sim.x[L.Q], w)
    g = sim.params.gravity
    down = g / np.linalg.norm(g) if np.linalg.norm(g) > 0 else np.array([0.0, 0.0, -1.0])
    d = (w.R[3] @ rot_x(ROPE_CHART_ROTATION)).T @ down
    q10 = math.atan2(d[1], d[0])
    q11 = math.acos(max(-1.0, min(1.0, d[2])))
    sim.x[L.Q_ROPE] = rope_quaternion(q10, q11, 0.0, ROPE_CHART_ROTATION)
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
    x[L.IQHOIST] = min(rope, rest)
    touches = tip_height + x[L.IQHOIST] * down[2] < 0.0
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


# the base on its springs, in closed form: crane_env/physics/base_statics.py


def _base_pose(sim: Simulator):
    """The base pose (R_0^6, A) and settle's map u -> state (height, two tilts; rope plumb)."""
    x = sim.x
    kinematics(sim.params, x[L.Q], sim.work)
    R_nom = sim.work.R[0].copy()
    p_nom = x[L.Q_POS].copy()

    def apply(u):
        x[L.Q_POS] = p_nom + np.array([0.0, 0.0, u[0]])
        Rr = axis_angle(np.array([1.0, 0, 0]), u[1]) @ axis_angle(np.array([0, 1.0, 0]), u[2])
        x[L.Q_QUAT] = rot_to_quat(Rr @ R_nom)
        hang_rope(sim)

    return R_nom, p_nom, apply


def generalized_residual(sim: Simulator, u) -> np.ndarray:
    """The full model's base balance at the present state (set by settle's map at ``u``) as the
    forces conjugate to u: (F_z, M_x, M . Rx(u_1) e_y), world axes, moments about A."""
    r = base_wrench(sim)
    R = sim.work.R[0]
    f = R @ r[0:3]
    n = R @ r[3:6]
    return np.array([f[2], n[0], n[1] * math.cos(u[1]) + n[2] * math.sin(u[1])])


def base_stiffness(sim: Simulator, apply, u) -> np.ndarray:
    """The full model's base stiffness K = -dQ/du at u (central differences; leaves the state at
    u). Positive definite: a small change of height or tilt meets a restoring force."""
    K = np.zeros((3, 3))
    h = np.array([1e-6, 1e-7, 1e-7])
    for j in range(3):
        du = np.zeros(3)
        du[j] = h[j]
        apply(u + du)
        qp = generalized_residual(sim, u + du)
        apply(u - du)
        qm = generalized_residual(sim, u - du)
        K[:, j] = -(qp - qm) / (2.0 * h[j])
    apply(u)
    return K


def _friction_shares(sim: Simulator, weight_z: float) -> np.ndarray:
    """Friction force per newton of normal force at each support (8, 2) once settle's bristles
    carry the horizontal load: the present friction (bristles, from the outputs) plus the
    horizontal load still unbalanced, shared in proportion to the normal forces (which add up to
    ``weight_z``, the weight's component normal to the ground) as the bristle update shares it.
    Refreshes the outputs at the present state."""
    hh = world_residual(sim)[0:2]
    fn = sim.out[L.FN][:N_SUPPORTS]
    ft = sim.out[L.FT].reshape(L.NC, 2)[:N_SUPPORTS]
    out = np.zeros((N_SUPPORTS, 2))
    on = fn > 0.0
    out[on] = ft[on] / fn[on, None]
    return out - hh / weight_z


def _load_on_ground(sim: Simulator) -> bool:
    """Whether the hook or the boom tip presses on the ground (present outputs)."""
    fn = sim.out[L.FN]
    return bool(fn[L.IC_LOAD] > 0.0 or fn[L.IC_TIP] > 0.0)


def _full_newton(sim: Simulator, apply, u, scale, maxit: int = 40):
    """Newton on the full model's base balance from u (forward-difference Jacobian, steps
    clipped to 2 cm and 0.01 rad, backtracking on the scaled residual): settle's solver where the
    closed form lacks a contact (the hook or the boom tip on the ground). Returns (u, converged);
    u is the start where it does not converge."""
    h = np.array([1e-6, 1e-7, 1e-7])
    lim = np.array([0.02, 0.01, 0.01])
    u_start = np.array(u, dtype=float)
    for _ in range(maxit):
        apply(u)
        r = generalized_residual(sim, u)
        if np.all(np.abs(r) < 1e-9 * scale):
            return u, True
        Jm = np.zeros((3, 3))
        for j in range(3):
            du = np.zeros(3)
            du[j] = h[j]
            apply(u + du)
            Jm[:, j] = (generalized_residual(sim, u + du) - r) / h[j]
        step = np.clip(np.linalg.lstsq(Jm, -r, rcond=None)[0], -lim, lim)
        r0 = np.linalg.norm(r / scale)
        for _ls in range(20):
            apply(u + step)
            if np.linalg.norm(generalized_residual(sim, u + step) / scale) < r0:
                break
            step *= 0.5
        u = u + step
    apply(u)
    if np.all(np.abs(generalized_residual(sim, u)) < 1e-9 * scale):
        return u, True
    apply(u_start)
    return u_start, False


def settle(sim: Simulator) -> bool:
    """Static equilibrium of the base on its supports (height and two tilts); returns whether the
    crane stands: the equilibrium was found and is statically stable.

    The equilibrium is followed from the unloaded machine up to the payload along the branch of
    stable equilibria (:meth:`BaseStatics.branch`, a continuation in the payload on the closed-form
    base balance), then checked on the full model: its residual polished by Newton and its
    stiffness K = -dQ/du (:func:`base_stiffness`) positive definite, with at least three
    supports loaded. Positive definite K is the criterion of static stability (the potential has
    a minimum: every small change of height or tilt meets a restoring force); a base on one or
    two supports, or on a line of them, always has a direction without one (the rotation about
    that line lowers the centre of mass), so it also fails there: the support count only guards
    the finite differences against a support that is just lifting off. Where the branch ends
    below the payload (the static tipping limit of the compliant machine,
    :func:`static_payload_limit`) there is no stable start: the crane is left in the branch's
    last equilibrium, carrying the whole payload, and tips from there.

    Where the hook or the boom tip presses on the ground (a load set down, a rope longer than
    the tip is high) the closed form lacks that contact: the full model is solved by Newton
    instead (as before the continuation, no branch), then checked the same way; an equilibrium
    in which the rope would have to push the hook into the ground does not count (the drum can
    only pull: the crane would lean on a slack rope and tip).

    Friction holds any horizontal load (site slope): the bristles are set to the common
    deflection vector z = H / sum(sigma_0 F_n) over the loaded supports that carries it.
    """
    x = sim.x
    R_nom, p_nom, apply = _base_pose(sim)
    u = np.zeros(3)  # dz, rot about world x, rot about world y
    k_active = float(np.sum(sim.params.sup_kc[:N_SUPPORTS, 0] * sim.cfg[:N_SUPPORTS]))
    mg = (sim.model.total_mass_empty + x[L.PAYLOAD]) * np.linalg.norm(sim.params.gravity)
    scale = np.array([mg, mg * 3.0, mg * 3.0])
    u[0] = -1.5 * mg / k_active  # start with every support compressed
    payload = float(x[L.PAYLOAD])
    weight_z = -(sim.model.total_mass_empty + payload) * float(sim.params.gravity[2])
    reached = False
    lg = sim.params.lugre
    on_ground = False  # the hook or the boom tip on the ground: a contact the closed form lacks
    for _outer in range(6):
        apply(u)
        shares = _friction_shares(sim, weight_z)
        on_ground = on_ground or _load_on_ground(sim)
        if not on_ground:
            u, _, reached = BaseStatics(sim, R_nom, p_nom, shares).branch(payload, u)
            apply(u)
            world_residual(sim)
            on_ground = _load_on_ground(sim)
        if on_ground:
            u, reached = _full_newton(sim, apply, u, scale)
        apply(u)
        # horizontal load left for friction: raise the common bristle deflection by it
        Hh = world_residual(sim)[0:2]
        fn = sim.out[L.FN][:N_SUPPORTS]
        tot = float(np.sum(fn))
        if tot <= 0:
            raise RuntimeError("settle: the crane touches no support")
        if np.all(np.abs(Hh) < 1e-9 * mg):
            break
        # the base stands still, so every loaded support's bristle vector is the same z and the
        # friction sum_i sigma_0,i F_n,i z carries H (isotropic law: the bound is on |z|)
        z = x[L.Z].reshape(L.NC, 2)
        loaded = fn > 0
        stiff = float(np.sum(lg[:N_SUPPORTS, 0, 2] * fn * loaded))
        if not stiff > 0.0:  # no friction at the loaded supports (CraneModel.friction False, sigma_0 0)
            raise SlidingSlope(
                f"settle: a horizontal load of {float(np.linalg.norm(Hh)):.4g} N (a site slope) and the loaded "
                "supports have no friction to hold it (CraneModel.friction False or sigma_0 0); the crane would slide"
            )
        for i in range(N_SUPPORTS):
            if loaded[i]:
                z[i] += Hh / stiff
                if np.linalg.norm(z[i]) > lg[i, 0, 0] / lg[i, 0, 2]:
                    raise SlidingSlope(
                        "settle: the site slope needs more friction than mu_s can give "
                        f"(|bristle| {np.linalg.norm(z[i])} m > mu_s / sigma_0); the crane would slide"
                    )
            else:
                z[i] = 0.0
        if not reached:
            break
    if not reached:
        return False
    # polish on the full model (the closed form agrees with it to round-off: no step, as a rule)
    converged = False
    for _ in range(10):
        apply(u)
        r = generalized_residual(sim, u)
        if np.all(np.abs(r) < 1e-9 * scale):
            converged = True
            break
        try:
            u = u + np.linalg.solve(base_stiffness(sim, apply, u), r)
        except np.linalg.LinAlgError:
            break
    loaded = int(np.count_nonzero(sim.out[L.FN] > 0.0))  # supports, and the hook or tip on the ground
    # a rope can only pull: a crane leaning on a hook pressed into the ground does not stand
    pushes = -base_wrench(sim)[6 + L.DRIVEN[-1]] > 1e-9 * mg
    stable = converged and loaded >= 3 and not pushes and stiffness_is_positive(base_stiffness(sim, apply, u))
    world_residual(sim)  # outputs at the final state
    return stable


def hold_pose(sim: Simulator) -> None:
    """Ideal drive holding the current joints: feed-forward = static joint load."""
    r = base_wrench(sim)
    d = sim.drive
    d[L.DRIVE_MODE] = L.DRIVE_IDEAL
    d[L.DRIVE_T0] = sim.x[L.T]
    for m, k in enumerate(L.DRIVEN):
        d[L.DRIVE_QREF.start + m] = sim.x[L.Q_DRIVEN[m]]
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
    x[L.LD] = x[L.Q_HOIST] - tension / hyd[H.H_ROPE_K]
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
    sim: Simulator,
    swing: float,
    elevation: float,
    telescope: float,
    rope: float = 5.0,
    mode: str = "outriggers",
    compliant: bool = True,
) -> float:
    """Static tipping payload (kg) of a pose (rope plumb, joints held, the simulator's model,
    ground and gravity). The simulator's state is left unchanged.

    ``compliant`` (default): the largest payload with which the crane stands on its
    Kelvin-Voigt supports, the end of the branch of stable equilibria that grows from the
    unloaded machine (:meth:`BaseStatics.branch`, to ``LIMIT_RTOL``): what :func:`settle` finds
    settled. The base sinks and tilts towards the load, which moves the load and the machine's
    centre of mass outwards; on the soft tyres the tilt can grow without bound well before the
    centre of mass reaches the polygon's edge. inf if the crane stands with ``LIMIT_CAP`` times
    the model's largest payload; 0 if the unloaded crane does not stand. On a sloped site the
    friction carries the downhill load in proportion to the support forces.

    ``compliant=False``: the rigid hand moment balance a load-moment chart shows: the payload
    that puts the machine's centre of mass on the edge of the support polygon (outrigger pads or
    wheels) with the base upright and rigid; inf when the hook hangs inside the polygon. On a
    sloped site the points are carried along the (tilted) gravity onto the ground, so that the
    balance is the moments of the weights about the edge and the rope's length (the hook hangs
    along gravity) does not enter.
    """
    saved = sim._snapshot()
    try:
        sim.reset(
            swing=swing, elevation=elevation, telescope=telescope, rope=rope, payload=0.0, mode=mode, settle=False
        )
        if not compliant:
            return _rigid_payload_limit(sim, mode)
        R_nom, p_nom, apply = _base_pose(sim)
        apply(np.zeros(3))
        weight_z = -sim.model.total_mass_empty * float(sim.params.gravity[2])
        model = BaseStatics(sim, R_nom, p_nom, _friction_shares(sim, weight_z))
        cap = LIMIT_CAP * sim.model.geometry.max_payload
        mg = model.weight0
        k_active = float(np.sum(sim.params.sup_kc[:N_SUPPORTS, 0] * sim.cfg[:N_SUPPORTS]))
        _, m, reached = model.branch(cap, np.array([-1.5 * mg / k_active, 0.0, 0.0]))
    finally:
        sim._restore(saved)
    if reached:
        return math.inf
    return max(0.0, float(m))


def _rigid_payload_limit(sim: Simulator, mode: str) -> float:
    """The rigid hand balance of :func:`static_payload_limit` (the simulator reset to the pose,
    unsettled, no payload)."""
    kinematics(sim.params, sim.x[L.Q], sim.work)
    m0 = center_of_mass(sim.params, 0.0, sim.work, sim._com)
    g = sim.params.gravity

    def ground(p):
        """p (m, world) carried along gravity onto the ground plane z = 0: where its weight's
        line of action meets the ground (straight down on level ground; on a slope, with g
        tilted, the balance about an edge in the ground is the balance of these points)."""
        return p[:2] - (p[2] / g[2]) * g[:2]

    c0 = ground(sim._com.copy())
    # the payload hangs at the hook block's centre of gravity, as in the dynamics
    # (``dynamics.spatial_inertias``) and ``center_of_mass``: the frame-13 origin on the reference crane
    hook = ground(sim.work.p[7] + sim.work.R[7] @ sim.params.body_com[7])
    idx = range(4) if mode == "outriggers" else range(4, 8)
    R0, p0 = sim.work.R[0], sim.work.p[0]
    pts = np.array([ground(p0 + R0 @ np.array(sim.model.supports[i].position)) for i in idx])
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
