"""``vislog simulate``: a closed-loop vision-guided landing (paper Fig. 4) and its synthetic log.

Only typer is imported at module level; numpy, the simulator, mcap and OpenCV are imported in
the command body so that ``vislog --help`` stays fast.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from vislog.cli._common import (
    echo_err,
    error_gate,
    output_format,
    output_option,
    stderr_is_terminal,
)

if TYPE_CHECKING:
    from vislog.sim.closed_loop import SimResult
    from vislog.sim.observers import Observer, VisionSetup
    from vislog.sim.scenario import Scenario

OBSERVERS = ("vision", "truth", "imu", "kalman")
PADS = ("default", "h")
VISION = ("points", "images")

HELP = """Simulate a vision-guided helicopter landing and write its log with ground truth.

The helicopter starts 7 m above and (2, 1) m off the pad, approaches the hover point 2 m above
the pad, hovers, then descends at 0.4 m/s until the landing gear touches (Shakernia et al.,
CDC 1999, Fig. 4). A simulated 640x480, f = 400 px camera at 30 Hz sees a 36-corner pad (an
"H" plus texture corners) with Gaussian pixel noise (--noise-px) and image-velocity noise
(--flow-noise); the observer (--observer) turns each frame into the state estimate the
controller uses:

\b
  vision  the paper's planar estimators only (pose from the reference homography, velocities
          from the differential estimate) [default]
  truth   the true state (the camera is still simulated, for the log)
  imu     attitude and rates from a simulated IMU, position and velocity from vision
  kalman  a Kalman filter fusing the vision pose and velocity estimates; its attitude and
          rates are each frame's, or with kalman_attitude = "model" in the scenario filtered
          on the commanded moments (docs/simulation.md section 9)

What the camera measures (--vision, or vision = "images" in the scenario):

\b
  points  the pad's features projected from the true state, plus the noise [default]
  images  each frame rendered from the true state (the pad's texture, or a board's
          markers) and its features found by the front end of `vislog track` (KLT
          against the reference image, or the marker detector), plus the noise

SCENARIO is an optional TOML file with any keys of the scenario (docs/simulation.md), e.g.
noise_px = 1.0 or start_offset_m = [2.0, 1.0, -5.0]; options given here override it. A seed
gives the same run every time. A one-line verdict goes to stderr; the exit code is 0 whether or
not the landing succeeded (see summary.json), 1 for bad input, 2 for bad options.

Examples:

\b
  vislog simulate -o landing.mcap --seed 0
  vislog simulate -o run.mcap --csv-dir run/ --noise-px 4 --observer kalman
  printf 'kalman_attitude = "model"\n' > model.toml
  vislog simulate model.toml -o model.mcap --observer kalman
  vislog simulate scenarios/noisy_4px.toml -o run.mcap --video run.mp4
  vislog simulate -o short.mcap --seed 1 --csv-dir short/ \\
      --duration 12 --camera-hz 15
  vislog simulate -o images.mcap --vision images --csv-dir images/
  vislog pad pad.pdf --dictionary DICT_APRILTAG_36h11 --size-m 3
  vislog simulate -o board.mcap --pad pad.yaml --video board.mp4
  vislog simulate -o real.mcap --duration 6 --video real.mp4 \\
      --camera-effects 'exposure_s=0.01,full_well_e=5000,read_noise_dn=2,jpeg_quality=80'
  vislog simulate scenarios/ship_deck.toml -o deck.mcap --csv-dir deck/ --deck-sea-state 4

Files written: OUT (-o, an MCAP log: tracks, calibration, reference and its PNG, truth, the
in-loop estimates, controls and the summary); with --csv-dir DIR: DIR/truth.csv (true pose and
body velocities per frame), DIR/tracks.csv, DIR/camera.yaml, DIR/reference.yaml and
DIR/reference.png, DIR/estimates.csv (what the controller used: the --observer's state per frame,
truth.csv's columns plus valid; compare it with truth.csv), DIR/vision_estimates.csv (with the
vision-based observers: the planar estimator's own table, the columns of `vislog estimate`, i.e.
statuses and diagnostics too) and DIR/summary.json (outcome, touchdown, errors); with --video
FILE.mp4: the video and FILE_reference.png.

