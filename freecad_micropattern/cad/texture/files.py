"""Texturing CAD files: the command line's ``texture`` (load, pattern, texture, write STEP).

``texture_file`` patterns the faces of a CAD file and textures its solid;
``texture_command`` also writes the STEP file atomically, reads it back,
compares the volume and writes the JSON report.  Tool solids come from
files too (:func:`load_tool`).
"""

import os
import re
import shutil
import time

from ...engine.tolerances import STEP_ROUNDTRIP_TOLERANCE
from ..freecad_env import import_freecad
from .errors import TextureCheckError, TextureError
from .solid import face_index, face_list_of, texture_solid
from .spec import TextureSpec

FreeCAD, Part, Mesh, MeshPart = import_freecad()


def load_tool(path):
    """A tool solid from a STEP/IGES/BREP/FCStd file (its own frame: z along the normal)."""
    from ..loading import final_objects, load_cad

    model = load_cad(path)
    shapes = [o.shape for o in final_objects(model)]
    solids = [s for shape in shapes for s in shape.Solids]
    if len(solids) != 1:
        raise TextureError("%s: a tool file must hold exactly one solid, it holds %d"
                           % (path, len(solids)))
    return solids[0]


#: What replaces the time stamp in a STEP file's FILE_NAME, and the running number OCC
#: appends to the product name in each file a session writes: the same shape, the same bytes.
_STAMP = re.compile(rb"(FILE_NAME\s*\(\s*'(?:[^']|'')*'\s*,\s*')[0-9T:-]{19}'")
_PRODUCT = re.compile(rb"PRODUCT\s*\(\s*'MicroPattern texture \d+'\s*,\s*'MicroPattern texture \d+'"
                      rb"\s*,\s*''\s*,\s*\(\s*(#\d+)\s*\)\s*\)\s*;")


def _step_stamp():
    """``SOURCE_DATE_EPOCH`` (the reproducible-builds convention; 0 when unset) in ISO form."""
    seconds = int(os.environ.get("SOURCE_DATE_EPOCH", "0") or 0)
    return time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(seconds)).encode()


def write_step(shape, path):
    """``shape.exportStep(path)`` with p-curves and a fixed header, on any FreeCAD.

    FreeCAD 1.0 sets OCC's ``write.surfacecurve.mode`` to 0 (Part's preference
    General/WriteSurfaceCurveMode, default 0 there): no curves on surfaces, and
    a textured solid reads back 1.5e-5 smaller.  0.20.2 writes them (1).  A
    preference the user set is put back afterwards.  The header's time stamp
    and the product's running number are replaced (the file copied once).
    """
    Part.setStaticValue("write.surfacecurve.mode", 1)
    Part.setStaticValue("write.step.product.name", "MicroPattern texture")
    try:
        shape.exportStep(path)
    finally:
        pref = FreeCAD.ParamGet("User parameter:BaseApp/Preferences/Mod/Part/General")
        if pref.GetInt("WriteSurfaceCurveMode", -1) in (0, 1):
            Part.setStaticValue("write.surfacecurve.mode", pref.GetInt("WriteSurfaceCurveMode"))
        Part.setStaticValue("write.step.product.name", "")
    stamp = _step_stamp()
    with open(path, "rb") as fh:
        head = fh.read(1 << 16)
        fixed = _STAMP.sub(lambda m: m.group(1) + stamp + b"'", head, count=1)
        fixed = _PRODUCT.sub(lambda m: b"PRODUCT('MicroPattern texture','MicroPattern texture',"
                             b"'',(" + m.group(1) + b"));", fixed)
        if fixed == head:
            return
        # The running number has as many digits as files this session wrote: copy the file
        # with the fixed header (the same bytes whichever file of the session it is).
        with open(path + ".header", "wb") as out:
            out.write(fixed)
            shutil.copyfileobj(fh, out, 1 << 20)
    os.replace(path + ".header", path)


def export_step(shape, path):
    """Write ``shape`` to a STEP file atomically (temporary file in the same folder, renamed)."""
    from ...engine import temp_files
    from ...engine.writers import check_writable, remove_stale_temporaries

    name = check_writable(path)
    folder = os.path.dirname(name)
    remove_stale_temporaries(name)
    # the name ends in .step: FreeCAD picks the writer by the extension.  The lock stays with
    # the file while OpenCASCADE writes it by name (the same file, truncated); write_step's
    # fixed-header copy replaces it a moment before the rename (``.header`` meanwhile, a
    # name the cleaner does not take)
    handle, tmp, lock = temp_files.make_temporary(name, folder, suffix=".tmp.step")
    os.close(handle)
    try:
        write_step(shape, tmp)
        if not os.path.exists(tmp) or os.path.getsize(tmp) == 0:
            raise TextureError("%s: FreeCAD wrote no STEP data" % name)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)          # mkstemp makes 0600; a STEP file is shared
        os.replace(tmp, name)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
    finally:
        temp_files.release(lock)
    return name


def step_roundtrip(path, volume):
    """Read a written STEP back: {"solids", "volume_mm3", "relative_difference"}."""
    shape = Part.read(path)
    v = float(sum(s.Volume for s in shape.Solids))
    return {"solids": len(shape.Solids), "volume_mm3": v,
            "relative_difference": (v - volume) / volume if volume else float("nan")}


