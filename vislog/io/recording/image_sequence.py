"""Photos and image sequences as camera input: which files, in which order, at which times.

An image input is one image file, a folder of images, or a glob pattern (``"frames/*.png"``,
quoted so that vislog expands it, not the shell). :func:`list_image_sequence` lists its frames
and their time stamps; decoding them is the front end's job
(:class:`vislog.video.image_frames.ImageSequenceFrames`).

**Which files.** A folder's files whose suffix is one of :data:`IMAGE_SUFFIXES` (any case; not
its sub-folders), or a glob's matches with such a suffix. A folder without images that holds a
``data`` folder (EuRoC/ASL ``cam0/``) is read as that ``data`` folder.

**Order.** Name order, with digit runs compared as numbers (``frame_2.png`` before
``frame_10.png``); for names of equal length (EuRoC, TUM) this is plain lexicographic order.

**Times** (``t_ns``, int64 nanoseconds), from the first of these that applies
(:attr:`ImageSequence.time_source`):

1. ``"data_csv"``: the EuRoC/ASL ``data.csv`` beside the ``data`` folder (``cam0/data.csv``;
   header ``#timestamp [ns],filename``, rows ``1403636579763555584,1403636579763555584.png``).
2. ``"names"``: every file name (without suffix) is an integer and consecutive names are at
   least 100 µs (:data:`MIN_NAME_STEP_NS`) apart (a single image: an integer of at least 10^9):
   the names are nanoseconds. Frame numbers such as ``000001.png`` are not.
3. ``"rgb_txt"``: a TUM RGB-D style ``rgb.txt`` in the folder, or in its parent when it names
   any of the images (then it must name all of them): lines
   ``1305031102.175304 rgb/1305031102.175304.png`` (Unix time in seconds, the file's path
   relative to ``rgb.txt``), ``#`` comments. Seconds are converted to ns from their decimal
   digits, without a float rounding.
4. ``"fps"``: ``--fps`` given: frame ``i`` at ``i / fps`` s.
5. ``"unknown"``: none of these; frame ``i`` is stamped ``i`` seconds (the frame number) and the
   estimate table marks the velocities ``time_unknown`` (``docs/cli.md``).

Every failure to list or time the sequence is an :class:`~vislog.errors.InputError` (one line:
what, where, what to do). An empty sequence (a folder or glob without images) is not an error
here: :attr:`ImageSequence.paths` is empty, and the front end gives it its status row.
"""

from __future__ import annotations

import glob
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from vislog.errors import InputError

__all__ = [
    "IMAGE_SUFFIXES",
    "MIN_NAME_STEP_NS",
    "TIME_SOURCES",
    "ImageSequence",
    "is_glob",
    "is_image_input",
    "list_image_sequence",
    "name_key",
]

#: File name suffixes read as images (any case).
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm", ".webp")
#: Where the times came from (:attr:`ImageSequence.time_source`), in order of precedence.
TIME_SOURCES = ("data_csv", "names", "rgb_txt", "fps", "unknown")
#: Smallest step between integer file names read as nanoseconds (100 µs: up to 10 kHz).
MIN_NAME_STEP_NS = 100_000
_GLOB_CHARS = re.compile(r"[*?\[]")
_DIGITS = re.compile(r"(\d+)")


@dataclass(frozen=True, slots=True)
class ImageSequence:
    """The frames of an image input (module docstring).

    Attributes
    ----------
    name : str
        The input as given, for messages.
    paths : tuple of Path
        The image files in frame order (empty for a folder or glob without images).
    t_ns : (F,) int64
        Each frame's time stamp, ns.
    time_source : str
        One of :data:`TIME_SOURCES`.
    warnings : list of str
        Notes for the user (an ignored ``--fps``, an empty sequence).
    """

    name: str
    paths: tuple[Path, ...]
    t_ns: NDArray[np.int64]
    time_source: str
    warnings: list[str] = field(default_factory=list)

    @property
    def fps(self) -> float:
        """Mean frame rate from the time stamps, frames/s (0 when unknown or one frame)."""
        if self.time_source == "unknown" or len(self.t_ns) < 2:
            return 0.0
        span = float(self.t_ns[-1] - self.t_ns[0])
        return (len(self.t_ns) - 1) * 1e9 / span if span > 0 else 0.0


