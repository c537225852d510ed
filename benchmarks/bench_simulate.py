"""Time the closed-loop simulator (``python benchmarks/bench_simulate.py``).

Single flights, each repeated ``--repeat`` times (min and median reported), with the true state
in the loop (physics and control only) and with the paper's pure vision in the loop (simulated
camera at 30 Hz, 36 pad features, 2 px noise, the planar estimators on every frame):

- the default Fig. 4 scenario (30 s limit, ends at touchdown near 22.7 s);
- a full 30 s of simulated flight (the descent starts after the time limit, so no touchdown).

Then lockstep ensembles (:func:`vislog.sim.ensemble.run_ensemble`, vision in the loop):
``--seeds`` full Fig. 4 landings, and ``--short-seeds`` flights cut at ``--short-duration``
seconds. Prints wall and CPU time (``time.process_time``: less sensitive to other processes on
a shared machine) and the real-time factor (simulated seconds per wall / CPU second); for an
ensemble the aggregate over all its flights. ``--profile`` prints the cProfile breakdown of one
vision flight instead. ``--only imu`` flies the Fig. 4 landing with the ``imu`` observer, its
attitude from the complementary filter (``imu_attitude = "filter"``) and from the ideal AHRS,
interleaved, and prints the filter's cost as a ratio of the two in the same run. ``--only
kalman`` likewise flies the ``kalman`` observer with ``kalman_attitude = "vision"``,
``"model"`` and ``"model"`` with ``kalman_position = "model"`` (the filters on the commanded
moments and thrust) and prints their cost against ``vision``.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import statistics
import time
from dataclasses import replace

from vislog.sim import Scenario, TruthObserver, run_closed_loop
from vislog.sim.closed_loop import SimResult
from vislog.sim.observers import build_observer


def _sim_s(res: SimResult) -> float:
    return res.touchdown.time_s if res.touchdown is not None else res.scenario.duration_s


def _observer(scenario: Scenario, vision: bool):  # type: ignore[no-untyped-def]
    # The command's default flow noise: noise_px read in px/s (docs/simulation-vision.md).
    if not vision:
        return TruthObserver()
    return build_observer("vision", scenario, seed=0, flow_noise_pxps=scenario.noise_px).observer


def _report(label: str, sim_s: float, walls: list[float], cpus: list[float], extra: str) -> None:
    w_min, w_med = min(walls), statistics.median(walls)
    c_min, c_med = min(cpus), statistics.median(cpus)
    print(
        f"{label}: {sim_s:.1f} s simulated; wall min {w_min:.2f} s / median {w_med:.2f} s "
        f"-> {sim_s / w_min:.1f}x / {sim_s / w_med:.1f}x real time; CPU min {c_min:.2f} s / "
        f"median {c_med:.2f} s -> {sim_s / c_min:.1f}x / {sim_s / c_med:.1f}x; {extra}"
    )


def _single(scenario: Scenario, repeat: int, vision: bool, label: str) -> None:
    walls, cpus = [], []
    res = None
    for _ in range(repeat):
        observer = _observer(scenario, vision)
        t0, c0 = time.perf_counter(), time.process_time()
        res = run_closed_loop(scenario, observer)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    assert res is not None
    outcome = res.outcome + (f" (success={res.success})" if res.touchdown is not None else "")
    _report(label, _sim_s(res), walls, cpus, outcome)


def _ensemble(scenario: Scenario, n: int, repeat: int, label: str) -> None:
    from vislog.sim.ensemble import run_ensemble

    walls, cpus = [], []
    sim_s = 0.0
    ok = 0
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = run_ensemble(scenario, range(n))
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
        sim_s = sum(_sim_s(r) for r, _ in out)
        ok = sum(r.success for r, _ in out)
    _report(label, sim_s, walls, cpus, f"{n} flights, {ok} successful landings")


def _imu_pair(repeat: int) -> None:
    """The ``imu`` observer's Fig. 4 landing, attitude filter against ideal AHRS, interleaved."""
    walls: dict[str, list[float]] = {"ideal": [], "filter": []}
    cpus: dict[str, list[float]] = {"ideal": [], "filter": []}
    sims: dict[str, SimResult] = {}
    for _ in range(repeat):
        for mode in ("ideal", "filter"):
            sc = replace(Scenario(), imu_attitude=mode)
            observer = build_observer("imu", sc, seed=0, flow_noise_pxps=sc.noise_px).observer
            t0, c0 = time.perf_counter(), time.process_time()
            sims[mode] = run_closed_loop(sc, observer)
            walls[mode].append(time.perf_counter() - t0)
            cpus[mode].append(time.process_time() - c0)
    for mode in ("ideal", "filter"):
        res = sims[mode]
        _report(f"imu observer, imu_attitude={mode:6s} | fig4 landing", _sim_s(res), walls[mode],
                cpus[mode], f"{res.outcome} (success={res.success})")  # fmt: skip
    ratio = statistics.median(cpus["filter"]) / statistics.median(cpus["ideal"])
    print(f"imu observer: filter / ideal CPU time (medians, same run) {ratio:.2f}x")


