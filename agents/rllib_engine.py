"""``train.py --engine rllib``: PPO on RLlib's new API stack (RLModule, Learner, EnvRunner,
ConnectorV2), with env runners that spread over a Ray cluster.

- The env: the registered id (``CraneRecover-v0``, ``CraneLift-v0``) is registered with
  ``ray.tune.register_env`` under the same name; RLlib registers that creator on every env
  runner. Every sub-env is seeded once, at its first reset, with ``seed + worker_index *
  envs_per_runner + env_index`` (RLlib's own scheme, ``seed + worker_index`` for the whole
  vector env, gives overlapping scenario streams across runners), then runs on its own RNG.
- Observation normalisation: RLlib's ``MeanStdFilter`` env-to-module connector, the
  equivalent of VecNormalize's ``norm_obs`` (running mean and variance over all observations,
  ``(obs - mean) / (std + 1e-8)``, clipped at +-10; the runners' statistics are merged after
  every iteration). Rewards are not normalised (RLlib has no counterpart of ``norm_reward``).
- Hyperparameters: the SB3 map of ``hyperparams/ppo.yml`` (and ``--hyperparams``) translated
  key by key (:func:`rllib_config`), so one update sees as many steps as SB3's
  ``n_steps * n_envs``.
- Arguments: every check of train.py (:func:`agents.training.prepare`: the hyperparameters
  against SB3's PPO, ``--env-kwargs`` against the env, ``--out``, the evaluation counts) before
  anything is created, then what RLlib cannot do (another algorithm, ``--residual``,
  ``--resume``, a hyperparameter without a counterpart); each an ``error:`` line, exit code 2.
- Stopping: SIGINT, SIGTERM or SIGHUP end the training after the current iteration and save
  the final checkpoint (``"interrupted": true, "signal": ...``); a second one stops at once.
- The run folder (``runs/<env>/rllib_ppo_s<seed>_<k>``, printed first): ``config.yml`` (the SB3
  map, ``env_kwargs`` among them, read again by evaluate.py),
  ``rllib_config.json`` (what it became), ``args.yml``, ``command.txt``, TensorBoard logs in
  ``tb/``, checkpoints in ``checkpoints/``, the final one in ``checkpoint/`` and the best on
  the model-selection seeds (from 10 000, as train.py's EvalCallback) in ``best_checkpoint/``,
  and ``summary.json``. ``evaluate.py --policies runs/.../rllib_ppo_s0_1`` loads it
  (:mod:`agents.rllib_policy`).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sys
import time
from typing import Any

import gymnasium as gym
import numpy as np
import yaml

#: the sub-envs this process has built (the env index of the next one, per env runner process)
_ENVS_BUILT = {"n": 0}


def make_crane_env(ctx) -> Any:
    """The env creator registered with Ray: ``gym.make(env_id, **env_kwargs)``, seeded once
    per (worker, env index). ``ctx``: RLlib's EnvContext (a dict with ``worker_index``)."""
    import crane_env  # noqa: F401 - registers the envs in this worker

    env = gym.make(ctx["env_id"], **dict(ctx.get("env_kwargs") or {}))
    if ctx.get("seed") is not None:
        k = _ENVS_BUILT["n"]
        _ENVS_BUILT["n"] += 1
        worker = int(getattr(ctx, "worker_index", 0) or 0)
        env = SeedOnFirstReset(env, int(ctx["seed"]) + worker * int(ctx.get("envs_per_runner", 1)) + k)
    return env


class SeedOnFirstReset(gym.Wrapper):
    """Reset with this seed the first time (whatever seed the caller passes), then unseeded."""

    def __init__(self, env, seed: int):
        super().__init__(env)
        self.first_seed = int(seed)
        self._seeded = False

    def reset(self, *, seed=None, options=None):
        if not self._seeded:
            seed, self._seeded = self.first_seed, True
        return self.env.reset(seed=seed, options=options)


def obs_filter(env=None, spaces=None, device=None):
    """The env-to-module connector: VecNormalize-style observation normalisation."""
    from ray.rllib.connectors.env_to_module.mean_std_filter import MeanStdFilter

    return MeanStdFilter(clip_by_value=10.0)


