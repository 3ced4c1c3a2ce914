"""Bit-identity check of a refactor: record trajectories on one commit, compare them on another.

Run from the repository root::

    python benchmarks/equivalence.py record /tmp/before.pkl     # on the old commit
    python benchmarks/equivalence.py compare /tmp/before.pkl    # on the new one

Scope (all through public API only, so the same script runs on both commits):

- both envs (``CraneLift-v0``, ``CraneRecover-v0``): seeded episodes under uniform random
  actions and under scripted operators (the lift operator, the limiter, the tilt responses),
  every step's observation, reward, terminated, truncated and every numeric ``info`` entry
  (the scenario flattened), plus the simulator's state after each step;
- the bare simulator on the benchmarks' scenarios (``benchmarks/bench_sim.py``): settled,
  tip-over, swing (ideal drive), the full model's lift schedule and tip-over, sampled every
  0.25 s: state and the public properties;
- the paper's case studies 1-4 (every variant): every recorded time history and the outcomes.

``compare`` prints one line per trajectory and exits 1 on the first field that differs
(``np.array_equal`` with NaNs equal).
"""

from __future__ import annotations

import math
import os
import pickle
import sys
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

ENV_STEPS = 120  # control steps per episode (12 s)


def _flat(v, prefix: str, out: dict) -> None:
    """Numeric leaves of a (nested) info value into ``out`` (strings kept as they are)."""
    if hasattr(v, "to_dict"):
        v = v.to_dict()
    if isinstance(v, dict):
        for k in sorted(v):
            _flat(v[k], f"{prefix}.{k}", out)
    elif isinstance(v, str) or v is None:
        out[prefix] = v
    else:
        out[prefix] = np.asarray(v, dtype=float)


def _sim_state(sim) -> dict:
    st = {
        "x": np.asarray(sim.get_state(), dtype=float)[:134].copy(),
        "t": sim.t,
        "joints": sim.joints,
        "rates": sim.joint_rates,
        "R": sim.base_rotation,
        "rpy": sim.base_rpy,
        "forces": sim.support_forces,
        "friction": sim.friction_forces,
        "rope_tension": sim.rope_tension,
        "hook": sim.hook_position,
        "tip": sim.boom_tip,
        "sway": sim.sway,
        "q": sim.q,
        "com": sim.center_of_mass,
        "contact_points": sim.contact_points,
        "pressures": sim.chamber_pressures,
        "spool": sim.spool,
        "energy": sim.energy(),
    }
    s = sim.stability()
    st["margin"] = s.margin
    st["force_angle"] = s.force_angle
    st["polygon"] = np.asarray(s.polygon, dtype=float)
    return {k: np.asarray(v, dtype=float) for k, v in st.items()}


def _policies(env_id: str):
    if env_id.startswith("CraneLift"):
        return ["random", "lift", "lift-limited"]
    return ["random", "no-action", "stop", "drop-load", "raise-boom", "retract-raise"]


def _make_policy(name: str, env):
    from agents.scripted import SCRIPTED, LiftOperator, LoadMomentLimiter

    if name == "random":
        return None
    if name == "lift-limited":
        return LoadMomentLimiter(LiftOperator(env), env)
    return SCRIPTED[name](env)


def record_envs() -> dict:
    import gymnasium as gym

    import crane_env  # noqa: F401

    out = {}
    for env_id in ("CraneLift-v0", "CraneRecover-v0"):
        for pol_name in _policies(env_id):
            seeds = range(4) if pol_name == "random" else range(2)
            for seed in seeds:
                env = gym.make(env_id)
                pol = _make_policy(pol_name, env)
                rng = np.random.default_rng(1000 + seed)
                obs, info = env.reset(seed=seed)
                steps = []
                rec = {"obs": obs.copy()}
                _flat(info, "info", rec)
                steps.append(rec)
                start = True
                for _ in range(ENV_STEPS):
                    if pol is None:
                        a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
                        if a.shape[0] == 5:
                            a[4] = -1.0 if rng.random() < 0.97 else 1.0
                    else:
                        a, _ = pol.predict(obs, episode_start=np.array([start]))
                        start = False
                    obs, r, term, trunc, info = env.step(a)
                    rec = {"obs": obs.copy(), "reward": r, "terminated": term, "truncated": trunc, "action": a}
                    _flat(info, "info", rec)
                    for k, v in _sim_state(env.unwrapped.sim).items():
                        rec["sim." + k] = v
                    steps.append(rec)
                    if term or trunc:
                        break
                env.close()
                out[f"env/{env_id}/{pol_name}/{seed}"] = steps
                print(f"recorded env/{env_id}/{pol_name}/{seed}: {len(steps)} steps", flush=True)
    return out


