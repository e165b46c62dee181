"""Reports and media: the stability report, its figures and maps, a run's figures and replay.

The modules (import them by name, e.g. ``from vservo.analysis.reporting.report import ...``).
"""

__all__ = [
    "camera_video",
    "diagram_picture",
    "document",
    "figures",
    "html",
    "hybrid_figures",
    "maps",
    "replay",
    "report",
    "run_figures",
    "run_media",
]
