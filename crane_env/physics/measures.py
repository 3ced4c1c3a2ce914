"""Derived outputs: base Euler angles, the paper's q1..q13, support polygon, stability margins.

Conventions
-----------
- World frame = the paper's frame 0: z up, ground plane z = 0. Upright, the carrier's frame 6
  is ``Rz(pi/2)`` from the world frame (the DH rows 1-5 at q4 = q6 = 0, q5 = -pi/2).
- Base roll, pitch, yaw (rad): the Z-Y-X Euler angles of ``R_rel = Rz(-pi/2) R_0^6``, i.e.
  yaw about world z, then pitch about the carrier's y6 axis (nose down positive), then roll
  about its long axis x6 (left side up... positive roll lifts the left side, y6). Zero upright.
- Tilt (rad): angle between z6 and world z, arccos(R[2, 2]); regular in every orientation.
- The paper's q4, q5, q6: with ``R_pre = Rz(pi/2) Rx(pi/2) Rz(pi/2) Rx(pi/2)`` (links 1-3) the
  chain of links 4-6 gives ``R_pre^T R_0^6 Rx(pi) = Rz(q4) Ry(q5) Rz(-q6)``, a Z-Y-Z set read
  with q5 in (-pi, 0) (upright q5 = -pi/2); it locks at a 90 degree tilt, where q4 and q6 are
  reported with q6 = 0. q1, q2, q3 follow from the position of A.

Stability (all on the ground plane, world x-y):
- support polygon: convex hull of the loaded supports (F_n > 0);
- stability margin (m): signed distance from the centre of pressure sum(F_n p) / sum(F_n) to
  the nearest polygon edge, positive inside; 0 with fewer than three loaded supports (the
  crane then stands on an edge or a point: it is tipping);
- force-angle measure (Papadopoulos and Rey 1996), N rad: for each polygon edge (tip-over
  axis) the angle between the net force on the machine's centre of mass that the supports must
  carry (f_r = -sum of support forces) and the edge normal through the centre of mass, signed
  positive while the force passes inside; the measure is min over edges of theta_i |f_r|.
"""

from __future__ import annotations

import math

import numpy as np

from crane_env.physics._jit import njit
from crane_env.physics.dynamics import rope_chart
from crane_env.physics.state import (
    IC_HULL,
    IC_LOAD,
    IC_TIP,
    IFN,
    IFT,
    IPAY,
    IPCH,
    IQ,
    IQARM,
    IQHOIST,
    IQROPE,
    IROPE,
    IT,
    IV,
    IXSP,
    NB,
    NC,
    NS,
    VJ0,
)

_HALF_PI = 0.5 * math.pi
# R_pre = Rz(pi/2) Rx(pi/2) Rz(pi/2) Rx(pi/2): rotation of links 1-3 (the translations)
_R_PRE = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])


@njit
def base_rpy(R):
    """Roll, pitch, yaw (rad) of the base rotation R (3, 3) = R_0^6 (see module docstring)."""
    # R_rel = Rz(-pi/2) R: rows (R[1], -R[0], R[2])
    r00, r10, r20 = R[1, 0], -R[0, 0], R[2, 0]
    r21, r22 = R[2, 1], R[2, 2]
    yaw = math.atan2(r10, r00)
    pitch = -math.asin(max(-1.0, min(1.0, r20)))
    roll = math.atan2(r21, r22)
    return roll, pitch, yaw


@njit
def tilt_angle(R):
    """Angle (rad) between the carrier's z6 axis and world z."""
    return math.acos(max(-1.0, min(1.0, R[2, 2])))


