"""Motor (and cylinder) leakage, a model option beyond the paper (which neglects leakage): laminar
flows Q = C_i (P_1 - P_2) across an actuator and Q_k = C_e (P_k - P_e) from each chamber to tank
(``Actuator.leakage``, ``Actuator.leakage_external``), off by default; data-sheet values from a
volumetric efficiency (``motor_leakage``, ``Hydraulics.with_motor_leakage``).

Checked here: the default drive has none (its packed table and trajectories are those of the
paper's model: ``benchmarks/equivalence.py compare`` checks that bit for bit against the
recorded trajectories of the commit before the option); the catalogue value; the leakage law
in the compiled kernel and in the reference ODE's right-hand side; in a steady creep of the
winch under a hanging load with the valve in neutral, the motor's displacement flow equals the
leakage out of its loaded chamber, C_i (P_1 - P_2) + C_e (P_1 - P_e); the energy balance with
the leakage's dissipation.
"""

import math
from dataclasses import replace

import numpy as np
import pytest

from crane_env.physics import CraneModel, Simulator, reference
from crane_env.physics import hydraulics as H
from crane_env.physics import state as L
from crane_env.physics.dynamics import make_work
from crane_env.physics.hydraulic_model import Actuator, Hydraulics, motor_leakage, pack_hydraulics
from crane_env.physics.integrator import derivatives

DEG = math.pi / 180
WINCH = 3
POSE = dict(swing=math.pi, elevation=50 * DEG, telescope=10.5, rope=6.0, payload=3000.0)


def _model(hyd: Hydraulics) -> CraneModel:
    return reference().replace(hydraulics=hyd)


def _with_winch(ci: float, ce: float) -> Hydraulics:
    hyd = Hydraulics()
    return replace(hyd, winch=hyd.winch.with_leakage(ci, ce))


def test_default_drive_has_no_leakage():
    hyd = Hydraulics()
    for act in (hyd.swing, hyd.boom, hyd.telescope, hyd.winch):
        assert act.leakage == 0.0 and act.leakage_external == 0.0
    arr = pack_hydraulics(hyd)
    assert np.all(arr[H.H_LEAK : H.H_LEAK + 8] == 0.0)
    # eta_v = 1 is no leakage: the same packed table as the paper's drive
    np.testing.assert_array_equal(pack_hydraulics(hyd.with_motor_leakage(eta_v=1.0)), arr)


def test_catalogue_value_and_validation():
    # D_m speed (1 - eta_v) / dp: full pump flow through the motor, 5 % of it at 25 MPa
    hyd = Hydraulics()
    c = motor_leakage(hyd.winch.A1, hyd.q_max / hyd.winch.A1, hyd.p_relief, 0.95)
    assert c == pytest.approx(hyd.q_max * 0.05 / 25e6, rel=1e-12) and c == pytest.approx(5e-12, rel=1e-12)
    lk = hyd.with_motor_leakage(eta_v=0.95, external_fraction=0.25)
    for m in (lk.swing, lk.winch):
        assert m.leakage == pytest.approx(0.75 * c) and m.leakage_external == pytest.approx(0.25 * c)
    assert lk.boom.leakage == 0.0 and lk.telescope.leakage_external == 0.0  # cylinders stay tight
    arr = pack_hydraulics(lk)
    assert arr[H.H_LEAK + 2 * WINCH] == lk.winch.leakage and arr[H.H_LEAK + 2 * WINCH + 1] == lk.winch.leakage_external
    with pytest.raises(ValueError, match="leakage"):
        Actuator.motor(1.6e-5, 60.0, leakage=-1e-12)
    with pytest.raises(ValueError, match="eta_v"):
        motor_leakage(1.6e-5, 100.0, 25e6, 1.5)
    with pytest.raises(ValueError, match="external_fraction"):
        hyd.with_motor_leakage(external_fraction=2.0)


def test_leakage_flows_are_linear_in_the_pressure_difference():
    hyd = Hydraulics()
    lk = pack_hydraulics(_with_winch(3e-12, 1e-12))
    for P1, P2 in ((20e6, 1e6), (0.5e6, 12e6), (0.3e6, 0.3e6)):
        ql, q1, q2 = H.leakage_flows(lk, WINCH, P1, P2)
        assert ql == pytest.approx(3e-12 * (P1 - P2), rel=1e-14, abs=0.0)
        assert q1 == pytest.approx(1e-12 * (P1 - hyd.p_tank), rel=1e-14, abs=0.0)
        assert q2 == pytest.approx(1e-12 * (P2 - hyd.p_tank), rel=1e-14, abs=0.0)
    assert H.leakage_flows(pack_hydraulics(hyd), WINCH, 20e6, 1e6) == (0.0, 0.0, 0.0)


