"""The camera and the software rasteriser's primitives of :mod:`crane_env.envs.render` (moved here
unchanged; every name stays importable from :mod:`crane_env.envs.render`): :class:`Camera` and its
presets, the vector helpers, the box/prism face templates, the glyph cache and the perspective view."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from crane_env.envs.render_scene import Solid


# --------------------------------------------------------------------------- camera
CAMERA_FRAMES = ("boom", "carrier", "world")


@dataclass(frozen=True)
class Camera:
    """Where the picture is taken from.

    ``azimuth`` (deg) is the camera's direction seen from the target, counter-clockwise from
    above, measured from the boom's heading at the episode start (``frame="boom"``), from the
    carrier's forward axis (``"carrier"``) or from world x (``"world"``). ``elevation`` (deg)
    above the horizon; ``distance`` (m) from the target, None to fit the crane's reach in the
    picture; ``fov`` the vertical field of view (deg); ``target`` a world point to look at, None
    for a point framed on the crane (base, boom reach) at the episode start (a crane does not
    travel: the camera stays put over an episode); ``zoom`` > 1 brings a fitted camera closer.
    """

    azimuth: float = -62.0
    elevation: float = 20.0
    distance: float | None = None
    fov: float = 40.0
    target: tuple[float, float, float] | None = None
    frame: str = "boom"
    zoom: float = 1.0

    def __post_init__(self):
        for name in ("azimuth", "elevation", "fov", "zoom"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
                raise ValueError(f"Camera.{name} must be a finite number, got {v!r}")
            object.__setattr__(self, name, float(v))
        if not -89.0 <= self.elevation <= 89.0:
            raise ValueError(f"Camera.elevation must be in [-89, 89] deg, got {self.elevation!r}")
        if not 0.1 <= self.zoom <= 20.0:
            raise ValueError(f"Camera.zoom must be in [0.1, 20], got {self.zoom!r}")
        if not 5.0 <= self.fov <= 120.0:
            raise ValueError(f"Camera.fov must be in [5, 120] deg, got {self.fov!r}")
        if self.distance is not None and not (
            isinstance(self.distance, numbers.Real)
            and not isinstance(self.distance, bool)
            and math.isfinite(self.distance)
            and self.distance > 0
        ):
            raise ValueError(f"Camera.distance must be > 0 m or None, got {self.distance!r}")
        if self.target is not None:
            try:
                t = tuple(float(x) for x in self.target)
            except (TypeError, ValueError):
                raise ValueError(
                    f"Camera.target must be 3 finite world coordinates or None, got {self.target!r}"
                ) from None
            if len(t) != 3 or not all(math.isfinite(x) for x in t):
                raise ValueError(f"Camera.target must be 3 finite world coordinates or None, got {self.target!r}")
            object.__setattr__(self, "target", t)
        if self.frame not in CAMERA_FRAMES:
            raise ValueError(f"Camera.frame must be one of {CAMERA_FRAMES}, got {self.frame!r}")


#: named cameras: ``camera="side"`` or ``camera={"preset": "side", "distance": 40}``
CAMERA_PRESETS: dict[str, Camera] = {
    "default": Camera(),
    # square to the boom's plane: the tilt towards the load is seen edge-on
    "side": Camera(azimuth=-90.0, elevation=6.0),
    # behind the turret, looking along the boom
    "behind": Camera(azimuth=180.0, elevation=25.0, zoom=0.8),
    "front": Camera(azimuth=0.0, elevation=12.0, frame="carrier"),
    "top": Camera(azimuth=-90.0, elevation=85.0),
    "close": Camera(azimuth=-45.0, elevation=25.0, zoom=1.8),
}


def make_camera(spec=None) -> Camera:
    """A :class:`Camera` from None (the default), a preset name, a dict of Camera fields (with
    an optional ``"preset"`` to start from) or a Camera; ValueError otherwise."""
    if spec is None:
        return CAMERA_PRESETS["default"]
    if isinstance(spec, Camera):
        return spec
    if isinstance(spec, str):
        if spec not in CAMERA_PRESETS:
            raise ValueError(
                f"camera must be one of the presets {tuple(CAMERA_PRESETS)}, a dict or a Camera, got {spec!r}"
            )
        return CAMERA_PRESETS[spec]
    if isinstance(spec, dict):
        spec = dict(spec)
        base = make_camera(spec.pop("preset", None))
        known = {f.name for f in fields(Camera)}
        unknown = set(spec) - known
        if unknown:
            raise ValueError(f"camera has unknown keys {sorted(unknown)}; known: preset, {', '.join(sorted(known))}")
        values = {f.name: getattr(base, f.name) for f in fields(Camera)}
        values.update(spec)
        return Camera(**values)
    raise ValueError(f"camera must be None, a preset name, a dict or a Camera, got {type(spec).__name__}")


def check_size(name: str, value) -> int:
    """A frame width or height in pixels (16..4096)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or not 16 <= int(value) <= 4096:
        raise ValueError(f"{name} must be an integer number of pixels in [16, 4096], got {value!r}")
    return int(value)


