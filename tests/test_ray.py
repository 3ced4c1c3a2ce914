"""Scale-out on Ray (issue 16), on a local Ray with 2 CPUs and tiny budgets: evaluate.py --ray
against the local-process path, an RLlib PPO run loaded by evaluate.py, and a Tune sweep that
is interrupted and resumed. Ray is part of the ``scale`` extra that CI installs: these run there."""

import glob
import json
import os
import signal
import subprocess
import sys
import time

import gymnasium as gym
import numpy as np
import pytest
import yaml

import crane_env  # noqa: F401
from agents import distributed, evaluation, training

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SWEEP_YML = os.path.join(ROOT, "agents", "hyperparams", "sweep_ppo_recover.yml")
PRETRAINED = os.path.join(ROOT, "agents", "pretrained", "CraneRecover-v0", "model.zip")

pytestmark = pytest.mark.slow
pytest.importorskip("ray", reason="the scale extra (pip install -e '.[scale]')")


@pytest.fixture(scope="module")
def ray_local():
    """One local Ray (2 CPUs) for the module; the CLI calls below reuse it instead of starting their own."""
    import ray

    started = distributed.init_ray(num_cpus=2)
    yield ray
    distributed.shutdown_ray(started)


def _evaluate(out, *extra, policies="no-action,drop-load," + PRETRAINED, episodes=3, env="CraneRecover-v0"):
    argv = ["--env", env, "--policies", policies, "--episodes", str(episodes)]
    argv += ["--traces", "1", "--out", str(out), *extra]
    assert evaluation.main(argv) == 0
    with open(os.path.join(out, env, "results.json")) as f:  # <out>/<env>/
        result = json.load(f)
    with open(os.path.join(out, env, "episodes.csv")) as f:
        return result["policies"], f.read(), result["env_kwargs"]


def test_ray_evaluation_is_identical_to_local_processes(ray_local, tmp_path):
    local = _evaluate(tmp_path / "local", "--workers", "2")
    ray_ = _evaluate(tmp_path / "ray", "--workers", "2", "--ray")
    assert ray_[0] == local[0]  # the summary table, every interval
    assert ray_[1] == local[1]  # every episode, in order
    assert list(ray_[0]) == ["no-action", "drop-load", "pretrained"]  # the labels, not the actors' copies
    assert ray_[0]["pretrained"]["spec"] == PRETRAINED and "pretrained," in ray_[1]


def test_ray_evaluation_passes_the_env_kwargs(ray_local, tmp_path):
    """--env-kwargs reach the actors' envs: the same numbers as local processes, other than without them."""
    kw = ["--env-kwargs", "tilt_limit_deg:8", "--policies", "no-action"]
    local = _evaluate(tmp_path / "local", "--workers", "1", *kw, episodes=2)
    ray_ = _evaluate(tmp_path / "ray", "--workers", "2", "--ray", *kw, episodes=2)
    plain = _evaluate(tmp_path / "plain", "--workers", "1", "--policies", "no-action", episodes=2)
    assert ray_ == local and ray_[2] == {"tilt_limit_deg": 8} and ray_[1] != plain[1]


def test_policy_files_travel_with_their_statistics(tmp_path):
    import io
    import shutil
    import tarfile

    rel, data = distributed._policy_files(PRETRAINED)
    names = tarfile.open(fileobj=io.BytesIO(data)).getnames()
    assert rel == "p/m/model.zip" and {"p/m/model.zip", "p/m/vecnormalize.pkl", "p/m/config.yml"} <= set(names)
    assert distributed._policy_files("no-action") is None
    # a run's best model travels with its own statistics (best_model_vecnormalize.pkl), not the final ones
    run = tmp_path / "ppo_s0_1"
    run.mkdir()
    shutil.copy(PRETRAINED, run / "best_model.zip")
    shutil.copy(os.path.join(os.path.dirname(PRETRAINED), "vecnormalize.pkl"), run / "best_model_vecnormalize.pkl")
    rel, data = distributed._policy_files(str(run / "best_model.zip"))
    names = tarfile.open(fileobj=io.BytesIO(data)).getnames()
    assert rel == "p/m/best_model.zip" and "p/m/best_model_vecnormalize.pkl" in names


