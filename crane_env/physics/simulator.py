"""The simulator: a model, its state arrays and the compiled step behind a small Python API.

>>> from crane_env.physics import Simulator, reference
>>> sim = Simulator(reference())
>>> sim.reset(swing=0.0, elevation=0.7, telescope=12.0, rope=5.0, payload=2000.0)
>>> sim.advance(1.0)                      # ideal drive holds the pose
>>> sim.base_rpy, sim.support_forces      # rad; N (8,)

Units are SI: angles in rad, lengths in m, masses in kg, forces in N, time in s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from crane_env.physics import state as L
from crane_env.physics import statics
from crane_env.physics.buffers import _P_SLICES, PARAM_SHAPES, flat_work
from crane_env.physics.contacts import contact_positions
from crane_env.physics.control import control_step, refresh
from crane_env.physics.dynamics import kinematics, make_work, rope_chart, rope_quaternion
from crane_env.physics.hydraulic_model import as_float, as_floats
from crane_env.physics.integrator import integrate_q, mechanical_energy
from crane_env.physics.measures import (
    M_ROLL,
    M_SWAY,
    M_TILT,
    M_YAW,
    NM,
    center_of_mass,
    paper_base_coordinates,
    stability,
)
from crane_env.physics.model import (
    N_SUPPORTS,
    ROPE_CHART_ROTATION,
    CraneModel,
    Ground,
    PackMemo,
    pack_flat,
    reference,
)
from crane_env.physics.rotations import rot_to_quat, rot_z
from crane_env.physics.statics import HOLD_BASE_PRESSURE  # noqa: F401 - re-exported

SUPPORT_MODES = ("outriggers", "wheels")
DRIVES = ("ideal", "hydraulic", "passive")
#: the support modes as stored in the state vector (get_state)
_MODE_CODE = {"outriggers": 0.0, "wheels": 1.0}
#: length of the full simulator state of get_state: x, drive, cfg, mode, status, settled
STATE_SIZE = L.NX + L.ND + L.NC + 3
#: rad, the largest |swing| and |yaw| a reset takes: beyond it the float spacing of the angle
#: (2e-12 rad at 1e4) approaches what a step moves the joint by, and at 1e17 it freezes it
MAX_ANGLE = 1.0e4
#: the most physics steps one advance or control call runs (about 41 days at 1/600 s)
MAX_STEPS = 2**31 - 1
#: the slice of Params.ground in the flat parameter buffer
_GROUND_SLICE = _P_SLICES[[n for n, _ in PARAM_SHAPES].index("ground")]


@dataclass(frozen=True)
class Stability:
    """Tip-over stability measures at one instant (see :mod:`crane_env.physics.measures`)."""

    margin: float  # m, signed distance of the centre of pressure to the polygon edge
    force_angle: float  # N rad, Papadopoulos-Rey measure (negative = tipping)
    center_of_pressure: tuple[float, float]  # m, world x, y
    polygon: tuple[int, ...]  # support indices of the polygon of loaded supports, ccw


def _check_x(x: np.ndarray, what: str) -> None:
    """ValueError for a physical state no run reaches: an entry non-finite (a failure time may
    be +inf: not failed), a quaternion off unit length by more than 1e-3, a negative payload."""
    tf = x[L.TF]
    rest = np.delete(x, np.arange(L.TF.start, L.TF.stop))
    if not np.all(np.isfinite(rest)) or np.any(np.isnan(tf)) or np.any(tf == -np.inf):
        raise ValueError(f"{what} must be finite, no NaN or inf (but a failure time may be +inf)")
    for name, sl in (("base", L.Q_QUAT), ("rope", L.Q_ROPE)):
        norm = float(np.linalg.norm(x[sl]))
        if abs(norm - 1.0) > 1e-3:
            raise ValueError(f"{what}'s {name} quaternion must be of unit length, got norm {norm!r}")
    if x[L.PAYLOAD] < 0.0:
        raise ValueError(f"{what}'s payload must be >= 0 kg, got {x[L.PAYLOAD]!r}")


class Simulator:
    """The crane simulator (model + state + compiled step), usable without any Gymnasium layer.

    Parameters
    ----------
    model : CraneModel, optional
        Immutable parameters; :func:`reference` by default.
    dt : float, optional
        Physics step (s); ``model.dt`` by default (and then the model's of :meth:`set_model`).

    The constructor resets to the default pose, settled where the model allows it
    (:attr:`settled`; a site slope steeper than the friction can hold starts unsettled).
    """

    def __init__(self, model: CraneModel | None = None, dt: float | None = None):
        model = model if model is not None else reference()
        if not isinstance(model, CraneModel):
            raise ValueError(f"model must be a CraneModel, got {type(model).__name__}")
        self.model = model
        self._dt_given = dt is not None
        self.dt = self.model.dt if dt is None else dt
        #: the parameter packs of the last models and their unchanged parts (``model.PackMemo``):
        #: a reset's draws on the base model and the episode's model then pack in a fraction
        self._pack_memo = PackMemo()
        self.pflat, self.params = pack_flat(self.model, self._pack_memo)
        self.wflat, self.work = flat_work()
        self.x = np.zeros(L.NX)
        self.cfg = np.ones(L.NC)
        self.drive = np.zeros(L.ND)
        self.out = np.zeros(L.NOUT)
        self._com = np.zeros(3)
        self._hull = np.zeros(N_SUPPORTS, dtype=np.int64)
        #: the named physical measures after the last step (``measures.MEASURES``, NM,)
        self.measures = np.zeros(NM)
        self.mode = "outriggers"
        self.settled = False
        self.status = L.STATUS_OK
        self._rope_out = None  # the pose's rope while a reset settles (statics.hang_rope)
        self._settle_memo = None  # the last settle: (its key, x, work, outputs, settled)
        try:
            self.reset()
        except statics.SlidingSlope:  # no equilibrium the friction can hold (a steep site): start unsettled
            self.reset(settle=False)
        except (RuntimeError, np.linalg.LinAlgError) as e:  # g of 1e-300 or 1e300, supports as stiff or soft
            raise ValueError(
                f"model has no static start in the default pose (a value past what the statics can take): {e}"
            ) from e

    @property
    def dt(self) -> float:
        """The physics step, s, in (0, 0.02]."""
        return self._dt

    @dt.setter
    def dt(self, value: float) -> None:
        v = as_float(value)
        if v is None:
            raise ValueError(f"dt must be in (0, 0.02] s, got {value!r}")
        if not (math.isfinite(v) and 0.0 < v <= 0.02):
            raise ValueError(f"dt must be in (0, 0.02] s, got {value!r}")
        self._dt = v

    # ------------------------------------------------------------------ copies
    def __getstate__(self) -> dict:
        """A copy's (``copy.deepcopy``, pickle) state: the parameters are packed again from the
        model on the other side, read-only and viewing their flat buffer as here, and the work
        buffer's contents (the solvers' warm starts) carried over, so a copy runs bit for bit
        as the original would."""
        state = self.__dict__.copy()
        for k in ("pflat", "params", "work", "_pack_memo"):
            del state[k]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._pack_memo = PackMemo()
        self.pflat, self.params = pack_flat(self.model, self._pack_memo)
        wflat, self.work = flat_work()
        wflat[:] = self.wflat
        self.wflat = wflat

    # ------------------------------------------------------------------ reset
    def set_model(self, model: CraneModel) -> None:
        """Replace the model (re-packs the parameters); call ``reset`` afterwards."""
        if not isinstance(model, CraneModel):
            raise ValueError(f"model must be a CraneModel, got {type(model).__name__}")
        self.model = model
        self.pflat, self.params = pack_flat(model, self._pack_memo)
        if not self._dt_given:
            self.dt = model.dt

    def set_ground(self, grounds: Sequence[Ground]) -> None:
        """Replace the ground under the eight supports, taking effect now: the parameters
        re-packed, the outputs read again. A failure under a support that has already begun
        (its start time ``x[TF]`` past) goes on, whatever the new ground's ``failure_time``;
        one not begun takes the new ground's. The grounds replace the model's (:attr:`model`),
        so a later :meth:`reset` without ``grounds`` starts on them too."""
        self._set_grounds(grounds)
        x = self.x
        begun = x[L.TF] < x[L.T]  # a failure acts only at t > t_f
        x[L.TF] = np.where(begun, x[L.TF], [g.failure_time for g in self.model.grounds])
        self._refresh()

    def _set_grounds(self, grounds: Sequence[Ground]) -> None:
        if isinstance(grounds, (str, bytes)):
            raise ValueError(f"grounds must hold {N_SUPPORTS} Ground entries, got {grounds!r}")
        grounds = tuple(grounds)
        if len(grounds) != N_SUPPORTS:
            raise ValueError(f"grounds must hold {N_SUPPORTS} Ground entries, got {len(grounds)}")
        for i, g in enumerate(grounds):
            if not isinstance(g, Ground):
                raise ValueError(f"grounds[{i}] must be a Ground, got {type(g).__name__}")
        self.model = self.model.replace(grounds=grounds)
        self.pflat, self.params = pack_flat(self.model, self._pack_memo)

    def reset(
        self,
        swing: float = 0.0,
        elevation: float | None = None,
        telescope: float | None = None,
        rope: float | None = None,
        payload: float = 0.0,
        mode: str = "outriggers",
        grounds: Sequence[Ground] | None = None,
        yaw: float = 0.0,
        settle: bool = True,
        drive: str = "ideal",
    ) -> None:
        """Start a new run at t = 0 in the given pose, standing still.

        swing q7 (rad), boom ``elevation`` above horizontal (rad; q8 = pi/2 + elevation),
        ``telescope`` q9 (m), ``rope`` q13 (m) (defaults 45 deg, 12 m, 5 m, each brought into
        the model's range), ``payload`` (kg), support ``mode``
        ("outriggers": wheels hang ``model.wheel_gap`` up; "wheels": outriggers retracted),
        ``grounds`` (8 Ground entries, default the model's; given, they replace the model's, as
        :meth:`set_ground` does, for later resets too), carrier heading ``yaw`` (rad; it and
        ``swing`` within +-``MAX_ANGLE``).
        With ``settle`` the crane starts in static equilibrium: support deflections, bristle
        states and drive holding forces solved so nothing jumps at t = 0, the rope hanging
        plumb. ``self.settled`` tells whether an equilibrium was found: a pose beyond the
        static tipping limit has none, and the crane then starts from the best attempt and
        tips; a site slope steeper than the supports' friction holds raises
        ``statics.SlidingSlope`` (a ValueError; ``settle=False`` starts it sliding). A reset that
        raises leaves the simulator as it was. ``drive``: "ideal" (PD servo holding the pose,
        the default), "hydraulic" (valves in neutral, chamber pressures set to hold the static
        load, the rope stretched by its tension) or "passive" (no joint forces).

        A rope longer than the plumb hook's height above the ground is a start with the load
        standing on the ground (a normal lift): the load contact carries hook and payload, the
        hook at its static sink, q13 (``joints[6]``) its distance from the boom tip, the rope
        paid out ``rope`` and slack by the difference (the ideal winch's reference and the
        hydraulic drum hold ``rope``: hoisting first takes the slack in, then lifts); a rope
        that reaches the ground by less than the sink shares the load with the contact
        (``statics.rest_load``). ``load_ground_force`` tells the load's share.

        A reset whose statics are those of the last settle (the same parameters but for the
        grounds' failure data, the same pose, payload and mode: the sampler's reset that finds the
        loaded outrigger, then the episode's with the failure under it) takes that settle's
        solution instead of solving it again; the state is the same bit for bit
        (:meth:`_settle_key`).
        """
        if drive not in DRIVES:
            raise ValueError(f"reset: drive must be one of {DRIVES}, got {drive!r}")
        if not isinstance(settle, (bool, np.bool_)):  # "no" would read as True
            raise ValueError(f"reset: settle must be True or False, got {settle!r}")
        geo = self.model.geometry
        # defaults: 45 deg, 12 m telescope, 5 m rope, each brought into the model's range
        if elevation is None:
            lo_e, hi_e = (math.radians(a) for a in geo.elevation_range_deg)
            elevation = min(max(math.radians(45.0), lo_e), hi_e)
        if telescope is None:
            telescope = min(max(12.0, geo.telescope_range[0]), geo.telescope_range[1])
        if rope is None:
            rope = min(max(5.0, geo.rope_range[0]), geo.rope_range[1])
        vals = dict(swing=swing, elevation=elevation, telescope=telescope, rope=rope, payload=payload, yaw=yaw)
        for k, v in vals.items():
            f = as_float(v)
            if f is None or not math.isfinite(f):
                raise ValueError(f"reset: {k} must be a finite number, got {v!r}")
            vals[k] = f
        swing, elevation, telescope, rope, payload, yaw = vals.values()
        for k in ("swing", "yaw"):
            if abs(vals[k]) > MAX_ANGLE:  # the float spacing there would freeze a step's increment
                raise ValueError(f"reset: {k} must be within +-{MAX_ANGLE:g} rad, got {vals[k]!r}")
        lo, hi = (math.radians(a) for a in geo.elevation_range_deg)
        if not lo - 1e-12 <= elevation <= hi + 1e-12:
            raise ValueError(f"reset: elevation must be in [{lo:.4f}, {hi:.4f}] rad, got {elevation!r}")
        for name, val, (lo, hi) in (
            ("telescope", telescope, geo.telescope_range),
            ("rope", rope, geo.rope_range),
        ):
            if not lo <= val <= hi:
                raise ValueError(f"reset: {name} must be in [{lo}, {hi}] m, got {val!r}")
        if not 0.0 <= payload <= geo.max_payload:
            raise ValueError(f"reset: payload must be in [0, {geo.max_payload}] kg, got {payload!r}")
        if mode not in SUPPORT_MODES:
            raise ValueError(f"reset: mode must be one of {SUPPORT_MODES}, got {mode!r}")
        saved = (self.model, self.pflat, self.params, self._snapshot(), self.wflat.copy(), self.out.copy())
        try:
            self._reset(swing, elevation, telescope, rope, payload, mode, grounds, yaw, settle, drive)
        except BaseException:  # a reset that fails leaves the simulator as it was
            self.model, self.pflat, self.params, snap, wflat, out = saved
            self._restore(snap)
            self.wflat[:] = wflat
            self.out[:] = out
            raise

    def _reset(self, swing, elevation, telescope, rope, payload, mode, grounds, yaw, settle, drive) -> None:
        if grounds is not None:
            self._set_grounds(grounds)
        self.mode = mode
        self.status = L.STATUS_OK
        x = self.x
        x[:] = 0.0
        x[L.TF] = [g.failure_time for g in self.model.grounds]
        x[L.PAYLOAD] = payload
        self.cfg[:] = 1.0
        if mode == "wheels":
            self.cfg[:4] = 0.0
        # nominal pose: the lowest engaged contact point at the ground (settling then finds the
        # deflections); on outriggers the wheels hang ``model.wheel_gap`` up
        z0 = -self.model.lowest_contact("wheel" if mode == "wheels" else "outrigger")
        R0 = rot_z(math.pi / 2 + yaw)
        x[L.Q_POS] = (0.0, 0.0, z0)
        x[L.Q_QUAT] = rot_to_quat(R0)
        x[L.Q_ARM] = (swing, math.pi / 2 + elevation, telescope)
        x[L.Q_HOIST] = rope
        self._rope_out = rope  # while set, hang_rope rests a load that reaches the ground on it
        try:
            self.drive[:] = 0.0
            self.settled = False
            key = self._settle_key() if settle else None
            memo = self._settle_memo
            if key is not None and memo is not None and memo[0] == key:
                # the same statics problem as the last settle: its solution, bit for bit
                _, x_set, w_set, out_set, self.settled = memo
                tf = x[L.TF].copy()
                x[:] = x_set
                x[L.TF] = tf
                self.wflat[:] = w_set
                self.out[:] = out_set
            else:
                statics.hang_rope(self)
                if settle:
                    self.settled = statics.settle(self)
                    self._settle_memo = (key, x.copy(), self.wflat.copy(), self.out.copy(), self.settled)
        finally:
            self._rope_out = None
        statics.hold_pose(self)
        if drive == "hydraulic":
            statics.hydraulic_hold(self)
        elif drive == "passive":
            self.drive[:] = 0.0
        if x[L.IQHOIST] < rope:
            # the load rests on the ground (q13 its plumb distance): the rope paid out is the pose's,
            # slack by the difference (the ideal winch's reference, the hydraulic drum's length)
            if drive == "ideal":
                self.drive[L.DRIVE_QREF.start + 3] = rope
            elif drive == "hydraulic":
                x[L.LD] = rope
        self._refresh()

    def _settle_key(self) -> bytes:
        """What the settle of a reset depends on, as bytes: the packed parameters, the engaged
        contacts and the start state as set so far. Left out are what a start at t = 0 cannot
        feel: the failure times (``x[TF]``; a failure acts only at t > t_f) and each ground's
        failure curve and bearing capacity (columns 2-6 of ``Params.ground``: the curve acts
        after t_f, the bearing capacity in the step's ``update_ground``, never in the statics).
        Two resets that differ only there (the sampler's reset that finds the loaded outrigger,
        then the episode's with a failure under it) solve the same statics, so the second
        takes the first's solution (``_settle_memo``) instead of solving it again."""
        p = self.pflat.copy()
        p[_GROUND_SLICE].reshape(N_SUPPORTS, -1)[:, 2:7] = 0.0
        xs = self.x.copy()
        xs[L.TF] = 0.0
        return p.tobytes() + self.cfg.tobytes() + xs.tobytes()

    def command_valves(self, voltages: Sequence[float]) -> None:
        """Set the four valve voltages (swing, boom, telescope, winch), V, held until changed.

        Positive: swing counter-clockwise seen from above, boom up, telescope out, rope in.
        Values beyond +-10 V are saturated at +-10 V (full stroke); NaN or inf raise ValueError.
        """
        u = as_floats(voltages)
        if u is None or u.shape != (4,) or not np.all(np.isfinite(u)):
            raise ValueError(f"voltages must be 4 finite values (V), got {voltages!r}")
        if self.drive[L.DRIVE_MODE] != L.DRIVE_HYDRAULIC:
            raise ValueError("command_valves needs the hydraulic drive: reset(..., drive='hydraulic')")
        self.drive[L.DRIVE_VOLTAGE] = np.clip(u, -10.0, 10.0)

    # ------------------------------------------------------------------ driving
    def command_ideal(self, rates: Sequence[float] | None = None, targets: Sequence[float] | None = None) -> None:
        """Command the *ideal* (PD servo) drive on (q7, q8, q9, q13).

        ``rates`` (rad/s, rad/s, m/s, m/s): the references move from their present values at
        these rates, the boom's, the telescope's and the rope's up to the end of the joint's
        range, where they stop (``drives.servo_force``); ``targets``: new reference positions
        (rad, rad, m, m; q8 = pi/2 + elevation) reached at once by the servo, each within the
        joint's range (``CraneGeometry.elevation_range_deg``, ``telescope_range``, the rope at
        least ``rope_range[0]``; ValueError otherwise). The feed-forward holding forces of the
        last reset are kept while the drive is ideal; a switch to it from the hydraulic or the
        passive drive starts without them (the servo then holds the pose by its stiffness
        alone, sagging by its static error under the load).
        """
        d = self.drive
        t = self.x[L.T]
        # a switch to the ideal drive starts from the pose held now, at rest, without the
        # feed-forward; written below, once the arguments have passed (a refused call changes
        # nothing)
        switch = d[L.DRIVE_MODE] != L.DRIVE_IDEAL
        if switch:
            qref0, qdref0, t0 = self.x[list(L.Q_DRIVEN)], np.zeros(4), t
        else:
            qref0, qdref0, t0 = d[L.DRIVE_QREF], d[L.DRIVE_QDREF], d[L.DRIVE_T0]
        lims = self.params.limits  # rows q8, q9, q13: (velocity index, low, high, k, c)
        # the references where the servo holds them now (stopped at the range's ends)
        qref = qref0 + qdref0 * (t - t0)
        qref[1:] = np.minimum(np.maximum(qref[1:], lims[:, 1]), lims[:, 2])
        if targets is not None:
            tg = as_floats(targets)
            if tg is None or tg.shape != (4,) or not np.all(np.isfinite(tg)):
                raise ValueError(f"targets must be 4 finite values, got {targets!r}")
            for m, name in ((1, "q8 (pi/2 + elevation), rad"), (2, "q9 (telescope), m"), (3, "q13 (rope), m")):
                lo, hi = lims[m - 1, 1], lims[m - 1, 2]
                if not lo <= tg[m] <= hi:
                    raise ValueError(f"targets[{m}], {name}, must lie in the joint's range [{lo}, {hi}], got {tg[m]!r}")
            qref = tg
        rt = np.zeros(4) if rates is None else as_floats(rates)
        if rt is None or rt.shape != (4,) or not np.all(np.isfinite(rt)):
            raise ValueError(f"rates must be 4 finite values, got {rates!r}")
        if switch:
            d[L.DRIVE_MODE] = L.DRIVE_IDEAL
            d[L.DRIVE_TAUFF] = 0.0
        d[L.DRIVE_T0] = t
        d[L.DRIVE_QREF] = qref
        d[L.DRIVE_QDREF] = rt

    def release_drive(self) -> None:
        """Passive joints: no drive forces at all (the rope then pays out freely)."""
        self.drive[:] = 0.0

    def drop_load(self) -> None:
        """Release the payload: its mass leaves the hook at once (case study 1, scenario B)."""
        self.x[L.PAYLOAD] = 0.0
        self.x[L.HIST_DT] = 0.0  # the mass jumps: the next step starts afresh (backward Euler)
        self._refresh()

    def advance(self, duration: float) -> int:
        """Simulate ``duration`` seconds (rounded to whole physics steps, a half step to the even
        count; at most ``MAX_STEPS`` steps a call, else ValueError). Returns the status
        (0 ok; 1 non-finite state; 2 singular iteration matrix; 3 energy created: the call's
        energy balance, :attr:`energy_balance`, shows energy no drive put in): after a failure
        the state is finite and further calls do nothing (after 1: the state the call started
        from; after 2: the last finite (sub)step's; after 3: where the call ended), and so are the outputs
        and measures read from it.

        The same run in one call or in several is the same to round-off, not bit for bit, with
        the hydraulic drive: each call ends by evaluating the outputs at its final state, which
        solves the pump-line pressures again there, and the next step starts its solve from
        that value (its warm start). A second of the lift in one call and in ten differs by
        about 1e-13 of the chamber pressures; a crane rocking on an edge amplifies that like any
        other perturbation. A given sequence of calls (as the envs make) is bit-identical.
        """
        d = as_float(duration)
        if d is None:
            raise ValueError(f"duration must be a number of seconds, got {duration!r}")
        if not math.isfinite(d) or d < 0:
            raise ValueError(f"duration must be finite and >= 0, got {duration!r}")
        n = d / self.dt
        if n > MAX_STEPS:
            most = MAX_STEPS * self.dt
            raise ValueError(f"duration must be at most {most:.6g} s a call ({MAX_STEPS} steps), got {duration!r}")
        return self._run(int(round(n)), self._no_volts, False)

    def control(self, voltages: np.ndarray, n_steps: int) -> int:
        """One control period: set the four valve voltages (V, within +-10 V) and run
        ``n_steps`` physics steps in one compiled call; :attr:`measures` then holds the named
        physical measures. Returns the status as :meth:`advance` does.

        This is the doorway the environments step through: ``voltages`` a C-contiguous float64
        array (4,) of finite values (the env clips its action; the compiled step saturates
        them at +-10 V) and ``n_steps`` an integer in [0, ``MAX_STEPS``], else ValueError
        (:meth:`command_valves` converts and clips any sequence).
        """
        if self.drive[L.DRIVE_MODE] != L.DRIVE_HYDRAULIC:
            raise ValueError("control needs the hydraulic drive: reset(..., drive='hydraulic')")
        if (
            type(voltages) is not np.ndarray
            or voltages.dtype != np.float64
            or voltages.shape != (4,)
            or not voltages.flags.c_contiguous
        ):
            raise ValueError(f"voltages must be a contiguous float64 array of shape (4,) (V), got {voltages!r}")
        if not np.isfinite(voltages).all():
            raise ValueError(f"voltages must be finite, got {voltages!r}")
        if isinstance(n_steps, (bool, np.bool_)) or not isinstance(n_steps, (int, np.integer)):
            raise ValueError(f"n_steps must be an integer, got {n_steps!r}")
        if not 0 <= n_steps <= MAX_STEPS:
            raise ValueError(f"n_steps must be in [0, {MAX_STEPS}], got {n_steps!r}")
        return self._run(n_steps, voltages, True)

    _no_volts = np.zeros(4)

    def _run(self, n_steps: int, volts: np.ndarray, set_volts: bool) -> int:
        if self.status != L.STATUS_OK:
            return self.status
        _, status = control_step(
            self.params,
            self.cfg,
            self.x,
            self.drive,
            self.work,
            self.out,
            self.dt,
            n_steps,
            volts,
            set_volts,
            self._com,
            self._hull,
            self.measures,
        )
        self.status = int(status)  # ends by evaluating the outputs and measures at the final state
        return self.status

    def _refresh(self) -> None:
        refresh(self.params, self.cfg, self.x, self.drive, self.work, self.out, self._com, self._hull, self.measures)

    # ------------------------------------------------------------------ outputs
    @property
    def t(self) -> float:
        """Simulated time, s."""
        return float(self.x[L.T])

    @property
    def payload(self) -> float:
        return float(self.x[L.PAYLOAD])

    @property
    def joints(self) -> np.ndarray:
        """q7..q13 (rad, rad, m, rad, rad, rad, m), the rope's q10..q12 in the simulator's chart
        (:attr:`rope_angles`, computed from its quaternion)."""
        return np.concatenate([self.x[L.Q_ARM], self.rope_angles, [self.x[L.Q_HOIST]]])

    @property
    def joint_rates(self) -> np.ndarray:
        """qd7, qd8, qd9 (rad/s, rad/s, m/s), the rope frame's angular velocity in its own axes
        x12, y12, z12 (rad/s; the spherical joint's velocity, not the angles' rates), qd13 (m/s)."""
        return self.x[L.V_JOINTS].copy()

    @property
    def event_counts(self) -> np.ndarray:
        """The integrator's counters since this simulator was built (``state.EVENT_COUNTS``):
        physics steps, backward-Euler restarts, contact-event and hydraulic-event substeps."""
        return self.work.counts.copy()

    @property
    def base_position(self) -> np.ndarray:
        """World position of point A (origin of frame 6, on the swing axis), m."""
        return self.x[L.Q_POS].copy()

    @property
    def base_rotation(self) -> np.ndarray:
        """R_0^6 (3, 3)."""
        return self.work.R[0].copy()

    @property
    def base_rpy(self) -> np.ndarray:
        """Base roll, pitch, yaw (rad) relative to upright (measures.py convention)."""
        return self.measures[M_ROLL : M_YAW + 1].copy()

    @property
    def tilt(self) -> float:
        """Angle between the carrier's vertical axis and world z, rad."""
        return float(self.measures[M_TILT])

    @property
    def q(self) -> np.ndarray:
        """The paper's q1..q13 (m, m, m, rad, rad, rad, then q7..q13), with q10..q12 in the
        paper's rope chart (q10 about the boom axis, q11 the rope's angle from it), computed
        from the rope's quaternion (``dynamics.rope_chart``)."""
        return self._q_of(self.x, self.work)

    @property
    def rope_angles(self) -> np.ndarray:
        """The rope's angles in the simulator's chart (q10 in-plane swing, q11 = pi/2 +
        out-of-plane sway, q12 hook spin), rad, computed from the rope's quaternion: the
        quaternion's ``dynamics.rope_chart`` after Rx(model.ROPE_CHART_ROTATION) on frame 9.
        Setting them sets the quaternion (and refreshes the outputs); the rope's angular
        velocity is left as it is."""
        r = self.x[L.Q_ROPE]
        return np.array(rope_chart(r[0], r[1], r[2], r[3], ROPE_CHART_ROTATION))

    @rope_angles.setter
    def rope_angles(self, angles: Sequence[float]) -> None:
        a = np.asarray(angles, dtype=float)
        if a.shape != (3,) or not np.all(np.isfinite(a)):
            raise ValueError(f"rope_angles must be 3 finite angles (rad), got {angles!r}")
        self.x[L.Q_ROPE] = rope_quaternion(a[0], a[1], a[2], ROPE_CHART_ROTATION)
        self._refresh()

    @property
    def sway(self) -> np.ndarray:
        """Load sway from plumb (rad): in the luffing plane (positive away from the swing axis)
        and out of it (positive counter-clockwise seen from above); ``measures.sway_angles``."""
        return self.measures[M_SWAY : M_SWAY + 2].copy()

    @property
    def qd(self) -> np.ndarray:
        """The paper's qd1..qd13 (central difference of q along the present velocity)."""
        h = 1e-6
        xp = self.x.copy()
        xm = self.x.copy()
        integrate_q(xp, h)
        integrate_q(xm, -h)
        qp = self._q_of(xp)
        qm = self._q_of(xm)
        d = qp - qm
        for i in (3, 4, 5, 9, 10, 11):
            d[i] = (d[i] + math.pi) % (2 * math.pi) - math.pi
        return d / (2 * h)

    def _q_of(self, x: np.ndarray, w=None) -> np.ndarray:
        if w is None:
            w = make_work()
            kinematics(self.params, x[L.Q], w)
        # paper rope chart: R_9^12 = Rz(q10) Rx(-pi/2) Rz(q11) Rx(pi/2) Rz(q12) of the quaternion
        r = x[L.Q_ROPE]
        rope = rope_chart(r[0], r[1], r[2], r[3], 0.0)
        j = np.concatenate([x[L.Q_ARM], rope, [x[L.Q_HOIST]]])
        b6 = self.model.geometry.base_row  # link 6: the paper's virtual base chain's last row
        return np.concatenate([paper_base_coordinates(w.R[0], w.p[0], d6=b6.d, a6=b6.a), j])

    @property
    def support_forces(self) -> np.ndarray:
        """Normal force at the eight supports (a, b, c, d outriggers; 4 wheels), N."""
        return self.out[L.FN][:N_SUPPORTS].copy()

    @property
    def friction_forces(self) -> np.ndarray:
        """Friction force on the crane at each support, world x and y, N (8, 2)."""
        return self.out[L.FT].reshape(L.NC, 2)[:N_SUPPORTS].copy()

    @property
    def load_ground_force(self) -> float:
        """Normal force of the ground on the hook/load, N (0 while it hangs)."""
        return float(self.out[L.FN][L.IC_LOAD])

    @property
    def tip_ground_force(self) -> float:
        """Normal force of the ground on the boom tip, N (0 unless the boom lies on the ground)."""
        return float(self.out[L.FN][L.IC_TIP])

    @property
    def rope_tension(self) -> float:
        """Rope tension, N (>= 0; 0 when slack or with a passive drive)."""
        return float(self.out[L.ROPE_TENSION])

    @property
    def contact_points(self) -> np.ndarray:
        """World positions of the contacts (``state.NC`` = 31, 3), m, in the order of
        ``state.CONTACT_FIELDS``: the 8 supports, the hook, the boom tip, then the hull
        (``CraneModel.hull``): the carrier's 8 corners, the superstructure's 8, 3 points along
        the boom and 2 along the telescope."""
        pos = np.empty((L.NC, 3))
        contact_positions(self.params, self.work, pos)
        return pos

    @property
    def hull_ground_force(self) -> float:
        """Summed normal force of the ground on the hull: the carrier's and the superstructure's
        corners and the boom's length (N; 0 unless the crane has overturned onto them)."""
        return float(np.sum(self.out[L.FN][L.IC_HULL :]))

    @property
    def ground_displacement(self) -> np.ndarray:
        """Ground surface y_i under each support, m (negative = ground dropped)."""
        return self.out[L.GROUND_Y].copy()

    @property
    def center_of_mass(self) -> np.ndarray:
        """Centre of mass of the machine with its payload, world, m."""
        center_of_mass(self.params, self.x[L.PAYLOAD], self.work, self._com)
        return self._com.copy()

    @property
    def hook_position(self) -> np.ndarray:
        """World position of the hook (frame 13 origin), m."""
        return self.work.p[7].copy()

    @property
    def boom_tip(self) -> np.ndarray:
        """World position of the boom tip (frame 9 origin), m."""
        return self.work.p[3].copy()

    def stability(self) -> Stability:
        """Stability margin, force-angle measure, centre of pressure, support polygon."""
        center_of_mass(self.params, self.x[L.PAYLOAD], self.work, self._com)
        margin, fa, cx, cy, n = stability(self.work.cpos, self.out, self._com, self._hull)
        return Stability(float(margin), float(fa), (float(cx), float(cy)), tuple(int(i) for i in self._hull[:n]))

    # hydraulic outputs (meaningful with drive="hydraulic")
    @property
    def spool(self) -> np.ndarray:
        """Spool positions x_sp of the four valves, normalised stroke (-1..1)."""
        return self.x[L.XSP].copy()

    @property
    def chamber_pressures(self) -> np.ndarray:
        """(P_1, P_2) of swing, boom, telescope, winch, Pa (4, 2)."""
        return self.x[L.PCH].reshape(4, 2).copy()

    @property
    def hydraulic(self) -> dict:
        """Per function (swing, boom, telescope, winch): P_s, P_1, P_2 (Pa), x_sp, Q_i, Q_o, Q_e
        (m^3/s), X, X_dot, void_1, void_2 (cavitation voids of the chambers, m^3); and
        pump_flow (m^3/s), summing_pressure (Pa), power (W), energies (J)."""
        o = self.out
        return {
            "P_s": o[L.H_PS].copy(),
            "P_1": self.x[L.PCH][0::2].copy(),
            "P_2": self.x[L.PCH][1::2].copy(),
            "x_sp": self.x[L.XSP].copy(),
            "Q_i": o[L.H_QI].copy(),
            "Q_o": o[L.H_QO].copy(),
            "Q_e": o[L.H_QE].copy(),
            "X": o[L.H_X].copy(),
            "X_dot": o[L.H_XD].copy(),
            "void_1": self.x[L.VV][0::2].copy(),
            "void_2": self.x[L.VV][1::2].copy(),
            "pump_flow": float(o[L.H_PUMPQ]),
            "summing_pressure": float(o[L.H_PSUM]),
            "power": float(o[L.H_POWER]),
            "energy_pump": float(self.x[L.EN][0]),
            "energy_dissipated": float(self.x[L.EN][1]),
            "energy_actuators": float(self.x[L.EN][2]),
        }

    @property
    def energy_balance(self) -> tuple[float, float]:
        """The energy check of the last ``advance`` / ``control`` call (``integrator.energy_check``):
        (energy created beyond the drives' work, J; the tolerance it was held to, J). Negative
        created energy is dissipation."""
        return float(self.work.energy[2]), float(self.work.energy[3])

    def energy(self) -> float:
        """Total mechanical energy (kinetic + gravity + contact springs), J."""
        return float(mechanical_energy(self.params, self.cfg, self.x, self.work))

    def static_payload_limit(
        self,
        swing: float,
        elevation: float,
        telescope: float,
        rope: float = 5.0,
        mode: str = "outriggers",
        compliant: bool = True,
    ) -> float:
        """Static tipping payload (kg) of a pose (:func:`statics.static_payload_limit`): by
        default the compliant one, the largest payload with which the crane stands on its
        supports (what ``reset`` finds ``settled``); ``compliant=False`` the rigid hand moment
        balance of a load-moment chart. The simulator's state is left unchanged."""
        if not isinstance(compliant, (bool, np.bool_)):  # "no" would read as True
            raise ValueError(f"static_payload_limit: compliant must be True or False, got {compliant!r}")
        return statics.static_payload_limit(self, swing, elevation, telescope, rope, mode, compliant)

    # ------------------------------------------------------------------ state
    def get_state(self) -> np.ndarray:
        """The whole simulator state as one flat float64 array (``STATE_SIZE``,): the physical
        state x (``state.py``), the drive command, the contact configuration, the support mode,
        the status and the settled flag. ``set_state`` of it continues bit for bit."""
        return np.concatenate(
            [
                self.x,
                self.drive,
                self.cfg,
                [_MODE_CODE[self.mode], float(self.status), float(self.settled)],
            ]
        )

    def set_state(self, state: np.ndarray) -> None:
        """Restore a state from :meth:`get_state` (same model; the parameters are not part of
        it). ValueError for one no run can reach: a non-finite entry (but a failure time, which
        may be +inf), a quaternion that is not of unit length, a drive mode, status, contact
        configuration, support mode or settled flag outside their codes, a negative payload."""
        s = np.asarray(state, dtype=float)
        if s.shape != (STATE_SIZE,):
            raise ValueError(f"state must have shape ({STATE_SIZE},) as get_state returns, got {s.shape}")
        a, b, c = L.NX, L.NX + L.ND, L.NX + L.ND + L.NC
        _check_x(s[:a], "state")
        if not np.all(np.isfinite(s[a:])):
            raise ValueError("state's drive command, configuration and flags must be finite")
        if s[a + L.DRIVE_MODE] not in (L.DRIVE_PASSIVE, L.DRIVE_IDEAL, L.DRIVE_HYDRAULIC):
            raise ValueError(f"state's drive mode must be 0, 1 or 2, got {s[a + L.DRIVE_MODE]!r}")
        if not np.all((s[b:c] == 0.0) | (s[b:c] == 1.0)):
            raise ValueError("state's contact configuration entries must be 0 or 1")
        if s[c + 1] not in (L.STATUS_OK, 1.0, 2.0, 3.0) or s[c + 2] not in (0.0, 1.0):
            raise ValueError(f"state's status must be 0-3 and its settled flag 0 or 1, got {s[c + 1]!r}, {s[c + 2]!r}")
        mode = {v: k for k, v in _MODE_CODE.items()}.get(float(s[c]))
        if mode is None:
            raise ValueError(f"state's support mode code must be one of {sorted(_MODE_CODE.values())}, got {s[c]!r}")
        self.x[:] = s[:a]
        self.drive[:] = s[a:b]
        self.cfg[:] = s[b:c]
        self.mode = mode
        self.status = int(s[c + 1])
        self.settled = bool(s[c + 2])
        self._refresh()

    def set_physical_state(self, x: np.ndarray) -> None:
        """Set the physical state x only (``state.py`` layout, ``NX``,), e.g. a reference
        solution's; the drive command, contact configuration and support mode stay."""
        x = np.asarray(x, dtype=float)
        if x.shape != (L.NX,):
            raise ValueError(f"x must have shape ({L.NX},), got {x.shape}")
        _check_x(x, "x")
        self.x[:] = x
        self.status = L.STATUS_OK
        self._refresh()

    def _snapshot(self):
        return (self.x.copy(), self.cfg.copy(), self.drive.copy(), self.mode, self.status, self.settled)

    def _restore(self, saved) -> None:
        self.x[:], self.cfg[:], self.drive[:], self.mode, self.status, self.settled = saved
        self._refresh()
