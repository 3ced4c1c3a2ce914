"""CraneRecover: keep the crane upright after a ground failure under a loaded outrigger."""

from __future__ import annotations

from crane_env.envs.scenario import ScenarioRanges, uniform
from crane_env.envs.tasks.base import PAD_FRICTION, Task, check_version


class RecoverTask(Task):
    """Recover: the crane stands near its stability limit, often moving (a valve already open:
    slewing, lowering the boom or paying the rope out), and the ground under its most loaded
    outrigger fails at a random time (case study 1). With the release action a fifth action
    drops the payload, at a cost.

    Reward terms: ``alive`` (per step upright) and ``release`` (once, on releasing the payload),
    then the common ones."""

    name = "recover"
    own_terms = ("alive", "release")
    release_by_default = True

    @classmethod
    def default_ranges(cls, version: int = 0, difficulty: str = "standard") -> ScenarioRanges:
        check_version(version, difficulty)
        if version == 0:
            return ScenarioRanges(load_fraction=(0.75, 0.97), failure_probability=1.0, failure_time=(1.0, 8.0))
        return cls.v1_ranges(difficulty)

    @classmethod
    def v1_ranges(cls, difficulty: str) -> ScenarioRanges:
        """v1: steel pads (``PAD_FRICTION``); "standard" is v0's draw, "easy" a lighter load on
        shallower failures, "hard" a load nearer the limit on deeper ones, moving more often, at
        the longer radii (boom at most 55 deg up, telescope from 12 m) where the payload that
        fraction asks for stays under ``max_payload`` (6 t): over the standard poses the cap
        binds in about half the draws (44 of seeds 30000-30099), so a higher fraction alone
        changed nothing there; over these poses in 6 of 60."""
        base = dict(failure_probability=1.0, failure_time=(1.0, 8.0), pad_friction=PAD_FRICTION)
        per = {
            "easy": dict(load_fraction=(0.6, 0.85), failure_depth=(0.2, 0.6)),
            "standard": dict(load_fraction=(0.75, 0.97), failure_depth=(0.3, 1.0)),
            "hard": dict(
                load_fraction=(0.85, 1.0),
                failure_depth=(0.5, 1.0),
                moving_probability=0.9,
                elevation_deg=(25.0, 55.0),
                telescope=(12.0, 16.0),
            ),
        }[difficulty]
        return ScenarioRanges(**base, **per)

    def draw_start_motion(self, rng, ranges):
        if rng.random() < ranges.moving_probability:
            v = uniform(rng, ranges.moving_voltage)
            kind = int(rng.integers(3))
            # slewing, lowering the boom, or paying the rope out (the load going down)
            if kind == 0:
                return ((v if rng.random() < 0.5 else -v), 0.0, 0.0, 0.0)
            return (0.0, -v, 0.0, 0.0) if kind == 1 else (0.0, 0.0, 0.0, -v)
        return (0.0, 0.0, 0.0, 0.0)

    def own_reward_terms(self, overturned, released_now):
        w = self.env.weights
        return {
            "reward_alive": w.alive * float(not overturned),
            "reward_release": -w.release * float(released_now),
        }, False