def paper_base_coordinates(R: np.ndarray, p: np.ndarray, d6: float = 0.66, a6: float = 1.0) -> np.ndarray:
    """The paper's q1..q6 (m, m, m, rad, rad, rad) of the base pose (R_0^6, position of A)."""
    Rz = _R_PRE.T @ R @ np.diag([1.0, -1.0, -1.0])  # Rx(pi)
    # Z-Y-Z: Rz(a) Ry(b) Rz(c) with b in (-pi, 0)
    cb = max(-1.0, min(1.0, Rz[2, 2]))
    q5 = -math.acos(cb)
    if abs(math.sin(q5)) > 1e-9:
        q4 = math.atan2(-Rz[1, 2], -Rz[0, 2])
        c = math.atan2(-Rz[2, 1], Rz[2, 0])
    else:  # locked: report q6 = 0
        c = 0.0
        q4 = math.atan2(Rz[1, 0], Rz[0, 0])
    q6 = -c
    # position: A = p123 + R_05 (a6 cos q6, a6 sin q6, d6), p123 = (q2, q3, q1)
    c4, s4, c5, s5 = math.cos(q4), math.sin(q4), math.cos(q5), math.sin(q5)
    rz4 = np.array([[c4, -s4, 0], [s4, c4, 0], [0, 0, 1.0]])
    rz5 = np.array([[c5, -s5, 0], [s5, c5, 0], [0, 0, 1.0]])
    rxm = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # Rx(-pi/2)
    R05 = _R_PRE @ rz4 @ rxm @ rz5 @ rxm
    t = np.array([a6 * math.cos(q6), a6 * math.sin(q6), d6])
    p123 = p - R05 @ t
    return np.array([p123[2], p123[0], p123[1], q4, q5, q6])


@njit
def _hull(cpos, loaded, hull):
    """Convex hull (counter-clockwise, gift wrapping) of the supports i with loaded[i] (points
    cpos[i, :2]); returns its size. ``loaded`` is a bit set over the supports (bit i: support
    i carries load), so the kernel allocates nothing."""
    n = 0
    start = -1
    for i in range(NS):
        if loaded & (1 << i):
            n += 1
            # leftmost point (lowest x, then lowest y)
            if start < 0:
                start = i
            elif cpos[i, 0] < cpos[start, 0] or (cpos[i, 0] == cpos[start, 0] and cpos[i, 1] < cpos[start, 1]):
                start = i
    if n == 0:
        return 0
    m = 0
    cur = start
    while True:
        hull[m] = cur
        m += 1
        nxt = cur  # the next loaded support after cur, cyclically
        for k in range(1, NS + 1):
            j = (cur + k) % NS
            if loaded & (1 << j):
                nxt = j
                break
        for i in range(NS):
            if i == cur or not (loaded & (1 << i)):
                continue
            a, b, c = cur, nxt, i
            bx, by = cpos[b, 0] - cpos[a, 0], cpos[b, 1] - cpos[a, 1]
            cx, cy = cpos[c, 0] - cpos[a, 0], cpos[c, 1] - cpos[a, 1]
            cross = bx * cy - by * cx
            if cross < 0.0:
                nxt = i
            elif cross == 0.0:
                # collinear: keep the farther one
                db = bx**2 + by**2
                dc = cx**2 + cy**2
                if dc > db:
                    nxt = i
        cur = nxt
        if cur == start or m >= n:
            break
    return m


