"""stable-baselines3 glue: env construction, algorithms, hyperparameters, the train.py CLI.

rl-baselines3-zoo conventions: hyperparameters in ``agents/hyperparams/<algo>.yml`` keyed by
env id; a run folder with the model, ``vecnormalize.pkl``, ``config.yml``, ``args.yml``,
``command.txt`` (and ``summary.json``, best model, checkpoints, TensorBoard logs).
"""

from __future__ import annotations

import argparse
import difflib
import json
import os
import sys
import time
from typing import Any

import gymnasium as gym
import numpy as np
import yaml

from crane_env.envs import ENV_IDS

ALGOS = ("ppo", "sac", "td3")
HYPERPARAMS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "hyperparams")
#: held-out evaluation scenarios: env seeds from here on (training seeds are the --seed and the
#: worker offsets seed + i, far below)
EVAL_SEED0 = 10_000
#: test scenarios of evaluate.py: disjoint from training and from the model-selection set above
#: (which starts at EVAL_SEED0), so the best model is not judged on the scenarios that chose it
TEST_SEED0 = 20_000
#: keys of a hyperparameter map that are not algorithm constructor arguments
_NON_ALGO_KEYS = ("n_timesteps", "policy", "n_envs", "normalize", "noise_type", "noise_std", "residual")


def check_env_id(env_id: str) -> str:
    if env_id not in ENV_IDS:
        close = difflib.get_close_matches(env_id, ENV_IDS, n=1)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        raise ValueError(f"unknown env id {env_id!r}.{hint} Known: {', '.join(ENV_IDS)}")
    return env_id


def check_algo(algo: str) -> str:
    if algo not in ALGOS:
        close = difflib.get_close_matches(algo, ALGOS, n=1)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        raise ValueError(f"unknown algorithm {algo!r}.{hint} Known: {', '.join(ALGOS)}")
    return algo


class FixedScenarioSet(gym.Wrapper):
    """Resets cycle through fixed seeds ``seed0, seed0 + 1, ..., seed0 + n - 1`` (then again),
    so every evaluation sees the same held-out scenarios."""

    def __init__(self, env: gym.Env, seed0: int = EVAL_SEED0, n: int = 10):
        super().__init__(env)
        self.seed0, self.n, self._k = int(seed0), int(n), 0

    def reset(self, *, seed=None, options=None):
        s = self.seed0 + self._k % self.n
        self._k += 1
        return self.env.reset(seed=s, options=options)


def load_hyperparams(algo: str, env_id: str, overrides: list[str] | None = None) -> dict[str, Any]:
    """The env's map from ``hyperparams/<algo>.yml``, then each override in order: a YAML file
    (keyed by env id, or a plain map) or ``key:value`` (value read as YAML)."""
    path = os.path.join(HYPERPARAMS_DIR, f"{algo}.yml")
    with open(path) as f:
        table = yaml.safe_load(f) or {}
    if env_id not in table:
        raise ValueError(f"{path} has no entry for {env_id!r}")
    hp = dict(table[env_id])
    for item in overrides or []:
        if item.endswith((".yml", ".yaml")) or os.path.isfile(item):
            if not os.path.isfile(item):
                raise FileNotFoundError(f"no hyperparameter file at {item!r}")
            with open(item) as f:
                extra = yaml.safe_load(f) or {}
            hp.update(extra.get(env_id, extra) if isinstance(extra, dict) else {})
        elif ":" in item:
            k, v = item.split(":", 1)
            hp[k.strip()] = yaml.safe_load(v)
        else:
            raise ValueError(f"hyperparameter override must be a .yml file or key:value, got {item!r}")
    return hp


def _wrap(env: gym.Env, fixed: bool = False, residual: dict | None = None) -> gym.Env:
    """The wrappers of make_env: the fixed scenario set (evaluation), then the residual action."""
    if fixed:
        env = FixedScenarioSet(env)
    if residual is not None:
        from agents.residual import ResidualAction

        env = ResidualAction(env, **residual)
    return env


