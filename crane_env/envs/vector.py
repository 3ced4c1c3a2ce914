"""Batched vector environments: N crane envs in one process, their physics stepped in parallel.

Each control step checks the batch of actions at once (their shape, real numbers, finite: a bad
action raises before any env moves), then runs one job per env on ``n_threads`` threads, each
thread taking the next env as it finishes its last: the env's action (clipping, a release), its
control period (one compiled call, :meth:`Simulator.control
<crane_env.physics.Simulator.control>`, compiled ``nogil``), its observation, reward and info,
its row of the batch's buffers (and of the Gymnasium face's batched infos), and its reset where
one is due (Python). The physics releases the GIL, so one thread's Python (a reset's statics
above all: 3-17 ms against 0.25-0.7 ms of physics a step) runs beside the other threads'
physics, with no pickling and no inter-process traffic, and what the calling thread does alone
between the jobs is a few array allocations. The steps are taken longest first (each env's
length guessed from its physics in its last step), so the step's last job ends soon after the
other threads' last, and the resets one at a time while a step is left to take. With no more
envs than threads (nothing to overlap the Python with) the threads run the physics only and the
calling thread the rest, which hands the GIL over less often. Each sub-env is the same
:class:`~crane_env.envs.crane.CraneEnv` as ``gym.make`` gives, seeded ``seed + i``, and a job
touches its own env only, so env ``i`` of a batch follows the single env with that seed bit for
bit, whichever thread ran it.

Two faces over one core:

- :class:`CraneVectorEnv`, a Gymnasium :class:`gymnasium.vector.VectorEnv` with Gymnasium 1.x
  next-step autoreset (the step after an episode ends returns the reset observation, reward 0);
- :class:`CraneSB3VecEnv`, a stable-baselines3 ``VecEnv`` (reset at once on done, the last
  observation in ``info["terminal_observation"]``, ``info["TimeLimit.truncated"]``).

Every crane id registers :func:`vector_entry_point`, so ``gym.make_vec(id, num_envs)`` builds
:class:`CraneVectorEnv` (``vectorization_mode="sync"`` gives Gymnasium's SyncVectorEnv).

>>> import gymnasium as gym
>>> envs = gym.make_vec("CraneRecover-v0", num_envs=4, n_threads=2)
>>> obs, infos = envs.reset(seed=0)
>>> obs, rewards, terminated, truncated, infos = envs.step(envs.action_space.sample())
"""

from __future__ import annotations

import functools
import numbers
import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
from gymnasium.error import ClosedEnvironmentError
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from crane_env.envs.crane import CraneEnv
from crane_env.registration import ENV_SPECS


def default_threads() -> int:
    """Threads for the physics: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


def _positive_int(name: str, v) -> int:
    """int(v) for an integer >= 1 (not a bool), else ValueError naming the argument."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)) or v < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
    return int(v)


def _check_actions(actions, n: int, space, rows: list[int] | None = None) -> np.ndarray:
    """The batch of actions as an array of shape (n,) + the single action's, real numbers (an
    object array of them as the single env takes it), finite in ``rows`` (None: every row; a
    next-step autoreset ignores the resetting envs' rows, as Gymnasium's own vector envs do),
    else ValueError (before any env moves: a bad row found by its env's step would come after
    the rows before it had set their valves or dropped a load)."""
    a = np.asarray(actions)
    if a.shape != (n,) + space.shape:
        raise ValueError(f"actions must have shape {(n,) + space.shape} ({n} rows, one per env), got {a.shape}")
    if a.dtype.kind == "O" and all(isinstance(x, numbers.Real) for x in a.flat):
        try:
            a = a.astype(np.float64)
        except OverflowError:  # an int past the float range
            raise ValueError(f"actions must be real numbers within the float range, got {actions!r}") from None
    if a.dtype.kind not in "biuf":
        raise ValueError(f"actions must be real numbers, got {actions!r}")
    if not np.isfinite(a if rows is None else a[rows]).all():
        raise ValueError(f"actions must be finite, got {actions!r}")
    return a


