"""The crane model: immutable, validated parameters (Pinocchio's *Model*).

Everything here is a frozen dataclass validated at construction; nothing here changes while a
simulation runs. :func:`reference` builds the reference crane of
``shared/design/reference-crane.md`` (the paper's Tables 1-2 plus the sheet's assumed values).
:func:`pack` turns a model into the read-only float64 arrays the compiled core reads.

Symbols (paper notation, SI units):

=============  =====================================================================
theta, d, a,   Denavit-Hartenberg row ``T_i = Rz(theta) Tz(d) Tx(a) Rx(alpha)`` (Table 1)
alpha
k, c           Kelvin-Voigt stiffness (N/m) and damping (N s/m) of a support, eqs. 2-5
mu_s, mu_c     static and Coulomb friction coefficients, eq. 8
sigma_0        LuGre normalised bristle stiffness (1/m), eqs. 6-7
sigma_1        LuGre normalised bristle damping (s/m), eq. 6
sigma_2        LuGre normalised viscous damping (s/m), eq. 6
v_s            Stribeck velocity (m/s), eq. 8
y_i(t)         ground-surface displacement under support i (m, negative = ground drops)
=============  =====================================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import NamedTuple

import numpy as np

from crane_env.physics.hydraulic_model import Hydraulics, as_float, as_floats, pack_hydraulics
from crane_env.physics.state import (
    HULL_BODY,
    HULL_FIRST,
    IC_HULL,
    IC_LOAD,
    IC_TIP,
    N_BOOM,
    N_TELESCOPE,
    NC,
    NHG,
    NHULL,
)

__all__ = [
    "DHRow",
    "Body",
    "CraneGeometry",
    "LuGre",
    "Support",
    "Ground",
    "Gravity",
    "LoadContact",
    "Box",
    "Hull",
    "IdealDrive",
    "CraneModel",
    "Params",
    "reference",
    "pack",
    "SUPPORT_NAMES",
    "SUPPORT_LABELS",
    "FRICTION_LEVELS",
    "N_SUPPORTS",
]

N_SUPPORTS = 8
#: Fixed rotation Rx(ROPE_CHART_ROTATION) on frame 9 (boom tip) of the simulator's rope chart
#: (``Simulator.rope_angles``, the measures' joints[3:6]; output only). The paper's rope chart
#: (q10 about the boom axis, q11 the polar angle from it) is singular when the rope lies along
#: the boom axis, and a plumb rope is only 12 degrees from that at the 78-degree top
#: elevation. With Rx(-pi/2) the q10 axis is the luff axis: q10 is the in-plane swing angle,
#: q11 = pi/2 + the out-of-plane sway, singular only for a rope lying horizontally along the
#: luff axis -- which an empty hook pumped by the slew does reach, so the dynamics use no
#: chart: the rope is a spherical joint (a quaternion, crane_env/physics/dynamics.py). The
#: paper's own q10..q12 are reported by ``Simulator.q`` (computed from the quaternion).
ROPE_CHART_ROTATION = -math.pi / 2
SUPPORT_NAMES = (
    "outrigger_front_left",
    "outrigger_front_right",
    "outrigger_rear_left",
    "outrigger_rear_right",
    "wheel_front_left",
    "wheel_front_right",
    "wheel_rear_left",
    "wheel_rear_right",
)
#: the paper's letters of the supports, in the same order: a-d outriggers, e-h wheels
SUPPORT_LABELS = ("a", "b", "c", "d", "e", "f", "g", "h")
#: the paper's friction levels (case study 4): (mu_s, mu_c)
FRICTION_LEVELS = {"high": (0.9, 0.7), "medium": (0.1, 0.06), "low": (0.08, 0.03)}


# --------------------------------------------------------------------------- validation helpers
def _finite(owner: str, name: str, value: float) -> float:
    v = as_float(value)
    if v is None:
        raise ValueError(f"{owner}.{name} must be a finite number, got {value!r}")
    if not math.isfinite(v):
        raise ValueError(f"{owner}.{name} must be finite, got {value!r}")
    return v


def _positive(owner: str, name: str, value: float, allow_zero: bool = False) -> float:
    v = _finite(owner, name, value)
    if v < 0.0 or (v == 0.0 and not allow_zero):
        raise ValueError(f"{owner}.{name} must be {'>= 0' if allow_zero else '> 0'}, got {value!r}")
    return v


def _set(obj, name: str, value) -> None:
    """Store a validated (converted) value on a frozen dataclass."""
    object.__setattr__(obj, name, value)


def _instances(owner: str, name: str, value, cls, n: int | None = None) -> tuple:
    """``value`` as a tuple of ``cls`` instances (``n`` of them when given), else ValueError:
    a frozen model holds tuples, never a list that could change under a simulator."""
    if isinstance(value, (str, bytes)):
        raise ValueError(f"{owner}.{name} must be a sequence of {cls.__name__}, got {value!r}")
    try:
        items = tuple(value)
    except TypeError:
        raise ValueError(f"{owner}.{name} must be a sequence of {cls.__name__}, got {value!r}") from None
    for i, item in enumerate(items):
        if not isinstance(item, cls):
            raise ValueError(f"{owner}.{name}[{i}] must be a {cls.__name__}, got {type(item).__name__}")
    if n is not None and len(items) != n:
        raise ValueError(f"{owner}.{name} must hold {n} entries, got {len(items)}")
    return items


def _instance(owner: str, name: str, value, cls):
    if not isinstance(value, cls):
        raise ValueError(f"{owner}.{name} must be a {cls.__name__}, got {type(value).__name__}")
    return value


def _vector(owner: str, name: str, value, n: int = 3) -> tuple[float, ...]:
    arr = as_floats(value)
    if arr is None:  # no bools (True as 1.0 m), no strings
        raise ValueError(f"{owner}.{name} must have {n} real numbers, got {value!r}")
    arr = arr.reshape(-1)
    if arr.shape != (n,):
        raise ValueError(f"{owner}.{name} must have {n} entries, got {value!r}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{owner}.{name} must be finite, got {value!r}")
    return tuple(float(x) for x in arr)


# --------------------------------------------------------------------------- chain
@dataclass(frozen=True)
class DHRow:
    """One standard Denavit-Hartenberg row, ``T = Rz(theta) Tz(d) Tx(a) Rx(alpha)`` (Table 1).

    For a revolute joint the joint variable is added to ``theta``; for a prismatic joint it is
    added to ``d``. Units: rad, m, m, rad.
    """

    theta: float
    d: float
    a: float
    alpha: float
    joint: str = "revolute"  # "revolute" | "prismatic"

    def __post_init__(self):
        for f in ("theta", "d", "a", "alpha"):
            object.__setattr__(self, f, _finite("DHRow", f, getattr(self, f)))
        if self.joint not in ("revolute", "prismatic"):
            raise ValueError(f"DHRow.joint must be 'revolute' or 'prismatic', got {self.joint!r}")


@dataclass(frozen=True)
class Body:
    """A rigid body attached to DH frame ``frame`` (6 = base/carrier, 7..13).

    mass in kg; ``com`` the centre of gravity in the body's own frame (m); ``inertia`` the
    (3, 3) inertia tensor about the CoG in the body's frame axes (kg m^2), or its diagonal.
    """

    name: str
    frame: int
    mass: float
    com: tuple[float, float, float]
    inertia: tuple

    def __post_init__(self):
        owner = f"Body[{self.name}]"
        if not isinstance(self.name, str):
            raise ValueError(f"Body.name must be a str, got {self.name!r}")
        if isinstance(self.frame, bool) or not isinstance(self.frame, (int, np.integer)):
            raise ValueError(f"{owner}.frame must be an integer 6..13, got {self.frame!r}")
        _set(self, "frame", int(self.frame))
        if self.frame not in (6, 7, 8, 9, 10, 11, 12, 13):
            raise ValueError(f"{owner}.frame must be one of 6..13, got {self.frame!r}")
        object.__setattr__(self, "mass", _positive(owner, "mass", self.mass, allow_zero=True))
        object.__setattr__(self, "com", _vector(owner, "com", self.com))
        inertia = np.asarray(self.inertia, dtype=float)
        if inertia.shape == (3,):
            inertia = np.diag(inertia)
        if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)):
            raise ValueError(f"{owner}.inertia must be 3 finite values or a 3x3 matrix, got {self.inertia!r}")
        if not np.allclose(inertia, inertia.T, rtol=0, atol=1e-9 * max(1.0, np.abs(inertia).max())):
            raise ValueError(f"{owner}.inertia must be symmetric, got {self.inertia!r}")
        eig = np.linalg.eigvalsh(inertia)
        if eig.min() < -1e-9 * max(1.0, np.abs(inertia).max()):
            raise ValueError(f"{owner}.inertia must be positive semi-definite, got eigenvalues {eig!r}")
        if self.mass > 0 and eig.min() <= 0:
            raise ValueError(f"{owner}.inertia must be positive definite, got eigenvalues {eig!r}")
        # triangle inequality of principal moments (physically realisable rigid body)
        if self.mass > 0 and (eig[0] + eig[1] < eig[2] * (1 - 1e-9)):
            raise ValueError(f"{owner}.inertia violates the triangle inequality: eigenvalues {eig!r}")
        object.__setattr__(self, "inertia", tuple(tuple(float(x) for x in row) for row in inertia))


@dataclass(frozen=True)
class CraneGeometry:
    """The serial chain above the base: DH rows of links 7..13 (Table 1) and the bodies (Table 2).

    ``base_row`` is link 6's row (d = 0.66 m, a = 1.0 m), used only to report the paper's
    virtual base coordinates q1..q6. Joint ranges bound what :meth:`Simulator.reset` accepts.
    """

    rows: tuple[DHRow, ...]
    bodies: tuple[Body, ...]
    base_row: DHRow
    telescope_range: tuple[float, float] = (9.5, 19.0)  # m, q9 [assumed]
    elevation_range_deg: tuple[float, float] = (0.0, 78.0)  # boom elevation q8 - pi/2 [assumed]
    rope_range: tuple[float, float] = (1.0, 30.0)  # m, q13 [assumed]
    max_payload: float = 6000.0  # kg [assumed]
    # end stops at the ranges above (compression-only spring-dampers on the joint) [assumed]:
    # (k, c) for the boom (N m/rad, N m s/rad), the telescope (N/m, N s/m), the rope's
    # shortest length (the hook block meets the boom tip)
    stop_boom: tuple[float, float] = (5.0e9, 5.0e7)
    stop_telescope: tuple[float, float] = (5.0e8, 5.0e6)
    stop_rope: tuple[float, float] = (1.0e8, 1.0e6)

    def __post_init__(self):
        _set(self, "rows", _instances("CraneGeometry", "rows", self.rows, DHRow))
        _set(self, "bodies", _instances("CraneGeometry", "bodies", self.bodies, Body))
        _instance("CraneGeometry", "base_row", self.base_row, DHRow)
        if len(self.rows) != 7:
            raise ValueError(f"CraneGeometry.rows must hold the 7 rows of links 7..13, got {len(self.rows)}")
        kinds = tuple(r.joint for r in self.rows)
        expected = ("revolute", "revolute", "prismatic", "revolute", "revolute", "revolute", "prismatic")
        if kinds != expected:
            raise ValueError(f"CraneGeometry.rows joint types must be {expected}, got {kinds}")
        frames = sorted(b.frame for b in self.bodies)
        if frames != [6, 7, 8, 9, 13]:
            raise ValueError(f"CraneGeometry.bodies must be attached to frames 6, 7, 8, 9, 13, got {frames}")
        if not self.body(13).mass > 0.0:  # the rope's end: without a mass M(q) is singular with no payload
            raise ValueError(
                f"CraneGeometry.bodies: the hook block's (frame 13) mass must be > 0, got {self.body(13).mass!r}"
            )
        for name in ("telescope_range", "elevation_range_deg", "rope_range"):
            lo, hi = _vector("CraneGeometry", name, getattr(self, name), 2)
            if not lo < hi:
                raise ValueError(f"CraneGeometry.{name} must be (low, high) with low < high, got {(lo, hi)}")
            _set(self, name, (lo, hi))
        for name in ("telescope_range", "rope_range"):  # lengths: a rope of 0 m puts the hook in the boom tip
            if getattr(self, name)[0] <= 0.0:
                raise ValueError(f"CraneGeometry.{name} must lie above 0 m, got {getattr(self, name)}")
        lo, hi = self.elevation_range_deg
        if lo < 0.0 or hi >= 90.0:  # a luffing boom between horizontal and short of vertical
            raise ValueError(f"CraneGeometry.elevation_range_deg must lie in [0, 90) deg, got {(lo, hi)}")
        _set(self, "max_payload", _positive("CraneGeometry", "max_payload", self.max_payload, allow_zero=True))
        for name in ("stop_boom", "stop_telescope", "stop_rope"):
            k, c = _vector("CraneGeometry", name, getattr(self, name), 2)
            if k <= 0 or c < 0:
                raise ValueError(f"CraneGeometry.{name} must be (k > 0, c >= 0), got {(k, c)}")
            _set(self, name, (k, c))

    @property
    def hook_mass(self) -> float:
        """Mass of the hook block (Table 2's "clamming device", frame 13), kg: the frame-13
        body's mass, not a separate parameter."""
        return self.body(13).mass

    def body(self, frame: int) -> Body:
        for b in self.bodies:
            if b.frame == frame:
                return b
        raise KeyError(frame)


# --------------------------------------------------------------------------- supports
@dataclass(frozen=True)
class LuGre:
    """LuGre friction parameters of one contact (eqs. 6-8), applied in the isotropic planar form
    (one bristle vector, the slip speed |v|: the same law in every direction of the ground
    plane; ``crane_env.physics.contacts``).

    mu_s, mu_c dimensionless; sigma_0 in 1/m, sigma_1 and sigma_2 in s/m (normalised by the
    normal force, as in the paper's eq. 6); v_s in m/s. The defaults are the paper's (Canudas de
    Wit and Tsiotras' tyre values); the pre-sliding deflection at mu_s is mu_s / sigma_0.
    """

    mu_s: float = 0.9
    mu_c: float = 0.7
    sigma_0: float = 40.0
    sigma_1: float = 4.9487
    sigma_2: float = 0.0018
    v_s: float = 12.5

    def __post_init__(self):
        for f in ("mu_c", "sigma_1", "sigma_2"):
            _set(self, f, _positive("LuGre", f, getattr(self, f), allow_zero=True))
        for f in ("mu_s", "sigma_0", "v_s"):
            _set(self, f, _positive("LuGre", f, getattr(self, f)))
        if self.mu_c > self.mu_s:
            raise ValueError(f"LuGre.mu_c must not exceed mu_s, got mu_c={self.mu_c!r} > mu_s={self.mu_s!r}")
        if self.mu_c <= 0.0:
            raise ValueError(f"LuGre.mu_c must be > 0 (eta(v) must stay positive), got {self.mu_c!r}")

    def with_levels(self, mu_s: float, mu_c: float) -> LuGre:
        """The same parameters with the friction levels (mu_s, mu_c) replaced (the bristle
        stiffness sigma_0, a contact stiffness, stays: the pre-sliding deflection at mu_s
        scales with mu_s)."""
        return LuGre(**{**self.__dict__, "mu_s": mu_s, "mu_c": mu_c})

    @staticmethod
    def pad(mu_s: float = 0.9, mu_c: float = 0.7, deflection: float = 1.0e-3) -> LuGre:
        """An outrigger pad, steel on ground [assumed, reference sheet]: bristles stiff enough
        that the pre-sliding deflection at mu_s is ``deflection`` (m), sigma_0 = mu_s /
        deflection, and sigma_1 scaled to keep the paper's bristle damping ratio
        (zeta = sigma_1 sqrt(g) / (2 sqrt(sigma_0)) for a mass on its own friction: sigma_1
        proportional to sqrt(sigma_0)); sigma_2 and v_s the paper's."""
        tyre = LuGre()
        sigma_0 = mu_s / deflection
        sigma_1 = tyre.sigma_1 * math.sqrt(sigma_0 / tyre.sigma_0)
        return LuGre(mu_s=mu_s, mu_c=mu_c, sigma_0=sigma_0, sigma_1=sigma_1, sigma_2=tyre.sigma_2, v_s=tyre.v_s)


@dataclass(frozen=True)
class Support:
    """A contact point rigidly fixed on the base (eqs. 2-5): an outrigger pad or a wheel.

    ``position`` in frame 6 (m); k in N/m, c in N s/m (vertical Kelvin-Voigt, compression only);
    ``pad_area`` in m^2 (for the ground pressure); ``friction`` the LuGre law of its contact
    with the ground (isotropic in the ground plane).
    """

    name: str
    label: str
    kind: str  # "outrigger" | "wheel"
    position: tuple[float, float, float]
    k: float
    c: float
    pad_area: float
    friction: LuGre = field(default_factory=LuGre)

    def __post_init__(self):
        owner = f"Support[{self.name}]"
        if self.kind not in ("outrigger", "wheel"):
            raise ValueError(f"{owner}.kind must be 'outrigger' or 'wheel', got {self.kind!r}")
        object.__setattr__(self, "position", _vector(owner, "position", self.position))
        _set(self, "k", _positive(owner, "k", self.k))
        _set(self, "c", _positive(owner, "c", self.c, allow_zero=True))
        _set(self, "pad_area", _positive(owner, "pad_area", self.pad_area))
        _instance(owner, "friction", self.friction, LuGre)

    def with_friction(self, mu_s: float, mu_c: float) -> Support:
        """The same support with the friction levels (mu_s, mu_c) (``LuGre.with_levels``)."""
        return Support(**{**self.__dict__, "friction": self.friction.with_levels(mu_s, mu_c)})


@dataclass(frozen=True)
class Ground:
    """The ground under one support (paper: "kinematic input" y_i(t) under the contact).

    - settlement: Duhamel integral of the support force with the exponential creep kernel
      ``J(t) = compliance (1 - exp(-t / creep_time))`` (m/N, s); compliance 0 = rigid. One
      first-order state per support: ``ds/dt = (compliance F_n - s) / creep_time``.
    - failure: Weibull curve from the failure time t_f,
      ``y_f(t) = -depth (1 - exp(-((t - t_f) / scale) ** shape))`` (m, s); ``failure_time = inf``
      never fails on schedule. A failure also starts when the pad pressure first exceeds
      ``bearing_capacity`` (Pa; inf = never). ``y = -s + y_f``.
    """

    compliance: float = 0.0
    creep_time: float = 2.0
    failure_time: float = math.inf
    failure_depth: float = 0.4
    failure_scale: float = 0.4
    failure_shape: float = 2.0
    bearing_capacity: float = math.inf

    def __post_init__(self):
        _set(self, "compliance", _positive("Ground", "compliance", self.compliance, allow_zero=True))
        _set(self, "creep_time", _positive("Ground", "creep_time", self.creep_time))
        for name in ("failure_time", "bearing_capacity"):  # numbers that may be inf
            v = as_float(getattr(self, name))
            if v is None:
                raise ValueError(f"Ground.{name} must be a number, got {getattr(self, name)!r}")
            _set(self, name, v)
        if math.isnan(self.failure_time) or self.failure_time < 0.0:
            raise ValueError(f"Ground.failure_time must be >= 0 or inf, got {self.failure_time!r}")
        _set(self, "failure_depth", _positive("Ground", "failure_depth", self.failure_depth, allow_zero=True))
        _set(self, "failure_scale", _positive("Ground", "failure_scale", self.failure_scale))
        _set(self, "failure_shape", _positive("Ground", "failure_shape", self.failure_shape))
        if math.isnan(self.bearing_capacity) or self.bearing_capacity <= 0.0:
            raise ValueError(f"Ground.bearing_capacity must be > 0 or inf, got {self.bearing_capacity!r}")

    @staticmethod
    def rigid() -> Ground:
        return Ground()

    @staticmethod
    def soft_soil(compliance: float = 1.0e-7, creep_time: float = 2.0) -> Ground:
        """Soft soil: 1e-7 m/N settles 15 mm under 150 kN over a few seconds [assumed]."""
        return Ground(compliance=compliance, creep_time=creep_time)

    @staticmethod
    def failing(at: float, depth: float = 0.4, scale: float = 0.4, shape: float = 2.0) -> Ground:
        return Ground(failure_time=at, failure_depth=depth, failure_scale=scale, failure_shape=shape)


@dataclass(frozen=True)
class Gravity:
    """Gravity in the site frame (world z normal to the ground plane).

    The ground is the plane z = 0 of the world frame; a site slope of ``slope`` rad tilts the
    gravity vector towards the downhill azimuth ``downhill`` (rad, from world x towards y), so
    G(q) "includes the effect of the inclination of the whole machine" (paper, eq. 1).
    """

    g: float = 9.81
    slope: float = 0.0
    downhill: float = 0.0

    def __post_init__(self):
        # > 0: the crane stands on its supports by its weight (with g = 0 it touches none)
        _set(self, "g", _positive("Gravity", "g", self.g))
        s = _finite("Gravity", "slope", self.slope)
        if not 0.0 <= s < math.radians(30.0):
            raise ValueError(f"Gravity.slope must be in [0, 30 deg) rad, got {self.slope!r}")
        _set(self, "slope", s)
        _set(self, "downhill", _finite("Gravity", "downhill", self.downhill))

    def vector(self) -> np.ndarray:
        """Gravity acceleration in the world frame, m/s^2, shape (3,)."""
        s, c = math.sin(self.slope), math.cos(self.slope)
        return self.g * np.array([s * math.cos(self.downhill), s * math.sin(self.downhill), -c])


@dataclass(frozen=True)
class LoadContact:
    """Compression-only contact of the hook/load with the ground (so the load can be set down).

    k in N/m, c in N s/m, acting at the frame-13 origin against the plane z = 0; LuGre friction
    in the ground plane. [beyond the paper; values assumed: stiff enough that 6 t sink about 3 cm]
    """

    k: float = 2.0e6
    c: float = 1.5e5
    friction: LuGre = field(default_factory=lambda: LuGre(mu_s=0.6, mu_c=0.5))

    def __post_init__(self):
        _set(self, "k", _positive("LoadContact", "k", self.k))
        _set(self, "c", _positive("LoadContact", "c", self.c, allow_zero=True))
        _instance("LoadContact", "friction", self.friction, LuGre)


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in a body's frame, ``lo`` and ``hi`` its opposite corners (m): its
    eight corners are ground contacts of the :class:`Hull`, in the order of :meth:`corners`."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]

    def __post_init__(self):
        lo = _vector("Box", "lo", self.lo)
        hi = _vector("Box", "hi", self.hi)
        if not all(a < b for a, b in zip(lo, hi, strict=True)):
            raise ValueError(f"Box.lo must be below Box.hi on every axis, got lo={lo}, hi={hi}")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    def corners(self) -> tuple[tuple[float, float, float], ...]:
        """The eight corners (m), x slowest, z fastest: (lo, lo, lo), (lo, lo, hi), ..."""
        xs, ys, zs = zip(self.lo, self.hi, strict=True)
        return tuple((x, y, z) for x in xs for y in ys for z in zs)


@dataclass(frozen=True)
class Hull:
    """Ground contacts of the crane's outer shape, so an overturned crane lies on the ground
    instead of passing through it [beyond the paper; geometry and values assumed]. They carry
    nothing in normal operation (every point hangs well clear of the ground until the crane
    tips far over) and exist for overturns.

    - ``carrier``: a box in frame 6 whose 8 corners are contacts: 9 m long (the sheet's inertia
      box), x6 from -4.6 m (0.7 m behind the rear wheels, x6 = -3.9) to 4.4 m (1.0 m ahead of
      the front wheels, 3.4), 2.5 m wide here (y6 = +-1.25; ``reference()`` makes it as wide as
      its wheel track, y6 = +-``WHEEL_HALF_TRACK`` = +-1.4), 1.2 m high from the carrier deck at
      A (z6 = 0, under the slewing ring) down to z6 = -1.2 (0.7 m above the ground on
      outriggers, 0.67 m on wheels with the reference's 3 cm wheel clearance; the tyres below it
      are the wheel contacts);
    - ``cabin``: the superstructure's box in frame 7 (origin at the boom foot; x7 horizontal,
      the boom pointing along -x7, y7 down, z7 along the luff axis), 8 corners: x7 from -1.0 m
      (1 m ahead of the boom foot) to 3.0 m (1.49 m behind the swing axis, x7 = 1.51), y7 from
      -0.6 m (0.6 m above the boom foot) to 0.65 m (0.2 m above the carrier deck), z7 = +-1.25 m;
    - ``boom``: points on the boom's axis z8, distances from the boom foot (m), on the base
      section (the telescope's retracted length is 9.5 m);
    - ``telescope``: points on the telescope's axis z9, distances from the boom tip (negative:
      towards the foot, m); they move with q9. The tip itself is ``CraneModel.tip_contact``.

    Their counts are the compiled layout's (``state.N_BOOM``, ``state.N_TELESCOPE``). Every
    point has the compression-only Kelvin-Voigt law with LuGre friction of ``contact`` (the
    boom head's values, ``CraneModel.tip_contact``).
    """

    carrier: Box = field(default_factory=lambda: Box((-4.6, -1.25, -1.2), (4.4, 1.25, 0.0)))
    cabin: Box = field(default_factory=lambda: Box((-1.0, -0.6, -1.25), (3.0, 0.65, 1.25)))
    boom: tuple[float, ...] = (3.0, 6.0, 9.0)
    telescope: tuple[float, ...] = (-3.0, -6.0)
    contact: LoadContact = field(default_factory=lambda: LoadContact(k=5.0e6, c=2.0e5))

    def __post_init__(self):
        for name in ("carrier", "cabin"):
            _instance("Hull", name, getattr(self, name), Box)
        _instance("Hull", "contact", self.contact, LoadContact)
        for name, n in (("boom", N_BOOM), ("telescope", N_TELESCOPE)):
            vals = _vector("Hull", name, getattr(self, name), n)
            object.__setattr__(self, name, vals)
        if not all(s > 0.0 for s in self.boom):
            raise ValueError(f"Hull.boom distances from the boom foot must be > 0, got {self.boom}")
        if not all(s < 0.0 for s in self.telescope):
            raise ValueError(f"Hull.telescope distances from the boom tip must be < 0, got {self.telescope}")

    def points(self) -> tuple[tuple[int, tuple[float, float, float]], ...]:
        """Every hull contact in the compiled order: (frame, point in that frame's coordinates)."""
        return (
            *((6, p) for p in self.carrier.corners()),
            *((7, p) for p in self.cabin.corners()),
            *((8, (0.0, 0.0, s)) for s in self.boom),
            *((9, (0.0, 0.0, s)) for s in self.telescope),
        )


@dataclass(frozen=True)
class IdealDrive:
    """The *ideal* drive: a stiff PD servo on q7, q8, q9, q13 to a commanded trajectory.

    Not the paper's hydraulics (that is :mod:`crane_env.physics.hydraulics`); it is for tests
    and demos that need the joints to follow a prescribed motion. Gains per joint: kp in
    N m/rad or N/m, kd in N m s/rad or N s/m. The rope servo can only pull (tension only).
    """

    kp: tuple[float, float, float, float] = (2.0e9, 4.0e9, 2.0e8, 4.0e7)
    kd: tuple[float, float, float, float] = (1.0e8, 2.0e8, 5.0e6, 1.5e6)

    def __post_init__(self):
        for name in ("kp", "kd"):
            vals = _vector("IdealDrive", name, getattr(self, name), 4)
            for v in vals:
                if v < 0:
                    raise ValueError(f"IdealDrive.{name} must be >= 0, got {getattr(self, name)!r}")
            object.__setattr__(self, name, vals)


#: the integrator's treatments of an event within a step (``CraneModel.event_scheme``), in the
#: order of their code in ``Params.scheme``
EVENT_SCHEMES = ("substeps", "located")


@dataclass(frozen=True)
class CraneModel:
    """The whole model: chain, supports, ground per support, gravity, load contact, drive."""

    geometry: CraneGeometry
    supports: tuple[Support, ...]
    grounds: tuple[Ground, ...]
    gravity: Gravity = field(default_factory=Gravity)
    load_contact: LoadContact = field(default_factory=LoadContact)
    # the boom head meeting the ground in an overturn [beyond the paper; assumed values]
    tip_contact: LoadContact = field(default_factory=lambda: LoadContact(k=5.0e6, c=2.0e5))
    # the carrier's and the superstructure's corners and the boom's length on the ground in an
    # overturn [beyond the paper; assumed values]
    hull: Hull = field(default_factory=Hull)
    ideal_drive: IdealDrive = field(default_factory=IdealDrive)
    # s, default physics step, 1/600 s (600 Hz; 60 steps per 0.1 s control period): the step at
    # which the full model, hydraulics included, meets its accuracy criteria against a tight
    # reference (integrator.py, tests/test_hydraulics_accuracy.py)
    dt: float = 1.0 / 600.0
    friction: bool = True  # False: every LuGre force is zero (for energy tests)
    hydraulics: Hydraulics = field(default_factory=Hydraulics)
    # how the integrator resolves an event within a step (EVENT_SCHEMES; integrator.py): a contact
    # landing or lifting, a relief valve or a cavitation void switching. "substeps" (the default)
    # splits a contact event's step and its tail into backward-Euler substeps of 1/9600 s and a
    # hydraulic event's step into BDF2 substeps of 1/2400 s; "located" (an option) halves the step
    # only where the event lies, down to those lengths, and resolves a contact transient in growing
    # BDF2 substeps of at most 1/2400 s: an event's cost then does not grow with the step
    event_scheme: str = "substeps"

    def __post_init__(self):
        from crane_env.physics.hydraulic_model import Hydraulics

        _set(self, "supports", _instances("CraneModel", "supports", self.supports, Support))
        _set(self, "grounds", _instances("CraneModel", "grounds", self.grounds, Ground))
        for name, cls in (
            ("geometry", CraneGeometry),
            ("gravity", Gravity),
            ("load_contact", LoadContact),
            ("tip_contact", LoadContact),
            ("hull", Hull),
            ("ideal_drive", IdealDrive),
            ("hydraulics", Hydraulics),
        ):
            _instance("CraneModel", name, getattr(self, name), cls)
        if not isinstance(self.friction, (bool, np.bool_)):
            raise ValueError(f"CraneModel.friction must be True or False, got {self.friction!r}")
        if not isinstance(self.event_scheme, str) or self.event_scheme not in EVENT_SCHEMES:
            raise ValueError(f"CraneModel.event_scheme must be one of {EVENT_SCHEMES}, got {self.event_scheme!r}")
        _set(self, "friction", bool(self.friction))
        if len(self.supports) != N_SUPPORTS:
            raise ValueError(f"CraneModel.supports must hold {N_SUPPORTS} supports, got {len(self.supports)}")
        kinds = tuple(s.kind for s in self.supports)
        if kinds != ("outrigger",) * 4 + ("wheel",) * 4:
            raise ValueError(f"CraneModel.supports must be 4 outriggers then 4 wheels, got {kinds}")
        if len(self.grounds) != N_SUPPORTS:
            raise ValueError(f"CraneModel.grounds must hold {N_SUPPORTS} entries, got {len(self.grounds)}")
        dt = _positive("CraneModel", "dt", self.dt)
        if dt > 0.02:
            raise ValueError(f"CraneModel.dt must be <= 0.02 s, got {self.dt!r}")
        _set(self, "dt", dt)
        # the boom cylinder must reach the top of the elevation range within its stroke
        h, hi = self.hydraulics, math.radians(self.geometry.elevation_range_deg[1])
        need = h.boom_geometry.length(hi) - h.boom_geometry.length(0.0) + 0.05  # as pack_hydraulics: 5 cm below 0 deg
        if need > h.boom.stroke:
            raise ValueError(
                f"CraneModel.hydraulics.boom.stroke {h.boom.stroke!r} m is too short for the geometry's "
                f"elevation range up to {self.geometry.elevation_range_deg[1]} deg (needs {need:.3f} m)"
            )
        # the telescope cylinder spans the telescope's range within its stroke (q9 = retracted + X)
        # (to 1 nm: a stroke that spans the range in decimals, 9.7 + 9.6 against 19.3, must pass)
        lo, hi = self.geometry.telescope_range
        if h.telescope_retracted > lo + 1e-9 or h.telescope_retracted + h.telescope.stroke < hi - 1e-9:
            raise ValueError(
                f"CraneModel.hydraulics.telescope.stroke {h.telescope.stroke!r} m from telescope_retracted "
                f"{h.telescope_retracted!r} m must span the geometry's telescope_range {(lo, hi)} m"
            )
        # on outriggers the wheels hang clear of the ground: every wheel above the lowest pad
        if not self.wheel_gap > 0.0:
            raise ValueError(
                f"CraneModel.supports: the wheels' contact points must lie above the outrigger pads' "
                f"(wheel_gap > 0), got wheel_gap {self.wheel_gap!r} m"
            )
        # the hull must not touch before the supports: its carrier box above every support point
        hull = self.hull
        lowest = min(s.position[2] for s in self.supports)
        if hull.carrier.lo[2] <= lowest:
            raise ValueError(
                f"CraneModel.hull.carrier must lie above the supports' contact points (z6 > {lowest} m), "
                f"got its bottom at {hull.carrier.lo[2]} m"
            )
        shortest = self.geometry.telescope_range[0]
        if min(hull.telescope) <= -shortest:
            raise ValueError(
                f"CraneModel.hull.telescope points must stay ahead of the boom foot at the shortest telescope "
                f"({shortest} m), got {hull.telescope}"
            )

    @property
    def wheel_gap(self) -> float:
        """How far the wheels hang above the ground on outriggers, m: the lowest wheel contact
        point's height above the lowest outrigger pad's in frame 6 (0.03 m on the reference
        crane). Set by the support positions; there is no separate parameter."""
        return self.lowest_contact("wheel") - self.lowest_contact("outrigger")

    def lowest_contact(self, kind: str) -> float:
        """Height (frame 6 z, m) of the lowest contact point of the supports of ``kind``
        ("outrigger" or "wheel")."""
        return min(s.position[2] for s in self.supports if s.kind == kind)

    def replace(self, **changes) -> CraneModel:
        """A copy with some fields changed (validated again); a name that is not a field of
        CraneModel raises ValueError naming it and the fields."""
        kw = {f.name: getattr(self, f.name) for f in fields(self)}
        unknown = sorted(k for k in changes if k not in kw)
        if unknown:
            raise ValueError(f"CraneModel has no field {', '.join(unknown)}; its fields are {', '.join(kw)}")
        kw.update(changes)
        return CraneModel(**kw)

    def with_ground(self, index: int, ground: Ground) -> CraneModel:
        """Same model with ``ground`` under support ``index`` (0..7, ``SUPPORT_NAMES``' order)."""
        if isinstance(index, (bool, np.bool_)) or not isinstance(index, (int, np.integer)) or not 0 <= index < 8:
            raise ValueError(
                f"with_ground: index must be a support index 0..7 ({', '.join(SUPPORT_NAMES)}), got {index!r}"
            )
        if not isinstance(ground, Ground):
            raise ValueError(f"with_ground: ground must be a Ground, got {type(ground).__name__}")
        grounds = list(self.grounds)
        grounds[index] = ground
        return self.replace(grounds=tuple(grounds))

    def with_friction(self, mu_s: float, mu_c: float, which: str = "all") -> CraneModel:
        """Same model with (mu_s, mu_c) on the wheels, the outriggers or all supports (``which``:
        "all", "wheel(s)" or "outrigger(s)")."""
        allowed = ("all", "wheel", "wheels", "outrigger", "outriggers")
        if not isinstance(which, str) or which not in allowed:
            raise ValueError(f"with_friction: which must be one of {allowed}, got {which!r}")
        sups = []
        for s in self.supports:
            if which == "all" or which == s.kind or which == s.kind + "s":
                s = s.with_friction(mu_s, mu_c)
            sups.append(s)
        return self.replace(supports=tuple(sups))

    @property
    def total_mass_empty(self) -> float:
        """Mass of the machine with the hook and no payload, kg."""
        return sum(b.mass for b in self.geometry.bodies)

    # ------------------------------------------------------------------ the machine's numbers
    # Read from the model's own kinematics and hydraulics for the nominal crane (upright,
    # unsettled, on its outriggers unless told): see crane_env.physics.poses, which holds the
    # functions (imported here on use: poses imports this module).
    @property
    def g(self) -> float:
        """Magnitude of gravity, m/s^2."""
        from crane_env.physics import poses

        return poses.gravity(self)

    @property
    def support_labels(self) -> tuple[str, ...]:
        """The supports' labels in model order (``Support.label``; a..h on the reference crane)."""
        from crane_env.physics import poses

        return poses.support_labels(self)

    @property
    def boom_foot(self):
        """The boom foot (luff axis) on the outriggers: ``poses.BoomFoot(radius, height)``, m from
        the swing axis and above the ground (1.51 m, 2.75 m on the reference crane)."""
        from crane_env.physics import poses

        return poses.boom_foot(self)

    def hook_position(
        self, swing: float, elevation: float, telescope: float, rope: float, mode: str = "outriggers", yaw: float = 0.0
    ) -> np.ndarray:
        """World position of the hook (m, (3,)) in a pose (rad, rad, m, m) of the nominal crane,
        the rope plumb (:func:`crane_env.physics.poses.hook_position`)."""
        from crane_env.physics import poses

        return poses.hook_position(self, swing, elevation, telescope, rope, mode, yaw)

    def boom_tip_position(
        self, swing: float, elevation: float, telescope: float, mode: str = "outriggers", yaw: float = 0.0
    ) -> np.ndarray:
        """World position of the boom tip (m, (3,)) in a pose (rad, rad, m) of the nominal crane
        (:func:`crane_env.physics.poses.boom_tip_position`)."""
        from crane_env.physics import poses

        return poses.boom_tip_position(self, swing, elevation, telescope, None, mode, yaw)

    def elevation_for_radius(self, radius: float, telescope: float, point: str = "tip") -> float:
        """Boom elevation (rad) that puts the boom tip ("tip") or the plumb hook ("hook")
        ``radius`` m from the swing axis with the telescope at ``telescope`` m
        (:func:`crane_env.physics.poses.elevation_for_radius`)."""
        from crane_env.physics import poses

        return poses.elevation_for_radius(self, radius, telescope, point)

    def drive_speeds(self, elevation: float | None = None, direction: int = 1):
        """Full-lever speeds ``poses.DriveSpeeds(swing rad/s, boom rad/s, telescope m/s, rope
        m/s)`` estimated from the hydraulics (:func:`crane_env.physics.poses.drive_speeds`)."""
        from crane_env.physics import poses

        return poses.drive_speeds(self, elevation, direction)

    def support_inradius(self, kind: str = "outrigger") -> float:
        """Stability margin (m) with the centre of pressure at the centre of the ``kind``
        supports' polygon (:func:`crane_env.physics.poses.support_inradius`; 2.9 m on the
        reference crane's outriggers)."""
        from crane_env.physics import poses

        return poses.support_inradius(self, kind)


# --------------------------------------------------------------------------- reference crane
#: the paper's three friction levels (case study 4), (mu_s, mu_c) of a support's LuGre law
PAPER_FRICTION: dict[str, tuple[float, float]] = FRICTION_LEVELS


#: m, frame-6 height of the outrigger pads' contact points: the ground 1.9 m below A [assumed]
OUTRIGGER_Z = -1.9
#: m, how far the jacks lift the tyres clear of the ground on outriggers [assumed, reference
#: sheet rev. 2: one value in 2-5 cm for the whole crane: envs, operators and every case]; the
#: wheel contact points sit at ``OUTRIGGER_Z + WHEEL_CLEARANCE`` (z6 = -1.87 m). 3 cm is the
#: value of the scan 2, 3, 4, 5 cm at which case study 2 comes out: the front wheels catch the
#: crane that tips forward over a-b, and the gap sets how far it falls. Peak tilt raising the
#: boom (A, paper about 5.5, band 3.85-7.15 deg) / stopping it (B, paper under 4 deg):
#: 2 cm 3.34 / 2.41 (A out of band), 3 cm 4.12 / 3.30, 4 cm 4.92 / 4.24 (B over 4),
#: 5 cm (the sheet's first value) 5.64 / 5.20 (B over 4); cases 1, 3, 4 come out at 3 cm too.
#: Measured with ``python -m crane_env.cases.scan geometry --cases 2`` (docs/case-studies.md).
WHEEL_CLEARANCE = 0.03
#: m, the wheels' half-track (y6 of the wheel contact points; the carrier's hull box is as wide)
#: [assumed, reference sheet rev. 2: 1.25 m, widened to at most 1.4 m (a 2.8 m track, as on
#: rough-terrain cranes) if case study 4 needs it]. 1.4 m: case 4 on wheels (1 t, q9 = 12 m,
#: boom 78 deg) must slew fast enough for the stop's reaction torque to slide the carrier at low
#: friction without overturning over the side. With 1.25 m it overturns at 5.5 V on the swing
#: lever and at 4.5 V (the fastest it survives with margin) the low-friction skid is 0.13 deg,
#: bristle pre-sliding; with 1.4 m it stands up to 7 V and at 6.5 V skids 0.035 / 1.07 / 1.95
#: deg (high / medium / low; 1.3 m: erratic, 7.6 deg of tilt at 6 V; 1.35 m: overturns at
#: 7.5 V like 1.4 m but with the tilts 2.3 deg instead of 1.8). The clearance does not enter
#: case 4 (on wheels). Measured with ``python -m crane_env.cases.scan geometry --cases 4
#: --half-track 1.25 1.3 1.35 1.4`` and the lever varied (docs/case-studies.md).
WHEEL_HALF_TRACK = 1.4


#: s, the physics step of :func:`fast_scheme`
FAST_DT = 1.0 / 300.0
#: s, the winch's multirate substep of :func:`fast_scheme` (``Hydraulics.winch_substep``)
FAST_WINCH_SUBSTEP = 1.0 / 600.0
#: the pressure coupling's weight of :func:`fast_scheme` (``Hydraulics.pressure_theta``)
FAST_PRESSURE_THETA = 0.8


def fast_scheme(model: CraneModel | None = None) -> CraneModel:
    """``model`` (default the reference crane) on the fastest numerical scheme that meets every
    accuracy criterion on the reference crane (issue 17; measured there, not for every model):
    whatever ``model`` sets for them, the physics step ``FAST_DT`` = 1/300 s (30 steps a 0.1 s control
    period), the winch's oil column in substeps of ``FAST_WINCH_SUBSTEP`` = 1/600 s, the pressure
    coupling's weight ``FAST_PRESSURE_THETA`` = 0.8, the events located
    (``event_scheme="located"``). The equations, and so the physics, are the model's: only how
    they are integrated changes, and the trajectories differ from the default scheme's within the
    criteria (chamber pressures within 2 % of their peak and actuator positions within 1 mm of a
    Radau reference in tests/test_hydraulics_accuracy.py, measured 1.53 % and 0.35 mm; tilt and
    support forces in tests/test_located_events.py). Under random levers an env on it steps
    about 1.5x as fast (``python benchmarks/bench_moonshot.py --routes paper,mr600+theta+loc
    --dts 1/600,1/300 --repeats 5``: 1.49-1.62 in four runs on 2026-12-25). The default scheme
    stays the reference for every bundled figure::

        env = gym.make("CraneRecover-v1", model=fast_scheme())
    """
    import dataclasses

    model = reference() if model is None else model
    if not isinstance(model, CraneModel):
        raise ValueError(f"model must be a CraneModel, got {type(model).__name__}")
    hyd = dataclasses.replace(model.hydraulics, winch_substep=FAST_WINCH_SUBSTEP, pressure_theta=FAST_PRESSURE_THETA)
    return model.replace(dt=FAST_DT, event_scheme="located", hydraulics=hyd)


def reference() -> CraneModel:
    """The reference crane of ``reference-crane.md`` ([paper] Tables 1-2, [assumed] rest), with
    the wheel clearance ``WHEEL_CLEARANCE`` and half-track ``WHEEL_HALF_TRACK`` (module values,
    read at each call)."""
    hp = math.pi / 2
    rows = (
        DHRow(0.0, 0.85, -1.51, -hp, "revolute"),  # 7 cabin swing
        DHRow(0.0, 0.0, 0.0, -hp, "revolute"),  # 8 boom luff
        DHRow(math.pi, 0.0, 0.0, 0.0, "prismatic"),  # 9 telescope
        DHRow(0.0, 0.0, 0.0, -hp, "revolute"),  # 10 rope rotation
        DHRow(0.0, 0.0, 0.0, hp, "revolute"),  # 11 rope rotation
        DHRow(0.0, 0.0, 0.0, 0.0, "revolute"),  # 12 hook spin about the rope
        DHRow(0.0, 0.0, 0.0, 0.0, "prismatic"),  # 13 rope length
    )
    bodies = (
        Body("base", 6, 12000.0, (-1.8, 0.0, -0.33), (7700.0, 82400.0, 87300.0)),
        Body("cabin", 7, 4000.0, (0.0, 0.26, 0.0), (2800.0, 3800.0, 5100.0)),
        Body("boom", 8, 2400.0, (0.3, 0.0, 2.83), (7200.0, 7200.0, 100.0)),
        Body("telescope", 9, 1600.0, (0.35, 0.0, -4.5), (10800.0, 10800.0, 50.0)),
        Body("hook", 13, 790.0, (0.0, 0.0, 0.0), (50.0, 50.0, 50.0)),
    )
    geometry = CraneGeometry(rows=rows, bodies=bodies, base_row=DHRow(0.0, 0.66, 1.0, 0.0))
    out_k, out_c, wh_k, wh_c = 20.0e6, 2.55e6, 17.5e5, 7.5e4  # [paper]
    pad = 0.5 * 0.5  # m^2 outrigger pontoon [assumed]
    tyre = 0.3 * 0.4  # m^2 tyre patch [assumed]
    # LuGre: the tyres the paper's values; the pads steel on ground, about 1 mm of pre-sliding
    # deflection at mu_s (sigma_0 = 900 1/m, sigma_1 = 23.5 s/m) [assumed, reference sheet]
    pad_friction, tyre_friction = LuGre.pad(), LuGre()
    zo, zw, yw = OUTRIGGER_Z, round(OUTRIGGER_Z + WHEEL_CLEARANCE, 9), WHEEL_HALF_TRACK
    positions = (  # supports a..h (SUPPORT_LABELS)
        ("outrigger", (2.4, 3.0, zo)),
        ("outrigger", (2.4, -3.0, zo)),
        ("outrigger", (-3.4, 3.0, zo)),
        ("outrigger", (-3.4, -3.0, zo)),
        ("wheel", (3.4, yw, zw)),
        ("wheel", (3.4, -yw, zw)),
        ("wheel", (-3.9, yw, zw)),
        ("wheel", (-3.9, -yw, zw)),
    )
    supports = tuple(
        Support(
            name=SUPPORT_NAMES[i],
            label=SUPPORT_LABELS[i],
            kind=kind,
            position=pos,
            k=out_k if kind == "outrigger" else wh_k,
            c=out_c if kind == "outrigger" else wh_c,
            pad_area=pad if kind == "outrigger" else tyre,
            friction=pad_friction if kind == "outrigger" else tyre_friction,
        )
        for i, (kind, pos) in enumerate(positions)
    )
    hull = Hull(carrier=Box((-4.6, -yw, -1.2), (4.4, yw, 0.0)))  # as wide as the wheel track
    return CraneModel(geometry=geometry, supports=supports, grounds=(Ground(),) * N_SUPPORTS, hull=hull)


# --------------------------------------------------------------------------- packing
class Params(NamedTuple):
    """Read-only float64/int64 arrays that the compiled kernels read (packed by :func:`pack`).

    Bodies are indexed 0..7 for frames 6..13 (0 = base). Contacts 0..7 are the supports,
    contact 8 is the hook/load, contact 9 the boom tip, 10..30 the hull (``state.CONTACT_FIELDS``).
    """

    dh: np.ndarray  # (7, 5) theta, d, a, alpha offsets of links 7..13, fixed pre-rotation Rx
    jtype: np.ndarray  # (7,) 0.0 revolute, 1.0 prismatic (float: the arrays share one buffer)
    body_mass: np.ndarray  # (8,) kg, body 7 (frame 13) without payload
    body_com: np.ndarray  # (8, 3) m, in own frame
    body_inertia: np.ndarray  # (8, 3, 3) kg m^2 about CoG, own frame axes
    sup_pos: np.ndarray  # (8, 3) m, in frame 6
    sup_kc: np.ndarray  # (NC, 2) k N/m, c N s/m; row 8 = load contact, row 9 = boom tip, 10.. hull
    lugre: np.ndarray  # (NC, 2, 6) mu_s, mu_c, sigma_0, sigma_1, sigma_2, v_s; rows x, y alike (isotropic)
    ground: np.ndarray  # (8, 8) compliance, creep_time, t_fail, depth, scale, shape, p_max, area
    gravity: np.ndarray  # (3,) m/s^2, world
    servo: np.ndarray  # (4, 2) kp, kd of the ideal drive on q7, q8, q9, q13
    hyd: np.ndarray  # (NH,) the hydraulic drive, layout in hydraulics.py
    limits: np.ndarray  # (3, 5) end stops of q8, q9, q13: velocity index, lo, hi, k, c
    hull_pos: np.ndarray  # (NHULL, 3) m, each hull contact in its body's frame (state.HULL_FIRST order)
    hull_box: np.ndarray  # (NHG, 6) m, each hull group's bounding box in its body's frame: centre, half sizes
    scheme: np.ndarray  # (1,) the event scheme: index into EVENT_SCHEMES (0 substeps, 1 located)


def _lugre_row(lg: LuGre) -> list[float]:
    return [lg.mu_s, lg.mu_c, lg.sigma_0, lg.sigma_1, lg.sigma_2, lg.v_s]


def _pack_hull(hull: Hull) -> tuple[np.ndarray, np.ndarray]:
    """The hull's contact points in their bodies' frames (NHULL, 3) and each group's bounding
    box (NHG, 6: centre, half sizes), the box the early exit of ``contacts.contact_forces``
    tests (for a box group its own box, for a row of points along an axis the segment)."""
    pts = hull.points()
    if len(pts) != NHULL:
        raise ValueError(f"Hull: {len(pts)} points, the compiled layout has {NHULL}")
    pos = np.array([p for _, p in pts], dtype=float)
    frames = np.array([f for f, _ in pts])
    box = np.zeros((NHG, 6))
    for g in range(NHG):
        a = HULL_FIRST[g] - IC_HULL
        b = HULL_FIRST[g + 1] - IC_HULL if g + 1 < NHG else NHULL
        if not np.all(frames[a:b] == HULL_BODY[g] + 6):
            raise ValueError(f"Hull: group {g} must lie on frame {HULL_BODY[g] + 6}, got frames {frames[a:b]}")
        lo, hi = pos[a:b].min(axis=0), pos[a:b].max(axis=0)
        box[g, :3] = 0.5 * (lo + hi)
        box[g, 3:] = 0.5 * (hi - lo)
    return pos, box


def _pack_geometry(geo: CraneGeometry) -> tuple[np.ndarray, ...]:
    """The chain's arrays of :class:`Params`: dh, jtype, body_mass, body_com, body_inertia and
    the end stops (limits)."""
    dh = np.array([[r.theta, r.d, r.a, r.alpha, 0.0] for r in geo.rows])
    dh[3, 4] = ROPE_CHART_ROTATION  # joint 10
    jtype = np.array([0.0 if r.joint == "revolute" else 1.0 for r in geo.rows])
    mass = np.zeros(8)
    com = np.zeros((8, 3))
    inertia = np.zeros((8, 3, 3))
    for b in geo.bodies:
        i = b.frame - 6
        mass[i] = b.mass
        com[i] = b.com
        inertia[i] = np.array(b.inertia)
    el = [math.pi / 2 + math.radians(a) for a in geo.elevation_range_deg]
    limits = np.array(
        [
            [7.0, el[0], el[1], *geo.stop_boom],
            [8.0, *geo.telescope_range, *geo.stop_telescope],
            [12.0, geo.rope_range[0], math.inf, *geo.stop_rope],
        ]
    )
    return dh, jtype, mass, com, inertia, limits


class PackMemo:
    """What :func:`pack_flat` packed last for one owner (a simulator), so that the next model
    packs faster, to the same numbers: the flat buffers of the last ``MODELS`` models, and the
    arrays of the model parts that no scenario changes (the geometry, the hull, the hydraulic
    drive), each for the part object it packed last. Models and their parts are frozen
    dataclasses, so the same object packs to the same numbers; a model made with
    :meth:`CraneModel.replace` holds the parts it did not change, the same objects. The memo
    holds the objects, so that no id is reused while it keys on them; it matches by identity
    (``is``), never by equality (a deep comparison would cost what the packing does)."""

    #: flat buffers kept: an episode's model and the base model its draws run on
    MODELS = 2

    __slots__ = ("models", "parts")

    def __init__(self) -> None:
        self.models: list[tuple[CraneModel, np.ndarray, Params]] = []
        self.parts: dict[str, tuple[object, object]] = {}

    def part(self, name: str, obj, make):
        """``make(obj)``, or what it gave the last time for this very object."""
        hit = self.parts.get(name)
        if hit is not None and hit[0] is obj:
            return hit[1]
        value = make(obj)
        for a in value if isinstance(value, tuple) else (value,):
            a.setflags(write=False)  # shared by every pack that takes it from here
        self.parts[name] = (obj, value)
        return value

    def flat(self, model: CraneModel):
        """The (buffer, Params) packed last for this very model, or None."""
        for m, buf, views in self.models:
            if m is model:
                return buf, views
        return None

    def keep(self, model: CraneModel, buf: np.ndarray, views: Params) -> None:
        self.models = [(model, buf, views), *self.models[: self.MODELS - 1]]


def _params(model: CraneModel, memo: PackMemo | None = None) -> Params:
    """The arrays of :class:`Params` for ``model`` (not yet in one buffer); ``memo`` gives the
    parts it packed before (:class:`PackMemo`)."""

    def part(name, obj, make):
        return make(obj) if memo is None else memo.part(name, obj, make)

    dh, jtype, mass, com, inertia, limits = part("geometry", model.geometry, _pack_geometry)
    sup_pos = np.array([s.position for s in model.supports])
    kc = np.zeros((NC, 2))
    lugre = np.zeros((NC, 2, 6))
    for i, s in enumerate(model.supports):
        kc[i] = (s.k, s.c)
        lugre[i, 0] = lugre[i, 1] = _lugre_row(s.friction)
    kc[IC_LOAD] = (model.load_contact.k, model.load_contact.c)
    lugre[IC_LOAD, 0] = lugre[IC_LOAD, 1] = _lugre_row(model.load_contact.friction)
    kc[IC_TIP] = (model.tip_contact.k, model.tip_contact.c)
    lugre[IC_TIP, 0] = lugre[IC_TIP, 1] = _lugre_row(model.tip_contact.friction)
    hull = model.hull
    kc[IC_HULL:] = (hull.contact.k, hull.contact.c)
    lugre[IC_HULL:, 0] = lugre[IC_HULL:, 1] = _lugre_row(hull.contact.friction)
    hull_pos, hull_box = part("hull", hull, _pack_hull)
    if not model.friction:
        # sigma_0 = sigma_1 = sigma_2 = 0: F_f = 0 exactly, eta = 1 keeps eq. 7 regular
        lugre[:] = [1.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    ground = np.array(
        [
            [
                g.compliance,
                g.creep_time,
                g.failure_time,
                g.failure_depth,
                g.failure_scale,
                g.failure_shape,
                g.bearing_capacity,
                s.pad_area,
            ]
            for g, s in zip(model.grounds, model.supports, strict=True)
        ]
    )
    servo = np.array([model.ideal_drive.kp, model.ideal_drive.kd]).T.copy()
    hyd = part("hydraulics", model.hydraulics, pack_hydraulics)
    return Params(
        dh, jtype, mass, com, inertia, sup_pos, kc, lugre, ground, model.gravity.vector(), servo, hyd, limits,
        hull_pos, hull_box, np.array([float(EVENT_SCHEMES.index(model.event_scheme))]),
    )  # fmt: skip


def pack(model: CraneModel) -> Params:
    """Pack a model into the arrays of :class:`Params` (made read-only)."""
    from crane_env.physics.buffers import flat_params

    return flat_params(_params(model))[1]  # read-only views into one buffer (see buffers.py)


def pack_flat(model: CraneModel, memo: PackMemo | None = None) -> tuple[np.ndarray, Params]:
    """The flat parameter buffer of ``model`` and its Params of views (buffers.py), both
    read-only. ``memo`` (a :class:`PackMemo`) returns the buffer it holds for this very model,
    and packs the parts it has packed before from its copies: the same numbers, faster.
    ValueError where a value, valid alone, takes a derived number past the float range (a drum
    radius of 1e-200 m squared, a gear of 1e200 squared)."""
    from crane_env.physics.buffers import flat_params

    if memo is not None:
        hit = memo.flat(model)
        if hit is not None:
            return hit
    try:
        packed = _params(model, memo)
    except ArithmeticError as e:  # ZeroDivisionError, OverflowError
        raise ValueError(
            f"CraneModel cannot be packed for the physics ({type(e).__name__}: {e}): a value past what "
            "its derived numbers can take"
        ) from e
    buf, views = flat_params(packed)
    if memo is not None:
        memo.keep(model, buf, views)
    return buf, views
