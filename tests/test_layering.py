"""The pure-numpy core imports none of the edge libraries, and the CLI starts fast."""

from __future__ import annotations

import subprocess
import sys

CORE = [
    "vislog.geometry.so3",
    "vislog.geometry.camera",
    "vislog.geometry.frames",
    "vislog.data",
    "vislog.estimation.discrete",
    "vislog.estimation.differential",
    "vislog.estimation.planar",
    "vislog.estimation.robust",
    "vislog.estimation.flow",
    "vislog.testing",
]
FORBIDDEN = ["cv2", "mcap", "pandas", "matplotlib", "typer", "pyarrow", "yaml", "rich"]


def test_core_imports_no_edge_library() -> None:
    import importlib.util

    mods = list(CORE)
    for extra in (
        "vislog.estimation.eight_point",
        "vislog.sim.dynamics",
        "vislog.sim.controller",
        "vislog.sim.closed_loop",
        "vislog.evaluation.metrics",
        "vislog.evaluation.montecarlo",
    ):
        if importlib.util.find_spec(extra) is not None:
            mods.append(extra)
    code = (
        "import sys\n"
        + "".join(f"import {m}\n" for m in mods)
        + f"bad = [m for m in {FORBIDDEN!r} if m in sys.modules]\n"
        + "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"core imported: {out.stdout.strip()}"


def test_cli_help_imports_no_heavy_module() -> None:
    code = (
        "import sys\n"
        "from vislog.cli import main\n"
        "bad = [m for m in ('numpy', 'cv2', 'mcap', 'pandas', 'matplotlib', 'pyarrow') if m in sys.modules]\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"`vislog --help` imports: {out.stdout.strip()}"
