"""The load chart (crane_env/physics/load_chart.py) and the load-chart limiter
(agents.scripted.LoadChartLimiter)."""

import math
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
from numba.core.registry import CPUDispatcher

import crane_env  # noqa: F401 - registers the envs
from agents import LoadChartLimiter, LoadMomentLimiter, make_policy
from crane_env.physics import Simulator, reference
from crane_env.physics.load_chart import (
    COARSE_GRID,
    DEFAULT_GRID,
    MODES,
    REFERENCE_FILE,
    LoadChart,
    chart_limit,
    chart_limits,
    model_key,
)

#: the measured off-grid error of the shipped chart (python -m crane_env.physics.load_chart
#: --check 1000: medians 0.64 % and 0.48 %, at most 3.4 % and 4.5 %), with room for another
#: draw: |chart - direct| / direct where the direct limit is 300 kg or more (and under cap / 3)
MEDIAN_ERROR = 0.01
MAX_ERROR = 0.06


@pytest.fixture(scope="module")
def chart():
    return LoadChart.for_model(reference())


@pytest.fixture(scope="module")
def sim():
    return Simulator(reference())


def test_the_shipped_chart_is_the_reference_cranes(chart):
    """The package data holds the reference crane's chart under the key of the model and grid
    (a changed model would not load it), and its nodes are today's direct limits (a change of
    the statics behind it would show here)."""
    assert REFERENCE_FILE.is_file()
    assert LoadChart.load(REFERENCE_FILE).key == chart.key == model_key(reference(), DEFAULT_GRID)
    sim = Simulator(reference())
    rng = np.random.default_rng(3)
    for mode in MODES:
        sw, el, te = chart.nodes(mode)
        for _ in range(6):
            i, j, k = rng.integers(sw.size), rng.integers(el.size), rng.integers(te.size)
            direct = min(sim.static_payload_limit(sw[i], el[j], te[k], 5.0, mode=mode), chart.cap)
            assert chart.table[mode][i, j, k] == pytest.approx(direct, rel=1e-12, abs=1e-9)
            assert chart.limit(sw[i], el[j], te[k], mode) == pytest.approx(direct, rel=1e-9, abs=1e-6)


def test_the_chart_matches_direct_limits_off_the_grid(chart, sim):
    rng = np.random.default_rng(7)
    n = 120
    el, te = rng.uniform(*chart.elevation_range, n), rng.uniform(*chart.telescope_range, n)
    poses = np.column_stack([rng.uniform(-math.pi, math.pi, n), el, te])
    for mode in MODES:
        direct = np.minimum([sim.static_payload_limit(*p, 5.0, mode=mode) for p in poses], chart.cap)
        got, _ = chart.limits(poses[:, 0], poses[:, 1], poses[:, 2], mode)
        sel = (direct >= 300.0) & (direct < chart.cap / 3)
        rel = np.abs(got[sel] - direct[sel]) / direct[sel]
        assert sel.sum() > n / 3
        assert np.median(rel) < MEDIAN_ERROR, mode
        assert rel.max() < MAX_ERROR, mode


def test_the_rope_does_not_enter_the_static_limit(sim):
    for mode in MODES:
        lims = {sim.static_payload_limit(0.4, 0.6, 13.0, r, mode=mode) for r in (1.0, 5.0, 15.0)}
        assert len(lims) == 1


