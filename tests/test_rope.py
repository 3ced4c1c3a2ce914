"""The rope's spherical joint (no configuration is singular) and the step's energy check.

Issue 13, item 1: with the rope as three revolute joints (an Euler chart) an empty hook pumped
by the slew reached the chart's lock (the rope along the luff axis); the angle rates then passed
thousands of rad/s within one control step and the energy jumped by 1e11 to 1e34 J, some
episodes ending as an ordinary overturn. The rope is now a unit quaternion (dynamics.py), and a
control call that creates energy ends with STATUS_ENERGY (integrator.energy_check), reported
by the env as ``info["sim_error"]``.
"""

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest
from oracles import naive

import crane_env  # noqa: F401
from crane_env.physics import Simulator, pack, reference
from crane_env.physics import state as L
from crane_env.physics.dynamics import crba, kinematics, make_work, rope_quaternion, spatial_inertias
from crane_env.physics.integrator import ENERGY_SPEED, energy_check, integrate_q, system_energy
from crane_env.physics.measures import sway_angles
from crane_env.physics.model import ROPE_CHART_ROTATION, IdealDrive, LoadContact
from crane_env.physics.rotations import axis_angle, rot_to_quat

DEG = math.pi / 180
#: a rope angular velocity no physical motion of the hook reaches here (rad/s): 30 m/s on the
#: shortest rope (1 m); the pumped sway stays below 7 rad/s
RATE_BOUND = 30.0


def _sway_out_rate(sim: Simulator, w, h: float = 1e-6) -> float:
    """d/dt of the out-of-plane sway (rad/s) at the present velocity (central difference of
    ``measures.sway_angles`` along ``integrate_q``)."""
    s = []
    for sign in (1.0, -1.0):
        x = sim.x.copy()
        integrate_q(x, sign * h)
        kinematics(sim.params, x[L.Q], w)
        s.append(sway_angles(sim.params, w)[1])
    return (s[0] - s[1]) / (2 * h)


def _pumped_episode(seed: int, period: float, sign: float, duration: float = 30.0):
    """CraneRecover-v0 with default kwargs (and ``control_period``): release the load at the
    first step, then slew at full lever (bang-bang) in phase (``sign`` +1) or against it (-1)
    with the out-of-plane sway rate. Returns (outcome, largest rope rate rad/s, largest energy
    rise over the start J, largest created / tolerance of a control step, sim_error)."""
    env = gym.make("CraneRecover-v0", control_period=period).unwrapped
    env.reset(seed=seed)
    sim = env.sim
    w = make_work()
    e0 = sim.energy()
    rate = rise = ratio = 0.0
    outcome, error = "time limit", ""
    for k in range(int(round(duration / period))):
        a = np.zeros(5)
        a[4] = 1.0 if k == 0 else -1.0  # release at the first step
        a[0] = sign * math.copysign(1.0, _sway_out_rate(sim, w))
        _, _, terminated, _, info = env.step(a)
        rate = max(rate, float(np.abs(sim.x[L.V_ROPE]).max()))
        rise = max(rise, sim.energy() - e0)
        created, tol = sim.energy_balance
        ratio = max(ratio, created / tol)
        if terminated:
            error = info["sim_error"]
            outcome = "sim_error" if error else "overturn" if info["overturned"] else "other"
            break
    env.close()
    return outcome, rate, rise, ratio, error


@pytest.mark.parametrize(
    "period, sign, seeds",
    [(0.1, 1.0, range(4)), (0.1, -1.0, range(10)), (1.0, 1.0, range(8)), (1.0, -1.0, range(10))],
)
def test_slew_pumping_an_empty_hook_stays_physical(period, sign, seeds):
    """The issue's adversarial case: no rope rate beyond a physical bound, no energy created,
    every episode ending as the physics says (an overturn, the time limit), none with
    exploded energy. (On the three-angle rope, commit 8ddb1e9, against the sway: seed 8 of
    period 0.1 ended as an overturn after an energy rise of 3.6e8 J; seeds 4 and 9 of period
    1.0 reached rope rates of 1.6e10 and 3.9e8 rad/s, 2e41 and 2e35 J, before the mass matrix
    went singular.)"""
    for seed in seeds:
        outcome, rate, rise, ratio, error = _pumped_episode(seed, period, sign)
        label = f"seed {seed}, period {period}, sign {sign}: {outcome} {error}"
        assert outcome in ("time limit", "overturn"), label
        assert rate < RATE_BOUND, f"{label}: rope rate {rate:.3g} rad/s"
        assert ratio < 0.5, f"{label}: a control step created {ratio:.2f} of the tolerated energy"
        # what the pump can put in over 30 s (about 2 MJ) and an overturn releases, not 1e8 J
        assert rise < 5e6, f"{label}: the energy rose by {rise:.3g} J"


