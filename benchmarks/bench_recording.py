"""``vislog estimate`` on a flight recording (rosbag2, MCAP storage) end to end, and its memory.

Run: ``python benchmarks/bench_recording.py [--frames 600] [--repeat 3] [--mem-frames 300]``

Renders (once, cached under ``benchmarks/out/``, git-ignored) a 640x480 flight of the
simulator's pad (a descending spiral, 4 m -> 1.6 m, one turn, 30 fps; blur and sensor noise as
``vislog simulate --video``) and writes it

- as a rosbag2 directory with MCAP storage by ``rosbags``' writer (``--compression none`` or
  ``zstd`` chunks): ``sensor_msgs/msg/CompressedImage`` JPEG (``--quality``, default 90) on
  ``/camera/image_raw/compressed`` and one ``sensor_msgs/msg/CameraInfo`` on
  ``/camera/camera_info``;
- as an mp4v video of the same frames, with ``camera.yaml`` and ``reference.yaml`` (+ PNG).

Then times, best of ``--repeat``, frames/s of:

- **end to end**: what ``vislog estimate BAG --reference reference.yaml -o est.csv`` runs:
  :func:`~vislog.io.recording.open_recording` -> :class:`~vislog.video.recording_frames.
  RecordingFrames` (decode one batch ahead on a thread pool) -> :func:`~vislog.video.pipeline.
  track_frames` -> :func:`~vislog.estimation.pipeline.estimate_tracks` -> CSV;
- its split: reading (``Recording.iter_images``), decoding (sequential ``decode`` of those
  messages, minus reading), tracking (``PadTracker.track`` on decoded frames in memory),
  estimation, writing;
- the peers, in the same run: the same frames as a video through ``vislog estimate VIDEO``
  (:func:`vislog.cli.estimate.run_estimate`, i.e. ``track_video``), and the per-frame loop a
  user would write (``rosbags``' ``AnyReader`` + ``deserialize`` + ``cv2.imdecode`` to gray,
  sequentially, feeding the same tracker and estimators); the loop's tracks must equal
  vislog's (same pixels, same tracker), which is checked.

Memory: in fresh subprocesses (``--mem-repeat`` each), the peak RSS (``VmHWM``) of streaming
the decoded frames (``RecordingFrames``) and of the whole chain, for a bag of ``--mem-frames``
images and one 10x as long (the same JPEGs played forth and back, so the motion stays
continuous); also, in the same process, the peak after the first tenth of the frames (flat
memory: the rest of the bag adds nothing). The stream must use the same peak whatever the
length; the whole chain also holds its output (the track log, 7 float64/int64 columns per
observation, its per-frame parts while tracking, and the estimates) and the estimators'
temporaries of one chunk of frames (``estimate_tracks(chunk_frames=4096)``), which grow with
the length up to 4,096 frames. The ``cli`` case is ``vislog estimate BAG`` itself
(``run_estimate``), which streams the tracks batch by batch (512 frames) into the estimator and
holds only the estimates of the whole bag (about 0.4 kB a frame).

Results are also written to ``benchmarks/out/bench_recording.json``.
Target: >= 200 frames/s end to end on the 2-core machine.

**Whole process** (``--process``; ``python benchmarks/bench_recording.py --frames 3000
--process``): ``python -m vislog estimate BAG --reference reference.yaml -o est.csv`` in a fresh
interpreter (start-up and imports included), frames / wall time, with the frame pipeline's
default threads and with ``VISLOG_FRAME_THREADS=1`` (serial), and on the same JPEGs as a folder
of images (``benchmarks/_recording_folder.py``: ``vislog estimate FOLDER/cam0 --calib``), beside the **plain single-core
loop** a user would write, timed in the same run and round by round: ``cv2.imdecode`` to gray,
then ``cv2.calcOpticalFlowPyrLK`` (21x21 window, 3 levels) frame to frame on 100 Shi-Tomasi
corners (re-detected when fewer than 50 survive), with ``cv2.setNumThreads(1)``, over the bag's
JPEGs held in memory (no reading, no start-up: the strictest peer); and the same loop on a fixed
10x10 grid of points (``bench_images.py``'s stand-in for tracking: points in flat regions
iterate to the limit, so it costs more per frame). Also the CPU time of each
(user + system, all threads), the CPU time of each thread of each ``vislog`` process (read from
``/proc/PID/task`` while it runs: the tracker's main thread first, then the decoding thread,
the estimating thread...), and the split per phase (read, decode, track, estimate, write),
each phase alone on the first ``--split-frames`` frames. Target (the issue): >= 350 frames/s
whole process on 2 cores over 3,000 frames and >= 1.6x the plain loop.

**Accuracy** (``--accuracy [--before DIR]``; ``benchmarks/_recording_accuracy.py``): the tracks'
error against the true projection and the poses' error against the true flight, of this
checkout's ``vislog`` and of the one in ``DIR``, each in a fresh interpreter.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

OUT = Path(__file__).resolve().parent / "out"
IMAGE_TOPIC = "/camera/image_raw/compressed"
INFO_TOPIC = "/camera/camera_info"
T0_NS = 1_700_000_000_000_000_000
PERIOD_NS = 33_333_333


# --------------------------------------------------------------------------------------------
# Data


def _poses(n: int) -> tuple[np.ndarray, np.ndarray]:
    from vislog.geometry.frames import R_B_C_DOWN
    from vislog.geometry.so3 import rot_z

    s = np.linspace(0.0, 1.0, n)
    h = 4.0 - 2.4 * s
    ang = 2 * np.pi * s
    p = np.column_stack([0.3 * np.cos(ang), 0.3 * np.sin(ang), -h])
    R = np.asarray(rot_z(np.radians(-20 + 60 * s)) @ R_B_C_DOWN)
    return p, R


def _write_bag(path: Path, jpegs: list[bytes], camera: Any, compression: str) -> None:
    """rosbag2 (MCAP storage) by rosbags: the CameraInfo, then the images in stamp order."""
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    img_t, info_t = "sensor_msgs/msg/CompressedImage", "sensor_msgs/msg/CameraInfo"

    def header(t_ns: int) -> Any:
        stamp = T["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9)
        return T["std_msgs/msg/Header"](stamp=stamp, frame_id="camera_optical")

    K = np.asarray(camera.K, dtype=np.float64)
    info = T[info_t](
        header=header(T0_NS), height=camera.height, width=camera.width,
        distortion_model="plumb_bob", d=np.zeros(5), k=K.ravel(), r=np.eye(3).ravel(),
        p=np.hstack([K, np.zeros((3, 1))]).ravel(), binning_x=0, binning_y=0,
        roi=T["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        ),
    )  # fmt: skip
    w = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    if compression == "zstd":
        w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    with w:
        c_img = w.add_connection(IMAGE_TOPIC, img_t, typestore=ts)
        c_info = w.add_connection(INFO_TOPIC, info_t, typestore=ts)
        w.write(c_info, T0_NS, ts.serialize_cdr(info, info_t))
        for k, data in enumerate(jpegs):
            t = T0_NS + k * PERIOD_NS
            msg = T[img_t](header=header(t), format="jpeg", data=np.frombuffer(data, np.uint8))
            w.write(c_img, t + 2_000_000, ts.serialize_cdr(msg, img_t))  # received 2 ms later


def make_data(frames: int, quality: int, compression: str, mem_frames: int) -> dict[str, Path]:
    """Render (or reuse) the flight: bag, video, calibration, reference, memory bags."""
    import cv2

    from vislog.data import Reference
    from vislog.geometry.camera import CameraModel
    from vislog.io.config.calibration import write_camera_yaml
    from vislog.io.outputs.simulation import CameraRenderer, reference_png
    from vislog.sim.pad import default_pad

    d = OUT / f"recording_{frames}f_q{quality}_{compression}"
    paths = {
        "dir": d, "bag": d / "bag", "video": d / "flight.mp4", "calib": d / "camera.yaml",
        "reference": d / "reference.yaml", "short": d / f"mem_{mem_frames}",
        "long": d / f"mem_{10 * mem_frames}",
    }  # fmt: skip
    if (d / "done").is_file():
        return paths
    d.mkdir(parents=True, exist_ok=True)
    cam = CameraModel.pinhole(400.0, 640, 480)
    renderer = CameraRenderer(cam, default_pad())
    (d / "reference.png").write_bytes(reference_png(renderer, Reference(distance_m=2.0)))
    paths["reference"].write_text(
        "distance_m: 2.0\nnormal_c0: [0.0, 0.0, 1.0]\nimage: reference.png\n"
    )
    write_camera_yaml(paths["calib"], cam)
    video = cv2.VideoWriter(str(paths["video"]), cv2.VideoWriter.fourcc(*"mp4v"), 30.0,
                            (640, 480), False)  # fmt: skip
    rng = np.random.default_rng(0)
    jpegs = []
    for p, R in zip(*_poses(frames), strict=True):
        img = np.asarray(cv2.GaussianBlur(renderer.render(p, R).astype(np.float32), (0, 0), 0.7))
        img = np.clip(
            np.rint(img + rng.standard_normal(img.shape).astype(np.float32) * 2.0), 0, 255
        )
        gray = img.astype(np.uint8)
        video.write(gray)
        ok, buf = cv2.imencode(".jpg", gray, [cv2.IMWRITE_JPEG_QUALITY, quality])
        assert ok
        jpegs.append(buf.tobytes())
    video.release()
    import shutil

    for key in ("bag", "short", "long"):
        shutil.rmtree(paths[key], ignore_errors=True)
    _write_bag(paths["bag"], jpegs, cam, compression)
    m = min(mem_frames, frames)
    swing = jpegs[:m] + jpegs[:m][::-1]  # forth and back: continuous motion when repeated
    _write_bag(paths["short"], jpegs[:m], cam, compression)
    _write_bag(paths["long"], [swing[k % len(swing)] for k in range(10 * m)], cam, compression)
    (d / "done").write_text("ok\n")
    return paths


# --------------------------------------------------------------------------------------------
# The chains


def vislog_recording(
    bag: Path, reference: Path, out_csv: Path, progress: Any = None, **frames_kw: Any
) -> dict:
    """What ``vislog estimate BAG --reference REF -o OUT.csv`` runs; stage times in s."""
    from vislog.estimation.pipeline import estimate_tracks
    from vislog.io.config.reference import load_reference
    from vislog.io.recording import open_recording, require_camera
    from vislog.io.tables import write_table
    from vislog.video.pipeline import track_frames
    from vislog.video.recording_frames import RecordingFrames

    t0 = time.perf_counter()
    with open_recording(bag) as rec:
        cam = require_camera(rec)
        ref = load_reference(reference)
        res = track_frames(
            RecordingFrames(rec, **frames_kw),
            cam,
            ref,
            reference_where=str(reference),
            progress=progress,
        )
    t1 = time.perf_counter()
    hwm_track = _status_kib("VmHWM")  # peak of reading + decoding + tracking
    est = estimate_tracks(res.tracks, cam, res.reference)
    t2 = time.perf_counter()
    write_table(out_csv, est.columns(), "csv")
    t3 = time.perf_counter()
    return {"track": t1 - t0, "estimate": t2 - t1, "write": t3 - t2, "total": t3 - t0,
            "frames": int(res.frame.size), "result": res, "pose_ok": int(est.pose_ok.sum()), "hwm_track_kib": hwm_track}  # fmt: skip


def cli_recording(bag: Path, reference: Path, out_csv: Path) -> dict:
    """``vislog estimate BAG --reference REF -o OUT.csv`` itself (``run_estimate``: tracking
    streamed batch by batch into the estimator); time in s."""
    from vislog.cli.estimate import run_estimate

    t0 = time.perf_counter()
    code = run_estimate(str(bag), reference=str(reference), out=str(out_csv), quiet=True)
    assert code == 0, code
    return {"total": time.perf_counter() - t0}


class _AnyReaderFrames:
    """The loop a user would write: rosbags AnyReader, deserialize, cv2.imdecode, in turn."""

    def __init__(self, bag: Path) -> None:
        self.name, self.width, self.height, self.fps = str(bag), 0, 0, 30.0
        self.frame_count, self.truncated, self.warnings = 0, False, []
        self._bag = bag

    def frames(self) -> Iterator[tuple[int, int, np.ndarray | None]]:
        import cv2
        from rosbags.highlevel import AnyReader

        with AnyReader([self._bag]) as reader:
            conns = [c for c in reader.connections if c.topic == IMAGE_TOPIC]
            for i, (c, _t, raw) in enumerate(reader.messages(connections=conns)):
                msg = reader.deserialize(raw, c.msgtype)
                t_ns = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
                yield i, t_ns, cv2.imdecode(msg.data, cv2.IMREAD_GRAYSCALE)


def user_loop(bag: Path, calib: Path, reference: Path, out_csv: Path) -> dict:
    from vislog.estimation.pipeline import estimate_tracks
    from vislog.io.config.calibration import load_calibration
    from vislog.io.config.reference import load_reference
    from vislog.io.tables import write_table
    from vislog.video.pipeline import track_frames

    t0 = time.perf_counter()
    cam = load_calibration(calib)
    res = track_frames(_AnyReaderFrames(bag), cam, load_reference(reference))
    est = estimate_tracks(res.tracks, cam, res.reference)
    write_table(out_csv, est.columns(), "csv")
    return {"total": time.perf_counter() - t0, "result": res}


def video_cli(video: Path, calib: Path, reference: Path, out_csv: Path) -> dict:
    from vislog.cli.estimate import run_estimate

    t0 = time.perf_counter()
    code = run_estimate(str(video), calib=str(calib), reference=str(reference), out=str(out_csv),
                        progress=False, quiet=True)  # fmt: skip
    assert code == 0
    return {"total": time.perf_counter() - t0}


def _stages(bag: Path, reference: Path, limit: int | None = None) -> dict:
    from vislog.io.config.reference import load_reference
    from vislog.io.recording import open_recording, require_camera
    from vislog.io.recording.images import decode
    from vislog.video.frontend import FrontEndConfig, PadTracker
    from vislog.video.pipeline import load_reference_image, reference_features
    from vislog.video.recording_frames import image_fields

    t0, c0 = time.perf_counter(), time.process_time()
    with open_recording(bag) as rec:
        cam = require_camera(rec)
        msgs = []
        for m in rec.iter_images():
            msgs.append(m)
            if limit is not None and len(msgs) >= limit:
                break
    t1, c1 = time.perf_counter(), time.process_time()
    grays = [decode(image_fields(m)) for m in msgs]
    t2, c2 = time.perf_counter(), time.process_time()
    ref = load_reference(reference)
    cfg = FrontEndConfig()
    ref, _ = reference_features(ref, load_reference_image(ref, str(reference)), cfg)
    tracker = PadTracker(load_reference_image(ref, str(reference)), ref.feature_ids, ref.uv_px,
                         cam, cfg)  # fmt: skip
    t3, c3 = time.perf_counter(), time.process_time()
    for g in grays:
        tracker.track(g)
    t4, c4 = time.perf_counter(), time.process_time()
    cpu = {"read": c1 - c0, "decode": c2 - c1, "track": c4 - c3}
    return {"read": t1 - t0, "decode": t2 - t1, "track": t4 - t3, "frames": len(msgs), "cpu": cpu,
            "total": t4 - t3 + t2 - t0}  # fmt: skip


def profile(bag: Path, reference: Path, out_csv: Path, top: int = 6) -> list[tuple[str, float]]:
    """Where the end-to-end run's time goes (cProfile, the calling thread only: decoding runs
    on the pool's threads): the ``top`` functions by own time, with their share."""
    import cProfile
    import pstats

    pr = cProfile.Profile()
    pr.enable()
    vislog_recording(bag, reference, out_csv)
    pr.disable()
    st = pstats.Stats(pr)
    rows = st.stats  # type: ignore[attr-defined]
    total = sum(v[2] for v in rows.values())
    best = sorted(rows.items(), key=lambda kv: -kv[1][2])[:top]
    return [(f"{Path(k[0]).name}:{k[2]}" if k[0] != "~" else k[2], v[2] / total) for k, v in best]


