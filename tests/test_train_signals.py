"""train.py stopped by a signal: Ctrl-C (SIGINT to the whole process group, workers included),
SIGTERM, SIGHUP. Each run saves the model and its statistics, prints the summary and exits 0;
the SubprocVecEnv workers ignore the signal and are closed normally (no EOFError or
BrokenPipeError from closing them)."""

import json
import os
import signal
import subprocess
import sys
import threading

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

pytestmark = pytest.mark.slow  # a train.py subprocess with two workers each (~20 s)


def _descendants(pid: int) -> set[int]:
    """The pids of every process below ``pid`` (from /proc's parent pids)."""
    parents = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as f:
                    parents[int(d)] = int(f.read().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):  # gone meanwhile
                pass
    found, frontier = set(), {pid}
    while frontier:
        frontier = {c for c, pp in parents.items() if pp in frontier} - found
        found |= frontier
    return found


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.parametrize(
    "sig, to_group, vec_env",
    [(signal.SIGINT, True, "subproc"), (signal.SIGTERM, False, "batched"), (signal.SIGHUP, True, "subproc")],
    ids=["SIGINT-group", "SIGTERM", "SIGHUP-group"],
)
def test_a_stop_signal_saves_everything_and_exits_0(sig, to_group, vec_env, tmp_path):
    """The group signals on SubprocVecEnv workers (they get the signal too), SIGTERM on train.py's
    default, the batched env (its envs on threads: no workers)."""
    cmd = [sys.executable, "train.py", "--timesteps", "1000000", "--n-envs", "2", "--seed", "5"]
    cmd += ["--vec-env", vec_env]
    cmd += ["--hyperparams", "n_steps:32", "batch_size:64", "n_epochs:1", "--eval-freq", "0", "--checkpoint-freq", "0"]
    cmd += ["--out", str(tmp_path), "--no-progress"]
    # its own session: the process group of train.py, its workers and forkserver, not pytest's
    p = subprocess.Popen(
        cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    timer = threading.Timer(240, p.kill)  # a hung run fails the test instead of blocking it
    timer.start()
    try:
        first = p.stdout.readline()
        assert first.startswith("run folder: "), first + p.stderr.read()[-2000:]
        run = first.split(": ", 1)[1].strip()
        second = p.stdout.readline()  # printed once learning has started (the workers exist)
        assert second.startswith("training PPO on CraneRecover-v1"), second  # train.py's default env
        # a first rollout of 2 x 32 steps collected and logged (progress.csv written): then signal
        progress = os.path.join(run, "progress.csv")
        while not (os.path.exists(progress) and os.path.getsize(progress) > 0):
            if p.poll() is not None:
                break
            threading.Event().wait(0.2)
        below = _descendants(p.pid)  # SubprocVecEnv: its forkserver and the two env workers
        if vec_env == "subproc":
            assert len(below) >= 3, below
        (os.killpg if to_group else os.kill)(p.pid, sig)
        out, err = p.communicate()
        for _ in range(50):  # the workers closed with train.py, none left behind
            if not any(_alive(c) for c in below):
                break
            threading.Event().wait(0.1)
        assert not [c for c in below if _alive(c)], below
    finally:
        timer.cancel()
        if p.poll() is None:  # a failed check above: never leave a million-step training running
            os.killpg(p.pid, signal.SIGKILL)
            p.communicate()
    assert p.returncode == 0, err[-3000:]
    assert f"{sig.name}: stopping" in err
    for bad in ("Traceback", "EOFError", "BrokenPipeError", "KeyboardInterrupt"):
        assert bad not in err, err[-3000:]
    summary = json.loads(out[out.index("{") :])
    assert summary["interrupted"] and summary["signal"] == sig.name and summary["run_dir"] == run
    assert 64 <= summary["timesteps"] < 1_000_000 and summary["gradient_steps"] >= 1
    for f in ("model.zip", "vecnormalize.pkl", "summary.json", "config.yml"):
        assert os.path.isfile(os.path.join(run, f)), f
    assert json.load(open(os.path.join(run, "summary.json"))) == summary
