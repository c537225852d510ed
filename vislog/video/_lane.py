"""A second lane: one helper thread that runs one job beside the caller, or leaves it to it.

The pad tracker's refinement on tiles (:mod:`vislog.video.klt_tiles`) splits each frame's work
in two parts whose results do not depend on who computes them (disjoint rows of the tile
mosaics and their points); with a :class:`SecondLane` the helper thread does one part while
the caller does the other. OpenCV's kernels and numpy's array loops release the GIL, so the two
run on two cores.

The caller never waits long for the helper. A job still pending when the caller wants its
result is taken back and run in the caller's thread (:meth:`SecondLane.collect` returns it). A
job the helper has begun is waited for at most about as long as the helper's jobs take; beyond
that (the helper was preempted: its core is busy with the next frames' decoding or another
process), the caller gives up on it (:data:`MISSED`: it does the part again itself, and the
helper's result is dropped when it comes), and the lane refuses the next 1, 2, 4, ... up to
``max_skip`` jobs (:meth:`SecondLane.submit` returns False: the caller does them), so a machine
whose cores are taken falls back to the caller's thread alone instead of waiting on a helper
every frame; a job done in time resets it.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from types import TracebackType
from typing import Any

__all__ = ["MISSED", "SecondLane"]

_IDLE, _PENDING, _RUNNING, _DONE = range(4)


class _Missed:
    def __repr__(self) -> str:
        return "MISSED"


#: What :meth:`SecondLane.collect` returns when it gave up on a job the helper had begun.
MISSED: Any = _Missed()


class SecondLane:
    """One helper thread for one job at a time (module docstring); a context manager.

    Parameters
    ----------
    name : str
        The helper thread's name.
    max_skip : int
        Most jobs refused in a row after a missed one.

    Attributes
    ----------
    ran, stolen, missed, refused : int
        Jobs the helper ran in time, jobs the caller took back before the helper started them,
        jobs given up on while the helper ran them, and jobs refused (diagnostics).
    """

    def __init__(self, name: str = "vislog-lane", *, max_skip: int = 256) -> None:
        self._cv = threading.Condition()
        self._state = _IDLE
        self._job: Callable[[], Any] | None = None
        self._result: Any = None
        self._error: BaseException | None = None
        self._dropped = False  # the running job was given up on: drop its result
        self._closed = False
        self._job_s = 0.0  # moving average of the helper's job times
        self._skip = 0  # jobs still to refuse
        self._next_skip = 1
        self._max_skip = max(1, int(max_skip))
        self.ran = self.stolen = self.missed = self.refused = 0
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._thread.start()

    def submit(self, job: Callable[[], Any]) -> bool:
        """Hand ``job`` to the helper; False (the caller is to run it) while the lane backs off
        after a missed job or the helper still runs one given up on."""
        with self._cv:
            if self._closed:
                raise RuntimeError("the lane is closed")
            if self._state == _RUNNING and self._dropped:
                self.refused += 1
                return False
            if self._state != _IDLE:
                raise RuntimeError("the lane's last job was not collected")
            if self._skip > 0:
                self._skip -= 1
                self.refused += 1
                return False
            self._job, self._state = job, _PENDING
            self._cv.notify_all()
            return True

    def collect(self, patience_s: float | None = None) -> Any:
        """The submitted job's result (the helper's exception is raised here): run here if the
        helper has not started it; :data:`MISSED` if the helper has and does not finish within
        ``patience_s`` (default: about its usual job time; the caller then does the work
        itself)."""
        with self._cv:
            if self._state == _PENDING:
                job, self._job, self._state = self._job, None, _IDLE
                self.stolen += 1
            else:
                job = None
                if self._state == _RUNNING:
                    patience = max(5e-5, 1.5 * self._job_s if patience_s is None else patience_s)
                    end = time.perf_counter() + patience
                    while self._state == _RUNNING:
                        left = end - time.perf_counter()
                        if left <= 0 or (not self._cv.wait(left) and self._state == _RUNNING):
                            self._dropped = True
                            self.missed += 1
                            self._skip = self._next_skip
                            self._next_skip = min(2 * self._next_skip, self._max_skip)
                            return MISSED
                if self._state != _DONE:
                    raise RuntimeError("no job was submitted to the lane")
                result, error = self._result, self._error
                self._result = self._error = None
                self._state = _IDLE
                self._next_skip = 1
        if job is not None:
            return job()
        if error is not None:
            raise error
        return result

    def _loop(self) -> None:
        with self._cv:
            while True:
                while self._state != _PENDING and not self._closed:
                    self._cv.wait()
                if self._closed:
                    return
                job, self._job, self._state = self._job, None, _RUNNING
                self._cv.release()
                result: Any = None
                error: BaseException | None = None
                t0 = time.perf_counter()
                try:
                    result = job() if job is not None else None
                except BaseException as err:  # handed to the caller by collect()
                    error = err
                finally:
                    took = time.perf_counter() - t0
                    self._cv.acquire()
                if self._dropped:  # given up on: nobody will collect it
                    self._dropped, self._state = False, _IDLE
                else:
                    self._job_s = took if self.ran == 0 else 0.9 * self._job_s + 0.1 * took
                    self._result, self._error, self._state = result, error, _DONE
                    self.ran += 1
                self._cv.notify_all()

    def close(self) -> None:
        """Stop the helper thread (after its running job, if any)."""
        with self._cv:
            self._closed = True
            self._cv.notify_all()
        self._thread.join()

    def __enter__(self) -> SecondLane:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
