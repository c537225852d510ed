"""Marker bitmaps and the AprilTag 3 C library (through ``pupil-apriltags``).

One bitmap function for every family a :class:`~vislog.geometry.board.Board` may use
(:func:`marker_bitmap`): OpenCV dictionaries come from ``cv2.aruco.generateImageMarker``, AprilTag
3 families are drawn from the library's own code table (``codes``, ``bit_x``, ``bit_y`` of its
``apriltag_family_t``) by the AprilTag layout rule. The library's ``apriltag_to_image`` gives the
same bitmaps for the families with data outside the border (checked in
``tests/io/test_tags.py``), but in pupil-apriltags 1.0.4 it draws the classic ones (tag16h5,
tag25h9, tag36h11) wrongly (they do not decode), hence the rule here.

Known defects of pupil-apriltags 1.0.4.post11 worked around here (verified against the library):

- ``Detector(families="a b")`` uses only the first family it knows (an ``if/elif`` chain):
  :func:`apriltag_detector` makes one detector per family.
- ``decode_sharpening`` is written through ``int()``, so the default 0.25 becomes 0: the field
  of the C struct is set again here.
- Every family is added with 2 bits of error correction, whose lookup table costs the large
  families 15-20 s and 3-6 GB each (tagCustom48h12, tagStandard52h13, tagCircle49h12,
  measured): :data:`CORRECTED_BITS` gives them 1 bit (0.3 s, about 0.1 GB); the detector is
  made with the cheap tag16h5, whose family is then replaced by the board's.
- Its ``__del__`` frees the families before the detector that still points at them (a use
  after free that corrupts the heap): :func:`_detector_class` detaches them first.

Corner order of an AprilTag detection: bottom-left, bottom-right, top-right, top-left of the
upright tag (counter-clockwise in the image); :data:`APRILTAG_TO_OPENCV` reorders them to
OpenCV's TL, TR, BR, BL. Pixel coordinates: the library's pixel centres are at ``+0.5``
(``uv_opencv = uv_apriltag - 0.5``, :data:`APRILTAG_PIXEL_OFFSET`).
"""

from __future__ import annotations

import ctypes
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vislog.geometry.board import (
    APRILTAG3_FAMILIES,
    DICTIONARIES,
    CustomDictionary,
    Family,
    is_apriltag3,
)

__all__ = [
    "APRILTAG_PIXEL_OFFSET",
    "APRILTAG_TO_OPENCV",
    "CORRECTED_BITS",
    "WIDE_BORDER",
    "apriltag_detector",
    "aruco_dictionary",
    "family_table",
    "marker_bitmap",
]

#: Index into an AprilTag detection's corners (BL, BR, TR, TL) for OpenCV's TL, TR, BR, BL.
APRILTAG_TO_OPENCV = np.array([3, 2, 1, 0])

#: Subtract from the library's pixel coordinates for OpenCV's (pixel centres at integers), px.
APRILTAG_PIXEL_OFFSET = 0.5

#: The library's default ``decode_sharpening`` (its README), restored after pupil's ``int()``.
DECODE_SHARPENING = 0.25


#: Bits of error correction per family: the library's 2, but 1 for the families whose codes
#: are so many that the 2-bit table takes gigabytes (module docstring). The minimum Hamming
#: distances (12, 13, 12) leave 1 corrected bit far from a false decode.
CORRECTED_BITS = {f: 1 if APRILTAG3_FAMILIES[f][0] > 10000 else 2 for f in APRILTAG3_FAMILIES}


@cache
def _detector_class() -> Any:
    """``pupil_apriltags.Detector`` whose destruction does not write to freed memory.

    pupil-apriltags 1.0.4's ``__del__`` destroys the families, then the detector, whose
    ``apriltag_detector_destroy`` clears its families' decode tables through the freed family
    structs (a use after free, seen by valgrind, that aborts the process later). The families
    are cleared from the detector first here.
    """
    from pupil_apriltags import Detector

    class _Detector(Detector):
        def __del__(self) -> None:
            if getattr(self, "tag_detector_ptr", None) is not None:
                self.libc.apriltag_detector_clear_families(self.tag_detector_ptr)
            super().__del__()

    return _Detector


