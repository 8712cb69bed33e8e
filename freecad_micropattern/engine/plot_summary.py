"""A batch at a glance: one page, a row per job with its figures and its map's thumbnail.

Rows are dicts: ``index``, ``input`` (path), ``status`` ("ok"/"failed"), ``error``,
``points``, ``figures`` (the job's quality dict) and ``thumbnail`` (PNG bytes of its
uniformity map, :func:`.plot.render` at :data:`.plot.THUMBNAIL_DPI`, or None).  The page grows
with the jobs (one page, however many), PNG, SVG or PDF by extension, written atomically.
"""

import io
import os

from .plot import figures_line, plot_format, render
from .writers import atomic_write

#: Inches per job row and for the title.
ROW, HEAD, WIDTH = 2.7, 0.9, 12.0


def _text(row):
    name = os.path.basename(row.get("input") or "?")
    head = "%d. %s" % (row.get("index", 0), name)
    if row.get("status") != "ok":
        return head, "FAILED: %s" % (row.get("error") or "unknown error"), None
    f = row.get("figures") or {}
    worst = f.get("worst_region")
    where = "no hole regions"
    if worst:
        where = "worst hole region %.3g mm²%s" % (
            worst["area_mm2"], " on %s" % worst["face"] if worst.get("face") is not None else "")
    body = "%d points at d = %g mm\n%s\n%s" % (row.get("points") or 0, f.get("pitch_mm", 0.0),
                                              figures_line(f), where)
    return head, body, f


def _flag(f):
    """"check" when a figure misses the uniformity targets (within ±5 % ≥ 0.95, crowded and
    holes ≤ 0.5 %), else "" (the targets of docs/architecture.md)."""
    if not f:
        return ""
    bad = ((f.get("within5") is not None and f["within5"] < 0.95)
           or (f.get("crowded") or 0) > 0.005 or (f.get("holes") or 0) > 0.005)
    return "check" if bad else ""


def summary_figure(rows, title="batch"):
    """A matplotlib Figure: the title, then one row per job (text left, thumbnail right)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.image as mpimg
    from matplotlib.figure import Figure

    n = max(1, len(rows))
    height = HEAD + ROW * n
    fig = Figure(figsize=(WIDTH, height), dpi=100)
    ok = sum(1 for r in rows if r.get("status") == "ok")
    fig.text(0.02, 1 - 0.35 / height, "%s: %d jobs, %d ok, %d failed"
             % (title, len(rows), ok, len(rows) - ok), fontsize=12, va="top")
    for i, row in enumerate(rows):
        top = 1 - (HEAD + ROW * i) / height
        head, body, f = _text(row)
        flag = _flag(f)
        fig.text(0.02, top - 0.05 / height, head + ("   [%s]" % flag if flag else ""),
                 fontsize=9.5, va="top", weight="bold",
                 color="#b00000" if flag or row.get("status") != "ok" else "black")
        fig.text(0.02, top - 0.32 / height, body, fontsize=8, va="top", family="monospace",
                 wrap=True)
        if row.get("thumbnail"):
            ax = fig.add_axes([0.47, top - (ROW - 0.05) / height, 0.52, (ROW - 0.1) / height])
            ax.imshow(mpimg.imread(io.BytesIO(row["thumbnail"]), format="png"))
            ax.axis("off")
    return fig


def write_summary(path, rows, title="batch"):
    """Write :func:`summary_figure` at ``path`` (atomically); returns the path."""
    fmt = plot_format(path)
    data = render(summary_figure(rows, title), fmt)
    atomic_write(path, lambda fh: fh.write(data), mode="wb")
    return path
