"""The evaluate.py CLI: every policy on the same fixed, seeded scenario set, in parallel.

Scenario seeds start at :data:`agents.training.TEST_SEED0` (20 000), disjoint from training
seeds and from the model-selection set of train.py (seeds from 10 000). Reports per policy:
overturn rate, success rate (Lift), payload releases, mean and 95th-percentile peak tilt,
minimum stability margin, mean return, time to target (Lift), with 95 % confidence intervals
(Wilson for rates, Student t for means); writes ``results.csv``, ``results.json``,
``episodes.csv`` and plots (bars with intervals, time histories).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import multiprocessing
import os
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from agents.training import TEST_SEED0, check_env_id

Z95 = 1.959963984540054


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a rate k / n."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, c - h), min(1.0, c + h))


def t_interval(x) -> tuple[float, float, float]:
    """(mean, low, high): Student-t 95 % interval of the mean (nan without data)."""
    x = np.asarray([v for v in x if np.isfinite(v)], dtype=float)
    if x.size == 0:
        return (math.nan, math.nan, math.nan)
    m = float(x.mean())
    if x.size == 1:
        return (m, math.nan, math.nan)
    from scipy import stats

    h = float(stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size))
    return (m, m - h, m + h)


def run_episodes(env_id: str, policy: str, seeds: list[int], n_trace: int) -> list[dict]:
    """Episodes of one policy on the given scenario seeds (one worker process)."""
    import gymnasium as gym

    import crane_env  # noqa: F401 - registers the envs
    from agents.policies import make_policy

    try:
        import torch

        torch.set_num_threads(1)  # one process per worker already
    except ImportError:  # pragma: no cover
        pass
    env = gym.make(env_id)
    u = env.unwrapped
    pol = make_policy(policy, env)
    S, sc = u.observation_structure, u.observation_scales
    ang = [S[n] for n in ("base_roll", "base_pitch", "base_yaw")]
    forces = [i for n, i in S.items() if n.startswith("force_")]
    out = []
    for k, seed in enumerate(seeds):
        obs, info = env.reset(seed=seed)
        if hasattr(pol, "reset"):
            pol.reset()
        ret, peak, min_margin, t_target, start = 0.0, info["tilt_deg"], info["stability_margin"], math.nan, True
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
            peak = max(peak, info["tilt_deg"])
            min_margin = min(min_margin, info["stability_margin"])
            if info.get("is_success") and not math.isfinite(t_target):
                t_target = info["time"]
            if term or trunc:
                break
        out.append(
            {
                "policy": policy,
                "seed": seed,
                "overturned": bool(info["overturned"]),
                "success": bool(info.get("is_success", False)),
                "released": bool(info["payload_released"]),
                "peak_tilt_deg": peak,
                "min_margin_m": min_margin,
                "return": ret,
                "time_to_target_s": t_target,
                "sim_error": info["sim_error"],
                "trace": trace,
            }
        )
    env.close()
    return out


def summarize(episodes: list[dict], lift: bool) -> dict:
    n = len(episodes)
    row: dict = {"episodes": n}
    rates = ["overturned", "released"] + (["success"] if lift else [])
    for key in rates:
        k = sum(e[key] for e in episodes)
        lo, hi = wilson(k, n)
        row[f"{key}_rate"], row[f"{key}_rate_lo"], row[f"{key}_rate_hi"] = k / n if n else math.nan, lo, hi
    means = ["peak_tilt_deg", "min_margin_m", "return"] + (["time_to_target_s"] if lift else [])
    for key in means:
        m, lo, hi = t_interval([e[key] for e in episodes])
        row[key], row[f"{key}_lo"], row[f"{key}_hi"] = m, lo, hi
    row["peak_tilt_deg_p95"] = float(np.percentile([e["peak_tilt_deg"] for e in episodes], 95)) if n else math.nan
    row["min_margin_m_min"] = float(min(e["min_margin_m"] for e in episodes)) if n else math.nan
    row["sim_errors"] = sum(bool(e["sim_error"]) for e in episodes)
    return row


def print_table(table: dict[str, dict], lift: bool) -> None:
    def f(r, k, pct=False):
        s = 100.0 if pct else 1.0
        return f"{r[k] * s:.1f} [{r[k + '_lo'] * s:.1f}, {r[k + '_hi'] * s:.1f}]"

    cols = ["overturn %", "release %"] + (["success %"] if lift else [])
    cols += ["peak tilt deg", "p95 tilt", "min margin m", "return"] + (["t target s"] if lift else [])
    width = max(len(p) for p in table) + 2
    print("policy".ljust(width) + " | ".join(c.rjust(22) for c in cols))
    for p, r in table.items():
        cells = [f(r, "overturned_rate", True), f(r, "released_rate", True)]
        cells += [f(r, "success_rate", True)] if lift else []
        cells += [f(r, "peak_tilt_deg"), f"{r['peak_tilt_deg_p95']:.1f}", f(r, "min_margin_m"), f(r, "return")]
        cells += [f(r, "time_to_target_s")] if lift else []
        print(p.ljust(width) + " | ".join(c.rjust(22) for c in cells))


def plot(table: dict, episodes: dict, out: str, lift: bool) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    names = list(table)
    labels = [os.path.basename(n) if n.endswith(".zip") else n for n in names]
    panels = [("overturned_rate", "overturn rate"), ("peak_tilt_deg", "peak tilt, deg"), ("return", "return")]
    if lift:
        panels.insert(1, ("success_rate", "success rate"))
    fig, axes = plt.subplots(1, len(panels), figsize=(4 * len(panels), 3.5))
    for ax, (key, title) in zip(axes, panels):
        v = np.array([table[n][key] for n in names], dtype=float)
        lo = np.array([table[n][key + "_lo"] for n in names], dtype=float)
        hi = np.array([table[n][key + "_hi"] for n in names], dtype=float)
        err = np.nan_to_num(np.vstack([v - lo, hi - v]), nan=0.0)
        ax.bar(range(len(names)), v, yerr=err, capsize=4, color="tab:blue", alpha=0.8)
        ax.set_xticks(range(len(names)), labels, rotation=30, ha="right")
        ax.set_title(title + " (95 % CI)")
    fig.tight_layout()
    files.append(os.path.join(out, "bars.png"))
    fig.savefig(files[-1], dpi=100)
    plt.close(fig)
    n_trace = min(sum(e["trace"] is not None for e in episodes[names[0]]), 3)
    for k in range(n_trace):
        fig, axes = plt.subplots(2, len(names), figsize=(4 * len(names), 6), sharex=True, squeeze=False)
        for j, name in enumerate(names):
            e = episodes[name][k]
            tr = e["trace"]
            t = np.array(tr["t"])
            eul, fn = np.array(tr["euler_deg"]), np.array(tr["forces"])
            for i, lab in enumerate(("roll", "pitch", "yaw")):
                axes[0, j].plot(t, eul[:, i], label=lab)
            for i in range(fn.shape[1]):
                axes[1, j].plot(t, fn[:, i], label="abcdefgh"[i])
            axes[0, j].set_title(f"{labels[j]}, seed {e['seed']}" + (" (overturned)" if e["overturned"] else ""))
            axes[1, j].set_xlabel("t, s")
        axes[0, 0].set_ylabel("base Euler angles, deg")
        axes[1, 0].set_ylabel("support force / machine weight")
        axes[0, 0].legend(fontsize=7)
        axes[1, 0].legend(fontsize=7, ncol=2)
        fig.tight_layout()
        files.append(os.path.join(out, f"history_seed{episodes[names[0]][k]['seed']}.png"))
        fig.savefig(files[-1], dpi=100)
        plt.close(fig)
    return files


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description="Compare crane policies on one fixed scenario set.")
    p.add_argument("--env", default="CraneRecover-v0")
    p.add_argument(
        "--policies",
        default=None,
        help="comma-separated names or model .zip paths (default: the scripted responses and the bundled "
        "policy of the env, agents/pretrained/<env>/model.zip, where there is one)",
    )
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument(
        "--seed0", type=int, default=TEST_SEED0, help="first scenario seed (held out from training and model selection)"
    )
    p.add_argument("--out", default=os.path.join("out", "evaluate"))
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--traces", type=int, default=3, help="scenarios whose time histories are plotted")
    from agents.distributed import add_evaluate_arguments  # issue 16: --ray

    add_evaluate_arguments(p)
    return p


def evaluate(args: argparse.Namespace) -> dict:
    import gymnasium as gym

    import crane_env  # noqa: F401
    from agents.policies import make_policy

    env_id = check_env_id(args.env)
    if args.policies is None:
        args.policies = default_policies(args.env)
    policies = [p.strip() for p in args.policies.split(",") if p.strip()]
    if not policies:
        raise ValueError("--policies names no policy")
    if args.episodes < 1 or args.workers < 1:
        raise ValueError("--episodes and --workers must be >= 1")
    env = gym.make(env_id)
    for p in policies:  # fail early, with the policy's own error
        make_policy(p, env)
    env.close()
    lift = env_id == "CraneLift-v0"
    seeds = list(range(args.seed0, args.seed0 + args.episodes))
    chunks = [c.tolist() for c in np.array_split(seeds, max(1, min(args.workers, len(seeds))))]
    jobs = [
        (p, c, max(0, args.traces - i0))
        for p in policies
        for c, i0 in zip(chunks, np.cumsum([0] + [len(c) for c in chunks]))
    ]
    episodes: dict[str, list] = {p: [] for p in policies}
    if getattr(args, "ray", None) is not None:  # issue 16: Ray actors, the same run_episodes
        from agents.distributed import run_jobs_ray

        results = run_jobs_ray(env_id, jobs, args.workers, args.ray)
    elif args.workers == 1:
        results = [run_episodes(env_id, p, c, nt) for p, c, nt in jobs]
    else:
        # spawn, not fork: the parent may hold torch (an SB3 model checked above), whose thread
        # pools deadlock in forked children
        with ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context("spawn")) as ex:
            results = list(ex.map(run_episodes, *zip(*[(env_id, p, c, nt) for p, c, nt in jobs])))
    for (p, _, _), res in zip(jobs, results):
        episodes[p].extend(res)
    table = {p: summarize(episodes[p], lift) for p in policies}
    os.makedirs(args.out, exist_ok=True)
    keys = list(next(iter(table.values())))
    with open(os.path.join(args.out, "results.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["policy", *keys])
        for p, r in table.items():
            w.writerow([p, *[r[k] for k in keys]])
    with open(os.path.join(args.out, "episodes.csv"), "w", newline="") as f:
        cols = [k for k in episodes[policies[0]][0] if k != "trace"]
        w = csv.writer(f)
        w.writerow(cols)
        for p in policies:
            for e in episodes[p]:
                w.writerow([e[k] for k in cols])
    figures = plot(table, episodes, args.out, lift)
    result = {"env": env_id, "seeds": [seeds[0], seeds[-1]], "policies": table, "figures": figures}
    with open(os.path.join(args.out, "results.json"), "w") as f:
        json.dump(result, f, indent=2, default=lambda x: None)
    print_table(table, lift)
    return result


PRETRAINED_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "pretrained")


def default_policies(env_id: str) -> str:
    """The scripted responses for the env and its bundled policy (agents/pretrained/<env>/model.zip)."""
    names = "no-action,stop,drop-load,raise-boom,retract-raise" if env_id == "CraneRecover-v0" else "lift,lift-limited"
    bundled = os.path.join(PRETRAINED_DIR, env_id, "model.zip")
    return names + (f",{bundled}" if os.path.exists(bundled) else "")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        evaluate(args)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {args.out}/results.csv, results.json, episodes.csv and plots")
    return 0
