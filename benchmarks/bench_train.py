"""train.py end to end: its wall time on defaults against the same training on SubprocVecEnv.

Each run is ``python train.py --env ENV --timesteps N --eval-freq 0 --checkpoint-freq 0`` in a
subprocess (``--evals``: with train.py's default evaluations and checkpoints), its
``wall_time_s`` read from the run's ``summary.json`` (the training alone: no import, compile or
save). Three ways, back to back, their order reversed every repeat:

- ``batched`` -- train.py's default: the yml's ``n_envs`` (8 for PPO) in the batched env, the
  physics on as many threads as the process may use CPUs;
- ``subproc`` -- ``--vec-env subproc``: SubprocVecEnv with the yml's ``n_envs`` capped at those
  CPUs (train.py's default before the batched env, issue 17's baseline);
- ``subproc, same envs`` -- ``--vec-env subproc --n-envs 8``: the batched env's env count.

The same hyperparameters in all three (PPO's gradient steps per timestep, ``n_epochs /
batch_size``, do not depend on the env count; a rollout holds ``n_envs * n_steps`` steps).

Run from the repository root::

    python benchmarks/bench_train.py                 # CraneRecover-v1, 16,384 steps, 2 repeats: ~4 min
    python benchmarks/bench_train.py --evals --timesteps 40960 --repeats 1   # with evaluations
    python benchmarks/bench_train.py --quick         # smoke test (figures meaningless)
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

#: name -> extra train.py arguments
MODES = {
    "batched": [],
    "subproc": ["--vec-env", "subproc"],
    "subproc, same envs": ["--vec-env", "subproc", "--n-envs", "8"],
}


def train_wall(
    env_id: str, timesteps: int, extra: list[str], out: str, hyper: list[str], evals: bool = False
) -> tuple[float, int]:
    """One train.py run: (its training wall time in s, its env count). ``evals``: train.py's
    default evaluations and checkpoints, else none."""
    cmd = [sys.executable, str(ROOT / "train.py"), "--env", env_id, "--timesteps", str(timesteps)]
    if not evals:
        cmd += ["--eval-freq", "0", "--checkpoint-freq", "0"]
    cmd += ["--no-progress", "--out", out, *extra]
    if hyper:
        cmd += ["--hyperparams", *hyper]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=3600)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{r.stderr[-3000:]}")
    run_dir = next(line.split(": ", 1)[1] for line in r.stdout.splitlines() if line.startswith("run folder: "))
    summary = json.loads((Path(run_dir) / "summary.json").read_text())
    return float(summary["wall_time_s"]), int(summary["n_envs"])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default="CraneRecover-v1")
    ap.add_argument("--timesteps", type=int, default=None, help="steps per run (default 16384; 512 with --quick)")
    ap.add_argument("--repeats", type=int, default=None, help="runs per way (default 2; 1 with --quick)")
    ap.add_argument("--quick", action="store_true", help="few steps, small rollouts (smoke test)")
    ap.add_argument(
        "--evals",
        action="store_true",
        help="keep train.py's default evaluations (10 held-out episodes every 10,000 steps) and checkpoints",
    )
    args = ap.parse_args(argv)
    steps = (512 if args.quick else 16384) if args.timesteps is None else args.timesteps
    repeats = (1 if args.quick else 2) if args.repeats is None else args.repeats
    if steps < 1 or repeats < 1:
        ap.error("--timesteps and --repeats must be >= 1")
    hyper = ["n_steps:32", "batch_size:32", "n_epochs:1"] if args.quick else []
    walls: dict[str, list[float]] = {m: [] for m in MODES}
    envs: dict[str, int] = {}
    with tempfile.TemporaryDirectory(prefix="bench-train-") as out:
        for r in range(repeats):
            for mode in list(MODES) if r % 2 == 0 else list(MODES)[::-1]:
                wall, envs[mode] = train_wall(args.env, steps, MODES[mode], out, hyper, args.evals)
                walls[mode].append(wall)
    what = "default evaluations and checkpoints" if args.evals else "no evaluations or checkpoints"
    print(f"train.py --env {args.env} --timesteps {steps}, {what}, {repeats} run(s) a way")
    for mode in MODES:
        print(f"{mode}, {envs[mode]} envs (s): {np.median(walls[mode]):.2f}")
        print(f"{mode}, {envs[mode]} envs (timesteps/s): {steps / np.median(walls[mode]):.1f}")
    for mode in ("subproc", "subproc, same envs"):
        ratios = [s / b for s, b in zip(walls[mode], walls["batched"], strict=True)]
        print(f"train.py speed, batched / {mode}: {np.median(ratios):.2f}")
        if repeats > 1:
            print(f"train.py speed, batched / {mode}, min-max over {repeats}: {min(ratios):.2f}-{max(ratios):.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
