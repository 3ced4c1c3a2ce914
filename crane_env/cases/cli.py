"""``python -m crane_env.cases {1,2,3,4,all} [--out DIR]``: run the paper's case studies, write
figures analogous to its Figures 10-16, a table of the measured outcomes next to the paper's
(``outcomes.md``, ``outcomes.json``) and the time histories (``case<n>.csv``) into DIR
(default ``out/cases``).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from crane_env.cases.scenarios import CASES, TITLES, Row, Run, comparison, outcomes, run_all


def write_csv(path: Path, runs: dict[str, Run]) -> Path:
    """Time histories of every variant of one case, one row per record (0.01 s)."""
    head = [
        "variant",
        "t_s",
        "tilt_deg",
        "roll_deg",
        "pitch_deg",
        "yaw_deg",
        "q4_deg",
        "q5_deg",
        "q6_deg",
        "q10_deg",
        "q11_deg",
        "sway_radial_deg",
        "sway_tangential_deg",
    ]
    head += [f"F_{lab}_kN" for lab in next(iter(runs.values())).labels]
    head += [
        "q7_deg",
        "elevation_deg",
        "q9_m",
        "q13_m",
        "hook_x_m",
        "hook_y_m",
        "hook_z_m",
        "u_swing_V",
        "u_boom_V",
        "payload_kg",
    ]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(head)
        for v, r in runs.items():
            deg = np.degrees
            cols = np.column_stack(
                [
                    r.t,
                    deg(r.tilt),
                    deg(r.rpy),
                    deg(r.q_base),
                    deg(r.rope_angles),
                    deg(r.sway),
                    r.forces / 1e3,
                    deg(r.joints[:, 0]),
                    deg(r.elevation),
                    r.joints[:, 2],
                    r.joints[:, 3],
                    r.hook,
                    r.volts[:, :2],
                    r.payload,
                ]
            )
            for row in cols:
                w.writerow([v] + [f"{x:.5g}" for x in row])
    return path


def _mark(ok: bool | None) -> str:
    return {True: "yes", False: "**no**", None: "-"}[ok]


def table_markdown(n: int, rows: list[Row]) -> str:
    lines = [
        f"### Case {n}: {TITLES[n]}",
        "",
        "| outcome | paper | ours | band | reproduced |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(f"| {r.outcome} | {r.paper} | {r.ours} | {r.band} | {_mark(r.reproduced)} |")
    return "\n".join(lines) + "\n"


def _jsonable(o: dict) -> dict:
    def conv(v):
        if isinstance(v, (bool, str)) or v is None:
            return v
        v = float(v)
        return v if math.isfinite(v) else None

    return {k: conv(v) for k, v in o.items()}


def run(cases: list[int], out: Path, figures: bool = True) -> dict:
    """Run ``cases``; write figures, CSVs and the tables into ``out``. Returns the outcomes."""
    out.mkdir(parents=True, exist_ok=True)
    results, tables, timings = {}, [], {}
    for n in cases:
        t0 = time.perf_counter()
        runs = run_all(n)
        timings[n] = time.perf_counter() - t0
        o = outcomes(n, runs)
        rows = comparison(n, o)
        results[n] = {"outcomes": _jsonable(o), "rows": [r.__dict__ for r in rows], "scenario": CASES[n]().__dict__}
        tables.append(table_markdown(n, rows))
        write_csv(out / f"case{n}.csv", runs)
        if figures:
            from crane_env.cases.figures import write_figures

            for p in write_figures(n, runs, out):
                print(f"wrote {p}")
        print(table_markdown(n, rows))
        print(f"(case {n}: simulated in {timings[n]:.1f} s wall)\n")
    (out / "outcomes.md").write_text("# Case studies: the paper's outcomes and ours\n\n" + "\n".join(tables))
    (out / "outcomes.json").write_text(json.dumps({str(k): v for k, v in results.items()}, indent=1, default=str))
    print(f"wrote {out / 'outcomes.md'}, {out / 'outcomes.json'} and the time histories case<n>.csv")
    return results


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m crane_env.cases", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("case", choices=["1", "2", "3", "4", "all"], help="which case study (or all)")
    ap.add_argument("--out", default="out/cases", help="output folder (default: out/cases)")
    ap.add_argument("--no-figures", action="store_true", help="skip the figures (tables and CSVs only)")
    args = ap.parse_args(argv)
    cases = [1, 2, 3, 4] if args.case == "all" else [int(args.case)]
    try:
        Path(args.out).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        ap.error(f"--out {args.out!r}: {exc.strerror or exc}")
    run(cases, Path(args.out), figures=not args.no_figures)
    return 0


if __name__ == "__main__":
    sys.exit(main())
