"""Speed of the crane model: real-time factors, time per physics step, compile times.

Run from the repository root::

    python benchmarks/bench_sim.py            # full run (about a minute, most of it the cold compile)
    python benchmarks/bench_sim.py --quick    # short durations (for the smoke test)
    python benchmarks/bench_sim.py --json out/bench.json

Prints one figure a line as ``name: value``. The real-time factor is simulated seconds per
wall-clock second of one ``Simulator.advance(duration)`` call (the compiled step loop), single
thread, after compilation, best of a few repeats, at the model's default step ``sim.dt``:

- ``settled``: the demo's pose (5 t at 12 m radius over outrigger a) standing still on rigid
  ground, the ideal drive holding it; 20 s;
- ``tip-over``: the same pose, the ground under a fails at 0.5 s and the crane overturns
  (60 deg of tilt 3.1 s after the failure, then it lies on its side: the script's
  ``tip-over: from the failure`` line); 6 s;
- ``swing``: 1 t at 8 m radius, a full turn at 27 deg/s with the ideal drive (the paper's
  case-study-3 rate; the base rocks by 1.3 deg: ``swing: peak tilt``); 13.3 s.
- ``full, lift``: the full model (mechanics + hydraulics, valves driven by voltage): 3 t
  hoisted, slewed, luffed and lowered (15 s of valve schedule);
- ``full, tip-over``: the tip-over above with the hydraulic drive holding the joints.

``--quick`` cuts the durations to 1-2 s and the repeats to 2 (format checks, not figures).

The per-step lines split one physics step: the compiled loop (``advance``) per step, one
``integrator.step`` called from Python (adds the numba dispatcher), one ``Simulator.advance(dt)``
call (adds the Python wrapper and the output refresh), and the compiled stages of the step
timed in compiled loops of their own.

Compile times are the first use (import + ``Simulator()`` + ``reset`` + ``advance`` +
``stability``) in a fresh interpreter: ``cold cache`` with ``NUMBA_CACHE_DIR`` pointed at a new
empty folder (everything compiles), ``warm cache`` with the normal on-disk cache.

The process is pinned to one core where the OS allows it and ``NUMBA_NUM_THREADS=1``.
"""

from __future__ import annotations

import os

os.environ["NUMBA_NUM_THREADS"] = "1"  # before numba is imported (also inherited by subprocesses)

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def pin_to_one_core() -> str:
    """Pin this process (and its future children) to one CPU; returns a note on what happened."""
    if not hasattr(os, "sched_setaffinity"):
        return "not supported"
    try:
        allowed = sorted(os.sched_getaffinity(0))
        core = 0 if 0 in allowed else allowed[0]
        os.sched_setaffinity(0, {core})
        return f"core {core}"
    except OSError as exc:  # e.g. a container forbidding it
        return f"failed ({exc})"


# --------------------------------------------------------------------------- scenarios
def _poses() -> tuple[dict, dict]:
    """The demo's pose (crane_env.cases.demo.DEMO: boom slewed over the front-left outrigger a,
    12 m load radius, telescope 15.5 m, 3 m rope, 5 t: it stands on rigid ground and overturns
    when a fails) and the swing pose (1 t at 8 m radius, telescope 12 m, from the front), the
    elevations for the radii from the reference crane's kinematics."""
    from crane_env.cases.demo import DEMO
    from crane_env.physics import reference

    m = reference()
    pose = dict(swing=math.radians(DEMO.swing_deg), telescope=DEMO.telescope, rope=DEMO.rope, payload=DEMO.payload)
    pose["elevation"] = DEMO.elevation_on(m)
    swing_pose = dict(swing=math.pi, telescope=12.0, rope=3.0, payload=1000.0)
    swing_pose["elevation"] = m.elevation_for_radius(8.0, swing_pose["telescope"])
    return pose, swing_pose


# filled by main() (after its timed import of the physics): the setups below read them
POSE: dict = {}
SWING_POSE: dict = {}
# Swing: a full turn at 27 deg/s.
SWING_RATE = math.radians(27.0)


