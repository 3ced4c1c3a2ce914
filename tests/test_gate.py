"""The learned abort gate (agents.gate): its classifier, features, labels, threshold search and
the closed-loop policy, on constructed inputs and on the env."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401
from agents.gate import (
    AbortGate,
    GateNet,
    choose,
    dataset,
    episode,
    feature_names,
    first_triggers,
    fit,
    gate_features,
    labels,
    load_gate,
    save_gate,
)
from agents.policies import make_policy
from agents.scripted import (
    BOOM_AZIMUTH_AT_ZERO_SWING,
    RESPONSES,
    SLEW_RESPONSES,
    failing_outrigger,
    slew_direction,
    slew_geometry,
    support_force_indices,
)
from crane_env.physics.model import SUPPORT_NAMES


@pytest.fixture(scope="module")
def env():
    return gym.make("CraneLift-v1")


def _least_ratio_net(n_features: int, gain: float = 40.0, cut: float = 0.5, column: int = -1) -> GateNet:
    """p > 0.5 exactly where feature ``column`` (by default the last, the least loaded-outrigger
    force ratio) is below ``cut``: a hand-set gate that fires when an outrigger loses a share
    of its start force."""
    w = np.zeros((1, n_features))
    w[0, column] = -gain
    return GateNet(np.zeros(n_features), np.ones(n_features), (w,), (np.array([gain * cut]),))


def test_gate_net_validates_and_gives_probabilities():
    net = _least_ratio_net(5)
    p = net.probability(np.array([[0, 0, 0, 0, 0.0], [0, 0, 0, 0, 1.0], [0, 0, 0, 0, 1e9]]))
    assert p[0] > 0.99 and p[1] < 0.01 and p[2] == pytest.approx(0.0, abs=1e-20)
    assert np.all((p >= 0.0) & (p <= 1.0))
    with pytest.raises(ValueError, match="std"):
        GateNet(np.zeros(3), np.zeros(3), (np.zeros((1, 3)),), (np.zeros(1),))
    with pytest.raises(ValueError, match="chain"):
        GateNet(np.zeros(3), np.ones(3), (np.zeros((1, 4)),), (np.zeros(1),))
    with pytest.raises(ValueError, match="one output"):
        GateNet(np.zeros(3), np.ones(3), (np.zeros((2, 3)),), (np.zeros(2),))


def test_gate_features_compare_the_forces_with_the_episode_start(env):
    st = env.unwrapped.observation_structure
    forces = support_force_indices(st)
    obs0, _ = env.reset(seed=3)
    f = gate_features(obs0[None], obs0[None], forces)
    names = feature_names(st)
    assert f.shape == (1, len(st) + 13) and len(names) == f.shape[1]
    np.testing.assert_array_equal(f[0, : len(st)], obs0)
    np.testing.assert_array_equal(f[0, len(st) : len(st) + 8], 0.0)  # no change of force yet
    loaded = obs0[forces[:4]] > 0.05
    np.testing.assert_allclose(f[0, len(st) + 8 : len(st) + 12][loaded], 1.0)
    assert f[0, -1] == pytest.approx(1.0)
    o = obs0.copy()
    i = int(forces[int(np.argmax(obs0[forces[:4]]))])
    o[i] = 0.25 * obs0[i]  # the most loaded outrigger keeps a quarter of its force
    g = gate_features(o[None], obs0[None], forces)
    assert g[0, names.index("min_ratio_loaded_outrigger")] == pytest.approx(0.25)
    assert g[0, len(st) + list(forces).index(i)] == pytest.approx(-0.75 * obs0[i], rel=1e-6)


def _rec(t, failure_time, overturned, success, force=None, tilt=None):
    n = len(t)
    obs = np.zeros((n, 8), np.float32)
    obs[:, 0] = 1.0 if force is None else force  # support 0's force, the failing one
    return {
        "time": np.asarray(t, float),
        "obs": obs,
        "tilt_deg": np.zeros(n) if tilt is None else np.asarray(tilt, float),
        "failure_time": failure_time,
        "failure_support": 0 if math.isfinite(failure_time) else -1,
        "overturned": overturned,
        "success": success,
    }


def test_labels_mark_the_steps_of_an_overturn_once_the_failure_shows():
    t = np.arange(0.0, 10.01, 0.1)
    forces = np.arange(8)
    # the failing support's force halves 0.5 s after the failure at 4 s: positives from there
    force = np.where(t < 4.45, 1.0, 0.3)
    y, w = labels(_rec(t, 4.0, True, False, force=force), forces)
    assert np.array_equal(y, (t >= 4.45).astype(float)) and np.array_equal(w, y)
    # or the tilt passes 1 deg first (the steps between the failure and then are left out)
    tilt = np.where(t < 4.25, 0.2, 3.0)
    y, w = labels(_rec(t, 4.0, True, False, force=force, tilt=tilt), forces)
    assert np.array_equal(y, (t >= 4.25).astype(float)) and np.array_equal(w, y)
    # a tilt before the failure does not count
    tilt = np.where(t < 2.0, 0.2, 3.0)
    y, _ = labels(_rec(t, 4.0, True, False, force=force, tilt=tilt), forces)
    assert y[t < 3.95].sum() == 0 and y[t >= 4.0].all()
    y, w = labels(_rec(t, math.inf, True, False), forces)  # no failure: the last ALARM_WINDOW_S
    assert y.sum() == np.sum(t >= t[-1] - 3.0 - 1e-9) and np.array_equal(w, y)
    y, w = labels(_rec(t, 4.0, False, True), forces)
    assert not y.any() and np.all(w == 1.0)
    y, w = labels(_rec(t, 4.0, False, False), forces)
    assert not w.any()


def test_choose_weighs_an_overturn_as_the_task_does():
    rows = [
        {"threshold": 0.5, "overturned": 1, "success": 250},
        {"threshold": 0.9, "overturned": 1, "success": 270},
        {"threshold": 0.99, "overturned": 2, "success": 272},
        {"threshold": 0.999, "overturned": 6, "success": 280},
    ]
    # 0.9, 0.99 and 0.999 tie (two lifts pay for an overturn): the fewest overturns
    assert choose(rows, 50.0, 100.0)["threshold"] == 0.9
    assert choose(rows, 50.0, 10.0)["threshold"] == 0.999
    assert choose(rows, 1.0, 1000.0)["threshold"] == 0.9
    with pytest.raises(ValueError, match="positive"):
        choose(rows, 0.0, 100.0)


def test_abort_gate_latches_and_lowers_the_load(env):
    st = env.unwrapped.observation_structure
    forces = support_force_indices(st)
    gate = AbortGate(make_policy("lift-sequenced", env), env, net=_least_ratio_net(len(st) + 13), threshold=0.5)
    obs0, _ = env.reset(seed=3)
    a, _ = gate.predict(obs0)
    assert gate.triggered() == [False]
    o = obs0.copy()
    i = int(forces[int(np.argmax(obs0[forces[:4]]))])
    o[i] = 0.0
    a, _ = gate.predict(o)
    assert gate.triggered() == [True]
    np.testing.assert_array_equal(a[:4], [0.0, 0.0, 0.0, -1.0])
    a, _ = gate.predict(obs0)  # latched
    np.testing.assert_array_equal(a[:4], [0.0, 0.0, 0.0, -1.0])
    gate.predict(obs0[None], episode_start=np.array([True]))
    assert gate.triggered() == [False]
    with pytest.raises(ValueError, match="features"):
        AbortGate(make_policy("lift-sequenced", env), env, net=_least_ratio_net(4), threshold=0.5)
    with pytest.raises(ValueError, match="threshold"):
        AbortGate(make_policy("lift-sequenced", env), env, net=_least_ratio_net(len(st) + 13), threshold=1.0)
    with pytest.raises(ValueError, match="GateNet"):
        AbortGate(make_policy("lift-sequenced", env), env, net=None)


@pytest.mark.parametrize("response", ["winch-out", "set-down", "set-down-slew"])
def test_gate_replay_gives_the_closed_loop_outcome_and_saves_a_failure_overturn(env, tmp_path, response):
    """Seed 10026 (lift-sequenced overturns after the ground fails): the hand-set gate fires
    where the failing outrigger is down to a tenth of its start force; the trigger found on the base operator's
    record and the episode aborted there equal the closed-loop gate, loaded from its folder
    through make_policy, step for step, and the crane stays upright."""
    st = env.unwrapped.observation_structure
    forces = support_force_indices(st)
    env.reset(seed=10_026)
    failed = env.unwrapped.scenario.failure_support
    assert 0 <= failed < 4
    column = feature_names(st).index(f"ratio_force_{SUPPORT_NAMES[failed]}")
    net = _least_ratio_net(len(st) + 13, cut=0.1, column=column)
    base = episode("CraneLift-v1", 10_026, {}, "lift-sequenced")
    assert base["overturned"] and math.isfinite(base["failure_time"])
    (k,) = first_triggers(net, [base], forces, 0.5)
    assert k > 0 and base["time"][k] >= base["failure_time"]
    levers, slew = RESPONSES[response], SLEW_RESPONSES.get(response, 0.0)
    aborted = episode("CraneLift-v1", 10_026, {}, "lift-sequenced", abort_step=k, levers=levers, slew_s=slew)
    np.testing.assert_array_equal(aborted["obs"][: k + 1], base["obs"][: k + 1])
    meta = {"base": "lift-sequenced", "threshold": 0.5, "levers": {str(j): v for j, v in levers.items()}}
    if slew:
        meta["slew_s"] = slew
        swing = aborted["obs"][k + 1 : k + 12, st["swing_rate"]]
        assert np.all(np.diff(np.abs(swing[:8])) > 0.0)  # the cabin speeds up while the lever is full
    save_gate(str(tmp_path), net, meta)
    gate = make_policy(str(tmp_path), env)
    assert isinstance(gate, AbortGate) and load_gate(str(tmp_path), env, threshold=0.7).threshold == 0.7
    assert gate.slew_steps == round(slew / env.unwrapped.dt)
    obs, _ = env.reset(seed=10_026)
    seen = [obs]
    while True:
        obs, _, term, trunc, info = env.step(gate.predict(obs)[0])
        seen.append(obs)
        if term or trunc:
            break
    np.testing.assert_array_equal(np.asarray(seen), aborted["obs"])
    assert not aborted["overturned"] and not info["overturned"] and gate.triggered() == [True]


def test_fit_separates_a_learnable_rule():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(4000, 3))
    y = (x[:, 0] + 0.5 * x[:, 1] > 1.0).astype(float)
    net = fit(x, y, seed=0, hidden=(8,), epochs=60, lr=1.0e-2)
    hit = net.probability(x) > 0.5
    pos = y > 0.5
    # balanced accuracy (the positives are weighted by the class ratio, so p = 0.5 balances them)
    assert 0.5 * (np.mean(hit[pos]) + np.mean(~hit[~pos])) > 0.95
    with pytest.raises(ValueError, match="both classes"):
        fit(x, np.zeros(len(x)))


def test_dataset_needs_labelled_steps(env):
    forces = support_force_indices(env.unwrapped.observation_structure)
    rec = _rec(np.arange(3) * 0.1, math.inf, False, False)
    with pytest.raises(ValueError, match="no labelled"):
        dataset([rec], forces)


def test_evaluate_takes_a_gate_folder_as_the_policy(env, tmp_path):
    from agents.evaluation import parse_policies, policy_label

    st = env.unwrapped.observation_structure
    folder = tmp_path / "my_gate"
    save_gate(
        str(folder), _least_ratio_net(len(st) + 13), {"base": "lift-sequenced", "threshold": 0.5, "levers": {"3": -1.0}}
    )
    assert parse_policies(f"lift-guarded,{folder}") == [("lift-guarded", "lift-guarded"), ("my_gate:gate", str(folder))]
    assert policy_label(str(folder)) == "my_gate:gate"
    meta = folder / "gate.json"
    assert json.loads(meta.read_text())["slew_s"] == 0.0
    old = json.loads(meta.read_text()) | {"format": 1, "slew_s": 1.0}  # format 1 had no swing
    meta.write_text(json.dumps(old))
    assert load_gate(str(folder), env).slew_steps == 0
    meta.write_text(json.dumps(old | {"format": 2}))
    assert load_gate(str(folder), env).slew_steps == 10
    meta.write_text(meta.read_text().replace('"format": 2', '"format": 99'))
    with pytest.raises(ValueError, match="format"):
        load_gate(str(folder), env)


def test_gate_cli_refuses_an_unknown_response(capsys):
    from agents.gate import main

    assert main(["--responses", "winch-out,jump"]) == 2
    assert "--responses" in capsys.readouterr().err


def test_cached_collect_recollects_when_the_key_differs(tmp_path, monkeypatch):
    """The episode cache is keyed by the scenario set, the base and the code hash: a stale key
    recollects and rewrites the cache, a matching one is read without running an episode."""
    import agents.gate as gate

    path = str(tmp_path / "recs.npz")
    np.savez(path, key=np.array("stale"), records=np.array([{"seed": -1}], dtype=object))
    recs = gate._cached_collect(path, "CraneLift-v1", [10_026], {}, "lift-sequenced", 1)
    assert [r["seed"] for r in recs] == [10_026] and len(recs[0]["obs"]) > 1

    def no_collect(*a, **k):
        raise AssertionError("collected although the cache matches")

    monkeypatch.setattr(gate, "collect", no_collect)
    again = gate._cached_collect(path, "CraneLift-v1", [10_026], {}, "lift-sequenced", 1)
    np.testing.assert_array_equal(again[0]["obs"], recs[0]["obs"])
    monkeypatch.setattr("agents.oracle.code_hash", lambda: "another")
    with pytest.raises(AssertionError, match="collected"):
        gate._cached_collect(path, "CraneLift-v1", [10_026], {}, "lift-sequenced", 1)


def test_check_lift_responses_labels_trigger_fires_at_the_label_onset_in_overturns_only(env, benchmark_script):
    mod = benchmark_script("check_lift_responses")

    u = env.unwrapped
    forces = support_force_indices(u.observation_structure)
    t = np.arange(0.0, 10.01, 0.1)
    n_obs = env.observation_space.shape[0]
    recs = []
    for overturned, success in ((True, False), (False, True), (False, False)):
        obs = np.ones((len(t), n_obs), dtype=np.float32)
        obs[t >= 4.45, forces[1]] = 0.3  # the failing support's force halves at 4.5 s
        recs.append(
            {"obs": obs, "time": t, "tilt_deg": np.zeros_like(t), "failure_time": 4.0, "failure_support": 1}
            | {"overturned": overturned, "success": success}
        )
    k0 = int(np.searchsorted(t, 4.45))
    assert mod.triggers("labels:0", recs, u) == [k0, mod.NEVER, mod.NEVER]
    assert mod.triggers("labels:0.5", recs, u)[0] == k0 + 5
    assert mod.triggers("labels:100", recs, u)[0] == len(t) - 2  # the last step that acts
    with pytest.raises(ValueError, match="labels:DELAY"):
        mod.triggers("tilt:3", recs, u)


def test_check_lift_responses_parses_names_and_lever_maps_and_refuses_bad_ones(benchmark_script):
    mod = benchmark_script("check_lift_responses")
    got = mod.parse_responses('set-down,winch-out;{"1": -1, "3": -0.5}')
    assert got == {
        "set-down": RESPONSES["set-down"],
        "winch-out": RESPONSES["winch-out"],
        '{"1": -1, "3": -0.5}': {1: -1.0, 3: -0.5},
    }
    assert list(mod.parse_responses('{"0": 1};set-down')) == ['{"0": 1}', "set-down"]
    got = mod.parse_responses("set-down-slew,set-down-slew:0.8")
    assert got == {"set-down-slew": RESPONSES["set-down"], "set-down-slew:0.8": RESPONSES["set-down"]}
    assert [mod.slew_seconds(n) for n in ("set-down-slew", "set-down-slew:0.8", "set-down", '{"0": 1}')] == [
        SLEW_RESPONSES["set-down-slew"],
        0.8,
        0.0,
        0.0,
    ]
    for bad, match in (
        ("set-down,{", "unknown response"),
        ("lower", "unknown response"),
        ('{"1": -1', "not a JSON map"),
        ('{"4": 1}', "valves 0-3"),
        ('{"1": -2}', "levers in"),
        ("{}", "valves 0-3"),
        (" ; ", "no response"),
        ("set-down-slew:x", "swing time"),
        ("set-down-slew:-1", "swing time"),
        ("set-down:1", "unknown response"),
    ):
        with pytest.raises(ValueError, match=match):
            mod.parse_responses(bad)


def test_check_lift_responses_search_starts_from_the_response_and_its_schedules_replay_from_the_start(
    benchmark_script,
):
    mod = benchmark_script("check_lift_responses")
    from agents.gate import episode

    # scenario 10371 of the selection set: the ground fails, set-down from the label onset (step
    # 33) overturns; the search's first rollout is that response, held
    seed, k0 = 10_371, 33
    held = np.tile([0.0, -1.0, -1.0, -1.0], (len(mod.SEARCH_SEGMENTS_S) + 1, 1))
    assert mod.scheduled_episode("CraneLift-v1", seed, k0, held) == (True, False)
    assert episode("CraneLift-v1", seed, {}, "lift-sequenced", abort_step=k0, levers=RESPONSES["set-down"])[
        "overturned"
    ]
    r = mod.search("CraneLift-v1", seed, k0, RESPONSES["set-down"], iters=1, pop=3, elite=2)
    assert r["rollouts"] == 4 or (r["rollouts"] < 4 and not r["overturned"])  # stops at the first save
    levels = np.asarray(r["levels"])
    assert levels.shape == held.shape and np.all(np.abs(levels) <= 1.0)
    assert mod.scheduled_episode("CraneLift-v1", seed, k0, levels) == (r["overturned"], r["success"])
    assert r == mod.search("CraneLift-v1", seed, k0, RESPONSES["set-down"], iters=1, pop=3, elite=2)  # seeded
    # where the response keeps the crane upright the search has nothing to do
    ok = mod.search("CraneLift-v1", 10_026, 5, RESPONSES["set-down"], iters=3)
    assert ok["rollouts"] == 1 and not ok["overturned"] and np.array_equal(ok["levels"], held)
    with pytest.raises(ValueError, match="ends before step"):
        mod.scheduled_episode("CraneLift-v1", seed, 10_000, held)


def test_failing_outrigger_is_the_most_loaded_one_losing_its_force(env):
    forces = support_force_indices(env.unwrapped.observation_structure)
    n = env.observation_space.shape[0]
    obs0, obs = np.zeros(n), np.zeros(n)
    obs0[forces[:4]] = [1.0, 0.2, 2.0, 0.01]  # the fourth not loaded at the start
    obs[forces[:4]] = [0.5, 0.0, 1.7, 0.0]  # the first and second below 0.8 of their start
    assert failing_outrigger(obs, obs0, forces) == 0
    obs[forces[0]] = 0.9
    assert failing_outrigger(obs, obs0, forces) == 1
    obs[forces[1]] = 0.2
    assert failing_outrigger(obs, obs0, forces) == -1
    assert slew_direction(obs, obs0, forces, (0, 1), np.ones((4, 2))) == 0.0


@pytest.mark.parametrize("offset_deg", [-170.0, -30.0, -1.0, 1.0, 30.0, 170.0])
def test_slew_direction_turns_the_boom_toward_the_failing_outrigger_by_the_shorter_arc(env, offset_deg):
    u = env.unwrapped
    forces = support_force_indices(u.observation_structure)
    swing, xy = slew_geometry(u)
    n = env.observation_space.shape[0]
    obs0, obs = np.zeros(n), np.zeros(n)
    obs0[forces[:4]] = 1.0
    obs[forces[:4]] = [1.0, 1.0, 0.1, 1.0]  # the rear left fails
    # the boom's azimuth offset_deg clockwise of the failing outrigger's
    q7 = math.atan2(xy[2, 1], xy[2, 0]) - BOOM_AZIMUTH_AT_ZERO_SWING - math.radians(offset_deg)
    obs[swing[0]], obs[swing[1]] = math.sin(q7), math.cos(q7)
    assert slew_direction(obs, obs0, forces, swing, xy) == (1.0 if offset_deg > 0 else -1.0)


def test_boom_azimuth_of_the_rule_is_the_boom_heads_in_the_carrier_frame(env):
    """BOOM_AZIMUTH_AT_ZERO_SWING against the simulator: the boom head's horizontal direction in
    the carrier frame, seen from the slew axis at its origin, at several swing angles."""
    u = env.unwrapped
    obs, _ = env.reset(seed=10_000)
    st = u.observation_structure
    seen = []
    for lever in (0.0, 1.0, 1.0, -1.0, -1.0, -1.0):
        for _ in range(8):
            obs, _, term, trunc, _ = env.step(np.array([lever, 0.0, 0.0, 0.0], dtype=np.float32))
            assert not (term or trunc)
        sim = u.sim
        t = sim.base_rotation.T @ (sim.boom_tip - sim.base_position)
        rule = math.atan2(obs[st["swing_sin"]], obs[st["swing_cos"]]) + BOOM_AZIMUTH_AT_ZERO_SWING
        assert abs((math.atan2(t[1], t[0]) - rule + math.pi) % (2 * math.pi) - math.pi) < math.radians(0.5)
        seen.append(sim.joints[0])
    assert np.ptp(seen) > math.radians(20.0)  # the swing angles differ


def test_abort_gate_slews_toward_the_failing_outrigger_for_slew_s_then_sets_down(env):
    u = env.unwrapped
    st = u.observation_structure
    forces = support_force_indices(st)
    swing, xy = slew_geometry(u)
    net = _least_ratio_net(len(st) + 13)
    gate = AbortGate(make_policy("lift-sequenced", env), env, net=net, threshold=0.5, levers=RESPONSES["set-down"])
    slewing = AbortGate(
        make_policy("lift-sequenced", env), env, net=net, threshold=0.5, levers=RESPONSES["set-down"], slew_s=0.3
    )
    assert slewing.slew_steps == 3 and gate.slew_steps == 0
    obs0, _ = env.reset(seed=3)
    o = obs0.copy()
    i = int(np.argmax(obs0[forces[:4]]))
    o[forces[i]] = 0.0
    d = slew_direction(o, obs0, forces, swing, xy)
    assert d in (-1.0, 1.0)
    for g in (gate, slewing):
        g.predict(obs0)
    seen = [slewing.predict(o)[0] for _ in range(5)]
    for k, a in enumerate(seen):
        np.testing.assert_array_equal(a[:4], [d if k < 3 else 0.0, -1.0, -1.0, -1.0])
    np.testing.assert_array_equal(gate.predict(o)[0][:4], [0.0, -1.0, -1.0, -1.0])
    with pytest.raises(ValueError, match="slew_s"):
        AbortGate(make_policy("lift-sequenced", env), env, net=net, slew_s=-1.0)
    with pytest.raises(ValueError, match="slew_s needs the env"):
        AbortGate(make_policy("lift-sequenced", env), dict(st), net=net, scales=u.observation_scales, slew_s=1.0)


def test_lift_guarded_slew_is_the_tilt_guard_with_the_gates_swing(env):
    """``lift-guarded-slew``: nothing below SLEW_TILT_DEG of tilt; past it (latched) set-down with
    the swing toward the failing outrigger for SLEW_S, the same step as the gate's."""
    from agents.scripted import SET_DOWN, SLEW_S, SLEW_TILT_DEG, TiltGuard

    u = env.unwrapped
    st = u.observation_structure
    forces = support_force_indices(st)
    swing, xy = slew_geometry(u)
    guard = make_policy("lift-guarded-slew", env)
    assert isinstance(guard, TiltGuard) and guard.levers == SET_DOWN
    assert guard.slew_steps == round(SLEW_S / u.dt) == 10
    assert guard.threshold == pytest.approx(math.radians(SLEW_TILT_DEG))
    obs0, _ = env.reset(seed=3)
    guard.reset()
    o = obs0.copy()
    i = int(np.argmax(obs0[forces[:4]]))
    o[forces[i]] = 0.0
    d = slew_direction(o, obs0, forces, swing, xy)
    assert d in (-1.0, 1.0)
    roll = st["base_roll"]
    guard.predict(obs0)  # the episode's first observation, kept for the forces
    o[roll] = math.radians(SLEW_TILT_DEG - 0.5) / u.observation_scales[roll]
    guard.predict(o)
    assert guard.triggered() == [False]
    o[roll] = math.radians(SLEW_TILT_DEG + 0.5) / u.observation_scales[roll]
    seen = [guard.predict(o)[0] for _ in range(12)]
    assert guard.triggered() == [True]
    for k, a in enumerate(seen):
        np.testing.assert_array_equal(a[:4], [d if k < 10 else 0.0, -1.0, -1.0, -1.0])
    o[roll] = 0.0  # latched
    np.testing.assert_array_equal(guard.predict(o)[0][:4], [0.0, -1.0, -1.0, -1.0])


