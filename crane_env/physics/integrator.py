"""The physics step: one compiled pipeline, kinematics -> supports -> ground -> drive ->
dynamics -> integrate -> finite check (Brax ``pipeline.step`` style).

Scheme: linearly implicit, variable-step BDF2 (second order, L-stable). Every state y with
dy/dt = f(y) (configuration, velocities, drum, chamber pressures) takes

    y+ = y + alpha dy_prev + h f(y+),    h = gam dt

(alpha = 1/3, gam = 2/3 at a constant step; ``bdf_coefficients``), with dy_prev the previous
step's increment, kept in the state (HIST_*). The forces are evaluated at the predicted state
y_p = y + omega dy_prev (``predict``) and linearised there, D = -df/dv and K = -df/dq for the
stiff parts (the Kelvin-Voigt supports, c = 2.55e6 N s/m per outrigger; the LuGre bristles; the
servo; the rope; the oil columns, whose pressures are eliminated into the velocity system), so
the velocity update solves

    (M + h D + h^2 K) dv = h (f_p - b_p - K ((alpha - omega) dq_prev + h v_p))
                           + (alpha - omega) M dv_prev,    v+ = v_p + dv

(Featherstone M, b from CRBA/RNEA at y_p) and q+ = q (+) (alpha dq_prev + h v+) (``(+)`` the
free-flyer exponential map). The linearisation's error is quadratic in |y+ - y_p| = O(dt^2),
so the parts that are not linearised (inertia, Coriolis and gravity terms) keep the order too.
Without a history (the first step after a reset or a load drop, a step ratio beyond
``BDF_MAX_RATIO``, contact events) the same code is backward Euler (alpha = omega = 0, gam = 1),
MuJoCo's ``implicitfast`` route extended by the dt^2 K term. The bristle states get their own
backward-Euler update at the new velocity, settlement an exact exponential step at the held
spring force (first order: the ground enters one step late, ``contacts.update_ground``), the
spools and the pump's swash plate exact first-order steps at the held command (first order where
they couple back). The ground under the supports and the servo references enter at the step's end.

Contact events: the compression-only law switches when a support lands or lifts. After each
velocity solve the contacts' end-of-step state is predicted (``contact_active_set``); a contact
that closes or opens within the step is switched and the step solved again (an active-set
iteration, at most ``MAX_ACTIVE_SET_PASSES`` solves). Such a step, and the steps of the
``EVENT_TAIL_TIME`` (2/600 s) after it while the contact transient (time scale about 2 ms)
decays, is split into backward-Euler substeps of at most ``EVENT_SUBSTEP_LENGTH`` (1/9600 s;
monotone where the force has a kink). Both are lengths, not counts, so an event is resolved
the same at every dt (16 substeps and a 2-step tail at 1/600 s, 8 and 4 at 1/1200 s, 48 and 1
at 5 ms; the tail rounds up to whole steps). Events are rare, so this costs little on average
and brings support forces at touchdowns within 2 % of a Radau reference. Hydraulic events -- a port relief opening or
closing, a cavitation void opening or filling within the step (``hydraulic_event``) -- split
the step into BDF2 substeps of at most ``HYD_EVENT_SUBSTEP_LENGTH`` (1/2400 s: 4 at 1/600 s;
the make-up valves' opening is no event: their laminar orifice law is linear through it).

``CraneModel.event_scheme = "located"`` (an option; the default is the scheme above) resolves an
event at a cost that does not grow with the step. A contact event (``_located``): the event's
step is halved, and the half that holds the event halved again, down to ``EVENT_SUBSTEP_LENGTH``,
the substeps without an event committed as they come (BDF2); the event's substep and the one
after it are backward Euler, then the substeps double (BDF2) up to ``EVENT_TAIL_SUBSTEP`` (1/2400
s), the length at which the tail's steps are split. A hydraulic event (the same function):
the same halving down to ``HYD_EVENT_SUBSTEP_LENGTH``, BDF2 throughout; every substep's events
are located, of either kind. Under random levers (``benchmarks/bench_moonshot.py``'s ``env``
scenario) a control step then takes about 10 contact-event solves instead of 28.5 substeps at
1/600 s, and at 1/300 s (with the winch substeps and theta 0.8) about 11 instead of 43.1 and
about 9 hydraulic-event solves instead of 13.0 substeps (the counters count the located
scheme's solves, rejected halvings included); the option meets the same
contact criteria (tests/test_located_events.py) and hydraulic criteria
(tests/test_hydraulics_accuracy.py). ``model.fast_scheme`` combines it with those options.

The default physics step is ``CraneModel.dt`` = 1/600 s; its accuracy against a Radau
reference (rtol 1e-9) is tested in tests/test_integrator.py and tests/test_hydraulics_accuracy.py.
The step is set by the hydraulics: the winch drum (J / r^2 = 1.6 t) on its motor's oil columns
(no leakage in the paper's model) rings at 12-17 Hz after a stop, lightly damped, and BDF2's
relative phase error, about (omega dt)^2 / 3 (4-7 % at 5 ms, 0.5-1 % at 1/600 s over
12-17 Hz), accumulates over the ringing. In a lift-swing-lower manoeuvre the chamber pressures
are within 1.5 % of their peak and every actuator position within 0.4 mm at 1/600 s (1.47 %,
0.38 mm); at 5 ms 9.1 % and 2.6 mm (1/300 s: 5.3 %, 1.2 mm; ``benchmarks/bench_moonshot.py``),
against the 2 % and 1 mm asked. The mechanics alone meets its criteria at 5 ms too
(``Simulator(dt=0.005)``, a third of the steps, where the hydraulic transients do not matter;
tests/test_integrator.py).

``derivatives`` evaluates the same equations as an ODE right-hand side (for scipy's
``solve_ivp`` reference solutions and the energy test).

Every ``advance`` call (a control step) ends with an energy check (``energy_check``): a call
that created energy the drives did not put in, beyond a tolerance, or that reached a kinetic
energy no motion of the machine reaches, returns STATUS_ENERGY, which the Simulator and the
environments report like the other failures.
"""

