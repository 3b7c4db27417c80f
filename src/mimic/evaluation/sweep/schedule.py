"""The schedule of a sweep (its ``SweepPlan``): the spec's runs, their folders, which are
complete (resume), the training tasks the pending ones form (epoch-prefix sharing) and the
datasets they need."""

from __future__ import annotations

import inspect
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

from mimic.errors import ConfigError, DatasetError
from mimic.evaluation.spec import RunSpec, SweepSpec, dataset_path, expand, load_spec
from mimic.evaluation.sweep.records import RunResult
from mimic.io_utils import write_json_atomic

#: A run's folder holds RESULT once it is complete (written last, atomically) or ERROR when it
#: failed; a sweep skips the runs with a RESULT.
RESULT = "result.json"
ERROR = "error.json"
PLAN = "plan.json"


def read_result(run_dir: str | os.PathLike[str]) -> RunResult | None:
    """The run's result.json, or None when the run is not complete."""
    path = Path(run_dir) / RESULT
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return cast(RunResult, data) if isinstance(data, dict) else None


@dataclass
class SweepPlan:
    """The runs of a spec and where everything goes (``plan_sweep``)."""

    spec: SweepSpec
    spec_path: Path
    out: Path
    runs: list[RunSpec]

    def run_dir(self, run: RunSpec) -> Path:
        return self.out / "runs" / run.run_id

    def is_complete(self, run: RunSpec) -> bool:
        return (self.run_dir(run) / RESULT).is_file()

    def pending(self) -> list[RunSpec]:
        """The runs without a result.json, in plan order."""
        return [r for r in self.runs if not self.is_complete(r)]

    def training_tasks(self) -> list[list[RunSpec]]:
        """The pending runs grouped into training tasks (``training_groups``)."""
        return training_groups(self.pending())

    def dataset_paths(self) -> dict[str, Path]:
        return {
            name: dataset_path(self.spec, name, self.spec_path.parent, self.out)
            for name in sorted({r.dataset for r in self.runs})
        }

    def write(self) -> Path:
        """Write OUT/plan.json (the expanded runs), creating OUT."""
        self.out.mkdir(parents=True, exist_ok=True)
        path = self.out / PLAN
        write_json_atomic(
            path, {"spec": str(self.spec_path), "runs": [r.to_json() for r in self.runs]}
        )
        return path


def plan_sweep(spec_path: str | os.PathLike[str], out: str | os.PathLike[str]) -> SweepPlan:
    """Load and expand a spec (no training, no dataset creation): what ``--dry-run`` shows."""
    spec_path = Path(spec_path)
    spec = load_spec(spec_path)
    runs = expand(spec, spec_path)
    if not runs:
        raise ConfigError(f"{spec_path}: the spec has no runs")
    return SweepPlan(spec=spec, spec_path=spec_path, out=Path(out), runs=runs)


def _cost(run: RunSpec) -> float:
    """Rough relative cost for scheduling (longest first keeps the pool busy until the end)."""
    s = run.settings
    h = float(s.get("hidden") or 128)
    return float(s.get("epochs") or 1) * h * (h + 32.0)


def _prefix_key(run: RunSpec) -> str | None:
    """Runs with the same key differ only in epochs; None: the run cannot share (no valid
    epoch count)."""
    epochs = run.settings.get("epochs")
    if isinstance(epochs, bool) or not isinstance(epochs, int) or epochs < 1:
        return None
    rest = {k: v for k, v in run.settings.items() if k != "epochs"}
    return json.dumps({"dataset": run.dataset, "settings": rest}, sort_keys=True, default=str)


def training_groups(runs: Sequence[RunSpec]) -> list[list[RunSpec]]:
    """The runs grouped into training tasks: runs on the same dataset whose settings differ only
    in ``epochs`` share one (trained once, up to the most epochs; see the package doc). Groups
    keep the order of their first run; within a group, runs go by epochs."""
    groups: dict[str, list[RunSpec]] = {}
    for i, r in enumerate(runs):
        groups.setdefault(_prefix_key(r) or f"alone:{i}", []).append(r)
    return [sorted(g, key=lambda r: r.settings["epochs"]) for g in groups.values()]


def make_tasks(
    plan: SweepPlan, threads: int, runs: Sequence[RunSpec] | None = None
) -> list[dict[str, Any]]:
    """Plain-dict training tasks for ``execute.execute_task`` (picklable for every backend), one
    per group of ``training_groups(runs)`` (default: every run of the plan)."""
    paths = plan.dataset_paths()

    def run_task(r: RunSpec) -> dict[str, Any]:
        return {
            "run_id": r.run_id,
            "group": r.group,
            "dataset": r.dataset,
            "dataset_path": str(paths[r.dataset].resolve()),
            "settings": r.settings,
            "splits": list(plan.spec.splits),
            "robot": plan.spec.robot,
            "run_dir": str(plan.run_dir(r).resolve()),
            "threads": threads,
        }

    return [
        {
            "task_id": group[-1].run_id,
            "dataset": group[-1].dataset,
            "cost": _cost(group[-1]),
            "threads": threads,
            "runs": [run_task(r) for r in group],
        }
        for group in training_groups(plan.runs if runs is None else runs)
    ]


def prepare_dataset(
    spec: SweepSpec, name: str, spec_dir: Path, out: Path, *, create: bool = True
) -> Path:
    """Path of dataset ``name``, simulating and pre-processing it first when it is missing and
    the spec says how (``simulate``). DatasetError when it is missing and cannot be made."""
    path = dataset_path(spec, name, spec_dir, out)
    if (path / "dataset.json").is_file() or not create:
        return path
    ds = spec.datasets[name]
    if ds.simulate is None:
        raise DatasetError(f"{path}: dataset {name!r} not found and the spec does not simulate it")
    from mimic.mocap_sim import simulate_to_file
    from mimic.preprocess import preprocess

    sim = ds.simulate
    recording = out / "recordings" / f"{name}.bag"
    recording.parent.mkdir(parents=True, exist_ok=True)
    if not recording.exists():
        options: dict[str, Any] = dict(sim.options)  # extra simulate_session keywords
        simulate_to_file(recording, sim.demos, sim.seed, style=sim.style, **options)
    config = None
    if ds.session_config is not None:
        from mimic.config import load_toml_model
        from mimic.preprocess.config import SessionConfig

        cfg = Path(ds.session_config)
        config = load_toml_model(cfg if cfg.is_absolute() else spec_dir / cfg, SessionConfig)
    path.parent.mkdir(parents=True, exist_ok=True)
    kwargs: dict[str, Any] = {}
    if "figures" in inspect.signature(preprocess).parameters:
        kwargs["figures"] = False  # per-demo figures are not needed for a sweep
    result = preprocess(
        [recording], config=config, out=path, val_fraction=sim.val_fraction, seed=sim.seed, **kwargs
    )
    if result.dataset is None:
        raise DatasetError(f"{recording}: pre-processing kept no demonstration for {name!r}")
    return path
