"""Residual operators: a learned correction on top of a scripted operator.

Residual reinforcement learning (Johannink et al., "Residual Reinforcement Learning for Robot
Control", ICRA 2019; Silver et al., "Residual Policy Learning", 2018): the agent's action ``a``
is added, times ``scale``, to the action ``b`` of a scripted base operator (both in the env's
[-1, 1] action units) and the sum is clipped,

    env action = clip(b + scale a, -1, 1),

so a policy that outputs zeros is the scripted operator, and learning starts from its
behaviour instead of from random valve commands. The observation is the env's with ``b``
appended, so the policy sees what it corrects.

- :class:`ResidualAction` turns an env into that learning problem (train.py ``--residual``);
- :class:`ResidualPolicy` runs a trained residual model with its base operator behind the same
  ``predict`` as every other policy (``make_policy`` builds it from a run folder whose
  ``config.yml`` has a ``residual`` entry).
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np


def check_residual(residual: Any) -> dict[str, Any] | None:
    """The ``residual`` hyperparameter entry, validated: None or ``{"base": name, "scale": s,
    "limited": bool}`` with a scripted operator's name, 0 < s <= 2 and ``limited`` (default
    False: the sum goes through the load-chart limiter)."""
    if residual is None or residual is False:
        return None
    from agents.policies import POLICY_NAMES

    if isinstance(residual, str):
        residual = {"base": residual}
    if not isinstance(residual, dict) or "base" not in residual:
        raise ValueError(f"residual must be a scripted operator's name or {{base: name, scale: s}}, got {residual!r}")
    base = str(residual["base"])
    operators = [n for n in POLICY_NAMES if n != "oracle"]  # the oracle plays back a scenario's search
    if base not in operators:
        raise ValueError(f"residual base must be a scripted operator ({', '.join(operators)}), got {base!r}")
    scale = float(residual.get("scale", 0.5))
    if not (math.isfinite(scale) and 0.0 < scale <= 2.0):
        raise ValueError(f"residual scale must be in (0, 2], got {residual.get('scale')!r}")
    limited = residual.get("limited", False)
    if not isinstance(limited, bool):
        raise ValueError(f"residual limited must be true or false, got {limited!r}")
    return {"base": base, "scale": scale, "limited": limited}


class _Given:
    """An 'operator' whose action is set from outside (the residual sum fed to a limiter)."""

    def __init__(self, n_actions: int):
        self.n_actions = n_actions
        self.action = None

    def reset(self) -> None:
        pass

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        return self.action, state


def _limiter(env: gym.Env, limited: bool):
    if not limited:
        return None, None
    from agents.scripted import LoadChartLimiter

    given = _Given(int(env.action_space.shape[0]))
    return given, LoadChartLimiter(given, env)


def _augmented_space(env: gym.Env) -> gym.spaces.Box:
    obs, act = env.observation_space, env.action_space
    low = np.concatenate([obs.low.astype(np.float32), act.low.astype(np.float32)])
    high = np.concatenate([obs.high.astype(np.float32), act.high.astype(np.float32)])
    return gym.spaces.Box(low, high, dtype=np.float32)


class ResidualAction(gym.Wrapper):
    """The env as a residual-learning problem over the scripted operator ``base``.

    Action: the correction ``a`` (the env's action space), applied as ``clip(b + scale a, -1,
    1)`` with ``b`` the base operator's action for the current observation. Observation: the
    env's, then ``b`` (n + n_actions entries). ``info["base_action"]`` and
    ``info["applied_action"]`` report both. The base operator's episode memory is cleared at
    every reset. A NaN or infinite correction raises ValueError (as the env does). With the
    release action (Recover) the sum applies there too: from a base that keeps the payload
    (-1), a release (> 0) needs scale > 1. ``limited``: the sum then passes a
    :class:`~agents.scripted.LoadChartLimiter` (the load-chart limiter, share 0.9; the safety
    device acts on what is applied, learned part included).
    """

    def __init__(self, env: gym.Env, base: str = "lift", scale: float = 0.5, limited: bool = False):
        super().__init__(env)
        from agents.policies import make_policy

        cfg = check_residual({"base": base, "scale": scale, "limited": limited})
        self.base_name, self.scale, self.limited = cfg["base"], cfg["scale"], cfg["limited"]
        self.base = make_policy(self.base_name, env.unwrapped)
        self._given, self.limiter = _limiter(env.unwrapped, self.limited)
        self.observation_space = _augmented_space(env)
        self._b = np.zeros(env.action_space.shape, dtype=np.float32)
        self._obs = None

    def _augment(self, obs: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(obs, dtype=np.float32), self._b]).astype(np.float32)

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.base.reset()
        if self.limiter is not None:
            self.limiter.reset()
        self._b, _ = self.base.predict(obs)
        self._obs = obs
        return self._augment(obs), info

    def step(self, action):
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {action!r}")
        applied = np.clip(self._b + self.scale * np.clip(a, -1.0, 1.0), -1.0, 1.0).astype(np.float32)
        if self.limiter is not None:
            self._given.action = applied
            applied, _ = self.limiter.predict(self._obs)
        obs, reward, terminated, truncated, info = self.env.step(applied)
        info["base_action"] = self._b.copy()
        info["applied_action"] = applied
        self._b, _ = self.base.predict(obs)
        self._obs = obs
        return self._augment(obs), reward, terminated, truncated, info


class ResidualPolicy:
    """A trained residual model (an :class:`agents.policies.SB3Policy` over the augmented
    observation) and its base operator, behind the SB3 ``predict`` call: for one observation
    ``(n,)`` or a batch ``(n_envs, n)``, the applied action ``clip(b + scale a, -1, 1)``."""

    def __init__(self, inner: Any, env: gym.Env, base: str, scale: float, limited: bool = False):
        from agents.policies import make_policy

        cfg = check_residual({"base": base, "scale": scale, "limited": limited})
        self.inner = inner
        self.base_name, self.scale, self.limited = cfg["base"], cfg["scale"], cfg["limited"]
        self.base = make_policy(self.base_name, env)
        self._given, self.limiter = _limiter(getattr(env, "unwrapped", env), self.limited)
        self.path = getattr(inner, "path", "")

    def reset(self) -> None:
        self.base.reset()
        if self.limiter is not None:
            self.limiter.reset()

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        o = np.asarray(obs, dtype=np.float32)
        single = o.ndim == 1
        o2 = o.reshape(1, -1) if single else o
        b, _ = self.base.predict(o2, episode_start=episode_start)
        b = np.asarray(b, dtype=np.float32).reshape(o2.shape[0], -1)
        aug = np.concatenate([o2, b], axis=1)
        a, state = self.inner.predict(aug[0] if single else aug, state, episode_start, deterministic)
        applied = np.clip(b + self.scale * np.asarray(a, dtype=np.float32).reshape(b.shape), -1.0, 1.0)
        applied = applied.astype(np.float32)
        if self.limiter is not None:
            self._given.action = applied
            applied, _ = self.limiter.predict(o2, episode_start=episode_start)
            applied = np.asarray(applied, dtype=np.float32).reshape(b.shape)
        return (applied[0] if single else applied), state


__all__ = ["ResidualAction", "ResidualPolicy", "check_residual"]
