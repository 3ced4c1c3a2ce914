"""A learned abort gate over a scripted lift operator: when to give a lift up (issue 14).

The skill the Lift task leaves to a learned operator is telling a failing support from a lift
that rocks the crane and settles: ``lift-guarded`` (:class:`~agents.scripted.TiltGuard`) lowers
the load once the base tilts 3 deg and so gives up lifts that would have settled, while
``lift-sequenced`` alone lifts through the tilt and overturns where the ground gives way. The
gate learns the difference from the observation, the outrigger forces above all: once the ground
under a loaded outrigger fails, its force falls toward zero while a rocking lift only moves
load between the supports.

:class:`AbortGate` runs a base operator (``lift-sequenced``) and, once its classifier's
probability that the lift is heading for an overturn exceeds ``threshold`` (latched for the
episode), does what the tilt guard does: every valve closed and a response's levers set
(``agents.scripted.RESPONSES``: the winch full out, ``set-down``, the boom down and the telescope in as
well, or ``set-down-slew``, that with the swing full toward the failing outrigger for the first
second, :data:`agents.scripted.SLEW_S`), the load to the ground. The classifier (:class:`GateNet`, a small MLP
in numpy) reads :func:`gate_features`: the observation, and the support forces against the
episode's first observation.

Training (:func:`main`; ``python -m agents.gate``):

1. :func:`collect`: the base operator's episodes on training scenarios (seeds 60000 up, ground
   failures drawn with probability 0.5: ``TRAIN_ENV_KWARGS``), every observation recorded;
2. :func:`labels`: in an episode the base operator overturns, the steps from where the ground
   failure shows on (the failing support's force halved or the tilt past 1 deg after the
   scenario's failure time: privileged, used for the labels only; in an overturn with no
   failure the last ``ALARM_WINDOW_S``) are positives; every step of a successful episode is
   a negative; the rest (before the failure of an overturn, episodes neither) is left out;
3. :func:`fit`: the MLP by weighted logistic loss (torch, Adam), positives weighted by the class
   ratio;
4. :func:`tune`: the threshold on the model-selection scenarios (seeds 10000-11999, the env's
   own ranges; 2000, since rates near 1 % do not separate on fewer): the gate's decisions are
   a function of the base operator's trajectory up to its first trigger, so one base episode per
   scenario and one episode aborted at that step give the closed-loop outcome of every
   threshold exactly, for each response tried (``--responses``). The chosen (response,
   threshold) has the best outcome score by the task's own one-off reward terms, 50 a success
   and -100 an overturn on CraneLift-v1 (:func:`choose`).

The run folder holds ``gate.npz`` (the net) and ``gate.json`` (threshold, base, response, levers,
features, the training recipe, the selection table); :func:`agents.policies.make_policy` loads
it from the folder's path.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from agents.scripted import (
    LOADED_AT_START,
    RESPONSES,
    SLEW_RESPONSES,
    WINCH_OUT,
    TiltGuard,
    slew_geometry,
    slew_step,
    support_force_indices,
)

#: the gate's format (gate.json's ``format``): 2 adds ``slew_s`` (the response's swing seconds)
GATE_FORMAT = 2
#: the formats this code reads (1: saved before ``set-down-slew``, no swing)
READABLE_GATE_FORMATS = (1, 2)
#: the training scenarios' env kwargs: ground failures drawn in half the scenarios
TRAIN_ENV_KWARGS = {"ranges": {"failure_probability": 0.5}}
#: s, the positives of an overturn without a ground failure: its last ALARM_WINDOW_S
ALARM_WINDOW_S = 3.0
#: the labels' sign of a ground failure: the failing support's force below this share of its
#: value before the failure, or the tilt past VISIBLE_TILT_DEG (deg)
VISIBLE_FORCE_SHARE = 0.5
VISIBLE_TILT_DEG = 1.0
#: the thresholds :func:`tune` tries
THRESHOLDS = (0.5, 0.8, 0.9, 0.95, 0.98, 0.99, 0.993, 0.995, 0.997, 0.998, 0.999)
THRESHOLDS += (0.9995, 0.9998, 0.9999, 0.99995, 0.99999)  # the top: a late trigger with set-down
#: the ratio features' cap
RATIO_CAP = 3.0


def feature_names(structure: dict) -> list[str]:
    """Names of the :func:`gate_features` columns for an observation ``structure`` (name -> index)."""
    from crane_env.physics.model import SUPPORT_NAMES

    names = sorted(structure, key=structure.get)
    names += [f"d_force_{n}" for n in SUPPORT_NAMES]
    names += [f"ratio_force_{n}" for n in SUPPORT_NAMES[:4]]
    return [*names, "min_ratio_loaded_outrigger"]


def gate_features(obs: np.ndarray, obs0: np.ndarray, forces: np.ndarray) -> np.ndarray:
    """(batch, n_obs + 13) features: the observations (batch, n_obs, scaled as the env gives
    them), each support force less its value in the episode's first observation ``obs0``, each
    outrigger's force over its first value (capped at ``RATIO_CAP``), and the least such ratio
    over the outriggers loaded at the start. ``forces``: the support forces' indices (8; the four
    outriggers first)."""
    o = np.asarray(obs, dtype=np.float64).reshape(-1, obs.shape[-1])
    o0 = np.asarray(obs0, dtype=np.float64).reshape(-1, obs.shape[-1])
    f, f0 = o[:, forces], o0[:, forces]
    d = f - f0
    out0 = f0[:, :4]
    ratio = np.clip(f[:, :4] / np.maximum(out0, 1.0e-3), 0.0, RATIO_CAP)
    least = np.where(out0 > LOADED_AT_START, ratio, RATIO_CAP).min(axis=1, keepdims=True)
    return np.hstack([o, d, ratio, least])


@dataclass(frozen=True)
class GateNet:
    """The classifier: features standardised by (``mean``, ``std``), tanh hidden layers, a
    logistic output, p = P(the lift is heading for an overturn)."""

    mean: np.ndarray
    std: np.ndarray
    weights: tuple[np.ndarray, ...]
    biases: tuple[np.ndarray, ...]

    def __post_init__(self):
        n = self.mean.shape[0]
        if self.std.shape != (n,) or not np.all(self.std > 0.0):
            raise ValueError("std must be positive, one per feature")
        arrays = (self.mean, self.std, *self.weights, *self.biases)
        if not all(np.all(np.isfinite(a)) for a in arrays):  # a NaN net never fires: the abort silently off
            raise ValueError("the net's mean, std, weights and biases must be finite")
        if len(self.weights) != len(self.biases) or not self.weights:
            raise ValueError("weights and biases must pair up, one layer at least")
        for w, b in zip(self.weights, self.biases, strict=True):
            if w.ndim != 2 or w.shape[1] != n or b.shape != (w.shape[0],):
                raise ValueError(f"layer shapes do not chain: {w.shape} on {n} inputs, bias {b.shape}")
            n = w.shape[0]
        if n != 1:
            raise ValueError(f"the last layer must have one output, got {n}")

    @property
    def n_features(self) -> int:
        return int(self.mean.shape[0])

    def logit(self, features: np.ndarray) -> np.ndarray:
        h = (np.asarray(features, dtype=np.float64) - self.mean) / self.std
        last = len(self.weights) - 1
        for k, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = h @ w.T + b
            if k < last:
                h = np.tanh(h)
        return h[:, 0]

    def probability(self, features: np.ndarray) -> np.ndarray:
        """(batch,) probabilities in [0, 1]."""
        z = np.clip(self.logit(features), -60.0, 60.0)
        return 1.0 / (1.0 + np.exp(-z))

    def arrays(self) -> dict[str, np.ndarray]:
        out = {"mean": self.mean, "std": self.std}
        for k, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            out[f"w{k}"], out[f"b{k}"] = w, b
        return out

    @classmethod
    def from_arrays(cls, a: dict) -> GateNet:
        n = sum(1 for k in a if re.fullmatch(r"w\d+", k))
        w = tuple(np.asarray(a[f"w{k}"], dtype=np.float64) for k in range(n))
        b = tuple(np.asarray(a[f"b{k}"], dtype=np.float64) for k in range(n))
        return cls(np.asarray(a["mean"], dtype=np.float64), np.asarray(a["std"], dtype=np.float64), w, b)


class AbortGate(TiltGuard):
    """Wraps an operator and, once ``net``'s probability of an overturn exceeds ``threshold``
    (latched for the rest of the episode), closes every valve and sets the ``levers`` (by default
    the winch full out): the tilt guard's response on a learned trigger. The first observation
    of each episode (batch row) is kept for the force features. With ``slew_s`` > 0 the swing
    goes full toward the failing outrigger for the first ``slew_s`` seconds after the trigger
    (:func:`agents.scripted.slew_direction`, decided on the triggering observation: ``set-down-slew``).
    ``probabilities`` holds the last call's; ``triggered`` says, per row, whether it has acted."""

    def __init__(
        self,
        operator: Any,
        env_or_structure: Any = None,
        net: GateNet | None = None,
        threshold: float = 0.98,
        levers: dict[int, float] | None = None,
        slew_s: float = 0.0,
        **kw,
    ):
        super().__init__(operator, env_or_structure, levers=levers, slew_s=slew_s, **kw)
        self.forces = support_force_indices(self.obs.structure)
        if not isinstance(net, GateNet):
            raise ValueError(f"net must be a GateNet, got {type(net).__name__}")
        if not (math.isfinite(threshold) and 0.0 < threshold < 1.0):
            raise ValueError(f"threshold must be in (0, 1), got {threshold!r}")
        if net.n_features != self.obs.n_obs + 13:
            raise ValueError(f"net takes {net.n_features} features, this observation gives {self.obs.n_obs + 13}")
        self.net = net
        self.threshold = float(threshold)
        self.probabilities = np.zeros(0)

    def _act(self, obs, memory):
        obs0 = self._first_observations(obs, memory)
        p = self.net.probability(gate_features(obs, obs0, self.forces))
        self.probabilities = p
        return self._respond(self._inner.copy(), p > self.threshold, memory, obs)


