"""Comparison figures and an HTML report from a sweep's results table (paper Section 6).

- Figure 6: the best value each architecture reaches on each metric (cosine similarity, global
  Euclidean distance, position error, rotation error, the paper's throw error, the robust throw
  error and the target miss), train and val split.
- Figure 7: the best throw metric per value of each hyperparameter, per architecture.
- Figure 8: cosine similarity and the throw metric against the width, the other settings held at
  those of the architecture's best run.
- The share of models that release on every rollout (release_rate = 1), per architecture.

The throw metric of Figures 7-8 and of "best run" is ``target_miss`` by default (where the
rollout's bottle lands against the commanded target, with drag and a robust release velocity:
what a user of the throw wants); ``metric="throw_error"`` gives the paper's figures. A table
from before ``target_miss`` existed (no finite value in its column) falls back to ``throw_error``.

Everything is written atomically as PNGs (matplotlib, Agg backend) plus ``index.html``.
"""

from __future__ import annotations

import html
import os
from pathlib import Path

import numpy as np
import pandas as pd

from mimic.errors import DatasetError
from mimic.evaluation.report_tables import TABLE_CSS, table_frame
from mimic.evaluation.sweep.results import (
    SEED_METRICS,
    load_table,
    seed_summary,
    varying_settings,
)
from mimic.io_utils import atomic_dir, atomic_path, check_output_dir

#: Figure 6 metrics: column suffix, label, True when higher is better.
FIG6_METRICS: tuple[tuple[str, str, bool], ...] = (
    ("cosine", "cosine similarity", True),
    ("euclidean_global", "Euclidean distance (global)", False),
    ("position_error", "position error (m)", False),
    ("rotation_error", "rotation error (rad)", False),
    ("throw_error", "throw error, paper (m)", False),
    ("throw_error_robust", "throw error, robust (m)", False),
    ("target_miss", "target miss (m)", False),
)
#: Default metric of Figures 7-8 and of the best-run choice.
DEFAULT_METRIC = "target_miss"
#: Labels of the throw metrics a report can rank by.
METRIC_LABELS = {
    "target_miss": "target miss (m)",
    "throw_error_robust": "throw error, robust (m)",
    "throw_error": "throw error, paper (m)",
}
SPLITS = ("train", "val")


def ok_runs(table: pd.DataFrame) -> pd.DataFrame:
    """The successfully finished runs of a results table."""
    if "status" in table.columns:
        table = table[table["status"] == "ok"]
    if table.empty:
        raise DatasetError("the results table has no finished run")
    return table.reset_index(drop=True)


