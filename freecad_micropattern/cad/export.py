"""Machine output of a pattern, shared by the command line and the workbench.

The CLI (``cli.run_job``), the feature (its reachable / unreachable split)
and the workbench's export commands all go through these functions, so a
CSV written from FreeCAD is byte for byte the CSV the command line writes
for the same points, normals and machine settings: the thesis kinematics
(:func:`solve_machine`, :func:`write_machine_csv`) as ``pattern`` without
``--machine``, a named profile (:func:`machine_output`) and G-code
(:func:`write_gcode`) through ``engine.machining`` as ``--machine`` and
``--gcode`` do.

This module imports only the engine (numpy), never FreeCAD, so the command
line can use it on meshes without FreeCAD.
"""

import importlib

import numpy as np

from ..engine import machine, writers

#: The profile used when nothing else is asked for.
DEFAULT_PROFILE = "thesis"


def profile_names():
    """Names of the machine profiles the engine knows, ``thesis`` first."""
    lister = getattr(machine, "profile_names", None)
    names = []
    if callable(lister):
        try:
            names = [str(n) for n in lister()]
        except Exception:  # noqa: BLE001 - a profile registry that cannot load: thesis only
            names = []
    if DEFAULT_PROFILE in names:
        names.remove(DEFAULT_PROFILE)
    return [DEFAULT_PROFILE] + names


def machine_profile(max_a=None, signs=(1.0, 1.0, 1.0), offset=(0.0, 0.0, 0.0)):
    """The thesis :class:`engine.machine.Profile` of a run (max_a: degrees or None)."""
    signs = tuple(machine.check_signs(signs).tolist())
    offset = tuple(machine.check_offset(offset).tolist())
    return machine.Profile(signs=signs, offset=offset, max_a=max_a)


def solve_machine(points, normals, max_a=None, signs=(1.0, 1.0, 1.0), offset=(0.0, 0.0, 0.0)):
    """Machine translations and angles by the thesis kinematics (the CLI without --machine).

    points: (N, 3) float64 mm; normals: (N, 3) unit.  Returns
    ``(profile, solved)`` with :class:`engine.machine.MachineResult`
    (``solved.reachable`` (N,) bool marks the points within ``max_a``).
    """
    prof = machine_profile(max_a, signs, offset)
    return prof, prof.solve(np.asarray(points, dtype=np.float64).reshape(-1, 3),
                            np.asarray(normals, dtype=np.float64).reshape(-1, 3))


#: Excluded points listed one by one in a report (the count is always there).
EXCLUDED_LISTED = 1000


def excluded_report(solution):
    """The report's "excluded" entry of a machine solution (CLI and workbench alike)."""
    n = int(solution.n_excluded)
    return {"count": n, "listed": int(min(n, EXCLUDED_LISTED)),
            "note": "index is the point's position in the full pattern, before exclusion",
            "points": solution.excluded_points(EXCLUDED_LISTED)}


def write_machine_csv(path, solved, header=True):
    """Write the reachable points of ``solved`` as the 11-column machine CSV.

    Unreachable points (beyond the maximum A) are left out, as the CLI does;
    its report lists them.  Written atomically; returns the absolute path.
    """
    keep = np.asarray(solved.reachable, dtype=bool)
    return writers.write_machine_csv(path, solved.machine_xyz[keep], solved.b_deg[keep],
                                     solved.a_deg[keep], solved.points[keep],
                                     solved.normals[keep], header=header)


class MachineOutput:
    """The machine side of a pattern, whichever profile made it.

    solution: ``engine.machine.MachineResult`` (thesis) or ``MachineSolution``
    (a named profile); reachable: (N,) bool; plan: the machining plan of a
    named profile (None for the thesis kinematics).
    """

    def __init__(self, solution, plan=None, profile=DEFAULT_PROFILE):
        self.solution = solution
        self.plan = plan
        self.profile = profile

    @property
    def reachable(self):
        return np.asarray(self.solution.reachable, dtype=bool)

    @property
    def n_excluded(self):
        return int(self.solution.n_excluded)

    def write_csv(self, path, header=True):
        """The CSV the command line writes for the same profile (see :func:`machine_output`)."""
        if self.plan is None:
            return write_machine_csv(path, self.solution, header=header)
        from ..engine import machining

        return machining.write_csv(path, self.plan, header=header, extended=False)


def machine_output(points, normals, max_a=None, signs=(1.0, 1.0, 1.0), offset=(0.0, 0.0, 0.0),
                   profile=DEFAULT_PROFILE, rows=None):
    """Solve the machine as the command line does for the same options.

    ``thesis``: the thesis kinematics (``pattern`` without ``--machine``);
    another profile: ``engine.machining`` with order ``none`` (``pattern
    --machine NAME``), the CLI's ``--signs``/``--offset`` applied the same way.
    Returns :class:`MachineOutput`.
    """
    name = profile or DEFAULT_PROFILE
    if name == DEFAULT_PROFILE:
        _, solved = solve_machine(points, normals, max_a, signs, offset)
        return MachineOutput(solved)
    from ..engine import machining

    prof = machining.resolve_profile(name, signs, offset)
    plan = machining.make_plan(np.asarray(points, dtype=np.float64).reshape(-1, 3),
                               np.asarray(normals, dtype=np.float64).reshape(-1, 3),
                               prof, "none", 0.0, rows, max_a, None, compare=False)
    return MachineOutput(plan.solution, plan, name)


def write_gcode(path, points, normals, max_a=None, signs=(1.0, 1.0, 1.0),
                offset=(0.0, 0.0, 0.0), profile=DEFAULT_PROFILE, rows=None, title=""):
    """Write a G-code program with the command line's defaults (``--gcode`` with
    ``--machine PROFILE``: LinuxCNC 3+2, G81, optimised order).  Returns the path."""
    from ..engine import machining

    mjob = machining.machine_job(machine=profile or DEFAULT_PROFILE, gcode=path, signs=signs,
                                 offset=offset)
    plan = machining.make_plan(np.asarray(points, dtype=np.float64).reshape(-1, 3),
                               np.asarray(normals, dtype=np.float64).reshape(-1, 3),
                               mjob.profile, mjob.order, mjob.tolerance, rows, max_a,
                               mjob.gcode_options, compare=True)
    written, _ = machining.write_gcode(mjob.gcode, plan, mjob.gcode_options, title=title)
    return written


def gcode_module():
    """The engine's G-code front end (``engine.machining`` with ``engine.gcode``), or
    None while the machine work has not landed."""
    try:
        importlib.import_module("freecad_micropattern.engine.gcode")
        return importlib.import_module("freecad_micropattern.engine.machining")
    except ImportError:
        return None
