"""Supports, friction and ground (paper eqs. 2-8).

Symbols (SI):

==========  ==========================================================================
delta       compression of a contact, y_i(t) - z_P (m); z_P the point's world height
F_n         normal force, k delta + c (y_i' - z_P'), compression only: max(0, .) (eqs. 2-5)
v           slip velocity of the contact point in the ground plane (world x, y), m/s
z           LuGre bristle deflection, a vector in the ground plane (m):
            dz/dt = v - sigma_0 |v| z / eta(|v|) (eq. 7 in its isotropic planar form)
eta(v)      Stribeck function mu_c + (mu_s - mu_c) exp(-|v / v_s|^0.5) (eq. 8)
b           bristle force per unit normal force, sigma_0 z + sigma_1 dz/dt, bounded by mu_s:
            |b| <= mu_s (see ``bristle_force``)
F_f         friction on the crane, -(b + sigma_2 v) F_n (eq. 6)
s           soil settlement, ds/dt = (compliance F_spring - s) / creep_time (Duhamel integral
            with the kernel compliance (1 - exp(-t / creep_time)))
y_f         Weibull failure, -depth (1 - exp(-((t - t_f) / scale)^shape))
==========  ==========================================================================

Friction is the paper's LuGre law (eqs. 6-8) in its isotropic planar form: one bristle vector
per contact, the slip speed |v| in eta and in the bristle's decay. The paper writes the law per
axis, x and y apart; applied literally that makes the force depend on the direction of sliding
in the world (up to sqrt(2) mu F_n at 45 degrees to the axes) and so on the carrier's heading.
In the planar form it is the same in every direction, and in steady sliding along x (z = eta /
sigma_0 along v, dz/dt = 0) it gives exactly the paper's per-axis values, F_f = -(eta(v) +
sigma_2 v) F_n. ``Params.lugre`` keeps a row per axis; both hold the same law and the kernels
read row 0.

The bristle deflection never exceeds mu_s / sigma_0 (the law's own bound, Canudas de Wit et
al. 1995, property 1), but the damping term sigma_1 dz/dt is not bounded: a contact that
starts to slip from a relaxed bristle (a support landing while its pad slides, the bristles
having relaxed in the air) would see sigma_1 |v| F_n, many times mu_s F_n (sigma_1 damps the
pre-sliding micro-motion, where dz/dt is small; Olsson et al. 1998 let it fade with speed for
the same reason). The bristle force b = sigma_0 z + sigma_1 dz/dt is therefore bounded by the
static limit, |b| <= mu_s, the bound the law keeps on sigma_0 z itself, in the spirit of the
elastoplastic variants (Dupont et al. 2002), where what the junction carries is limited by its
breakaway strength. The bound changes nothing where it is not reached: not in steady sliding
(|b| = eta(v) <= mu_s), not in pre-sliding below mu_s; a landing support's friction starts at
most at mu_s F_n and follows the law from there as its bristles load.
"""

from __future__ import annotations

import math

from crane_env.physics._jit import njit
from crane_env.physics.dynamics import body_point, point_jacobian
from crane_env.physics.state import (
    HULL_BODY,
    HULL_FIRST,
    IB_HOOK,
    IB_TIP,
    IC_BOOM,
    IC_CABIN,
    IC_HULL,
    IC_LOAD,
    IC_TELESCOPE,
    IC_TIP,
    IFN,
    IFT,
    IGY,
    IS,
    ITF,
    IV,
    IZ,
    NC,
    NS,
    NV,
)

#: time constant (s) with which bristles of an open contact relax to zero
BRISTLE_RELAX_TIME = 1.0e-3
#: |v| below which the Stribeck function's derivative is not used (m/s)
V_EPS = 1.0e-9
#: height above the ground (m) beyond which a contact cannot close within a step: its state is
#: not predicted (``contact_active_set``), and a hull group wholly above it is skipped
#: (``contact_forces``)
FAR_GAP = 0.1


@njit
def hull_group(c):
    """The hull group (0 carrier, 1 superstructure, 2 boom, 3 telescope) of hull contact c."""
    if c < IC_CABIN:
        return 0
    if c < IC_BOOM:
        return 1
    if c < IC_TELESCOPE:
        return 2
    return 3


