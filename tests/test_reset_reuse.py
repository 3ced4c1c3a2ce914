"""Work a reset does not do twice: the settle of a statics problem solved just before
(``Simulator._settle_memo``) and the scenario drawn ahead (``CraneEnv.prefetch_scenario``). Both
must leave every episode bit for bit as it was without them."""

import math
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401
from crane_env.envs.vector import CraneSB3VecEnv, CraneVectorEnv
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


@pytest.mark.parametrize("env_id", ["CraneRecover-v1", "CraneLift-v1"])
def test_a_prefetched_scenario_is_the_draw_reset_would_make(env_id):
    """Episodes of an env that draws each next scenario ahead (right after a reset, or in the
    middle of an episode) against one that does not: the same, bit for bit."""
    a, b = gym.make(env_id).unwrapped, gym.make(env_id).unwrapped
    rng = np.random.default_rng(1)
    a.reset(seed=7)
    b.reset(seed=7)
    taken = 0
    for ep in range(6):
        if ep % 2 == 0:
            assert b.prefetch_scenario()
            assert not b.prefetch_scenario()  # one pending at a time
        for k in range(6):
            if k == 2 and ep % 2 == 1:
                b.prefetch_scenario()
            act = rng.uniform(-1, 1, a.action_space.shape)
            ra, rb = a.step(act), b.step(act)
            np.testing.assert_array_equal(ra[0], rb[0])
            assert ra[1:4] == rb[1:4]
        taken += b._prefetched is not None
        oa, _ = a.reset()
        ob, _ = b.reset()
        assert b._prefetched is None
        assert a.scenario == b.scenario
        np.testing.assert_array_equal(oa, ob)
        np.testing.assert_array_equal(a.sim.x, b.sim.x)
    assert taken == 6


def test_a_prefetched_draw_is_dropped_when_the_generator_moved_and_kept_over_a_given_scenario():
    env_id = "CraneRecover-v1"
    a, b = gym.make(env_id).unwrapped, gym.make(env_id).unwrapped
    a.reset(seed=3)
    b.reset(seed=3)
    # a reseed: the prefetched draw is not the new seed's
    b.prefetch_scenario()
    a.reset(seed=11)
    b.reset(seed=11)
    assert a.scenario == b.scenario
    # a draw from np_random in between
    b.prefetch_scenario()
    a.np_random.random()
    b.np_random.random()
    a.reset()
    b.reset()
    assert a.scenario == b.scenario
    np.testing.assert_array_equal(a.sim.x, b.sim.x)
    # a reset with a given scenario draws nothing: the pending draw is still the next one
    b.prefetch_scenario()
    fixed = a.scenario
    a.reset(options={"scenario": fixed})
    b.reset(options={"scenario": fixed})
    a.reset()
    b.reset()
    assert a.scenario == b.scenario


@pytest.fixture
def takes(monkeypatch):
    """How many resets took a prefetched draw."""
    from crane_env.envs.crane import CraneEnv

    count = [0]
    real = CraneEnv._take_prefetched

    def counting(self):
        sc = real(self)
        count[0] += sc is not None
        return sc

    monkeypatch.setattr(CraneEnv, "_take_prefetched", counting)
    return count


@pytest.mark.parametrize("face", ["gymnasium", "sb3"])
@pytest.mark.parametrize("ahead", [True, False])
def test_the_vector_env_draws_ahead_with_more_envs_than_threads_and_stays_bit_identical(takes, face, ahead):
    """Five envs on two threads: the resets take draws made ahead on the threads (none with
    ``draw_ahead=False``), and every env still follows the single env with its seed bit for
    bit."""
    n, steps, limit = 5, 36, 6
    rng = np.random.default_rng(4)
    acts = rng.uniform(-1, 1, (steps, n, 5)).astype(np.float32)
    kw = {"max_episode_steps": limit}
    if face == "gymnasium":
        venv = CraneVectorEnv("CraneRecover-v1", num_envs=n, n_threads=2, env_kwargs=kw, draw_ahead=ahead)
        obs, _ = venv.reset(seed=30)
    else:
        venv = CraneSB3VecEnv("CraneRecover-v1", num_envs=n, n_threads=2, env_kwargs=kw, draw_ahead=ahead)
        venv.seed(30)
        obs = venv.reset()
    got = [[o] for o in obs]
    for a in acts:
        if face == "gymnasium":
            obs, _, term, trunc, _ = venv.step(a)
            for i in range(n):
                got[i].append(obs[i])
        else:
            obs, _, done, infos = venv.step(a)
            for i in range(n):
                got[i].append(infos[i]["terminal_observation"] if done[i] else obs[i])
                if done[i]:
                    got[i].append(obs[i])
    venv.close()
    assert takes[0] >= n if ahead else takes[0] == 0
    for i in range(n):
        env = gym.make("CraneRecover-v1", max_episode_steps=limit)
        want = [env.reset(seed=30 + i)[0]]
        pending = False
        for a in acts[:, i]:
            if pending:  # Gymnasium's next-step autoreset: this step is the reset
                want.append(env.reset()[0])
                pending = False
                continue
            o, _, term, trunc, _ = env.step(a)
            want.append(o)
            if term or trunc:
                if face == "gymnasium":
                    pending = True
                else:
                    want.append(env.reset()[0])
        assert len(got[i]) == len(want)
        for k, (x, y) in enumerate(zip(got[i], want, strict=True)):
            np.testing.assert_array_equal(x, y, err_msg=f"env {i} obs {k}")
