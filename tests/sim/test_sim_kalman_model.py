"""The ``kalman`` observer's ``kalman_attitude = "model"`` in the closed loop: its attitude and
rates filtered on the commanded moments (:mod:`vislog.sim.observers.kalman_model`), against
the plant's recorded truth and the per-frame (``"vision"``) loop; the scenario key."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from _cli import run_command

from vislog.cli.simulate import register
from vislog.geometry.so3 import log_so3
from vislog.sim.attitude_design import attitude_timing
from vislog.sim.closed_loop import SimResult, run_closed_loop
from vislog.sim.observers import KalmanObserver, ModelKalmanObserver, build_observer
from vislog.sim.scenario import Scenario

LAGS = {"servo_tau_s": 0.033, "flapping_tau_s": 0.05}
SHORT = Scenario(
    start_offset_m=(1.0, 0.5, -1.0), psi0_rad=0.2, approach_s=4.0, hover_until_s=5.0,
    duration_s=6.0,
)  # fmt: skip


def _used_errors(res: SimResult) -> tuple[float, float]:
    """RMS over the flight of the used estimate's attitude (rad) and rate (rad/s) errors
    against the recorded truth."""
    ok = np.isfinite(res.est_omega_b).all(axis=1)
    e = log_so3(np.einsum("nji,njk->nik", res.est_R_w_b[ok], res.R_w_b[ok]))
    w = res.est_omega_b[ok] - res.omega_b[ok]
    return float(np.sqrt((e**2).sum(1).mean())), float(np.sqrt((w**2).sum(1).mean()))


@pytest.fixture(scope="module")
def fig4() -> dict[str, tuple[object, SimResult]]:
    """The Fig. 4 landing at 2 px, calm air, seed 0, with both attitude sources."""
    out = {}
    for mode in ("vision", "model"):
        sc = replace(Scenario(seed=0), kalman_attitude=mode)
        setup = build_observer("kalman", sc, seed=0, flow_noise_pxps=2.0)
        out[mode] = (setup.observer, run_closed_loop(sc, setup.observer))
    return out


def test_the_default_is_todays_unfiltered_vision_attitude(
    fig4: dict[str, tuple[object, SimResult]],
) -> None:
    """``kalman_attitude`` defaults to ``vision``: the plain observer, whose outputs carry
    each frame's vision attitude unchanged."""
    assert Scenario().kalman_attitude == "vision"
    obs, _ = fig4["vision"]
    assert type(obs) is KalmanObserver and not hasattr(obs, "command")
    res = [r for r in obs.results if r is not None and bool(r.pose_ok[0])]  # type: ignore[attr-defined]
    outs = {o.t_ns: o for o in obs.outputs}  # type: ignore[attr-defined]
    hits = [(r, outs[int(r.t_ns[0])]) for r in res if int(r.t_ns[0]) in outs]
    assert len(hits) > 500
    assert all(np.array_equal(o.R_w_b, r.R_w_b[0]) for r, o in hits)


def test_model_lands_fig4_and_flies_an_attitude_closer_to_the_truth(
    fig4: dict[str, tuple[object, SimResult]],
) -> None:
    """Both land; the attitude and rates the controller used are at most half as far from the
    plant's truth with the filter on the commanded moments as with each frame's."""
    obs, model = fig4["model"]
    _, vision = fig4["vision"]
    assert isinstance(obs, ModelKalmanObserver)
    assert vision.success and model.success, (vision.touchdown, model.touchdown)
    (vR, vw), (mR, mw) = _used_errors(vision), _used_errors(model)
    assert mR < 0.5 * vR and mw < 0.5 * vw, (vR, mR, vw, mw)


