"""The paper's four case studies as runnable scenarios (full model: hydraulic drive, valves
driven by voltage schedules, no kinematic shortcuts).

Each case is a frozen dataclass holding its pose and operator schedule; every value the paper
does not give is a *calibration*, recorded next to the field with the reason. ``run_case(n,
variant)`` simulates one variant and returns a :class:`Run` (time histories as numpy arrays);
``outcomes(n, runs)`` measures the case's outcomes; ``PAPER`` holds the paper's reported
figures and the bands our outcomes are checked against (stated once, in :mod:`.outcome_tables`).

Conventions (see ``crane_env/physics/measures.py``): base roll is about the carrier's long axis
x6 (positive lifts the left side), pitch about y6 (positive nose down), yaw about the vertical.
Tipping over the left edge a-c is negative roll, over the rear edge c-d negative pitch, over the
front edge a-b positive pitch. Supports: a, b, c, d outriggers (front-left, front-right,
rear-left, rear-right), e, f front wheels (left, right), g, h rear wheels (left, right).
Swing q7 = 0 points the boom over the rear, q7 = 180 deg over the front, -90 deg over the left.
Voltages: positive swings counter-clockwise seen from above, raises the boom.

The crane is the reference one (:func:`crane_env.physics.reference`); its numbers (the boom
foot's radius, gravity, the support labels, the friction levels) are read from the model
(:mod:`crane_env.physics.poses`), never copied here.

All angles in fields named ``*_deg`` are degrees; everything else is SI.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, fields

import numpy as np

from crane_env.physics.model import PAPER_FRICTION

# --------------------------------------------------------------------------- thresholds
#: a run has overturned when its final base tilt exceeds this (deg): the one criterion of the
#: case studies and the demo (``python -m crane_env.demo``). 30 deg is well past the tipping
#: angle of every edge (the empty crane, boom out over the front-left, tips about e-c at some
#: 15 deg): a crane this far over does not come back. It judges a *finished* run. The envs'
#: ``tilt_limit_deg`` (25 deg) is a separate task parameter on purpose: it *ends* an episode
#: while the crane is still falling (no training steps spent on a lost crane) and scales the
#: reward's tilt penalty, so a task may tighten or loosen it without changing what counts as
#: overturned in the paper's cases.
OVERTURNED_TILT_DEG = 30.0
#: a run in which the load was dropped has rolled back when its final tilt is below this (deg)
ROLLED_BACK_TILT_DEG = 5.0
#: a support "carries load" over a window when its mean normal force is at least this share of
#: the machine's weight (payload included): 1 % of ~250 kN is 2.5 kN, well above the noise of a
#: rocking carrier and well below any support that really helps to hold the crane
CARRY_SHARE = 0.01
#: window before the ground failure (case 1) and at the end of a run, s; 4 s spans at least one
#: period of the hook's sway (3 m rope: 3.5 s), so a rocking carrier is averaged over a cycle
BEFORE_WINDOW_S = 1.0
FINAL_WINDOW_S = 4.0
#: case 1: the support set that carries the crane when its tilt first passes this is the
#: tipping edge (deg)
TIP_EDGE_TILT_DEG = 5.0
#: record interval of the time histories (s); the operator reacts at this granularity
RECORD_DT = 0.01


# --------------------------------------------------------------------------- scenarios

#: case fields that are durations (s, > 0 where given) and lengths or masses (> 0 / >= 0)
_POSITIVE = ("duration", "after", "max_duration", "failure_scale", "lever_ramp", "record_dt", "telescope", "rope")
_NON_NEGATIVE = ("payload", "failure_time", "failure_depth", "radius", "turn_deg")


def _check_case(case) -> None:
    """ValueError naming the field for a case whose numbers cannot run: a value not finite (an
    infinite duration ran forever), a duration or length not positive, a direction not +-1."""
    name = type(case).__name__
    for f in fields(case):
        v = getattr(case, f.name)
        if v is None or isinstance(v, str):
            continue
        flat = [x for pair in v for x in pair] if f.name == "volts" and isinstance(v, tuple) else [v]
        for x in flat:
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise ValueError(f"{name}.{f.name} must be a finite number, got {v!r}")
        if f.name in _POSITIVE and not v > 0:
            raise ValueError(f"{name}.{f.name} must be > 0, got {v!r}")
        if f.name in _NON_NEGATIVE and not v >= 0:
            raise ValueError(f"{name}.{f.name} must be >= 0, got {v!r}")
    if not 0.0 < getattr(case, "drop_tilt_deg", 15.0) < 90.0:
        raise ValueError(f"{name}.drop_tilt_deg must be in (0, 90), got {case.drop_tilt_deg!r}")
    if getattr(case, "direction", 1) not in (-1, 1):
        raise ValueError(f"{name}.direction must be +1 (counter-clockwise) or -1, got {case.direction!r}")


@dataclass(frozen=True)
class GroundFailureCase:
    """Case study 1: ground failure under the loaded front-left outrigger a.

    Variants: "A" no action; "B" the load is dropped once the base tilt passes 15 deg.
    """

    payload: float = 5000.0  # kg [paper]
    # [calibrated] the paper's "boom reach is 14 m" is read as the boom length q9 = 14 m: a 14 m
    # load *radius* is beyond this model's static tipping limit with 5 t over the front-left
    # (4,622 kg, the compliant limit; 4,650 kg by the rigid moment balance: docs/case-studies.md
    # has the command), so the crane would tip before any failure.
    telescope: float = 14.0  # m, q9
    # [calibrated] load radius from the swing axis (elevation 52.7 deg, ``elevation_on``):
    # the middle of the range (8 - 12 m) in which both of the paper's outcomes come out; at
    # 12.5 m the load, dropped at 15 deg, is dropped too late and the crane still overturns.
    radius: float = 10.0  # m
    rope: float = 3.0  # m, q13 [calibrated: a short rope, the hook near the boom head]
    # [calibrated] over the front-left quadrant, on the diagonal: a, b, c carry, d carries nothing
    swing_deg: float = -135.0
    failure_time: float = 4.0  # s [paper: t ~ 4 s]
    # [assumed, the reference sheet's Weibull failure] the pad sinks 0.4 m and then holds again:
    # it reaches the bottom of the failed ground at 12.8 deg of tilt (``outcomes``'
    # ``A.pad_a_regains_tilt_deg``). That is what lets the
    # drop at 15 deg save the crane: with a bottomless failure (depth >= 1 m) the empty crane,
    # boom still out over the front-left, is itself past its tipping angle about e-c (~15 deg)
    # and overturns even after the drop.
    failure_depth: float = 0.4  # m
    failure_scale: float = 0.4  # s
    failure_shape: float = 2.0
    drop_tilt_deg: float = 15.0  # [paper]
    duration: float = 16.0  # s
    # the drive holding the pose: "hydraulic" (the full model, valves in neutral) or "ideal"
    # (the PD servo of Simulator.reset; the demo's variant, ``crane_env.cases.demo``)
    drive: str = "hydraulic"
    # s between records (the operator reacts at this granularity); None: every physics step
    record_dt: float | None = RECORD_DT

    def elevation_on(self, model) -> float:
        """Boom elevation above horizontal (rad) that puts the load (the boom tip, the hook
        hanging plumb under it) ``radius`` m from the swing axis with ``telescope`` on
        ``model`` (``CraneModel.elevation_for_radius``); ValueError when out of reach."""
        return model.elevation_for_radius(self.radius, self.telescope)

    @property
    def elevation(self) -> float:
        """:meth:`elevation_on` the reference crane (rad)."""
        return self.elevation_on(_reference())

    def __post_init__(self):
        _check_case(self)


@dataclass(frozen=True)
class BoomLoweringCase:
    """Case study 2: lowering the boom with 3.5 t until the crane starts to tip.

    The operator lowers the boom from 55 deg; the crane "starts to tip" when it stands on one
    edge only (the stability margin reaches 0: both rear outriggers have lifted). Then: "A" the
    operator raises the boom again (full lever up); "B" the operator stops the boom (neutral).
    """

    payload: float = 3500.0  # kg [paper]
    start_elevation_deg: float = 55.0  # [paper: ~55 deg]
    # [calibrated] boom over the front: the front wheels e, f (1 m ahead of the outriggers a-b,
    # hanging 3 cm up, ``model.WHEEL_CLEARANCE``) catch the tilting crane, so it can tilt a few
    # degrees and come back; the clearance sets how far it falls (B's peak: 2.4 deg at 2 cm,
    # 3.3 at 3 cm, 4.2 at 4 cm, 5.2 at 5 cm).
    # Over the side or the rear nothing catches it: stopped at its tipping limit it overturns
    # in both scenarios (tried).
    swing_deg: float = 180.0
    # [calibrated] q9 = 12.2 m puts this model's static tipping limit with 3.5 t over the front
    # at 31 deg, the paper's angle.
    telescope: float = 12.2  # m
    rope: float = 3.0  # m [calibrated]
    # [calibrated] lowering lever: 4 V (about 2.4 deg/s). Both peaks grow with the lowering
    # speed, A staying about 0.85 deg above B (A / B with the 3 cm clearance: 4.12 / 3.30 deg at
    # 4 V, 4.53 / 3.69 at 5 V, 4.99 / 4.16 at 6 V): a faster lever brings A nearer the paper's
    # 5.5 only by taking B to its bound of 4, so 4 V keeps both inside their bands with margin.
    lower_volts: float = 4.0
    # [calibrated] the lever opens over one pendulum period of the load (2 pi sqrt(L / g)),
    # which starts the lowering without setting the load swinging; with an abrupt lever the
    # load's sway decides where the crane first lifts (18 to 41 deg in a scan of lever speeds
    # and boom lengths), not statics
    lever_ramp: float | None = None  # s; None = one pendulum period
    raise_volts: float = 10.0  # scenario A: full lever up
    after: float = 16.0  # s simulated after the operator's reaction
    max_duration: float = 40.0  # s

    def ramp_on(self, model) -> float:
        """The lever's opening time (s) on ``model``: ``lever_ramp``, or one pendulum period
        2 pi sqrt(rope / g) of the load with the model's gravity."""
        return self.lever_ramp if self.lever_ramp is not None else 2.0 * math.pi * math.sqrt(self.rope / model.g)

    @property
    def ramp(self) -> float:
        """:meth:`ramp_on` the reference crane (s)."""
        return self.ramp_on(_reference())

    def __post_init__(self):
        _check_case(self)


