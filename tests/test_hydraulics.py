"""The hydraulic drive (eqs. 9-21): orifices, pumps, reliefs, holding, speeds, energy balance."""

import math

import numpy as np
import pytest

from crane_env.physics import Simulator
from crane_env.physics import hydraulics as H
from crane_env.physics.hydraulics import (
    Hydraulics,
    Valve,
    orifice,
    pack_hydraulics,
    pump_flow_target,
    supply_pressure,
    valve_areas,
)

DEG = math.pi / 180
HYD = Hydraulics()
ARR = pack_hydraulics(HYD)
K = HYD.k_orifice


@pytest.fixture(scope="module")
def hsim():
    return Simulator()


def test_orifice_law_and_its_laminar_regularisation():
    a = 5e-5
    for dp in (0.5e6, 1.5e6, 10e6):
        q, _ = orifice(K, a, dp)
        # eq. 9 beyond p_lam: the regularisation departs from sqrt by (p_lam / dp)^2 / 4
        assert q == pytest.approx(K * a * math.sqrt(dp), rel=1.05 * (H.P_LAMINAR / dp) ** 2 / 4)
    q0, d0 = orifice(K, a, 0.0)
    assert q0 == 0.0 and d0 == pytest.approx(K * a / math.sqrt(H.P_LAMINAR))  # laminar, finite slope
    assert orifice(K, a, -1e6)[0] == -orifice(K, a, 1e6)[0]


def test_full_valve_passes_full_pump_flow_at_about_1p5_MPa():
    q, _ = orifice(K, HYD.valves[0].a_max, 1.5e6)
    assert q == pytest.approx(HYD.q_max, rel=0.01)


def _figure_7_areas(valve, xsp):
    """Figure 7's open-center valve by hand (the ``Valve`` docstring): the metering ports a_in =
    a_out open linearly from the end of the overlap to a_max at full stroke, a_max (|x_sp| -
    overlap) / (1 - overlap) clipped to [0, a_max]; the bypass shuts linearly from a_bypass in
    neutral to 0 at ``bypass_closed``, a_bypass max(0, 1 - |x_sp| / bypass_closed)."""
    s = abs(xsp)
    f = min(max((s - valve.overlap) / (1.0 - valve.overlap), 0.0), 1.0)
    return valve.a_max * f, valve.a_max * f, valve.a_bypass * max(0.0, 1.0 - s / valve.bypass_closed)


@pytest.mark.parametrize(
    "valve",
    [Valve(), Valve(a_max=9.0e-5, a_bypass=4.0e-5, overlap=0.25, bypass_closed=0.6)],
    ids=["reference", "wide-overlap"],
)
def test_valve_areas_follow_figure_7(valve):
    """``valve_areas`` against Figure 7's law by hand (``_figure_7_areas``) at spool positions in
    the overlap, on its edge, on the metering ramp below and beyond the bypass's closing, and at
    full stroke, both signs (the law is even in x_sp; the sign only picks the fed chamber), for the
    reference valve and one with other areas, overlap and bypass closing (so that each packed
    field is read where it belongs): equal to rounding (rel 1e-12). Linear opening: at the middle
    of the ramp the ports are half open."""
    arr = pack_hydraulics(Hydraulics(valves=(Valve(), Valve(), valve, Valve())))
    ov, bc = valve.overlap, valve.bypass_closed
    for xsp in (0.0, 0.5 * ov, ov, ov + 0.25 * (1 - ov), 0.5 * (1 + ov), 0.5 * (ov + bc), bc, 0.5 * (1 + bc), 1.0):
        for sign in (1.0, -1.0):
            got = valve_areas(arr, 2, sign * xsp)
            np.testing.assert_allclose(got, _figure_7_areas(valve, xsp), rtol=1e-12, atol=0, err_msg=f"x_sp={xsp}")
    a_in, a_out, a_e = valve_areas(arr, 2, 0.5 * (1 + ov))
    assert a_in == a_out == pytest.approx(0.5 * valve.a_max, rel=1e-12)
    assert valve_areas(arr, 2, ov)[0] == 0.0 and valve_areas(arr, 2, 0.0)[2] == valve.a_bypass
    assert valve_areas(arr, 2, 1.0)[:2] == (valve.a_max, valve.a_max) and valve_areas(arr, 2, bc)[2] == 0.0


