"""The MicroPattern workbench: commands, task panel, view provider, preferences.

This package is the only place that imports FreeCADGui, PySide and pivy;
the App side (``cad.feature``) works without it.  Module and class names
stored in documents: ``freecad_micropattern.gui.view_provider.ViewProviderMicroPattern``
and ``freecad_micropattern.gui.texture_viewprovider.ViewProviderTexture``
(never rename them).

This ``__init__`` imports nothing: every module imports the leaf modules it
needs (``icons``, ``toolbar``), so no import comes back to the package.

Modules::

    icons                 where the icons are (icon_path, ICON_DIR)
    toolbar               the toolbar's and the menu's command lists (read by InitGui.py)
    commands              MicroPattern_Create, _ExportCSV, _ExportGCode, _CreateDatums
    texture_command       MicroPattern_Texture
    panel_base            what both task panels share: the undo transaction, closing
    task_panel            the Create / Edit pattern task panel
    fields                the panel's settings fields (made from the Settings schema)
    preview_job           the panel's live preview: one pattern computed in a worker thread
    face_selection        the panel's faces: picked in the 3D view, Remove, the selection gate
    texture_panel         the Texture task panel
    view_provider         Coin drawing of a MicroPattern feature
    texture_viewprovider  a texture feature's view provider and its instanced preview
    edit_view             what both view providers share: double-click edits in the panel
    coin_pattern          the Coin nodes of points and normal glyphs (feature and preview)
    preferences           Edit > Preferences > MicroPattern and the defaults it stores
    restore               our view providers for documents made without the GUI (FreeCADCmd)
    datums                points as datum points and lines
    exporting             file dialogs and messages of the export commands
    testing               helpers of the GUI test suite (TestMicroPatternGui)
"""
