"""Batch runs on Dask: sweeps, their workers and chunks, specifications and maps.

The modules (import them by name, e.g. ``from vservo.analysis.batch.sweep import ...``).
"""

__all__ = [
    "chunks",
    "inputs",
    "plot",
    "processes",
    "spec",
    "sweep",
    "worker",
]
