"""Batch runs on Dask: sweeps over scenario values, their workers, specifications and maps.

The modules (import them by name, e.g. ``from vservo.analysis.batch.sweep import ...``).
"""

__all__ = [
    "inputs",
    "plot",
    "spec",
    "sweep",
    "worker",
]
