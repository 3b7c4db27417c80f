"""A self-contained HTML page for a demo run: tables, figures and an interactive 3D view.

Everything is embedded (PNG figures as data URIs, plotly.js inline), so the page opens offline
from any folder. The page records JavaScript errors into ``#js-errors`` and marks each plotly view
with ``data-rendered="1"`` once drawn, so a headless browser test can check it rendered.
"""

from __future__ import annotations

import base64
import html
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mimic.evaluation.report_tables import TABLE_CSS, table_frame
from mimic.io_utils import write_text_atomic


@dataclass
class Trajectory3D:
    """One tool path for the 3D view, in the robot base frame (metres)."""

    name: str
    positions: np.ndarray  # [N, 3]
    release_index: int | None = None
    target: np.ndarray | None = None  # [3]
    landing: np.ndarray | None = None  # [3]
    arm_poses: list[np.ndarray] = field(default_factory=list)  # each [K, 3]: base .. TCP (FK)
    flight: np.ndarray | None = None  # [M, 3] the bottle from release to landing
    table_z: float | None = None  # height of the table top (base frame)


@dataclass
class ReportSection:
    """A titled block of the page: optional text, named tables, notes (one sentence each, below
    the text: what a reader must not miss, such as a validation loss that rose) and figures (PNG
    paths, shown at their own size so their labels stay readable)."""

    title: str
    text: str = ""
    tables: list[tuple[str, pd.DataFrame]] = field(default_factory=list)
    figures: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


_ERROR_HOOK = """<script>
window.__jsErrors = [];
window.addEventListener('error', function (e) {
  window.__jsErrors.push(String(e.message || e));
  var box = document.getElementById('js-errors');
  if (box) {
    box.textContent = window.__jsErrors.join('\\n');
    box.dataset.count = window.__jsErrors.length;
  }
});
</script>"""

_STYLE = f"""<style>
body {{ font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1200px; padding: 0 1em;
  color: #222; }}
h1 {{ margin-bottom: 0.2em; }} h2 {{ border-bottom: 1px solid #ccc; padding-bottom: 0.2em; }}
{TABLE_CSS}
.figs {{ display: flex; flex-wrap: wrap; gap: 10px; }}
.figs img {{ max-width: 100%; border: 1px solid #ddd; }}
ul.notes {{ color: #7a4a00; }}
#js-errors {{ color: #b00; white-space: pre; }}
</style>"""


def _img_tag(path: Path) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode()
    return f'<img alt="{html.escape(Path(path).name)}" src="data:image/png;base64,{data}">'


def _key_columns(df: pd.DataFrame) -> int:
    """How many leading columns name a row (text or whole numbers, such as ``model, split`` or
    ``throw, method``; at most two): repeated in each part of a table split to fit the page."""
    n = 0
    for col in df.columns[:2]:
        if pd.api.types.is_float_dtype(df[col]):
            break
        n += 1
    return max(1, n)


def trajectory_figure_html(trajectories: Sequence[Trajectory3D], div_id: str = "view3d") -> str:
    """Plotly 3D view of tool paths with release points, targets and landings (paper Fig. 5a)."""
    import plotly.graph_objects as go
    import plotly.io as pio

    fig = go.Figure()
    for i, tr in enumerate(trajectories):
        color = f"hsl({(i * 97) % 360}, 70%, 45%)"
        for trace in _throw_traces(tr, color):
            fig.add_trace(trace)
    tables = [tr.table_z for tr in trajectories if tr.table_z is not None]
    if tables:
        fig.add_trace(_table_trace(float(tables[0])))
    fig.add_trace(_marker_trace([0, 0, 0], "robot base", size=7, color="black", symbol="square"))
    fig.update_layout(
        height=640,
        margin={"l": 0, "r": 0, "t": 30, "b": 0},
        scene={
            "aspectmode": "data",
            "xaxis_title": "x (m)",
            "yaxis_title": "y (m)",
            "zaxis_title": "z (m)",
        },
        title=(
            "Throws in the robot base frame: arm (FK), tool path, ◆ release, bottle flight, "
            "✚ target, ● landing, table"
        ),
    )
    post = f"var d=document.getElementById('{div_id}'); if (d) {{ d.dataset.rendered='1'; }}"
    return pio.to_html(fig, include_plotlyjs=True, full_html=False, div_id=div_id, post_script=post)


