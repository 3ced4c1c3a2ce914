"""Tip-over by ground failure under the loaded front-left outrigger (the paper's case study 1).

The crane stands on its four outriggers on rigid ground, boom slewed over the front-left
quadrant (towards outrigger a) so that the rear-right outrigger d carries nothing. At t = 4 s
the ground under a fails (Weibull curve, 0.4 m deep, scale 0.4 s). Two runs, both from the
same settled start with the ideal drive holding the joints:

  A. no action: the crane overturns;
  B. the load is dropped once the base tilt passes 15 degrees: the crane rolls back.

Writes DIR/tipover.png (base roll, pitch, yaw and the support forces of the four outriggers
and the front wheels over time for both runs, like the paper's Figures 10 and 12) and
DIR/tipover.csv (the time histories, one row per physics step and run), and prints a summary.

The default pose is 5,000 kg (the paper's payload) at a 12 m load radius (telescope 15.5 m,
rope 3 m). The paper's 14 m radius is beyond this model's static tipping limit at 5,000 kg
(the crane already tips at t = 0, before any failure; the limit there is about 4,650 kg), and at
14 m a settled start tips so fast that dropping the load at 15 degrees comes too late; at 12 m
both runs behave as in the paper. ``--payload`` and ``--radius`` change the pose; a payload the
crane cannot stand with is reduced in 250 kg steps until the start is settled (said in the
output; ``--allow-tipping-start`` keeps it).

The model has no contact between the boom and the ground (only the supports and the hook
touch it): an overturned crane ends with its boom through the ground plane, held by the hook
resting on the ground; the summary says so when the boom tip goes below ground.

Example::

    python -m crane_env.demo --out out/demo
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

SUPPORT_LABELS = ("a", "b", "c", "d", "e", "f", "g", "h")
#: a run counts as overturned when the final base tilt exceeds this (deg)
OVERTURNED_TILT_DEG = 30.0
#: a run with a drop counts as rolled back when its final tilt is below this (deg)
ROLLED_BACK_TILT_DEG = 5.0


@dataclass(frozen=True)
class Scenario:
    """Pose and ground of case study 1 (SI units; angles in rad unless named _deg)."""

    payload: float = 5000.0  # kg
    radius: float = 12.0  # m, load radius from the swing axis (1.51 + telescope cos(elevation))
    telescope: float = 15.5  # m, q9
    rope: float = 3.0  # m, q13
    swing_deg: float = -135.0  # q7: the boom points over the front-left quadrant
    failure_time: float = 4.0  # s, ground under outrigger a starts to fail
    drop_tilt_deg: float = 15.0  # drop the load once the tilt passes this
    duration: float = 12.0  # s

    @property
    def elevation(self) -> float:
        c = (self.radius - 1.51) / self.telescope
        if not -1.0 <= c <= 1.0:
            raise ValueError(f"radius {self.radius} m is out of reach with telescope {self.telescope} m")
        return math.acos(c)


@dataclass
class Run:
    """Time histories of one run (lists of floats; forces in N, angles in rad)."""

    name: str
    settled: bool = False
    status: int = 0
    drop_time: float | None = None
    t: list = field(default_factory=list)
    tilt: list = field(default_factory=list)
    rpy: list = field(default_factory=list)
    forces: list = field(default_factory=list)
    rope_tension: list = field(default_factory=list)
    payload: list = field(default_factory=list)
    margin: list = field(default_factory=list)
    rope_angles: list = field(default_factory=list)  # q10, q11
    heights: list = field(default_factory=list)  # hook and boom-tip heights above ground, m

    def record(self, sim) -> None:
        self.t.append(sim.t)
        self.tilt.append(sim.tilt)
        self.rpy.append(sim.base_rpy)
        self.forces.append(sim.support_forces)
        self.rope_tension.append(sim.rope_tension)
        self.payload.append(sim.payload)
        self.margin.append(sim.stability().margin)
        q = sim.q
        self.rope_angles.append((q[9], q[10]))
        self.heights.append((float(sim.hook_position[2]), float(sim.boom_tip[2])))

    # summary figures
    @property
    def peak_tilt_deg(self) -> float:
        return math.degrees(max(self.tilt))

    @property
    def final_tilt_deg(self) -> float:
        return math.degrees(self.tilt[-1])

    def time_tilt_passed(self, deg: float) -> float | None:
        lim = math.radians(deg)
        for t, a in zip(self.t, self.tilt):
            if a > lim:
                return t
        return None

    @property
    def overturned(self) -> bool:
        return self.final_tilt_deg > OVERTURNED_TILT_DEG

    def final_supports(self) -> str:
        f = self.forces[-1]
        return "".join(lab for lab, v in zip(SUPPORT_LABELS, f) if v > 0.0) or "-"


def _start(sc: Scenario):
    """A simulator reset to the scenario's settled start (ground under a failing at t_f)."""
    from crane_env.physics import Ground, Simulator

    grounds = [Ground()] * 8
    grounds[0] = Ground.failing(sc.failure_time)
    sim = Simulator()
    sim.reset(
        swing=math.radians(sc.swing_deg),
        elevation=sc.elevation,
        telescope=sc.telescope,
        rope=sc.rope,
        payload=sc.payload,
        grounds=grounds,
    )
    return sim