def test_symmetry_periodicity_and_clamping(chart, sim):
    """The reference crane is mirror-symmetric about the carrier's axis (swing 0 and pi): so is
    its chart, exactly, at off-grid swings; the chart is periodic in swing and clamped at the
    elevation and telescope ranges."""
    for mode in MODES:
        sw = chart.swing[mode]
        assert np.allclose(np.sort(np.mod(-sw + math.pi, 2 * math.pi) - math.pi), sw, atol=1e-12)
        for s, e, t in [(0.37, 0.51, 12.3), (2.2, 0.9, 16.7), (1.0, 0.2, 10.1)]:
            assert sim.static_payload_limit(s, e, t, mode=mode) == sim.static_payload_limit(-s, e, t, mode=mode)
            a, da = chart.limit_and_slope(s, e, t, mode)
            b, db = chart.limit_and_slope(-s, e, t, mode)
            assert a == pytest.approx(b, rel=1e-12) and da == pytest.approx(-db, rel=1e-9, abs=1e-9)
            assert chart.limit(s + 2 * math.pi, e, t, mode) == pytest.approx(a, rel=1e-12)
            assert chart.limit(s - 4 * math.pi, e, t, mode) == pytest.approx(a, rel=1e-12)
        lo, hi = chart.elevation_range
        assert chart.limit(0.4, lo - 0.3, 12.0, mode) == chart.limit(0.4, lo, 12.0, mode)
        assert chart.limit(0.4, 0.5, 30.0, mode) == chart.limit(0.4, 0.5, chart.telescope_range[1], mode)
    # not symmetric about swing 0: the rear and the front differ (a check that can fail)
    assert chart.limit(0.3, 0.5, 12.0) != pytest.approx(chart.limit(math.pi - 0.3, 0.5, 12.0), rel=0.05)


def test_an_asymmetric_crane_gets_an_asymmetric_chart():
    """Shift one outrigger pad sideways: the coarse chart loses the mirror symmetry (the check
    above is one that fails where the model is not symmetric), and gets its own key."""
    ref = reference()
    sups = list(ref.supports)
    p = sups[0].position
    sups[0] = replace(sups[0], position=(p[0], p[1] + 0.5, p[2]))
    crane = ref.replace(supports=tuple(sups))
    assert model_key(crane, COARSE_GRID) != model_key(ref, COARSE_GRID)
    c = LoadChart.for_model(crane, COARSE_GRID)
    assert LoadChart.for_model(crane, COARSE_GRID) is c  # memoized
    s = np.linspace(0.1, 3.0, 30)
    a, _ = c.limits(s, 0.5, 12.0)
    b, _ = c.limits(-s, 0.5, 12.0)
    assert np.max(np.abs(a - b) / b) > 0.03


def test_the_lookup_is_compiled_and_round_trips(chart, tmp_path):
    assert isinstance(chart_limit, CPUDispatcher) and isinstance(chart_limits, CPUDispatcher)
    chart.limit(0.1, 0.5, 12.0)
    assert chart_limit.signatures
    chart.save(tmp_path / "c.npz")
    back = LoadChart.load(tmp_path / "c.npz")
    assert back.key == chart.key and back.shape == chart.shape
    assert back.limit(1.234, 0.77, 13.3, "wheels") == chart.limit(1.234, 0.77, 13.3, "wheels")
    with pytest.raises(ValueError, match="finite"):  # a NaN limit would read as "do not block"
        chart.limit(math.nan, 0.5, 12.0)


# --------------------------------------------------------------------------- the limiter
@pytest.fixture(scope="module")
def lift():
    env = gym.make("CraneLift-v0")
    yield env
    env.close()


class _Fixed:
    """An operator that always asks for the same levers."""

    n_actions = 4

    def __init__(self, a):
        self.a = np.asarray(a, np.float32)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        n = np.atleast_2d(obs).shape[0]
        a = np.tile(self.a, (n, 1))
        return (a[0] if np.ndim(obs) == 1 else a), state


def _obs(env, swing, elevation, telescope, payload, **extra):
    u = env.unwrapped
    o = np.zeros(u.observation_space.shape, np.float32)
    vals = dict(swing_sin=math.sin(swing), swing_cos=math.cos(swing), boom_elevation=elevation)
    vals.update(telescope=telescope, payload=payload, rope_length=5.0, stability_margin=2.5)
    vals.update(extra)
    for name, v in vals.items():
        i = u.observation_structure[name]
        o[i] = v / u._obs_scale[i]
    return o


