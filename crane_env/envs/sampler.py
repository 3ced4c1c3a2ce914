"""Drawing an episode's scenario and building the model it runs on."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from crane_env.envs.scenario import FRICTION_LEVELS, PAD_MU_C_RATIO, Scenario, ScenarioRanges, uniform
from crane_env.physics import Ground, Simulator, poses
from crane_env.physics.model import N_SUPPORTS, CraneModel, Gravity

#: the outrigger pads are the first supports (model.SUPPORT_NAMES: a-d, then the wheels)
N_OUTRIGGERS = 4
#: the hook must hang at least this high above the ground at the start, m
MIN_HOOK_HEIGHT = 1.0
#: payloads below this are not drawn (a start pose whose static limit allows less is redrawn), kg
MIN_PAYLOAD = 100.0
#: a ground failure starts no earlier than this after the episode's start, s (the start motion
#: runs for ``PREROLL`` first)
PREROLL = 0.5


class NoUsablePose(ValueError):
    """No start pose of the ranges was usable within a draw's limit."""


class ScenarioSampler:
    """Draws scenarios for one task from ``ranges`` on ``base_model``, with the env's simulator
    (static limits and nominal poses are evaluated on it; its state is overwritten).

    The payload is ``load_fraction`` times the *compliant* static tipping payload of the start
    pose on the outriggers (``Simulator.static_payload_limit``, default ``compliant=True``): the
    largest payload with which the crane stands on its Kelvin-Voigt supports on level ground,
    what ``reset`` finds ``settled`` (Lift: the smallest over its path). It lies up to a few per
    cent under the rigid hand balance of a load-moment chart (``compliant=False``), so a fraction
    under 1 starts settled on level ground; the site slope, drawn afterwards, is not in it."""

    #: start poses drawn in one ``sample`` before it gives up (ValueError). Where the ranges'
    #: true usable share is at least the probe's ``MIN_USABLE_SHARE``, a reset gives up with a
    #: chance under (1 - 0.02) ** 2000 = 3e-18 (a share the probe's 8 draws overestimate is
    #: rarely much lower). Up to 50 draws every scenario is the one the earlier limit of 50 drew:
    #: the limit only decides where a draw ends that used to raise.
    MAX_DRAWS = 2000
    #: ranges whose start poses are usable in fewer of the probe's draws are refused
    MIN_USABLE_SHARE = 0.02

    def __init__(self, base_model: CraneModel, ranges: ScenarioRanges, task, sim: Simulator):
        self.last_draws = 0  # start poses the last ``sample`` drew
        self.base_model = base_model
        self.ranges = ranges
        self.task = task
        self.sim = sim
        #: the supports with the friction levels of recent scenarios (``model_for``): (base
        #: support's id, mu_s, mu_c) -> (that support, it with the levels). The wheels' levels
        #: repeat from episode to episode, and a failing episode builds its model twice.
        self._supports: dict[tuple, tuple] = {}

    def nominal_hook(self, swing: float, elevation: float, telescope: float, rope: float) -> np.ndarray:
        """World hook position (m) of a pose with the carrier upright on its outriggers, unsettled
        (:func:`crane_env.physics.poses.hook_position`)."""
        return poses.hook_position(self.base_model, swing, elevation, telescope, rope)

    #: draws of the construction-time probe (``probe``) and its seed
    PROBE_DRAWS = 8
    PROBE_SEED = 12345

    def probe(self) -> None:
        """Refuse ranges that cannot give episodes, at construction: ``PROBE_DRAWS`` scenarios
        drawn with a fixed seed (not the env's generator: the env's draws are unchanged), the
        first set up on the simulator, and the share of start poses usable in those draws at
        least ``MIN_USABLE_SHARE`` (so that every reset finds one within ``MAX_DRAWS``).
        ValueError naming the ranges' fields otherwise."""
        rng = np.random.default_rng(self.PROBE_SEED)
        budget = round(self.PROBE_DRAWS / self.MIN_USABLE_SHARE)  # 400: more is a share under 2 %
        try:
            draws = 0
            scenarios = []
            for _ in range(self.PROBE_DRAWS):
                try:
                    scenarios.append(self.sample(rng, max_draws=budget - draws))
                except NoUsablePose:  # the budget is spent: the share is under MIN_USABLE_SHARE
                    draws += self.last_draws
                    break
                draws += self.last_draws
            if len(scenarios) < self.PROBE_DRAWS or self.PROBE_DRAWS / draws < self.MIN_USABLE_SHARE:
                raise ValueError(
                    f"only {len(scenarios)} of {draws} start poses drawn were usable (at least "
                    f"{100 * self.MIN_USABLE_SHARE:.0f} % needed, so that every reset finds one): "
                    f"{self._unusable_hint()}"
                )
            sc = scenarios[0]
            self.sim.set_model(self.model_for(sc))
            self.sim.reset(
                swing=sc.swing, elevation=sc.elevation, telescope=sc.telescope, rope=sc.rope, payload=sc.payload
            )
        except (ValueError, RuntimeError) as e:
            raise ValueError(f"these ScenarioRanges cannot give an episode: {e}") from None
        if not np.all(np.isfinite(self.sim.measures)):
            raise ValueError(f"these ScenarioRanges give a start that is not finite: {self.ranges}")

    def sample(self, rng: np.random.Generator, max_draws: int | None = None) -> Scenario:
        """One episode's scenario (every draw from ``rng``), from at most ``max_draws`` start
        poses (default ``MAX_DRAWS``; the probe's budget is smaller)."""
        r, sim, task = self.ranges, self.sim, self.task
        sim.set_model(self.base_model)  # draws must not depend on the previous episode
        extra: dict = {}
        found = False
        self.last_draws = 0
        n_max = self.MAX_DRAWS if max_draws is None else max(1, min(max_draws, self.MAX_DRAWS))
        for _ in range(n_max):
            self.last_draws += 1
            swing = uniform(rng, r.swing)
            elev = math.radians(uniform(rng, r.elevation_deg))
            tel = uniform(rng, r.telescope)
            rope = uniform(rng, r.rope)
            limit = sim.static_payload_limit(swing, elev, tel, rope, compliant=True)
            limit, extra, usable = task.draw_pose_extras(self, rng, (swing, elev, tel, rope), limit)
            payload = min(r.max_payload, uniform(rng, r.load_fraction) * limit)
            hook_z = self.nominal_hook(swing, elev, tel, rope)[2]
            if hook_z > MIN_HOOK_HEIGHT and payload > MIN_PAYLOAD and usable:
                found = True
                break
        if not found:
            raise NoUsablePose(f"no usable start pose in {n_max} draws: {self._unusable_hint()}")
        levels = list(r.friction)
        level = levels[int(rng.integers(len(levels)))]
        friction = (FRICTION_LEVELS[level],) * N_SUPPORTS
        if r.pad_friction is not None:
            # steel pads on ground: their own mu_s (the wheels keep the paper's level)
            mu_pad = uniform(rng, r.pad_friction)
            friction = ((mu_pad, PAD_MU_C_RATIO * mu_pad),) * N_OUTRIGGERS + friction[N_OUTRIGGERS:]
        # the site slope, kept to what the pads' friction holds at rest with a margin (tan < mu_c / 2)
        slope = min(math.radians(uniform(rng, r.slope_deg)), math.atan(0.5 * friction[0][1]))
        downhill = float(rng.uniform(-math.pi, math.pi))
        failing = False
        t_f = math.inf
        if rng.random() < r.failure_probability:
            failing = True  # under the most loaded outrigger, chosen below
            t_f = max(uniform(rng, r.failure_time), 2 * PREROLL)
        depth = uniform(rng, r.failure_depth)
        scale = uniform(rng, r.failure_scale)
        shape = uniform(rng, r.failure_shape)
        volts = task.draw_start_motion(rng, r)
        sc = task.scenario_type(
            payload=payload,
            swing=swing,
            elevation=elev,
            telescope=tel,
            rope=rope,
            friction=friction,
            slope=slope,
            downhill=downhill,
            failure_support=-1,
            failure_time=t_f,
            failure_depth=depth,
            failure_scale=scale,
            failure_shape=shape,
            initial_voltages=volts,
            **extra,
        )
        if failing:
            sc = replace(sc, failure_support=self.loaded_outrigger(sc))
        return sc

    def _unusable_hint(self) -> str:
        return (
            f"a usable start pose has the hook at least {MIN_HOOK_HEIGHT} m above the ground and a payload over "
            f"{MIN_PAYLOAD} kg{', and a reachable target' if self.task.name == 'lift' else ''}: check "
            f"elevation_deg, telescope, rope, load_fraction, max_payload and the target ranges of these "
            f"ScenarioRanges; got {self.ranges}"
        )

    def loaded_outrigger(self, sc: Scenario) -> int:
        """The outrigger carrying the most load in the scenario's start pose (its failure is
        the dangerous one: the crane tips towards it)."""
        self.sim.set_model(self.model_for(sc))
        self.sim.reset(swing=sc.swing, elevation=sc.elevation, telescope=sc.telescope, rope=sc.rope, payload=sc.payload)
        return int(np.argmax(self.sim.support_forces[:4]))

    #: entries of the supports' memo, cleared when full (the pads' levels are drawn anew)
    SUPPORT_MEMO = 64

    def _with_friction(self, s, mu_s: float, mu_c: float):
        """``s.with_friction(mu_s, mu_c)``, the same object for the same support and levels (a
        frozen Support: equal levels give an equal Support). Levels that are no floats (an int,
        a bool the validation refuses) are not remembered: 1 == True would find 1's entry."""
        if not (isinstance(mu_s, float) and isinstance(mu_c, float)):
            return s.with_friction(mu_s, mu_c)
        key = (id(s), mu_s, mu_c)
        hit = self._supports.get(key)
        if hit is not None and hit[0] is s:
            return hit[1]
        if len(self._supports) >= self.SUPPORT_MEMO:
            self._supports.clear()
        out = s.with_friction(mu_s, mu_c)
        self._supports[key] = (s, out)
        return out

    def model_for(self, sc: Scenario) -> CraneModel:
        """The base model with the scenario's friction, ground and site slope."""
        sups = [
            self._with_friction(s, mu_s, mu_c)
            for s, (mu_s, mu_c) in zip(self.base_model.supports, sc.friction, strict=True)
        ]
        grounds = list(self.base_model.grounds)
        if sc.failure_support >= 0:
            grounds[sc.failure_support] = Ground(
                failure_time=sc.failure_time,
                failure_depth=sc.failure_depth,
                failure_scale=sc.failure_scale,
                failure_shape=sc.failure_shape,
            )
        g = self.base_model.gravity
        return self.base_model.replace(
            supports=tuple(sups), grounds=tuple(grounds), gravity=Gravity(g=g.g, slope=sc.slope, downhill=sc.downhill)
        )
