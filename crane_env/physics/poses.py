"""The machine's numbers, read from a :class:`~crane_env.physics.model.CraneModel`.

Pure functions of a model (nothing here holds state that outlives a call) for the *nominal*
crane: upright, unsettled (no support deflection), on its outriggers unless ``mode`` says
"wheels", the rope hanging plumb. Everything is computed from the model's own kinematics and
hydraulics (the compiled :func:`~crane_env.physics.dynamics.kinematics` over
:func:`~crane_env.physics.model.pack`, or a :class:`~crane_env.physics.simulator.Simulator`
reset with ``settle=False``), so a consumer that reads its numbers here is right for any crane
that passes :class:`CraneModel` validation, not only for the reference one.

>>> from crane_env.physics import reference
>>> from crane_env.physics import poses
>>> m = reference()
>>> poses.boom_foot(m)                          # BoomFoot(radius=1.51, height=2.75), m
>>> poses.elevation_for_radius(m, 10.0, 14.0)   # rad, the boom tip 10 m from the swing axis
>>> poses.drive_speeds(m)                       # full-lever speeds, rad/s, rad/s, m/s, m/s

The most used ones are also members of :class:`CraneModel` (``model.boom_foot``, ``model.g``,
``model.hook_position(...)``, ...).

Conventions (those of :meth:`Simulator.reset`): ``swing`` q7 (rad), ``elevation`` the boom's
angle above horizontal (rad, q8 = pi/2 + elevation), ``telescope`` q9 (m), ``rope`` q13 (m),
``yaw`` the carrier's heading (rad); world frame: the ground is the plane z = 0, the swing axis
passes through the base point A (frame 6 origin) at the world origin's x, y.
"""

from __future__ import annotations

import collections
import functools
import math
import threading
from typing import NamedTuple

import numpy as np

from crane_env.physics.model import CraneModel

__all__ = [
    "BoomFoot",
    "DriveSpeeds",
    "boom_foot",
    "boom_tip_height",
    "boom_tip_position",
    "drive_speeds",
    "elevation_for_radius",
    "gravity",
    "hook_position",
    "support_inradius",
    "support_labels",
]

#: offsets of the luffing geometry below this (m; rad for directions) are kinematic round-off
#: (cos(pi/2) = 6e-17 in the DH rows' rotations) and are taken as exactly zero
ROUND_OFF = 1.0e-9


class BoomFoot(NamedTuple):
    """The boom's luff axis (its pivot on the cabin) on the nominal crane."""

    radius: float  # m, horizontal distance from the swing axis
    height: float  # m, above the ground


class DriveSpeeds(NamedTuple):
    """Full-lever speed of each drive function (see :func:`drive_speeds`)."""

    swing: float  # rad/s, q7
    boom: float  # rad/s, boom elevation
    telescope: float  # m/s, q9
    rope: float  # m/s, rope paid in or out at the drum


def _check(model) -> CraneModel:
    if not isinstance(model, CraneModel):
        raise ValueError(f"model must be a CraneModel, got {type(model).__name__}")
    return model


@functools.lru_cache(maxsize=8)
def _params(model: CraneModel):
    from crane_env.physics.model import pack

    return pack(model)


#: each thread's scratch simulators, a few models each, the least recently used dropped
_scratch = threading.local()
_SCRATCH_MODELS = 4


def _simulator(model: CraneModel):
    """A scratch simulator of ``model``, kept for the next call in the same thread: one per
    thread, since its state changes in every call (the batched vector env resets its envs on
    several threads at once)."""
    from crane_env.physics.simulator import Simulator

    sims = getattr(_scratch, "sims", None)
    if sims is None:
        sims = _scratch.sims = collections.OrderedDict()
    sim = sims.pop(model, None)
    if sim is None:
        sim = Simulator(model)
        while len(sims) >= _SCRATCH_MODELS:
            sims.popitem(last=False)
    sims[model] = sim
    return sim


def _nominal(model: CraneModel, swing, elevation, telescope, rope, mode, yaw):
    """The cached simulator of ``model`` reset to the nominal pose (unsettled, rope plumb)."""
    sim = _simulator(model)
    if rope is None:
        rope = model.geometry.rope_range[0]
    sim.reset(
        swing=swing, elevation=elevation, telescope=telescope, rope=rope, payload=0.0, mode=mode, yaw=yaw, settle=False
    )
    return sim


