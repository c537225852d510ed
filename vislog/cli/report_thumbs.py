"""``vislog report --source``: thumbnails of the worst and the failed frames on the page.

The estimate table's ``frame`` column names each row's camera frame: the decoded frame of a
video, the file of an image sequence (name order), the image message of a recording's image
topic (stamp order), as ``vislog estimate`` and ``vislog track`` number them. The page shows
up to :data:`N_WORST` matched frames with the largest 3-D position error and up to
:data:`N_FAILED` frames without a valid pose (one of each failure status first, then spread
over the flight), each as a small JPEG with the features of ``--tracks`` (a ``vislog track``
log, MCAP or CSV, or the simulator's MCAP) drawn and numbered over it. Only the standard
library and numpy at module level.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

#: Matched frames with the largest error, and failed frames, shown at most.
N_WORST = 8
N_FAILED = 8


def pick_frames(
    est: Any, errors: Mapping[str, Any], n_worst: int = N_WORST, n_failed: int = N_FAILED
) -> list[tuple[int, str]]:
    """``(row of est, why)`` of the frames to show, in frame order.

    ``why`` is ``largest error`` (the ``n_worst`` finite largest ``err_3d_m`` of the matched
    frames, ties to the earlier frame) or ``failed`` (rows whose pose is not valid: the first
    row of each distinct ``pose_status`` first, then rows evenly spread over the rest, at most
    ``n_failed``). A row is shown once (a frame both failed and worst is ``failed``).
    """
    frames = np.asarray(est.frame, dtype=np.int64)
    row_of = {int(f): i for i, f in enumerate(frames)}
    picked: dict[int, str] = {}
    bad = np.flatnonzero(~np.asarray(est.pose_valid, dtype=bool))
    if len(bad) and n_failed > 0:
        status = np.asarray(est.pose_status if est.pose_status is not None else [""] * len(frames))
        first = [int(bad[np.flatnonzero(status[bad] == s)[0]]) for s in dict.fromkeys(status[bad])]
        chosen = first[:n_failed]
        rest = np.setdiff1d(bad, chosen).tolist()  # sorted, as bad
        k = n_failed - len(chosen)
        if k > 0 and rest:
            chosen += [
                rest[int(i)]
                for i in np.unique(np.linspace(0, len(rest) - 1, min(k, len(rest))).round())
            ]
        picked.update(dict.fromkeys(chosen, "failed"))
    err = np.asarray(errors.get("err_3d_m", []), dtype=np.float64)
    efr = np.asarray(errors.get("frame", []), dtype=np.int64)
    if len(err) and n_worst > 0:
        ok = np.flatnonzero(np.isfinite(err))
        order = ok[np.lexsort((efr[ok], -err[ok]))][:n_worst]
        for j in order:
            r = row_of.get(int(efr[j]))
            if r is not None and r not in picked:
                picked[r] = "largest error"
    return sorted(picked.items(), key=lambda kv: int(frames[kv[0]]))


@contextlib.contextmanager
def open_frames(path: Path, *, image_topic: str | None, fps: float | None) -> Iterator[Any]:
    """The frames of ``--source``: a video, an image sequence (an image, a folder, a glob) or a
    flight recording (``image_topic`` chooses among several), as a
    :class:`~vislog.video.pipeline.FrameSource`; a recording is closed on exit."""
    from vislog.cli.track import check_topic_flags, is_image_path, is_recording_path

    src = str(path)
    if is_recording_path(src):
        from vislog.io.recording import open_recording
        from vislog.video.recording_frames import RecordingFrames

        rec = open_recording(src, image_topic=image_topic)
        try:
            yield RecordingFrames(rec, threads=1)
        finally:
            rec.close()
        return
    check_topic_flags(src, image_topic, None)
    if is_image_path(src):
        from vislog.io.recording.image_sequence import list_image_sequence
        from vislog.video.image_frames import ImageSequenceFrames

        yield ImageSequenceFrames(list_image_sequence(src, fps=fps), threads=1)
        return
    from vislog.video.reader import VideoReader

    yield VideoReader(src)


def _tracks_by_frame(tracks: Path | None, wanted: set[int]) -> dict[int, tuple[Any, Any]] | None:
    """``{frame: (uv (N, 2), ids (N,))}`` of the ``--tracks`` log for the wanted frames (None
    without a log); placeholder rows (``feature_id`` -1, NaN pixels) are left out."""
    if tracks is None:
        return None
    from vislog.errors import InputError
    from vislog.io.inputs import InputWording
    from vislog.io.logs.read import read_input

    what = "the track log (MCAP or CSV) of vislog track or vislog simulate"
    wording = InputWording(
        stdin_name="stdin", missing=f"--tracks {{src}}: no such file; give {what}",
        directory=f"--tracks {{src}}: is a directory; give {what}",
        unreadable="cannot read --tracks {src}: {err}; check the permissions",
        empty=f"--tracks {{name}} is empty; give {what}",
    )  # fmt: skip
    tl = read_input(str(tracks), wording=wording).tracks
    if tl is None:
        raise InputError(f"--tracks {tracks}: the log holds no feature tracks; give the MCAP "
                         "or CSV that vislog track (or vislog simulate) wrote")  # fmt: skip
    out: dict[int, tuple[Any, Any]] = {}
    keep = np.isin(tl.frame, list(wanted)) & (tl.feature_id >= 0)
    for f in wanted:
        sel = keep & (tl.frame == f)
        out[f] = (np.column_stack([tl.u_px[sel], tl.v_px[sel]]), tl.feature_id[sel])
    return out


def _n_features(table: Path, n: int) -> Any:
    """The table's ``n_features`` column (one per row), or None."""
    from vislog.errors import InputError
    from vislog.io.tables import TABLE_EXTENSIONS, read_table

    if table.suffix.lower() not in TABLE_EXTENSIONS:
        return None
    try:
        cols = read_table(table)
    except InputError:
        return None
    col = cols.get("n_features")
    if col is None or len(col) != n:
        return None
    return np.nan_to_num(np.asarray(col, dtype=np.float64), nan=-1).astype(np.int64)


