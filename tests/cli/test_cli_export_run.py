"""``run_export``: the function behind ``vislog export``, called without the CLI."""

from __future__ import annotations

from pathlib import Path

import pytest

from vislog.cli.export import run_export
from vislog.errors import EXIT_OK, EXIT_TRUNCATED, UsageError

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data" / "landing.mcap"


def test_run_export_writes_the_files_and_returns_the_exit_code(tmp_path: Path) -> None:
    assert run_export(str(SAMPLE), output=str(tmp_path / "out")) == EXIT_OK
    names = {p.name for p in (tmp_path / "out").iterdir()}
    assert {"tracks.csv", "truth.csv", "camera.yaml", "reference.yaml"} <= names
    cut = tmp_path / "cut.mcap"
    data = SAMPLE.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    assert run_export(str(cut), output=str(tmp_path / "cut_out")) == EXIT_TRUNCATED
    assert (tmp_path / "cut_out" / "tracks.csv").is_file()


def test_run_export_refuses_options_of_another_input_kind(tmp_path: Path) -> None:
    with pytest.raises(UsageError, match="--image-topic apply to a recording"):
        run_export(str(SAMPLE), output=str(tmp_path / "o"), image_topic="/cam/image_raw")