@dataclass(frozen=True)
class SlewCase:
    """Case study 3: slewing a full turn with 3.5 t at 27 and at 18 deg/s (variants "27", "18")."""

    payload: float = 3500.0  # kg [paper]
    # [calibrated] q9, elevation and rope put the static load moment inside the limits in every
    # direction, close enough to them that the load's swing at 27 deg/s lifts the base about
    # 1 deg over the left side and about 2 deg over the rear. The lift falls steeply with the
    # elevation (about a-c / c-d: 2.1 / 3.9 deg at 68.5, 1.3 / 1.8 at 69, 0.7 / 0.7 at 69.5,
    # none at 70.5 deg; at 68 deg 10 deg about c-d, at 67.5 deg it overturns).
    telescope: float = 13.5  # m
    elevation_deg: float = 69.0
    rope: float = 6.0  # m
    # [calibrated] start over the front and slew counter-clockwise (seen from above): left
    # side, rear, right side. The hook's swing set off by the start keeps its plane in space, so
    # a quarter turn later, over the left side (edge a-c), it is radial and adds to the steady
    # outward (centrifugal) swing; over the rear it is tangential, and there the steady outward
    # swing alone lifts the weakest side (edge c-d). Clockwise, or starting over the rear or a
    # side, the left side stays down while the rear lifts.
    start_swing_deg: float = 180.0
    direction: int = +1  # +1 counter-clockwise, -1 clockwise
    turn_deg: float = 360.0  # [paper: about 360 deg]
    # the operator's lever opens (and closes) linearly over 1.5 s: an abrupt start would make
    # the hook swing violently
    lever_ramp: float = 1.5  # s
    # [calibrated by bisection, ``calibrate_swing_volts``] steady lever voltages that give a
    # mean slewing speed of 27 and 18 deg/s in this pose
    volts: tuple[tuple[float, float], ...] = ((27.0, 7.383), (18.0, 6.0445))
    after: float = 6.0  # s after the lever is back in neutral

    def volts_for(self, speed: float) -> float:
        for s, v in self.volts:
            if s == speed:
                return v
        raise ValueError(f"no calibrated voltage for {speed} deg/s (have {[s for s, _ in self.volts]})")

    def __post_init__(self):
        _check_case(self)


