"""The batched vector envs: each sub-env bit-identical to the single env with the same seed,
threads change nothing, Gymnasium next-step autoreset and SB3 VecEnv semantics."""

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401
from crane_env.envs.sampler import PREROLL
from crane_env.envs.vector import CraneSB3VecEnv, CraneVectorEnv

N, STEPS = 3, 40


def _actions(env_id, n, steps, seed=0):
    rng = np.random.default_rng(seed)
    dim = 5 if env_id == "CraneRecover-v0" else 4
    a = rng.uniform(-1, 1, (steps, n, dim)).astype(np.float32)
    if dim == 5:
        a[..., 4] = np.where(rng.random((steps, n)) < 0.05, 1.0, -1.0)
    return a


def _single(env_id, seed, actions, max_steps=None):
    """The reference: one gym.make env, reset by hand at the next step after an episode ends."""
    env = gym.make(env_id, max_episode_steps=max_steps) if max_steps else gym.make(env_id)
    obs, _ = env.reset(seed=seed)
    out = [(obs, 0.0, False, False)]
    done = False
    for a in actions:
        if done:
            obs, _ = env.reset()
            r, term, trunc = 0.0, False, False
        else:
            obs, r, term, trunc, _ = env.step(a)
        out.append((obs, r, term, trunc))
        done = term or trunc
    return out


@pytest.mark.parametrize("env_id", ["CraneRecover-v0", "CraneLift-v0"])
@pytest.mark.parametrize("threads", [1, 2])
def test_each_sub_env_follows_the_single_env_bit_for_bit(env_id, threads):
    acts = _actions(env_id, N, STEPS)
    venv = CraneVectorEnv(env_id, num_envs=N, n_threads=threads, env_kwargs={"max_episode_steps": 15})
    obs, _ = venv.reset(seed=10)
    traj = [[(obs[i], 0.0, False, False)] for i in range(N)]
    for a in acts:
        obs, r, term, trunc, _ = venv.step(a)
        for i in range(N):
            traj[i].append((obs[i], r[i], term[i], trunc[i]))
    venv.close()
    for i in range(N):
        ref = _single(env_id, 10 + i, acts[:, i], max_steps=15)
        for k, (got, want) in enumerate(zip(traj[i], ref, strict=True)):
            np.testing.assert_array_equal(got[0], want[0], err_msg=f"env {i} step {k}")
            assert got[1:] == want[1:], (i, k)
    # the time limit cut episodes, so the autoreset path was exercised
    assert any(t[3] for t in traj[0])


def test_autoreset_is_next_step_and_infos_are_batched():
    venv = CraneVectorEnv("CraneRecover-v0", num_envs=2, n_threads=2, env_kwargs={"max_episode_steps": 3})
    venv.reset(seed=0)
    a = np.zeros((2, 5), np.float32)
    a[:, 4] = -1
    for _ in range(3):
        _, r, term, trunc, infos = venv.step(a)
    assert trunc.all() and "tilt_deg" in infos and infos["_tilt_deg"].all()
    assert np.all(infos["time"] >= 0.3 - 1e-9)  # three steps of 0.1 s into the episode
    obs, r, term, trunc, infos = venv.step(a)  # the reset step
    assert np.all(r == 0.0) and not term.any() and not trunc.any()
    # a fresh episode: at its start (0 s, or PREROLL s after a start motion), not 0.1 s on
    assert all(min(abs(t), abs(t - PREROLL)) < 1e-9 for t in infos["time"]), infos["time"]
    assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    assert venv.observation_space.shape == (2, 43) and venv.action_space.shape == (2, 5)
    with pytest.raises(ValueError, match="rows"):
        venv.step(np.zeros((3, 5)))
    venv.close()


