"""Compile vislog's numba kernels once, into numba's on-disk cache, before the test suite.

numba compiles a kernel at its first call and caches the machine code beside its source
(``vislog._jit``). In a fresh clone nothing is cached yet, so whichever tests first call the
smoother's recursions (``vislog.fusion._compiled``, ``_compiled_frames``) and the ensembles' RK4
(``vislog.sim._rk4_compiled``) would compile them, about 40-50 s of CPU on this project's
2-core machines, and both pytest-xdist workers may compile the same kernel at once. This script
runs the smallest real workloads that reach every kernel with the argument types the command
and the tests use: a smoothed synthetic flight (with and without per-frame covariances) and a
half-second lockstep ensemble. ``.ci/checks`` runs it in the background while the linters run.
It asserts nothing; the suite tests the kernels.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from vislog.estimation.pipeline import estimate_tracks
from vislog.fusion import smooth_trajectory
from vislog.sim import Scenario
from vislog.sim.ensemble import run_ensemble
from vislog.testing import synthetic_flight


def main() -> None:
    t0 = time.perf_counter()
    f = synthetic_flight(60, noise_px=1.0, flow_noise_pxps=1.0, rng=np.random.default_rng(0))
    est = estimate_tracks(f.tracks, f.camera, f.reference, workers=1)
    t = (est.t_ns - est.t_ns[0]) * 1e-9
    args = (t, est.R_w_b, est.p_w_b, est.v_b, est.omega_b, est.pose_ok, est.velocity_ok)
    smooth_trajectory(*args)
    smooth_trajectory(*args, pose_cov=est.pose_cov, velocity_cov=est.velocity_cov)
    run_ensemble(replace(Scenario(), duration_s=0.5, flow_noise_pxps=2.0), [0])
    print(f"numba kernels compiled and cached in {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
