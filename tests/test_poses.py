"""crane_env.physics.poses (and its CraneModel members) against the Simulator: the machine's
numbers come out of the model's own kinematics and hydraulics, on the reference crane and on a
crane with another geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest
from oracles import naive

from crane_env.physics import Gravity, Simulator, poses, reference
from crane_env.physics.model import DHRow, Support

DEG = math.pi / 180.0
POSES = [  # swing, elevation, telescope, rope (rad, rad, m, m)
    (0.0, 45 * DEG, 12.0, 5.0),
    (-135 * DEG, 52.7 * DEG, 14.0, 3.0),
    (2.0, 5 * DEG, 9.5, 1.0),
    (math.pi, 78 * DEG, 19.0, 30.0),
]


def _offset_crane():
    """The reference crane with the boom foot elsewhere (1.9 m behind and 0.3 m beside the swing
    axis, 1.1 m up) and a longer telescope offset: a geometry the reference numbers do not fit."""
    m = reference()
    rows = list(m.geometry.rows)
    rows[0] = DHRow(0.0, 1.1, -1.9, -math.pi / 2, "revolute")
    rows[1] = DHRow(0.0, 0.3, 0.0, -math.pi / 2, "revolute")  # the luff joint 0.3 m along its axis
    rows[2] = DHRow(math.pi, 0.0, 0.4, 0.0, "prismatic")  # the tip 0.4 m off the boom axis
    geo = m.geometry.__class__(**{**m.geometry.__dict__, "rows": tuple(rows)})
    return m.replace(geometry=geo)


MODELS = {"reference": reference(), "offset": _offset_crane()}


def _sim(model, pose, mode="outriggers", yaw=0.0):
    sim = Simulator(model)
    sw, el, tel, rope = pose
    sim.reset(swing=sw, elevation=el, telescope=tel, rope=rope, mode=mode, yaw=yaw, settle=False)
    return sim


def _radius(sim, p):
    a = sim.x[0:3]  # the base point A lies on the swing axis
    return math.hypot(p[0] - a[0], p[1] - a[1])


@pytest.mark.parametrize("name", MODELS)
@pytest.mark.parametrize("pose", POSES)
@pytest.mark.parametrize(("mode", "yaw"), [("outriggers", 0.0), ("wheels", 0.7)])
def test_hook_and_tip_positions_are_the_simulators(name, pose, mode, yaw):
    """poses' and CraneModel's hook and tip are the Simulator's (they run its kinematics); on the
    reference crane the tip is also the independent DH chain's (tests/oracles/naive.py)."""
    m = MODELS[name]
    sim = _sim(m, pose, mode, yaw)
    if name == "reference":
        sw, el, tel, _ = pose
        fk = naive.paper_fk(naive.upright_qp(q7=sw, q8=math.pi / 2 + el, q9=tel))
        tip6 = (np.linalg.inv(fk[6]) @ fk[9][:, 3])[:3]  # the tip in the carrier's frame 6
        np.testing.assert_allclose(sim.base_rotation.T @ (sim.boom_tip - sim.base_position), tip6, atol=1e-9)
    np.testing.assert_array_equal(poses.hook_position(m, *pose, mode=mode, yaw=yaw), sim.hook_position)
    np.testing.assert_array_equal(poses.boom_tip_position(m, *pose[:3], mode=mode, yaw=yaw), sim.boom_tip)
    np.testing.assert_array_equal(m.hook_position(*pose, mode=mode, yaw=yaw), sim.hook_position)
    np.testing.assert_array_equal(m.boom_tip_position(*pose[:3], mode=mode, yaw=yaw), sim.boom_tip)
    # the rope hangs plumb, rope metres below the tip; a rope that reaches the ground (pose 3: 30 m
    # from a 21 m high tip) stands the load on it, the hook at its static sink (Simulator.reset)
    drop = pose[3] if sim.boom_tip[2] > pose[3] else sim.joints[6]
    np.testing.assert_allclose(sim.hook_position, sim.boom_tip - np.array([0, 0, drop]), atol=1e-12)
    assert drop == pose[3] or -0.05 < sim.hook_position[2] < 0.0


