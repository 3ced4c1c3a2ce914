"""Statics near the tipping limit: settle reports a start settled only where it is a stable
equilibrium, and the compliant static tipping payload (the end of the branch of stable
equilibria on the Kelvin-Voigt supports) against the rigid hand balance of a load-moment chart."""

import math

import numpy as np
import pytest

from crane_env.physics import Simulator, reference
from crane_env.physics import state as L
from crane_env.physics import statics as S
from crane_env.physics.model import Gravity

DEG = math.pi / 180
#: issue 13, item 3: on wheels, boom over the rear (swing 0), 40 deg, 14 m (2,380-2,390 kg), and
#: 30 deg swing, 60 deg, 14 m (about 1,400 kg stands at 1.56 deg of tilt on the 2.8 m track;
#: 2.07 deg on the first revision's 2.5 m)
REAR = dict(swing=0.0, elevation=40 * DEG, telescope=14.0, rope=5.0, mode="wheels")
QUARTER = dict(swing=30 * DEG, elevation=60 * DEG, telescope=14.0, rope=5.0, mode="wheels")


def _pose(case):
    return tuple(case[k] for k in ("swing", "elevation", "telescope", "rope"))


def _limit(sim, case, compliant=True):
    return sim.static_payload_limit(*_pose(case), mode=case["mode"], compliant=compliant)


def _kick_and_run(sim, duration=4.0, kick=3e-4):
    """Tilt (deg) every 0.5 s after a small kick of the base's rotation (rad/s), the ideal drive
    holding the joints."""
    sim.x[L.V.start + 3 : L.V.start + 6] += kick
    tilts = []
    for _ in range(int(round(duration / 0.5))):
        assert sim.advance(0.5) == 0
        tilts.append(math.degrees(sim.tilt))
    return np.array(tilts)


def _unstable_rear_balance(payload):
    """The balance of REAR on its two rear wheels alone (front wheels lifted), the state the old
    settle reported settled: plain Newton (no stability sought) on the closed form without the
    front wheels, then the front wheels engaged again (they hang clear)."""
    sim = Simulator()
    sim.reset(**REAR, payload=payload, settle=False)
    R_nom, p_nom, apply = S._base_pose(sim)
    apply(np.zeros(3))
    sim.cfg[4:6] = 0.0
    weight_z = -(sim.model.total_mass_empty + payload) * sim.params.gravity[2]
    bs = S.BaseStatics(sim, R_nom, p_nom, S._friction_shares(sim, weight_z))
    u = np.array([-0.05, 0.0, 0.0])
    for _ in range(30):
        Q, _, K, n = bs.evaluate(u, payload)
        u = u + np.linalg.solve(K, Q)
    assert n == 2
    sim.cfg[4:6] = 1.0
    apply(u)
    return sim, apply, u


# --------------------------------------------------------------------------- the closed form
@pytest.mark.parametrize("mode", ["outriggers", "wheels"])
def test_closed_form_base_balance_is_the_full_models(mode):
    """BaseStatics adds up the same forces as the full model's base balance at rest: Q to
    round-off, K against central differences of the full model, Q = -dV/du."""
    sim = Simulator(reference().replace(gravity=Gravity(slope=1.5 * DEG, downhill=0.7)))
    payload = 1700.0
    sim.reset(**{**QUARTER, "mode": mode}, payload=payload, settle=False)
    R_nom, p_nom, apply = S._base_pose(sim)
    apply(np.zeros(3))
    S.world_residual(sim)
    shares = np.tile([0.02, -0.01], (8, 1))
    sim.x[L.Z] = 0.0
    bs = S.BaseStatics(sim, R_nom, p_nom, shares)
    # the full model with the same friction: bristles that give these shares at rest
    lg = sim.params.lugre
    z = sim.x[L.Z].reshape(L.NC, 2)
    z[:8] = -shares / lg[:8, :, 2]
    for u in ([-0.05, 0.01, -0.02], [-0.02, 0.003, 0.004], [-0.06, -0.03, 0.02]):
        u = np.array(u)
        apply(u)
        full = S.generalized_residual(sim, u)
        Q, _, K, _ = bs.evaluate(u, payload)
        np.testing.assert_allclose(Q, full, rtol=0, atol=1e-9 * np.abs(full).max())
        Kfull = S.base_stiffness(sim, apply, u)
        np.testing.assert_allclose(K, Kfull, rtol=0, atol=1e-6 * np.abs(K).max())
    bs0 = S.BaseStatics(sim, R_nom, p_nom, np.zeros((8, 2)))
    u = np.array([-0.04, 0.01, -0.01])
    h = 1e-6
    for j in range(3):
        du = np.zeros(3)
        du[j] = h
        dV = (bs0.evaluate(u + du, payload)[1] - bs0.evaluate(u - du, payload)[1]) / (2 * h)
        q = bs0.evaluate(u, payload)[0][j]
        assert dV == pytest.approx(-q, rel=1e-6, abs=1e-3), j


