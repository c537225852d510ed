"""An install where numba can write no cache still runs its compiled kernels, and says so once.

numba looks for a cache folder beside the source (``__pycache__``), in ``NUMBA_CACHE_DIR`` and in
the user's cache (``$XDG_CACHE_HOME`` or ``~/.cache``). Tests run as root here, where permission
bits stop no write, so each of these is made a path that cannot be created: a regular file sits
where the folder (or one above it) would be.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# The compiled RK4 step against the Python step (the equality the ensembles rely on).
_RUN = r"""
import numpy as np
from vislog.sim._rk4_compiled import rk4_rigid
from vislog.sim.dynamics import _pack, _rigid_consts, _saturate4, _wrench, rk4_stepper
from vislog.sim.params import HelicopterParams

k = _pack(HelicopterParams())
py, c = rk4_stepper(k), np.array(_rigid_consts(k))
rng = np.random.default_rng(5)
same = True
for _ in range(20):
    R = np.linalg.qr(rng.standard_normal((3, 3)))[0]
    R *= np.sign(np.linalg.det(R))
    x = [float(v) for v in [*rng.standard_normal(6), *R.ravel(), *rng.standard_normal(3)]]
    cmd = (float(rng.uniform(0, 120)), *(float(v) for v in rng.uniform(-0.2, 0.2, 3)))
    w = np.array(_wrench(*_saturate4(*cmd, k), k))
    same &= rk4_rigid(np.array(x), w, 0.01, c).tolist() == py(x, cmd, 0.01)
print("same" if same else "differ")
"""


def _copy_tree(tmp: Path) -> Path:
    shutil.copytree(ROOT / "vislog", tmp / "vislog", ignore=shutil.ignore_patterns("__pycache__"))
    return tmp


def _run(root: Path, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    base = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "PYTHONPATH": str(root)}
    base["PYTHONDONTWRITEBYTECODE"] = "1"
    return subprocess.run(
        [sys.executable, "-c", _RUN], capture_output=True, text=True, cwd=root, env=base | env
    )


def test_no_writable_cache_compiles_in_memory_and_warns_once(tmp_path: Path) -> None:
    root = _copy_tree(tmp_path / "tree")
    for folder in [root / "vislog", *(p for p in (root / "vislog").rglob("*") if p.is_dir())]:
        (folder / "__pycache__").write_text("")  # no __pycache__ folder can be made here
    blocker = tmp_path / "blocker"
    blocker.write_text("")
    env = {
        "NUMBA_CACHE_DIR": str(blocker / "numba"),
        "HOME": str(blocker),
        "XDG_CACHE_HOME": str(blocker / "cache"),
    }
    res = _run(root, env)
    assert res.returncode == 0, res.stderr[-3000:]
    assert res.stdout.strip() == "same"
    warnings = [ln for ln in res.stderr.splitlines() if "numba cannot write its cache" in ln]
    assert len(warnings) == 1, res.stderr
    assert warnings[0].startswith("vislog: warning: ") and "NUMBA_CACHE_DIR" in warnings[0]
    assert "Traceback" not in res.stderr
    assert not [p for p in tmp_path.rglob("*") if p.suffix in (".nbi", ".nbc")]


def test_a_writable_cache_dir_is_used_silently(tmp_path: Path) -> None:
    root = _copy_tree(tmp_path / "tree")
    for folder in [root / "vislog", *(p for p in (root / "vislog").rglob("*") if p.is_dir())]:
        (folder / "__pycache__").write_text("")  # only NUMBA_CACHE_DIR can take the cache
    cache = tmp_path / "numba-cache"
    res = _run(root, {"NUMBA_CACHE_DIR": str(cache), "HOME": str(tmp_path)})
    assert res.returncode == 0, res.stderr[-3000:]
    assert res.stdout.strip() == "same"
    assert "numba cannot write its cache" not in res.stderr
    assert list(cache.rglob("*.nbi")), "numba kept no index in NUMBA_CACHE_DIR"
