"""The workbench's toolbar and menu: which commands, in which order (a leaf module).

``InitGui.py`` reads these lists; ``commands.register()`` adds the commands
they name.  Command names are stable (macros and customised toolbars use them).
"""

#: Every command of the workbench.
COMMANDS = ("MicroPattern_Create", "MicroPattern_ExportCSV", "MicroPattern_ExportGCode",
            "MicroPattern_CreateDatums", "MicroPattern_Texture")
#: The toolbar (and the 3D view's context menu).
TOOLBAR = list(COMMANDS)
#: The MicroPattern menu.
MENU = ["MicroPattern_Create", "Separator", "MicroPattern_ExportCSV", "MicroPattern_ExportGCode",
        "Separator", "MicroPattern_CreateDatums", "Separator", "MicroPattern_Texture"]
