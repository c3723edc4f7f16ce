"""Training's worker processes end with the trainer: a SIGKILLed trainer leaves no env worker running, and the
workers end quietly (no traceback of a broken pipe on the terminal the trainer was started from)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

PARENT = """
import sys, time
from rampmerge.envs.kinematic_env import KinematicMergeEnv
from rampmerge.envs.workers import ParallelMergeEnv

env = ParallelMergeEnv(KinematicMergeEnv, 2)
print(" ".join(str(p.pid) for p in env._procs), flush=True)
time.sleep(600)
"""


def alive(pid: int) -> bool:
    status = Path(f"/proc/{pid}/status")
    try:
        state = next(line for line in status.read_text().splitlines() if line.startswith("State:"))
    except (FileNotFoundError, StopIteration):
        return False
    return "Z" not in state.split()[1]  # a zombie has exited (only its parent's wait is missing)


def test_workers_exit_when_the_trainer_is_killed():
    # the workers inherit the parent's stderr: whatever they print when it dies lands in this pipe
    parent = subprocess.Popen([sys.executable, "-c", PARENT], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        pids = [int(p) for p in parent.stdout.readline().split()]
        assert len(pids) == 2 and all(alive(p) for p in pids)
        parent.send_signal(signal.SIGKILL)
        parent.wait(timeout=30)
        deadline = time.monotonic() + 60  # a bound on the wait, not a speed requirement
        while any(alive(p) for p in pids) and time.monotonic() < deadline:
            time.sleep(0.1)
        survivors = [p for p in pids if alive(p)]
        for p in survivors:
            os.kill(p, signal.SIGKILL)
        assert survivors == []
        assert "Traceback" not in parent.stderr.read()
    finally:
        if parent.poll() is None:
            parent.kill()
