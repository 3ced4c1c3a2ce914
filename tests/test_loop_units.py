"""The train / evaluate loop's parts without a training: env kwargs as plain dicts, argument
parsing and checks, race-free run folders, the statistics a model file pairs with, the bounded
intervals, the Safety-Gymnasium wrapper."""

import gymnasium as gym
import pytest

import crane_env  # noqa: F401
from crane_env.envs import RewardWeights, ScenarioRanges


def test_dataclass_env_kwargs_accept_plain_dicts():
    env = gym.make("CraneRecover-v0", reward_weights={"release": 50}, ranges={"failure_time": [1, 4]})
    u = env.unwrapped
    assert isinstance(u.weights, RewardWeights) and u.weights.release == 50 and u.weights.overturn == 100
    # the named fields over the task's own defaults (Recover's load fraction stays), lists as tuples
    assert isinstance(u.ranges, ScenarioRanges) and u.ranges.failure_time == (1.0, 4.0)
    assert u.ranges.load_fraction == u.task.default_ranges().load_fraction
    env.reset(seed=0)
    lift = gym.make("CraneLift-v0", ranges={"friction": ["high"]}).unwrapped
    assert lift.ranges.friction == ("high",) and lift.ranges.failure_probability == 0.2


@pytest.mark.parametrize(
    "kw, message",
    [
        ({"reward_weights": {"relase": 5}}, "reward_weights has no field relase"),
        ({"ranges": {"failure_time": [5, 1]}}, "failure_time"),
        ({"reward_weights": {"overturn": -1}}, "overturn"),
    ],
)
def test_dataclass_env_kwargs_bad_dicts_fail_clearly(kw, message):
    with pytest.raises(ValueError, match=message):
        gym.make("CraneRecover-v0", **kw)


# ---------------------------------------------------------------------------- train.py arguments
def _args(*argv):
    from agents.training import build_parser

    return build_parser().parse_args(list(argv))


def test_mapping_items_files_inline_maps_and_key_values(tmp_path):
    from agents.training import parse_mapping_items

    (tmp_path / "kw.json").write_text('{"reward_weights": {"release": 50}, "control_period": 0.2}')
    (tmp_path / "kw.yml").write_text("CraneLift-v0: {tilt_limit_deg: 20}\n")
    got = parse_mapping_items(
        [str(tmp_path / "kw.json"), "reward_weights:{overturn:200}", '{"tilt_limit_deg": 30}'], "--env-kwargs"
    )
    # a map for a key that holds one updates it; {a:1} without the space reads as {a: 1}
    assert got == {"reward_weights": {"release": 50, "overturn": 200}, "control_period": 0.2, "tilt_limit_deg": 30}
    assert parse_mapping_items([str(tmp_path / "kw.yml")], "x", "CraneLift-v0") == {"tilt_limit_deg": 20}
    for bad, message in [("nothing.yml", "no file"), ("{a: [1", "not YAML"), ("plain", "key:value")]:
        with pytest.raises(ValueError, match=message):
            parse_mapping_items([bad], "--env-kwargs")


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--hyperparams", "bogus_key:1"], "unknown PPO hyperparameter 'bogus_key'"),
        (["--hyperparams", "lerning_rate:0.1"], "Did you mean 'learning_rate'"),
        (["--hyperparams", "n_steps:abc"], "n_steps: expected int, got 'abc'"),
        (["--hyperparams", "batch_size:0"], "batch_size must be an integer >= 1"),
        (["--hyperparams", "n_epochs:0"], "n_epochs must be an integer >= 1"),
        (["--hyperparams", "gamma:1.5"], r"gamma must be a number in \[0, 1\]"),
        (["--hyperparams", "gae_lambda:-1"], "gae_lambda must be"),
        (["--hyperparams", "clip_range:-0.2"], "clip_range must be a number > 0"),
        (["--hyperparams", "vf_coef:.nan"], "vf_coef must be a number >= 0"),
        (["--env-kwargs", "version:1"], "'version' is set by the env id"),
        (["--residual", "oracle"], "residual base must be a scripted operator"),
        (["--residual-scale", "1.0"], "need --residual"),
        (["--residual-limited"], "need --residual"),
        (["--bc-epochs", "3"], "--bc-epochs needs --demos"),
        (["--env-runners", "0"], "--env-runners needs --engine rllib"),
        (["--ray", "auto"], "--ray needs --sweep or --engine rllib"),
        (["--hyperparams", "normalize:{norm_ob: true}"], "norm_ob"),
        (["--hyperparams", "seed:3"], "set by train.py"),
        (["--seed", "-1"], "--seed must be in"),
        (["--timesteps", "0"], "--timesteps must be an integer >= 1"),
        (["--n-envs", "0"], "--n-envs"),
        (["--eval-freq", "-5"], "--eval-freq"),
        (["--env-kwargs", "foo:1"], "unknown env kwarg"),
        (["--env-kwargs", "reward_weights:{relase: 5}"], "no field relase"),
        (["--env-kwargs", "control_period:0.123"], "control_period"),
        (["--env-kwargs", "task:lift"], "set by the env id"),
        (["--algo", "sac", "--timesteps", "2000"], "learning_starts 10000"),
        (["--algo", "td3", "--timesteps", "500", "--hyperparams", "learning_starts:500"], "first gradient update"),
        (["--resume", "missing.zip"], "--resume"),
        (["--residual", "lifft", "--env", "CraneLift-v0"], "residual base"),
        (["--device", "nonsense"], "--device"),
    ],
)
def test_every_bad_train_argument_is_a_clear_error_before_anything_is_created(argv, message, tmp_path):
    from agents.training import prepare

    with pytest.raises(ValueError, match=message):
        prepare(_args("--out", str(tmp_path / "runs"), *argv))
    assert not (tmp_path / "runs").exists()