def save_gate(folder: str, net: GateNet, meta: dict) -> None:
    """``gate.npz`` and ``gate.json`` (meta, with the format; ``slew_s`` 0 unless meta has it) into ``folder``."""
    os.makedirs(folder, exist_ok=True)
    np.savez(os.path.join(folder, "gate.npz"), **net.arrays())
    with open(os.path.join(folder, "gate.json"), "w") as f:
        json.dump({"format": GATE_FORMAT, "slew_s": 0.0, **meta}, f, indent=1, sort_keys=True)


def is_gate_path(path: str) -> bool:
    return os.path.isfile(os.path.join(str(path), "gate.json"))


def load_gate(folder: str, env: Any, threshold: float | None = None) -> AbortGate:
    """The :class:`AbortGate` saved in ``folder`` on its base operator for ``env`` (``threshold``
    overrides the chosen one)."""
    from agents.policies import POLICY_NAMES, make_policy

    try:
        with open(os.path.join(folder, "gate.json")) as f:
            meta = json.load(f)
        with np.load(os.path.join(folder, "gate.npz")) as a:
            net = GateNet.from_arrays(dict(a))
    except (ValueError, KeyError, TypeError) as e:  # not JSON, a missing or broken array
        raise ValueError(f"{folder}: not a readable gate ({type(e).__name__}: {e})") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{folder}/gate.json must hold an object, got {type(meta).__name__}")
    fmt = meta.get("format")
    if isinstance(fmt, bool) or fmt not in READABLE_GATE_FORMATS:
        raise ValueError(f"{folder}: gate format {fmt!r}, this code reads {READABLE_GATE_FORMATS}")
    missing = [k for k in ("base", "levers", "threshold") + (("slew_s",) if fmt >= 2 else ()) if k not in meta]
    if missing:
        raise ValueError(f"{folder}/gate.json lacks {missing}")
    if meta["base"] not in POLICY_NAMES or meta["base"] == "oracle":  # scripted (a folder: a gate over itself)
        raise ValueError(f"{folder}/gate.json: base must be a scripted operator, got {meta['base']!r}")
    try:
        levers = {int(k): float(v) for k, v in dict(meta["levers"]).items()}
        thr = float(meta["threshold"] if threshold is None else threshold)
        slew = float(meta["slew_s"]) if fmt >= 2 else 0.0  # format 1: no swing
    except (TypeError, ValueError) as e:
        raise ValueError(f"{folder}/gate.json: levers, threshold or slew_s malformed ({e})") from None
    gate = AbortGate(make_policy(meta["base"], env), env, net=net, threshold=thr, levers=levers, slew_s=slew)
    names = feature_names(gate.obs.structure)
    # the net reads its columns by position: those it was trained on (agents.gate records them)
    # must be these
    if "features" in meta and list(meta["features"]) != names:
        bad = next(
            (i for i, (a, b) in enumerate(zip(meta["features"], names)) if a != b),
            min(len(names), len(meta["features"])),
        )
        raise ValueError(
            f"{folder}: the net was trained on other features than this env gives (first difference at column {bad})"
        )
    return gate