def standing_payload(sc: Scenario, step: float = 250.0) -> float:
    """The scenario's payload if the crane stands with it (``sim.settled``), else the largest
    multiple of ``step`` below it that does (kg): a start beyond the static tipping limit
    would tip before the ground fails."""
    m = sc.payload
    while m > 0.0:
        if _start(replace(sc, payload=m)).settled:
            return m
        m = step * (math.ceil(m / step) - 1)
    return 0.0


def simulate(sc: Scenario, drop: bool) -> Run:
    """One run of the scenario; ``drop``: release the load once the tilt passes the threshold."""
    sim = _start(sc)
    run = Run("drop_load" if drop else "no_action", settled=bool(sim.settled))
    run.record(sim)
    n = int(round(sc.duration / sim.dt))
    lim = math.radians(sc.drop_tilt_deg)
    for _ in range(n):
        # one physics step per call: the drop reacts within a step (1/600 s)
        status = sim.advance(sim.dt)
        if status != 0:
            run.status = status
            break
        if drop and run.drop_time is None and sim.tilt > lim:
            sim.drop_load()
            run.drop_time = sim.t
        run.record(sim)
    return run


def write_csv(path: Path, runs: list[Run]) -> None:
    head = ["run", "t_s", "tilt_deg", "roll_deg", "pitch_deg", "yaw_deg"]
    head += [f"F_{lab}_kN" for lab in SUPPORT_LABELS]
    head += ["rope_tension_kN", "payload_kg", "stability_margin_m", "q10_deg", "q11_deg", "hook_z_m", "boom_tip_z_m"]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(head)
        for r in runs:
            for i, t in enumerate(r.t):
                row = [r.name, f"{t:.4f}", f"{math.degrees(r.tilt[i]):.5f}"]
                row += [f"{math.degrees(a):.5f}" for a in r.rpy[i]]
                row += [f"{f / 1e3:.4f}" for f in r.forces[i]]
                row += [f"{r.rope_tension[i] / 1e3:.4f}", f"{r.payload[i]:.1f}", f"{r.margin[i]:.4f}"]
                row += [f"{math.degrees(a):.4f}" for a in r.rope_angles[i]]
                row += [f"{z:.4f}" for z in r.heights[i]]
                w.writerow(row)


def _force_ylim(runs: list[Run]) -> tuple[float, float]:
    """Upper limit of the force axes: impacts (the Kelvin-Voigt damper, c v, when a support
    lands) give short spikes of several MN; clip them so the quasi-static forces stay readable."""
    f = np.concatenate([np.asarray(r.forces)[:, :6].ravel() for r in runs]) / 1e3
    top = float(np.percentile(f, 99.5)) * 1.3
    return 0.0, max(top, 10.0)


