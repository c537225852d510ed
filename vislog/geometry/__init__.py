"""Geometry on stacks of arrays: rotations (SO(3)), frames and the pinhole camera. numpy only."""
