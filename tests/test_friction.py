"""Friction: the LuGre law (paper eqs. 6-8) in its isotropic planar form, the bound on a landing
support's friction and the outrigger pads' bristles (reference sheet, "Friction, LuGre").

- steady sliding gives the paper's Stribeck curve in every direction (the per-axis law gave up
  to sqrt(2) mu F_n at 45 degrees to the world axes), so the same slew at another carrier
  heading gives the same base yaw;
- a support that lands (its bristles relaxed in the air) carries at most mu_s F_n;
- the pads' pre-sliding deflection at mu_s is about 1 mm: at high friction the full slewing
  torque yaws the base only elastically, at the paper's medium and low friction it slides and
  then holds; standing on a slope within the Coulomb limit the base does not creep.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from crane_env.cases import scenarios
from crane_env.physics import Gravity, LuGre, Simulator, reference
from crane_env.physics import state as L
from crane_env.physics.contacts import friction_force, lugre_rate_planar, stribeck
from crane_env.physics.model import FRICTION_LEVELS

DEG = math.pi / 180.0


def _row(lg: LuGre) -> np.ndarray:
    return np.array([lg.mu_s, lg.mu_c, lg.sigma_0, lg.sigma_1, lg.sigma_2, lg.v_s])


def _yaw(sim: Simulator, yaw0: float) -> float:
    """Base yaw since ``yaw0`` (rad), unwrapped."""
    return float(np.unwrap([yaw0, sim.base_rpy[2]])[1] - yaw0)


# --------------------------------------------------------------------------- the law
@pytest.mark.parametrize("lg", [LuGre(), LuGre().with_levels(0.08, 0.03), LuGre.pad()], ids=["tyre", "low", "pad"])
@pytest.mark.parametrize("angle_deg", [0.0, 90.0, 45.0, 30.0])
@pytest.mark.parametrize("v", [1e-3, 0.05, 0.5, 3.0])
def test_steady_sliding_follows_the_stribeck_curve_in_every_direction(lg, angle_deg, v):
    """Sliding at constant velocity v in any direction, the planar bristle settles at
    z = eta(v) / sigma_0 along v and the friction is -(eta(v) + sigma_2 |v|) F_n along v: along
    x exactly the paper's per-axis value, at 45 degrees the same magnitude (the per-axis law
    gave sqrt(2) (eta(v / sqrt(2)) + sigma_2 v / sqrt(2)), 1.4 mu), never above
    (mu_s + sigma_2 |v|) F_n. The step's implicit friction has the same fixed point."""
    row = _row(lg)
    a = angle_deg * DEG
    vx, vy = v * math.cos(a), v * math.sin(a)
    sol = solve_ivp(
        lambda t, z: list(lugre_rate_planar(row, z[0], z[1], vx, vy)[:2]),
        (0.0, 50.0 / (lg.sigma_0 * v)),
        [0.0, 0.0],
        method="LSODA",
        rtol=1e-10,
        atol=1e-14,
    )
    assert sol.success
    zx, zy = sol.y[:, -1]
    fx, fy, *_ = friction_force(row, zx, zy, vx, vy, 1.0, 0.0)
    expected = stribeck(row, v) + lg.sigma_2 * v  # eq. 8 + viscous: the paper's steady value
    assert math.hypot(fx, fy) == pytest.approx(expected, rel=1e-6)
    assert fx * vy - fy * vx == pytest.approx(0.0, abs=1e-9 * v) and fx * vx + fy * vy < 0.0  # against v
    assert math.hypot(fx, fy) <= lg.mu_s + lg.sigma_2 * v
    if angle_deg == 0.0:
        paper = lg.mu_c + (lg.mu_s - lg.mu_c) * math.exp(-math.sqrt(v / lg.v_s)) + lg.sigma_2 * v
        assert fx == pytest.approx(-paper, rel=1e-6) and fy == 0.0
    # the step's implicit friction (backward-Euler bristle) converges to the same force
    z = np.zeros(2)
    h = 0.5 / (lg.sigma_0 * v)
    for _ in range(300):
        gx, gy, *_ = friction_force(row, z[0], z[1], vx, vy, 1.0, h)
        z = (z + h * np.array([vx, vy])) / (1.0 + h * lg.sigma_0 * v / stribeck(row, v))
    assert math.hypot(gx, gy) == pytest.approx(expected, rel=1e-9)


