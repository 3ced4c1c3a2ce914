"""stable-baselines3 glue: env construction, algorithms, hyperparameters, the train.py CLI.

rl-baselines3-zoo conventions: hyperparameters in ``agents/hyperparams/<algo>.yml`` keyed by
env id; a run folder ``<out>/<env>/<algo>_s<seed>_<k>`` with

- ``model.zip`` and ``vecnormalize.pkl``: the final model and its normalisation statistics;
- ``best_model.zip`` and ``best_model_vecnormalize.pkl``: the model of the best periodic
  evaluation and the statistics it was evaluated with (its own, not the final ones);
- ``checkpoints/<algo>_<N>_steps.zip`` with ``<algo>_vecnormalize_<N>_steps.pkl``;
- ``config.yml`` (the hyperparameters as used, ``env_kwargs`` among them), ``args.yml``,
  ``command.txt``, ``summary.json``;
- ``progress.csv`` and ``tb/`` (TensorBoard): SB3's scalars and the safety figures
  (``rollout/`` and ``eval/``: ``overturn_rate``, ``release_rate`` where the env can release,
  ``ep_cost_mean``, ``peak_tilt_mean``; ``success_rate`` only where the task has a success).

Every argument is checked before anything is created; SIGINT (Ctrl-C, to the whole process
group), SIGTERM and SIGHUP stop the training after the current step, save everything and exit
0 with the summary (the vector-env workers do not see the signal and are closed normally).

The argument checks and the parser live in :mod:`agents.train_cli`, the safety wrappers and the
callbacks in :mod:`agents.train_callbacks`; their names are re-exported here. ``--sweep`` and
``--engine rllib`` (Ray, issue 16) go to :mod:`agents.sweep` and :mod:`agents.rllib_engine`.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import sys
import time
from typing import Any

import gymnasium as gym
import numpy as np
import yaml

# the command line, the safety wrappers and callbacks: moved unchanged, re-exported here
from agents.train_callbacks import (
    EpisodeSafety,
    FixedScenarioSet,
    _callbacks,
    _say,
    safety_means,  # noqa: F401
)
from agents.train_cli import (
    _ENV_KWARGS_FIXED,  # noqa: F401
    _NON_ALGO_KEYS,
    _SET_BY_TRAIN,  # noqa: F401
    ALGOS,  # noqa: F401
    BEST_STATS,
    EVAL_SEED0,
    HYPERPARAMS_DIR,  # noqa: F401
    STOP_SIGNALS,
    TEST_SEED0,  # noqa: F401
    _choice_error,  # noqa: F401
    _HelpFormatter,  # noqa: F401
    _load_yaml,  # noqa: F401
    _matches,  # noqa: F401
    _positive_int,
    _type_name,  # noqa: F401
    _unflow,  # noqa: F401
    _yaml_error,  # noqa: F401
    build_parser,
    check_algo,
    check_env_id,
    check_env_kwargs,
    check_hyperparams,
    cpu_count,
    load_hyperparams,
    parse_mapping_items,
)
from crane_env.envs import ENV_IDS  # noqa: F401


class _SpacesOnly(gym.Env):
    """An env with given spaces and no dynamics: constructing an algorithm on it checks the
    hyperparameters without simulating anything."""

    def __init__(self, observation_space, action_space):
        self.observation_space, self.action_space = observation_space, action_space

    def reset(self, *, seed=None, options=None):
        return self.observation_space.sample(), {}

    def step(self, action):  # pragma: no cover - never stepped
        return self.observation_space.sample(), 0.0, True, False, {}


def _wrap(env: gym.Env, fixed: bool = False, residual: dict | None = None, worker: bool = False) -> gym.Env:
    """The wrappers of make_env: the safety statistics, the fixed scenario set (evaluation), the
    residual action. ``worker``: in a SubprocVecEnv worker, which ignores the stop signals (the
    main process handles them and closes the workers)."""
    if worker:
        for s in STOP_SIGNALS:
            signal.signal(s, signal.SIG_IGN)
    env = EpisodeSafety(env)
    if fixed:
        env = FixedScenarioSet(env)
    if residual is not None:
        from agents.residual import ResidualAction

        env = ResidualAction(env, **residual)
    return env


@contextlib.contextmanager
def _signals_blocked():
    """Stop signals blocked while worker processes start: they (and a forkserver started now)
    inherit the mask, so a Ctrl-C to the process group never reaches them; the main process
    gets what arrived when the block ends."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def make_env(
    env_id: str,
    n_envs: int = 1,
    seed: int = 0,
    normalize: Any = None,
    eval_env: bool = False,
    residual: Any = None,
    env_kwargs: dict | None = None,
    vec_env: str = "batched",
):
    """A VecEnv of ``env_id``: for n_envs > 1 the batched env (``vec_env="batched"``,
    :class:`crane_env.envs.vector.CraneSB3VecEnv`: the envs' physics on threads in this process,
    wrapped by :mod:`agents.vec_wrappers`) or SubprocVecEnv (``"subproc"``, the id passed as
    ``"crane_env:<id>"`` so forkserver workers register it); both give every env i the
    trajectory of ``gym.make`` seeded ``seed + i``. VecNormalize on top when
    ``normalize`` is true or a dict of VecNormalize arguments. ``eval_env``: one env on the
    fixed held-out scenario set, normalisation frozen (training=False, raw rewards).
    ``residual`` (``{"base": name, "scale": s}``): every env wrapped in
    :class:`agents.residual.ResidualAction` over that scripted operator. ``env_kwargs``: passed
    to ``gym.make`` (the env's constructor)."""
    import functools

    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

    from agents.residual import check_residual

    full_id = f"crane_env:{check_env_id(env_id)}"
    wrap = functools.partial(_wrap, residual=check_residual(residual))
    kw = dict(env_kwargs or {})
    if eval_env:
        venv = make_vec_env(
            full_id, n_envs=1, seed=EVAL_SEED0, env_kwargs=kw, wrapper_class=functools.partial(wrap, fixed=True)
        )
    elif n_envs > 1 and vec_env == "batched":
        from stable_baselines3.common.vec_env import VecMonitor

        from agents.vec_wrappers import VecEpisodeSafety, VecResidualAction
        from crane_env.envs.vector import CraneSB3VecEnv

        venv = CraneSB3VecEnv(check_env_id(env_id), n_envs, env_kwargs=kw)
        venv.seed(seed)
        res = check_residual(residual)
        if res is not None:
            venv = VecResidualAction(venv, **res)
        venv = VecMonitor(VecEpisodeSafety(venv))
    elif n_envs > 1:
        if vec_env != "subproc":
            raise ValueError(f"vec_env must be 'batched' or 'subproc', got {vec_env!r}")
        with _signals_blocked():
            venv = make_vec_env(
                full_id,
                n_envs=n_envs,
                seed=seed,
                env_kwargs=kw,
                vec_env_cls=SubprocVecEnv,
                wrapper_class=functools.partial(wrap, worker=True),
            )
    else:
        venv = make_vec_env(full_id, n_envs=1, seed=seed, env_kwargs=kw, vec_env_cls=DummyVecEnv, wrapper_class=wrap)
    if normalize:
        kw = dict(normalize) if isinstance(normalize, dict) else {}
        if eval_env:
            kw.update(training=False, norm_reward=False)
        venv = VecNormalize(venv, **kw)
    return venv


