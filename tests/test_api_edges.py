"""Bad input at the Gymnasium surface gets a ValueError naming what is wrong, never a TypeError
from deep inside, a silently wrong value or a half-done reset; the vector envs take Gymnasium
1.x's partial reset and render their sub-envs."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401
from crane_env.envs import CraneEnv, Scenario
from crane_env.envs.scenario import RewardWeights, ScenarioRanges
from crane_env.envs.vector import CraneSB3VecEnv, CraneVectorEnv


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"swing": 5}, "swing"),
        ({"swing": "ab"}, "swing"),
        ({"telescope": (10.0, "x")}, "telescope"),
        ({"load_fraction": 0.5}, "load_fraction"),
        ({"pad_friction": 0.5}, "pad_friction"),
        ({"max_payload": "100"}, "max_payload"),
        ({"max_payload": None}, "max_payload"),
        ({"failure_probability": "0.5"}, "failure_probability"),
        ({"moving_probability": True}, "moving_probability"),
        ({"friction": "high"}, "friction"),
        ({"friction": {"high", "low"}}, "friction"),  # a set's order would change the draws
    ],
)
def test_scenario_ranges_refuse_wrong_kinds_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=f"ScenarioRanges.{field}"):
        ScenarioRanges(**kwargs)
    with pytest.raises(ValueError, match=field):
        gym.make("CraneLift-v1", ranges=kwargs)


def test_scenario_ranges_store_what_they_were_given_as_numbers_and_pairs():
    r = ScenarioRanges(swing=[-1, 1], telescope=np.array([10.0, 12.0]), max_payload=5000, friction=["high"])
    assert r.swing == (-1.0, 1.0) and r.telescope == (10.0, 12.0) and r.friction == ("high",)
    assert type(r.max_payload) is float and r.max_payload == 5000.0
    assert type(RewardWeights(alive=1).alive) is float
    for bad in ("0.1", None, True):
        with pytest.raises(ValueError, match="RewardWeights.alive"):
            RewardWeights(alive=bad)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"control_period": float("nan")}, "control_period"),
        ({"control_period": float("inf")}, "control_period"),
        ({"control_period": "0.1"}, "control_period"),
        ({"control_period": None}, "control_period"),
        ({"control_period": 1e308}, "control_period"),
        ({"control_period": 1e4}, "control_period"),
        ({"tilt_limit_deg": None}, "tilt_limit_deg"),
        ({"target_tolerance": "0.5"}, "target_tolerance"),
        ({"target_tolerance": None}, "target_tolerance"),
        ({"release_action": "no"}, "release_action"),
    ],
)
def test_env_arguments_of_the_wrong_kind_are_value_errors_naming_them(kwargs, field):
    with pytest.raises(ValueError, match=field):
        CraneEnv(task="recover", version=1, **kwargs)


def test_numbers_at_the_edges_of_their_kind_are_refused_or_taken_as_meant():
    """A finite range whose span overflows, a weight that would make the reward infinite, a
    version given as a bool or a float: ValueErrors naming the field. A float32 control period
    is the period it rounds from."""
    with pytest.raises(ValueError, match="ScenarioRanges.swing"):
        CraneEnv(task="lift", version=1, ranges={"swing": (-1e308, 1e308)})
    with pytest.raises(ValueError, match="ScenarioRanges.target_swing"):
        CraneEnv(task="lift", version=1, ranges={"target_swing": (-1e308, 1e308)})
    for bad in (1e308, 1e10, -1.0, float("nan")):
        with pytest.raises(ValueError, match="RewardWeights.effort"):
            RewardWeights(effort=bad)
    assert RewardWeights(effort=1e9).effort == 1e9
    for bad in (True, 1.0, np.bool_(True)):
        with pytest.raises(ValueError, match="version"):
            CraneEnv(task="recover", version=bad)
    assert CraneEnv(task="recover", version=np.int64(1)).version == 1
    env = CraneEnv(task="recover", version=1, control_period=np.float32(0.1))
    assert env.frame_skip == CraneEnv(task="recover", version=1).frame_skip == 60


def test_ranges_whose_usable_start_poses_are_rare_are_refused_or_always_give_an_episode():
    """A range whose start poses are rarely usable (hook too low, payload too small) either
    gives an episode at every seed (the draw keeps drawing: with 50 draws seeds 1, 20, 26 and
    32 raised at reset after the construction had accepted the range) or is refused at
    construction, naming the fields to check."""
    env = CraneEnv(task="recover", version=1, ranges={"elevation_deg": (0.0, 5.0)})
    for seed in (1, 20, 26, 32):
        env.reset(seed=seed)
        sc = env.scenario
        assert sc.payload > 100.0 and env.sampler.nominal_hook(sc.swing, sc.elevation, sc.telescope, sc.rope)[2] > 1.0
    # the probe draws at most 400 poses for its 8 scenarios (a share under 2 % otherwise): a
    # usable pose in 8 of 2,521 (a share of 0.3 %), in none
    for ranges, why in (
        ({"load_fraction": (0.003, 0.003)}, r"only [0-7] of 400 start poses drawn were usable"),
        ({"elevation_deg": (0.0, 1.0)}, "only 0 of 400 start poses drawn were usable"),
    ):
        with pytest.raises(ValueError, match=why) as err:
            CraneEnv(task="recover", version=1, ranges=ranges)
        assert "load_fraction, max_payload" in str(err.value)
    # a reset that finds none in its limit (2,000 draws) says so, naming the fields: a boom
    # level with the long rope never hangs the hook 1 m above the ground
    env.sampler.ranges = dataclasses.replace(env.sampler.ranges, elevation_deg=(0.0, 0.0), rope=(8.0, 8.0))
    with pytest.raises(ValueError, match="no usable start pose in 2000 draws.*load_fraction, max_payload"):
        env.sampler.sample(np.random.default_rng(0))


def test_a_release_lever_is_refused_where_the_task_has_no_release_cost():
    """Lift's reward has no release term: a release lever there would drop the load for free."""
    with pytest.raises(ValueError, match="release_action is a Recover option"):
        gym.make("CraneLift-v1", release_action=True)
    assert gym.make("CraneLift-v1", release_action=False).action_space.shape == (4,)
    assert gym.make("CraneRecover-v1", release_action=False).action_space.shape == (4,)


