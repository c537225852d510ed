"""Time image message decoding (``python benchmarks/bench_images.py``).

Renders ``--frames`` 640x480 views of the simulator's pad (blur and sensor noise as
``vislog simulate --video``, colour noise per channel), encodes them as JPEG (quality 90, as a
``sensor_msgs/msg/CompressedImage`` from image_transport would carry them), then times, best of
``--repeat``, frames/s of:

- sequential decode (:func:`vislog.io.recording.images.decode_compressed`), to gray (the tracker's input)
  and to BGR;
- :func:`vislog.io.recording.images.decode_many` with 1 and 2 decoding threads (gray);
- decode + a stand-in for tracking (pyramidal KLT of 100 points against the previous frame),
  sequential and pipelined with ``decode_many`` (decode of batch k + 1 overlapping batch k).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import cv2
import numpy as np

from vislog.data import Reference
from vislog.geometry.camera import CameraModel
from vislog.geometry.frames import R_B_C_DOWN
from vislog.geometry.so3 import rot_z
from vislog.io.outputs.simulation import CameraRenderer
from vislog.io.recording.images import CompressedImageFields, decode_compressed, decode_many
from vislog.sim.pad import default_pad


def render_jpegs(n: int) -> list[bytes]:
    cam = CameraModel.pinhole(400.0, 640, 480)
    renderer = CameraRenderer(cam, default_pad())
    s = np.linspace(0.0, 1.0, n)
    rng = np.random.default_rng(0)
    out = []
    for si in s:
        p = np.array(
            [0.3 * np.cos(2 * np.pi * si), 0.3 * np.sin(2 * np.pi * si), -(4.0 - 2.4 * si)]
        )
        R = rot_z(np.radians(-20 + 60 * si)) @ R_B_C_DOWN
        g = np.asarray(cv2.GaussianBlur(renderer.render(p, R).astype(np.float32), (0, 0), 0.7))
        bgr = g[:, :, None] * np.array([0.9, 1.0, 1.1], np.float32)
        bgr = bgr + rng.standard_normal(bgr.shape).astype(np.float32) * 2.0
        img = np.clip(np.rint(bgr), 0, 255).astype(np.uint8)
        ok, enc = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 90])
        assert ok
        out.append(enc.tobytes())
    _ = Reference  # the pad is the simulator's default
    return out


def best_fps(fn: Callable[[], int], repeat: int) -> float:
    best = 0.0
    for _ in range(repeat):
        t0 = time.perf_counter()
        n = fn()
        best = max(best, n / (time.perf_counter() - t0))
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--batch", type=int, default=32)
    args = ap.parse_args()
    jpegs = render_jpegs(args.frames)
    msgs = [CompressedImageFields("bgr8; jpeg compressed bgr8", j) for j in jpegs]
    kb = np.mean([len(j) for j in jpegs]) / 1024
    print(
        f"{len(jpegs)} frames 640x480 JPEG q90, mean {kb:.0f} KiB; cv2 threads {cv2.getNumThreads()}"
    )

    def seq(mode: str) -> Callable[[], int]:
        def run() -> int:
            for m in msgs:
                decode_compressed(m.format, m.data, mode=mode)  # type: ignore[arg-type]
            return len(msgs)

        return run

    def many(threads: int) -> Callable[[], int]:
        def run() -> int:
            return sum(len(b) for b in decode_many(msgs, batch_size=args.batch, n_threads=threads))

        return run

    pts0 = np.stack(np.meshgrid(np.linspace(100, 540, 10), np.linspace(80, 400, 10)), -1)
    pts0 = pts0.reshape(-1, 1, 2).astype(np.float32)

    def track(frames: list[np.ndarray], prev: list[np.ndarray | None]) -> None:
        for img in frames:
            if prev[0] is not None:
                cv2.calcOpticalFlowPyrLK(prev[0], img, pts0, None, winSize=(21, 21), maxLevel=3)
            prev[0] = img

    def tracked(threads: int | None) -> Callable[[], int]:
        def run() -> int:
            prev: list[np.ndarray | None] = [None]
            if threads is None:
                track([decode_compressed(m.format, m.data) for m in msgs[:1]], prev)
                for m in msgs[1:]:
                    track([decode_compressed(m.format, m.data)], prev)
                return len(msgs)
            for batch in decode_many(msgs, batch_size=args.batch, n_threads=threads):
                track([img for _, img in batch if isinstance(img, np.ndarray)], prev)
            return len(msgs)

        return run

    cv2.setNumThreads(1)  # one thread per decode; the parallelism is decode_many's
    rows = [
        ("decode to gray, sequential", seq("gray")),
        ("decode to BGR, sequential", seq("bgr")),
        ("decode_many gray, 1 thread", many(1)),
        ("decode_many gray, 2 threads", many(2)),
        ("decode + KLT, sequential", tracked(None)),
        ("decode + KLT, decode_many 1 thread", tracked(1)),
        ("decode + KLT, decode_many 2 threads", tracked(2)),
    ]
    for name, fn in rows:
        print(f"{name:40s} {best_fps(fn, args.repeat):8.0f} frames/s")


if __name__ == "__main__":
    main()
