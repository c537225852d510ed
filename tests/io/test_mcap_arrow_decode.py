"""The pyarrow fast path for ``vislog.FeatureTracks`` agrees with the orjson decoder.

``_arrow_tracks`` decodes the common layout in C++; whatever it does not take (``None``) goes to
orjson. The orjson decoder is the reference: on every input below both give the same TrackLog
(or the same error), and the fast path is taken exactly where it is meant to be.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest

from vislog.data import TrackLog
from vislog.io.mcap_log import (
    _arrow_tracks,
    _decode_track_payloads,
    _decode_tracks_impl,
    _json_batch,
)

FIELDS = ("t_ns", "frame", "feature_id", "u_px", "v_px", "du_pxps", "dv_pxps")


def _message(frame: int, ids: list[int], rng: np.random.Generator, vel: bool = True) -> dict:
    n = len(ids)
    t_ns = 1_000_000_000 + frame * 33_333_333
    msg: dict[str, Any] = {
        "timestamp": {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000},
        "frame": frame,
        "ids": ids,
        "u_px": rng.uniform(0, 640, n).tolist(),
        "v_px": rng.uniform(0, 480, n).tolist(),
    }
    if vel:
        msg["du_pxps"] = rng.normal(0, 40, n).tolist()
        msg["dv_pxps"] = rng.normal(0, 40, n).tolist()
    return msg


def _plain(n_frames: int = 40, vel: bool = True, seed: int = 0) -> list[dict]:
    rng = np.random.default_rng(seed)
    return [_message(f, list(range(12)), rng, vel) for f in range(n_frames)]


def _payloads(msgs: list[dict]) -> tuple[list[bytes], list[int]]:
    datas = [json.dumps(m, separators=(",", ":")).encode() for m in msgs]
    return datas, [7_000 + i for i in range(len(datas))]


def _reference(datas: list[bytes], log_time: list[int]) -> TrackLog:
    return _decode_tracks_impl(_json_batch(datas, "/vislog/tracks", []), log_time)


def _assert_same(a: TrackLog, b: TrackLog) -> None:
    for name in FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        if y is None:
            assert x is None, name
            continue
        assert x is not None, name
        assert x.dtype == y.dtype, name
        np.testing.assert_array_equal(x, y, err_msg=name)


def _unsorted() -> list[dict]:
    msgs = _plain(30)
    rng = np.random.default_rng(1)
    for m in msgs:  # ids out of order within each frame
        perm = rng.permutation(len(m["ids"]))
        for k in ("ids", "u_px", "v_px", "du_pxps", "dv_pxps"):
            m[k] = [m[k][i] for i in perm]
    return [msgs[i] for i in rng.permutation(len(msgs))]  # frames out of order


def _with_nulls() -> list[dict]:
    msgs = _plain(20)
    msgs[3]["u_px"][2] = None  # NaN is written as null
    msgs[5]["dv_pxps"][0] = None
    return msgs


def _extra_fields_and_key_order() -> list[dict]:
    out = []
    for m in _plain(20):
        m = dict(reversed(list(m.items())))
        m["tracker"] = "klt"
        m["score"] = [0.5] * len(m["ids"])
        out.append(m)
    return out


def _integers_and_empty_frames() -> list[dict]:
    msgs = _plain(20)
    msgs[0]["u_px"] = [round(x) for x in msgs[0]["u_px"]]
    for k in ("ids", "u_px", "v_px", "du_pxps", "dv_pxps"):
        msgs[4][k] = []
    return msgs


def _no_timestamp_in_one() -> list[dict]:
    msgs = _plain(10)
    del msgs[6]["timestamp"]
    return msgs


def _velocities_in_some() -> list[dict]:
    msgs = _plain(10)
    del msgs[2]["du_pxps"], msgs[2]["dv_pxps"]
    return msgs


FAST = {
    "plain": _plain(),
    "no velocities": _plain(vel=False),
    "unsorted frames and ids": _unsorted(),
    "nulls as NaN": _with_nulls(),
    "extra fields, other key order": _extra_fields_and_key_order(),
    "integers, a frame without features": _integers_and_empty_frames(),
    "a message without timestamp": _no_timestamp_in_one(),
}


@pytest.mark.parametrize("case", list(FAST))
def test_fast_path_equals_orjson(case: str) -> None:
    datas, log_time = _payloads(FAST[case])
    fast = _arrow_tracks(datas, log_time)
    assert fast is not None, "the fast path should take this input"
    _assert_same(fast, _reference(datas, log_time))


def test_nan_and_log_time_fallback_are_what_orjson_gives() -> None:
    datas, log_time = _payloads(_with_nulls())
    fast = _arrow_tracks(datas, log_time)
    assert fast is not None and fast.du_pxps is not None
    assert np.isnan(fast.u_px[3 * 12 + 2]) and np.isnan(fast.dv_pxps[5 * 12])
    assert np.isfinite(fast.u_px).sum() == fast.u_px.size - 1
    datas, log_time = _payloads(_no_timestamp_in_one())
    fast = _arrow_tracks(datas, log_time)
    assert fast is not None
    np.testing.assert_array_equal(np.unique(fast.t_ns), log_time)  # one bad stamp: log times


def test_arrays_are_writable() -> None:
    datas, log_time = _payloads(_plain(5))
    fast = _arrow_tracks(datas, log_time)
    assert fast is not None
    for name in FIELDS:
        arr = getattr(fast, name)
        arr[0] = arr[0]  # downstream code may modify the arrays in place


def _invalid_json() -> tuple[list[bytes], list[int]]:
    datas, log_time = _payloads(_plain(10))
    datas[3] = datas[3][:-5]
    return datas, log_time


def _wrong_type() -> tuple[list[bytes], list[int]]:
    msgs = _plain(10)
    msgs[1]["u_px"][0] = "left"
    return _payloads(msgs)


SLOW = {
    "velocities in some messages": lambda: _payloads(_velocities_in_some()),
    "a message that is not JSON": _invalid_json,
    "a string among the numbers": _wrong_type,
    "no messages": lambda: ([], []),
}


@pytest.mark.parametrize("case", list(SLOW))
def test_other_inputs_go_to_orjson_with_its_result(case: str) -> None:
    datas, log_time = SLOW[case]()
    assert _arrow_tracks(datas, log_time) is None
    try:
        want: TrackLog | Exception = _reference(datas, log_time)
    except (KeyError, TypeError, ValueError) as err:
        want = err
    warnings: list[str] = []
    if isinstance(want, Exception):
        with pytest.raises(type(want)):
            _decode_track_payloads(datas, log_time, "/vislog/tracks", warnings)
        return
    got = _decode_track_payloads(datas, log_time, "/vislog/tracks", warnings)
    _assert_same(got, want)
    if case == "a message that is not JSON":
        assert got.n_observations == 9 * 12
        assert warnings == ["/vislog/tracks: 1 messages are not valid JSON and were skipped"]


@pytest.mark.parametrize("n_frames", [10, 4000])
def test_messages_over_several_lines_decode_as_with_orjson(n_frames: int) -> None:
    """Pretty-printed messages: pyarrow parses them within a block and fails (so orjson takes
    over) where one straddles two blocks; either way the result is orjson's. 4,000 frames make
    a 6 MB log of 1 MiB blocks."""
    datas, log_time = _payloads(_plain(n_frames))
    datas = [json.dumps(json.loads(d), indent=2).encode() for d in datas]
    assert sum(map(len, datas)) > (5 << 20) or n_frames < 100
    got = _decode_track_payloads(datas, log_time, "/vislog/tracks", [])
    _assert_same(got, _reference(datas, log_time))


def test_mismatched_lengths_are_an_error_either_way() -> None:
    msgs = _plain(6)
    msgs[2]["v_px"] = msgs[2]["v_px"][:-1]
    datas, log_time = _payloads(msgs)
    assert _arrow_tracks(datas, log_time) is None
    with pytest.raises(ValueError):
        _decode_track_payloads(datas, log_time, "/vislog/tracks", [])