@njit
def stability(cpos, out, com, hull):
    """Stability measures from the support forces in ``out`` and contact points ``cpos`` (NC, 3;
    the supports' rows are read).

    Returns (margin m, force_angle N rad, cop_x, cop_y, n_hull); ``hull`` (8,) int receives the
    support indices of the polygon, counter-clockwise. ``com`` (3,) is the machine's centre of
    mass (m, world).
    """
    loaded = 0
    ftot = 0.0
    cx = 0.0
    cy = 0.0
    frx = 0.0
    fry = 0.0
    frz = 0.0
    for i in range(NS):
        fn = out[IFN + i]
        frx -= out[IFT + 2 * i]
        fry -= out[IFT + 2 * i + 1]
        frz -= fn
        if fn > 0.0:
            loaded |= 1 << i
            ftot += fn
            cx += fn * cpos[i, 0]
            cy += fn * cpos[i, 1]
    if ftot > 0.0:
        cx /= ftot
        cy /= ftot
    m = _hull(cpos, loaded, hull)
    if m < 3:
        return 0.0, 0.0, cx, cy, m
    margin = math.inf
    fa = math.inf
    fmag = math.sqrt(frx * frx + fry * fry + frz * frz)
    for e in range(m):
        a = hull[e]
        b = hull[(e + 1) % m]
        ex = cpos[b, 0] - cpos[a, 0]
        ey = cpos[b, 1] - cpos[a, 1]
        L = math.sqrt(ex * ex + ey * ey)
        if L == 0.0:
            continue
        ex /= L
        ey /= L
        # inward normal of a counter-clockwise polygon edge: (-ey, ex)
        d = (cx - cpos[a, 0]) * -ey + (cy - cpos[a, 1]) * ex
        if d < margin:
            margin = d
        # force angle: axis a_i along the edge (horizontal), l_i = CoM offset normal to it
        # l_i: normal from the centre of mass to the tip-over axis (Papadopoulos-Rey)
        lx = cpos[a, 0] - com[0]
        ly = cpos[a, 1] - com[1]
        lz = cpos[a, 2] - com[2]
        s = lx * ex + ly * ey
        lx -= s * ex
        ly -= s * ey
        ll = math.sqrt(lx * lx + ly * ly + lz * lz)
        s = frx * ex + fry * ey
        fx = frx - s * ex
        fy = fry - s * ey
        fz = frz
        ff = math.sqrt(fx * fx + fy * fy + fz * fz)
        if ll == 0.0 or ff == 0.0:
            continue
        cosang = (fx * lx + fy * ly + fz * lz) / (ff * ll)
        th = math.acos(max(-1.0, min(1.0, cosang)))
        # sign: positive while f passes on the inner side of the axis: (l x f) . a > 0 for
        # the counter-clockwise edge direction a = (ex, ey, 0)
        cr = (ly * fz - lz * fy) * ex + (lz * fx - lx * fz) * ey
        sgn = 1.0 if cr >= 0.0 else -1.0
        val = sgn * th * fmag
        if val < fa:
            fa = val
    return margin, fa, cx, cy, m


@njit
def center_of_mass(prm, payload, w, com):
    """Centre of mass of the whole machine (with payload) into com (3,), m; returns the mass."""
    mt = 0.0
    com[0] = com[1] = com[2] = 0.0
    for bi in range(NB):
        m = prm.body_mass[bi] + (payload if bi == NB - 1 else 0.0)
        if m == 0.0:
            continue
        Rb = w.R[bi]
        for r in range(3):
            c = w.p[bi, r]
            for a in range(3):
                c += Rb[r, a] * prm.body_com[bi, a]
            com[r] += m * c
        mt += m
    for r in range(3):
        com[r] /= mt
    return mt