#: SB3 PPO key -> RLlib PPOConfig.training key (n_steps and batch sizes handled apart)
_KEYS = {
    "gamma": "gamma",
    "gae_lambda": "lambda_",
    "n_epochs": "num_epochs",
    "batch_size": "minibatch_size",
    "learning_rate": "lr",
    "clip_range": "clip_param",
    "ent_coef": "entropy_coeff",
    "vf_coef": "vf_loss_coeff",
    "max_grad_norm": "grad_clip",
}
#: SB3 PPO defaults where RLlib's differ (SB3: no KL penalty, no value clipping, vf_coef 0.5,
#: max_grad_norm 0.5, separate policy and value networks, state-independent log std)
_SB3_DEFAULTS = {"vf_loss_coeff": 0.5, "grad_clip": 0.5, "use_kl_loss": False, "vf_clip_param": float("inf")}


def rllib_config(hp: dict[str, Any]) -> dict[str, Any]:
    """The PPOConfig.training arguments and model config for an SB3 PPO hyperparameter map."""
    unknown = [
        k
        for k in hp
        if k not in _KEYS
        and k not in ("n_steps", "n_envs", "n_timesteps", "policy", "normalize", "policy_kwargs", "env_kwargs")
    ]
    if unknown:
        raise ValueError(f"--engine rllib: no RLlib counterpart for the hyperparameters {', '.join(unknown)}")
    if hp.get("residual"):
        raise ValueError("--engine rllib does not train residual operators (use the SB3 engine)")
    training = dict(_SB3_DEFAULTS)
    for k, v in hp.items():
        if k in _KEYS:
            training[_KEYS[k]] = v
    training["train_batch_size_per_learner"] = int(hp.get("n_steps", 2048)) * int(hp.get("n_envs", 1))
    training.setdefault("minibatch_size", 64)
    training["grad_clip_by"] = "global_norm"
    pk = dict(hp.get("policy_kwargs") or {})
    arch = pk.pop("net_arch", [64, 64])
    if isinstance(arch, dict):  # SB3's {pi: [...], vf: [...]}: RLlib takes one list
        arch = arch.get("pi", [64, 64])
    pk.pop("log_std_init", None)  # RLlib's free log std starts at 0
    pk.pop("activation_fn", None)
    if pk:
        raise ValueError(f"--engine rllib: no RLlib counterpart for policy_kwargs {sorted(pk)}")
    model = {"fcnet_hiddens": list(arch), "fcnet_activation": "tanh", "vf_share_layers": False, "free_log_std": True}
    return {"training": training, "model": model}


def _flat(d: dict, prefix: str = "") -> dict[str, float]:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flat(v, key + "/"))
        elif isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool):
            if math.isfinite(float(v)):
                out[key] = float(v)
    return out


def evaluate_checkpoint(env_id: str, ckpt: str, n: int, env_kwargs: dict | None = None) -> float:
    """Mean raw return of the checkpoint's deterministic policy on the model-selection
    scenarios (seeds from agents.training.EVAL_SEED0, as train.py's EvalCallback)."""
    from agents.rllib_policy import load_rllib
    from agents.training import EVAL_SEED0

    env = gym.make(env_id, **(env_kwargs or {}))
    pol = load_rllib(ckpt, env)
    rets = []
    for k in range(n):
        obs, _ = env.reset(seed=EVAL_SEED0 + k)
        ret, done = 0.0, False
        while not done:
            a, _ = pol.predict(obs, deterministic=True)
            obs, r, term, trunc, _ = env.step(a)
            ret += float(r)
            done = term or trunc
        rets.append(ret)
    env.close()
    return float(np.mean(rets))


