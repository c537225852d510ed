"""Reading flight recordings: ROS 1 bags, rosbag2 (MCAP or sqlite3) and Foxglove MCAP files.

:func:`open_recording` returns a :class:`Recording`: the topic inventory, the topics vislog
uses (images, calibration, truth; see :mod:`vislog.io.recording.recording` for the rules), a
stream of undecoded :class:`ImageMessage` in ``header.stamp`` order, the camera calibration
(:func:`require_camera` raises the error naming ``--calib``) and the truth in the pad frame.
The recorder's ``log_time`` is never a time base.
"""

from vislog.io.recording._source import SourceTopic
from vislog.io.recording.recording import (
    ImageMessage,
    Recording,
    is_recording,
    open_recording,
    require_camera,
)

__all__ = [
    "ImageMessage",
    "Recording",
    "SourceTopic",
    "is_recording",
    "open_recording",
    "require_camera",
]
