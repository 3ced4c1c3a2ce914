"""How each guard response does on the Lift model-selection scenarios, at a given trigger.

Not a speed benchmark: the measurement behind ``agents.scripted.RESPONSES`` and
``SET_DOWN_TILT_DEG`` (issue 14). ``lift-sequenced``'s episodes on the model-selection scenarios
(seeds 10000-11999, the env's own ranges: the records ``python -m agents.gate`` caches under
``out/gate/``, collected here if absent) give, per scenario, the step a trigger first fires; the
episode is then re-run with every valve closed and the response's levers set from that step on
(exactly what the latched guard or gate does: its decisions up to the first trigger are a function
of the base trajectory). Triggers:

- ``guard:DEG``: the tilt guard (the base tilt past DEG);
- ``gate:FOLDER:THR``: a learned abort gate (``agents.gate``) at threshold THR;
- ``both:FOLDER:THR:DEG``: whichever fires first;
- ``labels:DELAY``: privileged, DELAY s after the first positive step of the gate's labels
  (:func:`agents.gate.labels`: where a ground failure shows, or an overturn's last
  ``ALARM_WINDOW_S`` without one) in the scenarios ``lift-sequenced`` overturns, never in the
  others: a perfect classifier of those labels, the ceiling of a gate trained on them.

Responses: names of ``agents.scripted.RESPONSES`` (``set-down-slew`` swings toward the failing
outrigger first, for S seconds as ``set-down-slew:S``) or JSON lever maps
(``'{"1": -1, "3": -1}'``), items separated by ``;`` (``'set-down;{"1": -1, "3": -1}'``), names
also by ``,``. It prints, per response, the overturns, successes and the task's score (50 a
success, 100 an overturn) over the scenarios; an untriggered scenario keeps its base outcome.
With several responses a last line gives the best of them per scenario (privileged: the choice
knows the outcomes). About 40 s per response and 100 triggered scenarios on two workers.

``--search ITERS`` (privileged, the ceiling of any response after the trigger): in every triggered
scenario that each response overturns, the cross-entropy method searches open-loop valve
schedules from the trigger step on (:func:`search`: piecewise-constant levers on the segments
ending ``SEARCH_SEGMENTS_S`` after the trigger, the last to the episode's end; the first response's
levers the start), ``lift-sequenced``'s actions unchanged before it: no foresight of the failure,
as a response behind the same trigger has. Each save is replayed from the scenario's start
(:func:`scheduled_episode`) and counted only where it replays.

Run from the repository root::

    python benchmarks/check_lift_responses.py --trigger guard:3 --responses winch-out,set-down
    python benchmarks/check_lift_responses.py --trigger gate:agents/pretrained/CraneLift-v1:0.999
    python benchmarks/check_lift_responses.py --trigger labels:0.5 --responses set-down
    python benchmarks/check_lift_responses.py --trigger labels:0 --responses set-down --search 8
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run from anywhere without the package installed
    sys.path.insert(0, str(ROOT))

NEVER = 1 << 40
#: s after the trigger where :func:`search`'s segments end (the last segment runs to the episode's end)
SEARCH_SEGMENTS_S = (0.5, 1.5, 3.0, 6.0)


def _lift_env_at(env_id: str, seed: int, k0: int):
    """The env (wrapped as ``gym.make`` gives it) after ``k0`` steps of ``lift-sequenced`` on
    scenario ``seed``: the state a trigger at step ``k0`` acts from."""
    import warnings

    from agents.oracle import _env
    from agents.policies import make_policy

    env = _env(env_id, {})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pol = make_policy("lift-sequenced", env.unwrapped)
    obs, _ = env.reset(seed=seed)
    pol.reset()
    for _ in range(k0):
        a = np.asarray(pol.predict(obs, deterministic=True)[0], dtype=np.float32).reshape(env.action_space.shape)
        obs, _r, term, trunc, _ = env.step(a)
        if term or trunc:
            raise ValueError(f"scenario {seed}: the episode ends before step {k0}")
    return env


def _segment(k: int, dt: float) -> int:
    return sum(k >= round(t / dt) for t in SEARCH_SEGMENTS_S)


def _run_schedule(env, levels: np.ndarray) -> tuple[bool, bool, float]:
    """Step ``env`` to the episode's end with the schedule ``levels`` (segment, valve) from its
    current state: (overturned, success, the largest tilt in deg)."""
    dt = env.unwrapped.dt
    k, worst = 0, 0.0
    while True:
        _, _, term, trunc, info = env.step(levels[_segment(k, dt)].astype(np.float32))
        worst = max(worst, float(info["tilt_deg"]))
        k += 1
        if term or trunc:
            return bool(info["overturned"]), bool(info.get("is_success", False)), worst


def scheduled_episode(env_id: str, seed: int, k0: int, levels) -> tuple[bool, bool]:
    """(overturned, success) of scenario ``seed`` replayed from its start: ``lift-sequenced`` up
    to step ``k0``, then the schedule ``levels`` ((len(SEARCH_SEGMENTS_S) + 1, 4), levers in [-1, 1])."""
    o, s, _ = _run_schedule(_lift_env_at(env_id, seed, k0), np.asarray(levels, dtype=np.float64))
    return o, s


def search(env_id: str, seed: int, k0: int, start: dict, iters: int = 8, pop: int = 24, elite: int = 6) -> dict:
    """The cross-entropy method over open-loop schedules from step ``k0`` of scenario ``seed``
    (privileged: per scenario, outcomes known), started from the response ``start`` ({valve:
    lever}, the others closed) held throughout; each candidate is a rollout from a copy of the
    env at ``k0``. Ranked upright first, then at the target, then by the smaller largest tilt;
    it stops at the first upright schedule. The sampler is seeded from ``seed``. Returns the
    best schedule's outcome, its ``levels`` and the rollouts used."""
    import copy

    env0 = _lift_env_at(env_id, seed, k0)
    n_seg = len(SEARCH_SEGMENTS_S) + 1
    mu = np.zeros((n_seg, 4))
    for j, v in start.items():
        mu[:, j] = v

    def rank(levels):
        o, s, worst = _run_schedule(copy.deepcopy(env0), levels)
        return (not o, s, -worst), o, s

    key, o, s = rank(mu)
    best = (key, mu, o, s)
    rollouts = 1
    rng = np.random.default_rng(seed)
    sigma = np.full_like(mu, 0.8)
    for _ in range(iters):
        if best[0][0]:
            break
        cands = np.clip(mu + sigma * rng.standard_normal((pop,) + mu.shape), -1.0, 1.0)
        keys = []
        for c in cands:
            key, o, s = rank(c)
            rollouts += 1
            keys.append(key)
            if key > best[0]:
                best = (key, c, o, s)
            if key[0]:
                break
        if best[0][0]:
            break
        top = sorted(range(pop), key=lambda i: keys[i])[-elite:]
        mu = cands[top].mean(axis=0)
        sigma = cands[top].std(axis=0) + 0.05
    return {
        "seed": int(seed),
        "k0": int(k0),
        "overturned": bool(best[2]),
        "success": bool(best[3]),
        "max_tilt_deg": -best[0][2],
        "levels": best[1].tolist(),
        "rollouts": rollouts,
    }


