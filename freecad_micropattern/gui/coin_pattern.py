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
        points:      SoBaseColor, SoMaterialBinding, SoDrawStyle(pointSize), SoCoordinate3,
                     SoPointSet (one colour, or one per point: coloured by spacing)
        unreachable: SoBaseColor, SoDrawStyle(pointSize), SoCoordinate3, SoPointSet
        holes (SoSwitch): SoBaseColor, SoDrawStyle(pointSize), SoCoordinate3, SoPointSet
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
        self.point_binding = coin.SoMaterialBinding()
        self.point_binding.value = coin.SoMaterialBinding.OVERALL
        sep.insertChild(self.point_binding, 1)
        self.switch.addChild(sep)
        sep, self.unreachable_color, self.unreachable_style, self.unreachable_coords, \
            self.unreachable_set = group(coin.SoPointSet)
        self.switch.addChild(sep)
        self.hole_switch = coin.SoSwitch()
        self.hole_switch.whichChild = coin.SO_SWITCH_NONE
        sep, self.hole_color, self.hole_style, self.hole_coords, self.hole_set = group(
            coin.SoPointSet)
        self.hole_color.rgb.setValue(0.07, 0.07, 0.07)
        self.hole_switch.addChild(sep)
        self.switch.addChild(self.hole_switch)
        self.normal_switch = coin.SoSwitch()
        self.normal_switch.whichChild = coin.SO_SWITCH_ALL
        sep, self.normal_color, self.normal_style, self.normal_coords, self.normal_lines = group(
            coin.SoLineSet)
        self.normal_lines.numVertices.setNum(0)
        self.normal_switch.addChild(sep)
        self.switch.addChild(self.normal_switch)
        self._data = (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=bool))
        self._length = 1.0
        self._point_rgb = (0.0, 0.33, 0.86)
        self._colours = None
        self._highlight = None          # the selection colour while the object is selected
        self.set_style()

    # -- appearance
    def set_style(self, point_color=(0.0, 0.33, 0.86), normal_color=(0.86, 0.16, 0.10),
                  unreachable_color=(1.0, 0.55, 0.0), point_size=4.0, line_width=1.0):
        self._point_rgb = tuple(point_color[:3])
        self._apply_point_colours()
        self.unreachable_color.rgb.setValue(*unreachable_color[:3])
        self.normal_color.rgb.setValue(*normal_color[:3])
        self.point_style.pointSize = float(point_size)
        self.unreachable_style.pointSize = float(point_size)
        self.hole_style.pointSize = max(1.0, 0.5 * float(point_size))
        self.normal_style.lineWidth = float(line_width)

    def _apply_point_colours(self):
        """One colour for all points, or the per-point colours of :meth:`set_colours`."""
        points, _, reachable = self._data
        colours = self._colours
        if self._highlight is not None:
            self.point_color.rgb.setNum(1)
            self.point_color.rgb.setValue(*self._highlight)
            self.point_binding.value = coin.SoMaterialBinding.OVERALL
        elif colours is not None and len(colours) == len(points) and np.any(reachable):
            rgb = np.ascontiguousarray(colours[reachable], dtype=np.float32)
            self.point_color.rgb.setValues(0, len(rgb), rgb)
            self.point_color.rgb.setNum(len(rgb))
            self.point_binding.value = coin.SoMaterialBinding.PER_VERTEX
        else:
            self.point_color.rgb.setNum(1)
            self.point_color.rgb.setValue(*self._point_rgb)
            self.point_binding.value = coin.SoMaterialBinding.OVERALL

    def set_colours(self, colours):
        """(N, 3) RGB 0-1 per point (the spacing colours), or None for the one point colour."""
        self._colours = None if colours is None else np.asarray(colours, dtype=np.float32)
        self._apply_point_colours()

    def set_highlight(self, rgb):
        """Draw the points in ``rgb`` (the selection colour) while selected; None: as before."""
        self._highlight = None if rgb is None else tuple(float(c) for c in rgb[:3])
        self._apply_point_colours()

    def highlighted(self):
        return self._highlight is not None

    def coloured(self):
        """True when the points are drawn in colours of their own."""
        return self.point_binding.value.getValue() == coin.SoMaterialBinding.PER_VERTEX

    def set_holes(self, samples):
        """Draw (h, 3) hole samples (mm), shown by :meth:`show_holes`."""
        _set_points(self.hole_coords, np.asarray(samples, dtype=np.float64).reshape(-1, 3))

    def show_holes(self, shown):
        self.hole_switch.whichChild = coin.SO_SWITCH_ALL if shown else coin.SO_SWITCH_NONE

    def hole_count(self):
        """Hole samples drawn (0 when hidden)."""
        shown = self.hole_switch.whichChild.getValue() == coin.SO_SWITCH_ALL
        return self.hole_coords.point.getNum() if shown else 0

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
        self._apply_point_colours()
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
        self._colours = None
        self.set_data(np.zeros((0, 3)), np.zeros((0, 3)))
        self.set_holes(np.zeros((0, 3)))

    # -- what is drawn (tests, benchmarks)
    def point_count(self):
        """Points drawn (reachable + unreachable)."""
        return self.point_coords.point.getNum() + self.unreachable_coords.point.getNum()

    def unreachable_count(self):
        return self.unreachable_coords.point.getNum()

    def glyph_count(self):
        return self.normal_lines.numVertices.getNum()
