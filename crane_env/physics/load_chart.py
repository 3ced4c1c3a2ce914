"""Load chart: the compliant static tipping payload of a crane tabulated over its poses.

A real load-moment limiter reads a load chart (the rated payload per pose and support mode)
rather than the dynamic stability margin. :class:`LoadChart` is that chart for a
:class:`~crane_env.physics.CraneModel`: ``Simulator.static_payload_limit(swing, elevation,
telescope, compliant=True)`` (kg, the largest payload with which the crane stands on its
Kelvin-Voigt supports, level ground) at the nodes of a regular grid over

- swing q7 (rad): periodic, ``swing_points`` nodes -pi + i 2 pi / n (an even n puts nodes on 0
  and pi, the carrier's axis, so the chart is exactly mirror-symmetric where the model is);
- elevation (rad above horizontal) and telescope q9 (m): the model's whole ranges, end points
  included; a pose outside is clamped to the edge;

per support mode ("outriggers", "wheels": the ``mode`` of ``static_payload_limit``). The rope
does not enter: the hook and payload hang on the plumb line through the boom tip, so the static
limit does not depend on the rope's length (nor on the load resting on the ground, which the
static balance of ``static_payload_limit`` does not see); it is evaluated with a 5 m rope.

A pose whose crane stands with ``LIMIT_CAP`` times the rated payload (``inf`` from
``static_payload_limit``, the hook over the support polygon) is stored as that cap, ``cap``
(60 t on the reference crane), so the chart is finite; 0 where the unloaded crane does not stand
(long boom on wheels over the side).

Lookup: :func:`chart_limit`, a compiled multilinear interpolation (periodic in swing, clamped
at the edges) that also returns the derivative in swing; :meth:`LoadChart.limit` and
:meth:`LoadChart.limits` call it for one pose or arrays. Linear interpolation cuts the peaks of
the limit over swing (where the tipping edge changes, near the polygon's corner directions: the
chart under-reads there, on the safe side; the refined swing nodes sit there) and over-reads a
little where the limit is convex between nodes.

Grid of the shipped chart (:data:`DEFAULT_GRID`): swing cells of 10 deg halved down to
0.625 deg where a 10 deg cell misses the peaks by more than 2 % (88 nodes on outriggers, 154 on
wheels, whose limit falls steeply toward the sides), elevation 2 deg (40 nodes over 0-78 deg),
telescope 0.5 m (20 nodes over 9.5-19 m): 193 600 limits, built in 175 s on a shared 2-core
machine (``python -m crane_env.physics.load_chart --write``). Its error against direct calls
at 1000 random off-grid poses per mode (``python -m crane_env.physics.load_chart --check
1000``; :func:`interpolation_error`), relative where the direct limit is 300 kg or more (and
under cap / 3): outriggers median 0.64 %, 95 % within 1.7 %, 99 % within 2.5 %, at most 3.4 %;
wheels median 0.48 %, 1.8 %, 3.5 %, at most 4.5 %; the largest errors are over-reads (chart
above the limit, where the limit is convex between nodes). Under 300 kg the error is at most
15 kg (outriggers) and 50 kg (wheels). A set share of 0.9 leaves room for it.

Cache: the reference crane's chart ships as package data (``data/load_chart_reference.npz``)
with its key, a hash of the chart version, the grid and the packed parameters the statics read
(:func:`model_key`); :meth:`LoadChart.for_model` loads it when the key matches and builds a
chart otherwise (a changed model gets a new chart, never a stale one), memoized per key and,
with ``cache_dir`` (or ``CRANE_ENV_CHART_DIR``), saved there. Rebuild the shipped file with
``python -m crane_env.physics.load_chart --write``.
"""

from __future__ import annotations

import argparse
import hashlib
import math
import os
import time
import types
from pathlib import Path
from typing import NamedTuple

import numpy as np

from crane_env.physics._jit import njit
from crane_env.physics.base_statics import LIMIT_CAP
from crane_env.physics.model import N_SUPPORTS, CraneModel, pack, reference

