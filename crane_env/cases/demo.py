"""Tip-over by ground failure under the loaded front-left outrigger: case study 1 in the demo's
pose (``python -m crane_env.demo``, an alias of this module).

The crane stands on its four outriggers on rigid ground, boom slewed over the front-left
quadrant (towards outrigger a) so that the rear-right outrigger d carries nothing. At t = 4 s
the ground under a fails (Weibull curve, 0.4 m deep, scale 0.4 s). Two runs, both from the
same settled start with the ideal drive holding the joints:

  A. no action: the crane overturns;
  B. the load is dropped once the base tilt passes 15 degrees: the crane rolls back.

This is case study 1 (:class:`~crane_env.cases.scenarios.GroundFailureCase`, run by
:func:`~crane_env.cases.scenarios.run_case1`) with another pose and drive (:data:`DEMO`): a
longer boom (telescope 15.5 m) at a 12 m load radius, the ideal drive instead of the hydraulic
one, 12 s, every physics step recorded. The paper's 14 m radius is beyond this model's static
tipping limit at 5,000 kg (the crane already tips at t = 0, before any failure; the limit
there is about 4,650 kg), and at 14 m a settled start tips so fast that dropping the load at
15 degrees comes too late; at 12 m both runs behave as in the paper. ``--payload`` and
``--radius`` change the pose; a payload the crane cannot stand with is reduced in 250 kg steps
until the start is settled (said in the output; ``--allow-tipping-start`` keeps it).

Writes DIR/tipover.png (base roll, pitch, yaw and the support forces of the four outriggers
and the front wheels over time for both runs, like the paper's Figures 10 and 12) and
DIR/tipover.csv (the time histories, one row per physics step and run), and prints a summary.

The boom head has a ground contact (``CraneModel.tip_contact``), as do the supports and the
hook: an overturned crane ends with its boom lying on the ground; the summary says when the
boom head touched it and with what peak force.

Example::

    python -m crane_env.demo --out out/demo
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from crane_env.cases.scenarios import (
    OVERTURNED_TILT_DEG,
    ROLLED_BACK_TILT_DEG,
    GroundFailureCase,
    Run,
    run_case1,
    start_case1,
)

#: the demo's variant of case 1 (the other fields are case 1's: 5 t, 3 m rope, swing -135 deg,
#: the ground under a failing at 4 s, 0.4 m deep, the drop at 15 deg)
DEMO = GroundFailureCase(telescope=15.5, radius=12.0, duration=12.0, drive="ideal", record_dt=None)
#: the runs' names in the outputs, by case 1's variants
NAMES = {"A": "no_action", "B": "drop_load"}


def standing_payload(sc: GroundFailureCase, step: float = 250.0) -> float:
    """The scenario's payload if the crane stands with it (``sim.settled``), else the largest
    multiple of ``step`` below it that does (kg): a start beyond the static tipping limit
    would tip before the ground fails."""
    m = sc.payload
    while m > 0.0:
        if start_case1(replace(sc, payload=m)).settled:
            return m
        m = step * (math.ceil(m / step) - 1)
    return 0.0


def simulate(sc: GroundFailureCase, drop: bool) -> Run:
    """One run of the scenario (case 1's variant "B" with ``drop``, else "A")."""
    return run_case1("B" if drop else "A", sc)


def _time_tilt_passed(r: Run, deg: float) -> float | None:
    above = r.tilt > math.radians(deg)
    return float(r.t[np.argmax(above)]) if above.any() else None


def write_csv(path: Path, runs: dict[str, Run]) -> None:
    """The time histories of the runs, one row per record."""
    labels = next(iter(runs.values())).labels
    head = ["run", "t_s", "tilt_deg", "roll_deg", "pitch_deg", "yaw_deg"]
    head += [f"F_{lab}_kN" for lab in labels]
    head += ["rope_tension_kN", "payload_kg", "stability_margin_m", "q10_deg", "q11_deg", "hook_z_m", "boom_tip_z_m"]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(head)
        for v, r in runs.items():
            for i, t in enumerate(r.t):
                row = [NAMES[v], f"{t:.4f}", f"{math.degrees(r.tilt[i]):.5f}"]
                row += [f"{math.degrees(a):.5f}" for a in r.rpy[i]]
                row += [f"{f / 1e3:.4f}" for f in r.forces[i]]
                row += [f"{r.rope_tension[i] / 1e3:.4f}", f"{r.payload[i]:.1f}", f"{r.margin[i]:.4f}"]
                row += [f"{math.degrees(a):.4f}" for a in r.rope_angles[i]]
                row += [f"{r.hook[i, 2]:.4f}", f"{r.tip[i, 2]:.4f}"]
                w.writerow(row)


def _force_ylim(runs: dict[str, Run]) -> tuple[float, float]:
    """Upper limit of the force axes: impacts (the Kelvin-Voigt damper, c v, when a support
    lands) give short spikes of several MN; clip them so the quasi-static forces stay readable."""
    f = np.concatenate([r.forces[:, :6].ravel() for r in runs.values()]) / 1e3
    top = float(np.percentile(f, 99.5)) * 1.3
    return 0.0, max(top, 10.0)


def plot(path: Path, runs: dict[str, Run], sc: GroundFailureCase) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    titles = {"A": "A: no action", "B": f"B: load dropped at tilt > {sc.drop_tilt_deg:g} deg"}
    fig, axes = plt.subplots(2, len(runs), figsize=(6.5 * len(runs), 8.0), sharex=True, squeeze=False)
    ylo, yhi = _force_ylim(runs)
    colors = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")
    for col, (v, r) in enumerate(runs.items()):
        rpy = np.degrees(r.rpy)
        drop = r.events.get("drop")
        ax = axes[0, col]
        for k, lab in enumerate(("roll", "pitch", "yaw")):
            ax.plot(r.t, rpy[:, k], label=lab)
        ax.set_ylabel("base Euler angle (deg)")
        ax.set_title(titles[v])
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=9)
        ax = axes[1, col]
        f = r.forces / 1e3
        for k in range(6):
            kind = "outrigger" if k < 4 else "wheel"
            ax.plot(r.t, f[:, k], color=colors[k], label=f"{r.labels[k]} ({kind})", lw=1.2)
        peak = float(f[:, :6].max())
        if peak > yhi:
            ax.text(
                0.01,
                0.97,
                f"impact peaks up to {peak:.0f} kN clipped",
                transform=ax.transAxes,
                va="top",
                fontsize=8,
                color="0.3",
            )
        ax.set_ylim(ylo, yhi)
        ax.set_ylabel("support force (kN)")
        ax.set_xlabel("time (s)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8, ncol=2)
        for a in axes[:, col]:
            a.axvline(sc.failure_time, color="0.4", ls="--", lw=0.8)
            if drop is not None:
                a.axvline(drop, color="k", ls=":", lw=1.0)
        axes[0, col].text(
            sc.failure_time,
            0.02,
            " ground under a fails",
            transform=axes[0, col].get_xaxis_transform(),
            fontsize=8,
            color="0.3",
        )
        if drop is not None:
            axes[0, col].text(drop, 0.10, " load dropped", transform=axes[0, col].get_xaxis_transform(), fontsize=8)
    fig.suptitle(
        f"Ground failure under outrigger a: {sc.payload:g} kg at {sc.radius:g} m radius "
        f"(telescope {sc.telescope:g} m, rope {sc.rope:g} m, swing {sc.swing_deg:g} deg)"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def summary(runs: dict[str, Run], sc: GroundFailureCase) -> str:
    lines = [
        f"scenario: payload {sc.payload:g} kg, load radius {sc.radius:g} m (telescope {sc.telescope:g} m, "
        f"elevation {math.degrees(sc.elevation):.1f} deg), rope {sc.rope:g} m, swing {sc.swing_deg:g} deg, "
        f"ground under outrigger a fails at {sc.failure_time:g} s, {sc.duration:g} s simulated"
    ]
    for v, r in runs.items():
        t10 = _time_tilt_passed(r, 10.0)
        final = math.degrees(r.tilt[-1])
        parts = [
            f"{NAMES[v]}:",
            f"settled start {'yes' if r.settled else 'NO'},",
            f"overturned {'yes' if final > OVERTURNED_TILT_DEG else 'no'},",
            f"peak tilt {math.degrees(r.tilt.max()):.1f} deg,",
            f"tilt passed 10 deg at {'never' if t10 is None else f'{t10:.2f} s'},",
            f"final tilt {final:.1f} deg on supports {r.loaded_at(-1) or '-'}",
        ]
        if v == "B":
            drop = r.events.get("drop")
            if drop is None:
                parts.append("(load never dropped)")
            else:
                rolled = final < ROLLED_BACK_TILT_DEG
                parts.append(f"(load dropped at {drop:.2f} s; rolled back {'yes' if rolled else 'no'})")
        if r.tip_force.max() > 0.0:
            i = int(np.argmax(r.tip_force > 0.0))
            parts.append(f"[boom head on the ground from {r.t[i]:.2f} s, up to {r.tip_force.max() / 1e3:.0f} kN]")
        if r.status != 0:
            parts.append(f"[simulation stopped: status {r.status}]")
        lines.append(" ".join(parts))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m crane_env.demo", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    d = DEMO
    ap.add_argument("--out", default="out/demo", help="output folder (default: out/demo)")
    ap.add_argument("--no-drop", action="store_true", help="only the no-action run")
    ap.add_argument("--duration", type=float, default=d.duration, help=f"simulated seconds (default {d.duration:g})")
    ap.add_argument("--payload", type=float, default=d.payload, help=f"payload, kg (default {d.payload:g})")
    ap.add_argument("--radius", type=float, default=d.radius, help=f"load radius, m (default {d.radius:g})")
    ap.add_argument("--telescope", type=float, default=d.telescope, help=f"telescope q9, m (default {d.telescope:g})")
    ap.add_argument(
        "--failure-time",
        type=float,
        default=d.failure_time,
        help=f"ground failure under a, s (default {d.failure_time:g})",
    )
    ap.add_argument(
        "--drop-tilt",
        type=float,
        default=d.drop_tilt_deg,
        help=f"drop the load above this tilt, deg (default {d.drop_tilt_deg:g})",
    )
    ap.add_argument(
        "--allow-tipping-start",
        action="store_true",
        help="keep the payload even when the crane cannot stand with it (by default it is reduced in "
        "250 kg steps until the start is settled)",
    )
    args = ap.parse_args(argv)
    if not (math.isfinite(args.duration) and args.duration > 0):
        ap.error("--duration must be > 0")
    try:
        sc = replace(
            DEMO,
            payload=args.payload,
            radius=args.radius,
            telescope=args.telescope,
            failure_time=args.failure_time,
            drop_tilt_deg=args.drop_tilt,
            duration=args.duration,
        )
        sc.elevation  # noqa: B018 (validates the reach)
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
    except (ValueError, OSError) as exc:
        ap.error(str(exc))
    t0 = time.perf_counter()
    if not args.allow_tipping_start:
        try:
            m = standing_payload(sc)
        except ValueError as exc:  # a payload beyond the model's range
            ap.error(f"--payload: {exc}")
        if m != sc.payload:
            print(
                f"note: with {sc.payload:g} kg the crane does not stand at this radius (beyond the static "
                f"tipping limit, it would tip before the ground fails); using {m:g} kg"
            )
            sc = replace(sc, payload=m)
    runs = {"A": simulate(sc, drop=False)}
    if not args.no_drop:
        runs["B"] = simulate(sc, drop=True)
    t_sim = time.perf_counter() - t0
    write_csv(out / "tipover.csv", runs)
    plot(out / "tipover.png", runs, sc)
    print(summary(runs, sc))
    print(f"wrote {out / 'tipover.png'} and {out / 'tipover.csv'} (simulation {t_sim:.1f} s wall)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
