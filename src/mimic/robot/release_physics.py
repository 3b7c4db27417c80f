"""What the throw planner flies a released object with: the dataset's
:class:`mimic.throw_physics.ThrowPhysics` (the class the metrics and the physics loss fly), with
a given or configured drag coefficient or object offset in its place where a user sets one.

Precedence, k: given > ``[throw] drag_k`` > the dataset's median > :data:`DEFAULT_DRAG_K`;
object offset: given > the dataset's median > none (the bottle at the tracked tool point).
Gravity is the robot config's (``[throw] gravity``).
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import numpy as np

from mimic.dataset import load_dataset, run_dataset_path
from mimic.robot.config import RobotConfig
from mimic.throw_physics import ThrowPhysics, throw_physics

#: Drag coefficient k (1/m) when neither the dataset nor the user gives one: an empty 0.5 l PET
#: bottle (Cd 0.45 on the mean projected area of a tumbling cylinder; terminal speed 7.6 m/s), the
#: bottle of the simulated sessions and of the MuJoCo scene.
DEFAULT_DRAG_K = 0.17
DEFAULT_DRAG_SOURCE = "default (empty 0.5 l PET bottle)"
NO_OFFSET_SOURCE = "none (bottle at the tracked tool point)"


def dataset_physics(path: str | os.PathLike[str]) -> ThrowPhysics:
    """The throw physics of a dataset folder (or its dataset.json), or of a run folder's dataset
    (``run.json`` names its ``dataset_path``): the median drag coefficient and object offset of
    its demonstrations (:func:`mimic.throw_physics.throw_physics`). DatasetError when there is
    no dataset."""
    p = Path(path)
    if (p / "run.json").is_file():
        p = run_dataset_path(p)
    return throw_physics(load_dataset(p.parent if p.name == "dataset.json" else p))


def resolve_physics(
    config: RobotConfig,
    drag_k: float | None = None,
    object_offset: np.ndarray | None = None,
    source: str | os.PathLike[str] | None = None,
) -> ThrowPhysics:
    """The physics the planner flies: ``source`` (a dataset or run folder)'s, each value
    replaced as the module docstring says."""
    base = (
        dataset_physics(source)
        if source is not None
        else ThrowPhysics(
            config.throw.gravity, DEFAULT_DRAG_K, None, {}, {}, "", NO_OFFSET_SOURCE, False
        )
    )
    if drag_k is not None:
        k, ks = float(drag_k), "given"
    elif config.throw.drag_k is not None:
        k, ks = float(config.throw.drag_k), "robot config throw.drag_k"
    elif base.drag_measured:
        k, ks = base.drag_k, f"dataset median ({source})"
    else:
        k, ks = DEFAULT_DRAG_K, DEFAULT_DRAG_SOURCE
    if object_offset is not None:
        off, os_ = np.asarray(object_offset, dtype=np.float64), "given"
    elif base.object_offset is not None:
        off, os_ = base.object_offset, f"dataset median ({source})"
    else:
        off, os_ = None, NO_OFFSET_SOURCE
    return replace(
        base,
        gravity=config.throw.gravity,
        drag_k=k,
        drag_source=ks,
        object_offset=off,
        offset_source=os_,
    )
