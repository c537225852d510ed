"""The work unit of a campaign: a chunk of runs of one condition, flown by :func:`run_chunk`.

Every run is built exactly as ``vislog simulate`` builds its flight (the scenario through
:func:`vislog.sim.overrides.scenario_with_overrides`, the observer through
:func:`vislog.sim.observers.build_observer` on the default pad, the closed loop, then
:func:`vislog.sim.flight_stats.flight_summary`), so a row equals what ``vislog simulate --seed K``
with the same settings writes to ``summary.json``. A chunk's static-pad runs fly as one
ensemble (:func:`vislog.sim.ensemble.run_lockstep`: one process, compiled RK4), bit-identical to
single runs;
ship-deck runs fly through the deck loop, as ``vislog simulate --deck-sea-state N`` does
(:mod:`vislog.sim.landing`).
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
#: Extra columns of ``runs.csv`` when the campaign lands on a ship deck (a scenario ``[deck]``
#: table or ``deck_sea_state``; ``vislog simulate --deck-sea-state``): ``summary.json``'s
#: ``deck.sea_state`` and ``deck.descent_start_s`` (s), the deck-relative touchdown
#: (``touchdown.position_on_pad_m`` split into x, y, deck frame, m; ``speed_toward_deck_mps``;
#: ``tilt_relative_deck_deg``) and the deck's own motion at contact (``touchdown.deck``:
#: ``heave_rate_mps``, NED down positive; ``roll_deg``, ``pitch_deg``, ``tilt_deg``).
DECK_COLUMNS = (
    "deck_sea_state",
    "descent_start_s",
    "position_on_pad_x_m",
    "position_on_pad_y_m",
    "speed_toward_deck_mps",
    "tilt_relative_deck_deg",
    "deck_heave_rate_mps",
    "deck_roll_deg",
    "deck_pitch_deg",
    "deck_tilt_deg",
)


#: Extra columns of ``runs.csv`` when a run of the campaign sets a flight condition (its
#: scenario file or a ``--set``; ``docs/simulation.md`` §9): ``summary.json``'s
#: ``simulation`` values of these keys (the scenario keys ``vislog.sim.scenario.CONDITION_KEYS``,
#: spelled out here so that the command line does not load the simulator to list them).
CONDITION_COLUMNS = (
    "wind_speed_mps",
    "wind_from_deg",
    "turbulence",
    "gust_mps",
    "gust_start_s",
    "gust_length_m",
    "ground_effect",
    "camera_latency_s",
    "exposure_s",
    "servo_tau_s",
    "servo_speed_s_per_60deg",
    "rotor_thrust_tau_s",
    "flapping_tau_s",
    "imu_rate_hz",
    "gyro_noise_rad_s_rthz",
    "gyro_bias_rw_rad_s2_rthz",
    "accel_noise_mps2_rthz",
    "accel_bias_rw_mps3_rthz",
    "imu_attitude",
    "kalman_attitude",
    "kalman_position",
    "ahrs_tilt_kp_per_s",
    "ahrs_tilt_ki_per_s2",
    "ahrs_heading_kp_per_s",
    "ahrs_heading_ki_per_s2",
    "attitude_gains",
    "attitude_wn_radps",
    "attitude_wn_yaw_radps",
    "attitude_zeta",
    "attitude_phase_margin_deg",
)


#: Extra columns of ``runs.csv`` after the :data:`CONDITION_COLUMNS` (with them): the attitude
#: gains the flight flew, ``summary.json``'s ``simulation.attitude_design`` (from
#: :func:`vislog.sim.attitude_design.attitude_design`) under its own names with the prefix
#: ``attitude_flown_``: ``wn_roll_pitch_radps``, ``wn_yaw_radps`` (rad/s), ``zeta``, and the
#: linearised roll loop's ``roll_phase_margin_deg`` (deg) at ``roll_crossover_radps`` (rad/s).
#: With ``attitude_gains = "lag_aware"`` the roll/pitch bandwidth is the designed one, not
#: the scenario's ``attitude_wn_radps`` (its upper bound).
FLOWN_GAIN_COLUMNS = (
    "attitude_flown_wn_roll_pitch_radps",
    "attitude_flown_wn_yaw_radps",
    "attitude_flown_zeta",
    "attitude_flown_roll_phase_margin_deg",
    "attitude_flown_roll_crossover_radps",
)
_FLOWN_PREFIX = "attitude_flown_"


def has_conditions(specs: list[RunSpec]) -> bool:
    """Whether any run sets a flight condition (the :data:`CONDITION_COLUMNS`)."""
    return any(k in s.scenario for s in specs for k in CONDITION_COLUMNS)


def has_deck(specs: list[RunSpec]) -> bool:
    """Whether any run sets a ship deck (``[deck]`` or ``deck_sea_state``: the deck columns)."""
    return any("deck" in s.scenario or "deck_sea_state" in s.scenario for s in specs)


#: Settings columns of ``runs.csv`` after the ``--set`` keys (unless one is a ``--set`` key):
#: ``vision`` (``summary.json``'s ``simulation.vision``, ``points`` or ``images``).
SETTING_COLUMNS = ("vision",)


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
        "vision": str(summary["simulation"].get("vision", "points")),
    }
    for key in ("time_s", "horizontal_error_m", "vertical_speed_mps", "tilt_deg"):
        row[key] = float(td[key]) if td is not None else nan
    row["position_x_m"], row["position_y_m"], row["position_z_m"] = (float(v) for v in pos)
    row["reason"] = str(td["reason"]) if td is not None else ""
    row["outcome"] = str(summary["outcome"])
    row["n_frames"] = int(summary["n_frames"])
    for key in ("position_rms_m", "velocity_rms_mps", "attitude_rms_deg"):
        row[key] = float(err[key])
    row.update(deck_row(summary))
    sim = summary["simulation"]
    row.update({k: sim[k] for k in CONDITION_COLUMNS if k in sim})
    design = sim.get("attitude_design") or {}
    for col in FLOWN_GAIN_COLUMNS:
        value = design.get(col.removeprefix(_FLOWN_PREFIX))
        row[col] = float(value) if value is not None else nan
    return row


def deck_row(summary: dict[str, Any]) -> dict[str, Any]:
    """The :data:`DECK_COLUMNS` of one run from its ``summary.json`` dict.

    ``deck_sea_state`` is 0 on the static pad (no ``deck`` key in the summary); the other
    columns are NaN without a deck or without a touchdown.
    """
    nan = math.nan
    deck = summary.get("deck")
    td = summary["touchdown"] if deck is not None else None
    contact = (td or {}).get("deck") or {}
    start = deck.get("descent_start_s") if deck is not None else None
    on_pad = td["position_on_pad_m"] if td is not None else [nan, nan]
    return {
        "deck_sea_state": int(deck["sea_state"]) if deck is not None else 0,
        "descent_start_s": float(start) if start is not None else nan,
        "position_on_pad_x_m": float(on_pad[0]),
        "position_on_pad_y_m": float(on_pad[1]),
        "speed_toward_deck_mps": float(td["speed_toward_deck_mps"]) if td is not None else nan,
        "tilt_relative_deck_deg": float(td["tilt_relative_deck_deg"]) if td is not None else nan,
        "deck_heave_rate_mps": float(contact.get("heave_rate_mps", nan)),
        "deck_roll_deg": float(contact.get("roll_deg", nan)),
        "deck_pitch_deg": float(contact.get("pitch_deg", nan)),
        "deck_tilt_deg": float(contact.get("tilt_deg", nan)),
    }


def flight(
    spec: RunSpec, reference: Any = None, pad: Any = None, images: Any = None
) -> tuple[Any, Any]:
    """The scenario and observer setup of one run, built as ``vislog simulate`` builds them.

    ``reference`` / ``pad``: those of another run of the same condition (the reference image
    depends on the scenario, not on the seed), shared so that an ensemble builds it once; ``None`` builds them as a single run does. ``images``: the image-based
    camera factory that ``vision = "images"`` runs need (a
    :data:`~vislog.sim.camera_sim.MeasurementSourceFactory`, from
    :mod:`vislog.campaign.chunks`: this module imports no OpenCV), shared by a chunk's runs so
    that they share its renderer.
    """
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
        pad=default_pad() if pad is None else pad,
        reference=reference,
        measurement_source=images if scenario.vision == "images" else None,
    )
    return scenario, setup


def run_one(spec: RunSpec, images: Any = None) -> dict[str, Any]:
    """Fly one run alone and return its ``summary.json`` dict (as ``vislog simulate`` does);
    ``images`` as :func:`flight`'s."""
    from vislog.sim.landing import fly_landing, landing_summary

    scenario, setup = flight(spec, images=images)
    result, deck_run = fly_landing(scenario, setup.observer)
    return landing_summary(result, setup, kind=spec.observer, seed=scenario.seed, deck_run=deck_run)