#: (mu_s, mu_c) of the wheels [paper]: the paper's levels, ``crane_env.physics.model.PAPER_FRICTION``
FRICTIONS: dict[str, tuple[float, float]] = PAPER_FRICTION


@dataclass(frozen=True)
class WheelFrictionCase:
    """Case study 4: on wheels, slewing about 180 deg under high, medium and low wheel friction
    (variants "high", "medium", "low")."""

    payload: float = 1000.0  # kg [paper]
    telescope: float = 12.0  # m [paper: "the boom reaching a 12 m length"]
    # [calibrated] 78 deg, the boom's top elevation: on its wheels this model's crane has little
    # margin over the side with 1 t at q9 = 12 m (with the 2.5 m track of the sheet's first
    # revision it overturned there at any lower elevation), and any 180 deg slew passes a side.
    elevation_deg: float = 78.0
    rope: float = 1.0  # m [calibrated: the shortest rope, least sway over the side]
    start_swing_deg: float = 0.0  # over the rear, slewing counter-clockwise to the front
    turn_deg: float = 180.0  # [paper: about 180 deg]
    # [calibrated] a step of the lever to 6.5 V (20.9 deg/s, ``swing_speed_deg_s``, within the
    # speeds of the paper's case 3) and back to neutral at 180 deg: the abrupt stop over the
    # front brakes the superstructure hard, and its reaction torque slides the carrier round at
    # medium and low friction (the skid comes at the stop; the start, over the rear, adds -0.04
    # / -0.14 deg at medium / low friction, ``yaw_at_stop_deg``). On the 2.8 m track
    # (``model.WHEEL_HALF_TRACK``) the pose stands up to 7 V and overturns over the side at
    # 7.5 V. Yaw skid high / medium / low (deg): 0.016 / 0.061 /
    # 0.167 at 4.5 V, 0.021 / 0.29 / 0.57 at 5.5 V, 0.031 / 0.65 / 1.22 at 6 V, 0.035 / 1.07 /
    # 1.95 at 6.5 V, 0.043 / 1.51 / 3.07 at 7 V (peak tilts then part by 7 %, against under 1 %
    # at 6.5 V).
    volts: float = 6.5
    after: float = 8.0  # s after the stop
    max_duration: float = 60.0

    def __post_init__(self):
        _check_case(self)


