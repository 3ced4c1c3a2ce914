"""The train.py command line of :mod:`agents.training` (moved here unchanged; every name stays
importable from :mod:`agents.training`): the constants, the env id / algorithm checks, the hyperparameter
and ``--env-kwargs`` parsing and validation, the argument parser."""

from __future__ import annotations

import argparse
import collections.abc
import difflib
import inspect
import math
import os
import signal
import types
import typing
from typing import Any

import gymnasium as gym
import yaml

from crane_env.envs import ENV_IDS

ALGOS = ("ppo", "sac", "td3")
HYPERPARAMS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "hyperparams")
#: held-out evaluation scenarios: env seeds from here on (training seeds are the --seed and the
#: worker offsets seed + i, far below)
EVAL_SEED0 = 10_000
#: test scenarios of evaluate.py: disjoint from training and from the model-selection set above
#: (which starts at EVAL_SEED0), so the best model is not judged on the scenarios that chose it
TEST_SEED0 = 20_000
#: keys of a hyperparameter map that are not algorithm constructor arguments
_NON_ALGO_KEYS = (
    "n_timesteps",
    "policy",
    "n_envs",
    "normalize",
    "noise_type",
    "noise_std",
    "residual",
    "env_kwargs",
)
#: constructor arguments train.py sets itself
_SET_BY_TRAIN = ("env", "seed", "device", "tensorboard_log", "verbose", "action_noise", "_init_setup_model")
#: env kwargs that the env id or train.py decide
_ENV_KWARGS_FIXED = ("task", "version", "render_mode")
#: the signals that stop a training cleanly
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: name of the statistics file saved with the best model
BEST_STATS = "best_model_vecnormalize.pkl"


