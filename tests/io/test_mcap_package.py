"""House rules of the ``vislog.io.logs.mcap`` package: one MCAP magic, the old import path works."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import vislog

PACKAGE = Path(vislog.__file__).resolve().parent
# The magic as a source literal, in any of the spellings a copy would take.
MAGIC_LITERAL = re.compile(r"\\x89MCAP|\\211MCAP|137,\s*77,\s*67,\s*65,\s*80|0x89,\s*0x4d", re.I)


def test_one_mcap_magic_in_the_package() -> None:
    hits = [
        f"{path.relative_to(PACKAGE)}:{i}"
        for path in sorted(PACKAGE.rglob("*.py"))
        for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
        if MAGIC_LITERAL.search(line)
    ]
    assert len(hits) == 1, hits
    assert hits[0].startswith("io/logs/mcap/records.py:")


def test_the_magic_is_the_mcap_librarys() -> None:
    from mcap.writer import MCAP0_MAGIC

    from vislog.io.logs.mcap import MCAP_MAGIC, is_mcap

    assert MCAP_MAGIC == MCAP0_MAGIC
    assert is_mcap(MCAP0_MAGIC + b"rest") and not is_mcap(MCAP0_MAGIC[:7])
    assert not is_mcap(b"t_s,frame,feature_id,u_px,v_px\n")


def test_old_import_path_is_the_package() -> None:
    from vislog.io import mcap_log
    from vislog.io.logs import mcap

    for name in mcap.__all__:
        assert getattr(mcap_log, name) is getattr(mcap, name), name


def test_a_log_cut_mid_chunk_yields_what_the_mcap_stream_reader_yields(tmp_path: Path) -> None:
    """Oracle: the mcap library's StreamReader reads every complete record before the cut."""
    import io

    import numpy as np
    from _io_fixtures import make_tracks
    from mcap.exceptions import EndOfFile
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    from vislog.io.logs.mcap import read_log, write_log

    tracks = make_tracks(np.random.default_rng(11), 4000, 25)
    write_log(tmp_path / "ok.mcap", tracks=tracks)
    data = (tmp_path / "ok.mcap").read_bytes()
    for frac in (0.35, 0.7, 0.97):
        cut = data[: int(len(data) * frac)]
        oracle: list[int] = []

        def read_until_the_cut(buf: bytes = cut, out: list[int] = oracle) -> None:
            for rec in StreamReader(io.BytesIO(buf)).records:
                if isinstance(rec, Message):
                    out.append(rec.log_time)

        with pytest.raises(EndOfFile):
            read_until_the_cut()
        log = read_log(cut)
        assert log.truncated and log.tracks is not None
        assert 0 < len(oracle) < 4000
        np.testing.assert_array_equal(np.unique(log.tracks.t_ns), oracle)