def _conservative_model():
    """The reference crane without dissipation (as tests/test_integrator.py): no support, load
    or servo damping, no friction; the ideal drive an undamped spring on q7, q8, q9, q13."""
    base = reference()
    return base.replace(
        friction=False,
        supports=tuple(dataclasses.replace(s, c=0.0) for s in base.supports),
        load_contact=LoadContact(k=base.load_contact.k, c=0.0, friction=base.load_contact.friction),
        ideal_drive=IdealDrive(kp=base.ideal_drive.kp, kd=(0.0, 0.0, 0.0, 0.0)),
    )


def _servo_energy(sim: Simulator) -> float:
    """The undamped servo springs' potential, J (see tests/test_integrator.py)."""
    d = sim.drive
    kp = np.array(sim.model.ideal_drive.kp)
    qs = d[L.DRIVE_QREF] + d[L.DRIVE_TAUFF] / kp
    q = sim.x[list(L.Q_DRIVEN)]
    u = 0.5 * kp * (q - qs) ** 2
    if q[3] <= qs[3]:
        u[3] = 0.0
    return float(u.sum())


def test_mass_matrix_is_regular_with_the_rope_along_the_luff_axis():
    """The old chart's lock (the rope horizontal along the luff axis, either way) and the
    paper's (the rope along the boom): M stays symmetric positive definite."""
    prm, w = pack(reference()), make_work()
    q = np.zeros(L.NQ)
    q[3] = 1.0
    q[L.Q_ARM] = (0.3, math.pi / 2 + 50 * DEG, 12.0)
    q[L.Q_HOIST] = 4.0
    for angles, pre in (((0.0, 0.0, 0.0), ROPE_CHART_ROTATION), ((0.0, math.pi, 0.7), ROPE_CHART_ROTATION)):
        q[L.Q_ROPE] = rope_quaternion(*angles, pre)
        kinematics(prm, q, w)
        zl = w.R[1][:, 2]  # the luff axis
        assert abs(abs(w.R[6][:, 2] @ zl) - 1.0) < 1e-12  # the rope lies along it
        spatial_inertias(prm, 0.0, w)
        crba(w)
        M = w.M[:13, :13]
        assert np.linalg.eigvalsh(M).min() > 1.0  # regular (crba writes M symmetric by construction)
    q[L.Q_ROPE] = rope_quaternion(0.0, 0.0, 0.4, 0.0)  # the paper's lock: along the boom
    kinematics(prm, q, w)
    spatial_inertias(prm, 0.0, w)
    crba(w)
    assert np.linalg.eigvalsh(w.M[:13, :13]).min() > 1.0


def test_rope_sweeping_through_the_old_singular_configuration_conserves_energy():
    """An empty hook, its rope horizontal 5 deg before the luff axis and sweeping about the
    vertical at 2 rad/s, passes within 0.2 deg of the old chart's lock (the rope along the luff
    axis; on the three-angle rope of commit 8ddb1e9 this state went singular after 0.09 s with
    the energy at 1e45 J), then swings down and around for 4 s. The motion stays regular (rope
    rates bounded) and, without friction or damping, the energy (kinetic, gravity, contact and
    servo springs) stays within 20 J of its start (the kinetic energy exchanged is 23 kJ)."""
    sim = Simulator(_conservative_model())
    sim.reset(swing=0.0, elevation=60 * DEG, telescope=9.5, rope=3.0, payload=0.0)
    assert sim.settled
    w = sim.work
    up = np.array([0.0, 0.0, 1.0])
    zl = w.R[1][:, 2] - (w.R[1][:, 2] @ up) * up
    zl /= np.linalg.norm(zl)  # the luff axis (horizontal)
    d = axis_angle(up, -5 * DEG) @ zl  # the rope: horizontal, 5 deg before it
    x12 = np.cross(up, d)
    R12 = np.column_stack([x12, np.cross(d, x12), d])
    sim.x[L.Q_ROPE] = rot_to_quat(w.R[3].T @ R12)
    sim.x[L.V_ROPE] = R12.T @ (2.0 * up)  # the rope frame's angular velocity in its own axes
    sim._refresh()
    e0 = sim.energy() + _servo_energy(sim)
    closest, rate, drift = math.pi, 0.0, 0.0
    for _ in range(int(4.0 / sim.dt)):
        assert sim.advance(sim.dt) == 0
        z12 = sim.work.R[6][:, 2]
        closest = min(closest, math.acos(min(1.0, abs(float(z12 @ sim.work.R[1][:, 2])))))
        rate = max(rate, float(np.abs(sim.x[L.V_ROPE]).max()))
        drift = max(drift, abs(sim.energy() + _servo_energy(sim) - e0))
    assert closest < 0.3 * DEG, f"the rope came only within {closest / DEG:.2f} deg of the luff axis"
    assert rate < 5.0, f"rope rate {rate:.3g} rad/s"
    assert sim.tilt < 0.5 * DEG  # no support lifted (a contact event would dissipate)
    assert drift < 20.0, f"energy drift {drift:.3g} J"


