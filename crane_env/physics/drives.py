"""The drive's forces on the joints, and the joints' end stops (a stage of the physics step,
:mod:`crane_env.physics.integrator`).

Drive modes (``drive[DRIVE_MODE]``, :mod:`crane_env.physics.state`): 0 passive (no joint
forces), 1 the *ideal* drive (a stiff PD servo on q7, q8, q9, q13), 2 hydraulic (the
actuators' forces come from :func:`crane_env.physics.hydraulics.hydraulic_forces`; here only
the elastic rope between the winch drum and the hook, and the drum's inertia).

Each function adds its generalized force to ``w.Qc`` and, with ``implicit``, its linearisation
to ``w.D`` (= -d(force)/dv) and ``w.K`` (= -d(force)/dq) for the linearly implicit step.
"""

from __future__ import annotations

from crane_env.physics._jit import njit
from crane_env.physics.hydraulic_model import H_ACT, H_DRUM_M, H_ROPE_C, H_ROPE_K, H_VIDX, HA_INERTIA
from crane_env.physics.state import (
    DRIVE_HYDRAULIC,
    DRIVE_IDEAL,
    DRIVE_MODE,
    DRIVE_T0,
    DRIVEN,
    IDQDREF,
    IDQREF,
    IDTAUFF,
    ILD,
    ILDD,
    IQHOIST,
    ITAU,
    IV,
    Q_DRIVEN,
    QI_OF_V,
    ROPE_TENSION,
)


@njit
def drive_forces(prm, x, drive, tref, w, out, implicit):
    """Generalized forces of the drive on q7, q8, q9, q13 into w.Qc (and out[TAU_DRIVE]).

    Mode 1, the *ideal* drive: tau = kp (q_ref(tref) - q) + kd (qd_ref - qd) + tau_ff with
    q_ref(t) = q_ref0 + qd_ref (t - t0). The rope (q13) can only pull: a positive tau13 would
    push the hook away and is cut to zero (slack rope). The rope tension is -tau13 (N).
    Mode 0: passive, no forces.
    """
    out[ROPE_TENSION] = 0.0
    for m in range(4):
        out[ITAU + m] = 0.0
    if drive[DRIVE_MODE] == DRIVE_HYDRAULIC:
        _rope(prm, x, w, out, implicit)
        return
    if drive[DRIVE_MODE] != DRIVE_IDEAL:
        return
    for m in range(4):
        vi = 6 + DRIVEN[m]
        tau, cut = servo_force(prm, x, drive, m, tref)
        if not cut and implicit:
            w.D[vi, vi] += prm.servo[m, 1]
            w.K[vi, vi] += prm.servo[m, 0]
        w.Qc[vi] += tau
        out[ITAU + m] = tau
    out[ROPE_TENSION] = -out[ITAU + 3]


@njit
def servo_force(prm, x, drive, m, tref):
    """The ideal drive's force on driven joint m (0-3: q7, q8, q9, q13) at the state x and the
    reference time tref (s), N or N m, and whether the rope's slack cut it to zero.

    The references of the boom, the telescope and the rope (m = 1-3) stop at the ends of the
    joint's range (``prm.limits``, the end stops' positions), with their rate: a servo whose
    reference ran on past a stop would push the joint into it, to the stiffness-weighted balance
    of the reference and the stop (the telescope 2.3 m beyond its end with its reference 8 m past
    it: 8 m x 2e8 / (2e8 + 5e8) N/m)."""
    kp = prm.servo[m, 0]
    kd = prm.servo[m, 1]
    vi = 6 + DRIVEN[m]
    qdref = drive[IDQDREF + m]
    qref = drive[IDQREF + m] + qdref * (tref - drive[DRIVE_T0])
    if m > 0:
        lo, hi = prm.limits[m - 1, 1], prm.limits[m - 1, 2]
        if qref < lo:
            qref, qdref = lo, 0.0
        elif qref > hi:
            qref, qdref = hi, 0.0
    tau = kp * (qref - x[Q_DRIVEN[m]]) + kd * (qdref - x[IV + vi]) + drive[IDTAUFF + m]
    if m == 3 and tau > 0.0:
        return 0.0, True
    return tau, False


@njit
def _rope(prm, x, w, out, implicit):
    """Hydraulic mode: elastic, tension-only rope between the drum (paid-out length L_d) and
    the hook (q13): T = k (q13 - L_d) + c (qd13 - dL_d/dt) while positive, else slack."""
    k = prm.hyd[H_ROPE_K]
    c = prm.hyd[H_ROPE_C]
    stretch = x[IQHOIST] - x[ILD]
    if stretch <= 0.0:
        return
    T = k * stretch + c * (x[IV + 12] - x[ILDD])
    if T <= 0.0:
        return
    w.Qc[12] -= T
    w.Qc[13] += T
    out[ROPE_TENSION] = T
    if implicit:
        w.D[12, 12] += c
        w.D[13, 13] += c
        w.D[12, 13] -= c
        w.D[13, 12] -= c
        w.K[12, 12] += k
        w.K[13, 13] += k
        w.K[12, 13] -= k
        w.K[13, 12] -= k


@njit
def joint_stops(prm, x, w, implicit):
    """End stops of the boom (elevation range), telescope (stroke) and rope (shortest length):
    compression-only spring-dampers on the joint, f = -(k pen + c pen_rate) while positive."""
    for r in range(3):
        vi = int(prm.limits[r, 0])
        qv = x[QI_OF_V[vi]]
        vv = x[IV + vi]
        lo, hi, k, c = prm.limits[r, 1], prm.limits[r, 2], prm.limits[r, 3], prm.limits[r, 4]
        if qv < lo:
            f = k * (lo - qv) - c * vv
            if f > 0.0:
                w.Qc[vi] += f
                if implicit:
                    w.D[vi, vi] += c
                    w.K[vi, vi] += k
        elif qv > hi:
            f = -k * (qv - hi) - c * vv
            if f < 0.0:
                w.Qc[vi] += f
                if implicit:
                    w.D[vi, vi] += c
                    w.K[vi, vi] += k


@njit
def drive_inertia(prm, x, drive, w):
    """The drum's mass (hydraulic mode) or a unit diagonal entry, and the swing motor's inertia
    reflected through its gear (n^2 J_m) on q7."""
    w.b[13] = 0.0
    for i in range(13):
        w.M[i, 13] = 0.0
        w.M[13, i] = 0.0
    for i in range(13):
        w.vel[i] = x[IV + i]
    if drive[DRIVE_MODE] == DRIVE_HYDRAULIC:
        w.M[13, 13] = prm.hyd[H_DRUM_M]
        vs = int(prm.hyd[H_VIDX])  # the swing motor's inertia n^2 J_m on q7
        w.M[vs, vs] += prm.hyd[H_ACT + HA_INERTIA]
        w.vel[13] = x[ILDD]
    else:
        w.M[13, 13] = 1.0
        w.vel[13] = 0.0