class _BatchCore:
    """The N envs, their step counters and the thread pool (shared by both faces)."""

    def __init__(self, env_id: str, num_envs: int, n_threads: int | None, env_kwargs: dict | None):
        if isinstance(env_id, str) and env_id.startswith("crane_env:"):
            env_id = env_id.split(":", 1)[1]
        if not isinstance(env_id, str) or env_id not in ENV_SPECS:
            raise ValueError(f"env_id must be one of {tuple(ENV_SPECS)}, got {env_id!r}")
        n = _positive_int("num_envs", num_envs)
        task, max_steps, version = ENV_SPECS[env_id]
        kw = dict(env_kwargs or {})
        if "task" in kw or "version" in kw:
            raise ValueError("env_kwargs must not set task or version: they follow env_id")
        if kw.get("render_mode") == "human":
            raise ValueError("render_mode='human' is the single env's live viewer; the batched env renders 'rgb_array'")
        self.max_episode_steps = _positive_int("max_episode_steps", kw.pop("max_episode_steps", max_steps))
        self.env_id = env_id
        self.envs = [CraneEnv(task=task, version=version, **kw) for _ in range(n)]
        self.n_threads = min(n, default_threads() if n_threads is None else _positive_int("n_threads", n_threads))
        # the calling thread takes jobs too, the pool's n_threads - 1 the others
        self._pool = ThreadPoolExecutor(self.n_threads - 1) if self.n_threads > 1 else None
        self.elapsed = np.zeros(n, dtype=np.int64)
        #: each env's physics time in its last step (s), the jobs' order in the next (step_envs)
        self.cost = np.zeros(n)
        #: a list to record run_jobs' times in (benchmarks/bench_batched_waits.py), or None: per
        #: call with more jobs than threads, a dict of perf_counter times ("submitted",
        #: "returned", and each thread's "<who> start" / "<who> end", who "caller" or "pool j")
        self.trace: list | None = None
        self.first = self.envs[0]
        self.closed = False

    def _check_open(self) -> None:
        if self.closed:
            raise ClosedEnvironmentError("the batched env is closed: make a new one")

    def reset_one(self, i: int, seed: int | None, options: dict | None):
        self._check_open()
        self.elapsed[i] = 0
        return self.envs[i].reset(seed=seed, options=options)

    def run_jobs(self, jobs: list, heavy: frozenset = frozenset()) -> list:
        """Run ``jobs`` (callables, one per env) on the threads, each thread taking the next job
        when it is done with its last; their results in order. A job's compiled physics
        releases the GIL, so one thread's Python (an observation, a reset's statics) runs
        beside the other threads' physics. The jobs whose indices are in ``heavy`` (resets:
        milliseconds of Python holding the GIL) run one at a time where a light job is left to
        take instead: two at once would only take turns with the GIL while the other threads'
        physics waits on both to hand it back. Every job touches its own env only: the results
        do not depend on which thread ran which job, nor on the order."""
        n = len(jobs)
        results: list = [None] * n
        if self._pool is None or n <= 1:
            for k in range(n):
                results[k] = jobs[k]()
            return results
        if n <= self.n_threads:
            # a job per thread: each its own (this thread the first), none taken from another
            futures = [self._pool.submit(j) for j in jobs[1:]]
            try:
                results[0] = jobs[0]()
            finally:  # never leave a worker stepping an env the caller goes on to use
                for f in futures:
                    f.exception()
            for k, f in enumerate(futures, start=1):
                results[k] = f.result()
            return results
        failed: list[BaseException] = []
        traced = self.trace is not None
        marks: dict[str, float] = {}
        lock = threading.Lock()
        pending = list(range(n))  # the jobs not taken yet, in order
        running = [0]  # heavy jobs running now

        def take() -> int:
            # the next job, or the next light one while a heavy one runs (two resets at once
            # would only take turns with the GIL, the pool thread's physics waiting on both)
            with lock:
                if not pending:
                    return -1
                pos = 0
                if running[0] and heavy:
                    pos = next((p for p, k in enumerate(pending) if k not in heavy), 0)
                k = pending.pop(pos)
                if k in heavy:
                    running[0] += 1
                return k

        def worker(who: str) -> None:
            if traced:
                marks[f"{who} start"] = time.perf_counter()
            try:
                while not failed:
                    k = take()
                    if k < 0:
                        return
                    try:
                        results[k] = jobs[k]()
                    except BaseException as exc:  # stop the others, re-raised below
                        failed.append(exc)
                        raise
                    finally:
                        if k in heavy:
                            with lock:
                                running[0] -= 1
            finally:
                if traced:
                    marks[f"{who} end"] = time.perf_counter()

        t0 = time.perf_counter() if traced else 0.0
        futures = [self._pool.submit(worker, f"pool {j}") for j in range(self.n_threads - 1)]  # n > n_threads here
        try:
            worker("caller")
        finally:  # never leave a worker stepping an env the caller goes on to use
            for f in futures:
                f.exception()
        if traced:
            marks["submitted"], marks["returned"] = t0, time.perf_counter()
            self.trace.append(marks)
        if failed:
            raise failed[0]
        return results

    def step_envs(self, idx: list[int], actions: np.ndarray, after=None, extra: list | None = None) -> list:
        """Step the envs ``idx`` (actions row k for env idx[k], checked already by
        :func:`_check_actions`: the shape, real numbers, finite). Every env is checked to have
        been reset first (none moves before), then each env's action, physics, observation,
        reward and info run as one job on the threads (:meth:`run_jobs`). ``after(i,
        result)``, if given, runs in the same job on its result (a reset on done, the batch's
        buffers); ``extra`` jobs (resets) run on the threads beside them, their results first."""
        self._check_open()
        for i in idx:  # every env ready before any moves (a begun step may already drop a load)
            if self.envs[i].scenario is None:
                raise RuntimeError(f"env {i} was never reset: call reset() before step()")
        extra = list(extra or [])
        if len(idx) + len(extra) <= self.n_threads:
            # a job per thread at most: nothing to overlap the Python with but the others'
            # physics, so the threads run the physics only and this thread the rest (fewer
            # hand-offs of the GIL)
            pre = [self.envs[i]._begin_step(actions[k]) for k, i in enumerate(idx)]

            def physics(k: int, i: int) -> None:
                e = self.envs[i]
                if pre[k][2]:
                    e.sim.control(e._volts, e.frame_skip)

            self.run_jobs([functools.partial(physics, k, i) for k, i in enumerate(idx)])
            return [j() for j in extra] + [self._finish(i, pre[k], after) for k, i in enumerate(idx)]

        actions = actions.astype(np.float64, copy=False)
        cost = self.cost

        def job(k: int, i: int):
            # the action's clipping and release in the job too (the batch's actions were
            # checked before any job ran, as _begin_step checks one)
            e = self.envs[i]
            pre = e._apply_action(actions[k])
            if pre[2]:
                t = time.perf_counter()
                e.sim.control(e._volts, e.frame_skip)
                cost[i] = time.perf_counter() - t
            return self._finish(i, pre, after)

        # the steps longest first (the longest-processing-time rule), each env's length guessed
        # from its physics in its last step (an env rocking on its supports stays costly for a
        # while): the short ones left for the end, the step's last job ends soon after the
        # other thread's; the order does not change what any job computes
        order = sorted(range(len(idx)), key=lambda k: -cost[idx[k]])
        steps = [functools.partial(job, k, idx[k]) for k in order]
        if not extra or not steps:
            out = self.run_jobs(extra + steps)
        else:
            # a step first, then the resets, then the other steps: the calling thread takes the
            # first step (its Python short, then its physics without the GIL), so the pool's
            # thread starts at once on a reset (a reset taken first held the GIL the pool's
            # thread needs to start)
            out = self.run_jobs(steps[:1] + extra + steps[1:], heavy=frozenset(range(1, 1 + len(extra))))
            out = out[1 : 1 + len(extra)] + out[:1] + out[1 + len(extra) :]
        ne = len(extra)
        results = out[:ne] + [None] * len(order)
        for j, k in enumerate(order):
            results[ne + k] = out[ne + j]
        return results

    def _finish(self, i: int, pre: tuple, after):
        a, released, _ = pre
        obs, r, term, trunc, info = self.envs[i]._finish_step(a, released)
        self.elapsed[i] += 1
        trunc = bool(trunc or self.elapsed[i] >= self.max_episode_steps)
        out = (obs, r, term, trunc, info)
        return after(i, out) if after is not None else out

    def close(self) -> None:
        self.closed = True
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        for e in self.envs:
            e.close()


