"""The hydraulic drive's parameters (immutable, validated dataclasses) and their packing into the
float64 vector ``Params.hyd`` that the compiled kernels of :mod:`crane_env.physics.hydraulics` read.

Values: ``shared/design/reference-crane.md`` section Hydraulics; deviations are marked where
they are set (:func:`reference_hydraulics`). Symbols and the sign convention: see
:mod:`crane_env.physics.hydraulics`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from crane_env.physics.state import DRIVEN, IDRUM, NFUN, VJ0, layout

#: types that ``float()`` accepts but that are no quantity (True would pass as 1.0 m, 1.0 s, ...)
NOT_A_QUANTITY = (str, bytes, bool, np.bool_)


def as_float(value) -> float | None:
    """float(value) for a real number, None for what is no quantity: a string, a bool, None, an
    array (even of one number) or list, a complex number, an int past the float range (10**400)."""
    if (
        isinstance(value, NOT_A_QUANTITY)
        or value is None
        or isinstance(value, (np.ndarray, complex, np.complexfloating))
    ):
        return None  # (numpy's complex scalars would pass float() with a warning, their imaginary part dropped)
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        return None


def as_floats(value) -> np.ndarray | None:
    """``value`` (a sequence or array of any shape) as a float64 array of its shape, None where
    it is a string or ragged or an entry is no quantity (``as_float``: no bools, which numpy
    would take as 1.0)."""
    if isinstance(value, np.ndarray) and value.dtype.kind in "iuf":
        return value.astype(np.float64)
    if isinstance(value, (str, bytes)):
        return None
    try:
        entries = np.asarray(value, dtype=object)
    except ValueError:  # ragged
        return None
    floats = [as_float(x) for x in entries.flat]
    if any(x is None for x in floats):
        return None
    return np.array(floats, dtype=np.float64).reshape(entries.shape)


def _pos(owner: str, name: str, value: float, allow_zero: bool = False) -> float:
    v = as_float(value)
    if v is None:
        raise ValueError(f"{owner}.{name} must be a finite number, got {value!r}")
    if not math.isfinite(v) or v < 0.0 or (v == 0.0 and not allow_zero):
        raise ValueError(f"{owner}.{name} must be {'>= 0' if allow_zero else '> 0'} and finite, got {value!r}")
    return v


@dataclass(frozen=True)
class Valve:
    """Open-center directional valve (Figure 7). Areas in m^2 at full stroke; ``overlap`` the
    dead band as a fraction of the stroke; the bypass closes linearly and is shut at
    ``bypass_closed`` of the stroke. Spool: time constant tau_c (s)."""

    a_max: float = 6.87e-5  # m^2: full pump flow 2.5e-3 m^3/s at 1.5 MPa drop (sheet)
    a_bypass: float = 6.87e-5  # m^2: neutral stand-by pressure about 1.5 MPa
    overlap: float = 0.1
    bypass_closed: float = 0.8
    tau_c: float = 0.03  # s
    # anti-cavitation make-up check valves from tank into each chamber [assumed]; an overrunning
    # load (a fast-lowered winch) can still empty a chamber faster than they refill it: it then
    # cavitates (Hydraulics.p_vapour)
    a_makeup: float = 6.87e-5  # m^2

    def __post_init__(self):
        for f in ("a_max", "a_bypass", "tau_c", "a_makeup"):
            object.__setattr__(self, f, _pos("Valve", f, getattr(self, f)))
        for f in ("overlap", "bypass_closed"):
            object.__setattr__(self, f, _pos("Valve", f, getattr(self, f), allow_zero=True))
        if not 0.0 <= self.overlap < 0.5:
            raise ValueError(f"Valve.overlap must be in [0, 0.5), got {self.overlap!r}")
        if not self.overlap < self.bypass_closed <= 1.0:
            raise ValueError(f"Valve.bypass_closed must be in (overlap, 1], got {self.bypass_closed!r}")


@dataclass(frozen=True)
class Actuator:
    """A cylinder (areas A_1 cap side, A_2 rod side, m^2; stroke m) or a motor (A_1 = A_2 = D_m,
    m^3/rad, gear ratio ``gear``). ``hose`` is the trapped volume on each side (m^3).

    Leakage [beyond the paper, which neglects it; off by default]: laminar (Hagen-Poiseuille)
    flows linear in the pressure difference, ``leakage`` C_i across the actuator, Q = C_i (P_1 -
    P_2) from chamber 1 to chamber 2, and ``leakage_external`` C_e from each chamber to tank
    (a motor's case drain), Q_k = C_e (P_k - P_e); both m^3/(s Pa). Data-sheet values for motors:
    :func:`motor_leakage` and :meth:`Hydraulics.with_motor_leakage`."""

    kind: str  # "cylinder" | "motor"
    A1: float
    A2: float
    stroke: float = math.inf
    gear: float = 1.0
    hose: float = 2.0e-3
    leakage: float = 0.0  # m^3/(s Pa), chamber 1 -> chamber 2 [beyond the paper: 0]
    leakage_external: float = 0.0  # m^3/(s Pa), each chamber -> tank [beyond the paper: 0]

    def __post_init__(self):
        if self.kind not in ("cylinder", "motor"):
            raise ValueError(f"Actuator.kind must be 'cylinder' or 'motor', got {self.kind!r}")
        for f in ("A1", "A2", "gear", "hose"):
            object.__setattr__(self, f, _pos("Actuator", f, getattr(self, f)))
        for f in ("leakage", "leakage_external"):
            object.__setattr__(self, f, _pos("Actuator", f, getattr(self, f), allow_zero=True))
        if self.kind == "cylinder":
            object.__setattr__(self, "stroke", _pos("Actuator", "stroke", self.stroke))
            if self.A2 > self.A1:
                raise ValueError(f"Actuator.A2 (rod side) must not exceed A1, got {self.A2!r} > {self.A1!r}")
        elif not (as_float(self.stroke) or 0.0) > 0.0:  # no quantity (None) counts as 0
            # a motor turns without end: inf, or any positive number, which nothing reads
            raise ValueError(f"Actuator.stroke of a motor must be > 0 (inf: unbounded), got {self.stroke!r}")

    @staticmethod
    def cylinder(bore: float, rod: float, stroke: float, hose: float = 2.0e-3) -> Actuator:
        """Cylinder from bore and rod diameters (m)."""
        if not (0 < rod < bore):
            raise ValueError(f"Actuator.rod must be in (0, bore), got rod={rod!r}, bore={bore!r}")
        a1 = math.pi * bore**2 / 4
        return Actuator("cylinder", a1, a1 - math.pi * rod**2 / 4, stroke, 1.0, hose)

    @staticmethod
    def motor(
        D_m: float, gear: float, hose: float = 2.0e-3, leakage: float = 0.0, leakage_external: float = 0.0
    ) -> Actuator:
        return Actuator("motor", D_m, D_m, math.inf, gear, hose, leakage, leakage_external)

    def with_leakage(self, leakage: float, leakage_external: float = 0.0) -> Actuator:
        """The same actuator with the leakage coefficients C_i, C_e (m^3/(s Pa))."""
        return replace(self, leakage=leakage, leakage_external=leakage_external)


def motor_leakage(D_m: float, speed: float, dp: float, eta_v: float) -> float:
    """Laminar leakage coefficient (m^3/(s Pa)) of a motor from its data sheet: displacement D_m
    (m^3/rad), volumetric efficiency eta_v at the nominal speed (rad/s) and pressure difference
    dp (Pa). The leakage at that point is the flow the motor takes beyond D_m times its speed,
    D_m speed (1 - eta_v) (eta_v taken as D_m speed / Q_in, to first order in 1 - eta_v), and it
    is linear in the pressure difference: C = D_m speed (1 - eta_v) / dp. (The data-sheet
    parameterisation of e.g. the MathWorks Simscape (SimHydraulics) "Hydraulic Motor" block,
    with the leakage's Hagen-Poiseuille coefficient from the nominal point.)"""
    if not (0.0 < eta_v <= 1.0):
        raise ValueError(f"eta_v must be in (0, 1], got {eta_v!r}")
    for name, v in (("D_m", D_m), ("speed", speed), ("dp", dp)):
        _pos("motor_leakage", name, v)
    return D_m * speed * (1.0 - eta_v) / dp


@dataclass(frozen=True)
class BoomCylinderGeometry:
    """Eyes of the boom-hoist cylinder in the luffing plane (outward, up) about the boom foot:
    the cabin eye fixed on the cabin, the boom eye ``along`` the boom axis and ``below`` it
    (m). X(q8) is the eye distance, dX/dq8 the lever of eq. 17. [assumed; chosen so the boom
    reaches 78 degrees within the stroke and rises 0 -> 70 degrees in about 20 s]"""

    cabin_eye: tuple[float, float] = (0.7, -1.0)
    along: float = 3.0
    below: float = 0.35

    def __post_init__(self):
        eye = as_floats(self.cabin_eye)
        if eye is None or eye.shape != (2,) or not np.all(np.isfinite(eye)):
            raise ValueError(f"BoomCylinderGeometry.cabin_eye must be 2 finite values (m), got {self.cabin_eye!r}")
        object.__setattr__(self, "cabin_eye", (float(eye[0]), float(eye[1])))
        object.__setattr__(self, "along", _pos("BoomCylinderGeometry", "along", self.along))
        object.__setattr__(self, "below", _pos("BoomCylinderGeometry", "below", self.below, allow_zero=True))

    def length(self, elevation: float) -> float:
        e = elevation
        bx = self.along * math.cos(e) + self.below * math.sin(e)
        by = self.along * math.sin(e) - self.below * math.cos(e)
        return math.hypot(bx - self.cabin_eye[0], by - self.cabin_eye[1])


@dataclass(frozen=True)
class Hydraulics:
    """The whole drive: pumps, valves, actuators, oil, reliefs, winch drum and rope."""

    q_max: float = 2.5e-3  # m^3/s per pump (150 L/min)
    power: float = 150.0e3  # W, engine power for the four pumps together (knee at 60 MPa)
    pump_tau: float = 0.05  # s, swash-plate response [assumed]
    p_relief: float = 25.0e6  # Pa, pump-line relief
    p_port_relief: float = 28.0e6  # Pa, chamber (port) reliefs [assumed, above the main one]
    relief_gain: float = 1.0e-8  # m^3/(s Pa): full flow at 0.25 MPa override [assumed]
    p_tank: float = 0.3e6  # Pa
    beta: float = 1.2e9  # Pa
    # cavitation: a chamber that an overrunning load empties faster than it is fed holds its
    # pressure at the vapour pressure and opens a void (state VV) that must fill again first
    p_vapour: float = 0.0  # Pa (absolute; that of mineral oil is a few Pa) [assumed]
    k_orifice: float = 0.62 * math.sqrt(2.0 / 870.0)  # m^1.5/kg^0.5
    valves: tuple[Valve, Valve, Valve, Valve] = (Valve(), Valve(), Valve(), Valve())
    swing: Actuator = field(default_factory=lambda: Actuator.motor(1.6e-5, 300.0))
    boom: Actuator = field(default_factory=lambda: Actuator.cylinder(0.22, 0.16, 1.6))
    telescope: Actuator = field(default_factory=lambda: Actuator.cylinder(0.12, 0.08, 9.5))
    # n = 60 instead of the sheet's 30: with 30 the winch pulls at most 48 kN at 25 MPa (it
    # could not lift 5 t) and pays rope at 1.3 m/s, above the 0.5-1 m/s target; 60 gives
    # 96 kN and 0.65 m/s at full flow.
    winch: Actuator = field(default_factory=lambda: Actuator.motor(1.6e-5, 60.0))
    boom_geometry: BoomCylinderGeometry = field(default_factory=BoomCylinderGeometry)
    telescope_retracted: float = 9.5  # m, q9 at X = 0
    drum_radius: float = 0.25  # m
    drum_inertia: float = 30.0  # kg m^2 at the drum [assumed]
    motor_inertia: float = 0.02  # kg m^2 at each motor shaft [assumed]
    rope_k: float = 2.0e6  # N/m, rope elasticity [assumed: steel rope, a few falls]
    rope_c: float = 2.0e4  # N s/m [assumed]
    # numerical, not physical: the longest substep (s) with which the winch's oil column (drum,
    # rope, winch chambers) is integrated within a physics step longer than it (multirate,
    # hydraulics.winch_substeps); 0: off, the physics step integrates it with the rest (default)
    winch_substep: float = 0.0
    # numerical, not physical: the weight theta of the step's end in the linearly implicit
    # pressure-velocity coupling (hydraulics.hydraulic_forces): 1 is the BDF2 formula (default);
    # below 1 the coupling leans on the predicted state, which cuts BDF2's phase error on the
    # oil-column modes (0.8: 4.3 -> 1.9 % per radian at omega dt = 0.39) at the cost of their
    # numerical damping (none at 0.75; hence the bound); second order either way
    pressure_theta: float = 1.0

    def __post_init__(self):
        for f in (
            "q_max",
            "power",
            "pump_tau",
            "p_relief",
            "p_port_relief",
            "relief_gain",
            "p_tank",
            "beta",
            "k_orifice",
            "drum_radius",
            "drum_inertia",
            "telescope_retracted",
        ):
            object.__setattr__(self, f, _pos("Hydraulics", f, getattr(self, f)))
        for f in ("motor_inertia", "p_vapour", "rope_c", "winch_substep"):
            object.__setattr__(self, f, _pos("Hydraulics", f, getattr(self, f), allow_zero=True))
        object.__setattr__(self, "rope_k", _pos("Hydraulics", "rope_k", self.rope_k))
        object.__setattr__(self, "pressure_theta", _pos("Hydraulics", "pressure_theta", self.pressure_theta))
        if isinstance(self.valves, (str, bytes)) or not hasattr(self.valves, "__iter__"):
            raise ValueError(f"Hydraulics.valves must be 4 Valve entries, got {self.valves!r}")
        if not all(isinstance(v, Valve) for v in tuple(self.valves)):
            raise ValueError(f"Hydraulics.valves must be 4 Valve entries, got {self.valves!r}")
        object.__setattr__(self, "valves", tuple(self.valves))
        for f in ("swing", "boom", "telescope", "winch"):
            if not isinstance(getattr(self, f), Actuator):
                raise ValueError(f"Hydraulics.{f} must be an Actuator, got {type(getattr(self, f)).__name__}")
        if not isinstance(self.boom_geometry, BoomCylinderGeometry):
            raise ValueError(f"Hydraulics.boom_geometry must be a BoomCylinderGeometry, got {self.boom_geometry!r}")
        if self.p_port_relief < self.p_relief:  # the chamber reliefs sit above the pump line's
            raise ValueError(
                f"Hydraulics.p_port_relief must be >= p_relief ({self.p_relief!r} Pa), got {self.p_port_relief!r}"
            )
        if self.p_vapour >= self.p_tank:
            raise ValueError(f"Hydraulics.p_vapour must be below p_tank, got {self.p_vapour!r}")
        if not 0.75 < self.pressure_theta <= 1.0:
            raise ValueError(f"Hydraulics.pressure_theta must be in (0.75, 1], got {self.pressure_theta!r}")
        if self.p_tank >= self.p_relief:
            raise ValueError(f"Hydraulics.p_relief must exceed p_tank, got {self.p_relief!r}")
        if len(self.valves) != 4:
            raise ValueError(f"Hydraulics.valves must hold 4 valves, got {len(self.valves)}")
        if self.swing.kind != "motor" or self.winch.kind != "motor":
            raise ValueError("Hydraulics.swing and Hydraulics.winch must be motors")
        if self.boom.kind != "cylinder" or self.telescope.kind != "cylinder":
            raise ValueError("Hydraulics.boom and Hydraulics.telescope must be cylinders")

    def with_motor_leakage(
        self, eta_v: float = 0.95, external_fraction: float = 0.5, speed: float | None = None, dp: float | None = None
    ) -> Hydraulics:
        """The same drive with laminar leakage in the swing and winch motors [beyond the paper,
        which neglects leakage], sized from a data-sheet volumetric efficiency ``eta_v`` at a
        nominal point: speed (rad/s; default the full pump flow's, q_max / D_m, about 1,500 rpm
        for these 100 cm^3/rev motors) and pressure difference ``dp`` (Pa; default the pump-line
        relief pressure, 25 MPa). The coefficient C = ``motor_leakage(D_m, speed, dp, eta_v)``
        (5.0e-12 m^3/(s Pa) at the defaults) is split into ``external_fraction`` C to the case
        drain (C_e, from each chamber) and the rest across the ports (C_i), so that the motor
        loses C dp at the nominal point (P_2 at the tank pressure). Axial-piston motors of this
        size class have volumetric efficiencies of about 0.9-0.97 at their nominal point, with
        most of the leakage to the case drain (gear motors about 0.85-0.9, with none)."""
        if not 0.0 <= external_fraction <= 1.0:
            raise ValueError(f"external_fraction must be in [0, 1], got {external_fraction!r}")
        motors = {}
        for name in ("swing", "winch"):
            m = getattr(self, name)
            c = motor_leakage(m.A1, self.q_max / m.A1 if speed is None else speed, dp or self.p_relief, eta_v)
            motors[name] = m.with_leakage((1.0 - external_fraction) * c, external_fraction * c)
        return replace(self, **motors)

    @property
    def p_knee(self) -> float:
        """Summing pressure where the power limit starts, Pa (q_max * p_knee = power)."""
        return self.power / self.q_max

    def pump_curve_points(self) -> np.ndarray:
        """Vertices (summing pressure Pa, flow m^3/s) of the piecewise-linear swash-plate curve
        of Figure 8: full flow up to the knee, then three spring segments whose vertices lie
        on the power hyperbola Q = power / P_sum, up to 4 x p_relief (flow held beyond)."""
        p_end = 4.0 * self.p_relief
        ps = np.linspace(self.p_knee, max(p_end, self.p_knee * 1.01), N_PUMP_POINTS - 1)
        pts = [(0.0, self.q_max)] + [(p, self.power / p) for p in ps]
        return np.array(pts)


def reference_hydraulics() -> Hydraulics:
    """The sheet's drive (see the n = 60 deviation on ``Hydraulics.winch``)."""
    return Hydraulics()


# ----------------------------------------------------------------------------- packing
# The layout of ``Params.hyd`` (float64), derived with ``state.layout``: the scalars, then the
# boom cylinder's geometry, the pump curve, one record per valve and per actuator (functions
# swing, boom, telescope, winch), the vapour pressure, each actuator's kind and velocity index,
# its leakage coefficients, the winch's multirate substep, the pressure coupling's weight.
#: the boom cylinder's eyes: cabin eye (x, y), boom eye along and below the boom axis (m), the
#: eye distance X_min at which the cylinder is fully retracted (m)
BOOM_FIELDS = (("eye_x", 1), ("eye_y", 1), ("along", 1), ("below", 1), ("x_min", 1))
#: one valve's record (the Valve fields)
VALVE_FIELDS = (("a_max", 1), ("a_bypass", 1), ("overlap", 1), ("bypass_closed", 1), ("tau_c", 1), ("a_makeup", 1))
#: one actuator's record: areas A_1, A_2 (m^2; a motor's displacement D_m, m^3/rad), stroke (m;
#: 0 for a motor), gear ratio, hose volume (m^3), the motor inertia it adds on its joint (kg m^2)
ACTUATOR_FIELDS = (("A1", 1), ("A2", 1), ("stroke", 1), ("gear", 1), ("hose", 1), ("extra_inertia", 1))
#: vertices (summing pressure, flow) of the pump's swash-plate curve (``Hydraulics.pump_curve_points``)
N_PUMP_POINTS = 5

_HBO, _, HB_N = layout(BOOM_FIELDS)
HB_EYE_X = _HBO["eye_x"]
HB_EYE_Y = _HBO["eye_y"]
HB_ALONG = _HBO["along"]
HB_BELOW = _HBO["below"]
HB_XMIN = _HBO["x_min"]
_HVO, _, HV_N = layout(VALVE_FIELDS)
HV_AMAX = _HVO["a_max"]
HV_ABYPASS = _HVO["a_bypass"]
HV_OVERLAP = _HVO["overlap"]
HV_CLOSED = _HVO["bypass_closed"]
HV_TAU = _HVO["tau_c"]
HV_MAKEUP = _HVO["a_makeup"]
_HAO, _, HA_N = layout(ACTUATOR_FIELDS)
HA_A1 = _HAO["A1"]
HA_A2 = _HAO["A2"]
HA_STROKE = _HAO["stroke"]
HA_GEAR = _HAO["gear"]
HA_HOSE = _HAO["hose"]
HA_INERTIA = _HAO["extra_inertia"]

HYD_FIELDS = (
    ("q_max", 1),
    ("pump_tau", 1),
    ("p_relief", 1),
    ("p_port_relief", 1),
    ("relief_gain", 1),
    ("p_tank", 1),
    ("beta", 1),
    ("k_orifice", 1),
    ("drum_mass", 1),  # (J_drum + n^2 J_motor) / r^2, kg
    ("drum_radius", 1),
    ("rope_k", 1),
    ("rope_c", 1),
    ("telescope_retracted", 1),
    ("boom", HB_N),
    ("pump", 2 * N_PUMP_POINTS),
    ("valves", NFUN * HV_N),
    ("actuators", NFUN * HA_N),
    ("p_vapour", 1),
    ("kind", NFUN),  # each function's actuator: ACT_CYLINDER or ACT_MOTOR (Actuator.kind)
    ("velocity_index", NFUN),  # the solver velocity index of its joint (FUNCTION_VELOCITY)
    ("leakage", 2 * NFUN),  # each function's actuator: C_i, C_e (m^3/(s Pa); Actuator.leakage*)
    ("winch_substep", 1),  # s, the winch's multirate substep (0: off)
    ("pressure_theta", 1),  # the pressure-velocity coupling's weight of the step's end (1: BDF2)
)
_HO, _, NH = layout(HYD_FIELDS)
H_QMAX = _HO["q_max"]
H_TAUP = _HO["pump_tau"]
H_PREL = _HO["p_relief"]
H_PPORT = _HO["p_port_relief"]
H_KREL = _HO["relief_gain"]
H_PE = _HO["p_tank"]
H_BETA = _HO["beta"]
H_K = _HO["k_orifice"]
H_DRUM_M = _HO["drum_mass"]
H_DRUM_R = _HO["drum_radius"]
H_ROPE_K = _HO["rope_k"]
H_ROPE_C = _HO["rope_c"]
H_TEL0 = _HO["telescope_retracted"]
H_BOOM = _HO["boom"]
H_PUMP = _HO["pump"]
H_VALVE = _HO["valves"]  # valve j's record at H_VALVE + HV_N j
H_ACT = _HO["actuators"]  # actuator j's record at H_ACT + HA_N j
H_PV = _HO["p_vapour"]
H_KIND = _HO["kind"]  # actuator j's kind at H_KIND + j
H_VIDX = _HO["velocity_index"]  # actuator j's velocity index at H_VIDX + j
H_LEAK = _HO["leakage"]  # actuator j's C_i at H_LEAK + 2 j, C_e at H_LEAK + 2 j + 1
H_WSUB = _HO["winch_substep"]
H_THETA = _HO["pressure_theta"]

#: values of hyd[H_KIND + j]
ACT_CYLINDER = 0.0
ACT_MOTOR = 1.0
#: the solver velocity index each function's actuator drives: q7 (swing), q8 (boom), q9
#: (telescope), the winch drum
FUNCTION_VELOCITY = (VJ0 + DRIVEN[0], VJ0 + DRIVEN[1], VJ0 + DRIVEN[2], IDRUM)


def pack_hydraulics(h: Hydraulics) -> np.ndarray:
    """Pack the drive into one read-only float64 array (layout ``HYD_FIELDS``, offsets H_* above)."""
    a = np.zeros(NH)
    a[H_QMAX] = h.q_max
    a[H_TAUP] = h.pump_tau
    a[H_PREL] = h.p_relief
    a[H_PPORT] = h.p_port_relief
    a[H_KREL] = h.relief_gain
    a[H_PE] = h.p_tank
    a[H_BETA] = h.beta
    a[H_PV] = h.p_vapour
    a[H_K] = h.k_orifice
    J = h.drum_inertia + h.winch.gear**2 * h.motor_inertia
    a[H_DRUM_M] = J / h.drum_radius**2
    a[H_DRUM_R] = h.drum_radius
    a[H_ROPE_K] = h.rope_k
    a[H_ROPE_C] = h.rope_c
    a[H_TEL0] = h.telescope_retracted
    a[H_WSUB] = h.winch_substep
    a[H_THETA] = h.pressure_theta
    g = h.boom_geometry
    a[H_BOOM + HB_EYE_X] = g.cabin_eye[0]
    a[H_BOOM + HB_EYE_Y] = g.cabin_eye[1]
    a[H_BOOM + HB_ALONG] = g.along
    a[H_BOOM + HB_BELOW] = g.below
    x_min = g.length(0.0) - 0.05  # cylinder fully retracted 5 cm below 0 degrees
    a[H_BOOM + HB_XMIN] = x_min  # the stroke's reach of the elevation range: CraneModel checks it
    a[H_PUMP : H_PUMP + 2 * N_PUMP_POINTS] = h.pump_curve_points().reshape(-1)
    for j, v in enumerate(h.valves):
        o = H_VALVE + HV_N * j
        for name, _ in VALVE_FIELDS:
            a[o + _HVO[name]] = getattr(v, name)
    for j, act in enumerate((h.swing, h.boom, h.telescope, h.winch)):
        o = H_ACT + HA_N * j
        a[o + HA_A1] = act.A1
        a[o + HA_A2] = act.A2
        a[o + HA_STROKE] = act.stroke if act.kind == "cylinder" else 0.0
        a[o + HA_GEAR] = act.gear
        a[o + HA_HOSE] = act.hose
        # a motor's inertia on the joint it turns (the swing's on q7; the winch motor's is in
        # the drum mass)
        on_joint = act.kind == "motor" and FUNCTION_VELOCITY[j] != IDRUM
        a[o + HA_INERTIA] = act.gear**2 * h.motor_inertia if on_joint else 0.0
        a[H_KIND + j] = ACT_MOTOR if act.kind == "motor" else ACT_CYLINDER
        a[H_VIDX + j] = FUNCTION_VELOCITY[j]
        a[H_LEAK + 2 * j] = act.leakage
        a[H_LEAK + 2 * j + 1] = act.leakage_external
    a.setflags(write=False)
    return a
