"""The env layer against the simulator it sits on: the observation against the simulator's own
properties, every reward term against its formula from the simulator's state, the docstring
tables against the code's tables, the whole-simulator state round trip, and the tasks' hooks.
"""

import dataclasses
import math
import re

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401
from crane_env.envs import ENV_IDS, CraneEnv, LiftScenario, Scenario
from crane_env.envs.observation import COMMON, MARGIN_CAP, N_COMMON
from crane_env.envs.tasks import TASKS, Task
from crane_env.physics import Simulator
from crane_env.physics import state as L
from crane_env.physics.integrator import integrate_q
from crane_env.physics.measures import MEASURES, NM, measure_slice


def _run(env_id, seed=3, steps=25, action_seed=7):
    env = gym.make(env_id).unwrapped
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(action_seed)
    out = [(obs, None, 0.0, info)]
    for _ in range(steps):
        a = rng.uniform(-1, 1, env.action_space.shape)
        if a.shape[0] == 5:
            a[4] = -1.0
        obs, r, term, _, info = env.step(a)
        out.append((obs, a, r, info))
        if term:
            break
    return env, out


def _rot(axis: int, a: float) -> np.ndarray:
    """The rotation by ``a`` (rad) about the coordinate axis ``axis`` (0 x, 1 y, 2 z)."""
    c, s = math.cos(a), math.sin(a)
    i, j = (axis + 1) % 3, (axis + 2) % 3
    R = np.eye(3)
    R[i, i] = R[j, j] = c
    R[i, j], R[j, i] = -s, s
    return R