def _seeds(seed, n: int) -> list[int | None]:
    if seed is None:
        return [None] * n
    if isinstance(seed, int | np.integer) and not isinstance(seed, bool | np.bool_):
        return [int(seed) + i for i in range(n)]
    if isinstance(seed, str | bytes | dict) or not hasattr(seed, "__len__"):
        raise ValueError(f"seed must be None, an int or {n} seeds (ints or None), got {seed!r}")
    seeds = list(seed)
    if len(seeds) != n:
        raise ValueError(f"seed must be an int or {n} seeds, got {len(seeds)}")
    return seeds


class _InfoRows:
    """The batched infos of a step in which every env steps, filled row by row in the envs' jobs
    (on the threads, beside the other envs' physics) instead of env by env after them.

    The schema is a batched step's (:meth:`CraneVectorEnv._batch_infos`): its keys in order and,
    per key, the kind of value that set its array's dtype (Gymnasium's ``_add_info`` takes it
    from the first env's value: a Python or numpy scalar's type, an array's shape and dtype,
    else objects). A step's infos are batched here only where every env's info has exactly
    those keys in that order and every value that kind, so the arrays, their dtypes and the
    ``_key`` masks (all True) are those the env-by-env batching gives; otherwise
    :meth:`batch` returns None and the caller batches them env by env."""

    def __init__(self, keys: tuple, kinds: tuple, n: int):
        self.keys, self.kinds, self.n = keys, kinds, n
        self._mask_keys = {key: f"_{key}" for key in keys}
        self._cols: list = []
        self._ok = True

    @staticmethod
    def kind(value):
        """The kind of ``value`` that fixes its array (None: batched otherwise, a nested dict)."""
        t = type(value)
        if t in (int, float, bool) or issubclass(t, np.number):
            return t
        if isinstance(value, np.ndarray):
            return (value.shape, value.dtype)
        return None if isinstance(value, dict) else object

    @classmethod
    def of(cls, info: dict, n: int) -> _InfoRows | None:
        """The schema of the first env's ``info`` in a step batched env by env (it fixed the
        dtypes there), or None where these infos are batched otherwise (a nested dict,
        ``final_obs``, a key that could be a mask's)."""
        kinds = tuple(cls.kind(v) for v in info.values())
        if any(k is None for k in kinds) or any(key == "final_obs" or key.startswith("_") for key in info):
            return None
        return cls(tuple(info), kinds, n)

    def start(self) -> _InfoRows:
        """Fresh arrays for a step (the infos returned are the caller's to keep)."""
        n = self.n
        cols = []
        for k in self.kinds:
            if k is object:
                cols.append(np.full(n, fill_value=None, dtype=object))
            elif isinstance(k, tuple):
                cols.append(np.zeros((n, *k[0]), dtype=k[1]))
            else:
                cols.append(np.zeros(n, dtype=k))
        self._cols = cols
        self._ok = True
        return self

    def put(self, i: int, info: dict) -> None:
        """Env i's info into row i (in its job), or mark the step as one to batch env by env."""
        if not self._ok:
            return
        if len(info) != len(self.keys):
            self._ok = False
            return
        kind = self.kind
        for (key, value), skey, k, arr in zip(info.items(), self.keys, self.kinds, self._cols, strict=True):
            if key != skey:
                self._ok = False
                return
            if type(value) is not k:  # a scalar of the schema's type is its kind (most entries)
                vk = kind(value)
                if not (vk is k or vk == k):
                    self._ok = False
                    return
            arr[i] = value

    def batch(self) -> dict | None:
        """The step's batched infos, or None: an env's info did not fit the schema."""
        if not self._ok:
            return None
        out: dict = {}
        masks = np.ones((len(self.keys), self.n), dtype=np.bool_)  # a row each (one allocation)
        for key, arr, mask in zip(self.keys, self._cols, masks, strict=True):
            out[key] = arr
            out[self._mask_keys[key]] = mask
        return out


