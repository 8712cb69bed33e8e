"""The child's side of a solid job of :mod:`.isolated`: texture a solid read from BREP.

:func:`run_solid_job` reads the job's files (the solid, the pattern's faces
and the tool as BREP; points, normals and face ids as ``.npy``), runs
:func:`.solid.texture_solid` and writes the textured solid (BREP), its
report (JSON by ``engine.writers.write_json``: NaN as null) and the per-point
status (``.npy``).  Started by :mod:`.worker` in the child; the parent reads the result with
:func:`read_brep`.
"""

import numpy as np

from ...engine.writers import write_json
from .spec import TextureSpec


def read_brep(path):
    """The shape in the BREP file ``path`` (OpenCASCADE's own format: exact)."""
    from ..freecad_env import import_freecad

    _, Part, _, _ = import_freecad()
    shape = Part.Shape()
    shape.read(path)
    return shape


def run_solid_job(job, progress):
    """The child's side: texture the job's solid and write result, report and status.

    ``job`` as :func:`.isolated._write_job` makes it; the memory limit is already set.
    A failed check writes its report (``job["report"]``) before raising.
    """
    from .errors import TextureCheckError
    from .solid import texture_solid

    solid = read_brep(job["solid"])
    tool = read_brep(job["tool"]) if job["tool"] else None
    spec = TextureSpec(tool_shape=tool, **job["spec"])
    faces = read_brep(job["faces"]).Faces if job["faces"] else None
    face_ids = np.load(job["face_ids"]) if job["face_ids"] else None
    try:
        result = texture_solid(solid, np.load(job["points"]), np.load(job["normals"]), spec,
                               faces=faces, face_ids=face_ids, progress=progress)
    except TextureCheckError as exc:
        write_json(job["report"], exc.report)
        raise
    result.shape.exportBrep(job["result"])
    np.save(job["status"], np.asarray(result.status))
    write_json(job["report"], result.report)
