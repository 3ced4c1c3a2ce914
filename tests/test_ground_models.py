"""Ground models of the supports against their closed forms (``Ground``, contacts.py).

The ground surface under support i is a kinematic input (``shared/design/reference-crane.md``,
"Ground"; the paper's "Duhamel integral" and "Weibull distribution curve", "Development of the model"):

- settlement s_i(t): the Duhamel (hereditary) integral of the spring force F_i(t) with the creep
  kernel J(t) = c (1 - exp(-t / tau)),

      s(t) = integral_0^t (c / tau) exp(-(t - t') / tau) F(t') dt'            (S1)

  i.e. ds/dt = (c F - s) / tau, s(0) = 0; for a constant F: s = c F (1 - exp(-t / tau));
- failure from the failure time t_f on, a Weibull curve

      y_f(t) = -D (1 - exp(-((t - t_f) / lambda) ** kappa)),  t > t_f; 0 before  (W1)

  with t_f scheduled (``Ground.failing``) or the start of the first step whose pad pressure
  exceeds the bearing capacity;

and ``Simulator.ground_displacement`` = y = -s + y_f. The tests record these histories step by
step and compare them with (S1), evaluated independently in numpy from the recorded forces, and
with (W1). The force that drives the creep is the spring part k (y - z_P) of the pad's
Kelvin-Voigt force (``contacts.settlement_force``), reconstructed here from the outputs
(``ground_displacement`` and ``contact_points``): ``support_forces`` adds the damper part
c_d (y' - z_P'), which at t = 0 is -28 kN of 81 kN under the front outriggers (the creep rate
pulls the ground away under a pad at rest), and (S1) of that total misses s by 3 %.
SI units throughout.
"""

import math

import numpy as np

from crane_env.physics import Ground, Simulator, reference
from crane_env.physics import state as L

C_SOIL = 1.0e-7  # m/N, soft soil (Ground.soft_soil's default)
TAU = 2.0  # s
D, LAM, KAP = 0.3, 0.25, 1.7  # failure depth (m), scale (s), shape: none of them the defaults


def duhamel(t: np.ndarray, f: np.ndarray, compliance: float, tau: float) -> np.ndarray:
    """(S1) of the force samples f (n, m) at the times t (n,), from s(t_0) = 0: f linear
    between the samples, each interval's kernel integral taken exactly,

        s_{j+1} = s_j e + c (w0 f_j + w1 f_{j+1}),  e = exp(-h / tau), a = h / tau,
        w1 = 1 - (1 - e) / a,  w0 = (1 - e) - w1,

    (the quadrature's own error, c h^2 f'' / 12 a step, is far below the simulator's)."""
    s = np.zeros_like(f)
    for j in range(len(t) - 1):
        a = (t[j + 1] - t[j]) / tau
        e = math.exp(-a)
        w1 = 1.0 - (1.0 - e) / a
        w0 = (1.0 - e) - w1
        s[j + 1] = s[j] * e + compliance * (w0 * f[j] + w1 * f[j + 1])
    return s


def weibull(t: np.ndarray, tf: float, depth: float, scale: float, shape: float) -> np.ndarray:
    """(W1) at the times t."""
    u = np.clip((t - tf) / scale, 0.0, None)
    return np.where(t > tf, depth * np.expm1(-(u**shape)), 0.0)


def _settlement_history(dt: float):
    """Soft soil under all eight supports, 1000 kg on the hook, slewing at 0.2 rad/s from
    swing = pi for 6 s (3 tau): the outrigger forces swing between 0 (a and c lift off for a
    while) and 109 kN. Returns the times, the settlements -y (n, 8) and the spring forces."""
    sim = Simulator(reference(), dt=dt)
    sim.reset(payload=1000.0, swing=math.pi, grounds=[Ground.soft_soil(C_SOIL, TAU)] * 8)
    k = np.array([s.k for s in sim.model.supports])
    sim.command_ideal(rates=(0.2, 0.0, 0.0, 0.0))
    t, y, zp = [sim.t], [sim.ground_displacement], [sim.contact_points[:8, 2]]
    for _ in range(int(round(6.0 / dt))):
        assert sim.advance(dt) == L.STATUS_OK
        t.append(sim.t)
        y.append(sim.ground_displacement)
        zp.append(sim.contact_points[:8, 2])
    t, y, zp = np.array(t), np.array(y), np.array(zp)
    return t, -y, np.maximum(k * (y - zp), 0.0)


def test_settlement_history_is_the_duhamel_integral_of_the_support_force():
    """s_i(t) = -ground_displacement[i] follows (S1) (module docstring; Ground's docstring,
    contacts.py's table: kernel c (1 - exp(-t / tau)), c = 1e-7 m/N, tau = 2 s) of the spring
    force F_i recorded at every step, over a 6 s slew that loads and unloads the outriggers.

    The discrete law (contacts.update_ground) is the creep ODE's exact exponential step,
    s+ = c F* + (s - c F*) exp(-h / tau), but with F* = k (y - z_P) read at the step's
    predicted end state where the ground is still at -s (the old settlement): a lag of one
    step, an O(h) error of about c k h |ds/dt| (c k = 2). Measured clean error, max over the
    eight supports and 3601 samples: 6.3e-6 m at h = 1/600 s (of s up to 8.9 mm), 1.56e-6 m at
    h = 1/2400 s, a ratio of 4.04 (first order). Tolerances 7e-5 m and 1.6e-5 m (10x), and the
    ratio within 3-5: a kernel off by 10 % in tau (s off by up to 3.3e-4 m here) or in c, or
    one whose error does not shrink with h, fails."""
    errs = {}
    for dt, tol in ((1.0 / 600.0, 7.0e-5), (1.0 / 2400.0, 1.6e-5)):
        t, s, fs = _settlement_history(dt)
        assert 0.005 < s.max() < 0.012  # soft soil settles millimetres (reference-crane.md)
        assert fs[:, :4].min() == 0.0 and fs[:, :4].max() > 1.0e5  # lift-off and a load swing
        err = np.abs(s - duhamel(t, fs, C_SOIL, TAU)).max()
        assert err < tol, (dt, err)
        errs[dt] = err
    ratio = errs[1.0 / 600.0] / errs[1.0 / 2400.0]
    assert 3.0 < ratio < 5.0, ratio