def _best(fn: Callable[[], dict], repeat: int) -> dict:
    """The run with the least ``total`` of ``repeat`` runs."""
    return min((fn() for _ in range(repeat)), key=lambda r: r["total"])


# --------------------------------------------------------------------------------------------
# Whole process beside the plain single-core loop


def plain_loop(jpegs: list[bytes], cv_threads: int = 1, points: str = "corners") -> dict:
    """``imdecode`` to gray + frame-to-frame ``calcOpticalFlowPyrLK`` (21x21, 3 levels) on 100
    points, one thread (``cv2.setNumThreads(cv_threads)``, restored after): ``points`` is
    ``"corners"`` (100 Shi-Tomasi corners, tracked on, re-detected when fewer than 50 survive)
    or ``"grid"`` (a fixed 10x10 grid, each frame from the previous one, as
    ``bench_images.py``'s stand-in for tracking); wall and CPU time in s."""
    import cv2

    before = cv2.getNumThreads()
    cv2.setNumThreads(cv_threads)
    grid = np.stack(np.meshgrid(np.linspace(100, 540, 10), np.linspace(80, 400, 10)), -1)
    grid = grid.reshape(-1, 1, 2).astype(np.float32)
    try:
        c0, t0 = time.process_time(), time.perf_counter()
        prev, pts = None, None
        for data in jpegs:
            gray = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
            if points == "grid":
                if prev is not None:
                    cv2.calcOpticalFlowPyrLK(prev, gray, grid, None, winSize=(21, 21), maxLevel=3)
                prev = gray
                continue
            if prev is not None and pts is not None and len(pts):
                nxt, st, _err = cv2.calcOpticalFlowPyrLK(
                    prev, gray, pts, None, winSize=(21, 21), maxLevel=3
                )
                pts = nxt[st.ravel() == 1].reshape(-1, 1, 2)
            if pts is None or len(pts) < 50:
                pts = cv2.goodFeaturesToTrack(gray, 100, 0.01, 10)
            prev = gray
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    finally:
        cv2.setNumThreads(before)
    return {"total": wall, "cpu": cpu}


