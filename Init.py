# MicroPattern — App-side start-up file, exec'd by FreeCAD for every session
# (GUI and FreeCADCmd).
#
# FreeCAD 0.20.2 puts this folder on sys.path and then exec()s this file inside
# a function: __file__ is not defined here, and top-level names are not visible
# inside class bodies or functions.  Keep this file thin; real code lives in
# the freecad_micropattern package, which is imported lazily where needed.
#
# `freecadcmd -t TestMicroPattern` runs the App-side tests (TestMicroPattern.py,
# beside this file); the GUI suite is registered in InitGui.py.

import FreeCAD

FreeCAD.__unit_test__ += ["TestMicroPattern"]
