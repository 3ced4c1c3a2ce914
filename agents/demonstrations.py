"""Demonstrations from the oracle, and behaviour cloning as a warm start for PPO.

The oracle (:mod:`agents.oracle`) finds, per scenario and with privileged knowledge of it, an
open-loop action sequence that saves the crane where one exists. Replayed from the scenario's
seed, each saved sequence gives the observations a policy would have seen on the way: pairs
(observation, action) of a good response. A policy without the privileged knowledge cannot
copy the oracle everywhere (it does not know when or where the ground fails), so the pairs are
a starting point, not a target: :func:`behaviour_clone` fits the policy's mean action to them
(supervised, mean squared error on the actions as the env clips them) and PPO then trains on
from there on the task's own reward (``train.py --demos FOLDER``).

Only the scenario seeds of the demonstrations are used, never those of model selection
(``EVAL_SEED0``) or of evaluate.py's test sets: ``DEMO_SEED0`` is the first of them.

CLI (the oracle's records first, then the pairs as an ``.npz``)::

    python -m agents.oracle --env CraneRecover-v1 --episodes 300 --seed0 50000 --cache out/demos
    python -m agents.demonstrations out/demos/CraneRecover-v1/oracle --out out/demos/recover.npz
"""

from __future__ import annotations

import argparse
import dataclasses
import glob
import json
import os
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np

#: first scenario seed of the demonstration sets (disjoint from model selection at 10 000,
#: evaluate.py's test sets at 20 000 and 40 000, and the oracle's calibration set at 30 000)
DEMO_SEED0 = 50_000


@dataclass(frozen=True)
class Demonstrations:
    """Pairs of the oracle's saves: ``obs`` (n, obs_dim) float32 as the env returned them,
    ``actions`` (n, act_dim) float32 in the action space's bounds, ``episode`` (n,) the index of
    the scenario each row belongs to, ``seeds`` the scenario seeds and ``classes`` the oracle's
    outcome class of each (``agents.oracle.SAVED_KEPT`` / ``SAVED_RELEASED``); ``env_id`` and
    ``env_kwargs`` the env they were played on."""

    env_id: str
    env_kwargs: dict
    obs: np.ndarray
    actions: np.ndarray
    episode: np.ndarray
    seeds: np.ndarray
    classes: np.ndarray
    #: None: pairs of the env's own action; else the residual (``{"base", "scale", "limited"}``,
    #: :func:`agents.residual.check_residual`) whose corrections they are (:meth:`for_residual`)
    residual: dict | None = None

    def __post_init__(self):
        n = len(self.obs)
        if len(self.actions) != n or len(self.episode) != n:
            raise ValueError("Demonstrations: obs, actions and episode must have the same length")
        if n == 0:
            raise ValueError("Demonstrations: no pairs (no saved scenario among the records)")

    def save(self, path: str) -> None:
        np.savez_compressed(
            path,
            env_id=np.array(self.env_id),
            env_kwargs=np.array(json.dumps(self.env_kwargs, sort_keys=True)),
            obs=self.obs,
            actions=self.actions,
            episode=self.episode,
            seeds=self.seeds,
            classes=self.classes,
            residual=np.array(json.dumps(self.residual)),
        )

    @classmethod
    def load(cls, path: str) -> Demonstrations:
        with np.load(path) as z:
            return cls(
                env_id=str(z["env_id"]),
                env_kwargs=json.loads(str(z["env_kwargs"])),
                obs=z["obs"],
                actions=z["actions"],
                episode=z["episode"],
                seeds=z["seeds"],
                classes=z["classes"],
                residual=json.loads(str(z["residual"])) if "residual" in z.files else None,
            )

    def for_residual(self, residual: Any) -> Demonstrations:
        """The same demonstrations as pairs of a residual learner (:mod:`agents.residual`,
        ``train.py --residual``): each episode's observations are played to the base operator in
        order (its memory cleared at each episode's start, as :class:`ResidualAction` does) for
        its action b; the observation becomes the residual's (the env's, then b) and the action
        the correction that gives the demonstrated action, ``clip((a - b) / scale, -1, 1)``
        (exact where ``|a - b| <= scale``). A limited residual (``limited: true``) is refused:
        the limiter's blocking is not the demonstration's."""
        import gymnasium as gym

        import crane_env  # noqa: F401  (registers the ids)
        from agents.policies import make_policy
        from agents.residual import check_residual

        cfg = check_residual(residual)
        if cfg is None:
            raise ValueError("for_residual: give the residual ({base: name, scale: s})")
        if self.residual is not None:
            raise ValueError("for_residual: these are a residual's pairs already")
        if cfg["limited"]:
            raise ValueError("for_residual: not for a limited residual (the limiter changes the applied action)")
        env = gym.make(self.env_id, **self.env_kwargs)
        try:
            base = make_policy(cfg["base"], env.unwrapped)
            b = np.empty_like(self.actions)
            for k in range(len(self.obs)):
                if k == 0 or self.episode[k] != self.episode[k - 1]:
                    base.reset()
                b[k] = np.asarray(base.predict(self.obs[k])[0], dtype=np.float32).reshape(-1)
        finally:
            env.close()
        corr = np.clip((self.actions - b) / cfg["scale"], -1.0, 1.0).astype(np.float32)
        return dataclasses.replace(
            self, obs=np.concatenate([self.obs, b], axis=1).astype(np.float32), actions=corr, residual=cfg
        )