# --- data ---------------------------------------------------------------------------------------


def episode(
    env_id: str, seed: int, env_kwargs: dict | None, base: str, abort_step: int = -1, levers=None, slew_s: float = 0.0
) -> dict:
    """One episode of the base operator on scenario ``seed``: every observation (float32), the
    env's clock, the base tilt (deg), the scenario's failure time (inf without one) and support
    (-1) and the outcome. With
    ``abort_step`` >= 0 the ``levers`` (all other valves closed) act from that step on, as a
    gate triggered there, the swing toward the failing outrigger for ``slew_s`` seconds first
    (as :class:`AbortGate`)."""
    import warnings

    from agents.oracle import _env
    from agents.policies import make_policy

    env = _env(env_id, env_kwargs)
    u = env.unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pol = make_policy(base, u)
    levers = WINCH_OUT if levers is None else levers
    obs, info = env.reset(seed=seed)
    sc = info["scenario"]
    pol.reset()
    shape = env.action_space.shape
    rec_obs, rec_t, rec_tilt = [obs], [float(info["time"])], [float(info["tilt_deg"])]
    if not (math.isfinite(slew_s) and slew_s >= 0.0):
        raise ValueError(f"slew_s must be finite and >= 0, got {slew_s!r}")
    n_slew = int(round(slew_s / u.dt))
    if n_slew:
        swing, xy = slew_geometry(u)
        forces = support_force_indices(u.observation_structure)
    slew_memory: dict = {}
    k = 0
    while True:
        a = np.asarray(pol.predict(obs, deterministic=True)[0], dtype=np.float32).reshape(shape).copy()
        if 0 <= abort_step <= k:
            a[:4] = 0.0
            for j, v in levers.items():
                a[j] = v
            if n_slew:
                slew_step(a, slew_memory, obs, rec_obs[0], forces, swing, xy, n_slew)
        obs, _r, term, trunc, info = env.step(a)
        k += 1
        rec_obs.append(obs)
        rec_t.append(float(info["time"]))
        rec_tilt.append(float(info["tilt_deg"]))
        if term or trunc:
            break
    failed = sc.failure_support >= 0 and math.isfinite(sc.failure_time)
    return {
        "seed": int(seed),
        "obs": np.asarray(rec_obs, dtype=np.float32),
        "time": np.asarray(rec_t),
        "tilt_deg": np.asarray(rec_tilt),
        "failure_time": float(sc.failure_time) if failed else math.inf,
        "failure_support": int(sc.failure_support) if failed else -1,
        "overturned": bool(info["overturned"]),
        "success": bool(info.get("is_success", False)),
        "sim_error": str(info["sim_error"] or ""),
    }