CASES = {1: GroundFailureCase, 2: BoomLoweringCase, 3: SlewCase, 4: WheelFrictionCase}
VARIANTS: dict[int, tuple[str, ...]] = {1: ("A", "B"), 2: ("A", "B"), 3: ("27", "18"), 4: tuple(FRICTIONS)}
TITLES = {
    1: "Ground failure under the front-left outrigger",
    2: "Lowering the boom until the crane starts to tip",
    3: "Slewing a full turn at 27 and 18 deg/s",
    4: "On wheels: slewing 180 deg under three wheel frictions",
}


# --------------------------------------------------------------------------- time histories
@dataclass
class Run:
    """Time histories of one run (numpy arrays after :meth:`finish`; SI units, rad)."""

    case: int
    variant: str
    settled: bool = False
    status: int = 0
    events: dict = field(default_factory=dict)  # named event times (s) and values
    t: object = field(default_factory=list)  # (n,) s
    tilt: object = field(default_factory=list)  # (n,) rad
    rpy: object = field(default_factory=list)  # (n, 3) rad: roll, pitch, yaw
    q_base: object = field(default_factory=list)  # (n, 3) rad: the paper's q4, q5, q6
    rope_angles: object = field(default_factory=list)  # (n, 2) rad: the paper's q10, q11
    # (n, 2) rad: radial (out +), tangential (ccw +), world-horizontal (see _sway)
    sway: object = field(default_factory=list)
    forces: object = field(default_factory=list)  # (n, 8) N
    joints: object = field(default_factory=list)  # (n, 4): q7 rad, q8 rad, q9 m, q13 m
    hook: object = field(default_factory=list)  # (n, 3) m, world
    tip: object = field(default_factory=list)  # (n, 3) m, world
    base: object = field(default_factory=list)  # (n, 3) m, world position of point A
    volts: object = field(default_factory=list)  # (n, 4) V commanded
    margin: object = field(default_factory=list)  # (n,) m stability margin
    payload: object = field(default_factory=list)  # (n,) kg
    rope_tension: object = field(default_factory=list)  # (n,) N
    tip_force: object = field(default_factory=list)  # (n,) N, the ground's on the boom head
    weight: float = 0.0  # N, machine + payload at the start
    labels: str = ""  # the supports' one-character labels (Support.label), in model order

    def record(self, sim, volts) -> None:
        q = sim.q
        self.t.append(sim.t)
        self.tilt.append(sim.tilt)
        self.rpy.append(sim.base_rpy)
        self.q_base.append(q[3:6])
        self.rope_angles.append(q[9:11])
        self.sway.append(_sway(sim))
        self.forces.append(sim.support_forces)
        j = sim.joints
        self.joints.append((j[0], j[1], j[2], j[6]))
        self.hook.append(sim.hook_position)
        self.tip.append(sim.boom_tip)
        self.base.append(sim.x[0:3].copy())
        self.volts.append(np.array(volts, dtype=float))
        self.margin.append(sim.stability().margin)
        self.payload.append(sim.payload)
        self.rope_tension.append(sim.rope_tension)
        self.tip_force.append(sim.tip_ground_force)

    def finish(self) -> Run:
        for name in (
            "t",
            "tilt",
            "rpy",
            "q_base",
            "rope_angles",
            "sway",
            "forces",
            "joints",
            "hook",
            "tip",
            "base",
            "volts",
            "margin",
            "payload",
            "rope_tension",
            "tip_force",
        ):
            setattr(self, name, np.asarray(getattr(self, name), dtype=float))
        return self

    # ---- helpers used by the outcomes
    @property
    def elevation(self) -> np.ndarray:
        """Boom elevation above horizontal, rad."""
        return self.joints[:, 1] - math.pi / 2

    def window(self, t0: float, t1: float) -> np.ndarray:
        return (self.t >= t0) & (self.t < t1)

    def carrying(self, mask: np.ndarray) -> str:
        """Labels of the supports whose mean force over ``mask`` is >= CARRY_SHARE of the weight."""
        f = self.forces[mask].mean(axis=0)
        return "".join(lab for lab, v in zip(self.labels, f, strict=True) if v >= CARRY_SHARE * self.weight)

    def loaded_at(self, i: int) -> str:
        """Labels of the supports with any load at record ``i``."""
        return "".join(lab for lab, v in zip(self.labels, self.forces[i], strict=True) if v > 0.0)


