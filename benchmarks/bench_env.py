"""Speed of the Gymnasium layer: env steps per second against the raw simulator on the same work.

Run from the repository root::

    python benchmarks/bench_env.py            # about a minute
    python benchmarks/bench_env.py --quick    # smoke test

For each id, random actions (seeded) are applied for a number of control steps, episodes reset
as they end. The same sequence is then replayed on the bare :class:`crane_env.physics.Simulator`
of the env: each episode restored to its start state, the same valve voltages set with
``command_valves`` and ``advance(control_period)`` called. Both runs simulate the same seconds
along the same trajectories, so ``env layer overhead`` (env time / simulator time - 1) is what
the env adds: observation, reward terms, info, checks. Resets are timed separately, and
``--reset-breakdown`` splits them (``reset_breakdown``): the time spent in the static payload
limits of the draw, the settles (``Simulator.reset``), the packing of the scenario's model, the
start motion and the rest (the sampler's and the env's Python), each exclusive of the others.
One figure a line as ``name: value``; single thread, pinned to one core where the OS allows it.
"""

from __future__ import annotations

import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import argparse  # noqa: E402
import functools  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
#: the envs benchmarked (the current task versions)
BENCH_IDS = ("CraneLift-v1", "CraneRecover-v1")
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def measure(env_id: str, n_steps: int, seed: int = 0) -> dict[str, float]:
    import gymnasium as gym

    import crane_env  # noqa: F401

    env = gym.make(env_id).unwrapped  # the bare env: no TimeLimit/checker wrappers in the timing
    rng = np.random.default_rng(seed)
    limit = gym.spec(env_id).max_episode_steps
    env.reset(seed=seed)
    for _ in range(3):  # compile / warm
        env.step(env.action_space.sample())
    # 1. the env, recording each episode's start state and actions
    episodes = []
    t_reset = 0.0
    t_env = 0.0
    steps = 0
    ep = 0
    while steps < n_steps:
        t0 = time.perf_counter()
        env.reset(seed=seed + ep)
        t_reset += time.perf_counter() - t0
        start = (env.sim.get_state(), env.sim.model)
        actions = rng.uniform(-1, 1, (limit,) + env.action_space.shape).astype(np.float32)
        if actions.shape[1] == 5:
            actions[:, 4] = -1.0  # no release: same physics in both runs
        k = 0
        t0 = time.perf_counter()
        while k < limit and steps < n_steps:
            _, _, term, _, _ = env.step(actions[k])
            k += 1
            steps += 1
            if term:
                break
        t_env += time.perf_counter() - t0
        episodes.append((start, actions[:k]))
        ep += 1
    # 2. the same work on the bare simulator
    sim = env.sim
    t_sim = 0.0
    for (s0, model), acts in episodes:
        sim.set_model(model)
        sim.set_state(s0)
        t0 = time.perf_counter()
        for a in acts:
            sim.command_valves(10.0 * a[:4])
            sim.advance(env.dt)
        t_sim += time.perf_counter() - t0
    sim_seconds = steps * env.dt
    return {
        "env steps per second": steps / t_env,
        "simulator steps per second (same simulated time)": steps / t_sim,
        "env layer overhead (%)": 100.0 * (t_env / t_sim - 1.0),
        "real-time factor (env)": sim_seconds / t_env,
        "reset time (ms)": 1e3 * t_reset / len(episodes),
        "episodes": len(episodes),
    }


#: untimed resets (and a step each) before ``reset_breakdown`` times its resets
WARM_RESETS = 8
#: the simulator methods a reset's time is split into, by the name they are reported under
RESET_PARTS = {
    "static_payload_limit": "static payload limits",
    "reset": "settles (Simulator.reset)",
    "set_model": "model packing (Simulator.set_model)",
    "advance": "start motion (Simulator.advance)",
}


def reset_breakdown(env_id: str, n_resets: int, seed: int = 0) -> dict[str, float]:
    """Mean ms per env reset spent in each of ``RESET_PARTS`` (exclusive: what a static limit
    calls, its unsettled resets included, counts as the limit's), the rest, and the calls per
    reset of each."""
    import gymnasium as gym

    import crane_env  # noqa: F401

    env = gym.make(env_id).unwrapped
    for k in range(WARM_RESETS):  # compile / warm: a start motion and a failure among them
        env.reset(seed=seed + 100_000 + k)
        env.step(env.action_space.sample())
    sim = env.sim
    own = dict.fromkeys(RESET_PARTS, 0.0)
    calls = dict.fromkeys(RESET_PARTS, 0)
    stack: list[float] = []  # the time of nested timed calls, per open call
    in_limit = [False]

    def timed(name, fn):
        @functools.wraps(fn)
        def wrapper(*args, **kwargs):
            if in_limit[0]:  # inside a static limit: the limit's own time
                return fn(*args, **kwargs)
            in_limit[0] = name == "static_payload_limit"
            stack.append(0.0)
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                dt = time.perf_counter() - t0
                in_limit[0] = False
                inner = stack.pop()
                own[name] += dt - inner
                calls[name] += 1
                if stack:
                    stack[-1] += dt

        return wrapper

    for name in RESET_PARTS:  # instance attributes shadow the methods, for the sampler's calls too
        setattr(sim, name, timed(name, getattr(sim, name)))
    total = 0.0
    for k in range(n_resets):
        t0 = time.perf_counter()
        env.reset(seed=seed + 1 + k)
        total += time.perf_counter() - t0
    out = {"reset: total (ms)": 1e3 * total / n_resets}
    for name, label in RESET_PARTS.items():
        out[f"reset: {label} (ms)"] = 1e3 * own[name] / n_resets
    out["reset: the rest, the sampler's and the env's Python (ms)"] = 1e3 * (total - sum(own.values())) / n_resets
    for name, label in RESET_PARTS.items():
        out[f"reset: {label}, calls per reset"] = calls[name] / n_resets
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="few steps (smoke test)")
    ap.add_argument("--steps", type=int, default=None, help="control steps per id")
    ap.add_argument("--json", metavar="PATH")
    ap.add_argument(
        "--ids",
        default=",".join(BENCH_IDS),
        help="comma-separated env ids (default: the current task versions; CraneLift-v0 compares with older trees)",
    )
    ap.add_argument("--reset-breakdown", type=int, default=0, metavar="N", help="also split N resets per id")
    args = ap.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
        except OSError:
            pass
    n = (200 if args.quick else 5000) if args.steps is None else args.steps
    if n < 1:
        ap.error(f"--steps must be >= 1, got {n}")
    from crane_env.registration import ENV_SPECS

    bad = [i for i in args.ids.split(",") if i not in ENV_SPECS]
    if bad:
        ap.error(f"--ids: unknown env id(s) {', '.join(map(repr, bad))} (known: {', '.join(ENV_SPECS)})")
    figures = {}
    for env_id in args.ids.split(","):
        parts = measure(env_id, n)
        if args.reset_breakdown > 0:
            parts.update(reset_breakdown(env_id, args.reset_breakdown))
        for name, v in parts.items():
            key = f"{name} ({env_id})"
            figures[key] = v
            print(
                f"{key}: {v:.2f}"
                if name.startswith("reset")
                else f"{key}: {v:.1f}"
                if isinstance(v, float)
                else f"{key}: {v}",
                flush=True,
            )
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
