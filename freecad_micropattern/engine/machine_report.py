"""The report side of a machine: the CSV columns and the report's "machine" entry.

Pure data: imported by the profiles (their ``convention``), the machine solver and
the CSV writers alike, so none of them imports another for it.
"""

#: Column names of the machine CSV (thesis appendix D), in order.
CSV_COLUMNS = ("machine_x", "machine_y", "machine_z", "b_deg", "a_deg",
               "x", "y", "z", "nx", "ny", "nz")

#: The report's description of the thesis kinematics (the CSV of ``pattern`` without a
#: named machine profile; docs/kinematics.md).
THESIS_KINEMATICS = ("B = atan2(nx, ny), A = atan2(hypot(nx, ny), nz); "
                     "R = Rx(A) * Rz(B) brings the normal onto +Z; "
                     "machine_xyz = S * (R * p) + offset; B = 0 when the normal is parallel to Z")


def convention_entry(name, description, signs, offset, max_tilt):
    """The report's "machine" entry every profile starts from (JSON-ready)."""
    return {
        "profile": name,
        "kinematics": description,
        "tool_axis": "+Z",
        "signs": [float(c) for c in signs],
        "offset_mm": [float(c) for c in offset],
        "max_a_deg": max_tilt,
        "units": {"length": "mm", "angle": "deg"},
        "columns": list(CSV_COLUMNS),
    }

