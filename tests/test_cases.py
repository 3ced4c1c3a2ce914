"""The paper's four case studies (crane_env.cases): one test per case on its outcomes, with the
paper's figures and bands from ``crane_env.cases.PAPER`` (stated there once, never widened here).

Outcomes this model does not reproduce would be asserted against the paper's band all the same,
in tests marked ``xfail(strict=True)`` with the reason (none at present: case 2's stopped boom
came out with the 3 cm wheel clearance and lost its mark).
"""

from __future__ import annotations

import functools
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from crane_env.cases import PAPER, outcomes, run_all
from crane_env.cases.scenarios import (
    FRICTIONS,
    OVERTURNED_TILT_DEG,
    ROLLED_BACK_TILT_DEG,
    TIP_EDGE_TILT_DEG,
    BoomLoweringCase,
    GroundFailureCase,
    SlewCase,
    _labels,
    _sway,
    start_case1,
)
from crane_env.physics import Simulator, reference
from crane_env.physics.model import PAPER_FRICTION

ROOT = Path(__file__).resolve().parents[1]
DEG = math.pi / 180.0


@functools.cache
def _case(n: int):
    runs = run_all(n)
    return runs, outcomes(n, runs)


def test_case1_ground_failure_overturns_about_e_c_and_dropping_the_load_rolls_it_back():
    runs, o = _case(1)
    for v in ("A", "B"):
        assert o[f"{v}.settled_start"], "the crane must stand on its outriggers before the failure"
        # before the failure: a, b, c carry; d and the wheels carry nothing at all
        assert o[f"{v}.supports_before"] == "abc", o[f"{v}.supports_before"]
        r = runs[v]
        before = r.t < 4.0
        assert np.all(r.forces[before][:, 3:] == 0.0), "d and the wheels must be unloaded before the failure"
        # the tip starts about edge e-c: only c and e carry when the tilt passes 5 deg
        assert o[f"{v}.tip_edge"] == "ce", o[f"{v}.tip_edge"]
    # A: no action, it overturns completely
    assert o["A.overturned"] and o["A.final_tilt_deg"] > OVERTURNED_TILT_DEG
    # B: dropped once the tilt passes 15 deg, after the failure; it rolls back onto e, f, b, c
    assert 4.0 < o["B.drop_time_s"] < 8.0
    assert not o["B.overturned"] and o["B.final_tilt_deg"] < ROLLED_BACK_TILT_DEG
    assert o["B.supports_after"] == "bcef", o["B.supports_after"]
    assert runs["B"].payload[-1] == 0.0 and runs["A"].payload[-1] > 0.0


def test_case1_the_support_sequence_and_the_supports_at_rest_after_the_drop():
    """The figures the case-1 text quotes from ``outcomes.json``: the tip about e-c starts at a
    small tilt (2.6 deg), the pad over the failed ground reaches its bottom before the drop's
    15 deg (12.8 deg: the finite depth that lets the drop save the crane), and at rest after
    the drop the supports' mean forces over the last 4 s carry the crane without its payload
    (vertical balance of the rocking carrier on average)."""
    runs, o = _case(1)
    sc = GroundFailureCase()
    for v in ("A", "B"):  # the same run up to the drop
        assert 0.0 < o[f"{v}.tip_edge_from_deg"] < TIP_EDGE_TILT_DEG, o[f"{v}.tip_edge_from_deg"]
        assert o[f"{v}.tip_edge_from_deg"] < o[f"{v}.pad_a_regains_tilt_deg"] < sc.drop_tilt_deg, o
    assert o["A.pad_a_regains_tilt_deg"] == o["B.pad_a_regains_tilt_deg"]
    r = runs["B"]
    carried = sum(o[f"B.final_force_kN_{lab}"] for lab in r.labels) * 1e3
    g = reference().gravity.g  # no slope in case 1
    expected = r.weight - (r.payload[0] - r.payload[-1]) * g
    assert carried == pytest.approx(expected, rel=0.002), (carried, expected)
    assert o["B.final_force_kN_f"] < o["B.final_force_kN_b"] < o["B.final_force_kN_e"] < o["B.final_force_kN_c"], o
    assert o["B.final_force_kN_a"] == 0.0 and o["B.final_force_kN_d"] == 0.0


