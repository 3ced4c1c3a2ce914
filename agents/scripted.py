"""Scripted crane operators with the stable-baselines3 model call.

Every operator here reads only the observation (named entries through the env's
``observation_structure`` and scales, see :class:`ObservationReader`), never the simulator's
hidden state, and answers ``predict(obs, state=None, episode_start=None, deterministic=True)
-> (action, state)`` like an SB3 model, for one observation ``(n,)`` or a batch ``(n_envs, n)``.

Tilt responses (the paper's "Tip-over responses of hydraulic mobile cranes", case studies 1-2)
share one rule: the levers stay where they are (the action repeats the observed spool
positions, which settle at the lever position, x_sp = 0.1 u) until the base tilt,
``arccos(cos(roll) cos(pitch))`` from the observed Euler angles, exceeds ``threshold_deg``;
from then on (latched for the rest of the episode) the response's action, from all valves
closed. So "no action" continues the motion in progress (a Recover episode starts moving) and
"stop" closes every valve once tilting.

Episode memory (the latched trigger, the limiter's last margin) is per batch row and is cleared
by ``episode_start`` (SB3 passes it) or :meth:`reset`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

#: names read from the observation (the CraneEnv table)
_TILT_NAMES = ("base_roll", "base_pitch")


def _structure_and_scales(env_or_structure: Any, scales: Any = None) -> tuple[dict[str, int], np.ndarray, Any]:
    """(observation_structure, scales (n,), unwrapped env or None) from an env (wrapped or
    not, or a vector env) or from an explicit structure and scales."""
    if isinstance(env_or_structure, dict):
        if scales is None:
            raise ValueError("pass the observation scales with an observation_structure")
        return dict(env_or_structure), np.asarray(scales, dtype=np.float64), None
    base = crane_env_of(env_or_structure)
    if not hasattr(base, "observation_structure"):
        raise ValueError(f"{type(base).__name__} has no observation_structure: not a crane env")
    return dict(base.observation_structure), np.asarray(base._obs_scale, dtype=np.float64), base


def crane_env_of(env: Any) -> Any:
    """The :class:`~crane_env.envs.crane.CraneEnv` behind ``env``: the env itself, the one a
    Gymnasium wrapper holds, or a vector env's first sub-env (this package's batched envs,
    Gymnasium's and SB3's vector envs, their wrappers; a subprocess env's through its pipe):
    what an operator reads its observation layout, control period and crane from. Anything
    else is returned as it is (the caller says what it lacks)."""
    base = getattr(env, "unwrapped", env)
    if hasattr(base, "observation_structure"):
        return base
    envs = getattr(base, "envs", None)  # CraneVectorEnv, CraneSB3VecEnv, SyncVectorEnv, DummyVecEnv
    if isinstance(envs, (list, tuple)) and envs:
        return getattr(envs[0], "unwrapped", envs[0])
    if hasattr(base, "env_method"):  # an SB3 VecEnv of processes (SubprocVecEnv)
        return base.get_attr("unwrapped", [0])[0]
    if hasattr(base, "single_observation_space") and hasattr(base, "get_attr"):  # Gymnasium's AsyncVectorEnv
        return base.get_attr("unwrapped")[0]
    return base


class ObservationReader:
    """Physical values of named observation entries: ``value = obs[index] * scale``."""

    def __init__(self, env_or_structure: Any, scales: Any = None):
        self.structure, self.scales, self.env = _structure_and_scales(env_or_structure, scales)
        self.n_obs = len(self.structure)

    def __call__(self, obs: np.ndarray, name: str) -> np.ndarray:
        """(batch,) physical values of entry ``name``."""
        i = self.structure[name]
        return obs[:, i] * self.scales[i]

    def tilt(self, obs: np.ndarray) -> np.ndarray:
        """(batch,) base tilt, rad: the angle between the carrier's z axis and vertical."""
        c = np.cos(self(obs, _TILT_NAMES[0])) * np.cos(self(obs, _TILT_NAMES[1]))
        return np.arccos(np.clip(c, -1.0, 1.0))

    def has(self, name: str) -> bool:
        return name in self.structure


def _model_of(env: Any, model: Any = None):
    """The crane an operator acts on: ``model`` if given, else the env's ``base_model``, else
    the reference crane (an operator built from an observation structure alone)."""
    if model is not None:
        from crane_env.physics.model import CraneModel

        if not isinstance(model, CraneModel):
            raise ValueError(f"model must be a CraneModel, got {type(model).__name__}")
        return model
    model = getattr(env, "base_model", None)
    if model is None:
        from crane_env.physics import reference

        model = reference()
    return model


class ScriptedOperator:
    """Base class: batching, per-row episode memory, the SB3 ``predict`` signature.

    Subclasses write ``_act(obs (batch, n), memory: list[dict]) -> (batch, n_act)``. ``model``:
    the crane whose numbers (geometry, drive speeds, gravity, supports) an operator reads; by
    default the env's ``base_model`` (the reference crane when built from an observation
    structure alone).
    """

    def __init__(self, env_or_structure: Any, scales: Any = None, n_actions: int | None = None, model: Any = None):
        self.obs = ObservationReader(env_or_structure, scales)
        self.model = _model_of(self.obs.env, model)
        if n_actions is None:
            env = self.obs.env
            n_actions = int(env.action_space.shape[0]) if env is not None else 4
        if n_actions not in (4, 5):
            raise ValueError(f"n_actions must be 4 or 5 (valves, release), got {n_actions!r}")
        self.n_actions = n_actions
        self._memory: list[dict] = []

    def reset(self) -> None:
        """Forget every episode's memory (call at an episode start when not passing episode_start)."""
        self._memory = []

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        o = np.asarray(obs, dtype=np.float64)
        if o.ndim not in (1, 2) or o.shape[-1] != self.obs.n_obs:
            raise ValueError(
                f"observation must be ({self.obs.n_obs},) or a batch (n_envs, {self.obs.n_obs}), got shape {o.shape}"
            )
        if not np.isfinite(o).all():
            raise ValueError("observation must be finite (a crane env's always is)")
        single = o.ndim == 1
        o = o.reshape(1, -1) if single else o
        if len(self._memory) != o.shape[0]:
            self._memory = [{} for _ in range(o.shape[0])]
        if episode_start is not None:
            starts = np.asarray(episode_start, dtype=bool).reshape(-1)
            if starts.size != o.shape[0]:
                raise ValueError(
                    f"episode_start must hold one flag per observation row ({o.shape[0]}), got {starts.size}"
                )
            for i, s in enumerate(starts):
                if s:
                    self._memory[i] = {}
        a = np.clip(self._act(o, self._memory), -1.0, 1.0).astype(np.float32)
        return (a[0] if single else a), state

    def _zeros(self, batch: int) -> np.ndarray:
        a = np.zeros((batch, self.n_actions))
        if self.n_actions == 5:
            a[:, 4] = -1.0  # keep the payload
        return a

    def _act(self, obs: np.ndarray, memory: list[dict]) -> np.ndarray:
        """(batch, n_actions) actions for a batch of observations; the base class closes every
        valve and keeps the payload (subclasses override)."""
        return self._zeros(obs.shape[0])


