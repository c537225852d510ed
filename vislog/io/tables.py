"""Column tables in CSV, Parquet and JSON Lines (pyarrow underneath).

A table is a ``dict[str, numpy.ndarray]`` of equal-length 1-D columns, in column order. Numbers
are written losslessly (shortest round-trip representation), NaN as an empty CSV field (``null``
in JSON Lines and Parquet), and read back as NaN. String columns (``str``/``object`` arrays) are
allowed. ``-`` is standard output / input; Parquet goes to a pipe as well (buffered in memory).

pyarrow's CSV writer is about 9x faster than ``pandas.DataFrame.to_csv``.
"""

from __future__ import annotations

import io
import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import orjson

from vislog.errors import InputError, printable
from vislog.io._arrow import csv_threads, from_numpy, to_numpy
from vislog.io.atomic import atomic_output, is_stdio

__all__ = ["FORMATS", "infer_format", "read_table", "sniff_format", "write_table"]

#: Table formats understood by :func:`write_table` and :func:`read_table`.
FORMATS = ("csv", "parquet", "jsonl")

_EXTENSIONS = {
    ".csv": "csv",
    ".parquet": "parquet",
    ".pq": "parquet",
    ".jsonl": "jsonl",
    ".ndjson": "jsonl",
}

#: The table extensions vislog writes and reads (lower case) -> format; an output name with
#: another extension is refused by the CLI (``vislog.cli._common.output_format``).
TABLE_EXTENSIONS = _EXTENSIONS


def infer_format(path: str | os.PathLike[str]) -> str:
    """Table format from a file name's extension: ``csv`` (default), ``parquet`` or ``jsonl``."""
    if is_stdio(path):
        return "csv"
    return _EXTENSIONS.get(Path(path).suffix.lower(), "csv")


def sniff_format(head: bytes) -> str:
    """Table format from the first bytes of a file (Parquet magic, a JSON object, else CSV),
    as :func:`vislog.io.inputs.sniff_input` tells it."""
    from vislog.io.inputs import InputKind, sniff_input

    kind = sniff_input(head)
    return {InputKind.PARQUET: "parquet", InputKind.JSONL: "jsonl"}.get(kind, "csv")


def _arrow_table(columns: Mapping[str, Any]) -> Any:
    import pyarrow as pa

    arrays = []
    n: int | None = None
    for name, values in columns.items():
        arr = np.asarray(values)
        if arr.ndim != 1:
            raise ValueError(f"table column {name!r} must be 1-D, got shape {arr.shape}")
        if n is None:
            n = arr.shape[0]
        elif arr.shape[0] != n:
            raise ValueError(f"table column {name!r} has {arr.shape[0]} rows, expected {n}")
        # NaN becomes null (an empty CSV field); strings are str() of each entry, None null.
        arrays.append(from_numpy(arr))
    return pa.Table.from_arrays(arrays, names=list(columns))


def _jsonl_bytes(columns: Mapping[str, Any]) -> bytes:
    names = list(columns)
    lists = []
    for name in names:
        arr = np.asarray(columns[name])
        if arr.dtype.kind in "OUS":
            lists.append([None if v is None else str(v) for v in arr])
        else:
            lists.append(arr.tolist())
    # orjson writes NaN and inf as null.
    lines = [orjson.dumps(dict(zip(names, row, strict=True))) for row in zip(*lists, strict=True)]
    return b"".join(line + b"\n" for line in lines)


def _csv_header(names: list[str]) -> bytes:
    """The header line with minimal quoting (names are quoted only when they need it)."""
    import csv

    out = io.StringIO()
    csv.writer(out, lineterminator="\n").writerow(names)
    return out.getvalue().encode("utf-8")


def _plain_strings(columns: Mapping[str, Any]) -> bool:
    """True when no string value needs CSV quoting (no separator, quote or line break)."""
    for values in columns.values():
        arr = np.asarray(values)
        if arr.dtype.kind not in "USO":
            continue
        uniq = np.unique(arr.astype(str))
        for ch in (",", '"', "\n", "\r"):
            if np.any(np.char.find(uniq, ch) >= 0):
                return False
        if np.any(uniq == ""):
            return False  # an empty string must stay distinguishable from a missing value
    return True


