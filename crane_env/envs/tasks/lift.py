"""CraneLift: move the hook to a target and arrive with little sway, without tipping."""

from __future__ import annotations

import math

import numpy as np

from crane_env.envs.observation import N_COMMON, ObsEntry
from crane_env.envs.scenario import LiftScenario, ScenarioRanges, uniform
from crane_env.envs.tasks.base import PAD_FRICTION, Task, sway_peak
from crane_env.physics.measures import M_HOOK

#: the sway (rad) under which an arrival at the target counts
ARRIVAL_SWAY = math.radians(2.0)
#: v1: the progress term's bound per control step, m of distance gained or lost
PROGRESS_CAP = 1.0


class LiftTask(Task):
    """Lift: the target is the hook position of a reachable pose (slewed by ``target_swing``,
    elevation, telescope and rope from the start ranges, radius and height in
    ``target_radius`` / ``target_height``); the payload a share of the smallest static tipping
    payload (the compliant one, with which the crane stands on its supports) over the start, the
    target and the slew between them. Success: the hook within
    ``target_tolerance`` of the target with both sway angles under 2 degrees.

    Reward terms: ``progress`` (metres of distance to the target gained) and ``success`` (once),
    then the common ones."""

    name = "lift"
    scenario_type = LiftScenario
    observation_extras = (
        ObsEntry("target_dx", "m", 10.0, "target minus hook position, world x"),
        ObsEntry("target_dy", "m", 10.0, "target minus hook position, world y"),
        ObsEntry("target_dz", "m", 10.0, "target minus hook position, world z"),
    )
    own_terms = ("progress", "success")
    has_success = True

    @classmethod
    def v1_ranges(cls, difficulty: str):
        """v1: steel pads (``PAD_FRICTION``); "standard" keeps v0's share of ground failures
        (0.2) but shallower ones a careful operator survives, "easy" none, "hard" more and
        deeper failures under heavier loads."""
        per = {
            "easy": dict(failure_probability=0.0),
            "standard": dict(failure_probability=0.2, failure_depth=(0.1, 0.4)),
            "hard": dict(failure_probability=0.4, failure_depth=(0.3, 1.0), load_fraction=(0.5, 0.9)),
        }[difficulty]
        return ScenarioRanges(pad_friction=PAD_FRICTION, **per)

    #: slew angles (start and end included) at which a path's static limit is checked
    PATH_POINTS = 5

    def __init__(self, env):
        super().__init__(env)
        self.target = np.zeros(3)
        self.prev_dist = 0.0

    # ---- draws
    def draw_pose_extras(self, sampler, rng, pose, limit):
        """A target drawn as the hook position of a pose (up to 50 draws). Returns (the
        smallest compliant static tipping payload over the start pose, the target pose and both
        booms slewed along the path, kg; the scenario's target fields; whether a target fits)."""
        swing, elev, tel, rope = pose
        r = sampler.ranges
        sim = sampler.sim
        for _ in range(50):
            s2 = swing + uniform(rng, r.target_swing)
            e2 = math.radians(uniform(rng, r.elevation_deg))
            t2 = uniform(rng, r.telescope)
            r2 = uniform(rng, r.rope)
            hook = sampler.nominal_hook(s2, e2, t2, r2)
            radius = math.hypot(hook[0], hook[1])
            if not (r.target_radius[0] <= radius <= r.target_radius[1]):
                continue
            if not (r.target_height[0] <= hook[2] <= r.target_height[1]):
                continue
            lim = limit
            for k in range(self.PATH_POINTS):
                sk = swing + (s2 - swing) * k / (self.PATH_POINTS - 1)
                lim = min(lim, sim.static_payload_limit(sk, e2, t2, r2, compliant=True))
                if k == 0 and math.copysign(1.0, sk) == math.copysign(1.0, swing) and sk == swing:
                    continue  # the start pose itself: its limit is ``limit`` (the same call, bit for bit)
                lim = min(lim, sim.static_payload_limit(sk, elev, tel, rope, compliant=True))
            target = (float(hook[0]), float(hook[1]), float(hook[2]))
            return lim, {"target": target, "target_pose": (s2, e2, t2, r2)}, True
        return limit, {}, False

    # ---- episode
    def distance(self) -> float:
        """Distance of the hook to the target, m."""
        m = self.env.sim.measures
        d = self.target - m[M_HOOK : M_HOOK + 3]
        return float(math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]))

    def begin_episode(self) -> None:
        self.target = np.array(self.env.scenario.target, dtype=np.float64)
        self.prev_dist = self.distance()

    def fill_extras(self, obs: np.ndarray) -> None:
        m = self.env.sim.measures
        obs[N_COMMON : N_COMMON + 3] = self.target - m[M_HOOK : M_HOOK + 3]

    def own_reward_terms(self, overturned, released_now):
        w = self.env.weights
        dist = self.distance()
        success = dist < self.env.target_tolerance and sway_peak(self.env.sim.measures) < ARRIVAL_SWAY
        gained = self.prev_dist - dist
        if self.env.version >= 1:  # bounded per step (a hook moves well under 1 m in a control step)
            gained = max(-PROGRESS_CAP, min(PROGRESS_CAP, gained))
        terms = {
            "reward_progress": w.progress * gained,
            "reward_success": w.success * float(success),
        }
        self.prev_dist = dist
        return terms, success

    def info(self, info: dict) -> None:
        info["target_distance"] = self.distance()
