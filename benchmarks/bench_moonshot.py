"""The moonshot (issue 17, item 5): the full model's hydraulic accuracy and speed side by side, per
route (model option or scheme) and physics step.

Run from the repository root::

    python benchmarks/bench_moonshot.py                              # every route at 1/600, 1/300, 1/240, 1/200 s
    python benchmarks/bench_moonshot.py --routes paper,leak95 --dts 1/600,1/200 --repeats 3
    python benchmarks/bench_moonshot.py --no-speed                   # accuracy only
    python benchmarks/bench_moonshot.py --json out/moonshot.json

Accuracy: the lift-swing-lower-hold manoeuvre of tests/test_hydraulics_accuracy.py at the step dt
against a Radau reference (rtol 1e-9) of the *same* model (a route that changes the model, e.g.
leakage, gets its own reference), the criteria of that test: chamber pressures within 2 % of the
peak pressure, every actuator position (boom X, telescope q9, rope q13, drum L_d, swing arc at
the load radius) within 1 mm. The references are cached on disk under out/moonshot/ (keyed by
the drive's parameters, the reference's tolerances and the source of crane_env/physics, so an
edit of the physics recomputes them; each takes 20-60 s).

Speed: real-time factors of ``benchmarks/bench_sim.py``'s full-model scenarios, ``full, lift``
(15 s valve schedule) and ``full, tip-over`` (6 s), and of RL's workload, ``env`` (``ENV_ID``'s
env steps under uniform random actions, ``--env-steps`` of them from fixed seeds, the resets not
timed, with the integrator's event counts per control step), at each (route, dt), one core, after
compilation. The machine is shared, so every repeat times all configurations one after the
other, the baseline (the paper's model at 1/600 s) among them, and the table gives each
configuration's median real-time factor with its spread over the repeats (min-max) and the
median of its per-repeat ratio to the baseline of the same repeat (with its spread): the ratio
is the figure that carries over to another machine. Both wall-clock and process CPU time are
timed; CPU time (``--clock cpu``, the default) is less disturbed by other processes on the core.

Routes (``ROUTES``; every option is off in the default model):

- ``paper``: the paper's model (no leakage), the default scheme;
- ``leak95``, ``leak90`` (a, a model option): laminar motor leakage (swing and winch motors)
  from a data-sheet volumetric efficiency of 0.95 / 0.90 at full pump flow and 25 MPa
  (``Hydraulics.with_motor_leakage``; half to the case drain, half across the ports);
- ``mr`` (b, a scheme option): multirate, the winch's oil column (drum, rope, winch chambers)
  integrated again in substeps of at most 1/1200 s within the physics step
  (``Hydraulics.winch_substep``, ``hydraulics.winch_substeps``);
- ``theta`` (b', a scheme option): the pressure-velocity coupling's weight of the step's end
  0.8 instead of BDF2's 1 (``Hydraulics.pressure_theta``): less phase error on every oil
  column, less numerical damping;
- ``loc`` (c, a scheme option): events located (``CraneModel.event_scheme = "located"``): a
  contact event's step halved where the event lies down to 1/9600 s and its transient in BDF2
  substeps of up to 1/2400 s, instead of the whole step and a 2/600 s tail in backward-Euler
  substeps of 1/9600 s; a hydraulic event's step halved down to 1/2400 s instead of split whole
  into substeps of 1/2400 s. The manoeuvre has both kinds (its wheels and outriggers lift and
  land, its relief valves open); the ``env`` scenario's random levers rock the crane far more;
- ``mr+theta``, ``mr+theta+leak95``, ``mr+theta+loc``, ``mr600+theta+loc``: the combinations.
"""

from __future__ import annotations

import os

os.environ["NUMBA_NUM_THREADS"] = "1"  # before numba is imported