def test_case2_raising_the_boom_tilts_the_base_more_than_stopping_it():
    runs, o = _case(2)
    tip, band_a = PAPER["case2.tip_elevation"], PAPER["case2.peak_tilt_A"]
    for v in ("A", "B"):
        assert o[f"{v}.settled_start"]
        assert tip.holds(o[f"{v}.tip_start_elevation_deg"]), o[f"{v}.tip_start_elevation_deg"]
        assert not o[f"{v}.overturned"], f"{v} must not overturn"
    assert band_a.holds(o["A.peak_tilt_deg"]), f"A peak tilt {o['A.peak_tilt_deg']:.2f} deg vs {band_a}"
    assert o["A.peak_tilt_deg"] > o["B.peak_tilt_deg"]
    # A: the raised boom brings it back upright on all four outriggers
    assert o["A.final_tilt_deg"] < 0.5 and o["A.supports_after"] == "abcd"
    assert o["A.final_elevation_deg"] > o["A.tip_start_elevation_deg"] + 20.0
    # B: the boom stays where it stopped
    assert abs(o["B.final_elevation_deg"] - o["B.tip_start_elevation_deg"]) < 0.5


def test_case2_stopping_the_boom_keeps_the_tilt_under_4_deg():
    """Reproduced since the wheel clearance is 3 cm (``model.WHEEL_CLEARANCE``; with the first
    revision's 5 cm B peaked at 5.20 deg and this test was a strict xfail): the front wheels
    catch the stopped crane after a shorter fall, 3.30 deg."""
    _, o = _case(2)
    assert PAPER["case2.peak_tilt_B"].holds(o["B.peak_tilt_deg"]), o["B.peak_tilt_deg"]


def test_case3_slewing_at_27_deg_s_rocks_the_base_about_a_c_and_c_d_and_hardly_at_18():
    runs, o = _case(3)
    assert PAPER["case3.speed_27"].holds(o["27.mean_speed_deg_s"]), o["27.mean_speed_deg_s"]
    assert PAPER["case3.speed_18"].holds(o["18.mean_speed_deg_s"]), o["18.mean_speed_deg_s"]
    for v in ("27", "18"):
        assert o[f"{v}.settled_start"] and not o[f"{v}.overturned"]
        assert 355.0 < o[f"{v}.turned_deg"] < 370.0, o[f"{v}.turned_deg"]
    for edge in ("ac", "cd"):
        band, ratio = PAPER[f"case3.rock_{edge}_27"], PAPER["case3.ratio_18_27"]
        rock27, rock18 = o[f"27.rock_{edge}_deg"], o[f"18.rock_{edge}_deg"]
        assert band.holds(rock27), f"rocking about {edge} at 27 deg/s: {rock27:.2f} deg vs {band}"
        assert ratio.holds(rock18 / rock27), f"about {edge}: {rock18:.3f} deg at 18 vs {rock27:.3f} at 27 deg/s"
    # about a-c while the boom is over the left side, about c-d while it is over the rear
    assert -120.0 < o["27.swing_at_peak_ac_deg"] < -30.0, o["27.swing_at_peak_ac_deg"]
    assert -60.0 < o["27.swing_at_peak_cd_deg"] < 60.0, o["27.swing_at_peak_cd_deg"]
    # the load swings out, more at the higher speed
    assert o["27.peak_radial_sway_deg"] > o["18.peak_radial_sway_deg"] > 2.0


def _bristle_yaw_deg(mu_s: float) -> float:
    """The carrier's yaw (deg) that the wheels' LuGre bristles take up before any wheel slides:
    their largest deflection mu_s / sigma_0 at the wheel nearest the swing axis."""
    m = reference()
    wheels = [s for s in m.supports if s.kind == "wheel"]
    r = min(math.hypot(s.position[0], s.position[1]) for s in wheels)
    return math.degrees(mu_s / wheels[0].friction.sigma_0 / r)


