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
