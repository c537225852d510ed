"""Touchdown table of points against images in the loop, from a campaign's ``runs.csv``.

``docs/simulation-vision.md`` section 7 shows its output for::

    vislog campaign -o vision_cmp/ --seeds 0-9 --set 'vision=points|images'
    python benchmarks/vision_table.py vision_cmp/runs.csv

One markdown row per ``vision``: landings, and the median (max) over the touchdowns of the
horizontal error, the vertical speed and the tilt at contact, then the median over the runs of
the observer's RMS estimate errors along the flight.
"""

from __future__ import annotations

import csv
import statistics
import sys
from collections import defaultdict


def _f(rows: list[dict[str, str]], key: str) -> list[float]:
    return [float(r[key]) for r in rows if r[key] != ""]


def main(path: str) -> None:
    with open(path, newline="") as fh:
        runs = list(csv.DictReader(fh))
    by: dict[str, list[dict[str, str]]] = defaultdict(list)
    for r in runs:
        by[r["vision"]].append(r)
    print(
        "| vision | landed | horizontal error at contact, median (max), m | vertical speed, "
        "median (max), m/s | tilt, median (max), ° | position RMS, m | velocity RMS, m/s | "
        "attitude RMS, ° |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for vision, rows in by.items():
        ok = sum(r["success"] == "true" for r in rows)
        cells = [vision, f"{ok}/{len(rows)}"]
        for key, fmt in (("horizontal_error_m", ".3f"), ("vertical_speed_mps", ".2f"),
                         ("tilt_deg", ".1f")):  # fmt: skip
            v = _f(rows, key)
            cells.append(f"{statistics.median(v):{fmt}} ({max(v):{fmt}})" if v else "–")
        for key, fmt in (("position_rms_m", ".3f"), ("velocity_rms_mps", ".3f"),
                         ("attitude_rms_deg", ".2f")):  # fmt: skip
            cells.append(f"{statistics.median(_f(rows, key)):{fmt}}")
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "vision_cmp/runs.csv")
