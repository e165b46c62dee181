"""Stability analysis, maps and reports; builds every diagram through vservo.diagrams.

The modules (import them by name, e.g. ``from vservo.analysis.analyze import ...``).
"""

__all__ = [
    "analyze",
    "blocks",
    "budget",
    "camera_video",
    "composed",
    "diagram_picture",
    "equilibrium",
    "html_report",
    "hybrid_figures",
    "lifted",
    "lti",
    "maps",
    "report",
    "report_document",
    "report_figures",
    "report_maps",
    "run_figures",
    "run_media",
    "run_summary",
    "schemes",
    "stability",
    "sweep",
    "sweep_plot",
    "sweep_spec",
    "sweep_worker",
]
