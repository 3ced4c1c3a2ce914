"""Scripted operators do what they claim on constructed scenarios (observation-only)."""

import math

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401
from agents import (
    DropLoadOnTilt,
    LiftOperator,
    LoadChartLimiter,
    LoadMomentLimiter,
    NoAction,
    RaiseBoomOnTilt,
    RetractAndRaise,
    SequencedLiftOperator,
    StopOnTilt,
    TiltGuard,
    make_policy,
)
from crane_env.envs.scenario import Scenario

DEG = math.pi / 180


def _recover_scenario(**kw):
    """The tipping scenario of tests/test_envs.py: outrigger a fails at 1 s."""
    base = dict(
        payload=4800.0,
        swing=-135 * DEG,
        elevation=math.acos(10.49 / 12.5),
        telescope=12.5,
        rope=3.0,
        friction=((0.9, 0.7),) * 8,
        failure_support=0,
        failure_time=1.0,
        failure_depth=0.4,
    )
    base.update(kw)
    return Scenario(**base)


def _rollout(env, policy, scenario, steps=120):
    obs, info = env.reset(options={"scenario": scenario})
    rows = []
    for k in range(steps):
        a, _ = policy.predict(obs, episode_start=np.array([k == 0]))
        rows.append((info["tilt_deg"], a.copy(), obs.copy()))
        obs, _, term, trunc, info = env.step(a)
        if term or trunc:
            break
    return rows, info


@pytest.fixture(scope="module")
def recover():
    env = gym.make("CraneRecover-v0")
    yield env
    env.close()


def test_drop_load_releases_only_past_15_degrees(recover):
    rows, info = _rollout(recover, DropLoadOnTilt(recover), _recover_scenario())
    tilts = np.array([t for t, _, _ in rows])
    release = np.array([a[4] > 0 for _, a, _ in rows])
    assert release.any() and info["payload_released"]
    first = int(np.argmax(release))
    assert tilts[first] > 15.0 and np.all(tilts[:first] <= 15.0 + 1e-9)
    assert np.all([np.all(a[:4] == 0) for _, a, _ in rows])


def test_observed_tilt_matches_the_env(recover):
    pol = NoAction(recover)
    rows, _ = _rollout(recover, pol, _recover_scenario(), steps=25)
    for tilt, _, obs in rows:
        assert math.degrees(pol.obs.tilt(obs[None])[0]) == pytest.approx(tilt, abs=1e-3)


def test_stop_zeroes_every_valve_and_reports_the_trigger(recover):
    pol = StopOnTilt(recover)
    rows, _ = _rollout(recover, pol, _recover_scenario())
    assert all(np.all(a[:4] == 0) and a[4] < 0 for _, a, _ in rows)
    assert pol.triggered() == [True]


@pytest.mark.parametrize(
    "cls, expected", [(RaiseBoomOnTilt, {1: 1.0}), (RetractAndRaise, {1: 1.0, 2: -1.0})], ids=["raise", "retract"]
)
def test_tilt_responses_act_once_tilting_and_latch(recover, cls, expected):
    pol = cls(recover, threshold_deg=5.0)
    rows, _ = _rollout(recover, pol, _recover_scenario())
    want = np.zeros(5)
    want[4] = -1.0
    for j, v in expected.items():
        want[j] = v
    triggered = False
    for tilt, a, _ in rows:
        triggered = triggered or tilt > 5.0
        np.testing.assert_array_equal(a, want if triggered else np.r_[0, 0, 0, 0, -1.0])
    assert triggered


def test_episode_start_clears_the_latch(recover):
    pol = RaiseBoomOnTilt(recover)
    tipped = np.zeros(recover.observation_space.shape, np.float32)
    tipped[recover.unwrapped.observation_structure["base_roll"]] = 0.5  # 0.1 rad
    assert pol.predict(tipped)[0][1] == 1.0
    upright = np.zeros_like(tipped)
    assert pol.predict(upright)[0][1] == 1.0  # latched
    assert pol.predict(upright, episode_start=np.array([True]))[0][1] == 0.0
    batch, _ = pol.predict(np.stack([tipped, upright]), episode_start=np.array([True, True]))
    assert batch.shape == (2, 5) and batch[0, 1] == 1.0 and batch[1, 1] == 0.0


