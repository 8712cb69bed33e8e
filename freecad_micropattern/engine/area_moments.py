"""The second moment of a surface's area: the covariance whose principal axes are the
default method's candidate directions (:func:`.patterning.candidate_directions`)."""

import numpy as np

from .compiled import nb as _nb

#: Triangles summed together before their sum joins the total (blocked summation: the
#: rounding of a total over m triangles grows with m / BLOCK + BLOCK, not with m).
BLOCK = 1024


def area_covariance(mesh):
    """(3, 3) float64 covariance of the surface's area (mm²), exact over each triangle:
    ∫ x xᵀ dA over a triangle is A/12 · (Σ vᵢ vᵢᵀ + s sᵀ), vᵢ its corners about the area's
    centroid and s their sum.  (The triangles' centroids weighted by area gave a 50 × 20
    plane meshed as eight triangles principal axes 22° off its edges.)  NaN when the area is
    zero.  mesh: :class:`~.mesh.TriMesh`."""
    w = mesh.triangle_areas()
    total = float(w.sum())
    if not total > 0:
        return np.full((3, 3), np.nan)
    if mesh.compiled_reads():
        # one compiled pass for the centroid, one for the moments (467 k triangles:
        # 0.37-0.42 s by numpy's einsum, measured once, not in make bench)
        mu = _centroid(mesh.vertices, mesh.triangles, w) / (3.0 * total)
        return _second(mesh.vertices, mesh.triangles, w, mu) / (12.0 * total)
    return _area_covariance_numpy(mesh, w, total)


def _area_covariance_numpy(mesh, w, total):
    """:func:`area_covariance` by numpy alone (the same figures to rounding)."""
    c = mesh.corners()
    mu = (c.sum(axis=1) * w[:, None]).sum(axis=0) / (3.0 * total)
    x = c - mu                                            # (m, 3 corners, 3)
    s = x.sum(axis=1)
    second = np.einsum("m,mki,mkj->ij", w, x, x) + np.einsum("m,mi,mj->ij", w, s, s)
    return second / (12.0 * total)


if _nb is not None:
    @_nb.njit(cache=True, nogil=True)
    def _centroid(vertices, triangles, w):
        """(3,) Σ over the triangles of area × (sum of the corners), mm³, blocked."""
        out = np.zeros(3)
        part = np.zeros(3)
        for t in range(triangles.shape[0]):
            for a in range(3):
                part[a] += w[t] * (vertices[triangles[t, 0], a] + vertices[triangles[t, 1], a]
                                   + vertices[triangles[t, 2], a])
            if (t + 1) % BLOCK == 0:
                out += part
                part[:] = 0.0
        return out + part

    @_nb.njit(cache=True, nogil=True)
    def _second(vertices, triangles, w, mu):
        """(3, 3) Σ over the triangles of area × (Σ xᵢ xᵢᵀ + s sᵀ), corners x about mu, mm⁴,
        blocked."""
        out = np.zeros((3, 3))
        part = np.zeros((3, 3))
        x = np.empty((3, 3))
        s = np.empty(3)
        for t in range(triangles.shape[0]):
            for k in range(3):
                for a in range(3):
                    x[k, a] = vertices[triangles[t, k], a] - mu[a]
            for a in range(3):
                s[a] = x[0, a] + x[1, a] + x[2, a]
            for a in range(3):
                for b in range(a, 3):
                    part[a, b] += w[t] * (x[0, a] * x[0, b] + x[1, a] * x[1, b]
                                          + x[2, a] * x[2, b] + s[a] * s[b])
            if (t + 1) % BLOCK == 0:
                out += part
                part[:, :] = 0.0
        out += part
        for a in range(3):
            for b in range(a):
                out[a, b] = out[b, a]
        return out
