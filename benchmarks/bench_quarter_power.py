"""The regularised orifice's quarter power, ``s**0.25``, against ``sqrt(sqrt(s))``: speed and bits.

Run from the repository root (a few seconds)::

    python benchmarks/bench_quarter_power.py
    python benchmarks/bench_quarter_power.py --n 200000 --repeats 3   # the smoke test

``hydraulic_components.orifice`` (eqs. 9-11) computes ``(dp^2 + P_LAMINAR^2) ** 0.25`` in every
hydraulic flow; ``benchmarks/profile_physics.py`` puts libm's ``pow`` at about 9 % of an env step.
This times both forms in compiled loops over the arguments the model sees (pressure differences
``dp`` drawn log-uniformly from 1 Pa to 40 MPa, either sign, seeded), in ns a call (the best of
the repeats; the loop's own cost, a sum of the arguments, subtracted), and counts the arguments
where the two differ, and by how many units in the last place: a cheaper form that differs in
any bit changes every trajectory, so it is reported here, not used.
One figure a line as ``name: value``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


@njit(cache=False)
def _sum_pow(s):
    acc = 0.0
    for i in range(s.size):
        acc += s[i] ** 0.25
    return acc


@njit(cache=False)
def _sum_sqrt(s):
    acc = 0.0
    for i in range(s.size):
        acc += math.sqrt(math.sqrt(s[i]))
    return acc


@njit(cache=False)
def _sum_plain(s):
    acc = 0.0
    for i in range(s.size):
        acc += s[i]
    return acc


@njit(cache=False)
def _both(s, a, b):
    for i in range(s.size):
        a[i] = s[i] ** 0.25
        b[i] = math.sqrt(math.sqrt(s[i]))


def arguments(n: int, seed: int = 0) -> np.ndarray:
    """s = dp^2 + P_LAMINAR^2 (Pa^2) for n pressure differences, log-uniform 1 Pa - 40 MPa."""
    from crane_env.physics.hydraulic_components import P_LAMINAR

    rng = np.random.default_rng(seed)
    dp = np.exp(rng.uniform(0.0, math.log(4.0e7), n)) * rng.choice([-1.0, 1.0], n)
    return dp * dp + P_LAMINAR * P_LAMINAR


def _best_ns(fn, s, repeats: int) -> float:
    fn(s[:10])  # compile
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(s)
        best = min(best, time.perf_counter() - t0)
    return 1e9 * best / s.size


def measure(n: int, repeats: int) -> dict[str, float]:
    s = arguments(n)
    loop = _best_ns(_sum_plain, s, repeats)
    t_pow = _best_ns(_sum_pow, s, repeats) - loop
    t_sqrt = _best_ns(_sum_sqrt, s, repeats) - loop
    a, b = np.empty_like(s), np.empty_like(s)
    _both(s, a, b)
    ulps = np.abs(a.view(np.int64) - b.view(np.int64))  # same sign and scale: the ULP distance
    return {
        "pow(s, 0.25) (ns a call)": t_pow,
        "sqrt(sqrt(s)) (ns a call)": t_sqrt,
        "pow / sqrt(sqrt) time": t_pow / t_sqrt if t_sqrt > 0 else math.nan,
        "arguments where they differ (%)": 100.0 * np.count_nonzero(ulps) / n,
        "largest difference (units in the last place)": int(ulps.max()),
        "arguments": n,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=2_000_000, help="arguments (default 2,000,000)")
    ap.add_argument("--repeats", type=int, default=7, help="timed repeats, the best kept")
    args = ap.parse_args(argv)
    if args.n < 1 or args.repeats < 1:
        ap.error("--n and --repeats must be >= 1")
    for name, v in measure(args.n, args.repeats).items():
        print(f"{name}: {v:.3g}" if isinstance(v, float) else f"{name}: {v}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