@pytest.mark.parametrize(
    "u, telescope, fed, drained",
    [(5.0, 10.0, 0, 1), (-5.0, 14.0, 1, 0)],
    ids=["out-5V", "in-5V"],
)
def test_telescope_at_half_lever_obeys_the_orifice_equations_in_steady_motion(hsim, u, telescope, fed, drained):
    """The telescope alone at +-5 V (spool 0.5: the metering ports 4/9 open, the bypass 3/8), the
    unloaded boom at 40 degrees, in steady motion after 2 s. From the simulator's readouts
    (``hydraulic``, ``chamber_pressures``, ``spool``) and the model's parameters:

    - the valve (eqs. 9-11; Figure 7's areas by hand, ``_figure_7_areas``; the regularised
      orifice Q = k a dp / (dp^2 + p_lam^2)^(1/4)): Q_i = k a_in (P_s - P_fed), Q_o = k a_out
      (P_drain - P_e), Q_e = k a_e (P_s - P_e), and the pump flow splits as Q = Q_i + Q_e (the
      relief shut); the summing pressure is below the knee, so Q = q_max. These hold at the
      state whatever its motion: to rounding (rel 1e-9);
    - continuity in steady motion (eqs. 12-13 with dP/dt = 0, no leakage by default): the fed
      chamber takes Q_i = A_fed |dX/dt|, the drained one gives Q_o = A_drain |dX/dt| (A_1 cap
      side, A_2 rod side), with dX/dt the stroke's rate measured over the next 0.25 s. Within
      0.2 %: what is left of the start's transient and the slowly growing chamber volumes leave
      at most 0.02 % (out) and 0.06 % (in).
    """
    hsim.reset(swing=math.pi, elevation=40 * DEG, telescope=telescope, rope=3.0, payload=0.0, drive="hydraulic")
    hsim.command_valves([0, 0, u, 0])
    hsim.advance(2.0)
    h = hsim.hydraulic
    xsp = hsim.spool[2]
    assert xsp == pytest.approx(0.1 * u, rel=1e-12)  # eq. 21 settled: k_sp u
    valve, act = HYD.valves[2], HYD.telescope
    a_in, a_out, a_e = _figure_7_areas(valve, xsp)
    P = hsim.chamber_pressures[2]
    ps, pe = h["P_s"][2], HYD.p_tank

    def q(a, dp):
        return K * a * dp / (dp * dp + H.P_LAMINAR**2) ** 0.25

    assert h["summing_pressure"] < HYD.p_knee and h["pump_flow"] == pytest.approx(HYD.q_max, rel=1e-12)
    assert ps < HYD.p_relief and P[fed] < ps and P[drained] > pe
    assert h["Q_i"][2] == pytest.approx(q(a_in, ps - P[fed]), rel=1e-9)
    assert h["Q_o"][2] == pytest.approx(q(a_out, P[drained] - pe), rel=1e-9)
    assert h["Q_e"][2] == pytest.approx(q(a_e, ps - pe), rel=1e-9)
    assert h["Q_i"][2] + h["Q_e"][2] == pytest.approx(h["pump_flow"], rel=1e-9)
    # continuity: the stroke's rate over the next 0.25 s
    X0 = h["X"][2]
    hsim.advance(0.25)
    rate = abs(hsim.hydraulic["X"][2] - X0) / 0.25
    assert np.sign(hsim.hydraulic["X"][2] - X0) == np.sign(u)
    areas = (act.A1, act.A2)
    assert h["Q_i"][2] == pytest.approx(areas[fed] * rate, rel=2e-3)
    assert h["Q_o"][2] == pytest.approx(areas[drained] * rate, rel=2e-3)


