"""The pure campaign layer: Wilson intervals against the closed form, the grid, chunks, hashes."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path
from statistics import NormalDist

import numpy as np
import pytest

from vislog.campaign import grid
from vislog.campaign.stats import Z95, condition_summary, wilson_interval
from vislog.errors import UsageError


def _wilson_by_roots(k: int, n: int, z: float) -> tuple[float, float]:
    """The Wilson bounds as the roots of (k/n - p)^2 = z^2 p (1 - p) / n (its definition)."""
    ph = k / n
    # (1 + z^2/n) p^2 - (2 ph + z^2/n) p + ph^2 = 0
    roots = np.roots([1.0 + z * z / n, -(2.0 * ph + z * z / n), ph * ph])
    lo, hi = sorted(float(np.real(r)) for r in roots)
    return lo, hi


@pytest.mark.parametrize(("k", "n"), [(0, 10), (10, 10), (3, 10), (1, 2), (47, 100), (0, 1)])
def test_wilson_matches_the_roots_of_its_defining_quadratic(k: int, n: int) -> None:
    lo, hi = wilson_interval(k, n)
    rlo, rhi = _wilson_by_roots(k, n, Z95)
    assert lo == pytest.approx(max(0.0, rlo), abs=1e-12)
    assert hi == pytest.approx(min(1.0, rhi), abs=1e-12)
    assert 0.0 <= lo <= k / n <= hi <= 1.0


def test_wilson_textbook_values() -> None:
    # k = 0: the upper bound is z^2 / (n + z^2) (e.g. 0.2775 for n = 10, Brown, Cai & DasGupta 2001)
    assert wilson_interval(0, 10)[1] == pytest.approx(Z95**2 / (10 + Z95**2), rel=1e-12)
    assert wilson_interval(0, 10)[1] == pytest.approx(0.2775, abs=5e-5)
    assert wilson_interval(10, 10)[0] == pytest.approx(10 / (10 + Z95**2), rel=1e-12)
    assert NormalDist().inv_cdf(0.975) == pytest.approx(Z95, rel=1e-12)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def test_wilson_against_scipy() -> None:
    from scipy import stats  # the test extra's independent oracle

    for k, n in [(0, 7), (3, 10), (19, 20), (50, 100)]:
        ci = stats.binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
        assert wilson_interval(k, n) == pytest.approx((ci.low, ci.high), abs=1e-9)


def test_condition_summary_counts_and_medians() -> None:
    nan = math.nan
    rows = [
        {"success": True, "time_s": 3.0, "horizontal_error_m": 0.1, "vertical_speed_mps": 0.4, "tilt_deg": 1.0},
        {"success": False, "time_s": 5.0, "horizontal_error_m": 0.3, "vertical_speed_mps": 0.6, "tilt_deg": 3.0},
        {"success": False, "time_s": nan, "horizontal_error_m": nan, "vertical_speed_mps": nan, "tilt_deg": nan},
    ]  # fmt: skip
    s = condition_summary(rows)
    assert (s["runs"], s["successes"]) == (3, 1)
    assert s["success_rate"] == pytest.approx(1 / 3)
    assert (s["ci_low"], s["ci_high"]) == wilson_interval(1, 3)
    assert s["median_time_s"] == 4.0  # over the two touchdowns
    assert s["median_tilt_deg"] == 2.0


def test_seeds_noise_and_sets_parse() -> None:
    assert grid.parse_seeds("0-3") == [0, 1, 2, 3]
    assert grid.parse_seeds("5,1-2") == [1, 2, 5]
    assert grid.parse_noise("1,2,4") == [1.0, 2.0, 4.0]
    sets = grid.parse_sets(
        ["approach_s=2|4,start_offset_m=[0.3, 0.2, -0.5]", "observer=vision|kalman"]
    )
    assert sets == {
        "approach_s": [2, 4],
        "start_offset_m": [[0.3, 0.2, -0.5]],
        "observer": ["vision", "kalman"],
    }
    for bad in (["noise_px=1"], ["seed=3"], ["nope=1"], ["approach_s"], ["observer=x"],
                ["feature_dropout=1.5"], ["approach_s=1", "approach_s=2"]):  # fmt: skip
        with pytest.raises(UsageError):
            grid.parse_sets(bad)
    for bad_seeds in ("3-1", "a", "-1"):
        with pytest.raises(UsageError):
            grid.parse_seeds(bad_seeds)
    with pytest.raises(UsageError):
        grid.parse_noise("1,-2")


def test_grid_order_chunks_and_hashes() -> None:
    conds = grid.conditions([1.0, 4.0], {"approach_s": [2, 4], "observer": ["vision", "kalman"]})
    assert len(conds) == 8
    assert conds[0].values == {"noise_px": 1.0, "approach_s": 2, "observer": "vision"}
    assert conds[-1].values == {"noise_px": 4.0, "approach_s": 4, "observer": "kalman"}
    specs = grid.run_specs(conds, [0, 1, 2], {"duration_s": 5.0})
    assert len(specs) == 24
    assert [s.seed for s in specs[:3]] == [0, 1, 2]
    assert specs[1].scenario == {"duration_s": 5.0, "approach_s": 2}
    assert specs[-1].observer == "kalman"
    hashes = [s.run_hash for s in specs]
    assert len(set(hashes)) == 24  # every run is distinct
    again = grid.run_specs(
        grid.conditions([1.0, 4.0], {"approach_s": [2, 4], "observer": ["vision", "kalman"]}),
        [0, 1, 2],
        {"duration_s": 5.0},
    )
    assert [s.run_hash for s in again] == hashes  # and stable
    parts = grid.chunks(specs, 2)
    assert [len(p) for p in parts] == [2, 1] * 8
    assert all(len({s.condition for s in p}) == 1 for p in parts)
    assert [s for p in parts for s in p] == specs
    assert grid.default_chunk_size(1000, 2) == 40 and grid.default_chunk_size(8, 2) == 4
    assert grid.default_chunk_size(8, 0) == 8 and grid.default_chunk_size(0, 2) == 1


def test_commands_other_than_campaign_do_not_import_dask() -> None:
    code = (
        "import sys\n"
        "from vislog.cli import main\n"
        "import vislog.cli.campaign, vislog.cli.batch\n"
        "print(','.join(m for m in ('dask', 'distributed') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_chunk_files_round_trip_exactly_and_foreign_files_are_ignored(tmp_path: Path) -> None:
    from vislog.campaign import store

    cols = store.run_columns(["observer"])
    row = dict.fromkeys(cols, math.nan)
    row.update(seed=3, noise_px=0.1 + 0.2, observer="kalman", success=False, reason="a, b",
               outcome="timeout", time_s=1 / 3, n_frames=7.0)  # fmt: skip
    store.write_chunk(tmp_path, [("h1", row)], cols)
    (tmp_path / "chunk-garbage.csv").write_bytes(b"\xff\xfe not csv \x00")
    (tmp_path / "chunk-other.csv").write_text("run_hash,seed\nh2,1\n")  # another grid's columns
    done = store.load_done(tmp_path, cols)
    assert list(done) == ["h1"]
    back = store._typed(cols, done["h1"])
    assert back["time_s"] == 1 / 3 and float(back["noise_px"]) == 0.1 + 0.2  # repr round-trips
    assert back["success"] is False and back["reason"] == "a, b"
    assert math.isnan(back["horizontal_error_m"])


def test_runs_record_the_flown_attitude_gains_of_the_design() -> None:
    """With a flight condition, each row ends with the gains the flight flew: those of
    vislog.sim.attitude_design.attitude_design for that run's scenario and observer (computed
    here independently of the flight). With lag_aware gains and slow servos the designed
    roll/pitch bandwidth is below the scenario's attitude_wn_radps, so a row that copied the
    scenario's keys would fail."""
    from vislog.campaign import jobs, store
    from vislog.sim.attitude_design import attitude_design
    from vislog.sim.observers import build_observer
    from vislog.sim.overrides import scenario_with_overrides

    sets = grid.parse_sets(
        ["observer=truth", "attitude_gains=lag_aware", "attitude_phase_margin_deg=40",
         "servo_tau_s=0.05|0.08", "duration_s=0.5"]
    )  # fmt: skip
    specs = grid.run_specs(grid.conditions(None, sets), [3], None)
    assert jobs.has_conditions(specs)
    cols = store.run_columns(list(sets), conditions=True)
    assert cols[-len(jobs.FLOWN_GAIN_COLUMNS) :] == list(jobs.FLOWN_GAIN_COLUMNS)
    flown = []
    for spec in specs:
        [(run_hash, row)] = jobs.run_chunk([spec])
        assert run_hash == spec.run_hash
        sc, _ = scenario_with_overrides(spec.scenario, source="test", seed=3, noise_px=None)
        d = attitude_design(sc, build_observer("truth", sc, seed=3).observer)
        want = {
            "attitude_flown_wn_roll_pitch_radps": d.wn_radps[0],
            "attitude_flown_wn_yaw_radps": d.wn_radps[2],
            "attitude_flown_zeta": d.zeta,
            "attitude_flown_roll_phase_margin_deg": d.phase_margin_deg,
            "attitude_flown_roll_crossover_radps": d.crossover_radps,
        }
        assert {c: row[c] for c in jobs.FLOWN_GAIN_COLUMNS} == want
        assert row["attitude_flown_wn_roll_pitch_radps"] < sc.attitude_wn_radps
        assert row["attitude_flown_roll_phase_margin_deg"] >= sc.attitude_phase_margin_deg - 1e-6
        cells = [store.cell(row[c]) for c in cols]  # as the chunk files store them
        assert [float(cells[cols.index(c)]) for c in jobs.FLOWN_GAIN_COLUMNS] == list(want.values())
        flown.append(row["attitude_flown_wn_roll_pitch_radps"])
    assert flown[1] < flown[0]  # slower servos, lower designed bandwidth


