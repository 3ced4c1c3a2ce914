"""Model parameters: validated at construction, ValueError naming the field."""

import dataclasses
import math

import numpy as np
import pytest

from crane_env.physics import Gravity, Ground, LuGre, Simulator, pack, reference
from crane_env.physics import state as L  # noqa: E402
from crane_env.physics.model import Body, IdealDrive, Support


def test_reference_builds_and_packs_read_only():
    m = reference()
    p = pack(m)
    assert p.body_mass.sum() == pytest.approx(12000 + 4000 + 2400 + 1600 + 790)
    assert p.sup_kc[0, 0] == 20e6 and p.sup_kc[4, 1] == 7.5e4
    with pytest.raises(ValueError):
        p.body_mass[0] = 1.0  # read-only


def test_pack_memo_packs_the_same_numbers_and_reuses_only_the_very_same_objects():
    """``PackMemo``: a model packed through the memo has the buffer a fresh pack gives, bit for
    bit, whether its parts come from the memo (a model made by ``replace`` from one packed
    before) or not; the very same model gets its buffer back, an equal but other object does
    not; the parts it shares are read-only."""
    from crane_env.physics.model import PackMemo, pack_flat

    base = reference()
    memo = PackMemo()
    buf0, _ = pack_flat(base, memo)
    assert np.array_equal(buf0, pack_flat(base)[0])
    assert pack_flat(base, memo)[0] is buf0  # the very same model: its buffer back
    assert pack_flat(reference(), memo)[0] is not buf0  # an equal model, another object: packed
    # the base again, then models that change what scenarios change: fresh numbers every time
    pack_flat(base, memo)
    changed = [
        base.with_friction(0.3, 0.2, which="outriggers"),
        base.with_ground(2, Ground(failure_time=3.0, failure_depth=0.1)),
        base.replace(gravity=Gravity(slope=0.05, downhill=1.0)),
        base.replace(friction=False),
        base.replace(geometry=dataclasses.replace(base.geometry, stop_boom=(4.0e9, 5.0e7))),
        base.replace(hull=dataclasses.replace(base.hull, contact=dataclasses.replace(base.hull.contact, k=4.0e6))),
    ]
    for m in changed:
        got, views = pack_flat(m, memo)
        want = pack_flat(m)[0]
        assert got.tobytes() == want.tobytes() and not np.array_equal(got, buf0)
        assert not got.flags.writeable and not views.dh.flags.writeable
    # what the memo holds for the parts is shared: read-only
    for _, value in memo.parts.values():
        for a in value if isinstance(value, tuple) else (value,):
            assert not a.flags.writeable
    # the memo keeps MODELS buffers: the last two models come back, an older one is packed anew
    a, b = changed[0], changed[1]
    ba, bb = pack_flat(a, memo)[0], pack_flat(b, memo)[0]
    assert pack_flat(a, memo)[0] is ba and pack_flat(b, memo)[0] is bb
    pack_flat(changed[2], memo)
    assert pack_flat(a, memo)[0] is not ba


