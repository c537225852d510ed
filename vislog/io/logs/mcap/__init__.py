"""vislog track logs in MCAP: writing, lenient reading, and a summary for ``vislog info``.

Layout (``docs/log-format.md``): profile ``""``, JSON messages with ``jsonschema`` schemas,
zstd chunks of 1 MiB, ``library = "vislog <version>"``, messages in time order with
``log_time = publish_time = t_ns``:

========================== ============================== =======================================
topic                      schema                         content
========================== ============================== =======================================
``/vislog/tracks``         ``vislog.FeatureTracks``       one message per camera frame
``/camera/calibration``    ``foxglove.CameraCalibration`` one message (K, D, R, P row-major)
``/vislog/reference``      ``vislog.Reference``           one message; image as a PNG attachment
``/vislog/truth/pose``     ``foxglove.PoseInFrame``       ``pad_ned``: p_w_b, q_w_b (xyzw)
``/vislog/truth/twist``    ``vislog.TwistInFrame``        ``body_frd``: v_b, omega_b
``/vislog/estimate/pose``  ``foxglove.PoseInFrame``       as truth
``/vislog/estimate/twist`` ``vislog.TwistInFrame``        as truth
``/vislog/estimate/status`` ``vislog.EstimateStatus``     frame, pose_status, velocity_status
``/vislog/controls``       ``vislog.HelicopterControls``  simulator inputs
========================== ============================== =======================================

Foxglove quaternions are ``(x, y, z, w)``; vislog's are ``(w, x, y, z)``: the conversion happens
in :mod:`~vislog.io.logs.mcap.encode` and :mod:`~vislog.io.logs.mcap.decode` only. NaN values are written
as JSON ``null`` and read back as NaN.

Modules:

- :mod:`~vislog.io.logs.mcap.records`: :class:`LogData` and the other records, :data:`MCAP_MAGIC`.
- :mod:`~vislog.io.logs.mcap.scanner`: one linear pass over the records; a file cut mid-chunk or
  never finished still yields every complete message, with ``truncated=True``.
- :mod:`~vislog.io.logs.mcap.decode` / :mod:`~vislog.io.logs.mcap.encode`: JSON payloads <-> arrays
  (tracks through pyarrow's JSON reader where they have the plain layout, else orjson).
- :mod:`~vislog.io.logs.mcap.ros2`: ROS 2 bags in MCAP (``sensor_msgs/msg/CameraInfo``,
  ``geometry_msgs/msg/PoseStamped``).
- :mod:`~vislog.io.logs.mcap.reader`: :func:`read_log`; :mod:`~vislog.io.logs.mcap.info`:
  :func:`log_info`; :mod:`~vislog.io.logs.mcap.writer`: :func:`write_log` and the record writer.

Opening an input whose kind is not known (MCAP or CSV, a path, stdin or a pipe) is
:func:`vislog.io.logs.read.read_input`'s job.
"""

from vislog.io.logs.mcap.info import log_info
from vislog.io.logs.mcap.reader import read_log
from vislog.io.logs.mcap.records import (
    CHUNK_SIZE,
    LIBRARY,
    MCAP_MAGIC,
    LogData,
    Passthrough,
    RawAttachment,
    RawChannel,
    TopicInfo,
    is_mcap,
)
from vislog.io.logs.mcap.writer import write_log

__all__ = [
    "CHUNK_SIZE",
    "LIBRARY",
    "MCAP_MAGIC",
    "LogData",
    "Passthrough",
    "RawAttachment",
    "RawChannel",
    "TopicInfo",
    "is_mcap",
    "log_info",
    "read_log",
    "write_log",
]