#: bump when the chart's meaning or the statics behind it change (part of every key)
CHART_VERSION = 1
#: support modes, the first axis of a chart's table (``static_payload_limit``'s ``mode``)
MODES = ("outriggers", "wheels")
#: rope at which the chart is evaluated, m (the static limit does not depend on it)
CHART_ROPE = 5.0
#: the shipped chart of the reference crane
DATA_DIR = Path(__file__).resolve().parent / "data"
REFERENCE_FILE = DATA_DIR / "load_chart_reference.npz"

_MEMO: dict[str, LoadChart] = {}


# --------------------------------------------------------------------------- compiled lookup
@njit
def chart_limit(table, swing_nodes, e_lo, e_hi, t_lo, t_hi, swing, elevation, telescope):
    """(limit kg, d limit / d swing kg/rad) of ``table`` (n_swing, n_elev, n_tel) at a pose:
    multilinear; periodic in swing over the sorted nodes ``swing_nodes`` (n_swing,) in [-pi, pi)
    (the last cell wraps to the first node + 2 pi); elevation and telescope on the uniform node
    ranges [e_lo, e_hi] rad and [t_lo, t_hi] m (end points included), clamped there. The
    derivative is that of the interpolant (constant in swing within a cell)."""
    ns = table.shape[0]
    ne = table.shape[1]
    nt = table.shape[2]
    if not (math.isfinite(swing) and math.isfinite(elevation) and math.isfinite(telescope)):
        return math.nan, math.nan
    two_pi = 2.0 * math.pi
    s = swing - two_pi * math.floor((swing + math.pi) / two_pi)  # in [-pi, pi)
    if s < swing_nodes[0]:
        s += two_pi
    # the cell [nodes[i0], nodes[i0 + 1]) holding s (bisection; the last one wraps)
    lo = 0
    hi = ns
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if swing_nodes[mid] <= s:
            lo = mid
        else:
            hi = mid
    i0 = lo
    i1 = i0 + 1
    s1 = swing_nodes[0] + two_pi
    if i1 < ns:
        s1 = swing_nodes[i1]
    else:
        i1 = 0
    hs = s1 - swing_nodes[i0]
    fs = min(max((s - swing_nodes[i0]) / hs, 0.0), 1.0)
    v = (elevation - e_lo) / (e_hi - e_lo) * (ne - 1)
    v = min(max(v, 0.0), ne - 1.0)
    j0 = min(int(v), ne - 2)
    fe = v - j0
    w = (telescope - t_lo) / (t_hi - t_lo) * (nt - 1)
    w = min(max(w, 0.0), nt - 1.0)
    k0 = min(int(w), nt - 2)
    ft = w - k0
    # bilinear in (elevation, telescope) on the two swing nodes
    a = table[i0]
    b = table[i1]
    c00 = (1.0 - ft) * a[j0, k0] + ft * a[j0, k0 + 1]
    c01 = (1.0 - ft) * a[j0 + 1, k0] + ft * a[j0 + 1, k0 + 1]
    c10 = (1.0 - ft) * b[j0, k0] + ft * b[j0, k0 + 1]
    c11 = (1.0 - ft) * b[j0 + 1, k0] + ft * b[j0 + 1, k0 + 1]
    va = (1.0 - fe) * c00 + fe * c01
    vb = (1.0 - fe) * c10 + fe * c11
    return (1.0 - fs) * va + fs * vb, (vb - va) / hs


@njit
def chart_limits(table, swing_nodes, e_lo, e_hi, t_lo, t_hi, swing, elevation, telescope, out, dswing):
    """:func:`chart_limit` over arrays of poses (n,) into ``out`` and ``dswing`` (n,)."""
    for i in range(swing.shape[0]):
        out[i], dswing[i] = chart_limit(
            table, swing_nodes, e_lo, e_hi, t_lo, t_hi, swing[i], elevation[i], telescope[i]
        )