from __future__ import annotations

import math

from crane_env.physics._jit import njit
from crane_env.physics.contacts import (
    bristle_rates,
    contact_active_set,
    contact_forces,
    contact_point,
    ground_surface,
    settlement_force,
    settlement_rate,
    update_bristles,
    update_ground,
)
from crane_env.physics.drives import drive_forces, drive_inertia, joint_stops, servo_force
from crane_env.physics.dynamics import (
    cholesky_solve,
    crba,
    kinematics,
    kinetic_energy,
    potential_energy,
    quat_rotation,
    rnea,
    spatial_inertias,
)
from crane_env.physics.hydraulic_model import H_ROPE_K, H_VIDX
from crane_env.physics.hydraulics import (
    hydraulic_event,
    hydraulic_forces,
    hydraulic_implicit,
    hydraulic_rates,
    hydraulic_update,
    winch_start,
    winch_substep_count,
    winch_substeps,
)
from crane_env.physics.state import (
    CNT_CONTACT_EVENT,
    CNT_HYD_EVENT,
    CNT_RESTARTS,
    CNT_STEPS,
    DRIVE_HYDRAULIC,
    DRIVE_MODE,
    DRIVE_PASSIVE,
    DRIVEN,
    IEN,
    IEVT,
    IGY,
    IHDT,
    IHP,
    IHQ,
    IHV,
    ILD,
    ILDD,
    IPCH,
    IPS,
    IQ,
    IQARM,
    IQHOIST,
    IQROPE,
    IS,
    ITAU,
    ITF,
    IV,
    IZ,
    NB,
    NC,
    NQ,
    NS,
    NV,
    NVE,
    NX,
    PAYLOAD,
    QI_OF_V,
    STATUS,
    STATUS_ENERGY,
    STATUS_NONFINITE,
    STATUS_OK,
    STATUS_SINGULAR,
    VHOIST,
    VJ0,
    VROPE,
    T,
)

#: most velocity solves per step while the contact active set changes (see ``step``)
MAX_ACTIVE_SET_PASSES = 4
#: s, the longest substep of a step in which a contact closes or opens, and of the steps of its
#: tail: 1/9600 s, the default step 1/600 s in 16 substeps (a length, so the event is resolved
#: alike at every dt; a step of dt takes ``event_substeps(dt, EVENT_SUBSTEP_LENGTH)`` substeps).
#: It was a count, 8 (1/4800 s at 1/600 s); as a length 1/4800 s left an event error that no
#: longer falls with dt and set a floor under the convergence study of tests/test_integrator.py
#: (rocking: 1.06e-6 deg at 2.5 ms, 8.2e-7 at 1.25 ms, ratio 1.30); 1/9600 s keeps it below the
#: step's own error down to 1.25 ms (4.4e-7 deg there) at twice the cost of an event step.
EVENT_SUBSTEP_LENGTH = 1.0 / 9600.0
#: s, how long after the event's step the steps are still split (while the contact transient,
#: time scale about 2 ms, decays): 2 default steps; at dt it is ceil(EVENT_TAIL_TIME / dt) steps
EVENT_TAIL_TIME = 2.0 / 600.0
#: s, the longest substep of a step in which a hydraulic valve (relief, make-up) or a void
#: switches: 1/2400 s, the default step in 4 substeps
HYD_EVENT_SUBSTEP_LENGTH = 1.0 / 2400.0
#: s, under ``CraneModel.event_scheme = "located"``: the longest BDF2 substep of a contact
#: event's transient (the steps of its tail and the rest of its own step), 1/2400 s
EVENT_TAIL_SUBSTEP = 1.0 / 2400.0
#: ``Params.scheme`` of ``CraneModel.event_scheme = "located"`` (model.EVENT_SCHEMES)
SCHEME_LOCATED = 1.0


@njit
def event_substeps(dt, length):
    """Substeps of at most ``length`` (s) that a step of dt (s) is split into: ceil(dt /
    length), at least 1 (a relative 1e-9 guards the exact ratios, 1/600 s into 16 of 1/9600 s)."""
    n = math.ceil(dt / length * (1.0 - 1.0e-9))
    return n if n > 1 else 1


@njit
def _clear_forces(w):
    for i in range(NVE):
        w.Qc[i] = 0.0
        for j in range(NVE):
            w.D[i, j] = 0.0
            w.K[i, j] = 0.0


@njit
def _clear(w):
    for i in range(NVE):
        w.Qc[i] = 0.0
        w.dv[i] = 0.0
        for j in range(NVE):
            w.D[i, j] = 0.0
            w.K[i, j] = 0.0


@njit
def _quat_step(x, i, wx, wy, wz):
    """The unit quaternion x[i:i + 4] multiplied by exp((wx, wy, wz) / 2) (a body-frame
    rotation vector, rad), then renormalised."""
    qw, qx, qy, qz = x[i], x[i + 1], x[i + 2], x[i + 3]
    th = math.sqrt(wx * wx + wy * wy + wz * wz)
    if th > 0.0:
        s = math.sin(0.5 * th) / th
        co = math.cos(0.5 * th)
    else:
        s = 0.5
        co = 1.0
    dw, dx, dy, dz = co, s * wx, s * wy, s * wz
    nw = qw * dw - qx * dx - qy * dy - qz * dz
    nx = qw * dx + qx * dw + qy * dz - qz * dy
    ny = qw * dy - qx * dz + qy * dw + qz * dx
    nz = qw * dz + qx * dy - qy * dx + qz * dw
    n = 1.0 / math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    x[i], x[i + 1], x[i + 2], x[i + 3] = nw * n, nx * n, ny * n, nz * n