def _hold_levers(reader: ObservationReader, obs: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Actions that keep each lever where it is: the observed spool positions."""
    for k, f in enumerate(("swing", "boom", "telescope", "winch")):
        a[:, k] = np.clip(reader(obs, f"spool_{f}"), -1.0, 1.0)
    return a


class NoAction(ScriptedOperator):
    """The operator does nothing: the levers stay where they are (the motion in progress goes on)
    and the payload is kept."""

    def _act(self, obs, memory):
        return _hold_levers(self.obs, obs, self._zeros(obs.shape[0]))


class TiltResponse(ScriptedOperator):
    """Zeros until the tilt exceeds ``threshold_deg`` (latched), then :meth:`response`."""

    #: default trigger, degrees of base tilt (the paper's drop-load response acts at 15 deg)
    default_threshold_deg = 5.0

    def __init__(self, env_or_structure: Any, scales: Any = None, threshold_deg: float | None = None, **kw):
        super().__init__(env_or_structure, scales, **kw)
        t = self.default_threshold_deg if threshold_deg is None else float(threshold_deg)
        if not 0.0 < t < 90.0:
            raise ValueError(f"threshold_deg must be in (0, 90), got {threshold_deg!r}")
        self.threshold = math.radians(t)

    def _act(self, obs, memory):
        a = _hold_levers(self.obs, obs, self._zeros(obs.shape[0]))
        tilt = self.obs.tilt(obs)
        for i, m in enumerate(memory):
            if tilt[i] > self.threshold:
                m["triggered"] = True
            if m.get("triggered"):
                a[i, :4] = 0.0
                a[i] = self.response(a[i])
        return a

    def response(self, a: np.ndarray) -> np.ndarray:
        """The action once triggered, written into ``a`` (zeros, release -1)."""
        return a


class StopOnTilt(TiltResponse):
    """The operator's reflex: every valve to zero once tilting (the paper's "stop" response,
    case study 2, second scenario); ``triggered`` reports when it acted."""

    def triggered(self) -> list[bool]:
        return [bool(m.get("triggered")) for m in self._memory]


class RaiseBoomOnTilt(TiltResponse):
    """Boom valve +1 (boom up: the load radius shrinks) once tilting (case study 2, first
    scenario)."""

    def response(self, a):
        a[1] = 1.0
        return a


class RetractAndRaise(TiltResponse):
    """Telescope in (-1) and boom up (+1) once tilting: both shrink the load moment."""

    def response(self, a):
        a[1] = 1.0
        a[2] = -1.0
        return a


class DropLoadOnTilt(TiltResponse):
    """Release the payload (action 4 > 0) once the tilt exceeds 15 deg (case study 1, second
    scenario); valves closed. Needs the 5-action env (CraneRecover's ``release_action``)."""

    default_threshold_deg = 15.0

    def __init__(self, env_or_structure: Any, scales: Any = None, threshold_deg: float | None = None, **kw):
        super().__init__(env_or_structure, scales, threshold_deg, **kw)
        if self.n_actions != 5:
            raise ValueError("DropLoadOnTilt needs the release action (5 actions: CraneRecover-v0 or -v1)")

    def response(self, a):
        a[4] = 1.0
        return a


class LiftOperator(ScriptedOperator):
    """Phased closed-loop lift for CraneLift: hoist, transfer with anti-sway, lower.

    Reads target minus hook (world x, y, z), the swing angle and rate, boom elevation and rate,
    telescope and rate, rope length and the rope sway, nothing else. The load's offset from the
    boom tip is ``rope sin(sway)`` in (radial, +out) and out of (tangential, +counter-clockwise)
    the luffing plane (the env's sway convention), so the tip's horizontal error is the hook's
    plus that offset, split along the boom's radial and tangential directions (the boom at
    swing q7 points along world angle q7 - pi/2 plus the base yaw).

    Phases (per batch row, in the episode memory; ``phases`` holds the last call's):

    0. **hoist** to the transfer height, ``max(start, target) + clearance`` (heights of the
       hook), the boom holding, so the load leaves the ground's vicinity before it travels.
       Ends at that height, at the rope's end, or when the hoist stalls (3 s without 5 cm of
       rise: a limiter blocking it). The winch aims at the transfer height until phase 2; where
       the boom pose lowers the tip faster than the winch makes up, the hook sinks, but not
       below the target's height in the trials (the tip's goal is ``rope_goal`` above it).
    1. **transfer**: slew on a tip-speed profile ``min(tip_speed, sqrt(2 tip_accel |e|), |e| /
       horizon)`` for the tangential error; luff and telescope toward the boom pose that puts
       the tip above the target with ``rope_goal`` of rope (the start rope clipped to
       [``min_rope``, ``max_rope``]; inverse kinematics in the luffing plane, the radius first)
       at ``luff_speed`` and ``telescope_speed`` at most; the winch holds the transfer height
       against the tip's rise and fall (feed-forward of the commanded luffing and telescope
       rates; the measured ones carry the oil columns' ringing).
    2. **lower** to the target once the tip is within ``arrive_tol`` horizontally (back to 1 if
       the error grows past twice that).

    Anti-sway in every phase: the tip's velocity command gets ``k (hook - tip)``, k = 2 zeta
    omega, omega = sqrt(g / rope) the pendulum's frequency, zeta = ``sway_damping``, k at most
    ``max_sway_gain`` (the slow luffing cannot follow a short pendulum; radially only
    ``radial_sway_share`` of it): the tip follows the load, which damps the pendulum (x'' =
    -omega^2 x - k x' for the load's offset x from the tip). Each joint takes its velocity
    command over its full-valve speed (``speeds``) with rate feedback, mapped past the
    open-centre valve's dead band (``deadbands``, measured).

    The crane's numbers come from its model (:mod:`crane_env.physics.poses`; the env's
    ``base_model``): the boom foot's radius, gravity, the telescope's stroke, the elevation
    range (``elevation_margins_deg`` inside the end stops) and the full-valve speeds. Those were
    measured on the reference crane under load (``reference_speeds``: swing 0.52 rad/s, boom
    0.077 rad/s, telescope 0.22 m/s, winch 0.67 m/s); on another crane each is scaled by the
    ratio of its hydraulic estimate (:func:`~crane_env.physics.poses.drive_speeds`) to the
    reference crane's, so the reference crane gets exactly the measured values. The tip radius
    it slews on is ``telescope cos(elevation) + boom_foot_offset`` with ``boom_foot_offset =
    boom foot radius + radius_bias``: the operator was tuned (and measured, below) with 1.65 m,
    0.14 m beyond the kinematic 1.51 m of the reference crane, and ``radius_bias`` keeps that
    tuning; 0 is the kinematic radius.

    Measured on the present physics with ``python evaluate.py --env CraneLift-v0 --policies
    lift,lift-limited-v0 [--seed0 40000]`` (200 scenarios, seeds 20000-20199): 93.5 % success
    and 5.0 % overturns alone, 59.5 % and 5.5 % behind the v0 load-moment limiter
    (:class:`LoadMomentLimiter`, ``lift-limited-v0``, which blocks hoisting, luffing down and
    slewing while the dynamic margin dips). It was developed on seeds 20000-20039 and
    30000-30059; on seeds 40000-40199, which it never saw, 87.0 % / 12.0 % alone and 60.5 % /
    5.0 % limited (v0). Its overturns mostly come in scenarios with a ground failure (7 of 10 on
    seeds 20000-20199), to which it does not respond (the tilt responses, the limiters and
    :class:`TiltGuard` are the safety layers). CraneLift-v1's figures are in the README.
    """

    #: full-valve joint speeds measured on the reference crane, rad/s, rad/s, m/s, m/s (scaled
    #: to the operator's crane by its hydraulic estimate: ``speeds``)
    reference_speeds = (0.52, 0.077, 0.22, 0.67)
    #: valve commands below which the joint does not move (open-center overlap), measured
    deadbands = (0.45, 0.5, 0.2, 0.45)
    #: m added to the boom foot's radius for the slewing radius (the tuning's 1.65 m on the
    #: reference crane, whose boom foot is 1.51 m from the swing axis)
    radius_bias = 0.14
    #: deg kept above the bottom and below the top end stop of the boom's elevation range
    elevation_margins_deg = (5.0, 3.0)

    def __init__(
        self,
        env_or_structure: Any,
        scales: Any = None,
        horizon: float = 2.0,
        tip_speed: float = 1.2,
        tip_accel: float = 0.25,
        luff_speed: float = 0.06,
        telescope_speed: float = 0.2,
        sway_damping: float = 0.7,
        max_sway_gain: float = 1.0,
        radial_sway_share: float = 0.5,
        clearance: float = 0.5,
        arrive_tol: float = 0.25,
        min_rope: float = 2.5,
        max_rope: float = 6.0,
        **kw,
    ):
        super().__init__(env_or_structure, scales, **kw)
        for n in ("target_dx", "target_dy", "target_dz"):
            if not self.obs.has(n):
                raise ValueError("LiftOperator needs the Lift observation (target_dx, dy, dz): use CraneLift-v0 or -v1")
        positive = dict(
            horizon=horizon,
            tip_speed=tip_speed,
            tip_accel=tip_accel,
            luff_speed=luff_speed,
            telescope_speed=telescope_speed,
            arrive_tol=arrive_tol,
            min_rope=min_rope,
        )
        nonnegative = dict(sway_damping=sway_damping, max_sway_gain=max_sway_gain, clearance=clearance)
        for name, v in positive.items():
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
        for name, v in nonnegative.items():
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
        if not 0.0 <= radial_sway_share <= 1.0:
            raise ValueError(f"radial_sway_share must be in [0, 1], got {radial_sway_share!r}")
        if not (math.isfinite(max_rope) and max_rope >= min_rope):
            raise ValueError(f"max_rope must be finite and >= min_rope, got {max_rope!r}")
        params = {**positive, **nonnegative, "radial_sway_share": radial_sway_share, "max_rope": max_rope}
        for name, v in params.items():
            setattr(self, name, float(v))
        self.phases: list[int] = []
        self._read_machine()

    def _read_machine(self) -> None:
        """The crane's numbers from ``self.model`` (see the class docstring)."""
        from crane_env.physics import reference

        m = self.model
        geo = m.geometry
        #: full-valve speeds, rad/s, rad/s, m/s, m/s: the reference measurements scaled by
        #: this crane's hydraulic estimate over the reference crane's
        est, est_ref = m.drive_speeds(), reference().drive_speeds()
        self.speeds = tuple(float(s * (e / r)) for s, e, r in zip(self.reference_speeds, est, est_ref, strict=True))
        self.boom_foot_offset = m.boom_foot.radius + self.radius_bias  # m
        self.telescope_range = tuple(geo.telescope_range)  # m
        lo, hi = geo.elevation_range_deg
        dlo, dhi = self.elevation_margins_deg
        self.elevation_range = (math.radians(lo + dlo), math.radians(hi - dhi))  # rad
        self.g = m.g  # m/s^2

    def _boom_goal(self, el: float, tel: float, d_radius: float, d_height: float) -> tuple[float, float]:
        """(elevation rad, telescope m) that move the boom tip by d_radius outward and d_height
        up in the luffing plane (about the boom foot), within the telescope's stroke and
        ``elevation_range``; the radius has priority (the winch makes up the height)."""
        rf = tel * math.cos(el) + d_radius
        zf = tel * math.sin(el) + d_height
        lo, hi = self.telescope_range
        tel_g = min(max(math.hypot(rf, zf), lo), hi)
        if abs(rf) <= tel_g:
            el_g = math.acos(max(rf, 0.0) / tel_g) if zf >= 0 else -math.acos(max(rf, 0.0) / tel_g)
        else:
            el_g = math.atan2(zf, rf)
        el_lo, el_hi = self.elevation_range
        return min(max(el_g, el_lo), el_hi), tel_g

    def _order(self, el: float, tel: float, el_g: float, tel_g: float) -> tuple[float, float]:
        """The boom pose to move toward now, given the goal (el_g rad, tel_g m) from the present
        (el, tel): this operator luffs and telescopes at once (:class:`SequencedLiftOperator`
        orders them)."""
        return el_g, tel_g

    def _goal_radial(self, er: float, off_r: float) -> float:
        """The tip's radial move (m, +out) the boom goal is set for, from the tip's error er
        (the hook's plus the load's radial offset off_r from the tip): er here."""
        return er

    def _profile(self, e: float, cap: float) -> float:
        """Tip speed toward an error e (m): capped, decelerating at tip_accel, linear near 0."""
        v = min(cap, math.sqrt(2.0 * self.tip_accel * abs(e)), abs(e) / self.horizon)
        return math.copysign(v, e)

    def _act(self, obs, memory):
        r = self.obs
        dx, dy, dz = r(obs, "target_dx"), r(obs, "target_dy"), r(obs, "target_dz")
        ang = np.arctan2(r(obs, "swing_sin"), r(obs, "swing_cos")) - 0.5 * math.pi + r(obs, "base_yaw")
        c, s = np.cos(ang), np.sin(ang)
        rope = np.maximum(r(obs, "rope_length"), 0.5)
        off_r = rope * np.sin(r(obs, "sway_in_plane"))  # hook minus tip, m (radial, tangential)
        off_t = rope * np.sin(r(obs, "sway_out_of_plane"))
        er = dx * c + dy * s + off_r  # the tip's error, m (radial +out, tangential +ccw)
        et = -dx * s + dy * c + off_t
        el, tel = r(obs, "boom_elevation"), r(obs, "telescope")
        el_rate, tel_rate = r(obs, "boom_rate"), r(obs, "telescope_rate")
        swing_rate = r(obs, "swing_rate")
        radius = np.maximum(tel * np.cos(el) + self.boom_foot_offset, 1.0)
        # anti-sway gain 2 zeta omega, capped where the actuators cannot follow a short pendulum
        k_sway = np.minimum(2.0 * self.sway_damping * np.sqrt(self.g / rope), self.max_sway_gain)
        vs, vb, vt, vw = self.speeds
        u = np.zeros((obs.shape[0], 4))  # wanted shares of the full-valve speeds
        self.phases = []
        for i, m in enumerate(memory):
            if "phase" not in m:
                # heights relative to the hook's start: the target is dz0 above it
                m["dz0"] = dz[i]
                m["z_transfer"] = max(0.0, dz[i]) + self.clearance
                m["phase"] = 0
                m["rope_goal"] = min(max(rope[i], self.min_rope), self.max_rope)
            dz_tr = m["z_transfer"] - (m["dz0"] - dz[i])  # the hook is dz0 - dz above its start
            e_h = math.hypot(er[i], et[i])
            if m["phase"] == 0:
                # the hoist is done, at the rope's end, or stalled (3 s without 5 cm of rise:
                # a load-moment limiter blocks it); the winch keeps its height goal
                h = m["dz0"] - dz[i]
                if h > m.get("best", -math.inf) + 0.05:
                    m["best"], m["stall"] = h, 0
                m["stall"] = m.get("stall", 0) + 1
                if dz_tr < 0.2 or rope[i] < 1.2 or m["stall"] > 30:
                    m["phase"] = 1
            if m["phase"] == 1 and e_h < self.arrive_tol:
                m["phase"] = 2
            elif m["phase"] == 2 and e_h > 2.0 * self.arrive_tol:
                m["phase"] = 1
            phase = m["phase"]
            vt_ref = self._profile(et[i], self.tip_speed) if phase >= 1 else 0.0
            v_tan = vt_ref + k_sway[i] * off_t[i]
            # swing: tangential tip speed over the tip radius, rate feedback
            w_cmd = v_tan / radius[i]
            u[i, 0] = (w_cmd - 0.3 * (swing_rate[i] - w_cmd)) / vs
            # radial and tip height: the boom pose (elevation, telescope) that puts the tip
            # above the target with rope_goal of rope (inverse kinematics in the luffing plane
            # from the boom foot), reached on speed profiles; radial anti-sway on the luffing
            if phase >= 1:
                el_g, tel_g = self._boom_goal(
                    el[i], tel[i], self._goal_radial(er[i], off_r[i]), dz[i] - rope[i] + m["rope_goal"]
                )
                el_g, tel_g = self._order(el[i], tel[i], el_g, tel_g)
            else:
                el_g, tel_g = el[i], tel[i]
            sb = max(tel[i] * math.sin(el[i]), 1.0)
            el_cmd = math.copysign(min(self.luff_speed, abs(el_g - el[i]) / self.horizon), el_g - el[i])
            el_cmd -= self.radial_sway_share * k_sway[i] * off_r[i] / sb
            u[i, 1] = (el_cmd + 0.3 * (el_cmd - el_rate[i])) / vb if el_cmd != 0.0 else 0.0
            tel_cmd = math.copysign(min(self.telescope_speed, abs(tel_g - tel[i]) / self.horizon), tel_g - tel[i])
            u[i, 2] = (tel_cmd + 0.3 * (tel_cmd - tel_rate[i])) / vt if tel_cmd != 0.0 else 0.0
            # height: the winch (+: rope in, hook up) against the tip's commanded rise
            z_err = dz_tr if phase <= 1 else dz[i]
            vz = math.copysign(min(0.6, abs(z_err) / self.horizon), z_err)
            tip_rise = tel[i] * math.cos(el[i]) * el_cmd + math.sin(el[i]) * tel_cmd
            u[i, 3] = (vz - tip_rise) / vw
            self.phases.append(phase)
        a = self._zeros(obs.shape[0])
        for j in range(4):
            a[:, j] = self._valve(u[:, j], self.deadbands[j])
        return a

    @staticmethod
    def _valve(u: np.ndarray, deadband: float) -> np.ndarray:
        """Valve command for a wanted share u of the full-valve speed: past the open-center
        valve's dead band, linear; shares under 2 % give 0 (no chatter at the target)."""
        m = np.minimum(np.abs(u), 1.0)
        return np.where(m < 0.02, 0.0, np.sign(u) * (deadband + (1.0 - deadband) * m))


class SequencedLiftOperator(LiftOperator):
    """:class:`LiftOperator` moving its load the way an operator near the load chart does: never
    further out than it has to.

    - **Order**: of luffing and telescoping, the motion that shortens the load's radius goes
      first, and the one that lengthens it waits until the first is within ``elevation_tol`` /
      ``telescope_tol`` of its goal (telescope in before luffing down, luff up before
      telescoping out). The radius, ``telescope cos(elevation)`` plus the boom foot's, falls
      with the elevation and grows with the telescope, so on the way it stays under the larger
      of the start's and the goal's; luffing down with the telescope still long passes over
      both. Motions that both shorten or both lengthen the radius run at once, as in the stock
      operator.
    - **No chasing the swing-out**: the boom's radial goal is the smaller of the tip's radial
      error (the hook's plus the load's radial offset from the tip, which the stock operator
      uses) and the hook's, so a load swung out by the slew does not draw the boom out after it.
      The radial anti-sway on the luffing is unchanged.

    Why: the stock operator's overturns without a ground failure come from its path
    (``benchmarks/check_lift_path.py``; README, Lift-v1). Tuned on the model-selection seeds
    10000-10299 only (`python evaluate.py --env CraneLift-v1 --policies lift,lift-sequenced
    --episodes 300 --seed0 10000`): 3.0 % overturns and 93.7 % success against the stock
    operator's 6.3 % and 92.3 %.
    """

    #: rad and m within which the radius-shortening motion counts as done
    elevation_tol = math.radians(0.5)
    telescope_tol = 0.05

    def _goal_radial(self, er, off_r):
        # a load swung out (off_r > 0) does not draw the boom further out: the smaller of the
        # tip's and the hook's radial error
        return min(er, er - off_r)

    def _order(self, el, tel, el_g, tel_g):
        d_el, d_tel = el_g - el, tel_g - tel
        if d_el < -self.elevation_tol and d_tel < -self.telescope_tol:  # luff down after telescoping in
            return el, tel_g
        if d_el > self.elevation_tol and d_tel > self.telescope_tol:  # telescope out after luffing up
            return el_g, tel
        return el_g, tel_g


class _Limiter(ScriptedOperator):
    """Base of the limiters: wraps an operator (its action, then :meth:`_act` edits it); the
    observation structure and model come from ``env_or_structure`` or the operator's reader."""

    def __init__(self, operator: Any, env_or_structure: Any = None, scales: Any = None, **kw):
        src = env_or_structure if env_or_structure is not None else getattr(operator, "obs", None)
        if isinstance(src, ObservationReader):
            src_structure, src_scales = src.structure, src.scales
            env = src.env
        else:
            src_structure, src_scales, env = _structure_and_scales(src, scales)
        if env is not None:
            super().__init__(env, **kw)
        else:
            model = kw.get("model", getattr(operator, "model", None))
            super().__init__(src_structure, src_scales, n_actions=getattr(operator, "n_actions", 4), model=model)
        self.operator = operator
        self.blocked: list[bool] = []

    def reset(self) -> None:
        super().reset()
        if hasattr(self.operator, "reset"):
            self.operator.reset()

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        a, state = self.operator.predict(obs, state, episode_start, deterministic)
        self._inner = np.asarray(a, dtype=np.float64).reshape(-1, self.n_actions)
        out, _ = super().predict(obs, None, episode_start, deterministic)
        return out, state


class LoadMomentLimiter(_Limiter):
    """Wraps an operator and blocks the motions that raise the load moment past ``share`` of
    the tipping moment, as a crane's load moment limiter (LMI) does.

    Signal: the observed stability margin m (centre of pressure of the support forces to the
    nearest edge of the support polygon, which outrigger-load sensing gives a real limiter).
    The net overturning moment about the polygon's centre, as a share of the moment that tips
    the crane, is ``used = 1 - m / r_in``, r_in the inradius of the outrigger polygon (the
    margin with the centre of pressure at the centre, ``CraneModel.support_inradius``; 2.9 m on
    the reference crane: a fixed machine constant like a load chart, not state), of the env's
    ``base_model`` or ``model``.
    With fewer than three loaded supports the margin is 0 and ``used`` is 1.

    While ``used > share`` the moment-raising motions are set to zero: boom down (action 1 < 0),
    telescope out (2 > 0), hoisting (3 > 0), and swinging (0) while the margin is falling;
    the motions that shrink the moment (boom up, telescope in, lowering) and the release pass.
    The block holds for ``hold_steps`` calls (3 s at the 0.1 s control period) after the last
    reading over the share, since the margin jumps while a support lifts off and touches down.
    ``blocked`` (per batch row) says whether the last call blocked anything.
    """

    def __init__(
        self,
        operator: Any,
        env_or_structure: Any = None,
        scales: Any = None,
        share: float = 0.85,
        hold_steps: int = 30,
        **kw,
    ):
        super().__init__(operator, env_or_structure, scales, **kw)
        if not 0.0 < share < 1.0:
            raise ValueError(f"share must be in (0, 1), got {share!r}")
        self.share = float(share)
        self.hold_steps = int(hold_steps)
        self.inradius = self.model.support_inradius("outrigger")  # m

    def used_share(self, obs: np.ndarray) -> np.ndarray:
        """(batch,) share of the tipping moment in use, 1 - margin / inradius."""
        o = np.asarray(obs, dtype=np.float64).reshape(-1, self.obs.n_obs)
        return 1.0 - np.clip(self.obs(o, "stability_margin"), 0.0, None) / self.inradius

    def _act(self, obs, memory):
        a = self._inner.copy()
        used = self.used_share(obs)
        margin = self.obs(obs, "stability_margin")
        self.blocked = []
        for i, m in enumerate(memory):
            falling = margin[i] < m.get("margin", margin[i])
            m["margin"] = margin[i]
            before = a[i].copy()
            # hold the block for hold_steps after the last reading over the share: the margin
            # jumps between 0 and large values while a support lifts off and touches down
            m["hold"] = self.hold_steps if used[i] > self.share else m.get("hold", 0) - 1
            if m["hold"] > 0:
                a[i, 1] = max(a[i, 1], 0.0)
                a[i, 2] = min(a[i, 2], 0.0)
                a[i, 3] = min(a[i, 3], 0.0)
                if falling:
                    a[i, 0] = 0.0
            self.blocked.append(bool(np.any(a[i] != before)))
        return a


class LoadChartLimiter(_Limiter):
    """Wraps an operator and blocks the motions that raise the load share, the payload over
    the load chart's static tipping payload of the present pose, past ``share`` (0.9), as a
    crane's load-moment limiter reading its load chart does.

    Signal: ``share = payload / chart(swing, elevation, telescope, mode)`` with the observed
    payload, swing (from its sin and cos), boom elevation and telescope, and ``chart`` the
    crane's :class:`~crane_env.physics.load_chart.LoadChart` (the compliant static tipping
    payload on level ground, interpolated; :meth:`LoadChart.for_model` of the env's
    ``base_model`` or ``model``, or ``chart``) for the support ``mode`` ("outriggers", the
    envs' mode, or "wheels"; the observation does not tell it, a limiter is set to it). The
    share is a function of pose and payload only: the load's sway, the base's rocking and a
    support's lift-off do not move it (the dynamic stability margin does, which made
    :class:`LoadMomentLimiter` block during sway dips).

    While ``share >= self.share`` the lever components that raise the share are set to zero:
    boom down (action 1 < 0), telescope out (2 > 0), and slewing (0) toward lower capacity,
    where the chart's slope in swing says the share grows (``a_0 dshare/dswing > 0``); the
    motions that lower it (boom up, telescope in, slewing toward more capacity) pass, and so do
    lowering the hook and the release. Hoisting (3 > 0) does not change the static share (the
    rope does not enter the chart) but is blocked too, as a real limiter's hoist-up cut-off:
    the payload is the load's mass whether it hangs or still rests on the ground, and hoisting
    an overload is what lifts it off. ``blocked`` (per batch row) says whether the last call
    blocked anything, ``shares`` holds the last call's shares. No hold time is needed: the share
    moves only with the pose.
    """

    def __init__(
        self,
        operator: Any,
        env_or_structure: Any = None,
        scales: Any = None,
        share: float = 0.9,
        mode: str = "outriggers",
        chart: Any = None,
        **kw,
    ):
        super().__init__(operator, env_or_structure, scales, **kw)
        from crane_env.physics.load_chart import MODES, LoadChart

        if not 0.0 < share <= 1.0:
            raise ValueError(f"share must be in (0, 1], got {share!r}")
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if chart is not None and not isinstance(chart, LoadChart):
            raise ValueError(f"chart must be a LoadChart, got {type(chart).__name__}")
        self.share = float(share)
        self.mode = mode
        self.chart = chart if chart is not None else LoadChart.for_model(self.model)
        self.shares = np.zeros(0)

    def shares_and_slopes(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(batch,) load shares payload / chart and their slopes d share / d swing (1/rad)."""
        o = np.asarray(obs, dtype=np.float64).reshape(-1, self.obs.n_obs)
        r = self.obs
        swing = np.arctan2(r(o, "swing_sin"), r(o, "swing_cos"))
        limit, dlimit = self.chart.limits(swing, r(o, "boom_elevation"), r(o, "telescope"), self.mode)
        payload = np.maximum(r(o, "payload"), 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            share = np.where(limit > 0.0, payload / limit, np.where(payload > 0.0, np.inf, 0.0))
            slope = np.where(limit > 0.0, -payload * dlimit / (limit * limit), 0.0)
        return share, slope

    def used_share(self, obs: np.ndarray) -> np.ndarray:
        """(batch,) load share: payload over the chart's static tipping payload of the pose."""
        return self.shares_and_slopes(obs)[0]

    def _act(self, obs, memory):
        a = self._inner.copy()
        share, slope = self.shares_and_slopes(obs)
        self.shares = share
        self.blocked = []
        for i in range(a.shape[0]):
            before = a[i].copy()
            if share[i] >= self.share:
                a[i, 1] = max(a[i, 1], 0.0)  # boom down
                a[i, 2] = min(a[i, 2], 0.0)  # telescope out
                a[i, 3] = min(a[i, 3], 0.0)  # hoisting (the cut-off)
                if a[i, 0] * slope[i] > 0.0:  # slewing toward lower capacity
                    a[i, 0] = 0.0
            self.blocked.append(bool(np.any(a[i] != before)))
        return a


#: the guards' responses ({valve index: level}, every other valve closed): ``winch-out`` pays the
#: rope out only; ``set-down`` also lowers the boom and pulls the telescope in, which brings the
#: load to the ground sooner than the winch alone, so its moment leaves the failing support
#: sooner (lowering the boom lengthens the radius on the way, but the load is down within
#: seconds). Measured on the model-selection scenarios (seeds 10000-11999, 2,000; the trigger
#: replayed on lift-sequenced's episodes, ``python benchmarks/check_lift_responses.py --trigger
#: guard:3``): the tilt guard at 3 deg overturned 36 with winch-out and 9 with set-down; behind
#: the first learned gate's trigger (``--trigger gate:FOLDER:0.999``), 43 against 13, and 52 with
#: the boom raised as well as the winch out, 32 with the telescope in and the winch out.
WINCH_OUT = {3: -1.0}
SET_DOWN = {1: -1.0, 2: -1.0, 3: -1.0}
#: the responses by name: ``set-down-slew`` has ``set-down``'s levers, its swing seconds in ``SLEW_RESPONSES``
RESPONSES = {"winch-out": WINCH_OUT, "set-down": SET_DOWN, "set-down-slew": SET_DOWN}
#: s, the ``set-down-slew`` response: ``set-down`` with the swing full toward the failing
#: outrigger (:func:`slew_direction`) for the first ``SLEW_S`` seconds after the trigger. Found
#: where ``set-down`` fails: a search over valve schedules from the trigger on
#: (``benchmarks/check_lift_responses.py --search``, privileged, per scenario) saved about half
#: of the scenarios ``set-down`` loses behind a perfect trigger (22 of 39 on the three sets of
#: 2,000), nearly all by swinging hard in the first second, and by the swing itself: in a
#: scratch analysis of 21 such saves, the same schedules with the swing zeroed kept 4, with it
#: reversed 2, and the way that saved was toward the failing outrigger where it lay within about
#: 45 deg of the boom. Why is not analysed (one reading: the swing's start drags the hook behind
#: the boom, so the rope pulls the boom head back from the failing corner while the load comes
#: down). Chosen on the model-selection scenarios only, behind the first bundled gate's trigger
#: (``python benchmarks/check_lift_responses.py --trigger gate:FOLDER:0.999 --responses
#: set-down,set-down-slew:0.5,set-down-slew:0.8,set-down-slew,set-down-slew:1.2,set-down-slew:1.5``):
#: 12 overturns of the 2,000 with ``set-down``, with the swing for 0.5 / 0.8 / 1.0 / 1.2 / 1.5 s
#: 12 / 10 / 8 / 8 / 10 (the shorter of the tie taken), successes 1,841 in each.
SLEW_S = 1.0
#: the responses' swing seconds (the others: none)
SLEW_RESPONSES = {"set-down-slew": SLEW_S}
#: a support counts as loaded at the start above this force (scaled observation units: 0.25
#: machine weights a unit, so about 1 % of the machine weight)
LOADED_AT_START = 0.05
#: a loaded outrigger counts as failing once its force is below this share of its start value
FAILING_FORCE_SHARE = 0.8
#: rad, the boom's azimuth in the carrier frame at swing angle q7 = 0 (the boom over the rear)
BOOM_AZIMUTH_AT_ZERO_SWING = math.pi
#: deg, ``lift-guarded-down``'s trigger: the best of the task's score (50 a success, 100 an
#: overturn) on the model-selection scenarios. Overturns / successes of the 2,000 at 2, 3, 4, 5, 6,
#: 8, 10, 12 and 15 deg: 9 / 1734, 9 / 1782, 11 / 1796, 14 / 1812, 15 / 1816, 19 / 1830,
#: 23 / 1840, 30 / 1846, 49 / 1850 (``python benchmarks/check_lift_responses.py --trigger
#: guard:D --responses set-down``; lift-sequenced alone 78 / 1854)
SET_DOWN_TILT_DEG = 10.0
#: deg, ``lift-guarded-slew``'s trigger (the tilt guard with ``set-down-slew``), chosen the same
#: way. Overturns / successes of the 2,000 at 2, 3, 4, 5, 6, 8, 10, 12 and 15 deg: 6 / 1728,
#: 10 / 1777, 13 / 1794, 14 / 1810, 12 / 1816, 14 / 1830, 21 / 1840, 29 / 1845, 52 / 1850
#: (``python benchmarks/check_lift_responses.py --trigger guard:D --responses set-down-slew``)
SLEW_TILT_DEG = 8.0


def support_force_indices(structure: dict) -> np.ndarray:
    """The observation indices of the eight support forces (the four outriggers first)."""
    from crane_env.physics.model import SUPPORT_NAMES

    return np.array([structure[f"force_{n}"] for n in SUPPORT_NAMES], dtype=np.int64)


def failing_outrigger(obs: np.ndarray, obs0: np.ndarray, forces: np.ndarray) -> int:
    """The outrigger (0-3) whose ground is failing, read from one observation against the
    episode's first: of the outriggers loaded at the start whose force is now below
    ``FAILING_FORCE_SHARE`` of its start value, the one that carried most (the ground fails
    under a loaded outrigger, and the crane tipping toward it unloads the one across, which
    started lighter); -1 where none qualifies."""
    f, f0 = np.asarray(obs, dtype=np.float64)[forces[:4]], np.asarray(obs0, dtype=np.float64)[forces[:4]]
    falling = (f0 > LOADED_AT_START) & (f < FAILING_FORCE_SHARE * f0)
    if not falling.any():
        return -1
    return int(np.argmax(np.where(falling, f0, -np.inf)))


def slew_direction(obs, obs0, forces: np.ndarray, swing: tuple[int, int], supports_xy: np.ndarray) -> float:
    """``set-down-slew``'s swing lever: +1 (counter-clockwise from above) or -1, the way that
    turns the boom toward the failing outrigger (:func:`failing_outrigger`) by the shorter arc,
    0 where none is failing. ``swing``: the observation indices of sin and cos of the swing
    angle q7; ``supports_xy``: (4, 2) the outriggers' positions in the carrier frame, m (the
    slew axis at the origin)."""
    k = failing_outrigger(obs, obs0, forces)
    if k < 0:
        return 0.0
    o = np.asarray(obs, dtype=np.float64)
    boom = math.atan2(o[swing[0]], o[swing[1]]) + BOOM_AZIMUTH_AT_ZERO_SWING
    ang = math.atan2(supports_xy[k, 1], supports_xy[k, 0]) - boom
    ang = (ang + math.pi) % (2.0 * math.pi) - math.pi
    return 1.0 if ang >= 0.0 else -1.0


def slew_step(a: np.ndarray, m: dict, obs, obs0, forces, swing, supports_xy, n_steps: int) -> None:
    """One triggered step of the swing in ``a`` (one action row): the direction decided once, on
    the observation that triggers (kept in the episode memory ``m``), the lever held ``n_steps``
    steps. Shared by :class:`TiltGuard` (and so the learned gate) and the gate's replay
    :func:`agents.gate.episode`, whose outcomes must match."""
    if "slew" not in m:
        m["slew"] = slew_direction(obs, obs0, forces, swing, supports_xy)
        m["slew_k"] = 0
    if m["slew_k"] < n_steps:
        a[0] = m["slew"]
        m["slew_k"] += 1


def slew_geometry(env: Any) -> tuple[tuple[int, int], np.ndarray]:
    """The swing's observation indices and the outriggers' carrier-frame positions (m) of ``env``."""
    st = env.observation_structure
    xy = np.array([sp.position[:2] for sp in env.base_model.supports[:4]], dtype=np.float64)
    return (st["swing_sin"], st["swing_cos"]), xy


class TiltGuard(_Limiter):
    """Wraps an operator and, once the base tilt exceeds ``threshold_deg`` (latched for the rest
    of the episode), closes every valve and sets the ``levers`` ({valve index: level}; by default
    the winch full out, ``WINCH_OUT``): the load goes down, to the ground where it is near it, as
    an operator sets a load down when the crane starts to tip. That gives the lift up (no
    success) to keep the crane. ``triggered`` says, per batch row, whether it has acted.
    ``lift-guarded-down`` is the same guard with the ``SET_DOWN`` response (the boom down and the
    telescope in as well) at ``SET_DOWN_TILT_DEG``; ``lift-guarded-slew`` with ``set-down-slew``
    (``slew_s`` = ``SLEW_S``: ``set-down`` with the swing full toward the failing outrigger for
    the first second, :func:`slew_direction`; it needs the env) at ``SLEW_TILT_DEG``.

    ``lift-guarded`` is :class:`SequencedLiftOperator` behind it at 3 deg: tuned on the
    model-selection seeds 10000-10299 only (``python evaluate.py --env CraneLift-v1 --policies
    lift-sequenced,lift-guarded --episodes 300 --seed0 10000``): 0.7 % overturns and 87.7 %
    success, against lift-sequenced's 3.0 % and 93.7 %. Lowering at 2, 4, 5 and 8 deg gave 0.7 /
    1.0 / 1.7 / 2.0 % overturns and 85.3 / 89.3 / 91.3 / 92.3 % success; at 5 deg, stopping gave
    2.3 %, boom up with telescope in 2.7 %, and that with lowering 2.0 %, each at 91.3 %. The
    trade-off is the guard's: the tilt does not tell a failing support from a lift that rocks the
    crane and settles (successful lifts of lift-sequenced rock the base by up to 11.6 deg on the
    seeds above, 4 of its 281 successes past 8 deg: their ``peak_tilt_deg`` in that command's
    ``episodes.csv``).
    """

    def __init__(
        self,
        operator: Any,
        env_or_structure: Any = None,
        scales: Any = None,
        threshold_deg: float = 3.0,
        levers: dict[int, float] | None = None,
        slew_s: float = 0.0,
        **kw,
    ):
        super().__init__(operator, env_or_structure, scales, **kw)
        if not 0.0 < threshold_deg < 90.0:
            raise ValueError(f"threshold_deg must be in (0, 90), got {threshold_deg!r}")
        levers = dict(WINCH_OUT) if levers is None else dict(levers)
        for j, v in levers.items():
            if j not in (0, 1, 2, 3) or not (math.isfinite(v) and -1.0 <= v <= 1.0):
                raise ValueError(f"levers must map valve indices 0-3 to levels in [-1, 1], got {levers!r}")
        if not (math.isfinite(slew_s) and slew_s >= 0.0):
            raise ValueError(f"slew_s must be finite and >= 0, got {slew_s!r}")
        self.threshold = math.radians(threshold_deg)
        self.levers = levers
        self.slew_steps = 0
        if slew_s > 0.0:
            self.forces = support_force_indices(self.obs.structure)
            env = self.obs.env
            if env is None:
                raise ValueError("slew_s needs the env (its control period and outriggers), not a structure alone")
            env = getattr(env, "unwrapped", env)
            self.slew_steps = int(round(slew_s / env.dt))
            self._swing, self._supports_xy = slew_geometry(env)

    def triggered(self) -> list[bool]:
        return [bool(m.get("triggered")) for m in self._memory]

    def _act(self, obs, memory):
        if self.slew_steps:
            self._first_observations(obs, memory)
        return self._respond(self._inner.copy(), self.obs.tilt(obs) > self.threshold, memory, obs)

    @staticmethod
    def _first_observations(obs, memory) -> np.ndarray:
        """(batch, n) each row's first observation of its episode (kept in its memory as ``obs0``)."""
        obs0 = np.empty_like(obs)
        for i, m in enumerate(memory):
            if "obs0" not in m:
                m["obs0"] = obs[i].copy()
            obs0[i] = m["obs0"]
        return obs0

    def _respond(self, a, fire, memory, obs=None):
        """Latch the rows whose ``fire`` is set; every valve closed and the levers set in the
        latched rows of the actions ``a`` (batch, n), and with ``slew_s`` the swing toward the
        failing outrigger first (:func:`slew_step`, read off ``obs`` against each row's first
        observation)."""
        self.blocked = []
        for i, m in enumerate(memory):
            if fire[i]:
                m["triggered"] = True
            if m.get("triggered"):
                a[i, :4] = 0.0
                for j, v in self.levers.items():
                    a[i, j] = v
                if self.slew_steps:
                    slew_step(a[i], m, obs[i], m["obs0"], self.forces, self._swing, self._supports_xy, self.slew_steps)
            self.blocked.append(bool(m.get("triggered")))
        return a


#: scripted policies by name (make_policy)
SCRIPTED = {
    "no-action": NoAction,
    "stop": StopOnTilt,
    "raise-boom": RaiseBoomOnTilt,
    "drop-load": DropLoadOnTilt,
    "retract-raise": RetractAndRaise,
    "lift": LiftOperator,
    "lift-sequenced": SequencedLiftOperator,
}
