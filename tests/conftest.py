"""Make the repository and the test helpers importable however pytest is run."""

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
for p in (ROOT, HERE):
    if p not in sys.path:
        sys.path.insert(0, p)

try:
    from hypothesis import settings as _hsettings

    # No example database in the checkout: every run starts fresh and leaves nothing behind.
    _hsettings.register_profile("micropattern", database=None)
    _hsettings.load_profile("micropattern")
except ImportError:  # pragma: no cover - make test installs python3-hypothesis
    pass
