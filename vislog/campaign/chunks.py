"""The chunk job that campaign workers run: :func:`vislog.campaign.jobs.run_chunk` with images.

:mod:`vislog.campaign.jobs` stays free of OpenCV (its import contract), so the image-based
camera of ``vision = "images"`` runs (:func:`vislog.video.sim_camera.image_measurement_source`)
is made here, one per chunk (its runs share the renderer), and handed to it.
"""

from __future__ import annotations

from typing import Any

from vislog.campaign.grid import RunSpec

__all__ = ["run_chunk"]


def run_chunk(specs: list[RunSpec]) -> list[tuple[str, dict[str, Any]]]:
    """Fly a chunk of runs of one condition (:func:`vislog.campaign.jobs.run_chunk`)."""
    from vislog.campaign.jobs import run_chunk as run_points_or_images
    from vislog.video.sim_camera import image_measurement_source

    return run_points_or_images(specs, images=image_measurement_source())
