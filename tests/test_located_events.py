"""The located event scheme, ``CraneModel.event_scheme = "located"`` (issue 17: an event whose
cost does not grow with the step; ``integrator._located``).

The default scheme splits a step in which a support lands or lifts, and the steps of the
2/600 s after it, into backward-Euler substeps of 1/9600 s: 48 solves an event at 1/600 s, 64 at
1/300 s (and a step in which a relief valve or a void switches into BDF2 substeps of 1/2400 s).
The located scheme halves the event's step only where the event lies (down to the same lengths)
and resolves a contact transient in BDF2 substeps of up to 1/2400 s. Here its contact events:
it must meet the contact criteria of tests/test_integrator.py (the same scenarios, Radau
references and tolerances) at every step it is meant for, land the crane as the default scheme
does, create no energy, and cost fewer solves, the same at 1/300 s as at 1/600 s. Its hydraulic
criteria: tests/test_hydraulics_accuracy.py. The default stays "substeps" (every trajectory and
bundled figure is the default scheme's).
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
import test_integrator as ti

import crane_env  # noqa: F401 - registers the environments
from crane_env.physics import Simulator, reference
from crane_env.physics import state as L
from crane_env.physics.model import EVENT_SCHEMES

DEG = math.pi / 180.0
LOCATED = reference().replace(event_scheme="located")
#: the steps the option is meant for: the mechanics' 5 ms, the default 1/600 s, and 1/300 s
#: (where the hydraulics meet their criteria with the winch substeps and theta = 0.8)
STEPS = pytest.mark.parametrize("dt", [ti.MECH_DT, 1 / 600, 1 / 300], ids=["5ms", "1_600", "1_300"])


def test_the_option_is_validated_and_off_by_default():
    assert reference().event_scheme == "substeps" == EVENT_SCHEMES[0]
    assert Simulator().params.scheme[0] == 0.0
    assert Simulator(LOCATED).params.scheme[0] == 1.0
    for bad in ("Located", "", 1, None, True):
        with pytest.raises(ValueError, match="CraneModel.event_scheme"):
            reference().replace(event_scheme=bad)


# --------------------------------------------------------------------------- the criteria
@STEPS
@pytest.mark.parametrize("name", ["rocking_swing", "settle_from_rest"])
def test_located_meets_the_tilt_and_support_force_criteria(name, dt):
    """Rocking on outrigger d and settling from rest (tests/test_integrator.py's criteria 1-2):
    the tilt within 0.1 deg and the support forces within 2 % of the peak of the Radau reference.
    Measured: rocking 2.6e-6 / 5.0e-7 / 1.4e-6 deg and 0.07 / 0.02 / 0.04 %, settling 5.5e-5 /
    2.0e-5 / 4.7e-5 deg and 0.81 / 0.91 / 0.62 % (5 ms, 1/600 s, 1/300 s; the default scheme:
    settling 0.64 / 0.53 % at 5 ms and 1/600 s)."""
    sim, duration = ti.SCENARIOS[name](dt, LOCATED)
    ref = ti.on_grid(ti.reference_run(name), dt)
    e = ti.errors(ti.step_trajectory(sim, duration), ref)
    msg = f"{name}, located events, dt = {1e3 * dt:.4g} ms: {ti.describe(e)}"
    assert e["tilt_deg"] <= ti.TILT_TOL_DEG, msg
    assert e["force"] <= ti.FORCE_TOL, msg


@STEPS
@pytest.mark.parametrize("name", ["tip_ground_failure", "tip_beyond_limit"])
def test_located_meets_the_tip_over_time_criterion(name, dt):
    """The tilt passes 10 deg within 2 % of the reference's time (criterion 3). Measured: ground
    failure +0.060 / +0.010 / +0.028 %, beyond the limit -0.0012 / -0.00004 / -0.0004 %."""
    sim, duration = ti.SCENARIOS[name](dt, LOCATED)
    ref = ti.reference_run(name)
    step = ti.step_trajectory(sim, min(duration, 1.2 * ref["t10"]))
    t10 = ti.crossing_time(step["t"], step["tilt"], ti.TIP_ANGLE)
    rel = (t10 - ref["t10"]) / ref["t10"]
    assert abs(rel) <= ti.TIP_TOL, f"{name}, located events, dt = {1e3 * dt:.4g} ms: {100 * rel:+.3f} %"


# --------------------------------------------------------------------------- landings
DROPS = np.linspace(0.030, 0.031, 9)  # m: touchdowns spread over a 1/600 s step


def _landing(dt: float, drop: float, model) -> tuple[np.ndarray, float]:
    """Boom over the front with 1.5 t, released ``drop`` above its outriggers' touchdown: the
    support forces after every step over 0.15 s, and the contact-event solves it took."""
    sim = Simulator(model, dt=dt)
    sim.reset(swing=math.pi, elevation=40 * DEG, telescope=14.0, rope=5.0, payload=1500.0, settle=False)
    x = sim.get_state()
    x[L.Q_POS.start + 2] += drop
    sim.set_state(x)
    n = int(round(0.15 / dt))
    F = np.empty((n, L.NS))
    for i in range(n):
        assert sim.advance(dt) == 0
        F[i] = sim.support_forces
    return F, float(sim.work.counts[L.CNT_CONTACT_EVENT])


@pytest.mark.parametrize("dt", [1 / 600, 1 / 1200], ids=["1_600", "1_1200"])
def test_located_landings_peak_as_the_default_schemes(dt):
    """Nine touchdowns of 30-31 mm drops: the peak support force, sampled every step, within
    1 % of the default scheme's at the same step (measured at most 0.64 % at 1/600 s, 0.35 % at
    1/1200 s; both lie within 0.4 % of each other against a 1/38400 s run, but for one drop
    whose touchdown falls on a sampling instant). With the event's substep in BDF2 instead of
    backward Euler (the kink in it extrapolated across) the peaks fell 4 % short of the
    default's."""
    worst = 0.0
    for drop in DROPS:
        Fl, _ = _landing(dt, drop, LOCATED)
        Fs, _ = _landing(dt, drop, None)
        worst = max(worst, abs(Fl.max() - Fs.max()) / Fs.max())
    assert worst < 0.01, f"peak support force {100 * worst:.2f} % off the default scheme's"


