"""Runs ``rampmerge train`` in forked children and SIGKILLs them on request (tests/rl/test_train_kill_safety.py).

Why a driver: importing torch, TorchRL and libsumo takes longer than a tiny training run, so kills spaced over a
fresh ``rampmerge train`` process would mostly land in the imports. This process imports everything once (and
computes nothing, so no thread pool exists when it forks); each child is ``rampmerge.cli.main(argv)`` itself, the
code behind the console script, in a process of its own that the driver kills with SIGKILL.

Protocol: one JSON request per stdin line, ``{"argv": [...], "kill_after_s": null | seconds}``; one JSON answer
per stdout line, ``{"rc": exit status or null, "killed": bool, "wall_s": seconds from fork to exit or kill}``.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time

import libsumo  # noqa: F401  (imported before forking, like the rest)
import torch  # noqa: F401
import torchrl  # noqa: F401

import rampmerge.cli
import rampmerge.rl.train_sumo


def run(argv: list[str], kill_after_s: float | None) -> dict[str, object]:
    start = time.monotonic()
    pid = os.fork()
    if pid == 0:  # the child: the command, its output discarded (stdout is the driver's answer channel)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        try:
            code = rampmerge.cli.main(argv)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
        except BaseException:
            code = 99
        os._exit(code)
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        if kill_after_s is not None and time.monotonic() - start >= kill_after_s:
            os.kill(pid, signal.SIGKILL)  # a child that exited just now is a zombie: its status stays its own
            _, status = os.waitpid(pid, 0)
            break
        time.sleep(0.002)
    wall_s = time.monotonic() - start
    rc = os.waitstatus_to_exitcode(status)
    killed = rc == -signal.SIGKILL
    return {"rc": None if killed else rc, "killed": killed, "wall_s": wall_s}


def main() -> None:
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        request = json.loads(line)
        print(json.dumps(run(request["argv"], request.get("kill_after_s"))), flush=True)


if __name__ == "__main__":
    main()
