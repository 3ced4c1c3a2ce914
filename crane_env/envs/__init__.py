"""Gymnasium environments: ``CraneLift-v0`` and ``CraneRecover-v0`` (one class, a task flag)."""

from crane_env.envs.crane import CraneEnv
from crane_env.envs.scenario import FRICTION_LEVELS, RewardWeights, Scenario, ScenarioRanges

ENV_IDS = ("CraneLift-v0", "CraneRecover-v0")


def register_envs() -> None:
    """Register both ids with Gymnasium (idempotent; also the plugin entry point)."""
    import gymnasium as gym

    specs = {
        "CraneLift-v0": dict(kwargs={"task": "lift"}, max_episode_steps=600),
        "CraneRecover-v0": dict(kwargs={"task": "recover"}, max_episode_steps=300),
    }
    for env_id, spec in specs.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point="crane_env.envs.crane:CraneEnv", **spec)


__all__ = ["CraneEnv", "Scenario", "ScenarioRanges", "RewardWeights", "FRICTION_LEVELS", "ENV_IDS", "register_envs"]