def is_glob(spec: str) -> bool:
    """Whether ``spec`` is a glob pattern (``*``, ``?`` or ``[``) rather than an existing path."""
    return bool(_GLOB_CHARS.search(spec)) and not Path(spec).exists()


def is_image_input(spec: str) -> bool:
    """Whether ``spec`` names an image input: a file with an image suffix, a folder (that is not
    a flight recording: the caller checks that first), or a glob pattern."""
    if spec == "-":
        return False
    if is_glob(spec):
        return True
    p = Path(spec)
    return p.is_dir() or (p.suffix.lower() in IMAGE_SUFFIXES and p.exists())


def name_key(path: Path) -> tuple[tuple[int, int | str], ...]:
    """Sort key of "name order": digit runs as numbers, the rest as text."""
    return tuple(
        (0, int(part)) if part.isdigit() else (1, part) for part in _DIGITS.split(path.name) if part
    )


def _is_image(p: Path) -> bool:
    return p.suffix.lower() in IMAGE_SUFFIXES and p.is_file()


def _files(spec: str) -> tuple[list[Path], Path | None]:
    """The image files of ``spec`` in name order, and the folder they were listed from."""
    if is_glob(spec):
        files = [Path(m) for m in glob.glob(spec) if _is_image(Path(m))]
        folder = files[0].parent if files else None
    else:
        p = Path(spec)
        if not p.exists():
            raise InputError(
                f"{spec}: no such file or folder; give an image, a folder of images or a "
                "quoted glob such as 'frames/*.png'"
            )
        if p.is_file():
            return [p], p.parent
        folder = p
        files = [f for f in p.iterdir() if _is_image(f)]
        if not files and (p / "data").is_dir():  # EuRoC/ASL cam0/
            folder = p / "data"
            files = [f for f in folder.iterdir() if _is_image(f)]
    return sorted(files, key=name_key), folder


