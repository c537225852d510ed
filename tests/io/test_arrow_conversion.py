"""vislog's pandas-free numpy <-> pyarrow conversions agree with pyarrow's own."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from vislog.io._arrow import from_numpy, to_numpy

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data" / "landing.mcap"


def _floats(rng: np.random.Generator, n: int) -> np.ndarray:
    x = rng.normal(0, 1e3, n)
    x[rng.random(n) < 0.2] = np.nan
    x[:3] = [np.inf, -np.inf, -0.0]
    return x


@pytest.mark.parametrize("n", [0, 1, 7, 8, 9, 1000])
def test_from_numpy_equals_pa_array(n: int) -> None:
    rng = np.random.default_rng(n)
    f = _floats(rng, max(n, 3))[:n]
    assert from_numpy(f).equals(pa.array(f, from_pandas=True))  # NaN -> null
    f32 = f.astype(np.float32)
    assert from_numpy(f32).equals(pa.array(f32, from_pandas=True))
    for dtype in (np.int64, np.int32, np.uint8):
        i = rng.integers(0, 200, n).astype(dtype)
        assert from_numpy(i).equals(pa.array(i))
    words = np.array(rng.choice(["ok", "too_few_points", "dégénéré", ""], n), dtype=object)
    if n > 2:
        words[1] = None
    want = pa.array([None if w is None else str(w) for w in words], type=pa.string())
    got = from_numpy(words)
    assert got.equals(want)
    got.validate(full=True)
    plain = words.astype(str)
    assert from_numpy(plain).equals(pa.array(plain.tolist(), type=pa.string()))


def test_to_numpy_equals_pyarrow_to_numpy() -> None:
    rng = np.random.default_rng(1)
    f = _floats(rng, 1001)
    arr = pa.array(f, from_pandas=True)
    for a in (arr, arr.slice(3, 500), arr.slice(1000), pa.chunked_array([arr.slice(5, 9)])):
        want = a.to_numpy(zero_copy_only=False)
        got = to_numpy(a)
        np.testing.assert_array_equal(got, want)  # NaN where null, in place
        assert got.dtype == np.float64 and got.flags.writeable
    ints = pa.array([1, None, 3, 4, None, 6, 7, 8, 9], type=pa.int64())
    for a in (ints, ints.slice(2, 5)):
        got = to_numpy(a)
        np.testing.assert_array_equal(got, a.to_numpy(zero_copy_only=False))
        assert got.dtype == np.float64  # integers with nulls become floats
    clean = pa.array(np.arange(20, dtype=np.int32)).slice(4, 10)
    got = to_numpy(clean)
    assert got.dtype == np.int32 and got.tolist() == list(range(4, 14))
    got[0] = -1  # a copy, writable
    assert clean[0].as_py() == 4
    stamps = pa.array(np.array([0, 1, 2], dtype="datetime64[s]"))
    np.testing.assert_array_equal(to_numpy(stamps), stamps.to_numpy())  # other types: pyarrow


def test_round_trip_through_parquet_and_csv(tmp_path: Path) -> None:
    from vislog.io.tables import read_table, write_table

    rng = np.random.default_rng(2)
    cols = {
        "x_m": _floats(rng, 50),
        "frame": np.arange(50, dtype=np.int64),
        "pose_status": np.array(["ok"] * 49 + ["collinear"], dtype=object),
    }
    for fmt in ("parquet", "csv"):
        path = tmp_path / f"t.{fmt}"
        write_table(path, cols, fmt)
        back = read_table(path)
        x = np.where(np.isnan(cols["x_m"]), np.nan, cols["x_m"])
        np.testing.assert_array_equal(back["x_m"], x)
        np.testing.assert_array_equal(back["frame"], cols["frame"])
        assert back["pose_status"].tolist() == cols["pose_status"].tolist()


@pytest.mark.parametrize("fmt", ["parquet", "csv", "jsonl"])
def test_vislog_estimate_does_not_import_pandas(tmp_path: Path, fmt: str) -> None:
    """pandas costs 0.3 s of start-up and is not needed to estimate (pyarrow would import it)."""
    out = tmp_path / f"est.{fmt}"
    code = (
        "import sys\n"
        "from vislog.cli.main import main\n"
        f"sys.argv = ['vislog', 'estimate', {str(SAMPLE)!r}, '-o', {str(out)!r}]\n"
        "try:\n    main()\nexcept SystemExit as e:\n    assert not e.code, e.code\n"
        "print('pandas' in sys.modules)\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "False", res.stderr
    assert out.stat().st_size > 0
