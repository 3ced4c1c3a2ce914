"""Ray for evaluate.py: the episodes as tasks on Ray actors, and the Ray connection every
scale-out module shares (:func:`init_ray`).

``evaluate.py --ray`` starts a local Ray in-process; ``evaluate.py --ray auto`` (or ``--ray
HOST:6379``) joins a running cluster (``ray start --head`` on one machine, ``ray start
--address HOST:6379`` on the others). The work is divided as on the local-process path
(:func:`agents.evaluation.evaluate`: each policy's seeds split into ``--workers`` chunks) and
every chunk runs through the same :func:`agents.evaluation.run_episodes` with the same
arguments (the env kwargs among them), so on the same seeds the table is identical. What Ray
adds: ``--workers`` actors that may sit on any node of a cluster, each receiving every policy's
files once (through the object store, so the model zips need not exist on the other nodes),
chunks handed to whichever actor is free, and the results streamed back under a progress bar as
they finish.
"""

from __future__ import annotations

import io
import os
import sys
import tarfile
import tempfile
import warnings
from typing import Any

#: the folder that holds the crane_env and agents packages (put on the Ray workers' path)
PROJECT_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: never shipped to a cluster: numba caches (per machine), byte code, run outputs
_EXCLUDES = ["**/__pycache__/**", "*.pyc", "*.nbi", "*.nbc"]


def require_ray(what: str) -> None:
    """ValueError (an ``error:`` line of the CLIs) when Ray is not installed."""
    import importlib.util

    if importlib.util.find_spec("ray") is None:
        raise ValueError(f'{what} needs Ray: pip install -e ".[scale]" (ray[tune,rllib]==2.60.0)')


def _is_local(address: str | None) -> bool:
    return address is None or address in ("", "local")


def init_ray(address: str | None = None, num_cpus: int | None = None, quiet: bool = True) -> bool:
    """Connect this process to Ray; True when this call did it (the caller then shuts Ray down).

    An initialised Ray (a test's, or a caller's with its own settings) is reused and False
    returned. ``address`` None or ``"local"``: a local Ray started in-process with ``num_cpus``
    CPUs (default: all), whose workers import crane_env and agents from this checkout (the
    project folder goes first on their ``PYTHONPATH``, so they share the numba cache).
    Otherwise a cluster address for ``ray.init`` (``"auto"``, ``"HOST:6379"``,
    ``"ray://HOST:10001"``): the two packages are shipped as the job's ``py_modules``, so the
    nodes run the driver's code (each node then compiles the numba kernels once; the nodes
    need the dependencies: ``pip install "crane_env[train,scale]"``).
    """
    import ray

    if ray.is_initialized():
        return False
    kw: dict[str, Any] = {"include_dashboard": False}
    if _is_local(address):
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # a local Ray reports nowhere
        path = os.pathsep.join(p for p in (PROJECT_ROOT, os.environ.get("PYTHONPATH", "")) if p)
        kw["runtime_env"] = {"env_vars": {"PYTHONPATH": path}}
        kw["address"] = "local"  # a new Ray even where RAY_ADDRESS is set or a `ray start` cluster runs
        if num_cpus is not None:
            kw["num_cpus"] = int(num_cpus)
    else:
        import agents
        import crane_env

        kw["address"] = address
        kw["runtime_env"] = {
            "py_modules": [os.path.dirname(crane_env.__file__), os.path.dirname(agents.__file__)],
            "excludes": _EXCLUDES,
        }
    if quiet:
        kw["logging_level"] = "warning"
    ray.init(**kw)
    return True


def shutdown_ray(started: bool) -> None:
    if started:
        import ray

        ray.shutdown()


def cluster_cpus() -> int:
    import ray

    return int(ray.cluster_resources().get("CPU", 1))


# --- policies as files that travel ---------------------------------------------------------


def _policy_files(policy: str) -> tuple[str, bytes] | None:
    """A policy's files as (relative path of the policy inside the archive, tar bytes); None
    for a scripted operator (a name). For an SB3 zip: the zip and, as make_policy reads them,
    its own normalisation statistics (:func:`agents.policies.stats_path`: ``best_model.zip``'s
    ``best_model_vecnormalize.pkl``, a checkpoint's, the zoo's ``<env>/vecnormalize.pkl`` or the
    ``vecnormalize.pkl`` beside it), the ``config.yml`` beside it and the ``config.yml`` one
    folder up (checkpoints). For a folder (an RLlib checkpoint or run): the checkpoint it
    resolves to."""
    if not (policy.endswith(".zip") or os.sep in policy or os.path.exists(policy)):
        return None
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w") as tar:
        if os.path.isdir(policy):
            from agents.rllib_policy import resolve_checkpoint

            ckpt = resolve_checkpoint(policy)
            tar.add(ckpt, arcname="p/" + os.path.basename(ckpt))
            rel = "p/" + os.path.basename(ckpt)
        else:
            from agents.policies import stats_path

            path = os.path.abspath(policy)
            here, name = os.path.dirname(path), os.path.basename(path)
            rel = "p/m/" + name
            tar.add(path, arcname=rel)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # said once by evaluate.py's own load
                stats = stats_path(path)
            if stats is not None:  # beside the zip or in <stem>/: the same relative path on the actor
                tar.add(stats, arcname="p/m/" + os.path.relpath(stats, here).replace(os.sep, "/"))
            if os.path.isfile(os.path.join(here, "config.yml")):
                tar.add(os.path.join(here, "config.yml"), arcname="p/m/config.yml")
            up = os.path.join(os.path.dirname(here), "config.yml")
            if os.path.isfile(up):
                tar.add(up, arcname="p/config.yml")
    return rel, buf.getvalue()


