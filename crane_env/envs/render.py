"""Off-screen 3D rendering of the crane for ``render_mode="rgb_array"`` (a numpy + Pillow
software rasteriser: no GPU, no OpenGL, no display).

The scene (:class:`SceneBuilder`) is built from the model and the simulator's state only: the
carrier spans the model's wheels, the outrigger beams, jacks and pads stand at the supports'
positions (frame 6), the turret sits at the swing axis and the boom pivot (the simulator's frame-8
origin), the boom runs from the pivot to ``sim.boom_tip`` with the model's retracted telescope
length as its base section, the rope ends at ``sim.hook_position``, and the load's size follows
the payload. The ground patch under each support sinks by ``sim.ground_displacement`` (a pit,
outlined in red once the scenario's ground failure has happened); a released load lies on the
ground where it was dropped. The same scene drives the live viewer (:mod:`crane_env.envs.viewer`).

:class:`CraneRenderer` draws it in perspective: flat-shaded boxes and prisms sorted back to front
(painter's algorithm, back faces culled), sun shadows on the ground, a sky and a tiled ground
drawn once per episode, 2x supersampling, then the heads-up text and the support-force bars.
The camera (:class:`Camera`, or a preset name of :data:`CAMERA_PRESETS`) orbits a point framed
on the crane at the start of each episode; its azimuth is measured from the boom's heading by
default, so every episode is seen from the same side of the boom.

``python -m crane_env.envs.render`` times the frames and writes a sample PNG. The camera and the
rasteriser's primitives live in :mod:`.render_raster`, the scene in :mod:`.render_scene`; their
names are re-exported here.
"""

from __future__ import annotations

import math

import numpy as np

# the camera and rasteriser primitives, and the scene: moved unchanged, re-exported here
from crane_env.envs.render_raster import (
    _BOX_N,  # noqa: F401
    _BOX_V,  # noqa: F401
    _CYL_N,  # noqa: F401
    _CYL_V,  # noqa: F401
    CAMERA_FRAMES,  # noqa: F401
    CAMERA_PRESETS,
    Camera,
    Glyphs,
    _box_template,  # noqa: F401
    _cross,  # noqa: F401
    _prism_template,  # noqa: F401
    _solid_faces,
    _unit,
    _View,
    check_size,
    load_font,
    make_camera,
)
from crane_env.envs.render_scene import (
    COLORS,
    LOAD_DENSITY,  # noqa: F401
    RGB,  # noqa: F401
    Marker,  # noqa: F401
    Patch,
    Scene,
    SceneBuilder,
    Segment,  # noqa: F401
    Solid,  # noqa: F401
    _beam,  # noqa: F401
    _Dims,  # noqa: F401
    _frame_from,  # noqa: F401
    camera_pose,
)
from crane_env.physics.model import SUPPORT_NAMES


