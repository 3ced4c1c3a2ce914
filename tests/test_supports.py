"""Supports (eqs. 2-5), friction (eqs. 6-8) and statics against hand calculations."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import curve_fit

from crane_env.physics import Ground, LuGre, Simulator, reference
from crane_env.physics import state as L
from crane_env.physics.contacts import bristle_step, lugre_rate_planar, stribeck

DEG = math.pi / 180


def _hand_support_forces(points_xy, weight, cop_xy):
    """Rigid base on springs of equal stiffness, small tilt: the deflection, hence the force,
    is linear in the support position, F_i = a + b x_i + c y_i; force and moment balance
    (sum F = W, sum F x = W x_G, sum F y = W y_G) fix a, b, c (least squares = exact for any
    layout with at least three supports)."""
    P = np.column_stack([np.ones(len(points_xy)), points_xy])
    # F = P @ coef with P^T F = W (1, xG, yG)  ->  coef = (P^T P)^-1 W (1, xG, yG)
    coef = np.linalg.solve(P.T @ P, weight * np.array([1.0, *cop_xy]))
    return P @ coef


@pytest.mark.parametrize("swing_deg", [0.0, 60.0, 150.0, 180.0, 250.0])
@pytest.mark.parametrize("payload", [0.0, 1000.0, 1500.0])
def test_static_support_forces_match_moment_balance(sim, swing_deg, payload):
    sim.reset(swing=swing_deg * DEG, elevation=50 * DEG, telescope=12.0, rope=4.0, payload=payload)
    assert sim.settled
    F = sim.support_forces
    W = (sim.model.total_mass_empty + payload) * 9.81
    assert F.sum() == pytest.approx(W, rel=1e-9)
    pts = sim.contact_points[:8, :2]
    G = sim.center_of_mass[:2]  # the weight's line of action (flat rigid ground, at rest)
    loaded = F > 0
    if loaded.sum() == 4 and not loaded[4:].any():
        hand = _hand_support_forces(pts[:4], W, G)
        # the clean error is 4e-12 W (the model's pads are linear springs, the tilt tiny)
        np.testing.assert_allclose(F[:4], hand, rtol=0, atol=1e-9 * W)
    else:  # one outrigger lifted: three supports, statically determinate
        idx = np.flatnonzero(loaded)
        assert len(idx) == 3, f"loaded supports {idx}"
        A = np.vstack([np.ones(3), pts[idx].T])
        hand = np.linalg.solve(A, W * np.array([1.0, *G]))
        np.testing.assert_allclose(F[idx], hand, rtol=0, atol=1e-6 * W)


def test_one_outrigger_lifts_with_load_over_a_corner(sim):
    sim.reset(swing=45 * DEG, elevation=40 * DEG, telescope=14.0, rope=4.0, payload=1500.0)
    assert sim.settled
    F = sim.support_forces
    # swing 45 deg turns the boom from the rear towards the right: d carries most, a lifts
    assert F[0] == 0.0 and np.all(F[[1, 2, 3]] > 0) and F[3] == F.max(), F
    assert np.all(F[4:] == 0.0)  # wheels hang free


def test_wheels_hang_and_outriggers_retract(sim):
    sim.reset(payload=0.0, mode="outriggers")
    gap = sim.contact_points[4:8, 2]
    # the 3 cm clearance (model.WHEEL_CLEARANCE; was 5 cm and > 0.04 here) less the pads' give
    # and the empty crane's lean: 0.030 m at the front wheels, 0.025 m at the rear
    assert np.all(gap > 0.02) and np.all(sim.support_forces[4:] == 0)
    sim.reset(payload=0.0, mode="wheels")
    assert np.all(sim.support_forces[:4] == 0) and np.all(sim.support_forces[4:] > 0)


def test_unloaded_machine_on_wheels_vertical_frequency_and_damping():
    """Paper: about 3 Hz and a damping ratio of about 0.4 for the machine with no load.

    Closed form for heave on four wheel springs: wn = sqrt(sum k / m), zeta = sum c / (2
    sqrt(sum k m)). The boom is raised over the front (78 deg) so the centre of mass sits within
    8 cm of the wheels' centroid and heave hardly couples with pitch; friction is off so the
    tyres' tangential (bristle) stiffness does not join in.
    """
    # a 1 ms step: a 5 ms backward-Euler step's numerical damping would add about wn dt / 2 =
    # 0.045 to this 18 rad/s mode's damping ratio (see integrator.py)
    sim = Simulator(reference().replace(friction=False), dt=0.001)
    sim.reset(swing=math.pi, elevation=78 * DEG, telescope=9.5, rope=1.0, payload=0.0, mode="wheels")
    m = sim.model.total_mass_empty
    k = sum(s.k for s in sim.model.supports[4:])
    c = sum(s.c for s in sim.model.supports[4:])
    wn = math.sqrt(k / m)
    zeta = c / (2 * math.sqrt(k * m))
    assert wn / (2 * math.pi) == pytest.approx(3.0, rel=0.05) and zeta == pytest.approx(0.4, rel=0.05)
    z0 = sim.x[2]
    sim.x[L.V_LIN] += sim.base_rotation.T @ np.array([0.0, 0.0, 0.1])  # vertical kick, 0.1 m/s
    ts, zs = [], []
    for _ in range(1500):
        sim.advance(0.001)
        ts.append(sim.t)
        zs.append(sim.x[2] - z0)
    ts, zs = np.array(ts), np.array(zs)

    def model(t, A, zeta_, wn_, phi, off):
        wd = wn_ * math.sqrt(max(1 - zeta_**2, 1e-9))
        return A * np.exp(-zeta_ * wn_ * t) * np.sin(wd * t + phi) + off

    popt, _ = curve_fit(model, ts, zs, p0=[0.005, 0.4, 18.0, 0.0, 0.0])
    f_fit, zeta_fit = popt[2] / (2 * math.pi), popt[1]
    # measured: 0.14 % off in frequency, 0.10 % in damping (what is left of the heave-pitch
    # coupling and the 1 ms step's damping)
    assert f_fit == pytest.approx(wn / (2 * math.pi), rel=5e-3), f"natural frequency {f_fit:.3f} Hz"
    assert zeta_fit == pytest.approx(zeta, rel=5e-3), f"damping ratio {zeta_fit:.3f}"


@pytest.mark.parametrize("v", [1e-3, 0.05, 0.5, 3.0, 20.0])
def test_lugre_steady_sliding_is_the_stribeck_curve(v):
    """Eq. 7 at constant sliding speed settles at z = eta(v) / sigma_0 sign(v), so eq. 6 gives
    F / F_n = eta(v) + sigma_2 v: mu_c + (mu_s - mu_c) exp(-|v/v_s|^0.5) + sigma_2 v. The law is
    the simulator's (``lugre_rate_planar``, here along one axis), and so is the step's update of
    the bristles (``bristle_step``), which must settle at the same deflection."""
    lg = LuGre()
    arr = np.array([lg.mu_s, lg.mu_c, lg.sigma_0, lg.sigma_1, lg.sigma_2, lg.v_s])
    sol = solve_ivp(
        lambda t, z: [lugre_rate_planar(arr, z[0], 0.0, v, 0.0)[0]],
        (0, 50.0 / (lg.sigma_0 * v)),
        [0.0],
        method="LSODA",
        rtol=1e-10,
        atol=1e-14,
    )
    assert sol.success
    z = sol.y[0, -1]
    mu = lg.sigma_0 * z + lg.sigma_1 * lugre_rate_planar(arr, z, 0.0, v, 0.0)[0] + lg.sigma_2 * v
    expected = lg.mu_c + (lg.mu_s - lg.mu_c) * math.exp(-math.sqrt(v / lg.v_s)) + lg.sigma_2 * v
    assert mu == pytest.approx(expected, rel=1e-6)
    assert stribeck(arr, v) == pytest.approx(expected - lg.sigma_2 * v, rel=1e-12)
    # the step's backward-Euler update of the bristles, from rest, at a step of half the
    # bristles' time constant: it settles at the law's steady deflection
    zx, zy, h = 0.0, 0.0, 0.5 / (lg.sigma_0 * v)
    for _ in range(500):
        zx, zy, _, _ = bristle_step(arr, zx, zy, v, 0.0, h)
    assert zy == 0.0
    assert zx == pytest.approx(z, rel=1e-6)


def test_sliding_crane_friction_equals_mu_of_v_times_normal_force():
    """The whole machine sliding sideways on its wheels (low friction): total friction / total normal
    force follows mu(v) = eta(v) + sigma_2 v at the current speed."""
    sim = Simulator(reference().with_friction(0.08, 0.03))
    sim.reset(payload=0.0, mode="wheels", elevation=10 * DEG, telescope=9.5, rope=2.0)
    sim.x[L.V_LIN] += sim.base_rotation.T @ np.array([0.0, 3.0, 0.0])  # 3 m/s sideways (world y)
    lg = sim.model.supports[4].friction
    arr = np.array([lg.mu_s, lg.mu_c, lg.sigma_0, lg.sigma_1, lg.sigma_2, lg.v_s])
    for _ in range(10):
        sim.advance(0.2)
        speed = np.linalg.norm((sim.base_rotation @ sim.x[L.V_LIN])[:2])
        ratio = np.linalg.norm(sim.friction_forces.sum(axis=0)) / sim.support_forces.sum()
        expected = stribeck(arr, speed) + lg.sigma_2 * speed
        assert ratio == pytest.approx(expected, rel=0.02), f"v={speed:.3f}: {ratio:.4f} vs {expected:.4f}"
    assert speed < 3.0 and speed > 1.0  # it decelerates at about mu g


def test_stiction_holds_on_a_slope_below_breakaway():
    from crane_env.physics import Gravity

    model = reference().with_friction(0.1, 0.06).replace(gravity=Gravity(slope=0.05, downhill=0.3))
    sim = Simulator(model)
    sim.reset(payload=0.0, mode="wheels", elevation=20 * DEG, telescope=9.5, rope=2.0)
    p0 = sim.x[0:3].copy()
    f0 = sim.support_forces.copy()
    sim.advance(10.0)
    assert np.linalg.norm(sim.x[0:2] - p0[0:2]) < 1e-3, "the crane crept on a slope below mu_c"
    assert np.abs(sim.support_forces - f0).max() < 5e-3 * f0.max()
    steep = reference().with_friction(0.1, 0.06).replace(gravity=Gravity(slope=0.12))
    with pytest.raises(ValueError, match="slope"):
        Simulator(steep).reset(payload=0.0, mode="wheels")


def test_settled_start_holds_still_for_10_s(sim):
    """On rigid ground a settled start changes no support force by more than 0.5 % in 10 s."""
    for kw in (
        dict(payload=2000.0, swing=100 * DEG),
        dict(payload=0.0, mode="wheels"),
        dict(payload=3000.0, swing=math.pi),
    ):
        sim.reset(elevation=45 * DEG, telescope=12.0, rope=6.0, **kw)
        assert sim.settled
        f0 = sim.support_forces.copy()
        sim.advance(10.0)
        change = np.abs(sim.support_forces - f0).max() / f0.max()
        assert change < 0.005, f"{kw}: support forces changed by {change:.2%}"


def test_rope_hangs_plumb_after_settle(sim):
    sim.reset(swing=1.0, elevation=60 * DEG, telescope=15.0, rope=8.0, payload=2500.0)
    d = sim.hook_position - sim.boom_tip
    assert np.linalg.norm(d[:2]) < 1e-9 and d[2] == pytest.approx(-8.0)
    assert sim.rope_tension == pytest.approx((790 + 2500) * 9.81, rel=1e-9)


def test_soil_settles_under_load():
    sim = Simulator(reference())
    sim.reset(payload=1000.0, swing=math.pi, grounds=[Ground.soft_soil(1e-7, 1.0)] * 8)
    sim.advance(8.0)
    s = -sim.ground_displacement[:4]
    F = sim.support_forces[:4]
    np.testing.assert_allclose(s, 1e-7 * F, rtol=0.02)  # Duhamel steady state: s = compliance F
    assert 0.003 < s.max() < 0.03


def test_sudden_slip_loses_the_momentum_of_the_reference_not_of_a_whole_step():
    """3 m/s put on a crane standing on its wheels (low friction): the bristles saturate within
    microseconds, so over the first 0.2 s the speed follows the Radau reference within 2 %; the
    step's friction takes the bristles' implicit (saturating) end-of-step value (an explicit
    z + dt dz/dt would apply many times mu F_n for a whole step: 2.19 instead of 2.79 m/s with
    the unbounded law). The bristle force is bounded by mu_s F_n (contacts.bristle_force): the
    sudden slip of relaxed bristles no longer adds the sigma_1 dz/dt impulse, about 0.07 m/s of
    the 2.79 m/s the unbounded law gave."""
    from oracles import reference_solution as rs

    def start():
        sim = Simulator(reference().with_friction(0.08, 0.03))
        sim.reset(payload=0.0, mode="wheels", elevation=10 * DEG, telescope=9.5, rope=2.0)
        sim.x[L.V_LIN] += sim.base_rotation.T @ np.array([0.0, 3.0, 0.0])
        return sim

    sim = start()
    ref = rs.reference_trajectory(sim, np.array([sim.t + 0.2]), rtol=1e-7)
    assert ref["success"], ref["message"]
    probe = start()
    probe.set_physical_state(ref["state"][0])
    v_ref = np.linalg.norm((probe.base_rotation @ probe.x[L.V_LIN])[:2])
    sim.advance(0.2)
    v = np.linalg.norm((sim.base_rotation @ sim.x[L.V_LIN])[:2])
    assert v_ref == pytest.approx(2.86, abs=0.02)
    assert v == pytest.approx(v_ref, rel=0.02), (v, v_ref)
