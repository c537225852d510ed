"""ArUco dictionaries of one's own: the codes of OpenCV's ``cv::aruco::Dictionary`` (numpy only).

OpenCV's ArUco tutorial prints its GridBoard from a dictionary file of its own
(``Dictionary::readDictionary``: ``nmarkers``, ``markersize``, ``maxCorrectionBits`` and one
string of ``markersize``² characters ``0``/``1`` per marker, ``marker_0`` ...). A
:class:`CustomDictionary` holds such a dictionary's codes; :mod:`vislog.io.config.dictionary_file`
reads and writes the file, :func:`vislog.io.tags.aruco_dictionary` makes OpenCV's ``Dictionary``
of it for the detector and the printer.

Bit convention (OpenCV's): code ``k`` is a ``(b, b)`` array of 0/1, row 0 the top row of the
upright marker, column 0 its left; 1 is a white cell, 0 a black one. The printed marker is these
``b x b`` cells inside a black border one cell wide (``b + 2`` cells, the marker's size).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["CustomDictionary"]


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class CustomDictionary:
    """An ArUco dictionary given by its codes (module docstring), e.g. OpenCV's
    ``tutorial_dict.yml``.

    Compared and hashed by identity: one file read once is one dictionary.

    Attributes
    ----------
    source : str
        Where it was read from (a file path as given, resolved against the reference YAML's
        folder); its name in messages and in the YAML files vislog writes.
    bits : (N, b, b) uint8
        Code of marker ``k`` (0/1, 1 white), ``N >= 1`` markers of ``b >= 2`` bits a side.
    max_correction_bits : int
        OpenCV's ``maxCorrectionBits`` (0 or more): bit errors the detector may correct.

    Raises
    ------
    ValueError
        Not an ``(N, b, b)`` array of 0 and 1, ``b < 2``, a negative correction, or two markers
        with the same code up to a rotation (the detector could not tell them apart); the
        message names the markers.
    """

    source: str
    bits: NDArray[np.uint8]
    max_correction_bits: int = 0

    def __post_init__(self) -> None:
        bits = np.asarray(self.bits)
        if bits.ndim != 3 or bits.shape[0] < 1 or bits.shape[1] != bits.shape[2]:
            raise ValueError("a dictionary's codes must be N >= 1 square arrays of b x b bits")
        if bits.shape[1] < 2:
            raise ValueError("markersize must be at least 2 bits")
        if not np.isin(bits, (0, 1)).all():
            raise ValueError("a marker's bits must each be 0 or 1")
        if int(self.max_correction_bits) < 0:
            raise ValueError("maxCorrectionBits must be 0 or more")
        bits = bits.astype(np.uint8)
        seen: dict[bytes, int] = {}
        for k, code in enumerate(bits):
            for turn in range(4):
                key = np.rot90(code, turn).tobytes()
                if key in seen and seen[key] != k:
                    raise ValueError(
                        f"marker_{k} is marker_{seen[key]} turned by {90 * turn} degrees; "
                        "every code must differ from the others in all four rotations"
                    )
            seen.setdefault(code.tobytes(), k)
        bits.setflags(write=False)
        object.__setattr__(self, "bits", bits)
        object.__setattr__(self, "max_correction_bits", int(self.max_correction_bits))

    @property
    def count(self) -> int:
        """Number of markers ``N``."""
        return int(self.bits.shape[0])

    @property
    def marker_bits(self) -> int:
        """Bits along a side ``b`` (OpenCV's ``markerSize``)."""
        return int(self.bits.shape[1])

    def __str__(self) -> str:
        return self.source