def apriltag_detector(
    family: str, *, nthreads: int = 1, quad_decimate: float = 1.0, refine_edges: bool = True
) -> Any:
    """A ``pupil_apriltags.Detector`` for one AprilTag 3 family (module docstring).

    ``quad_decimate`` 1 finds the smallest tags (about 8 cells across, more than 2 px per cell)
    at twice the cost of 2; ``refine_edges`` fits each quad edge to the image gradient.

    Raises
    ------
    ValueError
        ``family`` is not an AprilTag 3 family.
    """
    if not is_apriltag3(family):
        raise ValueError(f"{family!r} is not an AprilTag 3 family")
    from pupil_apriltags.bindings import _ApriltagFamily

    det = _detector_class()(
        families="tag16h5", nthreads=nthreads, quad_decimate=quad_decimate,
        refine_edges=int(refine_edges), decode_sharpening=DECODE_SHARPENING,
    )  # fmt: skip
    lib = det.libc
    lib.apriltag_detector_clear_families(det.tag_detector_ptr)
    lib.tag16h5_destroy.restype = None
    lib.tag16h5_destroy(det.tag_families.pop("tag16h5"))
    if family in WIDE_BORDER:
        fam = _wide_border_family(det, family)
    else:
        create = getattr(lib, f"{family}_create")
        create.restype = ctypes.POINTER(_ApriltagFamily)
        fam = det.tag_families[family] = create()  # destroyed with the detector (its __del__)
    lib.apriltag_detector_add_family_bits.restype = None
    lib.apriltag_detector_add_family_bits(det.tag_detector_ptr, fam, CORRECTED_BITS[family])
    det.tag_detector_ptr.contents.decode_sharpening = DECODE_SHARPENING
    return det


#: Families drawn and decoded as another's codes with a wider black border: name -> (the
#: library's family, border cells). Kalibr prints tag36h11 with a border of 2 cells.
WIDE_BORDER = {"tag36h11b2": ("tag36h11", 2)}


class _FamilyStruct(ctypes.Structure):
    """``apriltag_family_t`` of AprilTag 3.1 (with its ``impl``, which pupil's struct omits)."""

    _fields_ = [
        ("ncodes", ctypes.c_uint32),
        ("codes", ctypes.POINTER(ctypes.c_uint64)),
        ("width_at_border", ctypes.c_int),
        ("total_width", ctypes.c_int),
        ("reversed_border", ctypes.c_bool),
        ("nbits", ctypes.c_uint32),
        ("bit_x", ctypes.POINTER(ctypes.c_uint32)),
        ("bit_y", ctypes.POINTER(ctypes.c_uint32)),
        ("h", ctypes.c_int32),
        ("name", ctypes.c_char_p),
        ("impl", ctypes.c_void_p),
    ]


def _wide_border_family(det: Any, family: str) -> Any:
    """A family struct of ``family`` (:data:`WIDE_BORDER`), owned by ``det``: the base family's
    codes, its data bits moved inward by the extra border cells, ``width_at_border`` and
    ``total_width`` grown by twice as many."""
    base, border = WIDE_BORDER[family]
    lib = det.libc
    create = getattr(lib, f"{base}_create")
    create.restype = ctypes.POINTER(_FamilyStruct)
    fam = create().contents
    det.tag_families[base] = ctypes.cast(ctypes.pointer(fam), ctypes.c_void_p)  # freed by pupil
    n, extra = int(fam.nbits), border - 1
    bx = (ctypes.c_uint32 * n)(*[(int(fam.bit_x[i]) + extra) % 2**32 for i in range(n)])
    by = (ctypes.c_uint32 * n)(*[(int(fam.bit_y[i]) + extra) % 2**32 for i in range(n)])
    name = ctypes.create_string_buffer(family.encode())
    wide = _FamilyStruct(
        ncodes=fam.ncodes, codes=fam.codes, width_at_border=fam.width_at_border + 2 * extra,
        total_width=fam.total_width + 2 * extra, reversed_border=fam.reversed_border, nbits=n,
        bit_x=bx, bit_y=by, h=fam.h, name=ctypes.cast(name, ctypes.c_char_p), impl=None,
    )  # fmt: skip
    det._vislog_keep = (bx, by, name, wide)  # alive as long as the detector
    return ctypes.pointer(wide)


