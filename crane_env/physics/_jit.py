"""One set of numba options for every compiled kernel (see house style).

``fastmath`` stays off: the NaN/Inf checks of the step rely on IEEE semantics. No jitclass and no
function arguments, so ``cache=True`` works and vector-env workers load from the on-disk cache.
"""

from numba import njit as _njit

NJIT_OPTIONS = dict(cache=True, fastmath=False, error_model="numpy", nogil=True)


def njit(fn):
    """``numba.njit`` with the project's options."""
    return _njit(**NJIT_OPTIONS)(fn)
