"""Per-frame status codes of the estimators: degeneracy is data, not an exception.

Every batched estimator returns a ``status`` array of :class:`Status` codes (int8), one per frame.
Frames whose status is not in :data:`USABLE` carry NaN in their numeric fields. ``AT_REFERENCE``
and ``NO_TRANSLATION`` are usable: the pose (or angular velocity) is valid, only the plane normal
is unobservable and left NaN.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
from numpy.typing import NDArray


class Status(IntEnum):
    """Why a frame's estimate is (or is not) usable. ``name.lower()`` is the table string."""

    OK = 0
    TOO_FEW_POINTS = 1
    NONFINITE = 2
    DUPLICATE_IDS = 3
    DEGENERATE = 4
    AT_REFERENCE = 5
    NO_TRANSLATION = 6
    NO_POSE = 7
    NO_VELOCITIES = 8
    NOT_CONVERGED = 9
    NO_SOLUTION = 10


_REASONS: dict[Status, str] = {
    Status.OK: "ok",
    Status.TOO_FEW_POINTS: "too few valid points for this estimator (4 for the planar ones, 8 for the 8-point)",
    Status.NONFINITE: "non-finite (NaN/inf) image points or velocities left too few valid points",
    Status.DUPLICATE_IDS: "a feature id appears more than once in this frame",
    Status.DEGENERATE: "degenerate point configuration (collinear points: rank of the constraint matrix < 8)",
    Status.AT_REFERENCE: "at the reference pose (A ≈ I): p = 0 and the plane normal is undefined",
    Status.NO_TRANSLATION: "no translation (v ≈ 0): the plane normal is unobservable; omega is valid",
    Status.NO_POSE: "no valid pose in this frame to disambiguate the velocity solutions",
    Status.NO_VELOCITIES: "no image velocities for this frame (first/last frame of a track, or none given)",
    Status.NOT_CONVERGED: "the nonlinear refinement did not converge",
    Status.NO_SOLUTION: "no decomposition candidate has positive depth",
}

#: Statuses whose numbers are usable (possibly with a NaN normal).
USABLE = frozenset({Status.OK, Status.AT_REFERENCE, Status.NO_TRANSLATION})


def reason(code: int) -> str:
    """Human-readable reason of a status code."""
    return _REASONS[Status(int(code))]


def status_names(codes: NDArray[np.int8]) -> NDArray[np.str_]:
    """Table strings (``"ok"``, ``"too_few_points"``, ...) of an array of codes."""
    names = np.array([s.name.lower() for s in Status])
    return names[np.asarray(codes, dtype=np.int64)]


def usable(codes: NDArray[np.int8]) -> NDArray[np.bool_]:
    """True where the status' numbers are usable."""
    c = np.asarray(codes)
    return (c == Code.OK) | (c == Code.AT_REFERENCE) | (c == Code.NO_TRANSLATION)


class Code:
    """The :class:`Status` values as plain ``int`` (numpy compares them ~6x faster than the enum).

    Used in the estimators' hot paths: ``status == Code.OK``.
    """

    OK = int(Status.OK)
    TOO_FEW_POINTS = int(Status.TOO_FEW_POINTS)
    NONFINITE = int(Status.NONFINITE)
    DUPLICATE_IDS = int(Status.DUPLICATE_IDS)
    DEGENERATE = int(Status.DEGENERATE)
    AT_REFERENCE = int(Status.AT_REFERENCE)
    NO_TRANSLATION = int(Status.NO_TRANSLATION)
    NO_POSE = int(Status.NO_POSE)
    NO_VELOCITIES = int(Status.NO_VELOCITIES)
    NOT_CONVERGED = int(Status.NOT_CONVERGED)
    NO_SOLUTION = int(Status.NO_SOLUTION)