def test_rllib_env_creator_seeds_each_runner_and_env_index_apart():
    from ray.rllib.env.env_context import EnvContext

    from agents import rllib_engine

    cfg = {"env_id": "CraneRecover-v0", "seed": 7, "envs_per_runner": 2}
    rllib_engine._ENVS_BUILT["n"] = 0
    seeds = []
    for worker in (1, 2):
        rllib_engine._ENVS_BUILT["n"] = 0  # a fresh env runner process
        for _ in range(2):
            env = rllib_engine.make_crane_env(EnvContext(cfg, worker_index=worker))
            seeds.append(env.first_seed)
            obs, _ = env.reset(seed=123)  # RLlib's seed is overridden on the first reset
            ref, _ = gym.make("CraneRecover-v0").reset(seed=env.first_seed)
            assert np.array_equal(obs, ref)
    assert seeds == [9, 10, 11, 12]


def test_rllib_hyperparameters_follow_sb3():
    from agents import rllib_engine

    hp = training.load_hyperparams("ppo", "CraneRecover-v0")
    rl = rllib_engine.rllib_config(hp)
    assert rl["training"]["train_batch_size_per_learner"] == hp["n_steps"] * hp["n_envs"]
    assert rl["training"]["minibatch_size"] == hp["batch_size"] and rl["training"]["lambda_"] == hp["gae_lambda"]
    assert rl["model"]["fcnet_hiddens"] == [256, 256] and not rl["model"]["vf_share_layers"]
    with pytest.raises(ValueError, match="no RLlib counterpart"):
        rllib_engine.rllib_config({**hp, "use_sde": True})
    assert rllib_engine.rllib_config({**hp, "env_kwargs": {"tilt_limit_deg": 8}}) == rl  # the env's, not RLlib's


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--algo", "sac"], "PPO only"),
        (["--residual", "stop"], "residual"),
        (["--env-kwargs", "tilt_limt_deg:8"], "tilt_limit_deg"),  # train.py's own check, with the closest name
        (["--hyperparams", "use_sde:true"], "no RLlib counterpart"),
        (["--hyperparams", "n_epochs:zero"], "n_epochs"),
        (["--env-runners", "-1"], "--env-runners"),
    ],
)
def test_rllib_arguments_are_checked_before_anything_is_made(tmp_path, capsys, extra, message):
    argv = ["--engine", "rllib", "--env", "CraneRecover-v0", "--out", str(tmp_path / "runs"), *extra]
    assert training.main(argv) == 2
    assert message in capsys.readouterr().err
    assert not os.path.exists(tmp_path / "runs")


