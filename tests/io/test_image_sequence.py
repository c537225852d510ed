"""Listing and timing photos and image sequences (vislog.io.recording.image_sequence).

Layouts written by the tests as the datasets store them (``docs/log-format.md``): EuRoC/ASL
``mav0/cam0/data/<t_ns>.png`` with its ``data.csv``, TUM RGB-D ``rgb/`` with ``rgb.txt``, frame
numbers with ``--fps``, and names that say nothing. The truth is the stamps the test wrote.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vislog.errors import InputError
from vislog.io.inputs import TRACK_LOG, InputKind, open_input
from vislog.io.recording.image_sequence import is_image_input, list_image_sequence

T0_NS = 1403636579763555584  # a EuRoC MH_01 stamp


def _touch(folder: Path, names: list[str]) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for n in names:
        (folder / n).write_bytes(b"\x89PNG not really")
        out.append(folder / n)
    return out


def test_euroc_cam0_times_from_data_csv(tmp_path: Path) -> None:
    t = T0_NS + np.arange(5) * 50_000_000  # 20 Hz
    cam0 = tmp_path / "mav0" / "cam0"
    _touch(cam0 / "data", [f"{v}.png" for v in t[::-1]])  # created in reverse order
    (cam0 / "data.csv").write_text(
        "#timestamp [ns],filename\n" + "".join(f"{v},{v}.png\n" for v in t)
    )
    (cam0 / "sensor.yaml").write_text("sensor_type: camera\n")
    for spec in (cam0, cam0 / "data"):
        seq = list_image_sequence(str(spec))
        assert seq.time_source == "data_csv"
        assert seq.t_ns.tolist() == t.tolist()
        assert [p.name for p in seq.paths] == [f"{v}.png" for v in t]
        assert seq.fps == pytest.approx(20.0)


def test_nanosecond_names_without_data_csv(tmp_path: Path) -> None:
    t = T0_NS + np.array([0, 33_333_333, 66_666_667])
    _touch(tmp_path / "data", [f"{v}.png" for v in t])
    seq = list_image_sequence(str(tmp_path / "data"))
    assert seq.time_source == "names" and seq.t_ns.tolist() == t.tolist()


def test_data_csv_missing_an_image_is_one_clear_error(tmp_path: Path) -> None:
    _touch(tmp_path / "cam0" / "data", ["100000000000.png", "100050000000.png"])
    (tmp_path / "cam0" / "data.csv").write_text(
        "#timestamp [ns],filename\n100000000000,100000000000.png\n"
    )
    with pytest.raises(InputError, match=r"data\.csv: has no row for 100050000000\.png"):
        list_image_sequence(str(tmp_path / "cam0"))


def test_tum_rgb_txt_beside_the_folder(tmp_path: Path) -> None:
    stamps = ["1305031102.175304", "1305031102.211214", "1305031102.243211"]
    _touch(tmp_path / "rgb", [f"{s}.png" for s in stamps])
    (tmp_path / "rgb.txt").write_text(
        "# color images\n# file: 'rgbd_dataset_freiburg1_xyz.bag'\n# timestamp filename\n"
        + "".join(f"{s} rgb/{s}.png\n" for s in stamps)
    )
    seq = list_image_sequence(str(tmp_path / "rgb"))
    assert seq.time_source == "rgb_txt"
    # exact decimal conversion: 1305031102.175304 s = 1305031102175304000 ns
    assert seq.t_ns.tolist() == [int(s.replace(".", "")) * 1000 for s in stamps]


def test_frame_numbers_with_fps_and_without(tmp_path: Path) -> None:
    names = ["frame_2.jpg", "frame_10.jpg", "frame_1.jpg", "notes.txt"]
    _touch(tmp_path, names)
    seq = list_image_sequence(str(tmp_path), fps=25.0)
    assert [p.name for p in seq.paths] == ["frame_1.jpg", "frame_2.jpg", "frame_10.jpg"]
    assert seq.time_source == "fps" and seq.t_ns.tolist() == [0, 40_000_000, 80_000_000]
    seq = list_image_sequence(str(tmp_path))
    assert seq.time_source == "unknown" and seq.t_ns.tolist() == [0, 10**9, 2 * 10**9]
    assert any("time_unknown" in w for w in seq.warnings)
    # zero-padded frame numbers are not nanoseconds
    _touch(tmp_path / "kitti", ["000000.png", "000001.png"])
    assert list_image_sequence(str(tmp_path / "kitti")).time_source == "unknown"


def test_glob_single_image_and_empty_folder(tmp_path: Path) -> None:
    _touch(tmp_path, ["b.png", "a.png", "c.jpg"])
    seq = list_image_sequence(str(tmp_path / "*.png"))
    assert [p.name for p in seq.paths] == ["a.png", "b.png"]
    one = list_image_sequence(str(tmp_path / "c.jpg"))
    assert [p.name for p in one.paths] == ["c.jpg"] and one.t_ns.tolist() == [0]
    (tmp_path / "empty").mkdir()
    empty = list_image_sequence(str(tmp_path / "empty"))
    assert empty.paths == () and "image_decode_failed" in empty.warnings[0]
    assert list_image_sequence(str(tmp_path / "*.tiff")).paths == ()
    with pytest.raises(InputError, match="no such file or folder"):
        list_image_sequence(str(tmp_path / "gone"))
    with pytest.raises(InputError, match="--fps"):
        list_image_sequence(str(tmp_path), fps=0.0)


def test_the_input_boundary_calls_them_images(tmp_path: Path) -> None:
    _touch(tmp_path, ["a.png"])
    for spec in (tmp_path, tmp_path / "a.png", tmp_path / "*.png"):
        assert is_image_input(str(spec))
        assert open_input(str(spec), wording=TRACK_LOG).kind is InputKind.IMAGES
    (tmp_path / "t.csv").write_text("t_s,frame\n")
    assert not is_image_input(str(tmp_path / "t.csv"))