@njit
def contact_body(c):
    """The body that carries contact c: the base (supports, carrier corners), the hook (frame
    13, the load contact), the boom tip (frame 9), or the hull group's body."""
    if c < NS:
        return 0
    if c == IC_LOAD:
        return IB_HOOK
    if c == IC_TIP:
        return IB_TIP
    return HULL_BODY[hull_group(c)]


@njit
def contact_point(prm, w, c):
    """World position of contact c (m): a support's pad p_0 + R_0 r_i, the hook's or the boom
    tip's frame origin, a hull point p_b + R_b r (needs ``kinematics``)."""
    if c < NS:
        return body_point(w, 0, prm.sup_pos[c])
    if c >= IC_HULL:
        return body_point(w, contact_body(c), prm.hull_pos[c - IC_HULL])
    b = contact_body(c)
    return w.p[b, 0], w.p[b, 1], w.p[b, 2]


@njit
def hull_lowest(prm, w, g):
    """Height (m) of the lowest corner of hull group g's bounding box (``Params.hull_box``):
    p_z + R[2, :] centre - sum_k |R[2, k]| half_k, a bound from below on every point of the
    group, at the cost of one point (needs ``kinematics``)."""
    b = HULL_BODY[g]
    R = w.R[b]
    hb = prm.hull_box[g]
    z = w.p[b, 2]
    for k in range(3):
        z += R[2, k] * hb[k] - abs(R[2, k]) * hb[3 + k]
    return z


@njit
def contact_positions(prm, w, pos):
    """World position of every contact into pos (NC, 3), m (needs ``kinematics``; w.cpos may
    hold stale points of hull contacts that ``contact_forces`` skipped)."""
    for c in range(NC):
        pos[c, 0], pos[c, 1], pos[c, 2] = contact_point(prm, w, c)


@njit
def normal_force(prm, c, delta, yd, vz):
    """Kelvin-Voigt normal force of contact c, k delta + c (y' - z_P') (N, eqs. 2-5, before the
    compression-only cut): delta the compression (m), yd the ground's rate, vz the point's."""
    return prm.sup_kc[c, 0] * delta + prm.sup_kc[c, 1] * (yd - vz)


@njit
def settlement_force(prm, i, y, z):
    """The force that drives support i's soil creep (N): the spring part k (y - z) of the
    contact force, y the ground surface and z the pad's height (m), compression only."""
    fs = prm.sup_kc[i, 0] * (y - z)
    if fs < 0.0:
        fs = 0.0
    return fs


@njit
def settlement_rate(g, fs, s):
    """ds/dt of the settlement s (m/s) under the force fs (N): (compliance fs - s) / creep_time,
    the Duhamel integral's state (g: the support's ``Params.ground`` row)."""
    return (g[0] * fs - s) / g[1]


@njit
def settlement_after(g, fs, s, dt):
    """The settlement (m) after dt (s) at the held force fs (N): the creep ODE's exact
    exponential step, s+ = c fs + (s - c fs) exp(-dt / tau)."""
    target = g[0] * fs
    return target + (s - target) * math.exp(-dt / g[1])


@njit
def bristle_step(lg, zx, zy, vx, vy, dt):
    """Backward-Euler step of the planar bristle deflection (eq. 7) over dt at the slip
    velocity v = (vx, vy): z+ = (z + dt v) / den, den = 1 + dt sigma_0 |v| / eta(|v|)
    (unconditionally stable; |z+| saturates at eta / sigma_0). Returns (zx+, zy+, den, eta)."""
    speed = math.sqrt(vx * vx + vy * vy)
    eta = stribeck(lg, speed)
    den = 1.0 + dt * lg[2] * speed / eta
    return (zx + dt * vx) / den, (zy + dt * vy) / den, den, eta