def test_simulator_set_model_packs_as_a_fresh_simulator_and_copies_carry_no_memo():
    """The simulator's pack memo changes no number: a simulator that went through other models
    holds, for a model, the buffer a new simulator on it holds; a copy packs its own."""
    import copy

    base = reference()
    other = base.with_friction(0.2, 0.1, which="wheels")
    sim = Simulator(base)
    sim.set_model(other)
    sim.set_model(base)
    assert sim.pflat.tobytes() == Simulator(base).pflat.tobytes()
    sim.set_model(other)
    assert sim.pflat.tobytes() == Simulator(other).pflat.tobytes()
    twin = copy.deepcopy(sim)
    assert twin.pflat.tobytes() == sim.pflat.tobytes() and twin._pack_memo is not sim._pack_memo


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: Body("x", 7, -1.0, (0, 0, 0), (1, 1, 1)), "mass"),
        (lambda: Body("x", 7, 10.0, (0, 0, 0), (1, -1, 1)), "inertia"),
        (lambda: Body("x", 7, 10.0, (0, 0, 0), (1, 1, 5)), "triangle"),
        (lambda: Body("x", 7, 10.0, (0, math.nan, 0), (1, 1, 1)), "com"),
        (lambda: LuGre(mu_s=0.5, mu_c=0.7), "mu_c"),
        (lambda: LuGre(sigma_0=math.nan), "sigma_0"),
        (lambda: LuGre(v_s=0.0), "v_s"),
        (lambda: Ground(compliance=-1e-7), "compliance"),
        (lambda: Ground(failure_time=math.nan), "failure_time"),
        (lambda: Ground(bearing_capacity=0.0), "bearing_capacity"),
        (lambda: Gravity(slope=math.radians(45)), "slope"),
        (lambda: Gravity(g=-9.81), "g"),
        (lambda: IdealDrive(kp=(1, 1, -1, 1)), "kp"),
        (lambda: Support("s", "a", "outrigger", (0, 0, 0), k=-5.0, c=1.0, pad_area=1.0), "k"),
        (lambda: Support("s", "a", "skid", (0, 0, 0), k=5.0, c=1.0, pad_area=1.0), "kind"),
        (lambda: reference().replace(dt=0.5), "dt"),
        (lambda: reference().replace(grounds=(Ground(),) * 3), "grounds"),
        # a name that is no field (a typo) is refused by name, not silently a TypeError
        (lambda: reference().replace(gravty=Gravity()), "CraneModel has no field gravty"),
        # a crane stands on its supports by its weight: with g = 0 the settle found no support
        (lambda: Gravity(g=0.0), "g"),
        # a bool is no quantity (True passed as 1.0 s, 1.0 m/N)
        (lambda: Ground(failure_time=True), "failure_time"),
        (lambda: Ground(compliance=True), "compliance"),
        (lambda: LuGre(sigma_0=np.True_), "sigma_0"),
        (lambda: reference().replace(dt=True), "dt"),
        (lambda: dataclasses.replace(reference().hydraulics.telescope, stroke=True), "stroke"),
        # without a hook mass M(q) is singular whenever no payload hangs on it
        (lambda: _with_body(13, mass=0.0), r"hook block's \(frame 13\) mass"),
        # the telescope cylinder must span the telescope's range (q9 = retracted + X, X in [0, stroke])
        (lambda: _with_geometry(telescope_range=(9.5, 25.0)), r"hydraulics\.telescope\.stroke"),
        (lambda: _with_hydraulics(telescope_retracted=12.0), r"telescope_retracted"),
        # on outriggers the wheels hang clear: a wheel below the pads would carry the crane
        (lambda: _with_wheels_at(-1.95), r"supports: the wheels' contact points .*wheel_gap"),
    ],
)
def test_bad_parameters_raise_value_error_naming_the_field(make, field):
    with pytest.raises(ValueError, match=field):
        make()


def _with_body(frame, **kw):
    m = reference()
    bodies = tuple(dataclasses.replace(b, **kw) if b.frame == frame else b for b in m.geometry.bodies)
    return m.replace(geometry=dataclasses.replace(m.geometry, bodies=bodies))


def _with_geometry(**kw):
    m = reference()
    return m.replace(geometry=dataclasses.replace(m.geometry, **kw))


def _with_hydraulics(**kw):
    m = reference()
    return m.replace(hydraulics=dataclasses.replace(m.hydraulics, **kw))


def _with_wheels_at(z):
    m = reference()
    sup = tuple(dataclasses.replace(s, position=(*s.position[:2], z)) if s.kind == "wheel" else s for s in m.supports)
    return m.replace(supports=sup)


def test_the_new_checks_leave_the_models_that_work_alone():
    """The checks above refuse only what cannot be simulated as documented: a longer telescope
    with a cylinder that spans it (to rounding), a hook of any positive mass and wheels 1 mm clear
    stay valid."""
    m = reference()
    longer = m.replace(
        geometry=dataclasses.replace(m.geometry, telescope_range=(9.5, 25.0)),
        hydraulics=dataclasses.replace(
            m.hydraulics, telescope=dataclasses.replace(m.hydraulics.telescope, stroke=15.5)
        ),
    )
    assert longer.geometry.telescope_range == (9.5, 25.0)
    # a stroke that spans the range exactly in decimals (9.7 + 9.6 = 19.299999999999997)
    exact = m.replace(
        geometry=dataclasses.replace(m.geometry, telescope_range=(9.7, 19.3)),
        hydraulics=dataclasses.replace(
            m.hydraulics, telescope_retracted=9.7, telescope=dataclasses.replace(m.hydraulics.telescope, stroke=9.6)
        ),
    )
    assert exact.hydraulics.telescope.stroke == 9.6
    assert _with_body(13, mass=1.0).geometry.hook_mass == 1.0
    pads = m.lowest_contact("outrigger")
    assert _with_wheels_at(pads + 1e-3).wheel_gap == pytest.approx(1e-3)
    assert Gravity(g=1.62).g == 1.62  # the moon: any positive g


