"""Smoke tests of the two command-line scripts, run through subprocess as a user would (slow),
and the demo in-process (quick).

- ``python -m crane_env.demo``: exits 0 and writes a non-empty PNG and CSV; it is case study 1
  (``crane_env.cases``) in another pose;
- ``python benchmarks/bench_sim.py --quick``: exits 0 and prints its figures as ``name: value``
  (format only: the speed of the machine running the tests is never asserted).
"""

from __future__ import annotations

import csv
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env["MPLBACKEND"] = "Agg"
    return env


def _run(cmd: list[str], timeout: float) -> subprocess.CompletedProcess:
    """``cmd`` from the repository root with the package on the path, its output captured."""
    return subprocess.run(cmd, cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=timeout)


@pytest.mark.slow
def test_demo_writes_png_and_csv(tmp_path):
    out = tmp_path / "demo"
    r = _run([sys.executable, "-m", "crane_env.demo", "--out", str(out), "--duration", "5"], timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    png, csv_path = out / "tipover.png", out / "tipover.csv"
    assert png.is_file() and png.stat().st_size > 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert csv_path.is_file() and csv_path.stat().st_size > 0
    with csv_path.open() as fh:
        rows = list(csv.DictReader(fh))
    assert {row["run"] for row in rows} == {"no_action", "drop_load"}
    for key in ("t_s", "roll_deg", "pitch_deg", "yaw_deg", "F_a_kN", "F_e_kN"):
        float(rows[-1][key])
    assert "no_action:" in r.stdout and "drop_load:" in r.stdout
    assert re.search(r"overturned (yes|no)", r.stdout)
    assert "peak tilt" in r.stdout and "tilt passed 10 deg" in r.stdout


@pytest.mark.slow
def test_demo_help():
    r = _run([sys.executable, "-m", "crane_env.demo", "--help"], timeout=60)
    assert r.returncode == 0
    assert "--no-drop" in r.stdout and "--duration" in r.stdout and "--out" in r.stdout


def test_bench_sims_runs_do_what_its_docstring_says(benchmark_script):
    """bench_sim's tip-over overturns (60 deg about 3 s after the failure) and its swing rocks the
    base by about a degree, not more: the figures its docstring gives for the runs it times."""
    from crane_env.physics import Simulator

    b = benchmark_script("bench_sim")
    pose, swing_pose = b._poses()
    b.POSE.update(pose)
    b.SWING_POSE.update(swing_pose)
    facts = b.motion_facts(Simulator(), 6.0, 13.3)
    assert 2.5 < facts["fall"] < 3.5 and 0.8 < facts["peak"] < 2.0, facts


@pytest.mark.slow
def test_bench_quick_output_format(tmp_path):
    js = tmp_path / "bench.json"
    r = _run([sys.executable, str(ROOT / "benchmarks" / "bench_sim.py"), "--quick", "--json", str(js)], timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    lines = r.stdout.splitlines()
    number = r"[0-9]+(\.[0-9]+)?"
    for pattern in (
        rf"^real-time factor \(mechanical, settled\): {number}$",
        rf"^real-time factor \(mechanical, tip-over\): {number}$",
        rf"^real-time factor \(mechanical, swing\): {number}$",
        rf"^real-time factor \(full, lift\): {number}$",
        rf"^real-time factor \(full, tip-over\): {number}$",
        rf"^compile time \(cold cache\): {number}$",
        rf"^compile time \(warm cache\): {number}$",
        rf"^time per step, advance \(compiled loop\) \(us\): {number}$",
        rf"^static payload limit, compliant, outriggers \(ms per call\): {number}$",
    ):
        assert any(re.match(pattern, ln) for ln in lines), f"no line matching {pattern!r} in:\n{r.stdout}"
    for ln in lines:
        assert re.match(r"^[^:]+: \S.*$", ln), f"not 'name: value': {ln!r}"
    figures = json.loads(js.read_text())
    assert isinstance(figures["real-time factor (mechanical, settled)"], float)
    assert isinstance(figures["compile time (cold cache)"], float)


def test_demo_is_case_1_in_its_own_pose(tmp_path, capsys):
    """The demo's runs are case 1's (run_case1 on the DEMO scenario), its outputs as before."""
    from crane_env.cases.demo import DEMO
    from crane_env.cases.scenarios import GroundFailureCase, run_case1
    from crane_env.demo import main, simulate

    assert isinstance(DEMO, GroundFailureCase) and DEMO.drive == "ideal" and DEMO.record_dt is None
    assert (DEMO.telescope, DEMO.radius) == (15.5, 12.0)
    short = GroundFailureCase(**{**DEMO.__dict__, "duration": 0.5, "failure_time": 0.2})
    a, b = simulate(short, drop=False), run_case1("A", short)
    np.testing.assert_array_equal(a.tilt, b.tilt)
    assert len(a.t) == round(0.5 / (1 / 600)) + 1  # every physics step recorded
    out = tmp_path / "demo"
    assert main(["--out", str(out), "--duration", "1", "--no-drop"]) == 0
    text = capsys.readouterr().out
    assert "no_action:" in text and "drop_load:" not in text and "overturned no" in text
    with (out / "tipover.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 601 and {r["run"] for r in rows} == {"no_action"}
    assert [k for k in rows[0] if k.startswith("F_")] == [f"F_{lab}_kN" for lab in "abcdefgh"]
    assert (out / "tipover.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_mcnemar_exact_matches_the_binomial_tail(benchmark_script):
    m = benchmark_script("compare_episodes")
    assert m.mcnemar_exact(0, 0) == 1.0 and m.mcnemar_exact(5, 5) == 1.0
    assert m.mcnemar_exact(10, 3) == pytest.approx(2 * (1 + 13 + 78 + 286) / 2**13)
    assert m.mcnemar_exact(3, 10) == m.mcnemar_exact(10, 3)
    assert m.mcnemar_exact(0, 6) == pytest.approx(2 / 2**6)
    with pytest.raises(ValueError):
        m.mcnemar_exact(-1, 2)


def test_compare_episodes_pairs_the_seeds_both_files_hold(tmp_path, capsys, benchmark_script):
    m = benchmark_script("compare_episodes")
    head = "policy,seed,overturned,success\n"
    a = tmp_path / "a.csv"
    b = tmp_path / "b.csv"
    # a loses seed 1, b loses seeds 1-3; seed 9 is only in b (left out)
    a.write_text(head + "".join(f"run:x,{s},{s == 1},True\n" for s in range(5)))
    b.write_text(head + "".join(f"g,{s},{1 <= s <= 3},False\n" for s in (*range(5), 9)) + "h,0,True,True\n")
    assert m.main([str(a), f"{b}:g"]) == 0
    out = capsys.readouterr().out
    assert "scenarios: 5" in out and "overturned in run:x only: 0" in out and "overturned in g only: 2" in out
    assert f"exact McNemar p (two-sided): {m.mcnemar_exact(0, 2):.4g}" in out
    assert m.main([f"{a}:run:x", f"{b}:g", "--column", "success"]) == 0
    assert "success in run:x only: 5" in capsys.readouterr().out
    assert m.main([str(a), str(b)]) == 2  # b holds two policies: name one
    assert m.main([f"{a},{a}", f"{b}:g"]) == 2  # pooled files must not share seeds
    assert "share seeds" in capsys.readouterr().err
    assert m.main([str(a), f"{b}:g", "--column", "seed"]) == 2  # not a boolean: it counted all false
    assert "not a boolean outcome" in capsys.readouterr().err
    other = tmp_path / "other.csv"
    other.write_text("name,value\nx,1\n")
    assert m.main([str(other), f"{b}:g"]) == 2
    assert "not an episodes.csv" in capsys.readouterr().err


def test_the_goals_interval_arithmetic_and_the_where_filter(tmp_path, capsys, benchmark_script):
    """most_below: the most events whose Wilson interval lies wholly below another's (issue 14's
    non-overlapping intervals), checked against the intervals themselves; --where counts only
    the episodes where a second column is true too."""
    from agents.evaluation import wilson

    m = benchmark_script("compare_episodes")
    for k, n in ((20, 2000), (17, 2000), (26, 2000), (40, 200), (5, 200), (0, 50)):
        j = m.most_below(k, n)
        low = wilson(k, n)[0]
        if j >= 0:
            assert wilson(j, n)[1] < low
        assert wilson(j + 1, n)[1] >= low  # one more overlaps (or j + 1 = 0 already does)
    assert (m.most_below(20, 2000), m.most_below(17, 2000), m.most_below(5, 200)) == (5, 4, -1)
    with pytest.raises(ValueError):
        m.most_below(3, 2)
    head = "policy,seed,overturned,ground_failed\n"
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    # a overturns seeds 0-3, of which 2 and 3 after a failure; b overturns 2 and 5, both after one
    a.write_text(head + "".join(f"x,{s},{s < 4},{s in (2, 3, 5)}\n" for s in range(8)))
    b.write_text(head + "".join(f"y,{s},{s in (2, 5)},{s in (2, 3, 5)}\n" for s in range(8)))
    assert m.main([str(a), str(b), "--where", "ground_failed"]) == 0
    out = capsys.readouterr().out
    assert "overturned with ground_failed (x): 2" in out and "overturned with ground_failed (y): 2" in out
    assert "overturned with ground_failed in x only: 1" in out and "overturned with ground_failed in y only: 1" in out
    assert "overturned (x), % and 95 % Wilson interval" not in out
    assert m.main([str(a), str(b)]) == 0
    out = capsys.readouterr().out
    lo, hi = wilson(4, 8)
    assert f"overturned (x), % and 95 % Wilson interval: 50 [{100 * lo:.3g}, {100 * hi:.3g}]" in out
    assert m.main([str(a), str(b), "--where", "nope"]) == 2
    assert "no column 'nope'" in capsys.readouterr().err
    assert m.main([str(a), str(b), "--column", "nope"]) == 2


def test_the_check_scripts_read_their_seeds_from_an_episodes_file_or_say_what_is_wrong(
    tmp_path, capsys, benchmark_script
):
    """compare_episodes.overturned_seeds, which check_lift_path.py and check_lift_failures.py
    read their --overturned seeds with; and their error lines (not tracebacks) for an unknown
    policy, a missing file and a file that is not an episodes.csv, before any run."""
    m = benchmark_script("compare_episodes")
    e = tmp_path / "episodes.csv"
    e.write_text("policy,seed,overturned,ground_failed\nlift,5,True,False\nlift,6,1,1\nlift,7,False,True\nx,8,1,1\n")
    assert m.overturned_seeds(str(e), "lift") == [5, 6]
    assert m.overturned_seeds(str(e), "lift", ground_failed=True) == [6]
    with pytest.raises(ValueError, match="no policy 'y'"):
        m.overturned_seeds(str(e), "y")
    no_failed = tmp_path / "n.csv"
    no_failed.write_text("policy,seed,overturned\nlift,5,True\n")
    with pytest.raises(ValueError, match="no ground_failed column"):
        m.overturned_seeds(str(no_failed), "lift", ground_failed=True)
    other = tmp_path / "other.csv"
    other.write_text("name,value\nx,1\n")
    for name in ("check_lift_path", "check_lift_failures"):
        script = benchmark_script(name)
        for argv, says in (
            (["--policy", "nonesuch", "20078"], "--policy: unknown policy 'nonesuch'"),
            (["--policy", "lift", "--overturned", str(tmp_path / "none.csv")], "--overturned: [Errno 2]"),
            (["--policy", "lift", "--overturned", str(other)], "not an episodes.csv"),
            (["--policy", "lift", "--", "-3"], "seeds must be >= 0"),
        ):
            with pytest.raises(SystemExit) as exit_info:
                script.main(argv)
            assert exit_info.value.code == 2 and says in capsys.readouterr().err, (name, argv)


def test_bench_quarter_power_times_both_forms_and_counts_the_bits_they_differ_in(capsys, benchmark_script):
    """benchmarks/bench_quarter_power.py: the orifice's s**0.25 against sqrt(sqrt(s)) on the
    model's arguments; they differ in the last bit only, for a share of the arguments."""
    m = benchmark_script("bench_quarter_power")
    assert m.main(["--n", "200000", "--repeats", "2"]) == 0
    out = dict(line.split(": ", 1) for line in capsys.readouterr().out.splitlines())
    assert {"pow(s, 0.25) (ns a call)", "sqrt(sqrt(s)) (ns a call)", "pow / sqrt(sqrt) time"} <= set(out)
    assert 1.0 < float(out["arguments where they differ (%)"]) < 50.0
    assert out["largest difference (units in the last place)"] == "1"
    s = m.arguments(1000)
    assert s.min() >= 4.0e8 and s.max() <= 1.6e15 + 4.0e8  # P_LAMINAR^2 .. (40 MPa)^2 + P_LAMINAR^2


@pytest.mark.slow
def test_bench_moonshot_times_the_env_workload_and_counts_its_events(tmp_path):
    """benchmarks/bench_moonshot.py --no-accuracy: each route is timed on the env's random actions
    too, and the event counts per control step are those of its step (60 physics steps of 1/600 s
    in the 0.1 s control step, 30 of 1/300 s), the same in every repeat (the same steps replayed);
    a route that changes the model beyond its drive (``loc``, the located contact events) too."""
    script = str(ROOT / "benchmarks" / "bench_moonshot.py")
    js = tmp_path / "moon.json"
    args = ["--no-accuracy", "--routes", "paper,loc", "--dts", "1/300", "--repeats", "2", "--env-steps", "30"]
    r = _run([sys.executable, script, *args, "--json", str(js)], timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "RTF CraneRecover-v1, random actions | ratio |" in r.stdout
    counts = dict(re.findall(r"^  (paper 1/\d+): (physics steps .*)$", r.stdout, re.M))
    counts |= dict(re.findall(r"^  (loc 1/\d+): (physics steps .*)$", r.stdout, re.M))
    assert set(counts) == {"paper 1/300", "paper 1/600", "loc 1/300"}, r.stdout
    assert counts["paper 1/300"].startswith("physics steps 30.0,")
    assert counts["loc 1/300"].startswith("physics steps 30.0,")
    assert counts["paper 1/600"].startswith("physics steps 60.0,")
    row, loc = json.loads(js.read_text())["rows"]
    assert loc["route"] == "loc" and len(loc["rtf_env"]) == 2
    assert len(row["rtf_env"]) == 2 and all(v > 0 for v in row["rtf_env"])
    assert row["env_counts_per_step"]["physics steps"] == 30.0
    assert row["env_counts_per_step"]["contact-event substeps"] >= 0.0


def test_profile_physics_writes_a_perf_map_that_names_the_compiled_physics(tmp_path):
    """benchmarks/profile_physics.py --map-only: the perf map of numba's compiled functions
    names the physics step at an address (perf itself is not needed for this part)."""
    script = str(ROOT / "benchmarks" / "profile_physics.py")
    r = _run([sys.executable, script, "--map-only", "--seconds", "1"], timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    m = re.search(r"perf map: (\S+) \((\d+) symbols\)", r.stdout)
    assert m and int(m.group(2)) > 50, r.stdout
    path = Path(m.group(1))
    try:
        rows = [line.split(" ", 2) for line in path.read_text().splitlines()]
    finally:
        path.unlink(missing_ok=True)
    names = {name for _, _, name in rows}
    assert {"crane_env.physics.integrator.step", "crane_env.physics.contacts.contact_forces"} <= names
    assert all(int(a, 16) > 0 and 0 < int(n, 16) <= 1 << 16 for a, n, _ in rows)
    assert re.search(r"env steps: [1-9]\d* in 1 s", r.stdout)