def best(series: pd.Series, higher: bool) -> float:
    """Best finite value of a metric column (NaN if none is finite, e.g. never released)."""
    v = series.to_numpy(dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan")
    return float(v.max() if higher else v.min())


def best_table(table: pd.DataFrame) -> pd.DataFrame:
    """Figure 6 data: rows (model, split), columns the FIG6 metrics' best values."""
    rows = []
    for model, sub in table.groupby("model", sort=True):
        for split in SPLITS:
            row = {"model": model, "split": split}
            for key, _, higher in FIG6_METRICS:
                col = f"{split}_{key}"
                row[key] = best(sub[col], higher) if col in sub else float("nan")
            rows.append(row)
    return pd.DataFrame(rows)


def release_share(table: pd.DataFrame) -> pd.DataFrame:
    """Per architecture: number of models and the share releasing on every rollout, per split
    (release_rate = 1) and on both splits; ``_plan``: the same within each rollout's plan
    horizon (release_rate_plan = 1, ``mimic.evaluation.evaluate``'s module doc)."""
    rows = []
    for model, sub in table.groupby("model", sort=True):
        row: dict[str, object] = {"model": model, "models": len(sub)}
        for suffix in ("", "_plan"):
            always = np.ones(len(sub), dtype=bool)
            seen = False
            for split in SPLITS:
                col = f"{split}_release_rate{suffix}"
                if col in sub:
                    full = sub[col].to_numpy(dtype=np.float64) >= 1.0
                    always &= full
                    seen = True
                    row[f"{split}_share_always_release{suffix}"] = float(full.mean())
            if seen or not suffix:
                row[f"share_always_release_both{suffix}"] = float(always.mean())
        rows.append(row)
    return pd.DataFrame(rows)


def seed_display(summary: pd.DataFrame) -> pd.DataFrame:
    """``seed_summary`` with each metric as one "mean ± sd" text column (what the report and
    ``mimic report`` show); "(k inf)" when k seeds never released on some rollout."""
    stats = ("_mean", "_sd", "_inf", "_median", "_best")
    out = summary[[c for c in summary.columns if not c.endswith(stats)]].copy()
    for key in SEED_METRICS:
        if f"{key}_mean" not in summary:
            continue
        texts = []
        for m, sd, n_inf in zip(
            summary[f"{key}_mean"], summary[f"{key}_sd"], summary[f"{key}_inf"], strict=True
        ):
            t = "-" if not np.isfinite(m) else f"{m:.4g}"
            if np.isfinite(sd):
                t += f" ± {sd:.2g}"
            if n_inf:
                t += f" ({n_inf} inf)"
            texts.append(t)
        out[key] = texts
    return out


#: Headers (with units) of the seed table's metric columns in the terminal.
SEED_HEADERS = {
    "target_miss": "target miss (m)",
    "throw_error_robust": "throw error, robust (m)",
    "throw_error": "throw error, paper (m)",
    "release_rate": "release rate (share)",
}


def seed_terminal_table(
    table: pd.DataFrame, split: str = "val"
) -> tuple[list[str], list[list[str]], list[str]] | None:
    """The seed table ``mimic report`` prints, as (headers, rows, notes): one row per setting,
    keyed by its number and model, with the number of seeds, each of SEED_METRICS as
    "mean ± sd" and how many seeds release on every rollout (and, where more do, within the
    plan horizon); ``notes`` spell out each numbered
    setting (its varying settings), which would not fit a cell at 80 columns. None when no
    setting has more than one seed (nothing to average)."""
    summary = seed_summary(ok_runs(table), split)
    if not len(summary) or int(summary["seeds"].max()) < 2:
        return None
    shown = seed_display(summary)
    skip = {*SEED_METRICS, "model", "group", "seeds", "seed_values", "share_always_release",
            "share_always_release_plan"}  # fmt: skip
    settings = [c for c in shown.columns if c not in skip]
    metrics = [m for m in SEED_METRICS if m in shown]
    headers = ["setting", "model", "seeds", *(SEED_HEADERS[m] for m in metrics)]
    headers.append("seeds releasing always")
    rows, notes = [], []
    for n, (i, r) in enumerate(shown.iterrows(), start=1):
        always = float(summary.loc[i].get("share_always_release", float("nan")))
        k = int(r["seeds"])
        always_txt = "-" if not np.isfinite(always) else f"{round(always * k)}/{k}"
        plan = float(summary.loc[i].get("share_always_release_plan", float("nan")))
        if np.isfinite(plan) and plan != always:  # more release within their plan horizon
            always_txt += f" ({round(plan * k)}/{k} plan)"
        rows.append([str(n), str(r["model"]), str(k), *(str(r[m]) for m in metrics), always_txt])
        values = ", ".join(f"{c} {_fmt(r[c])}" for c in settings if _fmt(r[c]) != "")
        notes.append(f"setting {n}: {r['model']}" + (f", {values}" if values else ""))
    return headers, rows, notes


def throw_metric(table: pd.DataFrame, preferred: str = DEFAULT_METRIC) -> str:
    """The throw metric to rank by: ``preferred`` when the table has a value for it in some run
    (finite or inf), else ``throw_error`` (a sweep evaluated before the robust metrics existed)."""
    if preferred not in METRIC_LABELS:
        raise DatasetError(f"unknown report metric {preferred!r} (choose from "
                           f"{', '.join(METRIC_LABELS)})")  # fmt: skip
    for split in SPLITS:
        col = f"{split}_{preferred}"
        if col in table and not table[col].isna().all():
            return preferred
    return "throw_error"


def best_runs(
    table: pd.DataFrame, split: str = "val", metric: str = DEFAULT_METRIC
) -> pd.DataFrame:
    """Per architecture, the run with the lowest finite ``split`` throw metric (``metric``, see
    ``throw_metric``; its settings, then all three throw metrics on both splits); the highest
    cosine when no run has a finite value."""
    metric = throw_metric(table, metric)
    rows = []
    for _, sub in table.groupby("model", sort=True):
        rows.append(sub.loc[_best_index(sub, split, metric)])
    cols = ["model", *varying_settings(table)]
    for key in (metric, *METRIC_LABELS):
        cols += [f"train_{key}", f"val_{key}"]
    # the whole robot chain's figures where the sweep ran it (spec robot = true)
    cols += [c for c in table.columns if "_robot_" in str(c)]
    cols += ["val_cosine", "train_seconds", "run_id"]
    out = pd.DataFrame(rows)
    return out[[c for c in dict.fromkeys(cols) if c in out.columns]].reset_index(drop=True)


def _best_index(sub: pd.DataFrame, split: str, metric: str = "throw_error") -> object:
    err = sub[f"{split}_{metric}"].to_numpy(dtype=np.float64)
    if np.isfinite(err).any():
        return sub.index[int(np.nanargmin(np.where(np.isfinite(err), err, np.nan)))]
    cos = sub[f"{split}_cosine"].to_numpy(dtype=np.float64)
    if np.isfinite(cos).any():
        return sub.index[int(np.nanargmax(np.where(np.isfinite(cos), cos, np.nan)))]
    return sub.index[0]


# ------------------------------------------------------------------------------- figures


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


#: Resolution of the figures. With at most 11 inches of width a figure is at most ~1100 px wide:
#: shown at its own size on the page (never scaled down), a 9 pt label stays 12 px tall.
DPI = 100
#: Most panels in one row of a figure (more wrap to the next row).
PANELS_PER_ROW = 4


def _save(fig, path: Path) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=DPI, bbox_inches="tight")
    _plt().close(fig)


