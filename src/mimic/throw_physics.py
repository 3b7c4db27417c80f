"""The throw physics a dataset records, for the robust throw metrics and the physics loss.

Where the target plane is in each demonstration's relative frame (``plane_height``), and which drag
coefficient, object offset and gravity a throw is flown with (``throw_physics``): pre-processing
measures them per demonstration (``dataset.json``) and a session's value is the median over the
training demos. ``mimic.evaluation`` scores rollouts with them (``target_miss``) and
``mimic.policies.physics_loss`` trains with the same numbers, so the loss aims where the metric
measures. It sits below both (and imports no torch), so neither imports upward.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mimic.dataset import Dataset, DemoInfo
from mimic.errors import DatasetError
from mimic.physics import GRAVITY


def plane_height(dataset: Dataset, demo: DemoInfo) -> float:
    """Target plane height in the demo's relative frame: ``config.target.plane_z − origin_z``."""
    try:
        plane_z = float(dataset.meta["config"]["target"]["plane_z"])
    except (KeyError, TypeError, ValueError):
        raise DatasetError(
            f"{dataset.path}: dataset.json config has no target.plane_z "
            "(needed for the throw error)"
        ) from None
    if demo.origin is None or len(demo.origin) != 3:
        raise DatasetError(f"{dataset.path}: demo {demo.id} has no origin (motion start position)")
    return plane_z - float(demo.origin[2])


@dataclass(frozen=True)
class ThrowPhysics:
    """What the robust throw metrics (``mimic.evaluation.ballistics.robust_landing``) and the
    physics loss (``mimic.policies.physics_loss``) fly.

    Each demonstration flies with its own drag coefficient and object offset (``dataset.json``:
    ``drag_k``, 1/m; ``object_offset``, m in the effector frame), falling back to the
    session's; rollouts fly with the session's: the median over the training demos (all kept demos
    when no training demo has one; k = 0 and the effector's point when none has). ``gravity`` is
    pre-processing's (``config.events.gravity``), so k means what it meant when it was fitted.

    The robot's throw planner flies the same class (``mimic.robot.release_physics``), with a
    given or configured k or offset in place of the dataset's where a user sets one: the sources
    say where each value came from, and ``drag_measured`` whether any demo measured a k (else
    ``drag_k`` is a fallback, which the planner replaces by its default bottle's).
    """

    gravity: float
    drag_k: float
    object_offset: np.ndarray | None
    demo_k: dict[str, float]
    demo_offset: dict[str, np.ndarray | None]
    drag_source: str
    offset_source: str
    drag_measured: bool = True

    @property
    def source(self) -> str:
        """Where the session values came from (one text when k and offset share it)."""
        if self.drag_source == self.offset_source:
            return self.drag_source
        return f"drag: {self.drag_source}; offset: {self.offset_source}"

    def to_dict(self) -> dict[str, Any]:
        """The session-level values, for reports and ``EvalResult.info``."""
        off = None if self.object_offset is None else [float(v) for v in self.object_offset]
        return {
            "gravity": self.gravity,
            "drag_k_rollout": self.drag_k,
            "object_offset_rollout": off,
            "source": self.source,
        }


def throw_physics(dataset: Dataset, gravity: float | None = None) -> ThrowPhysics:
    """The drag coefficients, object offsets and gravity of the robust throw metrics (see
    ``ThrowPhysics``); ``gravity`` overrides the dataset's."""
    kept = dataset.kept("all")
    train = dataset.kept("train")

    def k_of(d: DemoInfo) -> float | None:
        v = d.extra.get("drag_k")
        return None if v is None or not np.isfinite(float(v)) else float(v)

    def off_of(d: DemoInfo) -> np.ndarray | None:
        v = d.extra.get("object_offset")
        if v is None:
            return None
        a = np.asarray(v, dtype=np.float64)
        return a if a.shape == (3,) and np.isfinite(a).all() else None

    def session(values: list[Any]) -> Any:
        return None if not values else np.median(np.asarray(values, dtype=np.float64), axis=0)

    ks = [k for d in train if (k := k_of(d)) is not None]
    offs = [o for d in train if (o := off_of(d)) is not None]
    source = "training demos"
    if not ks and not offs:
        ks = [k for d in kept if (k := k_of(d)) is not None]
        offs = [o for d in kept if (o := off_of(d)) is not None]
        source = "all kept demos"
    k_s = session(ks)
    off_s = session(offs)
    if k_s is None and off_s is None:
        source = "none in dataset.json: drag-free, effector point"
    measured = k_s is not None
    k_s = 0.0 if k_s is None else float(k_s)
    if gravity is None:
        try:
            gravity = float(dataset.meta["config"]["events"]["gravity"])
        except (KeyError, TypeError, ValueError):
            gravity = GRAVITY
    demo_k = {d.id: (k if (k := k_of(d)) is not None else k_s) for d in kept}
    demo_off = {d.id: (o if (o := off_of(d)) is not None else off_s) for d in kept}
    return ThrowPhysics(float(gravity), k_s, off_s, demo_k, demo_off, source, source, measured)
