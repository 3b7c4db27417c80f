"""Open a page in headless Chromium (Debian's ``chromium``), dump its DOM and take a screenshot.

Used by the tests to check that ``index.html`` renders its tables and the 3D view without
JavaScript errors. WebGL runs on SwiftShader (software), so no GPU is needed.
"""

from __future__ import annotations

import html
import json
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
]


@dataclass
class PageRender:
    """What the browser made of a page: its DOM after scripts ran, and a screenshot."""

    dom: str
    screenshot: Path | None


def find_chromium() -> str | None:
    """Path of a Chromium binary, or None when none is installed."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


def render_page(
    page: str | Path, screenshot: str | Path | None = None, budget_ms: int = 15000
) -> PageRender:
    """Load ``page`` headless; return the DOM after ``budget_ms`` of virtual time (and a PNG)."""
    exe = find_chromium()
    if exe is None:
        raise RuntimeError("chromium is not installed (apt-get install chromium)")
    url = Path(page).resolve().as_uri()
    with tempfile.TemporaryDirectory() as profile:
        base = [exe, *_FLAGS, f"--user-data-dir={profile}", f"--virtual-time-budget={budget_ms}"]
        dom = subprocess.run(
            [*base, "--dump-dom", url], capture_output=True, text=True, timeout=180, check=True
        ).stdout
        shot = None
        if screenshot is not None:
            shot = Path(screenshot).resolve()
            subprocess.run(
                [*base, f"--screenshot={shot}", "--window-size=1280,1600", url],
                capture_output=True,
                timeout=180,
                check=True,
            )
    return PageRender(dom=dom, screenshot=shot)


#: Run in the page after it loaded: every table frame's (and bare table's) scroll width against
#: the width it has, every image's shown width against its own, as JSON in ``#layout-measure``.
_MEASURE_JS = """<script>
window.addEventListener('load', function () {
  var page = document.documentElement;
  var out = {page: {scroll: page.scrollWidth, client: page.clientWidth}, tables: [], images: []};
  var right = document.body.getBoundingClientRect().right;
  document.querySelectorAll('table').forEach(function (t, i) {
    var frame = t.closest('figure.table-frame');
    var box = frame || t;
    out.tables.push({
      name: frame ? frame.dataset.name : ('table ' + i), framed: !!frame,
      scroll: box.scrollWidth, client: box.clientWidth,
      right: t.getBoundingClientRect().right, page_right: right});
  });
  document.querySelectorAll('img').forEach(function (im) {
    out.images.push({name: im.alt, natural: im.naturalWidth, shown: im.clientWidth});
  });
  var pre = document.createElement('pre');
  pre.id = 'layout-measure';
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>"""


@dataclass
class PageLayout:
    """How a page laid out at a window width: the page's and each table's widths (CSS px) and
    each image's own and shown width."""

    width: int
    page: dict[str, float]
    tables: list[dict[str, Any]]
    images: list[dict[str, Any]]

    def overflowing_tables(self) -> list[str]:
        """Names of the tables wider than their frame or than the page's body (1 px slack), and
        "the page" when the page itself scrolls sideways."""
        names = [
            t["name"]
            for t in self.tables
            if t["scroll"] > t["client"] + 1 or t["right"] > t["page_right"] + 1
        ]
        if self.page["scroll"] > self.page["client"] + 1:
            names.append("the page")
        return names

    def shrunk_images(self, least: float = 0.98) -> list[str]:
        """Names of the images shown at less than ``least`` of their own width (their labels
        shrink with them)."""
        return [
            f"{im['name']} ({im['shown']} of {im['natural']} px)"
            for im in self.images
            if im["natural"] and im["shown"] < least * im["natural"]
        ]


def measure_layout(page: str | Path, width: int = 1280, budget_ms: int = 15000) -> PageLayout:
    """Lay ``page`` out in headless Chromium in a ``width`` px wide window and measure it (a
    copy of the page with a measuring script, its relative links resolved against the page's
    folder; the page itself is not changed)."""
    exe = find_chromium()
    if exe is None:
        raise RuntimeError("chromium is not installed (apt-get install chromium)")
    page = Path(page).resolve()
    text = page.read_text(encoding="utf-8")
    base = f"<base href='{page.parent.as_uri()}/'>"
    text = text.replace("<head>", "<head>" + base, 1).replace("</body>", _MEASURE_JS + "</body>")
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / "measure.html"
        copy.write_text(text, encoding="utf-8")
        flags = [*_FLAGS, f"--user-data-dir={tmp}/profile", f"--virtual-time-budget={budget_ms}"]
        dom = subprocess.run(
            [exe, *flags, f"--window-size={width},1000", "--dump-dom", copy.as_uri()],
            capture_output=True,
            text=True,
            timeout=180,
            check=True,
        ).stdout
    m = re.search(r'<pre id="layout-measure">(.*?)</pre>', dom, re.S)
    if m is None:
        raise RuntimeError(f"{page}: the measuring script did not run")
    data = json.loads(html.unescape(m.group(1)))
    return PageLayout(width=width, page=data["page"], tables=data["tables"], images=data["images"])
