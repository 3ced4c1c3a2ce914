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
    IQ=0, IV=14, IZ=27, IS=89, ITF=97, IT=105, IPAY=106, IXSP=107, IPCH=111, IQP=119, ILD=120, ILDD=121, IPS=122,
    IEN=126, IEVT=130, IHV=131, IHQ=145, IHP=159, IHDT=167, IVV=168, NX=176, NQ=14, NV=13, NVE=14,
)  # fmt: skip
STATE_SLICES = dict(
    Q=(0, 14), Q_POS=(0, 3), Q_QUAT=(3, 7), Q_JOINTS=(7, 14), V=(14, 27), V_LIN=(14, 17), V_ANG=(17, 20),
    V_JOINTS=(20, 27), Z=(27, 89), S=(89, 97), TF=(97, 105), XSP=(107, 111), PCH=(111, 119), PS=(122, 126),
    EN=(126, 130), HIST_V=(131, 145), HIST_Q=(145, 159), HIST_P=(159, 167), VV=(168, 176),
)  # fmt: skip
STATE_INDICES = dict(T=105, PAYLOAD=106, QP=119, LD=120, LDD=121, EVENT_TAIL=130, HIST_DT=167)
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
    H_ROPE_C=11, H_TEL0=12, H_BOOM=13, H_PUMP=18, H_VALVE=28, H_ACT=52, H_PV=76, H_KIND=77, H_VIDX=81, NH=85,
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


def test_actuator_kind_and_velocity_index_are_packed():
    from crane_env.physics.state import IDRUM, VJ0

    hyd = HM.pack_hydraulics(reference().hydraulics)
    kinds = [hyd[HM.H_KIND + j] for j in range(4)]
    assert kinds == [HM.ACT_MOTOR, HM.ACT_CYLINDER, HM.ACT_CYLINDER, HM.ACT_MOTOR]
    assert [hyd[HM.H_VIDX + j] for j in range(4)] == [6.0, 7.0, 8.0, 13.0]
    assert HM.FUNCTION_VELOCITY == (VJ0, VJ0 + 1, VJ0 + 2, IDRUM) == (6, 7, 8, 13)
