"""The optional ``sigma_px`` column of tracks: CSV and MCAP, with it, without it, partly unknown.

Oracles: CSV text written here by hand (Python's csv module, not vislog's writer), and the
arrays the TrackLog was built from.
"""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from _io_fixtures import make_tracks
from mcap.reader import make_reader

from vislog.io.logs.mcap.decode import decode_tracks_orjson
from vislog.io.logs.tracks_csv import read_tracks_csv, write_tracks_csv
from vislog.io.mcap_log import read_log, write_log


@pytest.fixture(scope="module")
def tracks_with_sigma():
    rng = np.random.default_rng(4)
    t = make_tracks(rng, 40, 9)
    sigma = rng.uniform(0.05, 2.0, t.n_observations)
    sigma[rng.random(sigma.size) < 0.1] = np.nan  # some unknown
    return dataclasses.replace(t, sigma_px=sigma)


def _same(a, b) -> None:
    for k in ("t_ns", "frame", "feature_id", "u_px", "v_px", "du_pxps", "dv_pxps", "sigma_px"):
        x, y = getattr(a, k), getattr(b, k)
        assert (x is None) == (y is None), k
        if x is not None:
            np.testing.assert_array_equal(x, y, err_msg=k)


def test_a_hand_written_csv_with_and_without_sigma_reads(tmp_path: Path) -> None:
    rows = [(0.0, 0, 1, 10.5, 20.25, "0.3"), (0.0, 0, 2, 11.0, 21.0, ""),
            (0.033, 1, 1, 10.75, 20.5, "nan"), (0.033, 1, 2, 11.5, 21.5, "1.5")]  # fmt: skip
    with open(tmp_path / "new.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t_s", "frame", "feature_id", "u_px", "v_px", "sigma_px"])
        w.writerows(rows)
    with open(tmp_path / "old.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t_s", "frame", "feature_id", "u_px", "v_px"])
        w.writerows([r[:5] for r in rows])
    new = read_tracks_csv(tmp_path / "new.csv")
    old = read_tracks_csv(tmp_path / "old.csv")
    assert old.sigma_px is None and not old.has_sigma  # an old file: no sigma (unknown)
    np.testing.assert_array_equal(new.sigma_px, [0.3, np.nan, np.nan, 1.5])
    np.testing.assert_array_equal(new.u_px, old.u_px)
    np.testing.assert_array_equal(new.feature_id, [1, 2, 1, 2])


def test_csv_round_trip_with_and_without_sigma(tmp_path: Path, tracks_with_sigma) -> None:
    for name, t in (("with", tracks_with_sigma), ("without", dataclasses.replace(
            tracks_with_sigma, sigma_px=None))):  # fmt: skip
        path = tmp_path / f"{name}.csv"
        write_tracks_csv(path, t)
        header = path.read_text().splitlines()[0].split(",")
        assert ("sigma_px" in header) == (t.sigma_px is not None)
        assert header[:5] == ["t_s", "frame", "feature_id", "u_px", "v_px"]  # names unchanged
        _same(read_tracks_csv(path), t)


def test_mcap_round_trip_with_and_without_sigma(tmp_path: Path, tracks_with_sigma) -> None:
    for name, t in (("with", tracks_with_sigma), ("without", dataclasses.replace(
            tracks_with_sigma, sigma_px=None))):  # fmt: skip
        path = tmp_path / f"{name}.mcap"
        write_log(path, tracks=t)
        _same(read_log(path).tracks, t)  # pyarrow's decoder
        with open(path, "rb") as fh:
            msgs = [json.loads(m.data) for _, _, m in make_reader(fh).iter_messages(
                topics=["/vislog/tracks"])]  # fmt: skip
        assert all(("sigma_px" in m) == (t.sigma_px is not None) for m in msgs)
        _same(decode_tracks_orjson(msgs, [0] * len(msgs)), t)  # orjson's decoder


def test_mcap_messages_with_sigma_in_some_frames_only_read_unknown_elsewhere(
    tracks_with_sigma,
) -> None:
    msgs = [
        {"timestamp": {"sec": 0, "nsec": 0}, "frame": 0, "ids": [1, 2], "u_px": [1.0, 2.0],
         "v_px": [3.0, 4.0], "sigma_px": [0.5, None]},
        {"timestamp": {"sec": 0, "nsec": 5}, "frame": 1, "ids": [1], "u_px": [1.5], "v_px": [3.5]},
    ]  # fmt: skip
    t = decode_tracks_orjson(msgs, [0, 5])
    np.testing.assert_array_equal(t.sigma_px, [0.5, np.nan, np.nan])