def make_env(
    env_id: str,
    n_envs: int = 1,
    seed: int = 0,
    normalize: Any = None,
    eval_env: bool = False,
    residual: Any = None,
):
    """A VecEnv of ``env_id`` (SubprocVecEnv for n_envs > 1, the id passed as
    ``"crane_env:<id>"`` so forkserver workers register it), VecNormalize on top when
    ``normalize`` is true or a dict of VecNormalize arguments. ``eval_env``: one env on the
    fixed held-out scenario set, normalisation frozen (training=False, raw rewards).
    ``residual`` (``{"base": name, "scale": s}``): every env wrapped in
    :class:`agents.residual.ResidualAction` over that scripted operator."""
    import functools

    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

    from agents.residual import check_residual

    full_id = f"crane_env:{check_env_id(env_id)}"
    wrap = functools.partial(_wrap, residual=check_residual(residual))
    if eval_env:
        venv = make_vec_env(full_id, n_envs=1, seed=EVAL_SEED0, wrapper_class=functools.partial(wrap, fixed=True))
    else:
        cls = SubprocVecEnv if n_envs > 1 else DummyVecEnv
        venv = make_vec_env(full_id, n_envs=n_envs, seed=seed, vec_env_cls=cls, wrapper_class=wrap)
    if normalize:
        kw = dict(normalize) if isinstance(normalize, dict) else {}
        if eval_env:
            kw.update(training=False, norm_reward=False)
        venv = VecNormalize(venv, **kw)
    return venv


def make_algo(algo: str, env, hp: dict[str, Any], seed: int = 0, tensorboard_log: str | None = None, device="cpu"):
    """The SB3 algorithm from a hyperparameter map (see ``hyperparams/<algo>.yml``)."""
    import stable_baselines3 as sb3
    from stable_baselines3.common.noise import NormalActionNoise

    kw = {k: v for k, v in hp.items() if k not in _NON_ALGO_KEYS}
    if hp.get("noise_type"):
        if hp["noise_type"] != "normal":
            raise ValueError(f"noise_type must be 'normal', got {hp['noise_type']!r}")
        n = env.action_space.shape[0]
        kw["action_noise"] = NormalActionNoise(np.zeros(n), float(hp.get("noise_std", 0.1)) * np.ones(n))
    cls = getattr(sb3, check_algo(algo).upper())
    return cls(hp.get("policy", "MlpPolicy"), env, seed=seed, tensorboard_log=tensorboard_log, device=device, **kw)


