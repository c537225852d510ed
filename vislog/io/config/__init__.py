"""What a command is told about the camera and the pad, read and written as YAML.

- :mod:`vislog.io.config.calibration`: camera calibrations (ROS/OpenCV, Kalibr, Foxglove) read
  into :class:`vislog.geometry.camera.CameraModel`, and the ``camera.yaml`` vislog writes.
- :mod:`vislog.io.config.reference`: the reference-image / pad description (``reference.yaml``)
  read into :class:`vislog.data.Reference`, and written by ``vislog pad`` and ``simulate``.
"""