def test_unwritable_out_is_an_error(tmp_path):
    from agents.training import prepare

    (tmp_path / "file").write_text("")
    with pytest.raises(ValueError, match="--out"):
        prepare(_args("--out", str(tmp_path / "file" / "runs")))


def test_plan_defaults_follow_the_yml_and_the_cpu_count_and_record_env_kwargs(tmp_path, monkeypatch):
    import agents.training as training

    prepare = training.prepare
    plan = prepare(
        _args("--out", str(tmp_path), "--env-kwargs", "reward_weights:{release: 50}", "max_episode_steps:40")
    )
    # the batched env (the default) runs the yml's 8 envs on the threads; SubprocVecEnv's are capped
    assert plan["n_envs"] == 8 and plan["hp"]["n_envs"] == 8 and not plan["notes"]
    monkeypatch.setattr(training, "cpu_count", lambda: 2)
    sub = prepare(_args("--out", str(tmp_path), "--vec-env", "subproc"))
    assert sub["n_envs"] == 2 and sub["hp"]["n_envs"] == 2 and "capped at the 2 CPUs" in " ".join(sub["notes"])
    assert prepare(_args("--out", str(tmp_path), "--vec-env", "subproc", "--n-envs", "4"))["n_envs"] == 4
    assert plan["hp"]["env_kwargs"] == {"reward_weights": {"release": 50}, "max_episode_steps": 40}
    assert plan["release"] and not plan["has_success"]
    assert prepare(_args("--out", str(tmp_path), "--hyperparams", "n_envs:3"))["n_envs"] == 3
    assert prepare(_args("--out", str(tmp_path), "--n-envs", "5"))["n_envs"] == 5
    lift = prepare(_args("--out", str(tmp_path), "--env", "CraneLift-v0", "--algo", "sac", "--timesteps", "20000"))
    assert lift["has_success"] and not lift["release"] and lift["n_envs"] == 1


def test_help_shows_defaults_and_the_policy_names():
    from agents.evaluation import build_parser as eval_parser
    from agents.policies import POLICY_NAMES
    from agents.training import build_parser

    train, evaluate = (" ".join(p().format_help().split()) for p in (build_parser, eval_parser))
    for text in (train, evaluate):
        assert "(default: CraneRecover-v1)" in text and all(n in text for n in POLICY_NAMES)
    assert "(default: 200)" in evaluate and "(default: runs)" in train and "(default: 0)" in train  # --seed
    for text in (train, evaluate):  # a default is said once, and only where there is one
        assert "(default: None)" not in text and "(default: False)" not in text and "(default: [])" not in text
        assert "yml) (default:" not in text and "Ray (default:" not in text