def whole_process(
    bag: Path, reference: Path, out_csv: Path, threads: str | None, src: Path | None = None,
    extra: tuple[str, ...] = (),
) -> dict:  # fmt: skip
    """``python -m vislog estimate BAG --reference REF -o OUT`` in a fresh interpreter, with
    ``VISLOG_FRAME_THREADS=threads`` (None: unset) and the ``vislog`` package of ``src`` (None:
    this checkout's); wall and CPU time (children) in s."""
    env = {k: v for k, v in os.environ.items() if k != "VISLOG_FRAME_THREADS"}
    env["PYTHONPATH"] = str(src if src is not None else Path(__file__).resolve().parents[1])
    if threads is not None:
        env["VISLOG_FRAME_THREADS"] = threads
    cmd = [sys.executable, "-m", "vislog", "estimate", str(bag), "--reference", str(reference),
           "-o", str(out_csv), *extra]  # fmt: skip
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    # Run from the output's folder: ``python -m`` puts the working directory first on sys.path,
    # and a checkout's root there would shadow ``src``.
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env=env, cwd=out_csv.parent)  # fmt: skip
    threads_s = _watch_threads(p)
    out, err = p.communicate()
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise subprocess.CalledProcessError(p.returncode, cmd, out, err)
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return {"total": wall, "cpu": cpu, "summary": err.strip().splitlines()[-1],
            "threads_cpu": threads_s}  # fmt: skip


