"""The results table of a sweep: one row per finished or failed run, written as parquet + CSV.

Columns: the run's identity (``setting_id``: the same for the seeds of one setting), its
settings, its timings and ``SPLIT_METRIC`` for every metric of
every evaluated split (``val_throw_error``...). A null ``throw_error``, ``throw_error_robust``
or ``target_miss`` in a result.json means infinite (some rollout never released) and becomes inf.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mimic.errors import DatasetError
from mimic.evaluation.metrics import INFINITE_WHEN_UNRELEASED, METRIC_KEYS
from mimic.evaluation.spec import setting_id
from mimic.evaluation.sweep.schedule import ERROR, SweepPlan, read_result
from mimic.io_utils import atomic_path

TIMING_KEYS = (
    "train_seconds",
    "eval_seconds",
    "wall_seconds",
    "cpu_seconds",
    "final_train_loss",
    "final_val_loss",
    "trained_epochs",
    "best_epoch",
)


#: Columns that are not training settings: identity, status, the results table's timings.
NON_SETTINGS = {
    "run_id",
    "group",
    "dataset_id",
    "status",
    "error",
    "model",
    "setting_id",
    *TIMING_KEYS,
}
#: Settings shown in Figure 7 when they vary (in this order), then any other varying setting.
FIG7_ORDER = ("dataset", "hidden", "epochs", "lr", "time_signal", "batch_size", "seed")


def setting_columns(table: pd.DataFrame) -> list[str]:
    """Training-setting columns (everything that is not identity, timing or a metric)."""
    metric_prefixes = tuple(f"{s}_" for s in ("train", "val", "all"))
    return [
        c for c in table.columns if c not in NON_SETTINGS and not str(c).startswith(metric_prefixes)
    ]


def varying_settings(table: pd.DataFrame) -> list[str]:
    """Settings with more than one value in the table, FIG7_ORDER first."""
    cols = [c for c in setting_columns(table) if table[c].astype(str).nunique() > 1]
    return [c for c in FIG7_ORDER if c in cols] + [c for c in cols if c not in FIG7_ORDER]


#: The validation metrics ``seed_summary`` gives mean and sd of.
SEED_METRICS = ("target_miss", "throw_error_robust", "throw_error", "release_rate")


def seed_summary(table: pd.DataFrame, split: str = "val") -> pd.DataFrame:
    """One row per setting (``setting_id``: dataset and settings except the seed) of the
    finished runs: its model, group and varying settings, the number of seeds, the seeds, and
    for each of SEED_METRICS on ``split`` the mean and sample standard deviation over the seeds
    (``{metric}_mean``, ``{metric}_sd``; over the finite values, ``{metric}_inf`` counts the
    seeds whose value is infinite: some rollout never released), the median and the best seed's
    value over all seeds, infinite ones included (``{metric}_median``, ``{metric}_best``), and
    ``share_always_release`` (the share of seeds releasing on every rollout;
    ``share_always_release_plan``: within each rollout's plan horizon). Settings with one
    seed have sd NaN."""
    if "setting_id" not in table.columns:  # a table from before seeds: every run its own
        table = table.assign(setting_id=table["run_id"])
    shown = [c for c in varying_settings(table) if c != "seed"]
    rows = []
    for _, sub in table.groupby("setting_id", sort=False):
        first = sub.iloc[0]
        row: dict[str, object] = {"model": first["model"], "group": first.get("group")}
        row.update({c: first[c] for c in shown})
        row["seeds"] = len(sub)
        if "seed" in sub:
            row["seed_values"] = " ".join(str(v) for v in sorted(sub["seed"].tolist()))
        for key in SEED_METRICS:
            col = f"{split}_{key}"
            v = sub[col].to_numpy(dtype=np.float64) if col in sub else np.full(len(sub), np.nan)
            fin = v[np.isfinite(v)]
            row[f"{key}_mean"] = float(fin.mean()) if fin.size else float("nan")
            row[f"{key}_sd"] = float(fin.std(ddof=1)) if fin.size > 1 else float("nan")
            row[f"{key}_inf"] = int(np.isinf(v).sum())
            # the median and the best over all seeds, an infinite one included (it ranks last)
            known = v[~np.isnan(v)]
            row[f"{key}_median"] = float(np.median(known)) if known.size else float("nan")
            best = known.max() if key == "release_rate" else known.min()
            row[f"{key}_best"] = float(best) if known.size else float("nan")
        for suffix in ("", "_plan"):  # every rollout releases: in its demo's length, its plan's
            rate = f"{split}_release_rate{suffix}"
            if rate in sub:
                full = sub[rate].to_numpy(dtype=float) >= 1.0
                row[f"share_always_release{suffix}"] = float(full.mean())
        rows.append(row)
    return pd.DataFrame(rows)


def result_row(res: Mapping[str, Any], splits: Sequence[str]) -> dict[str, Any]:
    """One results-table row: identity, settings as columns, timings, ``SPLIT_METRIC`` columns."""
    row: dict[str, Any] = {
        "run_id": res.get("run_id"),
        "group": res.get("group"),
        "dataset": res.get("dataset"),
        "dataset_id": res.get("dataset_id"),
        "status": res.get("status"),
        "error": res.get("error", ""),
        "setting_id": setting_id(str(res.get("dataset")), dict(res.get("settings") or {})),
    }
    for key, value in (res.get("settings") or {}).items():
        if isinstance(value, dict):  # the architecture's settings: one arch.KEY column each
            row.update({f"{key}.{k}": v for k, v in value.items()})
        else:
            row[key] = value
    for key in TIMING_KEYS:
        row[key] = _num(res.get(key))
    ok = res.get("status") == "ok"
    for split in splits:
        m = (res.get("metrics") or {}).get(split, {})
        for key in METRIC_KEYS:
            v = _num(m.get(key))
            if ok and key in INFINITE_WHEN_UNRELEASED and key in m and m[key] is None:
                v = float("inf")
            row[f"{split}_{key}"] = v
        chain = (res.get("robot") or {}).get(split)
        if chain is not None:  # the spec's robot = true: the whole chain's figures
            for key, v in chain.items():
                row[f"{split}_robot_{key}"] = _num(v)
    return row


def _num(v: Any) -> float:
    return float("nan") if v is None else float(v)


def results_table(plan: SweepPlan) -> pd.DataFrame:
    """The table of every run of the plan that finished (ok) or failed; pending runs are absent."""
    rows = []
    for r in plan.runs:
        d = plan.run_dir(r)
        res = read_result(d)
        if res is None and (d / ERROR).is_file():
            try:
                res = json.loads((d / ERROR).read_text())
            except (OSError, json.JSONDecodeError):
                res = None
        if res is not None:
            rows.append(result_row(res, plan.spec.splits))
    df = pd.DataFrame(rows)
    if not df.empty:
        bools = [
            c for c in df.columns if df[c].map(lambda v: isinstance(v, (bool, np.bool_))).all()
        ]
        for c in bools:
            df[c] = df[c].astype(bool)
    return df


def write_table(table: pd.DataFrame, out: Path) -> tuple[Path, Path]:
    """Write ``results.parquet`` and ``results.csv`` into ``out`` atomically."""
    parquet, csv = out / "results.parquet", out / "results.csv"
    with atomic_path(parquet) as tmp:
        table.to_parquet(tmp, index=False)
    with atomic_path(csv) as tmp:
        table.to_csv(tmp, index=False)
    return parquet, csv


#: Beside the results table: one row per setting, mean and sd over its seeds.
SETTING_TABLE = "results_by_setting.csv"


def write_setting_table(table: pd.DataFrame, out: Path) -> Path | None:
    """Write ``results_by_setting.csv`` (``seed_summary`` of the
    finished runs: per setting the seeds and the mean and sd of the validation metrics) into
    ``out`` atomically; None when no run finished."""
    if table.empty or "status" not in table or not (table["status"] == "ok").any():
        return None
    path = out / SETTING_TABLE
    with atomic_path(path) as tmp:
        seed_summary(table[table["status"] == "ok"]).to_csv(tmp, index=False)
    return path


def load_table(path: str | os.PathLike[str]) -> pd.DataFrame:
    """A results table from a sweep folder (results.parquet, else results.csv) or a file."""
    path = Path(path)
    if path.is_dir():
        for name in ("results.parquet", "results.csv"):
            if (path / name).is_file():
                path = path / name
                break
        else:
            raise DatasetError(f"{path}: no results.parquet or results.csv (run mimic sweep first)")
    if not path.is_file():
        raise DatasetError(f"{path}: no such results table")
    try:
        return pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path)
    except Exception as exc:
        raise DatasetError(f"{path}: unreadable results table ({exc})") from None
