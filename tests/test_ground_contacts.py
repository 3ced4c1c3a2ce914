"""Things that touch the ground (issue 13, item 4).

1. The hull: the carrier's and the superstructure's outer corners and points along the boom
   and the telescope are ground contacts (``CraneModel.hull``), for overturns: an overturned
   crane lies on them instead of passing through the ground; in normal operation they carry
   nothing and are skipped before any work. The env ends an episode as an overturn when any
   of them (or the boom head) touches the ground.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401 - registers the environments
from crane_env.physics import Simulator, reference
from crane_env.physics import state as L
from crane_env.physics.contacts import FAR_GAP, hull_lowest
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
