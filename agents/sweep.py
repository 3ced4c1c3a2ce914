"""``train.py --sweep FILE.yml``: a Ray Tune search over seeds and SB3 hyperparameters.

Each trial is one ``agents.training.train`` run (the usual run folder, under the trial's folder
``<out>/sweeps/<name>/<trial>/runs/``) whose evaluations on the model-selection scenarios
(train.py's EvalCallback: seeds from :data:`agents.training.EVAL_SEED0`) are reported to Tune
as they appear (``eval_reward``, and ``best_eval_reward``, the score of the run's
``best_model.zip``). The trials cross every hyperparameter variant with every seed, so a
variant's score is the mean of its seeds' ``best_eval_reward`` and the best variant is reported
with its per-seed spread (``sweep_summary.json``, ``sweep_trials.csv``).

The sweep file (``agents/hyperparams/sweep_ppo_recover.yml`` is an example)::

    name: ppo_recover_tiny      # the folder under <out>/sweeps (default: the file's name)
    env: CraneRecover-v0
    algo: ppo
    timesteps: 2048             # env steps per trial
    seeds: [0, 1]
    n_envs: 1                   # envs per trial (SubprocVecEnv above 1), cpus_per_trial default
    eval_freq: 512              # env steps between model-selection evaluations
    eval_episodes: 3
    checkpoint_freq: 512        # what an interrupted trial resumes from
    search: grid                # grid: every combination; random: num_samples draws
    num_samples: 4              # random only, drawn with sample_seed
    hyperparams:                # searched: a list (grid, or a choice for random), or for random
      learning_rate: [0.0003, 0.001]  # {loguniform: [lo, hi]}, {uniform: [lo, hi]}, {randint: [lo, hi]}
    fixed: {n_steps: 256}       # overrides for every trial (the rest from hyperparams/<algo>.yml)
    env_kwargs: {}              # env constructor kwargs of every trial (as train.py --env-kwargs)
    scheduler: {asha: {grace_period: 512, reduction_factor: 2}}   # optional: ASHA on eval_reward
    max_concurrent: 2

Before Ray starts, every variant's trial goes through train.py's checks
(:func:`agents.training.prepare`: hyperparameters, env kwargs, ``--out``), so a bad value is
one ``error:`` line, not a sweep of failed trials. Random variants are drawn here, not by Tune,
so that every seed of a variant gets the same hyperparameters. Resumable: running the same
command again restores the experiment (``Tuner.restore``: finished trials are kept, unfinished
and errored ones run again) and a trial that was cut off continues from its latest SB3
checkpoint (with its VecNormalize statistics). Local by default; ``--ray ADDRESS`` runs the
trials on a cluster (whose nodes then need the sweep folder on shared storage, e.g. NFS, since
each trial writes its run folder).
"""

from __future__ import annotations

import copy
import csv
import glob
import itertools
import json
import math
import os
import re
import shutil
import sys
import threading
import time
from typing import Any

import numpy as np
import yaml

_SPEC_KEYS = {
    "name",
    "env",
    "algo",
    "timesteps",
    "seeds",
    "n_envs",
    "eval_freq",
    "eval_episodes",
    "checkpoint_freq",
    "search",
    "num_samples",
    "sample_seed",
    "hyperparams",
    "fixed",
    "scheduler",
    "max_concurrent",
    "cpus_per_trial",
    "env_kwargs",
}
_DISTS = ("loguniform", "uniform", "randint", "choice")


