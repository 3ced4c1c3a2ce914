"""Episode scenarios: one episode's random draws (:class:`Scenario`) and the ranges they are drawn
from (:class:`ScenarioRanges`). Every draw comes from the env's ``np_random``; a Scenario passed
as ``reset(options={"scenario": s})`` replays an episode exactly.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace

import numpy as np

from crane_env.physics.model import N_SUPPORTS
from crane_env.physics.model import PAPER_FRICTION as FRICTION_LEVELS  # the paper's levels: (mu_s, mu_c)
from crane_env.physics.simulator import MAX_ANGLE


def check_number(label: str, v) -> float:
    """float(v) for a real number (not a bool, a string or None), else ValueError naming
    ``label`` (a field, ``ScenarioRanges.swing``, or an argument, ``control_period``)."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ValueError(f"{label} must be a number, got {v!r}")
    try:
        return float(v)
    except OverflowError:  # an int past the float range (10**400)
        raise ValueError(f"{label} must be a number within the float range, got {v!r}") from None


def _pair(owner: str, name: str, v, lo_bound=-math.inf, hi_bound=math.inf) -> tuple[float, float]:
    if isinstance(v, (str, bytes)) or not hasattr(v, "__len__") or len(v) != 2:
        raise ValueError(f"{owner}.{name} must be a finite (low, high) pair with low <= high, got {v!r}")
    a = tuple(check_number(f"{owner}.{name}", x) for x in v)
    if not all(math.isfinite(x) for x in a) or a[0] > a[1] or not math.isfinite(a[1] - a[0]):
        raise ValueError(f"{owner}.{name} must be a finite (low, high) pair with low <= high, got {v!r}")
    if a[0] < lo_bound or a[1] > hi_bound:
        raise ValueError(f"{owner}.{name} must lie within [{lo_bound}, {hi_bound}], got {v!r}")
    return a


#: the ScenarioRanges fields that are one number (the others are (low, high) pairs, but friction)
_SCALAR_RANGES = ("max_payload", "failure_probability", "moving_probability")