def _check_base_angles_and_rates(env, phys):
    """The base's Euler angles and rates (observation entries 0-5, physical values ``phys``)
    against relations of their own, not the formulas of measures.py: the angles rebuild the
    base rotation, Rz(yaw) Ry(pitch) Rx(roll) = Rz(-pi/2) R_0^6 (measures.py's convention); the
    rates map onto the body angular velocity of the state (frame-6 axes) by the Z-Y-X forward
    map, and are the angles' central difference along the present velocity."""
    sim = env.sim
    s = env.observation_structure
    sc = env.observation_scales

    def near(name, value, tol=1e-5):
        assert phys[s[name]] == pytest.approx(value, rel=tol, abs=tol * sc[s[name]]), name

    roll, pitch, yaw = sim.base_rpy
    rebuilt = _rot(2, yaw) @ _rot(1, pitch) @ _rot(0, roll)
    np.testing.assert_allclose(
        rebuilt, _rot(2, -math.pi / 2) @ sim.base_rotation, rtol=0, atol=1e-12, err_msg="roll, pitch, yaw"
    )
    rates = sim.measures[measure_slice("roll_rate").start : measure_slice("yaw_rate").stop]
    sr, cr, sp, cp = math.sin(roll), math.cos(roll), math.sin(pitch), math.cos(pitch)
    forward = np.array([[1.0, 0.0, -sp], [0.0, cr, sr * cp], [0.0, -sr, cr * cp]])
    np.testing.assert_allclose(forward @ rates, sim.x[L.V_ANG], rtol=0, atol=1e-12, err_msg="the Euler rates")
    state, h, ends = sim.get_state(), 1e-6, []
    for step in (h, -h):
        moved = state.copy()
        integrate_q(moved[: L.NX], step)
        sim.set_state(moved)
        ends.append(sim.base_rpy)
    sim.set_state(state)
    fd = (ends[0] - ends[1] + math.pi) % (2 * math.pi) - math.pi
    np.testing.assert_allclose(rates, fd / (2 * h), rtol=1e-6, atol=1e-9, err_msg="rates against the angles")
    near("base_roll", roll)
    near("base_pitch", pitch)
    near("base_yaw", (yaw - env._yaw0 + math.pi) % (2 * math.pi) - math.pi)
    for name, rate in zip(("base_roll_rate", "base_pitch_rate", "base_yaw_rate"), rates, strict=True):
        near(name, rate)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_observation_matches_the_simulators_properties(env_id):
    env, traj = _run(env_id)
    sim = env.sim
    obs = traj[-1][0].astype(np.float64)
    s = env.observation_structure
    phys = obs * env.observation_scales

    def near(name, value, tol=1e-5):
        assert phys[s[name]] == pytest.approx(value, rel=tol, abs=tol * env.observation_scales[s[name]]), name

    _check_base_angles_and_rates(env, phys)
    drift = sim.base_position - env._p0
    near("base_drift_x", drift[0])
    near("base_drift_y", drift[1])
    j, jd = sim.joints, sim.joint_rates
    near("swing_sin", math.sin(j[0]))
    near("swing_cos", math.cos(j[0]))
    near("swing_rate", jd[0])
    near("boom_elevation", j[1] - math.pi / 2)
    near("boom_rate", jd[1])
    near("telescope", j[2])
    near("telescope_rate", jd[2])
    near("rope_length", j[6])
    near("rope_rate", jd[6])
    near("sway_in_plane", sim.sway[0])
    near("sway_out_of_plane", sim.sway[1])
    weight = float(np.linalg.norm(sim.params.gravity)) * (sim.model.total_mass_empty + sim.payload)
    for k, f in enumerate(sim.support_forces):
        near(f"force_{list(s)[21 + k][6:]}", f / weight)
    near("stability_margin", min(sim.stability().margin, MARGIN_CAP))
    p = sim.chamber_pressures
    for k, fn in enumerate(("swing", "boom", "telescope", "winch")):
        near(f"pressure_{fn}_1", p[k, 0])
        near(f"pressure_{fn}_2", p[k, 1])
        near(f"spool_{fn}", sim.spool[k])
    near("payload", sim.payload)
    if env.task_name == "lift":
        d = np.array(env.scenario.target) - sim.hook_position
        for k, ax in enumerate("xyz"):
            near(f"target_d{ax}", d[k])
    # but for Recover-v0 (which tips), the runs' bases barely tilt or turn (hundredths of a rad
    # and of a rad/s): a wrong sign of a term that the roll or the pitch multiplies would not
    # show, so the same checks at a base set tilted and turning, every angle and rate off zero
    state = sim.get_state()
    quat = np.array([0.5, 0.09, 0.03, 0.86])  # (w, x, y, z): roll 0.14, pitch -0.13, yaw 0.51 rad
    state[L.Q_QUAT] = quat / np.linalg.norm(quat)
    state[L.V_ANG] = (0.05, -0.08, 0.1)
    sim.set_state(state)
    obs = env._observe()
    assert obs is not None, "the tilted state's observation must be finite"
    rpy = sim.base_rpy
    rates = sim.measures[measure_slice("roll_rate").start : measure_slice("yaw_rate").stop]
    assert np.all(np.abs(rpy[:2]) > 0.1) and np.all(np.abs(rates) > 0.03), (rpy, rates)
    _check_base_angles_and_rates(env, obs * env.observation_scales)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sway_rates_are_the_finite_difference_of_the_sway(env_id):
    env, traj = _run(env_id)
    s = env.observation_structure
    sc = env.observation_scales
    for (o0, *_), (o1, *_) in zip(traj[:-1], traj[1:], strict=True):
        for ang, rate in (("sway_in_plane", "sway_in_plane_rate"), ("sway_out_of_plane", "sway_out_of_plane_rate")):
            fd = (float(o1[s[ang]]) * sc[s[ang]] - float(o0[s[ang]]) * sc[s[ang]]) / env.dt
            if abs(fd / sc[s[rate]]) < 40:  # not clipped
                assert float(o1[s[rate]]) * sc[s[rate]] == pytest.approx(fd, rel=1e-4, abs=1e-5)
    # at reset the rate is exactly zero
    assert traj[0][0][s["sway_in_plane_rate"]] == 0.0 and traj[0][0][s["sway_out_of_plane_rate"]] == 0.0


def _hang_rope_along(sim, u) -> None:
    """Set the rope's spherical joint so that the rope points along the world unit vector ``u``
    (no spin), as ``statics.hang_rope`` sets it along gravity, and refresh the outputs."""
    from crane_env.physics.dynamics import rope_quaternion
    from crane_env.physics.model import ROPE_CHART_ROTATION
    from crane_env.physics.rotations import rot_x

    d = (sim.work.R[L.IB_TIP] @ rot_x(ROPE_CHART_ROTATION)).T @ u
    q10, q11 = math.atan2(d[1], d[0]), math.acos(max(-1.0, min(1.0, d[2])))
    sim.x[L.Q_ROPE] = rope_quaternion(q10, q11, 0.0, ROPE_CHART_ROTATION)
    sim._refresh()


