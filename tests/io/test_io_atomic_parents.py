"""The CLI's rule for missing output directories (``vislog.io.atomic.create_parents``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from vislog.errors import InputError
from vislog.io.atomic import (
    atomic_directory,
    atomic_output,
    create_parents,
    creates_parents,
    write_text_atomic,
)


def test_off_by_default_a_missing_directory_is_an_error(tmp_path: Path) -> None:
    assert not creates_parents()
    with pytest.raises(InputError, match="does not exist"):
        write_text_atomic(tmp_path / "a" / "b" / "x.txt", "x")
    assert list(tmp_path.iterdir()) == []


def test_on_the_parents_are_created(tmp_path: Path) -> None:
    with create_parents():
        assert creates_parents()
        write_text_atomic(tmp_path / "a" / "b" / "x.txt", "x\n")
        with atomic_directory(tmp_path / "c" / "bag") as staged:
            staged.mkdir()
            (staged / "m.yaml").write_text("m\n")
    assert not creates_parents()
    assert (tmp_path / "a" / "b" / "x.txt").read_text() == "x\n"
    assert (tmp_path / "c" / "bag" / "m.yaml").read_text() == "m\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "c"]  # no temporary left


def test_directories_created_for_a_failed_output_are_removed(tmp_path: Path) -> None:
    (tmp_path / "keep").mkdir()
    with create_parents():
        with pytest.raises(RuntimeError), atomic_output(tmp_path / "keep" / "new" / "deep" / "x"):
            raise RuntimeError("the writer failed")
        with pytest.raises(RuntimeError), atomic_directory(tmp_path / "d" / "e" / "bag"):
            raise RuntimeError("the writer failed")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep"]
    assert list((tmp_path / "keep").iterdir()) == []  # it existed before: kept, emptied


def test_a_parent_that_is_a_file_is_one_error(tmp_path: Path) -> None:
    (tmp_path / "f").write_text("a file\n")
    with create_parents(), pytest.raises(InputError, match="cannot create the directory"):
        write_text_atomic(tmp_path / "f" / "sub" / "x.txt", "x")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f"]