@njit
def _advance_q(x, a, b, c, wx, wy, wz):
    """q+ = q (+) increment for the base: position += (a, b, c) (world, m); quaternion
    multiplied by exp((wx, wy, wz) / 2) (a body-frame rotation vector, rad), renormalised."""
    x[IQ] += a
    x[IQ + 1] += b
    x[IQ + 2] += c
    _quat_step(x, IQ + 3, wx, wy, wz)


@njit
def _advance_joints(x, d, scale):
    """The joints' part of q+ = q (+) scale d, with d (NVE,) an increment in velocity
    coordinates (only d[6:13] is read): q7..q9 and q13 added, the rope's quaternion multiplied
    by exp(scale d[9:12] / 2) (a rotation vector in the rope frame's own axes)."""
    for k in range(3):
        x[IQARM + k] += scale * d[VJ0 + k]
    x[IQHOIST] += scale * d[VHOIST]
    _quat_step(x, IQROPE, scale * d[VROPE], scale * d[VROPE + 1], scale * d[VROPE + 2])


@njit
def _base_rotation(x):
    """R_0^6 (frame 6 -> world) of the quaternion in x (not renormalised) as nine scalars,
    row-major."""
    return quat_rotation(x[IQ + 3], x[IQ + 4], x[IQ + 5], x[IQ + 6])


@njit
def integrate_q(x, dt):
    """q+ = q (+) dt v for the free-flyer base and the joints (v read from x[V]).

    Base: p+ = p + dt R v_lin; quaternion multiplied by exp(dt omega / 2) (exact rotation of
    the body-frame angular velocity over the step), then renormalised. The rope's quaternion
    the same way with its angular velocity (rope-frame axes); q7..q9, q13 by dt qd.
    """
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _base_rotation(x)
    vx, vy, vz = x[IV], x[IV + 1], x[IV + 2]
    _advance_q(
        x,
        dt * (r00 * vx + r01 * vy + r02 * vz),
        dt * (r10 * vx + r11 * vy + r12 * vz),
        dt * (r20 * vx + r21 * vy + r22 * vz),
        dt * x[IV + 3],
        dt * x[IV + 4],
        dt * x[IV + 5],
    )
    _advance_joints(x, x[IV : IV + NVE], dt)


@njit
def integrate_q_bdf(x, xp, h, alpha):
    """The position update of the (variable-step) BDF2 formula, q+ = q (+) (alpha dq_prev +
    h v+), with dq_prev the previous step's increment (x[HIST_Q]; the base's translation kept
    in world coordinates, its rotation vector in body coordinates, which the rotation leaves
    unchanged; the rope's rotation vector likewise in its own frame), and the translation rate
    R v+ with R of the predicted state xp. alpha = 0, h = dt, xp = x is ``integrate_q``. The
    increment is stored for the next step.
    """
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _base_rotation(xp)
    vx, vy, vz = x[IV], x[IV + 1], x[IV + 2]
    a = alpha * x[IHQ] + h * (r00 * vx + r01 * vy + r02 * vz)
    b = alpha * x[IHQ + 1] + h * (r10 * vx + r11 * vy + r12 * vz)
    c = alpha * x[IHQ + 2] + h * (r20 * vx + r21 * vy + r22 * vz)
    wx = alpha * x[IHQ + 3] + h * x[IV + 3]
    wy = alpha * x[IHQ + 4] + h * x[IV + 4]
    wz = alpha * x[IHQ + 5] + h * x[IV + 5]
    _advance_q(x, a, b, c, wx, wy, wz)
    x[IHQ], x[IHQ + 1], x[IHQ + 2] = a, b, c
    x[IHQ + 3], x[IHQ + 4], x[IHQ + 5] = wx, wy, wz
    for k in range(VJ0, NV):
        x[IHQ + k] = alpha * x[IHQ + k] + h * x[IV + k]
    _advance_joints(x, x[IHQ : IHQ + NVE], 1.0)


#: a step whose length differs from the previous one's by more than this factor (either way)
#: restarts BDF2 with a backward-Euler step
BDF_MAX_RATIO = 2.0


@njit
def bdf_coefficients(x, dt):
    """(alpha, gamma) of the variable-step BDF2 formula y+ = y + alpha dy_prev + gamma dt f(y+)
    with omega = dt / dt_prev: alpha = omega^2 / (1 + 2 omega), gamma = (1 + omega) / (1 + 2
    omega) (1/3, 2/3 at a constant step). Without a usable history (x[HIST_DT] = 0 after a
    reset, a load drop or a contact event; a step ratio beyond BDF_MAX_RATIO) backward Euler:
    (0, 1)."""
    hp = x[IHDT]
    if hp <= 0.0:
        return 0.0, 1.0, 0.0
    om = dt / hp
    if om > BDF_MAX_RATIO:  # a shorter step after a longer one is stable at any ratio
        return 0.0, 1.0, 0.0
    return om * om / (1.0 + 2.0 * om), (1.0 + om) / (1.0 + 2.0 * om), om


@njit
def predict(x, xp, om):
    """The predicted state xp = x (+) om dx_prev (linear extrapolation of the last step's
    increments: configuration, velocities, drum, chamber pressures; om = 0 copies x). The
    step's forces are evaluated and linearised at xp, so the linearisation's error, quadratic
    in the distance from xp to the step's end, is O(dt^4) and the step keeps BDF2's order even
    where the force is not linearised (inertia, Coriolis and gravity terms, the flows'
    dependence on the actuator position)."""
    for i in range(NX):
        xp[i] = x[i]
    if om == 0.0:
        return
    _advance_q(xp, om * x[IHQ], om * x[IHQ + 1], om * x[IHQ + 2], om * x[IHQ + 3], om * x[IHQ + 4], om * x[IHQ + 5])
    _advance_joints(xp, x[IHQ : IHQ + NVE], om)
    for i in range(NV):
        xp[IV + i] += om * x[IHV + i]
    xp[ILD] += om * x[IHQ + 13]
    xp[ILDD] += om * x[IHV + 13]
    for k in range(8):
        xp[IPCH + k] += om * x[IHP + k]