def test_with_friction_and_ground_replace_validated_copies():
    m = reference()
    low = m.with_friction(0.08, 0.03, which="wheels")
    assert low.supports[4].friction.mu_c == 0.03 and low.supports[0].friction.mu_c == 0.7
    assert m.supports[4].friction.mu_c == 0.7  # original untouched (frozen)
    with pytest.raises(ValueError, match="mu_c"):
        m.with_friction(0.05, 0.1)
    f = m.with_ground(0, Ground.failing(3.0))
    assert f.grounds[0].failure_time == 3.0 and math.isinf(m.grounds[0].failure_time)
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.dt = 0.1


@pytest.mark.parametrize(
    "kw, field",
    [
        (dict(payload=-5.0), "payload"),
        (dict(payload=math.nan), "payload"),
        (dict(telescope=25.0), "telescope"),
        (dict(elevation=math.radians(85)), "elevation"),
        (dict(rope=0.1), "rope"),
        (dict(mode="tracks"), "mode"),
    ],
)
def test_reset_rejects_bad_pose(kw, field):
    sim = Simulator()
    with pytest.raises(ValueError, match=field):
        sim.reset(**kw)


def test_flags_must_be_bools():
    """``settle`` and ``compliant`` are flags: a string such as "no" would read as True."""
    sim = Simulator()
    with pytest.raises(ValueError, match="settle must be True or False"):
        sim.reset(settle="no")
    with pytest.raises(ValueError, match="compliant must be True or False"):
        sim.static_payload_limit(0.0, 0.7, 12.0, compliant="no")
    sim.reset(settle=np.False_)  # numpy's bools are bools
    assert not sim.settled


def test_advance_rejects_bad_duration_and_commands():
    sim = Simulator()
    with pytest.raises(ValueError, match="duration"):
        sim.advance(math.nan)
    with pytest.raises(ValueError, match="rates"):
        sim.command_ideal(rates=(0.0, math.inf, 0.0, 0.0))
    with pytest.raises(ValueError, match="grounds"):
        sim.set_ground([Ground()] * 7)
    assert np.all(np.isfinite(sim.get_state()[: L.ITF]))


def test_wheel_gap_follows_the_support_positions():
    """The wheels' clearance on outriggers is the support geometry's (0.03 m on the reference
    crane, ``model.WHEEL_CLEARANCE``; 0.05 m before the sheet's second revision), not a separate
    parameter that could disagree with it: a settled crane on outriggers has its front wheels
    that far up (less the pads' deflection), and lowering the wheels in the model lowers them in
    the simulation."""
    from crane_env.physics import model as model_module

    m = reference()
    assert m.wheel_gap == pytest.approx(0.03, abs=1e-12)
    assert m.wheel_gap == pytest.approx(model_module.WHEEL_CLEARANCE, abs=1e-12)
    with pytest.raises(ValueError, match="CraneModel has no field wheel_gap"):
        m.replace(wheel_gap=0.1)  # a property of the supports, not a field

    def front_wheel_gap(model):
        sim = Simulator(model)
        sim.reset(swing=math.pi, elevation=math.radians(60), telescope=10.0, rope=3.0, payload=0.0)
        assert sim.settled and np.all(sim.support_forces[4:] == 0.0)
        return -sim.work.gap[4:6, 0]  # clearance of wheels e, f (m)

    gap = front_wheel_gap(m)
    assert np.all((gap > 0.02) & (gap < 0.03)), gap
    lower = [
        dataclasses.replace(s, position=(s.position[0], s.position[1], s.position[2] - 0.01))
        if s.kind == "wheel"
        else s
        for s in m.supports
    ]
    m2 = m.replace(supports=tuple(lower))
    assert m2.wheel_gap == pytest.approx(0.02, abs=1e-12)
    np.testing.assert_allclose(front_wheel_gap(m2), gap - 0.01, atol=2e-4)


def test_paper_base_coordinates_use_the_models_link_6_row():
    """q1..q3 are the paper's virtual base chain's position, which ends with link 6's row
    (``CraneGeometry.base_row``, d = 0.66 m): lengthening that row by 0.1 m moves (q1, q2, q3)
    by 0.1 m and leaves the angles q4..q13."""
    m = reference()
    g = m.geometry
    m2 = m.replace(geometry=dataclasses.replace(g, base_row=dataclasses.replace(g.base_row, d=g.base_row.d + 0.1)))
    qs = []
    for model in (m, m2):
        sim = Simulator(model)
        sim.reset(swing=1.0, elevation=math.radians(50), telescope=12.0, rope=3.0, payload=1000.0)
        qs.append(sim.q)
    dq = qs[1] - qs[0]
    assert np.linalg.norm(dq[:3]) == pytest.approx(0.1, abs=1e-9)
    np.testing.assert_allclose(dq[3:], 0.0, atol=1e-12)
