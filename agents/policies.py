"""``make_policy(name_or_path, env)``: a scripted operator by name or a trained SB3 model."""

from __future__ import annotations

import difflib
import os
from typing import Any

import numpy as np

from agents.scripted import SCRIPTED, LiftOperator, LoadMomentLimiter

#: every policy name make_policy knows
POLICY_NAMES = (*SCRIPTED, "lift-limited")
ALGOS = ("ppo", "sac", "td3")


class SB3Policy:
    """A loaded SB3 model, with its VecNormalize observation statistics applied (when the run
    folder has a ``vecnormalize.pkl``), behind the same ``predict`` as the scripted operators."""

    def __init__(self, model, obs_rms=None, clip_obs: float = 10.0, epsilon: float = 1e-8, path: str = ""):
        self.model = model
        self.obs_rms = obs_rms
        self.clip_obs = clip_obs
        self.epsilon = epsilon
        self.path = path

    def reset(self) -> None:
        pass

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        if self.obs_rms is None:
            return obs
        o = (obs - self.obs_rms.mean) / np.sqrt(self.obs_rms.var + self.epsilon)
        return np.clip(o, -self.clip_obs, self.clip_obs).astype(np.float32)

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        return self.model.predict(self.normalize(np.asarray(obs)), state, episode_start, deterministic)


def _suggest(name: str) -> str:
    close = difflib.get_close_matches(name, POLICY_NAMES, n=1)
    hint = f" Did you mean {close[0]!r}?" if close else ""
    return f"unknown policy {name!r}.{hint} Known: {', '.join(POLICY_NAMES)}, or a path to an SB3 .zip"


def load_sb3(path: str, env: Any, device: str = "cpu") -> SB3Policy:
    """Load an SB3 PPO/SAC/TD3 .zip (trying each) and the ``vecnormalize.pkl`` next to it."""
    if not os.path.isfile(path):
        raise FileNotFoundError(f"no model file at {path!r}")
    import stable_baselines3 as sb3

    model, errors = None, []
    for name in ALGOS:
        try:
            model = getattr(sb3, name.upper()).load(path, device=device)
            break
        except Exception as e:  # noqa: BLE001 - the wrong class raises various errors
            errors.append(f"{name}: {type(e).__name__}: {e}")
    if model is None:
        raise ValueError(f"{path!r} is not a PPO, SAC or TD3 model: " + "; ".join(errors))
    residual = _residual_config(path, env)
    obs_space, act_space = env.observation_space, env.action_space
    if residual is not None:
        from agents.residual import _augmented_space

        obs_space = _augmented_space(env)
    if model.observation_space.shape != obs_space.shape or model.action_space.shape != act_space.shape:
        env_id = getattr(getattr(env, "spec", None), "id", type(env).__name__)
        raise ValueError(
            f"{path!r} was trained for observations {model.observation_space.shape} and actions "
            f"{model.action_space.shape}, but {env_id} has {obs_space.shape} and {act_space.shape}"
            + (" (its observation with the residual base action appended)" if residual is not None else "")
            + ": a model trained for another env"
        )
    obs_rms, clip_obs, eps = None, 10.0, 1e-8
    stats = os.path.join(os.path.dirname(os.path.abspath(path)), "vecnormalize.pkl")
    if os.path.isfile(stats):
        import pickle

        with open(stats, "rb") as f:
            vn = pickle.load(f)
        if getattr(vn, "norm_obs", False):
            obs_rms, clip_obs, eps = vn.obs_rms, vn.clip_obs, vn.epsilon
    policy = SB3Policy(model, obs_rms, clip_obs, eps, path)
    if residual is not None:
        from agents.residual import ResidualPolicy

        return ResidualPolicy(policy, env, **residual)
    return policy


def _residual_config(path: str, env: Any) -> dict | None:
    """The ``residual`` entry of the run's ``config.yml`` (next to the model, or one folder up
    for checkpoints), validated; None for a plain model."""
    import yaml

    from agents.residual import check_residual

    here = os.path.dirname(os.path.abspath(path))
    for folder in (here, os.path.dirname(here)):
        cfg = os.path.join(folder, "config.yml")
        if os.path.isfile(cfg):
            with open(cfg) as f:
                table = yaml.safe_load(f) or {}
            if not isinstance(table, dict) or not all(isinstance(v, dict) for v in table.values()):
                return None  # not a train.py config
            env_id = getattr(getattr(env, "spec", None), "id", None)
            hp = table.get(env_id) if env_id in table else next(iter(table.values()), {})
            return check_residual((hp or {}).get("residual"))
    return None


def make_policy(name_or_path: str, env: Any, **kw):
    """A policy with ``predict(obs, state, episode_start, deterministic)`` for ``env``.

    Names: ``no-action``, ``stop``, ``raise-boom``, ``drop-load``, ``retract-raise`` (tilt
    responses, :mod:`agents.scripted`), ``lift`` and ``lift-limited`` (LiftOperator, alone or in
    a LoadMomentLimiter); anything ending in ``.zip`` or naming a file is an SB3 model (a
    residual one, :mod:`agents.residual`, when its run's ``config.yml`` says so).
    """
    name = str(name_or_path)
    if name in SCRIPTED:
        return SCRIPTED[name](env, **kw)
    if name == "lift-limited":
        return LoadMomentLimiter(LiftOperator(env), env, **kw)
    if os.path.isdir(name):  # issue 16: an RLlib checkpoint or --engine rllib run folder
        from agents.rllib_policy import load_rllib

        return load_rllib(name, env)
    if name.endswith(".zip") or os.sep in name or os.path.exists(name):
        return load_sb3(name, env, **kw)
    raise ValueError(_suggest(name))