def test_an_event_costs_fewer_solves_and_as_many_at_1_300_as_at_1_600_s():
    """The same nine landings (several supports landing and bouncing each): the contact-event
    solves a landing takes. Measured: located 57.8 at 1/600 s and 53.8 at 1/300 s; the default
    120.9 and 142.2."""
    cost = {}
    for dt in (1 / 600, 1 / 300):
        for name, model in (("located", LOCATED), ("substeps", None)):
            cost[name, dt] = np.mean([_landing(dt, d, model)[1] for d in DROPS])
    msg = str(cost)
    assert cost["located", 1 / 600] <= 0.6 * cost["substeps", 1 / 600], msg
    assert cost["located", 1 / 300] <= 0.45 * cost["substeps", 1 / 300], msg
    assert cost["located", 1 / 300] <= 1.15 * cost["located", 1 / 600], msg


# --------------------------------------------------------------------------- adversarial
@pytest.mark.parametrize("dt", [1 / 600, 1 / 300], ids=["1_600", "1_300"])
def test_located_events_create_no_energy(dt):
    """No damping, no friction, undamped servo springs (tests/test_integrator.py's conservative
    model): the base dropped 3 cm hops on its outriggers for 2 s (hundreds of contact events).
    The step's mechanical energy never rises more than 20 J above its start (measured 7.8 J,
    the first steps', as in the default scheme; the drop is 5.6 kJ) and ends below it (backward
    Euler at the events dissipates)."""
    m = ti._conservative_model(True).replace(event_scheme="located")
    sim = Simulator(m, dt=dt)
    sim.reset(swing=-120.0 * DEG, payload=1000.0, mode="outriggers", **ti.POSE)
    x = sim.get_state()
    x[L.Q_POS.start + 2] += 0.03
    sim.set_state(x)
    e0 = sim.energy()
    rise = 0.0
    for _ in range(int(round(2.0 / dt))):
        assert sim.advance(dt) == 0
        rise = max(rise, sim.energy() - e0)
    events = sim.work.counts[L.CNT_CONTACT_EVENT]
    assert events > 500, events
    assert rise <= 20.0, f"energy rose {rise:.1f} J above the start"
    assert sim.energy() < e0


def test_bang_bang_levers_on_the_located_env_stay_finite():
    """CraneRecover-v1 on the located scheme under bang-bang levers (each at -1 or +1, switched
    at random): 600 env steps (60 s) of rocking, lifting and landing without a numerical failure
    or an energy alarm, every observation finite; and at fewer contact-event solves than the
    default scheme needs under the same levers (measured 7.56 against 19.60 a control step, this
    test's runs printed: the runs part ways, the rate of landings does not)."""

    def run(model):
        env = gym.make("CraneRecover-v1", model=model)
        rng = np.random.default_rng(5)
        obs, _ = env.reset(seed=5)
        a = rng.choice([-1.0, 1.0], size=env.action_space.shape)
        sim = env.unwrapped.sim
        events, last = 0.0, float(sim.work.counts[L.CNT_CONTACT_EVENT])
        for k in range(600):
            if rng.random() < 0.2:
                a = rng.choice([-1.0, 1.0], size=env.action_space.shape)
            obs, _, term, trunc, info = env.step(a.astype(np.float32))
            assert np.all(np.isfinite(obs)), k
            assert not info.get("sim_error"), (k, info.get("sim_error"))
            now = float(sim.work.counts[L.CNT_CONTACT_EVENT])
            events, last = events + now - last, now
            if term or trunc:
                obs, _ = env.reset(seed=100 + k)
                last = float(sim.work.counts[L.CNT_CONTACT_EVENT])
        env.close()
        return events / 600

    located, default = run(LOCATED), run(reference())
    assert 0.0 < located < 0.75 * default, (located, default)


