"""Marker bitmaps against the AprilTag 3 C library (pupil-apriltags) and OpenCV."""

from __future__ import annotations

import ctypes

import cv2
import numpy as np
import pytest

from vislog.geometry.board import APRILTAG3_FAMILIES, marker_cells
from vislog.io.tags import (
    APRILTAG_TO_OPENCV,
    _family,
    apriltag_detector,
    family_table,
    marker_bitmap,
)


def _library_image(family: str, idx: int) -> np.ndarray:
    """The library's own ``apriltag_to_image`` bitmap."""
    from pupil_apriltags.bindings import _ImageU8

    det = _family(family)[5]
    det.libc.apriltag_to_image.restype = ctypes.POINTER(_ImageU8)
    im = det.libc.apriltag_to_image(det.tag_families[family], idx).contents
    return np.ctypeslib.as_array(im.buf, shape=(im.height, im.stride))[:, : im.width].copy()


def _upright(bitmap: np.ndarray, cell_px: int = 10, margin: int = 30) -> np.ndarray:
    big = cv2.resize(bitmap, (bitmap.shape[1] * cell_px,) * 2, interpolation=cv2.INTER_NEAREST)
    return np.pad(big, margin, constant_values=255)


@pytest.mark.parametrize("family", list(APRILTAG3_FAMILIES))
def test_the_family_table_is_the_librarys(family: str) -> None:
    assert family_table(family) == APRILTAG3_FAMILIES[family]
    assert marker_cells(family) == APRILTAG3_FAMILIES[family][1:]


@pytest.mark.parametrize("family", list(APRILTAG3_FAMILIES))
def test_the_library_decodes_each_bitmap_upright_with_its_corner_order(family: str) -> None:
    total, border = APRILTAG3_FAMILIES[family][1:]
    n_codes = APRILTAG3_FAMILIES[family][0]
    det = apriltag_detector(family)
    for idx in (0, 1, n_codes // 2, n_codes - 1):
        found = det.detect(_upright(marker_bitmap(family, idx)))
        assert [(d.tag_id, d.hamming) for d in found] == [(idx, 0)]
        # the detection square, in the library's pixels (centres at +0.5): its TL corner
        lo, hi = 30 + 10 * (total - border) // 2, 30 + 10 * (total + border) // 2
        tl_tr_br_bl = found[0].corners[APRILTAG_TO_OPENCV]
        expect = [[lo, lo], [hi, lo], [hi, hi], [lo, hi]]
        np.testing.assert_allclose(tl_tr_br_bl, expect, atol=0.3)


@pytest.mark.parametrize(
    "family", ["tagCircle21h7", "tagCircle49h12", "tagCustom48h12", "tagStandard41h12",
               "tagStandard52h13"],
)  # fmt: skip
def test_bitmaps_match_apriltag_to_image_on_every_cell_the_decoder_reads(family: str) -> None:
    for idx in (0, 5, 37):
        lib, mine = _library_image(family, idx), marker_bitmap(family, idx)
        differ = lib != mine
        # only cells the library leaves unset (black) differ: white paper here
        assert np.all(mine[differ] == 255) and np.all(lib[differ] == 0)
        if family == "tagCustom48h12":  # its data-free 2 x 2 centre, and nothing else
            assert np.argwhere(differ).tolist() == [[4, 4], [4, 5], [5, 4], [5, 5]]


def test_opencvs_apriltag_36h11_is_the_library_tag_turned_180_degrees() -> None:
    dic = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    for idx in (0, 5, 586):
        cv = np.asarray(cv2.aruco.generateImageMarker(dic, idx, 8))
        lib = marker_bitmap("tag36h11", idx)[1:-1, 1:-1]  # inside the white ring
        assert not np.array_equal(cv, lib)
        assert np.array_equal(cv, np.rot90(lib, 2))


def test_one_detector_per_family_and_sharpening_kept() -> None:
    det = apriltag_detector("tagCustom48h12")
    assert det.tag_detector_ptr.contents.decode_sharpening == pytest.approx(0.25)
    assert list(det.tag_families) == ["tagCustom48h12"]
    img = np.concatenate(
        [_upright(marker_bitmap("tagCustom48h12", 3)), _upright(marker_bitmap("tag36h11", 4))],
        axis=1,
    )
    assert [d.tag_id for d in det.detect(img)] == [3]
    assert [d.tag_id for d in apriltag_detector("tag36h11").detect(img)] == [4]
    with pytest.raises(ValueError, match="not an AprilTag 3 family"):
        apriltag_detector("DICT_4X4_50")