class _EvalWorker:
    """A Ray actor: unpacks every policy's files once, then runs chunks of episodes with
    :func:`agents.evaluation.run_episodes` (the local path's function)."""

    def __init__(self, bundles: dict[str, tuple[str, bytes] | None]):
        self.dir = tempfile.mkdtemp(prefix="crane_eval_")
        self.local: dict[str, str] = {}
        for i, (policy, bundle) in enumerate(bundles.items()):
            if bundle is None:
                self.local[policy] = policy
                continue
            rel, data = bundle
            root = os.path.join(self.dir, str(i))
            with tarfile.open(fileobj=io.BytesIO(data)) as tar:
                tar.extractall(root, filter="data")
            self.local[policy] = os.path.join(root, rel)

    def where(self) -> str:
        import socket

        return f"{socket.gethostname()}:{os.getpid()}"

    def run(
        self,
        k: int,
        env_id: str,
        policy: str,
        seeds: list[int],
        n_trace: int,
        env_kwargs: dict | None = None,
        records: dict | None = None,
    ):
        from agents.evaluation import run_episodes

        out = run_episodes(env_id, self.local[policy], seeds, n_trace, env_kwargs, records)
        for e in out:
            e["policy"] = policy  # the spec given, not the unpacked copy's path
        return k, out


def run_jobs_ray(calls: list[tuple], workers: int, address: str | None = None) -> list[list[dict]]:
    """``[run_episodes(*c) for c in calls]`` (each call ``(env_id, policy, seeds, n_trace,
    env_kwargs, records)``, ``records`` the oracle's sequences for the policy ``oracle``, as
    :func:`agents.evaluation.evaluate` makes them), in call order, computed on ``workers`` Ray
    actors (at most one per CPU of the cluster), each chunk handed to whichever actor is free.
    Starts (and afterwards stops) a local Ray unless one is initialised or ``address`` names a
    cluster."""
    import ray

    calls = [tuple(c) for c in calls]
    started = init_ray(address)
    try:
        n = max(1, min(int(workers), cluster_cpus(), len(calls)))
        if n < workers:
            print(f"ray: {n} evaluation actors (the cluster has {cluster_cpus()} CPUs)", file=sys.stderr)
        bundles = ray.put({p: _policy_files(p) for p in dict.fromkeys(c[1] for c in calls)})
        actor_cls = ray.remote(num_cpus=1)(_EvalWorker)
        actors = [actor_cls.remote(bundles) for _ in range(n)]
        results: list[Any] = [None] * len(calls)
        pending, queue, idle = {}, list(enumerate(calls)), list(actors)
        bar = _progress(sum(len(c[2]) for c in calls))
        try:
            while queue or pending:
                while queue and idle:
                    k, call = queue.pop(0)
                    a = idle.pop(0)
                    pending[a.run.remote(k, *call)] = a
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    idle.append(pending.pop(ref))
                    k, out = ray.get(ref)
                    results[k] = out
                    bar.update(len(out))
        finally:
            bar.close()
            for a in actors:
                ray.kill(a)
        return results
    finally:
        shutdown_ray(started)


def _progress(total: int):
    try:
        from tqdm.auto import tqdm

        return tqdm(total=total, unit="episode", desc="ray evaluate", file=sys.stderr, mininterval=1.0)
    except ImportError:  # pragma: no cover - tqdm comes with the train extra

        class _Bar:
            def update(self, n):
                pass

            def close(self):
                pass

        return _Bar()


# --- the CLI doors (train.py and evaluate.py call these; issue 16) -------------------------


def add_evaluate_arguments(p) -> None:
    """evaluate.py's ``--ray [ADDRESS]``."""
    p.add_argument(
        "--ray",
        nargs="?",
        const="local",
        default=None,
        metavar="ADDRESS",
        help="run the episodes as Ray tasks: on a local Ray started here (no ADDRESS) or on a cluster "
        "(auto, HOST:6379); --workers actors, the same numbers as without --ray",
    )


def add_train_arguments(p) -> None:
    """train.py's ``--sweep``, ``--engine``, ``--env-runners`` and ``--ray``."""
    p.add_argument("--sweep", default=None, metavar="FILE.yml", help="a Ray Tune sweep of SB3 trials (agents.sweep)")
    p.add_argument(
        "--engine",
        default="sb3",
        choices=("sb3", "rllib"),
        help="rllib: PPO on RLlib's env runners (agents.rllib_engine)",
    )
    p.add_argument("--env-runners", type=int, default=None, help="--engine rllib: remote env runners (Ray actors; 2)")
    p.add_argument(
        "--ray",
        default=None,
        metavar="ADDRESS",
        help="--sweep / --engine rllib: a Ray cluster to run on (auto, HOST:6379); default: a local Ray",
    )


def wants_ray(args) -> bool:
    """Whether train.py's arguments ask for a sweep or the RLlib engine."""
    return getattr(args, "sweep", None) is not None or getattr(args, "engine", "sb3") != "sb3"


def train_main(args) -> int:
    """train.py with ``--sweep`` or ``--engine rllib``: run it, print the summary, 2 on a usage error."""
    import json

    try:
        require_ray("--sweep" if args.sweep is not None else "--engine rllib")
        if args.sweep is not None:
            if args.engine != "sb3":
                raise ValueError("--sweep runs SB3 trials: leave --engine at sb3")
            from agents.sweep import run_sweep

            summary = run_sweep(args)
            best = summary["best"]
            summary = {
                k: summary[k] for k in ("sweep", "folder", "trials", "errors", "unfinished", "wall_time_s", "score")
            }
            summary["best"] = best  # the variants' table is in the folder's sweep_summary.json
        else:
            from agents.rllib_engine import train_rllib

            summary = train_rllib(args)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(json.dumps(summary, indent=2, default=str))
    return 0
