"""Accuracy of the hydraulic drive at the default physics step against a tight reference.

The step under test is ``Simulator.advance`` with ``drive="hydraulic"`` (linearly implicit
BDF2 with restarts and substeps at valve events) at the default step ``model.dt`` = 1/600 s,
chosen for these criteria (at 5 ms they fail: 9.1 % and 2.6 mm, ``benchmarks/bench_moonshot.py``). The reference
integrates ``crane_env.physics.integrator.derivatives`` -- the same equations, hydraulic states
included (spools, chamber pressures, cavitation voids, pump flow, drum, energies; the pump-line
pressures are solved inside) -- with scipy's Radau at rtol 1e-9
(tests/oracles/reference_solution.py). The valve voltages are held constant between changes, so the
reference is integrated piecewise, restarting with the new drive array at each change, exactly
as the step sees it (the changes fall on step boundaries).

Manoeuvre (``SEGMENTS``), 3 t on the hook from swing pi, boom 50 deg, telescope 10.5 m, rope
6 m: hoist (winch in, 8 V, 4 s), swing (6 V, 5 s), boom up (7 V, 2 s; at 4 V the open-centre
bypass keeps the supply pressure below the boom's holding pressure and the boom does not
rise), lower (winch out, -6 V, 4 s), hold (neutral, 1 s: the stop transient).

Criteria (fixed by the project's issue; not to be relaxed):

1. chamber pressures within 2 % of their peak: ``max_t,k |P_step - P_ref| / max_t,k |P_ref|``
   over the eight chambers;
2. actuator positions within 1 mm: boom cylinder extension X, telescope q9, rope q13, the
   drum's paid-out length L_d, and the swing as the arc at the load radius (|dq7| times the
   hook's distance from the swing axis; also reported in rad);
3. convergence: every one of these errors falls by >= 1.5 when the step halves (5 -> 2.5 ->
   1.25 ms); measured 1.6-23 (orders 0.7-4.5: second order where the flow is smooth, first
   order through the valve events' restarts, which set the swing's 1e-5 rad at 1.25 ms).

Measured at 1/600 s (``pytest -s -k "2pct or 1mm"``, 2026-12-24): 1.47 % of the 28.1 MPa peak
(winch P1, in the ringing after the last stop), positions within 0.38 mm (swing arc at the load
radius; rope 0.18 mm, drum 0.21 mm).

The reference's own error (checked against rtol 1e-11, atol / 100) is below 1e-4 of the peak
pressure and 1e-6 m, far below the thresholds.
"""

from __future__ import annotations

import functools
import math
import time

import numpy as np
import pytest
from oracles import reference_solution as rs

from crane_env.physics import CraneModel, Simulator, reference
from crane_env.physics import state as L
from crane_env.physics.hydraulic_model import Hydraulics

# every test needs the Radau reference of the manoeuvre (5-10 s, computed once per session;
# test_reference_is_converged adds a tighter one, another 8 s)
pytestmark = pytest.mark.slow

DEG = math.pi / 180.0
PRESSURE_TOL = 0.02  # criterion 1: fraction of the peak chamber pressure
POSITION_TOL = 1.0e-3  # criterion 2: m
MIN_RATIO = 1.5  # criterion 3: error ratio per halving of dt
#: s, the reference's output grid: divides the default step 1/600 s and every step of DTS
H_FINE = 0.005 / 12
DTS = (0.005, 0.0025, 0.00125)

POSE = dict(swing=math.pi, elevation=50.0 * DEG, telescope=10.5, rope=6.0, payload=3000.0)
#: (valve voltages swing, boom, telescope, winch (V), duration s)
SEGMENTS = (
    ((0.0, 0.0, 0.0, 8.0), 4.0),  # hoist
    ((6.0, 0.0, 0.0, 0.0), 5.0),  # swing
    ((0.0, 7.0, 0.0, 0.0), 2.0),  # boom up
    ((0.0, 0.0, 0.0, -6.0), 4.0),  # lower
    ((0.0, 0.0, 0.0, 0.0), 1.0),  # hold
)
#: the compared positions: name, column of the trajectory arrays below
POSITIONS = ("boom X", "telescope q9", "rope q13", "drum L_d")
_CHAMBERS = [f"{f} P{s}" for f in ("swing", "boom", "telescope", "winch") for s in (1, 2)]


def manoeuvre_start(
    dt: float | None = None, hydraulics: Hydraulics | None = None, event_scheme: str = "substeps"
) -> Simulator:
    """The manoeuvre's start at step dt (default model.dt), on the reference crane or with another
    drive (``hydraulics``, e.g. ``Hydraulics().with_motor_leakage()``) or event scheme
    (``CraneModel.event_scheme``, contact and hydraulic events)."""
    model = reference().replace(event_scheme=event_scheme)
    if hydraulics is not None:
        model = model.replace(hydraulics=hydraulics)
    sim = Simulator(model, dt=dt)
    sim.reset(drive="hydraulic", **POSE)
    return sim


