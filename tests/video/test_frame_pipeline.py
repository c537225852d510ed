"""The frame pipeline of recordings and image folders: reading and decoding on other threads.

:func:`vislog.io.recording.frame_stream.decode_ahead` must give what the serial path gives (the
oracle for the pixels is ``cv2.imdecode`` itself), in input order, with a decode failure in its
place and a reader's error after the frames before it; through
:class:`~vislog.video.recording_frames.RecordingFrames` and the tracker, every thread count gives
the serial run's tracks and estimates bit for bit (decoding is deterministic and the tracker runs
in one thread, so nothing may differ), on a clean bag, on one with a corrupt JPEG mid-stream
and on a truncated one.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest
from _flight_bags import (
    CAMERA,
    IMAGE_TOPIC,
    flight_messages,
    flight_truth,
    jpeg,
    render_frames,
    write_rosbag2,
)

from vislog.data import Reference
from vislog.errors import InputError, UsageError
from vislog.estimation.pipeline import estimate_tracks
from vislog.io.config.reference import load_reference
from vislog.io.outputs.simulation import CameraRenderer, reference_png
from vislog.io.recording import open_recording
from vislog.io.recording.frame_stream import (
    ENV_FRAME_THREADS,
    decode_ahead,
    frame_threads,
    opencv_threads,
)
from vislog.io.recording.images import CompressedImageFields, ImageDecodeError
from vislog.sim.pad import default_pad
from vislog.video.frontend import PadTracker
from vislog.video.pipeline import VideoTrackResult, track_frames
from vislog.video.recording_frames import RecordingFrames

N = 24
BAD = 11  # the frame whose JPEG is cut short in the damaged bag


def _jpegs(n: int, seed: int) -> list[bytes]:
    """JPEGs of different sizes (so the decoding threads finish out of order)."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        h, w = (48, 64) if k % 3 else (240, 320)
        img = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 90])
        assert ok
        out.append(buf.tobytes())
    return out


