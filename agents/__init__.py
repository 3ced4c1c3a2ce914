"""Operators for the crane environments: scripted responses and stable-baselines3 glue.

- :mod:`agents.scripted`: the paper's tilt responses, the lift operators, the load-moment
  limiters (the load-chart one, and v0 on the dynamic stability margin) and the tilt guard;
- :mod:`agents.gate`: a learned abort gate over a scripted lift operator (when to give a lift
  up: a classifier on the observation and the support forces, :class:`AbortGate`);
- :mod:`agents.oracle` (the privileged upper bound per scenario), :mod:`agents.reactive` (the
  best reaction to a ground failure), :mod:`agents.demonstrations` (their saves as pairs);
- :mod:`agents.policies`: ``make_policy(name_or_path, env)`` (a name, a model ``.zip`` or a
  train.py run folder; each model with its own normalisation statistics, ``stats_path``);
- :mod:`agents.training`: env construction, algorithms, hyperparameters and their checks, the
  ``train.py`` CLI (run folders, stop signals, safety figures in the logs);
- :mod:`agents.evaluation`: the ``evaluate.py`` CLI (policies on one fixed scenario set, one
  output folder per env, bounded intervals);
- Ray (the ``scale`` extra, issue 16): :mod:`agents.distributed` (``evaluate.py --ray``),
  :mod:`agents.sweep` (``train.py --sweep``), :mod:`agents.rllib_engine` (``train.py --engine
  rllib``) and :mod:`agents.rllib_policy` (its checkpoints as policies).
"""

from agents.policies import POLICY_NAMES, make_policy
from agents.scripted import (
    DropLoadOnTilt,
    LiftOperator,
    LoadChartLimiter,
    LoadMomentLimiter,
    NoAction,
    RaiseBoomOnTilt,
    RetractAndRaise,
    SequencedLiftOperator,
    StopOnTilt,
    TiltGuard,
)

__all__ = [
    "POLICY_NAMES",
    "make_policy",
    "NoAction",
    "StopOnTilt",
    "RaiseBoomOnTilt",
    "DropLoadOnTilt",
    "RetractAndRaise",
    "LiftOperator",
    "SequencedLiftOperator",
    "LoadChartLimiter",
    "LoadMomentLimiter",
    "TiltGuard",
    "AbortGate",
    "GateNet",
]


def __getattr__(name: str):
    # agents.gate on first use (``python -m agents.gate`` would otherwise find it imported)
    if name in ("AbortGate", "GateNet"):
        from agents import gate

        return getattr(gate, name)
    raise AttributeError(f"module 'agents' has no attribute {name!r}")