def outcome_counts(recs: list[dict]) -> dict[str, int]:
    """How many of :func:`episode`'s records have a ground failure, overturn, overturn in a
    scenario with a failure, overturn after their scenario's failure time (the episode reached
    it, as the env's ``info["ground_failed"]`` reads it), and succeed."""
    failed = [math.isfinite(r["failure_time"]) for r in recs]
    return {
        "failure": sum(failed),
        "overturned": sum(bool(r["overturned"]) for r in recs),
        "overturned with a failure": sum(bool(r["overturned"]) and f for r, f in zip(recs, failed, strict=True)),
        "overturned after a failure": sum(
            bool(r["overturned"]) and f and r["time"][-1] >= r["failure_time"]
            for r, f in zip(recs, failed, strict=True)
        ),
        "success": sum(bool(r["success"]) for r in recs),
    }


def collect(env_id: str, seeds: list[int], env_kwargs: dict | None, base: str, workers: int = 1) -> list[dict]:
    """:func:`episode` of every seed, in seed order (``workers`` processes)."""
    from agents.oracle import solve_seeds

    out: dict[int, dict] = {}

    def done(r):
        out[r["seed"]] = r

    solve_seeds(episode, env_id, list(seeds), (env_kwargs, base), workers, done)
    return [out[s] for s in seeds]