def test_rllib_ppo_trains_and_loads_in_evaluate(ray_local, tmp_path):
    argv = ["--engine", "rllib", "--env", "CraneRecover-v0", "--timesteps", "256", "--env-runners", "2"]
    argv += [
        "--hyperparams",
        "n_steps:64",
        "n_envs:2",
        "batch_size:64",
        "n_epochs:1",
        "policy_kwargs:{net_arch: [32, 32]}",
    ]
    argv += ["--eval-freq", "128", "--eval-episodes", "1", "--checkpoint-freq", "128", "--seed", "3"]
    argv += ["--env-kwargs", "tilt_limit_deg:20", "--out", str(tmp_path / "runs"), "--no-progress"]
    assert training.main(argv) == 0
    (run,) = glob.glob(str(tmp_path / "runs" / "CraneRecover-v0" / "rllib_ppo_s3_*"))
    with open(os.path.join(run, "summary.json")) as f:
        s = json.load(f)
    assert s["engine"] == "rllib" and s["timesteps"] >= 256 and s["env_runners"] == 2
    assert s["env_kwargs"] == {"tilt_limit_deg": 20} and not s["interrupted"]
    assert os.path.isfile(os.path.join(run, "checkpoint", "rllib_checkpoint.json"))
    assert os.path.isdir(os.path.join(run, "best_checkpoint")) and glob.glob(os.path.join(run, "checkpoints", "*"))
    assert glob.glob(os.path.join(run, "tb", "**", "events.out.tfevents.*"), recursive=True)
    with open(os.path.join(run, "config.yml")) as f:
        cfg = yaml.safe_load(f)["CraneRecover-v0"]
    # an override map updates the yml's (train.py's rule): net_arch replaced, log_std_init kept
    assert cfg["policy_kwargs"] == {"net_arch": [32, 32], "log_std_init": -1.0}
    assert cfg["env_kwargs"] == {"tilt_limit_deg": 20}
    assert cfg["n_envs"] == 2  # the batch's n_envs (64 x 2 steps an update), not the CPU-capped count

    from agents import make_policy
    from agents.rllib_policy import RLlibPolicy

    env = gym.make("CraneRecover-v0")
    pol = make_policy(run, env)
    assert isinstance(pol, RLlibPolicy) and pol.obs_filter is not None and pol.obs_filter.running_stats.n > 0
    assert pol.env_kwargs == {"tilt_limit_deg": 20} and pol.path.endswith("best_checkpoint")
    obs, _ = env.reset(seed=0)
    a, _ = pol.predict(obs)
    assert env.action_space.contains(a)
    with pytest.raises(ValueError, match="another env"):
        make_policy(run, gym.make("CraneLift-v0"))
    # beside the scripted policies, on local processes and on Ray: the same numbers, the run's env kwargs
    name = os.path.basename(run)
    local = _evaluate(tmp_path / "ev_local", "--workers", "1", policies=f"no-action,{run}", episodes=1)
    ray_ = _evaluate(tmp_path / "ev_ray", "--workers", "2", "--ray", policies=f"no-action,{run}", episodes=1)
    assert local == ray_ and list(local[0]) == ["no-action", f"{name}:best"] and local[2] == {"tilt_limit_deg": 20}
    assert local[0][f"{name}:best"]["spec"] == os.path.join(run, "best_checkpoint")
    final = _evaluate(tmp_path / "ev_final", "--workers", "1", "--which", "final", policies=run, episodes=1)
    assert list(final[0]) == [f"{name}:final"]


def _sweep_spec(tmp_path, **kw):
    with open(SWEEP_YML) as f:
        spec = yaml.safe_load(f)
    spec.update(kw)
    path = tmp_path / "sweep.yml"
    with open(path, "w") as f:
        yaml.safe_dump(spec, f)
    return str(path)