def load_spec(path: str) -> dict[str, Any]:
    """The sweep file, checked, with defaults filled in."""
    if not os.path.isfile(path):
        raise FileNotFoundError(f"no sweep file at {path!r}")
    with open(path) as f:
        spec = yaml.safe_load(f) or {}
    if not isinstance(spec, dict):
        raise ValueError(f"{path}: a sweep file is a map (see agents.sweep)")
    unknown = sorted(set(spec) - _SPEC_KEYS)
    if unknown:
        raise ValueError(f"{path}: unknown sweep keys {', '.join(unknown)} (known: {', '.join(sorted(_SPEC_KEYS))})")
    from agents.training import check_algo, check_env_id

    s = {
        "name": str(spec.get("name") or os.path.splitext(os.path.basename(path))[0]),
        "env": check_env_id(str(spec.get("env", "CraneRecover-v0"))),
        "algo": check_algo(str(spec.get("algo", "ppo"))),
        "timesteps": int(spec.get("timesteps", 100_000)),
        "seeds": [int(x) for x in spec.get("seeds", [0])],
        "n_envs": int(spec.get("n_envs", 1)),
        "eval_freq": int(spec.get("eval_freq", 10_000)),
        "eval_episodes": int(spec.get("eval_episodes", 10)),
        "checkpoint_freq": int(spec.get("checkpoint_freq", spec.get("eval_freq", 10_000))),
        "search": str(spec.get("search", "grid")),
        "num_samples": int(spec.get("num_samples", 1)),
        "sample_seed": int(spec.get("sample_seed", 0)),
        "hyperparams": dict(spec.get("hyperparams") or {}),
        "fixed": dict(spec.get("fixed") or {}),
        "scheduler": spec.get("scheduler"),
        "max_concurrent": int(spec.get("max_concurrent", 2)),
        "env_kwargs": spec.get("env_kwargs") or {},
    }
    if not isinstance(s["env_kwargs"], dict):
        raise ValueError(f"{path}: env_kwargs must be a map of env constructor kwargs, got {s['env_kwargs']!r}")
    s["cpus_per_trial"] = float(spec.get("cpus_per_trial", s["n_envs"]))
    if s["search"] not in ("grid", "random"):
        raise ValueError(f"{path}: search must be grid or random, got {s['search']!r}")
    if not s["seeds"] or s["timesteps"] < 1 or s["n_envs"] < 1 or s["max_concurrent"] < 1:
        raise ValueError(f"{path}: seeds must be a non-empty list; timesteps, n_envs, max_concurrent >= 1")
    if s["eval_freq"] < 1 or s["eval_episodes"] < 1:
        raise ValueError(f"{path}: a sweep needs evaluations (eval_freq, eval_episodes >= 1): they are its score")
    if s["eval_freq"] > s["timesteps"]:
        raise ValueError(f"{path}: eval_freq {s['eval_freq']} > timesteps {s['timesteps']}: no trial would be scored")
    for k, v in s["hyperparams"].items():
        if isinstance(v, dict):
            if s["search"] == "grid" or len(v) != 1 or next(iter(v)) not in _DISTS:
                raise ValueError(
                    f"{path}: hyperparams.{k}: a list of values (grid or random), or for random search one of "
                    f"{', '.join('{' + d + ': [...]}' for d in _DISTS)}"
                )
        elif not isinstance(v, list) or not v:
            raise ValueError(f"{path}: hyperparams.{k} must be a non-empty list of values (constants go in fixed)")
    if s["scheduler"] is not None:
        sch = s["scheduler"]
        if not (isinstance(sch, dict) and set(sch) == {"asha"} and isinstance(sch["asha"] or {}, dict)):
            raise ValueError(f"{path}: scheduler must be {{asha: {{grace_period: N, reduction_factor: R}}}} or absent")
    return s


def variants(spec: dict[str, Any]) -> list[dict[str, Any]]:
    """The hyperparameter maps of the sweep (fixed entries included): the grid's combinations,
    or ``num_samples`` random draws (numpy, ``sample_seed``)."""
    hp, fixed = spec["hyperparams"], spec["fixed"]
    if spec["search"] == "grid":
        keys = list(hp)
        return [{**fixed, **dict(zip(keys, combo))} for combo in itertools.product(*(hp[k] for k in keys))]
    rng = np.random.default_rng(spec["sample_seed"])
    out = []
    for _ in range(spec["num_samples"]):
        v = dict(fixed)
        for k, d in hp.items():
            if isinstance(d, list):
                v[k] = d[int(rng.integers(len(d)))]
                continue
            kind, (a, *b) = next(iter(d.items()))
            if kind == "choice":
                v[k] = [a, *b][int(rng.integers(len(b) + 1))]
            elif kind == "loguniform":
                v[k] = float(math.exp(rng.uniform(math.log(a), math.log(b[0]))))
            elif kind == "uniform":
                v[k] = float(rng.uniform(a, b[0]))
            else:  # randint, inclusive of both ends
                v[k] = int(rng.integers(int(a), int(b[0]) + 1))
        out.append(v)
    return out


# --- one trial ------------------------------------------------------------------------------

_STEPS = re.compile(r"_(\d+)_steps\.zip$")


def _evaluations(runs: str) -> list[tuple[int, float, str]]:
    """(timesteps, mean return, run folder) of every evaluation in the trial's run folders (a
    resumed trial has two or more), in order of timesteps."""
    rows: dict[int, tuple[float, str]] = {}
    for path in sorted(glob.glob(os.path.join(runs, "**", "evaluations.npz"), recursive=True), key=os.path.getmtime):
        try:
            with np.load(path) as d:
                ts, res = d["timesteps"], d["results"]
        except Exception:  # noqa: BLE001 - being written right now: read it at the next poll
            continue
        run = os.path.dirname(os.path.dirname(path))  # <run>/eval/evaluations.npz
        for t, r in zip(ts, res):
            rows[int(t)] = (float(np.mean(r)), run)
    return [(t, m, run) for t, (m, run) in sorted(rows.items())]