# --------------------------------------------------------------------------- grids and keys
class ChartGrid(NamedTuple):
    """The nodes of a chart. Swing: the uniform ``swing_step_deg`` nodes (an even count from
    -pi, so 0 and pi, the carrier's axis, are nodes), each cell halved up to ``swing_levels``
    times (down to ``swing_step_deg / 2**swing_levels``) while linear interpolation misses the
    limit by more than ``swing_tol`` (relative, at least ``ERROR_FLOOR`` = 1000 kg counted) on fine scans over swing
    at ``probes`` x ``probes`` (elevation, telescope) pairs inside the ranges; closed under
    mirroring (s -> -s), so a mirror-symmetric crane gets an exactly symmetric chart. The
    refinement puts nodes at the peaks of the limit over swing, where the tipping edge changes.
    Elevation and telescope: ``elevation_points`` and ``telescope_points`` uniform nodes over
    the model's ranges, end points included."""

    swing_step_deg: float = 10.0
    swing_levels: int = 4
    swing_tol: float = 0.02
    probes: int = 3
    elevation_points: int = 40
    telescope_points: int = 20

    def checked(self) -> ChartGrid:
        n = 360.0 / self.swing_step_deg
        if not (abs(n - round(n)) < 1e-9 and round(n) % 2 == 0 and round(n) >= 4):
            raise ValueError(f"swing_step_deg must divide 360 deg into an even count >= 4, got {self.swing_step_deg!r}")
        if not (0 <= int(self.swing_levels) <= 8 and self.swing_tol > 0 and int(self.probes) >= 1):
            raise ValueError(f"swing_levels must be in [0, 8], swing_tol > 0 and probes >= 1, got {self!r}")
        if int(self.elevation_points) < 2 or int(self.telescope_points) < 2:
            raise ValueError(f"elevation_points and telescope_points must be >= 2, got {self!r}")
        return self


#: the grid of the shipped chart: 10 deg swing cells refined to 0.625 deg at the peaks, the
#: reference crane's 0-78 deg elevation in 2 deg, its 9.5-19 m telescope in 0.5 m
DEFAULT_GRID = ChartGrid()
#: a coarse grid for tests and quick looks (seconds to build)
COARSE_GRID = ChartGrid(swing_step_deg=30.0, swing_levels=1, swing_tol=0.05, probes=1, elevation_points=6,
                        telescope_points=4)  # fmt: skip
#: limits under this count as this in the refinement's relative error, kg
ERROR_FLOOR = 1000.0


def _ranges(model: CraneModel) -> tuple[tuple[float, float], tuple[float, float]]:
    geo = model.geometry
    lo, hi = (math.radians(a) for a in geo.elevation_range_deg)
    return (lo, hi), (float(geo.telescope_range[0]), float(geo.telescope_range[1]))


def model_key(model: CraneModel, grid: ChartGrid = DEFAULT_GRID) -> str:
    """Hex SHA-256 of what a chart depends on: :data:`CHART_VERSION`, the grid, the model's
    ranges and rated payload (the cap) and the packed parameters the statics read (joint rows,
    body masses and centres of mass, support positions, stiffnesses and friction, the ground
    under the supports but its failure time, gravity with the site slope)."""
    g = ChartGrid(*grid).checked()
    p = pack(model)
    (e_lo, e_hi), (t_lo, t_hi) = _ranges(model)
    ground = np.delete(np.asarray(p.ground), 2, axis=1)  # column 2: the failure time
    h = hashlib.sha256()
    head = np.array([CHART_VERSION, *g, e_lo, e_hi, t_lo, t_hi, model.geometry.max_payload, CHART_ROPE], dtype=float)
    parts = (
        head,
        p.dh,
        p.jtype,
        p.body_mass,
        p.body_com,
        p.sup_pos,
        p.sup_kc[:N_SUPPORTS],
        p.lugre[:N_SUPPORTS],
        ground,
        p.gravity,
        np.array([float(model.friction)]),
    )
    for a in parts:
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()