@njit
def _finite(x):
    for i in range(NX):
        if not math.isfinite(x[i]):
            if i >= ITF and i < ITF + NS:  # failure times may be +inf
                if x[i] == math.inf:
                    continue
            return False
    return True


@njit
def _solve(prm, cfg, x, drive, w, out, dt, alpha, gam):
    """Steps 1-4 of the pipeline: the velocity increment w.dv = v+ - x[V] of one step of dt,
    with the contact active set iterated; x is the predicted state (``predict``), where the
    forces are linearised. alpha is the BDF2 history weight less the prediction's (the history
    increments not yet in x), gam the implicit weight (``bdf_coefficients``; (0, 1) with x the
    state itself is backward Euler). Returns (status, active set changed, hydraulic event, and
    the hydraulic energy rates e_pump, e_diss, e_work in W for ``_commit``); a hydraulic event is
    a valve kink within the step (``hydraulic_event``, only checked when the active set stayed).
    x is not modified (but for the pump-line pressures' warm start)."""
    t = x[T]
    q = x[IQ : IQ + NQ]
    v = x[IV : IV + NV]
    h = gam * dt
    # 1. kinematics, inertias, M and bias (eq. 1)
    kinematics(prm, q, w)
    spatial_inertias(prm, x[PAYLOAD], w)
    crba(w)
    _clear(w)
    rnea(prm, v, w.dv, True, w, w.b)  # w.dv is zero here: bias C + G
    drive_inertia(prm, x, drive, w)
    vel = w.vel
    hydraulic = drive[DRIVE_MODE] == DRIVE_HYDRAULIC
    # the history's position increment in velocity coordinates (the base's translation from
    # world to frame-6 coordinates), alpha dq_prev
    R0 = w.R[0]
    d0 = alpha * (R0[0, 0] * x[IHQ] + R0[1, 0] * x[IHQ + 1] + R0[2, 0] * x[IHQ + 2])
    d1 = alpha * (R0[0, 1] * x[IHQ] + R0[1, 1] * x[IHQ + 1] + R0[2, 1] * x[IHQ + 2])
    d2 = alpha * (R0[0, 2] * x[IHQ] + R0[1, 2] * x[IHQ + 1] + R0[2, 2] * x[IHQ + 2])
    for c in range(NC):
        w.mask[c] = -1.0
    ep = ed = ew = 0.0
    changed = False
    for _ in range(MAX_ACTIVE_SET_PASSES):
        _clear_forces(w)
        # 2. supports, friction, ground at the step's end (eqs. 2-8), 3. drive forces
        contact_forces(prm, x, cfg, t + dt, w, out, dt, True, w.mask)
        joint_stops(prm, x, w, True)
        drive_forces(prm, x, drive, t + dt, w, out, True)
        if hydraulic:  # eqs. 9-21
            ep, ed, ew = hydraulic_forces(prm.hyd, x, drive, w, out, dt, h, alpha)
        # 4. dynamics, linearly implicit BDF2 (h = gam dt; alpha = 0, h = dt: backward Euler):
        # (M + h D + h^2 K) dv = h (f - b - K (alpha dq_prev + h v)) + alpha M dv_prev
        dqh = w.dqh  # h v + alpha dq_prev, the same for every row
        for j in range(NVE):
            if j < 3:
                dq = d0 if j == 0 else d1 if j == 1 else d2
            else:
                dq = alpha * x[IHQ + j]
            dqh[j] = h * vel[j] + dq
        hh = h * h
        for i in range(NVE):
            s = w.Qc[i] - w.b[i]
            m = 0.0
            for j in range(NVE):
                s -= w.K[i, j] * dqh[j]
                m += w.M[i, j] * x[IHV + j]
                w.A[i, j] = w.M[i, j] + h * w.D[i, j] + hh * w.K[i, j]
            w.rhs[i] = h * s + alpha * m
        if hydraulic:  # the pressures' implicit increments, eliminated into the velocity system
            hydraulic_implicit(prm.hyd, w, h)
        if not cholesky_solve(w.A, w.rhs, w.dv):
            out[STATUS] = STATUS_SINGULAR
            return STATUS_SINGULAR, changed, False, ep, ed, ew
        # contacts that close or open within the step: solve again with them switched
        if not contact_active_set(prm, cfg, x, w, dt):
            break
        changed = True
    event = hydraulic and not changed and hydraulic_event(prm.hyd, x, w, dt)
    return STATUS_OK, changed, event, ep, ed, ew


@njit
def _commit(prm, x, xp, drive, w, out, dt, alpha, gam, e_pump, e_diss, e_work):
    """Steps 5-6: the new velocity xp[V] + w.dv, integrate q, pressures, bristles, ground,
    time, the energy integrals (rates from ``_solve``, W); store the BDF2 history; finite
    check."""
    t = x[T]
    h = gam * dt
    hydraulic = drive[DRIVE_MODE] == DRIVE_HYDRAULIC
    if hydraulic:
        x[IEN] += dt * e_pump
        x[IEN + 1] += dt * e_diss
        x[IEN + 2] += dt * e_work
        for j in range(4):
            x[IPS + j] = xp[IPS + j]  # the pump-line pressures solved in the step
    # 5. integrate
    for i in range(NV):
        vn = xp[IV + i] + w.dv[i]
        x[IHV + i] = vn - x[IV + i]
        x[IV + i] = vn
    if hydraulic:
        vn = xp[ILDD] + w.dv[13]
        x[IHV + 13] = vn - x[ILDD]
        x[ILDD] = vn
        d = alpha * x[IHQ + 13] + h * vn
        x[ILD] += d
        x[IHQ + 13] = d
        hydraulic_update(prm.hyd, x, xp, drive, w, dt)
    else:
        x[IHV + 13] = 0.0
        x[IHQ + 13] = 0.0
    integrate_q_bdf(x, xp, h, alpha)
    _drive_work(prm, x, drive, out, w, t + dt)
    update_bristles(prm, x, out, w, dt)
    update_ground(prm, x, out, w, t, dt)
    x[T] = t + dt
    x[IHDT] = dt
    # 6. finite check
    if not _finite(x):
        out[STATUS] = STATUS_NONFINITE
        return STATUS_NONFINITE
    out[STATUS] = STATUS_OK
    return STATUS_OK


