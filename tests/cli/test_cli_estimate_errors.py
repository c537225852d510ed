"""Bad inputs and faults of ``vislog estimate``: exit code and one clear line on stderr.

Every case runs the real command in a subprocess (real stderr, real tracebacks, if any). Inputs
are built from :func:`vislog.testing.synthetic_flight` with the I/O writers, then damaged.
Exit codes (``vislog.errors``): 1 bad input, 2 usage, 3 truncated input.
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from vislog.data import Reference, TrackLog
from vislog.testing import synthetic_flight

N_FRAMES = 60


def _vislog(*args: str | Path, stdin: bytes | None = None) -> subprocess.CompletedProcess[str]:
    res = subprocess.run(
        [sys.executable, "-m", "vislog", *map(str, args)],
        input=stdin,
        capture_output=True,
        timeout=120,
        check=False,
    )
    return subprocess.CompletedProcess(
        res.args, res.returncode, res.stdout.decode(errors="replace"), res.stderr.decode()
    )


def _fails(res: subprocess.CompletedProcess[str], code: int, *needles: str) -> str:
    """Exit ``code``, nothing on stdout, exactly one ``vislog: error:`` line naming ``needles``."""
    assert res.returncode == code, res.stderr
    assert "Traceback" not in res.stderr
    assert res.stdout == ""
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    line = lines[0]
    if code != 2 or line.startswith("vislog: error:"):
        assert line.startswith("vislog: error: "), line
    for n in needles:
        assert n.lower() in line.lower(), (n, line)
    return line


def _usage(res: subprocess.CompletedProcess[str], *needles: str) -> None:
    """Usage errors exit 2; click prints a usage block, vislog's own a single line."""
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    assert res.stdout == ""
    low = res.stderr.lower()
    for n in needles:
        assert n.lower() in low, (n, res.stderr)


@dataclass(frozen=True)
class Files:
    dir: Path
    tracks: Path
    calib: Path
    reference: Path
    mcap: Path
    log: TrackLog
    ref: Reference


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> Files:
    from vislog.io.config.calibration import write_camera_yaml
    from vislog.io.config.reference import write_reference_yaml
    from vislog.io.logs.tracks_csv import write_tracks_csv
    from vislog.io.mcap_log import write_log

    d = tmp_path_factory.mktemp("bad")
    fl = synthetic_flight(N_FRAMES, noise_px=0.5, rng=np.random.default_rng(5))
    write_tracks_csv(d / "tracks.csv", fl.tracks)
    write_camera_yaml(d / "camera.yaml", fl.camera)
    write_reference_yaml(d / "reference.yaml", fl.reference)
    write_log(
        d / "log.mcap", tracks=fl.tracks, camera=fl.camera, reference=fl.reference, truth=fl.truth
    )
    return Files(
        d, d / "tracks.csv", d / "camera.yaml", d / "reference.yaml", d / "log.mcap",
        fl.tracks, fl.reference,
    )  # fmt: skip


def _flags(f: Files) -> list[str | Path]:
    return ["--calib", f.calib, "--reference", f.reference]


def _csv_lines(f: Files) -> list[str]:
    return f.tracks.read_text().splitlines()


def _write(path: Path, lines: list[str]) -> Path:
    path.write_text("\n".join(lines) + "\n")
    return path


def _table(text: str) -> dict[str, NDArray[np.generic]]:
    rows = [json.loads(x) for x in text.splitlines()]
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}


# --------------------------------------------------------------------------------------------
# Unusable inputs: exit 1


def test_missing_file(files: Files) -> None:
    _fails(_vislog("estimate", files.dir / "nope.mcap"), 1, "nope.mcap", "no such file")


def test_empty_file(files: Files) -> None:
    p = files.dir / "empty.csv"
    p.write_bytes(b"")
    _fails(_vislog("estimate", p, *_flags(files)), 1, "empty.csv", "empty")
    p.write_bytes(b"\n \n")
    _fails(_vislog("estimate", p, *_flags(files)), 1, "empty")
    _fails(_vislog("estimate", "-", *_flags(files), stdin=b""), 1, "stdin", "empty")


def test_random_binary_is_neither_mcap_nor_csv(files: Files) -> None:
    p = files.dir / "noise.bin"
    p.write_bytes(np.random.default_rng(1).bytes(5000))
    _fails(_vislog("estimate", p, *_flags(files)), 1, "noise.bin", "neither MCAP nor CSV")


def test_text_that_is_not_a_track_log(files: Files) -> None:
    p = _write(files.dir / "notes.txt", ["Dear diary,", "today I flew a helicopter."])
    _fails(_vislog("estimate", p, *_flags(files)), 1, "notes.txt", "t_s")


