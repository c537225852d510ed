"""``vislog simulate --deck-sea-state``: static deck unchanged, deck outputs, re-estimation, landings."""

from __future__ import annotations

import json
import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from _cli import CliRunner

from vislog.cli.main import app

ROOT = Path(__file__).resolve().parents[2]
SHIP_DECK = ROOT / "scenarios" / "ship_deck.toml"
DECK_COLUMNS = [
    "t_s", "x_m", "y_m", "z_m", "qw", "qx", "qy", "qz",
    "vx_mps", "vy_mps", "vz_mps", "wx_radps", "wy_radps", "wz_radps",
]  # fmt: skip


def _run(*args: object) -> tuple[int, str]:
    res = CliRunner().invoke(app, [str(a) for a in args])
    return res.exit_code, res.stderr


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    from vislog.io.tables import read_table

    return read_table(path)


def test_sea_state_0_is_todays_static_pad_bit_for_bit(tmp_path: Path) -> None:
    outs = []
    for i, extra in enumerate(([], ["--deck-sea-state", 0])):
        d = tmp_path / f"r{i}"
        d.mkdir()
        code, err = _run("simulate", "-o", d / "run.mcap", "--csv-dir", d / "csv",
                         "--seed", 2, "--duration", 1.5, *extra)  # fmt: skip
        assert code == 0, err
        outs.append(d)
    names = sorted(p.name for p in (outs[0] / "csv").iterdir())
    assert "deck.csv" not in names
    assert names == sorted(p.name for p in (outs[1] / "csv").iterdir())
    for name in names:
        assert (outs[0] / "csv" / name).read_bytes() == (outs[1] / "csv" / name).read_bytes(), name
    assert (outs[0] / "run.mcap").read_bytes() == (outs[1] / "run.mcap").read_bytes()


def test_bad_sea_state_is_a_usage_error(tmp_path: Path) -> None:
    code, err = _run("simulate", "-o", tmp_path / "x.mcap", "--deck-sea-state", 9)
    assert code == 2 and "--deck-sea-state must be 0..6" in err and "Traceback" not in err
    bad = tmp_path / "bad.toml"
    bad.write_text("[deck]\nsea_state = 1\nwaves = 3\n")
    code, err = _run("simulate", bad, "-o", tmp_path / "x.mcap")
    assert code == 1 and "deck.waves" in err


@pytest.fixture(scope="module")
def deck_flight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("deck")
    code, err = _run("simulate", SHIP_DECK, "-o", d / "run.mcap", "--csv-dir", d / "csv",
                     "--seed", 4, "--deck-sea-state", 4)  # fmt: skip
    assert code == 0, err
    return d


@pytest.mark.slow
def test_deck_csv_is_the_deck_pose_and_velocity_in_ned(deck_flight: Path) -> None:
    d = deck_flight / "csv"
    header = (d / "deck.csv").read_text().splitlines()[0].split(",")
    assert header == DECK_COLUMNS
    deck = _read_csv(d / "deck.csv")
    truth = _read_csv(d / "truth.csv")
    np.testing.assert_array_equal(deck["t_s"], truth["t_s"])
    t = deck["t_s"]
    p = np.column_stack([deck["x_m"], deck["y_m"], deck["z_m"]])
    v = np.column_stack([deck["vx_mps"], deck["vy_mps"], deck["vz_mps"]])
    v_fd = np.gradient(p, t, axis=0, edge_order=2)
    # 30 Hz samples of motions up to ~4 rad/s: second-order differences agree to a few mm/s.
    np.testing.assert_allclose(v[1:-1], v_fd[1:-1], atol=0.02)
    assert np.mean(v[:, 0]) == pytest.approx(2.5, abs=0.1)  # 5 kn on heading 0 (north)
    q = np.column_stack([deck["qw"], deck["qx"], deck["qy"], deck["qz"]])
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-9)


