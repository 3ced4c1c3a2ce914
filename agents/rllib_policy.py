"""An RLlib PPO checkpoint (``train.py --engine rllib``) behind the ``predict`` of every other
policy, so ``evaluate.py`` and ``make_policy`` take it beside the SB3 zips and the scripted
operators.

It loads only what acting needs, without starting Ray: the RLModule (from
``learner_group/learner/rl_module/default_policy``) and the observation statistics of the
``MeanStdFilter`` env-to-module connector (``env_runner/env_to_module_connector``), and it acts
as RLlib's env runner does, deterministically: filter the observation (frozen statistics),
``forward_inference``, the action distribution's deterministic sample, then the module-to-env
step of RLlib's default ``normalize_actions`` (unsquash from [-1, 1] to the action space,
clipped).
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

_MODULE = os.path.join("learner_group", "learner", "rl_module", "default_policy")
_FILTER = os.path.join("env_runner", "env_to_module_connector", "MeanStdFilter")


def is_rllib_path(path: str) -> bool:
    """A folder that is an RLlib checkpoint or a ``--engine rllib`` run folder."""
    try:
        resolve_checkpoint(path)
        return True
    except (FileNotFoundError, NotADirectoryError):
        return False


def resolve_checkpoint(path: str, which: str = "best") -> str:
    """The checkpoint folder for ``path``: the folder itself when it is one (has
    ``rllib_checkpoint.json``), else a run folder's ``best_checkpoint/`` (the best on the
    model-selection seeds; ``which="best"``, where an evaluation saved one), else its final
    ``checkpoint/`` (as :func:`agents.policies.resolve_model` does for SB3 run folders)."""
    if which not in ("best", "final"):
        raise ValueError(f"which must be 'best' or 'final', got {which!r}")
    if not os.path.isdir(path):
        raise NotADirectoryError(f"no folder at {path!r}")
    names = ("best_checkpoint", "checkpoint") if which == "best" else ("checkpoint",)
    for cand in (path, *(os.path.join(path, n) for n in names)):
        if os.path.isfile(os.path.join(cand, "rllib_checkpoint.json")):
            return cand
    raise FileNotFoundError(f"{path!r} is neither an RLlib checkpoint nor a run folder with checkpoint/ in it")


def checkpoint_label(ckpt: str) -> str:
    """``<run>:best``, ``<run>:final`` or ``<run>:<N>_steps`` for a checkpoint of a
    ``--engine rllib`` run folder (the label evaluate.py gives it), else the folder's name."""
    import re

    path = os.path.abspath(ckpt)
    folder, name = os.path.split(path)
    if name in ("best_checkpoint", "checkpoint"):
        return f"{os.path.basename(folder)}:" + ("best" if name == "best_checkpoint" else "final")
    if os.path.basename(folder) == "checkpoints":
        m = re.fullmatch(r".+_(\d+_steps)", name)
        return f"{os.path.basename(os.path.dirname(folder))}:{m[1] if m else name}"
    return name


class RLlibPolicy:
    """A trained RLModule with its observation filter, as a crane policy."""

    def __init__(self, module, obs_filter=None, action_space=None, path: str = ""):
        self.module = module
        self.obs_filter = obs_filter
        self.action_space = action_space
        self.path = path
        self._dist = module.get_inference_action_dist_cls()

    def reset(self) -> None:
        pass

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        if self.obs_filter is None:
            return np.asarray(obs, dtype=np.float32)
        return np.asarray(self.obs_filter(np.asarray(obs), update=False), dtype=np.float32)

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        import torch
        from ray.rllib.core import Columns
        from ray.rllib.utils.spaces.space_utils import unsquash_action

        x = torch.from_numpy(self.normalize(obs)[None])
        with torch.no_grad():
            out = self.module.forward_inference({Columns.OBS: x})
            dist = self._dist.from_logits(out[Columns.ACTION_DIST_INPUTS])
            a = (dist.to_deterministic() if deterministic else dist).sample()
        a = a[0].numpy()
        if self.action_space is not None:
            a = unsquash_action(a, self.action_space).astype(self.action_space.dtype)
        return a, state


def _load_filter(ckpt: str):
    """RLlib's own MeanStdFilter (ray.rllib.utils.filter) with the checkpoint's statistics,
    rebuilt as the connector's ``set_state`` does (its ``from_checkpoint`` needs the env's
    spaces, which the checkpoint does not hold)."""
    path = os.path.join(ckpt, _FILTER, "state.pkl")
    if not os.path.isfile(path):
        return None
    import pickle

    from ray.rllib.utils.filter import MeanStdFilter, RunningStat

    with open(path, "rb") as f:
        state = pickle.load(f)
    agent = next(iter(state.values()))
    stats = agent["running_stats"]
    if len(stats) != 1:
        raise ValueError(f"{ckpt!r}: a filter over a nested observation ({len(stats)} parts), not a Box")
    filt = MeanStdFilter(
        agent["shape"], demean=agent["de_mean_to_zero"], destd=agent["de_std_to_one"], clip=agent["clip_by_value"]
    )
    filt.running_stats = RunningStat.from_state(stats[0])
    return filt


def load_rllib(path: str, env: Any) -> RLlibPolicy:
    """The policy of an RLlib PPO checkpoint or run folder, checked against ``env``'s spaces."""
    from ray.rllib.core.rl_module.rl_module import RLModule

    ckpt = resolve_checkpoint(path)
    module = RLModule.from_checkpoint(os.path.join(ckpt, _MODULE))
    obs_space, act_space = env.observation_space, env.action_space
    m_obs, m_act = getattr(module, "observation_space", None), getattr(module, "action_space", None)
    if m_obs is not None and m_act is not None and (m_obs.shape != obs_space.shape or m_act.shape != act_space.shape):
        env_id = getattr(getattr(env, "spec", None), "id", type(env).__name__)
        raise ValueError(
            f"{path!r} was trained for observations {m_obs.shape} and actions {m_act.shape}, but {env_id} has "
            f"{obs_space.shape} and {act_space.shape}: a model trained for another env"
        )
    module.eval()
    policy = RLlibPolicy(module, _load_filter(ckpt), act_space, ckpt)
    from agents.policies import run_config

    hp = run_config(ckpt, getattr(getattr(env, "spec", None), "id", None)) or {}
    policy.env_kwargs = dict(hp.get("env_kwargs") or {})  # the run's (config.yml), as for SB3 models
    stats = os.path.join(ckpt, _FILTER, "state.pkl")
    policy.stats = stats if os.path.isfile(stats) else None
    return policy
