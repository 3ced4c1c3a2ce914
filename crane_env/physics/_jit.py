"""One set of numba options for every compiled kernel (see house style).

``fastmath`` stays off: the NaN/Inf checks of the step rely on IEEE semantics. No jitclass and no
function arguments, so ``cache=True`` works and vector-env workers load from the on-disk cache.

``_nrt=False``: the kernels run without numba's reference-counting runtime. With it, every call
of a kernel that numba does not inline increfs and decrefs each array of its arguments
(atomic operations), and the parameter and work NamedTuples hold 38 arrays: that bookkeeping
was 60 % of a physics step (11.4 us -> 4.7 us per full-model step without it, results
bit-identical; ``benchmarks/bench_sim.py``). The price is that no kernel may allocate
(``np.empty``, ``.copy()``, returning a new array): numba then refuses to compile it, which
enforces the hot path's allocation-free rule. (``_nrt`` is a long-standing but underscored
numba option, numba issue #1204.)

numba keys a cached kernel on its own source file only, so a kernel that inlines a function from
another module would keep a stale copy after that module changes. ``_invalidate_stale_cache``
hashes all physics sources at import and clears this package's numba cache when they changed.
"""

import hashlib
import os
from pathlib import Path

from numba import njit as _njit

NJIT_OPTIONS = dict(cache=True, fastmath=False, error_model="numpy", nogil=True, _nrt=False)


def _invalidate_stale_cache() -> None:
    here = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for src in sorted(here.glob("*.py")):
        digest.update(src.name.encode())
        digest.update(src.read_bytes())
    key = digest.hexdigest()
    cache = Path(os.environ.get("NUMBA_CACHE_DIR", "")) if os.environ.get("NUMBA_CACHE_DIR") else here / "__pycache__"
    stamp = cache / "crane_env_sources.sha256"
    try:
        if stamp.exists() and stamp.read_text() == key:
            return
        if cache.exists():
            for f in cache.rglob("*"):
                if f.suffix in (".nbi", ".nbc"):
                    f.unlink(missing_ok=True)
        cache.mkdir(parents=True, exist_ok=True)
        stamp.write_text(key)
    except OSError:  # read-only install or a race with another process: numba copes
        pass


_invalidate_stale_cache()


def njit(fn):
    """``numba.njit`` with the project's options."""
    return _njit(**NJIT_OPTIONS)(fn)