def frame_thumbs(
    table: Path,
    est: Any,
    errors: Mapping[str, Any],
    *,
    source: Path,
    tracks: Path | None,
    image_topic: str | None = None,
    fps: float | None = None,
) -> tuple[list[Any], str]:
    """The page's thumbnails (:class:`vislog.viz.html_thumbs.FrameThumb`) and the section's note.

    ``table`` is the estimate table (for ``n_features``), ``est`` its series and ``errors`` the
    report's per-frame columns. Raises InputError/UsageError for a source or track log that
    cannot be read.
    """
    from vislog.video.thumbnails import read_frames, thumbnail_jpeg
    from vislog.viz.html_thumbs import FrameThumb

    if est.frame is None:
        return [], (f"The estimate table has no frame column: its rows cannot be matched to "
                    f"the frames of {source}.")  # fmt: skip
    rows = pick_frames(est, errors)
    frames = np.asarray(est.frame, dtype=np.int64)
    wanted = {int(frames[r]) for r, _ in rows}
    with open_frames(source, image_topic=image_topic, fps=fps) as src:
        images = read_frames(src, wanted)
    drawn = _tracks_by_frame(tracks, wanted)
    nfeat = _n_features(table, len(frames))
    err_of = dict(zip(np.asarray(errors.get("frame", []), dtype=np.int64).tolist(),
                      np.asarray(errors.get("err_3d_m", []), dtype=np.float64).tolist(), strict=True))  # fmt: skip
    out = []
    for r, why in rows:
        f = int(frames[r])
        gray = images.get(f)
        uv, ids = drawn.get(f, (None, None)) if drawn is not None else (None, None)
        th = None if gray is None else thumbnail_jpeg(gray, uv, ids, frame=f)
        missing = "" if th is not None else (
            "the image could not be decoded" if f in images else f"{source} has no frame {f}")  # fmt: skip
        out.append(FrameThumb(
            frame=f, t_s=float(est.t_s[r]), why=why,
            pose_status=str(est.pose_status[r]) if est.pose_status is not None else "",
            velocity_status=str(est.velocity_status[r]) if est.velocity_status is not None else "",
            err_3d_m=float(err_of.get(f, float("nan"))),
            n_features=int(nfeat[r]) if nfeat is not None else -1,
            n_drawn=-1 if drawn is None else (th.n_drawn if th is not None else 0),
            jpeg=None if th is None else th.jpeg, width=th.width if th else 0,
            height=th.height if th else 0, missing=missing,
        ))  # fmt: skip
    what = (f"the features of {tracks} drawn over each frame (circle and feature id)"
            if tracks is not None else "no --tracks log given: the detected features are not drawn")  # fmt: skip
    note = (f"Frames of {source}: up to {N_WORST} with the largest 3-D position error and up to "
            f"{N_FAILED} without a valid pose (one per failure status first); {what}.")  # fmt: skip
    if not rows:
        note += " No frame has an error or a failed status."
    return out, note
