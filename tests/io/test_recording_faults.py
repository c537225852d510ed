"""Recording reader: truncated and corrupt files, missing split files, what is not a recording."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _bag_fixtures import image_stream, write_foxglove_json, write_rosbag1, write_rosbag2

from vislog.errors import InputError
from vislog.io.recording import is_recording, open_recording

N = 40


def _complete_chunks_count(path: Path, cut: int) -> int:
    """Messages in the chunks that end before ``cut``, from the intact file's chunk index."""
    from mcap.reader import make_reader

    with path.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    ends = [
        c.message_end_time
        for c in summary.chunk_indexes
        if c.chunk_start_offset + c.chunk_length <= cut
    ]
    assert len(summary.chunk_indexes) >= 3
    return max(ends, default=-1)


@pytest.mark.parametrize("container", ["rosbag2-mcap", "foxglove-json"])
def test_truncated_mcap_yields_every_complete_chunk(tmp_path: Path, container: str) -> None:
    imgs = image_stream("/cam/image_raw/compressed", N, size=100_000, seed=4)
    if container == "rosbag2-mcap":
        bag = write_rosbag2(tmp_path / "bag", imgs)
        (f,) = bag.glob("*.mcap")
    else:
        bag = f = write_foxglove_json(tmp_path / "rec.mcap", imgs, chunk_size=600_000)
    data = f.read_bytes()
    cut = int(len(data) * 0.6)
    last_end = _complete_chunks_count(f, cut)
    want = [m for m in imgs if m.log_time_ns <= last_end]
    assert 0 < len(want) < N
    f.write_bytes(data[:cut])
    with open_recording(bag) as rec:
        got = list(rec.iter_images())
        assert rec.truncated
        assert any("truncated or corrupt" in n and str(f) in n for n in rec.notes)
    assert [bytes(g.data) for g in got] == [m.fields["data"] for m in want]
    assert [g.frame for g in got] == list(range(len(want)))


def test_corrupt_chunk_ends_the_stream_with_the_flag(tmp_path: Path) -> None:
    # The mcap writer stores chunk CRCs (rosbags writes 0: no check possible); random payloads
    # lie in raw zstd blocks, so only the CRC tells the damage.
    from mcap.reader import make_reader

    imgs = image_stream("/cam/image_raw/compressed", N, size=100_000, seed=6)
    bag = f = write_foxglove_json(tmp_path / "rec.mcap", imgs, chunk_size=600_000)
    with f.open("rb") as fh:
        chunks = make_reader(fh).get_summary().chunk_indexes
    data = bytearray(f.read_bytes())
    second = chunks[1]
    mid = second.chunk_start_offset + second.chunk_length // 2
    data[mid : mid + 64] = bytes(64)  # zeros inside the second chunk
    f.write_bytes(bytes(data))
    with open_recording(bag) as rec:
        got = list(rec.iter_images())
        assert rec.truncated
    want = [m for m in imgs if m.log_time_ns <= chunks[0].message_end_time]
    assert [bytes(g.data) for g in got] == [m.fields["data"] for m in want]


def test_truncated_ros1_bag_is_read_linearly(tmp_path: Path) -> None:
    imgs = image_stream("/cam/image_raw/compressed", N, size=100_000, seed=7)
    bag = write_rosbag1(tmp_path / "rec.bag", imgs)
    data = bag.read_bytes()
    cut = data[: int(len(data) * 0.6)]
    bag.write_bytes(cut)
    with open_recording(bag) as rec:
        got = list(rec.iter_images())
        assert rec.truncated
        assert any("read it linearly" in n for n in rec.notes)
    k = len(got)
    assert 0 < k < N
    assert [bytes(g.data) for g in got] == [m.fields["data"] for m in imgs[:k]]
    # Uncompressed chunks: every message whose payload lies whole in the file is there.
    assert cut.find(imgs[k - 1].fields["data"]) > 0
    assert cut.find(imgs[k].fields["data"]) == -1


@pytest.mark.parametrize("compression", ["bz2", "lz4"])
def test_truncated_compressed_ros1_bag(tmp_path: Path, compression: str) -> None:
    imgs = image_stream("/cam/image_raw/compressed", N, size=100_000, seed=8)
    bag = write_rosbag1(tmp_path / "rec.bag", imgs, compression=compression)
    bag.write_bytes(bag.read_bytes()[: int(bag.stat().st_size * 0.6)])
    with open_recording(bag) as rec:
        got = list(rec.iter_images())
        assert rec.truncated
    assert 0 < len(got) < N
    assert [bytes(g.data) for g in got] == [m.fields["data"] for m in imgs[: len(got)]]


def test_intact_ros1_bag_is_not_flagged(tmp_path: Path) -> None:
    bag = write_rosbag1(tmp_path / "rec.bag", image_stream("/cam/image_raw/compressed", 5))
    with open_recording(bag) as rec:
        assert len(list(rec.iter_images())) == 5
        assert not rec.truncated
        assert rec.notes == []


def test_missing_split_file_is_named(tmp_path: Path) -> None:
    imgs = image_stream("/cam/image_raw/compressed", 9)
    bag = write_rosbag2(tmp_path / "bag", imgs, split_at=[3, 6])
    (bag / "bag_1.mcap").unlink()
    with pytest.raises(
        InputError, match=r"split file .*bag_1\.mcap listed in metadata\.yaml is missing"
    ):
        open_recording(bag)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda p: p / "nothing", r"does not exist"),
        (lambda p: (p / "d").mkdir() or p / "d", r"without metadata\.yaml"),
        (
            lambda p: (p / "x.txt").write_text("hello") and p / "x.txt",
            r"not a recording vislog reads",
        ),
    ],
)
def test_not_a_recording(tmp_path: Path, make: object, match: str) -> None:
    with pytest.raises(InputError, match=match):
        open_recording(make(tmp_path))  # type: ignore[operator]


def test_truncated_sqlite3_bag_is_a_clear_error(tmp_path: Path) -> None:
    bag = write_rosbag2(
        tmp_path / "bag",
        image_stream("/cam/image_raw/compressed", N, size=50_000),
        storage="sqlite3",
    )
    (f,) = bag.glob("*.db3")
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    with pytest.raises(InputError, match=r"cannot read recording"):
        open_recording(bag)


def test_is_recording_tells_bags_from_vislog_logs(tmp_path: Path) -> None:
    from _io_fixtures import make_tracks

    from vislog.io.logs.mcap import write_log

    imgs = image_stream("/cam/image_raw/compressed", 3)
    write_log(tmp_path / "tracks.mcap", tracks=make_tracks(np.random.default_rng(0), 3, 4))
    (tmp_path / "tracks.csv").write_text("t_ns,frame,feature_id,u_px,v_px\n")
    assert not is_recording(tmp_path / "tracks.mcap")
    assert not is_recording(tmp_path / "tracks.csv")
    assert not is_recording(tmp_path / "missing.bag")
    assert is_recording(write_foxglove_json(tmp_path / "rec.mcap", imgs))
    assert is_recording(write_rosbag1(tmp_path / "rec.bag", imgs))
    bag = write_rosbag2(tmp_path / "bag", imgs, storage="sqlite3")
    assert is_recording(bag)
    assert is_recording(next(bag.glob("*.db3")))
