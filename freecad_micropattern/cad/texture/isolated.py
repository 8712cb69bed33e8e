"""A texture build in a child process within a time and memory budget (the workbench's).

The workbench's Texture feature builds its solid here, so a run that would
take too long or need too much memory (an OpenCASCADE Boolean that never
ends, as on 7.8 for some tools) stops with a clear message and leaves
FreeCAD and the document as they were; a crash in OpenCASCADE ends the
child, not FreeCAD; and Cancel stops the run at once, not between tiles.

The parent writes the inputs to a private folder (the solid, the pattern's
faces and the tool as BREP, exact; points, normals and face ids as ``.npy``)
and starts :mod:`.worker` on a *solid job* (:func:`.solid_job.run_solid_job`), which
runs :func:`.solid.texture_solid` and writes the textured solid (BREP), its
report (JSON) and the per-point status (``.npy``) back.  The folder is
removed after the run, whatever its end.
"""

import dataclasses
import json
import os
import shutil
import tempfile

import numpy as np

from ...engine.budget import DEFAULT_TIME_LIMIT, check_memory_limit, check_time_limit
from .errors import TextureError
from .solid_job import read_brep
from .spec import TextureSpec

#: How the private folders' names start (in the system's temporary folder).
SCRATCH_PREFIX = "micropattern-texture-"


class _Scratch:
    """The private folder of one solid job (the supervisor's staging for it)."""

    def __init__(self):
        try:
            self.folder = tempfile.mkdtemp(prefix=SCRATCH_PREFIX)
        except OSError as exc:
            raise TextureError("cannot make a temporary folder for the texture run: %s"
                               % (exc.strerror or exc)) from None
        self.report = self.path("report.json")

    def path(self, name):
        return os.path.join(self.folder, name)

    @staticmethod
    def public(text):
        return text

    def remove(self):
        shutil.rmtree(self.folder, ignore_errors=True)


def _spec_fields(spec):
    """The spec's fields as JSON values (the tool solid goes as a file)."""
    return {f.name: getattr(spec, f.name) for f in dataclasses.fields(spec)
            if f.name != "tool_shape"}


def _write_job(scratch, solid, points, normals, spec, faces, face_ids, memory_limit):
    """The job dict for the worker, its input files written into ``scratch``."""
    from ..freecad_env import import_freecad
    from .solid import face_list_of

    _, Part, _, _ = import_freecad()
    job = {"kind": "solid", "solid": scratch.path("solid.brep"),
           "points": scratch.path("points.npy"), "normals": scratch.path("normals.npy"),
           "spec": _spec_fields(spec), "tool": None, "faces": None, "face_ids": None,
           "result": scratch.path("result.brep"), "status": scratch.path("status.npy"),
           "report": scratch.report, "memory_limit": memory_limit,
           "folders": [scratch.folder]}
    solid.exportBrep(job["solid"])
    np.save(job["points"], np.asarray(points, dtype=np.float64).reshape(-1, 3))
    np.save(job["normals"], np.asarray(normals, dtype=np.float64).reshape(-1, 3))
    if spec.tool_shape is not None:
        job["tool"] = scratch.path("tool.brep")
        spec.tool_shape.exportBrep(job["tool"])
    if faces is not None:
        job["faces"] = scratch.path("faces.brep")
        Part.makeCompound(face_list_of(faces)).exportBrep(job["faces"])
    if face_ids is not None:
        job["face_ids"] = scratch.path("face_ids.npy")
        np.save(job["face_ids"], np.asarray(face_ids, dtype=np.int64).reshape(-1))
    return job


def texture_solid_in_child(solid, points, normals, spec, faces=None, face_ids=None,
                           progress=None, cancel=None, time_limit=DEFAULT_TIME_LIMIT,
                           memory_limit=None, consequence="the solid was not changed"):
    """:func:`.solid.texture_solid` in a child process, within a time and memory budget.

    Parameters
    ----------
    solid, points, normals, spec, faces, face_ids, progress
        As for ``texture_solid`` (points and normals (N, 3), mm).
    cancel : callable or None
        Asked about five times a second while the child runs (a GUI processes
        its events there); True kills the child.
    time_limit : float or str
        Seconds the build may take (default 1800).
    memory_limit : int, str or None
        Bytes of address space the child may use (``"8G"`` as text), None:
        75 % of the physical memory.
    consequence : str
        What the message of a stopped run says is left.

    Returns
    -------
    TextureResult
        As ``texture_solid`` returns it (the shape read back from exact BREP).

    Raises
    ------
    BudgetExceeded, TextureCancelled
        The run was stopped; nothing of it is kept.
    TextureError, TextureCheckError
        As from ``texture_solid``.
    """
    from .solid import TextureResult
    from .supervisor import run_child

    if not isinstance(spec, TextureSpec):
        raise TextureError("spec must be a TextureSpec, got %r" % type(spec).__name__)
    time_limit = check_time_limit(time_limit)
    memory_limit = check_memory_limit(memory_limit)
    scratch = _Scratch()
    try:
        job = _write_job(scratch, solid, points, normals, spec, faces, face_ids, memory_limit)
        run_child(job, scratch, time_limit, memory_limit, progress, cancel,
                  consequence=consequence)
        with open(job["report"], encoding="utf-8") as fh:
            report = json.load(fh)
        return TextureResult(read_brep(job["result"]), report, np.load(job["status"]))
    finally:
        scratch.remove()
