"""Work a reset does not do twice: the settle of a statics problem solved just before
(``Simulator._settle_memo``). It must leave every episode bit for bit as it was without it."""

import math
from dataclasses import replace

import numpy as np
import pytest

from crane_env.physics import Ground, Simulator, reference
from crane_env.physics import state as L
from crane_env.physics import statics as S
from crane_env.physics.model import Gravity

POSE = dict(swing=0.6, elevation=0.8, telescope=14.0, rope=6.0, payload=3000.0)


@pytest.fixture
def settles(monkeypatch):
    """The number of settles solved (statics.settle calls)."""
    calls = [0]
    real = S.settle

    def counting(sim):
        calls[0] += 1
        return real(sim)

    monkeypatch.setattr(S, "settle", counting)
    return calls


def _failing(model, support=1):
    return model.with_ground(support, Ground(failure_time=2.0, failure_depth=0.6, failure_scale=0.3))


def _same_state(a: Simulator, b: Simulator):
    for name in ("x", "drive", "cfg", "out", "measures"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.settled == b.settled


def test_a_reset_that_differs_only_in_a_ground_failure_reuses_the_settle_bit_for_bit(settles):
    """The sampler's reset (no failure, ideal drive), then the episode's (a failure under an
    outrigger, hydraulic drive): the second takes the first's statics, and its state is the
    one a simulator that never saw the first reaches."""
    base = reference()
    sim = Simulator(base)
    settles[0] = 0
    sim.reset(**POSE)
    assert settles[0] == 1
    sim.set_model(_failing(base))
    sim.reset(**POSE, drive="hydraulic")
    assert settles[0] == 1  # reused
    assert sim.x[L.TF][1] == 2.0  # the failure time is the new model's
    fresh = Simulator(_failing(base))
    fresh.reset(**POSE, drive="hydraulic")
    _same_state(sim, fresh)
    # and the episodes run the same
    for s in (sim, fresh):
        s.command_valves([0.0, 3.0, 0.0, -2.0])
        s.advance(3.0)
    _same_state(sim, fresh)


@pytest.mark.parametrize(
    "change",
    ["payload", "pose", "stiffness", "soft ground", "slope", "wheels"],
)
def test_a_change_the_statics_feel_is_solved_again(settles, change):
    """Anything a start at t = 0 feels (payload, pose, a support's spring, a ground that
    settles, the site slope, the support mode) is a new statics problem: it is solved, and
    the result is a fresh simulator's."""
    base = reference()
    sim = Simulator(base)
    sim.reset(**POSE)
    pose, model, kw = dict(POSE), base, {}
    if change == "payload":
        pose["payload"] = 3100.0
    elif change == "pose":
        pose["swing"] = 0.61
    elif change == "stiffness":
        sups = list(base.supports)
        sups[0] = replace(sups[0], k=sups[0].k * 1.01)
        model = base.replace(supports=tuple(sups))
    elif change == "soft ground":
        model = base.with_ground(2, Ground.soft_soil())
    elif change == "slope":
        model = base.replace(gravity=Gravity(g=base.gravity.g, slope=math.radians(1.0), downhill=0.3))
    else:
        kw = dict(mode="wheels")
        pose["payload"] = 500.0
    n = settles[0]
    sim.set_model(model)
    sim.reset(**pose, **kw)
    assert settles[0] == n + 1
    fresh = Simulator(model)
    fresh.reset(**pose, **kw)
    _same_state(sim, fresh)