def _swing_axis(sim, mode: str, grid: ChartGrid, e_rng, t_rng, cap: float) -> np.ndarray:
    """The refined swing nodes (rad, sorted, in [-pi, pi)) of one mode (see :class:`ChartGrid`)."""
    per = 1 << int(grid.swing_levels)
    n_base = round(360.0 / grid.swing_step_deg)
    n_fine = n_base * per
    fine = -math.pi + 2.0 * math.pi * np.arange(n_fine) / n_fine
    if per == 1:
        return fine
    q = (np.arange(grid.probes) + 0.5) / grid.probes
    scans = np.array(
        [
            [min(sim.static_payload_limit(s, e, t, CHART_ROPE, mode=mode), cap) for s in fine]
            for e in e_rng[0] + q * (e_rng[1] - e_rng[0])
            for t in t_rng[0] + q * (t_rng[1] - t_rng[0])
        ]
    )
    scans = np.concatenate([scans, scans[:, :1]], axis=1)  # index n_fine: the first node again
    counted = scans < cap / 3.0
    scale = np.maximum(scans, ERROR_FLOOR)
    nodes = set(range(0, n_fine, per))
    changed = True
    while changed:
        changed = False
        order = sorted(nodes)
        for a, b in zip(order, [*order[1:], order[0] + n_fine]):
            if b - a < 2:
                continue
            i = np.arange(a + 1, b)
            f = (i - a) / (b - a)
            lin = (1.0 - f) * scans[:, a : a + 1] + f * scans[:, b : b + 1]
            err = np.abs(lin - scans[:, i]) / scale[:, i]
            if np.any(err[counted[:, i]] > grid.swing_tol):
                mid = (a + b) // 2
                for k in (mid % n_fine, (n_fine - mid) % n_fine):  # and its mirror image
                    if k not in nodes:
                        nodes.add(k)
                        changed = True
    return fine[sorted(nodes)]