def test_the_heartbeat_filter_drops_only_the_closed_scheduler_line() -> None:
    import logging

    from vislog.campaign.worker_setup import HEARTBEAT_AT_CLOSE, HeartbeatAtClose

    def record(msg: str) -> logging.LogRecord:
        return logging.LogRecord("distributed.worker", logging.ERROR, "w.py", 1, msg, (), None)

    f = HeartbeatAtClose()
    assert not f.filter(record(HEARTBEAT_AT_CLOSE))
    assert f.filter(record("Unexpected exception during heartbeat. Closing worker."))
    assert f.filter(record("Compute Failed"))


def test_embedded_workers_start_with_the_heartbeat_filter() -> None:
    """The real embedded cluster: each worker process has the filter on distributed.worker
    (dask's preload ran there), and the client's process does not."""
    import logging

    from vislog.campaign import engine
    from vislog.campaign.worker_setup import HEARTBEAT_AT_CLOSE, HeartbeatAtClose

    def installed() -> bool:
        return any(
            isinstance(f, HeartbeatAtClose) for f in logging.getLogger("distributed.worker").filters
        )

    with engine.connect(workers=2) as client:
        on_workers = client.run(installed)
        # The dask library emits the message on the worker's logger: the filter drops it there.
        dropped = client.run(
            lambda: (
                not logging.getLogger("distributed.worker").filter(
                    logging.LogRecord(
                        "distributed.worker", 40, "w", 1, HEARTBEAT_AT_CLOSE, (), None
                    )
                )
            )
        )
    assert len(on_workers) == 2 and all(on_workers.values())
    assert all(dropped.values())
    assert not installed()