@njit
def _commit_multirate(prm, x, xp, drive, w, out, dt, alpha, gam, e_pump, e_diss, e_work):
    """``_commit``, then the winch's oil column integrated again in substeps of at most
    ``Hydraulics.winch_substep`` (``hydraulics.winch_substeps``; an option, off by default)."""
    s0 = winch_start(x)
    status = _commit(prm, x, xp, drive, w, out, dt, alpha, gam, e_pump, e_diss, e_work)
    if status != STATUS_OK:
        return status
    winch_substeps(prm.hyd, x, s0, drive, dt, winch_substep_count(prm.hyd, dt), alpha > 0.0)
    if not _finite(x):
        out[STATUS] = STATUS_NONFINITE
        return STATUS_NONFINITE
    return STATUS_OK


@njit
def _commit_substep(prm, x, xp, drive, w, out, h, alpha, gam, e_pump, e_diss, e_work):
    """``_commit`` of a located substep of h (s); with the winch's multirate option, the winch's
    oil column integrated again in its substeps where h is longer than ``Hydraulics.winch_substep``
    (as in a whole step: a located substep may be half the step)."""
    if drive[DRIVE_MODE] == DRIVE_HYDRAULIC and winch_substep_count(prm.hyd, h) > 1:
        return _commit_multirate(prm, x, xp, drive, w, out, h, alpha, gam, e_pump, e_diss, e_work)
    return _commit(prm, x, xp, drive, w, out, h, alpha, gam, e_pump, e_diss, e_work)


@njit
def _located(prm, cfg, x, drive, w, out, dt, hydraulic, tail):
    """The step of dt (s) with an event under ``CraneModel.event_scheme = "located"``: substeps
    from the step's start, each solved with the contact active set iterated. A substep in which
    an event lies and that is longer than the event's length is halved and solved again, so the
    event is located to that length at a cost of about log2(dt / length) solves instead of
    resolving the whole step at it; a substep without one is committed (BDF2 on the history,
    ratio <= 2, or backward Euler), the substeps doubling after it. Every substep's events are
    located, whichever kind the full step's solve found (``hydraulic``: a hydraulic event, else a
    contact closing or opening, or a step of a contact event's tail), so one kind is not crossed
    while the other is located.

    A contact event (the active set changes) is located to ``EVENT_SUBSTEP_LENGTH``; the substep
    that holds it, and the one after it, are backward Euler (the force's kink lies in them:
    monotone, as the default scheme's substeps); it starts the tail: the substeps double up to
    ``EVENT_TAIL_SUBSTEP``, the length at which the steps of the ``EVENT_TAIL_TIME`` after it are
    split (``tail``: this step is one of them) while the contact transient decays. A hydraulic
    event (``hydraulic_event``: a relief, a make-up valve or a void switching) is located to
    ``HYD_EVENT_SUBSTEP_LENGTH``, BDF2 as the default scheme's substeps. The solves, rejected
    halvings included, count as hydraulic-event substeps where the full step found a hydraulic
    event, else as contact-event substeps (``w.counts``). Returns the status."""
    xp = w.xp
    hmin_c = EVENT_SUBSTEP_LENGTH * (1.0 + 1.0e-9)
    hmin_h = HYD_EVENT_SUBSTEP_LENGTH * (1.0 + 1.0e-9)
    count = CNT_HYD_EVENT if hydraulic else CNT_CONTACT_EVENT
    tail_h = dt / event_substeps(dt, EVENT_TAIL_SUBSTEP)
    hmax = tail_h if tail else 0.5 * dt  # in a tail at most tail_h, else from half the step
    h = hmax
    fresh = False  # backward Euler for this substep (a contact event's, and the one after it)
    located = False  # this substep holds the contact event found by halving
    rem = dt
    while rem > 1.0e-9 * dt:
        if h > rem or rem - h < 1.0e-6 * dt:
            h = rem
        if fresh:
            a, g, o = 0.0, 1.0, 0.0
        else:
            a, g, o = bdf_coefficients(x, h)
        predict(x, xp, o)
        status, ch, hyd_event, ep, ed, ew = _solve(prm, cfg, xp, drive, w, out, h, a - o, g)
        w.counts[count] += 1.0
        if status != STATUS_OK:
            return status
        if (ch and h > hmin_c) or (hyd_event and h > hmin_h):
            h = 0.5 * h  # an event lies within: look closer
            continue
        if ch and not fresh:
            fresh = True  # the substep with the kink in backward Euler
            located = True
            continue
        status = _commit_substep(prm, x, xp, drive, w, out, h, a, g, ep, ed, ew)
        if status != STATUS_OK:
            return status
        rem -= h
        if ch or located:  # a contact event resolved in this substep: the tail from here
            x[IEVT] = EVENT_TAIL_TIME
            hmax = tail_h
            located = False
        elif not hyd_event:
            fresh = False
            h = min(2.0 * h, hmax)
    return STATUS_OK