class CraneVectorEnv(VectorEnv):
    """Gymnasium vector env of ``num_envs`` crane envs, physics on ``n_threads`` threads
    (default: the usable cores). ``env_kwargs`` go to every :class:`CraneEnv` (plus
    ``max_episode_steps``, default the registration's). Infos are batched as Gymnasium's own
    vector envs do (``info[key][i]`` with a ``_key`` mask).

    More envs than threads keep the threads busier: each step waits for its last job, a wait
    that more jobs a step share. On 2 threads, 8 envs kept 0.87-0.88 of the two cores busy and 32
    envs 0.93-0.94 (CraneRecover-v0, random actions; ``benchmarks/bench_throughput.py``'s and
    ``benchmarks/bench_batched_waits.py``'s busy shares, 06:55-07:14 UTC on 2026-12-25); 2 envs
    0.70."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": ["rgb_array"]}

    def __init__(
        self,
        env_id: str = "CraneRecover-v1",
        num_envs: int = 2,
        n_threads: int | None = None,
        env_kwargs: dict[str, Any] | None = None,
    ):
        self._core = _BatchCore(env_id, num_envs, n_threads, env_kwargs)
        first = self._core.first
        self.num_envs = len(self._core.envs)
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(first.observation_space, self.num_envs)
        self.action_space = batch_space(first.action_space, self.num_envs)
        self.spec = None
        # the sub-envs' render mode: rgb_array frames come back as a tuple, one per env (as
        # Gymnasium's own vector envs return them); "human" is the single env's viewer only
        self.render_mode = first.render_mode if first.render_mode == "rgb_array" else None
        # this env's own copy (wrappers append to render_modes), with the sub-envs' frame rate
        fps = first.metadata["render_fps"]
        self.metadata = {**type(self).metadata, "render_modes": ["rgb_array"], "render_fps": fps}
        self._obs = np.zeros((self.num_envs,) + first.observation_space.shape, np.float32)
        self._rewards = np.zeros(self.num_envs)
        self._term = np.zeros(self.num_envs, dtype=bool)
        self._trunc = np.zeros(self.num_envs, dtype=bool)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._info_rows: _InfoRows | None = None  # the step infos' schema, from the first step

    @property
    def envs(self) -> list[CraneEnv]:
        """The sub-envs (CraneEnv instances)."""
        return self._core.envs

    @property
    def n_threads(self) -> int:
        return self._core.n_threads

    def reset(self, *, seed=None, options: dict | None = None):
        """Reset every env, or with ``options["reset_mask"]`` (a bool array, one per env, as
        Gymnasium 1.x's vector envs take it) only the masked ones; the others keep their
        observation and their pending autoreset."""
        seeds = _seeds(seed, self.num_envs)
        mask = None
        if options is not None and "reset_mask" in options:
            options = dict(options)
            mask = np.asarray(options.pop("reset_mask"))
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(
                    f"options['reset_mask'] must be a bool array of shape ({self.num_envs},) with a True, got {mask!r}"
                )
        items = []
        for i, s in enumerate(seeds):
            if mask is not None and not mask[i]:
                continue
            obs, info = self._core.reset_one(i, s, options)
            self._obs[i] = obs
            self._autoreset[i] = self._term[i] = self._trunc[i] = False
            items.append((i, info))
        return self._obs.copy(), self._batch_infos(items)

    def render(self) -> tuple | None:
        """The sub-envs' frames, a tuple of (H, W, 3) uint8 arrays (``render_mode="rgb_array"``
        in ``env_kwargs``); None without a render mode."""
        if self.render_mode is None:
            return None
        return tuple(e.render() for e in self.envs)

    def step(self, actions):
        stepping = [i for i in range(self.num_envs) if not self._autoreset[i]]
        resetting = [i for i in range(self.num_envs) if self._autoreset[i]]
        actions = _check_actions(actions, self.num_envs, self.single_action_space, stepping)
        # a step of every env with the infos of the steps before: their batching in the jobs
        rows = self._info_rows.start() if self._info_rows is not None and not resetting else None

        def after(i: int, out: tuple) -> tuple:
            obs, r, term, trunc, info = out
            self._obs[i] = obs
            self._rewards[i] = r
            self._term[i] = term
            self._trunc[i] = trunc
            if rows is not None:
                rows.put(i, info)
            return out

        # next-step autoreset: the envs that ended last step reset, on the threads beside the others' steps
        resets = [functools.partial(self._core.reset_one, i, None, None) for i in resetting]
        results = self._core.step_envs(stepping, actions[stepping], after=after, extra=resets)
        items = []
        for i, (obs, info) in zip(resetting, results[: len(resetting)], strict=True):
            self._obs[i] = obs
            self._rewards[i] = 0.0
            self._term[i] = self._trunc[i] = False
            items.append((i, info))
        self._autoreset = self._term | self._trunc
        infos = rows.batch() if rows is not None else None
        if infos is None:  # a reset among them, or an info unlike the schema's: env by env
            items += [(i, out[4]) for i, out in zip(stepping, results[len(resetting) :], strict=True)]
            infos = self._batch_infos(items)
            if not resetting:  # the schema from this step's infos (the first, or infos that changed)
                self._info_rows = _InfoRows.of(items[0][1], self.num_envs)
        return self._obs.copy(), self._rewards.copy(), self._term.copy(), self._trunc.copy(), infos

    def _batch_infos(self, items: list[tuple[int, dict]]) -> dict:
        """The infos of ``items`` ((env index, info) in the order Gymnasium's ``_add_info``
        would be called), batched exactly as it batches them (same keys, order, dtypes and
        ``_key`` masks) but in one pass: ``_add_info`` allocates two arrays per key and env."""
        n = self.num_envs
        out: dict = {}
        for i, info in items:
            for key, value in info.items():
                if key == "final_obs" or isinstance(value, dict):
                    out = self._add_info(out, {key: value}, i)
                    continue
                arr = out.get(key)
                if arr is None:
                    t = type(value)
                    if t in (int, float, bool) or issubclass(t, np.number):
                        arr = np.zeros(n, dtype=t)
                    elif isinstance(value, np.ndarray):
                        arr = np.zeros((n, *value.shape), dtype=value.dtype)
                    else:
                        arr = np.full(n, fill_value=None, dtype=object)
                    out[key] = arr
                    mask = out[f"_{key}"] = np.zeros(n, dtype=np.bool_)
                else:
                    mask = out[f"_{key}"]
                arr[i] = value
                mask[i] = True
        return out

    def call(self, name: str, *args, **kwargs) -> tuple:
        """Each sub-env's ``name`` (called with the arguments where it is a method). ``"reset"``
        goes through the batch's own reset of each env, so its time limit restarts, as
        Gymnasium's vector envs' call reaches the TimeLimit; an autoreset pending stays pending,
        as in SyncVectorEnv (the next step resets the env again)."""
        out = []
        for i, e in enumerate(self.envs):
            if name == "reset":
                out.append(self._core.reset_one(i, kwargs.get("seed"), kwargs.get("options")))
                continue
            attr = getattr(e, name)
            out.append(attr(*args, **kwargs) if callable(attr) else attr)
        return tuple(out)

    def get_attr(self, name: str) -> tuple:
        """Each sub-env's ``name`` as Gymnasium's SyncVectorEnv gives it: through :meth:`call`,
        so a method is called (with no arguments) and its results returned."""
        return self.call(name)

    def set_attr(self, name: str, values) -> None:
        if not isinstance(values, list | tuple):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:  # checked before any env changes, as SyncVectorEnv does
            raise ValueError(f"values must be one value or {self.num_envs} (num_envs), got {len(values)}")
        for e, v in zip(self.envs, values, strict=True):
            setattr(e, name, v)

    @property
    def np_random_seed(self) -> tuple:
        """The sub-envs' seeds (as Gymnasium's SyncVectorEnv gives them): env i's ``seed + i``."""
        return self.get_attr("np_random_seed")

    @property
    def np_random(self) -> tuple:
        """The sub-envs' generators (as SyncVectorEnv gives them)."""
        return self.get_attr("np_random")

    def close_extras(self, **kwargs) -> None:
        core = getattr(self, "_core", None)  # None: __init__ raised (gymnasium 1.2's __del__ still closes)
        if core is not None:
            core.close()