# --------------------------------------------------------------------------- the chart
class LoadChart:
    """The compliant static tipping payload (kg) of one crane per support mode over a
    (swing, elevation, telescope) grid (see the module docstring). Build with :meth:`build`,
    get the cached one with :meth:`for_model`; look up with :meth:`limit` / :meth:`limits`.

    ``swing[mode]`` (n_mode,) the sorted swing nodes (rad, in [-pi, pi)), ``table[mode]``
    (n_mode, n_elevation, n_telescope) the limits there (kg, at most ``cap``).

    Immutable (:meth:`for_model` hands every caller the same one): its attributes cannot be set
    again, its mappings are read-only views and its arrays read-only."""

    def __setattr__(self, name, value):
        if getattr(self, "_frozen", False):
            raise AttributeError(f"LoadChart is immutable: cannot set {name!r} (build another chart)")
        object.__setattr__(self, name, value)

    def __delattr__(self, name):
        raise AttributeError(f"LoadChart is immutable: cannot delete {name!r}")

    def __reduce__(self):  # copies and pickles are built again by the constructor (read-only views)
        args = (dict(self.swing), dict(self.table), self.elevation_range, self.telescope_range, self.cap, self.key)
        return (type(self), args)

    def __init__(self, swing: dict, table: dict, elevation_range, telescope_range, cap: float, key: str = ""):
        swings, tables = {}, {}
        for mode in MODES:
            s = np.array(swing[mode], dtype=np.float64)
            t = np.array(table[mode], dtype=np.float64)
            if s.ndim != 1 or s.size < 2 or np.any(np.diff(s) <= 0) or s[0] < -math.pi or s[-1] >= math.pi:
                raise ValueError(f"swing[{mode!r}] must be >= 2 increasing nodes in [-pi, pi)")
            if t.ndim != 3 or t.shape[0] != s.size or t.shape[1] < 2 or t.shape[2] < 2:
                raise ValueError(f"table[{mode!r}] must be (n_swing={s.size}, >= 2, >= 2), got {t.shape}")
            if not np.all(np.isfinite(t)) or np.any(t < 0.0):
                raise ValueError("table must hold finite limits >= 0 kg")
            s.setflags(write=False)
            t.setflags(write=False)
            swings[mode], tables[mode] = s, t
        if tables[MODES[0]].shape[1:] != tables[MODES[1]].shape[1:]:
            raise ValueError("every mode's table must have the same elevation and telescope nodes")
        self.swing, self.table = types.MappingProxyType(swings), types.MappingProxyType(tables)
        ranges = []
        for name, rng in (("elevation_range", elevation_range), ("telescope_range", telescope_range)):
            lo, hi = float(rng[0]), float(rng[1])
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f"LoadChart.{name} must be finite (low, high) with low < high, got {rng!r}")
            ranges.append((lo, hi))
        self.elevation_range, self.telescope_range = ranges
        self.cap = float(cap)
        if not (math.isfinite(self.cap) and self.cap >= 0.0):
            raise ValueError(f"LoadChart.cap must be a finite mass >= 0 kg, got {cap!r}")
        self.key = str(key)
        self._frozen = True

    # ---- grid
    @property
    def shape(self) -> dict:
        """Node counts (swing, elevation, telescope) per mode."""
        return {m: tuple(int(n) for n in t.shape) for m, t in self.table.items()}

    @property
    def spacing(self) -> tuple[float, float, float, float]:
        """Node spacing: smallest and largest swing cell (rad), elevation (rad), telescope (m)."""
        cells = np.concatenate([np.diff(np.append(s, s[0] + 2.0 * math.pi)) for s in self.swing.values()])
        _, ne, nt = self.table[MODES[0]].shape
        (e0, e1), (t0, t1) = self.elevation_range, self.telescope_range
        return float(cells.min()), float(cells.max()), (e1 - e0) / (ne - 1), (t1 - t0) / (nt - 1)

    def nodes(self, mode: str = "outriggers") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The node coordinates of a mode: swing (rad), elevation (rad), telescope (m)."""
        _, ne, nt = self.table[self._mode(mode)].shape
        return self.swing[mode], np.linspace(*self.elevation_range, ne), np.linspace(*self.telescope_range, nt)

    @staticmethod
    def _mode(mode: str) -> str:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        return mode

    # ---- lookup
    def limit(self, swing: float, elevation: float, telescope: float, mode: str = "outriggers") -> float:
        """Static tipping payload (kg) of a pose, interpolated (at most ``cap``)."""
        return self.limit_and_slope(swing, elevation, telescope, mode)[0]

    def limit_and_slope(self, swing, elevation, telescope, mode: str = "outriggers") -> tuple[float, float]:
        """(limit kg, d limit / d swing kg/rad) of a pose."""
        m = self._mode(mode)
        pose = (float(swing), float(elevation), float(telescope))
        if not all(math.isfinite(v) for v in pose):
            raise ValueError(f"the pose must be finite (swing, elevation rad, telescope m), got {pose!r}")
        (e0, e1), (t0, t1) = self.elevation_range, self.telescope_range
        v, d = chart_limit(self.table[m], self.swing[m], e0, e1, t0, t1, *pose)
        return float(v), float(d)

    def limits(self, swing, elevation, telescope, mode: str = "outriggers") -> tuple[np.ndarray, np.ndarray]:
        """(limits kg, d limit / d swing kg/rad) for arrays of poses (broadcast together)."""
        m = self._mode(mode)
        s, e, t = (np.ascontiguousarray(a, dtype=np.float64) for a in np.broadcast_arrays(swing, elevation, telescope))
        shape = s.shape
        s, e, t = (np.ascontiguousarray(a.reshape(-1)) for a in (s, e, t))
        if not (np.isfinite(s).all() and np.isfinite(e).all() and np.isfinite(t).all()):
            raise ValueError("the poses must be finite (swing, elevation rad, telescope m)")
        out, ds = np.empty(s.size), np.empty(s.size)
        (e0, e1), (t0, t1) = self.elevation_range, self.telescope_range
        chart_limits(self.table[m], self.swing[m], e0, e1, t0, t1, s, e, t, out, ds)
        return out.reshape(shape), ds.reshape(shape)

    __call__ = limit

    # ---- build, save, load
    @classmethod
    def build(cls, model: CraneModel | None = None, grid: ChartGrid = DEFAULT_GRID, progress=None) -> LoadChart:
        """The chart of ``model`` (the reference crane by default) on ``grid``:
        ``Simulator.static_payload_limit(..., compliant=True)`` at every node and mode, after
        the swing refinement's scans (:class:`ChartGrid`). ``progress(done, total)`` is called
        after each (mode, swing node) slice."""
        from crane_env.physics.simulator import Simulator

        model = reference() if model is None else model
        if not isinstance(model, CraneModel):
            raise ValueError(f"model must be a CraneModel, got {type(model).__name__}")
        grid = ChartGrid(*grid).checked()
        e_rng, t_rng = _ranges(model)
        sim = Simulator(model)
        cap = LIMIT_CAP * model.geometry.max_payload
        el = np.linspace(*e_rng, int(grid.elevation_points))
        te = np.linspace(*t_rng, int(grid.telescope_points))
        swing = {m: _swing_axis(sim, m, grid, e_rng, t_rng, cap) for m in MODES}
        total, done = sum(s.size for s in swing.values()), 0
        table = {}
        for mode in MODES:
            t = np.empty((swing[mode].size, el.size, te.size))
            for i, s in enumerate(swing[mode]):
                for j, e in enumerate(el):
                    for k, x in enumerate(te):
                        t[i, j, k] = min(sim.static_payload_limit(s, e, x, CHART_ROPE, mode=mode, compliant=True), cap)
                done += 1
                if progress is not None:
                    progress(done, total)
            table[mode] = t
        return cls(swing, table, e_rng, t_rng, cap, model_key(model, grid))

    def save(self, path) -> None:
        """Write the chart to an .npz file (per mode swing nodes and table; ranges, cap, key)."""
        arrays = {f"swing_{m}": self.swing[m] for m in MODES} | {f"table_{m}": self.table[m] for m in MODES}
        np.savez_compressed(
            path,
            **arrays,
            elevation_range=np.array(self.elevation_range),
            telescope_range=np.array(self.telescope_range),
            cap=np.array(self.cap),
            key=np.array(self.key),
            version=np.array(CHART_VERSION),
        )

    @classmethod
    def load(cls, path) -> LoadChart:
        """A chart from :meth:`save`'s file."""
        with np.load(path, allow_pickle=False) as f:
            return cls(
                {m: f[f"swing_{m}"] for m in MODES},
                {m: f[f"table_{m}"] for m in MODES},
                f["elevation_range"],
                f["telescope_range"],
                float(f["cap"]),
                str(f["key"]),
            )

    @classmethod
    def for_model(cls, model: CraneModel | None = None, grid: ChartGrid = DEFAULT_GRID, cache_dir=None) -> LoadChart:
        """The chart of ``model`` (the reference crane by default) on ``grid``: memoized per
        :func:`model_key`; else the shipped reference chart when its key matches; else a file
        ``load_chart_<key>.npz`` in ``cache_dir`` (default ``$CRANE_ENV_CHART_DIR``, none if
        unset) whose key matches; else built (:meth:`build`; the default grid takes minutes,
        see the module docstring) and saved to ``cache_dir`` if set."""
        model = reference() if model is None else model
        key = model_key(model, grid)
        if key in _MEMO:
            return _MEMO[key]
        cache_dir = cache_dir if cache_dir is not None else os.environ.get("CRANE_ENV_CHART_DIR")
        candidates = [REFERENCE_FILE]
        if cache_dir:
            candidates.append(Path(cache_dir) / f"load_chart_{key[:20]}.npz")
        chart = None
        for path in candidates:
            if path.is_file():
                c = cls.load(path)
                if c.key == key:
                    chart = c
                    break
        if chart is None:
            chart = cls.build(model, grid)
            if cache_dir:
                Path(cache_dir).mkdir(parents=True, exist_ok=True)
                chart.save(Path(cache_dir) / f"load_chart_{key[:20]}.npz")
        _MEMO[key] = chart
        return chart