def _cross(a, b) -> np.ndarray:
    """Cross product of two 3-vectors (np.cross's generality costs ~20 us a call)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-12 else v * 0.0


# --------------------------------------------------------------------------- rasteriser
def _box_template():
    s = np.array(
        [
            # -x, +x, -y, +y, -z, +z faces, counter-clockwise seen from outside
            [[-1, -1, -1], [-1, -1, 1], [-1, 1, 1], [-1, 1, -1]],
            [[1, -1, -1], [1, 1, -1], [1, 1, 1], [1, -1, 1]],
            [[-1, -1, -1], [1, -1, -1], [1, -1, 1], [-1, -1, 1]],
            [[-1, 1, -1], [-1, 1, 1], [1, 1, 1], [1, 1, -1]],
            [[-1, -1, -1], [-1, 1, -1], [1, 1, -1], [1, -1, -1]],
            [[-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]],
        ],
        float,
    )
    n = np.array([[-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, -1], [0, 0, 1]], float)
    return 0.5 * s, n


def _prism_template(k: int = 12):
    a = 2 * math.pi * (np.arange(k) + 0.5) / k
    ring = 0.5 * np.column_stack([np.cos(a), np.sin(a)])
    quads, normals = [], []
    for i in range(k):
        j = (i + 1) % k
        quads.append([[*ring[i], -0.5], [*ring[j], -0.5], [*ring[j], 0.5], [*ring[i], 0.5]])
        m = 0.5 * (a[i] + a[j]) if j else 0.5 * (a[i] + a[j] + 2 * math.pi)
        normals.append([math.cos(m), math.sin(m), 0.0])
    for z, sgn in ((0.5, 1.0), (-0.5, -1.0)):  # caps as a fan of quads
        idx = list(range(k)) if sgn > 0 else list(range(k))[::-1]
        for i in range(1, k - 2, 2):
            q = [idx[0], idx[i], idx[i + 1], idx[i + 2]]
            quads.append([[*ring[m], z] for m in q])
            normals.append([0.0, 0.0, sgn])
    return np.array(quads, float), np.array(normals, float)


_BOX_V, _BOX_N = _box_template()
_CYL_V, _CYL_N = _prism_template(12)


def _solid_faces(solids: list[Solid]):
    """Faces (F, 4, 3), normals (F, 3), colours (F, 3) of the visible solids."""
    V, N, C = [], [], []
    for s in solids:
        if not s.visible:
            continue
        tv, tn = (_BOX_V, _BOX_N) if s.shape == "box" else (_CYL_V, _CYL_N)
        R = s.rotation
        V.append((tv * s.size) @ R.T + s.center)
        N.append(tn @ R.T)
        C.append(np.tile(np.asarray(s.color, float), (len(tn), 1)))
    if not V:
        return np.zeros((0, 4, 3)), np.zeros((0, 3)), np.zeros((0, 3))
    return np.concatenate(V), np.concatenate(N), np.concatenate(C)


def load_font(size: int, bold: bool = False):
    """DejaVu Sans (matplotlib ships it) at ``size`` px, or Pillow's default font."""
    from PIL import ImageFont

    try:
        import matplotlib

        name = "DejaVuSans-Bold.ttf" if bold else "DejaVuSans.ttf"
        return ImageFont.truetype(f"{matplotlib.get_data_path()}/fonts/ttf/{name}", size)
    except Exception:  # noqa: BLE001 - any font will do
        return ImageFont.load_default()


class Glyphs:
    """Text drawn from cached glyph masks (a TrueType ``draw.text`` costs ~1 ms a line)."""

    def __init__(self, font):
        self.font = font
        self.size = font.size
        self._cache: dict = {}

    def length(self, text: str) -> float:
        return sum(self._glyph(ch)[3] for ch in text)

    def _glyph(self, ch: str):
        g = self._cache.get(ch)
        if g is None:
            from PIL import Image, ImageDraw

            l, t, r, b = self.font.getbbox(ch)
            mask = None
            if r > l and b > t:
                mask = Image.new("L", (r - l, b - t), 0)
                ImageDraw.Draw(mask).text((-l, -t), ch, fill=255, font=self.font)
            g = self._cache[ch] = (mask, l, t, self.font.getlength(ch))
        return g

    def draw(self, img, xy, text: str, fill) -> None:
        x, y = xy
        for ch in text:
            mask, l, t, adv = self._glyph(ch)
            if mask is not None:
                img.paste(fill, (int(round(x + l)), int(round(y + t))), mask)
            x += adv


class _View:
    """A perspective camera: world -> pixel coordinates (at the drawing scale)."""

    NEAR = 0.1

    def __init__(self, eye: np.ndarray, target: np.ndarray, fov_deg: float, width: int, height: int):
        self.eye = eye
        f = _unit(target - eye)
        r = _cross(f, np.array([0.0, 0.0, 1.0]))
        r = _unit(r) if np.linalg.norm(r) > 1e-9 else np.array([1.0, 0.0, 0.0])
        u = _cross(r, f)
        self.M = np.stack([r, u, f])  # rows: camera x (right), y (up), z (forward)
        self.focal = 0.5 * height / math.tan(math.radians(fov_deg) / 2)
        self.cx, self.cy = 0.5 * width, 0.5 * height

    def cam(self, P: np.ndarray) -> np.ndarray:
        return (P - self.eye) @ self.M.T

    def pix(self, C: np.ndarray) -> np.ndarray:
        z = np.maximum(C[..., 2], 1e-6)
        return np.stack([self.cx + self.focal * C[..., 0] / z, self.cy - self.focal * C[..., 1] / z], axis=-1)

    def project(self, P: np.ndarray) -> np.ndarray:
        return self.pix(self.cam(P))

    def clip(self, Cpoly: np.ndarray) -> np.ndarray:
        """One polygon (n, 3) in camera coordinates clipped to z >= NEAR (Sutherland-Hodgman)."""
        out = []
        n = len(Cpoly)
        for i in range(n):
            a, b = Cpoly[i], Cpoly[(i + 1) % n]
            ia, ib = a[2] >= self.NEAR, b[2] >= self.NEAR
            if ia:
                out.append(a)
            if ia != ib:
                s = (self.NEAR - a[2]) / (b[2] - a[2])
                out.append(a + s * (b - a))
        return np.array(out) if out else np.zeros((0, 3))
