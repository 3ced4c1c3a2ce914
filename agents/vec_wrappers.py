"""The training wrappers for the batched vector env (:class:`crane_env.envs.vector.CraneSB3VecEnv`).

The batched env steps the physics of its N crane envs in one call (threads over the compiled,
``nogil`` kernels), so it holds bare :class:`~crane_env.envs.crane.CraneEnv` objects and no
per-env Gymnasium wrappers. What ``train.py`` wraps each env in for SubprocVecEnv is done here
at the VecEnv level, with the same results per env:

- :class:`VecEpisodeSafety`: ``info["episode_safety"]`` at the end of each episode, as
  :class:`agents.train_callbacks.EpisodeSafety`;
- :class:`VecResidualAction`: the residual-learning problem over a scripted operator, as
  :class:`agents.residual.ResidualAction` (one operator per env, so each env's operator memory
  and the terminal observations are exactly those of the per-env wrapper).

SB3's ``VecMonitor`` gives the episode returns and lengths (``info["episode"]``).
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper


class VecEpisodeSafety(VecEnvWrapper):
    """``info["episode_safety"]`` (``overturned``, ``released``, ``cost``, ``peak_tilt_deg``)
    when an env's episode ends; ``info["is_success"]`` dropped where the task has none."""

    def __init__(self, venv):
        super().__init__(venv)
        first = venv.get_attr("task", [0])[0]
        self._has_success = bool(getattr(first, "has_success", True))
        self._cost = np.zeros(self.num_envs)
        self._peak = np.zeros(self.num_envs)

    def reset(self):
        obs = self.venv.reset()
        for i, info in enumerate(self.venv.reset_infos):
            self._restart(i, info)
        return obs

    def _restart(self, i: int, info: dict) -> None:
        self._cost[i] = 0.0
        self._peak[i] = float(info.get("tilt_deg", 0.0))
        if not self._has_success:
            info.pop("is_success", None)

    def step_wait(self):
        obs, rews, dones, infos = self.venv.step_wait()
        for i, info in enumerate(infos):
            self._cost[i] += float(info["cost"])
            self._peak[i] = max(self._peak[i], float(info["tilt_deg"]))
            if not self._has_success:
                info.pop("is_success", None)
            if dones[i]:
                info["episode_safety"] = {
                    "overturned": bool(info["overturned"]),
                    "released": bool(info["payload_released"]),
                    "cost": float(self._cost[i]),
                    "peak_tilt_deg": float(self._peak[i]),
                }
                self._restart(i, self.venv.reset_infos[i])
        return obs, rews, dones, infos


class VecResidualAction(VecEnvWrapper):
    """The residual problem over the scripted operator ``base`` for every env of the batch:
    action a -> applied clip(b + scale a, -1, 1) (through the limiter when ``limited``), the
    observation the env's then b. Per env exactly :class:`agents.residual.ResidualAction`."""

    def __init__(self, venv, base: str = "lift", scale: float = 0.5, limited: bool = False):
        from agents.policies import make_policy
        from agents.residual import _augmented_space, _limiter, check_residual

        cfg = check_residual({"base": base, "scale": scale, "limited": limited})
        envs = venv.envs
        self.base_name, self.scale, self.limited = cfg["base"], cfg["scale"], cfg["limited"]
        self.bases = [make_policy(self.base_name, e) for e in envs]
        limiters = [_limiter(e, self.limited) for e in envs]
        self._given = [g for g, _ in limiters]
        self.limiters = [lim for _, lim in limiters]
        super().__init__(venv, observation_space=_augmented_space(envs[0]))
        n_act = venv.action_space.shape[0]
        self._b = np.zeros((self.num_envs, n_act), dtype=np.float32)
        self._obs = None
        self._applied = None

    def _restart(self, i: int, obs_i: np.ndarray) -> None:
        self.bases[i].reset()
        if self.limiters[i] is not None:
            self.limiters[i].reset()
        self._b[i] = self.bases[i].predict(obs_i)[0]

    def _augment(self, obs: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(obs, dtype=np.float32), b], axis=-1).astype(np.float32)

    def reset(self):
        obs = self.venv.reset()
        for i in range(self.num_envs):
            self._restart(i, obs[i])
        self._obs = obs
        return self._augment(obs, self._b)

    def step_async(self, actions) -> None:
        a = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, -1)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"actions must be finite, got {actions!r}")
        applied = np.clip(self._b + self.scale * np.clip(a, -1.0, 1.0), -1.0, 1.0).astype(np.float32)
        for i, lim in enumerate(self.limiters):
            if lim is not None:
                self._given[i].action = applied[i]
                applied[i] = lim.predict(self._obs[i])[0]
        self._applied = applied
        self.venv.step_async(applied)

    def step_wait(self):
        obs, rews, dones, infos = self.venv.step_wait()
        for i, info in enumerate(infos):
            info["base_action"] = self._b[i].copy()
            info["applied_action"] = self._applied[i].copy()
            if dones[i]:
                # the episode's last observation, augmented as the per-env wrapper returns it
                term = info["terminal_observation"]
                b_term = self.bases[i].predict(term)[0]
                info["terminal_observation"] = self._augment(term, b_term)
                self._restart(i, obs[i])
            else:
                self._b[i] = self.bases[i].predict(obs[i])[0]
        self._obs = obs
        return self._augment(obs, self._b), rews, dones, infos


__all__ = ["VecEpisodeSafety", "VecResidualAction"]