# --------------------------------------------------------------------------- accuracy
def interpolation_error(chart: LoadChart, model: CraneModel | None = None, n: int = 500, seed: int = 0, floor=300.0):
    """The chart against direct ``static_payload_limit`` calls at ``n`` random poses per mode
    (uniform over swing and the chart's ranges; off the grid with probability 1). Returns a dict
    per mode: ``rel`` the signed relative errors (chart - direct) / direct where floor <= direct
    < cap / 3 (kg), their ``max_abs``, ``p99``, ``p95``, ``median`` (of |rel|) and ``max_over``
    (the largest over-read, chart above direct); ``abs_low`` the largest |error| (kg) where
    direct < floor; ``poses`` (n, 3)."""
    from crane_env.physics.simulator import Simulator

    model = reference() if model is None else model
    sim = Simulator(model)
    rng = np.random.default_rng(seed)
    (e0, e1), (t0, t1) = chart.elevation_range, chart.telescope_range
    poses = np.column_stack([rng.uniform(-math.pi, math.pi, n), rng.uniform(e0, e1, n), rng.uniform(t0, t1, n)])
    res = {}
    for mode in MODES:
        direct = np.array([sim.static_payload_limit(*p, CHART_ROPE, mode=mode) for p in poses])
        direct = np.minimum(direct, chart.cap)
        got, _ = chart.limits(poses[:, 0], poses[:, 1], poses[:, 2], mode)
        sel = (direct >= floor) & (direct < chart.cap / 3.0)
        rel = (got[sel] - direct[sel]) / direct[sel]
        a = np.abs(rel)
        res[mode] = {
            "rel": rel,
            "n": int(sel.sum()),
            "max_abs": float(a.max()) if a.size else 0.0,
            "p99": float(np.percentile(a, 99)) if a.size else 0.0,
            "p95": float(np.percentile(a, 95)) if a.size else 0.0,
            "median": float(np.median(a)) if a.size else 0.0,
            "max_over": float(rel.max()) if a.size else 0.0,
            "abs_low": float(np.abs(got - direct)[direct < floor].max()) if np.any(direct < floor) else 0.0,
            "poses": poses,
        }
    return res


