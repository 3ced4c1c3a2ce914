"""The paper's figures and bands (:data:`PAPER`), the measured outcomes (:func:`outcomes`), the
comparison table (:func:`comparison`) and the calibration helpers of :mod:`crane_env.cases.scenarios`
(moved here unchanged; every name stays importable from :mod:`crane_env.cases.scenarios`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from crane_env.cases.scenarios import (
    BEFORE_WINDOW_S,
    CASES,
    FINAL_WINDOW_S,
    FRICTIONS,
    OVERTURNED_TILT_DEG,
    TIP_EDGE_TILT_DEG,
    GroundFailureCase,
    Run,
    SlewCase,
    run_case3,
)


# --------------------------------------------------------------------------- paper bands
@dataclass(frozen=True)
class PaperFigure:
    """One outcome the paper reports, and the band ours must fall in (stated once, here)."""

    paper: str  # the paper's wording
    lo: float
    hi: float
    unit: str
    why: str  # why this band

    def holds(self, value: float) -> bool:
        return self.lo <= value <= self.hi

    @property
    def band_text(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        if self.lo == 0.0:
            return f"<= {self.hi:.3g}{unit}"
        return f"[{self.lo:.3g}, {self.hi:.3g}]{unit}"


#: The paper's reported outcomes ("Simulation Studies") and the accepted bands. Bands are not to
#: be widened to make an outcome pass: an outcome outside its band is reported as not reproduced.
PAPER: dict[str, PaperFigure] = {
    "case2.tip_elevation": PaperFigure(
        "lowered to about 31 deg, at which the crane starts to tip",
        29.0,
        33.0,
        "deg",
        "'about 31': +-2 deg (the boom length q9 is calibrated to this angle)",
    ),
    "case2.peak_tilt_A": PaperFigure(
        "the machine tilts about 5.5 deg (boom raised again)",
        5.5 * 0.7,
        5.5 * 1.3,
        "deg",
        "'about 5.5': +-30 % of the paper's figure",
    ),
    "case2.peak_tilt_B": PaperFigure(
        "less than 4 deg (boom stopped)",
        0.0,
        4.0,
        "deg",
        "the paper's own bound",
    ),
    "case3.speed_27": PaperFigure(
        "slewing at 27 deg/s",
        26.5,
        27.5,
        "deg/s",
        "the calibrated lever gives the paper's speed within 0.5 deg/s",
    ),
    "case3.speed_18": PaperFigure(
        "slewing at 18 deg/s",
        17.5,
        18.5,
        "deg/s",
        "the calibrated lever gives the paper's speed within 0.5 deg/s",
    ),
    "case3.rock_ac_27": PaperFigure(
        "rocks approximately 1 deg about edge a-c at 27 deg/s",
        0.5,
        2.0,
        "deg",
        "'approximately 1': within a factor of 2 (a lift-off angle is a threshold effect)",
    ),
    "case3.rock_cd_27": PaperFigure(
        "about 2 deg about edge c-d at 27 deg/s",
        1.0,
        4.0,
        "deg",
        "'about 2': within a factor of 2 (as above)",
    ),
    "case3.ratio_18_27": PaperFigure(
        "at 18 deg/s it hardly lifts",
        0.0,
        1.0 / 3.0,
        "",
        "rocking at 18 deg/s below a third of that at 27 deg/s, about each edge",
    ),
    "case4.tilt_spread": PaperFigure(
        "base angles almost the same for all three frictions",
        0.0,
        0.10,
        "",
        "peak tilts differ by under 10 % of the largest",
    ),
}


# --------------------------------------------------------------------------- outcomes
def _deg(x) -> float:
    return float(np.degrees(x))


def mean_swing_speed(run: Run, sc: SlewCase | None = None) -> float:
    """Mean slewing speed (deg/s, magnitude) while the lever is fully open (case 3)."""
    sc = sc or SlewCase()
    t0 = sc.lever_ramp + 0.5
    t1 = run.events.get("lever_close", run.t[-1])
    m = run.window(t0, t1)
    if m.sum() < 2:
        return float("nan")
    q7 = run.joints[m, 0]
    return abs(_deg(q7[-1] - q7[0]) / (run.t[m][-1] - run.t[m][0]))


def _tip_edge_from_deg(run: Run, sc: GroundFailureCase, edge: str) -> float:
    """Case 1: the tilt (deg) at the first record after the failure at which only the supports
    of the tipping edge ``edge`` carry any load (nan if they never carry alone)."""
    if edge == "-":
        return float("nan")
    for i in np.flatnonzero(run.t >= sc.failure_time):
        if set(run.loaded_at(int(i))) == set(edge):
            return _deg(run.tilt[i])
    return float("nan")


def _regains_tilt_deg(run: Run, sc: GroundFailureCase, k: int) -> float:
    """Case 1: the tilt (deg) at which support ``k`` (0: the outrigger a over the failing
    ground), unloaded after the failure, first carries load again: the pad reaching the bottom
    of the failed ground (nan if it does not)."""
    after = run.t >= sc.failure_time
    f = run.forces[:, k]
    off = np.flatnonzero(after & (f <= 0.0))
    if off.size == 0:
        return float("nan")
    back = np.flatnonzero((np.arange(len(f)) > off[0]) & (f > 0.0))
    return _deg(run.tilt[back[0]]) if back.size else float("nan")


def outcomes(n: int, runs: dict[str, Run], scenario=None) -> dict:
    """The measured outcomes of case ``n`` from its runs (one per variant): a flat dict of
    named numbers (degrees, seconds, kN) and strings (support sets)."""
    sc = scenario or CASES[n]()
    o: dict = {}
    if n == 1:
        for v, r in runs.items():
            o[f"{v}.settled_start"] = r.settled
            o[f"{v}.supports_before"] = r.carrying(r.window(sc.failure_time - BEFORE_WINDOW_S, sc.failure_time))
            o[f"{v}.supports_after"] = r.carrying(r.window(r.t[-1] - FINAL_WINDOW_S, r.t[-1] + 1))
            i5 = int(np.argmax(r.tilt > math.radians(TIP_EDGE_TILT_DEG)))
            o[f"{v}.tip_edge"] = r.loaded_at(i5) if r.tilt[i5] > math.radians(TIP_EDGE_TILT_DEG) else "-"
            o[f"{v}.peak_tilt_deg"] = _deg(r.tilt.max())
            o[f"{v}.final_tilt_deg"] = _deg(r.tilt[-1])
            o[f"{v}.overturned"] = bool(o[f"{v}.final_tilt_deg"] > OVERTURNED_TILT_DEG)
            t15 = (
                r.t[np.argmax(r.tilt > math.radians(sc.drop_tilt_deg))]
                if r.tilt.max() > math.radians(sc.drop_tilt_deg)
                else float("nan")
            )
            o[f"{v}.time_tilt_15_s"] = float(t15)
            o[f"{v}.boom_tip_min_z_m"] = float(r.tip[:, 2].min())
            o[f"{v}.tip_edge_from_deg"] = _tip_edge_from_deg(r, sc, o[f"{v}.tip_edge"])
            o[f"{v}.pad_a_regains_tilt_deg"] = _regains_tilt_deg(r, sc, 0)
            final = r.window(r.t[-1] - FINAL_WINDOW_S, r.t[-1] + 1)
            for lab, f in zip(r.labels, r.forces[final].mean(axis=0), strict=True):
                o[f"{v}.final_force_kN_{lab}"] = float(f) / 1e3
        o["B.drop_time_s"] = float(runs["B"].events.get("drop", float("nan"))) if "B" in runs else float("nan")
        if "B" in runs:
            r = runs["B"]
            m = r.t >= o["B.drop_time_s"]
            rope = np.unwrap(r.rope_angles[m], axis=0) if m.any() else np.full((1, 2), np.nan)
            o["B.q10_range_deg"] = _deg(np.ptp(rope[:, 0]))  # the paper's Figure 11: sway after the drop
            o["B.q11_range_deg"] = _deg(np.ptp(rope[:, 1]))
    elif n == 2:
        for v, r in runs.items():
            o[f"{v}.settled_start"] = r.settled
            o[f"{v}.tip_start_s"] = float(r.events.get("tip_start", float("nan")))
            o[f"{v}.tip_start_elevation_deg"] = _deg(r.events.get("tip_start_elevation", float("nan")))
            o[f"{v}.peak_tilt_deg"] = _deg(r.tilt.max())
            o[f"{v}.final_tilt_deg"] = _deg(r.tilt[-1])
            o[f"{v}.final_elevation_deg"] = _deg(r.elevation[-1])
            o[f"{v}.supports_after"] = r.carrying(r.window(r.t[-1] - FINAL_WINDOW_S, r.t[-1] + 1))
            o[f"{v}.overturned"] = bool(o[f"{v}.final_tilt_deg"] > OVERTURNED_TILT_DEG)
            late = r.t >= o[f"{v}.tip_start_s"] + 4.0  # after the first swing of the base
            o[f"{v}.late_tilt_min_deg"] = _deg(r.tilt[late].min()) if late.any() else float("nan")
            o[f"{v}.late_tilt_max_deg"] = _deg(r.tilt[late].max()) if late.any() else float("nan")
    elif n == 3:
        for v, r in runs.items():
            o[f"{v}.settled_start"] = r.settled
            o[f"{v}.mean_speed_deg_s"] = mean_swing_speed(r, sc)
            o[f"{v}.turned_deg"] = abs(_deg(r.joints[-1, 0] - r.joints[0, 0]))
            o[f"{v}.rock_ac_deg"] = max(0.0, -_deg(r.rpy[:, 0].min()))
            o[f"{v}.rock_cd_deg"] = max(0.0, -_deg(r.rpy[:, 1].min()))
            o[f"{v}.rock_bd_deg"] = max(0.0, _deg(r.rpy[:, 0].max()))
            o[f"{v}.peak_tilt_deg"] = _deg(r.tilt.max())
            o[f"{v}.peak_radial_sway_deg"] = _deg(r.sway[:, 0].max())
            o[f"{v}.peak_tangential_sway_deg"] = _deg(np.abs(r.sway[:, 1]).max())
            o[f"{v}.overturned"] = bool(_deg(r.tilt[-1]) > OVERTURNED_TILT_DEG)
            for edge, col in (("ac", 0), ("cd", 1)):  # where the boom points at the peak (deg, q7)
                i = int(np.argmin(r.rpy[:, col]))
                o[f"{v}.swing_at_peak_{edge}_deg"] = float((_deg(r.joints[i, 0]) + 180.0) % 360.0 - 180.0)
    elif n == 4:
        for v, r in runs.items():
            yaw = np.unwrap(r.rpy[:, 2]) - r.rpy[0, 2]
            o[f"{v}.settled_start"] = r.settled
            o[f"{v}.peak_tilt_deg"] = _deg(r.tilt.max())
            o[f"{v}.peak_roll_deg"] = _deg(np.abs(r.rpy[:, 0]).max())
            o[f"{v}.yaw_skid_deg"] = _deg(np.abs(yaw).max())
            o[f"{v}.final_yaw_deg"] = _deg(yaw[-1])
            o[f"{v}.base_shift_mm"] = float(1e3 * np.hypot(*(r.base[-1, :2] - r.base[0, :2])))
            o[f"{v}.turned_deg"] = abs(_deg(r.joints[-1, 0] - r.joints[0, 0]))
            o[f"{v}.overturned"] = bool(_deg(r.tilt[-1]) > OVERTURNED_TILT_DEG)
            t_stop = r.events.get("stop", float("nan"))
            lever = r.window(1.0, t_stop)  # the lever open, after the first second's spin-up
            o[f"{v}.swing_speed_deg_s"] = (
                abs(_deg(r.joints[lever, 0][-1] - r.joints[lever, 0][0]) / (r.t[lever][-1] - r.t[lever][0]))
                if lever.sum() >= 2
                else float("nan")
            )
            o[f"{v}.peak_yaw_rate_deg_s"] = _deg(np.abs(np.gradient(yaw, r.t)).max())
            i_stop = int(np.searchsorted(r.t, t_stop)) if math.isfinite(t_stop) else len(r.t) - 1
            o[f"{v}.yaw_at_stop_deg"] = _deg(yaw[min(i_stop, len(r.t) - 1)])
            late = r.t >= t_stop + 1.0  # the hook's sway rocking the carrier sideways after the stop
            o[f"{v}.roll_rock_after_stop_deg"] = 0.5 * _deg(np.ptp(r.rpy[late, 0])) if late.any() else float("nan")
        tilts = [o[f"{v}.peak_tilt_deg"] for v in runs]
        o["tilt_spread"] = (max(tilts) - min(tilts)) / max(tilts)
    else:
        raise ValueError(f"case must be 1-4, got {n!r}")
    return o


# --------------------------------------------------------------------------- the comparison table
@dataclass(frozen=True)
class Row:
    """One line of the paper-versus-ours table."""

    outcome: str
    paper: str
    ours: str
    reproduced: bool | None  # None: reported, not judged against a band
    band: str = ""


def _fmt(x: float, nd: int = 1) -> str:
    return "nan" if not np.isfinite(x) else f"{x:.{nd}f}"


def _band_row(label: str, band, value: float, digits: int | None = None) -> Row:
    """A table row for one outcome in degrees checked against its band."""
    text = (_fmt(value) if digits is None else _fmt(value, digits)) + " deg"
    return Row(label, band.paper, text, band.holds(value), band.band_text)


def comparison(n: int, o: dict) -> list[Row]:
    """Rows (paper, ours, band, reproduced?) of case ``n`` from its outcomes ``o``."""
    P = PAPER
    rows: list[Row] = []
    if n == 1:
        rows += [
            Row(
                "supports before the failure",
                "a, b, c (d and the wheels carry nothing)",
                o["A.supports_before"],
                o["A.supports_before"] == "abc",
            ),
            Row(
                "A (no action): overturns",
                "completely overturned",
                "yes" if o["A.overturned"] else "no",
                o["A.overturned"],
            ),
            Row(
                "A: tipping edge",
                "e-c",
                ", ".join(o["A.tip_edge"]) + f" carry at {TIP_EDGE_TILT_DEG:g} deg tilt",
                o["A.tip_edge"] == "ce",
            ),
            Row("A: final tilt", "overturned", _fmt(o["A.final_tilt_deg"]) + " deg", None),
            Row("B: load dropped at", "t ~ 7 s (tilt 15 deg)", _fmt(o["B.drop_time_s"], 2) + " s", None),
            Row(
                "B (drop at 15 deg): overturns",
                "no, rolls back",
                "yes" if o["B.overturned"] else "no",
                not o["B.overturned"],
            ),
            Row("B: supports at rest", "e, f, b, c", o["B.supports_after"], o["B.supports_after"] == "bcef"),
            Row("B: final tilt", "regains stability", _fmt(o["B.final_tilt_deg"]) + " deg", None),
        ]
    elif n == 2:
        bA, bB = P["case2.peak_tilt_A"], P["case2.peak_tilt_B"]
        rows += [
            Row(
                "starts to tip at boom angle",
                P["case2.tip_elevation"].paper,
                _fmt(o["A.tip_start_elevation_deg"]) + " deg",
                P["case2.tip_elevation"].holds(o["A.tip_start_elevation_deg"]),
                P["case2.tip_elevation"].band_text,
            ),
            _band_row("A (boom raised again): peak tilt", bA, o["A.peak_tilt_deg"], digits=2),
            _band_row("B (boom stopped): peak tilt", bB, o["B.peak_tilt_deg"], digits=2),
            Row(
                "peak tilt A above B",
                "yes (5.5 vs < 4)",
                "yes" if o["A.peak_tilt_deg"] > o["B.peak_tilt_deg"] else "no",
                o["A.peak_tilt_deg"] > o["B.peak_tilt_deg"],
            ),
            Row(
                "afterwards (from 4 s after the reaction)",
                "(not stated)",
                f"A: {_fmt(o['A.late_tilt_min_deg'])} - {_fmt(o['A.late_tilt_max_deg'])} deg, upright; "
                f"B: rocks on the front wheels, "
                f"{_fmt(o['B.late_tilt_min_deg'])} - {_fmt(o['B.late_tilt_max_deg'])} deg",
                None,
            ),
        ]
    elif n == 3:
        bac, bcd, br = P["case3.rock_ac_27"], P["case3.rock_cd_27"], P["case3.ratio_18_27"]
        rac = o["18.rock_ac_deg"] / max(o["27.rock_ac_deg"], 1e-12)
        rcd = o["18.rock_cd_deg"] / max(o["27.rock_cd_deg"], 1e-12)
        rows += [
            Row(
                "mean slewing speeds",
                "27 and 18 deg/s",
                f"{_fmt(o['27.mean_speed_deg_s'], 2)} and {_fmt(o['18.mean_speed_deg_s'], 2)} deg/s",
                P["case3.speed_27"].holds(o["27.mean_speed_deg_s"])
                and P["case3.speed_18"].holds(o["18.mean_speed_deg_s"]),
                f"{P['case3.speed_27'].band_text}; {P['case3.speed_18'].band_text}",
            ),
            _band_row("27 deg/s: rocking about a-c", bac, o["27.rock_ac_deg"], digits=2),
            _band_row("27 deg/s: rocking about c-d", bcd, o["27.rock_cd_deg"], digits=2),
            Row(
                "18 deg/s: rocking about a-c / c-d",
                br.paper,
                f"{_fmt(o['18.rock_ac_deg'], 2)} / {_fmt(o['18.rock_cd_deg'], 2)} deg",
                None,
            ),
            Row("ratio 18 / 27 about a-c", "< 1/3 (hardly lifts)", _fmt(rac, 2), br.holds(rac), br.band_text),
            Row("ratio 18 / 27 about c-d", "< 1/3 (hardly lifts)", _fmt(rcd, 2), br.holds(rcd), br.band_text),
            Row(
                "load swings out (peak radial sway 27 / 18)",
                "unfavourable load oscillations",
                f"{_fmt(o['27.peak_radial_sway_deg'])} / {_fmt(o['18.peak_radial_sway_deg'])} deg",
                None,
            ),
        ]
    elif n == 4:
        bt = P["case4.tilt_spread"]
        skids = [o[f"{v}.yaw_skid_deg"] for v in FRICTIONS]
        rows += [
            Row(
                "peak tilt high / medium / low",
                "almost the same",
                " / ".join(_fmt(o[f"{v}.peak_tilt_deg"], 3) for v in FRICTIONS) + " deg",
                None,
            ),
            Row(
                "spread of the peak tilts",
                bt.paper,
                f"{o['tilt_spread']:.4f}",
                bt.holds(o["tilt_spread"]),
                bt.band_text,
            ),
            Row(
                "yaw skid high / medium / low",
                "the lower the friction, the more it skids",
                " / ".join(_fmt(s, 3) for s in skids) + " deg",
                bool(skids[0] < skids[1] < skids[2]),
                "strictly increasing",
            ),
            Row(
                "size of the skid",
                "(no number given; Fig. 16)",
                f"{_fmt(skids[2], 3)} deg at low friction",
                None,
            ),
            Row(
                "stands through the slew",
                "yes",
                "yes" if not any(o[f"{v}.overturned"] for v in FRICTIONS) else "no",
                not any(o[f"{v}.overturned"] for v in FRICTIONS),
            ),
        ]
    return rows


# --------------------------------------------------------------------------- calibration helpers
def calibrate_swing_volts(
    speed: float, sc: SlewCase | None = None, lo: float = 4.0, hi: float = 10.0, iters: int = 14
) -> tuple[float, float]:
    """Bisection on the lever voltage for a mean slewing speed of ``speed`` deg/s in case 3's
    pose (as tests/test_hydraulics.py does); returns (volts, measured speed)."""
    sc = sc or SlewCase()
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        r = run_case3(f"{speed:g}", sc, volts=mid)
        v = mean_swing_speed(r, sc)
        # an overturn spoils the speed measure: count it as too fast
        if v > speed or np.degrees(r.tilt.max()) > OVERTURNED_TILT_DEG:
            hi = mid
        else:
            lo = mid
    volts = 0.5 * (lo + hi)
    return volts, mean_swing_speed(run_case3(f"{speed:g}", sc, volts=volts), sc)
