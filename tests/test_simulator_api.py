"""The physics-level API used directly (no Gymnasium), adversarially: what an engineer scripting
the simulator can pass, and what it must refuse or keep consistent. Each test is a defect an
adversarial review of ``crane_env.physics`` found (2026-12-24), fixed."""

from __future__ import annotations

import copy
import dataclasses
import math
import pickle

import numpy as np
import pytest

from crane_env.physics import Gravity, Ground, Simulator, reference
from crane_env.physics import state as L
from crane_env.physics.hydraulic_model import Actuator, BoomCylinderGeometry, Hydraulics
from crane_env.physics.load_chart import LoadChart
from crane_env.physics.model import Body

POSE = dict(elevation=0.7, telescope=12.0, rope=5.0, payload=2000.0)


def test_the_model_holds_tuples_so_it_cannot_change_under_a_simulator_and_hashes():
    """A list given for a sequence field is stored as a tuple: changing the caller's list
    afterwards changes nothing (it used to run half the old model, half the new), and the frozen
    model hashes."""
    grounds = [Ground()] * 8
    m = reference().replace(grounds=grounds)
    grounds[0] = Ground.failing(at=0.5, depth=1.5)
    assert type(m.grounds) is tuple and m.grounds[0] == Ground()
    assert isinstance(hash(m), int) and hash(m) == hash(reference().replace(grounds=tuple(grounds[1:2] * 8)))
    g = reference().geometry
    geo = dataclasses.replace(g, rows=list(g.rows), bodies=list(g.bodies), telescope_range=[9.5, 19])
    assert type(geo.rows) is tuple and type(geo.bodies) is tuple and geo.telescope_range == (9.5, 19.0)
    assert type(Hydraulics(valves=list(Hydraulics().valves)).valves) is tuple
    with pytest.raises(TypeError):
        m.grounds[0] = Ground()


@pytest.mark.parametrize(
    "build, says",
    [
        (lambda g: dataclasses.replace(g, rope_range=(-1.0, 30.0)), "rope_range must lie above 0 m"),
        (lambda g: dataclasses.replace(g, rope_range=(0.0, 30.0)), "rope_range must lie above 0 m"),
        (lambda g: dataclasses.replace(g, telescope_range=(0.0, 19.0)), "telescope_range must lie above 0 m"),
        (lambda g: dataclasses.replace(g, elevation_range_deg=(0.0, 95.0)), r"must lie in \[0, 90\)"),
        (lambda g: dataclasses.replace(g, elevation_range_deg=(-90.0, 78.0)), r"elevation_range_deg must lie in"),
        (lambda g: dataclasses.replace(g, max_payload="6000"), "max_payload must be a finite number"),
        (lambda g: dataclasses.replace(g, rows=(*g.rows[:6], "x")), r"rows\[6\] must be a DHRow"),
    ],
)
def test_impossible_geometries_are_refused_naming_the_field(build, says):
    with pytest.raises(ValueError, match=says):
        build(reference().geometry)


