"""numpy's BLAS is held to one thread inside a run and given back its count after it."""

import os

import numpy as np
import pytest

from freecad_micropattern.engine import Settings, blas_threads, pattern, read_mesh

SAMPLES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                       "resources", "samples")


def _glass():
    return read_mesh(os.path.join(SAMPLES, "glass.stl"))


def test_a_run_holds_openblas_to_one_thread_and_puts_its_count_back():
    before = blas_threads.threads()
    if before is None:
        pytest.skip("numpy's BLAS here is not OpenBLAS (Debian 13: reference BLAS, one thread)")
    seen = []
    pattern(_glass(), Settings(pitch=1.0), progress=lambda f: seen.append(blas_threads.threads()))
    assert seen and set(seen) == {1}
    assert blas_threads.threads() == before


def test_nested_runs_and_a_failing_run_put_the_count_back():
    before = blas_threads.threads()
    inside = []

    @blas_threads.one_thread
    def outer():
        pattern(_glass(), Settings(pitch=2.0), quality=False)
        inside.append(blas_threads.threads())       # the inner run left it at one
        raise RuntimeError("stop")

    with pytest.raises(RuntimeError):
        outer()
    assert inside == [None if before is None else 1]
    assert blas_threads.threads() == before


def test_the_points_are_the_same_with_blas_threads_as_without():
    """One BLAS thread changes no bit: the run undecorated (BLAS free to use its threads on
    the (n, 3) products) gives the same points and normals."""
    mesh = _glass()
    settings = Settings(pitch=0.12)
    held = pattern(mesh, settings, quality=False)
    free = pattern.__wrapped__(mesh, settings, quality=False)
    assert held.count > 200_000                      # products big enough to be shared out
    assert np.array_equal(held.points, free.points)
    assert np.array_equal(held.normals, free.normals)