def _run_dir(out: str, env_id: str, algo: str, seed: int) -> str:
    base = os.path.join(out, env_id, f"{algo}_s{seed}")
    k = 1
    while os.path.exists(f"{base}_{k}"):
        k += 1
    path = f"{base}_{k}"
    os.makedirs(path)
    return path


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description="Train PPO/SAC/TD3 on a crane env (rl-baselines3-zoo style).")
    p.add_argument("--env", default="CraneRecover-v0", help=f"env id: {', '.join(ENV_IDS)}")
    p.add_argument("--algo", default="ppo", help=f"algorithm: {', '.join(ALGOS)}")
    p.add_argument("--timesteps", type=int, default=None, help="total env steps (default: n_timesteps of the yml)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--n-envs", type=int, default=None, help="parallel envs (default: n_envs of the yml)")
    p.add_argument(
        "--hyperparams", nargs="+", default=[], metavar="FILE|KEY:VALUE", help="overrides: a .yml file or key:value"
    )
    p.add_argument(
        "--residual",
        default=None,
        metavar="OPERATOR",
        help="learn a correction on top of this scripted operator (e.g. lift; agents.residual)",
    )
    p.add_argument("--residual-scale", type=float, default=0.5, help="weight of the learned correction")
    p.add_argument(
        "--residual-limited",
        action="store_true",
        help="pass the residual sum through the load-moment limiter (the limiter acts on the learned part too)",
    )
    p.add_argument("--out", default="runs", help="parent folder of the run folder")
    p.add_argument("--resume", default=None, help="model .zip to continue training (its vecnormalize.pkl too)")
    p.add_argument("--eval-freq", type=int, default=10_000, help="env steps between evaluations (0: none)")
    p.add_argument("--eval-episodes", type=int, default=10, help="held-out scenarios per evaluation")
    p.add_argument("--checkpoint-freq", type=int, default=50_000, help="env steps between checkpoints (0: none)")
    p.add_argument("--device", default="cpu", help="torch device (MLP policies run best on cpu)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    from agents.distributed import add_train_arguments  # issue 16: --sweep, --engine rllib, --ray

    add_train_arguments(p)
    return p


def train(args: argparse.Namespace) -> dict[str, Any]:
    from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
    from stable_baselines3.common.vec_env import VecNormalize

    env_id, algo = check_env_id(args.env), check_algo(args.algo)
    hp = load_hyperparams(algo, env_id, args.hyperparams)
    n_envs = int(args.n_envs if args.n_envs is not None else hp.get("n_envs", 1))
    timesteps = int(args.timesteps if args.timesteps is not None else hp.get("n_timesteps", 1_000_000))
    if n_envs < 1 or timesteps < 1:
        raise ValueError("--n-envs and --timesteps must be >= 1")
    hp["n_envs"], hp["n_timesteps"] = n_envs, timesteps
    if args.residual is not None:
        hp["residual"] = {"base": args.residual, "scale": args.residual_scale, "limited": args.residual_limited}
    from agents.residual import check_residual

    residual = check_residual(hp.get("residual"))
    if residual is not None:
        hp["residual"] = residual
    if args.resume is not None and not os.path.isfile(args.resume):
        raise FileNotFoundError(f"no model to resume at {args.resume!r}")
    run = _run_dir(args.out, env_id, algo, args.seed)
    with open(os.path.join(run, "config.yml"), "w") as f:
        yaml.safe_dump({env_id: hp}, f, sort_keys=False)
    with open(os.path.join(run, "args.yml"), "w") as f:
        yaml.safe_dump(vars(args), f, sort_keys=False)
    with open(os.path.join(run, "command.txt"), "w") as f:
        f.write(" ".join([os.path.basename(sys.executable), *sys.argv]) + "\n")

    normalize = hp.get("normalize", False)
    env = make_env(env_id, n_envs, args.seed, normalize=normalize, residual=residual)
    if args.resume is not None:
        stats = os.path.join(os.path.dirname(os.path.abspath(args.resume)), "vecnormalize.pkl")
        if normalize and os.path.isfile(stats):
            env = VecNormalize.load(stats, env.venv)
        import stable_baselines3 as sb3

        model = getattr(sb3, algo.upper()).load(
            args.resume, env=env, device=args.device, tensorboard_log=os.path.join(run, "tb")
        )
    else:
        model = make_algo(algo, env, hp, args.seed, os.path.join(run, "tb"), args.device)
    callbacks = []
    if args.eval_freq > 0:
        eval_env = make_env(env_id, normalize=normalize, eval_env=True, residual=residual)
        callbacks.append(
            EvalCallback(
                _fixed_set(eval_env, args.eval_episodes),
                n_eval_episodes=args.eval_episodes,
                eval_freq=max(args.eval_freq // n_envs, 1),
                best_model_save_path=run,
                log_path=os.path.join(run, "eval"),
                deterministic=True,
            )
        )
    if args.checkpoint_freq > 0:
        callbacks.append(
            CheckpointCallback(
                max(args.checkpoint_freq // n_envs, 1),
                os.path.join(run, "checkpoints"),
                name_prefix=algo,
                save_vecnormalize=bool(normalize),
            )
        )
    t0 = time.time()
    interrupted = False
    try:
        model.learn(
            timesteps,
            callback=callbacks,
            progress_bar=not args.no_progress,
            reset_num_timesteps=args.resume is None,
            tb_log_name=algo,
        )
    except KeyboardInterrupt:
        interrupted = True
        print("interrupted: saving the model", file=sys.stderr)
    model.save(os.path.join(run, "model.zip"))
    if isinstance(model.get_env(), VecNormalize):
        model.get_env().save(os.path.join(run, "vecnormalize.pkl"))
    best = next((c.best_mean_reward for c in callbacks if isinstance(c, EvalCallback)), None)
    summary = {
        "env": env_id,
        "algo": algo,
        "seed": args.seed,
        "n_envs": n_envs,
        "timesteps": int(model.num_timesteps),
        "wall_time_s": round(time.time() - t0, 2),
        "interrupted": interrupted,
        "best_mean_reward": None if best is None or not np.isfinite(best) else float(best),
        "eval_seeds": [EVAL_SEED0, EVAL_SEED0 + args.eval_episodes - 1] if args.eval_freq > 0 else None,
        "run_dir": run,
        "model": os.path.join(run, "model.zip"),
        "best_model": os.path.join(run, "best_model.zip")
        if os.path.isfile(os.path.join(run, "best_model.zip"))
        else None,
    }
    with open(os.path.join(run, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2)
    env.close()
    return summary


def _fixed_set(eval_env, n: int):
    """Set the held-out set size of the FixedScenarioSet inside the (single) eval env."""
    venv = eval_env.venv if hasattr(eval_env, "venv") else eval_env
    inner = venv.envs[0]
    while not isinstance(inner, FixedScenarioSet):
        inner = inner.env
    inner.n = int(n)
    return eval_env


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from agents.distributed import train_main, wants_ray  # issue 16: Ray Tune sweeps, RLlib

    if wants_ray(args):
        return train_main(args)
    try:
        summary = train(args)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(json.dumps(summary, indent=2))
    return 0