@pytest.mark.parametrize("name", MODELS)
@pytest.mark.parametrize("mode", ["outriggers", "wheels"])
def test_boom_foot_is_the_luff_axis_of_the_simulator(name, mode):
    m = MODELS[name]
    foot = poses.boom_foot(m, mode)
    for pose in POSES:
        sim = _sim(m, pose, mode)
        axis_point = sim.work.p[1]  # joint 8 turns about z7 through the frame-7 origin
        z7 = sim.work.R[1][:, 2]
        assert abs(z7[2]) < 1e-12, "the luff axis is horizontal"
        # the luff axis' distance from the swing axis (both horizontal / vertical lines)
        r = axis_point[:2] - sim.x[0:2]
        radial = r - (r @ z7[:2]) * z7[:2]
        assert math.hypot(*radial) == pytest.approx(foot.radius, abs=1e-12)
        assert axis_point[2] == pytest.approx(foot.height, abs=1e-12)
    if mode == "outriggers":
        assert m.boom_foot == foot


def test_reference_numbers_are_its_dh_rows_and_supports():
    m = reference()
    row7 = m.geometry.rows[0]
    assert m.boom_foot.radius == abs(row7.a)
    assert m.boom_foot.height == pytest.approx(row7.d - m.lowest_contact("outrigger"), abs=1e-15)
    assert poses.boom_foot(m, "wheels").height == pytest.approx(row7.d - m.lowest_contact("wheel"), abs=1e-15)
    for r, tel in ((10.0, 14.0), (12.0, 15.5), (8.0, 12.0)):
        # the closed form the cases used, bit for bit (so their results stay the same)
        assert m.elevation_for_radius(r, tel) == math.acos((r - abs(row7.a)) / tel)
    assert m.support_labels == tuple("abcdefgh")
    assert m.support_inradius() == 0.5 * min(6.0, 5.8)


@pytest.mark.parametrize("name", MODELS)
@pytest.mark.parametrize("point", ["tip", "hook"])
def test_elevation_for_radius_puts_the_tip_or_hook_there(name, point):
    m = MODELS[name]
    for radius, tel in ((4.0, 9.5), (10.0, 14.0), (12.0, 15.5), (17.0, 19.0)):
        el = poses.elevation_for_radius(m, radius, tel, point)
        assert m.elevation_for_radius(radius, tel, point) == el
        sim = _sim(m, (0.7, el, tel, 3.0))
        p = sim.boom_tip if point == "tip" else sim.hook_position
        assert _radius(sim, p) == pytest.approx(radius, abs=1e-9)
        # the branch with the boom up: a lower elevation puts the tip further out
        sim2 = _sim(m, (0.7, el - 0.01, tel, 3.0))
        assert _radius(sim2, sim2.boom_tip) > _radius(sim, sim.boom_tip)
        assert poses.boom_tip_height(m, el, tel) == pytest.approx(sim.boom_tip[2], abs=1e-12)
    with pytest.raises(ValueError, match="out of reach"):
        poses.elevation_for_radius(m, 30.0, 12.0, point)
    with pytest.raises(ValueError, match="point"):
        poses.elevation_for_radius(m, 10.0, 12.0, "load")


def _measured_speed(sim, function: int, volts: float, settle_s: float, window_s: float) -> float:
    """Mean joint speed (q7, elevation, q9, q13) over ``window_s`` after ``settle_s`` at a full
    lever, from the hydraulic drive."""
    u = [0.0, 0.0, 0.0, 0.0]
    u[function] = volts
    sim.command_valves(u)
    sim.advance(settle_s)
    idx = (0, 1, 2, 6)[function]
    a, ta = sim.joints[idx], sim.t
    sim.advance(window_s)
    return (sim.joints[idx] - a) / (sim.t - ta)


@pytest.mark.parametrize(
    ("function", "direction"), [(0, 1), (0, -1), (1, 1), (1, -1), (2, 1), (2, -1), (3, 1)], ids=str
)
def test_drive_speeds_match_the_hydraulic_simulation(function, direction):
    """Full lever from a standing start, the empty hook: the measured speed within 10 % of the
    estimate (the swing motor runs some 7 % faster than the pump's nominal flow gives). The
    winch is measured hauling in only: paying out, the hook's weight overruns the drum."""
    m = reference()
    el = 39 * DEG
    est = poses.drive_speeds(m, elevation=el, direction=direction)
    assert m.drive_speeds(el, direction) == est
    sim = Simulator(m)
    sim.reset(swing=0.0, elevation=el, telescope=12.0, rope=5.0, drive="hydraulic")
    settle, window = ((3.0, 1.0), (1.0, 0.5), (1.5, 0.5), (1.5, 0.5))[function]
    v = _measured_speed(sim, function, 10.0 * direction, settle, window)
    want = est[function] * direction * (-1.0 if function == 3 else 1.0)  # rope in: q13 decreases
    assert v == pytest.approx(want, rel=0.1)