@dataclass(frozen=True)
class ScenarioRanges:
    """Where each episode's draws come from (SI units; angles in rad unless named _deg).

    ``load_fraction``: the payload as a share of the static tipping payload of the drawn start
    pose (Recover: near the limit; Lift: moderate). ``failure_probability``: chance that one
    support's ground fails in the episode; for Recover it is a loaded outrigger, always.
    ``friction``: names of ``FRICTION_LEVELS`` drawn uniformly (the paper's three levels), for
    the wheels, and for the outrigger pads too unless ``pad_friction`` is set: then each
    episode draws the pads' mu_s uniformly from it (steel pads on ground), mu_c =
    ``PAD_MU_C_RATIO`` mu_s (the paper's high level's ratio), the same for all four pads.
    """

    swing: tuple[float, float] = (-math.pi, math.pi)
    elevation_deg: tuple[float, float] = (25.0, 70.0)
    telescope: tuple[float, float] = (9.5, 16.0)
    rope: tuple[float, float] = (2.0, 8.0)
    load_fraction: tuple[float, float] = (0.3, 0.8)
    max_payload: float = 6000.0
    failure_probability: float = 0.2
    failure_time: tuple[float, float] = (2.0, 20.0)
    failure_depth: tuple[float, float] = (0.3, 1.0)
    failure_scale: tuple[float, float] = (0.2, 0.8)
    failure_shape: tuple[float, float] = (1.5, 3.0)
    friction: tuple[str, ...] = ("high", "medium", "low")
    pad_friction: tuple[float, float] | None = None  # mu_s of the pads; None: the wheels' level (v0)
    slope_deg: tuple[float, float] = (0.0, 2.0)
    # Lift targets: the hook of a pose slewed by target_swing from the start, its elevation,
    # telescope and rope drawn from the ranges above, kept when its radius (m) and hook height
    # above the ground (m) lie in these; load_fraction then applies to the smallest static
    # tipping payload over the start, the target and the slew between them (a feasible lift)
    target_swing: tuple[float, float] = (-math.pi / 2, math.pi / 2)
    target_radius: tuple[float, float] = (5.0, 14.0)
    target_height: tuple[float, float] = (2.0, 10.0)
    # Recover: probability that the crane is moving at the start, and the voltage it moves at
    moving_probability: float = 0.7
    moving_voltage: tuple[float, float] = (3.0, 8.0)

    def __post_init__(self):
        """Each field checked and stored by its kind (a (low, high) pair, a number, level names),
        whatever sequence or number type it was given as; ValueError naming the field."""
        o = "ScenarioRanges"
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "pad_friction":
                if v is not None:
                    object.__setattr__(self, f.name, _pair(o, f.name, v, 0.05, 1.5))
            elif f.name == "friction":
                # an ordered sequence of names (a set's order would make the draws irreproducible)
                names = tuple(v) if isinstance(v, (tuple, list, np.ndarray)) else ()
                if not names or any(not isinstance(n, str) or n not in FRICTION_LEVELS for n in names):
                    raise ValueError(f"{o}.friction must name levels from {tuple(FRICTION_LEVELS)}, got {v!r}")
                object.__setattr__(self, f.name, names)
            elif f.name not in _SCALAR_RANGES:
                bounds = {
                    "elevation_deg": (0.0, 90.0),
                    "telescope": (0.0, math.inf),
                    "rope": (0.0, math.inf),
                    "load_fraction": (0.0, 1.5),
                    "failure_time": (0.0, math.inf),
                    "failure_depth": (0.0, 5.0),
                    "failure_scale": (1e-3, 10.0),
                    "failure_shape": (0.5, 10.0),
                    "slope_deg": (0.0, 10.0),
                    "target_radius": (0.0, math.inf),
                    "target_height": (0.0, math.inf),
                    "moving_voltage": (0.0, 10.0),
                    # the simulator's bound (the float spacing beyond it would freeze a step)
                    "swing": (-MAX_ANGLE, MAX_ANGLE),
                }.get(f.name, (-math.inf, math.inf))
                object.__setattr__(self, f.name, _pair(o, f.name, v, *bounds))
            else:
                x = check_number(f"{o}.{f.name}", v)
                if not math.isfinite(x) or x < 0 or (f.name.endswith("probability") and x > 1):
                    raise ValueError(f"{o}.{f.name} must be finite, >= 0 (and <= 1 for a probability), got {v!r}")
                object.__setattr__(self, f.name, x)
        lo, hi = self.swing[0] + self.target_swing[0], self.swing[1] + self.target_swing[1]
        if not (-MAX_ANGLE <= lo and hi <= MAX_ANGLE):  # a Lift target's swing, swing + target_swing
            raise ValueError(
                f"{o}.swing + {o}.target_swing must lie within [{-MAX_ANGLE}, {MAX_ANGLE}] rad, got "
                f"{self.swing!r} + {self.target_swing!r}"
            )

    def for_model(self, model) -> ScenarioRanges:
        """These ranges, written for the reference crane, carried over to the crane ``model``:
        the lengths (telescope, rope, target radius and height) scaled by the ratio of the two
        telescopes' full extension and kept within the model's ranges, ``max_payload`` by the
        ratio of the rated payloads. The reference crane gets these ranges unchanged."""
        from crane_env.physics import reference

        ref = reference().geometry
        geo = model.geometry
        k = geo.telescope_range[1] / ref.telescope_range[1]
        kp = geo.max_payload / ref.max_payload
        if k == 1.0 and kp == 1.0:
            return self

        def fit(pair, lim):
            lo, hi = (min(max(v * k, lim[0]), lim[1]) for v in pair)
            return (lo, hi)

        el = tuple(min(max(v, geo.elevation_range_deg[0]), geo.elevation_range_deg[1]) for v in self.elevation_deg)
        return replace(
            self,
            telescope=fit(self.telescope, geo.telescope_range),
            rope=fit(self.rope, geo.rope_range),
            elevation_deg=el,
            target_radius=(self.target_radius[0] * k, self.target_radius[1] * k),
            target_height=(self.target_height[0] * k, self.target_height[1] * k),
            max_payload=self.max_payload * kp,
        )

    def check_against(self, model) -> None:
        """Raise ValueError naming the field when a range leaves what the crane ``model``
        (a :class:`~crane_env.physics.CraneModel`) can do: elevation, telescope and rope within
        the geometry's ranges, ``max_payload`` within its rated payload."""
        geo = model.geometry
        for name, (lo, hi) in (
            ("elevation_deg", geo.elevation_range_deg),
            ("telescope", geo.telescope_range),
            ("rope", geo.rope_range),
        ):
            a, b = getattr(self, name)
            if a < lo or b > hi:
                raise ValueError(f"ScenarioRanges.{name} must lie within the model's [{lo}, {hi}], got {(a, b)!r}")
        if self.max_payload > geo.max_payload:
            raise ValueError(
                f"ScenarioRanges.max_payload must be <= the model's max_payload {geo.max_payload} kg, "
                f"got {self.max_payload!r}"
            )


