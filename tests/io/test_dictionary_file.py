"""ArUco dictionary files (OpenCV's ``readDictionary``/``writeDictionary`` format) and board
references that name one.

Oracle: OpenCV itself, ``cv2.aruco.Dictionary.readDictionary``/``writeDictionary`` through
``cv2.FileStorage`` (vislog parses and writes the file without OpenCV), ``cv2.aruco.GridBoard``
for the layout, and the tutorial's own file (tests/data/photos/opencv_gridboard).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from vislog.errors import ConfigError
from vislog.geometry.board import CustomDictionary
from vislog.io.config.dictionary_file import read_dictionary_file, write_dictionary_file
from vislog.io.config.reference import board_reference_yaml, load_reference
from vislog.io.tags import aruco_dictionary, marker_bitmap

TUTORIAL = Path(__file__).parents[1] / "data" / "photos" / "opencv_gridboard"


def _cv_read(path: Path) -> cv2.aruco.Dictionary:
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    dic = cv2.aruco.Dictionary()
    assert dic.readDictionary(fs.root())
    fs.release()
    return dic


@pytest.fixture(scope="module")
def extended() -> cv2.aruco.Dictionary:
    """A dictionary OpenCV generates (24 markers of 5 x 5 bits, seeded), with 1 correctable bit."""
    dic = cv2.aruco.extendDictionary(24, 5, randomSeed=7)
    dic.maxCorrectionBits = 1
    return dic


def test_the_tutorial_file_reads_as_opencv_reads_it() -> None:
    mine = read_dictionary_file(TUTORIAL / "tutorial_dict.yml")
    theirs = _cv_read(TUTORIAL / "tutorial_dict.yml")
    assert (mine.count, mine.marker_bits, mine.max_correction_bits) == (35, 6, 0)
    assert theirs.markerSize == 6
    np.testing.assert_array_equal(aruco_dictionary(mine).bytesList, theirs.bytesList)


def test_vislog_reads_what_opencv_writes(tmp_path: Path, extended: cv2.aruco.Dictionary) -> None:
    fs = cv2.FileStorage(str(tmp_path / "d.yml"), cv2.FILE_STORAGE_WRITE)
    extended.writeDictionary(fs)
    fs.release()
    mine = read_dictionary_file(tmp_path / "d.yml")
    assert (mine.count, mine.marker_bits, mine.max_correction_bits) == (24, 5, 1)
    np.testing.assert_array_equal(aruco_dictionary(mine).bytesList, extended.bytesList)
    for k in (0, 23):  # the codes, bit for bit, as OpenCV holds them (1 white)
        want = cv2.aruco.Dictionary.getBitsFromByteList(extended.bytesList[k : k + 1], 5)
        np.testing.assert_array_equal(mine.bits[k], want)


def test_opencv_reads_what_vislog_writes(tmp_path: Path, extended: cv2.aruco.Dictionary) -> None:
    bits = np.stack(
        [cv2.aruco.Dictionary.getBitsFromByteList(extended.bytesList[k : k + 1], 5)
         for k in range(24)]
    )  # fmt: skip
    write_dictionary_file(tmp_path / "w.yml", CustomDictionary(source="x", bits=bits,
                                                               max_correction_bits=1))  # fmt: skip
    theirs = _cv_read(tmp_path / "w.yml")
    assert (theirs.markerSize, theirs.maxCorrectionBits) == (5, 1)
    np.testing.assert_array_equal(theirs.bytesList, extended.bytesList)


def test_markers_are_opencvs_drawing_of_the_codes() -> None:
    mine = read_dictionary_file(TUTORIAL / "tutorial_dict.yml")
    theirs = _cv_read(TUTORIAL / "tutorial_dict.yml")
    for k in (0, 17, 34):
        np.testing.assert_array_equal(
            marker_bitmap(mine, k), cv2.aruco.generateImageMarker(theirs, k, 8)
        )
    with pytest.raises(ValueError, match="marker id 35"):
        marker_bitmap(mine, 35)


GOOD = '%YAML:1.0\n---\nnmarkers: 2\nmarkersize: 3\nmarker_0: "100110000"\nmarker_1: "111000110"\n'


@pytest.mark.parametrize(
    ("text", "field"),
    [
        (None, "does not exist"),
        ("%YAML:1.0\n---\nnmarkers: [1\n", "not valid YAML"),
        ("%YAML:1.0\n---\n- 1\n", "not a mapping"),
        (GOOD.replace("nmarkers: 2\n", ""), "nmarkers is missing"),
        (GOOD.replace("markersize: 3", "markersize: three"), "markersize must be an integer"),
        (GOOD.replace("nmarkers: 2", "nmarkers: 3"), "marker_2 is missing"),
        (GOOD.replace('"111000110"', '"11100011"'), "marker_1 must be 9 characters"),
        (GOOD.replace('"111000110"', '"1110x0110"'), "with others than 0/1"),
        (GOOD + "maxCorrectionBits: -1\n", "maxCorrectionBits"),
        # marker_1 is marker_0 turned by 90 degrees: the detector could not tell them apart
        (GOOD.replace('"111000110"', '"011010000"'), "marker_1 is marker_0 turned by"),
    ],
)
def test_a_bad_file_names_the_file_and_the_field(
    tmp_path: Path, text: str | None, field: str
) -> None:
    path = tmp_path / "d.yml"
    if text is not None:
        path.write_text(text)
    with pytest.raises(ConfigError) as err:
        read_dictionary_file(path)
    assert str(path) in str(err.value) and field in str(err.value), err.value


def test_the_good_example_is_what_opencv_reads(tmp_path: Path) -> None:
    """The fixture of the bad-file cases is itself a file that both read alike."""
    (tmp_path / "d.yml").write_text(GOOD)
    np.testing.assert_array_equal(
        aruco_dictionary(read_dictionary_file(tmp_path / "d.yml")).bytesList,
        _cv_read(tmp_path / "d.yml").bytesList,
    )


def test_a_gridboard_names_its_dictionary_relative_to_its_yaml(tmp_path: Path) -> None:
    """``gridboard: {dictionary: dicts/tutorial_dict.yml}`` from another working directory:
    the file beside the YAML is read, the corners are OpenCV's GridBoard's (in w), and the
    YAML vislog writes for the board names the file again, relative to where it is written."""
    (tmp_path / "refs" / "dicts").mkdir(parents=True)
    shutil.copy(TUTORIAL / "tutorial_dict.yml", tmp_path / "refs" / "dicts")
    (tmp_path / "refs" / "ref.yaml").write_text(
        "distance_m: 1.0\ngridboard: {dictionary: dicts/tutorial_dict.yml, markers_x: 5, "
        "markers_y: 7, marker_length_m: 0.04, separation_m: 0.01}\n"
    )
    ref = load_reference(tmp_path / "refs" / "ref.yaml")
    assert ref.board is not None and isinstance(ref.board.dictionary, CustomDictionary)
    cvb = cv2.aruco.GridBoard((5, 7), 0.04, 0.01, _cv_read(TUTORIAL / "tutorial_dict.yml"))
    obj = np.asarray(cvb.getObjPoints(), np.float64)[..., :2]  # (35, 4, 2), x right, y down
    w, h = 5 * 0.04 + 4 * 0.01, 7 * 0.04 + 6 * 0.01
    want = np.stack([h / 2 - obj[..., 1], obj[..., 0] - w / 2], axis=-1)
    np.testing.assert_allclose(ref.board.corners_m(), want, atol=1e-7)
    (tmp_path / "out").mkdir()
    text = board_reference_yaml(ref.board, yaml_dir=tmp_path / "out")
    assert 'dictionary: "../refs/dicts/tutorial_dict.yml"' in text
    (tmp_path / "out" / "again.yaml").write_text(text)
    again = load_reference(tmp_path / "out" / "again.yaml")
    assert again.board is not None
    np.testing.assert_array_equal(again.board.dictionary.bits, ref.board.dictionary.bits)


def test_a_reference_with_a_bad_dictionary_file_names_both(tmp_path: Path) -> None:
    (tmp_path / "d.yml").write_text(GOOD.replace("nmarkers: 2", "nmarkers: 5"))
    (tmp_path / "ref.yaml").write_text(
        "distance_m: 1.0\nboard:\n  dictionary: d.yml\n  markers:\n"
        "    - {id: 0, x_m: 0.0, y_m: 0.0, size_m: 0.1}\n"
    )
    with pytest.raises(ConfigError) as err:
        load_reference(tmp_path / "ref.yaml")
    msg = str(err.value)
    assert "ref.yaml" in msg and "board.dictionary" in msg and "marker_2 is missing" in msg
    assert str(tmp_path / "d.yml") in msg
