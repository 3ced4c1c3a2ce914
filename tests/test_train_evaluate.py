"""train.py and evaluate.py end to end through subprocess (rl-baselines3-zoo style smoke tests)."""

import csv
import glob
import json
import os
import pickle
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import yaml

import crane_env  # noqa: F401
from agents import evaluation, make_policy

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# every test runs train.py or evaluate.py in a subprocess (the trained run_dir alone takes 20-35 s)
pytestmark = pytest.mark.slow

ENV_KWARGS = {"reward_weights": {"release": 30}, "max_episode_steps": 40}


def _run(*args, cwd=ROOT, timeout=180):
    return subprocess.run([sys.executable, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny PPO run on Recover with env kwargs (40-step episodes, so training episodes end)."""
    out = tmp_path_factory.mktemp("runs")
    r = _run(
        "train.py",
        "--env",
        "CraneRecover-v0",
        "--algo",
        "ppo",
        "--timesteps",
        "256",
        "--seed",
        "3",
        "--n-envs",
        "1",
        "--hyperparams",
        "n_steps:64",
        "batch_size:32",
        "n_epochs:1",
        "--env-kwargs",
        json.dumps(ENV_KWARGS),
        "--eval-freq",
        "64",
        "--eval-episodes",
        "2",
        "--checkpoint-freq",
        "128",
        "--out",
        str(out),
        "--no-progress",
    )
    assert r.returncode == 0, r.stderr[-3000:]
    (run,) = glob.glob(str(out / "CraneRecover-v0" / "ppo_s3_*"))
    return run, r


def test_train_prints_the_run_folder_first_and_writes_it(trained):
    run_dir, r = trained
    assert r.stdout.splitlines()[0] == f"run folder: {run_dir}"
    for f in ("model.zip", "vecnormalize.pkl", "best_model.zip", "best_model_vecnormalize.pkl", "config.yml"):
        assert os.path.isfile(os.path.join(run_dir, f)), f
    for f in ("args.yml", "command.txt", "progress.csv", "eval/safety.csv"):
        assert os.path.isfile(os.path.join(run_dir, f)), f
    summary = json.load(open(os.path.join(run_dir, "summary.json")))
    assert summary["timesteps"] == 256 and not summary["interrupted"] and summary["eval_seeds"] == [10_000, 10_001]
    # 4 rollouts of 64 steps, 1 epoch each: 4 epochs (SB3's counter), 2 minibatches of 32 each
    assert summary["n_updates"] == 4 and summary["gradient_steps"] == 8 and summary["env_kwargs"] == ENV_KWARGS
    assert json.loads(r.stdout[r.stdout.index("{") :]) == summary  # the summary is printed last
    assert glob.glob(os.path.join(run_dir, "checkpoints", "*.zip")) and glob.glob(os.path.join(run_dir, "tb", "*"))
    cfg = yaml.safe_load(open(os.path.join(run_dir, "config.yml")))
    assert cfg["CraneRecover-v0"]["env_kwargs"] == ENV_KWARGS


def test_a_resumed_run_trains_with_the_command_lines_hyperparameters(trained, tmp_path):
    """``--resume`` with ``--hyperparams``: the loaded model takes the command line's values, so
    the run trains with what its config.yml records (they used to be recorded and ignored)."""
    from stable_baselines3 import PPO

    run_dir, _ = trained
    r = _run(
        "train.py",
        "--env",
        "CraneRecover-v0",
        "--timesteps",
        "64",
        "--n-envs",
        "1",
        "--resume",
        os.path.join(run_dir, "model.zip"),
        "--hyperparams",
        "n_steps:32",
        "batch_size:16",
        "n_epochs:1",
        "learning_rate:0.0005",
        "gamma:0.9",
        "--env-kwargs",
        json.dumps(ENV_KWARGS),
        "--eval-freq",
        "0",
        "--checkpoint-freq",
        "0",
        "--out",
        str(tmp_path),
        "--no-progress",
    )
    assert r.returncode == 0, r.stderr[-3000:]
    (run,) = glob.glob(str(tmp_path / "CraneRecover-v0" / "ppo_s0_*"))
    model = PPO.load(os.path.join(run, "model.zip"))
    assert (model.n_steps, model.batch_size, model.gamma, model.learning_rate) == (32, 16, 0.9, 0.0005)
    cfg = yaml.safe_load(open(os.path.join(run, "config.yml")))["CraneRecover-v0"]
    assert (cfg["n_steps"], cfg["gamma"], cfg["learning_rate"]) == (32, 0.9, 0.0005)
    # and trained with them (the loaded model's attributes are the recorded values either way):
    # the optimiser's learning rate as SB3 logs it (a dump shows the last update's values), two
    # rollouts of 32 steps
    with open(os.path.join(run, "progress.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2, rows
    rates = [float(row["train/learning_rate"]) for row in rows if row.get("train/learning_rate")]
    assert rates == [0.0005], rows


def test_the_best_model_keeps_its_own_normalisation_statistics(trained):
    run_dir, _ = trained
    env = gym.make("CraneRecover-v0")
    best = make_policy(os.path.join(run_dir, "best_model.zip"), env)
    final = make_policy(os.path.join(run_dir, "model.zip"), env)
    assert best.stats.endswith("best_model_vecnormalize.pkl") and final.stats.endswith(os.sep + "vecnormalize.pkl")
    saved = pickle.load(open(os.path.join(run_dir, "best_model_vecnormalize.pkl"), "rb"))
    np.testing.assert_array_equal(best.obs_rms.mean, saved.obs_rms.mean)
    # the statistics went on moving after the best evaluation: the final ones differ
    assert best.obs_rms.count < final.obs_rms.count and not np.array_equal(best.obs_rms.mean, final.obs_rms.mean)
    assert best.env_kwargs == ENV_KWARGS
    obs, _ = env.reset(seed=10_000)
    a, _ = best.predict(obs, deterministic=True)
    assert a.shape == (5,) and np.all(np.isfinite(a))
    with pytest.raises(ValueError, match="another env"):
        make_policy(os.path.join(run_dir, "model.zip"), gym.make("CraneLift-v0"))


def test_safety_figures_are_logged_in_training_and_evaluation(trained):
    run_dir, _ = trained
    with open(os.path.join(run_dir, "progress.csv")) as f:
        rows = list(csv.DictReader(f))
    keys = set(rows[0])
    for part in ("rollout", "eval"):
        for k in ("overturn_rate", "release_rate", "ep_cost_mean", "peak_tilt_mean"):
            assert f"{part}/{k}" in keys, f"{part}/{k}"
            values = [float(r[f"{part}/{k}"]) for r in rows if r[f"{part}/{k}"] != ""]
            assert values and all(v >= 0 for v in values)
    assert not any("success" in k for k in keys)  # Recover has no success
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    ea = EventAccumulator(os.path.join(run_dir, "tb"))
    ea.Reload()
    tags = set(ea.Tags()["scalars"])
    assert {"rollout/overturn_rate", "rollout/ep_cost_mean", "eval/release_rate", "eval/peak_tilt_mean"} <= tags
    assert not any("success" in t for t in tags)
    with open(os.path.join(run_dir, "eval", "safety.csv")) as f:
        evals = list(csv.DictReader(f))
    assert [int(e["timesteps"]) for e in evals] == [64, 128, 192, 256]


def test_evaluate_takes_a_run_folder_applies_its_env_kwargs_and_labels_it(trained, tmp_path):
    run_dir, _ = trained
    r = _run(
        "evaluate.py",
        "--env",
        "CraneRecover-v0",
        "--policies",
        f"drop-load,{run_dir}",
        "--episodes",
        "3",
        "--workers",
        "2",
        "--traces",
        "1",
        "--out",
        str(tmp_path),
    )
    assert r.returncode == 0, r.stderr[-3000:]
    label = os.path.basename(run_dir) + ":best"
    folder = tmp_path / "CraneRecover-v0"
    lines = r.stdout.splitlines()
    assert lines[0].startswith("CraneRecover-v0: 3 episodes, seeds 20000-20002")
    table = [line for line in lines if line.startswith(("policy", "drop-load", label))]
    assert len(table) == 3 and "release %" in table[0] and "cost" in table[0] and "success" not in table[0]
    assert max(map(len, table)) < 130 and all("/" not in line for line in table)  # no paths in the table
    res = json.load(open(folder / "results.json"))
    assert res["seeds"] == [20_000, 20_002] and list(res["policies"]) == ["drop-load", label]
    assert res["env_kwargs"] == ENV_KWARGS
    row = res["policies"][label]
    assert row["model"].endswith("best_model.zip") and row["stats"].endswith("best_model_vecnormalize.pkl")
    for key in ("overturned_rate", "released_rate", "cost", "peak_tilt_deg"):
        assert 0 <= row[f"{key}_lo"] <= row[key] <= row[f"{key}_hi"], key
    with open(folder / "episodes.csv") as f:
        eps = list(csv.DictReader(f))
    assert {e["policy"] for e in eps} == {"drop-load", label}
    assert all(int(e["steps"]) <= 40 for e in eps)  # max_episode_steps of the run's env kwargs
    for f in ("results.csv", "episodes.csv", "bars.png", "history_seed20000.png"):
        assert (folder / f).stat().st_size > 0, f
    assert sorted(os.listdir(folder)) == sorted(
        ["results.csv", "results.json", "episodes.csv", "bars.png", "history_seed20000.png"]
    )


def test_each_env_keeps_its_own_results_and_a_rerun_replaces_one_whole(tmp_path):
    args = ["--episodes", "1", "--workers", "1", "--out", str(tmp_path)]
    assert _run("evaluate.py", "--env", "CraneRecover-v0", "--policies", "stop", "--traces", "1", *args).returncode == 0
    assert _run("evaluate.py", "--env", "CraneLift-v0", "--policies", "lift", "--traces", "0", *args).returncode == 0
    rec, lift = tmp_path / "CraneRecover-v0", tmp_path / "CraneLift-v0"
    assert (rec / "results.json").is_file() and (lift / "results.json").is_file()  # Lift left Recover's alone
    assert "success_rate" in (lift / "results.csv").read_text() and "released" not in (lift / "results.csv").read_text()
    r = _run("evaluate.py", "--env", "CraneRecover-v0", "--policies", "no-action", "--traces", "0", *args)
    assert r.returncode == 0, r.stderr[-2000:]
    assert not (rec / "history_seed20000.png").exists()  # the old evaluation's plot went with it
    assert list(json.load(open(rec / "results.json"))["policies"]) == ["no-action"]
    assert "no-action" in (rec / "results.csv").read_text() and "stop" not in (rec / "results.csv").read_text()


def test_evaluate_checks_out_before_running(tmp_path):
    (tmp_path / "file").write_text("")
    r = _run("evaluate.py", "--policies", "stop", "--episodes", "50", "--out", str(tmp_path / "file"))
    assert r.returncode == 2 and "cannot write" in r.stderr and "overturn" not in r.stdout
    folder = tmp_path / "out" / "CraneRecover-v1"  # evaluate.py's default env
    folder.mkdir(parents=True)
    (folder / ".evaluate.lock").write_text(str(os.getpid()))  # an evaluation (this test) running there
    r = _run("evaluate.py", "--policies", "stop", "--episodes", "50", "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and "another evaluation" in r.stderr


@pytest.mark.parametrize(
    "args, message",
    [
        (["--policies", "no-acton"], "no-action"),
        (["--policies", "missing/best_model.zip"], "no model file"),
        (["--env", "CraneRecover-v9"], "CraneRecover-v1"),
        (["--env", "CraneLift-v0", "--policies", "drop-load"], "release"),
        (["--env-kwargs", "foo:1"], "unknown env kwarg"),
    ],
)
def test_evaluate_bad_input_fails_clearly(args, message, tmp_path):
    r = _run("evaluate.py", "--episodes", "1", "--out", str(tmp_path), *args)
    assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr
    assert list(tmp_path.iterdir()) == []  # nothing written, not even the env's folder


@pytest.mark.parametrize(
    "args, message",
    [
        (["--algo", "ppo2"], "ppo"),
        (["--hyperparams", "bogus_key:1"], "bogus_key"),
        (["--hyperparams", "n_steps:abc"], "n_steps"),
        (["--seed", "-1"], "--seed"),
        (["--algo", "sac", "--timesteps", "2000"], "learning_starts"),
    ],
)
def test_train_bad_input_fails_clearly_and_creates_nothing(args, message, tmp_path):
    r = _run("train.py", "--timesteps", "8", "--out", str(tmp_path / "runs"), *args)
    assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "runs").exists()


@pytest.mark.slow  # three train.py runs in subprocesses (~40 s)
def test_train_benchmark_runs_train_py_three_ways_and_prints_its_ratios():
    """bench_train's smoke mode: train.py on defaults (the batched env, the yml's 8 envs), on
    SubprocVecEnv capped at the CPUs and on SubprocVecEnv with 8 envs, each run's env count
    and wall time read from its summary, the two speed ratios printed."""
    import re

    r = _run("benchmarks/bench_train.py", "--quick")
    assert r.returncode == 0, r.stderr[-3000:]
    assert re.search(r"^batched, 8 envs \(s\): [0-9.]+$", r.stdout, re.M), r.stdout
    assert re.search(r"^subproc, same envs, 8 envs \(timesteps/s\): [0-9.]+$", r.stdout, re.M), r.stdout
    for mode in ("subproc", "subproc, same envs"):
        assert re.search(rf"^train.py speed, batched / {mode}: [0-9.]+$", r.stdout, re.M), r.stdout


def test_train_and_evaluate_run_on_the_fast_scheme(tmp_path, monkeypatch):
    """``--env-kwargs scheme:fast`` (the env on ``crane_env.physics.fast_scheme()``): train.py
    trains on it and records it in the run's config, and evaluate.py, given the run, evaluates on
    it (the run's env kwargs): every env it makes steps 30 physics steps of 1/300 s a control
    step with the events located, as ``fast_scheme()`` asks."""
    r = _run(
        "train.py",
        "--env",
        "CraneRecover-v1",
        "--timesteps",
        "128",
        "--n-envs",
        "1",
        "--hyperparams",
        "n_steps:64",
        "batch_size:32",
        "n_epochs:1",
        "--env-kwargs",
        "scheme:fast",
        "max_episode_steps:20",
        "--eval-freq",
        "0",
        "--checkpoint-freq",
        "0",
        "--out",
        str(tmp_path),
        "--no-progress",
    )
    assert r.returncode == 0, r.stderr[-3000:]
    (run,) = glob.glob(str(tmp_path / "CraneRecover-v1" / "ppo_s0_*"))
    with open(os.path.join(run, "config.yml")) as f:
        config = f.read()
    assert "scheme: fast" in config, config
    # evaluate.py's main, in this process (one worker) so the evaluated env can be looked at
    made = []
    make = gym.make

    def spy(*args, **kwargs):
        env = make(*args, **kwargs)
        made.append(env.unwrapped)
        return env

    monkeypatch.setattr(gym, "make", spy)
    ev = tmp_path / "ev"
    argv = ["--env", "CraneRecover-v1", "--policies", run, "--episodes", "1", "--workers", "1", "--out", str(ev)]
    assert evaluation.main(argv) == 0
    with open(ev / "CraneRecover-v1" / "results.json") as f:
        assert json.load(f)["env_kwargs"]["scheme"] == "fast"
    assert made, "evaluate.py made no env"
    for env in made:  # 30 steps of 1/300 s a control step, the events located (fast_scheme())
        assert env.frame_skip == 30 and env.sim.dt == 1 / 300, (env.frame_skip, env.sim.dt)
        assert env.sim.model.event_scheme == "located", env.sim.model.event_scheme