# --------------------------------------------------------------------------- measures
#: Named entries of the measures vector ``m`` that :func:`measure` fills after every step: the
#: physical quantities a task reads (Gymnasium's MuJoCo envs read ``data.qpos``/``sensordata``
#: the same way). (name, size, unit); offsets M_<NAME> below, derived from this table.
MEASURES = (
    ("roll", 1, "rad"),
    ("pitch", 1, "rad"),
    ("yaw", 1, "rad"),
    ("roll_rate", 1, "rad/s"),
    ("pitch_rate", 1, "rad/s"),
    ("yaw_rate", 1, "rad/s"),
    ("base_position", 3, "m"),  # world position of point A (origin of frame 6)
    ("tilt", 1, "rad"),
    # q7, q8, q9, the rope's angles in the simulator's chart (computed from its quaternion:
    # dynamics.rope_chart with Rx(ROPE_CHART_ROTATION), q10 in-plane swing, q11 = pi/2 + the
    # out-of-plane sway, q12 hook spin; output only, they lock for a rope along the luff axis), q13
    ("joints", 7, "rad, rad, m, rad, rad, rad, m"),
    # qd7, qd8, qd9, the rope frame's angular velocity in its own axes x12, y12, z12 (the
    # spherical joint's velocity, regular everywhere: not the angles' rates), qd13
    ("joint_rates", 7, "rad/s, m/s"),
    ("sway", 2, "rad"),  # in the luffing plane (away from the swing axis +), out of it (ccw +)
    ("hook", 3, "m"),  # world position of the hook (frame 13 origin)
    ("normal_force", NS, "N"),  # the eight supports
    ("weight", 1, "N"),  # machine + payload, |g| m_total
    ("margin", 1, "m"),  # stability margin (inf with no polygon edge; 0 under three supports)
    ("force_angle", 1, "N rad"),
    ("pressures", 8, "Pa"),  # (P_1, P_2) of swing, boom, telescope, winch
    ("spools", 4, "stroke"),  # x_sp of the four valves
    ("payload", 1, "kg"),
    ("tip_ground_force", 1, "N"),  # boom head on the ground
    ("load_ground_force", 1, "N"),  # hook/load on the ground
    ("hull_ground_force", 1, "N"),  # carrier, superstructure and boom length on the ground (summed)
    ("rope_tension", 1, "N"),
    ("time", 1, "s"),
)


def _measure_offsets():
    off, o = {}, 0
    for name, n, _ in MEASURES:
        off[name] = o
        o += n
    return off, o


_M_OFF, NM = _measure_offsets()
M_ROLL = _M_OFF["roll"]
M_PITCH = _M_OFF["pitch"]
M_YAW = _M_OFF["yaw"]
M_ROLL_RATE = _M_OFF["roll_rate"]
M_PITCH_RATE = _M_OFF["pitch_rate"]
M_YAW_RATE = _M_OFF["yaw_rate"]
M_BASE_POSITION = _M_OFF["base_position"]
M_TILT = _M_OFF["tilt"]
M_JOINTS = _M_OFF["joints"]
M_JOINT_RATES = _M_OFF["joint_rates"]
M_SWAY = _M_OFF["sway"]
M_HOOK = _M_OFF["hook"]
M_NORMAL_FORCE = _M_OFF["normal_force"]
M_WEIGHT = _M_OFF["weight"]
M_MARGIN = _M_OFF["margin"]
M_FORCE_ANGLE = _M_OFF["force_angle"]
M_PRESSURES = _M_OFF["pressures"]
M_SPOOLS = _M_OFF["spools"]
M_PAYLOAD = _M_OFF["payload"]
M_TIP_GROUND_FORCE = _M_OFF["tip_ground_force"]
M_LOAD_GROUND_FORCE = _M_OFF["load_ground_force"]
M_HULL_GROUND_FORCE = _M_OFF["hull_ground_force"]
M_ROPE_TENSION = _M_OFF["rope_tension"]
M_TIME = _M_OFF["time"]


def measure_slice(name: str) -> slice:
    """The slice of entry ``name`` in the measures vector."""
    for n, size, _ in MEASURES:
        if n == name:
            return slice(_M_OFF[n], _M_OFF[n] + size)
    raise KeyError(f"no measure named {name!r}; known: {[n for n, _, _ in MEASURES]}")