def test_a_difficulty_beside_ranges_that_replace_its_ranges_is_refused():
    with pytest.raises(ValueError, match="difficulty"):
        gym.make("CraneRecover-v1", difficulty="hard", ranges=ScenarioRanges())
    hard = gym.make("CraneRecover-v1", difficulty="hard", ranges={"slope_deg": (0.0, 1.0)}).unwrapped.ranges
    assert hard.slope_deg == (0.0, 1.0)
    assert hard.load_fraction == CraneEnv.default_ranges("recover", 1, "hard").load_fraction


def test_actions_of_the_wrong_shape_or_kind_and_huge_levers():
    env = gym.make("CraneLift-v1").unwrapped
    env.reset(seed=0)
    for bad in (np.zeros((1, 4)), np.zeros((4, 1)), 0.5, [0.0, 0.0, 0.0]):
        with pytest.raises(ValueError, match=r"shape \(4,\)"):
            env.step(bad)
    # a dict, strings and complex numbers (whose imaginary part, even an infinite one, a float
    # conversion would drop with a warning) are not levers
    for bad in (
        {"a": 1},
        ["1", "0", "0", "0"],
        np.array([1j, 0, 0, 0]),
        np.array([complex(1, np.inf), 0, 0, 0]),
        np.array([np.complex128(1 + 2j), 0, 0, 0], dtype=object),
        np.array(["1", 0, 0, 0], dtype=object),
    ):
        with pytest.raises(ValueError, match="4 real numbers"):
            env.step(bad)
    twin = gym.make("CraneLift-v1").unwrapped
    twin.reset(seed=0)
    # finite levers so large that their sum would overflow are levers at full travel
    o1, r1, *_ = env.step(np.array([1e308, 1e308, 0.0, 0.0]))
    o2, r2, *_ = twin.step(np.array([1.0, 1.0, 0.0, 0.0]))
    assert np.array_equal(o1, o2) and r1 == r2
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([1e308, np.nan, 0.0, 0.0]))
    t = env.sim.t
    env.step(np.array([0, 0, 0, 0], dtype=object))  # real numbers as objects are levers
    assert env.sim.t > t