def test_impossible_drives_bodies_and_types_are_refused_naming_the_field():
    g = reference().geometry
    with pytest.raises(ValueError, match="boom.stroke .* too short for the geometry's elevation range up to 88"):
        reference().replace(geometry=dataclasses.replace(g, elevation_range_deg=(0.0, 88.0)))  # stroke 1.6 m
    # the stroke is checked against the geometry's range, not a fixed 78 deg: a 0-60 deg crane
    # with a stroke that reaches 60 deg builds and runs
    h = reference().hydraulics
    need60 = h.boom_geometry.length(math.radians(60.0)) - h.boom_geometry.length(0.0) + 0.05
    short = dataclasses.replace(h, boom=Actuator.cylinder(0.22, 0.16, need60 + 0.01))
    low = reference().replace(geometry=dataclasses.replace(g, elevation_range_deg=(0.0, 60.0)), hydraulics=short)
    Simulator(low).reset(elevation=math.radians(60.0), telescope=12.0, payload=500.0, drive="hydraulic")
    for bad, says in (
        (lambda: BoomCylinderGeometry(along=math.nan), "BoomCylinderGeometry.along"),
        (lambda: BoomCylinderGeometry(cabin_eye=(0.7, math.inf)), "cabin_eye"),
        (lambda: Hydraulics(p_port_relief=1.0e6), "p_port_relief must be >= p_relief"),
        (lambda: Actuator("motor", 1.6e-5, 1.6e-5, stroke=math.nan), "stroke of a motor"),
        (lambda: Actuator("cylinder", 1e-3, 2e-3, stroke=1.0), "A2 .rod side. must not exceed A1"),
        (lambda: Hydraulics(valves=5), "valves must be 4 Valve"),
        (lambda: Hydraulics(valves=(1, 2, 3, 4)), "valves must be 4 Valve"),
        (lambda: Body("hook", 13, 0.0, (0, 0, 0), (-5, -5, -5)), "positive semi-definite"),
        (lambda: Body("hook", 6.0, 1.0, (0, 0, 0), (1, 1, 1)), "frame must be an integer"),
        (lambda: Body(3, 6, 1.0, (0, 0, 0), (1, 1, 1)), "name must be a str"),
        (lambda: reference().replace(friction="no"), "friction must be True or False"),
        (lambda: reference().replace(gravity=None), "gravity must be a Gravity"),
        (lambda: reference().replace(grounds=(None,) * 8), r"grounds\[0\] must be a Ground"),
        (lambda: Ground(creep_time="2"), "creep_time must be a finite number"),
        (lambda: Ground(failure_time="1"), "failure_time must be a number"),
        (lambda: Simulator("x"), "model must be a CraneModel"),
    ):
        with pytest.raises(ValueError, match=says):
            bad()
    assert Ground(failure_time=1).failure_time == 1.0 and type(Ground(compliance=0).compliance) is float


def test_numpy_bools_are_no_quantities_either():
    """np.True_ passed as a duration, a physics step or a pose's number was read as 1.0 (1 s,
    1 kg) while Python's True was refused: both are refused, naming the argument."""
    s = Simulator()
    s.reset(**POSE)
    for bad, says in (
        (lambda: s.advance(np.True_), "duration must be a number"),
        (lambda: setattr(s, "dt", np.True_), "dt must be in"),
        (lambda: s.reset(**{**POSE, "payload": np.True_}), "payload must be a finite number"),
        (lambda: s.reset(**POSE, swing=np.False_), "swing must be a finite number"),
    ):
        with pytest.raises(ValueError, match=says):
            bad()


def test_control_refuses_what_the_compiled_step_would_misread():
    """A (3,) array was read past its end (a garbage winch voltage at status 0), a (5,) one
    truncated, a list or a 2-D array crashed in numba, a NaN came back as a singular matrix."""
    s = Simulator()
    s.reset(drive="hydraulic", **POSE)
    before = s.get_state()
    for volts, says in (
        (np.array([0.0, 5.0, 0.0]), "shape \\(4,\\)"),
        (np.array([1.0, 5.0, 2.0, 3.0, 9.0]), "shape \\(4,\\)"),
        ([0.0, 5.0, 0.0, 0.0], "float64 array"),
        (np.zeros((1, 4)), "shape \\(4,\\)"),
        (np.zeros(4, np.float32), "float64"),
        (np.zeros(8)[::2], "contiguous"),
        (np.array([np.nan, 0.0, 0.0, 0.0]), "finite"),
    ):
        with pytest.raises(ValueError, match=says):
            s.control(volts, 6)
    for n, says in ((-5, r"in \[0,"), (6.0, "integer"), (True, "integer"), (2**63, r"in \[0,")):
        with pytest.raises(ValueError, match=says):
            s.control(np.zeros(4), n)
    np.testing.assert_array_equal(s.get_state(), before)  # nothing ran
    assert s.control(np.array([0.0, 5.0, 0.0, 0.0]), 6) == 0 and s.control(np.zeros(4), np.int64(6)) == 0