def test_the_limiter_blocks_what_raises_the_share(lift, chart):
    swing, el, tel = 0.6, 0.5, 12.0
    lim, dlim = chart.limit_and_slope(swing, el, tel)
    assert dlim > 0  # slewing to larger swing raises the capacity here
    over = _obs(lift, swing, el, tel, 0.95 * lim)
    under = _obs(lift, swing, el, tel, 0.8 * lim)
    down = LoadChartLimiter(_Fixed([1.0, -1.0, 1.0, 1.0]), lift)  # slew +, boom down, out, hoist
    up = LoadChartLimiter(_Fixed([-1.0, 1.0, -1.0, -1.0]), lift)  # slew -, boom up, in, lower
    assert down.used_share(over)[0] == pytest.approx(0.95, rel=1e-5)
    a, _ = down.predict(over)
    # slewing toward more capacity passes; boom down, telescope out and hoisting are blocked
    assert list(a) == [1.0, 0.0, 0.0, 0.0] and down.blocked == [True]
    a, _ = up.predict(over)
    # boom up, telescope in and lowering pass; slewing toward less capacity is blocked
    assert list(a) == [0.0, 1.0, -1.0, -1.0]
    for op in (down, up):
        a, _ = op.predict(under)
        assert np.array_equal(a, op.operator.a) and op.blocked == [False]
    # the set share: 0.8 blocks at 0.85
    strict = LoadChartLimiter(_Fixed([0.0, -1.0, 0.0, 0.0]), lift, share=0.8)
    assert strict.predict(_obs(lift, swing, el, tel, 0.85 * lim))[0][1] == 0.0
    # batches
    a, _ = down.predict(np.stack([over, under]))
    assert a.shape == (2, 4) and a[0, 1] == 0.0 and a[1, 1] == -1.0


def test_the_limiter_does_not_block_during_sway(lift, chart):
    """A sway dip of the dynamic margin (0.2 m: the v0 limiter reads 93 % of the tipping moment
    in use) with the static share at 70 %: the chart limiter lets boom down through, the v0
    limiter blocks it."""
    swing, el, tel = 2.0, 0.6, 13.0
    lim = chart.limit(swing, el, tel)
    o = _obs(lift, swing, el, tel, 0.7 * lim, stability_margin=0.2, sway_in_plane=0.1, sway_in_plane_rate=0.3)
    chart_lim = LoadChartLimiter(_Fixed([0.0, -1.0, 0.0, 0.0]), lift)
    v0 = LoadMomentLimiter(_Fixed([0.0, -1.0, 0.0, 0.0]), lift)
    assert v0.used_share(o)[0] > v0.share
    assert v0.predict(o)[0][1] == 0.0
    assert chart_lim.predict(o)[0][1] == -1.0 and chart_lim.shares[0] == pytest.approx(0.7, rel=1e-5)


def test_lift_limited_runs_an_episode(lift):
    """The first 12 s of a CraneLift-v0 episode (hoist and transfer) behind the chart limiter."""
    pol = make_policy("lift-limited", lift)
    assert isinstance(pol, LoadChartLimiter)
    assert isinstance(make_policy("lift-limited-v0", lift), LoadMomentLimiter)
    obs, _ = lift.reset(seed=20_000)
    for k in range(120):
        a, _ = pol.predict(obs, episode_start=np.array([k == 0]))
        assert lift.action_space.contains(a)
        obs, _, term, trunc, info = lift.step(a)
        assert not info["overturned"]
        if term or trunc:
            break
    assert 0.0 < pol.shares[0] < 1.0 and pol.operator.phases[0] >= 1


def test_the_limiter_rejects_bad_settings(lift):
    with pytest.raises(ValueError, match="share"):
        LoadChartLimiter(_Fixed([0, 0, 0, 0]), lift, share=1.5)
    with pytest.raises(ValueError, match="mode"):
        LoadChartLimiter(_Fixed([0, 0, 0, 0]), lift, mode="tracks")
    with pytest.raises(ValueError, match="LoadChart"):
        LoadChartLimiter(_Fixed([0, 0, 0, 0]), lift, chart=object())