def test_scheduled_failure_follows_the_weibull_curve_on_soft_soil():
    """Outrigger a's ground fails at t_f = 0.5037 s (off the step grid) with D = 0.3 m,
    lambda = 0.25 s, kappa = 1.7, on soft soil (c = 1e-7 m/N, tau = 2 s): ground_displacement[0]
    + s_0 (the settlement state, x[IS]) is (W1) at every step for 2 s (y = -s + y_f,
    contacts.ground_surface), zero up to t_f, and the ground under the other supports is only
    settling (y = -s). Measured clean error 5.6e-17 m (the compiled code evaluates (W1) itself,
    to round-off); tolerance 1e-15 m (a few ulp of D). A shape exponent 5 % off (up to 4e-3 m
    here) or t_f one step late (1.6e-3 m) fails."""
    tf = 0.5037
    grounds = [Ground.soft_soil(C_SOIL, TAU)] * 8
    grounds[0] = Ground(
        compliance=C_SOIL, creep_time=TAU, failure_time=tf, failure_depth=D, failure_scale=LAM, failure_shape=KAP
    )
    sim = Simulator(reference())
    sim.reset(payload=1000.0, swing=math.pi, grounds=grounds)
    t, y, s = [sim.t], [sim.ground_displacement], [sim.x[L.S].copy()]
    for _ in range(int(round(2.0 / sim.dt))):
        assert sim.advance(sim.dt) == L.STATUS_OK
        t.append(sim.t)
        y.append(sim.ground_displacement)
        s.append(sim.x[L.S].copy())
    t, y, s = np.array(t), np.array(y), np.array(s)
    yf = y + s  # the failure part of the surface
    np.testing.assert_allclose(yf[:, 0], weibull(t, tf, D, LAM, KAP), rtol=0.0, atol=1.0e-15)
    np.testing.assert_allclose(yf[:, 1:], 0.0, rtol=0.0, atol=1.0e-15)
    assert yf[-1, 0] < -0.999 * D  # the curve ran to (nearly) its full depth
    assert 0.0 < s.max() < 0.02  # the soil settles meanwhile


def test_bearing_capacity_exceeded_starts_the_weibull_failure_at_that_step():
    """A crane standing still on rigid ground; at t_1 = 0.5 s the ground under outrigger c is
    replaced (``set_ground``) by one whose bearing capacity is 2 % below c's pad pressure p_c:
    the failure starts at the first step's start, t_f = t_1 (contacts.update_ground: the step
    whose pressure exceeds the capacity), and ground_displacement[2] is (W1) with that t_f,
    D = 0.3 m, lambda = 0.25 s, kappa = 1.7, at every step up to t_1 + 1.5 s; the other
    supports' ground stays at 0. A capacity 2 % above p_c (the same run otherwise) holds: no
    failure, the ground at 0. Measured clean error 5.6e-17 m; tolerance 1e-15 m. t_f one step
    late (t + dt) is off by 1.6e-3 m and fails; so does a 5 % error in kappa."""
    t1 = 0.5
    A = reference().supports[2].pad_area

    def run(factor: float):
        sim = Simulator(reference())
        sim.reset(payload=1000.0, swing=math.pi)
        sim.advance(t1)
        assert abs(sim.t - t1) < 1.0e-12
        p_c = sim.support_forces[2] / A
        assert p_c > 5.0e4  # c carries its share (about 0.1 MPa)
        grounds = [Ground()] * 8
        grounds[2] = Ground(bearing_capacity=factor * p_c, failure_depth=D, failure_scale=LAM, failure_shape=KAP)
        sim.set_ground(grounds)
        t, y = [sim.t], [sim.ground_displacement]
        for _ in range(int(round(1.5 / sim.dt))):
            assert sim.advance(sim.dt) == L.STATUS_OK
            t.append(sim.t)
            y.append(sim.ground_displacement)
        return sim, np.array(t), np.array(y)

    sim, t, y = run(0.98)
    tf = sim.x[L.ITF + 2]
    assert abs(tf - t[0]) < 1.0e-12, (tf, t[0])  # the first step after t_1 starts the failure
    np.testing.assert_allclose(y[:, 2], weibull(t, t[0], D, LAM, KAP), rtol=0.0, atol=1.0e-15)
    np.testing.assert_allclose(np.delete(y, 2, axis=1), 0.0, rtol=0.0, atol=0.0)
    assert np.all(np.isinf(np.delete(sim.x[L.TF], 2)))  # no other support's ground failed
    assert y[-1, 2] < -0.999 * D

    sim, t, y = run(1.02)
    assert np.all(np.isinf(sim.x[L.TF]))
    np.testing.assert_allclose(y, 0.0, rtol=0.0, atol=0.0)