def load_records(folder: str) -> list[dict]:
    """The oracle's per-scenario records under ``folder`` (an oracle cache folder, or a parent
    of one: every ``seed_*.json`` below it), in seed order, each with the env kwargs of its
    cache key (``key.json``: the oracle's records do not repeat them). Records of different keys
    (env, env kwargs, oracle settings, code) are refused: name the one folder to use."""
    if not os.path.isdir(folder):
        raise ValueError(f"demonstrations: {folder!r} is not a folder of oracle records")
    by_seed: dict[int, dict] = {}
    keys: dict[str, str] = {}
    for p in sorted(glob.glob(os.path.join(folder, "**", "seed_*.json"), recursive=True)):
        key_file = os.path.join(os.path.dirname(p), "key.json")
        if not os.path.isfile(key_file):
            raise ValueError(f"demonstrations: {p} has no key.json beside it (not an oracle cache folder)")
        with open(key_file) as f:
            key = json.load(f)
        keys[json.dumps(key, sort_keys=True)] = os.path.dirname(p)
        with open(p) as f:
            rec = json.load(f)
        rec["env_kwargs"] = key.get("env_kwargs") or {}
        by_seed[int(rec["seed"])] = rec
    if not by_seed:
        raise ValueError(f"demonstrations: no oracle records (seed_*.json) under {folder!r}")
    if len(keys) > 1:
        raise ValueError(
            f"demonstrations: {folder!r} holds records of {len(keys)} oracle runs with different keys "
            f"(env kwargs, settings or code): name one of {sorted(keys.values())}"
        )
    return [by_seed[s] for s in sorted(by_seed)]


def collect(records: list[dict], env_kwargs: dict | None = None, saved_only: bool = True) -> Demonstrations:
    """Replay each record's action sequence from its seed and keep the (observation, action)
    pairs; ``saved_only`` keeps the scenarios the oracle saved. The replay must end in the
    record's outcome (the oracle's replays are exact), else ValueError."""
    import gymnasium as gym

    import crane_env  # noqa: F401  (registers the ids)
    from agents.oracle import CLASS_NAMES, SAVED_RELEASED

    CLASS_IDS = {name: k for k, name in CLASS_NAMES.items()}

    if not records:
        raise ValueError("demonstrations: no records")
    env_ids = {r["env"] for r in records}
    if len(env_ids) != 1:
        raise ValueError(f"demonstrations: records of several envs {sorted(env_ids)}")
    env_id = env_ids.pop()
    if env_kwargs is None:
        kws = {json.dumps(r.get("env_kwargs") or {}, sort_keys=True) for r in records}
        if len(kws) != 1:
            raise ValueError("demonstrations: records played with different env kwargs")
        env_kwargs = json.loads(kws.pop())
    env = gym.make(env_id, **env_kwargs)  # with its TimeLimit, as the oracle played it
    obs_rows, act_rows, ep_rows, seeds, classes = [], [], [], [], []
    try:
        for rec in records:
            saved = bool(rec["saved"])
            if saved_only and not saved:
                continue
            actions = np.asarray(rec["actions"], dtype=np.float32)
            obs, _ = env.reset(seed=int(rec["seed"]))
            k = 0
            info: dict[str, Any] = {}
            while True:
                if k >= len(actions):
                    raise ValueError(f"demonstrations: seed {rec['seed']}: the sequence ends before the episode")
                obs_rows.append(obs)
                act_rows.append(actions[k])
                ep_rows.append(len(seeds))
                obs, _, term, trunc, info = env.step(actions[k])
                k += 1
                if term or trunc:
                    break
            if bool(info["overturned"]) == saved:
                raise ValueError(f"demonstrations: seed {rec['seed']} does not replay to the oracle's outcome")
            seeds.append(int(rec["seed"]))
            classes.append(CLASS_IDS.get(rec.get("class", ""), SAVED_RELEASED + int(bool(rec["saved_with_load"]))))
    finally:
        env.close()
    if not obs_rows:
        raise ValueError("demonstrations: no saved scenario among the records")
    low, high = env.action_space.low, env.action_space.high
    return Demonstrations(
        env_id=env_id,
        env_kwargs=dict(env_kwargs),
        obs=np.asarray(obs_rows, dtype=np.float32),
        actions=np.clip(np.asarray(act_rows, dtype=np.float32), low, high),
        episode=np.asarray(ep_rows, dtype=np.int64),
        seeds=np.asarray(seeds, dtype=np.int64),
        classes=np.asarray(classes, dtype=np.int64),
    )


