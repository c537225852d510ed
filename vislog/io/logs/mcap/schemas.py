"""JSON schemas (``jsonschema`` encoding) of vislog's MCAP channels, and the topic names.

The Foxglove schemas (``foxglove.CameraCalibration``, ``foxglove.PoseInFrame``) are minimal
versions with the exact field names of foxglove-sdk ``schemas/jsonschema`` (MIT License,
Copyright Foxglove Technologies Inc.), so Foxglove recognises them by name. The ``vislog.*``
schemas are ours; units and frames are in each field's ``description``.
"""

from __future__ import annotations

from typing import Any

import orjson

__all__ = [
    "SCHEMAS",
    "TOPIC_CALIBRATION",
    "TOPIC_CONTROLS",
    "TOPIC_ESTIMATE_POSE",
    "TOPIC_ESTIMATE_STATUS",
    "TOPIC_ESTIMATE_TF",
    "TOPIC_ESTIMATE_TWIST",
    "TOPIC_REFERENCE",
    "TOPIC_SCHEMAS",
    "TOPIC_TRACKS",
    "TOPIC_TRUTH_POSE",
    "TOPIC_TRUTH_TWIST",
    "schema_bytes",
]

TOPIC_TRACKS = "/vislog/tracks"
TOPIC_CALIBRATION = "/camera/calibration"
TOPIC_REFERENCE = "/vislog/reference"
TOPIC_TRUTH_POSE = "/vislog/truth/pose"
TOPIC_TRUTH_TWIST = "/vislog/truth/twist"
TOPIC_ESTIMATE_POSE = "/vislog/estimate/pose"
TOPIC_ESTIMATE_TWIST = "/vislog/estimate/twist"
TOPIC_ESTIMATE_STATUS = "/vislog/estimate/status"
TOPIC_CONTROLS = "/vislog/controls"
#: ``foxglove.FrameTransforms`` of the estimate MCAP: pad -> body -> camera.
TOPIC_ESTIMATE_TF = "/vislog/estimate/tf"

#: Frame ids written in PoseInFrame / TwistInFrame messages.
FRAME_PAD = "pad_ned"
FRAME_BODY = "body_frd"
#: The camera frame (x right, y down, z along the optical axis), as in CameraCalibration.
FRAME_CAMERA = "camera_optical"

_TIME: dict[str, Any] = {
    "type": "object",
    "title": "time",
    "description": "Timestamp: seconds and nanoseconds since the log's epoch",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
}


def _num_array(desc: str, n: int | None = None) -> dict[str, Any]:
    out: dict[str, Any] = {
        "type": "array",
        "items": {"type": ["number", "null"]},
        "description": desc,
    }
    if n is not None:
        out["minItems"] = out["maxItems"] = n
    return out


def _xyz(desc: str, *, w: bool = False) -> dict[str, Any]:
    keys = ("x", "y", "z", "w") if w else ("x", "y", "z")
    return {
        "type": "object",
        "description": desc,
        "properties": {k: {"type": ["number", "null"]} for k in keys},
    }


_POSE_IN_FRAME: dict[str, Any] = {
    "title": "foxglove.PoseInFrame",
    "description": "A timestamped pose for an object or reference frame in 3D space",
    "$comment": "Field names from foxglove-sdk schemas/jsonschema (MIT, Foxglove Technologies)",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "frame_id": {
            "type": "string",
            "description": "Frame of reference for pose position and orientation",
        },
        "pose": {
            "type": "object",
            "description": "Pose in 3D space",
            "properties": {
                "position": _xyz("Point denoting position in 3D space (m)"),
                "orientation": _xyz("Quaternion denoting orientation in 3D space", w=True),
            },
        },
    },
}

_FRAME_TRANSFORMS: dict[str, Any] = {
    "title": "foxglove.FrameTransforms",
    "description": "An array of FrameTransform messages",
    "$comment": "Field names from foxglove-sdk schemas/jsonschema (MIT, Foxglove Technologies)",
    "type": "object",
    "properties": {
        "transforms": {
            "type": "array",
            "description": "Array of transforms",
            "items": {
                "title": "foxglove.FrameTransform",
                "description": "A transform between two reference frames in 3D space",
                "type": "object",
                "properties": {
                    "timestamp": _TIME,
                    "parent_frame_id": {
                        "type": "string",
                        "description": "Name of the parent frame",
                    },
                    "child_frame_id": {"type": "string", "description": "Name of the child frame"},
                    "translation": _xyz("Child frame origin in the parent frame (m)"),
                    "rotation": _xyz("Rotation from the child frame to the parent frame", w=True),
                },
            },
        }
    },
}

_CAMERA_CALIBRATION: dict[str, Any] = {
    "title": "foxglove.CameraCalibration",
    "description": "Camera calibration parameters",
    "$comment": "Field names from foxglove-sdk schemas/jsonschema (MIT, Foxglove Technologies)",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "frame_id": {"type": "string", "description": "Frame of reference for the camera"},
        "width": {"type": "integer", "minimum": 0, "description": "Image width (px)"},
        "height": {"type": "integer", "minimum": 0, "description": "Image height (px)"},
        "distortion_model": {
            "type": "string",
            "description": "Name of distortion model: plumb_bob, rational_polynomial, kannala_brandt",
        },
        "D": _num_array("Distortion parameters"),
        "K": _num_array("Intrinsic camera matrix (3x3 row-major), px", 9),
        "R": _num_array("Rectification matrix (3x3 row-major)", 9),
        "P": _num_array("Projection/camera matrix (3x4 row-major), px", 12),
    },
}

