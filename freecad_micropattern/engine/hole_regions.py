"""Where the holes are: the hole samples of the quality report grouped into regions.

The holes figure (:mod:`.quality`) counts area-uniform surface samples farther than
``HOLE_RADIUS · d`` from every point.  Two hole samples belong to one region when they are
closer than :data:`LINK_SPACINGS` sample spacings (the samples are stratified, about one per
spacing², so neighbours inside a hole are closer than that, while two holes with a point
between them are at least 1.6 d > 0.55 d apart at the usual 30 samples per point).  A region's
area is its share of the samples times the surface area, as for the figure itself.
"""

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

#: Hole samples closer than this many sample spacings are in one region.
LINK_SPACINGS = 3.0
#: Neighbours looked at per sample to link it (a k-nearest graph: memory stays linear).
LINK_NEIGHBOURS = 10
#: Hole samples from which the link query runs in threads.
THREADS_FROM = 50_000
#: Regions listed in the report (largest first).
LISTED = 5


@dataclass
class HoleRegions:
    """label: (h,) int64 region of each hole sample, regions numbered by decreasing area;
    area: (r,) float64 mm²; centre: (r, 3) mm, the region's sample nearest its mean;
    lo, hi: (r, 3) mm, its bounding box; face: (r,) int64, the face holding most of its
    samples (-1 when the mesh names no faces)."""

    label: np.ndarray
    area: np.ndarray
    centre: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    face: np.ndarray

    def __len__(self):
        return len(self.area)


def group(samples, sample_tri, face_ids, spacing, sample_area):
    """The :class:`HoleRegions` of hole samples (h, 3) mm on triangles ``sample_tri`` (h,);
    face_ids: (m,) int64 face of each triangle or None; spacing: the samples' spacing, mm;
    sample_area: mm² each sample stands for."""
    samples = np.asarray(samples, dtype=np.float64).reshape(-1, 3)
    h = len(samples)
    if h == 0:
        z = np.zeros((0, 3))
        return HoleRegions(np.zeros(0, dtype=np.int64), np.zeros(0), z, z, z,
                           np.zeros(0, dtype=np.int64))
    k = min(LINK_NEIGHBOURS + 1, h)
    if k > 1:
        # in threads only for many samples (starting them cost a third of the query
        # for 5 k, measured once)
        dist, nb = cKDTree(samples).query(samples, k=k, distance_upper_bound=LINK_SPACINGS
                                          * spacing, workers=-1 if h > THREADS_FROM else 1)
        near = np.isfinite(dist[:, 1:])
        rows = np.repeat(np.arange(h), k - 1)[near.ravel()]
        cols = nb[:, 1:][near]
        graph = coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(h, h))
        _, raw = connected_components(graph, directed=False)
    else:
        raw = np.zeros(h, dtype=np.int64)
    counts = np.bincount(raw)
    order = np.argsort(-counts, kind="stable")            # largest first
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    label = rank[raw].astype(np.int64)
    r = len(counts)
    n = np.bincount(label, minlength=r).astype(np.float64)
    mean = np.stack([np.bincount(label, samples[:, c], minlength=r) for c in range(3)], 1)
    mean /= n[:, None]
    off = np.einsum("ij,ij->i", samples - mean[label], samples - mean[label])
    by = np.lexsort((off, label))                         # per region, nearest the mean first
    starts = np.searchsorted(label[by], np.arange(r))
    first = by[starts]
    # the boxes by runs of the regions in that order (ufunc.at took a quarter of the
    # grouping: 2 of 8 ms for the 47 k glass' 5 k hole samples, numpy 1.24, measured once)
    lo = np.minimum.reduceat(samples[by], starts, axis=0)
    hi = np.maximum.reduceat(samples[by], starts, axis=0)
    if face_ids is not None:
        f = np.asarray(face_ids, dtype=np.int64)[np.asarray(sample_tri, dtype=np.int64)]
        nf = int(f.max()) + 1
        votes = np.bincount(label * nf + f, minlength=r * nf).reshape(r, nf)
        face = np.argmax(votes, axis=1).astype(np.int64)
    else:
        face = np.full(r, -1, dtype=np.int64)
    return HoleRegions(label, n * sample_area, samples[first], lo, hi, face)


def summary(regions, holes_area):
    """The report's entries: ``hole_regions`` (count) and ``worst_region`` (the largest:
    area_mm2, share of the hole area, centre_mm, box_mm [lo, hi], face index or None; None
    without holes) and ``hole_regions_largest`` (up to :data:`LISTED` of them, the same keys)."""
    listed = [region_entry(regions, i, holes_area) for i in range(min(LISTED, len(regions)))]
    return {"hole_regions": len(regions),
            "worst_region": listed[0] if listed else None,
            "hole_regions_largest": listed}


def region_entry(regions, i, holes_area):
    """The report entry of region ``i`` (see :func:`summary`)."""
    face = int(regions.face[i])
    return {"area_mm2": float(regions.area[i]),
            "share_of_holes": float(regions.area[i] / holes_area) if holes_area > 0 else None,
            "centre_mm": [float(c) for c in regions.centre[i]],
            "box_mm": [[float(c) for c in regions.lo[i]], [float(c) for c in regions.hi[i]]],
            "face": face if face >= 0 else None}


def describe(entry):
    """One line for a report entry of :func:`summary` (the workbench's WorstRegion), or
    ``"none"``."""
    if not entry:
        return "none"
    text = "%.4g mm²" % entry["area_mm2"]
    if entry.get("face") is not None:
        text += " on %s" % entry["face"]
    if entry.get("u_mm"):
        text += ", u %.4g..%.4g mm, v %.4g..%.4g mm" % (*entry["u_mm"], *entry["v_mm"])
    else:
        lo, hi = entry["box_mm"]
        text += ", x %.4g..%.4g, y %.4g..%.4g, z %.4g..%.4g mm" % (lo[0], hi[0], lo[1], hi[1],
                                                                 lo[2], hi[2])
    return text


def thinned(samples, label, limit):
    """Indices of at most about ``limit`` of the hole samples (h, 3), evenly thinned, with at
    least one of every region (``label`` (h,)) kept."""
    h = len(samples)
    keep = np.zeros(h, dtype=bool)
    keep[::max(1, -(-h // max(1, limit)))] = True
    if h:
        keep[np.unique(label, return_index=True)[1]] = True
    return np.flatnonzero(keep)
