"""``make_policy(name_or_path, env)``: a scripted operator by name or a trained SB3 model."""

from __future__ import annotations

import difflib
import os
import re
import warnings
from typing import Any

import numpy as np

from agents.scripted import (
    SCRIPTED,
    SET_DOWN,
    SET_DOWN_TILT_DEG,
    SLEW_S,
    SLEW_TILT_DEG,
    LiftOperator,
    LoadChartLimiter,
    LoadMomentLimiter,
    SequencedLiftOperator,
    TiltGuard,
)

#: every policy name make_policy knows
POLICY_NAMES = (
    *SCRIPTED,
    "lift-limited",
    "lift-guarded",
    "lift-guarded-down",
    "lift-guarded-slew",
    "lift-limited-v0",
    "oracle",
)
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


def stats_path(model_path: str) -> str | None:
    """The VecNormalize statistics that belong to a model file, or None:

    - ``<stem>_vecnormalize.pkl`` beside it (``best_model.zip`` -> ``best_model_vecnormalize.pkl``,
      saved with each new best model);
    - for an SB3 checkpoint ``<prefix>_<N>_steps.zip``, ``<prefix>_vecnormalize_<N>_steps.pkl``;
    - ``<stem>/vecnormalize.pkl`` (an rl-baselines3-zoo run: ``<env>.zip`` and ``<env>/``);
    - ``vecnormalize.pkl`` beside it: the final model's (``model.zip``, the bundled policies); for
      any other model a warning says the statistics may not be its own.
    """
    folder, name = os.path.split(os.path.abspath(model_path))
    stem = name[:-4] if name.endswith(".zip") else name
    own = os.path.join(folder, f"{stem}_vecnormalize.pkl")
    if os.path.isfile(own):
        return own
    m = re.fullmatch(r"(.+)_(\d+)_steps", stem)
    if m:
        ck = os.path.join(folder, f"{m[1]}_vecnormalize_{m[2]}_steps.pkl")
        if os.path.isfile(ck):
            return ck
    zoo = os.path.join(folder, stem, "vecnormalize.pkl")  # rl-baselines3-zoo: <env>.zip, <env>/vecnormalize.pkl
    if os.path.isfile(zoo):
        return zoo
    final = os.path.join(folder, "vecnormalize.pkl")
    if os.path.isfile(final):
        if stem != "model":
            warnings.warn(
                f"{model_path}: no normalisation statistics of its own ({stem}_vecnormalize.pkl); using "
                f"{final}, the final model's, which may not match it",
                stacklevel=2,
            )
        return final
    return None


def resolve_model(spec: str, which: str = "best") -> str:
    """A model file from a path: a ``.zip`` as is; a run folder of train.py gives its best model
    (``which="best"``, where an evaluation saved one) or its final ``model.zip``."""
    if which not in ("best", "final"):
        raise ValueError(f"which must be 'best' or 'final', got {which!r}")
    if os.path.isdir(spec):
        best, final = os.path.join(spec, "best_model.zip"), os.path.join(spec, "model.zip")
        for path in (best, final) if which == "best" else (final,):
            if os.path.isfile(path):
                return path
        raise FileNotFoundError(f"no {'best_model.zip or ' if which == 'best' else ''}model.zip in the folder {spec!r}")
    if not os.path.isfile(spec):
        raise FileNotFoundError(f"no model file at {spec!r}")
    return spec


def run_config(model_path: str, env_id: str | None = None) -> dict | None:
    """The hyperparameter map of the run a model belongs to (the ``config.yml`` next to it, or one
    folder up for checkpoints; the entry of ``env_id`` where given), None where there is none."""
    import yaml

    here = os.path.dirname(os.path.abspath(model_path))
    for folder in (here, os.path.dirname(here)):
        cfg = os.path.join(folder, "config.yml")
        if os.path.isfile(cfg):
            with open(cfg) as f:
                table = yaml.safe_load(f) or {}
            if not isinstance(table, dict) or not all(isinstance(v, dict) for v in table.values()):
                return None  # not a train.py config
            hp = table.get(env_id) if env_id in table else next(iter(table.values()), {})
            return dict(hp or {})
    return None


