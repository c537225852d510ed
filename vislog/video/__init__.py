"""Video ingest: camera video + reference image -> feature tracks (OpenCV front end).

Submodules (import them directly; this package imports nothing heavy):

- :mod:`vislog.video.reader`: frames and time stamps from a video file (``cv2.VideoCapture``),
  with buffer reuse and truncation detection.
- :mod:`vislog.video.frontend`: reference features, descriptor matching for (re-)detection,
  pyramidal KLT refinement against the warped reference image, outlier rejection by the
  homography to the reference, tracks with reference ids.
- :mod:`vislog.video.annotate`: Foxglove ``CompressedImage`` + ``ImageAnnotations`` MCAP of the
  tracked frames.

This layer may import OpenCV; the numpy core (``vislog.geometry``, ``vislog.estimation``, ...)
does not. The method and its accuracy are documented in ``docs/video.md``.
"""
