"""The oracle (agents/oracle.py): exact replays, never worse than the operators it includes,
cached records, deterministic searches; its row in evaluate.py."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from agents import oracle
from agents.oracle import OracleSettings, Outcome, replay, rollout, run_oracle, solve

ENV = "CraneRecover-v0"
#: a tiny search: stock operators, a small grid, one CEM iteration of 3 (always run: no stop)
TINY = OracleSettings(
    thresholds_deg=(5.0,),
    time_offsets=(0.0,),
    levels=(1.0,),
    population=3,
    iterations=1,
    elites=1,
    stop_at_top=False,
)
#: seed 20000: NoAction overturns; seed 20002: NoAction stays upright
SEEDS = (20000, 20002)


@pytest.fixture(scope="module")
def records():
    return {s: solve(ENV, s, settings=TINY) for s in SEEDS}


def _strip(rec: dict) -> dict:
    return {k: v for k, v in rec.items() if k != "wall_s"}


def test_best_sequence_replays_exactly(records):
    for seed, rec in records.items():
        assert rec["scenario_replay_exact"] and rec["replay_exact"]
        o = replay(ENV, rec)  # reset(seed=...) and the actions from the record (JSON-safe floats)
        assert o == Outcome(**rec["outcome"])  # the return bit for bit
        rec2 = json.loads(json.dumps(rec))  # through the cache's JSON
        assert replay(ENV, rec2) == o
        assert rec["saved"] == (not o.overturned and not o.sim_error)
        assert rec["cem_iterations"] == 1 and rec["rollouts"] > 3
        assert seed == rec["seed"]


def test_never_worse_than_the_operators_it_includes(records):
    from agents.policies import make_policy

    env = oracle._env(ENV, None)
    for seed, rec in records.items():
        _, info = env.reset(seed=seed)
        sc = info["scenario"]
        best = Outcome(**rec["outcome"]).score(False)
        for name in ("no-action", "stop", "raise-boom", "retract-raise", "drop-load"):
            o, _ = rollout(env, sc, make_policy(name, env.unwrapped))
            assert best >= o.score(False), (seed, name)
        assert best >= (rec["family_best"]["class"], rec["family_best"]["return"])
        na = Outcome(**rec["no_action"])
        assert best >= na.score(False)
    assert records[20000]["no_action"]["overturned"] and records[20000]["saved"]


def test_deterministic(records):
    again = solve(ENV, SEEDS[0], settings=TINY)
    assert _strip(again) == _strip(records[SEEDS[0]])


def test_cache_returns_the_same_records(tmp_path, monkeypatch):
    small = OracleSettings(thresholds_deg=(5.0,), time_offsets=(), levels=(1.0,), population=2, iterations=1, elites=1)
    seeds = [20002, 20004]
    first = run_oracle(ENV, seeds, settings=small, cache_dir=str(tmp_path))
    folder = oracle.cache_folder(str(tmp_path), oracle.cache_key(ENV, None, small))
    assert sorted(os.listdir(folder)) == ["key.json", "seed_20002.json", "seed_20004.json", "set_20002-20004.json"]

    def no_search(*a, **k):
        raise AssertionError("solved again despite the cache")

    monkeypatch.setattr(oracle, "solve", no_search)
    assert run_oracle(ENV, seeds, settings=small, cache_dir=str(tmp_path)) == json.loads(json.dumps(first))
    # another setting is another key
    other = oracle.cache_folder(str(tmp_path), oracle.cache_key(ENV, None, OracleSettings(population=7)))
    assert other != folder
    with pytest.raises(AssertionError, match="solved again"):
        run_oracle(ENV, seeds, settings=OracleSettings(population=7), cache_dir=str(tmp_path))


def test_lift_record_replays():
    small = OracleSettings(thresholds_deg=(5.0,), time_offsets=(), levels=(1.0,), population=2, iterations=1, elites=1)
    rec = solve("CraneLift-v0", 20000, settings=small)
    assert rec["replay_exact"] and rec["scenario_replay_exact"]
    assert replay("CraneLift-v0", rec) == Outcome(**rec["outcome"])
    assert rec["success"] == (rec["class"] == "saved+load")
    assert np.asarray(rec["actions"]).shape[1] == 4


def test_settings_are_checked():
    with pytest.raises(ValueError, match="elites"):
        OracleSettings(population=2, elites=3)
    with pytest.raises(ValueError, match="thresholds_deg"):
        OracleSettings(thresholds_deg=(0.0,))


@pytest.mark.slow
def test_evaluate_reports_the_oracle_row(tmp_path):
    from agents.evaluation import build_parser, evaluate

    args = build_parser().parse_args(
        [
            "--env",
            ENV,
            "--policies",
            "no-action,oracle",
            "--episodes",
            "2",
            "--seed0",
            "20004",
            "--workers",
            "1",
            "--traces",
            "0",
            "--oracle-iterations",
            "1",
            "--oracle-population",
            "2",
            "--out",
            str(tmp_path),
        ]
    )
    res = evaluate(args)
    table = res["policies"]
    assert set(table) == {"no-action", "oracle"}
    assert table["oracle"]["overturned_rate"] <= table["no-action"]["overturned_rate"]
    assert table["oracle"]["oracle"]["replay_exact"]
    assert any(line.startswith("oracle") for line in res["table"])
    assert os.path.isdir(os.path.join(str(tmp_path), ENV, "oracle"))
