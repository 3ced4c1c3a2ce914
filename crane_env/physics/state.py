"""Layout of the flat float64 arrays (Pinocchio's *Data* for this simulator).

Named slices only: code outside the physics core never indexes the arrays with bare numbers.
Every offset is derived by :func:`layout` from an ordered tuple of (name, size): ``STATE_FIELDS``,
``DRIVE_FIELDS``, ``OUT_FIELDS`` here, ``HYD_FIELDS`` in :mod:`.hydraulic_model`, the parameter and
work buffers in :mod:`.buffers` (tests/test_layout.py pins the values).

State ``x`` (float64, length ``NX``)
-------------------------------------
========  ==========  ===================================================================
slice     size        meaning (SI units)
========  ==========  ===================================================================
Q         15          configuration: [0:3] world position of point A (origin of frame 6), m;
                      [3:7] unit quaternion (w, x, y, z) of R_0^6 (frame 6 -> world);
                      [7:10] q7, q8, q9 (rad, rad, m) as in Table 1; [10:14] unit
                      quaternion (w, x, y, z) of the rope's spherical joint, R_9^12 (the
                      rope frame 12 in the boom-tip frame 9: it replaces the paper's q10..q12,
                      see dynamics.py); [14] q13 (m)
V         13          velocity, 13 generalized velocities in the paper's order:
                      [0:3] velocity of A in frame-6 coordinates, m/s; [3:6] angular
                      velocity of frame 6 in frame-6 coordinates, rad/s; [6:9] qd7..qd9;
                      [9:12] angular velocity of the rope frame 12 relative to frame 9, in
                      frame-12 coordinates, rad/s; [12] qd13
Z         62          LuGre bristle deflections z (eq. 7), contact-major (contact, axis x/y), m;
                      contacts 0..7 are the supports, 8 the hook/load, 9 the boom tip, 10..30
                      the hull (``CONTACT_FIELDS``)
S         8           soil settlement s under each support (Duhamel state), m
TF        8           failure start time t_f per support (inf = not failed), s
T         1           simulated time, s
PAYLOAD   1           payload mass on the hook, kg (0 after a drop)
XSP       4           spool positions x_sp (normalised stroke) of the swing, boom, telescope,
                      winch valves (eq. 21)
PCH       8           chamber pressures, Pa, function-major: (P_1, P_2) of swing, boom,
                      telescope, winch (eqs. 12-15, 18-19)
QP        1           pump flow Q, m^3/s (Figure 8)
LD        1           winch drum: rope paid out L_d, m
LDD       1           drum rate dL_d/dt, m/s
PS        4           pump-line pressures P_s, Pa (algebraic; kept as the solver's start value)
EN        4           energy integrals, J: pump (P_s - P_e) Q, orifice and relief dissipation,
                      actuator work of the gauge pressures, spare
EVENT_TAIL 1          time still to be split into substeps after a contact event, s (the
                      integrator's ``EVENT_TAIL_TIME``; 0 outside an event's tail)
HIST_V    14          BDF2 history: the previous step's velocity increment (V and the drum rate)
HIST_Q    14          BDF2 history: the previous step's position increment in velocity
                      coordinates, but the base's translation in world coordinates (m): [0:3]
                      world translation, [3:6] body rotation vector (rad), [6:9] q7..q9,
                      [9:12] the rope's rotation vector in frame-12 coordinates (rad), [12]
                      q13, [13] L_d
HIST_P    8           BDF2 history: the previous step's chamber-pressure increments, Pa
HIST_DT   1           length of the previous step, s (0: no history, the next step is BE)
VV        8           vapour (void) volume of each chamber, m^3, same order as PCH: > 0 while
                      the chamber cavitates (its pressure then sits at the vapour pressure)
========  ==========  ===================================================================

The solver's velocity has 14 entries: V (13) and the drum rate LDD.

Drive command ``drive`` (float64, length ``ND``)
-----------------------------------------------
DRIVE_MODE (0 = passive: no joint forces; 1 = ideal PD servo; 2 = hydraulic), DRIVE_T0 (s),
DRIVE_QREF (4: q7, q8, q9, q13 references at T0; in hydraulic mode the four valve voltages,
V), DRIVE_QDREF (4, their rates), DRIVE_TAUFF (4, feed-forward generalized forces, N m or N).

Outputs ``out`` (float64, length ``NOUT``), evaluated at the state the step started from
---------------------------------------------------------------------------------------
FN (NC = 31) normal force of each contact, N; FT (31, 2) friction force on the crane in world x, y, N;
ROPE_TENSION, N; TAU_DRIVE (4) drive forces on q7, q8, q9 and the rope/drum; GROUND_Y (8)
ground surface displacement y_i under each support, m; STATUS (0 ok, 1 non-finite state, 2
singular matrix, 3 energy created: ``integrator.energy_check``); hydraulics per function (4
each): H_PS supply pressure P_s (Pa), H_QI flow into the fed chamber, H_QO flow out of the
drained one, H_QE bypass flow (m^3/s), H_X actuator displacement (m or motor rad), H_XD its
rate; H_PUMPQ pump flow (m^3/s), H_PSUM summing pressure (Pa), H_POWER hydraulic power drawn (W).
"""


