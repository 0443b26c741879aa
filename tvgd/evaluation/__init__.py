"""Metrics (IoU / force accuracy, planning time, FQ / FRR) and reports."""

from .force_control import force_quality, force_reduce_rate
from .metrics import EvaluationCounts, evaluate_prediction

__all__ = ["EvaluationCounts", "evaluate_prediction", "force_quality", "force_reduce_rate"]