class _BoomDown:
    """Always luffs the boom down (raises the load moment)."""

    n_actions = 5

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        a = np.zeros((np.atleast_2d(obs).shape[0], 5), np.float32)
        a[:, 1], a[:, 4] = -1.0, -1.0
        return (a[0] if np.ndim(obs) == 1 else a), state


def test_limiter_blocks_boom_down_past_its_share(recover):
    sc = _recover_scenario(failure_support=-1, payload=3500.0)
    lim = LoadMomentLimiter(_BoomDown(), recover, share=0.85)
    assert lim.inradius == pytest.approx(2.9)
    free, info_free = _rollout(recover, _BoomDown(), sc, steps=150)
    limited, info_lim = _rollout(recover, lim, sc, steps=150)
    threshold = (1 - 0.85) * lim.inradius
    # without the limiter the boom goes down to its stop and the margin passes the threshold;
    # with it, boom-down passes while the share is unused and is blocked once it is reached
    assert min(o[29] for _, _, o in free) < threshold
    boom = np.array([a[1] for _, a, _ in limited])
    first = int(np.argmax(boom == 0.0))
    assert boom[0] == -1.0 and 0 < first < 20 and np.all(boom[first:] == 0.0)
    assert limited[first][2][29] * 1.0 < threshold <= limited[0][2][29]
    assert not info_lim["overturned"] and info_lim["tilt_deg"] < 2
    el = recover.unwrapped.observation_structure["boom_elevation"]
    assert limited[-1][2][el] > free[-1][2][el] + 0.05  # the boom stopped higher


def test_make_policy_names_and_errors(recover):
    for name in ("no-action", "stop", "raise-boom", "drop-load", "retract-raise"):
        a, _ = make_policy(name, recover).predict(np.zeros(recover.observation_space.shape, np.float32))
        assert a.shape == (5,) and recover.action_space.contains(a)
    with pytest.raises(ValueError, match="drop-load"):
        make_policy("drop-laod", recover)
    with pytest.raises(FileNotFoundError):
        make_policy("runs/nothing/best_model.zip", recover)
    lift = gym.make("CraneLift-v0")
    with pytest.raises(ValueError, match="release"):
        make_policy("drop-load", lift)
    with pytest.raises(ValueError, match="CraneLift"):
        make_policy("lift", recover)
    for name in ("lift", "lift-limited"):
        obs, _ = lift.reset(seed=10_000)
        a, _ = make_policy(name, lift).predict(obs)
        assert a.shape == (4,) and lift.action_space.contains(a)
    # each name is its operator
    for name, cls in (
        ("no-action", NoAction),
        ("stop", StopOnTilt),
        ("raise-boom", RaiseBoomOnTilt),
        ("drop-load", DropLoadOnTilt),
        ("retract-raise", RetractAndRaise),
    ):
        assert type(make_policy(name, recover)) is cls, name
    lift1 = gym.make("CraneLift-v1")
    for name, cls in (
        ("lift", LiftOperator),
        ("lift-sequenced", SequencedLiftOperator),
        ("lift-limited", LoadChartLimiter),
        ("lift-limited-v0", LoadMomentLimiter),
        ("lift-guarded", TiltGuard),
        ("lift-guarded-down", TiltGuard),
        ("lift-guarded-slew", TiltGuard),
    ):
        assert type(make_policy(name, lift1)) is cls, name
    guards = {n: make_policy(n, lift1) for n in ("lift-guarded", "lift-guarded-down", "lift-guarded-slew")}
    assert [math.degrees(g.threshold) for g in guards.values()] == pytest.approx([3.0, 10.0, 8.0])
    assert guards["lift-guarded"].slew_steps == guards["lift-guarded-down"].slew_steps == 0
    assert guards["lift-guarded-slew"].slew_steps == 10  # the swing for the first second (0.1 s steps)
    assert all(type(g.operator) is SequencedLiftOperator for g in guards.values())
    assert guards["lift-guarded"].levers != guards["lift-guarded-down"].levers == guards["lift-guarded-slew"].levers


