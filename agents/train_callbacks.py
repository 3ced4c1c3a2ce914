"""The safety wrappers and the training callbacks of :mod:`agents.training` (moved here unchanged;
every name stays importable from :mod:`agents.training`): the fixed evaluation scenario set, the per-episode
safety statistics, the SB3 callbacks that log them, :func:`safety_means`."""

from __future__ import annotations

import contextlib
import csv
import os
import sys
from collections import deque
from copy import deepcopy

import gymnasium as gym
import numpy as np

from agents.train_cli import EVAL_SEED0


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


class EpisodeSafety(gym.Wrapper):
    """Adds ``info["episode_safety"]`` at the end of every episode: ``overturned``,
    ``released``, ``cost`` (the sum of ``info["cost"]``, steps below the margin threshold) and
    ``peak_tilt_deg``; drops ``info["is_success"]`` where the task has no success condition
    (Recover), so SB3 logs no success rate for it."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self._has_success = bool(getattr(env.unwrapped.task, "has_success", True))
        self._cost, self._peak = 0.0, 0.0

    def reset(self, **kw):
        obs, info = self.env.reset(**kw)
        self._cost, self._peak = 0.0, float(info.get("tilt_deg", 0.0))
        if not self._has_success:
            info.pop("is_success", None)
        return obs, info

    def step(self, action):
        obs, r, term, trunc, info = self.env.step(action)
        self._cost += float(info["cost"])
        self._peak = max(self._peak, float(info["tilt_deg"]))
        if not self._has_success:
            info.pop("is_success", None)
        if term or trunc:
            info["episode_safety"] = {
                "overturned": bool(info["overturned"]),
                "released": bool(info["payload_released"]),
                "cost": self._cost,
                "peak_tilt_deg": self._peak,
            }
        return obs, r, term, trunc, info


# ---------------------------------------------------------------------------- callbacks
def _vec_normalize(venv):
    """The first VecNormalize in a VecEnv's wrapper chain, or None."""
    from stable_baselines3.common.vec_env import VecEnvWrapper, VecNormalize

    while isinstance(venv, VecEnvWrapper):
        if isinstance(venv, VecNormalize):
            return venv
        venv = venv.venv
    return None


def sync_normalization(training_env, eval_env) -> None:
    """The evaluation env's VecNormalize statistics set to the training env's (SB3's
    ``sync_envs_normalization`` for wrapper chains that differ: each env's first VecNormalize)."""
    train_norm, eval_norm = _vec_normalize(training_env), _vec_normalize(eval_env)
    if train_norm is not None and eval_norm is not None:
        eval_norm.obs_rms = deepcopy(train_norm.obs_rms)
        eval_norm.ret_rms = deepcopy(train_norm.ret_rms)


@contextlib.contextmanager
def _sb3_sync_skipped():
    """SB3's EvalCallback without its own normalisation sync (done by ``sync_normalization``)."""
    import stable_baselines3.common.callbacks as cb

    saved = cb.sync_envs_normalization
    cb.sync_envs_normalization = lambda *a, **k: None
    try:
        yield
    finally:
        cb.sync_envs_normalization = saved