@pytest.mark.parametrize(("threads", "ahead"), [(1, 4), (2, 1), (2, 32), (3, 2), (4, 5)])
def test_decode_ahead_equals_imdecode_in_order(threads: int, ahead: int) -> None:
    data = _jpegs(25, seed=1)
    data[9] = data[9][: len(data[9]) // 3]  # cut short: a decode failure mid-stream
    items = [(k, CompressedImageFields("jpeg", d)) for k, d in enumerate(data)]
    got = list(decode_ahead(items, fields=lambda it: it[1], threads=threads, ahead=ahead))
    assert [k for (k, _), _img in got] == list(range(25))
    for (k, _), img in got:
        if k == 9:
            assert isinstance(img, ImageDecodeError)
            continue
        want = cv2.imdecode(np.frombuffer(data[k], np.uint8), cv2.IMREAD_GRAYSCALE)
        assert isinstance(img, np.ndarray) and np.array_equal(img, want), k


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_reader_error_is_raised_in_the_callers_thread(threads: int) -> None:
    data = _jpegs(5, seed=2)

    def stream() -> Iterator[CompressedImageFields]:
        for d in data:
            yield CompressedImageFields("jpeg", d)
        raise InputError("rec.mcap: damaged")

    seen = []

    def drain() -> None:
        for _msg, img in decode_ahead(stream(), threads=threads, ahead=2):
            seen.append(img)

    with pytest.raises(InputError, match="damaged"):
        drain()
    # Serial: every frame before the error comes out; threaded: a prefix of them.
    if threads == 1:
        assert len(seen) == 5
    for s, d in zip(seen, data, strict=False):
        assert np.array_equal(s, cv2.imdecode(np.frombuffer(d, np.uint8), cv2.IMREAD_GRAYSCALE))
    assert all(isinstance(s, np.ndarray) for s in seen)
    assert _decoding_threads() == []


def _decoding_threads() -> list[str]:
    return [t.name for t in threading.enumerate() if t.name.startswith("vislog-decode")]


def test_closing_early_stops_the_pool_and_reads_a_bounded_amount() -> None:
    data = _jpegs(3, seed=3)
    pulled = []

    def stream() -> Iterator[CompressedImageFields]:
        for k in range(1000):
            pulled.append(k)
            yield CompressedImageFields("jpeg", data[k % 3])

    gen = decode_ahead(stream(), threads=3, ahead=4)
    for _ in range(3):
        next(gen)
    assert _decoding_threads()
    gen.close()
    assert _decoding_threads() == []
    assert len(pulled) <= 3 * 4  # the batch handed out and two ahead: not the 1000


def test_thread_count_from_option_and_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(ENV_FRAME_THREADS, raising=False)
    assert 1 <= frame_threads() <= 8
    assert frame_threads(5) == 5
    monkeypatch.setenv(ENV_FRAME_THREADS, "1")
    assert frame_threads() == 1
    assert frame_threads(3) == 3  # the explicit count wins
    monkeypatch.setenv(ENV_FRAME_THREADS, "3")
    assert frame_threads() == 3
    for bad in ("0", "two", "-2"):
        monkeypatch.setenv(ENV_FRAME_THREADS, bad)
        with pytest.raises(UsageError, match=ENV_FRAME_THREADS):
            frame_threads()
    with pytest.raises(UsageError, match="at least 1"):
        frame_threads(0)


@pytest.mark.parametrize(("env", "decoders"), [("1", 0), ("2", 1), ("4", 3)])
def test_one_thread_is_serial(monkeypatch: pytest.MonkeyPatch, env: str, decoders: int) -> None:
    import vislog.io.recording.frame_stream as fs
    import vislog.io.recording.images as images

    monkeypatch.setenv(ENV_FRAME_THREADS, env)
    real, where = images.decode, []

    def spy(*args: object, **kw: object) -> object:
        where.append(threading.current_thread().name)
        return real(*args, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(fs, "decode", spy)
    monkeypatch.setattr(images, "decode", spy)
    items = [CompressedImageFields("jpeg", d) for d in _jpegs(12, seed=4)]
    assert len(list(decode_ahead(items, ahead=4))) == 12
    if decoders == 0:
        assert where == ["MainThread"] * 12
    else:
        assert all(w.startswith("vislog-decode") for w in where)
        assert 1 <= len(set(where)) <= decoders


# --------------------------------------------------------------------------- whole chain


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A rendered descent as a rosbag2 (MCAP), the same with frame ``BAD``'s JPEG cut short,
    and the reference YAML + image."""
    d = tmp_path_factory.mktemp("frame_pipeline")
    truth = flight_truth(N)
    jpegs = [(int(t), jpeg(img)) for t, img in zip(truth.t_ns, render_frames(truth), strict=True)]
    renderer = CameraRenderer(CAMERA, default_pad(), texture_px=2048)
    (d / "pad_reference.png").write_bytes(reference_png(renderer, Reference(distance_m=2.0)))
    ref = d / "pad.yaml"
    ref.write_text("distance_m: 2.0\nnormal_c0: [0.0, 0.0, 1.0]\nimage: pad_reference.png\n")
    damaged = list(jpegs)
    damaged[BAD] = (damaged[BAD][0], damaged[BAD][1][:2000])

    def bag(name: str, images: list[tuple[int, bytes]]) -> Path:
        msgs = flight_messages(images, camera=CAMERA, image_topic=IMAGE_TOPIC)
        return write_rosbag2(d / name, msgs, storage="mcap")

    return {"clean": bag("clean", jpegs), "damaged": bag("damaged", damaged), "reference": ref}


def _track(bag: Path, ref: Path, threads: int) -> VideoTrackResult:
    with open_recording(bag) as rec:
        return track_frames(
            RecordingFrames(rec, threads=threads), CAMERA, load_reference(ref),
            reference_where=str(ref),
        )  # fmt: skip


def _same(a: VideoTrackResult, b: VideoTrackResult) -> None:
    for k in ("t_ns", "frame", "feature_id", "u_px", "v_px", "du_pxps", "dv_pxps"):
        assert np.array_equal(getattr(a.tracks, k), getattr(b.tracks, k), equal_nan=True), k
    for k in ("frame", "t_ns", "status", "n_tracks", "detected"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k


@pytest.mark.parametrize("name", ["clean", "damaged"])
def test_every_thread_count_gives_the_serial_tracks_and_poses(
    bags: dict[str, Path], name: str
) -> None:
    ref = bags["reference"]
    serial = _track(bags[name], ref, threads=1)
    assert list(serial.frame) == list(range(N))  # every frame, in order
    ok = serial.status == "ok"
    if name == "damaged":
        assert serial.status[BAD] == "image_decode_failed"
        assert ok.sum() == N - 1
    else:
        assert ok.all()
    est1 = estimate_tracks(serial.tracks, CAMERA, serial.reference)
    for threads in (2, 3) if name == "clean" else (2,):
        par = _track(bags[name], ref, threads=threads)
        _same(serial, par)
        est = estimate_tracks(par.tracks, CAMERA, par.reference)
        for col, v in est1.columns().items():
            w = est.columns()[col]
            assert np.array_equal(np.asarray(v), np.asarray(w), equal_nan=v.dtype.kind == "f"), col


def test_truncated_bag_gives_every_complete_record_on_every_thread_count(tmp_path: Path) -> None:
    from _bag_fixtures import Msg
    from mcap.reader import make_reader

    rng = np.random.default_rng(5)
    t0, delay = 1_700_000_000_000_000_000, 3_000_000
    data = []
    for _ in range(30):  # noise: about 100 kB a JPEG, several chunks of 1 MiB
        ok, buf = cv2.imencode(".jpg", rng.integers(0, 256, (360, 480), dtype=np.uint8))
        assert ok
        data.append(buf.tobytes())
    stamps = [t0 + k * 33_333_333 for k in range(len(data))]
    msgs = [
        Msg(IMAGE_TOPIC, "compressed", t + delay,
            {"stamp_ns": t, "frame_id": "cam", "format": "jpeg", "data": d})
        for t, d in zip(stamps, data, strict=True)
    ]  # fmt: skip
    bag = write_rosbag2(tmp_path / "cut", msgs, storage="mcap")
    (f,) = bag.glob("*.mcap")
    raw = f.read_bytes()
    with f.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None and len(summary.chunk_indexes) >= 3
    cut = int(len(raw) * 0.6)
    # The messages of the chunks that end before the cut, from the intact file's chunk index.
    last = max(
        c.message_end_time
        for c in summary.chunk_indexes
        if c.chunk_start_offset + c.chunk_length <= cut
    )
    want = [k for k, t in enumerate(stamps) if t + delay <= last]
    assert 0 < len(want) < len(data)
    f.write_bytes(raw[:cut])
    for threads in (1, 2, 3):
        with open_recording(bag) as rec:
            src = RecordingFrames(rec, threads=threads)
            got = list(src.frames())
            assert rec.truncated and src.truncated
        assert [(i, t) for i, t, _g in got] == [(k, stamps[k]) for k in want], threads
        for k, (_i, _t, g) in zip(want, got, strict=True):
            oracle = cv2.imdecode(np.frombuffer(data[k], np.uint8), cv2.IMREAD_GRAYSCALE)
            assert g is not None and np.array_equal(g, oracle)


def test_cli_bad_thread_count_is_one_usage_line(bags: dict[str, Path], tmp_path: Path) -> None:
    from _cli import CliRunner

    from vislog.cli.main import app

    out = tmp_path / "est.csv"
    args = ["estimate", str(bags["clean"]), "--reference", str(bags["reference"]), "-o", str(out)]
    res = CliRunner().invoke(app, args, env={ENV_FRAME_THREADS: "two"})
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert (
        len(lines) == 1 and lines[0].startswith("vislog: error:") and ENV_FRAME_THREADS in lines[0]
    )
    assert not out.exists()
    serial = CliRunner().invoke(app, args, env={ENV_FRAME_THREADS: "1"})
    assert serial.exit_code == 0
    one = out.read_bytes()
    default = CliRunner().invoke(app, args, env={ENV_FRAME_THREADS: None})
    assert default.exit_code == 0
    assert out.read_bytes() == one  # the same table, byte for byte


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_opencv_pool_beside_the_decoding_threads_and_restored(
    bags: dict[str, Path], threads: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """While the pad tracker runs beside decoding threads, OpenCV's pool gets the cores they
    leave (at least one); serial leaves it alone; the setting before comes back at the end."""
    monkeypatch.setattr("vislog.io.recording.frame_stream._cores", lambda: 2)
    assert [opencv_threads(n) for n in (1, 2, 3)] == [2, 1, 1]
    seen: set[int] = set()
    real = PadTracker.track

    def spy(self: PadTracker, gray: np.ndarray) -> object:
        seen.add(cv2.getNumThreads())
        return real(self, gray)

    monkeypatch.setattr(PadTracker, "track", spy)
    before = cv2.getNumThreads()
    cv2.setNumThreads(2)
    try:
        _track(bags["clean"], bags["reference"], threads)
        assert seen == ({2} if threads == 1 else {1})
        assert cv2.getNumThreads() == 2
    finally:
        cv2.setNumThreads(before)