def test_drive_speeds_formulas_and_defaults():
    m = reference()
    h = m.hydraulics
    s = m.drive_speeds()
    assert s.swing == pytest.approx(h.q_max / (h.swing.A1 * h.swing.gear), rel=1e-15)
    assert s.telescope == pytest.approx(h.q_max / h.telescope.A1, rel=1e-15)
    assert s.rope == pytest.approx(h.q_max * h.drum_radius / (h.winch.A1 * h.winch.gear), rel=1e-15)
    assert poses.drive_speeds(m, direction=-1).telescope == pytest.approx(h.q_max / h.telescope.A2, rel=1e-15)
    mid = 0.5 * sum(m.geometry.elevation_range_deg) * DEG
    assert s == poses.drive_speeds(m, elevation=mid)
    # the boom: q_max / (A1 dL/de), the lever by a central difference of the cylinder's length
    g, e, d = h.boom_geometry, mid, 1e-6
    lever = (g.length(e + d) - g.length(e - d)) / (2 * d)
    assert s.boom == pytest.approx(h.q_max / (h.boom.A1 * lever), rel=1e-8)
    with pytest.raises(ValueError, match="direction"):
        poses.drive_speeds(m, direction=0)


def test_gravity_is_the_simulators():
    for grav in (Gravity(), Gravity(g=9.78, slope=3 * DEG, downhill=0.4)):
        m = reference().replace(gravity=grav)
        assert m.g == poses.gravity(m) == grav.g
        assert m.g == pytest.approx(float(np.linalg.norm(Simulator(m).params.gravity)), rel=1e-15)


def test_support_inradius_from_the_simulators_contact_points():
    m = reference()
    sim = _sim(m, POSES[0], yaw=-math.pi / 2)  # frame 6 = world axes
    for kind, idx in (("outrigger", range(4)), ("wheel", range(4, 8))):
        pts = sim.contact_points[list(idx), :2]
        ctr = pts.mean(axis=0)
        # the centre's distance to the nearest side of the rectangle
        d = min(np.abs(pts[:, 0] - ctr[0]).min(), np.abs(pts[:, 1] - ctr[1]).min())
        assert m.support_inradius(kind) == pytest.approx(d, abs=1e-12)
    # a trapezoid: the general hull branch
    sups = list(m.supports)
    sups[0] = Support(**{**sups[0].__dict__, "position": (2.4, 4.0, -1.9)})
    sups[1] = Support(**{**sups[1].__dict__, "position": (2.4, -4.0, -1.9)})
    t = m.replace(supports=tuple(sups))
    pts = np.array([s.position[:2] for s in t.supports[:4]])
    ctr = pts.mean(axis=0)
    a, b = pts[0], pts[2]  # the left side, front-left to rear-left
    e = b - a
    side = abs(e[0] * (ctr[1] - a[1]) - e[1] * (ctr[0] - a[0])) / math.hypot(*e)
    assert t.support_inradius() == pytest.approx(min(side, 2.4 - ctr[0], ctr[0] + 3.4), rel=1e-12)
    with pytest.raises(ValueError, match="kind"):
        m.support_inradius("pad")


def test_support_labels_are_the_models():
    m = reference()
    sups = tuple(s.__class__(**{**s.__dict__, "label": s.label.upper()}) for s in m.supports)
    assert m.replace(supports=sups).support_labels == tuple("ABCDEFGH")
    assert poses.support_labels(m) == tuple(s.label for s in m.supports)


def test_bad_inputs_raise():
    m = reference()
    with pytest.raises(ValueError, match="CraneModel"):
        poses.boom_foot("reference")
    with pytest.raises(ValueError, match="mode"):
        poses.boom_foot(m, "tracks")
    with pytest.raises(ValueError, match="telescope"):
        poses.hook_position(m, 0.0, 0.5, 40.0, 3.0)
