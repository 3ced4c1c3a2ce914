"""The rgb_array renderer (crane_env.envs.render), the env's render options, RecordVideo and the
video command (agents.video)."""

import dataclasses
import json
import os

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401 - registers the envs
from crane_env.envs.crane import CraneEnv
from crane_env.envs.render import CAMERA_PRESETS, COLORS, Camera, CraneRenderer, make_camera
from crane_env.physics import Simulator, reference

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _reddish(img: np.ndarray) -> np.ndarray:
    """Pixels of the failure's reds and the failed pit's browns (not the crane's yellows)."""
    r, g, b = (img[..., i].astype(float) for i in range(3))
    return (r > 60) & (g < 0.6 * r) & (b < 0.6 * r)


def _run_until(env, policy, seed, stop, max_steps=300):
    from agents.policies import make_policy

    pol = make_policy(policy, env)
    obs, info = env.reset(seed=seed)
    for _ in range(max_steps):
        a, _ = pol.predict(obs, deterministic=True)
        obs, _, term, trunc, info = env.step(a)
        if stop(info) or term or trunc:
            break
    return info


@pytest.fixture(scope="module")
def tipping():
    """Recover seed 0 with no action: the ground under outrigger d fails at 7.5 s, the crane
    overturns. Frames standing (after reset) and tipped (at the end), and the renderer."""
    env = gym.make("CraneRecover-v0", render_mode="rgb_array")
    u = env.unwrapped
    env.reset(seed=0)
    standing = env.render()
    ren = u._renderer
    fs = u.scenario.failure_support
    patch_standing = ren.last_scene.patches[fs]
    corners_box = _patch_box(ren, patch_standing)
    info = {}
    for _ in range(300):
        _, _, term, trunc, info = env.step(np.zeros(env.action_space.shape, np.float32))
        if term or trunc:
            break
    tipped = env.render()
    out = dict(env=env, standing=standing, tipped=tipped, info=info, renderer=ren, failure_support=fs, box=corners_box)
    yield out
    env.close()


def _patch_box(ren, patch):
    x, y = patch.center
    h = patch.half
    P = np.array([[x - h, y - h, 0], [x + h, y - h, 0], [x + h, y + h, 0], [x - h, y + h, 0]], float)
    px = ren.project(P)
    lo = np.floor(px.min(axis=0)).astype(int)
    hi = np.ceil(px.max(axis=0)).astype(int) + 1
    return lo, hi


def test_frame_shape_dtype_and_not_blank():
    for w, h in ((640, 480), (320, 200), (333, 211)):
        env = gym.make("CraneRecover-v0", render_mode="rgb_array", render_width=w, render_height=h)
        env.reset(seed=1)
        img = env.render()
        assert img.shape == (h, w, 3) and img.dtype == np.uint8
        assert img.std() > 10 and len(np.unique(img.reshape(-1, 3), axis=0)) > 50
        env.close()


def test_standing_and_tipped_frames_differ(tipping):
    assert tipping["info"]["overturned"]
    a, b = tipping["standing"].astype(float), tipping["tipped"].astype(float)
    assert np.abs(a - b).mean() > 3.0


def test_the_failed_patch_shows_sunk_and_marked(tipping):
    env, ren, fs = tipping["env"], tipping["renderer"], tipping["failure_support"]
    sim = env.unwrapped.sim
    patch = ren.last_scene.patches[fs]
    # the patch sinks by the simulator's ground displacement, and is marked once failed
    assert patch.failed and patch.depth == pytest.approx(-sim.ground_displacement[fs]) and patch.depth > 0.1
    assert all(not p.failed and p.depth < 0.003 for i, p in enumerate(ren.last_scene.patches) if i != fs)
    (x0, y0), (x1, y1) = tipping["box"]
    before = _reddish(tipping["standing"][y0:y1, x0:x1]).sum()
    after = _reddish(tipping["tipped"][y0:y1, x0:x1]).sum()
    print(f"reddish pixels in the failed patch's box: {before} standing, {after} tipped")
    assert before == 0 and after >= 15, (before, after)
    # and the failure is named on the frame (the heads-up line and the label)
    assert _reddish(tipping["standing"]).sum() == 0
    assert _reddish(tipping["tipped"]).sum() > 300
    assert any("ground failure" in text for text, _ in ren.last_scene.hud)
    assert any(m.name == "failure" and m.visible for m in ren.last_scene.markers)


