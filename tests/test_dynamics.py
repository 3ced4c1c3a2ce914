"""M(q) and the bias C + G (eq. 1) against an independent Lagrangian reference (tests/oracles/naive.py).

The oracle keeps the paper's three rope angles; the project's rope is a spherical joint (a
quaternion and the rope frame's angular velocity): ``oracles.rope_chart`` maps the oracle's
coordinates (configuration, velocity, M and the bias) to the project's, its physics unchanged."""

import numpy as np
import pytest
from oracles import naive
from oracles import rope_chart as rc

from crane_env.physics import pack, reference
from crane_env.physics import state as L
from crane_env.physics.dynamics import crba, kinematics, make_work, rnea, rope_quaternion, spatial_inertias
from crane_env.physics.model import ROPE_CHART_ROTATION


@pytest.fixture(autouse=True)
def _rope_chart(monkeypatch):
    """Compare in the project's rope chart (the fixed Rx before joint 10)."""
    monkeypatch.setattr(naive, "ROPE_PRE_ROTATION_X", ROPE_CHART_ROTATION)


def _random_paper_state(rng):
    qp = rng.uniform(-1.0, 1.0, 13)
    qp[4] = -np.pi / 2 + rng.uniform(-1.0, 1.0)  # away from the Euler lock
    qp[6] = rng.uniform(-np.pi, np.pi)
    qp[7] = np.pi / 2 + rng.uniform(0.0, 1.3)
    qp[8] = rng.uniform(9.5, 19.0)
    qp[10] = rng.uniform(0.4, np.pi - 0.4)  # rope away from the chart's lock (q11 = 0, pi)
    qp[12] = rng.uniform(1.0, 20.0)
    return qp, rng.normal(size=13) * 0.7


def _paper_to_ours(qp, qdp):
    """The project's (q, v) of paper coordinates: the oracle's map, then the rope's."""
    q, v = naive.paper_to_ours(qp, qdp)
    return rc.to_spherical(q, v, ROPE_CHART_ROTATION)


def _ours(prm, w, q, v, payload):
    kinematics(prm, q, w)
    spatial_inertias(prm, payload, w)
    crba(w)
    b = np.zeros(13)
    rnea(prm, v, np.zeros(13), True, w, b)
    return w.M[:13, :13].copy(), b


def test_mass_matrix_symmetric_positive_definite(rng):
    prm, w = pack(reference()), make_work()
    for _ in range(50):
        qp, qdp = _random_paper_state(rng)
        q, v = _paper_to_ours(qp, qdp)
        M, _ = _ours(prm, w, q, v, rng.uniform(0, 6000))
        # crba writes both halves from one, so M == M.T cannot fail; M's columns from the
        # recursive Newton-Euler (unit accelerations, no velocity, no gravity) are computed
        # another way, and their symmetry is the dynamics' (Newton's third law in the chain);
        # clean: 6e-16 of the largest entry, over these 50 states
        cols, tau = np.empty((13, 13)), np.empty(13)
        for j in range(13):
            rnea(prm, np.zeros(13), np.eye(13)[j], False, w, tau)
            cols[:, j] = tau
        scale = np.abs(M).max()
        np.testing.assert_allclose(cols, cols.T, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(cols, M, rtol=0, atol=1e-12 * scale)
        assert np.linalg.eigvalsh(M).min() > 1.0  # kg or kg m^2


@pytest.mark.parametrize("payload", [0.0, 3500.0])
def test_mass_matrix_and_bias_match_lagrangian_reference(rng, payload):
    prm, w = pack(reference()), make_work()
    for _ in range(4):
        qp, qdp = _random_paper_state(rng)
        q, v, M_ref, b_ref = rc.mass_and_bias(
            *naive.ours_mass_and_bias_from_paper(qp, qdp, payload), pre=ROPE_CHART_ROTATION
        )
        M, b = _ours(prm, w, q, v, payload)
        errM = np.abs(M - M_ref).max() / np.abs(M_ref).max()
        errb = np.abs(b - b_ref).max() / np.abs(b_ref).max()
        assert errM < 1e-10, f"M differs from the Lagrangian reference by {errM:.2e} (relative)"
        assert errb < 1e-7, f"bias differs from the Lagrangian reference by {errb:.2e} (relative)"


def test_rnea_with_acceleration_equals_M_qdd_plus_bias(rng):
    prm, w = pack(reference()), make_work()
    qp, qdp = _random_paper_state(rng)
    q, v = _paper_to_ours(qp, qdp)
    M, b = _ours(prm, w, q, v, 1000.0)
    qdd = rng.normal(size=13)
    tau = np.zeros(13)
    rnea(prm, v, qdd, True, w, tau)
    np.testing.assert_allclose(tau, M @ qdd + b, rtol=1e-10, atol=1e-6)


def test_dh_chain_boom_tip_position():
    """reference-crane.md: q8 = pi/2 + 40 deg, q9 = 14 m puts the tip at (-12.235, 0, 9.849) in frame 6."""
    prm, w = pack(reference()), make_work()
    q = np.zeros(L.NQ)
    q[3] = 1.0
    q[L.Q_ARM] = [0.0, np.pi / 2 + np.radians(40), 14.0]
    q[L.Q_ROPE] = rope_quaternion(0.5, 1.0, 0.0, ROPE_CHART_ROTATION)
    q[L.Q_HOIST] = 5.0
    kinematics(prm, q, w)
    np.testing.assert_allclose(w.p[3], [-12.235, 0.0, 9.849], atol=1e-3)