def _searched(env_id, seed, trig, start, iters):
    r = search(env_id, seed, trig[seed], start, iters)
    if not r["overturned"]:
        r["replays"] = scheduled_episode(env_id, seed, trig[seed], r["levels"]) == (False, r["success"])
    return r


def slew_seconds(name: str) -> float:
    """The swing seconds of a response name: ``SLEW_RESPONSES``' own, or S of ``NAME:S``; 0 for the
    others. A bad S raises ValueError."""
    from agents.scripted import SLEW_RESPONSES

    base, colon, sec = name.partition(":")
    if base not in SLEW_RESPONSES:
        return 0.0
    if not colon:
        return SLEW_RESPONSES[base]
    try:
        value = float(sec)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"--responses: {name!r} needs a swing time in seconds >= 0 after the ':'")
    return value


def _aborted(env_id, seed, trig, responses):
    from agents.gate import episode

    out = []
    for name, levers in responses.items():
        slew = slew_seconds(name)
        r = episode(env_id, seed, {}, "lift-sequenced", abort_step=trig[seed], levers=levers, slew_s=slew)
        out.append((seed, name, bool(r["overturned"]), bool(r["success"])))
    return out


def parse_responses(spec: str) -> dict[str, dict[int, float]]:
    """``--responses``: items separated by ';', each a JSON lever map (``{"1": -1, "3": -1}``,
    valve index to lever in [-1, 1]) or ','-separated names of ``agents.scripted.RESPONSES``
    (``set-down-slew`` swings first for :data:`agents.scripted.SLEW_S`, ``set-down-slew:S`` for S
    seconds); name -> levers."""
    from agents.scripted import RESPONSES, SLEW_RESPONSES

    out: dict[str, dict[int, float]] = {}
    for item in (x.strip() for x in spec.split(";")):
        if not item:
            continue
        if item.startswith("{"):
            try:
                levers = {int(k): float(v) for k, v in json.loads(item).items()}
            except (json.JSONDecodeError, AttributeError, TypeError, ValueError) as e:
                raise ValueError(f"--responses: {item!r} is not a JSON map of valve index to lever ({e})") from None
            bad = {k: v for k, v in levers.items() if k not in range(4) or not -1.0 <= v <= 1.0}
            if bad or not levers:
                raise ValueError(f"--responses: {item!r} needs valves 0-3 with levers in [-1, 1]")
            out[item] = levers
            continue
        for name in (n.strip() for n in item.split(",") if n.strip()):
            base, colon, _ = name.partition(":")
            if colon and base in SLEW_RESPONSES:  # NAME:S, the swing for S seconds
                slew_seconds(name)  # checks S
                out[name] = dict(RESPONSES[base])
                continue
            if name not in RESPONSES:
                raise ValueError(
                    f"--responses: unknown response {name!r} (names: {', '.join(RESPONSES)}; or JSON maps)"
                )
            out[name] = dict(RESPONSES[name])
    if not out:
        raise ValueError("--responses: no response given")
    return out