def layout(fields, start=0):
    """The offsets of a flat array made of consecutive fields: ``fields`` is an ordered tuple of
    (name, size). Returns ({name: offset}, {name: slice}, end), the first field at ``start``
    (``end`` is the total size for ``start`` = 0). Every offset constant below is derived with it."""
    offsets, slices = {}, {}
    o = start
    for name, size in fields:
        if name in offsets:
            raise ValueError(f"layout: field {name!r} appears twice")
        n = int(size)
        offsets[name] = o
        slices[name] = slice(o, o + n)
        o += n
    return offsets, slices, o


NJ = 7  # joint velocities qd7..qd13 (the rope's spherical joint counts three)
NB = 8  # bodies: 0 = base (frame 6), 1..7 = frames 7..13
NS = 8  # supports
IB_BASE = 0  # body of the carrier (frame 6)
IB_CABIN = 1  # body of the superstructure (frame 7)
IB_BOOM = 2  # body of the boom's base section (frame 8)
IB_TIP = 3  # body of the telescope and the boom tip (frame 9)
IB_HOOK = 7  # body of the hook (frame 13)

# ---- contacts with the ground plane, in this order (``CONTACT_FIELDS``): the 8 supports, the
# hook/load, the boom tip, then the hull (``model.Hull``, for overturns): the carrier's 8 outer
# corners, the superstructure's 8, points along the boom's base section and the telescope.
# The hull's counts are fixed here (the compiled layout); their positions are the model's.
N_CARRIER = 8  # corners of the carrier's box (frame 6)
N_CABIN = 8  # corners of the superstructure's box (frame 7)
N_BOOM = 3  # points along the boom's base section (frame 8)
N_TELESCOPE = 2  # points along the telescope (frame 9), moving with q9
CONTACT_FIELDS = (
    ("SUPPORTS", NS),
    ("LOAD", 1),
    ("TIP", 1),
    ("CARRIER", N_CARRIER),
    ("CABIN", N_CABIN),
    ("BOOM", N_BOOM),
    ("TELESCOPE", N_TELESCOPE),
)
_CO, CONTACTS, NC = layout(CONTACT_FIELDS)  # NC = 31 contacts
IC_LOAD = _CO["LOAD"]  # 8
IC_TIP = _CO["TIP"]  # 9
IC_CARRIER = _CO["CARRIER"]  # 10
IC_CABIN = _CO["CABIN"]  # 18
IC_BOOM = _CO["BOOM"]  # 26
IC_TELESCOPE = _CO["TELESCOPE"]  # 29
IC_HULL = IC_CARRIER  # the first hull contact; the hull is IC_HULL..NC-1
NHULL = NC - IC_HULL
#: the hull's groups (carrier, superstructure, boom, telescope): first contact and body of each;
#: a group's contacts are consecutive and fixed on its body (``contacts.hull_lowest``)
NHG = 4
HULL_FIRST = (IC_CARRIER, IC_CABIN, IC_BOOM, IC_TELESCOPE)
HULL_BODY = (IB_BASE, IB_CABIN, IB_BOOM, IB_TIP)
NFUN = 4  # hydraulic functions / valves: swing, boom, telescope, winch
NCH = 2 * NFUN  # hydraulic chambers

