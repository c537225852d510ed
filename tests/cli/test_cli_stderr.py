"""Quiet, clean stderr through the real ``python -m vislog``.

- A recording with damaged JPEG frames: libjpeg's raw ``Corrupt JPEG data`` lines (printed by C
  code on descriptor 2 inside ``cv2.imdecode``) never reach stderr; one vislog warning counts
  them. The oracle for "this frame is damaged" is libjpeg itself: the same bytes, decoded by
  ``cv2.imdecode`` in a child process without vislog, print the raw line there.
- A binary file passed as a table (tracks CSV, truth CSV, report estimates) or a table with
  invalid UTF-8 spliced in: one line naming the file and what was expected; stderr is
  printable ASCII (no raw bytes, no ``\\x`` escapes of the content).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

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
from vislog.io.config.calibration import write_camera_yaml
from vislog.io.outputs.simulation import CameraRenderer, reference_png
from vislog.sim.pad import default_pad

N = 10
DAMAGED = (3, 6)  # frames whose entropy-coded data gets stray restart markers


def _damage(data: bytes, seed: int) -> bytes:
    """Stray ``RST`` markers in the middle of the scan: libjpeg decodes the frame with
    artefacts and warns ("Corrupt JPEG data: ... extraneous bytes before marker")."""
    rng = np.random.default_rng(seed)
    b = bytearray(data)
    for pos in sorted(rng.integers(len(b) // 3, 2 * len(b) // 3, 4)):
        b[pos : pos + 2] = b"\xff\xd3"
    return bytes(b)


def _vislog(*args: str, cwd: Path) -> subprocess.CompletedProcess[bytes]:
    return subprocess.run(
        [sys.executable, "-m", "vislog", *args], cwd=cwd, capture_output=True, timeout=300
    )


@pytest.fixture(scope="module")
def damaged_bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[bytes]]:
    d = tmp_path_factory.mktemp("damaged")
    truth = flight_truth(N)
    frames = [jpeg(img) for img in render_frames(truth)]
    for k in DAMAGED:
        frames[k] = _damage(frames[k], k)
    renderer = CameraRenderer(CAMERA, default_pad(), texture_px=2048)
    (d / "pad_reference.png").write_bytes(reference_png(renderer, Reference(distance_m=2.0)))
    (d / "pad.yaml").write_text(
        "distance_m: 2.0\nnormal_c0: [0.0, 0.0, 1.0]\nimage: pad_reference.png\n"
    )
    write_camera_yaml(d / "camera.yaml", CAMERA)
    msgs = flight_messages(
        list(zip(truth.t_ns.tolist(), frames, strict=True)), camera=CAMERA, image_topic=IMAGE_TOPIC
    )
    bag = write_rosbag2(d / "bag", msgs, storage="mcap")
    return bag, [frames[k] for k in DAMAGED]


def _libjpeg_lines(data: bytes, tmp_path: Path) -> str:
    """What libjpeg prints decoding ``data`` with plain OpenCV in a fresh process."""
    (tmp_path / "frame.jpg").write_bytes(data)
    code = (
        "import cv2, numpy as np, sys; "
        "cv2.imdecode(np.fromfile(sys.argv[1], np.uint8), cv2.IMREAD_GRAYSCALE)"
    )
    res = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path / "frame.jpg")],
        capture_output=True,
        timeout=60,
        check=True,
    )
    return res.stderr.decode("utf-8", "replace")


def _printable(stderr: bytes) -> str:
    text = stderr.decode("ascii")  # raises on any byte above 0x7f
    assert all(ch == "\n" or " " <= ch <= "~" for ch in text), text
    assert "\\x" not in text, text
    return text


def test_damaged_jpegs_give_one_warning_not_libjpeg_lines(
    damaged_bag: tuple[Path, list[bytes]], tmp_path: Path
) -> None:
    bag, damaged = damaged_bag
    for data in damaged:  # the oracle: libjpeg does complain about these frames
        assert "Corrupt JPEG data" in _libjpeg_lines(data, tmp_path)
    res = _vislog("track", str(bag), "--reference", str(bag.parent / "pad.yaml"), "-o", "t.csv",
                  cwd=tmp_path)  # fmt: skip
    err = _printable(res.stderr)
    assert res.returncode == 0, err
    assert "Corrupt JPEG" not in err and "Traceback" not in err, err
    warnings = [ln for ln in err.splitlines() if "libjpeg found corrupt data" in ln]
    assert len(warnings) == 1 and warnings[0].startswith("vislog: warning: "), err
    n = int(warnings[0].split("corrupt data ")[1].split(" time")[0])
    assert n >= len(DAMAGED)
    assert (tmp_path / "t.csv").exists()


def _tables(tmp_path: Path) -> dict[str, Path]:
    rng = np.random.default_rng(7)
    binary = tmp_path / "binary.csv"
    binary.write_bytes(rng.integers(0, 256, 4096, dtype=np.uint8).tobytes())
    good = "t_s,x_m,y_m,z_m,qw,qx,qy,qz\n" + "".join(
        f"{0.1 * k},0,0,-2,1,0,0,0\n" for k in range(20)
    )
    spliced = tmp_path / "spliced.csv"
    raw = good.encode()
    spliced.write_bytes(raw[:60] + b"\xff\xfe\x80\x1b[31m\xc3" + raw[60:])
    lines = ["t_s,frame,feature_id,u_px,v_px"] + [
        f"{0.1 * f},{f},{i},{100 + i},{200 + i}" for f in range(5) for i in range(6)
    ]
    tb = ("\n".join(lines) + "\n").encode()
    bad_tracks = tmp_path / "bad_tracks.csv"
    bad_tracks.write_bytes(tb[:80] + b"\xff\xfe\x80garbage\xc3" + tb[80:])
    good_path = tmp_path / "good.csv"
    good_path.write_text(good)
    write_camera_yaml(tmp_path / "camera.yaml", CAMERA)
    return {"binary": binary, "spliced": spliced, "bad_tracks": bad_tracks, "good": good_path}


@pytest.mark.parametrize(
    ("args", "names"),
    [
        (["report", "{binary}", "-t", "{good}"], "binary.csv"),
        (["report", "{good}", "-t", "{binary}"], "binary.csv"),
        (["report", "{spliced}", "-t", "{good}"], "spliced.csv"),
        (["report", "{good}", "-t", "{spliced}"], "spliced.csv"),
        (["export", "{binary}", "--calib", "camera.yaml", "-o", "x.mcap"], "binary.csv"),
        (["export", "{bad_tracks}", "--calib", "camera.yaml", "-o", "x.mcap"], "bad_tracks.csv"),
        (["estimate", "{bad_tracks}", "--calib", "camera.yaml", "-o", "e.csv"], "bad_tracks.csv"),
        (["estimate", "{binary}", "--calib", "camera.yaml", "-o", "e.csv"], "binary.csv"),
    ],
    ids=lambda v: "-".join(v) if isinstance(v, list) else v,
)
def test_binary_or_garbled_table_is_one_clean_line(
    tmp_path: Path, args: list[str], names: str
) -> None:
    paths = _tables(tmp_path)
    res = _vislog(*[a.format(**{k: v.name for k, v in paths.items()}) for a in args], cwd=tmp_path)
    err = _printable(res.stderr)
    assert res.returncode == 1, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vislog: error: ") and names in lines[0], err
    assert "Traceback" not in err
    assert not (tmp_path / "x.mcap").exists() and not (tmp_path / "e.csv").exists()


def test_captured_native_lines_are_sorted_out() -> None:
    """libjpeg warnings are counted, OpenCV/FFmpeg log lines dropped, anything else kept."""
    from vislog.cli._stderr import _summary

    captured = (
        b"Corrupt JPEG data: 48 extraneous bytes before marker 0xd9\n"
        b"Premature end of JPEG file\n"
        b"[ WARN:0@0.123] global cap_ffmpeg_impl.hpp:1234 open: something\n"
        b"[h264 @ 0x55d0c0ffee00] error while decoding MB 3 4\n"
        b"Fatal Python error: Segmentation fault\n"
    )
    assert _summary(captured) == (2, ["Fatal Python error: Segmentation fault"])
