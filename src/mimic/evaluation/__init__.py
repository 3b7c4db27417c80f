"""Evaluation of policies (paper Section 5.5): metrics, throw ballistics, sweeps and reports.

``evaluate(policy, dataset, split)`` is the entry point; sweeps live in the package
``mimic.evaluation.sweep`` and the comparison figures in ``mimic.evaluation.report``.

The names below load their module on first use (PEP 562), so that importing the settings
(:mod:`mimic.evaluation.config`, which ``mimic evaluate --help`` does to build its options) does
not load torch.
"""

from __future__ import annotations

import sys
import types
from typing import TYPE_CHECKING, Any

from mimic.lazy import lazy_getattr

#: public name -> the module that defines it
_EXPORTS = {
    "EvalResult": "mimic.evaluation.evaluate",
    "evaluate": "mimic.evaluation.evaluate",
    "write_result": "mimic.evaluation.evaluate",
    "METRIC_KEYS": "mimic.evaluation.metrics",
}

if TYPE_CHECKING:
    from mimic.evaluation.evaluate import EvalResult, evaluate, write_result
    from mimic.evaluation.metrics import METRIC_KEYS


__getattr__ = lazy_getattr(__name__, _EXPORTS)


class _Package(types.ModuleType):
    """This package, keeping the function ``evaluate`` as its attribute: importing the submodule
    of the same name would set the attribute to the module (the eager ``__init__`` rebound it to
    the function, and ``from mimic.evaluation import evaluate`` must keep giving the function)."""

    def __setattr__(self, name: str, value: Any) -> None:
        if name == "evaluate" and isinstance(value, types.ModuleType):
            value = value.evaluate
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package

__all__ = [
    "EvalResult",
    "METRIC_KEYS",
    "evaluate",
    "write_result",
]
