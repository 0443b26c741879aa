"""Metrics (IoU / force accuracy, planning time) and reports."""

from .metrics import evaluate_prediction, summarise

__all__ = ["evaluate_prediction", "summarise"]
