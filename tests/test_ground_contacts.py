"""Things that touch the ground and starts that must not fail (issue 13, item 4).

1. The hull: the carrier's and the superstructure's outer corners and points along the boom
   and the telescope are ground contacts (``CraneModel.hull``), for overturns: an overturned
   crane lies on them instead of passing through the ground; in normal operation they carry
   nothing and are skipped before any work. The env ends an episode as an overturn when any
   of them (or the boom head) touches the ground.
2. A start whose hook would hang below the ground (the rope longer than the hook's height) is
   a start with the load standing on the ground: ``reset`` settles, the load contact carries
   hook and payload, nothing moves; hoisting lifts the load off.
3. The contact-event substeps are lengths (``integrator.EVENT_SUBSTEP_LENGTH``,
   ``EVENT_TAIL_TIME``), so an event is resolved alike at 1/600 and 1/1200 s.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401 - registers the environments
from crane_env.physics import Gravity, Simulator, reference
from crane_env.physics import state as L
from crane_env.physics.contacts import FAR_GAP, hull_lowest
from crane_env.physics.integrator import (
    EVENT_SUBSTEP_LENGTH,
    EVENT_TAIL_TIME,
    HYD_EVENT_SUBSTEP_LENGTH,
    event_substeps,
)
from crane_env.physics.measures import M_HULL_GROUND_FORCE
from crane_env.physics.model import Box, Hull

DEG = math.pi / 180.0
G = 9.81


def _hull(sim: Simulator) -> np.ndarray:
    return sim.contact_points[L.IC_HULL :]


# --------------------------------------------------------------------------- 1. the hull
def test_hull_points_sit_on_their_bodies():
    """The carrier's corners are the model's box in frame 6, the superstructure's turn with the
    swing, the boom's points stay with q9 while the telescope's move with it."""
    m = reference()
    sim = Simulator(m)
    sim.reset(swing=0.0, elevation=30 * DEG, telescope=10.0, rope=3.0, settle=False)
    assert sim.contact_points.shape == (L.NC, 3) == (31, 3)
    R0, p0 = sim.base_rotation, sim.base_position
    car = np.array(m.hull.carrier.corners())
    np.testing.assert_allclose(_hull(sim)[:8], p0 + car @ R0.T, atol=1e-12)
    # superstructure: frame 7 has x7 = x6 at q7 = 0, y7 = -z6, z7 = y6, origin at the boom foot
    cab = np.array(m.hull.cabin.corners())
    foot = np.array([-1.51, 0.0, 0.85])
    in6 = foot + np.c_[cab[:, 0], cab[:, 2], -cab[:, 1]]
    np.testing.assert_allclose(_hull(sim)[8:16], p0 + in6 @ R0.T, atol=1e-9)
    # boom and telescope: on the boom's axis, from the foot and back from the tip
    tip = sim.boom_tip
    foot_w = p0 + R0 @ foot
    axis = (tip - foot_w) / np.linalg.norm(tip - foot_w)
    np.testing.assert_allclose(_hull(sim)[16:19], foot_w + np.outer(m.hull.boom, axis), atol=1e-9)
    np.testing.assert_allclose(_hull(sim)[19:21], tip + np.outer(m.hull.telescope, axis), atol=1e-9)
    boom_before, tele_before = _hull(sim)[16:19].copy(), _hull(sim)[19:21].copy()
    sim.reset(swing=0.0, elevation=30 * DEG, telescope=15.0, rope=3.0, settle=False)
    np.testing.assert_allclose(_hull(sim)[16:19], boom_before, atol=1e-9)
    np.testing.assert_allclose(_hull(sim)[19:21] - tele_before, np.outer([5.0, 5.0], axis), atol=1e-9)


def test_hull_geometry_is_validated():
    m = reference()
    with pytest.raises(ValueError, match="above the supports"):
        m.replace(hull=Hull(carrier=Box((-4.6, -1.25, -2.0), (4.4, 1.25, 0.0))))
    with pytest.raises(ValueError, match="ahead of the boom foot"):
        m.replace(hull=Hull(telescope=(-3.0, -9.6)))
    with pytest.raises(ValueError, match="3 entries"):
        Hull(boom=(3.0, 6.0))
    with pytest.raises(ValueError, match="below"):
        Box((0.0, 0.0, 0.0), (1.0, 1.0, 0.0))


@pytest.mark.parametrize("swing_deg", [0.0, 90.0, 180.0, -135.0])
def test_group_bound_is_the_lowest_point(swing_deg):
    """The early exit's bound (``contacts.hull_lowest``) is the lowest point of each group: exact
    for the boxes (their corners) and the boom's points (the segment's ends), tilted or not."""
    sim = Simulator()
    sim.reset(swing=swing_deg * DEG, elevation=10 * DEG, telescope=19.0, rope=2.0, settle=False)
    x = sim.get_state()
    q = x[L.Q_QUAT]
    tilt = np.array([math.cos(0.2), math.sin(0.2) * 0.6, math.sin(0.2) * 0.8, 0.0])  # 23 deg
    w, v = tilt[0], tilt[1:]
    x[L.Q_QUAT] = [w * q[0] - v @ q[1:], *(w * q[1:] + q[0] * v + np.cross(v, q[1:]))]
    sim.set_state(x)
    pts = _hull(sim)
    for g in range(L.NHG):
        a = L.HULL_FIRST[g] - L.IC_HULL
        b = L.HULL_FIRST[g + 1] - L.IC_HULL if g + 1 < L.NHG else L.NHULL
        assert hull_lowest(sim.params, sim.work, g) == pytest.approx(pts[a:b, 2].min(), abs=1e-9)


POSES = [
    dict(swing=0.0, elevation=0.0, telescope=12.0, rope=1.0, payload=500.0),  # boom low over the rear
    dict(swing=math.pi / 2, elevation=78 * DEG, telescope=9.5, rope=5.0, payload=0.0),
    dict(swing=-135 * DEG, elevation=45 * DEG, telescope=12.0, rope=3.0, payload=3000.0),
    dict(swing=math.pi, elevation=20 * DEG, telescope=19.0, rope=2.0, payload=1000.0, mode="wheels"),
]


@pytest.mark.parametrize("pose", POSES)
def test_hull_carries_nothing_in_normal_operation(pose):
    """Settled poses across the documented ranges, on outriggers and on wheels: every hull point
    is more than FAR_GAP above the ground (so contact_forces skips each group before any work)
    and carries nothing, standing still for 1 s."""
    sim = Simulator()
    sim.reset(**pose)
    assert sim.settled
    for g in range(L.NHG):
        assert hull_lowest(sim.params, sim.work, g) > FAR_GAP
    assert sim.advance(1.0) == 0
    assert sim.hull_ground_force == 0.0 and sim.measures[M_HULL_GROUND_FORCE] == 0.0
    assert _hull(sim)[:, 2].min() > 0.5


def test_overturn_lies_on_the_hull_instead_of_passing_through_the_ground():
    """On wheels, boom at 78 deg over the front-left (-135 deg), 6 t: beyond the tipping limit,
    the crane rolls over its left side. Before the hull the superstructure's corners went 1.25 m
    into the ground and the carrier's 5 cm; now no hull point sinks more than 0.1 m (the static
    sink of a corner is a few cm), the crane comes to rest on its hull and the boom head, and
    the summed hull force is measured."""
    sim = Simulator()
    sim.reset(swing=-135 * DEG, elevation=78 * DEG, telescope=19.0, rope=1.0, payload=6000.0, mode="wheels",
              drive="hydraulic")  # fmt: skip
    assert not sim.settled
    lowest = 0.0
    for _ in range(80):
        assert sim.advance(0.1) == 0
        lowest = min(lowest, _hull(sim)[:, 2].min())
    assert np.all(np.isfinite(sim.get_state()[: L.ITF]))
    assert sim.tilt > 60 * DEG, f"it should have rolled over: tilt {sim.tilt / DEG:.1f} deg"
    assert lowest > -0.1, f"a hull point went {-lowest:.3f} m into the ground"
    assert sim.base_position[2] > 1.0
    fh = sim.hull_ground_force
    assert fh > 1e4  # the hull carries part of the machine
    assert sim.measures[M_HULL_GROUND_FORCE] == pytest.approx(fh)
    assert np.max(np.abs(sim.x[L.V])) < 0.05, "at rest"


def test_env_ends_as_an_overturn_when_the_hull_touches_the_ground():
    """A crane resting on its carrier's corners (supports retracted, the base lowered until the
    bottom corners press 2 cm into the ground) is overturned at any tilt: the first step ends the
    episode with ``overturned`` and ``boom_on_ground`` (the boom head, the boom's length, the
    superstructure or the carrier on the ground)."""
    env = gym.make("CraneRecover-v0")
    env.reset(seed=0)
    sim = env.unwrapped.sim
    s = sim.get_state()
    cfg = s[L.NX + L.ND : L.NX + L.ND + L.NC]
    cfg[: L.NS] = 0.0  # no supports: it can stand only on its hull
    s[2] = -reference().hull.carrier.lo[2] - 0.02
    s[L.IV : L.IV + L.NV] = 0.0
    sim.set_state(s)
    assert sim.hull_ground_force > 0 and sim.tip_ground_force == 0 and sim.tilt < 1 * DEG
    _, _, term, trunc, info = env.step(np.zeros(5, np.float32))
    assert term and not trunc and info["overturned"] and info["boom_on_ground"]
    assert info["tilt_deg"] < 25.0


# --------------------------------------------------------------------------- 2. load on the ground
def _tip_height(m, **pose) -> float:
    return float(m.boom_tip_position(pose["swing"], pose["elevation"], pose["telescope"])[2])


START = dict(swing=math.pi, elevation=20 * DEG, telescope=12.0, payload=2000.0)


@pytest.mark.parametrize("drive", ["hydraulic", "ideal"])
def test_start_with_the_hook_below_the_ground_rests_the_load_on_it(drive):
    """Rope 1 m longer than the hook height (a pose inside the documented ranges): the start
    settles with the load on the ground (its contact carries hook + payload, the rope slack),
    and 5 s with the valves neutral (the drive holding) stay calm."""
    m = reference()
    rope = _tip_height(m, **START) + 1.0
    sim = Simulator(m)
    sim.reset(**START, rope=rope, drive=drive)
    weight = (m.geometry.hook_mass + START["payload"]) * G
    assert sim.settled
    assert sim.load_ground_force == pytest.approx(weight, rel=1e-3)
    assert sim.rope_tension == 0.0 and sim.joints[6] < rope - 0.9
    assert -0.05 < sim.hook_position[2] < 0.0  # standing on the ground at its sink
    e0 = sim.energy()
    tilt = 0.0
    for _ in range(50):
        assert sim.advance(0.1) == 0
        tilt = max(tilt, sim.tilt)
        assert abs(sim.energy() - e0) < 50.0, f"energy moved by {sim.energy() - e0:.1f} J"
    assert tilt < 1 * DEG and sim.tilt < 0.05 * DEG
    assert sim.load_ground_force == pytest.approx(weight, rel=1e-3)
    assert np.max(np.abs(sim.x[L.V])) < 1e-4


def test_hoisting_lifts_the_load_off_the_ground():
    """From the start above, the winch (full lever, about 0.65 m/s) takes the slack in (about
    1 m) and lifts the load: the ground lets go, the rope carries hook and payload while it
    hoists steadily, and the load stays up after the stop (ringing on the drum's oil columns)."""
    m = reference()
    sim = Simulator(m)
    sim.reset(**START, rope=_tip_height(m, **START) + 1.0, drive="hydraulic")
    sim.command_valves([0.0, 0.0, 0.0, 10.0])  # winch in
    lifted, tension = None, []
    for k in range(80):
        assert sim.advance(0.1) == 0
        if lifted is None and sim.load_ground_force == 0.0:
            lifted = 0.1 * (k + 1)
        if k >= 60:
            tension.append(sim.rope_tension)
    assert lifted is not None and 0.5 < lifted < 4.0, f"lifted at {lifted} s"
    weight = (m.geometry.hook_mass + START["payload"]) * G
    assert np.mean(tension) == pytest.approx(weight, rel=0.03)
    assert sim.hook_position[2] > 3.0 and sim.tilt < 1 * DEG
    sim.command_valves([0.0, 0.0, 0.0, 0.0])
    for _ in range(20):
        assert sim.advance(0.1) == 0
        assert sim.load_ground_force == 0.0 and sim.hook_position[2] > 3.0


def test_ideal_winch_takes_in_the_slack_then_lifts():
    m = reference()
    sim = Simulator(m)
    rope = _tip_height(m, **START) + 1.0
    sim.reset(**START, rope=rope)
    q13 = sim.joints[6]
    sim.command_ideal(rates=(0.0, 0.0, 0.0, -0.5))  # hoist at 0.5 m/s
    assert sim.advance(0.5 * (rope - q13) / 0.5) == 0
    assert sim.load_ground_force > 0.9 * (m.geometry.hook_mass + START["payload"]) * G  # slack still
    assert sim.advance(3.0) == 0
    assert sim.load_ground_force == 0.0 and sim.hook_position[2] > 0.5


@pytest.mark.parametrize(
    "pose",
    [
        dict(swing=math.pi, elevation=60 * DEG, telescope=19.0, payload=6000.0, depth=9.0),  # raised before
        dict(swing=-135 * DEG, elevation=40 * DEG, telescope=15.0, payload=0.0, depth=5.0),
        dict(swing=0.0, elevation=0.0, telescope=9.5, payload=1000.0, depth=1.0, mode="wheels"),
    ],
)
def test_deep_and_wheel_starts_settle(pose):
    """A hook 9 m under the ground made ``settle`` raise "the crane touches no support"; deep
    hooks and wheel mode now settle the same way."""
    pose = dict(pose)
    depth = pose.pop("depth")
    m = reference()
    rope = min(_tip_height(m, **pose) + depth, m.geometry.rope_range[1])
    if pose.get("mode") == "wheels":
        rope += m.wheel_gap
    sim = Simulator(m)
    sim.reset(**pose, rope=rope, drive="hydraulic")
    assert sim.settled
    assert sim.load_ground_force == pytest.approx((m.geometry.hook_mass + pose["payload"]) * G, rel=1e-3)
    tilt0 = sim.tilt  # on wheels the settled carrier leans on its tyres
    assert sim.advance(2.0) == 0 and abs(sim.tilt - tilt0) < 0.01 * DEG and np.max(np.abs(sim.x[L.V])) < 1e-3


def test_a_rope_that_just_reaches_the_ground_shares_the_load():
    """A rope that reaches the ground by less than the load's static sink (13.7 mm here; 7 mm
    from the unsettled tip, the settled base lowers the tip by a few more): the contact carries
    part, the rope the rest (q13 stays the rope's length); settled and still."""
    m = reference()
    weight = (m.geometry.hook_mass + START["payload"]) * G
    sink = weight / m.load_contact.k
    rope = _tip_height(m, **START) + 0.5 * sink
    sim = Simulator(m)
    sim.reset(**START, rope=rope, drive="hydraulic")
    assert sim.settled and sim.joints[6] == rope
    assert 0.0 < sim.load_ground_force < weight and sim.rope_tension > 0.0
    assert sim.load_ground_force + sim.rope_tension == pytest.approx(weight, rel=0.02)
    assert sim.advance(2.0) == 0 and np.max(np.abs(sim.x[L.V])) < 1e-3


def test_load_resting_on_a_slope_is_held_by_its_own_friction():
    """On a 2 degree site slope the resting load's bristles start deflected to hold its share of
    the slope (the hook stays where it stands)."""
    m = reference().replace(gravity=Gravity(slope=2 * DEG, downhill=0.3))
    sim = Simulator(m)
    sim.reset(**START, rope=_tip_height(m, **START) + 1.0, drive="hydraulic")
    assert sim.settled
    h0 = sim.hook_position
    z = sim.x[L.Z].reshape(L.NC, 2)[L.IC_LOAD]
    assert np.all(np.abs(z) > 0)
    assert sim.advance(3.0) == 0
    assert np.linalg.norm(sim.hook_position - h0) < 1e-3 and sim.tilt < 2.1 * DEG


# --------------------------------------------------------------------------- 3. event substeps
def test_event_substeps_are_lengths():
    assert [event_substeps(dt, EVENT_SUBSTEP_LENGTH) for dt in (1 / 600, 1 / 1200, 0.005, 1e-4)] == [16, 8, 48, 1]
    assert [event_substeps(dt, HYD_EVENT_SUBSTEP_LENGTH) for dt in (1 / 600, 1 / 1200, 0.005)] == [4, 2, 12]
    assert EVENT_TAIL_TIME == pytest.approx(2 / 600)


def _landing(dt: float, drop: float) -> Simulator:
    """Boom over the front with 1.5 t, released 3 cm above its outriggers' touchdown."""
    sim = Simulator(dt=dt)
    sim.reset(swing=math.pi, elevation=40 * DEG, telescope=14.0, rope=5.0, payload=1500.0, settle=False)
    x = sim.get_state()
    x[2] += drop
    sim.set_state(x)
    return sim


def _record(sim: Simulator, duration: float) -> tuple[np.ndarray, np.ndarray]:
    n = int(round(duration * 600))
    tilt, force = np.empty(n), np.empty((n, L.NS))
    for i in range(n):
        assert sim.advance(1 / 600) == 0
        tilt[i], force[i] = sim.tilt, sim.support_forces
    return tilt, force


DROPS = np.linspace(0.030, 0.031, 9)  # m: touchdowns spread over a 1/600 s step


def test_touchdowns_are_resolved_alike_at_1_600_and_1_1200_s():
    """Nine touchdowns (drops of 30-31 mm, whose touchdowns fall at different places within a
    step): the event step and its tail are split into substeps of the same length at both steps
    (1/9600 s: 16 a step at 1/600 s, 8 at 1/1200 s) over the same tail, so the substep grids
    coincide. The peak support force, sampled on the common 1/600 s grid, then agrees to 1e-3
    in at least six of the nine (measured: 7, the other two 2 %; with the old counts, 8
    substeps a step at either dt: none, 1-5 %) and within 5 % in every one, and the tilt
    histories agree within 0.01 deg (measured 0.007 deg at worst; old counts 0.0125). Not
    better: the trajectories before the touchdown differ at O(dt^2), which can move it into
    another substep, and the closing contact's damper acts from its substep's start (an
    impulse error up to c v h)."""
    close, dtilt = 0, 0.0
    for drop in DROPS:
        ta, fa = _record(_landing(1 / 600, drop), 0.3)
        tb, fb = _record(_landing(1 / 1200, drop), 0.3)
        dpeak = abs(fa.max() - fb.max()) / fa.max()
        assert dpeak < 0.05, (drop, dpeak)
        close += dpeak < 1e-3
        dtilt = max(dtilt, np.abs(ta - tb).max())
    assert close >= 6, f"{close} of {DROPS.size} peaks agree to 1e-3"
    assert dtilt < 0.01 * DEG, dtilt / DEG


@pytest.mark.parametrize("name", ["tip_ground_failure", "rocking"])
def test_tip_over_and_rocking_agree_at_1_600_and_1_1200_s(name):
    """The ground under a fails under 3 t at -135 deg (pads lift and land), or the boom swings
    through the weak diagonal (outrigger d lifts and sets down): the tilt at 1/600 and 1/1200 s
    agree within 2.5e-3 deg (tip-over) and 5e-7 deg (rocking; 5.3e-7 before, 2.8e-7 now), and
    the tip-over passes 10 deg at the same 1/600 s sample. The tip-over's figures changed with
    the wheel geometry of the sheet's second revision (3 cm clearance, 1.4 m half-track: the
    front-left wheel catches the tipping crane sooner, one more contact event): 1.73e-3 deg,
    the 727th sample (with 5 cm and 1.25 m: 8.7e-4 deg, the 676th; 1e-3 was the bound then)."""
    from crane_env.physics import Ground

    def start(dt):
        sim = Simulator(dt=dt)
        pose = dict(elevation=40 * DEG, telescope=14.0, rope=5.0)
        if name == "rocking":
            sim.reset(swing=-170 * DEG, payload=1200.0, **pose)
            x = sim.get_state()
            x[L.V_JOINTS.start] = 0.2
            sim.set_state(x)
            sim.command_ideal(rates=(0.2, 0.0, 0.0, 0.0))
            return sim, 5.5
        g = [Ground()] * 8
        g[0] = Ground.failing(at=0.2)
        sim.reset(swing=-135 * DEG, payload=3000.0, grounds=tuple(g), **pose)
        return sim, 2.0

    (a, dur), (b, _) = start(1 / 600), start(1 / 1200)
    ta, fa = _record(a, dur)
    tb, _ = _record(b, dur)
    if name == "rocking":  # the scenario is what it claims: d lifts off and sets down again
        lifted = fa[:, 3] == 0.0
        assert fa[0, 3] > 0.0 and fa[-1, 3] > 0.0 and lifted.sum() / 600 > 1.0, lifted.sum() / 600  # 2.6 s
        assert np.all(fa[:, :3] > 0.0)
    tol = 2.5e-3 if name == "tip_ground_failure" else 5e-7
    assert np.abs(ta - tb).max() < tol * DEG, np.abs(ta - tb).max() / DEG
    if name == "tip_ground_failure":
        assert np.argmax(ta > 10 * DEG) == np.argmax(tb > 10 * DEG) > 0