def make_algo(algo: str, env, hp: dict[str, Any], seed: int = 0, tensorboard_log: str | None = None, device="cpu"):
    """The SB3 algorithm from a hyperparameter map (see ``hyperparams/<algo>.yml``)."""
    import stable_baselines3 as sb3
    from stable_baselines3.common.noise import NormalActionNoise

    kw = {k: v for k, v in hp.items() if k not in _NON_ALGO_KEYS}
    if isinstance(kw.get("train_freq"), list):  # YAML has no tuples
        kw["train_freq"] = tuple(kw["train_freq"])
    if hp.get("noise_type"):
        if hp["noise_type"] != "normal":
            raise ValueError(f"noise_type must be 'normal', got {hp['noise_type']!r}")
        n = env.action_space.shape[0]
        kw["action_noise"] = NormalActionNoise(np.zeros(n), float(hp.get("noise_std", 0.1)) * np.ones(n))
    cls = getattr(sb3, check_algo(algo).upper())
    return cls(hp.get("policy", "MlpPolicy"), env, seed=seed, tensorboard_log=tensorboard_log, device=device, **kw)


def _run_dir(out: str, env_id: str, algo: str, seed: int) -> str:
    """A new folder ``<out>/<env>/<algo>_s<seed>_<k>``, k the first free number; ``mkdir`` is
    atomic, so two runs started at once never share one."""
    parent = os.path.join(out, env_id)
    os.makedirs(parent, exist_ok=True)
    k = 1
    while True:
        path = os.path.join(parent, f"{algo}_s{seed}_{k}")
        try:
            os.mkdir(path)
            return path
        except FileExistsError:
            k += 1