def record_sim() -> dict:
    from crane_env.physics import Ground, Simulator

    def grounds(fail_at):
        g = [Ground()] * 8
        if fail_at is not None:
            g[0] = Ground.failing(fail_at)
        return g

    pose = dict(swing=math.radians(-135.0), telescope=15.5, rope=3.0, payload=5000.0)
    pose["elevation"] = math.acos((12.0 - 1.51) / 15.5)
    swing_pose = dict(swing=math.pi, telescope=12.0, rope=3.0, payload=1000.0)
    swing_pose["elevation"] = math.acos((8.0 - 1.51) / 12.0)
    lift_pose = dict(swing=math.pi, elevation=math.radians(50.0), telescope=10.5, rope=6.0, payload=3000.0)
    lift_schedule = [((0, 0, 0, 8), 4.0), ((6, 0, 0, 0), 5.0), ((0, 4, 0, 0), 2.0), ((0, 0, 0, -6), 4.0)]

    out = {}
    runs = {
        "settled": (lambda s: s.reset(**pose, grounds=grounds(None)), [(None, 5.0)]),
        "tipover": (lambda s: s.reset(**pose, grounds=grounds(0.5)), [(None, 6.0)]),
        "swing": (
            lambda s: (
                s.reset(**swing_pose, grounds=grounds(None)),
                s.command_ideal(rates=(math.radians(27.0), 0.0, 0.0, 0.0)),
            ),
            [(None, 6.0)],
        ),
        "full_lift": (lambda s: s.reset(**lift_pose, grounds=grounds(None), drive="hydraulic"), lift_schedule),
        "full_tipover": (lambda s: s.reset(**pose, grounds=grounds(0.5), drive="hydraulic"), [((0, 0, 0, 0), 6.0)]),
        "mech_dt5ms": (lambda s: s.reset(**pose, grounds=grounds(0.5)), [(None, 3.0)]),
    }
    for name, (setup, schedule) in runs.items():
        sim = Simulator(dt=0.005) if name == "mech_dt5ms" else Simulator()
        setup(sim)
        steps = [_sim_state(sim)]
        for u, dur in schedule:
            if u is not None:
                sim.command_valves(u)
            for _ in range(int(round(dur / 0.25))):
                sim.advance(0.25)
                steps.append(_sim_state(sim))
        out[f"sim/{name}"] = steps
        print(f"recorded sim/{name}: {len(steps)} samples", flush=True)
    # statics: payload limits over a few poses
    sim = Simulator()
    lims = []
    for sw in (0.0, 0.7, 2.0, -2.5):
        for el in (0.4, 0.9, 1.2):
            for mode in ("outriggers", "wheels"):
                lims.append(sim.static_payload_limit(sw, el, 12.0, 4.0, mode=mode))
    out["sim/static_payload_limit"] = [{"limits": np.asarray(lims)}]
    return out


def record_cases() -> dict:
    from crane_env.cases import outcomes, run_all

    out = {}
    for n in (1, 2, 3, 4):
        runs = run_all(n)
        for v, r in runs.items():
            rec = {}
            for k, val in vars(r).items():
                if k == "events":
                    _flat(val, "events", rec)
                elif isinstance(val, str):
                    rec[k] = val
                else:
                    rec[k] = np.asarray(val, dtype=float)
            out[f"case/{n}/{v}"] = [rec]
        o = {}
        _flat(outcomes(n, runs), "outcomes", o)
        out[f"case/{n}/outcomes"] = [o]
        print(f"recorded case {n}", flush=True)
    return out


