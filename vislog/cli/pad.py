"""``vislog pad OUT``: a printable fiducial pad at true size and its reference YAML.

Only typer is imported at module level; numpy, OpenCV and the page renderer are imported inside
:func:`run_pad`, so that ``vislog --help`` stays fast.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, NoReturn

import typer

from vislog.cli._common import echo_err, error_gate, output_option

__all__ = ["register", "run_charuco", "run_chessboard", "run_pad"]

HELP = """Write a printable landing pad of fiducial markers, at true physical size.

OUT ends in .pdf or .svg (vector, page exactly --size-m square) or .png (exactly the pad's
square at --dpi, with its pixels per metre recorded for printing). Beside it, the same name
with .yaml (pad.pdf -> pad.yaml) is a complete reference file (board: with every marker,
distance_m, normal_c0) that `vislog estimate ... --reference pad.yaml` takes as it is.

The page's top edge is north (+x of the pad frame), its right edge east; the pad frame's
origin is the page centre. --dictionary takes an OpenCV dictionary (DICT_*), an AprilTag 3
family (tagStandard41h12, tagStandard52h13, tagCircle21h7, tagCustom48h12, ...: the AprilTag
library's own tags) or a dictionary file of one's own (FILE.yml, OpenCV's readDictionary
format, as OpenCV's ArUco tutorial's tutorial_dict.yml; the YAML names it). --layout nested (default) puts four large markers around the centre for
altitude and small ones along the centre lines for the last metre; grid lays 4 x 4 equal
markers. --nested instead prints tags inside tags: a tagCustom48h12 tag filling the page with a
smaller one in its empty centre, and a third in that one's, one pad from 20 m to touchdown.
--chessboard COLSxROWS (inner corners, e.g. 9x6) with --square-m prints OpenCV's chessboard instead, on a
page of the size it needs (its YAML: chessboard:). --charuco SQUARESxSQUARES (squares, e.g. 5x7)
with --square-m, --marker-m and --dictionary prints OpenCV's ChArUco board (its YAML: charuco:;
--charuco-legacy for OpenCV's layout before 4.6).
docs/cli.md ("vislog pad") gives the marker sizes and the heights they serve.
Print at 100 % (no "fit to page") and check the ruler bar: its length is printed beside it.

Examples:

\b
  vislog pad pad.pdf --dictionary DICT_APRILTAG_36h11 --size-m 1.2
  vislog pad pad.svg --dictionary DICT_4X4_50 --size-m 1.0 --layout grid
  vislog pad pad.png --dictionary DICT_ARUCO_MIP_36h12 --size-m 0.6 --dpi 200
  vislog pad pad.pdf --dictionary tagStandard41h12 --size-m 1.0 --layout grid
  vislog pad pad.pdf --dictionary tutorial_dict.yml --size-m 0.6 --layout grid
  vislog pad pad.pdf --nested --size-m 1.2
  vislog pad board.pdf --chessboard 9x6 --square-m 0.04
  vislog pad charuco.pdf --charuco 5x7 --square-m 0.04 --marker-m 0.02 --dictionary DICT_6X6_250
  vislog pad -o pads/pad.pdf --dictionary DICT_4X4_50 --size-m 0.8
"""

#: Largest PNG side vislog writes, px.
MAX_PNG_PX = 30000


def run_chessboard(
    out: str, *, pattern: str, square_m: float | None, dpi: float, distance_m: float, quiet: bool
) -> int:
    """``vislog pad OUT --chessboard COLSxROWS --square-m S``: the page and its YAML."""
    import math
    import re

    from vislog.errors import UsageError
    from vislog.geometry.board import Chessboard
    from vislog.io.config.reference import chessboard_reference_yaml
    from vislog.viz.pad_page import chessboard_page

    path, suffix = _page_path(out)
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", pattern)
    if m is None or min(int(m[1]), int(m[2])) < 2:
        raise UsageError(
            f"--chessboard {pattern!r}: give the inner corners as COLSxROWS, each at least 2 "
            "(a board of 10 x 7 squares is 9x6)"
        )
    if square_m is None or not math.isfinite(square_m) or square_m <= 0:
        raise UsageError("--chessboard needs --square-m, the side of a square (m, positive)")
    for flag, value in (("--dpi", dpi), ("--distance-m", distance_m)):
        if not math.isfinite(value) or value <= 0:
            raise UsageError(f"{flag} must be a positive number, got {value:g}")
    board = Chessboard(cols=int(m[1]), rows=int(m[2]), square_m=float(square_m))
    page = chessboard_page(board)
    comment = (
        f"vislog pad {path.name}: chessboard {board.cols}x{board.rows} inner corners, "
        f"{square_m:g} m squares; print at 100 % and check the {page.ruler_mm} mm ruler"
    )
    yaml_path = _write_page(
        path, suffix, page, dpi,
        chessboard_reference_yaml(board, distance_m=distance_m, comment=comment),
    )  # fmt: skip
    if not quiet:
        echo_err(
            f"vislog pad: {path} (chessboard {board.cols}x{board.rows}, {page.size_m:g} m page, "
            f"ruler {page.ruler_mm} mm) and {yaml_path}"
        )
    return 0


def run_charuco(
    out: str,
    *,
    pattern: str,
    square_m: float | None,
    marker_m: float | None,
    dictionary: str | None,
    legacy: bool,
    dpi: float,
    distance_m: float,
    quiet: bool,
) -> int:
    """``vislog pad OUT --charuco SXxSY --square-m S --marker-m M --dictionary D``: OpenCV's
    ChArUco board (:func:`~vislog.viz.pad_page.charuco_page`) and its ``charuco:`` YAML.

    Raises
    ------
    vislog.errors.UsageError
        A malformed ``SXxSY``, a missing length or dictionary, an unknown dictionary or an
        AprilTag 3 family, a non-positive number (exit 2).
    vislog.errors.InputError
        A board that contradicts itself: a marker not smaller than its square, more markers
        than the dictionary has; a bad dictionary file (exit 1).
    """
    import math
    import re

    from vislog.errors import InputError, UsageError
    from vislog.geometry.board import Charuco, is_apriltag3
    from vislog.io.config.reference import charuco_reference_yaml
    from vislog.viz.pad_page import charuco_page

    path, suffix = _page_path(out)
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", pattern)
    if m is None or min(int(m[1]), int(m[2])) < 2:
        raise UsageError(
            f"--charuco {pattern!r}: give the squares as SQUARES_XxSQUARES_Y, each at least 2 "
            "(OpenCV's tutorial board is 5x7)"
        )

    def length(flag: str, value: float | None) -> float:
        if value is None or not math.isfinite(value) or value <= 0:
            raise UsageError(f"--charuco needs {flag}, a positive length in m")
        return float(value)

    square, marker = length("--square-m", square_m), length("--marker-m", marker_m)
    if dictionary is None:
        raise UsageError("--charuco needs --dictionary, the markers' OpenCV dictionary (DICT_...)")
    family = _family(dictionary)
    if is_apriltag3(family):
        raise UsageError(
            f"--dictionary {family} is an AprilTag 3 family; --charuco takes an OpenCV "
            "dictionary (DICT_...) or a dictionary file (.yml)"
        )
    for flag, value in (("--dpi", dpi), ("--distance-m", distance_m)):
        if not math.isfinite(value) or value <= 0:
            raise UsageError(f"{flag} must be a positive number, got {value:g}")
    try:
        board = Charuco(
            squares_x=int(m[1]), squares_y=int(m[2]), square_m=square, marker_m=marker,
            dictionary=family, legacy=legacy,
        )  # fmt: skip
        page = charuco_page(board)
    except ValueError as err:
        raise InputError(f"--charuco {pattern}: {err}") from None
    comment = (
        f"vislog pad {path.name}: ChArUco {board.squares_x}x{board.squares_y} squares of "
        f"{square:g} m, markers {marker:g} m of {board.dictionary}"
        f"{' (legacy layout)' if legacy else ''}; print at 100 % and check the "
        f"{page.ruler_mm} mm ruler"
    )
    yaml_path = _write_page(
        path, suffix, page, dpi,
        charuco_reference_yaml(
            board, distance_m=distance_m, comment=comment, yaml_dir=path.parent
        ),
    )  # fmt: skip
    if not quiet:
        echo_err(
            f"vislog pad: {path} (ChArUco {board.squares_x}x{board.squares_y}, "
            f"{page.size_m:g} m page, ruler {page.ruler_mm} mm) and {yaml_path}"
        )
    return 0


def _write_page(path: Path, suffix: str, page: Any, dpi: float, yaml_text: str) -> Path:
    """Write ``page`` (a :class:`~vislog.viz.pad_page.PadPage`) to ``path`` and ``yaml_text``
    beside it (``.yaml``), atomically, after checking both outputs and the PNG's size; returns
    the YAML's path."""
    from vislog.errors import UsageError
    from vislog.io.atomic import check_output_file, write_bytes_atomic, write_text_atomic
    from vislog.viz.pad_page import render_pdf, render_png, render_svg

    n_px = round(page.size_m / 0.0254 * dpi)
    if suffix == ".png" and not 16 <= n_px <= MAX_PNG_PX:
        raise UsageError(
            f"the page at --dpi {dpi:g} gives a {n_px} px PNG; choose a --dpi for 16 to "
            f"{MAX_PNG_PX} px, or write .pdf/.svg"
        )
    yaml_path = path.with_suffix(".yaml")
    for target in (path, yaml_path):
        check_output_file(target)
    if suffix == ".png":
        write_bytes_atomic(path, render_png(page, dpi))
    elif suffix == ".pdf":
        write_bytes_atomic(path, render_pdf(page))
    else:
        write_text_atomic(path, render_svg(page))
    write_text_atomic(yaml_path, yaml_text)
    return yaml_path


def run_pad(
    out: str,
    *,
    dictionary: str | None,
    size_m: float,
    layout: str = "nested",
    dpi: float = 300.0,
    distance_m: float = 2.0,
    quiet: bool = False,
    nested: bool = False,
) -> int:
    """Write the pad page ``out`` and its reference YAML beside it; returns the exit code 0.

    ``nested``: the recursive tagCustom48h12 pad (:func:`vislog.geometry.board.nested_layout`)
    instead of ``layout``; ``dictionary`` may then be None or tagCustom48h12.

    Raises
    ------
    vislog.errors.UsageError
        An unknown suffix, dictionary or layout, a family without an empty centre for
        ``nested``, no dictionary otherwise, or a non-positive size, dpi or distance (exit 2).
    vislog.errors.ConfigError, vislog.errors.InputError
        A bad dictionary file, or one with fewer markers than the layout (exit 1).
    """
    import math

    from vislog.errors import InputError, UsageError
    from vislog.geometry.board import HOLE_FAMILY, LAYOUTS, nested_layout, pad_layout
    from vislog.io.atomic import check_output_file, write_bytes_atomic, write_text_atomic
    from vislog.io.config.reference import board_reference_yaml
    from vislog.viz.pad_page import pad_page, render_pdf, render_png, render_svg

    path, suffix = _page_path(out)
    if dictionary is None and not nested:
        raise UsageError(
            "give the markers: --dictionary DICT_... (OpenCV) or an AprilTag 3 family, or --nested"
        )
    name = _family(dictionary if dictionary is not None else HOLE_FAMILY)
    if nested and name != HOLE_FAMILY:
        raise UsageError(
            f"--nested needs --dictionary {HOLE_FAMILY} (the only family with an empty centre "
            f"for a nested tag), not {name}"
        )
    if layout not in LAYOUTS:
        raise UsageError(f"--layout {layout!r}: expected one of {', '.join(LAYOUTS)}")
    for flag, value in (("--size-m", size_m), ("--dpi", dpi), ("--distance-m", distance_m)):
        if not math.isfinite(value) or value <= 0:
            raise UsageError(f"{flag} must be a positive number, got {value:g}")
    n_px = round(size_m / 0.0254 * dpi)
    if suffix == ".png" and not 16 <= n_px <= MAX_PNG_PX:
        raise UsageError(
            f"--size-m {size_m:g} at --dpi {dpi:g} gives a {n_px} px PNG; choose a --dpi for "
            f"16 to {MAX_PNG_PX} px, or write .pdf/.svg"
        )
    for target in (path, path.with_suffix(".yaml")):
        check_output_file(target)
    try:
        lay = nested_layout(size_m) if nested else pad_layout(layout, size_m, name)
    except ValueError as err:  # a dictionary file with fewer markers than the layout has
        raise InputError(
            f"--layout {layout} with --dictionary {name}: {err}; the layout needs more markers"
        ) from None
    page = pad_page(lay)
    if suffix == ".png":
        write_bytes_atomic(path, render_png(page, dpi))
    elif suffix == ".pdf":
        write_bytes_atomic(path, render_pdf(page))
    else:
        write_text_atomic(path, render_svg(page))
    yaml_path = path.with_suffix(".yaml")
    comment = (
        f"vislog pad {path.name}: {name}, {size_m:g} m, layout {'nested tags' if nested else layout}; "
        f"print at 100 % and check the {page.ruler_mm} mm ruler"
    )
    write_text_atomic(
        yaml_path,
        board_reference_yaml(
            lay.board, distance_m=distance_m, comment=comment, yaml_dir=yaml_path.parent
        ),
    )
    if not quiet:
        echo_err(
            f"vislog pad: {path} ({lay.board.marker_ids.size} markers of {name}, "
            f"{size_m:g} m square, ruler {page.ruler_mm} mm) and {yaml_path}"
        )
    return 0


def _family(dictionary: str) -> Any:
    """``--dictionary``: a dictionary file (a name ending in ``.yml``/``.yaml``, read by
    :func:`vislog.io.config.dictionary_file.read_dictionary_file`; a bad one is exit 1) or a
    marker family's name (an unknown one is a bad option value, exit 2)."""
    from vislog.errors import UsageError
    from vislog.geometry.board import marker_family
    from vislog.io.config.dictionary_file import is_dictionary_file, read_dictionary_file

    if is_dictionary_file(dictionary):
        return read_dictionary_file(dictionary)
    try:
        return marker_family(dictionary)
    except ValueError as err:
        raise UsageError(f"--dictionary: {err}") from None


def _page_path(out: str) -> tuple[Path, str]:
    """The page's path and its lower-case suffix (``.png``, ``.pdf`` or ``.svg``; else a usage
    error naming the file)."""
    from vislog.errors import UsageError
    from vislog.viz.pad_page import PAGE_FORMATS

    path = Path(out)
    suffix = path.suffix.lower()
    if suffix not in PAGE_FORMATS:
        raise UsageError(
            f"{out}: unknown output format {path.suffix or '(no suffix)'!r}; "
            f"name it .png, .pdf or .svg"
        )
    return path, suffix


def _one_output(out: str | None, output: str | None) -> str:
    """OUT given as the argument or as -o/--output/--out (the same on every command)."""
    from vislog.errors import UsageError

    if out is not None and output is not None:
        raise UsageError(f"give the page once: OUT ({out}) or -o ({output}), not both")
    if out is None and output is None:
        raise UsageError("give the page: vislog pad OUT.pdf (or -o OUT.pdf)")
    return out if out is not None else str(output)


def _missing(hint: str) -> NoReturn:
    """Raise click's missing-option error (printed as vislog's usage error, exit 2)."""
    try:  # typer vendors click (typer._click) since 0.2x; older releases use click itself
        from typer._click import exceptions as _click_errors
        from typer._click.globals import get_current_context
    except ImportError:  # pragma: no cover
        from click import exceptions as _click_errors  # type: ignore[no-redef]
        from click import get_current_context  # type: ignore[no-redef]
    raise _click_errors.MissingParameter(
        ctx=get_current_context(), param_type="option", param_hint=hint
    )


def _run_target(
    out: str,
    *,
    charuco: str | None,
    chessboard: str | None,
    square_m: float | None,
    marker_m: float | None,
    legacy: bool,
    dictionary: str | None,
    nested: bool,
    size_m: float | None,
    dpi: float,
    distance_m: float,
    quiet: bool,
) -> bool:
    """``--charuco`` or ``--chessboard`` (:func:`run_charuco`, :func:`run_chessboard`): True
    when one of them was printed, False for a pad of markers; their options checked."""
    from vislog.errors import UsageError

    if charuco is not None:
        if chessboard is not None or nested or size_m is not None:
            raise UsageError(
                "--charuco takes --square-m, --marker-m and --dictionary, not --chessboard, "
                "--nested or --size-m"
            )
        run_charuco(
            out, pattern=charuco, square_m=square_m, marker_m=marker_m, dictionary=dictionary,
            legacy=legacy, dpi=dpi, distance_m=distance_m, quiet=quiet,
        )  # fmt: skip
        return True
    if marker_m is not None or legacy:
        raise UsageError("--marker-m and --charuco-legacy go with --charuco")
    if chessboard is None:
        return False
    if dictionary is not None or nested or size_m is not None:
        raise UsageError("--chessboard takes --square-m, not --dictionary, --nested or --size-m")
    run_chessboard(
        out, pattern=chessboard, square_m=square_m, dpi=dpi, distance_m=distance_m, quiet=quiet
    )
    return True


def register(app: typer.Typer) -> None:
    """Add ``vislog pad`` to ``app``."""

    @app.command("pad", help=HELP)
    def pad_command(
        out: Annotated[
            str | None,
            typer.Argument(metavar="OUT", help="The page: OUT.pdf, OUT.svg or OUT.png."),
        ] = None,
        *,
        output: Annotated[
            str | None, output_option("The page, as OUT (give one of the two).")
        ] = None,
        dictionary: Annotated[
            str | None,
            typer.Option(
                "--dictionary",
                "--family",
                metavar="DICT",
                help="OpenCV predefined dictionary (DICT_APRILTAG_36h11, DICT_4X4_50), "
                "AprilTag 3 family (tagStandard41h12, tagCustom48h12, ...) or an OpenCV "
                "dictionary file (readDictionary's YAML), e.g. --dictionary tutorial_dict.yml.",
            ),
        ] = None,
        size_m: Annotated[
            float | None,
            typer.Option("--size-m", metavar="S", help="Side of the square pad, m."),
        ] = None,
        layout: Annotated[
            str,
            typer.Option("--layout", metavar="nested|grid", help="Marker layout."),
        ] = "nested",
        dpi: Annotated[
            float, typer.Option("--dpi", metavar="N", help="PNG resolution, dots per inch.")
        ] = 300.0,
        distance_m: Annotated[
            float,
            typer.Option(
                "--distance-m",
                metavar="D0",
                help="distance_m of the written reference (height of c0 over the pad), m.",
            ),
        ] = 2.0,
        quiet: Annotated[bool, typer.Option("--quiet", help="No summary on stderr.")] = False,
        nested: Annotated[
            bool,
            typer.Option(
                "--nested",
                help="Tags inside tags (tagCustom48h12, three sizes on one centre) instead of "
                "--layout, e.g. vislog pad pad.pdf --nested --size-m 1.2.",
            ),
        ] = False,
        chessboard: Annotated[
            str | None,
            typer.Option(
                "--chessboard",
                metavar="CORNERS",
                help="Print OpenCV's chessboard of COLSxROWS inner corners instead (with "
                "--square-m), e.g. --chessboard 9x6 --square-m 0.04.",
            ),
        ] = None,
        square_m: Annotated[
            float | None,
            typer.Option(
                "--square-m", metavar="M", help="--chessboard, --charuco: side of a square, m."
            ),
        ] = None,
        charuco: Annotated[
            str | None,
            typer.Option(
                "--charuco",
                metavar="SQUARES",
                help="Print OpenCV's ChArUco board of SQUARES_XxSQUARES_Y squares instead (with "
                "--square-m, --marker-m, --dictionary), e.g. --charuco 5x7 --square-m 0.04 "
                "--marker-m 0.02 --dictionary DICT_6X6_250.",
            ),
        ] = None,
        marker_m: Annotated[
            float | None,
            typer.Option(
                "--marker-m", metavar="M", help="--charuco: side of a marker, m (< --square-m)."
            ),
        ] = None,
        charuco_legacy: Annotated[
            bool,
            typer.Option(
                "--charuco-legacy",
                help="--charuco: OpenCV's layout before 4.6 (setLegacyPattern; it differs for "
                "an even number of rows), e.g. --charuco 5x6 ... --charuco-legacy.",
            ),
        ] = False,
    ) -> None:
        with error_gate():
            out = _one_output(out, output)
            if _run_target(
                out, charuco=charuco, chessboard=chessboard, square_m=square_m,
                marker_m=marker_m, legacy=charuco_legacy, dictionary=dictionary,
                nested=nested, size_m=size_m, dpi=dpi, distance_m=distance_m, quiet=quiet,
            ):  # fmt: skip
                return
            # as when these options were required: click's own missing-option error
            if dictionary is None and not nested:
                _missing("'--dictionary'")
            if size_m is None:
                _missing("'--size-m'")
            run_pad(
                out, dictionary=dictionary, size_m=size_m, layout=layout, dpi=dpi,
                distance_m=distance_m, quiet=quiet, nested=nested,
            )  # fmt: skip