def _check_writable(folder: str, what: str) -> None:
    """ValueError when ``folder`` could not be created or written: a probe folder is made (and
    removed) in its nearest existing ancestor."""
    import shutil
    import tempfile

    p = os.path.abspath(folder)
    while not os.path.exists(p):
        p = os.path.dirname(p)
    if not os.path.isdir(p):
        raise ValueError(f"{what} {folder!r}: {p!r} is not a folder")
    try:
        shutil.rmtree(tempfile.mkdtemp(prefix=".write-check-", dir=p))
    except OSError as e:
        raise ValueError(f"{what} {folder!r}: cannot write in {p!r} ({e.strerror or e})") from None


def _check_needs(args: argparse.Namespace) -> None:
    """ValueError for an option given without the one it belongs to (it would be ignored);
    ``--bc-epochs`` gets its default (30) here."""
    from agents.distributed import wants_ray

    if getattr(args, "residual", None) is None:
        if getattr(args, "residual_scale", None) is not None or getattr(args, "residual_limited", False):
            raise ValueError("--residual-scale and --residual-limited need --residual OPERATOR")
    if getattr(args, "demos", None) is None and getattr(args, "bc_epochs", None) is not None:
        raise ValueError("--bc-epochs needs --demos")
    if getattr(args, "bc_epochs", None) is None:
        args.bc_epochs = 30
    if not wants_ray(args):
        if getattr(args, "env_runners", None) is not None:
            raise ValueError("--env-runners needs --engine rllib")
        if getattr(args, "ray", None) is not None:
            raise ValueError("--ray needs --sweep or --engine rllib")