# ---- configuration q and velocity v (the state's first two fields)
#: the arm's joints q7, q8, q9, the rope's spherical joint (a unit quaternion in q, its angular
#: velocity in v: 4 and 3 entries), the rope length q13
Q_FIELDS = (("POS", 3), ("QUAT", 4), ("ARM", 3), ("ROPE", 4), ("HOIST", 1))
V_FIELDS = (("LIN", 3), ("ANG", 3), ("ARM", 3), ("ROPE", 3), ("HOIST", 1))
_QO, _QS, NQ = layout(Q_FIELDS)
_VO, _, NV = layout(V_FIELDS)
NVE = NV + 1  # solver unknowns: 13 velocities + drum
VJ0 = _VO["ARM"]  # velocity index of q7: joint 7 + k has velocity index VJ0 + k
VROPE = _VO["ROPE"]  # velocity index of the rope's first angular-velocity component (x12)
VHOIST = _VO["HOIST"]  # velocity index of q13
IDRUM = NV  # the winch drum's entry of the solver velocity (after the 13 velocities)
IQARM = _QO["ARM"]  # configuration index of q7 (q8, q9 follow)
IQROPE = _QO["ROPE"]  # configuration index of the rope quaternion's w
IQHOIST = _QO["HOIST"]  # configuration index of q13
#: configuration index of each velocity index's joint, -1 where none is a coordinate of its
#: own (the base's six, the rope's three): qd7..qd9 -> q7..q9, qd13 -> q13
QI_OF_V = (-1, -1, -1, -1, -1, -1, IQARM, IQARM + 1, IQARM + 2, -1, -1, -1, IQHOIST)

# ---- state x: integer offsets (for the compiled code) and slices
STATE_FIELDS = (
    ("Q", NQ),
    ("V", NV),
    ("Z", 2 * NC),
    ("S", NS),
    ("TF", NS),
    ("T", 1),
    ("PAYLOAD", 1),
    ("XSP", NFUN),
    ("PCH", NCH),
    ("QP", 1),
    ("LD", 1),
    ("LDD", 1),
    ("PS", NFUN),
    ("EN", 4),
    ("EVENT_TAIL", 1),
    ("HIST_V", NVE),
    ("HIST_Q", NVE),
    ("HIST_P", NCH),
    ("HIST_DT", 1),
    ("VV", NCH),
)
_XO, _XS, NX = layout(STATE_FIELDS)
IQ = _XO["Q"]
IV = _XO["V"]
IZ = _XO["Z"]
IS = _XO["S"]
ITF = _XO["TF"]
IT = _XO["T"]
IPAY = _XO["PAYLOAD"]
IXSP = _XO["XSP"]
IPCH = _XO["PCH"]
IQP = _XO["QP"]
ILD = _XO["LD"]
ILDD = _XO["LDD"]
IPS = _XO["PS"]
IEN = _XO["EN"]
IEVT = _XO["EVENT_TAIL"]
IHV = _XO["HIST_V"]
IHQ = _XO["HIST_Q"]
IHP = _XO["HIST_P"]
IHDT = _XO["HIST_DT"]
IVV = _XO["VV"]

Q = _XS["Q"]
Q_POS = _QS["POS"]
Q_QUAT = _QS["QUAT"]
Q_ARM = _QS["ARM"]
Q_ROPE = _QS["ROPE"]
Q_HOIST = IQHOIST
V = _XS["V"]
_, _VS, _ = layout(V_FIELDS, start=IV)
V_LIN = _VS["LIN"]
V_ANG = _VS["ANG"]
V_ARM = _VS["ARM"]
V_ROPE = _VS["ROPE"]
V_HOIST = IV + VHOIST
V_JOINTS = slice(V_ARM.start, V_HOIST + 1)  # qd7..qd9, the rope's angular velocity, qd13
Z = _XS["Z"]
S = _XS["S"]
TF = _XS["TF"]
T = IT
PAYLOAD = IPAY
XSP = _XS["XSP"]
PCH = _XS["PCH"]
QP = IQP
LD = ILD
LDD = ILDD
PS = _XS["PS"]
EN = _XS["EN"]
EVENT_TAIL = IEVT
HIST_V = _XS["HIST_V"]
HIST_Q = _XS["HIST_Q"]
HIST_P = _XS["HIST_P"]
HIST_DT = IHDT
VV = _XS["VV"]

