"""Wrappers for other ecosystems.

:class:`SafetyGymnasiumEnv`: the Safety-Gymnasium step API, ``step(action) -> (obs, reward,
cost, terminated, truncated, info)``, for safe-RL libraries written against it (OmniSafe,
FSRL and others). The cost is the env's ``info["cost"]``: 1 while the stability margin is
below ``RewardWeights.margin_threshold`` (0.3 m by default), else 0; an episode's cost is the
number of control steps spent that close to tipping. ``reset`` is Gymnasium's.

Import it from here (``from crane_env.wrappers import SafetyGymnasiumEnv``); it needs only
gymnasium::

    env = SafetyGymnasiumEnv(gym.make("CraneRecover-v0"))
    obs, info = env.reset(seed=0)
    obs, reward, cost, terminated, truncated, info = env.step(env.action_space.sample())

Put it outermost: Gymnasium wrappers above it would expect five return values.
"""

from __future__ import annotations

import gymnasium as gym


class SafetyGymnasiumEnv(gym.Wrapper):
    """Safety-Gymnasium style env: ``step`` returns ``(obs, reward, cost, terminated, truncated,
    info)`` with the cost from ``info[cost_key]`` (a KeyError names the key if the env has none:
    at ``reset``, whose info reports the cost too, before any step has moved the env).
    ``reset`` returns ``(obs, info)`` as in Gymnasium (and Safety-Gymnasium)."""

    def __init__(self, env: gym.Env, cost_key: str = "cost"):
        super().__init__(env)
        self.cost_key = cost_key

    def _check(self, info: dict) -> None:
        if self.cost_key not in info:
            raise KeyError(f"the wrapped env's info has no {self.cost_key!r}: not a cost-reporting env")

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._check(info)
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._check(info)
        return obs, reward, float(info[self.cost_key]), terminated, truncated, info


__all__ = ["SafetyGymnasiumEnv"]
