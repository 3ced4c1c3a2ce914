"""A second crane, built from the reference one through the public constructors, runs with no
code change: the static checks, the machine's numbers, every scripted operator and the
load-moment limiter on both envs, and gymnasium's env checker.

The crane: every length x1.2 (DH rows, the base row, the bodies' centres of mass, the support
positions, the telescope and rope ranges, the hydraulic cylinders' geometry), every mass x1.5
with the inertias x1.5 x 1.2^2 (I ~ m L^2), the supports stiffer in proportion (k, c x1.5), the
actuators and pumps sized up to carry it (areas and displacements x1.5, flow and power x1.5),
and another support layout: outriggers 20 % wider apart and 0.4 m further forward, the front
wheels 0.5 m further forward, the rear wheels on a wider track.

The envs' scenario sampler draws from the default ranges carried over to this crane
(``ScenarioRanges.for_model``) and checks the hook height with this crane's kinematics: the
tests that go through it (a seeded reset, check_env) run on it as they do on the reference.
The operator tests replay an explicit Scenario valid for this crane, so they bypass it.
"""

from __future__ import annotations

import math
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401
from agents.scripted import SCRIPTED, LiftOperator, LoadMomentLimiter, StopOnTilt
from crane_env.envs.scenario import FRICTION_LEVELS, LiftScenario, Scenario
from crane_env.physics import Simulator, reference
from crane_env.physics.hydraulics import Actuator, BoomCylinderGeometry, Hydraulics
from crane_env.physics.model import Body, CraneGeometry, CraneModel, DHRow, IdealDrive, LoadContact, Support

DEG = math.pi / 180.0


def scaled_crane(base: CraneModel | None = None, length: float = 1.2, mass: float = 1.5) -> CraneModel:
    """The crane of this module's docstring, from ``base`` (the reference crane by default)."""
    m = base or reference()
    geo = m.geometry
    L, M = length, mass
    rows = tuple(DHRow(r.theta, r.d * L, r.a * L, r.alpha, r.joint) for r in geo.rows)
    base_row = DHRow(geo.base_row.theta, geo.base_row.d * L, geo.base_row.a * L, geo.base_row.alpha)
    bodies = tuple(
        Body(b.name, b.frame, b.mass * M, tuple(c * L for c in b.com), np.array(b.inertia) * M * L * L)
        for b in geo.bodies
    )
    geometry = CraneGeometry(
        rows=rows,
        bodies=bodies,
        base_row=base_row,
        telescope_range=tuple(t * L for t in geo.telescope_range),
        elevation_range_deg=geo.elevation_range_deg,
        rope_range=tuple(r * L for r in geo.rope_range),
        max_payload=geo.max_payload * M,
        stop_boom=tuple(v * M * L * L for v in geo.stop_boom),
        stop_telescope=tuple(v * M for v in geo.stop_telescope),
        stop_rope=tuple(v * M for v in geo.stop_rope),
    )

    def place(s: Support) -> tuple[float, float, float]:
        x, y, z = (c * L for c in s.position)
        if s.kind == "outrigger":
            return (x + 0.4, 1.2 * y, z)  # wider apart and further forward
        if x > 0:
            return (x + 0.5, y, z)  # front wheels further forward
        return (x, 1.25 * y, z)  # rear wheels on a wider track

    supports = tuple(
        Support(
            name=s.name,
            label=s.label,
            kind=s.kind,
            position=place(s),
            k=s.k * M,
            c=s.c * M,
            pad_area=s.pad_area * L * L,
            friction=s.friction,
        )
        for s in m.supports
    )
    h = m.hydraulics

    def cylinder(a: Actuator) -> Actuator:
        return Actuator("cylinder", a.A1 * M, a.A2 * M, a.stroke * L, a.gear, a.hose)

    def motor(a: Actuator) -> Actuator:
        return Actuator("motor", a.A1 * M, a.A2 * M, a.stroke, a.gear, a.hose)

    g = h.boom_geometry
    hydraulics = Hydraulics(
        **{
            **h.__dict__,
            "q_max": h.q_max * M,
            "power": h.power * M,
            "swing": motor(h.swing),
            "winch": motor(h.winch),
            "boom": cylinder(h.boom),
            "telescope": cylinder(h.telescope),
            "boom_geometry": BoomCylinderGeometry(
                cabin_eye=(g.cabin_eye[0] * L, g.cabin_eye[1] * L), along=g.along * L, below=g.below * L
            ),
            "telescope_retracted": h.telescope_retracted * L,
            "drum_inertia": h.drum_inertia * M,
            "rope_k": h.rope_k * M,
            "rope_c": h.rope_c * M,
        }
    )
    rot = M * L * L
    return CraneModel(
        geometry=geometry,
        supports=supports,
        grounds=m.grounds,
        gravity=m.gravity,
        load_contact=LoadContact(k=m.load_contact.k * M, c=m.load_contact.c * M, friction=m.load_contact.friction),
        tip_contact=LoadContact(k=m.tip_contact.k * M, c=m.tip_contact.c * M, friction=m.tip_contact.friction),
        ideal_drive=IdealDrive(
            kp=tuple(k * f for k, f in zip(m.ideal_drive.kp, (rot, rot, M, M), strict=True)),
            kd=tuple(k * f for k, f in zip(m.ideal_drive.kd, (rot, rot, M, M), strict=True)),
        ),
        dt=m.dt,
        friction=m.friction,
        hydraulics=hydraulics,
    )


