"""What ``mimic plan`` decides before and after planning: the timing method (``--method``, the
config's, or the plan's), the drag model's predicted landing of a copied-timing release (in the
trajectory's summary and notes), and the checks of its outputs. The report text is rendered by
``mimic.cli.present_robot``."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from mimic.errors import MimicError
from mimic.robot.ballistics import fly_to_plane
from mimic.robot.release_physics import resolve_physics

#: ``mimic plan --method``: the timings a plan can be given.
METHODS = ("retime", "exact", "throw")


def check_method(method: str | None) -> None:
    """MimicError unless ``method`` is None (the config's) or one of METHODS."""
    if method is not None and method not in METHODS:
        raise MimicError(f"--method must be 'retime', 'exact' or 'throw', not {method!r}")


def default_method(method: str | None, config: Any, plan: Any) -> str:
    """``mimic plan``'s method: ``--method``, else the config's ``timing.method`` when the config
    file sets it, else ``throw`` for a plan with a target (the one that lands on it) and
    ``retime`` for one without."""
    if method is not None:
        return method
    if "method" in config.timing.model_fields_set:
        return str(config.timing.method)
    target = getattr(plan, "target", None)
    return "throw" if target is not None and np.all(np.isfinite(target)) else "retime"


def predict_landing(
    traj: Any,
    config: Any,
    *,
    drag_k: float | None = None,
    dataset: str | os.PathLike[str] | None = None,
) -> None:
    """Where the drag model lands a ``retime`` / ``exact`` trajectory's planned release (tool
    point, the dataset's or the default drag): ``predicted_landing`` and ``predicted_miss`` in
    its summary and a note, so the paper's methods say how far they miss."""
    r = traj.release
    if r is None or traj.target is None:
        return
    phys = resolve_physics(config, drag_k, None, dataset)
    state = np.concatenate([r.tool_position, r.tool_velocity])[None]
    land, _ = fly_to_plane(state, phys.drag_k, float(traj.target[2]), config.throw.gravity)
    if not np.all(np.isfinite(land)):
        traj.notes.append("predicted landing: the released bottle never comes down to the target")
        return
    miss = float(np.hypot(*(land[0, :2] - traj.target[:2])))
    traj.summary["predicted_landing"] = land[0].tolist()
    traj.summary["predicted_miss"] = miss
    traj.summary["drag_k"] = phys.drag_k
    traj.summary["drag_source"] = phys.drag_source
    traj.notes.append(
        f"predicted miss {miss:.3f} m: the drag model (k = {phys.drag_k:.4f} 1/m, "
        f"{phys.drag_source}) lands the planned release at ({land[0, 0]:+.3f}, "
        f"{land[0, 1]:+.3f}, {land[0, 2]:+.3f}) m, base frame; {traj.timing} copies the human's "
        "timing, which the arm cannot follow fast enough; --method throw lands on the target"
    )


def check_outputs(out: str | os.PathLike[str], urscript: str | os.PathLike[str] | None) -> None:
    """Before any work: each output must be writable, and TRAJ.json and URScript two files."""
    from mimic.io_utils import check_output_file

    for path in (out, urscript):
        if path is not None:
            check_output_file(path)
    if urscript is not None and Path(urscript).resolve() == Path(out).resolve():
        raise MimicError(f"{out}: --out and --urscript are the same file")