def test_gym_make_vec_builds_the_batched_env_and_it_matches_sync_vector_env():
    """Every id's ``vector_entry_point``: ``gym.make_vec`` with no mode gives the batched env, with
    the caller's kwargs, the id's time limit and ``n_threads``; its steps (autoresets included)
    are SyncVectorEnv's over the same id and kwargs bit for bit."""
    kw = {"difficulty": "hard", "max_episode_steps": 6}
    bat = gym.make_vec("CraneLift-v1", num_envs=3, n_threads=2, **kw)
    assert isinstance(bat, CraneVectorEnv) and bat.n_threads == 2
    assert bat.spec.id == "CraneLift-v1" and bat.spec.kwargs["vectorization_mode"] == "vector_entry_point"
    assert all(e.difficulty == "hard" and e.version == 1 and e.task_name == "lift" for e in bat.envs)
    sync = gym.make_vec("CraneLift-v1", num_envs=3, vectorization_mode="sync", **kw)
    assert isinstance(sync, gym.vector.SyncVectorEnv)
    recover = gym.make_vec("CraneRecover-v1", num_envs=2)
    assert recover.envs[0].task_name == "recover"
    acts = np.random.default_rng(3).uniform(-1, 1, (14, 3, 4)).astype(np.float32)
    runs, infos, ends = [], [], []
    for v in (bat, sync):
        obs, info = v.reset(seed=4)
        traj, inf, ends = [obs], [info], []
        for k, a in enumerate(acts):
            if k == 3:  # env 1 restarts: its time limit ends 3 steps after the others'
                obs, info = v.reset(options={"reset_mask": np.array([False, True, False])})
                traj.append(obs)
                inf.append(info)
            obs, r, term, trunc, info = v.step(a)
            traj += [obs, r, term, trunc]
            inf.append(info)
            ends.append(term | trunc)
        runs.append(traj)
        infos.append(inf)
        v.close()
    assert any(e.any() for e in ends)  # the time limit cut episodes: autoresets ran
    # steps in which some envs reset and others step (the batch's resets beside its steps)
    assert any(e.any() and not e.all() for e in ends[:-1]), ends
    for k, (a, b) in enumerate(zip(*runs, strict=True)):
        np.testing.assert_array_equal(a, b, err_msg=f"item {k}")
    for a, b in zip(*infos, strict=True):  # the infos too: keys, order, dtypes, masks, values
        _same_infos(a, b)
    # gym.make's own kwargs and make_vec's defaults are taken as sync mode takes them
    one = gym.make_vec("CraneRecover-v1", disable_env_checker=True, max_episode_steps=None)
    assert one.num_envs == 1 and one._core.max_episode_steps == 300
    with pytest.raises(ValueError, match="human"):
        gym.make_vec("CraneRecover-v1", num_envs=2, render_mode="human")
    for v in (one, recover):
        v.close()


def test_get_attr_and_call_give_what_sync_vector_env_gives():
    """``get_attr`` is SyncVectorEnv's: through ``call``, so a method is called and its result
    returned (it returned the bound methods); attributes and properties come back as they are."""
    bat = gym.make_vec("CraneRecover-v1", num_envs=2, n_threads=2)
    sync = gym.make_vec("CraneRecover-v1", num_envs=2, vectorization_mode="sync")
    try:
        for v in (bat, sync):
            v.reset(seed=5)
        for name in ("observation_table", "task_name", "dt", "frame_skip"):
            assert bat.get_attr(name) == sync.get_attr(name) == bat.call(name), name
        assert isinstance(bat.get_attr("observation_table")[0], list | tuple)
        assert bat.call("observation_table") == sync.call("observation_table")
    finally:
        bat.close()
        sync.close()


def test_bad_arguments_are_clear_errors():
    with pytest.raises(ValueError, match="env_id"):
        CraneVectorEnv("Hopper-v5")
    with pytest.raises(ValueError, match="num_envs"):
        CraneVectorEnv("CraneLift-v0", num_envs=0)
    with pytest.raises(ValueError, match="task"):
        CraneVectorEnv("CraneLift-v0", env_kwargs={"task": "recover"})


def test_sb3_vec_env_matches_the_gymnasium_face_and_trains():
    from stable_baselines3 import PPO

    acts = _actions("CraneLift-v0", 2, 12, seed=3)
    g = CraneVectorEnv("CraneLift-v0", num_envs=2, n_threads=2, env_kwargs={"max_episode_steps": 5})
    s = CraneSB3VecEnv("CraneLift-v0", num_envs=2, n_threads=2, env_kwargs={"max_episode_steps": 5})
    og, _ = g.reset(seed=4)
    s.seed(4)
    os_ = s.reset()
    np.testing.assert_array_equal(og, os_)
    # the two faces agree up to each env's first episode end (after it they reset one step apart)
    ended = np.zeros(2, dtype=bool)
    for a in acts:
        og, rg, tg, trg, _ = g.step(a)
        os_, rs, ds, infos = s.step(a)
        for i in range(2):
            if ended[i]:
                continue
            if tg[i] or trg[i]:
                np.testing.assert_array_equal(infos[i]["terminal_observation"], og[i])
                assert ds[i] and infos[i]["TimeLimit.truncated"] == bool(trg[i] and not tg[i])
                assert infos[i]["time"] == pytest.approx(0.5)
                np.testing.assert_array_equal(os_[i], s.envs[i]._last_obs.astype(np.float32))
            else:
                np.testing.assert_array_equal(os_[i], og[i])
            assert rg[i] == rs[i]  # float64 on both faces: the env's reward exactly
        ended |= tg | trg
    assert ended.all()
    g.close()
    model = PPO("MlpPolicy", s, n_steps=16, batch_size=16, n_epochs=1, seed=0, device="cpu")
    model.learn(32)
    assert model.num_timesteps >= 32
    s.close()


