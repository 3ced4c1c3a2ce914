"""What the integrator's event solves are spent on, scheme by scheme, under RL's random levers.

An env's control step under random levers costs far more than its plain physics steps: the
contact events (a support lifting off or landing) and the hydraulic events (a port relief
opening or closing, a cavitation void opening or filling) split steps into substeps
(``crane_env/physics/integrator.py``). This script counts, for the default scheme and
``scheme="fast"`` (``crane_env.physics.fast_scheme``), what happens physically and what the
integrator solves for it, on the same env id, seed and levers (uniform in [-1, 1], new every
control step; the env reset when the crane tips past the tilt limit or the simulator fails):

- ``solves a control step``: physics steps, contact-event and hydraulic-event substep solves
  (``Simulator.event_counts``);
- ``support switches a control step``: a support's normal force turning on or off across a
  physics step, in all and for each support that switched (``a``-``h``, ``SUPPORT_LABELS``);
- ``chamber regime changes a control step``: a chamber's regime across a physics step
  (``hydraulics._regime``, the test the integrator's event detection makes: open port relief,
  P over ``Hydraulics.p_port_relief``; void, a cavitation void or P under ``p_vapour``; else
  smooth), in all;
- ``steps flagged as hydraulic events``: physics steps with hydraulic-event solves; ``of them
  with no regime change``: across which no chamber changed regime (the full step's predicted
  end pressures crossed a threshold that the substeps did not); ``of those, two solves``: the
  ones the located scheme resolved in its two half steps (it found no crossing in either);
- ``hydraulic-event solves in steps with no regime change (share)``.

The physics steps are taken one call each (``Simulator.control(volts, 1)``, the levers held
over the control step), not one call a control step as an env does: the same scheme and
physics, a trajectory equal to round-off (``Simulator.advance``), counted step by step. Figures
are counts, not times; run from the repository root::

    python benchmarks/bench_events.py [--control-steps 600] [--id CraneRecover-v1] [--seed 0]
    python benchmarks/bench_events.py --quick    # smoke test (20 control steps)
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import gymnasium as gym  # noqa: E402

import crane_env  # noqa: E402, F401  (registers the ids)
from crane_env.physics import state as L  # noqa: E402
from crane_env.physics.hydraulics import _regime  # noqa: E402
from crane_env.physics.model import SUPPORT_LABELS  # noqa: E402

SCHEMES = ("default", "fast")


def _regimes(sim) -> np.ndarray:
    """Each chamber's regime (8,): 0 smooth, 1 port relief open, 3 void (``hydraulics._regime``,
    the integrator's own test)."""
    hyd, x = sim.params.hyd, sim.x
    return np.array([_regime(hyd, x[L.IPCH + k], x[L.IVV + k]) for k in range(8)])


def count_events(env_id: str, scheme: str, control_steps: int, seed: int = 0) -> dict[str, float]:
    """The figures above for one scheme (a dict of name: value, per control step where so named)."""
    env = gym.make(env_id, scheme=scheme).unwrapped
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    sim = env.sim
    n_act = env.action_space.shape[0]
    switches: Counter = Counter()
    regime_changes = 0
    flagged = flagged_quiet = flagged_quiet_two = 0
    hyd_solves = hyd_solves_quiet = 0.0
    counts = np.zeros(4)
    resets = 0
    for _ in range(control_steps):
        volts = 10.0 * rng.uniform(-1.0, 1.0, n_act)[:4]
        for _ in range(env.frame_skip):
            on0 = sim.support_forces > 0.0
            reg0 = _regimes(sim)
            c0 = sim.event_counts
            sim.control(volts, 1)
            dc = sim.event_counts - c0
            counts += dc
            on1 = sim.support_forces > 0.0
            reg1 = _regimes(sim)
            for i in np.nonzero(on0 != on1)[0]:
                switches[SUPPORT_LABELS[int(i)]] += 1
            changed = int(np.count_nonzero(reg0 != reg1))
            regime_changes += changed
            if dc[3] > 0:
                flagged += 1
                hyd_solves += dc[3]
                if changed == 0:
                    flagged_quiet += 1
                    hyd_solves_quiet += dc[3]
                    flagged_quiet_two += int(dc[3] == 2)
            if sim.status != 0:
                break
        if sim.status != 0 or sim.tilt > env.tilt_limit:
            env.reset()
            resets += 1
    n = float(control_steps)
    out = {
        "physics steps a control step": counts[0] / n,
        "contact-event solves a control step": counts[2] / n,
        "hydraulic-event solves a control step": counts[3] / n,
        "support switches a control step": sum(switches.values()) / n,
    }
    for label, k in sorted(switches.items()):
        out[f"support {label} switches a control step"] = k / n
    out.update(
        {
            "chamber regime changes a control step": regime_changes / n,
            "steps flagged as hydraulic events": float(flagged),
            "steps flagged as hydraulic events, of them with no regime change": float(flagged_quiet),
            "steps flagged as hydraulic events, with no regime change, two solves": float(flagged_quiet_two),
            "hydraulic-event solves in steps with no regime change (share)": hyd_solves_quiet / max(hyd_solves, 1.0),
            "resets": float(resets),
        }
    )
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="20 control steps (smoke test; figures meaningless)")
    ap.add_argument("--control-steps", type=int, default=None, help="control steps per scheme (default 600)")
    ap.add_argument("--id", default="CraneRecover-v1", help="env id (default CraneRecover-v1)")
    ap.add_argument("--seed", type=int, default=0, help="the env's and the levers' seed (default 0)")
    args = ap.parse_args(argv)
    steps = (20 if args.quick else 600) if args.control_steps is None else args.control_steps
    if steps < 1:
        ap.error(f"--control-steps must be >= 1, got {steps}")
    for scheme in SCHEMES:
        for name, v in count_events(args.id, scheme, steps, args.seed).items():
            digits = 3 if ("control step" in name or "share" in name) else 0
            print(f"{scheme}: {name}: {v:.{digits}f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
