"""Progress lines on stderr for the command line's long runs."""

import contextlib
import sys
import threading
import time


class Progress:
    """Stage lines on stderr for runs longer than ``threshold`` seconds.

    ``with progress.stage("slicing"):`` prints "pattern: slicing" once the run
    has taken longer than the threshold (at stage start, or from a timer
    while a long stage runs), and "pattern: slicing done in 3.2 s" after a
    stage that took longer than the threshold.  Silent when ``quiet``.
    """

    def __init__(self, label="pattern", quiet=False, threshold=1.0, stream=None, tick=10.0):
        self.label = label
        self.quiet = quiet
        self.threshold = threshold
        self.tick = tick
        self.stream = stream
        self.t0 = time.perf_counter()
        self._lock = threading.Lock()
        self._last_percent = None       # (stage, percent) last printed by percent()

    def elapsed(self):
        """Seconds since this progress was made."""
        return time.perf_counter() - self.t0

    def percent(self, stage, fraction):
        """Report ``stage`` at ``fraction`` (0-1) of the work, once past the threshold.

        Repeats of the same stage are printed only when the percentage moved
        by 10 points, so a long run gives a few lines, not hundreds.
        """
        pct = int(round(100 * fraction))
        last = self._last_percent
        if last is not None and last[0] == stage and pct - last[1] < 10:
            return
        if self.elapsed() > self.threshold:
            self._last_percent = (stage, pct)
            self.say("%s %d%%" % (stage, pct))

    def say(self, text):
        """One line ``[  12.3 s] label: text`` (nothing when quiet)."""
        if self.quiet:
            return
        stream = self.stream or sys.stderr
        with self._lock:
            stream.write("[%6.1f s] %s: %s\n" % (self.elapsed(), self.label, text))
            stream.flush()

    @contextlib.contextmanager
    def stage(self, name):
        """Context of one stage: named when it starts late or runs long, timed at its end."""
        start = time.perf_counter()
        announced = [False]
        if self.elapsed() > self.threshold:
            self.say(name)
            announced[0] = True
        done = threading.Event()

        def watch():
            wait = max(0.0, self.threshold - self.elapsed()) if not announced[0] else self.tick
            while not done.wait(wait):
                if not announced[0]:
                    self.say(name)
                    announced[0] = True
                else:
                    self.say("%s ... %.0f s" % (name, time.perf_counter() - start))
                wait = self.tick

        watcher = None
        if not self.quiet:
            watcher = threading.Thread(target=watch, daemon=True)
            watcher.start()
        try:
            yield
        finally:
            done.set()
            if watcher is not None:
                watcher.join()
            took = time.perf_counter() - start
            if announced[0] and took > self.threshold:
                self.say("%s done in %.1f s" % (name, took))
