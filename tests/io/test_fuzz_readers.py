"""Damaged files: every reader gives vislog's own errors or statuses, never another exception.

A seeded Hypothesis search (``derandomize=True``: the same examples on every run and machine)
mutates a valid file of each kind, written by an independent writer where there is one (the
bags by ``rosbags``, the logs and CSV folder by ``vislog simulate``), with byte flips, a
truncation, or garbage spliced over a stretch, and reads the result through the reader the
CLI uses. Allowed outcomes: a clean result, or a :class:`vislog.errors.VislogError` (which the
CLI prints as one line). Anything else (``ArrowInvalid``, ``UnicodeDecodeError``,
``struct.error``, ``sqlite3.DatabaseError``, ``KeyError``...) fails the test, and Hypothesis
shrinks it to a small mutation.

Bounded in time: ``EXAMPLES`` mutations per file kind (``FILE_KINDS`` kinds), no per-example
deadline; a few subprocess cases check the stderr shape of the real ``python -m vislog``.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from _flight_bags import (
    CAMERA,
    IMAGE_TOPIC,
    TRUTH_TOPIC,
    flight_messages,
    flight_truth,
    jpeg,
    write_rosbag1,
    write_rosbag2,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vislog.errors import VislogError

#: Mutations per file kind; ``VISLOG_FUZZ_EXAMPLES=2000`` searches deeper (not in CI).
EXAMPLES = int(os.environ.get("VISLOG_FUZZ_EXAMPLES", "40"))

#: One mutation: ("flip", [(position, xor mask)...]), ("truncate", fraction) or
#: ("splice", position, garbage, length replaced). Positions are taken modulo the size.
MUTATION = st.one_of(
    st.tuples(
        st.just("flip"),
        st.lists(st.tuples(st.integers(0, 1 << 30), st.integers(1, 255)), min_size=1, max_size=8),
    ),
    st.tuples(st.just("truncate"), st.floats(0.0, 1.0, exclude_max=True)),
    st.tuples(
        st.just("splice"),
        st.integers(0, 1 << 30),
        st.binary(min_size=1, max_size=48),
        st.integers(0, 48),
    ),
)


def mutate(data: bytes, mutation: tuple[Any, ...]) -> bytes:
    """``data`` with ``mutation`` applied (see :data:`MUTATION`)."""
    if not data:
        return data
    kind = mutation[0]
    if kind == "truncate":
        return data[: int(mutation[1] * len(data))]
    if kind == "flip":
        b = bytearray(data)
        for pos, mask in mutation[1]:
            b[pos % len(b)] ^= mask
        return bytes(b)
    _, pos, garbage, n = mutation
    p = pos % len(data)
    return data[:p] + garbage + data[p + n :]


@pytest.fixture(scope="module")
def seeds(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The valid files that get damaged."""
    from vislog.cli.simulate import run_simulate

    d = tmp_path_factory.mktemp("seeds")
    run_simulate(None, out=str(d / "log.mcap"), csv_dir=d / "csv", duration=0.2)
    truth = flight_truth(4)
    import numpy as np

    rng = np.random.default_rng(5)
    frames = [jpeg(rng.integers(0, 256, (48, 64), dtype=np.uint8)) for _ in range(4)]
    msgs = flight_messages(
        list(zip(truth.t_ns.tolist(), frames, strict=True)), camera=CAMERA, truth=truth,
        image_topic=IMAGE_TOPIC, truth_topic=TRUTH_TOPIC,
    )  # fmt: skip
    return {
        "log.mcap": d / "log.mcap",
        "tracks.csv": d / "csv" / "tracks.csv",
        "camera.yaml": d / "csv" / "camera.yaml",
        "reference.yaml": d / "csv" / "reference.yaml",
        "truth.csv": d / "csv" / "truth.csv",
        "estimates.csv": d / "csv" / "estimates.csv",
        "rosbag2-mcap": write_rosbag2(d / "bag_mcap", msgs, storage="mcap"),
        "rosbag2-sqlite3": write_rosbag2(d / "bag_db3", msgs, storage="sqlite3"),
        "ros1.bag": write_rosbag1(d / "flight.bag", msgs),
    }


def _read_log(path: Path) -> None:
    from vislog.io.logs.mcap import read_log
    from vislog.io.logs.mcap.info import log_info

    log_info(path.read_bytes(), name=path.name)
    read_log(str(path), require_tracks=False)


def _read_tracks(path: Path) -> None:
    from vislog.io.logs.tracks_csv import read_tracks_csv

    read_tracks_csv(str(path))


