"""The agents' Python APIs and the renderer's camera, adversarially: each test is a defect an
adversarial review found (2026-12-24), fixed."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401 - registers the ids
from agents.oracle import OracleReplay, OracleSettings
from agents.policies import make_policy
from crane_env.envs.render import Camera

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GATE = os.path.join(ROOT, "agents", "pretrained", "CraneLift-v1")


def _gate_copy(tmp_path, edit_meta=None, edit_arrays=None) -> str:
    folder = tmp_path / "gate"
    shutil.copytree(GATE, folder)
    if edit_meta is not None:
        meta = json.loads((folder / "gate.json").read_text())
        (folder / "gate.json").write_text(json.dumps(edit_meta(meta)))
    if edit_arrays is not None:
        with np.load(folder / "gate.npz") as a:
            arrays = dict(a)
        edit_arrays(arrays)
        np.savez(folder / "gate.npz", **arrays)
    return str(folder)


def _reversed_features(m: dict) -> dict:
    return {**m, "features": m["features"][::-1]}


def test_a_gate_folder_that_does_not_match_its_env_or_is_broken_is_refused_naming_the_folder(tmp_path):
    """The loader checked the feature count only: a net trained on other columns of the same
    width loaded and ran on the wrong ones, and a NaN net loaded and never fired (the abort
    silently off); a broken gate.json gave KeyError, TypeError or a RecursionError."""
    env = gym.make("CraneLift-v1")
    assert type(make_policy(GATE, env)).__name__ == "AbortGate"
    cases = (
        (dict(edit_meta=_reversed_features), "trained on other features"),
        (dict(edit_arrays=lambda a: a["w0"].__setitem__((0, 0), np.nan)), "must be finite"),
        (dict(edit_meta=lambda m: {k: v for k, v in m.items() if k != "levers"}), r"lacks \['levers'\]"),
        (dict(edit_meta=lambda m: {**m, "threshold": "0.9"}), None),  # a numeric string is read as its number
        (dict(edit_meta=lambda m: {**m, "threshold": None}), "malformed"),
        (dict(edit_meta=lambda m: {**m, "levers": [1, 2]}), "malformed"),
        (dict(edit_meta=lambda m: {**m, "format": True}), "gate format True"),
        (dict(edit_meta=lambda m: {**m, "base": "oracle"}), "base must be a scripted operator"),
        (dict(edit_meta=lambda m: [1, 2]), "must hold an object"),
        (dict(edit_arrays=lambda a: a.pop("mean")), "not a readable gate"),
    )
    for k, (edit, says) in enumerate(cases):
        folder = _gate_copy(tmp_path / str(k), **edit)
        if says is None:
            make_policy(folder, env)
            continue
        with pytest.raises(ValueError, match=says):
            make_policy(folder, env)
    broken = tmp_path / "json"
    shutil.copytree(GATE, broken)
    (broken / "gate.json").write_text('{"base": "lift-seq')
    with pytest.raises(ValueError, match="not a readable gate"):
        make_policy(str(broken), env)


@pytest.mark.parametrize(
    "kw, says",
    [
        (dict(seed=-1), "seed must be >= 0"),
        (dict(seed=1.5), "seed must be an integer"),
        (dict(population=1.5, elites=1), "population must be an integer"),
        (dict(iterations=True), "iterations must be an integer"),
        (dict(init_std=-1.0), "min_std <= init_std"),
        (dict(min_std=0.0), "min_std <= init_std"),
        (dict(smoothing=2.0), r"smoothing must be in \(0, 1\]"),
        (dict(levels=(float("nan"),)), "levels must be finite"),
        (dict(levels=(5.0,)), r"levels must lie in \(0, 1\]"),
        (dict(levels=()), "one at least"),
        (dict(time_offsets=(-100.0,)), "time_offsets must be >= 0"),
        (dict(segment_offsets=(1.5, 0.5)), "increasing"),
        (dict(population="8"), "population must be an integer"),
    ],
)
def test_oracle_settings_refuse_what_the_search_would_fail_on_after_its_rollouts(kw, says):
    with pytest.raises(ValueError, match=says):
        OracleSettings(**kw)


def test_oracle_settings_that_searched_before_are_still_taken():
    OracleSettings(thresholds_deg=(5.0,), time_offsets=(), levels=(1.0,), population=2, iterations=1, elites=1)
    assert OracleSettings(population=np.int64(7)).population == 7
    # the defaults keep their values and types, so the cache keys of earlier runs still match
    d = OracleSettings().to_dict()
    for f in dataclasses.fields(OracleSettings):
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        assert d[f.name] == default and type(d[f.name]) is type(default), f.name


def test_the_oracle_as_a_policy_says_what_it_needs():
    """make_policy("oracle") with nothing loaded blamed "not its scenario"; a batch got one row."""
    env = gym.make("CraneRecover-v1")
    obs, _ = env.reset(seed=0)
    p = make_policy("oracle", env)
    with pytest.raises(RuntimeError, match="evaluate.py loads"):
        p.predict(obs)
    p.load(np.zeros((3, 5)))
    with pytest.raises(ValueError, match="not a batch"):
        p.predict(np.stack([obs, obs]))
    assert p.predict(obs)[0].shape == (5,)
    assert isinstance(p, OracleReplay)


def test_the_camera_takes_numpy_numbers_and_refuses_bools_and_bad_targets():
    c = Camera(azimuth=np.float32(30.0), elevation=np.int64(20), distance=np.float64(25.0))
    assert c.azimuth == 30.0 and type(c.azimuth) is float
    for kw, says in (
        (dict(azimuth=True), "Camera.azimuth must be a finite number"),
        (dict(distance=True), "Camera.distance"),
        (dict(target=5), "Camera.target"),
        (dict(target=("a", 0, 0)), "Camera.target"),
    ):
        with pytest.raises(ValueError, match=says):
            Camera(**kw)


def test_the_video_command_refuses_negative_and_repeated_seeds(tmp_path, capsys):
    from agents.video import main

    for seeds in ("-1", "3,3"):
        assert main(["--policies", "no-action", "--seeds", seeds, "--out", str(tmp_path)]) == 2
        assert "distinct integers >= 0" in capsys.readouterr().err


@pytest.mark.slow
def test_the_video_command_takes_an_odd_width(tmp_path):
    """An odd --width padded the frames to even but not the captions: the side-by-side stack failed."""
    pytest.importorskip("imageio_ffmpeg", reason="the video extra is not installed")
    from agents.video import main

    out = tmp_path / "v"
    argv = ["--env", "CraneRecover-v1", "--policies", "no-action,stop", "--seeds", "0", "--max-steps", "2"]
    assert main([*argv, "--width", "65", "--height", "49", "--out", str(out)]) == 0
    result = json.loads((out / "videos.json").read_text())
    assert len(result["side_by_side"]) == 1 and os.path.getsize(result["side_by_side"][0]["file"]) > 0
