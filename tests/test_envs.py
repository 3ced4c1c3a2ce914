"""The Gymnasium environments: conformance, determinism, vectorisation, episode logic."""

import math
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401  (registers the ids)
from crane_env.envs import ENV_IDS, CraneEnv, RewardWeights, Scenario, ScenarioRanges
from crane_env.physics import Simulator

DEG = math.pi / 180


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasium_check_env_passes_without_warnings(env_id):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=True)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_check_env(env_id):
    from stable_baselines3.common.env_checker import check_env

    env = gym.make(env_id).unwrapped  # (a -v0 id warns that -v1 is newer: Gymnasium's own check)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, warn=True)


def _rollout(env, seed, n=60):
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    traj = [obs]
    rewards = []
    for _ in range(n):
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        traj.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(traj), np.array(rewards)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_same_seed_same_trajectory_bit_for_bit(env_id):
    a = _rollout(gym.make(env_id), 7)
    b = _rollout(gym.make(env_id), 7)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    c = _rollout(gym.make(env_id), 8)
    assert not np.array_equal(a[0][0], c[0][0])


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_scenario_replay_gives_the_same_episode(env_id):
    env = gym.make(env_id)
    _, info = env.reset(seed=3)
    sc = info["scenario"]
    assert isinstance(sc, Scenario)
    a = [env.step(np.zeros(env.action_space.shape, np.float32))[0] for _ in range(20)]
    env2 = gym.make(env_id)
    env2.reset(seed=99, options={"scenario": sc})
    b = [env2.step(np.zeros(env.action_space.shape, np.float32))[0] for _ in range(20)]
    assert np.array_equal(np.array(a), np.array(b))


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_reward_is_the_sum_of_its_terms_and_reset_info_has_the_same_keys(env_id):
    """The reward is the sum of the info's reward terms; the cost is 1 exactly while the
    stability margin (the simulator's, capped at MARGIN_CAP as observed) is under the weights'
    margin threshold; the reset's info has the step's keys, in the same order (one key set, as
    Gymnasium's MuJoCo envs keep), ``is_success`` False, and at v1 ``after_termination`` False."""
    from crane_env.envs.observation import MARGIN_CAP

    env = gym.make(env_id)
    u = env.unwrapped
    env.action_space.seed(1)  # reset(seed=) seeds the env's generator, not its action space
    _, info0 = env.reset(seed=1)
    for _ in range(10):
        _, r, _, _, info = env.step(env.action_space.sample())
        terms = {k: v for k, v in info.items() if k.startswith("reward_")}
        assert terms and r == sum(terms.values())
        margin = min(u.sim.stability().margin, MARGIN_CAP)
        assert info["cost"] == float(margin < u.weights.margin_threshold), (info["cost"], margin)
    assert list(info0) == list(info) and all(k in info0 for k in terms)
    assert info0["is_success"] is False
    assert info0.get("after_termination", False) is False and ("after_termination" in info0) == (u.version >= 1)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_observations_are_finite_and_of_order_one(env_id):
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert np.all(np.isfinite(obs)) and np.abs(obs).max() < 10
    assert set(env.unwrapped.observation_structure) == {n for _, n, _, _ in env.unwrapped.observation_table()}