@pytest.mark.slow
def test_summary_touchdown_is_relative_to_the_deck(deck_flight: Path) -> None:
    s = json.loads((deck_flight / "csv" / "summary.json").read_text())
    td = s["touchdown"]
    for key in ("time_s", "position_m", "vertical_speed_mps", "tilt_deg", "horizontal_error_m"):
        assert key in td  # existing keys kept
    assert td["position_on_pad_m"] == td["position_m"][:2]
    # The instant of contact is the verdict's speed; speed_toward_deck_mps is the mean over
    # the last 0.1 s (test_fig4_on_sea_state_4_lands_gently_by_the_recorded_truth).
    assert td["speed_toward_deck_at_contact_mps"] == td["vertical_speed_mps"]
    assert set(td["deck"]) >= {
        "velocity_mps",
        "heave_rate_mps",
        "roll_deg",
        "pitch_deg",
        "tilt_deg",
    }
    assert s["deck"]["sea_state"] == 4
    # The contact is on the pad: the last truth row (deck frame) is just above the deck plane.
    truth = _read_csv(deck_flight / "csv" / "truth.csv")
    assert math.hypot(truth["x_m"][-1], truth["y_m"][-1]) == pytest.approx(
        td["horizontal_error_m"], abs=0.03
    )


@pytest.mark.slow
def test_mcap_deck_topic_and_re_estimate_match_truth(deck_flight: Path) -> None:
    from mcap.reader import make_reader

    deck = _read_csv(deck_flight / "csv" / "deck.csv")
    with (deck_flight / "run.mcap").open("rb") as fh:
        msgs = [
            (sch, json.loads(m.data))
            for sch, ch, m in make_reader(fh).iter_messages(topics=["/vislog/deck/pose"])
        ]
    assert len(msgs) == len(deck["t_s"])
    assert {sch.name for sch, _ in msgs} == {"foxglove.PoseInFrame"}
    x = np.array([m["pose"]["position"]["x"] for _, m in msgs])
    qw = np.array([m["pose"]["orientation"]["w"] for _, m in msgs])
    np.testing.assert_allclose(x, deck["x_m"], atol=1e-9)
    np.testing.assert_allclose(qw, deck["qw"], atol=1e-9)
    assert msgs[0][1]["frame_id"] == "ned"

    out = deck_flight / "re.csv"
    code, err = _run("estimate", deck_flight / "run.mcap", "-o", out)
    assert code == 0, err
    est = _read_csv(out)
    truth = _read_csv(deck_flight / "csv" / "truth.csv")
    idx = np.searchsorted(truth["t_s"], est["t_s"])
    ok = np.isfinite(est["x_m"])
    e = np.column_stack([est[k][ok] - truth[k][idx[ok]] for k in ("x_m", "y_m", "z_m")])
    err_rel = np.linalg.norm(e, axis=1)
    # Relative pose (deck frame): centimetres near the pad, while the deck itself moved metres.
    near = -truth["z_m"][idx[ok]] < 1.5
    assert near.sum() > 30 and float(np.median(err_rel[near])) < 0.05
    ned_span = np.ptp(np.column_stack([deck["y_m"], deck["z_m"]]), axis=0).max()
    assert float(np.median(err_rel)) < 0.1 * ned_span


def _land(seed: int) -> tuple[float, float, float, float, float, float] | None:
    """One SS4 landing at 2 px (vision in the loop); the last truth row and the touchdown."""
    from vislog.sim.deck import ShipDeck
    from vislog.sim.deck_loop import run_deck_loop
    from vislog.sim.observers import build_observer
    from vislog.sim.scenario import load_scenario

    sc = replace(load_scenario(SHIP_DECK), seed=seed, noise_px=2.0)
    assert sc.deck is not None and sc.deck.sea_state == 4
    obs = build_observer("vision", sc, seed=seed, flow_noise_pxps=2.0).observer
    res, _ = run_deck_loop(sc, obs, ShipDeck(sc.deck, seed))
    td = res.touchdown
    if td is None:
        return None
    p, v, R = res.p_w_b[-1], res.v_w[-1], res.R_w_b[-1]
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, float(R[2, 2])))))
    return (
        math.hypot(p[0], p[1]), float(v[2]), tilt,
        td.horizontal_error_m, td.vertical_speed_mps, td.tilt_deg,
    )  # fmt: skip


@pytest.fixture(scope="module")
def sea_state_4_landings() -> list[tuple[float, float, float, float, float, float] | None]:
    with ProcessPoolExecutor(max_workers=2) as pool:
        return list(pool.map(_land, range(20)))


@pytest.mark.slow
def test_sea_state_4_landings_on_the_pad_gently_and_level(
    sea_state_4_landings: list[tuple[float, float, float, float, float, float] | None],
) -> None:
    good = 0
    for r in sea_state_4_landings:
        if r is None:
            continue
        rows_ok = r[0] <= 0.25 and r[1] <= 0.7 and r[2] <= 6.0  # last truth row, deck frame
        contact_ok = r[3] <= 0.25 and r[4] <= 0.7 and r[5] <= 6.0  # at the contact instant
        good += rows_ok and contact_ok
    assert good >= 19, sea_state_4_landings