def _row(t, x, out):
    """t, chamber pressures (8), boom X, q7, q9, q13, L_d, P_s (4)."""
    return np.r_[t, x[L.PCH], out[L.H_X][1], x[L.IQARM], x[L.IQARM + 2], x[L.Q_HOIST], x[L.LD], out[L.H_PS]]


def _split(a: np.ndarray) -> dict:
    return {
        "t": a[:, 0],
        "P": a[:, 1:9],
        "pos": a[:, 9:14][:, [0, 2, 3, 4]],  # boom X, q9, q13, L_d
        "q7": a[:, 10],
        "P_s": a[:, 14:18],
    }


def step_run(dt: float | None = None, hydraulics: Hydraulics | None = None, event_scheme: str = "substeps") -> dict:
    """The manoeuvre with the fixed step; the state after every step."""
    sim = manoeuvre_start(dt, hydraulics, event_scheme)
    rows = []
    tic = time.perf_counter()
    for u, dur in SEGMENTS:
        sim.command_valves(u)
        for k in range(int(round(dur / sim.dt))):
            status = sim.advance(sim.dt)
            assert status == 0, f"step {k} (t = {sim.t:.4f} s) failed with status {status}"
            rows.append(_row(sim.t, sim.x, sim.out))
    res = _split(np.array(rows))
    res["wall_s"] = time.perf_counter() - tic
    res["dt"] = sim.dt
    return res


@functools.cache
def reference_run(rtol: float = rs.RTOL, atol_scale: float = 1.0, hydraulics: Hydraulics | None = None) -> dict:
    """Reference of the manoeuvre on the H_FINE grid (memory cache: shared by the tests); the
    same drive as the step's (``hydraulics``: the reference crane's by default)."""
    sim = manoeuvre_start(None, hydraulics)
    changes, t_end = rs.valve_schedule(sim, SEGMENTS)
    times = sim.t + H_FINE * np.arange(1, int(round((t_end - sim.t) / H_FINE)) + 1)
    tic = time.perf_counter()
    ref = rs.reference_trajectory(
        sim, times, rtol=rtol, atol=rs.default_atol(hydraulic=True) * atol_scale, drive_changes=changes
    )
    wall = time.perf_counter() - tic
    assert ref["success"], f"reference failed: {ref['message']}"
    X = ref["state"]
    rows = np.c_[
        ref["t"],
        ref["chamber_pressures"],
        ref["X"][:, 1],
        X[:, L.IQARM],
        X[:, L.IQARM + 2],
        X[:, L.Q_HOIST],
        ref["drum"],
        ref["P_s"],
    ]
    out = _split(rows)
    out.update(
        load_radius=ref["load_radius"],
        q8=X[:, L.IQARM + 1],
        state_ps=X[:, L.PS],
        nsteps=ref["nsteps"],
        nfev=ref["nfev"],
        cpu_s=ref["cpu_s"],
        wall_s=wall,
    )
    return out


def on_grid(ref: dict, dt: float) -> dict:
    m = int(round(dt / H_FINE))
    assert abs(m * H_FINE - dt) < 1e-12
    idx = np.arange(m - 1, ref["t"].size, m)
    return {k: (v[idx] if isinstance(v, np.ndarray) else v) for k, v in ref.items()}


def errors(step: dict, ref: dict) -> dict:
    """Max pressure error (fraction of the peak) and max position errors (m), with where."""
    assert step["t"].size == ref["t"].size and np.allclose(step["t"], ref["t"], rtol=0, atol=1e-9)
    t = ref["t"]
    dP = np.abs(step["P"] - ref["P"])
    peak = float(np.abs(ref["P"]).max())
    i, k = np.unravel_index(int(np.argmax(dP)), dP.shape)
    e = {
        "pressure": float(dP[i, k]) / peak,
        "pressure_t": float(t[i]),
        "pressure_chamber": _CHAMBERS[k],
        "pressure_step": float(step["P"][i, k]),
        "pressure_ref": float(ref["P"][i, k]),
        "peak": peak,
    }
    dpos = np.abs(step["pos"] - ref["pos"])
    for c, name in enumerate(POSITIONS):
        j = int(np.argmax(dpos[:, c]))
        e[name] = float(dpos[j, c])
        e[name + "_t"] = float(t[j])
    dq7 = np.abs(step["q7"] - ref["q7"])
    arc = dq7 * ref["load_radius"]
    j = int(np.argmax(arc))
    e["swing arc"] = float(arc[j])
    e["swing arc_t"] = float(t[j])
    e["swing rad"] = float(dq7.max())
    return e