def plot(path: Path, runs: list[Run], sc: Scenario) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    titles = {"no_action": "A: no action", "drop_load": f"B: load dropped at tilt > {sc.drop_tilt_deg:g} deg"}
    fig, axes = plt.subplots(2, len(runs), figsize=(6.5 * len(runs), 8.0), sharex=True, squeeze=False)
    ylo, yhi = _force_ylim(runs)
    colors = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")
    for col, r in enumerate(runs):
        t = np.asarray(r.t)
        rpy = np.degrees(np.asarray(r.rpy))
        ax = axes[0, col]
        for k, lab in enumerate(("roll", "pitch", "yaw")):
            ax.plot(t, rpy[:, k], label=lab)
        ax.set_ylabel("base Euler angle (deg)")
        ax.set_title(titles.get(r.name, r.name))
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=9)
        ax = axes[1, col]
        f = np.asarray(r.forces) / 1e3
        for k in range(6):
            kind = "outrigger" if k < 4 else "wheel"
            ax.plot(t, f[:, k], color=colors[k], label=f"{SUPPORT_LABELS[k]} ({kind})", lw=1.2)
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
            if r.drop_time is not None:
                a.axvline(r.drop_time, color="k", ls=":", lw=1.0)
        axes[0, col].text(
            sc.failure_time,
            0.02,
            " ground under a fails",
            transform=axes[0, col].get_xaxis_transform(),
            fontsize=8,
            color="0.3",
        )
        if r.drop_time is not None:
            axes[0, col].text(
                r.drop_time, 0.10, " load dropped", transform=axes[0, col].get_xaxis_transform(), fontsize=8
            )
    fig.suptitle(
        f"Ground failure under outrigger a: {sc.payload:g} kg at {sc.radius:g} m radius "
        f"(telescope {sc.telescope:g} m, rope {sc.rope:g} m, swing {sc.swing_deg:g} deg)"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def summary(runs: list[Run], sc: Scenario) -> str:
    lines = [
        f"scenario: payload {sc.payload:g} kg, load radius {sc.radius:g} m (telescope {sc.telescope:g} m, "
        f"elevation {math.degrees(sc.elevation):.1f} deg), rope {sc.rope:g} m, swing {sc.swing_deg:g} deg, "
        f"ground under outrigger a fails at {sc.failure_time:g} s, {sc.duration:g} s simulated"
    ]
    for r in runs:
        t10 = r.time_tilt_passed(10.0)
        parts = [
            f"{r.name}:",
            f"settled start {'yes' if r.settled else 'NO'},",
            f"overturned {'yes' if r.overturned else 'no'},",
            f"peak tilt {r.peak_tilt_deg:.1f} deg,",
            f"tilt passed 10 deg at {'never' if t10 is None else f'{t10:.2f} s'},",
            f"final tilt {r.final_tilt_deg:.1f} deg on supports {r.final_supports()}",
        ]
        if r.name == "drop_load":
            if r.drop_time is None:
                parts.append("(load never dropped)")
            else:
                rolled = r.final_tilt_deg < ROLLED_BACK_TILT_DEG
                parts.append(f"(load dropped at {r.drop_time:.2f} s; rolled back {'yes' if rolled else 'no'})")
        tip_z = min(h[1] for h in r.heights)
        if tip_z < 0.0:
            parts.append(f"[boom tip {-tip_z:.1f} m below ground: the model has no boom-ground contact]")
        if r.status != 0:
            parts.append(f"[simulation stopped: status {r.status}]")
        lines.append(" ".join(parts))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m crane_env.demo", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    d = Scenario()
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
    sc = Scenario(
        payload=args.payload,
        radius=args.radius,
        telescope=args.telescope,
        failure_time=args.failure_time,
        drop_tilt_deg=args.drop_tilt,
        duration=args.duration,
    )
    try:
        sc.elevation  # noqa: B018 (validates the reach)
    except ValueError as exc:
        ap.error(str(exc))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if not args.allow_tipping_start:
        m = standing_payload(sc)
        if m != sc.payload:
            print(
                f"note: with {sc.payload:g} kg the crane does not stand at this radius (beyond the static "
                f"tipping limit, it would tip before the ground fails); using {m:g} kg"
            )
            sc = replace(sc, payload=m)
    runs = [simulate(sc, drop=False)]
    if not args.no_drop:
        runs.append(simulate(sc, drop=True))
    t_sim = time.perf_counter() - t0
    write_csv(out / "tipover.csv", runs)
    plot(out / "tipover.png", runs, sc)
    print(summary(runs, sc))
    print(f"wrote {out / 'tipover.png'} and {out / 'tipover.csv'} (simulation {t_sim:.1f} s wall)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
