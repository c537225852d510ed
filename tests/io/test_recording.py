"""Recording reader: every container and encoding, images in stamp order, never log_time."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _bag_fixtures import WRITERS, Msg, camera_info, image_stream, write_rosbag2

from vislog.io.recording import open_recording

KINDS = sorted(WRITERS)


def _by_stamp(msgs: list[Msg]) -> list[Msg]:
    return sorted(msgs, key=lambda m: m.fields["stamp_ns"])


@pytest.mark.parametrize("writer", KINDS)
def test_images_come_in_stamp_order_with_their_payloads(tmp_path: Path, writer: str) -> None:
    # The file holds the messages in a shuffled order of stamps, with log_time on another
    # clock: frames must follow header.stamp / timestamp, and t_ns must be the stamp.
    imgs = image_stream("/cam/image_raw/compressed", 25, shuffle_log=True, seed=3)
    msgs = [*imgs, camera_info("/cam/camera_info", imgs[0].fields["stamp_ns"])]
    path = WRITERS[writer](tmp_path, msgs)
    with open_recording(path) as rec:
        assert rec.image_topic == "/cam/image_raw/compressed"
        got = list(rec.iter_images())
        assert not rec.truncated
    want = _by_stamp(imgs)
    assert [g.frame for g in got] == list(range(25))
    assert [g.t_ns for g in got] == [m.fields["stamp_ns"] for m in want]
    assert [bytes(g.data) for g in got] == [m.fields["data"] for m in want]
    assert [g.log_time_ns for g in got] == [m.log_time_ns for m in want]
    assert all(g.t_ns != g.log_time_ns for g in got)
    assert {g.format for g in got} == {"jpeg"}
    assert {g.kind for g in got} == {"compressed"}
    assert {g.frame_id for g in got} == {"cam_optical"}
    assert any("out of stamp order" in n for n in rec.notes)


@pytest.mark.parametrize("writer", KINDS)
def test_raw_image_fields(tmp_path: Path, writer: str) -> None:
    rng = np.random.default_rng(1)
    w, h, step = 5, 3, 16  # rows padded beyond 5 * 3 bytes
    data = rng.integers(0, 256, h * step, dtype=np.uint8).tobytes()
    f = {"stamp_ns": 5_000_000_123, "frame_id": "c", "encoding": "bgr8", "width": w, "height": h}
    msgs = [Msg("/cam/image_raw", "raw", 7, {**f, "step": step, "data": data})]
    path = WRITERS[writer](tmp_path, msgs)
    with open_recording(path) as rec:
        (img,) = list(rec.iter_images())
    assert (img.kind, img.encoding, img.width, img.height, img.step) == ("raw", "bgr8", w, h, step)
    assert img.t_ns == 5_000_000_123
    assert not img.is_bigendian
    assert bytes(img.data) == data


def test_ordered_bag_holds_one_message_at_a_time(tmp_path: Path) -> None:
    # In stamp order in the file: the stream yields each message before reading the next.
    imgs = image_stream("/cam/image_raw/compressed", 10)
    path = write_rosbag2(tmp_path / "bag", imgs)
    with open_recording(path) as rec:
        it = rec.iter_images()
        first = next(it)
        assert first.frame == 0
        assert first.t_ns == imgs[0].fields["stamp_ns"]
        assert not any("out of stamp order" in n for n in rec.notes)
        assert len([first, *it]) == 10


def test_zstd_chunks_and_split_files(tmp_path: Path) -> None:
    from mcap.reader import make_reader

    imgs = image_stream("/cam/image_raw/compressed", 30, size=60_000, shuffle_log=True, seed=5)
    path = write_rosbag2(tmp_path / "bag", imgs, split_at=[10, 20])
    files = sorted(path.glob("*.mcap"))
    assert len(files) == 3
    with files[0].open("rb") as fh:
        chunks = make_reader(fh).get_summary().chunk_indexes
    assert chunks
    assert {c.compression for c in chunks} == {"zstd"}
    with open_recording(path) as rec:
        assert rec.kind == "rosbag2 (mcap)"
        got = list(rec.iter_images())
    assert [g.t_ns for g in got] == [m.fields["stamp_ns"] for m in _by_stamp(imgs)]
    assert [bytes(g.data) for g in got] == [m.fields["data"] for m in _by_stamp(imgs)]


def test_whole_file_zstd_compression(tmp_path: Path) -> None:
    imgs = image_stream("/cam/image_raw/compressed", 6, shuffle_log=True, seed=2)
    path = write_rosbag2(tmp_path / "bag", imgs, file_compression=True, split_at=[3])
    assert len(list(path.glob("*.mcap.zstd"))) == 2
    with open_recording(path) as rec:
        got = list(rec.iter_images())
    assert [bytes(g.data) for g in got] == [m.fields["data"] for m in _by_stamp(imgs)]


@pytest.mark.parametrize("writer", KINDS)
def test_memory_is_flat_in_the_bag_length(tmp_path: Path, writer: str) -> None:
    # 300 images of 50 kB (15 MB): the stream holds about one chunk (1 MiB) at a time.
    import tracemalloc

    path = WRITERS[writer](tmp_path, image_stream("/cam/image_raw/compressed", 300, size=50_000))
    tracemalloc.start()
    try:
        with open_recording(path) as rec:
            n = sum(len(m.data) for m in rec.iter_images())
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert n == 300 * 50_000
    assert peak < 7_000_000


def test_sqlite3_split_files(tmp_path: Path) -> None:
    imgs = image_stream("/cam/image_raw/compressed", 12)
    path = write_rosbag2(tmp_path / "bag", imgs, storage="sqlite3", split_at=[6])
    assert len(list(path.glob("*.db3"))) == 2
    with open_recording(path) as rec:
        assert rec.kind == "rosbag2 (sqlite3)"
        assert [g.frame for g in rec.iter_images()] == list(range(12))


def test_single_files_of_a_bag_open_alone(tmp_path: Path) -> None:
    imgs = image_stream("/cam/image_raw/compressed", 4)
    for storage in ("mcap", "sqlite3"):
        d = write_rosbag2(tmp_path / storage, imgs, storage=storage)
        (f,) = [p for p in d.iterdir() if p.suffix in (".mcap", ".db3")]
        with open_recording(f) as rec:
            assert [g.t_ns for g in rec.iter_images()] == [m.fields["stamp_ns"] for m in imgs]


def test_summary_lists_topics_and_uses(tmp_path: Path) -> None:
    imgs = image_stream("/cam/image_raw/compressed", 31)
    pose = [
        Msg(
            "/mocap/pose",
            "pose",
            m.log_time_ns,
            {
                "stamp_ns": m.fields["stamp_ns"],
                "frame_id": "map",
                "p": [0, 0, 1],
                "q_wxyz": [1, 0, 0, 0],
            },
        )
        for m in imgs
    ]
    msgs = [*imgs, camera_info("/cam/camera_info", imgs[0].fields["stamp_ns"]), *pose]
    path = write_rosbag2(tmp_path / "bag", sorted(msgs, key=lambda m: m.log_time_ns))
    with open_recording(path) as rec:
        text = rec.summary()
        duration = rec.duration_s
    lines = text.splitlines()
    row = next(line for line in lines if line.startswith("/cam/image_raw/compressed"))
    assert row.split()[1:3] == ["sensor_msgs/msg/CompressedImage", "31"]
    # 31 messages over 30 periods of 1/30 s (log-time jitter < 1 us)
    assert float(row.split()[3]) == pytest.approx(30.0, abs=0.01)
    assert duration == pytest.approx(1.0, abs=1e-5)
    assert "images: /cam/image_raw/compressed" in lines
    assert "calibration: /cam/camera_info (paired by name)" in lines
    assert "truth: /mocap/pose" in lines
    assert any(line.startswith("/cam/camera_info") and line.split()[2] == "1" for line in lines)
    assert "metadata.yaml" not in text