def test_set_ground_keeps_a_failure_that_has_begun_and_reads_the_outputs_again():
    """Given the very same grounds it used to heal a failed pad (0.4 m back up in one step) and
    leave the outputs stale: here a failure the pad's pressure started (bearing capacity)."""
    g = [Ground()] * 8
    g[3] = Ground(bearing_capacity=1.5e5)
    s = Simulator()
    s.reset(swing=math.radians(-45), grounds=g, **POSE)
    s.advance(1.5)
    tf, y = s.x[L.TF].copy(), s.ground_displacement.copy()
    assert math.isfinite(tf[3]) and y[3] < -0.3  # the pad's ground gave way at run time
    s.set_ground(s.model.grounds)
    np.testing.assert_array_equal(s.x[L.TF], tf)
    s.advance(0.05)
    assert s.ground_displacement[3] <= y[3] + 1e-9  # still failed, not back near 0
    # a failure not begun takes the new ground's schedule; the outputs are those of the new ground
    s2 = Simulator()
    s2.reset(**POSE)
    s2.advance(0.5)
    s2.set_ground([Ground()] * 3 + [Ground.failing(at=2.0)] + [Ground()] * 4)
    assert s2.x[L.TF][3] == 2.0 and np.isinf(s2.x[L.TF][:3]).all()
    soft = [Ground.soft_soil()] * 8
    s2.set_ground(soft)
    assert s2.x[L.TF][3] == math.inf and s2.model.grounds == tuple(soft)


def test_set_state_refuses_states_no_run_reaches():
    s = Simulator()
    s.reset(**POSE)
    good = s.get_state()
    c = L.NX + L.ND + L.NC

    def bad(i, v):
        st = good.copy()
        st[i] = v
        return st

    cases = (
        (bad(L.Q_QUAT, 0.0), "base quaternion must be of unit length"),
        (bad(L.Q_ROPE, 2.0), "rope quaternion"),
        (bad(0, math.inf), "must be finite"),
        (bad(L.T, -math.inf), "must be finite"),
        (bad(L.TF.start, -math.inf), "must be finite"),
        (bad(L.PAYLOAD, -5000.0), "payload must be >= 0"),
        (bad(L.NX + L.DRIVE_MODE, 7.0), "drive mode must be 0, 1 or 2"),
        (bad(L.NX + L.DRIVE_MODE, 1.5), "drive mode"),
        (bad(L.NX + L.ND, 0.5), "contact configuration"),
        (bad(c + 1, 7.9), "status must be 0-3"),
        (bad(c + 2, 0.3), "settled flag"),
    )
    for st, says in cases:
        with pytest.raises(ValueError, match=says):
            s.set_state(st)
    with pytest.raises(ValueError, match="must be finite"):
        s.set_physical_state(bad(L.T, math.inf)[: L.NX])
    s.set_state(good)  # a failure time of +inf (no failure) is a state runs reach
    np.testing.assert_array_equal(s.get_state(), good)


def test_a_failed_reset_leaves_the_simulator_as_it_was_and_a_steep_site_still_builds():
    """A reset that raised had zeroed the state and set the pose, and advance ran on from it;
    a model whose slope the friction cannot hold could not be built into a Simulator at all."""
    steep = reference().with_friction(0.08, 0.03).replace(gravity=Gravity(slope=math.radians(10)))
    sim = Simulator(steep)
    assert not sim.settled and sim.status == 0
    a, b = Simulator(reference().with_friction(0.08, 0.03)), Simulator(reference().with_friction(0.08, 0.03))
    for s in (a, b):
        s.reset(payload=1000.0)
        s.advance(0.5)
    a.set_model(steep)
    with pytest.raises(ValueError, match="slope"):
        a.reset(payload=1000.0)
    a.set_model(b.model)
    np.testing.assert_array_equal(a.get_state(), b.get_state())
    a.advance(0.5)
    b.advance(0.5)
    np.testing.assert_array_equal(a.get_state(), b.get_state())
    with pytest.raises(ValueError, match="swing must be within"):
        a.reset(swing=1e17)
    with pytest.raises(ValueError, match="swing must be a finite number"):
        a.reset(swing=np.array([0.5]))