@pytest.fixture(scope="module")
def crane() -> CraneModel:
    return scaled_crane()


# a pose over the left side, the boom at mid-length and elevation, 3 t on a 4 m rope
SIDE = dict(swing=-90 * DEG, elevation=45 * DEG, telescope=16.0, rope=4.0)


def test_it_is_another_crane_with_its_own_numbers(crane):
    ref = reference()
    assert crane.boom_foot.radius == pytest.approx(1.2 * ref.boom_foot.radius, rel=1e-12)
    assert crane.boom_foot.height == pytest.approx(1.2 * ref.boom_foot.height, rel=1e-12)
    # the outriggers 1.2 x 5.8 m long (unchanged in proportion), 1.2 x 1.2 x 6 m wide
    assert crane.support_inradius() == pytest.approx(0.5 * 1.2 * 5.8, rel=1e-12)
    # a trapezoid: narrower in front (the reference's half-track, 1.4 m since the sheet's second
    # revision, times 1.2 and the rear's 1.25)
    assert crane.support_inradius("wheel") < 1.2 * ref.supports[4].position[1] * 1.25
    assert crane.total_mass_empty == pytest.approx(1.5 * ref.total_mass_empty, rel=1e-12)
    assert crane.wheel_gap == pytest.approx(1.2 * ref.wheel_gap, rel=1e-12)
    # the telescope's speed: 1.5 x the flow into 1.5 x the area
    assert crane.drive_speeds().telescope == pytest.approx(ref.drive_speeds().telescope, rel=1e-12)
    sim = Simulator(crane)
    for radius, tel in ((6.0, 11.4), (12.0, 16.0), (20.0, 22.8)):
        el = crane.elevation_for_radius(radius, tel)
        sim.reset(swing=0.4, elevation=el, telescope=tel, rope=3.0, settle=False)
        tip, a = sim.boom_tip, sim.x[0:3]
        assert math.hypot(tip[0] - a[0], tip[1] - a[1]) == pytest.approx(radius, abs=1e-9)
        np.testing.assert_array_equal(crane.hook_position(0.4, el, tel, 3.0), sim.hook_position)
        np.testing.assert_allclose(sim.hook_position, tip - np.array([0.0, 0.0, 3.0]), atol=1e-12)  # plumb


def test_static_checks(crane):
    sim = Simulator(crane)
    sim.reset(**SIDE, payload=3000.0)
    assert sim.settled, "the crane must stand on its outriggers with 3 t over the side"
    assert sim.tilt < 1 * DEG
    assert np.all(sim.support_forces[:4] > 0.0) and np.all(sim.support_forces[4:] == 0.0)
    lim = sim.static_payload_limit(SIDE["swing"], SIDE["elevation"], SIDE["telescope"], SIDE["rope"])
    assert math.isfinite(lim) and lim > 3000.0
    ref_lim = Simulator().static_payload_limit(SIDE["swing"], SIDE["elevation"], 16.0 / 1.2, SIDE["rope"])
    assert lim != pytest.approx(ref_lim, rel=0.05), "a different crane has a different load chart"
    on_wheels = sim.static_payload_limit(SIDE["swing"], SIDE["elevation"], SIDE["telescope"], 4.0, mode="wheels")
    assert 0.0 <= on_wheels < lim


