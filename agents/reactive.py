"""Reactive responses to a ground failure: the best an operator can do who does not know it is coming.

The oracle (:mod:`agents.oracle`) bounds every policy from above with privileged knowledge of
the scenario; on Lift its save after a ground failure is often not to lift at all, a choice made
before the failure. An operator without that knowledge can only react. For one scenario this
module runs a base operator (``lift-sequenced`` by default) and, where it overturns, the base
operator until a trigger observed after the failure, then a response from all valves closed
(:data:`RESPONSES`: stop, boom up, telescope in and boom up, the load lowered, the load lowered
with telescope in and boom up, at two lever levels where they have one), and keeps the best:

- triggers: the base tilt past 1, 2, 3 or 5 deg (:data:`TILTS_DEG`), armed from the failure
  time on (so a response never starts before the ground fails), or the failure time itself and
  0.5 s after it (:data:`FAIL_OFFSETS_S`: a bound on the fastest reaction);
- outcomes rank at the target (Lift), upright, overturned, a simulator failure; within a class
  a tilt trigger (which the observation shows) before a timed one, then the env's return.

Where the base operator does not overturn it is kept as it is. The records have the oracle's
layout (``seed``, ``saved``, ``saved_with_load``, ``success``, ``class``, ``best``, ``actions``,
``base_class``, ``rollouts``, ``wall_s``) in a folder with a ``key.json``, so
:mod:`agents.demonstrations` turns them into (observation, action) pairs, and with ``train.py
--residual`` into pairs of the residual's correction (:meth:`Demonstrations.for_residual`):

    python -m agents.reactive --env CraneLift-v1 --episodes 400 --seed0 50000 \\
        --env-kwargs '{"ranges": {"failure_probability": 0.5}}' --out out/reactive
    python -m agents.demonstrations out/reactive/CraneLift-v1 --out out/reactive/lift.npz

``benchmarks/check_lift_failures.py`` runs the same search, and a cross-entropy search over the
valves after the failure, on the test sets' failure overturns.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from typing import Any

import numpy as np

from agents.oracle import (
    CLASS_NAMES,
    OVERTURNED,
    SAVED_KEPT,
    SAVED_RELEASED,
    FamilyResponse,
    _env,
    _write_json,
    code_hash,
    rollout,
    solve_seeds,
)

#: tilt triggers, deg (armed from the failure time on)
TILTS_DEG = (1.0, 2.0, 3.0, 5.0)
#: timed triggers after the failure time, s
FAIL_OFFSETS_S = (0.0, 0.5)
#: (name, {valve: level}); valves: 0 slew, 1 boom (+ up), 2 telescope (+ out), 3 winch (+ rope in)
RESPONSES: tuple[tuple[str, dict[int, float]], ...] = (
    ("stop", {}),
    ("raise0.5", {1: 0.5}),
    ("raise1", {1: 1.0}),
    ("retract-raise0.5", {1: 0.5, 2: -0.5}),
    ("retract-raise1", {1: 1.0, 2: -1.0}),
    ("lower0.5", {3: -0.5}),
    ("lower1", {3: -1.0}),
    ("lower+retract-raise1", {1: 1.0, 2: -1.0, 3: -1.0}),
)


class ReactiveResponse(FamilyResponse):
    """:class:`agents.oracle.FamilyResponse` without the release, its tilt trigger armed only
    from ``armed_time`` (s, the env's clock) on: before it the base operator acts whatever the
    tilt."""

    def __init__(
        self, env: Any, threshold_deg=None, trigger_time=None, levers=None, base=None, name="", armed_time=0.0
    ):
        super().__init__(env, threshold_deg, trigger_time, levers, False, base=base, name=name, armed_time=armed_time)


def candidates(env: Any, sc: Any, base: str) -> list[tuple[str, bool, Any]]:
    """(name, observable trigger, operator) of the reactive family on the scenario."""
    from agents.policies import make_policy

    u = getattr(env, "unwrapped", env)
    out = []
    for rname, levers in RESPONSES:
        for t in TILTS_DEG:
            name = f"{base}>{rname}@tilt{t:g}"
            op = ReactiveResponse(u, t, None, levers, make_policy(base, u), name, armed_time=sc.failure_time)
            out.append((name, True, op))
    for rname, levers in RESPONSES:
        for d in FAIL_OFFSETS_S:
            name = f"{base}>{rname}@fail+{d:g}s"
            op = ReactiveResponse(u, None, sc.failure_time + d, levers, make_policy(base, u), name)
            out.append((name, False, op))
    return out


def solve(env_id: str, seed: int, env_kwargs: dict | None = None, base: str = "lift-sequenced") -> dict:
    """The reactive record of one scenario (see the module docstring)."""
    import warnings

    from agents.policies import make_policy

    t_start = time.perf_counter()
    env = _env(env_id, env_kwargs)
    u = env.unwrapped
    lift = bool(u.task.has_success)
    top = SAVED_KEPT
    _, info = env.reset(seed=seed)
    sc = info["scenario"]
    o_base, a_base = rollout(env, sc, make_policy(base, u))
    rollouts = 1
    best = ((o_base.klass(lift), 1, o_base.ret), base, o_base, a_base)
    failed = bool(sc.failure_support >= 0 and math.isfinite(sc.failure_time))
    if failed and o_base.klass(lift) <= OVERTURNED:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            members = candidates(u, sc, base)
        for name, observable, op in members:
            o, a = rollout(env, sc, op)
            rollouts += 1
            cand = ((o.klass(lift), int(observable), o.ret), name, o, a)
            if cand[0] > best[0]:
                best = cand
            if best[0][:2] == (top, 1):
                break
    o_best, a_best = best[2], best[3]
    o_chk, a_chk = rollout(env, sc, actions=a_best)
    rollouts += 1
    klass = best[0][0]
    return {
        "env": env_id,
        "seed": int(seed),
        "base": base,
        "base_class": CLASS_NAMES[o_base.klass(lift)],
        "saved": klass >= SAVED_RELEASED,
        "saved_with_load": klass >= SAVED_RELEASED if lift else klass >= SAVED_KEPT,
        "success": bool(lift and klass >= SAVED_KEPT),
        "class": CLASS_NAMES[klass],
        "best": best[1],
        "observable": bool(best[0][1]),
        "outcome": o_best.__dict__,
        "ground_failed": failed,
        "rollouts": rollouts,
        "wall_s": time.perf_counter() - t_start,
        "replay_exact": bool(o_chk == o_best and np.array_equal(a_chk, a_best)),
        "actions": a_best.tolist(),
    }


def cache_key(env_id: str, env_kwargs: dict | None, base: str) -> dict:
    return {
        "env": env_id,
        "env_kwargs": env_kwargs or {},
        "reactive": {"base": base, "tilts_deg": TILTS_DEG, "fail_offsets_s": FAIL_OFFSETS_S},
        "code": code_hash(),
    }


def run_reactive(
    env_id: str,
    seeds: list[int],
    env_kwargs: dict | None = None,
    base: str = "lift-sequenced",
    workers: int = 1,
    folder: str | None = None,
    progress: bool = False,
) -> list[dict]:
    """Records of every seed, in seed order, solved in ``workers`` processes; with ``folder``
    each is written there as ``seed_<s>.json`` beside the ``key.json`` (and read from there
    when it already holds it under the same key)."""
    records: dict[int, dict] = {}
    if folder is not None:
        os.makedirs(folder, exist_ok=True)
        key = cache_key(env_id, env_kwargs, base)
        kp = os.path.join(folder, "key.json")
        if os.path.isfile(kp):
            with open(kp) as f:
                if json.load(f) != json.loads(json.dumps(key)):
                    raise ValueError(f"{folder} holds records of another key (env, kwargs, base, code): use another")
        _write_json(kp, key)
        for s in seeds:
            p = os.path.join(folder, f"seed_{s}.json")
            if os.path.isfile(p):
                with open(p) as f:
                    records[s] = json.load(f)

    def done(rec):
        records[rec["seed"]] = rec
        if folder is not None:
            _write_json(os.path.join(folder, f"seed_{rec['seed']}.json"), rec)
        if progress and rec["base_class"] == CLASS_NAMES[OVERTURNED]:
            print(f"  seed {rec['seed']}: {rec['class']} ({rec['best']}), {rec['rollouts']} rollouts", flush=True)

    solve_seeds(solve, env_id, [s for s in seeds if s not in records], (env_kwargs, base), workers, done)
    return [records[s] for s in seeds]


def main(argv: list[str] | None = None) -> int:

    from agents.policies import POLICY_NAMES, make_policy
    from agents.train_cli import json_env_kwargs
    from agents.training import _check_writable, check_env_id, cpu_count

    p = argparse.ArgumentParser(description="Reactive responses to ground failures (records for demonstrations).")
    p.add_argument("--env", default="CraneLift-v1", help="env id")
    p.add_argument("--episodes", type=int, default=400, help="scenarios")
    p.add_argument("--seed0", type=int, default=50_000, help="first scenario seed (demonstrations: 50000 up)")
    p.add_argument("--base", default="lift-sequenced", help="the base operator (a make_policy name)")
    p.add_argument("--workers", type=int, default=min(2, cpu_count()), help="worker processes")
    p.add_argument("--env-kwargs", default=None, help="env kwargs as JSON")
    p.add_argument("--out", default=os.path.join("out", "reactive"), help="records go to <out>/<env>/")
    args = p.parse_args(argv)
    try:
        env_id = check_env_id(args.env)
        if args.episodes < 1 or args.workers < 1:
            raise ValueError("--episodes and --workers must be >= 1")
        if args.seed0 < 0:
            raise ValueError(f"--seed0 must be >= 0, got {args.seed0}")
        env_kwargs, env = json_env_kwargs(args.env_kwargs, env_id)
        try:
            if env.unwrapped.task.name != "lift":
                raise ValueError(f"--env: the responses react during a lift, so a CraneLift id, got {env_id!r}")
            if args.base not in POLICY_NAMES or args.base == "oracle":
                raise ValueError(f"--base must be a scripted operator's name, got {args.base!r}")
            make_policy(args.base, env)  # refuses an operator of the other task
        finally:
            env.close()
        _check_writable(args.out, "--out")
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    seeds = list(range(args.seed0, args.seed0 + args.episodes))
    folder = os.path.join(args.out, env_id)
    print(f"{env_id}: reactive responses on {len(seeds)} scenarios over {args.base} -> {folder}")
    t = time.perf_counter()
    recs = run_reactive(env_id, seeds, env_kwargs, args.base, args.workers, folder, progress=True)
    over = [r for r in recs if r["base_class"] == CLASS_NAMES[OVERTURNED]]
    saved = [r for r in over if r["saved"]]
    print(
        f"{args.base} overturned in {len(over)} of {len(recs)} ({sum(r['ground_failed'] for r in over)} after a "
        f"ground failure); a reactive response kept {len(saved)} upright ({sum(r['observable'] for r in saved)} "
        f"on a tilt trigger), {sum(r['success'] for r in saved)} at the target; replays exact: "
        f"{all(r['replay_exact'] for r in recs)}; {time.perf_counter() - t:.0f} s"
    )
    return 0


__all__ = ["RESPONSES", "ReactiveResponse", "candidates", "run_reactive", "solve"]

if __name__ == "__main__":
    sys.exit(main())
