"""Where the batched env's two threads wait: the idle share of the cores, taken apart.

``bench_throughput.py`` gives the batched env's ratio to one env and the threads' busy share
(their CPU time over 2 x the wall time). This script says where the rest goes, for the batched
Gymnasium env of CraneRecover-v0 under random actions (the benchmark's env and actions) on 2
threads, 8 and 32 envs, one run each (``--envs``):

- ``calling thread alone``: the part of each step outside the jobs (checking the actions, the
  batch's buffers and infos), in which the pool's thread is idle, us a step and % of the wall;
- ``pool thread's start``: from the jobs' submission to the pool thread taking its first (the
  thread's wake-up), us a step;
- ``tail``: from the first thread running out of jobs to the last job's end (one thread idle:
  the wait for the step's last job), us a step;
- ``return``: from the last job's end to ``run_jobs`` returning (the calling thread's wake-up
  where the pool's thread ended last), us a step;
- ``GIL wait per physics call``: the physics calls' wall time less their thread CPU time
  (``Simulator._run``, each env's control period: the compiled call gives the GIL up and takes it
  back at its end, waiting where another thread holds it), us a call;
- ``resets``: per step, and their mean wall time (ms), which they spend mostly in Python
  (the scenario's draw and statics) holding the GIL.

With ``--scheduler`` it compares instead the batched env's job orders, in alternating runs of
the same work (``--repeats`` rounds, each variant once a round, the order rotated): the jobs in
env order (``plain``), longest first by each env's physics time in its last step (``lpt``,
``_BatchCore.cost``), the resets one at a time while a step is left to take (``serial``,
``run_jobs``' heavy jobs), and both (``lpt+serial``, the batched env's own). It prints, per env
count and variant, the busy share's median and range and the steps per second's median over
the runs and against ``plain`` in the same round.

The timestamps come from ``_BatchCore.trace`` (``run_jobs`` records them when it is a list);
the physics calls are timed by wrapping each sub-env's ``Simulator._run``. Both add about a
microsecond a call. Figures in us; run from the repository root::

    python benchmarks/bench_batched_waits.py [--steps 3000] [--envs 8 32]
    python benchmarks/bench_batched_waits.py --scheduler [--repeats 8] [--steps 3000]
    python benchmarks/bench_batched_waits.py --quick    # smoke test (figures meaningless)
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_throughput import ENV_ID, _streams, _threads_cpu  # noqa: E402


def _stepped(venv, acts) -> tuple[float, float]:
    """Step the 2-thread batched ``venv`` through ``acts``: (wall time s, the threads' busy share)."""
    c0 = _threads_cpu(venv._core)
    t0 = time.perf_counter()
    for a in acts:
        venv.step(a)
    wall = time.perf_counter() - t0
    return wall, (_threads_cpu(venv._core) - c0) / (2 * wall)


def waits(num_envs: int, n_steps: int, seed: int = 0) -> dict[str, float]:
    """The figures above for ``num_envs`` envs on 2 threads over ``n_steps`` env steps in all."""
    from crane_env.envs.vector import CraneVectorEnv

    acts = _streams(num_envs, max(1, n_steps // num_envs), 5, seed)
    venv = CraneVectorEnv(ENV_ID, num_envs=num_envs, n_threads=2)
    physics = {"wall": 0.0, "cpu": 0.0, "calls": 0}
    resets = {"wall": 0.0, "calls": 0}
    lock = threading.Lock()  # the two threads add to the same sums
    for e in venv.envs:
        run = e.sim._run

        def timed(n, volts, set_volts, _run=run):
            t, c = time.perf_counter(), time.thread_time()
            out = _run(n, volts, set_volts)
            dw, dc = time.perf_counter() - t, time.thread_time() - c
            with lock:
                physics["wall"] += dw
                physics["cpu"] += dc
                physics["calls"] += 1
            return out

        e.sim._run = timed
    core = venv._core
    reset_one = core.reset_one

    def timed_reset(i, s, o):
        t = time.perf_counter()
        out = reset_one(i, s, o)
        dw = time.perf_counter() - t
        with lock:
            resets["wall"] += dw
            resets["calls"] += 1
        return out

    venv.reset(seed=seed)
    core.reset_one = timed_reset
    physics.update(wall=0.0, cpu=0.0, calls=0)
    core.trace = []
    wall, busy = _stepped(venv, acts)
    trace = core.trace
    venv.close()
    steps = len(acts)
    start = [m["pool 0 start"] - m["submitted"] for m in trace]
    ends = [(m["caller end"], m["pool 0 end"]) for m in trace]
    tail = [max(a, b) - min(a, b) for a, b in ends]
    back = [m["returned"] - max(a, b) for m, (a, b) in zip(trace, ends, strict=True)]
    in_jobs = sum(m["returned"] - m["submitted"] for m in trace)
    us = 1e6
    return {
        "wall us a step": wall / steps * us,
        "busy share of the threads": busy,
        "calling thread alone us a step": (wall - in_jobs) / steps * us,
        "calling thread alone % of the wall": 100 * (wall - in_jobs) / wall,
        "pool thread's start us a step": float(np.mean(start)) * us,
        "tail us a step": float(np.mean(tail)) * us,
        "return us a step": float(np.mean(back)) * us,
        "GIL wait per physics call us": (physics["wall"] - physics["cpu"]) / max(1, physics["calls"]) * us,
        "physics us a call": physics["wall"] / max(1, physics["calls"]) * us,
        "resets per step": resets["calls"] / steps,
        "reset ms": resets["wall"] / max(1, resets["calls"]) * 1e3,
    }


class _NoCost:
    """A ``_BatchCore.cost`` that forgets: every env 0 s, so the jobs stay in env order."""

    def __setitem__(self, i, value) -> None:
        pass

    def __getitem__(self, i) -> float:
        return 0.0


SCHEDULERS = ("plain", "lpt", "serial", "lpt+serial")


def scheduled(num_envs: int, n_steps: int, variant: str, seed: int = 0) -> tuple[float, float]:
    """(busy share, env steps per second) of the batched env on 2 threads with the job order
    ``variant`` (one of ``SCHEDULERS``), random actions, ``n_steps`` env steps in all."""
    from crane_env.envs import vector

    acts = _streams(num_envs, max(1, n_steps // num_envs), 5, seed)
    venv = vector.CraneVectorEnv(ENV_ID, num_envs=num_envs, n_threads=2)
    core = venv._core
    if "lpt" not in variant:
        core.cost = _NoCost()
    if "serial" not in variant:
        run_jobs = vector._BatchCore.run_jobs
        core.run_jobs = lambda jobs, heavy=frozenset(): run_jobs(core, jobs)
    venv.reset(seed=seed)
    wall, busy = _stepped(venv, acts)
    venv.close()
    return busy, acts.shape[0] * acts.shape[1] / wall


def compare_schedulers(num_envs: int, n_steps: int, repeats: int) -> None:
    res: dict[str, list] = {v: [] for v in SCHEDULERS}
    for r in range(repeats):
        k = r % len(SCHEDULERS)
        for v in SCHEDULERS[k:] + SCHEDULERS[:k]:
            res[v].append(scheduled(num_envs, n_steps, v))
    for v in SCHEDULERS:
        b = np.array(res[v])
        rel = [x[1] / p[1] for x, p in zip(res[v], res["plain"], strict=True)]
        print(f"{num_envs} envs, {v}, busy share of the threads: {np.median(b[:, 0]):.3f}", flush=True)
        print(f"{num_envs} envs, {v}, busy share, min-max: {b[:, 0].min():.3f}-{b[:, 0].max():.3f}", flush=True)
        print(f"{num_envs} envs, {v} (steps/s): {np.median(b[:, 1]):.1f}", flush=True)
        print(f"{num_envs} envs, {v} / plain, same round: {np.median(rel):.3f}", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="60 steps of 4 envs (smoke test; figures meaningless)")
    ap.add_argument("--steps", type=int, default=None, help="env steps in all, per env count (default 3000)")
    ap.add_argument("--envs", type=int, nargs="+", default=None, help="env counts, each more than 2 (default 8 32)")
    ap.add_argument("--scheduler", action="store_true", help="compare the job orders instead (alternating runs)")
    ap.add_argument("--repeats", type=int, default=None, help="--scheduler's rounds (default 8)")
    args = ap.parse_args(argv)
    args.steps = (60 if args.quick else 3000) if args.steps is None else args.steps
    args.envs = ([4] if args.quick else [8, 32]) if args.envs is None else args.envs
    args.repeats = (1 if args.quick else 8) if args.repeats is None else args.repeats
    if args.steps < 1 or any(k <= 2 for k in args.envs) or args.repeats < 1:
        ap.error(
            "--steps and --repeats must be >= 1 and every --envs more than 2 (the threads), "
            f"got {args.steps}, {args.repeats}, {args.envs}"
        )
    if args.scheduler:
        for k in args.envs:
            compare_schedulers(k, args.steps, args.repeats)
        return 0
    for k in args.envs:
        for name, v in waits(k, args.steps).items():
            digits = 3 if "share" in name or "per step" in name else 1
            print(f"{k} envs, {name}: {v:.{digits}f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