def main(argv=None) -> None:
    """``python -m crane_env.physics.load_chart [--write] [--check N]``: build the reference
    crane's chart on the default grid (timed), write it as the shipped package data, and
    measure its interpolation error at N random off-grid poses per mode."""
    ap = argparse.ArgumentParser(description=main.__doc__)
    ap.add_argument("--write", action="store_true", help=f"build the chart and write it to {REFERENCE_FILE}")
    ap.add_argument("--check", type=int, default=0, metavar="N", help="measure the error at N random poses per mode")
    ap.add_argument("--seed", type=int, default=12345)
    a = ap.parse_args(argv)
    if not 0 <= a.check <= 1_000_000:
        ap.error(f"--check must be in [0, 1000000], got {a.check}")
    if a.seed < 0:
        ap.error(f"--seed must be >= 0, got {a.seed}")
    model = reference()
    if a.write:
        t = time.perf_counter()
        chart = LoadChart.build(model)
        print(f"built the reference chart in {time.perf_counter() - t:.1f} s")
        DATA_DIR.mkdir(parents=True, exist_ok=True)
        chart.save(REFERENCE_FILE)
        print(f"wrote {REFERENCE_FILE}")
    else:
        t = time.perf_counter()
        chart = LoadChart.for_model(model)
        print(f"reference chart (loaded or built) in {time.perf_counter() - t:.1f} s")
    s0, s1, e, t = chart.spacing
    print(
        f"nodes {chart.shape}: swing cells {math.degrees(s0):.3g}-{math.degrees(s1):.3g} deg, "
        f"elevation {math.degrees(e):.3g} deg, telescope {t:.3g} m"
    )
    if a.check:
        for mode, r in interpolation_error(chart, model, a.check, a.seed).items():
            print(
                f"{mode}: n={r['n']} |rel| median {r['median']:.4f} p95 {r['p95']:.4f} p99 {r['p99']:.4f} "
                f"max {r['max_abs']:.4f}; largest over-read {r['max_over']:+.4f}; "
                f"|err| under 300 kg {r['abs_low']:.0f} kg"
            )


__all__ = [
    "CHART_VERSION",
    "COARSE_GRID",
    "DEFAULT_GRID",
    "ChartGrid",
    "MODES",
    "LoadChart",
    "chart_limit",
    "interpolation_error",
    "model_key",
]

if __name__ == "__main__":
    main()
