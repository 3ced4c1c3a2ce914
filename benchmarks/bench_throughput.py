"""Throughput for RL, side by side in one run: env steps per second of one env, the batched
vector env (2 envs on 1 and 2 threads, 8 and 32 envs on 2), SB3's SubprocVecEnv, Gymnasium's Hopper-v5 (when mujoco is
installed: ``pip install -e ".[bench]"``), and PPO training end to end with the batched env
against SubprocVecEnv (2 envs each, 8 envs each, and the batched env's 8 against SubprocVecEnv's 2:
train.py's default now and before the batched env); plus where an env step's time goes under the action sequences RL
produces.

Run from the repository root::

    python benchmarks/bench_throughput.py            # a few minutes (3 repeats of every pair)
    python benchmarks/bench_throughput.py --quick    # smoke test (figures meaningless)
    python benchmarks/bench_throughput.py --json out/throughput.json

Every figure is measured in this process, one after the other, on the same machine, and
printed as ``name: value``; each vector env's ratio is against one env doing the same work
(the same action streams from the same seeds, hence the same trajectories) in the same run. Nothing is pinned:
the batched env and SubprocVecEnv may use every core this process may use (``os.sched_getaffinity``).

Action sequences (the ``breakdown`` lines, CraneRecover-v0, one env): ``random`` (uniform in
[-1, 1] every step), ``smooth`` (an Ornstein-Uhlenbeck process, what a trained Gaussian policy
looks like), ``bang-bang`` (each lever at -1 or +1, switched at random every 0.5 s on average),
``held`` (constant levers per episode). For each: microseconds per env step in the physics
(``Simulator.control``), in the rest of the env step (observation, reward, info, checks) and in
the resets (the scenario's sampling and statics, Python, spread over the steps; with the mean
reset in ms and the steps per episode), the physics steps and the integrator's event substeps
per control step.

``physics of 2 envs in turns / one after the other``: the compiled physics alone of two envs
stepped in turns, as the batched env on one thread does, against one after the other, as one env
doing the same work does (:func:`interleaved_physics`): whether switching simulators costs
anything by itself. ``physics alone, 8 envs, 2 threads / 1 thread`` (:func:`threaded_physics`):
the compiled physics of 8 envs on two threads against one, nothing else in the step, each
thread running its half through all the control steps (free-running): the ceiling of two
threads. ``physics alone, 8 (32) envs, 2 threads in lockstep / 1 thread`` (:func:`lockstep_physics`):
the same physics on the batched env's scheduler, every env's control step done before the next
one starts, as a vector env's step must: the ceiling of the batched env, below the free-running
one by what the wait at the end of each step costs.

``busy share of the threads`` (the batched env on 2 threads, and the lockstep physics): the
threads' CPU time over twice the wall time, median over the repeats. The host's load moves a
run's CPU and wall time together, so this share moves far less than steps per second or the
ratios do: it says how much of the two cores the batched env leaves idle (each step's wait for
its last job, the threads' hand-overs, the GIL, the calling thread's part alone), and the
lockstep physics' share is its ceiling.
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
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import crane_env  # noqa: E402, F401  (registers the ids)

ENV_ID = "CraneRecover-v0"


def _actions(kind: str, n: int, dim: int, rng: np.random.Generator, dt: float = 0.1) -> np.ndarray:
    a = np.zeros((n, dim))
    if kind == "random":
        a[:, :4] = rng.uniform(-1, 1, (n, 4))
    elif kind == "smooth":
        theta, sigma = 1.0, 0.6
        x = np.zeros(4)
        for k in range(n):
            x += -theta * x * dt + sigma * math.sqrt(2 * theta * dt) * rng.standard_normal(4)
            a[k, :4] = np.clip(x, -1, 1)
    elif kind == "bang-bang":
        x = rng.choice([-1.0, 1.0], 4)
        for k in range(n):
            flip = rng.random(4) < dt / 0.5
            x[flip] *= -1
            a[k, :4] = x
    elif kind == "held":
        a[:, :4] = rng.uniform(-1, 1, 4)
    else:
        raise ValueError(kind)
    if dim == 5:
        a[:, 4] = -1.0  # keep the payload: the same physics for every sequence
    return a.astype(np.float32)


def one_env(n_steps: int, seed: int = 0) -> float:
    """Env steps per second of one gym.make env under uniform random actions."""
    import gymnasium as gym

    env = gym.make(ENV_ID)
    rng = np.random.default_rng(seed)
    acts = _actions("random", n_steps, env.action_space.shape[0], rng)
    env.reset(seed=seed)
    env.step(acts[0])
    t0 = time.perf_counter()
    for a in acts:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return n_steps / (time.perf_counter() - t0)


def _streams(num_envs: int, steps: int, dim: int, seed: int) -> np.ndarray:
    """(steps, num_envs, dim) random actions: stream i from its own generator (seed + i)."""
    return np.stack([_actions("random", steps, dim, np.random.default_rng(seed + i)) for i in range(num_envs)], axis=1)


def same_work(acts: np.ndarray, autoreset: str, seed: int = 0) -> float:
    """Steps per second of ONE env doing exactly the work of a vector env on ``acts``
    (steps, num_envs, dim): stream i from ``reset(seed=seed + i)``, one after the other, resets
    as the vector env does them (``"next"``: Gymnasium's next-step autoreset, the row after the
    end is the reset; ``"same"``: SB3's, reset within the step), every row counted as the
    vector env counts it. The sub-envs are bit-identical to this env, so the trajectories, and
    the physics done, are the same: the ratio of the two is the vector env's gain alone."""
    import gymnasium as gym

    env = gym.make(ENV_ID)
    env.reset(seed=seed)
    env.step(acts[0, 0])
    wall = 0.0
    for i in range(acts.shape[1]):
        env.reset(seed=seed + i)  # the vector envs' first resets are outside their timing too
        t0 = time.perf_counter()
        pending = False
        for a in acts[:, i]:
            if pending:
                env.reset()
                pending = False
                continue
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                if autoreset == "next":
                    pending = True
                else:
                    env.reset()
        wall += time.perf_counter() - t0
    return acts.shape[0] * acts.shape[1] / wall


def _time_vec(venv, acts: np.ndarray, reset, busy: list | None = None) -> float:
    """Steps per second (all envs together) of a vector env on ``acts`` (steps, envs, dim); with
    ``busy`` (a list; the batched env only) its threads' busy share of the run appended to it
    (:func:`batched`)."""
    reset()
    c0 = _threads_cpu(venv._core) if busy is not None else 0.0
    t0 = time.perf_counter()
    for a in acts:
        venv.step(a)
    wall = time.perf_counter() - t0
    if busy is not None:
        busy.append((_threads_cpu(venv._core) - c0) / (venv.n_threads * wall))
    venv.close()
    return acts.shape[0] * acts.shape[1] / wall


def _threads_cpu(core) -> float:
    """CPU seconds used so far by the calling thread and by a batched core's pool thread (cores
    of at most 2 threads: one pool thread, so the probe runs on it)."""
    if core._pool is not None and core.n_threads > 2:
        raise ValueError("_threads_cpu reads one pool thread: n_threads must be 1 or 2")
    other = core._pool.submit(time.thread_time).result() if core._pool is not None else 0.0
    return time.thread_time() + other


def batched(acts: np.ndarray, threads: int, seed: int = 0, busy: list | None = None) -> float:
    """Env steps per second (all envs together) of the batched Gymnasium vector env. With
    ``busy`` (a list), the threads' busy share of the run is appended to it: their CPU time over
    ``threads`` x the wall time (1 where no thread ever waits; the idle rest is the wait at the end
    of each step, the hand-overs and the GIL). Unlike steps per second it hardly moves with the
    host's speed, which moves both CPU and wall time."""
    from crane_env.envs.vector import CraneVectorEnv

    venv = CraneVectorEnv(ENV_ID, num_envs=acts.shape[1], n_threads=threads)
    return _time_vec(venv, acts, lambda: venv.reset(seed=seed), busy)


def subproc(acts: np.ndarray, seed: int = 0) -> float:
    """Env steps per second of SB3's SubprocVecEnv (one process per env, forkserver)."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    venv = make_vec_env(f"crane_env:{ENV_ID}", n_envs=acts.shape[1], seed=seed, vec_env_cls=SubprocVecEnv)
    venv.reset()
    venv.step(acts[0])  # the workers' first step (compiled code loaded) before the timing
    venv.seed(seed)
    return _time_vec(venv, acts, venv.reset)


def _physics_start(num_sims: int, n_controls: int, seed: int):
    """(start simulators, frame skip, random valve voltages (n_controls, num_sims, 4)) of
    ``num_sims`` CraneRecover-v0 envs reset to seeds ``seed + i``: the physics-only benchmarks' input."""
    import copy

    import gymnasium as gym

    envs = [gym.make(ENV_ID).unwrapped for _ in range(num_sims)]
    for i, e in enumerate(envs):
        e.reset(seed=seed + i)
    volts = np.random.default_rng(seed).uniform(-1, 1, (n_controls, num_sims, 4))
    return [copy.deepcopy(e.sim) for e in envs], envs[0].frame_skip, volts


def _paired_ratios(run, fast, slow, repeats: int, mismatch: str) -> tuple[float, float, float]:
    """Throughput of ``run(fast)`` over ``run(slow)`` (``run(arg) -> (seconds, simulators)``):
    median and min-max over ``repeats`` back-to-back pairs, the order swapped every repeat,
    after checking both end in bit-identical states (else RuntimeError ``mismatch``)."""
    _, a = run(fast)
    _, b = run(slow)
    if not all(np.array_equal(x.x, y.x) for x, y in zip(a, b, strict=True)):
        raise RuntimeError(mismatch)
    ratios = []
    for r in range(repeats):
        t = {}
        for arg in (fast, slow) if r % 2 == 0 else (slow, fast):
            t[arg] = run(arg)[0]
        ratios.append(t[slow] / t[fast])
    return float(np.median(ratios)), min(ratios), max(ratios)


def interleaved_physics(n_controls: int, repeats: int, seed: int = 0) -> tuple[float, float, float]:
    """The physics alone of two envs (``Simulator.control``, CraneRecover-v0's random valve
    voltages), stepped in turns (as the batched env on one thread steps them) against one after
    the other (as one env doing the same work does), from the same states: throughput in turns /
    one after the other, median and min-max over ``repeats`` back-to-back pairs (order swapped
    every repeat). The end states are checked bit-identical. 1.00 says the turns cost nothing:
    no cache or predictor penalty from switching simulators."""
    import copy

    start, fs, volts = _physics_start(2, n_controls, seed)

    def run(turns: bool):
        sims = [copy.deepcopy(s) for s in start]
        t0 = time.perf_counter()
        if turns:
            for k in range(n_controls):
                for i in range(2):
                    sims[i].control(volts[k, i], fs)
        else:
            for i in range(2):
                for k in range(n_controls):
                    sims[i].control(volts[k, i], fs)
        return time.perf_counter() - t0, sims

    return _paired_ratios(run, True, False, repeats, "interleaved_physics: the two orders ended in different states")


def threaded_physics(n_controls: int, repeats: int, num_sims: int = 8, seed: int = 0) -> tuple[float, float, float]:
    """The physics alone of ``num_sims`` envs (``Simulator.control``, random valve voltages) on
    two threads, each stepping its half, against one thread stepping all: the ceiling of the
    batched env's threads with no Python around the physics (nothing else in the step, no
    resets). Median and min-max over ``repeats`` back-to-back pairs; the end states are checked
    bit-identical."""
    import copy
    from concurrent.futures import ThreadPoolExecutor

    start, fs, volts = _physics_start(num_sims, n_controls, seed)

    def steps(sims, idx):
        for k in range(n_controls):
            for i in idx:
                sims[i].control(volts[k, i], fs)

    with ThreadPoolExecutor(1) as pool:

        def run(threads: int):
            sims = [copy.deepcopy(x) for x in start]
            t0 = time.perf_counter()
            if threads == 1:
                steps(sims, range(num_sims))
            else:
                f = pool.submit(steps, sims, range(1, num_sims, 2))
                steps(sims, range(0, num_sims, 2))
                f.result()
            return time.perf_counter() - t0, sims

        return _paired_ratios(run, 2, 1, repeats, "threaded_physics: one and two threads ended in different states")


def lockstep_physics(
    n_controls: int, repeats: int, num_sims: int = 8, seed: int = 0, busy: list | None = None
) -> tuple[float, float, float]:
    """The physics alone of ``num_sims`` envs on two threads in lockstep, as the batched env
    steps them: every control step one job per env (its ``Simulator.control``) on the batched
    env's own scheduler (``_BatchCore.run_jobs``: each thread takes the next env as it finishes
    its last), all of them done before the next control step starts; against one thread
    stepping all. Below :func:`threaded_physics`'s free-running threads by what the wait at the
    end of each control step costs (the last job's tail, the threads' hand-offs): the ceiling of
    a vector env, whose step returns every env's result, with no Python around the physics.
    Median and min-max over ``repeats`` back-to-back pairs; the end states are checked
    bit-identical. With ``busy`` (a list), each two-thread run's busy share of the threads
    (:func:`batched`) is appended to it."""
    import copy
    import functools

    from crane_env.envs.vector import _BatchCore

    start, fs, volts = _physics_start(num_sims, n_controls, seed)
    core = _BatchCore(ENV_ID, 2, 2, None)  # its scheduler only: the jobs step the simulators above
    try:

        def run(threads: int):
            sims = [copy.deepcopy(x) for x in start]
            c0 = _threads_cpu(core)
            t0 = time.perf_counter()
            if threads == 1:
                for i in range(num_sims):
                    for k in range(n_controls):
                        sims[i].control(volts[k, i], fs)
            else:
                for k in range(n_controls):
                    core.run_jobs([functools.partial(sims[i].control, volts[k, i], fs) for i in range(num_sims)])
            wall = time.perf_counter() - t0
            if busy is not None and threads == 2:
                busy.append((_threads_cpu(core) - c0) / (2 * wall))
            return wall, sims

        return _paired_ratios(run, 2, 1, repeats, "lockstep_physics: one and two threads ended in different states")
    finally:
        core.close()


def hopper(n_steps: int, seed: int = 0) -> float | None:
    """Env steps per second of Gymnasium's Hopper-v5 under random actions (None without mujoco)."""
    import gymnasium as gym

    try:
        env = gym.make("Hopper-v5")
    except Exception:  # mujoco not installed
        return None
    env.reset(seed=seed)
    env.action_space.seed(seed)
    acts = [env.action_space.sample() for _ in range(n_steps)]
    t0 = time.perf_counter()
    for a in acts:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return n_steps / (time.perf_counter() - t0)


def ppo(total: int, kind: str, num_envs: int = 2, seed: int = 0) -> float:
    """PPO training steps per second end to end (SB3 PPO, MlpPolicy, n_steps 256 per env)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    from crane_env.envs.vector import CraneSB3VecEnv

    torch.set_num_threads(1)
    if kind == "batched":
        venv = CraneSB3VecEnv(ENV_ID, num_envs=num_envs)
        venv.seed(seed)
    else:
        venv = make_vec_env(f"crane_env:{ENV_ID}", n_envs=num_envs, seed=seed, vec_env_cls=SubprocVecEnv)
    model = PPO("MlpPolicy", venv, n_steps=256, batch_size=128, n_epochs=4, seed=seed, device="cpu", verbose=0)
    model.learn(256 * num_envs)  # warm: compile, first rollout
    t0 = time.perf_counter()
    model.learn(total, reset_num_timesteps=False)
    wall = time.perf_counter() - t0
    venv.close()
    return total / wall


def breakdown(n_steps: int, seed: int = 0) -> dict[str, dict[str, float]]:
    """Per action sequence: us per env step in the physics, in the rest of the step and in the
    resets (spread over the steps; with the mean reset and episode length, episodes ended by
    termination or at 300 steps), physics steps and event substeps per control step (from the
    integrator's counters)."""
    import gymnasium as gym

    from crane_env.physics.state import EVENT_COUNTS

    out = {}
    for kind in ("random", "smooth", "bang-bang", "held"):
        env = gym.make(ENV_ID).unwrapped
        rng = np.random.default_rng(seed)
        dim = env.action_space.shape[0]
        acts = _actions(kind, n_steps, dim, rng)
        env.reset(seed=seed)
        sim = env.sim
        t_phys = t_rest = t_reset = 0.0
        counts = np.zeros(len(EVENT_COUNTS))
        ep_len = episodes = 0
        for a in acts:
            if kind == "held" and ep_len == 0:
                a_held = _actions("held", 1, dim, rng)[0]
            t0 = time.perf_counter()
            act = a_held if kind == "held" else a
            a_c, rel, run = env._begin_step(act)
            t1 = time.perf_counter()
            before = sim.event_counts.copy()
            if run:
                sim.control(env._volts, env.frame_skip)
            t2 = time.perf_counter()
            counts += sim.event_counts - before
            _, _, term, _, _ = env._finish_step(a_c, rel)
            t3 = time.perf_counter()
            t_phys += t2 - t1
            t_rest += (t1 - t0) + (t3 - t2)
            ep_len += 1
            if term or ep_len >= 300:
                t4 = time.perf_counter()
                env.reset()
                t_reset += time.perf_counter() - t4
                ep_len = 0
                episodes += 1
        row = {"physics us/step": 1e6 * t_phys / n_steps, "env rest us/step": 1e6 * t_rest / n_steps}
        # the resets (scenario sampling and the statics, Python) spread over the steps
        row["reset us/step"] = 1e6 * t_reset / n_steps
        row["reset ms"] = 1e3 * t_reset / max(episodes, 1)
        row["steps per episode"] = n_steps / max(episodes, 1)
        for name, c in zip(EVENT_COUNTS, counts, strict=True):
            row[f"{name} per control step"] = c / n_steps
        out[kind] = row
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="few steps (smoke test)")
    ap.add_argument("--steps", type=int, default=None, help="env steps per figure")
    ap.add_argument("--ppo-steps", type=int, default=None, help="PPO timesteps per figure")
    ap.add_argument("--no-ppo", action="store_true", help="skip the PPO figures")
    ap.add_argument("--repeats", type=int, default=None, help="pairs per ratio (default 3; 1 with --quick)")
    ap.add_argument("--json", metavar="PATH")
    args = ap.parse_args(argv)
    n = (60 if args.quick else 3000) if args.steps is None else args.steps
    n_ppo = (512 if args.quick else 8192) if args.ppo_steps is None else args.ppo_steps
    args.repeats = (1 if args.quick else 3) if args.repeats is None else args.repeats
    if n < 32 or n_ppo < 1:
        ap.error(f"--steps must be >= 32 (a step for each of 32 envs) and --ppo-steps >= 1, got {n}, {n_ppo}")
    if args.repeats < 1:
        ap.error("--repeats must be >= 1")
    fig: dict[str, float] = {}

    def put(name, value, unit=""):
        fig[name] = value
        print(f"{name}: {value:.2f}{unit}" if isinstance(value, float) else f"{name}: {value}", flush=True)

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    put("usable cores", cores)
    base = one_env(n)
    put("one env (steps/s)", base)
    # each vector figure against one env doing the same work (same trajectories): the ratio
    configs = [(2, 1, "batched"), (2, 2, "batched"), (8, 2, "batched"), (32, 2, "batched"), (2, None, "subproc")]
    # each pair (vector env, one env on the same work) measured back to back, its order swapped
    # every repeat; the medians and the spread over the repeats are printed (the host is shared:
    # a single pair can be off by half)
    dim = 5 if "Recover" in ENV_ID else 4
    for k, threads, kind in configs:
        acts = _streams(k, max(1, n // k), dim, 0)
        name = f"batched, {k} envs, {threads} thread(s)" if kind == "batched" else f"SubprocVecEnv, {k} envs"
        vs, ratios, busy = [], [], []
        for r in range(args.repeats):
            pair = []
            for which in ("ref", "vec") if r % 2 == 0 else ("vec", "ref"):
                if which == "ref":
                    pair.append(("ref", same_work(acts, "next" if kind == "batched" else "same")))
                else:
                    pair.append(("vec", batched(acts, threads, busy=busy) if kind == "batched" else subproc(acts)))
            d = dict(pair)
            vs.append(d["vec"])
            ratios.append(d["vec"] / d["ref"])
        put(f"{name} (steps/s)", float(np.median(vs)))
        put(f"{name} / one env, same work", float(np.median(ratios)))
        if args.repeats > 1:
            print(f"{name} / one env, same work, min-max over {args.repeats}: {min(ratios):.2f}-{max(ratios):.2f}")
        if busy and threads == 2:
            put(f"{name}, busy share of the threads", float(np.median(busy)))
    med, lo, hi = interleaved_physics(max(20, n // 10), max(3, args.repeats))
    put("physics of 2 envs in turns / one after the other", med)
    print(f"physics of 2 envs in turns / one after the other, min-max: {lo:.2f}-{hi:.2f}")
    med, lo, hi = threaded_physics(max(10, n // 20), max(3, args.repeats))
    put("physics alone, 8 envs, 2 threads / 1 thread", med)
    print(f"physics alone, 8 envs, 2 threads / 1 thread, min-max: {lo:.2f}-{hi:.2f}")
    for k in (8, 32):  # the same physics in all as threaded_physics's
        name = f"physics alone, {k} envs, 2 threads in lockstep / 1 thread"
        busy = []
        med, lo, hi = lockstep_physics(max(10, n * 8 // (20 * k)), max(3, args.repeats), num_sims=k, busy=busy)
        put(name, med)
        print(f"{name}, min-max: {lo:.2f}-{hi:.2f}")
        put(f"physics alone, {k} envs, 2 threads in lockstep, busy share of the threads", float(np.median(busy)))
    h = hopper(n)
    if h is None:
        print("Hopper-v5: mujoco not installed (pip install -e '.[bench]')")
    else:
        put("Hopper-v5 (steps/s)", h)
        put("one crane env / Hopper-v5 (per env step)", base / h)
        put("one crane env / Hopper-v5 (per simulated second: 0.1 s against 0.008 s a step)", base * 0.1 / (h * 0.008))
    if not args.no_ppo:
        # the same PPO (n_steps 256 an env, batch 128: the gradient steps per timestep do not depend
        # on the env count) on 2 and on 8 envs (the yml's n_envs, train.py's default with the
        # batched env); SubprocVecEnv on 2 envs is train.py's default before the batched env
        runs = [("batched", 2), ("subproc", 2), ("batched", 8), ("subproc", 8)]
        tps: dict[tuple[str, int], list[float]] = {r: [] for r in runs}
        for r in range(args.repeats):
            for kind, k in runs if r % 2 == 0 else runs[::-1]:
                tps[kind, k].append(ppo(n_ppo, kind, num_envs=k))
        for kind, k in runs:
            name = "batched" if kind == "batched" else "SubprocVecEnv"
            put(f"PPO, {name} {k} envs (timesteps/s)", float(np.median(tps[kind, k])))
        for label, a, b in (
            ("PPO batched / SubprocVecEnv, 2 envs", ("batched", 2), ("subproc", 2)),
            ("PPO batched / SubprocVecEnv, 8 envs", ("batched", 8), ("subproc", 8)),
            (
                "PPO batched 8 envs / SubprocVecEnv 2 envs (train.py's default now / before)",
                ("batched", 8),
                ("subproc", 2),
            ),
        ):
            ratios = [x / y for x, y in zip(tps[a], tps[b], strict=True)]
            put(label, float(np.median(ratios)))
            if args.repeats > 1:
                print(f"{label}, min-max over {args.repeats}: {min(ratios):.2f}-{max(ratios):.2f}")
    for kind, row in breakdown(max(30, n // 3)).items():
        for k, v in row.items():
            put(f"breakdown {kind}: {k}", float(v))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(fig, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