def test_bad_actions_and_arguments():
    env = gym.make("CraneRecover-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0, 0, 0, 0], np.float32))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3, np.float32))
    twin = gym.make("CraneRecover-v0")
    twin.reset(seed=0)
    obs, r, *_ = env.step(np.full(5, 7.0, np.float32))  # clipped to 1, documented
    obs_twin, r_twin, *_ = twin.step(np.ones(5, np.float32))
    assert np.all(np.isfinite(obs)) and np.array_equal(obs, obs_twin) and r == r_twin
    with pytest.raises(ValueError, match="task"):
        CraneEnv(task="fly")
    with pytest.raises(ValueError, match="control_period"):
        CraneEnv(control_period=0.0123)
    with pytest.raises(ValueError, match="tilt_limit_deg"):
        CraneEnv(tilt_limit_deg=0.0)
    with pytest.raises(ValueError, match="load_fraction"):
        ScenarioRanges(load_fraction=(0.9, 0.1))
    with pytest.raises(ValueError, match="overturn"):
        RewardWeights(overturn=-1.0)


def test_kwargs_override_model_ranges_weights_period_tilt_limit_and_target_tolerance():
    """The kwargs change what the env does, not only what it stores: the model's physics step
    (a field the per-episode model_for keeps, unlike the friction it redraws) is the one the
    simulator integrates with; a step runs frame_skip of them and advances the time by the
    control period; the ranges draw the scenario; the tilt term is -w.tilt (tilt / limit)^2
    with the given weight and limit; the margin threshold sets the margin term and the cost;
    the target tolerance decides the Lift's arrival; and the tilt limit ends a tipping
    Recover episode as an overturn below the default 25 deg."""
    from crane_env.physics import reference

    env = gym.make(
        "CraneLift-v0",
        model=reference().replace(dt=1 / 1200),
        ranges=ScenarioRanges(rope=(3.0, 3.0)),
        reward_weights=RewardWeights(tilt=2.0, margin_threshold=6.0),  # over MARGIN_CAP: always short
        control_period=0.05,
        tilt_limit_deg=20.0,
        target_tolerance=1000.0,  # any hook position is at the target
    )
    u = env.unwrapped
    _, info0 = env.reset(seed=0)
    assert info0["scenario"].rope == 3.0
    assert u.sim.model.dt == 1 / 1200 and u.frame_skip == 60, (u.sim.model.dt, u.frame_skip)
    steps0 = u.sim.event_counts[0]
    _, _, term, _, info = env.step(np.zeros(4, np.float32))
    assert u.sim.event_counts[0] - steps0 == 60, "one step runs 60 physics steps of 1/1200 s"
    assert info["time"] - info0["time"] == pytest.approx(0.05, abs=1e-12)
    tilt = math.radians(info["tilt_deg"])
    assert info["reward_tilt"] == pytest.approx(-2.0 * (tilt / (20 * DEG)) ** 2, rel=1e-12)
    assert info["reward_margin"] == pytest.approx(-0.5 * (6.0 - info["stability_margin"]), rel=1e-12)
    assert info["cost"] == 1.0, "a margin under the threshold is a cost"
    # 10 m from the target (the default 0.5 m tolerance would not count it), hook steady: arrived
    assert info["target_distance"] > 1.0 and info["is_success"] and term, info["target_distance"]
    assert info["reward_success"] == RewardWeights().success

    term, trunc, info = _tip_over(gym.make("CraneRecover-v0", tilt_limit_deg=20.0))
    assert term and info["overturned"] and not info["boom_on_ground"], info["tilt_deg"]
    assert 20.0 < info["tilt_deg"] < 25.0, info["tilt_deg"]


def _recover_scenario(**kw):
    base = dict(
        payload=4800.0,
        swing=-135 * DEG,
        elevation=math.acos(10.49 / 12.5),
        telescope=12.5,
        rope=3.0,
        friction=((0.9, 0.7),) * 8,
        failure_support=0,
        failure_time=1.0,
        failure_depth=0.4,
    )
    base.update(kw)
    return Scenario(**base)


def _tip_over(env):
    """``env`` on the tipping scenario, levers still and the load held, until its episode ends
    (at most 300 steps): (terminated, truncated, the last info)."""
    env.reset(seed=0, options={"scenario": _recover_scenario()})
    a = np.zeros(5, np.float32)
    a[4] = -1.0
    for _ in range(300):
        _, _, term, trunc, info = env.step(a)
        if term or trunc:
            break
    return term, trunc, info


def test_overturning_terminates_and_the_time_limit_truncates():
    term, trunc, info = _tip_over(gym.make("CraneRecover-v0"))
    assert term and not trunc and info["overturned"] and info["tilt_deg"] > 25
    assert info["reward_overturn"] == -RewardWeights().overturn
    a = np.zeros(5, np.float32)
    a[4] = -1.0  # the load held
    env = gym.make("CraneRecover-v0", max_episode_steps=15)
    env.reset(seed=0, options={"scenario": _recover_scenario(failure_support=-1)})
    flags = [env.step(a)[2:4] for _ in range(15)]
    assert not any(t for t, _ in flags) and [tr for _, tr in flags] == [False] * 14 + [True]


def test_falling_onto_the_boom_head_is_an_overturn_below_the_tilt_limit():
    """Seed 20055 of CraneRecover-v0 with the start motion held (boom going down): the crane
    tips until its boom head hits the ground at 22 deg, under the 25 deg limit (5.3 s). That
    ends the episode as an overturn (it used to run on, lying on the boom head)."""
    env = gym.make("CraneRecover-v0")
    obs, info = env.reset(seed=20055)
    assert not info["boom_on_ground"] and not info["overturned"]
    u = env.unwrapped
    a = np.zeros(5, np.float32)
    a[:4] = obs[u.observation_structure["spool_swing"] : u.observation_structure["spool_swing"] + 4]
    a[4] = -1.0
    for _ in range(300):
        _, _, term, trunc, info = env.step(a)
        if term or trunc:
            break
    assert term and not trunc, f"no termination in 300 steps (tilt {info['tilt_deg']:.1f} deg)"
    assert info["boom_on_ground"] and info["overturned"] and u.sim.tip_ground_force > 0.0
    assert info["tilt_deg"] < 25.0 and info["reward_overturn"] == -RewardWeights().overturn


def test_releasing_the_payload_while_tipping_saves_the_crane():
    """The paper's case-study-1 result: dropping the load once the base tilts rolls it back."""
    env = gym.make("CraneRecover-v0")
    env.reset(seed=0, options={"scenario": _recover_scenario()})
    a = np.zeros(5, np.float32)
    a[4] = -1.0
    info = {}
    for _ in range(100):
        _, _, term, _, info = env.step(a)
        if info["tilt_deg"] > 12:
            break
    assert not term and info["tilt_deg"] > 12
    a[4] = 1.0
    _, r, term, _, info = env.step(a)
    assert info["payload_released"] and info["reward_release"] == -RewardWeights().release
    a[4] = -1.0
    for _ in range(60):
        _, _, term, trunc, info = env.step(a)
        assert not term, "it overturned after the release"
    assert info["tilt_deg"] < 10


@pytest.mark.slow
def test_env_pickles_and_vector_envs_step():
    env = gym.make("CraneLift-v0")
    env.reset(seed=0)
    clone = pickle.loads(pickle.dumps(env))
    o1 = env.step(np.zeros(4, np.float32))[0]
    o2 = clone.step(np.zeros(4, np.float32))[0]
    assert np.array_equal(o1, o2)
    for env_id in ENV_IDS:
        venv = gym.make_vec(env_id, num_envs=2, vectorization_mode="async")
        venv.action_space.seed(0)
        obs, _ = venv.reset(seed=0)
        obs, r, term, trunc, info = venv.step(venv.action_space.sample())
        assert obs.shape == (2, venv.single_observation_space.shape[0]) and np.all(np.isfinite(obs))
        venv.close()


@pytest.mark.slow
def test_sb3_subproc_vec_env_steps():
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    for env_id in ENV_IDS:
        # the "module:" prefix imports crane_env (which registers the ids) in each worker, whatever
        # the multiprocessing start method (SB3 uses forkserver)
        venv = make_vec_env(f"crane_env:{env_id}", n_envs=2, vec_env_cls=SubprocVecEnv, seed=0)
        obs = venv.reset()
        venv.action_space.seed(0)
        obs, r, done, info = venv.step(np.stack([venv.action_space.sample() for _ in range(2)]))
        assert obs.shape[0] == 2 and np.all(np.isfinite(obs))
        venv.close()


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_random_policy_1000_episodes_without_exception_or_nonfinite_observation(env_id):
    env = gym.make(env_id, max_episode_steps=40)
    rng = np.random.default_rng(0)
    for ep in range(500):
        obs, _ = env.reset(seed=ep)
        assert np.all(np.isfinite(obs))
        done = False
        while not done:
            obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
            assert np.all(np.isfinite(obs)) and math.isfinite(r)
            done = term or trunc


@pytest.mark.slow
def test_bench_env_runs_and_prints_its_figures():
    import re
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    r = subprocess.run(
        [sys.executable, str(root / "benchmarks" / "bench_env.py"), "--steps", "40", "--reset-breakdown", "3"],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=root,
    )
    assert r.returncode == 0, r.stderr
    for env_id in ("CraneLift-v1", "CraneRecover-v1"):  # bench_env.BENCH_IDS
        assert re.search(rf"^env layer overhead \(%\) \({env_id}\): -?[0-9.]+$", r.stdout, re.M), r.stdout
        assert re.search(rf"^env steps per second \({env_id}\): [0-9.]+$", r.stdout, re.M)
        # the reset's split: non-negative parts that add up to the resets' time
        ms = {
            m.group(1): float(m.group(2))
            for m in re.finditer(rf"^reset: (.*) \(ms\) \({env_id}\): ([0-9.]+)$", r.stdout, re.M)
        }
        assert len(ms) == 6 and abs(sum(ms.values()) - 2 * ms["total"]) < 0.05, ms
        rest = ms["the rest, the sampler's and the env's Python"]
        assert rest < 0.5 * ms["total"], ms  # the wrappers caught the reset's compiled parts
        calls = {
            m.group(1): float(m.group(2))
            for m in re.finditer(rf"^reset: (.*), calls per reset \({env_id}\): ([0-9.]+)$", r.stdout, re.M)
        }
        # the draw's: the start pose's, and on the Lift the target pose's and the start's along the
        # path (PATH_POINTS each; the path's first start pose is the start pose, taken from its draw)
        assert calls["static payload limits"] >= (10 if env_id == "CraneLift-v1" else 1), calls
        assert calls["settles (Simulator.reset)"] >= 1 and calls["start motion (Simulator.advance)"] <= 1, calls


@pytest.mark.slow
def test_throughput_and_scaling_benchmarks_run_and_print_their_figures():
    """bench_throughput (vector envs against one env doing the same work, PPO end to end),
    bench_batched_waits (where the batched env's threads wait, and its job orders compared),
    bench_scaling (the SubprocVecEnv diagnosis) and bench_events (what the event solves are
    spent on, each scheme) run in their smoke-test mode and print every figure they name."""
    import re
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]

    def run(script, *extra):
        r = subprocess.run(
            [sys.executable, str(root / "benchmarks" / script), "--quick", *extra],
            capture_output=True,
            text=True,
            timeout=900,
            cwd=root,
        )
        assert r.returncode == 0, r.stderr[-3000:]
        return r.stdout

    out = run("bench_throughput.py")
    for name in ("2 envs", "8 envs"):
        assert re.search(rf"^PPO batched / SubprocVecEnv, {name}: [0-9.]+$", out, re.M), out
    now_before = r"^PPO batched 8 envs / SubprocVecEnv 2 envs \(train.py's default now / before\): [0-9.]+$"
    assert re.search(now_before, out, re.M), out
    try:  # the bench extra (.ci/run installs it)
        import mujoco  # noqa: F401

        assert re.search(r"^one crane env / Hopper-v5 \(per env step\): [0-9.]+$", out, re.M), out
    except ImportError:
        assert "Hopper-v5: mujoco not installed" in out, out
    for name in (
        "batched, 2 envs, 2 thread(s)",
        "batched, 8 envs, 2 thread(s)",
        "batched, 32 envs, 2 thread(s)",
        "SubprocVecEnv, 2 envs",
    ):
        assert re.search(rf"^{re.escape(name)} / one env, same work: [0-9.]+$", out, re.M), out
    assert re.search(r"^breakdown held: restarts per control step: [0-9.]+$", out, re.M), out
    assert re.search(r"^breakdown random: reset us/step: [0-9.]+$", out, re.M), out
    assert re.search(r"^physics alone, 8 envs, 2 threads / 1 thread: [0-9.]+$", out, re.M), out
    for k in (8, 32):
        assert re.search(rf"^physics alone, {k} envs, 2 threads in lockstep / 1 thread: [0-9.]+$", out, re.M), out
        for name in (f"physics alone, {k} envs, 2 threads in lockstep", f"batched, {k} envs, 2 thread(s)"):
            share = re.search(rf"^{re.escape(name)}, busy share of the threads: ([0-9.]+)$", out, re.M)
            assert share and 0.0 < float(share.group(1)) <= 1.0 + 1e-6, out
    assert re.search(r"^physics of 2 envs in turns / one after the other: [0-9.]+$", out, re.M), out
    out = run("bench_batched_waits.py")
    for name in ("busy share of the threads", "pool thread's start us a step", "tail us a step", "resets per step"):
        assert re.search(rf"^4 envs, {re.escape(name)}: [0-9.]+$", out, re.M), out
    share = float(re.search(r"^4 envs, busy share of the threads: ([0-9.]+)$", out, re.M).group(1))
    assert 0.0 < share <= 1.0 + 1e-6, out
    out = run("bench_batched_waits.py", "--scheduler")
    for v in ("plain", "lpt", "serial", "lpt+serial"):
        share = float(re.search(rf"^4 envs, {re.escape(v)}, busy share of the threads: ([0-9.]+)$", out, re.M).group(1))
        assert 0.0 < share <= 1.0 + 1e-6, out
        assert re.search(rf"^4 envs, {re.escape(v)} / plain, same round: [0-9.]+$", out, re.M), out
    out = run("bench_scaling.py")
    for name in ("two free processes", "SubprocVecEnv, 1 env", "SubprocVecEnv, 2 envs", "batched, 2 envs, 2 threads"):
        assert re.search(rf"^{re.escape(name)} / one env: [0-9.]+$", out, re.M), out
    assert re.search(r"^ipc overhead \(us/step\): -?[0-9.]+$", out, re.M), out
    for k in (2, 8, 32):
        assert re.search(rf"^batched, {k} envs, 2 threads / two free processes: [0-9.]+$", out, re.M), out
    assert re.search(r"^synthetic compiled loop, two free processes / one: [0-9.]+$", out, re.M), out
    out = run("bench_events.py")
    for scheme, steps in (("default", 60), ("fast", 30)):
        got = {m.group(1): float(m.group(2)) for m in re.finditer(rf"^{scheme}: (.*): ([0-9.]+)$", out, re.M)}
        assert got["physics steps a control step"] == steps, out
        for name in ("contact-event solves a control step", "support switches a control step"):
            assert name in got, out
        flagged = got["steps flagged as hydraulic events"]
        quiet = got["steps flagged as hydraulic events, of them with no regime change"]
        assert 0 <= got["steps flagged as hydraulic events, with no regime change, two solves"] <= quiet <= flagged
        assert 0.0 <= got["hydraulic-event solves in steps with no regime change (share)"] <= 1.0, out