_FEATURE_TRACKS: dict[str, Any] = {
    "title": "vislog.FeatureTracks",
    "description": "Feature observations of one camera frame (pixels: column, row; distorted)",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "frame": {"type": "integer", "description": "Camera frame index"},
        "ids": {"type": "array", "items": {"type": "integer"}, "description": "Feature ids"},
        "u_px": _num_array("Column of each feature, px (null = not finite)"),
        "v_px": _num_array("Row of each feature, px (null = not finite)"),
        "du_pxps": _num_array("Optional: measured image velocity du/dt, px/s"),
        "dv_pxps": _num_array("Optional: measured image velocity dv/dt, px/s"),
        "sigma_px": _num_array(
            "Optional: standard deviation of each feature's pixel position per axis, px "
            "(null = unknown)"
        ),
    },
    "required": ["timestamp", "frame", "ids", "u_px", "v_px"],
}

_REFERENCE: dict[str, Any] = {
    "title": "vislog.Reference",
    "description": "The reference image c0 of the pad (Shakernia et al. 1999, section 3)",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "distance_m": {"type": "number", "description": "d0: distance of c0 to the pad plane, m"},
        "normal_c0": _num_array("Unit pad normal in c0, camera toward pad", 3),
        "ids": {"type": "array", "items": {"type": "integer"}, "description": "Feature ids"},
        "u_px": _num_array("Column of each feature in the reference image, px"),
        "v_px": _num_array("Row of each feature in the reference image, px"),
        "p_w_c0_m": _num_array("Position of c0 in the pad frame w (NED), m", 3),
        "q_w_c0": _num_array("Orientation R_w_c0 as a Hamilton quaternion (qw, qx, qy, qz)", 4),
        "R_w_c0": _num_array("R_w_c0, 3x3 row-major (exact; preferred over q_w_c0)", 9),
        "q_b_c": _num_array("Camera mount R_b_c as a Hamilton quaternion (qw, qx, qy, qz)", 4),
        "R_b_c": _num_array("R_b_c, 3x3 row-major (exact; preferred over q_b_c)", 9),
        "p_b_c_m": _num_array("Camera position in the body frame (FRD), m", 3),
        "image_name": {
            "type": ["string", "null"],
            "description": "Name of the MCAP attachment holding the reference image (PNG)",
        },
    },
    "required": ["timestamp", "distance_m", "ids", "u_px", "v_px"],
}

_TWIST_IN_FRAME: dict[str, Any] = {
    "title": "vislog.TwistInFrame",
    "description": "Body velocities: linear v_b = R_w_b^T dp_w_b/dt (m/s), angular omega_b (rad/s)",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "frame_id": {"type": "string", "description": "Frame the vectors are expressed in"},
        "linear": _xyz("Linear velocity, m/s"),
        "angular": _xyz("Angular velocity, rad/s"),
    },
}

_ESTIMATE_STATUS: dict[str, Any] = {
    "title": "vislog.EstimateStatus",
    "description": "Per-frame estimator status (vislog.estimation.status names)",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "frame": {"type": "integer"},
        "pose_status": {"type": "string"},
        "velocity_status": {"type": "string"},
    },
}

_CONTROLS: dict[str, Any] = {
    "title": "vislog.HelicopterControls",
    "description": "Helicopter inputs of the simulator (Shakernia et al. 1999, section 5)",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "T_M_N": {"type": ["number", "null"], "description": "Main rotor thrust, N"},
        "T_T_N": {"type": ["number", "null"], "description": "Tail rotor thrust, N"},
        "a1s_rad": {"type": ["number", "null"], "description": "Longitudinal flapping angle, rad"},
        "b1s_rad": {"type": ["number", "null"], "description": "Lateral flapping angle, rad"},
    },
}

#: Schema name -> JSON schema.
SCHEMAS: dict[str, dict[str, Any]] = {
    "vislog.FeatureTracks": _FEATURE_TRACKS,
    "foxglove.CameraCalibration": _CAMERA_CALIBRATION,
    "vislog.Reference": _REFERENCE,
    "foxglove.PoseInFrame": _POSE_IN_FRAME,
    "vislog.TwistInFrame": _TWIST_IN_FRAME,
    "vislog.EstimateStatus": _ESTIMATE_STATUS,
    "vislog.HelicopterControls": _CONTROLS,
    "foxglove.FrameTransforms": _FRAME_TRANSFORMS,
}

#: Topic -> schema name (a contract of vislog's MCAP layout).
TOPIC_SCHEMAS: dict[str, str] = {
    TOPIC_TRACKS: "vislog.FeatureTracks",
    TOPIC_CALIBRATION: "foxglove.CameraCalibration",
    TOPIC_REFERENCE: "vislog.Reference",
    TOPIC_TRUTH_POSE: "foxglove.PoseInFrame",
    TOPIC_TRUTH_TWIST: "vislog.TwistInFrame",
    TOPIC_ESTIMATE_POSE: "foxglove.PoseInFrame",
    TOPIC_ESTIMATE_TWIST: "vislog.TwistInFrame",
    TOPIC_ESTIMATE_STATUS: "vislog.EstimateStatus",
    TOPIC_CONTROLS: "vislog.HelicopterControls",
    TOPIC_ESTIMATE_TF: "foxglove.FrameTransforms",
}


def schema_bytes(name: str) -> bytes:
    """The ``jsonschema`` bytes registered for schema ``name`` (deterministic key order)."""
    return orjson.dumps(SCHEMAS[name], option=orjson.OPT_SORT_KEYS)


#: Ship-deck pose of a deck landing (``vislog simulate --deck-sea-state``), in the inertial NED
#: frame :data:`FRAME_NED`.
TOPIC_DECK_POSE = "/vislog/deck/pose"
FRAME_NED = "ned"
TOPIC_SCHEMAS[TOPIC_DECK_POSE] = "foxglove.PoseInFrame"
