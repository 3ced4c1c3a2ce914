"""The hydraulic drive's component laws (paper eqs. 9-11, 21, Figures 7-8): the regularised
orifice, the open-center valve's areas, the spool's first-order response, the pump's
summing-pressure curve and swash-plate lag, relief and make-up check valves, and the pump-line
pressure of one function from its flow split. Compiled kernels on the packed table
``Params.hyd`` (:mod:`crane_env.physics.hydraulic_model`); the drive's coupling to the
mechanics (chambers, actuators, the linearly implicit pressure step) is
:mod:`crane_env.physics.hydraulics`, which re-exports these.

Orifice law: the square root Q = k a sqrt(dp) is regularised near dp = 0 by
Q = k a dp / (dp^2 + p_lam^2)^(1/4) (``P_LAMINAR``): linear (laminar) below p_lam, the orifice
equation above it, smooth in between (``orifice``). Check valves (load holding on the inlet;
anti-cavitation make-up from tank) pass flow in one direction only. Relief valves (pump line and
both chamber ports) open linearly above their cracking pressure.
"""

from __future__ import annotations

import math

from crane_env.physics._jit import njit
from crane_env.physics.hydraulic_model import (
    ACT_MOTOR,
    H_K,
    H_KIND,
    H_KREL,
    H_PE,
    H_PPORT,
    H_PREL,
    H_PUMP,
    H_TAUP,
    H_VALVE,
    H_VIDX,
    HV_ABYPASS,
    HV_AMAX,
    HV_CLOSED,
    HV_MAKEUP,
    HV_N,
    HV_OVERLAP,
    HV_TAU,
    N_PUMP_POINTS,
)
from crane_env.physics.state import IVOLT

#: laminar transition pressure of the regularised orifice law, Pa
P_LAMINAR = 2.0e4


@njit
def velocity_index(hyd, j):
    """The solver velocity index of function j's actuator (q7, q8, q9 or the drum), from the
    packed table (``hydraulic_model.FUNCTION_VELOCITY``)."""
    return int(hyd[H_VIDX + j])


@njit
def is_motor(hyd, j):
    """True when function j's actuator is a motor (constant chamber volumes, torque n D_m
    (P_1 - P_2)), False for a cylinder; from the packed table (``Actuator.kind``)."""
    return hyd[H_KIND + j] == ACT_MOTOR


@njit
def orifice(k, a, dp):
    """Regularised orifice flow k a sign(dp) sqrt(|dp|) (m^3/s) and d(flow)/d(dp) (eqs. 9-11).

    Q = k a dp / (dp^2 + p_lam^2)^(1/4): laminar (linear) for |dp| << P_LAMINAR.
    """
    if a <= 0.0:
        return 0.0, 0.0
    s = dp * dp + P_LAMINAR * P_LAMINAR
    r = s**0.25
    q = k * a * dp / r
    dq = k * a * (1.0 / r - 0.5 * dp * dp / (r * s))
    return q, dq


@njit
def valve_areas(hyd, j, xsp):
    """(a_in, a_out, a_e) of valve j at spool position xsp (normalised), m^2 (Figure 7).

    a_in feeds the chamber selected by the sign of xsp, a_out drains the other one; zero
    inside the overlap (ports blocked in neutral); the bypass a_e shuts linearly.
    """
    o = H_VALVE + HV_N * j
    amax, abyp, ov, bc = hyd[o + HV_AMAX], hyd[o + HV_ABYPASS], hyd[o + HV_OVERLAP], hyd[o + HV_CLOSED]
    s = abs(xsp)
    f = (s - ov) / (1.0 - ov)
    if f < 0.0:
        f = 0.0
    elif f > 1.0:
        f = 1.0
    e = 1.0 - s / bc
    if e < 0.0:
        e = 0.0
    return amax * f, amax * f, abyp * e


@njit
def pump_flow_target(hyd, p_sum):
    """Pump flow (m^3/s) on the piecewise-linear summing-pressure curve of Figure 8."""
    o = H_PUMP
    if p_sum <= hyd[o + 2]:
        return hyd[o + 1]
    for s in range(1, N_PUMP_POINTS - 1):
        p0, q0 = hyd[o + 2 * s], hyd[o + 2 * s + 1]
        p1, q1 = hyd[o + 2 * s + 2], hyd[o + 2 * s + 3]
        if p_sum <= p1:
            return q0 + (q1 - q0) * (p_sum - p0) / (p1 - p0)
    return hyd[o + 2 * N_PUMP_POINTS - 1]


@njit
def relief(hyd, p, p_set):
    """Relief-valve flow (m^3/s) and its derivative, linear above the cracking pressure."""
    if p > p_set:
        return hyd[H_KREL] * (p - p_set), hyd[H_KREL]
    return 0.0, 0.0


