"""The moonshot's numerical options for the hydraulic drive (off by default): the winch's oil column
integrated in substeps within the physics step (``Hydraulics.winch_substep``,
``hydraulics.winch_substeps``) and the pressure-velocity coupling's weight
(``Hydraulics.pressure_theta``). Their accuracy against the Radau reference is in
tests/test_hydraulics_accuracy.py (``test_moonshot_options_meet_the_criteria_at_1_300_s``) and
benchmarks/bench_moonshot.py; with both off the step is the paper model's default one, bit for bit
(benchmarks/equivalence.py compare).
"""

import math

import numpy as np
import pytest

from crane_env.physics import Simulator, reference
from crane_env.physics import hydraulics as H
from crane_env.physics import integrator as I
from crane_env.physics import state as L
from crane_env.physics.hydraulic_model import Hydraulics, pack_hydraulics

DEG = math.pi / 180
POSE = dict(swing=math.pi, elevation=50 * DEG, telescope=10.5, rope=6.0, payload=3000.0)
WINCH_STATE = [L.LD, L.LDD, L.PCH.start + 6, L.PCH.start + 7, L.VV.start + 6, L.VV.start + 7]


def _sim(dt, **hyd):
    sim = Simulator(reference().replace(hydraulics=Hydraulics(**hyd)), dt=dt)
    sim.reset(drive="hydraulic", **POSE)
    return sim


def test_options_are_off_by_default_and_validated():
    hyd = Hydraulics()
    assert hyd.winch_substep == 0.0 and hyd.pressure_theta == 1.0 == H.PRESSURE_COUPLING_THETA
    arr = pack_hydraulics(hyd)
    assert H.winch_substep_count(arr, 1 / 600) == 1
    assert H.winch_substep_count(pack_hydraulics(Hydraulics(winch_substep=1 / 1200)), 1 / 300) == 4
    assert H.winch_substep_count(pack_hydraulics(Hydraulics(winch_substep=1 / 1000)), 1 / 300) == 4  # ceil
    assert H.winch_substep_count(pack_hydraulics(Hydraulics(winch_substep=0.01)), 1 / 300) == 1
    for bad in (0.75, 0.5, 1.01, math.nan):
        with pytest.raises(ValueError, match="pressure_theta"):
            Hydraulics(pressure_theta=bad)
    with pytest.raises(ValueError, match="winch_substep"):
        Hydraulics(winch_substep=-1e-3)


def test_one_substep_reproduces_the_steps_own_drum_solution():
    """winch_substeps with m = 1 solves the drum row of the step's own linear system (the hook
    at its end-of-step value): the same drum and winch chamber state to round-off, over the
    lift-and-stop (valve open, closing, the ringing, cavitation), BDF2 and restart steps alike
    (the steps that split into event substeps are not multirate: skipped)."""
    sim = _sim(0.005)
    worst = 0.0
    n = 0
    for u, dur in (((0, 0, 0, 8), 1.0), ((0, 0, 0, 0), 0.5), ((0, 0, 0, -6), 1.0), ((0, 0, 0, 0), 0.5)):
        sim.command_valves(u)
        for _ in range(int(round(dur / sim.dt))):
            x0 = sim.x.copy()
            s0 = H.winch_start(x0)
            bdf = I.bdf_coefficients(x0, sim.dt)[0] > 0.0 and x0[L.EVENT_TAIL] <= 0.0
            c0 = np.array(sim.work.counts).copy()
            assert sim.advance(sim.dt) == 0
            if np.any((np.array(sim.work.counts) - c0)[[L.CNT_CONTACT_EVENT, L.CNT_HYD_EVENT]] > 0):
                continue
            x1 = sim.x.copy()
            x2 = x1.copy()
            H.winch_substeps(sim.params.hyd, x2, s0, sim.drive, sim.dt, 1, bdf)
            scale = np.maximum(np.abs(x1[WINCH_STATE]), [1.0, 1e-2, 1e6, 1e6, 1e-6, 1e-6])
            worst = max(worst, float(np.max(np.abs(x2[WINCH_STATE] - x1[WINCH_STATE]) / scale)))
            n += 1
    assert n > 400
    assert worst < 1e-8, worst


