"""The batched vector envs, the wrappers and the policies against Gymnasium's and SB3's own
contracts, adversarially: each test is a defect an adversarial review found (2026-12-24),
fixed, checked beside Gymnasium's SyncVectorEnv or SB3's DummyVecEnv where they define the
behaviour."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401 - registers the ids
from agents.policies import make_policy
from crane_env.envs.vector import CraneSB3VecEnv
from crane_env.wrappers import SafetyGymnasiumEnv

KEEP = np.array([0.0, 0.0, 0.0, 0.0, -1.0])


def test_policies_build_from_every_kind_of_vector_env_and_act_on_its_batches():
    """make_policy on a vector env used to say "not a crane env" (scripted operators) or "a model
    trained for another env" (an SB3 model on a Gymnasium vector env, whose spaces are batched)."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    kinds = (
        gym.make_vec("CraneRecover-v1", num_envs=2),
        gym.make_vec("CraneRecover-v1", num_envs=2, vectorization_mode="sync"),
        CraneSB3VecEnv("CraneRecover-v1", 2),
        VecNormalize(DummyVecEnv([lambda: gym.make("CraneRecover-v1")] * 2)),
    )
    single = gym.make("CraneRecover-v1")
    obs0, _ = single.reset(seed=0)
    single.step(KEEP)  # a second, different observation: the rows must not mix
    obs1, *_ = single.step(np.array([1.0, -1.0, 0.5, 0.0, -1.0]))
    assert not np.array_equal(obs0, obs1)
    for v in kinds:
        obs = np.stack([obs0, obs1])
        for name in ("stop", "drop-load", "agents/pretrained/CraneRecover-v1"):
            a, _ = make_policy(name, v).predict(obs, deterministic=True)
            b, _ = make_policy(name, single).predict(obs, deterministic=True)
            assert a.shape == (2, 5), (type(v).__name__, name)
            np.testing.assert_array_equal(a, b)
        v.close()
    lift = gym.make_vec("CraneLift-v1", num_envs=2)
    assert make_policy("lift-guarded-slew", lift).predict(lift.reset(seed=0)[0])[0].shape == (2, 4)
    lift.close()


def _batched_and_sync(num_envs: int, max_episode_steps: int):
    """(name, env) of the batched vector env and Gymnasium's SyncVectorEnv on the same id."""
    return tuple(
        (mode, gym.make_vec("CraneRecover-v1", num_envs=num_envs, max_episode_steps=max_episode_steps, **kw))
        for mode, kw in (("batched", {}), ("sync", {"vectorization_mode": "sync"}))
    )