def test_outcome_counts_split_the_overturns_by_the_failure_and_its_time():
    """agents.gate.outcome_counts (the training set's figures in the gate's README): a failure
    is a finite failure time; an overturn counts "after" only when the episode reached it."""
    from agents.gate import outcome_counts

    def rec(t_f, end, over, ok=False):
        return {"failure_time": t_f, "time": np.array([0.0, end]), "overturned": over, "success": ok}

    recs = [rec(math.inf, 9.0, True), rec(5.0, 9.0, True), rec(5.0, 3.0, True), rec(5.0, 20.0, False, True)]
    recs.append(rec(5.0, 5.0, True))  # ended at the failure time: reached it (ground_failed's >=)
    assert outcome_counts(recs) == {
        "failure": 4,
        "overturned": 4,
        "overturned with a failure": 3,
        "overturned after a failure": 2,
        "success": 1,
    }


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--out", "/proc/x/gate"], "--out '/proc/x/gate': cannot write"),
        (["--cache", "/proc/x/cache"], "--cache '/proc/x/cache': cannot write"),
        (["--base", "bogus"], "--base must be a scripted operator"),
        (["--base", "oracle"], "--base must be a scripted operator"),
        (["--env", "CraneRecover-v1"], "a CraneLift id"),
        (["--seed0", "-1"], "must be >= 0"),
        (["--responses", "bogus"], "--responses must name"),
    ],
)
def test_the_gate_cli_refuses_bad_arguments_before_collecting_anything(argv, message, tmp_path, capsys):
    """Every argument checked before the collection (hours with the defaults): an unwritable
    --out used to raise only at the end."""
    from agents.gate import main

    args = ["--episodes", "2", "--select-episodes", "2", "--epochs", "1", "--workers", "1"]
    args += ["--cache", str(tmp_path / "cache"), "--out", str(tmp_path / "gate"), *argv]
    assert main(args) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "cache").exists()
