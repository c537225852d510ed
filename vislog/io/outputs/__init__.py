"""Products that vislog only writes: a simulated landing's files and a ROS 2 bag of estimates.

- :mod:`vislog.io.outputs.simulation`: ``vislog simulate``'s MCAP log, CSV folder, summary,
  reference image and camera video (with its renderer).
- :mod:`vislog.io.outputs.ros2_bag`: ``vislog estimate -o DIR --format ros2``, the per-frame
  table as a rosbag2 directory (MCAP storage).
"""