@pytest.mark.parametrize("seed", [1000, 1001, 1011])
def test_lift_operator_reaches_the_target_in_its_phases(seed):
    """On drawn Lift scenarios without a ground failure the phased operator arrives (within the
    target tolerance, sway under 2 deg) well inside the time limit; it hoists first (no slew,
    luff or telescope motion in phase 0), transfers, and lowers last."""
    from dataclasses import replace

    from agents import LiftOperator

    env = gym.make("CraneLift-v0")
    _, info = env.reset(seed=seed)
    sc = replace(info["scenario"], failure_support=-1, failure_time=math.inf)
    obs, _ = env.reset(options={"scenario": sc})
    op = LiftOperator(env)
    phases, actions = [], []
    for _ in range(600):
        a, _ = op.predict(obs)
        obs, _, term, trunc, info = env.step(a)
        phases.append(op.phases[0])
        actions.append(a)
        if term or trunc:
            break
    assert info["is_success"] and not info["overturned"] and len(phases) < 300
    phases, actions = np.array(phases), np.array(actions)
    # (a target at about the transfer height is reached before the lowering phase)
    assert phases[0] == 0 and {0, 1} <= set(np.unique(phases))
    first_transfer = int(np.argmax(phases == 1))
    assert np.all(np.diff(phases[: first_transfer + 1]) >= 0)
    # hoisting: winch in, the telescope held (the swing and the luffing only for anti-sway)
    assert np.all(actions[:first_transfer, 3] > 0.0) and np.all(actions[:first_transfer, 2] == 0.0)


def test_lift_sequenced_orders_the_boom_motions_so_the_radius_stays_short():
    """The sequenced operator telescopes in before luffing down and luffs up before
    telescoping out (each pair: one shortens the radius, the other lengthens it), and runs the
    motions together where both shorten or both lengthen it; it does not chase a load swung out."""
    from agents import LiftOperator, SequencedLiftOperator

    op = SequencedLiftOperator(gym.make("CraneLift-v1"))
    el, tel = 1.0, 12.0
    assert op._order(el, tel, 0.8, 10.0) == (el, 10.0)  # luff down waits for telescope in
    assert op._order(el, 10.03, 0.8, 10.0) == (0.8, 10.0)  # telescope within tolerance: luff
    assert op._order(el, tel, 1.2, 14.0) == (1.2, tel)  # telescope out waits for luff up
    assert op._order(el, tel, 1.2, 10.0) == (1.2, 10.0)  # both shorten: together
    assert op._order(el, tel, 0.8, 14.0) == (0.8, 14.0)  # both lengthen: together
    assert op._goal_radial(2.0, 0.5) == 1.5 and op._goal_radial(2.0, -0.5) == 2.0
    assert LiftOperator(gym.make("CraneLift-v1"))._goal_radial(2.0, 0.5) == 2.0


def test_lift_sequenced_saves_a_scenario_the_stock_lift_operator_overturns_on_its_path():
    """Model-selection seed 10003 (no ground failure): the stock operator luffs down with the
    telescope long and overturns; the sequenced one keeps the load's chart share lower on the
    way and reaches the target."""
    from crane_env.physics.load_chart import LoadChart

    env = gym.make("CraneLift-v1")
    u = env.unwrapped
    chart = LoadChart.for_model(u.base_model)
    st = u.observation_structure
    out = {}
    for name in ("lift", "lift-sequenced"):
        obs, _ = env.reset(seed=10_003)
        assert u.scenario.failure_support < 0
        op = make_policy(name, env)
        worst = 0.0
        for _ in range(600):
            o = obs * u.observation_scales
            sw = math.atan2(o[st["swing_sin"]], o[st["swing_cos"]])
            worst = max(worst, u.scenario.payload / chart.limit(sw, o[st["boom_elevation"]], o[st["telescope"]]))
            obs, _, term, trunc, info = env.step(op.predict(obs)[0])
            if term or trunc:
                break
        out[name] = (info["overturned"], info["is_success"], worst)
    assert out["lift"][0] and not out["lift"][1]
    assert not out["lift-sequenced"][0] and out["lift-sequenced"][1]
    assert out["lift-sequenced"][2] < out["lift"][2] - 0.1