def _latest_checkpoint(runs: str, trial_dir: str) -> tuple[int, str | None]:
    """(steps, model path) to resume an interrupted trial from: the newest SB3 checkpoint of
    its run folders, copied with its VecNormalize statistics to a folder of its own as
    ``model.zip`` / ``vecnormalize.pkl`` (the layout ``train.py --resume`` reads)."""
    best, path = 0, None
    for p in glob.glob(os.path.join(runs, "**", "checkpoints", "*_steps.zip"), recursive=True):
        m = _STEPS.search(p)
        if m and int(m.group(1)) > best:
            best, path = int(m.group(1)), p
    if path is None:
        return 0, None
    dest = os.path.join(trial_dir, f"resume_{best}")
    os.makedirs(dest, exist_ok=True)
    shutil.copy(path, os.path.join(dest, "model.zip"))
    prefix = os.path.basename(path)[: -len(f"_{best}_steps.zip")]
    stats = os.path.join(os.path.dirname(path), f"{prefix}_vecnormalize_{best}_steps.pkl")
    if os.path.isfile(stats):
        shutil.copy(stats, os.path.join(dest, "vecnormalize.pkl"))
    return best, os.path.join(dest, "model.zip")


def train_argv(spec: dict[str, Any], seed: int, hp: dict[str, Any], runs: str, done: int = 0, resume=None):
    """The train.py command line of one trial (the remaining ``timesteps - done`` steps, from
    the model ``resume`` where given), its run folder under ``runs``."""
    argv = [
        *("--env", spec["env"], "--algo", spec["algo"], "--seed", str(seed)),
        *("--timesteps", str(spec["timesteps"] - done), "--n-envs", str(spec["n_envs"])),
        *("--eval-freq", str(spec["eval_freq"]), "--eval-episodes", str(spec["eval_episodes"])),
        *("--checkpoint-freq", str(spec["checkpoint_freq"]), "--out", runs, "--no-progress"),
    ]
    if hp:
        argv += ["--hyperparams", *(f"{k}:{json.dumps(v)}" for k, v in hp.items())]
    if spec.get("env_kwargs"):
        argv += ["--env-kwargs", json.dumps(spec["env_kwargs"])]
    if resume is not None:
        argv += ["--resume", resume]
    return argv


def check_trials(spec: dict[str, Any], vs: list[dict[str, Any]], exp: str) -> None:
    """train.py's checks (:func:`agents.training.prepare`) of every variant's trial, nothing
    created: ValueError naming the variant."""
    from agents import training

    for i, hp in enumerate(vs):
        args = training.build_parser().parse_args(train_argv(spec, spec["seeds"][0], hp, os.path.join(exp, "check")))
        try:
            training.prepare(args)
        except ValueError as e:
            raise ValueError(f"sweep variant {i} ({_key(hp)}): {e}") from None


def _finished_summary(runs: str, timesteps: int) -> dict | None:
    for p in glob.glob(os.path.join(runs, "**", "summary.json"), recursive=True):
        with open(p) as f:
            s = json.load(f)
        if int(s.get("timesteps", 0)) >= timesteps and not s.get("interrupted"):
            return s
    return None


class TrialName:
    """Trial names (and their folders in the sweep folder): ``v<variant>_s<seed>_<trial id>``."""

    def __init__(self, variants: list[dict]):
        self.keys = [_key(v) for v in variants]

    def __call__(self, trial) -> str:
        k = _key(trial.config["hp"])
        v = self.keys.index(k) if k in self.keys else "x"
        return f"v{v}_s{trial.config['seed']}_{trial.trial_id}"


