"""read_input: MCAP or tracks CSV, told apart by content (paths, bytes, stdin)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _io_fixtures import make_camera, make_tracks

from vislog.errors import InputError
from vislog.io.logs.read import read_input
from vislog.io.logs.tracks_csv import write_tracks_csv
from vislog.io.mcap_log import write_log


def test_csv_and_mcap_give_the_same_tracks(tmp_path: Path) -> None:
    tracks = make_tracks(np.random.default_rng(3), 30, 5)
    write_tracks_csv(tmp_path / "t.csv", tracks)
    write_log(tmp_path / "t.mcap", tracks=tracks, camera=make_camera())
    a = read_input(tmp_path / "t.csv")
    b = read_input((tmp_path / "t.mcap").read_bytes())
    assert a.camera is None and b.camera is not None
    assert a.tracks is not None and b.tracks is not None
    for k in ("t_ns", "frame", "feature_id", "u_px", "v_px", "du_pxps", "dv_pxps"):
        np.testing.assert_array_equal(getattr(a.tracks, k), getattr(b.tracks, k), err_msg=k)


def test_stdin_is_sniffed(tmp_path: Path) -> None:
    tracks = make_tracks(np.random.default_rng(4), 12, 3)
    write_log(tmp_path / "t.mcap", tracks=tracks)
    write_tracks_csv(tmp_path / "t.csv", tracks)
    code = (
        "from vislog.io.logs.read import read_input; print(read_input('-').tracks.n_observations)"
    )
    for f in ("t.mcap", "t.csv"):
        out = subprocess.run(
            [sys.executable, "-c", code],
            input=(tmp_path / f).read_bytes(),
            capture_output=True,
            check=True,
        )
        assert int(out.stdout) == tracks.n_observations


def test_errors_name_the_real_source(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="does not exist"):
        read_input(tmp_path / "nope.csv")
    (tmp_path / "e.csv").write_bytes(b"")
    with pytest.raises(InputError, match="is empty"):
        read_input(tmp_path / "e.csv")
    (tmp_path / "bad.csv").write_text("t_s,frame,u_px,v_px\n0,0,1,2\n")
    with pytest.raises(
        InputError, match=r"tracks file .*bad\.csv lacks required column feature_id"
    ):
        read_input(tmp_path / "bad.csv")
    cut = tmp_path / "cut.mcap"
    write_log(tmp_path / "ok.mcap", tracks=make_tracks(np.random.default_rng(1), 3000, 25))
    cut.write_bytes((tmp_path / "ok.mcap").read_bytes()[:1_500_000])
    log = read_input(cut)
    assert log.truncated and str(cut) in log.warnings[0]