def _scenario(crane: CraneModel, lift: bool) -> Scenario:
    """A scenario valid for this crane (3 t over the side; for Lift, the target 60 deg further
    round at another boom pose; for Recover, outrigger a failing at 1 s, the crane slewing)."""
    fr = (FRICTION_LEVELS["high"],) * 8
    if lift:
        pose = (SIDE["swing"] + 60 * DEG, 55 * DEG, 14.0, 6.0)
        target = tuple(float(v) for v in crane.hook_position(*pose))
        return LiftScenario(payload=3000.0, friction=fr, **SIDE, target=target, target_pose=pose)
    sc = Scenario(payload=3000.0, friction=fr, **SIDE)
    return replace(sc, failure_support=0, failure_time=1.0, initial_voltages=(4.0, 0.0, 0.0, 0.0))


def _run(env, policy, sc, steps: int = 15):
    obs, info = env.reset(options={"scenario": sc})
    assert info["tilt_deg"] < 1.0 and env.unwrapped.sim.settled
    for k in range(steps):
        a, _ = policy.predict(obs, episode_start=np.array([k == 0]))
        assert env.action_space.contains(a), a
        obs, r, term, trunc, info = env.step(a)
        assert np.all(np.isfinite(obs)) and math.isfinite(r)
        assert not info.get("sim_error"), info.get("sim_error")
        assert not trunc
        if term:
            break
    assert k == steps - 1 or info["overturned"], "only an overturn may end it early"
    return info


@pytest.mark.parametrize("name", sorted(SCRIPTED))
def test_every_scripted_operator_runs_on_it(crane, name):
    lift = name.startswith("lift")
    env = gym.make("CraneLift-v0" if lift else "CraneRecover-v0", model=crane)
    policy = SCRIPTED[name](env)
    assert policy.model is crane
    _run(env, policy, _scenario(crane, lift))
    env.close()


@pytest.mark.parametrize("env_id", ["CraneLift-v0", "CraneRecover-v0"])
def test_the_load_moment_limiter_runs_on_it(crane, env_id):
    env = gym.make(env_id, model=crane)
    inner = LiftOperator(env) if env_id == "CraneLift-v0" else StopOnTilt(env)
    limiter = LoadMomentLimiter(inner, env)
    assert limiter.inradius == crane.support_inradius() != reference().support_inradius()
    _run(env, limiter, _scenario(crane, env_id == "CraneLift-v0"))
    env.close()


def test_the_lift_operator_reads_this_crane_and_lifts_on_it(crane):
    env = gym.make("CraneLift-v0", model=crane)
    op = LiftOperator(env)
    assert op.boom_foot_offset == pytest.approx(crane.boom_foot.radius + op.radius_bias, rel=1e-15)
    assert op.telescope_range == crane.geometry.telescope_range
    assert op.speeds[2] == pytest.approx(op.reference_speeds[2], rel=1e-12)  # same telescope speed
    # and it does the lift: hoist, slew 60 deg, luff, lower, at the target within the time limit
    obs, _ = env.reset(options={"scenario": _scenario(crane, lift=True)})
    for k in range(600):
        a, _ = op.predict(obs, episode_start=np.array([k == 0]))
        obs, _, term, trunc, info = env.step(a)
        if term or trunc:
            break
    assert info["is_success"] and not info["overturned"], info
    env.close()


@pytest.mark.parametrize("env_id", ["CraneLift-v0", "CraneRecover-v0"])
def test_seeded_resets_draw_scenarios_for_this_crane(crane, env_id):
    env = gym.make(env_id, model=crane)
    env.action_space.seed(0)
    lo, hi = crane.geometry.telescope_range
    for seed in range(5):
        _, info = env.reset(seed=seed)
        sc = info["scenario"]
        assert lo <= sc.telescope <= hi
        # the hook hangs above the ground in the drawn pose
        assert crane.hook_position(sc.swing, sc.elevation, sc.telescope, sc.rope)[2] > 0.5
        obs, *_ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
    env.close()


@pytest.mark.parametrize("env_id", ["CraneLift-v0", "CraneRecover-v0"])
def test_gymnasium_check_env(crane, env_id):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id, model=crane)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()