def _throw_traces(tr: Trajectory3D, color: str) -> list[Any]:
    """The plotly traces of one throw, in legend order: its tool path, release point, arm
    poses (fading in), bottle flight, target and landing (those it has)."""
    import plotly.graph_objects as go

    p = np.asarray(tr.positions)
    traces = [_line_trace(p, tr.name, {"color": color, "width": 5})]
    if tr.release_index is not None:
        traces.append(_marker_trace(p[tr.release_index], f"{tr.name} release", size=6,
                                    color=color, symbol="diamond"))  # fmt: skip
    for k, arm in enumerate(tr.arm_poses):
        a = np.asarray(arm)
        traces.append(
            go.Scatter3d(
                x=a[:, 0],
                y=a[:, 1],
                z=a[:, 2],
                mode="lines+markers",
                name=f"{tr.name} arm {k + 1}",
                legendgroup=tr.name,
                showlegend=k == 0,
                line={"color": color, "width": 9},
                marker={"size": 3, "color": "#444"},
                opacity=0.35 + 0.65 * (k + 1) / len(tr.arm_poses),
            )
        )
    if tr.flight is not None and len(tr.flight):
        traces.append(_line_trace(np.asarray(tr.flight), f"{tr.name} bottle flight",
                                  {"color": color, "width": 3, "dash": "dash"}))  # fmt: skip
    for label, pt, sym in (("target", tr.target, "cross"), ("landing", tr.landing, "circle")):
        if pt is not None and np.all(np.isfinite(pt)):
            traces.append(_marker_trace(pt, f"{tr.name} {label}", size=5, color=color,
                                        symbol=sym))  # fmt: skip
    return traces


def _line_trace(p: np.ndarray, name: str, line: dict[str, Any]) -> Any:
    """A 3D polyline through the points ``p`` [N, 3]."""
    import plotly.graph_objects as go

    return go.Scatter3d(x=p[:, 0], y=p[:, 1], z=p[:, 2], mode="lines", name=name, line=line)


def _marker_trace(
    pt: Sequence[float] | np.ndarray, name: str, *, size: int, color: str, symbol: str
) -> Any:
    """One 3D marker at the point ``pt`` [3]."""
    import plotly.graph_objects as go

    return go.Scatter3d(
        x=[pt[0]],
        y=[pt[1]],
        z=[pt[2]],
        mode="markers",
        name=name,
        marker={"size": size, "color": color, "symbol": symbol},
    )


def _table_trace(z: float) -> Any:
    """The table top at height ``z`` (base frame), 1.2 m x 1.2 m around the base."""
    import plotly.graph_objects as go

    h = 0.6
    return go.Mesh3d(
        x=[-h, h, h, -h],
        y=[-h, -h, h, h],
        z=[z] * 4,
        i=[0, 0],
        j=[1, 2],
        k=[2, 3],
        name="table",
        color="#bbbbbb",
        opacity=0.4,
        showlegend=True,
    )


def write_report(
    path: str | os.PathLike[str],
    title: str,
    sections: Sequence[ReportSection],
    trajectories: Sequence[Trajectory3D] = (),
) -> Path:
    """Write the page atomically and return its path."""
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title>",
        _ERROR_HOOK,
        _STYLE,
        "</head><body>",
        f"<h1>{html.escape(title)}</h1>",
        "<div id='js-errors' data-count='0'></div>",
    ]
    if trajectories:
        parts.append("<h2>Generated throws (3D)</h2>")
        parts.append(trajectory_figure_html(trajectories))
    for sec in sections:
        parts.append(f"<h2>{html.escape(sec.title)}</h2>")
        if sec.text:
            parts.append(f"<p>{html.escape(sec.text)}</p>")
        if sec.notes:
            items = "".join(f"<li>{html.escape(n)}</li>" for n in sec.notes)
            parts.append(f"<ul class='notes'>{items}</ul>")
        for caption, df in sec.tables:
            parts.append(table_frame(caption or sec.title, df, key=_key_columns(df)))
        if sec.figures:
            parts.append(
                "<div class='figs'>" + "".join(_img_tag(f) for f in sec.figures) + "</div>"
            )
    parts.append("</body></html>")
    path = Path(path)
    write_text_atomic(path, "\n".join(parts))
    return path