def _same_infos(a: dict, b: dict) -> None:
    assert list(a) == list(b)
    for k in a:
        if isinstance(a[k], dict):
            _same_infos(a[k], b[k])
            continue
        assert a[k].dtype == b[k].dtype and a[k].shape == b[k].shape, k
        for x, y in zip(a[k], b[k], strict=True):
            assert np.array_equal(x, y) if isinstance(x, np.ndarray) else (x == y or x is y), (k, x, y)


def test_batched_infos_are_gymnasiums_add_info():
    """The one-pass info batching gives what Gymnasium's ``_add_info`` gives, env by env: keys,
    their order, dtypes, masks (nested dicts and ``final_obs`` included), and on real steps."""
    from gymnasium.vector import VectorEnv

    venv = CraneVectorEnv("CraneRecover-v1", num_envs=3, n_threads=2)

    def reference(items):
        d: dict = {}
        for i, info in items:
            d = VectorEnv._add_info(venv, d, info, i)
        return d

    items = [
        (2, {"a": 1, "d": {"x": 1.0}, "final_obs": np.ones(2)}),
        (0, {"a": 2, "b": np.float32(3), "s": "x"}),
        (1, {"b": np.float32(1.0), "arr": np.arange(3), "d": {"y": True}}),
    ]
    _same_infos(venv._batch_infos(items), reference(items))
    envs = [gym.make("CraneRecover-v1").unwrapped for _ in range(3)]
    steps = []
    for i, e in enumerate(envs):
        e.reset(seed=i)
        steps.append((i, e.step(np.zeros(5, np.float32))[4]))
    _same_infos(venv._batch_infos(steps[::-1]), reference(steps[::-1]))
    venv.close()


@pytest.mark.parametrize("change", ["none", "extra key", "kind", "order", "nested dict"])
def test_infos_batched_in_the_jobs_are_those_batched_env_by_env(change):
    """A step in which every env steps batches its infos row by row in the envs' jobs, after the
    schema of the first step's infos; an info that does not fit it (a key more, a value of
    another kind, the keys in another order, a nested dict) sends the step back to the
    env-by-env batching, so the infos are always Gymnasium's ``_add_info``'s."""
    from gymnasium.vector import VectorEnv

    venv = CraneVectorEnv("CraneRecover-v1", num_envs=3, n_threads=2)
    seen: dict = {}
    on = []
    # env 0's info sets the dtypes and the key order: a kind or an order of its own changes
    # them; a key more or a nested dict in another env's changes the masks
    who = 0 if change in ("kind", "order") else 1
    for i, e in enumerate(venv.envs):

        def finish(a, released, _i=i, _orig=e._finish_step):
            out = _orig(a, released)
            info = out[4]
            if on and _i == who and change != "none":
                if change == "extra key":
                    info["extra"] = 1.0
                elif change == "kind":
                    info["tilt_deg"] = np.float32(info["tilt_deg"])
                elif change == "order":
                    info["cost"] = info.pop("cost")
                else:
                    info["nested"] = {"x": 1.0}
            seen[_i] = info
            return out

        e._finish_step = finish
    venv.reset(seed=0)
    a = np.zeros((3, 5), np.float32)
    a[:, 4] = -1.0
    venv.step(a)  # the first step: env by env, the schema from it
    assert venv._info_rows is not None
    seen.clear()
    venv.step(a)
    seen.clear()
    on.append(True)
    _, _, term, trunc, infos = venv.step(a)
    assert not (term | trunc).any()
    ref: dict = {}
    for i in range(3):
        ref = VectorEnv._add_info(venv, ref, seen[i], i)
    _same_infos(infos, ref)
    assert ("extra" in infos) == (change == "extra key") and ("nested" in infos) == (change == "nested dict")
    assert (infos["tilt_deg"].dtype == np.float32) == (change == "kind")
    assert (list(infos).index("cost") > list(infos).index("time")) == (change == "order")
    venv.close()


