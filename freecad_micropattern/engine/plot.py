"""The uniformity map: every face laid flat, points coloured by spacing, holes and crowding
marked, the spacing histogram beside it.

Drawn from :class:`~.flat_map.Panel` lists (the quality computation's own per-point spacing,
hole samples and regions) with matplotlib's Agg backend (Debian's python3-matplotlib), so
it works headless.  PNG, SVG or PDF by the file's extension; the dots are rasterised in SVG
and PDF (a million vector markers would make a file no viewer opens), lines and text stay
vector.  Where the points are denser than the pixels they become an image (each pixel the
mean spacing of its points), so a million points draw as fast as a thousand; hole and margin
samples are always an image of cells of 1.6 sample spacings (every hole region shows, however
small).  Files are written atomically.
"""

import io
import math
import os

import numpy as np

from .errors import SettingsError
from .quality import CROWDED_BELOW, HOLE_RADIUS
from .writers import atomic_write

#: Crowded points ringed at most.
MAX_CROWDED = 50_000
#: Faces drawn, the largest (and every one with a listed hole region) first.
MAX_PANELS = 9
#: The colour scale of nearest-neighbour distance / pitch.
SCALE = (0.8, 1.2)
COLOURS = {"crowded": "#d000d0", "hole": "#111111", "margin": "#cfcfcf", "edge": "#333333",
           "worst": "#00a000"}
FORMATS = ("png", "svg", "pdf")


def spacing_colours(rel):
    """(n, 3) float64 RGB 0-1 of nearest-neighbour distances / pitch ``rel`` (n,): the map's
    colour scale (coolwarm over :data:`SCALE`), crowded points (< :data:`CROWDED_BELOW`) in
    the map's crowded colour, undefined ones (NaN, inf: a lone point) at the scale's top."""
    from matplotlib import colormaps
    from matplotlib.colors import to_rgb

    rel = np.asarray(rel, dtype=np.float64).reshape(-1)
    r = np.where(np.isfinite(rel), rel, SCALE[1])
    out = colormaps["coolwarm"]((np.clip(r, *SCALE) - SCALE[0]) / (SCALE[1] - SCALE[0]))[:, :3]
    out[r < CROWDED_BELOW] = to_rgb(COLOURS["crowded"])
    return out


def plot_format(path):
    """The format of a map file from its extension; SettingsError for any other."""
    ext = os.path.splitext(os.fspath(path))[1].lower().lstrip(".")
    if ext not in FORMATS:
        raise SettingsError("the map %s must end in .png, .svg or .pdf (got %s)"
                            % (path, "." + ext if ext else "no extension"), setting="plot")
    return ext


def _pct(figures, key):
    v = (figures or {}).get(key)
    return "–" if v is None else "%.2f %%" % (100 * v)


def figures_line(figures):
    """``coverage … within ±5 % … crowded … holes …`` of a quality dict."""
    return "coverage %s   within ±5 %% %s   crowded %s   holes %s" % tuple(
        _pct(figures, k) for k in ("coverage", "within5", "crowded", "holes"))


def _order(panels, figures):
    """The panels to draw: the faces of the listed hole regions first, then by area."""
    named = [e.get("face_index", e.get("face")) for e in
             (figures or {}).get("hole_regions_largest") or []]
    first = [p for p in panels if p.face in named]
    rest = [p for p in panels if p.face not in named]
    chosen = (first + rest)[:MAX_PANELS]
    return sorted(chosen, key=lambda p: -p.area)


def _extent(panel):
    """(lo (2,), hi (2,)) mm: the panel's points, boundary and holes, padded 3 %."""
    stack = [a for a in (panel.points, panel.edges.reshape(-1, 2), panel.holes) if len(a)]
    if not stack:
        return np.zeros(2), np.ones(2)
    # column by column: numpy 1.24 reduces an (n, 2) array along axis 0 ten times slower
    # (26 ms at a million points), and a concatenated copy costs more again
    lo = np.array([min(a[:, j].min() for a in stack) for j in (0, 1)])
    hi = np.array([max(a[:, j].max() for a in stack) for j in (0, 1)])
    pad = 0.03 * max(float((hi - lo).max()), 1e-9)
    return lo - pad, hi + pad


#: Inches around each panel for its title, tick labels and axis labels.
PAD_X, PAD_Y = 0.72, 0.72
#: A face is drawn at least this share of the largest one's size (else at the common scale).
MIN_SIZE = 0.3


def _sizes(shown):
    """(w, h) of every panel in "mm" of the common scale (small faces enlarged to MIN_SIZE)."""
    ext = [_extent(p) for p in shown]
    wh = np.array([hi - lo for lo, hi in ext], dtype=float)
    big = float(wh.max()) if len(wh) else 1.0
    grow = np.maximum(1.0, MIN_SIZE * big / np.maximum(wh.max(axis=1), 1e-12))
    return ext, wh * grow[:, None]