@njit
def ground_surface(prm, x, i, t, Fspring):
    """Ground displacement y_i (m) and its rate (m/s) under support i at time t (s).

    Settlement (state s_i) plus Weibull failure from x[TF + i]. ``Fspring`` (N) is the spring
    part of the support's force for the settlement rate.
    """
    g = prm.ground[i]
    s = x[IS + i]
    y = -s
    yd = 0.0
    if g[0] > 0.0:
        yd = -settlement_rate(g, Fspring, s)
    tf = x[ITF + i]
    if t > tf and g[3] > 0.0:
        u = (t - tf) / g[4]
        kap = g[5]
        uk = u**kap
        e = math.exp(-uk)
        y -= g[3] * (1.0 - e)
        # d/dt: -depth * e * kappa u^(kappa-1) / scale
        yd -= g[3] * e * kap * (uk / u if u > 0.0 else 0.0) / g[4]
    return y, yd


@njit
def stribeck(lg, v):
    """eta(v) of eq. 8 at the slip speed |v| (dimensionless)."""
    return lg[1] + (lg[0] - lg[1]) * math.exp(-math.sqrt(abs(v) / lg[5]))


@njit
def lugre_rate(lg, z, v):
    """dz/dt of eq. 7 (m/s) and eta(v) for slip and bristle along one line (the planar law
    ``lugre_rate_planar`` with both vectors on one axis)."""
    eta = stribeck(lg, v)
    return v - lg[2] * abs(v) * z / eta, eta


@njit
def lugre_rate_planar(lg, zx, zy, vx, vy):
    """dz/dt of eq. 7 in its isotropic planar form, v - sigma_0 |v| z / eta(|v|) (m/s, world
    x and y), and eta. Returns (dzx, dzy, eta)."""
    speed = math.sqrt(vx * vx + vy * vy)
    eta = stribeck(lg, speed)
    a = lg[2] * speed / eta
    return vx - a * zx, vy - a * zy, eta


@njit
def bristle_force(lg, bx, by):
    """The bristle force per unit normal force b = sigma_0 z + sigma_1 dz/dt bounded by the
    static limit, |b| <= mu_s (the module's docstring). Returns (bx, by, scale), scale the
    factor applied (1 where the bound is not reached)."""
    nb2 = bx * bx + by * by
    if nb2 > lg[0] * lg[0]:
        k = lg[0] / math.sqrt(nb2)
        return bx * k, by * k, k
    return bx, by, 1.0


@njit
def friction_force(lg, zx, zy, vx, vy, fn, dt):
    """Friction force on the crane (N, world x, y) of a contact pressed with fn (N) slipping at
    v = (vx, vy) with bristle z = (zx, zy), and its damping matrix C = -dF/dv (N s/m, 2 x 2
    symmetric: c_xx, c_xy, c_yy).

    dt = 0: the law at the state (eqs. 6-7, C not formed). dt > 0: the friction at the step's
    end, with the bristles' backward-Euler value (as in ``update_bristles``) z+ = (z + dt v) /
    (1 + dt sigma_0 |v| / eta), which saturates at eta / sigma_0 however large dt sigma_0 |v|
    (an explicit z + dt dz/dt would not: a sudden slip would see a bristle force many times
    mu F_n), the mean rate (z+ - z) / dt, and C from dz+/dv = dt (I - w u^T) / den
    (w = sigma_0 z+ / eta, u = v / |v|, eta' neglected), of which the velocity system (solved
    by Cholesky) takes the symmetric part, dt (I - (w u^T + u w^T) / 2) / den, positive
    semi-definite for |w| <= 1 (w is scaled to |w| <= 1 where the step overshoots). Where the
    bound |b| <= mu_s holds b at mu_s, C keeps only its part across b (the bounded force's
    magnitude does not change with v)."""
    s0 = lg[2]
    s1 = lg[3]
    s2 = lg[4]
    if dt <= 0.0:
        zdx, zdy, _ = lugre_rate_planar(lg, zx, zy, vx, vy)
        bx, by, _ = bristle_force(lg, s0 * zx + s1 * zdx, s0 * zy + s1 * zdy)
        return -(bx + s2 * vx) * fn, -(by + s2 * vy) * fn, 0.0, 0.0, 0.0
    # the bristles' backward-Euler step (``bristle_step``, inline)
    speed = math.sqrt(vx * vx + vy * vy)
    eta = stribeck(lg, speed)
    den = 1.0 + dt * s0 * speed / eta
    znx = (zx + dt * vx) / den
    zny = (zy + dt * vy) / den
    bx, by, k = bristle_force(lg, s0 * znx + s1 * (znx - zx) / dt, s0 * zny + s1 * (zny - zy) / dt)
    # dz+/dv / dt = (I - w u^T) / den, w = sigma_0 z+ / eta; its symmetric part
    # (I - (w u^T + u w^T) / 2) / den, positive semi-definite for |w| <= 1
    rden = 1.0 / den
    gxx = gyy = rden
    gxy = 0.0
    if speed > V_EPS:
        ux = vx / speed
        uy = vy / speed
        wx = s0 * znx / eta
        wy = s0 * zny / eta
        nw2 = wx * wx + wy * wy
        if nw2 > 1.0:
            nw = math.sqrt(nw2)
            wx /= nw
            wy /= nw
        gxx = (1.0 - wx * ux) * rden
        gxy = -0.5 * (wx * uy + wy * ux) * rden
        gyy = (1.0 - wy * uy) * rden
    a = (s0 * dt + s1) * fn
    cxx = a * gxx
    cxy = a * gxy
    cyy = a * gyy
    if k < 1.0:
        # P C P, P = I - e e^T across the bounded force, scaled by mu_s / |b|
        nb = math.sqrt(bx * bx + by * by)
        ex = bx / nb
        ey = by / nb
        pxx = 1.0 - ex * ex
        pxy = -ex * ey
        pyy = 1.0 - ey * ey
        # C P
        m_xx = cxx * pxx + cxy * pxy
        m_xy = cxx * pxy + cxy * pyy
        m_yx = cxy * pxx + cyy * pxy
        m_yy = cxy * pxy + cyy * pyy
        cxx = k * (pxx * m_xx + pxy * m_yx)
        cxy = k * (pxx * m_xy + pxy * m_yy)
        cyy = k * (pxy * m_xy + pyy * m_yy)
    c2 = s2 * fn
    return -(bx + s2 * vx) * fn, -(by + s2 * vy) * fn, cxx + c2, cxy, cyy + c2


