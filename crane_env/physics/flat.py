"""Flat storage of the parameter and work arrays, for cheap calls into compiled code.

numba unboxes every array of a NamedTuple argument at each call from Python (about 0.2 us an
array): with the 13 parameter and 24 work arrays a call costs 6-10 us before doing anything,
more than the physics of a step. The Simulator therefore keeps each set in one contiguous
float64 buffer; :class:`~crane_env.physics.model.Params` and
:class:`~crane_env.physics.dynamics.Work` are views into it (Python code reads them as usual),
and the ``*_flat`` entry points rebuild the NamedTuples of views inside compiled code (no
allocation), so a call from Python unboxes two arrays.
"""

from __future__ import annotations

import numpy as np

from crane_env.physics._jit import njit
from crane_env.physics.dynamics import Work
from crane_env.physics.hydraulics import NH
from crane_env.physics.integrator import advance, evaluate
from crane_env.physics.layout import NB, NC, NV, NVE
from crane_env.physics.model import Params
from crane_env.physics.outputs import center_of_mass, observation_raw

PARAM_SHAPES = (
    ("dh", (7, 5)),
    ("jtype", (7,)),
    ("body_mass", (NB,)),
    ("body_com", (NB, 3)),
    ("body_inertia", (NB, 3, 3)),
    ("sup_pos", (8, 3)),
    ("sup_kc", (NC, 2)),
    ("lugre", (NC, 2, 6)),
    ("ground", (8, 8)),
    ("gravity", (3,)),
    ("servo", (4, 2)),
    ("hyd", (NH,)),
    ("limits", (3, 5)),
)
WORK_SHAPES = (
    ("R", (NB, 3, 3)),
    ("p", (NB, 3)),
    ("Sm", (NV, 6)),
    ("Ib", (NB, 6, 6)),
    ("Ic", (NB, 6, 6)),
    ("M", (NVE, NVE)),
    ("A", (NVE, NVE)),
    ("b", (NVE,)),
    ("rhs", (NVE,)),
    ("Vb", (NB, 6)),
    ("Ab", (NB, 6)),
    ("Fb", (NB, 6)),
    ("Jc", (NC, 3, NV)),
    ("Qc", (NVE,)),
    ("D", (NVE, NVE)),
    ("K", (NVE, NVE)),
    ("cpos", (NC, 3)),
    ("cvel", (NC, 3)),
    ("tmp", (NVE,)),
    ("dv", (NVE,)),
    ("vel", (NVE,)),
    ("hc", (8, 4)),
    ("mask", (NC,)),
    ("gap", (NC, 2)),
)
assert tuple(n for n, _ in PARAM_SHAPES) == Params._fields
assert tuple(n for n, _ in WORK_SHAPES) == Work._fields


def _offsets(shapes):
    out, o = [], 0
    for _, shp in shapes:
        n = int(np.prod(shp))
        out.append((o, o + n))
        o += n
    return out, o


_P_OFF, P_SIZE = _offsets(PARAM_SHAPES)
_W_OFF, W_SIZE = _offsets(WORK_SHAPES)


def flat_params(p: Params) -> tuple[np.ndarray, Params]:
    """One read-only buffer holding ``p`` and a Params of (numpy) views into it."""
    buf = np.empty(P_SIZE)
    for (name, shp), (a, b) in zip(PARAM_SHAPES, _P_OFF, strict=True):
        arr = np.asarray(getattr(p, name), dtype=np.float64)
        if arr.shape != shp:
            raise ValueError(f"Params.{name} has shape {arr.shape}, expected {shp}")
        buf[a:b] = arr.reshape(-1)
    buf.setflags(write=False)
    views = Params(*(buf[a:b].reshape(shp) for (_, shp), (a, b) in zip(PARAM_SHAPES, _P_OFF, strict=True)))
    return buf, views


