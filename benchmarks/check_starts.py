"""How many episode starts do not settle: the site slope against a payload sized on level ground.

Not a speed benchmark: the measurement behind the "Starting State" paragraph of
:class:`crane_env.envs.CraneEnv`. The scenario draw sizes the payload as a share of the start
pose's static tipping payload on level ground and draws the site slope afterwards, so a payload
near the limit may not stand on the slope: the reset's settle then ends unsettled
(``sim.settled`` False) and the crane tips with no ground failure. For each id and difficulty
this resets seeds ``--seed0`` .. ``--seed0 + --episodes - 1`` and prints how many starts are
unsettled; with ``--replay`` it also replays each unsettled scenario with the slope set to 0
(does it settle on level ground?) and without its ground failure and start motion, every valve
closed, for the episode (does it overturn anyway?).

Run from the repository root::

    python benchmarks/check_starts.py                       # 300 seeds of each v1 id and difficulty
    python benchmarks/check_starts.py --ids CraneRecover-v1 --difficulties standard --replay
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run from anywhere without the package installed
    sys.path.insert(0, str(ROOT))


def unsettled(env_id: str, difficulty: str, seeds: range) -> list[int]:
    """The seeds whose start is not settled."""
    import gymnasium as gym

    import crane_env  # noqa: F401 - registers the envs

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gym.make(env_id, difficulty=difficulty).unwrapped
    out = []
    for s in seeds:
        env.reset(seed=s)
        if not env.sim.settled:
            out.append(s)
    return out


def replay(env_id: str, difficulty: str, seed: int) -> tuple[bool, bool]:
    """(settled with the slope set to 0, overturned with no ground failure, no start motion and
    every valve closed) of scenario ``seed``."""
    import gymnasium as gym

    import crane_env  # noqa: F401

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        wrapped = gym.make(env_id, difficulty=difficulty)  # with its time limit
    env = wrapped.unwrapped
    _, info = env.reset(seed=seed)
    sc = info["scenario"]
    env.reset(options={"scenario": dataclasses.replace(sc, slope=0.0)})
    level = bool(env.sim.settled)
    quiet = dataclasses.replace(sc, failure_support=-1, failure_time=math.inf, initial_voltages=(0.0,) * 4)
    wrapped.reset(options={"scenario": quiet})
    hold = np.zeros(env.action_space.shape)
    if env.release_action:
        hold[4] = -1.0  # the release lever off
    while True:
        _, _, term, trunc, info = wrapped.step(hold)
        if term or trunc:
            return level, bool(info["overturned"])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ids", default="CraneRecover-v1,CraneLift-v1")
    p.add_argument("--difficulties", default="easy,standard,hard")
    p.add_argument("--episodes", type=int, default=300)
    p.add_argument("--seed0", type=int, default=0)
    p.add_argument("--replay", action="store_true", help="replay each unsettled start level and without its failure")
    args = p.parse_args(argv)
    if args.episodes < 1 or args.seed0 < 0:
        p.error("--episodes must be >= 1 and --seed0 >= 0")
    seeds = range(args.seed0, args.seed0 + args.episodes)
    from crane_env.envs.tasks.base import DIFFICULTIES
    from crane_env.registration import ENV_SPECS

    bad = [i for i in args.ids.split(",") if i not in ENV_SPECS or ENV_SPECS[i][2] < 1]
    if bad:
        p.error(f"--ids: not a v1 env id: {', '.join(map(repr, bad))} (the difficulties are v1's)")
    bad = [d for d in args.difficulties.split(",") if d not in DIFFICULTIES]
    if bad:
        p.error(f"--difficulties: unknown {', '.join(map(repr, bad))} (known: {', '.join(DIFFICULTIES)})")
    for env_id in args.ids.split(","):
        for diff in args.difficulties.split(","):
            bad = unsettled(env_id, diff, seeds)
            span = f"seeds {seeds.start}-{seeds.stop - 1}"
            print(f"{env_id} {diff}: {len(bad)} of {args.episodes} starts unsettled ({span})")
            if bad:
                print(f"  seeds: {bad}")
            if args.replay and bad:
                rows = [replay(env_id, diff, s) for s in bad]
                print(f"  settled with the slope set to 0: {sum(r[0] for r in rows)} of {len(bad)}")
                n_over = sum(r[1] for r in rows)
                print(f"  overturned with no failure, no start motion, valves closed: {n_over} of {len(bad)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