def test_sb3_face_follows_the_single_env_across_resets_with_more_envs_than_threads():
    """Five envs on two threads, each thread taking the next env's step (and its reset on done)
    as it finishes its last: every env still follows the single env with its seed bit for bit,
    with SB3's reset within the step."""
    n, steps = 5, 30
    acts = _actions("CraneRecover-v0", n, steps, seed=7)
    venv = CraneSB3VecEnv("CraneRecover-v0", num_envs=n, n_threads=2, env_kwargs={"max_episode_steps": 7})
    venv.seed(20)
    got = [[o] for o in venv.reset()]
    dones = np.zeros((steps, n), dtype=bool)
    for k, a in enumerate(acts):
        obs, _, done, infos = venv.step(a)
        dones[k] = done
        for i in range(n):
            got[i].append(infos[i]["terminal_observation"] if done[i] else obs[i])
            if done[i]:
                got[i].append(obs[i])  # the new episode's first observation
    venv.close()
    assert dones.sum(axis=0).min() >= 3  # every env reset several times inside a step job
    for i in range(n):
        env = gym.make("CraneRecover-v0", max_episode_steps=7)
        want = [env.reset(seed=20 + i)[0]]
        for a in acts[:, i]:
            o, _, term, trunc, _ = env.step(a)
            want.append(o)
            if term or trunc:
                want.append(env.reset()[0])
        assert len(got[i]) == len(want)
        for k, (x, y) in enumerate(zip(got[i], want, strict=True)):
            np.testing.assert_array_equal(x, y, err_msg=f"env {i} obs {k}")


@pytest.mark.parametrize("face", ["gymnasium", "sb3"])
def test_a_bad_action_raises_before_any_env_moves(face):
    n = 4
    if face == "gymnasium":
        venv = CraneVectorEnv("CraneLift-v1", num_envs=n, n_threads=2)
        venv.reset(seed=0)
    else:
        venv = CraneSB3VecEnv("CraneLift-v1", num_envs=n, n_threads=2)
        venv.seed(0)
        venv.reset()
    t0 = [e.sim.t for e in venv.envs]
    a = np.zeros((n, 4), np.float32)
    a[3, 1] = np.nan
    with pytest.raises(ValueError, match="finite"):
        venv.step(a)
    assert [e.sim.t for e in venv.envs] == t0
    venv.close()


def test_a_step_with_an_env_never_reset_raises_before_any_env_moves():
    """Env 1 never reset: the step raises before env 0 drops its load (the release a begun step
    makes would then go uncharged)."""
    venv = gym.make_vec("CraneRecover-v1", num_envs=2, n_threads=2)
    venv.reset(seed=0, options={"reset_mask": np.array([True, False])})
    payload, t = venv.envs[0].sim.payload, venv.envs[0].sim.t
    with pytest.raises(RuntimeError, match="env 1 was never reset"):
        venv.step(np.array([[0, 0, 0, 0, 1.0], [0, 0, 0, 0, -1.0]]))
    assert venv.envs[0].sim.payload == payload > 0.0 and venv.envs[0].sim.t == t
    venv.close()


@pytest.mark.parametrize("face", ["gymnasium", "sb3"])
def test_a_closed_vector_env_refuses_to_step_or_reset(face):
    from gymnasium.error import ClosedEnvironmentError

    if face == "gymnasium":
        venv = CraneVectorEnv("CraneRecover-v1", num_envs=2, n_threads=2)
        venv.reset(seed=0)
        venv.close()
        with pytest.raises(ClosedEnvironmentError):
            venv.step(np.zeros((2, 5)))
        with pytest.raises(ClosedEnvironmentError):
            venv.reset(seed=0)
    else:
        venv = CraneSB3VecEnv("CraneRecover-v1", num_envs=2, n_threads=2)
        venv.reset()
        venv.close()
        with pytest.raises(ClosedEnvironmentError):
            venv.step(np.zeros((2, 5)))
        with pytest.raises(ClosedEnvironmentError):
            venv.reset()
    venv.close()  # closing twice is fine


