"""MP4s of chosen evaluation episodes: one per policy and scenario, and the policies side by side.

    python -m agents.video --env CraneRecover-v0 \\
        --policies no-action,drop-load,agents/pretrained/CraneRecover-v0 --seeds 0,1 --out out/video

Every policy runs the same seeded scenario (``--seeds``, or ``--episodes K,..`` for the scenarios
of evaluate.py's held-out set, seed 20000 + K) in lockstep; each frame is the env's own
``rgb_array`` render (:mod:`crane_env.envs.render`; ``--width``, ``--height``, ``--camera``),
written at the env's ``render_fps`` (one frame per control period: real time) unless ``--fps``
says otherwise. Writes ``<policy>_seed<seed>.mp4`` per episode, ``side_by_side_seed<seed>.mp4``
(the policies' frames tiled in a row under their names and outcomes; an episode that ended
holds its last frame) and ``videos.json`` (files, frames, outcomes). Needs the ``video`` extra
(imageio-ffmpeg, which bundles an ffmpeg binary).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys

import numpy as np

from agents.training import TEST_SEED0, check_env_id


def _int_list(text: str, what: str) -> list[int]:
    try:
        out = [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise ValueError(f"{what} must be comma-separated integers, got {text!r}") from None
    if not out:
        raise ValueError(f"{what} names no episode")
    if min(out) < 0 or len(set(out)) != len(out):  # a repeated seed would write over its own files
        raise ValueError(f"{what} must be distinct integers >= 0, got {text!r}")
    return out


def resolve_policy(name: str) -> str:
    """A run folder (holding model.zip, as agents/pretrained/<env>/) means its model.zip; an
    RLlib checkpoint or ``--engine rllib`` run folder stays a folder (make_policy loads it)."""
    if os.path.isdir(name):
        from agents.rllib_policy import is_rllib_path

        if is_rllib_path(name):
            return name
        path = os.path.join(name, "model.zip")
        if not os.path.isfile(path):
            raise FileNotFoundError(f"{name!r} is a folder without a model.zip")
        return path
    return name


def policy_label(name: str) -> str:
    """What a column is called: a scripted operator's name, or "learned (<run folder>)"."""
    if name.endswith(".zip") or os.sep in name or os.path.exists(name):
        path = os.path.abspath(name)
        folder = os.path.basename(os.path.dirname(path)) if path.endswith(".zip") else os.path.basename(path)
        return f"learned ({folder})"
    return name