@pytest.mark.parametrize(
    "a_in_frac, a_e_frac, p_fed", [(1.0, 0.0, 10e6), (0.5, 0.5, 5e6), (0.2, 0.8, 2e6), (0.0, 1.0, 8e6)]
)
def test_supply_pressure_satisfies_the_flow_split(a_in_frac, a_e_frac, p_fed):
    """Q = Q_e + Q_i with Q_i = k a_i sqrt(P_s - P_i), Q_e = k a_e sqrt(P_s - P_e) (eqs. 9, 11)."""
    amax = HYD.valves[0].a_max
    a_in, a_e = a_in_frac * amax, a_e_frac * amax
    ps, qi, qe, qr, _, _ = supply_pressure(ARR, HYD.q_max, a_in, a_e, p_fed, 1e6)
    assert qr == 0.0 and ps < HYD.p_relief
    assert qi + qe == pytest.approx(HYD.q_max, rel=1e-8)

    def tol(dp):  # the laminar regularisation departs from sqrt by (p_lam / dp)^2 / 4
        return 1.05 * (H.P_LAMINAR / dp) ** 2 / 4 + 1e-7

    if a_in > 0:
        assert qi == pytest.approx(K * a_in * math.sqrt(ps - p_fed), rel=tol(ps - p_fed))
    if a_e > 0:
        assert qe == pytest.approx(K * a_e * math.sqrt(ps - HYD.p_tank), rel=tol(ps - HYD.p_tank))


def test_check_valve_blocks_backflow_and_relief_caps_supply():
    amax = HYD.valves[0].a_max
    ps, qi, qe, qr, _, _ = supply_pressure(ARR, HYD.q_max, amax, 0.0, 30e6, 1e6)  # load above relief
    assert qi == 0.0, "no flow back from the actuator to the pump"
    assert qr == pytest.approx(HYD.q_max) and HYD.p_relief < ps <= HYD.p_relief + HYD.q_max / HYD.relief_gain + 1


def test_pump_flow_follows_the_summing_pressure_curve_and_the_power_limit():
    p = np.linspace(0, 4 * HYD.p_relief, 2001)
    q = np.array([pump_flow_target(ARR, x) for x in p])
    assert np.all(q[p <= HYD.p_knee] == HYD.q_max)
    assert np.all(np.diff(q) <= 1e-15)  # never rises with pressure
    power = q * p
    # piecewise-linear springs through points on the hyperbola: chords overshoot by < 1.5 %
    assert power.max() <= HYD.power * 1.015, f"power {power.max() / 1e3:.1f} kW"
    for pv, qv in HYD.pump_curve_points()[1:]:
        assert pump_flow_target(ARR, pv) == pytest.approx(qv, rel=1e-12)
        assert qv * pv == pytest.approx(HYD.power, rel=1e-9)


def test_voltage_saturates_and_nan_is_rejected(hsim):
    hsim.reset(payload=0.0, elevation=40 * DEG, drive="hydraulic")
    hsim.command_valves([15.0, -30.0, 0.0, 10.0])
    np.testing.assert_array_equal(hsim.drive[2:6], [10.0, -10.0, 0.0, 10.0])
    with pytest.raises(ValueError, match="voltages"):
        hsim.command_valves([math.nan, 0, 0, 0])
    hsim.reset(payload=0.0, drive="ideal")
    with pytest.raises(ValueError, match="hydraulic"):
        hsim.command_valves([0, 0, 0, 0])


def test_neutral_valves_hold_5t_with_the_boom_drifting_under_005_deg_in_60_s(hsim):
    hsim.reset(swing=math.pi, elevation=60 * DEG, telescope=12.0, rope=5.0, payload=5000.0, drive="hydraulic")
    assert hsim.settled
    q0 = hsim.joints.copy()
    peak = 0.0
    for _ in range(60):
        hsim.advance(1.0)
        peak = max(peak, abs(hsim.joints[1] - q0[1]))
    assert peak < 0.05 * DEG, f"boom drifted {peak / DEG:.4f} deg"
    assert abs(hsim.joints[2] - q0[2]) < 1e-3 and abs(hsim.joints[6] - q0[6]) < 5e-3