def test_release_is_shown():
    env = gym.make("CraneRecover-v0", render_mode="rgb_array")
    # drop-load releases the payload at 3.2 s in this scenario
    info = _run_until(env, "drop-load", 3, lambda i: i["payload_released"])
    assert info["payload_released"]
    for _ in range(5):
        env.step(np.zeros(env.action_space.shape, np.float32))
    img = env.render()
    sc = env.unwrapped._renderer.last_scene
    dropped = next(s for s in sc.solids if s.name == "released_load")
    hanging = next(s for s in sc.solids if s.name == "load")
    assert dropped.visible and not hanging.visible
    assert dropped.center[2] == pytest.approx(0.5 * dropped.size[2])  # lies on the ground
    assert any(m.name == "release" and m.visible and "released" in m.text for m in sc.markers)
    r, g, b = (img[..., i].astype(int) for i in range(3))
    orange = (abs(r - COLORS["release_mark"][0]) < 40) & (abs(g - COLORS["release_mark"][1]) < 40) & (b < 70)
    assert orange.sum() > 50
    env.close()


def test_geometry_follows_the_model_and_the_simulator_state():
    base = reference()
    wide = tuple(
        dataclasses.replace(s, position=(s.position[0], 1.3 * s.position[1], s.position[2]))
        if s.kind == "outrigger"
        else s
        for s in base.supports
    )
    for model in (base, base.replace(supports=wide)):
        sim = Simulator(model)
        sim.reset(swing=0.7, elevation=0.8, telescope=14.0, rope=4.0, payload=1500.0)
        ren = CraneRenderer(320, 240)
        ren.render(sim)
        sc = ren.last_scene
        solids = {s.name: s for s in sc.solids}
        cp = sim.contact_points
        for i, s in enumerate(model.supports):
            if s.kind == "outrigger":
                pad = next(v for k, v in solids.items() if k.startswith("pad_") and k.endswith(_name(i)))
                np.testing.assert_allclose(pad.center[:2], cp[i, :2], atol=0.02)
        rope = next(g for g in sc.segments if g.name == "rope")
        np.testing.assert_allclose(rope.a, sim.boom_tip)
        load = solids["load"]
        u = load.rotation[:, 2]
        np.testing.assert_allclose(load.center - 0.5 * load.size[2] * u, sim.hook_position, atol=1e-9)
        assert load.size[0] == pytest.approx((1500.0 / 3000.0) ** (1 / 3))


def _name(i):
    from crane_env.physics.model import SUPPORT_NAMES

    return SUPPORT_NAMES[i]


def test_cameras_presets_and_options():
    sim = Simulator()
    sim.reset(swing=0.5, elevation=0.8, telescope=12.0, rope=4.0, payload=1000.0)
    frames = {}
    for name in CAMERA_PRESETS:
        frames[name] = CraneRenderer(200, 150, camera=name).render(sim)
        assert frames[name].shape == (150, 200, 3) and frames[name].std() > 10
    assert np.abs(frames["default"].astype(float) - frames["side"]).mean() > 3
    assert np.abs(frames["default"].astype(float) - frames["top"]).mean() > 3
    custom = CraneRenderer(200, 150, camera={"preset": "side", "distance": 80.0, "elevation": 30}).render(sim)
    assert np.abs(custom.astype(float) - frames["side"]).mean() > 3
    assert make_camera({"azimuth": 10}).azimuth == 10 and make_camera(None) == CAMERA_PRESETS["default"]
    for bad in ("nope", {"bogus": 1}, {"elevation": 100}, {"fov": 1}, {"distance": -2}, {"frame": "moon"}, 3):
        with pytest.raises(ValueError):
            make_camera(bad)
    env = gym.make("CraneLift-v0", render_mode="rgb_array", camera=Camera(azimuth=30.0, elevation=40.0))
    env.reset(seed=0)
    assert env.render().shape == (480, 640, 3)
    env.close()


@pytest.mark.parametrize(
    "kwargs", [{"render_width": 8}, {"render_height": 5000}, {"render_width": 64.5}, {"camera": "nope"}]
)
def test_bad_render_options_raise(kwargs):
    with pytest.raises(ValueError):
        CraneEnv(render_mode="rgb_array", **kwargs)


def test_render_fps_follows_the_control_period():
    assert gym.make("CraneRecover-v0").metadata["render_fps"] == 10
    env = gym.make("CraneRecover-v0", control_period=0.05)
    assert env.metadata["render_fps"] == 20 and env.unwrapped.metadata["render_fps"] == 20
    assert CraneEnv(control_period=0.5).metadata["render_fps"] == 2
    # a period that does not divide a second: the exact rate (it was rounded: 2 s gave 1 fps, a
    # video twice as fast as real time)
    assert CraneEnv(control_period=2.0).metadata["render_fps"] == 0.5
    assert CraneEnv(control_period=0.3).metadata["render_fps"] == pytest.approx(1 / 0.3, rel=1e-12)
    assert CraneEnv.metadata["render_fps"] == 10  # the class's default is left alone
    assert set(CraneEnv.metadata["render_modes"]) == {"human", "rgb_array"}