@pytest.mark.parametrize("column", ["t_s", "frame", "feature_id", "u_px", "v_px"])
def test_csv_without_a_required_column_names_it(files: Files, column: str) -> None:
    lines = _csv_lines(files)
    header = lines[0].split(",")
    j = header.index(column)
    cut = [",".join(c for i, c in enumerate(x.split(",")) if i != j) for x in lines]
    p = _write(files.dir / f"no_{column}.csv", cut)
    line = _fails(_vislog("estimate", p, *_flags(files)), 1, f"no_{column}.csv", column)
    assert "required" in line


def _calib_run(f: Files, calib: Path) -> subprocess.CompletedProcess[str]:
    return _vislog("estimate", f.tracks, "--calib", calib, "--reference", f.reference)


def test_unreadable_calibration(files: Files) -> None:
    missing = files.dir / "missing_cam.yaml"
    _fails(_calib_run(files, missing), 1, "missing_cam.yaml", "does not exist")
    binary = files.dir / "binary_cam.yaml"
    binary.write_bytes(b"\xff\xfe\x00\x81" * 50)
    _fails(_calib_run(files, binary), 1, "binary_cam.yaml")
    scalar = _write(files.dir / "scalar_cam.yaml", ["just a sentence"])
    _fails(_calib_run(files, scalar), 1, "scalar_cam.yaml")
    empty = _write(files.dir / "empty_cam.yaml", [""])
    _fails(_calib_run(files, empty), 1, "empty_cam.yaml", "empty")


def test_malformed_yaml_calibration(files: Files) -> None:
    bad = files.dir / "bad_cam.yaml"
    bad.write_text("camera_matrix: [1, 2\n  : : :\n")
    _fails(_calib_run(files, bad), 1, "bad_cam.yaml")


def test_calibration_without_K(files: Files) -> None:
    text = files.calib.read_text().splitlines()
    start = next(i for i, x in enumerate(text) if x.startswith("camera_matrix"))
    kept = [x for i, x in enumerate(text) if not (start <= i < start + 4)]
    p = _write(files.dir / "no_k.yaml", kept)
    line = _fails(
        _vislog("estimate", files.tracks, "--calib", p, "--reference", files.reference),
        1,
        "no_k.yaml",
    )
    assert "camera_matrix" in line or " K" in line


def test_reference_ids_never_in_the_log(files: Files) -> None:
    text = files.reference.read_text()
    shifted = files.dir / "other_ref.yaml"
    ids = [int(i) for i in files.ref.feature_ids]
    for i in sorted(ids, reverse=True):
        text = text.replace(f"id: {i},", f"id: {i + 1000},")
    shifted.write_text(text)
    line = _fails(
        _vislog("estimate", files.tracks, "--calib", files.calib, "--reference", shifted),
        1,
        "reference",
        "1000",
    )
    assert "appear in the log" in line


def test_duplicate_frame_id_rows(files: Files) -> None:
    lines = _csv_lines(files)
    p = _write(files.dir / "dup.csv", [*lines[:10], lines[5], *lines[10:]])
    frame, fid = lines[5].split(",")[1:3]
    _fails(
        _vislog("estimate", p, *_flags(files)), 1, "dup.csv", "duplicate", f"frame {frame}",
        f"feature_id {fid}",
    )  # fmt: skip


def test_non_monotonic_timestamps(files: Files) -> None:
    lines = _csv_lines(files)
    header = lines[0].split(",")
    it, ifr = header.index("t_s"), header.index("frame")
    out = [lines[0]]
    for x in lines[1:]:
        c = x.split(",")
        if c[ifr] == "30":  # frame 30 stamped before frame 29
            c[it] = "0.5"
        out.append(",".join(c))
    p = _write(files.dir / "backwards.csv", out)
    _fails(_vislog("estimate", p, *_flags(files)), 1, "backwards.csv", "non-monotonic", "frame 30")


# --------------------------------------------------------------------------------------------
# Usage: exit 2


def test_csv_without_calib_or_reference_is_a_usage_error(files: Files) -> None:
    res = _vislog("estimate", files.tracks)
    _fails(res, 2, "--calib")
    res = _vislog("estimate", files.tracks, "--calib", files.calib)
    _fails(res, 2, "--reference")


def test_unknown_format(files: Files) -> None:
    out = files.dir / "est.xml"
    _usage(_vislog("estimate", files.mcap, "--format", "xml", "-o", out), "--format", "xml")
    assert not out.exists()


def test_unknown_velocity_method(files: Files) -> None:
    _usage(_vislog("estimate", files.mcap, "--velocity-method", "magic"), "velocity-method")


# --------------------------------------------------------------------------------------------
# Degraded but usable inputs