def gravity(model: CraneModel) -> float:
    """Magnitude of gravity, m/s^2 (``model.gravity.g``; a site slope tilts its direction only)."""
    return float(_check(model).gravity.g)


def support_labels(model: CraneModel) -> tuple[str, ...]:
    """The supports' short labels in model order (``Support.label``: a, b, c, d outriggers and
    e, f, g, h wheels on the reference crane)."""
    return tuple(s.label for s in _check(model).supports)


def hook_position(
    model: CraneModel,
    swing: float,
    elevation: float,
    telescope: float,
    rope: float,
    mode: str = "outriggers",
    yaw: float = 0.0,
) -> np.ndarray:
    """World position (m, (3,)) of the hook (frame 13 origin) in a pose of the nominal crane:
    ``Simulator(model).reset(swing, elevation, telescope, rope, mode=mode, yaw=yaw,
    settle=False).hook_position``. Raises ValueError for a pose outside the joint ranges."""
    return _nominal(_check(model), swing, elevation, telescope, rope, mode, yaw).hook_position


def boom_tip_position(
    model: CraneModel,
    swing: float,
    elevation: float,
    telescope: float,
    rope: float | None = None,
    mode: str = "outriggers",
    yaw: float = 0.0,
) -> np.ndarray:
    """World position (m, (3,)) of the boom tip (frame 9 origin, where the rope leaves the boom)
    in a pose of the nominal crane, as ``Simulator.boom_tip`` after a reset with
    ``settle=False`` (the rope length does not move it; default the shortest)."""
    return _nominal(_check(model), swing, elevation, telescope, rope, mode, yaw).boom_tip


class _Luffing(NamedTuple):
    """The luffing plane of the nominal crane (coordinates: u radial outward, n horizontal
    counter-clockwise of u, z up; origin on the swing axis at the base point A)."""

    foot_u: float  # m, the luff axis' radius
    foot_z: float  # m, its height above A
    lateral: float  # m, the tip's offset from the luffing plane through the swing axis
    rho: float  # m, the tip's distance from the luff axis
    phi: float  # rad, the tip's angle above horizontal at elevation 0
    sense: float  # +1: the tip rises with the elevation (-1 for a luff axis the other way)


def _snap(v: np.ndarray, tol: float) -> np.ndarray:
    v = np.array(v, dtype=float)
    v[np.abs(v) < tol] = 0.0
    return v


@functools.lru_cache(maxsize=64)
def _luffing(model: CraneModel, telescope: float) -> _Luffing:
    """Luffing geometry from the compiled kinematics with the base at the origin, upright, and
    swing 0: the luff axis (joint 8 turns about z of frame 7 through its origin), the
    telescope's direction (frame 8 z, along which joint 9 slides) at elevation 0 and 90 deg,
    and the tip's offset from the luff axis with the telescope at q9 = 0 (rows 8-9's own
    offsets). The tip is then ``foot + c + telescope b``, turning about the luff axis."""
    from crane_env.physics.dynamics import kinematics, make_work

    prm = _params(model)
    w = make_work()
    from crane_env.physics import state as L

    q = np.zeros(L.NQ)
    q[3] = 1.0  # unit quaternion: frame 6 = world, A at the origin
    q[L.Q_ARM] = (0.0, 0.5 * math.pi, 0.0)
    q[L.IQROPE] = 1.0  # the rope's spherical joint at rest (R_9^12 = 1)
    q[L.Q_HOIST] = model.geometry.rope_range[0]
    kinematics(prm, q, w)
    foot = w.p[1].copy()  # on the luff axis
    axis = w.R[1][:, 2].copy()  # the luff axis' direction
    c0 = w.p[3] - w.p[1]  # the tip from the luff axis with the telescope at q9 = 0
    b0 = w.R[2][:, 2].copy()  # the telescope's direction, elevation 0
    q[8] = math.pi
    kinematics(prm, q, w)
    b90 = w.R[2][:, 2].copy()  # elevation 90 deg
    h = _snap(b0[:2], ROUND_OFF)
    if not np.any(h):
        raise ValueError("the boom is vertical at elevation 0: no luffing plane")
    u = h / math.hypot(h[0], h[1])
    n = np.array([-u[1], u[0]])

    def plane(v):
        return _snap((v[:2] @ u, v[:2] @ n, v[2]), ROUND_OFF)

    fu, fn, fz = plane(foot)
    cu, cn, cz = plane(c0)
    bu, bn, bz = plane(b0)
    au, _, az = plane(b90)
    xu, _, xz = plane(axis)
    if xu != 0.0 or xz != 0.0:
        raise ValueError("the luff axis must be horizontal and square to the boom (a vertical luffing plane)")
    vu, vz = cu + telescope * bu, cz + telescope * bz
    sense = 1.0 if bu * az - bz * au > 0.0 else -1.0
    lateral = fn + cn + telescope * bn
    return _Luffing(float(fu), float(fz), float(lateral), math.hypot(vu, vz), math.atan2(vz, vu), sense)


