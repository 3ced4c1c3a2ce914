"""Operators for the crane environments: scripted responses and stable-baselines3 glue.

- :mod:`agents.scripted`: the paper's tilt responses, a lift operator and a load moment limiter;
- :mod:`agents.policies`: ``make_policy(name_or_path, env)``;
- :mod:`agents.training`: env construction, algorithms, hyperparameters, the ``train.py`` CLI;
- :mod:`agents.evaluation`: the ``evaluate.py`` CLI (policies on one fixed scenario set).
"""

from agents.policies import POLICY_NAMES, make_policy
from agents.scripted import (
    DropLoadOnTilt,
    LiftOperator,
    LoadMomentLimiter,
    NoAction,
    RaiseBoomOnTilt,
    RetractAndRaise,
    StopOnTilt,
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
    "LoadMomentLimiter",
]