def _rate(sim, idx, u, t_settle, t_meas):
    sim.command_valves(u)
    sim.advance(t_settle)
    a = sim.joints[idx]
    sim.advance(t_meas)
    return (sim.joints[idx] - a) / t_meas


def test_full_valve_speeds_meet_the_sizing_targets(hsim):
    # swing with a light hook: about 30 deg/s, the mean over 5 s of a steady slew (the hook's
    # sway makes the cabin speed oscillate about the pump-flow speed Q / (D_m n) = 29.8 deg/s)
    hsim.reset(swing=math.pi, elevation=60 * DEG, telescope=9.5, rope=1.5, payload=0.0, drive="hydraulic")
    w = _rate(hsim, 0, [10, 0, 0, 0], 2.0, 5.0)
    assert 26 * DEG < w < 34 * DEG, f"swing {w / DEG:.1f} deg/s"
    # rope in at 0.5 - 1 m/s with 1 t
    hsim.reset(swing=math.pi, elevation=60 * DEG, telescope=9.5, rope=10.0, payload=1000.0, drive="hydraulic")
    r = -_rate(hsim, 6, [0, 0, 0, 10], 1.0, 2.0)
    assert 0.5 < r < 1.0, f"rope {r:.2f} m/s"
    # telescope out at about 0.3 m/s (sheet); 0.15 - 0.35 accepted
    hsim.reset(swing=math.pi, elevation=40 * DEG, telescope=10.0, rope=3.0, payload=0.0, drive="hydraulic")
    v = _rate(hsim, 2, [0, 0, 10, 0], 1.0, 2.0)
    assert 0.15 < v < 0.35, f"telescope {v:.3f} m/s"
    # boom 0 -> 70 degrees in about 20 s
    hsim.reset(swing=math.pi, elevation=0.0, telescope=9.5, rope=2.0, payload=0.0, drive="hydraulic")
    hsim.command_valves([0, 10, 0, 0])
    while hsim.joints[1] - math.pi / 2 < 70 * DEG and hsim.t < 40:
        hsim.advance(0.1)
    assert 15.0 < hsim.t < 25.0, f"boom 0 -> 70 deg in {hsim.t:.1f} s"


def test_relief_valves_cap_every_pressure(hsim):
    """The telescope driven full out into its end stop (the pump's whole flow against it): the
    supply pressure reaches its relief, and every pressure stays at or below its relief setting
    plus the override at full flow."""
    hsim.reset(swing=math.pi, elevation=40 * DEG, telescope=18.5, rope=3.0, payload=0.0, drive="hydraulic")
    hsim.command_valves([0, 0, 10, 0])
    cap_s = HYD.p_relief + HYD.q_max / HYD.relief_gain
    cap_port = HYD.p_port_relief + HYD.q_max / HYD.relief_gain
    peak_s = peak_c = 0.0
    for _ in range(40):
        hsim.advance(0.1)
        peak_s = max(peak_s, hsim.hydraulic["P_s"].max())
        peak_c = max(peak_c, hsim.chamber_pressures.max())
    assert peak_s > HYD.p_relief, "the telescope should sit in its stop with the relief open"
    assert peak_s <= cap_s * 1.001 and peak_c <= cap_port * 1.001, (peak_s, peak_c)
    assert hsim.joints[2] < 19.05