def test_friction_never_exceeds_the_static_limit():
    """Whatever the bristle state (within the law's own |sigma_0 z| <= mu_s) and the slip, the
    bristle force is at most mu_s F_n, at the state and at a step's end; a relaxed bristle
    that starts to slip (a support landing while it slides) gets mu_s F_n, not sigma_1 |v| F_n."""
    rng = np.random.default_rng(1)
    for lg in (LuGre(), LuGre().with_levels(0.1, 0.06), LuGre.pad().with_levels(0.08, 0.03)):
        row = _row(lg)
        for _ in range(2000):
            r = lg.mu_s / lg.sigma_0 * rng.uniform(0.0, 1.0)
            th, ph = rng.uniform(0.0, 2 * math.pi, 2)
            speed = 10.0 ** rng.uniform(-6.0, 1.0)
            vx, vy = speed * math.cos(ph), speed * math.sin(ph)
            for dt in (0.0, 1.0 / 600.0, 1.0 / 4800.0):
                fx, fy, cxx, cxy, cyy = friction_force(row, r * math.cos(th), r * math.sin(th), vx, vy, 1.0, dt)
                assert math.hypot(fx, fy) <= (lg.mu_s + lg.sigma_2 * speed) * (1.0 + 1e-12)
                # the damping matrix is symmetric positive semi-definite (the velocity system's
                # Cholesky needs it)
                assert cxx >= 0.0 and cyy >= 0.0 and cxx * cyy - cxy * cxy >= -1e-9 * (cxx + cyy) ** 2
        # landing: bristle relaxed, the support sliding at 1 m/s
        fx, fy, *_ = friction_force(row, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0)
        assert lg.sigma_1 * 1.0 > 5.0 * lg.mu_s  # the unbounded law's spike
        assert -fx == pytest.approx(lg.mu_s + lg.sigma_2 * 1.0, rel=1e-12) and fy == 0.0


# --------------------------------------------------------------------------- the crane
@pytest.mark.parametrize("heading_deg", [0.0, 45.0])
def test_sliding_crane_follows_the_law_at_any_heading(heading_deg):
    """The crane sliding on its wheels (low friction) along the carrier, parked at heading 0 and
    at 45 degrees to the world axes: total friction / total normal force is mu(v) = eta(v) +
    sigma_2 v at the current speed in both (the per-axis law gave 1.45 mu(v) at 45 degrees)."""
    sim = Simulator(reference().with_friction(*FRICTION_LEVELS["low"]))
    a = heading_deg * DEG
    sim.reset(payload=0.0, mode="wheels", elevation=10 * DEG, telescope=9.5, rope=2.0, yaw=a)
    sim.x[L.V][0:3] += sim.base_rotation.T @ np.array([3.0 * math.cos(a), 3.0 * math.sin(a), 0.0])
    row = sim.params.lugre[4, 0]
    for _ in range(5):
        sim.advance(0.2)
        vel = (sim.base_rotation @ sim.x[L.V][0:3])[:2]
        speed = float(np.linalg.norm(vel))
        f = sim.friction_forces.sum(axis=0)
        ratio = float(np.linalg.norm(f)) / sim.support_forces.sum()
        assert ratio == pytest.approx(stribeck(row, speed) + row[4] * speed, rel=0.02), (speed, ratio)
        assert math.degrees(math.atan2(vel[1], vel[0])) == pytest.approx(heading_deg, abs=0.1)  # no drift sideways
    assert 1.5 < speed < 3.0


def _full_slew(level: str, heading: float, duration: float, model=None):
    """Full swing lever (10 V) on the outriggers, empty hook, ``level`` friction on every
    support, the carrier parked at ``heading``: (base yaw (rad) at each 0.05 s, times)."""
    sim = Simulator(model or reference().with_friction(*FRICTION_LEVELS[level]))
    sim.reset(payload=0.0, elevation=45 * DEG, telescope=12.0, rope=2.0, yaw=heading, drive="hydraulic")
    yaw0 = sim.base_rpy[2]
    sim.command_valves([10.0, 0.0, 0.0, 0.0])
    t, yaw = [], []
    while sim.t < duration - 1e-9:
        assert sim.advance(0.05) == 0
        t.append(sim.t)
        yaw.append(_yaw(sim, yaw0))
    return np.array(yaw), np.array(t)


def test_the_same_slew_yaws_the_base_alike_at_heading_0_and_45():
    """A full-lever slew at low friction slides the base round (the swing drive's relief
    torque, about 120 kN m, exceeds what the pads hold, about 70 kN m): by the same angle with
    the carrier parked at 0 and at 45 degrees (the per-axis law: 5.9 and 10.3 degrees)."""
    a, _ = _full_slew("low", 0.0, 5.0)
    b, _ = _full_slew("low", 45 * DEG, 5.0)
    assert abs(a[-1]) > 5 * DEG, f"the base should slide round: {math.degrees(a[-1]):.3f} deg"
    assert b[-1] == pytest.approx(a[-1], rel=1e-3), (math.degrees(a[-1]), math.degrees(b[-1]))
    assert np.max(np.abs(b - a)) < 1e-3 * np.max(np.abs(a))