def _trial(config: dict[str, Any], spec: dict[str, Any], exp: str) -> None:
    """A Tune function trainable: one SB3 training, its evaluations reported as they appear.
    Its run folder goes to the trial's folder in the sweep folder (``exp``), not to Ray's
    per-session working directory, so that it outlives the session and a resumed trial finds
    its checkpoints (on a cluster the sweep folder must be on storage every node shares)."""
    from ray import tune

    from agents import training

    trial_dir = os.path.join(exp, tune.get_context().get_trial_name())
    runs = os.path.join(trial_dir, "runs")
    seed, hp = int(config["seed"]), dict(config["hp"])
    summary = _finished_summary(runs, spec["timesteps"])
    box: dict[str, Any] = {}
    if summary is None:
        done, resume = _latest_checkpoint(runs, trial_dir)
        argv = train_argv(spec, seed, hp, runs, done, resume)
        args = training.build_parser().parse_args(argv)
        sys.argv = ["train.py", *argv]  # the run folder's command.txt: the trial as a train.py command

        def work():  # off the main thread: training.train installs no signal handlers
            try:
                box["summary"] = training.train(args)
            except BaseException as e:  # noqa: BLE001 - re-raised in the trial's thread
                box["error"] = e

        worker = threading.Thread(target=work, name="sb3-train", daemon=True)
        worker.start()
    else:
        worker = None
    # every report names the run folder of the best evaluation so far (its best_model.zip is
    # the trial's best model): a scheduler may stop the trial at any report, the last included
    reported, best, last, best_run = 0, -math.inf, math.nan, None
    while True:
        alive = worker is not None and worker.is_alive()
        evals = _evaluations(runs)
        for t, m, run in evals[reported:]:
            if m > best:
                best, best_run = m, run
            last = m
            tune.report(
                {
                    "timesteps": t,
                    "eval_reward": m,
                    "best_eval_reward": best,
                    "run_dir": run,
                    "best_model": os.path.join(best_run, "best_model.zip"),
                }
            )
        reported = len(evals)
        if not alive:
            break
        worker.join(timeout=1.0)
    if "error" in box:
        raise box["error"]
    summary = box.get("summary", summary)
    if not evals:
        raise RuntimeError(f"trial seed {seed} {hp}: no evaluation was written under {runs}")
    tune.report(
        {
            "timesteps": int(summary["timesteps"]),
            "eval_reward": last,
            "best_eval_reward": best,
            "run_dir": summary.get("run_dir", evals[-1][2]),
            "best_model": os.path.join(best_run, "best_model.zip"),
        }
    )


# --- the sweep ------------------------------------------------------------------------------


def _key(hp: dict) -> str:
    return json.dumps(hp, sort_keys=True, default=str)


def select(rows: list[dict[str, Any]]) -> tuple[dict | None, list[dict]]:
    """Group the trials by hyperparameter variant; the best variant by the mean over its seeds
    of ``best_eval_reward`` (trials without a score are left out and counted)."""
    groups: dict[str, list[dict]] = {}
    for r in rows:
        groups.setdefault(_key(r["hp"]), []).append(r)
    table = []
    for rs in groups.values():
        scored = [r for r in rs if r.get("best_eval_reward") is not None and np.isfinite(r["best_eval_reward"])]
        x = np.array([r["best_eval_reward"] for r in scored], dtype=float)
        table.append(
            {
                "hp": rs[0]["hp"],
                "mean": float(x.mean()) if x.size else math.nan,
                "std": float(x.std(ddof=1)) if x.size > 1 else math.nan,
                "min": float(x.min()) if x.size else math.nan,
                "max": float(x.max()) if x.size else math.nan,
                "seeds_scored": int(x.size),
                "seeds_full_budget": sum(bool(r.get("finished")) for r in rs),
                "trials": len(rs),
                "per_seed": {
                    str(r["seed"]): {
                        "best_eval_reward": r.get("best_eval_reward"),
                        "timesteps": r.get("timesteps"),
                        "run_dir": r.get("run_dir"),
                        "best_model": r.get("best_model"),
                        "stopped_early": not r.get("finished"),
                        "error": r.get("error"),
                    }
                    for r in sorted(rs, key=lambda r: r["seed"])
                },
            }
        )
    table.sort(key=lambda g: -g["mean"] if np.isfinite(g["mean"]) else math.inf)
    best = table[0] if table and np.isfinite(table[0]["mean"]) else None
    return best, table


