"""Analytic test meshes built with numpy (no FreeCAD), in mm.

Each returns a :class:`TriMesh` with shared vertices and consistent winding.
"""

import numpy as np

from freecad_micropattern.engine import TriMesh


def grid_triangles(nu, nv, wrap_u=False):
    """(m, 3) triangles of an nu × nv vertex grid (u fastest), optionally closed in u."""
    cols = nu if wrap_u else nu - 1
    i = np.arange(nv - 1)[:, None]
    j = np.arange(cols)[None, :]
    a = i * nu + j
    b = i * nu + (j + 1) % nu
    c = (i + 1) * nu + (j + 1) % nu
    d = (i + 1) * nu + j
    a, b, c, d = (x.ravel() for x in (a, b, c, d))
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def plane(width=50.0, height=20.0, nu=2, nv=2):
    """Rectangle in the XZ plane at y = 0, x in ±width/2, z in ±height/2, normal +Y."""
    u = np.linspace(-width / 2, width / 2, nu)
    v = np.linspace(-height / 2, height / 2, nv)
    uu, vv = np.meshgrid(u, v)
    verts = np.stack([uu.ravel(), np.zeros(uu.size), vv.ravel()], 1)
    tris = grid_triangles(nu, nv)[:, ::-1]   # winding for +Y
    return TriMesh(verts, tris)


def extruded_arc(radius=55.6, angle=1.0, length=10.0, nu=200, nv=20):
    """Circular arc of ``angle`` rad in the XY plane, extruded ``length`` along +Z."""
    t = np.linspace(-angle / 2, angle / 2, nu)
    z = np.linspace(0, length, nv)
    tt, zz = np.meshgrid(t, z)
    verts = np.stack([radius * np.sin(tt.ravel()), -radius * np.cos(tt.ravel()), zz.ravel()], 1)
    return TriMesh(verts, grid_triangles(nu, nv))


def revolution(profile_r, profile_y, n_around=400, wrap=True):
    """Surface of revolution about Y from a profile (r(s), y(s)) sampled in arrays."""
    th = np.linspace(0, 2 * np.pi, n_around, endpoint=not wrap)
    rr = np.asarray(profile_r)[:, None]
    yy = np.asarray(profile_y)[:, None]
    x = rr * np.cos(th)[None, :]
    z = rr * np.sin(th)[None, :]
    y = np.broadcast_to(yy, x.shape)
    verts = np.stack([x.ravel(), y.ravel(), z.ravel()], 1)
    return TriMesh(verts, grid_triangles(n_around, len(profile_r), wrap_u=wrap))


def glass(n_profile=300, n_around=400):
    """A goblet-like surface of revolution about Y, area ≈ 12 000 mm²."""
    s = np.linspace(0, 1, n_profile)
    y = 90.0 * s
    r = 4.0 + 30.0 * np.sin(np.pi * 0.5 * np.clip((s - 0.25) / 0.75, 0, 1)) ** 1.2 + 2.0 * s
    return revolution(r, y, n_around)


def cylinder(radius=10.0, length=20.0, n_around=200, n_len=40):
    """Full cylinder about Y (closed in the angle, open at both ends)."""
    return revolution(np.full(n_len, radius), np.linspace(0, length, n_len), n_around)


def sphere_cap(radius=20.0, max_polar=1.0, n_polar=80, n_around=240):
    """Sphere cap about +Y from its pole (one vertex, as CAD tessellations have) to ``max_polar``
    rad."""
    p = np.linspace(max_polar / n_polar, max_polar, n_polar)
    ring = revolution(radius * np.sin(p), radius * np.cos(p), n_around)
    pole = len(ring.vertices)
    j = np.arange(n_around)
    # the first ring is row 0 of the grid (u fastest); fan it to the pole with the same winding
    fan = np.stack([np.full(n_around, pole), (j + 1) % n_around, j], 1)
    probe = ring.corners()[0]
    nrm = np.cross(probe[1] - probe[0], probe[2] - probe[0])
    verts = np.vstack([ring.vertices, [[0.0, radius, 0.0]]])
    tris = np.vstack([ring.triangles, fan])
    t = TriMesh(verts, tris)
    fn = t.facet_normals()
    if np.sign(fn[-1] @ verts[pole]) != np.sign(nrm @ ring.vertices[ring.triangles[0, 0]]):
        tris[-n_around:] = tris[-n_around:, ::-1]
    return TriMesh(verts, tris)


def torus(R=20.0, r=6.0, n_major=240, n_minor=80):
    """Closed torus about Y."""
    a = np.linspace(0, 2 * np.pi, n_major, endpoint=False)
    b = np.linspace(0, 2 * np.pi, n_minor, endpoint=False)
    aa, bb = np.meshgrid(a, b)
    rr = R + r * np.cos(bb)
    verts = np.stack([rr.ravel() * np.cos(aa.ravel()), r * np.sin(bb.ravel()),
                      rr.ravel() * np.sin(aa.ravel())], 1)
    tris = grid_triangles(n_major, n_minor, wrap_u=True)
    # close the minor circle too
    nv = n_minor
    last = (nv - 1) * n_major + np.arange(n_major)
    first = np.arange(n_major)
    nxt = (np.arange(n_major) + 1) % n_major
    extra = np.concatenate([np.stack([last, last[nxt], first[nxt]], 1),
                            np.stack([last, first[nxt], first], 1)])
    return TriMesh(verts, np.concatenate([tris, extra]))


def saddle(size=20.0, k=0.02, n=120):
    """z = k (x² − y²) over a square of side ``size``."""
    u = np.linspace(-size / 2, size / 2, n)
    xx, yy = np.meshgrid(u, u)
    verts = np.stack([xx.ravel(), yy.ravel(), k * (xx.ravel() ** 2 - yy.ravel() ** 2)], 1)
    return TriMesh(verts, grid_triangles(n, n))
