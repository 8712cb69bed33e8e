"""MicroPattern: uniform micro-patterns of points on CAD faces."""

__version__ = "0.1.0"
