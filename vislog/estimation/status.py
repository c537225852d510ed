"""Per-frame status codes of the estimators: degeneracy is data, not an exception.

Every batched estimator returns a ``status`` array of codes (``int8``), one per frame, and its
result has ``.ok`` (the frames whose numbers are usable) and ``.reason()`` (why, in words).
Frames whose status is not in :data:`USABLE` carry NaN in their numeric fields.
``AT_REFERENCE`` and ``NO_TRANSLATION`` are usable: the pose (or angular velocity) is valid,
only the plane normal is unobservable and left NaN.

The codes are the class attributes of :class:`Status`, plain ``int`` constants: numpy compares
an array with a plain ``int`` about 6x faster than with an ``IntEnum`` member, and the
estimators' hot paths do ``status == Status.OK``. Calling ``Status(code)`` gives the code as a
:class:`Status` value that knows its ``name`` and ``reason``.

Examples
--------
>>> import numpy as np
>>> from vislog.estimation.status import Status, reason, status_names, usable
>>> codes = np.array([Status.OK, Status.DEGENERATE, Status.AT_REFERENCE], dtype=np.int8)
>>> usable(codes).tolist()
[True, False, True]
>>> status_names(codes).tolist()
['ok', 'degenerate', 'at_reference']
>>> Status(4).name
'DEGENERATE'
>>> reason(Status.NO_SOLUTION)
'no decomposition candidate has positive depth'
"""

from __future__ import annotations

from typing import ClassVar, Final, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "USABLE",
    "Code",
    "Status",
    "StatusResult",
    "reason",
    "reasons",
    "status_names",
    "usable",
]


class Status(int):
    """Why a frame's estimate is (or is not) usable; the codes are plain ``int`` attributes.

    ``Status.OK`` ... ``Status.IMAGE_DECODE_FAILED`` are plain ints (fast in numpy comparisons).
    ``Status(code)`` is the code itself (an ``int`` subclass, equal to the plain code) with
    :attr:`name` (``name.lower()`` is the table string) and :attr:`reason`.

    Parameters
    ----------
    code : int
        One of the codes below; anything else raises ``ValueError``.

    Attributes
    ----------
    OK, TOO_FEW_POINTS, NONFINITE, DUPLICATE_IDS, DEGENERATE, AT_REFERENCE, NO_TRANSLATION, \
NO_POSE, NO_VELOCITIES, NOT_CONVERGED, NO_SOLUTION, IMAGE_DECODE_FAILED, \
PLANAR_FALLBACK, TIME_UNKNOWN, AMBIGUOUS_POSE : int
        The codes 0 ... 14 (see :func:`reason` for what each means). ``IMAGE_DECODE_FAILED``
        is not set by an estimator: the camera-image front ends give it to a frame whose image
        could not be decoded (a damaged or unsupported message of a recording).
        ``PLANAR_FALLBACK`` is the velocity status of the pose-aided method in a frame without
        a usable pose: it fell back to the paper's planar route, which needs the pose too.
        ``TIME_UNKNOWN`` is not set by an estimator either: the velocity status of photos
        whose frame times are unknown (no time in their names, no ``data.csv``/``rgb.txt``,
        no ``--fps``), where a velocity per second cannot be known.
        ``AMBIGUOUS_POSE``: a frame that sees one square alone (four coplanar points) whose two
        poses fit equally and that neither the previous frame nor the reference normal tells
        apart (:mod:`vislog.estimation.square_flip`).
    """

    OK: Final = 0
    TOO_FEW_POINTS: Final = 1
    NONFINITE: Final = 2
    DUPLICATE_IDS: Final = 3
    DEGENERATE: Final = 4
    AT_REFERENCE: Final = 5
    NO_TRANSLATION: Final = 6
    NO_POSE: Final = 7
    NO_VELOCITIES: Final = 8
    NOT_CONVERGED: Final = 9
    NO_SOLUTION: Final = 10
    IMAGE_DECODE_FAILED: Final = 11
    PLANAR_FALLBACK: Final = 12
    TIME_UNKNOWN: Final = 13
    AMBIGUOUS_POSE: Final = 14

    #: Names by code (index = code).
    NAMES: ClassVar[tuple[str, ...]] = (
        "OK", "TOO_FEW_POINTS", "NONFINITE", "DUPLICATE_IDS", "DEGENERATE", "AT_REFERENCE",
        "NO_TRANSLATION", "NO_POSE", "NO_VELOCITIES", "NOT_CONVERGED", "NO_SOLUTION",
        "IMAGE_DECODE_FAILED", "PLANAR_FALLBACK", "TIME_UNKNOWN", "AMBIGUOUS_POSE",
    )  # fmt: skip

    __slots__ = ()

    def __new__(cls, code: int) -> Status:
        c = int(code)
        if not 0 <= c < len(cls.NAMES) or c != code:
            raise ValueError(f"{code!r} is not a valid Status")
        return super().__new__(cls, c)

    @property
    def name(self) -> str:
        """The code's name, e.g. ``"NO_TRANSLATION"``."""
        return Status.NAMES[int(self)]

    @property
    def reason(self) -> str:
        """The human-readable reason (:func:`reason`)."""
        return _REASONS[int(self)]

    def __repr__(self) -> str:
        return f"<Status.{self.name}: {int(self)}>"

    def __str__(self) -> str:
        return f"Status.{self.name}"


