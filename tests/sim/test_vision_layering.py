"""The vision simulation modules are pure numpy core: no edge library is imported."""

from __future__ import annotations

import subprocess
import sys

MODULES = ["vislog.sim.pad", "vislog.sim.camera_sim", "vislog.sim.vision", "vislog.sim.kalman"]
FORBIDDEN = ["cv2", "mcap", "pandas", "matplotlib", "typer", "pyarrow", "yaml", "rich"]


def test_vision_sim_imports_no_edge_library() -> None:
    code = (
        "import sys\n"
        + "".join(f"import {m}\n" for m in MODULES)
        + f"print(','.join(m for m in {FORBIDDEN!r} if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_simulate_command_module_imports_only_typer_at_load() -> None:
    code = (
        "import sys\nimport vislog.cli.simulate\n"
        "print(','.join(m for m in ('numpy', 'cv2', 'mcap', 'vislog.sim.closed_loop') "
        "if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