@njit
def step(prm, cfg, x, drive, w, out, dt):
    """Advance the state x (NX,) by one physics step dt (s) in place. Returns the status.

    The step is the linearly implicit variable-step BDF2 formula (second order, L-stable),
    linearised at the predicted state (``predict``), when the state carries the previous step's
    increments; else backward Euler (the first step after a reset or a load drop, and the steps
    of a contact event).

    When a contact closes or opens within the step (an event the fixed step would smear over
    the whole step, with the contacts' 2 ms time scale), the step is redone as backward-Euler
    substeps of at most ``EVENT_SUBSTEP_LENGTH``, and so are the steps of the
    ``EVENT_TAIL_TIME`` after it, while the contact transient decays (lengths, so the event is
    resolved alike at every dt; at the default 1/600 s: 16 substeps, a tail of 2 steps). Under
    ``CraneModel.event_scheme = "located"`` the event's step and the tail's steps, and a step with
    a hydraulic event, go to ``_located`` instead (the events located by halving).
    ``out`` receives the forces at the (last sub)step's predicted state. On a singular iteration
    matrix x is left at its last finite value and on a non-finite result it holds that result
    (``advance`` restores the state its call started from); the status says which.
    """
    xp = w.xp
    alpha, gam, om = bdf_coefficients(x, dt)
    w.counts[CNT_STEPS] += 1.0
    # a step of a contact event's tail: EVENT_TAIL_TIME rounded up to whole steps (1e-6 dt
    # absorbs the rounding of the running difference, so 2/600 s are 2 steps of 1/600 s)
    tail = x[IEVT] > 1.0e-6 * dt
    if tail:
        alpha, gam, om = 0.0, 1.0, 0.0
    elif alpha == 0.0:
        w.counts[CNT_RESTARTS] += 1.0
    predict(x, xp, om)
    status, changed, event, ep, ed, ew = _solve(prm, cfg, xp, drive, w, out, dt, alpha - om, gam)
    if status != STATUS_OK:
        return status
    nh = event_substeps(dt, HYD_EVENT_SUBSTEP_LENGTH)
    if not changed and not tail and event and nh > 1 and prm.scheme[0] == SCHEME_LOCATED:
        return _located(prm, cfg, x, drive, w, out, dt, True, False)
    if not changed and not tail and event and nh > 1:
        # a relief, make-up valve or void switches within the step: nh BDF2 substeps of at
        # most HYD_EVENT_SUBSTEP_LENGTH (variable step: ratio 1 / nh, then 1); the next full
        # step restarts with backward Euler (ratio beyond BDF_MAX_RATIO)
        hs = dt / nh
        w.counts[CNT_HYD_EVENT] += nh
        for _ in range(nh):
            a, g, o = bdf_coefficients(x, hs)
            predict(x, xp, o)
            status, _c, _e, ep, ed, ew = _solve(prm, cfg, xp, drive, w, out, hs, a - o, g)
            if status != STATUS_OK:
                return status
            status = _commit(prm, x, xp, drive, w, out, hs, a, g, ep, ed, ew)
            if status != STATUS_OK:
                return status
        return STATUS_OK
    if changed:
        x[IEVT] = EVENT_TAIL_TIME
    elif tail:
        x[IEVT] -= dt
    else:
        x[IEVT] = 0.0
        if drive[DRIVE_MODE] == DRIVE_HYDRAULIC and winch_substep_count(prm.hyd, dt) > 1:
            return _commit_multirate(prm, x, xp, drive, w, out, dt, alpha, gam, ep, ed, ew)
        return _commit(prm, x, xp, drive, w, out, dt, alpha, gam, ep, ed, ew)
    if prm.scheme[0] == SCHEME_LOCATED:
        return _located(prm, cfg, x, drive, w, out, dt, False, tail)
    ne = event_substeps(dt, EVENT_SUBSTEP_LENGTH)
    hs = dt / ne
    w.counts[CNT_CONTACT_EVENT] += ne
    for _ in range(ne):
        predict(x, xp, 0.0)
        status, _c, _e, ep, ed, ew = _solve(prm, cfg, xp, drive, w, out, hs, 0.0, 1.0)
        if status != STATUS_OK:
            return status
        status = _commit(prm, x, xp, drive, w, out, hs, 0.0, 1.0, ep, ed, ew)
        if status != STATUS_OK:
            return status
    return STATUS_OK


@njit
def evaluate(prm, cfg, x, drive, w, out):
    """Forces and outputs at the current state without advancing it (out[...] refreshed)."""
    q = x[IQ : IQ + NQ]
    kinematics(prm, q, w)
    spatial_inertias(prm, x[PAYLOAD], w)
    _clear(w)
    drive_inertia(prm, x, drive, w)
    for c in range(NC):
        w.mask[c] = -1.0
    contact_forces(prm, x, cfg, x[T], w, out, 0.0, False, w.mask)
    joint_stops(prm, x, w, False)
    drive_forces(prm, x, drive, x[T], w, out, False)
    if drive[DRIVE_MODE] == DRIVE_HYDRAULIC:
        hydraulic_forces(prm.hyd, x, drive, w, out, 0.0, 0.0, 0.0)


@njit
def advance(prm, cfg, x, drive, w, out, dt, n_steps):
    """n_steps physics steps of dt (s); stops early on a failed step. Returns (steps, status).

    The call's energy balance is checked at its end (``energy_check``: STATUS_ENERGY when it
    created energy no drive put in). A step whose result is not finite (STATUS_NONFINITE) leaves
    x as the call found it (kept in w.xs), so what is read afterwards is a finite state. On
    return ``out`` holds the forces at the final state.
    """
    status = STATUS_OK
    done = 0
    kin0, pot0 = 0.0, 0.0
    if n_steps > 0:
        kin0, pot0 = system_energy(prm, cfg, x, drive, w)
        w.energy[0] = 0.0
        w.energy[1] = 0.0
        for i in range(NX):
            w.xs[i] = x[i]
    for _ in range(n_steps):
        status = step(prm, cfg, x, drive, w, out, dt)
        if status != STATUS_OK:
            if status == STATUS_NONFINITE:
                for i in range(NX):
                    x[i] = w.xs[i]
            break
        done += 1
    if status == STATUS_OK and done > 0:
        status = energy_check(prm, cfg, x, drive, w, kin0, pot0)
        out[STATUS] = status
    st = out[STATUS]
    evaluate(prm, cfg, x, drive, w, out)
    out[STATUS] = st
    return done, status