@pytest.mark.parametrize(
    "pose",
    [
        dict(swing=0.3, elevation=0.7, telescope=12.0, rope=5.0, payload=2000.0),
        dict(swing=-2.0, elevation=78 * DEG, telescope=19.0, rope=10.0, payload=0.0),
        dict(swing=math.pi, elevation=10 * DEG, telescope=9.5, rope=2.0, payload=500.0),
    ],
)
def test_paper_rope_angles_of_a_hanging_load(pose):
    """A hanging load reports the paper's q10..q12 as before: the plumb rope's angles in
    Table 1's chart (``naive.hanging_angles``), the hook spin of the simulator's chart 0, and
    the paper's chain through them reproduces the hook pose."""
    sim = Simulator()
    sim.reset(**pose)
    q = sim.q
    q10, q11 = naive.hanging_angles(q)
    assert (q[9], q[10]) == pytest.approx((q10, q11), abs=1e-9)
    assert sim.rope_angles[2] == pytest.approx(0.0, abs=1e-12)
    T13 = naive.paper_fk(q)[13]
    np.testing.assert_allclose(T13[:3, 3], sim.hook_position, atol=1e-9)
    np.testing.assert_allclose(T13[:3, :3], sim.work.R[7], atol=1e-9)
    np.testing.assert_allclose(sim.sway, 0.0, atol=1e-3)  # plumb (the settled base tilts a little)
    if pose["payload"] == 2000.0:  # the value the three-angle rope reported (commit 8ddb1e9)
        np.testing.assert_allclose(q[9:12], [-3.14150003, 2.26957844, 1.57085591], atol=1e-8)


def test_rope_angles_round_trip_and_set_the_quaternion():
    sim = Simulator()
    sim.reset(swing=0.5, elevation=50 * DEG, telescope=12.0, rope=4.0, settle=False)
    for a in ((2.0, 1.4, 0.3), (-0.4, 2.9, -2.5), (1.0, 0.2, 3.0)):
        sim.rope_angles = a
        np.testing.assert_allclose(sim.rope_angles, a, atol=1e-12)
        assert np.linalg.norm(sim.x[L.Q_ROPE]) == pytest.approx(1.0, abs=1e-15)
    with pytest.raises(ValueError):
        sim.rope_angles = (0.0, math.nan, 0.0)


def test_energy_check_fires_on_injected_energy():
    """The balance rule: energy added to the state within a call (here: a rope rate of 3 rad/s
    on an empty hook on 5 m, about 90 kJ) is energy no drive put in."""
    sim = Simulator()
    sim.reset(swing=0.3, elevation=40 * DEG, telescope=14.0, rope=5.0, payload=0.0, drive="hydraulic")
    args = (sim.params, sim.cfg, sim.x, sim.drive, sim.work)
    kin0, pot0 = system_energy(*args)
    sim.work.energy[:2] = 0.0  # no drive work
    assert energy_check(*args, kin0, pot0) == L.STATUS_OK
    sim.x[L.V_ROPE] = (3.0, 0.0, 0.0)
    assert energy_check(*args, kin0, pot0) == L.STATUS_ENERGY
    created, tol = sim.energy_balance
    assert created > 5e4 and 1e3 <= tol < 0.2 * created


