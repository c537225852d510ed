"""A second lane: one helper thread that runs one job beside the caller, or leaves it to it.

The pad tracker's refinement on tiles (:mod:`vislog.video.klt_tiles`) splits each frame's work
in two parts whose results do not depend on who computes them (disjoint rows of the tile
mosaics, then disjoint sets of points); with a :class:`SecondLane` the helper thread does one
part while the caller does the other. OpenCV's kernels and numpy's array loops release the GIL,
so the two run on two cores.

The caller never waits for a helper that has not started: :meth:`SecondLane.collect` runs a job
still pending in the caller's own thread (work stealing), so a helper that the operating system
schedules late (its core busy decoding the next frames, or another process's) costs the caller
only its own share of the work, never a stall. It waits only for a job the helper has begun.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from types import TracebackType
from typing import Any

__all__ = ["SecondLane"]

_IDLE, _PENDING, _RUNNING, _DONE = range(4)


class SecondLane:
    """One helper thread for one job at a time (module docstring); a context manager.

    ``submit(fn)`` hands the helper a job; ``collect()`` returns its result (or raises its
    exception), running it in the caller's thread when the helper has not taken it yet.
    ``close()`` (or leaving the ``with`` block) stops the thread.
    """

    def __init__(self, name: str = "vislog-lane") -> None:
        self._cv = threading.Condition()
        self._state = _IDLE
        self._job: Callable[[], Any] | None = None
        self._result: Any = None
        self._error: BaseException | None = None
        self._closed = False
        #: Jobs the helper ran and jobs the caller took back (diagnostics).
        self.ran = 0
        self.stolen = 0
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._thread.start()

    def submit(self, job: Callable[[], Any]) -> None:
        """Hand ``job`` to the helper (the last one must have been collected)."""
        with self._cv:
            if self._closed:
                raise RuntimeError("the lane is closed")
            if self._state != _IDLE:
                raise RuntimeError("the lane's last job was not collected")
            self._job, self._state = job, _PENDING
            self._cv.notify_all()

    def collect(self) -> Any:
        """The submitted job's result: run here if the helper has not started it, else waited
        for; the helper's exception is raised here."""
        with self._cv:
            if self._state == _PENDING:
                job, self._job, self._state = self._job, None, _IDLE
                self.stolen += 1
            else:
                job = None
                while self._state == _RUNNING:
                    self._cv.wait()
                if self._state != _DONE:
                    raise RuntimeError("no job was submitted to the lane")
                result, error = self._result, self._error
                self._result = self._error = None
                self._state = _IDLE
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
                try:
                    result = job() if job is not None else None
                except BaseException as err:  # handed to the caller by collect()
                    error = err
                finally:
                    self._cv.acquire()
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