# --------------------------------------------------------------------------- the rigid hand balance
def _dh(row, q):
    """Homogeneous transform of one DH row, T = Rz(theta) Tz(d) Tx(a) Rx(alpha), the joint
    variable q added to theta (revolute) or d (prismatic)."""
    th, d = (row.theta + q, row.d) if row.joint == "revolute" else (row.theta, row.d + q)
    ct, st, ca, sa = math.cos(th), math.sin(th), math.cos(row.alpha), math.sin(row.alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, row.a * ct],
            [st, ct * ca, -ct * sa, row.a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def _hand_rigid_limit(sim, swing, elevation, telescope, rope, mode, edge):
    """The rigid tipping payload (kg) about the support edge ``edge`` (two support labels) by a
    hand moment balance, from the model's bodies and DH rows (not the simulator's kinematics):

        m_payload = M_e d_G / d_hook - m_hook,   i.e.   W_e d_G = (m_hook + m_payload) g d_hook

    M_e (W_e = M_e g) the machine without the hook block, G its centre of mass (bodies of
    frames 6..9 placed by the DH chain from the upright, unsettled base pose of ``reset``), the
    hook and payload hanging plumb under the boom tip (frame 9 origin) at ``rope`` below it; d_G
    the distance of G inside the edge, d_hook that of the hook outside it, both horizontal and
    measured from the line through the two pads' undeformed contact points (``Support.position``
    in frame 6). Also returns (the machine's centre of mass with the hook at that payload, the
    edge's points, each other edge's (point, outward normal)) to check the edge choice."""
    sim.reset(swing, elevation, telescope, rope, payload=0.0, mode=mode, settle=False)
    R0, p0 = sim.base_rotation, sim.base_position
    assert np.allclose(R0[:, 2], [0.0, 0.0, 1.0], rtol=0, atol=1e-15)  # upright: z6 is vertical
    geo = sim.model.geometry
    frames = {6: np.eye(4)}
    frames[6][:3, :3], frames[6][:3, 3] = R0, p0
    for k, (frame, q) in enumerate(zip((7, 8, 9), (swing, math.pi / 2 + elevation, telescope), strict=True)):
        frames[frame] = frames[frame - 1] @ _dh(geo.rows[k], q)
    tip = frames[9][:3, 3]
    hook = tip + np.array([0.0, 0.0, -rope])  # plumb
    bodies = [b for b in geo.bodies if b.frame != 13]
    m_e = sum(b.mass for b in bodies)
    G = sum(b.mass * (frames[b.frame] @ np.append(b.com, 1.0))[:3] for b in bodies) / m_e
    assert geo.body(13).com == (0.0, 0.0, 0.0)  # hook block's centre of mass at the hook
    m_hook = geo.hook_mass
    # the hand inputs are the simulator's pose (abs 1e-12 m): tip, hook, centre of mass, pads
    np.testing.assert_allclose(tip, sim.boom_tip, rtol=0, atol=1e-12)
    np.testing.assert_allclose(hook, sim.hook_position, rtol=0, atol=1e-12)
    c0 = (m_e * G + m_hook * hook) / (m_e + m_hook)
    np.testing.assert_allclose(c0, sim.center_of_mass, rtol=0, atol=1e-12)
    kind = "outrigger" if mode == "outriggers" else "wheel"
    ids = [i for i, s in enumerate(sim.model.supports) if s.kind == kind]
    at = {sim.model.supports[i].label: p0 + R0 @ sim.model.supports[i].position for i in ids}
    np.testing.assert_allclose(sim.contact_points[ids], list(at.values()), rtol=0, atol=1e-12)
    pads = {k: v[:2] for k, v in at.items()}
    centre = np.mean(list(pads.values()), axis=0)

    def line(pq):
        a, b = pads[pq[0]], pads[pq[1]]
        t = (b - a) / np.linalg.norm(b - a)
        n = np.array([t[1], -t[0]])
        return a, b, (n if n @ (centre - a) < 0 else -n)  # outward unit normal

    a, b, n = line(edge)
    d_G = -n @ (G[:2] - a)  # lever arm of the machine's weight, inside the edge
    d_hook = n @ (hook[:2] - a)  # lever arm of hook and payload, outside it
    payload = m_e * d_G / d_hook - m_hook if d_hook > 0.0 else math.inf
    c = (m_e * G + (m_hook + payload) * hook) / (m_e + m_hook + payload) if math.isfinite(payload) else None
    labels = sorted(pads)
    ring = [labels[0], labels[1], labels[3], labels[2]]  # a, b, d, c: the rectangle's corners in turn
    others = [line(p + q) for p, q in zip(ring, ring[1:] + ring[:1], strict=True) if {p, q} != set(edge)]
    return payload, c, (a, b), [(o[0], o[2]) for o in others]


#: (mode, swing deg, elevation deg, telescope m, tipping edge): swing 0 puts the boom over the
#: rear (c-d; h-g on wheels), 90 over the b-d side, 180 over the front; the corner pad d lies at
#: about 41 deg from the carrier's centre, but the tipping edge changes from c-d to b-d between
#: 48 and 50 deg (the line from the machine's centre of mass to the hook passes the pad there),
#: and at the front corner b from b-d to a-b between 135 and 140 deg
RIGID_CASES = [
    ("outriggers", 0, 40, 14.0, "cd"),
    ("outriggers", 0, 20, 10.0, "cd"),
    ("outriggers", 90, 40, 14.0, "bd"),
    ("outriggers", 90, 60, 19.0, "bd"),
    ("outriggers", -90, 78, 9.5, "ac"),
    ("outriggers", 180, 40, 14.0, "ab"),
    ("outriggers", 180, 20, 10.0, "ab"),
    ("outriggers", 30, 40, 14.0, "cd"),
    ("outriggers", 48, 40, 14.0, "cd"),  # over the corner d, on the rear side of the switch
    ("outriggers", 50, 40, 14.0, "bd"),  # over the corner d, on the side's
    ("outriggers", 54, 60, 19.0, "bd"),
    ("outriggers", 135, 40, 14.0, "bd"),  # over the corner b
    ("outriggers", 140, 40, 14.0, "ab"),
    ("outriggers", 120, 78, 9.5, "bd"),  # the hook just outside the pads: 2.6e6 kg
    ("wheels", 0, 40, 14.0, "gh"),
    ("wheels", 30, 60, 14.0, "fh"),
    ("wheels", 30, 40, 14.0, "fh"),
    ("wheels", 180, 20, 10.0, "ef"),
    ("wheels", 90, 78, 9.5, "fh"),
]


def test_the_rigid_limit_is_the_hand_moment_balance(sim):
    """``static_payload_limit(..., compliant=False)`` against a hand moment balance about the
    tipping edge (:func:`_hand_rigid_limit`): W_e d_G = (m_hook + m_payload) g d_hook, d the
    horizontal distances from the line through the two supports on the load's side (the
    undeformed pads or wheel contacts, base upright; the wheels do not enter on outriggers, the
    rope only as the plumb drop of the hook, which leaves its lever arm alone), at rel 1e-9.
    Measured clean: at most 1.1e-15 over RIGID_CASES (round-off), 2.0e-14 for the hook 18 mm
    outside the pads (the round-off of its 3 m coordinate, 4e-16 m, is 2e-14 of that lever
    arm). The edge is the one the centre of mass crosses: at the hand payload it lies on the
    named edge between its two pads and inside the other three. (test_statics checks the rigid
    limit only as a bound, the compliant one within 1.2 % under it on outriggers, and one
    wheels value to 0.5 kg.)"""
    for mode, sw, el, tel, edge in RIGID_CASES:
        pose = (math.radians(sw), math.radians(el), tel, 5.0)
        rigid = sim.static_payload_limit(*pose, mode=mode, compliant=False)
        hand, c, (a, b), others = _hand_rigid_limit(sim, *pose, mode, edge)
        assert 0.0 < hand < math.inf, (mode, sw, el, tel, hand)
        assert rigid == pytest.approx(hand, rel=1e-9, abs=0.0), (mode, sw, el, tel, edge)
        t = (c[:2] - a) @ (b - a) / ((b - a) @ (b - a))
        assert 0.0 < t < 1.0, (mode, sw, edge, t)  # the centre of mass reaches this edge between its pads
        for p, n in others:
            assert n @ (c[:2] - p) < -1e-3, (mode, sw, edge)  # and is inside the others
    # the hook inside the pads (boom steep and short over the rear corner): nothing tips it, inf;
    # the unloaded machine's centre of mass already outside the wheels (boom over the side): 0
    pose = (math.radians(40), math.radians(78), 9.5, 5.0)
    assert sim.static_payload_limit(*pose, mode="outriggers", compliant=False) == math.inf
    assert all(_hand_rigid_limit(sim, *pose, "outriggers", e)[0] == math.inf for e in ("ab", "bd", "cd", "ac"))
    pose = (math.radians(90), math.radians(40), 14.0, 5.0)
    assert sim.static_payload_limit(*pose, mode="wheels", compliant=False) == 0.0
    assert _hand_rigid_limit(sim, *pose, "wheels", "fh")[0] < 0.0


@pytest.mark.parametrize(
    "swing_deg, edge, downhill_deg",
    [(0, "cd", 90), (0, "cd", 270), (0, "cd", 30), (90, "bd", 0), (90, "bd", 180), (180, "ab", 250)],
)
def test_the_rigid_limit_on_a_slope_is_the_balance_of_moments_about_the_edge(swing_deg, edge, downhill_deg):
    """On a 5 deg site slope (gravity g tilted, the ground the plane z = 0) the rigid limit is the
    payload whose weight's moment about the tipping edge balances the machine's: with e the
    edge's unit vector from pad a to pad b and M(p) = ((p - a) x g) . e,
    m_payload = -m_0 M(G_0) / M(hook), G_0 and m_0 the machine's centre of mass and mass with the
    hook block, the hook where the rope hangs along g. The rope's length does not enter (the hook
    moves along g, which has no moment about the edge), and the rigid limit bounds the compliant
    one from above, as on level ground. (Before, the points were projected straight down while
    the hook hung along the tilted g: 1,196 / 1,278 / 1,435 kg for ropes of 1 / 5 / 15 m, against
    the 2,038 kg of this balance and a compliant limit of 2,027, uphill over the rear.) Measured
    clean: 6e-16 relative."""
    from crane_env.physics import Gravity

    model = reference().replace(gravity=Gravity(slope=math.radians(5.0), downhill=math.radians(downhill_deg)))
    sim = Simulator(model)
    sw, el, tel = math.radians(swing_deg), math.radians(40.0), 14.0
    g = sim.params.gravity
    limits = []
    for rope in (1.0, 5.0, 12.0):
        sim.reset(sw, el, tel, rope, payload=0.0, settle=False)
        labels = [s.label for s in sim.model.supports]
        a, b = (sim.contact_points[labels.index(k)] for k in edge)
        e = (b - a) / np.linalg.norm(b - a)

        def moment(p, a=a, e=e):
            return float(np.cross(p - a, g) @ e)

        hook = sim.hook_position
        plumb = (hook - sim.boom_tip) / np.linalg.norm(hook - sim.boom_tip)
        np.testing.assert_allclose(plumb, g / np.linalg.norm(g), rtol=0, atol=1e-9)  # the rope along g
        hand = -sim.model.total_mass_empty * moment(sim.center_of_mass) / moment(hook)
        rigid = sim.static_payload_limit(sw, el, tel, rope, compliant=False)
        assert rigid == pytest.approx(hand, rel=1e-9)
        limits.append(rigid)
    # the named edge is the one the centre of mass crosses: with the limit on the hook, the
    # centre of mass carried along g onto the ground lies on that edge, between its two pads, and
    # inside the other three (as the unloaded machine's, which stands)
    c0 = sim.center_of_mass.copy()
    sim.reset(sw, el, tel, 12.0, payload=limits[-1], settle=False)
    pads = {s.label: sim.contact_points[i] for i, s in enumerate(sim.model.supports) if s.kind == "outrigger"}
    ring = ["a", "b", "d", "c"]  # the rectangle's corners in turn

    def carried(p):
        return p - (p[2] / g[2]) * g

    for p, q in zip(ring, ring[1:] + ring[:1], strict=True):
        a, b = pads[p], pads[q]
        e = (b - a) / np.linalg.norm(b - a)
        m_p, m_0 = (float(np.cross(c - a, g) @ e) for c in (sim.center_of_mass, c0))
        if {p, q} == set(edge):
            assert abs(m_p) < 1e-9 * abs(m_0)
            along = (carried(sim.center_of_mass) - carried(a)) @ (carried(b) - carried(a))
            assert 0.0 < along < np.sum((carried(b) - carried(a)) ** 2)
        else:
            assert m_p * m_0 > 0.0, f"the centre of mass crossed the edge {p}{q} first"
    assert limits == pytest.approx([limits[0]] * 3, rel=1e-12)
    compliant = sim.static_payload_limit(sw, el, tel, 5.0)
    assert 0.97 * limits[0] < compliant <= limits[0]
