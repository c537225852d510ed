"""Tracks CSV: parsing, ordering, NaN handling, lossless writing, and every bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _io_fixtures import make_tracks
from hypothesis import given, settings
from hypothesis import strategies as st

from vislog.data import TrackLog
from vislog.errors import InputError
from vislog.io.logs.tracks_csv import count_nonfinite, read_tracks_csv, write_tracks_csv

HEADER = "t_s,frame,feature_id,u_px,v_px\n"


def test_parse_sorts_rounds_and_ignores_extra_columns() -> None:
    text = (
        "note,t_s,frame,feature_id,u_px,v_px,du_pxps,dv_pxps\n"
        "x,0.0333333334,1,7,10.5,20.25,1,2\n"
        "y,0.0,0,3,1,2,3,4\n"
        "z,0.0333333334,1,2,5e-3,-7,5,6\n"
    )
    t = read_tracks_csv(text.encode())
    assert t.frame.tolist() == [0, 1, 1]
    assert t.feature_id.tolist() == [3, 2, 7]
    assert t.t_ns.tolist() == [0, 33333333, 33333333]  # round(t_s * 1e9)
    assert t.u_px.tolist() == [1.0, 5e-3, 10.5]
    assert t.du_pxps is not None and t.du_pxps.tolist() == [3.0, 5.0, 1.0]
    assert t.dv_pxps is not None and t.dv_pxps.tolist() == [4.0, 6.0, 2.0]


def test_nonfinite_coordinates_are_kept_as_nan() -> None:
    text = HEADER + "0,0,0,nan,1\n0,0,1,inf,2\n0,0,2,,3\n0,0,3,4,-inf\n0,0,4,5,6\n"
    t = read_tracks_csv(text.encode())
    assert np.isnan(t.u_px[:3]).all() and np.isnan(t.v_px[3])
    assert np.isfinite(t.u_px[4]) and np.isfinite(t.v_px[4])
    assert count_nonfinite(t) == 4
    assert t.du_pxps is None


def test_file_path_and_stdin_like_bytes_agree(tmp_path: Path) -> None:
    text = HEADER + "0.5,2,1,3,4\n"
    p = tmp_path / "t.csv"
    p.write_text(text)
    a, b = read_tracks_csv(p), read_tracks_csv(text.encode())
    _assert_same(a, b)
    assert a.t_ns.tolist() == [500_000_000]


def _assert_same(a: TrackLog, b: TrackLog) -> None:
    for k in ("t_ns", "frame", "feature_id", "u_px", "v_px", "du_pxps", "dv_pxps"):
        x, y = getattr(a, k), getattr(b, k)
        if x is None or y is None:
            assert x is None and y is None, k
        else:
            np.testing.assert_array_equal(x, y, err_msg=k)  # NaN == NaN here, exact otherwise


def test_write_read_is_lossless(tmp_path: Path) -> None:
    tracks = make_tracks(np.random.default_rng(1), 40, 12)
    write_tracks_csv(tmp_path / "t.csv", tracks)
    _assert_same(read_tracks_csv(tmp_path / "t.csv"), tracks)


finite = st.floats(allow_nan=True, allow_infinity=False, width=64)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(finite, finite), min_size=1, max_size=30), st.integers(0, 10**15))
def test_write_read_lossless_property(
    tmp_path_factory: pytest.TempPathFactory, uv: list[tuple[float, float]], t0: int
) -> None:
    n = len(uv)
    arr = np.array(uv, dtype=np.float64).reshape(n, 2)
    tracks = TrackLog(
        t_ns=np.full(n, t0),
        frame=np.zeros(n),
        feature_id=np.arange(n),
        u_px=arr[:, 0],
        v_px=arr[:, 1],
    )
    p = tmp_path_factory.mktemp("prop") / "t.csv"
    write_tracks_csv(p, tracks)
    _assert_same(read_tracks_csv(p), tracks)


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("", "is empty"),
        ("   \n", "is empty"),
        (HEADER, "no rows"),
        (
            "t_s,frame,u_px,v_px\n0,0,1,2\n",
            r"lacks required column feature_id; found columns: t_s, frame, u_px, v_px",
        ),
        (
            "time,frame,id,u,v\n0,0,1,2,3\n",
            r"lacks required column t_s \(and feature_id, u_px, v_px\)",
        ),
        ("t_s,frame,feature_id,u_px,v_px,du_pxps\n0,0,1,2,3,4\n", "add dv_pxps"),
        (HEADER + "0,0,1,abc,3\n", r"column u_px at row 1 \(line 2\) has non-numeric value 'abc'"),
        (
            HEADER + "0,0,1,2,3\n0,x,1,2,3\n",
            r"column frame at row 2 \(line 3\) has non-numeric value 'x'",
        ),
        (HEADER + "0,0.5,1,2,3\n", "frame must be an integer"),
        (HEADER + ",0,1,2,3\n", r"column t_s at row 1 \(line 2\) is empty"),
        (
            HEADER + "0,0,1,2,3\n0,1,1,2,3\n0.1,1,5,2,3\n0.1,1,5,9,9\n",
            r"duplicate observation of frame 1, feature_id 5 at row 3 \(line 4\) and row 4",
        ),
        (
            HEADER + "0.1,1,1,2,3\n0.2,1,2,2,3\n",
            r"frame 1 has two different t_s values \(0.1 and 0.2",
        ),
        (HEADER + "0.5,1,1,2,3\n0.4,2,1,2,3\n", r"non-monotonic timestamps: frame 2 has t_s=0.4"),
        ("a,b\n1,2,3\n", "is not a valid CSV"),
    ],
)
def test_bad_inputs_name_the_problem(text: str, pattern: str) -> None:
    with pytest.raises(InputError, match=pattern):
        read_tracks_csv(text.encode())


def test_missing_binary_and_mcap_inputs(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="does not exist"):
        read_tracks_csv(tmp_path / "nope.csv")
    with pytest.raises(InputError, match="binary data"):
        read_tracks_csv(b"\x00\x01\x02garbage")
    with pytest.raises(InputError, match="is an MCAP log"):
        read_tracks_csv(b"\x89MCAP0\r\n....")
    with pytest.raises(InputError, match="is a directory"):
        read_tracks_csv(tmp_path)
