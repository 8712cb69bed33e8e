"""Shared set-up of the CAD-layer tests: FreeCAD itself, the test-data builder, the data fixture."""

import importlib.util
import os

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
if not os.path.isdir("/usr/lib/freecad-python3/lib"):
    pytest.skip("FreeCAD (Debian package freecad) is not installed", allow_module_level=True)

from freecad_micropattern.cad.freecad_env import import_freecad  # noqa: E402

FreeCAD, Part, Mesh, MeshPart = import_freecad()


def _data_module():
    spec = importlib.util.spec_from_file_location(
        "make_cad_data", os.path.join(HERE, "data", "cad", "make_cad_data.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


MAKE = _data_module()


def tessellated(faces, pitch):
    """The TriMesh of ``faces`` (Part.Face list) at the deflection the CLI takes by default
    for pitch ``pitch`` mm on their area."""
    from freecad_micropattern.cad.tessellate import default_deflection, tessellate_faces

    faces = list(faces)
    return tessellate_faces(faces, default_deflection(pitch, sum(f.Area for f in faces))).mesh


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """Folder with the generated CAD test files (tray.step/.iges/.brep, parts.FCStd, ...)."""
    return MAKE.ensure_data(str(tmp_path_factory.mktemp("cad_data")))