def check_trigger(spec: str) -> None:
    """ValueError unless ``spec`` is a ``--trigger`` of a known kind with numbers where its kind
    has them (checked before any episode is collected)."""
    kind, *rest = spec.split(":")
    shapes = {"guard": 1, "labels": 1, "gate": 2, "both": 3}
    try:
        if kind not in shapes or len(rest) != shapes[kind]:
            raise ValueError
        numbers = rest if kind in ("guard", "labels") else rest[1:]
        if not all(math.isfinite(float(x)) for x in numbers):
            raise ValueError
    except ValueError:
        raise ValueError(
            f"--trigger must be guard:DEG, gate:FOLDER:THR, both:FOLDER:THR:DEG or labels:DELAY, got {spec!r}"
        ) from None
    if kind in ("gate", "both") and not os.path.isdir(rest[0]):
        raise ValueError(f"--trigger: no gate folder {rest[0]!r}")


def triggers(spec: str, recs: list[dict], env) -> list[int]:
    """The first trigger step per record (NEVER: none) for a ``--trigger`` spec."""
    from agents.gate import first_triggers, load_gate
    from agents.scripted import ObservationReader, support_force_indices

    kind, *rest = spec.split(":")
    ks = [NEVER] * len(recs)
    if kind == "labels":
        from agents.gate import labels

        forces = support_force_indices(env.observation_structure)
        delay = float(rest[0])
        for i, r in enumerate(recs):
            y, _ = labels(r, forces)
            if r["overturned"] and y.any():
                k0 = int(np.argmax(y > 0))
                ks[i] = min(int(np.searchsorted(r["time"], r["time"][k0] + delay - 1e-9)), len(r["time"]) - 2)
        return ks
    if kind in ("gate", "both"):
        folder, thr = rest[0], float(rest[1])
        gate = load_gate(folder, env)
        forces = support_force_indices(env.observation_structure)
        ks = [k if k >= 0 else NEVER for k in first_triggers(gate.net, recs, forces, thr)]
    if kind in ("guard", "both"):
        deg = float(rest[-1])
        reader = ObservationReader(env)
        for i, r in enumerate(recs):
            hit = np.nonzero(reader.tilt(r["obs"][:-1].astype(np.float64)) > np.radians(deg))[0]
            if len(hit):
                ks[i] = min(ks[i], int(hit[0]))
    if kind not in ("gate", "guard", "both"):
        raise ValueError(
            f"--trigger must be guard:DEG, gate:FOLDER:THR, both:FOLDER:THR:DEG or labels:DELAY, got {spec!r}"
        )
    return ks