def pack(sizes, width, height):
    """Place boxes ``sizes`` (k, 2) in rows inside ``width`` × ``height`` inches.

    Every box keeps its aspect at one common scale, with :data:`PAD_X`/:data:`PAD_Y` inches
    around it; the number of rows that allows the largest scale wins (boxes go, largest
    first, to the row with the least width).  Returns ``(scale inches per unit, [(x, y)
    lower-left inches, ...])``.
    """
    k = len(sizes)
    best = None
    for rows in range(1, k + 1):
        members = [[] for _ in range(rows)]
        used = np.zeros(rows)
        for i in np.argsort(-sizes[:, 0] * sizes[:, 1], kind="stable"):
            r = int(np.argmin(used))
            members[r].append(int(i))
            used[r] += sizes[i, 0]
        members = [m for m in members if m]
        tall = [max(sizes[i, 1] for i in m) for m in members]
        by_w = min((width - len(m) * PAD_X) / sum(sizes[i, 0] for i in m) for m in members)
        by_h = (height - len(members) * PAD_Y) / sum(tall)
        scale = min(by_w, by_h)
        if scale > 0 and (best is None or scale > best[0]):
            best = (scale, members, tall)
    if best is None:
        return 0.0, [(0.0, 0.0)] * k
    scale, members, tall = best
    where = [None] * k
    y = height
    for m, t in zip(members, tall):
        y -= t * scale + PAD_Y
        x = 0.0
        for i in m:
            where[i] = (x + PAD_X * 0.8, y + PAD_Y * 0.5 + (t - sizes[i, 1]) * scale)
            x += sizes[i, 0] * scale + PAD_X
    return scale, where


def _raster(xy, values, lo, hi, cell):
    """(grid (ny, nx) of the mean of ``values`` per cell, NaN where empty) of points ``xy``."""
    n = np.maximum(1, np.ceil((hi - lo) / cell).astype(int))
    ij = np.clip(((xy - lo) / cell).astype(int), 0, n - 1)
    flat = ij[:, 1] * n[0] + ij[:, 0]
    count = np.bincount(flat, minlength=n[0] * n[1])
    total = np.bincount(flat, values, minlength=n[0] * n[1])
    with np.errstate(invalid="ignore", divide="ignore"):
        grid = np.where(count > 0, total / count, np.nan)
    return grid.reshape(n[1], n[0])


def _draw_panel(ax, panel, rel, pitch, spacing, px_per_mm, worst):
    """One face: margin and holes as images, points by spacing (dots, or an image where they
    are denser than the pixels), crowded rings, boundary, the worst region boxed."""
    from matplotlib.collections import LineCollection
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Rectangle

    lo, hi = _extent(panel)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="datalim")
    box = dict(extent=(lo[0], hi[0], lo[1], hi[1]), origin="lower", interpolation="nearest",
               aspect="auto")
    pixel = 1.0 / px_per_mm
    cell = max(pixel, 1.6 * spacing)
    layer = np.full(tuple(np.maximum(1, np.ceil((hi - lo) / cell).astype(int))[::-1]), np.nan)
    for xy, value in ((panel.margin, 0.0), (panel.holes, 1.0)):
        if len(xy):
            grid = _raster(xy, np.full(len(xy), value), lo, hi, cell)
            layer = np.where(np.isfinite(grid), np.fmax(grid, np.nan_to_num(layer, nan=-1)),
                             layer)
    if np.isfinite(layer).any():
        ax.imshow(layer, cmap=ListedColormap([COLOURS["margin"], COLOURS["hole"]]), vmin=0,
                  vmax=1, zorder=1, **box)
    sc = None
    if len(panel.points):
        r = np.clip(np.where(np.isfinite(rel), rel, SCALE[1]), *SCALE)
        style = dict(cmap="coolwarm", vmin=SCALE[0], vmax=SCALE[1], zorder=3)
        if pitch * px_per_mm >= 2.5:
            dot = min(12.0, max(1.0, 0.8 * pitch * px_per_mm * 72.0 / ax.figure.dpi))
            sc = ax.scatter(panel.points[:, 0], panel.points[:, 1], s=dot * dot, c=r,
                            linewidths=0, rasterized=True, **style)
        else:
            sc = ax.imshow(_raster(panel.points, r, lo, hi, pixel), **style, **box)
        crowded = panel.points[rel < CROWDED_BELOW][:MAX_CROWDED]
        if len(crowded):
            ring = min(14.0, max(3.0, 1.2 * pitch * px_per_mm * 72.0 / ax.figure.dpi))
            ax.scatter(crowded[:, 0], crowded[:, 1], s=ring * ring, facecolors="none",
                       edgecolors=COLOURS["crowded"], linewidths=0.8, rasterized=True,
                       zorder=4)
    if len(panel.edges):
        ax.add_collection(LineCollection(panel.edges, colors=COLOURS["edge"], linewidths=0.6,
                                         zorder=5))
    mine = panel.holes[panel.hole_region == 0]
    if worst and len(mine):
        pad = max(pitch, 6.0 / px_per_mm)               # at least 6 pixels around it
        a, b = mine.min(axis=0) - pad, mine.max(axis=0) + pad
        ax.add_patch(Rectangle(a, *(b - a), fill=False, edgecolor=COLOURS["worst"], lw=1.4,
                               zorder=6))
        ax.annotate("worst hole region", (a[0], b[1]), color=COLOURS["worst"], fontsize=7,
                    xytext=(0, 2), textcoords="offset points", zorder=6)
    what = ("along %s, mm", "u", "v") if panel.kind == "surface" else ("%s, mm", "e1", "e2")
    ax.set_xlabel(what[0] % what[1], fontsize=7, labelpad=1)
    ax.set_ylabel(what[0] % what[2], fontsize=7, labelpad=1)
    ax.tick_params(labelsize=6, pad=1)
    ax.locator_params(nbins=4)
    ax.set_title("%s%s\n%.4g mm², %d points" % (panel.label, "" if panel.kind == "surface"
                                                 else " (projected)", panel.area,
                                                 len(panel.points)),
                 fontsize=7, linespacing=1.1)
    return sc


