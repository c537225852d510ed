"""AprilTag 3 boards: family names, prints, and which tags may nest (pure geometry)."""

from __future__ import annotations

import numpy as np
import pytest

from vislog.geometry.board import (
    Board,
    hole_side_m,
    marker_cells,
    marker_family,
    nested_layout,
    pad_layout,
)


def _board(family: str, centres: list[list[float]], sizes: list[float]) -> Board:
    return Board(
        dictionary=family, marker_ids=np.arange(len(sizes)), centres_m=np.array(centres),
        sizes_m=np.array(sizes),
    )  # fmt: skip


def test_family_names() -> None:
    assert marker_family("TAGSTANDARD41H12") == "tagStandard41h12"
    assert marker_family("dict_4x4_50") == "DICT_4X4_50"
    with pytest.raises(ValueError, match="closest: tagStandard41h12"):
        marker_family("tagStandard41h13")


def test_a_tag_fits_only_the_empty_centre_of_tagcustom48h12() -> None:
    # host of size 0.6: print 1.0, centre 0.2 wide; a guest whose print is 0.2 (size 0.12)
    b = _board("tagCustom48h12", [[0, 0], [0, 0]], [0.6, 0.12])
    assert b.pad_size_m == pytest.approx(1.0)  # the host's print
    assert hole_side_m("tagCustom48h12", 0.6) == pytest.approx(0.2)
    with pytest.raises(ValueError, match="overlap"):  # a guest a little too big
        _board("tagCustom48h12", [[0, 0], [0, 0]], [0.6, 0.125])
    with pytest.raises(ValueError, match="overlap"):  # off the centre
        _board("tagCustom48h12", [[0, 0], [0.01, 0]], [0.6, 0.12])
    with pytest.raises(ValueError, match="overlap"):  # 41h12 has data in its centre
        _board("tagStandard41h12", [[0, 0], [0, 0]], [0.5, 0.05])


def test_prints_not_squares_must_not_overlap() -> None:
    # 41h12 of size 0.1 prints 0.18 wide: centres 0.15 apart overlap, 0.18 apart do not
    with pytest.raises(ValueError, match="overlap"):
        _board("tagStandard41h12", [[0, 0], [0, 0.15]], [0.1, 0.1])
    _board("tagStandard41h12", [[0, 0], [0, 0.18]], [0.1, 0.1])
    assert marker_cells("tagStandard41h12") == (9, 5)


def test_nested_layout_and_pad_layouts_of_apriltag_families() -> None:
    lay = nested_layout(1.2)
    b = lay.board
    assert b.dictionary == "tagCustom48h12" and b.pad_size_m == 1.2
    prints = b.sizes_m * 10 / 6
    np.testing.assert_allclose(prints, [1.08, 0.216, 0.0432])
    np.testing.assert_allclose(prints[1:], hole_side_m("tagCustom48h12", b.sizes_m[:-1]))
    for layout in ("grid", "nested"):
        g = pad_layout(layout, 1.0, "tagCircle21h7")
        aruco = pad_layout(layout, 1.0, "DICT_4X4_50")
        # the tags' prints take the markers' squares' places
        np.testing.assert_allclose(g.board.centres_m, aruco.board.centres_m)