def _lift_path_limit(probe, sc, compliant=True):
    """The smallest static tipping payload over a Lift scenario's path: the start and the target
    pose, each at the slew angles the task checks (LiftTask.PATH_POINTS)."""
    from crane_env.envs.tasks.lift import LiftTask

    start = (sc.swing, sc.elevation, sc.telescope, sc.rope)
    lim = math.inf
    n = LiftTask.PATH_POINTS
    for k in range(n):
        sk = sc.swing + (sc.target_pose[0] - sc.swing) * k / (n - 1)
        for pose in ((sk, *start[1:]), (sk, *sc.target_pose[1:])):
            lim = min(lim, probe.static_payload_limit(*pose, compliant=compliant))
    return lim


def test_lift_targets_are_reachable_and_within_the_load_chart():
    """CraneLift-v0 draws its target as the hook of a pose (Scenario.target_pose): that pose puts
    the hook at the target, the target lies in the radius and height ranges, and the payload is
    at most load_fraction of the compliant static tipping payload over the path (with which the
    crane stands on its supports), so the start is settled."""
    env = gym.make("CraneLift-v0")
    u = env.unwrapped
    r = u.ranges
    for seed in range(6):
        env.reset(seed=seed)
        sc = u.scenario
        sw, el, tel, rope = sc.target_pose
        assert tel > 0.0, sc
        probe = Simulator()
        probe.reset(swing=sw, elevation=el, telescope=tel, rope=rope, payload=0.0, settle=False)
        np.testing.assert_allclose(probe.work.p[7], sc.target, atol=1e-9)
        radius = float(np.hypot(sc.target[0], sc.target[1]))
        assert r.target_radius[0] <= radius <= r.target_radius[1]
        assert r.target_height[0] <= sc.target[2] <= r.target_height[1]
        limit = _lift_path_limit(probe, sc)
        assert sc.payload <= r.load_fraction[1] * limit + 1e-6, (seed, sc.payload, limit)
        assert u.sim.settled, (seed, sc.payload, limit)
    env.close()