@njit
def contact_forces(prm, x, cfg, t, w, out, dt, implicit, mask):
    """All NC contacts at state x, time t: forces into ``out``, generalized force into w.Qc.

    With ``implicit`` the contacts' linearisation is added to w.D (= -dF/dv) and w.K
    (= -dF/dq) for the integrator, and the friction force already includes the predicted
    bristle increment -sigma_0 dt dz/dt F_n (see integrator.py). ``cfg`` (NC,) holds 1.0 for an
    engaged contact and 0.0 for a retracted one (outriggers in wheel mode).
    ``mask`` (NC,) sets each contact's state for this evaluation: -1 by geometry (closed while
    compressed with a positive force), 1 closed (the Kelvin-Voigt law is linearised even at a
    small gap, for a contact that closes during the step), 0 open. The compression and the
    ground rate go to w.gap for ``contact_active_set``. A hull group (``Params.hull_box``) whose
    lowest box corner is more than FAR_GAP above the ground is skipped before any work (its
    w.cpos are not updated: ``contact_positions``). Needs ``kinematics`` first.
    """
    v = x[IV : IV + 13]
    low = 0.0  # the present hull group's lowest height (hull contacts)
    for c in range(NC):
        J = w.Jc[c]
        out[IFN + c] = 0.0
        out[IFT + 2 * c] = 0.0
        out[IFT + 2 * c + 1] = 0.0
        if c >= IC_HULL:
            # early exit: a hull group whose bounding box is clear of the ground by FAR_GAP is
            # open and cannot close within the step (contact_active_set skips it too)
            g = hull_group(c)
            if c == HULL_FIRST[g]:
                low = hull_lowest(prm, w, g)
            if low > FAR_GAP:
                w.gap[c, 0] = -low
                w.gap[c, 1] = 0.0
                continue
        body = contact_body(c)
        px, py, pz = contact_point(prm, w, c)
        w.cpos[c, 0], w.cpos[c, 1], w.cpos[c, 2] = px, py, pz
        k = prm.sup_kc[c, 0]
        cd = prm.sup_kc[c, 1]
        if c < NS:
            # settlement rate uses the spring force at the current surface (no damper loop)
            y0, _ = ground_surface(prm, x, c, t, 0.0)
            fs = settlement_force(prm, c, y0, pz)
            y, yd = ground_surface(prm, x, c, t, fs)
            out[IGY + c] = y
        else:
            y, yd = 0.0, 0.0
        delta = y - pz
        w.gap[c, 0] = delta
        w.gap[c, 1] = yd
        m = mask[c]
        if cfg[c] == 0.0 or m == 0.0 or (m < 0.0 and delta <= 0.0):
            continue
        # in contact: point Jacobian and velocity (only now: most points are in the air)
        point_jacobian(w, body, px, py, pz, J)
        nv = 6 if body == 0 else NV
        vx = vy = vz = 0.0
        for i in range(nv):
            vx += J[0, i] * v[i]
            vy += J[1, i] * v[i]
            vz += J[2, i] * v[i]
        w.cvel[c, 0], w.cvel[c, 1], w.cvel[c, 2] = vx, vy, vz
        fn = normal_force(prm, c, delta, yd, vz)
        if m > 0.0:
            # closing within the step: the linearised law acts from the step's start (its value
            # there may be negative), friction only once it presses
            for i in range(nv):
                w.Qc[i] += J[2, i] * fn
                Jz = J[2, i]
                if Jz != 0.0:
                    for j in range(nv):
                        w.D[i, j] += cd * Jz * J[2, j]
                        w.K[i, j] += k * Jz * J[2, j]
            if fn <= 0.0:
                continue
            out[IFN + c] = fn
            fn_friction_only = True
        else:
            if fn <= 0.0:
                continue
            out[IFN + c] = fn
            fn_friction_only = False
        # friction, the isotropic planar LuGre law (eqs. 6-8)
        zx = x[IZ + 2 * c]
        zy = x[IZ + 2 * c + 1]
        ftx, fty, cxx, cxy, cyy = friction_force(prm.lugre[c, 0], zx, zy, vx, vy, fn, dt if implicit else 0.0)
        if implicit and dt > 0.0:
            # D += Jt^T C Jt, Jt the point Jacobian's x and y rows
            for i in range(nv):
                Jx = J[0, i]
                Jy = J[1, i]
                if Jx == 0.0 and Jy == 0.0:
                    continue
                ax = cxx * Jx + cxy * Jy
                ay = cxy * Jx + cyy * Jy
                for j in range(nv):
                    w.D[i, j] += ax * J[0, j] + ay * J[1, j]
        out[IFT + 2 * c] = ftx
        out[IFT + 2 * c + 1] = fty
        if fn_friction_only:
            for i in range(nv):
                w.Qc[i] += J[0, i] * ftx + J[1, i] * fty
            continue
        for i in range(nv):
            w.Qc[i] += J[0, i] * ftx + J[1, i] * fty + J[2, i] * fn
        if implicit:
            for i in range(nv):
                Jz = J[2, i]
                if Jz == 0.0:
                    continue
                for j in range(nv):
                    w.D[i, j] += cd * Jz * J[2, j]
                    w.K[i, j] += k * Jz * J[2, j]


