"""The faces a pattern is made on, shown while its task panel is open.

A translucent overlay (the tessellation of each linked face, pulled towards the viewer by a
polygon offset so it lies on top of the part's own shading) in one colour, unpickable, so a
click still reaches the part's faces underneath.  The panel hands it the faces whenever its
list changes and removes it when it closes.
"""

import numpy as np
from pivy import coin

#: Overlay colour (teal: not the selection green, nor the points' blue or the unreachable
#: points' orange) and its transparency.
COLOUR = (0.1, 0.75, 0.7)
TRANSPARENCY = 0.45


class FaceHighlight:
    """The overlay's Coin nodes: ``root`` (add it to the scene), :meth:`set_faces`."""

    def __init__(self):
        self.root = coin.SoSeparator()
        pick = coin.SoPickStyle()
        pick.style = coin.SoPickStyle.UNPICKABLE
        material = coin.SoMaterial()
        material.diffuseColor.setValue(*COLOUR)
        material.emissiveColor.setValue(*[0.5 * c for c in COLOUR])
        material.transparency.setValue(TRANSPARENCY)
        offset = coin.SoPolygonOffset()
        offset.factor = -2.0
        offset.units = -2.0
        self.coords = coin.SoCoordinate3()
        self.faces = coin.SoIndexedFaceSet()
        for node in (pick, material, offset, self.coords, self.faces):
            self.root.addChild(node)
        self.key = None
        self._triangles = 0

    def set_faces(self, faces, key=None):
        """Show ``faces`` (Part.Face list, in the document's coordinates); ``key``: skip the
        work when it equals the last one's (the faces did not change)."""
        if key is not None and key == self.key:
            return
        self.key = key
        points, index, offset = [], [], 0
        for face in faces:
            size = max(face.BoundBox.DiagonalLength, 1e-9)
            try:
                pts, tris = face.tessellate(0.005 * size)
            except Exception:  # noqa: BLE001 - a face OCC cannot mesh: nothing to show
                continue
            if len(tris) == 0:
                continue
            points.append(np.array([tuple(p) for p in pts], dtype=np.float64))
            t = np.asarray(tris, dtype=np.int64).reshape(-1, 3) + offset
            index.append(np.hstack([t, -np.ones((len(t), 1), dtype=np.int64)]).reshape(-1))
            offset += len(pts)
        if points:
            p = np.concatenate(points)
            i = np.concatenate(index)
            self.coords.point.setValues(0, len(p), p)
            self.coords.point.setNum(len(p))
            self.faces.coordIndex.setValues(0, len(i), i.astype(np.int32).tolist())
            self.faces.coordIndex.setNum(len(i))
        else:
            self.coords.point.setNum(0)
            self.faces.coordIndex.setNum(0)
        self._triangles = int(sum(len(ix) // 4 for ix in index))

    def triangle_count(self):
        """Triangles shown (tests)."""
        return self._triangles
