"""Atomic outputs and column tables (CSV / Parquet / JSON Lines)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vislog.errors import InputError
from vislog.io.atomic import CountingWriter, atomic_output
from vislog.io.tables import infer_format, read_table, sniff_format, write_table


def test_atomic_output_replaces_only_on_success(tmp_path: Path) -> None:
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")

    def crash() -> None:
        with atomic_output(target) as fh:
            fh.write(b"half-written")
            raise RuntimeError("writer crashed")

    with pytest.raises(RuntimeError):
        crash()
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.bin"]  # temp file removed
    with atomic_output(target) as fh:
        fh.write(b"new")
    assert target.read_bytes() == b"new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.bin"]


def test_atomic_output_text_and_missing_directory(tmp_path: Path) -> None:
    with atomic_output(tmp_path / "a.txt", binary=False) as fh:
        fh.write("é\n")
    assert (tmp_path / "a.txt").read_bytes() == "é\n".encode()
    with (
        pytest.raises(InputError, match="does not exist"),
        atomic_output(tmp_path / "nope" / "a.txt"),
    ):
        pass


def test_counting_writer_tells_bytes_on_a_pipe() -> None:
    r, w = os.pipe()
    with os.fdopen(w, "wb") as raw, os.fdopen(r, "rb") as rd:
        with pytest.raises(OSError):
            raw.tell()
        cw = CountingWriter(raw)
        cw.write(b"abc")
        cw.write(b"de")
        assert cw.tell() == 5
        cw.flush()
        raw.close()
        assert rd.read() == b"abcde"


@pytest.mark.parametrize(
    ("fmt", "ext"), [("csv", ".csv"), ("parquet", ".parquet"), ("jsonl", ".jsonl")]
)
def test_table_round_trip_nan_and_strings(tmp_path: Path, fmt: str, ext: str) -> None:
    rng = np.random.default_rng(3)
    x = rng.normal(size=50) * 10.0 ** rng.integers(-300, 300, 50)
    x[[3, 17]] = np.nan
    cols = {
        "t_s": np.arange(50) / 30.0,
        "frame": np.arange(50, dtype=np.int64),
        "x": x,
        "status": np.array(["ok", "too_few_points", "a,b", 'quote"d', ""] * 10, dtype=object),
    }
    path = tmp_path / f"t{ext}"
    write_table(path, cols, fmt)
    back = read_table(path)
    assert list(back) == list(cols)  # column order preserved
    np.testing.assert_array_equal(back["t_s"], cols["t_s"])  # bit-exact floats
    assert back["frame"].dtype.kind == "i"
    np.testing.assert_array_equal(back["frame"], cols["frame"])
    np.testing.assert_array_equal(np.isnan(back["x"]), np.isnan(x))
    np.testing.assert_array_equal(back["x"][~np.isnan(x)], x[~np.isnan(x)])
    assert back["status"].tolist() == cols["status"].tolist()


def test_csv_nan_is_an_empty_field(tmp_path: Path) -> None:
    write_table(tmp_path / "a.csv", {"a": np.array([1.5, np.nan]), "b": np.array([1, 2])}, "csv")
    assert (tmp_path / "a.csv").read_text() == "a,b\n1.5,1\n,2\n"


def test_formats_by_extension_and_content(tmp_path: Path) -> None:
    assert infer_format("x.CSV") == "csv"
    assert infer_format("x.pq") == "parquet"
    assert infer_format("x.parquet") == "parquet"
    assert infer_format("x.ndjson") == "jsonl"
    assert infer_format("x.dat") == "csv"
    cols = {"a": np.array([1.0, 2.0])}
    for fmt in ("csv", "parquet", "jsonl"):
        p = tmp_path / f"noext_{fmt}.dat"
        write_table(p, cols, fmt)
        assert sniff_format(p.read_bytes()[:16]) == fmt
        np.testing.assert_array_equal(read_table(p)["a"], cols["a"])


def test_parquet_to_a_pipe_and_back_from_stdin(tmp_path: Path) -> None:
    code = (
        "import numpy as np; from vislog.io.tables import write_table;"
        "write_table('-', {'a': np.array([0.1, np.nan, 3.0]), 's': np.array(['x', 'y', 'z'])}, 'parquet')"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, check=True).stdout
    assert out.startswith(b"PAR1")
    back = subprocess.run(
        [
            sys.executable,
            "-c",
            "from vislog.io.tables import read_table; t = read_table('-'); print(t['a'].tolist(), t['s'].tolist())",
        ],
        input=out,
        capture_output=True,
        check=True,
    ).stdout.decode()
    assert back.strip() == "[0.1, nan, 3.0] ['x', 'y', 'z']"


def test_read_table_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="does not exist"):
        read_table(tmp_path / "missing.csv")
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(InputError, match="empty"):
        read_table(tmp_path / "empty.csv")
    (tmp_path / "ragged.csv").write_text("a,b\n1,2\n3\n")
    with pytest.raises(InputError, match="cannot read csv table"):
        read_table(tmp_path / "ragged.csv")