#: mu_c / mu_s of a pad drawn from ``ScenarioRanges.pad_friction`` (the paper's high level, 0.7 / 0.9)
PAD_MU_C_RATIO = FRICTION_LEVELS["high"][1] / FRICTION_LEVELS["high"][0]


#: the farthest a Lift target may lie from the crane's origin along any axis, m (the reference
#: crane reaches about 40 m; the bound only keeps the distance and its progress finite)
MAX_TARGET = 1.0e4


@dataclass(frozen=True)
class Scenario:
    """One episode's draws, common to every task. Replay with
    ``env.reset(options={"scenario": scenario})`` (a task may extend it: :class:`LiftScenario`)."""

    payload: float
    swing: float
    elevation: float
    telescope: float
    rope: float
    friction: tuple[tuple[float, float], ...]  # (mu_s, mu_c) per support, 8
    slope: float = 0.0
    downhill: float = 0.0
    failure_support: int = -1  # -1: no ground failure
    failure_time: float = math.inf
    failure_depth: float = 0.4
    failure_scale: float = 0.4
    failure_shape: float = 2.0
    initial_voltages: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # V, held until acted

    def __post_init__(self):
        fr = self.friction
        if isinstance(fr, str) or not hasattr(fr, "__len__") or len(fr) != N_SUPPORTS:
            raise ValueError(f"Scenario.friction must hold {N_SUPPORTS} (mu_s, mu_c) pairs, got {fr!r}")
        for pair in fr:
            if isinstance(pair, str) or not hasattr(pair, "__len__") or len(pair) != 2:
                raise ValueError(f"Scenario.friction must hold {N_SUPPORTS} (mu_s, mu_c) pairs, got {fr!r}")
            for mu in pair:
                check_number("Scenario.friction", mu)
        fs = self.failure_support
        if isinstance(fs, (bool, np.bool_)) or not isinstance(fs, (int, np.integer)) or not -1 <= fs < N_SUPPORTS:
            raise ValueError(f"Scenario.failure_support must be the integer -1 or 0..7, got {fs!r}")
        for name in ("payload", "swing", "elevation", "telescope", "rope", "slope", "downhill"):
            if not math.isfinite(check_number(f"{type(self).__name__}.{name}", getattr(self, name))):
                raise ValueError(f"{type(self).__name__}.{name} must be finite, got {getattr(self, name)!r}")
        for name in ("failure_time", "failure_depth", "failure_scale", "failure_shape"):
            check_number(f"Scenario.{name}", getattr(self, name))  # their ranges: the model's check
        u = self.initial_voltages
        if isinstance(u, str) or not hasattr(u, "__len__") or len(u) != 4:
            raise ValueError(f"Scenario.initial_voltages must hold 4 voltages, got {u!r}")
        for v in u:
            check_number("Scenario.initial_voltages", v)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class LiftScenario(Scenario):
    """A Lift episode's draws: the common ones and the target."""

    # world x, y, z of the hook target, m (required: a dataclass field after defaulted ones
    # needs a default, so None stands for none given)
    target: tuple[float, float, float] | None = None
    # the pose whose hook position is the target: swing, elevation (rad), telescope, rope (m)
    target_pose: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    def __post_init__(self):
        super().__post_init__()
        t = self.target
        if t is None:
            raise ValueError("LiftScenario.target is required: the world x, y, z of the hook target (m)")
        bad = ValueError(
            f"LiftScenario.target must be 3 finite coordinates within +-{MAX_TARGET:g} m of the crane, got {t!r}"
        )
        if isinstance(t, str) or not hasattr(t, "__len__") or len(t) != 3:
            raise bad
        if not all(abs(check_number("LiftScenario.target", v)) <= MAX_TARGET for v in t):
            raise bad
        p = self.target_pose
        if isinstance(p, str) or not hasattr(p, "__len__") or len(p) != 4:
            raise ValueError(f"LiftScenario.target_pose must hold 4 finite numbers, got {p!r}")
        if not all(math.isfinite(check_number("LiftScenario.target_pose", v)) for v in p):
            raise ValueError(f"LiftScenario.target_pose must hold 4 finite numbers, got {p!r}")


