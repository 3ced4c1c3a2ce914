"""Flat storage of the parameter and work arrays, and the compiled entry points of a control step.

Each set of arrays lives in one contiguous float64 buffer; :class:`~crane_env.physics.model.Params`
and :class:`~crane_env.physics.dynamics.Work` are numpy views into it. The Python-facing calls
pass those NamedTuples. (Rebuilding the views inside compiled code from the flat buffer, which
would save numba's unboxing of each array at a call, about 0.2 us an array, was measured: the
physics step itself then ran 38 % slower, so the views are unboxed instead and a control step is
one call, :func:`crane_env.physics.control.control_step`.)
"""

from __future__ import annotations

import math

import numpy as np

from crane_env.physics.dynamics import Work
from crane_env.physics.hydraulics import NH
from crane_env.physics.model import Params
from crane_env.physics.state import NB, NC, NCOUNT, NHG, NHULL, NV, NVE, NX, layout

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
    ("hull_pos", (NHULL, 3)),
    ("hull_box", (NHG, 6)),
    ("scheme", (1,)),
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
    ("dv", (NVE,)),
    ("vel", (NVE,)),
    ("hc", (8, 6)),
    ("mask", (NC,)),
    ("gap", (NC, 2)),
    ("xp", (NX,)),
    ("counts", (NCOUNT,)),
    ("energy", (4,)),
    ("xs", (NX,)),
    ("dqh", (NVE,)),
)
assert tuple(n for n, _ in PARAM_SHAPES) == Params._fields
assert tuple(n for n, _ in WORK_SHAPES) == Work._fields


def _slices(shapes):
    """The slice of each array in its flat buffer (``state.layout`` of the arrays' sizes)."""
    _, slices, size = layout(tuple((name, math.prod(shp)) for name, shp in shapes))
    return tuple(slices[name] for name, _ in shapes), size


_P_SLICES, P_SIZE = _slices(PARAM_SHAPES)
_W_SLICES, W_SIZE = _slices(WORK_SHAPES)


def flat_params(p: Params) -> tuple[np.ndarray, Params]:
    """One read-only buffer holding ``p`` and a Params of (numpy) views into it."""
    buf = np.empty(P_SIZE)
    for (name, shp), sl in zip(PARAM_SHAPES, _P_SLICES, strict=True):
        arr = np.asarray(getattr(p, name), dtype=np.float64)
        if arr.shape != shp:
            raise ValueError(f"Params.{name} has shape {arr.shape}, expected {shp}")
        buf[sl] = arr.reshape(-1)
    buf.setflags(write=False)
    views = Params(*(buf[sl].reshape(shp) for (_, shp), sl in zip(PARAM_SHAPES, _P_SLICES, strict=True)))
    return buf, views


def flat_work() -> tuple[np.ndarray, Work]:
    """A zeroed work buffer and a Work of (numpy) views into it (mask starts at -1)."""
    buf = np.zeros(W_SIZE)
    w = Work(*(buf[sl].reshape(shp) for (_, shp), sl in zip(WORK_SHAPES, _W_SLICES, strict=True)))
    w.mask[:] = -1.0
    return buf, w