def _kalman_modes(repeat: int) -> None:
    """The ``kalman`` observer's Fig. 4 landing with each frame's attitude, with the attitude
    filter on the commanded moments, and with the commanded thrust in the position filter too,
    interleaved; the filters' cost as ratios of CPU medians in the same run."""
    modes = {
        "vision": {},
        "model": {"kalman_attitude": "model"},
        "model+position": {"kalman_attitude": "model", "kalman_position": "model"},
    }
    walls: dict[str, list[float]] = {m: [] for m in modes}
    cpus: dict[str, list[float]] = {m: [] for m in modes}
    sims: dict[str, SimResult] = {}
    for _ in range(repeat):
        for mode, keys in modes.items():
            sc = replace(Scenario(), **keys)  # type: ignore[arg-type]
            observer = build_observer("kalman", sc, seed=0, flow_noise_pxps=sc.noise_px).observer
            t0, c0 = time.perf_counter(), time.process_time()
            sims[mode] = run_closed_loop(sc, observer)
            walls[mode].append(time.perf_counter() - t0)
            cpus[mode].append(time.process_time() - c0)
    for mode in modes:
        res = sims[mode]
        _report(f"kalman observer, {mode:14s} | fig4 landing", _sim_s(res), walls[mode],
                cpus[mode], f"{res.outcome} (success={res.success})")  # fmt: skip
    base = statistics.median(cpus["vision"])
    for mode in ("model", "model+position"):
        ratio = statistics.median(cpus[mode]) / base
        print(f"kalman observer: {mode} / vision CPU time (medians, same run) {ratio:.2f}x")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per case")
    parser.add_argument("--seeds", type=int, default=20, help="flights of the full ensemble")
    parser.add_argument("--short-seeds", type=int, default=200, help="flights, short ensemble")
    parser.add_argument("--short-duration", type=float, default=3.0, help="short flights, s")
    parser.add_argument(
        "--only", choices=["single", "ensemble", "imu", "kalman"], help="run one part"
    )
    parser.add_argument("--profile", action="store_true", help="cProfile one vision flight")
    args = parser.parse_args()
    base = Scenario()
    if args.profile:
        observer = _observer(base, True)
        prof = cProfile.Profile()
        prof.enable()
        run_closed_loop(base, observer)
        prof.disable()
        pstats.Stats(prof).sort_stats("cumulative").print_stats(40)
        return
    if args.only in (None, "imu"):
        _imu_pair(args.repeat)
    if args.only in (None, "kalman"):
        _kalman_modes(args.repeat)
    if args.only in (None, "single"):
        cases = {
            "fig4 landing (1 kHz physics, 100 Hz control)": base,
            "30 s flight, no touchdown": replace(base, hover_until_s=40.0),
        }
        for vision in (False, True):
            for name, scenario in cases.items():
                loop = "vision in the loop" if vision else "true state"
                _single(scenario, args.repeat, vision, f"{loop:18s} | {name}")
    if args.only in (None, "ensemble"):
        # run_ensemble takes the scenario as `vislog simulate` resolves it: flow noise in px/s
        # equal to noise_px.
        fig4 = replace(base, flow_noise_pxps=base.noise_px)
        ens_repeat = max(1, args.repeat // 2)
        _ensemble(fig4, args.seeds, ens_repeat, f"ensemble of {args.seeds} fig4 landings")
        short = replace(fig4, duration_s=args.short_duration)
        _ensemble(
            short,
            args.short_seeds,
            ens_repeat,
            f"ensemble of {args.short_seeds} flights of {args.short_duration:g} s",
        )


if __name__ == "__main__":
    main()
