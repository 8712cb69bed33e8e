"""The workbench's Texture feature builds in a child process within its budget (issue 12).

Real FreeCAD documents: the feature's recompute runs ``texture_solid`` in a
child (``cad/texture/isolated.py``), so a build past ``TimeLimit`` or
``MemoryLimit`` stops with a message in ``Status``, Cancel stops it at once,
the document keeps no half result, no child process or scratch folder is
left, and a build within budget gives exactly what the in-process build gives.
"""

import os
import tempfile
import time

import numpy as np
import pytest

from cad_support import FreeCAD, Part  # noqa: F401  (FreeCAD first)
from freecad_micropattern.cad import feature, texture_feature
from freecad_micropattern.cad.texture import TextureSpec, isolated, supervisor, texture_solid
from freecad_micropattern.engine.errors import MicroPatternError

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SEAL = os.path.join(REPO, "resources", "samples", "seal.step")


def _scratch_folders():
    root = tempfile.gettempdir()
    return {name for name in os.listdir(root) if name.startswith(isolated.SCRATCH_PREFIX)}


def _texture_children():
    """Pids of this process's texture children (other test runs on the machine left out)."""
    found = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open("/proc/%s/cmdline" % pid, "rb") as fh:
                line = fh.read().decode("utf-8", "replace")
            with open("/proc/%s/stat" % pid) as fh:
                parent = int(fh.read().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        if supervisor.WORKER in line and isolated.SCRATCH_PREFIX in line and \
                parent == os.getpid():
            found.append(int(pid))
    return found


@pytest.fixture
def seal_doc():
    """A document with the bundled seal ring and a pattern on its sealing face (200 µm pitch)."""
    doc = FreeCAD.newDocument("TextureBudget")
    try:
        part = doc.addObject("Part::Feature", "Seal")
        part.Shape = Part.read(SEAL)
        doc.recompute()
        pattern = feature.make_pattern([(part, ("Face2",))], pitch=0.4)
        assert pattern.Count > 500
        yield doc, part, pattern
    finally:
        FreeCAD.closeDocument(doc.Name)


def _slow_texture(pattern, **extra):
    """A Texture feature that takes minutes (one Boolean per feature), not recomputed yet."""
    return texture_feature.create(pattern, feature="sphere", diameter=0.2, depth=0.01,
                                  strategy="onebyone", **extra)


def _stopped(doc, tex, before):
    assert tex.Status.startswith("error: texture stopped"), tex.Status
    assert "Texture keeps no result and the part is unchanged" in tex.Status
    assert tex.Shape.isNull() or not tex.Shape.Solids
    assert tex.FeatureCount == 0 and not tex.Valid and tex.Proxy.last_result is None
    assert _texture_children() == [] and _scratch_folders() == before


def test_a_build_past_its_time_limit_stops_and_keeps_nothing(seal_doc):
    doc, part, pattern = seal_doc
    before = _scratch_folders()
    tex = _slow_texture(pattern)
    tex.TimeLimit = 3.0
    t0 = time.monotonic()
    doc.recompute()
    assert time.monotonic() - t0 < 20.0
    _stopped(doc, tex, before)
    assert "after 3 s (time limit)" in tex.Status
    assert part.Shape.isValid() and len(part.Shape.Solids) == 1


def test_a_build_past_its_memory_limit_stops_and_keeps_nothing(seal_doc):
    doc, _, pattern = seal_doc
    before = _scratch_folders()
    tex = _slow_texture(pattern)
    tex.MemoryLimit = "300M"
    doc.recompute()
    _stopped(doc, tex, before)
    assert "needed more than 300 MiB of memory (memory limit)" in tex.Status


def test_make_texture_past_its_budget_leaves_no_object(seal_doc):
    doc, _, pattern = seal_doc
    names = [o.Name for o in doc.Objects]
    with pytest.raises(MicroPatternError, match=r"texture stopped after 2 s \(time limit\)"):
        texture_feature.make_texture(pattern, feature="sphere", diameter=0.2, depth=0.01,
                                     strategy="onebyone", time_limit=2.0)
    assert [o.Name for o in doc.Objects] == names


def test_cancel_stops_the_child_at_once(seal_doc):
    doc, _, pattern = seal_doc
    before = _scratch_folders()
    tex = _slow_texture(pattern)
    t0 = time.monotonic()
    asked = []

    def cancel():
        asked.append(time.monotonic())
        return time.monotonic() - t0 > 2.0

    tex.Proxy.cancel = cancel
    try:
        doc.recompute()
    finally:
        tex.Proxy.cancel = None
    assert tex.Status == "error: texture cancelled; the model was not changed"
    assert time.monotonic() - t0 < 10.0
    assert len(asked) >= 5                    # asked while the child ran, not only between tiles
    assert _texture_children() == [] and _scratch_folders() == before


@pytest.mark.parametrize("prop, value, words", [
    ("TimeLimit", -1.0, "TimeLimit: expected a time > 0 in seconds"),
    ("MemoryLimit", "12Q", "MemoryLimit: expected a size of at least 64M"),
])
def test_bad_limits_are_refused_by_their_property_name(seal_doc, prop, value, words):
    doc, _, pattern = seal_doc
    tex = texture_feature.create(pattern, feature="sphere", diameter=0.2, depth=0.01)
    setattr(tex, prop, value)
    doc.recompute()
    assert tex.Status.startswith("error: " + words), tex.Status


def test_the_child_builds_exactly_what_the_in_process_build_makes(seal_doc):
    """The feature's result (a child, read back from BREP) against texture_solid in-process on
    the same pattern: the same solid, volume and report figures; the pattern's faces and face
    ids reach the child."""
    doc, part, pattern = seal_doc
    pattern.Pitch = 0.8                 # a few hundred features: the comparison, not the count
    doc.recompute()
    tex = texture_feature.make_texture(pattern, feature="cone", diameter=0.2, depth=0.02)
    assert tex.Status == "ok" and tex.Valid and tex.FeatureCount == pattern.Count
    points, normals, faces, face_ids = texture_feature.pattern_input(tex)
    assert faces is not None
    here = texture_solid(part.Shape, points, normals,
                         TextureSpec(feature="cone", diameter=0.2, depth=0.02), faces=faces,
                         face_ids=face_ids)
    child = tex.Proxy.last_result
    assert child.shape.Volume == pytest.approx(here.shape.Volume, rel=1e-13)
    assert len(child.shape.Faces) == len(here.shape.Faces)
    assert child.shape.isValid() and tex.Shape.isValid()
    assert np.array_equal(child.status, here.status)
    assert child.report["features"] == here.report["features"]
    assert child.report["volume"]["expected"] == pytest.approx(here.report["volume"]["expected"],
                                                               rel=1e-13)
    # a second recompute (pattern changed) runs the child again
    pattern.Pitch = 1.2
    doc.recompute()
    assert tex.Status == "ok" and tex.FeatureCount == pattern.Count < len(points)


def test_a_prebuilt_result_is_used_only_for_the_same_inputs(seal_doc):
    """The task panel builds before the recompute (so its Cancel can be clicked); the
    recompute takes that result only while the inputs are the ones it was built for."""
    doc, _, pattern = seal_doc
    pattern.Pitch = 0.8                 # a few hundred features: which result, not the count
    doc.recompute()
    tex = texture_feature.create(pattern, feature="sphere", diameter=0.2, depth=0.01)
    tex.Proxy.prebuild(tex)
    built, build_seconds = tex.Proxy.prebuilt[1:]
    doc.recompute()
    assert tex.Status == "ok" and tex.Proxy.last_result is built
    assert tex.Proxy.prebuilt is None                       # used once
    # the time shown is the build's (it read 0.00 s after a build from the panel)
    assert tex.ComputeTime >= build_seconds > 0.05
    tex.Proxy.prebuild(tex)
    stale = tex.Proxy.prebuilt[1]
    tex.Depth = 0.02                                        # changed after the prebuild
    doc.recompute()
    assert tex.Status == "ok" and tex.Proxy.last_result is not stale
    assert tex.Proxy.last_result.report["volume"]["expected"] > \
        stale.report["volume"]["expected"]


def test_a_build_whose_child_crashes_leaves_freecad_and_the_document_alone(seal_doc):
    """The child killed by a segmentation fault in the middle of the build (as an
    OpenCASCADE crash would): this process goes on, the feature's Status says how the child
    ended, it keeps no result, and nothing is left behind."""
    import signal

    doc, part, pattern = seal_doc
    before = _scratch_folders()
    tex = _slow_texture(pattern)
    killed, reported = [], []

    def crash_the_child():
        pids = _texture_children()
        # once the child has said how far it is: its first progress line comes from the work,
        # after it put its crash handlers in place (worker.die_on_crash).  A signal before,
        # during its import of FreeCAD, would meet FreeCAD's handler (exit code 1) or, on
        # Debian 13, the one of OpenMPI's UCX that FreeCAD loads; neither is ours to test
        if pids and reported and not killed:
            os.kill(pids[0], signal.SIGSEGV)
            killed.append(pids[0])
        return False

    tex.Proxy.progress = lambda fraction, text: reported.append(fraction)
    tex.Proxy.cancel = crash_the_child
    try:
        doc.recompute()
    finally:
        tex.Proxy.cancel = tex.Proxy.progress = None
    assert killed
    # the child dies by the signal (worker.die_on_crash: not FreeCAD's own handler)
    assert tex.Status.startswith("error: the texture's child process ended by signal SIGSEGV")
    assert "without saying why" in tex.Status
    assert "Texture keeps no result and the part is unchanged" in tex.Status
    assert tex.Proxy.last_result is None and not tex.Valid
    assert part.Shape.isValid() and _texture_children() == [] and _scratch_folders() == before