# --------------------------------------------------------------------------- settle
def test_rear_balance_on_two_wheels_is_unstable_and_the_stable_one_is_found():
    """REAR at 2,385 kg: the balance on the two rear wheels alone (what the old settle found and
    called settled) is an equilibrium of the full model with an indefinite stiffness, and it does
    not stay put; settle now finds the stable one, all four wheels loaded (the front ones
    lightly), and that one stands a kick."""
    payload = 2385.0
    sim, apply, u = _unstable_rear_balance(payload)
    weight = (sim.model.total_mass_empty + payload) * 9.81
    assert np.all(np.abs(S.generalized_residual(sim, u)) < 1e-9 * weight)
    assert np.all(sim.out[L.FN][4:6] == 0.0) and np.all(sim.out[L.FN][6:8] > 0.0)
    assert not S.stiffness_is_positive(S.base_stiffness(sim, apply, u))
    S.hold_pose(sim)
    sim._refresh()
    t0 = math.degrees(sim.tilt)
    tilts = _kick_and_run(sim)
    assert np.max(np.abs(tilts - t0)) > 0.05, tilts  # it leaves the balance

    sim = Simulator()
    sim.reset(**REAR, payload=payload)
    assert sim.settled
    F = sim.support_forces
    assert np.all(F[4:] > 0.0), F
    assert math.degrees(sim.tilt) < t0
    R_nom, p_nom, apply = S._base_pose(sim)  # u = 0 is the settled pose
    assert S.stiffness_is_positive(S.base_stiffness(sim, apply, np.zeros(3)))
    t1 = math.degrees(sim.tilt)
    tilts = _kick_and_run(sim)
    assert np.max(np.abs(tilts - t1)) < 0.01, tilts


@pytest.mark.parametrize("payload", [1400.0, 1419.0])
def test_three_wheel_equilibrium_near_the_old_limit_settles(payload):
    """QUARTER at about 1,400 kg stands on three wheels at 1.56 deg of tilt (re-measured for the
    half-track 1.4 m, ``model.WHEEL_HALF_TRACK``: 1.556 and 1.566 deg; 2.07 deg with 1.25 m);
    the old settle did not converge there. It is stable and stands a kick."""
    sim = Simulator()
    sim.reset(**QUARTER, payload=payload)
    assert sim.settled
    assert math.degrees(sim.tilt) == pytest.approx(1.56, abs=0.015)
    F = sim.support_forces
    assert F[4] == 0.0 and np.all(F[5:] > 0.0), F
    t0 = math.degrees(sim.tilt)
    tilts = _kick_and_run(sim)
    assert np.max(np.abs(tilts - t0)) < 0.01, tilts


# --------------------------------------------------------------------------- the compliant limit
def test_compliant_limit_on_wheels():
    """QUARTER: the rigid balance says 4,952 kg; the compliant limit is where the rear-left wheel
    unloads at 2.6 deg of tilt, 3,207 kg (not the issue's 1,419 kg: that was where the old
    settle stopped converging; 1,419 kg stands, see above). Re-measured for the half-track
    1.4 m (``model.WHEEL_HALF_TRACK``; with 1.25 m: 3,667 and 2,178 kg); REAR, over the rear
    axle, does not depend on the track (2,397 kg both)."""
    sim = Simulator()
    rigid = _limit(sim, QUARTER, compliant=False)
    assert rigid == pytest.approx(4951.8, abs=0.5)
    lim = _limit(sim, QUARTER)
    assert lim == pytest.approx(3207.1, rel=2e-3)
    assert _limit(sim, REAR) == pytest.approx(2396.9, rel=2e-3)


@pytest.mark.parametrize("case", [REAR, QUARTER], ids=["rear", "quarter"])
def test_just_below_the_limit_stands_just_above_it_tips(case):
    """Settled and standing a small kick at 0.995 of the compliant limit; unsettled at 1.005 and
    tipping: the tilt grows by over 0.3 deg in 4 s with no kick at all."""
    sim = Simulator()
    lim = _limit(sim, case)
    sim.reset(**case, payload=0.995 * lim)
    assert sim.settled
    t0 = math.degrees(sim.tilt)
    tilts = _kick_and_run(sim)
    assert np.max(np.abs(tilts - t0)) < 0.02, tilts
    sim.reset(**case, payload=1.005 * lim)
    assert not sim.settled
    t0 = math.degrees(sim.tilt)
    tilts = _kick_and_run(sim, kick=0.0)
    assert tilts[-1] - t0 > 0.3, tilts
    assert np.all(np.diff(tilts) > 0.0), tilts


