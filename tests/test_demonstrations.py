"""Demonstrations from the oracle and behaviour cloning (agents/demonstrations.py,
``train.py --demos``): the pairs replay the oracle's saves, the cloned policy fits them and
acts like the oracle on them, train.py's warm start writes its model and refuses bad input."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from agents.demonstrations import Demonstrations, behaviour_clone, collect, load_records
from agents.oracle import OracleSettings, run_oracle

ENV = "CraneRecover-v1"
TINY = OracleSettings(thresholds_deg=(5.0,), time_offsets=(0.0,), levels=(1.0,), population=3, iterations=1, elites=1)
SEEDS = [50000, 50001, 50003]


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    cache = str(tmp_path_factory.mktemp("oracle"))
    run_oracle(ENV, SEEDS, settings=TINY, cache_dir=cache)
    return cache


@pytest.fixture(scope="module")
def demos(folder):
    return collect(load_records(folder))


def test_pairs_replay_the_oracles_saves(folder, demos):
    records = load_records(folder)
    assert [r["seed"] for r in records] == SEEDS
    saved = [r for r in records if r["saved"]]
    assert saved, "the tiny search saves none of the seeds: pick others"
    assert list(demos.seeds) == [r["seed"] for r in saved]
    for k, rec in enumerate(saved):
        rows = demos.episode == k
        # one pair per step the oracle played, its actions exactly (clipped to the space)
        assert rows.sum() == rec["outcome"]["steps"]
        np.testing.assert_array_equal(demos.actions[rows], np.clip(np.asarray(rec["actions"], np.float32), -1, 1))
    assert np.isfinite(demos.obs).all()


def test_save_and_load_round_trip(demos, tmp_path):
    p = str(tmp_path / "d.npz")
    demos.save(p)
    back = Demonstrations.load(p)
    assert back.env_id == ENV and back.env_kwargs == demos.env_kwargs == {}
    for name in ("obs", "actions", "episode", "seeds", "classes"):
        np.testing.assert_array_equal(getattr(back, name), getattr(demos, name))


def test_cloning_fits_the_demonstrations(demos):
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import crane_env  # noqa: F401

    venv = VecNormalize(DummyVecEnv([lambda: gym.make(ENV)]))
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, seed=0, device="cpu")
    report = behaviour_clone(model, demos, epochs=25, seed=0, holdout=0.0)
    loss = report["loss"]["train"]
    assert loss[-1] < 0.2 * loss[0]
    # the statistics were set from the demonstrations, and the deterministic policy acts like them
    np.testing.assert_allclose(venv.obs_rms.mean, demos.obs.astype(np.float64).mean(axis=0))
    acts, _ = model.predict(venv.normalize_obs(demos.obs), deterministic=True)
    assert np.mean((acts - demos.actions) ** 2) < 0.2 * loss[0]
    venv.close()


def test_records_keep_their_env_kwargs_and_mixed_runs_are_refused(folder, tmp_path):
    """The records' env kwargs come from their cache key (a hard-difficulty run replays on hard),
    and a parent folder holding two oracle runs of different keys is refused."""
    hard = str(tmp_path / "hard")
    run_oracle(ENV, SEEDS[:1], env_kwargs={"difficulty": "hard"}, settings=TINY, cache_dir=hard)
    recs = load_records(hard)
    assert recs[0]["env_kwargs"] == {"difficulty": "hard"}
    assert recs[0]["saved"], "seed 50000 (hard) is no longer saved by the tiny search: pick another"
    assert collect(recs).env_kwargs == {"difficulty": "hard"}
    import shutil

    both = tmp_path / "both"
    shutil.copytree(folder, both / "standard")
    shutil.copytree(hard, both / "hard")
    with pytest.raises(ValueError, match="different keys"):
        load_records(str(both))


def test_bad_demonstrations_are_refused(tmp_path, demos):
    with pytest.raises(ValueError, match="not a folder"):
        load_records(str(tmp_path / "missing"))
    with pytest.raises(ValueError, match="no oracle records"):
        load_records(str(tmp_path))
    with pytest.raises(ValueError, match="same length"):
        Demonstrations(ENV, {}, demos.obs, demos.actions[:-1], demos.episode, demos.seeds, demos.classes)


@pytest.mark.slow
def test_train_py_warm_starts_from_demonstrations(demos, tmp_path):
    from agents.train_cli import build_parser
    from agents.training import prepare, train

    npz = str(tmp_path / "d.npz")
    demos.save(npz)
    common = ["--env", ENV, "--timesteps", "256", "--n-envs", "1", "--eval-freq", "0", "--checkpoint-freq", "0"]
    common += ["--hyperparams", "n_steps:128", "batch_size:64", "--no-progress", "--out", str(tmp_path / "runs")]
    args = build_parser().parse_args([*common, "--demos", npz, "--bc-epochs", "2"])
    summary = train(args)
    run = summary["run_dir"]
    for name in ("bc_model.zip", "bc_model_vecnormalize.pkl", "bc.json", "model.zip"):
        assert os.path.isfile(os.path.join(run, name)), name
    with open(os.path.join(run, "bc.json")) as f:
        assert json.load(f)["pairs"] == len(demos.obs)
    # with --residual the pairs become the corrections to the base operator's actions
    res = train(build_parser().parse_args([*common, "--demos", npz, "--bc-epochs", "1", "--residual", "stop"]))
    with open(os.path.join(res["run_dir"], "bc.json")) as f:
        assert json.load(f)["pairs"] == len(demos.obs)
    # pairs of one residual are refused for another
    npz_res = str(tmp_path / "res.npz")
    demos.for_residual({"base": "stop", "scale": 0.5}).save(npz_res)
    other_res = build_parser().parse_args([*common, "--demos", npz_res, "--residual", "raise-boom"])
    with pytest.raises(ValueError, match="residual"):
        prepare(other_res)
    # the demonstrations must be of the run's env, and only for PPO / A2C
    bad = build_parser().parse_args([*common, "--demos", npz, "--algo", "sac"])
    with pytest.raises(ValueError, match="--demos"):
        prepare(bad)
    other = build_parser().parse_args([*common, "--demos", npz, "--env", "CraneRecover-v0"])
    with pytest.raises(ValueError, match="--demos"):
        prepare(other)
    # and with the env kwargs they were played with
    kw = build_parser().parse_args([*common, "--demos", npz, "--env-kwargs", "difficulty:hard"])
    with pytest.raises(ValueError, match="env kwargs"):
        prepare(kw)