def main(argv=None) -> int:
    import gymnasium as gym

    import crane_env  # noqa: F401
    from agents.gate import _cached_collect
    from agents.oracle import solve_seeds
    from agents.scripted import RESPONSES

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--trigger", default="guard:3", help="guard:DEG, gate:FOLDER:THR, both:..., labels:DELAY")
    p.add_argument(
        "--responses",
        default=",".join(RESPONSES),
        help="';'-separated items: JSON lever maps or ','-separated RESPONSES names",
    )
    p.add_argument("--episodes", type=int, default=2000)
    p.add_argument("--seed0", type=int, default=10_000)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--cache", default=os.path.join("out", "gate"))
    p.add_argument(
        "--search",
        type=int,
        default=0,
        metavar="ITERS",
        help="CEM iterations of the search from the trigger where every response overturns (0: none)",
    )
    args = p.parse_args(argv)
    env_id = "CraneLift-v1"
    env = gym.make(env_id).unwrapped
    try:
        responses = parse_responses(args.responses)
        check_trigger(args.trigger)
    except ValueError as e:
        p.error(str(e))
    if args.episodes < 1 or args.workers < 1 or args.seed0 < 0 or args.search < 0:
        p.error("--episodes and --workers must be >= 1, --seed0 and --search >= 0")
    seeds = list(range(args.seed0, args.seed0 + args.episodes))
    path = os.path.join(args.cache, env_id, f"select_{args.seed0}_{args.episodes}.npz")
    recs = _cached_collect(path, env_id, seeds, {}, "lift-sequenced", args.workers)
    ks = triggers(args.trigger, recs, env)
    trig = {r["seed"]: k for r, k in zip(recs, ks, strict=True) if k < NEVER}
    rest = [r for r, k in zip(recs, ks, strict=True) if k >= NEVER]
    o0, s0 = sum(r["overturned"] for r in rest), sum(r["success"] for r in rest)
    n = len(recs)
    base_o, base_s = sum(r["overturned"] for r in recs), sum(r["success"] for r in recs)
    print(f"{env_id}, seeds {seeds[0]}-{seeds[-1]}: lift-sequenced {base_o} overturns, {base_s} successes")
    print(f"trigger {args.trigger}: fires in {len(trig)}; the others: {o0} overturns, {s0} successes")
    res: list = []
    t0 = time.perf_counter()
    solve_seeds(_aborted, env_id, sorted(trig), (trig, responses), args.workers, res.extend)
    print(f"({time.perf_counter() - t0:.0f} s)  response: overturns, successes of {n}, score")
    for name in responses:
        o = o0 + sum(x[2] for x in res if x[1] == name)
        s = s0 + sum(x[3] for x in res if x[1] == name)
        print(f"  {name}: {o} ({100 * o / n:.2f} %), {s} ({100 * s / n:.2f} %), {50 * s - 100 * o}")
    if len(responses) > 1:  # privileged: the best response per scenario (upright first, then at the target)
        best = {}
        for seed, _name, o, s in res:
            best[seed] = max(best.get(seed, (-1, -1)), (int(not o), int(s)))
        o = o0 + sum(1 - b[0] for b in best.values())
        s = s0 + sum(b[1] for b in best.values() if b[0])
        line = f"{o} ({100 * o / n:.2f} %), {s} ({100 * s / n:.2f} %), {50 * s - 100 * o}"
        print(f"  the best of these per scenario: {line}")
    for name in responses:
        print(f"  {name} overturns on the triggered seeds: {sorted(x[0] for x in res if x[1] == name and x[2])}")
    if args.search > 0:
        lost = sorted({x[0] for x in res if x[2]} - {x[0] for x in res if not x[2]})
        found: list = []
        t0 = time.perf_counter()
        start = next(iter(responses.values()))
        solve_seeds(_searched, env_id, lost, (trig, start, args.search), args.workers, found.append)
        saved = sorted(r["seed"] for r in found if not r["overturned"] and r["replays"])
        o = o0 + len(lost) - len(saved)  # the triggered scenarios every response loses, less the saves
        print(
            f"search from the trigger ({args.search} CEM iterations, open-loop per scenario: privileged; "
            f"{time.perf_counter() - t0:.0f} s, {sum(r['rollouts'] for r in found)} rollouts): saves {len(saved)} "
            f"of the {len(lost)} every response overturns, {o} overturns ({100 * o / n:.2f} %) left"
        )
        print(f"  saved, replayed from the start: {saved}")
        bad = sorted(r["seed"] for r in found if not r["overturned"] and not r["replays"])
        if bad:
            print(f"  found but not replayed (not counted): {bad}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