POSES = [(sw, el, tel) for sw in (0, 30, 90, 180) for el, tel in ((20, 10.0), (40, 14.0), (60, 14.0))]


@pytest.mark.parametrize("mode", ["outriggers", "wheels"])
def test_limit_brackets_settle(mode):
    """Over a small grid of poses the compliant limit lies at or under the rigid one (on the
    outriggers within 1.2 % of it), and settle finds a start settled at 0.999 of it and none at
    1.001. (A call's cost is measured by ``benchmarks/bench_sim.py``, not asserted here.)"""
    sim = Simulator()
    max_payload = sim.model.geometry.max_payload
    for sw, el, tel in POSES:
        pose = (sw * DEG, el * DEG, tel, 5.0)
        lim = sim.static_payload_limit(*pose, mode=mode)
        rigid = sim.static_payload_limit(*pose, mode=mode, compliant=False)
        assert lim <= rigid, (pose, lim, rigid)
        if mode == "outriggers":
            assert lim >= 0.988 * rigid, (pose, lim, rigid)
        if lim == 0.0:
            sim.reset(*pose, payload=0.0, mode=mode)
            assert not sim.settled, pose
            continue
        for f, settled in ((0.999, True), (1.001, False)):
            if f * lim <= max_payload:
                sim.reset(*pose, payload=f * lim, mode=mode)
                assert sim.settled == settled, (pose, f, lim)


def test_limit_on_a_slope_brackets_settle():
    sim = Simulator(reference().replace(gravity=Gravity(slope=1.5 * DEG, downhill=2.0)))
    lim = _limit(sim, QUARTER)
    assert lim != pytest.approx(_limit(Simulator(), QUARTER), rel=0.02), "the slope moves the limit"
    for f, settled in ((0.999, True), (1.001, False)):
        sim.reset(**QUARTER, payload=f * lim)
        assert sim.settled == settled, f


def test_limit_leaves_the_state_alone(sim):
    sim.reset(swing=0.4, elevation=0.8, telescope=12.0, rope=4.0, payload=1500.0)
    sim.advance(0.3)
    before = sim.get_state()
    for compliant in (True, False):
        for mode in ("outriggers", "wheels"):
            sim.static_payload_limit(1.0, 0.7, 13.0, 5.0, mode=mode, compliant=compliant)
            np.testing.assert_array_equal(sim.get_state(), before)
    sim.advance(0.1)
    ref = Simulator()
    ref.set_state(before)
    ref.advance(0.1)
    np.testing.assert_array_equal(sim.get_state(), ref.get_state())


def test_a_machine_that_cannot_stand_unloaded_is_not_settled_nor_left_tipped():
    """On wheels with the boom over the side the unloaded machine's centre of mass lies outside
    the wheels: both limits are 0, reset is unsettled and starts upright (not at the far tilt
    where a solve that runs away would find the crane lying on its hook)."""
    sim = Simulator()
    pose = dict(swing=90 * DEG, elevation=40 * DEG, telescope=14.0, rope=5.0, mode="wheels")
    assert _limit(sim, pose) == 0.0 and _limit(sim, pose, compliant=False) == 0.0
    sim.reset(**pose, payload=0.0)
    assert not sim.settled
    assert sim.tilt < 1e-9


def test_a_rope_longer_than_the_tip_is_high_rests_the_load_on_the_ground():
    """A rope longer than the boom tip is high would press the hook into the ground: the start
    stands the hook and load on the ground instead (``statics.rest_load``), the rope slack, so
    the balance is a settled start that leans on no rope that pushes, and it stays still."""
    sim = Simulator()
    sim.reset(swing=math.pi, elevation=15 * DEG, telescope=10.0, rope=8.0, payload=1000.0, settle=False)
    assert sim.hook_position[2] < 0.0
    sim.reset(swing=math.pi, elevation=15 * DEG, telescope=10.0, rope=8.0, payload=1000.0)
    weight = (sim.params.body_mass[L.IB_HOOK] + 1000.0) * abs(sim.params.gravity[2])
    assert sim.settled
    assert sim.load_ground_force == pytest.approx(weight, rel=1e-9)
    assert sim.out[L.ROPE_TENSION] == 0.0
    hook = sim.hook_position.copy()
    sim.advance(1.0)
    assert np.linalg.norm(sim.hook_position - hook) < 1e-6 and sim.tilt < 1e-3