def test_reset_options_are_checked_and_a_refused_scenario_leaves_no_half_reset_episode():
    env = gym.make("CraneRecover-v1").unwrapped
    _, info = env.reset(seed=0)
    sc = info["scenario"]
    d = sc.to_dict()
    with pytest.raises(ValueError, match="options must be a dict"):
        env.reset(options="abc")
    with pytest.raises(ValueError, match="scenaro"):
        env.reset(options={"scenaro": sc})  # a typo is not ignored
    with pytest.raises(ValueError, match="bogus"):
        env.reset(options={"scenario": {**d, "bogus": 1}})
    with pytest.raises(ValueError, match="is not a Scenario"):
        env.reset(options={"scenario": {"payload": 100.0}})
    with pytest.raises(ValueError, match="payload"):
        env.reset(options={"scenario": {**d, "payload": "100"}})
    with pytest.raises(ValueError, match="failure_support"):
        dataclasses.replace(sc, failure_support=1.5)
    with pytest.raises(ValueError, match="friction"):
        dataclasses.replace(sc, friction=((0.5,),) * 8)
    with pytest.raises(ValueError, match="initial_voltages"):
        dataclasses.replace(sc, initial_voltages=5.0)
    with pytest.raises(ValueError, match="failure_depth"):
        dataclasses.replace(sc, failure_depth="deep")
    lift = gym.make("CraneLift-v1").unwrapped
    _, info = lift.reset(seed=0)
    for bad in (1.0, ("a", "b", "c"), (0.0, 0.0)):
        with pytest.raises(ValueError, match="LiftScenario.target"):
            dataclasses.replace(info["scenario"], target=bad)
    # a scenario refused by the simulator's reset (a rope out of range) after the model was set:
    # the env asks for a reset instead of running the old episode on the new model
    env.reset(seed=0)
    env.step(np.zeros(5))
    with pytest.raises(ValueError, match="rope"):
        env.reset(options={"scenario": dataclasses.replace(sc, rope=0.5, failure_support=-1)})
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(5))
    obs, info = env.reset(seed=0)  # and a good reset is the same as a fresh env's
    fresh = gym.make("CraneRecover-v1").unwrapped
    obs_f, _ = fresh.reset(seed=0)
    assert np.array_equal(obs, obs_f)
    assert isinstance(info["scenario"], Scenario)


def test_the_batched_vector_env_resets_only_the_masked_envs():
    """Gymnasium 1.x's partial reset, as its SyncVectorEnv does it, bit for bit."""
    z = np.zeros((3, 5), np.float32)
    sync = gym.make_vec("CraneRecover-v1", num_envs=3, vectorization_mode="sync")
    bat = CraneVectorEnv("CraneRecover-v1", num_envs=3, n_threads=2)
    out = []
    for v in (sync, bat):
        v.reset(seed=0)
        v.step(z)
        v.step(z)
        opts = {"reset_mask": np.array([True, False, False])}
        obs, info = v.reset(seed=5, options=opts)
        if v is bat:
            assert "reset_mask" in opts  # the caller's options are left alone (SyncVectorEnv pops it)
        assert info["_time"].tolist() == [True, False, False]
        o2, r2, *_ = v.step(z)
        out.append((obs, o2, r2))
    for a, b in zip(out[0], out[1], strict=True):
        assert np.array_equal(a, b)
    with pytest.raises(ValueError, match="reset_mask"):
        bat.reset(options={"reset_mask": np.array([False, False, False])})
    with pytest.raises(ValueError, match="reset_mask"):
        bat.reset(options={"reset_mask": np.array([1, 0, 0])})
    sync.close()
    bat.close()


