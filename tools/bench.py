#!/usr/bin/python3
"""MicroPattern benchmarks (``make bench``): measured here, written to docs/benchmarks.md.

Every figure is measured by the project's own code in one run on this machine;
speed is compared with FreeCAD's own C++ ``Mesh.crossSections`` on the same
mesh and the same planes.  Usage::

    /usr/bin/python3 tools/bench.py [--only NAME[,NAME]] [--quick] [--no-write]

Sections: ``engine`` (slicing vs crossSections, thesis-sized case, memory).
Tessellations of the glass sample are cached in ``build/bench/``.
"""

import argparse
import os
import platform
import sys
import time
import tracemalloc

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.append("/usr/lib/freecad-python3/lib")

import numpy as np  # noqa: E402

import FreeCAD  # noqa: E402,F401  (before Part/Mesh, or plain python3 segfaults)
import Mesh  # noqa: E402
import MeshPart  # noqa: E402
import Part  # noqa: E402

from freecad_micropattern.engine import Settings, TriMesh, build_topology, pattern  # noqa: E402
from freecad_micropattern.engine.methods import plane_levels  # noqa: E402
from freecad_micropattern.engine.pattern import topology_vertex_normals  # noqa: E402

CACHE = os.path.join(ROOT, "build", "bench")
SAMPLES = os.path.join(ROOT, "resources", "samples")


def machine_description():
    cpu = "unknown CPU"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    mem = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    import scipy

    return ("%s, %d cores, %.0f GiB RAM; %s; Python %s, numpy %s, scipy %s, FreeCAD %s"
            % (cpu, os.cpu_count(), mem, platform.platform(), platform.python_version(),
               np.__version__, scipy.__version__, ".".join(FreeCAD.Version()[:3])))


def glass_mesh(deflection):
    """FreeCAD Mesh of the glass sample at a linear deflection (cached as binary STL)."""
    os.makedirs(CACHE, exist_ok=True)
    path = os.path.join(CACHE, "glass_%g.stl" % deflection)
    if os.path.exists(path):
        return Mesh.Mesh(path), path, None
    shape = Part.read(os.path.join(SAMPLES, "glass.step"))
    t = time.perf_counter()
    mesh = MeshPart.meshFromShape(Shape=shape, LinearDeflection=deflection,
                                  AngularDeflection=0.5, Relative=False)
    dt = time.perf_counter() - t
    mesh.write(path)
    return mesh, path, dt


def to_trimesh(fc_mesh, source):
    points, facets = fc_mesh.Topology
    verts = np.array([(p.x, p.y, p.z) for p in points], dtype=np.float64)
    return TriMesh(verts, np.array(facets, dtype=np.int64), source=source)


def best_of(fn, repeat):
    times = []
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def bench_engine(quick=False):
    """Engine slice+chain+place+normals against Mesh.crossSections."""
    rows = []
    cases = [(0.012, 0.5), (0.012, 0.1)] if quick else [(0.012, 0.5), (0.012, 0.1), (0.001, 0.5), (0.001, 0.1)]
    for deflection, pitch in cases:
        fc, path, tess_time = glass_mesh(deflection)
        mesh = to_trimesh(fc, path)
        t = time.perf_counter()
        topo = build_topology(mesh)
        topology_vertex_normals(topo)
        prep = time.perf_counter() - t
        settings = Settings(pitch=pitch, direction="y", method="slicing-chain")
        levels = plane_levels(topo.mesh.vertices[:, 1], pitch, settings.margin_mm)
        planes = [(FreeCAD.Vector(0, float(y), 0), FreeCAD.Vector(0, 1, 0)) for y in levels]
        t_cs, sections = best_of(lambda: fc.crossSections(planes, 1e-6), 1 if len(levels) > 400 else 3)
        t_engine, result = best_of(lambda: pattern(topo, settings, quality=False), 3)
        tracemalloc.start()
        pattern(topo, settings, quality=False)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        rows.append({
            "triangles": mesh.n_triangles, "deflection": deflection, "pitch": pitch,
            "planes": len(levels), "points": result.count,
            "crosssections_s": t_cs, "engine_s": t_engine, "ratio": t_cs / t_engine,
            "prep_s": prep, "tessellate_s": tess_time, "peak_mb": peak / 2**20,
            "polylines": sum(len(s) for s in sections), "chains": result.info["chains"],
        })
        print("engine: %7d triangles, d=%.2f mm, %4d planes, %8d points: crossSections %.3f s, "
              "engine %.3f s, ratio %.1f x, peak %.0f MB (prep %.2f s)"
              % (mesh.n_triangles, pitch, len(levels), result.count, t_cs, t_engine,
                 t_cs / t_engine, peak / 2**20, prep), flush=True)
    md = ["## Engine against FreeCAD's Mesh.crossSections", "",
          "Glass sample (`resources/samples/glass.step`, 12 075 mm², surface of revolution about Y) "
          "tessellated by MeshPart; planes normal to Y at the engine's own plane positions. "
          "*crossSections* slices and chains only; *engine* is `pattern(..., quality=False)`: "
          "levels, slicing, chaining, placement and smooth normals. *prep* (welding, edge table, "
          "orientation, vertex normals) is done once per mesh and shown separately. Peak memory "
          "is what numpy allocates during one engine run (tracemalloc).", "",
          "| triangles | pitch mm | planes | points | crossSections s | engine s | ratio | prep s | engine peak MB |",
          "|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        md.append("| %d | %.2f | %d | %d | %.3f | %.3f | **%.1f×** | %.2f | %.0f |" % (
            r["triangles"], r["pitch"], r["planes"], r["points"], r["crosssections_s"],
            r["engine_s"], r["ratio"], r["prep_s"], r["peak_mb"]))
    md += ["", "Targets (issue 2): ratio ≥ 10× at ~500 k triangles and d = 0.1 mm; the thesis-sized "
           "case (~47 k triangles, d = 0.5 mm; thesis: 122–221 s in MATLAB) under 0.15 s; "
           "1 M points under 1.5 GB.", ""]
    return "\n".join(md), rows


SECTIONS = {"engine": bench_engine}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="", help="comma-separated sections: " + ", ".join(SECTIONS))
    ap.add_argument("--quick", action="store_true", help="small cases only")
    ap.add_argument("--no-write", action="store_true", help="do not rewrite docs/benchmarks.md")
    args = ap.parse_args(argv)
    names = [n for n in args.only.split(",") if n] or list(SECTIONS)
    parts = ["# Benchmarks", "",
             "Written by `make bench` (`tools/bench.py`) on %s." % time.strftime("%Y-%m-%d"),
             "", "Machine: " + machine_description(), ""]
    for name in names:
        md, _ = SECTIONS[name](quick=args.quick)
        parts.append(md)
    text = "\n".join(parts) + "\n"
    if not args.no_write:
        out = os.path.join(ROOT, "docs", "benchmarks.md")
        os.makedirs(os.path.dirname(out), exist_ok=True)
        tmp = out + ".tmp"
        with open(tmp, "w") as fh:
            fh.write(text)
        os.replace(tmp, out)
        print("wrote", out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