#: Figure size (inches) and the map's share of it; the compact map (the task panel's) is
#: the panels alone.
FIGSIZE = (13.0, 6.8)
MAP_BOX = (0.1, 0.35, 8.7, 5.55)          # x, y, width, height inches
COMPACT_FIGSIZE = (5.4, 3.9)
COMPACT_MAP_BOX = (0.0, 0.0, 5.3, 3.3)
DPI = 110
#: Resolution of a batch summary's thumbnails (13 in wide: 455 pixels).
THUMBNAIL_DPI = 35


def uniformity_map(panels, pitch, figures, nn, title="", spacing=None, dpi=DPI, compact=False):
    """A matplotlib Figure: the faces flat (one panel each, at one scale, laid out by size),
    the spacing histogram and the figures (``compact``: the faces and the figures only).

    panels: list of :class:`~.flat_map.Panel`; pitch: d, mm; figures: the quality dict;
    nn: (N,) float64 mm, every point's nearest-neighbour distance (``QualityDetail.nn``, or
    None); spacing: the hole samples' spacing, mm (default d / √30).
    """
    import matplotlib

    matplotlib.use("Agg", force=True)
    from matplotlib.figure import Figure

    d = float(pitch)
    spacing = d / math.sqrt(30.0) if spacing is None else float(spacing)
    n_all = sum(len(p.points) for p in panels)
    size = max([int(p.index.max()) + 1 for p in panels if len(p.index)] + [0])
    nn = np.full(size, d) if nn is None else np.asarray(nn, dtype=float)
    rel_all = nn / d
    shown = _order(panels, figures)

    figsize, box = (COMPACT_FIGSIZE, COMPACT_MAP_BOX) if compact else (FIGSIZE, MAP_BOX)
    fig = Figure(figsize=figsize, dpi=dpi)
    W, H = figsize
    sc = None
    if shown:
        ext, sizes = _sizes(shown)
        unit = sizes / np.array([hi - lo for lo, hi in ext])       # enlargement per panel
        scale, where = pack(sizes, box[2], box[3])
        for panel, (x, y), wh, grow in zip(shown, where, sizes, unit[:, 0]):
            ax = fig.add_axes([(box[0] + x) / W, (box[1] + y) / H,
                               wh[0] * scale / W, wh[1] * scale / H])
            made = _draw_panel(ax, panel, rel_all[panel.index], d, spacing,
                               scale * grow * dpi, (figures or {}).get("worst_region"))
            sc = sc or made
    if compact:
        fig.suptitle(figures_line(figures).replace("   ", "  "), fontsize=8)
        return fig
    hx = fig.add_axes([9.45 / W, 3.25 / H, 3.3 / W, 2.55 / H])
    finite = rel_all[np.isfinite(rel_all)]
    if len(finite):
        _histogram(hx, np.clip(finite, 0, 2))
    hx.axvspan(0.95, 1.05, color="#8fd18f", alpha=0.35, label="within ±5 % of d")
    hx.axvline(CROWDED_BELOW, color=COLOURS["crowded"], lw=1, ls="--",
               label="crowded below %g d" % CROWDED_BELOW)
    hx.set_xlabel("nearest-neighbour distance / pitch", fontsize=8)
    hx.set_ylabel("points", fontsize=8)
    hx.tick_params(labelsize=7)
    hx.legend(loc="upper left", fontsize=7)
    if sc is not None:
        cx = fig.add_axes([9.45 / W, 2.45 / H, 3.3 / W, 0.12 / H])
        cb = fig.colorbar(sc, cax=cx, orientation="horizontal")
        cb.set_label("point colour: nearest neighbour / pitch", fontsize=7)
        cb.ax.tick_params(labelsize=6)
    fig.text(9.45 / W, 1.95 / H, _legend_text(figures, panels, shown), va="top",
             fontsize=7.5, family="monospace")
    fig.suptitle("%s%d points at d = %g mm\n%s" % (title + ": " if title else "", n_all, d,
                                                   figures_line(figures)), fontsize=10)
    return fig