def test_case4_lower_wheel_friction_skids_the_carrier_more_with_the_same_tilt():
    """Low friction: a gross skid (1.95 deg with the 6.5 V lever on the 2.8 m track, a slide of
    12.5 cm of turn at the wheels, kept after the stop); high friction holds within its bristles
    (0.035 deg); medium between (1.07 deg)."""
    runs, o = _case(4)
    skid = [o[f"{v}.yaw_skid_deg"] for v in FRICTIONS]  # high, medium, low
    assert skid[0] < skid[1] < skid[2], skid
    # high friction holds: less yaw than its own bristles allow before a wheel slides (0.35 deg)
    assert skid[0] < _bristle_yaw_deg(FRICTIONS["high"][0]), skid
    # low friction slides: over 1 deg, many times its bristle deflection (0.03 deg), and the
    # heading stays turned after the stop (bristles would spring back)
    low_bristle = _bristle_yaw_deg(FRICTIONS["low"][0])
    assert skid[2] > 1.0 and skid[2] > 20.0 * low_bristle, (skid, low_bristle)
    assert abs(o["low.final_yaw_deg"]) > 1.0, o["low.final_yaw_deg"]
    assert skid[1] > 10.0 * _bristle_yaw_deg(FRICTIONS["medium"][0]), skid
    assert PAPER["case4.tilt_spread"].holds(o["tilt_spread"]), o["tilt_spread"]
    for v in FRICTIONS:
        assert o[f"{v}.settled_start"] and not o[f"{v}.overturned"]
        assert 175.0 < o[f"{v}.turned_deg"] < 190.0, o[f"{v}.turned_deg"]
    # the lever's speed lies between the paper's case-3 speeds, the same under every friction
    speeds = [o[f"{v}.swing_speed_deg_s"] for v in FRICTIONS]
    assert all(18.0 < x < 27.0 for x in speeds) and np.ptp(speeds) < 0.5, speeds
    # the lower the friction, the faster the carrier turns at the stop, and nearly all of its
    # turn comes at the stop: the start, over the rear, adds under a tenth of it
    rates = [o[f"{v}.peak_yaw_rate_deg_s"] for v in FRICTIONS]
    assert rates[0] < rates[1] < rates[2], rates
    for v in ("medium", "low"):
        assert abs(o[f"{v}.yaw_at_stop_deg"]) < 0.1 * o[f"{v}.yaw_skid_deg"], o
    # after the stop the hook's sway rocks the carrier sideways, most where it does not turn away
    rock = [o[f"{v}.roll_rock_after_stop_deg"] for v in FRICTIONS]
    assert rock[0] > rock[1] > rock[2] > 0.1, rock


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env["MPLBACKEND"] = "Agg"
    return env


