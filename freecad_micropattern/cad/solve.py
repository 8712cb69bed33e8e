"""Pattern resolved faces and solve their machine: the feature's recompute and the
task panel's preview run exactly this (the command line runs the same engine
step, :func:`engine.machine_export.solve_pattern`, on the file it read)."""

from ..engine.errors import MicroPatternError
from ..engine.machine_export import solve_pattern
from .freecad_env import import_freecad

FreeCAD, Part, Mesh, MeshPart = import_freecad()


def compute(faces, settings):
    """Pattern resolved faces: :func:`run.pattern_faces` (what the CLI runs).

    A face OpenCASCADE cannot mesh makes the CAD layer fail with a bare
    RuntimeError ("Face has no triangulation"); that is turned into a
    :class:`MicroPatternError` naming the face.  Any other failure is a bug
    and propagates unchanged.
    """
    from .mesh_input import split_inputs
    from .run import pattern_faces, pattern_mesh

    mesh, _ = split_inputs(faces)
    if mesh is not None:                      # a Mesh feature: as the CLI patterns a mesh file
        return pattern_mesh(mesh.mesh, settings, source=",".join(mesh.labels))
    try:
        return pattern_faces(faces, settings)
    except MicroPatternError:
        raise
    except Exception as exc:  # noqa: BLE001 - diagnosed below, re-raised if not a face problem
        bad = untessellatable(faces, settings)
        if not bad:
            raise
        raise MicroPatternError(
            "%s cannot be tessellated (%s): the face is degenerate or broken; check it with "
            "Part > Check geometry, or leave it out of the pattern"
            % (", ".join(bad), str(exc).strip() or type(exc).__name__)) from None


def untessellatable(faces, settings):
    """Labels of the faces that OpenCASCADE cannot mesh on their own."""
    from .tessellate import default_deflection

    area = sum(float(f.Area) for _, f in faces)
    pitch = settings.pitch or 1.0
    deflection = settings.deflection or default_deflection(pitch, area)
    bad = []
    for label, face in faces:
        try:
            mesh = MeshPart.meshFromShape(Shape=face.copy(), LinearDeflection=deflection,
                                          AngularDeflection=0.5, Relative=False)
            ok = mesh.CountFacets > 0 and float(face.Area) > 0.0
        except Exception:  # noqa: BLE001 - OCC refuses the face: that is the answer
            ok = False
        if not ok:
            bad.append(label)
    return bad


def no_points_message(settings, area):
    return ("no points were placed on %.4g mm² with pitch %g mm, method %s, direction %s; try "
            "another direction or method, or a smaller pitch"
            % (area, settings.pitch, settings.method, settings.direction))


def pattern_and_solve(faces, settings, machine, result=None):
    """Pattern ``faces``, refuse an empty result, solve the machine.

    Parameters
    ----------
    faces : list of (label, Part.Face)
        Resolved faces (:func:`face_links.resolve_faces`), global placement applied.
    settings : Settings
    machine : dict
        ``{"profile", "signs", "offset"}`` (:func:`feature_properties.machine_values`).
    result : CadPatternResult or None
        A result already computed for these faces and settings (the panel's preview).

    Returns
    -------
    (CadPatternResult, engine.machine_export.MachineOutput)

    Raises
    ------
    MicroPatternError
        Bad faces or settings, a face that will not tessellate, no points placed.
    """
    if result is None:
        result = compute(faces, settings)
    area = result.tessellation.get("area_mm2", 0.0)
    solved = solve_pattern(result.points, result.normals, result.row, settings.max_a, machine,
                           lambda: MicroPatternError(no_points_message(settings, area),
                                                     setting="pitch"))
    return result, solved