def test_run_folders_are_made_without_races(tmp_path, monkeypatch):
    """A competitor creating the folder between the choice of a number and its creation: the
    run takes the next number instead of failing (mkdir is the test-and-set)."""
    import os

    from agents.training import _run_dir

    real_mkdir = os.mkdir
    raced = []

    def racing_mkdir(path, *a, **kw):
        if not raced and str(path).endswith("ppo_s0_1"):
            raced.append(path)
            real_mkdir(path)  # the other run got there first
        return real_mkdir(path, *a, **kw)

    monkeypatch.setattr(os, "mkdir", racing_mkdir)
    path = _run_dir(str(tmp_path), "CraneRecover-v0", "ppo", 0)
    assert path.endswith("ppo_s0_2") and os.path.isdir(path)
    monkeypatch.setattr(os, "mkdir", real_mkdir)
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(8) as ex:
        paths = list(ex.map(lambda _: _run_dir(str(tmp_path), "CraneRecover-v0", "ppo", 1), range(40)))
    assert len(set(paths)) == 40


# ---------------------------------------------------------------------------- models and statistics
def test_each_model_file_pairs_with_its_own_statistics(tmp_path):
    from agents.policies import resolve_model, stats_path

    for f in ("model.zip", "vecnormalize.pkl", "best_model.zip", "best_model_vecnormalize.pkl", "old.zip"):
        (tmp_path / f).write_text("")
    ck = tmp_path / "checkpoints"
    ck.mkdir()
    for f in ("ppo_128_steps.zip", "ppo_vecnormalize_128_steps.pkl"):
        (ck / f).write_text("")
    assert stats_path(str(tmp_path / "model.zip")) == str(tmp_path / "vecnormalize.pkl")
    assert stats_path(str(tmp_path / "best_model.zip")) == str(tmp_path / "best_model_vecnormalize.pkl")
    assert stats_path(str(ck / "ppo_128_steps.zip")) == str(ck / "ppo_vecnormalize_128_steps.pkl")
    with pytest.warns(UserWarning, match="may not match"):
        assert stats_path(str(tmp_path / "old.zip")) == str(tmp_path / "vecnormalize.pkl")
    assert resolve_model(str(tmp_path)) == str(tmp_path / "best_model.zip")
    assert resolve_model(str(tmp_path), "final") == str(tmp_path / "model.zip")
    with pytest.raises(FileNotFoundError):
        resolve_model(str(ck))


def test_policy_labels_name_the_run_or_the_bundle(tmp_path):
    import os

    from agents.evaluation import PRETRAINED_DIR, parse_policies, policy_label

    run = tmp_path / "ppo_s0_3"
    (run / "checkpoints").mkdir(parents=True)
    for f in ("model.zip", "best_model.zip", "checkpoints/ppo_600_steps.zip"):
        (run / f).write_text("")
    assert policy_label(str(run / "best_model.zip")) == "ppo_s0_3:best"
    assert policy_label(str(run / "model.zip")) == "ppo_s0_3:final"
    assert policy_label(str(run / "checkpoints" / "ppo_600_steps.zip")) == "ppo_s0_3:600_steps"
    assert policy_label(os.path.join(PRETRAINED_DIR, "CraneRecover-v0", "model.zip")) == "pretrained"
    got = parse_policies(f"stop,{run},{run},mine={run / 'model.zip'}")
    assert [lab for lab, _ in got] == ["stop", "ppo_s0_3:best", "ppo_s0_3:best (2)", "mine"]
    assert got[1][1] == str(run / "best_model.zip")


# ---------------------------------------------------------------------------- intervals and the table
def test_intervals_keep_to_the_figures_bounds():
    import numpy as np

    from agents.evaluation import bootstrap_mean, wilson

    for k, n in [(0, 3), (0, 5), (3, 3), (5, 5), (1, 200), (100, 200)]:
        lo, hi = wilson(k, n)
        assert 0.0 <= lo <= k / n <= hi <= 1.0
    rng = np.random.default_rng(1)
    x = np.concatenate([np.zeros(195), rng.uniform(0, 50, 5)])  # mostly 0: a t interval goes negative
    m, lo, hi = bootstrap_mean(x)
    assert 0.0 <= lo <= m <= hi <= x.max() and bootstrap_mean(x) == (m, lo, hi)
    assert bootstrap_mean(np.zeros(10)) == (0.0, 0.0, 0.0)
    assert np.isnan(bootstrap_mean([3.0])[1]) and np.isnan(bootstrap_mean([])[0])