@njit
def contact_active_set(prm, cfg, x, w, dt):
    """After a velocity solve (new velocity = x[V] + w.dv), predict each contact's state at the
    step's end, delta+ = delta - dt z_P'+ and F+ = k delta+ + c (y' - z_P'+), and mark in
    w.mask the contacts whose state differs from the one assumed (closing or opening within
    the step). Returns True when the active set changed and the step must be solved again.
    """
    changed = False
    for c in range(NC):
        if cfg[c] == 0.0:
            continue
        delta = w.gap[c, 0]
        if delta < -FAR_GAP:  # far from the ground: cannot close within a step
            continue
        if c < NS:
            # a point on the base: world vertical velocity (R (v_lin + omega x r))_z at the new v
            R0 = w.R[0]
            r = prm.sup_pos[c]
            ux = x[IV] + w.dv[0] + (x[IV + 4] + w.dv[4]) * r[2] - (x[IV + 5] + w.dv[5]) * r[1]
            uy = x[IV + 1] + w.dv[1] + (x[IV + 5] + w.dv[5]) * r[0] - (x[IV + 3] + w.dv[3]) * r[2]
            uz = x[IV + 2] + w.dv[2] + (x[IV + 3] + w.dv[3]) * r[1] - (x[IV + 4] + w.dv[4]) * r[0]
            vz = R0[2, 0] * ux + R0[2, 1] * uy + R0[2, 2] * uz
        else:
            body = contact_body(c)
            J = w.Jc[c]
            if not (w.mask[c] > 0.0 or (w.mask[c] < 0.0 and delta > 0.0)):
                point_jacobian(w, body, w.cpos[c, 0], w.cpos[c, 1], w.cpos[c, 2], J)
            vz = 0.0
            for i in range(NV):
                vz += J[2, i] * (x[IV + i] + w.dv[i])
        d_new = delta - dt * vz
        f_new = normal_force(prm, c, d_new, w.gap[c, 1], vz)
        active_new = d_new > 0.0 and f_new > 0.0
        m = w.mask[c]
        if m < 0.0:
            # geometric rule used: closed iff compressed with a positive force at the start; a
            # point that is compressed by less than it moved down in one step landed during the
            # last step unresolved (its prediction fell just short): that landing is an event
            vz0 = w.cvel[c, 2]
            was = delta > 0.0 and normal_force(prm, c, delta, w.gap[c, 1], vz0) > 0.0 and delta >= -dt * vz0
        else:
            was = m > 0.0
        if active_new != was and m < 0.0:
            w.mask[c] = 1.0 if active_new else 0.0
            changed = True
    return changed