try:  # the SB3 face (stable-baselines3 is in the train extra)
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv as _SB3VecEnv
except ImportError:  # pragma: no cover - SB3 not installed
    _SB3VecEnv = None


if _SB3VecEnv is not None:

    class CraneSB3VecEnv(_SB3VecEnv):
        """stable-baselines3 ``VecEnv`` over the same batch core: ``reset()`` seeds env i with
        ``seed + i`` (``seed()`` before it, as SB3 does), a finished env is reset at once and
        its last observation is in ``infos[i]["terminal_observation"]``."""

        def __init__(
            self,
            env_id: str = "CraneRecover-v1",
            num_envs: int = 2,
            n_threads: int | None = None,
            env_kwargs: dict[str, Any] | None = None,
        ):
            self._core = _BatchCore(env_id, num_envs, n_threads, env_kwargs)
            first = self._core.first
            super().__init__(len(self._core.envs), first.observation_space, first.action_space)
            # the sub-envs' metadata (render_fps: VecVideoRecorder's frame rate), as DummyVecEnv has it
            self.metadata = {**self.metadata, **first.metadata}
            self._actions = None
            self._seeds: list[int | None] = [None] * self.num_envs
            self._options: list[dict] = [{} for _ in range(self.num_envs)]
            self._buf_obs = np.zeros((self.num_envs,) + first.observation_space.shape, np.float32)

        @property
        def envs(self) -> list[CraneEnv]:
            return self._core.envs

        def seed(self, seed: int | None = None):
            if seed is None:  # a drawn seed, logged and replayable, drawn as SB3's VecEnv.seed draws it
                seed = int(np.random.randint(0, 2**32 - 1, dtype=np.uint32))  # noqa: NPY002 - np.random.seed seeds it
            self._seeds = _seeds(seed, self.num_envs)
            return self._seeds

        def reset(self):
            for i in range(self.num_envs):
                obs, info = self._core.reset_one(i, self._seeds[i], self._options[i] or None)
                self._buf_obs[i] = obs
                self.reset_infos[i] = info
            self._seeds = [None] * self.num_envs
            self._reset_options()
            return self._buf_obs.copy()

        def step_async(self, actions) -> None:
            self._actions = _check_actions(actions, self.num_envs, self.action_space)

        def _reset_on_done(self, i: int, result: tuple) -> tuple:
            """SB3's autoreset of env i within its step job: (obs, reward, done, info, reset info)."""
            obs, r, term, trunc, info = result
            done = bool(term or trunc)
            info["TimeLimit.truncated"] = bool(trunc and not term)
            reset_info = None
            if done:
                info["terminal_observation"] = obs
                obs, reset_info = self._core.reset_one(i, None, None)
            return obs, r, done, info, reset_info

        def step_wait(self):
            results = self._core.step_envs(list(range(self.num_envs)), self._actions, after=self._reset_on_done)
            rews = np.zeros(self.num_envs)  # float64, the env's reward exactly (as SubprocVecEnv stacks it)
            dones = np.zeros(self.num_envs, dtype=bool)
            infos = []
            for i, (obs, r, done, info, reset_info) in enumerate(results):
                rews[i] = r
                dones[i] = done
                if done:
                    self.reset_infos[i] = reset_info
                self._buf_obs[i] = obs
                infos.append(info)
            return self._buf_obs.copy(), rews, dones, infos

        def close(self) -> None:
            self._core.close()

        def get_attr(self, attr_name: str, indices=None) -> list:
            return [getattr(self.envs[i], attr_name) for i in self._get_indices(indices)]

        def set_attr(self, attr_name: str, value, indices=None) -> None:
            for i in self._get_indices(indices):
                setattr(self.envs[i], attr_name, value)

        def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
            """The sub-envs' method; ``"reset"`` through the batch's own reset of each env, so its
            time limit restarts (as DummyVecEnv's reaches the TimeLimit)."""
            if method_name == "reset":
                seed, options = method_kwargs.get("seed"), method_kwargs.get("options")
                return [self._core.reset_one(i, seed, options) for i in self._get_indices(indices)]
            return [
                getattr(self.envs[i], method_name)(*method_args, **method_kwargs) for i in self._get_indices(indices)
            ]

        def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
            return [False for _ in self._get_indices(indices)]

        def get_images(self):
            return [e.render() for e in self.envs]


