"""Layout of the flat float64 arrays (Pinocchio's *Data* for this simulator).

Named slices only: code outside the physics core never indexes the arrays with bare numbers.

State ``x`` (float64, length ``NX``)
-------------------------------------
========  ==========  ===================================================================
slice     size        meaning (SI units)
========  ==========  ===================================================================
Q         14          configuration: [0:3] world position of point A (origin of frame 6), m;
                      [3:7] unit quaternion (w, x, y, z) of R_0^6 (frame 6 -> world);
                      [7:14] q7..q13 (rad, rad, m, rad, rad, rad, m) as in Table 1
V         13          velocity, the paper's 13 generalized velocities in its order:
                      [0:3] velocity of A in frame-6 coordinates, m/s; [3:6] angular
                      velocity of frame 6 in frame-6 coordinates, rad/s; [6:13] qd7..qd13
Z         18          LuGre bristle deflections z (eq. 7), contact-major (contact, axis x/y), m;
                      contacts 0..7 are the supports, 8 is the load on the ground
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
========  ==========  ===================================================================

The solver's velocity has 14 entries: V (13) and the drum rate LDD.

Drive command ``drive`` (float64, length ``ND``)
-----------------------------------------------
DRIVE_MODE (0 = passive: no joint forces; 1 = ideal PD servo; 2 = hydraulic), DRIVE_T0 (s),
DRIVE_QREF (4: q7, q8, q9, q13 references at T0; in hydraulic mode the four valve voltages,
V), DRIVE_QDREF (4, their rates), DRIVE_TAUFF (4, feed-forward generalized forces, N m or N).

Outputs ``out`` (float64, length ``NOUT``), evaluated at the state the step started from
---------------------------------------------------------------------------------------
FN (9) normal force of each contact, N; FT (9, 2) friction force on the crane in world x, y, N;
ROPE_TENSION, N; TAU_DRIVE (4) drive forces on q7, q8, q9 and the rope/drum; GROUND_Y (8)
ground surface displacement y_i under each support, m; STATUS (0 ok, 1 non-finite state, 2
singular matrix); hydraulics per function (4 each): H_PS supply pressure P_s (Pa), H_QI flow
into the fed chamber, H_QO flow out of the drained one, H_QE bypass flow (m^3/s), H_X actuator
displacement (m or motor rad), H_XD its rate; H_PUMPQ pump flow (m^3/s), H_PSUM summing
pressure (Pa), H_POWER hydraulic power drawn (W).
"""

NQ = 14
NV = 13
NB = 8  # bodies: 0 = base (frame 6), 1..7 = frames 7..13
NC = 9  # contacts: 8 supports + load
NS = 8  # supports

Q = slice(0, 14)
Q_POS = slice(0, 3)
Q_QUAT = slice(3, 7)
Q_JOINTS = slice(7, 14)
V = slice(14, 27)
V_LIN = slice(14, 17)
V_ANG = slice(17, 20)
V_JOINTS = slice(20, 27)
Z = slice(27, 45)
S = slice(45, 53)
TF = slice(53, 61)
T = 61
PAYLOAD = 62
XSP = slice(63, 67)
PCH = slice(67, 75)
QP = 75
LD = 76
LDD = 77
PS = slice(78, 82)
EN = slice(82, 86)
NX = 86
NVE = 14  # solver unknowns: 13 velocities + drum

# offsets for the compiled code (numba wants integers)
IQ, IV, IZ, IS, ITF = 0, 14, 27, 45, 53
IXSP, IPCH, IPS, IEN = 63, 67, 78, 82

DRIVE_MODE = 0
DRIVE_T0 = 1
DRIVE_QREF = slice(2, 6)
DRIVE_QDREF = slice(6, 10)
DRIVE_TAUFF = slice(10, 14)
ND = 14
DRIVE_PASSIVE = 0.0
DRIVE_IDEAL = 1.0
DRIVE_HYDRAULIC = 2.0
DRIVE_VOLTAGE = DRIVE_QREF

FN = slice(0, 9)
FT = slice(9, 27)
ROPE_TENSION = 27
TAU_DRIVE = slice(28, 32)
GROUND_Y = slice(32, 40)
STATUS = 40
H_PS = slice(41, 45)
H_QI = slice(45, 49)
H_QO = slice(49, 53)
H_QE = slice(53, 57)
H_X = slice(57, 61)
H_XD = slice(61, 65)
H_PUMPQ = 65
H_PSUM = 66
H_POWER = 67
NOUT = 68
IFN, IFT, ITAU, IGY = 0, 9, 28, 32
IHPS, IHQI, IHQO, IHQE, IHX, IHXD = 41, 45, 49, 53, 57, 61

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_SINGULAR = 2

# index of each driven joint in q7..q13 (0-based within Q_JOINTS / V_JOINTS)
DRIVEN = (0, 1, 2, 6)
