"""Where the scripted lift operator overturns CraneLift-v1 without a ground failure: its path.

Not a speed benchmark: a check of the analysis in ``agents/pretrained/CraneLift-v1-residual/README.md``
(issue 14). For each scenario seed it runs the stock lift operator (or ``--policy``, e.g.
``lift-sequenced``) and the same operator with one rule added (no boom-down while the telescope
is more than 0.3 m longer than the target's, or while the boom is below the target's angle) and
prints, for both, whether the crane overturned and reached the target, plus the payload's share
of the static load chart (``crane_env.physics.load_chart``) at the start and its largest along
the operator's trajectory, against the share on the poses the Lift draw checks (start and
target, slewed along the path).

Run from the repository root::

    python benchmarks/check_lift_path.py 40116 40142 40027        # seeds of the second test set
    python benchmarks/check_lift_path.py --overturned out/evaluate/CraneLift-v1/episodes.csv
    python benchmarks/check_lift_path.py --policy lift-sequenced 20078 20126 40111

``--overturned`` takes the seeds the ``--policy`` overturned in an ``evaluate.py`` episodes file.
The rule is a diagnostic, not a baseline: it blocks the luff rather than sequencing the motions,
so the lift often stalls short of the target.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for _p in (ROOT, ROOT / "benchmarks"):  # the package and compare_episodes, run from anywhere
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

from compare_episodes import overturned_seeds  # noqa: E402

from agents.policies import check_policy  # noqa: E402


def run(seeds: list[int], policy: str = "lift") -> list[dict]:
    import gymnasium as gym

    import crane_env  # noqa: F401 - registers the envs
    from agents.policies import make_policy
    from crane_env.envs.tasks.lift import LiftTask
    from crane_env.physics.load_chart import LoadChart

    chart = LoadChart.for_model()
    env = gym.make("CraneLift-v1")
    u = env.unwrapped
    S = u.observation_structure
    lift = make_policy(policy, env)
    rows = []
    for seed in seeds:
        row = {"seed": seed}
        for careful in (False, True):
            obs, info = env.reset(seed=seed)
            lift.reset()
            sc = u.scenario
            s2, e2, t2, _ = sc.target_pose
            checked = math.inf
            n = LiftTask.PATH_POINTS  # the slew angles the draw checks
            for k in range(n):
                sk = sc.swing + (s2 - sc.swing) * k / (n - 1)
                checked = min(checked, chart.limit(sk, e2, t2), chart.limit(sk, sc.elevation, sc.telescope))
            worst = 0.0
            start = None
            for _ in range(600):
                a, _ = lift.predict(obs, deterministic=True)
                a = np.array(a, dtype=float)
                o = obs * u.observation_scales
                el, te = float(o[S["boom_elevation"]]), float(o[S["telescope"]])
                sw = math.atan2(o[S["swing_sin"]], o[S["swing_cos"]])
                share = sc.payload / chart.limit(sw, el, te)
                start = share if start is None else start
                worst = max(worst, share)
                if careful and a[1] < 0 and (te > t2 + 0.3 or el < e2):
                    a[1] = 0.0
                obs, _, term, trunc, info = env.step(a)
                if term or trunc:
                    break
            tag = "careful" if careful else policy
            row[f"{tag} overturned"] = bool(info["overturned"])
            row[f"{tag} success"] = bool(info.get("is_success", False))
            if not careful:
                row["ground failed"] = bool(info["ground_failed"])
                row["share checked"] = sc.payload / checked
                row["share at start"] = start
                row["share on the way"] = worst
        rows.append(row)
    env.close()
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("seeds", nargs="*", type=int, help="scenario seeds")
    ap.add_argument("--policy", default="lift", help="the operator run (a make_policy name; default lift)")
    ap.add_argument("--overturned", metavar="EPISODES_CSV", help="the seeds --policy overturned in this file")
    args = ap.parse_args(argv)
    seeds = list(args.seeds)
    try:
        check_policy(args.policy, "CraneLift-v1")
    except (OSError, ValueError) as e:
        ap.error(f"--policy: {e}")
    if args.overturned:
        try:
            seeds += overturned_seeds(args.overturned, args.policy)
        except (OSError, ValueError) as e:
            ap.error(f"--overturned: {e}")
    if not seeds:
        what = f"no overturn of --policy {args.policy} in {args.overturned}" if args.overturned else "no seed"
        ap.error(f"{what}: give seeds or --overturned")
    if min(seeds) < 0:
        ap.error("seeds must be >= 0")
    rows = run(seeds, args.policy)
    p = args.policy
    keys = list(rows[0])
    print(" | ".join(keys))
    for r in rows:
        print(" | ".join(f"{v:.2f}" if isinstance(v, float) else str(v) for v in r.values()))
    parts = {
        "without a ground failure": [r for r in rows if not r["ground failed"]],
        "after a ground failure": [r for r in rows if r["ground failed"]],
    }
    for name, part in parts.items():
        if part:
            print(
                f"{name}: {len(part)} scenarios; overturned: {p} {sum(r[f'{p} overturned'] for r in part)}, "
                f"careful {sum(r['careful overturned'] for r in part)}; at the target: {p} "
                f"{sum(r[f'{p} success'] for r in part)}, careful {sum(r['careful success'] for r in part)}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
