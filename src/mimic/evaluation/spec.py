"""Sweep specs: a TOML file naming datasets and groups of training settings (grids or lists).

Example::

    name = "small"
    splits = ["train", "val"]            # which splits every run is evaluated on

    [datasets.compact]                   # a dataset folder, created by simulation when missing
    simulate = { demos = 20, seed = 1, style = "compact" }
    # path = "data/compact"              # relative to this file; default OUT/datasets/NAME

    [[groups]]
    name = "mlp"
    datasets = ["compact"]               # default: every dataset
    settings = { model = "mlp", lr = 1e-4 }              # fixed for every run of the group
    grid = { hidden = [128, 256], epochs = [20, 50] }    # Cartesian product
    runs = [ { seed = 0 }, { seed = 1 } ]                # explicit list, crossed with the grid

    seeds = 3                            # every setting with seeds s, s+1, s+2 (top level or
                                         # per group); results: mean ± sd per setting

A run is (dataset, settings ⊕ grid point ⊕ list item ⊕ seed). Setting names are the fields of
``mimic.policies.TrainConfig``, and ``"arch.KEY"`` for an architecture's own settings
(``TrainConfig.arch``, checked against the architecture's Config); unknown names are an error.
A run's id is a readable prefix plus a hash of the dataset and every setting, so it stays the
same as long as the run does (resume), and the settings are stored as values in the run's
result, never parsed back out of the id.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, model_validator

from mimic.config import StrictModel, load_toml_model
from mimic.errors import ConfigError
from mimic.io_utils import path_component_problem

Scalar = bool | int | float | str


class SimulateSpec(StrictModel):
    """How to create a dataset when it is missing: ``mimic.mocap_sim.simulate_to_file`` (a ROS 1
    bag) then ``mimic.preprocess.preprocess`` with the default (or the named) session config."""

    demos: int = Field(60, ge=2, description="number of simulated throws")
    seed: int = Field(0, description="simulation seed (also the train/val split seed)")
    style: str = Field("compact", description="thrower style, e.g. compact or wide")
    val_fraction: float = Field(0.1, gt=0.0, lt=1.0, description="share of demos for validation")
    options: dict[str, Scalar] = Field(
        default_factory=dict, description="extra simulate_session options (e.g. dropout_rate)"
    )


class DatasetSpec(StrictModel):
    """One dataset of the sweep: an existing folder, or one the sweep simulates when missing."""

    path: str | None = Field(None, description="dataset folder (relative to the spec file)")
    simulate: SimulateSpec | None = Field(None, description="create the dataset when missing")
    session_config: str | None = Field(
        None, description="session TOML for preprocess of a simulated dataset (relative to spec)"
    )

    @model_validator(mode="after")
    def _path_or_simulate(self) -> DatasetSpec:
        if self.path is None and self.simulate is None:
            raise ValueError("give a path, a simulate block, or both")
        return self


class GroupSpec(StrictModel):
    """A group of runs: fixed settings, a grid (Cartesian product) and/or a list of settings."""

    name: str = Field("", description="label of the group (a column of the results table)")
    datasets: list[str] | None = Field(None, description="dataset names (default: all)")
    settings: dict[str, Scalar] = Field(default_factory=dict, description="fixed settings")
    grid: dict[str, list[Scalar]] = Field(default_factory=dict, description="setting -> values")
    runs: list[dict[str, Scalar]] = Field(default_factory=list, description="explicit settings")
    seeds: int | None = Field(
        None, ge=1, le=100, description="seeds per setting (default: the spec's seeds)"
    )


def _both_splits() -> list[Literal["train", "val"]]:
    return ["train", "val"]


class SweepSpec(StrictModel):
    """A whole sweep spec (see the module docstring)."""

    name: str = Field("sweep", description="name of the sweep")
    description: str = Field("", description="free text")
    splits: list[Literal["train", "val"]] = Field(
        default_factory=_both_splits, description="splits every run is evaluated on"
    )
    robot: bool = Field(
        False,
        description="also evaluate every run through the whole robot chain (mimic evaluate "
        "--robot: plan each rollout with --method throw and throw it in MuJoCo); its planned "
        "share and miss join the results table as SPLIT_robot_* columns",
    )
    seeds: int = Field(
        1,
        ge=1,
        le=100,
        description="seeds per setting: every setting runs with seed s, s+1, ... (s: its seed "
        "setting, default 0); the results give mean and sd per setting",
    )
    datasets: dict[str, DatasetSpec] = Field(description="name -> dataset")
    groups: list[GroupSpec] = Field(description="groups of runs")


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: which dataset, which training settings, where it goes."""

    run_id: str
    group: str
    dataset: str
    settings: dict[str, Any]

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def train_config_fields() -> dict[str, Any]:
    """Field name -> default of ``mimic.policies.TrainConfig`` (the valid setting names)."""
    from mimic.policies import TrainConfig

    return {
        name: f.get_default(call_default_factory=True)
        for name, f in TrainConfig.model_fields.items()
    }