def make_vec(env_id: str, num_envs: int, n_threads: int | None = None, **env_kwargs) -> CraneVectorEnv:
    """The batched Gymnasium vector env (``gym.make_vec``'s counterpart for crane ids)."""
    return CraneVectorEnv(env_id, num_envs, n_threads, env_kwargs)


def vector_entry_point(
    num_envs: int = 1,
    *,
    task: str,
    version: int,
    n_threads: int | None = None,
    max_episode_steps: int | None = None,
    disable_env_checker: bool | None = None,
    **env_kwargs,
) -> CraneVectorEnv:
    """Every crane id's ``vector_entry_point``: ``gym.make_vec(id, num_envs, **kwargs)`` builds
    the batched env (Gymnasium 1.x's default where an id has one, as its CartPole does;
    ``vectorization_mode="sync"`` or ``"async"`` still give Gymnasium's own). Gymnasium passes the
    registration's ``task`` and ``version`` (which name the id; a caller's ``task=`` replaces
    them, as it does in sync mode), its ``max_episode_steps`` and the caller's kwargs:
    ``n_threads`` sets the threads, ``max_episode_steps`` the time limit (None: the id's),
    ``disable_env_checker`` is ``gym.make``'s and has nothing to disable here (the batched env
    wraps no checker), and the rest go to every env."""
    ids = [i for i, (t, _steps, v) in ENV_SPECS.items() if t == task and v == version]
    if not ids:
        raise ValueError(f"no crane id has task {task!r} and version {version!r}")
    if max_episode_steps is not None:
        env_kwargs["max_episode_steps"] = max_episode_steps
    return CraneVectorEnv(ids[0], num_envs, n_threads, env_kwargs)


__all__ = ["CraneVectorEnv", "CraneSB3VecEnv", "make_vec", "vector_entry_point", "default_threads"]