def _panel_grid(plt, n: int, width: float, height: float, per_row: int = PANELS_PER_ROW):
    """A figure of ``n`` panels in rows of at most ``per_row`` (unused ones hidden): a row of
    seven panels would be shrunk on the page until its labels could not be read."""
    cols = max(1, min(per_row, n))
    rows = -(-n // cols)
    fig, axes = plt.subplots(
        rows, cols, figsize=(width * cols, height * rows), squeeze=False, layout="constrained"
    )
    flat = list(axes.ravel())
    for ax in flat[n:]:
        ax.set_visible(False)
    return fig, flat[:n]


def figure6(table: pd.DataFrame, path: Path) -> None:
    """Best of each architecture per metric, train and val bars."""
    plt = _plt()
    data = best_table(table)
    models = sorted(data["model"].unique())
    fig, axes = _panel_grid(plt, len(FIG6_METRICS), 2.7, 3.1)
    x = np.arange(len(models))
    for ax, (key, label, higher) in zip(axes, FIG6_METRICS, strict=True):
        for j, split in enumerate(SPLITS):
            vals = [
                float(data[(data.model == m) & (data.split == split)][key].iloc[0]) for m in models
            ]
            bars = ax.bar(x + (j - 0.5) * 0.38, np.nan_to_num(vals, nan=0.0), 0.38, label=split)
            for b, v in zip(bars, vals, strict=True):
                text = "none" if not np.isfinite(v) else f"{v:.3g}"
                ax.annotate(
                    text,
                    (b.get_x() + b.get_width() / 2, b.get_height()),
                    ha="center",
                    va="bottom",
                    fontsize=8,
                )
        ax.set_xticks(x, models)
        ax.set_title(f"{label}\n({'higher' if higher else 'lower'} is better)", fontsize=9)
    axes[0].legend(fontsize=8)
    fig.suptitle("Figure 6: best model of each architecture per metric")
    _save(fig, path)


def figure7(
    table: pd.DataFrame, path: Path, split: str = "val", metric: str = DEFAULT_METRIC
) -> None:
    """Best throw metric (``throw_metric``) per hyperparameter value, per architecture (one panel
    per setting)."""
    plt = _plt()
    metric = throw_metric(table, metric)
    settings = varying_settings(table) or ["model"]
    models = sorted(table["model"].unique())
    fig, axes = _panel_grid(plt, len(settings), 2.7, 3.1)
    col = f"{split}_{metric}"
    for ax, setting in zip(axes, settings, strict=True):
        values = sorted(table[setting].astype(str).unique(), key=_sort_key)
        x = np.arange(len(values))
        width = 0.8 / max(1, len(models))
        for j, model in enumerate(models):
            sub = table[table["model"] == model]
            ys = [best(sub[sub[setting].astype(str) == v][col], False) for v in values]
            ax.bar(x + (j - (len(models) - 1) / 2) * width, ys, width, label=model)
        ax.set_xticks(x, values, rotation=30 if len(values) > 3 else 0, fontsize=8)
        ax.set_title(setting, fontsize=9)
        ax.set_ylabel(f"best {split} {METRIC_LABELS[metric]}", fontsize=8)
    axes[0].legend(fontsize=8)
    name = METRIC_LABELS[metric].split(" (")[0]
    fig.suptitle(f"Figure 7: best {name} per hyperparameter value (missing: no release)")
    _save(fig, path)


def _sort_key(v: str) -> tuple[int, float | str]:
    try:
        return (0, float(v))
    except ValueError:
        return (1, v)


def figure8(table: pd.DataFrame, path: Path, metric: str = DEFAULT_METRIC) -> None:
    """Cosine similarity and the throw metric (``throw_metric``) against width, the other settings
    held at the values of each architecture's best run (lowest val throw metric)."""
    plt = _plt()
    metric = throw_metric(table, metric)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), layout="constrained")
    others = [c for c in varying_settings(table) if c != "hidden"]
    for model, sub in table.groupby("model", sort=True):
        ref = sub.loc[_best_index(sub, "val", metric)]
        same = np.ones(len(sub), dtype=bool)
        for c in others:
            same &= (sub[c].astype(str) == str(ref[c])).to_numpy()
        line = sub[same].sort_values("hidden")
        for ax, key in zip(axes, ("cosine", metric), strict=True):
            for split, style in (("train", "--"), ("val", "-")):
                y = line[f"{split}_{key}"].to_numpy(dtype=np.float64)
                ax.plot(
                    line["hidden"],
                    np.where(np.isfinite(y), y, np.nan),
                    style,
                    marker="o",
                    label=f"{model} {split}",
                )
    widths = sorted({int(h) for h in table["hidden"]})
    for ax, label in zip(axes, ("cosine similarity", METRIC_LABELS[metric]), strict=True):
        ax.set_xlabel("width (hidden units)")
        ax.set_ylabel(label)
        ax.set_xscale("log", base=2)
        ax.set_xticks(widths, [str(w) for w in widths])
        ax.minorticks_off()
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=8)
    held = ", ".join(others) if others else "nothing else varies"
    fig.suptitle(
        f"Figure 8: width, other settings held at each architecture's best ({held})", fontsize=9
    )
    _save(fig, path)


