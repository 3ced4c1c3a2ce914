"""The flat arrays' offsets, derived by ``state.layout``, keep the values the compiled code was
written against (the constants are globals of the kernels: a shifted offset would read another
field without any error)."""

import numpy as np
import pytest

from crane_env.physics import hydraulic_model as HM
from crane_env.physics import state as L
from crane_env.physics.buffers import PARAM_SHAPES, WORK_SHAPES, flat_params, flat_work
from crane_env.physics.model import pack, reference

STATE = dict(
    IQ=0, IV=15, IZ=28, IS=90, ITF=98, IT=106, IPAY=107, IXSP=108, IPCH=112, IQP=120, ILD=121, ILDD=122, IPS=123,
    IEN=127, IEVT=131, IHV=132, IHQ=146, IHP=160, IHDT=168, IVV=169, NX=177, NQ=15, NV=13, NVE=14,
    IQARM=7, IQROPE=10, IQHOIST=14, VJ0=6, VROPE=9, VHOIST=12,
)  # fmt: skip
STATE_SLICES = dict(
    Q=(0, 15), Q_POS=(0, 3), Q_QUAT=(3, 7), Q_ARM=(7, 10), Q_ROPE=(10, 14), V=(15, 28), V_LIN=(15, 18),
    V_ANG=(18, 21), V_ARM=(21, 24), V_ROPE=(24, 27), V_JOINTS=(21, 28), Z=(28, 90), S=(90, 98), TF=(98, 106),
    XSP=(108, 112), PCH=(112, 120), PS=(123, 127), EN=(127, 131), HIST_V=(132, 146), HIST_Q=(146, 160),
    HIST_P=(160, 168), VV=(169, 177),
)  # fmt: skip
STATE_INDICES = dict(
    T=106, PAYLOAD=107, QP=120, LD=121, LDD=122, EVENT_TAIL=131, HIST_DT=168, Q_HOIST=14, V_HOIST=27,
    STATUS_OK=0, STATUS_NONFINITE=1, STATUS_SINGULAR=2, STATUS_ENERGY=3,
)  # fmt: skip
# the contacts: 8 supports, the load, the boom tip, the hull (carrier 8, superstructure 8, boom 3, telescope 2)
CONTACTS = dict(
    NC=31, NS=8, IC_LOAD=8, IC_TIP=9, IC_CARRIER=10, IC_CABIN=18, IC_BOOM=26, IC_TELESCOPE=29, IC_HULL=10, NHULL=21,
    NHG=4,
)  # fmt: skip
DRIVE = dict(DRIVE_MODE=0, DRIVE_T0=1, ND=14)
DRIVE_SLICES = dict(DRIVE_QREF=(2, 6), DRIVE_QDREF=(6, 10), DRIVE_TAUFF=(10, 14), DRIVE_VOLTAGE=(2, 6))
OUT = dict(
    IFN=0, IFT=31, IROPE=93, ITAU=94, IGY=98, ISTATUS=106, IHPS=107, IHQI=111, IHQO=115, IHQE=119, IHX=123,
    IHXD=127, IHPUMPQ=131, IHPSUM=132, IHPOWER=133, NOUT=134, ROPE_TENSION=93, STATUS=106, H_PUMPQ=131, H_PSUM=132,
    H_POWER=133,
)  # fmt: skip
OUT_SLICES = dict(
    FN=(0, 31), FT=(31, 93), TAU_DRIVE=(94, 98), GROUND_Y=(98, 106), H_PS=(107, 111), H_QI=(111, 115),
    H_QO=(115, 119), H_QE=(119, 123), H_X=(123, 127), H_XD=(127, 131),
)  # fmt: skip
HYD = dict(
    H_QMAX=0, H_TAUP=1, H_PREL=2, H_PPORT=3, H_KREL=4, H_PE=5, H_BETA=6, H_K=7, H_DRUM_M=8, H_DRUM_R=9, H_ROPE_K=10,
    H_ROPE_C=11, H_TEL0=12, H_BOOM=13, H_PUMP=18, H_VALVE=28, H_ACT=52, H_PV=76, H_KIND=77, H_VIDX=81,
    H_LEAK=85, H_WSUB=93, H_THETA=94, NH=95,
    HB_EYE_X=0, HB_EYE_Y=1, HB_ALONG=2, HB_BELOW=3, HB_XMIN=4, HB_N=5,
    HV_AMAX=0, HV_ABYPASS=1, HV_OVERLAP=2, HV_CLOSED=3, HV_TAU=4, HV_MAKEUP=5, HV_N=6,
    HA_A1=0, HA_A2=1, HA_STROKE=2, HA_GEAR=3, HA_HOSE=4, HA_INERTIA=5, HA_N=6,
)  # fmt: skip