# ---- drive command
DRIVE_FIELDS = (("MODE", 1), ("T0", 1), ("QREF", NFUN), ("QDREF", NFUN), ("TAUFF", NFUN))
_DO, _DS, ND = layout(DRIVE_FIELDS)
DRIVE_MODE = _DO["MODE"]
DRIVE_T0 = _DO["T0"]
DRIVE_QREF = _DS["QREF"]
DRIVE_QDREF = _DS["QDREF"]
DRIVE_TAUFF = _DS["TAUFF"]
DRIVE_PASSIVE = 0.0
DRIVE_IDEAL = 1.0
DRIVE_HYDRAULIC = 2.0
DRIVE_VOLTAGE = DRIVE_QREF
IDQREF = _DO["QREF"]  # integer offsets of the drive's vectors, for the compiled code
IDQDREF = _DO["QDREF"]
IDTAUFF = _DO["TAUFF"]
IVOLT = IDQREF  # the valve voltages (hydraulic mode)

# ---- outputs out
OUT_FIELDS = (
    ("FN", NC),
    ("FT", 2 * NC),
    ("ROPE_TENSION", 1),
    ("TAU_DRIVE", NFUN),
    ("GROUND_Y", NS),
    ("STATUS", 1),
    ("H_PS", NFUN),
    ("H_QI", NFUN),
    ("H_QO", NFUN),
    ("H_QE", NFUN),
    ("H_X", NFUN),
    ("H_XD", NFUN),
    ("H_PUMPQ", 1),
    ("H_PSUM", 1),
    ("H_POWER", 1),
)
_OO, _OS, NOUT = layout(OUT_FIELDS)
IFN = _OO["FN"]
IFT = _OO["FT"]
IROPE = _OO["ROPE_TENSION"]
ITAU = _OO["TAU_DRIVE"]
IGY = _OO["GROUND_Y"]
ISTATUS = _OO["STATUS"]
IHPS = _OO["H_PS"]
IHQI = _OO["H_QI"]
IHQO = _OO["H_QO"]
IHQE = _OO["H_QE"]
IHX = _OO["H_X"]
IHXD = _OO["H_XD"]
IHPUMPQ = _OO["H_PUMPQ"]
IHPSUM = _OO["H_PSUM"]
IHPOWER = _OO["H_POWER"]

FN = _OS["FN"]
FT = _OS["FT"]
ROPE_TENSION = IROPE
TAU_DRIVE = _OS["TAU_DRIVE"]
GROUND_Y = _OS["GROUND_Y"]
STATUS = ISTATUS
H_PS = _OS["H_PS"]
H_QI = _OS["H_QI"]
H_QO = _OS["H_QO"]
H_QE = _OS["H_QE"]
H_X = _OS["H_X"]
H_XD = _OS["H_XD"]
H_PUMPQ = IHPUMPQ
H_PSUM = IHPSUM
H_POWER = IHPOWER

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_SINGULAR = 2
STATUS_ENERGY = 3  # a control call created energy no drive put in (integrator.energy_check)

# index of each driven joint in q7..q13 (0-based within V_JOINTS: velocity VJ0 + k)
DRIVEN = (0, 1, 2, 6)
#: configuration index of each driven joint (q7, q8, q9, q13)
Q_DRIVEN = tuple(QI_OF_V[VJ0 + k] for k in DRIVEN)


# ---- the integrator's event counters (Work.counts; they never change the results)
#: names of the counters, in order: physics steps taken; backward-Euler restarts (a step with
#: no usable BDF2 history: after a reset, a load drop, a hydraulic event); substeps of contact
#: events (the event step and its tail, each split into substeps of at most the integrator's
#: EVENT_SUBSTEP_LENGTH; under CraneModel.event_scheme "located" the solves of integrator._located,
#: rejected halvings included); substeps of hydraulic events (the same)
EVENT_COUNTS = ("physics steps", "restarts", "contact-event substeps", "hydraulic-event substeps")
CNT_STEPS = 0
CNT_RESTARTS = 1
CNT_CONTACT_EVENT = 2
CNT_HYD_EVENT = 3
NCOUNT = len(EVENT_COUNTS)
