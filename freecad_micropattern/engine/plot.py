"""A picture of uniformity: points coloured by nearest-neighbour spacing, and its histogram.

Uses matplotlib's Agg backend (Debian's python3-matplotlib), so it works
headless; the file is written atomically.
"""

import io

import numpy as np

from .quality import nearest_neighbour_distances
from .writers import atomic_write

MAX_SCATTER = 150_000


def uniformity_figure(points, pitch, title="", quality=None):
    """A matplotlib Figure: spacing map (3D) and spacing histogram.

    points: (N, 3) float64 mm; pitch: mm; quality: optional dict from
    ``quality.measure`` whose figures are printed under the histogram.
    """
    import matplotlib

    matplotlib.use("Agg", force=True)
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d import Axes3D  # noqa: F401  (registers the 3d projection)

    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    nn = nearest_neighbour_distances(pts) / pitch if len(pts) > 1 else np.zeros(len(pts))
    fig = Figure(figsize=(12, 5.2), dpi=110)
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    step = max(1, len(pts) // MAX_SCATTER)
    sel = slice(None, None, step)
    rel = np.clip(nn, 0.8, 1.2)
    sc = ax.scatter(pts[sel, 0], pts[sel, 1], pts[sel, 2], c=rel[sel], cmap="coolwarm",
                    vmin=0.8, vmax=1.2, s=max(0.3, 6.0 / np.sqrt(max(1, len(pts[sel])) / 1000.0)),
                    linewidths=0)
    ax.set_xlabel("x mm")
    ax.set_ylabel("y mm")
    ax.set_zlabel("z mm")
    span = np.ptp(pts, axis=0).max() if len(pts) else 1.0
    mid = pts.mean(axis=0) if len(pts) else np.zeros(3)
    for setter, m in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), mid):
        setter(m - span / 2, m + span / 2)
    cb = fig.colorbar(sc, ax=ax, shrink=0.7, pad=0.1)
    cb.set_label("nearest neighbour / pitch")
    drawn = "" if step == 1 else " (every %dth drawn)" % step
    ax.set_title("%s%d points at d = %g mm%s"
                 % (title + ": " if title else "", len(pts), pitch, drawn))
    hx = fig.add_subplot(1, 2, 2)
    if len(pts) > 1:
        hx.hist(np.clip(nn, 0, 2), bins=200, range=(0, 2), color="#4a7ab7")
    hx.axvspan(0.95, 1.05, color="#8fd18f", alpha=0.35, label="within ±5 % of d")
    hx.axvline(0.9, color="#d45050", lw=1, ls="--", label="crowded below 0.9 d")
    hx.set_xlabel("nearest-neighbour distance / pitch")
    hx.set_ylabel("points")
    hx.set_yscale("log")
    hx.legend(loc="upper left")
    if quality:
        def pct(key):
            v = quality.get(key)
            return "–" if v is None else "%.2f %%" % (100 * v)
        hx.set_title("coverage %s   within ±5 %% %s   crowded %s   holes %s"
                     % (pct("coverage"), pct("within5"), pct("crowded"), pct("holes")), fontsize=9)
    fig.tight_layout()
    return fig


def write_uniformity_plot(path, points, pitch, title="", quality=None):
    """Write :func:`uniformity_figure` as a PNG at ``path`` (atomically)."""
    fig = uniformity_figure(points, pitch, title, quality)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    data = buf.getvalue()
    atomic_write(path, lambda fh: fh.write(data), mode="wb")
    return path