def _winch_p1(sim, schedule):
    out = []
    for u, dur in schedule:
        sim.command_valves(u)
        for _ in range(int(round(dur / sim.dt))):
            assert sim.advance(sim.dt) == 0
            out.append(sim.chamber_pressures[3, 0])
    return np.array(out)


def _ringing_error(dt, fine_dt, **hyd):
    """Max winch P_1 error (fraction of the peak) of a hoist-stop-ring run at dt, optionally
    multirate, against the same model's plain run at fine_dt (a divisor of dt: the proxy
    reference)."""
    sched = (((0, 0, 0, 8), 1.0), ((0, 0, 0, 0), 0.6))
    plain_hyd = {k: v for k, v in hyd.items() if k != "winch_substep"}
    k = int(round(dt / fine_dt))
    fine = _winch_p1(_sim(fine_dt, **plain_hyd), sched)[k - 1 :: k]
    p = _winch_p1(_sim(dt, **hyd), sched)
    return float(np.abs(p - fine).max() / np.abs(fine).max())


def test_substeps_resolve_the_drums_own_oil_column():
    """With the rope made soft and undamped (the drum's mode on its oil column alone, about 12
    Hz, no damping but the valve's), the plain step of 1/200 s loses the ringing (about 30 % of
    the peak pressure, BDF2's phase error accumulating), the same step with the winch in
    substeps of 1/2400 s follows the 1/4800 s run within about 1 %."""
    soft = dict(rope_k=2e3, rope_c=0.0)
    e_plain = _ringing_error(1 / 200, 1 / 4800, **soft)
    e_multi = _ringing_error(1 / 200, 1 / 4800, winch_substep=1 / 2400, **soft)
    assert e_plain > 0.1 and e_multi < 0.02, (e_plain, e_multi)


def test_substeps_on_the_reference_crane_are_limited_by_the_rope():
    """On the reference crane the rope (2e6 N/m, stiffness of the order of the oil column's)
    makes the hook take part in the ringing; the substeps take the hook's motion from the step,
    so they gain less: at 1/200 s the winch pressure's error falls by about 1.2 (5.2 -> 4.4 %;
    it was 1.6 before the pads' stiff bristles and the contact events as lengths; with the
    coupling weight theta = 0.8 on top, by more)."""
    e_plain = _ringing_error(1 / 200, 1 / 1200)
    e_multi = _ringing_error(1 / 200, 1 / 1200, winch_substep=1 / 1200)
    assert e_multi < e_plain / 1.1, (e_plain, e_multi)


def test_pressure_theta_converges_and_beats_the_default_weight():
    """The coupling weight theta = 0.8 changes the step's error constant, not its convergence:
    the winch ringing's error against the 1/2400 s run of the same weight falls by > 2 per
    halving of the step (1/100 -> 1/200 -> 1/400 s; about second order, the valve events'
    restarts being first order), and at every step it is below the default weight's."""
    sched = (((0, 0, 0, 8), 1.0), ((0, 0, 0, 0), 0.4))
    errs = {}
    for th in (1.0, 0.8):
        fine = _winch_p1(_sim(1 / 2400, pressure_theta=th), sched)
        errs[th] = []
        for k in (24, 12, 6):  # 1/100, 1/200, 1/400 s
            p = _winch_p1(_sim(k / 2400, pressure_theta=th), sched)
            errs[th].append(np.abs(p - fine[k - 1 :: k]).max())
    e = errs[0.8]
    assert e[0] / e[1] > 2.0 and e[1] / e[2] > 2.0, errs
    assert all(a < b for a, b in zip(errs[0.8], errs[1.0])), errs