def test_reset_through_call_or_env_method_restarts_the_time_limit():
    """call("reset") / env_method("reset") reset the sub-env but left the batch's step counter,
    so the next episode was truncated after 5 steps where Gymnasium's and SB3's give 15."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    act = KEEP[None]
    ends = {}
    for name, e in _batched_and_sync(1, 15):
        e.reset(seed=0)
        for _ in range(10):
            e.step(act)
        ((obs, _info),) = e.call("reset", seed=5)
        ends[name] = next(k for k in range(1, 30) if e.step(act)[3][0])
        assert np.array_equal(obs, e.call("reset", seed=5)[0][0])
        e.close()
    assert ends == {"batched": 15, "sync": 15}
    # with an autoreset pending (the episode just truncated) the next step still autoresets, as in Sync
    steps = {}
    for name, e in _batched_and_sync(2, 3):
        e.reset(seed=0)
        for _ in range(3):
            e.step(np.tile(KEEP, (2, 1)))
        e.call("reset", seed=9)
        steps[name] = [e.step(np.tile(KEEP, (2, 1))) for _ in range(4)]
        e.close()
    for (oa, ra, ta, ua, _), (ob, rb, tb, ub, _) in zip(steps["batched"], steps["sync"], strict=True):
        np.testing.assert_array_equal(oa, ob)
        np.testing.assert_array_equal(ra, rb)
        np.testing.assert_array_equal(ta, tb)
        np.testing.assert_array_equal(ua, ub)
    for name, e in (
        ("sb3", CraneSB3VecEnv("CraneRecover-v1", 1, env_kwargs={"max_episode_steps": 15})),
        ("dummy", DummyVecEnv([lambda: gym.wrappers.TimeLimit(gym.make("CraneRecover-v1").unwrapped, 15)])),
    ):
        e.seed(0)
        e.reset()
        for _ in range(10):
            e.step(act)
        e.env_method("reset", seed=5)
        ends[name] = next(k for k in range(1, 30) if e.step(act)[2][0])
        e.close()
    assert ends["sb3"] == ends["dummy"] == 15


def test_the_batched_envs_attributes_seeds_and_metadata_follow_their_references():
    from stable_baselines3.common.vec_env import DummyVecEnv

    a = gym.make_vec("CraneRecover-v1", num_envs=2)
    with pytest.raises(ValueError, match="num_envs"):
        a.set_attr("bar", [1, 2, 3])  # wrong count: nothing set
    assert not any(hasattr(e, "bar") for e in a.envs)
    a.reset(seed=7)
    assert a.np_random_seed == (7, 8)  # the sub-envs', as SyncVectorEnv gives them
    a.close()
    kw = {"render_mode": "rgb_array"}
    c = CraneSB3VecEnv("CraneRecover-v1", 2, env_kwargs=kw)
    d = DummyVecEnv([lambda: gym.make("CraneRecover-v1", **kw)] * 2)
    assert c.metadata["render_fps"] == d.metadata["render_fps"] == 10  # VecVideoRecorder's frame rate
    seeds = c.seed(None)
    assert all(isinstance(s, int) for s in seeds) and seeds[1] == seeds[0] + 1  # drawn, as SB3 draws them
    c.close()


def test_object_actions_of_real_numbers_and_an_autoresetting_envs_ignored_row_are_taken():
    """Sync and Dummy take both: an object array of real numbers (the single env does too), and
    anything in the row of an env whose step is its next-step autoreset (the row is ignored)."""
    a = gym.make_vec("CraneRecover-v1", num_envs=2, max_episode_steps=2)
    b = gym.make_vec("CraneRecover-v1", num_envs=2, vectorization_mode="sync", max_episode_steps=2)
    for e in (a, b):
        e.reset(seed=0)
    for k in range(3):
        act = np.tile(KEEP, (2, 1)).astype(object)
        if k == 2:  # both truncated at the last step: this step resets them and ignores the rows
            act[0, 0] = np.nan
        ra, rb = a.step(act), b.step(act)
        np.testing.assert_array_equal(ra[0], rb[0])
        np.testing.assert_array_equal(ra[3], rb[3])
    with pytest.raises(ValueError, match="finite"):
        a.step(act)  # a stepping row must be finite
    with pytest.raises(ValueError, match="real numbers"):
        a.step(np.full((2, 5), "x", dtype=object))
    for e in (a, b):
        e.close()


def test_scripted_predict_refuses_what_it_cannot_read():
    """A 3-D observation got a wrong count, a 0-d one and a long episode_start an IndexError, a
    short episode_start was ignored (a latched guard's trigger leaked into the next episode),
    and a NaN observation gave NaN actions."""
    env = gym.make("CraneLift-v1")
    p = make_policy("lift-guarded", env)
    o, _ = env.reset(seed=0)
    pair = np.stack([o, o])
    for obs, kw, says in (
        (o[None, None], {}, r"got shape \(1, 1, 46\)"),
        (np.float32(1), {}, r"got shape \(\)"),
        (pair, {"episode_start": np.ones(3, bool)}, "one flag per observation row"),
        (pair, {"episode_start": np.ones(1, bool)}, "one flag per observation row"),
        (np.full_like(o, np.nan), {}, "finite"),
    ):
        with pytest.raises(ValueError, match=says):
            p.predict(obs, **kw)
    assert p.predict(pair, episode_start=np.ones(2, bool))[0].shape == (2, 4)


def test_the_safety_wrapper_names_a_missing_cost_at_reset_before_any_step():
    e = SafetyGymnasiumEnv(gym.make("CraneRecover-v1"), cost_key="costs")
    with pytest.raises(KeyError, match="no 'costs'"):
        e.reset(seed=0)  # it used to raise only at the first step, after the env had moved
    ok = SafetyGymnasiumEnv(gym.make("CraneRecover-v1"))
    ok.reset(seed=0)
    assert len(ok.step(KEEP)) == 6