def write_table(path: str | os.PathLike[str], columns: Mapping[str, Any], fmt: str) -> None:
    """Write a column table atomically.

    Parameters
    ----------
    path : str or PathLike
        Output file, or ``"-"`` for standard output.
    columns : mapping of str to (N,) arrays
        Columns in output order; numeric, boolean or string.
    fmt : {"csv", "parquet", "jsonl"}
        Output format (see :func:`infer_format`).
    """
    if fmt not in FORMATS:
        raise ValueError(f"unknown table format {fmt!r}; expected one of {', '.join(FORMATS)}")
    if fmt == "jsonl":
        data = _jsonl_bytes(columns)
        with atomic_output(path) as fh:
            fh.write(data)
        return
    table = _arrow_table(columns)
    buf = io.BytesIO()
    if fmt == "csv":
        import pyarrow.csv as pacsv

        buf.write(_csv_header(list(columns)))
        if table.num_rows:
            # pyarrow's "needed" quotes every string; plain identifiers such as the statuses
            # read better unquoted (`cut -d, -f4` and awk see ok, not "ok").
            style = "none" if _plain_strings(columns) else "needed"
            opts = pacsv.WriteOptions(include_header=False, quoting_style=style)
            pacsv.write_csv(table, buf, write_options=opts)
    else:
        import pyarrow.parquet as pq

        pq.write_table(table, buf, compression="zstd")
    with atomic_output(path) as fh:
        fh.write(buf.getbuffer())


def _read_source(path: str | os.PathLike[str]) -> bytes:
    if is_stdio(path):
        return sys.stdin.buffer.read()
    p = Path(path)
    if not p.exists():
        raise InputError(f"table {p} does not exist; check the path")
    if p.is_dir():
        raise InputError(f"table {p} is a directory; give a file")
    return p.read_bytes()


def _columns_from_arrow(table: Any) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for name, col in zip(table.column_names, table.columns, strict=True):
        import pyarrow as pa

        chunked = col.combine_chunks() if col.num_chunks != 1 else col.chunk(0)
        if pa.types.is_string(chunked.type) or pa.types.is_large_string(chunked.type):
            out[name] = np.array(chunked.to_pylist(), dtype=object)
        elif pa.types.is_null(chunked.type):
            out[name] = np.full(len(chunked), np.nan)
        else:  # numbers (nulls as NaN, integers with nulls as float64); other types by pyarrow
            out[name] = to_numpy(chunked)
    return out


def read_table(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """Read a CSV, Parquet or JSON Lines table into numpy columns.

    The format comes from the extension, or from the content for ``-`` and unknown extensions.
    Empty CSV fields and ``null`` read back as NaN in numeric columns.

    Returns
    -------
    dict of str to (N,) numpy arrays
        Column order as in the file; strings as ``object`` arrays.

    Raises
    ------
    InputError
        Missing, empty or unparsable file.
    """
    import pyarrow as pa

    data = _read_source(path)
    name = "stdin" if is_stdio(path) else str(path)
    if not data.strip():
        raise InputError(f"table {name} is empty; expected a header line and rows")
    ext = "" if is_stdio(path) else Path(path).suffix.lower()
    fmt = _EXTENSIONS.get(ext) or sniff_format(data[:64])
    if fmt == "csv" and _binary(data):
        raise InputError(
            f"table {name} is not a CSV (binary data); expected a text table with a header "
            "line (CSV), or a Parquet or JSON Lines file"
        )
    try:
        if fmt == "parquet":
            import pyarrow.parquet as pq

            # In memory already: read by the file reader itself, not through the dataset scanner
            # (pq.read_table), whose asynchronous scan runs on Arrow's I/O thread pool even with
            # use_threads=False; those threads can outlive the interpreter and abort it at exit
            # (apache/arrow#34314: "terminate called without an active exception", seen once in
            # CI on this reader with pre_buffer=False as well).
            table = pq.ParquetFile(pa.BufferReader(data), pre_buffer=False).read(use_threads=False)
        elif fmt == "jsonl":
            import pyarrow.json as pajson

            table = pajson.read_json(pa.BufferReader(data))
        else:
            import pyarrow.csv as pacsv

            table = pacsv.read_csv(
                pa.BufferReader(data),
                read_options=pacsv.ReadOptions(use_threads=csv_threads(len(data))),
            )
    except (pa.ArrowInvalid, OSError) as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise InputError(f"cannot read {fmt} table {name}: {printable(first)}") from None
    try:
        return _columns_from_arrow(table)
    except UnicodeDecodeError:
        raise InputError(
            f"table {name}: its header line is not UTF-8 text; expected column names such as "
            "t_s,x_m,y_m,z_m"
        ) from None


def _binary(data: bytes) -> bool:
    """Whether a would-be CSV is binary data: the input sniffer's verdict on its head (a NUL
    byte, an MCAP or Parquet magic, bytes that are not text)."""
    from vislog.io.inputs import HEAD_BYTES, InputKind, sniff_input

    return sniff_input(bytes(data[:HEAD_BYTES])) in (
        InputKind.BINARY,
        InputKind.MCAP,
        InputKind.PARQUET,
    )