def _watch_threads(p: subprocess.Popen[str], every_s: float = 0.02) -> list[float]:
    """CPU time (user + system, s) of each thread of the running process ``p``, the main
    thread first, then the others from the most to the least: the last values read from
    ``/proc/PID/task/*/stat`` every ``every_s`` until it exits (a thread's last ``every_s``
    may be missed). Empty where ``/proc`` is not there."""
    tick = os.sysconf("SC_CLK_TCK")
    seen: dict[int, float] = {}
    while p.poll() is None:
        try:
            tids = os.listdir(f"/proc/{p.pid}/task")
        except OSError:
            break
        for tid in tids:
            try:
                stat = Path(f"/proc/{p.pid}/task/{tid}/stat").read_text()
            except OSError:
                continue
            f = stat[stat.rindex(")") + 2 :].split()
            seen[int(tid)] = (int(f[11]) + int(f[12])) / tick
        time.sleep(every_s)
    main = seen.pop(p.pid, 0.0)
    return [main, *sorted(seen.values(), reverse=True)] if seen or main else []


def process_comparison(
    paths: dict[str, Path], repeat: int, split_frames: int, before: Path | None = None
) -> dict:
    """Rounds of (plain loops, vislog default threads, vislog serial, and vislog of ``before``:
    a directory holding another version's ``vislog`` package), interleaved; the best of each,
    the ratios of the bests and the per-round ratios, and the split per phase."""
    from _recording_folder import bag_jpegs, write_folder

    bag, ref = paths["bag"], paths["reference"]
    jpegs = bag_jpegs(bag)
    F = len(jpegs)
    folder = write_folder(paths["dir"] / "folder", jpegs, T0_NS, PERIOD_NS)
    start = subprocess.run([sys.executable, "-c", "import time; t=time.perf_counter(); "
                            "import vislog.cli.main; print(time.perf_counter()-t)"],
                           capture_output=True, text=True, check=True)  # fmt: skip
    rounds: list[dict[str, dict]] = []
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "est.csv"
        for _ in range(repeat):
            load0 = os.getloadavg()[0]
            r = {"plain": plain_loop(jpegs), "plain_grid": plain_loop(jpegs, points="grid"),
                 "vislog": whole_process(bag, ref, csv, None),
                 "vislog_serial": whole_process(bag, ref, csv, "1"),
                 "vislog_folder": whole_process(folder, ref, csv, None,
                                                extra=("--calib", str(paths["calib"])))}  # fmt: skip
            if before is not None:
                r["vislog_before"] = whole_process(bag, ref, csv, None, before)
            r["load"] = {"start": load0, "end": os.getloadavg()[0]}
            rounds.append(r)
            print(f"  round: load {load0:.1f} -> {r['load']['end']:.1f}; "
                  + ", ".join(f"{k} {F / v['total']:.0f} frames/s (cpu {1e3 * v['cpu'] / F:.2f} ms/frame)"
                              for k, v in r.items() if k != "load"), flush=True)  # fmt: skip
            print("    threads, CPU ms/frame (main first): "
                  + "; ".join(f"{k} " + " ".join(f"{1e3 * c / F:.2f}" for c in v["threads_cpu"][:4])
                              for k, v in r.items() if isinstance(v, dict) and v.get("threads_cpu")),
                  flush=True)  # fmt: skip
        plain_mt = plain_loop(jpegs, cv_threads=cv2_default_threads())
    split = _stages(bag, ref, limit=split_frames)
    cases = ("plain", "plain_grid", "vislog", "vislog_serial", "vislog_folder") + (
        ("vislog_before",) if before is not None else ()
    )
    best = {k: min(r[k]["total"] for r in rounds) for k in cases}
    per_round = [r["plain"]["total"] / r["vislog"]["total"] for r in rounds]
    per_round_grid = [r["plain_grid"]["total"] / r["vislog"]["total"] for r in rounds]
    return {
        "frames": F, "rounds": rounds, "best_s": best,
        "fps": {k: F / v for k, v in best.items()},
        "ratio_best": best["plain"] / best["vislog"], "ratio_rounds": per_round,
        "ratio_grid_best": best["plain_grid"] / best["vislog"], "ratio_grid_rounds": per_round_grid,
        "cpu_ms": {k: 1e3 * min(r[k]["cpu"] for r in rounds) / F for k in cases},
        "serial_ratio_best": best["plain"] / best["vislog_serial"],
        "plain_opencv_threads_fps": F / plain_mt["total"],
        "import_s": float(start.stdout.strip()),
        "split_ms": {k: 1e3 * split[k] / split["frames"] for k in ("read", "decode", "track")},
        "split_cpu_ms": {k: 1e3 * v / split["frames"] for k, v in split["cpu"].items()},
        "split_frames": split["frames"],
    }  # fmt: skip


