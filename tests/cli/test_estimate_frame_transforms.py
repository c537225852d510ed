"""``vislog estimate LOG -o est.mcap`` carries ``foxglove.FrameTransforms`` (pad -> body -> camera).

Read back with the ``mcap`` library's reader and ``json`` (independent of vislog's reader); the
transforms are compared with the estimate table written by the same command as CSV, and the
camera transform with the mount of the log's reference.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from mcap.reader import make_reader

from vislog.geometry.so3 import matrix_from_quat_wxyz
from vislog.io.logs.mcap import read_log

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "sample_data" / "landing.mcap"


@pytest.fixture(scope="module")
def outputs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp("tf")
    for name in ("est.mcap", "est.csv"):
        subprocess.run(
            [sys.executable, "-m", "vislog", "estimate", str(SAMPLE), "-o", str(d / name)],
            check=True,
            capture_output=True,
        )
    return d / "est.mcap", d / "est.csv"


def test_frame_transforms_at_every_estimate_time(outputs: tuple[Path, Path]) -> None:
    mcap_path, csv_path = outputs
    est = pd.read_csv(csv_path)
    ok = est["pose_status"] == "ok"
    assert ok.sum() > 100
    with mcap_path.open("rb") as fh:
        reader = make_reader(fh)
        schemas = {
            ch.topic: reader.get_summary().schemas[ch.schema_id].name
            for ch in reader.get_summary().channels.values()
        }
        msgs = [
            (m.log_time, json.loads(m.data))
            for _, _, m in reader.iter_messages(topics=["/vislog/estimate/tf"])
        ]
    assert schemas["/vislog/estimate/tf"] == "foxglove.FrameTransforms"
    t_ns = np.array([t for t, _ in msgs])
    np.testing.assert_array_equal(t_ns, est.loc[ok, "t_ns"].to_numpy())

    ref = read_log(SAMPLE).reference
    assert ref is not None
    sel = est[ok].reset_index(drop=True)
    for k, (t, m) in enumerate(msgs):
        tfs = m["transforms"]
        assert [(x["parent_frame_id"], x["child_frame_id"]) for x in tfs] == [
            ("pad_ned", "body_frd"),
            ("body_frd", "camera_optical"),
        ]
        assert tfs[0]["timestamp"]["sec"] * 10**9 + tfs[0]["timestamp"]["nsec"] == t
        body, cam = tfs
        tr = body["translation"]
        np.testing.assert_allclose(
            [tr["x"], tr["y"], tr["z"]], sel.loc[k, ["x_m", "y_m", "z_m"]], rtol=0, atol=1e-9
        )
        r = body["rotation"]
        R = matrix_from_quat_wxyz(np.array([r["w"], r["x"], r["y"], r["z"]]))
        R_csv = matrix_from_quat_wxyz(sel.loc[k, ["qw", "qx", "qy", "qz"]].to_numpy(float))
        np.testing.assert_allclose(R, R_csv, atol=1e-9)
        c = cam["rotation"]
        R_b_c = matrix_from_quat_wxyz(np.array([c["w"], c["x"], c["y"], c["z"]]))
        np.testing.assert_allclose(R_b_c, ref.R_b_c, atol=1e-12)
        ct = cam["translation"]
        np.testing.assert_allclose([ct["x"], ct["y"], ct["z"]], ref.p_b_c, atol=1e-12)


def test_field_names_are_foxglove_sdk_s(outputs: tuple[Path, Path]) -> None:
    """The JSON keys are the fields of foxglove-sdk's own FrameTransforms schema (protobuf)."""
    from foxglove.messages import FrameTransforms
    from google.protobuf import descriptor_pb2

    schema = FrameTransforms.get_schema()
    fds = descriptor_pb2.FileDescriptorSet.FromString(bytes(schema.data))
    fields = {m.name: [f.name for f in m.field] for fd in fds.file for m in fd.message_type}
    with outputs[0].open("rb") as fh:
        _, _, msg = next(make_reader(fh).iter_messages(topics=["/vislog/estimate/tf"]))
    m = json.loads(msg.data)
    assert list(m) == fields["FrameTransforms"]
    for tf in m["transforms"]:
        assert list(tf) == fields["FrameTransform"]
        assert list(tf["translation"]) == fields["Vector3"]
        assert list(tf["rotation"]) == fields["Quaternion"]