def _euroc_times(files: list[Path], folder: Path) -> NDArray[np.int64] | None:
    """Times from ``data.csv`` beside a ``data`` folder (EuRoC/ASL), or None without one."""
    csv = folder.parent / "data.csv"
    if folder.name != "data" or not csv.is_file():
        return None
    times: dict[str, int] = {}
    for n, line in enumerate(csv.read_text(errors="replace").splitlines(), start=1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        parts = [s.strip() for s in text.split(",")]
        if len(parts) < 2 or not parts[0].isdigit():
            raise InputError(
                f"{csv}, line {n}: expected 'timestamp_ns,filename' (EuRoC/ASL data.csv), got "
                f"{text[:60]!r}; fix the line or remove data.csv to time frames otherwise"
            )
        times[parts[1]] = int(parts[0])
    missing = [f.name for f in files if f.name not in times]
    if missing:
        raise InputError(
            f"{csv}: has no row for {missing[0]}"
            + (f" (and {len(missing) - 1} more images)" if len(missing) > 1 else "")
            + "; add its 'timestamp_ns,filename' row or remove the image"
        )
    return np.array([times[f.name] for f in files], dtype=np.int64)


def _name_times(files: list[Path]) -> NDArray[np.int64] | None:
    """The file names as nanoseconds, when they are (module docstring, rule 2)."""
    stems = [f.stem for f in files]
    if not stems or not all(s.isdigit() for s in stems):
        return None
    t = np.array([int(s) for s in stems], dtype=np.int64)
    if len(t) == 1:
        return t if t[0] >= 10**9 else None
    return t if bool(np.all(np.diff(t) >= MIN_NAME_STEP_NS)) else None


def _seconds_to_ns(text: str) -> int:
    """Decimal seconds (``"1305031102.175304"``) to integer ns, digit by digit."""
    whole, _, frac = text.partition(".")
    if not whole.isdigit() or (frac and not frac.isdigit()):
        raise ValueError(text)
    return int(whole) * 1_000_000_000 + int((frac + "000000000")[:9])


def _tum_times(files: list[Path], folder: Path) -> NDArray[np.int64] | None:
    """Times from a TUM ``rgb.txt`` in ``folder`` or its parent, or None without one."""
    txt = next((d / "rgb.txt" for d in (folder, folder.parent) if (d / "rgb.txt").is_file()), None)
    if txt is None:
        return None
    times: dict[Path, int] = {}
    for n, line in enumerate(txt.read_text(errors="replace").splitlines(), start=1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        parts = text.split()
        try:
            if len(parts) != 2:
                raise ValueError(text)
            times[(txt.parent / parts[1]).resolve()] = _seconds_to_ns(parts[0])
        except ValueError:
            raise InputError(
                f"{txt}, line {n}: expected 'timestamp_s filename' (TUM rgb.txt), got "
                f"{text[:60]!r}; fix the line"
            ) from None
    missing = [f.name for f in files if f.resolve() not in times]
    if len(missing) == len(files) and txt.parent != folder:
        return None  # the parent's rgb.txt is about other images
    if missing:
        raise InputError(
            f"{txt}: has no line for {missing[0]}"
            + (f" (and {len(missing) - 1} more images)" if len(missing) > 1 else "")
            + "; add its 'timestamp_s filename' line or remove the image"
        )
    return np.array([times[f.resolve()] for f in files], dtype=np.int64)


def list_image_sequence(spec: str, *, fps: float | None = None) -> ImageSequence:
    """The frames of an image input and their times (module docstring).

    Parameters
    ----------
    spec : str
        An image file, a folder of images, or a glob pattern.
    fps : float, optional
        Frame rate, frames/s, for images whose times neither their names nor a ``data.csv``
        or ``rgb.txt`` give (``--fps``).

    Returns
    -------
    ImageSequence

    Raises
    ------
    InputError
        ``spec`` does not exist, ``fps`` is not positive, a ``data.csv``/``rgb.txt`` line is
        malformed or lacks one of the images, or the times do not increase.
    """
    if fps is not None and not (fps > 0 and np.isfinite(fps)):
        raise InputError(f"--fps {fps}: must be a positive number of frames per second")
    files, folder = _files(spec)
    warnings: list[str] = []
    if not files:
        warnings.append(
            f"{spec}: no image ({', '.join(IMAGE_SUFFIXES)}) in it; its one row has the status "
            "image_decode_failed"
        )
        return ImageSequence(spec, (), np.zeros(0, np.int64), "unknown", warnings)
    assert folder is not None
    t: NDArray[np.int64] | None = None
    source = "unknown"
    for name, finder in (
        ("data_csv", lambda: _euroc_times(files, folder)),
        ("names", lambda: _name_times(files)),
        ("rgb_txt", lambda: _tum_times(files, folder)),
    ):
        t = finder()
        if t is not None:
            source = name
            break
    if t is not None:
        if fps is not None:
            warnings.append(f"{spec}: --fps {fps:g} ignored; the times come from {source}")
        if len(t) > 1 and not bool(np.all(np.diff(t) > 0)):
            k = int(np.argmax(np.diff(t) <= 0))
            raise InputError(
                f"{spec}: the time of {files[k + 1].name} ({source}) does not come after that "
                f"of {files[k].name}; in name order the times must increase"
            )
    elif fps is not None:
        source = "fps"
        t = np.rint(np.arange(len(files)) * (1e9 / fps)).astype(np.int64)
    else:
        source = "unknown"
        t = np.arange(len(files), dtype=np.int64) * 1_000_000_000
        if len(files) > 1:
            warnings.append(
                f"{spec}: frame times unknown (no nanosecond names, data.csv or rgb.txt; no "
                "--fps): t_s is the frame number and velocities have the status time_unknown"
            )
    return ImageSequence(spec, tuple(files), t, source, warnings)