def cv2_default_threads() -> int:
    import cv2

    return int(cv2.getNumberOfCPUs())


def print_process(res: dict) -> None:
    F, fps = res["frames"], res["fps"]
    lo, hi = min(res["ratio_rounds"]), max(res["ratio_rounds"])
    print(f"whole process, {F} frames, best of {len(res['rounds'])} rounds:")
    print(f"  vislog estimate BAG (default threads): {fps['vislog']:6.0f} frames/s "
          f"(target >= 350: {'met' if fps['vislog'] >= 350 else 'NOT met'})")  # fmt: skip
    print(f"  vislog estimate BAG, VISLOG_FRAME_THREADS=1: {fps['vislog_serial']:6.0f} frames/s")
    print(f"  vislog estimate FOLDER (the same JPEGs, EuRoC cam0/): {fps['vislog_folder']:6.0f}")
    if "vislog_before" in fps:
        print(f"  vislog estimate BAG, the --before version: {fps['vislog_before']:6.0f} frames/s")
    print(f"  plain single-core loop (imdecode + LK, 100 corners): {fps['plain']:6.0f} frames/s; "
          f"with OpenCV's own threads {res['plain_opencv_threads_fps']:.0f}")  # fmt: skip
    print(f"  plain single-core loop, fixed 10x10 grid (bench_images.py): {fps['plain_grid']:6.0f} "
          "frames/s")  # fmt: skip
    print(f"  vislog / plain: {res['ratio_best']:.2f}x (best vs best; rounds {lo:.2f}-{hi:.2f}x; "
          f"target >= 1.6x); serial / plain {res['serial_ratio_best']:.2f}x")  # fmt: skip
    glo, ghi = min(res["ratio_grid_rounds"]), max(res["ratio_grid_rounds"])
    print(
        f"  vislog / plain grid loop: {res['ratio_grid_best']:.2f}x (rounds {glo:.2f}-{ghi:.2f}x)"
    )
    print("  CPU time, ms/frame (user + system, all threads; least of the rounds): "
          + ", ".join(f"{k} {v:.2f}" for k, v in res["cpu_ms"].items()))  # fmt: skip
    print(f"  start-up (import vislog.cli.main): {res['import_s']:.2f} s")
    best = min(res["rounds"], key=lambda r: r["vislog"]["total"])
    print(f"  the command's own summary (best round): {best['vislog']['summary']}")
    print(f"  split, ms/frame, each phase alone ({res['split_frames']} frames): "
          + ", ".join(f"{k} {v:.2f}" for k, v in res["split_ms"].items())
          + "; CPU " + ", ".join(f"{k} {v:.2f}" for k, v in res["split_cpu_ms"].items()))  # fmt: skip


