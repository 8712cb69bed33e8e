"""What one ``pattern()`` run makes once and reads several times, in a plain dict.

The run passes a dict (``cache``) down to the methods, the hole filling and the quality
report; what depends on neither the direction nor the points (surface samples, a refined
copy, grids of one points array) is made the first time it is asked for and handed back
after, or started early in a thread (:func:`ahead`) so that it is ready when it is read.
``cache`` None (a caller outside a run) makes everything afresh.
"""

from concurrent.futures import Future, ThreadPoolExecutor


def kept(cache, key, make):
    """``make()`` once per ``key`` in ``cache`` (a dict, or None: made every time); a value
    started by :func:`ahead` is waited for."""
    if cache is None:
        return make()
    value = cache.get(key)
    if value is None:
        value = make()
        cache[key] = value
    return ready(value)


def ahead(cache, key, make):
    """The value kept under ``key``, or a Future of ``make()`` started in a thread now (and
    kept under ``key`` when ``cache`` is a dict, so :func:`kept` waits for it instead of
    making it again).  Read it with :func:`ready`."""
    value = None if cache is None else cache.get(key)
    if value is not None:
        return value
    pool = ThreadPoolExecutor(max_workers=1)
    value = pool.submit(make)
    pool.shutdown(wait=False)               # the thread ends with its one task
    if cache is not None:
        cache[key] = value
    return value


def ready(value):
    """``value``, or its result when it is a Future (waited for; its exception raised)."""
    return value.result() if isinstance(value, Future) else value
