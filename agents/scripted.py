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
    env = env_or_structure
    if hasattr(env, "get_attr") and not hasattr(env, "unwrapped"):  # SB3 VecEnv
        base = env.get_attr("unwrapped", [0])[0]
    else:
        base = getattr(env, "unwrapped", env)
    if not hasattr(base, "observation_structure"):
        raise ValueError(f"{type(base).__name__} has no observation_structure: not a crane env")
    return dict(base.observation_structure), np.asarray(base._obs_scale, dtype=np.float64), base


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


class ScriptedOperator:
    """Base class: batching, per-row episode memory, the SB3 ``predict`` signature.

    Subclasses write ``_act(obs (batch, n), memory: list[dict]) -> (batch, n_act)``.
    """

    def __init__(self, env_or_structure: Any, scales: Any = None, n_actions: int | None = None):
        self.obs = ObservationReader(env_or_structure, scales)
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
        single = o.ndim == 1
        o = o.reshape(1, -1) if single else o
        if o.shape[1] != self.obs.n_obs:
            raise ValueError(f"observation must have {self.obs.n_obs} entries, got {o.shape[1]}")
        if len(self._memory) != o.shape[0]:
            self._memory = [{} for _ in range(o.shape[0])]
        if episode_start is not None:
            for i, s in enumerate(np.asarray(episode_start, dtype=bool).reshape(-1)):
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
    scenario); valves closed. Needs the 5-action env (CraneRecover-v0's ``release_action``)."""

    default_threshold_deg = 15.0

    def __init__(self, env_or_structure: Any, scales: Any = None, threshold_deg: float | None = None, **kw):
        super().__init__(env_or_structure, scales, threshold_deg, **kw)
        if self.n_actions != 5:
            raise ValueError("DropLoadOnTilt needs the release action (5 actions: CraneRecover-v0)")

    def response(self, a):
        a[4] = 1.0
        return a


class LiftOperator(ScriptedOperator):
    """Closed-loop lift for CraneLift-v0: swing, luff, telescope and winch to the target.

    Reads target minus hook (world x, y, z), the swing angle, boom elevation, telescope and the
    rope sway. The horizontal error is split along the boom's radial and tangential directions
    (the boom at swing q7 points along world angle q7 - pi/2 plus the base yaw); the tangential
    error over the hook radius (``telescope cos(elevation) + boom_foot_offset``) is the swing
    error, and the radial error goes to luffing (fast: dR/d(elevation) = -telescope sin(el)) and
    the telescope; the height error to the winch. Each joint runs a P law on its error with rate
    damping, the gains set by the full-valve joint speeds (measured on the reference crane:
    swing 0.52 rad/s, boom 0.077 rad/s, telescope 0.22 m/s, winch 0.67 m/s) and the valves' dead
    bands (``deadbands``). Sway: the horizontal error is taken at the boom tip (the hook's error
    corrected by rope sin(sway), ``sway_signs`` from the env's sway convention), so the loop does
    not chase the swinging load; ``sway_gain`` > 0 adds a tip-under-the-load anti-sway term near
    the target (off by default: untuned, it excited the sway in trials). Best effort, and poor:
    on 60 held-out CraneLift-v0 scenarios (``python evaluate.py --env CraneLift-v0 --episodes
    60``, seeds 20000-20059) 1.7 % success and 23 % overturns alone, 3.3 % and 5 % behind the
    load-moment limiter. Its failure modes, seen in traces: luffing down while paying out sets
    the load on the ground, after which the rope's angle (no longer a sway) drives the radial
    loop; the load's sway from full-speed slewing is not damped. A phased plan (hoist to a
    transfer height, slew with anti-sway, luff and telescope, lower) is what it lacks.
    """

    #: full-valve joint speeds of the reference crane, rad/s, rad/s, m/s, m/s
    speeds = (0.52, 0.077, 0.22, 0.67)
    #: valve commands below which the joint does not move (open-center overlap), measured
    deadbands = (0.45, 0.5, 0.2, 0.45)
    boom_foot_offset = 1.65  # m, hook radius minus telescope cos(elevation), reference crane

    def __init__(
        self,
        env_or_structure: Any,
        scales: Any = None,
        horizon: float = 2.0,
        sway_gain: float = 0.0,
        sway_signs=(-1.0, 1.0),
        **kw,
    ):
        super().__init__(env_or_structure, scales, **kw)
        for n in ("target_dx", "target_dy", "target_dz"):
            if not self.obs.has(n):
                raise ValueError("LiftOperator needs the Lift observation (target_dx, dy, dz): use CraneLift-v0")
        if not horizon > 0:
            raise ValueError(f"horizon must be > 0 s, got {horizon!r}")
        self.horizon = float(horizon)
        self.sway_gain = float(sway_gain)
        self.sway_signs = sway_signs

    def _act(self, obs, memory):
        r = self.obs
        dx, dy, dz = r(obs, "target_dx"), r(obs, "target_dy"), r(obs, "target_dz")
        swing = np.arctan2(r(obs, "swing_sin"), r(obs, "swing_cos"))
        ang = swing - 0.5 * math.pi + r(obs, "base_yaw")
        er = dx * np.cos(ang) + dy * np.sin(ang)  # radial error, m (+: farther out)
        et = -dx * np.sin(ang) + dy * np.cos(ang)  # tangential error, m (+: counter-clockwise)
        rope0 = np.maximum(r(obs, "rope_length"), 0.5)
        er = er + self.sway_signs[0] * rope0 * np.sin(r(obs, "sway_in_plane"))
        et = et + self.sway_signs[1] * rope0 * np.sin(r(obs, "sway_out_of_plane"))
        el = r(obs, "boom_elevation")
        tel = r(obs, "telescope")
        radius = np.maximum(tel * np.cos(el) + self.boom_foot_offset, 1.0)
        phi = np.arctan2(et, radius + er)  # swing error, rad
        T = self.horizon
        vs, vb, vt, vw = self.speeds
        near = np.clip(1.0 - np.hypot(dx, dy) / 3.0, 0.0, 1.0)  # 1 at the target, 0 beyond 3 m
        sway_in, sway_out = r(obs, "sway_in_plane"), r(obs, "sway_out_of_plane")
        rate_in, rate_out = r(obs, "sway_in_plane_rate"), r(obs, "sway_out_of_plane_rate")
        rope = np.maximum(r(obs, "rope_length"), 0.5)
        # swing: P on the angle with rate damping; anti-sway moves the tip under the load
        w_cmd = phi / T + self.sway_gain * near * (sway_out + 0.3 * rate_out) * np.sqrt(9.81 / rope) * rope / radius
        u_swing = (w_cmd - 0.3 * (r(obs, "swing_rate") - w_cmd)) / vs
        # radial: luff (fast) and telescope share the error; boom up shrinks the radius
        v_rad = er / T + self.sway_gain * near * (sway_in + 0.3 * rate_in) * np.sqrt(9.81 * rope)
        s = np.maximum(tel * np.sin(el), 1.0)
        u_boom = -(0.7 * v_rad / s) / vb
        u_tel = (0.3 * v_rad / np.maximum(np.cos(el), 0.2)) / vt
        # height: the winch (+: rope in, load up), feed-forward of the luffing's tip rise
        tip_rise = tel * np.cos(el) * u_boom * vb
        u_winch = (dz / T - tip_rise) / vw
        a = self._zeros(obs.shape[0])
        for j, u in enumerate((u_swing, u_boom, u_tel, u_winch)):
            a[:, j] = self._valve(u, self.deadbands[j])
        return a

    @staticmethod
    def _valve(u: np.ndarray, deadband: float) -> np.ndarray:
        """Valve command for a wanted share u of the full-valve speed: past the open-center
        valve's dead band, linear; shares under 2 % give 0 (no chatter at the target)."""
        m = np.minimum(np.abs(u), 1.0)
        return np.where(m < 0.02, 0.0, np.sign(u) * (deadband + (1.0 - deadband) * m))


class LoadMomentLimiter(ScriptedOperator):
    """Wraps an operator and blocks the motions that raise the load moment past ``share`` of
    the tipping moment, as a crane's load moment limiter (LMI) does.

    Signal: the observed stability margin m (centre of pressure of the support forces to the
    nearest edge of the support polygon, which outrigger-load sensing gives a real limiter).
    The net overturning moment about the polygon's centre, as a share of the moment that tips
    the crane, is ``used = 1 - m / r_in``, r_in the inradius of the outrigger rectangle (the
    margin with the centre of pressure at the centre; 2.9 m on the reference crane, read from
    the model's outrigger positions: a fixed machine constant like a load chart, not state).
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
        src = env_or_structure if env_or_structure is not None else getattr(operator, "obs", None)
        if isinstance(src, ObservationReader):
            src_structure, src_scales = src.structure, src.scales
            env = src.env
        else:
            src_structure, src_scales, env = _structure_and_scales(src, scales)
        if env is not None:
            super().__init__(env, **kw)
        else:
            super().__init__(src_structure, src_scales, n_actions=getattr(operator, "n_actions", 4))
        if not 0.0 < share < 1.0:
            raise ValueError(f"share must be in (0, 1), got {share!r}")
        self.operator = operator
        self.share = float(share)
        self.hold_steps = int(hold_steps)
        self.inradius = self._inradius(env)
        self.blocked: list[bool] = []

    @staticmethod
    def _inradius(env) -> float:
        model = getattr(env, "base_model", None)
        if model is None:
            from crane_env.physics import reference

            model = reference()
        pts = np.array([s.position[:2] for s in model.supports if s.kind == "outrigger"])
        span = pts.max(axis=0) - pts.min(axis=0)
        return float(0.5 * span.min())

    def reset(self) -> None:
        super().reset()
        if hasattr(self.operator, "reset"):
            self.operator.reset()

    def used_share(self, obs: np.ndarray) -> np.ndarray:
        """(batch,) share of the tipping moment in use, 1 - margin / inradius."""
        o = np.asarray(obs, dtype=np.float64).reshape(-1, self.obs.n_obs)
        return 1.0 - np.clip(self.obs(o, "stability_margin"), 0.0, None) / self.inradius

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        a, state = self.operator.predict(obs, state, episode_start, deterministic)
        self._inner = np.asarray(a, dtype=np.float64).reshape(-1, self.n_actions)
        out, _ = super().predict(obs, None, episode_start, deterministic)
        return out, state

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


#: scripted policies by name (make_policy)
SCRIPTED = {
    "no-action": NoAction,
    "stop": StopOnTilt,
    "raise-boom": RaiseBoomOnTilt,
    "drop-load": DropLoadOnTilt,
    "retract-raise": RetractAndRaise,
    "lift": LiftOperator,
}