def _sway(sim) -> np.ndarray:
    """Load sway from plumb (rad) in world-horizontal directions: radial (positive away from the
    swing axis) and tangential (positive counter-clockwise seen from above), from the hook's
    offset to the boom tip, the radial direction the horizontal one from the swing axis (point
    A) to the tip. A plumb rope reads (0, 0) however the carrier tilts.

    ``Simulator.sway`` has the same signs (radial = in-plane, tangential = out-of-plane) and the
    same values while the carrier stands upright (``tests/test_cases.py`` pins both), but it
    measures the out-of-plane sway against the boom's luff axis, which tilts with the carrier:
    a plumb rope then reads the luff axis' tilt (-1.9 mrad on wheels with the boom over the
    side in case 4's pose), so the two part by a few mrad in cases 1 and 4 and the case
    outputs keep this world-horizontal measure."""
    tip, hook = sim.boom_tip, sim.hook_position
    axis = sim.x[0:3]  # point A lies on the swing axis
    r = tip[:2] - axis[:2]
    n = math.hypot(r[0], r[1])
    r = r / n if n > 1e-9 else np.array([1.0, 0.0])
    tang = np.array([-r[1], r[0]])
    d = hook - tip
    drop = max(-d[2], 1e-9)
    return np.array([math.atan2(d[:2] @ r, drop), math.atan2(d[:2] @ tang, drop)])


def _simulator(model=None):
    from crane_env.physics import Simulator

    return Simulator(model)


@functools.cache
def _reference():
    """The reference crane (the cases' crane), built once."""
    from crane_env.physics import reference

    return reference()


def _weight(sim) -> float:
    """Weight of the machine and its payload, N."""
    return (sim.model.total_mass_empty + sim.payload) * sim.model.g


def _labels(sim) -> str:
    """The supports' labels joined (the support sets of the outcomes are strings like "abc")."""
    labels = sim.model.support_labels
    if any(len(lab) != 1 for lab in labels):
        raise ValueError(f"the cases name support sets by one-character labels, got {labels!r}")
    return "".join(labels)


def _new_run(n: int, variant: str, sim) -> Run:
    return Run(n, variant, settled=bool(sim.settled), weight=_weight(sim), labels=_labels(sim))


