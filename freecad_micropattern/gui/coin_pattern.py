"""Coin nodes that draw a pattern: points, unreachable points, normal glyphs.

Used by the feature's view provider and by the task panel's live preview,
so both look the same.  Every array goes to Coin in one ``setValues`` call
((n, 3) numpy arrays; 200 k points in a few hundredths of a second), and
``setNum`` trims fields that held more values before (a Coin field never
shrinks by itself).

Layout::

    root (SoSeparator)
      switch (SoSwitch: hidden while the feature is edited)
        light model BASE_COLOR (exact colours, no shading)
        points:      SoBaseColor, SoDrawStyle(pointSize), SoCoordinate3, SoPointSet
        unreachable: SoBaseColor, SoDrawStyle(pointSize), SoCoordinate3, SoPointSet
        normals (SoSwitch): SoBaseColor, SoDrawStyle(lineWidth), SoCoordinate3, SoLineSet
"""

import numpy as np
from pivy import coin


def _set_points(coords, array):
    n = len(array)
    if n:
        coords.point.setValues(0, n, np.ascontiguousarray(array, dtype=np.float64))
    coords.point.setNum(n)


class PatternNodes:
    """The scene graph of one pattern."""

    def __init__(self, pickable=True):
        self.root = coin.SoSeparator()
        self.switch = coin.SoSwitch()
        self.switch.whichChild = coin.SO_SWITCH_ALL
        self.root.addChild(self.switch)
        if not pickable:
            pick = coin.SoPickStyle()
            pick.style = coin.SoPickStyle.UNPICKABLE
            self.switch.addChild(pick)
        light = coin.SoLightModel()
        light.model = coin.SoLightModel.BASE_COLOR
        self.switch.addChild(light)

        def group(shape):
            sep = coin.SoSeparator()
            color = coin.SoBaseColor()
            style = coin.SoDrawStyle()
            coords = coin.SoCoordinate3()
            node = shape()
            for child in (color, style, coords, node):
                sep.addChild(child)
            coords.point.setNum(0)
            return sep, color, style, coords, node

        sep, self.point_color, self.point_style, self.point_coords, self.point_set = group(
            coin.SoPointSet)
        self.switch.addChild(sep)
        sep, self.unreachable_color, self.unreachable_style, self.unreachable_coords, \
            self.unreachable_set = group(coin.SoPointSet)
        self.switch.addChild(sep)
        self.normal_switch = coin.SoSwitch()
        self.normal_switch.whichChild = coin.SO_SWITCH_ALL
        sep, self.normal_color, self.normal_style, self.normal_coords, self.normal_lines = group(
            coin.SoLineSet)
        self.normal_lines.numVertices.setNum(0)
        self.normal_switch.addChild(sep)
        self.switch.addChild(self.normal_switch)
        self._data = (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=bool))
        self._length = 1.0
        self.set_style()

    # -- appearance
    def set_style(self, point_color=(0.0, 0.33, 0.86), normal_color=(0.86, 0.16, 0.10),
                  unreachable_color=(1.0, 0.55, 0.0), point_size=4.0, line_width=1.0):
        self.point_color.rgb.setValue(*point_color[:3])
        self.unreachable_color.rgb.setValue(*unreachable_color[:3])
        self.normal_color.rgb.setValue(*normal_color[:3])
        self.point_style.pointSize = float(point_size)
        self.unreachable_style.pointSize = float(point_size)
        self.normal_style.lineWidth = float(line_width)

    def show_normals(self, shown):
        self.normal_switch.whichChild = coin.SO_SWITCH_ALL if shown else coin.SO_SWITCH_NONE

    def set_visible(self, shown):
        self.switch.whichChild = coin.SO_SWITCH_ALL if shown else coin.SO_SWITCH_NONE

    @property
    def visible(self):
        return self.switch.whichChild.getValue() == coin.SO_SWITCH_ALL

    # -- data
    def set_data(self, points, normals, reachable=None, glyph_length=1.0):
        """Draw (N, 3) points with (N, 3) unit normals; ``reachable`` (N,) bool (None: all)."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
        if len(normals) != len(points):
            normals = np.zeros_like(points)
        if reachable is None or len(reachable) != len(points):
            reachable = np.ones(len(points), dtype=bool)
        reachable = np.asarray(reachable, dtype=bool)
        self._data = (points, normals, reachable)
        _set_points(self.point_coords, points[reachable])
        _set_points(self.unreachable_coords, points[~reachable])
        self.set_glyph_length(glyph_length)

    def set_glyph_length(self, length):
        points, normals, _ = self._data
        self._length = float(length)
        n = len(points)
        glyphs = np.empty((2 * n, 3))
        glyphs[0::2] = points
        glyphs[1::2] = points + self._length * normals
        _set_points(self.normal_coords, glyphs)
        if n:
            self.normal_lines.numVertices.setValues(0, n, [2] * n)
        self.normal_lines.numVertices.setNum(n)

    def clear(self):
        self.set_data(np.zeros((0, 3)), np.zeros((0, 3)))

    # -- what is drawn (tests, benchmarks)
    def point_count(self):
        """Points drawn (reachable + unreachable)."""
        return self.point_coords.point.getNum() + self.unreachable_coords.point.getNum()

    def unreachable_count(self):
        return self.unreachable_coords.point.getNum()

    def glyph_count(self):
        return self.normal_lines.numVertices.getNum()