def run_sweep(args) -> dict[str, Any]:
    """Run (or resume) the sweep of ``args.sweep``; its folder is ``<args.out>/sweeps/<name>``."""
    from ray import tune
    from ray.tune.schedulers import ASHAScheduler

    from agents.distributed import init_ray, shutdown_ray

    spec = load_spec(args.sweep)
    storage = os.path.abspath(os.path.join(args.out, "sweeps"))
    exp = os.path.join(storage, spec["name"])
    stored = os.path.join(exp, "sweep.yml")
    vs = variants(spec)
    check_trials(spec, vs, exp)
    started = init_ray(getattr(args, "ray", None))
    try:
        trainable = tune.with_resources(
            tune.with_parameters(_trial, spec=spec, exp=exp), {"cpu": spec["cpus_per_trial"]}
        )
        if tune.Tuner.can_restore(exp):
            with open(stored) as f:
                old = yaml.safe_load(f)
            if old != spec:
                raise ValueError(
                    f"{exp} holds another sweep than {args.sweep}: give it a new name or delete the folder"
                )
            print(f"sweep: resuming {exp}", file=sys.stderr)
            tuner = tune.Tuner.restore(exp, trainable, resume_unfinished=True, resume_errored=True)
        else:
            os.makedirs(exp, exist_ok=True)
            with open(stored, "w") as f:
                yaml.safe_dump(copy.deepcopy(spec), f, sort_keys=False)
            scheduler = None
            if spec["scheduler"] is not None:
                a = dict(spec["scheduler"]["asha"] or {})
                scheduler = ASHAScheduler(
                    time_attr="timesteps",
                    max_t=spec["timesteps"],
                    grace_period=int(a.get("grace_period", spec["eval_freq"])),
                    reduction_factor=float(a.get("reduction_factor", 2)),
                )
            tuner = tune.Tuner(
                trainable,
                param_space={"hp": tune.grid_search(vs), "seed": tune.grid_search(spec["seeds"])},
                tune_config=tune.TuneConfig(
                    metric="eval_reward",
                    mode="max",
                    scheduler=scheduler,
                    max_concurrent_trials=spec["max_concurrent"],
                    reuse_actors=False,
                    trial_name_creator=TrialName(vs),
                    trial_dirname_creator=TrialName(vs),
                ),
                run_config=tune.RunConfig(name=spec["name"], storage_path=storage, verbose=1),
            )
        t0 = time.time()
        grid = tuner.fit()
        wall = time.time() - t0
    finally:
        shutdown_ray(started)
    unfinished = len(grid) - grid.num_terminated - grid.num_errors
    rows = []
    for r in grid:
        if r.config is None:  # never started (an interrupted sweep)
            continue
        m = r.metrics or {}
        rows.append(
            {
                "hp": r.config["hp"],
                "seed": r.config["seed"],
                "best_eval_reward": m.get("best_eval_reward"),
                "eval_reward": m.get("eval_reward"),
                "timesteps": m.get("timesteps"),
                "finished": int(m.get("timesteps") or 0) >= spec["timesteps"],  # else stopped by the scheduler
                "run_dir": m.get("run_dir"),
                "best_model": m.get("best_model"),
                "trial_dir": r.path,
                "error": None if r.error is None else f"{type(r.error).__name__}: {r.error}",
            }
        )
    best, table = select(rows)
    from agents.training import EVAL_SEED0

    summary = {
        "sweep": spec["name"],
        "folder": exp,
        "env": spec["env"],
        "algo": spec["algo"],
        "env_kwargs": spec["env_kwargs"],
        "trials": len(grid),
        "errors": grid.num_errors,
        "unfinished": unfinished,
        "wall_time_s": round(wall, 2),
        "score": f"best_eval_reward: the best mean return on the model-selection seeds {EVAL_SEED0}.."
        f"{EVAL_SEED0 + spec['eval_episodes'] - 1} (raw reward), averaged over the seeds of a variant",
        "best": best,
        "variants": table,
    }
    with open(os.path.join(exp, "sweep_summary.json"), "w") as f:
        json.dump(summary, f, indent=2, default=str)
    with open(os.path.join(exp, "sweep_trials.csv"), "w", newline="") as f:
        cols = ["hp", "seed", "best_eval_reward", "eval_reward", "timesteps", "finished", "run_dir", "error"]
        w = csv.writer(f)
        w.writerow(cols)
        for r in rows:
            w.writerow([_key(r["hp"]) if c == "hp" else r[c] for c in cols])
    print_table(table, list(spec["hyperparams"]))
    if unfinished:
        print(
            f"sweep: interrupted with {unfinished} trials unfinished: run the same command to resume", file=sys.stderr
        )
    return summary


def print_table(table: list[dict], keys: list[str]) -> None:
    """The variants, best first: the searched hyperparameters, the mean over seeds of
    best_eval_reward, its spread (sample std, min, max) and the seeds scored / trials."""
    cells = [", ".join(f"{k}={g['hp'].get(k)}" for k in keys) or "(fixed)" for g in table]
    w = max([len("variant"), *map(len, cells)]) + 2
    print("variant".ljust(w) + "    mean     std      min      max  seeds")
    for c, g in zip(cells, table):
        print(
            c.ljust(w) + f"{g['mean']:8.2f} {g['std']:7.2f} {g['min']:8.2f} {g['max']:8.2f}  "
            f"{g['seeds_scored']}/{g['trials']}"
        )