def cpu_count() -> int:
    """CPUs this process may run on (the affinity mask where the OS has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - macOS, Windows
        return max(1, os.cpu_count() or 1)


def _choice_error(what: str, value: str, known) -> ValueError:
    close = difflib.get_close_matches(str(value), list(known), n=1)
    hint = f" Did you mean {close[0]!r}?" if close else ""
    return ValueError(f"unknown {what} {value!r}.{hint} Known: {', '.join(known)}")


def check_env_id(env_id: str) -> str:
    if env_id not in ENV_IDS:
        raise _choice_error("env id", env_id, ENV_IDS)
    return env_id


def check_algo(algo: str) -> str:
    if algo not in ALGOS:
        raise _choice_error("algorithm", algo, ALGOS)
    return algo


# ---------------------------------------------------------------------------- arguments
def _yaml_error(e: Exception) -> str:
    """A YAML parse error on one line."""
    problem, mark = getattr(e, "problem", None), getattr(e, "problem_mark", None)
    if problem and mark is not None:
        return f"{problem} at column {mark.column + 1}"
    return " ".join(str(e).split())


def _load_yaml(text: str, what: str):
    try:
        return _unflow(yaml.safe_load(text))
    except yaml.YAMLError as e:
        raise ValueError(f"{what}: {text!r} is not YAML / JSON: {_yaml_error(e)}") from None


def _unflow(v):
    """``{a:1}`` (no space after the colon) is the YAML key ``"a:1"`` with no value: read it as
    ``{a: 1}``, as the writer meant (recursively)."""
    if isinstance(v, dict):
        out = {}
        for k, x in v.items():
            if x is None and isinstance(k, str) and ":" in k:
                k, text = k.split(":", 1)
                x = yaml.safe_load(text)
            out[k] = _unflow(x)
        return out
    if isinstance(v, list):
        return [_unflow(x) for x in v]
    return v


def parse_mapping_items(items: list[str] | None, what: str, env_id: str | None = None) -> dict[str, Any]:
    """A mapping from command-line items, each in order: a YAML or JSON file (a map, or one keyed
    by ``env_id``), an inline YAML / JSON map (``'{"a": 1}'``, ``{a: 1}``) or ``key:value`` (the
    value read as YAML). A map given for a key that already holds a map updates it."""
    out: dict[str, Any] = {}
    for item in items or []:
        item = str(item)
        if item.endswith((".yml", ".yaml", ".json")) or os.path.isfile(item):
            if not os.path.isfile(item):
                raise ValueError(f"{what}: no file at {item!r}")
            with open(item) as f:
                text = f.read()
            try:
                extra = _unflow(yaml.safe_load(text)) or {}
            except yaml.YAMLError as e:
                raise ValueError(f"{what}: {item!r} is not YAML / JSON: {_yaml_error(e)}") from None
            if isinstance(extra, dict) and env_id is not None and isinstance(extra.get(env_id), dict):
                extra = extra[env_id]
            if not isinstance(extra, dict):
                raise ValueError(f"{what}: {item!r} must hold a map, got {type(extra).__name__}")
        elif item.lstrip().startswith("{"):
            extra = _load_yaml(item, what)
            if not isinstance(extra, dict):
                raise ValueError(f"{what}: {item!r} is not a map")
        elif ":" in item:
            k, v = item.split(":", 1)
            extra = {k.strip(): _load_yaml(v, f"{what} {k.strip()}")}
        else:
            raise ValueError(f"{what} must be a .yml / .json file, a {{...}} map or key:value, got {item!r}")
        for k, v in extra.items():
            if isinstance(v, dict) and isinstance(out.get(k), dict):
                out[k] = {**out[k], **v}
            else:
                out[k] = v
    return out


def load_hyperparams(algo: str, env_id: str, overrides: list[str] | None = None) -> dict[str, Any]:
    """The env's map from ``hyperparams/<algo>.yml``, then each override in order: a YAML file
    (keyed by env id, or a plain map), an inline map or ``key:value`` (value read as YAML)."""
    path = os.path.join(HYPERPARAMS_DIR, f"{check_algo(algo)}.yml")
    with open(path) as f:
        table = yaml.safe_load(f) or {}
    if env_id not in table:
        raise ValueError(f"{path} has no entry for {env_id!r}")
    hp = dict(table[env_id])
    for k, v in parse_mapping_items(overrides, "--hyperparams", env_id).items():
        hp[k] = {**hp[k], **v} if isinstance(v, dict) and isinstance(hp.get(k), dict) else v
    return hp


def _matches(value: Any, ann: Any) -> bool:
    """Whether a value read from YAML fits a constructor annotation (unknown annotations pass)."""
    if ann is inspect.Parameter.empty or ann is Any or isinstance(ann, (str, typing.ForwardRef)):
        return True
    origin = typing.get_origin(ann)
    if origin in (typing.Union, types.UnionType):
        return any(_matches(value, a) for a in typing.get_args(ann))
    if ann is type(None):
        return value is None
    if ann is bool:
        return isinstance(value, bool)
    if ann is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if ann is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if ann is str:
        return isinstance(value, str)
    if ann is dict or origin is dict:
        return isinstance(value, dict)
    if origin in (tuple, list):
        return isinstance(value, (tuple, list))
    if origin is collections.abc.Callable or ann is collections.abc.Callable:
        return callable(value)
    if origin is type:
        return isinstance(value, type)
    if isinstance(ann, type):
        return isinstance(value, ann)
    return True


def _type_name(ann: Any) -> str:
    s = str(ann).replace("collections.abc.Callable[[float], float]", "schedule")
    return s.replace("<class '", "").replace("'>", "").replace("typing.", "")


def _positive_int(name: str, v: Any, minimum: int = 1) -> int:
    if isinstance(v, float) and v.is_integer():
        v = int(v)
    if not isinstance(v, int) or isinstance(v, bool) or v < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {v!r}")
    return v


def check_hyperparams(algo: str, hp: dict[str, Any]) -> None:
    """ValueError for a key the algorithm does not take (with the closest one) or a value of the
    wrong type; the keys of train.py itself (``_NON_ALGO_KEYS``) checked here too."""
    import stable_baselines3 as sb3
    from stable_baselines3.common.vec_env import VecNormalize

    cls = getattr(sb3, check_algo(algo).upper())
    params = inspect.signature(cls.__init__).parameters
    known = [p for p in params if p not in ("self", "policy", *_SET_BY_TRAIN)]
    for k, v in hp.items():
        if k in _NON_ALGO_KEYS:
            continue
        if k in _SET_BY_TRAIN:
            raise ValueError(f"hyperparameter {k!r} is set by train.py (use its command-line option)")
        if k not in params:
            raise _choice_error(f"{algo.upper()} hyperparameter", k, [*known, *_NON_ALGO_KEYS])
        ann = params[k].annotation
        if not _matches(v, ann):
            raise ValueError(f"hyperparameter {k}: expected {_type_name(ann)}, got {v!r} ({type(v).__name__})")
        if k in _HP_RANGES and not _HP_RANGES[k][0](v):
            raise ValueError(f"hyperparameter {k} must be {_HP_RANGES[k][1]}, got {v!r}")
    if "n_timesteps" in hp:
        hp["n_timesteps"] = _positive_int("n_timesteps", hp["n_timesteps"])
    if "n_envs" in hp:
        _positive_int("n_envs", hp["n_envs"])
    if not isinstance(hp.get("policy", "MlpPolicy"), str):
        raise ValueError(f"policy must be a policy name such as 'MlpPolicy', got {hp['policy']!r}")
    norm = hp.get("normalize", False)
    if isinstance(norm, dict):
        vn = inspect.signature(VecNormalize.__init__).parameters
        bad = [k for k in norm if k not in vn or k in ("self", "venv", "training")]
        if bad:
            raise ValueError(f"normalize: unknown VecNormalize argument(s) {', '.join(map(str, bad))}")
    elif not isinstance(norm, bool):
        raise ValueError(f"normalize must be true, false or a map of VecNormalize arguments, got {norm!r}")
    if hp.get("noise_type") not in (None, "normal"):
        raise ValueError(f"noise_type must be 'normal' (or absent), got {hp['noise_type']!r}")
    std = hp.get("noise_std", 0.1)
    if not (_matches(std, float) and math.isfinite(std) and std > 0):
        raise ValueError(f"noise_std must be a number > 0, got {std!r}")
    if not isinstance(hp.get("env_kwargs", {}), dict):
        raise ValueError(f"env_kwargs must be a map, got {hp['env_kwargs']!r}")


def _finite(v: Any) -> bool:
    return _matches(v, float) and math.isfinite(v)


#: the ranges of the algorithms' numeric hyperparameters SB3 itself does not check (a value
#: outside trains silently wrong, or fails mid-training): key -> (test, the range in words)
_HP_RANGES: dict[str, tuple[Any, str]] = {
    "gamma": (lambda v: _finite(v) and 0.0 <= v <= 1.0, "a number in [0, 1]"),
    "gae_lambda": (lambda v: _finite(v) and 0.0 <= v <= 1.0, "a number in [0, 1]"),
    "tau": (lambda v: _finite(v) and 0.0 < v <= 1.0, "a number in (0, 1]"),
    "clip_range": (lambda v: not _matches(v, float) or (math.isfinite(v) and v > 0), "a number > 0 or a schedule"),
    "learning_rate": (lambda v: not _matches(v, float) or (math.isfinite(v) and v > 0), "a number > 0 or a schedule"),
    "ent_coef": (lambda v: not _matches(v, float) or (math.isfinite(v) and v >= 0), "a number >= 0 or 'auto'"),
    "vf_coef": (lambda v: _finite(v) and v >= 0, "a number >= 0"),
    "max_grad_norm": (lambda v: _finite(v) and v > 0, "a number > 0"),
    "target_kl": (lambda v: v is None or (_finite(v) and v > 0), "a number > 0 or null"),
    "n_epochs": (lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 1, "an integer >= 1"),
    "n_steps": (lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 2, "an integer >= 2"),
    "batch_size": (lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 1, "an integer >= 1"),
    "buffer_size": (lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 1, "an integer >= 1"),
    "learning_starts": (lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 0, "an integer >= 0"),
}


def json_env_kwargs(text: str | None, env_id: str) -> tuple[dict[str, Any], gym.Env]:
    """(the env kwargs, the env made with them) of a ``--env-kwargs`` given as a JSON object
    (``agents.oracle``'s and ``agents.reactive``'s), or ValueError naming the option; the
    caller closes the env."""
    import json

    try:
        env_kwargs = json.loads(text) if text else {}
    except json.JSONDecodeError as e:
        raise ValueError(f"--env-kwargs is not JSON: {e}") from None
    if not isinstance(env_kwargs, dict):
        raise ValueError(f"--env-kwargs must be a JSON object, got {text!r}")
    return env_kwargs, check_env_kwargs(env_id, env_kwargs)


def check_env_kwargs(env_id: str, env_kwargs: dict[str, Any]) -> gym.Env:
    """The env made with ``env_kwargs`` (every value checked by the env itself), or ValueError
    naming the bad kwarg; the caller closes it."""
    from crane_env.envs import CraneEnv

    params = inspect.signature(CraneEnv.__init__).parameters
    known = [p for p in params if p not in ("self", *_ENV_KWARGS_FIXED)] + ["max_episode_steps"]
    for k in env_kwargs:
        if k in _ENV_KWARGS_FIXED:
            raise ValueError(f"env kwarg {k!r} is set by the env id (task, version) or by the tool (render_mode)")
        if k not in known:
            raise _choice_error(f"env kwarg of {env_id}", k, known)
    if "max_episode_steps" in env_kwargs:  # gym.make's own: the time limit
        _positive_int("env kwarg max_episode_steps", env_kwargs["max_episode_steps"])
    try:
        return gym.make(env_id, **env_kwargs)
    except (ValueError, TypeError) as e:
        raise ValueError(f"env kwargs {env_kwargs!r} rejected by {env_id}: {e}") from None


# ---------------------------------------------------------------------------- CLI
class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Argparse's "(default: X)" where it says something: not beside a help text that states
    its own default, nor for a default of None, False or an empty list (an option left out)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        d = action.default
        if "default" in text or d is None or d is False or d is argparse.SUPPRESS or (isinstance(d, list) and not d):
            return text
        return super()._get_help_string(action)


def build_parser() -> argparse.ArgumentParser:
    from agents.policies import POLICY_NAMES

    p = argparse.ArgumentParser(
        description="Train PPO/SAC/TD3 on a crane env (rl-baselines3-zoo style).",
        formatter_class=_HelpFormatter,
        epilog=(
            f"hyperparameters: {HYPERPARAMS_DIR}/<algo>.yml, keyed by env id\n"
            f"scripted operators (--residual): {', '.join(n for n in POLICY_NAMES if n != 'oracle')}\n"
            "the run folder: <out>/<env>/<algo>_s<seed>_<k>, printed first; Ctrl-C, SIGTERM or SIGHUP\n"
            "stop the training, save the model and exit 0 with the summary.\n"
            "example: python train.py --env CraneRecover-v1 --timesteps 200000 "
            "--env-kwargs 'reward_weights:{release: 50}'\n"
            "Ray (the scale extra): --sweep FILE.yml (agents/hyperparams/sweep_ppo_recover.yml), --engine rllib"
        ),
    )
    p.add_argument("--env", default="CraneRecover-v1", help=f"env id: {', '.join(ENV_IDS)}")
    p.add_argument("--algo", default="ppo", help=f"algorithm: {', '.join(ALGOS)}")
    p.add_argument("--timesteps", type=int, default=None, help="total env steps (default: n_timesteps of the yml)")
    p.add_argument("--seed", type=int, default=0, help="seed of the algorithm and of the training envs (>= 0)")
    p.add_argument(
        "--n-envs",
        type=int,
        default=None,
        help=f"parallel envs (default: n_envs of the yml; with --vec-env subproc at most the {cpu_count()} CPUs "
        "this process may use)",
    )
    p.add_argument(
        "--hyperparams",
        nargs="+",
        default=[],
        metavar="FILE|MAP|KEY:VALUE",
        help="overrides of the yml: a .yml/.json file, a {...} map or key:value (value as YAML)",
    )
    p.add_argument(
        "--env-kwargs",
        nargs="+",
        default=[],
        metavar="FILE|MAP|KEY:VALUE",
        help="env constructor kwargs (reward_weights, ranges, control_period, tilt_limit_deg, release_action, "
        "target_tolerance), as for --hyperparams; dataclass kwargs as maps of their fields, e.g. "
        "'reward_weights:{release: 50}'; recorded in config.yml and used again by evaluate.py",
    )
    p.add_argument(
        "--residual",
        default=None,
        metavar="OPERATOR",
        help="learn a correction on top of this scripted operator (e.g. lift; agents.residual)",
    )
    p.add_argument(
        "--residual-scale", type=float, default=None, help="--residual: weight of the learned correction (0.5)"
    )
    p.add_argument(
        "--residual-limited",
        action="store_true",
        help="--residual: pass the residual sum through the load-chart limiter (it acts on the learned part too)",
    )
    p.add_argument(
        "--demos",
        default=None,
        metavar="NPZ|FOLDER",
        help="warm start (PPO/A2C): behaviour-clone the policy on the oracle's saves first (agents.demonstrations: "
        "an .npz of pairs or a folder of oracle or agents.reactive records; with --residual the pairs become the "
        "corrections to the base operator's actions); the cloned policy is saved as bc_model.zip",
    )
    p.add_argument("--bc-epochs", type=int, default=None, help="--demos: epochs of behaviour cloning (30)")
    p.add_argument("--out", default="runs", help="parent folder of the run folder")
    p.add_argument(
        "--resume",
        default=None,
        help="model .zip to continue training (its statistics too; --hyperparams are set on it)",
    )
    p.add_argument("--eval-freq", type=int, default=10_000, help="env steps between evaluations (0: none)")
    p.add_argument("--eval-episodes", type=int, default=10, help="held-out scenarios per evaluation")
    p.add_argument("--checkpoint-freq", type=int, default=50_000, help="env steps between checkpoints (0: none)")
    p.add_argument(
        "--vec-env",
        default="batched",
        choices=("batched", "subproc"),
        help="how the n_envs > 1 training envs run: batched (one process, the physics on threads; faster: "
        "benchmarks/bench_throughput.py) or subproc (SB3's SubprocVecEnv); both give the same trajectories",
    )
    p.add_argument("--device", default="cpu", help="torch device (MLP policies run best on cpu)")
    p.add_argument("--verbose", type=int, default=0, choices=(0, 1), help="1: SB3's tables of the logged values")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    from agents.distributed import add_train_arguments  # issue 16: --sweep, --engine rllib, --env-runners, --ray

    add_train_arguments(p)
    return p
