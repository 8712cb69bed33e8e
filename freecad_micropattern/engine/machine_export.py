"""Machine output of a pattern, shared by the command line and the workbench.

The CLI, the feature (its reachable / unreachable split) and the workbench's
export commands all go through these functions, so a CSV written from FreeCAD is
byte for byte the CSV the command line writes for the same points, normals and
machine settings: the thesis kinematics (:func:`solve_machine`,
:func:`write_machine_csv`, :func:`thesis_convention`) as ``pattern`` without a
named machine, a named profile (:func:`machine_output`) and G-code
(:func:`write_gcode`) through :mod:`.machining`.

There is one machine path: the thesis kinematics is the profile ``thesis``
(``resources/machines/thesis.json``) with the run's axis signs and offset,
solved by :func:`.machine.solve` (docs/kinematics.md).  ``max_tilt`` is the
maximum tilt word in degrees (the thesis' "max A"; ``Settings.max_a``).
"""

from typing import List, Optional, Sequence

import numpy as np
from numpy.typing import ArrayLike

from . import machine, writers
from .kinematics import check_offset, check_signs
from .machine_report import THESIS_KINEMATICS, convention_entry
from .profiles import MachineProfile, resolve_profile

#: The profile used when nothing else is asked for.
DEFAULT_PROFILE = "thesis"

#: Excluded points listed one by one in a report (the count is always there).
EXCLUDED_LISTED = 1000

_ONES = (1.0, 1.0, 1.0)
_ZEROS = (0.0, 0.0, 0.0)


def profile_names() -> List[str]:
    """Names of the machine profiles the engine knows, ``thesis`` first.

    Returns
    -------
    list of str
        ``[DEFAULT_PROFILE, ...]``; only ``thesis`` when the profile folder cannot be read.
    """
    try:
        names = [str(n) for n in machine.profile_names()]
    except Exception:  # noqa: BLE001 - a profile registry that cannot load: thesis only
        names = []
    if DEFAULT_PROFILE in names:
        names.remove(DEFAULT_PROFILE)
    return [DEFAULT_PROFILE] + names


def thesis_profile(signs: Sequence[float] = _ONES,
                   offset: Sequence[float] = _ZEROS) -> MachineProfile:
    """The ``thesis`` profile with a run's machine axis signs and offset.

    Parameters
    ----------
    signs : 3 values of +1 or -1
        Machine axes against CAD axes.
    offset : (3,) mm
        Added to the machine translations last.

    Returns
    -------
    MachineProfile
        The built-in ``thesis`` profile with ``signs`` and ``offset`` applied.

    Raises
    ------
    MicroPatternError
        Signs other than ±1, an offset that is not three finite numbers.
    """
    s = check_signs(signs).tolist()
    o = check_offset(offset).tolist()
    return resolve_profile(DEFAULT_PROFILE, s, o)


def thesis_convention(max_tilt: Optional[float] = None, signs: Sequence[float] = _ONES,
                      offset: Sequence[float] = _ZEROS) -> dict:
    """The report's "machine" entry of a thesis run (JSON-ready).

    Parameters
    ----------
    max_tilt : float or None
        Maximum A in degrees (reported as ``max_a_deg``).
    signs, offset : see :func:`thesis_profile`.

    Returns
    -------
    dict
        profile, kinematics, tool_axis, signs, offset_mm, max_a_deg, units, columns.
    """
    s = tuple(check_signs(signs).tolist())
    o = tuple(check_offset(offset).tolist())
    return convention_entry(DEFAULT_PROFILE, THESIS_KINEMATICS, s, o, max_tilt)


def solve_machine(points: ArrayLike, normals: ArrayLike, max_tilt: Optional[float] = None,
                  signs: Sequence[float] = _ONES,
                  offset: Sequence[float] = _ZEROS) -> "machine.MachineSolution":
    """Machine translations and angles by the thesis kinematics (the CLI without a machine).

    Parameters
    ----------
    points : (N, 3) float64, mm
        CAD coordinates.
    normals : (N, 3) float64
        Unit normals, CAD coordinates.
    max_tilt : float or None
        Degrees; points with A > max_tilt are unreachable.
    signs, offset : see :func:`thesis_profile`.

    Returns
    -------
    MachineSolution
        ``machine_xyz`` (N, 3) mm, ``b_deg``/``a_deg`` (N,) degrees, ``reachable`` (N,) bool.

    Raises
    ------
    MicroPatternError
        Bad shapes, non-finite values, zero normals, signs, offset or max_tilt.
    """
    prof = thesis_profile(signs, offset)
    return machine.solve(np.asarray(points, dtype=np.float64).reshape(-1, 3),
                         np.asarray(normals, dtype=np.float64).reshape(-1, 3), prof,
                         max_tilt=max_tilt)


def excluded_report(solution) -> dict:
    """The report's "excluded" entry of a machine solution (CLI and workbench alike).

    Parameters
    ----------
    solution : MachineSolution

    Returns
    -------
    dict
        count, listed, note and the first :data:`EXCLUDED_LISTED` excluded points.
    """
    n = int(solution.n_excluded)
    return {"count": n, "listed": int(min(n, EXCLUDED_LISTED)),
            "note": "index is the point's position in the full pattern, before exclusion",
            "points": solution.excluded_points(EXCLUDED_LISTED)}