@pytest.mark.parametrize("env_id", ["CraneRecover-v1", "CraneLift-v1"])
def test_sway_observation_is_the_ropes_angle_from_plumb_in_and_out_of_the_luffing_plane(env_id):
    """The sway entries against the geometry of the rope, built here from world positions, not
    from measures.py's formula. On an upright carrier the luffing plane is the vertical plane
    of the boom (its pivot to its tip); a rope swung from plumb by theta within that plane,
    away from the swing axis, reads sway_in_plane = theta and sway_out_of_plane = 0; swung by
    theta out of it, counter-clockwise seen from above (about the swing axis), 0 and theta; and
    a rope swung both ways reads the two angles of its projections, atan of each horizontal
    component over the vertical one. The hook hangs where the rope points (the state was set
    as meant). On a carrier rolled about the boom's horizontal direction by phi the luffing plane
    tilts with it: a plumb rope reads no in-plane sway, and atan(sin phi) out of the plane (the
    luff axis' inclination seen from plumb), the side angle that loads the boom sideways (so a
    settled carrier, which leans a little, reads a plumb rope's out-of-plane sway as that)."""
    env = gym.make(env_id).unwrapped
    s, sc = env.observation_structure, env.observation_scales
    env.reset(seed=0)
    sim = env.sim
    sim.set_model(env.sampler.base_model)  # level ground (a scenario's slope tilts gravity)
    g = np.asarray(sim.params.gravity)
    down = g / np.linalg.norm(g)  # plumb
    assert down @ [0.0, 0.0, -1.0] == 1.0
    for swing in (0.4, 2.3, -1.9):
        # unsettled: the carrier exactly upright (a settled one leans a little, tilting the plane)
        sim.reset(swing=swing, elevation=0.6, telescope=12.0, rope=6.0, payload=800.0, settle=False)
        p, R = sim.work.p, sim.work.R
        assert R[0][:, 2] @ -down == pytest.approx(1.0, abs=1e-15)
        boom = p[L.IB_TIP] - p[L.IB_BOOM]
        out = boom - (boom @ down) * down
        out /= np.linalg.norm(out)
        assert out @ (p[L.IB_TIP] - p[0]) > 0.0  # away from the swing axis
        ccw = np.cross(-down, out)  # counter-clockwise about the swing axis, from above
        for a, b in ((0.0, 0.0), (0.15, 0.0), (-0.1, 0.0), (0.0, 0.12), (0.0, -0.2), (0.1, 0.08), (-0.07, 0.13)):
            u = down + math.tan(a) * out + math.tan(b) * ccw
            u /= np.linalg.norm(u)
            _hang_rope_along(sim, u)
            rope = sim.hook_position - sim.work.p[L.IB_TIP]
            np.testing.assert_allclose(rope / np.linalg.norm(rope), u, atol=1e-12)
            obs = env._observe()
            assert obs[s["sway_in_plane"]] * sc[s["sway_in_plane"]] == pytest.approx(a, abs=1e-12), (swing, a, b)
            assert obs[s["sway_out_of_plane"]] * sc[s["sway_out_of_plane"]] == pytest.approx(b, abs=1e-12), (a, b)
    # the carrier rolled about the boom's horizontal direction: the plane tilts, the rope hangs plumb
    sim.reset(swing=0.4, elevation=0.6, telescope=12.0, rope=6.0, payload=800.0, settle=False)
    p = sim.work.p
    boom = p[L.IB_TIP] - p[L.IB_BOOM]
    axis = boom - (boom @ down) * down
    axis /= np.linalg.norm(axis)
    for phi in (0.05, -0.08):
        c, sn = math.cos(phi), math.sin(phi)
        K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
        Rot = np.eye(3) + sn * K + (1.0 - c) * K @ K  # Rodrigues: phi about the boom's direction
        state = sim.get_state()
        R0 = Rot @ sim.base_rotation
        from crane_env.physics.rotations import rot_to_quat

        sim.x[L.Q_QUAT] = rot_to_quat(R0)
        sim._refresh()
        _hang_rope_along(sim, down)
        tilt = math.asin(abs(sim.work.R[L.IB_CABIN][:, 2] @ down))  # the luff axis' inclination
        assert tilt == pytest.approx(abs(phi), abs=1e-3)
        obs = env._observe()
        assert obs[s["sway_in_plane"]] * sc[s["sway_in_plane"]] == pytest.approx(0.0, abs=1e-12)
        side = obs[s["sway_out_of_plane"]] * sc[s["sway_out_of_plane"]]
        assert abs(side) == pytest.approx(math.atan(math.sin(tilt)), abs=1e-12), (phi, side)
        sim.set_state(state)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_each_reward_term_follows_its_formula_from_the_simulator_state(env_id):
    env = gym.make(env_id).unwrapped
    env.reset(seed=5)
    w = env.weights
    rng = np.random.default_rng(1)
    prev_dist = None
    if env.task_name == "lift":
        prev_dist = float(np.linalg.norm(np.array(env.scenario.target) - env.sim.hook_position))
    for _ in range(20):
        a = rng.uniform(-1.2, 1.2, env.action_space.shape)
        if a.shape[0] == 5:
            a[4] = -1.0
        _, r, term, _, info = env.step(a)
        sim = env.sim
        ac = np.clip(a, -1, 1)
        tilt = sim.tilt
        margin = min(sim.stability().margin, MARGIN_CAP)
        sway = sim.sway
        v1 = env.version >= 1  # v1 bounds the tilt (at the limit), the sway (cap 1) and the progress (1 m)
        rel = min(tilt / env.tilt_limit, 1.0) if v1 else tilt / env.tilt_limit
        sw = (sway[0] / 0.2) ** 2 + (sway[1] / 0.2) ** 2
        expected = {
            "reward_tilt": -w.tilt * rel**2,
            "reward_margin": -w.margin * max(0.0, w.margin_threshold - margin),
            "reward_sway": -w.sway * (min(sw, 1.0) if v1 else sw),
            "reward_effort": -w.effort * float(np.sum(ac[:4] ** 2)),
            "reward_overturn": -w.overturn * float(info["overturned"]),
        }
        if env.task_name == "lift":
            dist = float(np.linalg.norm(np.array(env.scenario.target) - sim.hook_position))
            gained = prev_dist - dist
            expected["reward_progress"] = w.progress * (float(np.clip(gained, -1.0, 1.0)) if v1 else gained)
            expected["reward_success"] = w.success * float(dist < env.target_tolerance and max(abs(sway)) < 0.0349066)
            prev_dist = dist
        else:
            expected["reward_alive"] = w.alive * float(not info["overturned"])
            expected["reward_release"] = 0.0
        for k, v in expected.items():
            assert info[k] == pytest.approx(v, rel=1e-9, abs=1e-12), k
        assert set(k for k in info if k.startswith("reward_")) == set(expected)
        assert r == pytest.approx(sum(expected.values()), rel=1e-9, abs=1e-12)
        assert info["cost"] == float(margin < w.margin_threshold)
        if term:
            break


