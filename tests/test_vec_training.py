"""train.py's batched env (agents.training.make_env(vec_env="batched"), agents.vec_wrappers):
every env's transitions, episode safety statistics and residual augmentation are those of the
SubprocVecEnv of per-env wrappers, bit for bit; the episode returns to SB3's rounding (VecMonitor
sums float32 rewards, Monitor float64 ones rounded to 6 decimals)."""

from __future__ import annotations

import numpy as np
import pytest

from agents.training import make_env


def _rollout(venv, n_steps: int, seed: int = 3):
    rng = np.random.default_rng(seed)
    obs = [venv.reset()]
    rews, dones, safety, extra = [], [], [], []
    for _ in range(n_steps):
        a = rng.uniform(-1, 1, (venv.num_envs,) + venv.action_space.shape).astype(np.float32)
        if a.shape[1] == 5:
            a[:, 4] = np.where(rng.random(venv.num_envs) < 0.05, 1.0, -1.0)
        o, r, d, infos = venv.step(a)
        obs.append(o)
        rews.append(r)
        dones.append(d)
        for i, info in enumerate(infos):
            if "episode_safety" in info:
                safety.append((i, info["episode_safety"], info["episode"]["r"], info["terminal_observation"]))
            if "applied_action" in info:
                extra.append(info["applied_action"])
    venv.close()
    return np.array(obs), np.array(rews), np.array(dones), safety, extra


@pytest.mark.slow
@pytest.mark.parametrize(
    "env_id, residual",
    [("CraneRecover-v1", None), ("CraneLift-v1", {"base": "lift", "scale": 0.5, "limited": True})],
)
def test_batched_training_env_matches_subproc(env_id, residual):
    # short episodes: some end in the window (the residual's through its time limit, so its
    # wrapper's terminal observation and restart are compared too)
    kw = {"control_period": 0.5} if residual is None else {"max_episode_steps": 15}
    n = 60 if residual is None else 40
    a = _rollout(make_env(env_id, 2, seed=11, residual=residual, env_kwargs=kw, vec_env="batched"), n)
    b = _rollout(make_env(env_id, 2, seed=11, residual=residual, env_kwargs=kw, vec_env="subproc"), n)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    np.testing.assert_array_equal(a[2], b[2])
    assert len(a[3]) == len(b[3])
    for (i, s, r, t), (j, s2, r2, t2) in zip(a[3], b[3]):
        assert (i, s) == (j, s2)
        # the episode return: SB3's VecMonitor sums the float32 rewards, its Monitor (in each
        # SubprocVecEnv worker) the float64 ones, rounded to 6 decimals
        assert abs(float(r) - r2) <= 1e-6 + 2e-7 * abs(r2), (r, r2)
        np.testing.assert_array_equal(t, t2)
    np.testing.assert_array_equal(np.array(a[4]), np.array(b[4]))
    assert a[3], "no episode ended within the window: the test checks no episode statistics"


def test_make_env_refuses_an_unknown_vec_env():
    with pytest.raises(ValueError, match="vec_env"):
        make_env("CraneRecover-v1", 2, vec_env="threads")


@pytest.mark.slow
def test_train_py_on_the_batched_env_evaluates_and_saves_the_best_model(tmp_path):
    """train.py with n_envs 2 on the batched env, VecNormalize and an evaluation: the evaluation
    env gets the training statistics (the wrapper chains differ: agents.train_callbacks.
    sync_normalization) and the best model is saved with them."""
    from agents.training import main

    rc = main(
        [
            "--env", "CraneRecover-v1", "--timesteps", "2048", "--n-envs", "2", "--eval-freq", "1024",
            "--eval-episodes", "1", "--checkpoint-freq", "0", "--no-progress", "--out", str(tmp_path),
            "--hyperparams", "n_steps:256", "batch_size:64",
        ]
    )  # fmt: skip
    assert rc == 0
    run = tmp_path / "CraneRecover-v1" / "ppo_s0_1"
    assert (run / "best_model.zip").exists() and (run / "best_model_vecnormalize.pkl").exists()