def prepare_rllib(args) -> dict[str, Any]:
    """Every check of ``train.py --engine rllib``'s arguments before anything is created
    (ValueError): RLlib's limits, then train.py's own (:func:`agents.training.prepare`). The
    plan: env id, the SB3 map (``n_envs`` the yml's or the override's, uncapped: with
    ``n_steps`` it sets the batch, not the envs here), its RLlib translation, env kwargs, counts."""
    from agents import training

    env_id = training.check_env_id(args.env)
    if training.check_algo(args.algo) != "ppo":
        raise ValueError("--engine rllib trains PPO only (--algo ppo)")
    if getattr(args, "residual", None):
        raise ValueError("--engine rllib does not train residual operators (use the SB3 engine)")
    if getattr(args, "demos", None) is not None:
        raise ValueError("--engine rllib does not warm-start from --demos (use the SB3 engine)")
    if args.resume is not None:
        raise ValueError("--engine rllib has no --resume yet: restore a checkpoint/ with Algorithm.from_checkpoint")
    runners = getattr(args, "env_runners", None)
    runners = 2 if runners is None else int(runners)
    if runners < 0:
        raise ValueError(f"--env-runners must be >= 0, got {runners}")
    per_runner = training._positive_int("--n-envs", args.n_envs) if args.n_envs is not None else 1
    batch_envs = int(training.load_hyperparams("ppo", env_id, args.hyperparams).get("n_envs", 1))
    plan = training.prepare(args)
    hp = dict(plan["hp"])
    hp["n_envs"] = batch_envs
    rl = rllib_config(hp)
    return {
        "env_id": env_id,
        "hp": hp,
        "rl": rl,
        "env_kwargs": dict(plan["env_kwargs"]),
        "timesteps": int(plan["timesteps"]),
        "runners": runners,
        "per_runner": per_runner,
    }


def train_rllib(args) -> dict[str, Any]:
    """Train PPO with RLlib from train.py's arguments (``--env-runners`` remote env runners,
    ``--n-envs`` sub-envs each, ``--ray`` a cluster address); returns the summary."""
    plan = prepare_rllib(args)
    state: dict[str, Any] = {"signal": None}

    from agents.training import stop_signals_caught

    with stop_signals_caught(state, "stopping after this iteration, saving the checkpoint"):
        return _train_rllib(args, plan, state)