def flat_work() -> tuple[np.ndarray, Work]:
    """A zeroed work buffer and a Work of (numpy) views into it (mask starts at -1)."""
    buf = np.zeros(W_SIZE)
    w = Work(*(buf[a:b].reshape(shp) for (_, shp), (a, b) in zip(WORK_SHAPES, _W_OFF, strict=True)))
    w.mask[:] = -1.0
    return buf, w


# the builders below spell out the offsets (numba needs compile-time slices to keep them cheap)
_PO = [a for a, _ in _P_OFF] + [P_SIZE]
_WO = [a for a, _ in _W_OFF] + [W_SIZE]
(P0, P1, P2, P3, P4, P5, P6, P7, P8, P9, P10, P11, P12, P13) = _PO
(W0, W1, W2, W3, W4, W5, W6, W7, W8, W9, W10, W11, W12, W13, W14, W15, W16, W17, W18, W19, W20, W21, W22, W23, W24) = (
    _WO
)


@njit
def params_view(b):
    """Params of views into the flat parameter buffer ``b``."""
    return Params(
        b[P0:P1].reshape(7, 5),
        b[P1:P2],
        b[P2:P3],
        b[P3:P4].reshape(NB, 3),
        b[P4:P5].reshape(NB, 3, 3),
        b[P5:P6].reshape(8, 3),
        b[P6:P7].reshape(NC, 2),
        b[P7:P8].reshape(NC, 2, 6),
        b[P8:P9].reshape(8, 8),
        b[P9:P10],
        b[P10:P11].reshape(4, 2),
        b[P11:P12],
        b[P12:P13].reshape(3, 5),
    )


@njit
def work_view(b):
    """Work of views into the flat work buffer ``b``."""
    return Work(
        b[W0:W1].reshape(NB, 3, 3),
        b[W1:W2].reshape(NB, 3),
        b[W2:W3].reshape(NV, 6),
        b[W3:W4].reshape(NB, 6, 6),
        b[W4:W5].reshape(NB, 6, 6),
        b[W5:W6].reshape(NVE, NVE),
        b[W6:W7].reshape(NVE, NVE),
        b[W7:W8],
        b[W8:W9],
        b[W9:W10].reshape(NB, 6),
        b[W10:W11].reshape(NB, 6),
        b[W11:W12].reshape(NB, 6),
        b[W12:W13].reshape(NC, 3, NV),
        b[W13:W14],
        b[W14:W15].reshape(NVE, NVE),
        b[W15:W16].reshape(NVE, NVE),
        b[W16:W17].reshape(NC, 3),
        b[W17:W18].reshape(NC, 3),
        b[W18:W19],
        b[W19:W20],
        b[W20:W21],
        b[W21:W22].reshape(8, 4),
        b[W22:W23],
        b[W23:W24].reshape(NC, 2),
    )


@njit
def advance_flat(pb, cfg, x, drive, wb, out, dt, n_steps):
    """:func:`~crane_env.physics.integrator.advance` on flat buffers."""
    return advance(params_view(pb), cfg, x, drive, work_view(wb), out, dt, n_steps)


@njit
def evaluate_flat(pb, cfg, x, drive, wb, out):
    evaluate(params_view(pb), cfg, x, drive, work_view(wb), out)


@njit
def center_of_mass_flat(pb, payload, wb, com):
    return center_of_mass(params_view(pb), payload, work_view(wb), com)


@njit
def step_and_observe_flat(pb, cfg, x, drive, wb, out, dt, n_steps, com, hull, p0, yaw0, prev_sway, period, res):
    """One control step of an environment in one compiled call: ``n_steps`` physics steps,
    then :func:`~crane_env.physics.outputs.observation_raw`. Returns (steps done, status)."""
    prm = params_view(pb)
    w = work_view(wb)
    done, status = advance(prm, cfg, x, drive, w, out, dt, n_steps)
    observation_raw(prm, x, out, w, com, hull, p0, yaw0, prev_sway, period, res)
    return done, status


@njit
def observe_flat(pb, x, out, wb, com, hull, p0, yaw0, prev_sway, period, res):
    observation_raw(params_view(pb), x, out, work_view(wb), com, hull, p0, yaw0, prev_sway, period, res)
