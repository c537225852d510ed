"""The vision observers' in-loop estimates, one frame at a time, against the batched pipeline.

The closed loop estimates every camera frame alone, as it arrives; the oracle is
``estimate_tracks`` on the whole flight's tracks, which the observer also logs.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from vislog.estimation.pipeline import estimate_tracks
from vislog.sim import Scenario, run_closed_loop
from vislog.sim.observers import build_observer


@pytest.mark.parametrize("kind", ["vision", "kalman"])
def test_in_loop_estimates_equal_the_batched_pipeline(kind: str) -> None:
    sc = replace(Scenario(), duration_s=3.0, seed=4)
    setup = build_observer(kind, sc, seed=sc.seed)
    obs = setup.observer
    run_closed_loop(sc, obs)
    in_loop = obs.estimate_columns()  # type: ignore[attr-defined]
    assert len(in_loop["frame"]) > 30
    batched = estimate_tracks(
        obs.tracks(),
        obs.camera,
        obs.reference,
        workers=1,
        **obs.estimator_options,  # type: ignore[attr-defined]
    ).columns()
    assert list(in_loop) == list(batched)
    np.testing.assert_array_equal(in_loop["frame"], batched["frame"])
    # The chosen candidate's index means something only where a frame has a usable estimate
    # whose two candidates score differently (equal scores: they coincide, paper §3.3).
    for what in ("pose", "velocity"):
        gap = np.abs(batched[f"{what}_score"] - batched[f"{what}_runner_up_score"])
        moot = ~(gap > 1e-9) | (batched[f"{what}_status"] != "ok")
        in_loop[f"{what}_solution"] = np.where(moot, -1, in_loop[f"{what}_solution"])
        batched[f"{what}_solution"] = np.where(moot, -1, batched[f"{what}_solution"])
    for k, col in in_loop.items():
        if col.dtype.kind == "f":
            np.testing.assert_allclose(col, batched[k], rtol=1e-9, atol=1e-9, err_msg=k)
        else:
            np.testing.assert_array_equal(col, batched[k], err_msg=k)
    assert (in_loop["pose_status"] == "ok").mean() > 0.9
