"""Evaluation of policies (paper Section 5.5): metrics, throw ballistics, sweeps and reports.

``evaluate(policy, dataset, split)`` is the entry point; sweeps live in the package
``mimic.evaluation.sweep`` and the comparison figures in ``mimic.evaluation.report``.
"""

from mimic.evaluation.evaluate import EvalResult, evaluate, write_result
from mimic.evaluation.metrics import METRIC_KEYS

__all__ = ["METRIC_KEYS", "EvalResult", "evaluate", "write_result"]
