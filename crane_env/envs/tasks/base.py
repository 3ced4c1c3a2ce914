"""The task interface and the reward terms every task shares."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from crane_env.envs.observation import N_COMMON, ObsEntry
from crane_env.envs.scenario import Scenario, ScenarioRanges
from crane_env.physics.measures import M_SWAY

if TYPE_CHECKING:  # pragma: no cover
    from crane_env.envs.crane import CraneEnv

#: sway (rad) that the sway term charges 1 per step (each of the two angles)
SWAY_SCALE = 0.2
#: v1: the sway term's cap, in units of its weight per step (both angles together): reached at
#: a sway of 0.2 rad (11.5 deg) in one plane; v0 had none (an empty hook swinging 62 deg cost
#: 19 per step)
SWAY_CAP = 1.0
#: the task versions (``CraneEnv(version=...)``: the ids' -v0 / -v1)
VERSIONS = (0, 1)
#: the named difficulties of the v1 ranges (``CraneEnv(difficulty=...)``)
DIFFICULTIES = ("easy", "standard", "hard")
#: v1: mu_s of the outrigger pads, steel pads on site ground (soil, gravel, timber mats) [assumed];
#: the wheels keep the paper's three levels
PAD_FRICTION = (0.4, 0.7)


class Task:
    """One task. Subclasses set the class attributes and override the hooks they need.

    Hooks are called by :class:`~crane_env.envs.crane.CraneEnv` with itself as ``env``: the
    env's simulator (``env.sim``; its named measures ``env.sim.measures``), reward weights
    (``env.weights``), tilt limit and the episode's scenario (``env.scenario``).
    """

    #: the task's name (``CraneEnv(task=...)``)
    name: str = ""
    #: the scenario class this task draws and replays
    scenario_type: type[Scenario] = Scenario
    #: observation entries after the common ones (``observation.COMMON``)
    observation_extras: tuple[ObsEntry, ...] = ()
    #: the task's own reward terms (each a weight of RewardWeights), before the common ones
    own_terms: tuple[str, ...] = ()
    #: the terms every task has
    common_terms: tuple[str, ...] = ("tilt", "margin", "sway", "effort", "overturn")
    #: whether the release action (a fifth action) is on by default
    release_by_default: bool = False
    #: whether the task has a success condition (``info["is_success"]``)
    has_success: bool = False

    def __init__(self, env: CraneEnv):
        self.env = env

    # ---- configuration
    @classmethod
    def default_ranges(cls, version: int = 0, difficulty: str = "standard") -> ScenarioRanges:
        """The ranges this task draws from by default at ``version`` (v0 has one set; v1 one per
        name of ``DIFFICULTIES``)."""
        check_version(version, difficulty)
        return ScenarioRanges() if version == 0 else cls.v1_ranges(difficulty)

    @classmethod
    def v1_ranges(cls, difficulty: str) -> ScenarioRanges:
        return ScenarioRanges(pad_friction=PAD_FRICTION)

    @property
    def reward_names(self) -> tuple[str, ...]:
        return self.own_terms + self.common_terms

    @property
    def n_obs(self) -> int:
        return N_COMMON + len(self.observation_extras)

    # ---- scenario draws (called by the sampler in this order)
    def draw_pose_extras(self, sampler, rng, pose, limit) -> tuple[float, dict, bool]:
        """Inside the start-pose loop: (the static limit the payload share applies to, the
        scenario fields this task adds, whether the draw is usable)."""
        return limit, {}, True

    def draw_start_motion(self, rng, ranges: ScenarioRanges) -> tuple[float, float, float, float]:
        """The valve voltages (V) the crane is moving at when the agent takes over."""
        return (0.0, 0.0, 0.0, 0.0)

    # ---- episode
    def begin_episode(self) -> None:
        """After the simulator's reset (and the start motion): set up the task's episode state."""

    def fill_extras(self, obs: np.ndarray) -> None:
        """The physical values of ``observation_extras`` into ``obs[N_COMMON:]``."""

    def evaluate(self, action: np.ndarray, tilt: float, overturned: bool, released_now: bool):
        """(reward terms ``{"reward_<name>": value}`` in ``reward_names`` order, success)."""
        own, success = self.own_reward_terms(overturned, released_now)
        terms = dict(own)
        terms.update(self.common_reward_terms(action, tilt, overturned))
        return terms, success

    def own_reward_terms(self, overturned: bool, released_now: bool) -> tuple[dict, bool]:
        return {}, False

    def common_reward_terms(self, a: np.ndarray, tilt: float, overturned: bool) -> dict:
        env = self.env
        w = env.weights
        m = env.sim.measures
        margin = env.observed_margin
        rel_tilt = tilt / env.tilt_limit
        sway = (m[M_SWAY] / SWAY_SCALE) ** 2 + (m[M_SWAY + 1] / SWAY_SCALE) ** 2
        if env.version >= 1:  # every term bounded per step
            rel_tilt = min(rel_tilt, 1.0)
            sway = min(sway, SWAY_CAP)
            margin = max(margin, 0.0)
        return {
            "reward_tilt": -w.tilt * rel_tilt**2,
            "reward_margin": -w.margin * max(0.0, w.margin_threshold - margin),
            "reward_sway": -w.sway * sway,
            "reward_effort": -w.effort * float(a[0] * a[0] + a[1] * a[1] + a[2] * a[2] + a[3] * a[3]),
            "reward_overturn": -w.overturn * float(overturned),
        }

    def info(self, info: dict) -> None:
        """Add the task's own info keys."""


def check_version(version: int, difficulty: str) -> None:
    """ValueError unless ``version`` is one of ``VERSIONS`` and ``difficulty`` one of
    ``DIFFICULTIES`` (v0 knows only "standard")."""
    if isinstance(version, (bool, np.bool_)) or not isinstance(version, (int, np.integer)) or version not in VERSIONS:
        raise ValueError(f"version must be one of {VERSIONS}, got {version!r}")
    if difficulty not in DIFFICULTIES or (version == 0 and difficulty != "standard"):
        allowed = DIFFICULTIES if version else ("standard",)
        raise ValueError(f"difficulty must be one of {allowed} at version {version}, got {difficulty!r}")


def sway_peak(m: np.ndarray) -> float:
    """The larger of the two sway angles, rad."""
    return max(abs(m[M_SWAY]), abs(m[M_SWAY + 1]))


__all__ = ["Task", "SWAY_SCALE", "SWAY_CAP", "VERSIONS", "DIFFICULTIES", "PAD_FRICTION", "check_version", "sway_peak"]