def _pad_radius(model) -> float:
    """Largest distance (m) of an outrigger pad from the pads' centroid (frame 6)."""
    p = np.array([s.position[:2] for s in model.supports if s.kind == "outrigger"])
    return float(np.linalg.norm(p - p.mean(axis=0), axis=1).max())


@pytest.mark.parametrize("level", ["high", "medium", "low"])
def test_sustained_full_slewing_yaws_the_base_elastically_or_slides_then_holds(level):
    """20 s of full-lever slewing on the outriggers (about 30 deg/s, 1.7 turns).

    High friction: the pads hold (0.9 x 204 kN x 4.2 m = 770 kN m against the swing drive's
    120 kN m relief torque), the base yaws only by the pads' elastic deflection, well within
    the 1 mm pre-sliding deflection at mu_s over 4.2 m (0.014 deg; the tyre-soft pads gave
    0.06 deg and wandered by 0.016 deg in the last 10 s). Medium and low friction: the relief
    torque exceeds what the pads hold (85 and 70 kN m), the base slides round while the upper
    accelerates and then holds: no creep once the torque is within the Coulomb limit."""
    model = reference().with_friction(*FRICTION_LEVELS[level])
    yaw, t = _full_slew(level, 0.0, 20.0, model)
    pad = model.supports[0].friction
    elastic = pad.mu_s / pad.sigma_0 / _pad_radius(model)  # rad, full pre-sliding deflection
    late = np.ptp(yaw[t >= 10.0])  # the last 10 s, at full slewing speed
    if level == "high":
        assert np.max(np.abs(yaw)) < 0.5 * elastic, f"max yaw {math.degrees(np.max(np.abs(yaw))):.4f} deg"
        assert late < 0.2 * elastic, f"the base yaws by {math.degrees(late):.5f} deg in the last 10 s"
    else:
        assert abs(yaw[-1]) > 1.0 * DEG, f"the base should slide: {math.degrees(yaw[-1]):.4f} deg"
        # within a few thousandths of a degree (the swing torque's peaks of 20-40 kN m pass the
        # low friction's Coulomb limit, 0.03 x 204 kN x 4.2 m = 26 kN m, now and then); the
        # tyre-soft pads with the per-axis law wandered by 0.035 and 0.040 deg
        assert late < 0.005 * DEG, f"the base wanders by {math.degrees(late):.5f} deg in the last 10 s"


@pytest.mark.parametrize("level", ["high", "medium", "low"])
def test_a_landing_support_carries_no_more_than_mu_s(level, monkeypatch):
    """Case 1B with ``level`` friction on every support: the ground under a fails, the load is
    dropped once the tilt passes 15 deg and the crane rolls back onto its supports, which land
    while the base slides. At every physics step no support's friction exceeds (mu_s +
    sigma_2 |v|) F_n (the per-axis law with its relaxed bristles: 1.8 mu_s F_n at high, 22 x at
    medium, 43 x at low friction)."""
    model = reference().with_friction(*FRICTION_LEVELS[level])
    monkeypatch.setattr(scenarios, "_simulator", lambda m=None: Simulator(model))
    sc = scenarios.GroundFailureCase()
    sim = scenarios.start_case1(sc)
    sim.command_valves((0.0, 0.0, 0.0, 0.0))
    row = sim.params.lugre[:8, 0]
    dropped = None
    landings = 0
    was = sim.support_forces > 0
    worst = 0.0
    for _ in range(int(round(sc.duration / sim.dt))):
        assert sim.advance(sim.dt) == 0
        fn = sim.support_forces
        on = fn > 0
        if dropped is not None:
            landings += int(np.sum(on & ~was))
        was = on
        ff = np.linalg.norm(sim.friction_forces[:8], axis=1)
        speed = np.linalg.norm(sim.work.cvel[:8, :2], axis=1)
        limit = (row[:, 0] + row[:, 4] * speed) * fn
        assert np.all(ff[on] <= limit[on] * (1.0 + 1e-9) + 1e-9), (sim.t, ff / np.maximum(fn, 1e-300) / row[:, 0])
        worst = max(worst, float(np.max(np.where(on, ff / np.maximum(fn, 1e-300) / row[:, 0], 0.0))))
        if dropped is None and sim.tilt > sc.drop_tilt_deg * DEG:
            sim.drop_load()
            dropped = sim.t
    assert dropped is not None and landings >= 2, (dropped, landings)
    assert sim.tilt < 5 * DEG  # rolled back
    assert worst > 0.9, f"the supports should slide (peak |F_f| / mu_s F_n {worst:.3f})"


