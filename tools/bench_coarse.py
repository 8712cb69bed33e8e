"""`make bench` section *coarse pitch*: exploring with a coarse pitch must not be slower than
a fine one (issue 15: a seal face took 7.3 s at 5 mm against 1.4 s at 0.35 mm; a capacitor
face 15.6 s at 2 mm for 6 points).

Each case is the call the task panel's preview makes (`cad.pattern_faces` with the default
settings and the independent OpenCASCADE check), timed as the best of three after one warm-up
run, on the bundled seal ring's three largest faces and on a capacitor-like can made here
(D 6.3 x 7.7 mm with a 0.5 mm rounded top; the IDF library of the issue is not on this
machine): its top with the fillet.
"""

import os
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _cases():
    from freecad_micropattern.cad.freecad_env import import_freecad

    FreeCAD, Part, Mesh, MeshPart = import_freecad()
    seal = Part.read(os.path.join(ROOT, "resources", "samples", "seal.step"))
    largest = sorted(range(len(seal.Faces)), key=lambda i: -seal.Faces[i].Area)[:3]
    cases = [("seal ring Face%d (%s, %.0f mm²)" % (i + 1, type(seal.Faces[i].Surface).__name__,
                                                   seal.Faces[i].Area),
              [("Face%d" % (i + 1), seal.Faces[i])], (0.35, 2.0, 5.0)) for i in largest]
    can = Part.makeCylinder(3.15, 7.7)
    can = can.makeFillet(0.5, [e for e in can.Edges if abs(e.BoundBox.ZMin - 7.7) < 1e-6])
    top = [("Face%d" % (i + 1), f) for i, f in enumerate(can.Faces) if f.BoundBox.ZMin > 7.0]
    cases.append(("capacitor can top + fillet (%.0f mm²)" % sum(f.Area for _, f in top), top,
                  (0.2, 1.0, 2.0)))
    return cases


def _best(fn, repeat=3):
    fn()
    best, out = None, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        dt = time.perf_counter() - t0
        best = dt if best is None else min(best, dt)
    return best, out


def bench_coarse(quick=False):
    """The markdown section and its rows."""
    from freecad_micropattern.cad import pattern_faces
    from freecad_micropattern.engine.settings import Settings

    rows = []
    for name, faces, pitches in _cases():
        times = []
        for pitch in pitches:
            seconds, r = _best(lambda: pattern_faces(faces, Settings(pitch=pitch)),
                               1 if quick else 3)
            times.append((pitch, r.count, seconds))
            print("coarse pitch: %s d=%g: %d points %.2f s" % (name, pitch, r.count, seconds),
                  flush=True)
        fine = times[0][2]
        worst = max(t for _, _, t in times[1:])
        rows.append(dict(name=name, times=times, ratio=worst / fine, met=worst <= fine))
    md = ["## Coarse pitch", "",
          "Issue 15: exploring with a coarse pitch must not be slower than a fine one (a seal "
          "face took 7.3 s at 5 mm against 1.4 s at 0.35 mm, a capacitor face 15.6 s at 2 mm for "
          "6 points). The call the task panel's preview makes (`cad.pattern_faces`, default "
          "settings, the OpenCASCADE check), best of three; target: every coarser pitch at most "
          "as slow as the finest.", "",
          "| faces | pitch mm: points, s | slowest coarse / finest | target |",
          "|---|---|---:|---|"]
    for r in rows:
        md.append("| %s | %s | %.2f | %s |" % (
            r["name"], "; ".join("%g: %d, %.2f" % t for t in r["times"]), r["ratio"],
            "met" if r["met"] else "**not met**"))
    md.append("")
    return "\n".join(md), rows