def load_spec(path: str | os.PathLike[str]) -> SweepSpec:
    """Read and validate a sweep spec; ConfigError naming the file and key on any problem."""
    spec = load_toml_model(path, SweepSpec)
    for name in spec.datasets:  # each becomes OUT/datasets/NAME, a recording and run ids
        problem = path_component_problem(name)
        if problem:
            raise ConfigError(f"{path}: dataset name {name!r} {problem}")
    for g in spec.groups:
        for name in g.datasets or []:
            if name not in spec.datasets:
                raise ConfigError(
                    f"{path}: group {g.name or '?'} names dataset {name!r}, not in [datasets] "
                    f"({', '.join(spec.datasets) or 'none'})"
                )
        for key, values in g.grid.items():
            if not values:
                raise ConfigError(f"{path}: group {g.name or '?'} grid.{key} is an empty list")
    return spec


def _slug(value: Any) -> str:
    if isinstance(value, bool):
        return "1" if value else "0"
    return str(value).replace("/", "_").replace(" ", "")


def setting_id(dataset: str, settings: dict[str, Any]) -> str:
    """The id of a run's setting: its dataset and settings except the seed (the runs of one
    setting over several seeds share it; ``mimic.evaluation.sweep.results.seed_summary``)."""
    rest = {k: v for k, v in settings.items() if k != "seed"}
    blob = json.dumps({"dataset": dataset, "settings": rest}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:10]


def run_id(dataset: str, dataset_key: dict[str, Any], settings: dict[str, Any]) -> str:
    """Readable, stable id: ``DATASET-MODEL-hHIDDEN-eEPOCHS-HASH``.

    The hash covers the dataset's spec and the settings the spec gives explicitly (not the
    defaults filled in from TrainConfig, so a new TrainConfig field does not invalidate old runs).
    """
    blob = json.dumps({"dataset": dataset_key, "settings": settings}, sort_keys=True, default=str)
    digest = hashlib.sha256(blob.encode()).hexdigest()[:10]
    parts = [dataset, _slug(settings.get("model", "model"))]
    if "hidden" in settings:
        parts.append(f"h{_slug(settings['hidden'])}")
    if "epochs" in settings:
        parts.append(f"e{_slug(settings['epochs'])}")
    return "-".join([*parts, digest])


#: The most runs one sweep spec may expand to (before any list of them is built).
MAX_RUNS = 100_000


def count_runs(spec: SweepSpec) -> int:
    """How many runs ``spec`` expands to at most (duplicates counted), without expanding it."""
    total = 0
    for g in spec.groups:
        n = len(g.datasets or spec.datasets) * max(len(g.runs), 1) * (g.seeds or spec.seeds)
        for values in g.grid.values():
            n *= len(values)
        total += n
    return total


def expand(
    spec: SweepSpec, source: str | os.PathLike[str] = "spec", valid: dict[str, Any] | None = None
) -> list[RunSpec]:
    """All runs of a spec, in spec order (group, dataset, grid point, list item).

    ``valid`` maps the allowed setting names to their defaults (default: the TrainConfig fields);
    each run's settings are completed with those defaults, so every setting becomes a column.
    Duplicate runs (same dataset and settings) are kept once.
    """
    valid = train_config_fields() if valid is None else valid
    count = count_runs(spec)
    if count > MAX_RUNS:
        raise ConfigError(
            f"{source}: the spec expands to {count:.4g} runs, more than the bound of {MAX_RUNS} "
            "(a grid that crosses too many values?); split it into several sweeps"
        )
    runs: list[RunSpec] = []
    seen: set[str] = set()
    for gi, g in enumerate(spec.groups):
        label = g.name or f"group{gi}"
        keys = list(g.grid)
        points = [
            dict(zip(keys, combo, strict=True)) for combo in itertools.product(*g.grid.values())
        ]
        items = g.runs or [{}]
        n_seeds = g.seeds or spec.seeds
        for ds in g.datasets or list(spec.datasets):
            ds_key = spec.datasets[ds].model_dump()
            for point in points:
                for item, seed in itertools.product(items, range(n_seeds)):
                    settings = {**g.settings, **point, **item}
                    if n_seeds > 1:  # seed s + i (one seed: the settings and ids as before)
                        base = settings.get("seed", valid.get("seed", 0))
                        if isinstance(base, bool) or not isinstance(base, int):
                            raise ConfigError(f"{source}: group {label}: seed {base!r} is no int")
                        settings["seed"] = base + seed
                    unknown = sorted(
                        k for k in set(settings) - set(valid) if not k.startswith("arch.")
                    )
                    if unknown:
                        raise ConfigError(
                            f"{source}: group {label}: unknown setting(s) {', '.join(unknown)} "
                            f"(valid: {', '.join(sorted(valid))})"
                        )
                    full = {**valid, **settings}
                    rid = run_id(ds, ds_key, settings)
                    problem = path_component_problem(rid, max_chars=255)
                    if problem:  # a run folder is OUT/runs/RUN_ID
                        raise ConfigError(f"{source}: group {label}: run id {rid!r} {problem}")
                    if rid in seen:
                        continue
                    seen.add(rid)
                    runs.append(RunSpec(run_id=rid, group=label, dataset=ds, settings=full))
    return runs


def dataset_path(spec: SweepSpec, name: str, spec_dir: Path, out: Path) -> Path:
    """Folder of dataset ``name``: its ``path`` (relative to the spec's folder), else
    OUT/datasets/NAME."""
    ds = spec.datasets[name]
    if ds.path is None:
        return out / "datasets" / name
    p = Path(ds.path).expanduser()
    return p if p.is_absolute() else spec_dir / p
