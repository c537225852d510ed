"""A printable pad at true physical size: PNG, PDF or SVG (``vislog pad``).

The page is the pad's square, ``S = board.pad_size_m`` on a side, laid by the pinned convention of
:mod:`vislog.geometry.board`: the page's top edge is north (+x of ``w``), its right edge east
(+y), its centre the pad origin. Page coordinates here are metres from the top-left corner:
``u = y + S/2`` to the right, ``v = S/2 - x`` down.

- **PDF**: one page whose MediaBox is ``S / 0.0254 * 72`` points square; markers and ruler are
  filled rectangles (vector, exact), the label in Helvetica.
- **SVG**: ``width``/``height`` in mm (``S * 1000``), ``viewBox`` in mm.
- **PNG**: ``N = round(S / 0.0254 * dpi)`` pixels square covering exactly the pad, ``N / S`` pixels
  per metre written in the ``pHYs`` chunk, so that image viewers print it at true size.

Marker bits come from :func:`vislog.io.tags.marker_bitmap` (one pixel per cell): OpenCV's
``cv2.aruco.generateImageMarker`` for its dictionaries (a one-cell black border), the AprilTag
library's code table for AprilTag 3 families, whose print is ``total_width / width_at_border``
times the marker's size; a marker nested in a ``tagCustom48h12``'s white centre is drawn there. A ruler bar of a round length in mm with its label lies
where :class:`~vislog.geometry.board.PadLayout` leaves room outside every quiet zone.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass

import numpy as np

from vislog.geometry.board import Charuco, Chessboard, PadLayout, marker_cells, marker_count
from vislog.io.tags import aruco_dictionary, marker_bitmap

__all__ = [
    "PAGE_FORMATS",
    "PadPage",
    "charuco_page",
    "chessboard_page",
    "pad_page",
    "render_pdf",
    "render_png",
    "render_svg",
]

#: File suffixes ``vislog pad`` writes.
PAGE_FORMATS = (".png", ".pdf", ".svg")

_INCH_M = 0.0254
_RULER_MM = (1000, 500, 200, 100, 50, 20, 10, 5)


@dataclass(frozen=True, slots=True)
class PadPage:
    """What to draw: black rectangles and one text label, in metres from the page's top-left.

    Attributes
    ----------
    size_m : float
        Side of the square page, m.
    rects : (R, 4) float64
        ``(u, v, width, height)`` of each black rectangle, m.
    label : str
        The ruler's label (``"100 mm"``), empty without a ruler.
    label_uv_m : (2,) float64
        Left end of the label's baseline, m.
    label_height_m : float
        Cap height of the label, m.
    ruler_mm : int
        The ruler's length, mm (0 when the pad is too small for one).
    """

    size_m: float
    rects: np.ndarray
    label: str
    label_uv_m: np.ndarray
    label_height_m: float
    ruler_mm: int


def _marker_rects(layout: PadLayout) -> list[tuple[float, float, float, float]]:
    b = layout.board
    S = b.pad_size_m
    printed, border = marker_cells(b.dictionary)
    rects = []
    for mid, (x, y), size in zip(b.marker_ids, b.centres_m, b.sizes_m, strict=True):
        img = marker_bitmap(b.dictionary, int(mid))
        cells = img.shape[0]
        s = size * printed / border  # the print's side
        cell = s / cells
        u0, v0 = y - s / 2 + S / 2, S / 2 - (x + s / 2)
        for i in range(cells):
            black = np.concatenate([[False], img[i] < 128, [False]])
            edges = np.flatnonzero(np.diff(black.astype(np.int8)))
            for j0, j1 in zip(edges[::2], edges[1::2], strict=True):
                rects.append((u0 + j0 * cell, v0 + i * cell, (j1 - j0) * cell, cell))
    return rects


def pad_page(layout: PadLayout) -> PadPage:
    """The drawing of ``layout``: marker cells, the ruler (bar, end and 10 mm ticks), its label."""
    return _with_ruler(
        layout.board.pad_size_m, _marker_rects(layout), layout.ruler_x_m, layout.ruler_y_m,
        layout.ruler_room_m,
    )  # fmt: skip


def chessboard_page(board: Chessboard) -> PadPage:
    """A printable chessboard of ``board`` (OpenCV's pattern), centred on a square page.

    ``(cols + 1) x (rows + 1)`` squares of ``square_m`` (``row_spacing_m`` high), the top-left
    one black (square ``(i, j)``, row ``i`` from the top, black when ``i + j`` is even), so that
    the inner corners are :class:`~vislog.geometry.board.Chessboard`'s, centred on the page
    centre; the page's side is ``max(cols + 3, rows + 5)`` squares (a white margin of at least
    one square, two below, where the ruler lies).
    """
    s, t = board.square_m, board.row_spacing_m
    nx, ny = board.cols + 1, board.rows + 1
    S = max((nx + 2) * s, (ny + 4) * t)
    u0, v0 = (S - nx * s) / 2, (S - ny * t) / 2
    rects = [
        (u0 + j * s, v0 + i * t, s, t) for i in range(ny) for j in range(nx) if (i + j) % 2 == 0
    ]
    margin = (S - ny * t) / 2
    return _with_ruler(
        S, rects, -(ny * t / 2 + margin / 2), np.array([-nx * s / 2, nx * s / 2]), 0.8 * margin
    )


def charuco_page(board: Charuco) -> PadPage:
    """A printable ChArUco board of ``board`` (OpenCV's layout), centred on a square page.

    The layout is OpenCV's own: ``cv2.aruco.CharucoBoard((squares_x, squares_y), square_m,
    marker_m, dictionary)`` with ``setLegacyPattern(legacy)``, whose ``getObjPoints`` place each
    marker (its top-left corner first, in the board frame: x right, y down the print, origin at
    the board's top-left) and ``getIds`` name them. The squares without a marker are black;
    each marker is ``cv2.aruco.generateImageMarker``'s (:func:`vislog.io.tags.marker_bitmap`)
    upright at its place, as ``CharucoBoard.generateImage`` draws it. The board's top-left is at
    ``((S - W) / 2, (S - H) / 2)`` of the page (``W = squares_x s``, ``H = squares_y s``), so the
    ChArUco corners are :class:`~vislog.geometry.board.Charuco`'s; the page's side is
    ``max(W + 2 s, H + 4 s)`` (a white margin of at least one square, two below, where the
    ruler lies).

    Raises
    ------
    ValueError
        More markers (``squares_x squares_y / 2``, rounded down) than the dictionary has.
    """
    import cv2

    s, m = board.square_m, board.marker_m
    nx, ny = board.squares_x, board.squares_y
    count = marker_count(board.dictionary)
    if nx * ny // 2 > count:
        raise ValueError(
            f"a {nx} x {ny} ChArUco board has {nx * ny // 2} markers and {board.dictionary} "
            f"only {count}: fewer squares or a larger dictionary"
        )
    cvb = cv2.aruco.CharucoBoard((nx, ny), s, m, aruco_dictionary(board.dictionary))
    cvb.setLegacyPattern(board.legacy)
    W, H = nx * s, ny * s
    S = max(W + 2 * s, H + 4 * s)
    u0, v0 = (S - W) / 2, (S - H) / 2
    rects: list[tuple[float, float, float, float]] = []
    with_marker = set()
    for mid, obj in zip(np.asarray(cvb.getIds()).ravel(), cvb.getObjPoints(), strict=True):
        tl = np.asarray(obj, dtype=np.float64).reshape(4, 3)[0, :2]
        with_marker.add((int((tl[1] + m / 2) // s), int((tl[0] + m / 2) // s)))
        img = marker_bitmap(board.dictionary, int(mid))
        cell = m / img.shape[0]
        for i in range(img.shape[0]):
            black = np.concatenate([[False], img[i] < 128, [False]])
            edges = np.flatnonzero(np.diff(black.astype(np.int8)))
            for j0, j1 in zip(edges[::2], edges[1::2], strict=True):
                rects.append(
                    (u0 + tl[0] + j0 * cell, v0 + tl[1] + i * cell, (j1 - j0) * cell, cell)
                )
    rects += [
        (u0 + j * s, v0 + i * s, s, s)
        for i in range(ny)
        for j in range(nx)
        if (i, j) not in with_marker
    ]
    margin = (S - H) / 2
    return _with_ruler(S, rects, -(H / 2 + margin / 2), np.array([-W / 2, W / 2]), 0.8 * margin)


def _with_ruler(
    S: float,
    rects: list[tuple[float, float, float, float]],
    ruler_x_m: float,
    ruler_y_m: np.ndarray,
    room: float,
) -> PadPage:
    """The page of side ``S`` with ``rects`` and a ruler centred on north ``ruler_x_m``, along
    the east extent ``ruler_y_m``, in a band ``room`` high (:class:`PadLayout`'s fields)."""
    avail_mm = float(ruler_y_m[1] - ruler_y_m[0]) * 1000
    fits = [n for n in _RULER_MM if n <= avail_mm * (1 + 1e-9)]
    label, ruler_mm = "", 0
    label_uv = np.zeros(2)
    label_h = 0.0
    if fits:
        ruler_mm = fits[0]
        L = ruler_mm / 1000
        u0 = float(ruler_y_m[0]) + S / 2
        v_mid = S / 2 - ruler_x_m
        bar = 0.1 * room
        tick_w = min(0.01 * L + 1e-4, 0.4 * bar)
        bar_top = v_mid + 0.1 * room
        rects.append((u0, bar_top, L, bar))
        step = 0.01 if ruler_mm <= 200 else 0.1
        for k in range(round(L / step) + 1):
            t = 0.25 * room if k in (0, round(L / step)) else 0.15 * room
            uk = min(max(u0 + k * step - tick_w / 2, u0), u0 + L - tick_w)
            rects.append((uk, bar_top - t, tick_w, t))
        label, label_h = f"{ruler_mm} mm", 0.18 * room
        label_uv = np.array([u0, v_mid - 0.2 * room])
    return PadPage(
        size_m=S,
        rects=np.array(rects, dtype=np.float64).reshape(-1, 4),
        label=label,
        label_uv_m=label_uv,
        label_height_m=label_h,
        ruler_mm=ruler_mm,
    )


def render_png(page: PadPage, dpi: float) -> bytes:
    """The page as an 8-bit grey PNG of ``round(S / 0.0254 * dpi)`` pixels square (``pHYs`` set).

    Rectangle edges fall on the nearest pixel boundary, so a page point ``(u, v)`` m is at pixel
    ``(u k - 0.5, v k - 0.5)`` (OpenCV's pixel centres) within half a pixel, ``k = N / S``.
    """
    import cv2

    n = round(page.size_m / _INCH_M * dpi)
    k = n / page.size_m
    img = np.full((n, n), 255, dtype=np.uint8)
    # Edges to the nearest pixel boundary; the 1e-6 px keeps two rectangles that share an edge
    # at exactly half a pixel (up to rounding of the sums) from leaving a one-pixel gap.
    edges = np.floor(page.rects * k + 0.5 + 1e-6).astype(np.int64)
    far = np.floor((page.rects[:, :2] + page.rects[:, 2:]) * k + 0.5 + 1e-6).astype(np.int64)
    for (c0, r0), (c1, r1) in zip(edges[:, :2], np.maximum(far, edges[:, :2] + 1), strict=True):
        img[r0:r1, c0:c1] = 0
    if page.label:
        font = cv2.FONT_HERSHEY_SIMPLEX
        (_, th), _ = cv2.getTextSize(page.label, font, 1.0, 1)
        scale = page.label_height_m * k / max(th, 1)
        org = (round(page.label_uv_m[0] * k), round(page.label_uv_m[1] * k))
        thick = max(1, round(scale * 2))
        cv2.putText(img, page.label, org, font, scale, 0, thick, cv2.LINE_AA)
    ok, buf = cv2.imencode(".png", img)
    if not ok:  # pragma: no cover - OpenCV always encodes a grey image
        raise RuntimeError("PNG encoding failed")
    return _with_phys(buf.tobytes(), round(k))


def _with_phys(png: bytes, px_per_m: int) -> bytes:
    """Insert a ``pHYs`` chunk (pixels per metre) right after ``IHDR``."""
    data = struct.pack(">IIB", px_per_m, px_per_m, 1)
    chunk = struct.pack(">I", len(data)) + b"pHYs" + data
    chunk += struct.pack(">I", zlib.crc32(b"pHYs" + data) & 0xFFFFFFFF)
    end_ihdr = 8 + 4 + 4 + 13 + 4
    return png[:end_ihdr] + chunk + png[end_ihdr:]


def render_svg(page: PadPage) -> str:
    """The page as SVG: ``width``/``height`` ``S * 1000`` mm, user units mm."""
    W = page.size_m * 1000
    out = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{W!r}mm" height="{W!r}mm" '
        f'viewBox="0 0 {W!r} {W!r}" shape-rendering="crispEdges">',
        f'<rect x="0" y="0" width="{W!r}" height="{W!r}" fill="#ffffff"/>',
        '<g fill="#000000">',
    ]
    for u, v, w, h in page.rects * 1000:
        out.append(f'<rect x="{u:.6f}" y="{v:.6f}" width="{w:.6f}" height="{h:.6f}"/>')
    out.append("</g>")
    if page.label:
        u, v = page.label_uv_m * 1000
        size = page.label_height_m * 1000 / 0.72  # Helvetica's cap height is 0.72 em
        out.append(
            f'<text x="{u:.6f}" y="{v:.6f}" font-family="Helvetica, Arial, sans-serif" '
            f'font-size="{size:.6f}" fill="#000000">{page.label}</text>'
        )
    out.append("</svg>")
    return "\n".join(out) + "\n"


def render_pdf(page: PadPage) -> bytes:
    """The page as a one-page PDF 1.4 whose MediaBox is ``S / 0.0254 * 72`` points square."""
    pt = 72 / _INCH_M  # points per metre
    W = page.size_m * pt
    ops = ["0 g"]
    for u, v, w, h in page.rects:
        ops.append(f"{u * pt:.4f} {(page.size_m - v - h) * pt:.4f} {w * pt:.4f} {h * pt:.4f} re")
    ops.append("f")
    if page.label:
        size = page.label_height_m * pt / 0.72
        x, y = page.label_uv_m[0] * pt, (page.size_m - page.label_uv_m[1]) * pt
        ops.append(f"BT /F1 {size:.4f} Tf {x:.4f} {y:.4f} Td ({page.label}) Tj ET")
    content = zlib.compress("\n".join(ops).encode("ascii"))
    objects = [
        b"<< /Type /Catalog /Pages 2 0 R >>",
        b"<< /Type /Pages /Kids [3 0 R] /Count 1 >>",
        (
            f"<< /Type /Page /Parent 2 0 R /MediaBox [0 0 {W!r} {W!r}] "
            "/Resources << /Font << /F1 5 0 R >> >> /Contents 4 0 R >>"
        ).encode("ascii"),
        f"<< /Length {len(content)} /Filter /FlateDecode >>\nstream\n".encode("ascii")
        + content
        + b"\nendstream",
        b"<< /Type /Font /Subtype /Type1 /BaseFont /Helvetica >>",
    ]
    out = bytearray(b"%PDF-1.4\n%\xe2\xe3\xcf\xd3\n")
    offsets = []
    for i, body in enumerate(objects, start=1):
        offsets.append(len(out))
        out += f"{i} 0 obj\n".encode("ascii") + body + b"\nendobj\n"
    xref = len(out)
    out += f"xref\n0 {len(objects) + 1}\n0000000000 65535 f \n".encode("ascii")
    for off in offsets:
        out += f"{off:010d} 00000 n \n".encode("ascii")
    out += (
        f"trailer\n<< /Size {len(objects) + 1} /Root 1 0 R >>\nstartxref\n{xref}\n%%EOF\n"
    ).encode("ascii")
    return bytes(out)