def run_summaries(specs: list[RunSpec], images: Any = None) -> list[dict[str, Any]]:
    """Fly a chunk of runs of one condition; their ``summary.json`` dicts, in order.

    Static-pad runs fly as one ensemble (:func:`vislog.sim.ensemble.run_lockstep`, their
    vision observers sharing one reference, the RK4 compiled once for all);
    each result is bit-identical to the run flown alone. Runs on a moving deck fly one by one
    through the deck loop (:func:`vislog.sim.landing.fly_landing`). ``images`` as
    :func:`flight`'s.
    """
    from vislog.sim.ensemble import run_lockstep
    from vislog.sim.landing import fly_landing, landing_deck, landing_summary

    out: list[dict[str, Any] | None] = [None] * len(specs)
    flights: list[tuple[int, Any, Any]] = []
    reference = pad = None
    for i, spec in enumerate(specs):
        scenario, setup = flight(spec, reference, pad, images)
        if landing_deck(scenario) is not None:
            result, deck_run = fly_landing(scenario, setup.observer)
            out[i] = landing_summary(
                result, setup, kind=spec.observer, seed=scenario.seed, deck_run=deck_run
            )
            continue
        reference, pad = setup.reference, setup.pad
        flights.append((i, scenario, setup))
    results = run_lockstep([(sc, setup.observer) for _, sc, setup in flights])
    for (i, scenario, setup), result in zip(flights, results, strict=True):
        out[i] = landing_summary(
            result, setup, kind=specs[i].observer, seed=scenario.seed, deck_run=None
        )
    return [s for s in out if s is not None]


def run_chunk(specs: list[RunSpec], images: Any = None) -> list[tuple[str, dict[str, Any]]]:
    """Fly a chunk of runs (one condition, :func:`run_summaries`); ``(run_hash, row)`` per run.

    Rows hold ``seed``, ``noise_px``, the condition's ``--set`` values,
    :data:`SETTING_COLUMNS`, :data:`RESULT_COLUMNS`, :data:`DECK_COLUMNS`,
    :data:`CONDITION_COLUMNS` (those not already a ``--set`` key) and
    :data:`FLOWN_GAIN_COLUMNS`. ``images`` as :func:`flight`'s
    (:func:`vislog.campaign.chunks.run_chunk` passes one).
    """
    out = []
    for spec, summary in zip(specs, run_summaries(specs, images), strict=True):
        row = row_from_summary(summary)
        res = {k: row[k] for k in ("seed", "noise_px")}
        res.update(spec.params)
        cols = (
            *SETTING_COLUMNS, *RESULT_COLUMNS, *DECK_COLUMNS, *CONDITION_COLUMNS,
            *FLOWN_GAIN_COLUMNS,
        )  # fmt: skip
        res.update({k: row[k] for k in cols if k not in res})
        out.append((spec.run_hash, res))
    return out