def prepare(args: argparse.Namespace) -> dict[str, Any]:
    """Every check of train.py's arguments, before anything is created: ValueError with what is
    wrong. Returns the plan (env id, algorithm, hyperparameters, env kwargs, counts, the env's
    flags)."""
    from agents.residual import check_residual

    env_id, algo = check_env_id(args.env), check_algo(args.algo)
    if not 0 <= args.seed < 2**31:
        raise ValueError(f"--seed must be in [0, 2**31), got {args.seed}")
    base = load_hyperparams(algo, env_id)
    over = parse_mapping_items(args.hyperparams, "--hyperparams", env_id)
    _check_needs(args)
    hp = load_hyperparams(algo, env_id, args.hyperparams)
    check_hyperparams(algo, hp)
    # n_envs: the command line, else an override, else the yml's; SubprocVecEnv's capped at the
    # CPU count (a process an env), the batched env's not (its envs share min(n_envs, CPUs) threads)
    notes = []
    if args.n_envs is not None:
        n_envs = _positive_int("--n-envs", args.n_envs)
    elif "n_envs" in over:
        n_envs = int(hp["n_envs"])
    elif getattr(args, "vec_env", "batched") == "subproc":
        n_envs = min(int(base.get("n_envs", 1)), cpu_count())
        if n_envs < int(base.get("n_envs", 1)):
            notes.append(f"n_envs {n_envs}: the yml's {base['n_envs']} capped at the {cpu_count()} CPUs (--n-envs)")
    else:
        n_envs = int(base.get("n_envs", 1))
    timesteps = _positive_int("--timesteps", args.timesteps if args.timesteps is not None else hp["n_timesteps"])
    hp["n_envs"], hp["n_timesteps"] = n_envs, timesteps
    if args.eval_freq < 0 or args.checkpoint_freq < 0:
        raise ValueError("--eval-freq and --checkpoint-freq must be >= 0 (0: none)")
    if args.eval_freq > 0:
        _positive_int("--eval-episodes", args.eval_episodes)
    if args.residual is not None:
        scale = 0.5 if args.residual_scale is None else args.residual_scale
        hp["residual"] = {"base": args.residual, "scale": scale, "limited": args.residual_limited}
    residual = check_residual(hp.get("residual"))
    if residual is not None:
        hp["residual"] = residual
    env_kwargs = dict(hp.get("env_kwargs") or {})
    env_kwargs.update(parse_mapping_items(args.env_kwargs, "--env-kwargs"))
    if env_kwargs:
        hp["env_kwargs"] = env_kwargs
    try:
        import torch

        dev = torch.device(args.device)
    except (RuntimeError, ValueError) as e:
        raise ValueError(f"--device {args.device!r}: {e}") from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"--device {args.device!r}: CUDA is not available here")
    if args.resume is not None and not os.path.isfile(args.resume):
        raise ValueError(f"--resume: no model at {args.resume!r}")
    _check_writable(args.out, "--out")
    # the env with its kwargs, and the algorithm on its spaces: what the run will build
    probe = check_env_kwargs(env_id, env_kwargs)
    try:
        base_env = probe.unwrapped
        flags = {"release": bool(base_env.release_action), "has_success": bool(base_env.task.has_success)}
        spaces_env = _wrap(probe, residual=residual) if residual is not None else probe
        spaces = (spaces_env.observation_space, spaces_env.action_space)
    finally:
        probe.close()
    demos = _check_demos(args, algo, env_id, residual, env_kwargs)
    if demos is not None and (demos.obs.shape[1:] != spaces[0].shape or demos.actions.shape[1:] != spaces[1].shape):
        raise ValueError(
            f"--demos: pairs of shape {demos.obs.shape[1:]} / {demos.actions.shape[1:]} do not fit the env's "
            f"spaces {spaces[0].shape} / {spaces[1].shape}"
        )
    if algo in ("sac", "td3") and args.resume is None:
        starts = int(hp.get("learning_starts", 100))
        if timesteps <= starts:
            raise ValueError(
                f"--timesteps {timesteps} <= learning_starts {starts}: {algo.upper()} would end before its first "
                f"gradient update; raise --timesteps or lower it (--hyperparams learning_starts:{timesteps // 10})"
            )
    _dry_run(algo, hp, spaces, n_envs, args)
    return {
        "env_id": env_id,
        "algo": algo,
        "hp": hp,
        "n_envs": n_envs,
        "timesteps": timesteps,
        "residual": residual,
        "env_kwargs": env_kwargs,
        "notes": notes,
        # --resume: the command line's algorithm hyperparameters, set on the loaded model
        "resume_overrides": sorted(k for k in over if k not in _NON_ALGO_KEYS) if args.resume is not None else [],
        "demos": demos,
        **flags,
    }


def _check_demos(args: argparse.Namespace, algo: str, env_id: str, residual, env_kwargs: dict) -> Any:
    """``--demos``: the demonstration pairs (agents.demonstrations), checked against the run."""
    path = getattr(args, "demos", None)
    if path is None:
        return None
    from agents.demonstrations import Demonstrations, collect, load_records

    if algo != "ppo":
        raise ValueError(f"--demos: behaviour cloning warm-starts PPO (a Gaussian policy), not {algo}")
    if args.resume is not None:
        raise ValueError("--demos: not with --resume (the cloning starts a new policy)")
    if getattr(args, "bc_epochs", 0) < 0:
        raise ValueError(f"--bc-epochs must be >= 0, got {args.bc_epochs}")
    if os.path.isfile(path) and path.endswith(".npz"):
        demos = Demonstrations.load(path)
    elif os.path.isdir(path):
        demos = collect(load_records(path))
    else:
        raise ValueError(f"--demos: {path!r} is neither an .npz of pairs nor a folder of oracle records")
    if demos.env_id != env_id:
        raise ValueError(f"--demos: the demonstrations are of {demos.env_id}, the run of {env_id}")
    if demos.env_kwargs != env_kwargs:
        raise ValueError(
            f"--demos: the demonstrations were played with env kwargs {demos.env_kwargs}, the run has {env_kwargs}"
        )
    if residual is not None and demos.residual is None:
        demos = demos.for_residual(residual)  # the corrections to the base operator's actions
    elif demos.residual != residual:
        raise ValueError(f"--demos: the pairs are of the residual {demos.residual}, the run's is {residual}")
    return demos