# ------------------------------------------------------------------------------- report

FIGURES = {
    "fig6_best_per_metric.png": figure6,
    "fig7_best_throw_per_value.png": figure7,
    "fig8_width.png": figure8,
}


def make_report(
    source: str | os.PathLike[str],
    out: str | os.PathLike[str] | None = None,
    metric: str = DEFAULT_METRIC,
    overwrite: bool | None = None,
) -> Path:
    """Write the figures and ``index.html`` for a sweep folder or a results table file; return
    the index path. Default output: ``SWEEP_DIR/report`` (beside a table file: ``report``).
    ``metric`` is the throw metric of Figures 7-8 and of the best runs (see ``throw_metric``).

    The folder is written under a temporary name and renamed into place as one unit. An
    existing folder is replaced only when it is a mimic report (its index.html says so) or
    empty, and with ``overwrite`` False (``mimic report --out`` without ``--overwrite``) not
    even then; None replaces a report without asking."""
    source = Path(source)
    if out is None:
        out = (source if source.is_dir() else source.parent) / "report"
    out = Path(out)
    check_output_dir(
        out, own=is_report, kind="a mimic report", overwrite=overwrite, inputs=(source,)
    )
    table = load_table(source)
    runs = ok_runs(table)
    metric = throw_metric(runs, metric)
    with atomic_dir(out) as tmp:
        figure6(runs, tmp / "fig6_best_per_metric.png")
        figure7(runs, tmp / "fig7_best_throw_per_value.png", metric=metric)
        figure8(runs, tmp / "fig8_width.png", metric=metric)
        share = release_share(runs)
        tops = best_runs(runs, metric=metric)
        share.to_csv(tmp / "release_share.csv", index=False)
        tops.to_csv(tmp / "best_runs.csv", index=False)
        seeds = seed_summary(runs)
        seeds.to_csv(tmp / "seeds.csv", index=False)
        notes = best_run_notes(source, tops)
        (tmp / "index.html").write_text(_html(table, runs, share, tops, metric, seeds, notes))
    return out / "index.html"