With --csv-dir DIR, the flight can be re-estimated offline:

\b
  vislog estimate DIR/tracks.csv --calib DIR/camera.yaml --reference DIR/reference.yaml
"""


def _scenario_data(path: Path | None) -> dict[str, Any] | None:
    """The top-level keys of the scenario TOML file (``None`` without a file)."""
    if path is None:
        return None
    import tomllib

    from vislog.errors import ConfigError

    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"{path}: scenario file not found; check the path") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a directory; give a scenario .toml file") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read scenario file ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc}); fix the file") from None


def _scenario(path: Path | None) -> tuple[Any, set[str]]:
    """The scenario (defaults or TOML) and the keys the TOML file set."""
    from vislog.sim.scenario import Scenario, scenario_from_mapping

    data = _scenario_data(path)
    if data is None:
        return Scenario(), set()
    return scenario_from_mapping(data, source=str(path)), set(data)


def run_simulate(
    scenario_path: Path | None,
    out: str,
    *,
    seed: int | None = None,
    noise_px: float | None = None,
    flow_noise: float | None = None,
    csv_dir: Path | None = None,
    duration: float | None = None,
    observer: str = "vision",
    camera_hz: float | None = None,
    feature_dropout: float = 0.0,
    video: Path | None = None,
    pad_name: str = "default",
    deck_sea_state: int | None = None,
    camera_effects: str | None = None,
    vision: str | None = None,
) -> int:
    """Fly one closed-loop landing and write its log (the body of ``vislog simulate``).

    Parameters
    ----------
    scenario_path : Path or None
        Scenario TOML; ``None`` flies the paper's Fig. 4 defaults.
    out : str
        Output MCAP log, ``"-"`` for stdout (required: ``""`` is a usage error).
    seed, noise_px, flow_noise, duration, camera_hz : optional
        Override the scenario's values (``None`` keeps them); units as in ``docs/cli.md``.
    csv_dir, video : Path or None
        Also write the CSV folder / the rendered camera video.
    observer : {"vision", "truth", "imu", "kalman"}
        State source of the controller (:data:`vislog.sim.observers.OBSERVER_KINDS`).
    feature_dropout : float
        Probability a feature is missing per frame.
    pad_name : str
        The landing pad: ``"default"``, ``"h"``, or a board reference ``.yaml`` (``board:``,
        e.g. from ``vislog pad``): the camera sees its marker corners (ids ``4 * marker_id +
        corner``), the log's reference is the file's (through the simulated camera) and
        ``video`` renders the markers.
    deck_sea_state : int or None
        Land on a moving ship deck at this WMO sea state (0..6; 0 is the static pad); ``None``
        keeps the scenario's ``[deck]`` setting.
    camera_effects : str or None
        ``video``'s camera effects, ``"KEY=VALUE,..."``
        (:func:`vislog.io.outputs.degradations.parse_degradations`); None: the default 0.7 px
        blur and 2 grey levels of noise.

    vision : {"points", "images"} or None
        What the camera measures (``Scenario.vision``); ``None`` keeps the scenario's.

    Returns
    -------
    int
        The exit code, 0 (a failed landing is a result, not an error). Bad options raise
        :class:`vislog.errors.UsageError`, a bad scenario :class:`vislog.errors.ConfigError`.
    """
    from vislog.sim.observers import build_observer, camera_config_from_scenario
    from vislog.sim.pad import board_pad, default_pad, h_pattern_pad

    _check_options(
        out=out, noise_px=noise_px, flow_noise=flow_noise, duration=duration, observer=observer,
        camera_hz=camera_hz, feature_dropout=feature_dropout, video=video, pad_name=pad_name,
        vision=vision,
    )  # fmt: skip
    _check_outputs(out, csv_dir, video)
    effects = _camera_effects(camera_effects, video)
    scenario, flow = _scenario_with_overrides(
        scenario_path, seed=seed, noise_px=noise_px, flow_noise=flow_noise, duration=duration,
        camera_hz=camera_hz,
    )  # fmt: skip
    scenario = _with_deck(scenario, deck_sea_state)
    if vision is not None:
        scenario = dataclasses.replace(scenario, vision=vision)
    board = reference = None
    if pad_name in PADS:
        pad = default_pad() if pad_name == "default" else h_pattern_pad()
    else:
        camera = camera_config_from_scenario(scenario).camera
        board, reference = _board_reference(Path(pad_name), camera)
        pad = board_pad(board)
    setup = build_observer(
        observer,
        scenario,
        seed=scenario.seed,
        flow_noise_pxps=flow,
        feature_dropout_prob=feature_dropout,
        pad=pad,
        reference=reference,
        measurement_source=_measurement_source(scenario, board),
    )
    result, deck_run = _fly(scenario, setup.observer)
    summary = _write_outputs(
        result, setup, scenario=scenario, observer=observer, out=out, csv_dir=csv_dir, video=video,
        board=board, deck_run=deck_run, effects=effects,
    )  # fmt: skip
    echo_err(_verdict(summary, out, csv_dir, video))
    return 0


def _camera_effects(text: str | None, video: Path | None) -> Any:
    """``--camera-effects`` parsed (None without it); a usage error without ``--video``."""
    if text is None:
        return None
    from vislog.errors import UsageError

    if video is None:
        raise UsageError("--camera-effects applies to the rendered video: add --video FILE.mp4")
    from vislog.errors import ConfigError
    from vislog.io.outputs.degradations import parse_degradations

    try:
        return parse_degradations(text)
    except ConfigError as err:
        raise UsageError(f"--camera-effects: {err}") from None


def _check_outputs(out: str, csv_dir: Path | None, video: Path | None) -> None:
    """Raise the :class:`vislog.errors.OutputError` a bad output path would meet, before the
    flight (so that a bad ``--csv-dir`` does not leave the log written)."""
    from vislog.io.atomic import check_output_file, ensure_directory

    check_output_file(out, option="-o")
    if video is not None:
        check_output_file(video, option="--video")
    if csv_dir is not None:
        ensure_directory(csv_dir, option="--csv-dir", create=False)


def _check_options(
    *,
    out: str,
    noise_px: float | None,
    flow_noise: float | None,
    duration: float | None,
    observer: str,
    camera_hz: float | None,
    feature_dropout: float,
    video: Path | None,
    pad_name: str,
    vision: str | None = None,
) -> None:
    """Raise :class:`vislog.errors.UsageError` for the first bad option (before any work)."""
    from vislog.errors import UsageError

    if observer not in OBSERVERS:
        raise UsageError(f"--observer must be one of {', '.join(OBSERVERS)}, got {observer!r}")
    if vision is not None and vision not in VISION:
        raise UsageError(f"--vision must be one of {', '.join(VISION)}, got {vision!r}")
    for name, value, lo in (
        ("--noise-px", noise_px, 0.0),
        ("--flow-noise", flow_noise, 0.0),
        ("--duration", duration, None),
        ("--camera-hz", camera_hz, None),
    ):
        if value is None:
            continue
        if not math.isfinite(value) or (value < lo if lo is not None else value <= 0):
            bound = ">= 0" if lo is not None else "> 0"
            raise UsageError(f"{name} must be a finite number {bound}, got {value}")
    if pad_name not in PADS and Path(pad_name).suffix.lower() not in (".yaml", ".yml"):
        raise UsageError(
            f"--pad must be one of {', '.join(PADS)} or a board .yaml file, got {pad_name!r}"
        )
    if not 0.0 <= feature_dropout < 1.0:
        raise UsageError(f"--feature-dropout must be in [0, 1), got {feature_dropout}")
    if video is not None and video.suffix.lower() != ".mp4":
        raise UsageError(f"--video must name an .mp4 file, got {video}")
    if not out:
        raise UsageError("give the output log with -o/--out, e.g. -o landing.mcap (see --help)")
    if out != "-" and Path(out).is_dir():
        raise UsageError(f"-o/--out {out} is a directory; give a file name such as landing.mcap")
    output_format(out, None, {".mcap": "mcap"}, default="mcap")  # another extension: exit 2


def _measurement_source(scenario: Scenario, board: Any) -> Any:
    """The image-based camera of ``vision = "images"`` (rendering ``board``'s markers when
    given), ``None`` for points."""
    if scenario.vision != "images":
        return None
    from vislog.video.sim_camera import image_measurement_source

    return image_measurement_source(board=board)


def _board_reference(path: Path, camera: Any) -> tuple[Any, Any]:
    """The board of ``--pad board.yaml`` and its reference with ``camera``'s pixels.

    Raises :class:`vislog.errors.ConfigError` for a missing or bad file, or a reference with no
    ``board:`` key, or a camera mount that is not the simulator's (straight down)."""
    import numpy as np

    from vislog.errors import ConfigError
    from vislog.geometry.frames import R_B_C_DOWN
    from vislog.io.config.reference import load_reference

    ref = load_reference(path)
    if ref.board is None:
        raise ConfigError(
            f"--pad {path}: not a board reference (it has no board: key); give a board YAML "
            "such as the one vislog pad writes beside the pad"
        )
    if not (np.allclose(ref.R_b_c, R_B_C_DOWN) and np.allclose(ref.p_b_c, 0.0)):
        raise ConfigError(
            f"--pad {path}: the simulated camera looks straight down from the body origin; "
            "remove mount / camera_mount from the file"
        )
    return ref.board, ref.with_pixels(camera)