def behaviour_clone(
    model: Any,
    demos: Demonstrations,
    epochs: int = 30,
    batch_size: int = 256,
    learning_rate: float = 1e-3,
    seed: int = 0,
    holdout: float = 0.1,
) -> dict[str, Any]:
    """Fit the policy of an SB3 on-policy ``model`` (PPO / A2C, a Gaussian ``MlpPolicy``) to
    ``demos``: its mean action is regressed on the demonstrated action (mean squared error; the
    log standard deviation, i.e. PPO's exploration, is left as it is). With VecNormalize on the
    model's env its observation statistics are first set from the demonstrations (mean and
    variance of their observations), so that the policy sees them as PPO will. A share
    ``holdout`` of the scenarios (whole episodes) is kept out of the fit to report the
    generalisation error. Returns the losses per epoch (train and held-out)."""
    import torch
    from stable_baselines3.common.policies import BasePolicy
    from stable_baselines3.common.vec_env import VecNormalize

    if epochs < 0 or batch_size < 1 or not 0.0 <= holdout < 1.0:
        raise ValueError("behaviour_clone: epochs >= 0, batch_size >= 1 and 0 <= holdout < 1 needed")
    obs_space = model.observation_space
    if demos.obs.shape[1:] != obs_space.shape or demos.actions.shape[1:] != model.action_space.shape:
        raise ValueError(
            f"behaviour_clone: demonstrations of shape obs {demos.obs.shape[1:]}, actions "
            f"{demos.actions.shape[1:]} do not fit the model's spaces {obs_space.shape}, {model.action_space.shape}"
        )
    obs = demos.obs.astype(np.float64)
    vn = model.get_vec_normalize_env()
    if isinstance(vn, VecNormalize) and vn.norm_obs:
        vn.obs_rms.mean = obs.mean(axis=0)
        vn.obs_rms.var = obs.var(axis=0)
        vn.obs_rms.count = float(len(obs))
        obs = vn.normalize_obs(obs)
    rng = np.random.default_rng(seed)
    n_ep = int(demos.episode.max()) + 1
    held = rng.permutation(n_ep)[: min(int(round(holdout * n_ep)), n_ep - 1)]
    is_held = np.isin(demos.episode, held)
    policy = model.policy
    device = policy.device
    x = torch.as_tensor(obs, dtype=torch.float32, device=device)
    y = torch.as_tensor(demos.actions, dtype=torch.float32, device=device)
    train_idx = np.flatnonzero(~is_held)
    held_idx = np.flatnonzero(is_held)
    params = list(policy.pi_features_extractor.parameters())
    params += list(policy.mlp_extractor.policy_net.parameters()) + list(policy.action_net.parameters())
    opt = torch.optim.Adam(params, lr=learning_rate)
    torch.manual_seed(seed)

    def mean_action(rows):  # as ActorCriticPolicy.get_distribution computes the Gaussian's mean
        features = BasePolicy.extract_features(policy, x[rows], policy.pi_features_extractor)
        latent_pi = policy.mlp_extractor.forward_actor(features)
        return policy.action_net(latent_pi)

    def loss_of(rows) -> float:
        with torch.no_grad():
            return float(torch.mean((mean_action(rows) - y[rows]) ** 2)) if len(rows) else float("nan")

    history = {"train": [loss_of(train_idx)], "held_out": [loss_of(held_idx)]}
    policy.set_training_mode(True)
    for _ in range(int(epochs)):
        perm = rng.permutation(train_idx)
        for b in range(0, len(perm), batch_size):
            rows = perm[b : b + batch_size]
            loss = torch.mean((mean_action(rows) - y[rows]) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()
        history["train"].append(loss_of(train_idx))
        history["held_out"].append(loss_of(held_idx))
    policy.set_training_mode(False)
    return {
        "pairs": int(len(demos.obs)),
        "scenarios": n_ep,
        "held_out_scenarios": int(len(held)),
        "epochs": int(epochs),
        "loss": history,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="Oracle records -> demonstration pairs (.npz).")
    p.add_argument("records", help="folder of oracle records (seed_*.json below it)")
    p.add_argument("--out", required=True, help="the .npz to write (.npz is added to a name without it)")
    p.add_argument("--all", action="store_true", help="keep the scenarios the oracle did not save too")
    args = p.parse_args(argv)
    from agents.training import _check_writable

    out = args.out if args.out.endswith(".npz") else args.out + ".npz"  # what np.savez writes
    try:
        if not os.path.basename(args.out):
            raise ValueError(f"--out must name a file, got {args.out!r}")
        if os.path.isdir(out):
            raise ValueError(f"--out {out!r} is a folder")
        _check_writable(os.path.dirname(os.path.abspath(out)), "--out")
        demos = collect(load_records(args.records), saved_only=not args.all)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    demos.save(out)
    print(
        f"{demos.env_id}: {len(demos.seeds)} scenarios, {len(demos.obs)} pairs "
        f"({int((demos.classes == 2).sum())} saved with the load) -> {out}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