@cache
def _family(family: str) -> tuple[int, int, bool, NDArray[np.uint64], NDArray[np.int64], Any]:
    """``(total_width, width_at_border, reversed_border, codes, bit_xy (nbits, 2), detector)``."""
    det = apriltag_detector(family)
    fam = det._vislog_keep[3] if family in WIDE_BORDER else det.tag_families[family].contents
    n = int(fam.nbits)
    codes = np.ctypeslib.as_array(fam.codes, shape=(int(fam.ncodes),)).astype(np.uint64)
    xy = np.stack(
        [
            np.ctypeslib.as_array(fam.bit_x, shape=(n,)),
            np.ctypeslib.as_array(fam.bit_y, shape=(n,)),
        ],
        axis=1,
    ).astype(np.int64)
    xy = np.where(xy >= 2**31, xy - 2**32, xy)  # uint32 fields hold negative offsets
    return int(fam.total_width), int(fam.width_at_border), bool(fam.reversed_border), codes, xy, det


def family_table(family: str) -> tuple[int, int, int]:
    """``(number of codes, total_width, width_at_border)`` as the library has them."""
    total, border, _, codes, _, _ = _family(family)
    return int(codes.size), total, border


@cache
def aruco_dictionary(family: Family) -> Any:
    """OpenCV's ``cv2.aruco.Dictionary`` of an OpenCV family: a predefined one
    (``getPredefinedDictionary``) or a :class:`~vislog.geometry.board.CustomDictionary`, built
    from its codes as ``Dictionary::readDictionary`` builds it (``getByteListFromBits`` of each
    code, its ``markersize`` and ``maxCorrectionBits``).

    Raises
    ------
    ValueError
        An AprilTag 3 family or an unknown name.
    """
    import cv2

    if isinstance(family, CustomDictionary):
        rows = [cv2.aruco.Dictionary.getByteListFromBits(code) for code in family.bits]
        return cv2.aruco.Dictionary(
            np.concatenate(rows, axis=0), family.marker_bits, family.max_correction_bits
        )
    if family not in DICTIONARIES:
        raise ValueError(f"{family!r} is not an OpenCV dictionary")
    return cv2.aruco.getPredefinedDictionary(DICTIONARIES[family][0])


def marker_bitmap(family: Family, marker_id: int) -> NDArray[np.uint8]:
    """One cell per pixel, 0 black and 255 white, ``(n, n)`` uint8, upright (row 0 north).

    OpenCV dictionaries (predefined or custom, :func:`aruco_dictionary`):
    ``generateImageMarker(dictionary, id, bits + 2)``, the black square (the marker's size)
    filling the bitmap. AprilTag 3 families: ``total_width`` cells, the
    detection square the centre ``width_at_border`` cells; its outer ring black (classic
    families, with a white ring around it) or white (data outside the border, a black ring
    around it); data bit ``i`` (most significant first) white when set at cell
    ``(bit_y[i], bit_x[i])`` from the detection square's corner. Cells that are neither ring
    nor data (the centre of ``tagCustom48h12``, the corners of the circle families) are white,
    as the paper under the library's transparent PNGs: the decoder reads none of them, and a
    nested marker is printed on that white (the library's ``apriltag_to_image`` leaves them
    black).

    Raises
    ------
    ValueError
        An unknown family or an id outside it.
    """
    if not is_apriltag3(family):
        import cv2

        if isinstance(family, CustomDictionary):
            count, bits = family.count, family.marker_bits
        elif family in DICTIONARIES:
            _, count, bits = DICTIONARIES[family]
        else:
            raise ValueError(f"unknown marker family {family!r}")
        if not 0 <= marker_id < count:
            raise ValueError(f"marker id {marker_id} is not in {family}")
        dic = aruco_dictionary(family)
        return np.asarray(cv2.aruco.generateImageMarker(dic, int(marker_id), bits + 2))
    if family not in APRILTAG3_FAMILIES:
        raise ValueError(f"unknown marker family {family!r}")
    total, border, reversed_border, codes, xy, _ = _family(family)
    if not 0 <= marker_id < codes.size:
        raise ValueError(f"marker id {marker_id} is not in {family}")
    img = np.full((total, total), 255, dtype=np.uint8)
    b0 = (total - border) // 2
    white = b0 if reversed_border else b0 - 1
    black = [2 * b0 - 1 - white] + ([b0 + 1] if family in WIDE_BORDER else [])
    for r, value in ((white, 255), *((k, 0) for k in black)):  # the white and black rings
        img[r, r : total - r] = img[total - 1 - r, r : total - r] = value
        img[r : total - r, r] = img[r : total - r, total - 1 - r] = value
    code = int(codes[marker_id])
    n = xy.shape[0]
    on = np.array([(code >> (n - 1 - i)) & 1 for i in range(n)], dtype=bool)
    img[xy[:, 1] + b0, xy[:, 0] + b0] = np.where(on, 255, 0).astype(np.uint8)
    return img
