"""The task panel's live preview: one pattern computation in a worker thread.

The panel reads the settings and faces in the main thread (milliseconds),
then a :class:`PreviewJob` computes the pattern and its machine angles on
copies of the faces off the main thread, so FreeCAD does not freeze.  The
panel polls ``finished`` every :data:`POLL_MS` ms and draws the result; a
job whose settings went stale is dropped by the panel.  Nothing in the job
touches Qt or FreeCAD's console (its warnings are collected in ``caught``
and printed by the main thread).
"""

import threading
import time
import traceback
import warnings

import numpy as np

from ..cad import solve
from ..engine.errors import MicroPatternError

#: No live preview above this many (estimated) points; OK still computes them.
PREVIEW_LIMIT = 1_500_000
#: How often the panel looks whether the job has finished (ms).
POLL_MS = 40


#: Resolution of the panel's map picture (5.4 in wide: 540 pixels, shown scaled to the panel).
MAP_DPI = 100


def _map_picture(result):
    """(PNG bytes of the compact uniformity map, None) or (None, why it was not drawn)."""
    from ..engine import plot

    try:
        return plot.render(plot.result_map(result, compact=True, dpi=MAP_DPI), "png"), None
    except Exception as exc:  # noqa: BLE001 - no map is no reason to lose the preview
        return None, "%s: %s" % (type(exc).__name__, exc)


class PreviewJob(threading.Thread):
    """One pattern computation off the main thread (on copies of the faces).

    Parameters
    ----------
    generation : int
        The panel's count of started previews (names the thread).
    faces : list of (obj, Part.Face)
        The faces from ``feature.resolve_faces``, placed in the document's frame.
    settings : engine.Settings
        The checked settings (lengths in mm, angles in deg).
    machine : dict
        ``max_a`` (deg or None), ``signs`` (3,) of ±1, ``offset`` (3,) mm and
        ``profile`` (a machine profile name).

    Once ``finished`` is set: ``result`` (the pattern: ``points`` (n, 3)
    float64 mm, ``normals`` (n, 3) unit vectors) and ``solved`` (its
    ``engine.machine_export.MachineOutput``), or ``error`` (the message; ``trace`` too
    for a bug); ``map_png`` (PNG bytes of the compact uniformity map, None if it could not
    be drawn: ``map_error`` says why); ``caught`` (warnings' texts) and ``seconds`` (wall
    time).
    """

    def __init__(self, generation, faces, settings, machine):
        super().__init__(name="MicroPattern preview %d" % generation, daemon=True)
        self.generation = generation
        self.faces = faces
        self.settings = settings
        self.machine = machine
        self.result = None
        self.solved = None
        self.error = None
        self.trace = None
        self.caught = []
        self.map_png = None
        self.map_error = None
        self.seconds = 0.0
        self.finished = threading.Event()

    def run(self):
        t0 = time.perf_counter()
        try:
            # Nothing may reach FreeCAD's Report view (a Qt widget) from this thread.
            with warnings.catch_warnings(record=True) as caught, np.errstate(all="ignore"):
                warnings.simplefilter("always")
                result, solved = solve.pattern_and_solve(self.faces, self.settings,
                                                         self.machine)
                self.map_png, self.map_error = _map_picture(result)
                self.caught = [str(w.message) for w in caught]
            self.result, self.solved = result, solved
        except MicroPatternError as exc:
            self.error = str(exc)
        except Exception as exc:  # noqa: BLE001 - a bug: shown, and printed by the main thread
            self.error = "internal error: %s: %s (please report)" % (type(exc).__name__, exc)
            self.trace = traceback.format_exc()
        finally:
            self.seconds = time.perf_counter() - t0
            self.finished.set()