@pytest.mark.parametrize("n, where", [(3, "physics"), (3, "finish"), (2, "physics")])
def test_an_error_in_one_envs_step_is_raised_only_after_every_thread_has_stopped(n, where):
    """An exception in one env's job (its physics, or its observation and reward) reaches the
    caller only after the job running beside it on the pool's thread has ended: no thread is
    left stepping an env the caller goes on to use. The error is raised on the calling thread
    (only there could run_jobs return early) while the pool's thread is inside a slow job."""
    # n = 3: more envs than threads (run_jobs' shared counter); n = 2: a job per thread (the
    # physics only on the threads, the observation and reward after, on this thread)
    import threading
    import time

    venv = CraneVectorEnv("CraneLift-v1", num_envs=n, n_threads=2)
    try:
        venv.reset(seed=0)
        caller = threading.get_ident()
        pool_busy, caller_failing = threading.Event(), threading.Event()
        started, ended = set(), set()
        lock = threading.Lock()

        def wrap_control(i, control):
            def run(*args):
                if threading.get_ident() == caller:
                    assert pool_busy.wait(30), "the pool's thread never took a job"
                    if where == "physics":
                        caller_failing.set()
                        raise RuntimeError("boom")
                    return control(*args)
                with lock:
                    started.add(i)
                pool_busy.set()
                # held here until the calling thread is about to raise (so the pool's thread
                # cannot take every job), then a while longer, the GIL released as the
                # compiled physics releases it
                assert caller_failing.wait(30), "the calling thread never failed"
                time.sleep(0.1)
                out = control(*args)
                with lock:
                    ended.add(i)
                return out

            return run

        def wrap_finish(finish):
            def run(*args, **kwargs):
                if threading.get_ident() == caller:
                    caller_failing.set()
                    raise RuntimeError("boom")
                return finish(*args, **kwargs)

            return run

        for i, e in enumerate(venv.envs):
            e.sim.control = wrap_control(i, e.sim.control)
            if where == "finish":
                e._finish_step = wrap_finish(e._finish_step)
        with pytest.raises(RuntimeError, match="boom"):
            venv.step(np.zeros((n, 4), np.float32))
        with lock:
            assert started and started == ended, (started, ended)
    finally:
        venv.close()


def test_run_jobs_takes_a_heavy_job_only_when_no_other_runs_or_no_light_one_is_left():
    """Resets (heavy: milliseconds of Python under the GIL) run one at a time while a light job
    is left to take: the second reset of a step waits for the steps, not beside the first. The
    results come back in the jobs' order whichever thread ran which."""
    import threading
    import time

    venv = CraneVectorEnv("CraneLift-v1", num_envs=2, n_threads=2)
    try:
        starts, lock = {}, threading.Lock()

        def job(k, seconds):
            def run():
                with lock:
                    starts[k] = time.perf_counter()
                time.sleep(seconds)  # releases the GIL, as the physics does
                return k

            return run

        # a light job, two heavy ones (50 ms each), then six light ones (5 ms each)
        jobs = [job(0, 0.005), job(1, 0.05), job(2, 0.05)] + [job(k, 0.005) for k in range(3, 9)]
        assert venv._core.run_jobs(jobs, heavy=frozenset({1, 2})) == list(range(9))
        # job 2 waited for every light job to be taken (without the rule it starts about 5 ms
        # in, beside job 1)
        assert starts[2] >= max(starts[k] for k in range(3, 9))
        assert starts[2] < starts[1] + 0.05  # then it ran beside job 1 rather than wait idle
        assert venv._core.run_jobs(jobs) == list(range(9))  # no heavy jobs: the plain order
    finally:
        venv.close()


def test_steps_are_taken_longest_first_and_come_back_in_env_order():
    """The steps of a batch run longest first, each env's length its physics time in its last
    step (``_BatchCore.cost``); the observations still come back in env order, the same as the
    default order gives."""
    acts = _actions("CraneLift-v1", 4, 3)
    order = []
    venvs = [CraneVectorEnv("CraneLift-v1", num_envs=4, n_threads=1) for _ in range(2)]
    try:
        for i, e in enumerate(venvs[0].envs):
            control = e.sim.control

            def run(*args, _i=i, _control=control):
                order.append(_i)
                return _control(*args)

            e.sim.control = run
        out = []
        for venv in venvs:
            venv.reset(seed=3)
            venv.step(acts[0])
        order.clear()
        venvs[0]._core.cost[:] = [1.0, 4.0, 2.0, 3.0]
        venvs[1]._core.cost[:] = 0.0  # the envs' own order
        for venv in venvs:
            out.append(venv.step(acts[1])[0])
        assert order == [1, 3, 2, 0]
        np.testing.assert_array_equal(out[0], out[1])
        assert np.all(venvs[0]._core.cost > 0.0)  # the step measured them again
    finally:
        for venv in venvs:
            venv.close()