# --------------------------------------------------------------------------- the runs
def start_case1(sc: GroundFailureCase | None = None):
    """A simulator reset to case 1's start: ``sc``'s pose, settled, the ground under outrigger
    a failing at ``failure_time``, held by ``sc.drive`` (``sim.settled`` says whether the crane
    stands with the payload)."""
    from crane_env.physics import Ground

    sc = sc or GroundFailureCase()
    grounds = [Ground()] * 8
    grounds[0] = Ground.failing(sc.failure_time, sc.failure_depth, sc.failure_scale, sc.failure_shape)
    sim = _simulator()
    sim.reset(
        swing=math.radians(sc.swing_deg),
        elevation=sc.elevation_on(sim.model),
        telescope=sc.telescope,
        rope=sc.rope,
        payload=sc.payload,
        grounds=grounds,
        drive=sc.drive,
    )
    return sim


def run_case1(variant: str, sc: GroundFailureCase | None = None) -> Run:
    """Case 1, variant "A" (no action) or "B" (drop the load past ``drop_tilt_deg``)."""
    sc = sc or GroundFailureCase()
    sim = start_case1(sc)
    run = _new_run(1, variant, sim)
    u = (0.0, 0.0, 0.0, 0.0)  # valves in neutral throughout: the drive holds the pose hydraulically
    if sc.drive == "hydraulic":
        sim.command_valves(u)
    run.record(sim, u)
    lim = math.radians(sc.drop_tilt_deg)
    step = sim.dt if sc.record_dt is None else sc.record_dt
    while sim.t < sc.duration - 1e-9:
        run.status = sim.advance(step)
        if run.status != 0:
            break
        if variant == "B" and "drop" not in run.events and sim.tilt > lim:
            sim.drop_load()
            run.events["drop"] = sim.t
        run.record(sim, u)
    run.events["failure"] = sc.failure_time
    return run.finish()


def _lever(t: float, volts: float, ramp: float, dead_band: float = 1.0) -> float:
    """An operator's lever opened linearly over ``ramp`` s, starting at the valve's dead-band
    edge (10 % of the stroke, 1 V) so the whole ramp moves the spool through its open range."""
    if ramp <= 0.0 or abs(volts) <= dead_band:
        return volts
    f = min(1.0, t / ramp)
    return math.copysign(dead_band + (abs(volts) - dead_band) * f, volts)


def run_case2(variant: str, sc: BoomLoweringCase | None = None) -> Run:
    """Case 2, variant "A" (raise the boom as it starts to tip) or "B" (stop the boom)."""
    sc = sc or BoomLoweringCase()
    sim = _simulator()
    sim.reset(
        swing=math.radians(sc.swing_deg),
        elevation=math.radians(sc.start_elevation_deg),
        telescope=sc.telescope,
        rope=sc.rope,
        payload=sc.payload,
        drive="hydraulic",
    )
    run = _new_run(2, variant, sim)
    ramp = sc.ramp_on(sim.model)
    u = [0.0, 0.0, 0.0, 0.0]
    run.record(sim, u)
    t_react = None
    while sim.t < sc.max_duration - 1e-9:
        if t_react is None:
            u[1] = _lever(sim.t, -sc.lower_volts, ramp)
        else:
            u[1] = sc.raise_volts if variant == "A" else 0.0
        sim.command_valves(u)
        run.status = sim.advance(RECORD_DT)
        if run.status != 0:
            break
        if t_react is None and sim.stability().margin <= 0.0:
            t_react = sim.t
            run.events["tip_start"] = sim.t
            run.events["tip_start_elevation"] = sim.joints[1] - math.pi / 2
        run.record(sim, u)
        if t_react is not None and sim.t >= t_react + sc.after:
            break
    return run.finish()