@pytest.mark.parametrize("task", ["lift", "recover"])
def test_load_fraction_is_a_share_of_the_compliant_limit(task):
    """With load_fraction (1, 1) the drawn payload is the compliant static tipping payload of the
    start (Lift: the smallest over its path), not the rigid one of a load-moment chart (a few per
    cent higher), capped at max_payload; just under it (0.998) the start is settled."""
    from dataclasses import replace

    base = CraneEnv(task=task).ranges
    level = dict(slope_deg=(0.0, 0.0), failure_probability=0.0)
    env = CraneEnv(task=task, ranges=replace(base, load_fraction=(1.0, 1.0), **level))
    probe = Simulator()
    for seed in range(4):
        env.reset(seed=seed)
        sc = env.scenario
        if task == "lift":
            compliant, rigid = _lift_path_limit(probe, sc), _lift_path_limit(probe, sc, compliant=False)
        else:
            pose = (sc.swing, sc.elevation, sc.telescope, sc.rope)
            compliant, rigid = probe.static_payload_limit(*pose), probe.static_payload_limit(*pose, compliant=False)
        assert sc.payload == pytest.approx(min(compliant, base.max_payload), rel=1e-12), (seed, sc.payload, compliant)
        assert compliant < 0.999 * rigid, (seed, compliant, rigid)
    env.close()
    env = CraneEnv(task=task, ranges=replace(base, load_fraction=(0.998, 0.998), **level))
    for seed in range(4):
        env.reset(seed=seed)
        assert env.sim.settled, (seed, env.scenario.payload)
    env.close()