#: the largest reward weight (and margin threshold): every term of a step then stays far from
#: overflowing a float (an effort weight of 1e308 made the reward -inf)
MAX_WEIGHT = 1e9


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms (all reported in ``info`` as ``reward_<name>``)."""

    progress: float = 1.0  # Lift: per metre of distance to the target gained
    alive: float = 0.1  # Recover: per control step upright
    tilt: float = 1.0  # times (tilt / tilt limit)^2
    margin: float = 0.5  # times the shortfall of the stability margin below margin_threshold, per m
    sway: float = 0.2  # times (sway / 0.2 rad)^2
    effort: float = 0.01  # times |action|^2
    overturn: float = 100.0  # once, on overturning
    release: float = 20.0  # Recover: once, when the payload is released
    success: float = 50.0  # Lift: once, at the target with little sway
    margin_threshold: float = 0.3  # m; also the safety cost's threshold

    def __post_init__(self):
        for f in fields(self):
            v = check_number(f"RewardWeights.{f.name}", getattr(self, f.name))
            if not (0.0 <= v <= MAX_WEIGHT):
                got = getattr(self, f.name)
                raise ValueError(f"RewardWeights.{f.name} must be in [0, 1e9], got {got!r}")
            object.__setattr__(self, f.name, v)

    @classmethod
    def for_version(cls, version: int) -> RewardWeights:
        """The default weights of a task version: v0 these defaults; v1 ``V1_WEIGHTS``."""
        return cls() if version == 0 else cls(**V1_WEIGHTS)

    def shaping_bound(self) -> float:
        """The most the per-step shaping terms (tilt, margin, sway, effort) can cost in one
        step at v1, where each is bounded: tilt at the limit, margin shortfall at the
        threshold, sway at ``SWAY_CAP`` = 1, effort at |a|^2 = 4."""
        return self.tilt + self.margin * self.margin_threshold + self.sway + 4.0 * self.effort


#: v1's cost of releasing the payload, against the overturn's 100: releasing pays only where the
#: chance of overturning otherwise exceeds about 0.6 (60 / 100, the alive reward aside), so
#: "always drop" is not the optimum it was at v0's 20.
RELEASE_COST_V1 = 60.0
#: v1's weights. The shaping terms are scaled so that together they cost at most 0.1 per step
#: (``shaping_bound``, the alive reward): over a whole episode they can never outweigh an event,
#: so every Recover return orders the outcomes, crane and load kept (return 0 to 30) > crane
#: kept, load released (-60 to -30) > overturned (-100 plus what was earned before). At v0 a
#: crane saved by a release but left tilted on its failed support could end below an overturn
#: (the tilt, margin and sway terms summed over the rest of the episode).
V1_WEIGHTS = dict(tilt=0.04, margin=0.1, sway=0.02, effort=0.0025, release=RELEASE_COST_V1)


def friction_pairs(names: list[str]) -> tuple[tuple[float, float], ...]:
    return tuple(FRICTION_LEVELS[n] for n in names)


def uniform(rng: np.random.Generator, pair: tuple[float, float]) -> float:
    return float(rng.uniform(pair[0], pair[1])) if pair[1] > pair[0] else float(pair[0])


__all__ = [
    "Scenario",
    "LiftScenario",
    "ScenarioRanges",
    "RewardWeights",
    "FRICTION_LEVELS",
    "PAD_MU_C_RATIO",
    "RELEASE_COST_V1",
    "V1_WEIGHTS",
    "friction_pairs",
    "uniform",
    "field",
]
