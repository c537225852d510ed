"""The thumbnails section of a report page: the worst and the failed frames of the source.

Each thumbnail is a small JPEG embedded in the page as a ``data:image/jpeg;base64`` URI (the
page stays one offline file), with a caption: frame number, time, why it was chosen (largest
error or failed), the statuses, the 3-D position error and what was detected (features drawn,
the table's ``n_features``). The images are made by :mod:`vislog.video.thumbnails` (the
command line joins the two); this module only lays them out.
"""

from __future__ import annotations

import base64
import math
from collections.abc import Sequence
from dataclasses import dataclass

from vislog.viz.html_page import esc

__all__ = ["FrameThumb", "thumbnails_html"]


@dataclass(frozen=True, slots=True)
class FrameThumb:
    """One thumbnail of the page.

    ``why``: ``largest error`` or ``failed``; ``err_3d_m`` NaN where the frame has no error;
    ``n_features`` the table's count (-1 when it has none); ``n_drawn`` the detected features
    drawn (-1: no track log given); ``jpeg`` None when the source could not give the image
    (``missing`` says why).
    """

    frame: int
    t_s: float
    why: str
    pose_status: str
    velocity_status: str
    err_3d_m: float
    n_features: int
    n_drawn: int
    jpeg: bytes | None
    width: int = 0
    height: int = 0
    missing: str = ""


def _caption(t: FrameThumb) -> str:
    parts = [f"frame {t.frame}", f"t = {t.t_s:.3f} s", t.why]
    st = t.pose_status if t.pose_status == t.velocity_status else (
        f"pose {t.pose_status}, velocity {t.velocity_status}")  # fmt: skip
    parts.append(f"status {st}")
    if math.isfinite(t.err_3d_m):
        parts.append(f"error {t.err_3d_m:.3g} m")
    if t.n_drawn >= 0:
        parts.append(f"{t.n_drawn} features drawn")
    if t.n_features >= 0:
        parts.append(f"n_features {t.n_features}")
    return "; ".join(parts)


def thumbnails_html(thumbs: Sequence[FrameThumb], note: str) -> str:
    """The section's HTML (after its heading): ``note`` then one ``<figure class="thumb">``
    per thumbnail with its image (``data-frame`` = the frame number) and caption."""
    out = [f'<p class="note">{esc(note)}</p><div class="thumbs">']
    for t in thumbs:
        cap = esc(_caption(t))
        if t.jpeg is None:
            body = f'<div class="nothumb">{esc(t.missing or "no image")}</div>'
        else:
            b64 = base64.b64encode(t.jpeg).decode("ascii")
            body = (f'<img src="data:image/jpeg;base64,{b64}" width="{t.width}" '
                    f'height="{t.height}" alt="frame {t.frame}" data-frame="{t.frame}">')  # fmt: skip
        out.append(f'<figure class="thumb" data-frame="{t.frame}">{body}'
                   f"<figcaption>{cap}</figcaption></figure>")  # fmt: skip
    out.append("</div>")
    return "".join(out)
