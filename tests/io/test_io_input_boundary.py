"""The one input boundary (``vislog.io.inputs``): sniffing, opening, reading, and that it is one."""

from __future__ import annotations

import os
import re
import threading
from pathlib import Path

import numpy as np
import pytest
from _io_fixtures import make_tracks

import vislog
from vislog.data import TrackLog
from vislog.errors import InputError
from vislog.io.inputs import (
    INPUT,
    LOG,
    TRACK_LOG,
    InputKind,
    open_input,
    sniff_input,
)
from vislog.io.logs.mcap import MCAP_MAGIC, read_log, write_log
from vislog.io.logs.read import read_input
from vislog.io.logs.tracks_csv import write_tracks_csv

FIELDS = ("t_ns", "frame", "feature_id", "u_px", "v_px", "du_pxps", "dv_pxps")


def _same_tracks(a: TrackLog, b: TrackLog) -> None:
    for k in FIELDS:
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)


@pytest.mark.parametrize(
    ("head", "suffix", "kind"),
    [
        (MCAP_MAGIC + b"\x01\x00", "", InputKind.MCAP),
        (MCAP_MAGIC, ".csv", InputKind.MCAP),  # content wins over a wrong suffix
        (b"anything", ".MP4", InputKind.VIDEO),
        (b"PAR1\x15\x04", "", InputKind.PARQUET),
        (b"", "", InputKind.EMPTY),
        (b" \n\t\n", "", InputKind.EMPTY),
        (b"t_s,frame\x00", "", InputKind.BINARY),
        (b"# tum\n1.0 0 0 0 0 0 0 1\n", "", InputKind.TUM),
        (b"t_s,frame,feature_id,u_px,v_px\n0,0,1,2,3\n", "", InputKind.CSV),
        (b"1 2 3\n", "", InputKind.CSV),
        (b' {"t_s": 0}\n', "", InputKind.JSONL),
    ],
)
def test_sniff_input(head: bytes, suffix: str, kind: InputKind) -> None:
    assert sniff_input(head, suffix=suffix) is kind


def _write_later(path: Path, data: bytes) -> threading.Thread:
    def write() -> None:
        with open(path, "wb") as fh:
            fh.write(data)

    t = threading.Thread(target=write)
    t.start()
    return t


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no named pipes")
@pytest.mark.parametrize("fmt", ["csv", "mcap"])
def test_a_pipe_is_read_once_and_sniffed(tmp_path: Path, fmt: str) -> None:
    """Like ``vislog estimate <(cat LOG)``: the pipe can be read once only."""
    tracks = make_tracks(np.random.default_rng(7), 40, 6)
    src = tmp_path / f"t.{fmt}"
    if fmt == "csv":
        write_tracks_csv(src, tracks)
    else:
        write_log(src, tracks=tracks)
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    writer = _write_later(fifo, src.read_bytes())
    opened = open_input(fifo, wording=TRACK_LOG)
    writer.join()
    assert opened.kind is (InputKind.MCAP if fmt == "mcap" else InputKind.CSV)
    assert opened.data == src.read_bytes() and opened.path is None
    got = read_input(opened)
    assert got.tracks is not None
    _same_tracks(got.tracks, read_input(src).tracks)  # type: ignore[arg-type]


def test_a_regular_csv_is_handed_to_its_reader_as_a_path(tmp_path: Path) -> None:
    tracks = make_tracks(np.random.default_rng(8), 25, 4)
    write_tracks_csv(tmp_path / "t.csv", tracks)
    opened = open_input(tmp_path / "t.csv")
    assert opened.kind is InputKind.CSV and opened.data is None
    assert opened.source() == tmp_path / "t.csv"  # mapped by the CSV reader, not read here
    a, b = read_input(opened).tracks, read_input((tmp_path / "t.csv").read_bytes()).tracks
    assert a is not None and b is not None
    _same_tracks(a, b)


