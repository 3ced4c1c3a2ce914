import math

import numpy as np
import pytest

from crane_env.physics import Simulator


@pytest.fixture
def rng():
    return np.random.default_rng(0)


@pytest.fixture(scope="module")
def sim():
    """One reference simulator per module (reset it in each test)."""
    return Simulator()


DEG = math.pi / 180.0
