"""Worker processes that start as a program of their own, never by re-running the parent's main script.

Every worker of rampmerge (an env's SUMO worker, :mod:`rampmerge.envs.core`; a training env worker,
:mod:`rampmerge.envs.workers`; a sweep or evaluation worker, :mod:`rampmerge.sweep.worker`) is a fresh
interpreter: libsumo runs one simulation per process, and a fork would copy the parent's threads and state. Plain
``multiprocessing`` "spawn" makes the child import the parent's ``__main__`` first (a script by its path, ``-m``
by its module name), which breaks the places where a user calls rampmerge from:

* a script without an ``if __name__ == "__main__":`` guard: the child re-runs the script, whose first env starts
  a worker again, and multiprocessing stops it with its ``freeze_support`` advice (the parent then sees its
  worker end);
* a script fed on stdin (``python - < script.py``): the child looks for a file named ``<stdin>``;
* and it costs every worker the import of the user's script (torch, say), for nothing.

The targets rampmerge hands its workers are module-level rampmerge functions, so the child does not need the
parent's main: :data:`context` is the "spawn" context with one change, the child is told nothing about the parent's
``__main__`` (``python -c`` and a Jupyter kernel, whose main is no file, work with plain spawn too, and still do).
The one exception keeps plain spawn's rule: where the process object names something defined in ``__main__``
(a training env factory written in the user's script), the child does import the main, as before, so that
script needs its main guard, as it always did.

Everything else is multiprocessing's own: ``Process`` (daemonic workers, ``sentinel``, ``exitcode``, ``kill``), the
child's ``current_process()`` and ``parent_process()``, ``Pipe`` and ``Connection``. The launch below is CPython's
``popen_spawn_posix.Popen._launch`` (as of 3.11; tests/envs/test_from_anywhere.py runs it from every kind of main)
but for the preparation data, pickled after the process object. On Windows :data:`context` is plain spawn (its
child imports the main script, which needs its guard there). Standard library only: every layer may use it.
"""

from __future__ import annotations

import contextlib
import io
import multiprocessing
import os
import sys
from multiprocessing import context as _mp_context
from multiprocessing import reduction, spawn, util
from typing import Any

MAIN_KEYS = ("init_main_from_name", "init_main_from_path")
"""The keys of multiprocessing's preparation data that make a spawned child import the parent's ``__main__``."""


class _MainFinder(reduction.ForkingPickler):
    """multiprocessing's pickler that notes whether the pickled object names anything from ``__main__``."""

    names_main = False

    def reducer_override(self, obj: Any) -> Any:
        # called for every object but None, bools and exact int/float/bytes/str/dict/set/list/tuple: functions,
        # classes and instances by their __module__ (an instance's is its class's)
        if not self.names_main:
            # an object whose attribute lookup fails is not from __main__ (pickling reports it, if it must)
            with contextlib.suppress(Exception):
                self.names_main = getattr(obj, "__module__", None) == "__main__"
        return NotImplemented  # pickle it as usual


def preparation_data(name: str, names_main: bool) -> dict[str, Any]:
    """multiprocessing's preparation data for a spawned child, without the parent's ``__main__`` unless
    ``names_main`` (the process object refers to something defined there)."""
    data = spawn.get_preparation_data(name)
    if not names_main:
        for key in MAIN_KEYS:
            data.pop(key, None)
    return data


if sys.platform != "win32":
    from multiprocessing import popen_spawn_posix

    class _Popen(popen_spawn_posix.Popen):
        def _launch(self, process_obj: Any) -> None:
            from multiprocessing import resource_tracker

            tracker_fd = resource_tracker.getfd()
            self._fds.append(tracker_fd)
            obj = io.BytesIO()
            _mp_context.set_spawning_popen(self)
            try:
                pickler = _MainFinder(obj)
                pickler.dump(process_obj)
                prep = io.BytesIO()
                reduction.dump(preparation_data(process_obj._name, pickler.names_main), prep)
            finally:
                _mp_context.set_spawning_popen(None)

            parent_r = child_w = child_r = parent_w = None
            try:
                parent_r, child_w = os.pipe()
                child_r, parent_w = os.pipe()
                cmd = spawn.get_command_line(tracker_fd=tracker_fd, pipe_handle=child_r)
                self._fds.extend([child_r, child_w])
                self.pid = util.spawnv_passfds(spawn.get_executable(), cmd, self._fds)
                self.sentinel = parent_r
                with open(parent_w, "wb", closefd=False) as f:
                    f.write(prep.getbuffer())  # the child reads the preparation data first, then the process
                    f.write(obj.getbuffer())
            finally:
                self.finalizer = util.Finalize(
                    self, util.close_fds, [fd for fd in (parent_r, parent_w) if fd is not None]
                )
                for fd in (child_r, child_w):
                    if fd is not None:
                        os.close(fd)

    class Process(_mp_context.SpawnProcess):
        """A spawned process whose child does not import the parent's ``__main__`` (the module docstring)."""

        @staticmethod
        def _Popen(process_obj: Any) -> Any:  # noqa: N802 - multiprocessing's name
            return _Popen(process_obj)

    class _Context(_mp_context.SpawnContext):
        Process = Process

    context: multiprocessing.context.BaseContext = _Context()
else:  # pragma: no cover - Windows: plain spawn (its child imports the main script, which needs its guard)
    Process = _mp_context.SpawnProcess
    context = multiprocessing.get_context("spawn")
# ``context``: what every rampmerge worker starts from (``context.Process``, ``context.Pipe``).