def test_the_vector_faces_check_the_batch_of_actions_and_their_arguments():
    bat = CraneVectorEnv("CraneRecover-v1", num_envs=2, n_threads=1)
    bat.reset(seed=0)
    for bad in (0.0, np.zeros((3, 5)), np.zeros((2, 4)), np.zeros(5)):
        with pytest.raises(ValueError, match="actions must have shape"):
            bat.step(bad)
    # a NaN in the last row is refused before the first row's env moves or drops its load
    t0 = [e.sim.t for e in bat.envs]
    bad = np.zeros((2, 5))
    bad[0, 4] = 1.0  # env 0 would release its payload
    bad[1, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        bat.step(bad)
    assert [e.sim.t for e in bat.envs] == t0 and bat.envs[0].sim.payload > 0.0
    bat.close()
    sb3 = CraneSB3VecEnv("CraneRecover-v1", num_envs=2, n_threads=1)
    sb3.reset()
    for bad in (np.zeros((3, 5)), np.zeros((1, 5)), 0.0):
        with pytest.raises(ValueError, match="actions must have shape"):
            sb3.step(bad)
    sb3.close()
    for kw, field in (
        ({"num_envs": 2.5}, "num_envs"),
        ({"num_envs": 0}, "num_envs"),
        ({"n_threads": 0}, "n_threads"),
        ({"env_kwargs": {"max_episode_steps": 0}}, "max_episode_steps"),
        ({"env_kwargs": {"max_episode_steps": None}}, "max_episode_steps"),
        ({"env_id": 3}, "env_id"),
    ):
        with pytest.raises(ValueError, match=field):
            CraneVectorEnv(**{"env_id": "CraneRecover-v1", "num_envs": 2, **kw})


def test_the_batched_vector_env_renders_its_sub_envs():
    bat = CraneVectorEnv("CraneLift-v1", num_envs=2, n_threads=1, env_kwargs={"render_mode": "rgb_array"})
    assert bat.render_mode == "rgb_array" and bat.metadata["render_fps"] == 10
    assert bat.metadata["render_modes"] is not CraneVectorEnv.metadata["render_modes"]  # its own copy
    bat.reset(seed=0)
    frames = bat.render()
    assert isinstance(frames, tuple) and len(frames) == 2
    assert all(f.dtype == np.uint8 and f.shape == (480, 640, 3) for f in frames)
    for i, f in enumerate(frames):  # env i's own frame: the single env on seed i renders the same
        single = gym.make("CraneLift-v1", render_mode="rgb_array")
        single.reset(seed=i)
        assert np.array_equal(f, single.render()), i
        single.close()
    assert not np.array_equal(frames[0], frames[1])  # two scenarios, two pictures
    bat.close()
    plain = CraneVectorEnv("CraneLift-v1", num_envs=2, n_threads=1)
    assert plain.render_mode is None and plain.render() is None
    plain.close()


def test_check_starts_finds_a_start_the_slope_unsettles_and_it_settles_level(benchmark_script, capsys):
    """``benchmarks/check_starts.py`` (the env docstring's unsettled-start figures): seed 38 of
    CraneRecover-v1 "standard" starts unsettled on its slope, settles with the slope set to 0,
    and overturns with no ground failure and the valves closed; seed 39 settles."""
    mod = benchmark_script("check_starts")
    assert mod.unsettled("CraneRecover-v1", "standard", range(38, 40)) == [38]
    assert mod.replay("CraneRecover-v1", "standard", 38) == (True, True)
    assert mod.main(["--ids", "CraneRecover-v1", "--difficulties", "easy", "--episodes", "2"]) == 0
    assert "CraneRecover-v1 easy: 0 of 2 starts unsettled (seeds 0-1)" in capsys.readouterr().out


# ----------------------------------------------------------------- found by an adversarial review
def test_a_lift_target_must_be_given_finite_and_near_the_crane():
    """A huge target made the distance inf and the progress inf - inf: a NaN reward at v0, a
    free +1 a step at v1; a replayed dict without a target stood at the world origin."""
    for eid in ("CraneLift-v0", "CraneLift-v1"):
        env = gym.make(eid)
        env.reset(seed=3)
        sc = env.unwrapped.scenario.to_dict()
        for target in ((1e200, 0.0, 0.0), (0.0, -2e4, 0.0), (0.0, 0.0, np.nan), (1.0, 2.0)):
            with pytest.raises(ValueError, match=r"LiftScenario\.target"):
                env.reset(options={"scenario": {**sc, "target": target}})
        with pytest.raises(ValueError, match=r"LiftScenario\.target is required"):
            env.reset(options={"scenario": {k: v for k, v in sc.items() if k != "target"}})
        for pose in (("a", "b", "c", "d"), (0.0, np.nan, 1.0, 1.0), (0.0, 1.0)):
            with pytest.raises(ValueError, match=r"LiftScenario\.target_pose"):
                env.reset(options={"scenario": {**sc, "target_pose": pose}})
        obs, info = env.reset(options={"scenario": sc})  # the drawn one replays
        obs, r, *_, info = env.step(np.zeros(4))
        assert np.isfinite(r) and np.isfinite(info["target_distance"])
        env.close()


def test_swing_ranges_stay_within_the_simulators_angles():
    """The simulator refuses |swing| > 1e4 rad; a range reaching past it passed construction and
    failed later resets."""
    with pytest.raises(ValueError, match=r"ScenarioRanges\.swing"):
        ScenarioRanges(swing=(9990.0, 10000.5))
    with pytest.raises(ValueError, match=r"swing \+ ScenarioRanges\.target_swing"):
        ScenarioRanges(swing=(9990.0, 9999.0), target_swing=(0.0, 2.0))
    assert ScenarioRanges(swing=(-1e4, 1e4), target_swing=(0.0, 0.0)).swing == (-1e4, 1e4)


def test_a_physics_step_that_makes_a_control_step_too_many_steps_is_refused_at_construction():
    from crane_env.physics import reference

    with pytest.raises(ValueError, match=r"control_period.*CraneModel\.dt"):
        CraneEnv(model=reference().replace(dt=1e-12))
    env = CraneEnv(model=reference().replace(dt=1e-4), control_period=0.1)
    assert env.frame_skip == 1000


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: CraneEnv(control_period=10**400), "control_period"),
        (lambda: CraneEnv(tilt_limit_deg=10**400), "tilt_limit_deg"),
        (lambda: RewardWeights(alive=10**400), r"RewardWeights\.alive"),
        (lambda: ScenarioRanges(max_payload=10**400), r"ScenarioRanges\.max_payload"),
        (lambda: CraneEnv(task=["lift"]), "task"),
        (lambda: CraneVectorEnv(["CraneLift-v1"], 2), "env_id"),
    ],
)
def test_huge_ints_and_lists_are_value_errors_naming_the_argument(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_huge_int_levers_and_float_seeds_are_value_errors():
    env = gym.make("CraneRecover-v1")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="real numbers"):
        env.step([10**400, 0, 0, 0, 0])
    vec = CraneVectorEnv("CraneRecover-v1", num_envs=2, n_threads=1)
    for seed in (1.5, "x", True):
        with pytest.raises(ValueError, match="seed must be"):
            vec.reset(seed=seed)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="real numbers"):
        vec.step(np.array([[10**400, 0, 0, 0, 0], [0, 0, 0, 0, 0]], dtype=object))
    vec.close()
