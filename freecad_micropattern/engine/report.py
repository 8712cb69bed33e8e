"""The JSON report of a run, assembled in one place for every front end.

The command line (``pattern``, ``batch``, ``texture``) and the workbench's
export all write reports with the same skeleton — which tool made it, from
what input and faces, into which outputs, with which settings — and pattern
runs add the same pattern entries (counts, area, quality, excluded points,
machine).  Each front end adds only what it alone knows (timings, the
tessellation, a saved feature's status) as extra entries.
"""

from typing import Any, Dict, Optional

from .._version import __version__
from .machine_export import excluded_report


def tool_entry(command: str) -> Dict[str, str]:
    """The report's ``tool`` entry: ``{"name": "MicroPattern", "version": ..., "command": ...}``."""
    return {"name": "MicroPattern", "version": __version__, "command": command}


def report_header(command: str, input: Optional[str], faces: Optional[str],
                  outputs: Dict[str, Any], settings=None) -> Dict[str, Any]:
    """The entries every report starts with.

    Parameters
    ----------
    command : str
        What made the report (``"pattern"``, ``"batch"``, ``"texture"``, ``"workbench export"``).
    input : str or None
        The input file (absolute path) or document.
    faces : str or None
        The faces as ``--faces`` text (``"all"``, ``"Box.Face6,Face2"``).
    outputs : dict
        Output kind -> absolute path (``csv``, ``report``, ``step``, ...) and flags.
    settings : Settings, dict or None
        The pattern settings (a ``Settings`` is written with ``as_dict()``).
    """
    report = {"tool": tool_entry(command), "input": input, "faces": faces,
              "outputs": dict(outputs)}
    if settings is not None:
        report["settings"] = settings.as_dict() if hasattr(settings, "as_dict") else settings
    return report


def pattern_report(command: str, input: Optional[str], faces: Optional[str],
                   outputs: Dict[str, Any], settings, n_points: int, solution,
                   machine: Dict[str, Any], area: Optional[float], quality: Dict[str, Any],
                   direction=None, **extra) -> Dict[str, Any]:
    """The report of a pattern run: :func:`report_header` plus the pattern's entries.

    Parameters
    ----------
    command, input, faces, settings : see :func:`report_header`.
    outputs : dict
        As in :func:`report_header`; ``rows`` (CSV rows written) is added.
    n_points : int
        Points in the pattern, reachable or not.
    solution : MachineSolution
        The machine solution (its unreachable points are the ``excluded`` entry).
    machine : dict
        The machine's convention entry (profile, kinematics, signs, offset, limits).
    area : float or None
        Patterned area, mm².
    quality : dict
        The quality figures (``coverage``, ``within5``, ``holes``, ``deviation_max``, ...).
    direction : (3,) sequence of float or None
        The slicing direction used.
    **extra
        Entries only this front end knows (``timings``, ``tessellation``, ``status``, ...).

    Returns
    -------
    dict
        JSON-serialisable.
    """
    n = int(n_points)
    n_excluded = int(solution.n_excluded)
    report = report_header(command, input, faces, dict(outputs, rows=n - n_excluded), settings)
    report.update({
        "counts": {"points": n, "written": n - n_excluded, "excluded": n_excluded},
        "area_mm2": None if area is None else float(area),
        "coverage": quality.get("coverage"),
        "quality": quality,
        "direction": None if direction is None else [float(c) for c in direction],
        "excluded": excluded_report(solution),
        "machine": machine,
    })
    report.update(extra)
    return report


#: A face of a selection that should hold at least this many points but got none is named
#: in the report (``faces_without_points``) and warned about.
EMPTY_FACE_EXPECTED = 2.0


def face_summary(outcome):
    """Points per face: [{"face": i, "points": n, "label": "Face3", "area_mm2": a,
    "expected_points": e}, ...] (every face of the selection, also those with none), or None.

    ``expected_points`` is the face's area over the area of one pattern cell
    (the quality report's), where both are known.
    """
    import numpy as np

    if outcome.face_ids is None:
        return None
    ids = np.asarray(outcome.face_ids).reshape(-1).astype(np.int64)
    labels = outcome.face_labels
    if len(ids) and ids.min() < 0:
        ids = ids - ids.min()
    counts = np.bincount(ids, minlength=len(labels) if labels is not None else 0)
    per_face = (outcome.tessellation or {}).get("per_face") or []
    quality = outcome.quality or {}
    cell = (quality["area_mm2"] / quality["expected_points"]
            if quality.get("expected_points") else None)
    out = []
    for i, c in enumerate(counts.tolist()):
        if c == 0 and labels is None:
            continue
        entry = {"face": i, "points": int(c)}
        if labels is not None and i < len(labels):
            entry["label"] = str(labels[i])
        area = per_face[i].get("area_mm2") if i < len(per_face) else None
        if area is not None:
            entry["area_mm2"] = float(area)
            if cell:
                entry["expected_points"] = float(area / cell)
        out.append(entry)
    return out


def faces_without_points(summary):
    """The entries of :func:`face_summary` that got no points but should have had some."""
    return [e for e in summary or () if e["points"] == 0
            and e.get("expected_points", 0.0) >= EMPTY_FACE_EXPECTED]


def face_name(entry):
    """The label of a :func:`face_summary` entry (``"face 3"`` when it has none)."""
    return entry.get("label", "face %d" % (entry["face"] + 1))


def empty_face_message(entry, how):
    """The warning for an entry of :func:`faces_without_points`; ``how`` names the settings
    to change in the front end's words (``"--direction or --method"``)."""
    return ("%s (%.4g mm², about %d points expected) got no points: the rows do not cross it "
            "in this direction; pattern it on its own, or try another %s"
            % (face_name(entry), entry["area_mm2"], round(entry["expected_points"]), how))