def test_energy_balance_over_a_lift_swing_lower_manoeuvre(hsim):
    """Pump energy = actuator work + orifice/relief dissipation + change of the oil's compression
    energy (gauge pressures, sum V (P - P_e)^2 / (2 beta)), within 1 % of the pump energy."""
    hsim.reset(swing=math.pi, elevation=50 * DEG, telescope=10.0, rope=6.0, payload=2000.0, drive="hydraulic")

    def compression():
        e = 0.0
        for j in range(4):
            X = hsim.hydraulic["X"][j]
            V1, V2 = H.chamber_volumes(ARR, j, X)
            P1, P2 = hsim.chamber_pressures[j]
            e += (V1 * (P1 - HYD.p_tank) ** 2 + V2 * (P2 - HYD.p_tank) ** 2) / (2 * HYD.beta)
        return e

    e0 = compression()
    for u, t in (
        ([0, 0, 0, 8], 3.0),
        ([0, 7, 0, 0], 3.0),
        ([6, 0, 0, 0], 4.0),
        ([0, 0, 0, -6], 3.0),
        ([0, 0, 0, 0], 2.0),
    ):
        hsim.command_valves(u)
        hsim.advance(t)
    h = hsim.hydraulic
    balance = h["energy_pump"] - h["energy_actuators"] - h["energy_dissipated"] - (compression() - e0)
    assert abs(balance) < 0.01 * h["energy_pump"], f"energy balance off by {balance / h['energy_pump']:.3%}"
    assert h["energy_actuators"] > 0.02 * h["energy_pump"]


@pytest.mark.parametrize("target", [27.0, 18.0])
def test_case_study_3_swing_speeds_are_reachable_by_a_steady_voltage(hsim, target):
    """Case study 3 swings 3.5 t at 27 and 18 deg/s: a steady voltage gives either speed."""

    def speed(u):
        hsim.reset(swing=math.pi, elevation=60 * DEG, telescope=12.0, rope=5.0, payload=3500.0, drive="hydraulic")
        hsim.command_valves([u, 0, 0, 0])
        hsim.advance(3.0)
        a = hsim.joints[0]
        hsim.advance(4.0)
        return (hsim.joints[0] - a) / 4.0 / DEG

    lo, hi = 1.0, 10.0
    assert speed(hi) > target
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        if speed(mid) > target:
            hi = mid
        else:
            lo = mid
    assert speed(hi) == pytest.approx(target, abs=1.0), f"{target} deg/s at {hi:.2f} V"


def test_an_overrunning_winch_cavitates_instead_of_reaching_negative_pressure(hsim):
    """Lowering 3 t at full valve from a standstill (the load pulls the motor faster than the pump
    feeds the inlet chamber): that chamber's pressure stays at or above the vapour pressure, a
    void opens (the paper's model has none: an unbounded pressure would go below 0 Pa absolute),
    and it fills again once the valve is back in neutral. Voids are reported by sim.hydraulic."""
    hsim.reset(swing=math.pi, elevation=50 * DEG, telescope=10.5, rope=4.0, payload=3000.0, drive="hydraulic")
    hsim.command_valves([0, 0, 0, -10])
    p_min = math.inf
    void_max = 0.0
    for _ in range(30):
        hsim.advance(0.1)
        p_min = min(p_min, hsim.chamber_pressures.min())
        void_max = max(void_max, hsim.hydraulic["void_2"][3])
    assert p_min >= HYD.p_vapour, p_min
    assert void_max > 1e-7, f"the inlet chamber of the winch should cavitate (void {void_max:.3g} m^3)"
    assert void_max <= HYD.winch.hose * 1.000001, "a void holds at most the chamber's volume"
    hsim.command_valves([0, 0, 0, 0])
    hsim.advance(5.0)
    assert hsim.hydraulic["void_2"][3] == 0.0, hsim.hydraulic["void_2"]
    assert hsim.chamber_pressures.min() >= HYD.p_vapour


def test_vapour_pressure_is_validated():
    with pytest.raises(ValueError, match="p_vapour"):
        Hydraulics(p_vapour=-1.0)
    with pytest.raises(ValueError, match="p_vapour"):
        Hydraulics(p_vapour=HYD.p_tank)
