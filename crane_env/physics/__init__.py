"""The compiled physics core (SI float64; imports neither gymnasium nor matplotlib).

Model (immutable parameters) in :mod:`.model`, state layout in :mod:`.state`, compiled
algorithms in :mod:`.dynamics`, :mod:`.contacts`, :mod:`.integrator`, :mod:`.measures`, and the
Python-level :class:`Simulator` in :mod:`.simulator`.
"""

from crane_env.physics.model import CraneModel, Gravity, Ground, LuGre, Support, fast_scheme, pack, reference
from crane_env.physics.simulator import Simulator, Stability

__all__ = [
    "CraneModel",
    "Ground",
    "Gravity",
    "LuGre",
    "Support",
    "Simulator",
    "Stability",
    "fast_scheme",
    "pack",
    "reference",
]