def _stem(label: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", label).strip("_") or "policy"


def _writer(path: str, width: int, height: int, fps: float):
    import imageio_ffmpeg

    w = imageio_ffmpeg.write_frames(
        path,
        (width, height),
        fps=fps,
        codec="libx264",
        pix_fmt_out="yuv420p",
        quality=7,
        macro_block_size=2,
        ffmpeg_log_level="error",
    )
    w.send(None)
    return w


def _even(frame: np.ndarray) -> np.ndarray:
    """Pad a frame with white to even width and height (yuv420p needs them)."""
    h, w = frame.shape[:2]
    if h % 2 == 0 and w % 2 == 0:
        return frame
    out = np.full((h + h % 2, w + w % 2, 3), 255, np.uint8)
    out[:h, :w] = frame
    return out


class _Caption:
    """A strip with a policy's name and the episode's outcome, above its tile."""

    def __init__(self, width: int):
        from crane_env.envs.render import Glyphs, load_font

        self.width = width
        self.height = max(18, round(width / 24))
        self.font = Glyphs(load_font(round(self.height * 0.62), bold=True))

    def draw(self, label: str, status: str, color) -> np.ndarray:
        from PIL import Image

        img = Image.new("RGB", (self.width, self.height), (245, 245, 245))
        y = (self.height - self.font.size) / 2 - 1
        self.font.draw(img, (8, y), label, (20, 20, 20))
        if status:
            self.font.draw(img, (self.width - 8 - self.font.length(status), y), status, color)
        return np.asarray(img)


def _status(info: dict, done: bool) -> tuple[str, tuple[int, int, int]]:
    if info.get("overturned"):
        return f"overturned at {info['time']:.1f} s", (190, 30, 30)
    if info.get("is_success"):
        return f"target reached at {info['time']:.1f} s", (30, 140, 50)
    if info.get("sim_error"):
        return f"sim error: {info['sim_error']}", (190, 30, 30)
    if done:
        return f"upright at {info['time']:.1f} s", (30, 110, 190)
    return "", (0, 0, 0)


def record(args: argparse.Namespace) -> dict:
    """Run and write the episodes; returns what ``videos.json`` holds."""
    import gymnasium as gym

    import crane_env  # noqa: F401 - registers the envs
    from agents.policies import make_policy

    env_id = check_env_id(args.env)
    names = [p.strip() for p in args.policies.split(",") if p.strip()]
    if not names:
        raise ValueError("--policies names no policy")
    if args.seeds is not None and args.episodes is not None:
        raise ValueError("give --seeds or --episodes, not both")
    if args.seeds is not None:
        seeds = _int_list(args.seeds, "--seeds")
    else:
        seeds = [TEST_SEED0 + k for k in _int_list(args.episodes or "0", "--episodes")]
    if args.max_steps is not None and args.max_steps < 1:
        raise ValueError("--max-steps must be >= 1")
    kw = dict(render_mode="rgb_array", render_width=args.width, render_height=args.height, camera=args.camera)
    if args.max_steps is not None:
        kw["max_episode_steps"] = args.max_steps
    envs = [gym.make(env_id, **kw) for _ in names]
    policies = [make_policy(resolve_policy(n), e) for n, e in zip(names, envs)]
    labels = [policy_label(n) for n in names]
    stems, seen = [], set()
    for lab in labels:
        s = _stem(lab)
        while s in seen:
            s += "_"
        seen.add(s)
        stems.append(s)
    fps = float(args.fps) if args.fps is not None else float(envs[0].metadata["render_fps"])
    if not fps > 0:
        raise ValueError("--fps must be > 0")
    os.makedirs(args.out, exist_ok=True)
    caption = _Caption(args.width + args.width % 2)  # the frames' padded width (_even)
    result: dict = {"env": env_id, "fps": fps, "width": args.width, "height": args.height, "episodes": []}
    for seed in seeds:
        obs, infos, frames, done = [], [], [], []
        for env, pol in zip(envs, policies):
            o, info = env.reset(seed=seed)
            if hasattr(pol, "reset"):
                pol.reset()
            obs.append(o)
            infos.append(info)
            frames.append(_even(env.render()))
            done.append(False)
        h, w = frames[0].shape[:2]
        paths = [os.path.join(args.out, f"{s}_seed{seed}.mp4") for s in stems]
        writers = [_writer(p, w, h, fps) for p in paths]
        tiled_path = os.path.join(args.out, f"side_by_side_seed{seed}.mp4")
        tiled = None
        if not args.no_side_by_side:
            th = h + caption.height
            tiled = _writer(tiled_path, len(envs) * w, th + th % 2, fps)
        counts = [0] * len(envs)
        starts = [True] * len(envs)
        written_last = [False] * len(envs)  # the episode's final frame is in its file
        try:
            while True:
                for k in range(len(envs)):
                    if not written_last[k]:
                        writers[k].send(frames[k].tobytes())
                        counts[k] += 1
                        written_last[k] = done[k]
                if tiled is not None:
                    tiles = []
                    for k in range(len(envs)):
                        status, color = _status(infos[k], done[k])
                        tiles.append(np.vstack([caption.draw(labels[k], status, color), frames[k]]))
                    tiled.send(_even(np.hstack(tiles)).tobytes())
                if all(done):
                    break
                for k, (env, pol) in enumerate(zip(envs, policies)):
                    if done[k]:
                        continue
                    a, _ = pol.predict(obs[k], episode_start=np.array([starts[k]]), deterministic=True)
                    starts[k] = False
                    obs[k], _, term, trunc, infos[k] = env.step(np.asarray(a).reshape(env.action_space.shape))
                    frames[k] = _even(env.render())
                    done[k] = bool(term or trunc)
        finally:
            for wr in writers:
                wr.close()
            if tiled is not None:
                tiled.close()
        for k in range(len(envs)):
            info = infos[k]
            result["episodes"].append(
                {
                    "policy": names[k],
                    "label": labels[k],
                    "seed": seed,
                    "file": paths[k],
                    "frames": counts[k],
                    "time_s": float(info["time"]),
                    "overturned": bool(info["overturned"]),
                    "released": bool(info["payload_released"]),
                    "success": bool(info.get("is_success", False)),
                    "failed_support": info.get("failed_support"),
                }
            )
        if tiled is not None:
            result.setdefault("side_by_side", []).append({"seed": seed, "file": tiled_path, "frames": max(counts)})
    for env in envs:
        env.close()
    with open(os.path.join(args.out, "videos.json"), "w") as f:
        json.dump(result, f, indent=2)
    return result


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description="Write MP4s of crane episodes, scripted and learned side by side.")
    p.add_argument("--env", default="CraneRecover-v1")
    p.add_argument(
        "--policies",
        default="no-action,drop-load",
        help="comma-separated scripted names, SB3 .zip paths or run folders holding a model.zip "
        "(e.g. agents/pretrained/CraneRecover-v0)",
    )
    p.add_argument("--seeds", default=None, help="comma-separated scenario seeds")
    p.add_argument(
        "--episodes",
        default=None,
        help=f"comma-separated indices into evaluate.py's held-out scenarios (seed {TEST_SEED0} + index); default 0",
    )
    p.add_argument("--out", default=os.path.join("out", "video"))
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--camera", default="default", help="a camera preset of crane_env.envs.render.CAMERA_PRESETS")
    p.add_argument("--fps", type=float, default=None, help="frames per second (default: the env's render_fps)")
    p.add_argument("--max-steps", type=int, default=None, help="cut each episode after this many steps")
    p.add_argument("--no-side-by-side", action="store_true", help="only the per-episode files")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        result = record(args)
    except ImportError as e:
        print(f'error: {e} (install the video extra: pip install -e ".[video]")', file=sys.stderr)
        return 2
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for e in result["episodes"]:
        what = "overturned" if e["overturned"] else ("reached the target" if e["success"] else "upright")
        print(
            f"{e['file']}: {e['frames']} frames, {e['time_s']:.1f} s, {what}" + (", released" if e["released"] else "")
        )
    for s in result.get("side_by_side", []):
        print(f"{s['file']}: {s['frames']} frames")
    return 0


if __name__ == "__main__":
    sys.exit(main())