def load_sb3(path: str, env: Any, device: str = "cpu") -> SB3Policy:
    """Load an SB3 PPO/SAC/TD3 .zip (trying each; a run folder gives its best model) and its own
    normalisation statistics (:func:`stats_path`). The policy's ``env_kwargs`` are the run's
    (``config.yml``), ``stats`` the statistics file used."""
    path = resolve_model(path)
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
    env_id = getattr(getattr(env, "spec", None), "id", None)
    hp = run_config(path, env_id) or {}
    from agents.residual import check_residual

    residual = check_residual(hp.get("residual"))
    # a Gymnasium vector env's spaces are batched: the model acts on one env's
    obs_space = getattr(env, "single_observation_space", env.observation_space)
    act_space = getattr(env, "single_action_space", env.action_space)
    if residual is not None:
        from agents.residual import _augmented_space
        from agents.scripted import crane_env_of

        obs_space = _augmented_space(crane_env_of(env))
    if model.observation_space.shape != obs_space.shape or model.action_space.shape != act_space.shape:
        env_id = env_id or type(env).__name__
        raise ValueError(
            f"{path!r} was trained for observations {model.observation_space.shape} and actions "
            f"{model.action_space.shape}, but {env_id} has {obs_space.shape} and {act_space.shape}"
            + (" (its observation with the residual base action appended)" if residual is not None else "")
            + ": a model trained for another env"
        )
    obs_rms, clip_obs, eps = None, 10.0, 1e-8
    stats = stats_path(path)
    if stats is not None:
        import pickle

        with open(stats, "rb") as f:
            vn = pickle.load(f)
        if getattr(vn, "norm_obs", False):
            obs_rms, clip_obs, eps = vn.obs_rms, vn.clip_obs, vn.epsilon
    elif hp.get("normalize"):
        warnings.warn(f"{path}: its run normalised observations, but no statistics file was found", stacklevel=2)
    policy = SB3Policy(model, obs_rms, clip_obs, eps, path)
    if residual is not None:
        from agents.residual import ResidualPolicy

        policy = ResidualPolicy(policy, env, **residual)
    policy.env_kwargs = dict(hp.get("env_kwargs") or {})
    policy.stats = stats
    policy.path = path
    return policy


def make_policy(name_or_path: str, env: Any, **kw):
    """A policy with ``predict(obs, state, episode_start, deterministic)`` for ``env``: a crane
    env (wrapped or not) or a vector env of them (this package's batched envs, Gymnasium's and
    SB3's; the policy then acts on its batches, one row an env).

    Names: ``no-action``, ``stop``, ``raise-boom``, ``drop-load``, ``retract-raise`` (tilt
    responses, :mod:`agents.scripted`), ``lift`` and ``lift-limited`` (LiftOperator, alone or
    behind the load-chart limiter, :class:`~agents.scripted.LoadChartLimiter`), ``lift-sequenced``
    (:class:`~agents.scripted.SequencedLiftOperator`, its boom motions in a radius-safe order), ``lift-guarded``
    (lift-sequenced behind :class:`~agents.scripted.TiltGuard`: the load lowered once tilting 3 deg),
    ``lift-guarded-down`` (the same guard setting the load down: boom down, telescope in, winch out),
    ``lift-guarded-slew`` (that with the swing toward the failing outrigger for the first second),
    ``lift-limited-v0``
    (behind the v0 limiter on the dynamic stability margin, :class:`~agents.scripted.LoadMomentLimiter`,
    for comparisons); a folder with a ``gate.json`` a learned abort gate over its scripted base
    operator (:class:`~agents.gate.AbortGate`); ``oracle`` (the oracle's best action sequences played back per scenario,
    :mod:`agents.oracle`: evaluate.py loads them); anything ending in ``.zip`` or naming a file is an SB3 model (a
    residual one, :mod:`agents.residual`, when its run's ``config.yml`` says so), a train.py run
    folder its best model (else its final one), each with its own normalisation statistics; an
    RLlib checkpoint or ``train.py --engine rllib`` run folder its RLModule with its observation
    filter (:mod:`agents.rllib_policy`, loaded without Ray running).
    """
    name = str(name_or_path)
    if name in SCRIPTED:
        return SCRIPTED[name](env, **kw)
    if name == "lift-limited":
        return LoadChartLimiter(LiftOperator(env), env, **kw)
    if name == "lift-guarded":
        return TiltGuard(SequencedLiftOperator(env), env, **kw)
    if name == "lift-guarded-down":
        kw = {"threshold_deg": SET_DOWN_TILT_DEG, "levers": SET_DOWN, **kw}
        return TiltGuard(SequencedLiftOperator(env), env, **kw)
    if name == "lift-guarded-slew":
        kw = {"threshold_deg": SLEW_TILT_DEG, "levers": SET_DOWN, "slew_s": SLEW_S, **kw}
        return TiltGuard(SequencedLiftOperator(env), env, **kw)
    if name == "lift-limited-v0":
        return LoadMomentLimiter(LiftOperator(env), env, **kw)
    if name == "oracle":  # the oracle's best sequences, played back (agents.oracle; evaluate.py)
        from agents.oracle import OracleReplay

        return OracleReplay(env)
    if os.path.isdir(name):
        from agents.gate import is_gate_path, load_gate
        from agents.rllib_policy import is_rllib_path, load_rllib

        if is_gate_path(name):  # a learned abort gate over a scripted operator (agents.gate)
            return load_gate(name, env)

        if is_rllib_path(name):  # issue 16: an RLlib checkpoint or a train.py --engine rllib run folder
            return load_rllib(name, env)
    if name.endswith(".zip") or os.sep in name or os.path.exists(name):
        return load_sb3(name, env, **kw)
    raise ValueError(_suggest(name))


def check_policy(name: str, env_id: str) -> None:
    """Build ``make_policy(name)`` on a fresh ``env_id`` env and drop it: the check a command
    runs on its policy argument before its work (ValueError for an unknown name, OSError for a
    file that cannot be read, as :func:`make_policy` raises them)."""
    import gymnasium as gym

    import crane_env  # noqa: F401 - registers the envs

    env = gym.make(env_id)
    try:
        make_policy(name, env)
    finally:
        env.close()