# --------------------------------------------------------------------------- the pads
def test_pads_deflect_about_1_mm_before_sliding_with_the_papers_damping_ratio():
    """Reference sheet: pads sigma_0 = mu_s / 1 mm, sigma_1 scaled with sqrt(sigma_0) (the
    paper's bristle damping ratio zeta = sigma_1 sqrt(g) / (2 sqrt(sigma_0)) for a mass on its
    own friction), the same mu_s, mu_c, sigma_2, v_s as the tyres; changing the friction
    levels keeps the bristle stiffness."""
    m = reference()
    pad, tyre = m.supports[0].friction, m.supports[4].friction
    assert all(s.friction == pad for s in m.supports[:4]) and all(s.friction == tyre for s in m.supports[4:])
    assert tyre == LuGre()
    assert pad.mu_s / pad.sigma_0 == pytest.approx(1.0e-3, rel=1e-12)
    assert tyre.mu_s / tyre.sigma_0 == pytest.approx(22.5e-3)

    def zeta(lg):
        return lg.sigma_1 * math.sqrt(9.81) / (2.0 * math.sqrt(lg.sigma_0))

    assert zeta(pad) == pytest.approx(zeta(tyre), rel=1e-12)
    for f in ("mu_s", "mu_c", "sigma_2", "v_s"):
        assert getattr(pad, f) == getattr(tyre, f)
    low = m.with_friction(0.08, 0.03)
    assert low.supports[0].friction.sigma_0 == pad.sigma_0 and low.supports[0].friction.mu_s == 0.08
    np.testing.assert_array_equal(Simulator(m).params.lugre[0, 0], _row(pad))


@pytest.mark.parametrize(
    ("level", "mode", "slope_deg"),
    [("medium", "outriggers", None), ("high", "outriggers", 10.0), ("low", "wheels", None)],
)
def test_standing_on_a_slope_within_the_coulomb_limit_the_base_never_creeps(level, mode, slope_deg):
    """Settled on a slope (downhill 0.3 rad from world x; 0.9 of the Coulomb angle atan(mu_c)
    unless given), every loaded support's bristle carries the same share, z = tan(slope) /
    sigma_0 pointing downhill (statics, isotropic form), and over 30 s the supports do not
    move by a micrometre nor the base yaw."""
    mu_s, mu_c = FRICTION_LEVELS[level]
    s = 0.9 * math.atan(mu_c) if slope_deg is None else slope_deg * DEG
    model = reference().with_friction(mu_s, mu_c).replace(gravity=Gravity(slope=s, downhill=0.3))
    sim = Simulator(model)
    if mode == "outriggers":
        sim.reset(payload=1000.0, elevation=45 * DEG, telescope=12.0, rope=3.0, swing=1.0)
    else:  # on its wheels the crane stands over the side only with the boom high and empty
        sim.reset(payload=0.0, mode=mode, elevation=78 * DEG, telescope=9.5, rope=2.0, swing=1.0)
    assert sim.settled
    idx = np.arange(4) if mode == "outriggers" else np.arange(4, 8)
    loaded = idx[sim.support_forces[idx] > 0]
    z = sim.x[L.Z].reshape(L.NC, 2)[loaded]
    lg = model.supports[int(loaded[0])].friction
    # the friction carries the weight's downhill part: |z| = tan(slope) / sigma_0 along downhill
    np.testing.assert_allclose(
        z, np.tile(math.tan(s) / lg.sigma_0 * np.array([math.cos(0.3), math.sin(0.3)]), (len(loaded), 1)), rtol=1e-3
    )
    assert np.linalg.norm(z, axis=1).max() < lg.mu_s / lg.sigma_0
    p0 = sim.contact_points[loaded, :2].copy()
    yaw0 = sim.base_rpy[2]
    sim.advance(30.0)
    creep = np.linalg.norm(sim.contact_points[loaded, :2] - p0, axis=1).max()
    assert creep < 1e-6, f"the supports crept {creep * 1e6:.3f} um in 30 s"
    assert abs(_yaw(sim, yaw0)) < 1e-7


def test_a_frictionless_crane_on_a_slope_is_refused_as_sliding():
    """``CraneModel.friction=False`` (every LuGre force zero) on a 1 deg site slope: nothing holds
    the slope's horizontal load, so ``reset`` raises ``SlidingSlope`` naming why (it set the
    bristles to the load over sum(sigma_0 F_n) = 0, an infinite start, and the env refused its
    ranges as "a start that is not finite"); on level ground the frictionless crane settles."""
    from crane_env.physics.statics import SlidingSlope

    frictionless = reference().replace(friction=False)
    sim = Simulator(frictionless.replace(gravity=Gravity(slope=math.radians(1.0))))
    with pytest.raises(SlidingSlope, match="no friction"):
        sim.reset(payload=1000.0)
    level = Simulator(frictionless)
    level.reset(payload=1000.0)
    assert level.settled and np.all(np.isfinite(level.measures))