def test_no_render_mode_renders_nothing_and_close_is_idempotent():
    env = CraneEnv()
    env.reset(seed=0)
    assert env.render() is None
    env.close()
    env = CraneEnv(render_mode="rgb_array")
    env.reset(seed=0)
    a = env.render()
    env.close()
    env.close()
    b = env.render()  # a closed env renders again on demand
    assert np.array_equal(a, b)


def test_target_is_drawn_in_lift():
    env = gym.make("CraneLift-v0", render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    sc = env.unwrapped._renderer.last_scene
    assert any(m.name == "target" and m.visible for m in sc.markers)
    r, g, b = (img[..., i].astype(int) for i in range(3))
    green = (g > r + 50) & (g > b + 40)
    assert green.sum() > 20
    env.close()


def test_the_background_is_drawn_once_an_episode(monkeypatch):
    """A frame redraws only what moves: the episode's background (ground, failed patch, shadows)
    is drawn at its first frame and reused until the next episode. (The frame time itself is
    measured by ``python -m crane_env.envs.render``, not asserted here.)"""
    from crane_env.envs.render import CraneRenderer

    calls = []
    real = CraneRenderer._background

    def counted(self, *args):
        calls.append(1)
        return real(self, *args)

    monkeypatch.setattr(CraneRenderer, "_background", counted)
    env = gym.make("CraneRecover-v0", render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    frames = [first]
    for _ in range(15):
        env.step(np.zeros(env.action_space.shape, np.float32))
        frames.append(env.render())
    assert len(calls) == 1
    assert all(f.shape == first.shape for f in frames)
    env.reset(seed=1)
    env.render()
    assert len(calls) == 2  # a new episode draws its own
    env.close()


@pytest.mark.slow
def test_record_video_wrapper_writes_an_mp4(tmp_path):
    pytest.importorskip("moviepy", reason="the video extra (moviepy) is not installed")
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg", reason="the video extra is not installed")
    env = gym.make("CraneRecover-v0", render_mode="rgb_array", control_period=0.05, max_episode_steps=12)
    folder = tmp_path / "videos"
    env = gym.wrappers.RecordVideo(env, str(folder), episode_trigger=lambda e: True, disable_logger=True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, term, trunc, _ = env.step(np.zeros(env.action_space.shape, np.float32))
        done = term or trunc
    env.close()
    files = sorted(p for p in os.listdir(folder) if p.endswith(".mp4"))
    assert files
    gen = imageio_ffmpeg.read_frames(str(folder / files[0]))
    meta = next(gen)
    assert meta["fps"] == pytest.approx(20.0) and tuple(meta["size"]) == (640, 480)
    assert sum(1 for _ in gen) == 13  # the reset frame and one per step


@pytest.mark.slow
def test_video_command_writes_playable_mp4s(tmp_path):
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg", reason="the video extra is not installed")
    pytest.importorskip("stable_baselines3", reason="the learned policy needs the train extra")
    from agents.video import main

    out = tmp_path / "video"
    pretrained = os.path.join(ROOT, "agents", "pretrained", "CraneRecover-v0")
    argv = ["--env", "CraneRecover-v0", "--policies", f"no-action,drop-load,{pretrained}", "--seeds", "3"]
    argv += ["--max-steps", "12", "--width", "160", "--height", "120", "--out", str(out)]
    assert main(argv) == 0
    result = json.loads((out / "videos.json").read_text())
    assert [e["label"] for e in result["episodes"]] == ["no-action", "drop-load", "learned (CraneRecover-v0)"]
    assert result["fps"] == 10.0
    for e in result["episodes"]:
        gen = imageio_ffmpeg.read_frames(e["file"])
        meta = next(gen)
        frames = [np.frombuffer(f, np.uint8).reshape(120, 160, 3) for f in gen]
        assert tuple(meta["size"]) == (160, 120) and len(frames) == e["frames"] <= 13
        assert e["frames"] == 13 or e["overturned"]
        assert all(f.std() > 10 for f in frames)
    (side,) = result["side_by_side"]
    gen = imageio_ffmpeg.read_frames(side["file"])
    meta = next(gen)
    w, h = meta["size"]
    assert w == 3 * 160 and h > 120 and h % 2 == 0
    assert sum(1 for _ in gen) == side["frames"] == max(e["frames"] for e in result["episodes"])


def test_video_command_rejects_bad_arguments(tmp_path, capsys):
    from agents.video import main

    assert main(["--policies", "no-such-policy", "--seeds", "0", "--out", str(tmp_path)]) == 2
    assert "unknown policy" in capsys.readouterr().err
    assert main(["--seeds", "0", "--episodes", "1", "--out", str(tmp_path)]) == 2
    assert main(["--seeds", "a,b", "--out", str(tmp_path)]) == 2
    assert main(["--policies", str(tmp_path), "--seeds", "0", "--out", str(tmp_path)]) == 2  # no model.zip there
