"""Annotated MCAP: Foxglove CompressedImage + ImageAnnotations, read back with mcap's reader."""

from __future__ import annotations

import base64
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from _video_scenes import level_poses, render_scene
from mcap.reader import make_reader

from vislog.video.annotate import TOPIC_ANNOTATIONS, TOPIC_IMAGE, AnnotationWriter
from vislog.video.pipeline import track_video
from vislog.video.reader import VideoReader


@pytest.fixture(scope="module")
def annotated(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, object]:
    d = tmp_path_factory.mktemp("ann")
    n = 16
    s = np.linspace(0, 1, n)
    p, R = level_poses(0.5 * s, 0.2 * s, 2.8 - 0.4 * s, np.radians(-10 + 25 * s))
    scene = render_scene(d, p, R, name="ann")
    out = d / "ann.mcap"
    result = track_video(scene.video, scene.camera, scene.reference, annotate=out)
    return out, scene.video, result


def _messages(path: Path) -> dict[str, list[tuple[int, dict]]]:
    out: dict[str, list[tuple[int, dict]]] = {}
    with path.open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None
        names = {s.name for s in summary.schemas.values()}
        assert names == {"foxglove.CompressedImage", "foxglove.ImageAnnotations"}
        for schema, channel, msg in reader.iter_messages():
            assert channel.message_encoding == "json" and schema is not None
            assert schema.encoding == "jsonschema"
            json.loads(schema.data)  # a valid JSON schema document
            out.setdefault(channel.topic, []).append((msg.log_time, json.loads(msg.data)))
    return out


def test_layout_and_time_stamps(annotated: tuple[Path, Path, object]) -> None:
    out, _, result = annotated
    msgs = _messages(out)
    assert set(msgs) == {TOPIC_IMAGE, TOPIC_ANNOTATIONS}
    t = result.t_ns  # type: ignore[attr-defined]
    for topic in (TOPIC_IMAGE, TOPIC_ANNOTATIONS):
        assert [lt for lt, _ in msgs[topic]] == t.tolist()
    for (_, img), (_, ann), tn in zip(msgs[TOPIC_IMAGE], msgs[TOPIC_ANNOTATIONS], t, strict=True):
        stamp = {"sec": int(tn) // 10**9, "nsec": int(tn) % 10**9}
        assert img["timestamp"] == stamp and img["format"] == "jpeg"
        assert all(pa["timestamp"] == stamp for pa in ann["points"])
    assert not list(out.parent.glob(".ann.mcap.*"))  # no temporary file left


def test_images_are_the_frames(annotated: tuple[Path, Path, object]) -> None:
    out, video, _ = annotated
    msgs = _messages(out)[TOPIC_IMAGE]
    frames = [g.copy() for _, _, g in VideoReader(video).frames()]
    assert len(frames) == len(msgs)
    for (_, img), frame in zip(msgs, frames, strict=True):
        jpg = np.frombuffer(base64.b64decode(img["data"]), np.uint8)
        dec = cv2.imdecode(jpg, cv2.IMREAD_GRAYSCALE)
        assert dec is not None
        assert dec.shape == frame.shape
        assert cv2.PSNR(dec, frame) > 30.0


def test_annotations_are_the_tracks(annotated: tuple[Path, Path, object]) -> None:
    out, _, result = annotated
    msgs = _messages(out)[TOPIC_ANNOTATIONS]
    tr = result.tracks  # type: ignore[attr-defined]
    prev: dict[int, np.ndarray] = {}
    prev_t: int | None = None
    for f, (lt, ann) in enumerate(msgs):
        sel = tr.frame == f
        ids = tr.feature_id[sel]
        uv = np.column_stack([tr.u_px[sel], tr.v_px[sel]])
        pts_ann, lines = ann["points"]
        assert pts_ann["type"] == 1 and lines["type"] == 4
        got = np.array([[p["x"], p["y"]] for p in pts_ann["points"]]).reshape(-1, 2)
        np.testing.assert_allclose(got, uv, atol=1e-9)
        seg = np.array([[p["x"], p["y"]] for p in lines["points"]]).reshape(-1, 2, 2)
        # A velocity segment from each feature also tracked in the previous frame.
        have = [i for i, fid in enumerate(ids) if int(fid) in prev]
        assert seg.shape[0] == len(have)
        if have:
            assert prev_t is not None
            dt = (lt - prev_t) * 1e-9
            vel = (uv[have] - np.array([prev[int(ids[i])] for i in have])) / dt
            np.testing.assert_allclose(seg[:, 0], uv[have], atol=1e-9)
            np.testing.assert_allclose(seg[:, 1] - seg[:, 0], vel * 0.2, atol=1e-6)
        assert ann["texts"][0]["text"] == f"ok: {ids.size} tracks"
        prev = {int(i): u for i, u in zip(ids, uv, strict=True)}
        prev_t = lt


def test_abort_leaves_nothing(tmp_path: Path) -> None:
    w = AnnotationWriter(tmp_path / "x.mcap")
    w.add(0, np.zeros((8, 8), np.uint8), np.zeros(0, np.int64), np.zeros((0, 2)), "ok")
    w.abort()
    assert list(tmp_path.iterdir()) == []
