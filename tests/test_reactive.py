"""Reactive responses to a ground failure (agents/reactive.py) and their demonstrations as a
residual's corrections (``Demonstrations.for_residual``, ``train.py --residual --demos``)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401
from agents.demonstrations import collect, load_records
from agents.oracle import rollout
from agents.policies import make_policy
from agents.reactive import ReactiveResponse, run_reactive, solve

ENV = "CraneLift-v1"
#: half the scenarios with a ground failure (the demonstrations' draw)
KW = {"ranges": {"failure_probability": 0.5}}
#: demonstration seeds with a ground failure: lift-sequenced overturns in the first (a timed
#: response saves it), reaches the target in the second
OVERTURNS, KEEPS = 50038, 50002


@pytest.fixture(scope="module")
def env():
    e = gym.make(ENV, **KW)
    yield e
    e.close()


def test_tilt_trigger_is_armed_only_from_the_failure(env):
    """With a tilt threshold below any tilt the crane has, the response still waits for the
    failure time: before it every action is the base operator's, from it on the levers'."""
    u = env.unwrapped
    _, info = env.reset(seed=KEEPS)
    sc = info["scenario"]
    assert sc.failure_support >= 0
    _, base_actions = rollout(env, sc, make_policy("lift-sequenced", u))
    op = ReactiveResponse(u, 1e-3, None, {1: 0.5}, make_policy("lift-sequenced", u), armed_time=sc.failure_time)
    _, actions = rollout(env, sc, op)
    k_fail = math.ceil((sc.failure_time - float(info["time"])) / u.dt - 1e-9)
    np.testing.assert_array_equal(actions[:k_fail], base_actions[:k_fail])
    np.testing.assert_array_equal(actions[k_fail + 1 :], np.tile([0.0, 0.5, 0.0, 0.0], (len(actions) - k_fail - 1, 1)))


def test_a_reaction_saves_what_the_base_overturns_and_replays(env):
    rec = solve(ENV, OVERTURNS, KW)
    assert rec["base_class"] == "overturned" and rec["ground_failed"]
    assert rec["saved"] and rec["best"].startswith("lift-sequenced>") and rec["replay_exact"]
    o, _ = rollout(env, None, actions=np.asarray(rec["actions"], np.float32), seed=OVERTURNS)
    assert not o.overturned
    # where the base operator lifts through the failure it is kept as it is
    keep = solve(ENV, KEEPS, KW)
    assert keep["best"] == "lift-sequenced" and keep["success"] and keep["rollouts"] == 2


def test_residual_demonstrations_reproduce_the_demonstrated_actions(tmp_path):
    """The residual's pairs replayed through ResidualAction apply the demonstrated actions
    (scale 2: every correction is inside the clip) and see the observations the pairs hold."""
    from agents.residual import ResidualAction

    folder = str(tmp_path / "reactive")
    run_reactive(ENV, [OVERTURNS], KW, folder=folder)
    demos = collect(load_records(folder))
    res = demos.for_residual({"base": "lift-sequenced", "scale": 2.0})
    assert res.residual == {"base": "lift-sequenced", "scale": 2.0, "limited": False}
    assert res.obs.shape == (len(demos.obs), demos.obs.shape[1] + 4) and res.actions.shape == demos.actions.shape
    assert np.abs(res.actions).max() <= 1.0
    env = ResidualAction(gym.make(ENV, **KW), base="lift-sequenced", scale=2.0)
    obs, _ = env.reset(seed=OVERTURNS)
    n = 0
    for k in range(len(res.obs)):
        np.testing.assert_allclose(obs, res.obs[k], atol=1e-5)
        obs, _, term, trunc, info = env.step(res.actions[k])
        np.testing.assert_allclose(info["applied_action"], demos.actions[k], atol=1e-6)
        n += 1
        if term or trunc:
            break
    assert n == len(res.obs) and not info["overturned"]
    env.close()
    with pytest.raises(ValueError, match="already"):
        res.for_residual({"base": "lift-sequenced"})
    with pytest.raises(ValueError, match="limited"):
        demos.for_residual({"base": "lift-sequenced", "limited": True})
    # saved and loaded with its residual
    p = str(tmp_path / "r.npz")
    res.save(p)
    from agents.demonstrations import Demonstrations

    assert Demonstrations.load(p).residual == res.residual


def test_check_lift_failures_finds_a_reaction_where_lift_sequenced_overturns(benchmark_script):
    """benchmarks/check_lift_failures.py on test seed 20124 (the ground fails at 4.4 s):
    lift-sequenced overturns, a tilt-triggered reaction keeps the crane upright, and the CEM
    after the failure runs its population within the budget."""
    from agents.oracle import OracleSettings

    mod = benchmark_script("check_lift_failures")
    (row,) = mod.run([20124], cem=False)
    assert row["lift-sequenced"] == "overturned"
    assert row["tilt"].startswith("upright") and row["at failure"].startswith("upright")
    env = gym.make(ENV)
    _, info = env.reset(seed=20124)
    sc = info["scenario"]
    _, seq = rollout(env, sc, make_policy("lift-sequenced", env.unwrapped))
    klass, n, peak = mod.reactive_cem(
        env, sc, seq, float(info["time"]), OracleSettings(population=3, iterations=1, elites=1)
    )
    # its seeded population of 3 (one iteration, the mean first: lift-sequenced's own levers
    # after the failure) overturns here too, the peak tilt past the env's limit; the full
    # search's saves are check_lift_failures.py's (README)
    assert n == 3 and klass == 0
    assert peak > math.degrees(env.unwrapped.tilt_limit)
    env.close()