def test_table_rows_are_short_and_say_what_each_policy_is():
    from agents.evaluation import format_table

    row = {"episodes": 200, "sim_errors": 0, "peak_tilt_deg_p95": 25.8}
    for k in ("overturned_rate", "released_rate", "cost", "peak_tilt_deg", "return"):
        row.update({k: 0.5, k + "_lo": 0.25, k + "_hi": 0.75})
    row.update({"return": -128.9, "return_lo": -147.9, "return_hi": -109.9, "cost": 101.5, "cost_hi": 120.25})
    lines = format_table({"drop-load": row, "ppo_s0_1:best": row, "pretrained": row}, lift=False, release=True)
    assert len(lines) == 4 and max(map(len, lines)) <= 125
    assert lines[0].split()[:3] == ["policy", "overturn", "%"] and "success" not in lines[0]
    assert lines[2].startswith("ppo_s0_1:best") and "50.0 [25.0, 75.0]" in lines[2] and "-128.9" in lines[2]


def test_output_folder_refuses_a_second_evaluation_and_replaces_the_previous_whole(tmp_path):
    import os

    from agents.evaluation import LOCK, OutputFolder

    folder = tmp_path / "CraneRecover-v0"
    folder.mkdir()
    for f in ("results.json", "results.csv", "history_seed20000.png", "notes.txt"):
        (folder / f).write_text("old")
    with OutputFolder(str(folder)) as out:
        with pytest.raises(ValueError, match="another evaluation"):
            OutputFolder(str(folder)).__enter__()
        for f in ("results.json", "results.csv"):
            open(os.path.join(out.staging, f), "w").write("new")
        assert (folder / "results.json").read_text() == "old"  # nothing replaced before the end
        out.commit()
    assert sorted(os.listdir(folder)) == ["notes.txt", "results.csv", "results.json"]
    assert (folder / "results.csv").read_text() == "new"
    (folder / LOCK).write_text("999999999")  # a dead evaluation's lock is taken over
    with OutputFolder(str(folder)):
        pass
    assert not (folder / LOCK).exists()


# ---------------------------------------------------------------------------- wrappers
def test_episode_safety_statistics_and_no_success_key_without_a_success():
    import numpy as np

    from agents.training import EpisodeSafety

    for env_id, has_success in (("CraneRecover-v0", False), ("CraneLift-v0", True)):
        env = EpisodeSafety(gym.make(env_id, max_episode_steps=5))
        _, info = env.reset(seed=0)
        cost, peak, term, trunc = 0.0, info["tilt_deg"], False, False
        while not (term or trunc):
            _, _, term, trunc, info = env.step(np.zeros(env.action_space.shape, np.float32))
            assert ("is_success" in info) == has_success
            cost, peak = cost + info["cost"], max(peak, info["tilt_deg"])
        s = info["episode_safety"]
        assert s == {"overturned": info["overturned"], "released": False, "cost": cost, "peak_tilt_deg": peak}


def test_safety_gymnasium_wrapper_returns_the_cost():
    import numpy as np

    import crane_env.wrappers
    from crane_env.wrappers import SafetyGymnasiumEnv

    assert "SafetyGymnasiumEnv" in crane_env.wrappers.__all__
    env = SafetyGymnasiumEnv(gym.make("CraneRecover-v0"))
    obs, info = env.reset(seed=3)
    costs = []
    for _ in range(80):
        out = env.step(np.zeros(5, np.float32) - 1.0)
        assert len(out) == 6
        obs, reward, cost, term, trunc, info = out
        assert cost == info["cost"] and cost in (0.0, 1.0) and env.observation_space.contains(obs)
        costs.append(cost)
        if term or trunc:
            break
    assert max(costs) == 1.0  # a Recover scenario comes near its limit

    class NoCost(gym.Wrapper):
        def step(self, a):
            obs, r, te, tr, info = self.env.step(a)
            info.pop("cost")
            return obs, r, te, tr, info

    env = SafetyGymnasiumEnv(NoCost(gym.make("CraneRecover-v0")))
    env.reset(seed=0)
    with pytest.raises(KeyError, match="cost"):
        env.step(np.zeros(5, np.float32))