def _histogram(ax, rel):
    """The spacing histogram (200 bins over 0..2 d, counts on a log axis) as one filled step
    outline: 200 bars are 200 artists, which with the log axis' mathtext labels cost a
    fifth of a million-point map's drawing (measured once; make bench, section *map*,
    times the whole map)."""
    from matplotlib.ticker import FuncFormatter, NullLocator

    counts, edges = np.histogram(rel, bins=200, range=(0.0, 2.0))
    ax.stairs(counts, edges, fill=True, color="#4a7ab7", baseline=0.5)
    ax.set_yscale("log")
    ax.set_ylim(0.5, max(1.0, counts.max()) * 1.6)
    # labels as plain text (1, 10, 100, 1000, 10⁴…): the default's mathtext is parsed anew
    # for every tick of every map
    ax.yaxis.set_major_formatter(FuncFormatter(_power_of_ten))
    ax.yaxis.set_minor_locator(NullLocator())


def _power_of_ten(value, _pos=None):
    """A log axis' tick label: 1, 10, 100, 1000, then 10⁴, 10⁵…"""
    if not value > 0:
        return ""
    e = int(round(math.log10(value)))
    if e < 0 or e > 3:
        return "10" + str(e).translate(_SUPERSCRIPT)
    return "%d" % 10 ** e


_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def _legend_text(figures, panels, shown):
    """The text under the histogram: what the marks mean and where the worst hole is."""
    f = figures or {}
    lines = ["black: holes (> %g d from every point)" % HOLE_RADIUS,
             "magenta rings: crowded (< %g d)" % CROWDED_BELOW,
             "grey: boundary margin (not counted)"]
    worst = f.get("worst_region")
    if worst:
        where = worst.get("face")
        box = ""
        if worst.get("u_mm"):
            box = "\n  u %.4g..%.4g mm, v %.4g..%.4g mm" % (*worst["u_mm"], *worst["v_mm"])
        lines.append("worst hole region: %.4g mm²%s%s"
                     % (worst["area_mm2"], " on %s" % where if where is not None else "", box))
        lines.append("hole regions: %d, %.4g mm² in all" % (f.get("hole_regions", 0),
                                                           f.get("holes_area_mm2", 0.0)))
    else:
        lines.append("no hole regions")
    hidden = len(panels) - len(shown)
    if hidden:
        rest = sum(len(p.points) for p in panels if p not in shown)
        lines.append("%d smaller faces not drawn (%d points)" % (hidden, rest))
    return "\n".join(lines)


def result_map(result, compact=False, dpi=DPI, title=""):
    """:func:`uniformity_map` of a pattern result (the engine's or the CAD layer's: anything
    with ``map_panels()``, ``quality``, ``quality_detail`` and ``settings``)."""
    detail = result.quality_detail
    if detail is None:
        raise SettingsError("the uniformity map needs the quality report of the run")
    return uniformity_map(result.map_panels(), result.settings.pitch, result.quality, detail.nn,
                          title, detail.spacing, dpi=dpi, compact=compact)


def render(fig, fmt, dpi=None):
    """The bytes of ``fig`` as ``fmt`` (png, svg, pdf)."""
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=dpi)
    return buf.getvalue()


def write_figure(path, fig):
    """Write a Figure at ``path`` (PNG, SVG or PDF by extension), atomically."""
    data = render(fig, plot_format(path))
    atomic_write(path, lambda fh: fh.write(data), mode="wb")
    return path


def write_uniformity_map(path, panels, pitch, figures, nn, title="", spacing=None):
    """Write :func:`uniformity_map` at ``path`` (PNG, SVG or PDF by extension), atomically."""
    plot_format(path)
    return write_figure(path, uniformity_map(panels, pitch, figures, nn, title, spacing))