def _grounds(fail_at: float | None):
    from crane_env.physics import Ground

    g = [Ground()] * 8
    if fail_at is not None:
        g[0] = Ground.failing(fail_at)
    return g


def rtf(sim, setup, duration: float, repeats: int) -> tuple[float, dict]:
    """Best real-time factor of ``sim.advance(duration)`` after ``setup(sim)``, over repeats."""
    best = math.inf
    info = {}
    for _ in range(repeats):
        setup(sim)
        t0 = time.perf_counter()
        status = sim.advance(duration)
        wall = time.perf_counter() - t0
        if status != 0:
            raise RuntimeError(f"simulation failed with status {status}")
        best = min(best, wall)
        info = dict(final_tilt_deg=math.degrees(sim.tilt), settled=bool(sim.settled))
    return duration / best, info


def motion_facts(sim, tipover: float, swing: float) -> dict[str, float]:
    """What the runs do (untimed, in 0.1 s calls): the seconds from the failure at 0.5 s to 60
    deg of tilt in the mechanical tip-over, and the swing's peak tilt (deg)."""
    setup_tipover(sim)
    fall = math.nan
    for _ in range(round(tipover / 0.1)):
        if sim.advance(0.1) != 0:
            raise RuntimeError(f"simulation failed with status {sim.status}")
        if sim.tilt > math.radians(60.0):
            fall = sim.t - 0.5
            break
    setup_swing(sim)
    peak = 0.0
    for _ in range(round(swing / 0.1)):
        if sim.advance(0.1) != 0:
            raise RuntimeError(f"simulation failed with status {sim.status}")
        peak = max(peak, sim.tilt)
    return {"fall": fall, "peak": math.degrees(peak)}


def rtf_schedule(sim, setup, schedule, repeats: int) -> float:
    """Best real-time factor over a valve-voltage schedule [(voltages, seconds), ...]."""
    best = math.inf
    total = sum(t for _, t in schedule)
    for _ in range(repeats):
        setup(sim)
        t0 = time.perf_counter()
        for u, t in schedule:
            sim.command_valves(u)
            if sim.advance(t) != 0:
                raise RuntimeError(f"simulation failed with status {sim.status}")
        best = min(best, time.perf_counter() - t0)
    return total / best


# full model (mechanics + hydraulics): lift, swing, lower with 3 t at 8 m radius over the front
LIFT_POSE = dict(swing=math.pi, elevation=math.radians(50.0), telescope=10.5, rope=6.0, payload=3000.0)
LIFT_SCHEDULE = [((0, 0, 0, 8), 4.0), ((6, 0, 0, 0), 5.0), ((0, 4, 0, 0), 2.0), ((0, 0, 0, -6), 4.0)]


def setup_full_lift(sim):
    sim.reset(**LIFT_POSE, grounds=_grounds(None), drive="hydraulic")


def setup_full_tipover(sim):
    sim.reset(**POSE, grounds=_grounds(0.5), drive="hydraulic")


def setup_settled(sim):
    sim.reset(**POSE, grounds=_grounds(None))


def setup_tipover(sim):
    sim.reset(**POSE, grounds=_grounds(0.5))


def setup_swing(sim):
    sim.reset(**SWING_POSE, grounds=_grounds(None))
    sim.command_ideal(rates=(SWING_RATE, 0.0, 0.0, 0.0))