def _fig4_on_sea_state_4(
    args: tuple[int, str] | tuple[int, str, str, str],
) -> tuple[dict[str, object], dict[str, np.ndarray]]:
    """``vislog simulate [S.toml] --deck-sea-state 4 --seed K [--observer O]`` (the Fig. 4
    scenario, calm air; ``args`` = ``(seed, out[, toml text, observer])``)."""
    seed, out = args[0], args[1]
    d = Path(out) / f"s{seed}"
    extra: list[object] = []
    if len(args) == 4:
        d.mkdir(parents=True)
        (d / "s.toml").write_text(args[2])
        extra = [d / "s.toml", "--observer", args[3]]
    code, err = _run("simulate", *extra, "-o", d / "run.mcap", "--csv-dir", d, "--seed", seed,
                     "--deck-sea-state", 4)  # fmt: skip
    assert code == 0, err
    summary = json.loads((d / "summary.json").read_text())
    return summary, _read_csv(d / "truth.csv")


@pytest.mark.slow
def test_fig4_on_sea_state_4_lands_gently_by_the_recorded_truth(tmp_path: Path) -> None:
    """Seeds 1-5: within 0.25 m of the pad centre and at most 0.6 m/s toward the deck over the
    last 0.1 s before contact, by ``summary.json`` and by a finite difference of ``truth.csv``
    (its last row and the row 0.1 s before). The two windows differ by less than one frame
    (1/30 s), so they agree to within the change of the relative speed over a frame: below
    0.05 m/s for relative accelerations under 1.5 m/s^2."""
    with ProcessPoolExecutor(max_workers=2) as pool:
        runs = list(pool.map(_fig4_on_sea_state_4, [(s, str(tmp_path)) for s in range(1, 6)]))
    _assert_gentle_by_the_recorded_truth(runs)


def _assert_gentle_by_the_recorded_truth(
    runs: list[tuple[dict[str, object], dict[str, np.ndarray]]],
) -> None:
    for summary, truth in runs:
        td = summary["touchdown"]
        assert isinstance(td, dict) and summary["outcome"] == "touchdown"
        assert "0.1 s before contact" in td["speed_toward_deck_method"]
        assert math.hypot(*td["position_on_pad_m"]) <= 0.25
        assert td["speed_toward_deck_mps"] <= 0.6
        t, z = truth["t_s"], truth["z_m"]
        j = int(np.searchsorted(t, t[-1] - 0.1 - 1e-9))
        fd = (z[-1] - z[j]) / (t[-1] - t[j])
        assert t[-1] - t[j] == pytest.approx(0.1, abs=1e-6)
        assert fd <= 0.6
        assert abs(fd - td["speed_toward_deck_mps"]) <= 0.05, (fd, td)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("toml", "observer"),
    [
        ("servo_tau_s = 0.033\nflapping_tau_s = 0.05\n", "imu"),
        ("camera_latency_s = 0.05\n", "vision"),
    ],
    ids=["servo-and-flapping-lag-imu", "latency-50ms-vision"],
)
def test_fig4_on_sea_state_4_with_lags_or_latency_lands_gently(
    tmp_path: Path, toml: str, observer: str
) -> None:
    """The aircraft's own lags on the deck (docs/simulation.md §8, table of sea state 4): with
    the suggested servo (33 ms) and flapping (50 ms) lags and the ``imu`` observer, and
    separately with 50 ms of camera latency and pure vision, seeds 1 and 2 (1: the thinnest
    speed margin of the calm landings; 2: the one pure vision loses with the lags) touch down
    within 0.25 m and at most 0.6 m/s over the last 0.1 s, by ``summary.json`` and
    ``truth.csv``. Seeds 3-5 are in the table (CI time)."""
    with ProcessPoolExecutor(max_workers=2) as pool:
        jobs = [(s, str(tmp_path), toml, observer) for s in (1, 2)]
        runs = list(pool.map(_fig4_on_sea_state_4, jobs))
    for summary, _ in runs:
        sim = summary["simulation"]
        assert isinstance(sim, dict) and sim["observer"] == observer
        assert sim["servo_tau_s"] == (0.033 if "servo" in toml else 0.0)
        assert sim["camera_latency_s"] == (0.05 if "latency" in toml else 0.0)
    _assert_gentle_by_the_recorded_truth(runs)
