"""The evaluate.py CLI: every policy on the same fixed, seeded scenario set, in parallel.

Scenario seeds start at :data:`agents.training.TEST_SEED0` (20 000), disjoint from training
seeds and from the model-selection set of train.py (seeds from 10 000). Reports per policy:
overturn rate, release rate (Recover) or success rate (Lift), episode cost, mean and
95th-percentile peak tilt, mean return, time to target (Lift), with 95 % intervals that keep to
the figure's bounds (Wilson for rates, percentile bootstrap for means). A policy is a scripted
operator's name, an SB3 model ``.zip`` or a train.py run folder (its best model, or with
``--which final`` its final one; each with its own normalisation statistics), an RLlib
checkpoint or ``train.py --engine rllib`` run folder, optionally ``LABEL=...``. A run's env
kwargs (its ``config.yml``) are applied to the env again. ``--ray [ADDRESS]`` runs the same
chunks of episodes on Ray actors (:mod:`agents.distributed`), with the same results.

Each evaluation goes to its own folder, ``<out>/<env id>`` (a lock refuses a second evaluation
into it while one runs; the files of a previous one are replaced all together at the end):
``results.csv``, ``results.json``, ``episodes.csv``, ``bars.png`` and time histories.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import glob
import json
import math
import multiprocessing
import os
import re
import shutil
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from agents.training import TEST_SEED0, _HelpFormatter, check_env_id, check_env_kwargs, cpu_count, parse_mapping_items

Z95 = 1.959963984540054
PRETRAINED_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "pretrained")
#: resamples of the bootstrap intervals (seeded: the same data give the same interval)
N_BOOT = 10_000
#: the files of one evaluation (results.json lists the history plots it wrote)
RESULT_FILES = ("results.csv", "results.json", "episodes.csv", "bars.png")
LOCK = ".evaluate.lock"


# ---------------------------------------------------------------------------- intervals
def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a rate k / n (within [0, 1])."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    # exact at the ends (rounding would put 0 / n just outside its own interval)
    return (0.0 if k == 0 else min(p, max(0.0, c - h)), 1.0 if k == n else max(p, min(1.0, c + h)))


def bootstrap_mean(x, n_boot: int = N_BOOT, seed: int = 0) -> tuple[float, float, float]:
    """(mean, low, high): the mean of the finite values and its 95 % percentile-bootstrap
    interval. The interval lies within the data's range, so a figure that cannot be negative
    never gets a negative bound; seeded, so the same data give the same interval. nan without
    data; no interval for one value."""
    x = np.asarray([v for v in x if np.isfinite(v)], dtype=float)
    if x.size == 0:
        return (math.nan, math.nan, math.nan)
    m = float(x.mean())
    if x.size == 1:
        return (m, math.nan, math.nan)
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, x.size, (n_boot, x.size))].mean(axis=1)
    lo, hi = np.quantile(means, [0.025, 0.975])
    return (m, float(min(lo, m)), float(max(hi, m)))


# ---------------------------------------------------------------------------- policies
def policy_label(spec: str) -> str:
    """A short name for a policy: a scripted operator's name; ``pretrained`` for the bundled
    model of an env; ``<run>:best`` / ``<run>:final`` / ``<run>:<N>_steps`` for a train.py run's
    models (the run folder's name); else the file's folder and name."""
    if not (spec.endswith(".zip") or os.path.exists(spec)):
        return spec
    from agents.policies import resolve_model
    from agents.rllib_policy import checkpoint_label, is_rllib_path, resolve_checkpoint

    if os.path.isdir(spec) and is_rllib_path(spec):  # issue 16: an RLlib checkpoint or run
        return checkpoint_label(resolve_checkpoint(spec))
    from agents.gate import is_gate_path

    if is_gate_path(spec):  # a learned abort gate's folder (agents.gate)
        folder = os.path.abspath(spec)
        if os.path.dirname(folder) == os.path.abspath(PRETRAINED_DIR):
            return "pretrained"
        return f"{os.path.basename(folder)}:gate"

    path = os.path.abspath(resolve_model(spec)) if os.path.isdir(spec) else os.path.abspath(spec)
    folder, name = os.path.split(path)
    stem = name[:-4] if name.endswith(".zip") else name
    if os.path.dirname(folder) == os.path.abspath(PRETRAINED_DIR):
        return "pretrained" if stem == "model" else f"pretrained:{stem}"
    if os.path.basename(folder) == "checkpoints":
        run = os.path.basename(os.path.dirname(folder))
        m = re.fullmatch(r".+_(\d+_steps)", stem)
        return f"{run}:{m[1] if m else stem}"
    run = os.path.basename(folder)
    return f"{run}:" + {"best_model": "best", "model": "final"}.get(stem, stem)


def parse_policies(text: str, which: str = "best") -> list[tuple[str, str]]:
    """``(label, spec)`` per comma-separated entry (``LABEL=SPEC`` or ``SPEC``); a run folder
    becomes its best or final model (an ``--engine rllib`` run its best or final checkpoint);
    labels made unique."""
    from agents.gate import is_gate_path
    from agents.policies import resolve_model
    from agents.rllib_policy import is_rllib_path, resolve_checkpoint

    out, seen = [], {}
    for item in (p.strip() for p in text.split(",")):
        if not item:
            continue
        label, spec = item.split("=", 1) if "=" in item and not os.path.exists(item) else (None, item)
        spec = spec.strip()
        if os.path.isdir(spec) and not is_gate_path(spec):  # a gate's folder is the policy itself
            spec = resolve_checkpoint(spec, which) if is_rllib_path(spec) else resolve_model(spec, which)
        label = (label or "").strip() or policy_label(spec)
        seen[label] = seen.get(label, 0) + 1
        if seen[label] > 1:
            label = f"{label} ({seen[label]})"
        out.append((label, spec))
    if not out:
        raise ValueError("--policies names no policy")
    return out


def bundled_policy(env_id: str) -> str | None:
    """The env's bundled policy: agents/pretrained/<env>/model.zip (an SB3 model), or the folder
    itself where it holds a learned abort gate (:mod:`agents.gate`); None without one."""
    from agents.gate import is_gate_path

    folder = os.path.join(PRETRAINED_DIR, env_id)
    if is_gate_path(folder):
        return folder
    model = os.path.join(folder, "model.zip")
    return model if os.path.exists(model) else None


def default_policies(env_id: str) -> str:
    """The scripted responses for the env and its bundled policy (:func:`bundled_policy`)."""
    recover = "no-action,stop,drop-load,raise-boom,retract-raise"
    lift = "lift,lift-limited,lift-sequenced,lift-guarded,lift-guarded-down,lift-guarded-slew"
    names = recover if "Recover" in env_id else lift
    bundled = bundled_policy(env_id)
    return names + (f",{bundled}" if bundled else "")


# ---------------------------------------------------------------------------- episodes
def run_episodes(
    env_id: str,
    policy: str,
    seeds: list[int],
    n_trace: int,
    env_kwargs: dict | None = None,
    replay: dict[int, dict] | None = None,
) -> list[dict]:
    """Episodes of one policy on the given scenario seeds (one worker process). ``replay``: the
    oracle's records by seed (:mod:`agents.oracle`): the policy plays each record's action
    sequence, which must end as the record says (bit for bit), else RuntimeError."""
    import warnings

    import gymnasium as gym

    import crane_env  # noqa: F401 - registers the envs
    from agents.policies import make_policy

    try:
        import torch

        torch.set_num_threads(1)  # one process per worker already
    except ImportError:  # pragma: no cover
        pass
    env = gym.make(env_id, **(env_kwargs or {}))
    u = env.unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # said once in the main process
        pol = make_policy(policy, env)
    S, sc = u.observation_structure, u.observation_scales
    ang = [S[n] for n in ("base_roll", "base_pitch", "base_yaw")]
    forces = [i for n, i in S.items() if n.startswith("force_")]
    out = []
    for k, seed in enumerate(seeds):
        obs, info = env.reset(seed=seed)
        if hasattr(pol, "reset"):
            pol.reset()
        if replay is not None:
            pol.load(replay[seed]["actions"])
        ret, cost, steps, start = 0.0, 0.0, 0, True
        peak, t_target = info["tilt_deg"], math.nan
        trace = {"t": [], "euler_deg": [], "forces": []} if k < n_trace else None
        while True:
            if trace is not None:
                trace["t"].append(info["time"])
                trace["euler_deg"].append(np.degrees(obs[ang] * sc[ang]).tolist())
                trace["forces"].append((obs[forces] * sc[forces]).tolist())
            a, _ = pol.predict(obs, episode_start=np.array([start]), deterministic=True)
            start = False
            obs, r, term, trunc, info = env.step(np.asarray(a).reshape(env.action_space.shape))
            ret += float(r)
            cost += float(info["cost"])
            steps += 1
            peak = max(peak, info["tilt_deg"])
            if info.get("is_success") and not math.isfinite(t_target):
                t_target = info["time"]
            if term or trunc:
                break
        if replay is not None:
            want = replay[seed]["outcome"]
            got = {"overturned": bool(info["overturned"]), "released": bool(info["payload_released"])}
            got.update(ret=ret, steps=steps)
            if any(got[k] != want[k] for k in got):
                raise RuntimeError(f"the oracle's sequence for seed {seed} does not replay: {got} != {want}")
        out.append(
            {
                "policy": policy,
                "seed": seed,
                "overturned": bool(info["overturned"]),
                "success": bool(info.get("is_success", False)),
                "released": bool(info["payload_released"]),
                "ground_failed": bool(info["ground_failed"]),
                "peak_tilt_deg": peak,
                "cost": cost,
                "return": ret,
                "steps": steps,
                "time_to_target_s": t_target,
                "sim_error": info["sim_error"],
                "trace": trace,
            }
        )
    env.close()
    return out


def summarize(episodes: list[dict], lift: bool, release: bool = True) -> dict:
    """One policy's row: rates with Wilson intervals, means with bootstrap intervals."""
    n = len(episodes)
    row: dict = {"episodes": n}
    rates = ["overturned"] + (["released"] if release else []) + (["success"] if lift else [])
    for key in rates:
        k = sum(e[key] for e in episodes)
        lo, hi = wilson(k, n)
        row[f"{key}_rate"], row[f"{key}_rate_lo"], row[f"{key}_rate_hi"] = k / n if n else math.nan, lo, hi
    means = ["cost", "peak_tilt_deg", "return"] + (["time_to_target_s"] if lift else [])
    for key in means:
        m, lo, hi = bootstrap_mean([e[key] for e in episodes])
        row[key], row[f"{key}_lo"], row[f"{key}_hi"] = m, lo, hi
    row["peak_tilt_deg_p95"] = float(np.percentile([e["peak_tilt_deg"] for e in episodes], 95)) if n else math.nan
    row["sim_errors"] = sum(bool(e["sim_error"]) for e in episodes)
    return row


def columns(lift: bool, release: bool) -> list[tuple[str, str, bool]]:
    """(table header, results key, shown as %) of the table's columns."""
    cols = [("overturn %", "overturned_rate", True)]
    cols += [("release %", "released_rate", True)] if release else []
    cols += [("success %", "success_rate", True)] if lift else []
    cols += [
        ("cost", "cost", False),
        ("peak tilt deg", "peak_tilt_deg", False),
        ("p95 tilt", "peak_tilt_deg_p95", False),
    ]
    cols += [("return", "return", False)] + ([("t target s", "time_to_target_s", False)] if lift else [])
    return cols


def format_table(table: dict[str, dict], lift: bool, release: bool) -> list[str]:
    def num(x: float) -> str:
        t = f"{x:.1f}"
        return "0.0" if t == "-0.0" else t

    def cell(r, key, pct):
        s = 100.0 if pct else 1.0
        if key + "_lo" not in r or not math.isfinite(r[key + "_lo"]):
            return num(r[key] * s)
        return f"{num(r[key] * s)} [{num(r[key + '_lo'] * s)}, {num(r[key + '_hi'] * s)}]"

    cols = columns(lift, release)
    rows = [[p] + [cell(r, k, pct) for _, k, pct in cols] for p, r in table.items()]
    head = ["policy"] + [c for c, _, _ in cols]
    widths = [max(len(x[i]) for x in [head, *rows]) for i in range(len(head))]

    def line(cells):
        return "  ".join(c.ljust(widths[0]) if i == 0 else c.rjust(widths[i]) for i, c in enumerate(cells))

    return [line(head)] + [line(r) for r in rows]


# ---------------------------------------------------------------------------- plots
def plot(table: dict, episodes: dict, out: str, lift: bool, release: bool, title: str) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    names = list(table)
    panels = [("overturned_rate", "overturn rate")]
    panels += [("released_rate", "release rate")] if release else []
    panels += [("success_rate", "success rate")] if lift else []
    panels += [
        ("cost", "episode cost (steps below the margin)"),
        ("peak_tilt_deg", "peak tilt, deg"),
        ("return", "return"),
    ]
    fig, axes = plt.subplots(1, len(panels), figsize=(3.6 * len(panels), 3.8), squeeze=False)
    for ax, (key, name) in zip(axes[0], panels):
        v = np.array([table[n][key] for n in names], dtype=float)
        lo = np.array([table[n][key + "_lo"] for n in names], dtype=float)
        hi = np.array([table[n][key + "_hi"] for n in names], dtype=float)
        err = np.clip(np.nan_to_num(np.vstack([v - lo, hi - v]), nan=0.0), 0.0, None)
        ax.bar(range(len(names)), v, yerr=err, capsize=4, color="tab:blue", alpha=0.8)
        ax.set_xticks(range(len(names)), names, rotation=30, ha="right", fontsize=8)
        ax.set_title(name, fontsize=9)
        if key.endswith("_rate"):
            ax.set_ylim(0.0, 1.0)
    fig.suptitle(f"{title}; bars: 95 % intervals (Wilson for rates, bootstrap for means)", fontsize=10)
    fig.tight_layout()
    files.append(os.path.join(out, "bars.png"))
    fig.savefig(files[-1], dpi=100)
    plt.close(fig)
    n_trace = min(sum(e["trace"] is not None for e in episodes[names[0]]), 3)
    for k in range(n_trace):
        fig, axes = plt.subplots(2, len(names), figsize=(3.6 * len(names), 6), sharex=True, squeeze=False)
        for j, name in enumerate(names):
            e = episodes[name][k]
            tr = e["trace"]
            t = np.array(tr["t"])
            eul, fn = np.array(tr["euler_deg"]), np.array(tr["forces"])
            for i, lab in enumerate(("roll", "pitch", "yaw")):
                axes[0, j].plot(t, eul[:, i], label=lab)
            for i in range(fn.shape[1]):
                axes[1, j].plot(t, fn[:, i], label="abcdefgh"[i])
            outcome = "overturned" if e["overturned"] else ("released" if e["released"] else "upright")
            axes[0, j].set_title(f"{name}: {outcome}", fontsize=9)
            axes[1, j].set_xlabel("t, s")
        axes[0, 0].set_ylabel("base Euler angles, deg")
        axes[1, 0].set_ylabel("support force / machine weight")
        axes[0, 0].legend(fontsize=7)
        axes[1, 0].legend(fontsize=7, ncol=2)
        seed = episodes[names[0]][k]["seed"]
        fig.suptitle(f"{title.split(':')[0]}, scenario seed {seed}", fontsize=10)
        fig.tight_layout()
        files.append(os.path.join(out, f"history_seed{seed}.png"))
        fig.savefig(files[-1], dpi=100)
        plt.close(fig)
    return files


# ---------------------------------------------------------------------------- output folder
class OutputFolder:
    """One evaluation's folder: locked while the evaluation runs (a second one into it is
    refused), written in a staging folder, and the previous evaluation's files replaced all
    together at the end, so the folder never mixes two evaluations."""

    def __init__(self, path: str):
        self.path = path
        self.lock = os.path.join(path, LOCK)
        self.staging = os.path.join(path, f".partial-{os.getpid()}")

    def __enter__(self):
        try:
            os.makedirs(self.path, exist_ok=True)
            self._take_lock()
            os.makedirs(self.staging, exist_ok=True)
        except OSError as e:
            raise ValueError(f"--out: cannot write to {self.path!r} ({e.strerror or e})") from None
        return self

    def _take_lock(self) -> None:
        for _ in range(2):
            try:
                fd = os.open(self.lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                try:
                    pid = int(open(self.lock).read().strip() or 0)
                except (OSError, ValueError):
                    pid = 0
                if pid and _alive(pid):
                    raise ValueError(
                        f"another evaluation (pid {pid}) is writing to {self.path!r}: wait for it or choose --out"
                    ) from None
                with contextlib.suppress(FileNotFoundError):
                    os.remove(self.lock)  # stale: its evaluation died
                continue
            with os.fdopen(fd, "w") as f:
                f.write(str(os.getpid()))
            return
        raise ValueError(f"cannot lock {self.path!r}")  # pragma: no cover

    def commit(self) -> None:
        """Remove the previous evaluation's files, move this one's in."""
        old = [os.path.join(self.path, f) for f in RESULT_FILES]
        old += glob.glob(os.path.join(self.path, "history_seed*.png"))
        for f in old:
            with contextlib.suppress(FileNotFoundError):
                os.remove(f)
        for f in os.listdir(self.staging):
            os.replace(os.path.join(self.staging, f), os.path.join(self.path, f))

    def __exit__(self, *exc):
        shutil.rmtree(self.staging, ignore_errors=True)
        with contextlib.suppress(FileNotFoundError):
            os.remove(self.lock)
        return False


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - someone else's process
        return True
    return True


# ---------------------------------------------------------------------------- CLI
def build_parser() -> argparse.ArgumentParser:
    from agents.policies import POLICY_NAMES
    from crane_env.envs import ENV_IDS

    p = argparse.ArgumentParser(
        description="Compare crane policies on one fixed scenario set.",
        formatter_class=_HelpFormatter,
        epilog=(
            f"scripted policies: {', '.join(POLICY_NAMES)}\n"
            "models: an SB3 .zip (its own normalisation statistics beside it), a train.py run folder\n"
            "(--which), agents/pretrained/<env> (its model.zip, or a learned abort gate's folder, agents.gate);\n"
            "LABEL=POLICY names a column.\n"
            "results: <out>/<env>/results.csv, results.json, episodes.csv, bars.png, history_seed*.png"
        ),
    )
    p.add_argument("--env", default="CraneRecover-v1", help=f"env id: {', '.join(ENV_IDS)}")
    p.add_argument(
        "--policies",
        default=None,
        help="comma-separated policies (names, model .zip files, run folders); default: the env's scripted "
        "responses and its bundled policy",
    )
    p.add_argument("--which", default="best", choices=("best", "final"), help="the model of a run folder")
    p.add_argument("--episodes", type=int, default=200, help="scenarios per policy")
    p.add_argument(
        "--seed0", type=int, default=TEST_SEED0, help="first scenario seed (held out from training and model selection)"
    )
    p.add_argument(
        "--env-kwargs",
        nargs="+",
        default=None,
        metavar="FILE|MAP|KEY:VALUE",
        help="env kwargs as for train.py (default: those of the runs evaluated, which must agree)",
    )
    p.add_argument("--out", default=os.path.join("out", "evaluate"), help="parent folder: results go to <out>/<env>")
    p.add_argument("--workers", type=int, default=min(2, cpu_count()), help="worker processes")
    p.add_argument("--traces", type=int, default=3, help="scenarios whose time histories are plotted")
    p.add_argument("--oracle-population", type=int, default=None, help="the oracle's CEM population (policy 'oracle')")
    p.add_argument("--oracle-iterations", type=int, default=None, help="the oracle's CEM iterations")
    from agents.distributed import add_evaluate_arguments  # issue 16: --ray [ADDRESS]

    add_evaluate_arguments(p)
    return p


def _run_env_kwargs(spec: str, env_id: str) -> dict | None:
    """The env kwargs of the train.py run a model belongs to (None: not a model of a run)."""
    from agents.policies import run_config
    from agents.rllib_policy import is_rllib_path

    if not ((spec.endswith(".zip") and os.path.isfile(spec)) or (os.path.isdir(spec) and is_rllib_path(spec))):
        return None
    hp = run_config(spec, env_id)
    return None if hp is None else dict(hp.get("env_kwargs") or {})


def _env_kwargs_for(args, policies: list[tuple[str, str]], env_id: str) -> dict:
    """--env-kwargs where given, else those of the runs evaluated (they must agree)."""
    runs = {label: _run_env_kwargs(spec, env_id) for label, spec in policies}
    runs = {k: v for k, v in runs.items() if v is not None}
    if args.env_kwargs is not None:
        kw = parse_mapping_items(args.env_kwargs, "--env-kwargs")
        for label, v in runs.items():
            if v != kw:
                print(f"warning: {label} was trained with env kwargs {v}, evaluated with {kw}", file=sys.stderr)
        return kw
    distinct = {json.dumps(v, sort_keys=True) for v in runs.values()}
    if len(distinct) > 1:
        listing = "; ".join(f"{k}: {v}" for k, v in runs.items())
        raise ValueError(f"the runs were trained with different env kwargs ({listing}): choose with --env-kwargs")
    return next(iter(runs.values()), {}) or {}


def _oracle_records(args, policies, env_id: str, env_kwargs: dict, seeds: list[int], folder: str) -> dict:
    """With the policy ``oracle``: its records by seed (:func:`agents.oracle.run_oracle`, cached
    under ``<folder>/oracle``, computed in ``--workers`` processes) and their summary."""
    if not any(spec == "oracle" for _, spec in policies):
        return {}
    from agents.oracle import OracleSettings, oracle_cache_dir, run_oracle, summary

    kw = {}
    if getattr(args, "oracle_population", None) is not None:
        kw["population"] = args.oracle_population
        kw["elites"] = max(1, min(OracleSettings.elites, args.oracle_population // 2))
    if getattr(args, "oracle_iterations", None) is not None:
        kw["iterations"] = args.oracle_iterations
    settings = OracleSettings(**kw)
    print(f"oracle: searching {len(seeds)} scenarios (cached under {os.path.join(folder, 'oracle')})", flush=True)
    recs = run_oracle(env_id, seeds, env_kwargs, settings, args.workers, oracle_cache_dir(args.out, env_id))
    s = summary(recs)
    print(
        f"oracle: {s['rollouts_mean']:.0f} rollouts, {s['wall_s_mean']:.1f} s of one worker per scenario",
        flush=True,
    )
    return {"records": {r["seed"]: r for r in recs}, "summary": {**s, "settings": settings.to_dict()}}


def evaluate(args: argparse.Namespace) -> dict:
    import warnings

    from agents.policies import make_policy

    env_id = check_env_id(args.env)
    for name, v, low in (("--episodes", args.episodes, 1), ("--workers", args.workers, 1)) + (
        ("--traces", args.traces, 0),
        ("--seed0", args.seed0, 0),
    ):
        if v < low:
            raise ValueError(f"{name} must be >= {low}, got {v}")
    if getattr(args, "ray", None) is not None:
        from agents.distributed import require_ray

        require_ray("--ray")
    policies = parse_policies(default_policies(env_id) if args.policies is None else args.policies, args.which)
    env_kwargs = _env_kwargs_for(args, policies, env_id)
    env = check_env_kwargs(env_id, env_kwargs)
    # every policy loaded once here, in the env as evaluated: its own error, warnings said once
    loaded = {}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for label, spec in policies:
            loaded[label] = make_policy(spec, env)
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    lift = bool(env.unwrapped.task.has_success)
    release = bool(env.unwrapped.release_action)
    env.close()
    seeds = list(range(args.seed0, args.seed0 + args.episodes))
    folder = os.path.join(args.out, env_id)
    title = f"{env_id}: {args.episodes} episodes, seeds {seeds[0]}-{seeds[-1]}"
    with OutputFolder(folder) as out:
        where = "" if getattr(args, "ray", None) is None else f" on Ray ({args.ray})"
        print(f"{title}, {len(policies)} policies, {args.workers} worker(s){where} -> {folder}", flush=True)
        chunks = [c.tolist() for c in np.array_split(seeds, max(1, min(args.workers, len(seeds))))]
        starts = np.cumsum([0] + [len(c) for c in chunks])
        jobs = [
            (label, spec, c, max(0, args.traces - int(i0))) for label, spec in policies for c, i0 in zip(chunks, starts)
        ]
        replay = _oracle_records(args, policies, env_id, env_kwargs, seeds, folder)
        calls = [
            (env_id, spec, c, nt, env_kwargs, replay.get("records") if spec == "oracle" else None)
            for _, spec, c, nt in jobs
        ]
        if getattr(args, "ray", None) is not None:  # issue 16: Ray actors, the same chunks, the same run_episodes
            from agents.distributed import run_jobs_ray

            results = run_jobs_ray(calls, args.workers, args.ray)
        elif args.workers == 1:
            results = [run_episodes(*c) for c in calls]
        else:
            # spawn, not fork: the parent holds torch (the SB3 models checked above), whose thread
            # pools deadlock in forked children
            with ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context("spawn")) as ex:
                results = list(ex.map(run_episodes, *zip(*calls)))
        episodes: dict[str, list] = {label: [] for label, _ in policies}
        for (label, _, _, _), res in zip(jobs, results):
            for e in res:
                e["policy"] = label
            episodes[label].extend(res)
        table = {label: summarize(episodes[label], lift, release) for label, _ in policies}
        for label, spec in policies:
            pol = loaded[label]
            table[label] = {
                "spec": spec,
                "model": getattr(pol, "path", None) or None,
                "stats": getattr(pol, "stats", None),
                **table[label],
            }
        for label, spec in policies:
            if spec == "oracle":
                table[label]["oracle"] = replay["summary"]
        keys = [k for k in next(iter(table.values())) if k not in ("spec", "model", "stats", "oracle")]
        with open(os.path.join(out.staging, "results.csv"), "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["policy", *keys, "spec"])
            for p, r in table.items():
                w.writerow([p, *[r[k] for k in keys], r["spec"]])
        with open(os.path.join(out.staging, "episodes.csv"), "w", newline="") as f:
            cols = [k for k in episodes[policies[0][0]][0] if k != "trace"]
            w = csv.writer(f)
            w.writerow(cols)
            for label, _ in policies:
                for e in episodes[label]:
                    w.writerow([e[k] for k in cols])
        figures = plot(table, episodes, out.staging, lift, release, title)
        final = [os.path.join(folder, os.path.basename(f)) for f in figures]
        result = {
            "env": env_id,
            "episodes": args.episodes,
            "seeds": [seeds[0], seeds[-1]],
            "env_kwargs": env_kwargs,
            "policies": table,
            "figures": final,
        }
        with open(os.path.join(out.staging, "results.json"), "w") as f:
            json.dump(result, f, indent=2, default=lambda x: None)
        out.commit()
    lines = format_table(table, lift, release)
    print("\n".join(lines))
    result["table"] = lines
    result["folder"] = folder
    return result


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        result = evaluate(args)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {result['folder']}: results.csv, results.json, episodes.csv, bars.png, history plots")
    return 0
