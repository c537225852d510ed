"""numpy <-> pyarrow for flat numeric and string columns, without importing pandas.

pyarrow imports pandas (0.3 s and more on a cold machine) the first time it converts to or from
numpy (``Array.to_numpy``, ``pa.array``), to look for pandas types. ``vislog estimate`` never needs
pandas, so its reading and writing go through the arrays' buffers instead. Types not handled
here (dates, nested types, ...) fall back to pyarrow's own conversion.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["CSV_THREADS_MIN_BYTES", "csv_threads", "from_numpy", "to_numpy"]

_FLOAT_NAMES = {"double": np.float64, "float": np.float32, "halffloat": np.float16}


def _numpy_dtype(arrow_type: Any) -> np.dtype[Any] | None:
    import pyarrow as pa

    name = str(arrow_type)
    if name in _FLOAT_NAMES:
        return np.dtype(_FLOAT_NAMES[name])
    if pa.types.is_integer(arrow_type):
        return np.dtype(name)  # "int64", "uint8", ...
    return None


def _valid_mask(arr: Any) -> np.ndarray:
    """(n,) bool: which entries of ``arr`` are not null (its validity bitmap, unpacked)."""
    n, off = len(arr), arr.offset
    bits = np.frombuffer(arr.buffers()[0], dtype=np.uint8)
    return np.unpackbits(bits, bitorder="little", count=off + n)[off:].astype(bool)


def to_numpy(arr: Any) -> np.ndarray:
    """A pyarrow ``Array`` (or single-chunk ``ChunkedArray``) of numbers as a new, writable array.

    Integers and floats keep their dtype; nulls become NaN (integers with nulls become float64).
    Other types are converted by pyarrow (``to_numpy(zero_copy_only=False)``).
    """
    if hasattr(arr, "combine_chunks"):
        arr = arr.combine_chunks()
    dtype = _numpy_dtype(arr.type)
    if dtype is None:
        return np.array(arr.to_numpy(zero_copy_only=False))
    n = len(arr)
    data = arr.buffers()[1]
    if data is None or n == 0:
        out = np.zeros(n, dtype=dtype)
    else:
        out = np.frombuffer(data, dtype=dtype, count=n, offset=arr.offset * dtype.itemsize).copy()
    if arr.null_count:
        if dtype.kind != "f":
            out = out.astype(np.float64)
        out[~_valid_mask(arr)] = np.nan
    return out


def from_numpy(values: np.ndarray) -> Any:
    """A 1-D numpy array as a pyarrow ``Array``.

    Floats: NaN becomes null (an empty CSV field), as ``pa.array(values, from_pandas=True)``.
    Integers: as they are. Strings and objects: ``str`` of each entry, ``None`` as null. Other
    dtypes (bool, dates, ...) by ``pa.array``.
    """
    import pyarrow as pa

    arr = np.asarray(values)
    n = arr.shape[0]
    if arr.dtype.kind in "iu" or (arr.dtype.kind == "f" and arr.dtype.itemsize in (4, 8)):
        data = np.ascontiguousarray(arr)
        validity = None
        if arr.dtype.kind == "f":
            nan = np.isnan(data)
            if nan.any():
                validity = pa.py_buffer(np.packbits(~nan, bitorder="little"))
        arrow_type = pa.from_numpy_dtype(data.dtype)
        return pa.Array.from_buffers(arrow_type, n, [validity, pa.py_buffer(data)])
    if arr.dtype.kind in "OUS":
        items = arr.tolist()
        valid = np.fromiter((v is not None for v in items), dtype=bool, count=n)
        encoded = [b"" if v is None else str(v).encode() for v in items]
        lengths = np.fromiter(map(len, encoded), dtype=np.int64, count=n)
        offsets = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(lengths, out=offsets[1:])
        kind = pa.string() if offsets[-1] < 2**31 else pa.large_string()
        offsets = offsets.astype(np.int32) if kind == pa.string() else offsets
        validity = None if valid.all() else pa.py_buffer(np.packbits(valid, bitorder="little"))
        return pa.Array.from_buffers(
            kind, n, [validity, pa.py_buffer(offsets), pa.py_buffer(b"".join(encoded))]
        )
    return pa.array(arr)


#: CSV inputs at least this large are parsed on pyarrow's thread pool (several 1 MiB blocks);
#: smaller ones in the calling thread. pyarrow's pool threads can abort the interpreter at
#: exit ("terminate called without an active exception", apache/arrow#34314): 2 of 300
#: ``vislog estimate`` runs on a small bad CSV did, 0 of 300 with no pool.
CSV_THREADS_MIN_BYTES = 4 << 20


def csv_threads(n_bytes: int) -> bool:
    """Whether to parse a CSV of ``n_bytes`` on pyarrow's thread pool."""
    return n_bytes >= CSV_THREADS_MIN_BYTES
