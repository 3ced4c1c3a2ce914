"""Scans behind the reference crane's assumed wheel geometry and the cases' calibrations.

``python -m crane_env.cases.scan geometry [--clearance M ...] [--half-track M ...] [--cases 2 4] [--volts V ...]``
    case 2's peak tilts (raising A, stopping B) and case 4's yaw skid and peak tilt at the three
    frictions, for each wheel clearance and half-track of the reference crane
    (``crane_env.physics.model.WHEEL_CLEARANCE``, ``WHEEL_HALF_TRACK``; the scan sets them in
    turn and puts them back), ``--volts`` case 4's swing lever instead of the calibrated one;
``python -m crane_env.cases.scan elevation [--deg D ...]``
    case 3's rocking about a-c and c-d at 27 and 18 deg/s against the boom elevation.

Each line is printed as it is measured. Sequential on purpose: a case-2 pair takes some 20 s.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import sys

from crane_env.cases import scenarios
from crane_env.cases.scenarios import FRICTIONS, SlewCase, WheelFrictionCase, outcomes, run_all
from crane_env.physics import model as _model


@contextlib.contextmanager
def wheel_geometry(clearance: float | None = None, half_track: float | None = None):
    """The reference crane (``reference()``) built with another wheel clearance (m) and/or
    half-track (m) inside the block; the module values come back afterwards."""
    old = _model.WHEEL_CLEARANCE, _model.WHEEL_HALF_TRACK
    try:
        if clearance is not None:
            _model.WHEEL_CLEARANCE = clearance
        if half_track is not None:
            _model.WHEEL_HALF_TRACK = half_track
        scenarios._reference.cache_clear()
        yield _model.reference()
    finally:
        _model.WHEEL_CLEARANCE, _model.WHEEL_HALF_TRACK = old
        scenarios._reference.cache_clear()


def geometry_row(clearance: float, half_track: float, cases=(2, 4), case4=None) -> dict:
    """Case 2's and case 4's outcomes that the wheel geometry decides, on the reference crane
    with ``clearance`` and ``half_track`` (``case4``: another ``WheelFrictionCase``)."""
    row = {"clearance_m": clearance, "half_track_m": half_track}
    with wheel_geometry(clearance, half_track):
        if 2 in cases:
            o = outcomes(2, run_all(2))
            row.update(
                tip_deg=o["A.tip_start_elevation_deg"],
                raise_A_deg=o["A.peak_tilt_deg"],
                stop_B_deg=o["B.peak_tilt_deg"],
                A_overturned=o["A.overturned"],
                B_overturned=o["B.overturned"],
            )
        if 4 in cases:
            o = outcomes(4, run_all(4, case4))
            for v in FRICTIONS:
                row[f"skid_{v}_deg"] = o[f"{v}.yaw_skid_deg"]
                row[f"tilt_{v}_deg"] = o[f"{v}.peak_tilt_deg"]
                row[f"{v}_overturned"] = o[f"{v}.overturned"]
            row["tilt_spread"] = o["tilt_spread"]
    return row


def elevation_row(elevation_deg: float, sc: SlewCase | None = None) -> dict:
    """Case 3's rocking (deg) at 27 and 18 deg/s with the boom at ``elevation_deg``, the
    calibrated levers kept."""
    sc = dataclasses.replace(sc or SlewCase(), elevation_deg=elevation_deg)
    o = outcomes(3, run_all(3, sc))
    row = {"elevation_deg": elevation_deg}
    for v in ("27", "18"):
        row[f"{v}_speed"] = o[f"{v}.mean_speed_deg_s"]
        row[f"{v}_ac"] = o[f"{v}.rock_ac_deg"]
        row[f"{v}_cd"] = o[f"{v}.rock_cd_deg"]
        row[f"{v}_overturned"] = o[f"{v}.overturned"]
    return row


def _fmt(row: dict) -> str:
    out = []
    for k, v in row.items():
        out.append(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}")
    return " ".join(out)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m crane_env.cases.scan", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="what", required=True)
    g = sub.add_parser("geometry", help="case 2 and 4 outcomes vs the wheel clearance and half-track")
    g.add_argument("--clearance", type=float, nargs="+", default=[0.02, 0.03, 0.04, 0.05], help="m")
    g.add_argument("--half-track", type=float, nargs="+", default=[_model.WHEEL_HALF_TRACK], help="m")
    g.add_argument("--cases", type=int, nargs="+", default=[2, 4], choices=[2, 4])
    g.add_argument("--volts", type=float, nargs="+", default=None, help="case 4's swing lever, V (default: calibrated)")
    e = sub.add_parser("elevation", help="case 3's rocking vs the boom elevation")
    e.add_argument("--deg", type=float, nargs="+", default=[68.0, 68.5, 68.8, 69.0, 69.2, 69.5, 70.0, 70.5])
    a = p.parse_args(argv)
    if a.what == "geometry":
        levers = a.volts if a.volts is not None and 4 in a.cases else [None]
        for w in a.half_track:
            for c in a.clearance:
                for v in levers:
                    sc4 = None if v is None else dataclasses.replace(WheelFrictionCase(), volts=v)
                    row = geometry_row(c, w, tuple(a.cases), sc4)
                    if v is not None:
                        row = {"volts": v, **row}
                    print(_fmt(row), flush=True)
    else:
        for d in a.deg:
            print(_fmt(elevation_row(d)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