#: What the first bytes of a mimic report's index.html hold (``is_report``).
REPORT_TITLE = "<title>mimic sweep report</title>"


def is_report(folder: Path) -> bool:
    """Whether ``folder`` is a report ``make_report`` wrote (its index.html has the title)."""
    try:
        with (folder / "index.html").open("rb") as fh:
            return REPORT_TITLE.encode() in fh.read(4096)
    except OSError:
        return False


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return "inf" if np.isinf(v) else ("" if np.isnan(v) else f"{v:.4g}")
    return str(v)


def _html_table(name: str, df: pd.DataFrame, key: int = 1) -> str:
    """``df`` in a named frame that fits the page (mimic.evaluation.report_tables)."""
    return table_frame(name, df, key=key, fmt=_fmt)


def best_run_notes(source: Path, tops: pd.DataFrame) -> list[str]:
    """The loss notes (mimic.evaluation.report_training) of each architecture's best run, read
    from the sweep folder's run folders (``runs/RUN_ID/policy``); none for a bare table file."""
    from mimic.evaluation.report_training import run_loss_notes

    notes: list[str] = []
    if not source.is_dir() or "run_id" not in tops:
        return notes
    for run_id in tops["run_id"]:
        policy = source / "runs" / str(run_id) / "policy"
        if (policy / "run.json").is_file():
            notes += run_loss_notes(policy, name=f"run {run_id}")
    return notes


def _html(
    table: pd.DataFrame,
    runs: pd.DataFrame,
    share: pd.DataFrame,
    tops: pd.DataFrame,
    metric: str = DEFAULT_METRIC,
    seeds: pd.DataFrame | None = None,
    notes: list[str] | None = None,
) -> str:
    n_failed = len(table) - len(runs)
    seed_part = ""
    if seeds is not None and len(seeds) and int(seeds["seeds"].max()) > 1:
        seed_part = (
            "<h2>Mean ± sd over seeds per setting (validation)</h2>\n<p>A difference between "
            "two settings smaller than about two sd is within seed noise.</p>\n"
            + _html_table("Seeds", seed_display(seeds))
        )
    label = html.escape(METRIC_LABELS[metric].split(" (")[0])
    note_part = ""
    if notes:
        note_part = "<ul class='notes'>" + "".join(f"<li>{html.escape(n)}</li>" for n in notes)
        note_part += "</ul>"
    figs = "\n".join(f'<p><img src="{html.escape(n)}" alt="{html.escape(n)}"></p>' for n in FIGURES)
    return f"""<!doctype html>
<html><head><meta charset="utf-8"><title>mimic sweep report</title>
<style>body{{font-family:sans-serif;margin:1.5em auto;max-width:1200px;padding:0 1em}}
img{{max-width:100%}} ul.notes{{color:#7a4a00}}
{TABLE_CSS}</style></head><body>
<h1>Sweep report</h1>
<p>{len(runs)} finished runs ({n_failed} failed). Throw metrics "inf": some rollout never
released. Metrics: paper Section 5.5 (Eq. 19-25) and mimic's throw metrics.</p>
<p>Which throw number to trust: <b>target_miss</b> (m) is how far the rollout's bottle lands
from the commanded target (robust release velocity at the bottle, the session's drag): what a
user of the throw wants, compared with <b>target_miss_demo</b>, the same for the demonstrations
(the floor set by the data). <b>throw_error_robust</b> is the paper's comparison (rollout's
landing against the demo's) with that estimator. <b>throw_error</b> is the paper's own (Eq. 21-25:
one-step velocity of the tool marker, no drag), kept for comparison with the paper: a millimetre
of mocap noise moves it by decimetres.</p>
<h2>Best run per architecture (lowest val {label})</h2>
{note_part}
{_html_table("Best runs", tops)}
<h2>Models that release on every rollout</h2>
{_html_table("Release on every rollout", share)}
{seed_part}
<h2>Figures</h2>
{figs}
<h2>All runs</h2>
{_html_table("All runs", table)}
</body></html>
"""