def test_release_term_is_charged_once_on_the_step_that_releases():
    env = gym.make("CraneRecover-v0").unwrapped
    env.reset(seed=2)
    keep = np.array([0, 0, 0, 0, -1.0])
    drop = np.array([0, 0, 0, 0, 1.0])
    _, _, _, _, i0 = env.step(keep)
    _, _, _, _, i1 = env.step(drop)
    _, _, _, _, i2 = env.step(drop)
    assert i0["reward_release"] == 0.0
    assert i1["reward_release"] == -env.weights.release and i1["payload_released"]
    assert i2["reward_release"] == 0.0  # nothing left to release
    assert env.sim.payload == 0.0


def _docstring_rows(doc: str, heading: str) -> list[list[str]]:
    part = doc.split(heading, 1)[1].split("##", 1)[0]
    rows = []
    for line in part.splitlines():
        line = line.strip()
        if line.startswith("|") and not line.startswith("|---") and "index" not in line:
            rows.append([c.strip() for c in line.strip("|").split("|")])
    return rows


def _index_range(cell: str) -> list[int]:
    m = re.match(r"(\d+)(?:-(\d+))?$", cell)
    assert m, cell
    a = int(m.group(1))
    return list(range(a, int(m.group(2) or a) + 1))


@pytest.mark.parametrize("task", sorted(TASKS))
def test_docstring_observation_table_matches_the_code(task):
    env = CraneEnv(task=task)
    rows = _docstring_rows(CraneEnv.__doc__, "## Observation Space")
    code = env.observation_table()
    covered = []
    for idx, _what, unit, scales in rows:
        ids = _index_range(idx)
        if max(ids) >= len(code):
            assert task != "lift", f"docstring row {idx} beyond the Lift table"
            continue
        covered += ids
        scale_vals = [float(v) for v in re.split(r",\s*", scales)]
        units = [u.strip() for u in unit.split(",")]
        assert len(scale_vals) in (1, len(ids)) and len(units) in (1, len(ids)), idx
        for k, i in enumerate(ids):
            assert code[i][3] == pytest.approx(scale_vals[k if len(scale_vals) > 1 else 0]), (idx, code[i])
            assert code[i][2] == units[k if len(units) > 1 else 0], (idx, code[i][2], unit)
    assert covered == list(range(len(code))), "the docstring table must cover every entry once, in order"
    assert CraneEnv.__doc__.count(f"n = {N_COMMON} (Recover) or {N_COMMON + 3} (Lift)") == 1