def test_the_physics_step_is_validated_and_follows_the_model_unless_given():
    s = Simulator()
    for v in (0.5, 0.0, -0.01, math.nan, "0.001"):
        with pytest.raises(ValueError, match="dt must be in"):
            s.dt = v
    s.set_model(reference().replace(dt=0.005))
    assert s.dt == 0.005
    fixed = Simulator(dt=0.002)
    fixed.set_model(reference().replace(dt=0.005))
    assert fixed.dt == 0.002
    with pytest.raises(ValueError, match="duration must be at most"):
        s.advance(1e300)
    with pytest.raises(ValueError, match="duration must be a number"):
        s.advance(None)


def test_the_shared_load_chart_cannot_be_changed_and_refuses_poses_that_are_not_finite():
    """One caller setting ``elevation_range`` on the chart ``for_model`` shares made every later
    caller read 45.8 t where the limit is 1.26 t; a NaN pose gave a NaN limit, which a limiter
    comparing ``share >= 0.9`` reads as "do not block"."""
    ch = LoadChart.for_model()
    for name, value in (("elevation_range", (0.0, 0.1)), ("cap", -1.0), ("key", "x")):
        with pytest.raises(AttributeError, match="immutable"):
            setattr(ch, name, value)
    with pytest.raises(TypeError):
        ch.table["outriggers"] = ch.table["wheels"]
    with pytest.raises(ValueError, match="finite"):
        ch.limit(math.nan, 0.5, 12.0)
    with pytest.raises(ValueError, match="finite"):
        ch.limits(np.array([0.0, math.inf]), 0.5, 12.0)
    twin = copy.deepcopy(ch)
    assert twin.limit(0.3, 0.5, 12.0) == ch.limit(0.3, 0.5, 12.0) and pickle.loads(pickle.dumps(ch)).key == ch.key
    with pytest.raises(AttributeError):
        twin.cap = 1.0


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_a_copied_simulator_keeps_its_parameters_read_only_and_runs_as_the_original(how):
    a = Simulator()
    a.reset(drive="hydraulic", **POSE)
    a.control(np.array([2.0, 3.0, 0.0, -1.0]), 30)
    b = copy.deepcopy(a) if how == "deepcopy" else pickle.loads(pickle.dumps(a))
    assert np.shares_memory(b.params.dh, b.pflat) and np.shares_memory(b.work.R, b.wflat)
    assert not b.params.dh.flags.writeable and not b.params.sup_kc.flags.writeable
    for s in (a, b):
        s.control(np.array([-2.0, 5.0, 1.0, 1.0]), 60)
    np.testing.assert_array_equal(a.get_state(), b.get_state())


def test_the_ideal_drive_stops_at_the_ends_of_the_joints_ranges():
    """``command_ideal``: a target outside a joint's range is refused, naming the joint; a rate
    that would carry the reference past the end of the range stops it there (a reference that
    ran on pushed the joint into the stop, to the stiffness-weighted balance of the two: the rope
    to -0.7 m, the telescope to 21.3 m against its 19 m end, with status 0). Hoisting in at 1 m/s for 10 s
    leaves the rope at its shortest, telescoping out at 0.5 m/s for 30 s the telescope at its
    longest, luffing up at 0.1 rad/s for 20 s the boom at the top of its range, each held there
    to within the servo's static sag (under 5 mm, 1 mrad)."""
    sim = Simulator()
    geo = sim.model.geometry
    hi_el = math.pi / 2 + math.radians(geo.elevation_range_deg[1])
    pose = dict(swing=0.0, elevation=0.8, telescope=12.0, rope=5.0, payload=0.0)
    sim.reset(**pose)
    q = sim.joints
    for targets, says in (
        ((0.0, math.pi / 2 + 3.0, 12.0, 5.0), r"targets\[1\], q8"),
        ((0.0, q[1], 100.0, 5.0), r"targets\[2\], q9"),
        ((0.0, q[1], 12.0, -20.0), r"targets\[3\], q13"),
    ):
        with pytest.raises(ValueError, match=says):
            sim.command_ideal(targets=targets)
    sim.command_ideal(targets=(0.0, hi_el, geo.telescope_range[1], geo.rope_range[0]))  # the ends themselves
    cases = (
        ((0.0, 0.0, 0.0, -1.0), 10.0, 6, geo.rope_range[0], 5e-3),
        ((0.0, 0.0, 0.5, 0.0), 30.0, 2, geo.telescope_range[1], 5e-3),
        ((0.0, 0.1, 0.0, 0.0), 20.0, 1, hi_el, 1e-3),
    )
    for rates, duration, joint, end, tol in cases:
        sim.reset(**pose)
        sim.command_ideal(rates=rates)
        assert sim.advance(duration) == 0
        assert sim.joints[joint] == pytest.approx(end, abs=tol), (rates, sim.joints)
        # a new command starts from where the reference stopped, not from where it would have run
        sim.command_ideal(rates=(0.0, 0.0, 0.0, 0.0))
        assert sim.advance(1.0) == 0
        assert sim.joints[joint] == pytest.approx(end, abs=tol), (rates, sim.joints)