def _read_calibration(path: Path) -> None:
    from vislog.io.config.calibration import load_calibration

    load_calibration(path)


def _read_reference(path: Path) -> None:
    from vislog.io.config.reference import load_reference

    load_reference(path)


def _read_truth(path: Path) -> None:
    from vislog.io.poses.files import read_truth

    read_truth(path)


def _read_estimates(path: Path) -> None:
    from vislog.io.poses.files import read_estimates

    read_estimates(path)


def _read_recording(path: Path) -> None:
    from vislog.io.recording import open_recording
    from vislog.video.recording_frames import RecordingFrames

    with open_recording(path) as rec:
        rec.describe()
        rec.camera()
        rec.truth()
        for _ in RecordingFrames(rec, threads=1).frames():
            pass


#: File kind -> its reader (what the CLI calls for that input).
READERS: dict[str, Callable[[Path], None]] = {
    "log.mcap": _read_log,
    "tracks.csv": _read_tracks,
    "camera.yaml": _read_calibration,
    "reference.yaml": _read_reference,
    "truth.csv": _read_truth,
    "estimates.csv": _read_estimates,
    "rosbag2-mcap": _read_recording,
    "rosbag2-sqlite3": _read_recording,
    "ros1.bag": _read_recording,
}
FILE_KINDS = len(READERS)


def _damaged_copy(seed: Path, mutation: tuple[Any, ...], into: Path) -> Path:
    """A copy of ``seed`` (a file, or a rosbag2 directory whose storage file is damaged)."""
    if seed.is_dir():
        target = into / seed.name
        shutil.copytree(seed, target)
        storage = next(p for p in target.iterdir() if p.suffix in (".mcap", ".db3"))
        storage.write_bytes(mutate(storage.read_bytes(), mutation))
        return target
    target = into / seed.name
    if seed.name == "reference.yaml":  # its image travels beside it
        for p in seed.parent.glob("*.png"):
            shutil.copy(p, into / p.name)
    target.write_bytes(mutate(seed.read_bytes(), mutation))
    return target


@pytest.mark.parametrize("kind", list(READERS))
def test_damaged_file_gives_only_vislog_errors(seeds: dict[str, Path], kind: str) -> None:
    seed, reader = seeds[kind], READERS[kind]
    reader(seed)  # the undamaged file reads cleanly

    @settings(
        max_examples=EXAMPLES,
        derandomize=True,
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.too_slow],
    )
    @given(mutation=MUTATION)
    def check(mutation: tuple[Any, ...]) -> None:
        with tempfile.TemporaryDirectory() as tmp:
            path = _damaged_copy(seed, mutation, Path(tmp))
            with contextlib.suppress(VislogError):  # vislog's own error: allowed
                reader(path)

    check()


@pytest.mark.parametrize(
    ("kind", "args", "mutation"),
    [
        ("log.mcap", ["info", "{path}"], ("truncate", 0.5)),
        ("log.mcap", ["estimate", "{path}", "-o", "e.csv"], ("splice", 5000, b"\xff" * 32, 32)),
        ("tracks.csv", ["export", "{path}", "-o", "x.mcap"], ("splice", 90, b"\x00\xff\xfe", 0)),
        ("camera.yaml", ["export", "{tracks}", "--calib", "{path}", "-o", "x.mcap"],
         ("splice", 10, b"\xff: [\x00", 0)),
        ("ros1.bag", ["info", "{path}"], ("truncate", 0.6)),
    ],
    ids=["info-truncated-log", "estimate-spliced-log", "export-garbled-tracks",
         "export-garbled-calib", "info-truncated-bag"],
)  # fmt: skip
def test_damaged_file_stderr_shape(
    seeds: dict[str, Path], tmp_path: Path, kind: str, args: list[str], mutation: tuple[Any, ...]
) -> None:
    path = _damaged_copy(seeds[kind], mutation, tmp_path)
    argv = [a.format(path=path, tracks=seeds["tracks.csv"]) for a in args]
    res = subprocess.run(
        [sys.executable, "-m", "vislog", *argv],
        cwd=tmp_path,
        capture_output=True,
        timeout=300,
        check=False,
    )
    err = res.stderr.decode("ascii")  # printable: no raw bytes of the file
    assert "Traceback" not in err, err
    assert res.returncode in (0, 1, 3), err
    errors = [ln for ln in err.splitlines() if ln.startswith("vislog: error: ")]
    assert len(errors) == (1 if res.returncode == 1 else 0), err
    assert all(ch == "\n" or " " <= ch <= "~" for ch in err), err