def run_case3(variant: str, sc: SlewCase | None = None, volts: float | None = None) -> Run:
    """Case 3 at ``variant`` deg/s ("27" or "18"); ``volts`` overrides the calibrated lever."""
    sc = sc or SlewCase()
    speed = float(variant)
    u_max = sc.direction * (volts if volts is not None else sc.volts_for(speed))
    sim = _simulator()
    sim.reset(
        swing=math.radians(sc.start_swing_deg),
        elevation=math.radians(sc.elevation_deg),
        telescope=sc.telescope,
        rope=sc.rope,
        payload=sc.payload,
        drive="hydraulic",
    )
    run = _new_run(3, variant, sim)
    u = [0.0, 0.0, 0.0, 0.0]
    run.record(sim, u)
    q0 = sim.joints[0]
    # start closing the lever where a linear ramp-down at the target speed ends the turn
    brake_at = math.radians(sc.turn_deg - 0.5 * speed * sc.lever_ramp)
    phase, t_phase = "open", 0.0
    while True:
        turned = abs(sim.joints[0] - q0)
        if phase == "open":
            u[0] = u_max * min(1.0, sim.t / sc.lever_ramp)
            if turned >= brake_at:
                phase, t_phase = "close", sim.t
                run.events["lever_close"] = sim.t
        elif phase == "close":
            u[0] = u_max * max(0.0, 1.0 - (sim.t - t_phase) / sc.lever_ramp)
            if u[0] == 0.0:
                phase, t_phase = "hold", sim.t
        else:
            u[0] = 0.0
            if sim.t >= t_phase + sc.after:
                break
        sim.command_valves(u)
        run.status = sim.advance(RECORD_DT)
        if run.status != 0 or sim.t > 120.0:
            break
        run.record(sim, u)
        if sim.tilt > math.radians(OVERTURNED_TILT_DEG) + 0.5:  # overturned: nothing more to see
            break
    run.events["lever_open_end"] = sc.lever_ramp
    return run.finish()


def run_case4(variant: str, sc: WheelFrictionCase | None = None) -> Run:
    """Case 4 with wheel friction ``variant`` ("high", "medium", "low")."""
    from crane_env.physics import reference

    sc = sc or WheelFrictionCase()
    if variant not in FRICTIONS:
        raise ValueError(f"case 4 variant must be one of {tuple(FRICTIONS)}, got {variant!r}")
    mu_s, mu_c = FRICTIONS[variant]
    sim = _simulator(reference().with_friction(mu_s, mu_c, which="wheels"))
    sim.reset(
        swing=math.radians(sc.start_swing_deg),
        elevation=math.radians(sc.elevation_deg),
        telescope=sc.telescope,
        rope=sc.rope,
        payload=sc.payload,
        mode="wheels",
        drive="hydraulic",
    )
    run = _new_run(4, variant, sim)
    u = [0.0, 0.0, 0.0, 0.0]
    run.record(sim, u)
    q0 = sim.joints[0]
    t_stop = None
    while sim.t < sc.max_duration - 1e-9:
        if t_stop is None:
            u[0] = sc.volts
            if abs(sim.joints[0] - q0) >= math.radians(sc.turn_deg):
                t_stop = sim.t
                run.events["stop"] = sim.t
                u[0] = 0.0
        sim.command_valves(u)
        run.status = sim.advance(RECORD_DT)
        if run.status != 0:
            break
        run.record(sim, u)
        if t_stop is not None and sim.t >= t_stop + sc.after:
            break
        if sim.tilt > math.radians(OVERTURNED_TILT_DEG) + 0.5:
            break
    return run.finish()


RUNNERS = {1: run_case1, 2: run_case2, 3: run_case3, 4: run_case4}


def run_case(n: int, variant: str, scenario=None) -> Run:
    """Simulate variant ``variant`` of case ``n`` (1-4) with ``scenario`` (default: the
    calibrated dataclass of that case). Returns a :class:`Run` of numpy time histories."""
    if n not in RUNNERS:
        raise ValueError(f"case must be one of {sorted(RUNNERS)}, got {n!r}")
    if variant not in VARIANTS[n]:
        raise ValueError(f"case {n} variant must be one of {VARIANTS[n]}, got {variant!r}")
    return RUNNERS[n](variant, scenario)


def run_all(n: int, scenario=None) -> dict[str, Run]:
    """Every variant of case ``n``."""
    return {v: run_case(n, v, scenario) for v in VARIANTS[n]}


# the paper's bands, the outcomes, the comparison table, the calibration: moved to .outcome_tables (which
# imports this module's names, so it comes last), re-exported here
from crane_env.cases.outcome_tables import (  # noqa: E402
    PAPER,  # noqa: F401
    PaperFigure,  # noqa: F401
    Row,  # noqa: F401
    _band_row,  # noqa: F401
    _deg,  # noqa: F401
    _fmt,  # noqa: F401
    calibrate_swing_volts,  # noqa: F401
    comparison,  # noqa: F401
    mean_swing_speed,  # noqa: F401
    outcomes,  # noqa: F401
)