import argparse  # noqa: E402
import hashlib  # noqa: E402
import json  # noqa: E402
import pickle  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from fractions import Fraction  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
for p in (ROOT, ROOT / "tests", ROOT / "benchmarks"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

CACHE = ROOT / "out" / "moonshot"


def _route(
    eta_v: float | None = None, winch_substep: float = 0.0, pressure_theta: float = 1.0, event_scheme="substeps"
):
    def make() -> dict:
        from crane_env.physics.hydraulic_model import Hydraulics

        hyd = Hydraulics(winch_substep=winch_substep, pressure_theta=pressure_theta)
        hyd = hyd if eta_v is None else hyd.with_motor_leakage(eta_v=eta_v)
        return {"hydraulics": hyd, "event_scheme": event_scheme}

    return make


#: name -> (description, factory of the route's changes to the reference CraneModel)
ROUTES = {
    "paper": ("the paper's model, the default scheme", _route()),
    "leak95": ("(a) motor leakage, eta_v 0.95 (C = 5.0e-12 m^3/(s Pa))", _route(0.95)),
    "leak90": ("(a) motor leakage, eta_v 0.90 (C = 1.0e-11 m^3/(s Pa))", _route(0.90)),
    "mr": ("(b) the winch's oil column in substeps of <= 1/1200 s", _route(None, 1 / 1200)),
    "theta": ("(b') pressure coupling weight theta = 0.8", _route(None, 0.0, 0.8)),
    "mr+theta": ("(b + b') both", _route(None, 1 / 1200, 0.8)),
    "mr600+theta": ("(b + b') both, substeps of <= 1/600 s", _route(None, 1 / 600, 0.8)),
    "mr+theta+leak95": ("(a + b + b') all three", _route(0.95, 1 / 1200, 0.8)),
    "loc": ("(c) events located (CraneModel.event_scheme)", _route(event_scheme="located")),
    "mr+theta+loc": ("(b + b' + c)", _route(None, 1 / 1200, 0.8, "located")),
    "mr600+theta+loc": (
        "(b + b' + c), winch substeps of <= 1/600 s: crane_env.physics.fast_scheme() at 1/300 s",
        _route(None, 1 / 600, 0.8, "located"),
    ),
}
BASELINE = ("paper", Fraction(1, 600))
#: the env of the ``env`` speed scenario (RL's workload: random actions, events included)
ENV_ID = "CraneRecover-v1"
#: the scenarios timed by ``speed``: name -> its label in the table
SCENARIOS = {"lift": "full lift", "tip": "full tip-over", "env": f"{ENV_ID}, random actions"}


# --------------------------------------------------------------------------- accuracy
def _source_hash() -> str:
    h = hashlib.sha1()
    for f in sorted((ROOT / "crane_env" / "physics").glob("*.py")):
        h.update(f.read_bytes())
    h.update((ROOT / "tests" / "oracles" / "reference_solution.py").read_bytes())
    return h.hexdigest()[:16]


def reference_for(hyd, fresh: bool = False) -> dict:
    """The manoeuvre's Radau reference for the drive ``hyd`` (disk cache under out/moonshot)."""
    from dataclasses import replace

    import test_hydraulics_accuracy as A
    from oracles import reference_solution as rs

    # the numerical options (multirate, coupling weight) do not change the model's equations: one
    # reference per physical drive
    physical = replace(hyd, winch_substep=0.0, pressure_theta=1.0)
    key = hashlib.sha1(f"{physical!r}|{rs.RTOL}|{_source_hash()}".encode()).hexdigest()[:20]
    path = CACHE / f"ref-{key}.pkl"
    if path.exists() and not fresh:
        with open(path, "rb") as fh:
            return pickle.load(fh)
    tic = time.perf_counter()
    ref = A.reference_run.__wrapped__(rs.RTOL, 1.0, physical)
    print(f"  (reference computed in {time.perf_counter() - tic:.0f} s)", flush=True)
    CACHE.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as fh:
        pickle.dump(ref, fh)
    return ref


def accuracy(changes: dict, dt: float, fresh: bool = False) -> dict:
    """Errors of the step at dt against the reference of the same drive (the test's criteria);
    ``changes``: the route's (``ROUTES``), its drive and its event scheme."""
    import test_hydraulics_accuracy as A

    ref = reference_for(changes["hydraulics"], fresh)
    step = A.step_run(dt, changes["hydraulics"], changes["event_scheme"])
    e = A.errors(step, A.on_grid(ref, dt))
    names = (*A.POSITIONS, "swing arc")
    worst = max(names, key=lambda n: e[n])
    e["worst position"] = worst
    e["worst position m"] = e[worst]
    e["pass"] = bool(e["pressure"] <= A.PRESSURE_TOL and all(e[n] <= A.POSITION_TOL for n in names))
    e["describe"] = A.describe(e, dt)
    return e


# --------------------------------------------------------------------------- speed
def _timed(fn) -> tuple[float, float]:
    """(process CPU seconds, wall seconds) of fn()."""
    c0, w0 = time.process_time(), time.perf_counter()
    fn()
    return time.process_time() - c0, time.perf_counter() - w0


class _EnvRun:
    """``ENV_ID`` on a route's model: ``n_steps`` env steps of uniform random actions (seeded), the
    episodes reset at their end (seeded, not timed). Each call replays the same steps."""

    def __init__(self, model, n_steps: int, seed: int = 0):
        import gymnasium as gym
        import numpy as np

        import crane_env  # noqa: F401

        self.env = gym.make(ENV_ID, model=model).unwrapped  # no TimeLimit: episodes end at 300 steps here
        rng = np.random.default_rng(seed)
        self.actions = rng.uniform(-1.0, 1.0, (n_steps, *self.env.action_space.shape)).astype(np.float32)
        self.seed = seed
        self.limit = 300
        self.counts = None  # event counts per control step of the last call

    def __call__(self) -> tuple[float, float, float]:
        """(process CPU s, wall s, simulated s) of the env steps alone."""
        env = self.env
        episode, k = self.seed, 0
        env.reset(seed=episode)
        cpu = wall = 0.0
        counts = 0.0 * env.sim.event_counts
        for a in self.actions:
            before = env.sim.event_counts
            c0, w0 = time.process_time(), time.perf_counter()
            _, _, terminated, _, _ = env.step(a)
            cpu += time.process_time() - c0
            wall += time.perf_counter() - w0
            counts += env.sim.event_counts - before
            k += 1
            if terminated or k >= self.limit:
                episode, k = episode + 1, 0
                env.reset(seed=episode)
        self.counts = counts / len(self.actions)
        return cpu, wall, len(self.actions) * env.dt


def speed(configs: dict, repeats: int, env_steps: int = 600) -> dict:
    """{clock: {config: {"lift": [rtf per repeat], "tip": [...], "env": [...]}}} for clock "cpu"
    and "wall", all configs timed one after the other in each repeat (``env`` left out when
    ``env_steps`` is 0); and under the key "counts", {config: the ``env`` run's event counts per
    control step (``crane_env.physics.state.EVENT_COUNTS``)}."""
    import bench_sim as B

    from crane_env.physics import Simulator, reference

    pose, _ = B._poses()
    B.POSE.update(pose)
    sims = {}
    for name, (changes, dt) in configs.items():
        sims[name] = Simulator(reference().replace(**changes), dt=float(dt))
    sched = B.LIFT_SCHEDULE
    total = sum(t for _, t in sched)

    def lift(sim):
        B.setup_full_lift(sim)
        for u, t in sched:
            sim.command_valves(u)
            if sim.advance(t) != 0:
                raise RuntimeError(f"lift failed with status {sim.status}")

    def tip(sim):
        B.setup_full_tipover(sim)
        if sim.advance(6.0) != 0:
            raise RuntimeError(f"tip-over failed with status {sim.status}")

    envs = {}
    if env_steps > 0:
        for name, (changes, dt) in configs.items():
            envs[name] = _EnvRun(reference().replace(**changes, dt=float(dt)), env_steps)
    for sim in sims.values():  # compile, warm up
        B.setup_full_lift(sim)
        sim.command_valves((0, 0, 0, 8))
        sim.advance(0.05)
    scenarios = ("lift", "tip", "env") if envs else ("lift", "tip")
    res = {c: {name: {sc: [] for sc in scenarios} for name in configs} for c in ("cpu", "wall")}
    for _ in range(repeats):
        for name, sim in sims.items():
            for sc, fn, dur in (("lift", lift, total), ("tip", tip, 6.0)):
                cpu, wall = _timed(lambda s=sim, f=fn: f(s))
                res["cpu"][name][sc].append(dur / cpu)
                res["wall"][name][sc].append(dur / wall)
            if envs:
                cpu, wall, dur = envs[name]()
                res["cpu"][name]["env"].append(dur / cpu)
                res["wall"][name]["env"].append(dur / wall)
    res["counts"] = {name: run.counts for name, run in envs.items()}
    return res


# --------------------------------------------------------------------------- main
def _fraction(s: str) -> Fraction:
    f = Fraction(s)
    if f <= 0:
        raise argparse.ArgumentTypeError(f"step must be > 0, got {s}")
    return f


def _dt_label(f: Fraction) -> str:
    return f"1/{f.denominator}" if f.numerator == 1 else f"{float(f) * 1e3:g} ms"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--routes", default=",".join(ROUTES), help=f"comma-separated, of {', '.join(ROUTES)}")
    ap.add_argument("--dts", default="1/600,1/300,1/240,1/200", help="physics steps, s (fractions allowed)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument(
        "--env-steps", type=int, default=600, help=f"env steps of the env scenario ({ENV_ID}); 0 leaves it out"
    )
    ap.add_argument("--clock", choices=("cpu", "wall"), default="cpu")
    ap.add_argument("--no-speed", action="store_true")
    ap.add_argument("--no-accuracy", action="store_true")
    ap.add_argument("--fresh", action="store_true", help="recompute the references (ignore the disk cache)")
    ap.add_argument("--json", metavar="PATH")
    args = ap.parse_args(argv)

    import bench_sim as B

    pinned = B.pin_to_one_core()
    routes = [r.strip() for r in args.routes.split(",") if r.strip()]
    for r in routes:
        if r not in ROUTES:
            ap.error(f"unknown route {r!r} (known: {', '.join(ROUTES)})")
    try:
        dts = [_fraction(s) for s in args.dts.split(",")]
    except (argparse.ArgumentTypeError, ValueError, ZeroDivisionError) as e:
        ap.error(f"argument --dts: {e}")
    if args.repeats < 1:
        ap.error(f"--repeats must be >= 1, got {args.repeats}")
    if args.env_steps < 0:
        ap.error(f"--env-steps must be >= 0, got {args.env_steps}")
    route_changes = {r: ROUTES[r][1]() for r in set(routes) | {BASELINE[0]}}
    configs = {(r, dt): (route_changes[r], dt) for r in routes for dt in dts}
    print(f"cpu affinity: {pinned}; clock: {args.clock}; repeats: {args.repeats}", flush=True)
    for r in routes:
        print(f"route {r}: {ROUTES[r][0]}")

    acc = {}
    if not args.no_accuracy:
        for (r, dt), (changes, _) in configs.items():
            e = accuracy(changes, float(dt), args.fresh)
            acc[(r, dt)] = e
            print(f"{r} {_dt_label(dt)}: {e['describe']}", flush=True)

    spd = {}
    if not args.no_speed:
        timing = dict(configs)
        timing.setdefault(BASELINE, (route_changes[BASELINE[0]], BASELINE[1]))
        both = speed(timing, args.repeats, args.env_steps)
        spd = both[args.clock]
    scenarios = [sc for sc in SCENARIOS if spd and sc in spd[BASELINE]]

    # the table
    head = "| route | step | P err % of peak | worst position mm | criteria |"
    if spd:
        head += f" RTF {SCENARIOS['lift']} ({args.clock}) | ratio to paper 1/600 |"
        head += "".join(f" RTF {SCENARIOS[sc]} | ratio |" for sc in scenarios[1:])
    print()
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    rows = []
    for key in configs:
        r, dt = key
        row = {"route": r, "dt": float(dt), "dt_label": _dt_label(dt)}
        cells = [r, _dt_label(dt)]
        if key in acc:
            e = acc[key]
            row.update(
                pressure_pct=100 * e["pressure"],
                worst_position_mm=1e3 * e["worst position m"],
                worst_position=e["worst position"],
                passes=e["pass"],
                positions_mm={n: 1e3 * e[n] for n in ("boom X", "telescope q9", "rope q13", "drum L_d", "swing arc")},
            )
            cells += [
                f"{100 * e['pressure']:.2f}",
                f"{1e3 * e['worst position m']:.2f} ({e['worst position']})",
                "pass" if e["pass"] else "FAIL",
            ]
        else:
            cells += ["", "", ""]
        if spd:
            for sc in scenarios:
                v = spd[key][sc]
                ratio = [a / b for a, b in zip(v, spd[BASELINE][sc])]
                row[f"rtf_{sc}"] = v
                row[f"ratio_{sc}"] = ratio
                for c in ("cpu", "wall"):
                    row[f"rtf_{sc}_{c}"] = both[c][key][sc]
                cells.append(f"{statistics.median(v):.0f} [{min(v):.0f}-{max(v):.0f}]")
                cells.append(f"{statistics.median(ratio):.2f} [{min(ratio):.2f}-{max(ratio):.2f}]")
        rows.append(row)
        print("| " + " | ".join(cells) + " |", flush=True)
    if spd:
        other = "wall" if args.clock == "cpu" else "cpu"
        labels = ", ".join(SCENARIOS[sc] for sc in scenarios)
        print(f"\n{other} clock, median real-time factor and ratio to paper 1/600 ({labels}):")
        for key in configs:
            cells = []
            for sc in scenarios:
                v = both[other][key][sc]
                ratio = [a / b for a, b in zip(v, both[other][BASELINE][sc])]
                med = statistics.median(ratio)
                cells.append(f"{statistics.median(v):.0f} ({med:.2f} [{min(ratio):.2f}-{max(ratio):.2f}])")
            print(f"  {key[0]} {_dt_label(key[1])}: " + ", ".join(cells))
        if BASELINE not in configs:
            v = spd[BASELINE]
            cells = ", ".join(f"{SCENARIOS[sc]} {statistics.median(v[sc]):.0f}" for sc in scenarios)
            print(f"(baseline paper 1/600, {args.clock}: {cells})")
        counts = both["counts"]
        if counts:
            from crane_env.physics.state import EVENT_COUNTS

            print(f"\nper control step of the env scenario ({ENV_ID}, {args.env_steps} steps of random actions):")
            for key in {**configs, BASELINE: None}:
                c = counts[key]
                cells = ", ".join(f"{name} {c[i]:.1f}" for i, name in enumerate(EVENT_COUNTS))
                print(f"  {key[0]} {_dt_label(key[1])}: {cells}")
            for row, key in zip(rows, configs, strict=True):
                row["env_counts_per_step"] = {name: float(counts[key][i]) for i, name in enumerate(EVENT_COUNTS)}
    if args.json:
        path = Path(args.json)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"clock": args.clock, "repeats": args.repeats, "rows": rows}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
