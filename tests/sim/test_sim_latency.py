"""Camera latency in the paper's loop (``docs/simulation.md`` §9, "Why 20 ms breaks the
pure-vision loop"): without actuator lag the paper's controller takes 50 ms."""

from __future__ import annotations

import numpy as np

from vislog.sim.closed_loop import run_closed_loop
from vislog.sim.observers import build_observer
from vislog.sim.scenario import Scenario


def test_the_papers_plant_and_controller_land_with_50_ms_of_latency() -> None:
    """Pure vision (2 px, points, 30 Hz), no servo or flapping lag, every estimate 50 ms late
    at the controller: the Fig. 4 landing succeeds, so the lagged loop's failures at 20 ms are
    the actuators' phase, not the delay mechanism."""
    sc = Scenario(seed=0, camera_latency_s=0.05)
    obs = build_observer("vision", sc, seed=0, flow_noise_pxps=2.0).observer
    res = run_closed_loop(sc, obs)
    ok = np.isfinite(res.est_age_s)
    assert res.est_age_s[ok].min() >= 0.05 - 1e-9
    assert res.success, res.touchdown
