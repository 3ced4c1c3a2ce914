"""Why two SubprocVecEnv workers do not give two envs' speed: the same random-action stepping
of CraneRecover-v0 measured five ways in one run, so that IPC, synchronisation and the
machine's own scaling separate.

Run from the repository root::

    python benchmarks/bench_scaling.py            # about a minute
    python benchmarks/bench_scaling.py --quick    # smoke test

- ``one env``: one env in this process (the reference, 1.00);
- ``two free processes``: two processes stepping one env each, no communication, started
  together; their summed steps/s against one env is what these cores give to this workload
  (the physics' own scaling: cache, memory and the host's neighbours);
- ``SubprocVecEnv, 1 env``: SB3's worker over a pipe, one env: the cost of the IPC alone;
- ``SubprocVecEnv, 2 envs``: what training uses with --vec-env subproc;
- ``batched, 2 (8, 32) envs, 2 threads``: the batched env (one process, the physics on threads),
  also against ``two free processes``: the share of the cores' own scaling it reaches;
- ``synthetic compiled loop, two free processes / one``: the same two-process start with a
  compiled arithmetic loop instead of the env (no memory traffic, no Python): what the two
  cores give a workload that scales perfectly, the ceiling for ``two free processes``.

Ratios are against ``one env`` of the same run; ``ipc overhead (us/step)`` is the per-step
difference between the 1-env SubprocVecEnv and the env in process.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import sys
import time
from pathlib import Path

from numba import njit

ROOT = Path(__file__).resolve().parents[1]
for _p in (ROOT, ROOT / "benchmarks"):  # the package, and bench_throughput beside this file
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

# the streams, the one env on the same work and the vector envs' timing are bench_throughput's
from bench_throughput import _streams, batched, same_work, subproc  # noqa: E402


def _one(n: int, seed: int = 0) -> float:
    """Steps per second of one env on its own random-action stream (seed ``seed``)."""
    return same_work(_streams(1, n, 5, seed), "same", seed)


def _worker(n: int, seed: int, start, out) -> None:
    import warnings

    warnings.filterwarnings("ignore")
    _one(20, seed)  # warm
    start.wait()
    out.put(_one(n, seed))


def free_processes(n: int, k: int = 2, worker=_worker) -> float:
    """The summed rate of k spawned processes, each running ``worker(n, i, start, out)`` (i its
    index; warmed, then released together by the barrier ``start``, its rate put on ``out``)."""
    ctx = mp.get_context("spawn")
    start, out = ctx.Barrier(k), ctx.Queue()
    ps = [ctx.Process(target=worker, args=(n, i, start, out)) for i in range(k)]
    for p in ps:
        p.start()
    rates = [out.get() for _ in ps]
    for p in ps:
        p.join()
    return float(sum(rates))


@njit(cache=False, nogil=True)
def _spin(n):
    acc = 0.0
    for i in range(n):
        acc += math.sqrt(i + 1e-9 * acc)
    return acc


def _spin_rate(n: int) -> float:
    """Iterations per second of the compiled loop (compiled on first use)."""
    _spin(10)
    t0 = time.perf_counter()
    _spin(n)
    return n / (time.perf_counter() - t0)


def _spin_worker(n: int, _i: int, start, out) -> None:
    _spin_rate(1000)  # compile
    start.wait()
    out.put(_spin_rate(n))


def synthetic_scaling(n: int, k: int = 2) -> float:
    """The summed rate of k processes running the compiled loop together, against one."""
    one = _spin_rate(n)
    return free_processes(n, k, _spin_worker) / one


def main(argv=None) -> int:
    import warnings

    warnings.filterwarnings("ignore")
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="few steps (smoke test)")
    ap.add_argument("--steps", type=int, default=None, help="env steps per figure")
    args = ap.parse_args(argv)
    n = (60 if args.quick else 3000) if args.steps is None else args.steps
    if n < 2:
        ap.error(f"--steps must be >= 2, got {n}")
    base = _one(n)
    rows = [
        ("one env", base),
        ("two free processes", free_processes(n)),
        ("SubprocVecEnv, 1 env", subproc(_streams(1, n, 5, 0))),
        ("SubprocVecEnv, 2 envs", subproc(_streams(2, n // 2, 5, 0))),
        ("batched, 2 envs, 2 threads", batched(_streams(2, n // 2, 5, 0), 2)),
        ("batched, 8 envs, 2 threads", batched(_streams(8, max(1, n // 8), 5, 0), 2)),
        ("batched, 32 envs, 2 threads", batched(_streams(32, max(1, n // 32), 5, 0), 2)),
    ]
    for name, v in rows:
        print(f"{name} (steps/s): {v:.1f}")
        print(f"{name} / one env: {v / base:.2f}")
    for name, v in rows[-3:]:  # the share of what the two cores give this workload
        print(f"{name} / two free processes: {v / rows[1][1]:.2f}")
    ipc = 1e6 / rows[2][1] - 1e6 / base
    print(f"ipc overhead (us/step): {ipc:.1f}")
    spin = synthetic_scaling(2_000_000 if args.quick else 400_000_000)
    print(f"synthetic compiled loop, two free processes / one: {spin:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
