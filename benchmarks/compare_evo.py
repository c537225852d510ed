"""``vislog report --align`` / ``--rpe`` against evo (``evo_ape -a``/``-as``/``--align_origin``,
``evo_rpe``) on the TUM exports of an estimate MCAP (``docs/report.md`` records the result).

Run by hand, never in the tests (evo is not a vislog dependency)::

    pip install evo                     # into this venv, or another one: --evo-python
    python benchmarks/compare_evo.py [--log sample_data/landing.mcap] [--evo-python PYTHON]

Steps: ``vislog estimate LOG -o est.mcap``; ``vislog export est.mcap -o files/`` (TUM exports
``estimate.tum`` and ``truth.tum``); ``vislog report files/estimate.tum --truth files/truth.tum
--align A --rpe ... -f json``; evo's own functions (the ones behind ``evo_ape``/``evo_rpe``:
``sync.associate_trajectories`` with ``max_diff 0.01``, ``PoseTrajectory3D.align`` /
``align_origin``, ``metrics.APE`` / ``metrics.RPE``) on the same two files, in
``--evo-python``. Prints each statistic from both and the largest difference.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
STATS = ("rmse", "mean", "median", "std", "min", "max")

EVO_SCRIPT = r"""
import json, sys
from evo.core import metrics, sync
from evo.core.units import Unit
from evo.tools import file_interface

truth, est, cases = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
out = {}
for name, c in cases.items():
    ref = file_interface.read_tum_trajectory_file(truth)
    traj = file_interface.read_tum_trajectory_file(est)
    ref, traj = sync.associate_trajectories(ref, traj, max_diff=0.01)
    if c["kind"] == "ape":
        if c["align"] == "origin":
            traj.align_origin(ref)
        elif c["align"] in ("se3", "sim3"):
            traj.align(ref, correct_scale=c["align"] == "sim3")
        rel = {"trans": metrics.PoseRelation.translation_part,
               "rot": metrics.PoseRelation.rotation_angle_deg}[c["part"]]
        m = metrics.APE(rel)
    else:
        rel = {"trans": metrics.PoseRelation.translation_part,
               "rot": metrics.PoseRelation.rotation_angle_deg}[c["part"]]
        m = metrics.RPE(rel, delta=c["delta"], delta_unit=Unit.frames, all_pairs=c["all_pairs"])
    m.process_data((ref, traj))
    out[name] = m.get_all_statistics()
print(json.dumps(out))
"""


def _vislog(*args: str) -> str:
    res = subprocess.run(
        [sys.executable, "-m", "vislog", *args], check=True, capture_output=True, text=True
    )
    return res.stdout


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--log", default=str(REPO / "sample_data" / "landing.mcap"))
    ap.add_argument("--evo-python", default=sys.executable, help="a Python with evo installed")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="vislog-evo-") as tmp:
        d = Path(tmp)
        _vislog("estimate", args.log, "-o", str(d / "est.mcap"))
        _vislog("export", str(d / "est.mcap"), "-o", str(d / "files"))
        est, tru = str(d / "files" / "estimate.tum"), str(d / "files" / "truth.tum")
        cases: dict[str, dict[str, object]] = {}
        ours: dict[str, dict[str, float]] = {}
        for align in ("none", "origin", "se3", "sim3"):
            s = json.loads(_vislog("report", est, "--truth", tru, "--align", align, "-f", "json"))
            sfx = "" if align == "none" else f"_{align}"
            for part, key in (("trans", f"pos{sfx}_err_m"), ("rot", f"att{sfx}_err_deg")):
                name = f"ape {part} --align {align}"
                cases[name] = {"kind": "ape", "align": align, "part": part}
                ours[name] = s[key]
        for delta, all_pairs in ((1, False), (10, False), (10, True)):
            flags = ["--rpe-delta", str(delta)] + (["--rpe-all-pairs"] if all_pairs else [])
            s = json.loads(_vislog("report", est, "--truth", tru, *flags, "-f", "json"))
            for part, key in (("trans", "rpe_trans_err_m"), ("rot", "rpe_rot_err_deg")):
                name = f"rpe {part} delta {delta} frames{' all pairs' if all_pairs else ''}"
                cases[name] = {"kind": "rpe", "part": part, "delta": delta, "all_pairs": all_pairs}
                ours[name] = s[key]
        res = subprocess.run(
            [args.evo_python, "-c", EVO_SCRIPT, tru, est, json.dumps(cases)],
            capture_output=True,
            text=True,
        )
        if res.returncode != 0:
            print(res.stderr.strip().splitlines()[-1] if res.stderr.strip() else "evo failed")
            print("install evo (pip install evo) or pass --evo-python", file=sys.stderr)
            return 1
        theirs = json.loads(res.stdout)
    worst = 0.0
    print(f"{'case':<36}{'vislog rmse':>14}{'evo rmse':>14}{'max |diff| (6 stats)':>22}")
    for name in cases:
        diff = max(abs(float(ours[name][st]) - float(theirs[name][st])) for st in STATS)
        worst = max(worst, diff)
        print(f"{name:<36}{ours[name]['rmse']:>14.9g}{theirs[name]['rmse']:>14.9g}{diff:>22.3g}")
    print(f"largest difference over every case and statistic: {worst:.3g}")
    return 0 if worst < 1e-9 else 1


if __name__ == "__main__":
    raise SystemExit(main())
