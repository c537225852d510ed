"""The figures of a vislog HTML page, read back from the page's ``Plotly.newPlot`` calls."""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path
from typing import Any

import numpy as np


def _decode(v: Any) -> Any:
    """Plotly's JSON arrays: plain lists, or typed arrays ``{"dtype", "bdata"}`` (base64)."""
    if isinstance(v, dict) and "bdata" in v:
        arr = np.frombuffer(base64.b64decode(v["bdata"]), dtype=np.dtype(v["dtype"]))
        return arr.reshape(v["shape"]) if "shape" in v and isinstance(v["shape"], list) else arr
    return v


def page_figures(page: Path) -> dict[str, list[dict[str, Any]]]:
    """Each figure's traces of a page, by div id, parsed from its ``Plotly.newPlot`` call."""
    text = page.read_text(encoding="utf-8")
    out: dict[str, list[dict[str, Any]]] = {}
    dec = json.JSONDecoder()
    for m in re.finditer(r'Plotly\.newPlot\(\s*"([^"]+)",\s*', text):
        data, _ = dec.raw_decode(text, m.end())
        out[m.group(1)] = [{k: _decode(v) for k, v in tr.items()} for tr in data]
    return out
