"""The v1 tasks (issue 14): bounded reward terms, one-off terms once, an absorbing terminal state,
a reward that ranks the responses as a crane owner would, steel pads, difficulties and ranges
refused at construction."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401  (registers the ids)
from agents.policies import make_policy
from crane_env.envs.scenario import RELEASE_COST_V1, RewardWeights, ScenarioRanges
from crane_env.envs.tasks.base import DIFFICULTIES, PAD_FRICTION

SEEDS = range(12)


def _episode(env, policy, seed: int, release_at_start: bool = False) -> dict:
    obs, info = env.reset(seed=seed)
    if hasattr(policy, "reset"):
        policy.reset()
    ret = 0.0
    first = True
    while True:
        a = np.asarray(policy.predict(obs)[0], dtype=np.float64).reshape(-1)
        if release_at_start and first:
            a[4] = 1.0
        first = False
        obs, r, term, trunc, info = env.step(a)
        ret += r
        if term or trunc:
            break
    return {"return": ret, "overturned": info["overturned"], "released": info["payload_released"]}


@pytest.fixture(scope="module")
def recover_runs():
    env = gym.make("CraneRecover-v1")
    nothing = make_policy("no-action", env)
    drop = make_policy("drop-load", env)
    rows = []
    for seed in SEEDS:
        rows.append(
            {
                "seed": seed,
                "nothing": _episode(env, nothing, seed),
                "drop": _episode(env, drop, seed),
                "drop_now": _episode(env, nothing, seed, release_at_start=True),
            }
        )
    return rows


def _outcome_class(e: dict) -> int:
    """2: crane and load kept, 1: crane kept, load released, 0: overturned."""
    return 0 if e["overturned"] else (1 if e["released"] else 2)


@pytest.mark.slow
def test_recover_returns_order_the_outcomes(recover_runs):
    """Every v1 Recover return, of any response, orders the outcome: kept > released > overturned
    (the shaping terms are bounded by the alive reward per step, so they never outweigh an
    event). At v0 a crane saved by a release could return less than an overturn."""
    episodes = [e for row in recover_runs for e in (row["nothing"], row["drop"], row["drop_now"])]
    by_class = {c: [e["return"] for e in episodes if _outcome_class(e) == c] for c in (0, 1, 2)}
    assert all(by_class.values()), {c: len(v) for c, v in by_class.items()}  # each outcome occurs
    assert min(by_class[2]) > max(by_class[1]) and min(by_class[1]) > max(by_class[0]), by_class


@pytest.mark.slow
def test_release_pays_only_where_the_crane_would_otherwise_overturn(recover_runs):
    """Where doing nothing keeps the crane upright, releasing the load (at once, or on tilt)
    returns less than keeping it; where doing nothing overturns and the release saves the
    crane, releasing returns more. Both kinds occur among the seeds."""
    survive = [r for r in recover_runs if not r["nothing"]["overturned"]]
    saved_by_release = [r for r in recover_runs if r["nothing"]["overturned"] and not r["drop"]["overturned"]]
    assert survive and saved_by_release, (len(survive), len(saved_by_release))
    for r in survive:
        assert r["drop_now"]["released"] and r["drop_now"]["return"] < r["nothing"]["return"], r
        assert r["drop"]["return"] <= r["nothing"]["return"], r
    for r in saved_by_release:
        assert r["drop"]["return"] > r["nothing"]["return"], r
    # a release that does not save the crane is charged on top of the overturn
    for r in recover_runs:
        if r["drop"]["overturned"] and r["drop"]["released"]:
            assert r["drop"]["return"] < r["nothing"]["return"], r


def test_v1_weights_bound_the_shaping_by_the_alive_reward():
    w = RewardWeights.for_version(1)
    assert w.shaping_bound() == pytest.approx(w.alive)
    assert w.release == RELEASE_COST_V1 and RELEASE_COST_V1 < w.overturn
    assert RewardWeights.for_version(0) == RewardWeights()


@pytest.mark.parametrize("env_id", ["CraneLift-v1", "CraneRecover-v1"])
def test_bang_bang_levers_keep_the_energy_check_far_from_its_tolerance(env_id):
    """Held bang-bang levers (each lever full one way or the other for 1-5 control steps), 12
    episodes: no control call comes near a false STATUS_ENERGY (the energy check's docstring:
    below 0.2 of the tolerance; measured 0.04 on both tasks), and none fails. A false alarm
    would end an episode charged as an overturn: the hydraulic work counted at the step's
    predicted state is accurate enough here (the ideal servo's was not)."""
    env = gym.make(env_id).unwrapped
    rng = np.random.default_rng(0)
    worst = 0.0
    for ep in range(12):
        env.reset(seed=500 + ep)
        hold = 0
        for _k in range(300):
            if hold == 0:
                a = rng.choice([-1.0, 1.0], env.action_space.shape)
                if a.shape[0] == 5:
                    a[4] = -1.0
                hold = int(rng.integers(1, 6))
            hold -= 1
            _, _, term, trunc, info = env.step(a)
            assert not info["sim_error"], (ep, info["sim_error"])
            created, tol = env.sim.energy_balance
            worst = max(worst, created / tol)
            if term or trunc:
                break
    assert worst < 0.2, worst


@pytest.mark.parametrize("env_id", ["CraneLift-v1", "CraneRecover-v1"])
def test_every_term_is_bounded_under_bang_bang_levers(env_id):
    """Bang-bang levers (an adversary's), 60 steps from 3 seeds: every term within its bound."""
    env = gym.make(env_id)
    w = env.unwrapped.weights
    bound = {
        "reward_tilt": w.tilt,
        "reward_margin": w.margin * w.margin_threshold,
        "reward_sway": w.sway,
        "reward_effort": 4.0 * w.effort,
        "reward_progress": w.progress * 1.0,
        "reward_alive": w.alive,
        "reward_release": w.release,
        "reward_overturn": w.overturn,
        "reward_success": w.success,
    }
    rng = np.random.default_rng(0)
    for seed in range(3):
        env.reset(seed=seed)
        for _k in range(60):
            a = np.sign(rng.uniform(-1, 1, env.action_space.shape))
            if a.shape[0] == 5:
                a[4] = -1.0
            _, r, term, trunc, info = env.step(a)
            # every term the task reports has a bound here (a new term cannot slip past)
            terms = {k for k in info if k.startswith("reward_")}
            assert terms == {f"reward_{n}" for n in env.unwrapped.task.reward_names} and terms <= set(bound)
            for name in terms:
                assert abs(info[name]) <= bound[name] + 1e-12, (name, info[name], bound[name])
            if term or trunc:
                break


def test_the_terminal_state_is_absorbing_and_one_off_terms_come_once():
    """After termination a v1 step runs no physics and returns reward 0, terminated again, the
    same observation (Gymnasium leaves it undefined; v0 charged the overturn again each step)."""
    env = gym.make("CraneRecover-v1").unwrapped
    a = np.array([0, 0, 0, 0, -1.0])  # doing nothing: most Recover scenarios overturn
    for seed in SEEDS:
        env.reset(seed=seed)
        for _ in range(300):
            obs, r, term, _, info = env.step(a)
            if term:
                break
        if term:
            break
    assert term and info["overturned"] and info["reward_overturn"] == -env.weights.overturn
    t = env.sim.t
    for _ in range(3):
        obs2, r2, term2, trunc2, info2 = env.step(a)
        assert (r2, term2, trunc2) == (0.0, True, False) and info2["after_termination"]
        assert all(info2[f"reward_{k}"] == 0.0 for k in env.task.reward_names)
        np.testing.assert_array_equal(obs2, obs)
        assert env.sim.t == t
    env.reset(seed=seed)
    _, _, term3, _, info3 = env.step(np.zeros(5))
    assert not term3 and info3["after_termination"] is False


@pytest.mark.parametrize("difficulty", DIFFICULTIES)
def test_pads_draw_steel_friction_and_the_wheels_the_papers_levels(difficulty):
    """The drawn scenario's pads (the four outriggers) have steel friction, its wheels one of the
    paper's levels, and its slope is one the pads hold; and the simulated model is that
    scenario's: each support carries its (mu_s, mu_c) in the model and in the packed LuGre
    rows (both axes), and the gravity vector is tilted by the scenario's slope towards its
    downhill azimuth."""
    env = gym.make("CraneRecover-v1", difficulty=difficulty).unwrapped
    levels = {(0.9, 0.7), (0.1, 0.06), (0.08, 0.03)}
    for seed in range(4):
        env.reset(seed=seed)
        sc = env.scenario
        f = sc.friction
        assert PAD_FRICTION[0] <= f[0][0] <= PAD_FRICTION[1] and len(set(f[:4])) == 1
        assert f[0][1] == pytest.approx(f[0][0] * 0.7 / 0.9)
        assert f[4] in levels and len(set(f[4:])) == 1
        # the site slope is what the pads hold with a margin
        assert math.tan(sc.slope) <= 0.5 * f[0][1] + 1e-12
        # the model simulated is the scenario's, support by support (pads first, then wheels)
        model = env.sim.model
        assert [s.kind for s in model.supports] == ["outrigger"] * 4 + ["wheel"] * 4
        assert [(s.friction.mu_s, s.friction.mu_c) for s in model.supports] == list(f), seed
        lugre = env.sim.params.lugre
        for axis in (0, 1):
            np.testing.assert_array_equal(lugre[:8, axis, :2], np.array(f), err_msg=f"packed LuGre, axis {axis}")
        assert (model.gravity.slope, model.gravity.downhill) == (sc.slope, sc.downhill), seed
        g = env.sim.params.gravity
        assert sc.slope > 0.0, "a draw with a slope, so that the gravity's tilt can show"
        assert math.atan2(math.hypot(g[0], g[1]), -g[2]) == pytest.approx(sc.slope, rel=1e-12), seed
        azimuth = math.atan2(g[1], g[0]) - sc.downhill
        assert abs((azimuth + math.pi) % (2 * math.pi) - math.pi) < 1e-9, seed


def test_difficulties_order_the_load_and_the_failure_depth():
    r = {d: gym.make("CraneRecover-v1", difficulty=d).unwrapped.ranges for d in DIFFICULTIES}
    assert r["easy"].load_fraction[1] <= r["standard"].load_fraction[1] <= r["hard"].load_fraction[1]
    assert r["easy"].failure_depth[0] <= r["standard"].failure_depth[0] <= r["hard"].failure_depth[0]
    assert gym.make("CraneLift-v1", difficulty="easy").unwrapped.ranges.failure_probability == 0.0
    with pytest.raises(ValueError, match="difficulty"):
        gym.make("CraneRecover-v1", difficulty="extreme")
    with pytest.raises(ValueError, match="difficulty"):
        gym.make("CraneRecover-v0", difficulty="hard")  # v0 has one set of ranges


def test_hard_recover_draws_loads_nearer_the_limit():
    """The payload is capped at max_payload (6 t): over the standard poses the cap binds in about
    half the draws, so hard's poses are the longer radii where its higher fraction shows."""
    share, capped = {}, {}
    for d in ("standard", "hard"):
        env = gym.make("CraneRecover-v1", difficulty=d).unwrapped
        fr, cap = [], 0
        for seed in range(30000, 30030):
            env.reset(seed=seed)
            sc = env.scenario
            cap += sc.payload >= env.ranges.max_payload - 1e-9
            fr.append(sc.payload / env.sim.static_payload_limit(sc.swing, sc.elevation, sc.telescope, sc.rope))
        share[d], capped[d] = float(np.mean(fr)), cap
    assert capped["hard"] <= 0.5 * capped["standard"], capped
    assert share["hard"] > share["standard"] + 0.05, share


@pytest.mark.parametrize(
    "env_id, ranges",
    [
        ("CraneLift-v1", {"target_height": (30.0, 30.0)}),
        ("CraneLift-v1", {"elevation_deg": (78.0, 78.0)}),
        ("CraneRecover-v1", {"rope": (28.0, 30.0), "elevation_deg": (25.0, 25.0)}),
        ("CraneRecover-v1", {"elevation_deg": (0.0, 0.0)}),
    ],
)
def test_ranges_that_cannot_give_an_episode_are_refused_at_construction(env_id, ranges):
    """Values inside ScenarioRanges' own bounds whose combination gives no start (no target, a
    hook below the ground, no payload): ValueError when the env is made, naming the fields to
    check, not NaN targets or an error at some later reset."""
    with pytest.raises(ValueError, match="elevation_deg") as e:
        gym.make(env_id, ranges=ranges)
    assert "cannot give an episode" in str(e.value)


def test_pad_friction_is_validated():
    with pytest.raises(ValueError, match="pad_friction"):
        ScenarioRanges(pad_friction=(0.7, 0.4))
    with pytest.raises(ValueError, match="pad_friction"):
        ScenarioRanges(pad_friction=(0.0, 0.4))


def _documented_extremes():
    """Each ScenarioRanges field at each end of the bounds ScenarioRanges itself documents
    (its validation), one field at a time over the task's v1 ranges."""
    ends = {
        "elevation_deg": (0.0, 78.0),
        "telescope": (9.5, 19.0),
        "rope": (1.0, 30.0),
        "load_fraction": (0.0, 1.5),
        "max_payload": (0.0, 6000.0),
        "failure_probability": (0.0, 1.0),
        "failure_time": (0.0, 30.0),
        "failure_depth": (0.0, 5.0),
        "failure_scale": (1e-3, 10.0),
        "failure_shape": (0.5, 10.0),
        "slope_deg": (0.0, 10.0),
        "pad_friction": (0.05, 1.5),
        "target_radius": (0.0, 30.0),
        "target_height": (0.0, 30.0),
        "moving_probability": (0.0, 1.0),
        "moving_voltage": (0.0, 10.0),
    }
    for name, (lo, hi) in ends.items():
        for v in (lo, hi):
            yield name, (v if name.endswith(("probability", "max_payload")) else (v, v))


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["CraneLift-v1", "CraneRecover-v1"])
def test_every_documented_range_value_gives_a_valid_episode_or_a_clear_error(env_id):
    """Adversarial ranges: each field at each end of its documented bounds. Either the env is
    refused when made (ValueError naming a field of ScenarioRanges) or every episode starts and
    steps with finite observations and rewards (a numerical failure only as info["sim_error"])."""
    refused = []
    for name, value in _documented_extremes():
        try:
            env = gym.make(env_id, ranges={name: value})
        except ValueError as e:
            assert "cannot give an episode" in str(e) and name in str(e), (name, value, str(e))
            refused.append((name, value))
            continue
        rng = np.random.default_rng(0)
        for seed in range(2):
            obs, info = env.reset(seed=seed)
            assert np.all(np.isfinite(obs)), (name, value)
            for _ in range(5):
                obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
                assert np.all(np.isfinite(obs)) and math.isfinite(r), (name, value, info["sim_error"])
                if term or trunc:
                    break
    # what cannot give an episode: no elevation or no payload (and a rope as long as the range
    # allows), and in Lift the ends of the target's ranges and the boom upright
    expected = [("elevation_deg", (0.0, 0.0)), ("rope", (30.0, 30.0)), ("load_fraction", (0.0, 0.0))]
    expected += [("max_payload", 0.0)]
    if env_id == "CraneLift-v1":
        expected += [("elevation_deg", (78.0, 78.0))]
        expected += [(f, (v, v)) for f in ("target_radius", "target_height") for v in (0.0, 30.0)]
    assert sorted(refused) == sorted(expected)


def test_the_release_lever_acts_past_half_travel_at_v1():
    """v1 drops the payload only for action[4] > 0.5 (a policy's exploration noise around 0 does
    not drop it); v0 for action[4] > 0."""
    for env_id, below, above in (("CraneRecover-v1", 0.45, 0.55), ("CraneRecover-v0", -0.05, 0.05)):
        env = gym.make(env_id).unwrapped
        env.reset(seed=0)
        _, _, _, _, info = env.step(np.array([0, 0, 0, 0, below]))
        assert not info["payload_released"], env_id
        _, _, _, _, info = env.step(np.array([0, 0, 0, 0, above]))
        assert info["payload_released"] and info["reward_release"] == -env.weights.release, env_id