def test_a_state_with_a_huge_rope_rate_ends_the_call_and_the_episode():
    """The bound rule: a kinetic energy no motion of the machine reaches (the hook spinning
    about its rope at 2000 rad/s, 1e8 J, which nothing here can drive) ends the control call
    with STATUS_ENERGY, and the env's episode with ``info["sim_error"]``, not as an overturn.
    (Left to run, such a spin turns 3.3 rad a physics step and its explicit gyroscopic terms
    diverge within 40 steps: with the default 0.1 s period the state has then flung the crane
    over and the episode ends with the "singular mass matrix" error: a sim_error too, the
    env's ``overturned`` flag telling what the state shows.)"""
    spin = (0.0, 0.0, 2000.0)  # about z12, the rope
    sim = Simulator()
    sim.reset(swing=0.3, elevation=40 * DEG, telescope=14.0, rope=5.0, payload=0.0, drive="hydraulic")
    assert sim.advance(0.1) == L.STATUS_OK
    sim.x[L.V_ROPE] = spin
    m = sim.model.total_mass_empty
    assert 0.5 * 50.0 * spin[2] ** 2 > 0.5 * m * ENERGY_SPEED**2  # the hook's 50 kg m^2
    assert sim.advance(sim.dt) == L.STATUS_ENERGY == sim.status
    assert sim.advance(0.1) == L.STATUS_ENERGY  # further calls do nothing
    assert sim.energy_balance[0] < 1.0  # no energy was created in the step: the bound fired

    for period, errors in ((1 / 600, ("energy created",)), (0.1, ("energy created", "singular mass matrix"))):
        env = gym.make("CraneRecover-v0", control_period=period)
        env.reset(seed=3)
        env.unwrapped.sim.x[L.V_ROPE] = spin
        _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        assert terminated and not truncated
        assert info["sim_error"].startswith(errors), (period, info["sim_error"])
        if period < 0.01:
            assert not info["overturned"]
        env.close()


def _stiff_pads():
    """The reference crane on pads and tyres 100 times as stiff: a suspension point that hardly
    moves (on the reference pads the rocking base lowers the sway frequency by 0.1-0.13 % with
    2-3 t on the hook)."""
    ref = reference()
    return ref.replace(supports=tuple(dataclasses.replace(s, k=100.0 * s.k) for s in ref.supports))


@pytest.mark.parametrize("plane", [0, 1], ids=["in-plane", "out-of-plane"])
@pytest.mark.parametrize(
    "pose",
    [
        dict(elevation=40 * DEG, telescope=12.0, rope=5.0, payload=0.0),
        dict(elevation=60 * DEG, telescope=12.0, rope=5.0, payload=3000.0),
        dict(elevation=70 * DEG, telescope=15.0, rope=10.0, payload=1000.0),
        dict(elevation=50 * DEG, telescope=10.0, rope=2.0, payload=2000.0),
    ],
    ids=["5m-empty", "5m-3t", "10m-1t", "2m-2t"],
)
def test_load_sway_frequency_is_the_compound_pendulum(pose, plane):
    """Small sway (0.02 rad) of the hanging load, in and out of the luffing plane: the
    frequency is the compound pendulum's, w^2 = m g L / (m L^2 + I), m the hook block and the
    payload (a point mass at the frame-13 origin, the hook's CoG), I the hook's inertia (50 kg
    m^2, Table 2's "clamming device"), L the rope (hook to boom tip). Measured (this test's
    ``w / w0 - 1``, from the upward zero crossings over 30 s): -0.004 % to -0.038 % (the
    amplitude's own correction, -theta^2/16, is -0.0025 %); leaving out I moves the empty hook
    on 5 m by 0.13 %. The rope and the pads' damping hardly take energy: the amplitude holds
    within 0.5 % (measured: at most 0.20 % over the 30 s)."""
    sim = Simulator(_stiff_pads())
    sim.reset(swing=math.pi, **pose)
    length = float(np.linalg.norm(sim.hook_position - sim.boom_tip))
    assert length == pytest.approx(pose["rope"], rel=1e-3)
    angles = sim.rope_angles.copy()
    angles[plane] += 0.02
    sim.rope_angles = angles
    n = 3000
    ts, s = np.empty(n), np.empty(n)
    for i in range(n):
        sim.advance(0.01)
        ts[i], s[i] = sim.t, sim.sway[plane]
        assert sim.load_ground_force == 0.0  # the load hangs free
    x = s - s.mean()
    up = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    tc = ts[up] - x[up] * (ts[up + 1] - ts[up]) / (x[up + 1] - x[up])
    w = 2 * math.pi * (len(tc) - 1) / (tc[-1] - tc[0])
    hook = sim.model.geometry.body(13)
    m, inertia = hook.mass + pose["payload"], float(np.asarray(hook.inertia, dtype=float).flat[0])
    g = sim.model.gravity.g
    w0 = math.sqrt(m * g * length / (m * length**2 + inertia))
    assert w == pytest.approx(w0, rel=1e-3), f"sway {w:.5f} rad/s against {w0:.5f}"
    first, last = np.abs(x[: n // 3]).max(), np.abs(x[-n // 3 :]).max()
    assert last == pytest.approx(first, rel=5e-3)