# --------------------------------------------------------------------------------------------
# Memory (subprocesses)


def _status_kib(key: str) -> int:
    """``VmRSS`` (now) or ``VmHWM`` (peak) of this process, KiB. (``getrusage``'s ``ru_maxrss``
    survives ``exec``: a child would report its parent's peak.)"""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(f"{key}:"):
            return int(line.split()[1])
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def child(mode: str, bag: Path, reference: Path) -> None:
    """Run one case in this (fresh) process and print its memory as JSON (KiB): the RSS after
    the imports, the peak after the first tenth of the frames, the peak until every frame is
    tracked, and the peak at the end."""
    import cv2  # noqa: F401  (imports before the baseline)

    import vislog.estimation.pipeline
    import vislog.io.recording
    import vislog.video.pipeline
    import vislog.video.recording_frames

    base = _status_kib("VmRSS")
    tenth: list[int] = []

    def watch(done: int, total: int) -> None:
        if not tenth and done >= total / 10:
            tenth.append(_status_kib("VmHWM"))

    if mode == "stream":
        from vislog.io.recording import open_recording
        from vislog.video.recording_frames import RecordingFrames

        with open_recording(bag) as rec:
            frames = RecordingFrames(rec)
            n = 0
            for _i, _t, g in frames.frames():
                n += g is not None
                watch(n, frames.frame_count)
        tracked = _status_kib("VmHWM")
    elif mode == "cli":
        import vislog.cli.estimate  # noqa: F401  (imported before the baseline is read)

        with tempfile.TemporaryDirectory() as tmp:
            cli_recording(bag, reference, Path(tmp) / "est.csv")
            n = (Path(tmp) / "est.csv").read_text().count("\n") - 1
        tracked = _status_kib("VmHWM")
        tenth.append(tracked)  # no progress hook in the command's quiet run
    else:
        with tempfile.TemporaryDirectory() as tmp:
            r = vislog_recording(bag, reference, Path(tmp) / "est.csv", progress=watch)
            n, tracked = r["frames"], r["hwm_track_kib"]
    print(json.dumps({"frames": n, "baseline_kib": base, "peak_first_tenth_kib": tenth[0],
                      "peak_tracked_kib": tracked, "peak_kib": _status_kib("VmHWM")}))  # fmt: skip