# --------------------------------------------------------------------------- the fast scheme
def test_fast_scheme_sets_only_the_scheme_options():
    from crane_env.physics import fast_scheme
    from crane_env.physics.model import FAST_DT, FAST_PRESSURE_THETA, FAST_WINCH_SUBSTEP

    base = reference()
    m = fast_scheme()
    assert (m.dt, m.event_scheme) == (FAST_DT, "located") == (1 / 300, "located")
    assert (m.hydraulics.winch_substep, m.hydraulics.pressure_theta) == (FAST_WINCH_SUBSTEP, FAST_PRESSURE_THETA)
    # the equations are the model's: every other parameter as given
    assert m.replace(dt=base.dt, event_scheme="substeps", hydraulics=base.hydraulics) == base
    sloped = base.replace(gravity=base.gravity.__class__(slope=0.05))
    assert fast_scheme(sloped).gravity == sloped.gravity
    with pytest.raises(ValueError, match="model must be a CraneModel"):
        fast_scheme("reference")


def test_an_env_on_the_fast_scheme_follows_the_default_and_repeats_itself():
    """CraneRecover-v1 on ``fast_scheme()`` (30 physics steps a control period), 30 random-action
    steps (3 s) from the same seed as on the default scheme: the base's roll and pitch within
    0.02 deg of the default's (measured 0.004 deg), and the same seed gives the same trajectory
    bit for bit."""
    from crane_env.physics import fast_scheme

    acts = np.random.default_rng(2).uniform(-1.0, 1.0, (30, 5)).astype(np.float32)

    def run(**kw):
        env = gym.make("CraneRecover-v1", **kw)
        obs, _ = env.reset(seed=7)
        rows = [obs]
        for a in acts:
            obs, _, term, trunc, _ = env.step(a)
            rows.append(obs)
            assert not (term or trunc)
        skip = env.unwrapped.frame_skip
        env.close()
        return np.array(rows), skip

    fast, skip = run(model=fast_scheme())
    again, _ = run(model=fast_scheme())
    default, skip0 = run()
    assert (skip, skip0) == (30, 60)
    assert np.array_equal(fast, again)
    tilt = np.abs(fast[:, :2] - default[:, :2]).max() * 0.2  # obs 0-1: roll, pitch over 0.2 rad
    assert 0.0 < tilt < math.radians(0.02), math.degrees(tilt)


def test_the_envs_scheme_argument_puts_them_on_the_fast_scheme():
    """``gym.make(id, scheme="fast")`` is ``model=fast_scheme()`` bit for bit (and over a given
    model), for the single env and the batched one; a scheme it does not know is refused."""
    from crane_env.physics import fast_scheme

    acts = np.random.default_rng(4).uniform(-1.0, 1.0, (20, 5)).astype(np.float32)

    def run(env):
        obs, _ = env.reset(seed=3)
        rows = [obs]
        for a in acts:
            rows.append(env.step(a)[0])
        env.close()
        return np.array(rows)

    a = run(gym.make("CraneRecover-v1", scheme="fast"))
    b = run(gym.make("CraneRecover-v1", model=fast_scheme()))
    assert np.array_equal(a, b)
    sloped = reference().replace(gravity=reference().gravity.__class__(slope=0.01))
    env = gym.make("CraneLift-v1", scheme="fast", model=sloped).unwrapped
    assert env.frame_skip == 30 and env.sim.model.event_scheme == "located"
    assert env.base_model.gravity == sloped.gravity
    env.close()
    venv = gym.make_vec("CraneRecover-v1", num_envs=2, scheme="fast")
    obs, _ = venv.reset(seed=3)
    assert np.array_equal(obs[0], a[0])
    assert np.array_equal(venv.step(np.stack([acts[0], acts[0]]))[0][0], a[1])
    venv.close()
    for bad in ("Fast", "located", None, 1):
        with pytest.raises(ValueError, match="scheme must be one of"):
            gym.make("CraneRecover-v1", scheme=bad)