class CraneRenderer:
    """Perspective frames of the crane, (height, width, 3) uint8.

    ``camera``: a :class:`Camera`, a name of :data:`CAMERA_PRESETS` or a dict of Camera
    fields; ``supersample``: drawing scale for anti-aliasing (1 = none, fastest).
    """

    SKY_TOP, SKY_HORIZON = (150, 185, 225), (226, 234, 242)
    GROUND = ((178, 170, 146), (168, 160, 136))

    def __init__(self, width: int = 640, height: int = 480, camera=None, supersample: int = 2):
        self.width, self.height = check_size("width", width), check_size("height", height)
        self.camera = make_camera(camera)
        if supersample not in (1, 2, 3):
            raise ValueError(f"supersample must be 1, 2 or 3, got {supersample!r}")
        self.ss = supersample
        self.builder = SceneBuilder()
        self._bg = None  # (background image, its shadowed copy, view) of the episode
        self._font = Glyphs(load_font(max(9, round(self.height / 38))))
        self._font_small = Glyphs(load_font(max(8, round(self.height / 48))))
        self._font_bold = Glyphs(load_font(max(9, round(self.height / 34)), bold=True))
        self.last_scene: Scene | None = None
        self._panel = None

    # ------------------------------------------------------------------ camera
    def _view(self, sc: Scene) -> _View:
        eye, target = camera_pose(self.camera, sc, self.width / self.height)
        return _View(eye, target, self.camera.fov, self.width * self.ss, self.height * self.ss)

    def _background(self, view: _View, sc: Scene):
        from PIL import Image, ImageDraw

        W, H = self.width * self.ss, self.height * self.ss
        # horizon: where the camera's horizontal direction of view meets the picture
        fwd = view.M[2].copy()
        fwd[2] = 0.0
        fwd = _unit(fwd) if np.linalg.norm(fwd) > 1e-9 else np.array([1.0, 0.0, 0.0])
        c = view.cam(view.eye + 1e4 * fwd)
        y_h = float(view.pix(c)[1]) if c[2] > 0 else -1.0
        rows = np.arange(H, dtype=float)
        f = np.clip(rows / max(y_h, 1.0), 0.0, 1.0)[:, None] ** 0.7
        sky = (1 - f) * np.array(self.SKY_TOP) + f * np.array(self.SKY_HORIZON)
        img = Image.fromarray(np.broadcast_to(sky[:, None, :], (H, W, 3)).astype(np.uint8))
        draw = ImageDraw.Draw(img)
        # tiled ground around the framing centre, fading into the horizon colour
        tile = max(1.0, round(sc.radius / 5.0))
        n = 40
        cx, cy = (round(sc.center[0] / tile) * tile, round(sc.center[1] / tile) * tile)
        far = n * tile
        ii, jj = np.meshgrid(np.arange(-n, n), np.arange(-n, n), indexing="ij")
        x0, y0 = cx + ii.ravel() * tile, cy + jj.ravel() * tile
        P = np.zeros((x0.size, 4, 3))
        P[:, :, 0] = x0[:, None] + np.array([0, tile, tile, 0])
        P[:, :, 1] = y0[:, None] + np.array([0, 0, tile, tile])
        C = view.cam(P)
        r = np.hypot(x0 + 0.5 * tile - sc.center[0], y0 + 0.5 * tile - sc.center[1]) / far
        base = np.array(self.GROUND, float)[(ii.ravel() + jj.ravel()) % 2]
        hz = np.array(self.SKY_HORIZON, float)
        cols = (base + (hz - base) * np.minimum(1.0, r**1.5)[:, None]).astype(int).tolist()
        front = (C[..., 2] >= view.NEAR).all(axis=1)
        cross = (C[..., 2] >= view.NEAR).any(axis=1) & ~front
        px = view.pix(C)
        on = front & (px[..., 0].max(axis=1) >= 0) & (px[..., 0].min(axis=1) <= W)
        on &= (px[..., 1].max(axis=1) >= 0) & (px[..., 1].min(axis=1) <= H)
        for k in np.flatnonzero(on | cross).tolist():
            poly = px[k] if on[k] else view.pix(view.clip(C[k]))
            if len(poly) >= 3:
                draw.polygon([tuple(p) for p in poly.tolist()], fill=tuple(cols[k]))
        dark = img.point(lambda v: int(v * 0.62))
        return img, dark

    # ------------------------------------------------------------------ frame
    def render(self, sim, scenario=None, target=None, *, released: bool | None = None, overturned: bool = False):
        from PIL import Image, ImageDraw

        sc = self.builder.build(sim, scenario, target, released=released, overturned=overturned)
        self.last_scene = sc
        if sc.new_episode or self._bg is None:
            view = self._view(sc)
            self._bg = (*self._background(view, sc), view)
        bg, dark, view = self._bg
        ss = self.ss
        W, H = self.width * ss, self.height * ss
        V, N, Cc = _solid_faces(sc.solids)
        sun = self._sun(view)
        # shadows: the sunlit faces projected along the sun onto z = 0
        img = bg.copy()
        if len(V):
            lit = N @ sun > 0.0
            Vs = V[lit]
            Vs = Vs - (np.maximum(Vs[..., 2], 0.0) / sun[2])[..., None] * sun
            Vs[..., 2] = 0.0
            Cs = view.cam(Vs)
            ok = (Cs[..., 2] > view.NEAR).all(axis=1)
            if ok.any():
                spx = view.pix(Cs[ok])
                lo = np.maximum(np.floor(spx.reshape(-1, 2).min(axis=0)), 0).astype(int)
                hi = np.minimum(np.ceil(spx.reshape(-1, 2).max(axis=0)) + 1, [W, H]).astype(int)
                if (hi > lo).all():
                    box = (int(lo[0]), int(lo[1]), int(hi[0]), int(hi[1]))
                    mask = Image.new("L", (box[2] - box[0], box[3] - box[1]), 0)
                    md = ImageDraw.Draw(mask)
                    for poly in (spx - lo).tolist():
                        md.polygon([tuple(p) for p in poly], fill=255)
                    img.paste(dark.crop(box), box[:2], mask)
        draw = ImageDraw.Draw(img)
        for p in sc.patches:
            self._patch(img, draw, view, p)
        # solids and segments, back to front
        items = []
        if len(V):
            Cv = view.cam(V)
            cen = V.mean(axis=1)
            front = np.einsum("ij,ij->i", N, cen - view.eye) < 0.0
            ok = front & (Cv[..., 2] > view.NEAR).all(axis=1)
            lam = np.clip(N @ sun, 0.0, 1.0)
            # a little light from the camera side keeps the shadowed faces readable
            fill = np.clip(Cc * (0.42 + 0.5 * lam + 0.12 * np.clip(-(N @ view.M[2]), 0, 1))[:, None], 0, 255)
            px = view.pix(Cv)
            depth = Cv[..., 2].mean(axis=1)
            idx = np.flatnonzero(ok)
            cols = fill[idx].astype(int).tolist()
            edges = (fill[idx] * 0.72).astype(int).tolist()
            for k, c, e in zip(idx.tolist(), cols, edges):
                items.append((depth[k], 0, px[k], (tuple(c), tuple(e))))
        for s in sc.segments:
            if not s.visible:
                continue
            ca, cb = view.cam(s.a), view.cam(s.b)
            if ca[2] > view.NEAR and cb[2] > view.NEAR:
                items.append((0.5 * (ca[2] + cb[2]) - 0.3, 1, view.pix(np.stack([ca, cb])), s))
        items.sort(key=lambda it: -it[0])
        for _, kind, px, extra in items:
            pts = [tuple(p) for p in px.tolist()]
            if kind == 0:
                draw.polygon(pts, fill=extra[0], outline=extra[1])
            else:
                draw.line(pts, fill=extra.color, width=max(1, round(extra.width * ss * self.height / 480)))
        if ss > 1:
            img = img.reduce(ss)
        self._overlay(img, view, sc)
        return np.asarray(img, dtype=np.uint8).copy()

    def project(self, points) -> np.ndarray:
        """Pixel coordinates (x right, y down) in the last frame of world points (n, 3)."""
        if self._bg is None:
            raise RuntimeError("render a frame first")
        return self._bg[2].project(np.asarray(points, float)) / self.ss

    def _sun(self, view: _View) -> np.ndarray:
        f = view.M[2]
        az = math.atan2(-f[1], -f[0]) + math.radians(40.0)  # from the camera's side, to the left
        el = math.radians(55.0)
        return np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])

    def _patch(self, img, draw, view: _View, p: Patch) -> None:
        from PIL import Image, ImageDraw

        if p.depth < 0.003 and not p.failed:
            return
        x, y, h = float(p.center[0]), float(p.center[1]), p.half
        top = np.array([[x - h, y - h, 0], [x + h, y - h, 0], [x + h, y + h, 0], [x - h, y + h, 0]], float)
        Ct = view.cam(top)
        if (Ct[:, 2] <= view.NEAR).any():
            return
        opening = view.pix(Ct)
        lo = np.floor(opening.min(axis=0)).astype(int) - 2
        hi = np.ceil(opening.max(axis=0)).astype(int) + 2
        lo = np.maximum(lo, 0)
        hi = np.minimum(hi, [img.width, img.height])
        if (hi <= lo).any():
            return
        if p.depth >= 0.003:
            bot = top - np.array([0, 0, p.depth])
            color = np.array(COLORS["pit_failed" if p.failed else "pit"], float)
            layer = img.crop((int(lo[0]), int(lo[1]), int(hi[0]), int(hi[1])))
            ld = ImageDraw.Draw(layer)
            faces = [bot]  # the floor, then the walls whose inside faces the camera
            normals = [np.array([0.0, 0.0, 1.0])]
            for i in range(4):
                j = (i + 1) % 4
                faces.append(np.array([top[i], top[j], bot[j], bot[i]]))
                m = 0.5 * (top[i] + top[j])
                normals.append(_unit(np.array([x - m[0], y - m[1], 0.0])))
            for F, n, shade in zip(faces, normals, (0.75, 0.55, 0.65, 0.5, 0.6)):
                if n @ (F.mean(axis=0) - view.eye) >= 0.0 and n[2] < 0.5:
                    continue
                pts = view.pix(view.cam(F)) - lo
                ld.polygon([tuple(q) for q in pts.tolist()], fill=tuple(int(v * shade) for v in color))
            mask = Image.new("L", layer.size, 0)
            ImageDraw.Draw(mask).polygon([tuple(q) for q in (opening - lo).tolist()], fill=255)
            img.paste(layer, (int(lo[0]), int(lo[1])), mask)
        if p.failed:
            draw.polygon([tuple(q) for q in opening.tolist()], outline=COLORS["failed"], width=max(1, 2 * self.ss))

    def _overlay(self, img, view: _View, sc: Scene) -> None:
        from PIL import ImageDraw

        draw = ImageDraw.Draw(img)
        s = self.ss
        W, H = img.width, img.height
        # labels of the failure, the release and the target, with leader lines
        placed = []
        for m in sc.markers:
            if not m.visible or not m.text:
                continue
            c = view.cam(m.position)
            if c[2] <= view.NEAR:
                continue
            ax, ay = (view.pix(c) / s).tolist()
            tw = self._font_small.length(m.text)
            th = self._font_small.size + 4
            lx = min(max(4, ax + 0.04 * W), W - tw - 8)
            ly = min(max(4, ay - 0.12 * H), H - th - 4)
            while any(abs(ly - q) < th + 2 for q in placed):
                ly += th + 2
            placed.append(ly)
            draw.line([(ax, ay), (lx, ly + th)], fill=m.color, width=max(1, round(H / 400)))
            r = max(2, round(H / 160))
            draw.ellipse([ax - r, ay - r, ax + r, ay + r], fill=m.color)
            draw.rectangle([lx - 3, ly - 1, lx + tw + 3, ly + th], fill=(255, 255, 255), outline=m.color)
            self._font_small.draw(img, (lx, ly + 1), m.text, m.color)
        # heads-up text
        y = 6
        for i, (text, col) in enumerate(sc.hud):
            font = self._font_bold if i >= 2 else self._font
            font.draw(img, (8, y), text, col)
            y += font.size + 4
        # support force bars, bottom left: the panel with its labels drawn once
        if sc.forces is not None:
            n = len(sc.forces)
            bw = max(4, round(W / 80))
            gap = max(2, bw // 3)
            bh = round(H / 7)
            x0, y0 = 10, H - 8 - self._font_small.size - 4
            key = (W, H, tuple(sc.support_labels))
            if self._panel is None or self._panel[0] != key:
                from PIL import Image

                box = (x0 - 4, y0 - bh - 4, x0 + n * (bw + gap) + 2, H - 4)
                panel = Image.new("RGB", (box[2] - box[0], box[3] - box[1]), (255, 255, 255))
                pd = ImageDraw.Draw(panel)
                pd.line([(2, y0 - box[1]), (n * (bw + gap) + 4, y0 - box[1])], fill=(90, 90, 90))
                for i, lab in enumerate(sc.support_labels):
                    cx = 4 + i * (bw + gap) + bw / 2 - self._font_small.length(lab) / 2
                    self._font_small.draw(panel, (cx, y0 - box[1] + 2), lab, (60, 60, 60))
                self._panel = (key, panel, box)
            _, panel, box = self._panel
            img.paste(panel, box[:2])
            for i, (f, col) in enumerate(zip(sc.forces, sc.force_colors)):
                x = x0 + i * (bw + gap)
                hgt = round(bh * min(max(float(f), 0.0) / 0.5, 1.0))  # full bar: half the machine's weight
                if hgt >= 1:
                    draw.rectangle([x, y0 - hgt, x + bw - 1, y0 - 1], fill=col)

    def close(self) -> None:
        self._bg = None


def _bench(argv=None) -> int:  # pragma: no cover - a command
    import argparse
    import time

    import gymnasium as gym

    import crane_env  # noqa: F401

    p = argparse.ArgumentParser(description="Time the rgb_array frames and write a sample PNG.")
    p.add_argument("--env", default="CraneRecover-v1")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--camera", default="default")
    p.add_argument("--frames", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--png", default="out/render_sample.png")
    a = p.parse_args(argv)
    env = gym.make(a.env, render_mode="rgb_array", render_width=a.width, render_height=a.height, camera=a.camera)
    env.reset(seed=a.seed)
    env.render()
    times = []
    for _ in range(a.frames):
        _, _, term, trunc, _ = env.step(np.zeros(env.action_space.shape, np.float32))
        t0 = time.perf_counter()
        frame = env.render()
        times.append(time.perf_counter() - t0)
        if term or trunc:
            env.reset()
    import os

    from PIL import Image

    os.makedirs(os.path.dirname(a.png) or ".", exist_ok=True)
    Image.fromarray(frame).save(a.png)
    ms = 1e3 * np.array(times)
    size = f"{a.width}x{a.height}"
    print(f"{size} {a.camera}: {ms.mean():.1f} ms per frame (median {np.median(ms):.1f}, max {ms.max():.1f})")
    print(f"wrote {a.png}")
    env.close()
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(_bench())


__all__ = [
    "CAMERA_PRESETS",
    "Camera",
    "CraneRenderer",
    "Glyphs",
    "SUPPORT_NAMES",
    "Scene",
    "SceneBuilder",
    "camera_pose",
    "load_font",
    "make_camera",
]