@njit
def sway_angles(prm, w):
    """Load sway from plumb (rad): the rope (boom tip to hook) against the gravity direction, in
    the luffing plane (positive away from the swing axis) and out of it (positive
    counter-clockwise seen from above). Needs the kinematics in ``w``."""
    rx = w.p[7, 0] - w.p[3, 0]
    ry = w.p[7, 1] - w.p[3, 1]
    rz = w.p[7, 2] - w.p[3, 2]
    g = prm.gravity
    gn = math.sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2])
    if gn == 0.0:
        gn = 1.0
    dx, dy, dz = g[0] / gn, g[1] / gn, g[2] / gn  # down
    lx, ly, lz = w.R[1, 0, 2], w.R[1, 1, 2], w.R[1, 2, 2]  # luff axis z7
    # outward (away from the swing axis) = up x luff (up = -down)
    ox = -(ly * -dz - lz * -dy)
    oy = -(lz * -dx - lx * -dz)
    oz = -(lx * -dy - ly * -dx)
    on = math.sqrt(ox * ox + oy * oy + oz * oz)
    if on > 0.0:
        ox, oy, oz = ox / on, oy / on, oz / on
    rd = rx * dx + ry * dy + rz * dz
    s_in = math.atan2(rx * ox + ry * oy + rz * oz, rd)
    s_out = math.atan2(-(rx * lx + ry * ly + rz * lz), rd)
    return s_in, s_out


@njit
def measure(prm, x, out, w, com, hull, m):
    """Fill the measures vector ``m`` (NM,) at the current state (table ``MEASURES``).

    Needs ``evaluate`` (forces in ``out``, kinematics in ``w``) at that state; ``com`` (3,) and
    ``hull`` (8,) int are work arrays (centre of mass, support polygon).
    """
    R = w.R[0]
    roll, pitch, yaw = base_rpy(R)
    wx, wy, wz = x[IV + 3], x[IV + 4], x[IV + 5]
    cr, sr = math.cos(roll), math.sin(roll)
    cp = math.cos(pitch)
    if abs(cp) < 1e-6:
        cp = 1e-6
    m[M_ROLL] = roll
    m[M_PITCH] = pitch
    m[M_YAW] = yaw
    # Z-Y-X Euler rates from the body angular velocity
    m[M_ROLL_RATE] = wx + math.tan(pitch) * (sr * wy + cr * wz)
    m[M_PITCH_RATE] = cr * wy - sr * wz
    m[M_YAW_RATE] = (sr * wy + cr * wz) / cp
    for i in range(3):
        m[M_BASE_POSITION + i] = x[IQ + i]
    m[M_TILT] = tilt_angle(R)
    for i in range(3):
        m[M_JOINTS + i] = x[IQARM + i]
    q10, q11, q12 = rope_chart(x[IQROPE], x[IQROPE + 1], x[IQROPE + 2], x[IQROPE + 3], prm.dh[3, 4])
    m[M_JOINTS + 3] = q10
    m[M_JOINTS + 4] = q11
    m[M_JOINTS + 5] = q12
    m[M_JOINTS + 6] = x[IQHOIST]
    for i in range(7):
        m[M_JOINT_RATES + i] = x[IV + VJ0 + i]
    s_in, s_out = sway_angles(prm, w)
    m[M_SWAY] = s_in
    m[M_SWAY + 1] = s_out
    for i in range(3):
        m[M_HOOK + i] = w.p[7, i]
    g = prm.gravity
    gn = math.sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2])
    if gn == 0.0:
        gn = 1.0
    mt = center_of_mass(prm, x[IPAY], w, com)
    m[M_WEIGHT] = mt * gn
    for i in range(NS):
        m[M_NORMAL_FORCE + i] = out[IFN + i]
    margin, fa, _, _, _ = stability(w.cpos, out, com, hull)
    m[M_MARGIN] = margin
    m[M_FORCE_ANGLE] = fa
    for i in range(8):
        m[M_PRESSURES + i] = x[IPCH + i]
    for i in range(4):
        m[M_SPOOLS + i] = x[IXSP + i]
    m[M_PAYLOAD] = x[IPAY]
    m[M_TIP_GROUND_FORCE] = out[IFN + IC_TIP]
    m[M_LOAD_GROUND_FORCE] = out[IFN + IC_LOAD]
    fh = 0.0
    for c in range(IC_HULL, NC):
        fh += out[IFN + c]
    m[M_HULL_GROUND_FORCE] = fh
    m[M_ROPE_TENSION] = out[IROPE]
    m[M_TIME] = x[IT]
