"""Gymnasium environments over the full crane model (mechanics + hydraulics).

One Env class over the :class:`~crane_env.physics.Simulator` with a task object chosen once
(dm_control style, :mod:`crane_env.envs.tasks`): ``task="lift"`` is ``CraneLift-v0``,
``task="recover"`` is ``CraneRecover-v0``. The env steps the physics through one doorway,
:meth:`Simulator.control <crane_env.physics.Simulator.control>`, and reads the simulator's
named measures; the observation is built in :mod:`crane_env.envs.observation`.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from crane_env.envs.observation import COMMON, MARGIN_CAP, OBS_BOUND, observe_common, scale_and_clip, table
from crane_env.envs.sampler import PREROLL, ScenarioSampler
from crane_env.envs.scenario import RewardWeights, Scenario, ScenarioRanges, check_number
from crane_env.envs.tasks import TASKS, Task
from crane_env.envs.tasks.base import check_version
from crane_env.physics import Simulator, fast_scheme, reference
from crane_env.physics.measures import (
    M_HULL_GROUND_FORCE,
    M_MARGIN,
    M_NORMAL_FORCE,
    M_SWAY,
    M_TILT,
    M_TIP_GROUND_FORCE,
    M_YAW,
)
from crane_env.physics.model import N_SUPPORTS, SUPPORT_NAMES, CraneModel
from crane_env.physics.simulator import MAX_STEPS

#: v1: action[4] must exceed this to release the payload (v0: 0)
RELEASE_THRESHOLD_V1 = 0.5
#: the env's numerical schemes (``scheme``): the model's own, or ``fast_scheme`` over it
SCHEMES = ("default", "fast")
#: simulator status codes -> info["sim_error"]
_SIM_ERRORS = {
    1: "non-finite state",
    2: "singular mass matrix",
    3: "energy created (the control step made energy the drives did not put in)",
}


class CraneEnv(gym.Env):
    """Hydraulic truck crane that can tip over: lift a load (``task="lift"``) or keep the crane
    upright after a ground failure (``task="recover"``).

    ## Description
    The paper's complete crane model ("Tip-over responses of hydraulic mobile cranes"): a free
    6-DoF carrier on four outriggers and four wheels with Kelvin-Voigt, compression-only contacts
    and LuGre friction, ground that fails under a support, cabin swing, luffing boom, telescope,
    a load swaying on a rope, and the hydraulic drive (pumps, open-center valves, compressible
    oil, cylinders and motors). The agent sets the four valve voltages.

    - **Lift** (``CraneLift-v0``): move the hook from its start to a target (slew, radius, hook
      height) and arrive with little sway, without tipping. Some episodes have a ground failure.
    - **Recover** (``CraneRecover-v0``): the crane stands near its stability limit, often moving,
      and the ground under a loaded outrigger fails at a random time (case study 1); keep it from
      overturning. With ``release_action`` a fifth action drops the payload, at a cost.

    ## Action Space
    ``Box(-1, 1, (4,), float32)`` (``(5,)`` with the release action):

    | index | action | unit | scaling |
    |---|---|---|---|
    | 0 | swing valve voltage (+: counter-clockwise from above) | V | x 10, clipped to [-1, 1] |
    | 1 | boom valve voltage (+: boom up) | V | x 10, clipped |
    | 2 | telescope valve voltage (+: out) | V | x 10, clipped |
    | 3 | winch valve voltage (+: rope in, load up) | V | x 10, clipped |
    | 4 | release the payload when > 0.5 (v1; > 0 at v0) (Recover, ``release_action=True``) | - | threshold |

    Out-of-range values are clipped to [-1, 1]; a NaN or infinite action raises ValueError.
    The voltages are held for the control period (``control_period``, 0.1 s) and fed to the
    spool dynamics at every physics step (``physics_dt`` 1/600 s) inside compiled code.

    ## Observation Space
    ``Box(-50, 50, (n,), float32)``, n = 43 (Recover) or 46 (Lift); each entry is the physical
    value divided by its scale (see ``observation_table()``; every entry is of order one), then
    clipped to [-50, 50]:

    | index | observation | unit | scale |
    |---|---|---|---|
    | 0-2 | base roll, pitch, yaw (the paper's Euler angles relative to upright) | rad | 0.2, 0.2, 0.5 |
    | 3-5 | their rates | rad/s | 0.2 |
    | 6-7 | base drift x, y from the start | m | 0.5 |
    | 8-9 | sin, cos of the swing angle q7 | - | 1 |
    | 10 | swing rate | rad/s | 0.5 |
    | 11-12 | boom elevation (q8 - pi/2), its rate | rad, rad/s | 0.7, 0.1 |
    | 13-14 | telescope q9, its rate | m, m/s | 19, 0.3 |
    | 15-16 | rope length q13, its rate | m, m/s | 10, 0.7 |
    | 17-20 | load sway in / out of the luffing plane, their rates | rad, rad, rad/s, rad/s | 0.2, 0.2, 0.5, 0.5 |
    | 21-28 | normal force at outriggers a, b, c, d and wheels e, f, rear left, rear right | machine weight | 0.25 |
    | 29 | stability margin (centre of pressure to the polygon edge), capped at 5 m | m | 1 |
    | 30-37 | chamber pressures P_1, P_2 of swing, boom, telescope, winch | Pa | 25e6 |
    | 38-41 | spool positions x_sp | stroke | 1 |
    | 42 | payload on the hook | kg | 6000 |
    | 43-45 | (Lift) target minus hook position, world x, y, z | m | 10 |

    ``observation_structure`` maps each name to its index; ``observation_table()`` gives
    (index, name, unit, scale) of every entry (:mod:`crane_env.envs.observation`).

    ## Rewards
    The reward is the sum of named terms, each a constructor weight (:class:`RewardWeights`)
    and each reported in ``info`` as ``reward_<term>`` at every step (0 at reset):
    ``progress`` (Lift: metres of distance to the target gained), ``alive`` (Recover: per step
    upright), ``tilt`` (-(tilt / tilt limit)^2), ``margin`` (-(shortfall of the stability margin
    below ``margin_threshold``) in m), ``sway`` (-(sway / 0.2 rad)^2), ``effort`` (-|a|^2),
    ``overturn`` (-1 once on overturning), ``release`` (-1 once, Recover), ``success`` (+1 once,
    Lift). ``info["cost"]`` is a Safety-Gymnasium style cost: 1 while the stability margin is
    below ``margin_threshold``, else 0.

    v1 (``CraneLift-v1``, ``CraneRecover-v1``) bounds every term per step (the tilt at the tilt
    limit, the sway at ``SWAY_CAP`` = 1, i.e. 0.2 rad, the progress at 1 m) and weights them
    (``RewardWeights.for_version(1)``: tilt 0.04, margin 0.1, sway 0.02, effort 0.0025) so that
    the shaping costs at most 0.1 per step, the alive reward: no sum of them outweighs an event,
    and a Recover return orders the outcomes, crane and load kept (0 to 30) > load released, crane
    kept (release 60: -60 to -30) > overturned (overturn 100). Releasing then pays only where the
    crane would otherwise overturn with a chance over about 0.6; a load set down on the ground is
    a save like any other.

    ## Starting State
    A settled crane (static equilibrium: support deflections, rope plumb, chamber pressures
    holding the loads) in the episode's scenario: payload as a share of the pose's static
    tipping payload on level ground, friction from the paper's three levels, a small site slope
    (drawn after the payload, so a payload near the limit may not stand on it: then the crane
    starts where the settle ended, ``sim.settled`` False, and may tip with no ground failure:
    of CraneRecover-v1's seeds 0-299, 13 on "standard", 35 on "hard", none on "easy", and none
    of CraneLift-v1's, ``python benchmarks/check_starts.py [--replay]``; 8 of the 200 held-out
    seeds 20000-20199, ``--ids CraneRecover-v1 --difficulties standard --episodes 200 --seed0
    20000``), and (Recover,
    most episodes) a valve already open: that start motion runs for ``PREROLL`` = 0.5 s before
    the first observation, so the spools (which follow the levers, x_sp = 0.1 u at rest) and
    the joint rates show it; an action equal to the observed spool positions keeps the levers
    where they are. Valves are open-center with a 10 % overlap: an actuator moves only once the
    bypass has closed enough for the supply pressure to exceed its load (typically from
    0.2-0.5 of full voltage), as on the real machine. ``reset(options={"scenario": Scenario(...)})``
    replays a scenario; ``info["scenario"]`` holds the one drawn.

    ## Episode End
    Termination: overturned, i.e. the base tilts past ``tilt_limit_deg`` (25 deg) or the boom
    head touches the ground (``info["boom_on_ground"]``: the crane has fallen onto its boom,
    which can prop it up below the tilt limit); Lift: the hook is
    within ``target_tolerance`` of the target with sway under 2 degrees; a numerical failure of
    the simulator (``info["sim_error"]`` says what; the observation, the reward and the info stay
    finite, read at the last finite state). A failure is charged as an overturn
    (``reward_overturn``, no success), so no policy gains from one; ``info["overturned"]`` stays
    what the crane did.
    Truncation: the time limit (``max_episode_steps`` of the registration: 600 steps = 60 s
    for Lift, 300 = 30 s for Recover), applied by Gymnasium's TimeLimit; never a termination.
    A step after termination (Gymnasium leaves it undefined: call ``reset``) is, at v1, an
    absorbing state: no physics, reward 0 and every term 0, ``terminated`` again,
    ``info["after_termination"] = True`` (False in every other v1 info, reset's included); v0
    stepped the physics on and charged the overturn (or paid the success) again at every such
    step.

    ## Arguments
    ``task`` (a name of :data:`crane_env.envs.tasks.TASKS`), ``model`` (a
    :class:`~crane_env.physics.CraneModel`), ``ranges`` (:class:`ScenarioRanges`),
    ``reward_weights`` (:class:`RewardWeights`), ``control_period`` (s), ``tilt_limit_deg``,
    ``release_action`` (Recover), ``target_tolerance`` (m),
    ``render_mode`` ("rgb_array": a 3D perspective frame; "human": a live 3D viewer served as a
    web page, :mod:`crane_env.envs.viewer`), ``render_width``, ``render_height`` (pixels),
    ``camera`` (a preset name or a dict of :class:`~crane_env.envs.render.Camera` fields),
    ``version`` (0 or 1: the ids' suffix sets it), ``difficulty`` (v1: "easy", "standard",
    "hard", named sets of ``ScenarioRanges``; ``ranges`` given as a dict applies over them),
    ``scheme`` ("default": the model's own numerical scheme, the reference crane's 1/600 s that
    every bundled figure uses; "fast": :func:`crane_env.physics.fast_scheme` over the model, which
    sets its dt, winch substep and pressure theta: 1/300 s with the events located, within the same
    accuracy criteria and about 1.5x the env steps a
    second under random levers; ``train.py --env-kwargs scheme:fast``).
    Ranges whose draws cannot give an episode are refused at construction (ValueError naming
    the fields to check), and so are ranges whose start poses are usable (hook 1 m above the
    ground, payload over 100 kg, Lift: a reachable target) in under 2 % of a fixed-seed probe's
    draws; a reset draws up to 2,000 start poses. Reward weights lie in [0, 1e9].

    ## Version History
    - v1 (issue 14; the physics of issue 13): the task changed, not the physics, which v0 runs
      too. Every reward term bounded per step and the shaping weighted under the alive reward
      (see Rewards); the release costs 60 instead of 20 (v0's reward made "always drop the
      load" the optimum) and needs the release lever past half travel (action[4] > 0.5, v0: >
      0: a policy's exploration noise around 0 dropped the load within its first steps, so it
      never saw an episode that kept it); the terminal state is absorbing; the outrigger pads draw steel-on-ground
      friction (``ScenarioRanges.pad_friction``, mu_s 0.4-0.7; v0 gave them the wheels' level,
      down to the paper's ice-like 0.08) with the site slope kept to what the pads hold; named
      difficulties; ranges checked at construction (v0 too). v0 stays registered, unchanged, for
      its bundled policies and published figures; Gymnasium warns that v1 is newer.
    - Both versions, 2026-12-25: the ``scheme`` argument ("fast": the same physics on a faster
      numerical scheme, :func:`crane_env.physics.fast_scheme`); the default, and every episode
      on it, bit for bit unchanged.
    - Both versions, 2026-12-24 (fixes where they were broken; every other episode bit for bit
      the same): a simulator failure gave a NaN reward and NaN info, and is now charged as an
      overturn at the tilt limit with finite observation, reward and info; ``release_action=True``
      for Lift, whose reward has no release cost, is refused (it dropped the load for free).
    - v0: first release. Changed before any published release (so the id stays v0):
      2026-12-16, the physics step 5 ms -> 1/600 s (the hydraulic drive's accuracy) and
      falling onto the boom head ends the episode as an overturn (``info["boom_on_ground"]``).
      Same day, the architecture change (tasks as objects, the observation built here from the
      simulator's measures): trajectories bit-identical, except that the sway rates of the
      first observation after ``reset`` are now exactly 0 (they held the 1e-16 rad/s
      difference of two copies of the sway law) and a Recover scenario no longer carries the
      Lift target fields (``LiftScenario`` has them).
      Then the physics fixes of issue 13 (the physics changed, the id stays v0 until the v1 tasks):
      the rope is one spherical joint (a unit quaternion: no configuration is singular, the
      paper's q10..q12 still reported), a control step that creates energy the drives did not
      put in ends the episode with ``info["sim_error"]`` ("energy created ..."), a start is
      ``settled`` only when it is a stable equilibrium, and the payload's ``load_fraction`` is a
      share of the compliant static limit (the springs' tilt included) instead of the rigid one.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    def __init__(
        self,
        task: str = "recover",
        model: CraneModel | None = None,
        ranges: ScenarioRanges | None = None,
        reward_weights: RewardWeights | None = None,
        control_period: float = 0.1,
        tilt_limit_deg: float = 25.0,
        release_action: bool | None = None,
        target_tolerance: float = 0.5,
        render_mode: str | None = None,
        render_width: int = 640,
        render_height: int = 480,
        camera=None,
        version: int = 0,
        difficulty: str = "standard",
        scheme: str = "default",
    ):
        if not isinstance(task, str) or task not in TASKS:
            raise ValueError(f"task must be one of {tuple(TASKS)}, got {task!r}")
        check_version(version, difficulty)
        self.version = int(version)
        self.difficulty = difficulty
        if model is not None and not isinstance(model, CraneModel):
            raise ValueError(f"model must be a CraneModel, got {type(model).__name__}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.task_name = task
        self.task: Task = TASKS[task](self)
        if not isinstance(scheme, str) or scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {SCHEMES}, got {scheme!r}")
        self.scheme = scheme
        self.base_model = model if model is not None else reference()
        if scheme == "fast":
            self.base_model = fast_scheme(self.base_model)

        def from_dict(arg: str, d: dict, default):
            """Plain dicts too (YAML / JSON env kwargs): the named fields over ``default``."""
            known = [f.name for f in dataclasses.fields(default)]
            unknown = sorted(str(k) for k in d if k not in known)
            if unknown:
                raise ValueError(
                    f"{arg} has no field {', '.join(unknown)}; {type(default).__name__} has {', '.join(known)}"
                )
            return dataclasses.replace(default, **{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})

        default_ranges = self.task.default_ranges(self.version, difficulty).for_model(self.base_model)
        default_weights = RewardWeights.for_version(self.version)
        if isinstance(ranges, dict):  # over the task's default ranges
            ranges = from_dict("ranges", ranges, default_ranges)
        elif isinstance(ranges, ScenarioRanges) and difficulty != "standard":
            raise ValueError(
                f"difficulty={difficulty!r} picks the default ranges, which ranges=ScenarioRanges(...) replaces: "
                "give one of them, or ranges as a dict of fields over the difficulty's ranges"
            )
        if isinstance(reward_weights, dict):
            reward_weights = from_dict("reward_weights", reward_weights, default_weights)
        self.ranges = ranges if ranges is not None else default_ranges
        self.weights = reward_weights if reward_weights is not None else default_weights
        if not isinstance(self.ranges, ScenarioRanges):
            raise ValueError(f"ranges must be a ScenarioRanges, got {type(self.ranges).__name__}")
        if not isinstance(self.weights, RewardWeights):
            raise ValueError(f"reward_weights must be a RewardWeights, got {type(self.weights).__name__}")
        self.ranges.check_against(self.base_model)
        self.sim = Simulator(self.base_model)
        self.physics_dt = self.sim.dt
        period = check_number("control_period", control_period)
        frames = round(period / self.physics_dt) if math.isfinite(period) and 0.0 < period <= 60.0 else 0
        if frames < 1 or abs(frames * self.physics_dt - period) > 1e-6 * period:  # a float32 0.1 is 0.1
            raise ValueError(
                f"control_period must be a positive multiple of the physics step {self.physics_dt} s, "
                f"at most 60 s, got {control_period!r}"
            )
        if max(frames, PREROLL / self.physics_dt) > MAX_STEPS:  # a step or the start motion in one call
            raise ValueError(
                f"control_period={control_period!r} s (and the start motion's {PREROLL} s) at the model's "
                f"CraneModel.dt={self.physics_dt!r} s take over {MAX_STEPS} physics steps a call"
            )
        self.frame_skip = frames
        if not 1.0 <= check_number("tilt_limit_deg", tilt_limit_deg) <= 80.0:
            raise ValueError(f"tilt_limit_deg must be in [1, 80], got {tilt_limit_deg!r}")
        self.tilt_limit = math.radians(float(tilt_limit_deg))
        tol = check_number("target_tolerance", target_tolerance)
        if not (math.isfinite(tol) and tol > 0):
            raise ValueError(f"target_tolerance must be > 0, got {target_tolerance!r}")
        self.target_tolerance = tol
        if release_action is not None and not isinstance(release_action, (bool, np.bool_)):
            raise ValueError(f"release_action must be True, False or None, got {release_action!r}")
        if release_action and not self.task.release_by_default:
            # only Recover's reward has a release term: elsewhere the lever would drop the load for free
            raise ValueError(f"release_action is a Recover option: the {task} task has no release cost")
        self.release_action = self.task.release_by_default if release_action is None else bool(release_action)
        #: the release lever's travel past which the payload is dropped (v1: a deliberate push
        #: past half travel, so that a policy's exploration noise around 0 does not drop it)
        self.release_threshold = 0.0 if self.version == 0 else RELEASE_THRESHOLD_V1
        self.render_mode = render_mode
        self.sampler = ScenarioSampler(self.base_model, self.ranges, self.task, self.sim)
        # ranges whose draws cannot give an episode are refused now, not at some later reset
        self.sampler.probe()
        n_act = 5 if self.release_action else 4
        self.action_space = spaces.Box(-1.0, 1.0, (n_act,), np.float32)
        entries = COMMON + self.task.observation_extras
        self._obs_names = tuple(e.name for e in entries)
        self._obs_scale = np.array([e.scale for e in entries])
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (len(entries),), np.float32)
        self.observation_structure = {n: i for i, n in enumerate(self._obs_names)}
        self.scenario: Scenario | None = None
        self._renderer = None
        self._obs = np.zeros(len(entries))
        self._volts = np.zeros(4)
        self._prev_sway = np.zeros(2)
        self._p0 = np.zeros(3)
        self._yaw0 = 0.0
        # rendering: frame size, camera (crane_env.envs.render), frames per second of the control period
        from crane_env.envs.render import check_size, make_camera

        self.render_width = check_size("render_width", render_width)
        self.render_height = check_size("render_height", render_height)
        self.camera = make_camera(camera)
        # one frame a control period, so a recorded video plays in real time: an int where the
        # period divides a second (10 at 0.1 s), else the exact rate (10/3 at 0.3 s, 0.5 at 2 s)
        fps = 1.0 / self.dt
        self.metadata = {**self.metadata, "render_fps": round(fps) if abs(fps - round(fps)) < 1e-9 * fps else fps}

    # ------------------------------------------------------------------ properties
    @property
    def dt(self) -> float:
        """Control period, s (physics_dt * frame_skip)."""
        return self.physics_dt * self.frame_skip

    @property
    def observation_scales(self) -> np.ndarray:
        """Scale of each observation entry (physical value = observation * scale)."""
        return self._obs_scale.copy()

    @property
    def observed_margin(self) -> float:
        """The stability margin as observed (capped at ``MARGIN_CAP``), m."""
        return min(float(self.sim.measures[M_MARGIN]), MARGIN_CAP)

    @staticmethod
    def default_ranges(task: str, version: int = 0, difficulty: str = "standard") -> ScenarioRanges:
        """The scenario ranges a task draws from by default at a version and difficulty."""
        if not isinstance(task, str) or task not in TASKS:
            raise ValueError(f"task must be one of {tuple(TASKS)}, got {task!r}")
        return TASKS[task].default_ranges(version, difficulty)

    def observation_table(self) -> list[tuple[int, str, str, float]]:
        """(index, name, unit, scale) of every observation entry of this env's task."""
        return table(COMMON + self.task.observation_extras)

    # ------------------------------------------------------------------ scenario
    def sample_scenario(self) -> Scenario:
        """Draw one episode's scenario from ``self.ranges`` with ``self.np_random``."""
        return self.sampler.sample(self.np_random)

    def _model_for(self, sc: Scenario) -> CraneModel:
        return self.sampler.model_for(sc)

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        # until this reset has succeeded there is no episode: a reset refused half way (bad
        # options, a draw that finds no start, a scenario the simulator refuses) leaves none
        # behind, and step() asks for a reset
        self.scenario = None
        if options is None:
            options = {}
        if not isinstance(options, dict):
            raise ValueError(f"options must be a dict or None, got {type(options).__name__}")
        unknown = sorted(str(k) for k in options if k != "scenario")
        if unknown:
            raise ValueError(f"options has no key {', '.join(unknown)}; reset knows 'scenario'")
        sc = options.get("scenario")
        kind = self.task.scenario_type
        if sc is None:
            sc = self.sample_scenario()
        elif isinstance(sc, dict):
            try:
                sc = kind(**sc)
            except TypeError as e:  # a key the scenario does not have, or one it needs
                names = ", ".join(f.name for f in dataclasses.fields(kind))
                raise ValueError(f"options['scenario'] is not a {kind.__name__} ({names}): {e}") from None
        elif not isinstance(sc, kind):
            raise ValueError(f"options['scenario'] must be a {kind.__name__} or a dict, got {type(sc).__name__}")
        sim = self.sim
        sim.set_model(self._model_for(sc))
        # a slope the friction cannot hold raises ValueError (sampled slopes stay below it)
        sim.reset(
            swing=sc.swing,
            elevation=sc.elevation,
            telescope=sc.telescope,
            rope=sc.rope,
            payload=sc.payload,
            drive="hydraulic",
        )
        sim.command_valves(sc.initial_voltages)
        self.scenario = sc
        if any(v != 0.0 for v in sc.initial_voltages):
            # the crane is already moving when the agent takes over: run the start motion for
            # PREROLL s so spools, joint rates and sway show it (failures come later)
            sim.advance(PREROLL)
        self._p0 = sim.base_position
        self._yaw0 = float(sim.measures[M_YAW])
        self._released = False
        self._overturned = False
        self._boom_down = False
        self._terminated = False
        self._success = False
        # a failure in the start motion is said at once; the first step ends the episode
        self._sim_error = _SIM_ERRORS.get(sim.status, f"status {sim.status}") if sim.status != 0 else ""
        self._prev_sway[:] = sim.measures[M_SWAY : M_SWAY + 2]
        self.task.begin_episode()
        obs = self._observe()
        if obs is None:  # the start state is not finite: say so, the first step ends the episode
            self._sim_error = "non-finite observation"
            obs = np.nan_to_num(self._obs, nan=0.0)
        self._last_obs = obs
        info = self._info({f"reward_{k}": 0.0 for k in self.task.reward_names})
        self._end_info(info, False)
        if self.render_mode == "human":
            self.render()
        return self._last_obs.astype(np.float32), info

    def step(self, action):
        a, released_now, run = self._begin_step(action)
        if run:
            self.sim.control(self._volts, self.frame_skip)  # the physics: one compiled call
        out = self._finish_step(a, released_now)
        if self.render_mode == "human":
            self.render()
        return out

    def _begin_step(self, action) -> tuple[np.ndarray, bool, bool]:
        """Check and clip the action, release the payload if asked, set the valve voltages.
        Returns (the clipped action, whether the payload was released now, whether the physics
        is to run: False after a simulator failure). The vector env runs the physics of many
        envs between this and :meth:`_finish_step`."""
        try:
            a = np.asarray(action)
            if a.dtype.kind not in "biufO":  # complex (its imaginary part would be dropped), strings
                raise TypeError
            if a.dtype.kind == "O" and not all(isinstance(x, numbers.Real) for x in a.flat):
                raise TypeError  # objects: real numbers only (not strings, complex numbers, None)
            a = a.astype(np.float64, copy=False)
        except (TypeError, ValueError, OverflowError):  # OverflowError: an int past the float range
            raise ValueError(f"action must be {self.action_space.shape[0]} real numbers, got {action!r}") from None
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"action must be finite, got {action!r}")
        if self.scenario is None:
            raise RuntimeError("call reset() before step()")
        return self._apply_action(a)

    def _apply_action(self, a: np.ndarray) -> tuple[np.ndarray, bool, bool]:
        """:meth:`_begin_step` after its checks: ``a`` a finite float64 array of the action's
        shape (the vector env checks a batch of them at once), clipped here."""
        a = np.minimum(np.maximum(a, -1.0), 1.0)
        if self._terminated and self.version >= 1:
            # v1: the terminal state is absorbing (no physics, no reward; see _finish_step)
            return a, False, False
        sim = self.sim
        released_now = False
        if self.release_action and a[4] > self.release_threshold and sim.payload > 0.0:
            sim.drop_load()
            released_now = True
            self._released = True
        np.multiply(a[:4], 10.0, out=self._volts)  # V; a is finite and clipped
        return a, released_now, sim.status == 0

    def _finish_step(self, a: np.ndarray, released_now: bool):
        """Observation, reward terms, termination and info after the physics of a step."""
        if self._terminated and self.version >= 1:
            # a step after termination (Gymnasium leaves it undefined: call reset): v1 stays in
            # the terminal state, reward 0 and every term 0, terminated again
            info = self._info({f"reward_{k}": 0.0 for k in self.task.reward_names})
            self._end_info(info, self._success, after_termination=True)
            return self._last_obs.astype(np.float32), 0.0, True, False, info
        sim = self.sim
        status = sim.status
        if status != 0:
            self._sim_error = _SIM_ERRORS.get(status, f"status {status}")
            obs = self._last_obs  # the last finite observation
        else:
            obs = self._observe()
            if obs is None:
                self._sim_error = "non-finite observation"
                obs = self._last_obs
            else:
                self._last_obs = obs
        m = sim.measures
        tilt = float(m[M_TILT])
        # overturned: tilted past the limit, or fallen onto the boom head, the boom's length, the
        # superstructure or the carrier's corners at any tilt (a crane that rests on them has
        # tipped over, even when they prop it up below the limit)
        boom_down = bool(m[M_TIP_GROUND_FORCE] > 0.0 or m[M_HULL_GROUND_FORCE] > 0.0)
        overturned = bool(tilt > self.tilt_limit or boom_down)
        self._boom_down = boom_down
        if self._sim_error:
            # a numerical failure is charged exactly as an overturn at the tilt limit (no alive
            # reward, the tilt term at its bound, the overturn once, no success), so no policy
            # gains from one; the other terms are read at the last finite state, and none may
            # carry a non-finite value into the reward
            terms, _ = self.task.evaluate(a, self.tilt_limit, True, released_now)
            terms = {k: (v if math.isfinite(v) else 0.0) for k, v in terms.items()}
            if "reward_success" in terms:
                terms["reward_success"] = 0.0
            success = False
        else:
            terms, success = self.task.evaluate(a, tilt, overturned, released_now)
        reward = float(sum(terms.values()))
        terminated = bool(overturned or success or self._sim_error)
        self._overturned = overturned
        self._terminated = terminated
        self._success = bool(success)
        info = self._info(terms)
        self._end_info(info, bool(success))
        return obs.astype(np.float32), reward, terminated, False, info

    # ------------------------------------------------------------------ observation, info
    def _observe(self) -> np.ndarray | None:
        """The scaled, clipped observation at the simulator's current measures (and the sway
        kept for the next step's finite-difference rate); None when an entry is not finite."""
        m = self.sim.measures
        obs = self._obs
        observe_common(m, self._p0[0], self._p0[1], self._yaw0, self._prev_sway, self.dt, obs)
        self._prev_sway[:] = m[M_SWAY : M_SWAY + 2]
        self.task.fill_extras(obs)
        if not scale_and_clip(obs, self._obs_scale, OBS_BOUND):
            return None
        return obs.copy()

    def _end_info(self, info: dict, success: bool, after_termination: bool = False) -> None:
        """The info's last keys, the same at reset and at every step (as Gymnasium's MuJoCo envs
        keep one key set): ``is_success`` (False at reset), and at v1 ``after_termination``
        (True only on a step after termination, the absorbing state)."""
        info["is_success"] = success
        if self.version >= 1:
            info["after_termination"] = after_termination

    def _info(self, terms: dict) -> dict:
        sim = self.sim
        sc = self.scenario
        m = sim.measures
        fn = m[M_NORMAL_FORCE : M_NORMAL_FORCE + N_SUPPORTS].copy()
        margin = self.observed_margin
        info = dict(terms)
        info["cost"] = float(margin < self.weights.margin_threshold)
        info["support_forces"] = fn
        info["tilt_deg"] = math.degrees(m[M_TILT])
        info["loaded_supports"] = fn > 0.0
        info["stability_margin"] = margin
        info["ground_failed"] = bool(sc.failure_support >= 0 and sim.t >= sc.failure_time)
        info["failed_support"] = SUPPORT_NAMES[sc.failure_support] if sc.failure_support >= 0 else None
        info["payload_released"] = self._released
        info["overturned"] = self._overturned
        info["boom_on_ground"] = self._boom_down
        info["sim_error"] = self._sim_error
        info["time"] = sim.t
        info["scenario"] = sc
        self.task.info(info)
        if self._sim_error:  # the measures of a failed state may not be finite: report none that is not
            for k, v in info.items():
                if isinstance(v, float) and not math.isfinite(v):
                    info[k] = 0.0
                elif isinstance(v, np.ndarray) and v.dtype.kind == "f" and not np.isfinite(v).all():
                    info[k] = np.nan_to_num(v, nan=0.0, posinf=0.0, neginf=0.0)
        return info

    # ------------------------------------------------------------------ rendering
    def render(self):
        """``rgb_array``: the frame, (render_height, render_width, 3) uint8 (crane_env.envs.render);
        ``human``: updates the live 3D viewer (crane_env.envs.viewer, a web page), returns None."""
        if self.render_mode is None:
            return None
        if self._renderer is None:
            if self.render_mode == "human":
                from crane_env.envs.viewer import CraneViewer

                self._renderer = CraneViewer(fps=self.metadata["render_fps"], camera=self.camera)
                self._renderer.follow(self)
            else:
                from crane_env.envs.render import CraneRenderer

                self._renderer = CraneRenderer(self.render_width, self.render_height, self.camera)
        return self._renderer.render(
            self.sim,
            self.scenario,
            target=getattr(self.scenario, "target", None),
            released=getattr(self, "_released", False),
            overturned=getattr(self, "_overturned", False),
        )

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