# ----------------------------------------------------------------- found by an adversarial review
def test_a_refused_command_ideal_leaves_the_drive_as_it_was():
    """It used to switch the drive to ideal before checking its arguments: the hydraulic drive
    was gone after a ValueError."""
    sim = Simulator()
    sim.reset(drive="hydraulic")
    before = sim.drive.copy()
    for kwargs in ({"rates": [math.nan, 0, 0, 0]}, {"rates": [0, 0, 0]}, {"targets": [0.0, 99.0, 12.0, 5.0]}):
        with pytest.raises(ValueError):
            sim.command_ideal(**kwargs)
        assert np.array_equal(sim.drive, before), kwargs
    sim.command_valves([0, 0, 0, 5])  # still hydraulic
    sim.command_ideal(rates=[0.1, 0, 0, 0])  # a passing call switches
    assert sim.drive[L.DRIVE_MODE] == L.DRIVE_IDEAL


@pytest.mark.parametrize(
    "call",
    [
        lambda s: s.reset(swing=[0.5]),
        lambda s: s.reset(swing=1j),
        lambda s: s.reset(payload=10**400),
        lambda s: s.advance([1.0]),
        lambda s: s.advance(10**400),
        lambda s: setattr(s, "dt", [0.01]),
        lambda s: s.command_valves([1j, 0, 0, 0]),
        lambda s: s.command_valves([True, 0, 0, 0]),
        lambda s: s.command_ideal(rates=[10**400, 0, 0, 0]),
    ],
)
def test_lists_complex_numbers_bools_and_huge_ints_are_value_errors(call):
    sim = Simulator()
    sim.reset(drive="hydraulic")
    with pytest.raises(ValueError):
        call(sim)


def test_values_past_what_the_packing_or_the_statics_can_take_are_value_errors():
    ref = reference()
    for model in (
        ref.replace(hydraulics=dataclasses.replace(ref.hydraulics, drum_radius=1e-200)),
        ref.replace(hydraulics=dataclasses.replace(ref.hydraulics, winch=Actuator.motor(1.6e-5, 1e200))),
        ref.replace(gravity=Gravity(g=1e-300)),
    ):
        with pytest.raises(ValueError, match="CraneModel cannot be packed|no static start"):
            Simulator(model)


def test_support_and_ground_helpers_check_their_arguments():
    ref = reference()
    with pytest.raises(ValueError, match="which must be one of"):
        ref.with_friction(0.1, 0.06, which="wheelz")
    assert ref.with_friction(0.1, 0.06, which="wheels").supports[4].friction.mu_s == 0.1
    for index in (-1, 8, 1.0, True):
        with pytest.raises(ValueError, match="index must be a support index"):
            ref.with_ground(index, Ground(failure_time=1.0))
    with pytest.raises(ValueError, match="ground must be a Ground"):
        ref.with_ground(0, None)
    # vector fields: no bools (True as 1.0 m), no strings, named
    with pytest.raises(ValueError, match=r"position must have 3 real numbers"):
        dataclasses.replace(ref.supports[0], position=(True, False, -1.9))
    with pytest.raises(ValueError, match=r"position must have 3 real numbers"):
        dataclasses.replace(ref.supports[0], position=("a", 0.0, -1.9))
    with pytest.raises(ValueError, match="cabin_eye"):
        BoomCylinderGeometry(cabin_eye=(True, -1.0))