def test_docstring_action_table_and_reward_terms_match_the_code():
    rows = _docstring_rows(CraneEnv.__doc__, "## Action Space")
    assert [int(r[0]) for r in rows] == [0, 1, 2, 3, 4]
    doc = CraneEnv.__doc__.split("## Rewards", 1)[1].split("## Starting State", 1)[0]
    for cls in TASKS.values():
        for term in cls.own_terms + cls.common_terms:
            assert f"``{term}``" in doc, term


def test_measures_table_is_consistent():
    sizes = [n for _, n, _ in MEASURES]
    assert sum(sizes) == NM
    sim = Simulator()
    sim.reset(payload=1500.0, drive="hydraulic")
    sim.advance(0.2)
    m = sim.measures
    assert np.all(np.isfinite(m[measure_slice("joints")]))
    np.testing.assert_array_equal(m[measure_slice("normal_force")], sim.support_forces)
    np.testing.assert_array_equal(m[measure_slice("hook")], sim.hook_position)
    # the tilt is the angle between the carrier's z6 and world z (the rotation read afresh)
    r22 = np.clip(sim.base_rotation[2, 2], -1.0, 1.0)
    assert m[measure_slice("tilt")][0] == pytest.approx(math.acos(r22), abs=1e-12)
    assert m[measure_slice("tilt")][0] > 0.0
    assert m[measure_slice("margin")][0] == sim.stability().margin
    assert m[measure_slice("time")][0] == sim.t
    with pytest.raises(KeyError, match="no measure"):
        measure_slice("nope")


def test_get_state_set_state_continue_bit_for_bit():
    from crane_env.physics import Ground

    grounds = [Ground()] * 8
    grounds[1] = Ground.failing(0.3)
    a = Simulator()
    a.reset(swing=0.8, elevation=0.6, telescope=14.0, rope=4.0, payload=2500.0, drive="hydraulic", grounds=grounds)
    a.command_valves([6.0, -4.0, 3.0, 5.0])
    a.advance(0.4)
    snap = a.get_state()
    a.advance(0.5)
    ref = a.get_state()
    b = Simulator(a.model)
    b.reset(mode="wheels")  # a different state: drive mode, cfg and mode all differ
    b.set_state(snap)
    b.advance(0.5)
    np.testing.assert_array_equal(b.get_state(), ref)
    np.testing.assert_array_equal(b.measures, a.measures)
    assert b.mode == a.mode and b.status == a.status and b.settled == a.settled
    with pytest.raises(ValueError, match="shape"):
        b.set_state(snap[:-1])
    bad = snap.copy()
    bad[0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        b.set_state(bad)


def test_control_is_the_doorway_and_needs_the_hydraulic_drive():
    sim = Simulator()
    sim.reset(payload=1000.0)
    with pytest.raises(ValueError, match="hydraulic"):
        sim.control(np.zeros(4), 6)
    sim.reset(payload=1000.0, drive="hydraulic")
    twin = Simulator()
    twin.reset(payload=1000.0, drive="hydraulic")
    v = np.array([5.0, 0.0, 0.0, 3.0])
    assert sim.control(v, 60) == 0
    twin.command_valves(v)
    twin.advance(0.1)
    np.testing.assert_array_equal(sim.get_state(), twin.get_state())
    np.testing.assert_array_equal(sim.measures, twin.measures)


def test_tasks_are_objects_with_their_own_scenarios_and_terms():
    assert set(TASKS) == {"lift", "recover"}
    for name, cls in TASKS.items():
        assert issubclass(cls, Task) and cls.name == name
        env = CraneEnv(task=name)
        assert env.observation_space.shape == (N_COMMON + len(cls.observation_extras),)
        assert [n for _, n, _, _ in env.observation_table()][:N_COMMON] == [e.name for e in COMMON]
        _, info = env.reset(seed=0)
        assert isinstance(info["scenario"], cls.scenario_type)
        assert set(k[7:] for k in info if k.startswith("reward_")) == set(cls.own_terms + cls.common_terms)
    assert TASKS["lift"].scenario_type is LiftScenario and TASKS["recover"].scenario_type is Scenario
    env = CraneEnv(task="recover")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="Scenario"):
        env.reset(options={"scenario": 3})