@njit
def derivatives(prm, cfg, x, drive, w, out, xdot):
    """ODE right-hand side dx/dt of the same equations the step integrates (for references).

    Open contacts relax their bristles with BRISTLE_RELAX_TIME; failure times stay fixed
    (bearing-capacity triggers are a step-level event and are not part of this ODE).
    """
    for i in range(NX):
        xdot[i] = 0.0
    t = x[T]
    q = x[IQ : IQ + NQ]
    v = x[IV : IV + NV]
    kinematics(prm, q, w)
    spatial_inertias(prm, x[PAYLOAD], w)
    crba(w)
    _clear(w)
    rnea(prm, v, w.dv, True, w, w.b)
    drive_inertia(prm, x, drive, w)
    for c in range(NC):
        w.mask[c] = -1.0
    contact_forces(prm, x, cfg, t, w, out, 0.0, False, w.mask)
    joint_stops(prm, x, w, False)
    drive_forces(prm, x, drive, t, w, out, False)
    hydraulic = drive[DRIVE_MODE] == DRIVE_HYDRAULIC
    if hydraulic:
        ep, ed, ew = hydraulic_forces(prm.hyd, x, drive, w, out, 0.0, 0.0, 0.0)
        xdot[IEN] = ep
        xdot[IEN + 1] = ed
        xdot[IEN + 2] = ew
        hydraulic_rates(prm.hyd, x, drive, w, xdot)
    for i in range(NVE):
        w.rhs[i] = w.Qc[i] - w.b[i]
        for j in range(NVE):
            w.A[i, j] = w.M[i, j]
    if not cholesky_solve(w.A, w.rhs, w.dv):
        for i in range(NX):
            xdot[i] = math.nan
        return
    if hydraulic:
        xdot[ILD] = x[ILDD]
        xdot[ILDD] = w.dv[13]
    R0 = w.R[0]
    for r in range(3):
        xdot[r] = R0[r, 0] * v[0] + R0[r, 1] * v[1] + R0[r, 2] * v[2]
    _quat_rate(x, xdot, IQ + 3, v[3], v[4], v[5])
    _quat_rate(x, xdot, IQROPE, v[VROPE], v[VROPE + 1], v[VROPE + 2])
    for k in range(3):
        xdot[IQARM + k] = v[VJ0 + k]
    xdot[IQHOIST] = v[VHOIST]
    for i in range(NV):
        xdot[IV + i] = w.dv[i]
    bristle_rates(prm, x, out, w, xdot)
    for i in range(NS):
        g = prm.ground[i]
        if g[0] > 0.0:
            fs = settlement_force(prm, i, out[IGY + i], w.cpos[i, 2])
            xdot[IS + i] = settlement_rate(g, fs, x[IS + i])
    xdot[T] = 1.0


#: the energy check (``energy_check``) of one control call: energy created beyond the drives'
#: work is tolerated up to max(ENERGY_TOL_ABS, ENERGY_TOL_REL * the energy that flowed), J
ENERGY_TOL_ABS = 1.0e3
ENERGY_TOL_REL = 0.1
#: and a kinetic energy beyond the whole machine's at this speed (m/s: a free fall of 127 m;
#: no point of the crane or its load gets near it) plus the drives' work in the call is none
#: that any motion reaches
ENERGY_SPEED = 50.0


@njit
def _drive_work(prm, x, drive, out, w, tref):
    """Add the drive's work over the step just committed to w.energy[0] (and its magnitude to
    w.energy[1]), J: each drive force times its joint's increment (x[HIST_Q], velocity
    coordinates). The ideal servo on q7, q8, q9, q13: its force at the step's end state and
    reference time ``tref`` (s), where the implicit step applies it (the servo law is linear, so
    the linearised force of the step is exactly that one; its value at the predicted state, off
    by kp dq + kd dv, made a call through an impact "create" kJ: tests/test_integrator.py). The
    hydraulic actuators on q7, q8, q9 and the winch drum's L_d: out[TAU_DRIVE], at the step's
    predicted state (the rope between drum and hook is part of the system,
    ``system_energy``). Passive: none."""
    mode = drive[DRIVE_MODE]
    if mode == DRIVE_PASSIVE:
        return
    hydraulic = mode == DRIVE_HYDRAULIC
    for m in range(4):
        if hydraulic:
            vi = int(prm.hyd[H_VIDX + m])
            tau = out[ITAU + m]
        else:
            vi = VJ0 + DRIVEN[m]
            tau = servo_force(prm, x, drive, m, tref)[0]
        e = tau * x[IHQ + vi]
        w.energy[0] += e
        w.energy[1] += abs(e)