def _equal(a, b) -> bool:
    if isinstance(a, str) or a is None or isinstance(b, str) or b is None:
        return a == b
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and np.array_equal(a, b, equal_nan=True)


def _maxdiff(a, b) -> float:
    try:
        d = np.abs(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))
        d = d[np.isfinite(d)]
        return float(d.max()) if d.size else float("nan")
    except (TypeError, ValueError):
        return float("nan")


def compare(before: dict, after: dict, ignore: tuple[str, ...] = ()) -> int:
    """Every trajectory of ``before`` against ``after``: one line each, and for one that differs
    the fields that differ (in how many records, from which record on, the largest difference).
    Fields named in ``ignore`` are skipped."""
    bad = 0
    for name, steps in before.items():
        got = after.get(name)
        if got is None:
            print(f"MISSING {name}")
            bad += 1
            continue
        if len(got) != len(steps):
            print(f"DIFFER {name}: {len(steps)} records before, {len(got)} after")
            bad += 1
            continue
        diffs: dict[str, list] = {}
        for i, (s0, s1) in enumerate(zip(steps, got, strict=True)):
            for k, v in s0.items():
                if k in ignore:
                    continue
                if k not in s1:
                    diffs.setdefault(k, [i, 0, float("nan")])[1] += 1
                elif not _equal(v, s1[k]):
                    d = diffs.setdefault(k, [i, 0, 0.0])
                    d[1] += 1
                    d[2] = max(d[2], _maxdiff(v, s1[k]))
        if diffs:
            print(f"DIFFER {name} ({len(steps)} records):")
            for k, (first, n, mx) in diffs.items():
                print(f"    {k}: {n} records from record {first}, max |diff| {mx:.3g}")
            bad += 1
        else:
            print(f"same   {name} ({len(steps)} records)")
    print(f"{len(before) - bad} same, {bad} differ")
    return 1 if bad else 0


def record(parts=("sim", "envs", "cases")) -> dict:
    data = {}
    if "sim" in parts:
        data.update(record_sim())
    if "envs" in parts:
        data.update(record_envs())
    if "cases" in parts:
        data.update(record_cases())
    return data


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mode", choices=("record", "compare"))
    ap.add_argument("path")
    ap.add_argument("--parts", default="sim,envs,cases", help="comma-separated subset of sim, envs, cases")
    ap.add_argument("--ignore", default="", help="comma-separated fields to skip (e.g. a removed info key)")
    args = ap.parse_args(argv)
    parts = tuple(p.strip() for p in args.parts.split(",") if p.strip())
    keep = {"sim": "sim", "envs": "env", "cases": "case"}
    if not parts or any(p not in keep for p in parts):
        ap.error(f"--parts must be a comma-separated subset of sim, envs, cases, got {args.parts!r}")
    if args.mode == "record":
        data = record(parts)
        try:
            Path(args.path).write_bytes(pickle.dumps(data))
        except OSError as e:
            ap.error(f"{args.path}: {e.strerror or e}")
        print(f"wrote {len(data)} trajectories to {args.path}")
        return 0
    try:
        before = pickle.loads(Path(args.path).read_bytes())
    except (OSError, pickle.UnpicklingError, EOFError) as e:
        ap.error(f"{args.path}: not a recording of this script ({e})")
    before = {k: v for k, v in before.items() if k.split("/")[0] in {keep[p] for p in parts}}
    if not before:  # a check that compares nothing must not pass
        ap.error(f"{args.path} holds no trajectory of --parts {','.join(parts)}")
    return compare(before, record(parts), tuple(f for f in args.ignore.split(",") if f))


if __name__ == "__main__":
    sys.exit(main())