def test_tilt_guard_lowers_the_load_once_tilting_and_latches():
    """TiltGuard passes its operator's action until the tilt exceeds its threshold, then closes
    every valve but the winch, full out, for the rest of the episode; bad settings are refused."""
    from agents.scripted import TiltGuard

    env = gym.make("CraneLift-v1")
    obs, _ = env.reset(seed=10_026)
    st = env.unwrapped.observation_structure
    inner = make_policy("lift-sequenced", env)
    guard = TiltGuard(make_policy("lift-sequenced", env), env, threshold_deg=3.0)
    np.testing.assert_array_equal(guard.predict(obs)[0], inner.predict(obs)[0])
    tipped = obs.copy()
    tipped[st["base_roll"]] = 0.06 / 0.2  # 0.06 rad = 3.4 deg
    np.testing.assert_array_equal(guard.predict(tipped)[0], [0.0, 0.0, 0.0, -1.0])
    np.testing.assert_array_equal(guard.predict(obs)[0], [0.0, 0.0, 0.0, -1.0])  # latched
    assert guard.triggered() == [True]
    guard.reset()
    np.testing.assert_array_equal(guard.predict(obs)[0], inner.predict(obs)[0])
    for bad in ({"threshold_deg": 0.0}, {"levers": {4: 1.0}}, {"levers": {3: -2.0}}):
        with pytest.raises(ValueError):
            TiltGuard(inner, env, **bad)


def test_lift_guarded_keeps_the_crane_where_lift_sequenced_overturns_after_a_ground_failure():
    """Model-selection seed 10026: the ground fails under the loaded outrigger during the lift;
    lift-sequenced lifts on and overturns, lift-guarded lowers the load at 3 deg of tilt and
    the crane stays upright (without reaching the target)."""
    env = gym.make("CraneLift-v1")
    out = {}
    for name in ("lift-sequenced", "lift-guarded"):
        obs, _ = env.reset(seed=10_026)
        assert env.unwrapped.scenario.failure_support >= 0
        op = make_policy(name, env)
        for _ in range(600):
            obs, _, term, trunc, info = env.step(op.predict(obs)[0])
            if term or trunc:
                break
        out[name] = (info["overturned"], info["ground_failed"])
    assert out["lift-sequenced"] == (True, True)
    assert out["lift-guarded"] == (False, True) and op.triggered() == [True]


def test_lift_guarded_down_sets_the_load_down_where_winching_out_is_too_slow():
    """Model-selection seeds 10164 (the ground fails under an outrigger) and 10347 (a dynamic
    tip, no failure): lift-guarded (3 deg, winch out) overturns; lift-guarded-down fires later
    (10 deg) but lowers the boom and pulls the telescope in as well as paying the rope out, sets
    the load down sooner and keeps the crane upright, its boom down to its lowest elevation
    and the telescope in."""
    from agents.scripted import SET_DOWN, SET_DOWN_TILT_DEG

    env = gym.make("CraneLift-v1")
    st = env.unwrapped.observation_structure
    for seed, failed in ((10_164, True), (10_347, False)):
        out = {}
        for name in ("lift-guarded", "lift-guarded-down"):
            obs, _ = env.reset(seed=seed)
            assert (env.unwrapped.scenario.failure_support >= 0) == failed
            op = make_policy(name, env)
            first = None
            for _ in range(600):
                obs, _, term, trunc, info = env.step(op.predict(obs)[0])
                first = obs if first is None and op.triggered() == [True] else first
                if term or trunc:
                    break
            out[name] = info["overturned"]
            assert op.triggered() == [True]
        assert out == {"lift-guarded": True, "lift-guarded-down": False}, seed
        assert op.levers == SET_DOWN and op.threshold == pytest.approx(np.radians(SET_DOWN_TILT_DEG))
        assert obs[st["boom_elevation"]] < first[st["boom_elevation"]] - 0.5
        assert obs[st["telescope"]] < first[st["telescope"]] - 0.1


def test_lift_operator_rejects_bad_parameters():
    from agents import LiftOperator

    env = gym.make("CraneLift-v0")
    with pytest.raises(ValueError, match="tip_speed"):
        LiftOperator(env, tip_speed=0.0)
    with pytest.raises(ValueError, match="max_rope"):
        LiftOperator(env, min_rope=3.0, max_rope=2.0)
    with pytest.raises(ValueError, match="radial_sway_share"):
        LiftOperator(env, radial_sway_share=1.5)


