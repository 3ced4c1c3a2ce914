"""An upper bound for every scenario: a search over responses with privileged knowledge.

For one scenario (an env id, its env kwargs and a seed: ``env.reset(seed=seed)`` draws it, and
every rollout replays it with ``env.reset(options={"scenario": sc})``, checked bit-identical) the
oracle searches two families and keeps the best outcome:

(a) **the scripted family**: the stock operators of :mod:`agents.scripted` as they are, and
    :class:`FamilyResponse`, the tilt responses with their trigger over a grid of tilt
    thresholds, or triggered at a known time (privileged: at the start, at the scenario's failure
    time and shortly after it), and their lever levels (boom up, telescope in and boom up, each at
    several levels; stop; the release, alone or with telescope in and boom up). For Lift the
    responses take over from the lift operator.
(b) **the cross-entropy method** over open-loop valve schedules: the best family member's action
    sequence plus a piecewise-constant offset on ``K`` segments (two before the failure time,
    the rest ending 0.5, 1.5, 3 and 6 s after it, the last one to the end; uniform segments
    without a failure) for each of the four valves, and (Recover) a release time or never (a
    Bernoulli flag). Population and iterations are sized to the budget; the sampler is seeded from
    the scenario seed.

On a deterministic scenario the best closed-loop policy's actions are an open-loop sequence,
so the search bounds every policy from above (as well as a search can): the outcome classes are,
best first, upright with the load kept (Recover; a load set down on the ground counts as kept) or
at the target (Lift), upright with the load released (Recover) or upright (Lift), overturned, and
last a simulator failure (never a save); within a class the env's return. The search stops at the
top class (``stop_at_top``): the rates are what it is for.

A record per scenario: ``saved`` (upright), ``saved_with_load``, ``success`` (Lift), the best
action sequence (replayed from the scenario it ends exactly as found: ``replay_exact``),
rollouts used and wall time. Scenarios run in parallel in processes (spawn, as
:mod:`agents.evaluation`), the records cached per scenario under a folder named by the key
(env id, env kwargs, oracle settings, package version and a hash of the code that decides an
outcome), with a summary per scenario set.

CLI: ``python -m agents.oracle --env CraneRecover-v0 --episodes 10 --workers 2`` prints the
crane-saved share, the saved-with-load share and NoAction's overturn share.

Cost, measured on this 2-core machine (shared): see :data:`BUDGET`.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import math
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any

import numpy as np

from agents.scripted import TiltResponse, _hold_levers

#: the budget the default settings keep to, measured on this machine (2 cores, shared; 2
#: workers, CraneRecover-v0, seeds 20000-20019): a rollout costs 0.05-0.15 s (overturns end
#: early), a scenario at most ``max_rollouts`` = 256 of them (16-35 s of one worker where the
#: CEM runs to its end), 4.0 s and 35 rollouts on average (most scenarios end in the family):
#: 200 scenarios ~ 7 min with 2 workers, and under an hour even if every one ran out its budget
BUDGET = "256 rollouts a scenario at most: under 1 h for 200 CraneRecover-v0 scenarios with 2 workers (~7 min typical)"

#: outcome classes, best last
SIM_ERROR, OVERTURNED, SAVED_RELEASED, SAVED_KEPT = -1, 0, 1, 2
CLASS_NAMES = {SIM_ERROR: "sim error", OVERTURNED: "overturned", SAVED_RELEASED: "saved", SAVED_KEPT: "saved+load"}


@dataclass(frozen=True)
class OracleSettings:
    """What the oracle searches and how much (the cache key holds every field)."""

    #: tilt triggers of the valve responses and of the release, deg (5 and 15: the stock ones)
    thresholds_deg: tuple[float, ...] = (2.0, 5.0, 10.0, 15.0)
    #: time triggers after the failure time, s (privileged); the start is always one
    time_offsets: tuple[float, ...] = (0.0, 0.5, 1.5)
    #: lever levels of boom up / telescope in
    levels: tuple[float, ...] = (0.5, 1.0)
    #: CEM: segment ends after the failure time, s (the last segment runs to the episode's end)
    segment_offsets: tuple[float, ...] = (0.5, 1.5, 3.0, 6.0)
    #: CEM: segments before the failure time
    pre_segments: int = 2
    #: CEM: segments without a failure (uniform)
    uniform_segments: int = 7
    population: int = 32
    iterations: int = 7
    elites: int = 6
    #: rollouts per scenario at most (the two scenario checks included, the final replay on top)
    max_rollouts: int = 256
    init_std: float = 0.5
    min_std: float = 0.05
    #: CEM: the share of the new mean / std taken from the elites
    smoothing: float = 0.8
    seed: int = 0
    stop_at_top: bool = True

    def __post_init__(self):
        for name in ("population", "elites", "pre_segments", "uniform_segments", "max_rollouts", "iterations", "seed"):
            v = getattr(self, name)
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
                raise ValueError(f"OracleSettings.{name} must be an integer, got {v!r}")
            object.__setattr__(self, name, int(v))
        for name in ("population", "elites", "pre_segments", "uniform_segments", "max_rollouts"):
            if getattr(self, name) < 1:
                raise ValueError(f"OracleSettings.{name} must be >= 1, got {getattr(self, name)!r}")
        if self.iterations < 0 or self.seed < 0:
            raise ValueError(f"OracleSettings.iterations and seed must be >= 0, got {self.iterations!r}, {self.seed!r}")
        for name in ("init_std", "min_std", "smoothing"):
            v = getattr(self, name)
            if isinstance(v, (bool, str, bytes)) or v is None or not math.isfinite(float(v)):
                raise ValueError(f"OracleSettings.{name} must be a finite number, got {v!r}")
            object.__setattr__(self, name, float(v))
        if not 0.0 < self.min_std <= self.init_std:
            raise ValueError(
                f"OracleSettings: 0 < min_std <= init_std required, got {self.min_std!r}, {self.init_std!r}"
            )
        if not 0.0 < self.smoothing <= 1.0:
            raise ValueError(f"OracleSettings.smoothing must be in (0, 1], got {self.smoothing!r}")
        for name in ("thresholds_deg", "time_offsets", "levels", "segment_offsets"):
            vals = getattr(self, name)
            if isinstance(vals, (str, bytes)) or not all(
                isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) for v in vals
            ):
                raise ValueError(f"OracleSettings.{name} must be numbers, got {vals!r}")
            if not all(math.isfinite(float(v)) for v in vals) or (not vals and name in ("levels", "segment_offsets")):
                raise ValueError(
                    f"OracleSettings.{name} must be finite numbers (levels and segments: one at least), got {vals!r}"
                )
        if not all(0.0 < v <= 1.0 for v in self.levels):
            raise ValueError(f"OracleSettings.levels must lie in (0, 1] (of full lever), got {self.levels!r}")
        if any(v < 0.0 for v in self.time_offsets):
            raise ValueError(f"OracleSettings.time_offsets must be >= 0 s, got {self.time_offsets!r}")
        seg = [float(v) for v in self.segment_offsets]
        if seg[0] <= 0.0 or any(b <= a for a, b in zip(seg, seg[1:])):
            raise ValueError(
                f"OracleSettings.segment_offsets must be > 0 s and increasing, got {self.segment_offsets!r}"
            )
        if self.elites > self.population:
            raise ValueError("OracleSettings.elites must be <= population")
        for t in self.thresholds_deg:
            if not 0.0 < t < 90.0:
                raise ValueError(f"OracleSettings.thresholds_deg must lie in (0, 90), got {t!r}")
        for name in ("thresholds_deg", "time_offsets", "levels", "segment_offsets"):
            object.__setattr__(self, name, tuple(float(v) for v in getattr(self, name)))

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


# ---------------------------------------------------------------------------- the family
class FamilyResponse(TiltResponse):
    """A tilt response with its trigger and lever levels as parameters, and (privileged) a time
    trigger: the levers stay where they are (or, with ``base``, that operator acts, e.g. the lift
    operator) until the tilt exceeds ``threshold_deg`` or the simulation time reaches
    ``trigger_time`` (s, the env's clock: ``t0`` at the first observation, ``dt`` a step),
    whichever comes first; from then on every valve is closed except ``levers`` ({valve index:
    level}) and the payload is released when ``release``. ``armed_time`` (s, the env's clock):
    the tilt trigger counts only from then on (:mod:`agents.reactive`; default always)."""

    def __init__(
        self,
        env: Any,
        threshold_deg: float | None = None,
        trigger_time: float | None = None,
        levers: dict[int, float] | None = None,
        release: bool = False,
        base: Any = None,
        name: str = "",
        armed_time: float = -math.inf,
    ):
        super().__init__(env, threshold_deg=threshold_deg if threshold_deg is not None else 45.0)
        if threshold_deg is None:
            self.threshold = math.inf
        if release and self.n_actions != 5:
            raise ValueError("release needs the release action (5 actions)")
        self.trigger_time = math.inf if trigger_time is None else float(trigger_time)
        self.levers = dict(levers or {})
        self.release = bool(release)
        self.base = base
        self.name = name
        self.armed_time = float(armed_time)
        self.dt = float(getattr(self.obs.env, "dt", 0.1))
        self.t0 = 0.0

    def reset(self) -> None:
        super().reset()
        if self.base is not None:
            self.base.reset()

    def _act(self, obs, memory):
        if self.base is not None:
            a = np.asarray(self.base.predict(obs)[0], dtype=np.float64).reshape(obs.shape[0], -1).copy()
        else:
            a = _hold_levers(self.obs, obs, self._zeros(obs.shape[0]))
        tilt = self.obs.tilt(obs)
        for i, m in enumerate(memory):
            k = m.get("k", 0)
            m["k"] = k + 1
            t = self.t0 + k * self.dt
            if (tilt[i] > self.threshold and t >= self.armed_time - 1e-9) or t >= self.trigger_time - 1e-9:
                m["triggered"] = True
            if m.get("triggered"):
                a[i, :4] = 0.0
                for j, v in self.levers.items():
                    a[i, j] = v
                if self.release:
                    a[i, 4] = 1.0
        return a


def family(env: Any, sc: Any, settings: OracleSettings) -> list[tuple[str, Any]]:
    """(name, operator) of the scripted family on the env (unwrapped crane env) and scenario:
    the stock operators first, then the grid (valve responses before the release: the search
    stops at the top class)."""
    from agents.policies import make_policy

    u = getattr(env, "unwrapped", env)
    lift = bool(u.task.has_success)
    release = bool(u.release_action)
    if lift:
        stock = ["no-action", "lift", "lift-limited", "lift-sequenced"]
    else:
        stock = ["no-action", "stop", "raise-boom", "retract-raise"] + (["drop-load"] if release else [])
    out = [(n, make_policy(n, u)) for n in stock]
    triggers: list[tuple[str, float | None, float | None]] = [(f"tilt{t:g}", t, None) for t in settings.thresholds_deg]
    triggers.append(("start", None, 0.0))
    if sc.failure_support >= 0 and math.isfinite(sc.failure_time):
        triggers += [(f"fail+{d:g}s", None, sc.failure_time + d) for d in settings.time_offsets]
    responses: list[tuple[str, dict, bool]] = [("stop", {}, False)]
    for lv in settings.levels:
        responses.append((f"raise{lv:g}", {1: lv}, False))
    for lv in settings.levels:
        responses.append((f"retract-raise{lv:g}", {1: lv, 2: -lv}, False))
    if release and not lift:
        responses += [("drop", {}, True), ("drop+retract-raise1", {1: 1.0, 2: -1.0}, True)]
    # stock duplicates (same response, trigger and level) are not run twice
    dup = set() if lift else {("stop", "tilt5"), ("raise1", "tilt5"), ("retract-raise1", "tilt5"), ("drop", "tilt15")}
    for rname, levers, rel in responses:
        for tname, thr, tt in triggers:
            if (rname, tname) in dup:
                continue
            base = make_policy("lift", u) if lift else None
            name = f"{'lift>' if lift else ''}{rname}@{tname}"
            out.append((name, FamilyResponse(u, thr, tt, levers, rel, base=base, name=name)))
    return out


# ---------------------------------------------------------------------------- rollouts
@dataclass
class Outcome:
    overturned: bool
    released: bool
    success: bool
    sim_error: str
    ret: float
    steps: int
    peak_tilt_deg: float

    def klass(self, lift: bool) -> int:
        if self.sim_error:
            return SIM_ERROR
        if self.overturned:
            return OVERTURNED
        if lift:
            return SAVED_KEPT if self.success else SAVED_RELEASED
        return SAVED_RELEASED if self.released else SAVED_KEPT

    def score(self, lift: bool) -> tuple[int, float]:
        return (self.klass(lift), self.ret)


def rollout(env, sc, policy: Any = None, actions: np.ndarray | None = None, seed: int | None = None):
    """One episode of the scenario ``sc`` (or, with ``seed``, drawn by ``reset(seed=seed)``) under
    a closed-loop ``policy`` (SB3 ``predict``) or an open-loop ``actions`` sequence (float32 rows;
    it must last the episode). Returns (Outcome, the actions applied, float32 (steps, n))."""
    obs, info = env.reset(seed=seed) if seed is not None else env.reset(options={"scenario": sc})
    shape = env.action_space.shape
    if policy is not None:
        if hasattr(policy, "reset"):
            policy.reset()
        if hasattr(policy, "t0"):
            policy.t0 = float(info["time"])
    rec = []
    ret, peak, k = 0.0, float(info["tilt_deg"]), 0
    while True:
        if policy is not None:
            a = np.asarray(policy.predict(obs, deterministic=True)[0], dtype=np.float32).reshape(shape)
        else:
            if k >= len(actions):
                raise ValueError(f"the action sequence ({len(actions)} steps) ends before the episode")
            a = actions[k]
        rec.append(a)
        obs, r, term, trunc, info = env.step(a)
        ret += float(r)
        peak = max(peak, float(info["tilt_deg"]))
        k += 1
        if term or trunc:
            break
    out = Outcome(
        overturned=bool(info["overturned"]),
        released=bool(info["payload_released"]),
        success=bool(info.get("is_success", False)),
        sim_error=str(info["sim_error"] or ""),
        ret=ret,
        steps=k,
        peak_tilt_deg=peak,
    )
    return out, np.asarray(rec, dtype=np.float32).reshape(-1, shape[0])


def segment_bounds(sc, t0: float, dt: float, n_steps: int, settings: OracleSettings) -> list[int]:
    """Step indices 0 = b_0 < b_1 < ... < b_K = n_steps of the CEM's segments."""
    if sc.failure_support >= 0 and math.isfinite(sc.failure_time):
        kf = min(max(int(math.ceil((sc.failure_time - t0) / dt - 1e-9)), 1), n_steps - 1)
        pts = [round(kf * j / settings.pre_segments) for j in range(settings.pre_segments + 1)]
        pts += [kf + round(d / dt) for d in settings.segment_offsets]
    else:
        pts = [round(n_steps * j / settings.uniform_segments) for j in range(settings.uniform_segments)]
    pts = sorted({min(max(p, 0), n_steps) for p in pts} | {0, n_steps})
    return pts


def build_sequence(base: np.ndarray, offsets: np.ndarray, bounds: list[int], release_step: int | None, n_act: int):
    """The open-loop sequence: ``base`` valves (n_steps, 4) plus the segment offsets (K, 4),
    clipped; the release column +1 at ``release_step`` only (None: never), else -1."""
    seq = base.copy()
    for j in range(len(bounds) - 1):
        seq[bounds[j] : bounds[j + 1]] += offsets[j]
    np.clip(seq, -1.0, 1.0, out=seq)
    out = np.empty((base.shape[0], n_act), dtype=np.float32)
    out[:, :4] = seq
    if n_act == 5:
        out[:, 4] = -1.0
        if release_step is not None:
            out[release_step, 4] = 1.0
    return out


# ---------------------------------------------------------------------------- one scenario
_ENVS: dict = {}


def _env(env_id: str, env_kwargs: dict | None):
    """One env per (id, kwargs) per process, reused over scenarios."""
    import gymnasium as gym

    import crane_env  # noqa: F401 - registers the envs

    key = (env_id, json.dumps(env_kwargs or {}, sort_keys=True))
    if key not in _ENVS:
        _ENVS[key] = gym.make(env_id, **(env_kwargs or {}))
    return _ENVS[key]


def solve(env_id: str, seed: int, env_kwargs: dict | None = None, settings: OracleSettings | None = None) -> dict:
    """The oracle's record for one scenario (see the module docstring)."""
    import warnings

    settings = settings or OracleSettings()
    t_start = time.perf_counter()
    env = _env(env_id, env_kwargs)
    u = env.unwrapped
    lift = bool(u.task.has_success)
    n_act = int(env.action_space.shape[0])
    n_steps = int(env.spec.max_episode_steps) if env.spec and env.spec.max_episode_steps else 300
    _, info = env.reset(seed=seed)
    sc = info["scenario"]
    t0 = float(info["time"])
    rollouts = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        members = family(u, sc, settings)
    # the scenario replays bit for bit: NoAction on the seeded reset and on the replayed scenario
    o_seed, a_seed = rollout(env, sc, members[0][1], seed=seed)
    o_rep, a_rep = rollout(env, sc, members[0][1])
    rollouts += 2
    scenario_replay_exact = bool(o_seed == o_rep and np.array_equal(a_seed, a_rep))
    no_action = dataclasses.asdict(o_rep)
    best = (o_rep.score(lift), "no-action", o_rep, a_rep)
    top = SAVED_KEPT

    def better(cand):
        return cand[0] > best[0]

    for name, op in members[1:]:
        if (settings.stop_at_top and best[0][0] >= top) or rollouts >= settings.max_rollouts:
            break
        o, a = rollout(env, sc, op)
        rollouts += 1
        cand = (o.score(lift), name, o, a)
        if better(cand):
            best = cand
    family_best = {"name": best[1], "class": best[0][0], "return": best[0][1]}
    # CEM over offsets to the best family member's valve sequence; once a release saves the crane,
    # the search is for a save with the load: without the release
    cem_iters = 0
    if settings.iterations > 0 and not (settings.stop_at_top and best[0][0] >= top):
        rng = np.random.default_rng([int(settings.seed), int(seed)])
        keep_load = best[0][0] == SAVED_RELEASED and not lift
        base_seq = best[3]
        base = np.empty((n_steps, 4))
        m = min(len(base_seq), n_steps)
        base[:m] = base_seq[:m, :4]
        base[m:] = base_seq[m - 1, :4] if m else 0.0
        rel_steps = np.flatnonzero(base_seq[:, 4] > 0) if n_act == 5 else np.array([], dtype=int)
        bounds = segment_bounds(sc, t0, u.dt, n_steps, settings)
        K = len(bounds) - 1
        mean, std = np.zeros((K, 4)), np.full((K, 4), settings.init_std)
        use_release = n_act == 5 and not keep_load
        p_rel = 0.7 if len(rel_steps) else 0.3
        r_mean = (rel_steps[0] / (n_steps - 1)) if len(rel_steps) else (bounds[min(settings.pre_segments, K)] / n_steps)
        r_std = 0.15
        alpha = settings.smoothing
        for _ in range(settings.iterations):
            cem_iters += 1
            offs = mean + std * rng.standard_normal((settings.population, K, 4))
            offs[0] = mean
            flags = rng.random(settings.population) < p_rel if use_release else np.zeros(settings.population, bool)
            ru = np.clip(r_mean + r_std * rng.standard_normal(settings.population), 0.0, 1.0)
            if use_release:
                flags[0] = p_rel >= 0.5
                ru[0] = r_mean
            scores = []
            for j in range(settings.population):
                if rollouts >= settings.max_rollouts:
                    break
                rs = int(round(ru[j] * (n_steps - 1))) if flags[j] else None
                seq = build_sequence(base, offs[j], bounds, rs, n_act)
                o, a = rollout(env, sc, actions=seq)
                rollouts += 1
                cand = (o.score(lift), "cem", o, a)
                scores.append(cand[0])
                if better(cand):
                    best = cand
            if len(scores) < settings.population:  # the rollout budget is spent
                break
            order = sorted(range(settings.population), key=lambda j: scores[j], reverse=True)[: settings.elites]
            mean = alpha * offs[order].mean(axis=0) + (1 - alpha) * mean
            std = np.maximum(alpha * offs[order].std(axis=0) + (1 - alpha) * std, settings.min_std)
            if use_release:
                p_rel = float(np.clip(alpha * flags[order].mean() + (1 - alpha) * p_rel, 0.05, 0.95))
                if flags[order].any():
                    sel = ru[order][flags[order]]
                    r_mean = float(alpha * sel.mean() + (1 - alpha) * r_mean)
                    r_std = float(max(alpha * sel.std() + (1 - alpha) * r_std, 0.01))
            if settings.stop_at_top and best[0][0] >= top:
                break
    # the best sequence replays exactly from the scenario
    o_best, a_best = best[2], best[3]
    o_chk, a_chk = rollout(env, sc, actions=a_best)
    rollouts += 1
    replay_exact = bool(o_chk == o_best and np.array_equal(a_chk, a_best))
    klass = best[0][0]
    return {
        "env": env_id,
        "seed": int(seed),
        "saved": klass >= SAVED_RELEASED,
        "saved_with_load": klass >= SAVED_KEPT if not lift else klass >= SAVED_RELEASED,
        "success": bool(lift and klass >= SAVED_KEPT),
        "class": CLASS_NAMES[klass],
        "best": best[1],
        "outcome": dataclasses.asdict(o_best),
        "no_action": no_action,
        "family_best": family_best,
        "ground_failed": bool(sc.failure_support >= 0),
        "cem_iterations": cem_iters,
        "rollouts": rollouts,
        "wall_s": time.perf_counter() - t_start,
        "scenario_replay_exact": scenario_replay_exact,
        "replay_exact": replay_exact,
        "actions": a_best.tolist(),
    }


def replay(env_id: str, record: dict, env_kwargs: dict | None = None) -> Outcome:
    """The outcome of a record's best sequence replayed on its scenario (reset with its seed)."""
    env = _env(env_id, env_kwargs)
    o, _ = rollout(env, None, actions=np.asarray(record["actions"], dtype=np.float32), seed=record["seed"])
    return o


# ---------------------------------------------------------------------------- cache
#: env-layer modules outside an episode's outcome (left out of :func:`code_hash`)
NOT_OUTCOME = ("vector.py", "render.py", "render_raster.py", "render_scene.py", "viewer.py")


def code_hash() -> str:
    """A hash of the sources that decide an outcome: the physics, the env, the operators and
    this module. The env layer's modules that play no part in one episode's outcome (the
    batched vector env, the renderers and the viewer: ``NOT_OUTCOME``) are left out, so that an
    edit of them keeps the cached records (evaluate.py replays every record it uses anyway)."""
    import crane_env

    root = os.path.dirname(os.path.abspath(crane_env.__file__))
    here = os.path.dirname(os.path.abspath(__file__))
    files = []
    for sub in ("physics", "envs"):
        for dirpath, _, names in os.walk(os.path.join(root, sub)):
            files += [os.path.join(dirpath, n) for n in names if n.endswith(".py") and n not in NOT_OUTCOME]
    files += [os.path.join(root, "registration.py")]
    files += [os.path.join(here, n) for n in ("scripted.py", "policies.py", "oracle.py")]
    h = hashlib.sha256()
    for f in sorted(files):
        h.update(os.path.relpath(f, os.path.dirname(root)).encode())
        with open(f, "rb") as fh:
            h.update(fh.read())
    return h.hexdigest()[:16]


def cache_key(env_id: str, env_kwargs: dict | None, settings: OracleSettings) -> dict:
    from importlib.metadata import PackageNotFoundError, version

    try:
        ver = version("crane_env")
    except PackageNotFoundError:  # pragma: no cover
        ver = "unknown"
    return {
        "env": env_id,
        "env_kwargs": env_kwargs or {},
        "settings": settings.to_dict(),
        "version": ver,
        "code": code_hash(),
    }


def cache_folder(cache_dir: str, key: dict) -> str:
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]
    return os.path.join(cache_dir, f"oracle-{digest}")


def _write_json(path: str, obj) -> None:
    tmp = f"{path}.tmp-{os.getpid()}"
    with open(tmp, "w") as f:
        json.dump(obj, f)
    os.replace(tmp, path)


def run_oracle(
    env_id: str,
    seeds: list[int],
    env_kwargs: dict | None = None,
    settings: OracleSettings | None = None,
    workers: int = 1,
    cache_dir: str | None = None,
    progress: bool = False,
) -> list[dict]:
    """Records of every seed, in seed order: loaded from the cache where it has them (same key),
    the others solved in ``workers`` processes and cached as each finishes."""
    settings = settings or OracleSettings()
    folder = None
    records: dict[int, dict] = {}
    if cache_dir is not None:
        key = cache_key(env_id, env_kwargs, settings)
        folder = cache_folder(cache_dir, key)
        os.makedirs(folder, exist_ok=True)
        _write_json(os.path.join(folder, "key.json"), key)
        for s in seeds:
            p = os.path.join(folder, f"seed_{s}.json")
            if os.path.isfile(p):
                with open(p) as f:
                    records[s] = json.load(f)
    todo = [s for s in seeds if s not in records]

    def done(rec):
        records[rec["seed"]] = rec
        if folder is not None:
            _write_json(os.path.join(folder, f"seed_{rec['seed']}.json"), rec)
        if progress:
            print(
                f"  seed {rec['seed']}: {rec['class']} ({rec['best']}), no-action "
                f"{'overturned' if rec['no_action']['overturned'] else 'upright'}, {rec['rollouts']} rollouts, "
                f"{rec['wall_s']:.1f} s",
                flush=True,
            )

    solve_seeds(solve, env_id, todo, (env_kwargs, settings), workers, done)
    out = [records[s] for s in seeds]
    if folder is not None and seeds:
        _write_json(os.path.join(folder, f"set_{seeds[0]}-{seeds[-1]}.json"), {"seeds": seeds, **summary(out)})
    return out


def solve_seeds(fn, env_id: str, seeds: list[int], args: tuple, workers: int, done) -> None:
    """``done(fn(env_id, seed, *args))`` for every seed: in this process, or in ``workers``
    processes (spawn, as :mod:`agents.evaluation`) in the order they finish."""
    if not seeds:
        return
    if workers <= 1 or len(seeds) == 1:
        for s in seeds:
            done(fn(env_id, s, *args))
        return
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(min(workers, len(seeds)), mp_context=ctx) as ex:
        for f in as_completed([ex.submit(fn, env_id, s, *args) for s in seeds]):
            done(f.result())


def summary(records: list[dict]) -> dict:
    """Rates over records (with 95 % Wilson intervals) and the cost."""
    from agents.evaluation import wilson

    n = len(records)

    def rate(key, recs=records):
        k = sum(bool(key(r)) for r in recs)
        lo, hi = wilson(k, n)
        return {"k": k, "rate": k / n if n else math.nan, "lo": lo, "hi": hi}

    return {
        "episodes": n,
        "saved": rate(lambda r: r["saved"]),
        "saved_with_load": rate(lambda r: r["saved_with_load"]),
        "success": rate(lambda r: r["success"]),
        "no_action_overturned": rate(lambda r: r["no_action"]["overturned"]),
        "family_saved": rate(lambda r: r["family_best"]["class"] >= SAVED_RELEASED),
        "family_saved_with_load": rate(lambda r: r["family_best"]["class"] >= SAVED_KEPT),
        "replay_exact": all(r["replay_exact"] and r["scenario_replay_exact"] for r in records),
        "rollouts_mean": float(np.mean([r["rollouts"] for r in records])) if n else math.nan,
        "wall_s_mean": float(np.mean([r["wall_s"] for r in records])) if n else math.nan,
        "wall_s_total": float(np.sum([r["wall_s"] for r in records])) if n else math.nan,
    }


# ---------------------------------------------------------------------------- evaluate.py
class OracleReplay:
    """The oracle as a policy for :func:`agents.evaluation.run_episodes`: ``load(actions)`` before
    an episode, then ``predict`` plays them in order."""

    def __init__(self, env: Any = None):
        self.actions = np.zeros((0, 4), dtype=np.float32)
        self.k = 0

    def load(self, actions) -> None:
        self.actions = np.asarray(actions, dtype=np.float32)
        self.k = 0

    def reset(self) -> None:
        self.k = 0

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        if np.asarray(obs).ndim != 1:
            raise ValueError("the oracle plays one scenario's sequence: one observation at a time, not a batch")
        if len(self.actions) == 0:
            raise RuntimeError(
                "the oracle has no actions to play: it replays a scenario's searched sequence, which "
                "evaluate.py loads (--policies ...,oracle); load(record['actions']) before an episode"
            )
        if self.k >= len(self.actions):
            raise RuntimeError("the oracle's action sequence ended before the episode: not its scenario")
        a = self.actions[self.k]
        self.k += 1
        return a, state


# ---------------------------------------------------------------------------- CLI
def build_parser() -> argparse.ArgumentParser:
    from agents.training import TEST_SEED0, cpu_count

    p = argparse.ArgumentParser(description="The oracle: whether each scenario's crane (and its load) can be saved.")
    p.add_argument("--env", default="CraneRecover-v0", help="env id")
    p.add_argument("--episodes", type=int, default=200, help="scenarios")
    p.add_argument("--seed0", type=int, default=TEST_SEED0, help="first scenario seed")
    p.add_argument("--workers", type=int, default=min(2, cpu_count()), help="worker processes")
    p.add_argument("--population", type=int, default=OracleSettings.population, help="CEM population")
    p.add_argument("--iterations", type=int, default=OracleSettings.iterations, help="CEM iterations")
    p.add_argument("--env-kwargs", default=None, help="env kwargs as JSON")
    p.add_argument(
        "--cache",
        default=os.path.join("out", "evaluate"),
        help="records go to <cache>/<env>/oracle/oracle-<key>/ (evaluate.py's default output folder)",
    )
    p.add_argument("--no-cache", action="store_true", help="neither read nor write the cache")
    return p


def oracle_cache_dir(out: str, env_id: str) -> str:
    """Where evaluate.py and this CLI keep the oracle's records for an output folder."""
    return os.path.join(out, env_id, "oracle")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from agents.train_cli import json_env_kwargs
    from agents.training import _check_writable, check_env_id

    try:
        env_id = check_env_id(args.env)
        if args.episodes < 1 or args.workers < 1:
            raise ValueError("--episodes and --workers must be >= 1")
        if args.seed0 < 0:
            raise ValueError(f"--seed0 must be >= 0, got {args.seed0}")
        env_kwargs, env = json_env_kwargs(args.env_kwargs, env_id)
        env.close()
        if not args.no_cache:
            _check_writable(args.cache, "--cache")
        elites = max(1, min(OracleSettings.elites, args.population // 2))
        settings = OracleSettings(population=args.population, iterations=args.iterations, elites=elites)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    seeds = list(range(args.seed0, args.seed0 + args.episodes))
    cache = None if args.no_cache else oracle_cache_dir(args.cache, env_id)
    print(f"{env_id}: oracle on {len(seeds)} scenarios, seeds {seeds[0]}-{seeds[-1]}, {args.workers} worker(s)")
    t = time.perf_counter()
    recs = run_oracle(env_id, seeds, env_kwargs, settings, args.workers, cache, progress=True)
    wall = time.perf_counter() - t
    s = summary(recs)

    def pct(d):
        return f"{100 * d['rate']:.1f} % [{100 * d['lo']:.1f}, {100 * d['hi']:.1f}] ({d['k']}/{s['episodes']})"

    print(f"no-action overturned     {pct(s['no_action_overturned'])}")
    print(f"scripted family: saved   {pct(s['family_saved'])}")
    print(f"oracle: crane saved      {pct(s['saved'])}")
    print(f"oracle: saved with load  {pct(s['saved_with_load'])}")
    if recs[0]["env"].startswith("CraneLift"):
        print(f"oracle: success          {pct(s['success'])}")
    print(f"replays exact: {s['replay_exact']}")
    print(
        f"cost: {s['rollouts_mean']:.0f} rollouts and {s['wall_s_mean']:.1f} s of one worker per scenario "
        f"(solved now: wall {wall:.1f} s for {len(seeds)} scenarios, {args.workers} worker(s)); "
        f"200 scenarios ~ {200 * s['wall_s_mean'] / args.workers / 60:.0f} min with {args.workers} workers"
    )
    if cache is not None:
        print(f"cache: {cache_folder(cache, cache_key(env_id, env_kwargs, settings))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