# --------------------------------------------------------------------------- per-step split
def _stage_kernels():
    """Compiled loops that repeat one stage of ``integrator.step`` n times (no on-disk cache)."""
    from numba import njit

    from crane_env.physics import integrator
    from crane_env.physics.contacts import contact_forces, update_bristles, update_ground
    from crane_env.physics.dynamics import cholesky_solve, crba, kinematics, rnea, spatial_inertias
    from crane_env.physics.integrator import _clear, drive_forces, integrate_q, step
    from crane_env.physics.state import IV, NV, PAYLOAD, T

    jit = njit(cache=False, fastmath=False, error_model="numpy", nogil=True)
    # joint end stops are a stage of newer steps only
    joint_stops = getattr(integrator, "joint_stops", None)
    if joint_stops is None:

        @jit
        def joint_stops(prm, x, w, implicit):
            return None

    @jit
    def loop_step(prm, cfg, x, drive, w, out, dt, n):
        # like integrator.advance without the final evaluate; x is restored every 1000 steps
        x0 = x.copy()
        for i in range(n):
            if i % 1000 == 0:
                x[:] = x0
            step(prm, cfg, x, drive, w, out, dt)
        x[:] = x0

    @jit
    def loop_kinematics(prm, x, w, n):
        for _ in range(n):
            kinematics(prm, x[0:IV], w)

    @jit
    def loop_inertias(prm, x, w, n):
        for _ in range(n):
            spatial_inertias(prm, x[PAYLOAD], w)

    @jit
    def loop_crba(w, n):
        for _ in range(n):
            crba(w)

    @jit
    def loop_rnea(prm, x, w, n):
        for _ in range(n):
            rnea(prm, x[IV : IV + NV], w.dv, True, w, w.b)

    @jit
    def loop_contacts(prm, cfg, x, drive, w, out, dt, n):
        for _ in range(n):
            _clear(w)
            contact_forces(prm, x, cfg, x[T], w, out, dt, True, w.mask)
            joint_stops(prm, x, w, True)
            drive_forces(prm, x, drive, x[T] + dt, w, out, True)

    @jit
    def loop_solve(w, dt, v, n):
        nv = w.A.shape[0]  # the solver's unknowns (v is the solver velocity, that long)
        for _ in range(n):
            for i in range(nv):
                s = w.Qc[i] - w.b[i]
                for j in range(nv):
                    s -= dt * w.K[i, j] * v[j]
                    w.A[i, j] = w.M[i, j] + dt * w.D[i, j] + dt * dt * w.K[i, j]
                w.rhs[i] = dt * s
            cholesky_solve(w.A, w.rhs, w.dv)

    @jit
    def loop_update(prm, x, out, w, dt, n):
        x0 = x.copy()
        for _ in range(n):
            x[:] = x0
            integrate_q(x, dt)
            update_bristles(prm, x, out, w, dt)
            update_ground(prm, x, out, w, x[T], dt)
        x[:] = x0

    @jit
    def loop_copy(x, n):  # the state copy that loop_update makes, to subtract
        x0 = x.copy()
        for _ in range(n):
            x[:] = x0

    return dict(
        step=loop_step,
        kinematics=loop_kinematics,
        inertias=loop_inertias,
        crba=loop_crba,
        rnea=loop_rnea,
        contacts=loop_contacts,
        solve=loop_solve,
        update=loop_update,
        copy=loop_copy,
    )


