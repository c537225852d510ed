"""The benchmark recording's JPEGs (:func:`bag_jpegs`), and as a folder of images (EuRoC/ASL ``cam0/``), for the
``--process`` case ``vislog estimate FOLDER --calib camera.yaml``: the same bytes as the bag's
messages, one file each, named by the bag's stamps, with ``data.csv``; written once beside the
bag (``benchmarks/out/``, git-ignored)."""

from __future__ import annotations

from pathlib import Path


def bag_jpegs(bag: Path) -> list[bytes]:
    """The bag's JPEG payloads, in stamp order (read once, before any timing)."""
    from vislog.io.recording import open_recording

    with open_recording(bag) as rec:
        return [bytes(m.data) for m in rec.iter_images()]


def write_folder(root: Path, jpegs: list[bytes], t0_ns: int, period_ns: int) -> Path:
    """``root/cam0`` (``data/<t_ns>.jpg`` + ``data.csv``) of ``jpegs`` at ``t0_ns + k period_ns``;
    kept when complete from an earlier run."""
    cam0 = root / "cam0"
    if (root / "done").is_file():
        return cam0
    data = cam0 / "data"
    data.mkdir(parents=True, exist_ok=True)
    rows = []
    for k, jpg in enumerate(jpegs):
        t = t0_ns + k * period_ns
        (data / f"{t}.jpg").write_bytes(jpg)
        rows.append(f"{t},{t}.jpg\n")
    (cam0 / "data.csv").write_text("#timestamp [ns],filename\n" + "".join(rows))
    (root / "done").write_text("ok\n")
    return cam0