def memory(paths: dict[str, Path], repeat: int) -> dict:
    """Each case ``repeat`` times in a fresh process (peaks differ by some MiB between runs:
    the threads' timing and glibc's arenas)."""
    out: dict[str, Any] = {}
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    for mode in ("stream", "e2e", "cli"):
        for key in ("short", "long"):
            cmd = [sys.executable, __file__, "--child", mode, str(paths[key]),
                   str(paths["reference"])]  # fmt: skip
            runs = []
            for _ in range(repeat):
                r = subprocess.run(cmd, capture_output=True, text=True, env=env, check=True)
                runs.append(json.loads(r.stdout.strip().splitlines()[-1]))
            out[f"{mode}_{key}"] = runs
    return out


def _mib(runs: list[dict], key: str) -> str:
    v = sorted(r[key] / 1024 for r in runs)
    return f"{v[len(v) // 2]:6.1f} ({v[0]:.1f}-{v[-1]:.1f})"


def print_memory(mem: dict) -> None:
    print("  memory, peak RSS MiB, median (min-max) of fresh processes:")
    for k, runs in mem.items():
        print(f"    {k:12s} {runs[0]['frames']:5d} frames: at the end {_mib(runs, 'peak_kib')}, "
              f"until tracked {_mib(runs, 'peak_tracked_kib')}, "
              f"after the first tenth {_mib(runs, 'peak_first_tenth_kib')}; "
              f"imports {_mib(runs, 'baseline_kib')}")  # fmt: skip


