"""``vislog campaign`` and ``vislog batch`` end to end, on embedded and on real Dask clusters.

Short flights (a 2.3 s landing from 1 m) keep each run under a second; every campaign here is
the same 8-run grid (2 seeds x 2 noise levels x 2 descent rates), so its ``runs.csv`` must be
byte-identical whatever the cluster, the worker count, a dead worker or a resume.
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import IO

import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
TINY = """\
p_d_m = [0.0, 0.0, -0.7]
start_offset_m = [0.2, 0.1, -0.3]
approach_s = 1.0
hover_until_s = 1.0
duration_s = 5.0
"""
N_RUNS = 8
#: The ``dask`` command installed with distributed, beside this Python (as a user runs it).
_DASK_EXE = Path(sys.executable).with_name("dask")
DASK = [str(_DASK_EXE)] if _DASK_EXE.exists() else [sys.executable, "-m", "dask"]


def _env(**extra: str) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    env.update(extra)
    return env


def _vislog(*args: object, **env: str) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "vislog", *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, env=_env(**env), timeout=300)


def _args(scenario: Path, out: Path) -> list[object]:
    return ["campaign", "-o", out, "--seeds", "0-1", "--noise-px", "1,4", "--scenario", scenario,
            "--set", "descent_rate_mps=0.45|0.6", "--chunk-size", "1"]  # fmt: skip


@pytest.fixture(scope="module")
def scenario(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("scen") / "tiny.toml"
    path.write_text(TINY)
    return path


@pytest.fixture(scope="module")
def one_worker(scenario: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("c1") / "camp"
    res = _vislog(*_args(scenario, out), "--workers", "1")
    assert res.returncode == 0, res.stderr
    assert f"ran {N_RUNS}, reused 0" in res.stderr
    return out


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Cluster:
    """``dask scheduler`` + ``dask worker`` subprocesses on 127.0.0.1 (killed on close)."""

    def __init__(self) -> None:
        self.procs: list[subprocess.Popen[bytes]] = []
        self.workers: list[subprocess.Popen[bytes]] = []
        self.logs: list[IO[bytes]] = []
        self.address = ""

    def start(self, tmp: Path, n_workers: int) -> None:
        port = _free_port()
        self.address = f"tcp://127.0.0.1:{port}"
        self._start(
            [*DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            tmp / "scheduler.log",
        )
        for i in range(n_workers):
            cmd = [*DASK, "worker", self.address, "--nworkers", "1",
                   "--nthreads", "1", "--host", "127.0.0.1", "--no-dashboard"]  # fmt: skip
            self.workers.append(self._start(cmd, tmp / f"worker{i}.log"))
        self._wait_for_workers(n_workers)

    def _start(self, cmd: list[str], log: Path) -> subprocess.Popen[bytes]:
        fh = log.open("wb")
        self.logs.append(fh)
        proc = subprocess.Popen(
            cmd, stdout=fh, stderr=subprocess.STDOUT, env=_env(), start_new_session=True
        )
        self.procs.append(proc)
        return proc

    def _wait_for_workers(self, n: int) -> None:
        code = (
            "import sys; from distributed import Client\n"
            f"c = Client({self.address!r}, timeout=60); c.wait_for_workers({n}, timeout=90); c.close()\n"
        )
        subprocess.run(
            [sys.executable, "-c", code], check=True, env=_env(), timeout=150, capture_output=True
        )

    def kill_worker(self, i: int) -> None:
        os.killpg(self.workers[i].pid, signal.SIGKILL)  # the nanny and its worker, no goodbye

    def close(self) -> None:
        for p in reversed(self.procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=30)
        for fh in self.logs:
            fh.close()


@pytest.fixture
def cluster(tmp_path: Path) -> Iterator[Cluster]:
    c = Cluster()
    try:
        c.start(tmp_path, 2)
        yield c
    finally:
        c.close()


def test_rows_equal_single_simulate_runs(one_worker: Path, scenario: Path, tmp_path: Path) -> None:
    from vislog.cli.simulate import run_simulate

    rows = _rows(one_worker / "runs.csv")
    assert len(rows) == N_RUNS
    assert list(rows[0])[:5] == ["seed", "noise_px", "descent_rate_mps", "vision", "success"]
    assert {r["vision"] for r in rows} == {"points"}
    assert {r["success"] for r in rows} == {"true", "false"}  # 0.6 m/s lands too hard
    for r in (rows[0], rows[-1]):  # (seed 0, 1 px, 0.45 m/s) and (seed 1, 4 px, 0.6 m/s)
        toml = tmp_path / f"s{r['seed']}.toml"
        toml.write_text(scenario.read_text() + f"descent_rate_mps = {r['descent_rate_mps']}\n")
        out = tmp_path / f"run{r['seed']}"
        run_simulate(
            toml,
            str(out) + ".mcap",
            seed=int(r["seed"]),
            noise_px=float(r["noise_px"]),
            csv_dir=out,
        )
        s = json.loads((out / "summary.json").read_text())
        td = s["touchdown"]
        assert (r["success"] == "true") is s["success"]
        for key in ("time_s", "horizontal_error_m", "vertical_speed_mps", "tilt_deg"):
            assert float(r[key]) == td[key]  # exactly
        assert [float(r[f"position_{a}_m"]) for a in "xyz"] == td["position_m"]
        assert r["reason"] == td["reason"] and r["outcome"] == s["outcome"]
        assert float(r["position_rms_m"]) == s["estimate_error"]["position_rms_m"]
        assert float(r["noise_px"]) == s["simulation"]["noise_px"]


def test_summary_counts_and_wilson(one_worker: Path) -> None:
    rows = _rows(one_worker / "runs.csv")
    summ = _rows(one_worker / "summary.csv")
    assert len(summ) == 4
    z = 1.959963984540054
    for s in summ:
        mine = [
            r
            for r in rows
            if (r["noise_px"], r["descent_rate_mps"]) == (s["noise_px"], s["descent_rate_mps"])
        ]
        k, n = sum(r["success"] == "true" for r in mine), len(mine)
        assert (int(s["successes"]), int(s["runs"])) == (k, n) == (k, 2)
        p = k / n  # Wilson (1927), written out independently of vislog.campaign.stats
        c, h = (
            (p + z * z / (2 * n)) / (1 + z * z / n),
            z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)),
        )
        assert float(s["ci_low"]) == pytest.approx(max(0.0, c - h), abs=1e-12)
        assert float(s["ci_high"]) == pytest.approx(min(1.0, c + h), abs=1e-12)
    for name in ("success_rate.png", "touchdowns.png"):
        assert (one_worker / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_index_page_shows_summary_csv(one_worker: Path) -> None:
    """index.html: the success rate and Wilson interval of summary.csv, every run, offline."""
    from _plotly_pages import page_figures
    from plotly.offline import get_plotlyjs

    page = one_worker / "index.html"
    text = page.read_text(encoding="utf-8")
    assert get_plotlyjs() in text and not re.search(r"<script[^>]+src=", text)
    summ = _rows(one_worker / "summary.csv")
    (trace,) = page_figures(page)["fig-success"]
    rate = [float(s["success_rate"]) for s in summ]
    assert list(trace["y"]) == pytest.approx(rate, abs=1e-15)
    hi = [float(s["ci_high"]) - r for s, r in zip(summ, rate, strict=True)]
    lo = [r - float(s["ci_low"]) for s, r in zip(summ, rate, strict=True)]
    assert list(trace["error_y"]["array"]) == pytest.approx(hi, abs=1e-12)
    assert list(trace["error_y"]["arrayminus"]) == pytest.approx(lo, abs=1e-12)
    touch = page_figures(page)["fig-touchdown"]
    rows = _rows(one_worker / "runs.csv")
    landed = sorted(float(r["position_x_m"]) for r in rows if r["position_x_m"])
    assert sorted(y for tr in touch for y in tr["y"]) == pytest.approx(landed, abs=1e-15)
    body = text[text.index('<table class="sortable">') :]
    assert body.count("<tr>") == len(rows) + 1  # the header and one row per run


def test_two_workers_give_identical_runs(one_worker: Path, scenario: Path, tmp_path: Path) -> None:
    res = _vislog(*_args(scenario, tmp_path / "c2"), "--workers", "2")
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "c2" / "runs.csv").read_bytes() == (one_worker / "runs.csv").read_bytes()
    assert (tmp_path / "c2" / "summary.csv").read_bytes() == (
        one_worker / "summary.csv"
    ).read_bytes()


def test_resume_redoes_nothing_and_fills_gaps(one_worker: Path, scenario: Path) -> None:
    before = (one_worker / "runs.csv").read_bytes()
    res = _vislog(*_args(scenario, one_worker), "--workers", "1")
    assert res.returncode == 0, res.stderr
    assert f"ran 0, reused {N_RUNS}" in res.stderr
    chunks = sorted((one_worker / "runs").glob("chunk-*.csv"))
    assert len(chunks) == N_RUNS
    chunks[3].unlink()  # an interrupted campaign: one chunk missing
    res = _vislog(*_args(scenario, one_worker), "--workers", "1")
    assert f"ran 1, reused {N_RUNS - 1}" in res.stderr
    assert (one_worker / "runs.csv").read_bytes() == before


def test_resume_reuses_only_runs_with_the_same_parameters(
    one_worker: Path, scenario: Path, tmp_path: Path
) -> None:
    out = tmp_path / "changed"
    shutil.copytree(one_worker, out)
    args = [a if a != "1,4" else "1,2" for a in _args(scenario, out)]  # 4 px -> 2 px
    res = _vislog(*args, "--workers", "1")
    assert res.returncode == 0, res.stderr
    assert f"ran {N_RUNS // 2}, reused {N_RUNS // 2}" in res.stderr
    old = [r for r in _rows(one_worker / "runs.csv") if r["noise_px"] == "1.0"]
    new = _rows(out / "runs.csv")
    assert [r for r in new if r["noise_px"] == "1.0"] == old
    assert {r["noise_px"] for r in new} == {"1.0", "2.0"}


def test_external_cluster_and_a_dying_worker(
    one_worker: Path, scenario: Path, cluster: Cluster, tmp_path: Path
) -> None:
    ref = (one_worker / "runs.csv").read_bytes()
    res = _vislog(*_args(scenario, tmp_path / "ext"), "--scheduler", cluster.address)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "ext" / "runs.csv").read_bytes() == ref
    # Again from scratch; kill one of the two workers as soon as the first chunk is stored.
    out = tmp_path / "kill"
    cmd = [
        sys.executable,
        "-m",
        "vislog",
        *map(str, _args(scenario, out)),
        "--scheduler",
        cluster.address,
    ]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env()
    )
    try:
        deadline = time.monotonic() + 120
        while not list((out / "runs").glob("chunk-*.csv")) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert proc.poll() is None, "the campaign ended before a worker could be killed"
        stored = len(list((out / "runs").glob("chunk-*.csv")))
        assert stored < N_RUNS
        cluster.kill_worker(0)
        _, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert cluster.workers[0].poll() is not None  # it really died
    assert (out / "runs.csv").read_bytes() == ref


def test_unreachable_scheduler_is_one_error_line(scenario: Path, tmp_path: Path) -> None:
    address = f"tcp://127.0.0.1:{_free_port()}"
    res = _vislog(*_args(scenario, tmp_path / "x"), "--scheduler", address,
                  DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT="1s")  # fmt: skip
    assert res.returncode == 5
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vislog: error: ") and address in lines[0]


def test_bad_campaign_options_are_usage_errors(scenario: Path, tmp_path: Path) -> None:
    for extra in (["--set", "nope=1"], ["--set", "approach_s=-1"], ["--workers", "0"]):
        res = _vislog(
            "campaign", "-o", tmp_path / "y", "--seeds", "0-1", "--scenario", scenario, *extra
        )
        assert res.returncode in (1, 2), res.stderr
        assert res.stderr.startswith("vislog: error: ") and "Traceback" not in res.stderr


def test_batch_with_a_corrupt_log(tmp_path: Path, scenario: Path) -> None:
    from vislog.cli.simulate import run_simulate

    good = tmp_path / "good.mcap"
    csv_dir = tmp_path / "flight"
    run_simulate(scenario, str(good), seed=2, csv_dir=csv_dir)
    corrupt = tmp_path / "corrupt.mcap"
    corrupt.write_bytes(good.read_bytes()[:2000])
    tracks = csv_dir / "tracks.csv"  # a track log without truth: estimated, not reported
    out = tmp_path / "batch"
    res = _vislog("batch", good, corrupt, tracks, "-o", out, "--workers", "1",
                  "--calib", csv_dir / "camera.yaml", "--reference", csv_dir / "reference.yaml")  # fmt: skip
    assert res.returncode == 1, res.stderr  # a log failed (docs/cli.md)
    rows = _rows(out / "summary.csv")
    assert [r["log"] for r in rows] == [str(good), str(corrupt), str(tracks)]
    ok, bad, csv_row = rows
    assert ok["status"] == "ok" and ok["error"] == ""
    est = _rows(out / "good" / "estimates.csv")
    assert int(ok["frames"]) == len(est) > 0
    assert int(ok["pose_ok"]) == sum(r["pose_status"] == "ok" for r in est)
    assert int(ok["velocity_ok"]) == sum(r["velocity_status"] == "ok" for r in est)
    rep = json.loads((out / "good" / "report" / "summary.json").read_text())
    assert float(ok["pos_rmse_m"]) == rep["pos_err_m"]["rmse"]
    assert float(ok["att_rmse_deg"]) == rep["att_err_deg"]["rmse"]
    assert float(ok["vel_rmse_mps"]) == rep["vel_err_mps"]["rmse"]
    assert bad["status"] == "failed" and str(corrupt) in bad["error"] and bad["frames"] == ""
    assert csv_row["status"] == "ok" and csv_row["frames"] == ok["frames"]
    assert csv_row["pos_rmse_m"] == "" and not (out / "tracks" / "report").exists()
    assert "Traceback" not in res.stderr
    page = (out / "index.html").read_text(encoding="utf-8")  # links to the reports there are
    table = page[page.index('<table class="sortable">') :]
    assert table.count('<a href="') == 1 and '<a href="good/report/index.html">' in table
    assert (out / "good" / "report" / "index.html").is_file()


#: The tiny landing on a ship deck: a short quiescent wait, so the descent starts by 1.5 s.
DECK_TABLE = "\n[deck]\nquiescent_window_s = 0.5\nmax_wait_s = 0.5\n"


def test_sea_state_campaign_rows_equal_simulate_deck_runs(scenario: Path, tmp_path: Path) -> None:
    """2 seeds x sea states 0|3 in chunks of 2: the static chunk flies in lockstep, the deck
    chunk through the deck loop; every row equals `vislog simulate --deck-sea-state N`."""
    from vislog.campaign.jobs import DECK_COLUMNS, RESULT_COLUMNS
    from vislog.cli.simulate import run_simulate

    deck_toml = tmp_path / "deck.toml"
    deck_toml.write_text(scenario.read_text() + DECK_TABLE)
    out = tmp_path / "sea"
    res = _vislog("campaign", "-o", out, "--seeds", "0-1", "--scenario", deck_toml,
                  "--set", "deck_sea_state=0|3", "--chunk-size", "2", "--workers", "1")  # fmt: skip
    assert res.returncode == 0, res.stderr
    rows = _rows(out / "runs.csv")
    assert list(rows[0]) == [
        "seed", "noise_px", "deck_sea_state", "vision", *RESULT_COLUMNS, *DECK_COLUMNS[1:]
    ]  # fmt: skip
    assert [(r["seed"], r["deck_sea_state"]) for r in rows] == [
        ("0", "0"), ("1", "0"), ("0", "3"), ("1", "3")
    ]  # fmt: skip
    for r in rows:
        sea = int(r["deck_sea_state"])
        run = tmp_path / f"run{r['seed']}_{sea}"
        run_simulate(deck_toml, f"{run}.mcap", seed=int(r["seed"]), csv_dir=run,
                     deck_sea_state=sea)  # fmt: skip
        s = json.loads((run / "summary.json").read_text())
        td = s["touchdown"]
        assert td is not None and (r["success"] == "true") is s["success"]
        for key in ("time_s", "horizontal_error_m", "vertical_speed_mps", "tilt_deg"):
            assert float(r[key]) == td[key]  # exactly
        assert [float(r[f"position_{a}_m"]) for a in "xyz"] == td["position_m"]
        assert float(r["velocity_rms_mps"]) == s["estimate_error"]["velocity_rms_mps"]
        if sea == 0:  # the static pad: no deck keys in summary.json, empty deck cells
            assert "deck" not in s and all(r[c] == "" for c in DECK_COLUMNS[1:])
            continue
        assert s["deck"]["sea_state"] == sea
        assert float(r["descent_start_s"]) == s["deck"]["descent_start_s"]
        assert [float(r["position_on_pad_x_m"]), float(r["position_on_pad_y_m"])] == td[
            "position_on_pad_m"
        ]
        assert float(r["speed_toward_deck_mps"]) == td["speed_toward_deck_mps"]
        assert float(r["tilt_relative_deck_deg"]) == td["tilt_relative_deck_deg"]
        for c in ("heave_rate_mps", "roll_deg", "pitch_deg", "tilt_deg"):
            assert float(r[f"deck_{c}"]) == td["deck"][c]
    # The deck moves: the deck-relative touchdowns differ from the static ones.
    assert rows[0]["horizontal_error_m"] != rows[2]["horizontal_error_m"]


def test_flight_condition_campaign_records_the_conditions(scenario: Path, tmp_path: Path) -> None:
    """A scenario with wind and servos, swept over camera latency: runs.csv has every flight
    condition of summary.json as a column (a --set key keeps its place), equal to what
    `vislog simulate` records for the same run."""
    from vislog.campaign.jobs import (
        CONDITION_COLUMNS,
        FLOWN_GAIN_COLUMNS,
        RESULT_COLUMNS,
        SETTING_COLUMNS,
    )
    from vislog.cli.simulate import run_simulate
    from vislog.sim.scenario import CONDITION_KEYS

    assert CONDITION_COLUMNS == CONDITION_KEYS
    toml = tmp_path / "air.toml"
    toml.write_text(scenario.read_text() + "wind_speed_mps = 2.0\nservo_tau_s = 0.03\n")
    out = tmp_path / "air"
    res = _vislog("campaign", "-o", out, "--seeds", "0", "--scenario", toml,
                  "--set", "camera_latency_s=0|0.02", "--workers", "1")  # fmt: skip
    assert res.returncode == 0, res.stderr
    rows = _rows(out / "runs.csv")
    rest = [c for c in CONDITION_COLUMNS if c != "camera_latency_s"]
    assert list(rows[0]) == [
        "seed", "noise_px", "camera_latency_s", *SETTING_COLUMNS, *RESULT_COLUMNS, *rest,
        *FLOWN_GAIN_COLUMNS,
    ]  # fmt: skip
    for r in rows:
        assert (r["wind_speed_mps"], r["servo_tau_s"], r["turbulence"]) == ("2.0", "0.03", "none")
        assert r["ground_effect"] == "false"
        run = tmp_path / f"run{r['camera_latency_s']}"
        lat = tmp_path / f"lat{r['camera_latency_s']}.toml"
        lat.write_text(toml.read_text() + f"camera_latency_s = {r['camera_latency_s']}\n")
        run_simulate(lat, f"{run}.mcap", seed=0, csv_dir=run)
        s = json.loads((run / "summary.json").read_text())
        assert float(r["camera_latency_s"]) == s["simulation"]["camera_latency_s"]
        assert float(r["time_s"]) == s["touchdown"]["time_s"]  # the same flight, exactly
        design = s["simulation"]["attitude_design"]
        for c in FLOWN_GAIN_COLUMNS:  # the gains flown, as summary.json records them
            assert float(r[c]) == design[c.removeprefix("attitude_flown_")]


def test_run_pages_are_linked_from_the_index(
    one_worker: Path, scenario: Path, tmp_path: Path
) -> None:
    """--run-pages: one run of the campaign (reused, not rerun) gets its own report page, linked
    from the index by a relative path; the page's position RMSE (vislog report on the run
    flown again) equals the row's (the simulator's own statistic); a rerun keeps the page."""
    out = tmp_path / "pages"
    shutil.copytree(one_worker, out)
    args = ["campaign", "-o", out, "--seeds", "0", "--noise-px", "1", "--scenario", scenario,
            "--set", "descent_rate_mps=0.45", "--workers", "1", "--run-pages"]  # fmt: skip
    res = _vislog(*args)
    assert res.returncode == 0, res.stderr
    assert "ran 0, reused 1" in res.stderr and "pages/ (1 run pages)" in res.stderr
    links = re.findall(r'<a href="([^"]+)">open</a>', (out / "index.html").read_text())
    assert len(links) == 1 and re.fullmatch(r"pages/[0-9a-f]{16}/index\.html", links[0])
    page = out / links[0]
    assert page.is_file() and "vislog report: seed 0" in page.read_text(encoding="utf-8")
    assert {p.name for p in page.parent.iterdir()} == {
        "index.html", "errors.csv", "summary.json", "truth.csv", "vision_estimates.csv"
    }  # fmt: skip
    (row,) = _rows(out / "runs.csv")
    summary = json.loads((page.parent / "summary.json").read_text())
    assert summary["pos_err_m"]["rmse"] == pytest.approx(float(row["position_rms_m"]), rel=1e-9)
    assert summary["frames"]["n"] == int(row["n_frames"])
    mtime = page.stat().st_mtime_ns
    res = _vislog(*args)
    assert res.returncode == 0, res.stderr
    assert page.stat().st_mtime_ns == mtime  # kept, not rewritten