def _scenario_with_overrides(
    scenario_path: Path | None,
    *,
    seed: int | None,
    noise_px: float | None,
    flow_noise: float | None,
    duration: float | None,
    camera_hz: float | None,
) -> tuple[Scenario, float]:
    """The scenario with the command's overrides, and its image-velocity noise (px/s)."""
    from vislog.sim.overrides import scenario_with_overrides

    return scenario_with_overrides(
        _scenario_data(scenario_path), source=str(scenario_path), seed=seed, noise_px=noise_px,
        flow_noise=flow_noise, duration=duration, camera_hz=camera_hz,
    )  # fmt: skip


def _fly(scenario: Scenario, observer: Observer) -> tuple[SimResult, Any]:
    """Fly the landing (:func:`vislog.sim.landing.fly_landing`: static pad or ship deck), with a
    progress bar when stderr is a terminal; the result and the deck run (``None``: no deck)."""
    from vislog.sim.landing import fly_landing

    if not stderr_is_terminal():
        return fly_landing(scenario, observer)
    from rich.console import Console
    from rich.progress import Progress

    with Progress(console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task("simulating", total=1.0)
        return fly_landing(scenario, observer, progress=lambda f: bar.update(task, completed=f))


def _with_deck(scenario: Scenario, sea_state: int | None) -> Scenario:
    """``scenario`` with ``--deck-sea-state`` applied (``None`` keeps the TOML's)."""
    from vislog.errors import UsageError
    from vislog.sim.landing import with_deck_sea_state

    try:
        return with_deck_sea_state(scenario, sea_state)
    except ValueError as exc:
        raise UsageError(f"--deck-sea-state {exc}") from None


def _write_outputs(
    result: SimResult,
    setup: VisionSetup,
    *,
    scenario: Scenario,
    observer: str,
    out: str,
    csv_dir: Path | None,
    video: Path | None,
    board: Any = None,
    deck_run: Any = None,
    effects: Any = None,
) -> dict[str, Any]:
    """Write the MCAP log (and the CSV folder, the video); return the flight summary.

    ``board`` (a :class:`vislog.geometry.board.Board`) renders its markers as the pad;
    ``effects`` (:class:`vislog.io.outputs.degradations.Degradations`) are the video's camera
    effects."""
    import numpy as np

    from vislog.errors import UsageError
    from vislog.io.outputs.simulation import (
        CameraRenderer,
        board_texture,
        reference_png,
        write_csv_dir,
        write_sim_mcap,
        write_video,
    )
    from vislog.sim.camera_sim import tracklog_from_frames
    from vislog.sim.flight_stats import shadow_frames
    from vislog.sim.landing import landing_summary

    if setup.vision is not None:
        tracks = setup.vision.tracks()
        outputs = setup.vision.outputs
        vision_cols = setup.vision.estimate_columns()
    else:
        assert setup.shadow_camera is not None
        tracks = tracklog_from_frames(shadow_frames(setup.shadow_camera, result))
        outputs = None
        vision_cols = {}
    status = None
    if vision_cols:
        status = (vision_cols["frame"], vision_cols["pose_status"], vision_cols["velocity_status"])
    summary = landing_summary(result, setup, kind=observer, seed=scenario.seed, deck_run=deck_run)
    if setup.vision is not None and scenario.vision == "images":
        summary["image_tracking"] = setup.vision.camera_sim.stats()  # type: ignore[attr-defined]

    camera = setup.camera_config.camera
    # The reference image (2 m up: 5 mm per pixel) needs a 1024 px texture; video goes to 0.3 m.
    texture_px = 4096 if video is not None else 1024
    texture = None if board is None else board_texture(board, texture_px)
    renderer = CameraRenderer(camera, setup.pad, texture_px=texture_px, texture=texture)
    ref_png = reference_png(renderer, setup.reference)
    write_sim_mcap(
        out,
        result=result,
        tracks=tracks,
        camera=camera,
        reference=setup.reference,
        outputs=outputs,
        estimate_status=status,
        summary=summary,
        reference_image=ref_png,
        deck=None if deck_run is None else deck_run.deck,
    )
    if csv_dir is not None:
        if csv_dir.exists() and not csv_dir.is_dir():
            raise UsageError(f"--csv-dir {csv_dir} exists and is not a folder")
        write_csv_dir(
            csv_dir,
            result=result,
            tracks=tracks,
            camera=camera,
            reference=setup.reference,
            outputs=outputs,
            vision_columns=vision_cols,
            summary=summary,
            reference_image=ref_png,
        )
        if deck_run is not None:
            from vislog.io.outputs.simulation import write_deck_csv

            write_deck_csv(csv_dir / "deck.csv", deck_run.deck)
    if video is not None:
        from vislog.io.atomic import atomic_output

        rng = np.random.default_rng(np.random.SeedSequence([int(scenario.seed), 7]))
        write_video(
            video,
            result,
            renderer,
            R_b_c=setup.camera_config.R_b_c,
            p_b_c=setup.camera_config.p_b_c,
            rate_hz=setup.camera_config.rate_hz,
            rng=rng,
            degradations=effects,
        )
        with atomic_output(video.with_name(video.stem + "_reference.png")) as fh:
            fh.write(ref_png)
    return summary


def _verdict(summary: dict[str, Any], out: str, csv_dir: Path | None, video: Path | None) -> str:
    td = summary["touchdown"]
    err = summary["estimate_error"]
    if td is None:
        head = f"no touchdown ({summary['outcome']})"
    else:
        word = "landed" if td["success"] else "FAILED landing"
        head = (
            f"{word} at t = {td['time_s']:.2f} s: {td['horizontal_error_m']:.3f} m from the pad "
            f"centre, {td['vertical_speed_mps']:.2f} m/s down, tilt {td['tilt_deg']:.1f} deg"
        )
        if not td["success"]:
            head += f" ({td['reason']})"
    errs = (
        f"{summary['observer']} estimate RMS error {err['position_rms_m']:.3f} m, "
        f"{err['velocity_rms_mps']:.3f} m/s, {err['attitude_rms_deg']:.2f} deg"
    )
    wrote = [out if out != "-" else "stdout"]
    if csv_dir is not None:
        wrote.append(f"{csv_dir}/")
    if video is not None:
        wrote.append(str(video))
    return f"vislog simulate: {head}; {errs}; wrote {', '.join(wrote)}"


CameraEffectsOption = Annotated[
    str | None,
    typer.Option(
        "--camera-effects",
        metavar="KEY=VALUE",
        help="Camera effects of --video, comma-separated (docs/simulation.md, 'Camera "
        "effects'): exposure_s "
        "(motion blur), line_delay_s (rolling shutter), defocus_px, full_well_e (shot noise), "
        "read_noise_dn, exposure_ev, gamma, vignetting (0..1), jpeg_quality (1..100), "
        "max_blur_step_px. E.g. 'exposure_s=0.01,full_well_e=5000,read_noise_dn=2,jpeg_quality=80'.",
    ),
]

_VisionOption = Annotated[
    str | None,
    typer.Option(
        "--vision",
        metavar="|".join(VISION),
        help="What the camera measures: 'points' (projected features plus noise) or 'images' "
        "(each frame rendered and its features found by the `vislog track` front end, plus the "
        "noise; e.g. --vision images --csv-dir run/) [default: the scenario's vision, points].",
    ),
]


def register(app: typer.Typer) -> None:
    """Add the ``simulate`` command to the ``vislog`` app."""

    @app.command("simulate", help=HELP, no_args_is_help=False)
    def simulate(
        scenario: Annotated[
            Path | None,
            typer.Argument(
                metavar="SCENARIO",
                help="Scenario TOML file (optional; defaults: the paper's Fig. 4).",
            ),
        ] = None,
        out: Annotated[
            str, output_option("Output MCAP log (.mcap, or '-' for stdout). Required.")
        ] = "",
        seed: Annotated[
            int | None,
            typer.Option("--seed", metavar="N", min=0, help="Seed of all noise [default: 0]."),
        ] = None,
        noise_px: Annotated[
            float | None,
            typer.Option(
                "--noise-px", metavar="PX", help="Pixel noise std, px [default: 2, the paper's]."
            ),
        ] = None,
        flow_noise: Annotated[
            float | None,
            typer.Option(
                "--flow-noise",
                metavar="PXPS",
                help="Image-velocity noise std, px/s [default: the --noise-px value, in px/s].",
            ),
        ] = None,
        csv_dir: Annotated[
            Path | None,
            typer.Option(
                "--csv-dir",
                metavar="DIR",
                help="Also write truth.csv, tracks.csv, camera.yaml, reference.yaml (+ .png), "
                "estimates.csv (the controller's in-loop state, truth.csv's columns + valid), "
                "vision_estimates.csv (the planar estimator's rows, vislog estimate's columns) "
                "and summary.json here (created).",
            ),
        ] = None,
        duration: Annotated[
            float | None,
            typer.Option("--duration", metavar="S", help="Simulated time limit, s [default: 30]."),
        ] = None,
        observer: Annotated[
            str,
            typer.Option(
                "--observer",
                metavar="|".join(OBSERVERS),
                help="State source of the controller.",
            ),
        ] = "vision",
        camera_hz: Annotated[
            float | None,
            typer.Option(
                "--camera-hz", metavar="HZ", help="Camera (and log) rate, Hz [default: 30]."
            ),
        ] = None,
        feature_dropout: Annotated[
            float,
            typer.Option(
                "--feature-dropout", metavar="P", help="Probability a feature is missing per frame."
            ),
        ] = 0.0,
        video: Annotated[
            Path | None,
            typer.Option(
                "--video",
                metavar="FILE.mp4",
                help="Also render the camera video (.mp4, mp4v) + FILE_reference.png.",
            ),
        ] = None,
        pad: Annotated[
            str,
            typer.Option(
                "--pad",
                metavar="default|h|BOARD.yaml",
                help="Landing pad: 'default' (H + 24 texture corners), 'h' (the 12 H corners "
                "only; ill-conditioned far from the pad), or a board reference .yaml (e.g. from "
                "vislog pad): the camera sees its marker corners, --video renders the markers.",
            ),
        ] = "default",
        camera_effects: CameraEffectsOption = None,
        deck_sea_state: Annotated[
            int | None,
            typer.Option(
                "--deck-sea-state",
                metavar="N",
                help="Land on a ship deck moving in this WMO sea state, 0..6 (0: the static "
                "pad); also writes deck.csv and /vislog/deck/pose [default: the scenario's].",
            ),
        ] = None,
        vision: _VisionOption = None,
    ) -> None:
        with error_gate():
            run_simulate(
                scenario,
                out,
                seed=seed,
                noise_px=noise_px,
                flow_noise=flow_noise,
                csv_dir=csv_dir,
                duration=duration,
                observer=observer,
                camera_hz=camera_hz,
                feature_dropout=feature_dropout,
                video=video,
                pad_name=pad,
                deck_sea_state=deck_sea_state,
                camera_effects=camera_effects,
                vision=vision,
            )