def write_machine_csv(path, solved, header: bool = True) -> str:
    """Write the reachable points of ``solved`` as the 11-column machine CSV.

    Unreachable points (beyond the maximum A) are left out, as the CLI does;
    its report lists them.  Written atomically.

    Parameters
    ----------
    path : str or os.PathLike
    solved : MachineSolution
    header : bool
        Write the column names first.

    Returns
    -------
    str
        The absolute path written.
    """
    keep = np.asarray(solved.reachable, dtype=bool)
    return writers.write_machine_csv(path, solved.machine_xyz[keep], solved.b_deg[keep],
                                     solved.a_deg[keep], solved.points[keep],
                                     solved.normals[keep], header=header)


class MachineOutput:
    """The machine side of a pattern, whichever profile made it.

    solution: :class:`~.machine.MachineSolution`; reachable: (N,) bool; plan: the
    machining plan of a named profile (None for the thesis kinematics).
    """

    def __init__(self, solution, plan=None, profile=DEFAULT_PROFILE, machine=None):
        self.solution = solution
        self.plan = plan
        self.profile = profile
        #: the report's "machine" entry (profile, kinematics, signs, offset, limits)
        self.machine = machine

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
        from . import machining

        return machining.write_csv(path, self.plan, header=header, extended=False)


def machine_output(points: ArrayLike, normals: ArrayLike, max_tilt: Optional[float] = None,
                   signs: Sequence[float] = _ONES, offset: Sequence[float] = _ZEROS,
                   profile: Optional[str] = DEFAULT_PROFILE, rows=None) -> MachineOutput:
    """Solve the machine as the command line does for the same options.

    ``thesis``: the thesis kinematics (``pattern`` without a machine); another
    profile: :mod:`.machining` with order ``none``, the signs and offset applied
    the same way.

    Parameters
    ----------
    points, normals : (N, 3) float64, mm and unit vectors
    max_tilt : float or None, degrees
    signs, offset : see :func:`thesis_profile`.
    profile : str or None
        A profile name or file; None means ``thesis``.
    rows : (N,) int64 or None
        The pattern's row of every point.

    Returns
    -------
    MachineOutput
    """
    name = profile or DEFAULT_PROFILE
    if name == DEFAULT_PROFILE:
        return MachineOutput(solve_machine(points, normals, max_tilt, signs, offset),
                             machine=thesis_convention(max_tilt, signs, offset))
    from . import machining

    prof = resolve_profile(name, signs, offset)
    plan = machining.make_plan(np.asarray(points, dtype=np.float64).reshape(-1, 3),
                               np.asarray(normals, dtype=np.float64).reshape(-1, 3),
                               prof, "none", 0.0, rows, max_tilt, None, compare=False)
    return MachineOutput(plan.solution, plan, name, machine=machining.convention(plan))


def write_gcode(path, points: ArrayLike, normals: ArrayLike, max_tilt: Optional[float] = None,
                signs: Sequence[float] = _ONES, offset: Sequence[float] = _ZEROS,
                profile: Optional[str] = DEFAULT_PROFILE, rows=None, title: str = "",
                order: Optional[str] = None, tolerance: Optional[float] = None,
                gcode_options: Optional[dict] = None) -> str:
    """Write a G-code program for ``profile``, by default with the command line's defaults
    (LinuxCNC 3+2, G81, optimised order).

    Parameters
    ----------
    path : str or os.PathLike
    points, normals, max_tilt, signs, offset, profile, rows : see :func:`machine_output`.
    title : str
        The program's title comment.
    order, tolerance, gcode_options
        As the command line's ``--order``, ``--tolerance`` (deg) and G-code options
        (a dict of :class:`~.gcode.GcodeOptions` fields); None: its defaults.

    Returns
    -------
    str
        The path written.
    """
    from . import machining

    mjob = machining.machine_job(machine=profile or DEFAULT_PROFILE, gcode=path, signs=signs,
                                 offset=offset, order=order, tolerance=tolerance,
                                 gcode_options=gcode_options)
    plan = machining.make_plan(np.asarray(points, dtype=np.float64).reshape(-1, 3),
                               np.asarray(normals, dtype=np.float64).reshape(-1, 3),
                               mjob.profile, mjob.order, mjob.tolerance, rows, max_tilt,
                               mjob.gcode_options, compare=True)
    written, _ = machining.write_gcode(mjob.gcode, plan, mjob.gcode_options, title=title)
    return written


def solve_pattern(points: ArrayLike, normals: ArrayLike, rows, max_tilt: Optional[float],
                  machine: dict, no_points) -> MachineOutput:
    """Refuse an empty pattern, else solve its machine: the one step every front end runs.

    The feature's recompute, the task panel's preview and the command line
    (without ``--machine``) all call this after patterning.

    Parameters
    ----------
    points, normals : (N, 3) float64, mm and unit vectors
    rows : (N,) int64 or None
        The pattern's row of every point.
    max_tilt : float or None
        Degrees (the settings' ``max_a``).
    machine : dict
        ``{"profile": name or file, "signs": (3,), "offset": (3,) mm}``.
    no_points : callable
        Returns the :class:`MicroPatternError` to raise when N == 0 (its text
        says, in the caller's words, what to try).

    Returns
    -------
    MachineOutput
    """
    if len(points) == 0:
        raise no_points()
    return machine_output(points, normals, max_tilt, machine.get("signs", _ONES),
                          machine.get("offset", _ZEROS), machine.get("profile"), rows)