@pytest.mark.parametrize(
    "module, expected", [(L, STATE), (L, STATE_INDICES), (L, CONTACTS), (L, DRIVE), (L, OUT), (HM, HYD)]
)
def test_integer_offsets_keep_their_values(module, expected):
    for name, value in expected.items():
        got = getattr(module, name)
        assert type(got) is int and got == value, (name, got, value)


@pytest.mark.parametrize("expected", [STATE_SLICES, DRIVE_SLICES, OUT_SLICES])
def test_slices_keep_their_values(expected):
    for name, (a, b) in expected.items():
        assert getattr(L, name) == slice(a, b), name


def test_layout_is_consecutive_and_rejects_duplicates():
    off, sl, end = L.layout((("a", 2), ("b", 1), ("c", 3)), start=5)
    assert off == {"a": 5, "b": 7, "c": 8} and end == 11
    assert sl["c"] == slice(8, 11)
    with pytest.raises(ValueError, match="twice"):
        L.layout((("a", 1), ("a", 1)))
    # the state, drive, outputs and hydraulic vector are the sums of their fields
    assert L.NX == sum(n for _, n in L.STATE_FIELDS)
    assert L.ND == sum(n for _, n in L.DRIVE_FIELDS)
    assert L.NOUT == sum(n for _, n in L.OUT_FIELDS)
    assert HM.NH == sum(n for _, n in HM.HYD_FIELDS)


def test_flat_buffers_hold_every_array_once():
    buf, p = flat_params(pack(reference()))
    assert buf.size == sum(int(np.prod(s)) for _, s in PARAM_SHAPES)
    assert np.array_equal(p.hyd, HM.pack_hydraulics(reference().hydraulics))
    wbuf, w = flat_work()
    assert wbuf.size == sum(int(np.prod(s)) for _, s in WORK_SHAPES)
    assert np.all(w.mask == -1.0)


def test_configuration_index_of_each_joint():
    assert L.Q_DRIVEN == (7, 8, 9, 14)  # q7, q8, q9, q13
    assert L.QI_OF_V[L.VJ0 : L.VJ0 + 3] == (7, 8, 9) and L.QI_OF_V[L.VHOIST] == L.IQHOIST
    assert all(L.QI_OF_V[i] == -1 for i in range(L.VROPE, L.VROPE + 3))  # the rope: a quaternion


def test_actuator_kind_and_velocity_index_are_packed():
    from crane_env.physics.state import IDRUM, VJ0

    hyd = HM.pack_hydraulics(reference().hydraulics)
    kinds = [hyd[HM.H_KIND + j] for j in range(4)]
    assert kinds == [HM.ACT_MOTOR, HM.ACT_CYLINDER, HM.ACT_CYLINDER, HM.ACT_MOTOR]
    assert [hyd[HM.H_VIDX + j] for j in range(4)] == [6.0, 7.0, 8.0, 13.0]
    assert HM.FUNCTION_VELOCITY == (VJ0, VJ0 + 1, VJ0 + 2, IDRUM) == (6, 7, 8, 13)