def describe(e: dict, dt: float) -> str:
    pos = ", ".join(f"{n} {1e3 * e[n]:.3g} mm at {e[n + '_t']:.2f} s" for n in (*POSITIONS, "swing arc"))
    return (
        f"dt = {1e3 * dt:g} ms: pressure error {100 * e['pressure']:.3g} % of the {e['peak'] / 1e6:.2f} MPa peak "
        f"at t = {e['pressure_t']:.3f} s in {e['pressure_chamber']} (step {e['pressure_step'] / 1e6:.3f} MPa, "
        f"reference {e['pressure_ref'] / 1e6:.3f} MPa); positions: {pos} (swing {e['swing rad']:.3g} rad)"
    )


@functools.cache
def default_step_errors():
    ref = reference_run()
    step = step_run()
    assert step["dt"] == CraneModel.dt, step["dt"]  # the default step
    e = errors(step, on_grid(ref, step["dt"]))
    return e, step, ref


# --------------------------------------------------------------------------- the scenario
def test_manoeuvre_lifts_swings_and_lowers():
    """The reference manoeuvre does what it claims (else the accuracy tests measure little)."""
    ref = reference_run()
    t = ref["t"]
    q7, q9, q13 = ref["q7"], ref["pos"][:, 1], ref["pos"][:, 2]

    def at(s):
        return int(np.argmin(np.abs(t - s)))

    lift = q13[0] - q13[at(4.0)]
    swing = q7[at(9.0)] - q7[at(4.0)]
    boom = (ref["q8"][at(11.0)] - ref["q8"][at(9.0)]) / DEG
    lower = q13[at(15.0)] - q13[at(11.0)]
    msg = (
        f"hoist {lift:.2f} m, swing {swing / DEG:.1f} deg, boom up {boom:.2f} deg, lower {lower:.2f} m, "
        f"telescope range {1e3 * np.ptp(q9):.2f} mm; peak chamber pressure {np.abs(ref['P']).max() / 1e6:.2f} MPa; "
        f"Radau {ref['nsteps']} steps, {ref['nfev']} calls, {ref['wall_s']:.1f} s"
    )
    print(msg)
    assert lift > 2.0 and swing > 45 * DEG and boom > 3.0 and lower > 3.0, msg
    # outputs come from a fresh evaluation: the state rows carry the solved P_s
    np.testing.assert_array_equal(ref["state_ps"], ref["P_s"])


def test_reference_is_converged():
    """Against a run with rtol 1e-11 and atol / 100: pressures within 1e-4 of the peak,
    positions within 1e-6 m -- negligible next to the criteria."""
    a = reference_run()
    b = reference_run(1e-11, 0.01)
    peak = np.abs(a["P"]).max()
    dP = float(np.abs(a["P"] - b["P"]).max() / peak)
    dpos = float(np.abs(a["pos"] - b["pos"]).max())
    darc = float((np.abs(a["q7"] - b["q7"]) * a["load_radius"]).max())
    dps = float(np.abs(a["P_s"] - b["P_s"]).max() / peak)
    msg = (
        f"reference vs tighter: pressures {dP:.3g} of the peak, P_s {dps:.3g}, positions {dpos:.3g} m, "
        f"swing arc {darc:.3g} m (Radau {a['nsteps']} / {b['nsteps']} steps, {a['wall_s']:.1f} / {b['wall_s']:.1f} s)"
    )
    print(msg)
    assert dP < 1e-4 and dps < 1e-4 and dpos < 1e-6 and darc < 1e-6, msg


# --------------------------------------------------------------------------- 1, 2. accuracy
def test_chamber_pressures_within_2pct_of_peak():
    e, step, ref = default_step_errors()
    msg = describe(e, step["dt"]) + f" [step run {step['wall_s']:.2f} s, reference {ref['wall_s']:.1f} s]"
    print(msg)
    assert e["pressure"] <= PRESSURE_TOL, msg


def test_actuator_positions_within_1mm():
    e, step, _ = default_step_errors()
    msg = describe(e, step["dt"])
    print(msg)
    bad = [n for n in (*POSITIONS, "swing arc") if e[n] > POSITION_TOL]
    assert not bad, f"over {1e3 * POSITION_TOL:g} mm: {', '.join(bad)}; " + msg


# --------------------------------------------------------------------------- 3. convergence
def test_error_converges_with_dt():
    """Every error of criteria 1 and 2 at dt = 5, 2.5, 1.25 ms falls by >= MIN_RATIO at each
    halving of the step (measured orders 0.7-4.5: second order where the flow is smooth, first
    order through the valve events' restarts). The message reports the figures."""
    ref = reference_run()
    rows = [errors(step_run(dt), on_grid(ref, dt)) for dt in DTS]
    lines = [describe(r, dt) for r, dt in zip(rows, DTS)]
    bad = []
    for key in ("pressure", *POSITIONS, "swing arc", "swing rad"):
        v = np.array([r[key] for r in rows])
        ratio = v[:-1] / v[1:]
        orders = ", ".join(f"{o:.2f}" for o in np.log2(ratio))
        lines.append(f"  {key}: ratios {', '.join(f'{q:.2f}' for q in ratio)} (orders {orders})")
        if np.any(ratio < MIN_RATIO):
            bad.append(key)
    print("\n".join(lines))
    assert not bad, f"error does not fall as the step halves: {', '.join(bad)}\n" + "\n".join(lines)


