"""ArUco dictionary files: OpenCV's ``Dictionary::readDictionary`` / ``writeDictionary`` format.

An OpenCV FileStorage YAML file (``docs/log-format.md``, "Dictionary files")::

    %YAML:1.0
    ---
    nmarkers: 35
    markersize: 6
    maxCorrectionBits: 0          # optional, default 0
    marker_0: "101011111011111001001001101100000000"
    marker_1: "000000000010011001010011111010111000"
    ...

``marker_k`` is the code of marker ``k``: ``markersize``² characters ``0``/``1``, row by row from
the top-left of the upright marker, ``1`` white (OpenCV's order; :mod:`vislog.geometry.marker_dictionary`).
OpenCV's reader takes any character but ``0`` as 1; vislog takes only ``0`` and ``1`` and says
which marker has another. The file is parsed here (PyYAML after the FileStorage directive line),
not through ``cv2.FileStorage``, so that a bad file is named with its field;
``tests/io/test_dictionary_file.py`` checks both directions against OpenCV's own reader and
writer.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from vislog.errors import ConfigError
from vislog.geometry.marker_dictionary import CustomDictionary
from vislog.io.atomic import atomic_output

__all__ = [
    "DICTIONARY_SUFFIXES",
    "is_dictionary_file",
    "read_dictionary_file",
    "write_dictionary_file",
]

#: A ``dictionary`` value ending so (case-insensitive) names a dictionary file.
DICTIONARY_SUFFIXES = (".yml", ".yaml")

_DIRECTIVE = re.compile(r"^%YAML[: ]\s*\d+\.\d+\s*$")


def is_dictionary_file(value: object) -> bool:
    """True when a ``dictionary`` value names a file (it ends in ``.yml`` or ``.yaml``)."""
    return isinstance(value, str) and value.strip().lower().endswith(DICTIONARY_SUFFIXES)


def _count(path: Path, doc: Mapping[str, Any], key: str, low: int) -> int:
    value = doc.get(key)
    if value is None:
        raise ConfigError(
            f"dictionary file {path}: {key} is missing (an OpenCV dictionary file has "
            "nmarkers, markersize and marker_0, marker_1, ...)"
        )
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ConfigError(f"dictionary file {path}: {key} must be an integer of at least {low}")
    return int(value)


def read_dictionary_file(path: str | os.PathLike[str]) -> CustomDictionary:
    """Read an OpenCV dictionary file (module docstring) into a :class:`CustomDictionary`
    whose ``source`` is ``path`` as given.

    Raises
    ------
    ConfigError
        A missing or unreadable file, not YAML, a missing or bad ``nmarkers``, ``markersize``,
        ``maxCorrectionBits`` or ``marker_k`` (wrong length, a character not 0/1), or two codes
        alike up to a rotation; the message names the file and the field (exit 1).
    """
    import yaml

    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"dictionary file {p} does not exist; check the path")
    try:
        lines = p.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"cannot read dictionary file {p}: {err}") from None
    if lines and _DIRECTIVE.match(lines[0].strip()):  # FileStorage's "%YAML:1.0" line
        lines = lines[1:]
    try:
        doc = yaml.safe_load("\n".join(lines))
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        at = f" at line {mark.line + 2}" if mark is not None else ""
        raise ConfigError(f"dictionary file {p} is not valid YAML{at}") from None
    if not isinstance(doc, Mapping):
        raise ConfigError(
            f"dictionary file {p} is not a mapping with nmarkers, markersize, marker_0, ..."
        )
    n = _count(p, doc, "nmarkers", 1)
    b = _count(p, doc, "markersize", 2)
    corr = doc.get("maxCorrectionBits", 0)
    if isinstance(corr, bool) or not isinstance(corr, int) or corr < 0:
        raise ConfigError(f"dictionary file {p}: maxCorrectionBits must be an integer of 0 or more")
    codes = []
    for k in range(n):
        code = doc.get(f"marker_{k}")
        if code is None:
            raise ConfigError(f"dictionary file {p}: marker_{k} is missing (nmarkers is {n})")
        text = str(code).strip()
        if len(text) != b * b or set(text) - {"0", "1"}:
            raise ConfigError(
                f"dictionary file {p}: marker_{k} must be {b * b} characters 0 or 1 "
                f"(markersize {b} squared), got {len(text)}"
                + (" with others than 0/1" if set(text) - {"0", "1"} else "")
            )
        codes.append(np.frombuffer(text.encode(), dtype=np.uint8).reshape(b, b) - ord("0"))
    try:
        return CustomDictionary(source=str(path), bits=np.stack(codes), max_correction_bits=corr)
    except ValueError as err:
        raise ConfigError(f"dictionary file {p}: {err}") from None


def write_dictionary_file(path: str | os.PathLike[str], dictionary: CustomDictionary) -> None:
    """Write ``dictionary`` as OpenCV's ``writeDictionary`` does (module docstring),
    atomically."""
    lines = [
        "%YAML:1.0",
        "---",
        f"nmarkers: {dictionary.count}",
        f"markersize: {dictionary.marker_bits}",
        f"maxCorrectionBits: {dictionary.max_correction_bits}",
    ]
    for k, code in enumerate(dictionary.bits):
        lines.append(f'marker_{k}: "{"".join(str(int(v)) for v in code.ravel())}"')
    with atomic_output(path, binary=False) as fh:
        fh.write("\n".join(lines) + "\n")