def find_solid(model, faces):
    """The solid of a loaded CAD model that holds the chosen faces (``(label, face)`` list)."""
    from ..loading import final_objects

    candidates = []
    for obj in final_objects(model):
        for s in obj.shape.Solids:
            candidates.append(s)
    for obj in model.objects:
        for s in obj.shape.Solids:
            if not any(s.isSame(c) for c in candidates):
                candidates.append(s)
    face_list = face_list_of(faces)
    for s in candidates:
        if all(face_index(s, f) is not None for f in face_list):
            return s
    if not candidates:
        raise TextureError("%s holds no solid: texturing needs a closed solid" % model.path)
    raise TextureError("the selected faces do not all belong to one solid of %s; select faces "
                       "of one solid" % model.path)


def parse_feature(text):
    """``sphere``, ``hole``, ``cone`` or ``tool:FILE`` -> (kind, path or None)."""
    raw = str(text).strip()
    if raw.lower().startswith("tool:"):
        path = raw[5:].strip()
        if not path:
            raise TextureError("write the tool as tool:FILE (a STEP/IGES/BREP/FCStd solid)")
        return "tool", path
    if raw.lower() not in ("sphere", "hole", "cone"):
        raise TextureError("feature must be sphere, hole, cone or tool:FILE, got %r" % text,
                           setting="feature")
    return raw.lower(), None


def texture_command(input_path, settings, feature, diameter, depth, out, report_path,
                    faces="all", fuse=False, skip_boundary=False, drill_point=True,
                    point_angle=118.0, strategy="auto", tile_size=64, progress=None,
                    write_to=None):
    """The command line's ``texture``: pattern, texture, write STEP and the JSON report.

    Everything is checked before geometry is made; the STEP file is written
    atomically and read back (volume compared).  Returns the report dict.
    A :class:`TextureCheckError` still writes the report (with
    ``"status": "failed checks"``) but no STEP file.  ``write_to``: the
    ``(step, report)`` paths the two files are written to instead of ``out``
    and ``report_path``, which the report still names (the staging folder of
    :func:`.supervisor.texture_in_child`, the budgeted run).
    """
    from ...engine import writers
    from ...engine.report import report_header

    step_file, report_file = write_to or (out, report_path)
    kind, tool_path = parse_feature(feature)
    tool_shape = load_tool(tool_path) if tool_path else None
    spec = TextureSpec(feature=kind, diameter=diameter, depth=depth, fuse=bool(fuse),
                       drill_point=bool(drill_point), point_angle=float(point_angle),
                       tool_shape=tool_shape, tool_name=os.path.basename(tool_path) if tool_path
                       else None, skip_boundary=bool(skip_boundary), strategy=strategy,
                       tile_size=int(tile_size))
    if spec.diameter > settings.pitch:
        message = ("the feature diameter %g mm is larger than the pitch %g mm: neighbouring "
                   "features overlap" % (spec.diameter, settings.pitch))
    else:
        message = None
    report = report_header("texture", input_path, faces, {"step": out, "report": report_path},
                           settings)
    report["texture"] = spec.as_dict()
    t0 = time.perf_counter()
    try:
        result, pattern, timings = texture_file(input_path, settings, spec, faces=faces,
                                                progress=progress)
    except TextureCheckError as exc:
        report.update({"status": "failed checks", "error": str(exc), "result": exc.report})
        writers.write_json(report_file, report)
        raise
    t = time.perf_counter()
    export_step(result.shape, step_file)
    timings["write_step"] = time.perf_counter() - t
    t = time.perf_counter()
    back = step_roundtrip(step_file, float(result.shape.Volume))
    timings["read_back"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - t0
    rep = result.report
    if message:
        rep["warnings"].insert(0, message)
    report.update({
        "status": "ok",
        "pattern": {"points": int(pattern.count), "pitch_mm": float(settings.pitch),
                    "coverage": pattern.quality.get("coverage"),
                    "timings": pattern.timings},
        "result": rep,
        "step_roundtrip": back,
        "timings": timings,
    })
    if back["solids"] != 1 or abs(back["relative_difference"]) > STEP_ROUNDTRIP_TOLERANCE:
        report["status"] = "failed checks"
        writers.write_json(report_file, report)
        os.remove(step_file)
        raise TextureCheckError("the STEP file read back as %d solids with volume %.9g mm³ "
                                "(written: %.9g mm³)" % (back["solids"], back["volume_mm3"],
                                                          float(result.shape.Volume)), rep)
    writers.write_json(report_file, report)
    return report


def texture_file(path, settings, spec, faces="all", progress=None, cancel=None):
    """Pattern the faces of a CAD file and texture its solid.

    Returns ``(TextureResult, CadPatternResult, timings)``.
    """
    from ..faces import select_faces
    from ..loading import load_cad
    from ..run import pattern_faces

    timings = {}
    t = time.perf_counter()
    model = load_cad(path)
    chosen = select_faces(model, faces)
    solid = find_solid(model, chosen)
    timings["load"] = time.perf_counter() - t
    t = time.perf_counter()
    pattern = pattern_faces(chosen, settings, check=0)
    timings["pattern"] = time.perf_counter() - t
    if pattern.count == 0:
        raise TextureError("the pattern placed no points on %s with pitch %g mm; use a smaller "
                           "pitch" % (faces, settings.pitch))
    t = time.perf_counter()
    result = texture_solid(solid, pattern.points, pattern.normals, spec, faces=chosen,
                           face_ids=pattern.face_ids, progress=progress, cancel=cancel)
    timings["texture"] = time.perf_counter() - t
    return result, pattern, timings
