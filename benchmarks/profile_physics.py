"""Where the compiled physics spends an env step, per numba function, with Linux ``perf``.

Run from the repository root (needs ``perf`` on the PATH; about half a minute)::

    python benchmarks/profile_physics.py                      # CraneRecover-v1, random actions, 20 s
    python benchmarks/profile_physics.py --env CraneLift-v1 --seconds 30 --top 40

``perf`` samples the process, but it cannot name numba's compiled code: the kernels are loaded
from numba's cache into anonymous memory, without symbols. So the profiled run (this script
again, as a child under ``perf record``) writes a perf map, ``/tmp/perf-<pid>.map``, of every
symbol numba's JIT engine has defined, with its address (the size of each is the gap to the
next one), and ``perf report`` reads it. The table lists each function's share of all samples
(self time: ``perf`` cannot unwind through numba's frames, so there is no inclusive time),
numba's functions as ``crane_env.physics.<module>.<function>``, with libm and the Python
interpreter beside them. LLVM inlines small helpers into their callers, whose share then holds
them. ``--map-only`` runs the workload and writes the map without ``perf`` (the smoke test).
"""

from __future__ import annotations

import argparse
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def _demangle(name: str) -> str:
    """``crane_env.physics.contacts.contact_forces`` for numba's Itanium-style mangled name."""
    m = re.match(r"_ZN(.*?)B\d", name) or re.match(r"_ZN(.*?)E", name)
    if not m:
        return name[:80]
    s, parts, i = m.group(1), [], 0
    while i < len(s):
        j = i
        while j < len(s) and s[j].isdigit():
            j += 1
        if j == i:
            break
        k = int(s[i:j])
        parts.append(s[j : j + k])
        i = j + k
    return ".".join(parts) if parts else name[:80]


def write_perf_map(path: str | None = None) -> tuple[str, int]:
    """Write the perf map of every symbol numba's JIT engine defines in this process; returns
    (its path, the number of symbols)."""
    import gc

    from numba.core.registry import CPUDispatcher

    engine = None
    for obj in gc.get_objects():
        if isinstance(obj, CPUDispatcher) and obj.overloads:
            engine = next(iter(obj.overloads.values())).library._codegen._engine
            break
    if engine is None:
        raise RuntimeError("no compiled numba function in this process")
    addresses = {}
    for name in engine._defined_symbols:
        a = engine.get_function_address(name)
        if a:
            addresses[a] = _demangle(name)
    path = path or f"/tmp/perf-{os.getpid()}.map"
    order = sorted(addresses)
    with open(path, "w") as f:
        for a, b in zip(order, order[1:] + [order[-1] + 4096], strict=True):
            f.write(f"{a:x} {min(b - a, 1 << 16):x} {addresses[a]}\n")
    return path, len(order)


def workload(env_id: str, seconds: float, seed: int = 0) -> int:
    """Random-action env steps for ``seconds`` s after a warm-up (episodes reset as they end);
    returns the steps taken. The perf map is written after the warm-up, once every kernel is in."""
    import gymnasium as gym
    import numpy as np

    import crane_env  # noqa: F401

    env = gym.make(env_id).unwrapped
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    for _ in range(5):
        env.step(rng.uniform(-1, 1, env.action_space.shape))
    path, n = write_perf_map()
    print(f"perf map: {path} ({n} symbols)", flush=True)
    t0, steps, ep = time.perf_counter(), 0, 0
    while time.perf_counter() - t0 < seconds:
        _, _, term, trunc, _ = env.step(rng.uniform(-1, 1, env.action_space.shape))
        steps += 1
        if term or trunc or steps % 300 == 0:
            ep += 1
            env.reset(seed=seed + ep)
    print(f"env steps: {steps} in {seconds:.0f} s", flush=True)
    return steps


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default="CraneRecover-v1")
    ap.add_argument("--seconds", type=float, default=20.0, help="profiled seconds of env steps")
    ap.add_argument("--top", type=int, default=30, help="functions listed")
    ap.add_argument("--map-only", action="store_true", help="run the workload and write the map, no perf")
    args = ap.parse_args(argv)
    from crane_env.registration import ENV_SPECS

    if args.env not in ENV_SPECS:
        ap.error(f"--env: unknown env id {args.env!r} (known: {', '.join(ENV_SPECS)})")
    if not (math.isfinite(args.seconds) and args.seconds > 0) or args.top < 1:
        ap.error(f"--seconds must be > 0 and --top >= 1, got {args.seconds}, {args.top}")
    if args.map_only:
        workload(args.env, args.seconds)
        return 0
    perf = shutil.which("perf")
    if perf is None:
        print("perf is not on the PATH (apt-get install linux-perf); nothing profiled", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        data = os.path.join(tmp, "perf.data")
        child = [sys.executable, __file__, "--map-only", "--env", args.env, "--seconds", str(args.seconds)]
        env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
        r = subprocess.run([perf, "record", "-F", "1999", "-o", data, "--", *child], env=env, cwd=ROOT)
        if r.returncode != 0:
            return r.returncode
        rep = subprocess.run(
            [perf, "report", "-i", data, "--no-children", "--sort", "symbol", "-g", "none", "--stdio"],
            capture_output=True,
            text=True,
        )
    rows = []
    for line in rep.stdout.splitlines():
        m = re.match(r"\s*([0-9.]+)%\s+\[\.\]\s+(.*\S)", line)
        if m:  # perf pads the symbol column with the empty columns of the other sort keys
            rows.append((float(m.group(1)), re.sub(r"(\s+-)+\s*$", "", m.group(2))))
    physics = sum(p for p, name in rows if name.startswith("crane_env."))
    print(f"self time by function, {args.env}, random actions (share of all samples):")
    for p, name in rows[: args.top]:
        print(f"{p:6.2f} %  {name}")
    print(f"all crane_env compiled functions: {physics:.1f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