@njit
def system_energy(prm, cfg, x, drive, w):
    """(kinetic, potential) energy of everything the drives' work goes into, J: kinetic of the
    13 DoF, the winch drum and the swing motor's reflected inertia (``drive_inertia``); gravity;
    the contact springs against the ground surface under each support (settlement and failure,
    ``ground_surface``), the load and the boom tip against z = 0; the bristles' springs (sigma_0
    z^2 / 2); the end stops' springs; the elastic rope between drum and hook (hydraulic drive).
    Overwrites the kinematics and M in ``w``."""
    q = x[IQ : IQ + NQ]
    kinematics(prm, q, w)
    spatial_inertias(prm, x[PAYLOAD], w)
    crba(w)
    drive_inertia(prm, x, drive, w)
    kin = 0.0
    for i in range(NVE):
        s = 0.0
        for j in range(NVE):
            s += w.M[i, j] * w.vel[j]
        kin += w.vel[i] * s
    kin *= 0.5
    pot = potential_energy(prm, x[PAYLOAD], w) + _contact_spring_energy(prm, cfg, x, w)
    for c in range(NC):
        for a in range(2):
            z = x[IZ + 2 * c + a]
            pot += 0.5 * prm.lugre[c, a, 2] * z * z
    for r in range(3):
        qv = x[QI_OF_V[int(prm.limits[r, 0])]]
        pen = 0.0
        if qv < prm.limits[r, 1]:
            pen = prm.limits[r, 1] - qv
        elif qv > prm.limits[r, 2]:
            pen = qv - prm.limits[r, 2]
        pot += 0.5 * prm.limits[r, 3] * pen * pen
    if drive[DRIVE_MODE] == DRIVE_HYDRAULIC:
        stretch = x[IQHOIST] - x[ILD]
        if stretch > 0.0:
            pot += 0.5 * prm.hyd[H_ROPE_K] * stretch * stretch
    return kin, pot


@njit
def energy_check(prm, cfg, x, drive, w, kin0, pot0):
    """The energy check of a control call that started at (kin0, pot0) (``system_energy``);
    STATUS_ENERGY when either rule fires, else STATUS_OK; w.energy[2:4] keep (created,
    tolerance).

    1. Balance: the energy created, E1 - E0 - W (W the drives' work, ``_drive_work``), against
       the tolerance max(ENERGY_TOL_ABS, ENERGY_TOL_REL * F), F = kin0 + kin1 + |pot1 - pot0|
       + the sum of the drive work's magnitudes (the energy that flowed in the call).
    2. Bound: a kinetic energy kin1 beyond the whole machine's (payload included) at
       ENERGY_SPEED plus the drive work's magnitudes of the call: a state no motion reaches
       (set from outside, or diverging faster than the balance sees).

    Why this tolerance: the physics creates no energy (contacts, friction, dampers and the
    oil's losses only take it; the ground only sinks), so a positive balance is the
    integrator's error, a small fraction of the energy that flows (the linearly implicit BDF2
    and the backward-Euler event substeps are dissipative), plus the approximations of the sum
    (the drive work from the forces at the predicted state, the servo's linearisation, soil
    rebound under a lightened pad), a few hundred J at most: ENERGY_TOL_ABS. Measured at the
    default step over tip-overs, ground failures, load drops, a slack rope, hydraulic
    manoeuvres and bang-bang valve sequences (0.1 s and 1 s calls) and the slew-pumped empty
    hook of tests/test_rope.py, the created energy stayed below 0.2 of the tolerance. A
    numerical blow-up, such as the old rope chart's at its lock (1e11 to 1e34 J in one control
    step), creates energy that is itself most of what flows, so it is caught at any scale; a
    false alarm needs an error of 10 % of the flow."""
    kin1, pot1 = system_energy(prm, cfg, x, drive, w)
    created = kin1 + pot1 - kin0 - pot0 - w.energy[0]
    flow = kin0 + kin1 + abs(pot1 - pot0) + w.energy[1]
    tol = max(ENERGY_TOL_ABS, ENERGY_TOL_REL * flow)
    w.energy[2] = created
    w.energy[3] = tol
    if created > tol or not math.isfinite(created):
        return STATUS_ENERGY
    # the kinetic energy no motion of the machine reaches: all of it at ENERGY_SPEED, and what
    # the drives put in during the call
    m = x[PAYLOAD]
    for b in range(NB):
        m += prm.body_mass[b]
    if kin1 > 0.5 * m * ENERGY_SPEED * ENERGY_SPEED + w.energy[1]:
        return STATUS_ENERGY
    return STATUS_OK


@njit
def _quat_rate(x, xdot, i, wx, wy, wz):
    """d/dt of the unit quaternion x[i:i + 4] turning at the body-frame rate (wx, wy, wz)."""
    qw, qx, qy, qz = x[i], x[i + 1], x[i + 2], x[i + 3]
    xdot[i] = 0.5 * (-qx * wx - qy * wy - qz * wz)
    xdot[i + 1] = 0.5 * (qw * wx + qy * wz - qz * wy)
    xdot[i + 2] = 0.5 * (qw * wy - qx * wz + qz * wx)
    xdot[i + 3] = 0.5 * (qw * wz + qx * wy - qy * wx)


@njit
def _contact_spring_energy(prm, cfg, x, w):
    """The contact springs' energy, J, against the ground surface under each support
    (settlement and failure, ``ground_surface`` at x[T]) and z = 0 for the load and the boom
    tip (needs ``kinematics``)."""
    e = 0.0
    for c in range(NC):
        if cfg[c] == 0.0:
            continue
        _, _, pz = contact_point(prm, w, c)
        y = 0.0
        if c < NS:
            y, _ = ground_surface(prm, x, c, x[T], 0.0)
        d = y - pz
        if d > 0.0:
            e += 0.5 * prm.sup_kc[c, 0] * d * d
    return e


@njit
def mechanical_energy(prm, cfg, x, w):
    """Kinetic + gravitational + contact-spring energy, J (out-of-step diagnostic); the springs
    against the current ground surface (rigid, settled or failed)."""
    q = x[IQ : IQ + NQ]
    v = x[IV : IV + NV]
    kinematics(prm, q, w)
    spatial_inertias(prm, x[PAYLOAD], w)
    crba(w)
    return kinetic_energy(w, v) + potential_energy(prm, x[PAYLOAD], w) + _contact_spring_energy(prm, cfg, x, w)