def test_lift_and_recover_observation_tables_differ():
    lift = CraneEnv(task="lift").observation_table()
    rec = CraneEnv(task="recover").observation_table()
    assert len(lift) == len(rec) + 3 and lift[:N_COMMON] == rec
    assert [n for _, n, _, _ in lift[N_COMMON:]] == ["target_dx", "target_dy", "target_dz"]


def test_ranges_are_checked_against_the_model_not_hard_coded_numbers():
    from crane_env.envs import ScenarioRanges
    from crane_env.physics import reference

    ref = reference()
    tel = dataclasses.replace(ref.hydraulics.telescope, stroke=15.5)  # its cylinder spans the longer range
    longer = ref.replace(
        geometry=dataclasses.replace(ref.geometry, telescope_range=(9.5, 25.0)),
        hydraulics=dataclasses.replace(ref.hydraulics, telescope=tel),
    )
    wide = ScenarioRanges(telescope=(12.0, 24.0))
    with pytest.raises(ValueError, match=r"ScenarioRanges\.telescope .*\[9\.5, 19\.0\]"):
        CraneEnv(ranges=wide)
    CraneEnv(ranges=wide, model=longer)  # the same ranges fit a crane with a longer telescope
    with pytest.raises(ValueError, match=r"ScenarioRanges\.max_payload"):
        CraneEnv(ranges=ScenarioRanges(max_payload=1e5))
    with pytest.raises(ValueError, match=r"ScenarioRanges\.elevation_deg"):
        CraneEnv(ranges=ScenarioRanges(elevation_deg=(10.0, 85.0)))


def test_a_non_finite_step_leaves_the_state_the_call_started_from():
    """Simulator: a step that diverges (here from a base velocity of 1e150 m/s, which no step can
    integrate) ends the call with status 1 and leaves x as the call found it, so the outputs and
    measures read afterwards are finite; further calls do nothing."""
    sim = Simulator()
    sim.reset(payload=1500.0, drive="hydraulic")
    assert sim.advance(0.2) == 0
    sim.x[L.V.start] = 1e150
    x0 = sim.x.copy()
    assert sim.control(np.zeros(4), 60) == L.STATUS_NONFINITE == sim.status
    np.testing.assert_array_equal(sim.x, x0)
    assert np.all(np.isfinite(sim.measures)) and np.all(np.isfinite(sim.support_forces))
    assert sim.advance(0.1) == L.STATUS_NONFINITE
    np.testing.assert_array_equal(sim.x, x0)


@pytest.mark.parametrize("env_id", ["CraneRecover-v1", "CraneLift-v1", "CraneRecover-v0"])
@pytest.mark.parametrize("field", ["velocity", "pressure"])
def test_a_numerical_failure_ends_the_episode_finite_and_charged_as_an_overturn(env_id, field):
    """The env after a simulator failure: terminated, ``info["sim_error"]`` set, the observation,
    the reward and every number in info finite, and the reward charged the overturn (no success),
    so no policy gains from driving the physics into a failure."""
    env = gym.make(env_id)
    env.reset(seed=0)
    env.step(np.zeros(env.action_space.shape))
    sim = env.unwrapped.sim
    if field == "velocity":
        sim.x[L.V.start] = 1e150
    else:
        sim.x[L.PCH.start] = 1e300  # a chamber pressure
    obs, r, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
    assert terminated and not truncated and info["sim_error"] == "non-finite state"
    assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
    assert math.isfinite(r)
    for k, v in info.items():
        if isinstance(v, (float, np.ndarray)) and k != "scenario":
            assert np.all(np.isfinite(v)), k
    w = env.unwrapped.weights
    # charged exactly as an overturn at the tilt limit: the overturn once, the tilt term at its
    # bound, no alive reward, no success
    assert info["reward_overturn"] == -w.overturn and not info["is_success"]
    assert info["reward_tilt"] == -w.tilt and info.get("reward_alive", 0.0) == 0.0
    assert r == pytest.approx(sum(v for k, v in info.items() if k.startswith("reward_")))
    assert r <= -w.overturn + 1.0  # the shaping terms are small beside it
    env.close()