# --------------------------------------------------------------------------------------------


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=600, help="flight length (frames)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per case (best is reported)")
    ap.add_argument("--quality", type=int, default=90, help="JPEG quality")
    ap.add_argument("--compression", choices=("none", "zstd"), default="none")
    ap.add_argument("--mem-frames", type=int, default=300, help="short bag of the memory check")
    ap.add_argument("--mem-repeat", type=int, default=3, help="processes per memory case")
    ap.add_argument("--no-memory", action="store_true", help="skip the memory subprocesses")
    ap.add_argument(
        "--process",
        action="store_true",
        help="only the whole process beside the plain single-core loop",
    )
    ap.add_argument("--accuracy", action="store_true",
                    help="only the tracks' and poses' errors against the truth (and --before's)")  # fmt: skip
    ap.add_argument(
        "--before",
        type=Path,
        default=None,
        metavar="DIR",
        help="--process, --accuracy: also the vislog package in DIR (e.g. DIR from "
        "`git archive main vislog | tar -x -C DIR`)",
    )
    ap.add_argument("--split-frames", type=int, default=600,
                    help="frames of the per-phase split of --process")  # fmt: skip
    ap.add_argument("--child", nargs=3, metavar=("MODE", "BAG", "REF"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(args.child[0], Path(args.child[1]), Path(args.child[2]))
        return
    t = time.perf_counter()
    paths = make_data(args.frames, args.quality, args.compression, args.mem_frames)
    print(f"data: {paths['dir']} ({time.perf_counter() - t:.1f} s)")
    bag, ref, calib, video = paths["bag"], paths["reference"], paths["calib"], paths["video"]
    if args.accuracy:
        from _recording_accuracy import print_accuracy, run_child

        acc = {"this": run_child(bag, ref, args.frames, Path(__file__).resolve().parents[1])}
        if args.before is not None:
            acc["before"] = run_child(bag, ref, args.frames, args.before)
        for k, v in acc.items():
            print_accuracy(k, v)
        OUT.mkdir(parents=True, exist_ok=True)
        (OUT / "bench_recording_accuracy.json").write_text(json.dumps(acc, indent=2) + "\n")
        return
    if args.process:
        res = process_comparison(paths, args.repeat, args.split_frames, args.before)
        print_process(res)
        load = os.getloadavg()
        print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}, {os.cpu_count()} CPUs")
        OUT.mkdir(parents=True, exist_ok=True)
        res["loadavg"] = load
        (OUT / "bench_recording_process.json").write_text(json.dumps(res, indent=2) + "\n")
        return
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "est.csv"
        e2e = _best(lambda: vislog_recording(bag, ref, csv), args.repeat)
        cli = _best(lambda: cli_recording(bag, ref, csv), args.repeat)
        stages = _best(lambda: _stages(bag, ref), args.repeat)
        loop = _best(lambda: user_loop(bag, calib, ref, csv), args.repeat)
        vid = _best(lambda: video_cli(video, calib, ref, csv), args.repeat)
        prof = profile(bag, ref, csv)
    a, b = e2e.pop("result").tracks, loop.pop("result").tracks
    same = all(np.array_equal(getattr(a, k), getattr(b, k), equal_nan=True)
               for k in ("t_ns", "frame", "feature_id", "u_px", "v_px"))  # fmt: skip
    F = e2e["frames"]
    mib = sum(f.stat().st_size for f in bag.rglob("*") if f.is_file()) / 2**20
    print(f"bag: {F} frames 640x480 JPEG q{args.quality}, {mib:.1f} MiB, "
          f"chunks {args.compression}; pose ok {e2e['pose_ok']}")  # fmt: skip
    rate = {
        "end_to_end": F / e2e["total"],
        "cli": F / cli["total"],
        "user_loop": F / loop["total"],
        "video_cli": F / vid["total"],
        "read": stages["frames"] / stages["read"],
        "decode": stages["frames"] / stages["decode"],
        "track": stages["frames"] / stages["track"],
        "estimate": F / e2e["estimate"],
        "write": F / e2e["write"],
    }
    print(f"end to end (bag -> est.csv): {rate['end_to_end']:8.0f} frames/s "
          f"(target >= 200: {'met' if rate['end_to_end'] >= 200 else 'NOT met'})")  # fmt: skip
    print(f"  vislog estimate BAG itself (run_estimate, streamed): {rate['cli']:6.0f} frames/s")
    print(f"  user loop (AnyReader + imdecode + same tracker): {rate['user_loop']:6.0f} frames/s"
          f"  -> vislog {rate['end_to_end'] / rate['user_loop']:.2f}x; tracks equal: {same}")  # fmt: skip
    print(f"  vislog estimate VIDEO (mp4v):                   {rate['video_cli']:6.0f} frames/s"
          f"  -> bag/video {rate['end_to_end'] / rate['video_cli']:.2f}x")  # fmt: skip
    ms = {k: 1e3 * v / F for k, v in (("read", stages["read"]), ("decode", stages["decode"]),
          ("track", stages["track"]), ("estimate", e2e["estimate"]), ("write", e2e["write"]))}  # fmt: skip
    print("  split, ms/frame (each stage alone, sequential): "
          + ", ".join(f"{k} {v:.2f}" for k, v in ms.items())
          + f"; sum {sum(ms.values()):.2f}, end to end {1e3 * e2e['total'] / F:.2f}")  # fmt: skip
    print("  profile (calling thread, own time): "
          + ", ".join(f"{name} {share:.0%}" for name, share in prof))  # fmt: skip
    mem = {} if args.no_memory else memory(paths, args.mem_repeat)
    if mem:
        print_memory(mem)
    load = os.getloadavg()
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}, {os.cpu_count()} CPUs")
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "bench_recording.json").write_text(json.dumps({
        "frames": F, "quality": args.quality, "compression": args.compression, "bag_mib": mib,
        "frames_per_s": rate, "ms_per_frame": ms, "tracks_equal_user_loop": same,
        "profile": prof, "memory": mem, "loadavg": load, "cpus": os.cpu_count(),
    }, indent=2) + "\n")  # fmt: skip


if __name__ == "__main__":
    main()