def test_no_action_keeps_the_levers_so_a_moving_crane_keeps_moving(recover):
    """Recover starts moving (the start motion runs before the first observation): 'no action'
    leaves the swing lever where it is; the spool observation shows it."""
    sc = _recover_scenario(failure_support=-1, payload=1000.0, initial_voltages=(6.0, 0.0, 0.0, 0.0))
    obs, _ = recover.reset(options={"scenario": sc})
    st = recover.unwrapped.observation_structure
    assert obs[st["spool_swing"]] == pytest.approx(0.6, abs=0.01)
    pol = NoAction(recover)
    for _ in range(20):
        a, _ = pol.predict(obs)
        obs, *_ = recover.step(a)
    assert a[0] == pytest.approx(0.6, abs=0.01) and obs[st["swing_rate"]] > 0.1


def test_operators_read_the_crane_from_the_model():
    """The lift operator's and the limiter's machine numbers come from the env's model: on the
    reference crane exactly the values it was tuned with, on another crane that crane's."""
    from dataclasses import replace

    from agents import LiftOperator
    from crane_env.physics import reference

    ref = reference()
    env = gym.make("CraneLift-v0")
    op = LiftOperator(env)
    assert op.model is env.unwrapped.base_model
    assert op.speeds == LiftOperator.reference_speeds == (0.52, 0.077, 0.22, 0.67)
    assert op.boom_foot_offset == 1.65 == ref.boom_foot.radius + LiftOperator.radius_bias
    assert op.telescope_range == ref.geometry.telescope_range and op.g == ref.g == 9.81
    assert op.elevation_range == (math.radians(5.0), math.radians(75.0))
    assert LoadMomentLimiter(op, env).inradius == ref.support_inradius() == 2.9
    # another crane: a pump of twice the flow doubles the speeds; a lighter gravity, a
    # narrower outrigger base and a shorter stroke are read too
    hyd = replace(ref.hydraulics, q_max=2 * ref.hydraulics.q_max, power=2 * ref.hydraulics.power)
    sups = tuple(
        replace(s, position=(s.position[0], 0.8 * s.position[1], s.position[2])) if s.kind == "outrigger" else s
        for s in ref.supports
    )
    geo = replace(ref.geometry, telescope_range=(9.5, 17.0), elevation_range_deg=(0.0, 70.0))
    other = ref.replace(hydraulics=hyd, supports=sups, geometry=geo, gravity=replace(ref.gravity, g=9.0))
    env2 = gym.make("CraneLift-v0", model=other)
    op2 = LiftOperator(env2)
    s0, s1 = LiftOperator.reference_speeds, op2.speeds
    assert (s1[0], s1[2], s1[3]) == pytest.approx([2 * s0[0], 2 * s0[2], 2 * s0[3]], rel=1e-12)
    # the boom's lever read in the middle of its (now 0-70 deg) range
    assert s1[1] == pytest.approx(s0[1] * other.drive_speeds().boom / ref.drive_speeds().boom, rel=1e-12)
    assert s1[1] != pytest.approx(2 * s0[1], rel=1e-3)
    assert op2.g == 9.0 and op2.telescope_range == (9.5, 17.0)
    assert op2.elevation_range == (math.radians(5.0), math.radians(67.0))
    assert LoadMomentLimiter(op2, env2).inradius == pytest.approx(0.8 * 3.0, rel=1e-12)
    # built from an observation structure: the reference crane, or the model passed
    u = env.unwrapped
    assert LiftOperator(u.observation_structure, u._obs_scale).speeds == op.speeds
    assert LiftOperator(u.observation_structure, u._obs_scale, model=other).g == 9.0
    with pytest.raises(ValueError, match="CraneModel"):
        LiftOperator(env, model="reference")


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["CraneRecover-v0", "CraneLift-v0", "CraneRecover-v1", "CraneLift-v1"])
def test_bundled_policy_loads_and_its_evaluation_is_deterministic(env_id):
    """agents/pretrained/<env>, one per env (PPO + VecNormalize; on CraneLift-v1 a learned abort
    gate, agents.gate): loads through make_policy, is among evaluate.py's defaults, and a fixed
    scenario gives the same actions and return twice."""
    import os

    import gymnasium as gym

    from agents.evaluation import PRETRAINED_DIR, bundled_policy, default_policies
    from agents.policies import make_policy

    path = bundled_policy(env_id)
    want = "" if env_id == "CraneLift-v1" else "model.zip"
    assert path == os.path.join(PRETRAINED_DIR, env_id, want).rstrip(os.sep) and path in default_policies(env_id)
    env = gym.make(env_id)
    runs = []
    for _ in range(2):
        pol = make_policy(path, env)
        obs, _ = env.reset(seed=20000)
        acts, ret = [], 0.0
        for _ in range(60):
            a, _ = pol.predict(obs, deterministic=True)
            obs, r, term, trunc, _ = env.step(a)
            acts.append(a)
            ret += r
            if term or trunc:
                break
        runs.append((np.array(acts), ret))
    env.close()
    assert np.array_equal(runs[0][0], runs[1][0]) and runs[0][1] == runs[1][1]


