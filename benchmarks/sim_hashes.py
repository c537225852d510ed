"""Fingerprints of the closed loop's outputs, to show that a speed change moves no bit
(``python benchmarks/sim_hashes.py [--vislog DIR] [-o hashes.txt] [--compare hashes.txt]``).

The closed loop is chaotic: a change in the last bit of any estimate, control or physics step
shows in the trajectory long before touchdown. So a change meant to leave every flight as it was
is checked by flying a set of configurations with ``vislog simulate`` and one short ``vislog
campaign`` (which flies the ensembles' compiled path), and comparing the SHA-256 of their
outputs (the MCAP log and every CSV table; the campaign's ``runs.csv``) before and after. The
configurations cover each observer and each part of the model that a speed change may touch:

- ``fig4``: the Fig. 4 landing at 2 px (seed 1), the points camera and the vision observer;
- ``dropout``: 4 px noise and 10 % feature dropout (seed 3);
- ``imu``, ``kalman``: the IMU-aided and Kalman observers (seed 2);
- ``kalman_model``: the Kalman filters on the commanded moments and thrust, with servo lag and
  50 ms camera latency;
- ``windy``: 6 m/s mean wind, moderate Dryden turbulence, a gust, latency, exposure, servo
  lag and ground effect;
- ``deck``: the ship deck at sea state 4 (14 s);
- ``images``: images in the loop (2.5 s);
- ``campaign``: ``scenarios/short_hop.toml``, seeds 0-3 at 1 and 4 px.

``--vislog DIR`` runs another checkout's ``vislog`` package (e.g. ``git archive BASE vislog |
tar -x -C DIR``) through ``PYTHONPATH``. It takes about 45 s on the project's machine.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import io
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"

KALMAN_MODEL = """kalman_attitude = "model"
kalman_position = "model"
servo_tau_s = 0.05
camera_latency_s = 0.05
"""
WINDY = """wind_speed_mps = 6.0
wind_from_deg = 30.0
turbulence = "moderate"
gust_mps = 2.0
camera_latency_s = 0.05
exposure_s = 0.01
servo_tau_s = 0.05
ground_effect = true
"""


def _configurations(work: Path) -> dict[str, list[str]]:
    (work / "kalman_model.toml").write_text(KALMAN_MODEL)
    (work / "windy.toml").write_text(WINDY)
    return {
        "fig4": ["--seed", "1", "--noise-px", "2"],
        "dropout": ["--seed", "3", "--noise-px", "4", "--feature-dropout", "0.1"],
        "imu": ["--seed", "2", "--observer", "imu"],
        "kalman": ["--seed", "2", "--observer", "kalman"],
        "kalman_model": [str(work / "kalman_model.toml"), "--seed", "1", "--observer", "kalman"],
        "windy": [str(work / "windy.toml"), "--seed", "4"],
        "deck": [str(SCENARIOS / "ship_deck.toml"), "--seed", "1", "--duration", "14"],
        "images": ["--seed", "1", "--vision", "images", "--duration", "2.5"],
    }


def _vislog(args: list[str], env: dict[str, str], cwd: Path) -> None:
    res = subprocess.run(
        [sys.executable, "-m", "vislog", *args], cwd=cwd, env=env, capture_output=True, text=True
    )
    if res.returncode != 0:
        raise SystemExit(f"vislog {' '.join(args)}: exit {res.returncode}\n{res.stderr[-2000:]}")


def _digest(paths: list[Path]) -> str:
    h = hashlib.sha256()
    for p in paths:
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def _runs_digest(runs_csv: Path) -> str:
    """The campaign's ``runs.csv`` without columns of time taken (none today; kept general)."""
    with runs_csv.open(newline="") as fh:
        rows = list(csv.reader(fh))
    keep = [i for i, c in enumerate(rows[0]) if not c.endswith(("_wall_s", "_cpu_s"))]
    buf = io.StringIO()
    csv.writer(buf).writerows([[r[i] for i in keep] for r in rows])
    return hashlib.sha256(buf.getvalue().encode()).hexdigest()[:16]


def hashes(vislog_dir: Path | None) -> dict[str, str]:
    """``{configuration: SHA-256 prefix}`` of every configuration's outputs."""
    env = dict(os.environ)
    if vislog_dir is not None:
        env["PYTHONPATH"] = f"{vislog_dir}{os.pathsep}{env.get('PYTHONPATH', '')}"
    out: dict[str, str] = {}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for name, args in _configurations(work).items():
            _vislog(["simulate", *args, "-o", f"{name}.mcap", "--csv-dir", name], env, work)
            out[name] = _digest([work / f"{name}.mcap", *sorted((work / name).glob("*.csv"))])
            print(f"{name} {out[name]}", flush=True)
        _vislog(["campaign", "-o", "camp", "--scenario", str(SCENARIOS / "short_hop.toml"),
                 "--seeds", "0-3", "--noise-px", "1,4", "--no-progress"], env, work)  # fmt: skip
        out["campaign"] = _runs_digest(work / "camp" / "runs.csv")
        print(f"campaign {out['campaign']}", flush=True)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vislog", type=Path, help="a checkout's folder holding vislog/")
    parser.add_argument("-o", "--output", type=Path, help="write the hashes to this file")
    parser.add_argument("--compare", type=Path, help="exit 1 unless the hashes equal this file's")
    args = parser.parse_args()
    got = hashes(args.vislog)
    text = "".join(f"{k} {v}\n" for k, v in got.items())
    if args.output:
        args.output.write_text(text)
    if args.compare:
        want = dict(line.split() for line in args.compare.read_text().splitlines() if line)
        diff = [k for k in got if want.get(k) != got[k]]
        print("identical" if not diff else f"differ: {', '.join(diff)}")
        raise SystemExit(1 if diff else 0)


if __name__ == "__main__":
    main()