def boom_foot(model: CraneModel, mode: str = "outriggers") -> BoomFoot:
    """The boom foot (luff axis) of the nominal crane: its radius from the swing axis (m) and
    its height above the ground (m) standing on ``mode`` ("outriggers": the lowest pad at the
    ground; "wheels": the lowest wheel). 1.51 m and 2.75 m on the reference crane's outriggers."""
    if mode not in ("outriggers", "wheels"):
        raise ValueError(f"mode must be 'outriggers' or 'wheels', got {mode!r}")
    lf = _luffing(_check(model), model.geometry.telescope_range[0])
    ground = model.lowest_contact("wheel" if mode == "wheels" else "outrigger")
    return BoomFoot(lf.foot_u, lf.foot_z - ground)


def elevation_for_radius(model: CraneModel, radius: float, telescope: float, point: str = "tip") -> float:
    """Boom elevation (rad above horizontal) that puts the boom tip (``point="tip"``) or the
    plumb hook (``point="hook"``) ``radius`` m from the swing axis with the telescope at
    ``telescope`` m, on the nominal crane (the solution with the tip rising towards the swing
    axis, acos's branch).

    Tip: the tip turns about the luff axis on a circle (radius rho, angle phi at elevation 0,
    both from the kinematics), so ``foot + rho cos(elevation + phi) = radius``; on the reference
    crane that is ``acos((radius - 1.51) / telescope)``. Hook: the tip's solution refined by
    Newton steps on :func:`hook_position` to 1e-9 m (the hook hangs plumb under the tip, so on a
    crane whose rope rows carry no offsets, like the reference one, the two agree). Raises
    ValueError when the radius is out of reach. The result is not checked against the
    elevation range."""
    if point not in ("tip", "hook"):
        raise ValueError(f"point must be 'tip' or 'hook', got {point!r}")
    radius, telescope = float(radius), float(telescope)
    if not (math.isfinite(radius) and math.isfinite(telescope) and telescope > 0.0):
        raise ValueError(f"radius and telescope must be finite, telescope > 0, got {radius!r}, {telescope!r}")
    lf = _luffing(_check(model), telescope)
    inplane = radius
    if lf.lateral != 0.0:
        if abs(radius) < abs(lf.lateral):
            raise ValueError(f"radius {radius} m is out of reach with telescope {telescope} m")
        inplane = math.sqrt(radius * radius - lf.lateral * lf.lateral)
    c = (inplane - lf.foot_u) / lf.rho
    if not -1.0 <= c <= 1.0:
        raise ValueError(f"radius {radius} m is out of reach with telescope {telescope} m")
    el = lf.sense * (math.acos(c) - lf.phi)
    if point == "tip":
        return el
    lo, hi = (math.radians(a) for a in model.geometry.elevation_range_deg)
    rope = model.geometry.rope_range[0]

    def hook_radius(e):
        p = hook_position(model, 0.0, min(max(e, lo), hi), telescope, rope, yaw=-0.5 * math.pi)
        return math.hypot(p[0], p[1])  # A at the world origin's x, y

    for _ in range(20):
        r = hook_radius(el)
        if abs(r - radius) <= 1e-9:
            return el
        h = 1e-6
        d = (hook_radius(el + h) - hook_radius(el - h)) / (2 * h)
        if d == 0.0:
            break
        el -= (r - radius) / d
    raise ValueError(f"no elevation puts the hook at radius {radius} m with telescope {telescope} m")


def boom_tip_height(model: CraneModel, elevation: float, telescope: float, mode: str = "outriggers") -> float:
    """Height (m) of the boom tip above the ground on the nominal crane: the boom foot's height
    plus ``rho sin(elevation + phi)`` (``telescope sin(elevation)`` on the reference crane)."""
    lf = _luffing(_check(model), float(telescope))
    return boom_foot(model, mode).height + lf.rho * math.sin(lf.sense * elevation + lf.phi)


