"""Validation scores that training selects its shipped epoch by (``TrainConfig.select``).

Training (``mimic.policies``) sits below evaluation and must not import it, so a score that needs
a rollout scored by the metrics is handed to ``mimic.policies.train`` as its ``scorer``
argument: ``train(ds, cfg, out, scorer=scorer_for(cfg.select))``.
"""

from __future__ import annotations

from mimic.dataset import Dataset
from mimic.evaluation.evaluate import RolloutPolicy, evaluate
from mimic.policies.training import PolicyScorer


def val_target_miss(policy: RolloutPolicy, dataset: Dataset) -> float:
    """The policy's validation ``target_miss`` (m): a rollout of every val demo, scored."""
    return float(evaluate(policy, dataset, split="val").metrics["target_miss"])


def scorer_for(select: str) -> PolicyScorer | None:
    """The scorer ``train`` needs for ``TrainConfig.select`` (None: it needs none)."""
    return val_target_miss if select == "target_miss" else None