def _warm_start(model, demos, args: argparse.Namespace, run: str) -> None:
    """Behaviour cloning on the demonstrations before PPO (``--demos``): the cloned policy and
    its statistics are saved as ``bc_model.zip`` / ``bc_model_vecnormalize.pkl``, the losses in
    ``bc.json``."""
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.demonstrations import behaviour_clone

    t = time.time()
    report = behaviour_clone(model, demos, epochs=args.bc_epochs, seed=args.seed)
    report["wall_time_s"] = round(time.time() - t, 2)
    report["seeds"] = [int(demos.seeds.min()), int(demos.seeds.max())]
    _say(
        f"behaviour cloning: {report['pairs']} pairs of {report['scenarios']} scenarios, {args.bc_epochs} epochs, "
        f"loss {report['loss']['train'][0]:.3f} -> {report['loss']['train'][-1]:.3f} "
        f"(held-out {report['loss']['held_out'][-1]:.3f}), {report['wall_time_s']:.0f} s"
    )
    model.save(os.path.join(run, "bc_model.zip"))
    vn = model.get_vec_normalize_env()
    if isinstance(vn, VecNormalize):
        vn.save(os.path.join(run, "bc_model_vecnormalize.pkl"))
    with open(os.path.join(run, "bc.json"), "w") as f:
        json.dump(report, f, indent=2)


def _count_gradient_steps(model) -> list[int]:
    """A one-element counter of the gradient steps ``model`` takes from now on: the steps of
    the optimizer every update steps (a torch step hook), the policy's for PPO (one a
    minibatch), the critic's for SAC and TD3 (one a gradient step; TD3's actor steps every
    ``policy_delay``-th). SB3's own ``_n_updates`` counts PPO's epochs, not its minibatches."""
    critic = getattr(model, "critic", None)
    optimizer = critic.optimizer if critic is not None else model.policy.optimizer
    count = [0]

    def hook(_optimizer, _args, _kwargs) -> None:
        count[0] += 1

    optimizer.register_step_post_hook(hook)
    return count


