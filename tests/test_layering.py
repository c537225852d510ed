"""The layering of vislog is enforced by import-linter; the CLI starts without numpy.

The contracts live in ``pyproject.toml`` (``[tool.importlinter]``): the layers geometry -> data
-> estimation -> sim | evaluation -> io -> video | viz -> cli, and a core (geometry, data,
errors, estimation, sim, evaluation, testing) that imports no file, plot or CLI library, lazily
or not. ``.ci/run`` runs ``lint-imports``; these tests run it too, and show that it fails on a
deliberate back-import, so a green run means something. What import-linter cannot see (which
modules are imported at start-up rather than inside a function) is checked at run time.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAYERS = "layers: geometry -> data -> estimation -> sim | evaluation -> io -> video | viz -> cli"
CORE = "the numpy core imports no file, plot or CLI library"


def _lint_imports(root: Path, config: Path) -> subprocess.CompletedProcess[str]:
    """``lint-imports`` on the package under ``root`` (it imports nothing, it parses the files)."""
    code = "import sys; from importlinter.cli import lint_imports_command; lint_imports_command()"
    return subprocess.run(
        [sys.executable, "-c", code, str(config), "--no-cache", "--no-logo"],
        capture_output=True,
        text=True,
        cwd=root,
        env={"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin", "NO_COLOR": "1"},
    )


def _copy_tree(tmp_path: Path) -> Path:
    shutil.copytree(
        ROOT / "vislog", tmp_path / "vislog", ignore=shutil.ignore_patterns("__pycache__")
    )
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    return tmp_path


def test_import_contracts_hold() -> None:
    res = _lint_imports(ROOT, ROOT / "pyproject.toml")
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"{LAYERS} KEPT" in " ".join(res.stdout.split())
    assert f"{CORE} KEPT" in " ".join(res.stdout.split())


def test_a_back_import_breaks_the_layers_contract(tmp_path: Path) -> None:
    root = _copy_tree(tmp_path)
    assert _lint_imports(root, root / "pyproject.toml").returncode == 0  # the copy is clean
    so3 = root / "vislog" / "geometry" / "so3.py"
    so3.write_text(so3.read_text() + "\nimport vislog.cli.main  # noqa: E402, F401\n")
    res = _lint_imports(root, root / "pyproject.toml")
    out = " ".join(res.stdout.split())
    assert res.returncode != 0, out
    assert f"{LAYERS} BROKEN" in out
    assert "vislog.geometry.so3 -> vislog.cli.main" in out


def test_an_edge_library_in_the_core_breaks_the_core_contract(tmp_path: Path) -> None:
    root = _copy_tree(tmp_path)
    flow = root / "vislog" / "estimation" / "flow.py"
    # Lazily, inside a function: a runtime check of sys.modules would not see it.
    flow.write_text(flow.read_text() + "\n\ndef _plot():\n    import matplotlib  # noqa: F401\n")
    res = _lint_imports(root, root / "pyproject.toml")
    out = " ".join(res.stdout.split())
    assert res.returncode != 0, out
    assert f"{CORE} BROKEN" in out
    assert f"{LAYERS} KEPT" in out


def test_cli_help_imports_no_heavy_module() -> None:
    code = (
        "import sys\n"
        "from vislog.cli import main\n"
        "bad = [m for m in ('numpy', 'cv2', 'mcap', 'pandas', 'matplotlib', 'pyarrow') if m in sys.modules]\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"`vislog --help` imports: {out.stdout.strip()}"


def test_cli_help_path_skips_the_stderr_capture_and_logging() -> None:
    """`vislog --help` runs no command: neither the C-library stderr capture (tempfile) nor
    logging is imported on its path (start-up, docs/performance.md section 5)."""
    code = (
        "import sys\n"
        "from vislog.cli.main import app\n"
        "try:\n"
        "    app(['--help'], prog_name='vislog')\n"
        "except SystemExit:\n"
        "    pass\n"
        "names = ('logging', 'tempfile', 'vislog.io.atomic', 'vislog.cli._stderr')\n"
        "print(','.join(m for m in names if m in sys.modules), file=sys.stderr)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "Usage: vislog" in out.stdout
    assert out.stderr.strip() == "", f"`vislog --help` imports: {out.stderr.strip()}"