def drive_speeds(model: CraneModel, elevation: float | None = None, direction: int = 1) -> DriveSpeeds:
    """Full-lever speed of each drive function, estimated from the hydraulics:
    swing q7 (rad/s), boom elevation (rad/s), telescope q9 (m/s), rope at the drum (m/s).

    Estimate: one pump's full flow ``q_max`` (m^3/s) goes through the fully opened valve (its
    open-centre bypass is shut at full stroke) into the fed chamber, with no leakage, no oil
    compression and no pressure limit (the pump below its power knee and the reliefs closed):
    speed = q_max / (A_fed |dX/dq|), A_fed the fed chamber's area (cylinder) or displacement
    (motor, m^3/rad), dX/dq the actuator's lever (``hydraulics.actuator_kinematics``: the gear
    ratio n of the swing motor, the boom cylinder's dL/d(elevation) at ``elevation``, 1 for the
    telescope cylinder, n / drum radius for the winch). So swing = q_max / (D_m n), telescope =
    q_max / A, rope = q_max r / (D_m n), boom = q_max / (A dL/de). ``direction`` +1: positive
    valve voltage (counter-clockwise, boom up, telescope out, rope in; the cap side of a
    cylinder fed), -1: the other way (the rod side fed: faster). ``elevation`` (rad) for the
    boom's lever: default the middle of the elevation range. On the reference crane: 0.521
    rad/s, 0.057 rad/s (at 39 deg; 0.076 at 70 deg, where the lever is shorter), 0.221 m/s,
    0.651 m/s; the lift operator measured 0.52, 0.077, 0.22 and 0.67 under load.
    """
    from crane_env.physics import state as L
    from crane_env.physics.hydraulics import H_ACT, actuator_kinematics, pack_hydraulics

    if direction not in (1, -1):
        raise ValueError(f"direction must be +1 or -1, got {direction!r}")
    geo = _check(model).geometry
    if elevation is None:
        elevation = math.radians(0.5 * (geo.elevation_range_deg[0] + geo.elevation_range_deg[1]))
    hyd = pack_hydraulics(model.hydraulics)
    x = np.zeros(L.NX)
    x[L.Q_ARM] = (0.0, 0.5 * math.pi + elevation, geo.telescope_range[0])
    x[L.IQROPE] = 1.0
    x[L.Q_HOIST] = geo.rope_range[0]
    q_max = model.hydraulics.q_max
    out = []
    for j in range(4):
        a_fed = hyd[H_ACT + 6 * j] if direction > 0 else hyd[H_ACT + 6 * j + 1]
        _, lever = actuator_kinematics(hyd, x, j)
        out.append(float(q_max / (a_fed * abs(lever))))
    return DriveSpeeds(*out)


def support_inradius(model: CraneModel, kind: str = "outrigger") -> float:
    """The stability margin (m) of the nominal crane with the centre of pressure at the centre
    of the ``kind`` supports' polygon ("outrigger" or "wheel"): the distance from the centre to
    the nearest edge. Half the shorter side of an axis-aligned rectangle of supports (2.9 m on
    the reference crane's outriggers); otherwise the distance from the mean of the support
    points to the nearest edge of their convex hull (in frame 6, the ground plane)."""
    if kind not in ("outrigger", "wheel"):
        raise ValueError(f"kind must be 'outrigger' or 'wheel', got {kind!r}")
    pts = np.array([s.position[:2] for s in _check(model).supports if s.kind == kind])
    if len(np.unique(pts[:, 0])) == 2 and len(np.unique(pts[:, 1])) == 2 and len(np.unique(pts, axis=0)) == 4:
        span = pts.max(axis=0) - pts.min(axis=0)
        return float(0.5 * span.min())
    ctr = pts.mean(axis=0)
    order = np.argsort(np.arctan2(pts[:, 1] - ctr[1], pts[:, 0] - ctr[0]))
    hull = pts[order]
    d = math.inf
    for k in range(len(hull)):
        a, b = hull[k], hull[(k + 1) % len(hull)]
        e = b - a
        d = min(d, abs(e[0] * (ctr[1] - a[1]) - e[1] * (ctr[0] - a[0])) / math.hypot(e[0], e[1]))
    return float(d)