def test_sweep_spec_variants_and_errors(tmp_path):
    from agents import sweep

    spec = sweep.load_spec(SWEEP_YML)
    vs = sweep.variants(spec)
    assert [v["learning_rate"] for v in vs] == [0.0003, 0.001] and all(v["n_steps"] == 128 for v in vs)
    rnd = sweep.load_spec(
        _sweep_spec(
            tmp_path,
            search="random",
            num_samples=3,
            hyperparams={"learning_rate": {"loguniform": [1e-4, 1e-3]}, "n_epochs": [1, 2]},
            scheduler={"asha": {"grace_period": 256}},
        )
    )
    a, b = sweep.variants(rnd), sweep.variants(rnd)
    assert a == b and len(a) == 3 and all(1e-4 <= v["learning_rate"] <= 1e-3 for v in a)
    with pytest.raises(ValueError, match="unknown sweep keys"):
        sweep.load_spec(_sweep_spec(tmp_path, learning_rate=3))
    with pytest.raises(ValueError, match="no trial would be scored"):
        sweep.load_spec(_sweep_spec(tmp_path, eval_freq=10_000))
    with pytest.raises(ValueError, match="env_kwargs must be a map"):
        sweep.load_spec(_sweep_spec(tmp_path, env_kwargs=[1]))
    # train.py's checks of every variant, before Ray starts
    bad = sweep.load_spec(_sweep_spec(tmp_path, hyperparams={"learning_rate": [0.001, "fast"]}))
    with pytest.raises(ValueError, match=r"sweep variant 1 .*learning_rate"):
        sweep.check_trials(bad, sweep.variants(bad), str(tmp_path / "exp"))
    kw = sweep.load_spec(_sweep_spec(tmp_path, env_kwargs={"tilt_limt_deg": 8}))
    with pytest.raises(ValueError, match="tilt_limit_deg"):
        sweep.check_trials(kw, sweep.variants(kw), str(tmp_path / "exp"))
    sweep.check_trials(spec, vs, str(tmp_path / "exp"))
    assert not os.path.exists(tmp_path / "exp")
    best, table = sweep.select(
        [
            {"hp": {"lr": 1}, "seed": 0, "best_eval_reward": 1.0, "finished": True},
            {"hp": {"lr": 1}, "seed": 1, "best_eval_reward": 3.0, "finished": True},
            {"hp": {"lr": 2}, "seed": 0, "best_eval_reward": 2.5, "finished": True},
            {"hp": {"lr": 2}, "seed": 1, "best_eval_reward": None, "finished": False, "error": "boom"},
        ]
    )
    assert best["hp"] == {"lr": 2} and best["seeds_scored"] == 1
    assert table[1]["mean"] == 2.0 and table[1]["std"] == pytest.approx(np.sqrt(2.0)) and table[1]["min"] == 1.0


def test_sweep_is_interrupted_then_resumed(ray_local, tmp_path):
    """The sweep runs in a subprocess (its own local Ray) until a trial has written a
    checkpoint, gets Ctrl+C, and the same command (here in-process) finishes it: the finished
    trials are kept, the cut one continues from its checkpoint, the best variant is reported."""
    yml = _sweep_spec(tmp_path, name="resume", timesteps=768)
    out = tmp_path / "out"
    cmd = [sys.executable, "train.py", "--sweep", yml, "--out", str(out)]
    env = {**os.environ, "PYTHONPATH": ROOT}
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    exp = out / "sweeps" / "resume"
    t0 = time.time()
    try:
        while not glob.glob(str(exp / "*" / "runs" / "*" / "*" / "checkpoints" / "ppo_256_steps.zip")):
            assert proc.poll() is None, proc.stdout.read()[-3000:]
            # a hang guard, not a speed bound (a local Ray on 2 shared cores beside other tests)
            assert time.time() - t0 < 600, "the sweep hung: no checkpoint after 600 s"
            time.sleep(0.5)
        proc.send_signal(signal.SIGINT)
        log = proc.communicate(timeout=60)[0]
    finally:
        if proc.poll() is None:
            proc.kill()
    assert "interrupted" in log, log[-3000:]
    assert training.main(["--sweep", yml, "--out", str(out)]) == 0
    with open(exp / "sweep_summary.json") as f:
        s = json.load(f)
    assert s["trials"] == 4 and s["errors"] == 0 and s["unfinished"] == 0
    assert glob.glob(str(exp / "*" / "resume_*" / "vecnormalize.pkl"))  # the cut trial went on from its checkpoint
    best = s["best"]
    assert best["seeds_scored"] == 2 and set(best["per_seed"]) == {"0", "1"}
    assert np.isfinite(best["mean"]) and best["min"] <= best["mean"] <= best["max"]
    for r in best["per_seed"].values():
        assert r["timesteps"] >= 768 and os.path.isfile(r["best_model"]) and str(exp) in r["run_dir"]
