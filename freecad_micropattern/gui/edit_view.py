"""What both view providers share: double-click (or Edit) opens the feature's task panel.

The view providers open their panels; the panels never import the view
providers back (they find the class to attach through ``restore``).
"""

import FreeCAD
import FreeCADGui as Gui

from ..cad.proxy_state import StatelessViewProxy


class EditableViewProxy(StatelessViewProxy):
    """A view provider whose edit mode 0 is the task panel made by :meth:`edit_panel`."""

    def edit_panel(self, vobj):
        """The task panel that edits ``vobj.Object`` (a subclass makes it)."""
        raise NotImplementedError

    def doubleClicked(self, vobj):
        doc = Gui.getDocument(vobj.Object.Document.Name)
        if not doc.getInEdit():
            doc.setEdit(vobj.Object.Name, 0)
        return True

    def setEdit(self, vobj, mode=0):
        if mode != 0:
            return None
        if Gui.Control.activeDialog():
            FreeCAD.Console.PrintWarning("MicroPattern: close the open task panel first\n")
            return False
        Gui.Control.showDialog(self.edit_panel(vobj))
        return True
