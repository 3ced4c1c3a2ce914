"""Can a response that starts at the ground failure save the lifts that lift-sequenced overturns?

Not a speed benchmark: a check of the analysis in ``agents/pretrained/CraneLift-v1-residual/README.md``
(issue 14). The Lift oracle saves every crane of the test sets, but where ``lift-sequenced``
overturns after a ground failure its save is not to lift at all: a choice made before the
failure, which needs knowing it in advance. A learned operator cannot know it; what it can do is
react. For each scenario seed this runs the base operator (``--policy``, default
``lift-sequenced``) and, from a trigger on, the responses below, and prints the best outcome of
each group:

- **tilt**: the reactive family of :mod:`agents.reactive` on its tilt triggers (the base tilt
  past 1, 2, 3 or 5 deg, armed from the failure time on: the observation shows them); its
  responses: stop, boom up (0.5, 1), telescope in and boom up (0.5, 1), the load lowered (winch
  out, 0.5, 1), the load lowered with telescope in and boom up, each from all valves closed;
- **at failure**: the same responses triggered at the failure time and 0.5 s after it
  (privileged timing, but no earlier than the failure: a bound on the fastest reaction);
- **CEM after failure**: the oracle's cross-entropy search (:mod:`agents.oracle`, its default
  population and iterations) over piecewise-constant valve offsets to the base operator's
  sequence on the segments from the failure time on only, the sequence before the failure kept:
  the best any response could do that behaves as the base operator until the ground fails.

Outcomes: ``target`` (at the target with the sway under 2 deg), ``upright``, ``overturned``.

Run from the repository root::

    python benchmarks/check_lift_failures.py 20013 20044                         # seeds
    python benchmarks/check_lift_failures.py --overturned out/evaluate/CraneLift-v1/episodes.csv
    python benchmarks/check_lift_failures.py --overturned set1/episodes.csv --overturned set2/episodes.csv
    python benchmarks/check_lift_failures.py --no-cem ...                        # the families only

``--overturned`` takes the seeds where the policy overturned after a ground failure in an
``evaluate.py`` episodes file. 25-75 s of one core a scenario with the CEM (224 rollouts at most).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for _p in (ROOT, ROOT / "benchmarks"):  # the package and compare_episodes, run from anywhere
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

from compare_episodes import overturned_seeds  # noqa: E402

from agents.policies import check_policy  # noqa: E402

NAMES = {0: "overturned", 1: "upright", 2: "target"}


def _klass(o) -> int:
    if o.sim_error or o.overturned:
        return 0
    return 2 if o.success else 1


def reactive_cem(env, sc, base_seq: np.ndarray, t0: float, settings) -> tuple[int, int, float]:
    """(best class, rollouts, best peak tilt deg) of the CEM over offsets after the failure."""
    from agents.oracle import build_sequence, rollout, segment_bounds

    u = env.unwrapped
    n_steps = int(env.spec.max_episode_steps)
    base = np.empty((n_steps, 4))
    m = min(len(base_seq), n_steps)
    base[:m] = base_seq[:m, :4]
    base[m:] = base_seq[m - 1, :4]
    bounds = segment_bounds(sc, t0, u.dt, n_steps, settings)
    K = len(bounds) - 1
    free = np.zeros((K, 1))
    free[settings.pre_segments :] = 1.0  # the segments before the failure keep the base sequence
    rng = np.random.default_rng([int(settings.seed), 7, int(round(sc.failure_time * 1000))])
    mean, std = np.zeros((K, 4)), np.full((K, 4), settings.init_std)
    best, best_peak, n = -1, math.nan, 0
    a = settings.smoothing
    for _ in range(settings.iterations):
        offs = (mean + std * rng.standard_normal((settings.population, K, 4))) * free
        offs[0] = mean * free
        scores = []
        for j in range(settings.population):
            o, _ = rollout(env, sc, actions=build_sequence(base, offs[j], bounds, None, 4))
            n += 1
            k = _klass(o)
            scores.append((k, o.ret))
            if k > best or (k == best and o.peak_tilt_deg < best_peak):
                best, best_peak = k, o.peak_tilt_deg
        if best == 2:
            break
        order = sorted(range(settings.population), key=lambda j: scores[j], reverse=True)[: settings.elites]
        mean = a * offs[order].mean(axis=0) + (1 - a) * mean
        std = np.maximum(a * offs[order].std(axis=0) + (1 - a) * std, settings.min_std)
    return best, n, best_peak


def run(seeds: list[int], policy: str = "lift-sequenced", cem: bool = True) -> list[dict]:
    import warnings

    import gymnasium as gym

    import crane_env  # noqa: F401 - registers the envs
    from agents.oracle import OracleSettings, rollout
    from agents.policies import make_policy
    from agents.reactive import candidates

    env = gym.make("CraneLift-v1")
    u = env.unwrapped
    settings = OracleSettings()
    rows = []
    for seed in seeds:
        t_start = time.perf_counter()
        _, info = env.reset(seed=seed)
        sc, t0 = info["scenario"], float(info["time"])
        if sc.failure_support < 0:
            print(f"seed {seed}: no ground failure, skipped", file=sys.stderr)
            continue
        base_op = make_policy(policy, u)
        o_base, seq = rollout(env, sc, base_op)
        row = {
            "seed": seed,
            "failure s": sc.failure_time - t0,
            "payload kg": sc.payload,
            policy: NAMES[_klass(o_base)],
        }
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            members = candidates(u, sc, policy)
        for gname, observable in (("tilt", True), ("at failure", False)):
            best, best_name = -1, ""
            for name, obs_trigger, op in members:
                if obs_trigger != observable:
                    continue
                o, _ = rollout(env, sc, op)
                if _klass(o) > best:
                    best, best_name = _klass(o), name.split(">", 1)[1]
                if best == 2:
                    break
            row[gname] = f"{NAMES[best]} ({best_name})" if best > 0 else NAMES[best]
        if cem:
            k, n, peak = reactive_cem(env, sc, seq, t0, settings)
            row["CEM after failure"] = f"{NAMES[k]} ({n} rollouts, peak {peak:.1f} deg)"
        row["wall s"] = time.perf_counter() - t_start
        rows.append(row)
        print(" | ".join(f"{v:.1f}" if isinstance(v, float) else str(v) for v in row.values()), flush=True)
    env.close()
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("seeds", nargs="*", type=int, help="scenario seeds (CraneLift-v1)")
    ap.add_argument("--policy", default="lift-sequenced", help="the base operator (a make_policy name)")
    ap.add_argument(
        "--overturned",
        metavar="EPISODES_CSV",
        action="append",
        default=[],
        help="the failure overturns of --policy in this file (repeatable)",
    )
    ap.add_argument("--no-cem", action="store_true", help="the response families only")
    args = ap.parse_args(argv)
    seeds = list(args.seeds)
    try:
        check_policy(args.policy, "CraneLift-v1")
    except (OSError, ValueError) as e:
        ap.error(f"--policy: {e}")
    for path in args.overturned:
        try:
            seeds += overturned_seeds(path, args.policy, ground_failed=True)
        except (OSError, ValueError) as e:
            ap.error(f"--overturned: {e}")
    if not seeds:
        ap.error("give seeds or --overturned")
    if min(seeds) < 0:
        ap.error("seeds must be >= 0")
    keys = ["seed", "failure s", "payload kg", args.policy, "tilt", "at failure"]
    keys += [] if args.no_cem else ["CEM after failure"]
    print(" | ".join(keys + ["wall s"]))
    rows = run(seeds, args.policy, cem=not args.no_cem)
    for g in keys[4:]:
        saved = sum(not r[g].startswith("overturned") for r in rows)
        target = sum(r[g].startswith("target") for r in rows)
        print(f"{g}: upright in {saved} of {len(rows)}, at the target in {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