@pytest.mark.slow
def test_cli_writes_figures_and_the_outcome_table(tmp_path):
    out = tmp_path / "cases"
    r = subprocess.run(
        [sys.executable, "-m", "crane_env.cases", "4", "--out", str(out)],
        cwd=ROOT,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    png = out / "fig16_case4_yaw_skid.png"
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = (out / "outcomes.md").read_text()
    assert "Case 4" in table and "yaw skid" in table
    assert (out / "case4.csv").stat().st_size > 0 and (out / "outcomes.json").is_file()
    h = subprocess.run(
        [sys.executable, "-m", "crane_env.cases", "--help"],
        cwd=ROOT,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert h.returncode == 0 and "--out" in h.stdout and "all" in h.stdout


@pytest.mark.slow
def test_importing_the_cases_does_not_import_matplotlib():
    code = "import sys, crane_env.cases; assert 'matplotlib' not in sys.modules, 'matplotlib imported'"
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr


# --------------------------------------------------------------------------- the cases read the model
def _swayed(sim, dq10: float, dq11: float) -> None:
    """The rope turned from plumb by dq10 in the luffing plane and dq11 out of it."""
    sim.rope_angles = sim.rope_angles + (dq10, dq11, 0.0)  # the simulator's rope chart


@pytest.mark.parametrize("swing", [0.0, 1.0, -135 * DEG, math.pi])
def test_simulator_sway_has_the_cases_signs_and_values_on_an_upright_crane(swing):
    """Simulator.sway's docstring: in-plane positive away from the swing axis, out-of-plane
    positive counter-clockwise seen from above; the cases' radial and tangential sway are the
    same on an upright carrier (the cases' comment that the simulator's sign is wrong was stale)."""
    sim = Simulator()
    for dq10, dq11 in ((0.1, 0.0), (0.0, 0.1), (-0.05, -0.07), (0.03, -0.2)):
        sim.reset(swing=swing, elevation=50 * DEG, telescope=13.0, rope=4.0, settle=False)
        tip0 = sim.boom_tip
        _swayed(sim, dq10, dq11)
        np.testing.assert_allclose(sim.sway, _sway(sim), atol=1e-12)
        a = sim.x[0:3]
        off = sim.hook_position - tip0
        radial = (tip0[:2] - a[:2]) / np.linalg.norm(tip0[:2] - a[:2])
        ccw = np.array([-radial[1], radial[0]])
        assert np.sign(sim.sway[0]) == np.sign(off[:2] @ radial) != 0.0 or dq10 == 0.0
        assert np.sign(sim.sway[1]) == np.sign(off[:2] @ ccw) != 0.0 or dq11 == 0.0
        assert sim.sway[0] == pytest.approx(dq10, abs=1e-12)


def test_the_cases_sway_reads_zero_for_a_plumb_rope_on_a_tilted_carrier():
    """Where the two part: on a tilted carrier Simulator.sway's out-of-plane component is
    measured against the (tilted) luff axis and reads its tilt for a plumb rope; the cases'
    world-horizontal sway reads zero, so the case outputs keep their own measure."""
    sim = Simulator()
    sim.reset(swing=90 * DEG, elevation=78 * DEG, telescope=12.0, rope=1.0, payload=1000.0, mode="wheels")
    # 18.3 mrad (1.05 deg) on the 2.8 m wheel track (model.WHEEL_HALF_TRACK; over 20 mrad on 2.5 m)
    assert sim.tilt > 0.015
    np.testing.assert_allclose(_sway(sim), 0.0, atol=1e-12)
    luff = sim.base_rotation @ np.array([0.0, 0.0, 1.0])  # not the luff axis itself: any tilted carrier
    assert abs(sim.sway[1]) > 1e-3 and abs(luff[2]) > 1e-3


def test_the_cases_read_the_crane_from_the_model():
    m = reference()
    sc = GroundFailureCase()
    assert sc.elevation == sc.elevation_on(m) == m.elevation_for_radius(sc.radius, sc.telescope)
    sim = start_case1(sc)
    assert sim.settled and sim.joints[1] - math.pi / 2 == pytest.approx(sc.elevation, abs=1e-12)
    lw = BoomLoweringCase()
    assert lw.ramp == lw.ramp_on(m) == pytest.approx(2 * math.pi * math.sqrt(lw.rope / m.g), rel=1e-15)
    slower = m.replace(gravity=m.gravity.__class__(g=9.0))
    assert lw.ramp_on(slower) > lw.ramp
    assert FRICTIONS is PAPER_FRICTION
    assert _labels(sim) == "".join(s.label for s in m.supports) == "abcdefgh"
    sups = tuple(s.__class__(**{**s.__dict__, "label": s.label + "1"}) for s in m.supports)
    with pytest.raises(ValueError, match="one-character"):
        _labels(Simulator(m.replace(supports=sups)))


def test_the_scan_cli_sets_a_cases_fields_and_refuses_ones_it_lacks(capsys):
    """``python -m crane_env.cases.scan case N --set FIELD=V,...`` (the calibration scans of
    docs/case-studies.md): each value runs the case with that field, the default value
    reproduces the case's own outcomes, and a field or value the scenario lacks is refused."""
    from crane_env.cases import scan

    rows = list(scan.case_rows(2, scan.parse_sets(2, ["lower_volts=4,7"])))
    ref = outcomes(2, run_all(2))  # lower_volts 4 V is the calibration
    assert [r["lower_volts"] for r in rows] == [4.0, 7.0]
    assert rows[0]["A.peak_tilt_deg"] == ref["A.peak_tilt_deg"] and rows[0]["B.peak_tilt_deg"] == ref["B.peak_tilt_deg"]
    assert rows[1]["A.peak_tilt_deg"] > rows[0]["A.peak_tilt_deg"] + 0.5  # a faster lowering raises the peak
    assert set(rows[0]) == {"lower_volts", "A.overturned", "A.peak_tilt_deg", "B.overturned", "B.peak_tilt_deg"}
    sets = scan.parse_sets(3, ["direction=-1", "rope=5.8,6"])
    assert sets == [("direction", [-1]), ("rope", [5.8, 6.0])] and type(sets[0][1][0]) is int
    assert scan.parse_sets(2, ["lever_ramp=1.2"]) == [("lever_ramp", [1.2])]  # an optional number
    bad_sets = (
        (3, ["nope=1"], "nope"),
        (3, ["rope"], "FIELD=V"),
        (3, ["rope=x"], "rope"),
        (3, ["direction=0.5"], "direction"),
        (3, ["volts=1"], "volts is not a number field"),
        (1, ["drive=x"], "drive is not a number field"),
        (1, ["duration=inf"], "GroundFailureCase.duration must be a finite number"),  # ran forever
        (1, ["duration=-1"], "GroundFailureCase.duration must be > 0"),
        (1, ["payload=nan"], "GroundFailureCase.payload must be a finite number"),
        (1, ["drop_tilt_deg=500"], "GroundFailureCase.drop_tilt_deg must be in"),
        (3, ["direction=2"], "SlewCase.direction must be"),
        (4, ["after=0"], "WheelFrictionCase.after must be > 0"),
    )
    for n, bad, word in bad_sets:
        with pytest.raises(ValueError, match=word):
            scan.parse_sets(n, bad)
    # the scenario's own levers and windows measure it: a longer ramp slews faster over the window
    ramp = [r["27.mean_speed_deg_s"] for r in scan.case_rows(3, [("lever_ramp", [1.3, 1.7])], keys=["27.mean*"])]
    cases = [SlewCase(lever_ramp=v) for v in (1.3, 1.7)]
    assert ramp == [outcomes(3, run_all(3, sc), sc)["27.mean_speed_deg_s"] for sc in cases]
    assert ramp != [outcomes(3, run_all(3, sc))["27.mean_speed_deg_s"] for sc in cases]  # the default's window
    with pytest.raises(SystemExit):
        scan.main(["case", "3", "--set", "nope=1"])
    assert "SlewCase has no field 'nope'" in capsys.readouterr().err
    # the geometry and elevation scans refuse what would raise a traceback inside the model
    for argv, says in (
        (["geometry", "--clearance", "nan"], "--clearance must be finite"),
        (["geometry", "--half-track", "-1"], "--half-track must be > 0 m"),
        (["geometry", "--volts", "inf"], "--volts must be finite"),
        (["elevation", "--deg", "nan"], "--deg must be finite"),
        (["elevation", "--deg", "100"], "elevation must be in"),  # the model's range, its own message
        (["case", "2", "--clearance", "0"], "--clearance must be > 0 m"),
    ):
        with pytest.raises(SystemExit) as exit_info:
            scan.main(argv)
        assert exit_info.value.code == 2 and says in capsys.readouterr().err, argv


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--payload", "nan"], "payload must be a finite number"),
        (["--payload", "-100"], "payload must be >= 0"),
        (["--failure-time", "-1"], "failure_time must be >= 0"),
        (["--drop-tilt", "500"], "drop_tilt_deg must be in"),
        (["--out", "/proc/x/demo"], "/proc/x"),
    ],
)
def test_the_demo_cli_refuses_bad_arguments(argv, message, capsys):
    """``python -m crane_env.demo``: a NaN or negative payload was 'corrected' to 0 kg with a
    note, a bad failure time or an unwritable folder a traceback."""
    from crane_env.cases.demo import main

    with pytest.raises(SystemExit) as exit_:
        main(["--duration", "1", *argv])
    assert exit_.value.code == 2 and message in capsys.readouterr().err
