"""Rigid-body dynamics of the 13-DoF chain (paper eq. 1): kinematics, CRBA and RNEA.

The paper builds M, C and G of ``tau = M(q) qdd + C(q, qd) + G(q) + J^T F`` for a fixed-base
serial chain of 13 one-DoF joints (five virtual base links, the crane, four virtual rope links).
Here the same chain is modelled with a *free-flyer* base (position + unit quaternion, as
Pinocchio and MuJoCo do) so the dynamics stay regular through a complete overturn (the paper's
Y-X-Z Euler set q4..q6 locks at 90 degrees of roll); the paper's q1..q6 are computed from the
pose for output (:mod:`crane_env.physics.measures`).

The rope's three revolute joints q10, q11, q12 (an Euler-angle chart of the rope frame 12 in
the boom-tip frame 9) are likewise one *spherical* joint (Pinocchio's JointModelSpherical): its
configuration is a unit quaternion of R_9^12, its three velocities the rope frame's angular
velocity in its own axes. Any set of three angles locks somewhere (the paper's chart with the
rope along the boom axis, the rotated chart of ``model.ROPE_CHART_ROTATION`` with the rope
along the luff axis), and an empty hook pumped by the slew reaches the lock: the angle rates
then diverge and the step creates energy. The quaternion has no such configuration. The paper's
q10..q12 are computed from it for output (``rope_chart``; ``Simulator.q``).

Algorithms, in spatial (6D, Plucker) algebra with every vector in world coordinates about the
world origin (Featherstone, *Rigid Body Dynamics Algorithms*, 2008, sections 2.x and 5.3):

- ``kinematics``: body poses and joint motion subspaces S (ch. 4), world frame.
- ``crba``: composite-rigid-body algorithm for the full symmetric M(q) (ch. 6). In world
  coordinates the composite inertias are plain sums.
- ``rnea``: recursive Newton-Euler for the bias C(q, qd) + G(q) (ch. 5), gravity entering as a
  base acceleration of -g.

Spatial vectors are (angular; linear): motion (omega; v_O), force (n_O; f), with v_O the
velocity of the body point at the world origin.

Symbols: q (15,) configuration (``state.Q_FIELDS``), v (13,) velocity, M (13, 13) kg and kg m^2
(mixed), b (13,) N and N m. Bodies 0..7 are DH frames 6..13; velocity index 0..5 is the base,
6 + k is joint 7 + k (the rope's columns 9, 10, 11 are its frame's axes x12, y12, z12, all
moving bodies 4..7: frames 10, 11 and 12 share the rope's pose).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from crane_env.physics._jit import njit
from crane_env.physics.state import IB_TIP, IQARM, IQHOIST, IQROPE, NB, NC, NCOUNT, NV, NVE, NX, VROPE

#: body of frame 10, the first of the rope's spherical joint (frames 10, 11, 12 share its pose)
IB_ROPE = IB_TIP + 1


class Work(NamedTuple):
    """Preallocated work buffers, so the physics step allocates nothing (Pinocchio's Data)."""

    R: np.ndarray  # (8, 3, 3) body rotations, world
    p: np.ndarray  # (8, 3) frame origins, world, m
    Sm: np.ndarray  # (13, 6) motion subspace columns, world spatial
    Ib: np.ndarray  # (8, 6, 6) body spatial inertias, world
    Ic: np.ndarray  # (8, 6, 6) composite inertias
    M: np.ndarray  # (14, 14): M(q) of eq. 1 (13, 13) plus the winch drum's mass
    A: np.ndarray  # (14, 14) iteration matrix M + dt D + dt^2 K (+ hydraulic stiffness)
    b: np.ndarray  # (14,) bias
    rhs: np.ndarray  # (14,)
    Vb: np.ndarray  # (8, 6) body spatial velocities
    Ab: np.ndarray  # (8, 6) body spatial accelerations
    Fb: np.ndarray  # (8, 6) body spatial forces
    Jc: np.ndarray  # (9, 3, 13) point Jacobian of each contact
    Qc: np.ndarray  # (14,) generalized external and drive force
    D: np.ndarray  # (14, 14) -d(force)/d(v)
    K: np.ndarray  # (14, 14) -d(force)/d(q), velocity coordinates
    cpos: np.ndarray  # (9, 3) contact points, world
    cvel: np.ndarray  # (9, 3) contact point velocities
    dv: np.ndarray  # (14,)
    vel: np.ndarray  # (14,) solver velocity: v and the drum rate
    hc: np.ndarray  # (8, 6) per chamber (hydraulics): h / (1 - h g_P), g, beta/V, coupling, net inflow, V/beta
    mask: np.ndarray  # (10,) contact active set of the step: -1 by geometry, 0 open, 1 closed
    gap: np.ndarray  # (10, 2) per contact: compression y - z_P (m) and ground rate y' (m/s)
    xp: np.ndarray  # (NX,) the step's predicted state, where the forces are linearised
    counts: np.ndarray  # (NCOUNT,) the integrator's event counters (state.EVENT_COUNTS)
    energy: np.ndarray  # (4,) energy check of the last control call (integrator.energy_check): drive work, J;
    # its sum of magnitudes, J; the energy created beyond it, J; the tolerance, J
    xs: np.ndarray  # (NX,) the state at the start of the control call (integrator.advance restores it
    # after a non-finite step)
    dqh: np.ndarray  # (14,) the stiffness term's position increment h v + alpha dq_prev of a solve
    # pass (integrator._solve), velocity coordinates


def make_work() -> Work:
    """Allocate a fresh set of work buffers."""
    return Work(
        np.zeros((NB, 3, 3)),
        np.zeros((NB, 3)),
        np.zeros((NV, 6)),
        np.zeros((NB, 6, 6)),
        np.zeros((NB, 6, 6)),
        np.zeros((NVE, NVE)),
        np.zeros((NVE, NVE)),
        np.zeros(NVE),
        np.zeros(NVE),
        np.zeros((NB, 6)),
        np.zeros((NB, 6)),
        np.zeros((NB, 6)),
        np.zeros((NC, 3, NV)),
        np.zeros(NVE),
        np.zeros((NVE, NVE)),
        np.zeros((NVE, NVE)),
        np.zeros((NC, 3)),
        np.zeros((NC, 3)),
        np.zeros(NVE),
        np.zeros(NVE),
        np.zeros((8, 6)),
        np.full(NC, -1.0),
        np.zeros((NC, 2)),
        np.zeros(NX),
        np.zeros(NCOUNT),
        np.zeros(4),
        np.zeros(NX),
        np.zeros(NVE),
    )


# --------------------------------------------------------------------------- small helpers
@njit
def quat_rotation(w, x, y, z):
    """The rotation matrix of the quaternion (w, x, y, z), taken as unit, as nine scalars,
    row-major."""
    return (
        1 - 2 * (y * y + z * z),
        2 * (x * y - w * z),
        2 * (x * z + w * y),
        2 * (x * y + w * z),
        1 - 2 * (x * x + z * z),
        2 * (y * z - w * x),
        2 * (x * z - w * y),
        2 * (y * z + w * x),
        1 - 2 * (x * x + y * y),
    )


@njit
def quat_rotation_normalised(qw, qx, qy, qz):
    """The rotation matrix of the quaternion (w, x, y, z), normalised first, as nine scalars,
    row-major."""
    n = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    return quat_rotation(qw * n, qx * n, qy * n, qz * n)


@njit
def rope_chart(qw, qx, qy, qz, pre):
    """The rope's three angles (q10, q11, q12), rad, of the spherical joint's quaternion
    (R_9^12) in the chart of Table 1's rows 10-12 after a fixed Rx(pre) on frame 9:
    Rx(pre)^T R_9^12 = Rz(q10) Rx(-pi/2) Rz(q11) Rx(pi/2) Rz(q12). pre = 0 is the paper's chart
    (q10 about the boom axis, q11 the rope's polar angle from it), pre =
    ``model.ROPE_CHART_ROTATION`` the chart the simulator used before the quaternion (q10 the
    in-plane swing, q11 = pi/2 + the out-of-plane sway). z12 in the turned frame is (cos q10 sin
    q11, sin q10 sin q11, cos q11): q11 = acos in [0, pi], q10 and q12 atan2 in (-pi, pi]. Output
    only (the chart locks where sin q11 = 0: q10 + q12 is then reported with q12 from the rest).
    """
    r = quat_rotation_normalised(qw, qx, qy, qz)
    c, s = math.cos(pre), math.sin(pre)
    # R = Rx(pre)^T R_9^12: rows 1, 2 mix
    r00, r02 = r[0], r[2]
    r10, r12 = c * r[3] + s * r[6], c * r[5] + s * r[8]
    r20, r22 = -s * r[3] + c * r[6], -s * r[5] + c * r[8]
    q11 = math.acos(max(-1.0, min(1.0, r22)))
    if math.hypot(r02, r12) > 1e-12:
        q10 = math.atan2(r12, r02)
    else:
        q10 = 0.0
    c10, s10, c11, s11 = math.cos(q10), math.sin(q10), math.cos(q11), math.sin(q11)
    # Rz(q12) = M^T R with M = Rz(q10) Rx(-pi/2) Rz(q11) Rx(pi/2): columns 0, 1 of M
    rs00 = c10 * c11 * r00 + s10 * c11 * r10 - s11 * r20
    rs10 = -s10 * r00 + c10 * r10
    q12 = math.atan2(rs10, rs00)
    return q10, q11, q12


def rope_quaternion(q10: float, q11: float, q12: float, pre: float = 0.0) -> np.ndarray:
    """The spherical joint's quaternion (w, x, y, z; w >= 0) of the rope angles in the chart of
    ``rope_chart`` (its inverse, Python layer): R_9^12 = Rx(pre) Rz(q10) Rx(-pi/2) Rz(q11)
    Rx(pi/2) Rz(q12)."""
    from crane_env.physics.rotations import rot_to_quat, rot_x, rot_z

    R = rot_x(pre) @ rot_z(q10) @ rot_x(-0.5 * math.pi) @ rot_z(q11) @ rot_x(0.5 * math.pi) @ rot_z(q12)
    return rot_to_quat(R)


@njit
def quat_to_rot(qw, qx, qy, qz, R):
    """Rotation matrix of the quaternion (w, x, y, z), normalised first, written into R (3, 3)."""
    r = quat_rotation_normalised(qw, qx, qy, qz)
    R[0, 0], R[0, 1], R[0, 2] = r[0], r[1], r[2]
    R[1, 0], R[1, 1], R[1, 2] = r[3], r[4], r[5]
    R[2, 0], R[2, 1], R[2, 2] = r[6], r[7], r[8]


@njit
def body_point(w, body, r):
    """World position (m) of the point with coordinates r (3,) in body ``body``'s frame:
    p + R r (needs ``kinematics``)."""
    Rb = w.R[body]
    return (
        w.p[body, 0] + Rb[0, 0] * r[0] + Rb[0, 1] * r[1] + Rb[0, 2] * r[2],
        w.p[body, 1] + Rb[1, 0] * r[0] + Rb[1, 1] * r[1] + Rb[1, 2] * r[2],
        w.p[body, 2] + Rb[2, 0] * r[0] + Rb[2, 1] * r[1] + Rb[2, 2] * r[2],
    )


@njit
def body_index_of_velocity(i):
    """Innermost body moved by velocity index i (0..5 base, 6 + k joint of body k + 1; the
    rope's three columns VROPE..VROPE + 2 all move body IB_ROPE, frame 10, and those after it)."""
    if i < 6:
        return 0
    if i >= VROPE and i < VROPE + 3:
        return IB_ROPE
    return i - 5


# --------------------------------------------------------------------------- kinematics
@njit
def kinematics(prm, q, w):
    """Forward kinematics of the chain: w.R, w.p (body poses) and w.Sm (motion subspaces).

    DH rows of links 7, 8, 9 and 13 (Table 1): T = Rz(theta) Tz(d) Tx(a) Rx(alpha), the joint
    variable added to theta (revolute) or d (prismatic); joint k moves about/along z of its
    parent frame. The rope's three revolute joints 10, 11, 12 are one spherical joint at the
    boom tip: R_9^12 = R(quaternion q[IQROPE:IQROPE + 4]), frames 10, 11 and 12 share that pose
    and the tip's origin (the rows 10-12 of Table 1 are pure rotations; their angles only
    define the paper's chart, ``rope_chart``). Its three motion-subspace columns are the rope
    frame's own axes x12, y12, z12 through the tip (velocity VROPE + a: the rope frame's
    angular velocity in its own axes), so no configuration is singular.
    """
    R = w.R
    p = w.p
    quat_to_rot(q[3], q[4], q[5], q[6], R[0])
    p[0, 0] = q[0]
    p[0, 1] = q[1]
    p[0, 2] = q[2]
    for k in range(7):
        if k == 3:
            _rope_kinematics(q, w)
            continue
        if k == 4 or k == 5:
            continue
        qk = q[IQARM + k] if k < 3 else q[IQHOIST]
        th = prm.dh[k, 0]
        d = prm.dh[k, 1]
        if prm.jtype[k] == 0:
            th += qk
        else:
            d += qk
        a = prm.dh[k, 2]
        al = prm.dh[k, 3]
        ct, st = math.cos(th), math.sin(th)
        ca, sa = math.cos(al), math.sin(al)
        # local rotation E = Rz(th) Rx(al), translation t = (a ct, a st, d)
        e00, e01, e02 = ct, -st * ca, st * sa
        e10, e11, e12 = st, ct * ca, -ct * sa
        e20, e21, e22 = 0.0, sa, ca
        t0, t1, t2 = a * ct, a * st, d
        Rp = R[k]
        ux = uy = uz = 0.0
        for r in range(3):
            # row r of the parent frame; each row of the child's frame needs only that row
            a0, a1, a2 = Rp[r, 0], Rp[r, 1], Rp[r, 2]
            p[k + 1, r] = p[k, r] + a0 * t0 + a1 * t1 + a2 * t2
            R[k + 1, r, 0] = a0 * e00 + a1 * e10 + a2 * e20
            R[k + 1, r, 1] = a0 * e01 + a1 * e11 + a2 * e21
            R[k + 1, r, 2] = a0 * e02 + a1 * e12 + a2 * e22
            # motion subspace of joint k: axis u = z of the parent frame through its origin o
            if r == 0:
                ux = a2
            elif r == 1:
                uy = a2
            else:
                uz = a2
        S = w.Sm[6 + k]
        if prm.jtype[k] == 0:
            ox, oy, oz = p[k, 0], p[k, 1], p[k, 2]
            S[0], S[1], S[2] = ux, uy, uz
            S[3] = oy * uz - oz * uy
            S[4] = oz * ux - ox * uz
            S[5] = ox * uy - oy * ux
        else:
            S[0], S[1], S[2] = 0.0, 0.0, 0.0
            S[3], S[4], S[5] = ux, uy, uz
    # base columns: v[0:3] linear velocity of A in frame 6, v[3:6] angular velocity in frame 6
    R0 = R[0]
    px, py, pz = p[0, 0], p[0, 1], p[0, 2]
    for i in range(3):
        S = w.Sm[i]
        S[0], S[1], S[2] = 0.0, 0.0, 0.0
        S[3], S[4], S[5] = R0[0, i], R0[1, i], R0[2, i]
        S = w.Sm[3 + i]
        wx, wy, wz = R0[0, i], R0[1, i], R0[2, i]
        S[0], S[1], S[2] = wx, wy, wz
        # v_O = v_A + omega x (O - A) = p_A x omega
        S[3] = py * wz - pz * wy
        S[4] = pz * wx - px * wz
        S[5] = px * wy - py * wx


@njit
def _rope_kinematics(q, w):
    """The rope's spherical joint: R_12 = R_9 R(quaternion), frames 10-12 at the tip's origin;
    motion subspace columns VROPE + a = (u_a; o x u_a), u_a the rope frame's axis a (world),
    o the boom tip."""
    R = w.R
    p = w.p
    r = quat_rotation_normalised(q[IQROPE], q[IQROPE + 1], q[IQROPE + 2], q[IQROPE + 3])
    R9 = R[IB_TIP]
    Rr = R[IB_ROPE + 2]
    for i in range(3):
        a0, a1, a2 = R9[i, 0], R9[i, 1], R9[i, 2]
        Rr[i, 0] = a0 * r[0] + a1 * r[3] + a2 * r[6]
        Rr[i, 1] = a0 * r[1] + a1 * r[4] + a2 * r[7]
        Rr[i, 2] = a0 * r[2] + a1 * r[5] + a2 * r[8]
    ox, oy, oz = p[IB_TIP, 0], p[IB_TIP, 1], p[IB_TIP, 2]
    for b in range(IB_ROPE, IB_ROPE + 3):
        p[b, 0], p[b, 1], p[b, 2] = ox, oy, oz
        if b != IB_ROPE + 2:
            for i in range(3):
                for j in range(3):
                    R[b, i, j] = Rr[i, j]
    for a in range(3):
        S = w.Sm[VROPE + a]
        ux, uy, uz = Rr[0, a], Rr[1, a], Rr[2, a]
        S[0], S[1], S[2] = ux, uy, uz
        S[3] = oy * uz - oz * uy
        S[4] = oz * ux - ox * uz
        S[5] = ox * uy - oy * ux


@njit
def spatial_inertias(prm, payload, w):
    """World-frame spatial inertia of each body about the world origin, and the composites.

    I_O = [[I_c + m [c]x [c]x^T, m [c]x], [m [c]x^T, m 1]] with c the world CoG. The payload
    (kg) is a point mass at the hook block's CoG (body 7, frame 13; the frame's origin on the
    reference crane).
    """
    for bi in range(NB):
        m = prm.body_mass[bi]
        if bi == NB - 1:
            m += payload
        I = w.Ib[bi]
        if m == 0.0:
            for r in range(6):
                for c in range(6):
                    I[r, c] = 0.0
            continue
        Rb = w.R[bi]
        cx, cy, cz = body_point(w, bi, prm.body_com[bi])  # world CoG
        Il = prm.body_inertia[bi]
        # Iw = R Il R^T
        for r in range(3):
            for c in range(3):
                s = 0.0
                for a in range(3):
                    for b in range(3):
                        s += Rb[r, a] * Il[a, b] * Rb[c, b]
                I[r, c] = s
        # + m [c]x [c]x^T = m (|c|^2 1 - c c^T)
        cc = cx * cx + cy * cy + cz * cz
        cv = (cx, cy, cz)
        for r in range(3):
            for c in range(3):
                I[r, c] += m * ((cc if r == c else 0.0) - cv[r] * cv[c])
        # m [c]x (upper right) and its transpose
        I[0, 3], I[0, 4], I[0, 5] = 0.0, -m * cz, m * cy
        I[1, 3], I[1, 4], I[1, 5] = m * cz, 0.0, -m * cx
        I[2, 3], I[2, 4], I[2, 5] = -m * cy, m * cx, 0.0
        for r in range(3):
            for c in range(3):
                I[3 + c, r] = I[r, 3 + c]
        for r in range(3):
            for c in range(3):
                I[3 + r, 3 + c] = m if r == c else 0.0
    # composites: Ic[b] = sum_{j >= b} Ib[j] (a serial chain)
    for r in range(6):
        for c in range(6):
            w.Ic[NB - 1, r, c] = w.Ib[NB - 1, r, c]
    for bi in range(NB - 2, -1, -1):
        for r in range(6):
            for c in range(6):
                w.Ic[bi, r, c] = w.Ib[bi, r, c] + w.Ic[bi + 1, r, c]


@njit
def crba(w):
    """Composite-rigid-body algorithm (Featherstone 2008, ch. 6): the full symmetric M (13, 13)
    into w.M[:13, :13] (the drum row/column is the drive's business).

    Needs ``kinematics`` and ``spatial_inertias`` first. M_ij = S_i^T Ic[body(max(i, j))] S_j.
    """
    for j in range(NV):
        bj = body_index_of_velocity(j)
        Ic = w.Ic[bj]
        Sj = w.Sm[j]
        # F = Ic S_j, the composite body's spatial force for a unit rate of joint j
        f0 = _row_dot6(Ic, 0, Sj)
        f1 = _row_dot6(Ic, 1, Sj)
        f2 = _row_dot6(Ic, 2, Sj)
        f3 = _row_dot6(Ic, 3, Sj)
        f4 = _row_dot6(Ic, 4, Sj)
        f5 = _row_dot6(Ic, 5, Sj)
        for i in range(j + 1):
            Si = w.Sm[i]
            s = 0.0
            s += Si[0] * f0
            s += Si[1] * f1
            s += Si[2] * f2
            s += Si[3] * f3
            s += Si[4] * f4
            s += Si[5] * f5
            w.M[i, j] = s
            w.M[j, i] = s


@njit
def _row_dot6(A, r, v):
    """sum_c A[r, c] v[c] over six columns, summed in column order from 0.0."""
    s = 0.0
    for c in range(6):
        s += A[r, c] * v[c]
    return s


@njit
def _cross_motion(v, m):
    """The spatial motion cross product v x m as six scalars:
    (w; u) x (mw; mu) = (w x mw; u x mw + w x mu)."""
    return (
        v[1] * m[2] - v[2] * m[1],
        v[2] * m[0] - v[0] * m[2],
        v[0] * m[1] - v[1] * m[0],
        v[4] * m[2] - v[5] * m[1] + v[1] * m[5] - v[2] * m[4],
        v[5] * m[0] - v[3] * m[2] + v[2] * m[3] - v[0] * m[5],
        v[3] * m[1] - v[4] * m[0] + v[0] * m[4] - v[1] * m[3],
    )


@njit
def rnea(prm, v, qdd, gravity_on, w, tau):
    """Recursive Newton-Euler (Featherstone 2008, ch. 5) in world coordinates.

    tau = M(q) qdd + C(q, v) + G(q), written into ``tau`` (13,); with qdd = 0 it is the bias.
    Needs ``kinematics`` and ``spatial_inertias`` first. Gravity (prm.gravity, m/s^2) enters
    as a base acceleration of -g when ``gravity_on``. The base's S is constant in body
    coordinates, so its spatial-acceleration term dS/dt v vanishes (V x V = 0).
    """
    for bi in range(NB):
        Vb = w.Vb[bi]
        Ab = w.Ab[bi]
        if bi == 0:
            for r in range(6):
                Vb[r] = 0.0
                Ab[r] = 0.0
            if gravity_on:
                Ab[3] = -prm.gravity[0]
                Ab[4] = -prm.gravity[1]
                Ab[5] = -prm.gravity[2]
            for i in range(6):
                Si = w.Sm[i]
                for r in range(6):
                    Vb[r] += Si[r] * v[i]
                    Ab[r] += Si[r] * qdd[i]
        elif bi == IB_ROPE:
            # the spherical joint: its columns are fixed in the rope frame, so the joint's
            # velocity vJ = sum_a S_a v_a turns with the child: a = a_parent + S qdd + V x vJ
            # with V = V_parent + vJ, i.e. V_parent x vJ (Pinocchio's JointModelSpherical:
            # S constant in the child frame, c_J = 0)
            for r in range(6):
                vj = 0.0
                aj = 0.0
                for a in range(3):
                    vj += w.Sm[VROPE + a, r] * v[VROPE + a]
                    aj += w.Sm[VROPE + a, r] * qdd[VROPE + a]
                Ab[r] = w.Ab[bi - 1, r] + aj
                Vb[r] = vj  # vJ for now
            cross = _cross_motion(w.Vb[bi - 1], Vb)
            for r in range(6):
                Ab[r] += cross[r]
                Vb[r] += w.Vb[bi - 1, r]
        elif bi == IB_ROPE + 1 or bi == IB_ROPE + 2:  # frames 11, 12: the rope frame's motion
            for r in range(6):
                Vb[r] = w.Vb[IB_ROPE, r]
                Ab[r] = w.Ab[IB_ROPE, r]
        else:
            j = bi + 5
            Sj = w.Sm[j]
            for r in range(6):
                Vb[r] = w.Vb[bi - 1, r] + Sj[r] * v[j]
            cross = _cross_motion(Vb, Sj)
            for r in range(6):
                Ab[r] = w.Ab[bi - 1, r] + Sj[r] * qdd[j] + cross[r] * v[j]
        # f = I a + v x* (I v)
        I = w.Ib[bi]
        Fb = w.Fb[bi]
        h0 = h1 = h2 = h3 = h4 = h5 = 0.0
        for r in range(6):
            s = 0.0
            hs = 0.0
            for c in range(6):
                s += I[r, c] * Ab[c]
                hs += I[r, c] * Vb[c]
            Fb[r] = s
            if r == 0:
                h0 = hs
            elif r == 1:
                h1 = hs
            elif r == 2:
                h2 = hs
            elif r == 3:
                h3 = hs
            elif r == 4:
                h4 = hs
            else:
                h5 = hs
        # (w; u) x* (n; f) = (w x n + u x f; w x f)
        wx, wy, wz, ux, uy, uz = Vb[0], Vb[1], Vb[2], Vb[3], Vb[4], Vb[5]
        Fb[0] += wy * h2 - wz * h1 + uy * h5 - uz * h4
        Fb[1] += wz * h0 - wx * h2 + uz * h3 - ux * h5
        Fb[2] += wx * h1 - wy * h0 + ux * h4 - uy * h3
        Fb[3] += wy * h5 - wz * h4
        Fb[4] += wz * h3 - wx * h5
        Fb[5] += wx * h4 - wy * h3
    # backward pass: composite forces, projected on each joint
    for bi in range(NB - 1, 0, -1):
        for r in range(6):
            w.Fb[bi - 1, r] += w.Fb[bi, r]
        if bi == IB_ROPE + 1 or bi == IB_ROPE + 2:
            continue  # the rope's columns are projected at its first frame, on all of it
        if bi == IB_ROPE:
            for a in range(3):
                Sj = w.Sm[VROPE + a]
                s = 0.0
                for r in range(6):
                    s += Sj[r] * w.Fb[bi, r]
                tau[VROPE + a] = s
            continue
        j = bi + 5
        Sj = w.Sm[j]
        s = 0.0
        for r in range(6):
            s += Sj[r] * w.Fb[bi, r]
        tau[j] = s
    for i in range(6):
        Si = w.Sm[i]
        s = 0.0
        for r in range(6):
            s += Si[r] * w.Fb[0, r]
        tau[i] = s


@njit
def point_jacobian(w, body, px, py, pz, J):
    """World linear-velocity Jacobian (3, 13) of the world point P fixed on ``body``.

    Column i = v_O,i + omega_i x P for the velocity indices that move the body, 0 elsewhere.
    """
    for i in range(NV):
        if body_index_of_velocity(i) <= body:
            S = w.Sm[i]
            J[0, i] = S[3] + S[1] * pz - S[2] * py
            J[1, i] = S[4] + S[2] * px - S[0] * pz
            J[2, i] = S[5] + S[0] * py - S[1] * px
        else:
            J[0, i] = 0.0
            J[1, i] = 0.0
            J[2, i] = 0.0


@njit
def cholesky_solve(A, b, x):
    """Solve A x = b for symmetric positive definite A (n, n) in place (A is overwritten).

    Returns False when A is not positive definite. Hand-written so the step allocates nothing.
    """
    n = A.shape[0]
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        A[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / d
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= A[i, k] * x[k]
        x[i] = s / A[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= A[k, i] * x[k]
        x[i] = s / A[i, i]
    return True


@njit
def kinetic_energy(w, v):
    """0.5 v^T M v, J (needs ``crba``)."""
    e = 0.0
    for i in range(NV):
        for j in range(NV):
            e += v[i] * w.M[i, j] * v[j]
    return 0.5 * e


@njit
def potential_energy(prm, payload, w):
    """Gravitational potential -sum m g . c, J (needs ``kinematics``)."""
    e = 0.0
    for bi in range(NB):
        m = prm.body_mass[bi] + (payload if bi == NB - 1 else 0.0)
        if m == 0.0:
            continue
        c = body_point(w, bi, prm.body_com[bi])  # world CoG
        for r in range(3):
            e -= m * prm.gravity[r] * c[r]
    return e