def test_lift_v1_residual_operator_is_evaluated_on_the_standard_task():
    """The CraneLift-v1 residual PPO (agents/pretrained/CraneLift-v1-residual, bundled before the
    abort gate) was trained on a curriculum (a ground failure in every episode, a heavier
    overturn penalty): its config keeps those as ``train_env_kwargs``, so evaluate.py evaluates
    it on the standard task, not the curriculum, while the residual base it needs is still read
    from the config."""
    import os

    import yaml

    from agents.evaluation import PRETRAINED_DIR, _run_env_kwargs
    from agents.policies import run_config

    path = os.path.join(PRETRAINED_DIR, "CraneLift-v1-residual", "model.zip")
    assert _run_env_kwargs(path, "CraneLift-v1") == {}
    hp = run_config(path, "CraneLift-v1")
    assert hp["residual"]["base"] == "lift" and hp["residual"]["scale"] == 1.0
    with open(os.path.join(PRETRAINED_DIR, "CraneLift-v1-residual", "config.yml")) as f:
        cfg = yaml.safe_load(f)["CraneLift-v1"]
    assert cfg["train_env_kwargs"]["ranges"]["failure_probability"] == 1.0


@pytest.mark.slow
def test_bundled_lift_v1_gate_keeps_failing_lifts_upright_and_finishes_the_guards_lifts():
    """The bundled CraneLift-v1 abort gate on held-out scenarios (python evaluate.py, seeds
    20000-21999): on 20094 the ground fails and lift-sequenced overturns, the gate keeps the
    crane upright; on 20148 the ground fails and lift-guarded-down overturns, the gate (its
    trigger, and the swing toward the failing outrigger as it sets the load down) does not; on
    20010 and 20014 lift-guarded's 3-deg guard gives the lift up, the gate reaches the target. A
    retrained or broken bundle that loses this shows here."""
    import os

    from agents.evaluation import PRETRAINED_DIR, run_episodes

    gate = os.path.join(PRETRAINED_DIR, "CraneLift-v1")
    seeds = [20094, 20148, 20010, 20014]
    policies = (gate, "lift-sequenced", "lift-guarded", "lift-guarded-down")
    out = {p: run_episodes("CraneLift-v1", p, seeds, 0) for p in policies}
    rows = {p: {r["seed"]: r for r in res} for p, res in out.items()}
    assert rows["lift-sequenced"][20094]["overturned"] and rows["lift-sequenced"][20094]["ground_failed"]
    assert not rows[gate][20094]["overturned"]
    assert rows["lift-guarded-down"][20148]["overturned"] and rows["lift-guarded-down"][20148]["ground_failed"]
    assert not rows[gate][20148]["overturned"]
    for s in (20010, 20014):
        assert not rows["lift-guarded"][s]["success"] and rows[gate][s]["success"]


@pytest.mark.slow
def test_bundled_recover_v1_operator_saves_what_the_scripted_responses_lose():
    """The bundled CraneRecover-v1 operator on the first 20 held-out scenarios (seeds 20000+):
    measured 3 overturns against 13 for drop-load and for no action (python evaluate.py), with
    no release. A retrained or broken bundle that loses this shows here."""
    import os

    from agents.evaluation import PRETRAINED_DIR, run_episodes

    path = os.path.join(PRETRAINED_DIR, "CraneRecover-v1", "model.zip")
    seeds = list(range(20000, 20020))
    learned = run_episodes("CraneRecover-v1", path, seeds, 0)
    dropped = run_episodes("CraneRecover-v1", "drop-load", seeds, 0)

    def count(res, key):
        return sum(bool(e[key]) for e in res)

    assert count(learned, "overturned") <= 5 < 10 <= count(dropped, "overturned")
    assert count(learned, "released") <= 2