def test_nan_values_warn_and_become_statuses(files: Files) -> None:
    lines = _csv_lines(files)
    header = lines[0].split(",")
    iu, iv, ifr = header.index("u_px"), header.index("v_px"), header.index("frame")
    out = [lines[0]]
    n_nan = 0
    for k, x in enumerate(lines[1:]):
        c = x.split(",")
        if c[ifr] in ("10", "11") or (c[ifr] == "20" and k % 2 == 0):
            c[iu] = "nan" if c[ifr] != "11" else ""
            c[iv] = "NaN" if c[ifr] == "20" else c[iv]
            n_nan += 1
        out.append(",".join(c))
    p = _write(files.dir / "nan.csv", out)
    res = _vislog("estimate", p, *_flags(files), "--format", "jsonl")
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    warnings = [x for x in res.stderr.splitlines() if x.startswith("vislog: warning:")]
    assert len(warnings) == 1 and f"{n_nan} observations" in warnings[0]
    assert "nan" in warnings[0].lower()
    est = _table(res.stdout)
    assert est["frame"].tolist() == list(range(N_FRAMES))  # every frame has a row
    ps = est["pose_status"]
    assert ps[10] != "ok" and ps[11] != "ok"  # no finite point left
    assert est["n_features"][10] == 0 and est["n_features"][11] == 0
    assert ps[20] == "ok"  # half the points are still plenty
    assert est["x_m"][10] is None and est["x_m"][11] is None  # NaN -> null in JSON
    others = np.setdiff1d(np.arange(N_FRAMES), [10, 11])
    assert np.all(ps[others] == "ok")


def test_truncated_mcap_estimates_every_complete_frame(tmp_path: Path) -> None:
    """Cut mid-chunk: exit 3, a warning, and exactly the frames the mcap library recovers."""
    from mcap.exceptions import McapError
    from mcap.reader import NonSeekingReader, make_reader

    from vislog.io.mcap_log import write_log

    fl = synthetic_flight(3000, noise_px=0.5, rng=np.random.default_rng(9))
    full = tmp_path / "full.mcap"
    write_log(full, tracks=fl.tracks, camera=fl.camera, reference=fl.reference)
    with full.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    assert len(chunks) >= 3, "the log must span several chunks for a mid-chunk cut"
    c = chunks[1]
    cut = c.chunk_start_offset + c.chunk_length // 2
    data = full.read_bytes()[:cut]
    part = tmp_path / "cut.mcap"
    part.write_bytes(data)
    # Oracle: the mcap library's linear reader, up to the damage.
    n_complete = 0
    with part.open("rb") as f:
        try:
            for _, ch, _ in NonSeekingReader(f).iter_messages(log_time_order=False):
                n_complete += ch.topic == "/vislog/tracks"
        except McapError:
            pass
    assert 0 < n_complete < 3000
    ref = _vislog("estimate", full, "--no-refine", "--format", "jsonl")
    assert ref.returncode == 0, ref.stderr
    res = _vislog("estimate", part, "--no-refine", "--format", "jsonl")
    assert res.returncode == 3, res.stderr
    assert "Traceback" not in res.stderr
    assert any(
        x.startswith("vislog: warning:") and "truncated" in x for x in res.stderr.splitlines()
    )
    got = res.stdout.splitlines()
    assert len(got) == n_complete
    assert got == ref.stdout.splitlines()[:n_complete]  # the same rows as from the whole log
    # Also from stdin (no seeking).
    res = _vislog("estimate", "-", "--no-refine", "--format", "jsonl", stdin=data)
    assert res.returncode == 3 and res.stdout.splitlines() == got


# --------------------------------------------------------------------------------------------
# Atomic outputs


def test_failed_run_leaves_no_output_and_keeps_an_existing_one(files: Files) -> None:
    d = files.dir / "atomic"
    d.mkdir()
    bad = _write(files.dir / "bad_for_atomic.csv", ["t_s,frame,feature_id,u_px", "0,0,0,1"])
    new = d / "new.parquet"
    _fails(_vislog("estimate", bad, *_flags(files), "-o", new), 1, "v_px")
    assert list(d.iterdir()) == []  # no partial file, no temp file left behind
    old = d / "old.csv"
    old.write_text("previous results\n")
    _fails(_vislog("estimate", bad, *_flags(files), "-o", old), 1, "v_px")
    assert old.read_text() == "previous results\n"
    assert sorted(x.name for x in d.iterdir()) == ["old.csv"]
    ok = _vislog("estimate", files.tracks, *_flags(files), "-o", old)
    assert ok.returncode == 0, ok.stderr
    text = old.read_text()
    assert text.startswith("t_s,frame,n_features,pose_status")
    assert len(text.splitlines()) == N_FRAMES + 1
    assert sorted(x.name for x in d.iterdir()) == ["old.csv"]


def test_output_into_a_missing_directory(files: Files) -> None:
    # One rule for every command (docs/cli.md): an output's missing parents are created...
    out = files.dir / "no_such_dir" / "deeper" / "est.csv"
    res = _vislog("estimate", files.mcap, "-o", out)
    assert res.returncode == 0, res.stderr
    assert out.read_text().startswith("t_s,frame,n_features,pose_status")
    # ... and removed again when the run fails before writing.
    bad = files.dir / "not_made" / "x" / "est.csv"
    _fails(_vislog("estimate", files.mcap, "-o", bad, "--calib", files.dir / "nope.yaml"), 1)
    assert not (files.dir / "not_made").exists()
