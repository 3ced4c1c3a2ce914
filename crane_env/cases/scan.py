"""Scans behind the reference crane's assumed wheel geometry and the cases' calibrations.

``python -m crane_env.cases.scan geometry [--clearance M ...] [--half-track M ...] [--cases 2 4] [--volts V ...]``
    case 2's peak tilts (raising A, stopping B) and case 4's yaw skid and peak tilt at the three
    frictions, for each wheel clearance and half-track of the reference crane
    (``crane_env.physics.model.WHEEL_CLEARANCE``, ``WHEEL_HALF_TRACK``; the scan sets them in
    turn and puts them back), ``--volts`` case 4's swing lever instead of the calibrated one;
``python -m crane_env.cases.scan elevation [--deg D ...]``
    case 3's rocking about a-c and c-d at 27 and 18 deg/s against the boom elevation.
``python -m crane_env.cases.scan case N --set FIELD=V[,V ...] [--clearance M] [--half-track M] [--keys K ...]``
    case N (1-4) with fields of its scenario (``GroundFailureCase``, ``BoomLoweringCase``,
    ``SlewCase``, ``WheelFrictionCase``) set to each value in turn (every combination of the
    ``--set`` lists), on the reference crane or the given wheel geometry; it prints the fields
    and the outcomes named by ``--keys`` (shell patterns over ``outcomes``' keys, default the
    case's peaks and overturns), e.g. ``case 2 --set lower_volts=4,5,6,7 --clearance 0.03``.

Each line is printed as it is measured. Sequential on purpose: a case takes about 1 s warm (a
case-2 pair: ``time python -m crane_env.cases.scan geometry --cases 2 --clearance 0.03``, 2.4 s
with the import, 2026-12-24).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import fnmatch
import itertools
import math
import sys

from crane_env.cases import scenarios
from crane_env.cases.scenarios import (
    FRICTIONS,
    BoomLoweringCase,
    GroundFailureCase,
    SlewCase,
    WheelFrictionCase,
    outcomes,
    run_all,
)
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
            o = outcomes(4, run_all(4, case4), case4)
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
    o = outcomes(3, run_all(3, sc), sc)
    row = {"elevation_deg": elevation_deg}
    for v in ("27", "18"):
        row[f"{v}_speed"] = o[f"{v}.mean_speed_deg_s"]
        row[f"{v}_ac"] = o[f"{v}.rock_ac_deg"]
        row[f"{v}_cd"] = o[f"{v}.rock_cd_deg"]
        row[f"{v}_overturned"] = o[f"{v}.overturned"]
    return row


#: each case's scenario and the outcomes ``case`` prints by default
CASES = {
    1: (GroundFailureCase, ["*.overturned", "*.peak_tilt_deg", "B.drop_time_s"]),
    2: (BoomLoweringCase, ["*.overturned", "*.peak_tilt_deg"]),
    3: (SlewCase, ["*.mean_speed_deg_s", "*.rock_ac_deg", "*.rock_cd_deg", "*.overturned"]),
    4: (WheelFrictionCase, ["*.yaw_skid_deg", "*.peak_tilt_deg", "*.overturned"]),
}


def parse_sets(n: int, sets: list[str]) -> list[tuple[str, list]]:
    """``FIELD=V[,V ...]`` of case n's scenario into (field, values of the field's type); a
    field the scenario lacks or a value that is not of its type is a ValueError naming it."""
    kind = CASES[n][0]
    default = kind()
    names = [f.name for f in dataclasses.fields(kind)]
    out = []
    for item in sets:
        name, eq, values = item.partition("=")
        if not eq or not values:
            raise ValueError(f"--set takes FIELD=V[,V ...], got {item!r}")
        if name not in names:
            raise ValueError(f"{kind.__name__} has no field {name!r} (it has {', '.join(names)})")
        # a number field (float, int, or float | None at a number); no other kind is scanned
        d = getattr(default, name)
        if d is None:  # an optional number (BoomLoweringCase.lever_ramp: None = its own default)
            d = 0.0
        if isinstance(d, bool) or not isinstance(d, (int, float)):
            raise ValueError(f"{name} is not a number field ({type(d).__name__}); the scan sets numbers only")
        conv = int if isinstance(d, int) else float
        try:
            vals = [conv(v) for v in values.split(",")]
        except ValueError:
            raise ValueError(f"{name} takes {conv.__name__} values, got {values!r}") from None
        for v in vals:
            try:
                kind(**{name: v})
            except (TypeError, ValueError) as e:
                raise ValueError(f"{name}={v!r}: {e}") from None
        out.append((name, vals))
    return out


def case_rows(n: int, sets: list[tuple[str, list]], keys=None, clearance=None, half_track=None):
    """One row per combination of the ``sets`` values: the fields, then the outcomes of case n
    whose keys match ``keys`` (shell patterns; default ``CASES[n][1]``), in ``outcomes``' order."""
    kind, default = CASES[n]
    pats = keys or default
    names = [name for name, _ in sets]
    for values in itertools.product(*(v for _, v in sets)):
        fields = dict(zip(names, values, strict=True))
        sc = kind(**fields)
        with wheel_geometry(clearance, half_track):
            o = outcomes(n, run_all(n, sc), sc)  # measured with the scenario's own windows and levers
        yield {**fields, **{k: v for k, v in o.items() if any(fnmatch.fnmatchcase(k, p) for p in pats)}}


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
    c = sub.add_parser("case", help="one case with fields of its scenario set to each of the values")
    c.add_argument("n", type=int, choices=sorted(CASES))
    c.add_argument("--set", action="append", default=[], metavar="FIELD=V[,V ...]", help="a field and its values")
    c.add_argument("--keys", nargs="+", default=None, help="outcomes to print (shell patterns)")
    c.add_argument("--clearance", type=float, default=None, help="m (default: the reference crane's)")
    c.add_argument("--half-track", type=float, default=None, help="m (default: the reference crane's)")
    a = p.parse_args(argv)
    for name in ("clearance", "half_track", "volts", "deg"):
        v = getattr(a, name, None)
        values = [] if v is None else (v if isinstance(v, list) else [v])
        if not all(math.isfinite(x) for x in values):
            p.error(f"--{name.replace('_', '-')} must be finite numbers, got {values}")
        if name in ("clearance", "half_track") and not all(x > 0.0 for x in values):
            p.error(f"--{name.replace('_', '-')} must be > 0 m, got {values}")
    try:
        _run(p, a)
    except ValueError as e:  # a value the model or the case refuses: the message names the field
        p.error(str(e))
    return 0


def _run(p: argparse.ArgumentParser, a: argparse.Namespace) -> None:
    if a.what == "case":
        try:
            sets = parse_sets(a.n, a.set)
        except ValueError as e:
            p.error(str(e))
        for row in case_rows(a.n, sets, a.keys, a.clearance, a.half_track):
            print(_fmt(row), flush=True)
    elif a.what == "geometry":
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


if __name__ == "__main__":
    sys.exit(main())
