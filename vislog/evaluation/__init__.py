"""Evaluation against ground truth: time association, per-frame errors, summaries; numpy only."""

from vislog.evaluation.association import Association, associate, truth_at
from vislog.evaluation.metrics import (
    METRICS,
    STAT_NAMES,
    Report,
    check_gates,
    evaluate,
    frame_errors,
    gate_names,
    parse_gates,
    summarize,
)
from vislog.evaluation.series import PoseSeries

__all__ = [
    "METRICS",
    "STAT_NAMES",
    "Association",
    "PoseSeries",
    "Report",
    "associate",
    "check_gates",
    "evaluate",
    "frame_errors",
    "gate_names",
    "parse_gates",
    "summarize",
    "truth_at",
]