def labels(rec: dict, forces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(targets, weights) per observation of an episode record (module docstring, step 2):
    in an overturn after a ground failure the positives start where the failure shows, the
    failing support's force below ``VISIBLE_FORCE_SHARE`` of its value before the failure or the
    tilt past ``VISIBLE_TILT_DEG`` (the steps between the failure and then are left out: they
    look like any lift); ``forces`` the support forces' observation indices."""
    n = len(rec["time"])
    t = rec["time"]
    if rec["overturned"]:
        if math.isfinite(rec["failure_time"]):
            kf = int(np.searchsorted(t, rec["failure_time"]))
            f = rec["obs"][:, forces[rec["failure_support"]]].astype(np.float64)
            ref = f[max(kf - 1, 0)]
            shows = (f < VISIBLE_FORCE_SHARE * ref) | (rec["tilt_deg"] > VISIBLE_TILT_DEG)
            shows[:kf] = False
            k0 = int(np.argmax(shows)) if shows.any() else n
        else:
            k0 = int(np.searchsorted(t, t[-1] - ALARM_WINDOW_S))
        y = (np.arange(n) >= k0).astype(np.float64)
        return y, y.copy()
    if rec["success"]:
        return np.zeros(n), np.ones(n)
    return np.zeros(n), np.zeros(n)


def dataset(recs: list[dict], forces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Features and targets of every labelled observation of the records."""
    xs, ys = [], []
    for r in recs:
        y, w = labels(r, forces)
        keep = w > 0.0
        if keep.any():
            o = r["obs"].astype(np.float64)
            xs.append(gate_features(o[keep], np.repeat(o[:1], int(keep.sum()), axis=0), forces))
            ys.append(y[keep])
    if not xs:
        raise ValueError("no labelled observations: the records hold no overturn and no success")
    return np.vstack(xs), np.concatenate(ys)


def fit(
    x: np.ndarray, y: np.ndarray, seed: int = 0, hidden=(64, 64), epochs: int = 15, lr: float = 1.0e-3, batch=1024
) -> GateNet:
    """The classifier by weighted logistic loss (positives weighted by the class ratio)."""
    import torch

    pos = float(y.sum())
    if pos == 0.0 or pos == len(y):
        raise ValueError("fit needs both classes")
    mean, std = x.mean(axis=0), x.std(axis=0) + 1.0e-6
    g = torch.Generator().manual_seed(int(seed))
    torch.manual_seed(int(seed))
    layers: list[Any] = []
    n = x.shape[1]
    for hdim in hidden:
        layers += [torch.nn.Linear(n, hdim), torch.nn.Tanh()]
        n = hdim
    layers.append(torch.nn.Linear(n, 1))
    net = torch.nn.Sequential(*layers).double()
    xt = torch.tensor((x - mean) / std, dtype=torch.float64)
    yt = torch.tensor(y, dtype=torch.float64)
    loss_fn = torch.nn.BCEWithLogitsLoss(pos_weight=torch.tensor((len(y) - pos) / pos, dtype=torch.float64))
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    for _ in range(epochs):
        perm = torch.randperm(len(xt), generator=g)
        for i in range(0, len(xt), batch):
            b = perm[i : i + batch]
            opt.zero_grad()
            loss = loss_fn(net(xt[b]).squeeze(1), yt[b])
            loss.backward()
            opt.step()
    lin = [m for m in net if isinstance(m, torch.nn.Linear)]
    return GateNet(
        mean,
        std,
        tuple(m.weight.detach().numpy().copy() for m in lin),
        tuple(m.bias.detach().numpy().copy() for m in lin),
    )


def first_triggers(net: GateNet, recs: list[dict], forces: np.ndarray, threshold: float) -> list[int]:
    """Per base-operator record the step at which the gate first triggers (-1: never): the
    observation at step k decides the action of step k (the episode's last observation acts on
    nothing)."""
    out = []
    for r in recs:
        o = r["obs"].astype(np.float64)[:-1]
        p = net.probability(gate_features(o, np.repeat(o[:1], len(o), axis=0), forces))
        k = np.nonzero(p > threshold)[0]
        out.append(int(k[0]) if len(k) else -1)
    return out


def tune(
    net: GateNet,
    recs: list[dict],
    forces: np.ndarray,
    env_id: str,
    env_kwargs: dict | None,
    base: str,
    thresholds=THRESHOLDS,
    workers: int = 1,
    levers: dict[int, float] | None = None,
    slew_s: float = 0.0,
) -> list[dict]:
    """The closed-loop outcome of the gate at every threshold on the scenarios of the base
    operator's records ``recs`` (module docstring, step 4), its response the ``levers`` (default
    ``WINCH_OUT``) with ``slew_s`` seconds of swing first: rows (threshold, overturned, success,
    triggered) with counts."""
    from agents.oracle import solve_seeds

    levers = dict(WINCH_OUT) if levers is None else dict(levers)

    trig = {thr: first_triggers(net, recs, forces, thr) for thr in thresholds}
    jobs = sorted({(r["seed"], k) for ks in trig.values() for r, k in zip(recs, ks, strict=True) if k >= 0})
    res: dict[tuple[int, int], tuple[bool, bool]] = {}
    by_seed: dict[int, list[int]] = {}
    for s, k in jobs:
        by_seed.setdefault(s, []).append(k)

    def done(rows):
        for s, k, o, ok in rows:
            res[(s, k)] = (o, ok)

    args = (env_kwargs, base, by_seed, levers, slew_s)
    solve_seeds(_aborted_runs, env_id, sorted(by_seed), args, workers, done)
    rows = []
    for thr in thresholds:
        over = succ = n_trig = 0
        for r, k in zip(recs, trig[thr], strict=True):
            o, ok = res[(r["seed"], k)] if k >= 0 else (r["overturned"], r["success"])
            over += o
            succ += ok
            n_trig += k >= 0
        rows.append({"threshold": thr, "overturned": over, "success": succ, "triggered": n_trig, "episodes": len(recs)})
    return rows


def _aborted_runs(env_id, seed, env_kwargs, base, by_seed, levers, slew_s=0.0):
    rows = []
    for k in by_seed[seed]:
        r = episode(env_id, seed, env_kwargs, base, abort_step=k, levers=levers, slew_s=slew_s)
        rows.append((seed, k, r["overturned"], r["success"]))
    return rows


def choose(rows: list[dict], w_success: float, w_overturn: float) -> dict:
    """The row with the best outcome score ``w_success * successes - w_overturn * overturns``
    (the task's own one-off reward terms: 50 and 100 on CraneLift-v1, so an overturn weighs two
    lifts), ties to fewer overturns, then to the higher threshold."""
    if not (w_success > 0.0 and w_overturn > 0.0):
        raise ValueError(f"the weights must be positive, got {w_success!r} and {w_overturn!r}")
    return max(
        rows, key=lambda r: (w_success * r["success"] - w_overturn * r["overturned"], -r["overturned"], r["threshold"])
    )


def _cached_collect(path: str | None, env_id, seeds, env_kwargs, base, workers) -> list[dict]:
    """:func:`collect`'s records, from the cache file ``path`` where its key matches: the env,
    the seeds, the kwargs, the base operator and the hash of the sources that decide an outcome
    (:func:`agents.oracle.code_hash`; a physics or operator edit recollects)."""
    from agents.oracle import code_hash

    key = {"env": env_id, "seeds": [seeds[0], len(seeds)], "kwargs": env_kwargs, "base": base, "v": 2}
    key = json.dumps({**key, "code": code_hash()})
    if path and os.path.isfile(path):
        with np.load(path, allow_pickle=True) as a:
            if str(a["key"]) == key:
                return list(a["records"])
    recs = collect(env_id, seeds, env_kwargs, base, workers)
    if path:
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        np.savez(path, key=np.array(key), records=np.array(recs, dtype=object))
    return recs


def main(argv: list[str] | None = None) -> int:
    import gymnasium as gym

    import crane_env  # noqa: F401
    from agents.oracle import code_hash
    from agents.policies import POLICY_NAMES, make_policy
    from agents.training import _check_writable, check_env_id, cpu_count

    p = argparse.ArgumentParser(description="Train a learned abort gate over a scripted lift operator.")
    p.add_argument("--env", default="CraneLift-v1", help="env id")
    p.add_argument("--base", default="lift-sequenced", help="the base operator (a make_policy name)")
    p.add_argument("--episodes", type=int, default=10_000, help="training scenarios")
    p.add_argument("--seed0", type=int, default=60_000, help="first training scenario seed")
    p.add_argument("--select-episodes", type=int, default=2000, help="model-selection scenarios")
    p.add_argument("--select-seed0", type=int, default=10_000, help="first model-selection seed")
    p.add_argument("--seed", type=int, default=0, help="the classifier's seed (init, shuffling)")
    p.add_argument("--epochs", type=int, default=15, help="training epochs")
    p.add_argument(
        "--responses",
        default="winch-out,set-down,set-down-slew",
        help=f"the responses the selection tries beside the thresholds (of {', '.join(RESPONSES)})",
    )
    p.add_argument("--workers", type=int, default=min(2, cpu_count()), help="worker processes")
    p.add_argument("--cache", default=os.path.join("out", "gate"), help="folder for the episode records")
    p.add_argument("--out", default=os.path.join("runs", "gate"), help="run folder")
    args = p.parse_args(argv)
    try:
        env_id = check_env_id(args.env)
        if min(args.episodes, args.select_episodes, args.workers, args.epochs) < 1:
            raise ValueError("--episodes, --select-episodes, --epochs and --workers must be >= 1")
        responses = [r.strip() for r in args.responses.split(",") if r.strip()]
        bad = [r for r in responses if r not in RESPONSES]
        if bad or not responses:
            raise ValueError(f"--responses must name some of {', '.join(RESPONSES)}, got {args.responses!r}")
        if min(args.seed0, args.select_seed0, args.seed) < 0:
            raise ValueError("--seed0, --select-seed0 and --seed must be >= 0")
        env = gym.make(env_id)
        if env.unwrapped.task.name != "lift":
            raise ValueError(f"--env: the gate guards a lift, so a CraneLift id, got {env_id!r}")
        if args.base not in POLICY_NAMES or args.base == "oracle":
            raise ValueError(f"--base must be a scripted operator's name, got {args.base!r}")
        make_policy(args.base, env)  # refuses an operator of the other task
        _check_writable(args.cache, "--cache")
        _check_writable(args.out, "--out")  # a file there is refused too: not a folder
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    forces = support_force_indices(env.unwrapped.observation_structure)
    train_seeds = list(range(args.seed0, args.seed0 + args.episodes))
    sel_seeds = list(range(args.select_seed0, args.select_seed0 + args.select_episodes))
    cache = os.path.join(args.cache, env_id)
    recs = _cached_collect(
        os.path.join(cache, f"train_{args.seed0}_{args.episodes}.npz"),
        env_id,
        train_seeds,
        TRAIN_ENV_KWARGS,
        args.base,
        args.workers,
    )
    try:
        x, y = dataset(recs, forces)
        if y.min() == y.max():  # the fit needs both classes
            missing = "positive" if y.max() == 0 else "negative"
            raise ValueError(f"the {len(recs)} training episodes give no {missing} step")
    except ValueError as e:
        print(f"error: {e}: raise --episodes (or the base operator overturns nowhere / everywhere)", file=sys.stderr)
        return 2
    print(f"{env_id}: {len(recs)} training episodes of {args.base}, {len(y)} labelled steps, {int(y.sum())} positive")
    c = outcome_counts(recs)
    print(
        f"  {c['failure']} with a ground failure; {c['overturned']} overturn, {c['overturned with a failure']} of them "
        f"with a failure, {c['overturned after a failure']} after its time; {c['success']} succeed"
    )
    net = fit(x, y, seed=args.seed, epochs=args.epochs)
    sel = _cached_collect(
        os.path.join(cache, f"select_{args.select_seed0}_{args.select_episodes}.npz"),
        env_id,
        sel_seeds,
        {},
        args.base,
        args.workers,
    )
    weights = env.unwrapped.weights
    rows = []
    for name in responses:
        slew = SLEW_RESPONSES.get(name, 0.0)
        for r in tune(net, sel, forces, env_id, {}, args.base, THRESHOLDS, args.workers, RESPONSES[name], slew):
            rows.append({"response": name, **r})
    best = choose(rows, weights.success, weights.overturn)
    n = len(sel)
    print(f"model selection, seeds {sel_seeds[0]}-{sel_seeds[-1]} (overturn %, success %, triggered):")
    o, s = 100 * sum(r["overturned"] for r in sel) / n, 100 * sum(r["success"] for r in sel) / n
    print(f"  {args.base}: {o:.2f} {s:.2f}")
    for r in rows:
        mark = " <- chosen" if r is best else ""
        o, s = 100 * r["overturned"] / n, 100 * r["success"] / n
        print(f"  gate {r['response']} {r['threshold']:g}: {o:.2f} {s:.2f} {r['triggered']}{mark}")
    wall = time.perf_counter() - t0
    meta = {
        "env": env_id,
        "base": args.base,
        "threshold": best["threshold"],
        "response": best["response"],
        "levers": {str(k): v for k, v in RESPONSES[best["response"]].items()},
        "slew_s": SLEW_RESPONSES.get(best["response"], 0.0),
        "features": feature_names(env.unwrapped.observation_structure),
        "train": {
            "seeds": [train_seeds[0], train_seeds[-1]],
            "env_kwargs": TRAIN_ENV_KWARGS,
            "seed": args.seed,
            "epochs": args.epochs,
            "hidden": [64, 64],
            "labelled_steps": int(len(y)),
            "positive_steps": int(y.sum()),
        },
        "selection": {
            "seeds": [sel_seeds[0], sel_seeds[-1]],
            "weights": {"success": weights.success, "overturn": weights.overturn},
            "base": {"overturned": sum(r["overturned"] for r in sel), "success": sum(r["success"] for r in sel)},
            "rows": rows,
        },
        "code": code_hash(),
        "command": "python -m agents.gate " + " ".join(argv if argv is not None else sys.argv[1:]),
        "wall_s": round(wall, 1),
    }
    save_gate(args.out, net, meta)
    print(f"wrote {args.out}: gate.npz, gate.json ({wall:.0f} s)")
    return 0


__all__ = ["AbortGate", "GateNet", "choose", "collect", "fit", "gate_features", "labels", "load_gate", "tune"]

if __name__ == "__main__":
    sys.exit(main())