def _callbacks():
    """The callback classes (SB3 imported only when training)."""
    from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

    class SafetyLogger(BaseCallback):
        """Training episodes' safety figures over the last ``window`` episodes, logged as
        ``rollout/overturn_rate``, ``rollout/release_rate`` (with a release action),
        ``rollout/ep_cost_mean`` and ``rollout/peak_tilt_mean`` beside SB3's ``ep_rew_mean``."""

        def __init__(self, release: bool, window: int = 100):
            super().__init__()
            self.release = release
            self.episodes: deque = deque(maxlen=window)

        def _record(self) -> None:
            if self.episodes:
                for k, v in safety_means(list(self.episodes), self.release).items():
                    self.logger.record(f"rollout/{k}", v)

        def _on_step(self) -> bool:
            ended = [i["episode_safety"] for i in self.locals.get("infos", ()) if "episode_safety" in i]
            if ended:
                self.episodes.extend(ended)
                self._record()
            return True

        def _on_rollout_end(self) -> None:
            self._record()

    class SafetyEvalCallback(EvalCallback):
        """SB3's EvalCallback, also logging the evaluation episodes' ``eval/overturn_rate``,
        ``eval/release_rate``, ``eval/ep_cost_mean``, ``eval/peak_tilt_mean`` (and a row of
        ``eval/safety.csv``); it saves the training env's VecNormalize statistics with every new
        best model (``best_model_vecnormalize.pkl``), the ones that model was evaluated with."""

        def __init__(self, *a, release: bool, **kw):
            super().__init__(*a, **kw)
            self.release = release
            self._eval_episodes: list[dict] = []
            self.last: dict | None = None

        def _log_success_callback(self, locals_, globals_) -> None:
            super()._log_success_callback(locals_, globals_)
            info = locals_["info"]
            if locals_["done"] and "episode_safety" in info:
                self._eval_episodes.append(info["episode_safety"])
                for k, v in safety_means(self._eval_episodes, self.release).items():
                    self.logger.record(f"eval/{k}", v)

        def _on_step(self) -> bool:
            due = self.eval_freq > 0 and self.n_calls % self.eval_freq == 0
            if due:
                self._eval_episodes = []
                sync_normalization(self.training_env, self.eval_env)
            # SB3's own sync walks both wrapper chains in step and asserts they match; the
            # batched training env has its wrappers at the VecEnv level (agents.vec_wrappers),
            # the evaluation env per env: synced above instead
            with _sb3_sync_skipped():
                go_on = super()._on_step()
            if due and self._eval_episodes:
                self.last = {"timesteps": int(self.num_timesteps), "mean_reward": float(self.last_mean_reward)}
                self.last.update(safety_means(self._eval_episodes, self.release))
                if self._is_success_buffer:
                    self.last["success_rate"] = float(np.mean(self._is_success_buffer))
                if self.log_path is not None:
                    path = os.path.join(os.path.dirname(self.log_path), "safety.csv")
                    new = not os.path.exists(path)
                    with open(path, "a", newline="") as f:
                        w = csv.DictWriter(f, fieldnames=list(self.last))
                        if new:
                            w.writeheader()
                        w.writerow(self.last)
                if self.verbose >= 1:
                    print(
                        "Eval safety: "
                        + ", ".join(f"{k} {v:.3g}" for k, v in self.last.items() if k not in ("timesteps",)),
                        flush=True,
                    )
            return go_on

    class SaveBestStats(BaseCallback):
        """Called on each new best model: saves the training env's VecNormalize beside it."""

        def __init__(self, path: str):
            super().__init__()
            self.path = path

        def _on_step(self) -> bool:
            vn = self.model.get_vec_normalize_env()
            if vn is not None:
                vn.save(self.path)
            return True

    class StopOnSignal(BaseCallback):
        """Stops the training at the next env step once a stop signal came (train() records it);
        says when training starts (the CLI's second line)."""

        def __init__(self, state: dict, message: str):
            super().__init__()
            self.state = state
            self.message = message

        def _on_training_start(self) -> None:
            _say(self.message)

        def _on_step(self) -> bool:
            return self.state["signal"] is None

    return SafetyLogger, SafetyEvalCallback, SaveBestStats, StopOnSignal


def safety_means(episodes: list[dict], release: bool) -> dict[str, float]:
    """Means over ``info["episode_safety"]`` dicts: overturn rate, release rate (when the env can
    release), episode cost, peak tilt."""
    out = {"overturn_rate": float(np.mean([e["overturned"] for e in episodes]))}
    if release:
        out["release_rate"] = float(np.mean([e["released"] for e in episodes]))
    out["ep_cost_mean"] = float(np.mean([e["cost"] for e in episodes]))
    out["peak_tilt_mean"] = float(np.mean([e["peak_tilt_deg"] for e in episodes]))
    return out


def _say(text: str, stream=None) -> None:
    """Print and flush; a closed terminal (after SIGHUP) is not an error."""
    try:
        print(text, file=stream or sys.stdout, flush=True)
    except (OSError, ValueError):
        pass
