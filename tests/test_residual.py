"""Residual operators (agents.residual): the wrapper, the policy, train.py --residual."""

import glob
import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import yaml

import crane_env  # noqa: F401
from agents import make_policy
from agents.residual import ResidualAction, ResidualPolicy, check_residual

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SEED = 10_003


def _episode(env, act, steps=60):
    """(observations, rewards) of ``steps`` steps from reset(seed=SEED) with act(obs)."""
    obs, _ = env.reset(seed=SEED)
    out, rewards = [obs], []
    for _ in range(steps):
        obs, r, term, trunc, _ = env.step(act(obs))
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards)


def test_zero_correction_is_the_base_operator_bit_for_bit():
    env = gym.make("CraneLift-v0")
    base = make_policy("lift", env)
    obs_base, r_base = _episode(env, lambda o: base.predict(o)[0])
    wrapped = ResidualAction(gym.make("CraneLift-v0"), base="lift", scale=0.5)
    n = env.observation_space.shape[0]
    assert wrapped.observation_space.shape == (n + 4,)
    obs_res, r_res = _episode(wrapped, lambda o: np.zeros(4, np.float32))
    np.testing.assert_array_equal(obs_res[:, :n], obs_base)
    np.testing.assert_array_equal(r_res, r_base)
    assert np.any(obs_res[:, n:] != 0.0)  # the base action is observed


def test_limited_zero_correction_is_the_limited_operator_bit_for_bit():
    """With ``limited`` the sum passes the load-chart limiter: a zero correction on ``lift`` is
    ``lift-limited``, the limiter's blocks included (payloads of 88-95 % of the static limit,
    so that it blocks)."""
    from crane_env.envs.scenario import ScenarioRanges

    heavy = ScenarioRanges(load_fraction=(0.88, 0.95))
    env = gym.make("CraneLift-v0", ranges=heavy)
    base = make_policy("lift-limited", env)
    blocked = []

    def limited(o):
        a, _ = base.predict(o)
        blocked.append(base.blocked[0])
        return a

    obs_base, r_base = _episode(env, limited, steps=120)
    assert sum(blocked) > 10  # on this scenario the limiter blocks motions
    wrapped = ResidualAction(gym.make("CraneLift-v0", ranges=heavy), base="lift", scale=0.5, limited=True)
    obs_res, r_res = _episode(wrapped, lambda o: np.zeros(4, np.float32), steps=120)
    n = env.observation_space.shape[0]
    np.testing.assert_array_equal(obs_res[:, :n], obs_base)
    np.testing.assert_array_equal(r_res, r_base)


def test_correction_is_scaled_added_and_clipped():
    env = ResidualAction(gym.make("CraneLift-v0"), base="lift", scale=0.5)
    obs, _ = env.reset(seed=SEED)
    b = obs[-4:].copy()
    a = np.array([1.0, -1.0, 0.4, 3.0], np.float32)  # beyond 1: clipped to 1 first
    _, _, _, _, info = env.step(a)
    np.testing.assert_array_equal(info["base_action"], b)
    expected = np.clip(b + 0.5 * np.clip(a, -1, 1), -1, 1)
    np.testing.assert_allclose(info["applied_action"], expected, atol=1e-7)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0, 0, 0], np.float32))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(5, np.float32))


def test_reset_clears_the_base_operators_memory():
    """The base operator's phase memory starts afresh every episode: the same scenario twice
    gives the same trajectory."""
    env = ResidualAction(gym.make("CraneLift-v0"), base="lift")
    first, _ = _episode(env, lambda o: np.zeros(4, np.float32), steps=40)
    second, _ = _episode(env, lambda o: np.zeros(4, np.float32), steps=40)
    np.testing.assert_array_equal(first, second)


@pytest.mark.parametrize(
    "bad, message",
    [({"base": "lfit"}, "scripted operator"), ({"base": "lift", "scale": 0.0}, "scale"), (3, "name")],
)
def test_bad_residual_config_fails_clearly(bad, message):
    with pytest.raises(ValueError, match=message):
        check_residual(bad)


@pytest.mark.slow  # trains through train.py in a subprocess (~10 s)
def test_train_residual_end_to_end_and_the_model_loads_as_a_residual_policy(tmp_path):
    r = subprocess.run(
        [
            sys.executable,
            "train.py",
            "--env",
            "CraneLift-v0",
            "--residual",
            "lift",
            "--residual-scale",
            "0.3",
            "--timesteps",
            "128",
            "--n-envs",
            "1",
            "--hyperparams",
            "n_steps:64",
            "batch_size:32",
            "n_epochs:1",
            "--eval-freq",
            "0",
            "--checkpoint-freq",
            "0",
            "--out",
            str(tmp_path),
            "--no-progress",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    (run,) = glob.glob(str(tmp_path / "CraneLift-v0" / "ppo_s0_*"))
    cfg = yaml.safe_load(open(os.path.join(run, "config.yml")))
    assert cfg["CraneLift-v0"]["residual"] == {"base": "lift", "scale": 0.3, "limited": False}
    env = gym.make("CraneLift-v0")
    pol = make_policy(os.path.join(run, "model.zip"), env)
    assert isinstance(pol, ResidualPolicy) and pol.scale == 0.3 and pol.base_name == "lift"
    obs, _ = env.reset(seed=SEED)
    a, _ = pol.predict(obs)
    assert a.shape == (4,) and env.action_space.contains(a)
    batch, _ = pol.predict(np.stack([obs, obs]), episode_start=np.array([True, True]))
    assert batch.shape == (2, 4)
    # float32 rows of one batched matmul: the BLAS may take another kernel path for each row
    # (CI saw 7e-10 apart), so equal to float32 precision, not bit for bit
    np.testing.assert_allclose(batch[0], batch[1], rtol=1e-5, atol=1e-6)
