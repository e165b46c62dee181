"""Stability analysis, maps and reports; builds every diagram through vservo.diagrams.

Grouped by concern: the stability analysis and the scheme registry here (``analyze``,
``stability``, ``lifted``, ``maps``, ``schemes``, ...), basins of attraction in
``basin``, batch runs on Dask in ``batch``, reports and media in ``reporting``. Import
the modules by name, e.g. ``from vservo.analysis.analyze import ...``.
"""

__all__ = [
    "analyze",
    "basin",
    "batch",
    "blocks",
    "budget",
    "composed",
    "equilibrium",
    "lifted",
    "lti",
    "maps",
    "reporting",
    "run_summary",
    "schemes",
    "stability",
]
