"""Evaluation against ground truth: time association, per-frame errors, summaries; numpy only.

:func:`compare_to_truth` computes the metrics of ``vislog report`` (``evaluate`` is its old
name); the Monte Carlo evaluation of ``vislog evaluate`` is :mod:`vislog.evaluation.montecarlo`
(protocol in ``docs/evaluation.md``).
"""

from vislog.evaluation.association import Association, associate, truth_at
from vislog.evaluation.metrics import (
    METRICS,
    STAT_NAMES,
    Report,
    check_gates,
    compare_to_truth,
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
    "compare_to_truth",
    "evaluate",
    "frame_errors",
    "gate_names",
    "parse_gates",
    "summarize",
    "truth_at",
]