def test_streamed_mcap_batches_are_the_whole_tracks(tmp_path: Path) -> None:
    tracks = make_tracks(np.random.default_rng(9), 50, 5)
    write_log(tmp_path / "t.mcap", tracks=tracks)
    streamed = read_input(tmp_path / "t.mcap", stream_tracks=True, batch_frames=7)
    assert streamed.tracks is None and streamed.track_batches is not None
    parts = list(streamed.track_batches)
    assert len(parts) == -(-50 // 7)
    whole = read_log(tmp_path / "t.mcap").tracks
    assert whole is not None
    for k in FIELDS:
        np.testing.assert_array_equal(
            np.concatenate([getattr(p, k) for p in parts]), getattr(whole, k), err_msg=k
        )


def test_video_is_told_by_suffix_without_opening_it(tmp_path: Path) -> None:
    gone = tmp_path / "gone.mp4"
    opened = open_input(str(gone), wording=TRACK_LOG)
    assert opened.kind is InputKind.VIDEO and opened.path == gone
    with pytest.raises(InputError, match="does not exist"):  # only estimate takes videos
        open_input(gone, wording=INPUT)
    with pytest.raises(InputError, match="is a video"):
        read_input(opened)


@pytest.mark.parametrize(
    ("wording", "missing", "directory", "empty"),
    [
        # vislog estimate reads a folder as photos (a folder of images): no directory message
        (TRACK_LOG, "{p}: no such file", None, "{p}: empty input"),
        (INPUT, "input {p} does not exist", "input {p} does not exist", "input {p} is empty"),
        (LOG, "log {p} does not exist", "log {p} is a directory", "log {p} is empty"),
    ],
)
def test_each_command_keeps_its_wording(
    tmp_path: Path, wording: object, missing: str, directory: str | None, empty: str
) -> None:
    for p, expected in (
        (tmp_path / "nope.mcap", missing),
        (tmp_path, directory),
    ):
        if expected is None:
            assert open_input(str(p), wording=wording).kind is InputKind.IMAGES  # type: ignore[arg-type]
            continue
        with pytest.raises(InputError, match=re.escape(expected.format(p=p))):
            open_input(str(p), wording=wording)  # type: ignore[arg-type]
    (tmp_path / "e.csv").write_bytes(b"")
    with pytest.raises(InputError, match=re.escape(empty.format(p=tmp_path / "e.csv"))):
        open_input(str(tmp_path / "e.csv"), wording=wording)  # type: ignore[arg-type]


def test_blank_and_binary_inputs_by_wording(tmp_path: Path) -> None:
    blank = tmp_path / "blank.csv"
    blank.write_bytes(b"\n" * 10_000)  # blank beyond the sniffed head
    with pytest.raises(InputError, match="empty input"):
        open_input(str(blank), wording=TRACK_LOG)
    assert open_input(blank, wording=INPUT).kind is InputKind.EMPTY  # the CSV reader says why
    with pytest.raises(InputError, match=r"tracks file .* is empty"):
        read_input(blank)
    noise = tmp_path / "noise.bin"
    noise.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(InputError, match="neither MCAP nor CSV"):
        open_input(str(noise), wording=TRACK_LOG)
    with pytest.raises(InputError, match=r"not a CSV \(binary data\)"):
        read_input(noise)


def test_sniffing_lives_in_one_module() -> None:
    """Only vislog.io.inputs looks at an input's first bytes (MCAP and Parquet magic, NUL)."""
    package = Path(vislog.__file__).resolve().parent
    sniffs = re.compile(r"is_mcap\(|PAR1|b\"\\x00\" in|b'\\x00' in")
    hits = sorted(
        str(path.relative_to(package))
        for path in package.rglob("*.py")
        if sniffs.search(path.read_text(encoding="utf-8"))
    )
    # inputs.py sniffs; records.py defines is_mcap (and nothing calls it elsewhere).
    assert hits == ["io/inputs.py", "io/logs/mcap/records.py"], hits