def test_latency_is_bridged_with_the_stored_commands() -> None:
    """With 0.1 s of camera latency and the servo and flapping lags, the estimate the
    controller uses (the exposure's filter state carried to the tick with the commands since)
    is at most half as far from the truth as the per-frame attitude carried at constant rate;
    with ``kalman_position = "model"`` its velocity, carried with the commanded thrust, at most
    half as far as the constant-velocity one."""
    errs, verr = {}, {}
    for att, pos in (("vision", "constant_velocity"), ("model", "constant_velocity"),
                     ("model", "model")):  # fmt: skip
        sc = replace(SHORT, **LAGS, camera_latency_s=0.1, kalman_attitude=att, kalman_position=pos)  # type: ignore[arg-type]
        setup = build_observer("kalman", sc, seed=1, flow_noise_pxps=2.0)
        res = run_closed_loop(sc, setup.observer)
        assert np.nanmin(res.est_age_s) >= 0.1 - 1e-9
        errs[att, pos] = _used_errors(res)
        ok = np.isfinite(res.est_v_w).all(axis=1)
        verr[att, pos] = float(np.sqrt(((res.est_v_w[ok] - res.v_w[ok]) ** 2).sum(1).mean()))
    m, v = errs["model", "constant_velocity"], errs["vision", "constant_velocity"]
    assert m[0] < 0.5 * v[0] and m[1] < 0.5 * v[1], errs
    assert verr["model", "model"] < 0.5 * verr["model", "constant_velocity"], verr


def test_the_attitude_design_sees_no_camera_delay_in_the_filtered_attitude() -> None:
    """``lag_aware`` designs for the delay the attitude has: the camera's for each frame's,
    none for the attitude carried to the tick with the commands."""
    sc = replace(SHORT, **LAGS, camera_latency_s=0.1)  # type: ignore[arg-type]
    vis = build_observer("kalman", sc, seed=0).observer
    mod = build_observer("kalman", replace(sc, kalman_attitude="model"), seed=0).observer
    assert attitude_timing(sc, vis) == pytest.approx((0.1, 1 / 30))
    assert attitude_timing(sc, mod) == (0.0, 0.0)


def _simulate(*args: object) -> tuple[int, str]:
    return run_command(register, "simulate", *args)


def test_kalman_attitude_key_is_recorded_and_bad_values_name_the_key(tmp_path: Path) -> None:
    toml = tmp_path / "s.toml"
    toml.write_text('kalman_attitude = "model"\nkalman_position = "model"\n')
    rc, err = _simulate(
        toml, "-o", tmp_path / "x.mcap", "--csv-dir", tmp_path / "c", "--duration", 0.5,
        "--observer", "kalman",
    )  # fmt: skip
    assert rc == 0, err
    sim = json.loads((tmp_path / "c" / "summary.json").read_text())["simulation"]
    assert sim["kalman_attitude"] == "model" and sim["kalman_position"] == "model"
    toml.write_text('kalman_attitude = "magic"\n')
    rc, err = _simulate(toml, "-o", tmp_path / "y.mcap")
    assert rc == 1
    assert err.startswith("vislog: error:") and err.count("\n") == 1
    assert "key 'kalman_attitude'" in err and "Traceback" not in err
    # Over a ship's deck the controller flies an INS attitude: the key's "model" is refused.
    toml.write_text('kalman_attitude = "model"\n')
    rc, err = _simulate(toml, "-o", tmp_path / "z.mcap", "--deck-sea-state", 4, "--observer",
                        "kalman")  # fmt: skip
    assert rc == 1
    assert err.startswith("vislog: error:") and err.count("\n") == 1
    assert "key 'kalman_attitude'" in err and "static pad" in err
    assert not (tmp_path / "z.mcap").exists()
    # The commanded thrust is rotated by the filter's attitude: kalman_position needs it.
    toml.write_text('kalman_position = "model"\n')
    rc, err = _simulate(toml, "-o", tmp_path / "w.mcap")
    assert rc == 1
    assert err.startswith("vislog: error:") and err.count("\n") == 1
    assert "key 'kalman_position'" in err and "kalman_attitude" in err
