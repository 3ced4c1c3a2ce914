"""Registration of the environment ids with Gymnasium.

Only gymnasium is imported here, not the env layer: the entry points are strings, so
``import crane_env`` (or ``import crane_env.physics``) stays light and the environments are
imported when an id is first made.
"""

from __future__ import annotations

#: id -> (task, max_episode_steps, task version: CraneEnv's ``version``)
ENV_SPECS = {
    "CraneLift-v0": ("lift", 600, 0),
    "CraneRecover-v0": ("recover", 300, 0),
    "CraneLift-v1": ("lift", 600, 1),
    "CraneRecover-v1": ("recover", 300, 1),
}
ENV_IDS = tuple(ENV_SPECS)
ENTRY_POINT = "crane_env.envs.crane:CraneEnv"
#: ``gym.make_vec``'s default for every id: the batched env (crane_env.envs.vector)
VECTOR_ENTRY_POINT = "crane_env.envs.vector:vector_entry_point"


def register_envs() -> None:
    """Register every id with Gymnasium (idempotent; also the Gymnasium 0.26-0.29 plugin entry
    point)."""
    import gymnasium as gym

    for env_id, (task, steps, version) in ENV_SPECS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point=ENTRY_POINT,
                vector_entry_point=VECTOR_ENTRY_POINT,
                kwargs={"task": task, "version": version},
                max_episode_steps=steps,
            )
