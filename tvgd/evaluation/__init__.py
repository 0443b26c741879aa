"""Metrics (IoU / force accuracy, planning time) and reports."""

from .metrics import EvaluationCounts, evaluate_prediction

__all__ = ["EvaluationCounts", "evaluate_prediction"]
