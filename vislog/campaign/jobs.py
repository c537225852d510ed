"""The work unit of a campaign: a chunk of runs of one condition, flown by :func:`run_chunk`.

Every run is built exactly as ``vislog simulate`` builds its flight (the scenario through
:func:`vislog.sim.overrides.scenario_with_overrides`, the observer through
:func:`vislog.sim.observers.build_observer` on the default pad, the closed loop, then
:func:`vislog.sim.flight_stats.flight_summary`), so a row equals what ``vislog simulate --seed K``
with the same settings writes to ``summary.json``. The chunk is the one place to switch to a
lockstep ensemble of seeds later.
"""

from __future__ import annotations

import math
from typing import Any

from vislog.campaign.grid import RunSpec

#: Result columns of ``runs.csv`` after ``seed``, ``noise_px`` and the ``--set`` keys. The
#: touchdown fields are ``summary.json``'s ``touchdown`` (``position_m`` split into x, y, z,
#: pad frame, NED, m), then its ``outcome`` and the observer's own estimate RMS errors.
RESULT_COLUMNS = (
    "success",
    "time_s",
    "horizontal_error_m",
    "vertical_speed_mps",
    "tilt_deg",
    "position_x_m",
    "position_y_m",
    "position_z_m",
    "reason",
    "outcome",
    "n_frames",
    "position_rms_m",
    "velocity_rms_mps",
    "attitude_rms_deg",
)


def row_from_summary(summary: dict[str, Any]) -> dict[str, Any]:
    """The result columns of one run from its ``summary.json`` dict (NaN / ``""`` without a
    touchdown)."""
    td = summary["touchdown"]
    err = summary["estimate_error"]
    nan = math.nan
    pos = td["position_m"] if td is not None else [nan, nan, nan]
    row: dict[str, Any] = {
        "seed": int(summary["simulation"]["seed"]),
        "noise_px": float(summary["simulation"]["noise_px"]),
        "success": bool(summary["success"]),
    }
    for key in ("time_s", "horizontal_error_m", "vertical_speed_mps", "tilt_deg"):
        row[key] = float(td[key]) if td is not None else nan
    row["position_x_m"], row["position_y_m"], row["position_z_m"] = (float(v) for v in pos)
    row["reason"] = str(td["reason"]) if td is not None else ""
    row["outcome"] = str(summary["outcome"])
    row["n_frames"] = int(summary["n_frames"])
    for key in ("position_rms_m", "velocity_rms_mps", "attitude_rms_deg"):
        row[key] = float(err[key])
    return row


def run_one(spec: RunSpec) -> dict[str, Any]:
    """Fly one run and return its ``summary.json`` dict (as ``vislog simulate`` computes it)."""
    from vislog.sim.closed_loop import run_closed_loop
    from vislog.sim.flight_stats import flight_summary
    from vislog.sim.observers import build_observer
    from vislog.sim.overrides import scenario_with_overrides
    from vislog.sim.pad import default_pad

    scenario, flow = scenario_with_overrides(
        spec.scenario or None, source="campaign scenario", seed=spec.seed, noise_px=spec.noise_px
    )
    setup = build_observer(
        spec.observer,
        scenario,
        seed=scenario.seed,
        flow_noise_pxps=flow,
        feature_dropout_prob=spec.feature_dropout,
        pad=default_pad(),
        reference=None,
    )
    result = run_closed_loop(scenario, setup.observer)
    return flight_summary(result, setup, kind=spec.observer, seed=scenario.seed)


def run_chunk(specs: list[RunSpec]) -> list[tuple[str, dict[str, Any]]]:
    """Fly a chunk of runs (one condition); ``(run_hash, row)`` per run, in order.

    Rows hold ``seed``, ``noise_px``, the condition's ``--set`` values and
    :data:`RESULT_COLUMNS`.
    """
    out = []
    for spec in specs:
        summary = run_one(spec)
        row = row_from_summary(summary)
        res = {k: row[k] for k in ("seed", "noise_px")}
        res.update(spec.params)
        res.update({k: row[k] for k in RESULT_COLUMNS})
        out.append((spec.run_hash, res))
    return out