def _best(fn, repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def per_step(sim, n: int, repeats: int) -> dict[str, float]:
    """Microseconds per physics step, split as in the module docstring (settled pose)."""
    from crane_env.physics import integrator
    from crane_env.physics import state as L

    us = 1e6
    res = {}
    # compiled loop: one Simulator.advance over n steps (reset outside the timing)
    best = math.inf
    for _ in range(repeats):
        setup_settled(sim)
        t0 = time.perf_counter()
        sim.advance(n * sim.dt)
        best = min(best, time.perf_counter() - t0)
    res["advance (compiled loop)"] = best / n * us
    # one integrator.step call from Python per step (numba dispatch per call)
    setup_settled(sim)
    args = (sim.params, sim.cfg, sim.x, sim.drive, sim.work, sim.out, sim.dt)
    m = max(n // 4, 100)

    def py_steps():
        st = integrator.step
        for _ in range(m):
            st(*args)

    res["integrator.step called from Python"] = _best(py_steps, repeats) / m * us
    # one Simulator.advance(dt) per step
    setup_settled(sim)
    dt = sim.dt

    def sim_steps():
        adv = sim.advance
        for _ in range(m):
            adv(dt)

    res["Simulator.advance(dt) per step"] = _best(sim_steps, repeats) / m * us

    # stages, each in its own compiled loop, at the settled state
    k = _stage_kernels()
    setup_settled(sim)
    p, c, x, d, w, o = sim.params, sim.cfg, sim.x, sim.drive, sim.work, sim.out
    vel = getattr(w, "vel", x[L.V])  # newer steps solve for more unknowns than v (the drum)
    for f, a in (
        (k["step"], (p, c, x, d, w, o, dt, 1)),
        (k["kinematics"], (p, x, w, 1)),
        (k["inertias"], (p, x, w, 1)),
        (k["crba"], (w, 1)),
        (k["rnea"], (p, x, w, 1)),
        (k["contacts"], (p, c, x, d, w, o, dt, 1)),
        (k["solve"], (w, dt, vel, 1)),
        (k["update"], (p, x, o, w, dt, 1)),
        (k["copy"], (x, 1)),
    ):
        f(*a)  # compile
    setup_settled(sim)
    x = sim.x
    # bring the work buffers to a step's state (M, b, D, K, Qc filled)
    k["step"](p, c, x, d, w, o, dt, 1)
    stages = {
        "step (compiled, no output refresh)": lambda: k["step"](p, c, x, d, w, o, dt, n),
        "kinematics": lambda: k["kinematics"](p, x, w, n),
        "spatial_inertias": lambda: k["inertias"](p, x, w, n),
        "crba": lambda: k["crba"](w, n),
        "rnea": lambda: k["rnea"](p, x, w, n),
        "contact_forces + joint_stops + drive_forces": lambda: k["contacts"](p, c, x, d, w, o, dt, n),
        "assemble + cholesky_solve": lambda: k["solve"](w, dt, vel, n),
        "integrate_q + bristles + ground": lambda: k["update"](p, x, o, w, dt, n),
    }
    t_copy = _best(lambda: k["copy"](x, n), repeats)
    for name, fn in stages.items():
        tt = _best(fn, repeats)
        if name.startswith("integrate_q"):
            tt = max(tt - t_copy, 0.0)
        res[name] = tt / n * us
        # the solve overwrote A and the rhs only; restore a step's buffers for the next stage
        k["step"](p, c, x, d, w, o, dt, 1)
    res["evaluate (output refresh)"] = (
        _best(lambda: [integrator.evaluate(p, c, x, d, w, o) for _ in range(m)], repeats) / m * us
    )
    return res


# --------------------------------------------------------------------------- static limit
def static_limit_ms(sim, repeats: int) -> float:
    """Milliseconds per ``Simulator.static_payload_limit`` call (compliant, on the outriggers),
    the mean over a grid of 12 poses, best of ``repeats`` passes: the sampler calls it for every
    scenario it draws (tests/test_statics.py checks what it returns, this measures its cost)."""
    poses = [
        (math.radians(sw), math.radians(el), tel, 5.0)
        for sw in (0, 30, 90, 180)
        for el, tel in ((20, 10.0), (40, 14.0), (60, 14.0))
    ]
    sim.static_payload_limit(*poses[0], mode="outriggers")  # first use

    def grid():
        for pose in poses:
            sim.static_payload_limit(*pose, mode="outriggers")

    return _best(grid, repeats) / len(poses) * 1e3


# --------------------------------------------------------------------------- compile times
_FIRST_USE = r"""
import json, math, time
t0 = time.perf_counter()
from crane_env.physics import Simulator
t1 = time.perf_counter()
sim = Simulator()
sim.reset(swing=0.3, elevation=0.7, telescope=12.0, rope=5.0, payload=1000.0)
sim.advance(0.01)
sim.stability()
print(json.dumps({"first_use_s": time.perf_counter() - t0, "import_s": t1 - t0}))
"""


def first_use_time(cache_dir: str | None) -> dict[str, float]:
    """Seconds of the first use in a fresh interpreter (optionally with its own numba cache):
    ``first_use_s`` in all, ``import_s`` of it the import of crane_env.physics (numpy, numba)."""
    env = dict(os.environ)
    env["NUMBA_NUM_THREADS"] = "1"
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    r = subprocess.run(
        [sys.executable, "-c", _FIRST_USE], cwd=str(ROOT), env=env, capture_output=True, text=True, timeout=900
    )
    if r.returncode != 0:
        raise RuntimeError(f"first-use subprocess failed:\n{r.stderr}")
    return {k: float(v) for k, v in json.loads(r.stdout.strip().splitlines()[-1]).items()}


# --------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="short durations and few repeats (smoke test)")
    ap.add_argument("--json", metavar="PATH", help="also write the figures to this JSON file")
    ap.add_argument("--repeats", type=int, default=None, help="repeats per figure (best is kept)")
    ap.add_argument("--no-breakdown", action="store_true", help="skip the per-step split")
    args = ap.parse_args(argv)

    pinned = pin_to_one_core()
    quick = args.quick
    repeats = (2 if quick else 5) if args.repeats is None else args.repeats
    if repeats < 1:
        ap.error(f"--repeats must be >= 1, got {repeats}")
    dur = dict(settled=1.0, tipover=2.0, swing=1.0) if quick else dict(settled=20.0, tipover=6.0, swing=13.3)

    figures: dict[str, float | str] = {}

    def emit(name, value, fmt="{:.1f}"):
        figures[name] = value
        print(f"{name}: {fmt.format(value) if not isinstance(value, str) else value}", flush=True)

    t0 = time.perf_counter()
    from crane_env.physics import Simulator

    pose, swing_pose = _poses()
    POSE.update(pose)
    SWING_POSE.update(swing_pose)
    sim = Simulator()
    sim.reset(**POSE)
    sim.advance(0.01)
    sim.stability()
    t_in_process = time.perf_counter() - t0  # import + first use in this process (cache as found)

    emit("cpu affinity", pinned, "{}")
    emit("physics step dt (s)", sim.dt, "{:g}")
    r, _ = rtf(sim, setup_settled, dur["settled"], repeats)
    emit("real-time factor (mechanical, settled)", r)
    r, info = rtf(sim, setup_tipover, dur["tipover"], repeats)
    emit("real-time factor (mechanical, tip-over)", r)
    if not quick:
        emit("tip-over final tilt (deg)", info["final_tilt_deg"])
    r, _ = rtf(sim, setup_swing, dur["swing"], repeats)
    emit("real-time factor (mechanical, swing)", r)
    if not quick:
        facts = motion_facts(sim, dur["tipover"], dur["swing"])
        emit("tip-over: from the failure to 60 deg of tilt (s)", facts["fall"], "{:.2f}")
        emit("swing: peak tilt (deg)", facts["peak"], "{:.2f}")
    sched = [(u, t / 5 if quick else t) for u, t in LIFT_SCHEDULE]
    emit("real-time factor (full, lift)", rtf_schedule(sim, setup_full_lift, sched, repeats))
    r, _ = rtf(sim, setup_full_tipover, dur["tipover"], repeats)
    emit("real-time factor (full, tip-over)", r)

    if not args.no_breakdown:
        n = 2000 if quick else 20000
        try:
            split = per_step(sim, n, repeats)
        except Exception as exc:  # the stage loops use internals of the step that may change
            emit("time per step", f"unavailable ({type(exc).__name__}: {exc})".replace("\n", " "), "{}")
        else:
            for name, v in split.items():
                emit(f"time per step, {name} (us)", v, "{:.2f}")

    emit("static payload limit, compliant, outriggers (ms per call)", static_limit_ms(sim, repeats), "{:.2f}")
    emit("first use in this process (s)", t_in_process, "{:.2f}")
    cold_dir = tempfile.mkdtemp(prefix="numba-cold-")
    try:
        emit("compile time (cold cache)", first_use_time(cold_dir)["first_use_s"], "{:.2f}")
    finally:
        shutil.rmtree(cold_dir, ignore_errors=True)
    first_use_time(None)  # make sure the normal cache is populated (this process filled it too)
    warm = min((first_use_time(None) for _ in range(2 if quick else 3)), key=lambda r: r["first_use_s"])
    emit("compile time (warm cache)", warm["first_use_s"], "{:.2f}")
    emit("of which import of crane_env.physics, numpy, numba (s)", warm["import_s"], "{:.2f}")

    if args.json:
        path = Path(args.json)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(figures, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