def _dry_run(algo: str, hp: dict, spaces, n_envs: int, args) -> None:
    """The algorithm built on an env of the run's spaces without dynamics (and the resume model
    loaded): what SB3 itself rejects, as a ValueError."""
    import warnings

    import stable_baselines3 as sb3
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = DummyVecEnv([lambda: _SpacesOnly(*spaces) for _ in range(n_envs)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # SB3's advice (e.g. batch sizes) comes again in the run
        try:
            make_algo(algo, venv, hp, args.seed, None, args.device)
        except (ValueError, TypeError, AssertionError, KeyError) as e:
            raise ValueError(f"{algo.upper()} rejects the hyperparameters: {type(e).__name__}: {e}") from None
        if args.resume is not None:
            try:
                getattr(sb3, algo.upper()).load(args.resume, device=args.device)
            except Exception as e:  # noqa: BLE001 - any load failure is a bad --resume
                raise ValueError(f"--resume {args.resume!r} is not a {algo.upper()} model: {e}") from None


def _stats_of(model_path: str) -> str | None:
    """The VecNormalize statistics that belong to a model file (agents.policies' rule)."""
    from agents.policies import stats_path

    return stats_path(model_path)


def train(args: argparse.Namespace) -> dict[str, Any]:
    """Check the arguments (:func:`prepare`), make the run folder (printed first), train, save;
    a stop signal ends the training early with everything saved. Off the main thread (a Ray
    Tune trial, :mod:`agents.sweep`) no signal handlers are installed (Python allows them only
    there): the caller stops the run."""
    import threading

    plan = prepare(args)
    state: dict[str, Any] = {"signal": None}
    if threading.current_thread() is not threading.main_thread():
        return _train(args, plan, state)

    with stop_signals_caught(state, "stopping after this step, saving the model"):
        return _train(args, plan, state)


@contextlib.contextmanager
def stop_signals_caught(state: dict, message: str):
    """While in the block, a first STOP_SIGNALS signal sets ``state["signal"]`` to its name and
    writes ``<name>: <message>`` to stderr (the run stops at its next check, saving); a second
    raises KeyboardInterrupt. The previous handlers come back afterwards (main thread only)."""

    def on_signal(signum, frame):
        name = signal.Signals(signum).name
        if state["signal"] is not None:
            raise KeyboardInterrupt  # a second one: stop now, still saving
        state["signal"] = name
        with contextlib.suppress(OSError):
            os.write(2, f"\n{name}: {message}\n".encode())

    old_handlers = {s: signal.signal(s, on_signal) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, h in old_handlers.items():
            signal.signal(s, h)


def _train(args: argparse.Namespace, plan: dict, state: dict) -> dict[str, Any]:
    import stable_baselines3 as sb3
    from stable_baselines3.common.callbacks import CheckpointCallback
    from stable_baselines3.common.logger import Logger, make_output_format
    from stable_baselines3.common.vec_env import VecNormalize

    env_id, algo, hp, n_envs, timesteps = plan["env_id"], plan["algo"], plan["hp"], plan["n_envs"], plan["timesteps"]
    residual, env_kwargs = plan["residual"], plan["env_kwargs"]
    run = _run_dir(args.out, env_id, algo, args.seed)
    _say(f"run folder: {run}")
    for n in plan["notes"]:
        _say(f"note: {n}")
    with open(os.path.join(run, "config.yml"), "w") as f:
        yaml.safe_dump({env_id: hp}, f, sort_keys=False)
    with open(os.path.join(run, "args.yml"), "w") as f:
        yaml.safe_dump(vars(args), f, sort_keys=False)
    with open(os.path.join(run, "command.txt"), "w") as f:
        f.write(" ".join([os.path.basename(sys.executable), *sys.argv]) + "\n")

    SafetyLogger, SafetyEvalCallback, SaveBestStats, StopOnSignal = _callbacks()
    normalize = hp.get("normalize", False)
    t0 = time.time()
    vec_env = getattr(args, "vec_env", "batched")
    env = make_env(
        env_id, n_envs, args.seed, normalize=normalize, residual=residual, env_kwargs=env_kwargs, vec_env=vec_env
    )
    eval_env = None
    try:
        if args.resume is not None:
            stats = _stats_of(args.resume)
            if normalize and stats is not None:
                env = VecNormalize.load(stats, env.venv)
            # the command line's hyperparameters replace the saved ones (SB3's custom_objects: set
            # before the model's setup, so a new n_steps or learning rate is the one trained with
            # and the one config.yml records)
            custom = {k: hp[k] for k in plan.get("resume_overrides", [])}
            if isinstance(custom.get("train_freq"), list):
                custom["train_freq"] = tuple(custom["train_freq"])
            try:
                model = getattr(sb3, algo.upper()).load(
                    args.resume, env=env, device=args.device, custom_objects=custom or None
                )
            except RuntimeError as e:  # a policy_kwargs that does not fit the saved network
                raise ValueError(f"--resume with --hyperparams {', '.join(custom)}: {e}") from None
        else:
            model = make_algo(algo, env, hp, args.seed, None, args.device)
            if plan.get("demos") is not None:
                _warm_start(model, plan["demos"], args, run)
        formats = ["csv", "tensorboard"] + (["stdout"] if args.verbose else [])
        model.set_logger(
            Logger(
                run,
                [make_output_format(k, os.path.join(run, "tb") if k == "tensorboard" else run) for k in formats],
            )
        )
        message = f"training {algo.upper()} on {env_id}: {timesteps:,} steps, {n_envs} env(s), seed {args.seed}"
        callbacks = [StopOnSignal(state, message), SafetyLogger(plan["release"])]
        evalcb = None
        if args.eval_freq > 0:
            eval_env = make_env(env_id, normalize=normalize, eval_env=True, residual=residual, env_kwargs=env_kwargs)
            evalcb = SafetyEvalCallback(
                _fixed_set(eval_env, args.eval_episodes),
                release=plan["release"],
                n_eval_episodes=args.eval_episodes,
                eval_freq=max(args.eval_freq // n_envs, 1),
                best_model_save_path=run,
                log_path=os.path.join(run, "eval"),
                deterministic=True,
                verbose=1,
                callback_on_new_best=SaveBestStats(os.path.join(run, BEST_STATS)) if normalize else None,
            )
            callbacks.append(evalcb)
        if args.checkpoint_freq > 0:
            callbacks.append(
                CheckpointCallback(
                    max(args.checkpoint_freq // n_envs, 1),
                    os.path.join(run, "checkpoints"),
                    name_prefix=algo,
                    save_vecnormalize=bool(normalize),
                )
            )
        error = None
        gradient_steps = _count_gradient_steps(model)  # after the warm start's fitting
        try:
            model.learn(
                timesteps,
                callback=callbacks,
                progress_bar=not args.no_progress,
                reset_num_timesteps=args.resume is None,
                tb_log_name=algo,
            )
        except KeyboardInterrupt:  # a second signal
            pass
        except OSError as e:  # the progress bar on a terminal that hung up
            if state["signal"] is None:
                raise
            error = str(e)
        model.save(os.path.join(run, "model.zip"))
        vn = model.get_vec_normalize_env()
        if isinstance(vn, VecNormalize):
            vn.save(os.path.join(run, "vecnormalize.pkl"))
        model.logger.close()
    finally:
        for e in (env, eval_env):
            if e is not None:
                with contextlib.suppress(Exception):
                    e.close()
    best = evalcb.best_mean_reward if evalcb is not None else None
    has_best = os.path.isfile(os.path.join(run, "best_model.zip"))
    summary = {
        "env": env_id,
        "algo": algo,
        "seed": args.seed,
        "n_envs": n_envs,
        "env_kwargs": env_kwargs,
        "timesteps": int(model.num_timesteps),
        # this run's gradient steps (PPO: minibatch updates); n_updates is SB3's counter as
        # progress.csv's train/n_updates logs it (PPO: epochs; SAC, TD3: gradient steps),
        # carried over by --resume
        "gradient_steps": gradient_steps[0],
        "n_updates": int(getattr(model, "_n_updates", 0)),
        "wall_time_s": round(time.time() - t0, 2),
        "interrupted": state["signal"] is not None,
        "signal": state["signal"],
        "best_mean_reward": None if best is None or not np.isfinite(best) else float(best),
        "last_eval": evalcb.last if evalcb is not None else None,
        "eval_seeds": [EVAL_SEED0, EVAL_SEED0 + args.eval_episodes - 1] if args.eval_freq > 0 else None,
        "run_dir": run,
        "model": os.path.join(run, "model.zip"),
        "best_model": os.path.join(run, "best_model.zip") if has_best else None,
    }
    if error:
        summary["terminal_error"] = error
    with open(os.path.join(run, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2)
    return summary


def _fixed_set(eval_env, n: int):
    """Set the held-out set size of the FixedScenarioSet inside the (single) eval env."""
    venv = eval_env.venv if hasattr(eval_env, "venv") else eval_env
    inner = venv.envs[0]
    while not isinstance(inner, FixedScenarioSet):
        inner = inner.env
    inner.n = int(n)
    return eval_env


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from agents.distributed import train_main, wants_ray  # issue 16: Ray Tune sweeps, RLlib

    if wants_ray(args):
        return train_main(args)
    try:
        summary = train(args)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    _say(json.dumps(summary, indent=2))
    return 0