#: Former name of :class:`Status` (the plain-int codes), kept for existing imports.
Code = Status

_REASONS: tuple[str, ...] = (
    "ok",
    "too few valid points for this estimator (4 for the planar ones, 8 for the 8-point)",
    "non-finite (NaN/inf) image points or velocities left too few valid points",
    "a feature id appears more than once in this frame",
    "degenerate point configuration (collinear points: rank of the constraint matrix < 8)",
    "at the reference pose (A ≈ I): p = 0 and the plane normal is undefined",
    "no translation (v ≈ 0): the plane normal is unobservable; omega is valid",
    "no valid pose in this frame to disambiguate the velocity solutions",
    "no image velocities for this frame (first/last frame of a track, or none given)",
    "the nonlinear refinement did not converge",
    "no decomposition candidate has positive depth",
    "the frame's camera image could not be decoded (damaged or unsupported image message)",
    "no usable pose for the pose-aided velocity; the fallback, the paper's planar route, also "
    "needs the pose (d and the disambiguation)",
    "the frame times are unknown (photos without times in their names, data.csv, rgb.txt or "
    "--fps), so velocities per second are too",
    "one square seen alone (four coplanar points): its two poses fit the points equally and "
    "neither the previous frame nor the reference normal tells them apart",
)
_NAMES_LOWER = np.array([n.lower() for n in Status.NAMES])
_REASONS_ARRAY = np.array(_REASONS)

#: Statuses whose numbers are usable (possibly with a NaN normal).
USABLE: frozenset[int] = frozenset({Status.OK, Status.AT_REFERENCE, Status.NO_TRANSLATION})


def reason(code: int) -> str:
    """Human-readable reason of one status code.

    Parameters
    ----------
    code : int
        A status code (e.g. an element of an estimator's ``status`` array).

    Returns
    -------
    str
        The reason, e.g. ``"ok"``.
    """
    return Status(int(code)).reason


def reasons(codes: ArrayLike) -> NDArray[np.str_]:
    """Human-readable reasons of an array of codes (same shape).

    Parameters
    ----------
    codes : (F,) int
        Status codes.

    Returns
    -------
    (F,) str
        :func:`reason` of each code.
    """
    return _REASONS_ARRAY[np.asarray(codes, dtype=np.int64)]


def status_names(codes: ArrayLike) -> NDArray[np.str_]:
    """Table strings (``"ok"``, ``"too_few_points"``, ...) of an array of codes.

    Parameters
    ----------
    codes : (F,) int
        Status codes.

    Returns
    -------
    (F,) str
        ``Status(code).name.lower()`` of each code.
    """
    return _NAMES_LOWER[np.asarray(codes, dtype=np.int64)]


def usable(codes: ArrayLike) -> NDArray[np.bool_]:
    """True where the status' numbers are usable (:data:`USABLE`).

    Parameters
    ----------
    codes : (F,) int
        Status codes.

    Returns
    -------
    (F,) bool
    """
    c = np.asarray(codes)
    return np.asarray((c == Status.OK) | (c == Status.AT_REFERENCE) | (c == Status.NO_TRANSLATION))


class StatusResult:
    """Base of the estimators' result types: per-frame ``.ok`` and ``.reason()`` from ``status``.

    Subclasses are frozen, slotted dataclasses with a ``status`` field, ``(F,) int8`` codes.
    """

    __slots__ = ()
    status: NDArray[np.int8]

    @property
    def ok(self) -> NDArray[np.bool_]:
        """``(F,)`` True where the frame's status is usable (:data:`USABLE`)."""
        return usable(self.status)

    @overload
    def reason(self, i: None = None) -> NDArray[np.str_]: ...
    @overload
    def reason(self, i: int) -> str: ...
    def reason(self, i: int | None = None) -> NDArray[np.str_] | str:
        """Human-readable reasons of the statuses.

        Parameters
        ----------
        i : int, optional
            A frame index.

        Returns
        -------
        (F,) str, or str
            Every frame's reason, or frame ``i``'s alone.
        """
        if i is None:
            return reasons(self.status)
        return reason(int(self.status[i]))