def test_reference_ode_carries_the_leakage():
    """``derivatives`` (the reference solutions' right-hand side) has the leakage term:
    dP_1/dt changes by -beta / V_1 (C_i (P_1 - P_2) + C_e (P_1 - P_e)), dP_2/dt by
    beta / V_2 (C_i (P_1 - P_2) - C_e (P_2 - P_e))."""
    ci, ce = 4e-12, 2e-12
    rates = []
    for hyd in (Hydraulics(), _with_winch(ci, ce)):
        sim = Simulator(_model(hyd))
        sim.reset(drive="hydraulic", **POSE)
        x = sim.x.copy()
        x[L.PCH.start + 2 * WINCH + 1] = 2.0e6  # P_2 above tank (no make-up, no void)
        xdot = np.zeros(L.NX)
        w = make_work()
        derivatives(sim.params, sim.cfg, x, sim.drive, w, np.zeros(L.NOUT), xdot)
        rates.append(xdot[L.PCH.start + 2 * WINCH : L.PCH.start + 2 * WINCH + 2].copy())
    P1, P2 = x[L.PCH.start + 2 * WINCH], x[L.PCH.start + 2 * WINCH + 1]
    hyd = Hydraulics()
    pe, beta, V = hyd.p_tank, hyd.beta, hyd.winch.hose
    d = rates[1] - rates[0]
    assert d[0] == pytest.approx(-beta / V * (ci * (P1 - P2) + ce * (P1 - pe)), rel=1e-9)
    assert d[1] == pytest.approx(beta / V * (ci * (P1 - P2) - ce * (P2 - pe)), rel=1e-9)


@pytest.mark.parametrize("ci, ce", [(5e-12, 0.0), (0.0, 5e-12), (2.5e-12, 2.5e-12)])
def test_steady_creep_flow_matches_the_leakage(ci, ce):
    """3 t on the rope, winch valve in neutral (ports blocked): the load sinks at the rate at
    which the loaded chamber 1 leaks, D_m |dX/dt| = C_i (P_1 - P_2) + C_e (P_1 - P_e) (within
    0.2 %, the residual ringing of the load), and over a second the chamber's volume balance
    D_m dX + (V / beta) dP_1 = -integral of that leakage holds to 1e-5 of it (the step's own
    error); without leakage the winch holds still."""
    hyd = _with_winch(ci, ce)
    sim = Simulator(_model(hyd))
    sim.reset(drive="hydraulic", **POSE)
    sim.advance(4.0)  # the oil column's ringing after the release decays
    D, V, beta, pe = hyd.winch.A1, hyd.winch.hose, hyd.beta, hyd.p_tank

    def sample():
        h = sim.hydraulic
        P1, P2 = h["P_1"][WINCH], h["P_2"][WINCH]
        return h["X"][WINCH], h["X_dot"][WINCH], P1, ci * (P1 - P2) + ce * (P1 - pe)

    rows = [sample()]
    for _ in range(int(round(1.0 / sim.dt))):
        sim.advance(sim.dt)
        rows.append(sample())
    X, Xd, P1, leak = (np.array(c) for c in zip(*rows))
    assert P1.min() > 5e6 and leak.min() > 0.0
    assert -D * Xd.mean() == pytest.approx(leak.mean(), rel=2e-3)
    leaked = float(np.sum(0.5 * (leak[1:] + leak[:-1])) * sim.dt)  # trapezoid, m^3
    balance = D * (X[-1] - X[0]) + V / beta * (P1[-1] - P1[0]) + leaked
    assert abs(balance) < 1e-5 * leaked, (balance, leaked)
    # the rope pays out at the creep speed (X = -(n / r) L_d): of the order of a cm/s
    creep = leak.mean() / D / (hyd.winch.gear / hyd.drum_radius)
    assert 2e-3 < creep < 5e-2
    # the paper's drive (no leakage) holds the load still
    tight = Simulator()
    tight.reset(drive="hydraulic", **POSE)
    tight.advance(5.0)
    assert abs(tight.hydraulic["X_dot"][WINCH]) < 1e-3 * abs(Xd.mean())


def test_energy_balance_with_leakage():
    """The lift-swing-lower of test_hydraulics.py with leaking motors: pump energy = actuator
    work + dissipation (orifices, reliefs, leakage) + change of the oil's compression energy,
    within 1 % of the pump energy."""
    hyd = Hydraulics().with_motor_leakage(eta_v=0.9)
    sim = Simulator(_model(hyd))
    arr = sim.params.hyd
    sim.reset(swing=math.pi, elevation=50 * DEG, telescope=10.0, rope=6.0, payload=2000.0, drive="hydraulic")

    def compression():
        e = 0.0
        for j in range(4):
            V1, V2 = H.chamber_volumes(arr, j, sim.hydraulic["X"][j])
            P1, P2 = sim.chamber_pressures[j]
            e += (V1 * (P1 - hyd.p_tank) ** 2 + V2 * (P2 - hyd.p_tank) ** 2) / (2 * hyd.beta)
        return e

    def leak_power():  # W: the laminar leakage flows times the pressure drops they cross
        pe, w = arr[H.H_PE], 0.0
        for j in range(4):
            P1, P2 = sim.chamber_pressures[j]
            ql, qx1, qx2 = H.leakage_flows(arr, j, P1, P2)
            w += ql * (P1 - P2) + qx1 * (P1 - pe) + qx2 * (P2 - pe)
        return w

    e0 = compression()
    e_leak = 0.0
    for u, t in (([0, 0, 0, 8], 3.0), ([0, 7, 0, 0], 3.0), ([6, 0, 0, 0], 4.0), ([0, 0, 0, -6], 3.0), ([0] * 4, 2.0)):
        sim.command_valves(u)
        for _ in range(round(t / sim.dt)):
            assert sim.advance(sim.dt) == 0
            e_leak += sim.dt * leak_power()
    h = sim.hydraulic
    balance = h["energy_pump"] - h["energy_actuators"] - h["energy_dissipated"] - (compression() - e0)
    assert abs(balance) < 0.01 * h["energy_pump"], f"energy balance off by {balance / h['energy_pump']:.3%}"
    # the leakage acts, and its dissipation (several times the balance's tolerance) is counted
    assert e_leak > 0.02 * h["energy_pump"], e_leak / h["energy_pump"]
