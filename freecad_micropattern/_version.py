"""The version of MicroPattern, in one place: the package root, the CLI, G-code headers
and reports read it from here (a leaf module, so importing it imports nothing else)."""

__version__ = "0.1.0"