@njit
def spool_target(drive, j):
    """Eq. 21's steady spool position k_sp u of valve j (normalised stroke): k_sp = 0.1 1/V, the
    voltage u saturated at +-10 V."""
    return 0.1 * min(max(drive[IVOLT + j], -10.0), 10.0)


@njit
def spool_after(hyd, drive, j, xsp, dt):
    """Valve j's spool position after dt (s) from xsp: the exact step of eq. 21,
    tau_c dx_sp/dt = k_sp u - x_sp, at the held voltage."""
    target = spool_target(drive, j)
    return target + (xsp - target) * math.exp(-dt / hyd[H_VALVE + HV_N * j + HV_TAU])


@njit
def spool_rate(hyd, drive, j, xsp):
    """dx_sp/dt of valve j (1/s), eq. 21."""
    return (spool_target(drive, j) - xsp) / hyd[H_VALVE + HV_N * j + HV_TAU]


@njit
def pump_flow_after(hyd, Q, p_sum, dt):
    """The pump flow (m^3/s) after dt (s) from Q: the swash plate's exact first-order lag step
    (time constant pump_tau) to the curve's flow at the summing pressure p_sum (Figure 8)."""
    qt = pump_flow_target(hyd, p_sum)
    return qt + (Q - qt) * math.exp(-dt / hyd[H_TAUP])


@njit
def pump_flow_rate(hyd, Q, p_sum):
    """dQ/dt of the pump flow (m^3/s^2), the swash plate's lag (see ``pump_flow_after``)."""
    return (pump_flow_target(hyd, p_sum) - Q) / hyd[H_TAUP]


@njit
def port_flows(hyd, j, P):
    """A chamber of function j at pressure P (Pa): its port relief's flow to tank and that flow's
    d/dP, and its anti-cavitation make-up check valve's flow from tank (open below the tank
    pressure) and that flow's d/dP (m^3/s, m^3/(s Pa))."""
    qrel, drel = relief(hyd, P, hyd[H_PPORT])
    pe = hyd[H_PE]
    qm = dm = 0.0
    if P < pe:
        qm, dm = orifice(hyd[H_K], hyd[H_VALVE + HV_N * j + HV_MAKEUP], pe - P)
        dm = -dm
    return qrel, drel, qm, dm


@njit
def _split(hyd, k, a_in, a_e, p_fed, ps):
    """The pump flow's split at pump-line pressure ps (Pa): the bypass's Q_e, the feed's Q_i (none
    while ps <= p_fed: the load-holding check valve), the relief's Q_r, each with its d/d(ps)."""
    qe, dqe = orifice(k, a_e, ps - hyd[H_PE])
    qi = dqi = 0.0
    if ps > p_fed:
        qi, dqi = orifice(k, a_in, ps - p_fed)
    qr, dqr = relief(hyd, ps, hyd[H_PREL])
    return qe, dqe, qi, dqi, qr, dqr


@njit
def supply_pressure(hyd, Q, a_in, a_e, p_fed, ps0):
    """Pump-line pressure P_s (Pa) of one function from the flow split Q = Q_e + Q_i + Q_relief
    (eqs. 9, 11) with a load-holding check valve (no flow back when P_s < P_fed).

    Returns (P_s, Q_i, Q_e, Q_r, dP_s/dP_fed, dQ_i/d(P_s - P_fed)). Safeguarded Newton on a
    monotone residual.
    """
    k = hyd[H_K]
    pe = hyd[H_PE]
    prel = hyd[H_PREL]
    lo = pe
    hi = prel + Q / hyd[H_KREL] + 1.0
    ps = ps0
    if not (lo < ps < hi):
        ps = 0.5 * (lo + hi)
    qi = qe = qr = 0.0
    dqi = dqe = dqr = 0.0
    converged = False  # the flows and slopes below are then those at ps already
    for _ in range(60):
        qe, dqe, qi, dqi, qr, dqr = _split(hyd, k, a_in, a_e, p_fed, ps)
        r = qe + qi + qr - Q
        if r > 0.0:
            hi = ps
        else:
            lo = ps
        d = dqe + dqi + dqr
        if abs(r) <= 1e-13 + 1e-10 * Q:
            converged = True
            break
        nxt = ps - r / d if d > 0.0 else 0.5 * (lo + hi)
        if not (lo < nxt < hi):
            nxt = 0.5 * (lo + hi)
        if hi - lo < 1e-6:
            ps = nxt
            break
        ps = nxt
    if not converged:  # ps moved after the last evaluation
        qe, dqe, qi, dqi, qr, dqr = _split(hyd, k, a_in, a_e, p_fed, ps)
    d = dqe + dqi + dqr
    dps = dqi / d if d > 0.0 else 0.0
    return ps, qi, qe, qr, dps, dqi