def _train_rllib(args, plan: dict[str, Any], state: dict[str, Any]) -> dict[str, Any]:
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.tune.registry import register_env

    from agents.distributed import init_ray, shutdown_ray
    from agents.training import EVAL_SEED0, _run_dir, _say

    env_id, hp, rl, env_kwargs = plan["env_id"], plan["hp"], plan["rl"], plan["env_kwargs"]
    timesteps, runners, per_runner = plan["timesteps"], plan["runners"], plan["per_runner"]
    run = _run_dir(args.out, env_id, "rllib_ppo", args.seed)
    _say(f"run folder: {run}")
    with open(os.path.join(run, "config.yml"), "w") as f:
        yaml.safe_dump({env_id: hp}, f, sort_keys=False)
    with open(os.path.join(run, "rllib_config.json"), "w") as f:
        json.dump({**rl, "env_runners": runners, "envs_per_runner": per_runner, "seed": args.seed}, f, indent=2)
    with open(os.path.join(run, "args.yml"), "w") as f:
        yaml.safe_dump(vars(args), f, sort_keys=False)
    with open(os.path.join(run, "command.txt"), "w") as f:
        f.write(" ".join([os.path.basename(sys.executable), *sys.argv]) + "\n")

    started = init_ray(getattr(args, "ray", None))
    algo = writer = None
    t0 = time.time()
    interrupted, steps, it, best, best_steps, evals = False, 0, 0, -math.inf, None, []
    build_s = wall = 0.0
    try:
        register_env(env_id, make_crane_env)
        config = (
            PPOConfig()
            .environment(
                env_id,
                env_config={
                    "env_id": env_id,
                    "env_kwargs": env_kwargs,
                    "seed": args.seed,
                    "envs_per_runner": per_runner,
                },
            )
            .env_runners(
                num_env_runners=runners,
                num_envs_per_env_runner=per_runner,
                num_cpus_per_env_runner=1,
                env_to_module_connector=obs_filter,
                rollout_fragment_length="auto",
            )
            .learners(num_learners=0)
            .training(**rl["training"])
            .rl_module(model_config=DefaultModelConfig(**rl["model"]))
            .debugging(seed=args.seed, log_level="ERROR")
            .framework("torch")
        )
        algo = config.build_algo()
        build_s, t0 = time.time() - t0, time.time()  # steps/s over the training alone
        from torch.utils.tensorboard import SummaryWriter

        writer = SummaryWriter(os.path.join(run, "tb", "rllib_ppo"))
        next_eval = args.eval_freq if args.eval_freq > 0 else math.inf
        next_ckpt = args.checkpoint_freq if args.checkpoint_freq > 0 else math.inf
        _say(f"training PPO (RLlib) on {env_id}: {timesteps:,} steps, {runners} env runner(s), seed {args.seed}")
        try:
            while steps < timesteps and state["signal"] is None:
                result = algo.train()
                it += 1
                steps = int(result.get("num_env_steps_sampled_lifetime", 0)) or int(
                    result["env_runners"]["num_env_steps_sampled_lifetime"]
                )
                for k, v in _flat(
                    {"env_runners": result.get("env_runners", {}), "learners": result.get("learners", {})}
                ).items():
                    writer.add_scalar(k, v, steps)
                ret = result.get("env_runners", {}).get("episode_return_mean")
                if not getattr(args, "no_progress", False):
                    print(f"iter {it}: {steps} env steps, episode return {ret}", file=sys.stderr)
                if steps >= next_ckpt or steps >= next_eval:
                    ckpt = os.path.join(run, "checkpoints", f"ppo_{steps}_steps")
                    algo.save_to_path(ckpt)
                    if steps >= next_ckpt:
                        next_ckpt = (steps // args.checkpoint_freq + 1) * args.checkpoint_freq
                    if steps >= next_eval:
                        next_eval = (steps // args.eval_freq + 1) * args.eval_freq
                        m = evaluate_checkpoint(env_id, ckpt, args.eval_episodes, env_kwargs)
                        evals.append((steps, m))
                        writer.add_scalar("eval/mean_reward", m, steps)
                        if m > best:
                            best, best_steps = m, steps
                            shutil.rmtree(os.path.join(run, "best_checkpoint"), ignore_errors=True)
                            shutil.copytree(ckpt, os.path.join(run, "best_checkpoint"))
                        if args.checkpoint_freq <= 0:
                            shutil.rmtree(ckpt)
        except KeyboardInterrupt:
            interrupted = True
            print("interrupted: saving the checkpoint", file=sys.stderr)
        interrupted = interrupted or state["signal"] is not None
        algo.save_to_path(os.path.join(run, "checkpoint"))
        wall = time.time() - t0
    finally:
        if writer is not None:
            writer.close()
        if algo is not None:
            algo.stop()
        shutdown_ray(started)
    ckdir = os.path.join(run, "checkpoints")
    if os.path.isdir(ckdir) and not os.listdir(ckdir):
        os.rmdir(ckdir)
    if evals:
        np.savez(os.path.join(run, "evaluations.npz"), timesteps=[s for s, _ in evals], results=[m for _, m in evals])
    summary = {
        "env": env_id,
        "algo": "ppo",
        "engine": "rllib",
        "seed": args.seed,
        "env_kwargs": env_kwargs,
        "env_runners": runners,
        "envs_per_runner": per_runner,
        "timesteps": steps,
        "iterations": it,
        "build_time_s": round(build_s, 2),
        "wall_time_s": round(wall, 2),
        "env_steps_per_s": round(steps / wall, 1) if wall > 0 else None,
        "interrupted": interrupted,
        "signal": state["signal"],
        "best_mean_reward": None if not math.isfinite(best) else best,
        "best_timesteps": best_steps,
        "eval_seeds": [EVAL_SEED0, EVAL_SEED0 + args.eval_episodes - 1] if evals else None,
        "run_dir": run,
        "checkpoint": os.path.join(run, "checkpoint"),
        "best_checkpoint": os.path.join(run, "best_checkpoint") if evals else None,
    }
    with open(os.path.join(run, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2)
    return summary