@njit
def update_bristles(prm, x, out, w, dt):
    """Advance every bristle vector z by dt with the implicit (unconditionally stable) update
    z+ = (z + dt v) / (1 + dt sigma_0 |v| / eta(|v|)) at the new slip velocity v (eq. 7, planar
    form), read from the contact Jacobians of the step and the new generalized velocity in x.
    Bristles of open contacts relax to zero with BRISTLE_RELAX_TIME.
    """
    decay = math.exp(-dt / BRISTLE_RELAX_TIME)
    for c in range(NC):
        iz = IZ + 2 * c
        if out[IFN + c] > 0.0:
            nv = 6 if c < NS else NV
            vx = 0.0
            vy = 0.0
            for i in range(nv):
                vx += w.Jc[c, 0, i] * x[IV + i]
                vy += w.Jc[c, 1, i] * x[IV + i]
            x[iz], x[iz + 1], _, _ = bristle_step(prm.lugre[c, 0], x[iz], x[iz + 1], vx, vy, dt)
        else:
            x[iz] *= decay
            x[iz + 1] *= decay


@njit
def bristle_rates(prm, x, out, w, xdot):
    """dz/dt of every bristle vector into xdot (the ODE form of ``update_bristles``): the
    planar law at the contact point's slip velocity w.cvel for a closed contact, relaxation
    with BRISTLE_RELAX_TIME for an open one (needs ``contact_forces`` at x first)."""
    for c in range(NC):
        iz = IZ + 2 * c
        if out[IFN + c] > 0.0:
            xdot[iz], xdot[iz + 1], _ = lugre_rate_planar(prm.lugre[c, 0], x[iz], x[iz + 1], w.cvel[c, 0], w.cvel[c, 1])
        else:
            xdot[iz] = -x[iz] / BRISTLE_RELAX_TIME
            xdot[iz + 1] = -x[iz + 1] / BRISTLE_RELAX_TIME


@njit
def update_ground(prm, x, out, w, t, dt):
    """Advance settlement and start a failure when a pad's pressure first exceeds its bearing
    capacity. The settlement takes the creep ODE's exact exponential step at a held force: the
    pad spring's force at the step's end state, with the ground still at the settlement of the
    step's start (its ``out[IGY]``). That lag makes the scheme first order in dt: against the
    Duhamel integral of the spring force, 6.3e-6 m off at 1/600 s and 1.6e-6 m at 1/2400 s on
    settlements up to 8.9 mm (``tests/test_ground_models.py``)."""
    for i in range(NS):
        g = prm.ground[i]
        fn = out[IFN + i]
        if g[0] > 0.0:
            fs = settlement_force(prm, i, out[IGY + i], w.cpos[i, 2])
            x[IS + i] = settlement_after(g, fs, x[IS + i], dt)
        if x[ITF + i] == math.inf and fn / g[7] > g[6]:
            x[ITF + i] = t