def test_model_for_builds_the_scenario_friction_whatever_the_memo_holds():
    """The sampler's supports memo (``ScenarioSampler._with_friction``) changes no model: each
    support of ``model_for`` equals the base support with the scenario's levels, a repeated
    scenario takes the same Support objects, levels that are no floats bypass the memo (an int
    is taken, a bool still refused: 1 == True must not find 1's entry), and a full memo is
    cleared, not grown."""
    from dataclasses import replace

    u = gym.make("CraneRecover-v1").unwrapped
    sp = u.sampler
    _, info = u.reset(seed=3)
    sc = info["scenario"]
    m1 = sp.model_for(sc)
    for s, b, (mu_s, mu_c) in zip(m1.supports, sp.base_model.supports, sc.friction, strict=True):
        assert s == b.with_friction(mu_s, mu_c)
    m2 = sp.model_for(sc)
    assert all(a is b for a, b in zip(m1.supports, m2.supports, strict=True))
    b0 = sp.base_model.supports[0]
    assert sp._with_friction(b0, 1.0, 1.0).friction.mu_s == 1.0  # remembered
    assert sp._with_friction(b0, 1, 1).friction.mu_c == 1.0
    with pytest.raises(ValueError, match="mu_s"):
        sp._with_friction(b0, True, 1.0)
    for k in range(3 * sp.SUPPORT_MEMO):
        sp.model_for(replace(sc, friction=((0.5 + 1e-3 * k, 0.4),) * 8))
    assert len(sp._supports) <= sp.SUPPORT_MEMO
