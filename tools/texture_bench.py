"""One texture benchmark case, run in its own process by ``tools/bench.py`` (``make bench``).

    /usr/bin/python3 tools/texture_bench.py '{"surface": "cylinder", ...}'

prints one JSON line: counts, timings, validity, volume error, peak memory.
A case is run in a child process so a slow strategy can be stopped by a
time limit and its memory does not add to the next case.

Case keys: ``surface`` (``plane`` 100 × 100 × 10 box top, ``cylinder``
r 10 × 20 lateral face, ``bspline`` the 55 × 55 mm wavy B-spline top of a
10 mm slab), ``features`` (about how many), ``strategy`` (``auto``,
``boolean``, ``single``, ``onebyone``), ``first`` (texture only the first
n points, for the one-by-one baseline), ``feature`` (default sphere),
``tile_size``, ``step`` (write the result as STEP and read it back), ``time_cap``
(seconds: stop between Booleans and report how many were done; each Boolean also
prints ``booleans DONE SECONDS`` on stderr, for when one never returns).  The pattern
pitch follows from the face area and the count; D = pitch / 2, depth = D / 10.
"""

import json
import math
import os
import resource
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)          # run as a script from any folder


def _wavy_face():
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "make_cad_data", os.path.join(ROOT, "tests", "data", "cad", "make_cad_data.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.wavy_face()


def case_solid(surface):
    """(solid, textured face) of a benchmark surface."""
    from freecad_micropattern.cad.freecad_env import import_freecad

    FreeCAD, Part, _, _ = import_freecad()
    if surface == "plane":
        solid = Part.makeBox(100, 100, 10)
        face = [f for f in solid.Faces if abs(f.CenterOfMass.z - 10) < 1e-9][0]
    elif surface == "cylinder":
        solid = Part.makeCylinder(10, 20)
        face = solid.Faces[0]
    elif surface == "bspline":
        top = _wavy_face()
        solid = top.extrude(FreeCAD.Vector(0, 0, -10)).Solids[0]
        face = [f for f in solid.Faces if type(f.Surface).__name__ == "BSplineSurface"
                and f.Orientation == "Forward"][0]
    else:
        raise ValueError("unknown surface %r" % surface)
    return solid, face


def run_case(case):
    """Run one case (see the module docstring); returns a JSON-serialisable dict."""
    import numpy as np

    from freecad_micropattern.cad.run import pattern_faces
    from freecad_micropattern.cad.texture import (TextureCancelled, TextureCheckError,
                                                  TextureSpec, texture_solid)
    from freecad_micropattern.engine import Settings

    solid, face = case_solid(case["surface"])
    count = int(case["features"])
    pitch = math.sqrt(face.Area / count)
    t = time.perf_counter()
    pattern = pattern_faces([face], Settings(pitch=pitch), check=0)
    t_pattern = time.perf_counter() - t
    points, normals = pattern.points, pattern.normals
    first = case.get("first")
    if first:
        points, normals = points[:first], normals[:first]
    diameter = pitch / 2.0
    spec = TextureSpec(feature=case.get("feature", "sphere"), diameter=diameter,
                       depth=diameter / 10.0, strategy=case.get("strategy", "auto"),
                       tile_size=int(case.get("tile_size", 64)))
    t = time.perf_counter()
    out = {"case": case, "points": int(len(points)), "pattern_s": t_pattern,
           "pitch_mm": pitch, "diameter_mm": diameter}
    cap = case.get("time_cap")
    booleans_done = [0]

    def progress(fraction, text):
        if text.startswith("Boolean: "):
            booleans_done[0] = int(text.split()[1])
            # For the parent: if one Boolean never returns, the last line still tells how far
            # the run got (``tools/bench.py`` reads it after its time limit).
            print("booleans %d %.3f" % (booleans_done[0], time.perf_counter() - t),
                  file=sys.stderr, flush=True)

    def cancel():
        return cap is not None and time.perf_counter() - t > cap

    try:
        res = texture_solid(solid, points, normals, spec, faces=[face],
                            face_ids=np.zeros(len(points), dtype=np.int64), progress=progress,
                            cancel=cancel)
        rep = res.report
        out["status"] = "ok"
    except TextureCheckError as exc:
        rep = exc.report
        out["status"] = "failed checks: %s" % exc
    except TextureCancelled:
        elapsed = time.perf_counter() - t
        out.update({"status": "stopped at the %d s cap after %d of %d Booleans"
                    % (cap, booleans_done[0], len(points)), "texture_s": elapsed,
                    "booleans_done": booleans_done[0],
                    "ms_per_boolean": 1e3 * elapsed / max(1, booleans_done[0]),
                    "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0})
        return out
    out["texture_s"] = time.perf_counter() - t
    if case.get("step") and out["status"] == "ok":
        out["step_roundtrip"] = _step_roundtrip(res.shape)
    vol = rep["volume"]
    out.update({"valid": rep.get("valid"), "solids": rep.get("solids"),
                "features": rep["features"], "timings": rep["timings"],
                "volume_error": vol.get("relative_error"),
                "measured_error": vol.get("measured_relative_error"),
                "checked_by": vol.get("checked_by"), "volume_ok": vol.get("ok"),
                "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0})
    return out


def _step_roundtrip(shape):
    """Write ``shape`` as STEP the way the CLI does, read it back: solids and volume difference."""
    import tempfile

    from freecad_micropattern.cad.texture.files import export_step, step_roundtrip

    folder = tempfile.mkdtemp(prefix="texture-bench-")
    path = os.path.join(folder, "textured.step")
    try:
        t = time.perf_counter()
        export_step(shape, path)
        back = step_roundtrip(path, float(shape.Volume))
        back["seconds"] = time.perf_counter() - t
        return back
    finally:
        if os.path.exists(path):
            os.remove(path)
        os.rmdir(folder)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    case = json.loads(argv[0])
    print(json.dumps(run_case(case), default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