# --------------------------------------------------------------------------- model and scheme options
#: the moonshot's scheme options (issue 17 item 5; off by default): the winch's oil column in
#: substeps of <= 1/1200 s within the physics step, the pressure coupling's weight 0.8
MOONSHOT = Hydraulics(winch_substep=1 / 1200, pressure_theta=0.8)


def _assert_criteria(e: dict, dt: float, label: str) -> None:
    msg = f"{label}: " + describe(e, dt)
    print(msg)
    bad = [n for n in (*POSITIONS, "swing arc") if e[n] > POSITION_TOL]
    assert e["pressure"] <= PRESSURE_TOL and not bad, msg


def test_moonshot_options_meet_the_criteria_at_1_300_s():
    """With the winch substepped and the coupling weight 0.8 the step of 1/300 s (twice the
    default) meets criteria 1 and 2 against the same reference (the options change the scheme,
    not the equations). Measured (``pytest -s -k moonshot``, 2026-12-24): 1.37 % of the peak
    pressure (winch P1, the ringing after the last stop), positions within 0.55 mm (the swing arc
    and the rope); the default scheme at 1/300 s: 5.26 %, 1.15 mm (``bench_moonshot.py``)."""
    dt = 1.0 / 300.0
    e = errors(step_run(dt, MOONSHOT), on_grid(reference_run(), dt))
    _assert_criteria(e, dt, "winch substeps 1/1200 s + theta 0.8")


def test_motor_leakage_keeps_the_criteria_at_the_default_step():
    """Motor leakage (data-sheet eta_v 0.95, ``Hydraulics.with_motor_leakage``) against a
    reference with the same leakage: the default step still meets criteria 1 and 2 (measured
    1.2 %, 0.21 mm)."""
    hyd = Hydraulics().with_motor_leakage(eta_v=0.95)
    e = errors(step_run(None, hyd), on_grid(reference_run(hydraulics=hyd), CraneModel.dt))
    _assert_criteria(e, CraneModel.dt, "motor leakage eta_v 0.95")


@pytest.mark.parametrize(
    "dt, hyd", [(CraneModel.dt, None), (1.0 / 300.0, MOONSHOT)], ids=["default drive 1_600", "moonshot 1_300"]
)
def test_located_events_meet_the_criteria_and_cost_fewer_solves(dt, hyd):
    """``CraneModel.event_scheme = "located"`` (the events located by halving,
    tests/test_located_events.py): the manoeuvre, whose relief valves open and whose wheels and
    outriggers lift and land, meets criteria 1 and 2 at the default step and, with the moonshot's
    options, at 1/300 s, and its events cost fewer solves. Measured: 1.44 % and 0.25 mm at 1/600
    s (the default scheme 1.47 %, 0.38 mm), 1.24 % and 0.34 mm at 1/300 s (1.37 %, 0.55 mm);
    hydraulic-event solves 16 against 24 and 32 against 80, contact-event solves 189 against 464
    and 119 against 832."""
    e = errors(step_run(dt, hyd, "located"), on_grid(reference_run(), dt))
    _assert_criteria(e, dt, f"located events, {'moonshot options' if hyd else 'default drive'}")
    counts = {}
    for scheme in ("substeps", "located"):
        sim = manoeuvre_start(dt, hyd, scheme)
        for u, dur in SEGMENTS:
            sim.command_valves(u)
            assert sim.advance(round(dur / sim.dt) * sim.dt) == 0
        counts[scheme] = sim.work.counts[[L.CNT_HYD_EVENT, L.CNT_CONTACT_EVENT]]
    assert np.all(counts["substeps"] > 0) and np.all(counts["located"] <= 0.75 * counts["substeps"]), counts


def test_the_fast_scheme_meets_the_criteria():
    """``crane_env.physics.fast_scheme()`` (1/300 s, winch substeps of 1/600 s, theta 0.8, events
    located) against the default model's reference: criteria 1 and 2. Measured 1.53 % (winch P1)
    and 0.35 mm (the rope)."""
    from crane_env.physics import fast_scheme

    m = fast_scheme()
    e = errors(step_run(m.dt, m.hydraulics, m.event_scheme), on_grid(reference_run(), m.dt))
    _assert_criteria(e, m.dt, "fast_scheme()")
